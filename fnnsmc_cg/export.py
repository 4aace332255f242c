"""``fnnsmc-cg codegen``: write the embedded C bundle of a controller preset.

A bundle preset is a controller preset (:func:`fnnsmc_cg.presets.get_controller`) closed against
the ``nominal`` scenario (Section IV.A) in ``main.c``; ``"paper"`` is the paper's controller, the
FNN-SMC.  The checked-in bundles live in ``generated/<preset>/<precision>/`` and are regenerated
byte for byte by::

    fnnsmc-cg codegen --preset paper --precision double --out generated/paper/double

and all of them (after a change of a preset or of the symbolic controller) by
``python -m fnnsmc_cg.export [ROOT]`` (default ROOT: ``generated``).
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from codegen.bundle import PRECISIONS, Bundle, bundle_sources
from symbolic.errors import ConfigError, check_choice

from fnnsmc_cg import presets
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import DEFAULT_N_SUB

__all__ = ["BUNDLE_PRESETS", "BUNDLE_SCENARIO", "ROBOT_SCENARIO", "ROBOT_CONTROLLER", "CHECKED_IN",
           "preset_controller", "build_bundle", "build_robot_bundle", "regenerate", "add_arguments", "cli_codegen"]

class _BundlePresets(Mapping):
    """``{"paper": "fnnsmc", <name>: <name> for every public controller}``, read from the registry at
    every use (so a controller registered after import is a bundle preset too)."""

    def _table(self) -> dict:
        return {"paper": "fnnsmc", **{name: name for name in presets.CONTROLLER_NAMES}}

    def __getitem__(self, key):
        return self._table()[key]

    def __iter__(self):
        return iter(self._table())

    def __len__(self) -> int:
        return len(self._table())

    def __repr__(self) -> str:
        return f"BUNDLE_PRESETS({self._table()!r})"


#: Bundle preset -> controller preset: ``paper`` (the FNN-SMC) and every public controller of
#: :data:`fnnsmc_cg.presets.CONTROLLERS` (a live view).
BUNDLE_PRESETS = _BundlePresets()
#: The scenario main.c closes the loop in.
BUNDLE_SCENARIO = "nominal"
#: With ``--robot``: the default scenario of main.c (any arm) and the default controller.
ROBOT_SCENARIO = "sine"
ROBOT_CONTROLLER = "pid"
#: The bundles checked in under generated/: (preset, precision).
CHECKED_IN = (("paper", "double"), ("paper", "float"), ("pid", "double"), ("pid", "float"))


def preset_controller(preset: str):
    """The Controller of a bundle preset (one of :data:`BUNDLE_PRESETS`).

    Parameters
    ----------
    preset : str
        A key of :data:`BUNDLE_PRESETS`: ``"paper"`` (the FNN-SMC of Section III, control law
        (17) with the adaptive laws (22)) or a controller preset name.

    Returns
    -------
    Controller
        The preset's controller, from :func:`fnnsmc_cg.presets.get_controller`.

    Raises
    ------
    ConfigError
        Unknown preset.
    """
    check_choice("preset", preset, tuple(BUNDLE_PRESETS), ConfigError)
    return presets.get_controller(BUNDLE_PRESETS[preset])


def build_bundle(preset: str = "paper", precision: str = "double") -> Bundle:
    """The files of the bundle ``preset`` in ``precision`` (nothing written).

    The loop of ``main.c`` is the :data:`BUNDLE_SCENARIO` scenario (Section IV.A: the plant (1)
    with De of eq. (29)), sampled with :data:`fnnsmc_cg.sim.simulate.DEFAULT_N_SUB` RK4 sub-steps.

    Parameters
    ----------
    preset : str
        A key of :data:`BUNDLE_PRESETS` (default ``"paper"``).
    precision : {"double", "float"}
        ``casadi_real`` of the generated C (default ``"double"``).

    Returns
    -------
    codegen.bundle.Bundle
        The file names and contents.

    Raises
    ------
    ConfigError
        Unknown preset or precision.
    """
    check_choice("precision", precision, PRECISIONS, ConfigError)
    controller = preset_controller(preset)
    sc = get_scenario(BUNDLE_SCENARIO)
    return bundle_sources(controller, sc.plant(), sc.reference_function(), sc.disturbance_function(),
                          q0=sc.q0, qdot0=sc.qdot0, duration=sc.duration, n_sub=DEFAULT_N_SUB,
                          precision=precision, scenario=sc.name,
                          origin=f"fnnsmc-cg codegen --preset {preset} --precision {precision}")


def build_robot_bundle(robot, controller: str = ROBOT_CONTROLLER, scenario: str | None = None,
                       precision: str = "double") -> Bundle:
    """The bundle of a controller for the user's arm (nothing written): the controller (default
    gains from the model unless the arm is the paper's, :func:`fnnsmc_cg.presets.controller_for`),
    the plant, and ``main.c`` closing the loop in ``scenario`` in C alone.

    Parameters
    ----------
    robot : str, path-like or RobotModel
        The arm (:func:`fnnsmc_cg.robot_formats.resolve_robot`).
    controller : str
        A controller of :data:`fnnsmc_cg.presets.CONTROLLERS` that has a rule for any arm.
    scenario : str or path-like, optional
        The loop of ``main.c`` (default :data:`ROBOT_SCENARIO`).
    precision : {"double", "float"}
        ``casadi_real`` of the generated C.

    Returns
    -------
    codegen.bundle.Bundle

    Raises
    ------
    ConfigError, ModelError
        Unknown controller/precision/scenario, an arm that cannot be built or whose joint count the
        scenario does not have.
    """
    check_choice("precision", precision, PRECISIONS, ConfigError)
    sc = get_scenario(ROBOT_SCENARIO if scenario is None else scenario, robot=robot)
    ctrl = presets.controller_for(controller, robot)
    origin = f"fnnsmc-cg codegen --robot {sc.robot_name} --controller {controller} --scenario {sc.name}"
    return bundle_sources(ctrl, sc.plant(), sc.reference_function(), sc.disturbance_function(),
                          q0=sc.q0, qdot0=sc.qdot0, duration=sc.duration, n_sub=DEFAULT_N_SUB,
                          precision=precision, scenario=sc.name, origin=f"{origin} --precision {precision}")


def regenerate(root="generated") -> list[Path]:
    """Rewrite every checked-in bundle (:data:`CHECKED_IN`) under ``root``; returns the paths written.

    Parameters
    ----------
    root : str or path-like
        Directory holding ``<preset>/<precision>/`` (default ``"generated"``, relative to the
        current directory); created if needed.

    Returns
    -------
    list of pathlib.Path
        Every file written, bundle after bundle in the order of :data:`CHECKED_IN`.

    Raises
    ------
    ConfigError
        A bundle directory under ``root`` exists as a file, or ``root`` cannot be written (then
        nothing of the bundles is left: the write is atomic, :meth:`codegen.bundle.Bundle.write`).
    """
    files = {}
    for preset, precision in CHECKED_IN:  # all built before anything is written: one atomic write
        bundle = build_bundle(preset, precision)
        files.update({f"{preset}/{precision}/{name}": text for name, text in bundle.files.items()})
    return Bundle(controller="*", precision="*", files=files).write(root)


def add_arguments(g) -> None:
    """Declare the options of ``fnnsmc-cg codegen`` on the argparse parser ``g``."""
    from fnnsmc_cg.cli import robot_help
    from fnnsmc_cg.presets import CONTROLLERS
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


def cli_codegen(args) -> int:
    """``fnnsmc-cg codegen [--preset NAME | --robot ROBOT [--controller C] [--scenario S]] [--precision P] --out DIR``.

    With neither ``--preset`` nor ``--precision`` nor ``--robot``, every checked-in bundle is
    written under ``DIR/<preset>/<precision>/``, so ``--out DIR`` reproduces ``generated/`` as a
    whole; with ``--preset`` or ``--precision``, one bundle (``--preset`` default ``paper``,
    ``--precision`` default ``double``) is written flat into ``DIR``; with ``--robot``, the bundle of
    :func:`build_robot_bundle` (``--controller`` default :data:`ROBOT_CONTROLLER`, ``--scenario``
    default :data:`ROBOT_SCENARIO`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``codegen`` arguments: ``preset`` (str or None), ``precision`` (str or None)
        and ``out`` (output directory).

    Returns
    -------
    int
        Exit code 0 (a one-line summary of the files written goes to stdout).

    Raises
    ------
    ConfigError
        Unknown preset, controller, scenario or precision, ``--out`` is a file, ``--preset`` with
        ``--robot``, or ``--controller``/``--scenario`` without it.
    ModelError
        A robot that cannot be built.
    """
    robot = getattr(args, "robot", None)
    if robot is None and (getattr(args, "controller", None) or getattr(args, "scenario", None)):
        raise ConfigError("controller/scenario: --controller and --scenario go with --robot; without it use --preset")
    if robot is not None:
        if args.preset is not None:
            raise ConfigError("preset: --preset names a bundle of the paper arm; with --robot use --controller")
        precision = args.precision or "double"
        controller = args.controller or ROBOT_CONTROLLER
        bundle = build_robot_bundle(robot, controller, args.scenario, precision)
        paths = bundle.write(Path(args.out))
        print(f"wrote {len(paths)} files of the {controller} bundle for {robot} ({bundle.controller}, {precision}) "
              f"to {args.out}")
        return 0
    if args.preset is None and args.precision is None:
        paths = regenerate(args.out)
        print(f"wrote {len(paths)} files of the bundles "
              + ", ".join(f"{p}/{q}" for p, q in CHECKED_IN) + f" to {args.out}")
        return 0
    preset = args.preset or "paper"
    precision = args.precision or "double"
    bundle = build_bundle(preset, precision)
    paths = bundle.write(Path(args.out))
    print(f"wrote {len(paths)} files of the {preset} bundle ({bundle.controller}, {precision}) to {args.out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    import sys

    paths = regenerate(sys.argv[1] if len(sys.argv) > 1 else "generated")
    print(f"wrote {len(paths)} files")
