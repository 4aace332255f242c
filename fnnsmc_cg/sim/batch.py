"""Batch rollouts: one compiled closed loop, many plant (and controller) parameter sets per call.

:class:`BatchRollout` builds the closed-loop sample of :mod:`symbolic.control.closed_loop` (the same
convention: controller step at ``t_k``, zero-order hold, ``n_sub`` RK4 sub-steps) on the parametric
plant of :mod:`symbolic.model.plant_params`, so that the payload [kg], the friction scale and the
disturbance scale are *inputs* (``theta``), as are the initial state and, when the controller's
step takes them (``Controller.has_params``), its run-time parameters.  Backend ``"c"``: the
sample is generated as C and called by a C loop (:class:`codegen.rollout.CompiledLoop`, compiled
once and cached on disk) over all ``N`` samples of a run in one call, the runs split into
``threads`` slices run by Python threads at once (the call releases the GIL); a new
parameter set compiles nothing.  Backend ``"vm"``: the sample run by ``mapaccum`` over a chunk of
samples (:data:`fnnsmc_cg.sim.simulate.DEFAULT_CHUNK`) and by ``Function.map(B, "thread", threads)``
in the CasADi VM.  A sweep of any size therefore compiles one library (or finds it in the cache).

With ``theta`` equal to the scenario's own payload and scales 1, a run is the run of
:func:`fnnsmc_cg.sim.simulate.simulate` (equal to rounding; tested to rtol 1e-9).

Sensing, actuation and model error: the scenario's ``[sensing]``, ``[actuation]``, ``[model_error]``
and ``[limits] hard_stop`` (:mod:`fnnsmc_cg.sim.effects`) are built into the sample as in
:func:`fnnsmc_cg.sim.simulate.simulate` (the controller behind its velocity estimator, the loop state
the controller's and the effects', the noise numbers rows of the time input).  With noise, each run
has its own noise numbers (``noise_keys``: the key of ``numpy.random.default_rng([*key, block])``,
default the scenario's ``noise_seed`` for every run) scaled by ``noise_scale`` per run (default 1):
with the C backend (one loop call per run); the VM backend runs every run on the first key and scale.

Payload meaning: on the paper arm, the mass added to *each* link (the scenario's ``payload``,
Section IV.B); on another arm, a point mass at the flange at the scenario's ``tool_payload.com``.
"""
from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from codegen.rollout import CompiledLoop
from symbolic.control.closed_loop import rk4_hold
from symbolic.control.sensing import StoppedPlant, noise_into
from symbolic.control.controller import Controller, step_call
from symbolic.errors import ConfigError, check_choice, check_duration, check_int
from symbolic.model.plant_params import PLANT_PARAM_NAMES, parametric_plant

from fnnsmc_cg.sim.effects import loop_effects, scenario_controller
from fnnsmc_cg.sim.metrics import Metrics, metrics_from_signals
from fnnsmc_cg.scenarios import Scenario, get_scenario
from fnnsmc_cg.sim.simulate import DEFAULT_CHUNK, DEFAULT_N_SUB, MAX_SAMPLES, resolve_controller

__all__ = ["BatchRollout", "BatchResult", "plant_models"]


def plant_models(sc: Scenario) -> tuple:
    """The scenario's arm with a payload of 0 kg and of 1 kg (everything else as in the scenario).

    Parameters
    ----------
    sc : Scenario
        The scenario; on the paper arm the payload is added to each link, on another arm it is a
        point mass at the flange at ``sc.tool_com``.

    Returns
    -------
    (RobotModel, RobotModel)
        ``(model0, model1)`` for :func:`symbolic.model.plant_params.parametric_plant`.
    """
    # the plant at 0 kg and at a unit mass (1 kg) of payload: M, C, G are affine in it
    if sc.robot is None:
        return replace(sc, payload=0.0).plant(), replace(sc, payload=1.0).plant()  # not paper data
    return replace(sc, tool_mass=0.0).plant(), replace(sc, tool_mass=1.0).plant()


def scenario_payload(sc: Scenario) -> float:
    """The scenario's own payload [kg] in the meaning of :func:`plant_models`.

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    float
        Per link on the paper arm (``payload``), at the flange on another arm (``tool_mass``) [kg].
    """
    return float(sc.payload if sc.robot is None else sc.tool_mass)


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Recorded runs of one batch call (``B`` runs, ``N`` samples, ``n`` joints).

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s].
    q : numpy.ndarray, shape (B, N, n)
        Joint positions at ``t_k`` [rad].
    qdot : numpy.ndarray, shape (B, N, n)
        Joint velocities at ``t_k`` [rad/s].
    q_des : numpy.ndarray, shape (N, n)
        The reference at ``t_k`` [rad] (the same for every run).
    tau : numpy.ndarray, shape (B, N, n)
        Torque held over ``[t_k, t_k + Ts]`` [N m].
    x_final : numpy.ndarray, shape (B, 2n)
        Plant state at ``t_N``.
    state_final : numpy.ndarray, shape (B, n_state)
        Controller state after the last step.
    Ts : float
        Sample time [s].
    loop_time : float
        Wall time of the evaluation [s].
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    q_des: np.ndarray
    tau: np.ndarray
    x_final: np.ndarray
    state_final: np.ndarray
    Ts: float
    loop_time: float

    def metrics(self, b: int, **options) -> Metrics:
        """The metrics of run ``b`` (:func:`fnnsmc_cg.sim.metrics.metrics_from_signals`).

        Parameters
        ----------
        b : int
            Run index, ``0 <= b < B``.
        **options
            ``band``, ``cutoff_hz``, ``window``, ``hold`` of :func:`~fnnsmc_cg.sim.metrics.metrics_from_signals`.

        Returns
        -------
        Metrics
            Per-joint metrics of that run.
        """
        return metrics_from_signals(self.t, self.q_des - self.q[b], self.tau[b], self.Ts, **options)


class BatchRollout:
    """A compiled closed-loop rollout evaluated for many parameter sets per call.

    Parameters
    ----------
    controller : Controller or str
        A built controller or a preset name.
    scenario : Scenario or str
        Reference, initial state, friction and disturbance (default ``"nominal"``); its payload and
        scales are the defaults of ``theta``.
    duration : float, optional
        [s] (default: the scenario's).
    n_sub : int, optional
        RK4 sub-steps per sample (default :data:`fnnsmc_cg.sim.simulate.DEFAULT_N_SUB`).
    backend : {"c", "vm"}
        ``"c"``: compile the loop (a :class:`symbolic.errors.CompilerError` propagates: a
        sweep without a compiler would be silently slow); ``"vm"``: the CasADi VM.
    threads : int
        Threads over the runs of one call (``"c"``: slices of the runs; ``"vm"``:
        ``Function.map(B, "thread", threads)``).
    chunk : int, optional
        Samples per VM call (default :data:`fnnsmc_cg.sim.simulate.DEFAULT_CHUNK`, at most the run);
        the compiled loop runs the whole run in one call.
    cse : bool
        Merge common subexpressions of the sample (``casadi.cse``; default True: the same values,
        fewer instructions).

    Attributes
    ----------
    ctrl : Controller
    scenario : Scenario
    N, Ts : int, float
        Samples per run and sample time [s].
    param_names : tuple of str
        Names of ``theta`` (:data:`symbolic.model.plant_params.PLANT_PARAM_NAMES`).
    theta0 : numpy.ndarray, shape (3,)
        The scenario's own ``theta``: its payload, scales 1.
    build_time : float
        Wall time of building and compiling (or finding in the cache) [s].

    Raises
    ------
    ConfigError
        Bad arguments (as :func:`fnnsmc_cg.sim.simulate.simulate`).
    CompilerError
        ``backend="c"`` and the compiler is missing or fails.
    """

    def __init__(self, controller, scenario="nominal", *, duration: float | None = None, n_sub: int | None = None,
                 backend: str = "c", threads: int = 1, chunk: int | None = None, cse: bool = True):
        t0 = time.perf_counter()
        check_choice("backend", backend, ("c", "vm"), ConfigError)
        sc = get_scenario(scenario)
        self.ctrl: Controller = scenario_controller(resolve_controller(controller), sc)
        if duration is not None:
            sc = sc.with_duration(check_duration("duration", duration))
        if sc.n != self.ctrl.n:
            raise ConfigError(f"scenario: expected {self.ctrl.n} joints like the controller {self.ctrl.name!r}, "
                              f"got {sc.n}")
        self.scenario = sc
        self.Ts = self.ctrl.Ts
        check_duration("duration", sc.duration, self.Ts, MAX_SAMPLES)
        self.N = int(round(sc.duration / self.Ts))
        self.n_sub = DEFAULT_N_SUB if n_sub is None else check_int("n_sub", n_sub, 1, ConfigError)
        self.effects = loop_effects(sc, plant_models(sc)[0], self.Ts, self.n_sub, self.N) \
            if any(getattr(sc, k) is not None for k in ("sensing", "actuation", "limits")) else None
        self.nt = 1 if self.effects is None else 1 + self.effects.n_noise
        self.n_loop_state = self.ctrl.n_state + (0 if self.effects is None else self.effects.n_aux)
        self.threads = check_int("threads", threads, 1, ConfigError)
        K = DEFAULT_CHUNK if chunk is None else check_int("chunk", chunk, 1, ConfigError)
        self.K = min(K, self.N) if backend == "vm" else K
        self.backend = backend
        self.cse = bool(cse)
        self.param_names = PLANT_PARAM_NAMES
        self.theta0 = np.array([scenario_payload(sc), 1.0, 1.0])
        self.n_chunks = -(-self.N // self.K)
        self.t = np.arange(self.N) * self.Ts
        self._t_all = np.arange(self.n_chunks * self.K) * self.Ts
        reference = sc.reference_function()
        q_des, _, _ = reference.map(self.N)(self.t[None, :])
        self.q_des = np.array(q_des).T                       # (N, n): as simulate() records it
        self.sample = self._sample_function(sc, reference)
        if backend == "c":
            self.chunk_function = None
            self.function = CompiledLoop(self.sample)
        else:
            self.chunk_function = self.function = self._chunk_function(self.sample)
        self._mapped = {}
        self.build_time = time.perf_counter() - t0

    # -- construction --------------------------------------------------------------------------
    def _sample_function(self, sc: Scenario, reference: ca.Function) -> ca.Function:
        ctrl, n = self.ctrl, self.ctrl.n
        m0, m1 = plant_models(sc)
        plant = parametric_plant(m0, m1)
        fx = self.effects
        tw = ca.SX.sym("t", self.nt)
        t = tw[0] if fx is not None else tw
        x = ca.SX.sym("x", 2 * n)
        state = ca.SX.sym("state", self.n_loop_state)
        theta = ca.SX.sym("theta", len(PLANT_PARAM_NAMES))
        ins, names = [tw, x, state, theta], ["t", "x", "state", "theta"]
        params = None
        if ctrl.has_params:
            params = ca.SX.sym("params", len(ctrl.p0))
            ins.append(params)
            names.append("params")
        q, qd = x[:n], x[n:]
        q_des, qdot_des, qddot_des = reference(t)
        dist = sc.disturbance_function()
        if fx is None:
            tau, state_next, _log = step_call(ctrl, t, q, qd, q_des, qdot_des, qddot_des, state, params)
            x_next = rk4_hold(plant.bound(theta), dist, t, x, tau, ctrl.Ts, self.n_sub)
            tag = ""
        else:      # the effects of symbolic.control.sensing, as closed_loop_sample builds them
            import hashlib

            ns, n_meas = ctrl.n_state, fx.n_measure
            aux = state[ns:]
            q_seen, qd_seen, aux_m = fx.measure(q, qd, tw[1:], aux[:n_meas])
            tau, s_next, _log = step_call(ctrl, t, q_seen, qd_seen, q_des, qdot_des, qddot_des, state[:ns], params)
            Ts = params[ctrl.param_index("Ts")] if params is not None and "Ts" in ctrl.param_names else ctrl.Ts
            applied, aux_a = fx.actuate(tau, Ts, aux[n_meas:])
            arm = StoppedPlant(plant.bound(theta), fx) if fx.hard_stop else plant.bound(theta)
            x_next = rk4_hold(arm, dist, t, x, applied, ctrl.Ts, self.n_sub)
            state_next = ca.vertcat(s_next, *aux_m, *aux_a)
            tag = "_fx" + hashlib.sha256(repr(fx).encode()).hexdigest()[:8]
        base = f"{ctrl.name}_{sc.name}_{m0.name}_batch_r{self.n_sub}{tag}"
        # common subexpressions merged (the two payload models share their trigonometry, the RK4
        # stages their reference): about a fifth fewer instructions, the same values bit for bit
        outs = ca.cse([x_next, state_next, tau]) if self.cse else [x_next, state_next, tau]
        return ca.Function(f"{base}{'' if self.cse else '_nocse'}_sample", ins, outs, names,
                           ["x_next", "state_next", "tau"])

    def _chunk_function(self, sample: ca.Function) -> ca.Function:
        ctrl, n, K = self.ctrl, self.ctrl.n, self.K
        names = [sample.name_in(i) for i in range(sample.n_in())]
        ins = [sample.sparsity_in(i) for i in range(sample.n_in())]
        base = f"{sample.name()[:-len('_sample')]}_k{K}"
        acc = sample.mapaccum(f"{base}_acc", K, [1, 2], [0, 1])
        T = ca.MX.sym("t", self.nt, K)
        x0 = ca.MX.sym("x0", 2 * n)
        s0 = ca.MX.sym("state0", self.n_loop_state)
        k_state = ca.MX.sym("k_state")
        extra = [ca.MX.sym(nm, s.shape) for nm, s in zip(names[3:], ins[3:])]
        X, S, U = acc(T, x0, s0, *extra)
        s_out = S[:, k_state] if self.n_loop_state > 0 else s0
        return ca.Function(base, [T, x0, s0, k_state, *extra], [X, s_out, U],
                           ["t", "x0", "state0", "k_state", *names[3:]], ["X", "state_out", "tau"])

    def _map(self, B: int) -> ca.Function:
        if B not in self._mapped:
            # a map of the loaded library, t and k_state shared by the runs: evaluated by CasADi
            # (threads when threads > 1), nothing generated or compiled
            par = "thread" if self.threads > 1 else "serial"
            self._mapped[B] = self.function if B == 1 else self.function.map(
                f"{self.function.name()}_map{B}", par, B, [0, 3], [])
        return self._mapped[B]

    # -- evaluation ----------------------------------------------------------------------------
    def _columns(self, name: str, value, default, rows: int, B: int | None, finite: bool = True) -> np.ndarray:
        a = np.array(default if value is None else value, dtype=float)
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != rows:
            raise ConfigError(f"{name}: expected shape ({rows},) or (B, {rows}), got {np.shape(value)}")
        if B is not None and a.shape[0] not in (1, B):
            raise ConfigError(f"{name}: expected {B} rows like the other inputs, got {a.shape[0]}")
        if finite and not np.all(np.isfinite(a)):
            raise ConfigError(f"{name}: expected finite numbers, got {value!r}")
        return a

    def _state0(self, xs: np.ndarray) -> np.ndarray:
        """The loop's initial state per run (B, n_loop_state): the controller's, then the effects'."""
        s0 = np.empty((xs.shape[0], self.n_loop_state))
        s0[:, :self.ctrl.n_state] = np.asarray(self.ctrl.x0, dtype=float)
        if self.effects is not None:
            n = self.ctrl.n
            for b in range(xs.shape[0]):
                s0[b, self.ctrl.n_state:] = self.effects.initial_aux(xs[b, :n], xs[b, n:])
        return s0

    def _times(self, M: int, key, scale: float) -> np.ndarray:
        """The per-sample input of ``M`` samples: the times, then the noise numbers of ``key`` times ``scale``."""
        if self.nt == 1:
            return self._t_all[:M] if M <= self._t_all.size else np.arange(M) * self.Ts
        t = np.empty((M, self.nt))
        t[:, 0] = np.arange(M) * self.Ts
        noise_into(t[:, 1:], key, 0)
        if scale != 1.0:
            t[:, 1:] *= scale
        return t

    def run(self, theta=None, x0=None, params=None, noise_keys=None, noise_scale=None) -> BatchResult:
        """Evaluate ``B`` runs in one call per chunk.

        Parameters
        ----------
        theta : array-like, shape (3,) or (B, 3), optional
            ``[payload [kg], friction_scale, disturbance_scale]`` per run (default :attr:`theta0`).
        x0 : array-like, shape (2n,) or (B, 2n), optional
            Initial plant state ``[q; qdot]`` per run (default the scenario's).
        params : array-like, shape (n_params,) or (B, n_params), optional
            The controller's run-time parameters per run (default ``ctrl.p0``; e.g. rows of
            ``ctrl.param_vector(Kp=60.0)``), checked by ``ctrl.check_params``; ``Ts`` must stay
            the controller's.  Only for a controller whose step takes them.
        noise_keys : sequence, optional
            With measurement noise: per run the key of its noise numbers (an int or a tuple of ints,
            :func:`symbolic.control.sensing.noise_into`; default the scenario's ``noise_seed``).
        noise_scale : array-like, shape (B,), optional
            With measurement noise: a factor of the noise per run (default 1), >= 0.

        Returns
        -------
        BatchResult
            ``B`` = the largest number of rows given (1 when all are single vectors).

        Raises
        ------
        ConfigError
            Wrong shapes, non-finite values, ``params`` for a controller without them, parameters
            out of their ranges, another ``Ts``.
        """
        ctrl, n = self.ctrl, self.ctrl.n
        if params is not None and not ctrl.has_params:
            raise ConfigError(f"params: the controller {ctrl.name!r} takes no run-time parameters")
        th = self._columns("theta", theta, self.theta0, 3, None)
        xs = self._columns("x0", x0, self.scenario.x0, 2 * n, None)
        # params may hold inf (a limit that is off): their ranges are checked by ctrl.check_params below
        ps = self._columns("params", params, ctrl.p0, len(ctrl.p0), None, finite=False) if ctrl.has_params else None
        B = max(th.shape[0], xs.shape[0], 1 if ps is None else ps.shape[0])
        th = self._columns("theta", th, None, 3, B)
        xs = self._columns("x0", xs, None, 2 * n, B)
        # every buffer in the layout of the mapped Function: a (rows, B) or (rows, B K) column-major
        # argument is a C-contiguous (B, rows) or (B, K, rows) array, so nothing is converted per chunk
        extra = [np.array(np.broadcast_to(th, (B, 3)), order="C")]
        if ctrl.has_params:
            ps = self._columns("params", ps, None, len(ctrl.p0), B, finite=False)
            for row in ps:
                ctrl.check_params(row)
            if "Ts" in ctrl.param_names and np.any(ps[:, ctrl.param_names.index("Ts")] != self.Ts):
                raise ConfigError(f"params: Ts must stay the batch's sample time {self.Ts:g} s (the plant is "
                                  "integrated over it and the runs are sampled at it); build another BatchRollout")
            extra.append(np.array(np.broadcast_to(ps, (B, ps.shape[1])), order="C"))
        N, K, ns = self.N, self.K, self.n_loop_state
        noise = self._noise(B, noise_keys, noise_scale)
        if self.backend == "c":
            return self._run_loop(B, xs, extra, noise)
        M = self.n_chunks * K
        X = np.empty((B, M + 1, 2 * n))
        X[:, 0] = xs
        U = np.empty((B, M, n))
        x_in = np.empty((B, 2 * n))
        s_in = self._state0(np.broadcast_to(xs, (B, 2 * n)))
        s_out = np.empty((B, ns))
        k_state = np.empty(1)
        Xc = np.empty((B, K, 2 * n))
        Uc = np.empty((B, K, n))
        buf, f_eval = self._map(B).buffer()
        for i, arr in enumerate([x_in, s_in, k_state, *extra]):
            buf.set_arg(i + 1, memoryview(arr))
        for i, arr in enumerate([Xc, s_out, Uc]):
            buf.set_res(i, memoryview(arr))
        t_loop = time.perf_counter()
        t_all = self._t_all if noise is None else self._times(self.n_chunks * K, *noise[0])
        for c in range(self.n_chunks):
            a, b = c * K, (c + 1) * K
            k_state[0] = min(K, N - a) - 1
            x_in[:] = X[:, a]
            buf.set_arg(0, memoryview(np.ascontiguousarray(t_all[a:b])))
            f_eval()
            X[:, a + 1:b + 1] = Xc
            U[:, a:b] = Uc
            s_in[:] = s_out
        loop_time = time.perf_counter() - t_loop
        return BatchResult(t=self.t, q=X[:, :N, :n], qdot=X[:, :N, n:], q_des=self.q_des, tau=U[:, :N],
                           x_final=X[:, N].copy(), state_final=s_in[:, :ctrl.n_state].copy(),
                           Ts=self.Ts, loop_time=loop_time)

    def _noise(self, B: int, keys, scale):
        """Per run ``(noise key, scale)``, or None without measurement noise (then keys and scales are refused)."""
        if self.nt == 1:
            if keys is not None or scale is not None:
                raise ConfigError("noise_keys/noise_scale: the scenario has no measurement noise ([sensing] noise)")
            return None
        keys = [self.effects.noise_seed] * B if keys is None else list(keys)
        if len(keys) != B:
            raise ConfigError(f"noise_keys: expected {B} keys (one per run), got {len(keys)}")
        sc = np.ones(B) if scale is None else np.broadcast_to(np.asarray(scale, dtype=float), (B,))
        if not (np.isfinite(sc).all() and (sc >= 0).all()):
            raise ConfigError(f"noise_scale: expected finite numbers >= 0, got {scale!r}")
        if self.backend == "vm" and B > 1 and (len(set(map(repr, keys))) > 1 or len(set(sc.tolist())) > 1):
            raise ConfigError("noise_keys/noise_scale: the VM backend runs every run on the same noise; use "
                              "backend 'c' for a noise per run")
        return [(k, float(v)) for k, v in zip(keys, sc)]

    def _run_loop(self, B: int, xs: np.ndarray, held: list, noise=None) -> BatchResult:
        """The ``"c"`` backend: one loop call per run over all its samples, the runs split into
        ``threads`` slices.  Each run's trajectory is written into its rows ``1 .. N`` of ``X``
        (a C-contiguous block), so ``q`` and ``qdot`` are views, as in the VM path."""
        ctrl, n, N = self.ctrl, self.ctrl.n, self.N
        X = np.empty((B, N + 1, 2 * n))
        X[:, 0] = xs
        s0 = self._state0(np.broadcast_to(xs, (B, 2 * n)))
        U = np.empty((B, N, n))
        s_out = np.empty((B, self.n_loop_state))
        T = min(self.threads, B)
        cuts = [B * i // T for i in range(T + 1)]

        def part(i: int) -> None:
            work = self.function.work()
            for b in range(cuts[i], cuts[i + 1]):
                t = self.t if noise is None else self._times(N, *noise[b])
                self.function(t, X[b, :1], s0[b:b + 1], [h[b:b + 1] for h in held], N - 1, X[b:b + 1, 1:],
                              s_out[b:b + 1], [U[b:b + 1]], work)
        t_loop = time.perf_counter()
        if T == 1:
            part(0)
        else:
            with ThreadPoolExecutor(T) as pool:
                list(pool.map(part, range(T)))
        loop_time = time.perf_counter() - t_loop
        return BatchResult(t=self.t, q=X[:, :N, :n], qdot=X[:, :N, n:], q_des=self.q_des, tau=U,
                           x_final=X[:, N].copy(), state_final=s_out[:, :ctrl.n_state], Ts=self.Ts,
                           loop_time=loop_time)
