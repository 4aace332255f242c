"""Default gains from the model: controllers for any arm without hand tuning.

The paper gives gains for its own arm only (the presets of :mod:`fnnsmc_cg.presets`).  For any
other :class:`~symbolic.model.robot.RobotModel` the controllers get gains by one stated rule:

1. **Inertia bounds (Property 1, eq. 2).**  The largest diagonal entry ``m_i = max_q M_ii(q)`` of
   each joint over :data:`INERTIA_SAMPLES` configurations (uniform within the robot's joint limits
   where it gives them, else ``q_i in [-pi, pi]``, and the zero configuration).  ``M_ii`` is the
   inertia joint i sees with the others held; its maximum is the worst case for a decoupled loop.
2. **Target bandwidth.**  ``w = min(BANDWIDTH, SAMPLE_FRACTION / Ts)`` [rad/s]: a closed loop of
   bandwidth w sampled at Ts keeps ``w Ts <= SAMPLE_FRACTION`` (0.05: about 125 samples per
   period of w), far from the sampled loop's stability limit.  Per joint, w is lowered further so
   that the damping gain ``Kd_i = 2 m_max w`` keeps ``Kd_i Ts max_q (M^-1)_ii <= DAMPING_FRACTION``
   (``1/(M^-1)_ii`` is the inertia joint i sees with the others free: on the Panda, with joints 1
   and 3 aligned near q2 = 0, it is far below M_11, and the decoupled loops went unstable within 20
   samples); and if the coupled sampled damping loop ``v+ = (I - Ts M^-1 Kd) v`` still has a
   spectral radius above COUPLED_DAMPING_LIMIT at a sampled configuration, every w is scaled down.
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

Limits: the rule decouples the joints (it ignores the off-diagonal inertia and Coriolis terms)
and does not compensate gravity in the PID (the integral removes the static error slowly); it is
a starting point that tracks reasonably, not an optimum.  Measured figures are in ``docs/measurements.md``
("The default-gain rule on the paper arm").
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from symbolic.control.baselines import CTGains, ct_controller, smc_controller
from symbolic.control.controller import Controller, PIDGains, SafetyLimits, pid_controller
from symbolic.control.fnn import FNNConfig, evenly_spaced_centres, widths_for_overlap
from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_controller
from symbolic.errors import ConfigError, check_model, check_scalar

__all__ = ["INERTIA_SAMPLES", "BANDWIDTH", "SAMPLE_FRACTION", "DAMPING_FRACTION", "COUPLED_DAMPING_LIMIT", "INTEGRAL_FRACTION",
           "TORQUE_CHECK_ERROR",
           "SWITCH_FRACTION", "PHI", "THETA_FRACTION", "ALPHA_FRACTION", "FNN_RULES", "E_MAX", "safety_limits",
           "GainRule", "inertia_bounds", "gain_rule", "model_pid", "model_ct", "model_fnnsmc_network",
           "model_fnnsmc_gains", "model_fnnsmc", "model_smc"]

#: Configurations sampled for the inertia bounds.
INERTIA_SAMPLES = 256
#: Target closed-loop bandwidth [rad/s] before the sample-time cap.
BANDWIDTH = 20.0
#: Largest w Ts.
SAMPLE_FRACTION = 0.05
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


def _mass_samples(model, samples: int = INERTIA_SAMPLES) -> np.ndarray:
    """M(q) at the sampled configurations, shape (n, n, samples + 1)."""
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
        Per joint, what set w: ``"bandwidth"`` (the target), ``"sample time"`` (w Ts <=
        SAMPLE_FRACTION), ``"damping"`` (Kd_i Ts max (M^-1)_ii <= DAMPING_FRACTION), ``"torque"``
        (tau_max) or ``"coupled damping"`` (all w scaled for the coupled sampled damping loop).
    Ts : float
        Sample time [s].
    m_min : tuple of float
        Smallest diagonal inertia per joint.
    m_free : tuple of float
        ``1 / max_q (M^-1)_ii``: the smallest inertia joint i sees with the other joints free.
    """

    m_max: tuple
    w: tuple
    limited_by: tuple
    Ts: float
    m_min: tuple = ()
    m_free: tuple = ()

    @property
    def limited(self) -> tuple:
        """Per joint, whether the torque limit lowered w."""
        return tuple(r == "torque" for r in self.limited_by)

    def to_dict(self) -> dict:
        """The rule's figures (JSON-safe)."""
        return {"m_min": list(self.m_min), "m_max": list(self.m_max), "m_free": list(self.m_free), "w": list(self.w),
                "limited_by": list(self.limited_by), "Ts": self.Ts}


def gain_rule(model, Ts: float, bandwidth: float | None = None) -> GainRule:
    """The inertia bounds and the per-joint bandwidth of the rule of this module.

    Parameters
    ----------
    model : RobotModel
        The arm.
    Ts : float
        Sample time [s], > 0.
    bandwidth : float, optional
        Target bandwidth [rad/s] before the caps (default :data:`BANDWIDTH`).

    Returns
    -------
    GainRule

    Raises
    ------
    ModelError
        Not a RobotModel.
    ConfigError
        ``Ts`` or ``bandwidth`` not > 0.
    """
    check_model("model", model)
    Ts = check_scalar("Ts", Ts, ConfigError, "positive")
    target = BANDWIDTH if bandwidth is None else check_scalar("bandwidth", bandwidth, ConfigError, "positive")
    Ms = _mass_samples(model)
    diag = np.stack([Ms[i, i, :] for i in range(model.n)])
    m_min, m_max = diag.min(axis=1), diag.max(axis=1)
    Minv = np.linalg.inv(np.moveaxis(Ms, 2, 0))                       # (samples, n, n)
    m_free = 1.0 / np.max(np.diagonal(Minv, axis1=1, axis2=2), axis=0)
    caps = {"bandwidth": np.full(model.n, target), "sample time": np.full(model.n, SAMPLE_FRACTION / Ts),
            # the damping gain Kd_i = 2 m_max w acts through (M^-1)_ii: keep Kd_i Ts max_q (M^-1)_ii <= DAMPING_FRACTION
            "damping": DAMPING_FRACTION * m_free / (2.0 * m_max * Ts)}
    if model.tau_max is not None:
        caps["torque"] = np.sqrt(np.asarray(model.tau_max, float) / (m_max * TORQUE_CHECK_ERROR))
    names = list(caps)
    stack = np.vstack([caps[k] for k in names])
    w = stack.min(axis=0)
    by = list(names[i] for i in stack.argmin(axis=0))
    # the coupled sampled damping loop v+ = (I - Ts M^-1 Kd) v: spectral radius of Ts Kd^1/2 M^-1 Kd^1/2
    sq = np.sqrt(2.0 * m_max * w)
    rho = Ts * max(np.linalg.eigvalsh(sq[:, None] * Mi * sq[None, :]).max() for Mi in Minv)
    if rho > COUPLED_DAMPING_LIMIT:
        w = w * (COUPLED_DAMPING_LIMIT / rho)
        by = ["coupled damping"] * model.n
    return GainRule(tuple(map(float, m_max)), tuple(map(float, w)), tuple(by), Ts, tuple(map(float, m_min)),
                    tuple(map(float, m_free)))


def model_pid(model, Ts: float, *, bandwidth: float | None = None, name: str | None = None,
              limits: SafetyLimits | None = None) -> Controller:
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

    Returns
    -------
    Controller
    """
    r = gain_rule(model, Ts, bandwidth)
    m, w = np.asarray(r.m_max), np.asarray(r.w)
    gains = PIDGains(Kp=tuple(m * w ** 2), Ki=tuple(INTEGRAL_FRACTION * m * w ** 3), Kd=tuple(2 * m * w), Ts=Ts)
    return pid_controller(gains, name=name or f"{model.name}_pid", limits=limits or safety_limits(model))


def model_ct(model, Ts: float, *, bandwidth: float | None = None, name: str | None = None,
             limits: SafetyLimits | None = None) -> Controller:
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

    Returns
    -------
    Controller
    """
    r = gain_rule(model, Ts, bandwidth)
    w = np.asarray(r.w)
    gains = CTGains(Kp=tuple(w ** 2), Kd=tuple(2 * w), Ts=Ts)
    return ct_controller(gains, model=model, name=name or f"{model.name}_ct", limits=limits or safety_limits(model))


def model_fnnsmc_network(model, Ts: float, *, bandwidth: float | None = None, m: int = FNN_RULES) -> FNNSMCNetwork:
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

    Returns
    -------
    FNNSMCNetwork
    """
    r = gain_rule(model, Ts, bandwidth)
    half = np.asarray(r.w) * TORQUE_CHECK_ERROR
    centres = evenly_spaced_centres(-half, half, m)
    cfg = FNNConfig(n_in=model.n, n_out=model.n, m=m, structure="per_joint")
    return FNNSMCNetwork(fnn=cfg, delta0=centres, rho0=widths_for_overlap(centres, 0.5), inputs=("s",))


def model_fnnsmc_gains(model, network: FNNSMCNetwork, Ts: float, *, bandwidth: float | None = None,
                       **overrides) -> FNNSMCGains:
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
    **overrides
        :class:`symbolic.control.fnnsmc.FNNSMCGains` fields.

    Returns
    -------
    FNNSMCGains
    """
    r = gain_rule(model, Ts, bandwidth)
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
                 name: str | None = None, limits: SafetyLimits | None = None, **overrides) -> Controller:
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
    net = model_fnnsmc_network(model, Ts, bandwidth=bandwidth)
    gains = model_fnnsmc_gains(model, net, Ts, bandwidth=bandwidth, **overrides)
    return fnnsmc_controller(gains, net, model=model, name=name or f"{model.name}_fnnsmc", compensation=compensation,
                             limits=limits or safety_limits(model))


def model_smc(model, Ts: float, *, bandwidth: float | None = None, compensation: str = "paper",
              name: str | None = None, limits: SafetyLimits | None = None, **overrides) -> Controller:
    """The FNN-SMC law with the FNN off (:func:`symbolic.control.baselines.smc_controller`), gains of the rule.

    Parameters
    ----------
    model, Ts, bandwidth, compensation, name, limits, **overrides
        As :func:`model_fnnsmc`.

    Returns
    -------
    Controller
    """
    net = model_fnnsmc_network(model, Ts, bandwidth=bandwidth)
    gains = model_fnnsmc_gains(model, net, Ts, bandwidth=bandwidth, **overrides)
    return smc_controller(gains, model=model, name=name or f"{model.name}_smc", compensation=compensation,
                          limits=limits or safety_limits(model))
