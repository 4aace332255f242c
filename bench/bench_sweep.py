"""Sweep throughput and memory: wall time of ``fnnsmc-cg sweep`` for N runs, and the peak resident
memory of the sweep's processes, each N in a fresh interpreter (so the peaks are per N).

Usage (from the repository root)::

    python -m bench.bench_sweep [--runs 100 1000 10000] [--workers 2] [--controller fnnsmc] [--payload 0:5]

Prints, per N: wall time (building included), the CPU time of all the sweep's processes (on a
shared machine the wall time includes waiting for a core; CPU time / workers is the wall time on
an idle machine of that many cores), runs per second, the peak RSS of the parent and of the largest
worker process [MB].
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

_CHILD = r"""
import json, resource, sys, time
from fnnsmc_cg.sim.sweep import SweepSpec, run_sweep, parse_range
runs, workers, ctrl, payload, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
t0 = time.perf_counter()
res = run_sweep(SweepSpec((ctrl,), runs=runs, payload=parse_range("--payload", payload, 0.0), seed=1),
                workers=workers, out=out, plot=False, progress=False)
wall = time.perf_counter() - t0
ru_s, ru_c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"runs": runs, "wall_s": wall, "build_s": res.build_time,
                  "cpu_s": ru_s.ru_utime + ru_s.ru_stime + ru_c.ru_utime + ru_c.ru_stime,
                  "rss_parent_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "rss_child_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}))
"""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, nargs="+", default=[100, 1000])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--controller", default="fnnsmc")
    p.add_argument("--payload", default="0:5")
    a = p.parse_args(argv)
    print("| runs (10 s each) | workers | wall [s] | of which building [s] | CPU time, all processes [s] | runs/s | "
          "peak RSS parent [MB] | peak RSS largest worker [MB] |")
    print("|---|---|---|---|---|---|---|---|")
    for n in a.runs:
        with tempfile.TemporaryDirectory(prefix="bench-sweep-") as out:
            r = json.loads(subprocess.run([sys.executable, "-c", _CHILD, str(n), str(a.workers), a.controller,
                                           a.payload, out], check=True, capture_output=True, text=True).stdout)
        print(f"| {n} | {a.workers} | {r['wall_s']:.1f} | {r['build_s']:.1f} | {r['cpu_s']:.1f} | {n / r['wall_s']:.0f} | "
              f"{r['rss_parent_mb']:.0f} | {r['rss_child_mb']:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
