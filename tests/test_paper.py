"""The main job `fnnsmc-cg paper`: its inputs, and one short end-to-end run (the claim logic: test_claims.py)."""
import contextlib
import csv
import json

import pytest

from fnnsmc_cg.report import claims, paper
from fnnsmc_cg import cli
from fnnsmc_cg.sim.metrics import METRIC_NAMES
from symbolic import paper_data
from symbolic.errors import ConfigError
from symbolic.jsonable import NONFINITE


def test_paper_reexports_the_claims():
    # run_paper's scenarios, controllers and claim logic are those of fnnsmc_cg.report.claims
    assert paper.evaluate_claims is claims.evaluate_claims and paper.Claim is claims.Claim
    assert (paper.SCENARIOS, paper.CONTROLLERS, paper.T_SWITCH) == (claims.SCENARIOS, claims.CONTROLLERS,
                                                                    paper_data.EXTRA_START)
    assert paper.THETA_W_STUDY[0] == paper_data.THETA_W


@pytest.mark.parametrize("duration", [2.0, paper_data.EXTRA_START, -1.0, float("nan"), float("inf"), "5", True])
def test_check_paper_duration(duration):
    # one message for every bad value: the disturbance experiment needs runs longer than its switch-on
    with pytest.raises(ConfigError, match=rf"duration: expected a time > {paper_data.EXTRA_START:g} s \(the "
                                          r"disturbance of Sec. IV.B starts at"):
        paper.check_paper_duration(duration)


def test_check_paper_duration_accepts():
    assert paper.check_paper_duration(None) is None and paper.check_paper_duration(4) == 4.0


@pytest.mark.slow
def test_paper_end_to_end(tmp_path, monkeypatch):
    # the linearised section is tested on its own (tests/test_linearize_disturbance.py::
    # test_report_section_has_both_numbers), so it is a stub here: in this process (the background
    # process does not see monkeypatches), which also keeps the test off a second interpreter
    monkeypatch.setattr(paper, "_background", contextlib.contextmanager(lambda: (yield paper._Inline())))
    monkeypatch.setattr(paper, "_linear_job", lambda out, backend, duration: ("LINEAR-SECTION-STUB", 0.0))
    # the learning-rate study with the paper's Theta_w (the preset's own runs, reused) and one other
    # value: its rows and table are still built, with 6 of the job's 51 runs fewer
    study = paper.learning_rate_study
    monkeypatch.setattr(paper, "learning_rate_study", lambda **kw: study(paper.THETA_W_STUDY[:2], **kw))
    # the checks of the full compensation enter no claim (fnnsmc-cg check runs them: test_check_cli.py);
    # every other part is run, through the jobs the second process would have had
    parts = paper.check_parts("paper")
    monkeypatch.setattr(paper, "check_parts", lambda name: tuple(p for p in parts if p != "paper_lyapunov_full"))
    out = tmp_path / "out"
    code = cli.main(["paper", "--out", str(out), "--duration", "3.5"])
    assert code == 0
    for name in ("report.md", "metrics.csv", "metrics.json", "claims.json", "checks.json",
                 "fig_nominal.png", "fig_payload.png", "fig_disturbance.png", "fig_fnnsmc_internals.png",
                 "c/sim/main.c", "c/Makefile"):
        assert (out / name).is_file(), name
    found = json.loads((out / "claims.json").read_text())["claims"]
    assert [c["key"] for c in found] == list(claims.CLAIMS)
    assert all(isinstance(c["holds"], bool) and c["verdicts"] for c in found)
    # every claim states its conditions; every one has flip entries (searched, or analytic for the proofs)
    assert all(c["conditions"]["basis"] in ("simulation", "machine check") and c["flips"] for c in found)
    by = {c["key"]: c for c in found}
    assert by["payload_tracking"]["conditions"]["scenarios"]["payload"]["duration_s"] == 3.5
    assert {f["parameter"] for f in by["payload_tracking"]["flips"]} == {"payload"}
    assert all(f["text"].startswith(f["against"] + ":") for c in found for f in c["flips"])
    # metrics.json by the one JSON rule: numbers or "inf"/"-inf"/"nan", never null
    doc = json.loads((out / "metrics.json").read_text())
    values = [v for sc in doc["metrics"].values() for c in sc.values() for w in c.values() for vs in w.values()
              for v in vs]
    assert len(values) == 3 * 4 * 2 * len(METRIC_NAMES) * 2
    assert all(isinstance(v, float) or v in NONFINITE for v in values)
    assert doc["settings"]["window"] == [0.0, None]
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    # 3 scenarios x 4 controllers x 2 windows (whole run, t >= 3 s) x metrics x 2 joints
    assert len(rows) == 3 * 4 * 2 * len(METRIC_NAMES) * 2
    report = (out / "report.md").read_text()
    assert "## Claims of the paper" in report and "learning rate" in report
    assert "### Conditions and flips" in report and "| payload_tracking | `payload` (payload 2 kg per link" in report
    assert report.count("| FNN-SMC, Theta_w = ") == 2 and "Theta_w = 10 (paper)" in report
    assert "## The robust term (20) as printed, in simulation" in report
    assert report.count("not reproduced") + report.count("**holds**") >= len(found)
    assert "lyapunov_printed_robust_term" in report  # the failing proof step is listed
    assert "## Linearised analysis (python-control)\n\nLINEAR-SECTION-STUB" in report
    import re
    for link in re.findall(r"\]\(([^)]+\.png)\)", report):  # every linked figure exists
        assert (out / link).is_file(), link


def test_cli_paper_no_flips_reaches_run_paper(monkeypatch, tmp_path):
    from types import SimpleNamespace

    seen = []
    fake = SimpleNamespace(n_files=0, out=tmp_path, timings={"total": 0.0}, claims=[], metrics={})
    monkeypatch.setattr(paper, "run_paper", lambda *a, **k: seen.append(k["flips"]) or fake)
    assert cli.main(["paper", "--out", str(tmp_path), "--no-flips"]) == 0
    assert cli.main(["paper", "--out", str(tmp_path)]) == 0
    assert seen == [False, True]


def test_paper_bad_duration(capsys):
    assert cli.main(["paper", "--duration", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"duration: expected a time > {paper_data.EXTRA_START:g} s" in err


def test_paper_bad_backend(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["paper", "--backend", "numpy"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "invalid choice: 'numpy'" in err


def test_paper_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert cli.main(["paper", "--out", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "out: expected a directory" in err


def test_cli_paper_exits_3_with_one_line_when_a_run_diverged(monkeypatch, capsys, tmp_path):
    """A diverged run of the comparison is a result (report column), and the exit code says so."""
    from types import SimpleNamespace

    from fnnsmc_cg.cli import paper as paper_cli
    from fnnsmc_cg.report import paper
    from fnnsmc_cg.sim.simulate import EXIT_DIVERGED
    ok = SimpleNamespace(diverged=None)
    bad = SimpleNamespace(diverged={"t": 0.25, "reason": "non-finite", "signal": "q"})
    fake = SimpleNamespace(n_files=0, out=tmp_path, timings={"total": 0.0}, claims=[],
                           metrics={("nominal", "pid", None): ok, ("payload", "af", None): bad,
                                    ("payload", "af", (3.0, None)): bad})
    monkeypatch.setattr(paper, "run_paper", lambda *a, **k: fake)
    args = SimpleNamespace(out=str(tmp_path), backend="c", duration=None)
    assert paper_cli.run(args) == EXIT_DIVERGED == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["fnnsmc-cg paper: 1 run(s) diverged, first AF in payload at t = 0.25 s (report.md, column diverged)"]
    fake.metrics.pop(("payload", "af", None))
    fake.metrics.pop(("payload", "af", (3.0, None)))
    assert paper_cli.run(args) == 0


def test_a_job_not_started_is_taken_back_and_a_running_one_is_not():
    """The main process runs here what the second one has not started (paper._Job); same result either way."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    gate = threading.Event()
    with ThreadPoolExecutor(max_workers=1) as pool:
        busy = paper._Job(pool, gate.wait, 30.0)         # the worker's only thread waits on the gate
        queued = paper._Job(pool, lambda x: (threading.get_ident(), 2 * x), 21)
        failing = paper._Job(pool, lambda: 1 / 0)
        assert queued.take_back() and queued.result() == (threading.get_ident(), 42)  # ran in this thread
        with pytest.raises(ZeroDivisionError):
            failing.take_back()                          # its error is raised here, as result() would
        assert not busy.take_back()                      # running: left to the worker
        gate.set()
        assert busy.result() is True
    inline = paper._Job(paper._Inline(), lambda x: x + 1, 1)  # one core: done when submitted
    assert not inline.take_back() and inline.result() == 2


def test_the_figure_jobs_arguments_go_to_the_second_process_by_pickle(tmp_path):
    """What _Job submits to the spawned process is pickled: the figure jobs carry the runs themselves."""
    import pickle

    import numpy as np

    from fnnsmc_cg.sim.simulate import simulate
    res = simulate("pid", "nominal", backend="vm", duration=0.1)
    run = paper.PaperRun(out=tmp_path, results={(sc, c): res for sc in paper.SCENARIOS for c in paper.CONTROLLERS})
    specs = paper._figure_specs(run)
    assert [s[0] for s in specs] == [str(tmp_path / f"fig_{sc}.png") for sc in paper.SCENARIOS] + [
        str(tmp_path / "fig_fnnsmc_internals.png")]
    for spec in specs:
        back = pickle.loads(pickle.dumps((paper._figure_job, *spec)))
        assert back[0] is paper._figure_job and back[1:3] == spec[:2] and back[4:] == spec[3:]
        np.testing.assert_array_equal(back[3][0].tau, res.tau)   # the run's data, bit for bit
    assert pickle.loads(pickle.dumps((paper._check_job, "model")))[0] is paper._check_job
