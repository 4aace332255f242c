"""The bounds every input is held to (the rule is stated in :mod:`symbolic.outputs`).

Every number read from a file or the command line is finite and within :data:`MAX_ABS` in its
unit unless its option documents a tighter range; counts are bounded before anything is allocated;
files before they are read; names that become file or symbol names in length.  The checks name the
option or key, what was expected and what was given (one line, exit 2 at the CLI).
"""
from __future__ import annotations

import math

from symbolic.errors import ConfigError

__all__ = ["MAX_ABS", "MAX_JOINTS", "MAX_FILE_BYTES", "MAX_NAME", "MIN_TS", "MAX_TS", "check_number",
           "check_sample_time", "check_name_length", "check_whole_samples"]

#: The documented bound of every number given by the user, in its unit.
MAX_ABS = 1e6
#: Joints of one robot (the bundle's saturation mask has 32 bits; a longer chain is refused before
#: any model is built: 48 joints took 2.5 GB and 47 s in the VM).
MAX_JOINTS = 32
#: Bytes of one input file (robot, URDF, scenario, params), checked before it is read.
MAX_FILE_BYTES = 16 * 1024 * 1024
#: Characters of a user-supplied name (robot, scenario) that becomes part of C symbol and file
#: names: the longest derived name (controller, scenario and robot joined, ``_sample_loop`` and the
#: cache key added) stays below the 255 bytes of a file name.
MAX_NAME = 48
#: The sample time's range [s]: 1 us to :data:`MAX_ABS` (a smaller one overflows the discretisation).
MIN_TS = 1e-6
MAX_TS = MAX_ABS


def check_number(what: str, value, *, bound: float = MAX_ABS, exc: type = ConfigError) -> float:
    """``value`` as a float if it is finite and ``|value| <= bound``; else ``exc`` naming ``what``.

    Parameters
    ----------
    what : str
        The option or key.
    value : real number
        The value to check.
    bound : float
        Default :data:`MAX_ABS`.
    exc : exception class
        The exception class raised (:class:`~symbolic.errors.ConfigError` by default; a front end passes its
        own).

    Returns
    -------
    float
        ``value`` as a float.

    Raises
    ------
    exc
        Not a real number, not finite, or beyond the bound.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise exc(f"{what}: expected a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(v) or abs(v) > bound:
        raise exc(f"{what}: expected a finite number within +-{bound:g}, got {value!r}")
    return v


def check_sample_time(what: str, Ts, exc: type = ConfigError) -> float:
    """A sample time in [:data:`MIN_TS`, :data:`MAX_TS`] seconds.

    Parameters
    ----------
    what : str
        The option (``"--Ts"``).
    Ts : real number
        The sample time to check [s].
    exc : exception class
        The exception class raised (:class:`~symbolic.errors.ConfigError` by default; a front end passes its
        own).

    Returns
    -------
    float
        ``Ts`` as a float [s].

    Raises
    ------
    exc
        Not a finite number in the range.
    """
    v = check_number(what, Ts, bound=math.inf, exc=exc) if not isinstance(Ts, bool) else None
    if v is None or not MIN_TS <= v <= MAX_TS:
        raise exc(f"{what}: expected a sample time in [{MIN_TS:g}, {MAX_TS:g}] s, got {Ts!r}")
    return v


def check_name_length(what: str, name: str, exc: type = ConfigError) -> str:
    """``name`` if it has at most :data:`MAX_NAME` characters.

    Parameters
    ----------
    what : str
        The option or key (for the message).
    name : str
        The name to check.
    exc : exception class
        The exception class raised (:class:`~symbolic.errors.ConfigError` by default; a front end passes its
        own).

    Returns
    -------
    str
        ``name``, unchanged.

    Raises
    ------
    exc
        Longer than :data:`MAX_NAME` (file and C symbol names are made from it).
    """
    if len(name) > MAX_NAME:
        raise exc(f"{what}: expected a name of at most {MAX_NAME} characters (file and C symbol names are made "
                  f"from it), got {len(name)}: {name[:20]!r}...")
    return name


def check_whole_samples(what: str, duration: float, Ts: float, exc: type = ConfigError) -> int:
    """The number of samples ``duration / Ts`` if it is whole (to 1e-9 relative); else ``exc``.

    A simulation runs whole samples: 0.0015 s at Ts = 1 ms would silently run 0.002 s.

    Parameters
    ----------
    what : str
        The option (``"--duration"``).
    duration, Ts : float
        [s], both > 0 (checked by the caller).
    exc : exception class
        The exception class raised (:class:`~symbolic.errors.ConfigError` by default; a front end passes its
        own).

    Returns
    -------
    int
        The number of samples, ``round(duration / Ts)``.

    Raises
    ------
    exc
        ``duration`` is not a whole number of samples.
    """
    k = float(duration) / float(Ts)
    whole = round(k)
    if whole < 1 or abs(k - whole) > 1e-9 * max(1.0, k):
        lo, hi = math.floor(k) * Ts, math.ceil(k) * Ts
        raise exc(f"{what}: expected a whole number of samples of Ts = {Ts:g} s, got {duration!r} s ({k:.6g} "
                  f"samples); give {lo:.12g} or {hi:.12g}" if lo > 0 else
                  f"{what}: expected at least one sample of Ts = {Ts:g} s, got {duration!r} s")
    return int(whole)
