"""fnnsmc-cg: design, verification and embedded C for the FNN sliding-mode controller of robot arms.

The names a user needs, importable from here (each loads its module on first use, so ``import
fnnsmc_cg`` stays cheap and ``fnnsmc-cg check`` never imports python-control)::

    import fnnsmc_cg as fc
    arm = fc.resolve_robot("ur5")                      # a name, a robot file (.toml) or a URDF
    ctrl = fc.controller_for("fnnsmc", arm)            # default gains from the arm's model
    res = fc.simulate(ctrl, fc.get_scenario("sine", robot="ur5"), duration=2.0)
    print(fc.compute_metrics(res).rms_error)

The layers below it: ``symbolic`` (CasADi models, controllers, machine checks) -> ``codegen``
(C, compiled libraries, the embedded bundle) -> ``fnnsmc_cg`` (presets, scenarios, simulation,
analysis, the paper's report, the CLI ``fnnsmc-cg``).  Calls ``codegen`` and ``symbolic``; never
the other way round.

At import, :func:`_check_layers` makes sure that ``symbolic`` and ``codegen`` are this project's
packages (other PyPI projects use those names; installed beside this one, they overwrite its
files): if not, one line names the other package and what to do.
"""
from __future__ import annotations

import importlib
import importlib.util
import os
import sys


#: The top-level packages of this project besides ``fnnsmc_cg``, each marked by this attribute in its
#: ``__init__.py`` (``__fnnsmc_cg__ = True``).
LAYERS = ("symbolic", "codegen")
_MARKER = "__fnnsmc_cg__"


class PackageClashError(ImportError):
    """``symbolic`` or ``codegen`` is another project's package, not this one's."""


def _owners(name: str) -> list:
    """The installed distributions (other than fnnsmc-cg) that provide the top-level package ``name``."""
    try:
        from importlib.metadata import packages_distributions
    except ImportError:  # pragma: no cover - Python < 3.10
        return []
    return sorted(d for d in packages_distributions().get(name, ()) if d.replace("_", "-").lower() != "fnnsmc-cg")


def _check_layers() -> None:
    """Raise :class:`PackageClashError` (one line) when ``symbolic`` or ``codegen`` is not ours.

    The check reads each package's ``__init__.py`` without importing it (another project's
    ``__init__`` may fail on import or do anything) and looks for this project's marker.
    """
    for name in LAYERS:
        spec = importlib.util.find_spec(name)
        origin = getattr(spec, "origin", None)
        text = ""
        if origin and os.path.isfile(origin):
            with open(origin, encoding="utf-8", errors="replace") as fh:
                text = fh.read()
        if f"{_MARKER} = True" in text:
            continue
        where = origin or (list(spec.submodule_search_locations or ()) if spec else None)
        others = _owners(name)
        who = f"the package {', '.join(repr(o) for o in others)}" if others else "another package"
        found = f"{name!r} at {where}" if spec else f"no package {name!r}"
        fix = (f"pip uninstall {' '.join(others)} && pip install --force-reinstall fnnsmc-cg, or use a virtual "
               "environment without it") if others else "reinstall fnnsmc-cg (pip install --force-reinstall fnnsmc-cg)"
        raise PackageClashError(f"fnnsmc-cg needs its own package {name!r}, but found {found}"
                                f"{', installed by ' + who if spec else ''}: {fix}")


try:
    _check_layers()
except PackageClashError as _err:
    if os.path.basename(sys.argv[0] if sys.argv else "") == "fnnsmc-cg":  # the console script: one line, exit 2
        sys.stderr.write(f"fnnsmc-cg: error: {_err}\n")
        raise SystemExit(2) from None
    raise

from symbolic.version import __version__  # noqa: E402  (after the check: the one version source)

#: public name -> module that defines it (loaded on first access, PEP 562).
_API = {
    # errors
    "ModelError": "symbolic.errors", "ConfigError": "symbolic.errors", "CompilerError": "symbolic.errors",
    # robots
    "resolve_robot": "fnnsmc_cg.robot_formats", "ROBOTS": "fnnsmc_cg.robot_formats",
    "register_format": "fnnsmc_cg.robot_formats", "RobotModel": "symbolic.model.robot",
    # controllers
    "CONTROLLERS": "fnnsmc_cg.presets", "get_controller": "fnnsmc_cg.presets",
    "controller_for": "fnnsmc_cg.presets", "Controller": "symbolic.control.controller",
    # scenarios
    "SCENARIOS": "fnnsmc_cg.scenarios", "get_scenario": "fnnsmc_cg.scenarios", "load_scenario": "fnnsmc_cg.scenarios",
    "Scenario": "fnnsmc_cg.scenarios",
    # simulation and metrics
    "simulate": "fnnsmc_cg.sim.simulate", "SimulationResult": "fnnsmc_cg.sim.simulate",
    "compute_metrics": "fnnsmc_cg.sim.metrics", "Metrics": "fnnsmc_cg.sim.metrics",
    # machine checks
    "run_checks": "fnnsmc_cg.checks", "CheckResult": "symbolic.verify.checkresult",
    # linearisation
    "linearize_loop": "fnnsmc_cg.linearize", "LinearLoop": "fnnsmc_cg.linearize",
    # embedded bundle
    "build_bundle": "fnnsmc_cg.export", "build_robot_bundle": "fnnsmc_cg.export",
    # sweeps
    "SweepSpec": "fnnsmc_cg.sim.sweep", "run_sweep": "fnnsmc_cg.sim.sweep",
}

__all__ = ["__version__", "PackageClashError", *_API]


def __getattr__(name: str):
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'fnnsmc_cg' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list:
    return sorted(set(globals()) | set(_API))
