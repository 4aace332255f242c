"""``fnnsmc-cg tune``: its options and its handler; the search is :mod:`fnnsmc_cg.tune`.

Exit codes: 0 a feasible result, written and verified; :data:`EXIT_UNVERIFIED` (4) a feasible
result written whose verification (the full closed-loop checks, the chain) has a check that does
not hold (the file's ``[verification]`` says which); :data:`EXIT_INFEASIBLE` (5) no candidate met
every constraint: nothing is written, one line names the constraints that could not be met;
130 after Ctrl-C (the best feasible point so far written and said so, or nothing when there is
none); 2 bad input, before any work.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from symbolic.errors import ConfigError

from fnnsmc_cg import cli as common
from fnnsmc_cg.cli import robot_help
from fnnsmc_cg.params_file import COMPENSATION, FRICTION_FEEDFORWARD
from fnnsmc_cg.presets import CONTROLLERS

__all__ = ["add_arguments", "run", "EXIT_INFEASIBLE", "records", "FRICTION_CHOICES", "AUTO_FRICTION",
           "friction_choices", "COMPENSATION_CHOICES", "AUTO_COMPENSATION", "compensation_choices", "build_choices",
           "start_params"]

#: Exit code when no candidate met every constraint (nothing written).
EXIT_INFEASIBLE = 5
#: ``--friction-feedforward``'s values: the built choices of :data:`fnnsmc_cg.params_file.FRICTION_FEEDFORWARD`
#: and ``auto`` (:data:`AUTO_FRICTION`, each a separate search, the best feasible kept).
FRICTION_CHOICES = FRICTION_FEEDFORWARD + ("auto",)
#: The built choices ``--friction-feedforward auto`` searches, in order: the rule's alone, on the
#: reference velocity (outside the loop).  ``viscous`` was the escape from the measured-velocity
#: feed-forward's loop path before the rule moved to the reference velocity; with the budget split
#: between the two it lost every case measured (the Z1's CT 0.226 against 0.047 rad over 2 s, its
#: FNN-SMC infeasible against 0.016, the Panda's CT), and each extra search halves the others'
#: time.  ``measured``, the paper's F_R(qdot), has Ms 45-142 at the rule's gains on the Panda and
#: the Z1 and is not tried.
AUTO_FRICTION = ("rule",)
#: ``--compensation``'s values: the built choices of :data:`fnnsmc_cg.params_file.COMPENSATION` and
#: ``auto`` (:data:`AUTO_COMPENSATION`, each a separate search, the best feasible kept).
COMPENSATION_CHOICES = COMPENSATION + ("auto",)
#: The built choices ``--compensation auto`` searches, in order: every one.
AUTO_COMPENSATION = COMPENSATION

#: What ``fnnsmc-cg tune --help`` says the command does (its description).
DESCRIPTION = """\
Choose the run-time parameters of --controller on --robot by optimisation over the compiled closed
loop, starting from the default rule (or --params FILE): the tracking error (RMS or ISE) over the
scenarios and the payload grid plus a chattering penalty, subject to the torque within tau_max
(at its clamp in at most 1 % of the samples), the sampled disk margin (6 dB / 35 deg) and Ms <= 2 along the reference, stability at
--ts-factor x Ts and, for the FNN-SMC, the Lyapunov gain conditions. CMA-ES over the population in
one compiled call, and Ipopt on a smooth surrogate (CasADi derivatives), several starts within
--budget. The result is re-checked in full and written with the verdicts as a parameter file for
--params. Exit 0 verified, 4 written but a check fails, 5 infeasible (nothing written)."""
#: Examples of ``fnnsmc-cg tune`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg tune --controller fnnsmc --budget 60 --out fnnsmc_tuned.toml        # the paper arm
fnnsmc-cg tune --robot ur5 --controller ct --payload 0:3 --budget 120 --starts 2 --out ur5_ct.toml
fnnsmc-cg tune --robot panda --controller fnnsmc --method es --executor local --workers 2 --out panda.toml"""


def add_arguments(p) -> None:
    """Declare the options of ``fnnsmc-cg tune`` on the argparse parser ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The sub-command's parser.
    """
    from fnnsmc_cg.tune import METHODS, OBJECTIVES
    from fnnsmc_cg.tune import problem as pr
    from fnnsmc_cg.tune.variables import SPAN, STRUCTURES
    p.add_argument("--robot", default=None, metavar="ROBOT", help=f"{robot_help()} (default: paper)")
    common.add_robot_options(p)
    p.add_argument("--controller", required=True, metavar="NAME", help=CONTROLLERS.help())
    p.add_argument("--scenario", action=common.Append, default=None, metavar="S",
                   help="a scenario of the objective, name or TOML file (repeatable; default nominal on the paper "
                        "arm, sine on another); its disturbances and sensing effects count; the first one's "
                        "reference gives the operating points of the margins")
    p.add_argument("--payload", default=None, metavar="LO:HI",
                   help=f"payload grid [kg] of the objective: LO, the middle and HI ({pr.PAYLOAD_POINTS} points; "
                        "paper arm: added to each link, another arm: at the flange; default each scenario's own)")
    common.add_Ts_option(p)
    common.add_n_sub_option(p)
    common.add_params_option(p)
    p.add_argument("--duration", type=float, default=pr.DURATION, metavar="SECONDS",
                   help=f"simulated time of each scenario while tuning (default {pr.DURATION:g})")
    p.add_argument("--objective", choices=OBJECTIVES, default="rms",
                   help="rms: RMS tracking error over joints and samples [rad]; rms_max: the worst joint's RMS [rad]; "
                        "ise: sum ||e||^2 Ts [rad^2 s] "
                        "(mean over scenarios and payloads; default rms)")
    p.add_argument("--chatter-weight", type=float, default=pr.CHATTER_WEIGHT, metavar="W",
                   help="weight of the chattering term mean |tau_k - tau_k-1| / tau_max (per sample, relative) in "
                        f"the objective [rad] (default {pr.CHATTER_WEIGHT:g})")
    p.add_argument("--max-chatter", type=float, default=None, metavar="RATIO",
                   help="constraint: chattering at most RATIO x the start's (default: none)")
    p.add_argument("--chatter-per-joint", action="store_true",
                   help="with --max-chatter: every joint's chattering at most RATIO x that joint's at the start "
                        "(default: their mean)")
    p.add_argument("--disk-min", type=float, default=pr.disk_alpha(), metavar="ALPHA",
                   help=f"constraint: balanced disk margin alpha >= ALPHA at every operating point (default "
                        f"{pr.disk_alpha():.4g}: +-{pr.DISK_GAIN_DB:g} dB and {pr.DISK_PHASE_DEG:g} deg)")
    p.add_argument("--ms-max", type=float, default=pr.MS_MAX, metavar="MS",
                   help=f"constraint: input sensitivity peak Ms <= MS (default {pr.MS_MAX:g})")
    p.add_argument("--ts-factor", type=float, default=pr.TS_FACTOR, metavar="F",
                   help=f"constraint: the linear loop also stable at F x Ts (default {pr.TS_FACTOR:g})")
    p.add_argument("--active-set", type=int, default=2, metavar="K",
                   help="every 2 generations check the incumbent at the final check's 40 points and add the K worst "
                        "to the search's (default 2; 0: the --points only)")
    p.add_argument("--points", type=int, default=4, metavar="N",
                   help="operating points over one period of the reference for the margins in the search (default "
                        "4; the final check uses 40: more points cost linearly, and catch more of the reference)")
    p.add_argument("--friction-feedforward", choices=FRICTION_CHOICES, default="auto",
                   help="the controller's friction feed-forward, a design choice of its built nominal model (CT and "
                        "FNN-SMC on an arm with friction): rule (the default rule's: the whole friction on the desired "
                        "velocity, outside the loop), measured (the paper's F_R(qdot) with the parts the rule "
                        "drops), viscous (that viscous part, no Coulomb part: it acts one sample late at velocity "
                        "reversals), none, reference (the rule's, named); auto (default): "
                        "the rule's. A file tuned without the rule's feed-forward records it in [for]: simulate, check, "
                        "linearize, codegen and sweep build that controller")
    p.add_argument("--compensation", choices=COMPENSATION_CHOICES, default="paper",
                   help="the FNN-SMC / SMC law's model compensation, a built choice: paper (default: eq. 17 as "
                        "printed, its nominal term -M_R Lambda qdot - C_R Lambda q), full (M_R (qdd_d + Lambda e') + "
                        "C_R (qd_d + Lambda e) + G_R + F_R, with the rule's gains for it), auto: both as separate "
                        "searches. With --friction-feedforward auto too, every pair is a search, --budget split "
                        "equally. A file tuned with full records for.compensation: the other commands build it")
    p.add_argument("--chain-ks", action="store_true",
                   help="FNN-SMC: also require Ks >= d_e + xi_0 (the chain's (27); d_e from the scenarios' "
                        "disturbances, xi_0 = 0.1 N m)")
    p.add_argument("--relax-margins", action="store_true",
                   help="a start that fails only the margin bounds is first searched under its own margins (half "
                        "of its time), then under --disk-min/--ms-max from that phase's best (instead of restoring "
                        "feasibility first)")
    p.add_argument("--bound", action=common.Append, default=None, metavar="GROUP=LO:HI",
                   help="absolute bounds of every entry of a tuned group, e.g. Kp=10:500 (repeatable)")
    p.add_argument("--span", type=float, default=SPAN, metavar="FACTOR",
                   help=f"every tuned gain within a factor 1/FACTOR..FACTOR of the start (default {SPAN:g})")
    p.add_argument("--variables", choices=STRUCTURES, default="joint",
                   help="joint (default): one log scale per gain of each joint and per scalar gain; bandwidth: "
                        "one scale per joint (the rule's ratios kept) and one per gain group")
    p.add_argument("--method", choices=METHODS, default="es",
                   help="es (default): CMA-ES; ipopt: Ipopt on the smooth surrogate (tanh relay, no saturation), its "
                        "result re-evaluated on the real step; both: CMA-ES, then Ipopt from its best (a quarter "
                        "of the search; its proposals have failed a margin on the real step in every case measured)")
    p.add_argument("--starts", type=int, default=1, metavar="K",
                   help="searches from K points: the start and K-1 random points in half the box (default 1)")
    p.add_argument("--budget", type=float, default=60.0, metavar="SECONDS",
                   help="wall time of the whole tune [s], > 0 (default 60): the build, the search and the final "
                        "checks (their time estimated and kept free); Ctrl-C stops it early and keeps the best "
                        "feasible point")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts and of CMA-ES (default 0)")
    p.add_argument("--workers", type=int, default=1, help="processes for the simulations (default 1)")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local (default): this process, or a process pool of --workers; dask: a dask.distributed "
                        "client of --scheduler, else a LocalCluster of --workers processes")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="a running dask scheduler (with --executor dask)")
    p.add_argument("--out", required=True, metavar="FILE", help="the parameter file to write (TOML)")


def _scenarios(args, robot) -> tuple:
    names = args.scenario if args.scenario is not None else ["nominal" if robot is None else "sine"]
    if not names or any(not str(s).strip() for s in names):
        raise ConfigError("--scenario: expected at least one scenario name or TOML file, got an empty set")
    return tuple(dict.fromkeys(names))


def records(result) -> dict:
    """The ``[tune]`` and ``[verification]`` tables of a result (:func:`fnnsmc_cg.params_file.params_text`).

    Parameters
    ----------
    result : fnnsmc_cg.tune.TuneResult
        Verified (:func:`fnnsmc_cg.tune.verify`).

    Returns
    -------
    dict
        ``{"tune": {...}, "verification": {...}}``.
    """
    from fnnsmc_cg.params_file import model_hash, params_sha256
    spec, b, s0 = result.spec, result.best, result.start
    tune = {"objective": spec.objective, "objective_value": b.objective, "start_objective": s0.objective,
            "error": b.error, "start_error": s0.error, "chatter": b.chatter, "start_chatter": s0.chatter,
            "chatter_weight": spec.chatter_weight, "rms_joint": [float(x) for x in b.rms_joint],
            "start_rms_joint": [float(x) for x in s0.rms_joint],
            "scenarios": list(spec.scenarios), "payload": list(spec.payload) if spec.payload else "scenario's own",
            "duration": spec.duration, "method": result.method, "search_s": round(result.search_seconds, 3),
            "build_s": round(result.build_seconds, 3), "evaluations": result.evaluations,
            "interrupted": result.interrupted, "feasible": result.feasible,
            "friction_feedforward": spec.friction_feedforward, "compensation": spec.compensation,
            "constraints": {k: float(v) for k, v in b.g.items()},
            "bounds": {"disk_min": spec.disk_min, "Ms_max": spec.ms_max, "ts_factor": spec.ts_factor,
                       "peak_torque": "|tau_j| >= 0.999 tau_max_j in at most 1 % of the samples", "chain_Ks": spec.chain_ks,
                       "relax_margins": bool(spec.relax_margins),
                       "max_chatter": spec.max_chatter if spec.max_chatter is not None else "none",
                       "chatter_per_joint": bool(spec.chatter_per_joint)},
            "linear": {k: float(v) for k, v in b.linear.items() if k != "binding"},
            "binding": dict(b.linear.get("binding") or {}),
            "operating_points": [float(t) for t in result.active_times],
            **result.variables.to_dict(), "z": [float(x) for x in b.z],
            "starts": [r.to_dict() for r in result.starts]}
    checks = [{"name": r.name, "holds": bool(r.holds), "method": r.method, "detail": str(r.detail)[:400]}
              for r in result.verification]
    sims = [{"scenario": nm, "duration": d["duration"], **row} for nm, d in result.simulation.items() for row in d["runs"]]
    ver = {"verdict": "verified" if result.verified else "NOT verified: " + ", ".join(
               r.name for r in result.verification if not r.holds),
           "params_sha256": params_sha256(b.params), "model_sha256": model_hash(result.model),
           "seconds": round(result.verify_seconds, 3), "checks": checks, "simulation": sims}
    return {"tune": tune, "verification": ver}


def run(args) -> int:
    """Run ``fnnsmc-cg tune --out FILE``: search, verify, write (see the module docstring for the exit codes).

    Parameters
    ----------
    args : argparse.Namespace
        The options of :func:`add_arguments`.

    Returns
    -------
    int
        0, :data:`~fnnsmc_cg.loop_checks.EXIT_UNVERIFIED`, :data:`EXIT_INFEASIBLE` or 130.

    Raises
    ------
    ConfigError
        Bad input (a budget <= 0, no scenario, a params file for another arm or controller, bounds
        that leave no candidate, bad ranges): before any work.
    ModelError
        A robot that cannot be built.
    """
    from fnnsmc_cg.loop_checks import EXIT_UNVERIFIED
    from fnnsmc_cg.params_file import design_model
    from fnnsmc_cg.presets import TS
    from fnnsmc_cg.sim.sweep import parse_range
    from fnnsmc_cg.tune import TuneSpec, parse_bound, tune, verify
    from fnnsmc_cg.tune.driver import disturbance_bound
    from fnnsmc_cg.tune.problem import build_controller, scenario_for

    import dataclasses
    import time
    t_started = time.perf_counter()
    if not (math.isfinite(args.budget) and args.budget > 0):
        raise ConfigError(f"--budget: expected a number of seconds > 0, got {args.budget!r}")
    if args.starts is None or args.starts < 1:
        raise ConfigError(f"--starts: expected an integer >= 1, got {args.starts}")
    if args.points is None or not 1 <= args.points <= 200:
        raise ConfigError(f"--points: expected an integer in [1, 200], got {args.points}")
    if args.active_set is None or args.active_set < 0:
        raise ConfigError(f"--active-set: expected an integer >= 0, got {args.active_set}")
    if args.workers is None or args.workers < 1:
        raise ConfigError(f"--workers: expected an integer >= 1, got {args.workers}")
    CONTROLLERS.get(args.controller)
    robot = common.robot_option(args)
    Ts = common.Ts_option(args)
    scen = _scenarios(args, robot)
    payload = None if args.payload is None else parse_range("--payload", args.payload, 0.0)
    bounds = tuple(parse_bound(b) for b in (args.bound or ()))
    spec = TuneSpec(args.controller, robot, scen, payload=payload, Ts=Ts, duration=args.duration,
                    objective=args.objective, chatter_weight=args.chatter_weight, max_chatter=args.max_chatter,
                    chatter_per_joint=args.chatter_per_joint, disk_min=args.disk_min, ms_max=args.ms_max, ts_factor=args.ts_factor, chain_ks=args.chain_ks,
                    relax_margins=args.relax_margins,
                    points=args.points)
    choices = build_choices(args.compensation, args.friction_feedforward, spec)
    spec = dataclasses.replace(spec, compensation=choices[0][0], friction_feedforward=choices[0][1])
    ctrl = build_controller(spec)
    if ctrl.kind not in ("fnnsmc",) and args.chain_ks:
        raise ConfigError(f"--chain-ks: only the FNN-SMC has the chain's Ks condition, got {args.controller!r}")
    for s in scen:
        scenario_for(spec, s)                        # a bad scenario: one line now
    sc0 = scenario_for(spec, scen[0])
    n_sub = common.n_sub_option(args, sc0.plant(), TS if Ts is None else Ts, command="tune")
    spec = dataclasses.replace(spec, n_sub=n_sub, d_e=disturbance_bound(spec))
    start = start_params(args, spec, choices, ctrl, robot, Ts)
    results = []
    for i, (comp, choice) in enumerate(choices):
        now = time.perf_counter()
        origin = t_started if i == 0 else now
        share = (t_started + args.budget - now) / (len(choices) - i) + (now - origin)
        sp = dataclasses.replace(spec, compensation=comp, friction_feedforward=choice)
        if len(choices) > 1:
            print(f"{_build_label(sp)}: a search of {share:.0f} s")
        r = tune(sp, start_params=start, budget=max(share, 1e-3), starts=args.starts, method=args.method,
                 seed=args.seed, executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                 span=args.span, bounds=bounds, structure=args.variables, active_add=args.active_set, started=origin)
        results.append(r)
        _print_starts(r)
        if r.interrupted:
            break
    result = min(results, key=lambda r: (not r.feasible, r.best.objective, max(r.best.g.values(), default=0.0)))
    ctrl = result.controller
    if len(results) > 1:
        print("| compensation | friction feed-forward | feasible | objective | worst joint RMS [rad] | worst constraint |")
        print("|---|---|---|---|---|---|")
        for r in results:
            worst = r.failed_constraints()
            print(f"| {r.spec.compensation} | {r.spec.friction_feedforward} | {'yes' if r.feasible else 'no'} | "
                  f"{r.best.objective:.5g} | {np.max(r.best.rms_joint):.4g} | "
                  f"{(worst[0][0] + f' {worst[0][1]:+.3g}') if worst else '-'} |")
        print(f"kept {_build_label(result.spec)}")
    if not result.feasible:
        failed = ", ".join(f"{k} ({v:+.3g})" for k, v in result.failed_constraints())
        why = _why(result)
        print(f"tune: infeasible: no candidate of {result.evaluations} met every constraint; the best one fails "
              f"{failed}{'; ' + why if why else ''}; nothing written to {args.out}", file=sys.stderr)
        return 130 if result.interrupted else EXIT_INFEASIBLE
    verify(result, quick=result.interrupted)
    path = _write(args.out, ctrl, args.controller, design_model(robot), result, results)
    s0, b = result.start, result.best
    print(f"tune: {args.controller} on {result.model.name}: objective {s0.objective:.5g} -> "
          f"{b.objective:.5g} (error {s0.error:.4g} -> {b.error:.4g}, worst joint RMS "
          f"{np.max(s0.rms_joint):.4g} -> {np.max(b.rms_joint):.4g} rad over {spec.duration:g} s); "
          f"{result.evaluations} evaluations in {result.search_seconds:.1f} s (+{result.build_seconds:.1f} s build, "
          f"{result.verify_seconds:.1f} s checks)")
    bad = [r for r in result.verification if not r.holds]
    print(f"verification: {'every check holds' if not bad else 'does NOT hold: ' + ', '.join(r.name for r in bad)}")
    if result.interrupted:
        print(f"interrupted (Ctrl-C): wrote the best feasible point found so far to {path}")
        return 130
    print(f"wrote {path}")
    return EXIT_UNVERIFIED if bad else 0


def friction_choices(option: str, spec) -> tuple:
    """The built friction feed-forwards that ``--friction-feedforward option`` searches.

    Parameters
    ----------
    option : str
        One of :data:`FRICTION_CHOICES`.
    spec : fnnsmc_cg.tune.TuneSpec
        The controller and robot.

    Returns
    -------
    tuple of str
        ``(option,)`` for a built choice; :data:`AUTO_FRICTION` (the rule's) for ``auto``.

    Raises
    ------
    ConfigError
        A value not in :data:`FRICTION_CHOICES`, or a built choice other than ``rule`` where there is
        no such choice (:func:`fnnsmc_cg.tune.problem.check_friction_choice`).
    """
    import dataclasses
    from fnnsmc_cg.tune.problem import check_friction_choice
    if option not in FRICTION_CHOICES:
        raise ConfigError(f"--friction-feedforward: expected one of {', '.join(FRICTION_CHOICES)}, got {option!r}")
    if option == "auto":
        return AUTO_FRICTION              # the rule's: valid for every controller and arm
    check_friction_choice(dataclasses.replace(spec, friction_feedforward=option))
    return (option,)


def start_params(args, spec, choices, ctrl, robot, Ts):
    """The start of every search: ``--params FILE``'s values (read against the searched build the
    file names, :func:`fnnsmc_cg.params_file.build_options`, else against the first one), or the rule's.

    Parameters
    ----------
    args : argparse.Namespace
        ``params`` (a path or None) and ``controller``.
    spec : fnnsmc_cg.tune.TuneSpec
        The tune (its first search's build).
    choices : tuple of (str, str)
        The searched ``(compensation, friction feed-forward)`` pairs (:func:`build_choices`).
    ctrl : Controller
        The controller of ``choices[0]``, already built.
    robot : str, RobotSpec or None
        ``--robot`` (:func:`fnnsmc_cg.cli.robot_option`; None: the paper arm).
    Ts : float or None
        ``--Ts`` (:func:`fnnsmc_cg.cli.Ts_option`).

    Returns
    -------
    numpy.ndarray or None
        The start vector (None: the rule's defaults at the controller's Ts).

    Raises
    ------
    ConfigError
        The file is for none of the searched builds, another arm or controller: one line naming ``--params``.
    """
    import dataclasses
    from fnnsmc_cg.params_file import build_options
    from fnnsmc_cg.tune.problem import build_controller
    if getattr(args, "params", None) is not None:
        opts = build_options(args.params, args.controller, robot)     # tune's own --compensation may be auto
        want = (opts.get("compensation", "paper"), opts.get("friction_ff", "rule"))
        if want in choices and want != choices[0]:       # e.g. --compensation auto and a file tuned with full
            ctrl = build_controller(dataclasses.replace(spec, compensation=want[0], friction_feedforward=want[1]))
    return common.file_params(args, ctrl, args.controller, robot, Ts)


def compensation_choices(option: str, spec) -> tuple:
    """The built compensations that ``--compensation option`` searches.

    Parameters
    ----------
    option : str
        One of :data:`COMPENSATION_CHOICES`.
    spec : fnnsmc_cg.tune.TuneSpec
        The controller.

    Returns
    -------
    tuple of str
        ``(option,)`` for a built choice; for ``auto`` :data:`AUTO_COMPENSATION` for a controller with
        a model compensation (the FNN-SMC, the SMC), else ``("paper",)``.

    Raises
    ------
    ConfigError
        A value not in :data:`COMPENSATION_CHOICES`, or ``full`` for a controller without the choice
        (:func:`fnnsmc_cg.tune.problem.check_compensation_choice`).
    """
    import dataclasses
    from fnnsmc_cg.tune.problem import COMPENSATION_KINDS, check_compensation_choice
    if option not in COMPENSATION_CHOICES:
        raise ConfigError(f"--compensation: expected one of {', '.join(COMPENSATION_CHOICES)}, got {option!r}")
    if option != "auto":
        check_compensation_choice(dataclasses.replace(spec, compensation=option))
        return (option,)
    return AUTO_COMPENSATION if CONTROLLERS.get(spec.controller).kind in COMPENSATION_KINDS else ("paper",)


def build_choices(compensation: str, friction: str, spec) -> tuple:
    """The built controllers a tune searches, one search each: every pair of
    :func:`compensation_choices` and :func:`friction_choices` (compensation first).

    ``run`` gives each pair an equal share of what is left of ``--budget`` when its search starts,
    so ``--compensation auto`` (two searches) costs no more wall time, each search getting half.

    Parameters
    ----------
    compensation : str
        ``--compensation`` (:data:`COMPENSATION_CHOICES`).
    friction : str
        ``--friction-feedforward`` (:data:`FRICTION_CHOICES`).
    spec : fnnsmc_cg.tune.TuneSpec
        The controller and robot.

    Returns
    -------
    tuple of (str, str)
        ``(compensation, friction feed-forward)`` pairs, in search order.

    Raises
    ------
    ConfigError
        As :func:`compensation_choices` and :func:`friction_choices`.
    """
    return tuple((c, f) for c in compensation_choices(compensation, spec) for f in friction_choices(friction, spec))


def _build_label(spec) -> str:
    """``"compensation full, friction feed-forward viscous"``: a search's built choices, for the printout.

    Parameters
    ----------
    spec : fnnsmc_cg.tune.TuneSpec
        The search's spec.

    Returns
    -------
    str
        The label.
    """
    return f"compensation {spec.compensation}, friction feed-forward {spec.friction_feedforward}"


def _write(out, ctrl, name: str, model, result, results):
    """Write the tuned file; a controller built otherwise than the default says so in ``[for]``
    (``for.friction_feedforward``, ``for.compensation``: :func:`fnnsmc_cg.params_file.params_text`).

    The other commands read those keys and build the same controller; a controller built otherwise
    refuses the file, so tuned gains never run on another loop.

    Parameters
    ----------
    out : path-like
        ``--out``.
    ctrl : Controller
        The controller tuned (its nominal model's feed-forward is ``result.spec.friction_feedforward``).
    name : str
        Its registry name.
    model : RobotModel
        The design model (:func:`fnnsmc_cg.params_file.design_model`).
    result : fnnsmc_cg.tune.TuneResult
        The verified result kept.
    results : list of fnnsmc_cg.tune.TuneResult
        Every search (one per compensation and friction feed-forward tried), for the record.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    from pathlib import Path

    from symbolic.outputs import atomic_open
    from fnnsmc_cg.params_file import params_text
    rec = records(result)
    rec["tune"]["friction_feedforward_tried"] = [
        {"choice": r.spec.friction_feedforward, "compensation": r.spec.compensation, "feasible": bool(r.feasible),
         "objective": float(r.best.objective), "worst_rms_joint": float(np.max(r.best.rms_joint))} for r in results]
    text = params_text(ctrl, name, model, result.best.params, records=rec)    # [for] has its build choices
    path = Path(out)
    with atomic_open(path, "w", what="--out", encoding="utf-8") as fh:
        fh.write(text)
    return path


def _why(result) -> str:
    """The diagnosis sentence of an infeasible result whose margins fail (:mod:`fnnsmc_cg.tune.diagnose`).

    Parameters
    ----------
    result : fnnsmc_cg.tune.TuneResult
        Infeasible.

    Returns
    -------
    str
        The sentence, or "" when no margin constraint fails or the loop cannot be diagnosed (unstable).
    """
    from fnnsmc_cg.linearize.models import reference_period
    from fnnsmc_cg.loop_checks import FULL_POINTS
    from fnnsmc_cg.tune import constraints as cons
    from fnnsmc_cg.tune.diagnose import diagnose
    if not any(k == "Ms" or k.startswith("disk_margin") for k, _ in result.failed_constraints()):
        return ""
    spec = result.spec
    setup = cons.linear_setup(spec, result.controller)
    T = np.arange(FULL_POINTS) * (reference_period(setup.scenario) / FULL_POINTS)
    try:
        d = diagnose(setup, spec, result.best.params, T)
    except ConfigError:
        return ""
    return d.sentence(spec.ms_max, spec.disk_min)


def _print_starts(result) -> None:
    print("| start | method | iterations | evaluations | seconds | objective | error | feasible | worst constraint |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in result.starts:
        d = r.to_dict()
        if "objective" not in d:
            continue
        print(f"| {d['start']} | {d['method']} | {d['iterations']} | {d['evaluations']} | {d['seconds']:.1f} | "
              f"{d['objective']:.5g} | {d['error']:.4g} | {'yes' if d['feasible'] else 'no'} | "
              f"{d['worst_constraint']} {d['worst_value']:+.3g} |" + (f" {d['note']}" if d.get("note") else ""))
