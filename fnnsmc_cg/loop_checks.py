"""Closed-loop checks for any arm and controller, with the gains in use (issue 21, parts 3-5).

Each check returns a :class:`symbolic.verify.checkresult.CheckResult` with its figures; every
quantity is read from the controller, its run-time parameters, the plant and the scenario under
test.  :func:`loop_checks` runs them:

``loop:sampled_stability``
    The sampled linearised loop (ZOH plant, the controller step as implemented, its FNN
    parameters frozen at their initial values) at operating points along the scenario's
    reference (:func:`fnnsmc_cg.linearize.linearize_loop_along`; not only ``q = 0``, which can
    sit on a joint limit): every point has spectral radius < 1 at the controller's ``Ts``.
    Figures: the worst spectral radius and its time, the largest stable ``Ts`` (the smallest over
    the points, :func:`~fnnsmc_cg.linearize.max_stable_Ts`), the smallest balanced disk margin
    (the project's sampled margins, :func:`~fnnsmc_cg.linearize.joint_margins`; python-control's
    ``stability_margins`` is wrong on sampled loops) and the largest input sensitivity peak Ms.
``loop:plant_rk4``
    The plant's integrator inside its stability region
    (:func:`fnnsmc_cg.sim.stiffness.rk4_check` at ``Ts / n_sub``).
``loop:feedforward_peak``
    Controllers with a nominal feed-forward (:attr:`Controller.feedforward`): the peak of
    ``M_R qdd_d + C_R qd_d + G_R + F_R`` along the reference samples within ``tau_max``.
``loop:Ts_limit_nonlinear`` (not in quick mode)
    The linear "largest stable Ts" confirmed by simulation: the nonlinear loop is fine at 0.9 x of
    it (no divergence, no torque burst against a run at 0.5 x) and, where the limit is sharp,
    not at 1.1 x; where nothing changes at 1.1 x, the detail says in one line that the linear
    figure does not describe the nonlinear loop.
``loop:small_signal_range`` (not in quick mode; controllers with a robust term)
    The range of step sizes over which the small-signal model of the FNN-SMC (the relay
    ``Ks sgn(s)`` dropped, ``gamma eta s / ||s||_eps`` by its slope) predicts the nonlinear
    response within :data:`VALIDITY_TOLERANCE`: regulation steps of several sizes, linear and
    nonlinear responses compared; below the range the relay dominates, above it the boundary
    layer / saturation.

The gate (:func:`cached_loop_checks`) runs the quick checks once per hash of model, controller,
parameters, scenario and these checks' own code (:func:`verification_key`), cached on disk
under :func:`codegen.compile.default_cache_dir` ``/verification`` (written atomically).
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import os
import stat
from pathlib import Path
from typing import Sequence

import numpy as np

from codegen.compile import default_cache_dir
from symbolic.control.controller import Controller
from symbolic.errors import ConfigError, check_int
from symbolic.jsonable import from_jsonable, write_json
from symbolic.model.robot import RobotModel
from symbolic.verify.checkresult import CheckResult

from fnnsmc_cg.scenarios import JointReference, Scenario, get_scenario

__all__ = ["LOOP_CHECKS", "QUICK_CHECKS", "QUICK_POINTS", "FULL_POINTS", "BURST_RATIO", "VALIDITY_TOLERANCE",
           "STEP_SIZES", "CONFIRM_DURATION", "EXIT_UNVERIFIED", "DISK_MARGIN_MIN", "MS_MAX", "NEUTRAL_TOL", "loop_checks",
           "sampled_stability_check", "robustness_check",
           "integrator_check", "feedforward_check", "ts_limit_check", "small_signal_check", "nominal_model",
           "verification_key", "cached_loop_checks", "gate", "verification_doc", "gate_line", "short_verdict", "banner_line"]

#: Every closed-loop check, in the order of :func:`loop_checks`.
LOOP_CHECKS = ("loop:sampled_stability", "loop:robustness", "loop:plant_rk4", "loop:feedforward_peak", "loop:Ts_limit_nonlinear",
               "loop:small_signal_range")
#: The checks of quick mode (the gate of ``simulate``, ``sweep``, ``codegen``): no simulation.
QUICK_CHECKS = LOOP_CHECKS[:4]
#: ``loop:robustness``: the smallest balanced disk margin accepted (alpha = 0.1: about +-0.87 dB of
#: gain and +-5.7 deg of phase at every joint, the other loops closed) and the largest input
#: sensitivity peak (Ms = 10, 20 dB).  Fragility bounds, not a design specification: the paper's
#: PID has 0.32 and 4.4, its FNN-SMC 0.53 and 2.6; the default-gain FNN-SMC of a 6-DOF arm whose
#: wrist runs out of its range (issue 21) 0.0019 and 545.
DISK_MARGIN_MIN = 0.1
#: Eigenvalues within this of the unit circle count as neutral, not unstable: the integrators of
#: adaptive laws that the linearisation keeps dynamic (AF's theta: zero update at zero error, so
#: eigenvalue 1 to 1e-15) neither decay nor grow.
NEUTRAL_TOL = 1e-9
MS_MAX = 10.0
#: Operating points along one reference period: quick mode, full mode.
QUICK_POINTS = 8
FULL_POINTS = 40
#: A run has a torque burst when its largest torque rate ``max |tau_k - tau_{k-1}| / Ts`` exceeds
#: this many times the rate of the run at 0.5 x the linear limit (a smooth loop's rate does not
#: depend on Ts; the sampling instability of the linear picture is an oscillation near Nyquist,
#: whose rate is orders of magnitude larger: PID on the paper arm, 1.1 x: 3.4e3 times).
BURST_RATIO = 10.0
#: A run's error has grown when its largest ``|e|`` in the second half exceeds this many times the
#: one of the run at 0.5 x (plus 1e-3 rad).
ERROR_RATIO = 3.0
#: Relative error ``max|e_nl - e_lin| / max|e_lin|`` up to which the small-signal model "describes" a step.
VALIDITY_TOLERANCE = 0.1
#: Step sizes of the small-signal comparison [rad] (all joints at once, the arm starts that far off).
STEP_SIZES = (1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1, 3e-1)
#: Simulated time of each confirmation run [s] (at most the scenario's duration).
CONFIRM_DURATION = 4.0
#: Simulated time of each small-signal step [s].
STEP_DURATION = 1.0
#: Exit code of ``check --strict`` and ``codegen --require-verified`` when a result does not hold
#: (0 success, 2 bad input, 3 a diverged run, 130 Ctrl-C, 141 broken pipe).
EXIT_UNVERIFIED = 4
#: Bumped when what a check computes changes without a change of this file (the cache key holds both).
CHECKS_VERSION = "1"


# ---------------------------------------------------------------------------------------------
# inputs

def _param(controller: Controller, params: np.ndarray, name: str):
    return float(params[controller.param_index(name)]) if name in controller.param_names else None


def _params(controller: Controller, params) -> np.ndarray:
    if params is None:
        return np.asarray(controller.p0, float).copy()
    return np.asarray(controller.check_params(params), float)


def _Ts(controller: Controller, p: np.ndarray) -> float:
    Ts = _param(controller, p, "Ts")
    return controller.Ts if Ts is None else Ts


def _tau_max(controller: Controller, p: np.ndarray) -> np.ndarray | None:
    names = [f"tau_max[{i}]" for i in range(controller.n)]
    if not all(nm in controller.param_names for nm in names):
        return None
    return np.array([p[controller.param_index(nm)] for nm in names], float)


def nominal_model(controller: Controller, plant: RobotModel) -> RobotModel:
    """The controller's nominal model (where its feed-forward ``M_R, C_R, G_R, F_R`` comes from).

    :attr:`Controller.nominal` where the builder recorded it (the default-gain rule's arm, which
    may drop part of the friction feed-forward); otherwise ``controller.params["model"]`` names it:
    the plant itself when the names agree, the paper arm for the paper's presets, else a registered
    robot of that name.

    Parameters
    ----------
    controller : Controller
        The controller.
    plant : RobotModel
        The simulated arm.

    Returns
    -------
    RobotModel
        ``plant`` itself when the controller names no model or the plant's, else the paper arm or the
        registered robot of that name.

    Raises
    ------
    ConfigError
        A nominal model name that is neither the plant's nor a registered robot's.
    """
    from fnnsmc_cg import presets
    from fnnsmc_cg.robot_formats import PAPER_ROBOTS, resolve_robot

    if isinstance(getattr(controller, "nominal", None), RobotModel):
        return controller.nominal                   # what the builder built the feed-forward from
    name = (controller.params or {}).get("model")
    if not isinstance(name, str) or name == plant.name:
        return plant
    for r in PAPER_ROBOTS:
        m = presets.get_model(r)
        if m.name == name:
            return m
    try:
        return resolve_robot(name)
    except (ConfigError, ValueError):
        raise ConfigError(f"controller: its nominal model {name!r} is neither the plant {plant.name!r} nor a "
                          "registered robot") from None


def _reference_period(sc: Scenario) -> float:
    w = [s.omega for r in sc.reference for s in r.terms if s.omega > 0]
    return 2.0 * math.pi / min(w) if w else min(sc.duration, 2.0)


def _times(sc: Scenario, points: int) -> np.ndarray:
    return np.arange(points) * (_reference_period(sc) / points)


# ---------------------------------------------------------------------------------------------
# the checks

def sampled_stability_check(controller: Controller, plant: RobotModel, scenario: Scenario, params=None, *,
                            points: int = QUICK_POINTS, margins: str = "worst") -> CheckResult:
    """The sampled linearised loop stable at ``points`` operating points along the reference.

    Parameters
    ----------
    controller : Controller
        The controller (its step as implemented).
    plant : RobotModel
        The simulated arm (linearised with smooth friction, :mod:`fnnsmc_cg.linearize`).
    scenario : Scenario
        Whose reference gives the operating points (one period of its slowest sine).
    params : array_like, optional
        The run-time parameters (default ``controller.p0``); ``Ts`` among them is the sample time.
    points : int
        Operating points, >= 1.
    margins : {"worst", "spread"}
        Disk margins at the points of the largest spectral radius and of the largest Ms, or also at
        about :data:`QUICK_POINTS` points spread along the reference.

    Returns
    -------
    CheckResult
        ``loop:sampled_stability``, method ``sampled`` (``samples`` = points).  Holds only for the
        frozen-time linear models (small signal, frozen adaptation): the detail says so.
    """
    from fnnsmc_cg import linearize as lz

    p = _params(controller, params)
    Ts = _Ts(controller, p)
    points = check_int("points", points, 1, ConfigError)
    t = _times(scenario, points)
    try:
        loops = lz.linearize_loop_along(controller, t, model=plant, scenario=scenario, params=p,
                                        nominal=nominal_model(controller, plant) if controller.feedforward else None)
    except (ConfigError, np.linalg.LinAlgError) as err:
        # no controller state holds the reference's torque (no equilibrium), or the equilibrium
        # equations are singular (an integrator state without effect on the torque, e.g. Ki = 0)
        msg = (str(err).splitlines() or [type(err).__name__])[0]
        if isinstance(err, np.linalg.LinAlgError):
            msg = f"the equilibrium equations of the controller state are singular ({msg})"
        return CheckResult("loop:sampled_stability", False, "sampled", samples=points,
                           figures={"worst_spectral_radius": None, "max_stable_Ts": None, "Ts": Ts, "points": points},
                           counterexample={"linearisation": msg},
                           detail=f"the loop has no operating point on the reference to linearise about: {msg}")
    rho = np.array([lz.spectral_radius(lp, Ts) for lp in loops])
    neutral = np.abs(rho - 1.0) <= NEUTRAL_TOL
    ts_max = np.array([_neutral_max_Ts(lz, lp) if nu else lz.max_stable_Ts(lp) for lp, nu in zip(loops, neutral)])
    k = int(np.argmax(rho))
    Ms = np.array([lz.sensitivity(lp, Ts=Ts).Ms for lp in loops])
    step = max(1, len(loops) // QUICK_POINTS)   # disk margins cost ~40 ms per joint: at most ~8 points plus the worst
    which = sorted({k, int(np.argmax(Ms)), *(range(0, len(loops), step) if margins == "spread" else ())})
    disk = {}
    for i in which:
        jm = lz.joint_margins(loops[i], Ts, exact_delay=False)
        disk[i] = min(m.disk_margin for m in jm)
    i_disk = min(disk, key=disk.get)
    holds = bool(np.all(rho < 1.0 + NEUTRAL_TOL))
    figures = {"worst_spectral_radius": float(rho[k]), "max_stable_Ts": float(ts_max.min()),
               "disk_margin": float(disk[i_disk]), "Ms": float(Ms.max()), "Ts": Ts, "points": points,
               "worst_t": float(t[k]), "worst_q": loops[k].operating_point.tolist(),
               "max_stable_Ts_t": float(t[int(np.argmin(ts_max))]), "disk_margin_t": float(t[i_disk]),
               "Ms_t": float(t[int(np.argmax(Ms))]), "neutral_points": int(neutral.sum()), "times": t.tolist(),
               "spectral_radius": rho.tolist()}
    dyn = set(loops[k].ctrl_lin.dynamic)
    groups = list(dict.fromkeys(nm.split("[", 1)[0] for i, nm in enumerate(controller.state_names) if i not in dyn))
    frozen = ("; the relay Ks sgn(s) drops out" if lz.has_robust_term(controller) else "") + (
        f"; controller state {', '.join(groups)} frozen at its initial value" if groups else "")
    cond = (f"frozen-time linearisation along the reference (small signal{frozen}); frozen-time poles are no proof "
            "for the time-varying loop")
    if holds and neutral.any():
        cond += (f"; at {int(neutral.sum())} points modes sit on the unit circle (within {NEUTRAL_TOL:g}: integrators "
                 "that neither decay nor grow, e.g. adaptive laws at zero error)")
    if holds:
        detail = (f"sampled loop stable at all {points} points (spectral radius <= {rho[k]:.6g} at t = {t[k]:g} s; "
                  f"largest stable Ts {ts_max.min():.4g} s vs Ts {Ts:g} s; disk margin {disk[i_disk]:.3g}, "
                  f"Ms {Ms.max():.3g}); {cond}")
    else:
        detail = (f"sampled loop UNSTABLE at {int(np.sum(rho >= 1))} of {points} points (spectral radius "
                  f"{rho[k]:.6g} at t = {t[k]:g} s, q = {np.round(loops[k].operating_point, 4).tolist()}); "
                  f"largest stable Ts {ts_max.min():.4g} s < Ts {Ts:g} s; {cond}")
    return CheckResult("loop:sampled_stability", holds, "sampled", samples=points, figures=figures,
                       counterexample=None if holds else {"t": float(t[k]), "q": loops[k].operating_point.tolist(),
                                                          "spectral_radius": float(rho[k])},
                       detail=detail)


def _neutral_max_Ts(lz, loop, *, Ts_min: float = 1e-5, Ts_max: float = 1.0, per_octave: int = 8,
                    rtol: float = 1e-4) -> float:
    """:func:`fnnsmc_cg.linearize.max_stable_Ts` with neutral modes allowed (spectral radius <= 1 + NEUTRAL_TOL)."""
    def bad(T):
        return lz.spectral_radius(loop, T) > 1.0 + NEUTRAL_TOL

    lo, hi, T = 0.0, None, Ts_min
    while T <= Ts_max * (1 + 1e-12):
        if bad(T):
            hi = T
            break
        lo, T = T, T * 2.0 ** (1.0 / per_octave)
    if hi is None:
        return Ts_max
    if lo == 0.0:
        return 0.0
    while hi - lo > rtol * lo:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if not bad(mid) else (lo, mid)
    return lo


def robustness_check(stability: CheckResult, *, disk_min: float = DISK_MARGIN_MIN, ms_max: float = MS_MAX
                     ) -> CheckResult:
    """The sampled loop's margins along the reference: disk margin >= ``disk_min`` and Ms <= ``ms_max``.

    Read from the figures of :func:`sampled_stability_check` (its smallest disk margin and largest
    Ms over the points); an unstable or unlinearisable loop fails (no margins).

    Parameters
    ----------
    stability : CheckResult
        A ``loop:sampled_stability`` result.
    disk_min, ms_max : float
        The bounds (:data:`DISK_MARGIN_MIN`, :data:`MS_MAX`).

    Returns
    -------
    CheckResult
        ``loop:robustness``, method ``sampled``, with the same conditions as the stability check.
    """
    f = stability.figures
    dm, ms = f.get("disk_margin"), f.get("Ms")
    fig = {"disk_margin": dm, "Ms": ms, "disk_margin_min": disk_min, "Ms_max": ms_max,
           "disk_margin_t": f.get("disk_margin_t"), "Ms_t": f.get("Ms_t")}
    if not stability.holds or dm is None or ms is None:
        return CheckResult("loop:robustness", False, "sampled", samples=stability.samples, figures=fig,
                           counterexample={"stable": False},
                           detail="no margins: the sampled linear loop is not shown stable along the reference")
    holds = bool(dm >= disk_min and ms <= ms_max)
    gm = 20 * math.log10((1 + dm / 2) / (1 - dm / 2)) if dm < 2 else math.inf
    detail = (f"smallest disk margin {dm:.3g} (+-{gm:.3g} dB at t = {f.get('disk_margin_t'):.3g} s; needs >= {disk_min:g}), "
              f"largest Ms {ms:.3g} (needs <= {ms_max:g}); frozen-time linear loops (small signal)")
    return CheckResult("loop:robustness", holds, "sampled", samples=stability.samples, figures=fig,
                       counterexample=None if holds else {"disk_margin": dm, "Ms": ms}, detail=detail)


def integrator_check(plant: RobotModel, Ts: float, n_sub: int) -> CheckResult:
    """The plant's RK4 sub-step ``Ts / n_sub`` inside its stability region (:func:`~fnnsmc_cg.sim.stiffness.rk4_check`).

    Parameters
    ----------
    plant : RobotModel
        The simulated arm.
    Ts : float
        Sample time [s].
    n_sub : int
        RK4 sub-steps per sample.

    Returns
    -------
    CheckResult
        ``loop:plant_rk4``, method ``sampled`` (the plant linearised at seeded poses).
    """
    from fnnsmc_cg.sim.stiffness import SAMPLES, rk4_check

    c = rk4_check(plant, Ts, n_sub)
    h = c.Ts / c.n_sub
    fig = {"h_lambda": h * c.fastest_decay, "n_sub": c.n_sub, "n_sub_needed": c.needed, "Ts": c.Ts, "h": h,
           "fastest_decay": c.fastest_decay, "worst_factor": c.worst_factor}
    return CheckResult("loop:plant_rk4", c.ok, "sampled", samples=2 * SAMPLES, figures=fig,
                       counterexample=None if c.ok else {"n_sub": c.n_sub, "n_sub_needed": c.needed},
                       detail=c.message() + " (the plant linearised at sampled poses, at rest and in slow motion)")


def feedforward_check(controller: Controller, plant: RobotModel, scenario: Scenario, params=None, *,
                      samples: int = 400) -> CheckResult | None:
    """The nominal feed-forward's peak torque within ``tau_max`` along the reference.

    ``M_R(q_d) qdd_d + C_R(q_d, qd_d) qd_d + G_R(q_d) + F_R(qd_d)`` (the nominal model's inverse
    dynamics on the reference, :func:`nominal_model`) at ``samples`` times over the scenario's duration.

    Parameters
    ----------
    controller : Controller
        The controller; None is returned when it feeds nothing forward (PID, AF) or has no ``tau_max``.
    plant : RobotModel
        The simulated arm (for :func:`nominal_model`).
    scenario : Scenario
        The reference.
    params : array_like, optional
        Run-time parameters (``tau_max[i]`` among them; default ``controller.p0``).
    samples : int
        Reference samples.

    Returns
    -------
    CheckResult or None
        ``loop:feedforward_peak``, method ``sampled``.
    """
    p = _params(controller, params)
    tmax = _tau_max(controller, p)
    if not controller.feedforward or tmax is None:
        return None
    nom = nominal_model(controller, plant)
    t = np.linspace(0.0, scenario.duration, samples)
    qd, qdd, qddd = scenario.reference_numpy(t)
    inv = nom.inverse.map(samples)
    tau = np.asarray(inv(qd.T, qdd.T, qddd.T, np.zeros((nom.n, samples)))).T
    peak = np.max(np.abs(tau), axis=0)
    k = np.argmax(np.abs(tau), axis=0)
    ratio = peak / tmax
    j = int(np.argmax(ratio))
    holds = bool(np.all(peak <= tmax))
    fig = {"ratio": ratio.tolist(), "peak": peak.tolist(), "tau_max": tmax.tolist(),
           "t_peak": [float(t[i]) for i in k], "nominal_model": nom.name, "terms": list(controller.feedforward)}
    detail = (f"nominal feed-forward {'+'.join(controller.feedforward)} of {nom.name} along the reference: peak "
              f"{peak[j]:.4g} N m at joint {j} (t = {t[k[j]]:.3g} s) = {ratio[j]:.3g} x tau_max {tmax[j]:.4g} N m"
              + ("" if holds else "; the controller saturates on the reference itself"))
    return CheckResult("loop:feedforward_peak", holds, "sampled", samples=samples, figures=fig,
                       counterexample=None if holds else {"joint": j, "t": float(t[k[j]]), "tau": float(tau[k[j], j])},
                       detail=detail)


def _run_figures(res, Ts: float, tau_max) -> dict:
    tau = np.asarray(res.tau)
    N = tau.shape[0]
    a = max(N // 10, 1)
    dtau = np.abs(np.diff(tau[a:], axis=0)) if N - a > 1 else np.zeros((1, tau.shape[1] if tau.ndim == 2 else 1))
    # bang-bang: one sample swings the torque by tau_max or more (a saturated sampling oscillation)
    bang = bool(tau_max is not None and np.any(dtau >= np.asarray(tau_max)[None, :]))
    e = np.abs(np.asarray(res.q_des) - np.asarray(res.q))
    return {"Ts": Ts, "samples": int(N), "diverged": res.diverged is not None, "torque_rate": float(dtau.max() / Ts),
            "bang_bang": bang, "max_error_second_half": float(e[N // 2:].max()) if N else float("inf")}


def _fine(run: dict, ref: dict) -> bool:
    return (not run["diverged"] and not run["bang_bang"]
            and run["torque_rate"] <= BURST_RATIO * max(ref["torque_rate"], 1e-9)
            and run["max_error_second_half"] <= ERROR_RATIO * ref["max_error_second_half"] + 1e-3)


def ts_limit_check(controller: Controller, plant: RobotModel, scenario: Scenario, params=None, *,
                   ts_linear: float | None = None, n_sub: int = 1, backend: str = "c",
                   duration: float = CONFIRM_DURATION) -> CheckResult | None:
    """The linear "largest stable Ts" confirmed by simulating the nonlinear loop at 0.5, 0.9 and 1.1 x of it.

    ``Ts`` is changed as a run-time parameter (``simulate(..., params=...)``: one compiled loop).
    Holds when the runs at 0.5 and 0.9 x are fine (not diverged, no sample that swings a torque by
    ``tau_max`` or more; at 0.9 x the torque rate within :data:`BURST_RATIO` and the second-half
    error within :data:`ERROR_RATIO` of the run at 0.5 x); the figure ``sharp``
    says whether the run at 1.1 x is not fine (the linear limit is the nonlinear one); where it is
    not sharp, the detail says in one line that the linear figure does not describe the nonlinear loop.

    Parameters
    ----------
    controller : Controller
        Needs ``Ts`` among its run-time parameters (else None is returned).
    plant, scenario : RobotModel, Scenario
        The simulated arm and the scenario (its reference and disturbance).
    params : array_like, optional
        Run-time parameters (default ``controller.p0``).
    ts_linear : float, optional
        The linear limit [s] (default: the smallest largest-stable-Ts along the reference).
    n_sub : int
        RK4 sub-steps per sample of the simulations.
    backend : str
        Simulation backend.
    duration : float
        Simulated time of each run [s] (at most the scenario's).

    Returns
    -------
    CheckResult or None
        ``loop:Ts_limit_nonlinear``, method ``sampled`` (3 runs).
    """
    from fnnsmc_cg import linearize as lz
    from fnnsmc_cg.sim.simulate import simulate

    if "Ts" not in controller.param_names:
        return None
    p = _params(controller, params)
    if ts_linear is None:
        loops = lz.linearize_loop_along(controller, _times(scenario, QUICK_POINTS), model=plant, scenario=scenario,
                                        params=p, nominal=nominal_model(controller, plant)
                                        if controller.feedforward else None)
        ts_linear = min(lz.max_stable_Ts(lp) for lp in loops)
    if not 0.0 < ts_linear < 1.0:
        return CheckResult("loop:Ts_limit_nonlinear", ts_linear > 0.0, "sampled", samples=0,
                           figures={"Ts_linear": ts_linear},
                           detail=("no sampling limit in the linear scan up to 1 s: nothing to confirm" if ts_linear
                                   else "the linear loop is unstable at every Ts: nothing to confirm"))
    sc = scenario.with_duration(min(duration, scenario.duration))
    runs = {}
    for f in (0.5, 0.9, 1.1):
        q = p.copy()
        q[controller.param_index("Ts")] = f * ts_linear
        res = simulate(controller, sc, backend=backend, params=q, n_sub=n_sub)
        runs[f] = _run_figures(res, f * ts_linear, _tau_max(controller, p))
    ok = _fine(runs[0.9], runs[0.5]) and not runs[0.5]["diverged"] and not runs[0.5]["bang_bang"]
    sharp = not _fine(runs[1.1], runs[0.5])
    fig = {"Ts_linear": ts_linear, "fine_at_0.9": ok, "sharp": sharp, "runs": {str(k): v for k, v in runs.items()},
           "duration": sc.duration}
    r9, r11 = runs[0.9], runs[1.1]
    if not ok:
        detail = (f"the nonlinear loop is not fine at 0.9 x the linear limit {ts_linear:.4g} s (diverged "
                  f"{r9['diverged']}, torque rate {r9['torque_rate']:.3g} N m/s, error {r9['max_error_second_half']:.3g}"
                  " rad): the linear figure is not a safe limit")
    elif sharp:
        detail = (f"linear limit Ts = {ts_linear:.4g} s confirmed: fine at 0.9 x, at 1.1 x "
                  + ("diverged" if r11["diverged"] else f"torque rate {r11['torque_rate']:.3g} N m/s "
                     f"({r11['torque_rate'] / max(runs[0.5]['torque_rate'], 1e-9):.3g} x), error "
                     f"{r11['max_error_second_half']:.3g} rad"))
    else:
        detail = (f"the linear figure does not describe the nonlinear loop: largest stable Ts {ts_linear:.4g} s "
                  f"(linear), but nothing changes at 1.1 x (torque rate {r11['torque_rate']:.3g} vs "
                  f"{r9['torque_rate']:.3g} N m/s at 0.9 x, error {r11['max_error_second_half']:.3g} rad)")
    return CheckResult("loop:Ts_limit_nonlinear", ok, "sampled", samples=3, figures=fig,
                       counterexample=None if ok else {"Ts": 0.9 * ts_linear, **r9}, detail=detail)


def _regulation(scenario: Scenario, q_star: np.ndarray, duration: float) -> Scenario:
    """The scenario's arm held at ``q_star`` (constant reference, no disturbance)."""
    ref = tuple(JointReference(float(v), ()) for v in q_star)
    return dataclasses.replace(scenario, name="regulation", reference=ref, disturbances=(), duration=duration,
                               q0=tuple(float(v) for v in q_star), qdot0=(0.0,) * len(q_star),
                               description="regulation at a point of the reference")


def small_signal_check(controller: Controller, plant: RobotModel, scenario: Scenario, params=None, *,
                       steps: Sequence[float] = STEP_SIZES, n_sub: int = 1, backend: str = "c",
                       duration: float = STEP_DURATION, tolerance: float = VALIDITY_TOLERANCE
                       ) -> CheckResult | None:
    """The range of step sizes over which the small-signal model describes the nonlinear loop.

    Regulation at the reference's point at ``t = 0``: the arm starts ``a`` off on every joint
    (``q0 = q* - a``), for each ``a`` of ``steps``; the nonlinear error ``e = q_des - q``
    (:func:`fnnsmc_cg.sim.simulate.simulate`, adaptation running) against the sampled linear
    model's (``linearize_loop`` at ``q*``, same initial deviation, frozen adaptation), relative
    error ``max |e_nl - e_lin| / max |e_lin|``.

    Parameters
    ----------
    controller : Controller
        A controller with the robust term ``tau_s`` in its log (FNN-SMC, SMC); else None is returned.
    plant, scenario : RobotModel, Scenario
        The simulated arm and the scenario (its reference's point at t = 0).
    params : array_like, optional
        Run-time parameters (default ``controller.p0``).
    steps : sequence of float
        Step sizes [rad], > 0.
    n_sub : int
        RK4 sub-steps per sample.
    backend : str
        Simulation backend.
    duration : float
        Simulated time per step [s].
    tolerance : float
        Largest relative error of a step the model describes.

    Returns
    -------
    CheckResult or None
        ``loop:small_signal_range``, method ``sampled`` (one sample per step): holds when some step
        size is within ``tolerance``; figures ``valid_from``, ``valid_to`` [rad] (the contiguous
        range around the best step), ``s_from``, ``s_to`` (the corresponding ``|s| = Lambda a``)
        and every step's relative error.
    """
    from fnnsmc_cg import linearize as lz
    from fnnsmc_cg.sim.simulate import simulate

    if not lz.has_robust_term(controller):
        return None
    p = _params(controller, params)
    Ts = _Ts(controller, p)
    q_star = scenario.reference_numpy(0.0)[0]
    nom = nominal_model(controller, plant) if controller.feedforward else None
    loop = lz.linearize_loop(controller, q_star, model=plant, params=p, nominal=nom)
    A, B, C, D = (np.asarray(M) for M in loop.matrices(Ts))
    n = controller.n
    z_star = loop.ctrl_lin.state[list(loop.ctrl_lin.dynamic)]
    z0 = np.asarray(controller.x0, float)[list(loop.ctrl_lin.dynamic)]
    reg = _regulation(scenario, q_star, duration)
    lam = _param_vector(controller, p, "Lambda")
    errs = []
    for a in steps:
        sc = dataclasses.replace(reg, q0=tuple(float(v) for v in q_star - a))
        res = simulate(controller, sc, backend=backend, params=p, n_sub=n_sub)
        e_nl = np.asarray(res.q_des) - np.asarray(res.q)
        N = e_nl.shape[0]
        x = np.concatenate([-a * np.ones(n), np.zeros(n), z0 - z_star])
        e_lin = np.empty((N, n))
        for k in range(N):
            e_lin[k] = -x[:n]
            x = A @ x
        scale = np.max(np.abs(e_lin))
        errs.append(float(np.max(np.abs(e_nl - e_lin)) / scale) if res.diverged is None and scale > 0 else math.inf)
    errs = np.array(errs)
    good = errs <= tolerance
    fig = {"valid_from": None, "valid_to": None, "s_from": None, "s_to": None, "steps": list(map(float, steps)),
           "relative_error": errs.tolist(), "tolerance": tolerance, "q_star": q_star.tolist(), "duration": duration}
    if not good.any():
        return CheckResult("loop:small_signal_range", False, "sampled", samples=len(steps), figures=fig,
                           counterexample={"best_step": float(steps[int(np.argmin(errs))]),
                                           "relative_error": float(errs.min())},
                           detail=(f"the small-signal model describes no step of {steps[0]:g} .. {steps[-1]:g} rad "
                                   f"within {tolerance:.0%} (best {errs.min():.3g}): do not use its figures"))
    b = int(np.argmin(errs))
    lo = hi = b
    while lo > 0 and good[lo - 1]:
        lo -= 1
    while hi < len(steps) - 1 and good[hi + 1]:
        hi += 1
    lmin = float(np.min(lam)) if lam is not None else 1.0
    lmax = float(np.max(lam)) if lam is not None else 1.0
    fig.update(valid_from=float(steps[lo]), valid_to=float(steps[hi]), s_from=lmin * float(steps[lo]),
               s_to=lmax * float(steps[hi]))
    below = f"{errs[0]:.3g} relative error at {steps[0]:g} rad (the relay Ks sgn(s) dominates)" if lo > 0 else ""
    above = (f"{errs[-1]:.3g} at {steps[-1]:g} rad (boundary layer / saturation)" if hi < len(steps) - 1 else "")
    outside = "; ".join(x for x in (below, above) if x)
    detail = (f"small-signal model valid (within {tolerance:.0%}) for steps {steps[lo]:g} .. {steps[hi]:g} rad, "
              f"|s| about {fig['s_from']:.2g} .. {fig['s_to']:.2g}"
              + (f"; outside: {outside}" if outside else "")
              + "; its linear figures hold only in this range (frozen adaptation)")
    return CheckResult("loop:small_signal_range", True, "sampled", samples=len(steps), figures=fig, detail=detail)


def _param_vector(controller: Controller, p: np.ndarray, group: str):
    names = [nm for nm in controller.param_names if nm.split("[", 1)[0] == group]
    return None if not names else np.array([p[controller.param_index(nm)] for nm in names])


# ---------------------------------------------------------------------------------------------
# all of them

def _resolve(controller, scenario, robot):
    """``(controller, scenario, plant)`` from names or objects."""
    from fnnsmc_cg import presets

    sc = get_scenario(scenario if scenario is not None else ("nominal" if robot is None else "sine"), robot=robot)
    if not isinstance(controller, Controller):
        controller = presets.controller_for(controller, robot if robot is not None else sc.robot)
    plant = sc.plant()
    if plant.n != controller.n:
        raise ConfigError(f"scenario: expected {controller.n} joints like the controller {controller.name!r}, "
                          f"got {plant.n}")
    return controller, sc, plant


def loop_checks(controller, scenario=None, *, robot=None, params=None, n_sub: int = 1, quick: bool = False,
                backend: str = "c") -> list:
    """Every closed-loop check of a controller in a scenario, with the gains in use.

    Parameters
    ----------
    controller : Controller or str
        A built controller, or a name (:func:`fnnsmc_cg.presets.controller_for` on ``robot``).
    scenario : Scenario or str, optional
        The scenario (default ``nominal``, or ``sine`` with ``robot``); its plant is the simulated arm.
    robot : str, path-like or RobotModel, optional
        The arm for a controller or scenario given by name.
    params : array_like, optional
        The run-time parameters (default ``controller.p0``).
    n_sub : int
        RK4 sub-steps per sample of the plant (the integrator check and the simulations).
    quick : bool
        Only :data:`QUICK_CHECKS` (no simulation; :data:`QUICK_POINTS` operating points), the gate's set.
    backend : str
        Simulation backend of the confirmation runs.

    Returns
    -------
    list of CheckResult
        In the order of :data:`LOOP_CHECKS`; checks that do not apply (no feed-forward, no robust
        term, no run-time ``Ts``) are left out.

    Raises
    ------
    ConfigError, ModelError
        Unknown controller or scenario, bad parameters, joint counts that differ.
    """
    controller, sc, plant = _resolve(controller, scenario, robot)
    n_sub = check_int("n_sub", n_sub, 1, ConfigError)
    p = _params(controller, params)
    stab = sampled_stability_check(controller, plant, sc, p, points=QUICK_POINTS if quick else FULL_POINTS,
                                   margins="worst" if quick else "spread")
    out = [stab, robustness_check(stab),
           integrator_check(plant, _Ts(controller, p), n_sub),
           feedforward_check(controller, plant, sc, p)]
    if not quick:
        ts_lin = stab.figures["max_stable_Ts"]
        if ts_lin is not None:
            out.append(ts_limit_check(controller, plant, sc, p, ts_linear=ts_lin, n_sub=n_sub, backend=backend))
        out.append(small_signal_check(controller, plant, sc, p, n_sub=n_sub, backend=backend))
    return [r for r in out if r is not None]


# ---------------------------------------------------------------------------------------------
# the gate: a hash, a cache, one line

def _scenario_text(sc: Scenario) -> str:
    keep = ("q0", "qdot0", "reference", "duration", "payload", "coulomb", "viscous", "friction_model", "disturbances",
            "tool_mass", "tool_com")
    return repr([(k, getattr(sc, k, None)) for k in keep])


def verification_key(controller: Controller, plant: RobotModel, scenario: Scenario, params=None, n_sub: int = 1,
                     quick: bool = True) -> str:
    """The hash that ties check results to exactly one model, controller and parameter set.

    SHA-256 over: :data:`CHECKS_VERSION`, the controller step (``casadi.Function.serialize``), its initial state, the run-time
    parameters, the plant's forward and inverse dynamics (serialised, friction and payload
    included), the scenario's reference, initial state, duration and disturbances, ``n_sub`` and the mode.

    Parameters
    ----------
    controller : Controller
        The controller checked (its step Function and initial state are hashed).
    plant : RobotModel
        The simulated arm (its forward and inverse dynamics are hashed).
    scenario : Scenario
        The loop closed (reference, initial state, duration, payload, friction, tool and disturbances).
    params : array_like, optional
        Run-time parameters (default ``controller.p0``).
    n_sub : int
        RK4 sub-steps per sample of the plant.
    quick : bool
        The gate's quick set (:data:`QUICK_CHECKS`) rather than every check: a separate key.

    Returns
    -------
    str
        64 hex digits.
    """
    h = hashlib.sha256()
    for part in (CHECKS_VERSION, controller.step.serialize(),
                 np.asarray(controller.x0, float).tobytes(), _params(controller, params).tobytes(),
                 plant.forward.serialize(), plant.inverse.serialize(), _scenario_text(scenario),
                 f"n_sub={int(n_sub)};quick={bool(quick)}"):
        data = part if isinstance(part, bytes) else str(part).encode()
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


def _trusted(d: Path) -> bool:
    try:
        st = d.stat()
    except OSError:
        return False
    return (stat.S_ISDIR(st.st_mode) and not d.is_symlink() and st.st_uid == os.getuid()
            and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH))


def _cache_dir(cache_dir) -> Path | None:
    d = Path(cache_dir) if cache_dir is not None else default_cache_dir() / "verification"
    try:
        d.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError:
        return None
    return d if _trusted(d) else None


@functools.lru_cache(maxsize=1)
def _checks_code_digest() -> bytes:
    """SHA-256 of the sources the checks' verdicts depend on: this module, the linearisation
    (``fnnsmc_cg/linearize/*.py``, ``symbolic/control/linear.py``) and the RK4 check
    (``fnnsmc_cg/sim/stiffness.py``); a change in any of them makes new cache entries."""
    here = Path(__file__).resolve().parent
    files = [Path(__file__).resolve(), here / "sim" / "stiffness.py", here.parent / "symbolic" / "control" / "linear.py",
             *sorted((here / "linearize").glob("*.py"))]
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.digest()


def cached_loop_checks(controller, scenario=None, *, robot=None, params=None, n_sub: int = 1, cache_dir=None,
                       quick: bool = True) -> tuple:
    """:func:`loop_checks` once per :func:`verification_key`, cached on disk.

    The results live in ``<cache_dir>/<hash of key and the checks' code>.json`` (the sources of
    this module, the linearisation and the integrator check, :func:`_checks_code_digest`: a
    changed check is a new entry; default ``default_cache_dir() / "verification"``,
    :func:`codegen.compile.default_cache_dir`), written atomically
    (:func:`symbolic.jsonable.write_json`); a directory not owned by the user, group- or
    world-writable, or a link is not used (the checks run, nothing is cached); an unreadable entry
    is recomputed.

    Parameters
    ----------
    controller, scenario, robot, params, n_sub, quick
        As for :func:`loop_checks`.
    cache_dir : path-like, optional
        The cache directory.

    Returns
    -------
    tuple
        ``(results, key, cached)``: the list of CheckResult, the key (64 hex digits) and whether
        the results came from the cache.
    """
    controller, sc, plant = _resolve(controller, scenario, robot)
    key = verification_key(controller, plant, sc, params, n_sub, quick)
    d = _cache_dir(cache_dir)
    entry = hashlib.sha256(key.encode() + _checks_code_digest()).hexdigest()
    path = None if d is None else d / f"{entry}.json"
    if path is not None and path.is_file() and not path.is_symlink():
        try:
            import json
            doc = from_jsonable(json.loads(path.read_text(encoding="utf-8")))
            if doc.get("key") == key:
                return [CheckResult(**r) for r in doc["results"]], key, True
        except (OSError, ValueError, TypeError, KeyError):
            pass
    results = loop_checks(controller, sc, params=params, n_sub=n_sub, quick=quick)
    if path is not None:
        try:
            write_json(path, verification_doc(results, key, controller=controller, plant=plant, scenario=sc))
        except OSError:
            pass
    return results, key, False


def verification_doc(results: Sequence[CheckResult], key: str, *, controller: Controller | None = None,
                     plant: RobotModel | None = None, scenario: Scenario | None = None) -> dict:
    """The verification record (``verification.json`` of a bundle, an entry of the gate's cache).

    Parameters
    ----------
    results : sequence of CheckResult
        The results of :func:`loop_checks` (or :func:`cached_loop_checks`) for that key.
    key : str
        :func:`verification_key` of exactly that model, controller and parameters.
    controller, plant, scenario : optional
        Named in the record.

    Returns
    -------
    dict
        ``key``, ``controller``, ``plant``, ``scenario``, ``held`` / ``failed`` (check names),
        ``all_hold`` and ``results`` (each :meth:`CheckResult.to_dict`).
    """
    return {"key": key, "controller": None if controller is None else controller.name,
            "plant": None if plant is None else plant.name, "scenario": None if scenario is None else scenario.name,
            "held": [r.name for r in results if r.holds], "failed": [r.name for r in results if not r.holds],
            "all_hold": all(r.holds for r in results), "results": [r.to_dict() for r in results]}


def short_verdict(r: CheckResult) -> str:
    """A few words with the main figure of a closed-loop check result (for one-line reports).

    Parameters
    ----------
    r : CheckResult
        A result of :func:`loop_checks`.

    Returns
    -------
    str
        The check's main figure in words (``"disk margin 0.42, Ms 1.9"``); ``r.detail`` for a check
        without its own wording or with figures missing.
    """
    f = r.figures
    try:
        if r.name == "loop:sampled_stability":
            if f.get("worst_spectral_radius") is None:
                why = str((r.counterexample or {}).get("linearisation", ""))
                return "not linearisable on the reference" + (f": {why[:120]}" if why else "")
            return (f"spectral radius {f['worst_spectral_radius']:.6g} at t = {f['worst_t']:.3g} s, largest stable "
                    f"Ts {f['max_stable_Ts']:.3g} s vs {f['Ts']:g} s")
        if r.name == "loop:robustness":
            if f.get("disk_margin") is None or f.get("Ms") is None or (r.counterexample or {}).get("stable") is False:
                return "no margins (stability not shown)"
            return f"disk margin {f['disk_margin']:.3g}, Ms {f['Ms']:.3g}"
        if r.name == "loop:plant_rk4":
            return (f"RK4 h |lambda| = {f['h_lambda']:.3g} at n_sub = {f['n_sub']}"
                    + ("" if r.holds else f", needs n_sub >= {f['n_sub_needed']}"))
        if r.name == "loop:feedforward_peak":
            j = int(np.argmax(f["ratio"]))
            return f"feed-forward peak {f['ratio'][j]:.3g} x tau_max at joint {j}"
        if r.name == "loop:Ts_limit_nonlinear":
            return f"linear Ts limit {f['Ts_linear']:.3g} s, " + ("sharp" if f.get("sharp") else "not sharp")
        if r.name == "loop:small_signal_range":
            return ("no step size within the tolerance" if f.get("valid_from") is None
                    else f"valid for steps {f['valid_from']:g} .. {f['valid_to']:g} rad")
    except (KeyError, TypeError, ValueError):
        pass
    return r.detail


def gate_line(results: Sequence[CheckResult], command: str) -> str | None:
    """One stderr line when a closed-loop check does not hold (None when all hold).

    Parameters
    ----------
    results : sequence of CheckResult
        The gate's results (:func:`cached_loop_checks`).
    command : str
        The command's name (``"simulate"``).

    Returns
    -------
    str or None
        ``"fnnsmc-cg <command>: warning: closed-loop checks fail (k of n): <name> (<figures>); ...; details: fnnsmc-cg check ..."``.
    """
    failed = [r for r in results if not r.holds]
    if not failed:
        return None
    what = "; ".join(f"{r.name} ({short_verdict(r)})" for r in failed)
    return (f"fnnsmc-cg {command}: warning: closed-loop checks fail ({len(failed)} of {len(results)}): {what}; "
            "details: fnnsmc-cg check --robot R --controller NAME")


def banner_line(results: Sequence[CheckResult], key: str) -> str:
    """The bundle banner's verification line: which checks held, which failed, and the key.

    Parameters
    ----------
    results : sequence of CheckResult
        The results recorded in the bundle's ``verification.json``.
    key : str
        Their :func:`verification_key` (64 hex digits; the first 16 are printed).

    Returns
    -------
    str
        ``"Verification <key[:16]>: held a, b; FAILED c (verification.json)."``.
    """
    held = [r.name for r in results if r.holds]
    failed = [r.name for r in results if not r.holds]
    text = f"Verification {key[:16]}: held {', '.join(held) or 'none'}"
    if failed:
        text += f"; FAILED {', '.join(failed)}"
    return text + " (verification.json)."


def gate(controller, scenario=None, command: str = "simulate", *, robot=None, params=None, n_sub: int = 1,
         stream=None, cache_dir=None) -> tuple:
    """The gate of ``simulate``, ``sweep`` and ``codegen``: the quick checks (cached), one stderr line on a failure.

    Parameters
    ----------
    controller, scenario, robot, params, n_sub
        As for :func:`loop_checks`.
    command : str
        The command named in the line.
    stream : file-like, optional
        Where the line goes (default ``sys.stderr``).
    cache_dir : path-like, optional
        As for :func:`cached_loop_checks`.

    Returns
    -------
    tuple
        ``(results, key)``; results empty and key None when the checks could not run for this
        controller (then the line says why).
    """
    import sys

    from symbolic.errors import ModelError

    out = sys.stderr if stream is None else stream
    try:
        results, key, _ = cached_loop_checks(controller, scenario, robot=robot, params=params, n_sub=n_sub,
                                             cache_dir=cache_dir)
    except (ConfigError, ModelError, np.linalg.LinAlgError) as err:
        out.write(f"fnnsmc-cg {command}: warning: the closed-loop checks could not run: "
                  f"{str(err).splitlines()[0] if str(err) else type(err).__name__}\n")
        return [], None
    line = gate_line(results, command)
    if line is not None:
        out.write(line + "\n")
        out.flush()
    return results, key
