"""``fnnsmc-cg sweep``: its options and its handler; the sweep itself is :mod:`fnnsmc_cg.sim.sweep`."""
from __future__ import annotations

import math
import os

from symbolic.errors import ConfigError

from fnnsmc_cg import cli as common
from fnnsmc_cg.cli import robot_help
from fnnsmc_cg.robot_formats import joints_line
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.cli.simulate import add_effect_arguments, apply_overrides, effect_overrides
from fnnsmc_cg.presets import CONTROLLERS
from fnnsmc_cg.sim import sweep

__all__ = ["add_arguments", "run"]

#: What ``fnnsmc-cg sweep --help`` says the command does (its description).
DESCRIPTION = """\
Monte Carlo robustness sweep: each run draws a payload, friction and disturbance scales and
an initial offset from its own seeded generator; every controller runs on the same draws on one
compiled batch loop. --param NAME=SPEC adds a dimension: any run-time parameter (nothing rebuilt)
or an effect key (one compiled loop per level), drawn per run or crossed as a grid. Writes sweep.csv
(streamed, one row per run), summary.json (every setting, every randomised input, the quantiles and
the paired statistics) and sweep.png; prints the quantile table and the paired table (every
controller against the reference, per cell and payload band: median difference, bootstrap 95 %
interval, fraction of runs below)."""
#: Examples of ``fnnsmc-cg sweep`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg sweep --controller fnnsmc --robot ur5 --runs 100 --friction-scale 0.5:1.5 --q0-spread 0.05
fnnsmc-cg sweep --controller fnnsmc --controller fnnsmc_no_integral --controller pid --runs 40 --payload 0:4 --param Theta_w=10:1e4:log:4
fnnsmc-cg sweep --controller fnnsmc --runs 100000 --payload 0:5 --executor dask --scheduler tcp://HEAD:8786"""


#: The paired table is printed up to this many rows (a large grid's is only in ``summary.json``).
PRINTED_PAIRED_ROWS = 400


def add_arguments(s) -> None:
    """Declare the options of ``fnnsmc-cg sweep`` on the argparse parser ``s``.

    Parameters
    ----------
    s : argparse.ArgumentParser
        The sub-command's parser.
    """
    s.add_argument("--controller", action=common.Append, required=True, metavar="NAME",
                   help=f"{CONTROLLERS.help()}; repeat to compare controllers on the same draws")
    s.add_argument("--robot", default=None, metavar="ROBOT", help=f"{robot_help()} (default: the scenario's arm)")
    common.add_robot_options(s)
    s.add_argument("--scenario", default=None, help="scenario name or TOML file (default nominal; sine with --robot)")
    s.add_argument("--runs", type=int, required=True, help="runs per controller")
    s.add_argument("--payload", default=None, metavar="LO:HI",
                   help="payload range [kg] (paper arm: added to each link; another arm: at the flange)")
    s.add_argument("--friction-scale", default="1", metavar="LO:HI", help="friction scale range (default 1)")
    s.add_argument("--disturbance-scale", default="1", metavar="LO:HI", help="disturbance scale range (default 1)")
    s.add_argument("--q0-spread", type=float, default=0.0, metavar="RAD",
                   help="initial position offset, uniform in [-RAD, RAD] per joint (default 0)")
    s.add_argument("--seed", type=int, default=0,
                   help="seed of the draws: run i draws from numpy.random.default_rng([seed, i]), so a seed "
                        "gives the same CSV for any worker count or executor (default 0)")
    s.add_argument("--duration", type=float, default=None, help="seconds per run (default: the scenario's)")
    common.add_Ts_option(s)
    common.add_params_option(s)
    s.add_argument("--plant", choices=sweep.PLANTS, default="toolkit",
                   help="the simulated arm: the toolkit's compiled closed loop, or the same arm in MuJoCo run by "
                        "run (slower; optional extra: pip install 'mujoco>=3.3')")
    common.add_n_sub_option(s)
    s.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes (default: the CPU count)")
    s.add_argument("--executor", choices=sweep.EXECUTORS, default="local",
                   help="local (default): one thread for --workers 1, else a process pool of --workers; "
                        "dask: a dask.distributed client of --scheduler, else a LocalCluster of --workers "
                        "processes (pip install 'dask[distributed]>=2024.1')")
    s.add_argument("--scheduler", default=None, metavar="ADDRESS", help="a running dask scheduler (with --executor dask)")
    s.add_argument("--out", default="sweep_out", metavar="DIR", help="output directory (default sweep_out)")
    s.add_argument("--no-plot", action="store_true", help="do not write sweep.png")
    add_effect_arguments(s)
    g = s.add_argument_group("dimensions and paired statistics")
    g.add_argument("--param", action=common.Append, default=None, metavar="NAME=SPEC",
                   help="a sweep dimension (repeatable): NAME a run-time parameter of the controllers (Theta_w; Kp for "
                        "every joint or Kp[1] for one; NAME@CONTROLLER for one controller only, e.g. Kp@fnnsmc, as the PID's Kp is "
                        "another gain) or an effect key (" + ", ".join(sweep.EFFECT_DIMS) + "); SPEC "
                        "LO:HI (uniform per run), LO:HI:log (log-uniform), LO:HI:K or LO:HI:log:K (a grid of K "
                        "levels), or V1,V2,... (a grid of these levels; an effect must be a grid: one compiled loop "
                        "per level). Grids are crossed: --runs draws in every cell, the same draws in each")
    g.add_argument("--reference", default=None, metavar="NAME",
                   help="the controller the paired statistics compare the others with (default: the first --controller)")
    g.add_argument("--bands", default=None, metavar="E0,E1,...",
                   help="payload band edges [kg] of the paired statistics (default: four equal bands of --payload)")
    g.add_argument("--bootstrap", type=int, default=sweep.BOOTSTRAP, metavar="N",
                   help=f"bootstrap resamples of the paired intervals (default {sweep.BOOTSTRAP})")
    s.add_argument("--noise-scale", default="1", metavar="LO:HI",
                   help="with --noise (or the scenario's [sensing] noise): range of a factor of the noise per run "
                        "(default 1); every run has its own noise numbers")


def _gate(args, params=(), build=()) -> None:
    """The quick closed-loop checks of each controller with its default gains on the nominal arm
    (:func:`fnnsmc_cg.loop_checks.gate`, cached): one stderr line when one fails, no change of the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The command's options (``controller``, ``robot``, ``scenario``).
    params : tuple of (str, tuple of float)
        ``--params``: that controller's values.
    build : tuple of (str, tuple of (str, str))
        ``--params``: that controller's builder options (:attr:`fnnsmc_cg.sim.sweep.SweepSpec.build`).
    """
    from fnnsmc_cg.loop_checks import gate
    from fnnsmc_cg.presets import controller_for
    from fnnsmc_cg.scenarios import get_scenario
    from fnnsmc_cg.sim.simulate import DEFAULT_N_SUB

    sc = get_scenario(args.scenario or ("nominal" if args.robot is None else "sine"), robot=args.robot)
    for name in dict.fromkeys(args.controller):
        gate(controller_for(name, args.robot if args.robot is not None else sc.robot, **dict(dict(build).get(name, ()))),
             sc, "sweep", params=dict(params).get(name), n_sub=DEFAULT_N_SUB)   # --params: that controller's values


def _file_params(args, robot, sc) -> tuple:
    """``--params FILE``: the values and the build of the one of ``--controller`` the file is for
    (built as its ``[for]`` build keys say, :func:`fnnsmc_cg.cli.build_options`, and checked against
    that controller on the arm; ``--Ts`` then overrides its Ts).

    Parameters
    ----------
    args : argparse.Namespace
        The command's options.
    robot : str or None
        ``--robot``.
    sc : Scenario
        The sweep's scenario.

    Returns
    -------
    (tuple, tuple)
        ``((controller, values),)`` and ``((controller, ((keyword, value), ...)),)`` for
        :class:`fnnsmc_cg.sim.sweep.SweepSpec`'s ``params`` and ``build`` (the second ``()`` for a file
        of the default build), or ``((), ())`` without ``--params``.

    Raises
    ------
    ConfigError
        A file for none of the sweep's controllers, or one :func:`fnnsmc_cg.cli.file_params` refuses: one line.
    """
    if getattr(args, "params", None) is None:
        return (), ()
    from fnnsmc_cg.params_file import file_controller
    from fnnsmc_cg.presets import controller_for
    name = file_controller(args.params)
    if name not in args.controller:
        raise ConfigError(f"--params {args.params}: the file is for the controller {name!r}, not one of the sweep's "
                          f"--controller ({', '.join(dict.fromkeys(args.controller))})")
    arm = robot if robot is not None else sc.robot
    options = common.build_options(args, name, robot)
    p = common.file_params(args, controller_for(name, arm, **options), name, arm, None)
    return ((name, tuple(float(v) for v in p)),), (((name, tuple(options.items())),) if options else ())


def run(args) -> int:
    """``fnnsmc-cg sweep``: Monte Carlo over plant variations (:func:`fnnsmc_cg.sim.sweep.run_sweep`);
    prints the quantile table and writes ``sweep.csv``, ``summary.json`` and ``sweep.png`` to ``--out``.
    Before the runs, the quick closed-loop checks of each controller's default gains on the nominal
    arm (:func:`fnnsmc_cg.loop_checks.gate`, cached) print one stderr line when one fails.

    Parameters
    ----------
    args : argparse.Namespace
        ``controller`` (list), ``robot``, ``scenario``, ``runs``, ``payload``, ``friction_scale``,
        ``disturbance_scale`` (``LO:HI`` strings), ``q0_spread``, ``seed``, ``duration``, ``workers``,
        ``executor``, ``scheduler``, ``out``, ``no_plot``, ``plant`` (``toolkit`` or ``mujoco``), ``root``/``tip`` (a URDF's chain), ``param``
        (``NAME=SPEC`` dimensions), ``reference``, ``bands``, ``bootstrap``, ``Ts`` (the
        controllers' run-time parameter), ``n_sub`` (``auto``: chosen for the scenario's nominal plant
        and printed; the payload and friction draws move the plant's modes little against the 20 %
        margin).

    Returns
    -------
    int
        0 on success.

    Raises
    ------
    ConfigError
        Bad ranges (``LO > HI``, negative payload or friction scale), ``runs < 1``, unknown
        executor, ``workers < 1``, an unreachable scheduler (the CLI: one line, exit 2).
    """
    if args.runs is None or args.runs < 1:
        raise ConfigError(f"--runs: expected an integer >= 1, got {args.runs}")
    overrides = effect_overrides(args)
    robot = common.robot_option(args)
    Ts = common.Ts_option(args)
    noise_scale = sweep.parse_range("--noise-scale", getattr(args, "noise_scale", "1"), 0.0)
    sc = apply_overrides(get_scenario(args.scenario or ("nominal" if robot is None else "sine"), robot=robot),
                         overrides)   # checked (and the options named) before any work
    dims = tuple(sweep.parse_dimension(t) for t in (getattr(args, "param", None) or ()))
    bands = None
    if getattr(args, "bands", None) is not None:
        try:
            bands = tuple(float(v) for v in args.bands.split(","))
        except ValueError:
            raise ConfigError(f"--bands: expected payload edges E0,E1,... [kg], got {args.bands!r}") from None
    noise_dim = any(d.name == "sensing.noise" and any(v > 0 for v in d.levels) for d in dims)
    if noise_scale != (1.0, 1.0) and not noise_dim and \
            not (sc.sensing is not None and sc.sensing.noise and any(sc.sensing.noise)):
        raise ConfigError("--noise-scale: the sweep has no measurement noise to scale; give --noise (or a "
                          "scenario with [sensing] noise)")
    effects = tuple((t, k, tuple(v) if isinstance(v, list) else v) for t, keys in overrides.items()
                    for k, v in keys.items())
    if effects and getattr(args, "plant", "toolkit") == "mujoco":
        raise ConfigError("--plant mujoco: the MuJoCo plant runs without the sensing, actuation, model-error and "
                          "hard-stop effects; drop them or use --plant toolkit")
    params, build = _file_params(args, robot, sc)
    spec = sweep.SweepSpec(controllers=tuple(args.controller), robot=robot, scenario=args.scenario, Ts=Ts, n_sub=None,
                           params=params, build=build,
                           runs=args.runs,
                           payload=None if args.payload is None else sweep.parse_range("--payload", args.payload, 0.0),
                           friction_scale=sweep.parse_range("--friction-scale", args.friction_scale, 0.0),
                           disturbance_scale=sweep.parse_range("--disturbance-scale", args.disturbance_scale),
                           q0_spread=args.q0_spread, seed=args.seed, duration=args.duration, effects=effects,
                           noise_scale=noise_scale, plant=getattr(args, "plant", "toolkit"), dims=dims,
                           reference=getattr(args, "reference", None), bands=bands,
                           bootstrap=getattr(args, "bootstrap", sweep.BOOTSTRAP))
    if dims:
        sweep.check_dimensions(spec)      # names and ranges, before the gate and any compilation
    plant = sc.plant()
    print(joints_line(plant))
    from dataclasses import replace

    from fnnsmc_cg.presets import TS
    n_sub = common.n_sub_option(args, plant, TS if Ts is None else Ts, command="sweep")  # the nominal plant's
    spec = replace(spec, n_sub=n_sub)
    if args.q0_spread < 0 or not math.isfinite(args.q0_spread):
        raise ConfigError(f"--q0-spread: expected a finite number >= 0 [rad], got {args.q0_spread}")
    _gate(args, params, build)
    res = sweep.run_sweep(spec, executor=args.executor, workers=args.workers, scheduler=args.scheduler, out=args.out,
                          plot=not args.no_plot)
    print(f"sweep: {spec.runs} runs{f' x {spec.n_cells} grid cells' if spec.grid_dims else ''} x {', '.join(spec.controllers)} in {spec.scenario_name}"
          f"{' on ' + str(spec.robot) if spec.robot else ''}"
          f"{' (MuJoCo plant)' if spec.plant == 'mujoco' else ''}, seed {spec.seed}, {res.executor}: {res.elapsed:.2f} s wall "
          f"({res.build_time:.2f} s building)")
    for item in res.random_inputs:
        if item["random"]:
            print(f"random input: {item['name']}: {item['sampling']} ({item['generator']})")
    for d in spec.grid_dims:
        print(f"grid: {d.describe()} ({spec.n_cells} cells x {spec.runs} runs)")
    print(sweep.quantile_table(res))
    if len(spec.controllers) > 1 or spec.grid_dims:
        if len(res.paired) <= PRINTED_PAIRED_ROWS:
            print(sweep.paired_table(res))
        else:
            print(f"paired statistics: {len(res.paired)} rows (more than {PRINTED_PAIRED_ROWS}: not printed), in "
                  f"summary.json under 'paired' (fnnsmc_cg.sim.sweep.paired_table formats them)")
    print("wrote " + ", ".join(str(p) for p in (res.csv_path, res.json_path, res.plot_path) if p is not None))
    return 0
