"""Cost of the sensing and actuation effects in the compiled loop, side by side with the ideal loop.

Rounds interleave the variants (ideal, every effect off but the tables given, encoder + noise +
delay + filter, everything), so that the load of the shared machine falls on all of them alike;
each variant is compiled (or found in the cache) before the first timed round.  The noise numbers
of a seed are drawn once per process (:func:`symbolic.control.sensing.noise_into` keeps them, and the compiled loop's inputs made of them):
``--cold-noise`` forgets them before every call, the cost of a first run (about 0.3 ms per 10 s of
2-joint noise here).  Times are the
sample loop of a warm :func:`fnnsmc_cg.sim.simulate.simulate` call (``loop_time``: the compiled
loop and the per-chunk Python, the noise numbers included) and the whole call.

Usage (from the repository root)::

    python -m bench.bench_sensing [--controllers fnnsmc pid] [--robot ur5] [--rounds 9] [--duration 10]
"""
from __future__ import annotations

import argparse
import statistics

from fnnsmc_cg import timing as benchmark
from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import forget_noise, simulate

#: The variants: name -> simulate() keyword arguments.
VARIANTS = {
    "ideal": {},
    "tables_off": dict(sensing=dict(encoder=0, noise=0.0, delay=0), actuation=dict(lag=0.0, delay=0, torque_step=0.0)),
    "enc_noise_delay_filter": dict(sensing=dict(encoder=4096, noise=1e-4, delay=1, velocity="filter",
                                                velocity_time_constant=0.005)),
    "all": dict(sensing=dict(encoder=4096, noise=1e-4, delay=1, velocity="filter", velocity_time_constant=0.005),
                actuation=dict(lag=0.002, delay=1, torque_step=0.01)),
}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controllers", nargs="+", default=["fnnsmc", "pid"])
    p.add_argument("--robot", default=None, help="an arm (default: the paper arm, scenario nominal)")
    p.add_argument("--rounds", type=int, default=9)
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--cold-noise", action="store_true",
                   help="forget the noise numbers before every call (a first run; default: a repeated run)")
    a = p.parse_args(argv)
    m = benchmark.machine()
    print(f"{m['cpu']}, {m['cores']} cores, load {m['loadavg']}; loop median / min [whole call, median] in ms over "
          f"{a.rounds} rounds; ratios median / min")
    print("| arm | controller | " + " | ".join(VARIANTS) + " | off/ideal | enc+noise+delay+filter/ideal | all/ideal |")
    print("|---" * (len(VARIANTS) + 5) + "|")
    sc = get_scenario("nominal" if a.robot is None else "sine", robot=a.robot)
    for name in a.controllers:
        ctrl = controller_for(name, a.robot)
        loop = {k: [] for k in VARIANTS}
        call = {k: [] for k in VARIANTS}
        for kw in VARIANTS.values():                      # compile / load once
            simulate(ctrl, sc, duration=a.duration, **kw)
        for _ in range(a.rounds):
            for k, kw in VARIANTS.items():
                if a.cold_noise:
                    forget_noise()
                r = simulate(ctrl, sc, duration=a.duration, **kw)
                loop[k].append(r.loop_time * 1e3)
                call[k].append(r.elapsed * 1e3)
        med = {k: statistics.median(v) for k, v in loop.items()}
        low = {k: min(v) for k, v in loop.items()}
        cells = [f"{med[k]:.2f} / {low[k]:.2f} [{statistics.median(call[k]):.2f}]" for k in VARIANTS]

        def ratio(k):
            return f"{med[k] / med['ideal']:.3f} / {low[k] / low['ideal']:.3f}"
        print(f"| {sc.robot_name} | {name} | " + " | ".join(cells) + f" | {ratio('tables_off')} | "
              f"{ratio('enc_noise_delay_filter')} | {ratio('all')} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
