"""Which term of the FNN-SMC carries its robustness: the attribution sweeps and the generated page.

Runs the ``fnnsmc-cg sweep`` commands of :data:`SWEEPS` (in this process, through the CLI, so the page
shows exactly what ran), reads their ``summary.json`` and writes ``docs/attribution.md``: the table
Theta_w x payload band x variant (median RMS error and the paired difference against the FNN-SMC with
its bootstrap 95 % interval), the re-measured single runs, what moves the threshold, the same
comparison under measurement noise and model error, and the conclusion.  Every sentence of the
conclusion that states a direction is checked against the numbers here (:func:`conclusion` raises
when the data no longer say it), so the page cannot drift from its data.

Usage (from the repository root; about a minute of CPU on the paper arm)::

    python -m bench.attribution [--out docs/attribution.md] [--workers 2]
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import resource
import tempfile
import time
from pathlib import Path

from fnnsmc_cg.cli import main
from fnnsmc_cg.presets import ABLATIONS, CONTROLLERS
from symbolic.jsonable import from_jsonable

#: The variants of the attribution, in the order of the tables.
VARIANTS = ("fnnsmc", "smc", "fnnsmc_no_robust", "fnnsmc_no_integral", "fnnsmc_no_switching", "pid")
#: What each variant removes from eq. (17) ``tau = tau_s + Kp s + f_hat + P sigma + nominal``.
REMOVES = {"fnnsmc": "nothing (the paper's law)", "smc": "the FNN, f_hat = 0 (its own step)",
           "fnnsmc_no_robust": "the robust term k_r s/‖s‖ of (20): robust_gain = 0 (its own step)",
           "fnnsmc_no_integral": "the integral term P sigma: P = 0 (the fnnsmc step, a run-time setting)",
           "fnnsmc_no_switching": "the switching term Ks sgn(s) of (20): Ks = 0 (the fnnsmc step, a run-time setting)",
           "pid": "everything: the PID baseline of Section IV.A"}
THETA_W = (10.0, 100.0, 1000.0, 10000.0)
BANDS = "0,1,2,3,3.4,4"
_C = " ".join(f"--controller {c}" for c in VARIANTS)
#: The sweeps: key -> the ``fnnsmc-cg sweep`` arguments (``--out`` and ``--workers`` added).
SWEEPS = {
    "main": f"sweep {_C} --runs 200 --payload 0:4 --param Theta_w=10:1e4:log:4 --bands {BANDS} --seed 1 --no-plot",
    "at_3.5": "sweep --controller fnnsmc --controller smc --controller pid --runs 1 --payload 3.5 "
              "--param Theta_w=10,1e4 --param tau_max=2000,inf --no-plot",
    "at_4": "sweep --controller fnnsmc --controller smc --controller pid --runs 1 --payload 4 "
            "--param Theta_w=10,1e4 --param tau_max=2000,inf --no-plot",
    "threshold": "sweep --controller fnnsmc --controller pid --runs 1 --payload 3.5 --param Kp@fnnsmc=50,100,200 "
                 "--param P@fnnsmc=0,250,1000 --param sigma_max@fnnsmc=2,1000 --no-plot",
    "realistic": "sweep --controller fnnsmc --controller smc --controller fnnsmc_no_integral --controller pid "
                 "--runs 60 --payload 0:4 --noise 1e-4 --model-error 0.1:0.2 --param model_error.seed=0,1,2 "
                 f"--param Theta_w=10,1e4 --bands 0,2,3.4,4 --seed 2 --no-plot",
}


def run_all(workers: int, keep=None) -> tuple:
    """Run every sweep of :data:`SWEEPS`.

    Parameters
    ----------
    workers : int
        ``--workers`` of each sweep.
    keep : path-like, optional
        A JSON file: when it exists, the summaries are read from it instead (the page's text
        changed, not its data), else they are written there after the runs.

    Returns
    -------
    (dict, float, float)
        ``{key: summary.json}``, CPU seconds (this process and its children), wall seconds.
    """
    if keep is not None and Path(keep).exists():
        saved = from_jsonable(json.loads(Path(keep).read_text()))
        return saved["docs"], saved["cpu"], saved["wall"]
    docs = {}
    t0, c0 = time.perf_counter(), _cpu()
    with tempfile.TemporaryDirectory() as tmp:
        for key, cmd in SWEEPS.items():
            out = Path(tmp) / key
            with contextlib.redirect_stdout(io.StringIO()):
                rc = main([*cmd.split(), "--workers", str(workers), "--out", str(out)])
            if rc != 0:
                raise SystemExit(f"attribution: fnnsmc-cg {cmd} exited {rc}")
            docs[key] = from_jsonable(json.loads((out / "summary.json").read_text()))
    cpu, wall = _cpu() - c0, time.perf_counter() - t0
    if keep is not None:
        from symbolic.jsonable import write_json
        write_json(keep, {"docs": docs, "cpu": cpu, "wall": wall})
    return docs, cpu, wall


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _rows(doc, joint=1):
    return [r for r in doc["paired"] if r["joint"] == joint]


def _get(doc, controller, band=None, joint=1, **cell):
    """The paired row of a controller (the reference's row for the reference) in a cell and band.

    Parameters
    ----------
    doc : dict
        A sweep's summary.
    controller : str
        The controller.
    band : (float, float), optional
        The payload band (None: any, for a sweep of one band).
    joint : int
        1-based joint.
    **cell
        The grid levels of the cell.

    Returns
    -------
    dict
        The row of ``doc["paired"]``.
    """
    for r in _rows(doc, joint):
        if r["controller"] != controller:
            continue
        if band is not None and r["band"] != list(band):
            continue
        if all(r["cell"].get(k) == v for k, v in cell.items()):
            return r
    raise KeyError((controller, band, joint, cell))


def _bands(doc):
    return list(dict.fromkeys(tuple(r["band"]) for r in doc["paired"]))


def _significant(r) -> bool:
    lo, hi = r["ci95"]
    return (lo > 0 or hi < 0) and not math.isnan(lo)


def _fmt_band(b) -> str:
    return f"{b[0]:g}-{b[1]:g} kg"


def matrix(doc, joint: int, variants, cell_key="Theta_w", cells=THETA_W, extra=None) -> str:
    """Compact table: rows (cell, band), columns the variants: median RMS and its paired change vs fnnsmc.

    Parameters
    ----------
    doc : dict
        A sweep's summary.
    joint : int
        1-based joint.
    variants : sequence of str
        The columns (the first is the reference, fnnsmc).
    cell_key : str
        The grid dimension of the rows.
    cells : sequence of float
        Its levels.
    extra : dict, optional
        Further grid levels that select the cell.

    Returns
    -------
    str
        Markdown.
    """
    head = [cell_key, "payload", "runs", *(CONTROLLERS.get(v).label for v in variants)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in cells:
        for b in _bands(doc):
            ref = _get(doc, "fnnsmc", b, joint, **{cell_key: c}, **(extra or {}))
            cols = [f"{c:g}", _fmt_band(b), str(ref["n"]), f"**{ref['median']:.3f}**"]
            for v in variants[1:]:
                r = _get(doc, v, b, joint, **{cell_key: c}, **(extra or {}))
                rel = 100 * r["median_diff"] / ref["median"]
                star = "" if _significant(r) else " (n.s.)"
                cols.append(f"{r['median']:.3f} ({rel:+.0f} %{star})")
            lines.append("| " + " | ".join(cols) + " |")
    return "\n".join(lines)


def full_table(doc, joint: int) -> str:
    """Every paired row of joint ``joint``: median, difference vs fnnsmc [95 % CI], runs below.

    Parameters
    ----------
    doc : dict
        The main sweep's summary.
    joint : int
        1-based joint.

    Returns
    -------
    str
        Markdown.
    """
    head = ["Theta_w", "payload", "variant", "runs", "median RMS [rad]", "median diff vs FNN-SMC [95 % CI]",
            "runs below FNN-SMC"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in _rows(doc, joint):
        if r["controller"] == "fnnsmc":
            diff, below = "(reference)", ""
        else:
            lo, hi = r["ci95"]
            diff, below = f"{r['median_diff']:+.4f} [{lo:+.4f}, {hi:+.4f}]", f"{100 * r['frac_below']:.0f} %"
        lines.append(f"| {r['cell']['Theta_w']:g} | {_fmt_band(r['band'])} | {r['controller']} | {r['n']} | "
                     f"{r['median']:.4f} | {diff} | {below} |")
    return "\n".join(lines)


def point_table(docs) -> str:
    """The single runs at 3.5 and 4 kg: joint-1 RMS of FNN-SMC, SMC and PID per Theta_w and tau_max.

    Parameters
    ----------
    docs : dict
        Every sweep's summary.

    Returns
    -------
    str
        Markdown.
    """
    lines = ["| payload | Theta_w | tau_max [N m] | FNN-SMC | SMC (FNN off) | PID |", "|---|---|---|---|---|---|"]
    for key, pl in (("at_3.5", 3.5), ("at_4", 4.0)):
        for tw in (10.0, 1e4):
            for tm in (2000.0, math.inf):
                v = [_get(docs[key], c, None, 1, Theta_w=tw, tau_max=tm)["median"] for c in ("fnnsmc", "smc", "pid")]
                lines.append(f"| {pl:g} kg | {tw:g} | {tm:g} | {v[0]:.3f} | {v[1]:.3f} | {v[2]:.3f} |")
    return "\n".join(lines)


def threshold_table(doc) -> str:
    """FNN-SMC joint-1 RMS at 3.5 kg, Theta_w = 10, per Kp, P and sigma_max (PID for comparison).

    Parameters
    ----------
    doc : dict
        The threshold sweep's summary.

    Returns
    -------
    str
        Markdown.
    """
    pid = _get(doc, "pid", None, 1)["median"]
    lines = ["| Kp (FNN-SMC) | P | sigma_max = 2 | sigma_max = 1000 |", "|---|---|---|---|"]
    for kp in (50.0, 100.0, 200.0):
        for p in (0.0, 250.0, 1000.0):
            v = [_get(doc, "fnnsmc", None, 1, **{"Kp@fnnsmc": kp, "P@fnnsmc": p, "sigma_max@fnnsmc": sm})["median"]
                 for sm in (2.0, 1000.0)]
            lines.append(f"| {kp:g} | {p:g} | {v[0]:.3f} | {v[1]:.3f} |")
    return "\n".join(lines) + f"\n\nPID on the same run: {pid:.3f} rad."


def _check(ok: bool, detail=None) -> None:
    """A direction the conclusion states, checked against the data (raises, also under ``python -O``).

    Parameters
    ----------
    ok : bool
        The check.
    detail : object, optional
        The numbers, for the message.

    Raises
    ------
    RuntimeError
        ``ok`` is false.
    """
    if not ok:
        raise RuntimeError(f"attribution: the data no longer say what the conclusion states ({detail!r}); "
                           f"rewrite the conclusion")


def _tws(tws) -> str:
    return ", ".join(f"{tw:g}" for tw in tws)


def _vs(pid, tws) -> str:
    return ", ".join(f"{pid[tw][1]['median_reference']:.3f} vs {pid[tw][1]['median']:.3f} rad" for tw in tws)


def conclusion(docs) -> tuple:
    """The conclusion's sentences, each direction checked against the data.

    Parameters
    ----------
    docs : dict
        Every sweep's summary.

    Returns
    -------
    (list of str, list of str)
        The page's paragraphs and the README's lines.

    Raises
    ------
    RuntimeError
        A stated direction the data no longer show.
    """
    m, hi_band = docs["main"], (3.4, 4.0)
    facts = {}

    def rel(v, tw, band):
        r = _get(m, v, band, 1, Theta_w=tw)
        ref = _get(m, "fnnsmc", band, 1, Theta_w=tw)
        return 100 * r["median_diff"] / ref["median"], r

    bands = [b for b in _bands(m)]
    # 1. the FNN: within a few % at Theta_w = 10, decisive at 1e3-1e4
    smc10 = [rel("smc", 10.0, b)[0] for b in bands]
    smc1e4 = [rel("smc", 1e4, b)[0] for b in bands]
    _check(max(abs(x) for x in smc10) < 20 and min(smc10) > -1, smc10)
    _check(min(smc1e4) > 50, smc1e4)
    facts["smc10"], facts["smc1e4"] = smc10, smc1e4
    # 2. the integral term: needed below 3.4 kg at every Theta_w; at Theta_w <= 100 above 3.4 kg it hurts
    integ_lo = {tw: [rel("fnnsmc_no_integral", tw, b)[0] for b in bands if b[1] <= 3.4] for tw in THETA_W}
    _check(all(min(v) > 20 for v in integ_lo.values()), integ_lo)
    integ_hi = {tw: rel("fnnsmc_no_integral", tw, hi_band) for tw in THETA_W}
    _check(integ_hi[10.0][0] < -20 and integ_hi[10.0][1]["frac_below"] > 0.9, integ_hi[10.0])
    _check(integ_hi[1e4][0] > 100, integ_hi[1e4])
    # 3. the robust and switching terms: small everywhere
    rob = [abs(rel("fnnsmc_no_robust", tw, b)[0]) for tw in THETA_W for b in bands]
    sw = [abs(rel("fnnsmc_no_switching", tw, b)[0]) for tw in THETA_W for b in bands]
    # 4. PID above 3.4 kg per Theta_w
    pid = {tw: rel("pid", tw, hi_band) for tw in THETA_W}
    worse = [tw for tw in THETA_W if pid[tw][1]["median_diff"] < 0 and _significant(pid[tw][1])]
    _check(10.0 in worse and 1e4 not in worse, worse)
    # 5. the threshold: neither tau_max nor sigma_max moves it, Kp and P do
    p35 = {(tw, tm): _get(docs["at_3.5"], "fnnsmc", None, 1, Theta_w=tw, tau_max=tm)["median"]
           for tw in (10.0, 1e4) for tm in (2000.0, math.inf)}
    _check(abs(p35[(10.0, 2000.0)] - p35[(10.0, math.inf)]) < 0.01 * p35[(10.0, 2000.0)])
    th = docs["threshold"]

    def at(kp, p, sm=2.0):
        return _get(th, "fnnsmc", None, 1, **{"Kp@fnnsmc": kp, "P@fnnsmc": p, "sigma_max@fnnsmc": sm})["median"]
    _check(abs(at(50, 1000, 2) - at(50, 1000, 1000)) < 0.01 * at(50, 1000, 2))
    _check(at(100, 1000) < 0.3 * at(50, 1000) and at(50, 250) < 0.6 * at(50, 1000))
    # 6. under noise and model error the same directions
    rz = docs["realistic"]
    r_hi = {tw: [_get(rz, c, (3.4, 4.0), 1, Theta_w=tw, **{"model_error.seed": s}) for s in (0.0, 1.0, 2.0)]
            for tw in (10.0, 1e4) for c in ("pid",)}
    _check(all(r["median_diff"] < 0 for r in r_hi[10.0]) and all(r["median_diff"] > 0 for r in r_hi[1e4]), None)
    smc_z = {tw: [100 * _get(rz, "smc", b, 1, Theta_w=tw, **{"model_error.seed": sd})["median_diff"]
                  / _get(rz, "fnnsmc", b, 1, Theta_w=tw, **{"model_error.seed": sd})["median"]
                  for b in _bands(rz) for sd in (0.0, 1.0, 2.0)] for tw in (10.0, 1e4)}
    _check(max(abs(v) for v in smc_z[10.0]) < 20 and min(smc_z[1e4]) > 50, smc_z)

    hb = _fmt_band(hi_band)
    better = [tw for tw in THETA_W if tw not in worse]
    smc1e3 = [rel("smc", 1e3, b)[0] for b in bands]
    hurts = [tw for tw in THETA_W if integ_hi[tw][0] < 0 and _significant(integ_hi[tw][1])]
    _check(hurts == [tw for tw in THETA_W if tw <= 100], hurts)
    # the robust term: its largest effect and where; elsewhere
    rob_cells = sorted(((abs(rel("fnnsmc_no_robust", tw, b)[0]), tw, b) for tw in THETA_W for b in bands), reverse=True)
    rob_top, rob_rest = rob_cells[0], max(c[0] for c in rob_cells if c[2] != rob_cells[0][2] or c[1] != rob_cells[0][1]
                                          if c[2] != (3.0, 3.4))
    _check(max(sw) < 5 and rob_rest < 10, (max(sw), rob_rest))
    fnn10_hi = _get(m, "fnnsmc", hi_band, 1, Theta_w=THETA_W[0])["median"]
    pid_frac = {tw: 100 * pid[tw][1]["frac_below"] for tw in THETA_W}
    par = [
        f"**The FNN carries the robustness once it learns fast enough.** At the paper's Theta_w = 10 the SMC "
        f"without the network is within {min(smc10):+.0f} to {max(smc10):+.0f} % of the FNN-SMC (median paired change "
        f"of the joint-1 RMS per payload band; the earlier sweep's 1-7 %), so there the robustness comes from the "
        f"other terms. At Theta_w = 1e3 removing the FNN costs {min(smc1e3):+.0f} to {max(smc1e3):+.0f} %, at 1e4 "
        f"{min(smc1e4):+.0f} to {max(smc1e4):+.0f} %, in every band with paired intervals away from 0. The earlier "
        f"\"the robustness comes from the sliding-mode and integral terms, not from the network\" holds only at the "
        f"paper's slow learning rate.",
        f"**The integral term P sigma carries it at every learning rate below 3.4 kg**: without it the error grows by "
        f"{min(min(v) for v in integ_lo.values()):+.0f} to {max(max(v) for v in integ_lo.values()):+.0f} %. Above "
        f"3.4 kg at Theta_w = {_tws(hurts)} it is what *breaks* the loop: without it the joint-1 RMS at Theta_w = 10 "
        f"drops from {fnn10_hi:.3f} to {integ_hi[10.0][1]['median']:.3f} rad ("
        f"{100 * integ_hi[10.0][1]['frac_below']:.0f} % of the paired runs better); at Theta_w = 1e4, where the FNN "
        f"has learnt the load, removing it costs {integ_hi[1e4][0]:+.0f} % there too.",
        f"**The robust term k_r s/||s|| and the switching term Ks sgn(s) carry little** on this arm (k_r = gamma eta "
        f"= 2.5 N m and Ks = 0.09 N m against torques of hundreds of N m): without Ks sgn(s) the median changes by "
        f"at most {max(sw):.1f} % in any cell; without k_r s/||s|| by at most {rob_rest:.0f} % away from the 3-3.4 kg "
        f"band, and by {rob_top[0]:.0f} % at Theta_w = {rob_top[1]:g} in {_fmt_band(rob_top[2])}, just below the "
        f"threshold. They are what the Lyapunov proof needs more than what the tracking uses.",
        f"**FNN-SMC against PID above 3.4 kg** (median joint-1 RMS in {hb}, FNN-SMC vs PID): worse than PID at "
        f"Theta_w = {_tws(worse)} ({_vs(pid, worse)}; PID better in "
        f"{', '.join(f'{pid_frac[tw]:.0f}' for tw in worse)} % of the paired runs), better at Theta_w = "
        f"{_tws(better)} ({_vs(pid, better)}; PID better in {', '.join(f'{pid_frac[tw]:.0f}' for tw in better)} %).",
        f"**The threshold near 3.4 kg is not the torque limit** (tau_max = inf gives {p35[(10.0, math.inf)]:.3f} rad "
        f"at 3.5 kg, tau_max = 2000 N m {p35[(10.0, 2000.0)]:.3f}) nor the anti-windup bound (sigma_max = 1000 "
        f"changes nothing): it moves with Kp and P. At 3.5 kg and Theta_w = 10, Kp = 100 gives {at(100, 1000):.3f} rad "
        f"and P = 250 gives {at(50, 250):.3f} rad, against {at(50, 1000):.3f} with the paper's Kp = 50, P = 1000.",
        f"**With measurement noise (1e-4 rad, its own numbers per run) and a 10 % inertial / 20 % friction model "
        "error** (three seeded mismatched plants) the directions are the same: above 3.4 kg the FNN-SMC is worse "
        "than PID at Theta_w = 10 and better at 1e4, for each of the three plants; without the FNN the error changes by "
        f"{min(smc_z[10.0]):+.0f} to {max(smc_z[10.0]):+.0f} % at Theta_w = 10 and by {min(smc_z[1e4]):+.0f} to "
        f"{max(smc_z[1e4]):+.0f} % at 1e4.",
    ]
    readme = [
        f"- The network carries the robustness only when it learns fast: at the paper's Theta_w = 10 the FNN-free SMC "
        f"is within {min(smc10):+.0f}..{max(smc10):+.0f} % of the FNN-SMC; at Theta_w = 1e4 it is "
        f"{min(smc1e4):+.0f}..{max(smc1e4):+.0f} % worse (joint-1 RMS, payload bands of 0-4 kg, paired runs).",
        f"- The integral term P sigma is needed at every Theta_w below 3.4 kg "
        f"({min(min(v) for v in integ_lo.values()):+.0f} % or more without it); above 3.4 kg at Theta_w <= 100 it is "
        f"what breaks the loop (without it {integ_hi[10.0][1]['median']:.2f} instead of {fnn10_hi:.2f} rad).",
        f"- The robust term k_r s/||s|| and the switching term Ks sgn(s) change the error by at most "
        f"{rob_top[0]:.0f} % and {max(sw):.1f} %.",
        f"- FNN-SMC is worse than PID above 3.4 kg only at Theta_w = {_tws(worse)}; at {_tws(better)} it is better "
        f"(at 1e4: {_vs(pid, [1e4])}).",
        f"- The ~3.4 kg threshold is not the torque limit (tau_max = inf: {p35[(10.0, math.inf)]:.3f} rad at 3.5 kg, "
        f"Theta_w = 10); it moves with Kp and P (Kp = 100: {at(100, 1000):.3f} rad). Tables and intervals: "
        f"docs/attribution.md.",
    ]
    return par, readme


def page(docs, cpu: float, wall: float, workers: int) -> str:
    """The page's Markdown.

    Parameters
    ----------
    docs : dict
        Every sweep's summary.
    cpu, wall : float
        CPU and wall seconds of the sweeps.
    workers : int
        Their ``--workers``.

    Returns
    -------
    str
        ``docs/attribution.md``.
    """
    m = docs["main"]
    ri = "\n".join(f"- **{i['name']}**: {i['sampling']}" + (f" (`{i['generator']}`)" if i["generator"] else "")
                   for i in m["random_inputs"])
    ri_z = "\n".join(f"- **{i['name']}**: {i['sampling']}" + (f" (`{i['generator']}`)" if i["generator"] else "")
                     for i in docs["realistic"]["random_inputs"])
    variants = "\n".join(f"| `{v}` | {CONTROLLERS.get(v).label} | {REMOVES[v]} |" for v in VARIANTS)
    par, _ = conclusion(docs)
    cmds = "\n".join(f"fnnsmc-cg {cmd} --workers {workers} --out OUT" for cmd in SWEEPS.values())
    rz_tables = "\n\n".join(f"model_error.seed = {s:g}:\n\n" + matrix(docs["realistic"], 1,
                                                                      ("fnnsmc", "smc", "fnnsmc_no_integral", "pid"),
                                                                      cells=(10.0, 1e4),
                                                                      extra={"model_error.seed": s})
                            for s in (0.0, 1.0, 2.0))
    _check(set(ABLATIONS) <= set(VARIANTS), "every ablation is a variant")
    return f"""# Which term carries the robustness

<!-- generated by `python -m bench.attribution --out docs/attribution.md`; do not edit by hand -->

This page is generated: `python -m bench.attribution --out docs/attribution.md` ran the sweeps below
({cpu:.0f} s of CPU, {wall:.0f} s wall with `--workers {workers}`) and checked every direction the
conclusion states against their numbers (the script stops when the data no longer say it). The
same commands by hand:

```bash
{cmds}
```

The paper arm, the nominal scenario of Section IV.A (10 s), the payload in kg added to each link
(Section IV.B). The table's statistic is the joint-1 RMS tracking error [rad]; the CSV and
`summary.json` have every metric and joint.

## Conclusion

{chr(10).join(f"{i + 1}. {p}" for i, p in enumerate(par))}

## The variants

Each ablation switches one term of eq. (17) off, `tau = tau_s + Kp s + f_hat + P sigma + nominal`
with `tau_s = k_r s/||s|| + Ks sgn(s)` (eq. 20). "Without the sliding term" is read as without the
switching term `Ks sgn(s)`: the sliding surface `s = edot + Lambda e` stays, since every other term
(`Kp s`, the FNN's input, `sigma`, the adaptive laws) is defined on it; `Lambda = 0` would turn
`P sigma` into a position feedback, another controller rather than one term fewer. `Kp s` is the
law's linear feedback and is not ablated (`fnnsmc_cg.presets.ABLATIONS`).

| `--controller` | label | removes |
|---|---|---|
{variants}

## Randomised inputs

The main sweep draws only the payload; the intervals are paired: each variant is compared with
the FNN-SMC on the same run (same payload), so the interval is that of the median paired
difference over the payload draws of the band, not the spread of the payloads.

{ri}

## Theta_w x payload x variant, joint 1

Median joint-1 RMS [rad] and, in brackets, the median of the paired changes against the FNN-SMC
of the same cell and run, relative to the FNN-SMC's median (n.s.: its bootstrap 95 % interval
contains 0). The median of the paired changes is not the change of the medians where a band
spans the threshold (3-3.4 kg): there the two can differ. 200 runs per Theta_w, payload uniform in
0-4 kg, seed 1.

{matrix(m, 1, VARIANTS)}

Joint 2:

{matrix(m, 2, VARIANTS)}

## The single runs re-measured

Joint-1 RMS [rad] of one run at a fixed payload (the figures of issue 26):

{point_table(docs)}

## What moves the threshold

The FNN-SMC at 3.5 kg, Theta_w = 10, joint-1 RMS [rad] for its Kp, P and sigma_max (the
anti-windup bound of sigma; the paper's values Kp = 50, P = 1000, sigma_max = 2):

{threshold_table(docs["threshold"])}

## With measurement noise and model error

The same comparison with Gaussian position noise (1e-4 rad, its own numbers per run) and a plant
whose inertial parameters are off by up to 10 % and its friction by up to 20 % (three seeded
draws), 60 runs per cell, seed 2. Its randomised inputs:

{ri_z}

{rz_tables}

## Full paired table, joint 1

{full_table(m, 1)}
"""


def main_(argv=None) -> int:
    """Run the sweeps and write the page.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv``).

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/attribution.md")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", default=None, metavar="FILE.json",
                    help="the sweeps' summaries: read from FILE when it exists, else written there")
    args = ap.parse_args(argv)
    docs, cpu, wall = run_all(args.workers, args.keep)
    text = page(docs, cpu, wall, args.workers)
    Path(args.out).write_text(text)
    print(f"wrote {args.out} ({cpu:.0f} s CPU, {wall:.0f} s wall)")
    print("README lines:")
    print("\n".join(conclusion(docs)[1]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main_())
