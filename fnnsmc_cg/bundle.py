"""``fnnsmc-cg codegen``: write the embedded C bundle of a controller preset.

A bundle preset is a controller preset (:func:`fnnsmc_cg.presets.get_controller`) closed against
the ``nominal`` scenario (Section IV.A) in ``main.c``; ``"paper"`` is the paper's controller, the
FNN-SMC.  The checked-in bundles live in ``generated/<preset>/<precision>/`` and are regenerated
byte for byte by::

    fnnsmc-cg codegen --preset paper --precision double --out generated/paper/double

and all of them (after a change of a preset or of the symbolic controller) by
``python -m fnnsmc_cg.bundle [ROOT]`` (default ROOT: ``generated``).
"""
from __future__ import annotations

from pathlib import Path

from codegen.bundle import PRECISIONS, Bundle, bundle_sources
from symbolic.errors import ConfigError, check_choice

from . import presets
from .scenarios import get_scenario
from .simulate import DEFAULT_N_SUB

__all__ = ["BUNDLE_PRESETS", "BUNDLE_SCENARIO", "CHECKED_IN", "preset_controller", "build_bundle", "regenerate",
           "cli_codegen"]

#: Bundle preset -> controller preset.
BUNDLE_PRESETS = {"paper": "fnnsmc", **{name: name for name in presets.CONTROLLER_NAMES}}
#: The scenario main.c closes the loop in.
BUNDLE_SCENARIO = "nominal"
#: The bundles checked in under generated/: (preset, precision).
CHECKED_IN = (("paper", "double"), ("paper", "float"), ("pid", "double"), ("pid", "float"))


def preset_controller(preset: str):
    """The Controller of a bundle preset (one of :data:`BUNDLE_PRESETS`)."""
    check_choice("preset", preset, tuple(BUNDLE_PRESETS), ConfigError)
    return presets.get_controller(BUNDLE_PRESETS[preset])


def build_bundle(preset: str = "paper", precision: str = "double") -> Bundle:
    """The files of the bundle ``preset`` in ``precision`` (nothing written).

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


def regenerate(root="generated") -> list[Path]:
    """Rewrite every checked-in bundle (:data:`CHECKED_IN`) under ``root``; returns the paths written."""
    written = []
    for preset, precision in CHECKED_IN:
        written += build_bundle(preset, precision).write(Path(root) / preset / precision)
    return written


def cli_codegen(args) -> int:
    """``fnnsmc-cg codegen [--preset NAME] [--precision double|float] --out DIR``.

    With neither ``--preset`` nor ``--precision``, every checked-in bundle is written under
    ``DIR/<preset>/<precision>/``, so ``--out DIR`` reproduces ``generated/`` as a whole; with
    either, one bundle (``--preset`` default ``paper``, ``--precision`` default ``double``) is
    written flat into ``DIR``.
    """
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
