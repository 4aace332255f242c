"""The user's robot in: ``--robot NAME|FILE.toml|FILE.urdf`` and ``robot = ...`` in scenario files.

:func:`resolve_robot` turns what a user writes into a :class:`symbolic.model.robot.RobotModel`: a name
of the :data:`fnnsmc_cg.presets.ROBOTS` registry, a robot description file (TOML, see the README's
"Robot description files") or a URDF file, read by the front ends of :mod:`symbolic.model.robot`.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path

from symbolic.model import robot
from symbolic.errors import ModelError

from fnnsmc_cg.presets import ROBOTS

__all__ = ["ROBOT_SUFFIXES", "resolve_robot", "robot_spec_help"]

#: File suffixes a robot file may have, and what reads it.
ROBOT_SUFFIXES = (".toml", ".urdf")


def robot_spec_help() -> str:
    """One line for ``--robot``'s help: the registered names and the file kinds."""
    return f"robot: {', '.join(ROBOTS.names())}, or a robot file (.toml) or a URDF (.urdf)"


def resolve_robot(spec, *, base_dir=None) -> robot.RobotModel:
    """The robot model a user names.

    Parameters
    ----------
    spec : RobotModel, str or path-like
        A RobotModel is returned as is; a registered name (:data:`fnnsmc_cg.presets.ROBOTS`)
        builds that robot; a path ending in ``.toml`` is a robot description file
        (:func:`symbolic.model.robot.load_robot_file`), one ending in ``.urdf`` a URDF
        (:func:`symbolic.model.robot.from_urdf`).
    base_dir : str or path-like, optional
        Directory a relative path is taken from (a scenario file's own directory); default the
        current directory.

    Returns
    -------
    RobotModel

    Raises
    ------
    ModelError
        Not a registered name nor a path with a known suffix, a missing file, or what the front
        end raises for the file's content (naming the element or key).
    """
    if isinstance(spec, robot.RobotModel):
        return spec
    if not isinstance(spec, (str, os.PathLike)) or str(spec) == "":
        raise ModelError(f"robot: expected a robot name, a .toml robot file or a .urdf file, got {spec!r}")
    text = os.fspath(spec)
    if isinstance(spec, str) and text in ROBOTS:
        return ROBOTS.build(text)
    path = Path(text)
    suffix = path.suffix.lower()
    if suffix not in ROBOT_SUFFIXES:
        raise ModelError(f"robot: expected one of {', '.join(ROBOTS.names())} or a path to a .toml or .urdf file, "
                         f"got {text!r}")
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
    if path.lower().endswith(".toml"):
        return robot.load_robot_file(path)
    return robot.from_urdf(path)
