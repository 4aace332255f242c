"""The scenario's sensing, actuation, model-error and joint-limit settings, and what they build.

Scenario TOML tables (every per-joint key takes a list of n entries or one number for all joints;
every key optional; absent tables: the ideal loop of the paper)::

    [sensing]
    encoder = [4096, 4096]      # counts per revolution (revolute joint) or resolution in metres
                                # (prismatic joint); 0: exact position
    noise = [1e-4, 1e-4]        # standard deviation of Gaussian position noise [rad or m]
    noise_seed = 0              # seed of the noise numbers (the same numbers on every backend)
    delay = [0, 0]              # measurement delay [samples]
    velocity = "filter"         # exact | difference | filter | observer: the velocity the
                                # controller sees (an estimator runs inside the controller step,
                                # and so in the generated C bundle)
    velocity_time_constant = 0.005   # T_v [s] of "filter"
    velocity_bandwidth = 200.0       # omega_v [rad/s] of "observer"

    [actuation]
    lag = [0.002, 0.002]        # first-order actuator time constant [s]
    delay = [0, 0]              # actuator delay [samples]
    torque_step = [0.01, 0.01]  # torque quantisation step [N m]

    [model_error]               # the plant off the controller's nominal model (seeded)
    inertial = 0.1              # largest relative error of every inertial parameter
    friction = 0.2              # largest relative error of every friction coefficient
    seed = 0

    [limits]                    # default: the robot description's q_min, q_max, qdot_max
    q_min = [-2.8, -2.8]        # rad or m
    q_max = [2.8, 2.8]
    qdot_max = [3.1, 3.1]       # rad/s or m/s
    hard_stop = false           # true: a spring-damper stop beyond q_min / q_max in the plant
    stop_stiffness = [1e5, 1e5] # N m/rad (default: symbolic.control.sensing.default_stop_gains)
    stop_damping = [50, 50]     # N m s/rad

The simulator (:func:`fnnsmc_cg.sim.simulate.simulate`) builds from them the loop effects
(:class:`symbolic.control.sensing.LoopEffects`), the controller behind its velocity estimator
(:func:`symbolic.control.estimator.with_velocity_estimator`), the mismatched plant
(:func:`symbolic.model.mismatch.with_model_error`, through :meth:`Scenario.plant`) and the limits
it reports (:class:`fnnsmc_cg.sim.metrics.LimitWatch`).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from symbolic.control.estimator import VELOCITY_KINDS, with_velocity_estimator
from symbolic.control.sensing import MAX_DELAY, LoopEffects, default_stop_gains
from symbolic.errors import ConfigError

__all__ = ["scenario_controller", "with_effect_tables", "Sensing", "Actuation", "ModelErrorSpec", "JointLimits", "EFFECT_TABLES", "effects_from_dict",
           "effects_to_dict", "loop_effects", "joint_limits"]

EFFECT_TABLES = ("sensing", "actuation", "model_error", "limits")
_SENSING_KEYS = ("encoder", "noise", "noise_seed", "delay", "velocity", "velocity_time_constant",
                 "velocity_bandwidth")
_ACTUATION_KEYS = ("lag", "delay", "torque_step")
_MODEL_ERROR_KEYS = ("inertial", "friction", "seed")
_LIMIT_KEYS = ("q_min", "q_max", "qdot_max", "hard_stop", "stop_stiffness", "stop_damping")


def _num(name: str, v, *, minimum: float | None = 0.0, integer: bool = False, allow_inf: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{name}: expected a number, got {v!r}")
    f = float(v)
    if math.isnan(f) or (not allow_inf and not math.isfinite(f)):
        raise ConfigError(f"{name}: expected a finite number, got {v!r}")
    if minimum is not None and not f >= minimum:
        raise ConfigError(f"{name}: expected a number >= {minimum:g}, got {v!r}")
    if integer:
        if not f.is_integer():
            raise ConfigError(f"{name}: expected a whole number, got {v!r}")
        return int(f)
    return f


def _per_joint(name: str, v, n: int, **kw) -> tuple | None:
    if v is None:
        return None
    if isinstance(v, (list, tuple)):
        if len(v) != n:
            raise ConfigError(f"{name}: expected {n} entries (one per joint) or one number, got {len(v)}")
        return tuple(_num(f"{name}[{i}]", x, **kw) for i, x in enumerate(v))
    return (_num(name, v, **kw),) * n


@dataclass(frozen=True)
class Sensing:
    """``[sensing]``: encoder, noise, measurement delay, the velocity the controller sees (module docstring).

    ``encoder`` holds counts per revolution (revolute joints) or the resolution in metres
    (prismatic joints), 0 for an exact position; ``noise`` [rad or m]; ``delay`` [samples];
    ``velocity`` one of ``exact``, ``difference``, ``filter``, ``observer``.
    """

    n: int
    encoder: tuple | None = None
    noise: tuple | None = None
    noise_seed: int = 0
    delay: tuple | None = None
    velocity: str = "exact"
    velocity_time_constant: float | None = None
    velocity_bandwidth: float | None = None

    def __post_init__(self):
        n = self.n
        object.__setattr__(self, "encoder", _per_joint("sensing.encoder", self.encoder, n))
        object.__setattr__(self, "noise", _per_joint("sensing.noise", self.noise, n))
        object.__setattr__(self, "delay", _per_joint("sensing.delay", self.delay, n, integer=True))
        if self.delay and max(self.delay) > MAX_DELAY:
            raise ConfigError(f"sensing.delay: expected at most {MAX_DELAY} samples, got {max(self.delay)}")
        object.__setattr__(self, "noise_seed", _num("sensing.noise_seed", self.noise_seed, integer=True))
        if self.velocity not in VELOCITY_KINDS:
            raise ConfigError(f"sensing.velocity: expected one of {', '.join(VELOCITY_KINDS)}, got {self.velocity!r}")
        for key in ("velocity_time_constant", "velocity_bandwidth"):
            v = getattr(self, key)
            if v is not None:
                v = _num(f"sensing.{key}", v)
                if v <= 0:
                    raise ConfigError(f"sensing.{key}: expected a number > 0, got {v!r}")
                object.__setattr__(self, key, v)
        if self.velocity == "filter" and self.velocity_time_constant is None:
            raise ConfigError("sensing.velocity_time_constant: required (> 0 s) with velocity = \"filter\"")
        if self.velocity == "observer" and self.velocity_bandwidth is None:
            raise ConfigError("sensing.velocity_bandwidth: required (> 0 rad/s) with velocity = \"observer\"")

    @property
    def estimator_constant(self) -> float | None:
        """``T_v`` of the filter or ``omega_v`` of the observer (None otherwise)."""
        return {"filter": self.velocity_time_constant, "observer": self.velocity_bandwidth}.get(self.velocity)

    def resolution(self, joint_types: str) -> tuple:
        """The resolution per joint [rad or m]: ``2 pi / counts`` for a revolute joint, the metres as given else.

        Parameters
        ----------
        joint_types : str
            One letter per joint: ``"R"`` revolute (``encoder`` in counts per revolution), anything else
            prismatic (``encoder`` in metres).

        Returns
        -------
        tuple of float
            The quantisation step per joint [rad or m]; 0.0 for an exact joint (no encoder, or 0 counts).
        """
        if self.encoder is None:
            return (0.0,) * self.n
        return tuple(0.0 if c == 0 else (2.0 * math.pi / c if jt == "R" else c)
                     for c, jt in zip(self.encoder, joint_types))


@dataclass(frozen=True)
class Actuation:
    """``[actuation]``: first-order lag [s], delay [samples], torque quantisation step [N m], per joint."""

    n: int
    lag: tuple | None = None
    delay: tuple | None = None
    torque_step: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "lag", _per_joint("actuation.lag", self.lag, self.n))
        object.__setattr__(self, "delay", _per_joint("actuation.delay", self.delay, self.n, integer=True))
        if self.delay and max(self.delay) > MAX_DELAY:
            raise ConfigError(f"actuation.delay: expected at most {MAX_DELAY} samples, got {max(self.delay)}")
        object.__setattr__(self, "torque_step", _per_joint("actuation.torque_step", self.torque_step, self.n))


@dataclass(frozen=True)
class ModelErrorSpec:
    """``[model_error]``: largest relative errors of the plant's inertial parameters and friction, seeded."""

    inertial: float = 0.0
    friction: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for key in ("inertial", "friction"):
            v = _num(f"model_error.{key}", getattr(self, key))
            if not v < 1:
                raise ConfigError(f"model_error.{key}: expected a relative error in [0, 1), got {v!r}")
            object.__setattr__(self, key, v)
        object.__setattr__(self, "seed", _num("model_error.seed", self.seed, integer=True))


@dataclass(frozen=True)
class JointLimits:
    """``[limits]``: position and speed limits overriding the robot's, and the hard-stop model."""

    n: int
    q_min: tuple | None = None
    q_max: tuple | None = None
    qdot_max: tuple | None = None
    hard_stop: bool = False
    stop_stiffness: tuple | None = None
    stop_damping: tuple | None = None

    def __post_init__(self):
        n = self.n
        object.__setattr__(self, "q_min", _per_joint("limits.q_min", self.q_min, n, minimum=None, allow_inf=True))
        object.__setattr__(self, "q_max", _per_joint("limits.q_max", self.q_max, n, minimum=None, allow_inf=True))
        object.__setattr__(self, "qdot_max", _per_joint("limits.qdot_max", self.qdot_max, n, allow_inf=True))
        if self.q_min and self.q_max and not all(a < b for a, b in zip(self.q_min, self.q_max)):
            raise ConfigError(f"limits.q_min: expected q_min < q_max per joint, got {self.q_min} and {self.q_max}")
        if not isinstance(self.hard_stop, bool):
            raise ConfigError(f"limits.hard_stop: expected true or false, got {self.hard_stop!r}")
        for key in ("stop_stiffness", "stop_damping"):
            v = _per_joint(f"limits.{key}", getattr(self, key), n)
            if v is not None and not all(x > 0 for x in v):
                raise ConfigError(f"limits.{key}: expected numbers > 0, got {v}")
            object.__setattr__(self, key, v)


def _table(data: Mapping, key: str, allowed: tuple) -> dict | None:
    if key not in data:
        return None
    t = data[key]
    if not isinstance(t, Mapping):
        raise ConfigError(f"{key}: expected a table, got {t!r}")
    for k in t:
        if k not in allowed:
            raise ConfigError(f"{key}.{k}: unknown key (expected one of {', '.join(allowed)})")
    return dict(t)


def effects_from_dict(data: Mapping, n: int) -> dict:
    """The ``[sensing]``, ``[actuation]``, ``[model_error]``, ``[limits]`` tables of a scenario as
    Scenario fields ``{"sensing": Sensing or None, ...}`` (module docstring; ConfigError names the key).

    Parameters
    ----------
    data : mapping
        The scenario file's top-level tables (other keys are ignored); each effect table maps its
        keys to numbers or per-joint lists in the units of the module docstring.
    n : int
        The arm's joint count (per-joint lists must have that length).

    Returns
    -------
    dict
        ``{"sensing": Sensing, "actuation": Actuation, "model_error": ModelErrorSpec, "limits":
        JointLimits}``, None for a table the data lacks.

    Raises
    ------
    ConfigError
        A table that is not a table, an unknown key (named as ``table.key``), or a value its
        dataclass refuses.
    """
    out = {}
    t = _table(data, "sensing", _SENSING_KEYS)
    out["sensing"] = None if t is None else Sensing(n=n, **t)
    t = _table(data, "actuation", _ACTUATION_KEYS)
    out["actuation"] = None if t is None else Actuation(n=n, **t)
    t = _table(data, "model_error", _MODEL_ERROR_KEYS)
    out["model_error"] = None if t is None else ModelErrorSpec(**t)
    t = _table(data, "limits", _LIMIT_KEYS)
    out["limits"] = None if t is None else JointLimits(n=n, **t)
    return out


def effects_to_dict(sc) -> dict:
    """The effect tables of a scenario as plain data (the inverse of :func:`effects_from_dict`).

    Parameters
    ----------
    sc : Scenario
        A scenario (any object with the attributes of :data:`EFFECT_TABLES`, None where off).

    Returns
    -------
    dict
        Table name -> ``{key: number, bool, str or list}`` for each table that is set, with the keys left
        at None omitted (what a scenario TOML holds).
    """
    out = {}
    for key in EFFECT_TABLES:
        v = getattr(sc, key, None)
        if v is None:
            continue
        d = {}
        for f in v.__dataclass_fields__:
            val = getattr(v, f)
            if f == "n" or val is None:
                continue
            d[f] = list(val) if isinstance(val, tuple) else val
        out[key] = d
    return out


def joint_limits(sc, plant) -> tuple:
    """``(names, q_min, q_max, qdot_max)`` of the plant (the robot description's, overridden by
    ``[limits]``); a limit is ``-inf`` / ``inf`` where unknown.

    Parameters
    ----------
    sc : Scenario
        The scenario; its ``limits`` table (None: none) overrides the robot's limits list by list.
    plant : RobotModel
        The simulated arm (its chain's joint names and the limits of its description).

    Returns
    -------
    tuple
        ``names`` (tuple of str, the joints' names, ``joint1`` ... without a chain), ``q_min`` and
        ``q_max`` [rad or m] and ``qdot_max`` [rad/s or m/s], each a tuple of float per joint.
    """
    n = plant.n
    names = tuple(j.name for j in plant.chain.joints) if plant.chain is not None else \
        tuple(f"joint{i + 1}" for i in range(n))
    lim = getattr(sc, "limits", None)
    lo = (lim.q_min if lim is not None and lim.q_min else None) or plant.q_min or (-math.inf,) * n
    hi = (lim.q_max if lim is not None and lim.q_max else None) or plant.q_max or (math.inf,) * n
    vm = (lim.qdot_max if lim is not None and lim.qdot_max else None) or plant.qdot_max or (math.inf,) * n
    return names, tuple(float(v) for v in lo), tuple(float(v) for v in hi), tuple(float(v) for v in vm)


def loop_effects(sc, plant, Ts: float, n_sub: int, duration_samples: int) -> LoopEffects | None:
    """The :class:`~symbolic.control.sensing.LoopEffects` of a scenario on ``plant`` (None when all off).

    Parameters
    ----------
    sc : Scenario
        The scenario with its ``sensing``, ``actuation`` and ``limits`` tables (``model_error`` acts
        on the plant instead, :meth:`Scenario.plant`).
    plant : RobotModel
        The simulated arm (joint count and types, limits, the mass matrix for the hard stops' gains).
    Ts : float
        The controller's sample time [s].
    n_sub : int
        RK4 sub-steps of the plant per sample (the hard stop's stability warning uses ``Ts / n_sub``).
    duration_samples : int
        The run's length in samples; a sensing or actuation delay must be shorter.

    Returns
    -------
    LoopEffects or None
        The effects of the loop, or None when none is active.

    Warns
    -----
    RuntimeWarning
        A hard stop whose stiffness and damping are near RK4's stability limit at the sub-step.

    Raises
    ------
    ConfigError
        A delay not shorter than the run, or a hard stop without any position limit.
    """
    se, ac, lim = getattr(sc, "sensing", None), getattr(sc, "actuation", None), getattr(sc, "limits", None)
    n = plant.n
    jt = plant.joint_types or "R" * n
    kw = {}
    if se is not None:
        kw.update(resolution=se.resolution(jt), noise_std=se.noise, noise_seed=se.noise_seed, delay=se.delay)
        if se.delay and max(se.delay) >= duration_samples:
            raise ConfigError(f"sensing.delay: expected a delay shorter than the run ({duration_samples} samples), "
                              f"got {max(se.delay)}")
    if ac is not None:
        kw.update(actuator_lag=ac.lag, actuator_delay=ac.delay, torque_step=ac.torque_step)
        if ac.delay and max(ac.delay) >= duration_samples:
            raise ConfigError(f"actuation.delay: expected a delay shorter than the run ({duration_samples} samples), "
                              f"got {max(ac.delay)}")
    if lim is not None and lim.hard_stop:
        _, lo, hi, _ = joint_limits(sc, plant)
        if not any(math.isfinite(v) for v in lo + hi):
            raise ConfigError("limits.hard_stop: the robot has no position limits; give limits.q_min / limits.q_max")
        h = Ts / n_sub
        K, D = default_stop_gains(plant, sc.q0, h)
        Ku, Du = lim.stop_stiffness or K, lim.stop_damping or D
        # the stop's eigenvalues for the effective mass m = K0 / (0.5 / h)^2: RK4 is stable for h |lambda| <= 2.785
        for i in range(n):
            m = K[i] / (0.5 / h) ** 2
            a, b = Du[i] / m, Ku[i] / m
            disc = a * a - 4 * b
            lam = (a + math.sqrt(disc)) / 2 if disc >= 0 else math.sqrt(b)
            if h * lam > 2.0:
                warnings.warn(f"limits.stop_stiffness: joint {i + 1}'s stop has h |lambda| = {h * lam:.3g} at the RK4 "
                              f"sub-step h = {h:g} s, beyond the stable 2.785 with little margin: raise n_sub or lower "
                              f"the stiffness/damping", RuntimeWarning, stacklevel=3)
                break
        kw.update(hard_stop=True, q_min=lo, q_max=hi, stop_stiffness=Ku, stop_damping=Du)
    if se is not None and se.velocity != "exact":
        kw["delay_velocity"] = False           # the estimator in the controller ignores the plant's qdot
    fx = LoopEffects(n=n, **kw)
    return fx if fx.active else None


def scenario_controller(ctrl, sc):
    """``ctrl`` behind the velocity estimator of the scenario's ``[sensing]`` (``ctrl`` itself for the
    exact velocity): what both the simulation and the bundle run
    (:func:`symbolic.control.estimator.with_velocity_estimator`).

    Parameters
    ----------
    ctrl : Controller
        The controller as built (it reads the velocity it is given).
    sc : Scenario
        The scenario; its ``sensing.velocity`` (``exact``, ``difference``, ``filter`` with ``T_v`` [s]
        or ``observer`` with ``omega_v`` [rad/s]) picks the estimator.

    Returns
    -------
    Controller
        The controller with the estimator's state appended to its own, or ``ctrl`` itself.
    """
    se = getattr(sc, "sensing", None)
    if se is None or se.velocity == "exact":
        return ctrl
    return with_velocity_estimator(ctrl, se.velocity, se.estimator_constant)


def with_effect_tables(sc, overrides: Mapping):
    """``sc`` with ``overrides`` (``{"sensing": {key: value}, ...}``) merged into its effect tables
    (a given key wins over the scenario's); ConfigError names the bad key.

    Parameters
    ----------
    sc : Scenario
        The scenario (a frozen dataclass; it is not changed).
    overrides : mapping
        Table name (one of :data:`EFFECT_TABLES`) -> ``{key: value}`` in the units of the module
        docstring (the options of ``simulate`` and ``sweep``); empty or None: ``sc`` unchanged.

    Returns
    -------
    Scenario
        A copy of ``sc`` with the merged tables, or ``sc`` itself without overrides.

    Raises
    ------
    ConfigError
        An unknown table or key, or a value the table refuses.
    """
    from dataclasses import replace

    if not overrides:
        return sc
    tables = effects_to_dict(sc)
    for table, keys in overrides.items():
        if table not in EFFECT_TABLES:
            raise ConfigError(f"{table}: expected one of the tables {', '.join(EFFECT_TABLES)}")
        tables.setdefault(table, {}).update(keys)
    return replace(sc, **effects_from_dict(tables, sc.n))
