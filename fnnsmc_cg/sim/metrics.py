"""Tracking and control-effort metrics of a closed-loop run, per joint.

Every metric is computed per joint from the recorded samples ``k = 0..N-1`` at ``t_k = k Ts``
(the tracking error ``e_k = q_des(t_k) - q_k`` of eq. (12) and the torque ``tau_k``, which is
held constant over ``[t_k, t_k + Ts]``), over the whole run unless a window is given.  With a
window ``[t_a, t_b)`` only the samples with ``t_a <= t_k < t_b`` count (times stay absolute).

Definitions (``K`` = the set of samples counted, ``|K|`` their number):

``rms_error`` [rad]
    ``sqrt(mean_K e_k^2)``.
``iae`` [rad s]
    Integral of absolute error, ``sum_K |e_k| Ts`` (rectangle rule on the sampling grid).
``itae`` [rad s^2]
    Integral of time-weighted absolute error, ``sum_K t_k |e_k| Ts`` (absolute time ``t_k``).
``max_error`` [rad]
    ``max_K |e_k|``.
``max_error_last_half`` [rad]
    ``max |e_k|`` over the samples of K in the second half of its time span
    (``t_k >= (t_first + t_last + Ts) / 2``): the steady-state error once transients are over.
``settling_time`` [s]
    The first ``t_k`` in K after which ``|e|`` stays strictly below ``band`` until the end of K
    (``band`` default :data:`DEFAULT_BAND` = 0.01 rad), for at least ``hold`` (default
    :data:`DEFAULT_HOLD` = 1 s); ``t_first`` if it never leaves the band; ``inf`` when the last
    sample is outside the band or the error stays inside for less than ``hold`` at the end
    (written as the string ``"inf"`` by :meth:`Metrics.to_dict`, the rule of :mod:`symbolic.jsonable`).
``rms_torque`` [N m]
    ``sqrt(mean_K tau_k^2)``.
``max_torque`` [N m]
    ``max_K |tau_k|``.
``control_energy`` [N^2 m^2 s]
    ``integral tau^2 dt = sum_K tau_k^2 Ts``; exact for the zero-order-held torque (not a
    mechanical energy: the usual quadratic control-effort measure).
``chattering_index`` [N m per sample]
    ``mean |tau_k - tau_{k-1}|`` over the consecutive pairs inside K: the average torque jump
    per sample; a smooth torque gives O(Ts * ``|dtau/dt|``), switching gives O(switching amplitude).
``hf_energy_fraction`` [-]
    Fraction of the torque's energy (its mean removed) at frequencies above ``cutoff_hz``
    (default :data:`DEFAULT_CUTOFF_HZ` = 20 Hz): ``sum_{f > fc} |X_f|^2 / sum_{f > 0} |X_f|^2`` of
    the one-sided FFT ``X`` (``numpy.fft.rfft``) of ``tau_k - mean(tau)``; 0 for a constant torque.
    20 Hz lies well above every deliberate signal of the scenarios (reference 0.5 Hz, the
    disturbances 0.16 Hz and 2.4 Hz, and their first harmonics) and well below the Nyquist
    frequency 500 Hz at Ts = 1 ms, where sample-rate switching (chattering) puts its energy.

Non-finite samples and diverged runs
------------------------------------
A sample whose error or torque is not finite (NaN or +-inf) counts as *infinitely large*: it is
outside every band (so a run that ends non-finite never settles), and every sum or maximum it
enters is ``inf`` (``hf_energy_fraction`` is ``nan``, undefined).  :attr:`Metrics.diverged` then
records the first such sample, ``{"t": t_k, "reason": "non-finite"}`` (None when every sample
counted is finite).  A simulation that diverged (:attr:`fnnsmc_cg.sim.simulate.SimulationResult.diverged`,
non-finite or beyond its stated bound) stops there; over any window reaching past the divergence
time its metrics are those of an unbounded error: every sum and maximum ``inf``, ``settling_time``
``inf`` (never), ``hf_energy_fraction`` ``nan``, and ``diverged`` is the run's record.

Metrics-only (streaming) computation
------------------------------------
:class:`MetricsStream` computes the same metrics chunk by chunk in memory that does not grow
with the run (``simulate(..., log=False)``): every metric equals :func:`metrics_from_signals`
up to the order of floating-point summation (measured: 1.3e-14 relative at most over the 15
paper runs), except ``hf_energy_fraction``, which is ``nan`` there: it is defined by the FFT of
the whole torque signal, edges included (the first sample's jump and the periodic wrap of the
FFT carry much of it: a Welch estimate over 1 s segments was off by up to 4 orders of magnitude
on PID), which needs the whole signal.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from symbolic.errors import ConfigError, check_finite
from symbolic.jsonable import jsonable

__all__ = [
    "DEFAULT_BAND",
    "DEFAULT_CUTOFF_HZ",
    "DEFAULT_HOLD",
    "METRIC_NAMES",
    "Metrics",
    "compute_metrics",
    "metrics_from_signals",
    "diverged_metrics",
    "MetricsStream",
    "LimitWatch",
    "settling_time",
    "hf_energy_fraction",
]

#: Settling band [rad]: 0.01 rad = 0.57 deg, 2 % of the 0.5 rad reference amplitude.
DEFAULT_BAND = 0.01
#: Minimum time inside the band [s] for a settling time: half a period of the paper's 0.5 Hz
#: reference, far longer than a zero crossing of an oscillating error, so that an error that only
#: dips into the band at the end of a run does not count as settled.
DEFAULT_HOLD = 1.0
#: High-frequency cut-off [Hz] of ``hf_energy_fraction`` (see the module docstring).
DEFAULT_CUTOFF_HZ = 20.0

METRIC_NAMES = ("rms_error", "iae", "itae", "max_error", "max_error_last_half", "settling_time",
                "rms_torque", "max_torque", "control_energy", "chattering_index", "hf_energy_fraction")


@dataclass(frozen=True)
class Metrics:
    """Per-joint metrics of one run (see the module docstring for each definition).

    Attributes
    ----------
    rms_error, iae, itae, max_error, max_error_last_half, settling_time, rms_torque, max_torque,
    control_energy, chattering_index, hf_energy_fraction : tuple of float
        One entry per joint; ``settling_time`` may be ``inf`` (never settled).
    window : tuple of (float, float or None)
        The time window ``[t_a, t_b)`` [s] the metrics were computed over (``t_b`` None: to the end).
    band : float
        Settling band [rad].
    cutoff_hz : float
        Cut-off of ``hf_energy_fraction`` [Hz].
    hold : float
        Minimum time inside the band for ``settling_time`` [s].
    diverged : dict or None
        ``{"t": t_k [s], "reason": "non-finite" | "bound", ...}`` when a counted sample is not
        finite or the run diverged inside the window (see the module docstring), else None.
    """

    rms_error: tuple
    iae: tuple
    itae: tuple
    max_error: tuple
    max_error_last_half: tuple
    settling_time: tuple
    rms_torque: tuple
    max_torque: tuple
    control_energy: tuple
    chattering_index: tuple
    hf_energy_fraction: tuple
    window: tuple = (0.0, None)
    band: float = DEFAULT_BAND
    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    hold: float = DEFAULT_HOLD
    diverged: dict | None = None
    limit_violations: tuple = ()

    def to_dict(self) -> dict:
        """``{metric name: [value per joint]}``, JSON-safe by the rule of :mod:`symbolic.jsonable`.

        Returns
        -------
        dict of str to list of (float or str)
            One key per name of :data:`METRIC_NAMES`, each a list with one entry per joint in the
            metric's unit (see the module docstring); ``inf``, ``-inf``, ``nan`` become the strings
            ``"inf"``, ``"-inf"``, ``"nan"`` (:func:`symbolic.jsonable.from_jsonable` reads them back).
        """
        return {name: jsonable(getattr(self, name)) for name in METRIC_NAMES}

    def settings(self) -> dict:
        """The settings the metrics were computed with (JSON-safe).

        Returns
        -------
        dict
            ``{"window": [t_a, t_b or None] [s], "band": [rad], "cutoff_hz": [Hz], "hold": [s]}``
            (None: no end of the window, "not applicable" in the rule of :mod:`symbolic.jsonable`).
        """
        return jsonable({"window": list(self.window), "band": self.band, "cutoff_hz": self.cutoff_hz,
                         "hold": self.hold})


def settling_time(t: np.ndarray, e: np.ndarray, band: float, hold: float = 0.0, Ts: float | None = None) -> float:
    """First ``t_k`` after which ``|e|`` stays below ``band`` to the end, for at least ``hold`` seconds.

    ``inf`` if the last sample is outside the band, or if the error entered the band for the last
    time less than ``hold`` before the end (a dip into the band at the end of a run is not settling).

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s], uniformly spaced.
    e : numpy.ndarray, shape (N,)
        Tracking error of one joint [rad] (eq. (12), ``e = q_d - q``).
    band : float, > 0
        Settling band [rad]; inside means ``|e_k| < band`` (a NaN or infinite sample is outside).
    hold : float, >= 0
        Minimum time inside the band [s], counted in samples of ``Ts``.
    Ts : float, optional
        Sample time [s] (default: ``t[1] - t[0]``, or 0 for a single sample).

    Returns
    -------
    float
        The settling time [s] (an entry of ``t``), or ``math.inf`` if the run never settles.
    """
    e = np.asarray(e, dtype=float)
    outside = np.flatnonzero(~(np.abs(e) < band))     # a NaN is outside the band too
    first_in = 0 if outside.size == 0 else outside[-1] + 1
    if first_in >= t.size:
        return math.inf
    if Ts is None:
        Ts = float(t[1] - t[0]) if t.size > 1 else 0.0
    # samples inside the band times Ts, with a relative slack against rounding of the count
    if (t.size - first_in) * Ts < hold * (1.0 - 1e-9):
        return math.inf
    return float(t[first_in])


def hf_energy_fraction(x: np.ndarray, Ts: float, cutoff_hz: float) -> float:
    """Fraction of the energy of ``x - mean(x)`` above ``cutoff_hz`` (one-sided ``rfft``); 0 if constant.

    Parameters
    ----------
    x : array_like, shape (N,)
        Sampled signal (typically one joint's torque [N m]; any unit, the result is a ratio).
    Ts : float
        Sample time [s], > 0.
    cutoff_hz : float
        Cut-off frequency [Hz]; bins with ``f > cutoff_hz`` count as high-frequency.

    Returns
    -------
    float
        ``sum_{f > cutoff} |X_f|^2 / sum_{f > 0} |X_f|^2`` in [0, 1] [-]; 0.0 for a constant
        signal, ``nan`` if the total energy is not finite.
    """
    x = np.asarray(x, dtype=float)
    X = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(x.size, Ts)
    p = np.abs(X) ** 2
    total = p[f > 0].sum()
    if total <= 0.0 or not math.isfinite(total):
        return 0.0 if total == 0.0 else math.nan
    return float(p[f > cutoff_hz].sum() / total)


def _signals(t, e, tau) -> tuple:
    """``t`` (N,), ``e`` and ``tau`` as float arrays of one shape (N, n) (a 1-D signal is one joint)."""
    t = check_finite("t", t, ConfigError)
    e = np.asarray(e, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if e.ndim == 1:
        e = e[:, None]
    if tau.ndim == 1:
        tau = tau[:, None]
    if t.ndim != 1 or e.shape[0] != t.size or tau.shape != e.shape:
        raise ConfigError(f"e: expected e and tau of shape ({t.size}, n) like t, got {e.shape} and {tau.shape}")
    return t, e, tau


def _window_mask(t: np.ndarray, window) -> tuple:
    """The samples ``t_a <= t_k < t_b`` of ``window`` (all for None) and the window as stored in Metrics."""
    if window is None:
        win = (float(t[0]) if t.size else 0.0, None)
        mask = np.ones(t.size, dtype=bool)
    else:
        if not isinstance(window, (tuple, list)) or len(window) != 2:
            raise ConfigError(f"window: expected (t_start, t_end or None), got {window!r}")
        a, b = window
        mask = t >= a
        if b is not None:
            if not b > a:
                raise ConfigError(f"window: expected t_end > t_start, got {window!r}")
            mask &= t < b
        win = (float(a), None if b is None else float(b))
    if not mask.any():
        raise ConfigError(f"window: expected at least one sample in {list(win)}, got none")
    return mask, win


def metrics_from_signals(t, e, tau, Ts: float, *, band: float = DEFAULT_BAND, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                         window: tuple | None = None, hold: float = DEFAULT_HOLD) -> Metrics:
    """Metrics of sampled signals.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s], uniformly spaced by ``Ts``.
    e : array_like, shape (N, n)
        Tracking error [rad].
    tau : array_like, shape (N, n)
        Torque [N m].
    Ts : float
        Sample time [s], > 0.
    band : float
        Settling band [rad], > 0.
    cutoff_hz : float
        Cut-off frequency [Hz], > 0.
    window : (t_a, t_b) or None
        Count only ``t_a <= t_k < t_b`` (``t_b`` None: to the end).
    hold : float
        Minimum time inside the band for ``settling_time`` [s], >= 0.

    Returns
    -------
    Metrics
        One value per joint for every metric of :data:`METRIC_NAMES`, with the settings used.
        Non-finite samples are flagged, not rejected: they count as infinitely large (outside every
        band, ``inf`` in every sum and maximum of their joint, ``hf_energy_fraction`` ``nan``) and
        ``Metrics.diverged`` gives the first one's time (module docstring).

    Raises
    ------
    ConfigError
        Bad shapes, non-finite ``t``, non-positive Ts/band/cutoff, a window without samples.
    """
    t, e, tau = _signals(t, e, tau)
    for name, v in (("Ts", Ts), ("band", band), ("cutoff_hz", cutoff_hz)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ConfigError(f"{name}: expected a number > 0, got {v!r}")
    if isinstance(hold, bool) or not isinstance(hold, (int, float)) or not math.isfinite(hold) or hold < 0:
        raise ConfigError(f"hold: expected a number >= 0, got {hold!r}")
    mask, win = _window_mask(t, window)
    tw, ew, uw = t[mask], e[mask], tau[mask]
    fin_e, fin_u = np.isfinite(ew), np.isfinite(uw)
    if fin_e.all() and fin_u.all():
        return _finite_metrics(tw, ew, uw, Ts, band, cutoff_hz, hold, win)
    # non-finite samples: each counts as infinitely large (the module docstring)
    bad_row = ~(fin_e.all(axis=1) & fin_u.all(axis=1))
    diverged = {"t": float(tw[np.argmax(bad_row)]), "reason": "non-finite"}
    with np.errstate(all="ignore"):
        m = _finite_metrics(tw, np.where(fin_e, ew, np.inf), np.where(fin_u, uw, np.inf), Ts, band, cutoff_hz,
                            hold, win)
    vals = {name: list(getattr(m, name)) for name in METRIC_NAMES}
    # with +inf in place of each non-finite sample, the sums and maxima are already inf (and
    # max_error_last_half stays finite when only the first half is non-finite); t_0 * inf and
    # inf - inf give nan in itae and the torque jumps, which are inf by the rule
    for j in range(ew.shape[1]):
        if not fin_e[:, j].all():
            vals["itae"][j] = math.inf
        if not fin_u[:, j].all():
            vals["chattering_index"][j] = math.inf
            vals["hf_energy_fraction"][j] = math.nan
    return Metrics(**{k: tuple(float(x) for x in v) for k, v in vals.items()}, window=win, band=float(band),
                   cutoff_hz=float(cutoff_hz), hold=float(hold), diverged=diverged)


def _finite_metrics(tw, ew, uw, Ts, band, cutoff_hz, hold, win) -> Metrics:
    """The metrics of the window's samples ``tw``, ``ew``, ``uw`` (finite, or +inf where not)."""
    ae = np.abs(ew)
    half = (tw[0] + tw[-1] + Ts) / 2.0
    last_half = tw >= half
    if not last_half.any():
        last_half[-1] = True
    n = ew.shape[1]
    du = np.abs(np.diff(uw, axis=0))
    vals = dict(
        rms_error=np.sqrt(np.mean(ew ** 2, axis=0)),
        iae=ae.sum(axis=0) * Ts,
        itae=(tw[:, None] * ae).sum(axis=0) * Ts,
        max_error=ae.max(axis=0),
        max_error_last_half=ae[last_half].max(axis=0),
        settling_time=np.array([settling_time(tw, ew[:, j], band, hold, Ts) for j in range(n)]),
        rms_torque=np.sqrt(np.mean(uw ** 2, axis=0)),
        max_torque=np.abs(uw).max(axis=0),
        control_energy=(uw ** 2).sum(axis=0) * Ts,
        chattering_index=du.mean(axis=0) if du.shape[0] else np.zeros(n),
        hf_energy_fraction=np.array([hf_energy_fraction(uw[:, j], Ts, cutoff_hz) for j in range(n)]),
    )
    return Metrics(**{k: tuple(float(x) for x in v) for k, v in vals.items()}, window=win, band=float(band),
                   cutoff_hz=float(cutoff_hz), hold=float(hold))


def diverged_metrics(n: int, diverged: dict, *, band: float = DEFAULT_BAND, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                     window: tuple = (0.0, None), hold: float = DEFAULT_HOLD) -> Metrics:
    """The metrics of a run that diverged inside ``window``: an unbounded error (module docstring).

    Parameters
    ----------
    n : int
        Number of joints.
    diverged : dict
        The run's record ``{"t": [s], "reason": "non-finite" | "bound", ...}``.
    band, cutoff_hz, window, hold
        The settings, stored in the result as in :func:`metrics_from_signals`.

    Returns
    -------
    Metrics
        Every sum and maximum ``inf``, ``settling_time`` ``inf`` (never), ``hf_energy_fraction``
        ``nan``, ``diverged`` as given.
    """
    vals = {name: (math.nan if name == "hf_energy_fraction" else math.inf,) * n for name in METRIC_NAMES}
    a, b = window
    return Metrics(**vals, window=(float(a), None if b is None else float(b)), band=float(band),
                   cutoff_hz=float(cutoff_hz), hold=float(hold), diverged=dict(diverged))


def _reaches(window, t: float) -> bool:
    """Whether the window ``(t_a, t_b or None)`` (None: the whole run) extends past the time ``t``."""
    return window is None or window[1] is None or window[1] > t


def _window_samples(N: int, Ts: float, window) -> tuple:
    """First and last index ``k`` in ``0..N-1`` with ``t_a <= k Ts < t_b`` (``t_k`` as ``numpy.arange(N) * Ts``)."""
    a, b = (0.0, None) if window is None else window
    k0 = min(max(0, int(math.floor(a / Ts)) - 2), N)
    while k0 < N and float(k0) * Ts < a:
        k0 += 1
    k1 = N - 1
    if b is not None:
        k1 = min(max(-1, int(math.floor(b / Ts)) + 2), N - 1)
        while k1 >= 0 and not float(k1) * Ts < b:
            k1 -= 1
    return k0, k1


class MetricsStream:
    """The metrics of a run computed chunk by chunk, in memory that does not grow with the run.

    Feed the samples in order with :meth:`add`; :meth:`result` gives the :class:`Metrics`.  Every
    metric equals :func:`metrics_from_signals` on the same samples up to the order of the sums,
    except ``hf_energy_fraction``, which is ``nan`` (it needs the whole signal; module docstring).
    Samples are indexed ``k = 0..N-1`` at ``t_k = k Ts`` (``numpy.arange(N) * Ts``).

    Parameters
    ----------
    n : int
        Number of joints.
    N : int
        Number of samples of the run (the window and the last half are located on it).
    Ts : float
        Sample time [s], > 0.
    band, cutoff_hz, window, hold
        As :func:`metrics_from_signals`.

    Raises
    ------
    ConfigError
        A window without samples, a bad band/cutoff/hold.
    """

    def __init__(self, n: int, N: int, Ts: float, *, band: float = DEFAULT_BAND, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                 window: tuple | None = None, hold: float = DEFAULT_HOLD):
        for name, v in (("Ts", Ts), ("band", band), ("cutoff_hz", cutoff_hz)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ConfigError(f"{name}: expected a number > 0, got {v!r}")
        if isinstance(hold, bool) or not isinstance(hold, (int, float)) or not math.isfinite(hold) or hold < 0:
            raise ConfigError(f"hold: expected a number >= 0, got {hold!r}")
        if window is not None:
            if not isinstance(window, (tuple, list)) or len(window) != 2:
                raise ConfigError(f"window: expected (t_start, t_end or None), got {window!r}")
            if window[1] is not None and not window[1] > window[0]:
                raise ConfigError(f"window: expected t_end > t_start, got {window!r}")
        self.n, self.N, self.Ts = int(n), int(N), float(Ts)
        self.band, self.cutoff_hz, self.hold = float(band), float(cutoff_hz), float(hold)
        self.k0, self.k1 = _window_samples(self.N, self.Ts, window)
        if self.k1 < self.k0:
            win = (0.0, None) if window is None else tuple(window)
            raise ConfigError(f"window: expected at least one sample in {list(win)}, got none")
        self.window = (float(self.k0) * self.Ts, None) if window is None else \
            (float(window[0]), None if window[1] is None else float(window[1]))
        t_first, t_last = float(self.k0) * self.Ts, float(self.k1) * self.Ts
        half = (t_first + t_last + self.Ts) / 2.0
        kh = min(max(self.k0, int(math.floor(half / self.Ts)) - 2), self.k1 + 1)
        while kh <= self.k1 and float(kh) * self.Ts < half:
            kh += 1
        self.k_half = min(kh, self.k1)              # the last sample at least, as metrics_from_signals
        z = np.zeros(n)
        self.count = 0
        self.sum_e2, self.sum_ae, self.sum_tae = z.copy(), z.copy(), z.copy()
        self.max_e, self.max_e_half = z.copy(), z.copy()
        self.sum_u2, self.max_u, self.sum_du = z.copy(), z.copy(), z.copy()
        self.last_out = np.full(n, -1, dtype=np.int64)      # last k outside the band (or non-finite)
        self.prev_u = None
        self.bad_e, self.bad_u = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self.first_bad = None

    def add(self, k_start: int, e, tau) -> None:
        """Count the samples ``k_start .. k_start + len(e) - 1`` (those inside the window).

        Parameters
        ----------
        k_start : int
            Index of the first sample of the chunk.
        e : array_like, shape (m, n)
            Tracking error [rad].
        tau : array_like, shape (m, n)
            Torque [N m].
        """
        e = np.asarray(e, dtype=float).reshape(-1, self.n)
        tau = np.asarray(tau, dtype=float).reshape(-1, self.n)
        a = max(self.k0, k_start)
        b = min(self.k1 + 1, k_start + e.shape[0])
        if b <= a:
            return
        e, u = e[a - k_start:b - k_start], tau[a - k_start:b - k_start]
        k = np.arange(a, b)
        t = k * self.Ts
        fe, fu = np.isfinite(e), np.isfinite(u)
        if not (fe.all() and fu.all()):
            bad_row = ~(fe.all(axis=1) & fu.all(axis=1))
            if self.first_bad is None:
                self.first_bad = float(t[np.argmax(bad_row)])
            self.bad_e |= ~fe.all(axis=0)
            self.bad_u |= ~fu.all(axis=0)
            e, u = np.where(fe, e, np.inf), np.where(fu, u, np.inf)
        with np.errstate(all="ignore"):
            ae = np.abs(e)
            self.count += b - a
            self.sum_e2 += (e ** 2).sum(axis=0)
            self.sum_ae += ae.sum(axis=0)
            self.sum_tae += (t[:, None] * ae).sum(axis=0)
            self.max_e = np.maximum(self.max_e, ae.max(axis=0))
            if b > self.k_half:
                self.max_e_half = np.maximum(self.max_e_half, ae[max(0, self.k_half - a):].max(axis=0))
            au = np.abs(u)
            self.sum_u2 += (u ** 2).sum(axis=0)
            self.max_u = np.maximum(self.max_u, au.max(axis=0))
            uu = u if self.prev_u is None else np.vstack([self.prev_u, u])
            if uu.shape[0] > 1:
                self.sum_du += np.abs(np.diff(uu, axis=0)).sum(axis=0)
            self.prev_u = u[-1:].copy()
            out = ~(ae < self.band)
            rows = out.any(axis=1)
            if rows.any():
                last = np.where(out[::-1].any(axis=0), b - 1 - np.argmax(out[::-1], axis=0), -1)
                self.last_out = np.maximum(self.last_out, last)

    def result(self, diverged: dict | None = None) -> Metrics:
        """The metrics of the samples added so far (the window's samples, all of them added).

        Parameters
        ----------
        diverged : dict, optional
            The run's divergence record: the metrics are then :func:`diverged_metrics` when the
            window reaches past its time.

        Returns
        -------
        Metrics
            As :func:`metrics_from_signals` would give on the same samples (module docstring).

        Raises
        ------
        ConfigError
            No sample of the window was added.
        """
        settings = dict(band=self.band, cutoff_hz=self.cutoff_hz, hold=self.hold)
        if diverged is not None and _reaches(self.window, diverged["t"]):
            return diverged_metrics(self.n, diverged, window=self.window, **settings)
        if self.count == 0:
            raise ConfigError(f"window: expected at least one sample in {list(self.window)}, got none")
        Ts, n = self.Ts, self.n
        k_end = self.k0 + self.count                   # one past the last sample counted
        settle = []
        for j in range(n):
            first_in = max(self.last_out[j] + 1, self.k0)
            if first_in >= k_end or (k_end - first_in) * Ts < self.hold * (1.0 - 1e-9):
                settle.append(math.inf)
            else:
                settle.append(float(first_in) * Ts)
        with np.errstate(all="ignore"):
            vals = dict(
                rms_error=np.sqrt(self.sum_e2 / self.count),
                iae=self.sum_ae * Ts,
                itae=np.where(self.bad_e, np.inf, self.sum_tae * Ts),
                max_error=self.max_e,
                max_error_last_half=self.max_e_half,
                settling_time=np.array(settle),
                rms_torque=np.sqrt(self.sum_u2 / self.count),
                max_torque=self.max_u,
                control_energy=self.sum_u2 * Ts,
                chattering_index=np.where(self.bad_u, np.inf, self.sum_du / (self.count - 1)) if self.count > 1
                else np.zeros(n),
                hf_energy_fraction=np.full(n, np.nan),       # needs the whole signal (module docstring)
            )
        div = None if self.first_bad is None else {"t": self.first_bad, "reason": "non-finite"}
        return Metrics(**{k: tuple(float(x) for x in v) for k, v in vals.items()}, window=self.window,
                       diverged=div, **settings)


def compute_metrics(result, *, band: float = DEFAULT_BAND, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                    window: tuple | None = None, hold: float = DEFAULT_HOLD) -> Metrics:
    """Metrics of a :class:`fnnsmc_cg.sim.simulate.SimulationResult` (``e = q_des - q``, ``tau``).

    For the disturbance scenario, ``window=(symbolic.paper_data.EXTRA_START, None)`` gives the
    metrics after the disturbance of Section IV.B is switched on.

    Parameters
    ----------
    result : fnnsmc_cg.sim.simulate.SimulationResult
        A closed-loop run: ``t`` (N,) [s], ``q``, ``q_des`` (N, n) [rad], ``tau`` (N, n) [N m], ``Ts`` [s].
    band : float
        Settling band [rad], > 0.
    cutoff_hz : float
        Cut-off frequency of ``hf_energy_fraction`` [Hz], > 0.
    window : (t_a, t_b) or None
        Count only ``t_a <= t_k < t_b`` [s] (``t_b`` None: to the end; None: the whole run).
    hold : float
        Minimum time inside the band for ``settling_time`` [s], >= 0.

    Returns
    -------
    Metrics
        The per-joint metrics of the run (see :func:`metrics_from_signals`).

    Raises
    ------
    ConfigError
        As :func:`metrics_from_signals`: bad shapes, non-positive band/cutoff, a window without
        samples; for a metrics-only run (``log=False``), a window or setting it was not asked for.

    Notes
    -----
    A run that diverged (``result.diverged``) gives :func:`diverged_metrics` over every window
    that reaches past the divergence time, and the metrics of its recorded samples otherwise.
    """
    m = _result_metrics(result, band=band, cutoff_hz=cutoff_hz, window=window, hold=hold)
    lv = tuple(getattr(result, "limit_violations", ()) or ())
    return replace(m, limit_violations=lv) if lv and window is None else m


def _result_metrics(result, *, band, cutoff_hz, window, hold) -> Metrics:
    diverged = getattr(result, "diverged", None)
    settings = dict(band=band, cutoff_hz=cutoff_hz, hold=hold)
    if not getattr(result, "logged", True):
        key = None if window is None else (float(window[0]), None if window[1] is None else float(window[1]))
        streamed = result.streamed.get(key)
        if streamed is None or (streamed.band, streamed.cutoff_hz, streamed.hold) != (band, cutoff_hz, hold):
            have = ", ".join("whole run" if w is None else str(list(w)) for w in result.streamed)
            raise ConfigError(f"window: a metrics-only run (log=False) has the metrics it was asked for "
                              f"({have}, default settings); got window={window!r}, band={band!r}, "
                              f"cutoff_hz={cutoff_hz!r}, hold={hold!r}: pass it to simulate(windows=...) or log")
        return streamed
    if diverged is not None and _reaches(window, diverged["t"]):
        win = (float(result.t[0]) if result.t.size else 0.0, None) if window is None else \
            (float(window[0]), None if window[1] is None else float(window[1]))
        return diverged_metrics(result.n, diverged, window=win, **settings)
    return metrics_from_signals(result.t, result.q_des - result.q, result.tau, result.Ts, window=window, **settings)


class LimitWatch:
    """The joint-limit violations of a run, fed chunk by chunk (memory independent of the run).

    For every joint ``i`` and limit (``q_min``: ``q_i < q_min_i``; ``q_max``: ``q_i > q_max_i``;
    ``qdot_max``: ``|qdot_i| > qdot_max_i``) it keeps the first sample that left it and the farthest
    value.  A limit of ``-inf`` / ``inf`` is not watched.

    Parameters
    ----------
    names : sequence of str
        Joint names (the robot description's).
    q_min, q_max, qdot_max : sequence of float
        The limits [rad or m], [rad/s or m/s].
    Ts : float
        Sample time [s].
    """

    def __init__(self, names, q_min, q_max, qdot_max, Ts: float):
        self.names, self.Ts = tuple(names), float(Ts)
        self.n = len(self.names)
        self.lo, self.hi, self.vmax = (np.asarray(v, dtype=float) for v in (q_min, q_max, qdot_max))
        self.found: dict = {}
        self._upper = np.concatenate([self.hi, self.vmax])          # per column of x = [q; qdot]
        self._lower = np.concatenate([self.lo, -self.vmax])
        self.on = bool(np.isfinite(self.lo).any() or np.isfinite(self.hi).any() or np.isfinite(self.vmax).any())

    def add(self, k_start: int, x_first, X_rest) -> None:
        """Take the states ``x_k`` of samples ``k_start ..`` into the watch.

        Parameters
        ----------
        k_start : int
            The sample of ``x_first``.
        x_first : numpy.ndarray, shape (2n,)
            The state ``[q; qdot]`` at ``k_start`` [rad or m, rad/s or m/s].
        X_rest : numpy.ndarray, shape (m, 2n)
            The states of the next ``m`` samples, one per row.
        """
        if not self.on:
            return
        n = self.n
        x_first = np.asarray(x_first, dtype=float)
        R = np.asarray(X_rest, dtype=float).reshape(-1, 2 * n)
        with np.errstate(invalid="ignore"):     # the fast path: two comparisons of the whole block per chunk
            if not ((R > self._upper).any() or (R < self._lower).any() or (x_first > self._upper).any()
                    or (x_first < self._lower).any()):
                return
        X = np.vstack([x_first[None, :], R])
        q, qd = X[:, :n], X[:, n:2 * n]
        with np.errstate(invalid="ignore"):
            for kind, over, far in (("q_min", q < self.lo, lambda col: int(np.argmin(col))),
                                    ("q_max", q > self.hi, lambda col: int(np.argmax(col))),
                                    ("qdot_max", np.abs(qd) > self.vmax, None)):
                if not over.any():
                    continue
                for i in np.flatnonzero(over.any(axis=0)):
                    col = q[:, i] if kind != "qdot_max" else qd[:, i]
                    j = int(np.argmax(over[:, i]))
                    jp = far(col) if far is not None else int(np.argmax(np.abs(col)))
                    key = (int(i), kind)
                    rec = self.found.get(key)
                    bound = float({"q_min": self.lo, "q_max": self.hi, "qdot_max": self.vmax}[kind][i])
                    peak = float(col[jp])
                    if rec is None:
                        self.found[key] = {"joint": self.names[i], "index": int(i), "limit": kind, "bound": bound,
                                           "t": (k_start + j) * self.Ts, "value": float(col[j]), "peak": peak,
                                           "t_peak": (k_start + jp) * self.Ts}
                    elif abs(peak - (bound if kind != "qdot_max" else 0.0)) > abs(rec["peak"] - (
                            bound if kind != "qdot_max" else 0.0)):
                        rec["peak"], rec["t_peak"] = peak, (k_start + jp) * self.Ts

    def result(self) -> tuple:
        """The violations, in order of their first time (then joint, then limit), as dicts."""
        return tuple(sorted(self.found.values(), key=lambda r: (r["t"], r["index"], r["limit"])))
