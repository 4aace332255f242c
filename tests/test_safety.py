"""The safety layer of every controller step (issue 12, item 2): torque saturation and rate limit,
anti-windup, the pause of integration and adaptation on a glitched sample, and the state check.

The fail-safe table of the issue, Python side (test_fail_safe_table): each case with what the
step gives.  One glitched sample (q[0] = 1e6) leaves the controller state as it was (tau_prev
aside), so from the next sample on the torque is, bit for bit, the torque of a controller that
never saw that sample (rate limit off); with a rate limit the glitch moves the torque by at most
dtau_max Ts and it rejoins within 2 samples.
"""
import dataclasses
import functools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fnnsmc_cg.sim import numpy_ref
from fnnsmc_cg import presets
from fnnsmc_cg.scenarios import get_scenario
from symbolic.control.controller import STATE_CHECK_RTOL, SafetyLimits, step_call
from symbolic.errors import ConfigError
from symbolic.model.robot import planar_arm

from test_params import KINDS, preset

K = 40          # samples of the recorded input sequences
K0 = 12         # the glitched sample


def _inputs(c, K=K, noise=1e-3, seed=0):
    """Inputs along the nominal reference (t, q, qdot, q_des, qdot_des, qddot_des): 0.01 rad off it, with
    measurement noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(K) * c.Ts
    qd, qdd, qddd = get_scenario("nominal").reference_numpy(t)
    return [(t[k], qd[k] + noise * rng.standard_normal(c.n) + 0.01, qdd[k] + noise * rng.standard_normal(c.n),
             qd[k], qdd[k], qddd[k]) for k in range(K)]


@functools.lru_cache(maxsize=None)
def _acc(c, K):
    return c.step.mapaccum(f"{c.name}_acc{K}", K, [6], [1])


def _run(c, seq, p=None, x0=None):
    """The step over the input sequence (one ``mapaccum`` call: the state fed back, the same arithmetic
    as calling the step K times): taus (K, n), states after each step (K, n_state), logs (K, n_log)."""
    x = c.x0 if x0 is None else x0
    cols = [np.column_stack([np.atleast_1d(inp[j]) for inp in seq]) for j in range(6)]
    tau, states, logs = _acc(c, len(seq))(*cols, x, c.p0 if p is None else p)
    return np.array(tau).T, np.array(states).T, np.array(logs).T


def _sat(c, logs):
    return logs[:, [c.log_index(f"sat[{i}]") for i in range(c.n)]]


def _learned(c):
    """State indices of everything but tau_prev (integrators, adaptive parameters, filters)."""
    return [i for i, nm in enumerate(c.state_names) if not nm.startswith("tau_prev[")]


@pytest.mark.parametrize("kind", KINDS)
def test_one_glitched_sample_leaves_the_learned_state_and_the_torque_returns_next_sample(kind):
    c = preset(kind)
    seq = _inputs(c)
    glitched = list(seq)
    q = seq[K0][1].copy()
    q[0] = 1e6
    glitched[K0] = (seq[K0][0], q) + seq[K0][2:]
    skipped = seq[:K0] + seq[K0 + 1:]
    tau_g, x_g, log_g = _run(c, glitched)
    tau_s, x_s, _ = _run(c, skipped)
    tau_u, _, log_u = _run(c, seq)
    keep = _learned(c)
    # the glitch: bounded torque, flagged, and the learned state exactly as before it
    assert np.all(np.abs(tau_g[K0]) <= presets.TAU_MAX)
    assert_allclose(x_g[K0, keep], x_g[K0 - 1, keep], rtol=0, atol=0)
    if kind != "af":   # AF's torque theta^T xi is bounded by theta_max = 150 < tau_max: paused by e_max, not saturated
        assert _sat(c, log_g)[K0, 0] == 1.0
    # from the next sample on: the controller that skipped the glitched sample, bit for bit
    assert_allclose(tau_g[K0 + 1:], tau_s[K0:], rtol=0, atol=0)
    assert_allclose(x_g[K0 + 1:, keep], x_s[K0:, keep], rtol=0, atol=0)
    # and the unglitched controller up to the one sample of integration and adaptation it skipped:
    # measured 5.9e-6 (PID), 1.8 (AF: gamma = 5e4 and its filter), 0.060 (FNN-SMC), 0.059 (SMC), 0 N m (CT, Ki = 0)
    gap = np.max(np.abs(tau_g[K0 + 1:] - tau_u[K0 + 1:]))
    assert gap < {"pid": 1e-4, "af": 3.0, "fnnsmc": 0.1, "smc": 0.1, "ct": 1e-12}[kind]
    if kind == "smc":      # no adaptation: exactly the skipped integration step P Ts s_k0 on every later sample
        s_k0 = log_u[K0, [c.log_index(f"s[{i}]") for i in range(c.n)]]
        P = c.p0[[c.param_index(f"P[{i}]") for i in range(c.n)]]
        assert_allclose(tau_u[K0 + 1:] - tau_g[K0 + 1:], np.tile(P * c.Ts * s_k0, (K - K0 - 1, 1)), rtol=1e-6,
                        atol=1e-9)
    assert not _sat(c, log_u).any()       # the defaults never bind on the reference


@pytest.mark.parametrize("kind", ["pid", "fnnsmc"])
def test_with_a_rate_limit_the_glitch_moves_the_torque_by_dtau_ts_and_is_off_the_limit_after_two_samples(kind):
    """The glitch's torque step is dtau_max Ts; the next sample is rate-limited back (and paused too),
    from the one after the law's torque is applied again: the skipped-sample controller's up to that
    second skipped integration step (measured 5e-6 N m PID, 0.054 N m FNN-SMC)."""
    c = preset(kind)
    D = 5000.0                                    # [N m/s]: 5 N m per sample
    seq = _inputs(c)
    q = seq[K0][1].copy()
    q[0] = 1e6
    glitched = seq[:K0] + [(seq[K0][0], q) + seq[K0][2:]] + seq[K0 + 1:]
    p = c.param_vector(dtau_max=D)
    x0 = c.x0.copy()
    x0[c.state_slice("tau_prev[")] = _run(c, seq[:1])[0][0]   # start at the first torque: no initial ramp
    tau_g, _, log_g = _run(c, glitched, p, x0)
    tau_s, _, log_s = _run(c, seq[:K0] + seq[K0 + 1:], p, x0)
    assert np.all(np.abs(np.diff(tau_g, axis=0)) <= D * c.Ts * (1 + 1e-12))
    assert _sat(c, log_g)[K0, 0] == 1.0 and abs(tau_g[K0, 0] - tau_g[K0 - 1, 0]) == pytest.approx(D * c.Ts)
    assert not _sat(c, log_g)[K0 + 2:].any() and not _sat(c, log_s)[1:].any()
    assert np.max(np.abs(tau_g[K0 + 2:] - tau_s[K0 + 1:])) < (1e-4 if kind == "pid" else 0.1)


def test_without_the_safety_layer_one_glitch_wrecks_sigma_for_good():
    """The issue's finding (sigma[0] = -5000 after q[0] = 1e6) with every limit off, and its fix."""
    c = preset("fnnsmc")
    seq = _inputs(c)
    q = seq[K0][1].copy()
    q[0] = 1e6
    glitched = seq[:K0] + [(seq[K0][0], q) + seq[K0][2:]] + seq[K0 + 1:]
    off = c.param_vector(tau_max=math.inf, e_max=math.inf, sigma_max=math.inf)
    tau_off, x_off, _ = _run(c, glitched, off)
    i = c.state_names.index("sigma[0]")
    assert x_off[K0, i] == pytest.approx(-5000.0, rel=1e-3)
    assert np.all(np.abs(tau_off[K0 + 1:, 0]) > 1e6)           # P sigma = -5e6 N m, every later sample
    tau_on, x_on, _ = _run(c, glitched)
    assert abs(x_on[K0, i]) < 1e-2 and np.all(np.abs(tau_on[K0 + 1:]) < 500.0)


@pytest.mark.parametrize("kind", KINDS)
def test_saturation_bounds_the_torque_and_flags_the_joint(kind):
    c = preset(kind)
    seq = _inputs(c, K=5)
    lim = 0.5 * np.min(np.abs(_run(c, seq)[0][:, 0]))            # half the smallest unlimited |tau_0|
    p = c.param_vector({"tau_max": [lim, 1e4]})
    tau, _, log = _run(c, seq, p)
    assert np.all(np.abs(tau[:, 0]) <= lim)
    assert_allclose(_sat(c, log)[:, 0], (np.abs(tau[:, 0]) == lim).astype(float), rtol=0, atol=0)
    assert np.any(_sat(c, log)[:, 0] == 1.0) and not np.any(_sat(c, log)[:, 1])


@pytest.mark.parametrize("kind", ["pid", "fnnsmc", "smc", "ct"])
def test_the_integrator_is_bounded_and_paused_while_saturated(kind):
    c = preset(kind)
    name = "int_e" if kind in ("pid", "ct") else "sigma"
    idx = [c.state_names.index(f"{name}[{i}]") for i in range(c.n)]
    seq = [(inp[0], inp[1] + 0.02) + inp[2:] for inp in _inputs(c, K=20)]   # 0.03 rad off: it integrates
    _, x, _ = _run(c, seq, c.param_vector({f"{name}_max": 1e-4}))
    assert np.all(np.abs(x[:, idx]) <= 1e-4) and np.any(np.abs(x[:, idx]) == 1e-4)
    tau, x2, log = _run(c, seq, c.param_vector(tau_max=1e-6))     # every sample saturates: never integrates
    assert np.all(_sat(c, log) == 1.0)
    assert_allclose(x2[:, idx], 0.0, rtol=0, atol=0)


@pytest.mark.parametrize("kind", KINDS)
def test_nan_input_propagates_to_the_torque_and_leaves_the_learned_state(kind):
    """NaN is never clamped into a plausible torque (the C wrapper's status check must see it)."""
    c = preset(kind)
    inp = list(_inputs(c, K=1)[0])
    inp[1] = np.array([math.nan] + [0.1] * (c.n - 1))
    tau, x, log = (np.array(v).ravel() for v in step_call(c, *inp, c.x0))
    assert math.isnan(tau[0]) and _sat(c, log[None, :])[0, 0] == 1.0
    assert_allclose(x[_learned(c)], c.x0[_learned(c)], rtol=0, atol=0)


@pytest.mark.parametrize("kind", ("fnnsmc", "af"))
@pytest.mark.parametrize("q0", [1e200, math.inf, -math.inf])
def test_paused_sample_keeps_the_learned_state_bit_for_bit_when_the_rates_overflow(kind, q0):
    """The adaptive laws' rates are gated by a select, not multiplied by 0: an inf or NaN rate of a
    glitched sample (|e| ~ 1e200 overflows s r^T and sqrt(s^T s)) still leaves W, delta, rho, sigma
    (AF: the consequents, z) exactly as they were, bits included."""
    c = preset(kind)
    inp = list(_inputs(c, K=1)[0])
    inp[1] = np.array([q0] + [0.1] * (c.n - 1))
    x0 = c.x0.copy()
    assert np.isfinite(c.p0[c.param_index("e_max[0]")])         # |e_0| > e_max_0: the sample is paused
    _, x, _ = (np.array(v).ravel() for v in step_call(c, *inp, x0))
    assert x[_learned(c)].tobytes() == x0[_learned(c)].tobytes()


def test_step_merges_equal_subexpressions():
    """M_R, C_R and G_R of the paper arm share their sin/cos nodes (casadi.cse in make_controller):
    4 trigonometric calls in the FNN-SMC step (sin and cos of q[1], cos of q[0] and of q[0] + q[1]),
    not the 24 of the matrices built one by one."""
    import casadi as ca

    f = preset("fnnsmc").step
    ops = [f.instruction_id(k) for k in range(f.n_instructions())]
    assert sum(op in (ca.OP_SIN, ca.OP_COS) for op in ops) == 4


def test_pairwise_sumsqr_and_the_tree_folds():
    """The state check's pairwise ||W||^2 against NumPy, and all_true/_any as trees on every 0/1 pattern."""
    import itertools

    import casadi as ca
    from symbolic.control.controller import all_true, _any, pairwise_sumsqr

    x = ca.SX.sym("x", 7)
    f = ca.Function("f", [x], [pairwise_sumsqr(x), all_true(x), _any(x)])
    v = np.random.default_rng(1).standard_normal(7) * 10.0
    assert_allclose(float(f(v)[0]), float(np.sum(v * v)), rtol=1e-15, atol=0)
    for bits in itertools.product((0.0, 1.0), repeat=7):
        _, a, o = (float(r) for r in f(np.array(bits)))
        assert (a, o) == (float(all(bits)), float(any(bits)))
    assert float(ca.Function("g", [], [pairwise_sumsqr(ca.SX(0, 1))])()["o0"]) == 0.0


def _check(c, x, p=None):
    return float(c.state_check(x, c.p0 if p is None else p))


def test_fail_safe_table():
    """The issue's cases on the paper FNN-SMC: what the step and the state check give."""
    c = preset("fnnsmc")
    p0, x0 = c.p0, c.x0
    aw = p0[c.param_index("alpha_w")]
    inp = _inputs(c, K=1)[0]
    W, sig = c.state_slice("W["), c.state_slice("sigma[")
    d, r = c.state_slice("delta["), c.state_slice("rho[")
    rows = {}
    # extreme q: saturated, flagged, learned state kept
    q = inp[1].copy()
    q[0] = 1e6
    tau, x, log = (np.array(v).ravel() for v in step_call(c, inp[0], q, *inp[2:], x0))
    rows["extreme q"] = (tau[0], log[c.log_index("sat[0]")])
    assert rows["extreme q"] == (-presets.TAU_MAX, 1.0)
    # out-of-range states: the check says 0
    bad = {}
    x = x0.copy(); x[W] = 707.0 / math.sqrt(W.stop - W.start); bad["||W|| = 707"] = x    # noqa: E702
    x = x0.copy(); x[r] = 0.0; bad["rho = 0"] = x                                       # noqa: E702
    x = x0.copy(); x[r.start] = -0.5; bad["rho < 0"] = x                                # noqa: E702
    x = x0.copy(); x[d.start] = 10.0; bad["delta outside its box"] = x                   # noqa: E702
    x = x0.copy(); x[sig.start] = 2.5; bad["|sigma| > sigma_max"] = x                  # noqa: E702
    x = x0.copy(); x[c.state_names.index("tau_prev[0]")] = math.inf; bad["tau_prev = inf"] = x   # noqa: E702
    x = x0.copy(); x[W.start] = math.nan; bad["NaN weight"] = x                          # noqa: E702
    for case, x in bad.items():
        assert _check(c, x) == 0.0, case
    assert _check(c, x0) == 1.0
    # ||W|| on the bound, plus rounding within STATE_CHECK_RTOL, passes
    x = x0.copy()
    x[W] = aw / math.sqrt(W.stop - W.start) * (1 + 0.4 * STATE_CHECK_RTOL)
    assert _check(c, x) == 1.0
    # a bad parameter: its own error naming it (the C status is the C side's)
    with pytest.raises(ConfigError, match=r"rho_min = -1\.0 is outside its valid range \[1e-06, inf\)"):
        c.param_vector(rho_min=-1.0)


@pytest.mark.parametrize("kind", KINDS)
def test_the_state_stays_in_range_over_a_run_and_the_check_follows_the_params(kind):
    c = preset(kind)
    _, x, _ = _run(c, _inputs(c, K=20, noise=0.3))
    assert all(_check(c, xk) == 1.0 for xk in x)
    assert _check(c, c.x0) == 1.0


def test_state_check_of_the_other_controllers():
    pid, af, ct = preset("pid"), preset("af"), preset("ct")
    x = pid.x0.copy()
    x[0] = 1e5                      # > int_e_max = tau_max / Ki = 4000 rad s
    assert _check(pid, x) == 0.0 and _check(pid, x, pid.param_vector(int_e_max=math.inf)) == 1.0
    x = af.x0.copy()
    x[af.state_slice("theta[")] = 151.0                 # > theta_max = 150
    assert _check(af, x) == 0.0
    x = af.x0.copy()
    x[af.state_names.index("z_init")] = 0.5
    assert _check(af, x) == 0.0
    x = ct.x0.copy()
    x[ct.state_names.index("tau_prev[1]")] = math.nan
    assert _check(ct, x) == 0.0


def test_limits_are_validated():
    with pytest.raises(ConfigError, match=r"limits\.tau_max: expected a number >= 0 \(inf = off\) or one per joint"):
        SafetyLimits(tau_max=-1.0)
    with pytest.raises(ConfigError, match=r"limits\.dtau_max: expected a number >= 0 .* got 'fast'"):
        SafetyLimits(dtau_max="fast")
    with pytest.raises(ConfigError, match=r"limits\.e_max: expected a number >= 0 \(inf = off\) or 2 of them .* got \(1\.0, 2\.0, 3\.0\)"):
        presets.paper_pid(limits=SafetyLimits(e_max=[1.0, 2.0, 3.0]))
    with pytest.raises(ConfigError, match=r"limits: expected a SafetyLimits, got dict"):
        presets.paper_pid(limits={"tau_max": 1.0})
    c = presets.paper_pid(limits=SafetyLimits(tau_max=(100.0, 50.0), dtau_max=1e4, e_max=0.5))
    assert c.p0[c.param_index("tau_max[1]")] == 50.0 and c.p0[c.param_index("dtau_max[0]")] == 1e4
    assert c.p0[c.param_index("int_e_max[1]")] == 50.0 / presets.PID_GAINS["Ki"][1]   # tau_max / Ki
    # the limits may be inf (off), the gains may not
    assert math.isinf(c.param_vector(tau_max=math.inf)[c.param_index("tau_max[0]")])


def test_robot_torque_limits_are_the_default():
    from fnnsmc_cg import tuning
    arm = dataclasses.replace(planar_arm([1.0], [0.5]), tau_max=(7.0,))     # a description with a torque limit
    lim = tuning.safety_limits(arm)
    assert lim.tau_max == (7.0,) and lim.e_max == tuning.E_MAX and lim.dtau_max == math.inf
    # None: the model's limits, else off; the integrator bound tau_max / gain (inf for a zero gain)
    got = SafetyLimits().resolve(2, model_tau_max=(30.0, 20.0), int_gain=(10.0, 0.0))
    assert got == {"tau_max": (30.0, 20.0), "dtau_max": (math.inf,) * 2, "e_max": (math.inf,) * 2,
                   "int_max": (3.0, math.inf)}
    assert SafetyLimits().resolve(2)["tau_max"] == (math.inf,) * 2


@pytest.mark.parametrize("kind", ["pid", "fnnsmc"])
def test_numpy_reference_has_the_same_safety_layer(kind):
    c = preset(kind)
    ref = presets.numpy_controller(c)
    seq = _inputs(c, K=6)
    q = seq[2][1].copy()
    q[0] = 1e6
    seq[2] = (seq[2][0], q) + seq[2][2:]
    q = seq[4][1].copy()
    q[1] = math.nan
    seq[4] = (seq[4][0], q) + seq[4][2:]
    for p in (c.p0, c.param_vector({"tau_max": 20.0, "dtau_max": 1e4})):
        want = _run(c, seq, p)
        x, got = c.x0, ([], [], [])
        for inp in seq:
            tau, x, log = ref.step(*inp, x, params=p)
            for lst, v in zip(got, (tau, x, log)):
                lst.append(v)
        for g, w in zip(got, want):
            assert_allclose(np.array(g), w, rtol=1e-12, atol=1e-9, equal_nan=True)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["pid", "fnnsmc"])
def test_the_paper_defaults_never_bind_in_full_runs(paper_run, kind):
    """The 10 s runs the session shares (tests/conftest.py): no sample saturates and |e| stays below e_max,
    so the layer changes nothing (the paper's metrics are bit-identical with it)."""
    for sc in ("nominal", "disturbance"):
        r = paper_run(kind, sc)
        c = preset(kind)
        assert not np.any(_sat(c, r.log)), sc
        assert np.max(np.abs(r.q_des - r.q)) < presets.E_MAX / 4, sc
