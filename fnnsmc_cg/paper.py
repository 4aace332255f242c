"""``fnnsmc-cg paper``: the main job - checks, code generation, the paper's comparison and its report.

Runs, in order:

1. the machine checks of ``fnnsmc-cg check`` on the paper arm (properties, printed-vs-derived,
   Lyapunov proof) -> ``checks.json``;
2. code generation: the embedded bundle of the paper preset (``c/``) and, through the ``"c"``
   simulation backend, the compiled closed loops (cached: a second run compiles nothing);
3. PID, AF, FNN-SMC and the SMC ablation (FNN off) in the ``nominal``, ``payload`` and
   ``disturbance`` scenarios (Section IV, Figs. 4, 6, 7) -> ``metrics.csv``, ``metrics.json``,
   ``fig_<scenario>.png``, ``fig_fnnsmc_internals.png``;
4. the linearised analysis (python-control) -> a report section;
5. ``report.md``: every claim of the paper, the numbers, and whether it holds under the stated
   parameters.  A claim that does not reproduce is reported as not reproduced.

Each claim's test is fixed in :func:`evaluate_claims` before any number is seen; the thresholds
("significantly" = at least a factor 2) are stated in the report.
"""
from __future__ import annotations

import csv
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from symbolic.errors import ConfigError

from .metrics import METRIC_NAMES, Metrics, compute_metrics

__all__ = ["SCENARIOS", "CONTROLLERS", "COMPARED", "Claim", "PaperRun", "run_paper", "evaluate_claims",
           "cli_paper"]

SCENARIOS = ("nominal", "payload", "disturbance")
#: Every controller run in every scenario; the paper compares the first three, SMC is the ablation.
CONTROLLERS = ("pid", "af", "fnnsmc", "smc")
COMPARED = ("pid", "af", "fnnsmc")
LABELS = {"pid": "PID", "af": "AF", "fnnsmc": "FNN-SMC", "smc": "SMC (FNN off)", "ct": "computed torque"}
#: The disturbance of the second experiment is switched on at 3 s.
T_SWITCH = 3.0
#: "significantly better" is read as at least this factor on the error norm.
SIGNIFICANT = 2.0
#: "effectively improves" is read as an RMS error at most this fraction of the FNN-off ablation's.
EFFECTIVE = 0.9
#: The learning-rate study: Theta_w of eq. (22) (the paper's value is 10).
THETA_W_STUDY = (10.0, 100.0, 1000.0, 10000.0)
#: Chattering counts as removed when the torque's energy above the cut-off is below this fraction.
HF_CHATTER_LIMIT = 0.01


@dataclass(frozen=True)
class Claim:
    """One claim of the paper, how it was tested and what was found.

    ``verdicts`` maps what FNN-SMC is compared with (``"PID"``, ``"AF"``, ...) to whether the claim
    holds against it; ``holds`` is True only when it holds against all of them.  The PID of the
    paper is fully specified (Section IV.A); the AF is not (no equations, no gains), so a verdict
    against AF is a verdict against this toolkit's AF (README), not against the paper's.
    """

    key: str
    source: str
    text: str
    test: str
    verdicts: dict
    numbers: str

    @property
    def holds(self) -> bool:
        return all(self.verdicts.values())

    def to_dict(self) -> dict:
        return {"key": self.key, "source": self.source, "text": self.text, "test": self.test,
                "verdicts": dict(self.verdicts), "holds": self.holds, "numbers": self.numbers}


@dataclass
class PaperRun:
    """Everything ``fnnsmc-cg paper`` produced (paths are inside ``out``)."""

    out: Path
    results: dict = field(default_factory=dict)      # (scenario, controller) -> SimulationResult
    metrics: dict = field(default_factory=dict)      # (scenario, controller, window) -> Metrics
    checks: list = field(default_factory=list)
    claims: list = field(default_factory=list)
    sensitivity: list = field(default_factory=list)  # rows of the learning-rate study
    robust: list = field(default_factory=list)       # rows of the printed-vs-corrected (20) comparison
    timings: dict = field(default_factory=dict)
    files: list = field(default_factory=list)


def _norm_rms(m: Metrics) -> float:
    """RMS of ||e||_2 over the joints: sqrt(sum_j rms_j^2) [rad]."""
    return float(math.sqrt(sum(v * v for v in m.rms_error)))


def _fmt(x: float, unit: str = "") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "never"
    return f"{x:.4g}{unit}"


def _joints(values, unit="") -> str:
    return " / ".join(_fmt(v, unit) for v in values)


def _better_every_joint(fnn, other) -> bool:
    return all(a < b for a, b in zip(fnn, other))


def evaluate_claims(metrics: dict, checks: list) -> list:
    """Test each claim of the paper against the measured metrics.

    Parameters
    ----------
    metrics : mapping
        ``(scenario, controller, window) -> Metrics`` for every scenario of :data:`SCENARIOS` and
        controller of :data:`CONTROLLERS`, with ``window`` None (whole run) and
        ``(T_SWITCH, None)`` (after the disturbance switch-on), as :class:`PaperRun` holds them.
    checks : sequence of CheckResult
        The machine checks (``lyapunov_printed_robust_term``, ``lyapunov_corrected_robust_term``
        and ``printed_eq:Ks_bound`` are used when present).

    Returns
    -------
    list of Claim
        In the order of the paper; each with its per-baseline verdicts and the numbers behind them.

    Raises
    ------
    KeyError
        A metrics entry the claims need is missing.
    """
    after = (T_SWITCH, None)
    base = ("pid", "af")
    claims = []

    def m(sc, c, w=None):
        return metrics[(sc, c, w)]

    def per_joint(sc, attr, w=None):
        return {c: getattr(m(sc, c, w), attr) for c in COMPARED + ("smc",)}

    # C1: faster convergence (nominal, Fig. 4)
    st = per_joint("nominal", "settling_time")
    claims.append(Claim(
        "faster_convergence", "Sec. IV.A, Fig. 4",
        "converges to the desired trajectory more quickly than PID and AF",
        f"settling time (|e| stays below {m('nominal', 'fnnsmc').band:g} rad to the end) of FNN-SMC smaller "
        "on every joint",
        {LABELS[c]: _better_every_joint(st["fnnsmc"], st[c]) for c in base},
        "; ".join(f"{LABELS[c]} {_joints(st[c], ' s')}" for c in COMPARED)))
    # C1b: the adaptation weights improve the closed loop (the FNN against its own ablation)
    abl = {sc: (_norm_rms(m(sc, "fnnsmc")), _norm_rms(m(sc, "smc"))) for sc in SCENARIOS}
    claims.append(Claim(
        "adaptation_improves", "Sec. IV.A",
        "the scheme with adaptation weights effectively improves the performance of the closed loop",
        f"RMS of ||e|| of FNN-SMC at least {1 - EFFECTIVE:.0%} below the SMC ablation's (FNN off) in every scenario",
        {"SMC (FNN off)": all(f <= EFFECTIVE * a for f, a in abl.values())},
        "; ".join(f"{sc} {_fmt(f, ' rad')} vs {_fmt(a, ' rad')} ({(a - f) / a:+.1%})" for sc, (f, a) in abl.items())))
    # C2: better tracking (nominal)
    rms = per_joint("nominal", "rms_error")
    claims.append(Claim(
        "better_tracking", "Sec. IV.A, Fig. 4", "achieves tracking performance better than PID and AF",
        "RMS tracking error of FNN-SMC smaller on every joint (nominal, whole run)",
        {LABELS[c]: _better_every_joint(rms["fnnsmc"], rms[c]) for c in base},
        "; ".join(f"{LABELS[c]} {_joints(rms[c], ' rad')}" for c in COMPARED)))
    # C3: payload, tracking error norm significantly better
    nr = {c: _norm_rms(m("payload", c)) for c in COMPARED}
    claims.append(Claim(
        "payload_tracking", "Sec. IV.B, Fig. 6",
        "+2 kg payload: responses and tracking error norm significantly better than PID and AF",
        f"RMS of ||e|| of FNN-SMC at least {SIGNIFICANT:g}x smaller",
        {LABELS[c]: nr["fnnsmc"] * SIGNIFICANT <= nr[c] for c in base},
        "; ".join(f"{LABELS[c]} {_fmt(nr[c], ' rad')}" for c in COMPARED)
        + "; ratios " + ", ".join(f"{LABELS[c]}/FNN-SMC {nr[c] / nr['fnnsmc']:.3g}" for c in base)))
    # C4: payload, smaller and smoother torques
    rt = per_joint("payload", "rms_torque")
    ch = per_joint("payload", "chattering_index")
    claims.append(Claim(
        "payload_torques", "Sec. IV.B, Fig. 6",
        "+2 kg payload: control torques less and smoother than PID and AF",
        "RMS torque (less) and chattering index mean|tau_k - tau_k-1| (smoother) of FNN-SMC both smaller on "
        "every joint",
        {LABELS[c]: _better_every_joint(rt["fnnsmc"], rt[c]) and _better_every_joint(ch["fnnsmc"], ch[c])
         for c in base},
        "RMS torque [N m] " + "; ".join(f"{LABELS[c]} {_joints(rt[c])}" for c in COMPARED)
        + "; chattering index [N m/sample] " + "; ".join(f"{LABELS[c]} {_joints(ch[c])}" for c in COMPARED)))
    # C5: disturbance, PID seriously affected, FNN-SMC only slightly
    d = {}
    for c in COMPARED:
        nom, dis = _norm_rms(m("nominal", c, after)), _norm_rms(m("disturbance", c, after))
        d[c] = (nom, dis, dis - nom)
    claims.append(Claim(
        "disturbance_sensitivity", "Sec. IV.B, Fig. 7",
        "disturbance after 3 s: PID seriously affected, FNN-SMC only slightly",
        f"increase of the RMS of ||e|| over t >= {T_SWITCH:g} s from the nominal to the disturbance run "
        "smaller for FNN-SMC than for PID",
        {"PID": d["fnnsmc"][2] < d["pid"][2]},
        "; ".join(f"{LABELS[c]} {_fmt(d[c][0], ' rad')} -> {_fmt(d[c][1], ' rad')} "
                  f"(+{_fmt(d[c][2], ' rad')}, x{d[c][1] / d[c][0]:.3g})" for c in COMPARED)))
    # C6: disturbance, better than PID and AF
    claims.append(Claim(
        "disturbance_tracking", "Sec. IV.B, Fig. 7",
        "under the disturbance, control performance and robustness better than PID and AF",
        f"RMS of ||e|| over t >= {T_SWITCH:g} s of FNN-SMC smaller",
        {LABELS[c]: d["fnnsmc"][1] < d[c][1] for c in base},
        "; ".join(f"{LABELS[c]} {_fmt(d[c][1], ' rad')}" for c in COMPARED)))
    # C7: chattering removed
    hf = {sc: m(sc, "fnnsmc").hf_energy_fraction for sc in SCENARIOS}
    chf = {sc: m(sc, "fnnsmc").chattering_index for sc in SCENARIOS}
    chs = {sc: m(sc, "smc").chattering_index for sc in SCENARIOS}
    cut = m("nominal", "fnnsmc").cutoff_hz
    claims.append(Claim(
        "chattering_removed", "Abstract, Sec. V",
        "the FNN removes the chattering of the SMC control effort",
        f"(a) FNN-SMC torque energy above {cut:g} Hz below {HF_CHATTER_LIMIT:.0%} on every joint in every "
        "scenario; (b) its chattering index below the SMC ablation's (FNN off) on every joint in every scenario",
        {f"(a) HF energy < {HF_CHATTER_LIMIT:.0%}": all(v < HF_CHATTER_LIMIT for sc in SCENARIOS for v in hf[sc]),
         "(b) vs SMC (FNN off)": all(_better_every_joint(chf[sc], chs[sc]) for sc in SCENARIOS)},
        "HF energy fraction " + "; ".join(f"{sc} {_joints(hf[sc])}" for sc in SCENARIOS)
        + "; chattering index FNN-SMC vs SMC " + "; ".join(f"{sc} {_joints(chf[sc])} vs {_joints(chs[sc])}"
                                                          for sc in SCENARIOS)))
    # C8: the stability proof, and the gain condition it needs
    by = {r.name: r for r in checks}
    pr, co = by.get("lyapunov_printed_robust_term"), by.get("lyapunov_corrected_robust_term")
    if pr is not None and co is not None:
        claims.append(Claim(
            "lyapunov_proof", "Theorem 1, eqs. (23)-(28)",
            "with the robust term (20) and the laws (22), Vdot <= -s^T Kp s (stability, convergence)",
            "machine check of the final inequality with the robust term as printed (the claim) and with the "
            "sign corrected (for comparison)",
            {"(20) as printed": bool(pr.holds)},
            f"as printed: {'holds' if pr.holds else 'fails'} ({pr.method}); corrected sign: "
            f"{'holds' if co.holds else 'fails'} ({co.method}); see the machine checks below"))
    ks = by.get("printed_eq:Ks_bound")
    if ks is not None:
        claims.append(Claim(
            "gain_condition", "eq. (20), Sec. IV.A", "K_s = d_e + xi_0, with the paper's K_s = 0.09",
            "K_s >= sup ||De|| for the simulated De = 0.5 sin t on both joints",
            {"paper gains": bool(ks.holds)}, ks.detail))
    return claims


#: The torque axis of the comparison figures is scaled to the torques after this time [s], so the
#: PID's start-up spike (Kd qdot_des(0) = 500 * 0.5 pi = 785 N m) does not flatten the rest.
T_SKIP_PLOT = 0.05


def _torque_range(results) -> tuple:
    vals = np.concatenate([r.tau[r.t >= T_SKIP_PLOT].ravel() for r in results])
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.1 * (hi - lo or 1.0)
    return lo - pad, hi + pad


def learning_rate_study(thetas=THETA_W_STUDY, *, backend: str = "c", duration: float | None = None,
                        known: dict | None = None) -> list:
    """FNN-SMC with the weight-learning rate Theta_w of eq. (22) varied, all else the preset.

    Parameters
    ----------
    thetas : sequence of float
        The Theta_w values [-] (the paper's is 10).
    backend : {"c", "vm"}
        Simulation backend.
    duration : float, optional
        Seconds per run (default: the scenario's).
    known : mapping, optional
        Theta_w -> already-run ``{scenario: SimulationResult}`` (the preset's own runs), not rerun.

    Returns
    -------
    list of dict
        One row per Theta_w: ``{"theta_w", "nominal_rms", "payload_rms", "disturbance_rms_after",
        "max_W_norm", "chattering_nominal"}`` (per-joint tuples; RMS in rad, ||W||_F in N m, the
        chattering index in N m per sample).
    """
    from . import presets
    from .simulate import simulate

    rows = []
    for th in thetas:
        runs = dict((known or {}).get(float(th), {}))
        if len(runs) < len(SCENARIOS):
            ctrl = presets.paper_fnnsmc(Theta_w=float(th), name="paper_fnnsmc_study")
            for sc in SCENARIOS:
                if sc not in runs:
                    runs[sc] = simulate(ctrl, sc, backend=backend, duration=duration)
        rows.append({
            "theta_w": float(th),
            "nominal_rms": compute_metrics(runs["nominal"]).rms_error,
            "payload_rms": compute_metrics(runs["payload"]).rms_error,
            "disturbance_rms_after": compute_metrics(runs["disturbance"], window=(T_SWITCH, None)).rms_error,
            "max_W_norm": tuple(float(np.max(runs[sc].signal("W_norm"))) for sc in SCENARIOS),
            "chattering_nominal": compute_metrics(runs["nominal"]).chattering_index,
        })
    return rows


def robust_term_study(*, backend: str = "c", duration: float | None = None, corrected: dict | None = None) -> list:
    """FNN-SMC with the robust term (20) as printed against the corrected sign, in every scenario.

    Parameters
    ----------
    backend : {"c", "vm"}
        Simulation backend.
    duration : float, optional
        Seconds per run (default: the scenario's).
    corrected : mapping, optional
        ``{scenario: SimulationResult}`` of the corrected (default) FNN-SMC, already run.

    Returns
    -------
    list of dict
        One row per scenario: ``{"scenario", "corrected_rms", "printed_rms"}`` with the RMS of
        ||e|| [rad] over the whole run, and ``"corrected_max_torque"``, ``"printed_max_torque"``
        (per joint, [N m]).
    """
    from . import presets
    from .simulate import simulate

    ctrl = presets.get_controller("fnnsmc_printed")
    rows = []
    for sc in SCENARIOS:
        cor = (corrected or {}).get(sc) or simulate("fnnsmc", sc, backend=backend, duration=duration)
        pri = simulate(ctrl, sc, backend=backend, duration=duration)
        mc, mp = compute_metrics(cor), compute_metrics(pri)
        rows.append({"scenario": sc, "corrected_rms": _norm_rms(mc), "printed_rms": _norm_rms(mp),
                     "corrected_max_torque": mc.max_torque, "printed_max_torque": mp.max_torque})
    return rows


def _robust_table(run: PaperRun) -> str:
    lines = ["| scenario | RMS ||e||, corrected (20) [rad] | RMS ||e||, (20) as printed [rad] | printed / corrected | "
             "max torque corrected / printed [N m] |", "|---|---|---|---|---|"]
    for row in run.robust:
        lines.append(f"| {row['scenario']} | {_fmt(row['corrected_rms'])} | {_fmt(row['printed_rms'])} | "
                     f"{row['printed_rms'] / row['corrected_rms']:.3g} | {_joints(row['corrected_max_torque'])} vs "
                     f"{_joints(row['printed_max_torque'])} |")
    from .presets import get_controller
    p = get_controller("fnnsmc").params
    worst = max(abs(row["printed_rms"] / row["corrected_rms"] - 1.0) for row in run.robust)
    return (f"The sign error of (20) breaks the proof (machine checks); in simulation, with the preset's "
            f"gamma eta = {p['gamma'] * p['eta']:.3g} N m, it changes the RMS of ||e|| by at most "
            f"{worst:.1%}.\n\n" + "\n".join(lines))


def _study_table(run: PaperRun) -> str:
    from .presets import ALPHA_W, THETA_W
    lines = ["| controller | nominal RMS e [rad] | payload RMS e [rad] | disturbance RMS e, t >= 3 s [rad] | "
             "max ||W||_F nominal / payload / disturbance [N m] | chattering index nominal [N m/sample] |",
             "|---|---|---|---|---|---|"]
    for row in run.sensitivity:
        tag = " (paper)" if row["theta_w"] == THETA_W else ""
        lines.append(f"| FNN-SMC, Theta_w = {row['theta_w']:g}{tag} | {_joints(row['nominal_rms'])} | "
                     f"{_joints(row['payload_rms'])} | {_joints(row['disturbance_rms_after'])} | "
                     f"{_joints(row['max_W_norm'])} | {_joints(row['chattering_nominal'])} |")
    for c in ("smc", "af", "pid"):
        lines.append(f"| {LABELS[c]} | {_joints(run.metrics[('nominal', c, None)].rms_error)} | "
                     f"{_joints(run.metrics[('payload', c, None)].rms_error)} | "
                     f"{_joints(run.metrics[('disturbance', c, (T_SWITCH, None))].rms_error)} | - | "
                     f"{_joints(run.metrics[('nominal', c, None)].chattering_index)} |")
    return (f"Only Theta_w changes (alpha_w = {ALPHA_W:g} N m still bounds ||W||_F by projection). This is "
            "a measurement of how much the FNN can contribute, not a retuning: the claims above use the "
            "paper's Theta_w.\n\n" + "\n".join(lines))


def _write_metrics(run: PaperRun) -> None:
    rows = []
    doc = {}
    for (sc, c, w), met in run.metrics.items():
        wname = "whole" if w is None else f"t>={w[0]:g}"
        d = met.to_dict()
        doc.setdefault(sc, {}).setdefault(c, {})[wname] = d
        for name in METRIC_NAMES:
            for j, v in enumerate(d[name]):
                rows.append([sc, c, wname, name, j + 1, "" if v is None else repr(v)])
    p = run.out / "metrics.csv"
    with p.open("w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["scenario", "controller", "window", "metric", "joint", "value"])
        wr.writerows(rows)
    run.files.append(p)
    p = run.out / "metrics.json"
    p.write_text(json.dumps({"metrics": doc, "settings": next(iter(run.metrics.values())).settings()},
                            indent=2) + "\n")
    run.files.append(p)


def _metrics_table(run: PaperRun, scenario: str, window=None) -> str:
    cols = ("rms_error", "max_error_last_half", "settling_time", "rms_torque", "max_torque", "chattering_index",
            "hf_energy_fraction")
    head = "| controller | " + " | ".join(cols) + " |"
    lines = [head, "|" + "---|" * (len(cols) + 1)]
    for c in CONTROLLERS:
        met = run.metrics[(scenario, c, window)]
        lines.append(f"| {LABELS[c]} | " + " | ".join(_joints(getattr(met, k)) for k in cols) + " |")
    return "\n".join(lines)


def _controller_params() -> dict:
    from .presets import get_controller
    skip = {"delta0", "rho0", "rule_weights", "model", "Ts"}
    return {c: {k: v for k, v in get_controller(c).params.items() if k not in skip} for c in CONTROLLERS}


def _param(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, tuple) and all(isinstance(x, (int, float)) for x in v):
        return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"
    return str(v)


def _report(run: PaperRun, lin_section: str | None, bundle_note: str) -> str:
    from .presets import TS
    out = ["# fnnsmc-cg paper: reproduction report", "",
           "Generated by `fnnsmc-cg paper`. Every number below was measured by this run; the claim tests "
           "were fixed in `fnnsmc_cg/paper.py` before the runs.", "",
           f"Sample time Ts = {TS:g} s, RK4 plant with zero-order-held torque; values per joint are "
           "`joint 1 / joint 2`.", "", "## Claims of the paper", "",
           "How to read the verdicts: each comparative claim is judged separately against each controller the "
           "paper compares with. The PID is fully specified by the paper (Section IV.A), so a verdict against PID "
           "tests the paper. The paper gives neither equations nor gains for its AF; the AF here is this "
           "toolkit's (README, assumptions row 28), its open parameters chosen by the same selection rule as the "
           "FNN-SMC's open parameters, so a verdict against AF tests the claim against that AF only. "
           "'SMC (FNN off)' is the FNN-SMC with W = 0 and no adaptation: the ablation that isolates the FNN.", "",
           "| claim | source | test | holds | numbers |", "|---|---|---|---|---|"]
    for cl in run.claims:
        verdict = "; ".join(f"{k}: {'yes' if v else '**no**'}" for k, v in cl.verdicts.items())
        out.append(f"| {cl.text} | {cl.source} | {cl.test} | {'**holds**' if cl.holds else '**not reproduced**'} "
                   f"({verdict}) | {cl.numbers} |")
    out += ["", f"{sum(c.holds for c in run.claims)} of {len(run.claims)} claims hold under the stated parameters.",
            ""]
    for sc in SCENARIOS:
        out += [f"## Scenario `{sc}`", "", _metrics_table(run, sc), ""]
        if sc == "disturbance":
            out += [f"After the disturbance is switched on (t >= {T_SWITCH:g} s):", "",
                    _metrics_table(run, sc, (T_SWITCH, None)), ""]
        out += [f"![{sc}](fig_{sc}.png)", ""]
    out += ["## Parameters", "", "Every number below is the preset's (`fnnsmc_cg/presets.py`); the README's "
            "\"Assumptions and corrections\" table says where each one comes from.", ""]
    out += [f"- {LABELS[c]}: " + ", ".join(f"{k} = {_param(v)}" for k, v in params.items())
            for c, params in _controller_params().items()]
    out.append("")
    out += ["## How much does the FNN contribute? (learning rate of eq. 22)", "", _study_table(run), ""]
    out += ["## The robust term (20) as printed, in simulation", "", _robust_table(run), ""]
    out += ["## FNN-SMC internals", "", "V(t) = 1/2 s^T M_R s + 1/2 sigma^T P sigma (the computable part of "
            "eq. 23) and ||W||_F(t):", "", "![internals](fig_fnnsmc_internals.png)", ""]
    failed = [r for r in run.checks if not r.holds]
    out += ["## Machine checks", "",
            f"{len(run.checks)} checks ran (`checks.json`); {len(failed)} did not hold:", ""]
    for r in failed:
        out.append(f"- `{r.name}` ({r.method}): {r.detail}")
    out.append("")
    if lin_section:
        out += ["## Linearised analysis (python-control)", "", lin_section, ""]
    out += ["## Generated code", "", bundle_note, "", "## Timings", ""]
    out += [f"- {k}: {v:.2f} s" for k, v in run.timings.items()]
    out.append("")
    return "\n".join(out)


def run_paper(out="paper_out", *, backend: str = "c", duration: float | None = None,
              log: Callable[[str], None] | None = None) -> PaperRun:
    """Run the whole job into the directory ``out`` (created); see the module docstring.

    Parameters
    ----------
    out : path
        Output directory (created with its parents).
    backend : {"c", "vm"}
        Simulation backend (``"c"``: compiled and cached).
    duration : float, optional
        Seconds per run, > 3 s (default: the scenarios' 10 s).
    log : callable, optional
        ``log(message)`` for progress lines.

    Returns
    -------
    PaperRun
        Results, metrics, checks, claims, studies, timings and the files written.

    Raises
    ------
    ConfigError
        ``out`` exists and is not a directory, bad backend or duration.
    """
    from .checks import format_table, run_checks, write_json
    from .plots import plot_comparison, plot_fnnsmc_internals, save_png
    from .simulate import simulate

    log = log or (lambda msg: None)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"out: expected a directory, got the file {str(out)!r}")
    out.mkdir(parents=True, exist_ok=True)
    run = PaperRun(out=out)
    t_all = time.perf_counter()

    t0 = time.perf_counter()
    log("checks: properties, printed equations, Lyapunov proof ...")
    run.checks = run_checks("paper")
    run.files.append(write_json(run.checks, out / "checks.json"))
    (out / "checks.txt").write_text(format_table(run.checks) + "\n")
    run.timings["checks"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    log("codegen: embedded bundle of the paper preset ...")
    bundle_note = _write_bundle(out / "c")
    run.timings["codegen (bundle)"] = time.perf_counter() - t0

    for sc in SCENARIOS:
        for c in CONTROLLERS:
            t0 = time.perf_counter()
            res = simulate(c, sc, backend=backend, duration=duration)
            run.results[(sc, c)] = res
            run.metrics[(sc, c, None)] = compute_metrics(res)
            if res.duration > T_SWITCH:
                run.metrics[(sc, c, (T_SWITCH, None))] = compute_metrics(res, window=(T_SWITCH, None))
            run.timings[f"simulate {c} {sc} ({res.backend})"] = time.perf_counter() - t0
            log(f"simulate: {LABELS[c]:>14} in {sc:<11} backend {res.backend}: "
                f"{time.perf_counter() - t0:.2f} s")
    _write_metrics(run)
    for sc in SCENARIOS:
        shown = [run.results[(sc, c)] for c in COMPARED]
        fig = plot_comparison(shown, torque_ylim=_torque_range(shown),
                              title=f"{sc}: PID, AF and FNN-SMC (cf. Figs. 4, 6, 7); torque axis from "
                                    f"t >= {T_SKIP_PLOT:g} s (PID's Kd qdot_des(0) spike clipped)")
        run.files.append(save_png(fig, out / f"fig_{sc}.png"))
    fig = plot_fnnsmc_internals([run.results[(sc, "fnnsmc")] for sc in SCENARIOS])
    run.files.append(save_png(fig, out / "fig_fnnsmc_internals.png"))

    t0 = time.perf_counter()
    log("study: FNN-SMC learning rate Theta_w ...")
    from .presets import THETA_W
    run.sensitivity = learning_rate_study(
        backend=backend, duration=duration,
        known={THETA_W: {sc: run.results[(sc, "fnnsmc")] for sc in SCENARIOS}})
    run.timings["learning-rate study"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    log("study: robust term (20) as printed ...")
    run.robust = robust_term_study(backend=backend, duration=duration,
                                   corrected={sc: run.results[(sc, "fnnsmc")] for sc in SCENARIOS})
    run.timings["robust-term study"] = time.perf_counter() - t0

    if all((sc, c, (T_SWITCH, None)) in run.metrics for sc in SCENARIOS for c in CONTROLLERS):
        run.claims = evaluate_claims(run.metrics, run.checks)
    else:
        raise ConfigError(f"duration: expected more than {T_SWITCH:g} s so the disturbance experiment "
                          f"can be evaluated, got {duration!r}")

    t0 = time.perf_counter()
    log("linearize: python-control analysis ...")
    lin_section = _linear_section(run)
    run.timings["linearize"] = time.perf_counter() - t0
    run.timings["total"] = time.perf_counter() - t_all

    p = out / "report.md"
    p.write_text(_report(run, lin_section, bundle_note))
    run.files.append(p)
    p = out / "claims.json"
    p.write_text(json.dumps({"claims": [c.to_dict() for c in run.claims]}, indent=2) + "\n")
    run.files.append(p)
    return run


def _write_bundle(where: Path) -> str:
    from .bundle import build_bundle
    bundle = build_bundle("paper", "double")
    paths = bundle.write(where)
    return (f"The embedded bundle of the paper preset ({bundle.controller}, double) was written to `c/` "
            f"({len(paths)} files; `make -C c` builds the closed-loop example). The checked-in copy is "
            "`generated/paper/`.")


def _linear_section(run: PaperRun) -> str:
    from .linearize import linearization_report_section
    sims = {c: run.results[("disturbance", c)] for c in ("pid", "fnnsmc")}
    return linearization_report_section(simulations=sims, plot_dir=run.out / "linear", heading="###",
                                        link_prefix="linear/")


def cli_paper(args) -> int:
    """``fnnsmc-cg paper [--out DIR] [--backend c|vm] [--duration S]``: run :func:`run_paper`, print a summary.

    Parameters
    ----------
    args : argparse.Namespace
        ``out``, ``backend``, ``duration`` (seconds or None).

    Returns
    -------
    int
        0 (the job ran; claims that do not hold are findings, not errors).

    Raises
    ------
    ConfigError
        ``duration`` not above 3 s (the disturbance starts at 3 s), and what :func:`run_paper` raises.
    """
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > T_SWITCH):
        raise ConfigError(f"duration: expected a time > {T_SWITCH:g} s, got {args.duration!r}")

    def log(msg):
        sys.stderr.write(f"paper: {msg}\n")
        sys.stderr.flush()

    run = run_paper(args.out, backend=args.backend, duration=args.duration, log=log)
    n_files = sum(1 for p in Path(run.out).rglob("*") if p.is_file())
    print(f"wrote {n_files} files to {run.out} in {run.timings['total']:.1f} s")
    for cl in run.claims:
        verdict = ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in cl.verdicts.items())
        print(f"  {'holds         ' if cl.holds else 'not reproduced'}  {cl.text} ({verdict})")
    print(f"report: {run.out / 'report.md'}")
    return 0
