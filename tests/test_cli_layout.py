"""The CLI's layout, read with ``ast``: one module per command in ``fnnsmc_cg/cli/``, and no library
module of ``fnnsmc_cg`` holds CLI code (imports :mod:`argparse` or ``fnnsmc_cg.cli``).

Each checker is a function of source text (or of a directory), so each can be shown to fail on a
synthetic input, as :func:`tests.test_structure.test_layering_check_can_fail` does for the layering.
"""
from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

from fnnsmc_cg import cli

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fnnsmc_cg"
CLI_DIR = PACKAGE / "cli"
#: Modules of ``fnnsmc_cg`` outside ``fnnsmc_cg/cli/`` that may import the CLI: ``python -m fnnsmc_cg``.
ENTRY_POINTS = {"fnnsmc_cg/__main__.py"}
#: What a library module must not import (a module or anything under it).
CLI_ONLY = ("argparse", "fnnsmc_cg.cli")
#: What every command module exposes (``fnnsmc_cg.cli.build_parser`` and ``main`` call them).
COMMAND_API = ("add_arguments", "run")


def _is_cli_only(name: str) -> bool:
    return any(name == m or name.startswith(m + ".") for m in CLI_ONLY)


def _resolve(node: ast.ImportFrom, package: str) -> str:
    """The absolute module of a ``from ... import`` in ``package`` (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    parts = package.split(".")
    base = parts[:len(parts) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def cli_imports(source: str, package: str = "fnnsmc_cg") -> list:
    """``(line, module)`` of each import of :data:`CLI_ONLY` in ``source``, a module of ``package``.

    Counts ``import argparse``, ``from fnnsmc_cg.cli import x``, ``from fnnsmc_cg import cli``,
    relative imports (``from .cli import main`` in ``fnnsmc_cg``) and ``importlib.import_module`` /
    ``__import__`` of a constant name.
    """
    hits = []
    for node in ast.walk(ast.parse(source)):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = _resolve(node, package)
            names = [module] + [f"{module}.{a.name}" for a in node.names]
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None))
              in ("import_module", "__import__") and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)):
            names = [node.args[0].value]
        hit = next((n for n in names if _is_cli_only(n)), None)
        if hit is not None:
            hits.append((node.lineno, hit))
    return sorted(hits)


def _package_of(path: Path) -> str:
    """The package a file's relative imports start from (``fnnsmc_cg/sim/x.py`` and ``fnnsmc_cg/sim/__init__.py``:
    ``fnnsmc_cg.sim``)."""
    return ".".join(path.relative_to(ROOT).parts[:-1])


@pytest.mark.slow
def test_no_library_module_imports_argparse_or_the_cli():
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if path.is_relative_to(CLI_DIR) or rel in ENTRY_POINTS:
            continue
        bad += [f"{rel}:{line}: imports {name}" for line, name in cli_imports(path.read_text(), _package_of(path))]
    assert bad == []


def test_cli_import_check_can_fail():
    src = ("import argparse\nfrom fnnsmc_cg.cli import robot_help\nfrom fnnsmc_cg import cli\n"
           "import importlib\nimportlib.import_module('fnnsmc_cg.cli.check')\nimport argparse as ap\n"
           "def f():\n    from fnnsmc_cg.cli.simulate import run\n")
    assert cli_imports(src) == [(1, "argparse"), (2, "fnnsmc_cg.cli"), (3, "fnnsmc_cg.cli"),
                                (5, "fnnsmc_cg.cli.check"), (6, "argparse"), (8, "fnnsmc_cg.cli.simulate")]
    assert cli_imports("from .cli import main\n", "fnnsmc_cg") == [(1, "fnnsmc_cg.cli")]
    assert cli_imports("from ..cli import names_file\n", "fnnsmc_cg.sim") == [(1, "fnnsmc_cg.cli")]
    assert cli_imports("from .. import cli\n", "fnnsmc_cg.report") == [(1, "fnnsmc_cg.cli")]
    assert cli_imports("import argparser\nfrom fnnsmc_cg.client import x\nfrom fnnsmc_cg import checks\n"
                       "from . import climate\nimport fnnsmc_cg.clinic\n") == []


def command_module_problems(commands, cli_dir: Path) -> list:
    """What is wrong with the command modules of ``commands`` in ``cli_dir`` (empty: nothing).

    Each command ``c`` has ``cli_dir/c.py`` with a module docstring, an ``__all__`` naming
    :data:`COMMAND_API`, and functions ``add_arguments`` and ``run`` of one argument; every module
    of ``cli_dir`` other than ``__init__.py`` is a command's; a command module imports no
    ``_private`` name of another module (``from m import _x``, ``m._x`` on an imported module).
    """
    problems = []
    files = {p.stem for p in cli_dir.glob("*.py")} - {"__init__"}
    problems += [f"{name}.py: a module of no command" for name in sorted(files - set(commands))]
    for command in commands:
        path = cli_dir / f"{command}.py"
        if not path.is_file():
            problems.append(f"{command}: no module {path.name}")
            continue
        tree = ast.parse(path.read_text())
        if not ast.get_docstring(tree):
            problems.append(f"{command}.py: no module docstring")
        exported = next((ast.literal_eval(n.value) for n in tree.body if isinstance(n, ast.Assign)
                         and any(getattr(t, "id", None) == "__all__" for t in n.targets)), None)
        if exported is None or not set(COMMAND_API) <= set(exported):
            problems.append(f"{command}.py: __all__ {exported!r} does not name {', '.join(COMMAND_API)}")
        defs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
        for name in COMMAND_API:
            if name not in defs or len(defs[name].args.args) != 1:
                problems.append(f"{command}.py: no function {name}(one argument)")
        modules = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules.update((a.asname or a.name).split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                problems += [f"{command}.py:{node.lineno}: imports the private {a.name} of {node.module}"
                             for a in node.names if a.name.startswith("_")]
                modules.update(a.asname or a.name for a in node.names)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and isinstance(node.value, ast.Name) and node.value.id in modules):
                problems.append(f"{command}.py:{node.lineno}: uses the private {node.value.id}.{node.attr}")
    return problems


def test_every_command_has_its_own_module():
    assert list(cli._HANDLERS) == ["check", "codegen", "simulate", "linearize", "paper", "bench", "sweep", "params", "tune",
                                  "completion"]
    assert command_module_problems(cli._HANDLERS, CLI_DIR) == []
    for command in cli._HANDLERS:
        assert cli.command_module(command) == f"fnnsmc_cg.cli.{command}"


def test_command_module_check_can_fail(tmp_path):
    (tmp_path / "__init__.py").write_text("")
    (tmp_path / "good.py").write_text('"""Doc."""\n__all__ = ["add_arguments", "run"]\n'
                                      "def add_arguments(p):\n    pass\ndef run(args):\n    return 0\n")
    (tmp_path / "bare.py").write_text("from fnnsmc_cg.sim.simulate import _ProgressLine\nfrom fnnsmc_cg import checks\n"
                                      "__all__ = ['run']\ndef run(args, extra):\n    return checks._fmt(1)\n")
    (tmp_path / "stray.py").write_text('"""Not a command."""\n')
    assert command_module_problems(["good"], tmp_path) == ["bare.py: a module of no command",
                                                           "stray.py: a module of no command"]
    assert command_module_problems(["good", "bare", "stray", "missing"], tmp_path) == [
        "bare.py: no module docstring",
        "bare.py: __all__ ['run'] does not name add_arguments, run",
        "bare.py: no function add_arguments(one argument)",
        "bare.py: no function run(one argument)",
        "bare.py:1: imports the private _ProgressLine of fnnsmc_cg.sim.simulate",
        "bare.py:5: uses the private checks._fmt",
        "stray.py: __all__ None does not name add_arguments, run",
        "stray.py: no function add_arguments(one argument)",
        "stray.py: no function run(one argument)",
        "missing: no module missing.py",
    ]


@pytest.mark.slow
def test_a_command_imports_only_its_own_module():
    """``fnnsmc-cg check`` imports ``fnnsmc_cg.cli.check`` and no other command module, and not python-control
    (slow to import); in a fresh interpreter, since this one may have imported everything already."""
    code = ("import contextlib, io, sys\n"
            "from fnnsmc_cg.cli import build_parser, main\n"
            "build_parser('check')\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    assert main(['check', '--list-models']) == 0\n"
            "print(sorted(m for m in sys.modules if m.startswith('fnnsmc_cg.cli.')))\n"
            "print('control' in sys.modules, 'fnnsmc_cg.linearize' in sys.modules)\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    assert out.stdout.splitlines() == ["['fnnsmc_cg.cli.check']", "False False"]
