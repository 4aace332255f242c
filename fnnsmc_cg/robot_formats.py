"""The user's robot in: ``--robot NAME|FILE`` and ``robot = ...`` in scenario files.

Two registries, one place each to extend:

* :data:`ROBOTS`, the robots every command can name (the paper arm and its variants, the planar
  test arms, the Puma 560 and the robot files shipped under ``symbolic/model/shipped/``);
* :data:`ROBOT_FORMATS`, the robot file formats ``--robot`` reads, by file suffix: ``.toml`` (a
  robot description file, :func:`symbolic.model.toml_file.load_robot_file`) and ``.urdf``
  (:func:`symbolic.model.urdf.from_urdf`, optional: :data:`symbolic.model.urdf.URDF_EXTRA`).  A new format is one
  :func:`register_format` call: the CLI help, the error messages and scenario files follow.

:func:`resolve_robot` turns what a user writes into a :class:`symbolic.model.robot.RobotModel`;
a :class:`RobotSpec` is what the user wrote (a name, or a file with the loader options ``root`` and
``tip`` of a URDF), as plain data: :func:`robot_spec_of` gives back the spec a model was resolved
from, so a scenario can write its robot again (``Scenario.to_toml``).  :func:`joint_labels` is the
one way every command names the controlled joints: ``"1 (shoulder_pan)"`` (numbered from 1, with the
joint's name from the robot description when it has one).
"""
from __future__ import annotations

import functools
import os
import sys
import weakref
from dataclasses import dataclass
from collections.abc import Mapping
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
           "is_robot_file", "resolve_robot", "robot_spec_help", "PAPER_ROBOTS", "PLANAR3", "RobotSpec",
           "LOADER_OPTIONS", "robot_spec_of", "joint_names", "joint_labels", "joints_line"]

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
    options : tuple of str
        The loader options (of :data:`LOADER_OPTIONS`) the loader takes as keywords
        (``loader(path, root=..., tip=...)``); ``()``: none (giving one is an error naming it).
    """

    suffix: str
    label: str
    loader: Callable
    extra: str | None = None
    options: tuple = ()


#: The loader options a robot spec can carry (:class:`RobotSpec`): the URDF's base link and tip link.
LOADER_OPTIONS = ("root", "tip")


@dataclass(frozen=True)
class RobotSpec:
    """What a user wrote to name a robot file, with its loader options, as plain (picklable) data.

    Attributes
    ----------
    source : str
        The robot file's path (absolute once resolved by :func:`resolve_robot`).
    root, tip : str or None
        The loader options of a format that takes them (a URDF's base and tip link); None: the
        loader's default.
    """

    source: str
    root: str | None = None
    tip: str | None = None

    def __post_init__(self):
        if not isinstance(self.source, (str, os.PathLike)) or os.fspath(self.source) == "":
            raise ModelError(f"robot: expected a robot file path, got {self.source!r}")
        object.__setattr__(self, "source", os.fspath(self.source))
        for key in LOADER_OPTIONS:
            value = getattr(self, key)
            if value is not None and (not isinstance(value, str) or not value.strip()):
                raise ModelError(f"{key}: expected a link name (a non-empty string), got {value!r}")

    @property
    def options(self) -> dict:
        """``{option: value}`` of the options given (not None)."""
        return {k: getattr(self, k) for k in LOADER_OPTIONS if getattr(self, k) is not None}

    def to_toml_value(self):
        """The value of a scenario file's ``robot`` key: the path, or ``{file, root, tip}`` with options."""
        return {"file": self.source, **self.options} if self.options else self.source

    def __str__(self) -> str:
        opts = "".join(f" --{k} {v}" for k, v in self.options.items())
        return f"{self.source}{opts}"


#: suffix -> :class:`RobotFormat`, in registration order (see :func:`register_format`).
ROBOT_FORMATS: dict = {}


def register_format(suffix: str, label: str, loader: Callable, *, extra: str | None = None,
                    options=()) -> RobotFormat:
    """Add a robot file format: ``--robot FILE<suffix>`` then reads it with ``loader``.

    Parameters
    ----------
    suffix : str
        The file suffix with its dot (``".sdf"``); stored lower case.
    label, loader, extra, options
        See :class:`RobotFormat` (``options``: the names of :data:`LOADER_OPTIONS` the loader takes).

    Returns
    -------
    RobotFormat
        The registered format (also in :data:`ROBOT_FORMATS`).

    Raises
    ------
    ConfigError
        A suffix without a leading dot or with a path separator, a suffix already registered, a
        loader that is not callable, or an option not in :data:`LOADER_OPTIONS`.
    """
    if not isinstance(suffix, str) or not suffix.startswith(".") or len(suffix) < 2 or "/" in suffix \
            or os.sep in suffix:
        raise ConfigError(f"suffix: expected a file suffix such as '.urdf', got {suffix!r}")
    key = suffix.lower()
    if key in ROBOT_FORMATS:
        raise ConfigError(f"suffix: the robot file format {key!r} is already registered")
    if not callable(loader):
        raise ConfigError(f"loader: expected a callable loader(path) -> RobotModel, got {type(loader).__name__}")
    options = tuple(options)
    bad = [o for o in options if o not in LOADER_OPTIONS]
    if bad:
        raise ConfigError(f"options: expected loader options among {', '.join(LOADER_OPTIONS)}, got {bad[0]!r}")
    fmt = RobotFormat(key, label, loader, extra, options)
    ROBOT_FORMATS[key] = fmt
    _load_file.cache_clear()
    return fmt


def unregister_format(suffix: str) -> None:
    """Remove a registered robot file format (for tests and plug-ins that add one for a while).

    Parameters
    ----------
    suffix : str
        The file suffix with its dot (``".sdf"``), any case.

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


def _urdf(path: str, *, root: str | None = None, tip: str | None = None):
    from symbolic.model.urdf import from_urdf   # the parser (yourdfpy, trimesh) only when a URDF is read

    return from_urdf(path, root=root, tip=tip)


def robot_suffixes() -> tuple:
    """The registered robot file suffixes (``(".toml", ".urdf")``)."""
    return tuple(ROBOT_FORMATS)


def is_robot_file(spec) -> bool:
    """Whether ``spec`` (a str or path) ends in a registered robot file suffix.

    Parameters
    ----------
    spec : object
        What was given as a robot (a name, a path, a model, ...).

    Returns
    -------
    bool
        True for a str or path-like whose suffix is in :data:`ROBOT_FORMATS` (any case).
    """
    return isinstance(spec, (str, os.PathLike)) and Path(os.fspath(spec)).suffix.lower() in ROBOT_FORMATS


def _formats_text() -> str:
    """``"a robot file (.toml) or a URDF (.urdf)"`` from :data:`ROBOT_FORMATS`."""
    items = [f"{f.label} ({f.suffix})" for f in ROBOT_FORMATS.values()]
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def robot_spec_help() -> str:
    """One line for ``--robot``'s help: the registered names and the file formats."""
    names = ROBOTS.names()
    return f"{', '.join(names[:-1])} or {names[-1]}, {_formats_text()}"


def resolve_robot(spec, *, base_dir=None, root: str | None = None, tip: str | None = None) -> robot.RobotModel:
    """The robot model a user names.

    Parameters
    ----------
    spec : RobotModel, RobotSpec, str or path-like
        A RobotModel is returned as is; a registered name (:data:`ROBOTS`) builds that robot; a
        path ending in a registered suffix (:data:`ROBOT_FORMATS`), or a :class:`RobotSpec`, is read
        by that format's loader (with the spec's options).
    base_dir : str or path-like, optional
        Directory a relative path is taken from (a scenario file's own directory); default the
        current directory.
    root, tip : str, optional
        Loader options (``--root``/``--tip``: a URDF's base and tip link); they override a
        RobotSpec's.  Only for a format that takes them (:attr:`RobotFormat.options`).

    Returns
    -------
    RobotModel
        The same object for the same spec and unchanged file (models are immutable);
        :func:`robot_spec_of` gives back the spec.

    Raises
    ------
    ModelError
        Not a registered name nor a path with a registered suffix, a missing file, a loader option
        for a robot or format that takes none (naming the option), or what the format's loader
        raises for the file's content (naming the element, key or option: ``tip: expected a link
        below root ...``).
    ImportError
        The format's optional extra is not installed (the message names it).
    """
    opts = {k: v for k, v in (("root", root), ("tip", tip)) if v is not None}
    if isinstance(spec, robot.RobotModel):
        if opts:
            raise ModelError(f"{next(iter(opts))}: a robot given as a model takes no loader options")
        return spec
    if isinstance(spec, RobotSpec):
        opts = spec.options | opts
        spec = spec.source
    if not isinstance(spec, (str, os.PathLike)) or str(spec) == "":
        raise ModelError(f"robot: expected a robot name or a {' or '.join(ROBOT_FORMATS)} file, got {spec!r}")
    RobotSpec("x", **opts)          # the options' types, before any work
    text = os.fspath(spec)
    if isinstance(spec, str) and text in ROBOTS:
        if opts:
            raise ModelError(f"{next(iter(opts))}: the registered robot {text!r} takes no --{next(iter(opts))} "
                             f"(it is for a robot file whose format takes it: "
                             f"{', '.join(f.suffix for f in ROBOT_FORMATS.values() if f.options) or 'none'})")
        return _build_named(text, ROBOTS.get(text))
    path = Path(text)
    if not is_robot_file(path):
        raise ModelError(f"robot: expected one of {', '.join(ROBOTS.names())} or a path to a "
                         f"{' or '.join(ROBOT_FORMATS)} file, got {text!r}")
    fmt = ROBOT_FORMATS[path.suffix.lower()]
    for key in opts:
        if key not in fmt.options:
            raise ModelError(f"{key}: {fmt.label} ({fmt.suffix}) takes no --{key}; it is for "
                             f"{', '.join(f.label + ' (' + f.suffix + ')' for f in ROBOT_FORMATS.values() if key in f.options) or 'no format'}"
                             + (" (a robot file names its URDF's root and tip itself)" if fmt.suffix == ".toml" else ""))
    if base_dir is not None and not path.is_absolute():
        path = Path(base_dir) / path
    if not path.is_file():
        raise ModelError(f"robot: the file {str(path)!r} does not exist (or is not a file)")
    st = path.stat()
    full = str(path.resolve())
    return _load_file(full, st.st_mtime_ns, st.st_size, tuple(sorted(opts.items())))


#: model -> the spec it was resolved from (a registered name or a RobotSpec); see :func:`robot_spec_of`.
_SOURCES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def robot_spec_of(model):
    """The spec ``model`` was resolved from by :func:`resolve_robot`, or None (a model built in code).

    Parameters
    ----------
    model : RobotModel
        A model (resolved by :func:`resolve_robot`, or built in code).

    Returns
    -------
    str, RobotSpec or None
        A registered name, or a :class:`RobotSpec` with the file's absolute path and its options.
    """
    try:
        return _SOURCES.get(model)
    except TypeError:          # not weak-referenceable: not a model of ours
        return None


@functools.lru_cache(maxsize=32)
def _build_named(name: str, entry) -> robot.RobotModel:
    """A registered robot, built once per registry entry (a name registered again is built again)."""
    model = entry.builder()
    _SOURCES[model] = name
    return model


@functools.lru_cache(maxsize=16)
def _load_file(path: str, mtime_ns: int, size: int, options: tuple = ()) -> robot.RobotModel:
    """Read a robot file once per content version and options (models are immutable; the key has the
    file's modification time and size, so an edited file is read again)."""
    model = ROBOT_FORMATS[Path(path).suffix.lower()].loader(path, **dict(options))
    _SOURCES[model] = RobotSpec(path, **dict(options))
    return model


def joint_names(model) -> tuple:
    """The controlled joints' names: from the robot description (``model.parameters["joint_names"]``
    or its chain), else ``q1``, ..., ``qn``.

    Parameters
    ----------
    model : RobotModel
        The arm (its ``parameters`` and chain give the names).

    Returns
    -------
    tuple of str, length ``model.n``
        One name per controlled joint.
    """
    params = getattr(model, "parameters", None)
    names = params.get("joint_names") if isinstance(params, Mapping) else None
    if names is None and getattr(model, "chain", None) is not None:
        names = tuple(j.name for j in model.chain.joints)
    if names is None or len(names) != model.n:
        names = tuple(f"q{i + 1}" for i in range(model.n))
    return tuple(str(x) for x in names)


def joint_labels(model) -> tuple:
    """The joints as every output labels them: ``"1 (shoulder_pan)"``, numbered from 1 (the paper's
    ``q1, q2``; the tables' ``joint 1`` columns) with the name from the robot description
    (:func:`joint_names`; ``q1`` when it has none).  Signal names keep the vector index of the C
    arrays and the CSV columns: joint 1 is ``tau[0]``.

    Parameters
    ----------
    model : RobotModel
        The arm (its ``parameters`` and chain give the names).

    Returns
    -------
    tuple of str, length ``model.n``
        One label per controlled joint, ``"<number> (<name>)"``.
    """
    return tuple(f"{i + 1} ({name})" for i, name in enumerate(joint_names(model)))


def joints_line(model) -> str:
    """The one line every command prints about the controlled joints.

    For example ``"z1: 6 controlled joints: 1 (joint1), 2 (joint2), ..."``.

    Parameters
    ----------
    model : RobotModel
        The arm.

    Returns
    -------
    str
        The model's name, its joint count and :func:`joint_labels`.
    """
    return f"{model.name}: {model.n} controlled joint{'s' if model.n != 1 else ''}: {', '.join(joint_labels(model))}"


register_format(".toml", "a robot file", load_robot_file)
register_format(".urdf", "a URDF", _urdf, extra="urdf", options=LOADER_OPTIONS)
