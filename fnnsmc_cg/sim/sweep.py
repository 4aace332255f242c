"""``fnnsmc-cg sweep``: Monte Carlo robustness sweeps over plant variations and initial states.

Each run draws, from its own generator ``numpy.random.default_rng([seed, run])``, a payload
[kg] (on the paper arm added to each link, Section IV.B; on another arm a point mass at the
flange), a friction scale, a disturbance scale (uniform in the given ranges; a range ``X`` or
``X:X`` is fixed) and an initial position offset (uniform in ``[-q0_spread, q0_spread]`` rad per
joint), and simulates the scenario (default ``nominal``: Section IV.A) for every controller on
*the same* draws.  The runs of one controller are evaluated by one compiled closed loop
(:class:`fnnsmc_cg.sim.batch.BatchRollout`: the plant parameters are inputs, so the sweep compiles
once per controller, or finds the library in the cache), in blocks of :data:`BLOCK` runs
dispatched through a :class:`concurrent.futures.Executor`:

``--executor local``
    ``--workers 1``: a one-thread executor in this process; ``--workers K``: a process pool of K
    (forked after the closed loops are built, so the workers compile and build nothing).
``--executor dask``
    A :class:`distributed.Client` (the optional extra ``[distributed]``): ``--scheduler ADDRESS``
    connects to a running cluster (``dask scheduler`` and ``dask worker ADDRESS`` on the machines;
    each worker builds the closed loops once and compiles them into its own cache), without it a
    ``LocalCluster`` of ``--workers`` processes.  The client's ``get_executor()`` is the Executor.

Results stream: each finished block's metrics are written to ``sweep.csv`` (one row per run and
controller: the seed, the run, the drawn parameters, every metric per joint) in run order, and
only the columns of the quantile table are kept in memory, so memory does not grow with the
trajectories (a few floats per run).  A run depends only on ``(seed, run)``, so the CSV is the
same bit for bit for a given seed whatever the worker count or executor.

Sensing, actuation and model error (:mod:`fnnsmc_cg.sim.effects`): the scenario's tables, or the
effect options of ``fnnsmc-cg simulate`` (``SweepSpec.effects``), hold for every run of the sweep
(each setting is compiled into the loop); with measurement noise every run has its own noise numbers
(key ``(noise_seed, seed, run)``) and a noise factor drawn in ``--noise-scale LO:HI`` (a dimension
that compiles nothing: the numbers are inputs), written to the CSV as ``noise_scale``.

The command's options and handler are :mod:`fnnsmc_cg.cli.sweep`; this module is the library.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import math
import multiprocessing
import os
import sys
import threading
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from symbolic import outputs
from symbolic.bounds import MAX_ABS
from symbolic.errors import ConfigError, check_choice, check_int
from symbolic.jsonable import write_json

from fnnsmc_cg.lifetime import exit_with_parent
from fnnsmc_cg.sim.batch import BatchRollout
from fnnsmc_cg.sim.effects import with_effect_tables
from fnnsmc_cg.sim.metrics import METRIC_NAMES, metrics_from_signals
from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import DIVERGED_ERROR, DIVERGED_TORQUE

__all__ = ["PLANTS", "BLOCK", "OUTPUT_NAMES", "MAX_RUNS", "MAX_WORKERS", "TABLE_METRICS", "QUANTILES", "EXECUTORS",
           "SweepSpec", "SweepResult", "parse_range", "draw_run", "run_sweep", "quantile_table", "plot_sweep",
           "connect_client", "SCHEDULER_TIMEOUT", "CONNECT_GRACE", "WORKER_TIMEOUT", "BLOCK_TIMEOUT"]

#: Runs per task (one call of the compiled loop's ``map`` per chunk of samples).
BLOCK = 8
#: The files a sweep writes into its ``out`` directory.
OUTPUT_NAMES = ("sweep.csv", "summary.json", "sweep.png")
#: The metrics of the quantile table (all of :data:`fnnsmc_cg.sim.metrics.METRIC_NAMES` are in the CSV).
TABLE_METRICS = ("rms_error", "max_error_last_half", "rms_torque", "chattering_index")
#: Quantiles of the table (empirical, no interpolation: ``numpy.quantile(method="inverted_cdf")``).
QUANTILES = (0.05, 0.5, 0.95, 1.0)
EXECUTORS = ("local", "dask")
#: ``plant``: the toolkit's compiled closed loop, or MuJoCo (:class:`fnnsmc_cg.sim.mujoco_plant.MujocoRollout`).
PLANTS = ("toolkit", "mujoco")
#: Runs per controller at most: the per-run metrics kept in memory for the table and the plot are
#: ``runs x controllers x (3 + 4 n)`` doubles (n joints), 0.2 GB per controller of 6 joints here.
MAX_RUNS = 1_000_000
#: Local worker processes at most (also never more than the CPU count and the blocks to run).
MAX_WORKERS = 256


def parse_range(option: str, text, minimum: float | None = None) -> tuple:
    """``"LO:HI"`` or ``"X"`` -> ``(LO, HI)``, finite, ``LO <= HI`` (and ``LO >= minimum``).

    Parameters
    ----------
    option : str
        The option's name for the message (``"--payload"``).
    text : str or (float, float)
        The range as given.
    minimum : float, optional
        Smallest allowed value.

    Returns
    -------
    (float, float)

    Raises
    ------
    ConfigError
        Not two numbers, not finite, ``LO > HI``, or below ``minimum``.
    """
    if isinstance(text, (tuple, list)):
        parts = list(text)
    else:
        parts = str(text).split(":")
    try:
        if len(parts) not in (1, 2):
            raise ValueError
        lo, hi = float(parts[0]), float(parts[-1])
    except (TypeError, ValueError):
        raise ConfigError(f"{option}: expected LO:HI or a single number, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"{option}: expected finite numbers, got {text!r}")
    if max(abs(lo), abs(hi)) > MAX_ABS:
        raise ConfigError(f"{option}: expected numbers within +-{MAX_ABS:g}, got {text!r}")
    if lo > hi:
        raise ConfigError(f"{option}: expected LO <= HI, got LO = {lo:g} > HI = {hi:g}")
    if minimum is not None and lo < minimum:
        raise ConfigError(f"{option}: expected values >= {minimum:g}, got LO = {lo:g}")
    return lo, hi


@dataclass(frozen=True)
class SweepSpec:
    """Every setting of a sweep (written to ``summary.json``; picklable for the workers).

    Attributes
    ----------
    controllers : tuple of str
        Controller presets (:data:`fnnsmc_cg.presets.CONTROLLERS`), each run on the same draws.
    robot : str or None
        ``--robot`` (None: the scenario's arm).
    scenario : str
        Scenario name or TOML path (default ``nominal``; ``sine`` with a robot).
    runs : int
        Runs per controller, >= 1.
    payload : (float, float) or None
        Range of the payload [kg] (None: the scenario's own).
    friction_scale, disturbance_scale : (float, float)
        Ranges of the scales [-] (default 1:1).
    q0_spread : float
        Half-width of the uniform initial position offset per joint [rad], >= 0.
    seed : int
        Seed; run ``i`` uses ``numpy.random.default_rng([seed, i])``.
    duration : float or None
        [s] per run (None: the scenario's).
    plant : {"toolkit", "mujoco"}
        The simulated arm: the toolkit's compiled closed loop, or the same arm in MuJoCo closed by the
        compiled controller step, run by run (:class:`fnnsmc_cg.sim.mujoco_plant.MujocoRollout`).
    Ts : float or None
        The controllers' sample time [s], their run-time parameter ``Ts``
        (:func:`fnnsmc_cg.export.with_sample_time`; None: their own).
    n_sub : int or None
        RK4 sub-steps of the plant per sample (None: :data:`~fnnsmc_cg.sim.simulate.DEFAULT_N_SUB`).
    effects : tuple of (str, str, value)
        ``(table, key, value)`` overrides of the scenario's ``[sensing]``, ``[actuation]``,
        ``[model_error]``, ``[limits]`` (:func:`fnnsmc_cg.sim.effects.with_effect_tables`), the
        same for every run (each setting compiles its own loop); list values as tuples.
    params : tuple of (str, tuple of float)
        ``(controller, run-time parameters)``: that controller's defaults replaced (``--params FILE``,
        :func:`fnnsmc_cg.export.with_params`; ``Ts`` above overrides the vector's Ts).
    noise_scale : (float, float)
        With measurement noise: range of a factor of the noise standard deviation per run (default
        1:1), drawn from ``numpy.random.default_rng([seed, run, 1])``; every run has its own noise
        numbers (key ``(noise_seed, seed, run)``), so a sweep is also a Monte Carlo over them.
    """

    controllers: tuple
    robot: str | None = None
    scenario: str | None = None
    runs: int = 100
    payload: tuple | None = None
    friction_scale: tuple = (1.0, 1.0)
    disturbance_scale: tuple = (1.0, 1.0)
    q0_spread: float = 0.0
    seed: int = 0
    duration: float | None = None
    plant: str = "toolkit"
    Ts: float | None = None
    n_sub: int | None = None
    effects: tuple = ()
    noise_scale: tuple = (1.0, 1.0)
    params: tuple = ()

    def __post_init__(self):
        if isinstance(self.controllers, str):
            object.__setattr__(self, "controllers", (self.controllers,))
        if not self.controllers:
            raise ConfigError("controller: expected at least one controller, got none")
        object.__setattr__(self, "controllers", tuple(self.controllers))
        check_int("runs", self.runs, 1, ConfigError)
        if self.runs > MAX_RUNS:
            raise ConfigError(f"runs: expected at most {MAX_RUNS} runs per controller (MAX_RUNS: the per-run metrics "
                              f"are kept in memory), got {self.runs}")
        if self.q0_spread is not None and isinstance(self.q0_spread, (int, float)) and abs(self.q0_spread) > MAX_ABS:
            raise ConfigError(f"q0_spread: expected at most {MAX_ABS:g} [rad], got {self.q0_spread!r}")
        check_int("seed", self.seed, 0, ConfigError)
        if self.payload is not None:
            object.__setattr__(self, "payload", parse_range("payload", self.payload, 0.0))
        object.__setattr__(self, "friction_scale", parse_range("friction_scale", self.friction_scale, 0.0))
        object.__setattr__(self, "disturbance_scale", parse_range("disturbance_scale", self.disturbance_scale))
        q0s = self.q0_spread
        if isinstance(q0s, bool) or not isinstance(q0s, (int, float)) or not math.isfinite(q0s) or q0s < 0:
            raise ConfigError(f"q0_spread: expected a finite number >= 0 [rad], got {q0s!r}")
        if self.duration is not None and (not math.isfinite(self.duration) or self.duration <= 0):
            raise ConfigError(f"duration: expected a number > 0 [s], got {self.duration!r}")
        check_choice("plant", self.plant, PLANTS, ConfigError)
        if self.Ts is not None and (not math.isfinite(self.Ts) or self.Ts <= 0):
            raise ConfigError(f"Ts: expected a number > 0 [s], got {self.Ts!r}")
        if self.n_sub is not None:
            check_int("n_sub", self.n_sub, 1, ConfigError)
        object.__setattr__(self, "noise_scale", parse_range("noise_scale", self.noise_scale, 0.0))
        eff = tuple((str(t), str(k), tuple(v) if isinstance(v, list) else v) for t, k, v in self.effects)
        object.__setattr__(self, "effects", eff)

    def effect_overrides(self) -> dict:
        """:attr:`effects` as ``{table: {key: value}}``."""
        out: dict = {}
        for table, key, value in self.effects:
            out.setdefault(table, {})[key] = list(value) if isinstance(value, tuple) else value
        return out

    @property
    def scenario_name(self) -> str:
        """The scenario actually run (``nominal``, or ``sine`` with a robot, when none is given)."""
        return self.scenario or ("nominal" if self.robot is None else "sine")


def draw_run(spec: SweepSpec, run: int, theta0, q0) -> tuple:
    """The parameters of run ``run``: ``(theta [payload, friction_scale, disturbance_scale], q0)``.

    Parameters
    ----------
    spec : SweepSpec
    run : int
        Run index, >= 0.
    theta0 : array-like, shape (3,)
        The scenario's own theta (its payload when ``spec.payload`` is None).
    q0 : array-like, shape (n,)
        The scenario's initial position [rad].

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``theta`` (3,) and the initial position (n,) [rad]; a function of ``(spec.seed, run)`` only.
    """
    rng = np.random.default_rng([spec.seed, run])
    u = rng.random(3 + len(q0))
    lo = np.array([spec.payload[0] if spec.payload else theta0[0], spec.friction_scale[0], spec.disturbance_scale[0]])
    hi = np.array([spec.payload[1] if spec.payload else theta0[0], spec.friction_scale[1], spec.disturbance_scale[1]])
    theta = lo + (hi - lo) * u[:3]
    q = np.asarray(q0, dtype=float) + spec.q0_spread * (2.0 * u[3:] - 1.0)
    return theta, q


# -- the worker side ---------------------------------------------------------------------------
#: Closed loops built in this process, by (controller, its registry entry, robot, scenario, duration).
_ROLLOUTS: dict = {}


def rollout_for(controller: str, spec: SweepSpec) -> BatchRollout:
    """The batch rollout of ``controller`` for the sweep ``spec`` (built once per process).

    Parameters
    ----------
    controller : str
        A controller preset.
    spec : SweepSpec

    Returns
    -------
    BatchRollout
        Compiled (or found in the compile cache) on first use in this process.
    """
    from fnnsmc_cg.presets import CONTROLLERS

    # keyed by the registry entry too: a name registered again with another builder is built again
    key = (controller, CONTROLLERS.get(controller), spec.robot, spec.scenario_name, spec.duration, spec.plant, spec.Ts,
           spec.n_sub, spec.effects, spec.params)
    if key not in _ROLLOUTS:
        from fnnsmc_cg.export import with_params, with_sample_time

        sc = with_effect_tables(get_scenario(spec.scenario_name, robot=spec.robot), spec.effect_overrides())
        ctrl = with_params(controller_for(controller, spec.robot if spec.robot is not None else sc.robot),
                           dict(spec.params).get(controller))
        if spec.plant == "mujoco":
            from fnnsmc_cg.sim.mujoco_plant import MujocoRollout  # MuJoCo (optional extra): only for that plant
            _ROLLOUTS[key] = MujocoRollout(with_sample_time(ctrl, spec.Ts), sc, duration=spec.duration, n_sub=spec.n_sub)
        else:
            _ROLLOUTS[key] = BatchRollout(with_sample_time(ctrl, spec.Ts), sc, duration=spec.duration, n_sub=spec.n_sub)
    return _ROLLOUTS[key]


def _columns(n: int) -> list:
    return [f"{name}[{j}]" for name in METRIC_NAMES for j in range(n)]


def run_block(controller: str, spec: SweepSpec, runs) -> list:
    """Simulate the runs ``runs`` of ``controller`` and return one row of values per run.

    Parameters
    ----------
    controller : str
    spec : SweepSpec
    runs : sequence of int
        Run indices.

    Returns
    -------
    list of list of float
        Per run: ``[payload, friction_scale, disturbance_scale, q0[0..n-1], diverged, max_abs_error,
        every metric per joint]`` (the CSV's columns after ``controller, seed, run``).  A run
        diverged (1.0) when a sample is not finite, a joint's error exceeds
        :data:`fnnsmc_cg.sim.simulate.DIVERGED_ERROR` or a torque :data:`~fnnsmc_cg.sim.simulate.DIVERGED_TORQUE`
        (the bounds of :func:`~fnnsmc_cg.sim.simulate.simulate`); its metrics are then ``inf``
        (unbounded, as :func:`~fnnsmc_cg.sim.metrics.compute_metrics` reports a diverged run).
    """
    ro = rollout_for(controller, spec)
    n = ro.ctrl.n
    draws = [draw_run(spec, r, ro.theta0, ro.scenario.q0) for r in runs]
    theta = np.array([d[0] for d in draws])
    x0 = np.array([np.r_[d[1], ro.scenario.qdot0] for d in draws])
    if ro.nt > 1:        # measurement noise: its own numbers and a drawn scale per run
        lo, hi = spec.noise_scale
        scale = [lo + (hi - lo) * float(np.random.default_rng([spec.seed, r, 1]).random()) for r in runs]
        res = ro.run(theta=theta, x0=x0, noise_keys=[(ro.effects.noise_seed, spec.seed, r) for r in runs],
                     noise_scale=scale)
    else:
        scale = None
        res = ro.run(theta=theta, x0=x0)
    rows, ok, tails = [], [], []
    with np.errstate(all="ignore"):       # a diverged run's inf/nan is reported, not an error
        for b in range(len(runs)):
            e = res.q_des - res.q[b]
            finite = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(res.tau[b])))
            max_err = float(np.max(np.abs(e))) if finite else math.inf
            diverged = not finite or max_err > DIVERGED_ERROR or float(np.max(np.abs(res.tau[b]))) > DIVERGED_TORQUE
            rows.append([*theta[b], *draws[b][1], *([] if scale is None else [scale[b]]), float(diverged), max_err])
            tails.append([math.inf] * (len(METRIC_NAMES) * n))
            if not diverged:
                ok.append(b)
    if ok:
        # every metric is per column: one call over the runs side by side (run b's joints are
        # columns b n .. b n + n - 1) gives each run's values, with NumPy's loops over all of them
        e = np.concatenate([res.q_des - res.q[b] for b in ok], axis=1)
        u = np.concatenate([res.tau[b] for b in ok], axis=1)
        m = metrics_from_signals(res.t, e, u, res.Ts)
        for i, b in enumerate(ok):
            tails[b] = [v for name in METRIC_NAMES for v in getattr(m, name)[i * n:(i + 1) * n]]
    rows = [r + t for r, t in zip(rows, tails)]
    return rows


# -- executors ---------------------------------------------------------------------------------
#: How long to wait for a dask scheduler given by address.
SCHEDULER_TIMEOUT = "10s"
#: Deadlines of the remote waits of a dask sweep [s] (the deadline rule, :mod:`symbolic.outputs`):
#: the connection to the scheduler (its own timeout plus this grace: a listener that accepts and never
#: answers), the first worker to join, and each block of runs (building and compiling on a worker
#: included).  Each ends in one line (ConfigError), never a hang.
CONNECT_GRACE = 5.0
WORKER_TIMEOUT = 30.0
BLOCK_TIMEOUT = 900.0


def _seconds(text) -> float:
    """``"10s"`` or a number -> seconds."""
    text = str(text).strip()
    return float(text[:-1]) if text.endswith("s") else float(text)


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0][:200]}" if text else type(err).__name__


def connect_client(distributed, address: str):
    """``distributed.Client(address)`` with a hard deadline (:data:`SCHEDULER_TIMEOUT` + :data:`CONNECT_GRACE`).

    The client is made in a daemon thread: a peer that accepts the connection but never answers,
    or answers with garbage (a frame length of 2^62 bytes), ends in one ConfigError line.

    Parameters
    ----------
    distributed : module
        ``dask.distributed``.
    address : str
        The scheduler (``tcp://host:8786``).

    Returns
    -------
    distributed.Client

    Raises
    ------
    ConfigError
        No dask scheduler answered at ``address`` within the deadline, or the connection failed.
    """
    box: dict = {}

    def make():
        try:
            box["client"] = distributed.Client(address, timeout=SCHEDULER_TIMEOUT)
        except BaseException as err:            # noqa: BLE001 - reported in the caller's thread, one line
            box["error"] = err

    deadline = _seconds(SCHEDULER_TIMEOUT) + CONNECT_GRACE
    thread = threading.Thread(target=make, name="fnnsmc-dask-connect", daemon=True)
    thread.start()
    thread.join(deadline)
    if thread.is_alive():
        raise ConfigError(f"scheduler: no dask scheduler answered at {address!r} within {deadline:g} s "
                          f"(something accepted the connection but did not speak the dask protocol)")
    if "error" in box:
        raise ConfigError(f"scheduler: cannot reach the dask scheduler {address!r} ({_first_line(box['error'])})")
    return box["client"]


class _Executors:
    """The Executor of a sweep: :meth:`connect` (the dask client, before any work, so an unreachable
    scheduler is reported at once), then ``with ... as ex`` (and its cleanup)."""

    def __init__(self, kind: str, workers: int, scheduler: str | None, client=None):
        self.kind, self.workers, self.scheduler = kind, workers, scheduler
        self.client = client
        self.own_client = client is None
        self.executor = None
        if kind == "local":
            self.description = "local, this process" if workers == 1 else f"local, {workers} processes"
        elif client is not None:
            self.description = "dask, the given client"
        elif scheduler:
            self.description = f"dask, scheduler {scheduler}"
        else:
            self.description = f"dask, LocalCluster of {workers} processes"

    def connect(self) -> None:
        if self.kind != "dask" or self.client is not None:
            return
        try:
            import distributed  # optional extra [distributed]: only for --executor dask
        except ImportError:
            raise ImportError("--executor dask needs dask.distributed: pip install 'dask[distributed]>=2024.1'") from None
        if self.scheduler:
            self.client = connect_client(distributed, self.scheduler)
        else:
            cluster = distributed.LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                               dashboard_address=None)
            self.client = distributed.Client(cluster)

    def wait_for_workers(self) -> None:
        """A dask sweep needs a worker: one must join within :data:`WORKER_TIMEOUT` (one line otherwise)."""
        if self.kind != "dask" or self.client is None:
            return
        try:
            self.client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
        except Exception as err:                # distributed raises TimeoutError (or OSError when the scheduler went away)
            raise ConfigError(f"scheduler: no dask worker joined {self.description} within {WORKER_TIMEOUT:g} s "
                              f"({_first_line(err)})") from None

    def result(self, fut, what: str):
        """``fut.result()``; for dask with the deadline :data:`BLOCK_TIMEOUT` (one line on expiry)."""
        if self.kind != "dask":
            return fut.result()
        try:
            return fut.result(timeout=BLOCK_TIMEOUT)
        except cf.TimeoutError:
            raise ConfigError(f"dask: {what} was not done within {BLOCK_TIMEOUT:g} s on {self.description} (are its "
                              f"workers reachable from the scheduler?)") from None

    def __enter__(self) -> cf.Executor:
        if self.kind == "local":
            if self.workers == 1:
                self.executor = cf.ThreadPoolExecutor(max_workers=1)
            else:
                # fork: the children inherit the closed loops built (and compiled) by the parent
                ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() \
                    else None
                self.executor = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                                       initializer=exit_with_parent, initargs=(os.getpid(),))
            return self.executor
        self.connect()
        self.executor = self.client.get_executor()
        return self.executor

    def close(self) -> None:
        if self.executor is not None and self.kind == "local":
            self.executor.shutdown(wait=True)
        if self.client is not None and self.own_client:
            cluster = self.client.cluster if self.scheduler is None else None
            self.client.close()
            if cluster is not None:
                cluster.close()
            self.client = None

    def __exit__(self, *exc):
        self.close()
        return False


@dataclass
class SweepResult:
    """What a sweep produced.

    Attributes
    ----------
    spec : SweepSpec
    table : dict
        ``{controller: {metric: {"q05": .., "q50": .., "q95": .., "max": ..} per joint, "diverged": k}}``.
    csv_path, json_path, plot_path : pathlib.Path or None
    elapsed : float
        Wall time [s] (building and compiling included).
    build_time : float
        Wall time of building / compiling the closed loops in this process [s].
    executor : str
        The executor that ran the blocks.
    """

    spec: SweepSpec
    table: dict
    csv_path: Path | None
    json_path: Path | None
    plot_path: Path | None
    elapsed: float
    build_time: float
    executor: str
    per_run_metrics: dict = field(default_factory=dict)


def _quantiles(v: np.ndarray) -> dict:
    # no interpolation: a diverged run's inf stays inf (inf - inf would give nan)
    q = np.nanquantile(v, QUANTILES, method="inverted_cdf") if v.size else np.full(len(QUANTILES), math.nan)
    return {"q05": float(q[0]), "q50": float(q[1]), "q95": float(q[2]), "max": float(q[3])}


def run_sweep(spec: SweepSpec, *, executor: str = "local", workers: int = 1, scheduler: str | None = None,
              client=None, out=None, progress: bool | None = None, plot: bool = True) -> SweepResult:
    """Run the sweep ``spec`` and write ``sweep.csv``, ``summary.json`` and ``sweep.png`` to ``out``.

    Parameters
    ----------
    spec : SweepSpec
    executor : {"local", "dask"}
    workers : int
        Processes (local) or LocalCluster workers (dask without ``scheduler``), >= 1.
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://host:8786``); dask only.
    client : distributed.Client, optional
        An existing dask client to use (dask only; not closed here).
    out : path-like, optional
        Output directory (created); None: nothing written.
    progress : bool, optional
        A tqdm bar on stderr (default: when stderr is a terminal).
    plot : bool
        Write ``sweep.png`` (matplotlib) when ``out`` is given.

    Returns
    -------
    SweepResult

    Raises
    ------
    ConfigError
        Unknown executor, ``workers < 1``, a scheduler for the local executor, an unreachable
        scheduler, or bad settings of the controllers / robot / scenario.
    CompilerError
        No working C compiler (a sweep in the VM would be silently slow).

    Notes
    -----
    The three files are one unit (:func:`symbolic.outputs.together`): they are written to
    temporary names and renamed into ``out`` at the end, so an interrupted or failed sweep leaves
    the previous sweep's files as they were and none of its own; an output name that cannot be
    written (a directory, a link) is refused before any run.
    """
    if out is not None:                   # before any work: a directory or a link where an output belongs
        for name in OUTPUT_NAMES:
            outputs.check_target(outputs.output_dir(out, "out", create=False) / name, "out")
    with outputs.together():              # sweep.csv, summary.json, sweep.png: all of them or none
        return _run_sweep(spec, executor=executor, workers=workers, scheduler=scheduler, client=client, out=out,
                          progress=progress, plot=plot)


def _run_sweep(spec: SweepSpec, *, executor, workers, scheduler, client, out, progress, plot) -> SweepResult:
    """The body of :func:`run_sweep` (inside its unit of outputs)."""
    t0 = time.perf_counter()
    if executor not in EXECUTORS:
        raise ConfigError(f"executor: expected one of {', '.join(EXECUTORS)}, got {executor!r}")
    workers = check_int("workers", workers, 1, ConfigError)
    if workers > MAX_WORKERS:
        raise ConfigError(f"workers: expected at most {MAX_WORKERS}, got {workers}")
    if scheduler is None and client is None:    # local processes or a LocalCluster: never more than cores or
        # blocks to run (the results do not change)
        workers = min(workers, os.cpu_count() or 1, len(spec.controllers) * -(-spec.runs // BLOCK))
    if (scheduler is not None or client is not None) and executor != "dask":
        raise ConfigError(f"scheduler: only with --executor dask, got the executor {executor!r}")
    pool = _Executors(executor, workers, scheduler, client)
    fh = bar = None
    files = contextlib.ExitStack()
    try:
        pool.connect()
        pool.wait_for_workers()
        # build (and compile) in this process: checks the settings before any worker starts, and
        # the forked local workers inherit the result
        rollouts = {c: rollout_for(c, spec) for c in spec.controllers}
        build_time = time.perf_counter() - t0
        first = next(iter(rollouts.values()))
        n = first.ctrl.n
        head = ["controller", "seed", "run", "payload", "friction_scale", "disturbance_scale",
                *[f"q0[{j}]" for j in range(n)], *(["noise_scale"] if first.nt > 1 else []), "diverged",
                "max_abs_error", *_columns(n)]
        # the columns kept in memory (a few floats per run) for the quantile table and the plot
        keep = {k: head.index(k) - 3 for k in ["payload", "diverged", "max_abs_error",
                                                *(f"{m}[{j}]" for m in TABLE_METRICS for j in range(n))]}
        kept = {c: {k: np.empty(spec.runs) for k in keep} for c in spec.controllers}
        out_dir = None if out is None else Path(out)
        if out_dir is not None:
            outputs.output_dir(out_dir, "out")
        csv_path = None if out_dir is None else out_dir / "sweep.csv"
        show = sys.stderr.isatty() if progress is None else progress
        from tqdm import tqdm  # progress bar: only imported for a sweep
        bar = tqdm(total=spec.runs * len(spec.controllers), disable=not show, unit="run", desc="sweep",
                   file=sys.stderr)
        blocks = iter([(c, list(range(a, min(a + BLOCK, spec.runs)))) for c in spec.controllers
                       for a in range(0, spec.runs, BLOCK)])
        fh = None if csv_path is None else files.enter_context(outputs.atomic_open(csv_path, "w", newline=""))
        writer = None if fh is None else csv.writer(fh)
        if writer:
            writer.writerow(head)
        with pool as ex:
            pending: deque = deque()
            for blk in blocks:   # a bounded window of blocks in flight: memory does not grow with N
                pending.append((blk, ex.submit(run_block, blk[0], spec, blk[1])))
                if len(pending) >= max(2, 3 * workers):
                    break
            while pending:
                (c, runs), fut = pending.popleft()
                rows = pool.result(fut, f"the block of runs {runs[0]}..{runs[-1]} of {c}")  # in submission order
                nxt = next(blocks, None)
                if nxt is not None:
                    pending.append((nxt, ex.submit(run_block, nxt[0], spec, nxt[1])))
                for r, row in zip(runs, rows):
                    for k, i in keep.items():
                        kept[c][k][r] = row[i]
                    if writer:
                        writer.writerow([c, spec.seed, r, *(repr(float(v)) for v in row)])
                bar.update(len(runs))
    finally:
        pool.close()
        if bar is not None:
            bar.close()
        files.close()               # the CSV's temporary file: renamed with the others at the end, or removed
    table = {}
    for c in spec.controllers:
        k = kept[c]
        table[c] = {"diverged": int(k["diverged"].sum()),
                    **{f"{m}[{j}]": _quantiles(k[f"{m}[{j}]"]) for m in TABLE_METRICS for j in range(n)}}
    elapsed = time.perf_counter() - t0
    result = SweepResult(spec=spec, table=table, csv_path=csv_path, json_path=None, plot_path=None,
                         elapsed=elapsed, build_time=build_time, executor=pool.description,
                         per_run_metrics=kept)
    if out_dir is not None:
        doc = {"settings": {**asdict(spec), "scenario": spec.scenario_name, "executor": executor,
                            "workers": workers, "scheduler": scheduler, "block": BLOCK,
                            "rng": "numpy.random.default_rng([seed, run])",
                            "payload_meaning": ("kg added to each link (Section IV.B)" if first.scenario.robot is None
                                                else "kg point mass at the flange"),
                            "diverged_error": DIVERGED_ERROR, "diverged_torque": DIVERGED_TORQUE},
               "samples_per_run": first.N, "Ts": first.Ts, "elapsed_s": elapsed, "build_s": build_time,
               "quantiles": table}
        result.json_path = write_json(out_dir / "summary.json", doc) or out_dir / "summary.json"
        if plot:
            result.plot_path = plot_sweep(result, out_dir / "sweep.png")
    return result


def quantile_table(result: SweepResult) -> str:
    """The quantile table as Markdown: one row per controller, metric and joint.

    Parameters
    ----------
    result : SweepResult

    Returns
    -------
    str
        Columns controller, metric, q05, median, q95, max, diverged runs; no trailing newline.
    """
    lines = [f"| controller | metric | 5 % | median | 95 % | max | diverged / {result.spec.runs} |",
             "|---|---|---|---|---|---|---|"]
    for c, tab in result.table.items():
        for key, q in tab.items():
            if key == "diverged":
                continue
            lines.append(f"| {c} | {key} | {q['q05']:.4g} | {q['q50']:.4g} | {q['q95']:.4g} | {q['max']:.4g} | "
                         f"{tab['diverged']} |")
    return "\n".join(lines)


def plot_sweep(result: SweepResult, path=None, fig=None):
    """The RMS tracking error per joint of every run against the payload (when the payload
    varies), else its box plot per controller (whiskers at 5 % and 95 %), log scale.

    Parameters
    ----------
    result : SweepResult
    path : path-like, optional
        Write a PNG there (:func:`fnnsmc_cg.report.plots.save_png`) and return the path; else return the Figure.
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    pathlib.Path or matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure  # matplotlib: only for the sweep's figure

    from fnnsmc_cg.report.plots import save_png
    kept = result.per_run_metrics
    ctrls = list(kept)
    n = sum(1 for k in next(iter(kept.values())) if k.startswith("rms_error["))
    spec = result.spec
    vs_payload = spec.payload is not None and spec.payload[1] > spec.payload[0]
    fig = fig or Figure(figsize=(4.2 * n, 3.4), layout="constrained")
    for j in range(n):
        ax = fig.add_subplot(1, n, j + 1)
        if vs_payload:
            for c in ctrls:
                y = kept[c][f"rms_error[{j}]"]
                ok = np.isfinite(y)
                ax.plot(kept[c]["payload"][ok], y[ok], ".", ms=3, alpha=0.6, label=c)
            ax.set_xlabel("payload [kg]")
            ax.legend(fontsize="small")
        else:
            data = [kept[c][f"rms_error[{j}]"] for c in ctrls]
            ax.boxplot([d[np.isfinite(d)] for d in data], whis=(5, 95))
            ax.set_xticks(range(1, len(ctrls) + 1), ctrls)
        finite = np.concatenate([kept[c][f"rms_error[{j}]"] for c in ctrls])
        if np.any(np.isfinite(finite) & (finite > 0)):
            ax.set_yscale("log")
        else:                       # every run diverged (or none moved): a result, said on the axes
            ax.text(0.5, 0.5, "no finite RMS error > 0:\nevery run diverged", transform=ax.transAxes,
                    ha="center", va="center")
        ax.set_title(f"joint {j + 1}: RMS error, {spec.runs} runs")
        ax.set_ylabel("RMS error [rad]")
    if path is None:
        return fig
    return save_png(fig, path)
