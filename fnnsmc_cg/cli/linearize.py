"""``fnnsmc-cg linearize``: its options and its handler; the analysis itself is :mod:`fnnsmc_cg.linearize`
(importing it imports python-control, so only this command's parser does)."""
from __future__ import annotations

import argparse

from symbolic.errors import ConfigError, check_choice
from symbolic.jsonable import write_json

from fnnsmc_cg import linearize as linearization
from fnnsmc_cg import cli as common
from fnnsmc_cg import presets
from fnnsmc_cg.cli import robot_help
from fnnsmc_cg.export import with_params, with_sample_time
from fnnsmc_cg.presets import CONTROLLERS, LINEARIZED
from fnnsmc_cg.robot_formats import joint_labels, joints_line, resolve_robot
from fnnsmc_cg.scenarios import get_scenario

__all__ = ["add_arguments", "run"]

#: What ``fnnsmc-cg linearize --help`` says the command does (its description).
DESCRIPTION = """\
Linearise the closed loop of a controller as implemented (exact CasADi Jacobians, FNN
weights frozen) about an operating point and analyse it with python-control: poles and damping,
gain, phase, delay and disk margins with the loop broken at each joint's torque, sensitivity peaks,
the largest stable sample time, and the predicted error under the scenario's disturbance."""
#: Examples of ``fnnsmc-cg linearize`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg linearize --controller fnnsmc --discrete --n-sub auto  # the sampled loop at 1 ms on the simulator's RK4 map
fnnsmc-cg linearize --controller pid --at 0.5,-0.3 --json lin.json --plot-dir lin_plots
fnnsmc-cg linearize --robot puma560 --controller fnnsmc --Ts 0.002 --gain Kp=80"""


def add_arguments(lz) -> None:
    """Declare the options of ``fnnsmc-cg linearize`` on the argparse parser ``lz``.

    Parameters
    ----------
    lz : argparse.ArgumentParser
        The sub-command's parser.
    """
    lz.add_argument("--controller", default="pid",
                    help=f"{CONTROLLERS.help(LINEARIZED)} (default: pid)")
    lz.add_argument("--at", default=None, metavar="q1,q2,...", help="operating point [rad] (default: the middle of the joint ranges when the robot has limits, "
                         "else zeros; the output says which)")
    lz.add_argument("--robot", default=None, metavar="ROBOT", help=f"{robot_help()} (default: paper)")
    common.add_robot_options(lz)
    common.add_Ts_option(lz)
    common.add_params_option(lz)
    lz.add_argument("--gain", action=common.Append, default=None, metavar="NAME=VALUE",
                    help="a run-time parameter of the controller, e.g. Kp=80,60 or Kd[1]=300 (repeatable; "
                         "the names are the controller's param_names)")
    lz.add_argument("--scenario", default=None, metavar="SCENARIO",
                    help="the disturbance of the prediction and the reference of the along-trajectory analysis "
                         "(name or TOML; default: disturbance on the paper arm, sine on another)")
    lz.add_argument("--friction", choices=("smooth", "none", "viscous"), default="smooth",
                    help="friction in the linear models: smooth replaces sign(qdot) by tanh(qdot/0.01) "
                         "(default), none drops all friction, viscous keeps only the viscous damping (what the "
                         "simulated sign model linearises to: its jump has no slope)")
    lz.add_argument("--n-sub", dest="n_sub", default=None, metavar="N|auto", type=_n_sub_arg,
                    help="sampled models on the plant map the simulator runs, N RK4 sub-steps per sample with the "
                         "torque held (auto: as simulate picks it, printed); a plant mode RK4 cannot integrate at "
                         "that N shows as a sampled mode outside the unit circle. Default: the exact zero-order "
                         "hold of the continuous plant (equal to the RK4 map to about (h |lambda|)^5 / 120 inside "
                         "RK4's stability region)")
    lz.add_argument("--discrete", action="store_true", help="the sampled loop at the controller's Ts")
    lz.add_argument("--json", metavar="FILE",
                    help="write poles, margins, sensitivity peaks, the largest stable Ts and the state-space "
                         "matrices with their signal labels as JSON")
    lz.add_argument("--plot-dir", dest="plot_dir", metavar="DIR",
                    help="write Bode and Nyquist plots per joint, the S/T singular values and the pole map as "
                         "PNG files into this directory (created if missing)")
    lz.add_argument("--plot", dest="plot_dir", action=common.Deprecated, use="--plot-dir DIR", metavar="DIR",
                    help=argparse.SUPPRESS)  # the 0.1 spelling, kept one release


def _n_sub_arg(text: str) -> str:
    """``--n-sub``'s argparse type: ``auto`` or an integer in [1, MAX_N_SUB] (as simulate's), checked at parse time.

    Parameters
    ----------
    text : str
        The option's value.

    Returns
    -------
    str
        ``text`` stripped.

    Raises
    ------
    argparse.ArgumentTypeError
        Neither ``auto`` nor an integer in range (argparse: one line, exit 2).
    """
    from fnnsmc_cg.sim.stiffness import MAX_N_SUB
    text = text.strip()
    if text != "auto":
        try:
            ok = 1 <= int(text) <= MAX_N_SUB
        except ValueError:
            ok = False
        if not ok:
            raise argparse.ArgumentTypeError(f"expected auto or an integer in [1, {MAX_N_SUB}], got {text!r}")
    return text


def run(args) -> int:
    """``fnnsmc-cg linearize``: print poles, damping, margins (and write JSON / plots).

    ``args``: ``controller`` (a ``linearize=True`` entry: pid, af, fnnsmc, smc, ct), ``robot`` (None: the paper arm; else
    :func:`fnnsmc_cg.robot_formats.resolve_robot`, with the controller's default gains from the model),
    ``root``/``tip`` (a URDF's chain), ``Ts`` (None: the controller's own, 1 ms; else its run-time
    parameter Ts with the same gains, :func:`fnnsmc_cg.export.with_sample_time`), ``gain`` (list of ``NAME=VALUE`` or None, :func:`fnnsmc_cg.linearize.parse_gains`),
    ``scenario`` (None: ``disturbance`` on the paper arm, ``sine`` on another; its switched-on
    sinusoid is the predicted disturbance, its reference the along-trajectory analysis), ``at``
    ("q1,q2,..." or None: :func:`fnnsmc_cg.linearize.default_point`), ``friction`` (smooth | none), ``discrete``
    (bool), ``n_sub`` (None: the exact ZOH; ``"auto"`` or an integer text: the sampled models on the
    simulator's RK4 map, :meth:`fnnsmc_cg.linearize.LinearLoop.with_n_sub`, resolved and checked by
    :func:`fnnsmc_cg.cli.n_sub_option` for the arm at the controller's Ts), ``json`` (path or None),
    ``plot_dir`` (directory or None).  For a controller with a robust term (FNN-SMC) the main
    analysis keeps its small-signal slope and the JSON key ``robust_dropped`` holds the same
    analysis without it (the large-signal model).  The JSON is written by
    :func:`symbolic.jsonable.write_json` (infinite margins as ``"inf"``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments above.

    Returns
    -------
    int
        Exit code, 0 on success.

    Raises
    ------
    ConfigError
        Unknown ``--controller`` or ``--friction``, a bad ``--at``, ``--Ts``, ``--gain`` or
        ``--scenario`` (the CLI turns it into one stderr line, exit code 2).
    """
    controller = check_choice("--controller", args.controller, linearization.CONTROLLER_CHOICES, ConfigError)
    friction = check_choice("--friction", args.friction, linearization.FRICTION_CHOICES, ConfigError)
    discrete = bool(args.discrete)
    robot = common.robot_option(args)
    Ts = common.Ts_option(args)
    on_paper_arm = robot is None or (isinstance(robot, str) and robot in presets.PAPER_ROBOTS)
    model = presets.get_model("paper" if robot is None else robot) if on_paper_arm else resolve_robot(robot)
    q = None if args.at is None else linearization.parse_at(args.at, model.n)   # None: default_point
    print(joints_line(model))
    # --Ts: the run-time parameter (the same step and gains, nothing rebuilt; export.with_sample_time)
    ctrl_obj = presets.controller_for(controller, None if on_paper_arm else model,
                                      **common.build_options(args, controller, None if on_paper_arm else model))
    ctrl_obj = with_sample_time(with_params(ctrl_obj, common.file_params(args, ctrl_obj, controller, robot, None)), Ts)
    params = linearization.parse_gains(ctrl_obj, getattr(args, "gain", None))
    sc_name = getattr(args, "scenario", None)
    if sc_name is None:
        sc_name = linearization.default_scenario(model, "disturbance")
    sc = get_scenario(sc_name, robot=None if on_paper_arm else model)
    n_sub = None if getattr(args, "n_sub", None) is None else \
        common.n_sub_option(args, model, ctrl_obj.Ts, command="linearize")
    loop = linearization.linearize_loop(ctrl_obj, q, friction, model=model, params=params).with_n_sub(n_sub)
    summary = linearization.loop_summary(loop, discrete=discrete, scenario=sc)
    summary["along_reference"] = linearization.along_reference(ctrl_obj, friction, model, sc, params)
    labels = joint_labels(model)
    _label_joints(summary, labels)
    linearization.print_summary(summary, loop, discrete)
    if linearization.has_robust_term(ctrl_obj):
        loop_d = linearization.linearize_loop(ctrl_obj, q, friction, robust="drop", model=model,
                                              params=params).with_n_sub(n_sub)
        summary["robust_dropped"] = linearization.loop_summary(loop_d, discrete=discrete, scenario=sc)
        _label_joints(summary["robust_dropped"], labels)
        print()
        print("without the robust term (large-signal model, |s| >> eps):")
        linearization.print_summary(summary["robust_dropped"], loop_d, discrete)
    if args.json:
        write_json(args.json, summary)
    if args.plot_dir:
        for p in linearization.save_plots(loop, args.plot_dir, discrete=discrete, labels=labels):
            print(f"wrote {p}")
    return 0


def _label_joints(summary: dict, labels) -> None:
    """Every joint of the summary labelled as every command labels it (``"1 (joint1)"``, numbered from 1:
    :func:`fnnsmc_cg.robot_formats.joint_labels`): ``joint_labels`` and each margin's ``label`` (its
    ``joint`` stays the 0-based index of the analysis functions)."""
    summary["joint_labels"] = list(labels)
    for m in summary.get("margins", ()):
        m["label"] = labels[m["joint"]]
