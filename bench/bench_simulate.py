"""Benchmarks of the simulator: RK4 sub-step convergence, and the speed of each backend side by side.

Usage::

    python -m bench.bench_simulate                 # all three parts
    python -m bench.bench_simulate --convergence   # n_sub = 1, 2, 4, 8 on nominal with PID (and FNN-SMC)
    python -m bench.bench_simulate --speed         # c / vm / numpy wall time, 10 s runs, ratios
    python -m bench.bench_simulate --agreement     # max |q| / |tau| differences between the backends
    python -m bench.bench_simulate --duration 0.5 --repeat 1   # a quick smoke run of every part

Convergence: max over the run and the joints of |q(n_sub) - q(n_sub = 8)| (and of the torque),
Ts = 1 ms, nominal scenario.  Every part runs ``--duration`` seconds (default 10 s, the paper's).  Speed: the best of ``--repeat`` runs of a whole 10 s simulation
(for "c" the library is compiled once before the timing, so the number is the cached run; the
first, compiling run is reported separately).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from fnnsmc_cg.presets import get_controller
from fnnsmc_cg.sim.simulate import simulate
from symbolic.errors import ConfigError


def _controllers(names):
    out = []
    for name in names:
        try:
            out.append((name, get_controller(name)))
        except ConfigError as err:
            print(f"# {name}: skipped ({err})")
    return out


def convergence(names, backend: str, duration: float) -> None:
    print(f"## RK4 sub-step convergence (nominal, Ts = 1 ms, {duration:g} s, backend {backend})")
    print("| controller | n_sub | max abs q - q(8) [rad] | max abs qdot - qdot(8) [rad/s] | "
          "max abs tau - tau(8) [N m] |")
    print("|---|---|---|---|---|")
    for name, ctrl in _controllers(names):
        runs = {k: simulate(ctrl, "nominal", backend=backend, n_sub=k, duration=duration) for k in (1, 2, 4, 8)}
        ref = runs[8]
        for k in (1, 2, 4):
            r = runs[k]
            print(f"| {name} | {k} | {np.abs(r.q - ref.q).max():.3e} | {np.abs(r.qdot - ref.qdot).max():.3e} | "
                  f"{np.abs(r.tau - ref.tau).max():.3e} |")


def speed(names, repeat: int, duration: float) -> None:
    N = int(round(duration / 1e-3))
    print(f"## Backend speed (nominal, {duration:g} s = {N} samples at Ts = 1 ms, n_sub default, best of {repeat})")
    print("whole call = simulate() wall time (build + compile lookup + loop); loop = the sample loop alone.")
    print("| controller | c first call (compiles) [s] | c call [s] | vm call [s] | numpy call [s] | "
          "c loop [us/sample] | vm loop [us/sample] | numpy loop [us/sample] | loop vm/c | loop numpy/c |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, ctrl in _controllers(names):
        t0 = time.perf_counter()
        first = simulate(ctrl, "nominal", backend="c", duration=duration)
        t_first = time.perf_counter() - t0
        call, loop = {}, {}
        for backend in ("c", "vm", "numpy"):
            calls, loops = [], []
            for _ in range(repeat):
                t0 = time.perf_counter()
                try:
                    r = simulate(ctrl, "nominal", backend=backend, duration=duration)
                except ConfigError:
                    break
                calls.append(time.perf_counter() - t0)
                loops.append(r.loop_time)
                if backend == "c" and r.backend != "c":
                    raise SystemExit("backend c fell back to vm: no compiler; the speed table would be wrong")
            call[backend] = min(calls) if calls else None
            loop[backend] = min(loops) / N * 1e6 if loops else None

        def fmt(x, spec=".3f"):
            return "n/a" if x is None else format(x, spec)

        def ratio(x):
            return "n/a" if x is None else f"{x / loop['c']:.1f}"
        print(f"| {name} | {t_first:.3f} ({first.backend}) | {fmt(call['c'])} | {fmt(call['vm'])} | "
              f"{fmt(call['numpy'])} | {fmt(loop['c'], '.2f')} | {fmt(loop['vm'], '.2f')} | "
              f"{fmt(loop['numpy'], '.1f')} | {ratio(loop['vm'])} | {ratio(loop['numpy'])} |")


def agreement(names, scenarios, duration: float) -> None:
    print(f"## Backend agreement ({duration:g} s runs): max over samples and joints of |q_a - q_b| [rad], "
          "|tau_a - tau_b| [N m]")
    print("| controller | scenario | vm-c q | vm-numpy q | c-numpy q | vm-c tau | vm-numpy tau | c-numpy tau |")
    print("|---|---|---|---|---|---|---|---|")
    for name, ctrl in _controllers(names):
        for sc in scenarios:
            r = {}
            for b in ("vm", "c", "numpy"):
                try:
                    r[b] = simulate(ctrl, sc, backend=b, duration=duration)
                except ConfigError:
                    r[b] = None

            def d(a, b, f):
                if r[a] is None or r[b] is None:
                    return "n/a"
                return f"{np.abs(getattr(r[a], f) - getattr(r[b], f)).max():.1e}"
            pairs = (("vm", "c"), ("vm", "numpy"), ("c", "numpy"))
            print(f"| {name} | {sc} | " + " | ".join(d(a, b, "q") for a, b in pairs) + " | "
                  + " | ".join(d(a, b, "tau") for a, b in pairs) + " |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--convergence", action="store_true")
    p.add_argument("--speed", action="store_true")
    p.add_argument("--agreement", action="store_true", help="max |q| and |tau| differences between backends")
    p.add_argument("--controllers", default="pid,fnnsmc", help="comma-separated preset names")
    p.add_argument("--backend", default="vm", help="backend of the convergence runs (default vm)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--duration", type=float, default=10.0, help="seconds per run of every part (default 10)")
    a = p.parse_args(argv)
    names = [x for x in a.controllers.split(",") if x]
    both = not (a.convergence or a.speed or a.agreement)
    if a.convergence or both:
        convergence(names, a.backend, a.duration)
    if a.speed or both:
        speed(names, a.repeat, a.duration)
    if a.agreement or both:
        agreement(names, ("nominal", "payload", "disturbance"), a.duration)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
