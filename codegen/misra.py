"""MISRA C:2012 findings of a bundle's controller sources (cppcheck's MISRA addon) and the deviation record.

:func:`misra_counts` runs Debian's ``cppcheck --addon=misra --std=c99`` on the four files firmware
needs (``<ctrl>.c``, ``<ctrl>_kernel.c`` and their headers, :attr:`codegen.bundle.Bundle.controller_files`)
and counts the findings per rule.  :data:`DEVIATIONS` is the record of the intended ones: each rule
the generated code deviates from, where and why.  A record file (``generated/MISRA/<preset>_<precision>.txt``,
:func:`record_text`) adds the measured count of each rule; :func:`check_counts` fails when a count
grows or a rule appears that the record does not have (CI: ``tests/test_misra.py``)::

    python -m codegen.misra generated/paper/float                     # the counts
    python -m codegen.misra generated/paper/float --record generated/MISRA/paper_float.txt   # check
    python -m codegen.misra generated/paper/float --write generated/MISRA/paper_float.txt    # re-record

The addon is run without the rule texts (MISRA's are licensed), so the findings name rules only.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Mapping

from symbolic.errors import CompilerError, ConfigError

__all__ = ["DEVIATIONS", "misra_available", "misra_counts", "record_text", "parse_record", "check_counts", "main"]

#: Rule -> (where, why the generated code deviates on purpose).
DEVIATIONS = {
    "2.2": ("kernel", "dead code: CasADi's (void)arg; casts of unused kernel parameters, and stores the optimiser "
                      "drops; kept so every kernel has one signature"),
    "2.3": ("wrapper", "unused type: the typedef that checks at compile time that the parameter struct has no "
                       "padding"),
    "2.5": ("kernel, header", "unused macros: CasADi's CASADI_PREFIX/casadi_* names and the size macros "
                              "(<ctrl>_N_LOG, ...) an integrator may use"),
    "8.7": ("wrapper", "external linkage used in one unit: the API functions, called by the integrator's code"),
    "8.9": ("wrapper", "file-scope objects used in one function: the read-only x0 and p0 tables, kept at file "
                       "scope so they go to flash once"),
    "10.3": ("kernel", "assignment across essential types: CasADi's truth values (a comparison, 0 or 1) stored "
                       "in real variables of the expression graph"),
    "10.4": ("kernel, wrapper", "operands of different essential types: reals against the integer constants 0 "
                                "and 1 of CasADi's logic, v * 0 of the finiteness sums"),
    "10.5": ("wrapper", "cast of a Boolean to uint32_t: the saturation bit mask out.sat"),
    "10.8": ("kernel", "cast of a composite expression: the exponent field (k + 127) << 23 of 2^k in the inline "
                       "exponential"),
    "11.5": ("wrapper", "void pointer to object pointer: the parameter bank's word-by-word volatile copies "
                        "through a union of the struct and its reals"),
    "12.1": ("kernel", "implicit precedence: CasADi's expressions (a*b+c); each is one operation per statement"),
    "12.3": ("kernel, wrapper", "comma operator: cppcheck reads the declarations a00, a01, ... as one"),
    "14.4": ("wrapper, kernel", "non-Boolean controlling expressions: the int 0/1 results of the checks "
                                "(if (!params_vector(...))) and CasADi's a!=0? selects"),
    "15.5": ("wrapper, kernel", "more than one exit: each error path returns its status at once (the state is "
                                "left unchanged), and CasADi's kernels return 0"),
    "16.6": ("kernel", "switch with fewer than two clauses: CasADi's sparsity and name functions"),
    "17.7": ("wrapper", "unused return value: the parameter bank's apply on a switch (its failure is the next "
                        "step's status)"),
    "18.4": ("wrapper", "pointer arithmetic: all_finite(state->x + a, n) on a run of the state"),
    "19.2": ("wrapper", "union: the parameter struct as its reals, for the bank's volatile copies"),
    "20.10": ("kernel", "# and ## operators: CasADi's CASADI_PREFIX name macro"),
}

_FINDING = re.compile(r"^(?P<file>[^:\n]+):\d+:\d+: \w+: [^\n]*\[misra-c2012-(?P<rule>[\d.]+)\]$", re.M)
_RECORD_ROW = re.compile(r"^(?P<rule>\d+\.\d+)\s+(?P<count>\d+)\s+", re.M)


def misra_available() -> bool:
    """True when ``cppcheck`` is on PATH (its MISRA addon ships with Debian's package)."""
    return shutil.which("cppcheck") is not None


def misra_counts(bundle_dir, controller: str | None = None) -> dict[str, int]:
    """Findings per MISRA rule of a bundle's controller sources (cppcheck ``--addon=misra``).

    Parameters
    ----------
    bundle_dir : str or path-like
        A bundle (its ``controller/`` folder is read) or a controller-only directory
        (``codegen --controller-only``), with ``<ctrl>.c``, ``<ctrl>.h``, ``<ctrl>_kernel.c`` and
        ``<ctrl>_kernel.h``.
    controller : str, optional
        ``<ctrl>`` (default: the one ``*_kernel.h`` of the directory).

    Returns
    -------
    dict of str to int
        Rule (``"10.4"``) -> number of findings, sorted by rule.

    Raises
    ------
    ConfigError
        Not a bundle directory.
    CompilerError
        cppcheck is missing or fails.
    """
    d = Path(bundle_dir)
    if (d / "controller").is_dir():       # a whole bundle: its controller/ folder (else a flat controller-only one)
        d = d / "controller"
    if controller is None:
        heads = sorted(p.name[:-len("_kernel.h")] for p in d.glob("*_kernel.h"))
        heads = [h for h in heads if h != "sim"]
        if len(heads) != 1:
            raise ConfigError(f"bundle_dir: expected a bundle with one <ctrl>_kernel.h, got {str(d)!r}")
        controller = heads[0]
    names = [f"{controller}.c", f"{controller}.h", f"{controller}_kernel.c", f"{controller}_kernel.h"]
    if not all((d / n).is_file() for n in names):
        raise ConfigError(f"bundle_dir: expected {', '.join(names)} in {str(d)!r}")
    if not misra_available():
        raise CompilerError("cppcheck: not found on PATH (Debian: apt-get install cppcheck)")
    with tempfile.TemporaryDirectory(prefix="fnnsmc-cg-misra-") as tmp:   # the controller's files alone
        for n in names:
            shutil.copyfile(d / n, Path(tmp) / n)
        run = subprocess.run(["cppcheck", "--addon=misra", "--std=c99", "--quiet", "-I.", names[0], names[2]],
                             cwd=tmp, capture_output=True, text=True, check=False)
    if run.returncode != 0:
        raise CompilerError(f"cppcheck --addon=misra failed ({run.returncode}): {run.stderr[-2000:]}")
    counts: dict[str, int] = {}
    for m in _FINDING.finditer(run.stderr):
        counts[m.group("rule")] = counts.get(m.group("rule"), 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: tuple(int(x) for x in kv[0].split("."))))


def record_text(counts: Mapping[str, int], title: str) -> str:
    """The deviation record of ``counts``: one row per rule (rule, count, where, why), then the total.

    Parameters
    ----------
    counts : mapping of str to int
        Rule (``"10.3"``) -> number of findings, as :func:`misra_counts` returns it.
    title : str
        What was checked (the bundle directory), written in the record's first line.

    Returns
    -------
    str
        The record's text, ``#`` comment lines and one row per rule, ending in a newline.
    """
    lines = [f"# MISRA C:2012 deviation record: {title}",
             "# cppcheck --addon=misra --std=c99 on the controller's four files (codegen.misra); a count that",
             "# grows, or a rule not listed, fails CI (tests/test_misra.py).",
             "# rule  count  where: why"]
    for rule, n in counts.items():
        where, why = DEVIATIONS.get(rule, ("?", "NOT IN THE RECORD: review before recording"))
        lines.append(f"{rule:<6} {n:>5}  {where}: {why}")
    lines.append(f"# total {sum(counts.values())}")
    return "\n".join(lines) + "\n"


def parse_record(text: str) -> dict[str, int]:
    """Rule -> recorded count of a record written by :func:`record_text`.

    Parameters
    ----------
    text : str
        The record file's text (comment lines are skipped).

    Returns
    -------
    dict of str to int
        Rule -> the count recorded for it.
    """
    return {m.group("rule"): int(m.group("count")) for m in _RECORD_ROW.finditer(text)}


def check_counts(counts: Mapping[str, int], recorded: Mapping[str, int]) -> list[str]:
    """The rules whose count grew past the record or that the record lacks (empty: the check passes).

    Parameters
    ----------
    counts : mapping of str to int
        Rule -> number of findings now (:func:`misra_counts`).
    recorded : mapping of str to int
        Rule -> the count the deviation record allows (:func:`parse_record`).

    Returns
    -------
    list of str
        One line per problem: a rule not in the record, a count above its recorded one, or a recorded
        rule without a reason in :data:`DEVIATIONS`; empty when the check passes.
    """
    bad = []
    for rule, n in counts.items():
        if rule not in recorded:
            bad.append(f"{rule}: {n} findings, not in the record")
        elif n > recorded[rule]:
            bad.append(f"{rule}: {n} findings, {recorded[rule]} recorded")
        elif rule not in DEVIATIONS:
            bad.append(f"{rule}: recorded without a reason in codegen.misra.DEVIATIONS")
    return bad


def main(argv=None) -> int:
    """``python -m codegen.misra BUNDLE_DIR [--record FILE | --write FILE]``: 0 ok, 1 a count grew, 2 bad input.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments after the program name; None reads :data:`sys.argv`.

    Returns
    -------
    int
        The exit code: 0 the counts are within the record (or none was given), 1 a count grew or a rule
        is missing from the record, 2 bad input (no bundle, cppcheck failed).
    """
    ap = argparse.ArgumentParser(prog="python -m codegen.misra", description=__doc__.split("\n", 1)[0])
    ap.add_argument("bundle_dir")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--record", help="check the counts against this record file")
    g.add_argument("--write", help="write the counts as the record file")
    args = ap.parse_args(argv)
    try:
        counts = misra_counts(args.bundle_dir)
    except (ConfigError, CompilerError) as err:
        print(f"codegen.misra: {err}", file=sys.stderr)
        return 2
    text = record_text(counts, str(Path(args.bundle_dir)).replace("\\", "/"))
    if args.write:
        Path(args.write).parent.mkdir(parents=True, exist_ok=True)
        Path(args.write).write_text(text)
    print(text, end="")
    if args.record:
        bad = check_counts(counts, parse_record(Path(args.record).read_text()))
        for b in bad:
            print(f"codegen.misra: {b}", file=sys.stderr)
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
