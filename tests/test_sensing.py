"""Sensing, actuation and model-error effects of the closed loop (symbolic.control.sensing, estimator, mismatch)."""
from __future__ import annotations

import math
import shutil
import subprocess
from collections import deque

import casadi as ca
import numpy as np
import pytest

from fnnsmc_cg.cli import main as cli_main
from fnnsmc_cg.scenarios import get_scenario, scenario_from_dict
from fnnsmc_cg.sim.effects import Sensing, effects_from_dict
from fnnsmc_cg.sim.simulate import resolve_controller, simulate
from symbolic.control.closed_loop import closed_loop_sample
from symbolic.control.estimator import estimator_numpy, with_velocity_estimator
from symbolic.control.sensing import NOISE_BLOCK, LoopEffects, noise_block, noise_rows, quantise
from symbolic.errors import ConfigError
from symbolic.model.mismatch import with_model_error

SENSING = dict(encoder=[1024, 2048], noise=[1e-3, 5e-4], noise_seed=3, delay=[2, 1])
ACTUATION = dict(lag=[0.003, 0.0], delay=[0, 2], torque_step=[0.05, 0.1])


def _rms(r):
    return np.sqrt(np.mean((r.q_des - r.q) ** 2, axis=0))


def test_every_effect_off_is_the_ideal_loop_bit_for_bit():
    """Empty tables and all-zero settings: the same sample graph, the same run (c and vm)."""
    for backend in ("c", "vm"):
        r0 = simulate("pid", "nominal", backend=backend, duration=0.2)
        r1 = simulate("pid", "nominal", backend=backend, duration=0.2, sensing=dict(encoder=0, noise=0.0, delay=0),
                      actuation=dict(lag=0.0, delay=0, torque_step=0.0))
        assert r1.effects == {} and r1.controller == r0.controller
        for a in ("q", "qdot", "tau", "log", "x_final", "state_final"):
            assert np.array_equal(getattr(r0, a), getattr(r1, a)), a
    ctrl, sc = resolve_controller("pid"), get_scenario("nominal")
    args = (ctrl, sc.plant(), sc.reference_function(), sc.disturbance_function(), 1)
    f0, f1 = closed_loop_sample(*args), closed_loop_sample(*args, effects=LoopEffects(n=2))
    assert str(f0) == str(f1) and f0.n_instructions() == f1.n_instructions()


@pytest.mark.parametrize("kw", [
    dict(sensing=dict(SENSING, velocity="filter", velocity_time_constant=0.004), actuation=ACTUATION),
    dict(sensing=dict(encoder=4096, velocity="observer", velocity_bandwidth=150.0)),
    dict(sensing=dict(noise=1e-3, velocity="difference")),
    dict(actuation=dict(lag=0.002)),
], ids=["all", "observer", "difference", "lag"])
def test_compiled_loop_equals_the_vm_bit_for_bit(kw):
    rc = simulate("fnnsmc", "nominal", backend="c", duration=0.3, **kw)
    rv = simulate("fnnsmc", "nominal", backend="vm", duration=0.3, **kw)
    assert rc.backend == "c" and rv.backend == "vm" and rc.effects
    for a in ("q", "qdot", "tau", "log", "x_final", "state_final"):
        assert np.array_equal(getattr(rc, a), getattr(rv, a)), a
    ideal = simulate("fnnsmc", "nominal", backend="vm", duration=0.3)
    assert not np.array_equal(ideal.tau, rv.tau)            # the effects do something


def test_noise_is_the_same_whatever_the_chunk():
    kw = dict(sensing=dict(noise=1e-3, noise_seed=5), duration=0.35)
    a = simulate("pid", "nominal", backend="vm", chunk=100, **kw)
    b = simulate("pid", "nominal", backend="vm", chunk=1000, **kw)
    c = simulate("pid", "nominal", backend="c", chunk=130, **kw)
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.tau, c.tau)
    d = simulate("pid", "nominal", backend="vm", duration=0.35, sensing=dict(noise=1e-3, noise_seed=6))
    assert not np.array_equal(a.tau, d.tau)                 # the seed matters


def test_noise_rows_cross_block_boundaries():
    full = np.vstack([noise_block(9, b, 3) for b in range(3)])
    for a, m in ((0, 5), (NOISE_BLOCK - 2, 7), (NOISE_BLOCK + 13, 2 * NOISE_BLOCK - 20)):
        assert np.array_equal(noise_rows(9, a, m, 3), full[a:a + m])
    assert abs(full.std() - 1.0) < 0.05


def _reference_run(sensing: dict, actuation: dict, N: int):
    """An independent loop: the effects in NumPy, the controller step and the plant's forward
    Function called sample by sample, RK4 written out (module docstring of symbolic.control.sensing)."""
    ctrl, sc = resolve_controller("pid"), get_scenario("nominal")
    plant = sc.plant()
    Ts, n = ctrl.Ts, 2
    res = [2 * math.pi / c for c in sensing["encoder"]]
    std, dly = np.array(sensing["noise"]), sensing["delay"]
    lag, adly, step = actuation["lag"], actuation["delay"], actuation["torque_step"]
    w = noise_rows(sensing["noise_seed"], 0, N, n)
    x = sc.x0.copy()
    state = np.array(ctrl.x0, float)
    y0 = quantise(x[:n], res)
    bq = [deque([y0[i]] * dly[i]) for i in range(n)]
    bv = [deque([x[n + i]] * dly[i]) for i in range(n)]
    bu = [deque([0.0] * adly[i]) for i in range(n)]
    tl = np.zeros(n)
    fwd = plant.forward
    taus, qs = [], []
    for k in range(N):
        t = k * Ts
        qs.append(x[:n].copy())
        y = quantise(x[:n] + std * w[k], res)
        q_seen, v_seen = np.empty(n), np.empty(n)
        for i in range(n):
            if dly[i]:
                q_seen[i], v_seen[i] = bq[i].popleft(), bv[i].popleft()
                bq[i].append(y[i])
                bv[i].append(x[n + i])
            else:
                q_seen[i], v_seen[i] = y[i], x[n + i]
        qd, vd, ad = sc.reference_numpy(t)
        u, state, _ = ctrl.step(t, q_seen, v_seen, qd, vd, ad, state, ctrl.p0)
        u, state = np.array(u, float).ravel(), np.array(state, float).ravel()
        taus.append(u)
        app = np.empty(n)
        for i in range(n):
            ui = step[i] * math.floor(u[i] / step[i] + 0.5) if step[i] else u[i]
            if adly[i]:
                bu[i].append(ui)
                ui = bu[i].popleft()
            if lag[i]:
                a = math.exp(-Ts / lag[i])
                ui = a * tl[i] + (1 - a) * ui
                tl[i] = ui
            app[i] = ui

        def xdot(ts, xs):
            return np.concatenate([xs[n:], np.array(fwd(xs[:n], xs[n:], app, sc.disturbance_numpy(ts)),
                                                    float).ravel()])
        h = Ts
        k1 = xdot(t, x)
        k2 = xdot(t + h / 2, x + h / 2 * k1)
        k3 = xdot(t + h / 2, x + h / 2 * k2)
        k4 = xdot(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(qs), np.array(taus), x


def test_effects_equal_an_independent_loop():
    """The compiled loop against the effects written out in NumPy (tolerance 1e-9: the same
    operations evaluated by NumPy and the inlined SX graph differ at rounding level, 1e-16 here)."""
    N = 80
    q_ref, tau_ref, x_ref = _reference_run(SENSING, ACTUATION, N)
    r = simulate("pid", "nominal", backend="c", duration=N * 1e-3, sensing=SENSING, actuation=ACTUATION)
    np.testing.assert_allclose(r.q, q_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.tau, tau_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.x_final, x_ref, rtol=0, atol=1e-9)
    # a mutation of the reference (no actuator delay) is seen
    _, tau_m, _ = _reference_run(SENSING, dict(ACTUATION, delay=[0, 0]), N)
    assert np.abs(tau_m - r.tau).max() > 1e-3


@pytest.mark.parametrize("kind,c", [("difference", None), ("filter", 0.01), ("observer", 80.0)])
def test_estimator_step_matches_numpy_and_tracks_a_ramp(kind, c):
    ctrl = resolve_controller("pid")
    w = with_velocity_estimator(ctrl, kind, c)
    assert w.state_names[:ctrl.n_state] == ctrl.state_names and w.state_names[-1] == "vest_init"
    assert w.n_state == ctrl.n_state + 2 * ctrl.n + 1
    assert ("T_v" in w.param_names) == (kind == "filter") and ("omega_v" in w.param_names) == (kind == "observer")
    assert not w.missing_meanings()
    Ts = ctrl.Ts
    slope = np.array([0.3, -0.7])
    state = np.array(w.x0, float)
    mem = np.zeros(2 * ctrl.n + 1)
    inner = with_velocity_estimator  # noqa: F841 (the wrapper is the object under test)
    for k in range(400):
        y = 0.1 + slope * k * Ts
        v, mem = estimator_numpy(kind, c, Ts, y, mem)
        z = np.zeros(2)
        _, state, _ = w.step(k * Ts, y, 99.0 * np.ones(2), z, z, z, state, w.p0)   # qdot ignored
        state = np.array(state, float).ravel()
        np.testing.assert_allclose(state[ctrl.n_state:], mem, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(mem[ctrl.n:2 * ctrl.n] if kind != "difference" else v, slope, rtol=1e-6)
    ok = w.state_check(state, w.p0)
    assert float(ok) == 1.0
    bad = state.copy()
    bad[-2] = np.nan
    assert float(w.state_check(bad, w.p0)) == 0.0


def test_estimator_bad_input():
    ctrl = resolve_controller("pid")
    with pytest.raises(ConfigError, match="velocity: expected one of"):
        with_velocity_estimator(ctrl, "kalman")
    with pytest.raises(ConfigError, match="T_v: expected a finite number > 0"):
        with_velocity_estimator(ctrl, "filter", -1.0)
    assert with_velocity_estimator(ctrl, "exact") is ctrl


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")
def test_bundle_runs_the_simulated_estimator(tmp_path):
    """The bundle of a controller behind a filter: its main.c loop equals simulate() with that filter."""
    from codegen.bundle import write_bundle

    sc = get_scenario("nominal", duration=0.5)
    sen = Sensing(n=2, velocity="filter", velocity_time_constant=0.004)
    from dataclasses import replace
    sc = replace(sc, sensing=sen)
    from fnnsmc_cg.sim.effects import scenario_controller
    ctrl = scenario_controller(resolve_controller("pid"), sc)
    write_bundle(tmp_path, ctrl, sc.plant(), sc.reference_function(), sc.disturbance_function(), q0=sc.q0,
                 qdot0=sc.qdot0, duration=sc.duration, n_sub=1, precision="double", scenario=sc.name)
    h = (tmp_path / "controller" / f"{ctrl.name}.h").read_text()
    assert "velocity estimator" in h and "T_v" in h
    subprocess.run(["make", "--no-print-directory"], check=True, cwd=tmp_path, capture_output=True)
    subprocess.run(["build/sim", "build/trajectory.csv"], check=True, cwd=tmp_path, capture_output=True)
    rows = np.loadtxt(tmp_path / "build" / "trajectory.csv", delimiter=",", skiprows=1, max_rows=500)
    r = simulate("pid", sc, backend="vm")
    np.testing.assert_allclose(rows[:, 1:3], r.q, rtol=1e-9, atol=1e-9)
    ideal = simulate("pid", get_scenario("nominal", duration=0.5), backend="vm")
    assert np.abs(ideal.q - r.q).max() > 1e-6


def test_model_error_is_seeded_and_changes_the_plant():
    sc = get_scenario("nominal")
    arm = sc.plant()
    assert with_model_error(arm, 0.0, 0.0, 1) is arm
    a, b, c = with_model_error(arm, 0.2, 0.3, 1), with_model_error(arm, 0.2, 0.3, 1), with_model_error(arm, 0.2, 0.3, 2)
    q = [0.3, -0.4]
    assert np.array_equal(np.array(a.M(q)), np.array(b.M(q)))
    assert not np.array_equal(np.array(a.M(q)), np.array(c.M(q)))
    rel = np.abs(np.array(a.M(q)) / np.array(arm.M(q)) - 1)
    assert rel.max() > 1e-3 and rel.max() < 0.5
    assert a.friction.coulomb != arm.friction.coulomb
    assert all(abs(x / y - 1) <= 0.3 for x, y in zip(a.friction.coulomb, arm.friction.coulomb))
    r0 = simulate("fnnsmc", "nominal", backend="vm", duration=0.3)
    r1 = simulate("fnnsmc", "nominal", backend="vm", duration=0.3, model_error=dict(inertial=0.2, friction=0.3))
    assert r1.effects["model_error"]["inertial"] == 0.2 and not np.array_equal(r0.q, r1.q)


def test_scenario_tables_round_trip_and_refuse_bad_keys(tmp_path):
    base = get_scenario("nominal").to_dict()
    data = dict(base, sensing=dict(SENSING, velocity="filter", velocity_time_constant=0.005),
                actuation=ACTUATION, model_error=dict(inertial=0.1, seed=4), limits=dict(q_max=[2.0, 2.0]))
    sc = scenario_from_dict(data)
    assert sc.sensing.delay == (2, 1) and sc.actuation.torque_step == (0.05, 0.1) and sc.model_error.seed == 4
    p = tmp_path / "fx.toml"
    p.write_text(sc.to_toml())
    assert get_scenario(str(p)) == sc
    for table, key, value, match in (
            ("sensing", "encoder", -3, r"sensing\.encoder: expected a number >= 0"),
            ("sensing", "noise", math.inf, r"sensing\.noise: expected a finite number"),
            ("sensing", "velocity", "kalman", r"sensing\.velocity: expected one of"),
            ("sensing", "delay", 1.5, r"sensing\.delay: expected a whole number"),
            ("sensing", "bogus", 1, r"sensing\.bogus: unknown key"),
            ("actuation", "lag", [0.1], r"actuation\.lag: expected 2 entries"),
            ("model_error", "inertial", 1.0, r"model_error\.inertial: expected a relative error in \[0, 1\)"),
    ):
        with pytest.raises(ConfigError, match=match):
            effects_from_dict({table: {key: value}}, 2)


def test_bad_effects_in_simulate_and_the_cli(capsys):
    with pytest.raises(ConfigError, match=r"sensing\.delay: expected a delay shorter than the run \(50 samples\)"):
        simulate("pid", "nominal", backend="vm", duration=0.05, sensing=dict(delay=50))
    with pytest.raises(ConfigError, match=r"backend: 'numpy' does not model model_error"):
        simulate("pid", "nominal", backend="numpy", duration=0.05, model_error=dict(inertial=0.1))
    for argv, match in ((["--encoder", "-1"], "--encoder: expected a number >= 0"),
                        (["--noise", "nan"], "--noise: expected a finite number"),
                        (["--velocity", "kalman"], "--velocity: expected one of"),
                        (["--delay", "500"], "sensing.delay: expected a delay shorter than the run"),
                        (["--actuator-delay", "x"], "--actuator-delay: expected an integer"),
                        (["--model-error", "0.1:2"], "--model-error: expected a relative error")):
        rc = cli_main(["simulate", "--controller", "pid", "--duration", "0.1", *argv])
        err = capsys.readouterr().err
        assert rc == 2 and match in err and len(err.strip().splitlines()) == 1, (argv, err)


@pytest.mark.slow
def test_batch_with_effects_equals_simulate_and_noise_per_run():
    from dataclasses import replace

    from fnnsmc_cg.sim.batch import BatchRollout

    sc = replace(get_scenario("nominal", duration=0.3),
                 **effects_from_dict(dict(sensing=dict(SENSING, velocity="filter", velocity_time_constant=0.005),
                                          actuation=ACTUATION, model_error=dict(inertial=0.1)), 2))
    r = simulate("fnnsmc", sc, backend="c")
    for backend in ("c", "vm"):
        # the batch's plant is M0 + m (M1 - M0) (symbolic.model.plant_params): equal to rounding
        # (measured 3e-16 rad, 3e-14 N m), not bit for bit
        res = BatchRollout("fnnsmc", sc, backend=backend).run()
        np.testing.assert_allclose(res.tau[0], r.tau, rtol=0, atol=1e-9)
        np.testing.assert_allclose(res.q[0], r.q, rtol=0, atol=1e-12)
    br = BatchRollout("fnnsmc", sc, backend="c")
    res = br.run(theta=np.tile(br.theta0, (3, 1)), noise_keys=[3, (3, 1), 3], noise_scale=[1.0, 1.0, 0.0])
    np.testing.assert_allclose(res.tau[0], r.tau, rtol=0, atol=1e-9)
    assert np.abs(res.tau[1] - r.tau).max() > 1e-3
    zero = br.run(noise_scale=0.0)
    assert np.array_equal(zero.tau[0], res.tau[2])
    with pytest.raises(ConfigError, match="noise_keys: expected 3 keys"):
        br.run(theta=np.tile(br.theta0, (3, 1)), noise_keys=[1])
    with pytest.raises(ConfigError, match="the scenario has no measurement noise"):
        BatchRollout("pid", get_scenario("nominal", duration=0.05), backend="vm").run(noise_scale=2.0)


def test_sweep_with_noise_is_reproducible_and_refuses_a_scale_without_noise(tmp_path, capsys):
    argv = ["sweep", "--controller", "pid", "--runs", "3", "--duration", "0.2", "--workers", "1", "--no-plot",
            "--noise", "1e-3", "--encoder", "2048", "--noise-scale", "0.5:2"]
    assert cli_main(argv + ["--out", str(tmp_path / "a")]) == 0
    assert cli_main(argv + ["--out", str(tmp_path / "b")]) == 0
    a, b = (tmp_path / d / "sweep.csv" for d in "ab")
    assert a.read_bytes() == b.read_bytes()
    rows = a.read_text().splitlines()
    assert "noise_scale" in rows[0].split(",") and len({r.split(",")[11] for r in rows[1:]}) == 3
    capsys.readouterr()
    rc = cli_main(["sweep", "--controller", "pid", "--runs", "2", "--duration", "0.1", "--noise-scale", "0:2",
                   "--out", str(tmp_path / "c")])
    assert rc == 2 and "--noise-scale: the sweep has no measurement noise" in capsys.readouterr().err


@pytest.mark.slow
def test_model_error_keeps_the_bodies_physical():
    import warnings

    from symbolic.model.robot import RobotModelWarning
    from fnnsmc_cg.robot_formats import resolve_robot

    arm = resolve_robot("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RobotModelWarning)      # e.g. the triangle inequality of the moments
        for seed in range(4):
            bad = with_model_error(arm, 0.5, 0.5, seed)
    for b0, b1 in zip(arm.chain.bodies, bad.chain.bodies):
        w = np.linalg.eigvalsh(b1.inertia)
        assert w.min() >= -1e-12 and w[0] + w[1] >= w[2] - 1e-12
        assert abs(b1.mass / b0.mass - 1) <= 0.5


@pytest.mark.parametrize("ctrl", ["pid", "fnnsmc"])
@pytest.mark.parametrize("kw", [
    dict(sensing=dict(SENSING, velocity="filter", velocity_time_constant=0.004), actuation=ACTUATION),
    dict(sensing=dict(encoder=4096, velocity="observer", velocity_bandwidth=150.0)),
    dict(sensing=dict(velocity="difference"), limits=dict(q_max=[0.3, 1.0], q_min=[-0.3, -1.0], hard_stop=True)),
], ids=["all", "observer", "stop"])
def test_numpy_backend_models_the_effects_independently(ctrl, kw):
    """The NumPy twin (the effects written out around the NumPy controllers and arm) against the VM:
    tolerance 1e-9 (measured at most 3e-11 N m and 2e-12 rad over 0.6 s; independent code, the same
    formulas); a chunk of 250 samples crosses the noise blocks and the delay buffers."""
    rv = simulate(ctrl, "nominal", backend="vm", duration=0.6, **kw)
    rn = simulate(ctrl, "nominal", backend="numpy", duration=0.6, chunk=250, **kw)
    assert rn.backend == "numpy" and rn.effects == rv.effects
    np.testing.assert_allclose(rn.q, rv.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rn.tau, rv.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rn.state_final, rv.state_final, rtol=0, atol=1e-9)


def test_runtime_parameters_reach_the_estimator_and_the_lag():
    """With params=, Ts and T_v are inputs of the compiled loop: the defaults give the baked run bit
    for bit, another T_v another run (nothing compiled again for it)."""
    c = resolve_controller("pid")
    kw = dict(sensing=dict(encoder=4096, velocity="filter", velocity_time_constant=0.005),
              actuation=dict(lag=0.002), duration=0.2)
    baked = simulate(c, "nominal", **kw)
    given = simulate(c, "nominal", params=c.p0, **kw)            # the controller's own parameters: T_v appended
    assert np.array_equal(baked.tau, given.tau)
    assert given.controller.endswith("_filter")
    slow = simulate(c, "nominal", params=np.r_[c.p0, 0.02], **kw)
    assert np.abs(slow.tau - given.tau).max() > 1.0
    with pytest.raises(ConfigError, match=r"T_v = -1.0 is outside its valid range"):
        simulate(c, "nominal", params=np.r_[c.p0, -1.0], **kw)


def test_inline_floor_of_the_compiled_loop_is_the_vm_floor(tmp_path):
    """codegen.rollout inlines floor (the quantisers): exact for every double, the VM's value and sign."""
    from codegen.rollout import CompiledLoop, loop_source

    t, x, s, a = ca.SX.sym("t"), ca.SX.sym("x", 1), ca.SX.sym("s", 0), ca.SX.sym("a")
    f = ca.Function("rl_floor", [t, x, s, a], [x, s, ca.floor(a)])
    assert "fnnsmc_floor(" in loop_source(f, "rl_floor_loop") and " floor(" not in loop_source(f, "rl_floor_loop")
    vals = [np.nan, -0.0, 0.0, np.inf, -np.inf, 0.5, -0.5, 1 - 2 ** -53, -(1 - 2 ** -53), 2.0 ** 52 - 0.5,
            -(2.0 ** 52) + 0.5, 2.0 ** 52, 2.0 ** 53 + 2, -(2.0 ** 62), 1e300, -1e-300, 3.0, -3.0, -2.5, 7.999999]
    B = len(vals)
    loop = CompiledLoop(f, cache_dir=tmp_path)
    X, U = np.empty((B, 1, 1)), np.empty((B, 1, 1))
    loop(np.zeros(1), np.zeros((B, 1)), np.empty((B, 0)), [np.array(vals)[:, None].copy()], 0, X, np.empty((B, 0)),
         [U])
    for v, got in zip(vals, U[:, 0, 0]):
        want = float(f(0.0, 0.0, np.empty((0, 1)), v)[2])
        assert (np.isnan(got) and np.isnan(want)) or (got == want and np.signbit(got) == np.signbit(want)), (v, got)
        assert np.isnan(v) or got == np.floor(v)


def test_kept_noise_gives_the_first_run_again():
    from fnnsmc_cg.sim.simulate import forget_noise

    kw = dict(duration=0.25, sensing=dict(noise=[1e-3, 2e-3], noise_seed=11, encoder=2048))
    forget_noise()
    first = simulate("pid", "nominal", backend="c", **kw)
    again = simulate("pid", "nominal", backend="c", **kw)                       # from the kept numbers
    other = simulate("pid", "nominal", backend="c", **dict(kw, sensing=dict(kw["sensing"], noise_seed=12)))
    forget_noise()
    fresh = simulate("pid", "nominal", backend="c", **kw)
    assert np.array_equal(first.tau, again.tau) and np.array_equal(first.tau, fresh.tau)
    assert not np.array_equal(first.tau, other.tau)
