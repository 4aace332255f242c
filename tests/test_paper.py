"""The main job `fnnsmc-cg paper`: claim logic on synthetic metrics, and one short end-to-end run."""
import csv
import json

import pytest

from fnnsmc_cg import cli, paper
from fnnsmc_cg.metrics import METRIC_NAMES, Metrics
from symbolic.checkresult import CheckResult


def _metrics(value, **overrides):
    fields = {name: (value, value) for name in METRIC_NAMES}
    fields.update({k: (v, v) for k, v in overrides.items()})
    return Metrics(**fields)


def _table(levels):
    """levels: controller -> error level; torques and chattering scale with the same level."""
    out = {}
    for sc in paper.SCENARIOS:
        for c in paper.CONTROLLERS:
            for w in (None, (paper.T_SWITCH, None)):
                lv = levels[c] * (2.0 if sc == "disturbance" and w is not None else 1.0)
                out[(sc, c, w)] = _metrics(lv, hf_energy_fraction=1e-4)
    return out


CHECKS = [CheckResult("lyapunov_printed_robust_term", False, "sampled", 10),
          CheckResult("lyapunov_corrected_robust_term", True, "exact"),
          CheckResult("printed_eq:Ks_bound", False, "exact", detail="Ks < d_e")]


def test_claims_hold_when_fnnsmc_is_best():
    claims = paper.evaluate_claims(_table({"pid": 1.0, "af": 0.5, "fnnsmc": 0.1, "smc": 0.2}), CHECKS)
    by = {c.key: c for c in claims}
    for key in ("faster_convergence", "better_tracking", "payload_tracking", "payload_torques",
                "disturbance_sensitivity", "disturbance_tracking", "chattering_removed"):
        assert by[key].holds, key
    assert not by["lyapunov_proof"].holds and not by["gain_condition"].holds


def test_claims_split_by_baseline():
    # AF better than FNN-SMC, PID worse: every comparative claim holds against PID only
    claims = paper.evaluate_claims(_table({"pid": 1.0, "af": 0.05, "fnnsmc": 0.1, "smc": 0.05}), CHECKS)
    by = {c.key: c for c in claims}
    for key in ("faster_convergence", "better_tracking", "payload_tracking", "disturbance_tracking"):
        assert by[key].verdicts == {"PID": True, "AF": False}, key
        assert not by[key].holds
    assert by["chattering_removed"].verdicts["(b) vs SMC (FNN off)"] is False


def test_ties_and_never_are_not_better():
    # equal errors, and "never settles" against "never settles", are no evidence of "better"/"faster"
    t = _table({"pid": 0.1, "af": 0.1, "fnnsmc": 0.1, "smc": 0.1})
    for key in list(t):
        if key[1] in ("pid", "fnnsmc") and key[0] == "nominal":
            t[key] = _metrics(0.1, settling_time=float("inf"), hf_energy_fraction=1e-4)
    by = {c.key: c for c in paper.evaluate_claims(t, CHECKS)}
    assert by["faster_convergence"].verdicts["PID"] is False
    assert by["better_tracking"].verdicts == {"PID": False, "AF": False}
    assert by["adaptation_improves"].holds is False
    assert by["chattering_removed"].verdicts["(b) vs SMC (FNN off)"] is False


def test_adaptation_threshold():
    # 5 % better than the ablation is not "effectively" (10 %) better; 20 % is
    by = {c.key: c for c in paper.evaluate_claims(_table({"pid": 1.0, "af": 1.0, "fnnsmc": 0.095, "smc": 0.1}), CHECKS)}
    assert not by["adaptation_improves"].holds
    by = {c.key: c for c in paper.evaluate_claims(_table({"pid": 1.0, "af": 1.0, "fnnsmc": 0.08, "smc": 0.1}), CHECKS)}
    assert by["adaptation_improves"].holds


def test_significance_threshold():
    # a factor of 1.5 is better but not "significantly" (factor 2) better
    claims = paper.evaluate_claims(_table({"pid": 0.15, "af": 0.15, "fnnsmc": 0.1, "smc": 0.2}), CHECKS)
    by = {c.key: c for c in claims}
    assert by["better_tracking"].holds and not by["payload_tracking"].holds


def test_paper_end_to_end(tmp_path):
    out = tmp_path / "out"
    code = cli.main(["paper", "--out", str(out), "--duration", "3.5"])
    assert code == 0
    for name in ("report.md", "metrics.csv", "metrics.json", "claims.json", "checks.json",
                 "fig_nominal.png", "fig_payload.png", "fig_disturbance.png", "fig_fnnsmc_internals.png",
                 "c/main.c", "c/Makefile"):
        assert (out / name).is_file(), name
    claims = json.loads((out / "claims.json").read_text())["claims"]
    keys = {c["key"] for c in claims}
    assert {"faster_convergence", "adaptation_improves", "payload_torques", "disturbance_sensitivity",
            "chattering_removed", "lyapunov_proof"} <= keys
    assert all(isinstance(c["holds"], bool) and c["verdicts"] for c in claims)
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    # 3 scenarios x 4 controllers x 2 windows (whole run, t >= 3 s) x metrics x 2 joints
    assert len(rows) == 3 * 4 * 2 * len(METRIC_NAMES) * 2
    report = (out / "report.md").read_text()
    assert "## Claims of the paper" in report and "learning rate" in report
    assert "## The robust term (20) as printed, in simulation" in report
    assert report.count("not reproduced") + report.count("**holds**") >= len(claims)
    assert "lyapunov_printed_robust_term" in report  # the failing proof step is listed
    import re
    for link in re.findall(r"\]\(([^)]+\.png)\)", report):  # every linked figure exists
        assert (out / link).is_file(), link


def test_paper_bad_duration(capsys):
    assert cli.main(["paper", "--duration", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "duration: expected a time > 3 s" in err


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
