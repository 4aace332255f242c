"""Write the API reference pages (``docs/api/<module>.rst``) at build time.

Each public object is documented once, on the page of the module that defines it: functions and
classes whose ``__module__`` is that module, and module-level names assigned in its source.  A
package's re-exports (``symbolic.model`` re-exporting ``RobotModel``, the lazy curated API of
``fnnsmc_cg``) are listed with a link to that one place, never documented a second time, so the
build has no duplicate-object warnings.
"""
from __future__ import annotations

import ast
import importlib
import inspect
import os
import pkgutil

#: The packages whose modules get a page.
PACKAGES = ("symbolic", "codegen", "fnnsmc_cg")


def _modules() -> list:
    names = []
    for pkg in PACKAGES:
        mod = importlib.import_module(pkg)
        names.append(pkg)
        for info in pkgutil.walk_packages(mod.__path__, prefix=f"{pkg}."):
            if info.name.rsplit(".", 1)[-1] == "__main__":
                continue
            names.append(info.name)
    return sorted(names)


def _assigned(module) -> set:
    """Top-level names assigned in the module's source (its data, not its imports)."""
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return set()
    out = set()
    for node in tree.body:
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        for t in targets:
            for n in ast.walk(t):
                if isinstance(n, ast.Name):
                    out.add(n.id)
    return out


def _public(module) -> list:
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_")]
    return list(names)


def members(modname: str):
    """``(defined, reexported)``: ``[(kind, name)]`` documented here, ``[(name, target)]`` linked."""
    module = importlib.import_module(modname)
    assigned = _assigned(module)
    defined, reexported = [], []
    lazy = getattr(module, "_API", None) if modname == "fnnsmc_cg" else None
    for name in _public(module):
        if lazy and name in lazy:
            obj = getattr(importlib.import_module(lazy[name]), name)
        else:
            obj = getattr(module, name, None)
        if inspect.ismodule(obj):
            continue
        home = getattr(obj, "__module__", None) if (inspect.isclass(obj) or inspect.isroutine(obj)) else None
        if home is not None:
            if home == modname:
                defined.append(("class" if inspect.isclass(obj) else "function", name))
            else:
                reexported.append((name, f"{home}.{getattr(obj, '__qualname__', name)}",
                                   "class" if inspect.isclass(obj) else "func"))
        elif name in assigned:
            defined.append(("data", name))
        else:
            src = lazy.get(name) if lazy else None
            if src is None:  # data imported from another module: find its home among the parents' imports
                src = _data_home(module, name)
            if src:
                reexported.append((name, f"{src}.{name}", "data"))
    return defined, reexported


def _data_home(module, name):
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return None
    pkg = module.__name__ if hasattr(module, "__path__") else module.__name__.rsplit(".", 1)[0]
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                if (alias.asname or alias.name) == name:
                    if node.level:
                        base = pkg.split(".")
                        base = base[: len(base) - node.level + 1]
                        return ".".join(base + ([node.module] if node.module else []))
                    return node.module
    return None


def _page(modname: str) -> str:
    defined, reexported = members(modname)
    title = f"``{modname}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {modname}", ""]
    if defined:
        lines += [".. autosummary::", "   :nosignatures:", ""] + [f"   {name}" for _, name in defined] + [""]
    if reexported:
        lines += ["Re-exported here (documented where they are defined):", ""]
        for name, target, role in reexported:
            lines.append(f"- :py:{role}:`{name} <{target}>`")
        lines.append("")
    directive = {"class": "autoclass", "function": "autofunction", "data": "autodata"}
    for kind, name in defined:
        lines.append(f".. {directive[kind]}:: {modname}.{name}")
        if kind == "class":
            lines += ["   :members:", "   :special-members: __call__"]
        lines.append("")
    return "\n".join(lines)


def _write(path: str, text: str) -> None:
    old = None
    if os.path.exists(path):
        with open(path, encoding="utf-8") as fh:
            old = fh.read()
    if old != text:  # unchanged pages keep their mtime, so an incremental build stays incremental
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)


def generate(app) -> None:
    outdir = os.path.join(app.srcdir, "api")
    os.makedirs(outdir, exist_ok=True)
    mods = _modules()
    for name in mods:
        _write(os.path.join(outdir, f"{name}.rst"), _page(name))
    index = ["API reference", "=============", "",
             "Every module of the three layers, one page each, generated from the docstrings "
             "(``docs/_ext/apigen.py``). The curated names a user needs are importable from "
             ":mod:`fnnsmc_cg` (see :doc:`/api`).", ""]
    for pkg in PACKAGES:
        index += [f"``{pkg}``", "-" * (len(pkg) + 4), "", ".. toctree::", "   :maxdepth: 1", ""]
        index += [f"   {m}" for m in mods if m == pkg or m.startswith(pkg + ".")]
        index.append("")
    _write(os.path.join(outdir, "index.rst"), "\n".join(index))


def _canonical(target: str):
    """The documented name of ``target`` when it names a re-export (or a field of a documented
    dataclass, documented in the class's Attributes): ``fnnsmc_cg.linearize.parse_gains`` ->
    ``fnnsmc_cg.linearize.summary.parse_gains``; None when there is none."""
    parts = target.split(".")
    for i in range(len(parts) - 1, 0, -1):
        modname = ".".join(parts[:i])
        try:
            obj = importlib.import_module(modname)
        except ImportError:
            continue
        owner, rest = obj, parts[i:]
        try:
            for j, name in enumerate(rest):
                parent, obj = obj, getattr(obj, name)
        except AttributeError:
            fields = getattr(obj, "__dataclass_fields__", {}) or getattr(obj, "__annotations__", {})
            if inspect.isclass(obj) and j == len(rest) - 1 and rest[j] in fields:
                return f"{obj.__module__}.{obj.__qualname__}"
            return None
        if len(rest) > 1 and inspect.isclass(parent) and rest[-1] in getattr(parent, "__dataclass_fields__", {}):
            return f"{parent.__module__}.{parent.__qualname__}"
        if inspect.isclass(obj) or inspect.isroutine(obj):
            home = getattr(obj, "__module__", None)
            qual = getattr(obj, "__qualname__", None)
            return f"{home}.{qual}" if home and qual else None
        if len(rest) == 1 and inspect.ismodule(owner):
            for name, where, _ in members(owner.__name__)[1]:
                if name == rest[0]:
                    return where
        return None
    return None


def resolve_reexport(app, env, node, contnode):
    """``missing-reference``: send a reference to a re-export to where the object is documented."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    if not target.split(".")[0] in PACKAGES:
        return None
    canonical = _canonical(target)
    if not canonical or canonical == target:
        return None
    domain = env.get_domain("py")
    return domain.resolve_xref(env, node.get("refdoc"), app.builder, "obj", canonical, node, contnode)


def setup(app):
    app.connect("builder-inited", generate)
    app.connect("missing-reference", resolve_reexport)
    _setup_directive(app)
    return {"parallel_read_safe": True, "version": "1"}


def _apilist_directive():
    from docutils import nodes
    from docutils.statemachine import StringList
    from sphinx.util.docutils import SphinxDirective

    class ApiListDirective(SphinxDirective):
        has_content = False

        def run(self):
            import fnnsmc_cg
            rows = [".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "",
                    "   * - name", "     - what it is"]
            for name, modname in fnnsmc_cg._API.items():
                obj = getattr(importlib.import_module(modname), name)
                if inspect.isclass(obj) or inspect.isroutine(obj):
                    role = "class" if inspect.isclass(obj) else "func"
                    target = f"{obj.__module__}.{obj.__qualname__}"
                    doc = (inspect.getdoc(obj) or "").strip().split("\n")[0]
                else:
                    role, target = "data", f"{modname}.{name}"
                    doc = f"a registry (:mod:`{modname}`)" if hasattr(obj, "register") else ""
                rows += [f"   * - :py:{role}:`fc.{name} <{target}>`", f"     - {doc or ' '}"]
            node = nodes.section()
            self.state.nested_parse(StringList(rows), self.content_offset, node)
            return node.children

    return ApiListDirective


def _setup_directive(app):
    app.add_directive("apilist", _apilist_directive())
