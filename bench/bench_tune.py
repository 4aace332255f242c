"""``fnnsmc-cg tune`` against the default rule: per arm and controller, the tuned file's figures
side by side with the default's, the time per tune, and a held-out sweep with confidence intervals.

For each case (``ARM:CONTROLLER``) the bench runs ``fnnsmc-cg tune`` (in this process, through
:func:`fnnsmc_cg.cli.main`, so its build, search and checks are what a user gets), then measures
default and tuned parameters on the full scenario (10 s; the tune saw ``--duration`` s):

* per-joint RMS tracking error [rad], the largest ``|tau| / tau_max``, the mean chattering index
  [N m per sample] (:func:`fnnsmc_cg.sim.simulate.simulate`, compiled C);
* the exact sampled margins along the reference (:func:`fnnsmc_cg.loop_checks.sampled_stability_check`,
  40 points, 8 for the disk margin): spectral radius, disk margin, Ms;
* ``--heldout``: a sweep (:func:`fnnsmc_cg.sim.sweep.run_sweep`) with another seed, payloads outside
  the tuning grid and an initial offset, default and tuned on the same draws; mean RMS per joint
  with a 95 % bootstrap interval (2000 resamples of the runs).

Arms: ``paper``, ``z1`` (example-robot-data's Unitree Z1 URDF with its friction, ``--tip link06``: 6
joints; skipped when example-robot-data is missing), ``panda`` and any shipped robot name.

Usage (from the repository root)::

    python -m bench.bench_tune --case paper:fnnsmc --case z1:fnnsmc --case z1:ct --budget 100 --heldout
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

Z1 = ("/work/venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/z1_description/urdf/"
      "z1.urdf")


def _z1_path() -> str | None:
    try:
        import example_robot_data  # noqa: F401  (the package locates its data)
        from example_robot_data.robots_loader import getModelPath
        return str(Path(getModelPath("z1_description/urdf/z1.urdf")) / "z1_description/urdf/z1.urdf")
    except Exception:   # noqa: BLE001 - optional data: fall back to the known install path
        return Z1 if Path(Z1).exists() else None


def _robot(arm: str):
    """``(cli args, robot for the library, scenario)`` of an arm name.

    Parameters
    ----------
    arm : str
        ``paper``, ``z1`` or a shipped robot.

    Returns
    -------
    tuple or None
        None when the arm's data is not installed.
    """
    from fnnsmc_cg.robot_formats import RobotSpec
    if arm == "paper":
        return [], None, "nominal"
    if arm == "z1":
        path = _z1_path()
        if path is None:
            return None
        return ["--robot", path, "--tip", "link06"], RobotSpec(path, tip="link06"), "sine"
    return ["--robot", arm], arm, "sine"


def _measure(ctrl, robot, scenario: str, params) -> dict:
    from fnnsmc_cg.loop_checks import QUICK_POINTS, sampled_stability_check
    from fnnsmc_cg.scenarios import get_scenario
    from fnnsmc_cg.sim.metrics import compute_metrics
    from fnnsmc_cg.sim.simulate import simulate
    sc = get_scenario(scenario) if robot is None else get_scenario(scenario, robot=robot)
    res = simulate(ctrl, sc, backend="c", params=params)
    m = compute_metrics(res)
    p = ctrl.p0 if params is None else params
    tau_max = np.array([p[ctrl.param_index(f"tau_max[{j}]")] for j in range(ctrl.n)])
    st = sampled_stability_check(ctrl, sc.plant(), sc, p, points=5 * QUICK_POINTS, margins="spread")
    f = st.figures
    return {"rms": [float(x) for x in m.rms_error], "peak_ratio": float(np.max(np.array(m.max_torque) / tau_max)),
            "chatter": float(np.mean(m.chattering_index)), "stable": bool(st.holds),
            "rho": f.get("worst_spectral_radius"), "disk": f.get("disk_margin"), "Ms": f.get("Ms"),
            "diverged": res.diverged is not None}


def _ci(x: np.ndarray, rng) -> tuple:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (float("inf"),) * 3
    boots = rng.choice(x, size=(2000, x.size), replace=True).mean(axis=1)
    return float(x.mean()), float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975))


def _heldout(name: str, robot, scenario: str, params, runs: int, payload: tuple, seed: int, built=None) -> dict:
    from fnnsmc_cg.sim.sweep import SweepSpec, run_sweep
    rng = np.random.default_rng(0)
    out = {}
    for label, p in (("default", None), ("tuned", params)):
        spec = SweepSpec(controllers=(name,), robot=robot, scenario=scenario, runs=runs, payload=payload,
                         q0_spread=0.02, seed=seed, params=() if p is None else ((name, tuple(float(v) for v in p)),),
                         build=((name, tuple((built or {}).items())),) if p is not None and built else ())
        res = run_sweep(spec, workers=1, progress=False, plot=False)
        kept = res.per_run_metrics[name]
        n = sum(1 for k in kept if k.startswith("rms_error["))
        out[label] = {"diverged": int(np.sum(kept["diverged"])),
                      "rms": [_ci(np.asarray(kept[f"rms_error[{j}]"]), rng) for j in range(n)]}
    return out


def main(argv=None) -> int:
    """Run the cases and print the tables (Markdown); ``--json`` writes every figure.

    Parameters
    ----------
    argv : list of str, optional
        The command line (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    from fnnsmc_cg import cli
    from fnnsmc_cg.params_file import build_options, design_model, read_params
    from fnnsmc_cg.presets import controller_for

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="append", default=None, help="ARM:CONTROLLER (repeatable; default paper:fnnsmc)")
    ap.add_argument("--budget", type=float, default=100.0)
    ap.add_argument("--starts", type=int, default=1)
    ap.add_argument("--extra", default="", help="extra tune options for every case (one string)")
    ap.add_argument("--fallback", default="", help="tune options of a second run when the first is infeasible (exit 5)")
    ap.add_argument("--heldout", action="store_true")
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--out", default="bench_tune_out")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    out_dir = Path(a.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows, doc = [], {}
    for case in a.case or ["paper:fnnsmc"]:
        arm, _, name = case.partition(":")
        extra = a.extra.split()
        if "=" in name:      # paper:fnnsmc=--max-chatter,1
            name, _, opts = name.partition("=")
            extra += opts.split(",")
        r = _robot(arm)
        if r is None:
            print(f"{case}: skipped (example-robot-data not installed)")
            continue
        args, robot, scenario = r
        path = out_dir / f"{arm}_{name}.toml"
        t0 = time.perf_counter()
        code = cli.main(["tune", *args, "--controller", name, "--budget", str(a.budget), "--starts", str(a.starts),
                         *extra, "--out", str(path)])
        wall = time.perf_counter() - t0
        entry = {"case": case, "exit": code, "tune_s": wall, "options": extra}
        if code == 5 and a.fallback:
            entry["first"] = {"exit": code, "tune_s": wall, "options": list(extra)}
            extra = extra + a.fallback.split()
            t0 = time.perf_counter()
            code = cli.main(["tune", *args, "--controller", name, "--budget", str(a.budget), "--starts", str(a.starts),
                             *extra, "--out", str(path)])
            wall = time.perf_counter() - t0
            entry.update(exit=code, tune_s=wall, options=extra)
        ctrl = controller_for(name, robot)
        entry["default"] = _measure(ctrl, robot, scenario, None)
        if code in (0, 4, 130) and path.exists():
            built = build_options(path, name, robot)     # the controller the file is for (for.*)
            tuned_ctrl = controller_for(name, robot, **built) if built else ctrl
            p = read_params(path, tuned_ctrl, name, design_model(robot))
            entry["tuned"] = _measure(tuned_ctrl, robot, scenario, p)
            entry["built"] = built
            entry["record"] = tomllib.loads(path.read_text())["tune"]
            if a.heldout:
                tune_payload = entry["record"].get("payload")
                hi = float(tune_payload[1]) if isinstance(tune_payload, list) else (0.0 if arm != "paper" else 0.0)
                payload = (hi + 0.5, hi + 2.0) if arm == "paper" else (hi + 0.2, hi + 1.0)
                entry["heldout"] = {"payload": payload, "seed": 7,
                                    **_heldout(name, robot, scenario, p, a.runs, payload, 7, built)}
        doc[case] = entry
        rows.append(entry)
        if a.json:                                   # after each case: a cut-off bench keeps what it measured
            Path(a.json).write_text(json.dumps(doc, indent=1, default=float))
        print(json.dumps({k: entry[k] for k in ("case", "exit", "tune_s")}), flush=True)
    print("\n| case | exit | tune [s] | | max joint RMS [rad] | peak / tau_max | chattering [N m/sample] | "
          "stable | disk margin | Ms |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for e in rows:
        for label in ("default", "tuned"):
            m = e.get(label)
            if m is None:
                continue
            print(f"| {e['case']} {' '.join(e['options'])} | {e['exit']} | {e['tune_s']:.0f} | {label} | {max(m['rms']):.4g} | "
                  f"{m['peak_ratio']:.3g} | {m['chatter']:.4g} | {m['stable']} | "
                  f"{(m['disk'] if m['disk'] is not None else float('nan')):.3g} | "
                  f"{(m['Ms'] if m['Ms'] is not None else float('nan')):.3g} |")
    if any("heldout" in e for e in rows):
        print("\n| case | held-out payload [kg] | | joint | mean RMS [rad] | 95 % interval | diverged |")
        print("|---|---|---|---|---|---|---|")
        for e in rows:
            h = e.get("heldout")
            if not h:
                continue
            for label in ("default", "tuned"):
                for j, (mu, lo, hi) in enumerate(h[label]["rms"]):
                    print(f"| {e['case']} | {h['payload'][0]:g}..{h['payload'][1]:g} | {label} | {j + 1} | {mu:.4g} | "
                          f"[{lo:.4g}, {hi:.4g}] | {h[label]['diverged']}/{a.runs} |")
    if a.json:
        Path(a.json).write_text(json.dumps(doc, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
