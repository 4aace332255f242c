"""A run-time parameter set as data: the TOML file of ``--params FILE`` (write, read, check).

The file names the robot and controller it is for and the SHA-256 of the robot's model, and holds
every run-time parameter group (:meth:`~symbolic.control.controller.Controller.param_groups`) with
its value (a list for a per-joint group), its unit and its meaning::

    [for]
    controller = "fnnsmc"            # the registry name (fnnsmc_cg.presets.CONTROLLERS)
    kind = "fnnsmc"
    robot = "paper_arm"              # the model's name
    joints = ["joint1", "joint2"]
    model_sha256 = "..."             # model_hash(): forward and inverse dynamics, serialised
    format = 2                       # FORMAT (absent: 1)

    [params.Kp]
    value = [60.0, 60.0]
    unit = "N m s/rad"
    meaning = "gain on s in eq. (17)"

Reading (:func:`read_params`) refuses, in one line naming ``--params``, a file for another
controller, kind, robot, joint list or model hash, an unknown key or parameter, a unit that is not
the controller's, a value of the wrong length, or one outside its range
(:meth:`~symbolic.control.controller.Controller.param_vector`), a format it cannot read, or a
format-1 file whose controller has changed since (:data:`FORMAT`).  A parameter the file does not
list keeps the controller's default (``p0``): a file may hold only the gains a user changed.

A file written by ``fnnsmc-cg tune`` also has the tables ``[tune]`` (objective, constraints,
method, what each start reached) and ``[verification]`` (the verdicts of the checks run on exactly
these values: :data:`RECORD_TABLES`); reading accepts them (each must be a table) and leaves their
content to the reader (:func:`read_record`), so a tuned file is accepted by every ``--params``.
"""
from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np

from fnnsmc_cg.tuning import FRICTION_FF
from symbolic.control.fnnsmc import COMPENSATIONS
from symbolic.errors import ConfigError
from symbolic.outputs import atomic_open

if sys.version_info >= (3, 11):  # pragma: no cover - version switch
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["file_controller", "build_options", "build_choices", "design_model", "model_hash", "params_text", "write_params", "read_overrides", "read_params",
           "read_record", "toml_table", "params_sha256", "FOR_KEYS", "PARAM_KEYS", "RECORD_TABLES", "BUILD_KEYS",
           "BUILD_OPTIONS", "FRICTION_FEEDFORWARD", "FRICTION_FEEDFORWARD_KINDS", "COMPENSATION", "COMPENSATION_KINDS", "FORMAT"]

#: The keys of the file's ``[for]`` table (all required).
FOR_KEYS = ("controller", "kind", "robot", "joints", "model_sha256")
#: Optional ``[for]`` keys that say how the controller was built (``fnnsmc-cg tune
#: --friction-feedforward``, ``--compensation``): the commands that read the file build the same
#: controller (:func:`build_options`); each is written only when it is not the default (:data:`BUILD_OPTIONS`).
BUILD_KEYS = ("friction_feedforward", "compensation")
#: The values of ``for.friction_feedforward`` (``"rule"``, the default, is never written): the
#: builder's choices, :data:`fnnsmc_cg.tuning.FRICTION_FF`.
FRICTION_FEEDFORWARD = FRICTION_FF
#: The controllers whose rule builder takes ``friction_ff``.
FRICTION_FEEDFORWARD_KINDS = ("ct", "fnnsmc")
#: The values of ``for.compensation``: the FNN-SMC / SMC law's model compensation (eq. 17 as printed,
#: ``"paper"``, the default, never written; or the full nominal compensation): the builder's
#: :data:`symbolic.control.fnnsmc.COMPENSATIONS`.
COMPENSATION = COMPENSATIONS
#: The controllers whose builder takes ``compensation`` (on every arm, the paper's presets included).
COMPENSATION_KINDS = ("fnnsmc", "smc")
#: Per :data:`BUILD_KEYS` entry: ``(builder keyword, which is also the Controller.params key; default;
#: the values; the controllers that have the choice; whether the paper arm's presets have it)``.
BUILD_OPTIONS = {"friction_feedforward": ("friction_ff", "rule", FRICTION_FEEDFORWARD, FRICTION_FEEDFORWARD_KINDS, False),
                 "compensation": ("compensation", "paper", COMPENSATION, COMPENSATION_KINDS, True)}
#: The file format, ``for.format`` (written in every file; a file without it is format 1).  Format 2
#: began when the rule's friction feed-forward moved to the desired velocity on arms with friction
#: (``friction_at = "reference"``): a format-1 file for such a controller, without
#: ``for.friction_feedforward``, was tuned on the measured velocity and is refused in one line
#: (add ``friction_feedforward = "measured"`` to keep that controller, or ``format = 2`` to load its
#: values into the new one), instead of loading silently into another law.
FORMAT = 2
#: The keys of a ``[params.<group>]`` table (``value`` required; ``unit`` and ``meaning`` checked when given).
PARAM_KEYS = ("value", "unit", "meaning")
#: Tables a file may carry besides ``[for]`` and ``[params.*]``: the record of how the values were
#: made (``tune``) and the checks run on them (``verification``).
RECORD_TABLES = ("tune", "verification")


def design_model(robot):
    """The model a controller for ``robot`` is designed for: the paper arm for None and every name of
    :data:`~fnnsmc_cg.robot_formats.PAPER_ROBOTS` (its presets are for the paper arm; a payload is a
    plant variation), else the robot itself (:func:`~fnnsmc_cg.robot_formats.resolve_robot`).

    Parameters
    ----------
    robot : str, path-like, RobotSpec, RobotModel or None
        The arm as given to ``--robot``.

    Returns
    -------
    RobotModel
        The model whose hash a parameter file carries.
    """
    from fnnsmc_cg.robot_formats import PAPER_ROBOTS, resolve_robot
    if robot is None or (isinstance(robot, str) and robot in PAPER_ROBOTS):
        robot = "paper"
    return resolve_robot(robot)


def model_hash(model) -> str:
    """SHA-256 of a RobotModel: its forward and inverse dynamics Functions serialised (friction and
    payload included), each length-prefixed as :func:`fnnsmc_cg.loop_checks.verification_key` does.

    Parameters
    ----------
    model : RobotModel
        The arm.

    Returns
    -------
    str
        64 hex digits; the same in every process for the same model.
    """
    h = hashlib.sha256()
    for part in (model.forward.serialize(), model.inverse.serialize()):
        data = part if isinstance(part, bytes) else str(part).encode()
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


def _target(controller, controller_name: str, model) -> dict:
    """The ``[for]`` table of ``controller`` (registry name ``controller_name``) on ``model``.

    Parameters
    ----------
    controller : Controller
        The controller.
    controller_name : str
        Its registry name.
    model : RobotModel
        The arm.

    Returns
    -------
    dict
        The keys of :data:`FOR_KEYS`.
    """
    from fnnsmc_cg.robot_formats import joint_names
    return {"controller": str(controller_name), "kind": str(controller.kind), "robot": str(model.name),
            "joints": [str(j) for j in joint_names(model)], "model_sha256": model_hash(model)}


def _number(v: float) -> str:
    """A float as TOML (``inf``, ``-inf``; ``repr`` round-trips every finite double).

    Parameters
    ----------
    v : float
        The number.

    Returns
    -------
    str
        Its TOML text.
    """
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(float(v))


def _string(s: str) -> str:
    """A TOML basic string (JSON's escapes are TOML's: quotes, backslashes, control characters).

    Parameters
    ----------
    s : str
        The text.

    Returns
    -------
    str
        Quoted and escaped.
    """
    return json.dumps(str(s), ensure_ascii=False)


def _value(v) -> str:
    """A TOML value: string, bool, int, float, a list of them or of tables (inline tables).

    Parameters
    ----------
    v : object
        The value (None: the string ``"none"``; anything else: its ``str``).

    Returns
    -------
    str
        Its TOML text.
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if math.isnan(float(v)):
            return "nan"
        return _number(float(v))
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items() if x is not None) + "}"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if v is None:
        return _string("none")
    return _string(str(v))


def _key(k: str) -> str:
    """A TOML key: bare when it can be, else quoted.

    Parameters
    ----------
    k : str
        The key.

    Returns
    -------
    str
        Its TOML text.
    """
    k = str(k)
    return k if k and all(c.isalnum() or c in "_-" for c in k) else _string(k)


def toml_table(name: str, table: dict) -> str:
    """A ``[name]`` table as TOML text (values: :func:`_value`; a nested dict is a sub-table ``[name.key]``).

    Parameters
    ----------
    name : str
        The table's name (``"tune"``).
    table : dict
        Key -> value (str, bool, number, list, dict); None values are left out.

    Returns
    -------
    str
        Ending in a newline.
    """
    lines, subs = [f"[{name}]"], []
    for k, v in table.items():
        if v is None:
            continue
        if isinstance(v, dict) and v and all(not isinstance(x, dict) for x in v.values()) and len(v) > 3:
            subs.append(toml_table(f"{name}.{_key(k)}", v))
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    return "\n".join(lines) + "\n" + "".join("\n" + t for t in subs)


def params_sha256(params) -> str:
    """SHA-256 of a parameter vector (its float64 bytes): ties a ``[verification]`` table to its values.

    Parameters
    ----------
    params : array_like
        The run-time parameter vector.

    Returns
    -------
    str
        64 hex digits.
    """
    return hashlib.sha256(np.ascontiguousarray(np.asarray(params, dtype="<f8")).tobytes()).hexdigest()


def _groups(controller) -> dict:
    """group -> list of indices into ``param_names`` (a scalar parameter: its own name, no ``[i]``).

    Parameters
    ----------
    controller : Controller
        The controller.

    Returns
    -------
    dict of str to list of int
        In the order of ``param_names``.
    """
    out: dict = {}
    for i, nm in enumerate(controller.param_names):
        out.setdefault(nm.split("[", 1)[0], []).append(i)
    return out


def build_choices(controller) -> dict:
    """The build choices of ``controller`` that are not the default, as ``[for]`` keys and values.

    Read from ``controller.params`` (:data:`BUILD_OPTIONS`: ``friction_ff`` recorded by
    :func:`fnnsmc_cg.tuning.model_ct` / ``model_fnnsmc`` when not the rule's, ``compensation`` by the
    FNN-SMC and SMC builders).

    Parameters
    ----------
    controller : Controller
        A built controller.

    Returns
    -------
    dict of str to str
        ``{build key: value}`` in the order of :data:`BUILD_KEYS`, only those that differ from the
        default (``{}`` for the rule's controller with the paper's compensation).

    Raises
    ------
    ConfigError
        A recorded value that is not one of the key's values (a builder out of step with this module).
    """
    params = controller.params if isinstance(controller.params, dict) else {}
    out = {}
    for key in BUILD_KEYS:
        param, default, values, _, _ = BUILD_OPTIONS[key]
        v = str(params.get(param, default))
        if v not in values:
            raise ConfigError(f"controller: {controller.name!r} records {param} = {v!r}; expected one of "
                              f"{', '.join(values)} (for.{key})")
        if v != default:
            out[key] = v
    return out


def params_text(controller, controller_name: str, model, params=None, records=None) -> str:
    """The TOML text of a parameter file; its ``[for]`` table has every build choice of the controller
    that is not the default (:func:`build_choices`: ``for.friction_feedforward``, ``for.compensation``).

    Parameters
    ----------
    controller : Controller
        Its run-time parameters (names, meanings, units).
    controller_name : str
        Its name in :data:`fnnsmc_cg.presets.CONTROLLERS` (``"fnnsmc"``).
    model : RobotModel
        The robot the controller is for.
    params : array_like, optional
        The values (default ``controller.p0``); checked against the ranges.
    records : dict, optional
        ``{table: dict}`` for the tables of :data:`RECORD_TABLES` (:func:`toml_table`), after the parameters.

    Returns
    -------
    str
        The file's text.

    Raises
    ------
    ConfigError
        A controller without run-time parameters, or ``params`` outside the ranges.
    """
    if not controller.has_params or not controller.param_names:
        raise ConfigError(f"controller: {controller.name!r} has no run-time parameters to write")
    p = controller.check_params(controller.p0 if params is None else params)
    t = _target(controller, controller_name, model)
    lines = [f"# run-time parameters of {controller.name} ({t['kind']}) on {t['robot']}: fnnsmc-cg ... --params FILE",
             "# a group left out keeps the controller's default; [for] must match the robot, controller and model",
             "[for]"]
    for k in FOR_KEYS:
        v = t[k]
        lines.append(f"{k} = " + ("[" + ", ".join(_string(j) for j in v) + "]" if isinstance(v, list) else _string(v)))
    lines.append(f"format = {FORMAT}")
    for k, v in build_choices(controller).items():
        lines.append(f"{k} = {_string(v)}")
    for g, idx in _groups(controller).items():
        meaning, unit = controller.param_meanings.get(g, ("", ""))
        scalar = len(idx) == 1 and controller.param_names[idx[0]] == g
        value = _number(p[idx[0]]) if scalar else "[" + ", ".join(_number(p[i]) for i in idx) + "]"
        lines += ["", f"[params.{g}]", f"value = {value}", f"unit = {_string(unit)}", f"meaning = {_string(meaning)}"]
    text = "\n".join(lines) + "\n"
    for name, table in (records or {}).items():
        if name not in RECORD_TABLES:
            raise ConfigError(f"records: expected tables of {', '.join(RECORD_TABLES)}, got {name!r}")
        text += "\n" + toml_table(name, table)
    return text


def write_params(path, controller, controller_name: str, model, params=None, records=None) -> Path:
    """Write :func:`params_text` to ``path`` atomically.

    Parameters
    ----------
    path : path-like
        The file (``-`` is not accepted: a parameter file is a file).
    controller, controller_name, model, params, records
        As :func:`params_text`.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    path = Path(path)
    text = params_text(controller, controller_name, model, params, records)
    with atomic_open(path, "w", what="--write-params", encoding="utf-8") as fh:
        fh.write(text)
    return path


def _load(path, option: str) -> dict:
    """The TOML document of ``path`` (one line naming ``option`` when it cannot be read or parsed).

    Parameters
    ----------
    path : path-like
        The file.
    option : str
        The option named in the messages.

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    ConfigError
        Unreadable, or not TOML.
    """
    where = f"{option} {path}"
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigError(f"{where}: cannot read it ({err.strerror or err})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"{where}: not a TOML file ({str(err).splitlines()[0]})") from None


def file_controller(path, option: str = "--params") -> str:
    """The controller a parameter file is for (its ``for.controller``), before it is read in full.

    Parameters
    ----------
    path : path-like
        The file.
    option : str
        The option named in the messages.

    Raises
    ------
    ConfigError
        Unreadable, not TOML, or no ``for.controller`` string (one line naming ``option``).
    """
    doc = _load(path, option)
    name = doc.get("for", {}).get("controller") if isinstance(doc.get("for"), dict) else None
    if not isinstance(name, str):
        raise ConfigError(f"{option} {path}: expected for.controller, the controller the file is for")
    return name


def build_options(path, controller_name: str, robot=None, option: str = "--params") -> dict:
    """The builder options a parameter file asks for (its :data:`BUILD_KEYS`), before any build.

    Parameters
    ----------
    path : path-like
        The file.
    controller_name : str
        The controller the command builds (its registry name).
    robot : str, path-like, RobotModel or None
        The arm the command builds it for (None: the paper arm).
    option : str
        The option named in the messages.

    Returns
    -------
    dict
        Keyword arguments for :func:`fnnsmc_cg.presets.controller_for`: ``friction_ff`` when the file
        names a friction feed-forward other than the rule's, ``compensation`` when it names the full
        compensation; ``{}`` for a file of the default build.

    Raises
    ------
    ConfigError
        An unreadable file, a value not among the key's (:data:`BUILD_OPTIONS`), or one given for a
        controller or an arm whose builder has no such choice (a friction feed-forward for the paper's
        presets, PID, AF, SMC; a compensation for PID, AF, CT): one line.
    """
    from fnnsmc_cg.robot_formats import PAPER_ROBOTS
    doc = _load(path, option)
    tgt = doc.get("for") if isinstance(doc.get("for"), dict) else {}
    paper_arm = robot is None or (isinstance(robot, str) and robot in PAPER_ROBOTS)
    out = {}
    for key in BUILD_KEYS:
        param, default, values, kinds, on_paper_arm = BUILD_OPTIONS[key]
        value = tgt.get(key, default)
        if value not in values:
            raise ConfigError(f"{option} {path}: for.{key}: expected one of {', '.join(values)}, got {value!r}")
        if value == default:
            continue
        if controller_name not in kinds or (paper_arm and not on_paper_arm):
            which = ' and '.join(kinds) if on_paper_arm else \
                f"the rule's {' and '.join(kinds)} for an arm other than the paper's"
            raise ConfigError(f"{option} {path}: for.{key} = {value!r} applies to {which}, not {controller_name!r} on "
                              f"{robot if robot is not None else 'the paper arm'}")
        out[param] = value
    return out


def read_overrides(path, controller, controller_name: str, model, option: str = "--params") -> dict:
    """The parameter groups of the file ``path``, checked against ``controller`` on ``model``.

    Parameters
    ----------
    path : path-like
        The file.
    controller : Controller
        The controller it must be for.
    controller_name : str
        Its registry name.
    model : RobotModel
        The robot it runs on (its name, joints and :func:`model_hash` must be the file's).
    option : str
        The option named in the messages.

    Returns
    -------
    dict of str to float or list of float
        group -> value, for :meth:`~symbolic.control.controller.Controller.param_vector`.

    Raises
    ------
    ConfigError
        Unreadable file or bad TOML, a file for another controller/kind/robot/joints/model, an
        unknown key or parameter, another unit, a value of the wrong type or length, or out of range:
        one line naming ``option`` and the file.
    """
    where = f"{option} {path}"
    doc = _load(path, option)
    extra = sorted(set(doc) - {"for", "params", *RECORD_TABLES})
    if extra:
        raise ConfigError(f"{where}: unknown key {extra[0]!r}; expected the tables [for] and [params.<name>] "
                          f"(and {', '.join(f'[{t}]' for t in RECORD_TABLES)})")
    for t in RECORD_TABLES:
        if t in doc and not isinstance(doc[t], dict):
            raise ConfigError(f"{where}: {t}: expected a table [{t}], got {type(doc[t]).__name__}")
    tgt = doc.get("for")
    if not isinstance(tgt, dict):
        raise ConfigError(f"{where}: expected a [for] table ({', '.join(FOR_KEYS)})")
    unknown = sorted(set(tgt) - set(FOR_KEYS) - set(BUILD_KEYS) - {"format"})
    if unknown:
        raise ConfigError(f"{where}: unknown key for.{unknown[0]}; expected "
                          f"{', '.join(FOR_KEYS + ('format',) + BUILD_KEYS)}")
    fmt = tgt.get("format", 1)
    if not isinstance(fmt, int) or isinstance(fmt, bool) or not 1 <= fmt <= FORMAT:
        raise ConfigError(f"{where}: for.format: expected an integer from 1 to {FORMAT} (a newer fnnsmc-cg writes "
                          f"a format this one cannot read), got {fmt!r}")
    if fmt < 2 and "friction_feedforward" not in tgt and "friction_at" in (controller.params or {}):
        raise ConfigError(f"{where}: a format-1 file (no for.format), written when the rule's friction feed-forward "
                          f"was on the measured velocity; this run builds it on the desired velocity: add "
                          f"friction_feedforward = \"measured\" to its [for] table to keep the controller it was "
                          f"tuned for, or format = {FORMAT} to load its values into this one (or tune again)")
    for key in BUILD_KEYS:
        param, default, _, _, _ = BUILD_OPTIONS[key]
        built = str((controller.params or {}).get(param, default))
        if tgt.get(key, default) != built:
            raise ConfigError(f"{where}: the file is for the controller built with for.{key} = "
                              f"{tgt.get(key, default)!r}, this run built {built!r}")
    want = _target(controller, controller_name, model)
    for k in FOR_KEYS:
        if k not in tgt:
            raise ConfigError(f"{where}: for.{k} is missing (expected {want[k]!r})")
        if tgt[k] != want[k]:
            if k == "model_sha256":
                raise ConfigError(f"{where}: the file is for another model of {want['robot']} (its dynamics were "
                                  f"edited since): for.model_sha256 = {str(tgt[k])[:16]}..., this run's model has "
                                  f"{want[k][:16]}...; write the file again (fnnsmc-cg params)")
            raise ConfigError(f"{where}: the file is for another {k}: for.{k} = {tgt[k]!r}, this run has {want[k]!r}")
    params = doc.get("params", {})
    if not isinstance(params, dict):
        raise ConfigError(f"{where}: params: expected tables [params.<name>], got {type(params).__name__}")
    groups = _groups(controller)
    out = {}
    for g, entry in params.items():
        if g not in groups:
            raise ConfigError(f"{where}: unknown parameter {g!r} of {controller.name}; expected one of "
                              f"{', '.join(groups)}")
        if not isinstance(entry, dict):
            raise ConfigError(f"{where}: params.{g}: expected a table with value and unit, got {type(entry).__name__}")
        bad = sorted(set(entry) - set(PARAM_KEYS))
        if bad:
            raise ConfigError(f"{where}: unknown key params.{g}.{bad[0]}; expected {', '.join(PARAM_KEYS)}")
        if "value" not in entry:
            raise ConfigError(f"{where}: params.{g}.value is missing")
        unit = controller.param_meanings.get(g, ("", ""))[1]
        if "unit" in entry and entry["unit"] != unit:
            raise ConfigError(f"{where}: params.{g}.unit = {entry['unit']!r}, the controller's is {unit!r}")
        v = entry["value"]
        n = len(groups[g])
        scalar = n == 1 and controller.param_names[groups[g][0]] == g
        ok_num = lambda x: isinstance(x, (int, float)) and not isinstance(x, bool)  # noqa: E731
        if scalar and not ok_num(v):
            raise ConfigError(f"{where}: params.{g}.value: expected a number, got {v!r}")
        if not scalar and not (isinstance(v, list) and len(v) == n and all(ok_num(x) for x in v)):
            raise ConfigError(f"{where}: params.{g}.value: expected a list of {n} numbers (one per entry of {g}), "
                              f"got {v!r}")
        out[g] = float(v) if scalar else [float(x) for x in v]
    try:
        controller.param_vector(out)
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from None
    return out


def read_params(path, controller, controller_name: str, model, option: str = "--params") -> np.ndarray:
    """The run-time parameter vector of the file ``path`` (:func:`read_overrides`; the defaults for
    the groups it leaves out).

    Parameters
    ----------
    path, controller, controller_name, model, option
        As :func:`read_overrides`.

    Returns
    -------
    numpy.ndarray, shape (n_params,)
        The controller's full parameter vector.

    Raises
    ------
    ConfigError
        As :func:`read_overrides`.
    """
    return controller.param_vector(read_overrides(path, controller, controller_name, model, option))


def read_record(path, option: str = "--params") -> dict:
    """The record tables of a parameter file (:data:`RECORD_TABLES` that it has), as parsed.

    Parameters
    ----------
    path : path-like
        The file.
    option : str
        The option named in the messages.

    Returns
    -------
    dict
        ``{"tune": {...}, "verification": {...}}`` (only those present).

    Raises
    ------
    ConfigError
        Unreadable or not TOML.
    """
    doc = _load(path, option)
    return {t: doc[t] for t in RECORD_TABLES if isinstance(doc.get(t), dict)}
