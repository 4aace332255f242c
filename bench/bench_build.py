"""Symbolic build, C generation and compile time (cold: an empty cache; warm: the cache hit) of
the simulator's closed-loop chunk, and with ``--paper`` the whole ``fnnsmc-cg paper`` cold and
warm (:func:`fnnsmc_cg.timing.build_times`, :func:`~fnnsmc_cg.timing.paper_times`).

Usage (from the repository root)::

    python -m bench.bench_build [--controllers fnnsmc pid af] [--rounds 3] [--paper]
"""
from __future__ import annotations

import argparse

from fnnsmc_cg import timing as benchmark


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controllers", nargs="+", default=["fnnsmc", "pid", "af"])
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--paper", action="store_true", help="also fnnsmc-cg paper, empty cache and warm")
    a = p.parse_args(argv)
    keys = ("build_s", "codegen_s", "compile_cold_s", "compile_warm_s")
    print("| controller | C lines | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 2) + "|")
    for name in a.controllers:
        r = benchmark.build_times(name, rounds=a.rounds)
        print(f"| {name} | {r['c_lines']} | " + " | ".join(benchmark._fmt(r[k]) for k in keys) + " |", flush=True)
    if a.paper:
        r = benchmark.paper_times()
        print(f"fnnsmc-cg paper: empty cache {benchmark._fmt(r['paper_cold_s'])} s, warm "
              f"{benchmark._fmt(r['paper_warm_s'])} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
