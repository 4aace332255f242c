"""Exact linearisation of the plant (1) and of a controller step, by CasADi Jacobians.

Plant, eq. (1) in state form, ``x = [q; qdot]``::

    xdot = f(x, tau, De) = [qdot; M(q)^-1 (tau - De - C(q, qdot) qdot - G(q) - F(qdot))]

linearised about ``(x*, tau*, De*)``::

    d(dx)/dt = A dx + B dtau + E dDe,   A = df/dx,  B = df/dtau,  E = df/dDe = -B

with ``A``, ``B``, ``E`` the symbolic Jacobians of :attr:`RobotModel.forward` (``casadi.jacobian``,
no finite differences), evaluated at the point.  The usual operating point is an equilibrium
``q = q*, qdot = 0, tau* = G(q*) + F(0)``; :func:`linearize_plant_along` gives the sequence of
frozen-time models along a reference trajectory (``tau*`` from the inverse dynamics).

Friction.  The paper's Coulomb model ``Fc sign(qdot)`` is not differentiable at ``qdot = 0``, so
the plant must use the smooth model ``Fc tanh(qdot / width)`` (``RobotModel.with_friction("tanh")``)
or none; a model with sign friction is rejected.  The tanh model's slope at ``qdot = 0`` is
``Fc / width`` [N m s/rad], a large viscous-like damping (0.8 / 0.01 = 80 and 0.5 / 0.01 = 50 for
the paper arm with the default width 0.01 rad/s), which vanishes as soon as ``|qdot| >> width``.

Controller.  Every controller is the discrete step ``(tau_k, p_{k+1}) = step(t_k, q_k, qdot_k,
ref_k, p_k)``.  :func:`linearize_controller` differentiates the step Function itself (the symbolic
torque as implemented) with respect to ``q``, ``qdot``, the reference and the *dynamic* part ``z``
of the controller state (integrators: PID ``int_e``, FNN-SMC ``sigma``); the other state entries
(FNN weights ``W``, centres ``delta``, widths ``rho``) are frozen at given values.  Because every
controller-internal ODE is discretised by forward Euler (``p_{k+1} = p_k + Ts pdot``), the
continuous-time rate is exactly ``zdot = (z_{k+1} - z_k) / Ts``.  Non-smooth elements of the
torque are linearised by CasADi's derivative rules: ``d sign(x)/dx = 0`` (a relay is dropped),
``sqrt(s^T s + eps^2)`` is smooth (its gain at ``s = 0`` is kept), saturations have slope 1 inside.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from symbolic.control.controller import Controller, step_call
from symbolic.errors import ConfigError, ModelError, check_finite, check_instance, check_model, check_vector
from symbolic.model.robot import RobotModel

__all__ = [
    "PlantLinearization",
    "ControllerLinearization",
    "plant_jacobian_function",
    "controller_jacobian_function",
    "equilibrium_torque",
    "linearize_plant",
    "linearize_plant_along",
    "linearize_controller",
    "linearize_controller_along",
    "dynamic_state_indices",
    "controller_equilibrium",
    "newton_step",
    "FROZEN_PREFIXES",
    "TORQUE_MEMORY_PREFIX",
]

#: State entries frozen (not linearised as states) by default: the FNN's adaptive parameters, and the
#: safety layer's previous torque ``tau_prev`` (the rate limit's memory: inside the limit, the only
#: place a linearisation is about, the torque does not depend on it).
FROZEN_PREFIXES = ("W[", "delta[", "rho[", "tau_prev[")
#: The previous-torque memory of the rate limit, held at the operating point's torque
#: (:func:`linearize_controller_along` with ``tau_star``: ``tau_prev = tau*``, as at an equilibrium).
TORQUE_MEMORY_PREFIX = "tau_prev["


# ---------------------------------------------------------------------------------------------
# plant

@dataclass(frozen=True, eq=False)
class PlantLinearization:
    """The plant (1) linearised at one point: ``d(dx)/dt = A dx + B dtau + E dDe``.

    Attributes
    ----------
    A : numpy.ndarray, shape (2n, 2n)
        ``df/dx`` with ``x = [q; qdot]`` [1/s and 1/s^2 blocks].
    B : numpy.ndarray, shape (2n, n)
        ``df/dtau`` = ``[0; M(q)^-1]`` [1/(kg m^2)].
    E : numpy.ndarray, shape (2n, n)
        ``df/dDe`` = ``-B`` (the disturbance enters as ``tau - De``).
    q, qdot, tau, De : numpy.ndarray, shape (n,)
        The operating point [rad, rad/s, N m, N m].
    qddot : numpy.ndarray, shape (n,)
        ``forward(q, qdot, tau, De)`` at the point (0 at an equilibrium) [rad/s^2].
    friction : str
        The plant's friction model (``"tanh"`` or ``"none"``).
    friction_width : float or None
        Velocity scale of the tanh model [rad/s], None without friction.
    friction_slope : numpy.ndarray, shape (n,)
        ``dF_i/dqdot_i`` at the point [N m s/rad] (``Fc / width`` at ``qdot = 0`` for tanh).
    t : float or None
        Time on the reference trajectory [s], None for an equilibrium.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    tau: np.ndarray
    De: np.ndarray
    qddot: np.ndarray
    friction: str
    friction_width: float | None
    friction_slope: np.ndarray
    t: float | None = None

    @property
    def n(self) -> int:
        """Number of joints ``n`` (the length of :attr:`q`).

        Returns
        -------
        int
            ``q.size``.
        """
        return self.q.size


def _check_smooth(model: RobotModel) -> None:
    check_model("model", model)
    if model.friction.model == "sign":
        raise ModelError(
            "model.friction: the sign (Coulomb) friction model is not differentiable at qdot = 0; "
            "linearise model.with_friction('tanh') (smooth) or model.with_friction('none'), got 'sign'")


#: model -> its plant Jacobian Function (built once per RobotModel object).
_PLANT_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def plant_jacobian_function(model: RobotModel) -> ca.Function:
    """The exact Jacobians of the plant's state derivative as one Function.

    Parameters
    ----------
    model : RobotModel
        With friction ``"tanh"`` or ``"none"`` (``"sign"`` raises).

    Returns
    -------
    casadi.Function
        ``<name>_plant_jacobians(q, qdot, tau, De) -> (xdot, A, B, E, dF)``, with ``xdot``
        (2n, 1), ``A`` (2n, 2n), ``B`` and ``E`` (2n, n), ``dF = dF/dqdot`` (n, n); built once per
        model object (cached).

    Raises
    ------
    ModelError
        Not a RobotModel, or a model with sign friction.
    """
    _check_smooth(model)
    if model not in _PLANT_CACHE:
        _PLANT_CACHE[model] = _plant_jacobian_function(model)
    return _PLANT_CACHE[model]


def _plant_jacobian_function(model: RobotModel) -> ca.Function:
    n = model.n
    q, qdot = ca.SX.sym("q", n), ca.SX.sym("qdot", n)
    tau, de = ca.SX.sym("tau", n), ca.SX.sym("De", n)
    qddot = model.forward(q, qdot, tau, de)
    x = ca.vertcat(q, qdot)
    xdot = ca.vertcat(qdot, qddot)
    dF = ca.jacobian(model.F(qdot), qdot)
    return ca.Function(f"{model.name}_plant_jacobians", [q, qdot, tau, de],
                       [xdot, ca.jacobian(xdot, x), ca.jacobian(xdot, tau), ca.jacobian(xdot, de), dF],
                       ["q", "qdot", "tau", "De"], ["xdot", "A", "B", "E", "dF"])


def equilibrium_torque(model: RobotModel, q) -> np.ndarray:
    """``tau* = G(q*) + F(0)``: the torque that holds the arm at rest at ``q*`` (De = 0) [N m].

    Eq. (1) with ``qdot = qddot = 0``.

    Parameters
    ----------
    model : RobotModel
        The arm.
    q : array_like, shape (n,)
        The rest configuration ``q*`` [rad].

    Returns
    -------
    numpy.ndarray, shape (n,)
        The holding torque ``tau*`` [N m].

    Raises
    ------
    ModelError
        ``q`` of the wrong shape or not finite.
    """
    q = check_vector("q", q, model.n, ModelError)
    return (np.asarray(model.G(q)).ravel() + np.asarray(model.F(np.zeros(model.n))).ravel())


def _friction_info(model: RobotModel):
    if model.friction.model == "none":
        return "none", None
    return model.friction.model, model.friction.width


def linearize_plant(model: RobotModel, q, qdot=None, tau=None, De=None) -> PlantLinearization:
    """Linearise the plant (1) at one point by exact Jacobians.

    Parameters
    ----------
    model : RobotModel
        Friction ``"tanh"`` (smooth, slope ``Fc / width`` at ``qdot = 0``) or ``"none"``.
    q : array_like, shape (n,)
        Joint positions [rad].
    qdot : array_like, shape (n,), optional
        Joint velocities [rad/s] (default 0).
    tau : array_like, shape (n,), optional
        Torques [N m] (default: the equilibrium torque ``G(q) + F(0)`` when ``qdot = 0``;
        required when ``qdot`` is not zero, see :func:`linearize_plant_along`).
    De : array_like, shape (n,), optional
        Disturbance [N m] (default 0).

    Returns
    -------
    PlantLinearization
        ``A``, ``B``, ``E`` of ``d(dx)/dt = A dx + B dtau + E dDe`` (``x = [q; qdot]``) and the operating point.

    Raises
    ------
    ModelError
        Sign friction, wrong shapes, non-finite values, or ``tau`` missing while ``qdot != 0``.
    """
    _check_smooth(model)
    n = model.n
    q = check_vector("q", q, n, ModelError)
    qdot = np.zeros(n) if qdot is None else check_vector("qdot", qdot, n, ModelError)
    De = np.zeros(n) if De is None else check_vector("De", De, n, ModelError)
    if tau is None:
        if np.any(qdot != 0):
            raise ModelError("tau: expected the torque at a moving operating point (qdot != 0), got None")
        tau = equilibrium_torque(model, q) + De
    tau = check_vector("tau", tau, n, ModelError)
    xdot, A, B, E, dF = plant_jacobian_function(model)(q, qdot, tau, De)
    fr, width = _friction_info(model)
    return PlantLinearization(A=np.array(A), B=np.array(B), E=np.array(E), q=q, qdot=qdot, tau=tau, De=De,
                              qddot=np.array(xdot).ravel()[n:], friction=fr, friction_width=width,
                              friction_slope=np.diag(np.array(dF)).copy())


def linearize_plant_along(model: RobotModel, t, q, qdot, qddot) -> tuple:
    """Frozen-time linear models along a reference trajectory.

    At each sample ``k`` the plant is linearised about ``(q_k, qdot_k)`` with the torque that
    realises the reference, ``tau_k = inverse(q_k, qdot_k, qddot_k, 0)`` (so ``qddot`` at the point
    equals the reference's).  The Jacobians do not depend on ``De`` (it enters additively).

    Parameters
    ----------
    model : RobotModel
        Friction ``"tanh"`` or ``"none"``.
    t : array_like, shape (K,)
        Sample times [s].
    q, qdot, qddot : array_like, shape (K, n)
        Reference positions [rad], velocities [rad/s], accelerations [rad/s^2].

    Returns
    -------
    tuple of PlantLinearization
        One per sample, with ``t`` set.

    Raises
    ------
    ModelError
        Not a RobotModel, sign friction, non-finite values, or ``q``/``qdot``/``qddot`` not of shape
        ``(K, n)``.
    """
    _check_smooth(model)
    n = model.n
    t = check_finite("t", t, ModelError).ravel()
    arrs = []
    for name, v in (("q", q), ("qdot", qdot), ("qddot", qddot)):
        a = check_finite(name, v, ModelError)
        if a.shape != (t.size, n):
            raise ModelError(f"{name}: expected shape ({t.size}, {n}), got shape {a.shape}")
        arrs.append(a)
    q, qdot, qddot = arrs
    K = t.size
    tau = np.array(model.inverse.map(K)(q.T, qdot.T, qddot.T, np.zeros((n, K)))).T.reshape(K, n)
    jac = plant_jacobian_function(model).map(K)
    xdot, A, B, E, dF = (np.array(v) for v in jac(q.T, qdot.T, tau.T, np.zeros((n, K))))
    fr, width = _friction_info(model)
    out = []
    for k in range(K):
        sl2, sl1 = slice(2 * n * k, 2 * n * (k + 1)), slice(n * k, n * (k + 1))
        out.append(PlantLinearization(A=A[:, sl2].copy(), B=B[:, sl1].copy(), E=E[:, sl1].copy(), q=q[k].copy(),
                                      qdot=qdot[k].copy(), tau=tau[k].copy(), De=np.zeros(n),
                                      qddot=xdot[n:, k].copy(), friction=fr, friction_width=width,
                                      friction_slope=np.diag(dF[:, sl1]).copy(), t=float(t[k])))
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# controller

def dynamic_state_indices(controller: Controller, frozen_prefixes: Sequence[str] = FROZEN_PREFIXES) -> tuple:
    """Indices of the controller state entries kept as linear states (all but the frozen ones).

    Parameters
    ----------
    controller : Controller
        The controller whose ``state_names`` are filtered.
    frozen_prefixes : sequence of str
        Name prefixes of the frozen entries (default :data:`FROZEN_PREFIXES`: the FNN's ``W``,
        ``delta`` and ``rho``).

    Returns
    -------
    tuple of int
        Increasing indices into the controller state of the entries whose name starts with none of
        ``frozen_prefixes`` (PID ``int_e``, FNN-SMC ``sigma``).

    Raises
    ------
    ConfigError
        ``controller`` is not a Controller.
    """
    check_instance("controller", controller, Controller)
    prefixes = tuple(frozen_prefixes)
    return tuple(i for i, s in enumerate(controller.state_names) if not s.startswith(prefixes))


@dataclass(frozen=True, eq=False)
class ControllerLinearization:
    """A controller step linearised at one point, as implemented (discrete, at ``Ts``).

    Discrete form (``z`` the dynamic state entries, ``y = [q; qdot]``, ``r = [q_des; qdot_des;
    qddot_des]``, deviations from the point)::

        dtau_k    = Dy dy_k + Dz dz_k + Dr dr_k
        dz_{k+1}  = Fy dy_k + Fz dz_k + Fr dr_k

    Continuous-time rates (forward Euler, exact): ``zdot = (Fy dy + (Fz - I) dz + Fr dr) / Ts``.

    Attributes
    ----------
    Dy, Dz, Dr : numpy.ndarray
        Torque Jacobians, shapes (n, 2n), (n, nz), (n, 3n).
    Fy, Fz, Fr : numpy.ndarray
        Next-state Jacobians of the dynamic entries, shapes (nz, 2n), (nz, nz), (nz, 3n).
    Ry : numpy.ndarray, shape (n_log, 2n)
        Jacobian of the log vector with respect to ``y`` (e.g. the robust term ``tau_s``).
    Rr : numpy.ndarray, shape (n_log, 3n), or None
        Jacobian of the log vector with respect to the reference ``r``.
    dynamic : tuple of int
        Indices of the dynamic entries in the controller state.
    state_names : tuple of str
        Their names.
    state : numpy.ndarray
        The full controller state at the point (frozen entries included).
    tau : numpy.ndarray, shape (n,)
        The torque at the point [N m].
    rate : numpy.ndarray, shape (nz,)
        ``(z_{k+1} - z_k) / Ts`` at the point (0 at an equilibrium).
    Ts : float
        The controller's sample time [s].
    log_names : tuple of str
    """

    Dy: np.ndarray
    Dz: np.ndarray
    Dr: np.ndarray
    Fy: np.ndarray
    Fz: np.ndarray
    Fr: np.ndarray
    Ry: np.ndarray
    dynamic: tuple
    state_names: tuple
    state: np.ndarray
    tau: np.ndarray
    rate: np.ndarray
    Ts: float
    log_names: tuple
    Rr: np.ndarray | None = None

    @property
    def nz(self) -> int:
        """Number of dynamic (linearised) controller state entries.

        Returns
        -------
        int
            ``len(dynamic)``.
        """
        return len(self.dynamic)

    def continuous(self) -> tuple:
        """``(Ac, By, Cz, Dy)``: ``zdot = Ac z + By y``, ``tau = Cz z + Dy y`` (reference fixed).

        Returns
        -------
        tuple of numpy.ndarray
            ``Ac = (Fz - I) / Ts`` (nz, nz) [1/s], ``By = Fy / Ts`` (nz, 2n), ``Cz = Dz`` (n, nz),
            ``Dy`` (n, 2n); exact for the forward-Euler controller states.
        """
        Ac = (self.Fz - np.eye(self.nz)) / self.Ts
        return Ac, self.Fy / self.Ts, self.Dz, self.Dy

    def discrete(self, Ts: float | None = None) -> tuple:
        """``(Ad, By, Cz, Dy)`` of the sampled controller at ``Ts`` (default: its own).

        For another ``Ts`` the Euler step is redone with the same rate: ``z_{k+1} = z_k + Ts zdot``.

        Parameters
        ----------
        Ts : float or None
            Sample time [s]; ``None`` keeps the controller's own (``Ad = Fz``, ``By = Fy``).

        Returns
        -------
        tuple of numpy.ndarray
            ``Ad`` (nz, nz), ``By`` (nz, 2n), ``Cz = Dz`` (n, nz), ``Dy`` (n, 2n):
            ``z_{k+1} = Ad z_k + By y_k``, ``tau_k = Cz z_k + Dy y_k``.
        """
        if Ts is None:
            return self.Fz, self.Fy, self.Dz, self.Dy
        Ac, By, Cz, Dy = self.continuous()
        return np.eye(self.nz) + Ts * Ac, Ts * By, Cz, Dy


#: controller -> {dynamic indices: Jacobian Function}; building it differentiates the whole step.
_JACOBIAN_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def controller_jacobian_function(controller: Controller, dynamic: Sequence[int] | None = None) -> ca.Function:
    """Jacobians of a controller step with respect to ``y = [q; qdot]``, ``z`` and the reference.

    Built once per controller and set of dynamic indices (cached).

    Parameters
    ----------
    controller : Controller
        The controller whose ``step`` Function is differentiated.
    dynamic : sequence of int, optional
        Indices of the state entries kept as linear states ``z`` (default
        :func:`dynamic_state_indices`).

    Returns
    -------
    casadi.Function
        ``<name>_step_jacobians(t, q, qdot, q_des, qdot_des, qddot_des, state, params) -> (tau,
        z_next, Dy, Dz, Dr, Fy, Fz, Fr, Ry, Rr)``; ``z`` = the state entries listed in ``dynamic``
        (default: :func:`dynamic_state_indices`); ``Ry``, ``Rr`` the log's Jacobians with respect to
        ``y`` and the reference.  ``params`` is the step's run-time parameter vector (pass
        ``controller.p0`` for the defaults; unused, of length 0, for a step without it): the
        Jacobians are with respect to the signals, not the parameters.

    Raises
    ------
    ConfigError
        ``controller`` is not a Controller (checked when ``dynamic`` is None), or an index in
        ``dynamic`` outside ``[0, n_state)``.
    """
    idx = dynamic_state_indices(controller) if dynamic is None else tuple(int(i) for i in dynamic)
    if any(i < 0 or i >= controller.n_state for i in idx):
        raise ConfigError(f"dynamic: expected state indices in [0, {controller.n_state}), got {list(idx)}")
    cache = _JACOBIAN_CACHE.setdefault(controller, {})
    if idx not in cache:
        cache[idx] = _controller_jacobian_function(controller, idx)
    return cache[idx]


def _controller_jacobian_function(controller: Controller, idx: tuple) -> ca.Function:
    n = controller.n
    t = ca.SX.sym("t")
    q, qdot = ca.SX.sym("q", n), ca.SX.sym("qdot", n)
    qd, qdd, qddd = ca.SX.sym("q_des", n), ca.SX.sym("qdot_des", n), ca.SX.sym("qddot_des", n)
    frozen = ca.SX.sym("state", controller.n_state)
    z = ca.SX.sym("z", len(idx))
    p = ca.SX.sym("params", controller.p0.size)
    state = ca.SX(frozen)
    for k, i in enumerate(idx):
        state[i] = z[k]
    tau, state_next, log = step_call(controller, t, q, qdot, qd, qdd, qddd, state, p if controller.has_params else None)
    z_next = ca.vertcat(*[state_next[i] for i in idx]) if idx else ca.SX.zeros(0, 1)
    y = ca.vertcat(q, qdot)
    r = ca.vertcat(qd, qdd, qddd)
    outs = [tau, z_next, ca.jacobian(tau, y), ca.jacobian(tau, z), ca.jacobian(tau, r),
            ca.jacobian(z_next, y), ca.jacobian(z_next, z), ca.jacobian(z_next, r), ca.jacobian(log, y),
            ca.jacobian(log, r)]
    f = ca.Function(f"{controller.name}_step_jacobians_inner", [t, q, qdot, qd, qdd, qddd, frozen, z, p], outs)
    # substitute z from the state vector so the caller passes one state
    st = ca.SX.sym("state", controller.n_state)
    zs = ca.vertcat(*[st[i] for i in idx]) if idx else ca.SX.zeros(0, 1)
    res = f(t, q, qdot, qd, qdd, qddd, st, zs, p)
    return ca.Function(f"{controller.name}_step_jacobians", [t, q, qdot, qd, qdd, qddd, st, p], res,
                       ["t", "q", "qdot", "q_des", "qdot_des", "qddot_des", "state", "params"],
                       ["tau", "z_next", "Dy", "Dz", "Dr", "Fy", "Fz", "Fr", "Ry", "Rr"])


def _params(controller: Controller, params) -> np.ndarray:
    """The run-time parameters to linearise at: ``controller.p0`` (None) or checked ``params``."""
    if params is None or not controller.has_params:
        return np.asarray(controller.p0, float)
    return controller.check_params(params)


def linearize_controller(controller: Controller, q, qdot=None, q_des=None, qdot_des=None, qddot_des=None,
                         state=None, *, t: float = 0.0, dynamic: Sequence[int] | None = None, params=None
                         ) -> ControllerLinearization:
    """Linearise a controller step at one point (the symbolic torque as implemented).

    Parameters
    ----------
    controller : Controller
        The controller whose step Function is differentiated.
    q, qdot : array_like, shape (n,)
        Measured joint positions [rad] and velocities [rad/s] (``qdot`` default 0).
    q_des, qdot_des, qddot_des : array_like, shape (n,), optional
        The reference at the point (default: ``q_des = q``, ``qdot_des = qdot``, ``qddot_des = 0``:
        regulation, zero tracking error).
    state : array_like, shape (n_state,), optional
        The controller state; the frozen entries (FNN ``W``, ``delta``, ``rho``) keep these values
        (default ``controller.x0``: the preset's initial values).
    t : float
        Time [s] (only for time-dependent steps).
    dynamic : sequence of int, optional
        Indices of the state entries kept as linear states (default :func:`dynamic_state_indices`).
    params : array_like, shape (n_params,), optional
        The step's run-time parameters (default ``controller.p0``; checked by
        ``Controller.check_params``).

    Returns
    -------
    ControllerLinearization
        The Jacobians ``Dy``, ``Dz``, ``Dr`` of the torque and ``Fy``, ``Fz``, ``Fr`` of the dynamic
        state's update.

    Raises
    ------
    ConfigError
        Not a Controller, wrong shapes or non-finite values of the points, an index in ``dynamic``
        outside ``[0, n_state)``, or parameters outside their ranges.
    """
    check_instance("controller", controller, Controller)
    n = controller.n
    q = check_vector("q", q, n, ConfigError)
    qdot = np.zeros(n) if qdot is None else check_vector("qdot", qdot, n, ConfigError)
    q_des = q if q_des is None else check_vector("q_des", q_des, n, ConfigError)
    qdot_des = qdot if qdot_des is None else check_vector("qdot_des", qdot_des, n, ConfigError)
    qddot_des = np.zeros(n) if qddot_des is None else check_vector("qddot_des", qddot_des, n, ConfigError)
    state = controller.x0 if state is None else check_vector("state", state, controller.n_state, ConfigError)
    idx = dynamic_state_indices(controller) if dynamic is None else tuple(int(i) for i in dynamic)
    f = controller_jacobian_function(controller, idx)
    out = [np.array(v) for v in f(float(t), q, qdot, q_des, qdot_des, qddot_des, state, _params(controller, params))]
    return _controller_lin(controller, idx, np.array(state, float), out, 0)


def _controller_lin(controller: Controller, idx: tuple, state: np.ndarray, out: list, k: int
                    ) -> ControllerLinearization:
    """The ``k``-th point of the (mapped) Jacobian Function's outputs ``out`` as a ControllerLinearization."""
    n, nz, nl = controller.n, len(idx), controller.n_log

    def blk(a, r, c):   # column block k of a mapped output (CasADi returns empty matrices as 0x0)
        return a.reshape(-1)[:0].reshape(r, c) if r * c == 0 else a[:, k * c:(k + 1) * c].reshape(r, c)

    tau, z_next, Dy, Dz, Dr, Fy, Fz, Fr, Ry, Rr = out
    z = state[list(idx)]
    return ControllerLinearization(
        Dy=blk(Dy, n, 2 * n).copy(), Dz=blk(Dz, n, nz).copy(), Dr=blk(Dr, n, 3 * n).copy(),
        Fy=blk(Fy, nz, 2 * n).copy(), Fz=blk(Fz, nz, nz).copy(), Fr=blk(Fr, nz, 3 * n).copy(),
        Ry=blk(Ry, nl, 2 * n).copy(), dynamic=idx, state_names=tuple(controller.state_names[i] for i in idx),
        state=state.copy(), tau=tau[:, k].ravel().copy(),
        rate=((z_next[:, k].ravel() if nz else np.zeros(0)) - z) / controller.Ts, Ts=controller.Ts,
        log_names=tuple(controller.log_names), Rr=blk(Rr, nl, 3 * n).copy())


def newton_step(Dz: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The Newton step ``dz`` of ``Dz dz = r``.

    ``solve`` when ``Dz`` is square and regular, else the minimum-norm least-squares step (a
    singular ``Dz``, e.g. an integrator whose gain is 0 on one joint, leaves the entries without
    effect unchanged).

    Parameters
    ----------
    Dz : numpy.ndarray, shape (m, k)
        The Jacobian of the residual.
    r : numpy.ndarray, shape (m,)
        The right-hand side: the torque residual ``tau* - tau`` [N m] still to remove.

    Returns
    -------
    numpy.ndarray, shape (k,)
        The step.
    """
    if Dz.shape[0] == Dz.shape[1] and np.linalg.matrix_rank(Dz) == Dz.shape[0]:
        return np.linalg.solve(Dz, r)
    return np.linalg.lstsq(Dz, r, rcond=None)[0]


def linearize_controller_along(controller: Controller, t, q, qdot, q_des, qdot_des, qddot_des, state=None, *,
                               tau_star=None, dynamic: Sequence[int] | None = None, tol: float = 1e-10,
                               max_iter: int = 20, params=None) -> tuple:
    """:func:`linearize_controller` at ``K`` points in one mapped call (optionally at the equilibrium state).

    With ``tau_star`` the dynamic state entries are first solved, point by point, for the torque
    ``tau_star[k]`` exactly as :func:`controller_equilibrium` does (Newton steps with ``dtau/dz``),
    all points in one mapped evaluation per step (a point where the controller has dynamic entries but
    none acts on the torque, e.g. an integrator with ``Ki = 0``, keeps ``state``: its Jacobians do not
    depend on it; a controller without dynamic entries must match the torque itself); the rate limit's memory ``tau_prev[i]``
    (:data:`TORQUE_MEMORY_PREFIX`) is set to ``tau_star[k, i]``, its value at an equilibrium.

    Parameters
    ----------
    controller : Controller
        The controller whose step Function is differentiated.
    t : array_like, shape (K,)
        Times [s].
    q, qdot, q_des, qdot_des, qddot_des : array_like, shape (K, n)
        Measured joint positions [rad] and velocities [rad/s], and the reference [rad, rad/s, rad/s^2].
    state : array_like, shape (n_state,), optional
        The controller state (its frozen entries are used at every point; default ``controller.x0``).
    tau_star : array_like, shape (K, n), optional
        Torques to solve the dynamic entries for [N m] (None: keep ``state``).
    dynamic : sequence of int, optional
        Indices of the state entries kept as linear states (default :func:`dynamic_state_indices`).
    tol, max_iter : float, int
        As :func:`controller_equilibrium`.
    params : array_like, shape (n_params,), optional
        The step's run-time parameters (default ``controller.p0``).

    Returns
    -------
    tuple of ControllerLinearization
        One per point.

    Raises
    ------
    ConfigError
        Not a Controller, wrong shapes or non-finite values, an index in ``dynamic`` outside
        ``[0, n_state)``, or an equilibrium torque the state cannot reach (residual reported).
    """
    check_instance("controller", controller, Controller)
    n = controller.n
    t = check_finite("t", t, ConfigError).ravel()
    K = t.size
    arrs = []
    for name, v in (("q", q), ("qdot", qdot), ("q_des", q_des), ("qdot_des", qdot_des), ("qddot_des", qddot_des)):
        a = check_finite(name, v, ConfigError)
        if a.shape != (K, n):
            raise ConfigError(f"{name}: expected shape ({K}, {n}), got shape {a.shape}")
        arrs.append(a.T)
    state = controller.x0 if state is None else check_vector("state", state, controller.n_state, ConfigError)
    idx = dynamic_state_indices(controller) if dynamic is None else tuple(int(i) for i in dynamic)
    f = controller_jacobian_function(controller, idx).map(K)
    P = _params(controller, params)[:, None]
    S = np.tile(np.asarray(state, float)[:, None], (1, K))
    nz = len(idx)
    if tau_star is not None:
        ts = check_finite("tau_star", tau_star, ConfigError)
        if ts.shape != (K, n):
            raise ConfigError(f"tau_star: expected shape ({K}, {n}), got shape {ts.shape}")
        for j, nm in enumerate(controller.state_names):   # the rate limit's memory: tau_prev = tau*
            if nm.startswith(TORQUE_MEMORY_PREFIX):
                S[j] = ts[:, int(nm[len(TORQUE_MEMORY_PREFIX):-1])]
        scale = np.maximum(1.0, np.abs(ts).max(axis=1))
        for _ in range(max_iter):
            out = f(t[None, :], *arrs, S, P)
            r = ts - np.array(out[0]).T
            res = np.abs(r).max(axis=1)
            if np.all(res <= tol * scale):
                break
            if not nz:      # no dynamic state at all (e.g. PD + G): the torque cannot be matched
                continue
            Dz = np.array(out[3]).reshape(n, K, nz).transpose(1, 0, 2)
            inert = ~np.any(Dz != 0, axis=(1, 2))     # dynamic entries none of which acts on the torque (Ki = 0)
            if np.all(inert | (res <= tol * scale)):
                break
            for k in range(K):
                if res[k] > tol * scale[k] and not inert[k]:
                    S[list(idx), k] += newton_step(Dz[k], r[k])
        else:
            k = int(np.argmax(np.where(inert, 0.0, res / scale) if nz else res / scale))
            raise ConfigError(f"tau_star: the controller state cannot reach the equilibrium torque {ts[k].tolist()} "
                              f"at point {k} (residual {res[k]:.3g} N m after {max_iter} Newton steps)")
    out = [np.array(v) for v in f(t[None, :], *arrs, S, P)]
    return tuple(_controller_lin(controller, idx, S[:, k], out, k) for k in range(K))


def controller_equilibrium(controller: Controller, tau_star, q, qdot=None, state=None, *,
                           q_des=None, qdot_des=None, qddot_des=None, t: float = 0.0,
                           dynamic: Sequence[int] | None = None, tol: float = 1e-10, max_iter: int = 20,
                           params=None) -> np.ndarray:
    """The controller state whose torque at ``(q, qdot)`` and the reference is ``tau_star``.

    The reference defaults to zero tracking error, ``(q_des, qdot_des, qddot_des) = (q, qdot, 0)``.
    Solves ``tau(q, qdot, ref, z) = tau_star`` for the dynamic entries ``z``
    (PID: ``Ki z = tau*``; FNN-SMC: ``P sigma = tau* - (the rest of (17))``) by Newton steps with
    ``dtau/dz`` (:func:`newton_step`: minimum-norm least squares when it is not square or singular); the
    frozen entries keep their values.  When there are dynamic entries but none acts on the torque
    (``dtau/dz = 0``, e.g. computed torque or PID with ``Ki = 0``) the state is returned as given: the linearisation does not
    depend on it, and the torque mismatch, if any, is no offset the deviation model can carry.

    Parameters
    ----------
    controller : Controller
        The controller whose step torque is matched.
    tau_star : array_like, shape (n,)
        Target torque [N m] (e.g. :func:`equilibrium_torque`).
    q : array_like, shape (n,)
        Joint positions [rad].
    qdot : array_like, shape (n,), optional
        Joint velocities [rad/s] (default 0).
    state : array_like, shape (n_state,), optional
        Starting state; its frozen entries are kept (default ``controller.x0``).
    q_des, qdot_des, qddot_des : array_like, shape (n,), optional
        The reference [rad, rad/s, rad/s^2] (defaults as above).
    t : float
        Time [s] (only for time-dependent steps).
    dynamic : sequence of int, optional
        Indices of the state entries solved for (default :func:`dynamic_state_indices`).
    tol : float
        Convergence test: ``max |tau_star - tau| <= tol * max(1, max |tau_star|)``.
    max_iter : int
        Largest number of Newton steps.
    params : array_like, shape (n_params,), optional
        The step's run-time parameters (default ``controller.p0``).

    Returns
    -------
    numpy.ndarray, shape (n_state,)
        The full state with the equilibrium ``z``.

    Raises
    ------
    ConfigError
        No solution: the torque does not reach ``tau_star`` through ``z`` (residual reported);
        wrong shapes or non-finite values of the inputs; an index in ``dynamic`` outside
        ``[0, n_state)``.
    """
    n = controller.n
    tau_star = check_vector("tau_star", tau_star, n, ConfigError)
    state = np.array(controller.x0 if state is None else check_vector("state", state, controller.n_state,
                                                                      ConfigError), float)
    idx = dynamic_state_indices(controller) if dynamic is None else tuple(int(i) for i in dynamic)
    q = check_vector("q", q, n, ConfigError)
    qdot = np.zeros(n) if qdot is None else check_vector("qdot", qdot, n, ConfigError)
    q_des = q if q_des is None else check_vector("q_des", q_des, n, ConfigError)
    qdot_des = qdot if qdot_des is None else check_vector("qdot_des", qdot_des, n, ConfigError)
    qddot_des = np.zeros(n) if qddot_des is None else check_vector("qddot_des", qddot_des, n, ConfigError)
    f = controller_jacobian_function(controller, idx)
    pv = _params(controller, params)
    scale = max(1.0, float(np.abs(tau_star).max()))
    res = np.inf
    for _ in range(max_iter):
        out = f(float(t), q, qdot, q_des, qdot_des, qddot_des, state, pv)
        tau, Dz = np.array(out[0]).ravel(), np.array(out[3]).reshape(n, len(idx))
        r = tau_star - tau
        res = float(np.abs(r).max())
        if res <= tol * scale:
            return state
        if not idx:
            dz = np.zeros(0)
        elif not np.any(Dz != 0):     # dynamic entries none of which acts on the torque (e.g. Ki = 0)
            return state
        else:
            dz = newton_step(Dz, r)
        state[list(idx)] += dz
    raise ConfigError(f"tau_star: the controller state cannot reach the equilibrium torque {tau_star.tolist()} "
                      f"(residual {res:.3g} N m after {max_iter} Newton steps)")
