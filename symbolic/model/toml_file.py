"""Robot description files (TOML): a DH table or a chain, masses, inertias, friction, limits.

A file holds either ``[[dh]]`` rows (one per joint, :class:`~symbolic.model.robot.DHLink` fields) or
``[[joint]]`` rows (one per joint, the :class:`~symbolic.model.chain.SerialChain` form: origin, axis and
the body it carries), never both::

    name = "ur5"                       # C name of the model (required)
    label = "UR5"                      # optional, for reports
    description = "..."                # optional
    gravity = [0.0, 0.0, -9.81]        # [m/s^2] in the base frame (default)
    convention = "standard"            # DH only: "standard" | "modified"
    base = { xyz = [0, 0, 0], rpy = [0, 0, 0] }   # optional world -> base [m, rad]
    tool = { xyz = [0, 0, 0.1], rpy = [0, 0, 0] } # optional flange in the last link's frame

    [friction]                         # optional: model and tanh width (levels are per joint)
    model = "sign"                     # "sign" | "tanh" | "none"
    width = 0.01                       # [rad/s], tanh model

    [[dh]]
    joint = "revolute"                 # | "prismatic"
    d = 0.089159                       # [m]
    a = 0.0                            # [m]
    alpha = 1.5707963267948966         # [rad]
    offset = 0.0                       # [rad] (revolute) or [m] (prismatic)
    theta = 0.0                        # prismatic: fixed angle [rad]
    mass = 3.7                         # [kg]
    com = [0.0, -0.02561, 0.00193]     # [m], link frame
    inertia = [0.0103, 0.0067, 0.0103] # [kg m^2] about the COM: [Ixx, Iyy, Izz] or a 3x3 table
    motor_inertia = 0.0                # Jm [kg m^2]; Jm G^2 adds to M[i, i]
    gear_ratio = 1.0                   # G
    coulomb = 0.0                      # [N m] (prismatic: [N])
    viscous = 0.0                      # [N m s/rad]
    q_min = -6.2832                    # limits, optional, all or none per key across the joints
    q_max = 6.2832
    qdot_max = 3.15
    tau_max = 150.0

    [[joint]]                          # the chain form instead of [[dh]]
    name = "shoulder_pan"
    type = "revolute"                  # | "prismatic"
    xyz = [0, 0, 0.089159]             # origin in the previous body's frame [m]
    rpy = [0, 0, 0]                    # [rad]
    axis = [0, 0, 1]
    armature = 0.0                     # reflected rotor inertia [kg m^2]
    mass = 3.7
    com = [0, 0, 0]
    inertia = [[0.0103, 0, 0], [0, 0.0103, 0], [0, 0, 0.0067]]
    # coulomb, viscous, q_min, q_max, qdot_max, tau_max as in [[dh]]

A file may instead name a URDF and add, per joint by name, what a URDF cannot carry (the armature
or the motor inertia and gear ratio, friction, limits); then it has no ``[[dh]]`` nor ``[[joint]]``
rows (:data:`URDF_KEYS`, :data:`URDF_JOINT_KEYS`)::

    name = "z1_geared"                 # optional here (default: the URDF's robot name)
    urdf = "z1_description/urdf/z1.urdf"   # relative to this file's directory
    root = "link00"                    # optional: the chain's base link (default: the tree's root)
    tip = "link06"                     # optional: its tip link (joints beyond it are locked)
    gravity = [0.0, 0.0, -9.81]        # optional, in the root link's frame
    [friction]                         # optional: model and tanh width, as above
    model = "tanh"
    [joints.joint1]                    # by the URDF joint's name; every key optional
    armature = 0.01                    # reflected rotor inertia [kg m^2] added to M[i, i], or
    # motor_inertia = 2e-5             # Jm [kg m^2] with
    # gear_ratio = 50.0                # G: Jm G^2 on M[i, i] (as a [[dh]] row's; not with armature)
    coulomb = 0.5                      # [N m]: replaces the URDF's <dynamics friction>
    viscous = 0.1                      # [N m s/rad]: replaces its <dynamics damping>
    q_min = -2.6                       # replace the URDF's <limit> (lower, upper, velocity, effort)
    q_max = 2.6
    qdot_max = 3.1
    tau_max = 30.0

Every unknown or malformed key raises a :class:`~symbolic.errors.ModelError` naming the file and
the key (``ur5.toml: dh[2].mass: expected values >= 0, got -1.0``).  Every number except the limits
(``q_min`` ... ``tau_max``, which need only be finite) must have a magnitude of at most
:data:`~symbolic.model.chain.MODEL_BOUND` (1e6 in the SI units above), else the key is named
(``dh[0].mass: expected |value| <= 1e+06 kg, got 1e+200``).  Angles are radians; a twist beyond
2 pi warns (:class:`~symbolic.model.chain.RobotModelWarning`: likely degrees).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from symbolic.model import robot as _robot
from symbolic.model.chain import Body, Joint, SerialChain, check_model_value, transform
from symbolic.errors import ModelError, check_c_name, check_choice, check_scalar, check_vector

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["MAX_FILE_BYTES", "ROBOTS_DIR", "TOP_KEYS", "DH_KEYS", "JOINT_KEYS", "URDF_KEYS", "URDF_JOINT_KEYS",
           "shipped_robots", "load_robot_file", "read_robot_file"]

#: The folder of the robot files shipped with the toolkit (package data).
ROBOTS_DIR = Path(__file__).resolve().parent / "shipped"

#: Keys of the top-level table.
TOP_KEYS = ("name", "label", "description", "gravity", "convention", "base", "tool", "friction", "dh", "joint",
            "urdf", "root", "tip", "joints")
#: Keys of a file on top of a URDF (``urdf = "..."``).
URDF_KEYS = ("name", "label", "description", "gravity", "friction", "urdf", "root", "tip", "joints")
#: Keys of a ``[joints.<name>]`` table of a file on top of a URDF.
URDF_JOINT_KEYS = ("armature", "motor_inertia", "gear_ratio", "coulomb", "viscous", "q_min", "q_max", "qdot_max",
                   "tau_max")
_COMMON_ROW = ("mass", "com", "inertia", "coulomb", "viscous", "q_min", "q_max", "qdot_max", "tau_max")
#: Keys of a ``[[dh]]`` row.
DH_KEYS = ("joint", "d", "a", "alpha", "offset", "theta", "motor_inertia", "gear_ratio") + _COMMON_ROW
#: Keys of a ``[[joint]]`` row.
JOINT_KEYS = ("name", "type", "xyz", "rpy", "axis", "armature", "body") + _COMMON_ROW
_LIMIT_KEYS = ("q_min", "q_max", "qdot_max", "tau_max")
#: Largest robot file read [bytes] (the shipped 7-joint panda.toml is 3.3 KB; also stops ``/dev/zero``).
MAX_FILE_BYTES = 1_000_000


def shipped_robots() -> dict:
    """The robot files shipped under ``symbolic/model/shipped/``, by name (the file stem).

    Returns
    -------
    dict of str to pathlib.Path
        E.g. ``{"panda": .../panda.toml, "scara": ..., "ur5": ...}``, sorted by name.
    """
    return {p.stem: p for p in sorted(ROBOTS_DIR.glob("*.toml"))}


def _unknown(where: str, table: dict, allowed) -> None:
    bad = [k for k in table if k not in allowed]
    if bad:
        raise ModelError(f"{where}{bad[0]}: unknown key (expected one of {', '.join(allowed)})")


def _pose(where: str, value) -> np.ndarray:
    if not isinstance(value, dict):
        raise ModelError(f"{where}: expected a table {{ xyz = [x, y, z], rpy = [r, p, y] }}, got "
                         f"{type(value).__name__}")
    _unknown(f"{where}.", value, ("xyz", "rpy"))
    return transform(_xyz_rpy(where, value, "xyz", "m"), _xyz_rpy(where, value, "rpy", "rad"))


def _xyz_rpy(where: str, table: dict, key: str, unit: str) -> np.ndarray:
    """``table[key]`` (default zeros): three finite numbers of magnitude at most MODEL_BOUND."""
    return check_model_value(f"{where}.{key}", check_vector(f"{where}.{key}", table.get(key, (0.0, 0.0, 0.0)), 3), unit)


def _limits(where: str, rows: list) -> dict:
    out = {}
    for key in _LIMIT_KEYS:
        have = [key in r for r in rows]
        if any(have) and not all(have):
            missing = [i for i, h in enumerate(have) if not h]
            raise ModelError(f"{where}[{missing[0]}].{key}: missing (give {key} for every joint or for none)")
        if all(have):
            out[key] = tuple(r[key] for r in rows)
    return out


def read_robot_file(path) -> dict:
    """Parse and check a robot file without building the model.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.toml`` file.

    Returns
    -------
    dict
        ``{"name", "label", "description", "chain" (SerialChain), "friction" (mapping or None),
        "limits" (mapping), "parameters" (mapping), "dh" (list of DHLink or None)}``.

    Raises
    ------
    ModelError
        Unreadable file, larger than :data:`MAX_FILE_BYTES`, not UTF-8, invalid TOML (also nested too
        deeply for the parser), or any unknown, malformed or out-of-range key (named).
    """
    p = Path(os.fspath(path))
    tag = p.name
    try:
        with open(p, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise ModelError(f"path: could not read the robot file {str(p)!r}: {err.strerror}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ModelError(f"path: expected a robot file of at most {MAX_FILE_BYTES} bytes, got a larger one {str(p)!r}")
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as err:
        raise ModelError(f"{tag}: not valid TOML: not UTF-8 text ({err.reason} at byte {err.start})") from None
    except tomllib.TOMLDecodeError as err:
        raise ModelError(f"{tag}: not valid TOML: {err}") from None
    except RecursionError:              # tomllib parses nested arrays and inline tables recursively
        raise ModelError(f"{tag}: not valid TOML for a robot file: arrays or tables nested too deeply") from None
    try:
        return _read_urdf(data, tag, p.parent) if isinstance(data, dict) and "urdf" in data else _read(data, tag)
    except ModelError as err:
        msg = str(err)
        raise ModelError(msg if msg.startswith(f"{tag}: ") else f"{tag}: {msg}") from None


def _read(data: dict, tag: str) -> dict:
    _unknown("", data, TOP_KEYS)
    for key in ("root", "tip", "joints"):
        if key in data:
            raise ModelError(f"{key}: only with urdf = \"FILE.urdf\" (a file on top of a URDF)")
    if "name" not in data:
        raise ModelError("name: missing (the model's C name, e.g. name = \"my_arm\")")
    name = check_c_name("name", data["name"], ModelError)
    for key in ("label", "description"):
        if key in data and not isinstance(data[key], str):
            raise ModelError(f"{key}: expected a string, got {type(data[key]).__name__}")
    gravity = tuple(float(g) for g in check_model_value(
        "gravity", check_vector("gravity", data.get("gravity", (0.0, 0.0, -9.81)), 3), "m/s^2"))
    base = _pose("base", data["base"]) if "base" in data else None
    tool = _pose("tool", data["tool"]) if "tool" in data else None
    fr_table = data.get("friction", {})
    if not isinstance(fr_table, dict):
        raise ModelError(f"friction: expected a table with model and width, got {type(fr_table).__name__}")
    _unknown("friction.", fr_table, ("model", "width"))
    if "model" in fr_table:
        check_choice("friction.model", fr_table["model"], ("sign", "tanh", "none"), ModelError)
    has_dh, has_joint = "dh" in data, "joint" in data
    if has_dh == has_joint:
        raise ModelError("dh: expected either [[dh]] rows (a DH table) or [[joint]] rows (a chain), "
                         + ("got both" if has_dh else "got neither"))
    key = "dh" if has_dh else "joint"
    rows = data[key]
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise ModelError(f"{key}: expected an array of tables [[{key}]], one per joint")
    for i, r in enumerate(rows):
        _unknown(f"{key}[{i}].", r, DH_KEYS if has_dh else JOINT_KEYS)
    for i, r in enumerate(rows):
        for k, unit in (("coulomb", "N m"), ("viscous", "N m s/rad")):
            if k in r:
                check_model_value(f"{key}[{i}].{k}", check_scalar(f"{key}[{i}].{k}", r[k], ModelError, "nonnegative"),
                                  unit)
        for k in ("q_min", "q_max"):
            if k in r:
                check_scalar(f"{key}[{i}].{k}", r[k], ModelError)
        for k in ("qdot_max", "tau_max"):
            if k in r:
                check_scalar(f"{key}[{i}].{k}", r[k], ModelError, "positive")
        if "q_min" in r and "q_max" in r and not r["q_min"] <= r["q_max"]:
            raise ModelError(f"{key}[{i}].q_min: expected q_min <= q_max, got {r['q_min']} > {r['q_max']}")
    limits = _limits(key, rows)
    coulomb = tuple(float(r.get("coulomb", 0.0)) for r in rows)
    viscous = tuple(float(r.get("viscous", 0.0)) for r in rows)
    dh_links = None
    if has_dh:
        convention = data.get("convention", "standard")
        check_choice("convention", convention, _robot.DH_CONVENTIONS, ModelError)
        dh_links = []
        for i, r in enumerate(rows):
            kw = {k: r[k] for k in ("d", "a", "alpha", "offset", "joint", "theta", "motor_inertia", "gear_ratio",
                                    "com", "inertia") if k in r}
            kw.setdefault("d", 0.0)
            kw.setdefault("a", 0.0)
            kw.setdefault("alpha", 0.0)
            try:
                dh_links.append(_robot.DHLink(mass=r.get("mass", 0.0), **kw))
            except ModelError as err:
                raise ModelError(f"dh[{i}].{str(err).removeprefix('DHLink.')}") from None
        chain = _robot.dh_chain(dh_links, gravity, convention=convention, base=base, tool=tool, name=name)
    else:
        convention = None
        if "convention" in data:
            raise ModelError("convention: only for [[dh]] tables (a [[joint]] chain has explicit origins)")
        joints, bodies = [], []
        for i, r in enumerate(rows):
            where = f"joint[{i}]"
            jname = r.get("name", f"joint{i + 1}")
            if not isinstance(jname, str) or not jname:
                raise ModelError(f"{where}.name: expected a non-empty string, got {jname!r}")
            jtype = r.get("type", "revolute")
            check_choice(f"{where}.type", jtype, ("revolute", "prismatic"), ModelError)
            origin = transform(_xyz_rpy(where, r, "xyz", "m"), _xyz_rpy(where, r, "rpy", "rad"))
            try:
                joints.append(Joint(jname, jtype, origin, r.get("axis", (0.0, 0.0, 1.0)),
                                    armature=r.get("armature", 0.0)))
                bodies.append(Body(r.get("body", f"body{i + 1}"), r.get("mass", 0.0), r.get("com", (0.0, 0.0, 0.0)),
                                   r.get("inertia", np.zeros((3, 3)))))
            except ModelError as err:
                msg = str(err)
                for prefix in (f"joint {jname}: ", f"body {r.get('body', f'body{i + 1}')}: "):
                    msg = msg.removeprefix(prefix)
                raise ModelError(f"{where}.{msg}") from None
        chain = SerialChain(tuple(joints), tuple(bodies), gravity, base=np.eye(4) if base is None else base,
                            tool=np.eye(4) if tool is None else tool, name=name)
    friction = None
    if any(c != 0 for c in coulomb) or any(v != 0 for v in viscous) or fr_table:
        friction = {"coulomb": coulomb, "viscous": viscous, "model": fr_table.get("model", "sign")}
        if "width" in fr_table:
            friction["width"] = fr_table["width"]
    params = {"robot_file": tag, "label": data.get("label", name), "joints": chain.joint_types,
              "gravity": gravity}
    if convention is not None:
        params["convention"] = convention
        params["links"] = tuple(dh_links)
    return {"name": name, "label": data.get("label", name), "description": data.get("description", ""),
            "chain": chain, "friction": friction, "limits": limits, "parameters": params, "dh": dh_links}


def _read_urdf(data: dict, tag: str, base_dir: Path) -> dict:
    """A robot file on top of a URDF (module docstring): the URDF's chain from ``root`` to ``tip``
    with the ``[joints.<name>]`` additions."""
    import dataclasses

    from symbolic.model.urdf import urdf_chain   # the URDF parser (optional extra) only when a file names a URDF

    _unknown("", data, URDF_KEYS)
    urdf = data["urdf"]
    if not isinstance(urdf, str) or not urdf.lower().endswith(".urdf"):
        raise ModelError(f"urdf: expected the path of a .urdf file (relative to the robot file), got {urdf!r}")
    path = Path(urdf) if Path(urdf).is_absolute() else base_dir / urdf
    if not path.is_file():
        raise ModelError(f"urdf: the file {str(path)!r} does not exist (or is not a file)")
    for key in ("root", "tip", "label", "description"):
        if key in data and (not isinstance(data[key], str) or not data[key]):
            raise ModelError(f"{key}: expected a non-empty string, got {data[key]!r}")
    name = check_c_name("name", data["name"], ModelError) if "name" in data else None
    gravity = tuple(float(g) for g in check_model_value(
        "gravity", check_vector("gravity", data.get("gravity", (0.0, 0.0, -9.81)), 3), "m/s^2"))
    fr_table = data.get("friction", {})
    if not isinstance(fr_table, dict):
        raise ModelError(f"friction: expected a table with model and width, got {type(fr_table).__name__}")
    _unknown("friction.", fr_table, ("model", "width"))
    if "model" in fr_table:
        check_choice("friction.model", fr_table["model"], ("sign", "tanh", "none"), ModelError)
    chain, urdf_friction = urdf_chain(path, root=data.get("root"), tip=data.get("tip"), gravity=gravity, name=name)
    names = [j.name for j in chain.joints]
    table = data.get("joints", {})
    if not isinstance(table, dict) or not all(isinstance(v, dict) for v in table.values()):
        raise ModelError("joints: expected tables [joints.<joint name>], one per joint it changes")
    for jname in table:
        if jname not in names:
            raise ModelError(f"joints.{jname}: not a controlled joint of the URDF's chain (from root to tip: "
                             f"{', '.join(names)})")
    coulomb = list(urdf_friction["coulomb"]) if urdf_friction else [0.0] * chain.n
    viscous = list(urdf_friction["viscous"]) if urdf_friction else [0.0] * chain.n
    joints = list(chain.joints)
    for i, joint in enumerate(chain.joints):
        r = table.get(joint.name, {})
        where = f"joints.{joint.name}"
        _unknown(f"{where}.", r, URDF_JOINT_KEYS)
        vals = {}
        for k, unit, kind in (("armature", "kg m^2", "nonnegative"), ("motor_inertia", "kg m^2", "nonnegative"),
                              ("gear_ratio", "", None), ("coulomb", "N m", "nonnegative"),
                              ("viscous", "N m s/rad", "nonnegative")):
            if k in r:
                v = check_scalar(f"{where}.{k}", r[k], ModelError, kind) if kind else check_scalar(f"{where}.{k}", r[k],
                                                                                                   ModelError)
                vals[k] = float(check_model_value(f"{where}.{k}", v, unit))
        for k in ("q_min", "q_max"):
            if k in r:
                vals[k] = float(check_scalar(f"{where}.{k}", r[k], ModelError))
        for k in ("qdot_max", "tau_max"):
            if k in r:
                vals[k] = float(check_scalar(f"{where}.{k}", r[k], ModelError, "positive"))
        if "armature" in vals and ("motor_inertia" in vals or "gear_ratio" in vals):
            raise ModelError(f"{where}.armature: give either armature or motor_inertia with gear_ratio, not both")
        if "gear_ratio" in vals and "motor_inertia" not in vals:
            raise ModelError(f"{where}.gear_ratio: goes with motor_inertia (the reflected inertia is Jm G^2)")
        change = {}
        if "armature" in vals:
            change["armature"] = vals["armature"]
        elif "motor_inertia" in vals:   # Jm G^2, as a [[dh]] row's (symbolic.model.robot.DHLink.armature)
            change["armature"] = vals["motor_inertia"] * vals.get("gear_ratio", 1.0) ** 2
        for k, field in (("q_min", "lower"), ("q_max", "upper"), ("qdot_max", "velocity"), ("tau_max", "effort")):
            if k in vals:
                change[field] = vals[k]
        lo, hi = change.get("lower", joint.lower), change.get("upper", joint.upper)
        if lo is not None and hi is not None and not lo <= hi:
            raise ModelError(f"{where}.q_min: expected q_min <= q_max, got {lo} > {hi}")
        try:
            joints[i] = dataclasses.replace(joint, **change) if change else joint
        except ModelError as err:
            raise ModelError(f"{where}: {err}") from None
        coulomb[i] = vals.get("coulomb", coulomb[i])
        viscous[i] = vals.get("viscous", viscous[i])
    chain = dataclasses.replace(chain, joints=tuple(joints))
    friction = None
    if any(coulomb) or any(viscous) or fr_table:
        friction = {"coulomb": tuple(coulomb), "viscous": tuple(viscous), "model": fr_table.get("model", "sign")}
        if "width" in fr_table:
            friction["width"] = fr_table["width"]
    name = chain.name if name is None else name
    params = {"robot_file": tag, "urdf": str(path), "root": data.get("root"), "tip": data.get("tip"),
              "label": data.get("label", name), "joints": chain.joint_types, "joint_names": tuple(names),
              "gravity": gravity, "armature": tuple(j.armature for j in joints)}
    return {"name": name, "label": data.get("label", name), "description": data.get("description", ""),
            "chain": chain, "friction": friction, "limits": {}, "parameters": params, "dh": None}


def load_robot_file(path, *, name: str | None = None) -> "_robot.RobotModel":
    """The RobotModel of a robot description file (TOML, format in the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.toml`` file; a shipped robot's name (:func:`shipped_robots`) is not accepted here
        (use ``shipped_robots()[name]``).
    name : str, optional
        Override of the file's ``name`` (the Function-name prefix).

    Returns
    -------
    RobotModel
        ``kind="derived"``, ``model.chain`` set, limits from the rows, ``parameters["label"]``.

    Raises
    ------
    ModelError
        Unreadable file, invalid TOML, any unknown or malformed key (named with the file), or a
        model whose M(q) is not positive definite.
    """
    spec = read_robot_file(path)
    tag = Path(os.fspath(path)).name
    try:
        return _robot.from_chain(spec["chain"], friction=spec["friction"], name=name or spec["name"],
                                 parameters=spec["parameters"], limits=spec["limits"])
    except ModelError as err:
        raise ModelError(f"{tag}: {err}") from None
