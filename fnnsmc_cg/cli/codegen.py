"""``fnnsmc-cg codegen``: its options and its handler; the bundles themselves are :mod:`fnnsmc_cg.export`."""
from __future__ import annotations

import sys
from pathlib import Path

from symbolic.errors import ConfigError

from fnnsmc_cg import export
from symbolic.verify.checkresult import CheckResult

from fnnsmc_cg.loop_checks import EXIT_UNVERIFIED, short_verdict
from fnnsmc_cg.cli import robot_help
from fnnsmc_cg.presets import CONTROLLERS

__all__ = ["add_arguments", "run"]


def add_arguments(g) -> None:
    """Declare the options of ``fnnsmc-cg codegen`` on the argparse parser ``g``."""
    g.add_argument("--preset", default=None,
                   help=f"bundle preset: paper (the FNN-SMC), {', '.join(CONTROLLERS.names())} "
                        "(default: every checked-in bundle)")
    g.add_argument("--precision", choices=("double", "float"), default=None,
                   help="default: double for one --preset, both for the checked-in set")
    g.add_argument("--out", required=True, metavar="DIR", help="output directory")
    g.add_argument("--robot", default=None, metavar="ROBOT",
                   help=f"{robot_help()}: one bundle of --controller (default pid) on that arm, closed against "
                        "--scenario (default sine)")
    g.add_argument("--controller", default=None, help="with --robot: the controller (default: pid)")
    g.add_argument("--scenario", default=None, help="with --robot: the scenario main.c closes the loop in "
                                                    "(default: sine)")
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

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``codegen`` arguments: ``preset`` (str or None), ``precision`` (str or None)
        and ``out`` (output directory).

    Every bundle carries ``verification.json`` (the quick closed-loop checks of exactly its
    controller, gains and plant, :func:`fnnsmc_cg.export.verification_record`) and a line in its
    banner; a failed check prints one line on stderr, and with ``--require-verified`` nothing is
    written and the exit code is :data:`~fnnsmc_cg.loop_checks.EXIT_UNVERIFIED`.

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
    robot = getattr(args, "robot", None)
    require = bool(getattr(args, "require_verified", False))
    if robot is None and (getattr(args, "controller", None) or getattr(args, "scenario", None)):
        raise ConfigError("controller/scenario: --controller and --scenario go with --robot; without it use --preset")
    if robot is not None:
        if args.preset is not None:
            raise ConfigError("preset: --preset names a bundle of the paper arm; with --robot use --controller")
        precision = args.precision or "double"
        controller = args.controller or export.ROBOT_CONTROLLER
        bundle = export.build_robot_bundle(robot, controller, args.scenario, precision)
        try:
            _gate(f"{controller} on {Path(str(robot)).name}", bundle, require)
        except _Unverified:
            return EXIT_UNVERIFIED
        paths = bundle.write(Path(args.out))
        print(f"wrote {len(paths)} files of the {controller} bundle for {robot} ({bundle.controller}, {precision}) "
              f"to {args.out}")
        return 0
    if args.preset is None and args.precision is None:
        try:
            paths = export.regenerate(args.out, check=lambda name, b: _gate(name, b, require))
        except _Unverified:
            return EXIT_UNVERIFIED
        print(f"wrote {len(paths)} files of the bundles "
              + ", ".join(f"{p}/{q}" for p, q in export.CHECKED_IN) + f" to {args.out}")
        return 0
    preset = args.preset or "paper"
    precision = args.precision or "double"
    bundle = export.build_bundle(preset, precision)
    try:
        _gate(preset, bundle, require)
    except _Unverified:
        return EXIT_UNVERIFIED
    paths = bundle.write(Path(args.out))
    print(f"wrote {len(paths)} files of the {preset} bundle ({bundle.controller}, {precision}) to {args.out}")
    return 0
