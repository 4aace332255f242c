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

``--floor FRAC`` (paper arm, nominal 10 s): the least chattering of *any* torque sequence whose
RMS error is at most FRAC x the preset's, per joint (or, ``--floor-rms max``, at most FRAC x the
preset's worst joint on every joint), relative to the preset's per-joint chattering index: an
optimal-control problem over the torque samples (:func:`chattering_floor`, Ipopt), with the exact
plant, the disturbance known in advance and no feedback structure.  The arm is held on the
reference after the optimised window (``--floor-transient``), so the figure is an upper bound of the
true floor (0.3 s -> 1 s moves it by about 3 %): a ratio well below 1 shows a target "RMS <= FRAC x
the preset's with no more chattering" within physics' reach, and no controller goes far below it.

Usage (from the repository root)::

    python -m bench.bench_tune --case paper:fnnsmc --case z1:fnnsmc --case z1:ct --budget 100 --heldout
    python -m bench.bench_tune --floor 1 --floor 0.45 --floor 0.3333 --floor 0.25

The paper target (``paper:fnnsmc``: the tuned worst-joint RMS at most a third of the preset's, each
joint's chattering index at most the preset's, ``|tau| <= 2000 N m``) is judged and printed after
the case; ``--first-stage OPTS`` tunes with ``OPTS`` added (relaxed margins: the preset itself has
Ms 2.64), then again from that file under the issue's margins::

    python -m bench.bench_tune --budget 200 --heldout --first-stage "--disk-min 0.5 --ms-max 2.7" \
      --case "paper:fnnsmc=--duration,10,--span,1e4,--objective,rms_max,--max-chatter,1,--chatter-per-joint,\
    --bound,Theta_delta=1e-3:1e5,--bound,Theta_rho=1e-3:1e5,--bound,gamma=1e-7:1,--bound,eps=1e-4:1,\
    --bound,e_max=0.005:3,--bound,alpha_w=1:1e4,--seed,3"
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
            "chatter": float(np.mean(m.chattering_index)), "chatter_joint": [float(x) for x in m.chattering_index],
            "stable": bool(st.holds),
            "rho": f.get("worst_spectral_radius"), "disk": f.get("disk_margin"), "Ms": f.get("Ms"),
            "diverged": res.diverged is not None}


#: The paper preset's nominal (10 s) figures (``fnnsmc-cg paper``'s metrics.csv): RMS error [rad] and
#: chattering index [N m per sample] per joint.
PRESET_RMS = (0.02372101753911064, 0.015968626365971673)
PRESET_CHATTER = (0.0848439844045567, 0.043135670892028875)


def chattering_floor(frac: float, *, transient: float = 0.3, rms: str = "joint", chatter: str = "joint",
                     rms_ref=PRESET_RMS, chatter_ref=PRESET_CHATTER, n_sub: int = 4) -> dict:
    """The least chattering of any torque sequence with RMS error <= ``frac`` x the reference's (paper arm, nominal).

    The torque samples ``tau_0 .. tau_{N-1}`` (zero-order held, ``Ts`` = 1 ms, over the nominal
    scenario's 10 s) are decision variables of an optimal-control problem on the exact plant (RK4,
    ``n_sub`` sub-steps per sample; its Coulomb ``sign`` friction smoothed as ``tanh(qdot / 0.01)``),
    with the disturbance ``De = 0.5 sin t`` known in advance and ``q(0) = [0.1, -0.1]``, ``qdot(0) = 0``.
    Minimised: ``z`` with ``mean_k |tau_j,k - tau_j,k-1| <= z chatter_ref_j`` for every joint
    (``chatter="joint"``) or their sum (``"mean"``), subject to ``RMS_j <= frac rms_ref_j``
    (``rms="joint"``) or ``<= frac max(rms_ref)`` (``"max"``).  From ``transient`` s on the arm is
    held on the reference with the inverse-dynamics torque (its own variation on ``[transient, 10)``
    counted exactly): a restriction, so ``z`` is an upper bound of the true floor (measured: 0.882 at
    0.3 s, 0.852 at 1 s for ``frac = 1/3``).  The first sample's torque is free (the index counts the
    jumps between samples).

    Parameters
    ----------
    frac : float
        RMS bound relative to the reference, > 0.
    transient : float
        Optimised window [s], in (0, 10).
    rms : {"joint", "max"}
        Each joint against its own reference RMS, or every joint against the worst.
    chatter : {"joint", "mean"}
        Bound each joint's chattering index or their sum.
    rms_ref, chatter_ref : sequence of float
        Reference RMS [rad] and chattering index [N m per sample] per joint (default: the preset's).
    n_sub : int
        RK4 sub-steps per sample.

    Returns
    -------
    dict
        ``z`` (the chattering ratio), ``solved`` (Ipopt's verdict), ``rms`` and ``chatter`` per joint
        of the optimum, its ``peak`` torque [N m], ``seconds``, and the optimal ``tau`` [N m] and
        tracking ``error`` [rad] over the optimised window (arrays, shape (2, transient / Ts)).
    """
    import dataclasses

    import casadi as ca

    from fnnsmc_cg.scenarios import get_scenario
    model = get_scenario("nominal").plant()
    smooth = model.with_friction(dataclasses.replace(model.friction, model="tanh", width=0.01))
    Ts, NT = 1e-3, 10000
    N = int(round(transient / Ts))
    x, u, tk = ca.MX.sym("x", 4), ca.MX.sym("u", 2), ca.MX.sym("t")

    def rhs(xx, tt):
        return ca.vertcat(xx[2:], smooth.forward(xx[:2], xx[2:], u, 0.5 * ca.sin(tt) * ca.DM.ones(2)))
    h, xx, tt = Ts / n_sub, x, tk
    for _ in range(n_sub):
        k1 = rhs(xx, tt)
        k2 = rhs(xx + h / 2 * k1, tt + h / 2)
        k3 = rhs(xx + h / 2 * k2, tt + h / 2)
        k4 = rhs(xx + h * k3, tt + h)
        xx, tt = xx + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), tt + h
    step = ca.Function("step", [x, u, tk], [xx]).expand()
    t = np.arange(NT) * Ts
    qd = np.vstack([0.5 * np.sin(np.pi * t)] * 2)
    vd = np.vstack([0.5 * np.pi * np.cos(np.pi * t)] * 2)
    ad = np.vstack([-0.5 * np.pi ** 2 * np.sin(np.pi * t)] * 2)
    tau_id = np.array([np.array(model.inverse(qd[:, k], vd[:, k], ad[:, k], 0.5 * np.sin(t[k]) * np.ones(2))).ravel()
                       for k in range(NT)]).T
    tail = np.abs(np.diff(tau_id[:, N:], axis=1)).sum(axis=1)
    rms_ref, chatter_ref = np.asarray(rms_ref, float), np.asarray(chatter_ref, float)
    bound = frac * rms_ref if rms == "joint" else np.full(2, frac * rms_ref.max())
    opti = ca.Opti()
    X, U, S, z = opti.variable(4, N + 1), opti.variable(2, N), opti.variable(2, N), opti.variable()
    opti.subject_to(X[:, 0] == ca.DM([0.1, -0.1, 0.0, 0.0]))
    opti.subject_to(X[:, 1:] == step.map(N)(X[:, :-1], U, ca.DM(t[:N]).T))
    opti.subject_to(X[:, N] == ca.DM(np.r_[qd[:, N], vd[:, N]]))
    dU = ca.horzcat(U, ca.DM(tau_id[:, N]))
    dU = dU[:, 1:] - dU[:, :-1]
    opti.subject_to(ca.vec(S - dU) >= 0)
    opti.subject_to(ca.vec(S + dU) >= 0)
    opti.subject_to(opti.bounded(-2000.0, ca.vec(U), 2000.0))
    E = X[:2, :N] - qd[:, :N]
    for j in range(2):
        opti.subject_to(ca.sumsqr(E[j, :]) <= bound[j] ** 2 * NT)
        if chatter == "joint":
            opti.subject_to((ca.sum2(S[j, :]) + tail[j]) / (NT - 1) <= z * chatter_ref[j])
    if chatter == "mean":
        opti.subject_to((ca.sum(ca.vec(S)) + tail.sum()) / (NT - 1) <= z * chatter_ref.sum())
    opti.minimize(z)
    w = np.clip(t[:N + 1] / min(transient, 0.05), 0.0, 1.0)
    blend = 3 * w ** 2 - 2 * w ** 3
    opti.set_initial(X[:2, :], np.array([[0.1], [-0.1]]) * (1 - blend) + qd[:, :N + 1] * blend)
    opti.set_initial(X[2:, :], vd[:, :N + 1] * blend)
    opti.set_initial(U, tau_id[:, :N])
    opti.set_initial(z, 2.0)
    opti.solver("ipopt", {"print_time": False}, {"max_iter": 500, "print_level": 0, "tol": 1e-8, "sb": "yes"})
    t0 = time.perf_counter()
    try:
        st, solved = opti.solve(), True
    except RuntimeError:
        st, solved = opti.debug, False
    Uv = np.array(st.value(U)).reshape(2, -1)
    e = np.array(st.value(X))[:2, :N] - qd[:, :N]
    full = np.hstack([Uv, tau_id[:, N:]])
    return {"frac": frac, "z": float(st.value(z)), "solved": solved, "rms": np.sqrt((e ** 2).sum(axis=1) / NT).tolist(),
            "rms_bound": bound.tolist(), "chatter": np.abs(np.diff(full, axis=1)).mean(axis=1).tolist(),
            "peak": float(np.abs(Uv).max()), "seconds": time.perf_counter() - t0,
            "tau": Uv, "error": e}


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
    ap.add_argument("--first-stage", default="", metavar="OPTS",
                    help="tune options of a first stage only (one string, e.g. relaxed margins); the case is then "
                         "tuned again from the first stage's file (--params) without them, with the same budget")
    ap.add_argument("--heldout", action="store_true")
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--out", default="bench_tune_out")
    ap.add_argument("--json", default=None)
    ap.add_argument("--floor", action="append", type=float, default=None, metavar="FRAC",
                    help="the paper arm's chattering floor at RMS <= FRAC x the preset's (repeatable; no tune)")
    ap.add_argument("--floor-rms", choices=("joint", "max"), default="joint")
    ap.add_argument("--floor-chatter", choices=("joint", "mean"), default="joint")
    ap.add_argument("--floor-transient", type=float, default=0.3)
    a = ap.parse_args(argv)
    if a.floor:
        print("| RMS bound (x preset) | chattering floor (x preset) | solved | RMS [rad] | chattering [N m/sample] | "
              "peak [N m] | s |")
        print("|---|---|---|---|---|---|---|")
        for frac in a.floor:
            r = chattering_floor(frac, transient=a.floor_transient, rms=a.floor_rms, chatter=a.floor_chatter)
            print(f"| {frac:.4g} ({a.floor_rms}) | {r['z']:.4f} ({a.floor_chatter}) | {r['solved']} | "
                  f"{', '.join(f'{v:.5f}' for v in r['rms'])} | {', '.join(f'{v:.4f}' for v in r['chatter'])} | "
                  f"{r['peak']:.0f} | {r['seconds']:.1f} |", flush=True)
        return 0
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
                         *extra, *a.first_stage.split(), "--out", str(path)])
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
        if a.first_stage and code in (0, 4) and path.exists():
            first = out_dir / f"{arm}_{name}_stage1.toml"
            path.replace(first)
            entry["first"] = {"exit": code, "tune_s": wall, "options": extra + a.first_stage.split()}
            t0 = time.perf_counter()
            code = cli.main(["tune", *args, "--controller", name, "--budget", str(a.budget), "--starts", str(a.starts),
                             *extra, "--params", str(first), "--out", str(path)])
            wall = time.perf_counter() - t0
            entry.update(exit=code, tune_s=wall, second_from=str(first))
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
        if arm == "paper" and name == "fnnsmc" and "tuned" in entry:
            t = entry["tuned"]
            entry["paper_target"] = {"rms_ratio": max(t["rms"]) / max(PRESET_RMS),
                                     "chatter_ratio": [c / c0 for c, c0 in zip(t["chatter_joint"], PRESET_CHATTER)],
                                     "peak_torque_ratio": t["peak_ratio"]}
            pt = entry["paper_target"]
            pt["met"] = bool(pt["rms_ratio"] <= 1 / 3 and max(pt["chatter_ratio"]) <= 1 + 1e-6 and t["peak_ratio"] <= 1)
            print(f"paper target (worst-joint RMS <= 1/3 of the preset's, each joint's chattering <= the preset's, "
                  f"|tau| <= 2000 N m): RMS ratio {pt['rms_ratio']:.3f}, chattering ratios "
                  f"{', '.join(f'{c:.6f}' for c in pt['chatter_ratio'])}, peak {t['peak_ratio']:.3f} of tau_max: "
                  f"{'met' if pt['met'] else 'NOT met'}", flush=True)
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
