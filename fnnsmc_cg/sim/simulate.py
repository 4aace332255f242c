"""Closed-loop simulation of one controller in one scenario (Section IV, Figs. 4, 6, 7).

Convention (the shared spec; :mod:`symbolic.control.closed_loop`): ``t_k = k Ts``, ``k = 0..N-1``,
``N = round(duration / Ts)``; at ``t_k`` the controller step gives ``tau_k`` from ``q_k, qdot_k``
and the reference at ``t_k``; the plant then runs ``n_sub`` classic RK4 sub-steps over
``[t_k, t_k + Ts]`` with ``tau_k`` held and ``De`` evaluated at the stage times.

Backends
--------
``"c"`` (default)
    The closed-loop sample (with the reference as one more output, common subexpressions merged)
    generated as C and called by a C loop over a chunk of samples
    (:class:`codegen.rollout.CompiledLoop`, compiled and cached by
    :func:`codegen.compile.compile_library`): the plant state and the recorded outputs are written
    straight into the recorded arrays, the controller state ping-pongs in two buffers, once per
    chunk.  If the compiler is missing or fails (:class:`symbolic.errors.CompilerError`), a
    ``RuntimeWarning`` naming the reason is issued and the run falls back to ``"vm"``
    (``SimulationResult.backend`` then says ``"vm"``).
``"vm"``
    The sample ``mapaccum``'ed over a chunk of samples and wrapped so that it returns only what is
    recorded (plant state, torque, log, reference: not the controller state at every sample)
    (:func:`chunk_function`), evaluated by the CasADi virtual machine.  It computes the same
    operations in the same order as ``"c"``: the two agree bit for bit (a test checks it).
``"numpy"``
    :mod:`fnnsmc_cg.sim.numpy_ref`: an independent NumPy implementation (of the kinds registered with
    a NumPy twin, ``fnnsmc_cg.presets.NUMPY_KINDS``: PID and FNN-SMC), run chunk by chunk like the others.

The built chunk Function (for ``"c"``: the compiled and loaded loop) is kept per process for each
controller, scenario (its dynamics, not its duration or initial state), plant, ``n_sub``, chunk
and compile environment (:data:`MEMO_SIZE` entries, :func:`clear_memo`), so a repeated call
builds, hashes and loads nothing.

Divergence
----------
Every backend checks each chunk: the run stops at the first sample ``k`` whose ``q``, ``qdot``,
torque or log is not finite (``reason "non-finite"``) or whose ``|e_i| > error_bound`` or
``|tau_i| > torque_bound`` (``"bound"``; :data:`DIVERGED_ERROR`, :data:`DIVERGED_TORQUE`), and
``SimulationResult.diverged`` records ``{"t": t_k, "reason": ..., "signal": ...}``; the recorded
samples are ``0 .. k-1``.  The NumPy loop is stopped before it evaluates a non-finite state.
:func:`fnnsmc_cg.sim.metrics.compute_metrics` reports a diverged run as unbounded (``inf``, never
settled); ``fnnsmc-cg simulate`` (:mod:`fnnsmc_cg.cli.simulate`, the command's options and handler)
prints it, writes ``"diverged"`` in the JSON and the CSV up to there, and exits with
:data:`EXIT_DIVERGED` (3).

Sensing, actuation, model error, joint limits
---------------------------------------------
The scenario's ``[sensing]``, ``[actuation]``, ``[model_error]`` and ``[limits]`` tables (or the
``sensing=``, ``actuation=``, ``model_error=``, ``limits=`` arguments; :mod:`fnnsmc_cg.sim.effects`)
put encoders, seeded position noise, measurement delay, a velocity estimator, actuator
quantisation, delay and lag, hard stops and a mismatched plant into the loop.  The effects are part
of the closed-loop sample (:mod:`symbolic.control.sensing`: the compiled loop and the VM evaluate
the same graph, bit for bit); their memory (delay buffers, the actuator lag) follows the
controller state in the loop state, and the noise numbers, drawn before the loop from the seed in
blocks of :data:`symbolic.control.sensing.NOISE_BLOCK` samples, are rows of the sample's time input,
so every backend and every chunk length sees the same numbers.  The velocity estimator is part of
the controller (its state in the controller state), so a bundle of that controller runs it too.
With every effect off the sample is the one without effects.  Every run reports the joints that
left their position or speed limits (the robot description's, or ``[limits]``):
``SimulationResult.limit_violations``; ``fnnsmc-cg simulate`` then exits with :data:`EXIT_LIMITS` (5).

Memory
------
A logged run keeps ``x`` (2n), ``tau`` (n), the log (n_log), the reference (2n) and ``t`` per
sample: ``8 (5n + n_log + 1)`` bytes (184 for the paper FNN-SMC, n = 2, n_log = 12; tracemalloc
measures 193 over 60 s), with no copy at the end.  ``log=False`` keeps one chunk and the metric
sums: memory independent of the duration (tracemalloc peak 3.2 MB for 60 s and for 600 s with
backend ``"c"``: its chunk is 10,000 samples; 0.33 MB with the VM's 1000).
"""
from __future__ import annotations

import csv
import dataclasses
import math
import os
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from collections import OrderedDict
from typing import Callable

import casadi as ca
import numpy as np

from codegen.compile import CACHE_ENV, CC_ENV, CFLAGS_ENV
from codegen.rollout import CompiledLoop
from symbolic import outputs
from symbolic.control.closed_loop import closed_loop_sample
from symbolic.control.sensing import LoopEffects, noise_into, noise_rows
from symbolic.control.controller import Controller
from symbolic.errors import CompilerError, ConfigError, check_choice, check_duration, check_int, check_model
from symbolic.model.robot import RobotModel

from fnnsmc_cg.sim import numpy_ref
from fnnsmc_cg.sim.effects import joint_limits, loop_effects, scenario_controller
from fnnsmc_cg.sim.metrics import METRIC_NAMES, LimitWatch, MetricsStream
from fnnsmc_cg.presets import get_controller, numpy_controller
from fnnsmc_cg.scenarios import Scenario, get_scenario

__all__ = [
    "BACKENDS",
    "DEFAULT_N_SUB",
    "DEFAULT_CHUNK",
    "C_CHUNK",
    "MAX_SAMPLES",
    "DIVERGED_ERROR",
    "DIVERGED_TORQUE",
    "EXIT_DIVERGED",
    "EXIT_LIMITS",
    "MEMO_SIZE",
    "clear_memo",
    "forget_noise",
    "SimulationResult",
    "simulate",
    "chunk_function",
    "resolve_controller",
    "metrics_table",
    "RunSpec",
    "FunctionRunner",
    "drive",
    "chunk_for",
    "sample_for",
]

BACKENDS = ("c", "vm", "numpy")
#: RK4 sub-steps per sample.  Chosen by ``python -m bench.bench_simulate --convergence`` (docs/assumptions.md, row 33):
#: at Ts = 1 ms on the nominal scenario, max ``|q(n_sub) - q(8)|`` over 10 s is 1.4e-6 rad for PID
#: with n_sub = 1 (7.5e-7 with 2, 2.8e-7 with 4) and about 1e-5 rad for the FNN-SMC: the sign friction's
#: discontinuity limits RK4 to first order (without friction n_sub = 1 is already within 1.2e-11
#: rad), so more sub-steps buy little, and 1e-5 rad is 1000 times below the 0.01 rad settling band.
DEFAULT_N_SUB = 1
#: Samples per call of the VM and NumPy backends: 1000 (1 s at Ts = 1 ms); the run goes chunk by
#: chunk (progress and the divergence check per chunk) and the last chunk is padded and cut.
DEFAULT_CHUNK = 1000
#: Samples per call of the compiled loop: 10,000 (10 s at Ts = 1 ms).  The compiled code does not
#: depend on the run length or the chunk (a loop), so one library serves every duration.  Each chunk
#: costs about 0.1 ms of Python (argument checks, the divergence check) on this 2-core machine: at
#: 1000 samples that was a fifth of a compiled 10 s run (measured: 15.7 vs 12.4 ms of loop, chunk
#: 1000 vs 10,000).  (A VM chunk of 10,000 would take 2.5 s to build: hence two defaults.)
C_CHUNK = 10_000
#: Longest run [samples]: the recorded signals take ``8 (5n + n_log + 1)`` bytes per sample
#: (184 for the paper FNN-SMC: 1.8 GB at 1e7; module docstring).
MAX_SAMPLES = 10_000_000
#: Divergence bound on the tracking error ``|e_i|`` [rad] (m for a prismatic joint): 10 rad is
#: more than 1.5 turns, 15 times the largest error of any run of ``fnnsmc-cg paper`` (0.67 rad,
#: PID with the payload); no controller here comes back from it.
DIVERGED_ERROR = 10.0
#: Divergence bound on the torque ``|tau_i|`` [N m]: 1e6 N m, about 1000 times the largest torque
#: of any run of ``fnnsmc-cg paper`` (869 N m, PID's first sample).
DIVERGED_TORQUE = 1e6
#: Exit code of ``fnnsmc-cg simulate`` for a run that diverged (0: finished, 2: bad input).
EXIT_DIVERGED = 3
#: Exit code of ``fnnsmc-cg simulate`` for a run that finished (did not diverge) but left a joint's
#: position or speed limits (``SimulationResult.limit_violations``); divergence (3) takes precedence.
EXIT_LIMITS = 5  # 4 is EXIT_UNVERIFIED (fnnsmc_cg.loop_checks: check --strict, codegen --require-verified)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Recorded closed-loop run.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times ``t_k = k Ts`` [s].
    q, qdot : numpy.ndarray, shape (N, n)
        Joint positions [rad] and velocities [rad/s] at ``t_k`` (before the step).
    q_des, qdot_des : numpy.ndarray, shape (N, n)
        Reference at ``t_k`` [rad], [rad/s].
    tau : numpy.ndarray, shape (N, n)
        Torque ``tau_k`` held over ``[t_k, t_k + Ts]`` [N m].
    log : numpy.ndarray, shape (N, n_log)
        The controller's log at each sample (columns ``log_names``).
    log_names : tuple of str
    x_final : numpy.ndarray, shape (2n,)
        Plant state ``[q; qdot]`` at ``t_N = N Ts``.
    controller : str
        Controller name.
    scenario : str
        Scenario name.
    backend : str
        The backend that actually ran (``"vm"`` after a compiler fallback).
    Ts : float
        Sample time [s].
    n_sub : int
        RK4 sub-steps per sample.
    state_final : numpy.ndarray, shape (n_state,)
        Controller state after the last step (of the last recorded sample when it diverged).
    elapsed : float
        Wall time of the whole call [s] (building and compiling included).
    loop_time : float
        Wall time of the sample loop alone [s] (the compiled / VM / NumPy evaluation).
    diverged : dict or None
        None for a run that stayed finite and within the bounds.  Else ``{"t": t_k [s], "reason":
        "non-finite" | "bound", "signal": name}``: the first sample ``k`` whose ``q``, ``qdot``,
        ``tau`` or log value is not finite, or whose ``|e_i|`` or ``|tau_i|`` exceeds the bound
        (:data:`DIVERGED_ERROR`, :data:`DIVERGED_TORQUE`), and which signal did it; the run stops
        there, the arrays hold the samples ``0 .. k-1`` and ``x_final`` is ``x_k``.
    logged : bool
        False for a metrics-only run (``log=False``): the arrays are empty (0 rows).
    samples : int or None
        Samples simulated (``t.size`` when logged).
    streamed : dict
        With ``log=False``: ``{None: Metrics of the whole run, (t_a, t_b): Metrics, ...}``.
    limit_violations : tuple of dict
        One entry per joint and limit (``q_min``, ``q_max``, ``qdot_max``) the run left
        (:class:`fnnsmc_cg.sim.metrics.LimitWatch`): ``{"joint": name, "index": i (0-based),
        "limit": kind, "bound": value, "t": first time [s], "value": value then, "peak": the
        farthest value, "t_peak": its time}``; empty when the run stayed inside (or the robot has none).
    effects : dict
        The sensing, actuation and hard-stop effects that were on (``LoopEffects.describe``), the
        velocity estimator and the model error; empty for the ideal loop.
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    q_des: np.ndarray
    qdot_des: np.ndarray
    tau: np.ndarray
    log: np.ndarray
    log_names: tuple
    x_final: np.ndarray
    controller: str
    scenario: str
    backend: str
    Ts: float
    n_sub: int
    state_final: np.ndarray = field(default_factory=lambda: np.zeros(0))
    elapsed: float = float("nan")
    loop_time: float = float("nan")
    diverged: dict | None = None
    logged: bool = True
    samples: int | None = None
    streamed: dict = field(default_factory=dict)
    limit_violations: tuple = ()
    effects: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples simulated (recorded or, with ``log=False``, only streamed).

        Returns
        -------
        int
            ``samples`` when set, else ``t.size``.
        """
        return self.t.size if self.samples is None else self.samples

    @property
    def n(self) -> int:
        """Number of joints.

        Returns
        -------
        int
            ``n``, the second dimension of ``q``.
        """
        return self.q.shape[1]

    @property
    def e(self) -> np.ndarray:
        """Tracking error ``e = q_des - q`` (eq. 12), shape (N, n) [rad].

        Returns
        -------
        numpy.ndarray, shape (N, n)
            ``q_des - q`` at every sample [rad] (a new array).
        """
        return self.q_des - self.q

    @property
    def duration(self) -> float:
        """``N Ts`` [s].

        Returns
        -------
        float
            Length of the simulated run, ``N Ts`` [s] (up to the divergence, if it diverged).
        """
        return self.n_samples * self.Ts

    def signal(self, name: str) -> np.ndarray:
        """The log column ``name`` (e.g. ``"V"``, ``"W_norm"``, ``"s[0]"``), shape (N,).

        Parameters
        ----------
        name : str
            One of ``log_names``.

        Returns
        -------
        numpy.ndarray, shape (N,)
            That column of ``log`` (a view), in the unit of the logged quantity.

        Raises
        ------
        ConfigError
            No such log entry (the message lists the names).
        """
        try:
            return self.log[:, self.log_names.index(name)]
        except ValueError:
            raise ConfigError(f"name: expected one of the log names {', '.join(self.log_names) or '(none)'}, "
                              f"got {name!r}") from None

    def columns(self) -> dict:
        """Every recorded signal as a named column of length N (for CSV).

        Returns
        -------
        dict of str to numpy.ndarray
            ``"t"`` [s], then ``q[i]`` [rad], ``qdot[i]`` [rad/s], ``q_des[i]`` [rad],
            ``qdot_des[i]`` [rad/s], ``e[i]`` [rad], ``tau[i]`` [N m] per joint ``i``, then every log
            column whose name is not already taken; each of shape (N,).
        """
        cols = {"t": self.t}
        for label, arr in (("q", self.q), ("qdot", self.qdot), ("q_des", self.q_des), ("qdot_des", self.qdot_des),
                           ("e", self.e), ("tau", self.tau)):
            for i in range(self.n):
                cols[f"{label}[{i}]"] = arr[:, i]
        for j, name in enumerate(self.log_names):
            if name not in cols:
                cols[name] = self.log[:, j]
        return cols

    def write_csv(self, path) -> Path:
        """Write :meth:`columns` as CSV (header row, one row per sample).

        Parameters
        ----------
        path : str or os.PathLike
            The CSV file to (over)write by the rule of :mod:`symbolic.outputs` (atomic; a link is
            refused; ``"-"`` is standard output).

        Returns
        -------
        pathlib.Path
            ``path``, as a Path.
        """
        cols = self.columns()
        with outputs.atomic_open(path, "w", newline="") as fh:     # temporary name, then rename; "-": stdout
            w = csv.writer(fh)
            w.writerow(list(cols))
            for row in np.column_stack(list(cols.values())):
                w.writerow([repr(float(v)) for v in row])
        return path if outputs.is_stdout(path) else Path(path)


#: The presets resolved by name in this process: (name, Ts, registry entry) -> Controller.
_PRESETS: dict = {}


def resolve_controller(controller, Ts: float | None = None) -> Controller:
    """A Controller as given, or the preset of that name (``fnnsmc_cg.presets.get_controller``).

    Parameters
    ----------
    controller : Controller or str
        A built controller (returned unchanged) or a preset name (a controller of
        :data:`fnnsmc_cg.presets.CONTROLLERS`: ``"pid"``, ``"af"``, ``"fnnsmc"``, ``"smc"``, ``"ct"``, ...).
    Ts : float, optional
        Sample time [s] for a preset (default: the preset's own); ignored for a Controller.

    Returns
    -------
    Controller
        The controller to simulate (a preset is built once per process and then reused).

    Raises
    ------
    ConfigError
        ``controller`` is neither a Controller nor a str, or (from ``get_controller``) an unknown
        preset name or a bad ``Ts``.
    """
    if isinstance(controller, Controller):
        return controller
    if isinstance(controller, str):
        # a preset is built once per process (a Controller is immutable), so that a repeated call
        # by name finds its chunk Function in the memo (keyed by the Controller)
        from fnnsmc_cg.presets import CONTROLLERS

        # keyed by the registry entry too: a name registered again with another builder is built again
        key = (controller, Ts, CONTROLLERS.get(controller))
        if key not in _PRESETS:
            _PRESETS[key] = get_controller(controller) if Ts is None else get_controller(controller, Ts=Ts)
        return _PRESETS[key]
    raise ConfigError(f"controller: expected a Controller or a preset name, got {type(controller).__name__}")


def chunk_function(sample: ca.Function, reference: ca.Function, K: int, name: str) -> ca.Function:
    """``K`` samples in one Function that returns only what is recorded.

    Parameters
    ----------
    sample : casadi.Function
        ``(t, x, state[, params]) -> (x_next, state_next, tau, log)``
        (:func:`symbolic.control.closed_loop.closed_loop_sample`).
    reference : casadi.Function
        ``(t) -> (q_des, qdot_des, qddot_des)``.
    K : int
        Samples per call.
    name : str
        Name of the Function (and of the compiled library).

    Returns
    -------
    casadi.Function
        ``name: (t[1xK], x0, state0, k_state[, params]) -> (X[2n x K], state_out, tau[n x K],
        log[n_log x K], ref[2n x K])`` (``params`` when the sample has it, the same at every sample) with ``X = [x_1 .. x_K]``, ``state_out`` the controller state after sample
        ``k_state`` (0-based, so ``K - 1`` gives the state after the chunk) and
        ``ref = [q_des; qdot_des]`` at the ``t`` row.
    """
    acc = sample.mapaccum(f"{name}_acc", K, [1, 2], [0, 1])
    t = ca.MX.sym("t", sample.size1_in(0), K)      # the time, or the time and the noise numbers
    x0 = ca.MX.sym("x0", sample.size_in(1))
    s0 = ca.MX.sym("state0", sample.size_in(2))
    k_state = ca.MX.sym("k_state")
    ins, names = [t, x0, s0, k_state], ["t", "x0", "state0", "k_state"]
    if sample.n_in() == 4:                   # the controller's run-time parameters, held over the chunk
        p = ca.MX.sym("params", sample.size_in(3))
        X, S, tau, log = acc(t, x0, s0, ca.repmat(p, 1, K))
        ins, names = ins + [p], names + ["params"]
    else:
        X, S, tau, log = acc(t, x0, s0)
    q_des, qdot_des, _ = reference.map(K)(t if sample.size1_in(0) == 1 else t[0, :])
    s_out = S[:, k_state] if sample.size_in(2)[0] > 0 else s0
    return ca.Function(name, ins, [X, s_out, tau, log, ca.vertcat(q_des, qdot_des)],
                       names, ["X", "state_out", "tau", "log", "ref"])


@dataclass(frozen=True)
class RunSpec:
    """A checked simulation request: what every backend needs."""

    ctrl: Controller
    sc: Scenario
    Ts: float
    N: int
    n_sub: int
    chunk: int
    progress: Callable[[int, int], None] | None
    t_start: float
    log: bool = True
    windows: tuple = (None,)
    error_bound: float = DIVERGED_ERROR
    torque_bound: float = DIVERGED_TORQUE
    params: np.ndarray | None = None
    effects: LoopEffects | None = None
    limits: tuple | None = None
    info: dict = field(default_factory=dict)
    base_ctrl: Controller | None = None

    @property
    def nt(self) -> int:
        """Rows of the sample's per-sample input: the time, and the noise numbers when there is noise."""
        return 1 if self.effects is None else 1 + self.effects.n_noise

    @property
    def n_loop_state(self) -> int:
        """The loop's state: the controller's, then the effects' (delay buffers, actuator lag)."""
        return self.ctrl.n_state + (0 if self.effects is None else self.effects.n_aux)

    def loop_state0(self) -> np.ndarray:
        """The loop's initial state: the controller's ``x0``, then the effects' (``LoopEffects.initial_aux``)."""
        x0 = np.array(self.ctrl.x0, dtype=float)
        if self.effects is None:
            return x0
        return np.concatenate([x0, self.effects.initial_aux(self.sc.q0, self.sc.qdot0)])

    def fill_t(self, t: np.ndarray, a: int) -> None:
        """The per-sample input of samples ``a .. a + K - 1``: the times, then the noise numbers.

        Parameters
        ----------
        t : numpy.ndarray, shape (K,) or (K, nt)
            Written in place: the times [s] (and, with noise, the standard normal numbers).
        a : int
            The first sample of the chunk.
        """
        K = t.shape[0]
        if t.ndim == 1:
            t[:] = np.arange(a, a + K) * self.Ts
            return t
        t[:, 0] = np.arange(a, a + K) * self.Ts
        noise_into(t[:, 1:], self.effects.noise_seed, a)
        return t


#: The plants of the scenarios simulated in this process (for their limits and effects), by scenario key.
_PLANTS: "OrderedDict[tuple, RobotModel]" = OrderedDict()
#: The controllers wrapped in a velocity estimator in this process: (controller, kind, constant) -> Controller.
_WRAPPED: dict = {}


def _plant_of(sc: Scenario) -> RobotModel:
    """``sc.plant()``, built once per process and scenario key (limits and effects need it before the memo)."""
    key = _scenario_key(sc)
    with _MEMO_LOCK:
        hit = _PLANTS.get(key)
    if hit is None:
        hit = sc.plant()
        with _MEMO_LOCK:
            _PLANTS[key] = hit
            while len(_PLANTS) > MEMO_SIZE:
                _PLANTS.popitem(last=False)
    return hit


def _estimator_for(ctrl: Controller, sc: Scenario) -> tuple:
    """``(controller behind the scenario's velocity estimator, the estimator as data or None)``."""
    se = sc.sensing
    if se is None or se.velocity == "exact":
        return ctrl, None
    key = (ctrl, se.velocity, se.estimator_constant)
    with _MEMO_LOCK:
        wrapped = _WRAPPED.get(key)
    if wrapped is None:
        wrapped = scenario_controller(ctrl, sc)
        with _MEMO_LOCK:
            _WRAPPED[key] = wrapped
    c = se.estimator_constant
    return wrapped, {"kind": se.velocity, **({} if c is None else
                                             {"T_v" if se.velocity == "filter" else "omega_v": c})}


def _with_effect_overrides(sc: Scenario, **tables) -> Scenario:
    """``sc`` with the effect settings given to :func:`simulate` (a settings object or a mapping of its keys)."""
    from fnnsmc_cg.sim.effects import effects_from_dict

    changes = {}
    for key, value in tables.items():
        if value is None:
            continue
        if isinstance(value, dict):
            value = effects_from_dict({key: value}, sc.n)[key]
        changes[key] = value
    return dataclasses.replace(sc, **changes) if changes else sc


def _bound(name: str, value, default: float) -> float:
    """A divergence bound: a number > 0 (``inf`` switches the check off); None gives ``default``."""
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value) or value <= 0:
        raise ConfigError(f"{name}: expected a number > 0 (inf: no bound), got {value!r}")
    return float(value)


def _windows(windows) -> tuple:
    """``(None, *windows)``: the whole run first, then each ``(t_a, t_b or None)`` as floats."""
    out = [None]
    for w in windows or ():
        if not isinstance(w, (tuple, list)) or len(w) != 2 or isinstance(w[0], bool) \
                or not isinstance(w[0], (int, float)) or not (w[1] is None or isinstance(w[1], (int, float))):
            raise ConfigError(f"windows: expected (t_start, t_end or None) pairs, got {w!r}")
        key = (float(w[0]), None if w[1] is None else float(w[1]))
        if key not in out:
            out.append(key)
    return tuple(out)


def simulate(controller, scenario, *, backend: str = "c", duration: float | None = None, n_sub: int | None = None,
             plant: RobotModel | None = None, progress: Callable[[int, int], None] | None = None,
             chunk: int | None = None, log: bool = True, windows=(), error_bound: float | None = None,
             torque_bound: float | None = None, params=None, run_with=None, sensing=None, actuation=None,
             model_error=None, limits=None) -> SimulationResult:
    """Simulate the sampled closed loop of ``controller`` in ``scenario``.

    Checks the arguments and hands the run to the backend's function (:data:`_BACKEND_RUNS`).
    The run stops at the first sample that is not finite or beyond a divergence bound
    (``SimulationResult.diverged``, module docstring).

    Parameters
    ----------
    controller : Controller or str
        A built controller or a preset name (a controller of :data:`fnnsmc_cg.presets.CONTROLLERS`:
        ``"pid"``, ``"af"``, ``"fnnsmc"``, ``"smc"``, ``"ct"``, ...).
    scenario : Scenario or str
        A Scenario, a name (``"nominal"``, ``"payload"``, ``"disturbance"``) or a TOML path.
    backend : {"c", "vm", "numpy"}
        See the module docstring.
    duration : float, optional
        [s], > 0; default the scenario's.  ``N = round(duration / Ts)`` samples.
    n_sub : int, optional
        RK4 sub-steps per sample, >= 1; default :data:`DEFAULT_N_SUB`.
    plant : RobotModel, optional
        The simulated arm; default ``scenario.plant()`` (the paper arm with the scenario's
        payload and friction).  Not supported by the ``"numpy"`` backend.
    progress : callable, optional
        ``progress(done, total)`` after each chunk of samples.
    chunk : int, optional
        Samples per call (default :data:`C_CHUNK` for ``"c"``, :data:`DEFAULT_CHUNK` otherwise).
    log : bool
        True (default): record every sample.  False: the metrics-only mode: nothing is recorded,
        the metrics are computed chunk by chunk (:class:`fnnsmc_cg.sim.metrics.MetricsStream`) in
        memory that does not grow with the run; :func:`fnnsmc_cg.sim.metrics.compute_metrics` then
        returns them for the whole run and for each of ``windows``.
    windows : sequence of (float, float or None)
        With ``log=False``: the windows ``(t_a, t_b)`` [s] to stream metrics for besides the whole run.
    error_bound : float, optional
        Divergence bound on ``|e_i|`` [rad] (default :data:`DIVERGED_ERROR`; ``inf``: none).
    torque_bound : float, optional
        Divergence bound on ``|tau_i|`` [N m] (default :data:`DIVERGED_TORQUE`; ``inf``: none).
    params : array_like, shape (n_params,), optional
        The controller's run-time parameters by ``controller.param_names`` (build them with
        ``controller.param_vector(Kp=...)``), checked by ``controller.check_params``; the sample
        time is their ``"Ts"``.  Default None: ``controller.p0``, baked into the compiled code.
        Given, they are an input of the compiled chunk, so every further parameter set runs on
        the same library (compiles nothing).  With a velocity estimator, the parameters of the
        controller alone (its estimator's ``T_v`` / ``omega_v`` are appended) or of the wrapped one.
    sensing, actuation, model_error, limits : optional
        Override the scenario's ``[sensing]``, ``[actuation]``, ``[model_error]``, ``[limits]``
        (:mod:`fnnsmc_cg.sim.effects`: ``Sensing``, ``Actuation``, ``ModelErrorSpec``,
        ``JointLimits``, or a mapping of the table's keys).  They run inside the compiled loop and
        the VM (:mod:`symbolic.control.sensing`); the velocity estimator runs inside the controller
        step (:func:`symbolic.control.estimator.with_velocity_estimator`); the ``"numpy"`` backend
        writes them out in NumPy around its twins and refuses only ``model_error``.
    run_with : callable, optional
        ``run_with(run, plant) -> SimulationResult`` replaces the backend's function on the checked
        request (a :class:`RunSpec`): another plant closes the loop (MuJoCo:
        :func:`fnnsmc_cg.sim.mujoco_plant.simulate`).  Default None: the backend's own.

    Returns
    -------
    SimulationResult
        The recorded run: ``N`` samples of ``q``, ``qdot``, ``q_des``, ``qdot_des`` [rad], [rad/s],
        ``tau`` [N m] and the controller log (fewer if it diverged; none with ``log=False``), the
        final states, ``diverged`` and the backend that actually ran.

    Raises
    ------
    ConfigError
        Unknown backend / controller / scenario, bad duration, n_sub, bounds or windows, a
        controller the numpy backend does not implement, a plant given to the numpy backend.
    ModelError
        ``plant`` is not a RobotModel with the controller's number of joints.
    """
    t_start = time.perf_counter()
    check_choice("backend", backend, BACKENDS, ConfigError)
    ctrl = resolve_controller(controller)
    sc = _with_effect_overrides(get_scenario(scenario), sensing=sensing, actuation=actuation,
                                model_error=model_error, limits=limits)
    if duration is not None:
        sc = sc.with_duration(check_duration("duration", duration))
    n_sub = DEFAULT_N_SUB if n_sub is None else check_int("n_sub", n_sub, 1, ConfigError)
    chunk = (C_CHUNK if backend == "c" else DEFAULT_CHUNK) if chunk is None else check_int("chunk", chunk, 1,
                                                                                      ConfigError)
    if not isinstance(log, bool):
        raise ConfigError(f"log: expected True or False, got {log!r}")
    if windows and log:
        raise ConfigError("windows: only for the metrics-only mode (log=False); with log=True pass the window "
                          "to compute_metrics")
    base_ctrl = ctrl
    ctrl, est = _estimator_for(ctrl, sc)
    Ts = ctrl.Ts
    p = None
    if params is not None and est is not None and np.size(params) == ctrl.n_params - 1:
        params = np.concatenate([np.ravel(np.asarray(params, dtype=float)), ctrl.p0[-1:]])
    if params is not None:
        if not ctrl.has_params:
            raise ConfigError(f"params: the controller {ctrl.name!r} has no run-time parameters")
        p = ctrl.check_params(params)
        if "Ts" in ctrl.param_names:
            Ts = float(p[ctrl.param_index("Ts")])
    check_duration("duration", sc.duration, Ts, MAX_SAMPLES)
    N = int(round(sc.duration / Ts))
    if sc.n != ctrl.n:
        raise ConfigError(f"scenario: expected {ctrl.n} joints like the controller {ctrl.name!r}, got {sc.n}")
    if plant is not None and (sc.robot is not None or sc.payload or sc.tool_mass):
        raise ConfigError(f"plant: the scenario {sc.name!r} has its own arm or payload, which plant= would silently "
                          "replace; give the scenario without them, or no plant")
    if plant is not None:
        check_model("plant", plant, ctrl.n)
        if sc.model_error is not None:
            raise ConfigError("model_error: applies to the scenario's own plant; with plant= give the mismatched "
                              "model itself (symbolic.model.mismatch.with_model_error)")
    arm = plant if plant is not None else _plant_of(sc)
    fx = loop_effects(sc, arm, Ts, n_sub, N)
    info = {} if fx is None else fx.describe()
    if est is not None:
        info["velocity"] = est
    if sc.model_error is not None:
        info["model_error"] = {"inertial": sc.model_error.inertial, "friction": sc.model_error.friction,
                               "seed": sc.model_error.seed}
    if backend == "numpy" and "model_error" in info:
        raise ConfigError("backend: 'numpy' does not model model_error (its arm is the paper's Table I); use backend "
                          "'c' or 'vm'")
    run = RunSpec(ctrl=ctrl, sc=sc, Ts=Ts, N=N, n_sub=n_sub, chunk=chunk, progress=progress, t_start=t_start,
               log=log, windows=_windows(windows), error_bound=_bound("error_bound", error_bound, DIVERGED_ERROR),
               torque_bound=_bound("torque_bound", torque_bound, DIVERGED_TORQUE), params=p, effects=fx,
               limits=joint_limits(sc, arm), info=info, base_ctrl=base_ctrl)
    for w in run.windows:          # a window without samples is an error before the run, not after
        MetricsStream(ctrl.n, N, Ts, window=w)
    return (_BACKEND_RUNS[backend] if run_with is None else run_with)(run, plant)


# ---------------------------------------------------------------------------------------------
# the chunk runners: one per backend, driven by drive

class _Stop(Exception):
    """Raised inside the NumPy loop at the first non-finite or out-of-bound value (caught in _NumpyRunner)."""


class _GuardedArm:
    """The NumPy plant, stopping the loop before it evaluates a non-finite state (``math.cos(inf)``)."""

    def __init__(self, arm):
        self.arm = arm
        self.n = arm.n

    def forward(self, q, qdot, tau, De):
        if not (np.isfinite(q).all() and np.isfinite(qdot).all() and np.isfinite(tau).all()):
            raise _Stop("plant")
        return self.arm.forward(q, qdot, tau, De)


class _NumpyRunner:
    """``"numpy"``: :func:`fnnsmc_cg.sim.numpy_ref.simulate_loop` chunk by chunk (the loop resumes from
    the chunk's plant and controller state, so the run equals one call)."""

    def __init__(self, run: RunSpec):
        self.run = run
        self.K = run.chunk
        base = run.ctrl if run.base_ctrl is None else run.base_ctrl
        self.ctrl = numpy_controller(base)
        arm = numpy_ref.PaperArmNumpy.from_scenario(run.sc)
        if run.effects is not None and run.effects.hard_stop:
            arm = _StoppedArmNumpy(arm, run.effects)
        self.arm = _GuardedArm(arm)
        self.fx = _EffectsNumpy(run, base) if (run.effects is not None or base is not run.ctrl) else None
        n = run.ctrl.n
        self.q = np.empty((self.K, n))
        self.qdot = np.empty((self.K, n))
        self.states = np.empty((self.K, run.n_loop_state))

    def call(self, a: int, x: np.ndarray, state: np.ndarray, k_state: int, outs) -> np.ndarray:
        run, n = self.run, self.run.ctrl.n
        Xn, tau, log, ref = outs
        m = min(self.K, run.N - a)
        t = np.arange(a, a + m) * run.Ts
        q_des, qdot_des, qddot_des = run.sc.reference_numpy(t)
        ref[:m, :n], ref[:m, n:] = q_des, qdot_des
        E, T = run.error_bound, run.torque_bound
        fx = self.fx
        extra = () if run.params is None else (run.params if fx is None else fx.inner_params(run.params),)
        done, recorded = [0], [0]
        if fx is not None:
            fx.start_chunk(a, m)

        def step(tk, q, qd, qd_des, qdd_des, qddd_des, st):
            j = done[0]
            self.q[j], self.qdot[j] = q, qd
            recorded[0] = j + 1
            if not (np.isfinite(q).all() and np.isfinite(qd).all()):
                raise _Stop("state")
            if fx is None:
                u, st_next, lg = self.ctrl.step(tk, q, qd, qd_des, qdd_des, qddd_des, st, *extra)
                applied = u
            else:
                u, applied, st_next, lg = fx.step(self.ctrl, j, tk, q, qd, qd_des, qdd_des, qddd_des, st, extra)
            tau[j], log[j], self.states[j] = u, lg, st_next
            done[0] = j + 1
            au, ae = np.abs(tau[j]), np.abs(qd_des - q)
            if not (np.isfinite(log[j]).all() and np.isfinite(self.states[j]).all() and (au <= T).all()
                    and (ae <= E).all() and np.isfinite(au).all()):
                raise _Stop("step")
            return applied, st_next, lg

        with np.errstate(all="ignore"):
            try:
                rec = numpy_ref.simulate_loop(step, state, self.arm, t, (q_des, qdot_des, qddot_des),
                                              run.sc.disturbance_numpy, x, run.Ts, run.n_sub, None)
            except _Stop:
                # samples a .. a+j-1 have their torque and log; x_{a+i} (i < nq) was recorded as an input
                j, nq = done[0], recorded[0]
                Xn[:m].fill(np.nan)
                tau[j:m].fill(np.nan)
                log[j:m].fill(np.nan)
                Xn[:nq - 1, :n], Xn[:nq - 1, n:] = self.q[1:nq], self.qdot[1:nq]
                return state
        Xn[:m - 1, :n], Xn[:m - 1, n:] = rec.q[1:], rec.qdot[1:]
        Xn[m - 1] = rec.x_final
        return rec.state_final

    def state_after(self, a: int, x, state, j: int) -> np.ndarray:
        return self.states[j].copy()


class _StoppedArmNumpy:
    """The NumPy plant with the hard stops of :class:`symbolic.control.sensing.StoppedPlant` (same formula)."""

    def __init__(self, arm, fx: LoopEffects):
        self.arm, self.fx, self.n = arm, fx, arm.n

    def forward(self, q, qdot, tau, De):
        fx, stop = self.fx, np.zeros(self.n)
        for i in range(self.n):
            K, D = fx.stop_stiffness[i], fx.stop_damping[i]
            if math.isfinite(fx.q_max[i]) and q[i] - fx.q_max[i] > 0:
                stop[i] += min(0.0, -(K * (q[i] - fx.q_max[i]) + D * qdot[i]))
            if math.isfinite(fx.q_min[i]) and fx.q_min[i] - q[i] > 0:
                stop[i] += max(0.0, K * (fx.q_min[i] - q[i]) - D * qdot[i])
        return self.arm.forward(q, qdot, tau + stop, De)


class _EffectsNumpy:
    """The sensing and actuation effects (:mod:`symbolic.control.sensing`) and the velocity estimator
    (:mod:`symbolic.control.estimator`) written out in NumPy around the NumPy twin of the controller:
    the loop state is ``[controller state; estimator memory; delay buffers, actuator lag]``."""

    def __init__(self, run: RunSpec, base: Controller):
        from fnnsmc_cg.sim.effects import loop_effects  # noqa: F401 (the effects come built on the run)

        self.run, self.n = run, run.ctrl.n
        self.fx = run.effects if run.effects is not None else LoopEffects(n=run.ctrl.n)
        self.ns = base.n_state
        self.est = run.info.get("velocity")
        self.n_est = 0 if self.est is None else 2 * self.n + 1
        self.w = None

    def inner_params(self, params):
        return params if self.est is None or self.est["kind"] == "difference" else params[:-1]

    def start_chunk(self, a: int, m: int) -> None:
        fx = self.fx
        self.w = noise_rows(fx.noise_seed, a, m, fx.n) if fx.n_noise else None

    def step(self, ctrl, j, tk, q, qd, qd_des, qdd_des, qddd_des, st, extra):
        from symbolic.control.estimator import estimator_numpy
        from symbolic.control.sensing import quantise

        fx, n, ns, ne = self.fx, self.n, self.ns, self.n_est
        st = np.asarray(st, dtype=float)
        inner, mem, aux = st[:ns], st[ns:ns + ne], st[ns + ne:]
        y = np.array(q, dtype=float)
        if self.w is not None:
            y = y + np.asarray(fx.noise_std) * self.w[j]
        y = quantise(y, fx.resolution)
        D = sum(fx.delay)
        q_seen, v_seen, nq, nv = np.empty(n), np.empty(n), [], []
        off = 0
        for i, d in enumerate(fx.delay):
            if d == 0:
                q_seen[i], v_seen[i] = y[i], qd[i]
                continue
            bq = aux[off:off + d]
            q_seen[i] = bq[0]
            nq += [*bq[1:], y[i]]
            if fx.delay_velocity:
                bv = aux[D + off:D + off + d]
                v_seen[i] = bv[0]
                nv += [*bv[1:], qd[i]]
            else:
                v_seen[i] = qd[i]
            off += d
        Ts = self.run.Ts
        if self.est is not None:
            c = self.est.get("T_v", self.est.get("omega_v"))
            if extra and self.est["kind"] != "difference":
                c = float(self.run.params[-1])
            v_seen, mem = estimator_numpy(self.est["kind"], c, Ts, q_seen, mem)
        u, inner_next, lg = ctrl.step(tk, q_seen, v_seen, qd_des, qdd_des, qddd_des, inner, *extra)
        u = np.asarray(u, dtype=float)
        act, nd, nl = aux[fx.n_measure:], [], []
        n_del, off, li = sum(fx.actuator_delay), 0, 0
        applied = np.empty(n)
        for i in range(n):
            ui = u[i]
            if fx.torque_step[i] > 0:
                ui = fx.torque_step[i] * math.floor(ui / fx.torque_step[i] + 0.5)
            d = fx.actuator_delay[i]
            if d > 0:
                b = act[off:off + d]
                nd += [*b[1:], ui]
                ui = b[0]
                off += d
            if fx.actuator_lag[i] > 0:
                aa = math.exp(-Ts / fx.actuator_lag[i])
                ui = aa * act[n_del + li] + (1 - aa) * ui
                nl.append(ui)
                li += 1
            applied[i] = ui
        st_next = np.concatenate([np.asarray(inner_next, dtype=float).ravel(), mem, nq, nv, nd, nl])
        return u, applied, st_next, lg


class FunctionRunner:
    """``"c"`` and ``"vm"``: the chunk Function (:func:`chunk_function`), called through its buffer.

    The outputs are written in place.

    Parameters
    ----------
    fn : casadi.Function
        The chunk of ``K`` samples (compiled or in the VM).
    K : int
        Samples per chunk.
    run : RunSpec
        The run: controller, scenario, sample time, samples and effects (what :func:`simulate` resolved).
    """

    def __init__(self, fn: ca.Function, K: int, run: RunSpec):
        self.fn, self.K, self.run = fn, K, run
        n = run.ctrl.n
        self.t = np.empty(K) if run.nt == 1 else np.empty((K, run.nt))
        self.x_in = np.empty(2 * n)
        self.state = np.empty(run.n_loop_state)
        self.state_out = np.empty(run.n_loop_state)
        self.k_state = np.empty(1)
        self.buf, self.f_eval = fn.buffer()
        self.buf.set_arg(0, memoryview(self.t))
        self.buf.set_arg(1, memoryview(self.x_in))
        self.buf.set_arg(2, memoryview(self.state))
        self.buf.set_arg(3, memoryview(self.k_state))
        self.buf.set_res(1, memoryview(self.state_out))
        if run.params is not None:
            self.params = np.array(run.params, dtype=float)
            self.buf.set_arg(4, memoryview(self.params))
        self.outs = None

    def call(self, a: int, x: np.ndarray, state: np.ndarray, k_state: int, outs) -> np.ndarray:
        # Outputs are written in place: a (rows, K) column-major chunk output is exactly a
        # C-contiguous (K, rows) block of the recorded (N, rows) arrays, so no conversion per chunk.
        self.run.fill_t(self.t, a)
        self.x_in[:] = x
        self.state[:] = state
        self.k_state[0] = k_state
        if outs is not self.outs:
            for i, arr in enumerate(outs):
                self.buf.set_res((0, 2, 3, 4)[i], memoryview(arr))
            self.outs = outs
        self.f_eval()
        return self.state_out

    def state_after(self, a: int, x, state, j: int) -> np.ndarray:
        outs = tuple(np.empty_like(o) for o in self.outs)
        return self.call(a, x, state, j, outs).copy()


#: The time-and-noise inputs of the compiled loop's chunks, read-only, newest last (at most
#: :data:`MEMO_SIZE` chunks): a repeated run with noise fills nothing again.
_TIMES: "OrderedDict[tuple, np.ndarray]" = OrderedDict()


def forget_noise() -> None:
    """Forget the noise numbers drawn in this process (:func:`symbolic.control.sensing.clear_noise_cache`)
    and the loop inputs made of them: the next run with noise draws them again (a first run's cost)."""
    from symbolic.control.sensing import clear_noise_cache

    clear_noise_cache()
    with _MEMO_LOCK:
        _TIMES.clear()


def _noisy_times(run: RunSpec, a: int, K: int) -> np.ndarray:
    """The per-sample input ``[t; w]`` of samples ``a .. a + K - 1`` (:meth:`RunSpec.fill_t`), kept per
    process by (noise seed, joints, a, K, Ts); the compiled loop only reads it."""
    key = (run.effects.noise_seed, run.effects.n, a, K, run.Ts)
    with _MEMO_LOCK:
        hit = _TIMES.get(key)
        if hit is not None:
            _TIMES.move_to_end(key)
            return hit
    t = run.fill_t(np.empty((K, run.nt)), a)
    t.flags.writeable = False
    with _MEMO_LOCK:
        _TIMES[key] = t
        while len(_TIMES) > MEMO_SIZE:
            _TIMES.popitem(last=False)
    return t


class _LoopRunner:
    """``"c"``: the compiled loop (:class:`codegen.rollout.CompiledLoop`) over ``K`` samples a call,
    writing the plant state, torque, log and reference in place (one run: ``B = 1``)."""

    def __init__(self, loop: CompiledLoop, K: int, run: RunSpec):
        self.loop, self.K, self.run = loop, K, run
        n = run.ctrl.n
        self.t = np.empty(K) if run.nt == 1 else np.empty((K, run.nt))
        self.x_in = np.empty((1, 2 * n))
        self.state = np.empty((1, run.n_loop_state))
        self.state_out = np.empty((1, run.n_loop_state))
        self.held = [] if run.params is None else [np.array(run.params, dtype=float).reshape(1, -1)]
        self.work = loop.work()

    def call(self, a: int, x: np.ndarray, state: np.ndarray, k_state: int, outs) -> np.ndarray:
        # the recorded (K, rows) blocks are C-contiguous: each is the loop's (1, K, rows) array
        Xn, tau, log, ref = outs
        t = self.run.fill_t(self.t, a) if self.run.nt == 1 else _noisy_times(self.run, a, self.K)
        self.x_in[0] = x
        self.state[0] = state
        self.outs = outs
        self.loop(t, self.x_in, self.state, self.held, k_state, Xn[None], self.state_out,
                  [tau[None], log[None], ref[None]], self.work)
        return self.state_out[0]

    def state_after(self, a: int, x, state, j: int) -> np.ndarray:
        outs = tuple(np.empty_like(o) for o in self.outs)
        return self.call(a, x, state, j, outs).copy()


def _first_bad(x_a: np.ndarray, outs, m: int, n: int, E: float, T: float, log_names) -> tuple | None:
    """The first sample of the chunk that diverged: ``(j, reason, signal)`` with ``j`` in ``0..m``
    (``m``: the state after the chunk), or None when every value is finite and within the bounds."""
    Xn, tau, log, ref = outs
    Xm, um, lm = Xn[:m], tau[:m], log[:m]
    e = ref[:m, :n] - np.vstack([x_a[None, :n], Xm[:m - 1, :n]])
    with np.errstate(all="ignore"):
        ae_max, au_max = float(np.abs(e).max()), float(np.abs(um).max())
        if ae_max <= E and au_max <= T and math.isfinite(au_max) and np.isfinite(Xm).all() \
                and np.isfinite(lm).all():
            return None
        # per sample j = 0..m: the reason of the first bad quantity, non-finite before bound
        names = [f"q[{i}]" for i in range(n)] + [f"qdot[{i}]" for i in range(n)]
        cand = []
        bad_x = ~np.isfinite(Xm).all(axis=1)
        if bad_x.any():
            j = int(np.argmax(bad_x))
            cand.append((j + 1, 0, "non-finite", names[int(np.argmax(~np.isfinite(Xm[j])))]))
        # at one sample: a non-finite state first, then torque, log, error; the bounds last
        for order, (arr, labels) in enumerate(((um, [f"tau[{i}]" for i in range(n)]), (lm, list(log_names)),
                                               (e, [f"e[{i}]" for i in range(n)])), start=1):
            nf = ~np.isfinite(arr).all(axis=1)
            if nf.any():
                j = int(np.argmax(nf))
                cand.append((j, order, "non-finite", labels[int(np.argmax(~np.isfinite(arr[j])))]))
        for order, (arr, bound, labels) in enumerate(((e, E, "e"), (um, T, "tau")), start=4):
            over = (np.abs(arr) > bound) & np.isfinite(arr)
            rows = over.any(axis=1)
            if rows.any():
                j = int(np.argmax(rows))
                cand.append((j, order, "bound", f"{labels}[{int(np.argmax(over[j]))}]"))
    if not cand:
        return None
    j, _, reason, signal = min(cand)
    return j, reason, signal


def drive(runner, run: RunSpec, ran: str) -> SimulationResult:
    """Run the chunks of ``runner`` over the run and build the result.

    Every sample is recorded (or its metrics streamed); the run stops at the first sample that
    diverged; the result says it was run by the backend ``ran``.

    Parameters
    ----------
    runner : FunctionRunner or a NumPy runner
        Runs ``K`` samples at a time (``runner.K``).
    run : RunSpec
        The run: controller, scenario, sample time, samples and effects (what :func:`simulate` resolved).
    ran : str
        The backend that ran (``"c"``, ``"vm"``, ``"numpy"``), recorded in the result.

    Returns
    -------
    SimulationResult
        The recorded run (or its metrics), cut at a diverged sample.
    """
    ctrl, N, Ts, K = run.ctrl, run.N, run.Ts, runner.K
    n, n_log = ctrl.n, ctrl.n_log
    E, T = run.error_bound, run.torque_bound
    scratch = None
    if run.log:
        X = np.empty((N + 1, 2 * n))      # x_0 .. x_N
        tau = np.empty((N, n))
        lg = np.empty((N, n_log))
        ref = np.empty((N, 2 * n))
    streams = None if run.log else {w: MetricsStream(n, N, Ts, window=w) for w in run.windows}
    x = np.array(run.sc.x0, dtype=float)
    if run.log:
        X[0] = x
    state = run.loop_state0()
    watch = None if run.limits is None else LimitWatch(*run.limits, Ts)
    diverged, kept, x_final, state_final = None, N, None, None
    t_loop = time.perf_counter()
    for a in range(0, N, K):
        m = min(K, N - a)
        if run.log and m == K:
            outs = (X[a + 1:a + K + 1], tau[a:a + K], lg[a:a + K], ref[a:a + K])
        else:
            if scratch is None:
                scratch = (np.empty((K, 2 * n)), np.empty((K, n)), np.empty((K, n_log)), np.empty((K, 2 * n)))
            outs = scratch
        state_out = runner.call(a, x, state, m - 1, outs)
        bad = _first_bad(x, outs, m, n, E, T, ctrl.log_names)
        if run.log and outs is scratch:
            X[a + 1:a + m + 1], tau[a:a + m], lg[a:a + m], ref[a:a + m] = (o[:m] for o in scratch)
        j = m if bad is None else bad[0]            # samples a .. a+j-1 are good
        if watch is not None and j > 0:
            watch.add(a, x, outs[0][:j - 1])
        if streams is not None and j > 0:
            q = np.vstack([x[None, :n], outs[0][:j - 1, :n]])
            e = outs[3][:j, :n] - q
            for st in streams.values():
                st.add(a, e, outs[1][:j])
        if bad is not None:
            k = a + j
            diverged = {"t": float(k) * Ts, "reason": bad[1], "signal": bad[2]}
            kept = k
            x_final = (x if j == 0 else outs[0][j - 1]).copy()
            state_final = state.copy() if j == 0 else runner.state_after(a, x, state, j - 1)
            break
        x = outs[0][m - 1].copy()
        state = np.array(state_out, dtype=float)
        if run.progress is not None:
            run.progress(a + m, N)
    loop_time = time.perf_counter() - t_loop
    if diverged is None:
        x_final, state_final = x, state
    state_final = np.asarray(state_final, dtype=float)[:ctrl.n_state]      # the controller's part
    t = np.arange(kept if run.log else 0) * Ts
    if run.log:
        cut = slice(0, kept)
        # views of the recorded arrays (no copy) unless the run stopped early (then only what was run)
        q, qdot, q_des, qdot_des = X[cut, :n], X[cut, n:], ref[cut, :n], ref[cut, n:]
        tau_r, log_r = tau[cut], lg[cut]
        if kept < N:
            q, qdot, q_des, qdot_des, tau_r, log_r = (v.copy() for v in (q, qdot, q_des, qdot_des, tau_r, log_r))
    else:
        q = qdot = q_des = qdot_des = tau_r = np.empty((0, n))
        log_r = np.empty((0, n_log))
    streamed = {} if streams is None else {w: st.result(diverged) for w, st in streams.items()}
    return SimulationResult(t=t, q=q, qdot=qdot, q_des=q_des, qdot_des=qdot_des, tau=tau_r, log=log_r,
                            log_names=tuple(ctrl.log_names), x_final=np.array(x_final, dtype=float),
                            controller=ctrl.name, scenario=run.sc.name, backend=ran, Ts=Ts, n_sub=run.n_sub,
                            state_final=np.array(state_final, dtype=float),
                            elapsed=time.perf_counter() - run.t_start, loop_time=loop_time, diverged=diverged,
                            logged=run.log, samples=kept, streamed=streamed,
                            limit_violations=() if watch is None else watch.result(), effects=dict(run.info))


def _simulate_numpy(run: RunSpec, plant) -> SimulationResult:
    """The ``"numpy"`` backend: :func:`fnnsmc_cg.sim.numpy_ref.simulate_loop` on the scenario's paper arm."""
    if plant is not None or run.sc.robot is not None:
        raise ConfigError("backend: 'numpy' simulates only the paper arm; use backend 'c' or 'vm' for another arm")
    return drive(_NumpyRunner(run), run, "numpy")


#: The built (and for "c" compiled and loaded) chunk Functions of this process, newest last:
#: key -> (Function, backend that runs it, fallback reason or None, the objects the key names).
_MEMO: "OrderedDict[tuple, tuple]" = OrderedDict()
#: Entries kept in :data:`_MEMO`.
MEMO_SIZE = 32
_ENV_KEYS = (CC_ENV, CFLAGS_ENV, CACHE_ENV, "XDG_CACHE_HOME", "HOME", "PATH")
_MEMO_LOCK = threading.Lock()


def clear_memo() -> None:
    """Forget the chunk Functions built and loaded in this process and the presets resolved by
    name (the next call rebuilds and looks the library up in the compile cache again)."""
    with _MEMO_LOCK:
        _MEMO.clear()
        _PRESETS.clear()
        _PLANTS.clear()
        _WRAPPED.clear()
        _TIMES.clear()


def _scenario_key(sc: Scenario):
    """What of the scenario the chunk Function depends on (not its duration, initial state or text)."""
    fields = tuple((f.name, getattr(sc, f.name)) for f in dataclasses.fields(sc)
                   if f.name not in ("duration", "q0", "qdot0", "description"))
    try:
        hash(fields)
    except TypeError:
        return ("id", id(sc))
    return fields


def _memo_chunk(run: RunSpec, plant, K: int, backend: str):
    """For ``"vm"`` the chunk Function of ``K`` samples, for ``"c"`` the compiled loop (any chunk),
    memoised per controller, plant, scenario, sub-steps, chunk (VM) and compile environment (C):
    ``(fn, ran, fallback reason)``; a ``"c"`` entry that could not compile is ``(None, "vm", reason)``."""
    # the compiled loop serves every chunk length (K is only the VM's)
    key = (backend, run.ctrl, _scenario_key(run.sc), None if plant is None else id(plant), run.n_sub,
           None if backend == "c" else K,
           run.params is not None, tuple(os.environ.get(v) for v in _ENV_KEYS) if backend == "c" else ())
    with _MEMO_LOCK:                # simulate() may run in threads (a sweep's executor)
        hit = _MEMO.get(key)
        if hit is not None:
            _MEMO.move_to_end(key)
            return hit[:3]
    ran, reason = backend, None
    if backend == "c":
        try:
            fn = compile_loop(sample_for(run, plant))
        except CompilerError as err:            # the caller falls back to the "vm" entry
            fn, ran, reason = None, "vm", str(err).replace("\n", " | ")
    else:
        fn = chunk_for(run, plant, K)
    with _MEMO_LOCK:
        _MEMO[key] = (fn, ran, reason, (run.sc, plant))
        while len(_MEMO) > MEMO_SIZE:
            _MEMO.popitem(last=False)
    return fn, ran, reason


def chunk_for(run: RunSpec, plant, K: int) -> ca.Function:
    """The chunk Function of ``K`` samples of the run's closed loop on ``plant``.

    Parameters
    ----------
    run : RunSpec
        The run: controller, scenario, sample time, samples and effects (what :func:`simulate` resolved).
    plant : RobotModel or None
        The simulated arm (None: the scenario's).
    K : int
        Samples per chunk.

    Returns
    -------
    casadi.Function
        ``K`` closed-loop samples in one call (:func:`chunk_function`).
    """
    plant = _plant_of(run.sc) if plant is None else check_model("plant", plant, run.ctrl.n)
    reference = run.sc.reference_function()
    with_params = run.params is not None
    sample = closed_loop_sample(run.ctrl, plant, reference, run.sc.disturbance_function(), run.n_sub,
                                **({"params_input": True} if with_params else {}),
                                **({} if run.effects is None else {"effects": run.effects}))
    return chunk_function(sample, reference, K, f"{run.ctrl.name}_{run.sc.name}_{plant.name}_sim{K}_r{run.n_sub}"
                          + ("_p" if with_params else "") + _effects_tag(run))


def _effects_tag(run: RunSpec) -> str:
    """A name suffix for a sample with effects (``_fx`` and 8 hex digits of their description), else ''."""
    if run.effects is None:
        return ""
    import hashlib

    return "_fx" + hashlib.sha256(repr(run.effects).encode()).hexdigest()[:8]


def compile_loop(sample: ca.Function) -> CompiledLoop:
    """The compiled loop over ``sample`` (one name for the tests to count compiles by).

    Parameters
    ----------
    sample : casadi.Function
        The closed-loop sample (:func:`sample_for`).

    Returns
    -------
    codegen.rollout.CompiledLoop
        The sample compiled into a C loop.
    """
    return CompiledLoop(sample)


def sample_for(run: RunSpec, plant) -> ca.Function:
    """The run's closed-loop sample on ``plant`` with the reference as a fifth output.

    ``(t, x, state[, params]) -> (x_next, state_next, tau, log, ref)`` with ``ref = [q_des;
    qdot_des]``, common subexpressions merged (the same values bit for bit).

    Parameters
    ----------
    run : RunSpec
        The run: controller, scenario, sample time, samples and effects (what :func:`simulate` resolved).
    plant : RobotModel or None
        The simulated arm (None: the scenario's).

    Returns
    -------
    casadi.Function
        One sample of the closed loop.
    """
    plant = _plant_of(run.sc) if plant is None else check_model("plant", plant, run.ctrl.n)
    reference = run.sc.reference_function()
    with_params = run.params is not None
    sample = closed_loop_sample(run.ctrl, plant, reference, run.sc.disturbance_function(), run.n_sub,
                                **({"params_input": True} if with_params else {}),
                                **({} if run.effects is None else {"effects": run.effects}))
    ins = [ca.SX.sym(sample.name_in(i), sample.sparsity_in(i)) for i in range(sample.n_in())]
    q_des, qdot_des, _ = reference(ins[0] if run.nt == 1 else ins[0][0])
    outs = ca.cse([*sample(*ins), ca.vertcat(q_des, qdot_des)])
    return ca.Function(f"{run.ctrl.name}_{run.sc.name}_{plant.name}_r{run.n_sub}{'_p' if with_params else ''}"
                       f"{_effects_tag(run)}_sample",
                       ins, outs, [sample.name_in(i) for i in range(sample.n_in())],
                       [*(sample.name_out(i) for i in range(sample.n_out())), "ref"])


def _simulate_vm(run: RunSpec, plant) -> SimulationResult:
    """The ``"vm"`` backend: the chunk Function in the CasADi VM (no compile cost, so the chunk is
    never longer than the run)."""
    K = min(run.chunk, run.N)
    if plant is not None:
        check_model("plant", plant, run.ctrl.n)
    fn, _, _ = _memo_chunk(run, plant, K, "vm")
    return drive(FunctionRunner(fn, K, run), run, "vm")


def _simulate_c(run: RunSpec, plant) -> SimulationResult:
    """The ``"c"`` backend: the chunk Function compiled (cached on disk, and loaded once per process);
    the compiled code does not depend on N (a fixed chunk, the last one padded).  Without a working
    compiler: a RuntimeWarning and the same chunk Function in the VM."""
    if plant is not None:
        check_model("plant", plant, run.ctrl.n)
    fn, ran, reason = _memo_chunk(run, plant, run.chunk, "c")
    if reason is not None:
        # stacklevel 3: the warning points at the caller of simulate() (_simulate_c <- simulate <- caller)
        warnings.warn(f"backend 'c': the compiled simulation is not available ({reason}); "
                      "falling back to the CasADi VM (backend 'vm')", RuntimeWarning, stacklevel=3)
        K = min(run.chunk, DEFAULT_CHUNK, run.N)       # a VM chunk (the same run for any chunk)
        fn, _, _ = _memo_chunk(run, plant, K, "vm")
        return drive(FunctionRunner(fn, K, run), run, ran)
    return drive(_LoopRunner(fn, run.chunk, run), run, ran)


#: One function per backend: ``run(checked request, plant) -> SimulationResult``.
_BACKEND_RUNS = {"c": _simulate_c, "vm": _simulate_vm, "numpy": _simulate_numpy}


def _cell(name: str, v: float) -> str:
    """A table cell: 6 significant digits; an infinite settling time is ``never``."""
    if name == "settling_time" and v == math.inf:
        return "never"
    return format(v, ".6g")


def metrics_table(metrics, names=None) -> str:
    """A short fixed-width table: one row per metric, one column per joint.

    Parameters
    ----------
    metrics : fnnsmc_cg.sim.metrics.Metrics
        The metrics to show (a settling time of ``inf`` prints as ``never``, other non-finite
        values as ``inf`` / ``nan``).
    names : sequence of str, optional
        The metrics to show, in order (default: all of :data:`fnnsmc_cg.sim.metrics.METRIC_NAMES`).

    Returns
    -------
    str
        The table: a header, a rule, one row per name (values with 6 significant digits, in each
        metric's unit), lines joined by newlines, no trailing newline.
    """
    names = list(names or METRIC_NAMES)
    n = len(metrics.rms_error)
    head = f"{'metric':<22}" + "".join(f"{'joint ' + str(j + 1):>14}" for j in range(n))
    rows = [head, "-" * len(head)]
    for name in names:
        cells = "".join(f"{_cell(name, v):>14}" for v in getattr(metrics, name))
        rows.append(f"{name:<22}{cells}")
    return "\n".join(rows)
