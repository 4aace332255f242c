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
   parameters.  A claim that does not reproduce is reported as not reproduced.  Each claim states
   the conditions it was tested under and, from a small targeted search on the batched compiled
   loop (:func:`fnnsmc_cg.report.claims.find_flips`, made after the studies unless ``flips=False``),
   the value of one named parameter at which each verdict changes, or the range searched without
   a change (``claims.json``: ``conditions``, ``flips``).

With two cores the work is shared by two processes: a second one starts with the linearised
analysis and then takes the parts of the checks and the figures, and this one takes back whatever it
has not started once the runs and studies are made (``_run_into``); the outputs are the same
either way, byte for byte.

Each claim's test is fixed in :mod:`fnnsmc_cg.report.claims` (one function per claim, :data:`~fnnsmc_cg.report.claims.CLAIMS`)
before any number is seen; the thresholds ("significantly" = at least a factor 2) are stated in the report.
Every JSON file is written by the rule of :mod:`symbolic.jsonable`.

The command's options and handler are :mod:`fnnsmc_cg.cli.paper`; this module is the library (the
second process runs functions of this module, pickled by its path).
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import csv
import math
import multiprocessing
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from symbolic import paper_data
from symbolic.bounds import check_whole_samples
from symbolic.errors import ConfigError, check_duration
from symbolic.jsonable import jsonable, write_json

from fnnsmc_cg import presets
from fnnsmc_cg.lifetime import exit_with_parent
from fnnsmc_cg.export import build_bundle
from fnnsmc_cg.checks import check_parts, format_table, run_check_part
from fnnsmc_cg.checks import write_json as write_checks_json
from fnnsmc_cg.report.claims import (AFTER, COMPARED, CONTROLLERS, INTEGRATOR, SCENARIOS, T_SWITCH, Claim,
                                     conditions_text, evaluate_claims, find_flips, fmt, fmt_joints, gains_text, label,
                                     norm_rms)
from fnnsmc_cg.sim.metrics import METRIC_NAMES, compute_metrics
from fnnsmc_cg.sim.simulate import MAX_SAMPLES, simulate

__all__ = ["SCENARIOS", "CONTROLLERS", "COMPARED", "T_SWITCH", "THETA_W_STUDY", "Claim", "PaperRun", "run_paper",
           "evaluate_claims", "learning_rate_study", "robust_term_study", "compensation_study", "check_paper_duration"]

#: The learning-rate study: Theta_w of eq. (22), the paper's value first.
THETA_W_STUDY = (paper_data.THETA_W, 100.0, 1000.0, 10000.0)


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
    compensation: list = field(default_factory=list)  # rows of the paper-vs-full compensation comparison
    flips: dict | None = None                        # claim key -> flip entries (find_flips), None: not searched
    flip_stats: dict = field(default_factory=dict)   # runs, batched calls and seconds of the flip search
    timings: dict = field(default_factory=dict)
    files: list = field(default_factory=list)
    n_files: int = 0                                 # files written, the bundle and plots included


def check_paper_duration(duration) -> float | None:
    """Check the ``duration`` of the paper's runs: None (the scenarios' own) or a time > :data:`T_SWITCH`.

    Parameters
    ----------
    duration : float or None
        Seconds per run.

    Returns
    -------
    float or None
        ``duration`` as a float (None unchanged).

    Raises
    ------
    ConfigError
        Not a finite number above the disturbance switch-on time (3 s, Section IV.B): the
        disturbance experiment could not be evaluated; or more than
        :data:`fnnsmc_cg.sim.simulate.MAX_SAMPLES` samples of the preset's Ts.
    """
    if duration is None:
        return None
    try:
        value = check_duration("duration", duration)
    except ConfigError:
        value = None
    if value is None or not value > T_SWITCH:
        raise ConfigError(f"duration: expected a time > {T_SWITCH:g} s (the disturbance of Sec. IV.B starts at "
                          f"{T_SWITCH:g} s), got {duration!r}")
    check_whole_samples("duration", value, presets.TS)
    if value < T_SWITCH + 2 * presets.TS:   # the disturbance window needs samples (else: a failure after codegen)
        raise ConfigError(f"duration: expected at least {T_SWITCH + 2 * presets.TS:g} s (two samples of the "
                          f"disturbance after {T_SWITCH:g} s, Sec. IV.B), got {duration!r}")
    return check_duration("duration", value, presets.TS, MAX_SAMPLES)  # the runs' sample limit, checked up front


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
    rows = []
    base = presets.get_controller("fnnsmc")
    for th in thetas:
        runs = dict((known or {}).get(float(th), {}))
        if len(runs) < len(SCENARIOS):
            # Theta_w is a run-time parameter: the preset's compiled loop serves every value (no rebuild)
            p = base.param_vector(Theta_w=float(th))
            for sc in SCENARIOS:
                if sc not in runs:
                    runs[sc] = simulate(base, sc, backend=backend, duration=duration, params=p)
        nominal = compute_metrics(runs["nominal"])
        rows.append({
            "theta_w": float(th),
            "nominal_rms": nominal.rms_error,
            "payload_rms": compute_metrics(runs["payload"]).rms_error,
            "disturbance_rms_after": compute_metrics(runs["disturbance"], window=AFTER).rms_error,
            "max_W_norm": tuple(float(np.max(runs[sc].signal("W_norm"))) for sc in SCENARIOS),
            "chattering_nominal": nominal.chattering_index,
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
    ctrl = presets.get_controller("fnnsmc_printed")
    rows = []
    for sc in SCENARIOS:
        cor = (corrected or {}).get(sc) or simulate("fnnsmc", sc, backend=backend, duration=duration)
        pri = simulate(ctrl, sc, backend=backend, duration=duration)
        mc, mp = compute_metrics(cor), compute_metrics(pri)
        rows.append({"scenario": sc, "corrected_rms": norm_rms(mc), "printed_rms": norm_rms(mp),
                     "corrected_max_torque": mc.max_torque, "printed_max_torque": mp.max_torque})
    return rows


def compensation_study(*, backend: str = "c", duration: float | None = None, paper: dict | None = None) -> list:
    """FNN-SMC with the ``full`` nominal compensation against eq. (17) as printed, in every scenario.

    ``full`` is ``M_R (qddot_des + Lambda edot) + C_R (qdot_des + Lambda e) + G_R + F_R`` with the
    FNN learning only the model mismatch (:func:`symbolic.control.fnnsmc.fnnsmc_controller`); same gains.

    Parameters
    ----------
    backend : {"c", "vm"}
        Simulation backend.
    duration : float, optional
        Seconds per run (default: the scenario's).
    paper : mapping, optional
        ``{scenario: SimulationResult}`` of the preset (``compensation="paper"``), already run.

    Returns
    -------
    list of dict
        One row per scenario: ``{"scenario", "paper_rms", "full_rms"}`` (per joint [rad]) and
        ``"paper_max_torque"``, ``"full_max_torque"`` (per joint [N m]).
    """
    ctrl = presets.get_controller("fnnsmc", compensation="full", name="paper_fnnsmc_full")
    rows = []
    for sc in SCENARIOS:
        pap = (paper or {}).get(sc) or simulate("fnnsmc", sc, backend=backend, duration=duration)
        ful = simulate(ctrl, sc, backend=backend, duration=duration)
        mp, mf = compute_metrics(pap), compute_metrics(ful)
        rows.append({"scenario": sc, "paper_rms": mp.rms_error, "full_rms": mf.rms_error,
                     "paper_max_torque": mp.max_torque, "full_max_torque": mf.max_torque})
    return rows


def _compensation_table(run: PaperRun) -> str:
    lines = ["| scenario | RMS e, eq. (17) as printed [rad] | RMS e, full compensation [rad] | "
             "max torque printed / full [N m] |", "|---|---|---|---|"]
    for row in run.compensation:
        lines.append(f"| {row['scenario']} | {fmt_joints(row['paper_rms'])} | {fmt_joints(row['full_rms'])} | "
                     f"{fmt_joints(row['paper_max_torque'])} vs {fmt_joints(row['full_max_torque'])} |")
    return ("Eq. (17) leaves M q''_d + (M Lambda + C) q'_d + C Lambda q_d for the FNN to learn; the `full` "
            "compensation M_R (q''_d + Lambda e') + C_R (q'_d + Lambda e) + G_R + F_R leaves it only the model "
            "mismatch (same gains). The claims above stay on the paper's form.\n\n" + "\n".join(lines))


def _robust_table(run: PaperRun) -> str:
    lines = ["| scenario | RMS ||e||, corrected (20) [rad] | RMS ||e||, (20) as printed [rad] | printed / corrected | "
             "max torque corrected / printed [N m] |", "|---|---|---|---|---|"]
    for row in run.robust:
        lines.append(f"| {row['scenario']} | {fmt(row['corrected_rms'])} | {fmt(row['printed_rms'])} | "
                     f"{row['printed_rms'] / row['corrected_rms']:.3g} | {fmt_joints(row['corrected_max_torque'])} vs "
                     f"{fmt_joints(row['printed_max_torque'])} |")
    p = presets.get_controller("fnnsmc").params
    worst = max(abs(row["printed_rms"] / row["corrected_rms"] - 1.0) for row in run.robust)
    return (f"The sign error of (20) breaks the proof (machine checks); in simulation, with the preset's "
            f"gamma eta = {p['gamma'] * p['eta']:.3g} N m, it changes the RMS of ||e|| by at most "
            f"{worst:.1%}.\n\n" + "\n".join(lines))


def _study_table(run: PaperRun) -> str:
    lines = ["| controller | nominal RMS e [rad] | payload RMS e [rad] | "
             f"disturbance RMS e, t >= {T_SWITCH:g} s [rad] | max ||W||_F nominal / payload / disturbance [N m] | "
             "chattering index nominal [N m/sample] |",
             "|---|---|---|---|---|---|"]
    for row in run.sensitivity:
        tag = " (paper)" if row["theta_w"] == paper_data.THETA_W else ""
        lines.append(f"| FNN-SMC, Theta_w = {row['theta_w']:g}{tag} | {fmt_joints(row['nominal_rms'])} | "
                     f"{fmt_joints(row['payload_rms'])} | {fmt_joints(row['disturbance_rms_after'])} | "
                     f"{fmt_joints(row['max_W_norm'])} | {fmt_joints(row['chattering_nominal'])} |")
    for c in reversed([c for c in CONTROLLERS if presets.CONTROLLERS.get(c).role != "proposed"]):  # smc, af, pid
        lines.append(f"| {label(c)} | {fmt_joints(run.metrics[('nominal', c, None)].rms_error)} | "
                     f"{fmt_joints(run.metrics[('payload', c, None)].rms_error)} | "
                     f"{fmt_joints(run.metrics[('disturbance', c, AFTER)].rms_error)} | - | "
                     f"{fmt_joints(run.metrics[('nominal', c, None)].chattering_index)} |")
    return (f"Only Theta_w changes (alpha_w = {presets.ALPHA_W:g} N m still bounds ||W||_F by projection). This is "
            "a measurement of how much the FNN can contribute, not a retuning: the claims above use the "
            "paper's Theta_w.\n\n" + "\n".join(lines))


def _write_metrics(run: PaperRun) -> None:
    """``metrics.csv`` (one row per value; a non-finite value is an empty cell) and ``metrics.json``.

    ``metrics.json``: ``{"metrics": {scenario: {controller: {window: {metric: [per joint]}}}},
    "diverged": {scenario: {controller: null or {"t", "reason", "signal"}}}, "settings": ...}``.
    """
    rows = []
    doc, diverged = {}, {}
    for (sc, c, w), met in run.metrics.items():
        wname = "whole" if w is None else f"t>={w[0]:g}"
        doc.setdefault(sc, {}).setdefault(c, {})[wname] = met.to_dict()
        if w is None:
            diverged.setdefault(sc, {})[c] = jsonable(met.diverged)
        for name in METRIC_NAMES:
            for j, v in enumerate(getattr(met, name)):
                rows.append([sc, c, wname, name, j + 1, repr(v) if math.isfinite(v) else ""])
    p = run.out / "metrics.csv"
    with p.open("w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["scenario", "controller", "window", "metric", "joint", "value"])
        wr.writerows(rows)
    run.files.append(p)
    run.files.append(write_json(run.out / "metrics.json",
                                {"metrics": doc, "diverged": diverged,
                                 "settings": next(iter(run.metrics.values())).settings()}))


def _metrics_table(run: PaperRun, scenario: str, window=None) -> str:
    cols = ("rms_error", "max_error_last_half", "settling_time", "rms_torque", "max_torque", "chattering_index",
            "hf_energy_fraction")
    head = "| controller | " + " | ".join(cols) + " | diverged |"
    lines = [head, "|" + "---|" * (len(cols) + 2)]
    for c in CONTROLLERS:
        met = run.metrics[(scenario, c, window)]
        lines.append(f"| {label(c)} | " + " | ".join(fmt_joints(getattr(met, k)) for k in cols) + f" | "
                     f"{_diverged_text(met.diverged)} |")
    return "\n".join(lines)


def _diverged_text(diverged) -> str:
    """The report's ``diverged`` cell: ``no``, or the time and reason of the first diverged sample."""
    return "no" if diverged is None else f"t = {diverged['t']:g} s ({diverged['reason']})"


def _controller_params() -> dict:
    skip = {"delta0", "rho0", "rule_weights", "model", "Ts"}
    return {c: {k: v for k, v in presets.get_controller(c).params.items() if k not in skip} for c in CONTROLLERS}


def _param(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, tuple) and all(isinstance(x, (int, float)) for x in v):
        return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"
    return str(v)


def _report(run: PaperRun, lin_section: str | None, bundle_note: str) -> str:
    out = ["# fnnsmc-cg paper: reproduction report", "",
           "Generated by `fnnsmc-cg paper`. Every number below was measured by this run; the claim tests "
           "were fixed in `fnnsmc_cg/report/claims.py` before the runs.", "",
           f"Sample time Ts = {presets.TS:g} s, RK4 plant with zero-order-held torque; values per joint are "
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
    out += _conditions_section(run)
    for sc in SCENARIOS:
        out += [f"## Scenario `{sc}`", "", _metrics_table(run, sc), ""]
        if sc == "disturbance":
            out += [f"After the disturbance is switched on (t >= {T_SWITCH:g} s):", "",
                    _metrics_table(run, sc, AFTER), ""]
        out += [f"![{sc}](fig_{sc}.png)", ""]
    out += ["## Parameters", "", "Every number below is the preset's (`fnnsmc_cg/presets.py`); the README's "
            "\"Assumptions and corrections\" table says where each one comes from.", ""]
    out += [f"- {label(c)}: " + ", ".join(f"{k} = {_param(v)}" for k, v in params.items())
            for c, params in _controller_params().items()]
    out.append("")
    out += ["## How much does the FNN contribute? (learning rate of eq. 22)", "", _study_table(run), ""]
    out += ["## The robust term (20) as printed, in simulation", "", _robust_table(run), ""]
    out += ["## The `full` compensation against eq. (17) as printed", "", _compensation_table(run), ""]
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
              log: Callable[[str], None] | None = None, flips: bool = True) -> PaperRun:
    """Run the whole job into the directory ``out`` (created); see the module docstring.

    Parameters
    ----------
    out : path
        Output directory (created with its parents).
    backend : {"c", "vm"}
        Simulation backend (``"c"``: compiled and cached).
    duration : float, optional
        Seconds per run, > 3 s (:func:`check_paper_duration`; default: the scenarios' 10 s).
    log : callable, optional
        ``log(message)`` for progress lines.
    flips : bool
        Search the parameter values at which the verdicts change
        (:func:`fnnsmc_cg.report.claims.find_flips`; about 250 batched runs, default True); False
        leaves the claims' ``flips`` out (the verdicts and numbers are the same either way).

    Returns
    -------
    PaperRun
        Results, metrics, checks, claims, studies, timings and the files written.

    Raises
    ------
    ConfigError
        ``out`` exists and is not a directory, bad backend or duration.

    Notes
    -----
    The output is written into a staging directory and moved into ``out`` only when the whole job
    has succeeded (:class:`_Staging`): a run that fails or is interrupted leaves ``out`` as it was
    (not created when it did not exist).  The returned paths point into ``out``.
    """
    duration = check_paper_duration(duration)
    log = log or (lambda msg: None)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"out: expected a directory, got the file {str(out)!r}")
    with _Staging(out) as stage:
        staged = stage.path
        # flips passed only when off: _run_into(out, backend, duration, log) stays the call of the default job
        run = _run_into(staged, backend, duration, log, **({} if flips else {"flips": False}))
        run.n_files = sum(1 for p in staged.rglob("*") if p.is_file())
        stage.commit()
    run.out = out
    run.files = [out / Path(f).relative_to(staged) for f in run.files]
    return run


def _run_into(out: Path, backend: str, duration, log, flips: bool = True) -> PaperRun:
    """The whole job of :func:`run_paper`, writing into the (staging) directory ``out``.

    Two processes share the work (:func:`_background`): the second one starts with the linearised
    analysis (the longest part that cannot be split; python-control imports matplotlib there) and
    then takes the parts of the machine checks (:func:`fnnsmc_cg.checks.check_parts`, queued at
    once) and the figures (queued when the runs are made) in that order; this process makes the
    runs, the metrics and the studies, then takes back, last part first, every check part the
    second one has not started (:class:`_Job`), and the figures not started only when at least
    :data:`_MIN_FIGURES_TAKEN_BACK` of them are still waiting (its first figure costs this process
    the matplotlib import, about as long as a figure).  Which process ran a job changes nothing in
    what it computed: each job is a pure function of its arguments (the check searches have their
    own seeds, the figures their data).  The flip search (``flips``) runs in this process after
    the studies, before anything is taken back.

    Parameters
    ----------
    out : Path
        The (staging) output directory.
    backend : {"c", "vm"}
        Simulation backend.
    duration : float or None
        Seconds per run [s].
    log : callable
        ``log(message)`` for progress lines.
    flips : bool
        Search the flips of the claims (:func:`fnnsmc_cg.report.claims.find_flips`).

    Returns
    -------
    PaperRun
        Everything the job produced (paths inside ``out``).
    """
    run = PaperRun(out=out)
    t_all = time.perf_counter()
    with _background() as pool:
        log("linearised analysis and machine checks: queued for a second process, beside the runs ...")
        lin_job = _Job(pool, _linear_job, str(out), backend, duration)
        check_jobs = [_Job(pool, _check_job, part) for part in check_parts("paper")]
        with _timed(run, "codegen (bundle)"):
            log("codegen: embedded bundle of the paper preset ...")
            bundle_note = _write_bundle(out / "c")
        _simulate_all(run, backend, duration, log)
        _write_metrics(run)
        log("figures: queued for the second process; the jobs it has not started are taken back after the studies")
        fig_jobs = [_Job(pool, _figure_job, *spec) for spec in _figure_specs(run)]
        _run_studies(run, backend, duration, log)
        if flips:
            _search_flips(run, backend, duration, log)
        here = [job for job in reversed(check_jobs) if job.take_back()]
        waiting = [job for job in fig_jobs if job.pending()]
        if len(waiting) >= _MIN_FIGURES_TAKEN_BACK:  # worth this process's matplotlib import
            here += [job for job in reversed(waiting) if job.take_back()]
        with _timed(run, "background (waited for)"):
            lin_section, run.timings["linearize"] = lin_job.result()
            figures = [job.result() for job in fig_jobs]
            parts = [job.result() for job in check_jobs]
    run.files += [path for path, _ in figures]
    run.timings["figures"] = sum(sec for _, sec in figures)
    run.checks = [r for results, _ in parts for r in results]
    run.timings["checks"] = sum(sec for _, sec in parts)
    run.timings[f"jobs taken back from the second process ({len(here)} of {len(fig_jobs) + len(check_jobs)})"] = \
        sum(job.seconds for job in here)
    run.files.append(write_checks_json(run.checks, out / "checks.json"))
    (out / "checks.txt").write_text(format_table(run.checks) + "\n")
    run.claims = evaluate_claims(run.metrics, run.checks, duration=duration)
    if run.flips is not None:  # the searched ones from the main phase, the analytic ones (no runs) now
        rest, _ = find_flips([c for c in run.claims if c.key not in run.flips], run.metrics)
        done = {c.key: c.flips for c in rest}
        run.claims = [replace(c, flips=run.flips.get(c.key, done.get(c.key))) for c in run.claims]
    run.timings["total"] = time.perf_counter() - t_all

    p = out / "report.md"
    p.write_text(_report(run, lin_section, bundle_note))
    run.files.append(p)
    run.files.append(write_json(out / "claims.json", {"claims": [c.to_dict() for c in run.claims]}))
    return run


def _check_job(part: str) -> tuple:
    """One part of the paper's machine checks and the seconds it took (:func:`fnnsmc_cg.checks.run_check_part`)."""
    t0 = time.perf_counter()
    return run_check_part("paper", part), time.perf_counter() - t0


def _linear_job(out: str, backend: str, duration) -> tuple:
    """The report's linearised section and the seconds it took (run in the background process).

    Its nonlinear runs (PID and FNN-SMC in the ``disturbance`` scenario) are made here with the
    same backend and duration as the main process's: the same compiled loops give the same bits.
    """
    t0 = time.perf_counter()
    sims = {c: simulate(c, "disturbance", backend=backend, duration=duration) for c in _linearized()}
    return _linear_section_of(sims, Path(out)), time.perf_counter() - t0


#: The controllers of the report's linearised section: the paper's baseline and its proposal (``linearize``
#: offers more kinds, ``presets.LINEARIZED``; the report keeps the section it was written for).
LINEAR_REPORT = ("pid", "fnnsmc")


def _linearized() -> tuple:
    """The controllers of the paper's comparison in the report's linearised section (``pid, fnnsmc``)."""
    return tuple(c for c in CONTROLLERS if c in presets.LINEARIZED and c in LINEAR_REPORT)


#: The main process draws figures only when at least this many are still waiting for the second process.
_MIN_FIGURES_TAKEN_BACK = 2


class _Job:
    """``_Job(pool, fn, *args)``: ``fn(*args)`` submitted to ``pool`` (the background process),
    which this process can take back (:meth:`take_back`) while the background process has not
    started it.  :meth:`result` is ``fn(*args)`` wherever it ran."""

    def __init__(self, pool, fn, *args):
        self.fn, self.args = fn, args
        self.future = pool.submit(fn, *args)
        self.seconds = 0.0  # spent here (taken back)

    def pending(self) -> bool:
        """Not started by the background process (nor done): :meth:`take_back` would run it here."""
        return not (self.future.running() or self.future.done())

    def take_back(self) -> bool:
        """Run the job in this process if the background process has not started it; True if it did.

        A ``concurrent.futures`` future that is still pending can be cancelled (the executor then
        never runs it); one that is running or done cannot, and is left to the background process.
        """
        if not self.future.cancel():
            return False
        t0 = time.perf_counter()
        value = self.fn(*self.args)  # an error here is the job's error, raised as the background's would be
        self.seconds = time.perf_counter() - t0
        self.future = concurrent.futures.Future()
        self.future.set_result(value)
        return True

    def result(self):
        return self.future.result()


class _Inline:
    """A stand-in for an executor with one worker on a one-core machine: runs the job when asked."""

    def submit(self, fn, *args):
        fut = concurrent.futures.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as err:  # handed to the caller by fut.result(), as an executor would
            fut.set_exception(err)
        return fut


@contextlib.contextmanager
def _background():
    """One background process for the jobs that do not need the comparison's runs (the linearised
    analysis, the machine checks) or only their data (the figures), so they run beside the
    simulations and studies on a second core; inline when there is one core.  A fresh
    interpreter ("spawn"): nothing of this process's state (loaded libraries, threads) is forked.
    Leaving the block by an error cancels the jobs not started and waits only for the running one."""
    main_file = getattr(sys.modules.get("__main__"), "__file__", None)
    if (os.cpu_count() or 1) < 2 or (main_file is not None and not os.path.exists(main_file)):
        yield _Inline()  # one core, or a __main__ "spawn" cannot re-import (a script read from stdin)
        return
    ctx = multiprocessing.get_context("spawn")
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=exit_with_parent,
                                                  initargs=(os.getpid(),))     # it ends when this process is killed
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    # every result is in: the process exits while this one writes the report (the interpreter's
    # exit still joins it, as concurrent.futures does for every executor)
    pool.shutdown(wait=False)


def _check_mergeable(src: Path, dst: Path) -> None:
    """Raise ConfigError if a file of ``src`` would land where ``dst`` has a directory."""
    for entry in src.iterdir():
        dest = dst / entry.name
        if entry.is_dir() and not entry.is_symlink():
            if dest.is_dir() and not dest.is_symlink():
                _check_mergeable(entry, dest)
        elif dest.is_dir() and not dest.is_symlink():
            raise ConfigError(f"out: {str(dest)!r} is a directory where this run writes a file; nothing was "
                              "written (move it away and run again)")


def _merge(src: Path, dst: Path) -> None:
    """Move every file of ``src`` to the same relative path under ``dst`` (each one a rename that
    replaces a file of that name); directories are merged, nothing else of ``dst`` is touched."""
    for entry in sorted(src.iterdir()):
        dest = dst / entry.name
        if entry.is_dir() and not entry.is_symlink():
            if dest.is_dir() and not dest.is_symlink():
                _merge(entry, dest)
                os.rmdir(entry)
                continue
            if os.path.lexists(dest):
                os.unlink(dest)  # a file or link where this run has a directory
            os.rename(entry, dest)
        else:
            os.replace(entry, dest)


class _Staging:
    """``with _Staging(out) as stage:`` a private directory to write the whole output into;
    ``stage.commit()`` moves it into ``out``; leaving the block without a commit (an error, Ctrl-C)
    removes it, so a failed run leaves nothing of its own.

    The staging directory is ``.<name>.<random>.tmp``: inside ``out`` when ``out`` exists (then each
    file replaces the one at the same path, and nothing else of ``out`` is removed: ``--out .``
    keeps the user's files), else in its nearest existing ancestor (then it is renamed to ``out``,
    the missing parents created only at that point). Either way on the file system of ``out``, so
    every move is a rename.
    """

    def __init__(self, out: Path):
        self.out = Path(os.path.abspath(out))
        self.path = None

    def __enter__(self):
        where = self.out if self.out.is_dir() else next(a for a in self.out.parents if a.exists())
        self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.", suffix=".tmp", dir=where))
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(self.path, 0o777 & ~mask)  # mkdtemp makes 0700; the output gets the usual permissions
        return self

    def commit(self) -> None:
        if not self.out.exists():
            self.out.parent.mkdir(parents=True, exist_ok=True)
            os.rename(self.path, self.out)
        else:
            _check_mergeable(self.path, self.out)  # before anything moves: all of the run or none of it
            _merge(self.path, self.out)
            os.rmdir(self.path)
        self.path = self.out

    def __exit__(self, exc_type, exc, tb):
        if self.path is not None and self.path != self.out:
            shutil.rmtree(self.path, ignore_errors=True)
        return False


class _timed:
    """``with _timed(run, name):`` records the wall time of the block in ``run.timings[name]`` [s]."""

    def __init__(self, run: PaperRun, name: str):
        self.run, self.name = run, name

    def __enter__(self):
        self.t0 = time.perf_counter()

    def __exit__(self, *exc):
        self.run.timings[self.name] = time.perf_counter() - self.t0


def _simulate_all(run: PaperRun, backend: str, duration, log) -> None:
    """Every controller of :data:`CONTROLLERS` in every scenario: results and metrics (whole run, after 3 s)."""
    for sc in SCENARIOS:
        for c in CONTROLLERS:
            t0 = time.perf_counter()
            res = simulate(c, sc, backend=backend, duration=duration)
            run.results[(sc, c)] = res
            run.metrics[(sc, c, None)] = compute_metrics(res)
            if res.duration <= T_SWITCH:   # a duration just above 3 s can round to 3 s of samples
                raise ConfigError(f"duration: expected a time > {T_SWITCH:g} s (the disturbance of Sec. IV.B "
                                  f"starts at {T_SWITCH:g} s), got {duration!r} = {res.t.size} samples")
            run.metrics[(sc, c, AFTER)] = compute_metrics(res, window=AFTER)
            run.timings[f"simulate {c} {sc} ({res.backend})"] = time.perf_counter() - t0
            log(f"simulate: {label(c):>14} in {sc:<11} backend {res.backend}: "
                f"{time.perf_counter() - t0:.2f} s")


def _figure_specs(run: PaperRun) -> list:
    """The arguments of :func:`_figure_job` for ``fig_<scenario>.png`` (PID, AF, FNN-SMC; Figs. 4, 6, 7)
    and ``fig_fnnsmc_internals.png``, in the order of the report."""
    specs = []
    for sc in SCENARIOS:
        shown = [run.results[(sc, c)] for c in COMPARED]
        title = (f"{sc}: PID, AF and FNN-SMC (cf. Figs. 4, 6, 7); torque axis from t >= {T_SKIP_PLOT:g} s "
                 "(PID's Kd qdot_des(0) spike clipped)")
        specs.append((str(run.out / f"fig_{sc}.png"), "comparison", shown, title, _torque_range(shown)))
    specs.append((str(run.out / "fig_fnnsmc_internals.png"), "internals",
                  [run.results[(sc, "fnnsmc")] for sc in SCENARIOS], None, None))
    return specs


def _figure_job(path: str, kind: str, results: list, title, torque_ylim) -> tuple:
    """Draw and save one figure (:func:`_figure_specs`); returns its path and the seconds it took."""
    from fnnsmc_cg.report.plots import plot_comparison, plot_fnnsmc_internals, save_png  # matplotlib: only when figures are drawn

    t0 = time.perf_counter()
    if kind == "comparison":
        fig = plot_comparison(results, torque_ylim=torque_ylim, title=title)
    else:
        fig = plot_fnnsmc_internals(results)
    return save_png(fig, path), time.perf_counter() - t0


def _run_studies(run: PaperRun, backend: str, duration, log) -> None:
    """The learning-rate study and the printed-vs-corrected (20) study, reusing the preset's runs."""
    fnnsmc_runs = {sc: run.results[(sc, "fnnsmc")] for sc in SCENARIOS}
    with _timed(run, "learning-rate study"):
        log("study: FNN-SMC learning rate Theta_w ...")
        run.sensitivity = learning_rate_study(backend=backend, duration=duration,
                                              known={presets.THETA_W: fnnsmc_runs})
    with _timed(run, "robust-term study"):
        log("study: robust term (20) as printed ...")
        run.robust = robust_term_study(backend=backend, duration=duration, corrected=fnnsmc_runs)
    with _timed(run, "compensation study"):
        log("study: FNN-SMC with the full compensation ...")
        run.compensation = compensation_study(backend=backend, duration=duration, paper=fnnsmc_runs)


def _search_flips(run: PaperRun, backend: str, duration, log) -> None:
    """The flip search of the claims judged on the runs (:func:`fnnsmc_cg.report.claims.find_flips`).

    Made before the machine checks are in (the claims judged on them need no runs).

    Parameters
    ----------
    run : PaperRun
        The job so far (its metrics); ``run.flips`` and ``run.flip_stats`` are set.
    backend : {"c", "vm"}
        Backend of the batched runs.
    duration : float or None
        Seconds per run [s].
    log : callable
        ``log(message)`` for progress lines.
    """
    log("flips: the parameter values at which the verdicts change (batched runs) ...")
    with _timed(run, "flip search"):
        found, run.flip_stats = find_flips(evaluate_claims(run.metrics, [], duration=duration), run.metrics,
                                           backend=backend, duration=duration)
    run.flips = {c.key: c.flips for c in found}
    log(f"flips: {run.flip_stats['runs']} runs in {run.flip_stats['calls']} batched calls, "
        f"{run.flip_stats['seconds']:.2f} s")


def _conditions_section(run: PaperRun) -> list:
    """The report's lines on each claim's conditions and flips.

    Parameters
    ----------
    run : PaperRun
        The job (its claims, flips and flip statistics).

    Returns
    -------
    list of str
        Markdown lines.
    """
    out = ["### Conditions and flips", "",
           "Each verdict above holds for the conditions stated here (`claims.json`: `conditions`, with every "
           f"gain per claim). Every simulated claim: Ts = {presets.TS:g} s, {INTEGRATOR}, the presets' gains:", ""]
    out += [f"- {line}" for line in gains_text(CONTROLLERS)]
    out += ["", "Where a flip is given, a targeted search varied one named parameter (all else as stated, only the "
                "runs it changes rerun, judged by the same test) on a grid over the range and bisected the change "
                "nearest to the tested value; 'no flip found' means no change on the grid and its bisection, "
                "not that none exists between grid points. 'Fragile' marks a change within 25% of the tested value "
                "(a factor 1.25 on a log grid)." if run.flips is not None else
                "The flip search was skipped (`--no-flips`).", "",
            "| claim | tested under | flips (value of one parameter at which the verdict changes) |", "|---|---|---|"]
    for cl in run.claims:
        flips = "<br>".join(f["text"] for f in (cl.flips or ())) or "-"
        out.append(f"| {cl.key} | {conditions_text(cl.conditions, gains=False)} | {flips} |")
    if run.flip_stats:
        st = run.flip_stats
        out += ["", f"Flip search: {st['runs']} runs of the batched compiled loop in {st['calls']} calls, "
                    f"{st['seconds']:.2f} s."]
    return out + [""]


def _write_bundle(where: Path) -> str:
    bundle = build_bundle("paper", "double")
    paths = bundle.write(where)
    return (f"The embedded bundle of the paper preset ({bundle.controller}, double) was written to `c/` "
            f"({len(paths)} files; `make -C c` builds the closed-loop example). The checked-in copy is "
            "`generated/paper/`.")


def _linear_section_of(sims, out: Path) -> str:
    """The linearised section of the report from the ``disturbance`` runs ``sims`` (:func:`_linearized`:
    pid, fnnsmc); its figures go to ``out/linear``."""
    from fnnsmc_cg.linearize import linearization_report_section  # python-control: imported only for this section

    return linearization_report_section(controllers=tuple(sims), simulations=sims, plot_dir=out / "linear",
                                        heading="###", link_prefix="linear/")

