"""The one JSON encoding every file the toolkit writes uses.

Rule: strict JSON (no ``NaN``/``Infinity`` tokens, which many parsers reject); NumPy scalars and
arrays, tuples and :class:`fractions.Fraction` become plain numbers and lists; the non-finite
floats become the strings ``"inf"``, ``"-inf"`` and ``"nan"`` (each distinguishable, and what
Python's ``float()`` reads back); ``None`` stays ``null`` and means "not applicable", never a
number.  :func:`from_jsonable` undoes the float encoding.
"""
from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path

import numpy as np

from symbolic.outputs import write_text

__all__ = ["jsonable", "from_jsonable", "dumps", "write_json", "NONFINITE"]

#: The strings the non-finite floats are written as.
NONFINITE = ("inf", "-inf", "nan")


def _float(x: float):
    if math.isfinite(x):
        return x
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def jsonable(x):
    """A plain-Python copy of ``x`` that :func:`json.dumps` writes as strict JSON.

    Parameters
    ----------
    x : object
        Nested dicts, lists, tuples, NumPy arrays/scalars, numbers, strings, bools, None, or an
        object with a ``to_dict()`` method.

    Returns
    -------
    object
        Dict keys as ``str``; ``inf``/``-inf``/``nan`` as ``"inf"``/``"-inf"``/``"nan"``.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating, Fraction)):
        return _float(float(x))
    if hasattr(x, "to_dict") and callable(x.to_dict):
        return jsonable(x.to_dict())
    return x


def from_jsonable(x):
    """Undo the float encoding of :func:`jsonable`: ``"inf"``, ``"-inf"``, ``"nan"`` back to floats.

    Parameters
    ----------
    x : object
        Parsed JSON.

    Returns
    -------
    object
        The same structure, those three strings replaced by floats.
    """
    if isinstance(x, dict):
        return {k: from_jsonable(v) for k, v in x.items()}
    if isinstance(x, list):
        return [from_jsonable(v) for v in x]
    if isinstance(x, str) and x in NONFINITE:
        return float(x)
    return x


def dumps(obj, **kw) -> str:
    """``json.dumps(jsonable(obj), allow_nan=False, **kw)``.

    Parameters
    ----------
    obj : object
        See :func:`jsonable`.
    **kw
        Passed to :func:`json.dumps` (``indent``, ``sort_keys``).

    Returns
    -------
    str
        The JSON text (no NaN or inf: they are strings by :func:`jsonable`).
    """
    return json.dumps(jsonable(obj), allow_nan=False, **kw)


def write_json(path, obj, *, indent: int | None = 2, **kw) -> Path:
    """Write ``obj`` as strict JSON (see the module rule) by the output rule of :mod:`symbolic.outputs`.

    The text goes to a temporary file in the same directory, which then replaces ``path``: a
    reader never sees half a file.  ``"-"`` is standard output; a ``path`` that is a character
    device or FIFO (``/dev/null``) is written into, never renamed over; a symbolic link is refused
    (``/dev/stdout`` too: use ``"-"``).  An ``OSError`` names ``path``.

    Parameters
    ----------
    path : str or path-like
        Output file, or ``"-"``.
    obj : object
        See :func:`jsonable`.
    indent : int, optional
        Indentation (default 2).
    **kw
        Passed to :func:`json.dumps`.

    Returns
    -------
    pathlib.Path or str
        ``path`` (``"-"`` for standard output).

    Raises
    ------
    ConfigError
        ``path`` is a symbolic link or a directory.
    OSError
        The directory cannot be written.
    """
    text = dumps(obj, indent=indent, **kw) + "\n"
    return write_text(path, text)
