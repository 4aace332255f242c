"""The measured tables of ``generated/README.md``, written by the tools, not typed (issue 24, item 6).

Each table sits between two markers that name what it measures and the command that wrote it::

    <!-- table sizes paper/float pid/float: written by python -m codegen.tables --update generated/README.md -->
    | bundle | ... |
    <!-- end of table sizes -->

* ``sizes``: the Cortex-M4F code size and stack of each bundle (:func:`codegen.cross.cross_build`,
  arm-none-eabi-gcc; the rows of :func:`codegen.cross.readme_row`);
* ``pil``: the processor-in-the-loop figures under QEMU (:func:`codegen.pil.run_pil` on a copy of
  each bundle): the instructions of one step at q = 0.5 rad and at q = 1e4 rad and the step's stack
  high-water mark with huge joint angles.  These do not depend on the recorded duration (QEMU's
  ``-icount`` is deterministic), so a fresh run gives the same numbers.

``python -m codegen.tables --record DIR...`` measures each bundle by PIL and rewrites the checked-in
record whose entry a controller header's execution-time clause states (:mod:`codegen.measured`;
regenerate the bundles afterwards so their headers state it).

``python -m codegen.tables --update README`` re-measures every marked table and rewrites it in
place (atomically); ``--check`` exits 1 when a table differs from a fresh measurement (nothing
written); ``--only sizes`` restricts either to one kind.  The bundle folders in a marker are
relative to the README's directory.
"""
from __future__ import annotations

import argparse
import re
import shutil
import sys
import tempfile
from pathlib import Path

from symbolic.errors import CompilerError, ConfigError
from symbolic import outputs

__all__ = ["TABLE_KINDS", "MARKER", "size_table", "pil_table", "measure", "tables_in", "update", "main"]

#: The kinds of table, each with its header rows.
TABLE_KINDS = {
    "sizes": ("| bundle | `<ctrl>.o` text | `<ctrl>_kernel.o` text | data+bss of both | linked .elf text/data/bss "
              "| step stack |\n|---|---|---|---|---|---|"),
    "pil": ("| bundle | instructions at q = 0.5 rad | at q = 1e4 rad | step stack, huge angles [B] "
            "| whole program stack [B] |\n|---|---|---|---|---|"),
}
#: A marked table: kind, bundle folders, the command, the table, the end marker.
MARKER = re.compile(r"<!-- table (\w+) ([^:>]+): written by ([^>]+?) -->\n(.*?)<!-- end of table \1 -->", re.S)


def size_table(dirs, labels=None) -> str:
    """The ``sizes`` table of the bundles ``dirs`` (header and one row each).

    Parameters
    ----------
    dirs : sequence of path-like
        Bundle directories.
    labels : sequence of str, optional
        The first column of each row (default: the last two parts of each path).

    Returns
    -------
    str
        The Markdown table, ending with a newline.

    Raises
    ------
    CompilerError
        arm-none-eabi-gcc missing or a build failed.
    ConfigError
        A directory that is not a bundle.
    """
    from codegen.cross import controller_name, cross_build, readme_row
    dirs = [Path(d) for d in dirs]
    labels = labels or ["/".join(d.resolve().parts[-2:]) for d in dirs]
    rows = [readme_row(lab, cross_build(d), controller_name(d)) for lab, d in zip(labels, dirs)]
    return "\n".join([TABLE_KINDS["sizes"], *rows]) + "\n"


def pil_table(dirs, labels=None) -> str:
    """The ``pil`` table of the bundles ``dirs``: each run under QEMU on a copy (nothing written into it).

    Parameters
    ----------
    dirs : sequence of path-like
        Bundle directories with their PIL files (float bundles, or ``python -m codegen.pil DIR``).
    labels : sequence of str, optional
        The first column of each row (default: the last two parts of each path).

    Returns
    -------
    str
        The Markdown table, ending with a newline: instructions of one step at 0.5 rad and at 1e4
        rad (with the change in per cent), the step's stack with huge angles, the whole program's.

    Raises
    ------
    CompilerError
        The toolchain or QEMU missing, or the run failed.
    ConfigError
        A directory without ``pil.mk``.
    """
    from codegen.pil import run_pil
    dirs = [Path(d) for d in dirs]
    labels = labels or ["/".join(d.resolve().parts[-2:]) for d in dirs]
    rows = []
    for lab, d in zip(labels, dirs):
        if not (d / "pil.mk").is_file():
            raise ConfigError(f"dirs: expected a bundle with pil.mk, got {str(d)!r}")
        with tempfile.TemporaryDirectory(prefix="fnnsmc-cg-tables-") as tmp:
            copy = Path(tmp) / "b"
            shutil.copytree(d, copy, ignore=shutil.ignore_patterns("build"))
            rep = run_pil(copy, duration=0.2)
        at = {a: n for a, n, _ in rep.angle_instructions}
        small, huge = at.get(0.5), at.get(1.0e4)
        if small is None or huge is None:
            raise CompilerError(f"pil: no instruction count at q = 0.5 and 1e4 rad in the output of {str(d)!r}")
        rows.append(f"| {lab} | {small:,} | {huge:,} ({100.0 * (huge - small) / small:+.1f} %) | "
                    f"{rep.stack_huge:,} | {rep.stack_program:,} |")
    return "\n".join([TABLE_KINDS["pil"], *rows]) + "\n"


def measure(kind: str, dirs, labels=None) -> str:
    """The table of ``kind`` (:data:`TABLE_KINDS`) for the bundles ``dirs``.

    Parameters
    ----------
    kind : {"sizes", "pil"}
        Which table.
    dirs : sequence of path-like
        Bundle directories.
    labels : sequence of str, optional
        The rows' first column.

    Returns
    -------
    str
        The Markdown table.

    Raises
    ------
    ConfigError
        An unknown kind, or as :func:`size_table` / :func:`pil_table`.
    CompilerError
        As :func:`size_table` / :func:`pil_table`.
    """
    if kind == "sizes":
        return size_table(dirs, labels)
    if kind == "pil":
        return pil_table(dirs, labels)
    raise ConfigError(f"kind: expected one of {', '.join(TABLE_KINDS)}, got {kind!r}")


def tables_in(text: str) -> list:
    """The marked tables of a README's text.

    Parameters
    ----------
    text : str
        The README.

    Returns
    -------
    list of tuple
        ``(kind, labels, command, table)`` per marked table, in order; ``labels`` the bundle
        folders (relative to the README's directory).
    """
    return [(m.group(1), m.group(2).split(), m.group(3), m.group(4)) for m in MARKER.finditer(text)]


def update(readme, *, only: str | None = None, check: bool = False) -> list:
    """Re-measure the marked tables of ``readme`` and write them in place (or only compare).

    Parameters
    ----------
    readme : path-like
        The README (``generated/README.md``); the markers' folders are relative to its directory.
    only : str, optional
        One kind of :data:`TABLE_KINDS` (default: every marked table).
    check : bool
        Write nothing; return the kinds whose table differs from the fresh measurement.

    Returns
    -------
    list of str
        The kinds whose table changed (``check=False``: rewritten) or differs (``check=True``).

    Raises
    ------
    ConfigError
        No marked table (of kind ``only``) in ``readme``, or an unknown kind.
    CompilerError
        A measurement failed.
    """
    path = Path(readme)
    text = path.read_text()
    if only is not None and only not in TABLE_KINDS:
        raise ConfigError(f"only: expected one of {', '.join(TABLE_KINDS)}, got {only!r}")
    if not any(only is None or t[0] == only for t in tables_in(text)):
        raise ConfigError(f"readme: expected a marked table{'' if only is None else ' ' + only} in {str(path)!r}")
    changed = []

    def fresh(m: re.Match) -> str:
        kind, labels, table = m.group(1), m.group(2).split(), m.group(4)
        if only is not None and kind != only:
            return m.group(0)
        new = measure(kind, [path.parent / lab for lab in labels], labels)
        if new != table:
            changed.append(kind)
        return m.group(0)[:m.start(4) - m.start(0)] + new + m.group(0)[m.end(4) - m.start(0):]

    new_text = MARKER.sub(fresh, text)
    if changed and not check:
        outputs.write_text(path, new_text, what="readme", newline="\n")
    return changed


def main(argv=None) -> int:
    """``python -m codegen.tables --update README [--only KIND] [--check]``, ``--record DIR...``, or ``KIND DIR...``.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success (with ``--check``: every table matches), 1 when ``--check`` found a stale
        table, 2 on a usage, configuration or build error (one line on stderr).
    """
    ap = argparse.ArgumentParser(prog="python -m codegen.tables", description=__doc__.splitlines()[0])
    ap.add_argument("args", nargs="*", help="KIND DIR...: print the table of KIND (sizes, pil) for the bundles")
    ap.add_argument("--update", metavar="README", help="re-measure and rewrite the marked tables of README")
    ap.add_argument("--only", choices=tuple(TABLE_KINDS), help="with --update: one kind of table")
    ap.add_argument("--check", action="store_true", help="with --update: compare only, exit 1 when one differs")
    ap.add_argument("--record", action="store_true",
                    help="DIR...: measure each bundle by PIL and rewrite the record its header's "
                         "execution-time clause states (codegen.measured); regenerate the bundles afterwards")
    ap.add_argument("--record-file", metavar="JSON", help="with --record: the record (default the package's)")
    a = ap.parse_args(argv)
    try:
        if a.record:
            if a.update or not a.args:
                raise ConfigError("args: expected --record DIR... (bundle directories), without --update")
            from codegen.measured import record_bundles
            for e in record_bundles(a.args, path=a.record_file):
                print(f"{e['bundle']}: key {e['key']}, worst-case step {e['worst']['instructions']:,} instructions, "
                      f"step stack {e['stack']['step_huge_angles']:,} B ({e['command']})")
            return 0
        if a.update:
            if a.args:
                raise ConfigError("args: --update takes no KIND DIR... (the README's markers name them)")
            changed = update(a.update, only=a.only, check=a.check)
            verb = "differ from a fresh measurement" if a.check else "rewritten"
            print(f"{a.update}: " + (f"tables {', '.join(changed)} {verb}" if changed else "every table up to date"))
            return 1 if (a.check and changed) else 0
        if len(a.args) < 2:
            raise ConfigError("args: expected KIND DIR... or --update README")
        print(measure(a.args[0], a.args[1:]), end="")
        return 0
    except (ConfigError, CompilerError) as err:
        print(f"python -m codegen.tables: {str(err).splitlines()[0]}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
