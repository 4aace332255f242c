"""Simulation scenarios of Section IV: reference trajectory, initial state, payload, friction, disturbance.

A :class:`Scenario` is a frozen description of one experiment on the paper arm.  The three named
scenarios of the paper are

* ``nominal`` (Section IV.A, Fig. 4): ``q_des = 0.5 sin(pi t)`` on both joints,
  ``q(0) = [0.1, -0.1]``, ``qdot(0) = 0``, ``De = 0.5 sin(t)`` on both joints (eq. 29),
  paper friction ``F = [0.8 sign(qdot1), 0.5 sign(qdot2)]``, 10 s;
* ``payload`` (Section IV.B, first case, Fig. 6): as ``nominal`` with 2 kg added to *each* link
  mass of the plant (the controllers keep their nominal model);
* ``disturbance`` (Section IV.B, second case, Fig. 7): as ``nominal`` plus
  ``d_e(t) = [25 sin(15 t), 50 sin(15 t)]`` for ``t >= 3 s``.

Conventions
-----------
* Reference of joint ``i``: ``q_des_i(t) = offset_i + sum_k a_k sin(omega_k t + phi_k)``, with its
  exact derivatives ``qdot_des`` and ``qddot_des``.
* Disturbance ``De(t) = sum_terms w(t) * amplitude * g(t)`` with the window
  ``w(t) = 1`` for ``start <= t < end`` (``end`` optional: open-ended), else 0, and
  ``g(t) = sin(omega t + phase)`` (``kind = "sin"``, absolute time as in the paper's
  ``25 sin(15 t)``) or ``g = 1`` (``kind = "constant"``).  ``De`` enters eq. (1) on the
  right-hand side as ``tau - De``.
* User scenarios come from TOML files (see :func:`load_scenario`), accepted wherever a scenario
  name is (:func:`get_scenario`).
"""
from __future__ import annotations

import math
import reprlib
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from symbolic import paper_data as paper
from symbolic.bounds import check_name_length
from symbolic.model import robot
from symbolic.errors import ConfigError, check_c_name, check_choice, is_c_name

from fnnsmc_cg.registry import Registry
from fnnsmc_cg.sim.effects import (EFFECT_TABLES, Actuation, JointLimits, ModelErrorSpec, Sensing, effects_from_dict,
                                   effects_to_dict)
from fnnsmc_cg.robot_formats import ROBOTS, RobotSpec, is_robot_file, resolve_robot, robot_spec_of

if sys.version_info >= (3, 11):  # pragma: no cover - version switch
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "SineTerm",
    "JointReference",
    "DisturbanceTerm",
    "Scenario",
    "SCENARIOS",
    "SCENARIO_NAMES",
    "PAPER_SCENARIOS",
    "nominal",
    "sine",
    "payload",
    "disturbance",
    "get_scenario",
    "load_scenario",
    "scenario_from_dict",
    "MAX_MAGNITUDE",
    "MAX_TERMS",
    "MAX_TOML_BYTES",
]

_DISTURBANCE_KINDS = ("sin", "constant")
_FRICTION_MODELS = ("sign", "tanh", "none")

#: Largest magnitude of any number of a scenario, in its unit (rad or m, rad/s, N m, kg, s).  Far
#: above any arm's values (1e6 rad/s is 300 times the Nyquist rate pi/Ts at Ts = 1 ms), and low
#: enough that every derived quantity stays finite: the reference acceleration sum a w^2 of
#: MAX_TERMS terms is at most 100 * 1e6 * 1e12 = 1e20, far inside the float range (1.8e308).
MAX_MAGNITUDE = 1e6
#: Most sine terms of one joint's reference, and most ``[[disturbance]]`` terms of a scenario.
#: Each term is evaluated at every RK4 stage of every sample and compiled into the closed loop, so
#: the cost grows linearly with the count: 3,000 disturbance terms took 56 s and 934 MB for 1 s of
#: simulation (issue 13); measured here for 1 s of PID (2 cores, shared), 1 term / 100 terms:
#: backend c (compile included) 0.96 s / 1.77 s, backend vm 0.08 s / 0.26 s.  The cap keeps a
#: scenario within about twice the cost of the paper's; a richer signal belongs in a lookup table.
MAX_TERMS = 100
#: Largest scenario TOML file [bytes] (the biggest legal scenario, 64 joints with MAX_TERMS terms
#: each, is about 0.5 MB).
MAX_TOML_BYTES = 1 << 20

_SHOW = reprlib.Repr()
_SHOW.maxlevel, _SHOW.maxstring, _SHOW.maxother, _SHOW.maxlong, _SHOW.maxlist = 3, 60, 60, 40, 6


def _show(value) -> str:
    """A short repr for messages: nesting, long strings and 400-digit integers cut."""
    try:
        return _SHOW.repr(value)
    except (ValueError, RecursionError):  # an integer past Python's digit limit, a cycle of containers
        return f"<{type(value).__name__}>"


def _real(name: str, value, *, minimum: float | None = None, strict: bool = False,
          bound: float = MAX_MAGNITUDE) -> float:
    """A finite real scalar (bools rejected) of magnitude <= ``bound``, optionally bounded below."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{name}: expected a real number, got {_show(value)}")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond the float range
        v = None
    if v is not None and not math.isfinite(v):
        raise ConfigError(f"{name}: expected a finite number, got {_show(value)}")
    if v is None or not abs(v) <= bound:
        raise ConfigError(f"{name}: expected a number of magnitude <= {bound:g} (the limit of every scenario "
                          f"number, MAX_MAGNITUDE), got {_show(value)}")
    if minimum is not None:
        if strict and not v > minimum:
            raise ConfigError(f"{name}: expected a number > {minimum:g}, got {_show(value)}")
        if not strict and not v >= minimum:
            raise ConfigError(f"{name}: expected a number >= {minimum:g}, got {_show(value)}")
    return v


def _real_vector(name: str, value, n: int | None = None, *, minimum: float | None = None) -> tuple:
    """A tuple of finite reals of length ``n`` (when given); a scalar is not broadcast."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ConfigError(f"{name}: expected a list of numbers, got {_show(value)}")
    if n is not None and len(value) != n:
        raise ConfigError(f"{name}: expected {n} entries (one per joint), got {len(value)}")
    vals = tuple(_real(f"{name}[{i}]", v, minimum=minimum) for i, v in enumerate(value))
    if n is not None and len(vals) != n:
        raise ConfigError(f"{name}: expected {n} entries (one per joint), got {len(vals)}")
    if not vals:
        raise ConfigError(f"{name}: expected at least one entry, got an empty list")
    return vals


@dataclass(frozen=True)
class SineTerm:
    """One sinusoid ``amplitude * sin(omega * t + phase)`` of a reference.

    Attributes
    ----------
    amplitude : float
        [rad].
    omega : float
        Angular frequency [rad/s] (any sign; 0 gives a constant ``amplitude * sin(phase)``).
    phase : float
        [rad].
    """

    amplitude: float
    omega: float
    phase: float = 0.0

    def __post_init__(self):
        for f in ("amplitude", "omega", "phase"):
            object.__setattr__(self, f, _real(f"SineTerm.{f}", getattr(self, f)))


@dataclass(frozen=True)
class JointReference:
    """Reference of one joint: ``q_des(t) = offset + sum_k a_k sin(omega_k t + phi_k)``.

    Attributes
    ----------
    offset : float
        Constant part [rad].
    terms : tuple of SineTerm
        The sinusoids (may be empty: a constant set point).
    """

    offset: float = 0.0
    terms: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "offset", _real("JointReference.offset", self.offset))
        terms = tuple(self.terms)
        if len(terms) > MAX_TERMS:
            raise ConfigError(f"JointReference.terms: expected at most {MAX_TERMS} sine terms (MAX_TERMS), "
                              f"got {len(terms)}")
        for i, term in enumerate(terms):
            if not isinstance(term, SineTerm):
                raise ConfigError(f"JointReference.terms[{i}]: expected a SineTerm, got {type(term).__name__}")
        object.__setattr__(self, "terms", terms)


@dataclass(frozen=True)
class DisturbanceTerm:
    """One additive term of the disturbance ``De(t)`` of eq. (1).

    ``De_term(t) = amplitude * g(t)`` for ``start <= t < end`` (0 outside), with
    ``g(t) = sin(omega t + phase)`` for ``kind = "sin"`` and ``g = 1`` for ``kind = "constant"``.

    Attributes
    ----------
    amplitude : tuple of float
        Per joint [N m].
    omega : float
        Angular frequency [rad/s] (ignored by ``"constant"``).
    phase : float
        [rad] (ignored by ``"constant"``).
    start : float
        Switch-on time [s], >= 0.
    end : float or None
        Switch-off time [s], > ``start``; None: never switched off.
    kind : {"sin", "constant"}
    """

    amplitude: tuple
    omega: float = 0.0
    phase: float = 0.0
    start: float = 0.0
    end: float | None = None
    kind: str = "sin"

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _real_vector("DisturbanceTerm.amplitude", self.amplitude))
        object.__setattr__(self, "omega", _real("DisturbanceTerm.omega", self.omega))
        object.__setattr__(self, "phase", _real("DisturbanceTerm.phase", self.phase))
        object.__setattr__(self, "start", _real("DisturbanceTerm.start", self.start, minimum=0.0))
        if self.end is not None:
            end = _real("DisturbanceTerm.end", self.end)
            if not end > self.start:
                raise ConfigError(f"DisturbanceTerm.end: expected a time > start = {self.start:g} s, got {end:g}")
            object.__setattr__(self, "end", end)
        check_choice("DisturbanceTerm.kind", self.kind, _DISTURBANCE_KINDS, ConfigError)


@dataclass(frozen=True, eq=True)
class Scenario:
    """One closed-loop experiment on the paper arm (Section IV).

    Attributes
    ----------
    name : str
        C identifier; prefix of the Function names (``<name>_reference``, ``<name>_disturbance``).
    q0 : tuple of float
        Initial joint positions [rad], shape (n,).
    qdot0 : tuple of float
        Initial joint velocities [rad/s], shape (n,).
    reference : tuple of JointReference
        One per joint.
    duration : float
        Simulated time [s], > 0 (default 10 s, the length of Figs. 4, 6, 7).
    payload : float
        Mass added to *each* link mass of the plant [kg], >= 0 (the controllers are not told);
        the paper arm only (Section IV.B).
    coulomb : tuple of float or None
        Coulomb friction levels of the plant per joint [N m], >= 0 (paper: 0.8, 0.5).  None (the
        default): the paper's for the paper arm, the robot's own friction for another ``robot``.
    viscous : tuple of float or None
        Viscous friction coefficients of the plant per joint [N m s/rad], >= 0 (default zeros when
        ``coulomb`` is given or the arm is the paper's).
    friction_model : {"sign", "tanh", "none"} or None
        Shape of the Coulomb term (default ``sign``, the paper's, when friction is given).
    robot : str, RobotSpec, RobotModel or None
        The plant's arm: None for the paper arm (Table I), else a registered robot name or the
        path of a robot file (.toml) or URDF (.urdf) (:func:`fnnsmc_cg.robot_formats.resolve_robot`), a
        :class:`~fnnsmc_cg.robot_formats.RobotSpec` (a file with a URDF's root/tip), or a RobotModel.
        Kept as the spec it came from (:func:`canonical_robot`), so that :meth:`to_toml` writes it.
    tool_mass : float
        A point mass at the flange (the last body) of a chain-built ``robot`` [kg], >= 0 (the
        controllers are not told).
    tool_com : tuple of 3 float
        Its position in the last body's frame [m].
    sensing, actuation, model_error, limits : optional
        The sensing, actuation, model-error and joint-limit settings (:mod:`fnnsmc_cg.sim.effects`:
        :class:`~fnnsmc_cg.sim.effects.Sensing`, ``Actuation``, ``ModelErrorSpec``, ``JointLimits``);
        None: the ideal loop, the robot description's limits.
    disturbances : tuple of DisturbanceTerm
        Summed into ``De(t)``; each amplitude has n entries.
    description : str
        Free text for reports.
    """

    name: str
    q0: tuple
    qdot0: tuple
    reference: tuple
    duration: float = paper.DURATION
    payload: float = 0.0
    coulomb: tuple | None = None
    viscous: tuple | None = None
    friction_model: str | None = None
    disturbances: tuple = ()
    description: str = ""
    robot: Any = None
    tool_mass: float = 0.0
    tool_com: tuple = (0.0, 0.0, 0.0)
    sensing: Sensing | None = None
    actuation: Actuation | None = None
    model_error: ModelErrorSpec | None = None
    limits: JointLimits | None = None

    def __post_init__(self):
        check_c_name("name", self.name, ConfigError)
        check_name_length("name", self.name, ConfigError)
        q0 = _real_vector("q0", self.q0)
        n = len(q0)
        object.__setattr__(self, "q0", q0)
        object.__setattr__(self, "qdot0", _real_vector("qdot0", self.qdot0, n))
        ref = tuple(self.reference)
        if len(ref) != n:
            raise ConfigError(f"reference: expected {n} joint references (one per joint), got {len(ref)}")
        for i, r in enumerate(ref):
            if not isinstance(r, JointReference):
                raise ConfigError(f"reference[{i}]: expected a JointReference, got {type(r).__name__}")
        object.__setattr__(self, "reference", ref)
        object.__setattr__(self, "duration", _real("duration", self.duration, minimum=0.0, strict=True))
        object.__setattr__(self, "payload", _real("payload", self.payload, minimum=0.0))
        object.__setattr__(self, "robot", canonical_robot(self.robot))
        if self.robot is not None and not isinstance(self.robot, (str, RobotSpec, robot.RobotModel)):
            raise ConfigError(f"robot: expected a robot name, a robot/URDF file path or a RobotModel, "
                              f"got {type(self.robot).__name__}")
        if self.robot is not None and self.payload != 0.0:
            raise ConfigError(f"payload: the per-link payload (Section IV.B) is for the paper arm; for the robot "
                              f"{self.robot_name!r} use tool_payload (a mass at the flange), got {self.payload:g} kg")
        object.__setattr__(self, "tool_mass", _real("tool_payload.mass", self.tool_mass, minimum=0.0))
        object.__setattr__(self, "tool_com", _real_vector("tool_payload.com", self.tool_com, 3))
        if self.robot is None and self.tool_mass != 0.0:
            raise ConfigError("tool_payload: the paper arm has no flange frame; use payload (kg per link) or "
                              "name a robot")
        given = (self.coulomb, self.viscous, self.friction_model) != (None, None, None)
        if given or self.robot is None:  # the paper's friction by default on the paper arm
            default_c = robot.PAPER_COULOMB if self.robot is None and n == len(robot.PAPER_COULOMB) else (0.0,) * n
            coulomb = default_c if self.coulomb is None else self.coulomb
            object.__setattr__(self, "coulomb", _real_vector("coulomb", coulomb, n, minimum=0.0))
            viscous = (0.0,) * n if self.viscous is None else self.viscous
            object.__setattr__(self, "viscous", _real_vector("viscous", viscous, n, minimum=0.0))
            object.__setattr__(self, "friction_model", self.friction_model or "sign")
            check_choice("friction_model", self.friction_model, _FRICTION_MODELS, ConfigError)
        dist = tuple(self.disturbances)
        if len(dist) > MAX_TERMS:
            raise ConfigError(f"disturbances: expected at most {MAX_TERMS} terms (MAX_TERMS), got {len(dist)}")
        for i, d in enumerate(dist):
            if not isinstance(d, DisturbanceTerm):
                raise ConfigError(f"disturbances[{i}]: expected a DisturbanceTerm, got {type(d).__name__}")
            if len(d.amplitude) != n:
                raise ConfigError(f"disturbances[{i}].amplitude: expected {n} entries (one per joint), "
                                  f"got {len(d.amplitude)}")
        object.__setattr__(self, "disturbances", dist)
        if not isinstance(self.description, str):
            raise ConfigError(f"description: expected a string, got {_show(self.description)}")
        _check_effects(self, n)

    @property
    def robot_name(self) -> str:
        """The arm's name for messages and reports (``"paper_arm"`` for the paper arm).

        Returns
        -------
        str
            The robot's name.
        """
        if self.robot is None:
            return "paper_arm"
        if isinstance(self.robot, RobotSpec):
            return resolve_robot(self.robot).name
        return self.robot.name if isinstance(self.robot, robot.RobotModel) else str(self.robot)

    @property
    def n(self) -> int:
        """Number of joints.

        Returns
        -------
        int
            ``len(q0)``.
        """
        return len(self.q0)

    @property
    def x0(self) -> np.ndarray:
        """Initial plant state ``[q0; qdot0]``, shape (2n,).

        Returns
        -------
        numpy.ndarray, shape (2n,)
            Joint positions [rad] then velocities [rad/s] (a new array each call).
        """
        return np.array(self.q0 + self.qdot0, dtype=float)

    # -- the plant ---------------------------------------------------------------------------
    def plant(self) -> robot.RobotModel:
        """The plant of eq. (1): the scenario's arm with its payload and friction.

        Returns
        -------
        symbolic.model.robot.RobotModel
            Without ``robot``: :func:`symbolic.model.robot.paper_arm` (Section IV.A, derived model) with
            ``payload`` [kg] added to each link mass (named ``paper_arm`` or ``paper_arm_payload``)
            and this scenario's Coulomb [N m] / viscous [N m s/rad] friction of the chosen
            ``friction_model``.  With ``robot``: that arm (:func:`fnnsmc_cg.robot_formats.resolve_robot`),
            with the tool payload at its flange and the scenario's friction if it gives one.

        Raises
        ------
        ConfigError
            The scenario's joint count is not the arm's.
        ModelError
            The robot cannot be built, or has no chain for a tool payload.
        """
        if self.robot is not None:
            arm = resolve_robot(self.robot)
            if arm.n != self.n:
                raise ConfigError(f"q0: the robot {arm.name!r} has {arm.n} joints, the scenario {self.name!r} "
                                  f"has {self.n}")
            if self.tool_mass > 0.0:
                arm = arm.with_tool_payload(self.tool_mass, self.tool_com)
            if self.coulomb is not None:
                arm = arm.with_friction(robot.Friction(self.coulomb, self.viscous, self.friction_model))
            return _with_model_error(self, arm)
        if self.n != 2:
            raise ConfigError(f"q0: the paper arm has 2 joints, the scenario {self.name!r} has {self.n}; "
                              "pass plant= to simulate() for other arms")
        name = "paper_arm" if self.payload == 0.0 else "paper_arm_payload"
        arm = robot.paper_arm(self.payload, name=name)
        return _with_model_error(self, arm.with_friction(robot.Friction(self.coulomb, self.viscous,
                                                                        self.friction_model)))

    # -- reference -----------------------------------------------------------------------------
    def reference_function(self) -> ca.Function:
        """casadi.Function ``<name>_reference: (t) -> (q_des, qdot_des, qddot_des)``, each (n, 1).

        Returns
        -------
        casadi.Function
            SX Function of the scalar time ``t`` [s] giving ``q_des`` [rad], ``qdot_des`` [rad/s]
            and ``qddot_des`` [rad/s^2] (exact derivatives of the sine sums), each (n, 1).
        """
        t = ca.SX.sym("t")
        qd, qdd, qddd = [], [], []
        for r in self.reference:
            p, v, a = ca.SX(r.offset), ca.SX(0), ca.SX(0)
            for term in r.terms:
                arg = term.omega * t + term.phase
                p = p + term.amplitude * ca.sin(arg)
                v = v + term.amplitude * term.omega * ca.cos(arg)
                a = a - term.amplitude * term.omega ** 2 * ca.sin(arg)
            qd.append(p)
            qdd.append(v)
            qddd.append(a)
        return ca.Function(f"{self.name}_reference", [t], [ca.vertcat(*qd), ca.vertcat(*qdd), ca.vertcat(*qddd)],
                           ["t"], ["q_des", "qdot_des", "qddot_des"])

    def reference_numpy(self, t) -> tuple:
        """NumPy equivalent of :meth:`reference_function`.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time [s].

        Returns
        -------
        (q_des, qdot_des, qddot_des) : tuple of numpy.ndarray
            Each of shape (n,) for a scalar ``t``, (N, n) for a vector.
        """
        tt = np.asarray(t, dtype=float)
        pos, vel, acc = [], [], []
        for r in self.reference:
            p = np.full(tt.shape, r.offset)
            v = np.zeros(tt.shape)
            a = np.zeros(tt.shape)
            for term in r.terms:
                arg = term.omega * tt + term.phase
                p = p + term.amplitude * np.sin(arg)
                v = v + term.amplitude * term.omega * np.cos(arg)
                a = a - term.amplitude * term.omega ** 2 * np.sin(arg)
            pos.append(p)
            vel.append(v)
            acc.append(a)
        return tuple(np.stack(x, axis=-1) for x in (pos, vel, acc))

    # -- disturbance ---------------------------------------------------------------------------
    def disturbance_function(self) -> ca.Function:
        """casadi.Function ``<name>_disturbance: (t) -> (De)``, De of shape (n, 1) [N m].

        De enters eq. (1) as ``tau - De`` (eq. (29) for the paper's ``0.5 sin(t)``).

        Returns
        -------
        casadi.Function
            SX Function of the scalar time ``t`` [s] giving the sum of the windowed terms,
            ``De`` of shape (n, 1) [N m].
        """
        t = ca.SX.sym("t")
        de = ca.SX.zeros(self.n, 1)
        for d in self.disturbances:
            window = t >= d.start
            if d.end is not None:
                window = window * (t < d.end)
            g = ca.sin(d.omega * t + d.phase) if d.kind == "sin" else ca.SX(1)
            de = de + ca.DM(d.amplitude) * (window * g)
        return ca.Function(f"{self.name}_disturbance", [t], [de], ["t"], ["De"])

    def disturbance_numpy(self, t) -> np.ndarray:
        """NumPy equivalent of :meth:`disturbance_function`: shape (n,) for scalar ``t``, (N, n) else.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time [s].

        Returns
        -------
        numpy.ndarray
            ``De`` [N m], shape (n,) for a scalar ``t``, (N, n) for a vector.
        """
        tt = np.asarray(t, dtype=float)
        de = np.zeros(tt.shape + (self.n,))
        for d in self.disturbances:
            window = (tt >= d.start).astype(float)
            if d.end is not None:
                window = window * (tt < d.end)
            g = np.sin(d.omega * tt + d.phase) if d.kind == "sin" else np.ones(tt.shape)
            de = de + (window * g)[..., None] * np.asarray(d.amplitude)
        return de

    # -- serialisation -----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The scenario as plain data, in the layout of the TOML file (inverse of :func:`scenario_from_dict`).

        Returns
        -------
        dict
            Keys ``name``, ``description``, ``duration``, ``q0``, ``qdot0``, ``payload``,
            ``robot`` (when set: :func:`robot_value`), ``tool_payload`` (table, when its mass is > 0), ``friction``
            (table, unless the robot's own), ``reference`` (list of tables) and ``disturbance``
            (list of tables), then the ``sensing``, ``actuation``, ``model_error``, ``limits`` tables
            that are set (:func:`fnnsmc_cg.sim.effects.effects_to_dict`), holding only str, float,
            int, bool, list and dict values.
        """
        out: dict[str, Any] = {"name": self.name, "description": self.description, "duration": self.duration,
                               "q0": list(self.q0), "qdot0": list(self.qdot0), "payload": self.payload}
        if self.robot is not None:
            out["robot"] = robot_value(self.robot)
        if self.tool_mass > 0.0:
            out["tool_payload"] = {"mass": self.tool_mass, "com": list(self.tool_com)}
        if self.coulomb is not None:
            out["friction"] = {"coulomb": list(self.coulomb), "viscous": list(self.viscous),
                               "model": self.friction_model}
        out |= {"reference": [{"offset": r.offset,
                                              "terms": [{"amplitude": s.amplitude, "omega": s.omega, "phase": s.phase}
                                                        for s in r.terms]} for r in self.reference],
                "disturbance": []}
        for d in self.disturbances:
            item = {"kind": d.kind, "amplitude": list(d.amplitude), "omega": d.omega, "phase": d.phase,
                    "start": d.start}
            if d.end is not None:
                item["end"] = d.end
            out["disturbance"].append(item)
        out |= effects_to_dict(self)
        return out

    def to_toml(self) -> str:
        """The scenario as TOML text that :func:`load_scenario` reads back to an equal Scenario.

        Returns
        -------
        str
            TOML text of :meth:`to_dict` (floats written with their shortest round-trip repr),
            ending in a newline; the robot as the name or file (absolute path, with ``root``/``tip``
            as ``robot = {file = ..., tip = ...}``) it was made from.

        Raises
        ------
        ConfigError
            The scenario's robot is a RobotModel built in code (no name or file to write).
        """
        d = self.to_dict()
        if isinstance(self.robot, robot.RobotModel):
            raise ConfigError(f"robot: the scenario {self.name!r} runs on a RobotModel built in code "
                              f"({self.robot.name!r}), which no file names; give the scenario a robot name or file "
                              "(resolve_robot) to write it as TOML")
        lines = [f"name = {_toml_value(d['name'])}", f"description = {_toml_value(d['description'])}",
                 f"duration = {_toml_value(d['duration'])}", f"q0 = {_toml_value(d['q0'])}",
                 f"qdot0 = {_toml_value(d['qdot0'])}", f"payload = {_toml_value(d['payload'])}"]
        if "robot" in d:
            rv = d["robot"]
            lines.append(f"robot = {_toml_inline(rv) if isinstance(rv, Mapping) else _toml_value(rv)}")
        for table in ("tool_payload", "friction"):
            if table in d:
                lines += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in d[table].items()]
        for r in d["reference"]:
            lines += ["", "[[reference]]", f"offset = {_toml_value(r['offset'])}",
                      "terms = [" + ", ".join(_toml_inline(s) for s in r["terms"]) + "]"]
        for item in d["disturbance"]:
            lines += ["", "[[disturbance]]"] + [f"{k} = {_toml_value(v)}" for k, v in item.items()]
        lines += _effect_toml_lines(d)
        return "\n".join(lines) + "\n"

    def with_duration(self, duration: float) -> "Scenario":
        """A copy with another duration [s].

        Parameters
        ----------
        duration : float
            The new simulated time [s], > 0.

        Returns
        -------
        Scenario
            Equal to this one except for ``duration``.

        Raises
        ------
        ConfigError
            ``duration`` is not a finite number > 0.
        """
        return replace(self, duration=duration)


def _toml_value(v) -> str:
    if isinstance(v, str):  # a TOML basic string: backslash, quote and every control character escaped
        return '"' + "".join(_TOML_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7f else c)
                             for c in v) + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)  # shortest repr: round-trips exactly
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


#: Characters of a TOML basic string written as escapes (other control characters become \uXXXX; a tab stays).
_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\r": "\\r", "\t": "\t"}


def _toml_inline(d: Mapping) -> str:
    return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in d.items()) + "}"


# ---------------------------------------------------------------------------------------------
# the robot a scenario names, as written (issue 22: to_toml writes what the loader reads)

def canonical_robot(value):
    """The robot of a scenario as the spec it was made from.

    A model that :func:`fnnsmc_cg.robot_formats.resolve_robot` returned becomes its spec (a
    registered name or a :class:`~fnnsmc_cg.robot_formats.RobotSpec`), a robot file path a
    RobotSpec of its absolute path; a registered name, a RobotModel built in code and anything
    else (checked by :class:`Scenario`) are kept.  So two scenarios on the same robot are equal
    however the robot was given, and :meth:`Scenario.to_toml` can write it.

    Parameters
    ----------
    value : str, path-like, RobotSpec, RobotModel or None
        The robot as given to a scenario.

    Returns
    -------
    str, RobotSpec, RobotModel or None
        The spec the robot was made from, or ``value`` itself.
    """
    if isinstance(value, robot.RobotModel):
        spec = robot_spec_of(value)
        return value if spec is None else spec
    if isinstance(value, RobotSpec):
        return RobotSpec(str(Path(value.source).resolve()), value.root, value.tip)
    if isinstance(value, str) and value not in ROBOTS and is_robot_file(value):
        return RobotSpec(str(Path(value).resolve()))
    return value


def robot_value(value):
    """A scenario's robot as the value of the TOML key ``robot``.

    A name, a path, or ``{file, root, tip}`` (a RobotModel built in code: its name, for reports only).

    Parameters
    ----------
    value : str, RobotSpec, RobotModel or None
        The scenario's robot (:func:`canonical_robot`).

    Returns
    -------
    str, dict or None
        What ``robot =`` holds in the scenario's TOML.
    """
    if isinstance(value, RobotSpec):
        return value.to_toml_value()
    if isinstance(value, robot.RobotModel):
        return value.name
    return value


def _robot_key(spec, base_dir):
    """``robot = "name" | "file" | {file = "...", root = "...", tip = "..."}`` -> str or RobotSpec
    (a file's path relative to ``base_dir``)."""
    if isinstance(spec, Mapping):
        _check_keys("robot", spec, ("file", "root", "tip"), ("file",))
        for key in ("file", "root", "tip"):
            if key in spec and (not isinstance(spec[key], str) or not spec[key]):
                raise ConfigError(f"robot.{key}: expected a non-empty string, got {_show(spec[key])}")
        if not is_robot_file(spec["file"]):
            raise ConfigError(f"robot.file: expected a path to a robot file, got {_show(spec['file'])}")
        path = Path(spec["file"]) if base_dir is None else Path(base_dir) / spec["file"]
        return RobotSpec(str(path.resolve()), spec.get("root"), spec.get("tip"))
    if not isinstance(spec, str) or not spec:
        raise ConfigError(f"robot: expected a robot name, a .toml/.urdf path or a table {{file, root, tip}}, "
                          f"got {_show(spec)}")
    if spec not in ROBOTS and is_robot_file(spec):      # a file: its absolute path, from base_dir
        return RobotSpec(str((Path(spec) if base_dir is None else Path(base_dir) / spec).resolve()))
    return spec


#: How deep ``base`` may chain (a file whose base is a file whose base ...).
MAX_BASE_DEPTH = 8
#: Tables merged key by key with the base's (other keys, and arrays of tables, replace the base's).
_MERGED_TABLES = ("friction", "tool_payload")


def with_base(data: Mapping, *, base_dir=None, _seen: tuple = ()) -> dict:
    """A scenario table with ``base = "NAME" | "FILE.toml"`` resolved: the base scenario's table
    (:meth:`Scenario.to_dict`, on the table's ``robot`` when it names one) overridden by this
    table's keys.

    Every key replaces the base's, except the tables ``friction`` and ``tool_payload`` (merged key
    by key); ``reference`` and ``disturbance`` (arrays of tables) replace the base's whole; the
    base's ``name`` is not inherited (the file's, or its stem).  A base file is read relative to
    ``base_dir`` and may have a base of its own, :data:`MAX_BASE_DEPTH` deep, without a cycle.

    Parameters
    ----------
    data : mapping
        The parsed scenario TOML.
    base_dir : str or path-like, optional
        The scenario file's directory.
    _seen : tuple
        Internal: the bases already visited on the way here (the cycle and depth checks); leave empty.

    Returns
    -------
    dict
        ``data`` without ``base``, filled in from the base (a copy of ``data`` when it has none).

    Raises
    ------
    ConfigError
        ``base`` not a string, an unknown name or missing file (naming ``base``), a cycle or a chain
        deeper than :data:`MAX_BASE_DEPTH`, a base whose joints the robot does not have.
    """
    data = dict(data)
    if "base" not in data:
        return data
    base = data.pop("base")
    if not isinstance(base, str) or not base:
        raise ConfigError(f"base: expected a scenario name ({', '.join(SCENARIO_NAMES)}) or a .toml path, "
                          f"got {_show(base)}")
    robot_spec = _robot_key(data["robot"], base_dir) if "robot" in data else None
    if base in SCENARIOS:
        try:
            base_sc = get_scenario(base, robot=robot_spec)
        except (ConfigError, robot_errors()) as err:
            raise ConfigError(f"base: {err}") from None
        base_data = base_sc.to_dict()
    else:
        path = Path(base) if base_dir is None else Path(base_dir) / base
        if path.suffix.lower() != ".toml" or not path.is_file():
            raise ConfigError(f"base: expected one of {', '.join(SCENARIO_NAMES)} or an existing .toml scenario "
                              f"file, got {base!r}")
        key = str(path.resolve())
        if key in _seen:
            raise ConfigError(f"base: {base!r} is its own base (a cycle through {', '.join(_seen)})")
        if len(_seen) >= MAX_BASE_DEPTH:
            raise ConfigError(f"base: expected a chain of at most {MAX_BASE_DEPTH} base files (MAX_BASE_DEPTH)")
        base_data = with_base(_read_toml(path), base_dir=path.parent, _seen=_seen + (key,))
        if "robot" in base_data and "robot" not in data:        # the base file's robot, relative to its directory
            spec = _robot_key(base_data["robot"], path.parent)
            base_data["robot"] = robot_value(canonical_robot(spec))
    base_data.pop("name", None)
    out = dict(base_data)
    for k, v in data.items():
        if k in _MERGED_TABLES and isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    if robot_spec is not None:
        out["robot"] = data["robot"]
    return out


def robot_errors():
    """The error class a robot that cannot be built raises (:class:`symbolic.errors.ModelError`)."""
    from symbolic.errors import ModelError
    return ModelError


# ---------------------------------------------------------------------------------------------
# the paper's scenarios

def _paper_reference() -> tuple:
    # Section IV.A: q_d(t) = [0.5 sin(pi t), 0.5 sin(pi t)]
    term = SineTerm(paper.REFERENCE_AMPLITUDE, paper.REFERENCE_OMEGA, 0.0)
    return tuple(JointReference(0.0, (term,)) for _ in paper.Q0)


#: eq. (29): D_e1 = D_e2 = 0.5 sin(t), from t = 0 on.
_PAPER_DE = DisturbanceTerm(amplitude=paper.DE_AMPLITUDE, omega=paper.DE_OMEGA, phase=0.0, start=0.0, end=None,
                            kind="sin")
#: Section IV.B, second case: + [25, 50] sin(15 t) from t = 3 s.
_PAPER_EXTRA = DisturbanceTerm(amplitude=paper.EXTRA_AMPLITUDE, omega=paper.EXTRA_OMEGA, phase=0.0,
                               start=paper.EXTRA_START, end=None, kind="sin")


def nominal(duration: float = paper.DURATION) -> Scenario:
    """Section IV.A (Fig. 4): the simulation case.

    Parameters
    ----------
    duration : float
        Simulated time [s], > 0; default 10 s.

    Returns
    -------
    Scenario
        Named ``"nominal"``: ``q_des = 0.5 sin(pi t)`` on both joints, ``q(0) = [0.1, -0.1]`` rad,
        ``qdot(0) = 0``, the paper's sign friction and ``De = 0.5 sin(t)`` on both joints (eq. (29)).

    Raises
    ------
    ConfigError
        ``duration`` is not a finite number > 0.
    """
    return Scenario(name="nominal", q0=paper.Q0, qdot0=paper.QDOT0, reference=_paper_reference(),
                    duration=duration, payload=0.0, disturbances=(_PAPER_DE,),
                    description="Section IV.A: q_des = 0.5 sin(pi t), De = 0.5 sin(t), paper friction")


def payload(duration: float = paper.DURATION) -> Scenario:
    """Section IV.B, first case (Fig. 6): 2 kg added to each link mass of the plant.

    Parameters
    ----------
    duration : float
        Simulated time [s], > 0; default 10 s.

    Returns
    -------
    Scenario
        Named ``"payload"``: ``q_des = 0.5 sin(pi t)`` on both joints, ``q(0) = [0.1, -0.1]`` rad,
        ``qdot(0) = 0``, the paper's sign friction, ``De = 0.5 sin(t)`` (eq. (29)) and ``payload = 2`` kg (the
        controllers keep their nominal model).

    Raises
    ------
    ConfigError
        ``duration`` is not a finite number > 0.
    """
    return Scenario(name="payload", q0=paper.Q0, qdot0=paper.QDOT0, reference=_paper_reference(),
                    duration=duration, payload=paper.PAYLOAD, disturbances=(_PAPER_DE,),
                    description="Section IV.B case 1: as nominal, each link mass + 2 kg")


def disturbance(duration: float = paper.DURATION) -> Scenario:
    """Section IV.B, second case (Fig. 7): ``+[25 sin(15 t), 50 sin(15 t)]`` for ``t >= 3 s``.

    Parameters
    ----------
    duration : float
        Simulated time [s], > 0; default 10 s.

    Returns
    -------
    Scenario
        Named ``"disturbance"``: ``q_des = 0.5 sin(pi t)`` on both joints, ``q(0) = [0.1, -0.1]`` rad,
        ``qdot(0) = 0``, the paper's sign friction, ``De = 0.5 sin(t)`` (eq. (29)) plus
        ``[25, 50] sin(15 t)`` N m from ``t = 3`` s on.

    Raises
    ------
    ConfigError
        ``duration`` is not a finite number > 0.
    """
    return Scenario(name="disturbance", q0=paper.Q0, qdot0=paper.QDOT0, reference=_paper_reference(),
                    duration=duration, payload=0.0, disturbances=(_PAPER_DE, _PAPER_EXTRA),
                    description="Section IV.B case 2: as nominal plus [25, 50] sin(15 t) from t = 3 s")


#: ASSUMPTION: the ``sine`` scenario for any arm (not the paper's): amplitude [rad or m] of each
#: joint's reference (at most a quarter of the joint's range when the robot file gives limits) ...
SINE_AMPLITUDE = 0.3
#: ... the angular frequency of joint i is SINE_OMEGA + SINE_OMEGA_STEP * i [rad/s] (joints not in step) ...
SINE_OMEGA = 1.0
SINE_OMEGA_STEP = 0.25
#: ... and the initial error of every joint [rad or m] (at most a tenth of the range).
SINE_Q0_ERROR = 0.05


def sine(duration: float = paper.DURATION, robot_spec=None) -> Scenario:
    """A tracking case for any arm: ``q_des_i = c_i + a_i sin(w_i t)`` about the middle of each joint's range.

    ``c_i`` is the middle of the joint's limits when the robot gives them (else 0), ``a_i =
    min(SINE_AMPLITUDE, range/4)``, ``w_i = SINE_OMEGA + SINE_OMEGA_STEP i``; the arm starts at rest
    ``min(SINE_Q0_ERROR, range/10)`` off the reference; the robot's own friction; no disturbance.

    Parameters
    ----------
    duration : float
        Simulated time [s], > 0.
    robot_spec : str, path or RobotModel, optional
        The arm (:func:`fnnsmc_cg.robot_formats.resolve_robot`); default the paper arm.

    Returns
    -------
    Scenario
        Named ``"sine"``.

    Raises
    ------
    ConfigError, ModelError
        Bad duration; a robot that cannot be built.
    """
    arm = resolve_robot("paper" if robot_spec is None else robot_spec)
    lo = np.full(arm.n, -np.inf) if arm.q_min is None else np.asarray(arm.q_min, float)
    hi = np.full(arm.n, np.inf) if arm.q_max is None else np.asarray(arm.q_max, float)
    span = hi - lo
    finite = np.isfinite(span)
    centre = np.where(finite, (np.where(finite, lo, 0.0) + np.where(finite, hi, 0.0)) / 2, 0.0)
    amp = np.minimum(SINE_AMPLITUDE, np.where(np.isfinite(span), span / 4, np.inf))
    err = np.minimum(SINE_Q0_ERROR, np.where(np.isfinite(span), span / 10, np.inf))
    refs = tuple(JointReference(float(centre[i]), (SineTerm(float(amp[i]), SINE_OMEGA + SINE_OMEGA_STEP * i, 0.0),))
                 for i in range(arm.n))
    q0 = tuple(float(centre[i] + (err[i] if i % 2 == 0 else -err[i])) for i in range(arm.n))
    return Scenario(name="sine", q0=q0, qdot0=(0.0,) * arm.n, reference=refs, duration=duration,
                    robot=None if robot_spec is None else arm,
                    description=f"any arm: q_des_i = c_i + a_i sin(w_i t) about mid-range, on {arm.name}")


#: The named scenarios (``--scenario NAME``); each builder takes ``duration``.
SCENARIOS = Registry("scenario")
SCENARIOS.register("nominal", "nominal", nominal, "Sec. IV.A: q_des = 0.5 sin(pi t), De = 0.5 sin t")
SCENARIOS.register("payload", "+2 kg payload", payload, "Sec. IV.B case 1: each link mass + 2 kg")
SCENARIOS.register("disturbance", "disturbance", disturbance, "Sec. IV.B case 2: + [25, 50] sin(15 t) from t = 3 s")
SCENARIOS.register("sine", "sine (any arm)", sine, "any arm: a sine about the middle of each joint's range")
SCENARIO_NAMES = SCENARIOS.names()
#: The paper's own scenarios (two joints, the paper arm).
PAPER_SCENARIOS = ("nominal", "payload", "disturbance")


# ---------------------------------------------------------------------------------------------
# TOML

_TOP_KEYS = ("name", "description", "duration", "q0", "qdot0", "payload", "robot", "tool_payload", "friction",
             "reference", "disturbance", "base") + EFFECT_TABLES
_TOOL_KEYS = ("mass", "com")
_FRICTION_KEYS = ("coulomb", "viscous", "model")
_REFERENCE_KEYS = ("offset", "terms")
_TERM_KEYS = ("amplitude", "omega", "phase")
_DIST_KEYS = ("kind", "amplitude", "omega", "phase", "start", "end")
_REQUIRED_TOP = ("q0", "reference")


def _check_keys(where: str, table, allowed: Sequence[str], required: Sequence[str] = ()) -> None:
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where or 'scenario'}: expected a table, got {_show(table)}")
    for key in table:
        if key not in allowed:
            raise ConfigError(f"{where + '.' if where else ''}{key}: unknown key (expected one of {', '.join(allowed)})")
    for key in required:
        if key not in table:
            raise ConfigError(f"{where + '.' if where else ''}{key}: missing required key")


def _list_of_tables(where: str, value) -> list:
    if not isinstance(value, list):
        raise ConfigError(f"{where}: expected an array of tables, got {_show(value)}")
    return value


def scenario_from_dict(data: Mapping, *, default_name: str = "user", base_dir=None) -> Scenario:
    """Build a :class:`Scenario` from plain data in the TOML layout, validating every field.

    Layout (all lengths n = number of joints; only ``q0`` and ``reference`` are required)::

        name = "my_case"            # C identifier (default: the file stem)
        description = "..."
        base = "sine"               # optional: start from a named scenario (or a .toml file
                                    # relative to this one) and override its keys (with_base)
        duration = 10.0             # s, > 0
        q0 = [0.1, -0.1]            # rad
        qdot0 = [0.0, 0.0]          # rad/s (default zeros)
        payload = 0.0               # kg added to each link mass, >= 0 (the paper arm only)
        robot = "ur5"               # optional: a robot name, or a .toml/.urdf path relative to
                                    # this file (default: the paper arm), or a URDF's chain:
                                    # robot = {file = "z1.urdf", root = "link00", tip = "link06"}
        [tool_payload]              # optional, with robot: a point mass at the flange
        mass = 0.5                  # kg, >= 0
        com = [0.0, 0.0, 0.05]      # m, in the last body's frame
        [friction]                  # default: the paper's sign friction 0.8, 0.5 (paper arm),
                                    # the robot's own friction (robot)
        coulomb = [0.8, 0.5]        # N m, >= 0
        viscous = [0.0, 0.0]        # N m s/rad, >= 0
        model = "sign"              # sign | tanh | none
        [[reference]]               # one table per joint
        offset = 0.0                # rad
        terms = [{amplitude = 0.5, omega = 3.141592653589793, phase = 0.0}]
        [sensing] [actuation] [model_error] [limits]   # optional: see fnnsmc_cg.sim.effects
        [[disturbance]]             # zero or more terms, summed
        kind = "sin"                # sin | constant
        amplitude = [0.5, 0.5]      # N m, per joint
        omega = 1.0                 # rad/s
        phase = 0.0                 # rad
        start = 0.0                 # s
        end = 5.0                   # s, optional

    Parameters
    ----------
    data : mapping
        The parsed TOML (or :meth:`Scenario.to_dict` output) in the layout above.
    default_name : str
        Scenario name when ``data`` has no ``name`` key; a C identifier (default ``"user"``).
    base_dir : str or path-like, optional
        Directory a relative ``robot`` path is taken from (the scenario file's); default the
        current directory.

    Returns
    -------
    Scenario
        The validated scenario (defaults filled in).

    Raises
    ------
    ConfigError
        Naming the offending key (``reference[1].terms[0].omega: ...``): unknown keys, missing
        required keys, wrong types or shapes, non-finite numbers or numbers of magnitude above
        :data:`MAX_MAGNITUDE`, more than :data:`MAX_TERMS` sine terms of a joint or
        ``[[disturbance]]`` terms, negative payload or friction, non-positive duration,
        ``end <= start``, unknown ``kind`` or friction ``model``.
    """
    _check_keys("", data, _TOP_KEYS)
    data = with_base(data, base_dir=base_dir)         # base = "sine": the named scenario, overridden
    _check_keys("", data, _TOP_KEYS, _REQUIRED_TOP)
    name = data.get("name", default_name)
    check_c_name("name", name, ConfigError)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"description: expected a string, got {_show(description)}")
    q0 = _real_vector("q0", data["q0"])
    n = len(q0)
    qdot0 = _real_vector("qdot0", data.get("qdot0", [0.0] * n), n)
    duration = _real("duration", data.get("duration", paper.DURATION), minimum=0.0, strict=True)
    pay = _real("payload", data.get("payload", 0.0), minimum=0.0)
    arm, tool_mass, tool_com = _robot_entry(data, n, base_dir, q0)

    coulomb, viscous, model = _friction_table(data, n, paper_arm=arm is None)
    refs = _reference_tables(data["reference"], n)
    dists = _disturbance_tables(data.get("disturbance", []), n)
    return Scenario(name=name, q0=q0, qdot0=qdot0, reference=refs, duration=duration, payload=pay,
                    coulomb=coulomb, viscous=viscous, friction_model=model, disturbances=dists,
                    description=description, robot=arm, tool_mass=tool_mass, tool_com=tool_com,
                    **effects_from_dict(data, n))


def _friction_table(data: Mapping, n: int, *, paper_arm: bool) -> tuple:
    """``(coulomb, viscous, model)`` of ``[friction]``; all None (the robot's own) when a robot is named
    and the table is absent, the paper's sign friction by default on the paper arm."""
    if "friction" not in data and not paper_arm:
        return None, None, None
    fr = data.get("friction", {})
    _check_keys("friction", fr, _FRICTION_KEYS)
    default_c = robot.PAPER_COULOMB if n == 2 and paper_arm else (0.0,) * n
    coulomb = _real_vector("friction.coulomb", fr.get("coulomb", list(default_c)), n, minimum=0.0)
    viscous = _real_vector("friction.viscous", fr.get("viscous", [0.0] * n), n, minimum=0.0)
    model = fr.get("model", "sign")
    check_choice("friction.model", model, _FRICTION_MODELS, ConfigError)
    return coulomb, viscous, model


def _reference_tables(raw, n: int) -> tuple:
    """The ``[[reference]]`` tables, one per joint, as JointReferences."""
    refs_raw = _list_of_tables("reference", raw)
    if len(refs_raw) != n:
        raise ConfigError(f"reference: expected {n} [[reference]] tables (one per joint, like q0), got {len(refs_raw)}")
    refs = []
    for i, r in enumerate(refs_raw):
        where = f"reference[{i}]"
        _check_keys(where, r, _REFERENCE_KEYS)
        offset = _real(f"{where}.offset", r.get("offset", 0.0))
        terms = []
        raw_terms = _list_of_tables(f"{where}.terms", r.get("terms", []))
        if len(raw_terms) > MAX_TERMS:
            raise ConfigError(f"{where}.terms: expected at most {MAX_TERMS} sine terms (MAX_TERMS: each is "
                              f"evaluated at every integration stage), got {len(raw_terms)}")
        for k, s in enumerate(raw_terms):
            tw = f"{where}.terms[{k}]"
            _check_keys(tw, s, _TERM_KEYS, ("amplitude", "omega"))
            terms.append(SineTerm(_real(f"{tw}.amplitude", s["amplitude"]), _real(f"{tw}.omega", s["omega"]),
                                  _real(f"{tw}.phase", s.get("phase", 0.0))))
        refs.append(JointReference(offset, tuple(terms)))
    return tuple(refs)


def _disturbance_tables(raw, n: int) -> tuple:
    """The ``[[disturbance]]`` tables as DisturbanceTerms (amplitudes of n entries)."""
    dists = []
    raw = _list_of_tables("disturbance", raw)
    if len(raw) > MAX_TERMS:
        raise ConfigError(f"disturbance: expected at most {MAX_TERMS} [[disturbance]] terms (MAX_TERMS: each is "
                          f"evaluated at every integration stage), got {len(raw)}")
    for i, d in enumerate(raw):
        where = f"disturbance[{i}]"
        _check_keys(where, d, _DIST_KEYS, ("amplitude",))
        kind = d.get("kind", "sin")
        if kind not in _DISTURBANCE_KINDS:
            raise ConfigError(f"{where}.kind: expected one of {', '.join(_DISTURBANCE_KINDS)}, got {_show(kind)}")
        amp = _real_vector(f"{where}.amplitude", d["amplitude"], n)
        start = _real(f"{where}.start", d.get("start", 0.0), minimum=0.0)
        end = d.get("end")
        if end is not None:
            end = _real(f"{where}.end", end)
            if not end > start:
                raise ConfigError(f"{where}.end: expected a time > start = {start:g} s, got {end:g}")
        dists.append(DisturbanceTerm(amplitude=amp, omega=_real(f"{where}.omega", d.get("omega", 0.0)),
                                     phase=_real(f"{where}.phase", d.get("phase", 0.0)), start=start, end=end,
                                     kind=kind))
    return tuple(dists)


def _robot_entry(data: Mapping, n: int, base_dir, q0: tuple = ()) -> tuple:
    """``(robot, tool mass, tool com)`` of a scenario table; the robot is resolved now, so a wrong
    joint count, or a ``q0`` outside the arm's joint limits, is reported against ``q0`` before any
    work is done."""
    tool = data.get("tool_payload", {})
    _check_keys("tool_payload", tool, _TOOL_KEYS, ("mass",) if "tool_payload" in data else ())
    tool_mass = _real("tool_payload.mass", tool.get("mass", 0.0), minimum=0.0)
    tool_com = _real_vector("tool_payload.com", tool.get("com", [0.0, 0.0, 0.0]), 3)
    spec = data.get("robot")
    if spec is None:
        return None, tool_mass, tool_com
    spec = _robot_key(spec, base_dir)
    arm = resolve_robot(spec, base_dir=base_dir)
    if arm.n != n:
        raise ConfigError(f"q0: expected {arm.n} entries (the robot {arm.name!r} has {arm.n} joints), got {n}")
    for i, q in enumerate(q0):
        lo = -math.inf if arm.q_min is None else arm.q_min[i]
        hi = math.inf if arm.q_max is None else arm.q_max[i]
        if not lo <= q <= hi:
            raise ConfigError(f"q0[{i}]: expected a position within the joint limits [{lo:g}, {hi:g}] of the robot "
                              f"{arm.name!r}, got {q:g}")
    return canonical_robot(spec), tool_mass, tool_com


def load_scenario(path) -> Scenario:
    """Read a user scenario from a TOML file (layout: :func:`scenario_from_dict`).

    Parameters
    ----------
    path : str or path-like
        The TOML file (UTF-8).  Its stem is the default name when the file has no ``name``
        key and the stem is a C identifier (else ``"user"``).

    Returns
    -------
    Scenario
        The validated scenario.

    Raises
    ------
    ConfigError
        The file does not exist, is larger than :data:`MAX_TOML_BYTES`, is not valid TOML or
        nests too deeply (message names the file), or a field is invalid (message names the
        file and the key).
    """
    p = Path(path)
    data = _read_toml(p)
    stem = p.stem if is_c_name(p.stem) else "user"
    try:
        return scenario_from_dict(data, default_name=stem, base_dir=p.parent)
    except ConfigError as err:
        raise ConfigError(f"{err} (in {p})") from None


def _read_toml(p: Path) -> dict:
    """The parsed scenario TOML at ``p`` (the checks of :func:`load_scenario`: exists, size, TOML, UTF-8)."""
    if not p.is_file():
        raise ConfigError(f"scenario: TOML file {str(p)!r} does not exist (or is not a file)")
    size = p.stat().st_size
    if size > MAX_TOML_BYTES:
        raise ConfigError(f"scenario: {str(p)!r} has {size} bytes; a scenario file has at most "
                          f"{MAX_TOML_BYTES} (MAX_TOML_BYTES)")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"scenario: {str(p)!r} is not valid TOML: {err}") from None
    except RecursionError:
        raise ConfigError(f"scenario: {str(p)!r}: arrays or tables nested too deeply for the TOML parser "
                          "(a scenario nests at most 3 levels)") from None
    except UnicodeDecodeError as err:
        raise ConfigError(f"scenario: {str(p)!r} is not UTF-8 text, so not a TOML file ({err.reason} at byte "
                          f"{err.start})") from None
    except OSError as err:
        raise ConfigError(f"scenario: cannot read {str(p)!r}: {err.strerror or err}") from None
    except ValueError as err:  # an integer past Python's 4300-digit conversion limit
        raise ConfigError(f"scenario: {str(p)!r} is not a valid scenario TOML: {str(err).split(':')[0]}") from None
    return data


def get_scenario(name_or_path, duration: float | None = None, robot=None) -> Scenario:
    """A scenario by name (``nominal``, ``payload``, ``disturbance``), from a TOML path, or as given.

    Parameters
    ----------
    name_or_path : Scenario, str or os.PathLike
        A Scenario is returned as is; a string that is one of :data:`SCENARIO_NAMES` gives that
        scenario; anything else is read as a TOML file.
    duration : float, optional
        Override of the scenario's duration [s], > 0.
    robot : str, path-like or RobotModel, optional
        The arm (``--robot``): :func:`fnnsmc_cg.robot_formats.resolve_robot`.  The paper's scenarios
        take a 2-joint arm; ``sine`` any arm; a TOML scenario that names its own robot must name
        the same.

    Returns
    -------
    Scenario
        The named, loaded or given scenario, with ``duration`` and ``robot`` applied if given.

    Raises
    ------
    ConfigError
        Unknown name / missing file / invalid TOML content / bad duration.
    """
    if isinstance(name_or_path, Scenario):
        sc = name_or_path
    elif isinstance(name_or_path, str) and name_or_path == "sine":
        sc = sine(robot_spec=robot)
    elif isinstance(name_or_path, str) and name_or_path in SCENARIOS:
        sc = SCENARIOS.build(name_or_path)
    elif isinstance(name_or_path, (str, Path)):
        p = Path(name_or_path)
        if p.suffix.lower() != ".toml" and not p.exists():
            raise ConfigError(f"scenario: expected one of {', '.join(SCENARIO_NAMES)} or a path to a TOML file, "
                              f"got {str(name_or_path)!r}")
        sc = load_scenario(p)
    else:
        raise ConfigError(f"scenario: expected a Scenario, a name or a TOML path, got {type(name_or_path).__name__}")
    if robot is not None and not (isinstance(name_or_path, str) and name_or_path == "sine"):
        sc = _with_robot(sc, robot)
    if duration is not None:
        sc = sc.with_duration(_real("duration", duration, minimum=0.0, strict=True))
    return sc


def same_dynamics(a: "robot.RobotModel", b: "robot.RobotModel") -> bool:
    """Whether two models of one name are one robot: the same joint count, limits and forward
    dynamics (bit for bit at fixed test points, friction included).

    Parameters
    ----------
    a, b : RobotModel
        One model.
        The other model.

    Returns
    -------
    bool
        True when the two cannot be told apart at the test points.
    """
    if a.n != b.n or any(getattr(a, k) != getattr(b, k) for k in ("q_min", "q_max", "qdot_max", "tau_max")):
        return False
    n = a.n
    for k in range(3):
        q = [0.3 * (k + 1) * (-1) ** i + 0.1 * i for i in range(n)]
        qdot = [0.5 - 0.2 * k + 0.05 * i for i in range(n)]
        tau = [1.0 + k - 0.3 * i for i in range(n)]
        if not np.array_equal(a.eval_forward(q, qdot, tau), b.eval_forward(q, qdot, tau)):
            return False
    return True


def _with_robot(sc: Scenario, spec) -> Scenario:
    """``sc`` on the arm ``spec`` (``--robot``), checked against the scenario's joint count."""
    arm = resolve_robot(spec)
    if sc.robot is not None:
        own = sc.robot if isinstance(sc.robot, robot.RobotModel) else resolve_robot(sc.robot)
        if own.name != arm.name or own.n != arm.n:    # (a URDF's chains to two tips share the model name)
            raise ConfigError(f"robot: the scenario {sc.name!r} names the robot {own.name!r}; --robot gave {arm.name!r}")
        if own is not arm and not same_dynamics(own, arm):
            raise ConfigError(f"robot: the scenario {sc.name!r} and --robot name two different robots that are both "
                              f"{arm.name!r} as C names (names are made C names by replacing other characters with "
                              f"'_'); rename one of them")
        return sc
    if arm.n != sc.n:
        hint = " (the paper's scenarios are for its 2-joint arm: use --scenario sine or a TOML file)" \
            if sc.name in PAPER_SCENARIOS else ""
        raise ConfigError(f"scenario: {sc.name!r} has {sc.n} joints, the robot {arm.name!r} has {arm.n}{hint}")
    if sc.payload != 0.0:
        raise ConfigError(f"scenario: {sc.name!r} adds {sc.payload:g} kg to each link of the paper arm; it cannot be "
                          f"run on the robot {arm.name!r}")
    # the paper's friction belongs to the paper arm: another arm keeps its own
    paper_friction = sc.coulomb == robot.PAPER_COULOMB and not any(sc.viscous) and sc.friction_model == "sign"
    fr = dict(coulomb=None, viscous=None, friction_model=None) if paper_friction else {}
    return replace(sc, robot=arm, **fr)


# ---------------------------------------------------------------------------------------------
# sensing, actuation, model error, joint limits (fnnsmc_cg.sim.effects)

_EFFECT_TYPES = {"sensing": Sensing, "actuation": Actuation, "model_error": ModelErrorSpec, "limits": JointLimits}


def _check_effects(sc: "Scenario", n: int) -> None:
    """The effect settings of a Scenario: of their type, with n joints."""
    for key, typ in _EFFECT_TYPES.items():
        v = getattr(sc, key)
        if v is None:
            continue
        if not isinstance(v, typ):
            raise ConfigError(f"{key}: expected a {typ.__name__} (fnnsmc_cg.sim.effects) or None, got {type(v).__name__}")
        if getattr(v, "n", n) != n:
            raise ConfigError(f"{key}: expected settings for {n} joints, got {v.n}")


def _with_model_error(sc: "Scenario", arm):
    """``arm`` with the scenario's ``[model_error]`` (:func:`symbolic.model.mismatch.with_model_error`)."""
    if sc.model_error is None:
        return arm
    from symbolic.model.mismatch import with_model_error
    from symbolic.errors import ModelError

    me = sc.model_error
    try:
        return with_model_error(arm, me.inertial, me.friction, me.seed)
    except ModelError as err:
        raise ConfigError(str(err)) from None


def _effect_toml_lines(d: dict) -> list:
    """The TOML lines of the effect tables of :meth:`Scenario.to_dict`."""
    lines = []
    for table in EFFECT_TABLES:
        if table in d:
            lines += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in d[table].items()]
    return lines
