"""``--n-sub N|auto`` and ``--Ts`` on the commands that integrate the plant (issue 22, items 4 and 7).

The stiff test arm ``tests/data/stiff_wrist.toml`` has a damped mode of 5000 1/s: one RK4 step of
1 ms is outside the stability region (h |lambda| = 5 > 2.785), three are inside with the margin.
"""
import json
from pathlib import Path

import numpy as np
import pytest

from symbolic.errors import ConfigError

from fnnsmc_cg.cli import main
from fnnsmc_cg.robot_formats import resolve_robot
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim import stiffness

STIFF = str(Path(__file__).resolve().parent / "data" / "stiff_wrist.toml")


def test_auto_picks_three_for_the_stiff_arm_and_one_for_the_paper_arm():
    assert stiffness.auto_n_sub(resolve_robot(STIFF), 1e-3) == 3
    for name in ("nominal", "payload", "disturbance"):      # the reproduction's plants: the default stays 1
        assert stiffness.auto_n_sub(get_scenario(name).plant(), 1e-3) == 1


def test_simulate_auto_prints_its_choice_and_runs(capsys, tmp_path):
    out_json = tmp_path / "r.json"
    rc = main(["simulate", "--controller", "pid", "--robot", STIFF, "--duration", "0.2", "--json", str(out_json)])
    out, err = capsys.readouterr()
    assert rc == 0 and err == ""
    lines = out.splitlines()
    assert lines[0] == "stiff_wrist: 2 controlled joints: 1 (shoulder), 2 (wrist)"
    assert lines[1].startswith("n_sub = 3 (auto): plant RK4 sub-step h = Ts / n_sub = 0.001 / 3")
    assert "inside the stability region" in lines[1]
    doc = json.loads(out_json.read_text())
    assert doc["n_sub"] == 3 and doc["diverged"] is None


def test_simulate_given_n_sub_outside_the_region_warns_and_diverges(capsys):
    rc = main(["simulate", "--controller", "pid", "--robot", STIFF, "--duration", "0.2", "--n-sub", "1"])
    out, err = capsys.readouterr()
    warning = [ln for ln in err.splitlines() if "warning: --n-sub" in ln]
    assert len(warning) == 1     # (the closed-loop gate's line, if any, names loop:plant_rk4 too)
    assert all("loop:plant_rk4" in ln for ln in err.splitlines() if "closed-loop checks fail" in ln)
    assert warning[0].startswith("fnnsmc-cg simulate: warning: --n-sub 1: ") and "OUTSIDE it" in warning[0]
    assert "use n_sub >= 3" in warning[0]
    assert rc == 3 and "DIVERGED" in out              # what the warning said would happen


def test_given_n_sub_inside_the_region_is_quiet(capsys):
    rc = main(["simulate", "--controller", "pid", "--robot", STIFF, "--duration", "0.1", "--n-sub", "4"])
    out, err = capsys.readouterr()
    assert rc == 0 and err == "" and "n_sub = 4" in out and "(auto)" not in out


@pytest.mark.parametrize("value", ["0", "-1", "x", "1.5", "1001", "auto2"])
def test_bad_n_sub_is_one_line_exit_2(capsys, value):
    rc = None
    try:
        rc = main(["simulate", "--controller", "pid", "--n-sub", value])
    except SystemExit as e:
        rc = e.code
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and len(err.splitlines()) == 1 and "--n-sub" in err


def test_sweep_spec_carries_n_sub_and_Ts_to_the_batch():
    from fnnsmc_cg.sim import sweep
    spec = sweep.SweepSpec(controllers=("pid",), robot=STIFF, runs=1, duration=0.05, n_sub=3, Ts=2e-3)
    ro = sweep.rollout_for("pid", spec)
    assert ro.n_sub == 3 and ro.Ts == 2e-3 and ro.N == 25
    with pytest.raises(ConfigError, match="^n_sub"):
        sweep.SweepSpec(controllers=("pid",), runs=1, n_sub=0)
    with pytest.raises(ConfigError, match="^Ts"):
        sweep.SweepSpec(controllers=("pid",), runs=1, Ts=-1.0)


# -- --Ts: the run-time parameter -------------------------------------------------------------------

def test_simulate_Ts_is_the_run_time_parameter(capsys, tmp_path):
    out_json = tmp_path / "r.json"
    assert main(["simulate", "--controller", "pid", "--duration", "0.1", "--Ts", "0.002", "--json",
                 str(out_json)]) == 0
    doc = json.loads(out_json.read_text())
    assert doc["Ts"] == 0.002 and doc["samples"] == 50
    # the same run through the API: the default controller, its params vector with Ts (nothing rebuilt)
    from fnnsmc_cg.presets import controller_for
    from fnnsmc_cg.sim.metrics import compute_metrics
    from fnnsmc_cg.sim.simulate import simulate
    ctrl = controller_for("pid")
    r = simulate(ctrl, "nominal", duration=0.1, params=ctrl.param_vector(Ts=0.002))
    assert compute_metrics(r).to_dict()["rms_error"] == doc["metrics"]["rms_error"]
    r1 = simulate(ctrl, "nominal", duration=0.1)
    assert not np.allclose(compute_metrics(r1).rms_error, compute_metrics(r).rms_error)


@pytest.mark.parametrize("value", ["0", "-0.001", "nan", "inf", "0.2"])
@pytest.mark.parametrize("command", [["simulate", "--controller", "pid"],
                                     pytest.param(["linearize"], marks=pytest.mark.slow),  # imports python-control
                                     ["check"],
                                     ["codegen", "--preset", "pid", "--out", "OUT"],
                                     ["sweep", "--controller", "pid", "--runs", "1", "--out", "OUT"]])
def test_bad_Ts_is_one_line_exit_2(capsys, tmp_path, command, value):
    argv = [str(tmp_path / "o") if a == "OUT" else a for a in command] + ["--Ts", value]
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1 and "--Ts: expected a sample time in [1e-06, 0.1] s" in err


def test_af_Ts_above_its_filter_constant_is_refused_by_the_controller():
    # AF's step needs Ts <= T_f (0.2 s, above the CLI's MAX_TS): the controller's own constraint, named --Ts
    from fnnsmc_cg.cli import sample_params
    from fnnsmc_cg.presets import controller_for
    ctrl = controller_for("af")
    assert sample_params(ctrl, 0.05)[ctrl.param_index("Ts")] == 0.05
    assert sample_params(ctrl, None) is None
    with pytest.raises(ConfigError, match=r"^--Ts: "):
        sample_params(ctrl, 0.3)


def test_codegen_Ts_and_n_sub_in_the_bundle(capsys, tmp_path):
    from fnnsmc_cg import export
    b = export.build_bundle("pid", "double", Ts=0.002, n_sub=2)
    b0 = export.build_bundle("pid", "double")
    assert b.files != b0.files
    assert export.build_bundle("pid", "double", Ts=None, n_sub=None).files == b0.files   # defaults: unchanged
    header = next(text for name, text in b.files.items() if name.endswith(".h") and "0.002" in text)
    assert "0.002" in header
    rc = main(["codegen", "--Ts", "0.002", "--out", str(tmp_path / "all")])
    assert rc == 2 and "--Ts: goes with --preset or --robot" in capsys.readouterr().err


@pytest.mark.slow   # imports python-control
def test_linearize_Ts_keeps_the_gains(capsys, tmp_path):
    out_json = tmp_path / "l.json"
    assert main(["linearize", "--controller", "pid", "--discrete", "--Ts", "0.0012", "--json", str(out_json)]) == 0
    out = capsys.readouterr().out
    assert "Ts = 0.0012 s" in out and "controller Ts = 0.0012 s" in out
    doc = json.loads(out_json.read_text())
    assert doc["joint_labels"] == ["1 (joint1)", "2 (joint2)"]
    assert [m["label"] for m in doc["margins"]] == ["1 (joint1)", "2 (joint2)"]
    assert "joint 1 (joint1) [sampled]: GM up" in out and "joint 0" not in out
