"""The gate's cost on a warm ``fnnsmc-cg simulate`` (issue 21: at most about 1 s), measured side by side.

Each round runs the same ``simulate`` command twice in fresh processes, in alternating order: as
shipped (the quick closed-loop checks of :func:`fnnsmc_cg.loop_checks.gate`, a cache hit once
warm) and with the gate replaced by a no-op; one warm-up run of each first (the compile cache and
the verification cache filled).  Prints the per-round wall times, the medians, their difference
and ratio, and the gate's own in-process time on a cache hit.

Usage (from the repository root)::

    python -m bench.bench_gate [--rounds 5] [--robot ur5] [--controller fnnsmc] [--duration 2]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
_NO_GATE = ("import sys; import fnnsmc_cg.loop_checks as l; l.gate = lambda *a, **k: ([], None); "
            "from fnnsmc_cg.cli import main; raise SystemExit(main(sys.argv[1:]))")
_GATE = "import sys; from fnnsmc_cg.cli import main; raise SystemExit(main(sys.argv[1:]))"


def _run(code: str, argv: list) -> float:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code, *argv], check=True, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _in_process(robot, controller) -> float:
    from fnnsmc_cg import loop_checks, presets
    from fnnsmc_cg.scenarios import get_scenario

    sc = get_scenario("nominal" if robot is None else "sine", robot=robot)
    ctrl = presets.controller_for(controller, robot if robot is not None else sc.robot)
    loop_checks.gate(ctrl, sc, "bench")
    t0 = time.perf_counter()
    loop_checks.gate(ctrl, sc, "bench")
    return time.perf_counter() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--robot", default=None)
    p.add_argument("--controller", default="fnnsmc")
    p.add_argument("--duration", type=float, default=2.0)
    a = p.parse_args(argv)
    cmd = ["simulate", "--controller", a.controller, "--duration", str(a.duration), "--no-log"]
    if a.robot:
        cmd += ["--robot", a.robot]
    _run(_GATE, cmd)
    _run(_NO_GATE, cmd)    # warm-up: both caches filled
    with_gate, without = [], []
    for k in range(a.rounds):
        order = [(with_gate, _GATE), (without, _NO_GATE)]
        for out, code in (order if k % 2 == 0 else order[::-1]):
            out.append(_run(code, cmd))
        print(f"round {k + 1}: with gate {with_gate[-1]:.3f} s, without {without[-1]:.3f} s", flush=True)
    mg, mn = statistics.median(with_gate), statistics.median(without)
    print(f"fnnsmc-cg {' '.join(cmd)}: median with gate {mg:.3f} s, without {mn:.3f} s, "
          f"difference {mg - mn:+.3f} s, ratio {mg / mn:.3f}")
    print(f"gate in process, cache hit: {1e3 * _in_process(a.robot, a.controller):.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
