"""``fnnsmc-cg bench``: the speed of the generated code against its competitors, side by side.

Every figure is the median of repeated measurements with its spread (min, max and the
interquartile range), and competitors are measured in the same run, interleaved round-robin, so
a drift of the machine hits every column alike; the ratios are of medians.  The machine is
described in the output (CPU model, cores, load average, compiler versions).

Parts
-----
``step``
    One controller step: the generated C API (:func:`codegen.bundle.write_bundle`, the deployable
    ``<name>_step`` with its checks) and the CasADi kernel alone, in a C harness (no Python; gcc
    and clang when present, ``-std=c99 -O2``, double), over a recorded 10 s closed-loop run of the
    controller (the state fed back by the step); the compiled Function called from Python; the
    CasADi VM; the NumPy reference step (:mod:`fnnsmc_cg.sim.numpy_ref`).  For the paper preset, the
    paper FNN-SMC with more rules (``--rules``) and on more joints (``--robots``).
``rollout``
    A 10 s, 1 kHz closed loop of the paper preset in the ``nominal`` scenario: the compiled loop
    alone, the whole warm :func:`fnnsmc_cg.sim.simulate.simulate` call, the VM, NumPy, and the batch
    rollout (:class:`fnnsmc_cg.sim.batch.BatchRollout`) per run.
``build``
    Building the symbolic controller, generating the C of the simulator's chunk and compiling it,
    cold (a fresh cache) and warm (the cache hit); with ``--paper``, ``fnnsmc-cg paper`` cold and warm.

``--quick``: the paper preset only, fewer repeats (under a minute).

The command's options and handler are :mod:`fnnsmc_cg.cli.bench`; this module is the library.
"""
from __future__ import annotations

import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from codegen.bundle import write_bundle
from codegen.compile import compile_function, compile_library, compiler_version, generate_source
from symbolic.control.fnn import MAX_FNN_INSTRUCTIONS, MAX_RULES, estimate_size
from symbolic.errors import CompilerError, ConfigError

from fnnsmc_cg.sim import numpy_ref
from fnnsmc_cg import presets
from fnnsmc_cg.sim.batch import BatchRollout
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import DEFAULT_CHUNK, DEFAULT_N_SUB, simulate

__all__ = ["stat", "machine", "c_step_ns", "python_step_us", "rollout_ms", "build_times", "paper_times",
           "run_bench", "bench_table", "c_flags"]

#: Flags of the C harness (the issue's reference: gcc -O2, double).
C_FLAGS = ("-std=c99", "-O2")
#: Above this many SX instructions in the step, gcc's harness also gets :data:`GCC_LARGE_FLAGS`:
#: gcc 12's SLP vectorizer (on at -O2) is superlinear on CasADi's one long basic block.  Measured on
#: the 625-rule step (22,086 instructions, 22,496 lines): -O2 ran for more than 12 min of CPU and
#: was stopped, -O2 -fno-tree-slp-vectorize took 28 s, -O1 25 s; on the paper step (1,366) SLP is
#: worth 2 % (make bench, alternating), so the paper preset keeps plain -O2.
GCC_LARGE_STEP = 10_000
GCC_LARGE_FLAGS = ("-fno-tree-slp-vectorize",)


def c_flags(ctrl, cc: str) -> tuple:
    """The harness flags for ``ctrl``'s step with the compiler ``cc``.

    :data:`C_FLAGS`, and for gcc on a step of more than :data:`GCC_LARGE_STEP` instructions
    :data:`GCC_LARGE_FLAGS` too.

    Parameters
    ----------
    ctrl : symbolic.control.controller.Controller
        The controller whose step the harness compiles (its instruction count decides).
    cc : str
        The compiler's name (``"gcc"``, ``"clang"``).

    Returns
    -------
    tuple of str
        The compiler flags.
    """
    large = cc == "gcc" and ctrl.step.n_instructions() > GCC_LARGE_STEP
    return C_FLAGS + (GCC_LARGE_FLAGS if large else ())
#: Recorded samples the C harness cycles through (2 s of the closed loop at 1 kHz).
C_SAMPLES = 2000


def stat(samples) -> dict:
    """Median and spread of repeated measurements.

    Parameters
    ----------
    samples : sequence of float
        The repeated measurements (any one unit: ns, us, s).

    Returns
    -------
    dict
        ``median``, ``min``, ``max``, ``q25``, ``q75`` (same unit as the samples) and ``n``.
    """
    a = np.asarray(list(samples), dtype=float)
    if a.size == 0:
        raise ConfigError("samples: expected at least one measurement, got none")
    q25, q50, q75 = np.quantile(a, [0.25, 0.5, 0.75])
    return {"median": float(q50), "min": float(a.min()), "max": float(a.max()), "q25": float(q25),
            "q75": float(q75), "n": int(a.size)}


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def compilers() -> dict:
    """The C compilers of the harness that are installed: ``{"gcc": path, "clang": path}``."""
    return {name: path for name in ("gcc", "clang") if (path := shutil.which(name))}


def machine() -> dict:
    """What the figures were measured on.

    Returns
    -------
    dict
        ``cpu``, ``cores`` (``os.cpu_count``), ``cores_usable`` (the affinity mask), ``loadavg``
        (1, 5, 15 min at the call), ``platform``, ``python``, ``casadi``, ``numpy`` and
        ``compilers`` (name -> version line).
    """
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        usable = os.cpu_count()
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    vers = {}
    for name, path in compilers().items():
        try:
            vers[name] = compiler_version(path)
        except CompilerError as err:
            vers[name] = f"unusable: {err}"
    return {"cpu": _cpu_model(), "cores": os.cpu_count(), "cores_usable": usable, "loadavg": load,
            "platform": platform.platform(), "python": platform.python_version(), "casadi": ca.__version__,
            "numpy": np.__version__, "compilers": vers}


# -- the controller step ---------------------------------------------------------------------------
def _recorded_inputs(ctrl, sc, plant=None, samples: int = C_SAMPLES) -> tuple:
    """The last ``samples`` step inputs of the scenario's closed loop of ``ctrl`` (VM) and the
    controller state before the first of them: steady tracking, as on the robot (the transient
    from the initial error drives the FNN memberships into subnormal numbers, which are slow and
    last only a moment)."""
    N = int(round(sc.duration / ctrl.Ts))
    k0 = max(0, N - samples)
    res = simulate(ctrl, sc, backend="vm", plant=plant)
    state0 = (simulate(ctrl, sc, backend="vm", plant=plant, duration=k0 * ctrl.Ts).state_final if k0 > 0
              else np.asarray(ctrl.x0, dtype=float))
    sl = slice(k0, N)
    _, _, qdd = sc.reference_numpy(res.t[sl])
    rec = {"t": res.t[sl], "q": res.q[sl], "qdot": res.qdot[sl], "q_des": res.q_des[sl], "qdot_des": res.qdot_des[sl],
           "qddot_des": np.asarray(qdd).reshape(-1, ctrl.n)}
    return rec, state0


def _c_literal(v: float) -> str:
    if np.isnan(v):
        return "NAN"
    if np.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"   # e.g. a rate limit that is off
    return repr(float(v))


def _c_table(name: str, a) -> str:
    vals = ",".join(_c_literal(float(v)) for v in np.ravel(a))
    return f"static const double {name}[{max(1, np.size(a))}] = {{{vals}}};"


_API_MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "%(name)s.h"
#define NJ %(NAME)s_N
#define K %(k)d
%(tables)s
static %(name)s_in ins[K];
volatile double sink;
static double now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);  /* CPU time: a shared machine deschedules us */
  return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}
int main(int argc, char **argv) {
  int reps = argc > 1 ? atoi(argv[1]) : 11;
  long calls = argc > 2 ? atol(argv[2]) : 20000;
  long errors = 0;
  %(name)s_state st;
  %(name)s_out out;
%(params_decl)s
  for (int k = 0; k < K; ++k) {
    ins[k].t = (%(name)s_real)tab_t[k];
    for (int i = 0; i < NJ; ++i) {
      ins[k].q[i] = (%(name)s_real)tab_q[k * NJ + i];
      ins[k].qdot[i] = (%(name)s_real)tab_qdot[k * NJ + i];
      ins[k].q_des[i] = (%(name)s_real)tab_q_des[k * NJ + i];
      ins[k].qdot_des[i] = (%(name)s_real)tab_qdot_des[k * NJ + i];
      ins[k].qddot_des[i] = (%(name)s_real)tab_qddot_des[k * NJ + i];
    }
  }
  %(name)s_init(&st);
  for (int r = 0; r < reps; ++r) {
    for (int i = 0; i < %(NAME)s_N_STATE; ++i) st.x[i] = (%(name)s_real)tab_x0[i];
    double t0 = now_ns();
    for (long c = 0; c < calls; ++c) {
      int k = (int)(c %% K);
      if (k == 0 && c > 0)   /* the recorded run starts again */
        for (int i = 0; i < %(NAME)s_N_STATE; ++i) st.x[i] = (%(name)s_real)tab_x0[i];
      errors += %(name)s_step(%(params_arg)s&ins[k], &st, &out) != %(NAME)s_OK;
      sink += (double)out.tau[0];
    }
    printf("%%.3f\n", (now_ns() - t0) / (double)calls);
  }
  fprintf(stderr, "errors %%ld\n", errors);
  return 0;
}
"""

_KERNEL_MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
typedef double casadi_real;
typedef long long int casadi_int;
int %(fn)s(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
#define NJ %(n)d
#define NS %(ns)d
#define K %(k)d
%(tables)s
static casadi_int iw[%(sz_iw)d + 1];
static casadi_real w[%(sz_w)d + 1];
static casadi_real x[NS + 1], x_next[NS + 1], tau[NJ], logv[%(nlog)d + 1];
volatile double sink;
static double now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);  /* CPU time: a shared machine deschedules us */
  return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}
int main(int argc, char **argv) {
  int reps = argc > 1 ? atoi(argv[1]) : 11;
  long calls = argc > 2 ? atol(argv[2]) : 20000;
  const casadi_real *arg[%(sz_arg)d + 1];
  casadi_real *res[%(sz_res)d + 1];
  for (int r = 0; r < reps; ++r) {
    memcpy(x, tab_x0, sizeof(casadi_real) * NS);
    double t0 = now_ns();
    for (long c = 0; c < calls; ++c) {
      int k = (int)(c %% K);
      if (k == 0 && c > 0) memcpy(x, tab_x0, sizeof(casadi_real) * NS);
      arg[0] = &tab_t[k]; arg[1] = &tab_q[k * NJ]; arg[2] = &tab_qdot[k * NJ]; arg[3] = &tab_q_des[k * NJ];
      arg[4] = &tab_qdot_des[k * NJ]; arg[5] = &tab_qddot_des[k * NJ]; arg[6] = x;%(params_arg)s
      res[0] = tau; res[1] = x_next; res[2] = logv;
      %(fn)s(arg, res, iw, w, 0);
      memcpy(x, x_next, sizeof(casadi_real) * NS);
      sink += tau[0];
    }
    printf("%%.3f\n", (now_ns() - t0) / (double)calls);
  }
  return 0;
}
"""


def _build_harnesses(ctrl, sc, plant, workdir: Path, ccs: dict, samples: int = C_SAMPLES) -> dict:
    """Write the bundle and the two harnesses, compile them with each compiler: ``{(cc, kind): exe}``."""
    rec, state0 = _recorded_inputs(ctrl, sc, plant, samples)
    tables = "\n".join(_c_table(f"tab_{k}", v) for k, v in rec.items()) + "\n" + _c_table("tab_x0", state0)
    bdir = workdir / "bundle"
    arm = sc.plant() if plant is None else plant
    write_bundle(bdir, ctrl, arm, sc.reference_function(), sc.disturbance_function(), q0=sc.q0, qdot0=sc.qdot0,
                 duration=sc.duration, n_sub=DEFAULT_N_SUB, precision="double", scenario=sc.name,
                 origin="fnnsmc-cg bench")
    bdir = bdir / "controller"                       # the controller's sources (codegen.bundle.BUNDLE_FOLDERS)
    header = (bdir / f"{ctrl.name}.h").read_text()
    has_params = re.search(rf"\b{ctrl.name}_params_default\s*\(", header) is not None  # the params struct API
    api = _API_MAIN % dict(name=ctrl.name, NAME=ctrl.name.upper(), k=len(rec["t"]), tables=tables,
                           params_decl=(f"  {ctrl.name}_params p;\n  {ctrl.name}_params_default(&p);"
                                        if has_params else ""),
                           params_arg="&p, " if has_params else "")
    (bdir / "bench_api.c").write_text(api)
    ctrl_src = sorted(p.name for p in bdir.glob(f"{ctrl.name}*.c"))
    # the kernel alone: the CasADi step (params fed from a table when the step takes them)
    f = ctrl.step
    kdir = workdir / "kernel"
    kdir.mkdir()
    (kdir / "kernel.c").write_text(generate_source(f))
    ktables = tables
    if ctrl.has_params:
        ktables += "\n" + _c_table("tab_p0", ctrl.p0)
    kmain = _KERNEL_MAIN % dict(fn=f.name(), n=ctrl.n, ns=ctrl.n_state, k=len(rec["t"]), tables=ktables,
                                sz_iw=f.sz_iw(), sz_w=f.sz_w(), sz_arg=f.sz_arg(), sz_res=f.sz_res(),
                                nlog=ctrl.n_log, params_arg=" arg[7] = tab_p0;" if ctrl.has_params else "")
    (kdir / "bench_kernel.c").write_text(kmain)
    exes = {}
    for cc, path in ccs.items():
        exe = bdir / f"bench_api_{cc}"
        flags = c_flags(ctrl, cc)
        subprocess.run([path, *flags, "-o", str(exe), *ctrl_src, "bench_api.c", "-lm"], check=True, cwd=bdir,
                       capture_output=True, text=True)
        exes[(cc, "api")] = exe
        kexe = kdir / f"bench_kernel_{cc}"
        subprocess.run([path, *flags, "-o", str(kexe), "kernel.c", "bench_kernel.c", "-lm"], check=True, cwd=kdir,
                       capture_output=True, text=True)
        exes[(cc, "kernel")] = kexe
    return exes


def c_step_ns(ctrl, scenario="nominal", *, plant=None, rounds: int = 5, reps: int = 21, calls: int = 2000,
              samples: int = C_SAMPLES, compiler_names=None, workdir=None) -> dict:
    """Nanoseconds per controller step in C: the bundle's API step and the CasADi kernel alone.

    Parameters
    ----------
    ctrl : Controller
        The built controller whose step is timed.
    scenario : Scenario or str
        The closed loop whose recorded inputs (2 s) the harness cycles through.
    plant : RobotModel, optional
        The simulated arm (default the scenario's).
    rounds, reps, calls : int
        Rounds of the compilers and kinds interleaved; repetitions per run; steps per repetition.
    samples : int
        Recorded inputs (the end of the scenario's run) the harness cycles through.
    compiler_names : sequence of str, optional
        A subset of :func:`compilers` (default all of them).
    workdir : path-like, optional
        Where to build (default a temporary directory, removed).

    Returns
    -------
    dict
        ``{"gcc": {"api": stat, "kernel": stat, "errors": k, "flags": [...]}, "clang": ...}`` [ns of
        CPU time per step, ``CLOCK_PROCESS_CPUTIME_ID``]; the compilers that are installed; ``errors``:
        steps whose status was not OK (0 expected); ``flags``: the harness's (:func:`c_flags`).

    Raises
    ------
    CompilerError
        No C compiler.
    subprocess.CalledProcessError
        A harness failed to compile or run (the compiler's message is in ``stderr``).
    """
    ccs = compilers()
    if compiler_names is not None:
        ccs = {k: v for k, v in ccs.items() if k in compiler_names}
    if not ccs:
        raise CompilerError("bench: no C compiler (gcc or clang) on PATH for the C step harness")
    sc = get_scenario(scenario)
    with tempfile.TemporaryDirectory(prefix="fnnsmc-bench-") as tmp:
        wd = Path(workdir) if workdir is not None else Path(tmp)
        wd.mkdir(parents=True, exist_ok=True)
        exes = _build_harnesses(ctrl, sc, plant, wd, ccs, samples)
        times = {key: [] for key in exes}
        errors = {cc: 0 for cc in ccs}
        for _ in range(rounds):
            for key, exe in exes.items():
                out = subprocess.run([str(exe), str(reps), str(calls)], check=True, capture_output=True, text=True)
                times[key] += [float(x) for x in out.stdout.split()]
                if key[1] == "api":
                    errors[key[0]] += int(out.stderr.split()[-1])
    return {cc: {"api": stat(times[(cc, "api")]), "kernel": stat(times[(cc, "kernel")]), "errors": errors[cc],
                 "flags": list(c_flags(ctrl, cc))} for cc in ccs}


def _py_inputs(ctrl, sc):
    t = 0.5
    q_des, qdot_des, qddot_des = (np.asarray(v, dtype=float).ravel() for v in sc.reference_numpy(t))
    return [t, q_des + 0.01, qdot_des - 0.02, q_des, qdot_des, qddot_des, np.asarray(ctrl.x0, dtype=float)]


def python_step_us(ctrl, scenario="nominal", *, rounds: int = 7, number: int = 200) -> dict:
    """Microseconds per controller step called from Python: compiled, VM, NumPy reference.

    Parameters
    ----------
    ctrl : Controller
        The built controller whose step is timed.
    scenario : Scenario or str
        Where the (fixed) inputs come from: the reference at t = 0.5 s, q 0.01 rad off.
    rounds, number : int
        Interleaved rounds; calls per round (one sample = the mean of ``number`` calls).

    Returns
    -------
    dict
        ``{"compiled": stat, "vm": stat, "numpy": stat or None}`` [us of CPU time per call] (NumPy:
        the controllers :func:`fnnsmc_cg.presets.numpy_controller` implements, else None).
    """
    sc = get_scenario(scenario)
    args = _py_inputs(ctrl, sc)
    compiled = compile_function(ctrl.step)
    dm = [ca.DM(a) for a in args]
    if ctrl.has_params:     # the params input (the preset's values), converted once like the others
        dm.append(ca.DM(ctrl.p0))
    calls = {"compiled": lambda: compiled(*dm), "vm": lambda: ctrl.step(*dm)}
    try:
        ref = presets.numpy_controller(ctrl)
        calls["numpy"] = lambda: ref.step(*args)
    except ConfigError:
        ref = None
    samples = {k: [] for k in calls}
    for f in calls.values():
        f()  # warm up
    for _ in range(rounds):
        for k, f in calls.items():
            t0 = time.process_time()   # CPU time: a shared machine deschedules us
            for _ in range(number):
                f()
            samples[k].append((time.process_time() - t0) / number * 1e6)
    out = {k: stat(v) for k, v in samples.items()}
    out.setdefault("numpy", None)
    return out


# -- the closed loop -----------------------------------------------------------------------------
def rollout_ms(controller="fnnsmc", scenario="nominal", *, rounds: int = 5, numpy_rounds: int | None = None,
               batch: int = 8) -> dict:
    """A 10 s (the scenario's duration) closed loop at the controller's rate, every backend.

    Parameters
    ----------
    controller : Controller or str
        The controller (built, or a preset name).
    scenario : Scenario or str
        The closed loop run (a Scenario or a scenario name).
    rounds : int
        Interleaved rounds of the compiled and VM backends (one warm-up call each first).
    numpy_rounds : int, optional
        Rounds of the NumPy loop (default ``rounds``; it is about 1 s per round).
    batch : int
        Runs per call of the batch rollout.

    Returns
    -------
    dict
        ``c_loop``, ``c_call`` (the whole warm :func:`~fnnsmc_cg.sim.simulate.simulate` call), ``vm_loop``,
        ``vm_call``, ``numpy_loop``, ``numpy_call``, ``batch_per_run`` (wall time, stats in ms), the
        CPU time of the same, ``<name>_cpu`` (on a shared machine the wall time includes the time the
        process waited for a core; a loop's CPU time is taken between the first and the last chunk's
        progress call and scaled to all chunks; a run of one chunk, as the compiled loop's 10 s, counts
        the whole call's), ``samples``.
    """
    ctrl = presets.get_controller(controller) if isinstance(controller, str) else controller
    sc = get_scenario(scenario)
    for backend in ("c", "vm", "numpy"):   # warm: compiled, memoised
        simulate(ctrl, sc, backend=backend, duration=0.01)
    br = BatchRollout(ctrl, sc)
    theta = np.tile(br.theta0, (batch, 1))
    br.run(theta=theta[:1])
    mapaccum = _mapaccum_chunks(ctrl, sc)
    mapaccum()
    s = {k: [] for k in ("c_loop", "c_loop_cpu", "c_call", "c_call_cpu", "vm_loop", "vm_loop_cpu", "vm_call",
                         "vm_call_cpu", "numpy_loop", "numpy_loop_cpu", "numpy_call", "numpy_call_cpu",
                         "batch_per_run", "batch_per_run_cpu", "mapaccum_loop", "mapaccum_loop_cpu")}
    nr = rounds if numpy_rounds is None else numpy_rounds
    for r in range(rounds):
        for backend in ("c", "vm", "numpy"):
            if backend == "numpy" and r >= nr:
                continue
            marks = []   # CPU time after each chunk: the loop's CPU time without the build
            c0 = time.process_time()
            res = simulate(ctrl, sc, backend=backend, progress=lambda done, total: marks.append(time.process_time()))
            s[f"{backend}_call_cpu"].append((time.process_time() - c0) * 1e3)
            if len(marks) >= 2:     # chunks 2..n, scaled to the n chunks of the run
                s[f"{backend}_loop_cpu"].append((marks[-1] - marks[0]) * len(marks) / (len(marks) - 1) * 1e3)
            else:                   # one chunk (the compiled loop's 10,000 samples): the whole call's
                s[f"{backend}_loop_cpu"].append(s[f"{backend}_call_cpu"][-1])
            if res.backend != backend:
                raise CompilerError(f"bench: backend {backend!r} ran as {res.backend!r} (no working compiler?)")
            s[f"{backend}_loop"].append(res.loop_time * 1e3)
            s[f"{backend}_call"].append(res.elapsed * 1e3)
        c0 = time.process_time()
        s["batch_per_run"].append(br.run(theta=theta).loop_time * 1e3 / batch)
        s["batch_per_run_cpu"].append((time.process_time() - c0) * 1e3 / batch)
        c0 = time.process_time()
        s["mapaccum_loop"].append(mapaccum() * 1e3)
        s["mapaccum_loop_cpu"].append((time.process_time() - c0) * 1e3)
    out = {k: stat(v) for k, v in s.items() if v}
    out["samples"] = int(round(sc.duration / ctrl.Ts))
    return out


def _mapaccum_chunks(ctrl, sc):
    """The compiled rollout of the design before :class:`codegen.rollout.CompiledLoop`: CasADi's
    ``mapaccum`` of the sample over 1000-sample chunks, compiled as one Function and driven by
    :func:`fnnsmc_cg.sim.simulate.simulate`'s own chunk loop; returns a function that runs the scenario
    and returns its loop time [s]."""
    from fnnsmc_cg.sim.simulate import drive, FunctionRunner, RunSpec, chunk_for

    K = 1000                        # that design's chunk
    run = RunSpec(ctrl=ctrl, sc=sc, Ts=ctrl.Ts, N=int(round(sc.duration / ctrl.Ts)), n_sub=DEFAULT_N_SUB,
               chunk=K, progress=None, t_start=time.perf_counter())
    fn = compile_function(chunk_for(run, None, K))

    def go() -> float:
        return drive(FunctionRunner(fn, K, run), run, "c").loop_time
    return go


# -- build, codegen, compile ------------------------------------------------------------------------
def build_times(controller="fnnsmc", scenario="nominal", *, rounds: int = 3) -> dict:
    """Symbolic build, C generation and compile time of the simulator's loop, cold and warm.

    Parameters
    ----------
    controller : str
        A controller preset.
    scenario : str
        The scenario whose loop is built (a scenario name).
    rounds : int
        Repetitions of each measurement (>= 1).

    Returns
    -------
    dict
        ``build_s`` (the preset's controller built again), ``codegen_s`` (the C of the simulator's
        loop, :func:`codegen.rollout.loop_source`), ``compile_cold_s`` (a fresh cache), ``compile_warm_s`` (the same cache:
        hashing and lookup), ``c_lines``; stats in s.
    """
    from codegen.rollout import loop_source
    from fnnsmc_cg.sim.simulate import RunSpec, sample_for

    sc = get_scenario(scenario)
    s = {k: [] for k in ("build_s", "codegen_s", "compile_cold_s", "compile_warm_s")}
    lines = 0
    for r in range(rounds):
        t0 = time.perf_counter()
        ctrl = presets.get_controller(controller)
        s["build_s"].append(time.perf_counter() - t0)
        fn = sample_for(RunSpec(ctrl=ctrl, sc=sc, Ts=ctrl.Ts, N=1, n_sub=DEFAULT_N_SUB, chunk=DEFAULT_CHUNK,
                              progress=None, t_start=0.0), None)
        name = f"bench_{ctrl.name}_loop"
        t0 = time.perf_counter()
        src = loop_source(fn, name)
        s["codegen_s"].append(time.perf_counter() - t0)
        lines = src.count("\n")
        with tempfile.TemporaryDirectory(prefix="fnnsmc-bench-cache-") as cache:
            t0 = time.perf_counter()
            compile_library(src, name, cache_dir=cache)
            s["compile_cold_s"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            compile_library(src, name, cache_dir=cache)
            s["compile_warm_s"].append(time.perf_counter() - t0)
    out = {k: stat(v) for k, v in s.items()}
    out["c_lines"] = lines
    return out


def paper_times(rounds: int = 1) -> dict:
    """Wall time of ``fnnsmc-cg paper`` with an empty compile cache (cold) and then warm.

    Parameters
    ----------
    rounds : int
        Repetitions of the cold and the warm run (>= 1; each is a whole ``fnnsmc-cg paper``).

    Returns
    -------
    dict
        ``paper_cold_s``, ``paper_warm_s`` (stats in s), or ``{"error": message}`` when the run
        fails (its last stderr line).
    """
    s = {"paper_cold_s": [], "paper_warm_s": []}
    for _ in range(rounds):
        with tempfile.TemporaryDirectory(prefix="fnnsmc-bench-paper-") as tmp:
            env = dict(os.environ, FNNSMC_CACHE_DIR=str(Path(tmp) / "cache"))
            for key in ("paper_cold_s", "paper_warm_s"):
                t0 = time.perf_counter()
                done = subprocess.run([sys.executable, "-m", "fnnsmc_cg", "paper", "--out", str(Path(tmp) / "out")],
                                      env=env, capture_output=True, text=True)
                if done.returncode != 0:   # the paper run's own failure: reported, the other figures kept
                    tail = (done.stderr.strip().splitlines() or ["(no message)"])[-1]
                    return {"error": f"fnnsmc-cg paper exited with {done.returncode}: {tail}"}
                s[key].append(time.perf_counter() - t0)
    return {k: stat(v) for k, v in s.items()}


# -- the whole benchmark ------------------------------------------------------------------------------
def _fnn_rules(m: int):
    net = presets.paper_fnnsmc_network(m=m)
    return presets.paper_fnnsmc(network=net, name=f"fnnsmc_r{m * m}")


def run_bench(*, quick: bool = False, rules=(25, 100, 225, 625), robots=("paper", "planar3", "ur5", "panda"),
              paper: bool = False, progress=None, checkpoint=None) -> dict:
    """Run the benchmark and return the JSON document (its keys: :func:`fnnsmc_cg.cli.bench.run`).

    Parameters
    ----------
    quick : bool
        The paper preset only, fewer repeats.
    rules : sequence of int
        FNN sizes (square numbers: ``m^2`` rules of ``m`` memberships on the two sliding variables).
    robots : sequence of str
        Arms for the FNN-SMC with default gains (:func:`fnnsmc_cg.presets.controller_for`).
    paper : bool
        Also time ``fnnsmc-cg paper`` cold and warm (about a minute).
    progress : callable, optional
        ``progress(message)`` before each part.
    checkpoint : callable, optional
        ``checkpoint(doc)`` after each part (the CLI writes the JSON so far: a long run keeps what it measured).

    Returns
    -------
    dict
        ``machine``, ``settings``, the headline keys (``step_ns_c``, ``step_ns_c_kernel``,
        ``step_us_compiled``, ``step_us_vm``, ``step_us_numpy``, ``step_speedup_vs_numpy``,
        ``rollout_ms_c``, ``rollout_ms_vm``, ``rollout_ms_numpy``, ``rollout_speedup_vs_numpy``,
        ``rollout_speedup_vs_vm``, ``simulate_call_ms_c``, ``rollout_ms_batch``), and the detail
        sections ``step``, ``rollout``, ``build``, ``fnn_rules``, ``joints`` (and ``paper``).
    """
    say = progress or (lambda msg: None)
    save = checkpoint or (lambda d: None)
    rules = tuple(rules)
    for k in rules:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1 or int(round(k ** 0.5)) ** 2 != k:
            raise ConfigError(f"rules: expected square numbers of rules (m^2 for m memberships), got {k!r}")
    for name in robots:                 # with quick too: a name that is not a robot is an error, not ignored
        if name != "paper" and name not in presets.ROBOTS:
            raise ConfigError(f"robots: expected names of {', '.join(presets.ROBOTS.names())}, got {name!r}")
    for k in rules:                     # before any timing: the FNN's own limits (the paper's 2-input grid)
        size = estimate_size(2, 2, int(round(k ** 0.5)))
        if size.rules > MAX_RULES or size.instructions > MAX_FNN_INSTRUCTIONS:
            raise ConfigError(f"rules: expected at most {MAX_RULES} rules (MAX_RULES) and {MAX_FNN_INSTRUCTIONS} "
                              f"estimated instructions (MAX_FNN_INSTRUCTIONS), got {k} rules "
                              f"(~{size.instructions} instructions)")
    # many short C windows (2000 steps, about 1 ms): on a shared machine most fit in one time slice
    r = dict(c_rounds=3, c_reps=11, c_calls=2000, py_rounds=5, py_number=100, ro_rounds=3, np_rounds=1,
             build_rounds=1) if quick else \
        dict(c_rounds=5, c_reps=21, c_calls=2000, py_rounds=9, py_number=300, ro_rounds=7, np_rounds=3,
             build_rounds=3)
    doc = {"machine": machine(), "settings": {"quick": quick, **r, "c_flags": list(C_FLAGS)}}
    ctrl = presets.get_controller("fnnsmc")
    say("step: paper preset (C harness)")
    c = c_step_ns(ctrl, rounds=r["c_rounds"], reps=r["c_reps"], calls=r["c_calls"])
    say("step: paper preset (Python)")
    py = python_step_us(ctrl, rounds=r["py_rounds"], number=r["py_number"])
    doc["step"] = {"controller": ctrl.name, "c": c, "python": py}
    say("rollout: 10 s at 1 kHz")
    ro = rollout_ms("fnnsmc", rounds=r["ro_rounds"], numpy_rounds=r["np_rounds"])
    doc["rollout"] = ro
    say("build: symbolic, codegen, compile")
    doc["build"] = build_times("fnnsmc", rounds=r["build_rounds"])
    gcc = c.get("gcc") or next(iter(c.values()))
    med = lambda x: x["median"]  # noqa: E731
    doc.update({
        "step_ns_c": med(gcc["api"]), "step_ns_c_kernel": med(gcc["kernel"]),
        "step_ns_c_clang": med(c["clang"]["api"]) if "clang" in c else None,
        "step_us_compiled": med(py["compiled"]), "step_us_vm": med(py["vm"]), "step_us_numpy": med(py["numpy"]),
        "step_speedup_vs_numpy": med(py["numpy"]) * 1e3 / med(gcc["api"]),
        "rollout_ms_c": med(ro["c_loop"]), "rollout_ms_vm": med(ro["vm_loop"]),
        "rollout_ms_numpy": med(ro["numpy_loop"]), "rollout_ms_batch": med(ro["batch_per_run"]),
        "rollout_speedup_vs_numpy": med(ro["numpy_loop"]) / med(ro["c_loop"]),
        "rollout_speedup_vs_vm": med(ro["vm_loop"]) / med(ro["c_loop"]),
        "simulate_call_ms_c": med(ro["c_call"]), "simulate_call_ms_c_cpu": med(ro["c_call_cpu"]),
        "rollout_ms_c_cpu": med(ro["c_loop_cpu"]), "rollout_ms_vm_cpu": med(ro["vm_loop_cpu"]),
        "rollout_ms_numpy_cpu": med(ro["numpy_loop_cpu"]),
        "rollout_speedup_vs_numpy_cpu": med(ro["numpy_loop_cpu"]) / med(ro["c_loop_cpu"]),
        "rollout_speedup_vs_vm_cpu": med(ro["vm_loop_cpu"]) / med(ro["c_loop_cpu"]),
    })
    save(doc)
    if not quick:
        doc["fnn_rules"] = {}
        for k in rules:
            m = int(round(k ** 0.5))
            say(f"step: FNN-SMC with {k} rules")
            ck = _fnn_rules(m)
            # gcc only: clang -O2 takes minutes on the 625-rule kernel (one function of 14k lines)
            doc["fnn_rules"][str(k)] = {"c": c_step_ns(ck, rounds=2, reps=r["c_reps"], calls=max(200, r["c_calls"] // m),
                                                       compiler_names=("gcc",)),
                                        "python": python_step_us(ck, rounds=3, number=max(10, r["py_number"] // m))}
            save(doc)
        doc["joints"] = {}
        for name in robots:
            say(f"step: FNN-SMC on {name}")
            if name == "paper":
                cj, sc = ctrl, get_scenario("nominal")
            else:
                cj = presets.controller_for("fnnsmc", name)
                sc = get_scenario("sine", robot=name)
            doc["joints"][name] = {"n": cj.n, "c": c_step_ns(cj, sc, rounds=2, reps=r["c_reps"], calls=r["c_calls"] // 5)}
            save(doc)
        if paper:
            say("fnnsmc-cg paper, cold and warm")
            doc["paper"] = paper_times()
    save(doc)
    return doc


def _fmt(s, scale=1.0, spec=".3g") -> str:
    if s is None:
        return "n/a"
    return (f"{s['median'] * scale:{spec}} [{s['min'] * scale:{spec}}, {s['max'] * scale:{spec}}]")


def bench_table(doc: dict) -> str:
    """The benchmark as Markdown tables: median [min, max] of each figure, ratios of medians.

    Parameters
    ----------
    doc : dict
        :func:`run_bench`'s document.

    Returns
    -------
    str
        The machine line, then one table per part; no trailing newline.
    """
    m = doc["machine"]
    comp = "; ".join(f"{k}: {v}" for k, v in m["compilers"].items())
    lines = [f"machine: {m['cpu']}, {m['cores']} cores ({m['cores_usable']} usable), load {m['loadavg']}, "
             f"casadi {m['casadi']}, python {m['python']}; {comp}", "",
             "| controller step (paper FNN-SMC), CPU time | median [min, max] | vs NumPy |", "|---|---|---|"]
    c, py = doc["step"]["c"], doc["step"]["python"]
    numpy_ns = py["numpy"]["median"] * 1e3 if py["numpy"] else None
    for cc, v in c.items():
        for kind in ("api", "kernel"):
            ratio = f"{numpy_ns / v[kind]['median']:.0f}x" if numpy_ns else "n/a"
            what = "C API step (checks)" if kind == "api" else "C kernel alone"
            lines.append(f"| {what}, {cc} -O2 [ns] | {_fmt(v[kind])} | {ratio} |")
    for k, label in (("compiled", "compiled Function from Python"), ("vm", "CasADi VM from Python"),
                     ("numpy", "NumPy reference")):
        if py.get(k):
            ratio = f"{numpy_ns / (py[k]['median'] * 1e3):.1f}x" if numpy_ns else "n/a"
            lines.append(f"| {label} [ns] | {_fmt(py[k], 1e3)} | {ratio} |")
    ro = doc["rollout"]
    lines += ["", f"| closed loop, {ro['samples']} samples (10 s at 1 kHz) | median [min, max] [ms] | vs compiled loop "
              "(CPU rows: its CPU time) |",
              "|---|---|---|"]
    base = ro["c_loop"]["median"]
    for k, label in (("c_loop", "compiled loop"), ("c_loop_cpu", "compiled loop, CPU time"),
                     ("batch_per_run", "batch rollout, per run"), ("batch_per_run_cpu", "batch rollout, per run, CPU time"),
                     ("mapaccum_loop", "CasADi mapaccum chunks compiled (the design before)"),
                     ("mapaccum_loop_cpu", "CasADi mapaccum chunks compiled, CPU time"),
                     ("c_call", "whole warm simulate() call, c"), ("c_call_cpu", "whole warm simulate() call, c, CPU time"),
                     ("vm_loop", "CasADi VM loop"), ("vm_loop_cpu", "CasADi VM loop, CPU time"),
                     ("vm_call", "whole simulate() call, vm"), ("vm_call_cpu", "whole simulate() call, vm, CPU time"),
                     ("numpy_loop", "NumPy loop"), ("numpy_loop_cpu", "NumPy loop, CPU time"),
                     ("numpy_call_cpu", "whole simulate() call, numpy, CPU time")):
        if k in ro:
            ref = ro["c_loop_cpu"]["median"] if k.endswith("_cpu") and "c_loop_cpu" in ro else base
            lines.append(f"| {label} | {_fmt(ro[k])} | {ro[k]['median'] / ref:.1f}x |")
    b = doc["build"]
    lines += ["", f"| build (paper FNN-SMC, simulator loop of {b['c_lines']} C lines) | median [min, max] [s] |",
              "|---|---|"]
    for k, label in (("build_s", "symbolic controller build"), ("codegen_s", "C generation of the loop"),
                     ("compile_cold_s", "compile, empty cache"), ("compile_warm_s", "compile, cache hit")):
        lines.append(f"| {label} | {_fmt(b[k])} |")
    if "paper" in doc and "error" in doc["paper"]:
        lines.append(f"| fnnsmc-cg paper | failed: {doc['paper']['error']} |")
    elif "paper" in doc:
        for k, label in (("paper_cold_s", "fnnsmc-cg paper, empty cache"), ("paper_warm_s", "fnnsmc-cg paper, warm")):
            lines.append(f"| {label} | {_fmt(doc['paper'][k])} |")
    if doc.get("fnn_rules"):
        lines += ["", "| FNN rules | C API step, gcc [ns] | C kernel, gcc [ns] | compiled from Python [us] | "
                  "NumPy [us] | C vs NumPy |", "|---|---|---|---|---|---|"]
        for k, v in doc["fnn_rules"].items():
            g = v["c"].get("gcc") or next(iter(v["c"].values()))
            npy = v["python"]["numpy"]
            ratio = f"{npy['median'] * 1e3 / g['api']['median']:.0f}x" if npy else "n/a"
            extra = [f for f in g.get("flags", C_FLAGS) if f not in C_FLAGS]
            label = f"{k} (gcc {' '.join(extra)})" if extra else k
            lines.append(f"| {label} | {_fmt(g['api'])} | {_fmt(g['kernel'])} | {_fmt(v['python']['compiled'])} | "
                         f"{_fmt(npy)} | {ratio} |")
    if doc.get("joints"):
        lines += ["", "| arm | joints | C API step, gcc [ns] | C kernel, gcc [ns] |", "|---|---|---|---|"]
        for k, v in doc["joints"].items():
            g = v["c"].get("gcc") or next(iter(v["c"].values()))
            lines.append(f"| {k} | {v['n']} | {_fmt(g['api'])} | {_fmt(g['kernel'])} |")
    return "\n".join(lines)
