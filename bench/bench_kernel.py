"""The controller step's CasADi kernel, side by side for two source trees (issue 14, the step target).

``python -m bench.bench_kernel [--trees DIR ...] [--presets fnnsmc pid ...] [--rounds R] [--rollout]``

For each tree (default: ``--rev`` (HEAD) exported by ``git archive`` and the working tree) a child Python with
that tree first on ``sys.path`` builds each preset's step and, with that tree's code, the harnesses of
``fnnsmc_cg.timing`` (the bundle's deployable step and the CasADi kernel alone, ``gcc -std=c99
-O2``, double, on the recorded inputs of the preset's own 10 s nominal loop), and reports the step's
``n_instructions()`` and the calls counted in the kernel's C (``exp``, ``sin``, ``cos``, ``sqrt``,
divisions, ``?:``).  The harnesses of all trees run interleaved, round-robin, so the machine's load
hits them alike; figures are medians of the windows (ns of CPU time per step) and the ratios are of
medians.  ``--rollout`` also times the compiled
10 s closed loop of each tree
(CPU time of ``simulate(backend="c")``'s loop, from its chunks' progress calls as in
``fnnsmc_cg.timing.rollout_ms``, or of the whole warm call when the run is one chunk; the
lowest of 3 per child, 4 children per tree, alternating order).
On a loaded machine the medians move by 30 % between runs; the lowest window ("min") is the steadier
figure, and both ratios are printed.

``--ab`` instead links the bundles' ``<name>_step`` of all trees into one binary (each tree's
``<name>.c`` and ``<name>_kernel.c`` compiled with gcc ``-std=c99 -O2``, merged with ``ld -r``, its
API symbols renamed with ``objcopy``) and alternates them every ``--block`` steps on the same
recorded inputs, so a change in the machine's load hits every tree within microseconds; it prints
each tree's lowest, 10th-percentile and median ns per step (wall clock) and the median of the
per-block ratios to the first tree, the steadiest figure on a shared machine (issue 14's A/B).

The child mode ``--emit DIR`` writes one tree's files (used by the parent).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

__all__ = ["count_ops", "emit", "ab_source", "main"]

ROOT = Path(__file__).resolve().parents[1]
C_FLAGS = ["-std=c99", "-O2"]


def count_ops(src: str) -> dict:
    """Calls and operators counted in a generated kernel's C source.

    Parameters
    ----------
    src : str
        The C source.

    Returns
    -------
    dict
        ``exp, sin, cos, sqrt, fabs, div, select`` (``?:``), ``fmax_fmin`` and ``lines``.
    """
    m = re.search(r"static int casadi_f0\(.*?\n}\n", src, re.S)      # the step's body
    body = m.group(0) if m else src
    return {"exp": len(re.findall(r"\bexp\(", body)), "sin": len(re.findall(r"\bsin\(", body)),
            "cos": len(re.findall(r"\bcos\(", body)), "sqrt": len(re.findall(r"\bsqrt\(", body)),
            "fabs": len(re.findall(r"\bfabs\(", body)), "div": len(re.findall(r"[^/*]/[^/*]", body)),
            "select": body.count("?"), "fmax_fmin": len(re.findall(r"casadi_fm(?:ax|in)\(", body)),
            "lines": body.count(";")}


def emit(out: Path, presets) -> dict:
    """Build, for each preset, the harnesses of :mod:`fnnsmc_cg.timing` with gcc in ``out/<p>``.

    The bundle's deployable ``<name>_step`` (``api``) and the CasADi kernel alone (``kernel``), both
    on the last 2 s of the preset's own 10 s nominal loop.

    Parameters
    ----------
    out : Path
        Output directory.
    presets : sequence of str
        Controllers of ``fnnsmc_cg.presets`` (the paper arm, Ts = 1 ms).

    Returns
    -------
    dict
        ``{preset: {"n_instructions", "n_nodes", "exe": {"api", "kernel"}, ops...}}``; also
        written to ``out/info.json``.
    """
    import shutil

    import numpy as np

    from fnnsmc_cg import timing as benchmark, presets as pr
    from fnnsmc_cg.scenarios import get_scenario

    info = {}
    for name in presets:
        ctrl = pr.controller_for(name)
        d = out / name
        d.mkdir(parents=True, exist_ok=True)
        exes = benchmark._build_harnesses(ctrl, get_scenario("nominal"), None, d, {"gcc": shutil.which("gcc")},
                                          benchmark.C_SAMPLES)
        src = (d / "kernel" / "kernel.c").read_text()
        rec, state0 = benchmark._recorded_inputs(ctrl, get_scenario("nominal"), None, benchmark.C_SAMPLES)
        (d / "recorded.json").write_text(json.dumps({"name": ctrl.name, "n": ctrl.n, "n_state": ctrl.n_state,
                                                     "x0": np.asarray(state0, float).tolist(),
                                                     **{k: np.asarray(v, float).ravel().tolist()
                                                        for k, v in rec.items()}}))
        info[name] = {"n_instructions": ctrl.step.n_instructions(), "n_nodes": ctrl.step.n_nodes(),
                      "exe": {kind: str(exe) for (_, kind), exe in exes.items()}, **count_ops(src)}
    (out / "info.json").write_text(json.dumps(info))
    return info


_AB_MAIN = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "%(c)s.h"
#define NT %(nt)d
#define K %(k)d
#define BLOCK %(block)d
%(decls)s
static %(c)s_in ins[K];
%(tables)s
static double now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}
static int cmpd(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}
int main(int argc, char **argv) {
  int rounds = argc > 1 ? atoi(argv[1]) : 40, nb = (K / BLOCK) * rounds, b = 0, r, k, i, v;
  double *t = malloc(sizeof(double) * (size_t)(NT * nb)), *s = malloc(sizeof(double) * (size_t)nb);
  long errors = 0;
  %(c)s_params p[NT];
  %(c)s_state st[NT];
  %(c)s_out out[NT];
  for (k = 0; k < K; ++k) {
    ins[k].t = tab_t[k];
    for (i = 0; i < %(C)s_N; ++i) {
      ins[k].q[i] = tab_q[k * %(C)s_N + i]; ins[k].qdot[i] = tab_qdot[k * %(C)s_N + i];
      ins[k].q_des[i] = tab_q_des[k * %(C)s_N + i]; ins[k].qdot_des[i] = tab_qdot_des[k * %(C)s_N + i];
      ins[k].qddot_des[i] = tab_qddot_des[k * %(C)s_N + i];
    }
  }
  for (v = 0; v < NT; ++v) PD[v](&p[v]);
  for (r = 0; r < rounds; ++r) {
    for (v = 0; v < NT; ++v) memcpy(st[v].x, tab_x0, sizeof st[v].x);
    for (k = 0; k + BLOCK <= K; k += BLOCK, ++b) {
      for (i = 0; i < NT; ++i) {
        int j;
        double t0;
        v = (i + r + b) %% NT;   /* each tree goes first as often as the others */
        t0 = now_ns();
        for (j = k; j < k + BLOCK; ++j) errors += STEP[v](&p[v], &ins[j], &st[v], &out[v]) != 0;
        t[v * nb + b] = (now_ns() - t0) / BLOCK;
      }
    }
  }
  for (v = 0; v < NT; ++v) {
    double ratio_med;
    for (i = 0; i < nb; ++i) s[i] = t[v * nb + i] / t[i];
    qsort(s, (size_t)nb, sizeof(double), cmpd);
    ratio_med = s[nb / 2];
    for (i = 0; i < nb; ++i) s[i] = t[v * nb + i];
    qsort(s, (size_t)nb, sizeof(double), cmpd);
    printf("%%d %%.2f %%.2f %%.2f %%.4f %%d\n", v, s[0], s[nb / 10], s[nb / 2], ratio_med,
           memcmp(&st[v], &st[0], sizeof st[0]) == 0 && memcmp(out[v].tau, out[0].tau, sizeof out[0].tau) == 0);
  }
  fprintf(stderr, "errors %%ld\n", errors);
  free(t);
  free(s);
  return 0;
}
"""


def ab_source(ctrl: str, trees: int, recorded: dict, block: int = 250) -> str:
    """The C of the A/B harness: ``trees`` renamed copies ``t<i>_<ctrl>_step`` of one API, alternated.

    Parameters
    ----------
    ctrl : str
        The controller's C name (its header ``<ctrl>.h`` must be on the include path).
    trees : int
        Number of linked copies, >= 1.
    recorded : dict
        ``t, q, qdot, q_des, qdot_des, qddot_des`` (flat, sample-major) and ``x0`` (the state before
        the first sample), as written by :func:`emit` to ``recorded.json``.
    block : int
        Steps per timed block.

    Returns
    -------
    str
        The C source; its program prints one line per tree: index, lowest, 10th percentile and
        median ns per step, median ratio to tree 0, and 1 when its final state and torque equal
        tree 0's bit for bit.
    """
    def table(name, vals):
        return f"static const double {name}[{max(1, len(vals))}] = {{{','.join(repr(float(x)) for x in vals)}}};"

    decls = [f"int t{i}_{ctrl}_step(const {ctrl}_params *, const {ctrl}_in *, {ctrl}_state *, {ctrl}_out *);\n"
             f"void t{i}_{ctrl}_params_default({ctrl}_params *);" for i in range(trees)]
    decls.append(f"static int (*const STEP[NT])(const {ctrl}_params *, const {ctrl}_in *, {ctrl}_state *, {ctrl}_out *)"
                 f" = {{{', '.join(f't{i}_{ctrl}_step' for i in range(trees))}}};")
    decls.append(f"static void (*const PD[NT])({ctrl}_params *) = "
                 f"{{{', '.join(f't{i}_{ctrl}_params_default' for i in range(trees))}}};")
    k = len(recorded["t"]) // block * block
    n = len(recorded["q"]) // len(recorded["t"])
    tables = "\n".join([table("tab_t", recorded["t"][:k])]
                        + [table(f"tab_{f}", recorded[f][:k * n]) for f in ("q", "qdot", "q_des", "qdot_des", "qddot_des")]
                        + [table("tab_x0", recorded["x0"])])
    return _AB_MAIN % dict(c=ctrl, C=ctrl.upper(), nt=trees, k=k, block=block, decls="\n".join(decls), tables=tables)


def _ab_object(bundle: Path, ctrl: str, tag: str, out: Path) -> Path:
    """``<ctrl>.c`` + ``<ctrl>_kernel.c`` of ``bundle`` as one object whose only global symbols are
    ``<tag>_<ctrl>_step`` and ``<tag>_<ctrl>_params_default`` (gcc, ``C_FLAGS``; ld -r; objcopy)."""
    objs = []
    for src in (f"{ctrl}.c", f"{ctrl}_kernel.c"):
        o = out / f"{tag}_{Path(src).stem}.o"
        subprocess.run(["gcc", *C_FLAGS, "-c", str(bundle / src), "-o", str(o)], check=True, capture_output=True)
        objs.append(str(o))
    merged, local, final = (out / f"{tag}_{x}.o" for x in ("merged", "local", "final"))
    subprocess.run(["ld", "-r", "-o", str(merged), *objs], check=True, capture_output=True)
    api = (f"{ctrl}_step", f"{ctrl}_params_default")
    subprocess.run(["objcopy", *[f"--keep-global-symbol={s}" for s in api], str(merged), str(local)], check=True,
                   capture_output=True)
    subprocess.run(["objcopy", *[f"--redefine-sym={s}={tag}_{s}" for s in api], str(local), str(final)], check=True,
                   capture_output=True)
    return final


def _run_ab(dirs: list, labels: list, presets, rounds: int, block: int) -> None:
    for p in presets:
        rec = json.loads((dirs[0] / p / "recorded.json").read_text())
        ctrl = rec["name"]
        bundles = [d / p / "bundle" for d in dirs]
        header = (bundles[0] / f"{ctrl}.h").read_text()
        types = re.findall(r"typedef struct \{.*?\} \w+;", header, re.S)
        for b in bundles[1:]:
            if re.findall(r"typedef struct \{.*?\} \w+;", (b / f"{ctrl}.h").read_text(), re.S) != types:
                raise RuntimeError(f"bench_kernel --ab: the trees' {ctrl}.h structs differ; an A/B needs one API")
        work = dirs[0] / p / "ab"
        work.mkdir(exist_ok=True)
        objs = [str(_ab_object(b, ctrl, f"t{i}", work)) for i, b in enumerate(bundles)]
        (work / "ab.c").write_text(ab_source(ctrl, len(bundles), rec, block))
        exe = work / "ab"
        subprocess.run(["gcc", *C_FLAGS, "-I", str(bundles[0]), "-o", str(exe), str(work / "ab.c"), *objs, "-lm"],
                       check=True, capture_output=True)
        r = subprocess.run([str(exe), str(rounds)], check=True, capture_output=True, text=True)
        print(f"== {p} A/B: the bundles' {ctrl}_step linked into one binary, alternated every {block} steps on "
              f"the recorded inputs of the nominal loop (gcc {' '.join(C_FLAGS)}, double; wall ns per step; "
              f"{r.stderr.strip()})")
        for line in r.stdout.split("\n"):
            if line.strip():
                i, lo, p10, med, ratio, same = line.split()
                print(f"  {labels[int(i)]:12s} min {float(lo):8.1f}  p10 {float(p10):8.1f}  median {float(med):8.1f} ns"
                      f"  per-block ratio to {labels[0]}: median x{float(ratio):.4f}"
                      f"  final state and tau {'bit-identical' if same == '1' else 'DIFFER'}")


def _child(tree: Path, args: list) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run([sys.executable, str(Path(__file__).resolve()), *args], cwd=tree, env=env,
                       capture_output=True, text=True)   # this file, with the tree's packages first
    if r.returncode:
        raise RuntimeError(f"bench_kernel: the child for {tree} failed:\n{r.stderr}")
    return r


def _rollout_child(presets) -> int:
    from fnnsmc_cg import presets as pr
    from fnnsmc_cg.scenarios import get_scenario
    from fnnsmc_cg.sim.simulate import simulate
    import time

    out = {}
    for p in presets:
        ctrl, sc = pr.controller_for(p), get_scenario("nominal")
        simulate(ctrl, sc, backend="c", duration=0.01)            # compiled (or cached) first
        cpu = []
        for _ in range(3):
            marks = []   # CPU time after each chunk: the loop's, without the build and the lookup
            c0 = time.process_time()
            simulate(ctrl, sc, backend="c", progress=lambda done, total: marks.append(time.process_time()))
            if len(marks) >= 2:   # chunks 2..n, scaled to the n chunks
                cpu.append((marks[-1] - marks[0]) * len(marks) / (len(marks) - 1) * 1e3)
            else:                 # one chunk (the C loop's 10,000 samples): the whole warm call
                cpu.append((time.process_time() - c0) * 1e3)
        out[p] = min(cpu)
    print(json.dumps(out))
    return 0


def main(argv=None) -> int:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m bench.bench_kernel", description=__doc__.splitlines()[0])
    ap.add_argument("--trees", nargs="*", type=Path, default=None,
                    help="source trees to compare (default: git HEAD and the working tree)")
    ap.add_argument("--rev", default="HEAD", help="the git revision compared with the working tree (default HEAD)")
    ap.add_argument("--presets", nargs="+", default=["fnnsmc", "pid"])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--rollout", action="store_true", help="also the compiled 10 s closed loop per tree")
    ap.add_argument("--ab", action="store_true",
                    help="the bundles' steps linked into one binary and alternated per block (the A/B)")
    ap.add_argument("--block", type=int, default=250, help="steps per block of --ab (default 250)")
    ap.add_argument("--emit", type=Path, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--rollout-child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.emit is not None:
        emit(a.emit, a.presets)
        return 0
    if a.rollout_child:
        return _rollout_child(a.presets)
    with tempfile.TemporaryDirectory(prefix="bench-kernel-") as tmp:
        tmp = Path(tmp)
        trees = a.trees
        if not trees:
            head = tmp / "HEAD"
            head.mkdir()
            arch = subprocess.run(["git", "archive", a.rev], cwd=ROOT, check=True, capture_output=True)
            subprocess.run(["tar", "-x", "-C", str(head)], input=arch.stdout, check=True)
            trees = [head, ROOT]
        labels = [a.rev, "working tree"] if not a.trees else [str(t) for t in trees]
        exes, info = {}, {}
        for i, tree in enumerate(trees):
            d = tmp / f"t{i}"
            _child(tree, ["--emit", str(d), "--presets", *a.presets])
            info[i] = json.loads((d / "info.json").read_text())
        if a.ab:
            _run_ab([tmp / f"t{i}" for i in range(len(trees))], labels, a.presets, a.rounds, a.block)
            return 0
        for i, tree in enumerate(trees):
            for p in a.presets:
                for kind in ("api", "kernel"):
                    exes[(i, p, kind)] = info[i][p]["exe"][kind]
        times = {k: [] for k in exes}
        for _ in range(a.rounds):
            for k, exe in exes.items():
                r = subprocess.run([str(exe), str(a.reps), str(a.calls)], check=True, capture_output=True, text=True)
                times[k] += [float(x) for x in r.stdout.split()]
        roll = {i: {p: [] for p in a.presets} for i in range(len(trees))}
        if a.rollout:
            for rnd in range(4):
                order = list(enumerate(trees))
                for i, tree in (order if rnd % 2 == 0 else order[::-1]):   # alternating: neither goes first
                    r = _child(tree, ["--rollout-child", "--presets", *a.presets])
                    for p, v in json.loads(r.stdout.strip().splitlines()[-1]).items():
                        roll[i][p].append(v)
    for p in a.presets:
        print(f"== {p} (gcc {' '.join(C_FLAGS)}, double; ns of CPU time per step, median [min, max]; "
              f"api = the bundle's <name>_step, kernel = the CasADi function alone)")
        for kind in ("api", "kernel"):
            base = statistics.median(times[(0, p, kind)])
            base_min = min(times[(0, p, kind)])
            for i, lab in enumerate(labels):
                ts = times[(i, p, kind)]
                med = statistics.median(ts)
                ops = info[i][p]
                line = (f"  {kind:6s} {lab:12s} {med:8.1f} ns [{min(ts):.1f}, {max(ts):.1f}]  median x{med / base:.3f}"
                        f"  min x{min(ts) / base_min:.3f}")
                if kind == "kernel":
                    line += (f"  instr {ops['n_instructions']}  exp {ops['exp']} sin {ops['sin']} cos {ops['cos']} "
                             f"sqrt {ops['sqrt']} div {ops['div']} ?: {ops['select']} fmax/fmin {ops['fmax_fmin']} "
                             f"stmts {ops['lines']}")
                elif roll[i][p]:
                    line += (f"  rollout {min(roll[i][p]):.2f} ms CPU (lowest; median "
                             f"{statistics.median(roll[i][p]):.2f}; compiled 10 s loop)")
                print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
