"""Tests of the Lyapunov chain of ``compensation="full"`` with per-joint gains (symbolic.verify.lyapunov_full).

The per-joint margin is re-evaluated *independently* by tests/test_lyapunov.py's ``margin_numpy``:
Vdot is the complex-step derivative of a NumPy V (23) with diagonal Theta's along a NumPy closed
loop (21), (22) with per-joint gains on the rows of W, delta, rho (row r belongs to joint r mod n),
on the paper arm (the hand-written closed form of tests/closed_form.py), with no use of the
symbolic derivation.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from fnnsmc_cg.presets import paper_fnnsmc_gains
from symbolic.verify import lyapunov as L
from symbolic.verify import lyapunov_derivation as D
from symbolic.verify import lyapunov_full as F
from symbolic.errors import ConfigError
from symbolic.control.fnn import FNNConfig
from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_torque_expr, fnnsmc_update_expr
from symbolic.model.robot import paper_arm
from test_lyapunov import ATOL_AGREE, ATOL_MARGIN, RTOL_AGREE, margin_numpy, random_point

FULL_STEPS = [
    "lyapunov_full:step_error_dynamics", "lyapunov_full:step_fnn_target", "lyapunov_full:step_law_matches_controller",
    "lyapunov_full:step_derivative_24", "lyapunov_full:step_vdot_25", "lyapunov_full:step_adaptive_laws",
    "lyapunov_full:step_row_bounds", "lyapunov_full:step_row_norms", "lyapunov_full:step_robust_gains",
]
#: per-joint gains whose default k_r = gamma_j eta misses min(k_r) >= max(gamma) eta
VECTOR = dict(alpha_w=3.0, gamma=(0.3, 0.1), theta_w=(10.0, 2.0), theta_delta=(1.0, 5.0), theta_rho=(4.0, 0.5))


@pytest.fixture(scope="module")
def jsym():
    return L.joint_gain_symbols()


@pytest.fixture(scope="module")
def steps(jsym):
    return {r.name: r for r in L.lyapunov_full_steps(jsym)}


# ---------------------------------------------------------------------------------------------
# the exact steps

@pytest.mark.parametrize("name", FULL_STEPS)
@pytest.mark.slow
def test_every_full_step_holds_exactly(steps, name):
    r = steps[name]
    assert r.holds and r.method == "exact", r.detail
    assert name in list(steps)


def test_step_names_are_the_listed_ones(steps):
    assert list(steps) == FULL_STEPS


def test_error_dynamics_fail_without_the_coriolis_compensation(jsym, monkeypatch):
    """Dropping C_R (q'_d + Lambda e) from the full law breaks (21): the step can fail."""
    orig = F._full_terms

    def without_C_R(sym):
        t = orig(sym)
        t["tau"] = t["tau"] - ca.mtimes(sym.C_R, t["ref"]["w"])
        return t

    monkeypatch.setattr(F, "_full_terms", without_C_R)
    r = {x.name: x for x in L.check_full_error_dynamics(jsym.base)}
    assert not r["lyapunov_full:step_error_dynamics"].holds


def test_law_matches_controller_on_other_arms_and_fails_for_the_paper_law(monkeypatch):
    ok = L.check_full_law_matches_controller(paper_fnnsmc_gains(), paper_arm(payload=2.0, friction="none"))
    assert ok.holds and ok.figures["identities"] == 2
    sign = L.check_full_law_matches_controller(model=paper_arm())      # sign friction: not polynomial
    assert not sign.holds and "not polynomial" in sign.detail
    orig = fnnsmc_torque_expr
    monkeypatch.setattr(F, "fnnsmc_torque_expr", lambda *a, compensation, **k: orig(*a, compensation="paper", **k))
    bad = L.check_full_law_matches_controller()
    assert not bad.holds and bad.figures["failed_identities"] == [0, 1]


@pytest.mark.parametrize("variant", D.JOINT_VARIANTS)
def test_chain_identity_exact_and_detects_a_missing_term(jsym, variant, monkeypatch):
    assert L.joint_chain_holds(jsym, variant)
    orig = F._joint_chain_terms
    monkeypatch.setattr(F, "_joint_chain_terms",
                        lambda j, v: [t for t in orig(j, v) if t[0] != "gain_condition"])
    assert not L.joint_chain_holds(jsym, variant)


@pytest.mark.parametrize("sizes", [(1, 1, 1, 1), (3, 2, 1, 4), (2, 3, 4, 2)], ids=["n1", "n3_nin1", "n2_nin4"])
@pytest.mark.slow
def test_joint_steps_and_chains_at_other_sizes(sizes):
    """Rows of delta/rho fewer or more than the joints (row r belongs to joint r mod n)."""
    n, N, n_in, m = sizes
    js = L.joint_gain_symbols(L.lyapunov_symbols(n=n, n_rules=N, n_in=n_in, n_mf=m))
    out = L.check_full_error_dynamics(js.base)
    out += [step(js) for step in (L.check_joint_derivative, L.check_joint_vdot, L.check_joint_adaptive_laws,
                                  L.check_row_bounds, L.check_row_norms, L.check_joint_robust_gains)]
    assert all(r.holds for r in out), [r.name for r in out if not r.holds]
    assert all(L.joint_chain_holds(js, v) for v in D.JOINT_VARIANTS)


@pytest.mark.slow
def test_chain_terms_cite_existing_steps(jsym, steps):
    """Every term of the chain is signed by a step of the paper's or the full chain, or a named fact."""
    names = set(steps) | {r.name for r in L.lyapunov_steps(jsym.base)} | {"lyapunov_full:gain_condition"}
    facts = {"gamma_j <= max(gamma)", "lyapunov_full:step_row_norms + Assumption 1"}
    for variant in D.JOINT_VARIANTS:
        for label, _, sign, by in F._joint_chain_terms(jsym, variant):
            assert sign in ("== 0", "<= 0")
            assert by in names or by in facts, (label, by)


# ---------------------------------------------------------------------------------------------
# the margin: scalar gains = the paper's chain; vector gains against NumPy

@pytest.mark.parametrize("variant", D.JOINT_VARIANTS)
def test_scalar_gains_give_the_paper_margin(jsym, variant):
    b = L.LyapunovBounds(alpha_w=3.0, gamma=0.3, theta_w=2.0)
    f = L.vdot_margin_function(variant, sym=jsym.base)
    g = L.joint_margin_function(variant, jsym=jsym)
    rng = np.random.default_rng(3)
    for _ in range(20):
        z = L.point_vector(random_point(rng, b, jsym.base), jsym.base)
        np.testing.assert_allclose(float(g(z, b.joint_param_vector())), float(f(z, b.param_vector())),
                                   rtol=RTOL_AGREE, atol=ATOL_AGREE)


@pytest.mark.parametrize("variant", D.JOINT_VARIANTS)
def test_vector_margin_matches_numpy(jsym, variant):
    b = L.LyapunovBounds(**VECTOR, robust_gain=(2.0, 3.0))
    g = L.joint_margin_function(variant, jsym=jsym)
    p = b.joint_param_vector()
    rng = np.random.default_rng(7)
    for _ in range(20):
        pt = random_point(rng, b, jsym.base)
        np.testing.assert_allclose(float(g(L.point_vector(pt, jsym.base), p)), margin_numpy(pt, b, variant),
                                   rtol=RTOL_AGREE, atol=ATOL_AGREE)


@pytest.mark.slow
def test_vector_margin_nonpositive_when_the_gain_condition_holds(jsym):
    b = L.LyapunovBounds(**VECTOR, robust_gain=0.3 * L.LyapunovBounds(**VECTOR).eta)
    assert b.gain_condition
    rng = np.random.default_rng(11)
    worst = max(margin_numpy(random_point(rng, b, jsym.base), b, "corrected") for _ in range(800))
    assert worst <= ATOL_MARGIN


def test_laws_are_the_controllers_update():
    """joint_adaptive_laws("eps") is fnnsmc_update_expr's W_dot, delta_dot, rho_dot with per-joint gains."""
    cfg = FNNConfig(n_in=2, n_out=2, m=3, structure="paper")
    net = FNNSMCNetwork(fnn=cfg, delta0=((-1.0, 0.0, 1.0), (-1.0, 0.0, 1.0)), rho0=((0.5,) * 3, (0.5,) * 3))
    gains = FNNSMCGains(Lambda=(5.0, 2.0), Kp=1.0, Ks=0.0, P=0.0, Theta_w=(10.0, 2.0), Theta_delta=(1.0, 5.0),
                        Theta_rho=(4.0, 0.5), gamma=(0.3, 0.1), alpha_w=3.0, alpha_delta=1.0, alpha_rho=1.0,
                        rho_min=0.1, delta_min=-2.0, delta_max=2.0, eps=0.01, phi=0.05, Ts=0.001)
    n, N = 2, cfg.W_shape[1]
    q, qd, qr, qdr, qddr, sig = (ca.SX.sym(k, n) for k in ("q", "qd", "qr", "qdr", "qddr", "sig"))
    W, dl, rh = ca.SX.sym("W", *cfg.W_shape), ca.SX.sym("dl", 2, 3), ca.SX.sym("rh", 2, 3)
    terms = fnnsmc_torque_expr(gains, net, q, qd, qr, qdr, qddr, sig, W, dl, rh, model=paper_arm())
    up = fnnsmc_update_expr(gains, net, terms, sig, W, dl, rh)
    js = D.joint_gain_symbols(D.lyapunov_symbols(n=n, n_rules=N, n_in=2, n_mf=3))
    sym = js.base
    laws = D.joint_adaptive_laws(js, "eps")
    old = ca.vertcat(sym.s, sym.r, sym.s_norm_eps, ca.vec(sym.hat["W"]), ca.vec(sym.hat["delta"]),
                     ca.vec(sym.hat["rho"]), js.gamma, js.theta["W"], js.theta["delta"], js.theta["rho"])
    new = ca.vertcat(terms.s, terms.r, terms.s_norm, ca.vec(W), ca.vec(dl), ca.vec(rh), ca.DM(gains.gamma),
                     ca.DM(gains.Theta_w), ca.DM(gains.Theta_delta), ca.DM(gains.Theta_rho))
    mine = [ca.substitute(laws[k], old, new) for k in L.PARAMS]
    args = [q, qd, qr, qdr, qddr, sig, W, dl, rh]
    f = ca.Function("cmp", args, [up.W_dot, up.delta_dot, up.rho_dot] + mine)
    rng = np.random.default_rng(0)
    for _ in range(10):
        vals = [rng.normal(size=a.shape) for a in args]
        vals[-1] = rng.uniform(0.2, 1.0, (2, 3))
        out = [np.array(o) for o in f(*vals)]
        for a, b in zip(out[:3], out[3:]):
            np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)
        assert np.abs(out[0]).max() > 0


# ---------------------------------------------------------------------------------------------
# the gain condition and the final claims: scalar and vector gains

def test_gain_condition_scalar_and_vector():
    scalar = L.check_gain_condition(L.LyapunovBounds.from_gains(paper_fnnsmc_gains(), switching_gain=None))
    assert scalar.holds and scalar.counterexample is None and "Ks_min" not in scalar.figures
    own = L.check_gain_condition(L.LyapunovBounds.from_gains(paper_fnnsmc_gains()))   # the gains' Ks = 0.09
    assert not own.holds and own.figures["Ks_min"] == 0.09 and own.counterexample["Ks"] == [0.09, 0.09]
    assert "(27) fails" in own.detail
    np.testing.assert_allclose(scalar.figures["k_min"], scalar.figures["gamma_max_eta"], rtol=1e-15)
    vec = L.check_gain_condition(L.LyapunovBounds(**VECTOR))
    assert not vec.holds and vec.counterexample["gamma"] == [0.3, 0.1]
    assert "robust_gain = max(gamma) eta meets it" in vec.detail
    fixed = L.LyapunovBounds(**VECTOR, robust_gain=0.3 * L.LyapunovBounds(**VECTOR).eta)
    assert L.check_gain_condition(fixed).holds


@pytest.mark.slow
def test_short_search_finds_the_vector_gain_counterexample(jsym):
    """k_r = gamma_j eta with differing gammas: the search finds (max gamma - min gamma) eta ||s||."""
    b = L.LyapunovBounds(**VECTOR)
    res = L.search_counterexample("corrected", b, samples=300, starts=1, iterations=60, jsym=jsym)
    m = margin_numpy(res.point, b, "corrected")
    np.testing.assert_allclose(res.max_margin, m, rtol=RTOL_AGREE, atol=ATOL_AGREE)
    assert m > L.CEX_MARGIN
    assert m <= (b.gamma_max - min(b.gamma)) * b.eta * b.s_max * (1 + 1e-9)
    ok = L.LyapunovBounds(**VECTOR, robust_gain=0.3 * b.eta)
    res = L.search_counterexample("corrected", ok, samples=300, starts=1, iterations=60, jsym=jsym)
    assert res.max_margin <= L.CEX_MARGIN and margin_numpy(res.point, ok, "corrected") <= ATOL_MARGIN


@pytest.mark.slow
def test_final_claims_scalar_and_vector(jsym):
    """The scalar paper preset and per-joint gains meeting the condition hold; k_r = gamma_j eta fails."""
    paper = L.LyapunovBounds.from_gains(paper_fnnsmc_gains(), switching_gain=None)
    c = L.check_full_final_claim("corrected", paper, samples=300, jsym=jsym)
    assert c.holds and c.method == "exact" and c.figures["chain_identity_exact"]
    b = L.LyapunovBounds(**VECTOR)
    good = L.LyapunovBounds(**VECTOR, robust_gain=0.3 * b.eta)
    e = L.check_full_final_claim("eps", good, samples=300, jsym=jsym)
    assert e.holds and e.figures["search_max_margin_minus_k_min_eps"] <= L.CEX_MARGIN
    bad = L.check_full_final_claim("corrected", b, samples=300, jsym=jsym)
    assert not bad.holds and bad.method == "sampled" and not bad.figures["gain_condition"]
    m = margin_numpy(bad.counterexample, b, "corrected")
    np.testing.assert_allclose(m, bad.counterexample["margin_Vdot_plus_sT_Kp_s"], rtol=RTOL_AGREE, atol=ATOL_AGREE)
    # the search reaches the supremum (max gamma - min gamma) eta s_max of this case
    np.testing.assert_allclose(m, (0.3 - 0.1) * b.eta * b.s_max, rtol=1e-6)


@pytest.mark.slow
def test_the_check_provider_appends_the_full_chain():
    from fnnsmc_cg.checks import EXTRA_CHECKS

    provider = EXTRA_CHECKS["paper"][-1]
    assert provider.__name__ == "_paper_lyapunov_full"
    results = provider(200)
    names = [r.name for r in results]
    assert names == FULL_STEPS + ["lyapunov_full:gain_condition", "lyapunov_full:final_claim",
                                  "lyapunov_full:final_claim_eps"]
    assert all(r.holds for r in results), [r.name for r in results if not r.holds]


# ---------------------------------------------------------------------------------------------
# vector gains in LyapunovBounds; the paper's chain refuses them

def test_bounds_accept_vectors_and_from_gains_passes_them():
    gains = paper_fnnsmc_gains(Theta_w=(10.0, 5.0), gamma=(0.001, 0.002), robust_gain=(3.0, 4.0))
    b = L.LyapunovBounds.from_gains(gains)
    assert b.theta_w == (10.0, 5.0) and b.gamma == (0.001, 0.002) and b.robust_gain == (3.0, 4.0)
    assert b.per_joint_fields == ["gamma", "theta_w", "robust_gain"]
    np.testing.assert_allclose(b.robust_gains(), [3.0, 4.0], rtol=0)
    assert b.to_dict()["robust_gain"] == [3.0, 4.0]
    scalar = L.LyapunovBounds.from_gains(paper_fnnsmc_gains())
    assert scalar.per_joint_fields == [] and "robust_gain" not in scalar.to_dict()
    np.testing.assert_allclose(scalar.joint_param_vector()[:2], [scalar.gamma] * 2, rtol=0)


def test_paper_chain_refuses_per_joint_gains():
    with pytest.raises(ConfigError, match=r"gamma: the paper's chain \(20\)-\(28\) takes one value for all joints"):
        L.check_final_claim("corrected", L.LyapunovBounds(gamma=(0.001, 0.002)))
    with pytest.raises(ConfigError, match="theta_delta: .*lyapunov_full_checks"):
        L.lyapunov_checks(L.LyapunovBounds(theta_delta=(1.0, 2.0)))
    with pytest.raises(ConfigError, match="robust_gain: the paper's chain"):
        L.search_counterexample("corrected", L.LyapunovBounds(robust_gain=1.0), samples=10)
    with pytest.raises(ConfigError, match="theta_w: the paper's chain"):
        L.LyapunovBounds(theta_w=(1.0, 2.0)).param_vector()


def test_bad_inputs(jsym):
    with pytest.raises(ConfigError, match=r"gamma: expected a scalar or 2 entries \(one per joint, n = len\(Kp\)\)"):
        L.LyapunovBounds(gamma=(0.1, 0.2, 0.3))
    with pytest.raises(ConfigError, match="robust_gain: expected values >= 0"):
        L.LyapunovBounds(robust_gain=-1.0)
    with pytest.raises(ConfigError, match="theta_rho: expected values > 0"):
        L.LyapunovBounds(theta_rho=(1.0, 0.0))
    with pytest.raises(ConfigError, match="bounds: expected gains for 2 joints"):
        L.search_counterexample("corrected", L.LyapunovBounds(Kp=(1.0,) * 3, P=(1.0,) * 3), samples=5, jsym=jsym)
    with pytest.raises(ConfigError, match="variant: expected one of corrected, eps for per-joint gains"):
        L.check_full_final_claim("printed")
    with pytest.raises(ConfigError, match="variant: expected one of corrected, eps"):
        L.search_counterexample("printed", samples=5, per_joint=True)
    with pytest.raises(ConfigError, match="jsym: expected JointGainSymbols"):
        L.check_row_bounds("jsym")
    with pytest.raises(ConfigError, match="bounds: expected a LyapunovBounds, got dict"):
        L.check_gain_condition({"gamma": 1.0})
    with pytest.raises(ConfigError, match="name: expected one of gamma"):
        L.LyapunovBounds().joint_vector("Kp")
    with pytest.raises(ConfigError, match="gains: expected"):
        L.check_full_law_matches_controller(gains={"Lambda": (1.0, 1.0)})
