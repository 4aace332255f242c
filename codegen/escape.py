"""Escaping of user-supplied text for the contexts of generated C and Makefiles.

Everything the user supplies that reaches generated text (a robot's path or name, a scenario's
description, the command line of the origin banner) goes through one of these functions, chosen
by where it lands:

* :func:`c_comment`: a one-line ``/* ... */`` comment;
* :func:`makefile_comment`: a one-line ``# ...`` Makefile comment;
* :func:`c_string`: a C string literal ``"..."`` (the quotes included in the result);
* :func:`makefile_value`: the value of a Makefile variable (``X = <value>``); refuses what make
  cannot take literally.

Rules (each has a test in ``tests/test_escape.py``):

* The results of the comment escapes are printable ASCII on one line: a control character
  (C0, DEL, C1), a newline or carriage return, a Unicode line or paragraph separator (U+2028,
  U+2029, U+0085) and any other non-ASCII character are written as the visible text ``\\xNN``,
  ``\\uNNNN`` or ``\\UNNNNNNNN``; so no comment can be ended by a line break.
* In a C comment ``*/`` (which would end it) becomes ``*\\/`` and ``/*`` (``-Wcomment``) becomes
  ``/\\*``; a backslash at the end (which before a line break would splice the next line into the
  comment) becomes ``\\x5c``.  Trigraphs cannot form a line splice without a line break.
* In a Makefile comment a backslash at the end (which continues the comment onto the next line)
  becomes ``\\x5c``; ``$`` is not expanded in comments.
* In a C string literal ``\\``, ``"`` and ``?`` (trigraphs: ``??/`` is a backslash under
  ``-std=c99``) are escaped, control and non-ASCII characters become three-digit octal escapes
  of their UTF-8 bytes (octal, unlike hex, cannot swallow a following digit).
* A Makefile value refuses control characters, line breaks and NUL (they cannot be written in
  make) and a trailing backslash with :class:`symbolic.errors.ConfigError`; ``$`` becomes ``$$``
  and ``#`` becomes ``\\#``.
* Escaping is the identity on the plain printable ASCII of the shipped presets, so checked-in
  bundles are byte-identical.
"""
from __future__ import annotations

from symbolic.errors import ConfigError

__all__ = ["LINE_BREAKS", "c_comment", "makefile_comment", "c_string", "makefile_value", "check_one_line"]

#: Characters that end a line somewhere (C, make, editors, Python's ``str.splitlines``).
LINE_BREAKS = frozenset("\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029")


def _check_str(what: str, text) -> str:
    if not isinstance(text, str):
        raise ConfigError(f"{what}: expected a string, got {type(text).__name__}")
    return text


def _visible(ch: str) -> str:
    code = ord(ch)
    if code < 0x80:
        return f"\\x{code:02x}"
    if code <= 0xFFFF:
        return f"\\u{code:04x}"
    return f"\\U{code:08x}"


def _printable(text: str) -> str:
    return "".join(ch if " " <= ch <= "~" else _visible(ch) for ch in text)


def c_comment(text: str, what: str = "text") -> str:
    """``text`` made safe inside a one-line C block comment (``/*`` to ``*/``).

    Parameters
    ----------
    text : str
        Any text (a path, a name, a command line).
    what : str
        The argument's name for the error message.

    Returns
    -------
    str
        Printable ASCII without line breaks, ``*/`` or ``/*``, not ending in a backslash.

    Raises
    ------
    ConfigError
        ``text`` is not a string.
    """
    out = _printable(_check_str(what, text))
    out = out.replace("*/", "*\\/").replace("/*", "/\\*")
    if out.endswith("\\"):
        out = out[:-1] + "\\x5c"
    return out


def makefile_comment(text: str, what: str = "text") -> str:
    """``text`` made safe inside a one-line ``# ...`` Makefile comment.

    Parameters
    ----------
    text : str
        Any text.
    what : str
        The argument's name for the error message.

    Returns
    -------
    str
        Printable ASCII without line breaks, not ending in a backslash.

    Raises
    ------
    ConfigError
        ``text`` is not a string.
    """
    out = _printable(_check_str(what, text))
    if out.endswith("\\"):
        out = out[:-1] + "\\x5c"
    return out


def c_string(text: str, what: str = "text") -> str:
    """``text`` as a C string literal (with its quotes), byte for byte its UTF-8.

    Parameters
    ----------
    text : str
        Any text.
    what : str
        The argument's name for the error message.

    Returns
    -------
    str
        ``"..."`` in printable ASCII.

    Raises
    ------
    ConfigError
        ``text`` is not a string.
    """
    out = []
    for ch in _check_str(what, text):
        if ch in '\\"?':
            out.append("\\" + ch)
        elif " " <= ch <= "~":
            out.append(ch)
        else:
            out.extend(f"\\{b:03o}" for b in ch.encode("utf-8", errors="surrogatepass"))
    return '"' + "".join(out) + '"'


def check_one_line(what: str, text) -> str:
    """``text`` if it has no control character, NUL or line break; else a ConfigError naming ``what``.

    Parameters
    ----------
    what : str
        The argument's name for the error message.
    text : str
        The value to check (anything: a non-string is refused).

    Returns
    -------
    str
        ``text`` unchanged.

    Raises
    ------
    ConfigError
        ``text`` is not a string, or holds a control character (C0, DEL, C1) or a line break.
    """
    _check_str(what, text)
    for i, ch in enumerate(text):
        if ch < " " or "\x7f" <= ch <= "\x9f" or ch in LINE_BREAKS:
            raise ConfigError(f"{what}: expected one line without control characters, got {_visible(ch)} at "
                              f"index {i} of {text[:60]!r}")
    return text


def makefile_value(text: str, what: str = "text") -> str:
    """``text`` as the literal value of a Makefile variable.

    Parameters
    ----------
    text : str
        Any one-line text.
    what : str
        The argument's name for the error message.

    Returns
    -------
    str
        ``text`` with ``$`` doubled and ``#`` escaped.

    Raises
    ------
    ConfigError
        ``text`` is not a string, holds a control character or line break (make has no escape for
        them), or ends in a backslash (a line continuation).
    """
    check_one_line(what, text)
    if text.endswith("\\"):
        raise ConfigError(f"{what}: expected a value that does not end in a backslash (a line continuation "
                          f"in make), got {text[:60]!r}")
    return text.replace("$", "$$").replace("#", "\\#")
