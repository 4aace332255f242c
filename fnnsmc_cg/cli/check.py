"""``fnnsmc-cg check``: its options and its handler; the checks themselves are :mod:`fnnsmc_cg.checks`."""
from __future__ import annotations

from fnnsmc_cg import checks
from fnnsmc_cg.checks import MAX_CHECK_SAMPLES
from fnnsmc_cg import cli as common
from fnnsmc_cg.cli import names_file, robot_help
from fnnsmc_cg.presets import MODEL_NAMES
from fnnsmc_cg.robot_formats import joints_line, resolve_robot

__all__ = ["add_arguments", "run"]

#: What ``fnnsmc-cg check --help`` says the command does (its description).
DESCRIPTION = """\
Machine-check a robot model and the paper's control law: Properties 1-3 of the model (M
symmetric positive definite with its bounds, Mdot - 2C skew-symmetric exactly, the bounds of C, G
and F), and on the paper arm also Property 4, every printed matrix entry against the derivation
and each step of the Lyapunov proof. Prints one row per check; exits 0 whenever the checks ran (a
check that fails is a finding, not an error)."""
#: Examples of ``fnnsmc-cg check`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg check                                  # the paper arm: properties, printed equations, proof
fnnsmc-cg check --robot ur5 --json checks.json   # P1-P3 of a shipped 6-joint arm, also as JSON
fnnsmc-cg check --list-models                    # the registered robots"""


def add_arguments(c) -> None:
    """Declare the options of ``fnnsmc-cg check`` on the argparse parser ``c``."""
    c.add_argument("--robot", "--model", dest="robot", default="paper", metavar="ROBOT",
                   help=f"{robot_help()} (default: paper; --model is an alias); see --list-models")
    common.add_robot_options(c)
    common.add_Ts_option(c, "none: no sample-time check")
    c.add_argument("--json", metavar="FILE", help="write the results as JSON")
    c.add_argument("--samples", type=int, default=None,
                   help=f"sample count for sampled checks, 1 to {MAX_CHECK_SAMPLES} (default: each check's own)")
    c.add_argument("--list-models", action="store_true",
                   help="list the model names and exit (no other option with it)")


def run(args) -> int:
    """``fnnsmc-cg check [--model NAME] [--json FILE] [--samples N] [--list-models]``.

    Prints the table to stdout (``--list-models``: the model names, one a line).  Returns 0
    whenever the checks ran, also when some do not hold: a failing check (e.g. the printed G1 of
    Section IV.A) is a finding reported in the table and the JSON, not an error.  Bad arguments
    (unknown model, bad sample count) raise the toolkit's errors, which the CLI turns into one
    stderr line and exit code 2.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``check`` arguments: ``model`` (str), ``json`` (path or None), ``samples``
        (int or None) and ``list_models`` (bool).

    Returns
    -------
    int
        Exit code 0.

    Raises
    ------
    ModelError
        Unknown model name.
    ConfigError
        ``--samples`` not an integer in [1, :data:`~fnnsmc_cg.checks.MAX_CHECK_SAMPLES`]; ``--list-models`` with
        another option is rejected by the CLI before this runs; a bad ``--Ts``, ``--root`` or ``--tip``.

    With ``--Ts``, one more row: ``plant_rk4_stability`` (:func:`rk4_result`), whether the plant's
    RK4 step of ``Ts`` (one sub-step) is inside RK4's stability region, and the ``n_sub`` that is.
    """
    if args.list_models:
        print("\n".join(MODEL_NAMES))
        return 0
    robot = common.robot_option(args, default="paper")
    Ts = common.Ts_option(args)
    results = checks.run_checks(robot, args.samples)
    if Ts is not None:
        results.append(rk4_result(resolve_robot(robot), Ts))
    if args.json:  # before the table: a failed write leaves stdout empty
        with names_file(args.json):
            checks.write_json(results, args.json)
    print(joints_line(resolve_robot(robot)))
    print(checks.format_table(results))
    return 0


def rk4_result(model, Ts: float):
    """The check row of ``check --Ts``: is one RK4 step of ``Ts`` on the plant inside RK4's stability
    region with :data:`~fnnsmc_cg.sim.stiffness.MARGIN` (:func:`fnnsmc_cg.sim.stiffness.rk4_check`)?

    Parameters
    ----------
    model : RobotModel
    Ts : float
        [s].

    Returns
    -------
    CheckResult
        ``plant_rk4_stability``, sampled at the poses of :func:`~fnnsmc_cg.sim.stiffness.plant_modes`;
        figures ``Ts``, ``fastest_decay`` [1/s], ``h_lambda`` and ``n_sub_needed``.
    """
    from symbolic.verify.checkresult import CheckResult

    from fnnsmc_cg.sim import stiffness
    modes = stiffness.plant_modes(model)
    chk = stiffness.rk4_check(model, Ts, 1, modes=modes)
    return CheckResult("plant_rk4_stability", chk.ok, "sampled", samples=int(modes.q.shape[0]),
                       figures={"Ts": Ts, "fastest_decay": chk.fastest_decay, "h_lambda": Ts * chk.fastest_decay,
                                "n_sub_needed": chk.needed},
                       detail=chk.message())
