"""The controller step's CasADi kernel, side by side for two source trees (issue 14, the step target).

``python -m bench.bench_kernel [--trees DIR ...] [--presets fnnsmc pid ...] [--rounds R] [--rollout]``

For each tree (default: ``--rev`` (HEAD) exported by ``git archive`` and the working tree) a child Python with
that tree first on ``sys.path`` builds each preset's step and, with that tree's code, the harnesses of
``fnnsmc_cg.benchmark`` (the bundle's deployable step and the CasADi kernel alone, ``gcc -std=c99
-O2``, double, on the recorded inputs of the preset's own 10 s nominal loop), and reports the step's
``n_instructions()`` and the calls counted in the kernel's C (``exp``, ``sin``, ``cos``, ``sqrt``,
divisions, ``?:``).  The harnesses of all trees run interleaved, round-robin, so the machine's load
hits them alike; figures are medians of the windows (ns of CPU time per step) and the ratios are of
medians.  ``--rollout`` also times the compiled
10 s closed loop of each tree
(CPU time of ``simulate(backend="c")``'s loop, from its chunks' progress calls as in
``fnnsmc_cg.benchmark.rollout_ms``; the lowest of 3 per child, 4 children per tree, alternating order).
On a loaded machine the medians move by 30 % between runs; the lowest window ("min") is the steadier
figure, and both ratios are printed.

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

__all__ = ["count_ops", "emit", "main"]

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
    """Build, for each preset, the harnesses of :mod:`fnnsmc_cg.benchmark` with gcc in ``out/<p>``.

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

    from fnnsmc_cg import benchmark, presets as pr
    from fnnsmc_cg.scenarios import get_scenario

    info = {}
    for name in presets:
        ctrl = pr.controller_for(name)
        d = out / name
        d.mkdir(parents=True, exist_ok=True)
        exes = benchmark._build_harnesses(ctrl, get_scenario("nominal"), None, d, {"gcc": shutil.which("gcc")},
                                          benchmark.C_SAMPLES)
        src = (d / "kernel" / "kernel.c").read_text()
        info[name] = {"n_instructions": ctrl.step.n_instructions(), "n_nodes": ctrl.step.n_nodes(),
                      "exe": {kind: str(exe) for (_, kind), exe in exes.items()}, **count_ops(src)}
    (out / "info.json").write_text(json.dumps(info))
    return info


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
    from fnnsmc_cg.simulate import simulate
    import time

    out = {}
    for p in presets:
        ctrl, sc = pr.controller_for(p), get_scenario("nominal")
        simulate(ctrl, sc, backend="c", duration=0.01)            # compiled (or cached) first
        cpu = []
        for _ in range(3):
            marks = []   # CPU time after each chunk: the loop's, without the build and the lookup
            simulate(ctrl, sc, backend="c", progress=lambda done, total: marks.append(time.process_time()))
            cpu.append((marks[-1] - marks[0]) * len(marks) / (len(marks) - 1) * 1e3)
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
