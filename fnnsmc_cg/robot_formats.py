"""The user's robot in: ``--robot NAME|FILE`` and ``robot = ...`` in scenario files.

Two registries, one place each to extend:

* :data:`ROBOTS`, the robots every command can name (the paper arm and its variants, the planar
  test arms, the Puma 560 and the robot files shipped under ``symbolic/model/shipped/``);
* :data:`ROBOT_FORMATS`, the robot file formats ``--robot`` reads, by file suffix: ``.toml`` (a
  robot description file, :func:`symbolic.model.toml_file.load_robot_file`) and ``.urdf``
  (:func:`symbolic.model.urdf.from_urdf`, optional extra ``fnnsmc-cg[urdf]``).  A new format is one
  :func:`register_format` call: the CLI help, the error messages and scenario files follow.

:func:`resolve_robot` turns what a user writes into a :class:`symbolic.model.robot.RobotModel`.
"""
from __future__ import annotations

import functools
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

if sys.version_info >= (3, 11):  # pragma: no cover - version switch
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from symbolic import paper_data as paper
from symbolic.errors import ConfigError, ModelError
from symbolic.model import robot
from symbolic.model.toml_file import load_robot_file, shipped_robots

from fnnsmc_cg.registry import Registry

__all__ = ["ROBOTS", "RobotFormat", "ROBOT_FORMATS", "register_format", "unregister_format", "robot_suffixes",
           "is_robot_file", "resolve_robot", "robot_spec_help", "PAPER_ROBOTS", "PLANAR3"]

#: ASSUMPTION: the 3-link planar test arm (masses [kg], lengths [m]); not from the paper.
PLANAR3 = dict(masses=[1.5, 1.0, 0.5], lengths=[0.6, 0.5, 0.3], gravity=(0.0, -9.81))

#: The robots every command can name (``--robot NAME``); each builder takes no argument.
ROBOTS = Registry("model", ModelError)
ROBOTS.register("paper", "paper arm", robot.paper_arm, "the two-link arm of Table I, derived model")
ROBOTS.register("paper_payload", "paper arm +2 kg", lambda: robot.paper_arm(payload=paper.PAYLOAD,
                                                                          name="paper_arm_payload"),
                "the paper arm with 2 kg added to each link (Sec. IV.B)")
ROBOTS.register("paper_printed", "paper arm (printed)", robot.paper_arm_printed,
                "the paper arm with M, C, G exactly as printed (eqs. 30-32)")
ROBOTS.register("planar3", "planar 3-link", lambda: robot.planar_arm(**PLANAR3, name="planar3"),
                "a 3-link planar arm with point masses")
ROBOTS.register("planar3_rod", "planar 3-link (rods)", lambda: robot.planar_arm(**PLANAR3, link="rod",
                                                                               name="planar3_rod"),
                "a 3-link planar arm with uniform rods")
ROBOTS.register("puma560", "Puma 560", robot.puma560, "the Puma 560 (standard DH, Corke's parameters)")

#: The registered names of the paper's arm (the paper presets' gains are for these).
PAPER_ROBOTS = ("paper", "paper_payload", "paper_printed")


def _register_shipped() -> None:
    """The robot files shipped with the toolkit (``symbolic/model/shipped/*.toml``): one entry each, its
    label and description read from the file (the model is built only when asked for)."""
    for name, path in shipped_robots().items():
        with open(path, "rb") as fh:
            head = tomllib.load(fh)
        ROBOTS.register(name, head.get("label", name), lambda path=path: load_robot_file(path),
                        head.get("description", f"robot file {path.name}"))


_register_shipped()


@dataclass(frozen=True)
class RobotFormat:
    """A robot file format that ``--robot FILE`` and a scenario's ``robot = "FILE"`` read.

    Attributes
    ----------
    suffix : str
        The file suffix, lower case with the dot (``".urdf"``); a file is matched case-insensitively.
    label : str
        What the file is, for help texts and messages (``"a URDF"``).
    loader : callable
        ``loader(path) -> RobotModel`` for an existing file's absolute path (a str).  It raises
        :class:`ModelError` naming what is wrong in the file, or ``ImportError`` naming the extra
        it needs.
    extra : str or None
        The optional pip extra the loader needs (``"urdf"``), or None.
    """

    suffix: str
    label: str
    loader: Callable
    extra: str | None = None


#: suffix -> :class:`RobotFormat`, in registration order (see :func:`register_format`).
ROBOT_FORMATS: dict = {}


def register_format(suffix: str, label: str, loader: Callable, *, extra: str | None = None) -> RobotFormat:
    """Add a robot file format: ``--robot FILE<suffix>`` then reads it with ``loader``.

    Parameters
    ----------
    suffix : str
        The file suffix with its dot (``".sdf"``); stored lower case.
    label, loader, extra
        See :class:`RobotFormat`.

    Returns
    -------
    RobotFormat

    Raises
    ------
    ConfigError
        A suffix without a leading dot or with a path separator, a suffix already registered, or a
        loader that is not callable.
    """
    if not isinstance(suffix, str) or not suffix.startswith(".") or len(suffix) < 2 or "/" in suffix \
            or os.sep in suffix:
        raise ConfigError(f"suffix: expected a file suffix such as '.urdf', got {suffix!r}")
    key = suffix.lower()
    if key in ROBOT_FORMATS:
        raise ConfigError(f"suffix: the robot file format {key!r} is already registered")
    if not callable(loader):
        raise ConfigError(f"loader: expected a callable loader(path) -> RobotModel, got {type(loader).__name__}")
    fmt = RobotFormat(key, label, loader, extra)
    ROBOT_FORMATS[key] = fmt
    _load_file.cache_clear()
    return fmt


def unregister_format(suffix: str) -> None:
    """Remove a registered robot file format (for tests and plug-ins that add one for a while).

    Raises
    ------
    ConfigError
        ``suffix`` is not registered.
    """
    key = suffix.lower() if isinstance(suffix, str) else suffix
    if key not in ROBOT_FORMATS:
        raise ConfigError(f"suffix: no robot file format {suffix!r} is registered "
                          f"(registered: {', '.join(ROBOT_FORMATS)})")
    del ROBOT_FORMATS[key]
    _load_file.cache_clear()


def _urdf(path: str):
    from symbolic.model.urdf import from_urdf   # the parser (yourdfpy, trimesh) only when a URDF is read

    return from_urdf(path)


def robot_suffixes() -> tuple:
    """The registered robot file suffixes (``(".toml", ".urdf")``)."""
    return tuple(ROBOT_FORMATS)


def is_robot_file(spec) -> bool:
    """Whether ``spec`` (a str or path) ends in a registered robot file suffix."""
    return isinstance(spec, (str, os.PathLike)) and Path(os.fspath(spec)).suffix.lower() in ROBOT_FORMATS


def _formats_text() -> str:
    """``"a robot file (.toml) or a URDF (.urdf)"`` from :data:`ROBOT_FORMATS`."""
    items = [f"{f.label} ({f.suffix})" for f in ROBOT_FORMATS.values()]
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def robot_spec_help() -> str:
    """One line for ``--robot``'s help: the registered names and the file formats."""
    names = ROBOTS.names()
    return f"{', '.join(names[:-1])} or {names[-1]}, {_formats_text()}"


def resolve_robot(spec, *, base_dir=None) -> robot.RobotModel:
    """The robot model a user names.

    Parameters
    ----------
    spec : RobotModel, str or path-like
        A RobotModel is returned as is; a registered name (:data:`ROBOTS`) builds that robot; a
        path ending in a registered suffix (:data:`ROBOT_FORMATS`) is read by that format's loader.
    base_dir : str or path-like, optional
        Directory a relative path is taken from (a scenario file's own directory); default the
        current directory.

    Returns
    -------
    RobotModel

    Raises
    ------
    ModelError
        Not a registered name nor a path with a registered suffix, a missing file, or what the
        format's loader raises for the file's content (naming the element or key).
    ImportError
        The format's optional extra is not installed (the message names it).
    """
    if isinstance(spec, robot.RobotModel):
        return spec
    if not isinstance(spec, (str, os.PathLike)) or str(spec) == "":
        raise ModelError(f"robot: expected a robot name or a {' or '.join(ROBOT_FORMATS)} file, got {spec!r}")
    text = os.fspath(spec)
    if isinstance(spec, str) and text in ROBOTS:
        return ROBOTS.build(text)
    path = Path(text)
    if not is_robot_file(path):
        raise ModelError(f"robot: expected one of {', '.join(ROBOTS.names())} or a path to a "
                         f"{' or '.join(ROBOT_FORMATS)} file, got {text!r}")
    if base_dir is not None and not path.is_absolute():
        path = Path(base_dir) / path
    if not path.is_file():
        raise ModelError(f"robot: the file {str(path)!r} does not exist (or is not a file)")
    st = path.stat()
    return _load_file(str(path.resolve()), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=16)
def _load_file(path: str, mtime_ns: int, size: int) -> robot.RobotModel:
    """Read a robot file once per content version (models are immutable; the key has the file's
    modification time and size, so an edited file is read again)."""
    return ROBOT_FORMATS[Path(path).suffix.lower()].loader(path)


register_format(".toml", "a robot file", load_robot_file)
register_format(".urdf", "a URDF", _urdf, extra="urdf")
