"""The checked-in record of PIL measurements, and the execution-time clause of a controller header (issue 24, item 3).

A bundle's header states its worst-case step as measured by processor-in-the-loop under QEMU
(:func:`codegen.pil.run_pil`).  Generation must stay fast and byte-identical without QEMU, so the
figures come from a record checked in beside the templates (:data:`RECORD_PATH`, JSON), written by
``python -m codegen.tables --record DIR...`` (:func:`record_bundles`), never by the generator.

Each entry is keyed by :func:`record_key`: a SHA-256 digest of everything the measurement depends
on, computed by the generator before the clause is written -- the controller's C (header without
the clause, ``<ctrl>.c``, the kernel unit), the simulated plant and closed loop (``sim/``, which the
PIL run records its inputs from), the PIL files (:func:`codegen.pil.pil_sources`), the precision and
the controller's name, every file without the banner (so the command that generated the bundle
does not matter).  The header prints its key (``PIL record key sha256 ...``); ``--record`` reads it
from the header of the bundle it measures and files the figures under it.  A record entry for
any other code (another preset, a prefix, a changed template, a user's own arm) never matches:
the header then says the bundle was not measured and names the command that measures it.
"""
from __future__ import annotations

import datetime
import hashlib
import json
import re
import shutil
import subprocess
import tempfile
import textwrap
from importlib import resources
from pathlib import Path
from typing import Mapping, Sequence

from codegen.escape import c_comment
from symbolic.errors import CompilerError, ConfigError
from symbolic import outputs

__all__ = ["RECORD_PATH", "PLACEHOLDER", "PIL_COMMAND", "PIL_RECORD_DURATION", "record_key", "load_record",
           "lookup", "header_clause", "header_key", "measure_bundle", "record_bundles"]

RECORD_PATH = "templates/pil_measured.json"
"""The record, relative to the ``codegen`` package (shipped as package data with the templates)."""

PLACEHOLDER = "@@PIL_EXECUTION_TIME@@"
"""What the generator renders in place of the clause before computing the key."""

PIL_RECORD_DURATION = 0.2
"""Recorded closed-loop time of a measurement [s] (QEMU's ``-icount`` makes the counts deterministic)."""

PIL_COMMAND = f"make -f pil.mk pil PIL_DURATION={PIL_RECORD_DURATION!r}"
"""The command a measurement runs in the bundle directory (the record's ``command``)."""

_KEY = re.compile(r"PIL record key sha256 ([0-9a-f]{16})")
_DIGESTS = re.compile(r"sha256 model ([0-9a-f]{16}), controller ([0-9a-f]{16}), parameters ([0-9a-f]{16})")
_WIDTH = 100


def record_key(precision: str, controller: str, files: Mapping[str, str], pil_files: Mapping[str, str],
               banner: str = "") -> str:
    """The record key of a bundle: SHA-256 (first 16 hex digits) of what its PIL figures depend on.

    Parameters
    ----------
    precision : str
        ``"float"`` or ``"double"``.
    controller : str
        The controller name (the C prefix).
    files : mapping of str to str
        The controller's and the closed loop's files, name -> text, the header with
        :data:`PLACEHOLDER` where the clause goes (the generator's texts before SPDX lines).
    pil_files : mapping of str to str
        :func:`codegen.pil.pil_sources` of that header (the PIL harness and its flags).
    banner : str
        The bundle's banner as written in the files; removed from every text before hashing.

    Returns
    -------
    str
        16 lower-case hex digits.
    """
    h = hashlib.sha256()
    for part in (precision, controller):
        h.update(part.encode() + b"\0")
    for group in (files, pil_files):
        for name in sorted(group):
            text = group[name].replace(banner, "") if banner else group[name]
            h.update(name.encode() + b"\0" + text.encode() + b"\0")
    return h.hexdigest()[:16]


def load_record(path=None) -> dict:
    """The measurement record: ``{key: entry}``.

    Parameters
    ----------
    path : path-like, optional
        A record file (default the package's :data:`RECORD_PATH`); a missing file is an empty record.

    Returns
    -------
    dict
        Key -> entry (a dict with the fields :func:`measure_bundle` writes).

    Raises
    ------
    ConfigError
        The file is not a record (JSON with an ``entries`` list of objects, each with a ``key``).
    """
    if path is None:
        res = resources.files("codegen").joinpath(RECORD_PATH)
        text = res.read_text() if res.is_file() else '{"entries": []}'
        where = f"codegen/{RECORD_PATH}"
    else:
        p = Path(path)
        text = p.read_text() if p.is_file() else '{"entries": []}'
        where = str(p)
    try:
        data = json.loads(text)
        entries = data["entries"]
        return {e["key"]: e for e in entries}
    except (ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"record: expected JSON with a list 'entries' of objects with a 'key' in {where!r}, "
                          f"got an error: {err}") from None


def lookup(key: str, record: Mapping[str, Mapping] | None = None) -> Mapping | None:
    """The record's entry for ``key``, or None.

    Parameters
    ----------
    key : str
        :func:`record_key` of the bundle.
    record : mapping, optional
        :func:`load_record`'s result (default: the package's record).

    Returns
    -------
    mapping or None
        The entry whose key is ``key``; None when the bundle was not measured.
    """
    record = load_record() if record is None else record
    entry = record.get(key)
    return entry if entry is not None and entry.get("key") == key else None


def _angle(a) -> str:
    return f"{float(a):g}"


def header_clause(key: str, entry: Mapping | None, *, has_pil: bool) -> str:
    """The execution-time paragraph of a controller header (comment lines ``" * ..."``, no final newline).

    Parameters
    ----------
    key : str
        :func:`record_key` of the bundle (printed, so ``--record`` files a measurement under it).
    entry : mapping or None
        The record's entry for ``key`` (:func:`lookup`); None: not measured.
    has_pil : bool
        The bundle has ``pil.mk`` (float bundles); else the clause names ``python -m codegen.pil``.

    Returns
    -------
    str
        With an entry: "Execution time: worst-case step measured by PIL: N instructions at q = ...
        (QEMU mps2-an386 V, arm-none-eabi-gcc X, `command`, date; ...)"; without: "not measured
        for this bundle: run `make -f pil.mk pil`".
    """
    if entry is None:
        run = "`make -f pil.mk pil`" if has_pil else "`python -m codegen.pil DIR`, then `make -f pil.mk pil`"
        text = (f"Execution time: not measured for this bundle: run {run} in the bundle directory "
                f"(QEMU mps2-an386, arm-none-eabi-gcc) and read its 'pil: instructions at q = ... rad' lines "
                f"and stack high-water mark.")
    else:
        worst = entry["worst"]
        at = sorted(entry["instructions_at"])
        loop = entry["closed_loop"]
        where = (f"at q = {_angle(worst['angle'])} rad" if worst.get("angle") is not None
                 else f"in the recorded closed loop ({loop['steps']} steps)")
        text = (f"Execution time: worst-case step measured by PIL: {worst['instructions']:,} instructions {where} "
                f"({entry['machine']} {entry['qemu']}, {entry['toolchain']}, `{entry['command']}`, "
                f"{entry['date']}; the most of one step with every joint at q = "
                f"{', '.join(_angle(a) for a, _ in at)} rad ({', '.join(f'{n:,}' for _, n in at)}) and of the "
                f"{loop['steps']} steps of the recorded closed loop ({loop['min']:,} to {loop['max']:,}); step "
                f"stack {entry['stack']['step_huge_angles']:,} B with huge angles, libm included).  QEMU counts "
                f"instructions, not cycles.")
    # a command in backticks stays on one line: its spaces are not break points
    text = re.sub(r"`[^`]*`", lambda m: m.group(0).replace(" ", "\0"), c_comment(text, "entry"))
    lines = [ln.replace("\0", " ") for ln in
             textwrap.wrap(text, _WIDTH - 3, break_on_hyphens=False, break_long_words=False)]
    lines.append(f"PIL record key sha256 {key} (codegen/{RECORD_PATH}).")
    return "\n".join(" * " + ln for ln in lines)


def header_key(header: str) -> str:
    """The record key a bundle header prints.

    Parameters
    ----------
    header : str
        The text of ``controller/<ctrl>.h``.

    Returns
    -------
    str
        The 16 hex digits after ``PIL record key sha256``.

    Raises
    ------
    ConfigError
        The header prints no key (generated before the record existed: regenerate it).
    """
    m = _KEY.search(header)
    if m is None:
        raise ConfigError("header: expected a line 'PIL record key sha256 ...' (a bundle generated by this "
                          "version; regenerate it), found none")
    return m.group(1)


def _tool_version(cmd: Sequence[str]) -> str:
    run = subprocess.run(list(cmd), capture_output=True, text=True, check=True)
    return run.stdout.strip().splitlines()[0]


def measure_bundle(bundle_dir, label: str | None = None, *, date: str | None = None) -> dict:
    """Run PIL on a copy of a bundle and return its record entry (nothing is written into the bundle).

    Parameters
    ----------
    bundle_dir : path-like
        A bundle directory (``controller/<ctrl>.h`` printing its key); a bundle without ``pil.mk``
        (double) gets the PIL files in the copy (:func:`codegen.pil.write_pil`).
    label : str, optional
        The ``bundle`` field (default the last two parts of the path, e.g. ``paper/float``).
    date : str, optional
        The ``date`` field (default today, UTC, ``YYYY-MM-DD``).

    Returns
    -------
    dict
        ``key``, ``bundle``, ``controller``, ``precision``, ``banner_sha256`` (model, controller,
        parameters), ``instructions_at`` (``[angle [rad], instructions of one step]`` by angle),
        ``closed_loop`` (steps, min, mean, max), ``worst`` (instructions, angle or None for the
        closed loop), ``stack`` [B] (step, step_huge_angles, program), ``command``, ``machine``,
        ``qemu``, ``toolchain``, ``date``.

    Raises
    ------
    ConfigError
        Not a bundle, or its header prints no key.
    CompilerError
        The toolchain or QEMU missing, the run failed, or the comparison with the host failed.
    """
    from codegen.pil import run_pil, write_pil
    d = Path(bundle_dir)
    headers = sorted(p for p in (d / "controller").glob("*.h") if not p.name.endswith("_kernel.h")) \
        if (d / "controller").is_dir() else []
    if len(headers) != 1:
        raise ConfigError(f"bundle_dir: expected a bundle with one controller/<ctrl>.h, got {str(d)!r}")
    header = headers[0].read_text()
    key = header_key(header)
    real = re.search(r"\btypedef\s+(float|double)\s+\w+_real\s*;", header)
    digests = _DIGESTS.search(header.split("\n", 1)[0])
    command = PIL_COMMAND if (d / "pil.mk").is_file() else f"python -m codegen.pil . && {PIL_COMMAND}"
    with tempfile.TemporaryDirectory(prefix="fnnsmc-cg-record-") as tmp:
        copy = Path(tmp) / "b"
        shutil.copytree(d, copy, ignore=shutil.ignore_patterns("build"))
        if not (copy / "pil.mk").is_file():
            write_pil(copy)
        rep = run_pil(copy, duration=PIL_RECORD_DURATION)
    if not rep.passed:
        raise CompilerError(f"{command} in {str(d)!r}: the target's outputs differ from the host's; not recorded")
    at = [[a, n] for a, n, _ in sorted(rep.angle_instructions)]
    if not {0.5, 1.0e4} <= {a for a, _ in at}:
        raise CompilerError(f"pil: no instruction count at q = 0.5 and 1e4 rad in the output of {str(d)!r}")
    a_worst = max(rep.angle_instructions, key=lambda r: r[1])
    worst = ({"instructions": a_worst[1], "angle": a_worst[0]} if a_worst[1] >= rep.instructions[2]
             else {"instructions": rep.instructions[2], "angle": None})
    gcc = _tool_version(["arm-none-eabi-gcc", "-dumpversion"])
    qemu = re.search(r"version (\S+)", _tool_version(["qemu-system-arm", "--version"]))
    return {"key": key, "bundle": label or "/".join(d.resolve().parts[-2:]),
            "controller": headers[0].name[:-2], "precision": real.group(1) if real else "?",
            "banner_sha256": dict(zip(("model", "controller", "parameters"), digests.groups())) if digests else {},
            "instructions_at": at,
            "closed_loop": {"steps": rep.samples, "min": rep.instructions[0], "mean": rep.instructions[1],
                            "max": rep.instructions[2]},
            "worst": worst,
            "stack": {"step": rep.stack, "step_huge_angles": rep.stack_huge, "program": rep.stack_program},
            "command": command, "machine": "QEMU mps2-an386", "qemu": qemu.group(1) if qemu else "?",
            "toolchain": f"arm-none-eabi-gcc {gcc}",
            "date": date or datetime.datetime.now(datetime.timezone.utc).date().isoformat()}


def record_bundles(dirs, labels=None, *, path=None) -> list:
    """Measure the bundles ``dirs`` (:func:`measure_bundle`) and rewrite the record (atomically).

    An entry with the same key or the same ``bundle`` label is replaced; the others are kept.

    Parameters
    ----------
    dirs : sequence of path-like
        Bundle directories.
    labels : sequence of str, optional
        Their ``bundle`` fields (default the last two parts of each path).
    path : path-like, optional
        The record file (default the package's :data:`RECORD_PATH`, in the source tree).

    Returns
    -------
    list of dict
        The new entries, in the order of ``dirs``.

    Raises
    ------
    ConfigError
        As :func:`measure_bundle` and :func:`load_record`.
    CompilerError
        As :func:`measure_bundle`.
    """
    dirs = [Path(d) for d in dirs]
    labels = list(labels) if labels else [None] * len(dirs)
    target = Path(path) if path is not None else Path(__file__).resolve().parent / RECORD_PATH
    record = load_record(target)
    new = [measure_bundle(d, lab) for d, lab in zip(dirs, labels)]
    for e in new:
        record = {k: v for k, v in record.items() if k != e["key"] and v.get("bundle") != e["bundle"]}
        record[e["key"]] = e
    entries = sorted(record.values(), key=lambda e: (e.get("bundle", ""), e["key"]))
    doc = {"about": "PIL measurements of generated bundles under QEMU, keyed by the record key each "
                    "controller header prints (codegen/measured.py). Written by python -m codegen.tables "
                    "--record DIR...; do not edit.",
           "entries": entries}
    outputs.write_text(target, json.dumps(doc, indent=1, sort_keys=True) + "\n", what="record", newline="\n")
    return new
