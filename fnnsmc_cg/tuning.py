"""Default gains from the model: controllers for any arm without hand tuning.

The paper gives gains for its own arm only (the presets of :mod:`fnnsmc_cg.presets`).  For any
other :class:`~symbolic.model.robot.RobotModel` the controllers get gains by one stated rule:

1. **Inertia bounds (Property 1, eq. 2).**  The largest diagonal entry ``m_i = max_q M_ii(q)`` of
   each joint over :data:`INERTIA_SAMPLES` configurations (uniform within the robot's joint limits
   where it gives them, else ``q_i in [-pi, pi]``, and the zero configuration).  ``M_ii`` is the
   inertia joint i sees with the others held; its maximum is the worst case for a decoupled loop.
2. **Target bandwidth.**  ``w = CROSSOVER_FRACTION / Ts`` [rad/s] (w Ts = 0.05, about 125 samples
   per period of w, well inside the 0.1-0.2 where the zero-order hold's delay w Ts / 2 starts to
   cost margin; an explicit ``bandwidth=`` replaces the target and keeps the ``w Ts <=
   SAMPLE_FRACTION`` cap), lowered per joint by the torque limit (item 5).  For the laws whose
   feedback is not scaled by M(q) (PID, FNN-SMC / SMC with ``compensation="paper"``), w is lowered further so
   that the damping gain ``Kd_i = 2 m_max w`` keeps ``Kd_i Ts max_q (M^-1)_ii <= DAMPING_FRACTION``
   (``1/(M^-1)_ii`` is the inertia joint i sees with the others free: on the Panda, with joints 1
   and 3 aligned near q2 = 0, it is far below M_11, and the decoupled loops went unstable within 20
   samples); and if the coupled sampled damping loop ``v+ = (I - Ts M^-1 Kd) v`` still has a
   spectral radius above COUPLED_DAMPING_LIMIT at a sampled configuration, every w is scaled down.
   Computed torque and ``compensation="full"`` scale their feedback by M(q): no inertia-ratio cap
   (on the Panda, CT at w = 20 rad/s on every joint tracks joints 1 and 3 to 3.7 and 3.5 mrad
   against 63 and 41 mrad with the cap).
3. **Gains.**  Computed torque (the nominal model cancels M, C, G, F): ``Kp = w^2``, ``Kd = 2 w``
   (critically damped), ``Ki = 0``.  PID (no model in the law): ``Kp_i = m_i w^2``,
   ``Kd_i = 2 m_i w``, ``Ki_i = INTEGRAL_FRACTION m_i w^3`` (the third-order loop
   ``m s^3 + Kd s^2 + Kp s + Ki`` is stable for ``Ki < 2 m w^3``; the fraction keeps it well inside).
4. **FNN-SMC and SMC** (eqs. 13, 17, 20, 22), per joint: ``Lambda_i = w/2`` (the error decays
   at w/2 on the surface s = 0); ``Kp_i = 2 m_i w`` and ``P_i = m_i w^2`` (with the nominal terms
   cancelling the model, ``m s' + Kp s + P sigma = 0`` is critically damped at w); ``Ks_i =
   SWITCH_FRACTION m_i w PHI`` with the boundary layer ``sgn = "sat"`` of width PHI (a sign term
   on a light wrist would chatter); the FNN is ``per_joint`` (one 5-rule FNN on each s_i, centres
   over ``+-w TORQUE_CHECK_ERROR``, neighbours crossing at 0.5); ``Theta_w,i = THETA_FRACTION m_free,i w``
   with ``m_free,i = 1/max_q (M^-1)_ii`` the inertia the joint sees with the others free (with
   m_max instead, the Panda's joints 1 and 3 chattered at 1.6 N m/sample; on the paper arm,
   fractions 1 / 10 / 100 of m_max w gave nominal RMS [0.0123, 0.0266] / [0.0095, 0.0210] /
   [0.0061, 0.0118] rad, the last with 490 N m peaks under the payload; the paper's 10 leaves the
   FNN nearly idle on its own arm); ``Theta_delta = Theta_rho = 1``; ``alpha_w =
   ALPHA_FRACTION max_i(m_i w^2 TORQUE_CHECK_ERROR)`` (the projection stays inactive); one
   ``gamma`` with ``gamma eta = min_i Ks_i`` (eq. 20: the robust term ``gamma eta s/||s||`` no
   larger than the lightest joint's switching gain, and the Lyapunov chain's
   ``k_r >= max(gamma) eta`` holds); ``eps = PHI``.
5. **Torque limits.**  When the robot gives ``tau_max``, the PID's ``Kp_i e0`` with the initial
   error ``e0 = TORQUE_CHECK_ERROR`` must stay below ``tau_max_i``: ``w`` is lowered for that joint
   until it does (:attr:`GainRule.limited_by` says which cap set each joint's w).
6. **Safety layer** (:func:`safety_limits`).  Every controller saturates at the robot's
   ``tau_max`` (none when the description gives none), pauses integration and adaptation where
   ``|e_i| > E_MAX``, bounds its integrator by ``tau_max / (integral gain)``; no rate limit.
7. **Friction feed-forward** (:func:`friction_feedforward`).  The model-based controllers' nominal
   model feeds ``Fv qdot`` forward on the velocity of the previous sample; where ``Ts Fv_i
   max_q (M^-1)_ii > FRICTION_FRACTION`` (a light wrist with a large damping: the z1 URDF's joints
   1, 3-6) that joint's viscous feed-forward is dropped (:attr:`GainRule.friction_ff` says so; the
   Coulomb part stays).
8. **Closed-loop check before returning.**  Every rule controller runs the check registered by
   :mod:`fnnsmc_cg.loop_checks` (:func:`~fnnsmc_cg.loop_checks.rule_check`: the quick checks on the
   arm's ``sine`` scenario; sampled stability and the feed-forward peak enforced, robustness and
   the plant integrator reported by the gate only); when it fails, every w is lowered by BACKOFF,
   at most BACKOFF_STEPS times, then a ConfigError names the failing check.

Limits: the rule decouples the joints (it ignores the off-diagonal inertia and Coriolis terms)
and does not compensate gravity in the PID (the integral removes the static error slowly); it is
a starting point that tracks reasonably, not an optimum.  Measured figures are in ``docs/measurements.md``
("The default-gain rule on the paper arm").
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from symbolic.control.baselines import CTGains, ct_controller, smc_controller
from symbolic.control.controller import Controller, PIDGains, SafetyLimits, pid_controller
from symbolic.control.fnn import FNNConfig, evenly_spaced_centres, widths_for_overlap
from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_controller
from symbolic.control import linear
from symbolic.errors import ConfigError, check_instance, check_int, check_model, check_scalar
from scipy.linalg import expm

from fnnsmc_cg.scenarios import Scenario, sine

__all__ = ["INERTIA_SAMPLES", "BANDWIDTH", "CROSSOVER_FRACTION", "FRICTION_FRACTION", "BACKOFF", "BACKOFF_STEPS",
           "register_loop_check", "friction_feedforward", "SAMPLE_FRACTION", "DAMPING_FRACTION", "COUPLED_DAMPING_LIMIT", "INTEGRAL_FRACTION",
           "TORQUE_CHECK_ERROR",
           "SWITCH_FRACTION", "PHI", "THETA_FRACTION", "ALPHA_FRACTION", "FNN_RULES", "E_MAX", "safety_limits",
           "GainRule", "inertia_bounds", "gain_rule", "model_pid", "model_ct", "model_fnnsmc_network",
           "model_fnnsmc_gains", "model_fnnsmc", "model_smc"]

#: Configurations sampled for the inertia bounds.
INERTIA_SAMPLES = 256
#: Former fixed target bandwidth [rad/s]; kept as the name of an explicit ``bandwidth=`` choice only
#: (the rule's target is CROSSOVER_FRACTION / Ts, capped by tau_max).
BANDWIDTH = 20.0
#: The rule's target crossover: w Ts = CROSSOVER_FRACTION (about 125 samples per period of w; the
#: sampled loop's limit is near w Ts ~ 1, a zero-order hold's delay costs w Ts / 2 rad of phase).
CROSSOVER_FRACTION = 0.05
#: Largest w Ts (also with an explicit bandwidth).
SAMPLE_FRACTION = 0.05
#: The friction feed-forward of a model-based controller acts one sample late; where
#: Ts Fv_i max_q (M^-1)_ii exceeds this, the joint's viscous feed-forward is dropped from the
#: controller's nominal model (on the z1 it made the sampled loop unstable).
FRICTION_FRACTION = 0.05
#: Each failed closed-loop check lowers every w by this factor ...
BACKOFF = 0.7
#: ... at most this many times before the rule gives up with a ConfigError.
BACKOFF_STEPS = 8
#: Fraction of tau_max the rule's torque may reach on its design reference (the reference's inverse
#: dynamics take their share; the feedback of the initial error gets the rest).
TORQUE_MARGIN = 0.9
#: Reference samples over the design reference's duration for its inverse dynamics.
REFERENCE_SAMPLES = 400
#: Smallest w [rad/s] the torque budget leaves (when the reference alone takes the whole budget).
MIN_BANDWIDTH = 1.0
#: Passes of the selective coupled-damping scaling before every w is scaled.
COUPLED_DAMPING_STEPS = 30
#: Operating points of the rule's closed-loop check along the design reference.
CHECK_POINTS = 8
#: A spectral radius within this of 1 is a mode on the unit circle (an integrator at zero error), not unstable.
NEUTRAL_TOL = 1e-9
#: Ki = INTEGRAL_FRACTION m w^3 (stable for a fraction < 2).
INTEGRAL_FRACTION = 0.2
#: Largest Kd_i Ts (M^-1)_ii: a sampled velocity loop v+ = (1 - Kd Ts/m) v is well damped for
#: Kd Ts/m < 1 and unstable above 2.
DAMPING_FRACTION = 0.5
#: Largest spectral radius of Ts Kd^1/2 M^-1 Kd^1/2 over the sampled configurations (the joints
#: coupled); above it every w is scaled down.
COUPLED_DAMPING_LIMIT = 1.0
#: Initial error [rad or m] the torque-limit check assumes (and the FNN's input span, over w).
TORQUE_CHECK_ERROR = 0.1
#: FNN-SMC: Ks_i = SWITCH_FRACTION m_i w PHI [N m].
SWITCH_FRACTION = 0.1
#: FNN-SMC: boundary layer of sat(s/PHI) and ||s||_eps [rad/s].
PHI = 0.05
#: FNN-SMC: Theta_w,i = THETA_FRACTION m_free,i w.
THETA_FRACTION = 10.0
#: FNN-SMC: alpha_w = ALPHA_FRACTION max_i(m_i w^2 TORQUE_CHECK_ERROR) [N m].
ALPHA_FRACTION = 10.0
#: FNN-SMC: memberships per joint of the per_joint FNN.
FNN_RULES = 5
#: Safety layer: the tracking-error plausibility bound [rad or m], 10 x TORQUE_CHECK_ERROR.
E_MAX = 1.0


def safety_limits(model) -> SafetyLimits:
    """The safety-layer defaults of the rule (item 6 of the module docstring): ``tau_max`` from the
    robot description (inf when it gives none), ``e_max = E_MAX``, the rate limit off, the integrator
    bound ``tau_max / (integral gain)``.

    Parameters
    ----------
    model : RobotModel

    Returns
    -------
    SafetyLimits
    """
    return SafetyLimits(tau_max=check_model("model", model).tau_max, e_max=E_MAX)


def _sample_configurations(model, samples: int, seed: int = 0) -> np.ndarray:
    n = model.n
    lo, hi = model.joint_box()
    rng = np.random.default_rng(seed)
    pts = lo[:, None] + (hi - lo)[:, None] * rng.random((n, samples))
    return np.hstack([np.clip(np.zeros((n, 1)), lo[:, None], hi[:, None]), pts])


def inertia_bounds(model, samples: int = INERTIA_SAMPLES) -> tuple:
    """``(min_q M_ii(q), max_q M_ii(q))`` per joint over sampled configurations (Property 1, eq. 2).

    Parameters
    ----------
    model : RobotModel
        The arm.
    samples : int
        Random configurations (uniform within the joint limits, else [-pi, pi]), plus q = 0.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Each shape (n,) [kg m^2 or kg].

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel.
    """
    M = _mass_samples(check_model("model", model), samples)
    diag = np.stack([M[i, i, :] for i in range(model.n)])
    return diag.min(axis=1), diag.max(axis=1)


_MASS_MEMO: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _mass_samples(model, samples: int = INERTIA_SAMPLES) -> np.ndarray:
    """M(q) at the sampled configurations, shape (n, n, samples + 1) (memoised per model)."""
    memo = _MASS_MEMO.setdefault(model, {})
    if samples not in memo:
        memo[samples] = _mass_at(model, samples)
    return memo[samples]


def _mass_at(model, samples: int) -> np.ndarray:
    pts = _sample_configurations(model, samples)
    return np.asarray(model.M.map(pts.shape[1])(ca.DM(pts))).reshape(model.n, model.n, pts.shape[1], order="F")


@dataclass(frozen=True)
class GainRule:
    """What :func:`gain_rule` chose for an arm.

    Attributes
    ----------
    m_max : tuple of float
        Largest diagonal inertia per joint [kg m^2 or kg].
    w : tuple of float
        Bandwidth per joint [rad/s] after the caps.
    limited_by : tuple of str
        Per joint, what set w: ``"crossover"`` (the target w Ts = CROSSOVER_FRACTION),
        ``"bandwidth"`` (an explicit target), ``"sample time"`` (w Ts <= SAMPLE_FRACTION),
        ``"damping"`` (Kd_i Ts max (M^-1)_ii <= DAMPING_FRACTION; not for model-based laws),
        ``"torque"`` (tau_max), ``"coupled damping"`` (all w scaled for the coupled sampled
        damping loop; not for model-based laws), or any of these followed by
        ``"+ closed-loop check x k"`` when the closed-loop checks lowered w k times by BACKOFF.
    Ts : float
        Sample time [s].
    m_min : tuple of float
        Smallest diagonal inertia per joint.
    m_free : tuple of float
        ``1 / max_q (M^-1)_ii``: the smallest inertia joint i sees with the other joints free.
    friction_ff : tuple of str
        Per joint, the viscous friction feed-forward of a model-based controller: ``"kept"``,
        ``"dropped"`` (Ts Fv_i max (M^-1)_ii > FRICTION_FRACTION) or ``"none"`` (no viscous friction).
    """

    m_max: tuple
    w: tuple
    limited_by: tuple
    Ts: float
    m_min: tuple = ()
    m_free: tuple = ()
    friction_ff: tuple = ()

    @property
    def limited(self) -> tuple:
        """Per joint, whether the torque limit lowered w."""
        return tuple(r.startswith("torque") for r in self.limited_by)

    def to_dict(self) -> dict:
        """The rule's figures (JSON-safe)."""
        return {"m_min": list(self.m_min), "m_max": list(self.m_max), "m_free": list(self.m_free), "w": list(self.w),
                "limited_by": list(self.limited_by), "Ts": self.Ts, "friction_ff": list(self.friction_ff)}


def friction_feedforward(model, Ts: float) -> tuple:
    """Per joint, whether the viscous friction feed-forward of a model-based controller is kept.

    The controller's ``Fv qdot`` acts on the velocity measured one sample earlier: with
    ``a = Ts Fv_i max_q (M^-1)_ii`` not small against 1 (a light wrist with a large damping), that
    delayed feed-forward destabilises the sampled loop.  Joints with ``a > FRICTION_FRACTION`` drop it.

    Parameters
    ----------
    model : RobotModel
    Ts : float
        Sample time [s], > 0.

    Returns
    -------
    tuple of str
        ``"kept"``, ``"dropped"`` or ``"none"`` per joint.
    """
    check_model("model", model)
    Ts = check_scalar("Ts", Ts, ConfigError, "positive")
    Minv = np.linalg.inv(np.moveaxis(_mass_samples(model), 2, 0))
    minv = np.max(np.diagonal(Minv, axis1=1, axis2=2), axis=0)
    fv = np.asarray(model.friction.viscous, float)
    if model.friction.model == "none":
        fv = np.zeros(model.n)
    return tuple("none" if f == 0 else ("dropped" if Ts * f * mi > FRICTION_FRACTION else "kept")
                 for f, mi in zip(fv, minv))


def design_reference(model) -> Scenario:
    """The reference the rule designs for and checks on: the ``sine`` scenario of the arm
    (:func:`fnnsmc_cg.scenarios.sine`: a sine about the middle of each joint's range, starting at rest
    off the reference).

    Parameters
    ----------
    model : RobotModel
        The arm.

    Returns
    -------
    Scenario
        Named ``"sine"``, for ``model``.
    """
    return sine(robot_spec=check_model("model", model))


@dataclass(frozen=True)
class TorqueBudget:
    """The torque the rule predicts on its design reference (item 5 of the module docstring).

    Attributes
    ----------
    tau_max : tuple of float
        The actuator limits [N m or N].
    reference : tuple of float
        Peak ``|M q''_d + C q'_d + G + F|`` of the model along the design reference [N m or N].
    predicted : tuple of float
        Peak of the predicted torque (the reference's plus the designed error response's) at ``w``.
    w : tuple of float
        The bandwidth per joint [rad/s] after the torque limit.
    limited : tuple of bool
        Per joint, whether the torque limit lowered w.
    """

    tau_max: tuple
    reference: tuple
    predicted: tuple
    w: tuple
    limited: tuple

    def to_dict(self) -> dict:
        """The budget's figures.

        Returns
        -------
        dict
            Field name -> list (JSON-safe).
        """
        return {k: list(getattr(self, k)) for k in ("tau_max", "reference", "predicted", "w", "limited")}


def _error_accel(w: np.ndarray, e0: np.ndarray, v0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``e''(t)`` of ``e'' + 2 w e' + w^2 e = 0`` from ``(e0, v0)``, shape (K, n)."""
    c = v0 + w * e0
    return (w ** 2 * e0 - 2 * w * c + w ** 2 * c * t[:, None]) * np.exp(-w * t[:, None])


def torque_budget(model, w, *, model_based: bool = False) -> TorqueBudget | None:
    """Lower ``w`` per joint until the torque predicted on the design reference fits the limit.

    Prediction along the design reference (:func:`design_reference`; the arm starts at rest off
    it): the model's inverse dynamics ``tau_ref = M q''_d + C q'_d + G + F`` minus the torque of the
    designed error response, each joint's error critically damped at its ``w`` from the initial error
    ``(e0, e0')``: ``tau = tau_ref - W e''``, with ``W = M(q_d(t))`` for the model-based laws (CT,
    ``compensation="full"``: their command passes through M) and ``W = diag(max_q M_ii)`` for the others
    (their Kp is ``m w^2``).  While a joint's peak ``|tau_i|`` exceeds ``TORQUE_MARGIN tau_max_i``,
    the joints that carry at least 5 % of that joint's feedback torque lower their w by 5 % (not below
    :data:`MIN_BANDWIDTH`).  A joint whose reference torque alone exceeds the margin is left as it is
    (lowering w cannot help it; :attr:`TorqueBudget.reference` shows it).

    Parameters
    ----------
    model : RobotModel
        The arm.
    w : array_like, shape (n,)
        The bandwidths before the torque limit [rad/s].
    model_based : bool
        The law's command passes through M(q).

    Returns
    -------
    TorqueBudget or None
        None when the robot gives no ``tau_max``.
    """
    check_model("model", model)
    if model.tau_max is None:
        return None
    n = model.n
    w0 = np.asarray(w, float).reshape(n)
    sc = design_reference(model)
    t = np.unique(np.concatenate([np.linspace(0.0, 0.5, 251), np.linspace(0.5, sc.duration, REFERENCE_SAMPLES)]))
    q, qd, qdd = (np.asarray(a, float).reshape(t.size, n) for a in sc.reference_numpy(t))
    tau_ref = np.asarray(model.inverse.map(t.size)(q.T, qd.T, qdd.T, np.zeros((n, t.size)))).T
    if model_based:
        W = np.asarray(model.M.map(t.size)(q.T)).reshape(n, n, t.size, order="F").transpose(2, 0, 1)
    else:
        Ms = _mass_samples(model)
        W = np.broadcast_to(np.diag(np.max(np.stack([Ms[i, i, :] for i in range(n)]), axis=1)), (t.size, n, n))
    lim = TORQUE_MARGIN * np.asarray(model.tau_max, float)
    ref_peak = np.abs(tau_ref).max(axis=0)
    fixable = ref_peak < lim
    e0 = q[0] - np.asarray(sc.q0, float)
    v0 = qd[0] - np.asarray(sc.qdot0, float)
    wk = np.maximum(w0.copy(), MIN_BANDWIDTH)
    for _ in range(400):
        fb = W * _error_accel(wk, e0, v0, t)[:, None, :]          # (K, i, j): joint j's share of torque i
        peak = np.abs(tau_ref - fb.sum(axis=2)).max(axis=0)
        over = (peak > lim) & fixable
        if not over.any():
            break
        share = np.abs(fb).max(axis=0)                              # (i, j)
        big = (share >= 0.05 * share.max(axis=1, keepdims=True)) & over[:, None]
        lower = big.any(axis=0) & (wk > MIN_BANDWIDTH)
        if not lower.any():
            break
        wk = np.where(lower, np.maximum(0.95 * wk, MIN_BANDWIDTH), wk)
    fb = W * _error_accel(wk, e0, v0, t)[:, None, :]
    peak = np.abs(tau_ref - fb.sum(axis=2)).max(axis=0)
    f = lambda a: tuple(map(float, a))
    return TorqueBudget(f(lim / TORQUE_MARGIN), f(ref_peak), f(peak), f(wk), tuple(bool(x) for x in wk < w0))


def _nominal(model, Ts: float):
    """The controller's nominal model: the arm with the viscous feed-forward dropped where
    :func:`friction_feedforward` says so."""
    ff = friction_feedforward(model, Ts)
    if "dropped" not in ff:
        return model
    fv = tuple(0.0 if f == "dropped" else v for f, v in zip(ff, model.friction.viscous))
    return model.with_friction(replace(model.friction, viscous=fv))


def gain_rule(model, Ts: float, bandwidth: float | None = None, *, model_based: bool = False,
              scale: float = 1.0) -> GainRule:
    """The inertia bounds and the per-joint bandwidth of the rule of this module.

    Parameters
    ----------
    model : RobotModel
        The arm.
    Ts : float
        Sample time [s], > 0.
    bandwidth : float, optional
        Target bandwidth [rad/s] before the caps (default CROSSOVER_FRACTION / Ts).
    model_based : bool
        The law scales its feedback by M(q) (computed torque, FNN-SMC / SMC with ``compensation="full"``):
        the inertia-ratio caps ("damping", "coupled damping") do not apply.
    scale : float
        Factor on every w after the caps, in (0, 1] (the closed-loop back-off).

    Returns
    -------
    GainRule

    Raises
    ------
    ModelError
        Not a RobotModel.
    ConfigError
        ``Ts`` or ``bandwidth`` not > 0, ``scale`` not in (0, 1].
    """
    check_model("model", model)
    Ts = check_scalar("Ts", Ts, ConfigError, "positive")
    target = CROSSOVER_FRACTION / Ts if bandwidth is None else check_scalar("bandwidth", bandwidth, ConfigError,
                                                                           "positive")
    scale = check_scalar("scale", scale, ConfigError, "positive")
    if scale > 1.0:
        raise ConfigError(f"scale: expected a factor in (0, 1], got {scale!r}")
    Ms = _mass_samples(model)
    diag = np.stack([Ms[i, i, :] for i in range(model.n)])
    m_min, m_max = diag.min(axis=1), diag.max(axis=1)
    Minv = np.linalg.inv(np.moveaxis(Ms, 2, 0))                       # (samples, n, n)
    m_free = 1.0 / np.max(np.diagonal(Minv, axis1=1, axis2=2), axis=0)
    caps = {"crossover" if bandwidth is None else "bandwidth": np.full(model.n, target),
            "sample time": np.full(model.n, SAMPLE_FRACTION / Ts)}
    if not model_based:
        # the damping gain Kd_i = 2 m_max w acts through (M^-1)_ii: keep Kd_i Ts max_q (M^-1)_ii <= DAMPING_FRACTION
        caps["damping"] = DAMPING_FRACTION * m_free / (2.0 * m_max * Ts)
    names = list(caps)
    stack = np.vstack([caps[k] for k in names])
    w = stack.min(axis=0)
    by = list(names[i] for i in stack.argmin(axis=0))
    budget = torque_budget(model, w, model_based=model_based)
    if budget is not None:
        by = ["torque" if lo else b for lo, b in zip(budget.limited, by)]
        w = np.asarray(budget.w)
    if not model_based:
        # the coupled sampled damping loop v+ = (I - Ts M^-1 Kd) v: spectral radius of Ts Kd^1/2 M^-1 Kd^1/2
        # lowered only on the joints that take part in the worst mode (at least 1/n of its energy),
        # so a wrist that does not couple keeps its w
        for _ in range(COUPLED_DAMPING_STEPS):
            sq = np.sqrt(2.0 * m_max * w)
            rho, vec = max(((lam[-1], v[:, -1]) for lam, v in (np.linalg.eigh(sq[:, None] * Mi * sq[None, :])
                                                                 for Mi in Minv)), key=lambda lv: lv[0])
            rho *= Ts
            if rho <= COUPLED_DAMPING_LIMIT * (1.0 + 1e-9):
                break
            part = vec ** 2 >= 1.0 / model.n
            w = np.where(part, w * (COUPLED_DAMPING_LIMIT / rho), w)
            by = ["coupled damping" if p else b for p, b in zip(part, by)]
        else:
            sq = np.sqrt(2.0 * m_max * w)
            rho = Ts * max(np.linalg.eigvalsh(sq[:, None] * Mi * sq[None, :]).max() for Mi in Minv)
            if rho > COUPLED_DAMPING_LIMIT:
                w = w * (COUPLED_DAMPING_LIMIT / rho)
                by = ["coupled damping"] * model.n
    if scale < 1.0:
        k = round(math.log(scale) / math.log(BACKOFF))
        w = w * scale
        by = [f"{b} + closed-loop check x {k}" for b in by]
    return GainRule(tuple(map(float, m_max)), tuple(map(float, w)), tuple(by), Ts, tuple(map(float, m_min)),
                    tuple(map(float, m_free)), friction_feedforward(model, Ts))


def _spectral_radius(A: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def loop_radius(controller: Controller, model, *, nominal=None, scenario=None, points: int = CHECK_POINTS,
                params=None) -> np.ndarray:
    """Spectral radius of the sampled linearised closed loop at ``points`` times along a reference.

    The rule's own closed-loop check, built only from the linearisations of
    :mod:`symbolic.control.linear` (so this module needs nothing above it): at each time the plant
    (``model`` with its Coulomb friction smoothed to ``tanh``) is linearised about the reference
    with the torque of its inverse dynamics and held over ``Ts`` exactly (zero-order hold); the
    controller's step as implemented is linearised about the same point with its dynamic states at
    the equilibrium for that torque (adaptive states frozen at their initial values, the FNN's
    output at ``W0``); the controller's Coulomb feed-forward is given the plant's smoothed slope
    (as :mod:`fnnsmc_cg.linearize` does).  The loop ``[x; z]+ = [[Ad + Bd Dy, Bd Dz], [Fy, Fz]] [x; z]``.

    Parameters
    ----------
    controller : Controller
        The controller (its ``Ts`` is the sample time).
    model : RobotModel
        The plant.
    nominal : RobotModel, optional
        The controller's nominal model, for its friction feed-forward (None: no feed-forward correction).
    scenario : Scenario, optional
        Whose reference gives the points (default :func:`design_reference`); one period of its
        slowest sinusoid.
    points : int
        Operating points, >= 1.
    params : array_like, optional
        Run-time parameters (default ``controller.p0``).

    Returns
    -------
    numpy.ndarray, shape (points,)
        The spectral radius at each point (< 1: stable; within :data:`NEUTRAL_TOL` of 1: modes on the
        unit circle, e.g. an integrator at zero error).

    Raises
    ------
    ConfigError
        Not a Controller, ``points`` < 1, or no operating point to linearise about (no controller state
        reaches the reference's torque).
    numpy.linalg.LinAlgError
        Singular equilibrium equations of the controller state.
    """
    check_instance("controller", controller, Controller)
    check_model("model", model)
    points = check_int("points", points, 1, ConfigError)
    sc = design_reference(model) if scenario is None else scenario
    omegas = [term.omega for r in sc.reference for term in r.terms if term.omega > 0]
    period = 2 * math.pi / min(omegas) if omegas else 1.0
    t = np.arange(points) * (period / points)
    plant = model.with_friction(replace(model.friction, model="tanh")) if model.friction.model == "sign" else model
    q, qd, qdd = (np.atleast_2d(a).reshape(points, model.n) for a in sc.reference_numpy(t))
    pls = linear.linearize_plant_along(plant, t, q, qd, qdd)
    cls = linear.linearize_controller_along(controller, t, q, qd, q, qd, qdd, None,
                                            tau_star=np.array([pl.tau for pl in pls]), params=params)
    fc = np.zeros(model.n) if nominal is None or nominal.friction.model == "none" else np.asarray(
        nominal.friction.coulomb, float)
    Ts = controller.Ts if params is None else float(np.asarray(params, float)[list(controller.param_names).index("Ts")])
    n = model.n
    out = []
    for pl, cl in zip(pls, cls):
        M = np.zeros((3 * n, 3 * n))
        M[:2 * n, :2 * n], M[:2 * n, 2 * n:] = pl.A, pl.B
        E = expm(M * Ts)
        Ad, Bd = E[:2 * n, :2 * n], E[:2 * n, 2 * n:]
        Dy = np.array(cl.Dy, float)
        if np.any(fc) and pl.friction == "tanh":
            # the controller's F_R: CasADi differentiates sign() to 0; the plant's tanh has a slope
            want = fc / (pl.friction_width * np.cosh(pl.qdot / pl.friction_width) ** 2)
            have = fc / (nominal.friction.width * np.cosh(pl.qdot / nominal.friction.width) ** 2) \
                if nominal.friction.model == "tanh" else 0.0
            Dy[:, n:] += np.diag(want - have)
        nz = cl.Fz.shape[0]
        A = np.empty((2 * n + nz, 2 * n + nz))
        A[:2 * n, :2 * n] = Ad + Bd @ Dy
        A[:2 * n, 2 * n:] = Bd @ cl.Dz
        A[2 * n:, :2 * n] = cl.Fy
        A[2 * n:, 2 * n:] = cl.Fz
        out.append(_spectral_radius(A))
    return np.array(out)


def rule_check(controller: Controller, model, *, nominal=None, points: int = CHECK_POINTS):
    """The check every controller of the rule passes before it is returned: :func:`loop_radius` < 1
    (within :data:`NEUTRAL_TOL`) at every point of the design reference.

    Parameters
    ----------
    controller : Controller
        The candidate.
    model : RobotModel
        The plant.
    nominal : RobotModel, optional
        The controller's nominal model (its friction feed-forward), as :func:`loop_radius`.
    points : int
        Operating points, >= 1.

    Returns
    -------
    None or str
        None when the loop is stable at every point (or has no operating point to linearise about, e.g.
        an integrator state without effect on the torque: lowering w cannot change that); else one line
        naming the worst point.
    """
    try:
        rho = loop_radius(controller, model, nominal=nominal, points=points)
    except (ConfigError, np.linalg.LinAlgError):
        return None
    k = int(np.argmax(rho))
    if rho[k] < 1.0 + NEUTRAL_TOL:
        return None
    return (f"sampled linearised loop unstable at {int(np.sum(rho >= 1.0 + NEUTRAL_TOL))} of {rho.size} points of "
            f"the design reference (spectral radius {rho[k]:.6g} at point {k})")


def _checked(build, model, Ts: float, kind: str, nominal, verify: bool):
    """``build(scale)`` for scale = 1, BACKOFF, BACKOFF^2, ... until :func:`rule_check` passes;
    ConfigError naming the failure when none of BACKOFF_STEPS + 1 does."""
    if not verify:
        return build(1.0)
    failed = None
    for k in range(BACKOFF_STEPS + 1):
        ctrl = build(BACKOFF ** k)
        failed = rule_check(ctrl, model, nominal=nominal)
        if failed is None:
            return ctrl
    raise ConfigError(f"controller: the default-gain rule found no {kind} gains for {model.name!r} at Ts = {Ts:g} s "
                      f"with a stable sampled loop (w lowered {BACKOFF_STEPS} times by {BACKOFF:g}): {failed}")


def model_pid(model, Ts: float, *, bandwidth: float | None = None, name: str | None = None,
              limits: SafetyLimits | None = None, verify: bool = True) -> Controller:
    """PID with gains from the model (rule 3 of the module docstring): ``Kp = m w^2``, ``Kd = 2 m w``,
    ``Ki = INTEGRAL_FRACTION m w^3`` per joint.

    Parameters
    ----------
    model : RobotModel
        The arm.
    Ts : float
        Sample time [s].
    bandwidth : float, optional
        Target bandwidth [rad/s] (default :data:`BANDWIDTH`).
    name : str, optional
        C-identifier prefix (default ``<model>_pid``).
    limits : SafetyLimits, optional
        Safety-layer defaults (default :func:`safety_limits`).
    verify : bool
        Run the closed-loop check (:func:`register_loop_check`) and lower w by BACKOFF until it
        passes (default); False returns the unchecked first candidate (for analysis).

    Returns
    -------
    Controller
    """
    def build(scale):
        r = gain_rule(model, Ts, bandwidth, scale=scale)
        m, w = np.asarray(r.m_max), np.asarray(r.w)
        gains = PIDGains(Kp=tuple(m * w ** 2), Ki=tuple(INTEGRAL_FRACTION * m * w ** 3), Kd=tuple(2 * m * w), Ts=Ts)
        return pid_controller(gains, name=name or f"{model.name}_pid", limits=limits or safety_limits(model))
    return _checked(build, model, Ts, "pid", None, verify)


def model_ct(model, Ts: float, *, bandwidth: float | None = None, name: str | None = None,
             limits: SafetyLimits | None = None, verify: bool = True) -> Controller:
    """Computed torque with the model as its nominal model and ``Kp = w^2``, ``Kd = 2 w`` per joint.

    Parameters
    ----------
    model : RobotModel
        The arm (the controller's nominal model; the plant may differ, e.g. a tool payload).
    Ts : float
        Sample time [s].
    bandwidth : float, optional
        Target bandwidth [rad/s] (default :data:`BANDWIDTH`).
    name : str, optional
        C-identifier prefix (default ``<model>_ct``).
    limits : SafetyLimits, optional
        Safety-layer defaults (default :func:`safety_limits`).
    verify : bool
        Run the closed-loop check (:func:`register_loop_check`) and lower w by BACKOFF until it
        passes (default); False returns the unchecked first candidate (for analysis).

    Returns
    -------
    Controller
    """
    nominal = _nominal(model, Ts)

    def build(scale):
        w = np.asarray(gain_rule(model, Ts, bandwidth, model_based=True, scale=scale).w)
        gains = CTGains(Kp=tuple(w ** 2), Kd=tuple(2 * w), Ts=Ts)
        return ct_controller(gains, model=nominal, name=name or f"{model.name}_ct", limits=limits or safety_limits(model))
    return _checked(build, model, Ts, "ct", nominal, verify)


def model_fnnsmc_network(model, Ts: float, *, bandwidth: float | None = None, m: int = FNN_RULES,
                         model_based: bool = False, scale: float = 1.0) -> FNNSMCNetwork:
    """The per-joint FNN of the rule (item 4 of the module docstring): ``m`` Gaussian memberships on each
    ``s_i``, centres over ``+-w_i TORQUE_CHECK_ERROR``, neighbours crossing at 0.5, ``W0 = 0``.

    Parameters
    ----------
    model : RobotModel
    Ts : float
        Sample time [s].
    bandwidth : float, optional
        Target bandwidth [rad/s].
    m : int
        Memberships (rules) per joint, >= 2.
    model_based, scale
        As :func:`gain_rule`.

    Returns
    -------
    FNNSMCNetwork
    """
    r = gain_rule(model, Ts, bandwidth, model_based=model_based, scale=scale)
    half = np.asarray(r.w) * TORQUE_CHECK_ERROR
    centres = evenly_spaced_centres(-half, half, m)
    cfg = FNNConfig(n_in=model.n, n_out=model.n, m=m, structure="per_joint")
    return FNNSMCNetwork(fnn=cfg, delta0=centres, rho0=widths_for_overlap(centres, 0.5), inputs=("s",))


def model_fnnsmc_gains(model, network: FNNSMCNetwork, Ts: float, *, bandwidth: float | None = None,
                       model_based: bool = False, scale: float = 1.0, **overrides) -> FNNSMCGains:
    """The FNN-SMC gains of the rule (item 4 of the module docstring); ``overrides`` replace any field.

    Parameters
    ----------
    model : RobotModel
    network : FNNSMCNetwork
        The FNN (its initial centres and widths give alpha_delta, alpha_rho and the centre box).
    Ts : float
        Sample time [s].
    bandwidth : float, optional
        Target bandwidth [rad/s].
    model_based, scale
        As :func:`gain_rule`.
    **overrides
        :class:`symbolic.control.fnnsmc.FNNSMCGains` fields.

    Returns
    -------
    FNNSMCGains
    """
    r = gain_rule(model, Ts, bandwidth, model_based=model_based, scale=scale)
    mi, w = np.asarray(r.m_max), np.asarray(r.w)
    d0, r0 = np.asarray(network.delta0), np.asarray(network.rho0)
    ks = SWITCH_FRACTION * mi * w * PHI
    alpha_w = ALPHA_FRACTION * float(np.max(mi * w ** 2 * TORQUE_CHECK_ERROR))
    alpha_delta, alpha_rho = float(np.linalg.norm(d0)), float(np.linalg.norm(r0))
    eta = (alpha_w ** 2 + alpha_delta ** 2 + alpha_rho ** 2) / 4.0           # eq. (20)
    base = dict(Lambda=tuple(w / 2), Kp=tuple(2 * mi * w), Ks=tuple(ks), P=tuple(mi * w ** 2),
                Theta_w=tuple(THETA_FRACTION * np.asarray(r.m_free) * w), Theta_delta=1.0, Theta_rho=1.0,
                gamma=float(np.min(ks)) / eta, alpha_w=alpha_w, alpha_delta=alpha_delta, alpha_rho=alpha_rho,
                rho_min=0.1 * float(r0.min()), delta_min=tuple(d0.min(axis=1)), delta_max=tuple(d0.max(axis=1)),
                eps=PHI, phi=PHI, Ts=Ts, robust_term="corrected", sgn="sat")
    unknown = set(overrides) - set(base) - {"robust_gain"}
    if unknown:
        raise ConfigError(f"overrides: expected FNNSMCGains fields ({', '.join(base)}, robust_gain), got {sorted(unknown)}")
    return FNNSMCGains(**(base | overrides))


def model_fnnsmc(model, Ts: float, *, bandwidth: float | None = None, compensation: str = "paper",
                 name: str | None = None, limits: SafetyLimits | None = None, verify: bool = True,
                 **overrides) -> Controller:
    """FNN-SMC (Section III) with the per-joint FNN and the gains of the rule, for any arm.

    Parameters
    ----------
    model : RobotModel
        The arm; also the controller's nominal model of (17).
    Ts : float
        Sample time [s].
    bandwidth : float, optional
        Target bandwidth [rad/s].
    compensation : {"paper", "full"}
        See :func:`symbolic.control.fnnsmc.fnnsmc_controller`.
    name : str, optional
        C-identifier prefix (default ``<model>_fnnsmc``).
    limits : SafetyLimits, optional
        Safety-layer defaults (default :func:`safety_limits`).
    **overrides
        FNNSMCGains fields.

    Returns
    -------
    Controller
    """
    mb = compensation == "full"
    nominal = _nominal(model, Ts)

    def build(scale):
        net = model_fnnsmc_network(model, Ts, bandwidth=bandwidth, model_based=mb, scale=scale)
        gains = model_fnnsmc_gains(model, net, Ts, bandwidth=bandwidth, model_based=mb, scale=scale, **overrides)
        return fnnsmc_controller(gains, net, model=nominal, name=name or f"{model.name}_fnnsmc", compensation=compensation,
                                     limits=limits or safety_limits(model))
    return _checked(build, model, Ts, "fnnsmc", nominal, verify)


def model_smc(model, Ts: float, *, bandwidth: float | None = None, compensation: str = "paper",
              name: str | None = None, limits: SafetyLimits | None = None, verify: bool = True,
              **overrides) -> Controller:
    """The FNN-SMC law with the FNN off (:func:`symbolic.control.baselines.smc_controller`), gains of the rule.

    Parameters
    ----------
    model, Ts, bandwidth, compensation, name, limits, verify, **overrides
        As :func:`model_fnnsmc`.

    Returns
    -------
    Controller
    """
    mb = compensation == "full"
    nominal = _nominal(model, Ts)

    def build(scale):
        net = model_fnnsmc_network(model, Ts, bandwidth=bandwidth, model_based=mb, scale=scale)
        gains = model_fnnsmc_gains(model, net, Ts, bandwidth=bandwidth, model_based=mb, scale=scale, **overrides)
        return smc_controller(gains, model=nominal, name=name or f"{model.name}_smc", compensation=compensation,
                              limits=limits or safety_limits(model))
    return _checked(build, model, Ts, "smc", nominal, verify)
