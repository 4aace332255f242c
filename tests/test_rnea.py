"""Recursive Newton-Euler (symbolic/model/rnea.py) against the matrix form of the RobotModel.

Every product of the recursions (``M a + C(q, v) w + G``, the two-velocity Christoffel ``C``,
``1/2 v^T M v``, the composite-rigid-body ``M``, the forward dynamics by CRBA + LDL^T and by ABA)
is compared with the model's inlined ``M``, Christoffel ``C`` and ``G`` (symbolic/model/robot.py, from
the energies of symbolic/model/chain.py) at random points, on revolute arms (planar, Puma 560, UR5,
Panda), prismatic joints (SCARA; a skew-axis arm with a rotated base, tilted gravity, full
inertia tensors and armatures).  ``Mdot - 2C`` is checked skew-symmetric from the recursions
alone (Property 2, eq. 3).
"""
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from symbolic.model import rnea as R
from symbolic.model.chain import Body, Joint, SerialChain, rpy_matrix, transform
from symbolic.errors import ConfigError, ModelError
from symbolic.model.toml_file import load_robot_file
from symbolic.model.robot import (Friction, from_chain, paper_arm, paper_arm_printed, planar_arm,
                                  puma560)
from symbolic.model.toml_file import shipped_robots

# The recursions and the energy-derived matrices evaluate the same quantities by different
# double-precision operations (O(n) spatial products against expanded trigonometric polynomials):
# they agree to a few ulps of the largest term (torques up to ~1e2 N m): 1e-12 relative to the
# scale of each vector plus that floor.  A wrong frame, sign or inertia term shows at >= 1e-3.
RTOL = 1e-12
# Forward dynamics divides by M, whose condition number reaches ~1e5 on the Puma's light wrist:
# the two solves (LDL^T of different but equal M's, np.linalg.solve) then agree to ~1e-11 relative.
FD_RTOL = 1e-9
N_POINTS = 4


def close(actual, desired, rtol=RTOL):
    """|actual - desired| <= rtol * max(1, |desired|_inf) entrywise."""
    desired = np.asarray(desired, float)
    assert_allclose(np.asarray(actual, float), desired, rtol=0, atol=rtol * max(1.0, float(np.abs(desired).max())))


def skew_arm() -> SerialChain:
    """RPRP with skew axes, a rotated and shifted base, tilted gravity, full inertias, armatures."""
    def inertia(moments, rpy):
        Rm = rpy_matrix(rpy)
        return Rm @ np.diag(moments) @ Rm.T
    joints = (
        Joint("j1", "revolute", transform((0.0, 0.0, 0.3)), (0.0, 0.0, 1.0), armature=0.02),
        Joint("j2", "prismatic", transform((0.1, 0.05, 0.2), (0.3, -0.2, 0.1)), (0.3, 0.1, 1.0)),
        Joint("j3", "revolute", transform((0.0, 0.25, 0.0), (0.5, 0.0, 0.2)), (1.0, -0.4, 0.2), armature=0.01),
        Joint("j4", "prismatic", transform((0.2, 0.0, 0.05), (0.0, 0.7, 0.0)), (0.0, 1.0, 0.0), armature=0.5),
    )
    bodies = (
        Body("b1", 3.0, (0.05, 0.02, 0.1), inertia((0.02, 0.03, 0.04), (0.1, 0.2, 0.3))),
        Body("b2", 2.0, (0.0, 0.1, 0.05), inertia((0.01, 0.012, 0.015), (0.4, -0.1, 0.2))),
        Body("b3", 1.5, (0.1, 0.0, -0.03), inertia((0.005, 0.006, 0.008), (-0.3, 0.2, 0.6))),
        Body("b4", 0.7, (0.02, -0.01, 0.04), inertia((0.001, 0.0012, 0.002), (0.0, 0.5, -0.2))),
    )
    return SerialChain(joints, bodies, gravity=(0.5, -0.3, -9.81), base=transform((0.1, -0.2, 0.5), (0.2, -0.1, 0.4)),
                       name="skew_arm")


_BUILDERS = {
    "planar3": lambda: planar_arm([1.0, 2.0, 1.5], [0.5, 0.4, 0.3], link="rod", name="planar3"),
    "paper": lambda: paper_arm(),
    "skew_rprp": lambda: from_chain(skew_arm()),
    "scara": lambda: load_robot_file(shipped_robots()["scara"]),
    "puma560": lambda: puma560(),
    "ur5": lambda: load_robot_file(shipped_robots()["ur5"]),
    "panda": lambda: load_robot_file(shipped_robots()["panda"]),
}
#: Arms whose model (energies + Christoffel C) builds in well under a second.
FAST = ("planar3", "paper", "skew_rprp", "scara")
SLOW = ("puma560", "ur5", "panda")
_CACHE = {}


def model_of(name):
    if name not in _CACHE:
        _CACHE[name] = _BUILDERS[name]()
    return _CACHE[name]


ARMS = [pytest.param(a) for a in FAST] + [pytest.param(a, marks=pytest.mark.slow) for a in SLOW]


def points(n, seed=0):
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(-2.0, 2.0, n) for _ in range(4)) for _ in range(N_POINTS)]


def _sym(n):
    return [ca.SX.sym(k, n) for k in ("q", "a", "v", "w")]


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.slow
def test_products_equal_the_matrix_form(arm):
    """M a + C(q, v) w + G, the RNEA, C(q, v) w with v != w, G, M a, 1/2 v^T M v and the CRBA M."""
    model = model_of(arm)
    ch, n = model.chain, model.n
    q, a, v, w = _sym(n)
    dyn = R.ChainDynamics(ch, q)
    f = ca.Function("f", [q, a, v, w], [dyn.mcg(a, v, w), R.rnea(ch, q, v, a), R.rnea_cv(ch, q, v, w),
                                        R.gravity_expr(ch, q), R.mass_times(ch, q, a), dyn.kinetic_energy(v),
                                        dyn.mass_matrix()])
    for Q, A, V, W in points(n):
        M, G, Cv = model.eval_M(Q), model.eval_G(Q), model.eval_C(Q, V)
        mcg, tau, cvw, g, ma, ke, Mc = (np.array(x) for x in f(Q, A, V, W))
        close(mcg.ravel(), M @ A + Cv @ W + G)
        close(tau.ravel(), M @ A + Cv @ V + G)
        close(cvw.ravel(), Cv @ W)
        close(g.ravel(), G)
        close(ma.ravel(), M @ A)
        close(ke.item(), 0.5 * V @ M @ V)
        close(Mc, M)


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.slow
def test_forward_dynamics_crba_and_aba(arm):
    model = model_of(arm)
    ch, n = model.chain, model.n
    q, qd, tau = (ca.SX.sym(k, n) for k in ("q", "qd", "tau"))
    f = ca.Function("fd", [q, qd, tau], [R.forward_dynamics_expr(ch, q, qd, tau),
                                         R.forward_dynamics_expr(ch, q, qd, tau, method="aba")])
    for Q, V, T, _ in points(n, seed=1):
        want = np.linalg.solve(model.eval_M(Q), T - model.eval_C(Q, V) @ V - model.eval_G(Q))
        crba, aba = (np.array(x).ravel() for x in f(Q, V, T))
        close(crba, want, FD_RTOL)
        close(aba, want, FD_RTOL)


@pytest.mark.parametrize("arm", FAST)
@pytest.mark.slow
def test_two_velocity_form_is_christoffel(arm):
    """C(q, v) w = C(q, w) v, and the C(q, v) built column by column from rnea_cv keeps Mdot - 2C skew
    (Mdot from the CRBA M, so the check does not use robot.py's C)."""
    model = model_of(arm)
    ch, n = model.chain, model.n
    q, _, v, w = _sym(n)
    C = ca.horzcat(*[R.rnea_cv(ch, q, v, ca.DM.eye(n)[:, j]) for j in range(n)])
    Mx = R.mass_matrix_expr(ch, q)
    Mdot = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(Mx), q), v), n, n)
    f = ca.Function("f", [q, v, w], [R.rnea_cv(ch, q, v, w), R.rnea_cv(ch, q, w, v), Mdot - 2 * C, C])
    for Q, V, W, _ in points(n, seed=2):
        cvw, cwv, N, Cn = (np.array(x) for x in f(Q, V, W))
        close(cvw, cwv)
        scale = max(1.0, float(np.abs(Cn).max()))
        assert_allclose(N + N.T, 0.0, rtol=0, atol=RTOL * scale)
        close(Cn, model.eval_C(Q, V))


@pytest.mark.slow
def test_armature_is_on_the_diagonal_only():
    """The armature adds J_m G^2 to M[i, i] and nothing to C or G (chain.py's model)."""
    ch = skew_arm()
    bare = replace(ch, joints=tuple(replace(j, armature=0.0) for j in ch.joints))
    q, a, v, _ = _sym(ch.n)
    f = ca.Function("f", [q, a, v], [R.rnea(ch, q, v, a) - R.rnea(bare, q, v, a), R.mass_matrix_expr(ch, q)
                                     - R.mass_matrix_expr(bare, q)])
    Q, A, V, _ = points(ch.n)[0]
    dtau, dM = (np.array(x) for x in f(Q, A, V))
    arm = np.array([j.armature for j in ch.joints])
    close(dtau.ravel(), arm * A)
    close(dM, np.diag(arm))


def test_gravity_argument_and_base_rotation():
    """gravity=None is the chain's (in the world frame, through the base rotation); zeros drop G;
    another vector equals the chain rebuilt with it."""
    ch = skew_arm()
    q = ca.SX.sym("q", ch.n)
    g2 = (1.0, 2.0, -3.0)
    f = ca.Function("f", [q], [R.gravity_expr(ch, q), R.rnea_mcg(ch, q, gravity=(0.0, 0.0, 0.0)),
                               R.rnea_mcg(ch, q, gravity=g2), R.gravity_expr(replace(ch, gravity=g2), q)])
    Q = points(ch.n)[0][0]
    g, g0, gg, gref = (np.array(x).ravel() for x in f(Q))
    close(g, model_of("skew_rprp").eval_G(Q))
    assert np.all(g0 == 0.0)
    close(gg, gref)
    assert np.abs(g).max() > 1.0   # the comparison is not between zeros


@pytest.mark.slow
def test_model_functions_match_inverse_and_forward_with_friction():
    """inverse/forward_dynamics_function add the model's friction and De like RobotModel.inverse/forward."""
    base = planar_arm([1.0, 2.0, 1.5], [0.5, 0.4, 0.3], link="rod", name="p3",
                      friction=Friction((0.3, 0.2, 0.1), (0.05, 0.04, 0.03), "tanh"))
    inv, fwd = R.inverse_dynamics_function(base), R.forward_dynamics_function(base, method="aba")
    assert inv.name() == "p3_inverse" and fwd.name() == "p3_forward"
    assert inv.name_in() == base.inverse.name_in() and fwd.name_in() == base.forward.name_in()
    rng = np.random.default_rng(3)
    for _ in range(3):
        Q, V, A, D = (rng.uniform(-1, 1, 3) for _ in range(4))
        close(np.array(inv(Q, V, A, D)).ravel(), np.array(base.inverse(Q, V, A, D)).ravel())
        T = np.array(base.inverse(Q, V, A, D)).ravel()
        close(np.array(fwd(Q, V, T, D)).ravel(), A, FD_RTOL)


@pytest.mark.slow
def test_six_joint_recursions_are_an_order_smaller():
    """Puma 560: the RNEA inverse dynamics and the CRBA forward dynamics against the inlined matrices."""
    model = model_of("puma560")
    inv = R.inverse_dynamics_function(model)
    fwd = R.forward_dynamics_function(model)
    assert inv.n_instructions() * 10 < model.inverse_matrix.n_instructions()
    assert fwd.n_instructions() * 4 < model.forward_matrix.n_instructions()
    # the model's own Functions are the recursions (dynamics_form "rnea" from 3 joints on)
    assert model.dynamics_form == "rnea" and model.forward.n_instructions() == fwd.n_instructions()


def test_a_single_revolute_joint_closed_form():
    """A pendulum (mass m at distance l, inertia I_c, armature J): tau = (I_c + m l^2 + J) qdd + m g l cos q."""
    m, l, Ic, J, g = 2.0, 0.5, 0.01, 0.03, 9.81
    ch = SerialChain((Joint("j", "revolute", np.eye(4), (0.0, 0.0, 1.0), armature=J),),
                     (Body("b", m, (l, 0.0, 0.0), np.diag([0.0, Ic, Ic])),), gravity=(0.0, -g, 0.0))
    q, qd, qdd = ca.SX.sym("q"), ca.SX.sym("qd"), ca.SX.sym("qdd")
    f = ca.Function("f", [q, qd, qdd], [R.rnea(ch, q, qd, qdd), R.forward_dynamics_expr(ch, q, qd, ca.SX(0.0))])
    for Q, QD, QDD in ((0.3, 1.0, -2.0), (-1.2, -0.5, 0.7)):
        tau, acc = (float(x) for x in f(Q, QD, QDD))
        close(tau, (Ic + m * l ** 2 + J) * QDD + m * g * l * np.cos(Q))
        close(acc, -m * g * l * np.cos(Q) / (Ic + m * l ** 2 + J))


def test_solve_ldl_matches_numpy():
    A = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]])
    b = np.array([1.0, -2.0, 0.5])
    close(np.array(ca.evalf(R.solve_ldl(ca.SX(ca.DM(A)), ca.SX(ca.DM(b))))).ravel(), np.linalg.solve(A, b))


# ---------------------------------------------------------------------------------------------
# bad input

def test_bad_inputs_name_the_argument():
    ch = skew_arm()
    q = ca.SX.sym("q", ch.n)
    with pytest.raises(ModelError, match=r"^chain: expected a SerialChain, got RobotModel"):
        R.rnea(model_of("planar3"), q, q, q)
    with pytest.raises(ConfigError, match=r"^q: expected shape \(4, 1\) \(one entry per joint\), got shape \(3, 1\)"):
        R.gravity_expr(ch, ca.SX.sym("q", 3))
    with pytest.raises(ConfigError, match=r"^w: expected None when v is None"):
        R.rnea_mcg(ch, q, w=q)
    with pytest.raises(ConfigError, match=r"^q: expected a casadi.SX .* got a casadi.MX"):
        R.gravity_expr(ch, ca.MX.sym("q", 4))
    with pytest.raises(ConfigError, match=r"^gravity: expected"):
        R.rnea_mcg(ch, q, gravity=(0.0, 9.81))
    with pytest.raises(ConfigError, match=r"^method: expected one of crba, aba"):
        R.forward_dynamics_expr(ch, q, q, q, method="lu")
    with pytest.raises(ModelError, match=r"^model: expected a model built from a serial chain .*'paper_arm_printed'"):
        R.inverse_dynamics_function(paper_arm_printed())
    with pytest.raises(ModelError, match=r"^model: expected a RobotModel with a serial chain, got SerialChain"):
        R.forward_dynamics_function(ch)
