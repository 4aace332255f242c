"""``fnnsmc-cg codegen``: write the embedded C bundle of a controller preset.

A bundle preset is a controller preset (:func:`fnnsmc_cg.presets.get_controller`) closed against
the ``nominal`` scenario (Section IV.A) in ``main.c``; ``"paper"`` is the paper's controller, the
FNN-SMC.  The checked-in bundles live in ``generated/<preset>/<precision>/`` and are regenerated
byte for byte by::

    fnnsmc-cg codegen --preset paper --precision double --out generated/paper/double

and all of them (after a change of a preset or of the symbolic controller) by
``python -m fnnsmc_cg.export [ROOT]`` (default ROOT: ``generated``).

The command's options and handler are :mod:`fnnsmc_cg.cli.codegen`; this module is the library.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from codegen.bundle import PRECISIONS, Bundle, bundle_sources
from symbolic.errors import ConfigError, check_choice

from fnnsmc_cg import presets
from fnnsmc_cg.sim.effects import scenario_controller
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import DEFAULT_N_SUB

__all__ = ["BUNDLE_PRESETS", "BUNDLE_SCENARIO", "ROBOT_SCENARIO", "ROBOT_CONTROLLER", "CHECKED_IN",
           "preset_controller", "build_bundle", "build_robot_bundle", "regenerate"]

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
    # the velocity estimator of the scenario's [sensing] runs in the bundle's step too
    ctrl = scenario_controller(presets.controller_for(controller, robot), sc)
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


if __name__ == "__main__":  # pragma: no cover
    import sys

    paths = regenerate(sys.argv[1] if len(sys.argv) > 1 else "generated")
    print(f"wrote {len(paths)} files")
