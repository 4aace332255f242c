"""Linear models: exact plant Jacobians, the named StateSpace systems, hand-derived PID poles and
FNN-SMC torque Jacobian, and the package's structure (every submodule's public names re-exported)."""
import importlib

import control
import numpy as np
import pytest

from fnnsmc_cg import linearize as L
from fnnsmc_cg import presets
from symbolic.control import linear
from symbolic import paper_data
from symbolic.model import robot
from symbolic.control.controller import step_call
from closed_form import paper_G, paper_M, paper_parameters
from tolerances import ROUNDOFF_RTOL

FC = np.array(paper_data.COULOMB)  # Section IV.A Coulomb friction [N m]

SUBMODULES = ("models", "nonlinear", "margins", "sampled", "disturbance", "plots", "summary", "report")


def test_package_reexports_every_public_name():
    for name in SUBMODULES:
        mod = importlib.import_module(f"fnnsmc_cg.linearize.{name}")
        assert mod.__all__, name
        for public in mod.__all__:
            assert public in L.__all__, (name, public)
            assert getattr(L, public) is getattr(mod, public), (name, public)
    # the command's options and handler moved to the CLI package: the library exports none of them
    assert not {"cli_linearize", "add_arguments"} & set(L.__all__)
    assert callable(importlib.import_module("fnnsmc_cg.cli.linearize").run)


def test_controller_choices_are_registered_presets():
    assert set(L.CONTROLLER_CHOICES) <= set(presets.CONTROLLERS.names())


# ---------------------------------------------------------------------------------------------
# plant Jacobians against central finite differences

def _models():
    return {
        "paper_tanh": robot.paper_arm().with_friction("tanh"),
        "paper_none": robot.paper_arm().with_friction("none"),
        "planar3_rod_tanh": robot.planar_arm(
            [1.5, 1.0, 0.5], [0.6, 0.5, 0.3], link="rod",
            friction=robot.Friction((0.3, 0.2, 0.1), (0.05, 0.05, 0.05), "tanh", 0.05)),
    }


@pytest.mark.parametrize("name", list(_models()))
@pytest.mark.slow
def test_plant_jacobian_matches_central_differences(name):
    arm = _models()[name]
    n = arm.n
    f = linear.plant_jacobian_function(arm)
    rng = np.random.default_rng(11)

    def xdot(x, u, d):
        return np.r_[x[n:], np.array(arm.forward(x[:n], x[n:], u, d)).ravel()]

    h = 1e-6
    for _ in range(15):
        q = rng.uniform(-np.pi, np.pi, n)
        # half the velocities on the tanh width scale, where the friction curvature is largest
        qd = rng.normal(0, 1, n) * np.where(rng.random(n) < 0.5, 0.01, 1.0)
        tau, de = rng.uniform(-20, 20, n), rng.uniform(-1, 1, n)
        _, A, B, E, _ = (np.array(v) for v in f(q, qd, tau, de))
        x0 = np.r_[q, qd]
        Afd = np.column_stack([(xdot(x0 + h * e, tau, de) - xdot(x0 - h * e, tau, de)) / (2 * h)
                               for e in np.eye(2 * n)])
        Bfd = np.column_stack([(xdot(x0, tau + h * e, de) - xdot(x0, tau - h * e, de)) / (2 * h) for e in np.eye(n)])
        # Tolerance 1e-6 of the Jacobian's scale: with h = 1e-6 the central-difference truncation is
        # h^2 |f'''| / 6, at most ~1e-7 even where tanh(qdot/0.01) bends hardest (f''' ~ Fc/width^3), and
        # round-off is ~1e-16 |f| / h ~ 1e-9; measured worst 5e-9.  A wrong entry is off by O(1).
        np.testing.assert_allclose(A, Afd, rtol=0, atol=1e-6 * max(1.0, np.abs(A).max()))
        np.testing.assert_allclose(B, Bfd, rtol=0, atol=1e-6 * max(1.0, np.abs(B).max()))
        np.testing.assert_array_equal(E, -B)  # De enters as tau - De: exactly -B


def test_plant_ss_names_and_equilibrium():
    arm = robot.paper_arm().with_friction("tanh")
    P = L.linear_plant(arm, [0.3, -0.2])
    assert P.state_labels == ["q[0]", "q[1]", "qdot[0]", "qdot[1]"]
    assert P.input_labels == ["tau[0]", "tau[1]"] and P.output_labels == ["q[0]", "q[1]"]
    lin = linear.linearize_plant(arm, [0.3, -0.2])
    # at rest with tau* = G(q*) the acceleration is zero (to round-off)
    np.testing.assert_allclose(lin.qddot, 0, atol=1e-12)
    # the tanh slope at rest is Fc / width (the viscous-like term the docs warn about)
    np.testing.assert_allclose(lin.friction_slope, FC / arm.friction.width, rtol=ROUNDOFF_RTOL)


def test_plant_along_reference_uses_inverse_dynamics():
    arm = robot.paper_arm().with_friction("tanh")
    t = np.array([0.0, 0.5, 0.8])
    q = 0.5 * np.sin(np.pi * t)[:, None] * [1, 1]
    qd = 0.5 * np.pi * np.cos(np.pi * t)[:, None] * [1, 1]
    qdd = -0.5 * np.pi ** 2 * np.sin(np.pi * t)[:, None] * [1, 1]
    lins = linear.linearize_plant_along(arm, t, q, qd, qdd)
    for k, lin in enumerate(lins):
        np.testing.assert_allclose(lin.qddot, qdd[k], rtol=1e-10, atol=1e-10)  # round-trip of inverse/forward
    # reversal (t = 0.5 s): full tanh slope; moving at 1.57 rad/s: slope ~ 0 (sech^2(157) underflows)
    np.testing.assert_allclose(lins[1].friction_slope, FC / 0.01, rtol=1e-9)
    assert np.all(lins[0].friction_slope < 1e-30)
    Ps = L.linear_plant_along(arm, t)
    assert len(Ps) == 3 and all(isinstance(P, control.StateSpace) for P in Ps)


@pytest.mark.slow
def test_loops_along_default_to_one_reference_period():
    loops = L.linearize_loop_along("pid", friction="none")
    times = np.array([lp.t for lp in loops])
    assert len(loops) == L.ALONG_POINTS
    # one period of 0.5 sin(pi t), endpoint excluded: 0, 0.05, ..., 1.95 s (exact in binary: 2 / 40)
    np.testing.assert_array_equal(times, np.arange(L.ALONG_POINTS) * (L.REFERENCE_PERIOD / L.ALONG_POINTS))
    assert L.REFERENCE_PERIOD == 2.0


# ---------------------------------------------------------------------------------------------
# PID poles against a hand derivation

def _hand_M_dG(q):
    """M(q) of the closed form and dG/dq, differentiated by hand from its G(q)."""
    m1, m2, l1, l2, g = paper_parameters()
    m12 = m1 + m2
    s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
    dG = np.array([[-m12 * l1 * g * s1 - m2 * l2 * g * s12, -m2 * l2 * g * s12],
                   [-m2 * l2 * g * s12, -m2 * l2 * g * s12]])
    return paper_M(q), dG


def _hand_pid_poles(q, fv):
    """Roots of det(M s^3 + (Kd + Fv) s^2 + (Kp + dG/dq) s + Ki).

    Linearising M qdd + C qdot + G + F = tau about rest (C qdot and dM/dq qdd are second order),
    with tau = Kp e + Ki int(e) + Kd edot, e = -dq:  (M s^2 + Fv s + dG/dq) q = -(Kp + Ki/s + Kd s) q.
    """
    M, dG = _hand_M_dG(q)
    Kp, Ki, Kd = (np.diag(presets.PID_GAINS[k]) for k in ("Kp", "Ki", "Kd"))
    Fv = np.diag(fv)
    P = [[np.array([M[i, j], Kd[i, j] + Fv[i, j], Kp[i, j] + dG[i, j], Ki[i, j]]) for j in range(2)] for i in range(2)]
    det = np.polysub(np.polymul(P[0][0], P[1][1]), np.polymul(P[0][1], P[1][0]))
    return np.roots(det)


@pytest.mark.parametrize("friction", ["none", "smooth"])
@pytest.mark.parametrize("at", [(0.0, 0.0), (0.3, -0.2), (-0.6, 1.1)])
def test_pid_poles_match_hand_derivation(at, friction):
    loop = L.linearize_loop("pid", np.array(at), friction)
    fv = np.zeros(2) if friction == "none" else FC / 0.01
    hand = _hand_pid_poles(np.array(at), fv)
    got = L.closed_loop_poles(loop)
    assert got.size == hand.size == 6
    for p in hand:  # match each hand pole to the nearest computed one
        k = np.argmin(np.abs(got - p))
        # rtol 1e-6: the poles span 6e-3 .. 2e3 rad/s; np.roots on the degree-6 polynomial loses a
        # few digits on the smallest ones (coefficients span 1e-1 .. 1e6); a wrong term moves them O(1).
        np.testing.assert_allclose(got[k], p, rtol=1e-6, atol=0)
        got = np.delete(got, k)


def test_pid_integrator_equilibrium_is_G_over_Ki():
    q = np.array([0.3, -0.2])
    loop = L.linearize_loop("pid", q, "none")
    z = loop.ctrl_lin.state[list(loop.ctrl_lin.dynamic)]
    np.testing.assert_allclose(z, paper_G(q) / np.array(presets.PID_GAINS["Ki"]), rtol=1e-10)  # Newton to 1e-10


# ---------------------------------------------------------------------------------------------
# FNN-SMC torque Jacobian by hand

def test_fnnsmc_jacobian_by_hand_at_rest():
    """At q* = 0, W = 0: tau = (Kp + g) s + P sigma - M_R Lambda qdot + ..., g = gamma eta / eps.

    s = -qdot - Lambda q; G_R, C_R Lambda q have zero slope at q = 0, qdot = 0; Ks sgn(s) drops out.
    """
    c = presets.get_controller("fnnsmc")
    p = c.params
    loop = L.linearize_loop(c, [0.0, 0.0], "none")
    g = p["gamma"] * p["eta"] / p["eps"]
    lam, kp = np.diag(p["Lambda"]), np.diag(p["Kp"])
    M, _ = _hand_M_dG(np.zeros(2))
    Dy_hand = np.hstack([-(kp + g * np.eye(2)) @ lam, -(kp + g * np.eye(2)) - M @ lam])
    # ROUNDOFF_RTOL: the same few products of O(1..1e3) numbers, evaluated two ways
    np.testing.assert_allclose(loop.ctrl_lin.Dy, Dy_hand, rtol=ROUNDOFF_RTOL, atol=1e-9)
    np.testing.assert_allclose(loop.ctrl_lin.Dz, np.diag(p["P"]), rtol=ROUNDOFF_RTOL)
    np.testing.assert_allclose(L.robust_slope(loop), [g, g], rtol=ROUNDOFF_RTOL)
    dropped = L.linearize_loop(c, [0.0, 0.0], "none", robust="drop")
    np.testing.assert_allclose(dropped.ctrl_lin.Dy, np.hstack([-kp @ lam, -kp - M @ lam]), rtol=ROUNDOFF_RTOL,
                               atol=1e-9)


def test_controller_jacobian_matches_finite_differences():
    c = presets.get_controller("fnnsmc")
    rng = np.random.default_rng(5)
    state = c.x0.copy()
    sl = c.state_slice("W[")
    state[sl] = rng.normal(0, 5, sl.stop - sl.start)
    q, qd = np.array([0.2, -0.4]), np.array([0.05, -0.03])
    h = 1e-7

    def fd(q_des):
        def tau(y):
            return np.array(step_call(c, 0.0, y[:2], y[2:], q_des, qd, np.zeros(2), state)[0]).ravel()
        y0 = np.r_[q, qd]
        return np.column_stack([(tau(y0 + h * e) - tau(y0 - h * e)) / (2 * h) for e in np.eye(4)])

    # away from s = 0 (s = Lambda (q_des - q) = [0.1, -0.05]) every term is smooth
    q_des = q + np.array([0.02, -0.01])
    lin = linear.linearize_controller(c, q, qd, q_des, qd, state=state)
    # atol 1e-4 of entries up to ~1.5e3: truncation h^2 |f'''| / 6 ~ 1e-14 * gamma eta / |s|^3 ~ 1e-10,
    # round-off ~1e-16 * 1e3 / h ~ 1e-6; a wrong term is off by >= 1
    np.testing.assert_allclose(lin.Dy, fd(q_des), rtol=0, atol=1e-4)
    # at s = 0 the relay Ks sgn(s) jumps by 2 Ks between the two FD points: its derivative is what
    # the Jacobian drops (d sign/ds = 0), so FD - Jacobian = -Ks / h on each joint's own q and qdot
    lin0 = linear.linearize_controller(c, q, qd, state=state)
    diff = fd(q) - lin0.Dy
    ks = np.array(c.params["Ks"])
    np.testing.assert_allclose(diff[:, :2], -np.diag(ks) / h, rtol=1e-6, atol=1e-2)
    np.testing.assert_allclose(diff[:, 2:], -np.diag(ks) / h, rtol=1e-6, atol=1e-2)
