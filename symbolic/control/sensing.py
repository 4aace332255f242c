"""What the controller sees and what the plant gets: sensing, actuation and hard joint stops of the loop.

:class:`LoopEffects` describes, per joint, the effects between the plant and the controller step
that :func:`symbolic.control.closed_loop.closed_loop_sample` builds into the closed-loop sample (so
they run inside the compiled loop and the VM alike).  At sample ``k``, joint ``i``::

    y_k     = Q_r(q_k + sigma w_k)                 # measured position: Gaussian noise, then encoder
    Q_r(v)  = r floor(v / r + 1/2)                 # quantisation to the resolution r [rad or m]
    q_seen  = y_{k-d}, qdot_seen = qdot_{k-d}      # measurement delay of d samples
    u_k     = step(t_k, q_seen, qdot_seen, ...)    # the controller's command (recorded as tau)
    u_q     = Q_dtau(u_k)                          # torque quantisation (step dtau [N m])
    u_d     = u_q at k - d_a                       # actuator delay of d_a samples (0 before)
    tau_k   = a tau_{k-1} + (1 - a) u_d,  a = exp(-Ts / T_a)   # first-order actuator lag
    x_{k+1} = RK4^{n_sub}(x_k; tau_k held, + the hard stops)

``w_k`` are standard normal numbers generated before the run from the seed
(:func:`noise_block`), passed to the sample as rows of its time input (``[t; w]``), so every
backend sees the same numbers.  ``qdot_seen`` is the plant's exact velocity (delayed); a velocity
estimator (:mod:`symbolic.control.estimator`) is part of the controller, which then ignores it.
The delay buffers start filled with ``Q_r(q_0)`` and ``qdot_0``; the actuator's delay buffer and
lag start at 0 N m.  The actuator lag is the exact discretisation of ``T_a tau' = u - tau`` for an
input held over the sample, the applied torque itself held (zero-order) over the sample.

Hard stops (``hard_stop``): beyond a position limit the joint meets a one-sided spring-damper,
added to the joint torque inside every RK4 stage::

    pen_hi = q - q_max > 0:  tau_stop = min(0, -(K pen_hi + D qdot))
    pen_lo = q_min - q > 0:  tau_stop = max(0,  K pen_lo - D qdot)

(it pushes, never pulls: no sticking to the stop).  RK4 is stable for ``h |lambda| <= 2.785``:
:func:`default_stop_gains` picks ``K = m (omega_c)^2``, ``D = 2 m omega_c`` with
``omega_c = 0.5 / h`` (critically damped, ``h lambda = -0.5``) for the joint's effective mass
``m = 1 / (M^-1)_ii`` at ``q0``.

With every effect off (:attr:`LoopEffects.active` False) the sample is exactly the one without
effects (the same expression graph).
"""
from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from symbolic.errors import ConfigError

__all__ = ["LoopEffects", "NOISE_BLOCK", "noise_block", "noise_rows", "noise_into", "clear_noise_cache", "NOISE_CACHE_BYTES", "quantise", "default_stop_gains",
           "StoppedPlant"]

#: Samples per independently seeded block of measurement noise: the numbers of samples
#: ``[b NOISE_BLOCK, (b + 1) NOISE_BLOCK)`` come from ``numpy.random.default_rng([seed, b])``, so
#: any chunk of any backend draws the same numbers without generating the whole run.
NOISE_BLOCK = 1000
#: Largest delay of a measurement or of the actuator [samples] (each delayed sample is a state entry).
MAX_DELAY = 10_000


def _vec(name: str, value, n: int, *, integer: bool = False, minimum: float = 0.0) -> tuple:
    if value is None:
        return (0,) * n if integer else (0.0,) * n
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        value = (value,) * n
    vals = tuple(value)
    if len(vals) != n:
        raise ConfigError(f"{name}: expected {n} entries (one per joint), got {len(vals)}")
    out = []
    for i, v in enumerate(vals):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ConfigError(f"{name}[{i}]: expected a number, got {v!r}")
        if integer and not float(v).is_integer():
            raise ConfigError(f"{name}[{i}]: expected a whole number of samples, got {v!r}")
        if not math.isfinite(float(v)):
            raise ConfigError(f"{name}[{i}]: expected a finite number, got {v!r}")
        if not float(v) >= minimum:
            raise ConfigError(f"{name}[{i}]: expected a number >= {minimum:g}, got {v!r}")
        if integer and v > MAX_DELAY:
            raise ConfigError(f"{name}[{i}]: expected at most {MAX_DELAY} samples, got {v!r}")
        out.append(int(v) if integer else float(v))
    return tuple(out)


@dataclass(frozen=True)
class LoopEffects:
    """The sensing, actuation and hard-stop effects of a closed loop (module docstring), per joint.

    Attributes
    ----------
    n : int
        Number of joints.
    resolution : tuple of float
        Encoder resolution [rad or m], >= 0 (0: no quantisation).
    noise_std : tuple of float
        Standard deviation of the Gaussian position noise [rad or m], >= 0 (0: none).
    noise_seed : int
        Seed of the noise numbers (:func:`noise_block`), >= 0.
    delay : tuple of int
        Measurement delay [samples], >= 0.
    actuator_lag : tuple of float
        Time constant ``T_a`` of the first-order actuator lag [s], >= 0 (0: none).
    actuator_delay : tuple of int
        Actuator delay [samples], >= 0.
    torque_step : tuple of float
        Torque quantisation step [N m], >= 0 (0: none).
    hard_stop : bool
        Whether the plant meets spring-damper stops beyond ``q_min`` / ``q_max``.
    delay_velocity : bool
        Whether the exact velocity the controller is given is delayed like the position (default
        True); False when a velocity estimator inside the controller ignores it (no buffer kept).
    q_min, q_max : tuple of float
        The stops [rad or m] (``-inf`` / ``inf``: no stop on that side); with ``hard_stop``.
    stop_stiffness, stop_damping : tuple of float
        ``K`` [N m/rad] and ``D`` [N m s/rad] of the stops, > 0 (:func:`default_stop_gains`).
    """

    n: int
    resolution: tuple = None
    noise_std: tuple = None
    noise_seed: int = 0
    delay: tuple = None
    actuator_lag: tuple = None
    actuator_delay: tuple = None
    torque_step: tuple = None
    hard_stop: bool = False
    delay_velocity: bool = True
    q_min: tuple = None
    q_max: tuple = None
    stop_stiffness: tuple = None
    stop_damping: tuple = None
    _names: tuple = field(default=(), repr=False, compare=False)

    def __post_init__(self):
        n = self.n
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"n: expected the joint count, an integer >= 1, got {n!r}")
        for key in ("resolution", "noise_std", "actuator_lag", "torque_step"):
            object.__setattr__(self, key, _vec(key, getattr(self, key), n))
        for key in ("delay", "actuator_delay"):
            object.__setattr__(self, key, _vec(key, getattr(self, key), n, integer=True))
        s = self.noise_seed
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise ConfigError(f"noise_seed: expected an integer >= 0, got {s!r}")
        object.__setattr__(self, "noise_seed", int(s))
        if not isinstance(self.delay_velocity, bool):
            raise ConfigError(f"delay_velocity: expected true or false, got {self.delay_velocity!r}")
        if not isinstance(self.hard_stop, bool):
            raise ConfigError(f"hard_stop: expected true or false, got {self.hard_stop!r}")
        if self.hard_stop:
            lo = tuple(-math.inf if v is None else float(v) for v in (self.q_min or (None,) * n))
            hi = tuple(math.inf if v is None else float(v) for v in (self.q_max or (None,) * n))
            if len(lo) != n or len(hi) != n:
                raise ConfigError(f"hard_stop: expected q_min and q_max of {n} entries, got {len(lo)} and {len(hi)}")
            if not all(a < b for a, b in zip(lo, hi)):
                raise ConfigError(f"hard_stop: expected q_min < q_max per joint, got {lo} and {hi}")
            object.__setattr__(self, "q_min", lo)
            object.__setattr__(self, "q_max", hi)
            for key in ("stop_stiffness", "stop_damping"):
                v = _vec(key, getattr(self, key), n)
                if not all(x > 0 for x in v):
                    raise ConfigError(f"{key}: expected numbers > 0 per joint (hard_stop), got {v}")
                object.__setattr__(self, key, v)

    @property
    def measures(self) -> bool:
        """Whether the measurement path (noise, encoder, delay) is not the identity."""
        return any(self.resolution) or any(self.noise_std) or any(self.delay)

    @property
    def actuates(self) -> bool:
        """Whether the actuation path (quantisation, delay, lag) is not the identity."""
        return any(self.torque_step) or any(self.actuator_delay) or any(self.actuator_lag)

    @property
    def active(self) -> bool:
        """Whether any effect is on (False: the sample is the one without effects)."""
        return self.measures or self.actuates or self.hard_stop

    @property
    def n_noise(self) -> int:
        """Rows of noise numbers per sample after ``t`` in the sample's time input (n, or 0 without noise)."""
        return self.n if any(self.noise_std) else 0

    @property
    def n_aux(self) -> int:
        """State entries the effects add after the controller's state."""
        return self.n_measure + sum(self.actuator_delay) + sum(1 for a in self.actuator_lag if a > 0)

    @property
    def n_measure(self) -> int:
        """State entries of the measurement delay buffers (position, and velocity with ``delay_velocity``)."""
        return (2 if self.delay_velocity else 1) * sum(self.delay)

    def aux_names(self) -> tuple:
        """Names of the added state entries (in order)."""
        out = []
        for key in ("q", "qdot") if self.delay_velocity else ("q",):
            for i, d in enumerate(self.delay):
                out += [f"delay_{key}[{i}][{j}]" for j in range(d)]
        for i, d in enumerate(self.actuator_delay):
            out += [f"delay_u[{i}][{j}]" for j in range(d)]
        out += [f"tau_lag[{i}]" for i, a in enumerate(self.actuator_lag) if a > 0]
        return tuple(out)

    def initial_aux(self, q0, qdot0) -> np.ndarray:
        """The added state at the start: the delay buffers hold ``Q_r(q0)``, ``qdot0``; the actuator's are 0.

        Parameters
        ----------
        q0 : array_like, shape (n,)
            Initial joint positions [rad or m].
        qdot0 : array_like, shape (n,)
            Initial joint velocities [rad/s or m/s].

        Returns
        -------
        numpy.ndarray
            The measurement delay buffers, then the actuator's (delay buffer and lag, 0 N m).
        """
        q0, qdot0 = np.asarray(q0, float), np.asarray(qdot0, float)
        y0 = quantise(q0, self.resolution)
        out = []
        for i, d in enumerate(self.delay):
            out += [y0[i]] * d
        if self.delay_velocity:
            for i, d in enumerate(self.delay):
                out += [qdot0[i]] * d
        out += [0.0] * (sum(self.actuator_delay) + sum(1 for a in self.actuator_lag if a > 0))
        return np.array(out, dtype=float)

    def describe(self) -> dict:
        """The effects that are on, as plain data (for JSON and reports)."""
        out = {}
        for key in ("resolution", "noise_std", "delay", "actuator_lag", "actuator_delay", "torque_step"):
            v = getattr(self, key)
            if any(v):
                out[key] = list(v)
        if any(self.noise_std):
            out["noise_seed"] = self.noise_seed
        if self.hard_stop:
            out["hard_stop"] = {"stiffness": list(self.stop_stiffness), "damping": list(self.stop_damping)}
        return out

    # -- the symbolic pieces (closed_loop_sample) ----------------------------------------------
    def measure(self, q, qd, w, aux):
        """``(q_seen, qdot_seen, aux_next_measurement)`` of one sample (SX).

        Parameters
        ----------
        q : casadi.SX, shape (n, 1)
            The plant's joint positions [rad or m].
        qd : casadi.SX, shape (n, 1)
            The plant's joint velocities [rad/s or m/s].
        w : casadi.SX, shape (n, 1)
            This sample's standard normal numbers (the noise rows of the time input).
        aux : casadi.SX
            The measurement part of the added state (the delay buffers).

        Returns
        -------
        tuple of casadi.SX
            What the controller sees (noise, quantisation, delay applied) and the buffers' next value.
        """
        n = self.n
        y = []
        for i in range(n):
            yi = q[i]
            if self.noise_std[i] > 0:
                yi = yi + self.noise_std[i] * w[i]
            r = self.resolution[i]
            if r > 0:
                yi = r * ca.floor(yi / r + 0.5)
            y.append(yi)
        q_seen, qd_seen, nxt_q, nxt_qd = [], [], [], []
        off = 0
        D = sum(self.delay)
        for i, d in enumerate(self.delay):
            if d == 0:
                q_seen.append(y[i])
                qd_seen.append(qd[i])
                continue
            bq = aux[off:off + d]
            q_seen.append(bq[0])
            nxt_q.append(ca.vertcat(bq[1:], y[i]) if d > 1 else y[i])
            if self.delay_velocity:
                bv = aux[D + off:D + off + d]
                qd_seen.append(bv[0])
                nxt_qd.append(ca.vertcat(bv[1:], qd[i]) if d > 1 else qd[i])
            else:               # an estimator in the controller ignores it
                qd_seen.append(qd[i])
            off += d
        return ca.vertcat(*q_seen), ca.vertcat(*qd_seen), nxt_q + nxt_qd

    def actuate(self, u, Ts, aux):
        """``(tau_applied, aux_next_actuation)`` of one sample (SX); ``aux`` is the actuation part.

        Parameters
        ----------
        u : casadi.SX, shape (n, 1)
            The controller's command [N m or N].
        Ts : casadi.SX or float
            Sample time [s] (the lag's ``exp(-Ts / T_a)``).
        aux : casadi.SX
            The actuation part of the added state (delay buffer, lag state).

        Returns
        -------
        tuple of casadi.SX
            The torque the plant gets (quantised, delayed, lagged) and the actuation state's next value.
        """
        n = self.n
        out, nxt_d, nxt_l = [], [], []
        off = 0
        n_del = sum(self.actuator_delay)
        lag_i = 0
        for i in range(n):
            ui = u[i]
            st = self.torque_step[i]
            if st > 0:
                ui = st * ca.floor(ui / st + 0.5)
            d = self.actuator_delay[i]
            if d > 0:
                b = aux[off:off + d]
                nxt_d.append(ca.vertcat(b[1:], ui) if d > 1 else ui)
                ui = b[0]
                off += d
            T = self.actuator_lag[i]
            if T > 0:
                a = ca.exp(-Ts / T)
                prev = aux[n_del + lag_i]
                ui = a * prev + (1 - a) * ui
                nxt_l.append(ui)
                lag_i += 1
            out.append(ui)
        return ca.vertcat(*out), nxt_d + nxt_l


def quantise(v, resolution) -> np.ndarray:
    """``r floor(v / r + 1/2)`` per entry where ``r > 0`` (NumPy; the symbolic sample uses the same formula).

    Parameters
    ----------
    v : array_like
        The values [rad, m or N m].
    resolution : array_like
        The step ``r`` per entry, in the units of ``v`` (broadcast); 0 leaves the entry as it is.

    Returns
    -------
    numpy.ndarray
        ``v`` rounded to the nearest multiple of ``r``.
    """
    v = np.array(v, dtype=float)
    for i, r in enumerate(resolution):
        if r > 0:
            v[..., i] = r * np.floor(v[..., i] / r + 0.5)
    return v


def _key(seed) -> list:
    """A noise key: an int >= 0 or a tuple of them (a sweep's ``(noise_seed, seed, run)``)."""
    parts = list(seed) if isinstance(seed, (tuple, list)) else [seed]
    if not parts or any(isinstance(p, bool) or not isinstance(p, (int, np.integer)) or p < 0 for p in parts):
        raise ConfigError(f"noise key: expected an integer >= 0 or a tuple of them, got {seed!r}")
    return [int(p) for p in parts]


def noise_block(seed, block: int, n: int) -> np.ndarray:
    """The standard normal numbers of samples ``[block NOISE_BLOCK, (block + 1) NOISE_BLOCK)``.

    Drawn from ``numpy.random.default_rng([*key, block])``.

    Parameters
    ----------
    seed : int or tuple of int
        The run's noise seed.
    block : int
        The block index (>= 0).
    n : int
        Numbers per sample (the joints).

    Returns
    -------
    numpy.ndarray, shape (NOISE_BLOCK, n)
        One row per sample of the block.
    """
    return np.random.default_rng([*_key(seed), int(block)]).standard_normal((NOISE_BLOCK, n))


def noise_rows(seed: int, a: int, m: int, n: int) -> np.ndarray:
    """The standard normal numbers of the samples ``a`` to ``a + m - 1`` (:func:`noise_block`).

    Parameters
    ----------
    seed : int
        The run's noise seed.
    a : int
        The first sample (>= 0).
    m : int
        Number of samples.
    n : int
        Numbers per sample (the joints).

    Returns
    -------
    numpy.ndarray, shape (m, n)
        One row per sample, the same numbers whatever chunk asks for them.
    """
    out = np.empty((m, n))
    noise_into(out, seed, a)
    return out


def noise_into(out: np.ndarray, seed: int, a: int) -> None:
    """Write the standard normal numbers of the samples ``a`` to ``a + m - 1`` into ``out``.

    ``out`` may be a strided view (the noise rows of a loop's time input); the numbers are those of
    :func:`noise_block`.

    Parameters
    ----------
    out : numpy.ndarray, shape (m, n)
        Written in place.
    seed : int
        The run's noise seed.
    a : int
        The first sample (>= 0).
    """
    m, n = out.shape
    key = tuple(_key(seed))
    k = a
    while k < a + m:
        b = k // NOISE_BLOCK
        lo = k - b * NOISE_BLOCK
        take = min(NOISE_BLOCK - lo, a + m - k)
        out[k - a:k - a + take] = _cached_block(key, b, n)[lo:lo + take]
        k += take


#: The noise blocks drawn in this process, newest last (at most NOISE_CACHE_BYTES): a repeated run
#: (a tuning loop, a benchmark, the runs of a sweep on one key) draws nothing again.
_NOISE_CACHE: "OrderedDict[tuple, np.ndarray]" = OrderedDict()
#: Bytes of noise numbers kept by :func:`noise_into` (8 MB: 512 s of a 2-joint run, 170 s of 6 joints).
NOISE_CACHE_BYTES = 8 << 20
_NOISE_LOCK = threading.Lock()


def _cached_block(key: tuple, b: int, n: int) -> np.ndarray:
    ck = (key, int(b), int(n))
    with _NOISE_LOCK:
        hit = _NOISE_CACHE.get(ck)
        if hit is not None:
            _NOISE_CACHE.move_to_end(ck)
            return hit
    block = np.random.default_rng([*key, int(b)]).standard_normal((NOISE_BLOCK, n))
    block.flags.writeable = False
    with _NOISE_LOCK:
        _NOISE_CACHE[ck] = block
        while len(_NOISE_CACHE) * NOISE_BLOCK * n * 8 > NOISE_CACHE_BYTES and len(_NOISE_CACHE) > 1:
            _NOISE_CACHE.popitem(last=False)
    return block


def clear_noise_cache() -> None:
    """Forget the noise blocks drawn in this process (the next run draws them again)."""
    with _NOISE_LOCK:
        _NOISE_CACHE.clear()


def default_stop_gains(model, q0, h: float) -> tuple:
    """``(K, D)`` of the hard stops: critically damped at ``h omega_c = 0.5`` for the effective mass at ``q0``.

    Parameters
    ----------
    model : RobotModel
        The plant.
    q0 : array-like, shape (n,)
        The configuration the effective masses ``1 / (M^-1)_ii`` are taken at [rad or m].
    h : float
        The RK4 sub-step [s].

    Returns
    -------
    (tuple of float, tuple of float)
        ``K = m omega_c^2`` [N m/rad] and ``D = 2 m omega_c`` [N m s/rad] per joint.
    """
    Minv = np.linalg.inv(np.array(model.M(np.asarray(q0, float)), dtype=float))
    m = 1.0 / np.diag(Minv)
    wc = 0.5 / float(h)
    return tuple(float(v) for v in m * wc * wc), tuple(float(v) for v in 2.0 * m * wc)


class StoppedPlant:
    """A plant with the one-sided spring-damper stops of :class:`LoopEffects` added to the joint torque.

    ``n`` and ``forward(q, qdot, tau, De)`` like a RobotModel (module docstring).

    Parameters
    ----------
    plant : RobotModel
        The arm without stops.
    effects : LoopEffects
        Gives the stop positions and the spring and damper gains (``hard_stop``).
    """

    def __init__(self, plant, effects: LoopEffects):
        self.plant, self.effects, self.n = plant, effects, plant.n

    def stop_torque(self, q, qd):
        e = self.effects
        out = []
        for i in range(self.n):
            ti = ca.SX(0)
            K, D = e.stop_stiffness[i], e.stop_damping[i]
            if math.isfinite(e.q_max[i]):
                pen = q[i] - e.q_max[i]
                ti = ti + (pen > 0) * ca.fmin(0, -(K * pen + D * qd[i]))
            if math.isfinite(e.q_min[i]):
                pen = e.q_min[i] - q[i]
                ti = ti + (pen > 0) * ca.fmax(0, K * pen - D * qd[i])
            out.append(ti)
        return ca.vertcat(*out)

    def forward(self, q, qdot, tau, De):
        return self.plant.forward(q, qdot, tau + self.stop_torque(q, qdot), De)
