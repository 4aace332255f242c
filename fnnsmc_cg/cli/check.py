"""``fnnsmc-cg check``: its options and its handler; the checks themselves are :mod:`fnnsmc_cg.checks`."""
from __future__ import annotations

from fnnsmc_cg import checks
from fnnsmc_cg.checks import MAX_CHECK_SAMPLES
from fnnsmc_cg.cli import names_file, robot_help
from fnnsmc_cg.presets import MODEL_NAMES
from fnnsmc_cg.robot_formats import PAPER_ROBOTS

__all__ = ["add_arguments", "run"]


def add_arguments(c) -> None:
    """Declare the options of ``fnnsmc-cg check`` on the argparse parser ``c``."""
    c.add_argument("--robot", "--model", dest="robot", default="paper", metavar="ROBOT",
                   help=f"{robot_help()} (default: paper; --model is an alias); see --list-models")
    c.add_argument("--json", metavar="FILE", help="write the results as JSON")
    c.add_argument("--samples", type=int, default=None,
                   help=f"sample count for sampled checks, 1 to {MAX_CHECK_SAMPLES} (default: each check's own)")
    c.add_argument("--list-models", action="store_true",
                   help="list the model names and exit (no other option with it)")
    # closed-loop checks (fnnsmc_cg.loop_checks): --controller runs them, --strict gates on every result
    c.add_argument("--controller", default=None, metavar="NAME",
                   help="also the closed-loop checks of this controller with its default gains on --robot")
    c.add_argument("--strict", action="store_true",
                   help="exit 4 when any result does not hold (for CI)")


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

    ``--controller NAME`` adds the closed-loop checks of :func:`fnnsmc_cg.loop_checks.loop_checks`
    (the controller with its default gains on ``--robot``, in its default scenario); ``--strict``
    returns :data:`~fnnsmc_cg.loop_checks.EXIT_UNVERIFIED` (4) when any result does not hold.

    Returns
    -------
    int
        Exit code 0, or 4 with ``--strict`` when a result does not hold.

    Raises
    ------
    ModelError
        Unknown model name.
    ConfigError
        ``--samples`` not an integer in [1, :data:`~fnnsmc_cg.checks.MAX_CHECK_SAMPLES`]; ``--list-models`` with
        another option is rejected by the CLI before this runs.
    """
    if args.list_models:
        print("\n".join(MODEL_NAMES))
        return 0
    controller = getattr(args, "controller", None)
    if controller is not None:  # bad names: one line, exit 2, before any work
        from fnnsmc_cg.presets import CONTROLLERS
        CONTROLLERS.get(controller)
        from fnnsmc_cg.robot_formats import resolve_robot
        resolve_robot(args.robot)
    results = checks.run_checks(args.robot, args.samples)
    if controller is not None:
        from fnnsmc_cg.loop_checks import loop_checks
        on_paper = args.robot in PAPER_ROBOTS   # the paper's presets in the paper's scenario (+2 kg: "payload")
        results = list(results) + loop_checks(controller, ("payload" if args.robot == "paper_payload" else "nominal")
                                              if on_paper else None, robot=None if on_paper else args.robot)
    if args.json:  # before the table: a failed write leaves stdout empty
        with names_file(args.json):
            checks.write_json(results, args.json)
    print(checks.format_table(results))
    if getattr(args, "strict", False) and not all(r.holds for r in results):
        from fnnsmc_cg.loop_checks import EXIT_UNVERIFIED
        return EXIT_UNVERIFIED
    return 0
