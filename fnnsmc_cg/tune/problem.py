"""The tuning problem as data: what is tuned, on which arm, over which scenarios (picklable).

:class:`TuneSpec` holds every setting of ``fnnsmc-cg tune`` that a worker needs to rebuild the
closed loops (robot, controller, sample time, scenarios, payload grid, horizon), and the
constraint bounds.  :func:`build_controller` builds the start controller (the default rule of
:func:`fnnsmc_cg.presets.controller_for`, which is the paper preset on the paper arm and
:mod:`fnnsmc_cg.tuning` on another arm: an improved rule plugs in there).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fnnsmc_cg.params_file import COMPENSATION, COMPENSATION_KINDS, FRICTION_FEEDFORWARD, FRICTION_FEEDFORWARD_KINDS
from symbolic.errors import ConfigError, check_choice

__all__ = ["OBJECTIVES", "DURATION", "PAYLOAD_POINTS", "CHATTER_WEIGHT", "DISK_GAIN_DB", "DISK_PHASE_DEG", "MS_MAX",
           "TS_FACTOR", "TAU_FRACTION", "SATURATION_FRACTION", "disk_alpha", "TuneSpec", "build_controller", "scenario_for",
           "FRICTION_FEEDFORWARD", "FRICTION_FEEDFORWARD_KINDS", "check_friction_choice", "COMPENSATION", "COMPENSATION_KINDS",
           "check_compensation_choice"]

#: ``--objective``: RMS tracking error over the joints [rad], the worst joint's RMS [rad], or the
#: integral of squared error [rad^2 s].
OBJECTIVES = ("rms", "rms_max", "ise")
#: Simulated time of each scenario while tuning [s] (``--duration``).
DURATION = 2.0
#: Payloads of the grid of ``--payload LO:HI`` (LO, the middle, HI).
PAYLOAD_POINTS = 3
#: Weight of the chattering term [rad]: ``objective = error + weight * mean_ij abs(tau_ij,k - tau_ij,k-1) / tau_max_j``.
CHATTER_WEIGHT = 10.0
#: The margins every operating point must keep: balanced disk margin for +-6 dB and 35 deg.
DISK_GAIN_DB = 6.0
DISK_PHASE_DEG = 35.0
#: Largest input sensitivity peak (MIMO, all loops closed).
MS_MAX = 2.0
#: Sample-time limit: the linear loop also stable at TS_FACTOR x Ts (a margin on the sampling).
TS_FACTOR = 1.5
#: A torque with ``abs(tau_j) >= TAU_FRACTION * tau_max_j`` is at its clamp.
TAU_FRACTION = 0.999
#: Torque constraint: at most this fraction of the samples of any case at the clamp.
SATURATION_FRACTION = 0.01
# The built choices and the controller kinds that have them, as parameter files record them
# (:data:`fnnsmc_cg.params_file.BUILD_OPTIONS`): the friction feed-forward of the built nominal model
# (:func:`fnnsmc_cg.tuning.nominal_model`) and the FNN-SMC / SMC law's model compensation.


def disk_alpha(gain_db: float = DISK_GAIN_DB, phase_deg: float = DISK_PHASE_DEG) -> float:
    """The smallest balanced (skew 0) disk margin ``alpha`` that guarantees both margins.

    A balanced disk of size alpha guarantees gains in ``[(1 - a/2)/(1 + a/2), (1 + a/2)/(1 - a/2)]``
    and phases up to ``2 atan(a/2)``.

    Parameters
    ----------
    gain_db : float
        Required gain margin [dB], > 0.
    phase_deg : float
        Required phase margin [deg], in (0, 180).

    Returns
    -------
    float
        ``max(alpha_gain, alpha_phase)``: 0.6646 for 6 dB and 35 deg.
    """
    g = 10 ** (gain_db / 20.0)
    a_gain = 2 * (g - 1) / (g + 1)
    a_phase = 2 * math.tan(math.radians(phase_deg) / 2)
    return max(a_gain, a_phase)


@dataclass(frozen=True)
class TuneSpec:
    """Every setting of a tune (picklable for the workers).

    Attributes
    ----------
    controller : str
        A controller of :data:`fnnsmc_cg.presets.CONTROLLERS`.
    robot : str, RobotSpec or None
        ``--robot`` (None: the paper arm).
    scenarios : tuple of str
        Scenario names or TOML paths (default ``nominal`` on the paper arm, ``sine`` on another).
    payload : (float, float) or None
        Payload range [kg] of the grid (None: each scenario's own payload).
    Ts : float or None
        Sample time [s] (None: the controller's).
    n_sub : int or None
        RK4 sub-steps per sample (None: the simulator's default).
    duration : float
        Simulated time per scenario [s].
    objective : {"rms", "rms_max", "ise"}
    chatter_weight : float
        [rad], >= 0 (:data:`CHATTER_WEIGHT`).
    max_chatter : float or None
        Chattering at most this times the start's (None: no such constraint).
    chatter_per_joint : bool
        ``max_chatter`` bounds every joint's chattering by that joint's at the start (the report's
        per-joint index), not their mean.
    disk_min : float
        Balanced disk margin alpha at least (:func:`disk_alpha`).
    ms_max : float
    ts_factor : float
    chain_ks : bool
        FNN-SMC: require ``Ks_i >= d_e + xi_0`` (the chain's (27)) as a constraint.
    relax_margins : bool
        A start that fails only the margins (``disk_min``, ``ms_max``) is first searched with the
        bounds relaxed to its own margins (``--relax-margins``; ``fnnsmc_cg.tune.driver.RELAX_SHARE``
        of the start's time), then from that phase's best under the real bounds.
    d_e, xi_0 : float
        The chain's bounds [N m] (d_e: from the scenarios' disturbance amplitudes).
    points : int
        Operating points along one period of the reference for the linear constraints (the
        verification then checks 40, :func:`fnnsmc_cg.loop_checks.loop_checks`).
    friction_feedforward : {"rule", "measured", "viscous", "none", "reference"}
        The controller's friction feed-forward, a design choice of its built nominal model
        (:func:`fnnsmc_cg.tuning.nominal_model`): the rule's (default; on the desired velocity), the
        paper's on the measured velocity, its viscous part only, none, or the whole friction on the
        desired velocity.
    compensation : {"paper", "full"}
        The FNN-SMC / SMC law's model compensation, a built choice: eq. (17) as printed (default) or
        ``M_R (qdd_d + Lambda e') + C_R (qd_d + Lambda e) + G_R + F_R`` (the rule's gains for it:
        :func:`fnnsmc_cg.tuning.gain_rule`).
    """

    controller: str
    robot: object = None
    scenarios: tuple = ()
    payload: tuple | None = None
    Ts: float | None = None
    n_sub: int | None = None
    duration: float = DURATION
    objective: str = "rms"
    chatter_weight: float = CHATTER_WEIGHT
    max_chatter: float | None = None
    chatter_per_joint: bool = False
    disk_min: float = disk_alpha()
    ms_max: float = MS_MAX
    ts_factor: float = TS_FACTOR
    chain_ks: bool = False
    relax_margins: bool = False
    d_e: float = 0.0
    xi_0: float = 0.1
    points: int = 4
    friction_feedforward: str = "rule"
    compensation: str = "paper"

    def __post_init__(self):
        check_choice("objective", self.objective, OBJECTIVES, ConfigError)
        if self.compensation not in COMPENSATION:
            raise ConfigError(f"--compensation: expected one of {', '.join(COMPENSATION)} (one built controller), "
                              f"got {self.compensation!r}")
        if self.friction_feedforward not in FRICTION_FEEDFORWARD:
            raise ConfigError(f"--friction-feedforward: expected one of {', '.join(FRICTION_FEEDFORWARD)} (one "
                              f"built controller), got {self.friction_feedforward!r}")
        if not self.scenarios:
            raise ConfigError("--scenario: expected at least one scenario, got an empty set")
        for name, v, lo in (("--duration", self.duration, 0.0), ("--chatter-weight", self.chatter_weight, None),
                            ("--disk-min", self.disk_min, None), ("--ms-max", self.ms_max, 1.0),
                            ("--ts-factor", self.ts_factor, 1.0)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or \
                    (lo is not None and v <= lo):
                raise ConfigError(f"{name}: expected a finite number > {lo if lo is not None else 0:g}"
                                  f"{'' if lo else ' (or 0)'}, got {v!r}")
        if self.max_chatter is not None and not (math.isfinite(self.max_chatter) and self.max_chatter > 0):
            raise ConfigError(f"--max-chatter: expected a number > 0, got {self.max_chatter!r}")

    def payloads(self, own: float) -> np.ndarray:
        """The payload grid [kg] (``own``: the scenario's payload when no range is given).

        Parameters
        ----------
        own : float
            The scenario's payload [kg].

        Returns
        -------
        numpy.ndarray
            One or :data:`PAYLOAD_POINTS` payloads [kg].
        """
        if self.payload is None:
            return np.array([own])
        lo, hi = self.payload
        return np.array([lo]) if hi == lo else np.linspace(lo, hi, PAYLOAD_POINTS)


def build_controller(spec: TuneSpec, **options):
    """The start controller: :func:`fnnsmc_cg.presets.controller_for` at ``spec.Ts``.

    Parameters
    ----------
    spec : TuneSpec
        Its controller, robot and ``Ts``.
    **options
        Builder options (``sgn="tanh"`` for the gradient method's surrogate).

    Returns
    -------
    Controller
        The rule's controller (the paper preset on the paper arm), built with the spec's friction
        feed-forward and compensation.

    Raises
    ------
    ConfigError
        A friction feed-forward or compensation the controller has no such choice of
        (:func:`check_friction_choice`, :func:`check_compensation_choice`).
    """
    from fnnsmc_cg.presets import TS, controller_for
    if spec.friction_feedforward != "rule":
        check_friction_choice(spec)
        options = {"friction_ff": spec.friction_feedforward, **options}
    if spec.compensation != "paper":
        check_compensation_choice(spec)
        options = {"compensation": spec.compensation, **options}
    return controller_for(spec.controller, spec.robot, Ts=TS if spec.Ts is None else spec.Ts, **options)


def check_friction_choice(spec: TuneSpec) -> None:
    """Refuse a friction feed-forward other than the rule's where the controller has no such choice.

    Parameters
    ----------
    spec : TuneSpec
        Its controller, robot and ``friction_feedforward``.

    Raises
    ------
    ConfigError
        ``friction_feedforward`` is not ``"rule"`` on the paper arm (its presets are fixed) or for a
        controller without a built nominal model's friction feed-forward (only CT and the FNN-SMC have one).
    """
    from fnnsmc_cg.presets import CONTROLLERS
    from fnnsmc_cg.robot_formats import PAPER_ROBOTS
    if spec.friction_feedforward == "rule":
        return
    robot = spec.robot
    if robot is None or (isinstance(robot, str) and robot in PAPER_ROBOTS):
        raise ConfigError(f"--friction-feedforward {spec.friction_feedforward}: the paper arm's presets are fixed; "
                          "expected rule or auto with the paper arm")
    kind = CONTROLLERS.get(spec.controller).kind
    if kind not in FRICTION_FEEDFORWARD_KINDS:
        raise ConfigError(f"--friction-feedforward {spec.friction_feedforward}: only {', '.join(FRICTION_FEEDFORWARD_KINDS)} have a "
                          f"friction feed-forward, got {spec.controller!r}; expected rule or auto")


def check_compensation_choice(spec: TuneSpec) -> None:
    """Refuse a compensation other than the paper's for a controller without that choice.

    Parameters
    ----------
    spec : TuneSpec
        Its controller and ``compensation``.

    Raises
    ------
    ConfigError
        ``compensation`` is not ``"paper"`` for a controller other than the FNN-SMC and the SMC
        (:data:`COMPENSATION_KINDS`; on every arm, the paper's presets included).
    """
    from fnnsmc_cg.presets import CONTROLLERS
    if spec.compensation == "paper":
        return
    kind = CONTROLLERS.get(spec.controller).kind
    if kind not in COMPENSATION_KINDS:
        raise ConfigError(f"--compensation {spec.compensation}: only {', '.join(COMPENSATION_KINDS)} have a model "
                          f"compensation to choose, got {spec.controller!r}; expected paper or auto")


def scenario_for(spec: TuneSpec, name):
    """The scenario ``name`` on the spec's arm, at the tuning horizon.

    Parameters
    ----------
    spec : TuneSpec
        Its robot and ``duration``.
    name : str
        Name or TOML path.

    Returns
    -------
    Scenario
        Of ``spec.duration`` seconds.
    """
    from fnnsmc_cg.robot_formats import PAPER_ROBOTS
    from fnnsmc_cg.scenarios import get_scenario
    robot = spec.robot
    if robot is None or (isinstance(robot, str) and robot in PAPER_ROBOTS):
        sc = get_scenario(name)
    else:
        sc = get_scenario(name, robot=robot)
    return sc.with_duration(spec.duration)
