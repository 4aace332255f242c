"""Linearised closed-loop analysis with python-control: poles, margins, sensitivities, sampling.

The plant (1) and the controller step are linearised by exact CasADi Jacobians
(:mod:`symbolic.linear`) and wrapped as named ``control.StateSpace`` objects:

* plant: states ``q[i], qdot[i]``, inputs ``tau[i]`` (and ``De[i]``), outputs ``q[i]`` (and ``qdot[i]``);
* controller: the Jacobians of the symbolic torque of the step as implemented with respect to
  ``(q, qdot, z)``, ``z`` its integrator states (PID ``int_e[i]``, FNN-SMC ``sigma[i]``, eq. 17);
  the FNN's adaptive parameters ``W, delta, rho`` are frozen (default: the preset's initial
  values; or a given state, e.g. the one at the end of a simulation); the reference is the
  operating point (regulation, ``q_des = q*``, ``qdot_des = qddot_des = 0``);
* closed loop (``control.interconnect``): inputs ``De[i]``, outputs ``e[i] = q_des - q`` and ``tau[i]``.

Friction.  The paper's ``Fc sign(qdot)`` is not differentiable at ``qdot = 0``: ``--friction
smooth`` uses ``Fc tanh(qdot / width)`` (width 0.01 rad/s, the toolkit default), whose slope at
rest is ``Fc / width`` = 80 and 50 N m s/rad for the paper arm - a viscous-like damping as large
as a sixth of the PID's Kd, present only for ``|qdot| < ~width``; ``--friction none`` drops it
(the better model of an arm in motion, where the Coulomb force is a constant offset).

Non-smooth controller terms.  The linearisation differentiates the step as implemented with
CasADi's derivative rules: ``Ks sgn(s)`` (a relay, derivative 0 for ``s != 0``, undefined at 0)
drops out, and the FNN-SMC's ``gamma eta s / ||s||_eps`` with ``||s||_eps = sqrt(s^T s + eps^2)``
is smooth and contributes its slope ``gamma eta / eps`` at ``s = 0``.  With ``robust="drop"`` the
whole robust term ``tau_s`` (eq. 20; its Jacobian read from the step's ``tau_s[i]`` log) is removed.

Discrete time.  The sampled loop is the plant discretised by zero-order hold at ``Ts``
(``control.c2d``) with the discrete controller as implemented: ``tau_k`` from the measured state at
``t_k`` (no extra delay), forward-Euler integrators ``z_{k+1} = z_k + Ts zdot_k``.  The largest
stable ``Ts`` is found by a log-spaced scan and bisection on the spectral radius of the discrete
closed loop.

Checked against the nonlinear simulation (:func:`predict_disturbance`): the 15 rad/s tracking-error
amplitude of Section IV.B's second case, ``|H(j15) d|`` from ``De`` to ``e`` at the mean
configuration (and over frozen-time models along ``q_des = 0.5 sin(pi t)``), next to the 15 rad/s
component fitted to ``e`` of ``fnnsmc_cg.simulate.simulate(name, "disturbance")``.  The FNN-SMC
needs the large-signal model there (``robust="drop"``): the disturbance drives ``|s|`` far above
``eps``, where ``gamma eta s / ||s||_eps`` saturates and its small-signal slope does not apply.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import control
import numpy as np

from symbolic import linear
from symbolic.controller import Controller
from symbolic.errors import ConfigError, ModelError, check_choice, check_finite, check_positive, check_vector
from symbolic.robot import RobotModel

from . import presets

__all__ = [
    "FRICTION_CHOICES",
    "CONTROLLER_CHOICES",
    "ROBUST_CHOICES",
    "DISTURBANCE_OMEGA",
    "DISTURBANCE_AMPLITUDE",
    "parse_at",
    "plant_model",
    "plant_ss",
    "linear_plant",
    "linear_plant_along",
    "controller_ss",
    "LinearLoop",
    "linearize_loop",
    "linearize_loop_along",
    "JointMargins",
    "Sensitivity",
    "DisturbancePrediction",
    "TrajectorySpread",
    "trajectory_spread",
    "closed_loop_poles",
    "damping",
    "broken_loop",
    "joint_margins",
    "input_loop",
    "sensitivity",
    "discrete_loop",
    "spectral_radius",
    "max_stable_Ts",
    "disturbance_gain",
    "sinusoid_amplitude",
    "predict_disturbance",
    "loop_summary",
    "robust_slope",
    "plot_bode",
    "plot_nyquist",
    "plot_sensitivity",
    "plot_poles",
    "save_plots",
    "cli_linearize",
    "linearization_report_section",
]

#: ``--friction``: ``smooth`` = tanh Coulomb model, ``none`` = no friction.
FRICTION_CHOICES = ("smooth", "none")
CONTROLLER_CHOICES = ("pid", "fnnsmc")
#: ``keep``: the step's Jacobian as implemented; ``drop``: without the robust term tau_s (eq. 20).
ROBUST_CHOICES = ("keep", "drop")
#: Section IV.B, second experimental case: d_e(t) = [25 sin(15 t), 50 sin(15 t)] for t >= 3 s.
DISTURBANCE_OMEGA = 15.0
DISTURBANCE_AMPLITUDE = (25.0, 50.0)

_FRICTION_MODEL = {"smooth": "tanh", "none": "none"}


def _names(prefix: str, n: int) -> list:
    return [f"{prefix}[{i}]" for i in range(n)]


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
        Naming ``--at``: not numbers, not finite, or not ``n`` of them.
    """
    if text is None:
        return np.zeros(n)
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
    return np.array(vals)


def plant_model(friction: str = "smooth", model: RobotModel | None = None) -> RobotModel:
    """The arm to linearise: ``model`` (default the paper arm, Section IV.A) with smooth or no friction.

    Parameters
    ----------
    friction : {"smooth", "none"}
        ``smooth``: ``Fc tanh(qdot / width)`` (slope ``Fc / width`` at rest); ``none``: no friction.
    model : RobotModel, optional
        Default ``presets.get_model("paper")``.

    Returns
    -------
    RobotModel
        A copy of ``model`` with friction model ``"tanh"`` (``smooth``) or ``"none"``.

    Raises
    ------
    ConfigError
        ``friction`` is not one of :data:`FRICTION_CHOICES`.
    ModelError
        ``model`` is not a RobotModel.
    """
    check_choice("friction", friction, FRICTION_CHOICES, ConfigError)
    model = presets.get_model("paper") if model is None else model
    if not isinstance(model, RobotModel):
        raise ModelError(f"model: expected a RobotModel, got {type(model).__name__}")
    return model.with_friction(_FRICTION_MODEL[friction])


def _get_controller(controller) -> Controller:
    if isinstance(controller, Controller):
        return controller
    check_choice("controller", controller, CONTROLLER_CHOICES, ConfigError)
    return presets.get_controller(controller)


# ---------------------------------------------------------------------------------------------
# plant as control.StateSpace

def plant_ss(lin: linear.PlantLinearization, *, outputs: str = "q", disturbance: bool = False,
             name: str = "plant") -> control.StateSpace:
    """Wrap a :class:`~symbolic.linear.PlantLinearization` as a named ``control.StateSpace``.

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
    inputs = _names("tau", n) + (_names("De", n) if disturbance else [])
    outs = _names("q", n) + (_names("qdot", n) if outputs == "state" else [])
    return control.ss(lin.A, B, C, np.zeros((C.shape[0], B.shape[1])), states=_names("q", n) + _names("qdot", n),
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
        Sign friction, bad shapes, or a moving point without ``tau`` (:func:`symbolic.linear.linearize_plant`).
    ConfigError
        Bad ``outputs``.
    """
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
        Sign friction or a joint count that does not match the reference.
    """
    from .scenarios import get_scenario

    sc = get_scenario(scenario)
    t = check_finite("times", times, ConfigError).ravel()
    qd, qdd, qddd = sc.reference_numpy(t)
    lins = linear.linearize_plant_along(model, t, qd, qdd, qddd)
    return tuple(plant_ss(lin, outputs=outputs, disturbance=disturbance, name=f"plant_t{k}")
                 for k, lin in enumerate(lins))


def controller_ss(lin: linear.ControllerLinearization, *, Ts: float | None = None, name: str = "ctrl"
                  ) -> control.StateSpace:
    """The linearised controller as a ``control.StateSpace`` (inputs ``q[i], qdot[i]``, outputs ``tau[i]``).

    Parameters
    ----------
    lin : ControllerLinearization
        Jacobians of the controller step (torque (17) as implemented) with respect to
        ``(q, qdot, z)`` at one point, ``z`` the integrator states.
    Ts : float, optional
        None: continuous time (``zdot = (z_{k+1} - z_k) / Ts``); a number: the sampled controller
        at that sample time (forward Euler), a discrete system with ``dt = Ts``.
    name : str
        Name of the system (for ``control.interconnect``).

    Returns
    -------
    control.StateSpace
        States ``lin.state_names`` (the integrators ``z``), inputs ``q[i]`` [rad], ``qdot[i]``
        [rad/s], outputs ``tau[i]`` [N m]; ``dt`` 0 (continuous) or ``Ts`` [s].

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    n = lin.Dy.shape[0]
    if Ts is None:
        A, B, C, D = lin.continuous()
        dt = 0
    else:
        Ts = float(check_positive("Ts", Ts, ConfigError))
        A, B, C, D = lin.discrete(None if Ts == lin.Ts else Ts)
        dt = Ts
    return control.ss(A, B, C, D, dt, states=list(lin.state_names), inputs=_names("q", n) + _names("qdot", n),
                      outputs=_names("tau", n), name=name)


# ---------------------------------------------------------------------------------------------
# the linear loop

@dataclass(frozen=True, eq=False)
class LinearLoop:
    """A closed loop (plant + controller) linearised at one operating point.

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
        ``"smooth"`` (tanh) or ``"none"``.
    plant_lin, ctrl_lin : PlantLinearization, ControllerLinearization
        The Jacobians.
    plant : control.StateSpace
        Inputs ``tau[i], De[i]``, outputs ``q[i], qdot[i]``.
    ctrl : control.StateSpace
        Continuous-time controller, inputs ``q[i], qdot[i]``, outputs ``tau[i]``.
    closed : control.StateSpace
        Continuous-time closed loop, inputs ``De[i]``, outputs ``e[i]`` then ``tau[i]``.
    frozen : str
        How the FNN parameters were frozen (``"initial"`` preset values, ``"given"`` state).
    robust : str
        ``"keep"`` or ``"drop"`` (see module docstring).
    t : float or None
        Time on the reference for a trajectory point, None for an equilibrium.
    """

    controller: str
    kind: str
    n: int
    Ts: float
    operating_point: np.ndarray
    friction: str
    plant_lin: linear.PlantLinearization
    ctrl_lin: linear.ControllerLinearization
    plant: control.StateSpace
    ctrl: control.StateSpace
    closed: control.StateSpace
    frozen: str = "initial"
    robust: str = "keep"
    t: float | None = None
    notes: tuple = field(default_factory=tuple)


def _drop_robust(cl: linear.ControllerLinearization) -> linear.ControllerLinearization:
    names = [f"tau_s[{i}]" for i in range(cl.Dy.shape[0])]
    if not all(nm in cl.log_names for nm in names):
        raise ConfigError("robust: 'drop' needs the robust term tau_s[i] in the controller's log, "
                          f"got log entries {', '.join(cl.log_names)}")
    rows = [cl.log_names.index(nm) for nm in names]
    from dataclasses import replace
    return replace(cl, Dy=cl.Dy - cl.Ry[rows, :])


def _closed(plant: control.StateSpace, ctrl: control.StateSpace, n: int, name: str = "closed"
            ) -> control.StateSpace:
    dt = plant.dt
    err = control.ss(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((n, 0)), -np.eye(n), dt,
                     inputs=_names("q", n), outputs=_names("e", n), name="err")
    sys = control.interconnect([plant, ctrl, err], inplist=_names("De", n), outlist=_names("e", n) + _names("tau", n),
                               inputs=_names("De", n), outputs=_names("e", n) + _names("tau", n), name=name)
    return control.ss(sys)


def _build_loop(ctrl_obj: Controller, model: RobotModel, pl: linear.PlantLinearization, friction: str,
                state, frozen: str, robust: str, t: float | None, ref) -> LinearLoop:
    n = model.n
    q_des, qdot_des, qddot_des = ref
    st = linear.controller_equilibrium(ctrl_obj, pl.tau, pl.q, pl.qdot, state=state, q_des=q_des,
                                       qdot_des=qdot_des, qddot_des=qddot_des, t=0.0 if t is None else t)
    cl = linear.linearize_controller(ctrl_obj, pl.q, pl.qdot, q_des, qdot_des, qddot_des, st,
                                     t=0.0 if t is None else t)
    if robust == "drop":
        cl = _drop_robust(cl)
    P = plant_ss(pl, outputs="state", disturbance=True)
    K = controller_ss(cl)
    notes = []
    if pl.friction == "tanh":
        notes.append(f"smooth friction Fc tanh(qdot/{pl.friction_width:g}): slope at the point "
                     + ", ".join(f"{v:.4g}" for v in pl.friction_slope) + " N m s/rad")
    return LinearLoop(controller=ctrl_obj.name, kind=ctrl_obj.kind, n=n, Ts=ctrl_obj.Ts, operating_point=pl.q.copy(),
                      friction=friction, plant_lin=pl, ctrl_lin=cl, plant=P, ctrl=K, closed=_closed(P, K, n),
                      frozen=frozen, robust=robust, t=t, notes=tuple(notes))


def linearize_loop(controller="pid", at=None, friction: str = "smooth", *, model: RobotModel | None = None,
                   state=None, robust: str = "keep") -> LinearLoop:
    """Linearise the closed loop at rest at ``q* = at`` (regulation: ``q_des = q*``).

    Parameters
    ----------
    controller : {"pid", "fnnsmc"} or Controller
        A preset name (``presets.get_controller``) or a built controller.
    at : array_like or str, shape (n,), optional
        ``q*`` [rad] (default zeros: the mean of ``0.5 sin(pi t)``); a string is parsed as ``--at``.
    friction : {"smooth", "none"}
        Plant friction in the linearisation (see the module docstring).
    model : RobotModel, optional
        The plant (default: the paper arm).
    state : array_like, shape (n_state,), optional
        Controller state whose frozen entries (FNN ``W, delta, rho``) are used (default: the
        preset's ``x0``); the integrator entries are replaced by their equilibrium values
        (``tau(q*, z*) = G(q*) + F(0)``).
    robust : {"keep", "drop"}
        See the module docstring.

    Returns
    -------
    LinearLoop
        Plant, controller and continuous-time closed loop (``De -> (e, tau)``) at ``q*``, ``t`` None.

    Raises
    ------
    ConfigError
        Unknown controller / friction / robust choice, bad ``at``, a model whose joint count differs
        from the controller's, a ``state`` of the wrong length.
    ModelError
        ``model`` is not a RobotModel.
    """
    ctrl_obj = _get_controller(controller)
    check_choice("friction", friction, FRICTION_CHOICES, ConfigError)
    check_choice("robust", robust, ROBUST_CHOICES, ConfigError)
    m = plant_model(friction, model)
    if m.n != ctrl_obj.n:
        raise ConfigError(f"model: expected {ctrl_obj.n} joints like the controller, got {m.n}")
    q = parse_at(at, m.n) if (at is None or isinstance(at, str)) else check_vector("--at", at, m.n, ConfigError)
    if state is not None:
        state = check_vector("state", state, ctrl_obj.n_state, ConfigError)
    pl = linear.linearize_plant(m, q)
    zeros = np.zeros(m.n)
    return _build_loop(ctrl_obj, m, pl, friction, state, "initial" if state is None else "given", robust, None,
                       (q, zeros, zeros))


def linearize_loop_along(controller="pid", times=None, friction: str = "smooth", *, scenario="nominal",
                         model: RobotModel | None = None, state=None, robust: str = "keep") -> tuple:
    """Frozen-time closed loops along the scenario's reference (a sequence of LTI models).

    At each ``t_k`` the plant is linearised about ``(q_des, qdot_des)(t_k)`` with the torque of the
    inverse dynamics, and the controller about the same point with the reference at ``t_k`` (zero
    tracking error).  Default times: 40 samples over one period (2 s) of ``0.5 sin(pi t)``.

    Parameters
    ----------
    controller : {"pid", "fnnsmc"} or Controller
        A preset name or a built controller.
    times : array_like, shape (K,), optional
        Times on the reference [s] (default ``0, 0.05, ..., 1.95``).
    friction : {"smooth", "none"}
        Plant friction in the linearisation (see the module docstring).
    scenario : Scenario or str
        The scenario whose reference is followed (default ``"nominal"``).
    model : RobotModel, optional
        The plant (default: the paper arm).
    state : array_like, shape (n_state,), optional
        Controller state for the frozen FNN parameters (default: the preset's ``x0``).
    robust : {"keep", "drop"}
        See the module docstring.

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
    from .scenarios import get_scenario

    ctrl_obj = _get_controller(controller)
    check_choice("friction", friction, FRICTION_CHOICES, ConfigError)
    check_choice("robust", robust, ROBUST_CHOICES, ConfigError)
    m = plant_model(friction, model)
    sc = get_scenario(scenario)
    t = np.arange(40) * 0.05 if times is None else check_finite("times", times, ConfigError).ravel()
    qd, qdd, qddd = sc.reference_numpy(t)
    lins = linear.linearize_plant_along(m, t, qd, qdd, qddd)
    if state is not None:
        state = check_vector("state", state, ctrl_obj.n_state, ConfigError)
    return tuple(_build_loop(ctrl_obj, m, pl, friction, state, "initial" if state is None else "given", robust,
                             float(t[k]), (qd[k], qdd[k], qddd[k])) for k, pl in enumerate(lins))


# ---------------------------------------------------------------------------------------------
# analyses

@dataclass(frozen=True)
class JointMargins:
    """Stability margins with the loop broken at one joint's torque input (other loops closed).

    ``L = -(transfer from the plant input tau[j] to the controller output tau[j])``, negative
    feedback convention of ``control.stability_margins``.

    Attributes
    ----------
    joint : int
    gain_margin : float
        The gain margin closest to 1 (in dB), as ``control.stability_margins`` picks it [-]
        (inf: the phase never crosses -180 deg).
    gain_margin_upper : float
        Smallest phase-crossover gain margin > 1: the factor by which the loop gain can rise [-] (inf: none).
    gain_margin_lower : float
        Largest one < 1: the factor to which it can fall (a conditionally stable loop) [-] (0: none).
    phase_margin_deg : float
        Phase margin [deg]: the one of smallest magnitude over the gain crossovers.
    delay_margin_s : float
        Delay margin [s]: min over gain crossovers of phase margin [rad] / crossover frequency.
    w_gain_crossover : tuple of float
        All gain-crossover frequencies [rad/s].
    w_phase_crossover : tuple of float
        All phase-crossover frequencies [rad/s].
    """

    joint: int
    gain_margin: float
    gain_margin_upper: float
    gain_margin_lower: float
    phase_margin_deg: float
    delay_margin_s: float
    w_gain_crossover: tuple
    w_phase_crossover: tuple

    @staticmethod
    def _db(g: float) -> float:
        if g == 0:
            return float("-inf")
        return 20 * math.log10(g) if math.isfinite(g) else float("inf")

    @property
    def gain_margin_db(self) -> float:
        """:attr:`gain_margin` in decibels.

        Returns
        -------
        float
            ``20 log10(gain_margin)`` [dB]; ``inf`` for an infinite margin, ``-inf`` for 0.
        """
        return self._db(self.gain_margin)

    def to_dict(self) -> dict:
        """The margins as a JSON-safe dict (non-finite values become None).

        Returns
        -------
        dict
            Every attribute, plus ``gain_margin_db``, ``gain_margin_upper_db`` and
            ``gain_margin_lower_db`` [dB]; frequencies as lists [rad/s].
        """
        fin = lambda v: float(v) if math.isfinite(v) else None  # noqa: E731  JSON has no inf
        return {"joint": self.joint, "gain_margin": fin(self.gain_margin), "gain_margin_db": fin(self.gain_margin_db),
                "gain_margin_upper": fin(self.gain_margin_upper),
                "gain_margin_upper_db": fin(self._db(self.gain_margin_upper)),
                "gain_margin_lower": fin(self.gain_margin_lower),
                "gain_margin_lower_db": fin(self._db(self.gain_margin_lower)),
                "phase_margin_deg": fin(self.phase_margin_deg), "delay_margin_s": fin(self.delay_margin_s),
                "w_gain_crossover": [float(w) for w in self.w_gain_crossover],
                "w_phase_crossover": [float(w) for w in self.w_phase_crossover]}


@dataclass(frozen=True, eq=False)
class Sensitivity:
    """Input sensitivity ``S = (I + L)^-1`` and ``T = L (I + L)^-1``, ``L = -K P`` at the torque inputs.

    Attributes
    ----------
    omega : numpy.ndarray, shape (K,)
        Frequencies [rad/s].
    sigma_S, sigma_T : numpy.ndarray, shape (n, K)
        Singular values of S(jw), T(jw) (discrete: at ``exp(j w Ts)``), largest first.
    Ms, Mt : float
        Peaks of the largest singular values.
    w_Ms, w_Mt : float
        Their frequencies [rad/s].
    """

    omega: np.ndarray
    sigma_S: np.ndarray
    sigma_T: np.ndarray
    Ms: float
    Mt: float
    w_Ms: float
    w_Mt: float


def closed_loop_poles(loop: LinearLoop) -> np.ndarray:
    """Poles of the continuous-time closed loop [rad/s], sorted by real part.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).

    Returns
    -------
    numpy.ndarray of complex, shape (n_states,)
        Eigenvalues of ``loop.closed`` [rad/s] (plant ``2n`` plus controller integrators), sorted by
        real part, then imaginary part.
    """
    p = control.poles(loop.closed)
    return p[np.lexsort((p.imag, p.real))]


def damping(loop: LinearLoop, Ts: float | None = None) -> list:
    """``[(pole, wn [rad/s], zeta)]`` of the continuous (or, with ``Ts``, the discrete) closed loop.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop of :func:`discrete_loop` [s].

    Returns
    -------
    list of (complex, float, float)
        ``(pole, wn, zeta)`` per pole, sorted by ``wn``: the pole ([rad/s], or in the z-plane when
        sampled), natural frequency [rad/s] and damping ratio [-] (``control.damp``).

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    sys = loop.closed if Ts is None else discrete_loop(loop, Ts)
    wn, zeta, poles = control.damp(sys, doprint=False)
    order = np.argsort(wn)
    return [(complex(poles[i]), float(wn[i]), float(zeta[i])) for i in order]


def broken_loop(loop: LinearLoop, joint: int, Ts: float | None = None) -> control.StateSpace:
    """``L_j``: the loop broken at joint ``j``'s torque input, the other loops closed.

    Continuous time by default; with ``Ts`` the sampled loop (ZOH plant, discrete controller).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    joint : int
        The joint whose torque input is broken, ``0 <= joint < n``.
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).

    Returns
    -------
    control.StateSpace
        SISO loop ``L_j`` (input ``u[j]`` [N m], output ``tau_c[j]`` [N m]) with the sign
        convention of negative feedback; ``dt`` 0 or ``Ts``.

    Raises
    ------
    ConfigError
        ``joint`` is not an integer in ``[0, n)``, or ``Ts`` is not a number > 0.
    """
    n = loop.n
    if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 0 <= joint < n:
        raise ConfigError(f"joint: expected an integer in [0, {n}), got {joint!r}")
    P, K = _plant_ctrl(loop, Ts)
    conn = [[f"plant.tau[{k}]", f"ctrl.tau[{k}]"] for k in range(n) if k != joint]
    conn += [[f"ctrl.{s}", f"plant.{s}"] for s in _names("q", n) + _names("qdot", n)]
    G = control.interconnect([P, K], connections=conn, inplist=[f"plant.tau[{joint}]"],
                             outlist=[f"ctrl.tau[{joint}]"], check_unused=False)
    G = control.ss(G)
    return control.ss(G.A, G.B, -G.C, -G.D, G.dt, inputs=[f"u[{joint}]"], outputs=[f"tau_c[{joint}]"],
                      name=f"L{joint}")


def _plant_ctrl(loop: LinearLoop, Ts: float | None):
    if Ts is None:
        return loop.plant, loop.ctrl
    Ts = float(check_positive("Ts", Ts, ConfigError))
    P = control.c2d(loop.plant, Ts, "zoh")
    P = control.ss(P.A, P.B, P.C, P.D, Ts, states=loop.plant.state_labels, inputs=loop.plant.input_labels,
                   outputs=loop.plant.output_labels, name="plant")
    return P, controller_ss(loop.ctrl_lin, Ts=Ts)


def _bisect(f, a: float, b: float, fa: float, iters: int = 60) -> float:
    for _ in range(iters):
        m = math.sqrt(a * b)
        fm = f(m)
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
        if b - a <= 1e-12 * b:
            break
    return math.sqrt(a * b)


def _margins(L: control.StateSpace, n_grid: int = 4000):
    """``(gm, pm, wpc, wgc)`` arrays of one SISO loop, from its exact frequency response.

    Crossings are bracketed on ``n_grid`` log-spaced frequencies (1e-4 rad/s to 1e6 rad/s, or to the
    Nyquist frequency ``pi / Ts``) and refined by bisection on the exact response: gain
    crossovers where ``|L| = 1`` (phase margin ``angle(L) + 180 deg`` wrapped to (-180, 180]),
    phase crossovers where ``Im L = 0`` with ``Re L < 0`` (gain margin ``1 / |L|``).  For a
    sampled loop ``z = -1`` (``w = pi / Ts``, where ``L`` is real) is checked explicitly.  (The
    polynomial method of ``control.stability_margins`` is unreliable for the sampled loops, with
    open-loop poles at z = 1 and a phase crossover exactly at ``pi / Ts``; its FRD method is slow.)
    """
    discrete = L.isdtime(strict=True)
    hi = math.pi / L.dt if discrete else 1e6
    w = np.logspace(-4, math.log10(hi), n_grid)
    resp = lambda ww: complex(_freqresp(L, np.array([ww]))[0, 0, 0])  # noqa: E731
    H = _freqresp(L, w)[:, 0, 0]
    logmag = np.log(np.abs(H))
    wgc, pm, wpc, gm = [], [], [], []
    for k in np.nonzero(np.sign(logmag[:-1]) != np.sign(logmag[1:]))[0]:
        wc = _bisect(lambda ww: math.log(abs(resp(ww))), w[k], w[k + 1], logmag[k])
        wgc.append(wc)
        pm.append(float((np.degrees(np.angle(resp(wc))) + 360.0) % 360.0 - 180.0))
    im = H.imag
    for k in np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (H.real[:-1] < 0) & (H.real[1:] < 0))[0]:
        wp = _bisect(lambda ww: resp(ww).imag, w[k], w[k + 1], im[k])
        wpc.append(wp)
        gm.append(1.0 / abs(resp(wp)))
    if discrete:
        Lm1 = complex(np.asarray(L(-1)).ravel()[0])
        if Lm1.real < 0 and (not wpc or abs(wpc[-1] - hi) > 1e-6 * hi):
            wpc.append(hi)
            gm.append(1.0 / abs(Lm1))
    return np.array(gm), np.array(pm), np.array(wpc), np.array(wgc)


def joint_margins(loop: LinearLoop, Ts: float | None = None) -> tuple:
    """:class:`JointMargins` for each joint, from the exact frequency response of :func:`broken_loop`.

    Crossovers are bracketed on a log-spaced grid and refined by bisection (the conventions of
    ``control.stability_margins``, whose polynomial method is unreliable for the sampled loops).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).

    Returns
    -------
    tuple of JointMargins
        One per joint, in joint order.

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    out = []
    for j in range(loop.n):
        gm, pm, wpc, wgc = _margins(broken_loop(loop, j, Ts))
        if gm.size:
            with np.errstate(divide="ignore"):
                gsel = float(gm[np.argmin(np.abs(np.log(gm)))])
        else:
            gsel = float("inf")
        up = gm[gm > 1]
        lo = gm[gm < 1]
        pmin = float(pm[np.argmin(np.abs(pm))]) if pm.size else float("inf")
        if wgc.size:
            dm = np.deg2rad(pm) / wgc
            dmin = float(np.min(np.where(dm < 0, 0.0, dm)))
        else:
            dmin = float("inf")
        out.append(JointMargins(joint=j, gain_margin=gsel,
                                gain_margin_upper=float(up.min()) if up.size else float("inf"),
                                gain_margin_lower=float(lo.max()) if lo.size else 0.0, phase_margin_deg=pmin,
                                delay_margin_s=dmin, w_gain_crossover=tuple(map(float, np.sort(wgc))),
                                w_phase_crossover=tuple(map(float, np.sort(wpc)))))
    return tuple(out)


def input_loop(loop: LinearLoop, Ts: float | None = None) -> control.StateSpace:
    """``L = -K P``: the MIMO loop broken at all torque inputs (inputs ``tau[i]``, outputs ``tau_c[i]``).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).

    Returns
    -------
    control.StateSpace
        ``n x n`` loop from the plant torques ``tau[i]`` [N m] to the controller torques
        ``tau_c[i]`` [N m]; ``dt`` 0 or ``Ts``.

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    n = loop.n
    P, K = _plant_ctrl(loop, Ts)
    Pu = P[:, list(range(n))]  # torque inputs only
    G = control.ss(control.series(Pu, K))
    return control.ss(G.A, G.B, -G.C, -G.D, G.dt, inputs=_names("tau", n), outputs=_names("tau_c", n), name="L")


def _freqresp(sys: control.StateSpace, omega: np.ndarray) -> np.ndarray:
    """Complex response, shape (K, ny, nu)."""
    if sys.isdtime(strict=True):
        s = np.exp(1j * omega * sys.dt)
    else:
        s = 1j * omega
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    if A.shape[0] == 0:
        return np.broadcast_to(D, (s.size,) + D.shape).astype(complex)
    M = s[:, None, None] * np.eye(A.shape[0])[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (s.size,) + B.shape))
    return C[None] @ X + D[None]


def sensitivity(loop: LinearLoop, omega=None, Ts: float | None = None) -> Sensitivity:
    """Singular values of the input sensitivity S and complementary sensitivity T over frequency.

    ``S = (I + L)^-1``, ``T = L S`` with ``L`` of :func:`input_loop`, evaluated at ``j omega``
    (sampled: at ``exp(j omega Ts)``).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    omega : array_like, shape (K,), optional
        Frequencies [rad/s], > 0 (default 1500 log-spaced from 1e-3 to 1e5 rad/s, or to the
        Nyquist frequency ``pi / Ts``).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).

    Returns
    -------
    Sensitivity
        The singular values (n, K) [-] and the peaks ``Ms``, ``Mt`` [-] with their frequencies [rad/s].

    Raises
    ------
    ConfigError
        ``omega`` not all > 0, or ``Ts`` is not a number > 0.
    """
    if omega is None:
        hi = 1e5 if Ts is None else math.pi / Ts
        omega = np.logspace(-3, math.log10(hi), 1500)
    omega = check_positive("omega", omega, ConfigError).ravel()
    L = _freqresp(input_loop(loop, Ts), omega)
    n = loop.n
    I = np.eye(n)
    S = np.array([np.linalg.inv(I + Lk) for Lk in L])
    T = np.array([Lk @ Sk for Lk, Sk in zip(L, S)])
    sS = np.linalg.svd(S, compute_uv=False).T
    sT = np.linalg.svd(T, compute_uv=False).T
    iS, iT = int(np.argmax(sS[0])), int(np.argmax(sT[0]))
    return Sensitivity(omega=omega, sigma_S=sS, sigma_T=sT, Ms=float(sS[0, iS]), Mt=float(sT[0, iT]),
                       w_Ms=float(omega[iS]), w_Mt=float(omega[iT]))


def discrete_loop(loop: LinearLoop, Ts: float | None = None) -> control.StateSpace:
    """The sampled closed loop at ``Ts`` (default: the controller's): ZOH plant + discrete controller.

    Inputs ``De[i]`` (held over the sample, an approximation of the continuous disturbance),
    outputs ``e[i]``, ``tau[i]``.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    Ts : float, optional
        Sample time [s] (default ``loop.Ts``).

    Returns
    -------
    control.StateSpace
        Discrete-time closed loop (``dt = Ts``) from ``De[i]`` [N m] to ``e[i]`` [rad] and ``tau[i]`` [N m].

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    Ts = loop.Ts if Ts is None else Ts
    P, K = _plant_ctrl(loop, Ts)
    return _closed(P, K, loop.n, name="closed_d")


def _zoh(loop: LinearLoop, Ts: float):
    """``(Ad, Bd)`` of the plant (torque inputs) by zero-order hold at ``Ts`` (``control.c2d``)."""
    n = loop.n
    Pd = control.c2d(control.ss(loop.plant.A, loop.plant.B[:, :n], np.eye(2 * n), 0), Ts, "zoh")
    return np.asarray(Pd.A), np.asarray(Pd.B)


def _rho(loop: LinearLoop, Ad: np.ndarray, Bd: np.ndarray, Ts: float) -> float:
    Ak, By, Cz, Dy = loop.ctrl_lin.discrete(None if Ts == loop.ctrl_lin.Ts else Ts)
    A = np.block([[Ad + Bd @ Dy, Bd @ Cz], [By, Ak]])
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def spectral_radius(loop: LinearLoop, Ts: float) -> float:
    """Largest |eigenvalue| of the discrete closed loop at ``Ts`` (< 1: stable).

    ``[[Ad + Bd Dy, Bd Cz], [By, Az]]``: the ZOH plant with the sampled controller, ``tau_k`` from
    the state at ``t_k`` (no extra delay) and forward-Euler integrators at ``Ts``.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    Ts : float
        Sample time [s], > 0.

    Returns
    -------
    float
        The spectral radius [-].

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    Ts = float(check_positive("Ts", Ts, ConfigError))
    return _rho(loop, *_zoh(loop, Ts), Ts)


def max_stable_Ts(loop: LinearLoop, *, Ts_min: float = 1e-5, Ts_max: float = 1.0, per_octave: int = 8,
                  rtol: float = 1e-4) -> float:
    """The largest ``Ts`` such that the sampled loop is stable for every sample time in ``[Ts_min, Ts]``.

    Scan: ``per_octave`` log-spaced sample times per factor 2 from ``Ts_min`` to ``Ts_max``; the ZOH
    plant at ``2 T`` is obtained from the one at ``T`` by squaring ``[[Ad, Bd], [0, I]]`` (exact, and
    far cheaper than a matrix exponential per point).  The first scanned time with spectral radius
    >= 1 and the last stable one bracket the boundary, which bisection (on ``control.c2d``) refines
    to ``rtol``.  Returns ``Ts_max`` when no scanned point is unstable and 0.0 when ``Ts_min``
    already is.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    Ts_min, Ts_max : float
        Scan range [s], > 0.
    per_octave : int
        Scanned sample times per factor 2.
    rtol : float
        Relative width of the final bracket.

    Returns
    -------
    float
        The largest stable sample time [s] (stable side of the bracket), ``Ts_max`` or 0.0.

    Raises
    ------
    ConfigError
        ``Ts_min`` or ``Ts_max`` is not a number > 0.
    """
    Ts_min = float(check_positive("Ts_min", Ts_min, ConfigError))
    Ts_max = float(check_positive("Ts_max", Ts_max, ConfigError))
    m, nu = 2 * loop.n, loop.n
    pts = []
    for j in range(per_octave):
        T = Ts_min * 2.0 ** (j / per_octave)
        Ad, Bd = _zoh(loop, T)
        aug = np.block([[Ad, Bd], [np.zeros((nu, m)), np.eye(nu)]])
        while T <= Ts_max * (1 + 1e-12):
            pts.append((T, aug[:m, :m].copy(), aug[:m, m:].copy()))
            aug = aug @ aug
            T *= 2.0
    pts.sort(key=lambda p: p[0])
    lo = 0.0
    for T, Ad, Bd in pts:
        if _rho(loop, Ad, Bd, T) >= 1.0:
            hi = T
            break
        lo = T
    else:
        return Ts_max
    if lo == 0.0:
        return 0.0
    while hi - lo > rtol * lo:
        mid = math.sqrt(lo * hi)
        if spectral_radius(loop, mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo


def disturbance_gain(loop: LinearLoop, omega: float = DISTURBANCE_OMEGA, amplitude=DISTURBANCE_AMPLITUDE,
                     Ts: float | None = None) -> np.ndarray:
    """Predicted amplitude of ``e[i]`` for ``De = amplitude * sin(omega t)`` (all joints in phase).

    ``|H(j omega) d|`` with ``H`` the closed loop from ``De`` to ``e`` (discrete: at
    ``exp(j omega Ts)``).  [rad]

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    omega : float
        Disturbance frequency [rad/s], > 0 (default 15 rad/s, Section IV.B, second case).
    amplitude : array_like, shape (n,)
        Disturbance amplitude per joint [N m] (default ``(25, 50)``).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Predicted amplitude of each ``e[i]`` [rad].

    Raises
    ------
    ConfigError
        ``amplitude`` not ``n`` finite numbers, ``omega`` or ``Ts`` not a number > 0.
    """
    n = loop.n
    d = check_vector("amplitude", amplitude, n, ConfigError)
    omega = float(check_positive("omega", omega, ConfigError))
    sys = loop.closed if Ts is None else discrete_loop(loop, Ts)
    H = _freqresp(sys, np.array([omega]))[0][:n, :]
    return np.abs(H @ d)


def sinusoid_amplitude(t, y, omega: float, *, t_start: float, t_end: float | None = None,
                       nuisance: Sequence[float] = ()) -> np.ndarray:
    """Amplitude of the ``omega`` component of each column of ``y`` by a least-squares fit.

    Regressors on ``t_start <= t <= t_end``: 1, t, sin/cos(omega t) and sin/cos of every
    ``nuisance`` frequency (e.g. the reference's harmonics), so those do not leak into the estimate.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    y : array_like, shape (N,) or (N, n)
        The signal(s), e.g. the tracking error ``e = q_des - q`` [rad].
    omega : float
        Frequency of the component to measure [rad/s].
    t_start : float
        Start of the fit window [s].
    t_end : float, optional
        End of the fit window [s] (default: the last sample).
    nuisance : sequence of float
        Further frequencies [rad/s] fitted alongside.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Amplitude ``sqrt(a^2 + b^2)`` of ``a sin(omega t) + b cos(omega t)`` per column, in ``y``'s unit.

    Raises
    ------
    ConfigError
        Non-finite ``t`` or ``y``, or fewer than 10 samples in the fit window.
    """
    t = check_finite("t", t, ConfigError).ravel()
    y = check_finite("y", y, ConfigError)
    y = y.reshape(t.size, -1)
    sel = (t >= t_start) & (t <= (t[-1] if t_end is None else t_end))
    tt = t[sel]
    if tt.size < 10:
        raise ConfigError(f"t_start: expected at least 10 samples in the fit window, got {tt.size}")
    cols = [np.ones_like(tt), tt - tt.mean()]
    for w in (omega, *nuisance):
        cols += [np.sin(w * tt), np.cos(w * tt)]
    X = np.stack(cols, axis=1)
    coef = np.linalg.lstsq(X, y[sel], rcond=None)[0]
    return np.hypot(coef[2], coef[3])


@dataclass(frozen=True, eq=False)
class DisturbancePrediction:
    """Predicted vs simulated tracking-error amplitude under ``d sin(omega t)`` (Section IV.B, case 2).

    Attributes
    ----------
    controller : str
    omega : float
        [rad/s]
    amplitude : tuple of float
        Disturbance amplitude per joint [N m].
    operating_point : numpy.ndarray
        ``q*`` of the prediction [rad].
    friction : str
    robust : str
        ``keep`` or ``drop`` (the robust term in the linear model, see :func:`predict_disturbance`).
    frozen : str
        ``initial`` or ``given`` FNN parameters.
    predicted : numpy.ndarray, shape (n,)
        Continuous-time closed loop at ``q*`` [rad].
    predicted_discrete : numpy.ndarray, shape (n,)
        Sampled loop at the controller's Ts [rad].
    spread_min, spread_max : numpy.ndarray, shape (n,)
        Range of the prediction over the frozen-time models along the reference [rad].
    simulated : numpy.ndarray or None, shape (n,)
        The ``omega`` component of ``e`` in the nonlinear simulation [rad].
    fit_window : tuple of float
        The fit window of the simulated amplitude [s].
    """

    controller: str
    omega: float
    amplitude: tuple
    operating_point: np.ndarray
    friction: str
    robust: str
    frozen: str
    predicted: np.ndarray
    predicted_discrete: np.ndarray
    spread_min: np.ndarray
    spread_max: np.ndarray
    simulated: np.ndarray | None
    fit_window: tuple

    @property
    def ratio(self) -> np.ndarray | None:
        """simulated / predicted, per joint.

        Returns
        -------
        numpy.ndarray, shape (n,), or None
            ``simulated / predicted`` [-]; None when there is no simulation.
        """
        return None if self.simulated is None else self.simulated / self.predicted

    def to_dict(self) -> dict:
        """The prediction as a JSON-safe dict.

        Returns
        -------
        dict
            Every attribute (arrays as lists, ``robust`` as ``robust_term``, ``frozen`` as
            ``frozen_parameters``) plus ``ratio``; missing arrays are None.
        """
        lst = lambda a: None if a is None else [float(v) for v in a]  # noqa: E731
        return {"controller": self.controller, "omega": self.omega, "amplitude": list(self.amplitude),
                "operating_point": lst(self.operating_point), "friction": self.friction,
                "robust_term": self.robust, "frozen_parameters": self.frozen,
                "predicted": lst(self.predicted), "predicted_discrete": lst(self.predicted_discrete),
                "spread_min": lst(self.spread_min), "spread_max": lst(self.spread_max),
                "simulated": lst(self.simulated), "ratio": lst(self.ratio), "fit_window": list(self.fit_window)}


@dataclass(frozen=True, eq=False)
class TrajectorySpread:
    """Frozen-time closed loops along the reference: how much the linear picture moves.

    Attributes
    ----------
    times : numpy.ndarray, shape (K,)
        Sample times on the reference [s].
    slowest_pole : numpy.ndarray, shape (K,)
        Largest real part of the closed-loop poles at each time [rad/s] (frozen-time; not a
        stability proof for the time-varying loop).
    fastest_pole : numpy.ndarray, shape (K,)
        Smallest real part [rad/s].
    max_stable_Ts : numpy.ndarray, shape (K,)
        :func:`max_stable_Ts` of each frozen-time loop [s].
    friction_slope : numpy.ndarray, shape (K, n)
        The plant's friction slope at each point [N m s/rad].
    """

    times: np.ndarray
    slowest_pole: np.ndarray
    fastest_pole: np.ndarray
    max_stable_Ts: np.ndarray
    friction_slope: np.ndarray


def trajectory_spread(controller="pid", friction: str = "smooth", *, times=None, robust: str = "keep", state=None,
                      scenario="nominal") -> TrajectorySpread:
    """Poles and largest stable Ts of the frozen-time loops along the reference (default 8 times
    over one 2 s period, the velocity reversals t = 0.5 s and 1.5 s included).

    Parameters
    ----------
    controller : {"pid", "fnnsmc"} or Controller
        A preset name or a built controller.
    friction : {"smooth", "none"}
        Plant friction in the linearisation.
    times : array_like, shape (K,), optional
        Times on the reference [s] (default ``0, 0.25, ..., 1.75``).
    robust : {"keep", "drop"}
        See the module docstring.
    state : array_like, shape (n_state,), optional
        Controller state for the frozen FNN parameters (default: the preset's ``x0``).
    scenario : Scenario or str
        The scenario whose reference is followed (default ``"nominal"``).

    Returns
    -------
    TrajectorySpread
        Slowest / fastest pole [rad/s], largest stable Ts [s] and friction slope per time.

    Raises
    ------
    ConfigError
        As :func:`linearize_loop_along` (bad choices, non-finite ``times``, bad ``state``).
    ModelError
        As :func:`linearize_loop_along`.
    """
    t = np.arange(8) * 0.25 if times is None else check_finite("times", times, ConfigError).ravel()
    loops = linearize_loop_along(controller, t, friction, scenario=scenario, robust=robust, state=state)
    poles = [closed_loop_poles(lp) for lp in loops]
    return TrajectorySpread(times=t, slowest_pole=np.array([p.real.max() for p in poles]),
                            fastest_pole=np.array([p.real.min() for p in poles]),
                            max_stable_Ts=np.array([max_stable_Ts(lp, rtol=1e-3) for lp in loops]),
                            friction_slope=np.array([lp.plant_lin.friction_slope for lp in loops]))


#: Frequencies fitted along with 15 rad/s: the reference's pi rad/s and its harmonics (friction
#: reversals make odd ones; 5 pi = 15.7 rad/s is close to 15) and the 1 rad/s disturbance of (29).
_NUISANCE = tuple(k * math.pi for k in range(1, 9)) + (1.0,)


def _has_robust_log(ctrl_obj: Controller) -> bool:
    return all(f"tau_s[{i}]" in ctrl_obj.log_names for i in range(ctrl_obj.n))


def _e_phasor(loop: LinearLoop, omega: float, amplitude) -> np.ndarray:
    H = _freqresp(loop.closed, np.array([omega]))[0][:loop.n, :]
    return H @ np.asarray(amplitude, float)


def predict_disturbance(controller="pid", *, at=None, friction: str = "none", robust: str = "auto",
                        simulation=None, t_fit=(5.0, None), state=None, along_times=None) -> DisturbancePrediction:
    """The linear prediction of the 15 rad/s tracking-error amplitude, next to the simulated one.

    Parameters
    ----------
    controller : {"pid", "fnnsmc"} or Controller
    at : array_like, optional
        Operating point (default zeros, the mean configuration of ``0.5 sin(pi t)``).
    friction : {"smooth", "none"}
        Default ``none``: in the simulation the arm moves, where the Coulomb force has no slope.
    robust : {"auto", "keep", "drop"}
        ``auto`` (default): ``keep`` the robust term's small-signal slope ``gamma eta / eps`` only if
        the predicted ``|s| = |(j omega + Lambda) e|`` stays below ``eps`` (where that slope holds);
        otherwise ``drop`` it: for ``|s| >> eps`` the term ``gamma eta s / ||s||_eps`` saturates at
        ``gamma eta`` and its describing-function gain ``~ 4 gamma eta / (pi |s|)`` is small against Kp.
        Controllers without a robust term always use ``keep``.
    simulation : object with ``t``, ``q``, ``q_des`` (N, n) arrays, optional
        A nonlinear run of the ``disturbance`` scenario (e.g. ``fnnsmc_cg.simulate.simulate(...)``);
        its ``e = q_des - q`` gives ``simulated`` by :func:`sinusoid_amplitude`.
    t_fit : (float, float or None)
        Fit window [s] (default from 5 s, 2 s after the disturbance starts, to the end; for a run
        ending before 5.5 s, the second half of the time after the switch-on at 3 s).
    state : array_like, optional
        Controller state for the frozen FNN parameters (default the preset's initial values; e.g.
        ``simulation.state_final`` for the learned ones).
    along_times : array_like, optional
        Times of the frozen-time models for the spread (default 40 over one 2 s period).

    Returns
    -------
    DisturbancePrediction
        ``predicted`` (continuous) and ``predicted_discrete`` (sampled at the controller's Ts)
        amplitudes of ``e`` at 15 rad/s [rad], shape (n,), their spread along the reference, and
        ``simulated`` [rad] (None without ``simulation``).

    Raises
    ------
    ConfigError
        Unknown controller / friction / robust choice, bad ``at`` or ``state``, non-finite
        ``along_times``, or fewer than 10 samples of ``simulation`` in the fit window.
    ModelError
        As :func:`linearize_loop`.
    """
    ctrl_obj = _get_controller(controller)
    check_choice("robust", robust, ("auto",) + ROBUST_CHOICES, ConfigError)
    if not _has_robust_log(ctrl_obj):
        robust = "keep"
    elif robust == "auto":
        loop = linearize_loop(ctrl_obj, at, friction, state=state, robust="keep")
        lam = np.asarray(ctrl_obj.params.get("Lambda", np.zeros(ctrl_obj.n)), float)
        s_amp = np.abs((1j * DISTURBANCE_OMEGA + lam) * _e_phasor(loop, DISTURBANCE_OMEGA, DISTURBANCE_AMPLITUDE))
        eps = float(ctrl_obj.params.get("eps", 0.0))
        robust = "keep" if np.all(s_amp < eps) else "drop"
    loop = linearize_loop(ctrl_obj, at, friction, state=state, robust=robust)
    pred = disturbance_gain(loop)
    pred_d = disturbance_gain(loop, Ts=loop.Ts)
    loops = linearize_loop_along(ctrl_obj, along_times, friction, state=state, robust=robust)
    spread = np.array([disturbance_gain(lp) for lp in loops])
    sim = None
    t_end = t_fit[1]
    if simulation is not None:
        e = np.asarray(simulation.q_des) - np.asarray(simulation.q)
        t_last = float(np.asarray(simulation.t)[-1])
        t_start = t_fit[0]
        if t_start > t_last - 0.5:
            # a short run (e.g. `fnnsmc-cg paper --duration 4`): fit over the second half of what
            # follows the switch-on at 3 s instead of failing
            t_start = 3.0 + 0.5 * max(t_last - 3.0, 0.0)
        sim = sinusoid_amplitude(simulation.t, e, DISTURBANCE_OMEGA, t_start=t_start, t_end=t_fit[1],
                                 nuisance=_NUISANCE)
        if t_end is None:
            t_end = float(np.asarray(simulation.t)[-1])
    return DisturbancePrediction(controller=loop.controller, omega=DISTURBANCE_OMEGA, amplitude=DISTURBANCE_AMPLITUDE,
                                 operating_point=loop.operating_point, friction=friction, robust=robust,
                                 frozen=loop.frozen, predicted=pred, predicted_discrete=pred_d,
                                 spread_min=spread.min(axis=0), spread_max=spread.max(axis=0), simulated=sim,
                                 fit_window=(float(t_fit[0]), t_end))


# ---------------------------------------------------------------------------------------------
# summary, plots, CLI, report

def _pair(z) -> list:
    return [float(np.real(z)), float(np.imag(z))]


def loop_summary(loop: LinearLoop, *, discrete: bool = False, max_Ts: float | None = None) -> dict:
    """The JSON-serialisable analysis of one loop (what ``fnnsmc-cg linearize --json`` writes).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    discrete : bool
        Analyse the sampled loop at ``loop.Ts`` (z-plane poles, sampled margins and sensitivity)
        instead of the continuous-time one.
    max_Ts : float, optional
        A precomputed :func:`max_stable_Ts` [s] (default: computed here).

    Returns
    -------
    dict
        Keys ``controller``, ``kind``, ``time_domain``, ``Ts`` [s], ``operating_point`` (``q`` [rad],
        ``qdot`` [rad/s], ``tau`` [N m], controller state), ``friction``, ``robust_term`` (eq. (20)),
        ``poles`` ([re, im] pairs), ``damping``, ``stable``, ``margins`` (:meth:`JointMargins.to_dict`),
        ``sensitivity``, ``max_stable_Ts`` [s], ``disturbance_gain`` (``e_amplitude`` [rad]) and,
        when ``discrete``, ``spectral_radius``.
    """
    Ts = loop.Ts if discrete else None
    sys = discrete_loop(loop) if discrete else loop.closed
    poles = control.poles(sys)
    poles = poles[np.lexsort((poles.imag, np.abs(poles) if discrete else poles.real))]
    damp = damping(loop, Ts)
    sens = sensitivity(loop, Ts=Ts)
    margins = joint_margins(loop, Ts)
    max_Ts = max_stable_Ts(loop) if max_Ts is None else max_Ts
    pl, cl = loop.plant_lin, loop.ctrl_lin
    out = {
        "controller": loop.controller,
        "kind": loop.kind,
        "time_domain": "discrete" if discrete else "continuous",
        "Ts": loop.Ts,
        "operating_point": {"q": pl.q.tolist(), "qdot": pl.qdot.tolist(), "tau": pl.tau.tolist(),
                            "controller_state": dict(zip(cl.state_names, cl.state[list(cl.dynamic)].tolist())),
                            "reference": "regulation: q_des = q*, qdot_des = qddot_des = 0",
                            "frozen_parameters": loop.frozen},
        "friction": {"choice": loop.friction, "model": pl.friction, "width": pl.friction_width,
                     "slope_at_point": pl.friction_slope.tolist(),
                     "note": ("Coulomb sign(qdot) is not differentiable at qdot = 0; "
                              + ("linearised as Fc tanh(qdot/width), slope Fc/width at rest"
                                 if pl.friction == "tanh" else "friction dropped"))},
        "robust_term": {"mode": loop.robust, "slope_dtau_s_ds": robust_slope(loop),
                        "note": ("Ks sgn(s) has derivative 0 and drops out; gamma eta s/||s||_eps is kept with "
                                 "its slope at the point (valid for |s| << eps)" if loop.robust == "keep" else
                                 "the robust term tau_s (eq. 20) is removed (large-signal model, |s| >> eps)")},
        "poles": [_pair(p) for p in poles],
        "damping": [{"pole": _pair(p), "wn": wn, "zeta": z} for p, wn, z in damp],
        "stable": bool(np.all(np.abs(poles) < 1.0) if discrete else np.all(poles.real < 0)),
        "margins": [m.to_dict() for m in margins],
        "sensitivity": {"Ms": sens.Ms, "Mt": sens.Mt, "w_Ms": sens.w_Ms, "w_Mt": sens.w_Mt,
                        "where": "plant input (torques), L = -K P"},
        "max_stable_Ts": max_Ts,
        "disturbance_gain": {"omega": DISTURBANCE_OMEGA, "amplitude": list(DISTURBANCE_AMPLITUDE),
                             "e_amplitude": disturbance_gain(loop, Ts=Ts).tolist()},
    }
    if discrete:
        out["spectral_radius"] = float(np.max(np.abs(poles)))
    return out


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
    names = [f"tau_s[{i}]" for i in range(loop.n)]
    if not all(nm in cl.log_names for nm in names):
        return None
    rows = [cl.log_names.index(nm) for nm in names]
    return [float(-cl.Ry[r, loop.n + i]) for i, r in enumerate(rows)]


def _new_axes(nrows: int = 1, ncols: int = 1, figsize=(6.4, 4.8)):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def plot_bode(loop: LinearLoop, joint: int, ax=None, Ts: float | None = None):
    """Bode plot of :func:`broken_loop` ``L_joint``; ``ax``: 2 axes (magnitude, phase).

    python-control draws the crossover markers; the title gives the margins of
    :func:`joint_margins` (python-control's own title misses a phase crossover exactly at the
    Nyquist frequency of a sampled loop).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    joint : int
        The joint whose torque input is broken, ``0 <= joint < n``.
    ax : array_like of 2 matplotlib.axes.Axes, optional
        Magnitude and phase axes (default: a new Agg figure).
    Ts : float, optional
        None: continuous time (up to 1e5 rad/s); a number: the sampled loop [s] (up to ``pi / Ts``).

    Returns
    -------
    control.ControlPlot
        What ``control.bode_plot`` drew (lines, axes, figure).

    Raises
    ------
    ConfigError
        Bad ``joint`` or ``Ts`` (:func:`broken_loop`).
    """
    L = broken_loop(loop, joint, Ts)
    if ax is None:
        _fig, axs = _new_axes(2, 1)
        ax = axs
    ax = np.asarray(ax).reshape(2, 1)
    hi = 1e5 if Ts is None else math.pi / Ts
    cp = control.bode_plot(L, np.logspace(-3, math.log10(hi), 800), ax=ax, display_margins=True)
    m = joint_margins(loop, Ts)[joint]
    up = "inf" if not math.isfinite(m.gain_margin_upper) else f"{JointMargins._db(m.gain_margin_upper):+.3g} dB"
    lo = "" if m.gain_margin_lower == 0 else f", down {JointMargins._db(m.gain_margin_lower):+.3g} dB"
    ax[0, 0].set_title(f"GM up {up}{lo}, PM {m.phase_margin_deg:.4g} deg (at {m.w_gain_crossover[0]:.4g} rad/s), "
                       f"DM {m.delay_margin_s:.3g} s" if m.w_gain_crossover else f"GM up {up}{lo}", fontsize=9)
    cp.set_plot_title(f"{loop.controller} ({'Ts = %g s' % Ts if Ts else 'continuous'}), loop broken at tau[{joint}]")
    return cp


def plot_nyquist(loop: LinearLoop, joint: int, ax=None, Ts: float | None = None):
    """Nyquist plot of ``L_joint``.

    The encirclement warning of ``control.nyquist_plot`` is switched off: ``L`` has open-loop
    poles on the stability boundary (the plant's and the controller's integrators) that the
    eigenvalue solver puts at +-1e-14 off it, which breaks python-control's count; closed-loop
    stability is decided from the closed-loop poles instead.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    joint : int
        The joint whose torque input is broken, ``0 <= joint < n``.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: a new Agg figure).
    Ts : float, optional
        None: continuous time; a number: the sampled loop [s].

    Returns
    -------
    control.ControlPlot
        What ``control.nyquist_plot`` drew.

    Raises
    ------
    ConfigError
        Bad ``joint`` or ``Ts`` (:func:`broken_loop`).
    """
    L = broken_loop(loop, joint, Ts)
    if ax is None:
        _fig, axs = _new_axes()
        ax = axs[0, 0]
    cp = control.nyquist_plot(L, ax=ax, warn_encirclements=False)
    ax.set_title(f"{loop.controller}: Nyquist, loop broken at tau[{joint}]")
    return cp


def plot_sensitivity(loop: LinearLoop, ax=None, Ts: float | None = None):
    """Singular values of S and T at the torque inputs over frequency; returns the lines.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: a new Agg figure); log-log, frequency in [rad/s].
    Ts : float, optional
        None: continuous time; a number: the sampled loop [s] (see :func:`sensitivity`).

    Returns
    -------
    list of matplotlib.lines.Line2D
        ``2 n`` lines: the singular values of S and of T [-], alternating per index.

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    sens = sensitivity(loop, Ts=Ts)
    if ax is None:
        _fig, axs = _new_axes()
        ax = axs[0, 0]
    lines = []
    for i in range(loop.n):
        lines += ax.loglog(sens.omega, sens.sigma_S[i], "C0", lw=1.5 - 0.5 * i, label="sigma(S)" if i == 0 else None)
        lines += ax.loglog(sens.omega, sens.sigma_T[i], "C1", lw=1.5 - 0.5 * i, label="sigma(T)" if i == 0 else None)
    ax.axhline(sens.Ms, color="C0", ls=":", lw=0.8)
    ax.set_xlabel("omega [rad/s]")
    ax.set_ylabel("singular value")
    ax.set_title(f"{loop.controller}: Ms = {sens.Ms:.3g}, Mt = {sens.Mt:.3g}")
    ax.legend()
    ax.grid(True, which="both", lw=0.3)
    return lines


def plot_poles(loop: LinearLoop, ax=None):
    """Closed-loop poles (continuous time) in the complex plane (symlog real axis).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: a new Agg figure).

    Returns
    -------
    list of matplotlib.lines.Line2D
        The one marker line of the poles of :func:`closed_loop_poles` [rad/s].
    """
    p = closed_loop_poles(loop)
    if ax is None:
        _fig, axs = _new_axes()
        ax = axs[0, 0]
    pts = ax.plot(p.real, p.imag, "x", ms=8)
    ax.set_xscale("symlog", linthresh=1e-2)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("Re [rad/s]")
    ax.set_ylabel("Im [rad/s]")
    ax.set_title(f"{loop.controller}: closed-loop poles")
    ax.grid(True, lw=0.3)
    return pts


def save_plots(loop: LinearLoop, directory, *, discrete: bool = False) -> list:
    """Write Bode and Nyquist plots per joint, the S/T singular values and the pole map as PNG.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`linearize_loop`).
    directory : str or os.PathLike
        Output directory (created if missing).
    discrete : bool
        Plot the sampled loop at ``loop.Ts`` instead of the continuous-time one (the pole map is
        always continuous).

    Returns
    -------
    list of pathlib.Path
        The ``2 n + 2`` files written, ``linearize_<kind>_<continuous|discrete>_*.png``.
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    Ts = loop.Ts if discrete else None
    tag = f"{loop.kind}_{'discrete' if discrete else 'continuous'}"
    paths = []
    for j in range(loop.n):
        fig, axs = _new_axes(2, 1, (6.4, 6.4))
        plot_bode(loop, j, axs, Ts)
        paths.append(d / f"linearize_{tag}_bode_joint{j}.png")
        fig.savefig(paths[-1], dpi=100)
        fig, axs = _new_axes()
        plot_nyquist(loop, j, axs[0, 0], Ts)
        paths.append(d / f"linearize_{tag}_nyquist_joint{j}.png")
        fig.savefig(paths[-1], dpi=100)
    fig, axs = _new_axes()
    plot_sensitivity(loop, axs[0, 0], Ts)
    paths.append(d / f"linearize_{tag}_sensitivity.png")
    fig.savefig(paths[-1], dpi=100)
    fig, axs = _new_axes()
    plot_poles(loop, axs[0, 0])
    paths.append(d / f"linearize_{tag}_poles.png")
    fig.savefig(paths[-1], dpi=100)
    return paths


def _fmt_pole(p: complex) -> str:
    return f"{p.real:.5g}" if abs(p.imag) < 1e-12 else f"{p.real:.5g} {'+' if p.imag > 0 else '-'} {abs(p.imag):.5g}j"


def _fmt_db(v) -> str:
    return "inf" if v is None else f"{v:+.3g} dB"


def _margin_line(m: dict) -> str:
    pm = "inf" if m["phase_margin_deg"] is None else f"{m['phase_margin_deg']:.4g} deg"
    dm = "inf" if m["delay_margin_s"] is None else f"{m['delay_margin_s']:.4g} s"
    up = _fmt_db(m["gain_margin_upper_db"])
    lo = "none" if m["gain_margin_lower"] in (None, 0.0) else _fmt_db(m["gain_margin_lower_db"])
    wc = ", ".join(f"{w:.4g}" for w in m["w_gain_crossover"]) or "-"
    return (f"joint {m['joint']}: GM up {up}, GM down {lo}, PM {pm}, delay margin {dm}, "
            f"gain crossover(s) {wc} rad/s")


def _print_summary(summary: dict, loop: LinearLoop, discrete: bool) -> None:
    fr = summary["friction"]
    print(f"linearised closed loop: {loop.controller} ({summary['time_domain']}"
          + (f", Ts = {loop.Ts:g} s" if discrete else "") + f"), robust term: {summary['robust_term']['mode']}")
    print(f"operating point: q* = {np.array2string(loop.operating_point, precision=4)} rad, qdot* = 0, "
          f"tau* = {np.array2string(loop.plant_lin.tau, precision=4)} N m (regulation, q_des = q*); controller state "
          + ", ".join(f"{k} = {v:.4g}" for k, v in summary["operating_point"]["controller_state"].items()))
    if fr["model"] == "tanh":
        print(f"friction: smooth Fc tanh(qdot/{fr['width']:g}) (sign is not differentiable at rest); slope at rest "
              + ", ".join(f"{v:.3g}" for v in fr["slope_at_point"]) + " N m s/rad")
    else:
        print("friction: none (sign is not differentiable at rest; dropped)")
    rt = summary["robust_term"]
    if rt["slope_dtau_s_ds"] is not None:
        print("robust term: " + rt["note"] + "; d tau_s/ds of the step at the point = "
              + ", ".join(f"{v:.4g}" for v in rt["slope_dtau_s_ds"]) + " N m s/rad"
              + (" (in the model)" if rt["mode"] == "keep" else " (not in the model)"))
    print("poles" + (" (z-plane)" if discrete else " [rad/s]") + ", natural frequency [rad/s], damping:")
    for d in summary["damping"]:
        print(f"  {_fmt_pole(complex(*d['pole'])):>28}   wn = {d['wn']:10.4g}   zeta = {d['zeta']:8.4g}")
    print("stable" if summary["stable"] else "UNSTABLE")
    print("margins (loop broken at each joint's torque input, the other loops closed):")
    for m in summary["margins"]:
        print("  " + _margin_line(m))
    sn = summary["sensitivity"]
    print(f"input sensitivity: Ms = {sn['Ms']:.4g} at {sn['w_Ms']:.4g} rad/s, "
          f"Mt = {sn['Mt']:.4g} at {sn['w_Mt']:.4g} rad/s")
    print(f"largest stable sample time (ZOH plant, controller as implemented): {summary['max_stable_Ts']:.4g} s "
          f"(controller Ts = {loop.Ts:g} s)")
    dg = summary["disturbance_gain"]
    print(f"predicted e amplitude for De = {dg['amplitude']} sin({dg['omega']:g} t): "
          + ", ".join(f"{v:.4g}" for v in dg["e_amplitude"]) + " rad")


def cli_linearize(args) -> int:
    """``fnnsmc-cg linearize``: print poles, damping, margins (and write JSON / plots).

    ``args``: ``controller`` (pid | fnnsmc), ``at`` ("q1,q2" or None), ``friction`` (smooth | none),
    ``discrete`` (bool), ``json`` (path or None), ``plot`` (directory or None).  For a controller
    with a robust term (FNN-SMC) the main analysis keeps its small-signal slope and the JSON key
    ``robust_dropped`` holds the same analysis without it (the large-signal model).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments above.

    Returns
    -------
    int
        Exit code, 0 on success.

    Raises
    ------
    ConfigError
        Unknown ``--controller`` or ``--friction``, a bad ``--at`` (the CLI turns it into one
        stderr line, exit code 2).
    """
    controller = check_choice("--controller", args.controller, CONTROLLER_CHOICES, ConfigError)
    friction = check_choice("--friction", args.friction, FRICTION_CHOICES, ConfigError)
    discrete = bool(args.discrete)
    q = parse_at(args.at, presets.get_model("paper").n)
    ctrl_obj = _get_controller(controller)
    loop = linearize_loop(ctrl_obj, q, friction)
    summary = loop_summary(loop, discrete=discrete)
    _print_summary(summary, loop, discrete)
    if _has_robust_log(ctrl_obj):
        loop_d = linearize_loop(ctrl_obj, q, friction, robust="drop")
        summary["robust_dropped"] = loop_summary(loop_d, discrete=discrete)
        print()
        print("without the robust term (large-signal model, |s| >> eps):")
        _print_summary(summary["robust_dropped"], loop_d, discrete)
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
    if args.plot:
        for p in save_plots(loop, args.plot, discrete=discrete):
            print(f"wrote {p}")
    return 0


def _default_simulate(name: str):
    from .simulate import simulate as _sim

    return _sim(name, "disturbance", backend="vm")


def linearization_report_section(*, controllers: Sequence[str] = CONTROLLER_CHOICES, at=None,
                                 frictions: Sequence[str] = FRICTION_CHOICES, simulations: Mapping | None = None,
                                 simulate: Callable | None = None, plot_dir=None, heading: str = "##",
                                 link_prefix: str = "") -> str:
    """The markdown section of the ``fnnsmc-cg paper`` report on the linearised loops.

    Parameters
    ----------
    controllers : sequence of {"pid", "fnnsmc"}
        Controller presets to analyse, one block of rows each.
    at : array_like, optional
        Operating point (default zeros, the mean configuration of ``0.5 sin(pi t)``).
    frictions : sequence of {"smooth", "none"}
        Plant friction models of the tables (the first one also for the spread along the reference
        and the plots).
    simulations : mapping, optional
        Controller preset name -> nonlinear run of the ``disturbance`` scenario (``t``, ``q``,
        ``q_des``, and ``state_final`` for the learned FNN parameters); missing ones are run with
        ``simulate``.
    simulate : callable, optional
        ``simulate(name) -> result``; default ``fnnsmc_cg.simulate.simulate(name, "disturbance",
        backend="vm")``.
    plot_dir : path, optional
        Where to write the plots (:func:`save_plots`); they are linked by file name.
    heading : str
        Markdown heading prefix of the section.
    link_prefix : str
        Prepended to each plot's file name in the links (e.g. ``"linear/"`` when the report sits one
        directory above ``plot_dir``).

    Returns
    -------
    str
        Markdown: the stability table (poles, per-joint margins, Ms, Mt, largest stable Ts), the
        same along the reference, and the disturbance table (linear prediction at q*, its spread
        along the reference, the nonlinear simulation, their ratio).

    Raises
    ------
    ConfigError
        ``frictions`` empty or with an unknown entry, an unknown controller, a bad ``at``.
    """
    simulate = _default_simulate if simulate is None else simulate
    frictions = tuple(frictions)
    if not frictions:
        raise ConfigError("frictions: expected at least one of smooth, none, got an empty sequence")
    for fr in frictions:
        check_choice("frictions", fr, FRICTION_CHOICES, ConfigError)
    sims = dict(simulations or {})
    q = parse_at(at) if (at is None or isinstance(at, str)) else check_vector("at", at, 2, ConfigError)
    fc = presets.get_model("paper").friction.coulomb
    width = plant_model("smooth").friction.width
    stab, spread, dist, plots = [], [], [], []
    for name in controllers:
        ctrl_obj = _get_controller(name)
        robust_term = _has_robust_log(ctrl_obj)
        if name not in sims:
            sims[name] = simulate(name)
        learned = getattr(sims[name], "state_final", None)
        learned = np.asarray(learned, float) if learned is not None and np.size(learned) == ctrl_obj.n_state else None
        variants = [("keep", None)]
        if robust_term:
            variants += [("drop", None)] + ([("drop", learned)] if learned is not None else [])
        for fr in frictions:
            for robust, state in variants:
                model = fr + (f", {robust}" if robust_term else "") + (", learned" if state is not None else "")
                loop = linearize_loop(ctrl_obj, q, fr, state=state, robust=robust)
                p = closed_loop_poles(loop)
                zmin = min(z for _, _, z in damping(loop))
                sens = sensitivity(loop)
                mts = max_stable_Ts(loop)
                for m in joint_margins(loop):
                    up = ("inf" if not math.isfinite(m.gain_margin_upper)
                          else f"{JointMargins._db(m.gain_margin_upper):+.3g}")
                    lo = "none" if m.gain_margin_lower == 0 else f"{JointMargins._db(m.gain_margin_lower):+.3g}"
                    wc = ", ".join(f"{w:.4g}" for w in m.w_gain_crossover) or "-"
                    head = (f"{name} | {model} | {p.real.max():.4g} | {p.real.min():.4g} | {zmin:.3g}"
                            if m.joint == 0 else " | | | | ")
                    tail = f"{sens.Ms:.3g} | {sens.Mt:.3g} | {mts:.4g}" if m.joint == 0 else " | | "
                    stab.append(f"| {head} | {m.joint} | {up} | {lo} | {m.phase_margin_deg:.4g} | "
                                f"{m.delay_margin_s:.3g} | {wc} | {tail} |")
                if fr == frictions[0]:
                    sp = trajectory_spread(ctrl_obj, fr, robust=robust, state=state)
                    spread.append(f"| {name} | {model} | {sp.slowest_pole.min():.4g} .. {sp.slowest_pole.max():.4g} | "
                                  f"{sp.fastest_pole.min():.4g} .. {sp.fastest_pole.max():.4g} | "
                                  f"{sp.max_stable_Ts.min():.4g} .. {sp.max_stable_Ts.max():.4g} |")
                    if plot_dir is not None and robust == "keep":
                        paths = save_plots(loop, plot_dir)
                        plots.append(f"Plots ({name}, {model}): "
                                     + ", ".join(f"[{pp.name}]({link_prefix}{pp.name})" for pp in paths) + "  ")
        for fr in ("none", "smooth"):
            preds = [predict_disturbance(ctrl_obj, at=q, friction=fr, simulation=sims[name])]
            if robust_term:
                preds.append(predict_disturbance(ctrl_obj, at=q, friction=fr, simulation=sims[name], robust="keep"))
                if learned is not None:
                    preds.append(predict_disturbance(ctrl_obj, at=q, friction=fr, simulation=sims[name],
                                                     state=learned))
            for pr in preds:
                model = fr + (f", {pr.robust}" if robust_term else "") + (", learned" if pr.frozen == "given" else "")
                for i in range(len(pr.predicted)):
                    sim = "-" if pr.simulated is None else f"{pr.simulated[i]:.4g}"
                    rat = "-" if pr.simulated is None else f"{pr.ratio[i]:.3g}"
                    dist.append(f"| {name} | {model} | {i} | {pr.predicted[i]:.4g} | {pr.predicted_discrete[i]:.4g} | "
                                f"{pr.spread_min[i]:.4g} .. {pr.spread_max[i]:.4g} | {sim} | {rat} |")
    lines = [
        f"{heading} Linearised closed loops (python-control)", "",
        "Exact CasADi Jacobians of the plant (1) and of each controller step as implemented, at rest at "
        f"q* = [{', '.join(f'{v:g}' for v in q)}] rad (the mean of q_des = 0.5 sin(pi t); regulation, q_des = q*; "
        "integrators at their equilibrium). Coulomb friction is not differentiable at rest: 'smooth' replaces "
        f"Fc sign(qdot) by Fc tanh(qdot/{width:g}), whose slope at rest is {fc[0] / width:g} and {fc[1] / width:g} "
        f"N m s/rad (a damping that vanishes once |qdot| >> {width:g} rad/s); 'none' drops it. FNN-SMC: W, delta, rho "
        "frozen at the preset's initial values ('learned': at the end of the disturbance run); Ks sgn(s) has zero "
        "derivative and drops out; 'keep' keeps the slope gamma eta / eps of gamma eta s/||s||_eps at s = 0 "
        "(small-signal model, valid for |s| << eps), 'drop' removes tau_s (large-signal model, |s| >> eps, where "
        "the term saturates at gamma eta). Margins: loop broken at each joint's torque input, the other loop "
        "closed; GM up / down: factors by which that loop gain may rise / fall; delay margin = PM / crossover. "
        "Ms, Mt: peaks of the largest singular value of the input sensitivity and complementary sensitivity. "
        "Max stable Ts: sampled loop (ZOH plant, controller as implemented: tau_k from the state at t_k, "
        "forward-Euler integrators), scan and bisection on the spectral radius.", "",
        "| controller | model | slowest pole [rad/s] | fastest pole [rad/s] | min damping | joint | GM up [dB] "
        "| GM down [dB] | PM [deg] | delay margin [s] | crossover [rad/s] | Ms | Mt | max stable Ts [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        *stab, "",
        f"The same loops ({frictions[0]} friction) frozen at 8 points of one period of the reference (plant "
        "linearised about (q_des, qdot_des)(t) with the inverse-dynamics torque, controller on the reference "
        "with zero error; at the velocity reversals t = 0.5 s, 1.5 s the tanh slope is Fc/width, elsewhere ~0):",
        "",
        "| controller | model | slowest pole [rad/s] | fastest pole [rad/s] | max stable Ts [s] |",
        "|---|---|---|---|---|", *spread, "",
    ]
    if plots:
        lines += plots + [""]
    lines += [
        f"Tracking-error amplitude at {DISTURBANCE_OMEGA:g} rad/s under De = {list(DISTURBANCE_AMPLITUDE)} "
        f"sin({DISTURBANCE_OMEGA:g} t) from 3 s (Section IV.B, second case): |H(j15) d| of the linear closed loop "
        "De -> e at q* (continuous, and sampled at Ts), its range over 40 frozen-time models along one period "
        "of q_des(t), and the nonlinear simulation (least-squares fit of the 15 rad/s component of e = q_des - q "
        "over t in [5 s, end], with the pi-harmonics, 1 rad/s, offset and trend fitted alongside). The FNN-SMC "
        "default is 'drop' because the predicted |s| = |(j15 + Lambda) e| is far above eps. 'none' is the "
        "better friction model here: the arm moves, and a sliding Coulomb contact has no slope.", "",
        "| controller | model | joint | predicted [rad] | sampled [rad] | along q_des [rad] | simulated [rad] "
        "| simulated / predicted |", "|---|---|---|---|---|---|---|---|", *dist, "",
    ]
    return "\n".join(lines)
