"""The links rule (:mod:`symbolic.outputs`): a link we did not create is never followed or replaced.

Issue 25, item 3: a symlink planted where an output belongs (``sweep.csv``, ``--csv``, a
bundle's subdirectory, ``/dev/stdout``) made the toolkit overwrite a file outside ``--out`` or
replace the link.  Every writer goes through :mod:`symbolic.outputs` now; each is planted here.
"""
from __future__ import annotations

import numpy as np
import pytest

from codegen.bundle import Bundle
from fnnsmc_cg import cli
from fnnsmc_cg.sim.simulate import SimulationResult
from symbolic import outputs
from symbolic.errors import ConfigError
from symbolic.jsonable import write_json

LINK = r"is a symbolic link; an output( directory)? never follows or replaces a link it did not create"


@pytest.fixture
def planted(tmp_path):
    """``(out, victim)``: an output directory and a file outside it that a link will point to."""
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    return out, victim


def _untouched(victim, link):
    assert victim.read_text() == "precious\n"
    assert link.is_symlink()


def test_write_json_refuses_a_planted_link(planted):
    out, victim = planted
    link = out / "summary.json"
    link.symlink_to(victim)
    with pytest.raises(ConfigError, match=r"^path: '.*summary\.json' " + LINK):
        write_json(link, {"a": 1})
    _untouched(victim, link)
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]     # no temporary left


def test_write_csv_refuses_a_planted_link(planted, tmp_path):
    out, victim = planted
    link = out / "run.csv"
    link.symlink_to(victim)
    res = _tiny_result()
    with pytest.raises(ConfigError, match=LINK):
        res.write_csv(link)
    _untouched(victim, link)


def test_save_png_refuses_a_planted_link(planted):
    from matplotlib.figure import Figure
    from fnnsmc_cg.report.plots import save_png
    out, victim = planted
    link = out / "f.png"
    link.symlink_to(victim)
    fig = Figure(figsize=(1, 1))
    fig.subplots().plot([0, 1])
    with pytest.raises(ConfigError, match=LINK):
        save_png(fig, link, dpi=10)
    _untouched(victim, link)


def test_a_bundle_refuses_a_symlinked_output_directory_or_subdirectory(planted, tmp_path):
    out, victim = planted
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "paper").symlink_to(elsewhere)
    bundle = Bundle(controller="x", precision="double", files={"paper/double/Makefile": "all:\n", "top.c": "\n"})
    with pytest.raises(ConfigError, match=r"out: '.*out/paper' " + LINK):
        bundle.write(out)
    assert list(elsewhere.iterdir()) == []
    assert sorted(p.name for p in out.iterdir()) == ["paper"]             # nothing of its own left
    linked = tmp_path / "linked"
    linked.symlink_to(elsewhere)
    with pytest.raises(ConfigError, match=r"out: '.*linked' " + LINK):
        Bundle(controller="x", precision="double", files={"top.c": "\n"}).write(linked)
    assert list(elsewhere.iterdir()) == []


def test_the_cli_refuses_a_link_as_an_output_before_any_work(planted, capsys):
    out, victim = planted
    link = out / "run.json"
    link.symlink_to(victim)
    rc = cli.main(["simulate", "--controller", "pid", "--json", str(link)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "--json: " in err and "is a symbolic link" in err and "- for standard output" in err
    _untouched(victim, link)
    d = out / "d"
    d.symlink_to(out)
    rc = cli.main(["codegen", "--out", str(d)])
    err = capsys.readouterr().err
    assert rc == 2 and "--out: " in err and "is a symbolic link" in err


def test_dev_stdout_is_never_replaced(tmp_path, monkeypatch):
    """As root with stdout redirected, ``--json /dev/stdout`` replaced the system's link with a
    regular file.  A stand-in for /dev/stdout (a link to a regular file) is refused, kept."""
    target = tmp_path / "redirected"
    target.write_text("")
    dev = tmp_path / "dev"
    dev.mkdir()
    (dev / "stdout").symlink_to(target)
    with pytest.raises(ConfigError, match=LINK):
        write_json(dev / "stdout", {"a": 1})
    assert (dev / "stdout").is_symlink() and target.read_text() == ""


def test_output_subdir_refuses_links_and_files(tmp_path):
    root = tmp_path / "r"
    root.mkdir()
    assert outputs.output_subdir(root, "a/b") == root / "a" / "b"
    (root / "c").symlink_to(tmp_path)
    with pytest.raises(ConfigError, match=LINK):
        outputs.output_subdir(root, "c/x")
    (root / "f").write_text("")
    with pytest.raises(ConfigError, match=r"expected a directory, got the file"):
        outputs.output_subdir(root, "f/x")
    with pytest.raises(ConfigError, match=r"expected a relative path inside"):
        outputs.output_subdir(root, "../x")


def _tiny_result():
    """A SimulationResult of 3 samples on 1 joint (no simulation run)."""
    one = np.zeros((3, 1))
    return SimulationResult(t=np.array([0.0, 0.1, 0.2]), q=one, qdot=one, q_des=one, qdot_des=one, tau=one,
                            log=np.zeros((3, 0)), log_names=(), x_final=np.zeros(2), controller="c", scenario="s",
                            backend="vm", Ts=0.1, n_sub=1)
