"""``fnnsmc-cg check``: its options and its handler; the checks themselves are :mod:`fnnsmc_cg.checks`."""
from __future__ import annotations

from symbolic.errors import ConfigError

from fnnsmc_cg import checks
from fnnsmc_cg.checks import CHAIN_XI_0, COMPENSATION_CHOICES, MAX_CHECK_SAMPLES
from fnnsmc_cg import cli as common
from fnnsmc_cg.cli import names_file, robot_help
from fnnsmc_cg.presets import CONTROLLERS, MODEL_NAMES
from fnnsmc_cg.robot_formats import PAPER_ROBOTS, joints_line, resolve_robot

__all__ = ["add_arguments", "run"]

#: What ``fnnsmc-cg check --help`` says the command does (its description).
DESCRIPTION = """\
Machine-check a robot model and the paper's control law: Properties 1-3 of the model (M
symmetric positive definite with its bounds, Mdot - 2C skew-symmetric exactly, the bounds of C, G
and F), and on the paper arm also Property 4, every printed matrix entry against the derivation
and each step of the Lyapunov proof. With --controller, also the Lyapunov chain and the
closed-loop checks of that controller as built for the arm. Prints one row per check; exits 0
whenever the checks ran (a check that fails is a finding, not an error), or 4 with --strict when
one does not hold."""
#: Examples of ``fnnsmc-cg check`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg check                                  # the paper arm: properties, printed equations, proof
fnnsmc-cg check --robot ur5 --controller fnnsmc --strict   # its chain and closed loop; exit 4 if one fails
fnnsmc-cg check --list-models                    # the registered robots"""


def add_arguments(c) -> None:
    """Declare the options of ``fnnsmc-cg check`` on the argparse parser ``c``.

    Parameters
    ----------
    c : argparse.ArgumentParser
        The ``check`` sub-command's parser.
    """
    c.add_argument("--robot", "--model", dest="robot", default="paper", metavar="ROBOT",
                   help=f"{robot_help()} (default: paper; --model is an alias); see --list-models")
    common.add_robot_options(c)
    common.add_Ts_option(c, "none: no sample-time check")
    common.add_params_option(c)
    c.add_argument("--json", metavar="FILE", help="write the results as JSON")
    c.add_argument("--samples", type=int, default=None,
                   help=f"sample count for sampled checks, 1 to {MAX_CHECK_SAMPLES} (default: each check's own)")
    c.add_argument("--list-models", action="store_true",
                   help="list the model names and exit (no other option with it)")
    _add_chain_arguments(c)
    c.add_argument("--strict", action="store_true",
                   help="exit 4 when any result does not hold (for CI)")


# -- the Lyapunov chain of one controller (--controller ...): kept in one block -----------------------

def _add_chain_arguments(c) -> None:
    c.add_argument("--controller", metavar="NAME", default=None,
                   help=f"also check the Lyapunov chain of this controller as built for --robot, with its gains "
                        f"({', '.join(CONTROLLERS.names())}; only the FNN-SMC has one: the others run the model "
                        "checks and say so)")
    c.add_argument("--compensation", metavar="KIND", default=None,
                   help=f"the FNN-SMC's compensation of (17): {' or '.join(COMPENSATION_CHOICES)} "
                        "(default: the controller's)")
    c.add_argument("--gain", action=common.Append, default=None, metavar="NAME=VALUE",
                   help="override a gain of --controller, as for linearize (repeatable): Kp=80,60 or Ks[1]=0.5")
    c.add_argument("--d-e", dest="d_e", type=float, default=None, metavar="NM",
                   help="the chain's disturbance bound ||De|| <= d_e (5) [N m] (default: from the arm's default "
                        "scenario: the paper's 0.5 sqrt 2 on the paper arm, 0 on others)")
    c.add_argument("--xi0", dest="xi_0", type=float, default=None, metavar="NM",
                   help=f"the chain's approximation-error bound ||xi|| <= xi_0 (11) [N m] (default {CHAIN_XI_0}, "
                        "an assumption)")


def _prepare_chain(args, robot):
    """The ``--controller`` request checked and built before any check runs (None without it)."""
    if args.controller is None:
        for dest, opt in (("compensation", "--compensation"), ("gain", "--gain"), ("d_e", "--d-e"),
                          ("xi_0", "--xi0"), ("params", "--params")):
            if getattr(args, dest) is not None:
                raise ConfigError(f"{opt}: needs --controller (the gains and bounds of a controller's chain)")
        return None
    setup = checks.prepare_chain(robot, args.controller, compensation=args.compensation, gains=args.gain,
                                 d_e=args.d_e, xi_0=CHAIN_XI_0 if args.xi_0 is None else args.xi_0,
                                 samples=args.samples, build=common.build_options(args, args.controller, robot))
    if getattr(args, "params", None) is None:
        return setup
    import dataclasses   # --params: the file's values are the controller's defaults, then --gain over them

    from fnnsmc_cg.export import with_params
    ctrl = with_params(setup.controller, common.file_params(args, setup.controller, setup.name, robot, None))
    gains = None
    if args.gain:
        from fnnsmc_cg.linearize.summary import parse_gains
        gains = parse_gains(ctrl, args.gain)
    return dataclasses.replace(setup, controller=ctrl, params=gains)


# -----------------------------------------------------------------------------------------------------

def run(args) -> int:
    """``fnnsmc-cg check [--robot R] [--controller NAME [--compensation KIND] [--gain NAME=VALUE ...]
    [--d-e NM] [--xi0 NM]] [--json FILE] [--samples N] [--list-models]``.

    Prints the table to stdout (``--list-models``: the model names, one a line).  With
    ``--controller`` the Lyapunov chain of that controller, built for ``--robot`` with its gains
    (and the ``--gain`` overrides), follows the model checks
    (:func:`fnnsmc_cg.checks.prepare_chain`, :func:`~fnnsmc_cg.checks.run_chain`); a controller
    without a chain (PID, AF, SMC, CT) runs the model checks and prints one line saying so.  The
    JSON then has the key ``"controller"`` besides ``"results"``.  Returns 0 whenever the checks
    ran, also when some do not hold: a failing check (e.g. the printed G1 of Section IV.A) is a
    finding reported in the table and the JSON, not an error.  Bad arguments (unknown model,
    controller or compensation, a gain the controller does not have or of the wrong length, bad
    sample count) raise the toolkit's errors before any check runs, which the CLI turns into one
    stderr line and exit code 2.

    ``--controller NAME`` adds the closed-loop checks of :func:`fnnsmc_cg.loop_checks.loop_checks`
    (the controller with its default gains on ``--robot``, in its default scenario); ``--strict``
    returns :data:`~fnnsmc_cg.loop_checks.EXIT_UNVERIFIED` (4) when any result does not hold.
    With ``--Ts``, one more row: ``plant_rk4_stability`` (:func:`rk4_result`), whether the plant's
    RK4 step of ``Ts`` (one sub-step) is inside RK4's stability region, and the ``n_sub`` that is.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``check`` arguments: ``robot`` (str), ``json`` (path or None), ``samples``
        (int or None), ``list_models`` (bool), ``controller``, ``compensation`` (str or None),
        ``gain`` (list of str or None), ``d_e``, ``xi_0`` (float or None).

    Returns
    -------
    int
        Exit code 0, or 4 with ``--strict`` when a result does not hold.

    Raises
    ------
    ModelError
        Unknown model name.
    ConfigError
        ``--samples`` not an integer in [1, :data:`~fnnsmc_cg.checks.MAX_CHECK_SAMPLES`]; a bad
        ``--controller``, ``--compensation``, ``--gain``, ``--d-e`` or ``--xi0`` (or one of the last four
        without ``--controller``); a bad ``--Ts``, ``--root`` or ``--tip``; ``--list-models`` with another
        option is rejected by the CLI before this runs.
    """
    if args.list_models:
        print("\n".join(MODEL_NAMES))
        return 0
    robot = common.robot_option(args, default="paper")
    Ts = common.Ts_option(args)
    setup = _prepare_chain(args, robot)
    results = checks.run_checks(robot, args.samples)
    if Ts is not None:
        results.append(rk4_result(resolve_robot(robot), Ts))
    if setup is not None:
        results = results + checks.run_chain(setup, args.samples)
    if setup is not None:  # the closed-loop checks (fnnsmc_cg.loop_checks) of the same controller and gains
        from fnnsmc_cg.loop_checks import loop_checks
        on_paper = isinstance(robot, str) and robot in PAPER_ROBOTS   # the paper's scenario (+2 kg: "payload")
        results = list(results) + loop_checks(setup.controller, ("payload" if robot == "paper_payload" else "nominal")
                                              if on_paper else None, robot=None if on_paper else robot,
                                              params=_loop_params(setup, Ts))
    if args.json:  # before the table: a failed write leaves stdout empty
        with names_file(args.json):
            if setup is None:
                checks.write_json(results, args.json)
            else:
                checks.write_json(results, args.json, {"controller": setup.summary()})
    print(joints_line(resolve_robot(robot)))
    print(checks.format_table(results))
    if setup is not None and setup.note:
        print(setup.note)
    if getattr(args, "strict", False) and not all(r.holds for r in results):
        from fnnsmc_cg.loop_checks import EXIT_UNVERIFIED
        return EXIT_UNVERIFIED
    return 0


def _loop_params(setup, Ts):
    """The run-time parameters of the closed-loop checks: ``--gain``'s (or the defaults) with ``--Ts``."""
    import numpy as np
    if Ts is None:
        return setup.params
    p = np.array(setup.controller.p0 if setup.params is None else setup.params, dtype=float)
    p[list(setup.controller.param_names).index("Ts")] = Ts
    return p


def rk4_result(model, Ts: float):
    """The check row of ``check --Ts``: is one RK4 step of ``Ts`` on the plant inside RK4's stability
    region with :data:`~fnnsmc_cg.sim.stiffness.MARGIN` (:func:`fnnsmc_cg.sim.stiffness.rk4_check`)?

    Parameters
    ----------
    model : RobotModel
        The simulated arm (the plant).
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
