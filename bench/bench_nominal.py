"""Matrix vs recursive Newton-Euler nominal terms: generated C size, instructions, compile and step time.

For each arm (the paper arm, the Puma 560, the shipped robot files) and each controller
(FNN-SMC with the per-joint FNN and the gains of :mod:`fnnsmc_cg.tuning`, the FNN-free SMC, computed
torque), built with ``nominal="matrix"`` and ``nominal="rnea"`` (:mod:`symbolic.model.rnea`), it reports:

* ``build``: Python time to build the controller step (``casadi.Function``);
* ``codegen``: time and size of :func:`codegen.compile.generate_source`;
* ``n_instr``: ``Function.n_instructions()``;
* ``gcc``: wall time of ``gcc -O2 -c`` on the generated file;
* ``step``: C time per call of the step, measured by a C harness (no Python in the loop): the
  step is called ``--calls`` times with its ``state_next`` fed back and ``q`` nudged every call,
  best of ``--repeat`` runs (many short windows: on a shared machine the best one is the least
  disturbed; repeat the command and compare the paper arm's row, 0.36 us when undisturbed).

``--forward`` measures the plant's forward dynamics the same way: ``RobotModel.forward`` (the
inlined ``M``, Christoffel ``C`` and ``L D L^T``) against :func:`symbolic.model.rnea.forward_dynamics_function`
(``crba``: RNEA bias + composite-rigid-body ``M`` + ``L D L^T``; ``aba``: articulated-body).

``--paper-peaks`` instead measures what the safety layer's defaults of the paper presets must stay
above (:data:`fnnsmc_cg.presets.SAFETY`, ``docs/assumptions.md``): per preset and joint the
largest ``|tau|``, ``|e|`` and ``|integral|`` (``sigma = int s dt`` of the FNN-SMC/SMC, ``int e dt``
of the PID and CT, both the forward-Euler sums of the logged signal) over the runs of
``fnnsmc-cg paper`` (the four compared controllers in the three scenarios, the Theta_w study, eq.
(20) as printed, the full compensation) and, for CT, the three scenarios.

Usage (from the repository root)::

    python -m bench.bench_nominal [--arms paper puma560 ur5 panda] [--controllers fnnsmc smc ct]
                                  [--compensation paper] [--forward] [--calls 2000] [--repeat 101]
    python -m bench.bench_nominal --paper-peaks
    python -m bench.bench_nominal --presets pid fnnsmc     # the paper presets' C step time

``--presets`` times the paper presets' steps the same way (with their run-time parameters ``p0``
as the last input when the step takes them, so the same command runs on an older tree).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from codegen.compile import generate_source
from fnnsmc_cg import tuning
from symbolic.control.baselines import CTGains, ct_controller, smc_controller
from symbolic.control.fnnsmc import fnnsmc_controller
from symbolic.model.rnea import forward_dynamics_function
from symbolic.model.robot import paper_arm, puma560
from symbolic.model.toml_file import load_robot_file
from symbolic.model.toml_file import shipped_robots

TS = 1e-3
OPT = "-O2"

_MAIN = r"""
#include <math.h>
#include <stdio.h>
#include <time.h>
typedef double casadi_real;
typedef long long int casadi_int;
int %(fn)s(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
%(decls)s
static casadi_int iw[%(sz_iw)d + 1];
static casadi_real w[%(sz_w)d + 1];
int main(void) {
  const casadi_real* arg[%(sz_arg)d + 1] = {%(args)s};
  casadi_real* res[%(sz_res)d + 1] = {%(ress)s};
  volatile casadi_real sink = 0;
  double best = 1e30;
  for (int r = 0; r < %(repeat)d; ++r) {
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long k = 0; k < %(calls)d; ++k) {
      in%(nudge)d[0] = base_nudge + 1e-7 * (double)(k & 15);
      %(fn)s(arg, res, iw, w, 0);
%(feedback)s
      sink += out0[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double ns = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / %(calls)d;
    if (ns < best) best = ns;
  }
  printf("%%.1f\n", best);
  return sink != sink;
}
"""


def _c_number(v: float) -> str:
    """A C literal for ``v`` (a limit that is off is inf: ``INFINITY`` of math.h)."""
    return repr(v) if np.isfinite(v) else ("INFINITY" if v > 0 else "-INFINITY")


def _c_array(name: str, values) -> str:
    vals = ", ".join(_c_number(float(v)) for v in np.ravel(values)) or "0"
    return f"static casadi_real {name}[{max(1, np.size(values))}] = {{{vals}}};"


def c_step_time(f: ca.Function, inputs: list, *, feedback: tuple | None = None, nudge: int = 1, calls: int = 2000,
                repeat: int = 101, workdir: Path) -> tuple:
    """Generate, compile (gcc -O2) and time ``f`` in C alone.

    Parameters
    ----------
    f : casadi.Function
    inputs : list of array_like
        One value per input of ``f`` (dense).
    feedback : (int, int), optional
        ``(output, input)``: copy that output into that input after every call (a controller's state).
    nudge : int
        Input whose first entry is nudged every call (keeps the compiler from hoisting the call).
    calls, repeat : int
        Calls per timed run, runs (the best is reported).
    workdir : Path

    Returns
    -------
    tuple
        ``(source_bytes, codegen_s, gcc_s, ns_per_call)``.
    """
    t0 = time.perf_counter()
    src = generate_source(f)
    codegen_s = time.perf_counter() - t0
    fn = f.name()
    (workdir / "gen.c").write_text(src)
    decls = [_c_array(f"in{i}", v) for i, v in enumerate(inputs)]
    decls += [f"static casadi_real out{i}[{max(1, f.nnz_out(i))}];" for i in range(f.n_out())]
    decls.append(f"static const double base_nudge = {float(np.ravel(inputs[nudge])[0])!r};")
    fb = ""
    if feedback is not None:
        o, i = feedback
        fb = f"      for (int j = 0; j < {f.nnz_out(o)}; ++j) in{i}[j] = out{o}[j];"
    main = _MAIN % dict(fn=fn, decls="\n".join(decls), sz_iw=f.sz_iw(), sz_w=f.sz_w(), sz_arg=f.sz_arg(),
                        sz_res=f.sz_res(), args=", ".join(f"in{i}" for i in range(f.n_in())),
                        ress=", ".join(f"out{i}" for i in range(f.n_out())), repeat=repeat, calls=calls,
                        nudge=nudge, feedback=fb)
    (workdir / "main.c").write_text(main)
    cc = shutil.which("gcc") or "cc"
    t0 = time.perf_counter()
    subprocess.run([cc, OPT, "-c", "gen.c", "-o", "gen.o"], check=True, cwd=workdir)
    gcc_s = time.perf_counter() - t0
    subprocess.run([cc, OPT, "main.c", "gen.o", "-lm", "-o", "bench"], check=True, cwd=workdir)
    out = subprocess.run([str(workdir / "bench")], check=True, cwd=workdir, capture_output=True, text=True)
    return len(src.encode()), codegen_s, gcc_s, float(out.stdout.strip())


def arms(names) -> dict:
    files = shipped_robots()
    out = {}
    for nm in names:
        if nm == "paper":
            out[nm] = paper_arm()
        elif nm == "puma560":
            out[nm] = puma560()
        else:
            out[nm] = load_robot_file(files[nm])
    return out


def build_controller(kind: str, model, nominal: str, compensation: str):
    if kind == "ct":
        r = tuning.gain_rule(model, TS)
        w = np.asarray(r.w)
        return ct_controller(CTGains(Kp=tuple(w ** 2), Kd=tuple(2 * w), Ts=TS), model=model, name=f"{model.name}_ct",
                             nominal=nominal)
    net = tuning.model_fnnsmc_network(model, TS)
    gains = tuning.model_fnnsmc_gains(model, net, TS)
    if kind == "smc":
        return smc_controller(gains, model=model, name=f"{model.name}_smc", compensation=compensation, nominal=nominal)
    return fnnsmc_controller(gains, net, model=model, name=f"{model.name}_fnnsmc", compensation=compensation,
                             nominal=nominal)


def step_inputs(ctrl, rng) -> list:
    n = ctrl.n
    q = rng.uniform(-1, 1, n)
    return [0.0, q, rng.uniform(-0.5, 0.5, n), q + 0.01, rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n), ctrl.x0,
            ctrl.p0]


def paper_peaks() -> dict:
    """Per paper preset, ``{"tau": max|tau_i|, "e": max|e_i|, "integral": max|int|}`` over its paper runs.

    Returns
    -------
    dict
        Preset name (``pid``, ``af``, ``fnnsmc``, ``smc``, ``ct``) to a dict of (n,) arrays [N m,
        rad, rad (sigma) or rad s (int e)].
    """
    from fnnsmc_cg.report import paper
    from fnnsmc_cg import presets  # bench-only: the paper's run list
    from fnnsmc_cg.sim.simulate import simulate

    runs = {k: [presets.get_controller(k)] for k in ("pid", "af", "smc", "ct")}
    runs["fnnsmc"] = ([presets.paper_fnnsmc(Theta_w=float(th)) for th in paper.THETA_W_STUDY]
                      + [presets.get_controller("fnnsmc_printed"),
                         presets.get_controller("fnnsmc", compensation="full", name="paper_fnnsmc_full")])
    out = {}
    for preset, ctrls in runs.items():
        tau, e, integral = 0.0, 0.0, 0.0
        for ctrl in ctrls:
            for sc in paper.SCENARIOS:
                r = simulate(ctrl, sc, backend="c")
                n = ctrl.n
                ee = np.column_stack([r.signal(f"e[{i}]") for i in range(n)])
                sig = ("s" if preset in ("fnnsmc", "smc") else "e")
                x = np.column_stack([r.signal(f"{sig}[{i}]") for i in range(n)]) if preset != "af" else 0 * ee
                acc = np.cumsum(ctrl.Ts * x, axis=0)
                tau = np.maximum(tau, np.max(np.abs(r.tau), axis=0))
                e = np.maximum(e, np.max(np.abs(ee), axis=0))
                integral = np.maximum(integral, np.max(np.abs(acc), axis=0))
        out[preset] = {"tau": tau, "e": e, "integral": integral}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=["paper", "puma560", "ur5", "panda"])
    p.add_argument("--controllers", nargs="+", default=["fnnsmc", "smc", "ct"], choices=["fnnsmc", "smc", "ct"])
    p.add_argument("--compensation", nargs="+", default=["paper"], choices=["paper", "full"])
    p.add_argument("--nominal", nargs="+", default=["matrix", "rnea"], choices=["matrix", "rnea"])
    p.add_argument("--forward", action="store_true", help="also the plant's forward dynamics")
    p.add_argument("--calls", type=int, default=2000)
    p.add_argument("--repeat", type=int, default=101)
    p.add_argument("--paper-peaks", action="store_true", help="the peaks of the paper runs (see the docstring)")
    p.add_argument("--presets", nargs="+", help="time the C step of these paper presets instead")
    args = p.parse_args(argv)
    if args.presets:
        from fnnsmc_cg import presets  # bench-only
        rng = np.random.default_rng(0)
        with tempfile.TemporaryDirectory(prefix="bench-nominal-") as tmp:
            for name in args.presets:
                ctrl = presets.get_controller(name)
                ins = step_inputs(ctrl, rng)[:7] + ([ctrl.p0] if "params" in ctrl.step.name_in() else [])
                wd = Path(tmp) / name
                wd.mkdir()
                size, _, _, ns = c_step_time(ctrl.step, ins, feedback=(1, 6), calls=args.calls, repeat=args.repeat,
                                             workdir=wd)
                print(f"{name}: {ctrl.step.n_instructions()} instructions, {size / 1024:.0f} KB of C, "
                      f"{ns:.1f} ns per step", flush=True)
        return 0
    if args.paper_peaks:
        for preset, pk in paper_peaks().items():
            print(f"{preset}: " + "; ".join(f"{k} {np.array2string(v, precision=4)}" for k, v in pk.items()),
                  flush=True)
        return 0
    rng = np.random.default_rng(0)
    print(f"casadi {ca.__version__}; gcc {OPT}; C step: best of {args.repeat} x {args.calls} calls")
    print("| arm | n | controller | compensation | nominal | build [s] | codegen [s] | C [KB] | n_instr | "
          "gcc [s] | build+codegen+gcc [s] | step [us] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="bench-nominal-") as tmp:
        for aname, model in arms(args.arms).items():
            for kind in args.controllers:
                for comp in (args.compensation if kind != "ct" else ["-"]):
                    for nominal in args.nominal:
                        t0 = time.perf_counter()
                        ctrl = build_controller(kind, model, nominal, comp if comp != "-" else "paper")
                        build_s = time.perf_counter() - t0
                        wd = Path(tmp) / f"{aname}_{kind}_{comp}_{nominal}"
                        wd.mkdir()
                        size, cg_s, gcc_s, ns = c_step_time(ctrl.step, step_inputs(ctrl, rng), feedback=(1, 6),
                                                            calls=args.calls, repeat=args.repeat, workdir=wd)
                        print(f"| {aname} | {model.n} | {kind} | {comp} | {nominal} | {build_s:.2f} | {cg_s:.2f} | "
                              f"{size / 1024:.0f} | {ctrl.step.n_instructions()} | {gcc_s:.2f} | "
                              f"{build_s + cg_s + gcc_s:.1f} | {ns / 1000:.3f} |", flush=True)
            if args.forward:
                n = model.n
                ins = [rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-5, 5, n), np.zeros(n)]
                for label, make in (("RobotModel.forward", lambda: model.forward),
                                    ("rnea crba", lambda: forward_dynamics_function(model, method="crba")),
                                    ("rnea aba", lambda: forward_dynamics_function(model, method="aba"))):
                    t0 = time.perf_counter()
                    f = make()
                    build_s = time.perf_counter() - t0
                    wd = Path(tmp) / f"{aname}_fwd_{label.replace(' ', '_').replace('.', '_')}"
                    wd.mkdir()
                    size, cg_s, gcc_s, ns = c_step_time(f, ins, nudge=0, calls=args.calls, repeat=args.repeat,
                                                        workdir=wd)
                    print(f"| {aname} | {n} | forward | - | {label} | {build_s:.2f} | {cg_s:.2f} | {size / 1024:.0f} | "
                          f"{f.n_instructions()} | {gcc_s:.2f} | {build_s + cg_s + gcc_s:.1f} | {ns / 1000:.3f} |",
                          flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
