"""Rewrite CasADi-generated C so that a ``casadi_real = float`` build really computes in float.

CasADi 3.8 with ``casadi_real = float`` still writes double literals (``5.0000000000000000e-01``,
``2.``) and calls the double math functions (``sin``, ``exp``, ``sqrt``, ``fmin``), so every
expression is promoted to double and rounded back.  :func:`to_single_precision` appends ``f`` to
every floating literal and calls the ``<math.h>`` float variants (``sinf``, ...), outside comments
and string literals.  The result compiles clean under ``-Wdouble-promotion -Werror`` and its object
file references no double math routine (both are tested, and on Cortex-M4F no ``__aeabi_d*``
soft-double helper).
"""
from __future__ import annotations

import re

__all__ = ["MATH_FUNCTIONS", "to_single_precision", "float_literal"]

#: <math.h> functions that have an ``f``-suffixed float variant in C99.
MATH_FUNCTIONS = (
    "acos", "acosh", "asin", "asinh", "atan", "atan2", "atanh", "cbrt", "ceil", "copysign", "cos",
    "cosh", "erf", "erfc", "exp", "exp2", "expm1", "fabs", "fdim", "floor", "fma", "fmax", "fmin",
    "fmod", "hypot", "log", "log10", "log1p", "log2", "pow", "remainder", "round", "sin", "sinh",
    "sqrt", "tan", "tanh", "trunc",
)

# A C token stream split into: comments, string/char literals, floating literals, identifiers
# followed by "(" (calls), and everything else.  Order matters: comments and strings first.
_TOKEN = re.compile(
    r"(?P<comment>/\*.*?\*/|//[^\n]*)"
    r"|(?P<string>\"(?:\\.|[^\"\\\n])*\"|'(?:\\.|[^'\\\n])*')"
    r"|(?P<float>(?<![\w.])(?:\d+\.\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.]))"
    r"|(?P<call>(?<![\w.>])(?:" + "|".join(MATH_FUNCTIONS) + r")(?=\s*\())",
    re.S,
)


def float_literal(text: str) -> str:
    """``"5.0e-01"`` -> ``"5.0e-01f"`` (a literal already suffixed is returned unchanged).

    Parameters
    ----------
    text : str
        A C floating literal, non-empty.

    Returns
    -------
    str
        ``text`` with an ``f`` suffix (a float literal in C).
    """
    return text if text[-1] in "fF" else text + "f"


def to_single_precision(source: str) -> str:
    """Return ``source`` with float literals and float math calls (see the module docstring).

    Integer literals (indices, sizes) are left alone; so are comments and strings, so the
    signature comments CasADi writes stay readable.

    Parameters
    ----------
    source : str
        C source text (typically CasADi's generated code with ``casadi_real = float``).

    Returns
    -------
    str
        The rewritten source: every floating literal suffixed with ``f`` and every call of a
        :data:`MATH_FUNCTIONS` routine replaced by its ``f`` variant (``sin`` -> ``sinf``).
    """
    def repl(m: re.Match) -> str:
        if m.group("float") is not None:
            return float_literal(m.group("float"))
        if m.group("call") is not None:
            return m.group("call") + "f"
        return m.group(0)

    return _TOKEN.sub(repl, source)
