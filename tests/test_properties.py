"""Property checks of Section II (eqs. 2-5) and the printed-vs-derived comparison (symbolic.verify.properties)."""
import math
import time

import casadi as ca
import numpy as np
import pytest

from closed_form import paper_M, paper_parameters
from symbolic import paper_data
from symbolic.verify import properties as P
from symbolic.model import robot
from symbolic.verify import skew as S
from symbolic.errors import ConfigError, ModelError

ARMS = {
    "paper": robot.paper_arm,
    "planar3_point": lambda: robot.planar_arm([1.5, 1.0, 0.5], [0.6, 0.5, 0.3], link="point"),
    "planar3_rod": lambda: robot.planar_arm([1.5, 1.0, 0.5], [0.6, 0.5, 0.3], link="rod"),
    "puma560": robot.puma560,
}


@pytest.fixture(scope="module")
def puma():
    return robot.puma560()


# ---------------------------------------------------------------------------------------------
# P2

@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n == "puma560" else n for n in ARMS])
def test_skew_symmetry_exact_for_derived_models(name):
    r = P.check_skew_symmetry(ARMS[name]())
    assert r.name == "P2_skew_symmetry" and r.holds and r.method == "exact"
    assert r.figures["skew_exactly_zero"] is True        # N + N^T reduces to exactly zero
    assert r.figures["coriolis_vector_matches"] is True
    assert r.counterexample is None


def _bad_C(arm, k):
    """C + k [[qd2, -qd1], [0, 0]]: the extra term annihilates qdot but is not skew."""
    qd = arm.qdot
    K = ca.blockcat([[qd[1], -qd[0]], [0, 0]])
    return ca.Function("C_bad", [arm.q, qd], [arm.C_expr + k * K])


def closed_form_N(qv, qdv, Cv, payload=0.0):
    """Mdot - 2C for the two-link arm from the hand-written M of tests/closed_form.py (independent of the
    model code): Mdot = dM/dq qdot by a complex step (exact to rounding)."""
    h = 1e-30
    Mdot = sum(paper_M(np.asarray(qv, complex) + 1j * h * np.eye(2)[k], payload).imag / h * qdv[k] for k in range(2))
    return Mdot - 2 * Cv


@pytest.mark.parametrize("k", [0.7, -3.0])
def test_bad_C_breaks_skew_symmetry_but_not_the_coriolis_vector(k):
    arm = robot.paper_arm()
    Cb = _bad_C(arm, k)
    r = P.check_skew_symmetry(arm, Cb)
    assert not r.holds and r.method == "exact"
    assert r.figures["skew_symmetric"] is False and r.figures["coriolis_vector_matches"] is True
    cex = r.counterexample
    qv, qdv, xv = (np.array(cex[key]) for key in ("q", "qdot", "x"))
    N = closed_form_N(qv, qdv, np.array(Cb(qv, qdv)))
    # x^T N x recomputed independently; 1e-12: a few double operations on O(10) numbers
    np.testing.assert_allclose(xv @ N @ xv, cex["xT_N_x"], rtol=1e-12, atol=1e-12)
    assert abs(cex["xT_N_x"]) > 1e-3                  # a genuine counterexample, not rounding
    # the extra term really leaves C qdot unchanged at that point
    np.testing.assert_allclose(np.array(Cb(qv, qdv)) @ qdv, np.array(arm.C(qv, qdv)) @ qdv, rtol=1e-12, atol=1e-12)


def test_skew_but_wrong_coriolis_vector_is_caught():
    arm = robot.paper_arm()
    S = ca.DM([[0.0, 1.0], [-1.0, 0.0]])               # skew: keeps eq. (3), changes C qdot
    r = P.check_skew_symmetry(arm, arm.C_expr + S)
    assert not r.holds
    assert r.figures["skew_symmetric"] is True and r.figures["coriolis_vector_matches"] is False
    assert set(r.counterexample) >= {"q", "qdot", "C_qdot", "derived_coriolis_vector"}


def test_sampled_fallback_when_C_is_not_polynomial():
    arm = robot.paper_arm()
    qd = arm.qdot
    # numerically the model's C, but written with exp of a velocity: no canonical form
    one = ca.exp(qd[0]) * ca.exp(-qd[0])
    C_np = ca.Function("C_np", [arm.q, qd], [arm.C_expr * one])
    r = P.check_skew_symmetry(arm, C_np, samples=256)
    assert r.holds and r.method == "sampled" and r.samples == 256
    bad = ca.Function("C_np_bad", [arm.q, qd], [_bad_C(arm, 0.5)(arm.q, qd) * one])
    r = P.check_skew_symmetry(arm, bad, samples=256)
    assert not r.holds and r.method == "sampled" and r.figures["max_abs_N_plus_NT"] > 0.1
    assert r.figures["coriolis_vector_matches"] is True


def test_skew_symmetry_of_the_printed_model_own_C():
    r = P.check_skew_symmetry(robot.paper_arm_printed())
    assert r.holds and r.method == "exact"


# ---------------------------------------------------------------------------------------------
# printed vs derived

@pytest.mark.parametrize("payload", [0.0, 2.0])
def test_printed_model_finding(payload):
    results = P.compare_printed(robot.paper_arm_printed(payload), robot.paper_arm(payload))
    names = [r.name for r in results]
    assert names == ([f"printed_vs_derived:M[{i},{j}]" for i in range(2) for j in range(2)]
                     + [f"printed_vs_derived:C[{i},{j}]" for i in range(2) for j in range(2)]
                     + ["printed_vs_derived:G[0]", "printed_vs_derived:G[1]"])
    failing = [r.name for r in results if not r.holds]
    assert failing == ["printed_vs_derived:G[0]"]
    g1 = results[8]
    assert g1.method == "exact" and "cos(q_0)" in g1.figures["difference"] and "cos(q_1)" in g1.figures["difference"]
    # hand: printed - derived = (m1 + m2) l1 g (cos q2 - cos q1), largest magnitude 2 (m1 + m2) l1 g
    m1, m2, l1, _, g = paper_parameters(payload)
    a = (m1 + m2) * l1 * g
    qv = np.array(g1.counterexample["q"])
    np.testing.assert_allclose(g1.counterexample["difference"], a * (np.cos(qv[1]) - np.cos(qv[0])),
                               rtol=1e-12, atol=1e-12)   # a few double operations
    # 1e-9: the refined maximiser sits at q1 = 0, q2 = pi up to the optimiser's tolerance
    np.testing.assert_allclose(g1.figures["max_abs_difference"], 2 * a, rtol=1e-9)


def test_compare_printed_detects_a_wrong_inertia_entry():
    good = robot.paper_arm_printed()
    wrong_M = good.M_expr + ca.blockcat([[0, 0], [0, 0.1 * ca.cos(good.q[1])]])
    wrong = robot.RobotModel(name="wrong", n=2, q=good.q, qdot=good.qdot, M_expr=wrong_M, C_expr=good.C_expr,
                             G_expr=good.G_expr, friction=good.friction, kind="printed")
    results = {r.name: r for r in P.compare_printed(wrong, robot.paper_arm())}
    assert not results["printed_vs_derived:M[1,1]"].holds
    np.testing.assert_allclose(results["printed_vs_derived:M[1,1]"].figures["max_abs_difference"], 0.1, rtol=1e-9)
    assert results["printed_vs_derived:M[0,0]"].holds


@pytest.mark.slow
def test_check_model_of_printed_model_includes_the_comparison():
    names = [r.name for r in P.check_model(robot.paper_arm_printed(), samples=256)]
    assert names[:3] == ["P1_inertia", "P2_skew_symmetry", "P3_bounds"]
    assert "printed_vs_derived:G[0]" in names and len(names) == 13


# ---------------------------------------------------------------------------------------------
# P1

def paper_eigen_extremes(payload, n_grid=4001):
    """Eigenvalues of the hand-written M (tests/closed_form.py) over q2 in [0, pi] (M depends on cos q2 only;
    the grid contains q2 = 0 and pi, i.e. c2 = +1 and -1)."""
    eig = np.array([np.linalg.eigvalsh(paper_M([0.0, q2], payload)) for q2 in np.linspace(0.0, np.pi, n_grid)])
    return eig[:, 0].min(), eig[:, -1].max()


@pytest.mark.parametrize("payload", [0.0, 2.0])
@pytest.mark.parametrize("samples", [16, 4096])
@pytest.mark.slow
def test_inertia_bounds_against_closed_form(payload, samples):
    r = P.check_inertia(robot.paper_arm(payload), samples=samples)
    true_m1, true_m2 = paper_eigen_extremes(payload)
    f = r.figures
    assert r.holds and f["symmetric"] and f["symmetry_method"] == "exact"
    # PD is certified when the grid is fine enough: m1_lower > 0 (not with 16 points, delta ~ 0.4)
    assert f["positive_definite_certified"] == (f["m1_lower"] > 0) == (samples == 4096)
    assert f["dependent_angles"] == ["q_1"] and r.samples == samples
    # the certificate brackets the true extremes, however coarse the grid
    assert f["m1_lower"] <= true_m1 <= f["m1"] + 1e-12
    assert f["m2"] - 1e-12 <= true_m2 <= f["m2_upper"]
    # 1e-9: the refinement converges to the extremes (at q2 = 0); the closed-form grid contains c2 = 1
    np.testing.assert_allclose([f["m1"], f["m2"]], [true_m1, true_m2], rtol=1e-9)


@pytest.mark.slow
def test_inertia_sampled_for_six_joints(puma):
    r = P.check_inertia(puma, samples=512)
    assert r.holds and "no Lipschitz certificate" in r.detail and "m1_lower" not in r.figures
    assert "positive definiteness only sampled, not certified" in r.detail
    assert r.figures["positive_definite_certified"] is False
    assert 0 < r.figures["m1"] < r.figures["m2"]


def test_inertia_not_positive_definite_is_caught():
    arm = robot.paper_arm()
    neg = robot.RobotModel(name="neg", n=2, q=arm.q, qdot=arm.qdot, M_expr=arm.M_expr - 0.5 * ca.DM.eye(2),
                           C_expr=arm.C_expr, G_expr=arm.G_expr, friction=arm.friction)
    r = P.check_inertia(neg, samples=256)
    assert not r.holds and r.counterexample["min_eigenvalue"] < 0
    qv = np.array(r.counterexample["q"])
    np.testing.assert_allclose(np.linalg.eigvalsh(np.array(neg.M(qv)))[0], r.counterexample["min_eigenvalue"],
                               rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# P3, P4

@pytest.mark.slow
def test_bounds_of_the_paper_arm_against_hand_values():
    r = P.check_bounds(robot.paper_arm())
    m1, m2, l1, l2, GRAV = paper_parameters()
    # G = [(m1+m2) l1 g c1 + m2 l2 g c12, m2 l2 g c12]; c1 and c12 range independently over [-1, 1],
    # ||G||^2 is largest at c1 = c12 = 1: G_k^2 = ((m1+m2) l1 g + m2 l2 g)^2 + (m2 l2 g)^2
    G_k = math.hypot((m1 + m2) * l1 * GRAV + m2 * l2 * GRAV, m2 * l2 * GRAV)
    # C qdot = m2 l1 l2 sin(q2) [-(2 a b + b^2), a^2] for qdot = (a, b) = (cos phi, sin phi)
    phi = np.linspace(0, 2 * np.pi, 1_000_001)
    a, b = np.cos(phi), np.sin(phi)
    C_k = m2 * l1 * l2 * np.sqrt((2 * a * b + b ** 2) ** 2 + a ** 4).max()
    f = r.figures
    assert r.holds and f["C_qdot_homogeneous_degree2"] and f["homogeneity_method"] == "exact"
    np.testing.assert_allclose(f["G_k"], G_k, rtol=1e-12)    # maximiser q = 0 found exactly
    assert f["G_k"] <= f["G_k_upper"]
    # 1e-9: the phi grid resolves the maximum to ~1e-11, the refinement to the optimiser's tolerance
    np.testing.assert_allclose(f["C_k"], C_k, rtol=1e-9)
    assert f["F_k"] == 0.0
    np.testing.assert_allclose(f["F_0"], math.hypot(*paper_data.COULOMB), rtol=1e-15)


def test_friction_bounds_with_viscous_terms():
    fr = robot.Friction((1.0, 2.0), (0.3, 0.7), "tanh")
    r = P.check_bounds(robot.planar_arm([1, 1], [1, 1], friction=fr), samples=256)
    assert r.holds
    np.testing.assert_allclose([r.figures["F_k"], r.figures["F_0"]], [0.7, math.sqrt(5.0)], rtol=1e-15)
    assert r.figures["friction_bound_max_slack"] <= 0


@pytest.mark.slow
def test_bounds_puma(puma):
    r = P.check_bounds(puma, samples=512)
    assert r.holds and r.figures["C_k"] > 0 and r.figures["G_k"] > 0 and "G_k_upper" not in r.figures


def _de(expr_of_t):
    t = ca.SX.sym("t")
    return ca.Function("De", [t], [expr_of_t(t)])


def test_disturbance_bound_paper():
    r = P.check_disturbance(_de(lambda t: ca.vertcat(0.5 * ca.sin(t), 0.5 * ca.sin(t))), (0, 2 * np.pi))
    assert r.name == "P4_disturbance_bound" and r.holds and r.method == "sampled"
    np.testing.assert_allclose(r.figures["d_e"], 0.5 * math.sqrt(2), rtol=1e-12)  # max at t = pi/2 (or 3pi/2)


@pytest.mark.slow
def test_disturbance_bound_experiment():
    r = P.check_disturbance(_de(lambda t: ca.vertcat(0.5 * ca.sin(t) + 25 * ca.sin(15 * t),
                                                    0.5 * ca.sin(t) + 50 * ca.sin(15 * t))),
                            (0, 2 * np.pi), samples=2001, name="P4_disturbance_bound:x")
    t = np.linspace(0, 2 * np.pi, 2_000_001)
    ref = np.hypot(0.5 * np.sin(t) + 25 * np.sin(15 * t), 0.5 * np.sin(t) + 50 * np.sin(15 * t)).max()
    assert r.name == "P4_disturbance_bound:x"
    # 1e-9: the dense grid resolves the smooth maximum to ~1e-10 relative
    np.testing.assert_allclose(r.figures["d_e"], ref, rtol=1e-9)
    assert r.figures["d_e"] >= ref - 1e-12


# ---------------------------------------------------------------------------------------------
# bad input

def test_bad_inputs():
    arm = robot.paper_arm()
    with pytest.raises(ModelError, match="model: expected a RobotModel, got str"):
        P.check_inertia("paper")
    with pytest.raises(ConfigError, match="samples: expected an integer >= 1"):
        P.check_bounds(arm, samples=0)
    with pytest.raises(ModelError, match="derived: expected a RobotModel with 2 joints, got .puma560. with 6"):
        P.compare_printed(robot.paper_arm_printed(), robot.puma560())
    with pytest.raises(ConfigError, match="disturbance: expected a casadi.Function"):
        P.check_disturbance(lambda t: t, (0, 1))
    with pytest.raises(ConfigError, match="disturbance: expected one scalar input"):
        P.check_disturbance(arm.G, (0, 1))
    with pytest.raises(ConfigError, match="t_range: expected"):
        P.check_disturbance(_de(lambda t: ca.sin(t)), (1, 0))


_C_EXPECTED = r"C: expected a casadi.Function \(q, qdot\) -> \(2, 2\) or an SX expression of model.q and model.qdot, got "
_z = ca.SX.sym("z", 2)


@pytest.mark.parametrize("make_C, got", [
    (lambda arm: ca.SX.zeros(3, 3), r"an SX matrix of shape \(3, 3\)"),
    (lambda arm: ca.SX.eye(2) * _z[0], r"an SX expression of other symbols \['z_0'\]"),
    (lambda arm: arm.C_expr + ca.SX.eye(2) * ca.SX.sym("q", 2)[0], r"an SX expression of other symbols \['q_0'\]"),  # same name, other node
    (lambda arm: arm.G, r"a Function paper_arm_G with inputs \[\(2, 1\)\]"),
    (lambda arm: ca.Function("Cz", [arm.q, arm.qdot], [ca.SX.eye(2) * _z[1]], {"allow_free": True}),
     r"a Function Cz with free symbols \['z_1'\]"),
    (lambda arm: ca.Function("Ct", [arm.qdot.T, arm.q], [arm.C_expr]), r"a Function Ct with inputs \[\(1, 2\), \(2, 1\)\]"),
    (lambda arm: np.zeros((2, 2)), "ndarray"),
], ids=["shape", "foreign_sx", "same_name_other_symbol", "function_shape", "free_function", "transposed_input",
        "ndarray"])
def test_bad_C_is_one_line_model_error(make_C, got):
    arm = robot.paper_arm()
    with pytest.raises(ModelError, match=_C_EXPECTED + got) as info:
        P.check_skew_symmetry(arm, make_C(arm), samples=16)
    assert "\n" not in str(info.value)


# ---------------------------------------------------------------------------------------------
# P2 beyond the canonical budget: the structural proof

def general_dh_arm(n=6):
    """A general DH arm: non-special twists and offsets, full (non-diagonal) inertia tensors."""
    twists = [0.3, -1.1, 0.7, 0.5, -0.4, 1.2]
    offsets = [0.2, -0.5, 0.1, 0.3, -0.2, 0.4]
    links = []
    for i in range(n):
        inertia = ((0.05 + 0.01 * i, 0.002, -0.001), (0.002, 0.04 + 0.01 * i, 0.003), (-0.001, 0.003, 0.03 + 0.005 * i))
        links.append(robot.DHLink(0.1 * (i + 1), 0.3 - 0.03 * i, twists[i], 2.0 - 0.2 * i, (0.05, -0.02, 0.03),
                                  inertia, offsets[i]))
    return robot.dh_arm(links, name=f"general{n}")


@pytest.fixture(scope="module")
def general6():
    return general_dh_arm(6)


@pytest.mark.slow
def test_structural_proof_for_a_general_six_joint_arm():
    t0 = time.perf_counter()
    arm = general_dh_arm(6)
    r = P.check_skew_symmetry(arm)
    elapsed = time.perf_counter() - t0
    assert r.holds and r.method == "exact" and r.samples is None and r.counterexample is None
    f = r.figures
    assert f["proof"] == "structural" and "work budget" in f["canonical_failed"]
    assert f["lemma_skew"] and f["lemma_coriolis"] and f["M_symmetry_proof"] == "structurally identical entries"
    assert f["link_points"] == P.LINK_POINTS and f["link_max_rel_error"] <= P.LINK_RTOL
    assert "structural: Christoffel lemma exact over free symbols + C = Christoffel(M) checked at 32 points" in r.detail
    # measured 7.5 s alone, 22 s with the 2 cores shared by 4 other test runs (2.5 s of it the canonical attempt);
    # unbudgeted: > 20 min
    assert elapsed < 120.0, elapsed


@pytest.mark.slow
def test_trig_canonical_form_is_used_first():
    r = P.check_skew_symmetry(robot.puma560())
    assert r.method == "exact" and r.figures["proof"] == "trig canonical form" and "trig canonical form" in r.detail


@pytest.mark.parametrize("n", [1, 2, 6])
@pytest.mark.slow
def test_christoffel_lemma(n):
    lemma = P.christoffel_lemma(n)
    assert lemma["skew"] and lemma["coriolis"]
    assert lemma["symbols"] == n * n * (n + 1) // 2 + n      # d_ijk = d_jik shared, plus u


@pytest.mark.slow
def test_a_wrong_christoffel_formula_fails_the_lemma(monkeypatch, general6):
    # d_jki -> d_ijk in c_ijk: the lemma must catch it, and P2 then falls back to (passing) samples
    monkeypatch.setattr(S, "_christoffel_symbol", lambda d, i, j, k: 0.5 * (d[(i, j, k)] + d[(i, k, j)] - d[(i, j, k)]))
    lemma = P.christoffel_lemma(3)
    assert not lemma["skew"]
    r = P.check_skew_symmetry(general6, samples=64)
    assert r.method == "sampled" and r.figures["proof"] is None
    assert "Christoffel lemma failed" in r.figures["structural_failed"]


@pytest.mark.slow
def test_derived_kind_with_a_wrong_C_is_not_proven(general6):
    arm = general6
    qd = arm.qdot
    K = ca.SX.zeros(6, 6)
    K[0, 1], K[1, 0] = 0.3 * qd[2], 0.3 * qd[2]              # symmetric: breaks eq. (3)
    bad = robot.RobotModel(name="bad", n=6, q=arm.q, qdot=qd, M_expr=arm.M_expr, C_expr=arm.C_expr + K,
                           G_expr=arm.G_expr, friction=arm.friction, kind="derived")
    r = P.check_skew_symmetry(bad, samples=64)
    assert not r.holds and r.method == "sampled" and r.figures["skew_symmetric"] is False
    assert "differs from the Christoffel symbols" in r.figures["structural_failed"]
    assert r.figures["link_max_rel_error"] > 1e-3


@pytest.mark.slow
def test_asymmetric_derived_kind_M_blocks_the_structural_proof(general6):
    arm = general6
    M = ca.SX(arm.M_expr)
    M[0, 1] = M[0, 1] + 1e-3 * ca.cos(arm.q[3])               # no longer the node of M[1, 0]
    bad = robot.RobotModel(name="asym", n=6, q=arm.q, qdot=arm.qdot, M_expr=M, C_expr=arm.C_expr,
                           G_expr=arm.G_expr, friction=arm.friction, kind="derived")
    r = P.check_skew_symmetry(bad, samples=64)
    assert r.method == "sampled" and r.figures["M_symmetry_proof"] in ("unproven", "NOT symmetric")


def test_sampled_P2_says_it_is_uncertified():
    # breaks eq. (3) only on |q2| < 1e-4: invisible to random samples, and the detail says so
    arm = robot.paper_arm()
    qd = arm.qdot
    K = ca.blockcat([[qd[1], -qd[0]], [0, 0]])
    narrow = ca.if_else(ca.fabs(arm.q[1]) < 1e-4, 1.0, 0.0)
    r = P.check_skew_symmetry(arm, arm.C_expr + narrow * K, samples=256)
    assert r.method == "sampled" and r.holds         # the documented limitation of a sampled check
    res = r.figures["max_abs_N_plus_NT"]
    assert (f"uncertified sampled check: 256 points, max residual {res:.3g}; a violation confined between "
            f"samples can be missed") in r.detail
    assert "no exact proof" in r.detail
    # at q2 = 0 the violation is real
    N = closed_form_N(np.array([0.3, 0.0]), np.array([1.0, 0.5]),
                      np.array(ca.Function("Cn", [arm.q, qd], [arm.C_expr + narrow * K])([0.3, 0.0], [1.0, 0.5])))
    assert np.abs(N + N.T).max() > 0.5


def test_P3_says_its_constants_are_lower_estimates():
    r = P.check_bounds(robot.paper_arm(), samples=256)
    assert "C_k" in r.detail and r.detail.count("a lower estimate of") == 2
    assert r.figures["C_k_certified"] is False and r.figures["G_k_certified"] is True
    assert "certified upper bound G_k <=" in r.detail


# ---------------------------------------------------------------------------------------------
# P1: an asymmetric M

def _asymmetric_printed(polynomial: bool):
    arm = robot.paper_arm_printed()
    bump = 0.3 * ca.cos(arm.q[1]) if polynomial else 0.3 * ca.exp(ca.sin(arm.q[1]))   # exp: no canonical form
    M = ca.SX(arm.M_expr)
    M[0, 1] = M[0, 1] + bump
    return robot.RobotModel(name="asym", n=2, q=arm.q, qdot=arm.qdot, M_expr=M, C_expr=arm.C_expr,
                            G_expr=arm.G_expr, friction=arm.friction, kind="printed")


@pytest.mark.parametrize("polynomial, method", [(True, "exact"), (False, "sampled")])
def test_asymmetric_M_fails_P1(polynomial, method):
    model = _asymmetric_printed(polynomial)
    r = P.check_inertia(model, samples=256)
    assert not r.holds and r.figures["symmetric"] is False and r.figures["symmetry_method"] == method
    assert "M NOT symmetric" in r.detail
    Mc = np.array(r.counterexample["M"])
    assert abs(Mc[0, 1] - Mc[1, 0]) > 0.1          # the sampled point shows the asymmetry (|bump| >= 0.3 * e^-1)
    # the symmetric part is positive definite: the failure is the asymmetry alone
    assert r.figures["m1"] > 0


@pytest.mark.slow
def test_P1_symmetry_is_exact_beyond_the_canonical_budget(general6):
    r = P.check_inertia(general6, samples=256)
    assert r.holds and r.figures["symmetry_method"] == "exact"
    assert "exactly symmetric (structurally identical entries)" in r.detail


# ---------------------------------------------------------------------------------------------
# the proof strategies of P2 one by one (symbolic.verify.skew)

def test_skew_strategies_one_by_one():
    arm = robot.paper_arm()
    h = S.coriolis_vector(arm)
    exact = S.prove_by_canonical_form(arm, arm.C_expr, h)
    assert (exact.skew, exact.coriolis, exact.proof) == (True, True, "trig canonical form")
    assert exact.figures["skew_exactly_zero"] and exact.figures["coriolis_max_coeff"] == 0.0
    # a C with no canonical form: undecided, with the reason
    C_np = arm.C_expr * ca.exp(arm.qdot[0]) * ca.exp(-arm.qdot[0])
    undecided = S.prove_by_canonical_form(arm, C_np, h)
    assert undecided.proof is None and undecided.skew is None and "exp" in undecided.figures["canonical_failed"]
    assert S.prove_by_canonical_form(arm, None, h).proof is None
    # the structural proof applies to any derived model, here the paper arm
    structural = S.prove_by_structure(arm)
    assert structural.proof == "structural" and structural.figures["link_max_rel_error"] <= S.LINK_RTOL
    # sampling a wrong C: both verdicts and the worst points, recomputed with the hand-written M
    bad = _bad_C(arm, 0.7)
    sampled = S.sample_skew(arm, bad, h, 64)
    assert sampled.skew is False and sampled.coriolis is True
    cex = sampled.skew_cex
    N = closed_form_N(np.array(cex["q"]), np.array(cex["qdot"]), np.array(bad(cex["q"], cex["qdot"])))
    x = np.array(cex["x"])
    np.testing.assert_allclose(x @ N @ x, cex["xT_N_x"], rtol=1e-12, atol=1e-12)  # a few double operations
    assert set(sampled.coriolis_cex) == {"q", "qdot", "C_qdot", "derived_coriolis_vector"}
