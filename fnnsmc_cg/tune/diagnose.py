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
per-joint loops on an arm whose joints' inertias differ by orders of magnitude and couple).
Otherwise the gap is the controller's own (its feed-forward inner loops, its sliding gain's
high-frequency gain), and a PD shows that these crossovers are open.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from symbolic.errors import ConfigError

__all__ = ["PD_CROSSOVER", "LOW_CROSSOVER", "Diagnosis", "diagnose", "pd_margins"]

#: ``w_c / w`` of the critically damped PD ``(2 w s + w^2) / s^2``: ``x^2 - 4 x - 1 = 0``, ``x = (w_c / w)^2``.
PD_CROSSOVER = math.sqrt(2.0 + math.sqrt(5.0))
#: Frequencies of the diagnosis's response (log-spaced to pi / Ts).
GRID = 400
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
        The PD with the same crossovers at ``t_Ms``: its Ms and smallest disk margin.
    pd_limit_Ts : float
        The largest common ``w_c Ts`` at which the PD meets both bounds (0: none from
        :data:`LOW_CROSSOVER` up).
    pd_low_Ms, pd_low_disk : float
        The PD with every joint at ``w_c Ts =`` :data:`LOW_CROSSOVER` (far below where sampling costs
        margin): what the arm's inertia coupling alone leaves for decentralised loops.
    structural : bool
        The PD with the same crossovers fails a bound the candidate fails.
    cause : str
        ``"coupling"`` (the PD fails even at :data:`LOW_CROSSOVER`: no bandwidth helps a per-joint
        law; Ms is measured in torque units across joints of very different inertia), ``"sampling"``
        (the PD fails at the candidate's crossovers but not at a low one: the one-sample delay and the
        ZOH at that bandwidth), or ``"controller"`` (the PD meets the bounds at these crossovers: the
        controller's own terms, e.g. its feed-forward inner loops or its sliding gain).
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
        lim = (f"up to w_c Ts = {self.pd_limit_Ts:.3g}" if self.pd_limit_Ts > 0 else
               f"at no w_c Ts >= {LOW_CROSSOVER:g} (there: Ms {self.pd_low_Ms:.3g}, disk margin {self.pd_low_disk:.3g})")
        pd = (f"a PD with the same crossovers on the same sampled plant has Ms {self.pd_Ms:.3g}, disk margin "
              f"{self.pd_disk:.3g}, and meets Ms <= {ms_max:g} and disk >= {disk_min:.3g} {lim}")
        label = {"coupling": "STRUCTURAL (the arm's inertia coupling: per-joint loops miss the bounds at any bandwidth)",
                 "sampling": "STRUCTURAL (sampling: the one-sample delay and ZOH at this bandwidth)",
                 "controller": "not structural (the controller's own terms)"}[self.cause]
        return f"{label}: {head}; {pd}"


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


def pd_margins(setup, pid, q_t: float, w, *, omega=None) -> tuple:
    """``(disk, Ms)`` of a critically damped PD per joint at bandwidth ``w`` on the setup's sampled plant.

    Parameters
    ----------
    setup : LinearSetup
        The tune's plant, scenario and sample time (:func:`~fnnsmc_cg.tune.constraints.linear_setup`).
    pid : Controller
        A ``pid`` controller for the same arm and sample time (its gains replaced here).
    q_t : float
        The operating point [s] along the reference.
    w : array_like, shape (n,)
        Per-joint ``w`` [rad/s] (crossover ``PD_CROSSOVER w``).
    omega : numpy.ndarray, optional
        Frequencies [rad/s] (default :data:`GRID` log-spaced to pi / Ts).

    Returns
    -------
    (float, float)
        The smallest balanced disk margin over the joints and Ms (0 and inf for an unstable loop).
    """
    from fnnsmc_cg import linearize as lz
    Ts, n = pid.Ts, pid.n
    loop0 = lz.linearize_loop_along(pid, np.array([q_t]), model=setup.plant, scenario=setup.scenario)[0]
    M = np.asarray(setup.plant.M(loop0.operating_point), float)
    m = 1.0 / np.diag(np.linalg.inv(M))           # the inertia each joint sees with the others free
    w = np.asarray(w, float)
    p = np.array(pid.p0, float)
    for j in range(n):
        p[pid.param_index(f"Kp[{j}]")] = m[j] * w[j] ** 2
        p[pid.param_index(f"Kd[{j}]")] = 2.0 * m[j] * w[j]
        p[pid.param_index(f"Ki[{j}]")] = 1e-3 * m[j] * w[j] ** 3      # ~0: a PD (Ki = 0 has no equilibrium)
    loop = lz.linearize_loop_along(pid, np.array([q_t]), model=setup.plant, scenario=setup.scenario, params=p)[0]
    if lz.spectral_radius(loop, Ts) >= 1.0:
        return 0.0, math.inf
    om = np.logspace(-1, math.log10(math.pi / Ts * 0.999), GRID) if omega is None else omega
    _, S = _loop_figures(lz, loop, Ts, om)
    return _disk_Ms(S)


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
    from fnnsmc_cg.presets import controller_for
    pid = controller_for("pid", spec.robot, Ts=Ts)
    wc_fill = np.array([x if math.isfinite(x) else 0.01 for x in wc])
    pd_disk, pd_Ms = pd_margins(setup, pid, t, wc_fill / Ts / PD_CROSSOVER, omega=om)

    def ok(x):
        d, m = pd_margins(setup, pid, t, np.full(n, x / Ts / PD_CROSSOVER), omega=om)
        return d >= spec.disk_min and m <= spec.ms_max
    low_disk, low_Ms = pd_margins(setup, pid, t, np.full(n, LOW_CROSSOVER / Ts / PD_CROSSOVER), omega=om)
    lo, hi = 0.0, None
    for x in (LOW_CROSSOVER, 0.05, 0.1, 0.2, 0.4, 0.8):
        if ok(x):
            lo = x
        else:
            hi = x
            break
    if hi is not None and lo > 0:
        for _ in range(5):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    Ms_c, disk_c = float(fig["Ms"][i]), float(fig["disk"][i_d, j_d])
    structural = bool((Ms_c > spec.ms_max and pd_Ms > spec.ms_max) or (disk_c < spec.disk_min and pd_disk < spec.disk_min))
    low_fails = bool((Ms_c > spec.ms_max and low_Ms > spec.ms_max) or (disk_c < spec.disk_min and low_disk < spec.disk_min))
    cause = "coupling" if structural and low_fails else ("sampling" if structural else "controller")
    return Diagnosis(t_Ms=t, Ms=Ms_c, joint_Ms=joint, w_peak_Ts=float(om[k] * Ts), t_disk=float(fig["t"][i_d]),
                     disk=disk_c, joint_disk=int(j_d), crossover_Ts=tuple(wc), nyquist_gain=nyq, pd_Ms=float(pd_Ms),
                     pd_disk=float(pd_disk), pd_limit_Ts=float(lo), pd_low_Ms=float(low_Ms),
                     pd_low_disk=float(low_disk), structural=structural, cause=cause)
