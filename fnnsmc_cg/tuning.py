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
   SAMPLE_FRACTION`` cap).  The FNN-SMC / SMC with ``compensation="paper"`` keep
   ``min(PAPER_BANDWIDTH, CROSSOVER_FRACTION / Ts)``: the printed nominal term of (17), ``-M_R Lambda
   q' - C_R Lambda q``, feeds every joint's Lambda = w/2 into the others' torques (on the Panda,
   w = 50 rad/s on joints 4-7 raised joints 1 and 3 from 31 / 52 to 53 / 89 mrad RMS on ``sine``).
   Then w is lowered per joint by the torque limit (item 5).  For the laws whose feedback is not
   scaled by M(q) (PID, FNN-SMC / SMC with ``compensation="paper"``), w is lowered further so
   that the damping gain ``Kd_i = 2 m_max w`` keeps ``Kd_i Ts max_q (M^-1)_ii <= DAMPING_FRACTION``
   (``1/(M^-1)_ii`` is the inertia joint i sees with the others free: on the Panda, with joints 1
   and 3 aligned near q2 = 0, it is far below M_11, and the decoupled loops went unstable within 20
   samples); and while the coupled sampled damping loop ``v+ = (I - Ts M^-1 Kd) v`` has a spectral
   radius above COUPLED_DAMPING_LIMIT at a sampled configuration, the w of the joints that carry at
   least 1/n of the worst mode are scaled down (every w after COUPLED_DAMPING_STEPS passes).
   Computed torque and ``compensation="full"`` scale their feedback by M(q): no inertia-ratio cap
   (on the Panda, CT joints 1 and 3 track to 2.9 and 2.8 mrad against 63 and 41 mrad with the cap).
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
5. **Torque limits** (:func:`torque_budget`).  When the robot gives ``tau_max``, the torque
   predicted on the design reference (:func:`design_reference`, the arm's ``sine`` scenario:
   :func:`predicted_torque`, the nominal inverse dynamics of the reference plus the torque of the
   designed error response from the initial error, each joint critically damped at its w) must stay
   within ``TORQUE_MARGIN tau_max`` on every joint: the w of the joints that load an overfull joint
   are lowered by 5 % a pass until it does (:attr:`GainRule.limited_by` says which cap set each
   joint's w).
6. **Safety layer** (:func:`safety_limits`).  Every controller saturates at the robot's
   ``tau_max`` (none when the description gives none), pauses integration and adaptation where
   ``|e_i| > E_MAX``, bounds its integrator by ``tau_max / (integral gain)``; no rate limit.
7. **Friction feed-forward** (:func:`friction_feedforward`).  The model-based controllers' nominal
   model feeds ``Fv qdot`` forward on the velocity of the previous sample; where ``Ts Fv_i
   max_q (M^-1)_ii > FRICTION_FRACTION`` (a light wrist with a large damping: the z1 URDF's joints
   1, 3-6) that joint's viscous feed-forward is dropped (:attr:`GainRule.friction_ff` says so); the
   Coulomb relay ``Fc sgn(qdot)`` is dropped where its one-sample velocity step ``Ts Fc max_q (M^-1)_ii``
   exceeds COULOMB_FRACTION times the reference's peak speed (:func:`coulomb_feedforward`: the z1's
   joint 6 and gripper; :attr:`GainRule.coulomb_ff`).  That is the paper's (17), ``F_R(qdot)``, kept
   as the choice ``friction_ff="measured"``.  The rule itself evaluates the whole friction on the
   reference velocity instead (``F_R(qdot_des)``, outside the feedback loop: :func:`rule_friction_at`),
   where nothing needs dropping: even a kept measured-velocity feed-forward costs margin (its
   linearised Coulomb slope, one sample late, cancels the plant's own; the Panda's CT had Ms 45, its
   FNN-SMC 142, the SCARA's 3.5 and 7.8; on the reference 1.65, 5.0, 1.16, 1.59), and the friction
   is cancelled along the motion (worst-joint RMS on ``sine``: z1 CT 0.153 -> 0.011 rad, FNN-SMC
   0.326 -> 0.093; SCARA CT 0.0086 -> 0.0030, FNN-SMC 0.0156 -> 0.0048; Panda unchanged at 0.0035 and
   0.051).  Arms without friction are unchanged.
8. **Closed-loop check before returning** (:func:`rule_check`).  Every rule controller's sampled
   linearised loop (:func:`loop_radius`: the ZOH plant and the controller's step as implemented,
   from :mod:`symbolic.control.linear` only, the same loop as :mod:`fnnsmc_cg.linearize` builds) must
   have a spectral radius below 1 at CHECK_POINTS points along the design reference; when it has
   not, every w is lowered by BACKOFF, at most BACKOFF_STEPS times, then a ConfigError says so.
   Robustness (disk margins, Ms) and the plant's integrator are the gate's
   (:mod:`fnnsmc_cg.loop_checks`), not the rule's.

Limits: the rule decouples the joints (it ignores the off-diagonal inertia and Coriolis terms)
and does not compensate gravity in the PID (the integral removes the static error slowly); it is
a starting point that tracks reasonably, not an optimum.  Measured figures are in ``docs/measurements.md``
("The default-gain rule on the paper arm").
"""
from __future__ import annotations

import dataclasses
import math
import weakref
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from symbolic.control.baselines import CTGains, ct_controller, smc_controller
from symbolic.control.controller import Controller, PIDGains, SafetyLimits, pid_controller
from symbolic.control.fnn import FNNConfig, evenly_spaced_centres, widths_for_overlap
from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_controller, measured_joints
from symbolic.control import linear
from symbolic.errors import ConfigError, check_choice, check_instance, check_int, check_model, check_scalar
from scipy.linalg import expm

from fnnsmc_cg.scenarios import Scenario, sine

__all__ = ["INERTIA_SAMPLES", "BANDWIDTH", "CROSSOVER_FRACTION", "PAPER_BANDWIDTH", "FRICTION_FRACTION", "COULOMB_FRACTION", "BACKOFF",
           "BACKOFF_STEPS", "TORQUE_MARGIN", "REFERENCE_SAMPLES", "MIN_BANDWIDTH", "COUPLED_DAMPING_STEPS",
           "CHECK_POINTS", "NEUTRAL_TOL", "SAMPLE_FRACTION", "DAMPING_FRACTION", "COUPLED_DAMPING_LIMIT",
           "INTEGRAL_FRACTION", "TORQUE_CHECK_ERROR", "SWITCH_FRACTION", "PHI", "THETA_FRACTION", "ALPHA_FRACTION",
           "FNN_RULES", "E_MAX", "safety_limits", "GainRule", "TorqueBudget", "inertia_bounds", "design_reference",
           "predicted_torque", "torque_budget", "friction_feedforward", "coulomb_feedforward", "FRICTION_FF", "rule_friction_at", "friction_at",
           "nominal_model",
           "gain_rule", "loop_radius", "rule_check",
           "model_pid", "model_ct", "model_fnnsmc_network", "model_fnnsmc_gains", "model_fnnsmc", "model_smc"]

#: Configurations sampled for the inertia bounds.
INERTIA_SAMPLES = 256
#: Former fixed target bandwidth [rad/s]; kept as the name of an explicit ``bandwidth=`` choice only
#: (the rule's target is CROSSOVER_FRACTION / Ts, capped by tau_max).
BANDWIDTH = 20.0
#: The rule's target crossover: w Ts = CROSSOVER_FRACTION (about 125 samples per period of w; the
#: sampled loop's limit is near w Ts ~ 1, a zero-order hold's delay costs w Ts / 2 rad of phase).
CROSSOVER_FRACTION = 0.05
#: Target w [rad/s] of the FNN-SMC / SMC with ``compensation="paper"`` (see :func:`gain_rule`).
PAPER_BANDWIDTH = 20.0
#: Largest w Ts (also with an explicit bandwidth).
SAMPLE_FRACTION = 0.05
#: The friction feed-forward of a model-based controller acts one sample late; where
#: Ts Fv_i max_q (M^-1)_ii exceeds this, the joint's viscous feed-forward is dropped from the
#: controller's nominal model (on the z1 it made the sampled loop unstable).
FRICTION_FRACTION = 0.05
#: The Coulomb feed-forward is dropped where its one-sample velocity step Ts Fc max(M^-1)_ii exceeds
#: this times the design reference's peak speed of the joint (:func:`coulomb_feedforward`).
COULOMB_FRACTION = 1.0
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
#: The FNN's input span over w [rad or m] (s_i in +-w TORQUE_CHECK_ERROR) and alpha_w's error scale.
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
        The arm (its ``tau_max``).

    Returns
    -------
    SafetyLimits
        The limits every rule controller is built with.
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
    """M(q) at the sampled configurations (memoised per model).

    Parameters
    ----------
    model : RobotModel
        The arm.
    samples : int
        Random configurations besides q = 0.

    Returns
    -------
    numpy.ndarray, shape (n, n, samples + 1)
        [kg m^2 or kg].
    """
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
    coulomb_ff : tuple of str
        Per joint, the Coulomb feed-forward (:func:`coulomb_feedforward`): ``"kept"``, ``"dropped"``
        or ``"none"``.
    """

    m_max: tuple
    w: tuple
    limited_by: tuple
    Ts: float
    m_min: tuple = ()
    m_free: tuple = ()
    friction_ff: tuple = ()
    coulomb_ff: tuple = ()

    @property
    def limited(self) -> tuple:
        """Per joint, whether the torque limit lowered w."""
        return tuple(r.startswith("torque") for r in self.limited_by)

    def to_dict(self) -> dict:
        """The rule's figures (JSON-safe)."""
        return {"m_min": list(self.m_min), "m_max": list(self.m_max), "m_free": list(self.m_free), "w": list(self.w),
                "limited_by": list(self.limited_by), "Ts": self.Ts, "friction_ff": list(self.friction_ff),
                "coulomb_ff": list(self.coulomb_ff)}


def friction_feedforward(model, Ts: float) -> tuple:
    """Per joint, whether the viscous friction feed-forward of a model-based controller is kept.

    The controller's ``Fv qdot`` acts on the velocity measured one sample earlier: with
    ``a = Ts Fv_i max_q (M^-1)_ii`` not small against 1 (a light wrist with a large damping), that
    delayed feed-forward destabilises the sampled loop.  Joints with ``a > FRICTION_FRACTION`` drop it.

    Parameters
    ----------
    model : RobotModel
        The arm (its friction and inertia).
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


def coulomb_feedforward(model, Ts: float) -> tuple:
    """Per joint, whether the Coulomb friction feed-forward of a model-based controller is kept.

    The controller's ``Fc sgn(qdot)`` is a relay on the velocity measured one sample earlier: it
    changes the joint's velocity by up to ``Ts Fc_i max_q (M^-1)_ii`` within one sample.  Where that
    step exceeds COULOMB_FRACTION times the design reference's peak speed of the joint, the relay
    drives a limit cycle instead of cancelling the friction (the z1 URDF's gripper, 3.2e-4 kg m^2
    against 1 N m: with it the gripper drifted 1.3 rad past its limit on ``sine``; without it 0.19 rad
    RMS), and it is dropped.

    Parameters
    ----------
    model : RobotModel
        The arm (its friction and inertia).
    Ts : float
        Sample time [s], > 0.

    Returns
    -------
    tuple of str
        ``"kept"``, ``"dropped"`` or ``"none"`` per joint.
    """
    check_model("model", model)
    Ts = check_scalar("Ts", Ts, ConfigError, "positive")
    fc = np.zeros(model.n) if model.friction.model == "none" else np.asarray(model.friction.coulomb, float)
    if not np.any(fc):
        return ("none",) * model.n
    Minv = np.linalg.inv(np.moveaxis(_mass_samples(model), 2, 0))
    minv = np.max(np.diagonal(Minv, axis1=1, axis2=2), axis=0)
    sc = design_reference(model)
    speed = np.array([sum(abs(term.amplitude * term.omega) for term in r.terms) for r in sc.reference])
    return tuple("none" if f == 0 else ("dropped" if Ts * f * mi > COULOMB_FRACTION * v else "kept")
                 for f, mi, v in zip(fc, minv, speed))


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
    """``e''(t)`` of ``e'' + 2 w e' + w^2 e = 0`` from ``(e0, v0)``.

    Parameters
    ----------
    w : numpy.ndarray, shape (n,)
        Bandwidth per joint [rad/s].
    e0, v0 : numpy.ndarray, shape (n,)
        Initial error [rad] and its rate [rad/s].
    t : numpy.ndarray, shape (K,)
        Times [s].

    Returns
    -------
    numpy.ndarray, shape (K, n)
        The error's second derivative [rad/s^2].
    """
    c = v0 + w * e0
    return (w ** 2 * e0 - 2 * w * c + w ** 2 * c * t[:, None]) * np.exp(-w * t[:, None])


def _prediction_setup(model, model_based: bool) -> tuple:
    """The design reference's samples for :func:`predicted_torque`.

    Parameters
    ----------
    model : RobotModel
        The arm.
    model_based : bool
        ``W = M(q_d(t))`` (True) or ``diag(max_q M_ii)``.

    Returns
    -------
    tuple
        ``(t, tau_ref, W, e0, v0)``: times (K,) [s], inverse dynamics (K, n) [N m], inertia weights
        (K, n, n), initial error and its rate (n,).
    """
    n = model.n
    sc = design_reference(model)
    t = np.unique(np.concatenate([np.linspace(0.0, 0.5, 251), np.linspace(0.5, sc.duration, REFERENCE_SAMPLES)]))
    q, qd, qdd = (np.asarray(a, float).reshape(t.size, n) for a in sc.reference_numpy(t))
    tau_ref = np.asarray(model.inverse.map(t.size)(q.T, qd.T, qdd.T, np.zeros((n, t.size)))).T
    if model_based:
        W = np.asarray(model.M.map(t.size)(q.T)).reshape(n, n, t.size, order="F").transpose(2, 0, 1)
    else:
        Ms = _mass_samples(model)
        W = np.broadcast_to(np.diag(np.max(np.stack([Ms[i, i, :] for i in range(n)]), axis=1)), (t.size, n, n))
    return t, tau_ref, W, q[0] - np.asarray(sc.q0, float), qd[0] - np.asarray(sc.qdot0, float)


def _feedback(setup, w) -> np.ndarray:
    """Joint j's part of torque i, ``-W_ij e''_j(t)``, shape (K, n, n) (see :func:`predicted_torque`).

    Parameters
    ----------
    setup : tuple
        :func:`_prediction_setup`.
    w : array_like, shape (n,)
        Bandwidth per joint [rad/s].

    Returns
    -------
    numpy.ndarray, shape (K, n, n)
        [N m or N].
    """
    t, _, W, e0, v0 = setup
    return -W * _error_accel(np.asarray(w, float), e0, v0, t)[:, None, :]


def _torque(setup, w, feedforward: bool, fb=None) -> np.ndarray:
    """The predicted torque, shape (K, n) (see :func:`predicted_torque`).

    Parameters
    ----------
    setup : tuple
        :func:`_prediction_setup`.
    w : array_like, shape (n,)
        Bandwidth per joint [rad/s].
    feedforward : bool
        The law feeds the model's torque forward (False: PID, which builds it through the error).
    fb : numpy.ndarray, optional
        :func:`_feedback` at ``w`` when already computed.

    Returns
    -------
    numpy.ndarray, shape (K, n)
        [N m or N].
    """
    t, tau_ref = setup[0], setup[1]
    fb = _feedback(setup, w) if fb is None else fb
    if not feedforward:
        # a PD loop critically damped at w builds a torque step through its error as 1 - (1 + w t) e^(-w t)
        wt = np.asarray(w, float)[None, :] * t[:, None]
        tau_ref = tau_ref * (1.0 - (1.0 + wt) * np.exp(-wt))
    return tau_ref + fb.sum(axis=2)


def predicted_torque(model, w, *, model_based: bool = False, feedforward: bool = True) -> np.ndarray:
    """Peak ``|tau_i|`` per joint the rule predicts on its design reference at the bandwidths ``w``.

    Along the design reference (:func:`design_reference`; the arm starts at rest off it): the model's
    inverse dynamics ``tau_ref = M q''_d + C q'_d + G + F`` minus the torque of the designed error
    response, each joint's error critically damped at its ``w`` from the initial error ``(e0, e0')``:
    ``tau = tau_ref - W e''``, with ``W = M(q_d(t))`` for the model-based laws (CT,
    ``compensation="full"``: their command passes through M) and ``W = diag(max_q M_ii)`` for the
    others (their Kp is ``m w^2``).  A law without the model's torque in it (PID, ``feedforward=False``)
    builds ``tau_ref`` through its error: ``tau_ref`` enters as the critically damped loop's step
    response ``tau_ref (1 - (1 + w t) e^(-w t))`` (at t = 0 the PID gives ``Kp e0 + Kd e0'`` alone,
    not the gravity the reference needs).

    Parameters
    ----------
    model : RobotModel
        The arm.
    w : array_like, shape (n,)
        Bandwidth per joint [rad/s].
    model_based : bool
        The law's command passes through M(q).
    feedforward : bool
        The law feeds the model's torque forward (CT, FNN-SMC, SMC); False for PID.

    Returns
    -------
    numpy.ndarray, shape (n,)
        [N m or N].
    """
    check_model("model", model)
    return np.abs(_torque(_prediction_setup(model, model_based), w, feedforward)).max(axis=0)


def torque_budget(model, w, *, model_based: bool = False, feedforward: bool = True) -> TorqueBudget | None:
    """Lower ``w`` per joint until the torque predicted on the design reference fits the limit.

    While a joint's peak :func:`predicted_torque` exceeds ``TORQUE_MARGIN tau_max_i``, the joints that
    carry at least 5 % of that joint's feedback torque lower their w by 5 % (not below
    :data:`MIN_BANDWIDTH`).  A joint whose reference torque alone exceeds the margin is left as it is
    (lowering w cannot help it; :attr:`TorqueBudget.reference` shows it).

    Parameters
    ----------
    model : RobotModel
        The arm.
    w : array_like, shape (n,)
        The bandwidths before the torque limit [rad/s].
    model_based, feedforward : bool
        As :func:`predicted_torque`.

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
    setup = _prediction_setup(model, model_based)
    tau_ref = setup[1]
    lim = TORQUE_MARGIN * np.asarray(model.tau_max, float)
    ref_peak = np.abs(tau_ref).max(axis=0)
    fixable = ref_peak < lim
    wk = np.maximum(w0.copy(), MIN_BANDWIDTH)
    for _ in range(400):
        fb = _feedback(setup, wk)
        peak = np.abs(_torque(setup, wk, feedforward, fb)).max(axis=0)
        over = (peak > lim) & fixable
        if not over.any():
            break
        share = np.abs(fb).max(axis=0)                              # (i, j): joint j's part of torque i
        big = (share >= 0.05 * share.max(axis=1, keepdims=True)) & over[:, None]
        lower = big.any(axis=0) & (wk > MIN_BANDWIDTH)
        if not lower.any():
            break
        wk = np.where(lower, np.maximum(0.95 * wk, MIN_BANDWIDTH), wk)
    peak = np.abs(_torque(setup, wk, feedforward)).max(axis=0)
    f = lambda a: tuple(map(float, a))
    return TorqueBudget(f(lim / TORQUE_MARGIN), f(ref_peak), f(peak), f(wk), tuple(bool(x) for x in wk < w0))


#: The choices of the friction feed-forward of :func:`nominal_model` (``friction_ff``): the rule's
#: (:func:`rule_friction_at`: the whole friction on the reference velocity), ``"measured"`` (the
#: paper's (17) ``F_R(qdot)``, with the parts :func:`friction_feedforward` and
#: :func:`coulomb_feedforward` drop), ``"viscous"`` (that viscous part, no Coulomb part), ``"none"``,
#: or ``"reference"`` (the whole friction on the reference velocity, ``F_R(qdot_des)``: the rule's own
#: on an arm with friction, named).
FRICTION_FF = ("rule", "measured", "viscous", "none", "reference")


def rule_friction_at(model, Ts: float):
    """Where the rule's model-based controllers evaluate ``F_R``: on the reference velocity
    (``qdot_des``, outside the feedback loop) on an arm with friction, where nothing of it needs
    dropping (module docstring, item 7).

    Parameters
    ----------
    model : RobotModel
        The arm.
    Ts : float
        Sample time [s], > 0 (the choice does not depend on it; kept for a per-joint rule).

    Returns
    -------
    str or tuple of str
        ``"reference"`` for an arm with friction, ``"measured"`` (the paper's (17); nothing to feed
        forward) without; a builder's ``friction_at`` (:data:`symbolic.control.fnnsmc.FRICTION_AT`).
    """
    check_model("model", model)
    check_scalar("Ts", Ts, ConfigError, "positive")
    fr = model.friction
    has = fr.model != "none" and (np.any(np.asarray(fr.coulomb, float)) or np.any(np.asarray(fr.viscous, float)))
    return "reference" if has else "measured"


def friction_at(friction_ff: str, model=None, Ts: float | None = None):
    """Where the controllers built with ``friction_ff`` evaluate ``F_R`` (their builders' ``friction_at``).

    Parameters
    ----------
    friction_ff : {"rule", "measured", "viscous", "none", "reference"}
        The choice (:data:`FRICTION_FF`).
    model : RobotModel, optional
        The arm (needed for ``"rule"``).
    Ts : float, optional
        Sample time [s] (needed for ``"rule"``).

    Returns
    -------
    str or tuple of str
        ``"reference"`` for ``"reference"``; :func:`rule_friction_at` for ``"rule"``; else
        ``"measured"`` (the paper's ``F_R(qdot)``).

    Raises
    ------
    ConfigError
        ``friction_ff`` not one of :data:`FRICTION_FF`; ``"rule"`` without ``model`` and ``Ts``.
    """
    check_choice("friction_ff", friction_ff, FRICTION_FF, ConfigError)
    if friction_ff == "rule":
        if model is None or Ts is None:
            raise ConfigError("friction_at: the rule's choice depends on the arm; expected model and Ts, got "
                              f"model={model!r}, Ts={Ts!r}")
        return rule_friction_at(model, Ts)
    return "reference" if friction_ff == "reference" else "measured"


def nominal_model(model, Ts: float, friction_ff: str = "rule"):
    """The nominal model of the rule's model-based controllers (CT, FNN-SMC, SMC): the arm with the
    parts of its friction feed-forward dropped that act on the measured velocity and that
    :func:`friction_feedforward` (viscous) or :func:`coulomb_feedforward` (Coulomb) drop; the parts on
    the reference velocity (:func:`rule_friction_at`, ``"reference"``) are all kept.

    Parameters
    ----------
    model : RobotModel
        The arm.
    Ts : float
        Sample time [s].
    friction_ff : {"rule", "measured", "viscous", "none", "reference"}
        The feed-forward (:data:`FRICTION_FF`): the rule's (default; :func:`rule_friction_at`: ``model``
        itself on an arm with friction, on the reference velocity); ``"measured"`` (17)'s ``F_R(qdot)``
        with the dropped parts; ``"viscous"`` the viscous part :func:`friction_feedforward` keeps,
        every joint's Coulomb part dropped; ``"none"`` no friction feed-forward; ``"reference"`` the
        whole friction (``model`` itself: on the reference velocity it adds no loop path, so nothing
        needs dropping; the builders then take ``friction_at="reference"``).

    Returns
    -------
    RobotModel
        ``model`` itself when nothing is dropped.

    Raises
    ------
    ConfigError
        ``friction_ff`` not one of :data:`FRICTION_FF`.
    """
    if friction_ff not in FRICTION_FF:
        raise ConfigError(f"friction_ff: expected one of {', '.join(FRICTION_FF)}, got {friction_ff!r}")
    if friction_ff == "reference" or model.friction.model == "none":
        return model
    ff = friction_feedforward(model, Ts)
    if friction_ff in ("rule", "measured"):      # dropped on the joints on the measured velocity only
        cf = coulomb_feedforward(model, Ts)
        measured = measured_joints(friction_at(friction_ff, model, Ts), model.n)
        ff, cf = (tuple(f if m else "kept" for f, m in zip(x, measured)) for x in (ff, cf))
    else:
        cf = tuple("dropped" if np.any(c) else "none" for c in np.asarray(model.friction.coulomb, float))
    if friction_ff == "none":
        ff = tuple("dropped" if np.any(v) else "none" for v in np.asarray(model.friction.viscous, float))
    if "dropped" not in ff + cf:
        return model
    fv = tuple(0.0 if f == "dropped" else v for f, v in zip(ff, model.friction.viscous))
    fc = tuple(0.0 if f == "dropped" else v for f, v in zip(cf, model.friction.coulomb))
    return model.with_friction(replace(model.friction, viscous=fv, coulomb=fc))


def gain_rule(model, Ts: float, bandwidth: float | None = None, *, model_based: bool = False,
              scale: float = 1.0, compensation: str | None = None) -> GainRule:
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
    compensation : {None, "paper", "full"}
        The FNN-SMC / SMC compensation the w is for (None: PID or CT).  ``"paper"`` (eq. 17 as
        printed) keeps the target at ``min(PAPER_BANDWIDTH, CROSSOVER_FRACTION / Ts)`` (its
        nominal term ``-M_R Lambda q' - C_R Lambda q`` feeds every joint's Lambda = w/2 into the
        others' torques; on the Panda, w = 50 rad/s on joints 4-7 raised joints 1 and 3 from 31 / 52 to
        53 / 89 mrad RMS); ``"full"`` implies ``model_based``.

    Returns
    -------
    GainRule
        The per-joint figures and w.

    Raises
    ------
    ModelError
        Not a RobotModel.
    ConfigError
        ``Ts`` or ``bandwidth`` not > 0, ``scale`` not in (0, 1].
    """
    check_model("model", model)
    Ts = check_scalar("Ts", Ts, ConfigError, "positive")
    if compensation is not None:
        check_choice("compensation", compensation, ("paper", "full"), ConfigError)
        model_based = model_based or compensation == "full"
    target = CROSSOVER_FRACTION / Ts if bandwidth is None else check_scalar("bandwidth", bandwidth, ConfigError,
                                                                           "positive")
    label = "crossover" if bandwidth is None else "bandwidth"
    if bandwidth is None and compensation == "paper" and PAPER_BANDWIDTH < target:
        target, label = PAPER_BANDWIDTH, "paper compensation"
    scale = check_scalar("scale", scale, ConfigError, "positive")
    if scale > 1.0:
        raise ConfigError(f"scale: expected a factor in (0, 1], got {scale!r}")
    Ms = _mass_samples(model)
    diag = np.stack([Ms[i, i, :] for i in range(model.n)])
    m_min, m_max = diag.min(axis=1), diag.max(axis=1)
    Minv = np.linalg.inv(np.moveaxis(Ms, 2, 0))                       # (samples, n, n)
    m_free = 1.0 / np.max(np.diagonal(Minv, axis1=1, axis2=2), axis=0)
    caps = {label: np.full(model.n, target),
            "sample time": np.full(model.n, SAMPLE_FRACTION / Ts)}
    if not model_based:
        # the damping gain Kd_i = 2 m_max w acts through (M^-1)_ii: keep Kd_i Ts max_q (M^-1)_ii <= DAMPING_FRACTION
        caps["damping"] = DAMPING_FRACTION * m_free / (2.0 * m_max * Ts)
    names = list(caps)
    stack = np.vstack([caps[k] for k in names])
    w = stack.min(axis=0)
    by = list(names[i] for i in stack.argmin(axis=0))
    budget = torque_budget(model, w, model_based=model_based, feedforward=model_based or compensation is not None)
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
                    tuple(map(float, m_free)), friction_feedforward(model, Ts), coulomb_feedforward(model, Ts))


def _spectral_radius(A: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


_SMOOTHED: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _smoothed(model):
    """``model`` with its sign friction smoothed to ``tanh`` (itself otherwise), one copy per model so
    its Jacobian Function is built once.

    Parameters
    ----------
    model : RobotModel
        The plant.

    Returns
    -------
    RobotModel
        Differentiable at qdot = 0.
    """
    if model.friction.model != "sign":
        return model
    if model not in _SMOOTHED:
        _SMOOTHED[model] = model.with_friction(replace(model.friction, model="tanh"))
    return _SMOOTHED[model]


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
    plant = _smoothed(model)
    q, qd, qdd = (np.atleast_2d(a).reshape(points, model.n) for a in sc.reference_numpy(t))
    pls = linear.linearize_plant_along(plant, t, q, qd, qdd)
    cls = linear.linearize_controller_along(controller, t, q, qd, q, qd, qdd, None,
                                            tau_star=np.array([pl.tau for pl in pls]), params=params)
    fc = np.zeros(model.n) if nominal is None or nominal.friction.model == "none" else np.asarray(
        nominal.friction.coulomb, float)
    # a joint whose F_R is on the reference velocity has no feed-forward slope in the loop
    fc = fc * measured_joints((controller.params or {}).get("friction_at", "measured"), model.n)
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
    """``build(scale)`` for scale = 1, BACKOFF, BACKOFF^2, ... until :func:`rule_check` passes.

    Parameters
    ----------
    build : callable
        ``build(scale) -> Controller``.
    model : RobotModel
        The plant of the check.
    Ts : float
        Sample time [s] (for the message).
    kind : str
        The controller kind (for the message).
    nominal : RobotModel or None
        The controller's nominal model (:func:`rule_check`).
    verify : bool
        False: ``build(1.0)`` unchecked.

    Returns
    -------
    Controller
        The first candidate that passes.

    Raises
    ------
    ConfigError
        None of BACKOFF_STEPS + 1 candidates passes (names the failure).
    """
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
        Run the closed-loop check (:func:`rule_check`) and lower w by BACKOFF until it
        passes (default); False returns the unchecked first candidate (for analysis).

    Returns
    -------
    Controller
        The rule's controller for ``model`` (checked on its sampled loop unless ``verify=False``).
    """
    def build(scale):
        r = gain_rule(model, Ts, bandwidth, scale=scale)
        m, w = np.asarray(r.m_max), np.asarray(r.w)
        gains = PIDGains(Kp=tuple(m * w ** 2), Ki=tuple(INTEGRAL_FRACTION * m * w ** 3), Kd=tuple(2 * m * w), Ts=Ts)
        return pid_controller(gains, name=name or f"{model.name}_pid", limits=limits or safety_limits(model))
    return _checked(build, model, Ts, "pid", None, verify)


def model_ct(model, Ts: float, *, bandwidth: float | None = None, name: str | None = None,
             limits: SafetyLimits | None = None, verify: bool = True, friction_ff: str = "rule") -> Controller:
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
        Run the closed-loop check (:func:`rule_check`) and lower w by BACKOFF until it
        passes (default); False returns the unchecked first candidate (for analysis).
    friction_ff : {"rule", "measured", "viscous", "none", "reference"}
        The nominal model's friction feed-forward (:func:`nominal_model`; default the rule's, on the
        desired velocity; ``"measured"``: the paper's ``F_R(qdot)``; :func:`friction_at`).

    Returns
    -------
    Controller
        The rule's controller for ``model`` (checked on its sampled loop unless ``verify=False``).
    """
    nominal = nominal_model(model, Ts, friction_ff)
    at = friction_at(friction_ff, model, Ts)

    def build(scale):
        w = np.asarray(gain_rule(model, Ts, bandwidth, model_based=True, scale=scale).w)
        gains = CTGains(Kp=tuple(w ** 2), Kd=tuple(2 * w), Ts=Ts)
        return ct_controller(gains, model=nominal, name=name or f"{model.name}_ct", limits=limits or safety_limits(model),
                             friction_at=at)
    return _built_with(_checked(build, model, Ts, "ct", nominal, verify), friction_ff)


def _built_with(ctrl: Controller, friction_ff: str) -> Controller:
    """``ctrl`` with ``params["friction_ff"]`` recorded when it is not the rule's (the parameter files
    of :mod:`fnnsmc_cg.params_file` compare it with their ``for.friction_feedforward``)."""
    if friction_ff == "rule":
        return ctrl
    return dataclasses.replace(ctrl, params={**ctrl.params, "friction_ff": friction_ff})


def model_fnnsmc_network(model, Ts: float, *, bandwidth: float | None = None, m: int = FNN_RULES,
                         model_based: bool = False, scale: float = 1.0, compensation: str = "paper") -> FNNSMCNetwork:
    """The per-joint FNN of the rule (item 4 of the module docstring): ``m`` Gaussian memberships on each
    ``s_i``, centres over ``+-w_i TORQUE_CHECK_ERROR``, neighbours crossing at 0.5, ``W0 = 0``.

    Parameters
    ----------
    model : RobotModel
        The arm.
    Ts : float
        Sample time [s].
    bandwidth : float, optional
        Target bandwidth [rad/s].
    m : int
        Memberships (rules) per joint, >= 2.
    model_based, scale, compensation
        As :func:`gain_rule` (the law's compensation, default the paper's).

    Returns
    -------
    FNNSMCNetwork
        The per-joint FNN with its initial centres and widths.
    """
    r = gain_rule(model, Ts, bandwidth, model_based=model_based, scale=scale, compensation=compensation)
    half = np.asarray(r.w) * TORQUE_CHECK_ERROR
    centres = evenly_spaced_centres(-half, half, m)
    cfg = FNNConfig(n_in=model.n, n_out=model.n, m=m, structure="per_joint")
    return FNNSMCNetwork(fnn=cfg, delta0=centres, rho0=widths_for_overlap(centres, 0.5), inputs=("s",))


def model_fnnsmc_gains(model, network: FNNSMCNetwork, Ts: float, *, bandwidth: float | None = None,
                       model_based: bool = False, scale: float = 1.0, compensation: str = "paper",
                       **overrides) -> FNNSMCGains:
    """The FNN-SMC gains of the rule (item 4 of the module docstring); ``overrides`` replace any field.

    Parameters
    ----------
    model : RobotModel
        The arm.
    network : FNNSMCNetwork
        The FNN (its initial centres and widths give alpha_delta, alpha_rho and the centre box).
    Ts : float
        Sample time [s].
    bandwidth : float, optional
        Target bandwidth [rad/s].
    model_based, scale, compensation
        As :func:`gain_rule` (the law's compensation, default the paper's).
    **overrides
        :class:`symbolic.control.fnnsmc.FNNSMCGains` fields.

    Returns
    -------
    FNNSMCGains
        The gains, with ``overrides`` applied.
    """
    r = gain_rule(model, Ts, bandwidth, model_based=model_based, scale=scale, compensation=compensation)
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
                 friction_ff: str = "rule", **overrides) -> Controller:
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
    verify : bool
        Check the sampled loop and back off (default), as :func:`model_pid`.
    friction_ff : {"rule", "measured", "viscous", "none", "reference"}
        The nominal model's friction feed-forward (:func:`nominal_model`; default the rule's, on the
        desired velocity; ``"measured"``: the paper's ``F_R(qdot)``; :func:`friction_at`).
    **overrides
        FNNSMCGains fields.

    Returns
    -------
    Controller
        The rule's controller for ``model`` (checked on its sampled loop unless ``verify=False``).
    """
    mb = compensation == "full"
    nominal = nominal_model(model, Ts, friction_ff)
    at = friction_at(friction_ff, model, Ts)

    def build(scale):
        net = model_fnnsmc_network(model, Ts, bandwidth=bandwidth, model_based=mb, scale=scale,
                                   compensation=compensation)
        gains = model_fnnsmc_gains(model, net, Ts, bandwidth=bandwidth, model_based=mb, scale=scale,
                                   compensation=compensation, **overrides)
        return fnnsmc_controller(gains, net, model=nominal, name=name or f"{model.name}_fnnsmc", compensation=compensation,
                                 limits=limits or safety_limits(model), friction_at=at)
    return _built_with(_checked(build, model, Ts, "fnnsmc", nominal, verify), friction_ff)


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
        The rule's controller for ``model`` (checked on its sampled loop unless ``verify=False``).
    """
    mb = compensation == "full"
    nominal = nominal_model(model, Ts)
    at = rule_friction_at(model, Ts)

    def build(scale):
        net = model_fnnsmc_network(model, Ts, bandwidth=bandwidth, model_based=mb, scale=scale,
                                   compensation=compensation)
        gains = model_fnnsmc_gains(model, net, Ts, bandwidth=bandwidth, model_based=mb, scale=scale,
                                   compensation=compensation, **overrides)
        return smc_controller(gains, model=nominal, name=name or f"{model.name}_smc", compensation=compensation,
                              limits=limits or safety_limits(model), friction_at=at)
    return _checked(build, model, Ts, "smc", nominal, verify)
