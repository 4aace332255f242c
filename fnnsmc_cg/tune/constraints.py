"""The constraints of ``fnnsmc-cg tune``: each a number ``g`` with ``g <= 0`` where it holds.

Scaled so that ``g = 1`` is a violation as large as the bound itself:

``peak_torque``
    ``saturated / SATURATION_FRACTION - 1`` (:mod:`~fnnsmc_cg.tune.objective`): the controller
    clamps at ``tau_max``, so its peak ``|tau_j| <= tau_max_j`` always holds on the output; what can
    fail is the time at the clamp: at most 1 % of the samples of every scenario and payload (the
    first transient may touch it; a diverged run: 100).
``joint_limits``
    ``limits - 1`` (:func:`fnnsmc_cg.tune.objective.limit_ratio`): every run of every scenario and
    payload within the plant's position and speed limits (a diverged run: 100).
``tracking``
    ``hold - 1`` (:func:`fnnsmc_cg.tune.objective.hold_ratio`): every run tracks at least as well
    as holding the start pose would (a diverged run: 100).
``stability``
    ``rho - 1 - NEUTRAL_TOL`` (modes within :data:`fnnsmc_cg.loop_checks.NEUTRAL_TOL` of the unit
    circle are neutral, as in the checks: an integrator with zero gain; an unstable loop: ``1 + 10 (rho - 1)``, so that it ranks after every stable one): the sampled linearised loop (:func:`fnnsmc_cg.linearize.linearize_loop_along`,
    the same frozen-time loops as :func:`fnnsmc_cg.loop_checks.sampled_stability_check`) at
    ``points`` operating points over one period of the first scenario's reference; ``rho`` the
    largest spectral radius.
``Ts_limit``
    ``rho(ts_factor Ts) - 1``: the same loops stable at ``ts_factor`` x the sample time.
``disk_margin``
    ``1 - alpha / disk_min``: the smallest balanced disk margin ``alpha = 1 / max_w |S_jj - 1/2|``
    over the joints (the loop broken at joint j with the others closed has the sensitivity
    ``S_jj``, :func:`margins_on_grid`; the sampled frequency response up to ``pi / Ts``) and the points;
    one constraint per joint, ``disk_margin[j]`` (so that the total violation sees every joint, not
    only the worst); ``disk_min`` = :func:`~fnnsmc_cg.tune.problem.disk_alpha` (+-6 dB and 35 deg).
``Ms``
    ``1 - ms_max / Ms``: the largest input sensitivity peak (:func:`fnnsmc_cg.linearize.sensitivity`).
``lyapunov_kr`` (FNN-SMC)
    ``1 - min(k_r) / (max(gamma) eta)`` (the chain's gain condition, eq. 20 and
    :class:`symbolic.verify.counterexample.LyapunovBounds`).
``lyapunov_Ks`` (FNN-SMC with ``chain_ks``)
    ``1 - min(Ks) / (d_e + xi_0)`` (the chain's (27)).
``chatter`` (with ``max_chatter``)
    ``chatter / (max_chatter chatter_start) - 1`` (the mean over the joints); with
    ``chatter_per_joint``, ``max_j chatter_j / (max_chatter chatter_start_j) - 1``: every joint's
    index no larger than ``max_chatter`` x its own at the start (the report's per-joint
    ``chattering_index``; the mean when a joint has no chattering at the start).

Both margin bounds are tightened by :data:`GRID_SAFETY` in the search.  The margins here are
computed on a frequency grid of :data:`GRID` points (the search's); the
verdicts written into the file are those of :func:`fnnsmc_cg.loop_checks.loop_checks` and
:func:`fnnsmc_cg.loop_checks.robustness_check` at the same bounds (:mod:`fnnsmc_cg.tune.driver`).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from symbolic.errors import ConfigError

from fnnsmc_cg.loop_checks import NEUTRAL_TOL

__all__ = ["GRID", "GRID_SAFETY", "CONSTRAINTS", "LinearSetup", "linear_setup", "linear_constraints", "point_figures", "merge_figures",
           "constraints_from_figures", "worst_points", "margins_on_grid", "lyapunov_constraints",
           "fnnsmc_gains", "violation"]

#: Frequencies of the search's margin computation (log-spaced to pi / Ts).
GRID = 120
#: The search's margin bounds are tightened by this fraction: its frequency grid misses the exact peak
#: (paper arm: Ms 2.69999912 on the grid, 2.70000804 exact; Panda FNN-SMC: a disk margin >= 0.3018 on the
#: grid at every point, 0.2991 exact; Ms 3.967 and 3.993), which failed ``tune:margins``; the tests allow the grid 2 %.
GRID_SAFETY = 0.01
#: Every constraint name, in report order.
CONSTRAINTS = ("peak_torque", "joint_limits", "tracking", "stability", "Ts_limit", "disk_margin[j]", "Ms", "lyapunov_kr", "lyapunov_Ks", "chatter",
               "ranges")


@dataclasses.dataclass(frozen=True, eq=False)
class LinearSetup:
    """What the linear constraints need, built once: controller, plant, scenario, times, nominal model.

    Attributes
    ----------
    ctrl : Controller
    plant : RobotModel
    scenario : Scenario
    times : numpy.ndarray
        Operating points [s] along the reference.
    nominal : RobotModel or None
    omega : numpy.ndarray
        The frequency grid [rad/s].
    ts_factor : float
        The ``Ts_limit`` constraint's factor on the sample time.
    """

    ctrl: object
    plant: object
    scenario: object
    times: np.ndarray
    nominal: object
    omega: np.ndarray
    ts_factor: float = 1.5


def linear_setup(spec, ctrl) -> LinearSetup:
    """The :class:`LinearSetup` of ``spec`` (the first scenario's reference, ``spec.points`` points).

    Parameters
    ----------
    spec : TuneSpec
        The settings (its first scenario, ``points``).
    ctrl : Controller
        The start controller.

    Returns
    -------
    LinearSetup
        Built once per tune.
    """
    from fnnsmc_cg.linearize.margins import MARGIN_GRID
    from fnnsmc_cg.linearize.models import reference_period
    from fnnsmc_cg.loop_checks import nominal_model
    from fnnsmc_cg.tune.problem import scenario_for

    sc = scenario_for(spec, spec.scenarios[0])
    plant = sc.plant()            # the scenario's arm, as fnnsmc_cg.loop_checks linearises it
    times = np.arange(spec.points) * (reference_period(sc) / spec.points)
    omega = np.logspace(math.log10(MARGIN_GRID[0]), math.log10(math.pi / ctrl.Ts * 0.999), GRID)
    nom = nominal_model(ctrl, plant) if ctrl.feedforward else None
    if nom is not None and spec.friction_feedforward in ("viscous", "none") and nom.friction.model != "none":
        # the controller was built without the Coulomb feed-forward (fnnsmc_cg.tuning.nominal_model's
        # friction_ff): its linearisation gets no Coulomb slope (the viscous part is in its step).
        # "reference" keeps the whole F_R, on qdot_des: the linearisation reads the controller's
        # params["friction_at"] and gives those joints no feed-forward slope on qdot
        nom = nom.with_friction(dataclasses.replace(nom.friction, coulomb=(0.0,) * len(nom.friction.coulomb)))
    return LinearSetup(ctrl, plant, sc, times, nom, omega, float(spec.ts_factor))


def margins_on_grid(lz, loop, Ts: float, omega: np.ndarray) -> tuple:
    """``(alpha, Ms)`` of one sampled loop from one MIMO frequency response on the grid ``omega``.

    With the input loop ``L`` (:func:`fnnsmc_cg.linearize.input_loop`) and ``S = (I + L)^-1``:
    ``Ms = max_w sigma_max(S)`` and, since the loop broken at input j with the others closed has
    the sensitivity ``S_jj`` (``S_jj = 1 / (1 + l_j)``), the balanced disk margin of joint j is
    ``1 / max_w |S_jj - 1/2|``; ``alpha`` is the smallest over the joints.

    Parameters
    ----------
    lz : module
        :mod:`fnnsmc_cg.linearize`.
    loop : LinearLoop
        One frozen-time loop.
    Ts : float
        [s].
    omega : numpy.ndarray
        [rad/s], below ``pi / Ts``.

    Returns
    -------
    (numpy.ndarray, float)
        The balanced disk margin of each joint, shape (n,), and Ms.
    """
    L = lz.frequency_response(lz.input_loop(loop, Ts), omega)
    n = loop.n
    with np.errstate(all="ignore"):
        S = np.linalg.inv(np.eye(n)[None] + L)
        Ms = float(np.max(np.linalg.svd(S, compute_uv=False)[:, 0]))
        d = np.abs(np.diagonal(S, axis1=1, axis2=2) - 0.5)
    dj = np.max(d, axis=0) if np.all(np.isfinite(d)) else np.full(n, math.inf)
    return np.where(dj > 0, 1.0 / dj, math.inf), (Ms if math.isfinite(Ms) else math.inf)


def point_figures(setup: LinearSetup, p, times=None) -> dict | None:
    """The raw linear figures of the parameters ``p`` at each operating point of ``times``.

    Parameters
    ----------
    setup : LinearSetup
        From :func:`linear_setup`.
    p : array_like, shape (n_params,)
        The candidate's run-time parameters.
    times : array_like, optional
        Operating points [s] (default ``setup.times``).

    Returns
    -------
    dict or None
        ``{"t": (P,), "rho": (P,), "rho_Ts": (P,), "disk": (P, n), "Ms": (P,)}`` per point (``disk``
        the balanced disk margin of each joint; 0 and inf at an unstable point), or None when the
        loop cannot be linearised (no equilibrium).
    """
    from fnnsmc_cg import linearize as lz
    ctrl = setup.ctrl
    Ts = ctrl.Ts
    t = np.asarray(setup.times if times is None else times, float)
    try:
        loops = lz.linearize_loop_along(ctrl, t, model=setup.plant, scenario=setup.scenario,
                                        params=np.asarray(p, float), nominal=setup.nominal)
    except (ConfigError, np.linalg.LinAlgError, RuntimeError):
        return None
    P, n = len(loops), ctrl.n
    rho = np.array([lz.spectral_radius(lp, Ts) for lp in loops])
    rho2 = np.array([lz.spectral_radius(lp, setup.ts_factor * Ts) for lp in loops]) if setup.ts_factor else rho
    disk, Ms = np.zeros((P, n)), np.full(P, math.inf)
    for i, lp in enumerate(loops):
        if rho[i] <= 1.0 + NEUTRAL_TOL:
            disk[i], Ms[i] = margins_on_grid(lz, lp, Ts, setup.omega)
    return {"t": t, "rho": rho, "rho_Ts": rho2, "disk": disk, "Ms": Ms}


def merge_figures(a: dict | None, b: dict | None) -> dict | None:
    """The figures of two sets of operating points as one set (the points of both).

    Parameters
    ----------
    a, b : dict or None
        From :func:`point_figures` (None: not linearisable).

    Returns
    -------
    dict or None
        The concatenation; None when either is None.
    """
    if a is None or b is None:
        return None
    return {k: np.concatenate([a[k], b[k]]) for k in a}


def constraints_from_figures(fig: dict | None, spec, n: int) -> dict:
    """``stability``, ``Ts_limit``, ``disk_margin[j]``, ``Ms`` (and the raw worst figures) of a set of points.

    Parameters
    ----------
    fig : dict or None
        From :func:`point_figures` or :func:`merge_figures`.
    spec : TuneSpec
        Its ``disk_min``, ``ms_max``.
    n : int
        Joints.

    Returns
    -------
    dict
        ``{"g": {name: g}, "rho": .., "rho_Ts": .., "disk": .., "Ms": .., "binding": {...}}``;
        ``binding`` names the operating point [s] and joint of the smallest disk margin and the point of
        the largest Ms.  A loop that cannot be linearised violates all four (g = 1).
    """
    if fig is None or len(fig["rho"]) == 0:
        return {"g": {"stability": 1.0, "Ts_limit": 1.0, **{f"disk_margin[{j}]": 1.0 for j in range(n)}, "Ms": 1.0},
                "rho": math.inf, "rho_Ts": math.inf, "disk": 0.0, "Ms": math.inf, "binding": {}}
    rho, rho2 = float(np.max(fig["rho"])), float(np.max(fig["rho_Ts"]))
    if rho <= 1.0 + NEUTRAL_TOL:
        dj = np.min(fig["disk"], axis=0)
        Ms = float(np.max(fig["Ms"]))
        i_d, j_d = np.unravel_index(int(np.argmin(fig["disk"])), fig["disk"].shape)
        binding = {"disk_t": float(fig["t"][i_d]), "disk_joint": int(j_d), "Ms_t": float(fig["t"][int(np.argmax(fig["Ms"]))])}
    else:   # no margins of an unstable loop: the violation grows with the spectral radius
        dj, Ms = np.zeros(n), math.inf
        binding = {"rho_t": float(fig["t"][int(np.argmax(fig["rho"]))])}
    disk = float(np.min(dj))
    # each g in (-inf, 1) for a stable loop, >= 1 for an unstable one (which ranks after every stable one);
    # a mode within NEUTRAL_TOL of the unit circle is neutral, as in fnnsmc_cg.loop_checks (CT's or PID's
    # integrator with Ki = 0: eigenvalue 1 exactly, neither decaying nor growing)
    unstable = 1.0 + 10.0 * max(rho - 1.0, 0.0)
    g = {"stability": (rho - 1.0 - NEUTRAL_TOL) if rho <= 1.0 + NEUTRAL_TOL else unstable,
         "Ts_limit": rho2 - 1.0 - NEUTRAL_TOL,
         **{f"disk_margin[{j}]": float(1.0 - dj[j] / (spec.disk_min * (1 + GRID_SAFETY))) if math.isfinite(dj[j])
            else -1.0 for j in range(n)},
         "Ms": (1.0 - spec.ms_max * (1 - GRID_SAFETY) / Ms) if math.isfinite(Ms) else unstable}
    return {"g": g, "rho": rho, "rho_Ts": rho2, "disk": disk, "Ms": Ms, "binding": binding}


def linear_constraints(setup: LinearSetup, spec, p) -> dict:
    """``stability``, ``Ts_limit``, ``disk_margin``, ``Ms`` of the parameters ``p`` at ``setup.times``.

    Parameters
    ----------
    setup : LinearSetup
        From :func:`linear_setup`.
    spec : TuneSpec
        Its ``disk_min``, ``ms_max``, ``ts_factor``.
    p : array_like, shape (n_params,)
        The candidate's run-time parameters.

    Returns
    -------
    dict
        :func:`constraints_from_figures` of :func:`point_figures`, with the per-point figures
        under ``"points"`` (for the active set, :func:`worst_points`).
    """
    fig = point_figures(setup, p)
    out = constraints_from_figures(fig, spec, setup.ctrl.n)
    out["points"] = fig
    return out


def worst_points(setup: LinearSetup, spec, p, current: dict | None, candidates, add: int) -> tuple:
    """The operating points of ``candidates`` that change the verdict of ``p`` most: the active set's step.

    Each point of ``candidates`` not in ``setup.times`` is scored by how much it raises the total
    violation of the linear constraints of ``p`` when added to the current points (``current``,
    the figures of ``p`` there); the ``add`` points with the largest positive increase are returned.

    Parameters
    ----------
    setup : LinearSetup
        The current set (``setup.times``).
    spec : TuneSpec
        The bounds.
    p : array_like, shape (n_params,)
        The incumbent's parameters.
    current : dict or None
        :func:`point_figures` of ``p`` at ``setup.times``.
    candidates : array_like
        The verification's operating points [s].
    add : int
        At most this many points.

    Returns
    -------
    (numpy.ndarray, dict or None)
        The points to add [s] (possibly empty) and the figures of ``p`` at every candidate point.
    """
    have = np.asarray(setup.times, float)
    new = np.array([t for t in np.asarray(candidates, float) if not np.any(np.isclose(t, have, rtol=0, atol=1e-9))])
    if new.size == 0 or add <= 0:
        return np.zeros(0), None
    fig = point_figures(setup, p, new)
    n = setup.ctrl.n
    v0 = violation(constraints_from_figures(current, spec, n)["g"])
    if fig is None:
        return np.zeros(0), None
    gain = []
    for i in range(new.size):
        one = {k: fig[k][i:i + 1] for k in fig}
        gain.append(violation(constraints_from_figures(merge_figures(current, one), spec, n)["g"]) - v0)
    gain = np.array(gain)
    order = [i for i in np.argsort(-gain) if gain[i] > 1e-12][:add]
    return new[sorted(order)], fig


def fnnsmc_gains(ctrl, p):
    """The :class:`symbolic.control.fnnsmc.FNNSMCGains` of a built FNN-SMC with the run-time ``p``.

    Parameters
    ----------
    ctrl : Controller
        An FNN-SMC (``kind == "fnnsmc"``).
    p : array_like, shape (n_params,)
        Its run-time parameters.

    Returns
    -------
    FNNSMCGains
        The gains of ``ctrl.params`` with the run-time groups replaced.
    """
    from symbolic.control.fnnsmc import FNNSMCGains
    P = ctrl.params
    groups = ctrl.param_groups()
    fields = {}
    for f in dataclasses.fields(FNNSMCGains):
        value = P[f.name]
        if f.name in groups:
            vals = [float(p[i]) for i, nm in enumerate(ctrl.param_names) if nm.split("[", 1)[0] == f.name]
            value = tuple(vals) if isinstance(value, tuple) else vals[0]
        fields[f.name] = value
    return FNNSMCGains(**fields)


def lyapunov_constraints(spec, ctrl, p) -> dict:
    """``lyapunov_kr`` (and ``lyapunov_Ks`` with ``spec.chain_ks``) of an FNN-SMC; {} for another kind.

    Parameters
    ----------
    spec : TuneSpec
        ``d_e``, ``xi_0``, ``chain_ks``.
    ctrl : Controller
        The controller.
    p : array_like, shape (n_params,)
        Its run-time parameters.

    Returns
    -------
    dict of str to float
        Constraint name -> g.
    """
    if ctrl.kind != "fnnsmc":
        return {}
    from symbolic.verify.counterexample import LyapunovBounds
    b = LyapunovBounds.from_gains(fnnsmc_gains(ctrl, p), d_e=spec.d_e, xi_0=spec.xi_0)
    need = b.gamma_max * b.eta
    out = {"lyapunov_kr": (1.0 - b.k_min / need) if need > 0 else (0.0 if b.k_min >= 0 else 1.0)}
    if spec.chain_ks:
        out["lyapunov_Ks"] = 1.0 - b.Ks_min / b.Ks_required if b.Ks_required > 0 else 0.0
    return out


def violation(g: dict) -> float:
    """The total violation ``sum max(g, 0)`` (inf when any is not finite).

    Parameters
    ----------
    g : dict of str to float
        Constraint values.

    Returns
    -------
    float
        0 when every constraint holds.
    """
    tot = 0.0
    for v in g.values():
        if not math.isfinite(v):
            return math.inf
        tot += max(v, 0.0)
    return tot
