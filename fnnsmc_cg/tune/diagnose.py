"""Why a tune is infeasible: the binding joint and operating point, and whether the limit is structural.

:func:`diagnose` takes the best candidate of a tune and, at the operating point of its largest input
sensitivity ``Ms`` (and of its smallest disk margin), measures

* where the peak of ``sigma_max(S(e^{j w Ts}))`` lies (``w_peak Ts``; near ``pi`` is the Nyquist
  frequency: the feedback's gain at the highest frequency the sampled loop has, not its crossover)
  and which joint carries it (the largest entry of the input singular vector);
* the crossover ``w_c`` of each joint's own loop ``L_jj`` (``|L_jj| = 1``) and ``|L_jj|`` at Nyquist;
* the reference: a pure PD (the ``pid`` controller with ``Ki`` ~ 0) on the **same** sampled plant at
  the same operating point, each joint critically damped (``Kp_j = m_j w_j^2``, ``Kd_j = 2 m_j w_j``,
  ``m_j = 1 / (M^-1(q))_jj``) with the same crossover as the candidate's (``w_c = 2.058 w`` for this
  PD), and the largest common crossover ``w_c Ts`` at which that PD still meets both bounds.

The limit is called **structural** when the PD with the candidate's crossovers fails the same bound
on the same sampled plant too; its cause is ``sampling`` when the PD meets the bounds at a low
bandwidth (:data:`LOW_CROSSOVER`; at the candidate's, the one-sample delay and the zero-order hold
leave no room), ``coupling`` when it fails there too (the MIMO input sensitivity, in torque units, of
per-joint loops on an arm whose joints' inertias differ by orders of magnitude and couple).  For a law
with M_R-scaled terms (:data:`M_R_SCALED`) that PD is no lower bound: the cause is then
``coupling_law``, not called structural.
Otherwise the gap is the controller's own (its feed-forward inner loops, its sliding gain's
high-frequency gain), and a PD shows that these crossovers are open.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from symbolic.errors import ConfigError

__all__ = ["PD_CROSSOVER", "LOW_CROSSOVER", "M_R_SCALED", "classify", "Diagnosis", "diagnose", "pd_margins"]

#: ``w_c / w`` of the critically damped PD ``(2 w s + w^2) / s^2``: ``x^2 - 4 x - 1 = 0``, ``x = (w_c / w)^2``.
PD_CROSSOVER = math.sqrt(2.0 + math.sqrt(5.0))
#: Frequencies of the diagnosis's response (log-spaced to pi / Ts).
GRID = 400
#: Controller kinds whose law has M_R-scaled terms besides per-joint torque gains (the FNN-SMC / SMC's
#: ``M_R Lambda e'`` in either compensation): per-joint PD loops are no lower bound of their Ms, so an
#: inertia-coupling verdict is not called structural for them (the Panda's FNN-SMC: per-joint PD loops
#: cannot go below Ms 4.0, a 300 s tune reaches 1.88).
M_R_SCALED = ("fnnsmc", "smc")
#: ``w_c Ts`` of the low-bandwidth PD reference (where the delay costs about 1.7 deg).
LOW_CROSSOVER = 0.02


@dataclasses.dataclass(frozen=True)
class Diagnosis:
    """What binds, and whether a PD on the same sampled plant is limited the same way.

    Attributes
    ----------
    t_Ms : float
        Operating point of the largest Ms [s].
    Ms : float
        The candidate's Ms there.
    joint_Ms : int
        The joint (0-based) that carries the Ms peak.
    w_peak_Ts : float
        ``w Ts`` of the Ms peak (pi: the Nyquist frequency).
    t_disk : float
        Operating point of the smallest disk margin [s].
    disk : float
        The smallest disk margin.
    joint_disk : int
        Its joint (0-based).
    crossover_Ts : tuple of float
        Per joint ``w_c Ts`` of ``L_jj`` at ``t_Ms`` (nan: no crossover).
    nyquist_gain : tuple of float
        Per joint ``|L_jj(e^{j pi})|``.
    pd_Ms, pd_disk : float
        Ideal PD loops (:func:`pd_margins`, scaled like the controller: computed torque by M(q),
        the others per joint) on ``M(q)`` at ``t_Ms`` with the candidate's crossovers.
    pd_limit_Ts : float
        The largest ``w_c Ts`` at which the scalar sampled PD meets both bounds: the sampling limit.
    pd_low_Ms, pd_low_disk : float
        The same ideal loops with every joint at ``w_c Ts =`` :data:`LOW_CROSSOVER`.
    scalar_Ms, scalar_disk : float
        The scalar sampled PD at the binding joint's crossover (sampling alone).
    scaled : bool
        The ideal loops are inertia-scaled (computed torque).
    no_ff_friction, no_friction : tuple of float or None
        ``(disk, Ms)`` of the candidate at the binding points with the nominal model's friction
        removed (the controller's friction feed-forward), and with the plant's removed too (None: no
        friction, or not linearisable).
    structural : bool
        ``cause`` is neither ``"controller"`` nor ``"coupling_law"``.
    cause : str
        ``"friction"`` (without the plant's and the nominal model's friction the candidate meets the
        bounds: at a velocity reversal the linearised Coulomb slope ``Fc / width`` is a large damping,
        and the controller's feed-forward of it acts one sample late: an inner loop of gain near 1
        that no feedback gain removes), ``"sampling"`` (the scalar sampled PD at the binding joint's crossover fails the bound: the
        one-sample derivative and the ZOH at that bandwidth), ``"coupling"`` (it passes, but the
        ideal loops on ``M(q)`` with the candidate's crossovers fail: per-joint bandwidths that
        differ, on an inertia whose joints couple; Ms is measured in torque units), ``"coupling_law"``
        (the same for a law with M_R-scaled terms, :data:`M_R_SCALED`: not a lower bound), or
        ``"controller"`` (the ideal loops meet the bounds: the controller's own terms, e.g. its
        feed-forward inner loops, the frozen FNN or its sliding gain).
    """

    t_Ms: float
    Ms: float
    joint_Ms: int
    w_peak_Ts: float
    t_disk: float
    disk: float
    joint_disk: int
    crossover_Ts: tuple
    nyquist_gain: tuple
    pd_Ms: float
    pd_disk: float
    pd_limit_Ts: float
    pd_low_Ms: float
    pd_low_disk: float
    scalar_Ms: float
    scalar_disk: float
    scaled: bool
    no_ff_friction: tuple | None
    no_friction: tuple | None
    structural: bool
    cause: str

    def sentence(self, ms_max: float, disk_min: float) -> str:
        """One sentence for the infeasible line.

        Parameters
        ----------
        ms_max : float
            The Ms bound.
        disk_min : float
            The disk-margin bound.

        Returns
        -------
        str
            Binding joint and point, the peak's frequency, and the PD's figures.
        """
        j = self.joint_Ms
        wc = self.crossover_Ts[j]
        head = (f"binding: Ms {self.Ms:.3g} at t = {self.t_Ms:.3g} s on joint {j + 1} (peak at w Ts = "
                f"{self.w_peak_Ts:.2f}, joint {j + 1}'s crossover w_c Ts = {wc:.3g}, |L| at Nyquist "
                f"{self.nyquist_gain[j]:.2g}), disk margin {self.disk:.3g} at t = {self.t_disk:.3g} s on joint "
                f"{self.joint_disk + 1}")
        kind = "inertia-scaled" if self.scaled else "per-joint"
        pd = (f"a sampled PD alone at that crossover has Ms {self.scalar_Ms:.3g} (it meets Ms <= {ms_max:g} and disk "
              f">= {disk_min:.3g} up to w_c Ts = {self.pd_limit_Ts:.3g}); ideal {kind} PD loops on this M(q) with "
              f"the same crossovers have Ms {self.pd_Ms:.3g}, disk margin {self.pd_disk:.3g} (all at w_c Ts = "
              f"{LOW_CROSSOVER:g}: Ms {self.pd_low_Ms:.3g})")
        fr = ""
        if self.no_ff_friction is not None:          # a controller with a friction feed-forward
            fr = (f"; without the controller's friction feed-forward Ms {self.no_ff_friction[1]:.3g}, disk margin "
                  f"{self.no_ff_friction[0]:.3g}")
        if self.no_friction is not None:
            fr += f"{'; without' if not fr else ', without'} any friction Ms {self.no_friction[1]:.3g}, disk margin " \
                  f"{self.no_friction[0]:.3g}"
        label = {"friction": "STRUCTURAL (friction at a velocity reversal, fed forward one sample late)",
                 "coupling": "STRUCTURAL (inertia coupling with these per-joint bandwidths)",
                 "coupling_law": ("not proven structural (ideal per-joint PD loops with these crossovers fail too, "
                                  "but this law's M_R-scaled terms are no per-joint PD: a longer --budget or "
                                  "--compensation full may meet the bounds)"),
                 "sampling": "STRUCTURAL (sampling: the one-sample derivative and the ZOH at this bandwidth)",
                 "controller": "not structural (the controller's own terms: ideal PD loops meet the bounds)"}[self.cause]
        return f"{label}: {head}{fr}; {pd}"


def classify(kind: str, *, binds: bool, friction_free_meets: bool, scalar_fails: bool, pd_fails: bool) -> str:
    """The cause of an infeasible candidate from the diagnosis's comparisons (see the module docstring).

    Parameters
    ----------
    kind : str
        The controller's kind (:attr:`Controller.kind`).
    binds : bool
        The candidate fails a margin bound at its binding points.
    friction_free_meets : bool
        Without the plant's and the nominal model's friction the candidate meets both bounds.
    scalar_fails : bool
        A scalar sampled PD at the binding joint's crossover fails the bounds (sampling).
    pd_fails : bool
        Ideal PD loops on M(q) with the candidate's crossovers fail the bounds.

    Returns
    -------
    str
        ``"controller"`` (nothing binds, or ideal PD loops meet the bounds), ``"friction"``,
        ``"sampling"``, ``"coupling"``, or ``"coupling_law"`` (the coupling verdict for a law with
        M_R-scaled terms, :data:`M_R_SCALED`, for which the per-joint PD is no lower bound).
    """
    if not binds:                                  # the candidate meets both bounds: nothing binds
        return "controller"
    if friction_free_meets:
        return "friction"
    if scalar_fails:
        return "sampling"
    if pd_fails:
        return "coupling_law" if kind in M_R_SCALED else "coupling"
    return "controller"


def _without_friction(setup, params, times, *, plant: bool):
    """``(disk, Ms)`` at ``times`` with the nominal model's friction (and the plant's) removed; None without friction."""
    from fnnsmc_cg.tune import constraints as cons

    def bare(m):
        f = m.friction
        if f.model == "none" or not (any(f.viscous) or any(f.coulomb)):
            return None
        return m.with_friction(dataclasses.replace(f, viscous=tuple(0.0 for _ in f.viscous),
                                                   coulomb=tuple(0.0 for _ in f.coulomb)))
    nom = None if setup.nominal is None else bare(setup.nominal)
    pl = bare(setup.plant) if plant else setup.plant
    if pl is None or (setup.nominal is not None and nom is None) or (setup.nominal is None and not plant):
        return None
    fig = cons.point_figures(dataclasses.replace(setup, plant=pl, nominal=nom if setup.nominal is not None else None),
                             params, times)
    if fig is None or not np.all(np.isfinite(fig["Ms"])):
        return (0.0, math.inf)
    return float(np.min(fig["disk"])), float(np.max(fig["Ms"]))


def _loop_figures(lz, loop, Ts: float, omega: np.ndarray) -> tuple:
    L = lz.frequency_response(lz.input_loop(loop, Ts), omega)
    n = loop.n
    with np.errstate(all="ignore"):
        S = np.linalg.inv(np.eye(n)[None] + L)
    return L, S


def _disk_Ms(S: np.ndarray) -> tuple:
    with np.errstate(all="ignore"):
        Ms = float(np.max(np.linalg.svd(S, compute_uv=False)[:, 0]))
        d = np.max(np.abs(np.diagonal(S, axis1=1, axis2=2) - 0.5), axis=0)
    return float(np.min(1.0 / d)), Ms


def pd_margins(M, w, Ts: float, *, scaled: bool, omega=None) -> tuple:
    """``(disk, Ms)`` of ideal PD loops on the sampled double integrators of the inertia ``M``.

    Each joint j has the critically damped PD ``c_j(z) = w_j^2 + 2 w_j (1 - z^-1) / Ts`` (backward
    difference, as the controllers differentiate) on the ZOH-sampled unit double integrator
    ``G(z) = Ts^2 (z + 1) / (2 (z - 1)^2)``.  ``scaled``: the law is scaled by the inertia (computed
    torque, exact model: ``L = M diag(c_j G) M^-1``, so ``S = M diag(s_j) M^-1``); otherwise per joint
    with the inertia it sees with the others free (``L = diag(m_j c_j) G M^-1``, ``m_j = 1 /
    (M^-1)_jj``).  With one ``w`` for every joint the scaled loop's ``S`` is the scalar ``s(z)`` times
    ``I``: what sampling alone costs.  Gravity, friction and the nominal model's terms are left out
    (exactly cancelled): what remains is the delay of sampling and the inertia coupling.

    Parameters
    ----------
    M : array_like, shape (n, n)
        The inertia matrix at the operating point [kg m^2].
    w : array_like, shape (n,)
        Per-joint ``w`` [rad/s] (crossover :data:`PD_CROSSOVER` x ``w``).
    Ts : float
        Sample time [s].
    scaled : bool
        Inertia-scaled (computed torque) or per-joint loops.
    omega : numpy.ndarray, optional
        Frequencies [rad/s] (default :data:`GRID` log-spaced to pi / Ts).

    Returns
    -------
    (float, float)
        The smallest balanced disk margin over the joints and Ms (0 and inf for an unstable loop).
    """
    M = np.asarray(M, float)
    n = M.shape[0]
    w = np.asarray(w, float)
    om = np.logspace(-1, math.log10(math.pi / Ts * 0.999), GRID) if omega is None else np.asarray(omega, float)
    z = np.exp(1j * om * Ts)
    G = Ts ** 2 * (z + 1) / (2 * (z - 1) ** 2)
    c = w[None, :] ** 2 + 2 * w[None, :] * (1 - 1 / z[:, None]) / Ts          # (K, n)
    Minv = np.linalg.inv(M)
    if scaled:
        sj = 1.0 / (1.0 + c * G[:, None])
        S = np.einsum("ij,kj,jl->kil", M, sj, Minv)
        # stability of each scalar loop: the characteristic polynomial (z-1)^2 + Ts^2/2 (z+1) c(z) z / z
        stable = all(_scalar_stable(wj, Ts) for wj in w)
    else:
        m = 1.0 / np.diag(Minv)
        L = (m[None, :, None] * c[:, :, None]) * G[:, None, None] * Minv[None]
        with np.errstate(all="ignore"):
            S = np.linalg.inv(np.eye(n)[None] + L)
        stable = _mimo_stable(M, m, w, Ts)
    if not stable:
        return 0.0, math.inf
    return _disk_Ms(S)


def _scalar_stable(w: float, Ts: float) -> bool:
    # z (z - 1)^2 + Ts^2 / 2 (z + 1) (w^2 z + 2 w (z - 1) / Ts) = 0
    a = np.polyadd(np.polymul([1, 0], [1, -2, 1]),
                   0.5 * Ts ** 2 * np.polymul([1, 1], [w ** 2 + 2 * w / Ts, -2 * w / Ts]))
    return bool(np.max(np.abs(np.roots(a))) < 1.0)


def _mimo_stable(M, m, w, Ts) -> bool:
    # state (q_k, q_{k-1}, v_k) of the sampled loop: the discrete PD on the ZOH double integrator M^-1 u
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    Kp, Kd = np.diag(m * w ** 2), np.diag(2 * m * w)
    # u_k = -Kp q_k - Kd (q_k - q_{k-1}) / Ts ; q_{k+1} = q_k + Ts v_k + Ts^2/2 M^-1 u_k ; v_{k+1} = v_k + Ts M^-1 u_k
    Ku_q, Ku_qm = -(Kp + Kd / Ts), Kd / Ts
    I, Z = np.eye(n), np.zeros((n, n))
    A = np.block([[I + 0.5 * Ts ** 2 * Minv @ Ku_q, 0.5 * Ts ** 2 * Minv @ Ku_qm, Ts * I],
                  [I, Z, Z],
                  [Ts * Minv @ Ku_q, Ts * Minv @ Ku_qm, I]])
    return bool(np.max(np.abs(np.linalg.eigvals(A))) < 1.0)


def diagnose(setup, spec, params, times) -> Diagnosis:
    """The :class:`Diagnosis` of the parameters ``params`` at the operating points ``times``.

    Parameters
    ----------
    setup : LinearSetup
        The tune's (:func:`~fnnsmc_cg.tune.constraints.linear_setup`).
    spec : TuneSpec
        Its ``disk_min`` and ``ms_max``.
    params : array_like, shape (n_params,)
        The candidate's run-time parameters.
    times : array_like
        Operating points [s] (e.g. the verification's 40).

    Returns
    -------
    Diagnosis
        Binding point and joint, the crossovers, the PD reference and the structural verdict.

    Raises
    ------
    ConfigError
        The loop is unstable or cannot be linearised (no margins to diagnose).
    """
    from fnnsmc_cg import linearize as lz
    from fnnsmc_cg.tune import constraints as cons
    ctrl = setup.ctrl
    Ts, n = ctrl.Ts, ctrl.n
    fig = cons.point_figures(setup, params, times)
    if fig is None or not np.all(np.isfinite(fig["Ms"])):
        raise ConfigError("diagnose: the loop is unstable or cannot be linearised at some operating point")
    i = int(np.argmax(fig["Ms"]))
    i_d, j_d = np.unravel_index(int(np.argmin(fig["disk"])), fig["disk"].shape)
    t = float(fig["t"][i])
    loop = lz.linearize_loop_along(ctrl, np.array([t]), model=setup.plant, scenario=setup.scenario,
                                   params=np.asarray(params, float), nominal=setup.nominal)[0]
    om = np.logspace(-1, math.log10(math.pi / Ts * 0.999), GRID)
    L, S = _loop_figures(lz, loop, Ts, om)
    U, sv, _ = np.linalg.svd(S)
    k = int(np.argmax(sv[:, 0]))
    joint = int(np.argmax(np.abs(U[k, :, 0])))
    wc = []
    for j in range(n):
        above = np.where(np.abs(L[:, j, j]) >= 1.0)[0]
        wc.append(float(om[above[-1]] * Ts) if above.size else math.nan)
    nyq = tuple(float(abs(L[-1, j, j])) for j in range(n))
    M = np.asarray(setup.plant.M(loop.operating_point), float)
    scaled = ctrl.kind == "ct"
    w = np.array([x if math.isfinite(x) else LOW_CROSSOVER for x in wc]) / Ts / PD_CROSSOVER
    pd_disk, pd_Ms = pd_margins(M, w, Ts, scaled=scaled, omega=om)
    low_disk, low_Ms = pd_margins(M, np.full(n, LOW_CROSSOVER / Ts / PD_CROSSOVER), Ts, scaled=scaled, omega=om)
    one = np.eye(1)
    s_disk, s_Ms = pd_margins(one, w[joint:joint + 1], Ts, scaled=True, omega=om)

    def ok(x):
        d, m = pd_margins(one, [x / Ts / PD_CROSSOVER], Ts, scaled=True, omega=om)
        return d >= spec.disk_min and m <= spec.ms_max
    lo, hi = 0.0, None
    for x in (LOW_CROSSOVER, 0.05, 0.1, 0.2, 0.4, 0.8, 1.6):
        if ok(x):
            lo = x
        else:
            hi = x
            break
    if hi is not None and lo > 0:
        for _ in range(6):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    Ms_c, disk_c = float(fig["Ms"][i]), float(fig["disk"][i_d, j_d])
    tt = np.array(sorted({t, float(fig["t"][i_d])}))
    nf = _without_friction(setup, params, tt, plant=False)
    nf_all = _without_friction(setup, params, tt, plant=True)

    def fails(d, m):
        return bool((Ms_c > spec.ms_max and m > spec.ms_max) or (disk_c < spec.disk_min and d < spec.disk_min))
    cause = classify(ctrl.kind, binds=fails(0.0, math.inf),
                     friction_free_meets=nf_all is not None and not fails(*nf_all),
                     scalar_fails=fails(s_disk, s_Ms), pd_fails=fails(pd_disk, pd_Ms))
    structural = cause not in ("controller", "coupling_law")
    return Diagnosis(t_Ms=t, Ms=Ms_c, joint_Ms=joint, w_peak_Ts=float(om[k] * Ts), t_disk=float(fig["t"][i_d]),
                     disk=disk_c, joint_disk=int(j_d), crossover_Ts=tuple(wc), nyquist_gain=nyq, pd_Ms=float(pd_Ms),
                     pd_disk=float(pd_disk), pd_limit_Ts=float(lo), pd_low_Ms=float(low_Ms),
                     pd_low_disk=float(low_disk), scalar_Ms=float(s_Ms), scalar_disk=float(s_disk), scaled=scaled,
                     no_ff_friction=nf, no_friction=nf_all,
                     structural=structural, cause=cause)
