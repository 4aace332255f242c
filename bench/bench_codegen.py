"""Compile time vs run time of the generated C for each optimisation level, side by side in one run.

Two workloads, both through :func:`codegen.compile.compile_library` / ``casadi.external``:

* ``step``: the paper FNN-SMC step ``mapaccum``'ed over its state for ``--steps`` steps in one call
  (so the ~57 us Python call overhead is spread over many steps; per-step time reported), at
  inputs along the nominal reference plus 0.01 rad / 0.01 rad/s of noise;
* ``loop``: the closed-loop ``mapaccum`` chunk (:func:`fnnsmc_cg.sim.simulate.chunk_function`, FNN-SMC,
  nominal scenario, ``DEFAULT_CHUNK`` samples per call), which the simulator compiled before
  :class:`codegen.rollout.CompiledLoop`; per-sample time reported.  (On the compiled loop itself,
  measured side by side: -O0 32.3, -Og 15.9, -O1 12.1 ms per 10 s run; -O2 and -O3 within 3 % of
  -O1.)

For each flag set every library is compiled into a fresh cache (compile time = wall time of the
compiler), then the calls are timed round-robin over the flag sets (``--repeat`` rounds, median
per flag set), so drifts of the machine hit every column alike.  Ratios are relative to the
current default :data:`codegen.compile.DEFAULT_FLAGS`.

Usage::

    python -m bench.bench_codegen [--repeat 15] [--steps 10000] [--flags "-O0" "-O1" "-O2" "-O3"]
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import casadi as ca
import numpy as np

from codegen.compile import DEFAULT_FLAGS, compile_library, generate_source
from fnnsmc_cg import presets
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import DEFAULT_CHUNK, DEFAULT_N_SUB, chunk_function
from symbolic.control.closed_loop import closed_loop_sample


def workloads(steps: int):
    ctrl = presets.get_controller("fnnsmc")
    acc = ctrl.step.mapaccum(f"{ctrl.name}_bench_acc", steps, [6], [1])
    ins = acc.mx_in()
    tau, states, log = acc(*ins)
    # return only the last torque, state and log: converting the whole histories to Python would
    # dominate the time (the loop workload returns what the simulator records)
    step_acc = ca.Function(f"{ctrl.name}_bench_steps", ins, [tau[:, -1], states[:, -1], log[:, -1]])
    # inputs along the nominal reference with 0.01 rad of noise (realistic sliding variables: far
    # from the reference the memberships underflow to subnormals, which is slow and unrepresentative)
    rng = np.random.default_rng(0)
    n = ctrl.n
    sc = get_scenario("nominal")
    t = np.arange(steps) * ctrl.Ts
    q_des, qdot_des, qddot_des = (r.T for r in sc.reference_numpy(t))
    noise = lambda: 0.01 * rng.standard_normal((n, steps))  # noqa: E731
    step_args = [t[None, :], q_des + noise(), qdot_des + noise(), q_des, qdot_des, qddot_des, ctrl.x0, ctrl.p0]
    sample = closed_loop_sample(ctrl, sc.plant(), sc.reference_function(), sc.disturbance_function(), DEFAULT_N_SUB)
    K = DEFAULT_CHUNK
    loop = chunk_function(sample, sc.reference_function(), K, f"{ctrl.name}_bench_loop{K}")
    loop_args = [np.arange(K)[None, :] * ctrl.Ts, sc.x0, ctrl.x0, float(K - 1)]
    return [("step", step_acc, step_args, steps), ("loop", loop, loop_args, K)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=15)
    p.add_argument("--steps", type=int, default=10000)
    p.add_argument("--compiles", type=int, default=3, help="compiles per flag set (median)")
    p.add_argument("--flags", nargs="+", default=["-O0", "-O1", "-O2", "-O3"])
    args = p.parse_args(argv)
    flag_sets = [tuple(f.split()) for f in args.flags]
    default = tuple(DEFAULT_FLAGS)
    if default not in flag_sets:
        flag_sets.append(default)
    rows = []
    for wname, f, fargs, count in workloads(args.steps):
        src = generate_source(f)
        loaded, compile_s = {}, {}
        cache_root = tempfile.TemporaryDirectory(prefix="bench-codegen-")
        spent = {flags: [] for flags in flag_sets}
        for i in range(args.compiles):
            for j, flags in enumerate(flag_sets):  # round-robin, a fresh cache each time
                t0 = time.perf_counter()
                lib = compile_library(src, f.name(), flags=flags, cache_dir=f"{cache_root.name}/{i}_{j}")
                spent[flags].append(time.perf_counter() - t0)
                loaded[flags] = ca.external(f.name(), str(lib))
        compile_s = {flags: statistics.median(v) for flags, v in spent.items()}
        fargs = [ca.DM(a) for a in fargs]  # convert once, outside the timing
        for g in loaded.values():
            g(*fargs)  # warm up
        times = {flags: [] for flags in flag_sets}
        for _ in range(args.repeat):
            for flags in flag_sets:
                g = loaded[flags]
                t0 = time.perf_counter()
                g(*fargs)
                times[flags].append(time.perf_counter() - t0)
        ref_run = statistics.median(times[default]) / count
        ref_comp = compile_s[default]
        for flags in flag_sets:
            run = statistics.median(times[flags]) / count
            rows.append((wname, " ".join(flags), src.count("\n"), compile_s[flags], compile_s[flags] / ref_comp,
                         run * 1e6, run / ref_run))
        cache_root.cleanup()
    print(f"casadi {ca.__version__}; default flags {' '.join(default)}; repeat {args.repeat}; "
          f"step: {args.steps} FNN-SMC steps per call; loop: {DEFAULT_CHUNK} closed-loop samples per call")
    print("| workload | flags | C lines | compile [s] | compile / default | run per step [us] | run / default |")
    print("|---|---|---|---|---|---|---|")
    for w, fl, lines, c, cr, r, rr in rows:
        print(f"| {w} | {fl} | {lines} | {c:.2f} | {cr:.2f} | {r:.3f} | {rr:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
