"""Coverage-guided fuzzing of a bundle's C step: libFuzzer with AddressSanitizer and UBSan (clang).

Every bundle ships ``fuzz/fuzz.c`` (the harness, see its comment for how the fuzzer's bytes become the
inputs, the incoming state and the parameters) and the Makefile target ``fuzz``::

    make -C BUNDLE fuzz FUZZ_SECONDS=60          # clang -fsanitize=fuzzer,address,undefined

:func:`run_fuzzer` runs that target for a bounded time and reads libFuzzer's summary; from the
shell::

    python -m codegen.fuzz BUNDLE_DIR [--seconds 60] [--runs N] [--cc clang]

The properties (an ``abort()`` in the harness, reported by libFuzzer as a crash with the input
saved as ``build/crash-*``): the status is a documented code (0..5); with status 0 the torque, the
log and the new state are finite and the new state passes the controller's range check; with any
other status the fail-safe torque, log = 0, sat = 0 and the state is bit for bit unchanged; and the
ranges property (byte 0 bit 3): with plausible inputs, any parameter set the fuzzer picks (each
entry its default or any sign, binade, 0, inf or NaN) applied with ``<ctrl>_params_apply`` is either
rejected (``ERR_PARAM``: outside the header's valid ranges) or every following step returns status
0 with a finite torque within ``tau_max``: a value inside the ranges cannot make the step fail at
run time (the bounds of ``symbolic.control.controller.GAIN_MAX`` and the FNN-SMC's radii and
widths are what this checks).  ASan and UBSan
turn any out-of-bounds access, undefined shift, division by zero in an integer, ... into a crash as
well (floating-point division by zero is IEEE-defined and not reported).
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from symbolic.errors import CompilerError, ConfigError, check_scalar

__all__ = ["FuzzReport", "fuzzer_available", "run_fuzzer", "main"]

_DONE = re.compile(r"Done (\d+) runs in (\d+) second")
_CRASH = re.compile(r"(?:Test unit written to|artifact_prefix='[^']*'; Test unit written to) (\S+)")


@dataclass(frozen=True)
class FuzzReport:
    """What one bounded fuzzing run found.

    Attributes
    ----------
    runs : int
        Inputs executed (libFuzzer's count; 0 when it stopped on the first).
    seconds : float
        Wall time of the fuzzing itself as libFuzzer reports it [s] (the build not included).
    crashed : bool
        True when a property or a sanitizer failed (the process exited non-zero).
    crash_file : str or None
        The input that failed, as libFuzzer saved it (relative to the bundle), or None.
    output : str
        The last 4,000 characters of libFuzzer's output.
    """

    runs: int
    seconds: float
    crashed: bool
    crash_file: str | None
    output: str


def fuzzer_available(cc: str = "clang") -> bool:
    """True when ``cc`` builds and links a libFuzzer program with ASan and UBSan.

    Parameters
    ----------
    cc : str
        The compiler (default ``clang``; gcc has no libFuzzer).

    Returns
    -------
    bool
        Whether a one-line fuzz target compiled with ``-fsanitize=fuzzer,address,undefined``.
    """
    exe = shutil.which(cc)
    if exe is None:
        return False
    with tempfile.TemporaryDirectory(prefix="fnnsmc-cg-fuzz-") as tmp:
        src = Path(tmp, "t.c")
        src.write_text("#include <stddef.h>\n#include <stdint.h>\n"
                       "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n);\n"
                       "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; (void)n; return 0; }\n")
        r = subprocess.run([exe, "-fsanitize=fuzzer,address,undefined", str(src), "-o", str(Path(tmp, "t"))],
                           capture_output=True, text=True)
        return r.returncode == 0


def run_fuzzer(bundle_dir, *, seconds: float = 10.0, runs: int = -1, cc: str = "clang", seed: int = 1,
               flags: str | None = None, make: str = "make") -> FuzzReport:
    """Build ``build/fuzz`` in ``bundle_dir`` (``make fuzz``) and fuzz ``<ctrl>_step`` for at most ``seconds``.

    Parameters
    ----------
    bundle_dir : str or path-like
        A written bundle (with its ``fuzz/fuzz.c`` and ``Makefile``).
    seconds : float
        Time limit of the fuzzing [s], >= 1 (libFuzzer's ``-max_total_time``, whole seconds).
    runs : int
        Stop after this many inputs (``-runs``; -1: only the time limit).
    cc : str
        The compiler (``FUZZ_CC``).
    seed : int
        libFuzzer's ``-seed`` (a fixed seed replays the same inputs on the same build).
    flags : str, optional
        ``FUZZ_FLAGS`` instead of the Makefile's (``-std=c99 -O1 -g -fsanitize=fuzzer,address,undefined
        -fno-sanitize-recover=all``); e.g. ``-O0`` builds the paper kernel in 1 s instead of 5 s.
    make : str
        The make program.

    Returns
    -------
    FuzzReport
        Runs, time, and whether (and on which input) a property or sanitizer failed.

    Raises
    ------
    ConfigError
        ``bundle_dir`` has no ``fuzz/fuzz.c``/``Makefile``, or ``seconds``/``runs``/``seed`` out of range.
    CompilerError
        The compiler or make is missing, or the build failed (with the compiler's message).
    """
    d = Path(bundle_dir)
    if not (d / "fuzz" / "fuzz.c").is_file() or not (d / "Makefile").is_file():
        raise ConfigError(f"bundle_dir: expected a bundle with fuzz/fuzz.c and a Makefile, got {str(d)!r}")
    seconds = check_scalar("seconds", seconds, ConfigError)
    if not seconds >= 1:
        raise ConfigError(f"seconds: expected a time >= 1 s, got {seconds}")
    if not isinstance(runs, int) or isinstance(runs, bool) or runs < -1:
        raise ConfigError(f"runs: expected an integer >= -1, got {runs!r}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 1:
        raise ConfigError(f"seed: expected an integer >= 1, got {seed!r}")
    if shutil.which(cc) is None or shutil.which(make) is None:
        raise CompilerError(f"cc: {cc!r} or {make!r} not found on PATH (the fuzzer needs clang's libFuzzer)")
    cmd = [make, "--no-print-directory", f"FUZZ_CC={cc}"] + ([f"FUZZ_FLAGS={flags}"] if flags else []) + ["build/fuzz"]
    build = subprocess.run(cmd, cwd=d, capture_output=True, text=True)
    if build.returncode != 0:
        raise CompilerError(f"make build/fuzz failed in {str(d)!r}:\n{(build.stdout + build.stderr)[-3000:]}")
    (d / "build" / "corpus").mkdir(parents=True, exist_ok=True)
    cmd = ["build/fuzz", f"-max_total_time={int(seconds)}", f"-runs={runs}", f"-seed={seed}",
           "-print_final_stats=1", "-artifact_prefix=build/", "build/corpus"]
    r = subprocess.run(cmd, cwd=d, capture_output=True, text=True, timeout=seconds + 120)
    text = r.stdout + r.stderr
    done = _DONE.search(text)
    crash = _CRASH.search(text)
    execs = re.search(r"stat::number_of_executed_units:\s*(\d+)", text)
    n_runs = int(done.group(1)) if done else int(execs.group(1)) if execs else 0
    return FuzzReport(runs=n_runs, seconds=float(done.group(2)) if done else float("nan"),
                      crashed=r.returncode != 0, crash_file=crash.group(1) if crash else None, output=text[-4000:])


def main(argv=None) -> int:
    """``python -m codegen.fuzz BUNDLE_DIR [--seconds S] [--runs N] [--cc CC] [--seed K]``: fuzz, print a summary.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 when no property or sanitizer failed, 1 when one did (the input is named), 2 on a usage or
        build error.
    """
    ap = argparse.ArgumentParser(prog="python -m codegen.fuzz", description=__doc__.splitlines()[0])
    ap.add_argument("bundle_dir")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--runs", type=int, default=-1)
    ap.add_argument("--cc", default="clang")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    try:
        rep = run_fuzzer(args.bundle_dir, seconds=args.seconds, runs=args.runs, cc=args.cc, seed=args.seed)
    except (ConfigError, CompilerError) as e:
        print(f"error: {e}")
        return 2
    if rep.crashed:
        print(f"fuzz: a property or sanitizer failed after {rep.runs} runs; input {rep.crash_file}\n{rep.output}")
        return 1
    print(f"fuzz: {rep.runs} runs in {rep.seconds:g} s, no failure")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
