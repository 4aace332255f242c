"""``tune()``: search, re-evaluate on the real step, verify, and the record written into the file.

The loop (:func:`tune`):

1. The start: the controller of the default rule (:func:`~fnnsmc_cg.tune.problem.build_controller`)
   or a given parameter vector; the decision variables around it
   (:func:`~fnnsmc_cg.tune.variables.make_variables`); the compiled closed loops of every scenario
   (built or found in the compile cache once); the start evaluated.
2. ``starts`` searches, each from its own point (start 0: the start itself, z = 0; start k: a
   uniform draw in half the box from ``numpy.random.default_rng([seed, k])``), each with its share
   of the remaining ``budget``: CMA-ES (:func:`~fnnsmc_cg.tune.solvers.cmaes`) and/or Ipopt on the
   smooth surrogate (:func:`~fnnsmc_cg.tune.solvers.ipopt_surrogate`), whose proposal is evaluated
   on the real step with every constraint (and, when it is not better, the points 1/2 and 1/4 of
   the way from the incumbent towards it).
3. Every candidate ever evaluated is ranked by feasibility first (:func:`~fnnsmc_cg.tune.solvers.rank_key`);
   the best feasible one is the result.  Ctrl-C stops the search: the best feasible point found so
   far is the result (``interrupted`` set).
4. The result's verification (:func:`verify`): the closed-loop checks
   (:func:`fnnsmc_cg.loop_checks.loop_checks`, full mode), the margins against the tune's own
   bounds (:func:`fnnsmc_cg.loop_checks.robustness_check` with ``disk_min`` and ``ms_max``), for
   the FNN-SMC the Lyapunov chain (:func:`fnnsmc_cg.checks.run_chain`), and the simulation of every
   scenario over its full duration.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from symbolic.errors import ConfigError, check_choice, check_int

from fnnsmc_cg.linearize.models import reference_period
from fnnsmc_cg.loop_checks import FULL_POINTS
from fnnsmc_cg.tune import constraints as cons
from fnnsmc_cg.tune.objective import evaluate_block, merge, rollouts
from fnnsmc_cg.tune.problem import SATURATION_FRACTION, TuneSpec, build_controller, scenario_for
from fnnsmc_cg.tune.solvers import cmaes, ipopt_surrogate, rank_key, restore
from fnnsmc_cg.tune.variables import SPAN, make_variables

__all__ = ["METHODS", "EXECUTORS", "Candidate", "StartReport", "TuneResult", "Evaluator", "tune", "verify", "chain_ks_start",
           "verify_estimate", "disturbance_bound"]

#: ``--method``: the derivative-free search, the gradient method on the surrogate, or both (ES then Ipopt).
METHODS = ("es", "ipopt", "both")
#: ``--executor``: this process (or forked local processes with ``workers > 1``), or a dask client.
EXECUTORS = ("local", "dask")
#: Largest share of each start's search time for the feasibility restoration of an infeasible start.
RESTORE_SHARE = 0.6
#: With ``--relax-margins``: share of an infeasible start's search time for the phase under its own
#: margins (disk margin and Ms relaxed to the start's, with :data:`RELAX_SLACK`), before the search under
#: the real bounds continues from that phase's best.  On the paper arm, whose preset has disk margin
#: 0.527 and Ms 2.64, the search that restores feasibility first ended infeasible next to the Ms bound
#: (seed 3); with the relaxed phase seed 3 ended feasible, seed 1 did not (docs/tutorials/tuning.md).
RELAX_SHARE = 0.5
#: The relaxed bounds: the start's disk margin x (1 - RELAX_SLACK), its Ms x (1 + RELAX_SLACK).
RELAX_SLACK = 0.02
#: Share of each start's time for Ipopt with ``--method both``.
IPOPT_SHARE = 0.25
#: Ipopt runs only with this much of its start's time left [s] ...
IPOPT_MIN_S = 3.0
#: ... and its wall-time limit is this share of what is left (building the NLP and evaluating its proposals on the real step take the rest).
IPOPT_WALL_SHARE = 0.6
#: Controller kinds with a relay ``sgn(s)``, whose gradient surrogate is the controller built with
#: ``sgn="tanh"``; the others (CT, PID, AF) have none to smooth, and their surrogate is the controller
#: itself without its torque clamp (before, CT and PID had no surrogate and the 25 % of the search
#: kept for Ipopt went unused).
RELAY_KINDS = ("fnnsmc", "smc")
#: Points between the incumbent (0) and Ipopt's proposal (1) evaluated on the real step.
BACKTRACK = (1.0, 0.75, 0.5, 0.35, 0.25, 0.125)
#: Samples of the surrogate's horizon (Ipopt; half of it above 3 joints).
SURROGATE_HORIZON = 300
#: Smallest share of ``--budget`` for the search, whatever the build and the checks' estimate take.
MIN_SEARCH_SHARE = 0.2
#: :func:`verify_estimate`: the full closed-loop checks cost about this many 40-point linearisations
#: (measured on the Panda's FNN-SMC: 4.96 s against 0.30 s) ...
VERIFY_LINEAR_PASSES = 17.0
#: ... the Lyapunov chain of an FNN-SMC about this long per joint [s] (Panda: 7.35 s for 7 joints) ...
VERIFY_CHAIN_S = 1.0
#: ... and building the full-duration rollouts this share of the tune's own build; the sum times
#: VERIFY_MARGIN plus VERIFY_FIXED_S (writing the file) is kept (Panda: 18.1 s of checks against 15.2 s
#: estimated without them).
VERIFY_BUILD_SHARE = 0.5
VERIFY_MARGIN = 1.15
VERIFY_FIXED_S = 1.0
#: Candidates kept and ranked again when the active set of operating points grows.
ARCHIVE = 8
#: Active set: every ACTIVE_EVERY generations the incumbent is checked at the verification's points ...
ACTIVE_EVERY = 2
#: ... and at most this many of the worst join the search's points.
ACTIVE_ADD = 2


@dataclass(frozen=True, eq=False)
class Candidate:
    """One evaluated point: ``z``, its parameters, objective, figures and constraints.

    Attributes
    ----------
    z : numpy.ndarray
    params : numpy.ndarray
    objective, error, chatter, peak : float
    rms_joint : numpy.ndarray
        Worst RMS error per joint over the cases [rad].
    chatter_joint : numpy.ndarray or None
        Relative chattering per joint (:class:`~fnnsmc_cg.tune.objective.Evaluation`).
    g : dict of str to float
        Every constraint (``<= 0`` holds).
    linear : dict
        The raw linear figures (``rho``, ``rho_Ts``, ``disk``, ``Ms``).
    simulated : bool
        False for a candidate that fails a constraint of the linear loop or the Lyapunov conditions:
        it is not simulated (its objective would never be used), its figures are NaN.
    points : dict or None
        The per-point linear figures (:func:`~fnnsmc_cg.tune.constraints.point_figures`) at the
        operating points it was evaluated at (the active set's, :meth:`Evaluator.refine`).
    """

    z: np.ndarray
    params: np.ndarray
    objective: float
    error: float
    chatter: float
    peak: float
    rms_joint: np.ndarray
    g: dict
    linear: dict
    simulated: bool = True
    points: dict | None = None
    chatter_joint: np.ndarray | None = None

    @property
    def violation(self) -> float:
        """Total violation (:func:`~fnnsmc_cg.tune.constraints.violation`)."""
        return cons.violation(self.g)

    @property
    def feasible(self) -> bool:
        """Every constraint holds."""
        return self.violation <= 0

    @property
    def worst(self) -> tuple:
        """``(name, g)`` of the largest constraint value."""
        k = max(self.g, key=lambda nm: self.g[nm])
        return k, float(self.g[k])

    def key(self) -> tuple:
        """The rank (:func:`~fnnsmc_cg.tune.solvers.rank_key`)."""
        return rank_key(self.objective, self.violation)


@dataclass
class StartReport:
    """What one start reached.

    Attributes
    ----------
    index : int
    method : str
    z0 : numpy.ndarray
    best : Candidate or None
    iterations, evaluations : int
    seconds : float
    note : str
        Ipopt's status, or why a method did not run.
    """

    index: int
    method: str
    z0: np.ndarray
    best: Candidate | None = None
    iterations: int = 0
    evaluations: int = 0
    seconds: float = 0.0
    note: str = ""

    def to_dict(self) -> dict:
        """A row of the ``[tune]`` table's ``starts``.

        Returns
        -------
        dict
            ``start``, ``method``, ``iterations``, ``evaluations``, ``seconds`` and the best candidate's figures.
        """
        b = self.best
        d = {"start": self.index, "method": self.method, "iterations": self.iterations,
             "evaluations": self.evaluations, "seconds": round(self.seconds, 3)}
        if b is not None:
            w = b.worst
            d |= {"objective": b.objective, "error": b.error, "feasible": b.feasible, "worst_constraint": w[0],
                  "worst_value": w[1]}
        if self.note:
            d["note"] = self.note
        return d


@dataclass
class TuneResult:
    """A finished (or interrupted) tune.

    Attributes
    ----------
    spec : TuneSpec
    controller : Controller
        The start controller (its ``p0`` the start).
    variables : Variables
    start : Candidate
        The start evaluated.
    best : Candidate
        The best candidate (feasible when :attr:`feasible`).
    starts : list of StartReport
    method : str
    interrupted : bool
        Ctrl-C stopped the search.
    build_seconds, search_seconds : float
    verification : list of CheckResult
        Filled by :func:`verify`.
    simulation : dict
        The full-duration runs of :func:`verify`: per scenario and payload, RMS per joint, peak ratio.
    active_times : tuple of float
        The search's operating points at the end [s] (``spec.points`` and those the active set added).
    """

    spec: TuneSpec
    controller: object
    variables: object
    start: Candidate
    best: Candidate
    starts: list
    method: str
    interrupted: bool = False
    build_seconds: float = 0.0
    search_seconds: float = 0.0
    evaluations: int = 0
    verification: list = field(default_factory=list)
    simulation: dict = field(default_factory=dict)
    verify_seconds: float = 0.0
    model: object = None
    active_times: tuple = ()

    @property
    def feasible(self) -> bool:
        """The best candidate meets every constraint."""
        return self.best.feasible

    @property
    def verified(self) -> bool:
        """Every verification result holds (False before :func:`verify`)."""
        return bool(self.verification) and all(r.holds for r in self.verification)

    def failed_constraints(self) -> list:
        """The constraints the best candidate does not meet, ``(name, g)``, worst first.

        Returns
        -------
        list of (str, float)
            Empty when the best candidate is feasible.
        """
        return sorted(((k, v) for k, v in self.best.g.items() if not v <= 0), key=lambda kv: -kv[1])


def verify_estimate(spec: TuneSpec, ctrl, t_first: float, t_lin: float, build: float = 0.0) -> float:
    """The expected wall time of :func:`verify` [s], from two timings of this tune.

    :func:`verify` runs the closed-loop checks at 40 points (with the largest stable ``Ts`` at each
    and the nonlinear confirmation: about :data:`VERIFY_LINEAR_PASSES` x one 40-point linearisation
    ``t_lin``), the chain of an FNN-SMC (:data:`VERIFY_CHAIN_S` per joint) and, per scenario, the
    start's and the result's simulations over the full duration (2 x ``t_first`` x full / tuning
    duration, plus :data:`VERIFY_BUILD_SHARE` x ``build`` for their rollouts); the sum times
    :data:`VERIFY_MARGIN`, plus :data:`VERIFY_FIXED_S`.

    Parameters
    ----------
    spec : TuneSpec
        Its scenarios and duration.
    ctrl : Controller
        Its kind.
    t_first : float
        Wall time of the start's evaluation (every case over ``spec.duration``) [s].
    t_lin : float
        Wall time of one linearisation at the 40 points [s].
    build : float
        Wall time of the tune's build (controller, compiled rollouts, the start's evaluation) [s].

    Returns
    -------
    float
        Seconds.
    """
    from fnnsmc_cg import checks
    from fnnsmc_cg.robot_formats import PAPER_ROBOTS
    from fnnsmc_cg.scenarios import get_scenario
    paper = spec.robot is None or (isinstance(spec.robot, str) and spec.robot in PAPER_ROBOTS)
    full = sum(float((get_scenario(nm) if paper else get_scenario(nm, robot=spec.robot)).duration) for nm in spec.scenarios)
    sims = 2.0 * t_first * full / max(spec.duration * len(spec.scenarios), 1e-9)
    chain = VERIFY_CHAIN_S * ctrl.n if ctrl.kind in checks.CHAIN_KINDS else 0.0
    return VERIFY_MARGIN * (VERIFY_LINEAR_PASSES * t_lin + sims + VERIFY_BUILD_SHARE * build + chain) + VERIFY_FIXED_S


def disturbance_bound(spec: TuneSpec) -> float:
    """``d_e``: the largest ``sum_k ||amplitude_k||`` of the scenarios' disturbance terms [N m].

    Parameters
    ----------
    spec : TuneSpec
        Its scenarios.

    Returns
    -------
    float
        ``d_e`` of the chain's (5) [N m] (0 without disturbances).
    """
    return max(float(sum(np.linalg.norm(np.asarray(d.amplitude, float)) for d in scenario_for(spec, s).disturbances))
               for s in spec.scenarios)


class _Pool:
    """Where candidate blocks are simulated: this process, forked local processes, or a dask client.

    Parameters
    ----------
    kind : {"local", "dask"}
        The executor.
    workers : int
        Processes (local: 1 is this process) or LocalCluster workers.
    scheduler : str or None
        A dask scheduler's address.
    """

    def __init__(self, kind: str, workers: int, scheduler: str | None):
        self.kind, self.workers, self.scheduler = kind, workers, scheduler
        self.executor = self.client = self.cluster = None

    def __enter__(self):
        import concurrent.futures as cf
        import multiprocessing
        if self.kind == "local" and self.workers > 1:
            from fnnsmc_cg.lifetime import exit_with_parent
            ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() else None
            self.executor = cf.ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=exit_with_parent,
                                                   initargs=(os.getpid(),))
        elif self.kind == "dask":
            try:
                import distributed
            except ImportError:
                raise ImportError("--executor dask needs dask.distributed: pip install 'dask[distributed]>=2024.1'") \
                    from None
            from fnnsmc_cg.sim.sweep import connect_client
            if self.scheduler:
                self.client = connect_client(distributed, self.scheduler)
            else:
                self.cluster = distributed.LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                                        dashboard_address=None)
                self.client = distributed.Client(self.cluster)
            self.executor = self.client.get_executor()
        return self

    def map_blocks(self, spec, P):
        if self.executor is None:
            return evaluate_block(spec, P)
        k = min(len(P), self.workers if self.kind == "local" else max(self.workers, 2))
        cuts = [len(P) * i // k for i in range(k + 1)]
        futs = [self.executor.submit(evaluate_block, spec, P[a:b]) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]
        return merge(f.result() for f in futs)

    def __exit__(self, *exc):
        if self.kind == "local" and self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False


def _relaxed_phase(ev, spec, variables, z0, c0, deadline, seed, popsize, line, k) -> tuple:
    """``--relax-margins``: search from ``z0`` with the margin bounds relaxed to the start's own, then
    evaluate that phase's best under the real bounds (:data:`RELAX_SHARE`).

    Runs only when the start fails nothing but the margins (``disk_margin[j]``, ``Ms``); the phase's
    candidates are dropped from the evaluator's best and archive afterwards (they were ranked under
    other bounds), and its best is evaluated again under the real ones.

    Parameters
    ----------
    ev : Evaluator
        The evaluator (its :attr:`~Evaluator.margin_spec` set during the phase).
    spec : TuneSpec
        The settings (the real bounds).
    variables : Variables
        The decision variables.
    z0 : numpy.ndarray
        The start.
    c0 : Candidate
        Its evaluation under the real bounds.
    deadline : float
        ``time.perf_counter()`` at which the phase ends.
    seed, popsize : int or None
        For :func:`~fnnsmc_cg.tune.solvers.cmaes`.
    line : callable
        Progress output, one string a call.
    k : int
        The start's index (for the messages).

    Returns
    -------
    tuple
        ``(z, candidate under the real bounds, note)``; ``z0``, ``c0`` and a note saying why when the
        phase did not run.
    """
    failing = [nm for nm, g in c0.g.items() if g > 0]
    disk, Ms = c0.linear.get("disk"), c0.linear.get("Ms")
    if not failing or any(not (nm.startswith("disk_margin") or nm == "Ms") for nm in failing) \
            or disk is None or Ms is None or not (math.isfinite(disk) and math.isfinite(Ms)) or disk <= 0:
        return z0, c0, f"no relaxed phase: the start fails {', '.join(failing) or 'nothing'}, not only the margins"
    relaxed = dataclasses.replace(spec, disk_min=min(spec.disk_min, disk * (1 - RELAX_SLACK)),
                                  ms_max=max(spec.ms_max, Ms * (1 + RELAX_SLACK)))
    line(f"start {k} relaxed phase: disk margin >= {relaxed.disk_min:.4g}, Ms <= {relaxed.ms_max:.4g} (the start's "
         f"{disk:.4g} / {Ms:.4g}), then the real bounds {spec.disk_min:.4g} / {spec.ms_max:.4g}")
    saved = (ev.best, ev.local, ev.archive)
    ev.margin_spec, ev.best, ev.local, ev.archive = relaxed, None, None, []
    try:
        def on_it(it, _best, f, v):
            line(_line(k, it, ev, f, v).replace(f"start {k} ", f"start {k} relaxed ", 1))
        res = cmaes(ev, z0, variables.lower, variables.upper, seed=seed, deadline=deadline, popsize=popsize,
                    on_iteration=on_it)
        z = ev.local.z if ev.local is not None and ev.local.feasible else z0
    finally:
        ev.margin_spec = None
        ev.best, ev.local, ev.archive = saved
    c = ev.candidates(z[None, :])[0]
    note = (f"relaxed phase (disk >= {relaxed.disk_min:.4g}, Ms <= {relaxed.ms_max:.4g}): {res['iterations']} "
            f"iterations, its best {'feasible' if c.feasible else 'infeasible: ' + c.worst[0]} under the real bounds")
    line(f"start {k} after the relaxed phase: {'feasible' if c.feasible else 'infeasible: ' + c.worst[0] + f' {c.worst[1]:+.3g}'}"
         f" under the real bounds (objective {c.objective:.5g})")
    return z, c, note


class Evaluator:
    """Candidates ``z`` -> :class:`Candidate` (simulation, linear and Lyapunov constraints), the best kept.

    Parameters
    ----------
    spec : TuneSpec
        The settings.
    ctrl : Controller
        The start controller.
    variables : Variables
        The map ``z -> params``.
    pool : object
        Has ``map_blocks(spec, P) -> Evaluation``.
    chatter_start : float or None
        The start's chattering (for ``spec.max_chatter``).
    chatter_start_joint : numpy.ndarray or None
        The start's chattering per joint (for ``spec.chatter_per_joint``).
    """

    def __init__(self, spec, ctrl, variables, pool, chatter_start=None, chatter_start_joint=None):
        self.spec, self.ctrl, self.variables, self.pool = spec, ctrl, variables, pool
        self.setup = cons.linear_setup(spec, ctrl)
        self.chatter_start = chatter_start
        self.chatter_start_joint = chatter_start_joint
        self.best: Candidate | None = None        # over every candidate evaluated
        self.local: Candidate | None = None       # over the current start's
        self.archive: list = []                   # the ARCHIVE best, ranked again when the active set grows
        self.added: list = []                     # operating points [s] the active set added
        self.evaluations = 0
        self.margin_spec = None                   # the relaxed margin bounds of a --relax-margins phase

    @property
    def bounds(self):
        """The settings the linear constraints are computed with: :attr:`margin_spec` in a relaxed phase
        (only its margin bounds differ; the simulations always use :attr:`spec`), else :attr:`spec`."""
        return self.spec if self.margin_spec is None else self.margin_spec

    def candidates(self, Z, simulate_all: bool = False) -> list:
        """Evaluate the rows of ``Z``.

        Parameters
        ----------
        Z : array_like, shape (B, size)
            Candidates (log scales).
        simulate_all : bool
            Simulate also the candidates that fail a constraint without simulation (the start: its
            figures are reported).

        Returns
        -------
        list of Candidate
            One per row, in order (the best so far kept in :attr:`best` and :attr:`local`).
        """
        Z = np.atleast_2d(np.asarray(Z, float))
        P = np.array([self.variables.params(z) for z in Z])
        ok = []
        for p in P:
            try:
                self.ctrl.check_params(p)
                ok.append(True)
            except ConfigError:
                ok.append(False)
        # the constraints that need no simulation first; under feasibility-first ranking the
        # objective of an infeasible candidate is never used, so only the others are simulated
        pre, lins = [], []
        for i, p in enumerate(P):
            lin = cons.linear_constraints(self.setup, self.bounds, p) if ok[i] else {
                **cons.constraints_from_figures(None, self.bounds, self.ctrl.n), "points": None}
            g = dict(lin["g"])
            if ok[i]:
                g |= cons.lyapunov_constraints(self.spec, self.ctrl, p)
            g["ranges"] = 0.0 if ok[i] else 1.0
            pre.append(g)
            lins.append(lin)
        run = [i for i, g in enumerate(pre) if (simulate_all and ok[i]) or cons.violation(g) <= 0]
        ev = self.pool.map_blocks(self.spec, P[run]) if run else None
        f = ev.objective(self.spec.chatter_weight) if run else None
        out = []
        n = self.ctrl.n
        for i, (z, p) in enumerate(zip(Z, P)):
            g = {"peak_torque": 0.0, "joint_limits": 0.0, "tracking": 0.0, **pre[i]}
            if i in run:
                k = run.index(i)
                g["peak_torque"] = (ev.saturated[k] / SATURATION_FRACTION - 1.0) if math.isfinite(ev.saturated[k]) \
                    else 100.0
                if ev.limits is not None:
                    g["joint_limits"] = (ev.limits[k] - 1.0) if math.isfinite(ev.limits[k]) else 100.0
                if ev.hold is not None:
                    g["tracking"] = (ev.hold[k] - 1.0) if math.isfinite(ev.hold[k]) else 100.0
                if self.spec.max_chatter is not None and self.chatter_start:
                    g["chatter"] = (ev.chatter[k] / (self.spec.max_chatter * self.chatter_start) - 1.0) \
                        if math.isfinite(ev.chatter[k]) else 100.0
                    if self.spec.chatter_per_joint and self.chatter_start_joint is not None:
                        cj = ev.chatter_joint[k]
                        g["chatter"] = float(np.max(cj / (self.spec.max_chatter * self.chatter_start_joint)) - 1.0) \
                            if np.all(np.isfinite(cj)) else 100.0
                fig = dict(objective=float(f[k]), error=float(ev.error[k]), chatter=float(ev.chatter[k]),
                           peak=float(ev.peak[k]), rms_joint=ev.rms_joint[k].copy(),
                           chatter_joint=ev.chatter_joint[k].copy())
            else:            # not simulated: infeasible without it
                fig = dict(objective=math.inf, error=math.nan, chatter=math.nan, peak=math.nan,
                           rms_joint=np.full(n, math.nan))
            c = Candidate(z=z.copy(), params=p, g=g,
                          linear={k2: lins[i][k2] for k2 in ("rho", "rho_Ts", "disk", "Ms", "binding")},
                          simulated=i in run, points=lins[i]["points"] if ok[i] else None, **fig)
            out.append(c)
            self._keep(c)
        self.evaluations += len(out)
        return out

    def _keep(self, c) -> None:
        if self.best is None or c.key() < self.best.key():
            self.best = c
        if self.local is None or c.key() < self.local.key():
            self.local = c
        self.archive = sorted([*self.archive, c], key=lambda a: a.key())[:ARCHIVE]

    def rescore(self, c: Candidate, times, fig_new=None) -> Candidate:
        """``c`` with its linear constraints over its own points and those of ``times`` (the simulation kept).

        Parameters
        ----------
        c : Candidate
            An evaluated candidate.
        times : array_like
            Operating points [s]; those ``c`` was not linearised at are added.
        fig_new : dict, optional
            :func:`~fnnsmc_cg.tune.constraints.point_figures` of ``c`` at exactly those missing points
            (computed when not given).

        Returns
        -------
        Candidate
            The same point, ranked under the larger set (its violation can only grow).
        """
        if c.points is None:
            return c
        have = c.points["t"]
        missing = np.array([t for t in np.asarray(times, float) if not np.any(np.isclose(t, have, rtol=0, atol=1e-9))])
        if missing.size == 0:
            return c
        if fig_new is None:
            fig_new = cons.point_figures(self.setup, c.params, missing)
        merged = cons.merge_figures(c.points, fig_new)
        lin = cons.constraints_from_figures(merged, self.bounds, self.ctrl.n)
        g = {**c.g, **lin["g"]}
        return dataclasses.replace(c, g=g, points=merged,
                                   linear={k: lin[k] for k in ("rho", "rho_Ts", "disk", "Ms", "binding")})

    def refine(self, verify_times, add: int) -> int:
        """One step of the active set: the incumbent checked at ``verify_times``, the worst points added.

        The incumbent (:attr:`best`) is linearised at every point of ``verify_times`` (the
        verification's, :data:`fnnsmc_cg.loop_checks.FULL_POINTS`); the ``add`` points that raise its
        violation most (:func:`~fnnsmc_cg.tune.constraints.worst_points`) join the search's set, and
        the kept candidates (:attr:`archive`, the incumbent among them) are ranked again under it.

        Parameters
        ----------
        verify_times : array_like
            The verification's operating points [s].
        add : int
            Points added at most.

        Returns
        -------
        int
            Points added (0: the incumbent's verdict is the same at every point).
        """
        inc = self.best
        if inc is None or inc.points is None or add <= 0:
            return 0
        pts, fig = cons.worst_points(self.setup, self.bounds, inc.params, inc.points, verify_times, add)
        if pts.size == 0:
            return 0
        sel = [int(np.argmin(np.abs(fig["t"] - t))) for t in pts]
        fig_inc = {k: v[sel] for k, v in fig.items()}
        self.setup = dataclasses.replace(self.setup, times=np.concatenate([self.setup.times, pts]))
        times = self.setup.times
        kept = [self.rescore(c, times, fig_inc if c is inc else None) for c in self.archive]
        if not any(c is inc for c in self.archive):
            kept.append(self.rescore(inc, times, fig_inc))
        loc = next((k for c, k in zip(self.archive, kept) if c is self.local), None)
        self.archive = sorted(kept, key=lambda a: a.key())[:ARCHIVE]
        self.best = self.archive[0]
        self.local = loc if loc is not None else (self.rescore(self.local, times) if self.local is not None else None)
        self.added.extend(float(t) for t in pts)
        return int(pts.size)

    def __call__(self, Z):
        """``(f, v)`` of the rows of ``Z`` for :func:`~fnnsmc_cg.tune.solvers.cmaes`.

        Parameters
        ----------
        Z : array_like, shape (B, size)
            Candidates.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            Objectives (1e6 where not simulated) and total violations.
        """
        cs = self.candidates(Z)
        f = np.array([c.objective for c in cs])
        v = np.array([min(c.violation, 1e6) for c in cs])
        return np.where(np.isfinite(f), f, 1e6), v


def _progress(show: bool, budget: float):
    """``(line, close)``: print one line per iteration (through tqdm's bar on a TTY).

    Parameters
    ----------
    show : bool
        A tqdm bar (a TTY) or plain lines.
    budget : float
        The bar's length [s].

    Returns
    -------
    (callable, callable)
        ``line(text)`` and ``close()``.
    """
    if show:
        from tqdm import tqdm
        bar = tqdm(total=round(budget), unit="s", desc="tune", file=sys.stderr, leave=False,
                   bar_format="{desc}: {n:.0f}/{total:.0f} s |{bar}| {postfix}")
        t0 = time.perf_counter()

        def line(text):
            bar.n = min(bar.total, time.perf_counter() - t0)
            bar.set_postfix_str(text[-40:], refresh=False)
            bar.refresh()
            tqdm.write(text, file=sys.stderr)
        return line, bar.close

    def plain(text):
        print(text, file=sys.stderr, flush=True)
    return plain, lambda: None


def _line(start: int, it: int, ev: Evaluator, f, v) -> str:
    b = ev.best
    nm, gv = b.worst
    pop_feasible = int(np.sum(np.asarray(v) <= 0))
    state = "feasible" if b.feasible else "infeasible"
    return (f"start {start} iter {it}: best {b.objective:.5g} ({state}, error {b.error:.4g}), worst constraint "
            f"{nm} {gv:+.3g}; {pop_feasible}/{len(f)} of this generation feasible; {ev.evaluations} evaluated")


def chain_ks_start(spec: TuneSpec, ctrl, p_start) -> np.ndarray:
    """The start with every ``Ks_j`` raised to the chain's ``d_e + xi_0`` when ``spec.chain_ks`` asks for
    (27): the search's box is a factor ``span`` around the start, and the rule's ``Ks`` (like the paper
    preset's 0.09 N m against 0.81) can lie further below the bound than that (the Z1's FNN-SMC: the
    best candidate of a 110 s tune stopped at ``min(Ks)`` = 0.076 of the bound, the box's edge).

    Parameters
    ----------
    spec : TuneSpec
        Its ``chain_ks``, ``d_e`` and ``xi_0`` [N m].
    ctrl : Controller
        The tuned controller (``Ks[j]`` among its parameters for the FNN-SMC).
    p_start : array_like, shape (n_params,)
        The start.

    Returns
    -------
    numpy.ndarray
        ``p_start``, with ``Ks_j = max(Ks_j, d_e + xi_0)`` under ``chain_ks``, and a boundary layer
        ``phi`` (``sgn="sat"`` or ``"tanh"``) widened by the largest factor a ``Ks_j`` was raised by, so
        that the relay's slope ``Ks_j / phi`` in the linear loop is nowhere steeper than at the start
        (without it, the Z1's FNN-SMC start with ``Ks`` raised 1300x on its wrist was unstable, spectral
        radius 1.34, and the search found no stable candidate in 110 s).
    """
    p = np.array(p_start, float)
    idx = [i for i, nm in enumerate(ctrl.param_names) if nm.startswith("Ks[")]
    if spec.chain_ks and idx:
        old = p[idx].copy()
        p[idx] = np.maximum(p[idx], spec.d_e + spec.xi_0)
        if "phi" in ctrl.param_names and np.all(old > 0):
            # the boundary layer Ks sat(s / phi) (or tanh) has the slope Ks_j / phi in the linear loop:
            # widen phi with the largest raise, so that no joint's slope is steeper than at the start
            k = ctrl.param_index("phi")
            p[k] = p[k] * float(np.max(p[idx] / old))
    return p


def tune(spec: TuneSpec, *, start_params=None, budget: float = 60.0, starts: int = 1, method: str = "es",
         seed: int = 0, executor: str = "local", workers: int = 1, scheduler: str | None = None,
         span: float = SPAN, bounds=(), progress: bool | None = None, popsize: int | None = None,
         structure: str = "joint", active_add: int = ACTIVE_ADD, started: float | None = None) -> TuneResult:
    """Search the run-time parameters of ``spec.controller`` (see the module docstring).

    Parameters
    ----------
    spec : TuneSpec
        The settings.
    start_params : array_like, optional
        The start (default the rule's ``p0``), e.g. a ``--params`` file's values.
    budget : float
        Wall time of the whole tune [s], > 0: from ``started`` (or this call) through the search and
        :func:`verify` after it (its time estimated by :func:`verify_estimate` and kept free); the
        search gets at least :data:`MIN_SEARCH_SHARE` of it.
    starts : int
        Searches, >= 1.
    method : {"es", "ipopt", "both"}
        :data:`METHODS` (default ``"es"``: Ipopt's surrogate proposals have no margin constraints, and
        every one measured failed a margin on the real step: the paper arm's PID and FNN-SMC, the Z1's
        FNN-SMC, the Panda's).
    seed : int
        Of the random starts and of CMA-ES.
    executor : {"local", "dask"}
    workers : int
        Local processes or dask workers for the simulations, >= 1.
    scheduler : str, optional
        A dask scheduler address.
    span : float
        Box half-width factor (:func:`~fnnsmc_cg.tune.variables.make_variables`).
    bounds : sequence of (str, float, float)
        Absolute bounds of groups.
    progress : bool, optional
        Through tqdm on stderr (default: when stderr is a TTY); plain lines otherwise.
    popsize : int, optional
        CMA-ES lambda.
    structure : {"joint", "bandwidth"}
        The decision variables (:func:`~fnnsmc_cg.tune.variables.make_variables`).
    started : float, optional
        ``time.perf_counter()`` at which the caller's tune began (the CLI's parsing and build count).
    active_add : int
        The active set of operating points: every :data:`ACTIVE_EVERY` generations (and after a
        restoration) the incumbent is linearised at the verification's
        :data:`~fnnsmc_cg.loop_checks.FULL_POINTS` points and at most this many of the worst join
        the search's ``spec.points`` (:meth:`Evaluator.refine`); 0 keeps the search's points fixed.

    Returns
    -------
    TuneResult
        The best candidate, the start and what each start reached (not verified yet: :func:`verify`).

    Raises
    ------
    ConfigError
        A budget <= 0, bad starts/method/executor/workers, bounds that leave no candidate, bad settings.
    """
    if isinstance(budget, bool) or not isinstance(budget, (int, float)) or not math.isfinite(budget) or budget <= 0:
        raise ConfigError(f"--budget: expected a number of seconds > 0, got {budget!r}")
    starts = check_int("starts", starts, 1, ConfigError)
    check_choice("method", method, METHODS, ConfigError)
    check_choice("executor", executor, EXECUTORS, ConfigError)
    workers = check_int("workers", workers, 1, ConfigError)
    active_add = check_int("active_add", active_add, 0, ConfigError)
    if scheduler is not None and executor != "dask":
        raise ConfigError(f"--scheduler: only with --executor dask, got the executor {executor!r}")
    t0 = time.perf_counter()
    ctrl = build_controller(spec)
    p_start = chain_ks_start(spec, ctrl, ctrl.p0 if start_params is None else ctrl.check_params(start_params))
    variables = make_variables(ctrl, p_start, span=span, bounds=bounds, structure=structure)
    if spec.Ts is not None and abs(float(p_start[ctrl.param_index("Ts")]) - spec.Ts) > 0:
        p_start = np.array(p_start, float)
        p_start[ctrl.param_index("Ts")] = spec.Ts
        variables = make_variables(ctrl, p_start, span=span, bounds=bounds, structure=structure)
    show = sys.stderr.isatty() if progress is None else bool(progress)
    line, close = _progress(show, budget)
    interrupted = False
    reports: list = []
    with _Pool(executor, workers, scheduler) as pool:
        rollouts(spec)                                  # build / compile in this process (workers fork after)
        ev = Evaluator(spec, ctrl, variables, pool)
        verify_times = np.arange(FULL_POINTS) * (reference_period(ev.setup.scenario) / FULL_POINTS)

        def active(tag: str) -> None:
            k_add = ev.refine(verify_times, active_add)
            if k_add:
                line(f"{tag}: active set +{k_add} operating points (now {len(ev.setup.times)} of {FULL_POINTS}: "
                     f"t = {', '.join(f'{t:.3g}' for t in ev.added[-k_add:])} s); best now "
                     f"{'feasible' if ev.best.feasible else 'infeasible: ' + ev.best.worst[0]}")
        t_ev = time.perf_counter()
        first = ev.candidates(np.zeros((1, variables.size)), simulate_all=True)[0]
        t_first = time.perf_counter() - t_ev
        ev.chatter_start = first.chatter if math.isfinite(first.chatter) else None
        cj0 = first.chatter_joint
        ev.chatter_start_joint = cj0 if cj0 is not None and np.all(np.isfinite(cj0)) and np.all(cj0 > 0) else None
        if spec.max_chatter is not None:                # the start's own chatter constraint: now defined
            ev.best = ev.local = None
            first = ev.candidates(np.zeros((1, variables.size)), simulate_all=True)[0]
        t_lin = time.perf_counter()
        active("start point")                           # the start's worst points: the set's seed, and a timing
        t_lin = time.perf_counter() - t_lin
        first = ev.rescore(first, ev.setup.times)
        build = time.perf_counter() - t0
        reserve = verify_estimate(spec, ctrl, t_first, t_lin, build)
        line(f"start point: objective {first.objective:.5g} (error {first.error:.4g}), "
             f"{'feasible' if first.feasible else 'infeasible: ' + first.worst[0] + f' {first.worst[1]:+.3g}'}; "
             f"built in {build:.1f} s; {variables.size} variables ({variables.names[0]} .. {variables.names[-1]})")
        t_search = time.perf_counter()
        # --budget is the whole tune: what was spent before (the CLI's start, the build) and the final checks' estimate
        origin = t0 if started is None else min(float(started), t0)
        deadline = max(origin + budget - reserve, t_search + MIN_SEARCH_SHARE * budget)
        line(f"budget {budget:g} s: {t_search - origin:.1f} s spent before the search, about {reserve:.1f} s kept for "
             f"the final checks, {deadline - t_search:.1f} s of search")
        try:
            for k in range(starts):
                rng = np.random.default_rng([seed, k])
                z0 = np.zeros(variables.size) if k == 0 else 0.5 * (variables.lower + (variables.upper - variables.lower)
                                                                    * rng.random(variables.size))
                z0 = np.clip(z0, variables.lower, variables.upper)
                rep = StartReport(index=k, method=method, z0=z0)
                reports.append(rep)
                ts = time.perf_counter()
                share = (deadline - ts) / (starts - k)
                ev.local = None
                ev_count = ev.evaluations
                if method in ("es", "both"):
                    es_deadline = ts + share * (1 - IPOPT_SHARE if method == "both" else 1.0)
                    c0 = first if not np.any(z0) else ev.candidates(z0[None, :])[0]
                    if c0.violation > 0 and spec.relax_margins:   # first under the start's own margins
                        z0, c0, note = _relaxed_phase(ev, spec, variables, z0, c0, ts + RELAX_SHARE * (es_deadline - ts),
                                                      seed * 1000 + k, popsize, line, k)
                        rep.note = note
                    if c0.violation > 0:                          # an infeasible start: restore first
                        def on_pass(it, best, _k=k):
                            line(f"start {_k} restoration pass {it}: violation {best['v']:.4g} "
                                 f"({'feasible' if best['v'] <= 0 else 'infeasible'}); {ev.evaluations} evaluated")
                        rs = restore(ev, z0, variables.lower, variables.upper,
                                     deadline=ts + RESTORE_SHARE * (es_deadline - ts), on_pass=on_pass)
                        z0 = rs["x"]
                        rep.note = ((rep.note + "; ") if rep.note else "") + \
                            f"restoration: {rs['passes']} passes, violation {rs['v']:.4g}"
                        active(f"start {k} restoration")
                        z0 = ev.local.z if ev.local is not None else z0

                    def on_it(it, _best, f, v, _k=k):
                        line(_line(_k, it, ev, f, v))
                        if it % ACTIVE_EVERY == 0:
                            active(f"start {_k} iter {it}")
                    res = cmaes(ev, z0, variables.lower, variables.upper, seed=seed * 1000 + k, deadline=es_deadline,
                                popsize=popsize, on_iteration=on_it)
                    rep.iterations = res["iterations"]
                if method in ("ipopt", "both") and time.perf_counter() + IPOPT_MIN_S < ts + share:
                    x_from = ev.local.z if ev.local is not None else z0
                    rep.note = (rep.note + "; " if rep.note else "") + _ipopt_step(spec, ev, variables, x_from, max_wall=max(1.0, IPOPT_WALL_SHARE * (ts + share - time.perf_counter())),
                                           line=line, start=k)
                rep.best = ev.local
                rep.evaluations = ev.evaluations - ev_count
                rep.seconds = time.perf_counter() - ts
                if time.perf_counter() >= deadline:
                    break
        except KeyboardInterrupt:
            interrupted = True
            if reports and reports[-1].best is None:
                reports[-1].best = ev.local
            line("interrupted (Ctrl-C): keeping the best point found so far")
        finally:
            close()
        if not interrupted:
            active("final")
        best = ev.best if ev.best is not None else first
        if ev.added:   # every candidate ranked under the final set (their violation only grows)
            first = ev.rescore(first, ev.setup.times)
            for r in reports:
                if r.best is not None:
                    r.best = ev.rescore(r.best, ev.setup.times)
        best = min([r.best for r in reports if r.best is not None] + [best, first], key=lambda c: c.key())
        from fnnsmc_cg.params_file import design_model
        return TuneResult(spec=spec, controller=ctrl, variables=variables, start=first, best=best, starts=reports,
                          method=method, interrupted=interrupted, build_seconds=build,
                          search_seconds=time.perf_counter() - t_search, evaluations=ev.evaluations,
                          model=design_model(spec.robot), active_times=tuple(float(t) for t in ev.setup.times))


def _ipopt_step(spec, ev: Evaluator, variables, x_from, *, max_wall: float, line, start: int) -> str:
    """Ipopt on the surrogate from ``x_from``; its proposal (and the points of :data:`BACKTRACK`) on the real step.

    Parameters
    ----------
    spec : TuneSpec
        The settings.
    ev : Evaluator
        Evaluates the proposals on the real step.
    variables : Variables
        The map ``z -> params``.
    x_from : numpy.ndarray
        Ipopt's initial point.
    max_wall : float
        Ipopt's wall-time limit [s].
    line : callable
        Prints one progress line.
    start : int
        The start's index (for the line).

    Returns
    -------
    str
        What Ipopt did (the start's note).
    """
    from fnnsmc_cg.sim.batch import BatchRollout
    if ev.ctrl.kind not in RELAY_KINDS:               # no relay to smooth: the surrogate is the controller itself
        sur = ev.ctrl
    else:
        try:
            sur = build_controller(spec, sgn="tanh")
        except (ConfigError, TypeError) as err:
            return f"ipopt not run: no smooth surrogate of {spec.controller} ({str(err).splitlines()[0]})"
    real = list(ev.ctrl.param_names)
    missing = [nm for nm in real if nm not in sur.param_names]
    if missing:
        return f"ipopt not run: the surrogate has no parameter {missing[0]}"

    def embed(p):         # the surrogate's vector: the real entries by name, its own defaults for the rest (phi)
        import casadi as ca
        return ca.vertcat(*[p[real.index(nm)] if nm in real else ca.DM(float(sur.p0[i]))
                            for i, nm in enumerate(sur.param_names)])
    ro0, th = rollouts(spec)[0]
    ro = BatchRollout(sur, ro0.scenario, n_sub=spec.n_sub, backend="vm")
    p_fixed = variables.p_start.copy()
    n = ev.ctrl.n
    tau_idx = [ev.ctrl.param_index(f"tau_max[{j}]") for j in range(n)] if "tau_max[0]" in ev.ctrl.param_names else []
    tau_scale = p_fixed[tau_idx] if tau_idx else np.ones(n)
    tau_scale = np.where(np.isfinite(tau_scale), tau_scale, 1.0)
    if tau_idx:
        p_fixed[tau_idx] = np.inf                      # no saturation in the surrogate
    try:
        horizon = SURROGATE_HORIZON if n <= 3 else SURROGATE_HORIZON // 2     # reverse mode through n-joint RNEA
        r = ipopt_surrogate(ro, variables, p_fixed, x_from, theta=th, horizon=horizon,
                            chatter_weight=spec.chatter_weight, tau_scale=tau_scale, max_wall=max_wall, embed=embed,
                            max_iter=100)
    except (RuntimeError, ValueError) as err:
        return f"ipopt failed: {str(err).splitlines()[0][:120]}"
    inc = ev.local.z if ev.local is not None else np.asarray(x_from, float)
    trial = np.array([inc + a * (r["x"] - inc) for a in BACKTRACK])
    cs = ev.candidates(trial)
    c = cs[0]
    line(f"start {start} ipopt: {r['status']} after {r['iterations']} iterations ({r['seconds']:.1f} s), surrogate "
         f"{r['f']:.4g}; on the real step {c.objective:.5g} ({'feasible' if c.feasible else 'infeasible: ' + c.worst[0]})"
         f"; best now {ev.best.objective:.5g}")
    return f"ipopt {r['status']}, {r['iterations']} iterations, surrogate objective {r['f']:.4g}, real {c.objective:.4g}"


def verify(result: TuneResult, *, chain_samples: int = 1000, quick: bool = False) -> TuneResult:
    """The full checks of the result's parameters (see the module docstring), into ``result``.

    Parameters
    ----------
    result : TuneResult
        From :func:`tune` (feasible).
    chain_samples : int
        Random samples per search of the FNN-SMC chain's final claims.
    quick : bool
        Only the quick closed-loop checks (no simulation, no chain): after Ctrl-C.

    Returns
    -------
    TuneResult
        ``result`` with :attr:`~TuneResult.verification` and :attr:`~TuneResult.simulation` filled.
    """
    from fnnsmc_cg import checks
    from fnnsmc_cg.loop_checks import loop_checks, robustness_check
    from fnnsmc_cg.robot_formats import PAPER_ROBOTS
    from fnnsmc_cg.sim.batch import BatchRollout
    from fnnsmc_cg.scenarios import get_scenario

    t0 = time.perf_counter()
    spec, ctrl, p = result.spec, result.controller, result.best.params
    robot = spec.robot
    paper = robot is None or (isinstance(robot, str) and robot in PAPER_ROBOTS)
    sc = scenario_for(spec, spec.scenarios[0])
    full = get_scenario(spec.scenarios[0]) if paper else get_scenario(spec.scenarios[0], robot=robot)
    out = loop_checks(ctrl, full, params=p, n_sub=spec.n_sub or 1, quick=quick)
    stab = next(r for r in out if r.name == "loop:sampled_stability")
    mine = robustness_check(stab, disk_min=spec.disk_min, ms_max=spec.ms_max)
    out.append(dataclasses.replace(mine, name="tune:margins"))
    if ctrl.kind in checks.CHAIN_KINDS and not quick:
        setup = checks.prepare_chain("paper" if robot is None else robot, spec.controller, d_e=spec.d_e, xi_0=spec.xi_0,
                                     compensation=spec.compensation)   # the chain of the law the tune built
        setup = dataclasses.replace(setup, controller=ctrl, params=np.asarray(p, float))
        out += checks.run_chain(setup, chain_samples)
    sim = {}
    for name in spec.scenarios:
        s_full = get_scenario(name) if paper else get_scenario(name, robot=robot)
        ro = BatchRollout(ctrl, s_full, n_sub=spec.n_sub)
        th = np.array([[m, *ro.theta0[1:]] for m in spec.payloads(float(ro.theta0[0]))])
        res = ro.run(theta=th, params=np.tile(p, (th.shape[0], 1)))
        start = ro.run(theta=th, params=np.tile(result.start.params, (th.shape[0], 1)))
        tau_max = np.array([p[ctrl.param_index(f"tau_max[{j}]")] for j in range(ctrl.n)])
        rows = []
        for k in range(th.shape[0]):
            mt, m0 = res.metrics(k), start.metrics(k)
            rows.append({"payload": float(th[k, 0]), "rms_error": list(mt.rms_error),
                         "start_rms_error": list(m0.rms_error),
                         "peak_torque_ratio": float(np.max(np.array(mt.max_torque) / tau_max)),
                         "chattering_index": list(mt.chattering_index),
                         "start_chattering_index": list(m0.chattering_index)})
        sim[name] = {"duration": float(s_full.duration), "runs": rows}
    del sc
    result.verification = out
    result.simulation = sim
    result.verify_seconds = time.perf_counter() - t0
    return result
