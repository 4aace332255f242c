"""Exception classes and the one validation helper every public entry point uses.

All errors subclass a builtin so callers can catch them generically; each message names the
argument, what was expected and what was given (the CLI prints ``str(err)`` on one line and exits
with code 2).
"""
from __future__ import annotations

import math
import re
from numbers import Real

import numpy as np

__all__ = [
    "MODEL_MARKER",
    "ModelError",
    "ConfigError",
    "CompilerError",
    "check_positive",
    "check_nonnegative",
    "check_finite",
    "check_bounded",
    "check_scalar",
    "check_vector",
    "check_matrix",
    "check_choice",
    "check_int",
    "check_c_name",
    "is_c_name",
    "check_instance",
    "check_model",
    "check_duration",
]


class ModelError(ValueError):
    """Invalid robot-model input: the content of a robot model or of a model argument.

    The rule: ``ModelError`` for anything that describes the robot (masses, lengths, inertias,
    joint axes and types, DH/URDF/robot-file content, model names, a ``model``/``plant`` argument that
    is not a :class:`~symbolic.model.robot.RobotModel` or has the wrong joint count, q/qdot of the wrong
    length given to a model's evaluation helpers); :class:`ConfigError` for everything else.
    """


class ConfigError(ValueError):
    """Invalid controller, scenario, simulation, code-generation or CLI configuration.

    Everything that is not the robot model's own content (see :class:`ModelError`).
    """


class CompilerError(RuntimeError):
    """The C compiler is missing or failed; the message carries the compiler's own output."""


def _fmt(value) -> str:
    try:
        text = repr(value)
    except ValueError:                  # an int of more than sys.get_int_max_str_digits() digits
        text = f"<an int of about {int(value.bit_length() * 0.30103)} digits>" if isinstance(value, int) else \
            f"<a {type(value).__name__}>"
    return text if len(text) <= 80 else text[:77] + "..."


def has_non_number(value) -> bool:
    """Whether a (nested) list/tuple holds a bool, a string or None (NumPy would convert them silently).

    Parameters
    ----------
    value : object
        The value to inspect (lists and tuples are searched recursively).

    Returns
    -------
    bool
        True when some entry is a bool, a str or None.
    """
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, (list, tuple)):
            stack.extend(item)
        elif item is None or isinstance(item, (bool, np.bool_, str, bytes)):
            return True
        elif isinstance(item, np.ndarray) and item.dtype.kind in "bSUO":
            if item.dtype.kind != "O":
                return True
            stack.extend(item.ravel().tolist())
    return False


def check_finite(name: str, value, exc: type[Exception] = ModelError) -> np.ndarray:
    """Return ``value`` as a float array, raising ``exc`` if it is not numeric or not finite.

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : real number or (nested) sequence / array of real numbers
        Integers and floats (and object arrays of numbers that convert cleanly to float) are
        accepted; bools (``True`` would silently mean 1), strings (``"0.001"``), ``None`` (NaN
        after conversion), complex numbers and ragged sequences are rejected.
    exc : exception class
        Raised on bad input (default :class:`ModelError`).

    Returns
    -------
    numpy.ndarray
        ``value`` as a float array of the same shape.

    Raises
    ------
    exc
        Non-numeric, bool, string or non-finite values.
    """
    def bad():                          # the message is built only on failure (repr of an array is slow)
        return exc(f"{name}: expected a real number or array of real numbers (not bool, str or None), got "
                   f"{_fmt(value)}")

    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):     # ragged nested sequences
        raise bad() from None
    kind = raw.dtype.kind
    if kind == "O":
        if has_non_number(raw.ravel().tolist()):
            raise bad()
        try:
            arr = raw.astype(float)
        except OverflowError:           # an int beyond the float range (a 400-digit literal): not finite
            raise exc(f"{name}: expected finite values (no NaN or inf), got {_fmt(value)} (beyond the float "
                      f"range)") from None
        except (TypeError, ValueError):
            raise bad() from None
    elif kind in "iuf":
        if isinstance(value, (list, tuple)) and has_non_number(value):
            raise bad()
        arr = raw.astype(float, copy=False)
    else:                               # 'b' bool, 'U'/'S' strings, 'c' complex, 'M'/'m' dates, 'V'
        raise bad()
    if not np.all(np.isfinite(arr)):
        raise exc(f"{name}: expected finite values (no NaN or inf), got {_fmt(value)}")
    return arr


def check_bounded(name: str, value, bound: float, exc: type[Exception] = ModelError, unit: str = "") -> np.ndarray:
    """Return ``value`` as a float array, raising ``exc`` unless it is finite and ``|value| <= bound`` element-wise.

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : real number or (nested) sequence / array of real numbers
        Same acceptance rules as :func:`check_finite`.
    bound : float
        Largest accepted magnitude (> 0).
    exc : exception class
        Raised on bad input (default :class:`ModelError`).
    unit : str
        Unit of ``bound`` for the message (``"kg"``, ``"m"``; empty: none).

    Returns
    -------
    numpy.ndarray
        ``value`` as a float array of the same shape.

    Raises
    ------
    exc
        Non-numeric, bool, string or non-finite values, or any ``|element| > bound``.
    """
    arr = check_finite(name, value, exc)
    if not np.all(np.abs(arr) <= bound):
        shown = value.tolist() if isinstance(value, np.ndarray) else value
        raise exc(f"{name}: expected |value| <= {bound:g}{' ' + unit if unit else ''}, got {_fmt(shown)}")
    return arr


def check_positive(name: str, value, exc: type[Exception] = ModelError) -> np.ndarray:
    """Return ``value`` as a float array, raising ``exc`` unless it is finite and strictly positive (element-wise).

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : real number or (nested) sequence / array of real numbers
        Same acceptance rules as :func:`check_finite`.
    exc : exception class
        Raised on bad input (default :class:`ModelError`).

    Returns
    -------
    numpy.ndarray
        ``value`` as a float array of the same shape.

    Raises
    ------
    exc
        Non-numeric, bool, string or non-finite values, or any element ``<= 0``.
    """
    arr = check_finite(name, value, exc)
    if not np.all(arr > 0):
        raise exc(f"{name}: expected values > 0, got {_fmt(value)}")
    return arr


def check_nonnegative(name: str, value, exc: type[Exception] = ModelError) -> np.ndarray:
    """Return ``value`` as a float array, raising ``exc`` unless it is finite and >= 0 (element-wise).

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : real number or (nested) sequence / array of real numbers
        Same acceptance rules as :func:`check_finite`.
    exc : exception class
        Raised on bad input (default :class:`ModelError`).

    Returns
    -------
    numpy.ndarray
        ``value`` as a float array of the same shape.

    Raises
    ------
    exc
        Non-numeric, bool, string or non-finite values, or any element ``< 0``.
    """
    arr = check_finite(name, value, exc)
    if not np.all(arr >= 0):
        raise exc(f"{name}: expected values >= 0, got {_fmt(value)}")
    return arr


def check_scalar(name: str, value, exc: type[Exception] = ModelError, bound: str | None = None) -> float:
    """A single finite real number (a 1-element list is not a scalar), optionally bounded.

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : real number
        Same acceptance rules as :func:`check_finite`; must be 0-D.
    exc : exception class
        Raised on bad input (default :class:`ModelError`).
    bound : {None, "positive", "nonnegative"}
        Also require ``value > 0`` or ``value >= 0``.

    Returns
    -------
    float
        ``value`` as a Python float.

    Raises
    ------
    exc
        Non-numeric, bool, string, non-finite, non-scalar or out-of-bound values.
    ValueError
        ``bound`` is not one of the three accepted values (a programming error, checked after ``value``).
    """
    arr = check_finite(name, value, exc)
    if arr.ndim != 0:
        raise exc(f"{name}: expected a scalar (a single real number), got shape {arr.shape}: {_fmt(value)}")
    if bound == "positive" and not arr > 0:
        raise exc(f"{name}: expected values > 0, got {_fmt(value)}")
    if bound == "nonnegative" and not arr >= 0:
        raise exc(f"{name}: expected values >= 0, got {_fmt(value)}")
    if bound not in (None, "positive", "nonnegative"):
        raise ValueError(f"bound: expected None, 'positive' or 'nonnegative', got {bound!r}")
    return float(arr)


def check_vector(name: str, value, n: int | None = None, exc: type[Exception] = ModelError) -> np.ndarray:
    """A finite 1-D vector, of length ``n`` when given (a scalar is not silently broadcast).

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : sequence / array of real numbers
        Same acceptance rules as :func:`check_finite`; must be 1-D.
    n : int or None
        Required length; ``None`` accepts any length.
    exc : exception class
        Raised on bad input (default :class:`ModelError`).

    Returns
    -------
    numpy.ndarray, shape (n,)
        ``value`` as a float vector.

    Raises
    ------
    exc
        Non-numeric or non-finite values, ``value`` not 1-D, or of a length other than ``n``.
    """
    arr = check_finite(name, value, exc)
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        want = f"shape ({n},)" if n is not None else "a 1-D vector"
        raise exc(f"{name}: expected {want}, got shape {arr.shape}")
    return arr


def check_matrix(name: str, value, shape: tuple[int, int], exc: type[Exception] = ModelError) -> np.ndarray:
    """A finite 2-D array of the given shape.

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : nested sequence / array of real numbers
        Same acceptance rules as :func:`check_finite`.
    shape : tuple of int
        Required shape ``(rows, cols)``.
    exc : exception class
        Raised on bad input (default :class:`ModelError`).

    Returns
    -------
    numpy.ndarray, shape ``shape``
        ``value`` as a float array.

    Raises
    ------
    exc
        Non-numeric or non-finite values, or a shape other than ``shape``.
    """
    arr = check_finite(name, value, exc)
    if arr.shape != tuple(shape):
        raise exc(f"{name}: expected shape {tuple(shape)}, got shape {arr.shape}")
    return arr


def check_choice(name: str, value, choices, exc: type[Exception] = ConfigError):
    """``value`` must be one of ``choices``.

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : object
        The value to check (compared with ``in``).
    choices : iterable
        The allowed values (listed in the message).
    exc : exception class
        Raised on bad input (default :class:`ConfigError`).

    Returns
    -------
    object
        ``value`` unchanged.

    Raises
    ------
    exc
        ``value`` is not in ``choices``.
    """
    choices = tuple(choices)
    if value not in choices:
        raise exc(f"{name}: expected one of {', '.join(map(str, choices))}, got {_fmt(value)}")
    return value


def check_int(name: str, value, minimum: int = 1, exc: type[Exception] = ConfigError) -> int:
    """An integer >= ``minimum`` (bools and non-integral floats are rejected, not truncated).

    A finite float with an integral value (``3.0``) is accepted and converted to ``int``.

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : int
        The value to check; ``int``, ``numpy.integer`` or an integral finite real number.
    minimum : int
        Smallest accepted value (default 1).
    exc : exception class
        Raised on bad input (default :class:`ConfigError`).

    Returns
    -------
    int
        ``value`` as a Python ``int``.

    Raises
    ------
    exc
        ``value`` is a bool, not a real number, non-integral, non-finite, or ``< minimum``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value) and float(value).is_integer():
            value = int(value)
        else:
            raise exc(f"{name}: expected an integer >= {minimum}, got {_fmt(value)}")
    if value < minimum:
        raise exc(f"{name}: expected an integer >= {minimum}, got {value}")
    return int(value)


#: CasADi's Function-name grammar, which is also a C identifier: an ASCII letter, then letters,
#: digits and single (non-consecutive, non-trailing) underscores.  No trailing underscore because
#: the toolkit appends ``_<quantity>`` to every name (``<name>_step``).
_C_NAME = re.compile(r"[A-Za-z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*")


def is_c_name(value) -> bool:
    """Whether ``value`` is a valid name for generated Functions and C symbols.

    Parameters
    ----------
    value : object
        Candidate name; anything that is not a ``str`` gives ``False``.

    Returns
    -------
    bool
        ``True`` if ``value`` matches :data:`_C_NAME` (ASCII letter first, then letters, digits and
        single, non-trailing underscores).
    """
    return isinstance(value, str) and _C_NAME.fullmatch(value) is not None


def check_c_name(name: str, value, exc: type[Exception] = ConfigError) -> str:
    """``value`` must be a name CasADi and C accept (see :data:`_C_NAME`).

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : str
        The candidate name.
    exc : exception class
        Raised on bad input (default :class:`ConfigError`).

    Returns
    -------
    str
        ``value`` unchanged.

    Raises
    ------
    exc
        ``value`` is not a string or does not match :data:`_C_NAME`.
    """
    if not is_c_name(value):
        raise exc(f"{name}: expected a name of ASCII letters, digits and single underscores, starting with a "
                  f"letter and not ending with an underscore (it prefixes C symbols), got {_fmt(value)}")
    return value


def check_instance(name: str, value, cls, exc: type[Exception] = ConfigError, what: str | None = None):
    """Check that ``value`` is an instance of ``cls`` (a class or a tuple of classes).

    Parameters
    ----------
    name : str
        Argument name used in the message.
    value : object
        The value given.
    cls : type or tuple of type
        The accepted class(es).
    exc : type
        Exception class raised (default :class:`ConfigError`).
    what : str, optional
        How the expected value is described (default ``"a <ClassName>"``).

    Returns
    -------
    object
        ``value`` unchanged.

    Raises
    ------
    exc
        ``"<name>: expected <what>, got <type of value>"``.
    """
    if not isinstance(value, cls):
        if what is None:
            names = [c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,))]
            what = " or ".join(f"a {n}" for n in names)
        raise exc(f"{name}: expected {what}, got {type(value).__name__}")
    return value


#: The class attribute that marks a robot model class (:class:`symbolic.model.robot.RobotModel` sets it
#: True). :func:`check_model` checks by it, so this bottom-most module imports nothing of the package.
MODEL_MARKER = "__fnnsmc_robot_model__"


def check_model(name: str, value, n: int | None = None):
    """Check that ``value`` is a :class:`~symbolic.model.robot.RobotModel` (with ``n`` joints if given).

    Always raises :class:`ModelError` (the rule of this module: a model argument is robot-model
    content).

    Parameters
    ----------
    name : str
        Argument name used in the message (``"model"``, ``"plant"``).
    value : object
        The value given.
    n : int, optional
        Required joint count.

    Returns
    -------
    RobotModel
        ``value`` unchanged.

    Raises
    ------
    ModelError
        Not a RobotModel, or a RobotModel with another joint count.
    """
    if not getattr(type(value), MODEL_MARKER, False):  # by the class's marker: this module imports nothing above it
        raise ModelError(f"{name}: expected a RobotModel, got {type(value).__name__}")
    if n is not None and value.n != n:
        raise ModelError(f"{name}: expected a RobotModel with {n} joints, got {value.name!r} with {value.n}")
    return value


def check_duration(name: str, value, Ts: float | None = None, max_samples: int | None = None) -> float:
    """Check a simulated duration [s]: a finite number > 0, optionally at least one and at most
    ``max_samples`` sample times ``Ts``.

    Parameters
    ----------
    name : str
        Argument name used in the message (``"duration"``).
    value : float
        The duration given [s].
    Ts : float, optional
        Sample time [s]: the duration must hold at least one sample.
    max_samples : int, optional
        Largest number of samples allowed (needs ``Ts``).

    Returns
    -------
    float
        ``value`` as a float [s].

    Raises
    ------
    ConfigError
        Not a finite number > 0, shorter than one sample time, or more than ``max_samples`` samples.
    """
    try:
        as_float = float(value) if isinstance(value, (Real, np.integer, np.floating)) else math.nan
    except OverflowError:               # an int beyond the float range
        as_float = math.inf
    if isinstance(value, (bool, np.bool_)) or not math.isfinite(as_float) or not as_float > 0.0:
        raise ConfigError(f"{name}: expected a time > 0 s, got {_fmt(value)}")
    value = as_float
    if Ts is not None and value < Ts:
        raise ConfigError(f"{name}: expected at least one sample time Ts = {Ts:g} s, got {value:g} s")
    if Ts is not None and max_samples is not None and value / Ts > max_samples:
        raise ConfigError(f"{name}: expected at most {max_samples:.0e} samples ({max_samples * Ts:g} s at "
                          f"Ts = {Ts:g} s), got {value:g} s")
    return value
