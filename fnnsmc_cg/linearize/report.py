"""The ``fnnsmc-cg paper`` report section on the linearised loops (markdown).

Every number in the prose comes from the code: the paper's reference and friction
(:mod:`symbolic.paper_data`, the presets), the disturbance of the ``disturbance`` scenario, and the
defaults of the analyses (:data:`~fnnsmc_cg.linearize.disturbance.SPREAD_POINTS`,
:data:`~fnnsmc_cg.linearize.models.ALONG_POINTS`, ...).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable, Mapping, Sequence

import numpy as np

from symbolic import paper_data
from symbolic.errors import ConfigError, check_choice

from fnnsmc_cg.sim import simulate as _simulation
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.linearize.disturbance import (FIT_DELAY, PREDICTION_SCENARIO, SPREAD_POINTS, other_frequencies,
                                             reference_frequencies, switched_term, predict_disturbance,
                                             trajectory_spread)
from fnnsmc_cg.linearize.margins import (MARGIN_GRID, MATERIAL, WC_TS_MAX, closed_loop_poles, damping, joint_margins,
                                         sampled_validity, sensitivity, to_db, tracking_bandwidth)
from fnnsmc_cg.linearize.models import (ALONG_POINTS, CONTROLLER_CHOICES, FRICTION_CHOICES, REFERENCE_PERIOD,
                                        LinearLoop, linearized_controller, has_robust_log, preset_model, linearize_loop,
                                        parse_at, plant_model)
from fnnsmc_cg.linearize.plots import save_overview
from fnnsmc_cg.linearize.sampled import max_stable_Ts

__all__ = ["linearization_report_section"]

#: Friction models of the disturbance table, in order ("none" first: the better model of an arm in motion).
_PREDICTION_FRICTIONS = ("none", "smooth")

_STABILITY_HEAD = (
    "| controller | model | slowest pole [rad/s] | fastest pole [rad/s] | min damping | joint | GM up [dB] "
    "| GM down [dB] | PM [deg] | delay margin [s] | crossover [rad/s] | disk GM [dB] | disk PM [deg] "
    "| tracking bandwidth [rad/s] | Ms | Mt | max stable Ts [s] | continuous margins valid for the sampled loop? |",
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
)
_SPREAD_HEAD = ("| controller | model | slowest pole [rad/s] | fastest pole [rad/s] | max stable Ts [s] |",
                "|---|---|---|---|---|")
_DISTURBANCE_HEAD = (
    "| controller | model | joint | predicted [rad] | sampled [rad] | along q_des [rad] | simulated [rad] "
    "| simulated / predicted |",
    "|---|---|---|---|---|---|---|---|",
)


def _default_simulate(name: str):
    return _simulation.simulate(name, PREDICTION_SCENARIO, backend="vm")


def _rad(w: float) -> str:
    """An angular frequency as the prose writes it: ``pi`` for the paper's reference, else ``%g``."""
    return "pi" if w == math.pi else f"{w:g}"


def _reference_text() -> str:
    """The paper's reference ``q_des = 0.5 sin(pi t)`` (Section IV.A), from :mod:`symbolic.paper_data`."""
    return f"{paper_data.REFERENCE_AMPLITUDE:g} sin({_rad(paper_data.REFERENCE_OMEGA)} t)"


def _model_label(friction: str, robust: str, learned: bool, robust_term: bool) -> str:
    return friction + (f", {robust}" if robust_term else "") + (", learned" if learned else "")


def _stability_rows(name: str, label: str, loop: LinearLoop) -> list:
    """One row per joint: the loop's poles, damping, margins, Ms, Mt, largest stable Ts and sampled validity.

    Parameters
    ----------
    name : str
        The controller's name (first column).
    label : str
        The model's label (friction, robust term, learned).
    loop : LinearLoop
        The linearised loop.

    Returns
    -------
    list of str
        Markdown table rows, one per joint.
    """
    p = closed_loop_poles(loop)
    zmin = min(z for _, _, z in damping(loop))
    sens = sensitivity(loop)
    mts = max_stable_Ts(loop)
    wb = tracking_bandwidth(loop).w_B
    rows = []
    edge = lambda at_edge: " (grid end)" if at_edge else ""  # noqa: E731
    sampled = joint_margins(loop, loop.Ts, exact_delay=False)
    for m, sm in zip(joint_margins(loop), sampled):
        v = sampled_validity(m, sm, loop.Ts)
        valid = "yes" if v["valid"] else "**NOT VALID** at Ts = " + f"{loop.Ts:g} s: " + "; ".join(v["reasons"])
        up = "inf" if not math.isfinite(m.gain_margin_upper) else f"{to_db(m.gain_margin_upper):+.3g}"
        lo = "none" if m.gain_margin_lower == 0 else f"{to_db(m.gain_margin_lower):+.3g}"
        wc = ", ".join(f"{w:.4g}" for w in m.w_gain_crossover) or "-"
        head = (f"{name} | {label} | {p.real.max():.4g} | {p.real.min():.4g} | {zmin:.3g}"
                if m.joint == 0 else " | | | | ")
        tail = (f"{sens.Ms:.3g}{edge(sens.Ms_at_grid_edge)} | {sens.Mt:.3g}{edge(sens.Mt_at_grid_edge)} | {mts:.4g}"
                if m.joint == 0 else " | | ")
        dg = "inf" if not math.isfinite(m.disk_gain_margin_db) else f"{m.disk_gain_margin_db:.3g}"
        rows.append(f"| {head} | {m.joint} | {up} | {lo} | {m.phase_margin_deg:.4g} | {m.delay_margin_s:.3g} | "
                    f"{wc} | {dg} | {m.disk_phase_margin_deg:.3g} | {wb[m.joint]:.4g} | {tail} | {valid} |")
    return rows


def _spread_row(name: str, label: str, sp) -> str:
    return (f"| {name} | {label} | {sp.slowest_pole.min():.4g} .. {sp.slowest_pole.max():.4g} | "
            f"{sp.fastest_pole.min():.4g} .. {sp.fastest_pole.max():.4g} | "
            f"{sp.max_stable_Ts.min():.4g} .. {sp.max_stable_Ts.max():.4g} |")


def _prediction_rows(name: str, label: str, pr) -> list:
    rows = []
    for i in range(len(pr.predicted)):
        sim = "-" if pr.simulated is None else f"{pr.simulated[i]:.4g}"
        rat = "-" if pr.simulated is None else f"{pr.ratio[i]:.3g}"
        rows.append(f"| {name} | {label} | {i} | {pr.predicted[i]:.4g} | {pr.predicted_discrete[i]:.4g} | "
                    f"{pr.spread_min[i]:.4g} .. {pr.spread_max[i]:.4g} | {sim} | {rat} |")
    return rows


def _predictions(ctrl_obj, q, friction: str, sim, learned, robust_term: bool, fits: dict) -> list:
    """The default prediction, and for a robust term also 'keep' and the learned parameters.

    The simulated amplitude (a least-squares fit over the run) is the same for every prediction of
    one run: it is fitted once (``fits``, keyed by controller name) and set on the others."""
    def one(**kw):
        first = ctrl_obj.name not in fits
        pr = predict_disturbance(ctrl_obj, at=q, friction=friction, simulation=sim if first else None, **kw)
        if first:
            fits[ctrl_obj.name] = (pr.simulated, pr.fit_window)
        elif sim is not None:
            pr = replace(pr, simulated=fits[ctrl_obj.name][0], fit_window=fits[ctrl_obj.name][1])
        return pr

    preds = [one()]
    if robust_term:
        preds.append(one(robust="keep"))
        if learned is not None:
            preds.append(one(state=learned))
    return preds


def _controller_rows(name: str, ctrl_obj, sim, q, frictions: tuple, plot_dir, link_prefix: str) -> tuple:
    """``(stability, spread, disturbance, plots)`` rows of one controller preset."""
    robust_term = has_robust_log(ctrl_obj)
    learned = getattr(sim, "state_final", None)
    learned = np.asarray(learned, float) if learned is not None and np.size(learned) == ctrl_obj.n_state else None
    variants = [("keep", None)]
    if robust_term:
        variants += [("drop", None)] + ([("drop", learned)] if learned is not None else [])
    stab, spread, dist, plots = [], [], [], []
    for fr in frictions:
        for robust, state in variants:
            label = _model_label(fr, robust, state is not None, robust_term)
            loop = linearize_loop(ctrl_obj, q, fr, state=state, robust=robust)
            stab += _stability_rows(name, label, loop)
            if fr == frictions[0]:
                spread.append(_spread_row(name, label, trajectory_spread(ctrl_obj, fr, robust=robust, state=state)))
                if plot_dir is not None and robust == "keep":
                    pp = save_overview(loop, plot_dir)
                    plots.append(f"Plot ({name}, {label}: Bode of each broken loop, S/T, poles): "
                                 f"[{pp.name}]({link_prefix}{pp.name})  ")
    fits = {}
    for fr in _PREDICTION_FRICTIONS:
        for pr in _predictions(ctrl_obj, q, fr, sim, learned, robust_term, fits):
            dist += _prediction_rows(name, _model_label(fr, pr.robust, pr.frozen == "given", robust_term), pr)
    return stab, spread, dist, plots


def _intro_text(q) -> str:
    fc = preset_model("paper").friction.coulomb
    width = plant_model("smooth").friction.width
    return (
        "Exact CasADi Jacobians of the plant (1) and of each controller step as implemented, at rest at "
        f"q* = [{', '.join(f'{v:g}' for v in q)}] rad (the mean of q_des = {_reference_text()}; regulation, "
        "q_des = q*; integrators at their equilibrium). Coulomb friction is not differentiable at rest: 'smooth' "
        f"replaces Fc sign(qdot) by Fc tanh(qdot/{width:g}), whose slope at rest is {fc[0] / width:g} and "
        f"{fc[1] / width:g} N m s/rad (a damping that vanishes once |qdot| >> {width:g} rad/s); 'none' drops it. "
        "The controllers' own Coulomb feed-forward F_R = Fc sign(qdot) (FNN-SMC, eq. 17) is smoothed the same way "
        "in every model (slope Fc/width at rest with 'smooth', cancelling the plant's; 0 with 'none'). "
        "FNN-SMC: W, delta, rho frozen at the preset's initial values ('learned': at the end of the disturbance "
        "run); Ks sgn(s) has zero derivative and drops out; 'keep' keeps the slope gamma eta / eps of gamma eta "
        "s/||s||_eps at s = 0 (small-signal model, valid for |s| << eps), 'drop' removes tau_s (large-signal "
        "model, |s| >> eps, where the term saturates at gamma eta). Margins (every one of this table is of the "
        "continuous-time loop; the last column compares each joint's with the loop sampled at Ts, ZOH plant and "
        "controller as implemented, and flags it NOT VALID where w_c Ts > "
        f"{WC_TS_MAX:g} or a continuous figure exceeds the sampled one by more than "
        f"{MATERIAL['phase_margin_deg']:g} deg / {MATERIAL['gain_margin_db']:g} dB / "
        f"{MATERIAL['delay_margin_rel']:.0%} (delay); `fnnsmc-cg linearize "
        "--discrete` prints the sampled ones): loop broken at each joint's torque "
        "input, the other loop closed (L = -tau_c/u, negative feedback); GM up / down: factors by which that loop "
        "gain may rise / fall; delay margin = PM / crossover; crossovers are searched on "
        f"{MARGIN_GRID[0]:g} .. {MARGIN_GRID[1]:g} rad/s only. Disk GM / PM: balanced disk margin "
        "(control.disk_margins, skew 0) of the same loop. Tracking bandwidth: lowest frequency where "
        "|e_i / q_des_i| reaches -3 dB, the reference taken with its derivatives (qdot_des = jw q_des, qddot_des = "
        "-w^2 q_des). Ms, Mt: peaks of the largest singular value of the input sensitivity and complementary "
        "sensitivity ('grid end': the supremum is the limit at the end of the 1e-3 .. 1e5 rad/s grid, S -> I). "
        "Max stable Ts: sampled loop (ZOH plant, controller as implemented: tau_k from the state at t_k, "
        "forward-Euler integrators), scan and bisection on the spectral radius.")


def _spread_text(friction: str) -> str:
    return (f"The same loops ({friction} friction) frozen at {SPREAD_POINTS} points of one period of the reference "
            "(plant linearised about (q_des, qdot_des)(t) with the inverse-dynamics torque, controller on the "
            "reference with zero error; at the velocity reversals "
            f"t = {REFERENCE_PERIOD / 4:g} s, {3 * REFERENCE_PERIOD / 4:g} s the tanh slope is Fc/width, "
            "elsewhere ~0):")


def _disturbance_text() -> str:
    sc = get_scenario(PREDICTION_SCENARIO)
    term = switched_term(sc)
    w = f"{term.omega:g}"
    ref = "/".join(_rad(v) for v in reference_frequencies(sc))
    others = "".join(f"{v:g} rad/s, " for v in other_frequencies(sc, term))
    return (
        f"Tracking-error amplitude at {w} rad/s under De = {[float(a) for a in term.amplitude]} sin({w} t) from "
        f"{term.start:g} s (Section IV.B, second case): |H(j{w}) d| of the linear closed loop De -> e at q* "
        f"(continuous, and sampled at Ts), its range over {ALONG_POINTS} frozen-time models along one period of "
        f"q_des(t), and the nonlinear simulation (least-squares fit of the {w} rad/s component of e = q_des - q "
        f"over t in [{term.start + FIT_DELAY:g} s, end], with the {ref}-harmonics, {others}offset and trend "
        f"fitted alongside). The FNN-SMC default is 'drop' because the predicted |s| = |(j{w} + Lambda) e| is far "
        "above eps. 'none' is the better friction model here: the arm moves, and a sliding Coulomb contact has "
        "no slope.")


def linearization_report_section(*, controllers: Sequence[str] = CONTROLLER_CHOICES, at=None,
                                 frictions: Sequence[str] = ("smooth", "none"), simulations: Mapping | None = None,
                                 simulate: Callable | None = None, plot_dir=None, heading: str = "##",
                                 link_prefix: str = "") -> str:
    """The markdown section of the ``fnnsmc-cg paper`` report on the linearised loops.

    Parameters
    ----------
    controllers : sequence of str
        Controller presets to analyse, one block of rows each (names of :data:`CONTROLLER_CHOICES`,
        default all of them: the registry's entries with ``linearize=True``, ``pid, af, fnnsmc, smc, ct``;
        ``fnnsmc-cg paper`` passes ``pid, fnnsmc``).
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
        ``simulate(name) -> result``; default ``fnnsmc_cg.sim.simulate.simulate(name, "disturbance",
        backend="vm")``.
    plot_dir : path, optional
        Where to write the plots (:func:`~fnnsmc_cg.linearize.plots.save_plots`); they are linked
        by file name.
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
    n = preset_model("paper").n
    q = parse_at(at, n)
    stab, spread, dist, plots = [], [], [], []
    for name in controllers:
        ctrl_obj = linearized_controller(name)  # an unknown name fails before its simulation is run
        if name not in sims:
            sims[name] = simulate(name)
        rows = _controller_rows(name, ctrl_obj, sims[name], q, frictions, plot_dir, link_prefix)
        for acc, new in zip((stab, spread, dist, plots), rows):
            acc += new
    lines = [f"{heading} Linearised closed loops (python-control)", "", _intro_text(q), "",
             *_STABILITY_HEAD, *stab, "", _spread_text(frictions[0]), "", *_SPREAD_HEAD, *spread, ""]
    if plots:
        lines += plots + [""]
    lines += [_disturbance_text(), "", *_DISTURBANCE_HEAD, *dist, ""]
    return "\n".join(lines)
