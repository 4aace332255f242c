"""``fnnsmc-cg params``: write a controller's run-time parameters for an arm as a TOML file
(:mod:`fnnsmc_cg.params_file`), to edit and feed back with ``--params FILE``."""
from __future__ import annotations

from fnnsmc_cg import cli as common
from fnnsmc_cg.cli import robot_help
from fnnsmc_cg.params_file import design_model, write_params
from fnnsmc_cg.presets import CONTROLLERS, controller_for

__all__ = ["add_arguments", "run"]

#: What ``fnnsmc-cg params --help`` says the command does (its description).
DESCRIPTION = """\
Write the run-time parameters of --controller on --robot (the defaults: the paper preset on the
paper arm, the gains from the model on another) as a TOML file: each parameter with its value,
unit and meaning, the robot, controller and model hash it is for. Edit the values and give the
file to simulate, sweep, check, linearize or codegen with --params FILE (nothing is rebuilt;
codegen's <name>_params_default carries them)."""
#: Examples of ``fnnsmc-cg params`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg params --controller fnnsmc --out fnnsmc.toml        # the paper preset's parameters
fnnsmc-cg params --robot ur5 --controller pid --Ts 0.002 --out ur5_pid.toml
fnnsmc-cg params --robot ur5 --controller ct --params ur5_ct.toml --out ur5_ct.toml   # check and rewrite"""


def add_arguments(p) -> None:
    """Declare the options of ``fnnsmc-cg params`` on the argparse parser ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The ``params`` sub-command's parser.
    """
    p.add_argument("--robot", default=None, metavar="ROBOT", help=f"{robot_help()} (default: paper)")
    common.add_robot_options(p)
    p.add_argument("--controller", default="fnnsmc", help=f"{CONTROLLERS.help()} (default: fnnsmc)")
    common.add_Ts_option(p)
    common.add_params_option(p)
    p.add_argument("--out", required=True, metavar="FILE", help="the parameter file to write (TOML)")


def run(args) -> int:
    """``fnnsmc-cg params [--robot R] [--controller K] [--Ts S] [--params FILE] --out FILE``.

    Parameters
    ----------
    args : argparse.Namespace
        ``robot``/``root``/``tip``, ``controller`` (a name of :data:`fnnsmc_cg.presets.CONTROLLERS`),
        ``Ts`` and ``params`` (the values to start from: :func:`fnnsmc_cg.cli.file_params`), ``out``.

    Returns
    -------
    int
        0; one line naming the file on stdout.

    Raises
    ------
    ConfigError
        Unknown controller, a controller without run-time parameters, a bad ``--Ts`` or ``--params``.
    ModelError
        A robot that cannot be built.
    """
    robot = common.robot_option(args)
    Ts = common.Ts_option(args)
    CONTROLLERS.get(args.controller)
    ctrl = controller_for(args.controller, robot, **common.build_options(args, args.controller, robot))
    values = common.file_params(args, ctrl, args.controller, robot, Ts)
    model = design_model(robot)
    path = write_params(args.out, ctrl, args.controller, model, values)
    print(f"wrote {ctrl.n_params} run-time parameters of {args.controller} ({ctrl.name}) on {model.name} to {path}")
    return 0
