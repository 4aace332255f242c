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

import dataclasses
from collections.abc import Mapping
from pathlib import Path

from codegen.bundle import PRECISIONS, Bundle, bundle_sources
from symbolic.errors import ConfigError, check_c_name, check_choice

from fnnsmc_cg import loop_checks, presets
from fnnsmc_cg.sim.effects import scenario_controller
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import DEFAULT_N_SUB

__all__ = ["BUNDLE_PRESETS", "BUNDLE_SCENARIO", "ROBOT_SCENARIO", "ROBOT_CONTROLLER", "CHECKED_IN",
           "VERIFICATION_FILE", "preset_controller", "build_bundle", "build_robot_bundle", "verification_record",
           "bundle_verification", "bundle_failures", "regenerate", "with_sample_time", "with_params"]

#: The bundle's verification record: the quick closed-loop checks of exactly its controller, gains,
#: plant and scenario, with the hash that ties them (:func:`verification_record`).
VERIFICATION_FILE = "verification.json"
#: Significant digits of the figures in :data:`VERIFICATION_FILE` (the bundle regenerates byte for
#: byte where the last bits of an eigenvalue differ between LAPACK builds).
VERIFICATION_DIGITS = 6


def _rounded(x):
    if isinstance(x, float):
        return float(f"{x:.{VERIFICATION_DIGITS}g}") if x == x and abs(x) != float("inf") else x
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_rounded(v) for v in x]
    return x


def verification_record(controller, scenario, n_sub: int) -> tuple:
    """The quick closed-loop checks of a bundle (:func:`fnnsmc_cg.loop_checks.cached_loop_checks`).

    Parameters
    ----------
    controller : Controller
        The bundle's controller (its default parameters ``p0``: what ``<name>_params_default`` sets).
    scenario : Scenario
        The loop of ``main.c`` (its plant and reference).
    n_sub : int
        RK4 sub-steps of ``main.c``.

    Returns
    -------
    tuple
        ``(text, banner)``: the JSON text of :data:`VERIFICATION_FILE` (figures to
        :data:`VERIFICATION_DIGITS` digits) and the banner's line
        (:func:`fnnsmc_cg.loop_checks.banner_line`).
    """
    from symbolic.jsonable import dumps

    from symbolic.errors import ModelError

    try:
        results, key, _ = loop_checks.cached_loop_checks(controller, scenario, n_sub=n_sub)
    except (ConfigError, ModelError) as err:   # the checks cannot run for this controller: say so in the record
        why = str(err).splitlines()[0].replace("*/", "* /")
        key = loop_checks.verification_key(controller, scenario.plant(), scenario, None, n_sub)
        doc = {"key": key, "controller": controller.name, "error": why, "held": [], "failed": ["not run"],
               "all_hold": False, "results": []}
        return dumps(doc, indent=2) + "\n", f"Verification {key[:16]}: the closed-loop checks could not run."
    doc = loop_checks.verification_doc(results, key, controller=controller, plant=scenario.plant(), scenario=scenario)
    doc["checks"] = "quick closed-loop checks (fnnsmc_cg.loop_checks, quick=True) of the default parameters"
    return dumps(_rounded(doc), indent=2) + "\n", loop_checks.banner_line(results, key)


def bundle_verification(bundle: Bundle) -> dict | None:
    """The verification record a bundle carries (None without one).

    Parameters
    ----------
    bundle : codegen.bundle.Bundle
        A bundle built by :func:`build_bundle` or :func:`build_robot_bundle` (its ``files`` are read).

    Returns
    -------
    dict or None
        The parsed :data:`VERIFICATION_FILE` (``key``, ``held``, ``failed``, ``all_hold``, ``results``).
    """
    import json

    text = bundle.files.get(VERIFICATION_FILE)
    return None if text is None else json.loads(text)


def bundle_failures(bundle: Bundle) -> list:
    """The names of the checks in a bundle's verification record that do not hold.

    Parameters
    ----------
    bundle : codegen.bundle.Bundle
        A bundle built by :func:`build_bundle` or :func:`build_robot_bundle` (its ``files`` are read).

    Returns
    -------
    list of str
        Empty when every check held; ``["verification.json missing"]`` without a record.
    """
    doc = bundle_verification(bundle)
    if doc is None:
        return [f"{VERIFICATION_FILE} missing"]
    return list(doc.get("failed", []))


def _with_record(bundle: Bundle, text: str) -> Bundle:
    return Bundle(controller=bundle.controller, precision=bundle.precision,
                  files={**bundle.files, VERIFICATION_FILE: text})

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


def with_sample_time(controller, Ts):
    """``controller`` with another sample time: its run-time parameter ``Ts`` (and ``controller.Ts``)
    set, the same step Function (nothing rebuilt; the gains stay).

    The path of ``--Ts`` where a Controller must carry the sample time itself (a bundle's default
    parameters and ``main.c``'s RK4 step, the linearised loop); a simulation passes the same vector
    as ``params`` instead (:meth:`~symbolic.control.controller.Controller.param_vector`).

    Parameters
    ----------
    controller : Controller
        It must have the run-time parameter ``"Ts"``.
    Ts : float or None
        [s]; None: ``controller`` unchanged.

    Returns
    -------
    Controller
        A copy with ``Ts``, its default parameter vector ``p0`` and ``params["Ts"]`` set to ``Ts``
        (``controller`` itself when ``Ts`` is None).

    Raises
    ------
    ConfigError
        No parameter ``Ts``, or a value the controller refuses (range, cross-entry constraints).
    """
    if Ts is None:
        return controller
    if not controller.has_params or "Ts" not in controller.param_names:
        raise ConfigError(f"Ts: the controller {controller.name!r} has no run-time parameter Ts")
    p0 = controller.param_vector(Ts=Ts)
    params = dict(controller.params)
    if "Ts" in params:
        params["Ts"] = float(Ts)
    return dataclasses.replace(controller, Ts=float(Ts), p0=p0, params=params)


def with_params(controller, params):
    """``controller`` with the run-time parameter vector ``params`` as its defaults ``p0`` (and
    ``controller.Ts`` its entry ``Ts``): the same step Function, nothing rebuilt (``--params``).

    Parameters
    ----------
    controller : Controller
        A controller with run-time parameters (:attr:`~symbolic.control.controller.Controller.param_names`).
    params : array_like or None
        The full parameter vector, in the order of ``controller.param_names`` and in each entry's unit;
        checked against the ranges; None: ``controller`` unchanged.

    Returns
    -------
    Controller
        A copy whose ``p0`` is ``params`` (and whose ``Ts`` is ``params``' entry ``Ts`` when it has
        one, :func:`with_sample_time`); ``controller`` itself when ``params`` is None.

    Raises
    ------
    ConfigError
        ``params`` of the wrong shape or outside the ranges.
    """
    if params is None:
        return controller
    p0 = controller.check_params(params)
    if "Ts" not in controller.param_names:
        return dataclasses.replace(controller, p0=p0)
    return with_sample_time(dataclasses.replace(controller, p0=p0), float(p0[controller.param_names.index("Ts")]))


def _file_params(controller, path, name: str, robot):
    """``controller`` with the parameters of the file ``path`` (``--params``; None: unchanged)."""
    if path is None:
        return controller
    from fnnsmc_cg.params_file import design_model, read_params
    return with_params(controller, read_params(path, controller, name, design_model(robot)))


def _origin_options(Ts, n_sub, params=None, prefix=None) -> str:
    """`` --params p.toml --Ts 0.002 --n-sub 3 --prefix arm0`` for a bundle's banner (empty for the defaults)."""
    return (("" if params is None else f" --params {Path(params).name}") + ("" if Ts is None else f" --Ts {Ts:g}")
            + ("" if n_sub is None else f" --n-sub {n_sub}") + ("" if prefix is None else f" --prefix {prefix}"))


def build_bundle(preset: str = "paper", precision: str = "double", *, Ts: float | None = None,
                 n_sub: int | None = None, params=None, prefix: str | None = None) -> Bundle:
    """The files of the bundle ``preset`` in ``precision`` (nothing written).

    The loop of ``main.c`` is the :data:`BUNDLE_SCENARIO` scenario (Section IV.A: the plant (1)
    with De of eq. (29)), sampled with :data:`fnnsmc_cg.sim.simulate.DEFAULT_N_SUB` RK4 sub-steps.

    Parameters
    ----------
    preset : str
        A key of :data:`BUNDLE_PRESETS` (default ``"paper"``).
    precision : {"double", "float"}
        ``casadi_real`` of the generated C (default ``"double"``).
    Ts : float, optional
        The default run-time sample time [s] (:func:`with_sample_time`); it overrides the file's.
    n_sub : int, optional
        ``main.c``'s plant sub-steps.
    params : path-like, optional
        A parameter file (:mod:`fnnsmc_cg.params_file`) for this controller on the paper arm: its
        values become ``<name>_params_default`` (:func:`with_params`) and the verified parameters.
    prefix : str, optional
        The C symbol prefix of the API and the controller's file names (``<prefix>_step``,
        ``<prefix>.h``; a C identifier); None: the controller's name.

    Returns
    -------
    codegen.bundle.Bundle
        The file names and contents, :data:`VERIFICATION_FILE` among them (its line in every banner).

    Raises
    ------
    ConfigError
        Unknown preset or precision, a prefix that is not a C identifier.
    """
    check_choice("precision", precision, PRECISIONS, ConfigError)
    if prefix is not None:
        check_c_name("prefix", prefix, ConfigError)
    controller = with_sample_time(_file_params(preset_controller(preset), params, BUNDLE_PRESETS[preset], "paper"), Ts)
    sc = get_scenario(BUNDLE_SCENARIO)
    n_sub = DEFAULT_N_SUB if n_sub is None else n_sub
    record, line = verification_record(controller, sc, n_sub)
    return _with_record(bundle_sources(controller, sc.plant(), sc.reference_function(), sc.disturbance_function(),
                                       q0=sc.q0, qdot0=sc.qdot0, duration=sc.duration, n_sub=n_sub,
                                       precision=precision, scenario=sc.name,
                                       origin=f"fnnsmc-cg codegen --preset {preset} --precision {precision}"
                                              + _origin_options(Ts, n_sub if n_sub != DEFAULT_N_SUB else None, params,
                                                                prefix),
                                       verification=line, prefix=prefix), record)


def build_robot_bundle(robot, controller: str = ROBOT_CONTROLLER, scenario: str | None = None,
                       precision: str = "double", *, Ts: float | None = None, n_sub: int | None = None,
                       params=None, prefix: str | None = None) -> Bundle:
    """The bundle of a controller for the user's arm (nothing written): the controller (default
    gains from the model unless the arm is the paper's, :func:`fnnsmc_cg.presets.controller_for`),
    the plant, and ``main.c`` closing the loop in ``scenario`` in C alone.

    Parameters
    ----------
    robot : str, path-like, RobotSpec or RobotModel
        The arm (:func:`fnnsmc_cg.robot_formats.resolve_robot`; a RobotSpec carries a URDF's root and tip).
    controller : str
        A controller of :data:`fnnsmc_cg.presets.CONTROLLERS` that has a rule for any arm.
    scenario : str or path-like, optional
        The loop of ``main.c`` (default :data:`ROBOT_SCENARIO`).
    precision : {"double", "float"}
        ``casadi_real`` of the generated C.
    Ts, n_sub, params
        As :func:`build_bundle` (``params``: a file for ``controller`` on ``robot``).
    prefix : str, optional
        The C symbol prefix of the API and the controller's file names (a C identifier); None: the
        controller's name.

    Returns
    -------
    codegen.bundle.Bundle
        The file names and contents (:func:`codegen.bundle.bundle_sources`: controller, plant,
        ``main.c``, Makefile, ...), :data:`VERIFICATION_FILE` among them (its line in every banner).

    Raises
    ------
    ConfigError, ModelError
        Unknown controller/precision/scenario, an arm that cannot be built or whose joint count the
        scenario does not have; a prefix that is not a C identifier.
    """
    check_choice("precision", precision, PRECISIONS, ConfigError)
    if prefix is not None:
        check_c_name("prefix", prefix, ConfigError)
    sc = get_scenario(ROBOT_SCENARIO if scenario is None else scenario, robot=robot)
    # the velocity estimator of the scenario's [sensing] runs in the bundle's step too
    from fnnsmc_cg.params_file import build_options
    build = {} if params is None else build_options(params, controller, robot)
    ctrl = with_sample_time(_file_params(scenario_controller(presets.controller_for(controller, robot, **build), sc), params,
                                         controller, robot), Ts)
    origin = f"fnnsmc-cg codegen --robot {sc.robot_name} --controller {controller} --scenario {sc.name}"
    n_sub = DEFAULT_N_SUB if n_sub is None else n_sub
    record, line = verification_record(ctrl, sc, n_sub)
    return _with_record(bundle_sources(ctrl, sc.plant(), sc.reference_function(), sc.disturbance_function(),
                                       q0=sc.q0, qdot0=sc.qdot0, duration=sc.duration, n_sub=n_sub,
                                       precision=precision, scenario=sc.name,
                                       origin=f"{origin} --precision {precision}"
                                              + _origin_options(Ts, n_sub if n_sub != DEFAULT_N_SUB else None, params,
                                                                prefix),
                                       verification=line, prefix=prefix), record)


def regenerate(root="generated", *, check=None) -> list[Path]:
    """Rewrite every checked-in bundle (:data:`CHECKED_IN`) under ``root``; returns the paths written.

    Parameters
    ----------
    root : str or path-like
        Directory holding ``<preset>/<precision>/`` (default ``"generated"``, relative to the
        current directory); created if needed.
    check : callable, optional
        ``check(name, bundle)`` for each bundle after all are built and before anything is written
        (it may raise to stop the write, e.g. ``codegen --require-verified``).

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
        if check is not None:
            check(f"{preset}/{precision}", bundle)
        files.update({f"{preset}/{precision}/{name}": text for name, text in bundle.files.items()})
    return Bundle(controller="*", precision="*", files=files).write(root)


if __name__ == "__main__":  # pragma: no cover
    import sys

    paths = regenerate(sys.argv[1] if len(sys.argv) > 1 else "generated")
    print(f"wrote {len(paths)} files")
