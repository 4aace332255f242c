"""The import graph of symbolic, codegen and fnnsmc_cg, read with ``ast``: no circles (lazy imports
inside functions included) and no private name imported from another module."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("symbolic", "codegen", "fnnsmc_cg")


def module_files(root: Path = ROOT) -> dict:
    """``{dotted module name: path}`` of every module of :data:`PACKAGES`."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def imports_of(source: str, module: str, is_package: bool, known) -> list:
    """``[(imported module, name or None)]`` of every import in ``source`` (anywhere in the file)
    that lands in ``known``; ``from pkg import sub`` counts as an import of ``pkg.sub``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(a.name, None) for a in node.names if a.name in known]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                if f"{target}.{a.name}" in known:
                    out.append((f"{target}.{a.name}", None))
                elif target in known:
                    out.append((target, a.name))
    return out


def graph(files: dict) -> dict:
    """``{module: {imported modules}}`` of :func:`module_files` (a package's own ``__init__``
    importing its submodules is an edge like any other)."""
    return {m: {t for t, _ in imports_of(p.read_text(), m, p.name == "__init__.py", files) if t != m}
            for m, p in files.items()}


def cycles(edges: dict) -> list:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def _is_parent_package(a: str, b: str) -> bool:
    """``symbolic`` -> ``symbolic.model.robot``: a package re-exporting from its own submodules."""
    return b.startswith(a + ".")


@pytest.mark.slow
def test_no_import_circles():
    edges = graph(module_files())
    # a package's __init__ re-exporting its submodules is not a circle of the design: drop the
    # edges from a package into its own subtree, keep every other one
    edges = {m: {t for t in ts if not _is_parent_package(m, t)} for m, ts in edges.items()}
    assert cycles(edges) == []


def test_circle_check_can_fail():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    known = {"symbolic", "symbolic.errors", "symbolic.model", "symbolic.model.robot"}
    src = "def f():\n    from symbolic.model.robot import RobotModel\n"   # a lazy import is an edge too
    assert imports_of(src, "symbolic.errors", False, known) == [("symbolic.model.robot", "RobotModel")]
    assert imports_of("from .model import robot\n", "symbolic.errors", False, known) == [("symbolic.model.robot", None)]
def private_imports(files: dict) -> list:
    """``"importer: module._name"`` for each private name one module imports from another."""
    bad = []
    for m, p in files.items():
        for target, name in imports_of(p.read_text(), m, p.name == "__init__.py", files):
            if name is not None and name.startswith("_") and not name.startswith("__") and target != m:
                bad.append(f"{m}: {target}.{name}")
    return bad


@pytest.mark.slow
def test_no_private_names_across_modules():
    assert private_imports(module_files()) == []


def test_private_check_can_fail(tmp_path):
    (tmp_path / "fnnsmc_cg").mkdir()
    (tmp_path / "fnnsmc_cg" / "__init__.py").write_text("")
    (tmp_path / "fnnsmc_cg" / "a.py").write_text("def _x():\n    pass\n")
    (tmp_path / "fnnsmc_cg" / "b.py").write_text("from fnnsmc_cg.a import _x\nfrom .a import __doc__\n")
    files = {m: p for m, p in module_files(tmp_path).items()}
    assert private_imports(files) == ["fnnsmc_cg.b: fnnsmc_cg.a._x"]
