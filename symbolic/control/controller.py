"""The one controller step signature, and the PID baseline as its simplest instance.

Every controller is a discrete-time step at sample time ``Ts``::

    step(t, q, qdot, q_des, qdot_des, qddot_des, state, params) -> (tau, state_next, log)

``state`` is a flat vector (integrators, adaptive parameters, ...) whose layout is given by
``Controller.state_names``; ``log`` is a flat vector of logged signals named by
``Controller.log_names``; ``params`` is the flat vector of run-time parameters (every gain, limit
and the sample time) named by ``Controller.param_names``, with the defaults ``Controller.p0`` and
the valid ranges ``Controller.param_lo`` / ``param_hi`` (:meth:`Controller.check_params`).  The
step is a ``casadi.Function`` named ``<name>_step`` with exactly those input and output names, so
the symbolic Function, the compiled C and a NumPy reference can be swapped for each other; call it
through :func:`step_call` (it passes ``p0`` when no parameters are given).

A controller builder declares its parameters with a :class:`ParamBuilder`: each ``add`` returns the
SX symbol the step's expressions use, and records the default, the range, the name and the
group's meaning and unit (``meaning=(text, unit)``), which the C header of a bundle prints
(:attr:`Controller.param_meanings`; a group without one stops the bundle writer).  The builder
also says which nominal-model terms its torque feeds forward (:attr:`Controller.feedforward`), so
that no other module keeps a list of controller kinds.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import math

import casadi as ca
import numpy as np

from symbolic.model.rnea import NOMINAL_FORMS, RNEA_MIN_JOINTS, resolve_nominal
from symbolic.errors import (ConfigError, ModelError, check_c_name, check_choice, check_finite, check_instance,
                             check_scalar, check_vector)

__all__ = ["TS_MAX", 
    "STEP_INPUTS",
    "STEP_OUTPUTS",
    "NOMINAL_FORMS",
    "RNEA_MIN_JOINTS",
    "resolve_nominal",
    "Controller",
    "StepSymbols",
    "step_symbols",
    "ParamBuilder",
    "TS_MEANING",
    "UNDOCUMENTED",
    "FNN_INPUT_UNIT",
    "FEEDFORWARD_TERMS",
    "check_meaning",
    "SafetyLimits",
    "SafetySymbols",
    "SafetyTerms",
    "pairwise_sumsqr",
    "STATE_CHECK_RTOL",
    "SAFETY_MEANINGS",
    "declare_safety",
    "safety_layer",
    "clamp",
    "is_finite",
    "make_controller",
    "step_call",
    "PIDGains",
    "pid_controller",
]

STEP_INPUTS = ("t", "q", "qdot", "q_des", "qdot_des", "qddot_des", "state", "params")
STEP_OUTPUTS = ("tau", "state_next", "log")
#: Meaning and unit of the sample time ``Ts``, the parameter every step declares.
TS_MEANING = ("sample time", "s")
#: The explicit "no meaning" of a parameter group (``ParamBuilder.add(..., meaning=UNDOCUMENTED)``):
#: the C header prints only its range and default.  Used only by the groups that had no meaning
#: before the meanings moved onto the controllers (AF's ``gamma``, ``theta_max``, ``T_f``; the
#: FNN-SMC's and SMC's ``robust_gain``, ``alpha_delta``, ``alpha_rho``), so that their headers stay
#: byte-identical; a group declared without any ``meaning`` stops the bundle writer instead.
UNDOCUMENTED = ("", "")
#: A unit placeholder: the bundle writer replaces it by the unit of the controller's FNN inputs
#: (``rad/s`` for ``s``).
FNN_INPUT_UNIT = "unit of the FNN input"
#: The nominal-model terms a torque can feed forward (:attr:`Controller.feedforward`).
FEEDFORWARD_TERMS = ("M_R", "C_R", "G_R", "F_R")


def check_meaning(name: str, meaning) -> tuple:
    """Check the ``(meaning, unit)`` pair of a parameter group.

    Parameters
    ----------
    name : str
        The group (for the message).
    meaning : tuple of (str, str)
        A non-empty text and a non-empty unit (``"1"`` when dimensionless), or :data:`UNDOCUMENTED`.

    Returns
    -------
    tuple of (str, str)
        ``meaning`` as a tuple ``(text, unit)``.

    Raises
    ------
    ConfigError
        Not a pair of strings, or one of them empty while the other is not.
    """
    if (not isinstance(meaning, (tuple, list)) or len(meaning) != 2
            or not all(isinstance(x, str) for x in meaning)):
        raise ConfigError(f"{name}: expected its meaning as a pair (text, unit) of strings, got {meaning!r}")
    text, unit = meaning
    if bool(text.strip()) != bool(unit.strip()):
        raise ConfigError(f"{name}: expected a meaning with its unit ('1' when dimensionless; both empty only "
                          f"for UNDOCUMENTED), got {tuple(meaning)!r}")
    for part in (text, unit):           # it is written into the C header's comments: no way out of them
        if "*/" in part or "/*" in part or any(not ch.isprintable() for ch in part):
            raise ConfigError(f"{name}: expected a meaning and unit of printable text without '*/' or '/*' (they "
                              f"are written in C comments), got {tuple(meaning)!r}")
    return (text, unit)
@dataclass(frozen=True, eq=False)
class Controller:
    """A built controller: its step Function and the metadata to use it.

    Attributes
    ----------
    name : str
        Prefix of the C symbols (``<name>_step``).
    kind : str
        The controller family: ``"pid"``, ``"fnnsmc"``, ``"af"``, ``"smc"``, ``"ct"``, or any other
        name a new builder gives (the facts of a kind beyond this object live where it is
        registered, not in lists of kinds).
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
    state_project : casadi.Function or None
        ``<name>_state_project(state, params) -> projected``: the state moved onto the bounds of
        ``state_check`` for these parameters (each bound's own projection: a clamp of an integrator
        or a box, a radial scaling of a norm ball); a state that passes ``state_check`` is returned
        bit for bit.  Applied when a parameter set is switched (the C API's ``<name>_params_apply``)
        so that lowering a bound never leaves the state outside its range.  None: the identity.
    gravity : casadi.Function or None
        ``<name>_gravity(q, params) -> tau``: the nominal model's gravity torque ``G_R(q)`` through
        the torque saturation, the fail-safe output "gravity compensation at the last good q" of a
        bundle; None for a controller without a nominal model.
    param_finite : numpy.ndarray of bool, shape (n_params,)
        True where the parameter must be finite (gains); False where +-inf is a legal value (a
        limit set to inf is off).  NaN is never valid.
    param_order : tuple of (int, int, bool)
        Cross-entry constraints ``(i, j, strict)``: ``p[i] < p[j]`` (strict) or ``p[i] <= p[j]``
        (e.g. a non-empty centre box ``delta_min[k] < delta_max[k]``, AF's ``Ts <= T_f``).
    param_meanings : mapping of str to (str, str)
        Parameter group (:meth:`param_groups`) -> ``(meaning, unit)`` as its builder declared it
        (``ParamBuilder.add(..., meaning=...)``), printed in the C header of a bundle;
        :data:`UNDOCUMENTED` is an explicit "none".  A group missing here stops the bundle writer
        (:meth:`missing_meanings`).
    feedforward : tuple of str
        The nominal-model terms (of :data:`FEEDFORWARD_TERMS`) the torque contains as feed-forward:
        ``("M_R", "C_R", "G_R", "F_R")`` for the FNN-SMC, SMC and computed torque, ``()`` for PID
        and AF.  With ``"F_R"`` the linearisation smooths the controller's friction like the plant's.
    nominal : RobotModel or None
        The nominal model the feed-forward ``M_R, C_R, G_R, F_R`` was built from, as its builder
        passed it (for example the default-gain rule's arm with a friction feed-forward dropped);
        None where the controller has no nominal model or its builder did not say (the checks then
        resolve ``params["model"]`` by name).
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
    state_project: ca.Function | None = None
    gravity: ca.Function | None = None
    param_finite: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    param_order: tuple = ()
    param_meanings: Mapping = field(default_factory=dict)
    feedforward: tuple = ()
    nominal: object = None

    @property
    def has_params(self) -> bool:
        """Whether the step takes the run-time parameter vector as its last input ``params``."""
        return "params" in self.step.name_in()

    @property
    def n_params(self) -> int:
        """Length of the run-time parameter vector."""
        return len(self.param_names)

    def param_index(self, name: str) -> int:
        """The position of the parameter ``name`` (e.g. ``"Kp[1]"``, ``"Ts"``) in ``params``.

        Parameters
        ----------
        name : str
            One of ``param_names``.

        Returns
        -------
        int
            Its index in the parameter vector (0-based).

        Raises
        ------
        ConfigError
            ``name`` is not a parameter of this controller.
        """
        try:
            return self.param_names.index(name)
        except ValueError:
            raise ConfigError(f"name: expected a parameter of {self.name} ({', '.join(self.param_groups())}), "
                              f"got {name!r}") from None

    def param_groups(self) -> tuple:
        """The parameter names with the ``[i]`` index removed, in order.

        Returns
        -------
        tuple of str
            ``("Kp", "Ki", "Kd", "Ts", "tau_max", ...)``: each group once.
        """
        out = []
        for nm in self.param_names:
            g = nm.split("[", 1)[0]
            if g not in out:
                out.append(g)
        return tuple(out)

    def missing_meanings(self) -> tuple:
        """The parameter groups whose builder declared no meaning and unit (``param_meanings``).

        Returns
        -------
        tuple of str
            Groups of :meth:`param_groups` missing from ``param_meanings``, in order (empty when
            every group has one, :data:`UNDOCUMENTED` counting as declared).
        """
        return tuple(g for g in self.param_groups() if g not in self.param_meanings)

    def param_range(self, i: int) -> str:
        """The valid range of parameter ``i`` as text.

        Parameters
        ----------
        i : int
            Index into ``param_names``.

        Returns
        -------
        str
            ``"(0, inf)"`` (a positive finite gain), ``"[0, inf]"`` (a limit, inf = off),
            ``"(-inf, inf)"`` (any finite number).
        """
        lo, hi = float(self.param_lo[i]), float(self.param_hi[i])
        fin = bool(self.param_finite[i])
        left = "(" if (self.param_lo_open[i] or (fin and lo == -math.inf)) else "["
        right = ")" if (fin and hi == math.inf) else "]"
        return f"{left}{lo:g}, {hi:g}{right}"

    def check_params(self, params) -> np.ndarray:
        """Check a run-time parameter vector against the valid ranges.

        Parameters
        ----------
        params : array-like, shape (n_params,)
            A run-time parameter vector in the order of ``param_names``.

        Returns
        -------
        numpy.ndarray, shape (n_params,)
            ``params`` as floats.

        Raises
        ------
        ConfigError
            Wrong shape, or an entry outside its range (the message names the entry, its value and
            its range), NaN, an infinite gain, or a violated cross-entry constraint
            (``param_order``).
        """
        try:
            p = np.asarray(params, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f"params: expected {self.n_params} numbers, got {type(params).__name__}") from None
        if p.ndim == 2 and 1 in p.shape:
            p = p.ravel()
        if p.shape != (self.n_params,):
            raise ConfigError(f"params: expected shape ({self.n_params},) (the parameters of {self.name}), "
                              f"got shape {p.shape}")
        for i, v in enumerate(p.tolist()):
            lo, hi = self.param_lo[i], self.param_hi[i]
            bad = (math.isnan(v) or (self.param_finite[i] and not math.isfinite(v)) or v < lo or v > hi
                   or (self.param_lo_open[i] and v == lo))
            if bad:
                raise ConfigError(f"params: {self.param_names[i]} = {v!r} is outside its valid range "
                                  f"{self.param_range(i)} ({self.name})")
        for i, j, strict in self.param_order:
            a, b = float(p[i]), float(p[j])
            if (a >= b) if strict else (a > b):
                raise ConfigError(f"params: expected {self.param_names[i]} {'<' if strict else '<='} "
                                  f"{self.param_names[j]}, got {self.param_names[i]} = {a!r} and "
                                  f"{self.param_names[j]} = {b!r} ({self.name})")
        return p

    def param_vector(self, overrides: Mapping | None = None, **kw) -> np.ndarray:
        """The default parameters ``p0`` with some entries replaced, checked.

        Parameters
        ----------
        overrides : mapping, optional
            Parameter name to value.  A name with an index (``"Kp[1]"``) sets that entry; a group
            name (``"Kp"``) sets every entry of the group from a scalar (broadcast) or a sequence
            of the group's length; a scalar parameter (``"Ts"``) is its own group.
        **kw
            More overrides by keyword (``Kp=60.0``); they are applied after ``overrides``.

        Returns
        -------
        numpy.ndarray, shape (n_params,)
            ``p0`` with the overrides applied, checked by :meth:`check_params`.

        Raises
        ------
        ConfigError
            Unknown name (the message lists the groups), a sequence of the wrong length, or a
            resulting vector outside the valid ranges (:meth:`check_params`).
        """
        if overrides is not None and not isinstance(overrides, Mapping):
            raise ConfigError(f"overrides: expected a mapping of parameter name to value, got "
                              f"{type(overrides).__name__}")
        p = np.array(self.p0, dtype=float)
        for key, value in list((overrides or {}).items()) + list(kw.items()):
            if not isinstance(key, str):
                raise ConfigError(f"overrides: expected parameter names (str), got {key!r}")
            if key in self.param_names:
                idx = [self.param_names.index(key)]
            else:
                idx = [i for i, nm in enumerate(self.param_names) if nm.startswith(key + "[")]
                if not idx:
                    raise ConfigError(f"overrides: {key!r} is not a parameter of {self.name}; expected one of "
                                      f"{', '.join(self.param_groups())} (or an entry such as "
                                      f"{self.param_names[0] if self.param_names else 'none'})")
            try:
                v = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"overrides: {key} expected a number or a sequence of numbers, got "
                                  f"{type(value).__name__}") from None
            if v.ndim == 0:
                p[idx] = float(v)
            elif v.shape == (len(idx),):
                p[idx] = v
            else:
                raise ConfigError(f"overrides: {key} expected a scalar or {len(idx)} values, got shape {v.shape}")
        return self.check_params(p)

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
            The start of the state names wanted (``"sigma["``, ``"W["``, ...).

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
            Its index in the log output (0-based).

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
        """The seven signal inputs (without ``params``)."""
        return [self.t, self.q, self.qdot, self.q_des, self.qdot_des, self.qddot_des, self.state]


#: Upper bound of the run-time sample time ``Ts`` [s] of the toolkit's controllers (``hi=TS_MAX`` where
#: they declare ``Ts``): 10 Hz is the slowest loop an arm controller of this toolkit is run at; 1.0
#: is a value typed in seconds for milliseconds, whose chatter between +-tau_max the step cannot
#: tell from a real sample time.
TS_MAX = 0.1

#: Upper bound of every gain of the toolkit's controllers (``hi=GAIN_MAX``: the FNN-SMC/SMC's
#: Lambda, Kp, Ks, P, Theta_*, gamma, robust_gain; PID's and CT's Kp, Ki, Kd; AF's Lambda, gamma,
#: theta_max), in the gain's own unit.  From what single precision bears: FLT_MAX = 3.4e38, and the
#: longest product in any step multiplies at most three gains and one signal, with a bounded
#: factor (a membership's derivative, s/||s||_eps <= 1, a width's 1/rho_min^k) besides, e.g.
#: Theta_delta * W (<= alpha_w) * s (= edot + Lambda e) * d mu/d delta, or Kp * Lambda * e:
#: (1e6)^3 gains times a signal of 1e4 is 1e22, 16 orders below FLT_MAX (room for the
#: remaining factors and the sums of n terms).  1e6 is also far above any physical gain of an arm
#: controller (the paper's largest default is AF's gamma = 5e4, the UR5's PID Ki 5.8e3), so a value
#: above it is a typo or a corrupted word.  The fuzz target of every bundle checks the consequence:
#: any parameter set inside the ranges, a valid state and plausible inputs give status 0.
GAIN_MAX = 1e6


class ParamBuilder:
    """Collects a step's run-time parameters: names, defaults, ranges and their SX symbols.

    Each :meth:`add` declares one parameter (a scalar, named ``name``) or a group (a vector, named
    ``name[i]``) and returns the SX symbol the step's expressions use in place of the number; the
    symbols stacked in order are the step's ``params`` input (:attr:`symbol`).  ``meaning=(text,
    unit)`` records what the parameter is (:attr:`meanings`, the C header's documentation).

    Examples
    --------
    >>> pb = ParamBuilder()
    >>> Kp = pb.add("Kp", (70.0, 50.0), lo=0.0, lo_open=True,   # two entries Kp[0], Kp[1]
    ...             meaning=("proportional gain", "N m/rad"))
    >>> Ts = pb.add("Ts", 1e-3, lo=0.0, lo_open=True, meaning=TS_MEANING)
    >>> pb.names
    ['Kp[0]', 'Kp[1]', 'Ts']
    >>> pb.meanings["Kp"]
    ('proportional gain', 'N m/rad')
    """

    def __init__(self):
        self.names: list = []
        self.p0: list = []
        self.lo: list = []
        self.hi: list = []
        self.lo_open: list = []
        self.finite: list = []
        self.order: list = []
        self.meanings: dict = {}
        self._syms: list = []
        self._symbol = None

    def add(self, name: str, value, *, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False,
            finite: bool = True, meaning=None) -> ca.SX:
        """Declare a parameter (scalar ``value``) or a group (1-D ``value``).

        Parameters
        ----------
        name : str
            The parameter's name (a group's entries are ``name[i]``).
        value : float or sequence of float
            The default(s) (the preset's values); a sequence makes a group even of length 1.
        lo, hi : float
            Inclusive range (may be -inf/+inf); a sample time ``Ts`` should have ``hi=TS_MAX``.
        lo_open : bool
            The lower bound is strict (``lo < p``).
        finite : bool
            The value must be finite (False: +-inf is legal, e.g. a limit that is off).
        meaning : tuple of (str, str), optional
            What the parameter is and its unit, ``("proportional gain", "N m/rad")`` (``"1"`` when
            dimensionless; :data:`FNN_INPUT_UNIT` for the unit of the FNN inputs), printed in the
            C header of a bundle; :data:`UNDOCUMENTED` for an explicit none.  None: not declared
            (simulation works, the bundle writer refuses the controller).

        Returns
        -------
        casadi.SX
            Scalar (1, 1) or (len(value), 1) symbol.

        Raises
        ------
        ConfigError
            A duplicate name, an empty group, a default outside the stated range, or a bad
            ``meaning`` (:func:`check_meaning`).
        """
        if self._symbol is not None:
            raise ConfigError(f"name: the parameters are already stacked; cannot add {name!r}")
        if any(nm == name or nm.startswith(name + "[") for nm in self.names):
            raise ConfigError(f"name: the parameter {name!r} is declared twice")
        v = np.asarray(value, dtype=float)
        if v.ndim > 1 or (v.ndim == 1 and v.size == 0):
            raise ConfigError(f"{name}: expected a scalar or a non-empty 1-D sequence, got shape {v.shape}")
        names = [name] if v.ndim == 0 else [f"{name}[{i}]" for i in range(v.size)]
        sym = ca.SX.sym(name) if v.ndim == 0 else ca.SX.sym(name, v.size)
        values = np.atleast_1d(v).tolist()
        for nm, x in zip(names, values):
            if math.isnan(x) or (finite and not math.isfinite(x)) or x < lo or x > hi or (lo_open and x == lo):
                raise ConfigError(f"{nm}: expected a value in {'(' if lo_open else '['}{lo:g}, {hi:g}], got {x!r}")
        if meaning is not None:
            self.meanings[name] = check_meaning(name, meaning)
        for nm, x in zip(names, values):
            self.names.append(nm)
            self.p0.append(x)
            self.lo.append(float(lo))
            self.hi.append(float(hi))
            self.lo_open.append(bool(lo_open))
            self.finite.append(bool(finite))
        self._syms.append(sym)
        return sym

    def require_order(self, a: str, b: str, strict: bool = True) -> None:
        """Record the constraint ``p[a] < p[b]`` (``strict``) or ``p[a] <= p[b]`` between two entries.

        Parameters
        ----------
        a, b : str
            Entry names already declared.
        strict : bool
            True for ``<``, False for ``<=``.

        Raises
        ------
        ConfigError
            Unknown name, or defaults that violate the constraint.
        """
        for nm in (a, b):
            if nm not in self.names:
                raise ConfigError(f"name: no parameter {nm!r} declared")
        i, j = self.names.index(a), self.names.index(b)
        if (self.p0[i] >= self.p0[j]) if strict else (self.p0[i] > self.p0[j]):
            raise ConfigError(f"{b}: expected {a} {'<' if strict else '<='} {b}, got {self.p0[i]!r} and {self.p0[j]!r}")
        self.order.append((i, j, bool(strict)))

    @property
    def symbol(self) -> ca.SX:
        """The ``params`` input: every declared symbol stacked, shape (n_params, 1)."""
        if self._symbol is None:
            self._symbol = ca.vertcat(*self._syms) if self._syms else ca.SX.sym("params", 0)
        return self._symbol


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
        The built controller whose ``step`` is called (its ``p0`` is the default ``params``).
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
                    params: Mapping | None = None, pb: ParamBuilder | None = None,
                    state_ok: ca.SX | None = None, feedforward: Sequence[str] = (),
                    state_project: ca.SX | None = None, gravity: ca.SX | None = None,
                    nominal=None) -> Controller:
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
        The controller state at the next sample (same order as ``state_names``).
    log : casadi.SX, shape (n_log, 1)
        The logged signals of this sample (same order as ``log_names``).
    x0 : sequence of float, shape (n_state,)
        Initial state.
    state_names, log_names : sequence of str
        Names of the state and log entries (their lengths fix n_state and n_log).
    Ts : float
        Sample time [s] (the default; the step's own is the ``"Ts"`` parameter when declared).
    params : mapping, optional
        Parameters for reports.
    pb : ParamBuilder, optional
        The run-time parameters the expressions use (None: an empty ``params`` input).
    state_ok : casadi.SX, optional
        Scalar, 1 when ``sym.state`` is in range for the parameters (the ``state_check`` Function);
        None: no state check (``state_check`` returns 1).
    feedforward : sequence of str
        The nominal-model terms the torque contains (:data:`FEEDFORWARD_TERMS`;
        :attr:`Controller.feedforward`), default none.
    state_project : casadi.SX, shape (n_state, 1), optional
        ``sym.state`` moved onto the bounds of ``state_ok`` (a function of ``sym.state`` and the
        parameters only; :attr:`Controller.state_project`); None: the identity.
    gravity : casadi.SX, shape (n, 1), optional
        The nominal gravity torque at ``sym.q`` through the saturation (a function of ``sym.q`` and
        the parameters only; :attr:`Controller.gravity`); None: no nominal model.
    nominal : RobotModel, optional
        The nominal model the feed-forward was built from (:attr:`Controller.nominal`).

    Returns
    -------
    Controller
        Its step has the inputs :data:`STEP_INPUTS` (``params`` last, default ``p0``); its
        ``param_meanings`` are those declared in ``pb``.

    Raises
    ------
    ConfigError
        Bad name, shapes of ``tau``, ``state_next``, ``log``, ``x0`` that do not match,
        expressions that use a symbol that is not an input, or a ``feedforward`` term not in
        :data:`FEEDFORWARD_TERMS`.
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
    pb = ParamBuilder() if pb is None else check_instance("pb", pb, ParamBuilder)
    if isinstance(feedforward, str):
        feedforward = (feedforward,)
    feedforward = tuple(feedforward)
    for term in feedforward:
        check_choice("feedforward", term, FEEDFORWARD_TERMS, ConfigError)
    psym = pb.symbol
    ins = sym.inputs() + [psym]
    # one node per distinct subexpression: M_R, C_R, G_R (and the RNEA passes) each build their own
    # sin/cos of the same angles (24 trig calls in the paper FNN-SMC step, 4 distinct); casadi.cse
    # merges structurally equal nodes, so every output is the same number, bit for bit
    tau, state_next, log = ca.cse([ca.SX(tau), ca.SX(state_next), ca.SX(log)])
    try:
        f = ca.Function(f"{name}_step", ins, [tau, state_next, log], list(STEP_INPUTS), list(STEP_OUTPUTS))
        ok = ca.SX(1.0) if state_ok is None else ca.SX(state_ok)
        check = ca.Function(f"{name}_state_check", [sym.state, psym], [ok], ["state", "params"], ["ok"])
        proj = ca.SX(sym.state) if state_project is None else ca.SX(state_project)
        if proj.shape != (len(state_names), 1):
            raise ConfigError(f"state_project: expected shape ({len(state_names)}, 1), got {proj.shape}")
        project = ca.Function(f"{name}_state_project", [sym.state, psym], [proj], ["state", "params"], ["projected"])
        grav = None
        if gravity is not None:
            if ca.SX(gravity).shape != (n, 1):
                raise ConfigError(f"gravity: expected shape ({n}, 1), got {ca.SX(gravity).shape}")
            grav = ca.Function(f"{name}_gravity", [sym.q, psym], [ca.SX(gravity)], ["q", "params"], ["tau"])
    except RuntimeError as err:
        raise ConfigError(f"tau, state_next, log: the step's expressions use a symbol that is not one of its "
                          f"inputs {STEP_INPUTS} ({err})") from None
    return Controller(name=name, kind=kind, n=n, Ts=float(Ts), step=f, x0=np.asarray(x0, float),
                      state_names=tuple(state_names), log_names=tuple(log_names), params=dict(params or {}),
                      param_names=tuple(pb.names), p0=np.array(pb.p0, dtype=float),
                      param_lo=np.array(pb.lo, dtype=float), param_hi=np.array(pb.hi, dtype=float),
                      param_lo_open=np.array(pb.lo_open, dtype=bool), state_check=check, state_project=project,
                      gravity=grav,
                      param_finite=np.array(pb.finite, dtype=bool), param_order=tuple(pb.order),
                      param_meanings=dict(pb.meanings), feedforward=feedforward, nominal=nominal)


# ---------------------------------------------------------------------------------------------
# the safety layer shared by every controller

#: Relative tolerance of the ``||W||_F^2 <= alpha_w^2`` state check (rounding of the projection,
#: a sum of squares and a square root, in single precision: about (N + 3) 2^-24 for N weights; 1e-4
#: covers 625 rules).
STATE_CHECK_RTOL = 1e-4


def _limit(name, value, n, default):
    if value is None:
        value = default
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        v = np.full(n, float(v))
    if v.shape != (n,) or np.any(np.isnan(v)) or np.any(v < 0):
        raise ConfigError(f"limits.{name}: expected a number >= 0 (inf = off) or {n} of them (one per joint), "
                          f"got {value!r}")
    return tuple(map(float, v))


@dataclass(frozen=True)
class SafetyLimits:
    """Defaults of the safety layer's run-time parameters (each a number >= 0 or one per joint; inf = off).

    Attributes
    ----------
    tau_max : float or tuple of float or None
        Torque limit ``|tau_i| <= tau_max_i`` [N m or N]; None: the model's ``tau_max`` when it has
        one, else inf.
    dtau_max : float or tuple of float
        Rate limit ``|tau_k - tau_{k-1}| <= dtau_max Ts`` [N m/s]; default inf (off).
    e_max : float or tuple of float
        Plausibility bound of the tracking error ``|q_des_i - q_i|`` [rad or m]: above it the
        integration and the adaptive laws are paused for that sample; default inf (off).
    int_max : float or tuple of float or None
        Bound of the controller's integrator (``sigma_max[i]`` of the FNN-SMC/SMC, ``int_e_max[i]``
        of the PID and CT) [rad or rad s]; None: ``tau_max_i / (integral gain)_i`` (the integral
        term alone at most the torque limit; inf when either is inf or the gain is 0).
    """

    tau_max: object = None
    dtau_max: object = math.inf
    e_max: object = math.inf
    int_max: object = None

    def __post_init__(self):
        for k in ("tau_max", "dtau_max", "e_max", "int_max"):
            value = getattr(self, k)
            if value is None and k in ("tau_max", "int_max"):
                continue
            try:
                v = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                v = np.full(1, np.nan)
            if v.ndim > 1 or v.size == 0 or np.any(np.isnan(v)) or np.any(v < 0) or isinstance(value, (str, bool)):
                raise ConfigError(f"limits.{k}: expected a number >= 0 (inf = off) or one per joint, got {value!r}")
            object.__setattr__(self, k, float(v) if v.ndim == 0 else tuple(map(float, v)))

    def resolve(self, n: int, model_tau_max=None, int_gain=None) -> dict:
        """The four limits as n-tuples (the defaults filled in).

        Parameters
        ----------
        n : int
            Number of joints.
        model_tau_max : sequence of float, optional
            The robot description's torque limits.
        int_gain : sequence of float, optional
            The integral gain per joint (``P`` or ``Ki``); None: the controller has no integrator.

        Returns
        -------
        dict
            ``tau_max``, ``dtau_max``, ``e_max`` and (with ``int_gain``) ``int_max``, each a tuple of n floats.

        Raises
        ------
        ConfigError
            A limit that is negative, NaN or of another length than n.
        """
        out = {"tau_max": _limit("tau_max", self.tau_max, n, math.inf if model_tau_max is None else model_tau_max),
               "dtau_max": _limit("dtau_max", self.dtau_max, n, math.inf),
               "e_max": _limit("e_max", self.e_max, n, math.inf)}
        if int_gain is not None:
            g = np.broadcast_to(np.asarray(int_gain, float), (n,))
            with np.errstate(divide="ignore", invalid="ignore"):
                dflt = np.where(g > 0, np.asarray(out["tau_max"]) / np.where(g > 0, g, 1.0), math.inf)
            out["int_max"] = _limit("int_max", self.int_max, n, dflt)
        return out


@dataclass(frozen=True, eq=False)
class SafetySymbols:
    """The safety layer's run-time parameter symbols, each (n, 1); ``int_max`` None without an integrator."""

    tau_max: ca.SX
    dtau_max: ca.SX
    e_max: ca.SX
    int_max: ca.SX | None


#: Meaning and unit of the safety layer's parameters (:func:`declare_safety`), and of the integrator
#: bounds by the names the builders give them.
SAFETY_MEANINGS = {
    "tau_max": ("torque limit |tau_i| <= tau_max[i]", "N m"),
    "dtau_max": ("rate limit |tau_i,k - tau_i,k-1| <= dtau_max[i] Ts (inf = off)", "N m/s"),
    "e_max": ("tracking-error plausibility bound: adaptation/integration paused above it", "rad"),
    "sigma_max": ("bound of the integral state |sigma_i| (anti-windup)", "rad"),
    "int_e_max": ("bound of the error integral |int_e_i| (anti-windup)", "rad s"),
}


def declare_safety(pb: ParamBuilder, limits: SafetyLimits | None, n: int, *, model_tau_max=None, int_gain=None,
                   int_name: str | None = None, int_meaning=None) -> SafetySymbols:
    """Declare ``tau_max[i]``, ``dtau_max[i]``, ``e_max[i]`` (and ``<int_name>[i]``) in ``pb``.

    Parameters
    ----------
    pb : ParamBuilder
        The step's run-time parameter builder the limits are declared on.
    limits : SafetyLimits or None
        The defaults (None: ``SafetyLimits()``, every limit from the model or off).
    n : int
        Number of joints.
    model_tau_max : sequence of float, optional
        The robot description's torque limits (the default of ``tau_max``).
    int_gain : sequence of float, optional
        The integral gain (the default integrator bound is ``tau_max / int_gain``).
    int_name : str, optional
        Name of the integrator bound (``"sigma_max"``, ``"int_e_max"``); None: no integrator.
    int_meaning : tuple of (str, str), optional
        Meaning and unit of the integrator bound (default: :data:`SAFETY_MEANINGS` of ``int_name``;
        another name without one is left undeclared, and the bundle writer refuses it).

    Returns
    -------
    SafetySymbols
        Each parameter declared with its meaning and unit (:data:`SAFETY_MEANINGS`).

    Raises
    ------
    ConfigError
        ``limits`` is not a SafetyLimits, or a bad limit.
    """
    limits = SafetyLimits() if limits is None else check_instance("limits", limits, SafetyLimits)
    vals = limits.resolve(n, model_tau_max, int_gain if int_name else None)
    syms = {k: pb.add(k, vals[k], lo=0.0, finite=False, meaning=SAFETY_MEANINGS[k])
            for k in ("tau_max", "dtau_max", "e_max")}
    if int_name and int_meaning is None:
        int_meaning = SAFETY_MEANINGS.get(int_name)
    syms["int_max"] = (pb.add(int_name, vals["int_max"], lo=0.0, finite=False, meaning=int_meaning)
                       if int_name else None)
    return SafetySymbols(**syms)


@dataclass(frozen=True, eq=False)
class SafetyTerms:
    """What :func:`safety_layer` computed (casadi.SX).

    Attributes
    ----------
    tau : (n, 1)
        The torque after the rate limit and the saturation [N m].
    sat : (n, 1)
        1 where ``tau_i`` differs from the law's torque (saturated or rate-limited; also NaN).
    glitch : scalar
        1 when some ``|e_i| > e_max_i`` or ``e_i`` is NaN (an implausible measurement or reference).
    pause : scalar
        1 when the integration and adaptation are paused this sample: ``glitch`` or any ``sat``.
    """

    tau: ca.SX
    sat: ca.SX
    glitch: ca.SX
    pause: ca.SX


def clamp(x, lo, hi):
    """``x`` limited to ``[lo, hi]`` element-wise, NaN kept (``fmin``/``fmax`` would turn NaN into a bound).

    Parameters
    ----------
    x, lo, hi : casadi.SX
        Same shape (or scalars).

    Returns
    -------
    casadi.SX
        ``hi`` where ``x > hi``, ``lo`` where ``x < lo``, else ``x`` (bit for bit).
    """
    return ca.if_else(x > hi, hi, ca.if_else(x < lo, lo, x))


def is_finite(x):
    """1 where ``x`` is finite, 0 for +-inf and NaN (``|x| < inf``; all comparisons with NaN are false).

    Parameters
    ----------
    x : casadi.SX
        Any expression (element-wise).

    Returns
    -------
    casadi.SX
        Same shape, 0/1.
    """
    return ca.fabs(x) < ca.inf


def _tree(items, op):
    """``op`` folded over ``items`` as a balanced tree (depth log2 n, not a chain of n: the C's
    dependency chain, which bounds the step's time, is short)."""
    items = list(items)
    while len(items) > 1:
        items = [op(items[i], items[i + 1]) if i + 1 < len(items) else items[i] for i in range(0, len(items), 2)]
    return items[0]


def all_true(v):
    """1 when every entry of the 0/1 column ``v`` is 1 (1 for an empty column).

    A balanced tree of ``logic_and`` (the same 0/1 as a chain, shallower).

    Parameters
    ----------
    v : casadi.SX or array_like
        A column (or anything ``casadi.vec`` flattens) of 0/1 flags.

    Returns
    -------
    casadi.SX
        Scalar 0/1.
    """
    v = ca.vec(ca.SX(v))
    if v.numel() == 0:
        return ca.SX(1.0)
    return _tree([v[i] for i in range(v.numel())], ca.logic_and)


def _any(v):
    """1 when some entry of the 0/1 column ``v`` is 1 (0 for an empty column); a balanced tree."""
    v = ca.vec(ca.SX(v))
    if v.numel() == 0:
        return ca.SX(0.0)
    return _tree([v[i] for i in range(v.numel())], ca.logic_or)


def pairwise_sumsqr(x):
    """``sum x_i^2`` over every entry of ``x``, added as a balanced tree (pairwise summation).

    ``casadi.sumsqr`` adds the squares as one chain, whose latency (one addition after the
    other) is what a step with a 50-weight FNN waits for; the tree has depth ``log2 n`` and is
    at least as accurate.  It rounds differently from the chain (a few ulps), so it is only used
    where that cannot matter: the state check's tolerance test.

    Parameters
    ----------
    x : casadi.SX
        Any shape.

    Returns
    -------
    casadi.SX
        Scalar (0 for an empty ``x``).
    """
    x = ca.vec(ca.SX(x))
    if x.numel() == 0:
        return ca.SX(0.0)
    return _tree([x[i] ** 2 for i in range(x.numel())], lambda a, b: a + b)


def safety_layer(safety: SafetySymbols, tau_raw, tau_prev, e, Ts) -> SafetyTerms:
    """The safety layer of every step: rate limit, torque saturation, and the pause flag.

    ::

        tau_r  = clamp(tau_raw, tau_prev - dtau_max Ts, tau_prev + dtau_max Ts)   (rate limit)
        tau    = clamp(tau_r, -tau_max, tau_max)                                  (saturation, last)
        sat_i  = (tau_i != tau_raw_i)
        glitch = any(not |e_i| <= e_max_i)        (|e_i| > e_max_i, or NaN)
        pause  = glitch or any(sat_i)

    The saturation comes last, so ``|tau| <= tau_max`` holds even right after ``tau_max`` was
    lowered; with every limit inf the torque is ``tau_raw`` bit for bit.  NaN is kept (:func:`clamp`).

    Parameters
    ----------
    safety : SafetySymbols
        The safety parameters' symbols (:func:`declare_safety`): ``tau_max``, ``dtau_max``, ``e_max``.
    tau_raw : casadi.SX, shape (n, 1)
        The control law's torque [N m].
    tau_prev : casadi.SX, shape (n, 1)
        The previous sample's output (state ``tau_prev[i]``, 0 at start: the rate limit ramps the
        first torque up from 0).
    e : casadi.SX, shape (n, 1)
        Tracking error ``q_des - q`` [rad].
    Ts : casadi.SX or float
        Sample time [s].

    Returns
    -------
    SafetyTerms
        The limited torque ``tau`` [N m], the per-joint ``sat`` flags and the ``pause`` flag.
    """
    step = safety.dtau_max * Ts
    tau_r = clamp(tau_raw, tau_prev - step, tau_prev + step)
    tau = clamp(tau_r, -safety.tau_max, safety.tau_max)
    sat = tau != tau_raw
    glitch = _any(ca.logic_not(ca.fabs(e) <= safety.e_max))      # NaN counts as implausible
    return SafetyTerms(tau=tau, sat=sat, glitch=glitch, pause=ca.logic_or(glitch, _any(sat)))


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


def pid_controller(gains: PIDGains, name: str = "pid", limits: SafetyLimits | None = None) -> Controller:
    """PID of Section IV.A: ``tau = Kp e + Ki int(e) + Kd edot`` with ``e = q_des - q`` (eq. 12).

    Discretisation: the integral is the state ``z`` with forward Euler ``z_{k+1} = z_k + Ts e_k``
    and ``tau_k`` uses ``z_k``; ``edot = qdot_des - qdot`` uses the measured velocity (no filter).
    The safety layer (:func:`safety_layer`) limits the torque; ``z`` is projected onto
    ``|z_i| <= int_e_max_i`` and held on a paused sample (saturation or ``|e_i| > e_max_i``).

    Parameters
    ----------
    gains : PIDGains
        Diagonal gains and sample time; ``n = len(gains.Kp)`` joints.
    name : str
        C-identifier prefix; the step is ``<name>_step``.
    limits : SafetyLimits, optional
        Defaults of the safety parameters (None: all off; ``int_e_max`` defaults to
        ``tau_max / Ki``).

    Returns
    -------
    Controller
        ``kind = "pid"``; state ``int_e[i]`` [rad s], ``tau_prev[i]`` [N m] (``x0 = 0``); log
        ``e[i]`` [rad], ``edot[i]`` [rad/s], ``sat[i]``; ``tau`` (n,) [N m]; parameters ``Kp[i],
        Ki[i], Kd[i], Ts, tau_max[i], dtau_max[i], e_max[i], int_e_max[i]``.

    Raises
    ------
    ConfigError
        ``gains`` is not a PIDGains, ``name`` is not a valid name, or bad ``limits``.
    """
    check_instance("gains", gains, PIDGains)
    n = gains.n
    sym = step_symbols(n, 2 * n)
    pb = ParamBuilder()
    Kp = pb.add("Kp", gains.Kp, lo=0.0, hi=GAIN_MAX, meaning=("proportional gain", "N m/rad"))
    Ki = pb.add("Ki", gains.Ki, lo=0.0, hi=GAIN_MAX, meaning=("integral gain", "N m/(rad s)"))
    Kd = pb.add("Kd", gains.Kd, lo=0.0, hi=GAIN_MAX, meaning=("derivative gain", "N m s/rad"))
    Ts = pb.add("Ts", gains.Ts, lo=0.0, lo_open=True, hi=TS_MAX, meaning=TS_MEANING)
    sf = declare_safety(pb, limits, n, int_gain=gains.Ki, int_name="int_e_max")
    e = sym.q_des - sym.q
    edot = sym.qdot_des - sym.qdot
    z, tau_prev = sym.state[:n], sym.state[n:]
    safe = safety_layer(sf, Kp * e + Ki * z + Kd * edot, tau_prev, e, Ts)
    z_next = ca.if_else(safe.pause, z, clamp(z + Ts * e, -sf.int_max, sf.int_max))
    names = [f"int_e[{i}]" for i in range(n)] + [f"tau_prev[{i}]" for i in range(n)]
    log_names = [f"e[{i}]" for i in range(n)] + [f"edot[{i}]" for i in range(n)] + [f"sat[{i}]" for i in range(n)]
    ok = ca.logic_and(all_true(ca.fabs(z) <= sf.int_max), all_true(is_finite(tau_prev)))
    project = ca.vertcat(clamp(z, -sf.int_max, sf.int_max), tau_prev)     # int_e onto its new bound
    return make_controller(name, "pid", sym, safe.tau, ca.vertcat(z_next, safe.tau), ca.vertcat(e, edot, safe.sat),
                           np.zeros(2 * n), names, log_names, gains.Ts,
                           {"Kp": gains.Kp, "Ki": gains.Ki, "Kd": gains.Kd, "Ts": gains.Ts}, pb, ok,
                           state_project=project)
