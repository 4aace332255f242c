"""Linear models: the plant (1) and a controller step as ``control.StateSpace``, and the closed loop.

The plant and the controller step are linearised by exact CasADi Jacobians (:mod:`symbolic.control.linear`)
and wrapped as named state-space systems; :class:`LinearLoop` holds both and their interconnection
at one operating point (:func:`linearize_loop`) or at points along a reference
(:func:`linearize_loop_along`).  The analyses of a loop live in the sibling modules.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache

import control
import numpy as np

from symbolic.bounds import MAX_ABS
from symbolic.control import linear
from symbolic import paper_data
from symbolic.control.controller import Controller
from symbolic.control.fnnsmc import friction_at_joints, measured_joints
from symbolic.errors import (ConfigError, ModelError, check_choice, check_finite, check_model, check_positive,
                             check_vector)
from symbolic.errors import has_non_number
from symbolic.model.robot import RobotModel

from fnnsmc_cg import presets
from fnnsmc_cg.robot_formats import resolve_robot
from fnnsmc_cg.scenarios import get_scenario

__all__ = [
    "FRICTION_CHOICES",
    "CONTROLLER_CHOICES",
    "ROBUST_CHOICES",
    "REFERENCE_PERIOD",
    "ALONG_POINTS",
    "parse_at",
    "default_point",
    "plant_model",
    "plant_ss",
    "linear_plant",
    "linear_plant_along",
    "controller_ss",
    "LOOP_CONVENTION",
    "FEEDBACK_SIGN",
    "closed_labels",
    "closed_matrices",
    "zoh",
    "rk4_hold",
    "plant_map",
    "LinearLoop",
    "linearize_loop",
    "linearize_loop_along",
    "default_scenario",
    "robust_slope",
]

#: ``--friction``: ``smooth`` = tanh Coulomb model, ``none`` = no friction.
FRICTION_CHOICES = ("smooth", "none", "viscous")
#: The controller presets this package linearises by name, ``pid, fnnsmc``: a live view of the registry
#: (``presets.LINEARIZED``, the entries registered with ``linearize=True``, so the CLI's help needs no
#: python-control import; their labels: ``presets.CONTROLLERS.label(name)``).  Any built Controller
#: can be passed instead of a name.
CONTROLLER_CHOICES = presets.LINEARIZED
#: ``keep``: the step's Jacobian as implemented; ``drop``: without the robust term tau_s (eq. 20).
ROBUST_CHOICES = ("keep", "drop")
#: One period of the paper's reference ``q_des = 0.5 sin(pi t)`` (Section IV.A) [s].
REFERENCE_PERIOD = 2.0 * math.pi / paper_data.REFERENCE_OMEGA
#: Frozen-time models over one :data:`REFERENCE_PERIOD` by default (:func:`linearize_loop_along`,
#: and the spread of :func:`~fnnsmc_cg.linearize.disturbance.predict_disturbance`).
ALONG_POINTS = 40

_FRICTION_MODEL = {"smooth": "tanh", "none": "none", "viscous": "tanh"}
#: model -> {friction choice: the model with that friction} (:func:`plant_model`).
_SMOOTHED: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def signal_names(prefix: str, n: int) -> list:
    """The signal labels ``["<prefix>[0]", ..., "<prefix>[n-1]"]`` of the python-control systems.

    Parameters
    ----------
    prefix : str
        The signal's name (``"q"``, ``"tau"``, ``"De"``, ...).
    n : int
        The number of joints.

    Returns
    -------
    list of str
        ``n`` labels, indexed from 0 like the arrays.
    """
    return [f"{prefix}[{i}]" for i in range(n)]


def _period_times(points: int) -> np.ndarray:
    """``points`` equally spaced times over one reference period, from 0 [s]."""
    return np.arange(points) * (REFERENCE_PERIOD / points)


# ---------------------------------------------------------------------------------------------
# inputs

def parse_at(text, n: int = 2) -> np.ndarray:
    """Parse ``--at q1,q2,...`` (radians) into an array of ``n`` finite numbers.

    ``None`` gives zeros (the mean configuration of the paper's reference ``0.5 sin(pi t)``).

    Parameters
    ----------
    text : str, array_like or None
        ``"q1,q2,..."`` [rad], or a sequence / array of ``n`` numbers [rad], or None.
    n : int
        Number of joints expected.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The joint positions [rad].

    Raises
    ------
    ConfigError
        Naming ``--at``: not numbers (a bool, a string or None inside a sequence included: ``True``
        is not 1 rad), not finite, or not ``n`` of them.
    """
    if text is None:
        return np.zeros(n)
    if isinstance(text, (bool, np.bool_)) or (not isinstance(text, str) and has_non_number(text)):
        raise ConfigError(f"--at: expected {n} numbers in rad, not bools, strings or None, got {text!r}")
    if isinstance(text, str):
        parts = [p.strip() for p in text.split(",")]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise ConfigError(f"--at: expected {n} comma-separated numbers in rad "
                              f"({','.join(f'q{i + 1}' for i in range(n))}), got {text!r}") from None
    else:
        try:
            vals = [float(v) for v in np.asarray(text, dtype=float).ravel()]
        except (TypeError, ValueError):
            raise ConfigError(f"--at: expected {n} numbers in rad, got {text!r}") from None
    if len(vals) != n:
        raise ConfigError(f"--at: expected {n} comma-separated numbers in rad (one per joint), "
                          f"got {len(vals)} in {text!r}")
    if not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"--at: expected finite numbers, got {text!r}")
    if any(abs(v) > MAX_ABS for v in vals):
        raise ConfigError(f"--at: expected numbers within +-{MAX_ABS:g} rad, got {text!r}")
    return np.array(vals)


def default_point(model: RobotModel) -> tuple:
    """The default operating point: the middle of the joint ranges when the robot has position limits
    for every joint, else zeros (the mean of the paper's reference ``0.5 sin(pi t)``).

    ``q = 0`` can sit at a joint limit of a real arm; the middle of the range cannot.

    Parameters
    ----------
    model : RobotModel
        The arm (its ``limits()``: ``q_min``, ``q_max``).

    Returns
    -------
    tuple
        ``(q, source)``: ``q`` a numpy.ndarray of shape (n,) [rad or m] and ``source`` the text
        ``"middle of the joint ranges"`` or ``"zeros (no joint limits)"``.

    Examples
    --------
    >>> from fnnsmc_cg import presets
    >>> default_point(presets.get_model("paper"))
    (array([0., 0.]), 'zeros (no joint limits)')
    """
    lim = model.limits() if hasattr(model, "limits") else {}
    lo, hi = lim.get("q_min"), lim.get("q_max")
    if lo is None or hi is None:
        return np.zeros(model.n), "zeros (no joint limits)"
    return 0.5 * (np.asarray(lo, float) + np.asarray(hi, float)), "middle of the joint ranges"


def plant_model(friction: str = "smooth", model: RobotModel | None = None) -> RobotModel:
    """The arm to linearise: ``model`` (default the paper arm, Section IV.A) with smooth or no friction.

    Parameters
    ----------
    friction : {"smooth", "none", "viscous"}
        ``smooth``: ``Fc tanh(qdot / width) + Fv qdot`` (slope ``Fc / width + Fv`` at rest); ``none``:
        no friction; ``viscous``: ``Fv qdot`` only, the Coulomb level set to 0 (what the simulated
        ``sign`` model's Jacobian is: its jump has no slope; the controller's Coulomb feed-forward
        is then linearised without a slope too), so the linear plant keeps the viscous damping that
        sets the RK4 stiffness of an arm with light links.
    model : RobotModel, optional
        Default ``presets.get_model("paper")``.

    Returns
    -------
    RobotModel
        A copy of ``model`` with friction model ``"tanh"`` (``smooth``), ``"none"``, or ``"tanh"``
        with zero Coulomb levels (``viscous``).

    Raises
    ------
    ConfigError
        ``friction`` is not one of :data:`FRICTION_CHOICES`.
    ModelError
        ``model`` is not a RobotModel.
    """
    check_choice("friction", friction, FRICTION_CHOICES, ConfigError)
    model = preset_model("paper") if model is None else check_model("model", model)
    memo = _SMOOTHED.setdefault(model, {})
    if friction not in memo:   # one copy per model and choice, so its Jacobian Function is built once
        fr = _FRICTION_MODEL[friction]
        if friction == "viscous":
            fr = replace(model.friction, coulomb=(0.0,) * model.n, model=fr)
        memo[friction] = model.with_friction(fr)
    return memo[friction]


@lru_cache(maxsize=None)
def _paper_names() -> frozenset:
    """The model names of the paper's arms (:data:`presets.PAPER_ROBOTS`), built once."""
    return frozenset(preset_model(r).name for r in presets.PAPER_ROBOTS)


@lru_cache(maxsize=None)
def preset_model(name: str) -> RobotModel:
    """``presets.get_model(name)``, built once (a RobotModel is immutable).

    Parameters
    ----------
    name : str
        A registered robot (:data:`fnnsmc_cg.presets.MODEL_NAMES`).

    Returns
    -------
    RobotModel
        The model of that name, the same object on every call.

    Raises
    ------
    ModelError
        Unknown name.
    """
    return presets.get_model(name)


def linearized_controller(controller) -> Controller:
    """A built controller as given, or the preset of that name (one :data:`CONTROLLER_CHOICES`).

    Parameters
    ----------
    controller : Controller or str
        A built controller, or the name of a linearisable preset.

    Returns
    -------
    Controller
        ``controller`` itself, or the preset built on the paper arm.

    Raises
    ------
    ConfigError
        A name not in :data:`CONTROLLER_CHOICES`.
    """
    if isinstance(controller, Controller):
        return controller
    check_choice("controller", controller, CONTROLLER_CHOICES, ConfigError)
    return presets.get_controller(controller)


# ---------------------------------------------------------------------------------------------
# plant as control.StateSpace

def plant_ss(lin: linear.PlantLinearization, *, outputs: str = "q", disturbance: bool = False,
             name: str = "plant") -> control.StateSpace:
    """Wrap a :class:`~symbolic.control.linear.PlantLinearization` as a named ``control.StateSpace``.

    Parameters
    ----------
    lin : PlantLinearization
        Jacobians ``A`` (2n, 2n), ``B`` and ``E`` (2n, n) of the plant (1) at one point.
    outputs : {"q", "state"}
        ``q``: outputs ``q[i]``; ``state``: ``q[i]`` and ``qdot[i]``.
    disturbance : bool
        Add the inputs ``De[i]`` (after ``tau[i]``).
    name : str
        Name of the system (for ``control.interconnect``).

    Returns
    -------
    control.StateSpace
        Continuous time; states ``q[i], qdot[i]`` [rad], [rad/s]; inputs ``tau[i]`` (and ``De[i]``)
        [N m]; outputs ``q[i]`` [rad] (and ``qdot[i]`` [rad/s]); ``D = 0``.

    Raises
    ------
    ConfigError
        ``outputs`` is not ``"q"`` or ``"state"``.
    """
    check_choice("outputs", outputs, ("q", "state"), ConfigError)
    n = lin.n
    C = np.eye(2 * n) if outputs == "state" else np.hstack([np.eye(n), np.zeros((n, n))])
    B = np.hstack([lin.B, lin.E]) if disturbance else lin.B
    inputs = signal_names("tau", n) + (signal_names("De", n) if disturbance else [])
    outs = signal_names("q", n) + (signal_names("qdot", n) if outputs == "state" else [])
    return control.ss(lin.A, B, C, np.zeros((C.shape[0], B.shape[1])), states=signal_names("q", n) + signal_names("qdot", n),
                      inputs=inputs, outputs=outs, name=name)


def linear_plant(model: RobotModel, q, qdot=None, tau=None, *, outputs: str = "q", disturbance: bool = False
                 ) -> control.StateSpace:
    """The plant (1) linearised by exact Jacobians at ``(q, qdot, tau)`` as a ``control.StateSpace``.

    Default operating point: rest at ``q`` with ``tau = G(q) + F(0)``.  ``model`` must have tanh
    (smooth) or no friction; sign friction raises :class:`~symbolic.errors.ModelError`.

    Parameters
    ----------
    model : RobotModel
        The arm, with ``"tanh"`` or ``"none"`` friction (see :func:`plant_model`).
    q : array_like, shape (n,)
        Joint positions of the operating point [rad].
    qdot : array_like, shape (n,), optional
        Joint velocities [rad/s] (default zeros).
    tau : array_like, shape (n,), optional
        Torque at the point [N m] (default the equilibrium torque at rest; required when moving).
    outputs : {"q", "state"}
        See :func:`plant_ss`.
    disturbance : bool
        Add the inputs ``De[i]``.

    Returns
    -------
    control.StateSpace
        The linearised plant, as :func:`plant_ss` describes it.

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel, sign friction, bad shapes, or a moving point without ``tau``
        (:func:`symbolic.control.linear.linearize_plant`).
    ConfigError
        Bad ``outputs``.
    """
    check_model("model", model)
    return plant_ss(linear.linearize_plant(model, q, qdot, tau), outputs=outputs, disturbance=disturbance)


def linear_plant_along(model: RobotModel, times, scenario="nominal", *, outputs: str = "q",
                       disturbance: bool = False) -> tuple:
    """Frozen-time plant models along a scenario's reference, one ``control.StateSpace`` per time.

    At ``t_k`` the plant is linearised about ``(q_des, qdot_des)(t_k)`` with the inverse-dynamics
    torque of ``qddot_des(t_k)``.

    Parameters
    ----------
    model : RobotModel
        The arm, with ``"tanh"`` or ``"none"`` friction.
    times : array_like, shape (K,)
        Times on the reference [s].
    scenario : Scenario or str
        The scenario whose reference is used (name or TOML path; default ``"nominal"``).
    outputs : {"q", "state"}
        See :func:`plant_ss`.
    disturbance : bool
        Add the inputs ``De[i]``.

    Returns
    -------
    tuple of control.StateSpace
        ``K`` continuous-time plants, named ``plant_t<k>``.

    Raises
    ------
    ConfigError
        Non-finite ``times``, unknown scenario, bad ``outputs``.
    ModelError
        ``model`` is not a RobotModel, sign friction or a joint count that does not match the reference.
    """
    check_model("model", model)
    sc = get_scenario(scenario)
    t = check_finite("times", times, ConfigError).ravel()
    qd, qdd, qddd = sc.reference_numpy(t)
    lins = linear.linearize_plant_along(model, t, qd, qdd, qddd)
    return tuple(plant_ss(lin, outputs=outputs, disturbance=disturbance, name=f"plant_t{k}")
                 for k, lin in enumerate(lins))


def _ctrl_inputs(n: int) -> list:
    return (signal_names("q", n) + signal_names("qdot", n) + signal_names("q_des", n) + signal_names("qdot_des", n)
            + signal_names("qddot_des", n))


def controller_ss(lin: linear.ControllerLinearization, *, Ts: float | None = None, name: str = "ctrl",
                  reference: bool = True) -> control.StateSpace:
    """The linearised controller as a ``control.StateSpace`` (inputs ``q, qdot`` and the reference, outputs ``tau``).

    Parameters
    ----------
    lin : ControllerLinearization
        Jacobians of the controller step (torque (17) as implemented) with respect to
        ``(q, qdot, z)`` and the reference at one point, ``z`` the integrator states.
    Ts : float, optional
        None: continuous time (``zdot = (z_{k+1} - z_k) / Ts``); a number: the sampled controller
        at that sample time (forward Euler), a discrete system with ``dt = Ts``.
    name : str
        Name of the system (for ``control.interconnect``).
    reference : bool
        Include the reference inputs ``q_des[i], qdot_des[i], qddot_des[i]`` (default True).

    Returns
    -------
    control.StateSpace
        States ``lin.state_names`` (the integrators ``z``), inputs ``q[i]`` [rad], ``qdot[i]``
        [rad/s] (then ``q_des[i]`` [rad], ``qdot_des[i]`` [rad/s], ``qddot_des[i]`` [rad/s^2]),
        outputs ``tau[i]`` [N m]; ``dt`` 0 (continuous) or ``Ts`` [s].

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    n = lin.Dy.shape[0]
    if Ts is not None:
        Ts = float(check_positive("Ts", Ts, ConfigError))
    A, B, C, D = _ctrl_matrices(lin, Ts)
    ins = _ctrl_inputs(n)
    if not reference:
        B, D, ins = B[:, :2 * n], D[:, :2 * n], ins[:2 * n]
    return control.ss(A, B, C, D, 0 if Ts is None else Ts, states=list(lin.state_names), inputs=ins,
                      outputs=signal_names("tau", n), name=name)


# ---------------------------------------------------------------------------------------------
# the linear loop

#: How the loops are broken and closed (written into the JSON of ``fnnsmc-cg linearize``).
LOOP_CONVENTION = (
    "plant x = [q; qdot], inputs tau (controller torque) and De (disturbance, entering as tau - De); "
    "controller inputs y = [q; qdot] and the reference r = [q_des; qdot_des; qddot_des], output tau "
    "(tau = Dy y + Dr r + Dz z, as implemented: no sign flip); the loop is closed by u = +tau "
    "(control.feedback(plant, controller, sign=+1) with the plant from tau to y and the controller from y to tau, "
    "LinearLoop.feedback_systems; with De and r: control.interconnect by signal name); the margins break it at one joint's torque input "
    "with L = -(tau_c / u), the negative-feedback convention of control.stability_margins and "
    "control.disk_margins; every signal is a deviation from the operating point")
#: The ``sign`` argument of ``control.feedback(plant, controller, sign)`` that closes the loop as implemented.
FEEDBACK_SIGN = +1
#: The feed-forward term (``Controller.feedforward``) this package smooths like the plant: the nominal
#: friction ``F_R(qdot)`` (eq. 17; CT).
_FF_TERM = "F_R"


def closed_labels(ctrl_lin: linear.ControllerLinearization, n: int) -> tuple:
    """``(states, inputs, outputs)`` signal names of the closed loop.

    Parameters
    ----------
    ctrl_lin : ControllerLinearization
        Its ``state_names`` are the controller's states.
    n : int
        Joints.

    Returns
    -------
    tuple of list of str
        States ``q[i], qdot[i]`` then the controller's (``int_e[i]``, ``sigma[i]``); inputs ``De[i],
        q_des[i], qdot_des[i], qddot_des[i]``; outputs ``e[i]`` (``= q_des - q``), ``tau[i]``, ``q[i]``.
    """
    return (signal_names("q", n) + signal_names("qdot", n) + list(ctrl_lin.state_names),
            signal_names("De", n) + signal_names("q_des", n) + signal_names("qdot_des", n) + signal_names("qddot_des", n),
            signal_names("e", n) + signal_names("tau", n) + signal_names("q", n))


def _ctrl_matrices(cl: linear.ControllerLinearization, Ts: float | None) -> tuple:
    """``(Ak, Bk, Ck, Dk)`` of the controller from ``[y; r]`` to ``tau`` (continuous, or sampled at ``Ts``)."""
    nz = cl.nz
    if Ts is None:
        Ak, Bk = (cl.Fz - np.eye(nz)) / cl.Ts, np.hstack([cl.Fy, cl.Fr]) / cl.Ts
    elif Ts == cl.Ts:
        Ak, Bk = cl.Fz, np.hstack([cl.Fy, cl.Fr])
    else:   # the same forward-Euler rate at another sample time
        Ak, Bk = np.eye(nz) + Ts * (cl.Fz - np.eye(nz)) / cl.Ts, Ts * np.hstack([cl.Fy, cl.Fr]) / cl.Ts
    return Ak, Bk, cl.Dz, np.hstack([cl.Dy, cl.Dr])


#: Coefficients of the degree-13 Pade approximant of exp and its scaling threshold (Higham 2005).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
           10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0,
           1.0)
_THETA13 = 5.371920351148152


def expm(M: np.ndarray) -> np.ndarray:
    """The matrix exponential by scaling and squaring with the degree-13 Pade approximant (Higham 2005).

    The algorithm of ``scipy.linalg.expm`` in plain NumPy: for the small matrices here (a ZOH
    plant, 3n x 3n) SciPy's compiled kernel goes through multi-threaded BLAS calls that cost about
    100 times more on a loaded machine than these few ``@`` products (measured: 7.9 ms against
    0.05 ms for 6 x 6 with 2 OpenBLAS threads).

    Parameters
    ----------
    M : numpy.ndarray, shape (m, m)
        The matrix.

    Returns
    -------
    numpy.ndarray, shape (m, m)
        ``exp(M)`` (agrees with ``scipy.linalg.expm`` to round-off).
    """
    M = np.asarray(M, float)
    norm = float(np.abs(M).sum(axis=0).max()) if M.size else 0.0
    s = max(0, int(math.ceil(math.log2(norm / _THETA13)))) if norm > _THETA13 else 0
    A = M / 2.0 ** s
    b = _PADE13
    eye = np.eye(M.shape[0])
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    R = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        R = R @ R
    return R


def zoh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple:
    """Zero-order-hold discretisation ``(Ad, Bd)`` of ``xdot = A x + B u`` at ``Ts``, exactly.

    ``expm([[A, B], [0, 0]] Ts) = [[Ad, Bd], [0, I]]`` (what ``control.c2d(..., "zoh")`` computes,
    without building a system; :func:`expm`).

    Parameters
    ----------
    A : numpy.ndarray, shape (m, m)
        State matrix of ``xdot = A x + B u`` [1/s].
    B : numpy.ndarray, shape (m, p)
        Input matrix.
    Ts : float
        Sample time [s], > 0.

    Returns
    -------
    tuple of numpy.ndarray
        ``Ad`` (m, m), ``Bd`` (m, p).
    """
    m, p = B.shape
    M = np.zeros((m + p, m + p))
    M[:m, :m], M[:m, m:] = A, B
    E = expm(M * Ts)
    return E[:m, :m], E[:m, m:]


def rk4_hold(A: np.ndarray, B: np.ndarray, Ts: float, n_sub: int) -> tuple:
    """``(Ad, Bd)`` of the plant map the simulator runs: ``n_sub`` RK4 steps of ``xdot = A x + B u`` over ``Ts``, ``u`` held.

    RK4 on a linear system is its degree-4 Taylor polynomial: one step of ``h = Ts / n_sub`` on
    the augmented ``[x; u]' = [[A, B], [0, 0]] [x; u]`` (``u`` held) is
    ``R(h M) = I + h M + (h M)^2 / 2 + (h M)^3 / 6 + (h M)^4 / 24`` with ``M = [[A, B], [0, 0]]``,
    and the sample is ``R(h M)^n_sub = [[Ad, Bd], [0, I]]``.  At an equilibrium this is the
    Jacobian of :func:`symbolic.control.closed_loop.rk4_hold` (every RK4 stage is evaluated at
    the point, so the stages' Jacobians are the polynomial's).  Inside RK4's stability region it
    differs from :func:`zoh` by about ``n_sub (h |lambda|)^5 / 120``; outside, a plant mode maps
    to ``|z| > 1`` (the simulation diverges while the exact discretisation does not).

    Parameters
    ----------
    A : numpy.ndarray, shape (m, m)
        State matrix of ``xdot = A x + B u`` [1/s].
    B : numpy.ndarray, shape (m, p)
        Input matrix.
    Ts : float
        Sample time [s], > 0.
    n_sub : int
        RK4 sub-steps per sample, >= 1.

    Returns
    -------
    tuple of numpy.ndarray
        ``Ad`` (m, m), ``Bd`` (m, p).
    """
    m, p = B.shape
    Z = np.zeros((m + p, m + p))
    Z[:m, :m], Z[:m, m:] = A, B
    Z *= Ts / n_sub
    Z2 = Z @ Z
    R = np.eye(m + p) + Z + Z2 / 2.0 + (Z2 @ Z) / 6.0 + (Z2 @ Z2) / 24.0
    E = np.linalg.matrix_power(R, int(n_sub))
    return E[:m, :m], E[:m, m:]


def plant_map(A: np.ndarray, B: np.ndarray, Ts: float, n_sub: int | None = None) -> tuple:
    """The sampled plant ``(Ad, Bd)``: the exact ZOH (:func:`zoh`, ``n_sub`` None) or the simulator's RK4 map (:func:`rk4_hold`).

    Parameters
    ----------
    A : numpy.ndarray, shape (m, m)
        State matrix of ``xdot = A x + B u`` [1/s].
    B : numpy.ndarray, shape (m, p)
        Input matrix.
    Ts : float
        Sample time [s], > 0.
    n_sub : int, optional
        None: exact zero-order hold; an integer: ``n_sub`` RK4 sub-steps per sample.

    Returns
    -------
    tuple of numpy.ndarray
        ``Ad`` (m, m), ``Bd`` (m, p).
    """
    return zoh(A, B, Ts) if n_sub is None else rk4_hold(A, B, Ts, n_sub)


def closed_matrices(plant_lin: linear.PlantLinearization, ctrl_lin: linear.ControllerLinearization,
                    Ts: float | None = None, n_sub: int | None = None) -> tuple:
    """``(A, B, C, D)`` of the closed loop, continuous or sampled (ZOH plant, controller as implemented).

    States ``[x; z]``, inputs ``[De; r]``, outputs ``[e; tau; q]`` (:func:`closed_labels`)::

        continuous:  [x; z]' = [[A + B Dy, B Dz], [Fy/Ts, (Fz - I)/Ts]] [x; z] + [[E, B Dr], [0, Fr/Ts]] [De; r]
        sampled:     [x; z]+ = [[Ad + Bd Dy, Bd Dz], [Fy, Fz]] [x; z] + [[Ed, Bd Dr], [0, Fr]] [De; r]

    with ``(Ad, [Bd, Ed])`` the ZOH plant (``De`` held over the sample; with ``n_sub`` the
    simulator's RK4 map, :func:`rk4_hold`) and, for ``Ts`` other than the controller's, its
    forward-Euler rate redone at ``Ts``.

    Parameters
    ----------
    plant_lin : PlantLinearization
        The plant's Jacobians.
    ctrl_lin : ControllerLinearization
        The controller step's Jacobians.
    Ts : float, optional
        None: continuous time; a number: the sampled loop [s].
    n_sub : int, optional
        None: the exact ZOH plant; an integer: ``n_sub`` RK4 sub-steps per sample (:func:`plant_map`).

    Returns
    -------
    tuple of numpy.ndarray
        ``A`` (2n + nz, 2n + nz), ``B`` (2n + nz, 4n), ``C`` (3n, 2n + nz), ``D`` (3n, 4n).
    """
    n = plant_lin.n
    Ap, Bp, Ep = plant_lin.A, plant_lin.B, plant_lin.E
    if Ts is not None:
        Ap, BE = plant_map(Ap, np.hstack([Bp, Ep]), Ts, n_sub)
        Bp, Ep = BE[:, :n], BE[:, n:]
    Ak, Bk, Ck, Dk = _ctrl_matrices(ctrl_lin, Ts)
    nz, m = Ak.shape[0], 2 * n
    Dy, Dr = Dk[:, :m], Dk[:, m:]
    A = np.empty((m + nz, m + nz))
    A[:m, :m] = Ap + Bp @ Dy
    A[:m, m:] = Bp @ Ck
    A[m:, :m] = Bk[:, :m]
    A[m:, m:] = Ak
    B = np.zeros((m + nz, 4 * n))
    B[:m, :n] = Ep
    B[:m, n:] = Bp @ Dr
    B[m:, n:] = Bk[:, m:]
    C = np.zeros((3 * n, m + nz))
    i = np.arange(n)
    C[i, i] = -1.0                      # e = q_des - q
    C[n:2 * n, :m] = Dy
    C[n:2 * n, m:] = Ck
    C[2 * n + i, i] = 1.0               # q
    D = np.zeros((3 * n, 4 * n))
    D[i, n + i] = 1.0                   # e = q_des - q
    D[n:2 * n, n:] = Dr                 # tau feeds through the reference
    return A, B, C, D


@dataclass(frozen=True, eq=False, repr=False)
class LinearLoop:
    """A closed loop (plant + controller) linearised at one operating point.

    The ``control.StateSpace`` objects (:attr:`plant`, :attr:`ctrl`, :attr:`closed`) are built on
    first use; :meth:`matrices` gives the plain arrays.

    Attributes
    ----------
    controller : str
        The controller's name; ``kind`` its kind (``pid``, ``fnnsmc``).
    n : int
        Joints.
    Ts : float
        The controller's sample time [s].
    operating_point : numpy.ndarray, shape (n,)
        ``q*`` [rad] (``qdot* = 0`` for an equilibrium; see ``plant_lin`` for the full point).
    friction : str
        ``"smooth"`` (tanh) or ``"none"``: the plant's friction and, the same way, the controller's
        nominal feed-forward ``F_R`` (see :attr:`ff_friction_slope`).
    plant_lin, ctrl_lin : PlantLinearization, ControllerLinearization
        The Jacobians (``ctrl_lin`` with the ``F_R`` slope and, for ``robust="drop"``, without ``tau_s``).
    frozen : str
        How the FNN parameters were frozen (``"initial"`` preset values, ``"given"`` state).
    robust : str
        ``"keep"`` or ``"drop"`` (see the package docstring).
    t : float or None
        Time on the reference for a trajectory point, None for an equilibrium.
    notes : tuple of str
    ff_friction_slope : numpy.ndarray or None, shape (n,)
        ``dF_R/dqdot`` of the controller's Coulomb feed-forward in the model [N m s/rad]: smoothed
        exactly like the plant's friction (``Fc_R / width`` at rest for ``smooth``, 0 for ``none``);
        0 for a joint whose ``F_R`` is on the reference velocity (``params["friction_at"]``); None when
        the controller has no ``F_R`` (PID).
    controller_obj : Controller
        The linearised controller.
    model : RobotModel
        The plant as linearised (friction ``"tanh"`` or ``"none"``).
    nominal : RobotModel or None
        The controller's nominal model (its ``F_R``), None without ``F_R``.
    params : numpy.ndarray or None
        The step's run-time parameters the loop was linearised with (None: ``controller.p0``).
    point_source : str
        Where ``operating_point`` comes from: ``"given"``, or the default of :func:`default_point`
        (``"middle of the joint ranges"`` / ``"zeros (no joint limits)"``).
    n_sub : int or None
        How every sampled model discretises the plant: None (default) the exact zero-order hold of
        the continuous plant (:func:`zoh`); an integer the map the simulator runs, ``n_sub`` RK4
        sub-steps per sample (:func:`rk4_hold`; :meth:`with_n_sub`).
    """

    controller: str
    kind: str
    n: int
    Ts: float
    operating_point: np.ndarray
    friction: str
    plant_lin: linear.PlantLinearization
    ctrl_lin: linear.ControllerLinearization
    frozen: str = "initial"
    robust: str = "keep"
    t: float | None = None
    notes: tuple = field(default_factory=tuple)
    ff_friction_slope: np.ndarray | None = None
    controller_obj: Controller | None = None
    model: RobotModel | None = None
    nominal: RobotModel | None = None
    params: np.ndarray | None = None
    point_source: str = "given"
    n_sub: int | None = None

    def __post_init__(self):
        if self.n_sub is not None and (isinstance(self.n_sub, bool) or not isinstance(self.n_sub, (int, np.integer))
                                       or self.n_sub < 1):
            raise ConfigError(f"n_sub: expected None (exact ZOH) or an integer >= 1, got {self.n_sub!r}")
        if self.n_sub is not None:
            object.__setattr__(self, "n_sub", int(self.n_sub))

    def with_n_sub(self, n_sub: int | None) -> "LinearLoop":
        """The same loop with its sampled models on the simulator's RK4 map (or the exact ZOH).

        Parameters
        ----------
        n_sub : int or None
            RK4 sub-steps per sample (>= 1), or None for the exact zero-order hold.

        Returns
        -------
        LinearLoop
            A new loop (nothing recomputed until asked).

        Raises
        ------
        ConfigError
            ``n_sub`` not None nor an integer >= 1.

        Examples
        --------
        Inside RK4's stability region the two discretisations agree closely (the spectral radius
        of the sampled loop to 1e-8):

        >>> import numpy as np
        >>> from fnnsmc_cg.linearize import linearize_loop
        >>> loop = linearize_loop("pid")
        >>> rho = lambda lp: np.max(np.abs(np.linalg.eigvals(lp.matrices(lp.Ts)[0])))
        >>> bool(abs(rho(loop.with_n_sub(1)) - rho(loop)) < 1e-8)
        True
        """
        return replace(self, n_sub=n_sub)

    def plant_sampled_matrices(self, Ts: float) -> tuple:
        """``(Ad, Bd, Ed)`` of the sampled plant at ``Ts`` (torque and ``De`` inputs held): :func:`plant_map` with :attr:`n_sub`.

        Parameters
        ----------
        Ts : float
            Sample time [s], > 0.

        Returns
        -------
        tuple of numpy.ndarray
            ``Ad`` (2n, 2n), ``Bd`` (2n, n), ``Ed`` (2n, n).
        """
        n = self.n
        Ad, BE = plant_map(self.plant_lin.A, np.hstack([self.plant_lin.B, self.plant_lin.E]), Ts, self.n_sub)
        return Ad, BE[:, :n], BE[:, n:]

    def discretisation(self) -> str:
        """How the sampled models discretise the plant, as text.

        Returns
        -------
        str
            ``"exact ZOH"`` or ``"RK4, n_sub = N (the simulator's map)"``.
        """
        return "exact ZOH" if self.n_sub is None else f"RK4, n_sub = {self.n_sub} (the simulator's map)"

    def __repr__(self) -> str:
        q = ", ".join(f"{v:.4g}" for v in self.operating_point)
        at = f"q*=[{q}]" + ("" if self.t is None else f", t={self.t:g}")
        return (f"LinearLoop({self.controller!r}, kind={self.kind!r}, n={self.n}, {at}, friction={self.friction!r}, "
                f"robust={self.robust!r}, states={2 * self.n + self.ctrl_lin.nz}, Ts={self.Ts:g})")

    def _cache(self) -> dict:
        return self.__dict__.setdefault("_memo", {})

    def matrices(self, Ts: float | None = None) -> tuple:
        """``(A, B, C, D)`` of the closed loop (:func:`closed_matrices`), cached per ``Ts``.

        Parameters
        ----------
        Ts : float, optional
            None: continuous time; a number: the sampled loop at that sample time [s].

        Returns
        -------
        tuple of numpy.ndarray
            Read-only arrays; labels: :meth:`labels`.
        """
        c = self._cache()
        key = ("closed", None if Ts is None else float(Ts))
        if key not in c:
            mats = closed_matrices(self.plant_lin, self.ctrl_lin, Ts, self.n_sub)
            for m in mats:
                m.setflags(write=False)
            c[key] = mats
        return c[key]

    def labels(self) -> tuple:
        """``(states, inputs, outputs)`` of the closed loop (:func:`closed_labels`).

        Returns
        -------
        tuple of list of str
            The state labels (plant ``q[i], qdot[i]`` then the controller's states), the input labels
            ``De[i], q_des[i], qdot_des[i], qddot_des[i]`` and the output labels ``e[i], tau[i], q[i]``.
        """
        return closed_labels(self.ctrl_lin, self.n)

    def system(self, Ts: float | None = None, name: str | None = None) -> control.StateSpace:
        """The closed loop as a named ``control.StateSpace`` (continuous, or sampled at ``Ts``).

        Parameters
        ----------
        Ts : float, optional
            None: continuous; a number: the sampled loop (ZOH plant, controller as implemented) [s].
        name : str, optional
            Default ``"closed"`` / ``"closed_d"``.

        Returns
        -------
        control.StateSpace
            Inputs ``De[i], q_des[i], qdot_des[i], qddot_des[i]``, outputs ``e[i], tau[i], q[i]``
            (:func:`closed_labels`); ``dt`` 0 or ``Ts``.
        """
        st, ins, outs = self.labels()
        A, B, C, D = self.matrices(Ts)
        return control.ss(A, B, C, D, 0 if Ts is None else Ts, states=st, inputs=ins, outputs=outs,
                          name=name or ("closed" if Ts is None else "closed_d"))

    @cached_property
    def plant(self) -> control.StateSpace:
        """The plant: inputs ``tau[i], De[i]``, outputs ``q[i], qdot[i]`` (continuous).

        Returns
        -------
        control.StateSpace
            The plant (1) linearised at the loop's point: states and outputs ``q[i], qdot[i]``
            [rad, rad/s], inputs ``tau[i], De[i]`` [N m]; ``dt = 0``.
        """
        return plant_ss(self.plant_lin, outputs="state", disturbance=True)

    @cached_property
    def ctrl(self) -> control.StateSpace:
        """The continuous-time equivalent of the controller: inputs ``q, qdot, q_des, qdot_des, qddot_des``,
        outputs ``tau``; ``dt = 0`` (the controller as implemented is :attr:`ctrl_sampled`).

        Returns
        -------
        control.StateSpace
            The controller linearised at the loop's point, continuous time: inputs ``q[i], qdot[i],
            q_des[i], qdot_des[i], qddot_des[i]``, outputs ``tau[i]`` [N m].

        Examples
        --------
        >>> import control
        >>> from fnnsmc_cg.linearize import linearize_loop
        >>> loop = linearize_loop("pid")
        >>> loop.ctrl.dt, loop.ctrl_sampled.dt, loop.plant_sampled.dt
        (0, 0.001, 0.001)
        >>> loop.ctrl.output_labels
        ['tau[0]', 'tau[1]']
        """
        return controller_ss(self.ctrl_lin)

    @cached_property
    def ctrl_sampled(self) -> control.StateSpace:
        """The controller as implemented: the discrete system with ``dt = Ts`` (forward-Euler integrators).

        Returns
        -------
        control.StateSpace
            Inputs and outputs as :attr:`ctrl`, ``dt`` = :attr:`Ts` [s].
        """
        return controller_ss(self.ctrl_lin, Ts=self.Ts, name="ctrl_d")

    @cached_property
    def plant_sampled(self) -> control.StateSpace:
        """The plant with a zero-order hold at :attr:`Ts` (``control.c2d(loop.plant, Ts)``, exact ZOH).

        Returns
        -------
        control.StateSpace
            Inputs ``tau[i], De[i]``, outputs ``q[i], qdot[i]``, ``dt`` = :attr:`Ts` [s].
        """
        if self.n_sub is None:
            return control.c2d(self.plant, self.Ts, method="zoh", name="plant_d", copy_names=True)
        Ad, Bd, Ed = self.plant_sampled_matrices(self.Ts)
        P = self.plant
        return control.ss(Ad, np.hstack([Bd, Ed]), P.C, P.D, self.Ts, states=P.state_labels, inputs=P.input_labels,
                          outputs=P.output_labels, name="plant_d")

    def feedback_systems(self, Ts: float | None = None) -> tuple:
        """``(plant, controller)`` for ``control.feedback(plant, controller, sign=FEEDBACK_SIGN)``.

        ``control.feedback(sys1, sys2)`` needs the outputs of one to be the inputs of the other, so
        the disturbance and reference inputs (the signals :attr:`plant` and :attr:`ctrl` have besides)
        are left out: the plant from ``tau[i]`` to ``q[i], qdot[i]`` and the controller from
        ``q[i], qdot[i]`` to ``tau[i]``.  The closed loop's input is a torque added to the
        controller's (``-De``).  With ``Ts`` both are sampled (ZOH plant, controller as implemented).

        Parameters
        ----------
        Ts : float, optional
            None: continuous; a number: sampled at that sample time [s].

        Returns
        -------
        tuple of control.StateSpace
            The plant and the controller, ``dt`` 0 or ``Ts``.

        Raises
        ------
        ConfigError
            ``Ts`` is not a number > 0.

        Examples
        --------
        The loop as implemented is closed with positive feedback (the controller outputs the
        torque it applies), in continuous time and sampled; its poles are the closed loop's:

        >>> import control, numpy as np
        >>> from fnnsmc_cg.linearize import FEEDBACK_SIGN, linearize_loop
        >>> loop = linearize_loop("pid")
        >>> P, K = loop.feedback_systems()
        >>> cl = control.feedback(P, K, sign=FEEDBACK_SIGN)
        >>> bool(np.allclose(np.sort_complex(cl.poles()), np.sort_complex(loop.closed.poles()), rtol=1e-9))
        True
        >>> Pd, Kd = loop.feedback_systems(loop.Ts)
        >>> cld = control.feedback(Pd, Kd, sign=FEEDBACK_SIGN)
        >>> cld.dt, bool(np.allclose(np.sort_complex(cld.poles()), np.sort_complex(loop.system(loop.Ts).poles())))
        (0.001, True)

        With the disturbance and reference inputs, ``control.interconnect`` joins :attr:`plant` and
        :attr:`ctrl` by signal name (name the inputs and outputs, or python-control 0.10 numbers them):

        >>> sig = lambda p: [f"{p}[{i}]" for i in range(loop.n)]
        >>> ins, outs = sig("De") + sig("q_des") + sig("qdot_des") + sig("qddot_des"), sig("q") + sig("tau")
        >>> sys = control.interconnect([loop.plant, loop.ctrl], inplist=ins, outlist=outs, inputs=ins, outputs=outs)
        >>> sys.input_labels[:3], sys.output_labels[-1]
        (['De[0]', 'De[1]', 'q_des[0]'], 'tau[1]')
        >>> bool(np.allclose(np.sort_complex(sys.poles()), np.sort_complex(loop.closed.poles()), rtol=1e-9))
        True
        """
        if Ts is not None:
            Ts = float(check_positive("Ts", Ts, ConfigError))
        n = self.n
        lin = self.plant_lin
        P = control.ss(lin.A, lin.B, np.eye(2 * n), np.zeros((2 * n, n)), states=signal_names("q", n) + signal_names("qdot", n),
                       inputs=signal_names("tau", n), outputs=signal_names("q", n) + signal_names("qdot", n), name="plant_u")
        if Ts is not None and self.n_sub is None:
            P = control.c2d(P, Ts, method="zoh", name="plant_u_d", copy_names=True)
        elif Ts is not None:
            Ad, Bd, _ = self.plant_sampled_matrices(Ts)
            P = control.ss(Ad, Bd, P.C, P.D, Ts, states=P.state_labels, inputs=P.input_labels,
                           outputs=P.output_labels, name="plant_u_d")
        return P, controller_ss(self.ctrl_lin, Ts=Ts, reference=False, name="ctrl_y" if Ts is None else "ctrl_y_d")

    @cached_property
    def closed(self) -> control.StateSpace:
        """The continuous-time closed loop (:meth:`system`).

        Returns
        -------
        control.StateSpace
            Inputs ``De[i], q_des[i], qdot_des[i], qddot_des[i]``, outputs ``e[i], tau[i], q[i]``.

        Examples
        --------
        Step responses by signal name in python-control 0.10.x: select the subsystem by name
        (``step_response(sys, input="q_des[0]")`` raises ``NotImplementedError`` in 0.10.2), or pass
        the indices of the names:

        >>> import control, numpy as np
        >>> from fnnsmc_cg.linearize import linearize_loop
        >>> loop = linearize_loop("pid")
        >>> sub = loop.closed["q[0]", "q_des[0]"]
        >>> sub.input_labels, sub.output_labels
        (['q_des[0]'], ['q[0]'])
        >>> T = np.linspace(0.0, 0.1, 11)
        >>> r1 = control.step_response(sub, T)
        >>> r2 = control.step_response(loop.closed, T, input=loop.closed.input_index["q_des[0]"],
        ...                            output=loop.closed.output_index["q[0]"])
        >>> bool(np.allclose(r1.outputs, r2.outputs))
        True

        The sampled loop (ZOH plant, controller as implemented) is :meth:`system` with ``Ts``:

        >>> rd = control.step_response(loop.system(loop.Ts)["q[0]", "q_des[0]"], T)
        >>> rd.outputs.shape
        (11,)
        """
        return self.system(None)

    def to_dict(self, Ts: float | None = None) -> dict:
        """The closed loop's matrices with their signal labels and the loop convention (JSON-ready).

        Parameters
        ----------
        Ts : float, optional
            None: continuous; a number: the sampled loop [s].

        Returns
        -------
        dict
            ``A``, ``B``, ``C``, ``D`` (lists of rows), ``states``, ``inputs``, ``outputs``, ``dt``
            (0 continuous), ``convention`` (:data:`LOOP_CONVENTION`), ``feedback_sign``
            (:data:`FEEDBACK_SIGN`) and the plant's and controller's own matrices with their labels.
        """
        st, ins, outs = self.labels()
        A, B, C, D = self.matrices(Ts)
        n = self.n
        Ap, Bp, Ep = self.plant_lin.A, self.plant_lin.B, self.plant_lin.E
        if Ts is not None:
            Ap, Bp, Ep = self.plant_sampled_matrices(Ts)
        Ak, Bk, Ck, Dk = _ctrl_matrices(self.ctrl_lin, Ts)
        lst = lambda M: np.asarray(M, float).tolist()  # noqa: E731
        extra = {} if self.n_sub is None or Ts is None else {"plant_discretisation": self.discretisation()}
        return extra | {
            "dt": 0.0 if Ts is None else float(Ts), "states": st, "inputs": ins, "outputs": outs,
            "A": lst(A), "B": lst(B), "C": lst(C), "D": lst(D),
            "convention": LOOP_CONVENTION, "feedback_sign": FEEDBACK_SIGN,
            "plant": {"states": signal_names("q", n) + signal_names("qdot", n), "inputs": signal_names("tau", n) + signal_names("De", n),
                      "outputs": signal_names("q", n) + signal_names("qdot", n), "A": lst(Ap), "B": lst(np.hstack([Bp, Ep])),
                      "C": lst(np.eye(2 * n)), "D": lst(np.zeros((2 * n, 2 * n)))},
            "controller": {"states": list(self.ctrl_lin.state_names), "inputs": _ctrl_inputs(n),
                           "outputs": signal_names("tau", n), "A": lst(Ak), "B": lst(Bk), "C": lst(Ck), "D": lst(Dk)},
        }


def robust_names(n: int) -> list:
    """The log labels of the robust term ``tau_s`` of eq. (20): ``["tau_s[0]", ...]``.

    Parameters
    ----------
    n : int
        The number of joints.

    Returns
    -------
    list of str
        ``n`` labels ``tau_s[i]``, as the controllers name them in their log.
    """
    return [f"tau_s[{i}]" for i in range(n)]


def has_robust_log(ctrl_obj: Controller) -> bool:
    """Whether the controller logs its robust term ``tau_s`` per joint (FNN-SMC and SMC do).

    Parameters
    ----------
    ctrl_obj : Controller
        A built controller (its ``log_names`` are read).

    Returns
    -------
    bool
        True when every ``tau_s[i]`` of :func:`robust_names` is in the log (``--robust drop`` applies).
    """
    return all(nm in ctrl_obj.log_names for nm in robust_names(ctrl_obj.n))


def _drop_robust(cl: linear.ControllerLinearization) -> linear.ControllerLinearization:
    names = robust_names(cl.Dy.shape[0])
    if not all(nm in cl.log_names for nm in names):
        raise ConfigError("robust: 'drop' needs the robust term tau_s[i] in the controller's log, "
                          f"got log entries {', '.join(cl.log_names)}")
    rows = [cl.log_names.index(nm) for nm in names]
    Dr = cl.Dr if cl.Rr is None else cl.Dr - cl.Rr[rows, :]
    return replace(cl, Dy=cl.Dy - cl.Ry[rows, :], Dr=Dr)


def _closed(plant: control.StateSpace, ctrl: control.StateSpace, n: int, name: str = "closed"
            ) -> control.StateSpace:
    """The interconnection ``De -> (e, tau)`` of a plant and a controller with ``q, qdot`` inputs only
    (same time domain), by ``control.interconnect``: kept for systems built by hand."""
    dt = plant.dt
    err = control.ss(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((n, 0)), -np.eye(n), dt,
                     inputs=signal_names("q", n), outputs=signal_names("e", n), name="err")
    sys = control.interconnect([plant, ctrl, err], inplist=signal_names("De", n), outlist=signal_names("e", n) + signal_names("tau", n),
                               inputs=signal_names("De", n), outputs=signal_names("e", n) + signal_names("tau", n), name=name,
                               check_unused=False)
    return control.ss(sys)


def _nominal_model(ctrl_obj: Controller, model: RobotModel, nominal) -> RobotModel | None:
    """The controller's nominal model (the one its ``F_R`` comes from), None without ``F_R``."""
    if nominal is not None:
        return check_model("nominal", nominal)
    if _FF_TERM not in getattr(ctrl_obj, "feedforward", ()):
        return None
    if isinstance(getattr(ctrl_obj, "nominal", None), RobotModel):
        return ctrl_obj.nominal                     # what the builder built F_R from
    name = (ctrl_obj.params or {}).get("model")
    if not isinstance(name, str):
        return None
    if name == model.name:
        return model
    for r in presets.PAPER_ROBOTS:
        m = preset_model(r)
        if m.name == name:
            return m
    try:
        return resolve_robot(name)
    except (ConfigError, ValueError):
        raise ConfigError(f"nominal: the controller's nominal model {name!r} (its F_R) is not a known robot; pass "
                          "nominal=<the RobotModel it was built with>") from None


def _dphi(model: str, width: float, v: np.ndarray) -> np.ndarray:
    """``d phi / d qdot`` of a friction shape at ``v``: sign 0 (as CasADi differentiates it), tanh, none 0."""
    if model == "tanh":
        return 1.0 / (width * np.cosh(v / width) ** 2)
    return np.zeros_like(v)


def _ff_correction(nom: RobotModel | None, plant: RobotModel, qdot: np.ndarray, friction_at="measured"):
    """``(slope in the model, correction to the controller's Dy)`` of ``F_R`` at ``qdot`` [N m s/rad].

    Joints whose ``F_R`` is on the reference velocity (the controller's ``friction_at``) have neither:
    their feed-forward does not depend on the measured velocity."""
    if nom is None:
        return None, None
    fr = nom.friction
    if fr.model == "none":
        return np.zeros(plant.n), np.zeros(plant.n)
    fc = np.asarray(fr.coulomb, float)
    # smoothed like the plant; a plant without Coulomb friction (choice "viscous"): no slope, as sign
    want = fc * _dphi(plant.friction.model, plant.friction.width, qdot) if np.any(plant.friction.coulomb) else 0.0 * fc
    have = fc * _dphi(fr.model, fr.width, qdot)                            # what CasADi differentiated
    measured = measured_joints(friction_at, plant.n)
    return np.where(measured, want + np.asarray(fr.viscous, float), 0.0), np.where(measured, want - have, 0.0)


def _with_ff(cl: linear.ControllerLinearization, corr) -> linear.ControllerLinearization:
    if corr is None or not np.any(corr):
        return cl
    n = cl.Dy.shape[0]
    Dy = cl.Dy.copy()
    Dy[:, n:] += np.diag(corr)      # + F_R(qdot) in the torque (17)
    return replace(cl, Dy=Dy)


def _loop(ctrl_obj: Controller, m: RobotModel, pl: linear.PlantLinearization, cl: linear.ControllerLinearization,
          friction: str, frozen: str, robust: str, t, nom, params=None) -> LinearLoop:
    at = (ctrl_obj.params or {}).get("friction_at", "measured")
    slope, corr = _ff_correction(nom, m, pl.qdot, at)
    cl = _with_ff(cl, corr)
    if robust == "drop":
        cl = _drop_robust(cl)
    notes = []
    if pl.friction == "tanh":
        notes.append(f"smooth friction Fc tanh(qdot/{pl.friction_width:g}): slope at the point "
                     + ", ".join(f"{v:.4g}" for v in pl.friction_slope) + " N m s/rad")
    if slope is not None:
        ref = [i for i, f in enumerate(friction_at_joints(at, m.n)) if f == "reference"]
        if ref:
            notes.append("controller feed-forward F_R on the reference velocity (joints "
                         + ", ".join(str(i + 1) for i in ref) + "): no slope on the measured velocity")
        if len(ref) < m.n:
            notes.append("controller feed-forward F_R smoothed like the plant: slope "
                         + ", ".join(f"{v:.4g}" for v in slope) + " N m s/rad")
    return LinearLoop(controller=ctrl_obj.name, kind=ctrl_obj.kind, n=m.n, Ts=ctrl_obj.Ts, operating_point=pl.q.copy(),
                      friction=friction, plant_lin=pl, ctrl_lin=cl, frozen=frozen, robust=robust, t=t,
                      notes=tuple(notes), ff_friction_slope=slope, controller_obj=ctrl_obj, model=m, nominal=nom,
                      params=None if params is None else np.asarray(params, float).copy())


def _checked_inputs(controller, friction: str, robust: str, model, state):
    """The common checks of :func:`linearize_loop` and :func:`linearize_loop_along`."""
    ctrl_obj = linearized_controller(controller)
    check_choice("friction", friction, FRICTION_CHOICES, ConfigError)
    check_choice("robust", robust, ROBUST_CHOICES, ConfigError)
    m = plant_model(friction, model)
    if m.n != ctrl_obj.n:
        raise ConfigError(f"model: expected {ctrl_obj.n} joints like the controller, got {m.n}")
    if state is not None:
        state = check_vector("state", state, ctrl_obj.n_state, ConfigError)
    return ctrl_obj, m, state


def linearize_loop(controller="pid", at=None, friction: str = "smooth", *, model: RobotModel | None = None,
                   state=None, robust: str = "keep", nominal: RobotModel | None = None, params=None) -> LinearLoop:
    """Linearise the closed loop at rest at ``q* = at`` (regulation: ``q_des = q*``).

    Parameters
    ----------
    controller : str or Controller
        A name of :data:`~fnnsmc_cg.linearize.models.CONTROLLER_CHOICES` (the registry's
        ``linearize=True`` entries: ``pid``, ``fnnsmc``; ``presets.get_controller``) or a built
        controller of any kind (any arm: ``presets.controller_for(name, robot)``).
    at : array_like or str, shape (n,), optional
        ``q*`` [rad] (default :func:`default_point`: the middle of the joint ranges when the robot has
        limits, else zeros, the mean of ``0.5 sin(pi t)``); a string is parsed as ``--at``.
    friction : {"smooth", "none"}
        Plant friction in the linearisation, and the controller's ``F_R`` smoothed the same way
        (see the package docstring).
    model : RobotModel, optional
        The plant (default: the paper arm).
    state : array_like, shape (n_state,), optional
        Controller state whose frozen entries (FNN ``W, delta, rho``) are used (default: the
        preset's ``x0``); the integrator entries are replaced by their equilibrium values
        (``tau(q*, z*) = G(q*) + F(0)``).
    robust : {"keep", "drop"}
        See the package docstring.
    nominal : RobotModel, optional
        The controller's nominal model (where its ``F_R`` comes from); default found from
        ``controller.params["model"]`` (the paper arm for the paper's presets, the arm itself for
        ``controller_for``).
    params : array_like, shape (n_params,), optional
        The step's run-time parameters (gains, limits; default ``controller.p0``, e.g.
        ``controller.param_vector({"Kp": 80})``); the Jacobians are with respect to the signals.

    Returns
    -------
    LinearLoop
        Plant, controller and continuous-time closed loop (inputs ``De, q_des, qdot_des,
        qddot_des``; outputs ``e, tau, q``) at ``q*``, ``t`` None.

    Raises
    ------
    ConfigError
        Unknown controller / friction / robust choice, bad ``at``, a model whose joint count differs
        from the controller's, a ``state`` of the wrong length, an unknown nominal model.
    ModelError
        ``model`` or ``nominal`` is not a RobotModel.
    """
    ctrl_obj, m, state = _checked_inputs(controller, friction, robust, model, state)
    q, source = (parse_at(at, m.n), "given") if at is not None else default_point(m)
    nom = _nominal_model(ctrl_obj, model if model is not None else preset_model("paper"), nominal)
    pl = linear.linearize_plant(m, q)
    zeros = np.zeros(m.n)
    cl, = linear.linearize_controller_along(ctrl_obj, np.zeros(1), q[None], zeros[None], q[None], zeros[None],
                                            zeros[None], state, tau_star=pl.tau[None], params=params)
    return replace(_loop(ctrl_obj, m, pl, cl, friction, "initial" if state is None else "given", robust, None, nom,
                         params), point_source=source)


def reference_period(sc) -> float:
    """One period of the scenario's slowest reference sinusoid [s] (the paper's: 2 s).

    Parameters
    ----------
    sc : Scenario
        The scenario (the angular frequencies ``omega`` [rad/s] of its reference's sinusoid terms).

    Returns
    -------
    float
        ``2 pi / omega_min`` [s]; :data:`REFERENCE_PERIOD` for a reference without a sinusoid.
    """
    w = [s.omega for r in sc.reference for s in r.terms if s.omega > 0]
    return 2.0 * math.pi / min(w) if w else REFERENCE_PERIOD


def default_scenario(model: RobotModel | None, kind: str = "reference") -> str:
    """The scenario an analysis reads its reference (and disturbance) from, by arm.

    Parameters
    ----------
    model : RobotModel or None
        The arm (None: the paper arm).
    kind : {"reference", "disturbance"}
        ``reference``: the paper's ``nominal`` on a 2-joint paper arm, ``sine`` on any other;
        ``disturbance``: ``disturbance`` (Section IV.B, second case) on the paper arm, ``sine``
        (no disturbance: no prediction) on any other.

    Returns
    -------
    str
        A scenario name.
    """
    if model is not None and model.name not in _paper_names():
        return "sine"
    return "nominal" if kind == "reference" else "disturbance"


def _scenario_for(scenario, m: RobotModel, model_given: bool):
    """The scenario on the arm ``m`` (``sine`` is built for that arm)."""
    if isinstance(scenario, str) and scenario == "sine" and model_given:
        return get_scenario("sine", robot=m)
    return get_scenario(scenario)


def linearize_loop_along(controller="pid", times=None, friction: str = "smooth", *, scenario=None,
                         model: RobotModel | None = None, state=None, robust: str = "keep",
                         nominal: RobotModel | None = None, params=None) -> tuple:
    """Frozen-time closed loops along the scenario's reference (a sequence of LTI models).

    At each ``t_k`` the plant is linearised about ``(q_des, qdot_des)(t_k)`` with the torque of the
    inverse dynamics, and the controller about the same point with the reference at ``t_k`` (zero
    tracking error).  Default times: :data:`ALONG_POINTS` samples over one period of the
    scenario's slowest reference sinusoid (the paper's ``0.5 sin(pi t)``: 2 s).

    Parameters
    ----------
    controller : str or Controller
        A name of :data:`~fnnsmc_cg.linearize.models.CONTROLLER_CHOICES` (the registry's
        ``linearize=True`` entries: ``pid``, ``fnnsmc``) or a built controller of any kind.
    times : array_like, shape (K,), optional
        Times on the reference [s] (default ``k period / ALONG_POINTS``, ``k = 0 .. ALONG_POINTS -
        1``: ``0, 0.05, ..., 1.95`` for the paper).
    friction : {"smooth", "none"}
        Plant friction (and ``F_R``) in the linearisation (see the package docstring).
    scenario : Scenario or str, optional
        The scenario whose reference is followed (default :func:`default_scenario`: ``nominal``
        on the paper arm, ``sine`` on another).
    model : RobotModel, optional
        The plant (default: the paper arm).
    state : array_like, shape (n_state,), optional
        Controller state for the frozen FNN parameters (default: the preset's ``x0``).
    robust : {"keep", "drop"}
        See the package docstring.
    nominal : RobotModel, optional
        The controller's nominal model (see :func:`linearize_loop`).
    params : array_like, shape (n_params,), optional
        The step's run-time parameters (gains, limits; default ``controller.p0``, e.g.
        ``controller.param_vector({"Kp": 80})``); the Jacobians are with respect to the signals.

    Returns
    -------
    tuple of LinearLoop
        One loop per time, each with ``t`` set to its time [s].

    Raises
    ------
    ConfigError
        Unknown controller / friction / robust choice or scenario, non-finite ``times``, a
        ``state`` of the wrong length.
    ModelError
        ``model`` is not a RobotModel, or its joint count does not match the reference.
    """
    ctrl_obj, m, state = _checked_inputs(controller, friction, robust, model, state)
    base = model if model is not None else preset_model("paper")
    sc = _scenario_for(default_scenario(base) if scenario is None else scenario, base, model is not None)
    if sc.n != m.n:
        raise ModelError(f"model: expected {sc.n} joints like the scenario {sc.name!r}, got {m.n}")
    period = reference_period(sc)
    t = (np.arange(ALONG_POINTS) * (period / ALONG_POINTS) if times is None
         else check_finite("times", times, ConfigError).ravel())
    return _loops_along(ctrl_obj, m, base, sc, t, friction, state, robust, nominal, params)


def _loops_along(ctrl_obj, m, base, sc, t, friction, state, robust, nominal, params) -> tuple:
    """The frozen-time loops at the times ``t`` (mapped plant and controller Jacobians)."""
    nom = _nominal_model(ctrl_obj, base, nominal)
    qd, qdd, qddd = sc.reference_numpy(t)
    lins = linear.linearize_plant_along(m, t, qd, qdd, qddd)
    cls = linear.linearize_controller_along(ctrl_obj, t, qd, qdd, qd, qdd, qddd, state,
                                            tau_star=np.array([pl.tau for pl in lins]), params=params)
    frozen = "initial" if state is None else "given"
    return tuple(_loop(ctrl_obj, m, pl, cl, friction, frozen, robust, float(t[k]), nom, params)
                 for k, (pl, cl) in enumerate(zip(lins, cls)))


def robust_slope(loop: LinearLoop) -> list | None:
    """Diagonal of ``d tau_s / d s`` at the point [N m s/rad] (None without a ``tau_s`` log).

    Read from the step's log Jacobian (``s`` depends on ``qdot`` through ``-I``); for the FNN-SMC
    at ``s = 0`` it is ``gamma eta / eps`` (the relay ``Ks sgn(s)`` contributes 0).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).

    Returns
    -------
    list of float, length n, or None
        ``d tau_s[i] / d s[i]`` of eq. (20) as implemented [N m s/rad], or None when the
        controller logs no ``tau_s[i]``.
    """
    cl = loop.ctrl_lin
    names = robust_names(loop.n)
    if not all(nm in cl.log_names for nm in names):
        return None
    rows = [cl.log_names.index(nm) for nm in names]
    return [float(-cl.Ry[r, loop.n + i]) for i, r in enumerate(rows)]
