"""MuJoCo as an independent plant (:mod:`fnnsmc_cg.sim.mujoco_plant`): the same arm in MuJoCo, closed
by the compiled controller step, equals the toolkit's closed loop to 1e-9 without Coulomb friction.

The tests that need MuJoCo skip when it is not installed (optional extra ``fnnsmc-cg[mujoco]``);
the import and the missing-extra message are tested without it.
"""
from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from symbolic.errors import CompilerError, ConfigError
from symbolic.model.robot import Friction, RobotModel, from_chain, planar_arm

from fnnsmc_cg.cli import main
from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.robot_formats import resolve_robot
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim import mujoco_plant as mp
from fnnsmc_cg.sim import simulate as simulation
from fnnsmc_cg.sim import sweep

ROOT = Path(__file__).resolve().parents[1]

#: Closed-loop equality of the two plants without Coulomb friction [rad, N m]: the same RK4 on the
#: same equations, so rounding only (measured <= 1e-13 rad on these runs); 1e-9 leaves room for
#: another libm or MuJoCo build, and is far below any modelling difference (damping off: > 1e-4).
ATOL_Q = 1e-9
#: The torque of the two loops [N m]: the FNN-SMC's gains (tens to hundreds) amplify the rounding.
ATOL_TAU = 1e-6


def need_mujoco():
    return pytest.importorskip("mujoco", reason="MuJoCo is an optional extra: pip install fnnsmc-cg[mujoco]")


def paper_case(viscous=(0.3, 0.2), scenario="disturbance"):
    """The paper arm without Coulomb friction, with viscous damping, in a scenario with a disturbance."""
    sc = replace(get_scenario(scenario), coulomb=(0.0, 0.0), viscous=viscous)
    return controller_for("fnnsmc"), sc, None


def ur5_case(armature=0.05, viscous=0.4):
    """The shipped UR5 with an armature and viscous damping on every joint, on the sine reference."""
    arm = resolve_robot("ur5")
    chain = arm.chain
    chain = replace(chain, joints=tuple(replace(j, armature=armature) for j in chain.joints))
    plant = from_chain(chain, friction={"coulomb": [0.0] * 6, "viscous": [viscous] * 6}, name="ur5_arm")
    sc = replace(get_scenario("sine", robot="ur5"), robot=None, coulomb=None, viscous=None, friction_model=None)
    return controller_for("fnnsmc", "ur5"), sc, plant


def full_inertia(mujoco, m, d) -> np.ndarray:
    """MuJoCo's dense M(q): ``mj_fullM(m, d, dst)`` in MuJoCo 4, ``mj_fullM(m, dst, d.qM)`` in 3."""
    M = np.zeros((m.nv, m.nv))
    if hasattr(d, "qM"):
        mujoco.mj_fullM(m, M, d.qM)
    else:
        mujoco.mj_fullM(m, d, M)
    return M


# -- without MuJoCo -------------------------------------------------------------------------------

@pytest.mark.slow
def test_importing_the_toolkit_never_imports_mujoco():
    code = ("import sys, fnnsmc_cg, fnnsmc_cg.cli, fnnsmc_cg.cli.simulate, fnnsmc_cg.cli.sweep, "
            "fnnsmc_cg.sim.sweep, fnnsmc_cg.sim.mujoco_plant; print('mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("argv", [
    ["simulate", "--controller", "pid", "--plant", "mujoco"],
    ["sweep", "--controller", "pid", "--runs", "1", "--plant", "mujoco", "--out", "OUT", "--no-plot"],
])
def test_missing_extra_is_one_line_naming_the_pip_command(monkeypatch, capsys, tmp_path, argv):
    monkeypatch.setitem(sys.modules, "mujoco", None)        # import mujoco -> ImportError
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and mp.MUJOCO_EXTRA in err[0], err


def test_missing_extra_in_the_api(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ImportError, match=r"pip install 'mujoco>=3\.3'"):
        mp.simulate("pid", "nominal", duration=0.01)


def test_a_model_without_a_chain_is_refused():
    import casadi as ca
    q, qd = ca.SX.sym("q", 1), ca.SX.sym("qd", 1)
    model = RobotModel.from_expressions(q, qd, ca.SX(ca.DM([[2.0]])), name="typed")
    with pytest.raises(ConfigError, match="chain"):
        mp.mjcf(model, 1e-3)
    with pytest.raises(ConfigError, match="timestep"):
        mp.mjcf(resolve_robot("ur5"), 0.0)


def test_mjcf_maps_damping_friction_armature_and_point_masses():
    _, _, plant = ur5_case(armature=0.05, viscous=0.4)
    text = mp.mjcf(plant.with_friction(Friction((1.5,) * 6, (0.4,) * 6)), 5e-4)
    assert text.count('armature="0.05"') == 6 and text.count('damping="0.4"') == 6
    assert text.count('frictionloss="1.5"') == 6 and 'integrator="RK4"' in text and 'timestep="0.0005"' in text
    assert "frictionloss" not in mp.mjcf(plant, 5e-4, friction=False)
    # the paper arm's point masses: a zero inertia tensor becomes MIN_INERTIA on each axis
    paper = get_scenario("nominal").plant()
    assert f'fullinertia="{mp.MIN_INERTIA!r} {mp.MIN_INERTIA!r} {mp.MIN_INERTIA!r} 0.0 0.0 0.0"' in mp.mjcf(paper, 1e-3)


def test_sweep_spec_refuses_an_unknown_plant():
    with pytest.raises(ConfigError, match="plant"):
        sweep.SweepSpec(controllers=("pid",), runs=1, plant="bullet")


# -- with MuJoCo ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_mass_matrix_and_bias_equal_the_toolkit_model():
    """MuJoCo's M(q) (mj_fullM) and its bias forces (C qdot + G + damping) equal the toolkit model's
    at random states: the inertials, the armature, the damping and gravity are mapped."""
    mujoco = need_mujoco()
    rng = np.random.default_rng(3)
    for _, _, plant in (ur5_case(), (None, None, get_scenario("nominal").plant().with_friction(
            Friction((0.0, 0.0), (0.3, 0.2))))):
        m = mp.load_model(plant, 1e-3)
        d = mujoco.MjData(m)
        n = plant.n
        for _ in range(3):
            q, qd = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
            d.qpos[:], d.qvel[:] = q, qd
            mujoco.mj_forward(m, d)
            M = full_inertia(mujoco, m, d)
            # MIN_INERTIA on the paper arm's point masses: 1e-12 relative
            np.testing.assert_allclose(M, plant.eval_M(q), rtol=0, atol=1e-10)
            bias = d.qfrc_bias - d.qfrc_passive
            expect = plant.eval_C(q, qd) @ qd + plant.eval_G(q) + plant.eval_F(qd)
            np.testing.assert_allclose(bias, expect, rtol=0, atol=1e-9)


@pytest.mark.parametrize("case", [paper_case, pytest.param(ur5_case, marks=pytest.mark.slow)], ids=["paper_arm", "ur5"])
def test_closed_loop_equals_the_toolkit_plant_without_coulomb_friction(case):
    need_mujoco()
    ctrl, sc, plant = case()
    dur = 1.0 if plant is None else 0.4
    kw = {} if plant is None else {"plant": plant}
    a = simulation.simulate(ctrl, sc, duration=dur, **kw)
    b = mp.simulate(ctrl, sc, duration=dur, **kw)
    assert b.backend == "mujoco+c" and b.n_samples == a.n_samples and b.diverged is None
    assert float(np.ptp(a.q, axis=0).min()) > 1e-3           # the arm moves
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=ATOL_Q)
    np.testing.assert_allclose(b.qdot, a.qdot, rtol=0, atol=1e3 * ATOL_Q)
    np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=ATOL_TAU)
    np.testing.assert_allclose(b.q_des, a.q_des, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.x_final, a.x_final, rtol=0, atol=1e3 * ATOL_Q)
    np.testing.assert_allclose(b.state_final, a.state_final, rtol=1e-6, atol=1e-6)


@pytest.mark.slow
def test_closed_loop_equals_the_toolkit_plant_on_a_urdf_arm():
    """The UR5 of tests/data/ur5.urdf (the URDF front end's chain) with viscous damping, PID."""
    need_mujoco()
    pytest.importorskip("yourdfpy", reason="the URDF parser is an optional extra: pip install fnnsmc-cg[urdf]")
    path = str(ROOT / "tests" / "data" / "ur5.urdf")
    sc = get_scenario("sine", robot=path)
    sc = replace(sc, coulomb=(0.0,) * sc.n, viscous=(0.5,) * sc.n, friction_model="sign")
    ctrl = controller_for("pid", path)
    a = simulation.simulate(ctrl, sc, duration=0.3)
    b = mp.simulate(ctrl, sc, duration=0.3)
    assert float(np.ptp(a.q, axis=0).min()) > 1e-3
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=ATOL_Q)


@pytest.mark.parametrize("mutation", ["damping", "coulomb", "disturbance"])
def test_the_equality_fails_when_the_plants_differ(mutation):
    """The equality test can fail: the toolkit's plant without the damping, or with the Coulomb
    friction MuJoCo then models as a friction loss, or MuJoCo without the disturbance, differs."""
    need_mujoco()
    ctrl, sc, _ = paper_case()
    if mutation == "damping":
        a = simulation.simulate(ctrl, replace(sc, viscous=(0.0, 0.0)), duration=0.5)
        b = mp.simulate(ctrl, sc, duration=0.5)
    elif mutation == "coulomb":
        sc_c = replace(sc, coulomb=(0.8, 0.5))
        a = simulation.simulate(ctrl, sc_c, duration=0.5)
        b = mp.simulate(ctrl, sc_c, duration=0.5)
    else:
        a = simulation.simulate(ctrl, replace(sc, disturbances=()), duration=0.5)
        b = mp.simulate(ctrl, sc, duration=0.5)
    assert np.abs(b.q - a.q).max() > 1e3 * ATOL_Q


def test_vm_step_and_chunks_give_the_same_run():
    need_mujoco()
    ctrl, sc, _ = paper_case()
    a = mp.simulate(ctrl, sc, duration=0.3)
    b = mp.simulate(ctrl, sc, duration=0.3, backend="vm", chunk=7)
    assert b.backend == "mujoco+vm"
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match="numpy"):
        mp.simulate(ctrl, sc, duration=0.1, backend="numpy")


def test_metrics_only_and_divergence_as_the_toolkit():
    need_mujoco()
    ctrl, sc, _ = paper_case()
    a = simulation.simulate(ctrl, sc, duration=0.5, torque_bound=60.0)
    b = mp.simulate(ctrl, sc, duration=0.5, torque_bound=60.0)
    assert a.diverged is not None and b.diverged == a.diverged and b.n_samples == a.n_samples
    np.testing.assert_allclose(b.state_final, a.state_final, rtol=1e-6, atol=1e-6)
    c = mp.simulate(ctrl, sc, duration=0.5, log=False)
    full = mp.simulate(ctrl, sc, duration=0.5)
    from fnnsmc_cg.sim.metrics import compute_metrics
    np.testing.assert_allclose(compute_metrics(c).rms_error, compute_metrics(full).rms_error, rtol=1e-12)


@pytest.mark.slow
def test_cli_simulate_plant_mujoco(tmp_path, capsys):
    need_mujoco()
    js, jt, csv = tmp_path / "m.json", tmp_path / "t.json", tmp_path / "m.csv"
    args = ["simulate", "--controller", "pid", "--robot", "ur5", "--duration", "0.3"]
    assert main(args + ["--plant", "mujoco", "--json", str(js), "--csv", str(csv)]) == 0
    assert "backend mujoco+c" in capsys.readouterr().out
    assert main(args + ["--json", str(jt)]) == 0
    m, t = json.loads(js.read_text()), json.loads(jt.read_text())
    assert m["plant"] == "mujoco" and t["plant"] == "toolkit" and m["samples"] == t["samples"] == 300
    # the shipped UR5 has no friction: the same run
    for key in ("rms_error", "rms_torque", "max_error"):
        np.testing.assert_allclose(m["metrics"][key], t["metrics"][key], rtol=1e-7, atol=1e-12)
    assert csv.read_text().count("\n") == 301
    assert main(["simulate", "--controller", "pid", "--plant", "mujoco", "--backend", "numpy"]) == 2
    assert "numpy" in capsys.readouterr().err


@pytest.mark.slow
def test_sweep_plant_mujoco_is_deterministic_and_equals_the_toolkit_without_friction(tmp_path):
    need_mujoco()
    kw = dict(controllers=("pid",), runs=3, payload=(0.0, 2.0), friction_scale=(0.0, 0.0),
              disturbance_scale=(0.5, 1.5), q0_spread=0.1, seed=4, duration=0.4)
    spec_m = sweep.SweepSpec(**kw, plant="mujoco")
    a = sweep.run_sweep(spec_m, out=tmp_path / "a", plot=False, progress=False)
    b = sweep.run_sweep(spec_m, out=tmp_path / "b", plot=False, progress=False)
    t = sweep.run_sweep(sweep.SweepSpec(**kw), out=tmp_path / "t", plot=False, progress=False)
    assert a.csv_path.read_bytes() == b.csv_path.read_bytes()
    rows_m = a.csv_path.read_text().splitlines()
    rows_t = t.csv_path.read_text().splitlines()
    assert rows_m[0] == rows_t[0] and len(rows_m) == len(rows_t) == 4
    vm = np.array([[float(v) for v in r.split(",")[1:]] for r in rows_m[1:]])
    vt = np.array([[float(v) for v in r.split(",")[1:]] for r in rows_t[1:]])
    np.testing.assert_allclose(vm, vt, rtol=1e-7, atol=1e-10)
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["settings"]["plant"] == "mujoco"


def test_a_state_mujoco_resets_is_reported_as_a_divergence(tmp_path, monkeypatch):
    """MuJoCo resets the state when an acceleration exceeds 1e10 (its mjWARN_BADQACC) and goes on
    from q = 0: the run must stop there as non-finite, not go on from the reset state.  A paper-arm
    controller on a 1e-9 kg arm: its first torques give accelerations of about 1e11."""
    need_mujoco()
    monkeypatch.chdir(tmp_path)
    ctrl, sc, _ = paper_case(scenario="nominal")
    feather = planar_arm((1e-9, 1e-9), (1.0, 0.8), gravity=(0.0, -10.0), link="point")
    b = mp.simulate(ctrl, replace(sc, coulomb=None, viscous=None, friction_model=None, robot=None), duration=0.2,
                    plant=feather, error_bound=np.inf, torque_bound=np.inf)
    assert b.diverged is not None and b.diverged["reason"] == "non-finite", b.diverged
    assert b.n_samples < 200 and b.diverged["t"] == pytest.approx(b.n_samples * b.Ts)
    assert list(tmp_path.iterdir()) == []           # MuJoCo's warning did not write MUJOCO_LOG.TXT here


def test_sub_steps_are_mujoco_steps_of_ts_over_n_sub():
    """``n_sub`` RK4 sub-steps of the toolkit are ``n_sub`` MuJoCo steps of ``Ts / n_sub`` (a step
    of Ts, or one step per sample, would run three times the time, or a third of it)."""
    mujoco = need_mujoco()
    ctrl, sc, _ = paper_case()
    a = simulation.simulate(ctrl, sc, duration=0.3, n_sub=3)
    b = mp.simulate(ctrl, sc, duration=0.3, n_sub=3)
    assert b.n_sub == 3
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=ATOL_Q)
    assert mp.load_model(sc.plant(), ctrl.Ts / 3).opt.timestep == ctrl.Ts / 3
    assert mp.load_model(sc.plant(), 1e-3).opt.integrator == mujoco.mjtIntegrator.mjINT_RK4


def test_without_a_compiler_the_step_runs_in_the_vm_with_a_warning(monkeypatch, tmp_path):
    need_mujoco()
    from codegen.compile import CACHE_ENV, CC_ENV
    monkeypatch.setenv(CC_ENV, str(tmp_path / "no_such_cc"))
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    ctrl, sc, _ = paper_case()
    with pytest.warns(RuntimeWarning, match="CasADi VM"):
        res = mp.simulate(ctrl, sc, duration=0.05)
    assert res.backend == "mujoco+vm"
    with pytest.raises(CompilerError):
        mp.MujocoRollout(ctrl, sc, duration=0.05)


@pytest.mark.parametrize("options", [["--encoder", "4096"], ["--robot", "ur5", "--hard-stop"]])
def test_loop_effects_are_refused_not_dropped(options, capsys):
    """The MuJoCo loop has no sensing, actuation, model-error or hard-stop effects: refused in one line."""
    pytest.importorskip("mujoco")
    from fnnsmc_cg.cli import main
    rc = main(["simulate", "--controller", "pid", "--plant", "mujoco", "--duration", "0.01", *options])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "the MuJoCo plant runs without the scenario's" in err, err
