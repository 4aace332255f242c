"""``fnnsmc-cg codegen``: its options and its handler; the bundles themselves are :mod:`fnnsmc_cg.export`."""
from __future__ import annotations

import sys
from pathlib import Path

from symbolic.errors import ConfigError, check_c_name

from fnnsmc_cg import cli as common
from fnnsmc_cg import export
from symbolic.verify.checkresult import CheckResult

from fnnsmc_cg.loop_checks import EXIT_UNVERIFIED, short_verdict
from fnnsmc_cg.cli import robot_help
from fnnsmc_cg.robot_formats import joints_line
from fnnsmc_cg.presets import CONTROLLERS

__all__ = ["add_arguments", "run"]

#: What ``fnnsmc-cg codegen --help`` says the command does (its description).
DESCRIPTION = """\
Write embedded C: with no --preset and no --robot, every checked-in bundle under
DIR/<preset>/<precision>/ (so --out generated regenerates generated/); with --preset, one bundle;
with --robot, the complete bundle for that arm (controller with gains from its model, plant,
Makefile, the C-only closed loop, processor-in-the-loop files). Each bundle is written atomically."""
#: Examples of ``fnnsmc-cg codegen`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg codegen --out generated                             # every checked-in bundle
fnnsmc-cg codegen --preset pid --precision float --out pid_f   # one bundle, flat
fnnsmc-cg codegen --robot ur5 --controller fnnsmc --out ur5_fnnsmc && make -C ur5_fnnsmc run"""


def add_arguments(g) -> None:
    """Declare the options of ``fnnsmc-cg codegen`` on the argparse parser ``g``.

    Parameters
    ----------
    g : argparse.ArgumentParser
        The ``codegen`` sub-command's parser.
    """
    g.add_argument("--preset", default=None,
                   help=f"bundle preset: paper (the FNN-SMC), {', '.join(CONTROLLERS.names())} "
                        "(default: every checked-in bundle)")
    g.add_argument("--precision", choices=("double", "float"), default=None,
                   help="default: double for one --preset, both for the checked-in set")
    g.add_argument("--out", required=True, metavar="DIR", help="output directory")
    g.add_argument("--robot", default=None, metavar="ROBOT",
                   help=f"{robot_help()}: one bundle of --controller (default pid) on that arm, closed against "
                        "--scenario (default sine)")
    common.add_robot_options(g)
    g.add_argument("--controller", default=None, help="with --robot: the controller (default: pid)")
    g.add_argument("--scenario", default=None, help="with --robot: the scenario main.c closes the loop in "
                                                    "(default: sine)")
    common.add_Ts_option(g, "the preset's, 0.001; with --preset or --robot")
    common.add_params_option(g)
    g.add_argument("--prefix", default=None, metavar="NAME",
                   help="with --preset or --robot: the C symbol prefix of the API and the controller's file names "
                        "(NAME_step, NAME.h; a C identifier; default: the controller's name), so two bundles "
                        "link into one program")
    g.add_argument("--controller-only", action="store_true",
                   help="with --preset or --robot: write only the controller's sources (<ctrl>.h, <ctrl>.c, "
                        "<ctrl>_kernel.h/.c: what firmware needs; Bundle.controller_only), no simulation, PIL, fuzz "
                        "or bench harness")
    common.add_n_sub_option(g)
    g.add_argument("--require-verified", action="store_true",
                   help=f"write nothing (exit {EXIT_UNVERIFIED}) when a closed-loop check of the bundle fails")


class _Unverified(Exception):
    """A bundle whose verification record has a failed check (``--require-verified``)."""


def _gate(name: str, bundle, require: bool) -> None:
    """One stderr line when a check of the bundle's ``verification.json`` fails; with ``require``, stop."""
    failed = export.bundle_failures(bundle)
    if not failed:
        return
    doc = export.bundle_verification(bundle) or {}
    verdict = "; ".join(f"{r['name']} ({short_verdict(CheckResult(**r))})" for r in doc.get("results", [])
                        if not r["holds"])
    head = "refusing to write" if require else "warning: writing"
    sys.stderr.write(f"fnnsmc-cg codegen: {head} the bundle {name}: closed-loop checks fail: "
                     f"{verdict or ', '.join(failed)}"
                     + (f" (exit {EXIT_UNVERIFIED}; without --require-verified it is written with the verdict in "
                        "verification.json and its banner)" if require else "") + "\n")
    if require:
        raise _Unverified(name)


def run(args) -> int:
    """``fnnsmc-cg codegen [--preset NAME | --robot ROBOT [--controller C] [--scenario S]] [--precision P] --out DIR``.

    With neither ``--preset`` nor ``--precision`` nor ``--robot``, every checked-in bundle is
    written under ``DIR/<preset>/<precision>/``, so ``--out DIR`` reproduces ``generated/`` as a
    whole (:func:`fnnsmc_cg.export.regenerate`); with ``--preset`` or ``--precision``, one bundle
    (``--preset`` default ``paper``, ``--precision`` default ``double``) is written flat into ``DIR``;
    with ``--robot``, the bundle of :func:`fnnsmc_cg.export.build_robot_bundle` (``--controller``
    default :data:`~fnnsmc_cg.export.ROBOT_CONTROLLER`, ``--scenario`` default
    :data:`~fnnsmc_cg.export.ROBOT_SCENARIO`).

    Every bundle carries ``verification.json`` (the quick closed-loop checks of exactly its
    controller, gains and plant, :func:`fnnsmc_cg.export.verification_record`) and a line in its
    banner; a failed check prints one line on stderr, and with ``--require-verified`` nothing is
    written and the exit code is :data:`~fnnsmc_cg.loop_checks.EXIT_UNVERIFIED`.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``codegen`` arguments: ``preset`` (str or None), ``precision`` (str or None),
        ``out`` (output directory), ``robot``/``root``/``tip``, ``controller``, ``scenario``, ``Ts``
        (the bundle's default run-time parameter Ts, :func:`fnnsmc_cg.export.with_sample_time`) and
        ``n_sub`` (``main.c``'s plant sub-steps; ``auto`` picks them for the plant; ``--Ts`` and a
        given ``--n-sub`` only with ``--preset`` or ``--robot``), ``prefix`` (the C symbol prefix, a C
        identifier; only with ``--preset`` or ``--robot``), ``controller_only`` (write
        :meth:`codegen.bundle.Bundle.controller_only`: the controller's four sources; only with
        ``--preset`` or ``--robot``) and ``require_verified`` (write nothing when a check fails).

    Returns
    -------
    int
        Exit code 0 (a one-line summary of the files written goes to stdout), or
        :data:`~fnnsmc_cg.loop_checks.EXIT_UNVERIFIED` (4) with ``--require-verified`` and a failed check.

    Raises
    ------
    ConfigError
        Unknown preset, controller, scenario or precision, ``--out`` is a file, ``--preset`` with
        ``--robot``, or ``--controller``/``--scenario`` without it.
    ModelError
        A robot that cannot be built.
    """
    robot = common.robot_option(args)
    Ts = common.Ts_option(args)
    require = bool(getattr(args, "require_verified", False))
    prefix = getattr(args, "prefix", None)
    only = bool(getattr(args, "controller_only", False))
    if prefix is not None:
        check_c_name("prefix", prefix, ConfigError)
    if robot is None and (getattr(args, "controller", None) or getattr(args, "scenario", None)):
        raise ConfigError("controller/scenario: --controller and --scenario go with --robot; without it use --preset")
    if robot is not None:
        if args.preset is not None:
            raise ConfigError("preset: --preset names a bundle of the paper arm; with --robot use --controller")
        precision = args.precision or "double"
        controller = args.controller or export.ROBOT_CONTROLLER
        n_sub = _n_sub(args, export.get_scenario(args.scenario or export.ROBOT_SCENARIO, robot=robot).plant(), Ts)
        bundle = export.build_robot_bundle(robot, controller, args.scenario, precision, Ts=Ts, n_sub=n_sub,
                                           params=args.params, prefix=prefix)
        try:
            _gate(f"{controller} on {Path(str(robot)).name}", bundle, require)
        except _Unverified:
            return EXIT_UNVERIFIED
        paths = (bundle.controller_only() if only else bundle).write(Path(args.out))
        print(f"wrote {len(paths)} files of the {controller} bundle for {robot} ({bundle.controller}, {precision}) "
              f"to {args.out}")
        return 0
    if args.preset is None and args.precision is None:
        if Ts is not None or str(args.n_sub) != "auto" or args.params is not None or prefix is not None or only:
            opt = ("--Ts" if Ts is not None else "--params" if args.params else "--prefix" if prefix is not None
                   else "--controller-only" if only else "--n-sub")
            raise ConfigError(f"{opt}: goes with --preset or --robot (the checked-in set is written with the "
                              "presets' own)")
        print(joints_line(export.get_scenario(export.BUNDLE_SCENARIO).plant()))
        try:
            paths = export.regenerate(args.out, check=lambda name, b: _gate(name, b, require))
        except _Unverified:
            return EXIT_UNVERIFIED
        print(f"wrote {len(paths)} files of the bundles "
              + ", ".join(f"{p}/{q}" for p, q in export.CHECKED_IN) + f" to {args.out}")
        return 0
    preset = args.preset or "paper"
    precision = args.precision or "double"
    n_sub = _n_sub(args, export.get_scenario(export.BUNDLE_SCENARIO).plant(), Ts)
    bundle = export.build_bundle(preset, precision, Ts=Ts, n_sub=n_sub, params=args.params, prefix=prefix)
    try:
        _gate(preset, bundle, require)
    except _Unverified:
        return EXIT_UNVERIFIED
    paths = (bundle.controller_only() if only else bundle).write(Path(args.out))
    print(f"wrote {len(paths)} files of the {preset} bundle ({bundle.controller}, {precision}) to {args.out}")
    return 0


def _n_sub(args, plant, Ts):
    """Print the joints line; ``--n-sub`` for ``main.c``'s plant (None: the default, when auto finds it)."""
    from fnnsmc_cg.presets import TS
    from fnnsmc_cg.sim.simulate import DEFAULT_N_SUB
    print(joints_line(plant))
    n_sub = common.n_sub_option(args, plant, TS if Ts is None else Ts, command="codegen")
    return None if n_sub == DEFAULT_N_SUB else n_sub
