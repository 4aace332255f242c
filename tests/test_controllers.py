"""Controller steps: FNN-SMC (eqs. 12-22) against a hand-written NumPy evaluation, the projection,
the baselines (AF, plain SMC, CT, PID) and every bad-input path of their dataclasses."""
import itertools
import math

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from fnnsmc_cg import presets
from symbolic.control.baselines import (AFGains, CTGains, af_controller, af_initial_consequents, ct_controller,
                                        smc_controller)
from symbolic.control.controller import PIDGains, pid_controller, step_call
from symbolic.errors import ConfigError, ModelError
from symbolic.control.fnn import FNNConfig, evenly_spaced_centres, widths_for_overlap
from symbolic.control.fnnsmc import (FNNSMCGains, FNNSMCNetwork, fnnsmc_controller, fnnsmc_torque_expr,
                                     fnnsmc_torque_function)
from symbolic.model.robot import paper_arm, planar_arm

# Hand-written and symbolic evaluations of the same closed forms in double precision: they differ
# only by operation order, so agreement to ~1e-12 relative (plus a tiny absolute floor for entries
# that cancel to ~0) is expected.
RTOL = 1e-11
ATOL = 1e-11

M1, M2, L1, L2, G = 2.0, 1.0, 0.8, 1.0, 10.0


# ---------------------------------------------------------------------------------------------
# hand-written NumPy references

def arm_numpy(q, qd):
    """Derived paper arm (Section IV.A with G1 ~ cos(q1)): M, C, G, F."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    M = np.array([[(M1 + M2) * L1 ** 2 + M2 * L2 ** 2 + 2 * M2 * L1 * L2 * c2, M2 * L2 ** 2 + M2 * L1 * L2 * c2],
                  [M2 * L2 ** 2 + M2 * L1 * L2 * c2, M2 * L2 ** 2]])
    h = M2 * L1 * L2 * s2
    C = np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])
    Gv = np.array([(M1 + M2) * G * L1 * math.cos(q[0]) + M2 * G * L2 * math.cos(q[0] + q[1]),
                   M2 * G * L2 * math.cos(q[0] + q[1])])
    F = np.array([0.8 * np.sign(qd[0]), 0.5 * np.sign(qd[1])])
    return M, C, Gv, F


def fnnsmc_numpy(g: FNNSMCGains, net: FNNSMCNetwork, q, qd, q_des, qd_des, qdd_des, state, compensation="paper"):
    """(12), (13), (6)-(9), (17), (20), (22) + forward Euler + projection, written out; per-joint
    gains scale the rows of their joint (W row i; delta/rho row c n + i), ``per_joint`` FNNs use
    only their own inputs and rules."""
    n, cfg = 2, net.fnn
    ni, m = cfg.n_in, cfg.m
    nW = cfg.W_shape[0] * cfg.W_shape[1]
    sigma = state[:n]
    W = state[n:n + nW].reshape(cfg.W_shape)
    delta = state[n + nW:n + nW + ni * m].reshape(ni, m)
    rho = state[n + nW + ni * m:n + nW + 2 * ni * m].reshape(ni, m)     # then tau_prev (the safety layer's)
    vec = lambda v: np.broadcast_to(np.asarray(v, float), (n,))  # noqa: E731
    joint_of_row = np.arange(ni) % n
    lam = np.array(g.Lambda)
    e = q_des - q
    ed = qd_des - qd
    s = ed + lam * e
    sig = dict(e=e, edot=ed, s=s, q=q, qdot=qd, q_des=q_des, qdot_des=qd_des, qddot_des=qdd_des)
    x = np.concatenate([sig[k] for k in net.inputs])
    mu = np.exp(-(x[:, None] - delta) ** 2 / rho ** 2)
    if cfg.structure == "per_joint":
        r = np.array([np.prod([mu[c, j] for c in range(ni) if c % n == i]) for i in range(n) for j in range(m)])
        f_hat = np.array([W[i] @ r[i * m:(i + 1) * m] for i in range(n)])
        grad = s[:, None] * r.reshape(n, m)
    else:
        combos = (itertools.product(range(m), repeat=ni) if cfg.structure == "grid" else [(k,) * ni for k in range(m)])
        r = np.array([np.prod([mu[i, c[i]] for i in range(ni)]) for c in combos])
        f_hat = W @ r
        grad = np.outer(s, r)
    sn = math.sqrt(s @ s + g.eps ** 2)
    eta = (g.alpha_w ** 2 + g.alpha_delta ** 2 + g.alpha_rho ** 2) / 4
    sgn = {"sign": np.sign(s), "sat": np.clip(s / g.phi, -1, 1), "tanh": np.tanh(s / g.phi)}[g.sgn]
    pm = 1.0 if g.robust_term == "corrected" else -1.0
    k_r = vec(g.gamma) * eta if g.robust_gain is None else vec(g.robust_gain)
    tau_s = pm * k_r * s / sn + np.array(g.Ks) * sgn
    M, C, Gv, F = arm_numpy(q, qd)
    if compensation == "paper":
        nominal = F + Gv - M @ (lam * qd) - C @ (lam * q)
    else:
        nominal = M @ (qdd_des + lam * ed) + C @ (qd_des + lam * e) + Gv + F
    tau = tau_s + np.array(g.Kp) * s + f_hat + np.array(g.P) * sigma + nominal
    gam = vec(g.gamma)
    Wn = W + g.Ts * vec(g.Theta_w)[:, None] * (grad - gam[:, None] * sn * W)
    nrm = np.linalg.norm(Wn)
    if nrm > g.alpha_w:
        Wn = Wn * g.alpha_w / nrm
    lo = np.broadcast_to(np.array(g.delta_min), (ni,))[:, None]
    hi = np.broadcast_to(np.array(g.delta_max), (ni,))[:, None]
    cd = (gam * vec(g.Theta_delta))[joint_of_row][:, None]
    cr = (gam * vec(g.Theta_rho))[joint_of_row][:, None]
    dn = np.clip(delta - g.Ts * cd * sn * delta, lo, hi)
    rn = np.maximum(rho - g.Ts * cr * sn * rho, g.rho_min)
    state_next = np.concatenate([sigma + g.Ts * s, Wn.ravel(), dn.ravel(), rn.ravel()])
    V = 0.5 * s @ M @ s + 0.5 * sigma @ (np.array(g.P) * sigma)
    log = np.concatenate([e, s, tau_s, f_hat, [V, np.linalg.norm(W)]])
    return tau, state_next, log


def gains(**kw):
    base = dict(Lambda=(5.0, 5.0), Kp=(50.0, 40.0), Ks=(0.09, 0.2), P=(30.0, 20.0), Theta_w=10.0, Theta_delta=7.0,
                Theta_rho=3.0, gamma=0.01, alpha_w=20.0, alpha_delta=6.0, alpha_rho=4.0, rho_min=0.05,
                delta_min=-3.0, delta_max=3.0, eps=1e-2, phi=0.1, Ts=1e-3)
    return FNNSMCGains(**(base | kw))


def network(inputs=("s",), m=3, structure="grid", lo=-2.0, hi=2.0):
    ni = 2 * len(inputs)
    c = evenly_spaced_centres(lo, hi, m, n_in=ni)
    return FNNSMCNetwork(FNNConfig(ni, 2, m, structure), c, widths_for_overlap(c), inputs=inputs)


def random_point(rng, ctrl, net):
    q, qd, q_des, qd_des, qdd_des = (rng.uniform(-1.5, 1.5, 2) for _ in range(5))
    cfg = net.fnn
    W = rng.normal(scale=2.0, size=cfg.W_shape)
    delta = rng.uniform(-2.5, 2.5, (cfg.n_in, cfg.m))
    rho = rng.uniform(0.2, 1.5, (cfg.n_in, cfg.m))
    tau_prev = rng.normal(scale=10.0, size=2)        # the rate limit is off: no effect on the law
    state = np.concatenate([rng.normal(size=2), W.ravel(), delta.ravel(), rho.ravel(), tau_prev])
    assert state.size == ctrl.n_state
    return q, qd, q_des, qd_des, qdd_des, state


def call(ctrl, t, q, qd, q_des, qd_des, qdd_des, state):
    """The step with its safety layer inactive (every limit inf, as these controllers are built):
    checks that ``tau_prev`` becomes ``tau`` and no joint saturates, and returns the law's own
    state and log (without ``tau_prev`` and ``sat``)."""
    tau, sn, log = (np.array(v).ravel() for v in step_call(ctrl, t, q, qd, q_des, qd_des, qdd_des, state))
    n = ctrl.n
    assert ctrl.state_names[-n:] == tuple(f"tau_prev[{i}]" for i in range(n))
    assert ctrl.log_names[-n:] == tuple(f"sat[{i}]" for i in range(n))
    assert_allclose(sn[-n:], tau, rtol=0, atol=0)
    assert_allclose(log[-n:], 0.0, rtol=0, atol=0)
    return tau, sn[:-n], log[:-n]


# ---------------------------------------------------------------------------------------------
# FNN-SMC against NumPy

@pytest.mark.parametrize("robust_term", ["corrected", "printed"])
@pytest.mark.parametrize("sgn", ["sign", "sat", "tanh"])
@pytest.mark.parametrize("inputs,m,structure", [(("s",), 3, "grid"), (("s",), 5, "paper"), (("e", "qdot"), 2, "grid")])
def test_fnnsmc_step_matches_numpy(robust_term, sgn, inputs, m, structure):
    g = gains(robust_term=robust_term, sgn=sgn)
    net = network(inputs, m, structure)
    ctrl = fnnsmc_controller(g, net, name="t")
    rng = np.random.default_rng(hash((robust_term, sgn, inputs, m)) % 2 ** 32)
    for _ in range(6):
        point = random_point(rng, ctrl, net)
        tau, sn, log = call(ctrl, 0.3, *point)
        tau_r, sn_r, log_r = fnnsmc_numpy(g, net, *point)
        assert_allclose(tau, tau_r, rtol=RTOL, atol=ATOL)
        assert_allclose(sn, sn_r, rtol=RTOL, atol=ATOL)
        assert_allclose(log, log_r, rtol=RTOL, atol=ATOL)


PER_JOINT_GAINS = [
    dict(),                                                           # the paper's scalars
    dict(Theta_w=(10.0, 3.0), gamma=(0.01, 0.05)),                    # per-joint adaptation
    dict(Theta_delta=(7.0, 2.0), Theta_rho=(3.0, 9.0), robust_gain=(0.5, 0.01)),
    dict(Ks=0.05, Kp=40.0, P=20.0, robust_gain=0.3),                  # scalars broadcast / one k_r
]


@pytest.mark.parametrize("kw", PER_JOINT_GAINS)
@pytest.mark.parametrize("inputs,m,structure", [(("s",), 3, "grid"), (("s",), 4, "per_joint"),
                                                (("s", "e"), 3, "per_joint"), (("e", "qdot"), 2, "paper")])
@pytest.mark.parametrize("compensation", ["paper", "full"])
def test_per_joint_gains_structures_and_compensation_match_numpy(kw, inputs, m, structure, compensation):
    g = gains(**kw)
    net = network(inputs, m, structure)
    ctrl = fnnsmc_controller(g, net, name="t", compensation=compensation)
    assert ctrl.params["compensation"] == compensation
    rng = np.random.default_rng(abs(hash((str(kw), inputs, m, structure, compensation))) % 2 ** 32)
    for _ in range(4):
        point = random_point(rng, ctrl, net)
        got = call(ctrl, 0.3, *point)
        want = fnnsmc_numpy(g, net, *point, compensation=compensation)
        for a, b in zip(got, want):
            assert_allclose(a, b, rtol=RTOL, atol=ATOL)


def test_per_joint_gains_of_equal_entries_equal_the_scalar_law():
    """Theta_w = (10, 10) etc. give the same numbers as Theta_w = 10 (through the vector expressions)."""
    net = network()
    sc = fnnsmc_controller(gains(), net)
    vc = fnnsmc_controller(gains(Theta_w=(10.0, 10.0), Theta_delta=(7.0, 7.0), Theta_rho=(3.0, 3.0),
                                 gamma=(0.01, 0.01)), net)
    assert vc.step.n_instructions() != sc.step.n_instructions()  # really the other expression path
    rng = np.random.default_rng(21)
    for _ in range(3):
        point = random_point(rng, sc, net)
        for a, b in zip(call(sc, 0, *point), call(vc, 0, *point)):
            assert_allclose(a, b, rtol=1e-13, atol=1e-13)  # the same products in another order


def test_full_compensation_adds_the_nominal_part_of_eq16():
    """full - paper = M_R q''_d + (M_R Lambda + C_R) q'_d + C_R Lambda q_d, f(x) of (16) with the nominal model."""
    net = network()
    p, f = (fnnsmc_controller(gains(), net, compensation=c) for c in ("paper", "full"))
    rng = np.random.default_rng(17)
    q, qd, q_des, qd_des, qdd_des, state = random_point(rng, p, net)
    M, C, _, _ = arm_numpy(q, qd)
    lam = np.array(gains().Lambda)
    f16 = M @ qdd_des + (M @ np.diag(lam) + C) @ qd_des + C @ (lam * q_des)
    d_tau = call(f, 0, q, qd, q_des, qd_des, qdd_des, state)[0] - call(p, 0, q, qd, q_des, qd_des, qdd_des, state)[0]
    assert_allclose(d_tau, f16, rtol=1e-10, atol=1e-10)  # sums of O(10) terms in another order
    # the adaptive laws do not depend on the compensation
    assert_allclose(call(f, 0, q, qd, q_des, qd_des, qdd_des, state)[1],
                    call(p, 0, q, qd, q_des, qd_des, qdd_des, state)[1], rtol=0, atol=0)


def test_robust_term_sign_differs_by_twice_gamma_eta():
    """corrected - printed = 2 gamma eta s/||s||_eps exactly (the only difference, eq. 20)."""
    net = network()
    c, p = (fnnsmc_controller(gains(robust_term=rt), net) for rt in ("corrected", "printed"))
    rng = np.random.default_rng(3)
    point = random_point(rng, c, net)
    g = gains()
    s = (point[3] - point[1]) + 5.0 * (point[2] - point[0])
    expected = 2 * g.gamma * g.eta * s / math.sqrt(s @ s + g.eps ** 2)
    assert_allclose(call(c, 0, *point)[0] - call(p, 0, *point)[0], expected, rtol=1e-9, atol=1e-12)


def test_torque_function_equals_step_torque():
    g, net = gains(), network()
    ctrl = fnnsmc_controller(g, net)
    tf = fnnsmc_torque_function(g, net, name="t")
    assert tf.name() == "t_torque"
    rng = np.random.default_rng(5)
    q, qd, q_des, qd_des, qdd_des, state = random_point(rng, ctrl, net)
    N, ni, m = net.fnn.N, net.fnn.n_in, net.fnn.m
    W = state[2:2 + 2 * N].reshape(2, N)
    delta = state[2 + 2 * N:2 + 2 * N + ni * m].reshape(ni, m)
    rho = state[2 + 2 * N + ni * m:2 + 2 * N + 2 * ni * m].reshape(ni, m)
    tau = np.array(tf(q, qd, q_des, qd_des, qdd_des, state[:2], W, delta, rho)[0]).ravel()
    assert_allclose(tau, call(ctrl, 0, q, qd, q_des, qd_des, qdd_des, state)[0], rtol=RTOL, atol=ATOL)


def test_torque_expr_with_frozen_numeric_parameters():
    g, net = gains(), network()
    q, qd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2)
    z = ca.SX.zeros(2, 1)
    terms = fnnsmc_torque_expr(g, net, q, qd, z, z, z, z, np.zeros((2, net.fnn.N)), np.array(net.delta0),
                               np.array(net.rho0))
    assert ca.symvar(terms.tau) and all(v.name() in ("q_0", "q_1", "qd_0", "qd_1") for v in ca.symvar(terms.tau))


# ---------------------------------------------------------------------------------------------
# projection and the safe norm

def test_projection_under_large_updates():
    g = gains(Theta_w=1e6, Theta_delta=1e6, Theta_rho=1e6, gamma=1.0, delta_min=-1.0, delta_max=0.5)
    net = network(lo=-1.0, hi=0.5)
    cfg = net.fnn
    ctrl = fnnsmc_controller(g, net)
    rng = np.random.default_rng(11)
    for _ in range(10):
        q, qd, q_des, qd_des, qdd_des = (rng.uniform(-3, 3, 2) for _ in range(5))
        W = rng.normal(scale=5.0, size=(2, cfg.N))
        W *= 0.99 * g.alpha_w / np.linalg.norm(W)
        delta = rng.uniform(-1.0, 0.5, (cfg.n_in, cfg.m))
        rho = rng.uniform(g.rho_min, 2.0, (cfg.n_in, cfg.m))
        state = np.concatenate([np.zeros(2), W.ravel(), -delta.ravel(), rho.ravel(), np.zeros(2)])  # -delta: out
        _, sn, _ = call(ctrl, 0, q, qd, q_des, qd_des, qdd_des, state)
        Wn = sn[ctrl.state_slice("W[")]
        dn = sn[ctrl.state_slice("delta[")]
        rn = sn[ctrl.state_slice("rho[")]
        assert np.linalg.norm(Wn) <= g.alpha_w * (1 + 1e-12)  # one rounding of the scale factor
        assert np.all(dn >= -1.0) and np.all(dn <= 0.5)
        assert np.all(rn >= g.rho_min)
        assert np.linalg.norm(Wn) > 0.5 * g.alpha_w  # the update was large and the projection acted


def test_safe_norm_at_s_zero_is_finite_and_differentiable():
    g, net = gains(sgn="tanh"), network()
    ctrl = fnnsmc_controller(g, net)
    q = np.array([0.3, -0.2])
    qd = np.array([0.1, 0.4])
    # s = edot + Lambda e = 0 with e = 0, edot = 0; W = 0
    x0 = ctrl.x0
    tau, sn, log = call(ctrl, 0, q, qd, q, qd, np.zeros(2), x0)
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(sn)) and np.all(np.isfinite(log))
    assert_allclose(log[ctrl.log_index("tau_s[0]")], 0.0, atol=1e-15)  # s = 0 gives tau_s = 0 exactly
    sym = [ca.SX.sym(nm, ctrl.step.size_in(i)) for i, nm in enumerate(ctrl.step.name_in())]
    out = ctrl.step(*sym)
    jac = ca.Function("j", sym, [ca.jacobian(ca.vertcat(out[0], out[1]), ca.vertcat(sym[1], sym[2], sym[6]))])
    J = np.array(jac(0, q, qd, q, qd, np.zeros(2), x0, ctrl.p0))
    assert np.all(np.isfinite(J))


# ---------------------------------------------------------------------------------------------
# baselines

@pytest.mark.parametrize("compensation", ["paper", "full"])
def test_smc_equals_fnnsmc_with_zero_weights(compensation):
    g, net = gains(robust_gain=(0.2, 0.05)) if compensation == "full" else gains(), network()
    f = fnnsmc_controller(g, net, compensation=compensation)
    s = smc_controller(g, compensation=compensation)
    assert s.kind == "smc" and s.log_names == f.log_names
    assert s.state_names == ("sigma[0]", "sigma[1]", "tau_prev[0]", "tau_prev[1]")
    rng = np.random.default_rng(2)
    for _ in range(4):
        q, qd, q_des, qd_des, qdd_des, state = random_point(rng, f, net)
        state[f.state_slice("W[")] = 0.0
        tf, sf, lf = call(f, 0, q, qd, q_des, qd_des, qdd_des, state)
        ts, ss, ls = call(s, 0, q, qd, q_des, qd_des, qdd_des, np.r_[state[:2], state[-2:]])
        assert_allclose(ts, tf, rtol=RTOL, atol=ATOL)
        assert_allclose(ss, sf[:2], rtol=RTOL, atol=ATOL)
        assert_allclose(ls, lf, rtol=RTOL, atol=ATOL)


def test_pid_matches_hand_written_over_steps():
    Kp, Ki, Kd, Ts = np.array([70.0, 50.0]), np.array([0.5, 0.3]), np.array([500.0, 350.0]), 1e-3
    ctrl = pid_controller(PIDGains(tuple(Kp), tuple(Ki), tuple(Kd), Ts))
    rng = np.random.default_rng(4)
    z, tau = np.zeros(2), np.zeros(2)
    z_ref = np.zeros(2)
    for k in range(8):
        q, qd, q_des, qd_des = (rng.uniform(-1, 1, 2) for _ in range(4))
        tau, z, _ = call(ctrl, k * Ts, q, qd, q_des, qd_des, np.zeros(2), np.r_[z, tau])
        e = q_des - q
        tau_ref = Kp * e + Ki * z_ref + Kd * (qd_des - qd)
        z_ref = z_ref + Ts * e
        # same sums of three products: rounding only
        assert_allclose(tau, tau_ref, rtol=1e-12, atol=1e-12)
        assert_allclose(z, z_ref, rtol=1e-12, atol=1e-15)
    assert np.any(z_ref != 0)


def test_ct_matches_hand_written():
    g = CTGains(Kp=(100.0, 80.0), Kd=(20.0, 18.0), Ki=(3.0, 2.0), Ts=1e-3)
    ctrl = ct_controller(g)
    rng = np.random.default_rng(8)
    z = np.array([0.01, -0.02])
    q, qd, q_des, qd_des, qdd_des = (rng.uniform(-1, 1, 2) for _ in range(5))
    tau, zn, log = call(ctrl, 0, q, qd, q_des, qd_des, qdd_des, np.r_[z, 0.0, 0.0])
    M, C, Gv, F = arm_numpy(q, qd)
    e, ed = q_des - q, qd_des - qd
    v = qdd_des + np.array(g.Kd) * ed + np.array(g.Kp) * e + np.array(g.Ki) * z
    assert_allclose(tau, M @ v + C @ qd + Gv + F, rtol=RTOL, atol=ATOL)
    assert_allclose(zn, z + g.Ts * e, rtol=RTOL, atol=1e-15)


def af_numpy(g: AFGains, q, qd, q_des, qd_des, state):
    n, m = 2, g.m
    z, flag, theta = state[:n], state[n], state[n + 1:n + 1 + n * m * m].reshape(n, m * m)
    s = (qd_des - qd) + np.array(g.Lambda) * (q_des - q)
    z_eff = z if flag > 0.5 else s
    sdot = (s - z_eff) / g.T_f
    tau, th_next = np.empty(n), np.empty((n, m * m))
    for i in range(n):
        cs = np.linspace(-g.s_range[i], g.s_range[i], m)
        cd = np.linspace(-g.sdot_range[i], g.sdot_range[i], m)
        ws = (cs[1] - cs[0]) / 2 / math.sqrt(math.log(1 / g.overlap))
        wd = (cd[1] - cd[0]) / 2 / math.sqrt(math.log(1 / g.overlap))
        xs, xd = np.clip(s[i], cs[0], cs[-1]), np.clip(sdot[i], cd[0], cd[-1])
        mus, mud = np.exp(-(xs - cs) ** 2 / ws ** 2), np.exp(-(xd - cd) ** 2 / wd ** 2)
        xi = np.outer(mus, mud).ravel() / (mus.sum() * mud.sum())
        tau[i] = theta[i] @ xi
        th_next[i] = np.clip(theta[i] + g.Ts * g.gamma[i] * s[i] * xi, -g.theta_max[i], g.theta_max[i])
    return tau, np.concatenate([z_eff + g.Ts * sdot, [1.0], th_next.ravel()]), np.concatenate([q_des - q, s, sdot])


@pytest.mark.parametrize("flag", [0.0, 1.0])
def test_af_matches_hand_written(flag):
    g = AFGains(Lambda=(5.0, 4.0), m=3, s_range=(1.0, 2.0), sdot_range=(5.0, 8.0), k_s=(40.0, 30.0),
                k_sdot=(0.5, 0.2), gamma=(300.0, 200.0), theta_max=(10.0, 60.0), T_f=0.02, Ts=1e-3)
    ctrl = af_controller(g)
    rng = np.random.default_rng(9)
    for _ in range(5):
        q, qd, q_des, qd_des, qdd_des = (rng.uniform(-1, 1, 2) for _ in range(5))
        state = np.concatenate([rng.normal(size=2), [flag], rng.uniform(-80, 80, 18), np.zeros(2)])
        tau, sn, log = call(ctrl, 0, q, qd, q_des, qd_des, qdd_des, state)
        tau_r, sn_r, log_r = af_numpy(g, q, qd, q_des, qd_des, state)
        assert_allclose(tau, tau_r, rtol=RTOL, atol=ATOL)
        assert_allclose(sn, sn_r, rtol=RTOL, atol=ATOL)
        assert_allclose(log[:6], log_r, rtol=RTOL, atol=ATOL)
    # the initial rule table realises the reaching condition: k_s c_s + k_sdot c_sdot, clipped
    th0 = af_initial_consequents(g)
    assert_allclose(th0[1].reshape(3, 3)[2, 1], min(30.0 * 2.0 + 0.2 * 0.0, 60.0), rtol=1e-15)
    assert np.all(np.abs(th0[0]) <= 10.0)


@pytest.mark.parametrize("name", presets.CONTROLLER_NAMES + presets.VARIANT_NAMES)
def test_every_preset_step_is_finite(name):
    ctrl = presets.get_controller(name)
    q, qd = np.array([0.1, -0.1]), np.zeros(2)
    tau, sn, log = call(ctrl, 0.0, q, qd, np.zeros(2), np.array([math.pi / 2] * 2), np.zeros(2), ctrl.x0)
    assert tau.shape == (2,) and sn.shape == (ctrl.n_state - 2,) and log.shape == (ctrl.n_log - 2,)
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(sn)) and np.all(np.isfinite(log))
    assert ctrl.step.name() == f"{ctrl.name}_step" and ctrl.name.isidentifier()


def test_other_nominal_model():
    """A 3-joint planar arm as the nominal model: the law is built for any n."""
    arm = planar_arm([1.0, 1.0, 0.5], [0.5, 0.4, 0.3], name="p3")
    g = gains(Lambda=(5.0,) * 3, Kp=(50.0,) * 3, Ks=(0.1,) * 3, P=(10.0,) * 3)
    c = evenly_spaced_centres(-1.0, 1.0, 2, n_in=3)
    net = FNNSMCNetwork(FNNConfig(3, 3, 2), c, widths_for_overlap(c))
    ctrl = fnnsmc_controller(g, net, model=arm)
    assert ctrl.n == 3 and ctrl.n_state == 3 + 3 * 8 + 2 * 6 + 3
    tau, _, _ = call(ctrl, 0, np.ones(3) * 0.1, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), ctrl.x0)
    assert np.all(np.isfinite(tau))


# ---------------------------------------------------------------------------------------------
# bad inputs

@pytest.mark.parametrize("field,value", [
    ("Lambda", (5.0, -1.0)), ("Lambda", [[5.0]]), ("Kp", (50.0,)), ("Kp", (0.0, 50.0)), ("Ks", (-0.1, 0.1)),
    ("P", (1.0, float("nan"))), ("Theta_w", 0.0), ("Theta_delta", -1.0), ("Theta_rho", (1.0, 2.0, 3.0)),
    ("Theta_w", (1.0, 0.0)), ("gamma", [[0.1, 0.1]]), ("robust_gain", (-1.0, 1.0)), ("robust_gain", (1.0,) * 3),
    ("Ks", (0.1, 0.1, 0.1)),
    ("gamma", 0.0), ("alpha_w", -5.0), ("alpha_delta", 0.0), ("alpha_rho", float("inf")), ("rho_min", 0.0),
    ("eps", 0.0), ("phi", -1.0), ("Ts", 0.0), ("robust_term", "minus"), ("sgn", "signum"),
    ("delta_min", "low"), ("delta_max", -4.0), ("delta_max", [1.0, 2.0, 3.0]),
])
def test_fnnsmc_gains_bad_inputs(field, value):
    kw = {field: value}
    if field == "delta_max" and isinstance(value, list):
        kw["delta_min"] = [-1.0, -2.0]
    with pytest.raises(ConfigError, match=field):
        gains(**kw)


def test_delta_box_length_checked_at_build():
    g = gains(delta_min=(-1.0, -1.0, -1.0), delta_max=(1.0, 1.0, 1.0))
    with pytest.raises(ConfigError, match="delta_min"):
        fnnsmc_controller(g, network())


@pytest.mark.parametrize("kw,match", [
    (dict(fnn="grid"), "fnn"),
    (dict(inputs=()), "inputs"),
    (dict(inputs=("s", "force")), "inputs"),
    (dict(inputs=("s", "s")), "inputs"),
    (dict(inputs=("s", "e")), "fnn"),  # n_in = 2 does not fit two signals
    (dict(delta0=np.zeros((2, 2))), "delta0"),
    (dict(rho0=-np.ones((2, 3))), "rho0"),
    (dict(rho0=np.ones((3, 3))), "rho0"),
    (dict(W0=np.zeros((2, 8))), "W0"),
])
def test_network_bad_inputs(kw, match):
    c = evenly_spaced_centres(-1.0, 1.0, 3, n_in=2)
    base = dict(fnn=FNNConfig(2, 2, 3), delta0=c, rho0=widths_for_overlap(c))
    with pytest.raises(ConfigError, match=match):
        FNNSMCNetwork(**(base | kw))


@pytest.mark.parametrize("build,match", [
    (lambda: fnnsmc_controller(gains(delta_min=-0.5), network()), "delta0"),
    (lambda: fnnsmc_controller(gains(rho_min=5.0), network()), "rho0"),
    (lambda: fnnsmc_controller(gains(alpha_w=1.0), FNNSMCNetwork(FNNConfig(2, 2, 2), np.zeros((2, 2)),
                                                               np.ones((2, 2)), W0=np.ones((2, 4)))), "W0"),
    (lambda: fnnsmc_controller(gains(), network(), model=planar_arm([1.0], [1.0])),
     r"^Lambda, Kp, Ks, P: expected 1 entry each \(one per joint of the 1-joint model"),
    (lambda: fnnsmc_controller(gains(), network(), compensation="exact"), "^compensation"),
    (lambda: fnnsmc_controller(gains(), network(), name="my-ctrl"), "name"),
    (lambda: fnnsmc_controller(gains(), None), "network"),
    (lambda: fnnsmc_controller("gains", network()), "gains"),
    (lambda: fnnsmc_controller(gains(Lambda=(5.0,) * 3, Kp=(1.0,) * 3, Ks=(0.0,) * 3, P=(0.0,) * 3), network(),
                               model=planar_arm([1.0] * 3, [1.0] * 3)), "network"),
    (lambda: fnnsmc_torque_function(gains(), network(), name="1x"), "name"),
    (lambda: fnnsmc_torque_expr(gains(), network(), *(ca.SX.sym("a", 2) for _ in range(6)), W=None), "W"),
    (lambda: fnnsmc_torque_expr(gains(), None, ca.SX.sym("q", 3), *(ca.SX.sym("a", 2) for _ in range(5))), "q"),
    (lambda: smc_controller(gains(), model=paper_arm(), name="a b"), "name"),
])
def test_build_bad_inputs(build, match):
    with pytest.raises(ConfigError, match=match):
        build()


AF_BASE = dict(Lambda=(5.0, 5.0), m=3, s_range=(1.0, 1.0), sdot_range=(5.0, 5.0), k_s=(10.0, 10.0),
               k_sdot=(0.0, 0.0), gamma=(100.0, 100.0), theta_max=(50.0, 50.0), T_f=0.01, Ts=1e-3)


@pytest.mark.parametrize("field,value", [
    ("Lambda", (0.0, 5.0)), ("m", 1), ("m", 2.5), ("s_range", (1.0,)), ("sdot_range", (-1.0, 1.0)),
    ("k_s", (-1.0, 1.0)), ("k_sdot", (1.0, 2.0, 3.0)), ("gamma", (0.0, 1.0)), ("theta_max", (1.0, float("nan"))),
    ("T_f", 1e-4), ("T_f", 0.0), ("Ts", -1e-3), ("overlap", 1.0), ("overlap", 0.0),
])
def test_af_gains_bad_inputs(field, value):
    with pytest.raises(ConfigError, match=field):
        AFGains(**(AF_BASE | {field: value}))


def test_af_controller_rejects_wrong_gains_type():
    with pytest.raises(ConfigError, match="gains"):
        af_controller(dict(AF_BASE))


@pytest.mark.parametrize("kw,match", [
    (dict(Kp=(-1.0, 1.0)), "Kp"), (dict(Kp=[[1.0]]), "Kp"), (dict(Kd=(1.0,)), "Kd"), (dict(Ki=(1.0, -1.0)), "Ki"),
    (dict(Ts=0.0), "Ts"),
])
def test_ct_gains_bad_inputs(kw, match):
    with pytest.raises(ConfigError, match=match):
        CTGains(**(dict(Kp=(1.0, 1.0), Kd=(1.0, 1.0), Ts=1e-3) | kw))


@pytest.mark.parametrize("build,match", [
    (lambda: ct_controller("gains"), "gains"),
    (lambda: ct_controller(CTGains(Kp=(1.0,), Kd=(1.0,), Ts=1e-3)),
     r"^Kp, Kd, Ki: expected 2 entries each \(one per joint of the 2-joint model 'paper_arm'\), got 1"),
])
def test_ct_build_bad_inputs(build, match):
    with pytest.raises(ConfigError, match=match):
        build()


@pytest.mark.parametrize("build", [
    lambda: ct_controller(CTGains(Kp=(1.0, 1.0), Kd=(1.0, 1.0), Ts=1e-3), model=3),
    lambda: fnnsmc_controller(gains(), network(), model="paper"),
    lambda: smc_controller(gains(), model="paper"),
    lambda: fnnsmc_torque_function(gains(), network(), model=paper_arm),
])
def test_model_that_is_not_a_robot_model_is_a_model_error(build):
    with pytest.raises(ModelError, match="^model: expected a RobotModel, got"):
        build()


@pytest.mark.parametrize("build,match", [
    # numeric strings and bools used to be converted silently ("0.001" -> 1 ms, True -> 1 s)
    (lambda: PIDGains((1.0,), (1.0,), (1.0,), Ts=True), "^Ts: expected a real number"),
    (lambda: PIDGains((1.0,), (1.0,), (1.0,), Ts="0.001"), "^Ts: expected a real number"),
    (lambda: PIDGains((1.0,), (1.0,), (1.0,), Ts=[1e-3]), r"^Ts: expected a scalar"),
    (lambda: PIDGains((), (), (), Ts=1e-3), r"^Kp: expected a 1-D sequence"),
    (lambda: PIDGains(1.0, 1.0, 1.0, Ts=1e-3), r"^Kp: expected a 1-D sequence .*shape \(\)"),
    (lambda: PIDGains((1.0, True), (1.0, 1.0), (1.0, 1.0), Ts=1e-3), "^Kp: expected a real number"),
    (lambda: PIDGains((1.0,), (-1.0,), (1.0,), Ts=1e-3), "^Ki: expected gains >= 0"),
    (lambda: pid_controller("gains"), "^gains: expected a PIDGains, got str"),
    (lambda: gains(Lambda=(True, True)), "^Lambda: expected a real number"),
    (lambda: gains(Ts="0.001"), "^Ts: expected a real number"),
    (lambda: gains(gamma=None), "^gamma: expected a real number"),
    (lambda: AFGains(**(AF_BASE | {"m": True})), "^m: expected an integer >= 2"),
    (lambda: AFGains(**(AF_BASE | {"T_f": "0.2"})), "^T_f: expected a real number"),
    (lambda: CTGains(Kp=(1.0, 1.0), Kd=None, Ts=1e-3), "^Kd: expected a real number"),
    (lambda: CTGains(Kp=(1.0, 1.0), Kd=(1.0, 1.0), Ts=[1e-3]), "^Ts: expected a scalar"),
    (lambda: fnnsmc_torque_function(gains(), None), "^network: expected an FNNSMCNetwork, got NoneType"),
    (lambda: fnnsmc_torque_expr("g", None, *(ca.SX.sym("a", 2) for _ in range(6))), "^gains: expected an FNNSMCGains"),
    (lambda: af_initial_consequents("g"), "^gains: expected an AFGains"),
])
def test_bad_inputs_are_one_line_config_errors(build, match):
    with pytest.raises(ConfigError, match=match) as info:
        build()
    assert "\n" not in str(info.value)
