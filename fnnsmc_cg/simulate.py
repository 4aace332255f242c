"""Closed-loop simulation of one controller in one scenario (Section IV, Figs. 4, 6, 7).

Convention (the shared spec; :mod:`symbolic.closed_loop`): ``t_k = k Ts``, ``k = 0..N-1``,
``N = round(duration / Ts)``; at ``t_k`` the controller step gives ``tau_k`` from ``q_k, qdot_k``
and the reference at ``t_k``; the plant then runs ``n_sub`` classic RK4 sub-steps over
``[t_k, t_k + Ts]`` with ``tau_k`` held and ``De`` evaluated at the stage times.

Backends
--------
``"c"`` (default)
    The closed-loop sample ``mapaccum``'ed over a chunk of samples, wrapped so that it returns only
    what is recorded (plant state, torque, log, reference: not the controller state at every
    sample), generated as C, compiled (:func:`codegen.compile.compile_function`, cached) and
    called once per chunk.  If the compiler is missing or fails
    (:class:`symbolic.errors.CompilerError`), a ``RuntimeWarning`` naming the reason is issued and
    the run falls back to ``"vm"`` (``SimulationResult.backend`` then says ``"vm"``).
``"vm"``
    The same chunk Function evaluated by the CasADi virtual machine.
``"numpy"``
    :mod:`fnnsmc_cg.numpy_ref`: an independent NumPy implementation (PID and FNN-SMC only).
"""
from __future__ import annotations

import csv
import math
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np

from codegen.compile import compile_function
from symbolic.closed_loop import closed_loop_sample
from symbolic.controller import Controller
from symbolic.errors import CompilerError, ConfigError, check_choice, check_duration, check_int, check_model
from symbolic.jsonable import write_json
from symbolic.robot import RobotModel

from . import numpy_ref
from .metrics import METRIC_NAMES, compute_metrics
from .presets import controller_for, get_controller
from .scenarios import Scenario, get_scenario

__all__ = [
    "BACKENDS",
    "DEFAULT_N_SUB",
    "DEFAULT_CHUNK",
    "MAX_SAMPLES",
    "SimulationResult",
    "simulate",
    "chunk_function",
    "resolve_controller",
    "metrics_table",
    "add_arguments",
    "cli_simulate",
]

BACKENDS = ("c", "vm", "numpy")
#: RK4 sub-steps per sample.  Chosen by ``python -m bench.bench_simulate --convergence`` (README):
#: at Ts = 1 ms on the nominal scenario, max |q(n_sub) - q(8)| over 10 s is 1.4e-6 rad for PID
#: with n_sub = 1 (7.5e-7 with 2, 2.8e-7 with 4) and about 1e-5 rad for the FNN-SMC: the sign friction's
#: discontinuity limits RK4 to first order (without friction n_sub = 1 is already within 1.2e-11
#: rad), so more sub-steps buy little, and 1e-5 rad is 1000 times below the 0.01 rad settling band.
DEFAULT_N_SUB = 1
#: Samples per compiled call: 1000 (1 s at Ts = 1 ms).  The compiled code does not depend on the
#: run length (a loop), so one library serves every duration; the run goes chunk by chunk
#: (progress per chunk) and the last chunk is padded and cut.
DEFAULT_CHUNK = 1000
#: Longest run [samples]: the recorded signals take about 300 bytes per sample (3 GB at 1e7).
MAX_SAMPLES = 10_000_000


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
        Controller state after the last step.
    elapsed : float
        Wall time of the whole call [s] (building and compiling included).
    loop_time : float
        Wall time of the sample loop alone [s] (the compiled / VM / NumPy evaluation).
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
            Length of the recorded run, ``N Ts`` [s].
        """
        return self.t.size * self.Ts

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
            The CSV file to (over)write.

        Returns
        -------
        pathlib.Path
            ``path``, as a Path.
        """
        path = Path(path)
        cols = self.columns()
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(cols))
            for row in np.column_stack(list(cols.values())):
                w.writerow([repr(float(v)) for v in row])
        return path


def resolve_controller(controller, Ts: float | None = None) -> Controller:
    """A Controller as given, or the preset of that name (``fnnsmc_cg.presets.get_controller``).

    Parameters
    ----------
    controller : Controller or str
        A built controller (returned unchanged) or a preset name (``"pid"``, ``"af"``, ``"fnnsmc"``,
        ``"smc"``, ``"ct"``).
    Ts : float, optional
        Sample time [s] for a preset (default: the preset's own); ignored for a Controller.

    Returns
    -------
    Controller
        The controller to simulate.

    Raises
    ------
    ConfigError
        ``controller`` is neither a Controller nor a str, or (from ``get_controller``) an unknown
        preset name or a bad ``Ts``.
    """
    if isinstance(controller, Controller):
        return controller
    if isinstance(controller, str):
        return get_controller(controller) if Ts is None else get_controller(controller, Ts=Ts)
    raise ConfigError(f"controller: expected a Controller or a preset name, got {type(controller).__name__}")


def chunk_function(sample: ca.Function, reference: ca.Function, K: int, name: str) -> ca.Function:
    """``K`` samples in one Function that returns only what is recorded.

    Parameters
    ----------
    sample : casadi.Function
        ``(t, x, state) -> (x_next, state_next, tau, log)`` (:func:`symbolic.closed_loop.closed_loop_sample`).
    reference : casadi.Function
        ``(t) -> (q_des, qdot_des, qddot_des)``.
    K : int
        Samples per call.
    name : str
        Name of the Function (and of the compiled library).

    Returns
    -------
    casadi.Function
        ``name: (t[1xK], x0, state0, k_state) -> (X[2n x K], state_out, tau[n x K], log[n_log x K],
        ref[2n x K])`` with ``X = [x_1 .. x_K]``, ``state_out`` the controller state after sample
        ``k_state`` (0-based, so ``K - 1`` gives the state after the chunk) and
        ``ref = [q_des; qdot_des]`` at the ``t`` row.
    """
    acc = sample.mapaccum(f"{name}_acc", K, [1, 2], [0, 1])
    t = ca.MX.sym("t", 1, K)
    x0 = ca.MX.sym("x0", sample.size_in(1))
    s0 = ca.MX.sym("state0", sample.size_in(2))
    k_state = ca.MX.sym("k_state")
    X, S, tau, log = acc(t, x0, s0)
    q_des, qdot_des, _ = reference.map(K)(t)
    s_out = S[:, k_state] if sample.size_in(2)[0] > 0 else s0
    return ca.Function(name, [t, x0, s0, k_state], [X, s_out, tau, log, ca.vertcat(q_des, qdot_des)],
                       ["t", "x0", "state0", "k_state"], ["X", "state_out", "tau", "log", "ref"])


@dataclass(frozen=True)
class _Run:
    """A checked simulation request: what every backend needs."""

    ctrl: Controller
    sc: Scenario
    Ts: float
    N: int
    t: np.ndarray
    n_sub: int
    chunk: int
    progress: Callable[[int, int], None] | None
    t_start: float


def simulate(controller, scenario, *, backend: str = "c", duration: float | None = None, n_sub: int | None = None,
             plant: RobotModel | None = None, progress: Callable[[int, int], None] | None = None,
             chunk: int | None = None) -> SimulationResult:
    """Simulate the sampled closed loop of ``controller`` in ``scenario``.

    Checks the arguments and hands the run to the backend's function (:data:`_BACKEND_RUNS`).

    Parameters
    ----------
    controller : Controller or str
        A built controller or a preset name (``"pid"``, ``"af"``, ``"fnnsmc"``, ``"smc"``, ``"ct"``).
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
        Samples per compiled call (default :data:`DEFAULT_CHUNK`).

    Returns
    -------
    SimulationResult
        The recorded run: ``N`` samples of ``q``, ``qdot``, ``q_des``, ``qdot_des`` [rad], [rad/s],
        ``tau`` [N m] and the controller log, the final states, and the backend that actually ran.

    Raises
    ------
    ConfigError
        Unknown backend / controller / scenario, bad duration or n_sub, a controller the numpy
        backend does not implement, a plant given to the numpy backend.
    ModelError
        ``plant`` is not a RobotModel with the controller's number of joints.
    """
    t_start = time.perf_counter()
    check_choice("backend", backend, BACKENDS, ConfigError)
    ctrl = resolve_controller(controller)
    sc = get_scenario(scenario)
    if duration is not None:
        sc = sc.with_duration(check_duration("duration", duration))
    n_sub = DEFAULT_N_SUB if n_sub is None else check_int("n_sub", n_sub, 1, ConfigError)
    chunk = DEFAULT_CHUNK if chunk is None else check_int("chunk", chunk, 1, ConfigError)
    Ts = ctrl.Ts
    check_duration("duration", sc.duration, Ts, MAX_SAMPLES)
    N = int(round(sc.duration / Ts))
    if sc.n != ctrl.n:
        raise ConfigError(f"scenario: expected {ctrl.n} joints like the controller {ctrl.name!r}, got {sc.n}")
    if plant is not None and (sc.robot is not None or sc.payload or sc.tool_mass):
        raise ConfigError(f"plant: the scenario {sc.name!r} has its own arm or payload, which plant= would silently "
                          "replace; give the scenario without them, or no plant")
    run = _Run(ctrl=ctrl, sc=sc, Ts=Ts, N=N, t=np.arange(N) * Ts, n_sub=n_sub, chunk=chunk, progress=progress,
               t_start=t_start)
    return _BACKEND_RUNS[backend](run, plant)


def _simulate_numpy(run: _Run, plant) -> SimulationResult:
    """The ``"numpy"`` backend: :func:`fnnsmc_cg.numpy_ref.simulate_loop` on the scenario's paper arm."""
    if plant is not None or run.sc.robot is not None:
        raise ConfigError("backend: 'numpy' simulates only the paper arm; use backend 'c' or 'vm' for another arm")
    ctrl, sc = run.ctrl, run.sc
    ref_ctrl = numpy_ref.numpy_controller(ctrl)
    arm = numpy_ref.PaperArmNumpy.from_scenario(sc)
    ref = sc.reference_numpy(run.t)
    t_loop = time.perf_counter()
    rec = numpy_ref.simulate_loop(ref_ctrl.step, ctrl.x0, arm, run.t, ref, sc.disturbance_numpy, sc.x0, run.Ts,
                                  run.n_sub, run.progress)
    return SimulationResult(t=run.t, q=rec.q, qdot=rec.qdot, q_des=ref[0], qdot_des=ref[1], tau=rec.tau,
                            log=rec.log, log_names=tuple(ctrl.log_names), x_final=rec.x_final,
                            controller=ctrl.name, scenario=sc.name, backend="numpy", Ts=run.Ts, n_sub=run.n_sub,
                            state_final=rec.state_final, elapsed=time.perf_counter() - run.t_start,
                            loop_time=time.perf_counter() - t_loop)


def _chunk_for(run: _Run, plant, K: int) -> ca.Function:
    """The chunk Function of ``K`` samples of the run's closed loop on ``plant`` (default the scenario's)."""
    plant = run.sc.plant() if plant is None else check_model("plant", plant, run.ctrl.n)
    reference = run.sc.reference_function()
    sample = closed_loop_sample(run.ctrl, plant, reference, run.sc.disturbance_function(), run.n_sub)
    return chunk_function(sample, reference, K, f"{run.ctrl.name}_{run.sc.name}_{plant.name}_sim{K}_r{run.n_sub}")


def _simulate_vm(run: _Run, plant) -> SimulationResult:
    """The ``"vm"`` backend: the chunk Function in the CasADi VM (no compile cost, so the chunk is
    never longer than the run)."""
    K = min(run.chunk, run.N)
    return _run_chunks(_chunk_for(run, plant, K), K, run, "vm")


def _simulate_c(run: _Run, plant) -> SimulationResult:
    """The ``"c"`` backend: the chunk Function compiled (cached); the compiled code does not depend
    on N (a fixed chunk, the last one padded).  Without a working compiler: a RuntimeWarning and
    the same chunk Function in the VM."""
    fn = _chunk_for(run, plant, run.chunk)
    try:
        compiled = compile_function(fn)
    except CompilerError as err:
        reason = str(err).replace("\n", " | ")
        # stacklevel 3: the warning points at the caller of simulate() (_simulate_c <- simulate <- caller)
        warnings.warn(f"backend 'c': the compiled simulation is not available ({reason}); "
                      "falling back to the CasADi VM (backend 'vm')", RuntimeWarning, stacklevel=3)
        return _run_chunks(fn, run.chunk, run, "vm")
    return _run_chunks(compiled, run.chunk, run, "c")


def _run_chunks(fn: ca.Function, K: int, run: _Run, ran: str) -> SimulationResult:
    """Evaluate the chunk Function ``fn`` of ``K`` samples chunk by chunk over the run (the last
    chunk padded and cut) and record the result as run by the backend ``ran``."""
    ctrl, N, Ts = run.ctrl, run.N, run.Ts
    n = ctrl.n
    n_chunks = -(-N // K)
    M = n_chunks * K
    t_all = np.arange(M) * Ts
    # Outputs are written in place by Function.buffer(): a (rows, K) column-major chunk output is
    # exactly a C-contiguous (K, rows) block of these (M, rows) arrays, so no conversion per chunk.
    X = np.empty((M + 1, 2 * n))          # x_0 .. x_M
    X[0] = run.sc.x0
    tau = np.empty((M, n))
    log = np.empty((M, ctrl.n_log))
    ref = np.empty((M, 2 * n))
    x_in = np.empty(2 * n)
    state = np.array(ctrl.x0, dtype=float)
    state_out = np.empty(ctrl.n_state)
    k_state = np.empty(1)
    buf, f_eval = fn.buffer()
    buf.set_arg(1, memoryview(x_in))
    buf.set_arg(2, memoryview(state))
    buf.set_arg(3, memoryview(k_state))
    buf.set_res(1, memoryview(state_out))
    t_loop = time.perf_counter()
    for c in range(n_chunks):
        a, b = c * K, (c + 1) * K
        x_in[:] = X[a]
        k_state[0] = min(K, N - a) - 1      # the controller state after this sample is carried on (or final)
        buf.set_arg(0, memoryview(t_all[a:b]))
        buf.set_res(0, memoryview(X[a + 1:b + 1]))
        buf.set_res(2, memoryview(tau[a:b]))
        buf.set_res(3, memoryview(log[a:b]))
        buf.set_res(4, memoryview(ref[a:b]))
        f_eval()
        state[:] = state_out
        if run.progress is not None:
            run.progress(min(b, N), N)
    loop_time = time.perf_counter() - t_loop
    return SimulationResult(t=run.t, q=X[:N, :n].copy(), qdot=X[:N, n:].copy(), q_des=ref[:N, :n].copy(),
                            qdot_des=ref[:N, n:].copy(), tau=tau[:N].copy(), log=log[:N].copy(),
                            log_names=tuple(ctrl.log_names), x_final=X[N].copy(), controller=ctrl.name,
                            scenario=run.sc.name, backend=ran, Ts=Ts, n_sub=run.n_sub, state_final=state.copy(),
                            elapsed=time.perf_counter() - run.t_start, loop_time=loop_time)


#: One function per backend: ``run(checked request, plant) -> SimulationResult``.
_BACKEND_RUNS = {"c": _simulate_c, "vm": _simulate_vm, "numpy": _simulate_numpy}


class _ProgressLine:
    """A progress line on stderr per chunk, once the run has taken more than ``after`` seconds."""

    def __init__(self, after: float = 2.0, stream=None):
        self.after = after
        self.stream = stream
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        if time.perf_counter() - self.t0 >= self.after:
            stream = self.stream if self.stream is not None else sys.stderr
            stream.write(f"simulate: {done}/{total} samples ({100.0 * done / total:.0f}%)\n")
            stream.flush()


def _disturbance_windows(scenario: Scenario) -> list:
    """``(start, None)`` for every disturbance switched on after t = 0 (e.g. the 3 s of Fig. 7)."""
    starts = sorted({d.start for d in scenario.disturbances if d.start > 0.0})
    return [(s, None) for s in starts]


def metrics_table(metrics, names=None) -> str:
    """A short fixed-width table: one row per metric, one column per joint.

    Parameters
    ----------
    metrics : fnnsmc_cg.metrics.Metrics
        The metrics to show (non-finite values, e.g. a settling time of ``inf``, print as ``never``).
    names : sequence of str, optional
        The metrics to show, in order (default: all of :data:`fnnsmc_cg.metrics.METRIC_NAMES`).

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
        cells = "".join(f"{'never' if not math.isfinite(v) else format(v, '.6g'):>14}"
                        for v in getattr(metrics, name))
        rows.append(f"{name:<22}{cells}")
    return "\n".join(rows)


def add_arguments(s) -> None:
    """Declare the options of ``fnnsmc-cg simulate`` on the argparse parser ``s``."""
    from .cli import robot_help
    from .presets import CONTROLLERS
    from .scenarios import SCENARIOS
    s.add_argument("--controller", required=True, help=CONTROLLERS.help())
    s.add_argument("--scenario", default=None,
                   help=f"{SCENARIOS.help()}, or a TOML file (default: nominal; sine with --robot)")
    s.add_argument("--robot", default=None, metavar="ROBOT", help=f"{robot_help()} (default: the scenario's arm)")
    s.add_argument("--backend", choices=("c", "vm", "numpy"), default="c")
    s.add_argument("--duration", type=float, default=None, help="seconds (default: the scenario's)")
    s.add_argument("--json", metavar="FILE")
    s.add_argument("--csv", metavar="FILE")
    s.add_argument("--plot", metavar="FILE")


def cli_simulate(args) -> int:
    """``fnnsmc-cg simulate``: run one controller in one scenario, print metrics, write JSON/CSV/PNG.

    ``args``: ``controller`` (pid, af, fnnsmc, smc, ct), ``scenario`` (name or TOML path; default
    ``nominal``, or ``sine`` with a robot), ``robot`` (None: the scenario's arm; else
    :func:`fnnsmc_cg.robots.resolve_robot`: the controller gets default gains from that model,
    :func:`fnnsmc_cg.presets.controller_for`),
    ``backend`` (c, vm, numpy), ``duration`` (s or None), ``json``, ``csv``, ``plot`` (paths or None).
    The JSON holds ``controller``, ``scenario``, ``backend`` (the one that ran), ``Ts``, ``n_sub``,
    ``duration``, ``metrics`` (metric name -> per-joint list), ``metric_settings`` and
    ``windows`` (metrics after each disturbance switch-on time, e.g. 3 s).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments above.

    Returns
    -------
    int
        Exit code, 0 on success.

    Raises
    ------
    ConfigError
        A non-finite or non-positive ``duration``, an unknown controller or scenario, or any
        other bad input of :func:`simulate` (the CLI turns it into one stderr line, exit code 2).
    """
    if args.duration is not None:
        check_duration("duration", args.duration)
    robot = getattr(args, "robot", None)
    scenario = args.scenario or ("nominal" if robot is None else "sine")
    sc = get_scenario(scenario, robot=robot)
    ctrl = controller_for(args.controller, robot if robot is not None else sc.robot)
    res = simulate(ctrl, sc, backend=args.backend, duration=args.duration, progress=_ProgressLine())
    met = compute_metrics(res)
    windows = [(w, compute_metrics(res, window=w)) for w in _disturbance_windows(sc) if w[0] < res.duration]
    print(f"{args.controller} ({res.controller}) in {res.scenario} on {sc.robot_name}: backend {res.backend}, "
          f"{res.t.size} samples of Ts = {res.Ts:g} s, n_sub = {res.n_sub}, {res.elapsed:.2f} s wall")
    print(metrics_table(met, ["rms_error", "max_error_last_half", "settling_time", "rms_torque", "max_torque",
                              "chattering_index", "hf_energy_fraction"]))
    for w, m in windows:
        print(f"after t = {w[0]:g} s: rms_error " + ", ".join(f"{v:.6g}" for v in m.rms_error)
              + "; max_error " + ", ".join(f"{v:.6g}" for v in m.max_error))
    if args.json:
        doc = {"controller": args.controller, "controller_name": res.controller, "scenario": res.scenario,
               "robot": sc.robot_name,
               "backend": res.backend, "Ts": res.Ts, "n_sub": res.n_sub, "duration": res.duration,
               "samples": int(res.t.size), "metrics": met.to_dict(), "metric_settings": met.settings(),
               "windows": [{"window": [w[0], w[1]], "metrics": m.to_dict()} for w, m in windows]}
        write_json(args.json, doc)
    if args.csv:
        res.write_csv(args.csv)
    if args.plot:
        from .plots import plot_comparison, save_png  # matplotlib: imported only when a plot is asked for
        save_png(plot_comparison([res]), args.plot)
    return 0
