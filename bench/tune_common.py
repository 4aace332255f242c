"""Shared measurement and selection rule of the ``bench.tune_*`` scripts.

Every open parameter of a comparison controller is chosen by the same rule, from a few
candidates, the others held at the preset values:

    minimise the nominal RMS tracking error (mean over the joints, whole 10 s run)
    subject to, in every scenario (nominal, payload, disturbance):
      (a) no chattering: mean |tau_{k+1} - tau_k| <= DTAU_MAX per joint, and
      (b) peak |tau_i| <= the PID preset's peak on the nominal scenario (the paper's own
          baseline needs that much torque, so the paper's actuators deliver it);
    candidates within TIE (1 %) of the best score are ties, resolved in favour of the current
    preset value (so a flat parameter keeps its spec/preset value).

Runs use ``fnnsmc_cg.sim.simulate.simulate`` with the compiled C backend (Ts = 1 ms, 10 s, RK4 n_sub = 1).
"""
from __future__ import annotations

import time
from functools import lru_cache

import numpy as np

from fnnsmc_cg import presets
from fnnsmc_cg.sim.simulate import simulate

__all__ = ["SCENARIOS", "DTAU_MAX", "TIE", "metrics", "pid_peak", "fmt", "sweep"]

SCENARIOS = ("nominal", "payload", "disturbance")
#: (a): 0.5 N m per 1 ms sample; the smooth controllers here stay below 0.5 and the chattering
#: ones measured are at 1 to 260 N m per sample.
DTAU_MAX = 0.5
#: Relative score difference below which two candidates tie.
TIE = 0.01


def metrics(res, ctrl) -> dict:
    """rms_e, rms_ss (t >= 5 s), max_tau, dtau per joint; W_max, rho_end, ddelta when present."""
    e = res.e
    ss = res.t >= 5.0
    out = {
        "rms_e": np.sqrt(np.mean(e ** 2, axis=0)),
        "rms_ss": np.sqrt(np.mean(e[ss] ** 2, axis=0)),
        "max_tau": np.max(np.abs(res.tau), axis=0),
        "dtau": np.mean(np.abs(np.diff(res.tau, axis=0)), axis=0),
    }
    if not np.all(np.isfinite(res.q)):
        out["finite"] = False
    if "W_norm" in res.log_names:
        out["W_max"] = float(np.max(res.signal("W_norm")))
    if any(n.startswith("rho[") for n in ctrl.state_names):
        sl = ctrl.state_slice("rho[")
        out["rho_end"] = float(np.min(res.state_final[sl]))
        sl = ctrl.state_slice("delta[")
        out["ddelta"] = float(np.max(np.abs(res.state_final[sl] - ctrl.x0[sl])))
    return out


@lru_cache(maxsize=1)
def pid_peak() -> tuple:
    """Peak |tau_i| of the PID preset on the nominal scenario [N m] (rule (b))."""
    res = simulate(presets.get_controller("pid"), "nominal", backend="c")
    return tuple(np.max(np.abs(res.tau), axis=0))


def fmt(v) -> str:
    if isinstance(v, np.ndarray):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def sweep(title: str, candidates, scenarios=SCENARIOS, current: str | None = None) -> str | None:
    """Run every (label, build) candidate in every scenario, print a table, return the chosen label.

    ``current`` is the label of the preset value: it is kept when its score ties with the best.
    """
    print(f"--- {title}")
    peak = np.asarray(pid_peak())
    scores = {}
    for label, build in candidates:
        ok, score = True, np.inf
        for sc in scenarios:
            ctrl = build()
            t0 = time.perf_counter()
            res = simulate(ctrl, sc, backend="c")
            m = metrics(res, ctrl)
            ok_sc = (m.get("finite", True) and np.all(m["dtau"] <= DTAU_MAX) and np.all(m["max_tau"] <= peak))
            ok = ok and bool(ok_sc)
            if sc == "nominal":
                score = float(np.mean(m["rms_e"]))
            cols = "  ".join(f"{k}={fmt(v)}" for k, v in m.items())
            print(f"  {label:<32s} {sc:<12s} {'ok ' if ok_sc else 'OUT'} {cols}  ({time.perf_counter() - t0:.1f} s)",
                  flush=True)
        if ok:
            scores[label] = score
    if not scores:
        print("  => chosen: none (no candidate satisfies the constraints)", flush=True)
        return None
    best = min(scores, key=scores.get)
    if current in scores and scores[current] <= (1 + TIE) * scores[best]:
        best = current
    print(f"  => chosen: {best} (nominal mean RMS {scores[best]:.5g} rad; rule: min nominal RMS subject to "
          f"dtau <= {DTAU_MAX} and max|tau| <= PID peak {fmt(peak)} in every scenario, ties within "
          f"{100 * TIE:g} % keep the preset {current})", flush=True)
    return best
