"""A plant whose payload, friction scale and disturbance scale are symbolic inputs.

For a fixed centre of mass, the inertia matrix, the Coriolis matrix and the gravity vector of
eq. (1) are affine in a point payload's mass ``m`` (they are linear in every link's inertial
parameters, and a point mass adds ``m`` times a fixed inertia shape), so two models built at
``m = 0`` and ``m = 1`` give the parametric plant exactly::

    M(q; m) = M_0(q) + m (M_1(q) - M_0(q)),   likewise C(q, qdot; m), G(q; m)

(the paper arm's payload, Section IV.B, adds ``m`` to *each* link: the same argument holds).
Friction and disturbance are scaled::

    qddot = M(q; m)^-1 (tau - s_d De(t) - C(q, qdot; m) qdot - G(q; m) - s_f F(qdot))

with ``theta = [m, s_f, s_d]`` (:data:`PLANT_PARAM_NAMES`).  A sweep over plant variations then
compiles one closed loop and passes ``theta`` per run (:mod:`fnnsmc_cg.sim.batch`).

The affine form uses the matrix expressions of the two models (``M_expr``, ``C_expr``, ``G_expr``),
whatever :attr:`symbolic.model.robot.RobotModel.dynamics_form` the models use for their own ``forward``.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from symbolic.errors import ModelError, check_model
from symbolic.model.robot import RobotModel, solve_spd

__all__ = ["PLANT_PARAM_NAMES", "PLANT_PARAM_DEFAULTS", "ParametricPlant", "parametric_plant"]

#: The plant parameters ``theta``: payload mass [kg] (the 0 -> 1 kg direction of the two models),
#: friction scale [-] (multiplies F(qdot)), disturbance scale [-] (multiplies De(t)).
PLANT_PARAM_NAMES = ("payload", "friction_scale", "disturbance_scale")
#: ``theta`` of the unchanged plant: the payload-0 model, friction and disturbance as given.
PLANT_PARAM_DEFAULTS = (0.0, 1.0, 1.0)


@dataclass(frozen=True, eq=False)
class ParametricPlant:
    """Eq. (1) with ``theta = [payload, friction_scale, disturbance_scale]`` as inputs.

    Attributes
    ----------
    name : str
        Prefix of the Function names.
    n : int
        Number of joints.
    forward_p : casadi.Function
        ``<name>_forward_p(q, qdot, tau, De, theta) -> qddot``: inputs ``q`` [rad], ``qdot``
        [rad/s], ``tau`` [N m], ``De`` [N m] (each (n, 1)) and ``theta`` (3, 1); output (n, 1)
        [rad/s^2].
    """

    name: str
    n: int
    forward_p: ca.Function

    def bound(self, theta) -> "_BoundPlant":
        """The plant at a given (symbolic or numeric) ``theta``, shaped like a RobotModel for
        :func:`symbolic.control.closed_loop.rk4_hold` (``n`` and ``forward(q, qdot, tau, De)``).

        Parameters
        ----------
        theta : casadi.SX or array-like, shape (3,)
            ``[payload [kg], friction_scale, disturbance_scale]``.

        Returns
        -------
        object
            With ``n`` and ``forward(q, qdot, tau, De) -> qddot``; the disturbance is scaled by
            ``theta[2]`` inside ``forward``.
        """
        return _BoundPlant(self.n, self.forward_p, theta)


@dataclass(frozen=True, eq=False)
class _BoundPlant:
    n: int
    forward_p: ca.Function
    theta: object

    def forward(self, q, qdot, tau, De):
        return self.forward_p(q, qdot, tau, De, self.theta)


def parametric_plant(model0: RobotModel, model1: RobotModel, name: str | None = None) -> ParametricPlant:
    """The parametric plant from the same arm built with a payload of 0 kg and of 1 kg.

    Parameters
    ----------
    model0 : RobotModel
        The arm with no payload (its friction is the one scaled by ``friction_scale``).
    model1 : RobotModel
        The same arm with 1 kg of payload at the same centre of mass (the paper arm: 1 kg added to
        each link, :func:`symbolic.model.robot.paper_arm`; a chain: :func:`symbolic.model.robot.with_tool_payload`).
    name : str, optional
        Prefix of the Function (default ``<model0.name>_p``).

    Returns
    -------
    ParametricPlant
        ``M = M_0 + m (M_1 - M_0)`` etc. (module docstring).

    Raises
    ------
    ModelError
        Not RobotModels, different joint counts, or different friction (the two models must
        differ by the payload only).
    """
    check_model("model0", model0)
    check_model("model1", model1)
    if model1.n != model0.n:
        raise ModelError(f"model1: expected {model0.n} joints like model0, got {model1.n}")
    if model1.friction != model0.friction:
        raise ModelError("model1: expected the friction of model0 (the two models may differ by the payload only), "
                         f"got {model1.friction} and {model0.friction}")
    n = model0.n
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qdot", n)
    tau = ca.SX.sym("tau", n)
    de = ca.SX.sym("De", n)
    theta = ca.SX.sym("theta", len(PLANT_PARAM_NAMES))
    m, s_f, s_d = theta[0], theta[1], theta[2]
    M0, M1 = model0.M(q), model1.M(q)
    C0, C1 = model0.C(q, qd), model1.C(q, qd)
    G0, G1 = model0.G(q), model1.G(q)
    M = M0 + m * (M1 - M0)
    C = C0 + m * (C1 - C0)
    G = G0 + m * (G1 - G0)
    F = model0.F(qd)
    # the order of the terms as in RobotModel.forward_matrix, so that theta = (0, 1, 1) is that plant
    rhs = tau - s_d * de - ca.mtimes(C, qd) - G - s_f * F
    qddot = solve_spd(M, rhs)
    fname = f"{name or model0.name + '_p'}_forward_p"
    f = ca.Function(fname, [q, qd, tau, de, theta], [qddot], ["q", "qdot", "tau", "De", "theta"], ["qddot"])
    return ParametricPlant(name=name or f"{model0.name}_p", n=n, forward_p=f)
