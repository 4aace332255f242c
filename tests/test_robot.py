"""Derived dynamics against independent hand-written closed forms (issue 2)."""
import numpy as np
import pytest

from symbolic import robot
from symbolic.errors import ModelError

# Relative tolerance 1e-12: both sides are a handful of double operations on O(1..100) numbers,
# so they agree to a few ulps; a wrong sign or factor shows up at O(1).
RTOL, ATOL = 1e-12, 1e-12


def closed_form(q, qd, m1, m2, l1, l2, g):
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m2 * l2**2 + m2 * l1 * l2 * c2],
                  [m2 * l2**2 + m2 * l1 * l2 * c2, m2 * l2**2]])
    h = m2 * l1 * l2 * s2
    C = np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])
    G = np.array([(m1 + m2) * l1 * g * np.cos(q[0]) + m2 * l2 * g * np.cos(q[0] + q[1]),
                  m2 * l2 * g * np.cos(q[0] + q[1])])
    return M, C, G


@pytest.mark.parametrize("payload", [0.0, 2.0])
def test_paper_arm_matches_closed_form(payload):
    rng = np.random.default_rng(1)
    arm = robot.paper_arm(payload)
    for _ in range(50):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        M, C, G = closed_form(q, qd, 2 + payload, 1 + payload, 0.8, 1.0, 10.0)
        np.testing.assert_allclose(np.array(arm.M(q)), M, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(np.array(arm.C(q, qd)), C, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(np.array(arm.G(q)).ravel(), G, rtol=RTOL, atol=ATOL)
        F = np.array(arm.F(qd)).ravel()
        np.testing.assert_allclose(F, [0.8 * np.sign(qd[0]), 0.5 * np.sign(qd[1])], rtol=0, atol=0)


@pytest.mark.parametrize("make", [robot.paper_arm, lambda: robot.planar_arm([1, 2, 3], [1, .5, .3], link="rod"),
                                  robot.puma560], ids=["paper", "planar3_rod", "puma560"])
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
