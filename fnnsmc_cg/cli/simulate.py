"""``fnnsmc-cg simulate``: its options, its handler and its progress line; the simulation itself is
:mod:`fnnsmc_cg.sim.simulate`.

Exit codes: 0 the run finished inside the joint limits; 2 bad input (one line on stderr, before any
work); 3 (:data:`~fnnsmc_cg.sim.simulate.EXIT_DIVERGED`) the run diverged; 5
(:data:`~fnnsmc_cg.sim.simulate.EXIT_LIMITS`) the run finished but a joint left its position or
speed limits (the robot description's, or the scenario's ``[limits]``): the summary prints one line
per violation (joint by name, limit, first time and value, farthest value) and the JSON holds them
under ``"limit_violations"``.  Divergence takes precedence over the limits.

Sensing and actuation options (per joint: one number for every joint, or a comma-separated list)
override the keys of the scenario's ``[sensing]`` / ``[actuation]`` / ``[model_error]`` /
``[limits]`` tables (:mod:`fnnsmc_cg.sim.effects`): ``--encoder`` (counts per revolution, metres
for a prismatic joint), ``--noise`` [rad or m], ``--noise-seed``, ``--delay`` [samples],
``--velocity`` (exact, difference, filter, observer) with ``--velocity-time-constant`` [s] or
``--velocity-bandwidth`` [rad/s], ``--actuator-lag`` [s], ``--actuator-delay`` [samples],
``--torque-step`` [N m], ``--model-error INERTIAL[:FRICTION]`` with ``--model-error-seed``,
``--hard-stop``.
"""
from __future__ import annotations

import re
import sys
import time

from symbolic.bounds import check_whole_samples
from symbolic.errors import ConfigError, check_duration
from symbolic.jsonable import write_json

from fnnsmc_cg import cli as common
from fnnsmc_cg import loop_checks
from fnnsmc_cg.cli import robot_help
from fnnsmc_cg.robot_formats import joint_labels, joints_line
from fnnsmc_cg.presets import CONTROLLERS, controller_for
from fnnsmc_cg.scenarios import SCENARIOS, Scenario, get_scenario
from fnnsmc_cg.sim import simulate as simulation
from fnnsmc_cg.sim.metrics import compute_metrics

__all__ = ["add_arguments", "add_effect_arguments", "effect_overrides", "apply_overrides", "limit_lines", "run",
           "ProgressLine"]

#: What ``fnnsmc-cg simulate --help`` says the command does (its description).
DESCRIPTION = """\
Simulate one controller in one scenario: the controller sampled at Ts with a zero-order
hold, the plant integrated by RK4. Prints the metrics per joint (RMS error, maxima, settling time,
torque, chattering); writes the run as JSON, CSV or a PNG on request. A run that diverges stops at
the first sample beyond the bounds and exits 3, with its outputs written up to there."""
#: Examples of ``fnnsmc-cg simulate`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg simulate --controller fnnsmc --scenario disturbance --json run.json
fnnsmc-cg simulate --robot ur5 --controller ct --duration 5 --plot ur5_ct.png
fnnsmc-cg simulate --controller pid --scenario my_case.toml --no-log   # metrics only, flat memory"""


class ProgressLine:
    """A progress line on stderr per chunk, once the run has taken more than ``after`` seconds.

    A ``progress`` callback of :func:`fnnsmc_cg.sim.simulate.simulate`: ``(done, total)`` samples.

    Parameters
    ----------
    after : float
        Seconds of wall time before the first line (default 2: a short run prints nothing).
    stream : file-like, optional
        Where the lines go (default: ``sys.stderr`` at the time of each line).
    """

    def __init__(self, after: float = 2.0, stream=None):
        self.after = after
        self.stream = stream
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        if time.perf_counter() - self.t0 >= self.after:
            stream = self.stream if self.stream is not None else sys.stderr
            stream.write(f"simulate: {done}/{total} samples ({100.0 * done / total:.0f}%)\n")
            stream.flush()


def _disturbance_windows(scenario: Scenario) -> list:
    """``(start, None)`` for every disturbance switched on after t = 0 (e.g. the 3 s of Fig. 7)."""
    starts = sorted({d.start for d in scenario.disturbances if d.start > 0.0})
    return [(s, None) for s in starts]


def _joint_of(signal: str, plant) -> str:
    """``", joint 1 (shoulder)"`` for the signal ``e[0]`` (signals keep the vector index, joints count from 1)."""
    import re
    m = re.fullmatch(r"[A-Za-z_]+\[(\d+)\]", str(signal))
    labels = joint_labels(plant)
    return f", joint {labels[int(m.group(1))]}" if m and int(m.group(1)) < len(labels) else ""


def add_arguments(s) -> None:
    """Declare the options of ``fnnsmc-cg simulate`` on the argparse parser ``s``.

    Parameters
    ----------
    s : argparse.ArgumentParser
        The ``simulate`` sub-command's parser.
    """
    s.add_argument("--controller", required=True, help=CONTROLLERS.help())
    s.add_argument("--scenario", default=None,
                   help=f"{SCENARIOS.help()}, or a TOML file (default: nominal; sine with --robot)")
    s.add_argument("--robot", default=None, metavar="ROBOT", help=f"{robot_help()} (default: the scenario's arm)")
    common.add_robot_options(s)
    common.add_Ts_option(s)
    common.add_params_option(s)
    common.add_n_sub_option(s)
    s.add_argument("--backend", choices=("c", "vm", "numpy"), default="c",
                   help="c: the closed loop compiled to C (default; the CasADi VM with a warning when no "
                        "compiler works), vm: the same expressions in the CasADi VM, numpy: the independent "
                        "NumPy reference (pid and fnnsmc)")
    s.add_argument("--plant", choices=("toolkit", "mujoco"), default="toolkit",
                   help="the simulated arm: the toolkit's own model, or the same arm in MuJoCo closed by the "
                        "controller step of --backend (c or vm; optional extra: pip install 'mujoco>=3.3')")
    s.add_argument("--duration", type=float, default=None, help="seconds (default: the scenario's)")
    s.add_argument("--json", metavar="FILE",
                   help="write the run's settings, its metrics per joint (also after each disturbance "
                        "switch-on) and its divergence (null if none) as JSON")
    s.add_argument("--csv", metavar="FILE", help="write the recorded signals as CSV, one row per sample")
    s.add_argument("--plot", metavar="FILE",
                   help="write a PNG of position, error and torque per joint (a file name ending in .png)")
    s.add_argument("--no-log", action="store_true",
                   help="metrics only: record nothing, memory independent of the duration (no --csv/--plot)")
    add_effect_arguments(s)


#: The effect options: (option, table, key, per joint, kind, help).
_EFFECT_OPTIONS = (
    ("--encoder", "sensing", "encoder", True, float, "encoder counts per revolution (metres for a prismatic joint)"),
    ("--noise", "sensing", "noise", True, float, "Gaussian position noise, standard deviation [rad or m]"),
    ("--noise-seed", "sensing", "noise_seed", False, int, "seed of the position noise (default 0)"),
    ("--delay", "sensing", "delay", True, int, "measurement delay [samples]"),
    ("--velocity", "sensing", "velocity", False, str,
     "the velocity the controller sees: exact, difference, filter, observer (the estimator runs in the step)"),
    ("--velocity-time-constant", "sensing", "velocity_time_constant", False, float,
     "T_v [s] of --velocity filter"),
    ("--velocity-bandwidth", "sensing", "velocity_bandwidth", False, float, "omega_v [rad/s] of --velocity observer"),
    ("--actuator-lag", "actuation", "lag", True, float, "first-order actuator time constant [s]"),
    ("--actuator-delay", "actuation", "delay", True, int, "actuator delay [samples]"),
    ("--torque-step", "actuation", "torque_step", True, float, "torque quantisation step [N m]"),
    ("--model-error-seed", "model_error", "seed", False, int, "seed of the model error draws (default 0)"),
)


def add_effect_arguments(s) -> None:
    """Declare the sensing, actuation, model-error and hard-stop options (module docstring) on ``s``.

    Parameters
    ----------
    s : argparse.ArgumentParser
        The ``simulate`` (or ``sweep``) sub-command's parser.
    """
    g = s.add_argument_group("sensing and actuation (per joint: one number, or a comma-separated list)")
    for opt, _, _, per_joint, _, text in _EFFECT_OPTIONS:
        g.add_argument(opt, default=None, metavar="V[,V...]" if per_joint else "V", help=text)
    g.add_argument("--model-error", default=None, metavar="INERTIAL[:FRICTION]",
                   help="largest relative error of the plant's inertial parameters (and friction), e.g. 0.1:0.2")
    g.add_argument("--hard-stop", action="store_true",
                   help="a spring-damper stop beyond the position limits in the plant")


def _number(option: str, text: str, kind):
    try:
        v = kind(text)
    except ValueError:
        raise ConfigError(f"{option}: expected {'an integer' if kind is int else 'a number'}, got {text!r}") from None
    if kind is float and v != v:
        raise ConfigError(f"{option}: expected a finite number, got {text!r}")
    return v


def effect_overrides(args) -> dict:
    """The effect options of ``args`` as table overrides ``{"sensing": {...}, ...}``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (the options of :func:`add_effect_arguments`).

    Returns
    -------
    dict
        Per scenario table (``sensing``, ``actuation``, ``model_error``, ``limits``) the keys the options gave.

    Raises
    ------
    ConfigError
        A bad value (naming the option).
    """
    out: dict = {}
    for opt, table, key, per_joint, kind, _ in _EFFECT_OPTIONS:
        text = getattr(args, opt[2:].replace("-", "_"), None)
        if text is None:
            continue
        if kind is str:
            value = text
        elif per_joint and "," in text:
            value = [_number(opt, part.strip(), kind) for part in text.split(",")]
        else:
            value = _number(opt, text, kind)
        out.setdefault(table, {})[key] = value
    me = getattr(args, "model_error", None)
    if me is not None:
        parts = me.split(":")
        if len(parts) > 2:
            raise ConfigError(f"--model-error: expected INERTIAL or INERTIAL:FRICTION, got {me!r}")
        t = out.setdefault("model_error", {})
        t["inertial"] = _number("--model-error", parts[0], float)
        t["friction"] = _number("--model-error", parts[1], float) if len(parts) == 2 else 0.0
    if getattr(args, "hard_stop", False):
        out.setdefault("limits", {})["hard_stop"] = True
    return out


def apply_overrides(sc: Scenario, overrides: dict) -> Scenario:
    """``sc`` with the option overrides merged into its effect tables (an option wins over the file's key).

    Parameters
    ----------
    sc : Scenario
        The scenario to run.
    overrides : dict
        What :func:`effect_overrides` returned.

    Returns
    -------
    Scenario
        ``sc`` itself when there are none, else a copy with the merged tables.
    """
    from fnnsmc_cg.sim.effects import with_effect_tables

    try:
        return with_effect_tables(sc, overrides)
    except ConfigError as err:
        msg = str(err)
        for opt, table, key, *_ in _EFFECT_OPTIONS:       # name the option the user typed
            if re.match(rf"{table}\.{key}[:\[]", msg) and key in overrides.get(table, {}):
                raise ConfigError(f"{opt}: {msg.split(': ', 1)[1]}") from None
        if msg.startswith("model_error.") and "model_error" in overrides:
            raise ConfigError(f"--model-error: {msg.split(': ', 1)[1]}") from None
        raise


def limit_lines(violations) -> list:
    """One summary line per limit violation (joint by name, limit, first time and value, farthest value).

    Parameters
    ----------
    violations : sequence of dict
        The run's limit violations (:class:`fnnsmc_cg.sim.metrics.LimitWatch`): ``index``, ``joint``,
        ``limit``, ``bound``, ``t``, ``value``, ``peak``, ``t_peak``.

    Returns
    -------
    list of str
        One line per violation, units in brackets.
    """
    unit = {"q_min": "rad or m", "q_max": "rad or m", "qdot_max": "rad/s or m/s"}
    out = []
    for v in violations:
        out.append(f"LIMIT joint {v['index'] + 1} ({v['joint']}): {v['limit']} = {v['bound']:g} [{unit[v['limit']]}] "
                   f"left at t = {v['t']:g} s ({v['value']:.6g}), farthest {v['peak']:.6g} at t = {v['t_peak']:g} s")
    return out


def run(args) -> int:
    """``fnnsmc-cg simulate``: run one controller in one scenario, print metrics, write JSON/CSV/PNG.

    ``args``: ``controller`` (pid, af, fnnsmc, smc, ct), ``scenario`` (name or TOML path; default
    ``nominal``, or ``sine`` with a robot), ``robot`` (None: the scenario's arm; else
    :func:`fnnsmc_cg.robot_formats.resolve_robot`: the controller gets default gains from that model,
    :func:`fnnsmc_cg.presets.controller_for`),
    ``backend`` (c, vm, numpy), ``duration`` (s or None), ``json``, ``csv``, ``plot`` (paths or None),
    ``no_log`` (metrics only), ``root``/``tip`` (a URDF's chain, :func:`fnnsmc_cg.cli.robot_option`),
    ``Ts`` (the controller's run-time parameter, :func:`fnnsmc_cg.cli.sample_params`: nothing rebuilt),
    ``n_sub`` (``auto`` or N, :func:`fnnsmc_cg.cli.n_sub_option`), ``plant`` (``toolkit`` or ``mujoco``:
    :func:`fnnsmc_cg.sim.mujoco_plant.simulate`).  Stdout starts with the joints
    line (:func:`fnnsmc_cg.robot_formats.joints_line`) and, for ``auto``, the ``n_sub`` chosen.
    The JSON holds ``controller``, ``scenario``, ``robot``, ``joint_labels`` (``"1 (name)"``, numbered
    from 1 like the table's columns), ``backend`` (the one that ran), ``plant``, ``Ts``, ``n_sub``,
    After the run, the quick closed-loop checks of :func:`fnnsmc_cg.loop_checks.gate` (cached by a
    hash of model, controller and parameters) print one line on stderr when one fails; the exit
    code does not change.
    ``duration``, ``samples``, ``diverged`` (None, or ``{"t", "reason", "signal"}``), ``logged``,
    ``metrics`` (metric name -> per-joint list), ``metric_settings`` and
    ``windows`` (metrics after each disturbance switch-on time, e.g. 3 s).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments above.

    Returns
    -------
    int
        Exit code: 0 on success, :data:`~fnnsmc_cg.sim.simulate.EXIT_DIVERGED` (3) when the run
        diverged (the outputs are written, and one line on stderr says when and why),
        :data:`~fnnsmc_cg.sim.simulate.EXIT_LIMITS` (5) when it finished outside a joint limit.

    Raises
    ------
    ConfigError
        A non-finite or non-positive ``duration``, ``--no-log`` with ``--csv`` or ``--plot``, an
        unknown controller or scenario, or any other bad input of
        :func:`fnnsmc_cg.sim.simulate.simulate` (the CLI turns it into one stderr line, exit code 2).
    """
    if args.duration is not None:
        check_duration("duration", args.duration)
    no_log = bool(getattr(args, "no_log", False))
    if no_log and (args.csv or args.plot):
        raise ConfigError(f"--no-log: records nothing, so it cannot write {'--csv' if args.csv else '--plot'}; "
                          "drop one of them")
    plant_kind = getattr(args, "plant", "toolkit")
    if plant_kind == "mujoco":
        from fnnsmc_cg.sim import mujoco_plant  # MuJoCo (optional extra): only for --plant mujoco
        mujoco_plant.import_mujoco()
        if args.backend == "numpy":
            raise ConfigError("--plant mujoco: closes the loop with the controller step of --backend c or vm, "
                              "not numpy")
    robot = common.robot_option(args)
    Ts = common.Ts_option(args)
    overrides = effect_overrides(args)
    scenario = args.scenario or ("nominal" if robot is None else "sine")
    sc = apply_overrides(get_scenario(scenario, robot=robot), overrides)
    arm = robot if robot is not None else sc.robot
    ctrl = controller_for(args.controller, arm, **common.build_options(args, args.controller, robot))
    params = common.file_params(args, ctrl, args.controller, arm, Ts)
    plant = sc.plant()
    print(joints_line(plant))
    n_sub = common.n_sub_option(args, plant, ctrl.Ts if Ts is None else Ts, command="simulate")
    if args.duration is not None:       # whole samples: 0.0015 s at 1 ms would silently run 0.002 s
        check_whole_samples("--duration", args.duration, ctrl.Ts if Ts is None else Ts)
    duration = sc.duration if args.duration is None else args.duration
    wins = [w for w in _disturbance_windows(sc) if w[0] < duration]
    sim = simulation.simulate if plant_kind != "mujoco" else mujoco_plant.simulate
    res = sim(ctrl, sc, backend=args.backend, duration=args.duration, progress=ProgressLine(),
              log=not no_log, windows=wins if no_log else (), n_sub=n_sub, params=params)
    # the quick closed-loop checks (cached), after the run's own input checks: one stderr line if one fails
    loop_checks.gate(ctrl, sc, "simulate", params=params, n_sub=res.n_sub)
    met = compute_metrics(res)
    windows = [(w, compute_metrics(res, window=w)) for w in wins if res.logged is False or w[0] < res.duration]
    print(f"{args.controller} ({res.controller}) in {res.scenario} on {sc.robot_name}: backend {res.backend}, "
          f"{res.n_samples} samples of Ts = {res.Ts:g} s, n_sub = {res.n_sub}, {res.elapsed:.2f} s wall"
          + ("" if res.logged else ", metrics only"))
    print(simulation.metrics_table(met, ["rms_error", "max_error_last_half", "settling_time", "rms_torque",
                                         "max_torque", "chattering_index", "hf_energy_fraction"]))
    for w, m in windows:
        print(f"after t = {w[0]:g} s: rms_error " + ", ".join(f"{v:.6g}" for v in m.rms_error)
              + "; max_error " + ", ".join(f"{v:.6g}" for v in m.max_error))
    for line in limit_lines(res.limit_violations):
        print(line)
    if res.effects:
        print("effects: " + "; ".join(f"{k} = {v}" for k, v in res.effects.items()))
    if res.diverged is not None:
        print(f"DIVERGED at t = {res.diverged['t']:g} s ({res.diverged['reason']}: {res.diverged['signal']}"
              f"{_joint_of(res.diverged['signal'], plant)}); the metrics count the rest of the run as unbounded")
    if args.json:
        doc = {"controller": args.controller, "controller_name": res.controller, "scenario": res.scenario,
               "robot": sc.robot_name, "joint_labels": list(joint_labels(plant)),
               "backend": res.backend, "plant": plant_kind, "Ts": res.Ts, "n_sub": res.n_sub, "duration": res.duration,
               "samples": int(res.n_samples), "diverged": res.diverged, "logged": res.logged,
               "metrics": met.to_dict(), "metric_settings": met.settings(),
               "windows": [{"window": [w[0], w[1]], "metrics": m.to_dict()} for w, m in windows]}
        doc["limit_violations"] = [dict(v) for v in res.limit_violations]
        doc["effects"] = res.effects
        write_json(args.json, doc)
    if args.csv:
        res.write_csv(args.csv)
    if args.plot:
        from fnnsmc_cg.report.plots import plot_comparison, save_png  # matplotlib: imported only when a plot is asked for
        save_png(plot_comparison([res]), args.plot)
    if res.diverged is not None:
        d = res.diverged
        what = "is not finite" if d["reason"] == "non-finite" else "is beyond its divergence bound"
        sys.stderr.write(f"fnnsmc-cg simulate: diverged: {d['signal']} {what} at t = {d['t']:g} s; "
                         f"the outputs hold the run up to there (exit {simulation.EXIT_DIVERGED})\n")
        return simulation.EXIT_DIVERGED
    if res.limit_violations:
        v = res.limit_violations[0]
        sys.stderr.write(f"fnnsmc-cg simulate: joint limits: {len(res.limit_violations)} violation(s), the first "
                         f"{v['joint']} {v['limit']} at t = {v['t']:g} s (exit {simulation.EXIT_LIMITS})\n")
        return simulation.EXIT_LIMITS
    return 0
