"""The 10 s, 1 kHz closed loop side by side: the compiled loop, the whole warm ``simulate()``
call, the CasADi VM, NumPy and the batch rollout per run (:func:`fnnsmc_cg.timing.rollout_ms`),
for one or more controller presets.

Usage (from the repository root)::

    python -m bench.bench_rollout [--controllers fnnsmc pid] [--rounds 7] [--numpy-rounds 3]
"""
from __future__ import annotations

import argparse

from fnnsmc_cg import timing as benchmark


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controllers", nargs="+", default=["fnnsmc", "pid"])
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--numpy-rounds", type=int, default=3)
    a = p.parse_args(argv)
    m = benchmark.machine()
    print(f"{m['cpu']}, {m['cores']} cores, load {m['loadavg']}; median [min, max] in ms")
    keys = ("c_loop", "batch_per_run", "c_call", "c_call_cpu", "vm_loop", "vm_call", "numpy_loop", "numpy_call_cpu")
    print("| controller | " + " | ".join(keys) + " | numpy/c loop | vm/c loop |")
    print("|---" * (len(keys) + 3) + "|")
    for name in a.controllers:
        r = benchmark.rollout_ms(name, rounds=a.rounds, numpy_rounds=a.numpy_rounds)
        cells = [benchmark._fmt(r[k]) for k in keys]
        c = r["c_loop"]["median"]
        print(f"| {name} | " + " | ".join(cells) + f" | {r['numpy_loop']['median'] / c:.0f}x | "
              f"{r['vm_loop']['median'] / c:.1f}x |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
