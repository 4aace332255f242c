"""The claims of the paper and how ``fnnsmc-cg paper`` tests each one: one function per claim.

:data:`CLAIMS` maps each claim's key to its :class:`ClaimTest` (what the paper says, where, and
the function that judges it), in the order of the paper; :func:`evaluate_claims` runs them all.
Every test is fixed here before any number is seen; the thresholds ("significantly" = at least a
factor :data:`SIGNIFICANT` on the error norm, ...) are named constants and stated in the report.

A claim's judge takes the :class:`Evidence` (the metrics of every scenario and controller, and
the machine checks) and returns ``(test, verdicts, numbers)``: the test as run (text), the
verdict against each controller FNN-SMC is compared with, and the numbers behind them; or None
when the evidence it needs was not produced (the machine checks of the two proof claims).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from symbolic import paper_data

from fnnsmc_cg.sim.metrics import Metrics
from fnnsmc_cg.presets import CONTROLLERS as CONTROLLER_REGISTRY

__all__ = ["SCENARIOS", "CONTROLLERS", "COMPARED", "BASELINES", "T_SWITCH", "AFTER", "SIGNIFICANT", "EFFECTIVE",
           "HF_CHATTER_LIMIT", "Claim", "ClaimTest", "Evidence", "CLAIMS", "evaluate_claims", "label", "norm_rms",
           "fmt", "fmt_joints"]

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
            ``key``, ``source``, ``text``, ``test``, ``verdicts``, ``holds``, ``numbers``.
        """
        return {"key": self.key, "source": self.source, "text": self.text, "test": self.test,
                "verdicts": dict(self.verdicts), "holds": self.holds, "numbers": self.numbers}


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
    """
    return " / ".join(fmt(v, unit) for v in values)


def _better_every_joint(fnn, other) -> bool:
    """Strictly smaller on every joint (a tie, or inf against inf, is no evidence of "better")."""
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
    """

    key: str
    source: str
    text: str
    judge: Callable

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


#: key -> ClaimTest, in the order of the paper (filled by :func:`_claim` below).
CLAIMS: dict = {}


def _claim(key: str, source: str, text: str):
    """Register the decorated judge as the claim ``key`` of :data:`CLAIMS`."""
    def register(judge):
        CLAIMS[key] = ClaimTest(key, source, text, judge)
        return judge
    return register


@_claim("faster_convergence", "Sec. IV.A, Fig. 4", "converges to the desired trajectory more quickly than PID and AF")
def faster_convergence(ev: Evidence):
    """Settling time of FNN-SMC smaller on every joint (nominal)."""
    st = ev.per_joint("nominal", "settling_time")
    return (f"settling time (|e| stays below {ev.m('nominal', 'fnnsmc').band:g} rad to the end) of FNN-SMC smaller "
            "on every joint",
            {label(c): _better_every_joint(st["fnnsmc"], st[c]) for c in BASELINES},
            "; ".join(f"{label(c)} {fmt_joints(st[c], ' s')}" for c in COMPARED))


@_claim("adaptation_improves", "Sec. IV.A",
        "the scheme with adaptation weights effectively improves the performance of the closed loop")
def adaptation_improves(ev: Evidence):
    """The FNN against its own ablation: RMS of ||e|| at least 1 - EFFECTIVE below, in every scenario."""
    abl = {sc: (ev.norm_rms(sc, "fnnsmc"), ev.norm_rms(sc, "smc")) for sc in SCENARIOS}
    return (f"RMS of ||e|| of FNN-SMC at least {1 - EFFECTIVE:.0%} below the SMC ablation's (FNN off) in every "
            "scenario",
            {label("smc"): all(f <= EFFECTIVE * a for f, a in abl.values())},
            "; ".join(f"{sc} {fmt(f, ' rad')} vs {fmt(a, ' rad')} ({(a - f) / a:+.1%})" for sc, (f, a) in abl.items()))


@_claim("better_tracking", "Sec. IV.A, Fig. 4", "achieves tracking performance better than PID and AF")
def better_tracking(ev: Evidence):
    """RMS tracking error of FNN-SMC smaller on every joint (nominal, whole run)."""
    rms = ev.per_joint("nominal", "rms_error")
    return ("RMS tracking error of FNN-SMC smaller on every joint (nominal, whole run)",
            {label(c): _better_every_joint(rms["fnnsmc"], rms[c]) for c in BASELINES},
            "; ".join(f"{label(c)} {fmt_joints(rms[c], ' rad')}" for c in COMPARED))


@_claim("payload_tracking", "Sec. IV.B, Fig. 6",
        "+2 kg payload: responses and tracking error norm significantly better than PID and AF")
def payload_tracking(ev: Evidence):
    """RMS of ||e|| of FNN-SMC at least SIGNIFICANT times smaller (payload)."""
    nr = {c: ev.norm_rms("payload", c) for c in COMPARED}
    return (f"RMS of ||e|| of FNN-SMC at least {SIGNIFICANT:g}x smaller",
            {label(c): nr["fnnsmc"] * SIGNIFICANT <= nr[c] for c in BASELINES},
            "; ".join(f"{label(c)} {fmt(nr[c], ' rad')}" for c in COMPARED)
            + "; ratios " + ", ".join(f"{label(c)}/FNN-SMC {nr[c] / nr['fnnsmc']:.3g}" for c in BASELINES))


@_claim("payload_torques", "Sec. IV.B, Fig. 6", "+2 kg payload: control torques less and smoother than PID and AF")
def payload_torques(ev: Evidence):
    """RMS torque and chattering index of FNN-SMC both smaller on every joint (payload)."""
    rt = ev.per_joint("payload", "rms_torque")
    ch = ev.per_joint("payload", "chattering_index")
    return ("RMS torque (less) and chattering index mean|tau_k - tau_k-1| (smoother) of FNN-SMC both smaller on "
            "every joint",
            {label(c): _better_every_joint(rt["fnnsmc"], rt[c]) and _better_every_joint(ch["fnnsmc"], ch[c])
             for c in BASELINES},
            "RMS torque [N m] " + "; ".join(f"{label(c)} {fmt_joints(rt[c])}" for c in COMPARED)
            + "; chattering index [N m/sample] " + "; ".join(f"{label(c)} {fmt_joints(ch[c])}" for c in COMPARED))


def _after_switch_on(ev: Evidence) -> dict:
    """``{controller: (nominal, disturbance, increase)}`` of the RMS of ||e|| over t >= T_SWITCH [rad]."""
    d = {}
    for c in COMPARED:
        nom, dis = ev.norm_rms("nominal", c, AFTER), ev.norm_rms("disturbance", c, AFTER)
        d[c] = (nom, dis, dis - nom)
    return d


@_claim("disturbance_sensitivity", "Sec. IV.B, Fig. 7",
        f"disturbance after {T_SWITCH:g} s: PID seriously affected, FNN-SMC only slightly")
def disturbance_sensitivity(ev: Evidence):
    """The increase of the RMS of ||e|| after the switch-on smaller for FNN-SMC than for PID."""
    d = _after_switch_on(ev)
    return (f"increase of the RMS of ||e|| over t >= {T_SWITCH:g} s from the nominal to the disturbance run "
            "smaller for FNN-SMC than for PID",
            {label("pid"): d["fnnsmc"][2] < d["pid"][2]},
            "; ".join(f"{label(c)} {fmt(d[c][0], ' rad')} -> {fmt(d[c][1], ' rad')} "
                      f"(+{fmt(d[c][2], ' rad')}, x{d[c][1] / d[c][0]:.3g})" for c in COMPARED))


@_claim("disturbance_tracking", "Sec. IV.B, Fig. 7",
        "under the disturbance, control performance and robustness better than PID and AF")
def disturbance_tracking(ev: Evidence):
    """RMS of ||e|| after the switch-on of FNN-SMC smaller (disturbance)."""
    d = _after_switch_on(ev)
    return (f"RMS of ||e|| over t >= {T_SWITCH:g} s of FNN-SMC smaller",
            {label(c): d["fnnsmc"][1] < d[c][1] for c in BASELINES},
            "; ".join(f"{label(c)} {fmt(d[c][1], ' rad')}" for c in COMPARED))


@_claim("chattering_removed", "Abstract, Sec. V", "the FNN removes the chattering of the SMC control effort")
def chattering_removed(ev: Evidence):
    """(a) little torque energy above the cut-off, (b) less chattering than the ablation, everywhere."""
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
        "with the robust term (20) and the laws (22), Vdot <= -s^T Kp s (stability, convergence)")
def lyapunov_proof(ev: Evidence):
    """The machine check of the final inequality with (20) as printed (and, for comparison, corrected)."""
    pr, co = ev.checks.get("lyapunov_printed_robust_term"), ev.checks.get("lyapunov_corrected_robust_term")
    if pr is None or co is None:
        return None
    return ("machine check of the final inequality with the robust term as printed (the claim) and with the "
            "sign corrected (for comparison)",
            {"(20) as printed": bool(pr.holds)},
            f"as printed: {'holds' if pr.holds else 'fails'} ({pr.method}); corrected sign: "
            f"{'holds' if co.holds else 'fails'} ({co.method}); see the machine checks below")


@_claim("gain_condition", "eq. (20), Sec. IV.A", f"K_s = d_e + xi_0, with the paper's K_s = {paper_data.KS[0]:g}")
def gain_condition(ev: Evidence):
    """The printed-equation check K_s >= sup ||De|| for the simulated De of eq. (29)."""
    ks = ev.checks.get("printed_eq:Ks_bound")
    if ks is None:
        return None
    return (f"K_s >= sup ||De|| for the simulated De = {paper_data.DE_AMPLITUDE[0]:g} sin t on both joints",
            {"paper gains": bool(ks.holds)}, ks.detail)


def evaluate_claims(metrics: dict, checks: list) -> list:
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

    Returns
    -------
    list of Claim
        In the order of the paper; each with its per-baseline verdicts and the numbers behind them.
        The two proof claims are left out when their machine checks are not in ``checks``.

    Raises
    ------
    KeyError
        A metrics entry the claims need is missing.
    """
    ev = Evidence(metrics, checks)
    return [claim for claim in (test(ev) for test in CLAIMS.values()) if claim is not None]
