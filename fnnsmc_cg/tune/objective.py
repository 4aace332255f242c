"""The objective of ``fnnsmc-cg tune`` and the constraints read from the simulations.

A population of candidates is simulated on the compiled closed loop in one call per scenario
(:class:`fnnsmc_cg.sim.batch.BatchRollout` with one parameter column per run: ``B`` candidates x
``K`` payloads of the grid are ``B K`` runs of one compiled loop), and for each candidate:

``error``
    ``--objective rms``: the RMS tracking error over all joints and samples [rad]; ``rms_max``: the
    largest per-joint RMS error ``max_j sqrt(mean_k e_j,k^2)`` [rad] (a per-joint target such as
    "every joint's RMS at most a third of the preset's": with ``rms`` the search may trade one
    joint's error for another's); ``ise``: the integral of the squared error
    ``sum_k ||e_k||^2 Ts`` [rad^2 s]; the mean over the cases (scenario x payload).
``chatter``
    ``mean_{j,k} |tau_j,k - tau_j,k-1| / tau_max_j`` (the chattering index of
    :mod:`fnnsmc_cg.sim.metrics` relative to each joint's limit, [-] per sample), mean over the cases;
    ``chatter_joint`` the same per joint (``mean_k``): the report's per-joint ``chattering_index``
    divided by ``tau_max_j``.  With equal limits, ``chatter`` is the report's index averaged over the
    joints, so a bound on it alone lets one joint chatter more while another chatters less
    (``--chatter-per-joint`` bounds every joint).
``objective``
    ``error + chatter_weight * chatter`` (:data:`~fnnsmc_cg.tune.problem.CHATTER_WEIGHT` rad).
``peak``
    ``max_{case, j, k} |tau_j,k| / tau_max_j`` (reported; the controller clamps at ``tau_max``, so
    the peak never exceeds 1 on its output).
``saturated``
    The largest fraction (over the cases) of samples at which a joint's torque is at its clamp
    (``|tau_j| >= TAU_FRACTION tau_max_j``): the constraint is ``saturated <= SATURATION_FRACTION``
    (1 %: the clamp may catch the first transient, never the motion); a run that diverged
    (non-finite, or an error beyond :data:`fnnsmc_cg.sim.simulate.DIVERGED_ERROR`) has ``inf``.
``limits``
    The largest :func:`limit_ratio` over the cases: how far the runs go toward the plant's position and
    speed limits (the robot description's, or a scenario's ``[limits]``; ``fnnsmc-cg simulate`` exits 5
    past them).  The constraint is ``limits <= 1``: a tuned Z1 CT whose first transient drove joint 4 to
    3.45 rad/s against its 3.14 rad/s limit passed every other constraint.
``hold``
    The largest :func:`hold_ratio` over the cases: the run's RMS tracking error over that of holding
    the start pose (``q = q(0)`` throughout).  The constraint ``tracking`` is ``hold <= 1``: a
    candidate whose loop tracks worse than standing still is no solution, whatever its linear
    margins say (on the paper arm, from the preset under the issue's margins with a wide ``--span``,
    the search's first feasible point had 3.5 rad RMS error against the reference's 0.35 rad).

The closed loops are built once per process (:func:`rollouts`; a forked worker inherits them,
a dask worker builds and compiles them into its own cache on first use).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fnnsmc_cg.tune.problem import TAU_FRACTION, TuneSpec, build_controller, scenario_for

__all__ = ["Evaluation", "rollouts", "joint_limits", "limit_ratio", "hold_ratio", "evaluate_block", "merge"]

#: Closed loops built in this process: spec -> [(BatchRollout, payload grid)].
_ROLLOUTS: dict = {}
#: Their joint limits: spec -> [(q_min, q_max, qdot_max) per scenario] (:func:`joint_limits`).
_LIMITS: dict = {}


def rollouts(spec: TuneSpec) -> list:
    """The closed loops of ``spec``, one per scenario, with their payload grids (built once per process).

    Parameters
    ----------
    spec : TuneSpec
        The settings (hashable: the key of the cache).

    Returns
    -------
    list of (BatchRollout, numpy.ndarray)
        Per scenario: the compiled loop and the ``theta`` rows of its payload grid.
    """
    if spec not in _ROLLOUTS:
        from fnnsmc_cg.sim.batch import BatchRollout
        from fnnsmc_cg.sim.effects import joint_limits as scenario_limits
        ctrl = build_controller(spec)
        out, lims = [], []
        for name in spec.scenarios:
            sc = scenario_for(spec, name)
            ro = BatchRollout(ctrl, sc, n_sub=spec.n_sub)
            th = np.array([[m, *ro.theta0[1:]] for m in spec.payloads(float(ro.theta0[0]))])
            out.append((ro, th))
            lims.append(tuple(np.array(v, float) for v in scenario_limits(sc, sc.plant())[1:]))
        _ROLLOUTS[spec] = out
        _LIMITS[spec] = lims
    return _ROLLOUTS[spec]


def joint_limits(spec: TuneSpec) -> list:
    """The position and speed limits of each scenario's plant (:func:`fnnsmc_cg.sim.effects.joint_limits`:
    the robot description's, overridden by a scenario's ``[limits]``), as :func:`rollouts` built them.

    Parameters
    ----------
    spec : TuneSpec
        The settings.

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray, numpy.ndarray)
        Per scenario ``(q_min, q_max, qdot_max)``, each (n,) [rad, rad/s]; +-inf where unknown.
    """
    rollouts(spec)
    return _LIMITS[spec]


def limit_ratio(q, qdot, q_min, q_max, qdot_max) -> float:
    """How far a run goes toward its joint limits: ``<= 1`` within them.

    ``max(|qdot_j| / qdot_max_j, 1 + (q_j - q_max_j) / span_j, 1 + (q_min_j - q_j) / span_j)`` over the
    samples and joints, ``span_j = q_max_j - q_min_j`` (a position past its limit by 1 % of the range
    gives 1.01); an unknown (infinite) limit does not count.

    Parameters
    ----------
    q, qdot : numpy.ndarray, shape (N, n)
        Positions [rad] and speeds [rad/s] of one run.
    q_min, q_max, qdot_max : numpy.ndarray, shape (n,)
        The limits [rad, rad/s].

    Returns
    -------
    float
        The ratio [-] (0 with no finite limit; inf for a non-finite run).
    """
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qdot))):
        return math.inf
    r = 0.0
    vm = np.isfinite(qdot_max) & (qdot_max > 0)
    if np.any(vm):
        r = max(r, float(np.max(np.abs(qdot[:, vm]) / qdot_max[vm])))
    pm = np.isfinite(q_min) & np.isfinite(q_max) & (q_max > q_min)
    if np.any(pm):
        span = q_max[pm] - q_min[pm]
        r = max(r, float(np.max(1.0 + (q[:, pm] - q_max[pm]) / span)), float(np.max(1.0 + (q_min[pm] - q[:, pm]) / span)))
    return r


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The simulated figures of ``B`` candidates.

    Attributes
    ----------
    error : numpy.ndarray, shape (B,)
        RMS, worst joint's RMS [rad] or ISE [rad^2 s] (mean over the cases).
    chatter : numpy.ndarray, shape (B,)
        Relative chattering per sample [-] (mean over the cases).
    peak : numpy.ndarray, shape (B,)
        Largest ``|tau| / tau_max`` over the cases (inf: diverged).
    saturated : numpy.ndarray, shape (B,)
        Largest fraction of samples at the torque clamp over the cases (inf: diverged).
    rms_joint : numpy.ndarray, shape (B, n)
        Worst RMS error per joint over the cases [rad].
    runs : int
        Simulated runs.
    chatter_joint : numpy.ndarray, shape (B, n), or None
        Relative chattering per sample of each joint [-] (mean over the cases); ``chatter`` is its
        mean over the joints.
    limits : numpy.ndarray, shape (B,), or None
        Largest :func:`limit_ratio` over the cases [-] (``<= 1``: every run within its joints'
        position and speed limits; inf: diverged).
    hold : numpy.ndarray, shape (B,), or None
        Largest :func:`hold_ratio` over the cases [-] (``<= 1``: every run tracks at least as well as
        holding the start pose would; inf: diverged).
    """

    error: np.ndarray
    chatter: np.ndarray
    peak: np.ndarray
    rms_joint: np.ndarray
    runs: int
    saturated: np.ndarray | None = None
    chatter_joint: np.ndarray | None = None
    limits: np.ndarray | None = None
    hold: np.ndarray | None = None

    def objective(self, weight: float) -> np.ndarray:
        """``error + weight * chatter`` (inf for a diverged candidate).

        Parameters
        ----------
        weight : float
            [rad] (or [rad^2 s] with ISE).

        Returns
        -------
        numpy.ndarray, shape (B,)
            The objective per candidate.
        """
        with np.errstate(invalid="ignore"):
            f = self.error + weight * self.chatter
        return np.where(np.isfinite(f) & np.isfinite(self.peak), f, np.inf)


def hold_ratio(q_des, q) -> float:
    """RMS tracking error of a run over that of holding its start pose: ``rms(q_des - q) / rms(q_des - q(0))``.

    Both RMS over every joint and sample.  ``> 1``: the loop tracks worse than a controller that kept
    the arm at ``q(0)``.

    Parameters
    ----------
    q_des, q : array_like, shape (N, n)
        The reference and the run's joint positions [rad].

    Returns
    -------
    float
        The ratio; 0 when the reference never leaves the start pose (nothing to track).
    """
    q_des, q = np.asarray(q_des, float), np.asarray(q, float)
    hold = float(np.sqrt(np.mean((q_des - q[:1]) ** 2)))
    if hold == 0.0:
        return 0.0
    return float(np.sqrt(np.mean((q_des - q) ** 2))) / hold


def evaluate_block(spec: TuneSpec, P) -> Evaluation:
    """Simulate the candidates ``P`` (rows of run-time parameters) in every case of ``spec``.

    Parameters
    ----------
    spec : TuneSpec
        The settings (the closed loops of :func:`rollouts`).
    P : array_like, shape (B, n_params)
        One candidate's run-time parameters per row.

    Returns
    -------
    Evaluation
        The figures of the ``B`` candidates.
    """
    from fnnsmc_cg.sim.simulate import DIVERGED_ERROR
    P = np.atleast_2d(np.asarray(P, float))
    B = P.shape[0]
    loops = rollouts(spec)
    ctrl = loops[0][0].ctrl
    n = ctrl.n
    tau_idx = [ctrl.param_index(f"tau_max[{j}]") for j in range(n)] if f"tau_max[0]" in ctrl.param_names else None
    err = np.zeros(B)
    chat = np.zeros(B)
    peak = np.zeros(B)
    sat = np.zeros(B)
    rms_j = np.zeros((B, n))
    chat_j = np.zeros((B, n))
    lim = np.zeros(B)
    hold = np.zeros(B)
    cases = runs = 0
    for (ro, th), (q_lo, q_hi, v_hi) in zip(loops, joint_limits(spec)):
        K = th.shape[0]
        res = ro.run(theta=np.tile(th, (B, 1)), params=np.repeat(P, K, axis=0))
        Ts = res.Ts
        for b in range(B):
            tmax = P[b, tau_idx] if tau_idx is not None else np.full(n, np.inf)
            tscale = np.where(np.isfinite(tmax), tmax, 1.0)
            for k in range(K):
                r = b * K + k
                e = res.q_des - res.q[r]
                u = res.tau[r]
                with np.errstate(all="ignore"):
                    bad = not (np.all(np.isfinite(e)) and np.all(np.isfinite(u))) or np.max(np.abs(e)) > DIVERGED_ERROR
                if bad:
                    err[b] = chat[b] = peak[b] = sat[b] = lim[b] = hold[b] = math.inf
                    rms_j[b] = chat_j[b] = math.inf
                    continue
                lim[b] = max(lim[b], limit_ratio(res.q[r], res.qdot[r], q_lo, q_hi, v_hi))
                hold[b] = max(hold[b], hold_ratio(res.q_des, res.q[r]))
                e2 = e ** 2
                if spec.objective == "rms":
                    err[b] += math.sqrt(float(e2.mean()))
                elif spec.objective == "rms_max":
                    err[b] += math.sqrt(float(np.max(e2.mean(axis=0))))
                else:
                    err[b] += float(e2.sum() * Ts)
                cj = (np.abs(np.diff(u, axis=0)) / tscale).mean(axis=0)
                chat[b] += float(cj.mean())
                chat_j[b] += cj
                pk = np.max(np.abs(u), axis=0) / np.where(np.isfinite(tmax), tmax, np.inf)
                peak[b] = max(peak[b], float(np.max(pk)))
                at = np.any(np.abs(u) >= TAU_FRACTION * np.where(np.isfinite(tmax), tmax, np.inf), axis=1)
                sat[b] = max(sat[b], float(np.mean(at)))
                rms_j[b] = np.maximum(rms_j[b], np.sqrt(e2.mean(axis=0)))
            runs += K
        cases += K
    runs = B * cases
    return Evaluation(error=err / cases, chatter=chat / cases, peak=peak, rms_joint=rms_j, runs=runs, saturated=sat,
                      chatter_joint=chat_j / cases, limits=lim, hold=hold)


def merge(parts) -> Evaluation:
    """Evaluations of consecutive blocks of candidates as one.

    Parameters
    ----------
    parts : sequence of Evaluation
        In candidate order.

    Returns
    -------
    Evaluation
        The rows of every part, in order.
    """
    parts = list(parts)
    return Evaluation(error=np.concatenate([p.error for p in parts]), chatter=np.concatenate([p.chatter for p in parts]),
                      peak=np.concatenate([p.peak for p in parts]),
                      rms_joint=np.concatenate([p.rms_joint for p in parts]), runs=sum(p.runs for p in parts),
                      saturated=np.concatenate([p.saturated for p in parts]),
                      chatter_joint=np.concatenate([p.chatter_joint for p in parts]),
                      limits=np.concatenate([p.limits for p in parts]),
                      hold=np.concatenate([p.hold for p in parts]))
