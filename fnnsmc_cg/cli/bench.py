"""``fnnsmc-cg bench``: its options and its handler; the measurements themselves are :mod:`fnnsmc_cg.timing`."""
from __future__ import annotations

import argparse
import sys
import time

from symbolic.jsonable import write_json

from fnnsmc_cg import cli as common
from fnnsmc_cg import timing

__all__ = ["add_arguments", "run"]

#: The defaults of ``--rule`` and ``--robot``.
RULES = (25, 100, 225, 625)
ROBOTS = ("paper", "planar3", "ur5", "panda")

#: What ``fnnsmc-cg bench --help`` says the command does (its description).
DESCRIPTION = """\
Time the generated code against its competitors, side by side in one run: the controller
step (C harness with gcc and clang, compiled from Python, CasADi VM, NumPy), the 10 s closed loop,
and the build, code generation and compile, cold and warm. Each figure is a median with its spread;
the machine is described in the output."""
#: Examples of ``fnnsmc-cg bench`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg bench --quick                                        # the paper preset, under a minute
fnnsmc-cg bench --json bench.json --rule 25 --rule 100 --robot paper --robot ur5
fnnsmc-cg bench --paper --json bench.json                      # also fnnsmc-cg paper, cold and warm"""


def add_arguments(s) -> None:
    """Declare the options of ``fnnsmc-cg bench`` on the argparse parser ``s``.

    Parameters
    ----------
    s : argparse.ArgumentParser
        The ``bench`` sub-command's parser.
    """
    s.add_argument("--quick", action="store_true", help="the paper preset only, fewer repeats (under a minute)")
    s.add_argument("--json", metavar="FILE", help="write every figure (medians, spreads, the machine) as JSON")
    s.add_argument("--rule", dest="rules", type=int, action=common.Append, default=None, metavar="K",
                   help=f"an FNN size of the rules table, a square number (repeatable; default "
                        f"{' '.join(map(str, RULES))})")
    s.add_argument("--robot", dest="robots", action=common.Append, default=None, metavar="ROBOT",
                   help=f"an arm of the joint-count table (repeatable; default {' '.join(ROBOTS)}: 2, 3, 6, 7 joints)")
    s.add_argument("--rules", dest="rules", type=int, nargs="+", action=common.Append, use="--rule K (repeatable)",
                   metavar="K", help=argparse.SUPPRESS)  # the 0.1 spelling, kept one release
    s.add_argument("--robots", dest="robots", nargs="+", action=common.Append, use="--robot ROBOT (repeatable)",
                   metavar="ROBOT", help=argparse.SUPPRESS)
    s.add_argument("--paper", action="store_true", help="also time fnnsmc-cg paper, cold and warm")


def run(args) -> int:
    """``fnnsmc-cg bench``: print the benchmark tables (:func:`fnnsmc_cg.timing.run_bench`,
    :func:`~fnnsmc_cg.timing.bench_table`); ``--json FILE`` writes the document.

    The JSON holds ``machine`` (CPU, cores, load, compiler versions), ``settings``, the headline
    figures of the paper preset ``step_ns_c`` (the C API step, gcc -O2, double), ``step_ns_c_kernel``,
    ``step_ns_c_clang``, ``step_us_compiled``, ``step_us_vm``, ``step_us_numpy``,
    ``step_speedup_vs_numpy``, ``rollout_ms_c`` (the compiled 10 s loop), ``rollout_ms_vm``,
    ``rollout_ms_numpy``, ``rollout_ms_batch``, ``rollout_speedup_vs_numpy``, ``rollout_speedup_vs_vm``,
    ``simulate_call_ms_c`` (the whole warm ``simulate()`` call), all medians, and the sections
    ``step``, ``rollout``, ``build`` (and ``fnn_rules``, ``joints``, ``paper``) with every median,
    min, max and quartile.

    Parameters
    ----------
    args : argparse.Namespace
        ``quick``, ``json``, ``rules``, ``robots``, ``paper``.

    Returns
    -------
    int
        0.

    Raises
    ------
    CompilerError
        No working C compiler.
    ConfigError
        A number of rules that is not a square, an unknown robot.
    """
    t0 = time.perf_counter()
    doc = timing.run_bench(quick=args.quick, rules=tuple(args.rules or RULES),
                           robots=tuple(args.robots or ROBOTS), paper=args.paper,
                           progress=lambda msg: print(f"bench: {msg} ...", file=sys.stderr, flush=True),
                           checkpoint=(lambda d: write_json(args.json, d)) if args.json else None)
    doc["elapsed_s"] = time.perf_counter() - t0
    print(timing.bench_table(doc))
    print(f"\n(bench: {doc['elapsed_s']:.1f} s wall; every figure a median of repeats, [min, max]; "
          "competitors interleaved in one run)")
    if args.json:
        write_json(args.json, doc)
    return 0
