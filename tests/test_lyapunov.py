"""Tests of symbolic.verify.lyapunov: the machine-checked Lyapunov proof of Theorem 1 (Section III.B).

The counterexample of the printed robust term (20) and the random points of the corrected one
are re-evaluated here *independently*: Vdot is the complex-step derivative of a NumPy V (23)
along a NumPy closed loop (21), (22) on the paper arm, with no use of the symbolic derivation.
:func:`margin_numpy` and :func:`random_point` also serve tests/test_lyapunov_full.py (per-joint gains).
"""
from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

import symbolic
from closed_form import paper_C as arm_C
from closed_form import paper_M as arm_M
from fnnsmc_cg.presets import paper_fnnsmc_gains
from symbolic.verify import counterexample as X
from symbolic.verify import lyapunov as L
from symbolic.verify import lyapunov_common as C
from symbolic.verify import lyapunov_derivation as D
from symbolic.verify import lyapunov_full as F
from symbolic.verify.canonical import is_zero
from symbolic.errors import ConfigError, ModelError
from symbolic.model.robot import paper_arm, paper_arm_printed, planar_arm
#: complex-step derivatives have no subtraction error: the margins of O(1) terms come out with an
#: absolute error of a few 1e-16; 1e-12 leaves room for the O(10) intermediate terms.
ATOL_MARGIN = 1e-12
#: the module's float margin and the independent one evaluate the same quantity by different
#: operation orders: 1e-9 relative plus 1e-12 absolute.
RTOL_AGREE, ATOL_AGREE = 1e-9, 1e-12

STEP_NAMES = [
    "lyapunov_step:error_dynamics_14", "lyapunov_step:error_dynamics_21", "lyapunov_step:derivative_24",
    "lyapunov_step:vdot_25", "lyapunov_step:skew_free", "lyapunov_step:skew_paper_arm",
    "lyapunov_step:integral_cancels", "lyapunov_step:W_cancels", "lyapunov_step:leakage_laws",
    "lyapunov_step:s_unit", "lyapunov_step:completion_of_squares", "lyapunov_step:trace_inequality",
    "lyapunov_step:Ks_dominates", "lyapunov_step:r_mismatch_absorbed",
]
MISPRINTS = ["printed_eq:15", "printed_eq:18", "printed_eq:19", "printed_eq:21", "printed_eq:22",
             "printed_eq:25", "printed_eq:26", "printed_eq:28", "printed_eq:Ks_bound", "printed_gap:r_fixed"]


@pytest.fixture(scope="module")
def sym():
    return L.lyapunov_symbols()


@pytest.fixture(scope="module")
def steps(sym):
    """The exact steps and the printed equations (no counterexample search: about 1 s)."""
    return {r.name: r for r in L.lyapunov_steps(sym)}


@pytest.fixture(scope="module")
def checks():
    """Everything, with the three counterexample searches of the final claims (about 5 s)."""
    return L.lyapunov_checks()


@pytest.fixture(scope="module")
def results(checks):
    return {r.name: r for r in checks}


# ---------------------------------------------------------------------------------------------
# independent NumPy closed loop on the paper arm (M, C: the hand-written closed form of tests/closed_form.py)

def _rows(values: np.ndarray, rows: int) -> np.ndarray:
    """The column ``values[r mod n]``, r < rows: a diagonal gain on the rows (it broadcasts over the columns)."""
    return values[np.arange(rows) % values.size][:, None]


def margin_numpy(pt: dict, b: L.LyapunovBounds, variant: str) -> float:
    """Vdot + s^T Kp s by a complex-step derivative of V (23) along (21), (22).

    The gains of ``b`` may be one number for all joints or one per joint: then V has the diagonal
    Theta's of the row gains and (22) the diagonal Gamma (row r of W, delta, rho belongs to joint
    r mod n), and (20) the robust gains ``k_r`` (``robust_gain``, or ``gamma_j eta``).
    """
    q, qd, s, sig = (np.asarray(pt[k], float) for k in ("q", "qdot", "s", "sigma"))
    hat = {k: np.asarray(pt[f"{k}_hat"], float) for k in L.PARAMS}
    star = {k: np.asarray(pt[f"{k}_star"], float) for k in L.PARAMS}
    r, De, xi = (np.asarray(pt[k], float) for k in ("r", "De", "xi"))
    n = s.size
    per_joint = {k: np.asarray(v, float) * np.ones(n)
                 for k, v in (("W", b.theta_w), ("delta", b.theta_delta), ("rho", b.theta_rho), ("gamma", b.gamma))}
    th = {k: _rows(per_joint[k], hat[k].shape[0]) for k in L.PARAMS}
    gr = {k: _rows(per_joint["gamma"], hat[k].shape[0]) for k in L.PARAMS}
    eta = (b.alpha_w ** 2 + b.alpha_delta ** 2 + b.alpha_rho ** 2) / 4
    k_r = per_joint["gamma"] * eta if b.robust_gain is None else np.asarray(b.robust_gain, float) * np.ones(n)
    Kp, P = np.diag(b.Kp), np.diag(b.P)
    nrm = math.sqrt(s @ s + b.eps ** 2) if variant == "eps" else np.linalg.norm(s)
    sign = -1.0 if variant == "printed" else 1.0
    tau_s = sign * k_r * s / nrm + b.Ks * np.sign(s)
    rhs = (star["W"] - hat["W"]) @ r - (Kp + arm_C(q, qd)) @ s - tau_s - P @ sig + De + xi
    rates = {"q": qd, "s": np.linalg.solve(arm_M(q), rhs), "sigma": s,
             "W": th["W"] * (np.outer(s, r) - nrm * gr["W"] * hat["W"]),
             "delta": -nrm * gr["delta"] * th["delta"] * hat["delta"],
             "rho": -nrm * gr["rho"] * th["rho"] * hat["rho"]}

    def V(state):
        x = state["s"]
        out = 0.5 * x @ arm_M(state["q"]) @ x + 0.5 * state["sigma"] @ P @ state["sigma"]
        for k in L.PARAMS:
            t = star[k] - state[k]
            out = out + 0.5 * np.sum(t * t / th[k])
        return out

    h = 1e-30
    state = {"q": q + 1j * h * rates["q"], "s": s + 1j * h * rates["s"], "sigma": sig + 1j * h * rates["sigma"]}
    for k in L.PARAMS:
        state[k] = hat[k] + 1j * h * rates[k]
    return float(V(state).imag / h) + float(s @ Kp @ s)


def random_point(rng, b: L.LyapunovBounds, sym) -> dict:
    def ball(shape, radius):
        u = rng.normal(size=shape)
        return u / np.linalg.norm(u) * radius * rng.uniform() ** (1 / u.size)

    alpha = {"W": b.alpha_w, "delta": b.alpha_delta, "rho": b.alpha_rho}
    pt = {"q": rng.uniform(-np.pi, np.pi, 2), "qdot": rng.uniform(-3, 3, 2),
          "s": rng.normal(size=2) * rng.choice([1e-3, 1.0, 10.0]), "sigma": rng.normal(size=2),
          "r": rng.uniform(0, 1, sym.n_rules), "De": ball(2, b.d_e), "xi": ball(2, b.xi_0)}
    for k in L.PARAMS:
        shp = sym.shapes[k]
        pt[f"{k}_star"] = ball(shp, alpha[k])
        pt[f"{k}_hat"] = rng.normal(size=shp) * rng.choice([0.1, 1.0, 5.0]) * alpha[k]
    return pt


def test_numpy_arm_matches_robot_module():
    arm = paper_arm()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        # same formulas, different operation order: 1e-12 absolute on O(1..5) entries
        np.testing.assert_allclose(arm_M(q), np.array(arm.M(q)), rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm_C(q, qd), np.array(arm.C(q, qd)), rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# the steps

@pytest.mark.parametrize("name", STEP_NAMES)
@pytest.mark.slow
def test_every_step_holds_exactly(steps, name):
    r = steps[name]
    assert r.holds, r.detail
    assert r.method == "exact"
    assert r.counterexample is None


@pytest.mark.slow
def test_result_names_unique_and_json(checks, steps):
    import json
    names = [r.name for r in checks]
    assert len(names) == len(set(names))
    assert set(STEP_NAMES + MISPRINTS) <= set(names)
    assert names == list(steps) + ["lyapunov_corrected_robust_term", "lyapunov_printed_robust_term",
                                   "lyapunov_eps_robust_term"]
    for r in checks:
        json.dumps(r.to_dict())


def test_identity_holds_detects_a_wrong_identity(sym):
    x, a = sym.tilde_norm["W"], sym.alpha["W"]
    assert L.identity_holds(x * (a - x) - a ** 2 / 4 + (x - a / 2) ** 2)
    assert not L.identity_holds(x * (a - x) + a ** 2 / 4 + (x - a / 2) ** 2)
    # a relation with the wrong cofactor does not certify
    s, ns, ins = sym.s, sym.s_norm, sym.s_norm_inv
    e = ca.dot(s, s) * ins - ns
    assert L.identity_holds(e, [(ns ** 2 - ca.dot(s, s), -ins), (ins * ns - 1, ns)])
    assert not L.identity_holds(e, [(ns ** 2 - ca.dot(s, s), ins), (ins * ns - 1, ns)])
    # an inverse pair: iTheta * Theta * y - y = 0 modulo iTheta Theta = 1, but not without it
    th, ith, y = sym.theta["W"], sym.theta_inv["W"], sym.gamma
    assert L.identity_holds(ith * th * y - y, inverses=[(ith, th)])
    assert not L.identity_holds(ith * th * y - y)


_STEP_FUNCS = (L.check_error_dynamics, L.check_estimate_equations, L.check_derivative, L.check_vdot, L.check_skew,
               L.check_integral_cancels, L.check_adaptive_cancellations, L.check_law_shapes, L.check_unit_vector,
               L.check_completion_of_squares, L.check_trace_inequality, L.check_robust_domination,
               L.check_rule_mismatch)


@pytest.mark.parametrize("sizes", [(1, 1, 1, 1), (3, 2, 1, 4), pytest.param((2, 25, 2, 5), marks=pytest.mark.slow)],
                         ids=["n1_N1", "n3_N2", "paper_grid_N25"])
@pytest.mark.slow
def test_steps_and_chains_at_other_sizes(sizes):
    """The identities hold for every size (the paper preset: n = 2, N = 25 grid rules, n_in = 2, m = 5)."""
    s = L.lyapunov_symbols(*sizes)
    for f in _STEP_FUNCS:
        out = f(s)
        for r in out if isinstance(out, list) else [out]:
            if r.name.startswith("lyapunov_step:"):
                assert r.holds, r.name
            elif r.name == "printed_eq:22":
                # r s^T (N x n) fits W (n x N) only when n == N
                assert r.holds == (sizes[0] == sizes[1])
            else:
                assert not r.holds, r.name
    assert all(L.chain_holds(s, v) for v in L.VARIANTS)


def test_printed_minus_corrected_margin_is_2_gamma_eta_norm(sym):
    diff = L.vdot_margin(sym, "printed") - L.vdot_margin(sym, "corrected")
    target = 2 * sym.gamma * L.eta_expr(sym) * ca.dot(sym.s, sym.s) * sym.s_norm_inv
    assert L.identity_holds(diff - target)
    assert not L.identity_holds(diff)


def test_vdot_is_free_of_sdot_and_P(sym):
    vd = L.lyapunov_derivative(sym, "corrected")
    assert is_zero(ca.jacobian(vd, sym.sdot))
    assert is_zero(ca.jacobian(vd, sym.P_vec))
    # without the W law's s r^T the r-dependence stays
    rates = dict(L.adaptive_laws(sym, "corrected"))
    rates["W"] = -sym.gamma * sym.theta["W"] * sym.s_norm * sym.hat["W"]
    vd2 = L.lyapunov_derivative(sym, "corrected", rates=rates)
    assert not is_zero(ca.jacobian(vd2, sym.r))


@pytest.mark.parametrize("model", [paper_arm(), paper_arm(payload=2.0), paper_arm_printed(),
                                   planar_arm([1.5, 1.0, 0.5], [0.6, 0.5, 0.3], gravity=(0.0, -9.81))],
                         ids=["paper", "payload", "printed", "planar3"])
def test_skew_on_models(model):
    r = L.check_skew_paper_arm(model)
    assert r.holds and r.method == "exact"


def test_skew_detects_a_wrong_C():
    m = paper_arm()
    bad = dataclasses.replace(m, C_expr=0 * m.C_expr)
    r = L.check_skew_paper_arm(bad)
    assert not r.holds
    cex = r.counterexample
    # independently: with C = 0 the form is x^T Mdot x, Mdot = dM/dq2 * qdot2
    dM = (arm_M(np.array(cex["q"]) + np.array([0, 1e-30j])).imag / 1e-30) * cex["qdot"][1]
    x = np.array(cex["x"])
    np.testing.assert_allclose(x @ dM @ x, cex["xT_N_x"], rtol=1e-9, atol=1e-12)  # same quantity, two codes
    assert abs(cex["xT_N_x"]) > 1e-6


# ---------------------------------------------------------------------------------------------
# the printed equations

@pytest.mark.parametrize("name", MISPRINTS)
def test_misprints_fail_with_counterexample(steps, name):
    r = steps[name]
    assert not r.holds
    assert r.counterexample
    assert r.detail


def _matrix(point, name, shape):
    """Rebuild a matrix symbol's value from the witness point (CasADi names entries column-major)."""
    rows, cols = shape
    out = np.zeros(shape)
    for k in range(rows * cols):
        out[k % rows, k // rows] = point.get(f"{name}_{k}", 0.0) if rows * cols > 1 else point.get(name, 0.0)
    return out


def test_printed_18_19_witness(steps, sym):
    for name in ("printed_eq:18", "printed_eq:19"):
        p = steps[name].counterexample["point"]
        Ws = _matrix(p, "W_star", sym.shapes["W"])
        Wh = _matrix(p, "W_hat", sym.shapes["W"])
        r = _matrix(p, "r", (sym.n_rules, 1)).ravel()
        xi = _matrix(p, "xi", (sym.n, 1)).ravel()
        Wt = Ws - Wh
        if name == "printed_eq:18":     # f_hat = W~ r as printed
            lhs = (Ws @ r + xi) - Wt @ r
        else:                           # f* - f_hat as printed
            lhs = Ws @ r - Wh @ r
        assert np.any(lhs != Wt @ r + xi)   # integers: exact


def test_printed_28_witness(steps):
    p = steps["printed_eq:28"].counterexample["point"]
    x, a = p["n_W_tilde"], p["alpha_W"]
    assert x * (a - x) + a ** 2 / 4 > -(x - a / 2) ** 2     # the printed inequality fails here


def test_printed_22_shapes(steps, sym):
    r = steps["printed_eq:22"]
    W = np.zeros(sym.shapes["W"])
    assert np.outer(np.ones(sym.n_rules), np.ones(sym.n)).shape != W.shape
    assert list(np.outer(np.ones(sym.n), np.ones(sym.n_rules)).shape) == r.figures["s_rT_shape"]


def test_paper_Ks_below_de(steps):
    r = steps["printed_eq:Ks_bound"]
    t = np.linspace(0, 10, 100001)
    de = np.max(np.hypot(0.5 * np.sin(t), 0.5 * np.sin(t)))
    # the grid on [0, 10] reaches |sin t| = 1 to within 1e-9
    np.testing.assert_allclose(r.figures["d_e"], de, rtol=1e-8)
    assert r.figures["Ks"] < de
    assert L.check_paper_gains(d_e=0.05, xi_0=0.0).holds


# ---------------------------------------------------------------------------------------------
# the final claims, re-evaluated independently

@pytest.mark.slow
def test_printed_counterexample_is_positive_independently(results):
    r = results["lyapunov_printed_robust_term"]
    assert not r.holds and r.method == "sampled" and r.samples > 0
    cex = r.counterexample
    b = L.LyapunovBounds()
    assert cex["params"] == b.to_dict()
    m = margin_numpy(cex, b, "printed")
    assert m > 0
    np.testing.assert_allclose(m, cex["margin_Vdot_plus_sT_Kp_s"], rtol=RTOL_AGREE, atol=ATOL_AGREE)
    # the search reaches the supremum 2 gamma eta s_max of the chain's remainder (1e-9: float rounding of the
    # O(1) terms that cancel there; a weaker local method stalls at half of it)
    np.testing.assert_allclose(m, 2 * b.gamma * b.eta * b.s_max, rtol=1e-9)
    # the point lies in the bounded sets
    assert np.linalg.norm(cex["W_star"]) <= b.alpha_w * (1 + 1e-12)
    assert np.linalg.norm(cex["delta_star"]) <= b.alpha_delta * (1 + 1e-12)
    assert np.linalg.norm(cex["rho_star"]) <= b.alpha_rho * (1 + 1e-12)
    assert np.linalg.norm(cex["De"]) <= b.d_e * (1 + 1e-12)
    assert np.linalg.norm(cex["xi"]) <= b.xi_0 * (1 + 1e-12)
    assert np.all((np.array(cex["r"]) >= 0) & (np.array(cex["r"]) <= 1))
    # with the corrected sign the same point is no counterexample
    assert margin_numpy(cex, b, "corrected") <= ATOL_MARGIN


@pytest.mark.slow
@pytest.mark.parametrize("bounds", [L.LyapunovBounds(),
                                    L.LyapunovBounds(alpha_w=10.0, alpha_delta=3.0, alpha_rho=0.5, gamma=0.5,
                                                     theta_w=2.0, xi_0=0.0)], ids=["default", "large"])
def test_corrected_nonpositive_at_random_points(bounds, sym):
    rng = np.random.default_rng(11)
    worst = -np.inf
    for _ in range(1500):
        worst = max(worst, margin_numpy(random_point(rng, bounds, sym), bounds, "corrected"))
    assert worst <= ATOL_MARGIN


@pytest.mark.slow
def test_corrected_nonpositive_near_tight_point(results):
    """Around the printed counterexample the corrected margin is ~0: perturbations stay <= 0."""
    b = L.LyapunovBounds()
    cex = results["lyapunov_printed_robust_term"].counterexample
    rng = np.random.default_rng(5)
    for _ in range(300):
        pt = {}
        for k, v in cex.items():
            if k in ("params", "margin_Vdot_plus_sT_Kp_s"):
                continue
            pt[k] = np.asarray(v, float) * (1 + 1e-3 * rng.normal(size=np.shape(v)))
        for k, rad in (("W_star", b.alpha_w), ("delta_star", b.alpha_delta), ("rho_star", b.alpha_rho),
                       ("De", b.d_e), ("xi", b.xi_0)):
            pt[k] = pt[k] * min(1.0, rad / np.linalg.norm(pt[k]))
        assert margin_numpy(pt, b, "corrected") <= ATOL_MARGIN


@pytest.mark.slow
def test_eps_margin_below_gamma_eta_eps(sym):
    b = L.LyapunovBounds(eps=0.05)
    bound = b.gamma * b.eta * b.eps
    rng = np.random.default_rng(2)
    for _ in range(500):
        pt = random_point(rng, b, sym)
        pt["s"] = pt["s"] * 1e-2
        assert margin_numpy(pt, b, "eps") <= bound + ATOL_MARGIN


@pytest.mark.parametrize("variant", L.VARIANTS)
def test_margin_function_matches_numpy(variant, sym):
    b = L.LyapunovBounds()
    f = L.vdot_margin_function(variant, sym=sym)
    p = b.param_vector()
    rng = np.random.default_rng(7)
    for _ in range(20):
        pt = random_point(rng, b, sym)
        pt = {k: np.asarray(v).tolist() for k, v in pt.items()}
        z = L.point_vector(pt, sym)
        np.testing.assert_allclose(float(f(z, p)), margin_numpy(pt, b, variant), rtol=RTOL_AGREE, atol=ATOL_AGREE)


@pytest.mark.slow
@pytest.mark.parametrize("bounds", [L.LyapunovBounds(alpha_w=10.0, alpha_delta=3.0, alpha_rho=0.5, gamma=0.5,
                                                     theta_w=2.0, xi_0=0.0),
                                    L.LyapunovBounds(alpha_w=0.5, d_e=0.0, xi_0=2.0, gamma=1e-4)],
                         ids=["large_gamma", "small_gamma"])
def test_final_claims_other_bounds(bounds, sym):
    p = L.check_final_claim("printed", bounds, samples=500, sym=sym)
    assert not p.holds
    m = margin_numpy(p.counterexample, bounds, "printed")
    np.testing.assert_allclose(m, p.counterexample["margin_Vdot_plus_sT_Kp_s"], rtol=RTOL_AGREE, atol=ATOL_AGREE)
    assert m > L.CEX_MARGIN
    c = L.check_final_claim("corrected", bounds, samples=500, sym=sym)
    assert c.holds and c.figures["search_max_margin"] <= L.CEX_MARGIN


@pytest.mark.slow
def test_final_claims_with_the_paper_preset(sym):
    """The paper preset's numbers (alpha_w = 100, ...): the printed sign still fails, the corrected holds."""
    with pytest.raises(ConfigError, match="gains: expected a symbolic.control.fnnsmc.FNNSMCGains, got dict"):
        L.LyapunovBounds.from_gains({"alpha_w": 1.0})
    b = L.LyapunovBounds.from_gains(paper_fnnsmc_gains(), switching_gain=None)   # the theorem's Ks = d_e + xi_0
    assert b.alpha_w == paper_fnnsmc_gains().alpha_w
    p = L.check_final_claim("printed", b, samples=300, sym=sym)
    m = margin_numpy(p.counterexample, b, "printed")
    assert not p.holds and m > L.CEX_MARGIN
    # here the printed margin reaches 2 gamma eta s_max (the chain's remainder) up to 1e-6 relative
    np.testing.assert_allclose(m, 2 * b.gamma * b.eta * b.s_max, rtol=1e-6)
    c = L.check_final_claim("corrected", b, samples=300, sym=sym)
    assert c.holds
    # the gains' own Ks = 0.09 < d_e + xi_0 = 0.807: the claim is not proved, the search finds a counterexample
    own = L.LyapunovBounds.from_gains(paper_fnnsmc_gains())
    assert own.Ks == (0.09, 0.09) and not own.Ks_condition
    c = L.check_final_claim("corrected", own, samples=300, sym=sym)
    assert not c.holds and c.method == "sampled"
    m = margin_numpy(c.counterexample, own, "corrected")
    assert m > L.CEX_MARGIN


@pytest.mark.slow
def test_corrected_and_eps_final_results(results):
    c = results["lyapunov_corrected_robust_term"]
    assert c.holds and c.method == "exact" and c.figures["chain_identity_exact"]
    assert c.figures["search_max_margin"] <= L.CEX_MARGIN
    e = results["lyapunov_eps_robust_term"]
    assert e.holds and e.figures["search_max_margin_minus_gamma_eta_eps"] <= L.CEX_MARGIN


def test_old_import_paths_are_the_split_modules():
    """symbolic.verify.lyapunov still exports the names that moved to lyapunov_derivation, counterexample,
    lyapunov_common and lyapunov_full."""
    for name in ("LyapunovBounds", "SearchResult", "CEX_MARGIN", "vdot_margin_function", "search_counterexample",
                 "point_vector", "joint_margin_function"):
        assert getattr(L, name) is getattr(X, name), name
    for name in ("PARAMS", "VARIANTS", "LyapunovSymbols", "lyapunov_symbols", "eta_expr", "robust_term",
                 "adaptive_laws", "closed_loop_rhs", "lyapunov_function", "lyapunov_derivative", "vdot_margin",
                 "JOINT_VARIANTS", "JointGainSymbols", "joint_gain_symbols", "joint_vdot_margin"):
        assert getattr(L, name) is getattr(D, name), name
    assert L.identity_holds is C.identity_holds
    for name in F.__all__:
        assert getattr(L, name) is getattr(F, name), name
    assert set(F.__all__) <= set(L.__all__)
    assert all(hasattr(L, n) for n in L.__all__)
    for name in ("lyapunov_checks", "lyapunov_full_checks", "lyapunov_full_steps", "lyapunov_steps"):
        assert getattr(symbolic, name) is getattr(L, name), name


@pytest.mark.slow
def test_short_search_decides_both_signs(sym):
    """A small search (100 samples, one start, 30 sweeps) already separates the printed and the corrected sign."""
    b = L.LyapunovBounds()
    pr = L.search_counterexample("printed", b, samples=100, starts=1, iterations=30, sym=sym)
    co = L.search_counterexample("corrected", b, samples=100, starts=1, iterations=30, sym=sym)
    assert margin_numpy(pr.point, b, "printed") > L.CEX_MARGIN
    assert co.max_margin <= L.CEX_MARGIN
    assert margin_numpy(co.point, b, "corrected") <= ATOL_MARGIN


@pytest.mark.slow
def test_search_counts_and_zero_iterations(sym):
    """iterations=0: the random samples only (no ascent evaluation); the result is the best sample."""
    b = L.LyapunovBounds()
    r0 = L.search_counterexample("printed", b, samples=50, iterations=0, sym=sym)
    assert r0.ascent_evaluations == 0 and r0.samples == 50
    r1 = L.search_counterexample("printed", b, samples=50, iterations=5, sym=sym)
    assert r1.ascent_evaluations > 0 and r1.max_margin >= r0.max_margin
    f, p = L.vdot_margin_function("printed", sym=sym), b.param_vector()
    np.testing.assert_allclose(float(f(L.point_vector(r1.point, sym), p)), r1.max_margin, rtol=1e-12, atol=1e-15)


# ---------------------------------------------------------------------------------------------
# bad input

def test_bad_inputs(sym):
    with pytest.raises(ConfigError, match="n: expected an integer >= 1"):
        L.lyapunov_symbols(n=0)
    with pytest.raises(ConfigError, match="variant: expected one of printed, corrected, eps"):
        L.robust_term(sym, "minus")
    with pytest.raises(ConfigError, match="variant"):
        L.check_final_claim("plus")
    with pytest.raises(ConfigError, match="alpha_w: expected values > 0"):
        L.LyapunovBounds(alpha_w=-1.0)
    with pytest.raises(ConfigError, match="d_e: expected values >= 0"):
        L.LyapunovBounds(d_e=-0.1)
    with pytest.raises(ConfigError, match=r"P: expected shape \(3,\), got shape \(2,\)"):
        L.LyapunovBounds(Kp=(1.0, 2.0, 3.0))
    with pytest.raises(ConfigError, match="Kp: expected one gain per joint"):
        L.LyapunovBounds(Kp=(), P=())
    with pytest.raises(ConfigError, match="samples: expected an integer >= 1"):
        L.search_counterexample("printed", samples=0)
    with pytest.raises(ConfigError, match="bounds: expected a LyapunovBounds, got dict"):
        L.search_counterexample("printed", bounds={"alpha_w": 1.0})
    with pytest.raises(ModelError, match="model: expected a RobotModel, got str"):
        L.check_skew_paper_arm("paper")
    with pytest.raises(ModelError, match="model: expected a RobotModel with 2 joints, got 'planar_arm' with 3"):
        L.vdot_margin_function("corrected", model=planar_arm([1.0, 1.0, 1.0], [1.0, 1.0, 1.0]))
    with pytest.raises(ConfigError, match="sym: expected LyapunovSymbols"):
        L.check_skew("sym")
    with pytest.raises(ConfigError, match="d_e: expected values >= 0"):
        L.check_paper_gains(d_e=-1.0)
    with pytest.raises(ConfigError, match="relations: cofactor shape"):
        L.identity_holds(sym.s[0], [(sym.s, ca.SX.ones(3, 1))])
