"""The controller step side by side: the generated C (API step and kernel, gcc and clang), the
compiled Function and the CasADi VM from Python, the NumPy reference; the paper preset, FNNs of
more rules and arms of more joints.  The measurement is :mod:`fnnsmc_cg.timing`'s (the step
part of ``fnnsmc-cg bench``).

Usage (from the repository root)::

    python -m bench.bench_step [--rules 25 100 225 625] [--robots paper planar3 ur5 panda] [--json FILE]
"""
from __future__ import annotations

import argparse

from fnnsmc_cg import timing as benchmark, presets
from fnnsmc_cg.scenarios import get_scenario
from symbolic.jsonable import write_json


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rules", type=int, nargs="*", default=[25, 100, 225, 625])
    p.add_argument("--robots", nargs="*", default=["paper", "planar3", "ur5", "panda"])
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--json", metavar="FILE")
    a = p.parse_args(argv)
    print(benchmark.machine())
    doc = {"rules": {}, "robots": {}}
    print("| FNN-SMC | joints | rules | C API gcc [ns] | C kernel gcc [ns] | C API clang [ns] | compiled (Python) [us] "
          "| VM [us] | NumPy [us] | C API gcc vs NumPy |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    cases = [(f"paper m={int(round(k ** 0.5))}", benchmark._fnn_rules(int(round(k ** 0.5))), get_scenario("nominal"), k)
             for k in a.rules]
    for name in a.robots:
        if name == "paper":
            continue
        cases.append((name, presets.controller_for("fnnsmc", name), get_scenario("sine", robot=name), None))
    for label, ctrl, sc, k in cases:
        m = max(1, int(round((k or 25) ** 0.5)) // 5)
        c = benchmark.c_step_ns(ctrl, sc, rounds=a.rounds, calls=max(200, 2000 // m))
        py = benchmark.python_step_us(ctrl, sc, rounds=a.rounds, number=max(10, 200 // m))
        doc["rules" if k else "robots"][label] = {"c": c, "python": py, "n": ctrl.n}
        g, cl = c.get("gcc"), c.get("clang")
        npy = py["numpy"]
        rules = k if k else ctrl.params.get("rules", "-") if isinstance(ctrl.params, dict) else "-"
        f = lambda s, scale=1.0: "n/a" if s is None else f"{s['median'] * scale:.4g}"  # noqa: E731
        print(f"| {label} | {ctrl.n} | {rules} | {f(g and g['api'])} | {f(g and g['kernel'])} | "
              f"{f(cl and cl['api'])} | {f(py['compiled'])} | {f(py['vm'])} | {f(npy)} | "
              f"{'n/a' if not (npy and g) else format(npy['median'] * 1e3 / g['api']['median'], '.0f') + 'x'} |",
              flush=True)
    if a.json:
        write_json(a.json, doc)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
