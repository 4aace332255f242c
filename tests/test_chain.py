"""The internal serial-chain form (symbolic/model/chain.py) and the RobotModel API around it."""
import math
import warnings

import casadi as ca
import numpy as np
import pytest

from closed_form import paper_MCG
from symbolic import paper_data
from symbolic.model import robot
from symbolic.model.chain import Body, Joint, RobotModelWarning, SerialChain, chain_energies, rpy_matrix, transform
from symbolic.errors import ModelError

# 1e-12: both sides are a few hundred double operations on O(1..100) numbers (agree to ~1e-14);
# a wrong frame, sign or factor moves them at O(1e-2) or more.
RTOL, ATOL = 1e-12, 1e-12


def _chain_model(chain, **kw):
    return robot.from_chain(chain, **kw)


# ---------------------------------------------------------------------------------------------
# the paper arm: the planar derivation, its chain and the hand-written closed form agree

@pytest.mark.parametrize("payload", [0.0, paper_data.PAYLOAD])
def test_paper_arm_chain_derivation_matches_closed_form(payload):
    arm = robot.paper_arm(payload, friction="none")
    assert arm.chain is not None and arm.chain.joint_types == "RR"
    via_chain = robot.from_chain(arm.chain, name="paper_chain")
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        M, C, G = paper_MCG(q, qd, payload)
        np.testing.assert_allclose(via_chain.eval_M(q), M, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(via_chain.eval_C(q, qd), C, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(via_chain.eval_G(q), G, rtol=RTOL, atol=ATOL)


def test_planar_rod_chain_matches_planar_derivation():
    arm = robot.planar_arm([1.5, 1.0, 0.5], [0.6, 0.5, 0.3], link="rod", gravity=(0.3, -9.81))
    via_chain = robot.from_chain(arm.chain)
    rng = np.random.default_rng(4)
    for _ in range(10):
        q, qd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-3, 3, 3)
        np.testing.assert_allclose(via_chain.eval_M(q), arm.eval_M(q), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(via_chain.eval_C(q, qd), arm.eval_C(q, qd), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(via_chain.eval_G(q), arm.eval_G(q), rtol=RTOL, atol=ATOL)


def test_tool_payload_on_the_paper_arm_is_a_heavier_second_link():
    """The paper's link-2 mass sits at the link end, which is the flange: a tool payload p there is m2 + p."""
    p = 1.25
    arm = robot.with_tool_payload(robot.paper_arm(friction="none"), p)
    ref = robot.planar_arm([paper_data.MASSES[0], paper_data.MASSES[1] + p], paper_data.LENGTHS,
                           gravity=(0.0, -paper_data.GRAVITY))
    assert arm.name == "paper_arm" and arm.parameters["tool_payload"] == {"mass": p, "com": (0.0, 0.0, 0.0)}
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        np.testing.assert_allclose(arm.eval_M(q), ref.eval_M(q), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(arm.eval_C(q, qd), ref.eval_C(q, qd), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(arm.eval_G(q), ref.eval_G(q), rtol=RTOL, atol=ATOL)


def test_tool_payload_offset_com_and_method_form():
    # a payload 0.2 m beyond the flange along the link: a point mass on a 1.2 m second link
    p = 0.5
    arm = robot.paper_arm(friction="none").with_tool_payload(p, (0.2, 0.0, 0.0))
    l1, l2 = paper_data.LENGTHS
    q = np.array([0.3, -0.7])
    c2 = math.cos(q[1])
    m22 = paper_data.MASSES[1] * l2 ** 2 + p * (l2 + 0.2) ** 2
    np.testing.assert_allclose(arm.eval_M(q)[1, 1], m22, rtol=RTOL)
    m12 = paper_data.MASSES[1] * (l2 ** 2 + l1 * l2 * c2) + p * ((l2 + 0.2) ** 2 + l1 * (l2 + 0.2) * c2)
    np.testing.assert_allclose(arm.eval_M(q)[0, 1], m12, rtol=RTOL)


def test_tool_payload_needs_a_chain():
    with pytest.raises(ModelError, match="model: expected a model built from a serial chain"):
        robot.with_tool_payload(robot.paper_arm_printed(), 1.0)
    with pytest.raises(ModelError, match="mass: expected values >= 0"):
        robot.with_tool_payload(robot.paper_arm(), -1.0)
    with pytest.raises(ModelError, match=r"com: expected shape \(3,\)"):
        robot.with_tool_payload(robot.paper_arm(), 1.0, (0.0, 0.0))
    with pytest.raises(ModelError, match="model: expected a RobotModel"):
        robot.with_tool_payload("paper", 1.0)


# ---------------------------------------------------------------------------------------------
# DH conventions, prismatic joints and armature against hand-written closed forms

def test_modified_dh_equals_standard_dh_for_the_same_arm():
    """Puma-like 3-joint arm written in both conventions: frame i of the modified table sits at joint i,
    so the modified row i carries a_{i-1}, alpha_{i-1}; its centres of mass are given in those frames."""
    std = [robot.DHLink(0.2, 0.4, math.pi / 2, 2.0, (-0.2, 0.0, 0.05), (0.02, 0.03, 0.01)),
           robot.DHLink(0.0, 0.3, 0.0, 1.5, (-0.15, 0.01, 0.0), (0.01, 0.02, 0.02)),
           robot.DHLink(0.1, 0.2, -math.pi / 2, 1.0, (-0.1, 0.0, 0.02), (0.005, 0.005, 0.004))]
    a_std = robot.dh_arm(std, name="std3")
    # the same bodies in the modified frames: body i's frame is standard frame i moved back by Rx(-alpha) Tx(-a)
    mod = []
    prev_a, prev_al = 0.0, 0.0
    for lk in std:
        T = robot._T(x=lk.a) @ robot._Rx(lk.alpha)           # modified frame i -> standard frame i
        R, p = T[:3, :3], T[:3, 3]
        com = R @ np.array(lk.com) + p
        inertia = R @ np.array(lk.inertia) @ R.T
        mod.append(robot.DHLink(lk.d, prev_a, prev_al, lk.mass, tuple(com), inertia))
        prev_a, prev_al = lk.a, lk.alpha
    a_mod = robot.dh_arm(mod, convention="modified", name="mod3")
    rng = np.random.default_rng(6)
    for _ in range(10):
        q, qd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-2, 2, 3)
        np.testing.assert_allclose(a_mod.eval_M(q), a_std.eval_M(q), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(a_mod.eval_C(q, qd), a_std.eval_C(q, qd), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(a_mod.eval_G(q), a_std.eval_G(q), rtol=RTOL, atol=ATOL)


def test_prismatic_dh_joint_closed_form():
    """A vertical RP arm (Corke: theta fixed, d = q + offset): a turntable of inertia J carrying a horizontal
    slide; the slider (mass m, point) sits at radius r = q2 + offset along the turntable's x axis.
    Standard DH: link 1 Rz(q1) Rx(-pi/2) turns z1 horizontal; link 2 Tz(q2 + offset) slides along it.
    T = 1/2 J qd1^2 + 1/2 m (qd2^2 + r^2 qd1^2): M = diag(J + m r^2, m), G = 0 (gravity along the turntable axis),
    C = [[m r qd2, m r qd1], [-m r qd1, 0]]."""
    J, m, off = 0.3, 2.0, 0.25
    arm = robot.dh_arm([robot.DHLink(0.1, 0.0, -math.pi / 2, 0.0, inertia=(J, J, J)),
                        robot.DHLink(0.0, 0.0, 0.0, m, joint="prismatic", offset=off)], name="rp")
    assert arm.joint_types == "RP"
    rng = np.random.default_rng(8)
    for _ in range(10):
        q, qd = rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2)
        r = q[1] + off
        np.testing.assert_allclose(arm.eval_M(q), np.diag([J + m * r * r, m]), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(arm.eval_C(q, qd), [[m * r * qd[1], m * r * qd[0]], [-m * r * qd[0], 0.0]],
                                   rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(arm.eval_G(q), [0.0, 0.0], rtol=0, atol=ATOL)


def test_prismatic_theta_and_gravity_along_the_slide():
    # a vertical slide (theta fixed, z along gravity): G = m g, constant
    arm = robot.dh_arm([robot.DHLink(0.0, 0.0, 0.0, 3.0, joint="prismatic", theta=0.4)], name="lift")
    np.testing.assert_allclose(arm.eval_G([0.3]), [3.0 * 9.81], rtol=RTOL)
    np.testing.assert_allclose(arm.eval_M([0.3]), [[3.0]], rtol=RTOL)


def test_motor_inertia_adds_jm_g_squared_to_the_diagonal():
    links = [robot.DHLink(0.0, 0.5, 0.0, 1.0), robot.DHLink(0.0, 0.4, 0.0, 0.5)]
    with_motor = [robot.DHLink(0.0, 0.5, 0.0, 1.0, motor_inertia=2e-4, gear_ratio=-62.6),
                  robot.DHLink(0.0, 0.4, 0.0, 0.5, motor_inertia=1e-4, gear_ratio=40.0)]
    a, b = robot.dh_arm(links), robot.dh_arm(with_motor)
    q = np.array([0.2, 0.9])
    np.testing.assert_allclose(b.eval_M(q) - a.eval_M(q), np.diag([2e-4 * 62.6 ** 2, 1e-4 * 40.0 ** 2]),
                               rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(b.eval_G(q), a.eval_G(q), rtol=RTOL, atol=ATOL)
    assert with_motor[0].armature == pytest.approx(2e-4 * 62.6 ** 2, rel=1e-15)


@pytest.mark.parametrize("kwargs, match", [
    (dict(joint="linear"), "DHLink.joint: expected one of revolute, prismatic"),
    (dict(theta=0.2), "DHLink.theta: expected 0 for a revolute link"),
    (dict(joint="prismatic", d=0.1), "DHLink.d: expected 0 for a prismatic link"),
    (dict(motor_inertia=-1.0), "DHLink.motor_inertia: expected values >= 0"),
    (dict(gear_ratio=float("inf")), "DHLink.gear_ratio: expected finite"),
])
def test_dh_link_new_fields_bad_input(kwargs, match):
    base = dict(d=0.0, a=1.0, alpha=0.0, mass=1.0)
    base.update(kwargs)
    with pytest.raises(ModelError, match=match):
        robot.DHLink(**base)


def test_dh_arm_bad_convention():
    with pytest.raises(ModelError, match="convention: expected one of standard, modified"):
        robot.dh_arm([robot.DHLink(0, 1, 0, 1.0)], convention="craig")


# ---------------------------------------------------------------------------------------------
# sanity warnings

def test_twist_in_degrees_warns():
    with pytest.warns(RobotModelWarning, match=r"DHLink.alpha: 90.0 rad .*degrees"):
        robot.DHLink(0.0, 1.0, 90, 1.0)


@pytest.mark.slow
def test_triangle_inequality_warns_and_a_valid_tensor_does_not():
    with pytest.warns(RobotModelWarning, match="triangle inequality"):
        robot.DHLink(0.0, 1.0, 0.0, 1.0, inertia=(0.1, 0.1, 0.5))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot.DHLink(0.0, 1.0, 0.0, 1.0, inertia=(0.1, 0.1, 0.2))        # the equality case (a thin disc)
        puma = robot.puma560()                                            # Corke's lumped link 1: silenced
    # (the repr here too: one 0.4 s build for both)
    assert repr(puma) == "RobotModel('puma560', n=6, joints='RRRRRR', kind='derived', friction='none', chain)"


# ---------------------------------------------------------------------------------------------
# chain building blocks

def test_rpy_and_merged_body_parallel_axis():
    R = rpy_matrix((0.3, -0.4, 1.1))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(R, ca.DM(R).full(), atol=0)
    # two 1 kg points 2 m apart: inertia about the middle m d^2 = 2 x 1 kg x 1 m^2 across the line
    a = Body("a", 1.0, (0.0, 0.0, 0.0))
    ab = a.merged(Body("b", 1.0), transform((2.0, 0.0, 0.0)))
    assert ab.mass == 2.0 and ab.com == (1.0, 0.0, 0.0)
    np.testing.assert_allclose(ab.inertia, np.diag([0.0, 2.0, 2.0]), atol=1e-15)


@pytest.mark.parametrize("make, match", [
    (lambda: Joint("j", "ball"), "joint j: type: expected one of revolute, prismatic"),
    (lambda: Joint("j", axis=(0, 0, 0)), "joint j: axis: expected a non-zero vector"),
    (lambda: Joint("j", origin=np.ones((4, 4))), "joint j: origin: expected a homogeneous transform"),
    (lambda: Joint("j", origin=np.diag([2.0, 1, 1, 1])), r"joint j: origin: expected a rotation"),
    (lambda: Joint("j", lower=1.0, upper=0.0), "joint j: lower: expected lower <= upper"),
    (lambda: Joint("j", effort=0.0), "joint j: effort: expected values > 0"),
    (lambda: Joint(""), "Joint.name: expected a non-empty string"),
    (lambda: Body("b", -1.0), "body b: mass: expected values >= 0"),
    (lambda: Body("b", 1.0, inertia=(1, -1, 1)), "body b: inertia: expected a positive semidefinite"),
    (lambda: SerialChain((), ()), "joints: expected at least one joint"),
    (lambda: SerialChain((Joint("a"),), ()), "bodies: expected 1 bodies"),
    (lambda: SerialChain((Joint("a"), Joint("a")), (Body("x", 1), Body("y", 1))), "expected unique joint names"),
    (lambda: SerialChain((Joint("a"),), (Body("x", 1),), name="bad name"), "name: expected a name"),
    (lambda: robot.from_chain("chain"), "chain: expected a SerialChain"),
    # bounds: |value| <= MODEL_BOUND = 1e6 (SI units)
    (lambda: Joint("j", origin=transform((1e7, 0, 0))), r"joint j: origin translation: expected \|value\| <= 1e\+06 m"),
    (lambda: Joint("j", armature=1e7), r"joint j: armature: expected \|value\| <= 1e\+06 kg m\^2"),
    (lambda: Body("b", 1e7), r"body b: mass: expected \|value\| <= 1e\+06 kg, got 10000000.0"),
    (lambda: Body("b", 1.0, com=(0, 0, -1e300)), r"body b: com: expected \|value\| <= 1e\+06 m"),
    (lambda: Body("b", 1.0, inertia=(2e6, 2e6, 2e6)), r"body b: inertia: expected \|value\| <= 1e\+06 kg m\^2"),
    (lambda: Body("b", 10 ** 400), r"body b: mass: expected finite values .*beyond the float range"),
    (lambda: SerialChain((Joint("a"),), (Body("x", 1),), gravity=(0, 0, -1e7)),
     r"gravity: expected \|value\| <= 1e\+06 m/s\^2"),
    (lambda: SerialChain((Joint("a"),), (Body("x", 1),), base=transform((0, 1e9, 0))),
     r"base translation: expected \|value\| <= 1e\+06 m"),
    (lambda: SerialChain((Joint("a"),), (Body("x", 1, (1, 0, 0)),)).with_tool_payload(1.0, (1e7, 0, 0)),
     r"com: expected \|value\| <= 1e\+06 m"),
    (lambda: robot.from_chain(SerialChain((Joint("a"), Joint("b")), (Body("x", 1.0, (1, 0, 0)), Body("y"))),
                              ), r"bodies\[1\]: expected mass or inertia on body 'y'"),
])
def test_chain_bad_input(make, match):
    with pytest.raises(ModelError, match=match):
        make()


def test_general_axis_rotation_energy():
    """One joint about a skewed unit axis k carrying a point mass at c: M = m |k x c|^2 (+ k^T I k)."""
    k = np.array([0.3, 0.4, 0.866])
    k = k / np.linalg.norm(k)
    c = np.array([0.2, -0.1, 0.05])
    I = np.array([[0.02, 0.001, 0.0], [0.001, 0.03, -0.002], [0.0, -0.002, 0.025]])
    chain = SerialChain((Joint("j", axis=tuple(k)),), (Body("b", 2.0, tuple(c), I),))
    q = ca.SX.sym("q", 1)
    M, _ = chain_energies(chain, q)
    expected = 2.0 * np.linalg.norm(np.cross(k, c)) ** 2 + k @ I @ k
    np.testing.assert_allclose(float(ca.Function("m", [q], [M])(0.7)), expected, rtol=1e-13)


# ---------------------------------------------------------------------------------------------
# RobotModel: validated construction, repr, evaluation helpers, limits

def _sym(n):
    return ca.SX.sym("q", n), ca.SX.sym("qdot", n)


def test_from_expressions_derives_christoffel_C_and_checks():
    q, qd = _sym(2)
    (m1, m2), (l1, l2), g = paper_data.MASSES, paper_data.LENGTHS, paper_data.GRAVITY
    c2 = ca.cos(q[1])
    M = ca.blockcat([[(m1 + m2) * l1 ** 2 + m2 * l2 ** 2 + 2 * m2 * l1 * l2 * c2, m2 * l2 ** 2 + m2 * l1 * l2 * c2],
                     [m2 * l2 ** 2 + m2 * l1 * l2 * c2, m2 * l2 ** 2]])
    G = ca.vertcat((m1 + m2) * l1 * g * ca.cos(q[0]) + m2 * l2 * g * ca.cos(q[0] + q[1]),
                   m2 * l2 * g * ca.cos(q[0] + q[1]))
    arm = robot.RobotModel.from_expressions(q, qd, M, G=G, name="typed")
    assert arm.kind == "derived" and arm.chain is None and arm.joint_types == "RR"
    x = np.array([0.4, -1.2]), np.array([0.5, 2.0])
    Mr, Cr, Gr = paper_MCG(*x)
    np.testing.assert_allclose(arm.eval_C(*x), Cr, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(arm.eval_G(x[0]), Gr, rtol=RTOL, atol=ATOL)
    user = robot.RobotModel.from_expressions(q, qd, M, arm.C_expr, G, name="typed_c")
    assert user.kind == "user"


@pytest.mark.parametrize("edit, match", [
    (lambda a: dict(M_expr=ca.SX.zeros(3, 3)), r"M_expr: expected shape \(2, 2\) \(2 joints\), got shape \(3, 3\)"),
    (lambda a: dict(G_expr=ca.SX.zeros(3, 1)), r"G_expr: expected shape \(2, 1\)"),
    (lambda a: dict(C_expr="C"), "C_expr: expected a casadi.SX of shape"),
    (lambda a: dict(kind="typed"), "kind: expected one of derived, printed, user"),
    (lambda a: dict(name="my arm"), "name: expected a name of ASCII letters"),
    (lambda a: dict(n=0), "n: expected an integer >= 1"),
    (lambda a: dict(q=ca.SX.sym("x", 3)), r"q: expected an \(2, 1\) casadi.SX of pure symbols"),
    (lambda a: dict(q=2 * a.q), r"q: expected .* got an SX that is not a column of pure symbols"),
    (lambda a: dict(qdot=a.q), "q, qdot: expected 2n distinct symbols"),
    (lambda a: dict(M_expr=a.M_expr + a.qdot[0]), "M_expr: expected an expression in q only, got the free symbol"),
    (lambda a: dict(G_expr=a.G_expr * ca.SX.sym("mass")), r"G_expr: .*free symbol\(s\) mass"),
    (lambda a: dict(friction=robot.Friction((1.0,), (0.0,))), "friction.coulomb: expected 2 entries"),
    (lambda a: dict(tau_max=(1.0,)), r"tau_max: expected shape \(2,\)"),
    (lambda a: dict(tau_max=(1.0, -1.0)), "tau_max: expected values > 0"),
    (lambda a: dict(q_min=(1.0, 1.0), q_max=(0.0, 2.0)), "q_min: expected q_min <= q_max"),
    (lambda a: dict(joint_types="RX"), "joint_types: expected 2 letters R"),
    (lambda a: dict(chain=robot.planar_arm([1.0] * 3, [1.0] * 3).chain), "chain: expected 2 joints, got 3"),
])
def test_robot_model_construction_is_validated(edit, match):
    from dataclasses import replace
    arm = robot.paper_arm()
    with pytest.raises(ModelError, match=match):
        replace(arm, **edit(arm))


def test_repr_is_short():
    # the Puma 560's repr: test_triangle_inequality_warns_and_a_valid_tensor_does_not
    assert repr(robot.paper_arm()) == ("RobotModel('paper_arm', n=2, joints='RR', kind='derived', friction='sign', "
                                       "chain)")


@pytest.mark.parametrize("call, match", [
    (lambda a: a.eval_M([0.1]), r"q: expected shape \(2,\), got shape \(1,\)"),
    (lambda a: a.eval_C([0.1, 0.2], [0.1, 0.2, 0.3]), r"qdot: expected shape \(2,\)"),
    (lambda a: a.eval_G([0.1, float("nan")]), "q: expected finite"),
    (lambda a: a.eval_F("x"), "qdot: expected a real number"),
    (lambda a: a.eval_forward([0, 0], [0, 0], [1.0]), r"tau: expected shape \(2,\)"),
    (lambda a: a.eval_inverse([0, 0], [0, 0], [0, 0], De=[1, 2, 3]), r"De: expected shape \(2,\)"),
])
def test_eval_helpers_check_lengths(call, match):
    with pytest.raises(ModelError, match=match):
        call(robot.paper_arm())


def test_eval_helpers_round_trip():
    arm = robot.paper_arm()
    q, qd, tau = np.array([0.3, -0.2]), np.array([0.5, -1.0]), np.array([3.0, -2.0])
    qdd = arm.eval_forward(q, qd, tau)
    assert qdd.shape == (2,)
    # 1e-12: one 2x2 solve on O(10) numbers
    np.testing.assert_allclose(arm.eval_inverse(q, qd, qdd), tau, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(arm.eval_F(qd), [paper_data.COULOMB[0], -paper_data.COULOMB[1]], rtol=0, atol=0)


def test_limits_default_none_and_carried_by_dh_arm():
    assert robot.paper_arm().limits() == {"q_min": None, "q_max": None, "qdot_max": None, "tau_max": None}
    arm = robot.dh_arm([robot.DHLink(0, 1, 0, 1.0)], limits={"tau_max": [5.0], "q_min": [-1.0], "q_max": [1.0]})
    assert arm.tau_max == (5.0,) and arm.q_min == (-1.0,) and arm.qdot_max is None
    with pytest.raises(ModelError, match="limits: expected keys among q_min, q_max, qdot_max, tau_max, got unknown key"):
        robot.dh_arm([robot.DHLink(0, 1, 0, 1.0)], limits={"torque": [1.0]})
    # limits survive a friction change and a tool payload
    arm2 = arm.with_friction("tanh").with_tool_payload(0.1)
    assert arm2.tau_max == (5.0,) and arm2.q_max == (1.0,)


def test_paper_constants_are_paper_data_aliases():
    assert robot.PAPER_MASSES is paper_data.MASSES and robot.PAPER_LENGTHS is paper_data.LENGTHS
    assert robot.PAPER_GRAVITY == paper_data.GRAVITY and robot.PAPER_COULOMB is paper_data.COULOMB


def test_rnea_gravity_override_is_bounded():
    from symbolic.model import rnea
    from symbolic.errors import ConfigError

    chain = SerialChain((Joint("a"),), (Body("x", 1.0, (1, 0, 0)),))
    q = ca.SX.sym("q", 1)
    with pytest.raises(ConfigError, match=r"gravity: expected \|value\| <= 1e\+06 m/s\^2, got \[0.0, 0.0, 1e\+300\]"):
        rnea.rnea(chain, q, q, q, gravity=(0.0, 0.0, 1e300))
    with pytest.raises(ConfigError, match=r"gravity: expected shape \(3,\)"):
        rnea.rnea(chain, q, q, q, gravity=(0.0, 1.0))
