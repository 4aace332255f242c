"""The outputs rule (:mod:`symbolic.outputs`): atomic, one unit per command, ``-`` is stdout.

Issue 25: items 3 (``-``), 4 (a sweep whose runs all diverge is a result), 5 (sweep outputs
atomic, a bad output name found before any run) and 6 (a full disk leaves no partial file).
"""
from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fnnsmc_cg import cli
from fnnsmc_cg.sim import sweep
from fnnsmc_cg.sim.sweep import SweepResult, SweepSpec, plot_sweep
from symbolic import outputs
from symbolic.jsonable import write_json

ROOT = Path(__file__).resolve().parents[1]


def test_dash_is_standard_output_for_json_and_csv(capsys, tmp_path):
    assert write_json("-", {"a": [1, 2]}) == "-"
    assert json.loads(capsys.readouterr().out) == {"a": [1, 2]}
    assert not (tmp_path / "-").exists() and not Path("-").exists()
    rc = cli.main(["simulate", "--controller", "pid", "--backend", "vm", "--duration", "0.004", "--json", "-"])
    cap = capsys.readouterr()
    assert rc == 0
    doc = json.loads(cap.out)               # standard output holds the JSON alone: the table went to stderr
    assert doc["controller"] == "pid" and doc["samples"] == 4
    assert "rms_error" in cap.err
    rc = cli.main(["simulate", "--controller", "pid", "--backend", "vm", "--duration", "0.004", "--csv", "-"])
    lines = capsys.readouterr().out.splitlines()
    assert rc == 0 and lines[0].startswith("t,q[0],q[1],") and len(lines) == 5
    assert not Path("-").exists()


def test_together_commits_all_or_nothing(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.csv"
    a.write_text("old a\n")
    with pytest.raises(RuntimeError, match="boom"):
        with outputs.together():
            write_json(a, {"new": 1})
            with outputs.atomic_open(b, "w") as fh:
                fh.write("x\n")
            assert a.read_text() == "old a\n" and not b.exists()       # nothing renamed yet
            raise RuntimeError("boom")
    assert a.read_text() == "old a\n" and sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]
    with outputs.together():
        write_json(a, {"new": 1})
        write_json(a, {"new": 2})                                      # written twice: the later wins
        outputs.write_text(b, "x\n")
    assert json.loads(a.read_text()) == {"new": 2} and b.read_text() == "x\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.csv"]


def _fsize_limited(limit):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)       # a write past the limit fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


@pytest.mark.slow
def test_a_full_disk_leaves_no_partial_output(tmp_path):
    """``simulate --csv --json`` where the CSV cannot be written whole (a file size limit stands in
    for a full disk): one line naming --csv, exit 2, and neither file (the JSON was complete)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "fnnsmc_cg", "simulate", "--controller", "pid", "--backend", "vm",
           "--duration", "0.3", "--json", str(tmp_path / "r.json"), "--csv", str(tmp_path / "r.csv")]
    res = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
                         preexec_fn=_fsize_limited(20_000))
    assert res.returncode == 2, res.stderr
    assert res.stderr.count("\n") == 1 and "--csv" in res.stderr and "r.csv" in res.stderr, res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "a partial output was left"


def _all_diverged(runs=4, payload=None):
    nan = np.full(runs, np.inf)
    kept = {"pid": {"payload": np.zeros(runs), "diverged": np.ones(runs), "max_abs_error": nan,
                    "rms_error[0]": nan.copy(), "rms_error[1]": nan.copy()}}
    return SweepResult(spec=SweepSpec(("pid",), runs=runs, payload=payload), table={}, csv_path=None, json_path=None,
                       plot_path=None, elapsed=0.0, build_time=0.0, executor="x", per_run_metrics=kept)


@pytest.mark.slow
@pytest.mark.parametrize("payload", [None, (0.0, 5.0)], ids=["box", "vs-payload"])
def test_a_sweep_whose_runs_all_diverged_plots(tmp_path, payload):
    """Item 4: divergence is a result; the plot says so instead of failing on a log scale."""
    path = plot_sweep(_all_diverged(payload=payload), tmp_path / "sweep.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
    fig = plot_sweep(_all_diverged(payload=payload))
    assert all(ax.get_yscale() == "linear" and "every run diverged" in ax.texts[0].get_text()
               for ax in fig.get_axes())


def test_a_sweep_refuses_an_output_name_that_is_a_directory_before_any_run(tmp_path, monkeypatch):
    """Item 5: found before the sweep runs (no build, no run), one line, exit 2."""
    (tmp_path / "sweep.csv").mkdir()
    monkeypatch.setattr(sweep, "rollout_for", lambda *a, **k: pytest.fail("the sweep ran"))
    rc = cli.main(["sweep", "--controller", "pid", "--runs", "2", "--out", str(tmp_path), "--workers", "1"])
    assert rc == 2
    (tmp_path / "sweep.csv").rmdir()
    (tmp_path / "summary.json").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(outputs.ConfigError, match="is a symbolic link"):
        sweep.run_sweep(SweepSpec(("pid",), runs=2), out=tmp_path)


def test_an_interrupted_sweep_leaves_the_previous_files(tmp_path, monkeypatch):
    """Item 5: Ctrl-C during a second sweep into the same --out: the first sweep's files stay as
    they were and no file of the second is left (no partial sweep.csv beside the old summary)."""
    old = {name: f"old {name}\n" for name in sweep.OUTPUT_NAMES}
    for name, text in old.items():
        (tmp_path / name).write_text(text)

    class Interrupting:
        ctrl = type("C", (), {"n": 2})()

        def __getattr__(self, name):
            raise KeyboardInterrupt

    calls = []

    def rollout_for(c, spec):
        calls.append(c)
        return Interrupting()
    monkeypatch.setattr(sweep, "rollout_for", rollout_for)
    monkeypatch.setattr(sweep, "run_block", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(SweepSpec(("pid",), runs=2, duration=0.01), out=tmp_path, workers=1, plot=False)
    assert calls
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == old


@pytest.mark.slow
def test_a_full_cache_disk_is_named_and_falls_back_to_the_vm(tmp_path):
    """Item 6: the compiled backend with an empty cache on a full disk (a file size limit smaller
    than the loop's C source): one warning line naming the cache, the run in the VM, exit 0."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), FNNSMC_CACHE_DIR=str(tmp_path / "cache"))
    cmd = [sys.executable, "-m", "fnnsmc_cg", "simulate", "--controller", "pid", "--backend", "c",
           "--duration", "0.01"]
    res = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
                         preexec_fn=_fsize_limited(4_000))
    assert res.returncode == 0, res.stderr
    assert "backend vm" in res.stdout
    assert "Traceback" not in res.stderr and str(tmp_path / "cache") in res.stderr, res.stderr
    assert "File too large" in res.stderr
    left = [p for p in (tmp_path / "cache").rglob("*") if p.is_file()]
    records = [p for p in left if p.parent.name == "verification" and p.suffix == ".json"]
    assert left == records                  # no temporary left: only the gate's complete verification records
    assert all(json.loads(p.read_text())["results"] for p in records)


@pytest.mark.slow
def test_linearize_that_fails_at_its_fourth_figure_leaves_nothing(tmp_path, monkeypatch, capsys):
    """Item 6: ``linearize --plot-dir DIR --json F`` on a disk that fills at the 4th PNG left the JSON
    and 3 PNGs; now neither, and not the directory it made either (one line, exit 2)."""
    import errno
    from matplotlib.figure import Figure
    real, calls = Figure.savefig, []

    def filling(self, *args, **kw):
        calls.append(1)
        if len(calls) == 4:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, *args, **kw)
    monkeypatch.setattr(Figure, "savefig", filling)
    rc = cli.main(["linearize", "--plot-dir", str(tmp_path / "figs"), "--json", str(tmp_path / "lin.json")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "No space left on device" in err, err
    assert len(calls) == 4
    assert list(tmp_path.iterdir()) == []
