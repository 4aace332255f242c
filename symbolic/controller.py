"""The one controller step signature, and the PID baseline as its simplest instance.

Every controller is a discrete-time step at sample time ``Ts``::

    step(t, q, qdot, q_des, qdot_des, qddot_des, state) -> (tau, state_next, log)

``state`` is a flat vector (integrators, adaptive parameters, ...) whose layout is given by
``Controller.state_names``; ``log`` is a flat vector of logged signals named by
``Controller.log_names``.  The step is a ``casadi.Function`` named ``<name>_step`` with exactly those
input and output names, so the symbolic Function, the compiled C and a NumPy reference can be
swapped for each other.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from .rnea import NOMINAL_FORMS, RNEA_MIN_JOINTS, resolve_nominal
from .errors import (ConfigError, ModelError, check_c_name, check_choice, check_finite, check_instance, check_scalar,
                     check_vector)

__all__ = [
    "STEP_INPUTS",
    "STEP_OUTPUTS",
    "NOMINAL_FORMS",
    "RNEA_MIN_JOINTS",
    "resolve_nominal",
    "Controller",
    "StepSymbols",
    "step_symbols",
    "make_controller",
    "step_call",
    "PIDGains",
    "pid_controller",
]

STEP_INPUTS = ("t", "q", "qdot", "q_des", "qdot_des", "qddot_des", "state")
STEP_OUTPUTS = ("tau", "state_next", "log")
@dataclass(frozen=True, eq=False)
class Controller:
    """A built controller: its step Function and the metadata to use it.

    Attributes
    ----------
    name : str
        Prefix of the C symbols (``<name>_step``).
    kind : str
        ``"pid"``, ``"fnnsmc"``, ``"af"``, ``"smc"``, ``"ct"``.
    n : int
        Number of joints.
    Ts : float
        Sample time [s].
    step : casadi.Function
        The step, inputs ``STEP_INPUTS``, outputs ``STEP_OUTPUTS``.
    x0 : numpy.ndarray
        Initial state, shape (n_state,).
    state_names, log_names : tuple of str
        Names of the state and log entries.
    params : mapping
        The parameters the step was built with (for reports).
    param_names : tuple of str
        Names of the entries of the step's run-time parameter vector (the ``params`` input, last),
        grouped like ``state_names`` (``"Kp[0]"``, ``"Ts"``, ``"tau_max[1]"``); empty while the step
        has no ``params`` input.
    p0 : numpy.ndarray, shape (n_params,)
        The default parameters (the preset's values).
    param_lo, param_hi : numpy.ndarray, shape (n_params,)
        Inclusive valid range of each parameter (may be -inf/+inf).
    param_lo_open : numpy.ndarray of bool, shape (n_params,)
        True where the lower bound is strict (``param_lo < p``, e.g. a gain that must be positive).
    state_check : casadi.Function or None
        ``<name>_state_check(state, params) -> ok``: 1 when the state is inside its documented range
        (projection bounds of the adaptive laws, integrator bounds), 0 otherwise.
    """

    name: str
    kind: str
    n: int
    Ts: float
    step: ca.Function
    x0: np.ndarray
    state_names: tuple
    log_names: tuple
    params: Mapping = field(default_factory=dict)
    param_names: tuple = ()
    p0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    param_lo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    param_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    param_lo_open: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    state_check: ca.Function | None = None

    @property
    def has_params(self) -> bool:
        """Whether the step takes the run-time parameter vector as its last input ``params``."""
        return "params" in self.step.name_in()

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    @property
    def n_log(self) -> int:
        return len(self.log_names)

    def state_slice(self, prefix: str) -> slice:
        """The slice of the state whose names start with ``prefix`` (e.g. ``"W["``).

        Parameters
        ----------
        prefix : str

        Returns
        -------
        slice
            From the first to the last matching entry of ``state_names``.

        Raises
        ------
        ConfigError
            No state entry starts with ``prefix``.
        """
        idx = [i for i, s in enumerate(self.state_names) if s.startswith(prefix)]
        if not idx:
            raise ConfigError(f"prefix: no state entry of {self.name} starts with {prefix!r}")
        return slice(idx[0], idx[-1] + 1)

    def log_index(self, name: str) -> int:
        """The column of the log entry ``name``.

        Parameters
        ----------
        name : str
            One of ``log_names``.

        Returns
        -------
        int

        Raises
        ------
        ConfigError
            ``name`` is not a log entry.
        """
        try:
            return self.log_names.index(name)
        except ValueError:
            raise ConfigError(f"name: expected one of {', '.join(self.log_names)}, got {name!r}") from None


@dataclass(frozen=True, eq=False)
class StepSymbols:
    """The SX symbols of the step's inputs, created once per controller."""

    t: ca.SX
    q: ca.SX
    qdot: ca.SX
    q_des: ca.SX
    qdot_des: ca.SX
    qddot_des: ca.SX
    state: ca.SX

    def inputs(self) -> list:
        return [self.t, self.q, self.qdot, self.q_des, self.qdot_des, self.qddot_des, self.state]


def step_symbols(n: int, n_state: int) -> StepSymbols:
    """Fresh SX symbols for a step with ``n`` joints and ``n_state`` state entries.

    Parameters
    ----------
    n : int
        Number of joints, >= 1.
    n_state : int
        Length of the controller state, >= 0.

    Returns
    -------
    StepSymbols
        ``t`` (1, 1) [s]; ``q, qdot, q_des, qdot_des, qddot_des`` (n, 1) [rad, rad/s, rad/s^2];
        ``state`` (n_state, 1).
    """
    return StepSymbols(ca.SX.sym("t"), ca.SX.sym("q", n), ca.SX.sym("qdot", n), ca.SX.sym("q_des", n),
                       ca.SX.sym("qdot_des", n), ca.SX.sym("qddot_des", n), ca.SX.sym("state", n_state))


def step_call(controller: Controller, t, q, qdot, q_des, qdot_des, qddot_des, state, params=None):
    """Call the controller's step, with its run-time parameters when the step takes them.

    The one way to call a step that works whether or not it has the ``params`` input (last): a
    step with it gets ``params`` (default: ``controller.p0``), a step without it the seven inputs.
    Symbolic (SX/MX) and numeric arguments are both accepted, as for ``casadi.Function.call``.

    Parameters
    ----------
    controller : Controller
    t, q, qdot, q_des, qdot_des, qddot_des, state
        The step's inputs (:data:`STEP_INPUTS`).
    params : array-like or casadi symbol, optional
        The parameter vector, shape (n_params,) (default: ``controller.p0``).

    Returns
    -------
    tuple
        ``(tau, state_next, log)`` as the step returns them.
    """
    args = [t, q, qdot, q_des, qdot_des, qddot_des, state]
    if controller.has_params:
        args.append(controller.p0 if params is None else params)
    return controller.step(*args)


def make_controller(name: str, kind: str, sym: StepSymbols, tau: ca.SX, state_next: ca.SX, log: ca.SX,
                    x0: Sequence[float], state_names: Sequence[str], log_names: Sequence[str], Ts: float,
                    params: Mapping | None = None) -> Controller:
    """Wrap the step expressions into a :class:`Controller` and check their shapes.

    Parameters
    ----------
    name : str
        C-identifier prefix; the Function is ``<name>_step``.
    kind : str
        Controller family (``"pid"``, ``"fnnsmc"``, ...).
    sym : StepSymbols
        The input symbols the expressions use (:func:`step_symbols`).
    tau : casadi.SX, shape (n, 1)
        Torque [N m].
    state_next : casadi.SX, shape (n_state, 1)
    log : casadi.SX, shape (n_log, 1)
    x0 : sequence of float, shape (n_state,)
        Initial state.
    state_names, log_names : sequence of str
        Names of the state and log entries (their lengths fix n_state and n_log).
    Ts : float
        Sample time [s].
    params : mapping, optional
        Parameters for reports.

    Returns
    -------
    Controller

    Raises
    ------
    ConfigError
        Bad name, or shapes of ``tau``, ``state_next``, ``log``, ``x0`` that do not match.
    """
    n = sym.q.shape[0]
    check_c_name("name", name, ConfigError)
    x0 = check_vector("x0", x0, len(state_names), ConfigError)
    if tau.shape != (n, 1):
        raise ConfigError(f"tau: expected shape ({n}, 1), got {tau.shape}")
    if state_next.shape != (len(state_names), 1):
        raise ConfigError(f"state_next: expected shape ({len(state_names)}, 1), got {state_next.shape}")
    if log.shape != (len(log_names), 1):
        raise ConfigError(f"log: expected shape ({len(log_names)}, 1), got {log.shape}")
    f = ca.Function(f"{name}_step", sym.inputs(), [tau, state_next, log], list(STEP_INPUTS), list(STEP_OUTPUTS))
    return Controller(name=name, kind=kind, n=n, Ts=float(Ts), step=f, x0=np.asarray(x0, float),
                      state_names=tuple(state_names), log_names=tuple(log_names), params=dict(params or {}))


# ---------------------------------------------------------------------------------------------
# PID baseline (Section IV.A)

@dataclass(frozen=True)
class PIDGains:
    """Gains of ``tau = Kp e + Ki int(e) dt + Kd edot`` (Section IV.A), diagonal.

    Attributes
    ----------
    Kp : tuple of float
        Proportional gains [N m/rad], >= 0.
    Ki : tuple of float
        Integral gains [N m/(rad s)], >= 0.
    Kd : tuple of float
        Derivative gains [N m s/rad], >= 0.
    Ts : float
        Sample time [s], > 0.
    """

    Kp: tuple
    Ki: tuple
    Kd: tuple
    Ts: float

    def __post_init__(self):
        kp = check_finite("Kp", self.Kp, ConfigError)
        if kp.ndim != 1 or kp.size == 0:
            raise ConfigError(f"Kp: expected a 1-D sequence (one gain per joint), got shape {kp.shape}")
        n = kp.size
        for gname in ("Kp", "Ki", "Kd"):
            v = check_vector(gname, getattr(self, gname), n, ConfigError)
            if np.any(v < 0):
                raise ConfigError(f"{gname}: expected gains >= 0, got {v.tolist()}")
            object.__setattr__(self, gname, tuple(map(float, v)))
        object.__setattr__(self, "Ts", check_scalar("Ts", self.Ts, ConfigError, "positive"))

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.Kp)


def pid_controller(gains: PIDGains, name: str = "pid") -> Controller:
    """PID of Section IV.A: ``tau = Kp e + Ki int(e) + Kd edot`` with ``e = q_des - q`` (eq. 12).

    Discretisation: the integral is the state ``z`` with forward Euler ``z_{k+1} = z_k + Ts e_k``
    and ``tau_k`` uses ``z_k``; ``edot = qdot_des - qdot`` uses the measured velocity (no filter).

    Parameters
    ----------
    gains : PIDGains
        Diagonal gains and sample time; ``n = len(gains.Kp)`` joints.
    name : str
        C-identifier prefix; the step is ``<name>_step``.

    Returns
    -------
    Controller
        ``kind = "pid"``; state ``int_e[i]`` (n entries, [rad s], ``x0 = 0``); log ``e[i]`` [rad],
        ``edot[i]`` [rad/s]; ``tau`` (n,) [N m].

    Raises
    ------
    ConfigError
        ``gains`` is not a PIDGains or ``name`` is not a valid name.
    """
    check_instance("gains", gains, PIDGains)
    n = gains.n
    sym = step_symbols(n, n)
    e = sym.q_des - sym.q
    edot = sym.qdot_des - sym.qdot
    z = sym.state
    tau = ca.DM(gains.Kp) * e + ca.DM(gains.Ki) * z + ca.DM(gains.Kd) * edot
    z_next = z + gains.Ts * e
    names = [f"int_e[{i}]" for i in range(n)]
    log_names = [f"e[{i}]" for i in range(n)] + [f"edot[{i}]" for i in range(n)]
    return make_controller(name, "pid", sym, tau, z_next, ca.vertcat(e, edot), np.zeros(n), names, log_names,
                           gains.Ts, {"Kp": gains.Kp, "Ki": gains.Ki, "Kd": gains.Kd, "Ts": gains.Ts})
