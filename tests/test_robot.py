"""Derived dynamics against independent hand-written closed forms (issue 2)."""
import functools

import numpy as np
import pytest

from symbolic.model import robot
from symbolic import paper_data
from symbolic.model.chain import RobotModelWarning
from symbolic.errors import ModelError

from closed_form import paper_F, paper_MCG

# Relative tolerance 1e-12: both sides are a handful of double operations on O(1..100) numbers,
# so they agree to a few ulps; a wrong sign or factor shows up at O(1).
RTOL, ATOL = 1e-12, 1e-12


@functools.cache
def _puma():
    """One Puma 560 for the tests of this module that only evaluate it (a build takes ~0.4 s)."""
    return robot.puma560()


@pytest.mark.parametrize("payload", [0.0, 2.0])
def test_paper_arm_matches_closed_form(payload):
    rng = np.random.default_rng(1)
    arm = robot.paper_arm(payload)
    for _ in range(50):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        M, C, G = paper_MCG(q, qd, payload)
        np.testing.assert_allclose(np.array(arm.M(q)), M, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(np.array(arm.C(q, qd)), C, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(np.array(arm.G(q)).ravel(), G, rtol=RTOL, atol=ATOL)
        F = np.array(arm.F(qd)).ravel()
        np.testing.assert_allclose(F, paper_F(qd), rtol=0, atol=0)


@pytest.mark.parametrize("make", [robot.paper_arm, lambda: robot.planar_arm([1, 2, 3], [1, .5, .3], link="rod"),
                                  _puma], ids=["paper", "planar3_rod", "puma560"])
@pytest.mark.slow
def test_forward_inverse_round_trip(make):
    arm = make()
    rng = np.random.default_rng(2)
    q, qd, tau, de = (rng.uniform(-1, 1, arm.n) for _ in range(4))
    qdd = arm.forward(q, qd, tau, de)
    # rtol 1e-9: the solve goes through M, whose condition number reaches ~1e5 for the Puma.
    np.testing.assert_allclose(np.array(arm.inverse(q, qd, qdd, de)).ravel(), tau, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("kwargs, match", [
    (dict(masses=[1, 0], lengths=[1, 1]), "masses: expected values > 0"),
    (dict(masses=[1, -1], lengths=[1, 1]), "masses: expected values > 0"),
    (dict(masses=[1, 1], lengths=[1, float("nan")]), "lengths: expected finite"),
    (dict(masses=[1, 1], lengths=[1, 1, 1]), r"lengths: expected shape \(2,\)"),
    (dict(masses=[1, 1], lengths=[1, 1], gravity=(0, 0, 1)), r"gravity: expected shape \(2,\)"),
    (dict(masses=[1, 1], lengths=[1, 1], link="beam"), "link: expected one of point, rod"),
])
def test_planar_arm_bad_input(kwargs, match):
    with pytest.raises(ModelError, match=match):
        robot.planar_arm(**kwargs)


def test_dh_link_bad_input():
    with pytest.raises(ModelError, match="DHLink.mass: expected values >= 0"):
        robot.DHLink(0, 1, 0, -1.0)
    with pytest.raises(ModelError, match="DHLink.inertia: expected a positive semidefinite"):
        robot.DHLink(0, 1, 0, 1.0, inertia=(1, -1, 1))
    with pytest.raises(ModelError, match=r"DHLink.com: expected shape \(3,\)"):
        robot.DHLink(0, 1, 0, 1.0, com=(0, 0))
    with pytest.raises(ModelError, match="payload: expected values >= 0"):
        robot.paper_arm(payload=-1)


@pytest.mark.parametrize("name", ["my__arm", "_arm", "arm_", "café", "1arm", "", None])
def test_names_follow_casadi_grammar(name):
    # CasADi rejects consecutive, leading and trailing underscores and non-ASCII letters
    with pytest.raises(ModelError, match="name: expected a name of ASCII letters"):
        robot.planar_arm([1.0], [1.0], name=name)


def test_valid_names_build_functions():
    for name in ("arm", "arm_2", "A1_b2_c3"):
        assert robot.planar_arm([1.0], [1.0], name=name).forward.name() == f"{name}_forward"


# ---------------------------------------------------------------------------------------------
# dh_arm against independent models (issue: the DH path had no test of its own)

def test_dh_arm_reproduces_the_paper_arm():
    """The Table I arm written as a planar DH arm equals paper_arm.

    Mapping: in standard DH, frame i sits at the far end of link i with x_i along the link, so the
    paper's point mass at the link end is ``com = (0, 0, 0)`` of frame i; d = alpha = 0 keeps every
    z axis out of the plane, and the DH joint angle (about z_{i-1}, from x_{i-1} to x_i) is the
    paper's relative angle, q1 from the base x axis.  The paper's gravity (0, -g) in the arm's
    plane is (0, -g, 0) in the DH base frame.  Zero inertia tensors: point masses.
    """
    links = [robot.DHLink(d=0.0, a=paper_data.LENGTHS[i], alpha=0.0, mass=paper_data.MASSES[i])
             for i in range(2)]
    dh = robot.dh_arm(links, gravity=(0.0, -paper_data.GRAVITY, 0.0), name="paper_dh")
    ref = robot.paper_arm(friction="none")
    rng = np.random.default_rng(7)
    for _ in range(30):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        # 1e-12: the two derivations are different operation orders on O(1..50) numbers
        np.testing.assert_allclose(np.array(dh.M(q)), np.array(ref.M(q)), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(np.array(dh.C(q, qd)), np.array(ref.C(q, qd)), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(np.array(dh.G(q)), np.array(ref.G(q)), rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("q, expected", [
    (np.zeros(6), [0.0, 37.4837, 0.2489, 0.0, 0.0, 0.0]),                                  # Corke's qz
    (np.array([0, np.pi / 4, np.pi, 0, np.pi / 4, 0]), [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0]),  # qn
], ids=["qz", "qn"])
@pytest.mark.slow
def test_puma560_gravity_matches_corke(q, expected):
    """Gravity torques [N m] of Corke's mdl_puma560 (``p560.gravload``), as published."""
    # atol 1e-3: the published values are rounded to 4 decimals (error <= 5e-5); a wrong com,
    # mass or frame changes them at O(0.1..10)
    np.testing.assert_allclose(np.array(_puma().G(q)).ravel(), expected, rtol=0, atol=1e-3)


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _kinetic_energy(links, q, qd):
    """Hand-written T = sum 1/2 m |v_c|^2 + 1/2 w_b^T I w_b with the body-frame angular velocity w_b.

    Homogeneous transforms Rz(q + offset) Tz(d) Tx(a) Rx(alpha) in numpy; v_c = sum_k z_{k-1} x
    (p_c - o_{k-1}) qd_k; w = sum_{k <= i} z_{k-1} qd_k in the base frame, w_b = R_i^T w.
    """
    R, o = np.eye(3), np.zeros(3)
    axes, origins, T = [], [], 0.0
    for i, lk in enumerate(links):
        axes.append(R[:, 2].copy())
        origins.append(o.copy())
        Rz = _rz(q[i] + lk.offset)
        o = o + R @ (Rz @ np.array([lk.a, 0, 0]) + np.array([0, 0, lk.d]))
        R = R @ Rz @ _rx(lk.alpha)
        pc = o + R @ np.array(lk.com)
        v = sum(np.cross(axes[k], pc - origins[k]) * qd[k] for k in range(i + 1))
        w = sum(axes[k] * qd[k] for k in range(i + 1))
        wb = R.T @ w
        T += 0.5 * lk.mass * v @ v + 0.5 * wb @ np.array(lk.inertia) @ wb
    return T


@pytest.mark.slow
def test_dh_arm_inertia_matches_hand_written_kinetic_energy():
    """A spatial 2-link arm with full (non-diagonal) inertia tensors and twists that are not multiples
    of pi/2: M from dh_arm equals the Hessian of a hand-written kinetic energy (polarisation)."""
    I1 = np.array([[0.30, 0.05, -0.02], [0.05, 0.20, 0.04], [-0.02, 0.04, 0.10]])
    I2 = np.array([[0.08, -0.03, 0.01], [-0.03, 0.12, 0.02], [0.01, 0.02, 0.05]])
    # both tensors violate the triangle inequality (not a rigid body), which DHLink warns about; the
    # kinetic-energy algebra does not care
    with pytest.warns(RobotModelWarning, match="triangle inequality"):
        links = [robot.DHLink(d=0.3, a=0.5, alpha=0.7, mass=2.0, com=(-0.2, 0.05, 0.03), inertia=I1, offset=0.2),
                 robot.DHLink(d=0.1, a=0.4, alpha=-1.1, mass=1.5, com=(-0.1, 0.02, -0.04), inertia=I2)]
    arm = robot.dh_arm(links, gravity=(0.0, 0.0, -9.81), name="spatial2")
    rng = np.random.default_rng(11)
    E = np.eye(2)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 2)
        T = lambda v: _kinetic_energy(arm.parameters["links"], q, v)  # noqa: E731
        M_ref = np.array([[2 * T(E[i]) if i == j else T(E[i] + E[j]) - T(E[i]) - T(E[j]) for j in range(2)]
                          for i in range(2)])
        # 1e-12 relative: O(1) numbers through two different operation orders; the R^T I R mistake
        # changes M at O(1e-2)
        np.testing.assert_allclose(np.array(arm.M(q)), M_ref, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("links, match", [
    (5, "links: expected a sequence of DHLink, got int"),
    (None, "links: expected a sequence of DHLink, got NoneType"),
    ([], "links: expected at least one DHLink"),
    (["x"], r"links\[0\]: expected a DHLink, got str"),
    ([robot.DHLink(0, 1, 0, 1.0), robot.DHLink(0, 1, 0, 0.0)], r"links\[1\]: .*joints from 1 on move no mass"),
    ([robot.DHLink(0, 1, 0, 0.0), robot.DHLink(0, 1, 0, 0.0)], r"links\[0\]: .*M\(q\) is singular"),
    # a point mass on its own joint axis (com at the joint's origin, frame i at the far end)
    ([robot.DHLink(0, 1, 0, 1.0), robot.DHLink(0, 1, 0, 1.0, com=(-1, 0, 0))], "links: expected a positive definite"),
])
def test_dh_arm_bad_input(links, match):
    with pytest.raises(ModelError, match=match):
        robot.dh_arm(links)


def test_dh_arm_singular_tail_used_to_give_inf():
    # the same arm with a tiny tail inertia is fine and finite
    arm = robot.dh_arm([robot.DHLink(0, 1, 0, 1.0), robot.DHLink(0, 1, 0, 0.0, inertia=(1e-3, 1e-3, 1e-3))])
    assert np.all(np.isfinite(np.array(arm.forward([0.1, 0.2], [0, 0], [0, 0], [0, 0]))))


@pytest.mark.parametrize("call, match", [
    (lambda: robot.planar_arm([1, 1], [1, 1], friction={"coulomb": (1, 1)}), "friction: .*missing viscous"),
    (lambda: robot.planar_arm([1, 1], [1, 1], friction={"coulomb": (1, 1), "viscous": (0, 0), "mu": 1}),
     "friction: .*unknown field.* mu"),
    (lambda: robot.planar_arm([1, 1], [1, 1], friction=robot.Friction((1,), (0,))),
     "friction.coulomb: expected 2 entries"),
    (lambda: robot.paper_arm(payload=[1, 2]), r"payload: expected a scalar"),
    (lambda: robot.paper_arm("2"), "payload: expected a real number"),
    (lambda: robot.paper_arm(True), "payload: expected a real number"),
    (lambda: robot.paper_arm(float("inf")), "payload: expected finite"),
    (lambda: robot.paper_arm_printed(payload=[1.0]), "payload: expected a scalar"),
    (lambda: robot.paper_arm(friction=None), "friction: expected one of sign, tanh, none"),
    (lambda: robot.paper_arm().with_friction(5), "friction: expected one of sign, tanh, none or a Friction"),
    (lambda: robot.Friction([[1, 2]], [[0, 0]]), "friction.coulomb: expected a 1-D sequence"),
    (lambda: robot.Friction((1, 2), [[0, 0]]), "friction.viscous: expected a 1-D sequence"),
    (lambda: robot.Friction((1, 2), (0,)), r"friction.viscous: expected shape \(2,\)"),
    (lambda: robot.Friction((1,), (0,), width=[1.0]), "friction.width: expected a scalar"),
    (lambda: robot.Friction((1,), (0,), width=0.0), "friction.width: expected values > 0"),
    (lambda: robot.Friction(("1",), (0,)), "friction.coulomb: expected a real number"),
    (lambda: robot.DHLink(0, 1, 0, True), "DHLink.mass: expected a real number"),
    (lambda: robot.DHLink(0, 1, 0, [1.0]), "DHLink.mass: expected a scalar"),
    (lambda: robot.DHLink(0, "1", 0, 1.0), "DHLink.a: expected a real number"),
    (lambda: robot.DHLink(0, 1, float("nan"), 1.0), "DHLink.alpha: expected finite"),
    (lambda: robot.DHLink(0, 1, 0, 1.0, inertia=[[1, 0], [0, 1]]), r"DHLink.inertia: expected shape \(3, 3\)"),
    (lambda: robot.DHLink(0, 1, 0, 1.0, inertia=((1, 1, 0), (0, 1, 0), (0, 0, 1))), "DHLink.inertia: expected a symmetric"),
    (lambda: robot.dh_arm([robot.DHLink(0, 1, 0, 1.0)], gravity=None), "gravity: expected a real number"),
    (lambda: robot.planar_arm(1, 1), "masses: expected a 1-D sequence"),
    (lambda: robot.planar_arm([1, True], [1, 1]), "masses: expected a real number"),
    (lambda: robot.puma560(friction=5), "friction: expected a Friction"),
])
def test_robot_bad_input(call, match):
    with pytest.raises(ModelError, match=match):
        call()


# ---------------------------------------------------------------------------------------------
# bounds (issue 13): every number of a robot is finite and at most MODEL_BOUND = 1e6 (SI units)

_DH = dict(d=0.0, a=1.0, alpha=0.0, mass=1.0)


@pytest.mark.parametrize("call, match", [
    (lambda: robot.planar_arm([1, 1], [1e200, 1e200]), r"lengths: expected \|value\| <= 1e\+06 m, got \[1e\+200, 1e\+200\]"),
    (lambda: robot.planar_arm([1, 2e6], [1, 1]), r"masses: expected \|value\| <= 1e\+06 kg, got \[1.0, 2000000.0\]"),
    (lambda: robot.planar_arm([1, 1], [1, 1], gravity=(0, -1e7)), r"gravity: expected \|value\| <= 1e\+06 m/s\^2"),
    (lambda: robot.planar_arm([1, 1], [1, 1], friction={"coulomb": (1e7, 0), "viscous": (0, 0)}),
     r"friction.coulomb: expected \|value\| <= 1e\+06 N m"),
    (lambda: robot.planar_arm([1, 1], [1, 1], friction={"coulomb": (0, 0), "viscous": (0, 1e300)}),
     r"friction.viscous: expected \|value\| <= 1e\+06 N m s/rad"),
    (lambda: robot.Friction((0,), (0,), "tanh", width=1e9), r"friction.width: expected \|value\| <= 1e\+06 rad/s"),
    (lambda: robot.paper_arm(payload=1e300), r"payload: expected \|value\| <= 1e\+06 kg, got 1e\+300"),
    (lambda: robot.paper_arm_printed(payload=1e7), r"payload: expected \|value\| <= 1e\+06 kg"),
    (lambda: robot.paper_arm(payload=10 ** 400), r"payload: expected finite values .*beyond the float range"),
    (lambda: robot.DHLink(**{**_DH, "a": 1e7}), r"DHLink.a: expected \|value\| <= 1e\+06 m, got 10000000.0"),
    (lambda: robot.DHLink(**{**_DH, "d": -1e7}), r"DHLink.d: expected \|value\| <= 1e\+06 m"),
    (lambda: robot.DHLink(**{**_DH, "mass": 1e12}), r"DHLink.mass: expected \|value\| <= 1e\+06 kg"),
    (lambda: robot.DHLink(**{**_DH, "com": (0, 0, 1e9)}), r"DHLink.com: expected \|value\| <= 1e\+06 m"),
    (lambda: robot.DHLink(**{**_DH, "inertia": (1e7, 1e7, 1e7)}), r"DHLink.inertia: expected \|value\| <= 1e\+06 kg m\^2"),
    (lambda: robot.DHLink(**{**_DH, "motor_inertia": 1e7}), r"DHLink.motor_inertia: expected \|value\| <= 1e\+06 kg m\^2"),
    (lambda: robot.DHLink(**{**_DH, "gear_ratio": -1e300}), r"DHLink.gear_ratio: expected \|value\| <= 1e\+06, got"),
    (lambda: robot.DHLink(**{**_DH, "alpha": 1e7}), r"DHLink.alpha: expected \|value\| <= 1e\+06 rad"),
    (lambda: robot.dh_arm([robot.DHLink(**_DH)], gravity=(0, 0, 1e9)), r"gravity: expected \|value\| <= 1e\+06 m/s\^2"),
    (lambda: robot.dh_arm([robot.DHLink(**_DH)], tool=robot.transform((0, 0, 1e9))),
     r"tool translation: expected \|value\| <= 1e\+06 m"),
    (lambda: robot.with_tool_payload(robot.paper_arm(), 1e9), r"mass: expected \|value\| <= 1e\+06 kg"),
])
def test_out_of_range_values_name_the_argument_and_the_range(call, match):
    with pytest.raises(ModelError, match=match):
        call()


def test_the_largest_accepted_values_give_a_finite_positive_definite_M():
    from symbolic.model.chain import MODEL_BOUND

    arm = robot.planar_arm([MODEL_BOUND] * 3, [MODEL_BOUND] * 3, gravity=(0.0, -MODEL_BOUND))
    M = arm.eval_M([0.3, -0.2, 0.1])
    assert np.all(np.isfinite(M)) and np.all(np.isfinite(arm.eval_G([0.3, -0.2, 0.1])))
    assert np.linalg.eigvalsh(M).min() > 0
