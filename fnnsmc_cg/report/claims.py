"""The claims of the paper and how ``fnnsmc-cg paper`` tests each one: one function per claim.

:data:`CLAIMS` maps each claim's key to its :class:`ClaimTest` (what the paper says, where, and
the function that judges it), in the order of the paper; :func:`evaluate_claims` runs them all.
Every test is fixed here before any number is seen; the thresholds ("significantly" = at least a
factor :data:`SIGNIFICANT` on the error norm, ...) are named constants and stated in the report.

A claim's judge takes the :class:`Evidence` (the metrics of every scenario and controller, and
the machine checks) and returns ``(test, verdicts, numbers)``: the test as run (text), the
verdict against each controller FNN-SMC is compared with, and the numbers behind them; or None
when the evidence it needs was not produced (the machine checks of the two proof claims).

Every claim also states the conditions it was tested under (:func:`claim_conditions`: the
scenarios with their payload, disturbance, friction and duration, the controllers with the gains
and learning rates that matter, ``Ts``, ``n_sub``, the integrator), and :func:`find_flips` searches,
for the claims that have :class:`FlipSpec` entries, the value of one named parameter (payload,
disturbance scale, Theta_w) at which each verdict changes: a grid and a few rounds of bisection,
each a handful of batched runs of the compiled loop (:class:`fnnsmc_cg.sim.batch.BatchRollout`),
judged by the claim's own judge.  Neither changes a verdict or a number of the claim.
"""
from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from symbolic import paper_data
from symbolic.errors import ConfigError

from fnnsmc_cg import presets
from fnnsmc_cg.sim.metrics import Metrics, diverged_metrics, metrics_from_signals
from fnnsmc_cg.presets import CONTROLLERS as CONTROLLER_REGISTRY

__all__ = ["SCENARIOS", "CONTROLLERS", "COMPARED", "BASELINES", "T_SWITCH", "AFTER", "SIGNIFICANT", "EFFECTIVE",
           "HF_CHATTER_LIMIT", "Claim", "ClaimTest", "Evidence", "CLAIMS", "evaluate_claims", "label", "norm_rms",
           "fmt", "fmt_joints", "FLIP_PARAMETERS", "FlipSpec", "GAINS", "INTEGRATOR", "claim_conditions",
           "conditions_text", "gains_text", "find_flips", "flip_text", "FLIP_GRID", "FLIP_NEAR", "FLIP_ROUNDS", "FLIP_SPLIT"]

#: The three experiments of Section IV (Figs. 4, 6, 7), as registered in ``fnnsmc_cg.scenarios.SCENARIOS``.
SCENARIOS = ("nominal", "payload", "disturbance")
#: Every controller run in every scenario: those with a role in the paper's comparison
#: (``role=`` of ``fnnsmc_cg.presets.CONTROLLERS``, in registration order: ``pid, af, fnnsmc, smc``);
#: the paper compares the first three, SMC is the ablation.  Like the two below, a live view of the
#: registry.
CONTROLLERS = CONTROLLER_REGISTRY.view(lambda e: e.role is not None)
#: The controllers of the paper's comparison: the proposed one and its baselines (``pid, af, fnnsmc``).
COMPARED = CONTROLLER_REGISTRY.view(lambda e: e.role in ("proposed", "baseline"))
#: What FNN-SMC is compared with in the comparative claims (``role="baseline"``: ``pid, af``).
BASELINES = CONTROLLER_REGISTRY.view(lambda e: e.role == "baseline")
#: The disturbance of the second experiment (Section IV.B, Fig. 7) is switched on at this time [s].
T_SWITCH = paper_data.EXTRA_START
#: The metrics window after the switch-on: ``t >= T_SWITCH`` to the end.
AFTER = (T_SWITCH, None)
#: "significantly better" is read as at least this factor on the error norm.
SIGNIFICANT = 2.0
#: "effectively improves" is read as an RMS error at most this fraction of the FNN-off ablation's.
EFFECTIVE = 0.9
#: Chattering counts as removed when the torque's energy above the cut-off is below this fraction.
HF_CHATTER_LIMIT = 0.01


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, how it was tested and what was found.

    ``verdicts`` maps what FNN-SMC is compared with (``"PID"``, ``"AF"``, ...) to whether the claim
    holds against it; ``holds`` is True only when it holds against all of them.  The PID of the
    paper is fully specified (Section IV.A); the AF is not (no equations, no gains), so a verdict
    against AF is a verdict against this toolkit's AF (``docs/assumptions.md``, row 28), not against the paper's.
    """

    key: str
    source: str
    text: str
    test: str
    verdicts: dict
    numbers: str
    conditions: dict | None = None
    flips: tuple | None = None

    @property
    def holds(self) -> bool:
        """True when the claim holds against everything it is compared with.

        Returns
        -------
        bool
            ``all(verdicts.values())``.
        """
        return all(self.verdicts.values())

    def to_dict(self) -> dict:
        """The claim as plain data (for ``claims.json``).

        Returns
        -------
        dict
            ``key``, ``source``, ``text``, ``test``, ``verdicts``, ``holds``, ``numbers``, then
            ``conditions`` (:func:`claim_conditions`) and ``flips`` (:func:`find_flips`: a list, one
            entry per search and verdict) when they were made.
        """
        d = {"key": self.key, "source": self.source, "text": self.text, "test": self.test,
             "verdicts": dict(self.verdicts), "holds": self.holds, "numbers": self.numbers}
        if self.conditions is not None:
            d["conditions"] = self.conditions
        if self.flips is not None:
            d["flips"] = [dict(f) for f in self.flips]
        return d


class Evidence:
    """What the claims are judged on.

    Parameters
    ----------
    metrics : mapping
        ``(scenario, controller, window) -> Metrics`` for every scenario of :data:`SCENARIOS` and
        controller of :data:`CONTROLLERS`, ``window`` None (whole run) and :data:`AFTER`.
    checks : sequence of CheckResult
        The machine checks, looked up by name.
    """

    def __init__(self, metrics, checks=()):
        self.metrics = metrics
        self.checks = {r.name: r for r in checks}

    def m(self, scenario: str, controller: str, window=None) -> Metrics:
        """The metrics of one run.

        Parameters
        ----------
        scenario, controller : str
            Names as in :data:`SCENARIOS`, :data:`CONTROLLERS`.
        window : tuple, optional
            None (the whole run) or :data:`AFTER`.

        Returns
        -------
        Metrics
            The run's per-joint metrics over that window.

        Raises
        ------
        KeyError
            That entry is missing.
        """
        return self.metrics[(scenario, controller, window)]

    def per_joint(self, scenario: str, attr: str, window=None) -> dict:
        """One metric of every compared controller and the ablation: ``{controller: per-joint tuple}``.

        Parameters
        ----------
        scenario : str
            Scenario name.
        attr : str
            A metric name (:data:`fnnsmc_cg.sim.metrics.METRIC_NAMES`).
        window : tuple, optional
            None or :data:`AFTER`.

        Returns
        -------
        dict of str to tuple of float
            For every controller of :data:`CONTROLLERS` (the compared ones and the ablation), in the
            metric's unit.
        """
        return {c: getattr(self.m(scenario, c, window), attr) for c in CONTROLLERS}

    def norm_rms(self, scenario: str, controller: str, window=None) -> float:
        """RMS of ||e||_2 of one run [rad] (:func:`norm_rms`).

        Parameters
        ----------
        scenario, controller : str
            Names as in :data:`SCENARIOS`, :data:`CONTROLLERS`.
        window : tuple, optional
            None or :data:`AFTER`.

        Returns
        -------
        float
            The RMS of the error norm [rad].
        """
        return norm_rms(self.m(scenario, controller, window))


def norm_rms(m: Metrics) -> float:
    """RMS of ||e||_2 over the joints: sqrt(sum_j rms_j^2) [rad].

    Parameters
    ----------
    m : Metrics
        Per-joint metrics of one run.

    Returns
    -------
    float
        The RMS of the error norm [rad].
    """
    return float(math.sqrt(sum(v * v for v in m.rms_error)))


def label(controller: str) -> str:
    """The report label of a controller (``"fnnsmc"`` -> ``"FNN-SMC"``), from ``fnnsmc_cg.presets.CONTROLLERS``.

    Parameters
    ----------
    controller : str
        A registered controller name.

    Returns
    -------
    str
        The label (``"PID"``, ``"AF"``, ``"FNN-SMC"``, ...).
    """
    return CONTROLLER_REGISTRY.label(controller)


def fmt(x: float, unit: str = "") -> str:
    """A number with 4 significant digits and its unit; ``"never"`` for None or a non-finite value.

    Parameters
    ----------
    x : float or None
        The value.
    unit : str
        Appended as is (e.g. ``" rad"``).

    Returns
    -------
    str
        E.g. ``"0.1235 rad"``, or ``"never"``.
    """
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "never"
    return f"{x:.4g}{unit}"


def fmt_joints(values, unit: str = "") -> str:
    """Per-joint values as ``"joint 1 / joint 2"`` (:func:`fmt` each).

    Parameters
    ----------
    values : sequence of float
        One value per joint.
    unit : str
        Appended to each value.

    Returns
    -------
    str
        The values joined by ``" / "``.
    """
    return " / ".join(fmt(v, unit) for v in values)


def _better_every_joint(fnn, other) -> bool:
    """Strictly smaller on every joint (a tie, or inf against inf, is no evidence of "better").

    Parameters
    ----------
    fnn, other : sequence of float
        Per-joint values of FNN-SMC and of what it is compared with.

    Returns
    -------
    bool
        ``fnn[j] < other[j]`` for every joint ``j``.
    """
    return all(a < b for a, b in zip(fnn, other))


@dataclass(frozen=True)
class ClaimTest:
    """One claim of the paper and the function that judges it.

    Attributes
    ----------
    key : str
        Identifier (``claims.json``, the tests).
    source : str
        Where the paper makes the claim.
    text : str
        The claim, in the paper's words as far as possible.
    judge : callable
        ``judge(evidence) -> (test, verdicts, numbers)`` or None when the evidence is missing.
    scenarios : tuple of str
        The scenarios the judge reads (empty for a claim judged on the machine checks alone).
    controllers : tuple of str or None
        The controllers the judge reads; None: :data:`COMPARED` (as the registry has them then).
    flips : tuple of FlipSpec
        The searches :func:`find_flips` makes for this claim (empty: none).
    """

    key: str
    source: str
    text: str
    judge: Callable
    scenarios: tuple = SCENARIOS
    controllers: tuple | None = None
    flips: tuple = ()

    def controller_names(self) -> tuple:
        """The controllers the judge reads.

        Returns
        -------
        tuple of str
            :attr:`controllers`, or the names of :data:`COMPARED` when it is None.
        """
        return tuple(COMPARED) if self.controllers is None else tuple(self.controllers)

    def __call__(self, evidence: Evidence) -> Claim | None:
        """Judge the claim.

        Parameters
        ----------
        evidence : Evidence
            The metrics and machine checks.

        Returns
        -------
        Claim or None
            None when the evidence this claim needs was not produced.

        Raises
        ------
        KeyError
            A metrics entry the claim needs is missing.
        """
        found = self.judge(evidence)
        if found is None:
            return None
        test, verdicts, numbers = found
        return Claim(self.key, self.source, self.text, test, verdicts, numbers)


#: What a flip search can vary: name -> (unit, meaning).  ``payload`` and ``disturbance_scale``
#: are plant inputs of the batched loop (``theta`` of :class:`fnnsmc_cg.sim.batch.BatchRollout`),
#: ``Theta_w`` a run-time parameter of the controllers that have it (FNN-SMC; not its ablation).
#: ``Ts`` is not offered: a batch is sampled at one Ts (another Ts is another build).
FLIP_PARAMETERS = {
    "payload": ("kg", "mass added to each link of the paper arm (Sec. IV.B; the controllers keep their model)"),
    "disturbance_scale": ("", "factor on the whole De(t) of the scenario (1: the paper's)"),
    "Theta_w": ("", "weight-learning rate of eq. (22) (FNN-SMC's run-time parameter)"),
}
#: Grid points of a flip search over its range by default (the tested value is added to them).
FLIP_GRID = 5
#: The grid also has points this far from the tested value (a factor 1 + FLIP_NEAR on a log grid,
#: a fraction of the tested value on a linear one): a verdict that changes this close is fragile.
FLIP_NEAR = 0.25
#: Bisection rounds after the grid.
FLIP_ROUNDS = 2
#: Interior points per bisection round (the bracket shrinks by FLIP_SPLIT + 1 per round).
FLIP_SPLIT = 3


@dataclass(frozen=True)
class FlipSpec:
    """One targeted search for the value of a parameter at which a claim's verdicts change.

    Attributes
    ----------
    parameter : str
        A name of :data:`FLIP_PARAMETERS`.
    lo, hi : float
        The range searched, ``lo < hi`` (in the parameter's unit).
    scenarios : tuple of str
        The scenarios whose runs the parameter changes (the claim's other runs stay the paper's).
    log : bool
        A log-spaced grid and geometric bisection (``lo > 0``); else linear.
    points : int
        Grid points over the range (the tested value is added), >= 2.
    fixed : tuple of (str, float)
        Other parameters of :data:`FLIP_PARAMETERS` held at another value for the whole search
        (e.g. ``(("Theta_w", 1e4),)``); the verdict the search starts from is then the one at the
        tested value under these conditions, not the claim's.

    Raises
    ------
    ConfigError
        An unknown parameter or scenario, a bad range, a fixed parameter that is the searched one.
    """

    parameter: str
    lo: float
    hi: float
    scenarios: tuple
    log: bool = False
    points: int = FLIP_GRID
    fixed: tuple = ()

    def __post_init__(self):
        if isinstance(self.points, bool) or not isinstance(self.points, int) or self.points < 2:
            raise ConfigError(f"points: expected an integer >= 2, got {self.points!r}")
        if self.parameter not in FLIP_PARAMETERS:
            raise ConfigError(f"parameter: expected one of {', '.join(FLIP_PARAMETERS)}, got {self.parameter!r}")
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo < self.hi) or \
                (self.log and not self.lo > 0) or (self.parameter != "disturbance_scale" and self.lo < 0):
            raise ConfigError(f"lo, hi: expected finite numbers lo < hi (lo > 0 on a log grid, >= 0 for "
                              f"{self.parameter}), got {self.lo!r}, {self.hi!r}")
        bad = [sc for sc in self.scenarios if sc not in SCENARIOS]
        if not self.scenarios or bad:
            raise ConfigError(f"scenarios: expected names of {', '.join(SCENARIOS)}, got {self.scenarios!r}")
        for name, value in self.fixed:
            if name not in FLIP_PARAMETERS or name == self.parameter or not math.isfinite(value):
                raise ConfigError(f"fixed: expected (name, finite value) of another parameter of "
                                  f"{', '.join(FLIP_PARAMETERS)}, got {(name, value)!r}")

    def tested(self) -> float:
        """The parameter's value in the paper's runs of :attr:`scenarios` (the first one's payload).

        Returns
        -------
        float
            ``payload`` [kg] of the first scenario, ``disturbance_scale`` 1, the preset's ``Theta_w``.
        """
        return _paper_value(self.parameter, self.scenarios[0])

    def grid(self, points: int | None = None) -> list:
        """The grid of the search: ``points`` values over ``[lo, hi]`` and the tested value, sorted.

        Parameters
        ----------
        points : int, optional
            Grid points over the range, >= 2 (default :attr:`points`).

        Returns
        -------
        list of float
            The grid values, the tested value and its two neighbours (:meth:`near`) among them.
        """
        points = self.points if points is None else points
        g = np.geomspace(self.lo, self.hi, points) if self.log else np.linspace(self.lo, self.hi, points)
        return sorted({float(v) for v in g} | {v for v in self.near() if self.lo <= v <= self.hi} | {self.tested()})

    def near(self) -> tuple:
        """The two grid points next to the tested value: :data:`FLIP_NEAR` away from it (a factor on
        a log grid, a fraction of the tested value, or of the range when it is 0, on a linear one).

        Returns
        -------
        tuple of float
            ``(below, above)``.
        """
        t = self.tested()
        if self.log:
            return t / (1.0 + FLIP_NEAR), t * (1.0 + FLIP_NEAR)
        d = FLIP_NEAR * (abs(t) if t != 0 else self.hi - self.lo)
        return t - d, t + d


def _paper_value(parameter: str, scenario: str) -> float:
    """The value of a flip parameter in the paper's run of ``scenario``.

    Parameters
    ----------
    parameter : str
        A name of :data:`FLIP_PARAMETERS`.
    scenario : str
        A scenario of :data:`SCENARIOS`.

    Returns
    -------
    float
        Its payload [kg], the preset's Theta_w, or 1 (the disturbance scale).
    """
    from fnnsmc_cg.scenarios import get_scenario
    if parameter == "payload":
        return float(get_scenario(scenario).payload)
    if parameter == "Theta_w":
        return float(_preset("fnnsmc").params["Theta_w"])
    return 1.0


#: key -> ClaimTest, in the order of the paper (filled by :func:`_claim` below).
CLAIMS: dict = {}

#: The searches of the claims judged on the nominal run / every scenario by Theta_w: from 1 to
#: 1e4 (the largest value of the report's learning-rate study), log-spaced (a point per decade).
_THETA_NOMINAL = (FlipSpec("Theta_w", 1.0, 1e4, ("nominal",), log=True),)
_THETA_ALL = (FlipSpec("Theta_w", 1.0, 1e4, SCENARIOS, log=True),)
#: The payload claims: 0 to 6 kg per link (3 times the paper's 2 kg), a point per kg.
_PAYLOAD = FlipSpec("payload", 0.0, 6.0, ("payload",), points=7)
#: The disturbance claims: the whole De(t) of the disturbance run scaled from 0 to 4 (100 and 200 N m
#: after 3 s), a point per unit.
_DISTURBANCE = (FlipSpec("disturbance_scale", 0.0, 4.0, ("disturbance",)),)


def _claim(key: str, source: str, text: str, *, scenarios: tuple = SCENARIOS, controllers: tuple | None = None,
           flips: tuple = ()):
    """Register the decorated judge as the claim ``key`` of :data:`CLAIMS`.

    Parameters
    ----------
    key, source, text : str
        As :class:`ClaimTest`'s.
    scenarios, controllers, flips
        As :class:`ClaimTest`'s.

    Returns
    -------
    callable
        The decorator (it returns the judge unchanged).
    """
    def register(judge):
        CLAIMS[key] = ClaimTest(key, source, text, judge, scenarios, controllers, flips)
        return judge
    return register


@_claim("faster_convergence", "Sec. IV.A, Fig. 4", "converges to the desired trajectory more quickly than PID and AF",
        scenarios=("nominal",), flips=_THETA_NOMINAL)
def faster_convergence(ev: Evidence):
    """Settling time of FNN-SMC smaller on every joint (nominal).

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    st = ev.per_joint("nominal", "settling_time")
    return (f"settling time (|e| stays below {ev.m('nominal', 'fnnsmc').band:g} rad to the end) of FNN-SMC smaller "
            "on every joint",
            {label(c): _better_every_joint(st["fnnsmc"], st[c]) for c in BASELINES},
            "; ".join(f"{label(c)} {fmt_joints(st[c], ' s')}" for c in COMPARED))


@_claim("adaptation_improves", "Sec. IV.A",
        "the scheme with adaptation weights effectively improves the performance of the closed loop",
        controllers=("fnnsmc", "smc"), flips=_THETA_ALL)
def adaptation_improves(ev: Evidence):
    """The FNN against its own ablation: RMS of ||e|| at least 1 - EFFECTIVE below, in every scenario.

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    abl = {sc: (ev.norm_rms(sc, "fnnsmc"), ev.norm_rms(sc, "smc")) for sc in SCENARIOS}
    return (f"RMS of ||e|| of FNN-SMC at least {1 - EFFECTIVE:.0%} below the SMC ablation's (FNN off) in every "
            "scenario",
            {label("smc"): all(f <= EFFECTIVE * a for f, a in abl.values())},
            "; ".join(f"{sc} {fmt(f, ' rad')} vs {fmt(a, ' rad')} ({(a - f) / a:+.1%})" for sc, (f, a) in abl.items()))


@_claim("better_tracking", "Sec. IV.A, Fig. 4", "achieves tracking performance better than PID and AF",
        scenarios=("nominal",), flips=_THETA_NOMINAL)
def better_tracking(ev: Evidence):
    """RMS tracking error of FNN-SMC smaller on every joint (nominal, whole run).

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    rms = ev.per_joint("nominal", "rms_error")
    return ("RMS tracking error of FNN-SMC smaller on every joint (nominal, whole run)",
            {label(c): _better_every_joint(rms["fnnsmc"], rms[c]) for c in BASELINES},
            "; ".join(f"{label(c)} {fmt_joints(rms[c], ' rad')}" for c in COMPARED))


@_claim("payload_tracking", "Sec. IV.B, Fig. 6",
        "+2 kg payload: responses and tracking error norm significantly better than PID and AF",
        scenarios=("payload",), flips=(_PAYLOAD, replace(_PAYLOAD, fixed=(("Theta_w", 1e4),))))
def payload_tracking(ev: Evidence):
    """RMS of ||e|| of FNN-SMC at least SIGNIFICANT times smaller (payload).

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    nr = {c: ev.norm_rms("payload", c) for c in COMPARED}
    return (f"RMS of ||e|| of FNN-SMC at least {SIGNIFICANT:g}x smaller",
            {label(c): nr["fnnsmc"] * SIGNIFICANT <= nr[c] for c in BASELINES},
            "; ".join(f"{label(c)} {fmt(nr[c], ' rad')}" for c in COMPARED)
            + "; ratios " + ", ".join(f"{label(c)}/FNN-SMC {nr[c] / nr['fnnsmc']:.3g}" for c in BASELINES))


@_claim("payload_torques", "Sec. IV.B, Fig. 6", "+2 kg payload: control torques less and smoother than PID and AF",
        scenarios=("payload",), flips=(_PAYLOAD,))
def payload_torques(ev: Evidence):
    """RMS torque and chattering index of FNN-SMC both smaller on every joint (payload).

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    rt = ev.per_joint("payload", "rms_torque")
    ch = ev.per_joint("payload", "chattering_index")
    return ("RMS torque (less) and chattering index mean|tau_k - tau_k-1| (smoother) of FNN-SMC both smaller on "
            "every joint",
            {label(c): _better_every_joint(rt["fnnsmc"], rt[c]) and _better_every_joint(ch["fnnsmc"], ch[c])
             for c in BASELINES},
            "RMS torque [N m] " + "; ".join(f"{label(c)} {fmt_joints(rt[c])}" for c in COMPARED)
            + "; chattering index [N m/sample] " + "; ".join(f"{label(c)} {fmt_joints(ch[c])}" for c in COMPARED))


def _after_switch_on(ev: Evidence) -> dict:
    """The RMS of ||e|| over t >= T_SWITCH, nominal against disturbance, per compared controller.

    Parameters
    ----------
    ev : Evidence
        The metrics of the paper's runs.

    Returns
    -------
    dict
        ``{controller: (nominal, disturbance, increase)}`` [rad].
    """
    d = {}
    for c in COMPARED:
        nom, dis = ev.norm_rms("nominal", c, AFTER), ev.norm_rms("disturbance", c, AFTER)
        d[c] = (nom, dis, dis - nom)
    return d


@_claim("disturbance_sensitivity", "Sec. IV.B, Fig. 7",
        f"disturbance after {T_SWITCH:g} s: PID seriously affected, FNN-SMC only slightly",
        scenarios=("nominal", "disturbance"), flips=_DISTURBANCE)
def disturbance_sensitivity(ev: Evidence):
    """The increase of the RMS of ||e|| after the switch-on smaller for FNN-SMC than for PID.

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    d = _after_switch_on(ev)
    return (f"increase of the RMS of ||e|| over t >= {T_SWITCH:g} s from the nominal to the disturbance run "
            "smaller for FNN-SMC than for PID",
            {label("pid"): d["fnnsmc"][2] < d["pid"][2]},
            "; ".join(f"{label(c)} {fmt(d[c][0], ' rad')} -> {fmt(d[c][1], ' rad')} "
                      f"(+{fmt(d[c][2], ' rad')}, x{d[c][1] / d[c][0]:.3g})" for c in COMPARED))


@_claim("disturbance_tracking", "Sec. IV.B, Fig. 7",
        "under the disturbance, control performance and robustness better than PID and AF",
        scenarios=("nominal", "disturbance"), flips=_DISTURBANCE)
def disturbance_tracking(ev: Evidence):
    """RMS of ||e|| after the switch-on of FNN-SMC smaller (disturbance).

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    d = _after_switch_on(ev)
    return (f"RMS of ||e|| over t >= {T_SWITCH:g} s of FNN-SMC smaller",
            {label(c): d["fnnsmc"][1] < d[c][1] for c in BASELINES},
            "; ".join(f"{label(c)} {fmt(d[c][1], ' rad')}" for c in COMPARED))


@_claim("chattering_removed", "Abstract, Sec. V", "the FNN removes the chattering of the SMC control effort",
        controllers=("fnnsmc", "smc"), flips=_THETA_ALL)
def chattering_removed(ev: Evidence):
    """(a) little torque energy above the cut-off, (b) less chattering than the ablation, everywhere.

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    hf = {sc: ev.m(sc, "fnnsmc").hf_energy_fraction for sc in SCENARIOS}
    chf = {sc: ev.m(sc, "fnnsmc").chattering_index for sc in SCENARIOS}
    chs = {sc: ev.m(sc, "smc").chattering_index for sc in SCENARIOS}
    cut = ev.m("nominal", "fnnsmc").cutoff_hz
    return (f"(a) FNN-SMC torque energy above {cut:g} Hz below {HF_CHATTER_LIMIT:.0%} on every joint in every "
            "scenario; (b) its chattering index below the SMC ablation's (FNN off) on every joint in every scenario",
            {f"(a) HF energy < {HF_CHATTER_LIMIT:.0%}": all(v < HF_CHATTER_LIMIT for sc in SCENARIOS for v in hf[sc]),
             f"(b) vs {label('smc')}": all(_better_every_joint(chf[sc], chs[sc]) for sc in SCENARIOS)},
            "HF energy fraction " + "; ".join(f"{sc} {fmt_joints(hf[sc])}" for sc in SCENARIOS)
            + "; chattering index FNN-SMC vs SMC " + "; ".join(f"{sc} {fmt_joints(chf[sc])} vs {fmt_joints(chs[sc])}"
                                                              for sc in SCENARIOS))


@_claim("lyapunov_proof", "Theorem 1, eqs. (23)-(28)",
        "with the robust term (20) and the laws (22), Vdot <= -s^T Kp s (stability, convergence)",
        scenarios=(), controllers=("fnnsmc",))
def lyapunov_proof(ev: Evidence):
    """The machine check of the final inequality with (20) as printed (and, for comparison, corrected).

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    pr, co = ev.checks.get("lyapunov_printed_robust_term"), ev.checks.get("lyapunov_corrected_robust_term")
    if pr is None or co is None:
        return None
    return ("machine check of the final inequality with the robust term as printed (the claim) and with the "
            "sign corrected (for comparison)",
            {"(20) as printed": bool(pr.holds)},
            f"as printed: {'holds' if pr.holds else 'fails'} ({pr.method}); corrected sign: "
            f"{'holds' if co.holds else 'fails'} ({co.method}); see the machine checks below")


@_claim("gain_condition", "eq. (20), Sec. IV.A", f"K_s = d_e + xi_0, with the paper's K_s = {paper_data.KS[0]:g}",
        scenarios=("nominal",), controllers=("fnnsmc",))
def gain_condition(ev: Evidence):
    """The printed-equation check K_s >= sup ||De|| for the simulated De of eq. (29).

    Parameters
    ----------
    ev : Evidence
        The metrics (and machine checks) of the paper's runs.

    Returns
    -------
    tuple or None
        ``(test, verdicts, numbers)``: the test as run, the verdict per comparison, the numbers.
    """
    ks = ev.checks.get("printed_eq:Ks_bound")
    if ks is None:
        return None
    return (f"K_s >= sup ||De|| for the simulated De = {paper_data.DE_AMPLITUDE[0]:g} sin t on both joints",
            {"paper gains": bool(ks.holds)}, ks.detail)


def evaluate_claims(metrics: dict, checks: list, *, duration: float | None = None, n_sub: int | None = None) -> list:
    """Test each claim of the paper (:data:`CLAIMS`) against the measured metrics.

    Parameters
    ----------
    metrics : mapping
        ``(scenario, controller, window) -> Metrics`` for every scenario of :data:`SCENARIOS` and
        controller of :data:`CONTROLLERS`, with ``window`` None (whole run) and :data:`AFTER`
        (after the disturbance switch-on), as :class:`fnnsmc_cg.report.paper.PaperRun` holds them.
    checks : sequence of CheckResult
        The machine checks (``lyapunov_printed_robust_term``, ``lyapunov_corrected_robust_term``
        and ``printed_eq:Ks_bound`` are used when present).
    duration : float, optional
        Seconds per run of the metrics (None: each scenario's own), for the conditions [s].
    n_sub : int, optional
        RK4 sub-steps per sample of the runs (None: the simulator's default), for the conditions.

    Returns
    -------
    list of Claim
        In the order of the paper; each with its per-baseline verdicts, the numbers behind them
        and its conditions (:func:`claim_conditions`); ``flips`` is None (:func:`find_flips`).
        The two proof claims are left out when their machine checks are not in ``checks``.

    Raises
    ------
    KeyError
        A metrics entry the claims need is missing.
    """
    ev = Evidence(metrics, checks)
    found = []
    for test in CLAIMS.values():
        claim = test(ev)
        if claim is not None:
            found.append(replace(claim, conditions=claim_conditions(test, duration=duration, n_sub=n_sub)))
    return found


# -- conditions ------------------------------------------------------------------------------------

#: The gains and learning rates that matter, per controller kind (names of ``Controller.params``);
#: the conditions of a claim list them for each controller it reads, with ``tau_max``.
GAINS = {
    "pid": ("Kp", "Ki", "Kd"),
    "af": ("Lambda", "gamma", "theta_max", "k_s", "T_f", "m"),
    "fnnsmc": ("Lambda", "Kp", "Ks", "P", "Theta_w", "Theta_delta", "Theta_rho", "gamma", "eta", "alpha_w", "eps",
               "phi", "robust_term", "compensation", "m"),
    "smc": ("Lambda", "Kp", "Ks", "P", "gamma", "eta", "eps", "phi", "robust_term", "compensation"),
}
#: How the plant is integrated in every simulated claim (:mod:`symbolic.control.closed_loop`).
INTEGRATOR = "RK4 with n_sub sub-steps per sample, the torque held over the sample (zero-order hold)"


@functools.lru_cache(maxsize=None)
def _preset(name: str):
    """The preset controller ``name``, built once (its facts are read by the conditions and the flip search).

    Parameters
    ----------
    name : str
        A registered controller name.

    Returns
    -------
    Controller
        ``presets.get_controller(name)``.
    """
    return presets.get_controller(name)


def _plain(v):
    """A preset value as plain JSON data (tuples of numbers as lists of floats).

    Parameters
    ----------
    v : object
        A number, a string, None or a sequence of them.

    Returns
    -------
    object
        The same value as float, str, bool, None or list.
    """
    if isinstance(v, (tuple, list, np.ndarray)):
        return [_plain(x) for x in v]
    if isinstance(v, (bool, str)) or v is None:
        return v
    return float(v)


def _term_text(term) -> str:
    """One disturbance term as text: ``[25, 50] sin(15 t) from t = 3 s`` [N m].

    Parameters
    ----------
    term : DisturbanceTerm
        A term of a scenario's ``disturbances``.

    Returns
    -------
    str
        Its amplitude, shape and window.
    """
    amp = "[" + ", ".join(f"{a:g}" for a in term.amplitude) + "]" if len(set(term.amplitude)) > 1 \
        else f"{term.amplitude[0]:g}"
    w = "t" if term.omega == 1 else f"{term.omega:g} t"
    g = "" if term.kind == "constant" else f" sin({w}{'' if term.phase == 0 else f' + {term.phase:g}'})"
    window = "" if term.start == 0 and term.end is None else \
        f" from t = {term.start:g} s" + ("" if term.end is None else f" to {term.end:g} s")
    return f"{amp}{g} N m{window}"


def claim_conditions(test: ClaimTest, *, duration: float | None = None, n_sub: int | None = None) -> dict:
    """The conditions a claim was tested under, as plain data (``claims.json``'s ``conditions``).

    Parameters
    ----------
    test : ClaimTest
        The claim (its :attr:`~ClaimTest.scenarios` and :meth:`~ClaimTest.controller_names`).
    duration : float, optional
        Seconds per run (None: each scenario's own) [s].
    n_sub : int, optional
        RK4 sub-steps per sample of the runs (None: :data:`fnnsmc_cg.sim.simulate.DEFAULT_N_SUB`).

    Returns
    -------
    dict
        ``basis`` (``"simulation"`` or ``"machine check"``), ``scenarios`` (per scenario its
        ``description``, ``payload_kg``, ``disturbance`` terms, ``friction``, ``q0_rad``,
        ``duration_s``), ``controllers`` (per label the ``preset`` and the gains of :data:`GAINS`
        with ``tau_max_Nm``), and for a simulated claim ``Ts_s``, ``n_sub``, ``integrator``.
    """
    from fnnsmc_cg.scenarios import get_scenario
    from fnnsmc_cg.sim.simulate import DEFAULT_N_SUB

    scen = {}
    for name in test.scenarios:
        sc = get_scenario(name)
        scen[name] = {"description": sc.description, "payload_kg": float(sc.payload),
                      "disturbance": [_term_text(t) for t in sc.disturbances],
                      "friction": f"Coulomb {_plain(sc.coulomb)} N m ({sc.friction_model}), viscous "
                                  f"{_plain(sc.viscous)} N m s/rad",
                      "q0_rad": _plain(sc.q0), "duration_s": float(sc.duration if duration is None else duration)}
    ctrls = {}
    for c in test.controller_names():
        ctrl = _preset(c)
        kind = CONTROLLER_REGISTRY.get(c).kind
        entry = {"preset": c}
        entry.update({k: _plain(ctrl.params[k]) for k in GAINS.get(kind, ()) if k in ctrl.params})
        names = list(ctrl.param_names) if ctrl.has_params else []
        entry["tau_max_Nm"] = [float(ctrl.p0[names.index(f"tau_max[{j}]")]) for j in range(ctrl.n)
                               if f"tau_max[{j}]" in names]
        ctrls[label(c)] = entry
    cond = {"basis": "simulation" if test.scenarios and test.key != "gain_condition" else "machine check",
            "scenarios": scen, "controllers": ctrls}
    if cond["basis"] == "simulation":
        cond.update({"Ts_s": float(presets.TS), "n_sub": int(DEFAULT_N_SUB if n_sub is None else n_sub),
                     "integrator": INTEGRATOR})
    return cond


def conditions_text(cond: dict, *, gains: bool = True) -> str:
    """The conditions of :func:`claim_conditions` as one paragraph of the report.

    Parameters
    ----------
    cond : dict
        As :func:`claim_conditions` returns it.
    gains : bool
        Every gain of :data:`GAINS` per controller (True), or only the learning rate ``Theta_w``
        (False: the report states the presets' gains once, :func:`gains_text`).

    Returns
    -------
    str
        The scenarios, the controllers and the sampling, ``"; "``-separated.
    """
    parts = []
    for name, sc in cond["scenarios"].items():
        parts.append(f"`{name}` (payload {sc['payload_kg']:g} kg per link, De = "
                     f"{' + '.join(sc['disturbance']) or '0'}, {sc['duration_s']:g} s)")
    ctrls = []
    for lab, c in cond["controllers"].items():
        shown = {k: v for k, v in c.items() if k not in ("preset", "tau_max_Nm") and (gains or k == "Theta_w")}
        text = ", ".join(f"{k} = {_short(v)}" for k, v in shown.items())
        if gains and c.get("tau_max_Nm"):
            text += f", tau_max = {_short(c['tau_max_Nm'])} N m"
        ctrls.append(f"{lab} ({text})" if text else lab)
    parts.append(", ".join(ctrls))
    if cond["basis"] == "simulation":
        parts.append(f"Ts = {cond['Ts_s']:g} s, RK4 n_sub = {cond['n_sub']}")
    else:
        parts.append("judged on the machine checks, no simulation")
    return "; ".join(parts)


def gains_text(controllers) -> list:
    """The gains of :data:`GAINS` and ``tau_max`` of each preset, one line each (the report states them once).

    Parameters
    ----------
    controllers : iterable of str
        Preset names.

    Returns
    -------
    list of str
        ``"label (`name`): Kp = ..., tau_max = ... N m"``.
    """
    out = []
    for c in controllers:
        entry = claim_conditions(ClaimTest("", "", "", lambda ev: None, (), (c,)))["controllers"][label(c)]
        gains = ", ".join(f"{k} = {_short(v)}" for k, v in entry.items() if k not in ("preset", "tau_max_Nm"))
        out.append(f"{label(c)} (`{c}`): {gains}, tau_max = {_short(entry['tau_max_Nm'])} N m")
    return out


def _short(v) -> str:
    """A gain as short text: one number when every joint has the same value.

    Parameters
    ----------
    v : object
        A value of :func:`_plain`.

    Returns
    -------
    str
        E.g. ``"5"``, ``"(70, 50)"``.
    """
    if isinstance(v, list):
        return "(" + ", ".join(_short(x) for x in v) + ")" if len(set(map(repr, v))) > 1 else _short(v[0]) if v else "()"
    return f"{v:g}" if isinstance(v, float) else str(v)


# -- flip search -----------------------------------------------------------------------------------

class _FlipRunner:
    """The batched runs of the flip searches.

    One :class:`~fnnsmc_cg.sim.batch.BatchRollout` per (controller, scenario), every parameter set
    run once (cached), the paper's metrics for the runs a parameter does not change.

    Parameters
    ----------
    metrics : mapping
        The paper's ``(scenario, controller, window) -> Metrics``.
    backend : {"c", "vm"}
        Backend of the batched runs.
    duration : float or None
        Seconds per run [s].
    n_sub : int or None
        RK4 sub-steps per sample.
    """

    def __init__(self, metrics: dict, backend: str, duration, n_sub):
        self.metrics, self.backend, self.duration, self.n_sub = metrics, backend, duration, n_sub
        self.rollouts, self.cache = {}, {}
        self.runs, self.calls = 0, 0

    def rollout(self, c: str, sc: str):
        """The batched loop of controller ``c`` in scenario ``sc`` (built once).

        Parameters
        ----------
        c, sc : str
            Controller and scenario names.

        Returns
        -------
        BatchRollout
            The compiled loop (cached on disk, so a second paper run compiles nothing).
        """
        from fnnsmc_cg.sim.batch import BatchRollout
        if (c, sc) not in self.rollouts:
            self.rollouts[(c, sc)] = BatchRollout(c, sc, duration=self.duration, n_sub=self.n_sub,
                                                  backend=self.backend)
        return self.rollouts[(c, sc)]

    @staticmethod
    def takes(c: str, name: str) -> bool:
        """Whether the parameter ``name`` changes the runs of controller ``c``.

        Parameters
        ----------
        c : str
            Controller name.
        name : str
            A name of :data:`FLIP_PARAMETERS`.

        Returns
        -------
        bool
            True for a plant input; for Theta_w, whether ``c`` has it as a run-time parameter.
        """
        if name != "Theta_w":
            return True  # plant inputs: every run
        ctrl = _preset(c)
        return ctrl.has_params and "Theta_w" in ctrl.param_names

    def _run(self, c: str, sc: str, settings: list) -> None:
        """Run the parameter sets ``settings`` of ``c`` in ``sc`` in one batched call (into the cache).

        Parameters
        ----------
        c, sc : str
            Controller and scenario names.
        settings : list of tuple
            Cache keys (:meth:`own`): ``((name, value), ...)``.
        """
        from fnnsmc_cg.sim.simulate import DIVERGED_ERROR, DIVERGED_TORQUE
        ro = self.rollout(c, sc)
        theta = np.empty((len(settings), 3))
        params = np.empty((len(settings), len(ro.ctrl.p0))) if ro.ctrl.has_params else None
        for i, s in enumerate(settings):
            d = dict(s)
            theta[i] = (d.get("payload", ro.theta0[0]), 1.0, d.get("disturbance_scale", 1.0))
            if params is not None:
                params[i] = ro.ctrl.param_vector(Theta_w=d["Theta_w"]) if "Theta_w" in d and self.takes(c, "Theta_w") \
                    else np.asarray(ro.ctrl.p0, dtype=float)
        res = ro.run(theta=theta, params=params)
        self.runs += len(settings)
        self.calls += 1
        n = ro.ctrl.n
        for i, s in enumerate(settings):
            e, tau = res.q_des - res.q[i], np.array(res.tau[i])
            bad = ~(np.isfinite(e).all(axis=1) & np.isfinite(tau).all(axis=1)) | \
                (np.abs(e) > DIVERGED_ERROR).any(axis=1) | (np.abs(tau) > DIVERGED_TORQUE).any(axis=1)
            if bad.any():   # as simulate() reports a diverged run: unbounded metrics over every window
                d = {"t": float(res.t[int(np.argmax(bad))]), "reason": "bound", "signal": "e or tau"}
                self.cache[(sc, c, s)] = {None: diverged_metrics(n, d, window=(0.0, None)),
                                          AFTER: diverged_metrics(n, d, window=AFTER)}
            else:
                self.cache[(sc, c, s)] = _LazyWindows(res.t, e, tau, res.Ts)

    def own(self, c: str, sc: str, setting: dict) -> tuple | None:
        """The part of ``setting`` that changes the runs of ``c`` in ``sc``.

        Parameters
        ----------
        c, sc : str
            Controller and scenario names.
        setting : dict
            Parameter name -> value.

        Returns
        -------
        tuple or None
            A cache key, or None when that is the paper's own run (its metrics are the paper's).
        """
        key = tuple(sorted((k, v) for k, v in setting.items() if self.takes(c, k)))
        return None if all(v == _paper_value(k, sc) for k, v in key) else key

    def verdicts(self, test: ClaimTest, spec: FlipSpec, values) -> list:
        """The claim's verdicts at each value of ``spec.parameter`` (the spec's fixed ones held).

        Parameters
        ----------
        test : ClaimTest
            The claim (its judge).
        spec : FlipSpec
            The search.
        values : sequence of float
            Values of ``spec.parameter``.

        Returns
        -------
        list of dict
            The judge's verdicts at each value.
        """
        settings = [{**dict(spec.fixed), spec.parameter: float(v)} for v in values]
        names = {spec.parameter, *dict(spec.fixed)}
        changed = [c for c in test.controller_names() if any(self.takes(c, nm) for nm in names)]
        for sc in spec.scenarios:
            for c in changed:
                keys = (self.own(c, sc, s) for s in settings)
                missing = list(dict.fromkeys(k for k in keys if k is not None and (sc, c, k) not in self.cache))
                if missing:
                    self._run(c, sc, missing)
        out = []
        for s in settings:
            runs = {}
            for sc in spec.scenarios:
                for c in changed:
                    k = self.own(c, sc, s)
                    if k is not None:
                        runs[(sc, c)] = self.cache[(sc, c, k)]
            out.append(dict(test.judge(Evidence(_Replaced(self.metrics, runs)))[1]))
        return out


class _LazyWindows(dict):
    """``window -> Metrics`` of one batched run, each computed when a judge first reads it.

    The signals are dropped once both windows are in.

    Parameters
    ----------
    t, e, tau : numpy.ndarray
        Sample times [s], error [rad], torque [N m] of the run.
    Ts : float
        Sample time [s].
    """

    def __init__(self, t, e, tau, Ts):
        super().__init__()
        self.signals = (t, e, tau, Ts)

    def __missing__(self, window):
        """Compute the metrics of ``window`` and keep them.

        Parameters
        ----------
        window : tuple or None
            None (the whole run) or :data:`AFTER`.

        Returns
        -------
        Metrics
            The run's metrics over that window.
        """
        t, e, tau, Ts = self.signals
        m = self[window] = metrics_from_signals(t, e, tau, Ts, window=window)
        if len(self) == 2:
            self.signals = None
        return m


class _Replaced(dict):
    """The paper's metrics with the runs of ``runs`` replaced.

    Parameters
    ----------
    metrics : mapping
        The paper's ``(scenario, controller, window) -> Metrics``.
    runs : mapping
        ``(scenario, controller) -> window -> Metrics`` of the batched runs.
    """

    def __init__(self, metrics: dict, runs: dict):
        super().__init__()
        self.metrics, self.runs = metrics, runs

    def __missing__(self, key):
        """The metrics of one entry: the batched run's, else the paper's.

        Parameters
        ----------
        key : tuple
            ``(scenario, controller, window)``.

        Returns
        -------
        Metrics
            The entry's metrics.
        """
        sc, c, w = key
        return self.runs[(sc, c)][w] if (sc, c) in self.runs else self.metrics[key]


def _between(a: float, b: float, k: int, log: bool) -> list:
    """``k`` points strictly between ``a`` and ``b``, in order from ``a`` to ``b``.

    Parameters
    ----------
    a, b : float
        The bracket's ends.
    k : int
        Points wanted.
    log : bool
        Geometric spacing (when both ends are > 0), else linear.

    Returns
    -------
    list of float
        The points, from ``a`` towards ``b``.
    """
    if log and a > 0 and b > 0:
        return [float(v) for v in np.geomspace(a, b, k + 2)[1:-1]]
    return [float(v) for v in np.linspace(a, b, k + 2)[1:-1]]


def _search(test: ClaimTest, claim: Claim, spec: FlipSpec, runner: _FlipRunner, grid: int | None, rounds: int,
            split: int) -> list:
    """The flip entries of one :class:`FlipSpec`: one per verdict of the claim.

    Parameters
    ----------
    test : ClaimTest
        The claim's test (its judge).
    claim : Claim
        The claim as judged on the paper's runs.
    spec : FlipSpec
        The search.
    runner : _FlipRunner
        Makes (and caches) the batched runs; anything with its ``verdicts`` method.
    grid : int or None
        Grid points (None: ``spec.points``).
    rounds, split : int
        Bisection rounds and interior points per round.

    Returns
    -------
    list of dict
        One entry per verdict (:func:`find_flips`).
    """
    pts = spec.grid(grid)
    t0 = spec.tested()
    i0 = pts.index(t0)
    verd = runner.verdicts(test, spec, pts)
    ref = verd[i0]
    dist = (lambda v: abs(math.log(v / t0)) if v > 0 and t0 > 0 else math.inf) if spec.log else (lambda v: abs(v - t0))
    brackets, seqs = {}, {}
    for key in ref:
        seq = [bool(v[key]) for v in verd]
        seqs[key] = seq
        up = next((j for j in range(i0 + 1, len(pts)) if seq[j] != ref[key]), None)
        down = next((j for j in range(i0 - 1, -1, -1) if seq[j] != ref[key]), None)
        cands = ([(dist(pts[up]), pts[up - 1], pts[up], "above")] if up is not None else []) + \
            ([(dist(pts[down]), pts[down + 1], pts[down], "below")] if down is not None else [])
        if cands:
            brackets[key] = list(min(cands)[1:])
    for _ in range(rounds):
        ask = {key: _between(a, b, split, spec.log) for key, (a, b, _side) in brackets.items()}
        flat = list(dict.fromkeys(v for vs in ask.values() for v in vs))
        if not flat:
            break
        found = dict(zip(flat, runner.verdicts(test, spec, flat)))
        for key, vs in ask.items():
            br = brackets[key]
            for v in vs:
                if bool(found[v][key]) != ref[key]:
                    br[1] = v
                    break
                br[0] = v
    unit, meaning = FLIP_PARAMETERS[spec.parameter]
    entries = []
    for key in ref:
        e = {"parameter": spec.parameter, "unit": unit, "meaning": meaning, "against": key,
             "held": dict(spec.fixed), "scenarios": list(spec.scenarios), "tested_value": t0,
             "verdict_at_tested": bool(ref[key]),
             "searched": [spec.lo, spec.hi], "grid": "log" if spec.log else "linear",
             "grid_values": pts, "grid_verdicts": seqs[key],
             "grid_changes": sum(a != b for a, b in zip(seqs[key], seqs[key][1:]))}
        if key in brackets:
            a, b, side = brackets[key]
            mid = math.sqrt(a * b) if spec.log and a > 0 and b > 0 else 0.5 * (a + b)
            e.update({"flips_at": mid, "bracket": sorted([a, b]), "side": side, "verdict_beyond": not ref[key]})
        else:
            e.update({"flips_at": None, "bracket": None, "side": None, "verdict_beyond": None})
        lo_n, hi_n = spec.near()
        e["fragile"] = bool(e["flips_at"] is not None and lo_n <= e["flips_at"] <= hi_n)
        e["text"] = flip_text(e)
        entries.append(e)
    return entries


def flip_text(e: dict) -> str:
    """One flip entry of :func:`find_flips` as a sentence of the report.

    Parameters
    ----------
    e : dict
        A flip entry (``against``, ``parameter``, ``unit``, ``tested_value``, ``verdict_at_tested``,
        ``flips_at``, ``bracket``, ``side``, ``searched``, ``held``, ``grid_changes``, or ``method``
        for an analytic one).

    Returns
    -------
    str
        ``"<against>: holds at <parameter> = <tested>; fails above <parameter> = <value> (bracket ...)"``
        or ``"...; no flip found in [lo, hi]"``.
    """
    u = f" {e['unit']}" if e.get("unit") else ""
    held = "".join(f", {k} = {v:g}" for k, v in (e.get("held") or {}).items())
    if e.get("parameter") is None:
        return f"{e['against']}: {e['method']}"
    now = "holds" if e["verdict_at_tested"] else "fails"
    if e["flips_at"] is None:
        return (f"{e['against']}: {now} at {e['parameter']} = {e['tested_value']:g}{u}{held}; no flip found in "
                f"[{e['searched'][0]:g}, {e['searched'][1]:g}]{u}")
    lo, hi = e["bracket"]
    more = f"; the verdict changes {e['grid_changes']} times on the grid, the nearest change given" \
        if e.get("grid_changes", 0) > 1 else ""
    if e.get("fragile"):
        more += f"; fragile: it changes within a factor {1 + FLIP_NEAR:g} of the tested value" if e.get("grid") == "log" \
            else f"; fragile: it changes within {FLIP_NEAR:.0%} of the tested value"
    how = f" ({e['method']})" if e.get("method") else f" (bracket [{lo:.4g}, {hi:.4g}])"
    return (f"{e['against']}: {now} at {e['parameter']} = {e['tested_value']:g}{u}{held}; "
            f"{'holds' if e['verdict_beyond'] else 'fails'} {e['side']} {e['parameter']} = {e['flips_at']:.3g}{u}"
            f"{how}{more}")


def _analytic_flips(claim: Claim) -> tuple:
    """The flips that need no search: the gain condition's K_s, the proof's structural finding.

    Parameters
    ----------
    claim : Claim
        A claim.

    Returns
    -------
    tuple of dict
        Its analytic flip entries (empty for the other claims).
    """
    if claim.key == "gain_condition":
        d_e = float(np.linalg.norm(paper_data.DE_AMPLITUDE))
        e = {"parameter": "Ks", "unit": "N m", "meaning": "robust gain of eq. (20) (with xi_0 = 0)",
             "against": next(iter(claim.verdicts)), "held": {}, "scenarios": [], "tested_value": float(paper_data.KS[0]),
             "verdict_at_tested": bool(next(iter(claim.verdicts.values()))),
             "searched": None, "flips_at": d_e, "bracket": [d_e, d_e], "side": "above", "verdict_beyond": True,
             "method": f"analytic: K_s >= d_e + xi_0 with d_e = sup ||De|| = {d_e:.4g} N m"}
        e["text"] = flip_text(e)
        return (e,)
    if claim.key == "lyapunov_proof":
        return ({"parameter": None, "against": next(iter(claim.verdicts)), "flips_at": None,
                 "method": "not searched: the sign of the robust term (20) as printed, a structural finding, "
                           "not a parameter threshold",
                 "text": f"{next(iter(claim.verdicts))}: not searched: the sign of the robust term (20) as "
                         "printed, a structural finding, not a parameter threshold"},)
    return ()


def find_flips(claims: list, metrics: dict, *, backend: str = "c", duration: float | None = None,
               n_sub: int | None = None, grid: int | None = None, rounds: int = FLIP_ROUNDS,
               split: int = FLIP_SPLIT) -> tuple:
    """For each claim, the value of a named parameter at which each of its verdicts changes.

    For every :class:`FlipSpec` of the claim (:attr:`ClaimTest.flips`): the claim's own judge on
    the metrics of batched runs (:class:`fnnsmc_cg.sim.batch.BatchRollout`, equal to the paper's runs
    to rounding) with the parameter at the grid's values over the range and the tested value; per
    verdict, the change on the grid nearest to the tested value, refined by ``rounds`` rounds of
    ``split`` interior points each (all verdicts of a round in one batched call per run).  Only the
    runs the parameter changes are rerun (Theta_w: the controllers that have it; a plant input:
    every controller the claim reads, in the spec's scenarios); the others, and the runs at the
    paper's own values (the tested one), are the paper's, so the search starts from the claim's
    verdict.  A
    verdict may change more than once over the range; the entry counts the changes on the grid.

    Parameters
    ----------
    claims : list of Claim
        As :func:`evaluate_claims` returned them.
    metrics : mapping
        The paper's ``(scenario, controller, window) -> Metrics`` (as for :func:`evaluate_claims`).
    backend : {"c", "vm"}
        Backend of the batched runs.
    duration : float, optional
        Seconds per run (None: each scenario's own) [s].
    n_sub : int, optional
        RK4 sub-steps per sample (None: the simulator's default).
    grid : int, optional
        Grid points over each range, >= 2 (default: each spec's :attr:`FlipSpec.points`).
    rounds : int
        Bisection rounds, >= 0.
    split : int
        Interior points per round, >= 1.

    Returns
    -------
    (list of Claim, dict)
        The claims with ``flips`` filled (a tuple of entries; empty when nothing is searched) and
        ``{"runs", "calls", "seconds"}`` of the search (runs made, batched calls, wall time [s]).

    Raises
    ------
    ConfigError
        ``grid``, ``rounds`` or ``split`` out of range, and what the batched runs raise.
    """
    from symbolic.errors import check_int
    if grid is not None:
        check_int("grid", grid, 2, ConfigError)
    check_int("rounds", rounds, 0, ConfigError)
    check_int("split", split, 1, ConfigError)
    t0 = time.perf_counter()
    runner = _FlipRunner(metrics, backend, duration, n_sub)
    out = []
    for claim in claims:
        test = CLAIMS.get(claim.key)
        entries = list(_analytic_flips(claim))
        for spec in (test.flips if test is not None else ()):
            entries += _search(test, claim, spec, runner, grid, rounds, split)
        out.append(replace(claim, flips=tuple(entries)))
    return out, {"runs": runner.runs, "calls": runner.calls, "seconds": time.perf_counter() - t0}
