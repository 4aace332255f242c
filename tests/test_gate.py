"""The gate: check --strict, the one-line warnings of simulate and codegen, codegen --require-verified,
verification.json in a bundle, bad input before any work."""
from __future__ import annotations

import json

import pytest

from fnnsmc_cg import export
from fnnsmc_cg import loop_checks as lc
from fnnsmc_cg.cli import main
from symbolic.verify.checkresult import CheckResult

BAD = CheckResult("loop:plant_rk4", False, "sampled", figures={"h_lambda": 3.5, "n_sub": 1, "n_sub_needed": 2},
                  detail="outside")
GOOD = CheckResult("loop:sampled_stability", True, "sampled", figures={})


@pytest.fixture
def failing_gate(monkeypatch):
    """Every quick closed-loop check run by the gate returns one failed result."""
    monkeypatch.setattr(lc, "cached_loop_checks", lambda *a, **k: ([GOOD, BAD], "ab" * 32, False))


def test_exit_code_is_new():
    from fnnsmc_cg.cli import EXIT_BROKEN_PIPE, EXIT_INTERRUPTED, EXIT_USAGE
    from fnnsmc_cg.sim.simulate import EXIT_DIVERGED
    assert lc.EXIT_UNVERIFIED not in (0, EXIT_USAGE, EXIT_DIVERGED, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE)


def test_simulate_prints_one_line_and_keeps_its_exit_code(failing_gate, capsys):
    assert main(["simulate", "--controller", "pid", "--duration", "0.05", "--backend", "vm"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "closed-loop checks fail (1 of 2): loop:plant_rk4" in err[0]
    assert "needs n_sub >= 2" in err[0]


def test_simulate_quiet_when_the_checks_hold(monkeypatch, capsys):
    monkeypatch.setattr(lc, "cached_loop_checks", lambda *a, **k: ([GOOD], "ab" * 32, True))
    assert main(["simulate", "--controller", "pid", "--duration", "0.05", "--backend", "vm"]) == 0
    assert capsys.readouterr().err == ""


def test_codegen_require_verified_refuses(failing_gate, tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["codegen", "--preset", "pid", "--out", str(out), "--require-verified"]) == lc.EXIT_UNVERIFIED
    assert not out.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "refusing to write" in err[0]


def test_codegen_writes_the_record_and_the_banner(failing_gate, tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["codegen", "--preset", "pid", "--out", str(out)]) == 0
    doc = json.loads((out / export.VERIFICATION_FILE).read_text())
    assert doc["key"] == "ab" * 32 and doc["failed"] == ["loop:plant_rk4"] and not doc["all_hold"]
    head = (out / "controller" / "paper_pid.h").read_text().splitlines()[0]
    assert "FAILED loop:plant_rk4" in head and "held loop:sampled_stability" in head
    assert "warning: writing the bundle pid" in capsys.readouterr().err


@pytest.mark.slow
def test_bundle_record_is_the_real_checks(tmp_path, monkeypatch):
    """Without the stub: the record of the PID bundle holds the PID's own quick checks."""
    monkeypatch.setenv("FNNSMC_CACHE_DIR", str(tmp_path))
    b = export.build_bundle("pid", "double")
    doc = export.bundle_verification(b)
    assert [r["name"] for r in doc["results"]] == ["loop:sampled_stability", "loop:robustness", "loop:plant_rk4"]
    assert doc["all_hold"] and export.bundle_failures(b) == []
    assert doc["results"][0]["figures"]["max_stable_Ts"] == pytest.approx(1.3006e-3, rel=1e-3)
    from fnnsmc_cg.scenarios import get_scenario
    sc = get_scenario(export.BUNDLE_SCENARIO)
    # the record's key is exactly that controller's, plant's and parameters'
    assert doc["key"] == lc.verification_key(export.preset_controller("pid"), sc.plant(), sc)


@pytest.mark.slow
def test_check_strict(capsys):
    assert main(["check", "--robot", "planar3", "--samples", "16", "--controller", "pid", "--strict"]) == 0
    assert "loop:sampled_stability" in capsys.readouterr().out


def test_check_strict_fails_on_a_failed_result(monkeypatch, capsys):
    from fnnsmc_cg import checks
    monkeypatch.setattr(checks, "run_checks", lambda *a, **k: [GOOD, BAD])
    assert main(["check", "--robot", "planar3", "--strict"]) == lc.EXIT_UNVERIFIED
    assert main(["check", "--robot", "planar3"]) == 0


@pytest.mark.parametrize("argv, match", [
    (["check", "--controller", "nope"], "controller: expected one of"),
    (["check", "--robot", "nope", "--controller", "pid"], "robot: expected one of"),
])
def test_bad_input_one_line_exit_2(argv, match, monkeypatch, capsys):
    from fnnsmc_cg import checks
    monkeypatch.setattr(checks, "run_checks", lambda *a, **k: pytest.fail("work started before the check"))
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]


STIFF_TOML = """name = "stiff2"
label = "stiff 2-link"
description = "a planar 2-link arm whose light outer link has a large viscous damping (a gripper-like mode)"
gravity = [0.0, -9.81, 0.0]
convention = "standard"

[friction]
model = "sign"

[[dh]]
joint = "revolute"
d = 0.0
a = 0.5
alpha = 0.0
mass = 2.0
com = [-0.25, 0.0, 0.0]
inertia = [0.001, 0.04, 0.04]
viscous = 0.5
q_min = -2.5
q_max = 2.5

[[dh]]
joint = "revolute"
d = 0.0
a = 0.1
alpha = 0.0
mass = 0.05
com = [-0.05, 0.0, 0.0]
inertia = [0.00001, 0.00005, 0.00005]
viscous = 2.0
q_min = -2.5
q_max = 2.5
"""


@pytest.mark.slow
def test_an_arm_whose_default_gains_fail_end_to_end(tmp_path, monkeypatch, capsys):
    """No stub: a stiff arm at n_sub = 1 is reported by simulate's line, check --strict and the bundle."""
    monkeypatch.setenv("FNNSMC_CACHE_DIR", str(tmp_path / "cache"))
    arm = tmp_path / "stiff.toml"
    arm.write_text(STIFF_TOML)
    main(["simulate", "--robot", str(arm), "--controller", "pid", "--duration", "0.05", "--backend", "vm",
          "--n-sub", "1"])
    err = capsys.readouterr().err
    assert "closed-loop checks fail" in err and "loop:plant_rk4 (RK4 h |lambda|" in err
    out = tmp_path / "b"
    assert main(["codegen", "--robot", str(arm), "--controller", "pid", "--out", str(out), "--n-sub", "1",
                 "--require-verified"]) == lc.EXIT_UNVERIFIED
    assert not out.exists() and "refusing to write" in capsys.readouterr().err
    assert main(["codegen", "--robot", str(arm), "--controller", "pid", "--out", str(out), "--n-sub", "1"]) == 0
    head = next(out.glob("controller/*_pid.h")).read_text().splitlines()[0]
    assert "FAILED" in head and "loop:plant_rk4" in head
    assert "loop:plant_rk4" in json.loads((out / export.VERIFICATION_FILE).read_text())["failed"]
