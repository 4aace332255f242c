"""Poles, damping, stability margins per joint and the input sensitivities of a linear loop.

Margins: the loop broken at one joint's torque input, the other loops closed (:func:`broken_loop`),
crossovers bracketed on the exact frequency response and refined by bisection.  Sensitivities:
``S = (I + L)^-1`` and ``T = L S`` with ``L = -K P`` broken at all torque inputs.  Every analysis
takes ``Ts`` (None: continuous time; a number: the sampled loop of :mod:`.sampled`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from symbolic.errors import ConfigError, check_positive

from fnnsmc_cg.linearize.models import LinearLoop, plant_map, signal_names
from fnnsmc_cg.linearize.sampled import discrete_loop, sampled_delay_margin

__all__ = [
    "to_db",
    "JointMargins",
    "Sensitivity",
    "closed_loop_poles",
    "damping",
    "broken_loop",
    "joint_margins",
    "input_loop",
    "frequency_response",
    "sensitivity",
    "MARGIN_GRID",
    "disk_margins",
    "Tracking",
    "tracking_bandwidth",
    "WC_TS_MAX",
    "MATERIAL",
    "sampled_validity",
    "mimo_disk_margin",
]

#: ``(w_min [rad/s], w_max [rad/s] (continuous; sampled: pi / Ts), points)`` of the log-spaced grid on
#: which crossovers are bracketed before bisection; only crossovers inside it are reported.
MARGIN_GRID = (1e-4, 1e6, 4000)


def to_db(g: float) -> float:
    """A gain factor in decibels.

    Parameters
    ----------
    g : float
        Gain factor [-], >= 0 (``inf`` allowed).

    Returns
    -------
    float
        ``20 log10(g)`` [dB]; ``inf`` for an infinite factor, ``-inf`` for 0.
    """
    if g == 0:
        return float("-inf")
    return 20 * math.log10(g) if math.isfinite(g) else float("inf")


@dataclass(frozen=True)
class JointMargins:
    """Stability margins with the loop broken at one joint's torque input (other loops closed).

    ``L = -(transfer from the plant input tau[j] to the controller output tau[j])``, negative
    feedback convention of ``control.stability_margins``.

    Attributes
    ----------
    joint : int
    gain_margin : float
        The gain margin closest to 1 (in dB), as ``control.stability_margins`` picks it [-]
        (inf: the phase never crosses -180 deg).
    gain_margin_upper : float
        Smallest phase-crossover gain margin > 1: the factor by which the loop gain can rise [-] (inf: none).
    gain_margin_lower : float
        Largest one < 1: the factor to which it can fall (a conditionally stable loop) [-] (0: none).
    phase_margin_deg : float
        Phase margin [deg]: the one of smallest magnitude over the gain crossovers.
    delay_margin_s : float
        Delay margin [s]: min over gain crossovers of phase margin [rad] / crossover frequency
        (continuous loop: exact; sampled loop: exact only for delays of whole samples, see
        ``delay_margin_exact_s``).
    w_gain_crossover : tuple of float
        All gain-crossover frequencies inside the grid [rad/s].
    w_phase_crossover : tuple of float
        All phase-crossover frequencies inside the grid [rad/s] (sampled: ``pi / Ts`` included).
    grid : tuple of float
        ``(w_min, w_max)`` of the frequency grid [rad/s]; crossovers outside it are not seen.
    disk_margin : float or None
        Balanced (skew 0) disk margin ``alpha`` of ``control.disk_margins`` [-], its
        ``disk_gain_margin_db`` [dB] and ``disk_phase_margin_deg`` [deg], at ``w_disk`` [rad/s]
        (None: not computed).
    delay_margin_exact_s : float or None
        Sampled loops: the exact delay margin (:func:`~fnnsmc_cg.linearize.sampled.sampled_delay_margin`,
        fractional delays included; ``inf``: none up to 200 samples) [s]; None for a continuous loop
        (there ``delay_margin_s`` is exact).
    """

    joint: int
    gain_margin: float
    gain_margin_upper: float
    gain_margin_lower: float
    phase_margin_deg: float
    delay_margin_s: float
    w_gain_crossover: tuple
    w_phase_crossover: tuple
    grid: tuple = MARGIN_GRID[:2]
    disk_margin: float | None = None
    disk_gain_margin_db: float | None = None
    disk_phase_margin_deg: float | None = None
    w_disk: float | None = None
    delay_margin_exact_s: float | None = None

    @property
    def gain_margin_db(self) -> float:
        """:attr:`gain_margin` in decibels.

        Returns
        -------
        float
            ``20 log10(gain_margin)`` [dB]; ``inf`` for an infinite margin, ``-inf`` for 0.
        """
        return to_db(self.gain_margin)

    def to_dict(self) -> dict:
        """The margins as a dict of plain floats (for :func:`symbolic.jsonable.jsonable`).

        Non-finite values stay floats (``inf`` margins, ``-inf`` dB of a zero lower margin);
        :mod:`symbolic.jsonable` writes them as ``"inf"`` / ``"-inf"``.

        Returns
        -------
        dict
            Every attribute, plus ``gain_margin_db``, ``gain_margin_upper_db`` and
            ``gain_margin_lower_db`` [dB]; frequencies as lists [rad/s]; ``grid_rad_s``; ``disk``
            (None when not computed); ``delay_margin_exact_s`` (None: continuous, not applicable).
            A missing lower gain margin is ``gain_margin_lower`` 0.0 and ``-inf`` dB.
        """
        return {"joint": self.joint, "gain_margin": float(self.gain_margin), "gain_margin_db": self.gain_margin_db,
                "gain_margin_upper": float(self.gain_margin_upper),
                "gain_margin_upper_db": to_db(self.gain_margin_upper),
                "gain_margin_lower": float(self.gain_margin_lower),
                "gain_margin_lower_db": to_db(self.gain_margin_lower),
                "phase_margin_deg": float(self.phase_margin_deg), "delay_margin_s": float(self.delay_margin_s),
                "w_gain_crossover": [float(w) for w in self.w_gain_crossover],
                "w_phase_crossover": [float(w) for w in self.w_phase_crossover],
                "grid_rad_s": [float(w) for w in self.grid],
                "disk": None if self.disk_margin is None else {
                    "alpha": float(self.disk_margin), "gain_margin_db": float(self.disk_gain_margin_db),
                    "phase_margin_deg": float(self.disk_phase_margin_deg), "omega": float(self.w_disk),
                    "skew": 0.0, "method": "control.disk_margins (balanced, SISO, loop broken at this joint)"},
                "delay_margin_note": ("PM / w_c of the continuous loop (exact)" if self.delay_margin_exact_s is None
                                      else "PM / w_c of the sampled loop: exact for whole-sample delays only; "
                                           "delay_margin_exact_s is the fractional-delay margin"),
                "delay_margin_exact_s": (None if self.delay_margin_exact_s is None
                                         else float(self.delay_margin_exact_s))}


@dataclass(frozen=True, eq=False)
class Sensitivity:
    """Input sensitivity ``S = (I + L)^-1`` and ``T = L (I + L)^-1``, ``L = -K P`` at the torque inputs.

    Attributes
    ----------
    omega : numpy.ndarray, shape (K,)
        Frequencies [rad/s].
    sigma_S, sigma_T : numpy.ndarray, shape (n, K)
        Singular values of S(jw), T(jw) (discrete: at ``exp(j w Ts)``), largest first.
    Ms, Mt : float
        Peaks of the largest singular values.
    w_Ms, w_Mt : float
        Their frequencies [rad/s].
    Ms_at_grid_edge, Mt_at_grid_edge : bool
        The peak is at the first or last grid frequency (a supremum at the grid's end, e.g. ``S -> I``
        as ``w -> inf``, not an interior peak).
    """

    omega: np.ndarray
    sigma_S: np.ndarray
    sigma_T: np.ndarray
    Ms: float
    Mt: float
    w_Ms: float
    w_Mt: float
    Ms_at_grid_edge: bool = False
    Mt_at_grid_edge: bool = False


def closed_loop_poles(loop: LinearLoop) -> np.ndarray:
    """Poles of the continuous-time closed loop [rad/s], sorted by real part.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).

    Returns
    -------
    numpy.ndarray of complex, shape (n_states,)
        Eigenvalues of ``loop.closed`` [rad/s] (plant ``2n`` plus controller integrators), sorted by
        real part, then imaginary part.
    """
    p = control.poles(loop.closed)
    return p[np.lexsort((p.imag, p.real))]


def damping(loop: LinearLoop, Ts: float | None = None) -> list:
    """``[(pole, wn [rad/s], zeta)]`` of the continuous (or, with ``Ts``, the discrete) closed loop.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop of
        :func:`~fnnsmc_cg.linearize.sampled.discrete_loop` [s].

    Returns
    -------
    list of (complex, float, float)
        ``(pole, wn, zeta)`` per pole, sorted by ``wn``: the pole ([rad/s], or in the z-plane when
        sampled), natural frequency [rad/s] and damping ratio [-] (``control.damp``; nan for a pole
        at s = 0 or z = 1, a neutral mode).

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    sys = loop.closed if Ts is None else discrete_loop(loop, Ts)
    with np.errstate(invalid="ignore", divide="ignore"):   # a pole at s = 0 (z = 1): zeta = 0/0, nan
        wn, zeta, poles = control.damp(sys, doprint=False)
    order = np.argsort(wn)
    return [(complex(poles[i]), float(wn[i]), float(zeta[i])) for i in order]


def broken_loop(loop: LinearLoop, joint: int, Ts: float | None = None) -> control.StateSpace:
    """``L_j``: the loop broken at joint ``j``'s torque input, the other loops closed.

    Continuous time by default; with ``Ts`` the sampled loop (ZOH plant, discrete controller).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    joint : int
        The joint whose torque input is broken, ``0 <= joint < n``.
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).

    Returns
    -------
    control.StateSpace
        SISO loop ``L_j`` (input ``u[j]`` [N m], output ``tau_c[j]`` [N m]) with the sign
        convention of negative feedback; ``dt`` 0 or ``Ts``.

    Raises
    ------
    ConfigError
        ``joint`` is not an integer in ``[0, n)``, or ``Ts`` is not a number > 0.
    """
    n = loop.n
    if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 0 <= joint < n:
        raise ConfigError(f"joint: expected an integer in [0, {n}), got {joint!r}")
    A, B, K = _open_loop(loop, Ts)
    others = [k for k in range(n) if k != joint]
    Acl = A + B[:, others] @ K[others]
    return control.ss(Acl, B[:, [joint]], -K[[joint]], np.zeros((1, 1)), 0 if Ts is None else Ts,
                      inputs=[f"u[{joint}]"], outputs=[f"tau_c[{joint}]"], name=f"L{joint}")


def _open_loop(loop: LinearLoop, Ts: float | None):
    """``(A, B, K)`` of plant + controller with the torque loop open: ``[x; z]' = A [x; z] + B u``,
    controller torque ``tau_c = K [x; z]`` (continuous, or sampled at ``Ts``: ZOH plant)."""
    key = ("open", None if Ts is None else float(Ts))
    memo = loop._cache()
    if key in memo:
        return memo[key]
    n = loop.n
    Ap, Bp = loop.plant_lin.A, loop.plant_lin.B
    if Ts is None:
        Ak, By, Cz, Dy = loop.ctrl_lin.continuous()
    else:
        Ts = float(check_positive("Ts", Ts, ConfigError))
        Ap, Bp = plant_map(Ap, Bp, Ts, loop.n_sub)
        Ak, By, Cz, Dy = loop.ctrl_lin.discrete(None if Ts == loop.ctrl_lin.Ts else Ts)
    nz = Ak.shape[0]
    A = np.block([[Ap, np.zeros((2 * n, nz))], [By, Ak]])
    B = np.vstack([Bp, np.zeros((nz, n))])
    K = np.hstack([Dy, Cz])
    memo[key] = (A, B, K)
    return memo[key]


def _bisect(f, a: float, b: float, fa: float, iters: int = 60) -> float:
    for _ in range(iters):
        m = math.sqrt(a * b)
        fm = f(m)
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
        if b - a <= 1e-12 * b:
            break
    return math.sqrt(a * b)


def _margins(L: control.StateSpace, n_grid: int = MARGIN_GRID[2]):
    """``(gm, pm, wpc, wgc)`` arrays of one SISO loop, from its exact frequency response.

    Crossings are bracketed on ``n_grid`` log-spaced frequencies (:data:`MARGIN_GRID`: 1e-4 rad/s to
    1e6 rad/s, or to the Nyquist frequency ``pi / Ts``) and refined by bisection on the exact response: gain
    crossovers where ``|L| = 1`` (phase margin ``angle(L) + 180 deg`` wrapped to (-180, 180]),
    phase crossovers where ``Im L = 0`` with ``Re L < 0`` (gain margin ``1 / |L|``).  For a
    sampled loop ``z = -1`` (``w = pi / Ts``, where ``L`` is real) is checked explicitly.  (The
    polynomial method of ``control.stability_margins`` is unreliable for the sampled loops, with
    open-loop poles at z = 1 and a phase crossover exactly at ``pi / Ts``; its FRD method is slow.)
    """
    discrete = L.isdtime(strict=True)
    hi = math.pi / L.dt if discrete else MARGIN_GRID[1]
    w = np.logspace(math.log10(MARGIN_GRID[0]), math.log10(hi), n_grid)
    resp = lambda ww: complex(frequency_response(L, np.array([ww]))[0, 0, 0])  # noqa: E731
    H = frequency_response(L, w)[:, 0, 0]
    logmag = np.log(np.abs(H))
    wgc, pm, wpc, gm = [], [], [], []
    for k in np.nonzero(np.sign(logmag[:-1]) != np.sign(logmag[1:]))[0]:
        wc = _bisect(lambda ww: math.log(abs(resp(ww))), w[k], w[k + 1], logmag[k])
        wgc.append(wc)
        pm.append(float((np.degrees(np.angle(resp(wc))) + 360.0) % 360.0 - 180.0))
    im = H.imag
    for k in np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (H.real[:-1] < 0) & (H.real[1:] < 0))[0]:
        wp = _bisect(lambda ww: resp(ww).imag, w[k], w[k + 1], im[k])
        wpc.append(wp)
        gm.append(1.0 / abs(resp(wp)))
    if discrete:
        Lm1 = complex(np.asarray(L(-1)).ravel()[0])
        if Lm1.real < 0 and (not wpc or abs(wpc[-1] - hi) > 1e-6 * hi):
            wpc.append(hi)
            gm.append(1.0 / abs(Lm1))
    return np.array(gm), np.array(pm), np.array(wpc), np.array(wgc)


def _joint_margin(j: int, gm: np.ndarray, pm: np.ndarray, wpc: np.ndarray, wgc: np.ndarray, **extra
                  ) -> JointMargins:
    """Select the reported margins of joint ``j`` from all its crossings (:func:`_margins`)."""
    if gm.size:
        with np.errstate(divide="ignore"):
            gsel = float(gm[np.argmin(np.abs(np.log(gm)))])
    else:
        gsel = float("inf")
    up = gm[gm > 1]
    lo = gm[gm < 1]
    pmin = float(pm[np.argmin(np.abs(pm))]) if pm.size else float("inf")
    if wgc.size:
        dm = np.deg2rad(pm) / wgc
        dmin = float(np.min(np.where(dm < 0, 0.0, dm)))
    else:
        dmin = float("inf")
    return JointMargins(joint=j, gain_margin=gsel, gain_margin_upper=float(up.min()) if up.size else float("inf"),
                        gain_margin_lower=float(lo.max()) if lo.size else 0.0, phase_margin_deg=pmin,
                        delay_margin_s=dmin, w_gain_crossover=tuple(map(float, np.sort(wgc))),
                        w_phase_crossover=tuple(map(float, np.sort(wpc))), **extra)


def disk_margins(L: control.StateSpace, n_grid: int = 400) -> tuple:
    """The balanced disk margin of a SISO loop: ``control.disk_margins`` at the worst frequency.

    The worst frequency (largest ``|S - 1/2|``, ``S = 1 / (1 + L)``) is searched on ``n_grid``
    log-spaced frequencies over :data:`MARGIN_GRID` (sampled: to ``pi / Ts``) on the exact response,
    zoomed in three times between its grid neighbours; ``control.disk_margins(L, [w], skew=0)``
    then gives the margins there (its own frequency loop is too slow for a fine grid).

    Parameters
    ----------
    L : control.StateSpace
        SISO loop, negative-feedback convention (:func:`broken_loop`).
    n_grid : int
        Points of the first grid.

    Returns
    -------
    tuple of float
        ``(alpha, gain margin [dB], phase margin [deg], omega [rad/s])`` at the worst frequency.
    """
    hi = math.pi / L.dt if L.isdtime(strict=True) else MARGIN_GRID[1]
    w = np.logspace(math.log10(MARGIN_GRID[0]), math.log10(hi), n_grid)

    def dist(ww):   # 1 / alpha = |S - 1/2| (SISO, skew 0), on the exact response
        H = frequency_response(L, ww)[:, 0, 0]
        return np.abs(1.0 / (1.0 + H) - 0.5)

    for _ in range(3):  # zoom in on the worst frequency: its grid neighbours, 60 points, three times
        k = int(np.argmax(dist(w)))
        w = np.logspace(math.log10(w[max(k - 1, 0)]), math.log10(w[min(k + 1, w.size - 1)]), 60)
    k = int(np.argmax(dist(w)))
    DM, DGM, DPM = control.disk_margins(L, w[k:k + 1], skew=0.0, returnall=True)
    return float(DM[0]), float(DGM[0]), float(DPM[0]), float(w[k])


def _mu_upper(M: np.ndarray, d0: np.ndarray) -> tuple:
    """``min over positive diagonal D of sigma_max(D M D^-1)`` (the D-scaled upper bound of the structured
    singular value for ``n`` scalar complex blocks; exact for ``n <= 3``), and the minimising ``log d``."""
    from scipy.optimize import minimize

    n = M.shape[0]

    def f(x):
        d = np.exp(np.concatenate([[0.0], x]))
        return float(np.linalg.norm((d[:, None] * M) / d[None, :], 2))

    if n == 1:
        return float(abs(M[0, 0])), d0
    r = minimize(f, d0, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-10, "maxiter": 400 * n})
    return min(float(r.fun), f(np.zeros(n - 1))), r.x


def mimo_disk_margin(L: control.StateSpace, n_grid: int = 300) -> tuple:
    """The balanced (skew 0) multi-loop disk margin of an ``n x n`` loop, without slycot.

    Independent complex perturbations of every input channel at once (``u_i -> (1 + delta_i) u_i``-type
    disks): ``alpha = 1 / sup_w mu(S - I/2)``, ``S = (I + L)^-1``.  ``control.disk_margins`` needs
    slycot (``ab13md``) for a MIMO loop; here ``mu`` is bounded from above by
    ``min_D sigma_max(D (S - I/2) D^-1)`` over positive diagonal ``D`` (Nelder-Mead), which is exact
    for up to three loops (three scalar complex blocks) and conservative beyond: the returned
    ``alpha`` is then a guaranteed lower bound.  The frequency search is that of :func:`disk_margins`.

    Parameters
    ----------
    L : control.StateSpace
        Square loop, negative-feedback convention (:func:`input_loop`).
    n_grid : int
        Points of the first frequency grid.

    Returns
    -------
    tuple of float
        ``(alpha, gain margin [dB], phase margin [deg], omega [rad/s])``: the disk's gain range is
        ``[1/g, g]`` with ``g = (2 + alpha) / (2 - alpha)`` and phase ``+-2 atan(alpha / 2)``
        (inf dB and 90 deg for ``alpha >= 2``).

    Examples
    --------
    No slycot needed; for one loop it is python-control's SISO ``disk_margins``:

    >>> import control
    >>> from fnnsmc_cg.linearize import broken_loop, input_loop, linearize_loop, mimo_disk_margin, disk_margins
    >>> loop = linearize_loop("pid")
    >>> a, gm, pm, w = mimo_disk_margin(input_loop(loop, loop.Ts))
    >>> siso = min(disk_margins(broken_loop(loop, j, loop.Ts))[0] for j in range(loop.n))
    >>> bool(a <= siso + 1e-9), round(a, 3), round(gm, 2), round(siso, 3)
    (True, 0.266, 2.32, 0.323)
    """
    n = L.ninputs
    if L.noutputs != n:
        raise ConfigError(f"L: expected a square loop, got {L.noutputs} outputs and {n} inputs")
    hi = math.pi / L.dt if L.isdtime(strict=True) else MARGIN_GRID[1]
    w = np.logspace(math.log10(MARGIN_GRID[0]), math.log10(hi), n_grid)
    eye = np.eye(n)
    d = np.zeros(max(n - 1, 0))

    def worst(ww):
        nonlocal d
        H = frequency_response(L, ww)
        vals = []
        for k in range(ww.size):
            m, d = _mu_upper(np.linalg.solve(eye + H[k], eye) - 0.5 * eye, d)
            vals.append(m)
        return np.array(vals)

    for _ in range(3):
        k = int(np.argmax(worst(w)))
        w = np.logspace(math.log10(w[max(k - 1, 0)]), math.log10(w[min(k + 1, w.size - 1)]), 30)
    v = worst(w)
    k = int(np.argmax(v))
    alpha = float(1.0 / v[k])
    if alpha >= 2.0:
        return alpha, math.inf, 90.0, float(w[k])
    g = (2.0 + alpha) / (2.0 - alpha)
    return alpha, float(20.0 * math.log10(g)), float(math.degrees(2.0 * math.atan(alpha / 2.0))), float(w[k])


def joint_margins(loop: LinearLoop, Ts: float | None = None, *, disk: bool = True,
                  exact_delay: bool = True) -> tuple:
    """:class:`JointMargins` for each joint, from the exact frequency response of :func:`broken_loop`.

    Crossovers are bracketed on a log-spaced grid and refined by bisection (the conventions of
    ``control.stability_margins``, whose polynomial method is unreliable for the sampled loops).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).
    disk : bool
        Also the balanced disk margins (:func:`disk_margins`, python-control's ``disk_margins``).
    exact_delay : bool
        Sampled loops: also the exact delay margin
        (:func:`~fnnsmc_cg.linearize.sampled.sampled_delay_margin`).

    Returns
    -------
    tuple of JointMargins
        One per joint, in joint order.

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    out = []
    grid = (MARGIN_GRID[0], MARGIN_GRID[1] if Ts is None else math.pi / Ts)
    for j in range(loop.n):
        L = broken_loop(loop, j, Ts)
        extra = {"grid": grid}
        if disk:
            a, g, p, w = disk_margins(L)
            extra |= {"disk_margin": a, "disk_gain_margin_db": g, "disk_phase_margin_deg": p, "w_disk": w}
        if Ts is not None and exact_delay:
            extra["delay_margin_exact_s"] = sampled_delay_margin(loop, j, Ts)
        out.append(_joint_margin(j, *_margins(L), **extra))
    return tuple(out)


#: Largest ``w_c Ts`` (gain crossover times the sample time) at which a continuous-time margin stands
#: for the sampled loop: above it the ZOH's half-sample delay costs more than ``0.3 / 2`` rad = 8.6 deg.
WC_TS_MAX = 0.3
#: By how much a continuous figure may exceed the sampled one before it is called not valid for the
#: sampled loop: phase margin [deg], gain margins [dB] (upper and disk), delay margin (relative).
MATERIAL = {"phase_margin_deg": 5.0, "gain_margin_db": 1.0, "delay_margin_rel": 0.1}


def _exceeds_db(c: float, s: float, tol: float) -> bool:
    """A continuous gain margin (dB) above the sampled one by more than ``tol`` (inf against finite: yes)."""
    if math.isinf(c) and c > 0:
        return not (math.isinf(s) and s > 0)
    return c - s > tol


def sampled_validity(cont: JointMargins, sampled: JointMargins, Ts: float) -> dict:
    """Whether a continuous-time joint margin stands for the loop sampled at ``Ts``.

    Not valid when ``w_c Ts > WC_TS_MAX`` for a gain crossover ``w_c`` of the continuous loop, or when
    a continuous figure exceeds the sampled one by more than :data:`MATERIAL` (phase margin, upper gain
    margin, disk gain margin, delay margin): the sampled loop (ZOH plant, controller as implemented)
    is what runs.

    Parameters
    ----------
    cont, sampled : JointMargins
        The same joint's margins of the continuous loop and of the loop sampled at ``Ts``
        (:func:`joint_margins` with ``Ts=None`` and ``Ts=Ts``).
    Ts : float
        The sample time [s].

    Returns
    -------
    dict
        ``valid`` (bool), ``wc_Ts`` (the largest ``w_c Ts`` [-], 0 without a crossover), ``reasons``
        (list of str, empty when valid) and ``sampled`` (the sampled figures compared: PM [deg], upper
        GM [dB], disk GM [dB], delay margin [s]).

    Examples
    --------
    >>> from fnnsmc_cg.linearize import linearize_loop, joint_margins, sampled_validity
    >>> loop = linearize_loop("pid")
    >>> c = joint_margins(loop)[1]                               # joint index 1, continuous
    >>> s = joint_margins(loop, loop.Ts, exact_delay=False)[1]    # the same, sampled at Ts = 1 ms
    >>> round(c.phase_margin_deg, 1), round(s.phase_margin_deg, 1)
    (113.7, 66.6)
    >>> round(c.disk_gain_margin_db, 1), round(s.disk_gain_margin_db, 2)
    (47.4, 2.83)
    >>> v = sampled_validity(c, s, loop.Ts)
    >>> v["valid"], v["reasons"][0]
    (False, 'w_c Ts = 1.09 > 0.3')
    """
    wc_ts = max((w * Ts for w in cont.w_gain_crossover), default=0.0)
    reasons = []
    if wc_ts > WC_TS_MAX:
        reasons.append(f"w_c Ts = {wc_ts:.3g} > {WC_TS_MAX:g}")
    if cont.phase_margin_deg - sampled.phase_margin_deg > MATERIAL["phase_margin_deg"]:
        reasons.append(f"PM {cont.phase_margin_deg:.4g} deg vs {sampled.phase_margin_deg:.4g} deg sampled")
    gu_c, gu_s = to_db(cont.gain_margin_upper), to_db(sampled.gain_margin_upper)
    if _exceeds_db(gu_c, gu_s, MATERIAL["gain_margin_db"]):
        reasons.append(f"GM up {gu_c:.3g} dB vs {gu_s:.3g} dB sampled")
    if cont.disk_gain_margin_db is not None and sampled.disk_gain_margin_db is not None and _exceeds_db(
            cont.disk_gain_margin_db, sampled.disk_gain_margin_db, MATERIAL["gain_margin_db"]):
        reasons.append(f"disk GM {cont.disk_gain_margin_db:.3g} dB vs {sampled.disk_gain_margin_db:.3g} dB sampled")
    dm_s = sampled.delay_margin_s if sampled.delay_margin_exact_s is None else sampled.delay_margin_exact_s
    if math.isfinite(cont.delay_margin_s) and cont.delay_margin_s > (1 + MATERIAL["delay_margin_rel"]) * dm_s or (
            math.isinf(cont.delay_margin_s) and math.isfinite(dm_s)):
        reasons.append(f"delay margin {cont.delay_margin_s:.3g} s vs {dm_s:.3g} s sampled")
    return {"valid": not reasons, "wc_Ts": float(wc_ts), "Ts": float(Ts), "reasons": reasons,
            "sampled": {"phase_margin_deg": float(sampled.phase_margin_deg), "gain_margin_upper_db": gu_s,
                        "disk_gain_margin_db": (None if sampled.disk_gain_margin_db is None
                                                else float(sampled.disk_gain_margin_db)),
                        "delay_margin_s": float(dm_s)}}


def input_loop(loop: LinearLoop, Ts: float | None = None) -> control.StateSpace:
    """``L = -K P``: the MIMO loop broken at all torque inputs (inputs ``tau[i]``, outputs ``tau_c[i]``).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).

    Returns
    -------
    control.StateSpace
        ``n x n`` loop from the plant torques ``tau[i]`` [N m] to the controller torques
        ``tau_c[i]`` [N m]; ``dt`` 0 or ``Ts``.

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    n = loop.n
    A, B, K = _open_loop(loop, Ts)
    return control.ss(A, B, -K, np.zeros((n, n)), 0 if Ts is None else Ts, inputs=signal_names("tau", n),
                      outputs=signal_names("tau_c", n), name="L")


def frequency_response(sys: control.StateSpace, omega: np.ndarray) -> np.ndarray:
    """The exact complex frequency response of a state-space system, by one linear solve per frequency.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous (evaluated at ``j omega``) or discrete (at ``exp(j omega dt)``).
    omega : numpy.ndarray, shape (K,)
        Frequencies [rad/s].

    Returns
    -------
    numpy.ndarray of complex, shape (K, ny, nu)
        ``C (s I - A)^-1 B + D`` at each frequency.
    """
    if sys.isdtime(strict=True):
        s = np.exp(1j * omega * sys.dt)
    else:
        s = 1j * omega
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    if A.shape[0] == 0:
        return np.broadcast_to(D, (s.size,) + D.shape).astype(complex)
    M = s[:, None, None] * np.eye(A.shape[0])[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (s.size,) + B.shape))
    return C[None] @ X + D[None]


def sensitivity(loop: LinearLoop, omega=None, Ts: float | None = None) -> Sensitivity:
    """Singular values of the input sensitivity S and complementary sensitivity T over frequency.

    ``S = (I + L)^-1``, ``T = L S`` with ``L`` of :func:`input_loop`, evaluated at ``j omega``
    (sampled: at ``exp(j omega Ts)``).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    omega : array_like, shape (K,), optional
        Frequencies [rad/s], > 0 (default 1500 log-spaced from 1e-3 to 1e5 rad/s, or to the
        Nyquist frequency ``pi / Ts``).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).

    Returns
    -------
    Sensitivity
        The singular values (n, K) [-] and the peaks ``Ms``, ``Mt`` [-] with their frequencies [rad/s].

    Raises
    ------
    ConfigError
        ``omega`` not all > 0, or ``Ts`` is not a number > 0.
    """
    if omega is None:
        hi = 1e5 if Ts is None else math.pi / Ts
        omega = np.logspace(-3, math.log10(hi), 1500)
    omega = check_positive("omega", omega, ConfigError).ravel()
    L = frequency_response(input_loop(loop, Ts), omega)
    n = loop.n
    I = np.eye(n)
    S = np.linalg.inv(I[None] + L)
    T = L @ S
    sS = np.linalg.svd(S, compute_uv=False).T
    sT = np.linalg.svd(T, compute_uv=False).T
    iS, iT = int(np.argmax(sS[0])), int(np.argmax(sT[0]))
    edge = (0, omega.size - 1)
    return Sensitivity(omega=omega, sigma_S=sS, sigma_T=sT, Ms=float(sS[0, iS]), Mt=float(sT[0, iT]),
                       w_Ms=float(omega[iS]), w_Mt=float(omega[iT]), Ms_at_grid_edge=iS in edge,
                       Mt_at_grid_edge=iT in edge)


@dataclass(frozen=True, eq=False)
class Tracking:
    """Tracking of each joint's own reference: ``T_ii`` from ``q_des[i]`` (with its derivatives) to ``q[i]``.

    The reference is a trajectory: ``q_des = a e^{j w t}`` comes with ``qdot_des = j w q_des`` and
    ``qddot_des = -w^2 q_des``, so ``T_ii(jw) = H_q + j w H_qdot - w^2 H_qddot`` (the three reference
    inputs of the closed loop); ``S_ii = 1 - T_ii`` is ``e[i] / q_des[i]``.  The other joints'
    references are held.

    Attributes
    ----------
    omega : numpy.ndarray, shape (K,)
        Frequencies [rad/s].
    T, S : numpy.ndarray of complex, shape (n, K)
        ``T_ii`` and ``S_ii`` per joint.
    w_B : numpy.ndarray, shape (n,)
        Tracking bandwidth [rad/s]: the lowest frequency where ``|S_ii|`` reaches ``1/sqrt(2)``
        (the error is attenuated by at least 3 dB below it); ``inf`` if not inside the grid.
    w_BT : numpy.ndarray, shape (n,)
        The highest frequency where ``|T_ii|`` is still ``>= 1/sqrt(2)`` [rad/s] (``inf``: not inside the grid).
    peak_T : numpy.ndarray, shape (n,)
        ``max |T_ii|`` over the grid [-] (resonance / overshoot indicator).
    grid : tuple of float
        ``(w_min, w_max)`` [rad/s].
    """

    omega: np.ndarray
    T: np.ndarray
    S: np.ndarray
    w_B: np.ndarray
    w_BT: np.ndarray
    peak_T: np.ndarray
    grid: tuple

    def to_dict(self) -> dict:
        """The per-joint figures as a JSON-ready dict (``inf``: not inside the grid).

        Returns
        -------
        dict
            ``w_B``, ``w_BT``, ``peak_T`` (lists), ``grid_rad_s``, ``definition``.
        """
        return {"w_B": [float(v) for v in self.w_B], "w_BT": [float(v) for v in self.w_BT],
                "peak_T": [float(v) for v in self.peak_T], "grid_rad_s": [float(v) for v in self.grid],
                "definition": "T_ii = q[i]/q_des[i] with qdot_des = jw q_des, qddot_des = -w^2 q_des; "
                              "w_B: lowest w with |1 - T_ii| = 1/sqrt(2); w_BT: highest w with |T_ii| >= 1/sqrt(2)"}


def _tracking_response(A, B, C, D, n: int, omega: np.ndarray, dt: float) -> np.ndarray:
    """``T_ii(omega)``, shape (n, K): rows ``q[i]``, columns ``q_des[i], qdot_des[i], qddot_des[i]``."""
    i = np.arange(n)
    cols = np.concatenate([n + i, 2 * n + i, 3 * n + i])
    Cq, Br, Dq = C[2 * n:], B[:, cols], D[2 * n:][:, cols]
    s = 1j * omega if dt == 0 else np.exp(1j * omega * dt)
    M = s[:, None, None] * np.eye(A.shape[0])[None] - A[None]
    H = Cq[None] @ np.linalg.solve(M, np.broadcast_to(Br.astype(complex), (s.size,) + Br.shape)) + Dq[None]
    jw = 1j * omega
    return (H[:, i, i] + jw[:, None] * H[:, i, n + i] - (omega ** 2)[:, None] * H[:, i, 2 * n + i]).T


def tracking_bandwidth(loop: LinearLoop, Ts: float | None = None, *, n_grid: int = 1000) -> Tracking:
    """Tracking bandwidth per joint from the reference channels of the closed loop.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop.
    Ts : float, optional
        None: continuous; a number: the sampled loop (reference sampled, ZOH plant) [s].
    n_grid : int
        Log-spaced grid points from 1e-3 rad/s to 1e5 rad/s (sampled: ``pi / Ts``); the crossings
        are refined by bisection on the exact response.

    Returns
    -------
    Tracking
        ``T_ii`` and ``S_ii`` on the grid, the bandwidths ``w_B`` and ``w_BT`` [rad/s] and the peak
        ``|T_ii|`` per joint.

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    if Ts is not None:
        Ts = float(check_positive("Ts", Ts, ConfigError))
    n = loop.n
    A, B, C, D = loop.matrices(Ts)
    dt = 0 if Ts is None else Ts
    hi = 1e5 if Ts is None else math.pi / Ts
    w = np.logspace(-3, math.log10(hi), n_grid)
    T = _tracking_response(A, B, C, D, n, w, dt)
    S = 1.0 - T
    lim = 1.0 / math.sqrt(2.0)
    wB, wBT = np.full(n, np.inf), np.full(n, np.inf)

    def exact(i, ww, what):
        t = _tracking_response(A, B, C, D, n, np.array([ww]), dt)[i, 0]
        return math.log(abs(1.0 - t if what == "S" else t) / lim)

    for i in range(n):
        above = np.abs(S[i]) >= lim
        k = int(np.argmax(above))
        if above[k]:
            wB[i] = w[k] if k == 0 else _bisect(lambda ww: exact(i, ww, "S"), w[k - 1], w[k],
                                                 math.log(abs(S[i, k - 1]) / lim))
        inT = np.abs(T[i]) >= lim
        if inT.any():
            k = int(np.nonzero(inT)[0][-1])
            if k < w.size - 1:
                wBT[i] = _bisect(lambda ww: exact(i, ww, "T"), w[k], w[k + 1], math.log(abs(T[i, k]) / lim))
    return Tracking(omega=w, T=T, S=S, w_B=wB, w_BT=wBT, peak_T=np.abs(T).max(axis=1), grid=(float(w[0]), float(w[-1])))
