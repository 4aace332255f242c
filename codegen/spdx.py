"""Licence lines of the generated files (SPDX), shared by :mod:`codegen.bundle` and :mod:`codegen.pil`.

Every file this project writes into a bundle carries one ``SPDX-License-Identifier`` line: the
project's licence, :data:`LICENSE` (MIT, as ``pyproject.toml``), or :data:`CASADI_LICENSE` for the
kernel units, whose text is CasADi's output (its generated content is not copyrighted, its
template code MIT-0) rewritten by this project.  The line goes right after the banner (the first
line) of a file that starts with one, else first; ``#`` comments for make files, ``/* */`` for C
and linker scripts.
"""
from __future__ import annotations

from typing import Mapping

__all__ = ["LICENSE", "CASADI_LICENSE", "spdx_line", "with_spdx"]

#: The licence of the files this project writes (pyproject.toml's ``license``).
LICENSE = "MIT"
#: The licence of a kernel unit: CasADi's output (MIT-0 template code) as this project rewrote it.
CASADI_LICENSE = "MIT AND MIT-0"
_HASH_COMMENT = ("Makefile", ".mk")


def spdx_line(name: str, license: str = LICENSE) -> str:
    """The SPDX line of the file ``name`` (``#`` comment for make files, C comment otherwise).

    Parameters
    ----------
    name : str
        The file's name in the bundle (``Makefile``, ``pil.mk``, ``paper.c``, ...).
    license : str, optional
        The SPDX licence expression; default :data:`LICENSE`.

    Returns
    -------
    str
        One comment line, ending in a newline.
    """
    if name == "Makefile" or name.endswith(_HASH_COMMENT):
        return f"# SPDX-License-Identifier: {license}\n"
    return f"/* SPDX-License-Identifier: {license} */\n"


def with_spdx(files: Mapping[str, str], kernel_units: tuple = ()) -> dict[str, str]:
    """``files`` (name -> text) with an SPDX line in each that has none.

    Parameters
    ----------
    files : mapping of str to str
        File names and texts.
    kernel_units : tuple of str
        Names of the files that are CasADi's output (:data:`CASADI_LICENSE`).

    Returns
    -------
    dict of str to str
        The same names; the line after the banner (a first line that is one comment: ``/* ... */``
        or ``# ...``), else first.
    """
    out = {}
    for name, text in files.items():
        if "SPDX-License-Identifier:" in text:
            out[name] = text
            continue
        line = spdx_line(name, CASADI_LICENSE if name in kernel_units else LICENSE)
        first, sep, rest = text.partition("\n")
        is_banner = (first.startswith("/* ") and first.endswith(" */")) or (first.startswith("# ") and line[0] == "#")
        out[name] = (first + sep + line + rest) if is_banner and sep else line + text
    return out
