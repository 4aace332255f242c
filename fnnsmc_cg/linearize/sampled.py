"""Sampled loops: the ZOH plant with the controller as implemented, and the largest stable ``Ts``.

The sampled loop is the plant discretised by zero-order hold at ``Ts`` (``control.c2d``) with the
discrete controller as implemented: ``tau_k`` from the measured state at ``t_k`` (no extra delay),
forward-Euler integrators ``z_{k+1} = z_k + Ts zdot_k``.  The largest stable ``Ts`` is found by a
log-spaced scan and bisection on the spectral radius of the discrete closed loop.

A loop with ``n_sub`` set (:meth:`~fnnsmc_cg.linearize.models.LinearLoop.with_n_sub`) has the plant
map the simulator runs instead of the exact ZOH: ``n_sub`` RK4 sub-steps per sample
(:func:`~fnnsmc_cg.linearize.models.rk4_hold`), with ``n_sub`` fixed as ``Ts`` varies, as in a
simulation, so the largest stable ``Ts`` then includes RK4's own stability limit.  The exact delay
margin (:func:`sampled_delay_margin`) keeps the exact ZOH: a fractional input delay splits the
sample, which the simulator's map does not model.
"""
from __future__ import annotations

import math

import control
import numpy as np

from symbolic.errors import ConfigError, check_positive

from fnnsmc_cg.linearize.models import LinearLoop, plant_map, zoh

__all__ = ["discrete_loop", "spectral_radius", "max_stable_Ts", "sampled_delay_margin", "NEUTRAL_TOL", "has_neutral_mode",
           "stable_Ts_limit"]


def discrete_loop(loop: LinearLoop, Ts: float | None = None) -> control.StateSpace:
    """The sampled closed loop at ``Ts`` (default: the controller's): ZOH plant + discrete controller.

    Inputs ``De[i]`` (held over the sample, an approximation of the continuous disturbance) and the
    reference ``q_des[i], qdot_des[i], qddot_des[i]`` (sampled), outputs ``e[i]``, ``tau[i]``, ``q[i]``.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    Ts : float, optional
        Sample time [s] (default ``loop.Ts``).

    Returns
    -------
    control.StateSpace
        Discrete-time closed loop (``dt = Ts``), :meth:`~fnnsmc_cg.linearize.models.LinearLoop.system`.

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    Ts = loop.Ts if Ts is None else float(check_positive("Ts", Ts, ConfigError))
    return loop.system(Ts)


def _zoh(loop: LinearLoop, Ts: float):
    """``(Ad, Bd)`` of the plant (torque inputs) at ``Ts``: the exact zero-order hold, or the RK4 map
    with the loop's ``n_sub`` (:func:`~fnnsmc_cg.linearize.models.plant_map`)."""
    return plant_map(loop.plant_lin.A, loop.plant_lin.B, Ts, loop.n_sub)


def _rho(loop: LinearLoop, Ad: np.ndarray, Bd: np.ndarray, Ts: float) -> float:
    memo = loop._cache()
    if "rho" not in memo:   # the controller's matrices, once per loop (the scan calls this ~100 times)
        cl = loop.ctrl_lin
        Ac, Byc, Cz, Dy = cl.continuous()
        m, nz = 2 * loop.n, cl.nz
        memo["rho"] = (cl.Ts, cl.Fz, cl.Fy, Ac, Byc, np.hstack([Dy, Cz]), np.eye(nz), np.zeros((m + nz, m + nz)))
    Ts0, Fz, Fy, Ac, Byc, K, Iz, A = memo["rho"]
    m = Ad.shape[0]
    A[:m] = Bd @ K
    A[:m, :m] += Ad
    if Ts == Ts0:   # the controller as implemented (ControllerLinearization.discrete)
        A[m:, :m], A[m:, m:] = Fy, Fz
    else:
        A[m:, :m], A[m:, m:] = Ts * Byc, Iz + Ts * Ac
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def spectral_radius(loop: LinearLoop, Ts: float) -> float:
    """Largest ``|eigenvalue|`` of the discrete closed loop at ``Ts`` (< 1: stable).

    ``[[Ad + Bd Dy, Bd Cz], [By, Az]]``: the ZOH plant with the sampled controller, ``tau_k`` from
    the state at ``t_k`` (no extra delay) and forward-Euler integrators at ``Ts``.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    Ts : float
        Sample time [s], > 0.

    Returns
    -------
    float
        The spectral radius [-].

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    Ts = float(check_positive("Ts", Ts, ConfigError))
    return _rho(loop, *_zoh(loop, Ts), Ts)


def _scan_points(loop: LinearLoop, Ts_min: float, Ts_max: float, per_octave: int) -> list:
    """``[(T, Ad, Bd)]`` on the log-spaced scan, sorted by ``T``: the ZOH plant at ``2 T`` is the one
    at ``T`` squared in the augmented form ``[[Ad, Bd], [0, I]]`` (the RK4 map of a loop with ``n_sub``:
    computed at each ``T``)."""
    m, nu = 2 * loop.n, loop.n
    pts = []
    if loop.n_sub is not None:   # RK4 with a fixed n_sub: the map at 2 T is not the one at T squared
        k = 0
        while (T := Ts_min * 2.0 ** (k / per_octave)) <= Ts_max * (1 + 1e-12):
            pts.append((T, *_zoh(loop, T)))
            k += 1
        return pts
    for j in range(per_octave):
        T = Ts_min * 2.0 ** (j / per_octave)
        Ad, Bd = _zoh(loop, T)
        aug = np.block([[Ad, Bd], [np.zeros((nu, m)), np.eye(nu)]])
        while T <= Ts_max * (1 + 1e-12):
            pts.append((T, aug[:m, :m].copy(), aug[:m, m:].copy()))
            aug = aug @ aug
            T *= 2.0
    pts.sort(key=lambda p: p[0])
    return pts


#: A pole within this of s = 0 (z = 1) is a neutral mode: an integrator state without effect on the
#: torque (computed torque's ``int_e`` with ``Ki = 0``) or an adaptive law at zero error (AF's ``theta``).
NEUTRAL_TOL = 1e-9


def has_neutral_mode(loop: LinearLoop) -> bool:
    """Whether the continuous closed loop has a pole within :data:`NEUTRAL_TOL` of s = 0.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop.

    Returns
    -------
    bool
        True when an eigenvalue of the continuous closed loop's ``A`` has modulus at most
        :data:`NEUTRAL_TOL` [1/s] (an integrator without effect, or an adaptive law at zero error).
    """
    return bool(np.any(np.abs(np.linalg.eigvals(loop.matrices(None)[0])) <= NEUTRAL_TOL))


def stable_Ts_limit(loop: LinearLoop, **kw) -> float:
    """:func:`max_stable_Ts`, with neutral modes allowed (``neutral_tol=NEUTRAL_TOL``) when the loop has some.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop.
    **kw
        Passed on to :func:`max_stable_Ts`.

    Returns
    -------
    float
        The largest stable sample time [s].
    """
    return max_stable_Ts(loop, neutral_tol=NEUTRAL_TOL if has_neutral_mode(loop) else None, **kw)


def max_stable_Ts(loop: LinearLoop, *, Ts_min: float = 1e-5, Ts_max: float = 1.0, per_octave: int = 8,
                  rtol: float = 1e-4, neutral_tol: float | None = None) -> float:
    """The largest ``Ts`` such that the sampled loop is stable for every sample time in ``[Ts_min, Ts]``.

    Scan: ``per_octave`` log-spaced sample times per factor 2 from ``Ts_min`` to ``Ts_max``; the ZOH
    plant at ``2 T`` is obtained from the one at ``T`` by squaring ``[[Ad, Bd], [0, I]]`` (exact, and
    far cheaper than a matrix exponential per point).  The first scanned time with spectral radius
    >= 1 and the last stable one bracket the boundary, which bisection (on ``control.c2d``) refines
    to ``rtol``.  Returns ``Ts_max`` when no scanned point is unstable and 0.0 when ``Ts_min``
    already is.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    Ts_min, Ts_max : float
        Scan range [s], > 0.
    per_octave : int
        Scanned sample times per factor 2.
    rtol : float
        Relative width of the final bracket.
    neutral_tol : float, optional
        None (default): stable means spectral radius < 1; a number: neutral modes are allowed,
        stable means spectral radius <= 1 + ``neutral_tol`` (a loop with integrator states without
        effect on the torque, or adaptive laws at zero error, has modes at z = 1 for every Ts).

    Returns
    -------
    float
        The largest stable sample time [s] (stable side of the bracket), ``Ts_max`` or 0.0.

    Raises
    ------
    ConfigError
        ``Ts_min`` or ``Ts_max`` is not a number > 0.
    """
    Ts_min = float(check_positive("Ts_min", Ts_min, ConfigError))
    Ts_max = float(check_positive("Ts_max", Ts_max, ConfigError))
    def bad(rho: float) -> bool:
        return rho >= 1.0 if neutral_tol is None else rho > 1.0 + neutral_tol

    lo = 0.0
    for T, Ad, Bd in _scan_points(loop, Ts_min, Ts_max, per_octave):
        if bad(_rho(loop, Ad, Bd, T)):
            hi = T
            break
        lo = T
    else:
        return Ts_max
    if lo == 0.0:
        return 0.0
    while hi - lo > rtol * lo:
        mid = math.sqrt(lo * hi)
        if not bad(spectral_radius(loop, mid)):
            lo = mid
        else:
            hi = mid
    return lo


def _delay_rho(loop: LinearLoop, joint: int, tau: float, Ts: float) -> float:
    """Spectral radius of the sampled loop with joint ``joint``'s torque applied ``tau`` seconds late.

    With ``tau = d Ts + f`` (``0 <= f < Ts``) the ZOH input of that joint over ``[t_k, t_{k+1})``
    is ``u_{k-d-1}`` before ``t_k + f`` and ``u_{k-d}`` after (the modified z-transform, exact):
    ``x_{k+1} = Ad x_k + sum_{i != j} bd_i u_i,k + Phi(Ts - f) Gamma(f) b_j u_{j,k-d-1} + Gamma(Ts - f) b_j u_{j,k-d}``,
    the past ``u_j`` values kept as extra states.
    """
    n, m = loop.n, 2 * loop.n
    A, B = loop.plant_lin.A, loop.plant_lin.B
    d = int(math.floor(tau / Ts + 1e-12))
    f = tau - d * Ts
    f = 0.0 if f < 1e-12 * Ts else f
    memo = loop._cache()
    key = ("delay", float(Ts))
    if key not in memo:
        memo[key] = (zoh(A, B, Ts), loop.ctrl_lin.discrete(None if Ts == loop.ctrl_lin.Ts else Ts), {})
    (Ad, Bd), (Ak, By, Cz, Dy), split = memo[key]
    if f not in split:
        Phi_b, Gam_b = zoh(A, B, Ts - f)
        Gam_f = zoh(A, B, f)[1] if f > 0 else np.zeros_like(B)
        split[f] = (Gam_b, Phi_b @ Gam_f)
    Gam_b, PhiGam_f = split[f]
    b0 = Gam_b[:, joint]                     # multiplies u_j[k - d]
    b1 = PhiGam_f[:, joint]                  # multiplies u_j[k - d - 1]
    nz = Ak.shape[0]
    K = np.hstack([Dy, Cz])                  # u = K [x; z]
    others = [i for i in range(n) if i != joint]
    nb = d + 1                               # memory u_j[k-1] .. u_j[k-d-1]
    N = m + nz + nb
    M = np.zeros((N, N))
    M[:m, :m] = Ad
    M[:m, :m + nz] += Bd[:, others] @ K[others]
    if d == 0:
        M[:m, :m + nz] += np.outer(b0, K[joint])
    else:
        M[:m, m + nz + d - 1] += b0
    M[:m, m + nz + d] += b1
    M[m:m + nz, :m] = By
    M[m:m + nz, m:m + nz] = Ak
    M[m + nz, :m + nz] = K[joint]            # the new memory entry u_j[k]
    for i in range(1, nb):
        M[m + nz + i, m + nz + i - 1] = 1.0
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def sampled_delay_margin(loop: LinearLoop, joint: int, Ts: float | None = None, *, max_samples: int = 200,
                         steps_per_sample: int = 8, rtol: float = 1e-4) -> float:
    """The exact delay margin of the sampled loop at one joint: the smallest input delay that destabilises it.

    A continuous-time delay ``tau`` of joint ``joint``'s torque (the controller's ZOH output applied
    ``tau`` late; the other joints undelayed), fractional delays included (modified z-transform,
    :func:`_delay_rho`).  Whole-sample delays ``d Ts`` are scanned first (``d = 0, 1, ...``, up to
    ``max_samples``); in the sample before the first unstable one, ``steps_per_sample`` fractional
    delays are scanned, then bisection on the spectral radius refines the boundary.  ``PM / w_c`` of
    the sampled loop is exact only for delays of whole samples; this is the margin itself.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop.
    joint : int
        The delayed joint, ``0 <= joint < n``.
    Ts : float, optional
        Sample time [s] (default ``loop.Ts``).
    max_samples : int
        Longest whole-sample delay scanned.
    steps_per_sample : int
        Fractional delays scanned in the last sample.
    rtol : float
        Relative width of the final bracket.

    Returns
    -------
    float
        The delay margin [s] (stable side of the bracket); ``inf`` when no delay up to
        ``max_samples Ts`` destabilises the loop; 0.0 when the undelayed loop is already unstable.

    Raises
    ------
    ConfigError
        ``joint`` not an integer in ``[0, n)``, ``Ts`` not a number > 0.
    """
    n = loop.n
    if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 0 <= joint < n:
        raise ConfigError(f"joint: expected an integer in [0, {n}), got {joint!r}")
    Ts = loop.Ts if Ts is None else float(check_positive("Ts", Ts, ConfigError))
    D = next((d for d in range(int(max_samples) + 1) if _delay_rho(loop, joint, d * Ts, Ts) >= 1.0), None)
    if D is None:
        return float("inf")
    if D == 0:
        return 0.0
    lo, hi = (D - 1) * Ts, D * Ts
    for k in range(1, steps_per_sample):
        tau = (D - 1 + k / steps_per_sample) * Ts
        if _delay_rho(loop, joint, tau, Ts) >= 1.0:
            hi = tau
            break
        lo = tau
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if _delay_rho(loop, joint, mid, Ts) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo
