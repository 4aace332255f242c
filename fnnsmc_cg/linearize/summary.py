"""``fnnsmc-cg linearize``: the analysis of one loop as a JSON-ready dict and its printout.

The command's options and handler are :mod:`fnnsmc_cg.cli.linearize`; it calls :func:`loop_summary`,
:func:`along_reference`, :func:`print_summary` and :func:`has_robust_term` of this module.

The JSON follows the toolkit's one rule (:mod:`symbolic.jsonable`): an infinite margin is written
``"inf"`` (the dB of a zero lower gain margin ``"-inf"``), ``null`` means "not applicable".  It
carries the closed loop's ``A, B, C, D`` with their state / input / output labels, the loop-breaking
convention and the sign ``control.feedback`` needs (``model``).
"""
from __future__ import annotations

import math

import numpy as np

from symbolic.bounds import check_number
from symbolic.errors import ConfigError

from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.linearize.disturbance import (PREDICTION_SCENARIO, SPREAD_POINTS, disturbance_gain, prediction_term,
                                             trajectory_spread)
from fnnsmc_cg.linearize.margins import (MARGIN_GRID, damping, input_loop, joint_margins, mimo_disk_margin,
                                         sampled_validity, sensitivity,
                                         tracking_bandwidth)
from fnnsmc_cg.linearize.models import LinearLoop, has_robust_log, robust_slope
from fnnsmc_cg.linearize.sampled import NEUTRAL_TOL, stable_Ts_limit

__all__ = ["loop_summary", "print_summary", "parse_gains", "has_robust_term", "along_reference"]


def _pair(z) -> list:
    return [float(np.real(z)), float(np.imag(z))]


def _operating_point(loop: LinearLoop) -> dict:
    pl, cl = loop.plant_lin, loop.ctrl_lin
    return {"q": pl.q.tolist(), "qdot": pl.qdot.tolist(), "tau": pl.tau.tolist(),
            "controller_state": dict(zip(cl.state_names, cl.state[list(cl.dynamic)].tolist())),
            "reference": "regulation: q_des = q*, qdot_des = qddot_des = 0", "q_source": loop.point_source,
            "frozen_parameters": loop.frozen}


def _friction(loop: LinearLoop) -> dict:
    pl = loop.plant_lin
    ff = loop.ff_friction_slope
    return {"choice": loop.friction, "model": pl.friction, "width": pl.friction_width,
            "slope_at_point": pl.friction_slope.tolist(),
            "controller_feedforward_slope": None if ff is None else ff.tolist(),
            "note": ("Coulomb sign(qdot) is not differentiable at qdot = 0; "
                     + ("Coulomb dropped, viscous damping kept (the sign model's Jacobian)"
                        if loop.friction == "viscous" else "linearised as Fc tanh(qdot/width), slope Fc/width at rest"
                        if pl.friction == "tanh" else "friction dropped")
                     + ("; the controller's feed-forward F_R is smoothed the same way" if ff is not None else ""))}


def _robust_term(loop: LinearLoop) -> dict:
    return {"mode": loop.robust, "slope_dtau_s_ds": robust_slope(loop),
            "note": ("Ks sgn(s) has derivative 0 and drops out; gamma eta s/||s||_eps is kept with "
                     "its slope at the point (valid for |s| << eps)" if loop.robust == "keep" else
                     "the robust term tau_s (eq. 20) is removed (large-signal model, |s| >> eps)")}


def _switched_or_none(scenario):
    """The scenario's switched-on disturbance term, or None when it has none (no prediction)."""
    if scenario is None:
        return None
    sc = get_scenario(scenario)
    if sum(1 for d in sc.disturbances if d.start > 0) == 0:
        return None
    return prediction_term(sc)


def _mimo(loop: LinearLoop, Ts: float | None) -> dict:
    """The multi-loop disk margin at the torque inputs (:func:`~fnnsmc_cg.linearize.margins.mimo_disk_margin`)."""
    a, g, p, w = mimo_disk_margin(input_loop(loop, Ts))
    return {"alpha": a, "gain_margin_db": g, "phase_margin_deg": p, "omega": w, "skew": 0.0,
            "time_domain": "continuous" if Ts is None else f"sampled at Ts = {Ts:g} s",
            "method": ("all torque inputs perturbed at once; mu of S - I/2 bounded by D-scaling (exact for <= 3 "
                       "joints, a lower bound on alpha beyond); no slycot needed")}


def _margins(loop: LinearLoop, Ts: float | None) -> list:
    """Each joint's margins with their ``time_domain``; continuous ones also with ``sampled_validity``
    (:func:`~fnnsmc_cg.linearize.margins.sampled_validity` against the loop sampled at ``loop.Ts``)."""
    ms = joint_margins(loop, Ts)
    if Ts is not None:
        return [m.to_dict() | {"time_domain": f"sampled at Ts = {Ts:g} s"} for m in ms]
    sm = joint_margins(loop, loop.Ts, exact_delay=False)
    return [m.to_dict() | {"time_domain": "continuous", "sampled_validity": sampled_validity(m, s, loop.Ts)}
            for m, s in zip(ms, sm)]


def loop_summary(loop: LinearLoop, *, discrete: bool = False, max_Ts: float | None = None,
                 scenario=PREDICTION_SCENARIO) -> dict:
    """The analysis of one loop (what ``fnnsmc-cg linearize --json`` writes, through :mod:`symbolic.jsonable`).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    discrete : bool
        Analyse the sampled loop at ``loop.Ts`` (z-plane poles, sampled margins with the exact
        delay margin, sampled sensitivity and tracking) instead of the continuous-time one.
    max_Ts : float, optional
        A precomputed :func:`~fnnsmc_cg.linearize.sampled.max_stable_Ts` [s] (default: computed here).
    scenario : Scenario or str or None
        The disturbance of ``disturbance_gain``
        (:func:`~fnnsmc_cg.linearize.disturbance.prediction_term`; default ``"disturbance"``);
        None, or a scenario without a switched-on term: no prediction (``null``).

    Returns
    -------
    dict
        Keys ``controller``, ``kind``, ``time_domain``, ``Ts`` [s], ``operating_point`` (``q`` [rad],
        ``qdot`` [rad/s], ``tau`` [N m], controller state), ``friction``, ``robust_term`` (eq. (20)),
        ``poles`` ([re, im] pairs; ``pole_plane`` s or z), ``damping``, ``stable``, ``neutral_modes`` (poles within
        1e-9 of s = 0 / z = 1), ``mimo_disk_margin`` (all torque inputs at once,
        :func:`~fnnsmc_cg.linearize.margins.mimo_disk_margin`), ``margins``
        (:meth:`~fnnsmc_cg.linearize.margins.JointMargins.to_dict`, ``inf`` where a margin is
        infinite; classical and disk; each with ``time_domain`` ``"continuous"`` or ``"sampled at
        Ts = ... s"``, a continuous one with ``sampled_validity``,
        :func:`~fnnsmc_cg.linearize.margins.sampled_validity`), ``sensitivity`` (with its grid and whether a peak is at
        the grid's end), ``tracking`` (bandwidth per joint), ``max_stable_Ts`` [s] (neutral modes allowed when the
        loop has some),
        ``disturbance_gain`` (``e_amplitude`` [rad]; null without a disturbance), ``model`` (the
        closed loop's ``A, B, C, D``, labels, ``convention``, ``feedback_sign``),
        ``plant_discretisation`` (how every sampled model discretises the plant:
        :meth:`~fnnsmc_cg.linearize.models.LinearLoop.discretisation`) and, when ``discrete``,
        ``spectral_radius``; with ``loop.n_sub`` set, ``rk4_vs_exact`` (:func:`rk4_vs_exact`).

    Raises
    ------
    ConfigError
        A scenario with more than one switched-on term, or one that is not a sinusoid.
    """
    Ts = loop.Ts if discrete else None
    A = loop.matrices(Ts)[0]
    poles = np.linalg.eigvals(A)
    poles = poles[np.lexsort((poles.imag, np.abs(poles) if discrete else poles.real))]
    sens = sensitivity(loop, Ts=Ts)
    term = _switched_or_none(scenario)
    out = {
        "controller": loop.controller,
        "kind": loop.kind,
        "time_domain": "discrete" if discrete else "continuous",
        "Ts": loop.Ts,
        "operating_point": _operating_point(loop),
        "friction": _friction(loop),
        "robust_term": _robust_term(loop),
        "pole_plane": "z" if discrete else "s",
        "poles": [_pair(p) for p in poles],
        "damping": [{"pole": _pair(p), "wn": wn, "zeta": z} for p, wn, z in damping(loop, Ts)],
        "stable": bool(np.all(np.abs(poles) < 1.0) if discrete else np.all(poles.real < 0)),
        "neutral_modes": int(np.sum(np.abs(poles - 1.0) <= NEUTRAL_TOL if discrete else np.abs(poles) <= NEUTRAL_TOL)),
        "margins": _margins(loop, Ts),
        "mimo_disk_margin": _mimo(loop, Ts),
        "margin_grid_rad_s": [MARGIN_GRID[0], MARGIN_GRID[1] if Ts is None else math.pi / Ts],
        "sensitivity": {"Ms": sens.Ms, "Mt": sens.Mt, "w_Ms": sens.w_Ms, "w_Mt": sens.w_Mt,
                        "Ms_at_grid_edge": sens.Ms_at_grid_edge, "Mt_at_grid_edge": sens.Mt_at_grid_edge,
                        "grid_rad_s": [float(sens.omega[0]), float(sens.omega[-1])],
                        "where": "plant input (torques), L = -K P"},
        "tracking": tracking_bandwidth(loop, Ts).to_dict(),
        "max_stable_Ts": stable_Ts_limit(loop) if max_Ts is None else max_Ts,
        "disturbance_gain": None if term is None else {
            "omega": term.omega, "amplitude": [float(a) for a in term.amplitude],
            "e_amplitude": disturbance_gain(loop, term.omega, term.amplitude, Ts=Ts).tolist()},
        "model": loop.to_dict(Ts),
    }
    out["plant_discretisation"] = loop.discretisation()
    if discrete:
        out["spectral_radius"] = float(np.max(np.abs(poles)))
    if loop.n_sub is not None:
        out["rk4_vs_exact"] = rk4_vs_exact(loop)
    return out


def rk4_vs_exact(loop: LinearLoop, Ts: float | None = None) -> dict:
    """The sampled loop with the simulator's RK4 plant map against the one with the exact ZOH.

    Parameters
    ----------
    loop : LinearLoop
        A loop with ``n_sub`` set (:meth:`~fnnsmc_cg.linearize.models.LinearLoop.with_n_sub`).
    Ts : float, optional
        Sample time [s] (default ``loop.Ts``).

    Returns
    -------
    dict
        ``n_sub``, ``Ts`` [s], ``spectral_radius_rk4`` and ``spectral_radius_exact`` of the closed
        loop, ``max_pole_shift`` (largest distance of an RK4 pole from its nearest exact one, in the
        z-plane), ``plant_map_difference`` (largest entry of ``|Ad_rk4 - Ad_zoh|`` and
        ``|Bd_rk4 - Bd_zoh|`` relative to the largest entry of the ZOH matrices), the plant's own
        ``plant_spectral_radius_rk4`` and ``plant_spectral_radius_exact``, and
        ``rk4_unstable_modes``: the decaying plant modes (``Re lambda < 0``, ``|exp(lambda Ts)| < 1``)
        that RK4 maps outside the unit circle (``|R(h lambda)|^n_sub > 1``), as ``[re, im]`` [1/s].

    Raises
    ------
    ConfigError
        ``loop.n_sub`` is None.
    """
    if loop.n_sub is None:
        raise ConfigError("loop: expected a loop with n_sub set (LinearLoop.with_n_sub), got n_sub = None")
    Ts = loop.Ts if Ts is None else float(Ts)
    exact = loop.with_n_sub(None)
    z_rk, z_ex = np.linalg.eigvals(loop.matrices(Ts)[0]), np.linalg.eigvals(exact.matrices(Ts)[0])
    shift = float(max(np.min(np.abs(z_ex - z)) for z in z_rk)) if z_rk.size else 0.0
    Ar, Br, _ = loop.plant_sampled_matrices(Ts)
    Ae, Be, _ = exact.plant_sampled_matrices(Ts)
    scale = max(float(np.max(np.abs(Ae))), float(np.max(np.abs(Be))))
    diff = max(float(np.max(np.abs(Ar - Ae))), float(np.max(np.abs(Br - Be)))) / scale
    lam = np.linalg.eigvals(loop.plant_lin.A)
    hz = lam * Ts / loop.n_sub
    grow = np.abs(1 + hz + hz ** 2 / 2 + hz ** 3 / 6 + hz ** 4 / 24) ** loop.n_sub
    bad = lam[(lam.real < 0) & (grow > 1.0)]
    return {"n_sub": loop.n_sub, "Ts": Ts, "spectral_radius_rk4": float(np.max(np.abs(z_rk))),
            "rk4_unstable_modes": [[float(v.real), float(v.imag)] for v in bad],
            "spectral_radius_exact": float(np.max(np.abs(z_ex))), "max_pole_shift": shift,
            "plant_map_difference": diff,
            "plant_spectral_radius_rk4": float(np.max(np.abs(np.linalg.eigvals(Ar)))),
            "plant_spectral_radius_exact": float(np.max(np.abs(np.linalg.eigvals(Ae))))}


def _fmt_pole(p: complex) -> str:
    return f"{p.real:.5g}" if abs(p.imag) < 1e-12 else f"{p.real:.5g} {'+' if p.imag > 0 else '-'} {abs(p.imag):.5g}j"


def _fmt(v, spec: str, unit: str) -> str:
    """``v`` formatted with ``spec`` and ``unit``, or ``"inf"`` for a non-finite value (an infinite margin)."""
    return f"{v:{spec}} {unit}" if math.isfinite(v) else "inf"


def _margin_line(m: dict) -> str:
    pm = _fmt(m["phase_margin_deg"], ".4g", "deg")
    dm = _fmt(m["delay_margin_s"], ".4g", "s")
    up = _fmt(m["gain_margin_upper_db"], "+.3g", "dB")
    lo = "none" if m["gain_margin_lower"] == 0.0 else _fmt(m["gain_margin_lower_db"], "+.3g", "dB")
    wc = ", ".join(f"{w:.4g}" for w in m["w_gain_crossover"]) or "-"
    dom = "continuous" if m.get("time_domain", "continuous") == "continuous" else "sampled"
    line = (f"joint {m.get('label', m['joint'] + 1)} [{dom}]: GM up {up}, GM down {lo}, PM {pm}, delay margin {dm}"
            + ("" if m["delay_margin_exact_s"] is None
               else f" (PM/wc; exact sampled: {_fmt(m['delay_margin_exact_s'], '.4g', 's')})")
            + f", gain crossover(s) {wc} rad/s")
    dk = m["disk"]
    if dk is not None:
        line += (f"; disk margin {dk['alpha']:.3g}: GM {_fmt(dk['gain_margin_db'], '.3g', 'dB')}, "
                 f"PM {_fmt(dk['phase_margin_deg'], '.3g', 'deg')} (at {dk['omega']:.4g} rad/s)")
    sv = m.get("sampled_validity")
    if sv is not None and not sv["valid"]:
        line += (f"\n    NOT VALID for the loop sampled at Ts = {sv['Ts']:g} s: " + "; ".join(sv["reasons"]))
    return line


def print_summary(summary: dict, loop: LinearLoop, discrete: bool) -> None:
    """Print the analysis of one loop to stdout (what ``fnnsmc-cg linearize`` shows).

    Parameters
    ----------
    summary : dict
        :func:`loop_summary` of ``loop``.
    loop : LinearLoop
        The linearised loop.
    discrete : bool
        Whether ``summary`` is of the sampled loop.
    """
    fr = summary["friction"]
    print(f"linearised closed loop: {loop.controller} ({summary['time_domain']}"
          + (f", Ts = {loop.Ts:g} s" if discrete else "") + f"), robust term: {summary['robust_term']['mode']}")
    src = "" if loop.point_source == "given" else f" (default: {loop.point_source})"
    print(f"operating point: q* = {np.array2string(loop.operating_point, precision=4)} rad{src}, qdot* = 0, "
          f"tau* = {np.array2string(loop.plant_lin.tau, precision=4)} N m (regulation, q_des = q*); controller state "
          + ", ".join(f"{k} = {v:.4g}" for k, v in summary["operating_point"]["controller_state"].items()))
    if fr["choice"] == "viscous":
        print("friction: viscous damping only (Coulomb dropped: the sign model's jump has no slope); slope "
              + ", ".join(f"{v:.3g}" for v in fr["slope_at_point"]) + " N m s/rad")
    elif fr["model"] == "tanh":
        print(f"friction: smooth Fc tanh(qdot/{fr['width']:g}) (sign is not differentiable at rest); slope at rest "
              + ", ".join(f"{v:.3g}" for v in fr["slope_at_point"]) + " N m s/rad")
    else:
        print("friction: none (sign is not differentiable at rest; dropped)")
    if fr["controller_feedforward_slope"] is not None:
        print("controller friction feed-forward F_R: smoothed like the plant, slope "
              + ", ".join(f"{v:.3g}" for v in fr["controller_feedforward_slope"]) + " N m s/rad")
    rt = summary["robust_term"]
    if rt["slope_dtau_s_ds"] is not None:
        print("robust term: " + rt["note"] + "; d tau_s/ds of the step at the point = "
              + ", ".join(f"{v:.4g}" for v in rt["slope_dtau_s_ds"]) + " N m s/rad"
              + (" (in the model)" if rt["mode"] == "keep" else " (not in the model)"))
    print("poles" + (" (z-plane)" if discrete else " [rad/s]") + ", natural frequency [rad/s], damping:")
    for d in summary["damping"]:
        print(f"  {_fmt_pole(complex(*d['pole'])):>28}   wn = {d['wn']:10.4g}   zeta = {d['zeta']:8.4g}")
    nn = summary.get("neutral_modes", 0)
    A = loop.matrices(loop.Ts if discrete else None)[0]
    p = np.linalg.eigvals(A)
    others = (np.abs(p) < 1.0) | (np.abs(p - 1.0) <= NEUTRAL_TOL) if discrete else (p.real < 0) | (np.abs(p) <= NEUTRAL_TOL)
    if summary["stable"]:
        print("stable")
    elif nn and np.all(others):
        print(f"marginally stable: {nn} neutral mode(s) at {'z = 1' if discrete else 's = 0'} (integrator states "
              "without effect on the torque, e.g. Ki = 0, or adaptive laws at zero error), every other pole stable")
    else:
        print("UNSTABLE")
    g0, g1 = summary["margin_grid_rad_s"]
    print(f"margins, {'sampled at Ts = %g s' % loop.Ts if discrete else 'continuous time'} (loop broken at each "
          f"joint's torque input, the other loops closed; crossovers searched on {g0:g} .. {g1:.6g} rad/s):")
    for m in summary["margins"]:
        print("  " + _margin_line(m))
    mm = summary.get("mimo_disk_margin")
    if mm is not None:
        print(f"  all joints at once [{'continuous' if mm['time_domain'] == 'continuous' else 'sampled'}]: disk margin "
              f"{mm['alpha']:.3g}: GM {_fmt(mm['gain_margin_db'], '.3g', 'dB')}, PM {mm['phase_margin_deg']:.3g} deg "
              f"(at {mm['omega']:.4g} rad/s; D-scaled mu, " + ("exact" if loop.n <= 3 else "a lower bound") + ", no slycot)")
    sn = summary["sensitivity"]
    edge = lambda flag: " (the end of the grid)" if flag else ""  # noqa: E731
    print(f"input sensitivity: Ms = {sn['Ms']:.4g} at {sn['w_Ms']:.4g} rad/s{edge(sn['Ms_at_grid_edge'])}, "
          f"Mt = {sn['Mt']:.4g} at {sn['w_Mt']:.4g} rad/s{edge(sn['Mt_at_grid_edge'])}")
    tr = summary["tracking"]
    print("tracking bandwidth (|e_i/q_des_i| = -3 dB): "
          + ", ".join(_fmt(v, ".4g", "rad/s") for v in tr["w_B"]) + "; |q_i/q_des_i| >= -3 dB up to "
          + ", ".join(_fmt(v, ".4g", "rad/s") for v in tr["w_BT"]))
    plant = "ZOH plant" if loop.n_sub is None else f"RK4 plant map, n_sub = {loop.n_sub} fixed"
    print(f"largest stable sample time ({plant}, controller as implemented): {summary['max_stable_Ts']:.4g} s "
          f"(controller Ts = {loop.Ts:g} s)")
    rk = summary.get("rk4_vs_exact")
    if rk is not None:
        print(f"sampled plant: RK4 with n_sub = {rk['n_sub']} (the simulator's map) against the exact ZOH at Ts = "
              f"{rk['Ts']:g} s: plant |z|max {rk['plant_spectral_radius_rk4']:.6g} vs "
              f"{rk['plant_spectral_radius_exact']:.6g}, closed loop |z|max {rk['spectral_radius_rk4']:.6g} vs "
              f"{rk['spectral_radius_exact']:.6g}, largest pole shift {rk['max_pole_shift']:.3g}, plant map "
              f"difference {rk['plant_map_difference']:.3g} (relative)"
              + (f"; RK4 UNSTABLE for {len(rk['rk4_unstable_modes'])} decaying plant mode(s) (fastest "
                 f"{max(abs(complex(*m)) for m in rk['rk4_unstable_modes']):.4g} 1/s): the simulation diverges "
                 "where the exact discretisation decays" if rk["rk4_unstable_modes"] else ""))
    dg = summary["disturbance_gain"]
    if dg is not None:
        print(f"predicted e amplitude for De = {dg['amplitude']} sin({dg['omega']:g} t): "
              + ", ".join(f"{v:.4g}" for v in dg["e_amplitude"]) + " rad")
    al = summary.get("along_reference")
    if al is not None:
        print(f"along the reference of {al['scenario']} ({len(al['times'])} frozen-time loops): slowest pole "
              f"{min(al['slowest_pole']):.4g} .. {max(al['slowest_pole']):.4g} rad/s, largest stable Ts "
              f"{min(al['max_stable_Ts']):.4g} .. {max(al['max_stable_Ts']):.4g} s")


def has_robust_term(ctrl_obj) -> bool:
    """Whether the controller logs the robust term ``tau_s[i]`` of eq. (20), so that
    ``linearize_loop(..., robust="drop")`` can remove it (the large-signal model).

    Parameters
    ----------
    ctrl_obj : Controller
        The controller.

    Returns
    -------
    bool
        True when every ``tau_s[i]`` is in the controller's log (FNN-SMC and SMC).
    """
    return has_robust_log(ctrl_obj)


def parse_gains(ctrl_obj, gains) -> np.ndarray | None:
    """``--gain NAME=VALUE`` options as the controller's run-time parameter vector.

    Parameters
    ----------
    ctrl_obj : Controller
        The controller whose ``param_vector`` is filled.
    gains : sequence of str or None
        ``"Kp=80,60"`` (a group: one value for every entry, or one per entry) or ``"Kd[1]=300"``.

    Returns
    -------
    numpy.ndarray or None
        The checked parameter vector (None without ``--gain``).

    Raises
    ------
    ConfigError
        Naming ``--gain``: not ``NAME=VALUE``, a value that is not a number, ``Ts`` (use ``--Ts``),
        an unknown name or a value outside its range (:meth:`Controller.param_vector`).
    """
    if not gains:
        return None
    overrides = {}
    for g in gains:
        name, sep, value = str(g).partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(f"--gain: expected NAME=VALUE (e.g. Kp=80,60), got {g!r}")
        if name == "Ts":
            raise ConfigError("--gain: the sample time is --Ts (the controller is rebuilt for it), got Ts")
        try:
            vals = [float(v) for v in value.split(",")]
        except ValueError:
            raise ConfigError(f"--gain: expected numbers after {name}=, got {value!r}") from None
        vals = [check_number(f"--gain: {name}", v) for v in vals]       # finite, within +-1e6
        overrides[name] = vals[0] if len(vals) == 1 else vals
    try:
        return ctrl_obj.param_vector(overrides)
    except ConfigError as err:
        raise ConfigError(f"--gain: {err}") from None


def along_reference(ctrl_obj, friction: str, model, scenario, params) -> dict:
    """The spread of the linear picture along a scenario's reference (``fnnsmc-cg linearize``'s
    JSON key ``along_reference``), from :func:`~fnnsmc_cg.linearize.disturbance.trajectory_spread`.

    Parameters
    ----------
    ctrl_obj : Controller
        The controller.
    friction : str
        The friction model (:data:`~fnnsmc_cg.linearize.models.FRICTION_CHOICES`).
    model : RobotModel
        The arm.
    scenario : Scenario
        The scenario whose reference is followed.
    params : numpy.ndarray or None
        The controller's run-time parameters (None: its defaults).

    Returns
    -------
    dict
        ``scenario``, ``times``, ``slowest_pole``, ``fastest_pole``, ``max_stable_Ts`` (one entry per
        frozen-time loop) and a ``note``.
    """
    sp = trajectory_spread(ctrl_obj, friction, scenario=scenario, model=model, params=params)
    return {"scenario": scenario.name, "times": sp.times.tolist(), "slowest_pole": sp.slowest_pole.tolist(),
            "fastest_pole": sp.fastest_pole.tolist(), "max_stable_Ts": sp.max_stable_Ts.tolist(),
            "note": f"{SPREAD_POINTS} frozen-time loops over one period of the scenario's slowest reference sine "
                    "(plant about (q_des, qdot_des)(t) with the inverse-dynamics torque; frozen-time poles are not "
                    "a stability proof of the time-varying loop)"}
