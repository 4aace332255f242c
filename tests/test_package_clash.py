"""Another PyPI project's ``symbolic`` or ``codegen`` installed over this one's: ``import fnnsmc_cg``
fails with one line naming the other package, and the CLI says so in one line with exit code 2."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _fake(tmp_path: Path, name: str) -> Path:
    """A directory with another project's package ``name`` and its distribution metadata."""
    (tmp_path / name).mkdir()
    (tmp_path / name / "__init__.py").write_text("raise RuntimeError('the other project ran')\n")
    info = tmp_path / f"{name}_other-9.9.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}-other\nVersion: 9.9\n")
    (info / "top_level.txt").write_text(f"{name}\n")
    return tmp_path


def _run(code: str, path: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(path), str(ROOT)]))
    return subprocess.run([sys.executable, "-c", code], cwd=path, env=env, capture_output=True, text=True,
                          timeout=60, check=False)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["symbolic", "codegen"])
def test_clash_is_one_line_naming_the_other_package(tmp_path, name):
    r = _run("import fnnsmc_cg", _fake(tmp_path, name))
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("fnnsmc_cg.PackageClashError: fnnsmc-cg needs its own package")
    assert f"installed by the package '{name}-other'" in last
    assert f"pip uninstall {name}-other" in last
    assert "the other project ran" not in r.stderr   # the other package's code was never run


@pytest.mark.slow
def test_clash_on_the_cli_is_one_line_exit_2(tmp_path):
    r = _run("import sys; sys.argv = ['/usr/bin/fnnsmc-cg', 'check', '--list-models']\n"
             "from fnnsmc_cg.cli import main\nraise SystemExit(main())", _fake(tmp_path, "symbolic"))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("fnnsmc-cg: error: fnnsmc-cg needs its own package "
                                                             "'symbolic'")


@pytest.mark.slow
def test_no_clash_imports(tmp_path):
    r = _run("import fnnsmc_cg, symbolic, codegen; print(symbolic.__fnnsmc_cg__, codegen.__fnnsmc_cg__)", tmp_path)
    assert (r.returncode, r.stdout.strip()) == (0, "True True"), r.stderr
