"""Robust adaptive FNN sliding-mode control (FNN-SMC), Section III.B, eqs. (12)-(22), in CasADi SX.

Continuous-time law (n joints, nominal model ``M_R, C_R, G_R, F_R``)::

    e = q_des - q                                                            (12)
    s = edot + Lambda e,  edot = qdot_des - qdot                              (13)
    tau = tau_s + Kp s + f_hat + P sigma + nominal,   sigma = int s dt      (17)
    nominal = F_R(qdot) + G_R(q) - M_R(q) Lambda qdot - C_R(q, qdot) Lambda q
                                                  (compensation="paper", eq. 17 as printed)
    nominal = M_R(q) (qddot_des + Lambda edot) + C_R(q, qdot) (qdot_des + Lambda e) + G_R(q) + F_R(qdot)
                                                  (compensation="full")
    f_hat = W r(x)                                                  (18), (9)
    tau_s = +k_r s / ||s|| + Ks sgn(s)                ("corrected", default)
    tau_s = -k_r s / ||s|| + Ks sgn(s)                ("printed", eq. 20 as printed)
    k_r = gamma eta (the paper) or the per-joint robust_gain,
    eta = (alpha_w^2 + alpha_delta^2 + alpha_rho^2) / 4                       (20)
    Wdot     = Theta_w (s r^T - gamma ||s|| W)                                (22), shape-corrected
    deltadot = -gamma Theta_delta ||s|| delta                                 (22)
    rhodot   = -gamma Theta_rho ||s|| rho                                     (22)
    sigmadot = s

Corrections and choices (``docs/assumptions.md`` lists them):

* (18) prints ``W-tilde r``; the estimate is ``W-hat r`` (the paper's own (19) subtracts it).
* (22) prints ``Theta_w r s^T`` (N x n) for the derivative of ``W`` (n x N); the transpose
  ``s r^T`` is what makes ``s^T W-tilde r - tr(W-tilde^T W-tilde-dot / Theta_w)`` cancel in (25).
* The sign of the ``gamma eta s/||s||`` term: with the printed minus, ``-s^T tau_s`` adds
  ``+gamma eta ||s||`` to Vdot, which is exactly what (28) needs to *remove* the ``eta`` left by
  completing the square; ``"corrected"`` uses the plus sign that makes (26)-(28) hold.
* ``||s||`` is evaluated as the safe norm ``||s||_eps = sqrt(s^T s + eps^2)`` both in ``s/||s||``
  (finite at ``s = 0``) and in the leakage terms of (22) (so the whole step is differentiable at
  ``s = 0``); it differs from ``||s||`` by at most ``eps``.
* ``sgn`` is ``sign`` (the paper), or a boundary layer of width ``phi``: ``sat(s/phi)`` or
  ``tanh(s/phi)``.
* Per-joint gains.  ``Kp``, ``Ks``, ``P`` are diagonal (one entry per joint; a scalar is broadcast).
  ``Theta_w``, ``Theta_delta``, ``Theta_rho``, ``gamma`` and ``robust_gain`` are one number (the
  paper: ``Theta = 10 I``, ``gamma = 0.001``) or one per joint.  Per joint, row ``i`` of ``W`` (the
  weights of output ``i``) adapts with ``Theta_w[i]`` and ``gamma[i]``; row ``c n + i`` of
  ``delta``/``rho`` (input ``c`` of joint ``i``: the inputs are stacked signal by signal) with
  ``Theta_delta[i]``, ``Theta_rho[i]``, ``gamma[i]``; the ``Theta``'s are then the diagonal matrices
  of (23) acting on those rows.  The chain (24)-(28) goes through when the smallest robust gain is
  at least ``max(gamma) * eta`` (the leakage terms add at most ``max(gamma) eta ||s||``, the robust
  term removes at least ``min(k_r) ||s||``); the default ``k_r = gamma eta`` meets it when
  ``gamma`` is one number.  With every one of them a scalar the step is built by exactly the
  scalar expressions of the paper's form (the generated C is byte-identical).
* ``compensation="paper"`` is (17) as printed.  (14) can be written
  ``M s' + C s = M (q''_d + Lambda e') + C (q'_d + Lambda e) + G + F - tau + D_e``; with (17) the
  FNN must learn ``f(x) = M q''_d + (M Lambda + C) q'_d + C Lambda q_d`` of (16) (plus the model
  mismatch), which is not zero even for an exact model and grows with the reference, and the
  torque depends on the absolute angle through ``-C_R Lambda q``.  ``"full"`` puts the nominal
  part of (16) into the torque: ``M_R (q''_d + Lambda e') + C_R (q'_d + Lambda e) + G_R + F_R``
  instead of ``F_R + G_R - M_R Lambda qdot - C_R Lambda q``; (14) then reads
  ``M s' + C s = Delta - (tau_s + Kp s + f_hat + P sigma) + D_e`` with the model mismatch
  ``Delta = (M - M_R)(q''_d + Lambda e') + (C - C_R)(q'_d + Lambda e) + (G - G_R) + (F - F_R)``,
  which is all the FNN has to learn (nothing with an exact model): (21) holds with ``f(x)``
  replaced by ``Delta``, so the chain (23)-(28) is unchanged in form.

Nominal form (``nominal=``, :data:`symbolic.control.controller.NOMINAL_FORMS`).  ``"matrix"`` inlines the
model's ``M_R``, ``C_R``, ``G_R`` expressions; ``"rnea"`` computes each nominal torque above as one
recursive Newton-Euler pass over ``model.chain`` (:meth:`symbolic.model.rnea.ChainDynamics.mcg`:
``M_R a + C_R(q, qdot) w + G_R`` with ``a = -Lambda qdot, w = -Lambda q`` for ``"paper"`` and
``a = qddot_des + Lambda edot, w = qdot_des + Lambda e`` for ``"full"``, the Christoffel ``C_R`` with
two velocities) and ``1/2 s^T M_R s`` of ``V`` as the kinetic energy of the velocity ``s``, O(n)
instead of O(n^3) operations; ``"auto"`` (default) takes ``"rnea"`` for a derived model with a
chain and ``n >= 3`` (:func:`symbolic.control.controller.resolve_nominal`): the paper arm keeps its exact
expressions.  Both forms are the same function (tests: to 1e-12).

Discretisation (shared convention): ``tau_k`` uses the parameters ``p_k``; then forward Euler
``p_{k+1} = Proj(p_k + Ts pdot_k)`` with the projection ``||W||_F <= alpha_w`` (radial scaling),
``delta`` clamped to the box ``[delta_min, delta_max]``, ``rho >= rho_min``, ``|sigma_i| <=
sigma_max_i`` (anti-windup).

Absolute-angle dependence of (17) as printed (``compensation="paper"``): the nominal term
``-C_R(q, qdot) Lambda q`` multiplies the *absolute* joint angle, not an error, so the torque
changes with where the arm is even at zero tracking error (and a joint angle offset, e.g. an
encoder zero moved by 2 pi, changes the torque); with ``"full"`` the nominal part is a function of
``q`` only through ``M_R``, ``C_R``, ``G_R`` and of the errors.

Run-time parameters (the step's last input ``params``, :class:`symbolic.control.controller.ParamBuilder`):
the gains the step uses, in the order of :class:`FNNSMCGains` (``Lambda[i], Kp[i], Ks[i], P[i],
Theta_w, Theta_delta, Theta_rho, gamma, robust_gain, alpha_w, alpha_delta, alpha_rho, rho_min,
delta_min[j], delta_max[j], eps, phi, Ts``; one entry for a scalar gain, ``[i]`` per joint; the
FNN's only with a network, ``phi`` only with ``sgn`` "sat"/"tanh", ``robust_gain`` only when
given, else the alphas for ``eta``), then the safety layer's ``tau_max[i], dtau_max[i], e_max[i],
sigma_max[i]`` (:func:`symbolic.control.controller.safety_layer`).  Safety layer: the torque (17) is
rate-limited and saturated; on a sample where a joint saturates or ``|e_i| > e_max_i`` the
integration of ``sigma`` and the adaptive laws (22) are paused (``sigma, W, delta, rho`` kept), so
one glitched sample leaves the learned state as it was (``sigma`` by a hold; ``W, delta, rho`` by
gating their rates to 0 with a select, :func:`fnnsmc_update_expr` ``go``, which keeps an in-range
state bit for bit at one select per entry).

State layout: ``[sigma[0..n-1], W[i,k] row-major, delta[i,j] row-major, rho[i,j] row-major,
tau_prev[0..n-1]]``.  Log: ``e[i], s[i], tau_s[i], f_hat[i], V, W_norm, sat[i]`` with ``V = 1/2
s^T M_R s + 1/2 sigma^T P sigma`` (the first two terms of (23)), ``W_norm = ||W_k||_F`` and
``sat[i] = 1`` when joint i's torque was saturated or rate-limited.  State check
(``Controller.state_check``): ``||W||_F^2 <= alpha_w^2 (1 + STATE_CHECK_RTOL)``, ``delta`` in its
box, ``rho >= rho_min``, ``|sigma| <= sigma_max``, ``tau_prev`` finite.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np

from symbolic.control.controller import (FNN_INPUT_UNIT, NOMINAL_FORMS, STATE_CHECK_RTOL, TS_MAX, TS_MEANING,
                                         Controller, ParamBuilder, SafetyLimits, clamp, declare_safety, is_finite,
                                         make_controller, resolve_nominal, safety_layer, step_symbols)
from symbolic.control.controller import GAIN_MAX, all_true, pairwise_sumsqr
from symbolic.errors import (ConfigError, check_c_name, check_choice, check_finite, check_instance, check_model,
                             check_nonnegative, check_positive)
from symbolic.control.fnn import FNNConfig, membership_expr, output_expr, rule_matrix, rules_expr
from symbolic.model.rnea import ChainDynamics
from symbolic.model.robot import RobotModel, paper_arm

__all__ = [
    "FNNSMCWarning",
    "SIGNALS",
    "ROBUST_TERMS",
    "SGN_MODES",
    "COMPENSATIONS",
    "NOMINAL_FORMS",
    "FRICTION_AT",
    "check_friction_at",
    "friction_at_joints",
    "measured_joints",
    "friction_velocity",
    "JOINT_GAINS",
    "SCALAR_OR_JOINT_GAINS",
    "LAMBDA_MEANING",
    "GAIN_MEANINGS",
    "FNNSMCGains",
    "FNNSMCNetwork",
    "FNNSMCTerms",
    "FNNSMCUpdate",
    "FNNSMCValues",
    "sgn_expr",
    "safe_norm",
    "fnn_input_expr",
    "fnnsmc_torque_expr",
    "fnnsmc_update_expr",
    "fnnsmc_torque_function",
    "fnnsmc_state_names",
    "fnnsmc_log_names",
    "fnnsmc_controller",
    "build_sliding_controller",
    "rowmajor",
    "from_rowmajor",
]

#: The signals an FNN input can be built from (each an n-vector), eqs. (12)-(13) and the references.
SIGNALS = ("e", "edot", "s", "q", "qdot", "q_des", "qdot_des", "qddot_des")
ROBUST_TERMS = ("corrected", "printed")
SGN_MODES = ("sign", "sat", "tanh")
#: The nominal terms of (17): ``"paper"`` (as printed) or ``"full"`` (the nominal part of (16) too).
COMPENSATIONS = ("paper", "full")
#: Diagonal gains stored as one entry per joint (a scalar is broadcast).
JOINT_GAINS = ("Lambda", "Kp", "Ks", "P")
#: Gains kept as given: one number for all joints (the paper) or one per joint.
SCALAR_OR_JOINT_GAINS = ("Theta_w", "Theta_delta", "Theta_rho", "gamma", "robust_gain")


def _scalar_pos(name, value):
    v = check_positive(name, value, ConfigError)
    if v.ndim != 0:
        raise ConfigError(f"{name}: expected a scalar, got shape {v.shape}")
    return float(v)


def _joint_vector(name, value, n, positive: bool) -> tuple:
    """A diagonal gain as n floats; a scalar is broadcast."""
    v = (check_positive if positive else check_nonnegative)(name, value, ConfigError)
    if v.ndim == 0:
        return (float(v),) * n
    if v.ndim != 1 or v.size != n:
        raise ConfigError(f"{name}: expected a scalar or {n} values (one per joint; n = len(Lambda) = {n}), "
                          f"got shape {v.shape}")
    return tuple(map(float, v))


def _scalar_or_joints(name, value, n, positive: bool = True):
    """One number (kept a float) or one per joint (a tuple of n floats)."""
    v = (check_positive if positive else check_nonnegative)(name, value, ConfigError)
    if v.ndim == 0:
        return float(v)
    if v.ndim != 1 or v.size != n:
        raise ConfigError(f"{name}: expected a scalar or {n} values (one per joint; n = len(Lambda) = {n}), "
                          f"got shape {v.shape}")
    return tuple(map(float, v))


def _box_bound(name, value) -> tuple:
    arr = np.atleast_1d(check_finite(name, value, ConfigError))
    if arr.ndim != 1 or arr.size == 0:
        raise ConfigError(f"{name}: expected a scalar or a 1-D sequence (one bound per FNN input), "
                          f"got shape {np.shape(value)}")
    return tuple(map(float, arr))


class FNNSMCWarning(UserWarning):
    """FNN-SMC gains that run but fall outside what the machine-checked proof covers."""


@dataclass(frozen=True)
class FNNSMCGains:
    """Gains and discretisation of the FNN-SMC law (17), (20), (22).

    Attributes
    ----------
    Lambda : tuple of float, shape (n,)
        Sliding-surface slopes (13), diagonal [1/s], > 0; its length is the joint count ``n``.
    Kp : float or tuple of float, shape (n,)
        Gain on ``s`` in (17), diagonal [N m s/rad], > 0 (a scalar is broadcast; stored as a tuple).
    Ks : float or tuple of float, shape (n,)
        Switching gain ``K_s = d_e + xi_0`` of (20), diagonal [N m], >= 0 (a scalar is broadcast).
    P : float or tuple of float, shape (n,)
        Gain on ``sigma = int s dt`` in (17), diagonal [N m/rad], >= 0 (the paper asks > 0;
        0 switches the integral term off; a scalar is broadcast).
    Theta_w, Theta_delta, Theta_rho : float or tuple of float, shape (n,)
        Adaptation gains of (22), > 0: one number (a multiple of the identity, the paper) or one
        per joint (module docstring) [Theta_w: 1/s per (rad/s) of s; the others 1/(rad/s)].
        Kept as given (a float stays a float).
    gamma : float or tuple of float, shape (n,)
        ``lambda_w = lambda_delta = lambda_rho = gamma`` of (22) and the gain of (20), > 0; one
        number or one per joint.
    alpha_w : float
        Bound of Assumption 1 on ``||W*||_F`` [N m], > 0; also the projection radius of W.
    alpha_delta, alpha_rho : float
        Bounds of Assumption 1 on ``||delta*||_F`` and ``||rho*||_F`` [units of the FNN input], > 0;
        they enter (20) through ``eta``.
    rho_min : float
        Lower clamp of every width [units of the FNN input], > 0.
    delta_min, delta_max : float or tuple of float
        Box of the centres, one bound for all FNN inputs or one per input [units of the input];
        ``delta_min < delta_max``.
    eps : float
        Regularisation of ``||s||_eps = sqrt(s^T s + eps^2)`` [rad/s], > 0.
    phi : float
        Boundary-layer width of ``sgn = "sat" | "tanh"`` [rad/s], > 0 (unused with ``"sign"``).
    Ts : float
        Sample time [s], > 0.
    robust_term : {"corrected", "printed"}
        Sign of the ``gamma eta s/||s||`` term of (20), see the module docstring.
    sgn : {"sign", "sat", "tanh"}
        The switching function of (20).
    robust_gain : float or tuple of float, shape (n,), or None
        The gain ``k_r`` of ``s/||s||`` in (20) [N m], >= 0; None (default) means ``gamma * eta``
        (eq. 20; per joint when ``gamma`` is).  A per-joint value lets a light wrist get a small
        term (the paper's ``gamma eta = 2.5 N m`` is meant for its 2-link arm).  The chain of
        (24)-(28) needs ``min(k_r) >= max(gamma) * eta``.

    Raises
    ------
    ConfigError
        A gain of the wrong sign, a vector gain whose length is not ``n = len(Lambda)`` (the
        message names the gain, the expected length and ``n``), bad choices or bounds.
    """

    Lambda: tuple
    Kp: tuple
    Ks: tuple
    P: tuple
    Theta_w: float
    Theta_delta: float
    Theta_rho: float
    gamma: float
    alpha_w: float
    alpha_delta: float
    alpha_rho: float
    rho_min: float
    delta_min: object
    delta_max: object
    eps: float
    phi: float
    Ts: float
    robust_term: str = "corrected"
    sgn: str = "sign"
    robust_gain: object = None

    def __post_init__(self):
        lam = check_positive("Lambda", self.Lambda, ConfigError)
        if lam.ndim != 1 or lam.size == 0:
            raise ConfigError(f"Lambda: expected a 1-D sequence (one slope per joint), got shape {lam.shape}")
        n = lam.size
        object.__setattr__(self, "Lambda", tuple(map(float, lam)))
        for gname, positive in (("Kp", True), ("Ks", False), ("P", False)):
            object.__setattr__(self, gname, _joint_vector(gname, getattr(self, gname), n, positive))
        for sname in ("Theta_w", "Theta_delta", "Theta_rho", "gamma"):
            object.__setattr__(self, sname, _scalar_or_joints(sname, getattr(self, sname), n))
        if self.robust_gain is not None:
            object.__setattr__(self, "robust_gain", _scalar_or_joints("robust_gain", self.robust_gain, n, False))
        for sname in ("alpha_w", "alpha_delta", "alpha_rho", "rho_min", "eps", "phi", "Ts"):
            object.__setattr__(self, sname, _scalar_pos(sname, getattr(self, sname)))
        kr = self.robust_gains()
        if float(np.min(kr)) < float(np.max(self.gamma)) * self.eta * (1.0 - 1e-12):
            warnings.warn(f"robust_gain: min(k_r) = {float(np.min(kr)):.6g} N m is below max(gamma) eta = "
                          f"{float(np.max(self.gamma)) * self.eta:.6g} N m, which the Lyapunov chain of (24)-(28) needs "
                          "(the leakage of (22) adds up to max(gamma) eta ||s||); pass robust_gain = max(gamma) * eta "
                          "for the proof to hold", FNNSMCWarning, stacklevel=3)
        lo = _box_bound("delta_min", self.delta_min)
        hi = _box_bound("delta_max", self.delta_max)
        if len(lo) != len(hi) and 1 not in (len(lo), len(hi)):
            raise ConfigError(f"delta_max: expected {len(lo)} bounds like delta_min (or one), got {len(hi)}")
        if not np.all(np.asarray(lo) < np.asarray(hi)):
            raise ConfigError(f"delta_max: expected delta_max > delta_min, got delta_min={list(lo)}, "
                              f"delta_max={list(hi)}")
        object.__setattr__(self, "delta_min", lo)
        object.__setattr__(self, "delta_max", hi)
        check_choice("robust_term", self.robust_term, ROBUST_TERMS, ConfigError)
        check_choice("sgn", self.sgn, SGN_MODES, ConfigError)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.Lambda)

    @property
    def eta(self) -> float:
        """``eta_alpha = (alpha_w^2 + alpha_delta^2 + alpha_rho^2) / 4`` of (20)."""
        return (self.alpha_w ** 2 + self.alpha_delta ** 2 + self.alpha_rho ** 2) / 4.0

    @property
    def scalar_adaptation(self) -> bool:
        """Whether ``Theta_w``, ``Theta_delta``, ``Theta_rho`` and ``gamma`` are each one number."""
        return all(isinstance(getattr(self, k), float) for k in ("Theta_w", "Theta_delta", "Theta_rho", "gamma"))

    def joint_vector(self, name: str) -> np.ndarray:
        """A gain as one value per joint (a scalar broadcast).

        Parameters
        ----------
        name : str
            One of :data:`JOINT_GAINS` or :data:`SCALAR_OR_JOINT_GAINS` (``robust_gain``: the
            effective ``k_r``, see :meth:`robust_gains`).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The gain's value for each joint (a scalar gain repeated n times).

        Raises
        ------
        ConfigError
            Unknown name.
        """
        check_choice("name", name, JOINT_GAINS + SCALAR_OR_JOINT_GAINS, ConfigError)
        if name == "robust_gain":
            return self.robust_gains()
        return np.broadcast_to(np.asarray(getattr(self, name), float), (self.n,)).copy()

    def robust_gains(self) -> np.ndarray:
        """The effective gain ``k_r`` of ``s/||s||`` in (20), one per joint.

        Returns
        -------
        numpy.ndarray, shape (n,)
            ``robust_gain`` broadcast, or ``gamma * eta`` when it is None [N m].
        """
        if self.robust_gain is None:
            return np.broadcast_to(np.asarray(self.gamma, float) * self.eta, (self.n,)).copy()
        return np.broadcast_to(np.asarray(self.robust_gain, float), (self.n,)).copy()

    def check_joints(self, n: int, arm: str = "the arm") -> None:
        """Raise unless every per-joint gain has ``n`` entries (the joint count of the arm).

        Parameters
        ----------
        n : int
            Joint count of the model / network the gains are used with.
        arm : str
            How the arm is named in the message (e.g. ``"the 6-joint model 'puma560'"``).

        Raises
        ------
        ConfigError
            ``"Lambda, Kp, Ks, P: expected 6 entries each (one per joint of <arm>), got 2"``: every
            per-joint gain of the wrong length is named.
        """
        if self.n == n:
            return
        bad = list(JOINT_GAINS) + [k for k in SCALAR_OR_JOINT_GAINS if isinstance(getattr(self, k), tuple)]
        raise ConfigError(f"{', '.join(bad)}: expected {n} {'entry' if n == 1 else 'entries'} each (one per joint "
                          f"of {arm}), got {self.n}")

    def delta_box(self, n_in: int) -> tuple[np.ndarray, np.ndarray]:
        """The centre box ``[delta_min, delta_max]`` broadcast to every FNN input.

        Parameters
        ----------
        n_in : int
            Number of FNN inputs.

        Returns
        -------
        tuple of numpy.ndarray
            ``(lo, hi)``, each of shape (n_in,) [units of the input].

        Raises
        ------
        ConfigError
            ``delta_min`` / ``delta_max`` have neither 1 nor ``n_in`` entries.
        """
        out = []
        for bname, b in (("delta_min", self.delta_min), ("delta_max", self.delta_max)):
            if len(b) not in (1, n_in):
                raise ConfigError(f"{bname}: expected 1 or {n_in} bounds (one per FNN input), got {len(b)}")
            out.append(np.broadcast_to(np.asarray(b, float), (n_in,)).copy())
        return out[0], out[1]


@dataclass(frozen=True)
class FNNSMCNetwork:
    """The FNN of an FNN-SMC: its structure, its inputs and its initial parameters.

    Attributes
    ----------
    fnn : FNNConfig
        Structure; ``fnn.n_out`` = number of joints, ``fnn.n_in = len(inputs) * n_out``.
    delta0 : nested tuple, shape (n_in, m)
        Initial centres [units of the input].
    rho0 : nested tuple, shape (n_in, m)
        Initial widths [units of the input], > 0.
    inputs : tuple of str
        The signals stacked into ``x`` in this order, each an n-vector, from ``SIGNALS``
        (the paper: ``("s",)``).
    W0 : nested tuple, shape ``fnn.W_shape`` ((n_out, N); (n_out, m) for ``"per_joint"``), or None
        Initial output weights [N m]; None means zeros.
    """

    fnn: FNNConfig
    delta0: tuple
    rho0: tuple
    inputs: tuple = ("s",)
    W0: tuple | None = None

    def __post_init__(self):
        check_instance("fnn", self.fnn, FNNConfig, what="an FNNConfig")
        inputs = (self.inputs,) if isinstance(self.inputs, str) else tuple(self.inputs)
        if not inputs:
            raise ConfigError("inputs: expected at least one signal, got an empty sequence")
        for sig in inputs:
            check_choice("inputs", sig, SIGNALS, ConfigError)
        if len(set(inputs)) != len(inputs):
            raise ConfigError(f"inputs: expected distinct signals, got {list(inputs)}")
        object.__setattr__(self, "inputs", inputs)
        cfg = self.fnn
        if cfg.n_in != len(inputs) * cfg.n_out:
            raise ConfigError(f"fnn: expected n_in = len(inputs) * n_out = {len(inputs)} * {cfg.n_out} = "
                              f"{len(inputs) * cfg.n_out}, got n_in = {cfg.n_in}")
        d0 = check_finite("delta0", self.delta0, ConfigError)
        if d0.shape != (cfg.n_in, cfg.m):
            raise ConfigError(f"delta0: expected shape ({cfg.n_in}, {cfg.m}) (n_in, m), got shape {d0.shape}")
        r0 = check_positive("rho0", self.rho0, ConfigError)
        if r0.shape != (cfg.n_in, cfg.m):
            raise ConfigError(f"rho0: expected shape ({cfg.n_in}, {cfg.m}) (n_in, m), got shape {r0.shape}")
        object.__setattr__(self, "delta0", tuple(tuple(map(float, row)) for row in d0))
        object.__setattr__(self, "rho0", tuple(tuple(map(float, row)) for row in r0))
        if self.W0 is not None:
            w0 = check_finite("W0", self.W0, ConfigError)
            if w0.shape != cfg.W_shape:
                raise ConfigError(f"W0: expected shape {cfg.W_shape} (fnn.W_shape), got shape {w0.shape}")
            object.__setattr__(self, "W0", tuple(tuple(map(float, row)) for row in w0))

    def W0_array(self) -> np.ndarray:
        """The initial output weights.

        Returns
        -------
        numpy.ndarray, shape ``fnn.W_shape``
            ``W0`` [N m], zeros when it is None.
        """
        cfg = self.fnn
        return np.zeros(cfg.W_shape) if self.W0 is None else np.array(self.W0, float)


# ---------------------------------------------------------------------------------------------
# expression builders

def rowmajor(A) -> ca.SX:
    """Flatten a matrix row by row (``A[0, :], A[1, :], ...``) into a column.

    Parameters
    ----------
    A : casadi.SX or DM, shape (rows, cols)
        The matrix to flatten.

    Returns
    -------
    casadi.SX, shape (rows * cols, 1)
        ``A``'s entries row by row.
    """
    return ca.vec(A.T)


def from_rowmajor(v, rows: int, cols: int) -> ca.SX:
    """Inverse of :func:`rowmajor`.

    Parameters
    ----------
    v : casadi.SX, shape (rows * cols, 1)
        A matrix flattened by :func:`rowmajor`.
    rows, cols : int
        The matrix's number of rows (>= 1).
        The matrix's number of columns (>= 1).

    Returns
    -------
    casadi.SX, shape (rows, cols)
        The matrix ``v`` was flattened from.
    """
    return ca.reshape(v, cols, rows).T


def safe_norm(s, eps: float) -> ca.SX:
    """``||s||_eps = sqrt(s^T s + eps^2)``: positive and differentiable everywhere.

    Parameters
    ----------
    s : casadi.SX, shape (n, 1)
        Sliding variable (13) [rad/s].
    eps : float
        Regularisation [rad/s], > 0.

    Returns
    -------
    casadi.SX, scalar
        [rad/s]; ``||s|| <= ||s||_eps <= ||s|| + eps``.
    """
    return ca.sqrt(ca.sumsqr(s) + eps ** 2)


def sgn_expr(s, mode: str, phi: float) -> ca.SX:
    """The switching function of (20): ``sign(s)``, ``sat(s/phi)`` or ``tanh(s/phi)`` element-wise.

    Parameters
    ----------
    s : casadi.SX, shape (n, 1)
        Sliding variable [rad/s].
    mode : {"sign", "sat", "tanh"}
    phi : float
        Boundary-layer width [rad/s], > 0 (unused with ``"sign"``).

    Returns
    -------
    casadi.SX, shape (n, 1)
        Values in [-1, 1].

    Raises
    ------
    ConfigError
        Unknown ``mode``.
    """
    check_choice("sgn", mode, SGN_MODES, ConfigError)
    if mode == "sign":
        return ca.sign(s)
    if mode == "sat":
        return ca.fmin(1.0, ca.fmax(-1.0, s / phi))
    return ca.tanh(s / phi)


def fnn_input_expr(inputs, signals: dict) -> ca.SX:
    """Stack the named signals into the FNN input ``x``.

    Parameters
    ----------
    inputs : sequence of str
        Signal names from :data:`SIGNALS`, in stacking order.
    signals : dict of str to casadi.SX
        Each signal an (n, 1) column.

    Returns
    -------
    casadi.SX, shape (len(inputs) * n, 1)
        The signals stacked in the order of ``inputs``.

    Raises
    ------
    ConfigError
        A name in ``inputs`` is not in ``signals``.
    """
    missing = [sig for sig in inputs if sig not in signals]
    if missing:
        raise ConfigError(f"inputs: expected signals among {', '.join(signals)}, got {missing}")
    return ca.vertcat(*[signals[sig] for sig in inputs])


@dataclass(frozen=True, eq=False)
class FNNSMCTerms:
    """Every intermediate of the FNN-SMC torque at one sample (all casadi.SX).

    Attributes
    ----------
    e, edot, s : (n, 1)
        Tracking error (12), its derivative and the sliding variable (13) [rad, rad/s, rad/s].
    x : (n_in, 1) or None
        FNN input (None without an FNN).
    mu : (n_in, m) or None ; r : (N, 1) or None
        Memberships (6) and rules (7).
    f_hat : (n, 1)
        ``W r`` (18) [N m] (zeros without an FNN).
    s_norm : scalar
        ``||s||_eps``.
    tau_s : (n, 1)
        Robust term (20) [N m].
    nominal : (n, 1)
        The model terms of (17) [N m]: ``F_R(qdot) + G_R(q) - M_R Lambda qdot - C_R Lambda q``
        (``"paper"``) or ``M_R (qddot_des + Lambda edot) + C_R (qdot_des + Lambda e) + G_R + F_R``
        (``"full"``).
    tau : (n, 1)
        The torque (17) [N m].
    M_R : (n, n) or None
        Nominal inertia at q (None with ``nominal="rnea"``, which does not form it).
    V : scalar
        ``1/2 s^T M_R s + 1/2 sigma^T P sigma`` [J].
    """

    e: ca.SX
    edot: ca.SX
    s: ca.SX
    x: ca.SX | None
    mu: ca.SX | None
    r: ca.SX | None
    f_hat: ca.SX
    s_norm: ca.SX
    tau_s: ca.SX
    nominal: ca.SX
    tau: ca.SX
    M_R: ca.SX | None
    V: ca.SX


def _check_col(name, v, n):
    if tuple(v.shape) != (n, 1):
        raise ConfigError(f"{name}: expected shape ({n}, 1), got shape {tuple(v.shape)}")


#: Where the nominal friction ``F_R`` of (17) (and of the computed torque) is evaluated:
#: ``"measured"`` (the paper's ``F_R(qdot)``) or ``"reference"`` (``F_R(qdot_des)``, the industrial
#: feed-forward outside the feedback loop).  A builder's ``friction_at`` is one of them or one per joint.
FRICTION_AT = ("measured", "reference")


def check_friction_at(friction_at, n: int):
    """A builder's ``friction_at`` checked and normalised.

    Parameters
    ----------
    friction_at : str or sequence of str
        One of :data:`FRICTION_AT` for every joint, or one per joint.
    n : int
        The joint count.

    Returns
    -------
    str or tuple of str
        The one value when every joint has it, else the per-joint tuple (length ``n``).

    Raises
    ------
    ConfigError
        A value not in :data:`FRICTION_AT`, or a sequence of another length than ``n``.
    """
    if isinstance(friction_at, str):
        return check_choice("friction_at", friction_at, FRICTION_AT, ConfigError)
    try:
        vals = tuple(friction_at)
    except TypeError:
        raise ConfigError(f"friction_at: expected one of {', '.join(FRICTION_AT)} or one per joint, "
                          f"got {friction_at!r}") from None
    if len(vals) != n:
        raise ConfigError(f"friction_at: expected one of {', '.join(FRICTION_AT)} or {n} of them (one per joint), "
                          f"got {len(vals)}")
    for v in vals:
        check_choice("friction_at", v, FRICTION_AT, ConfigError)
    return vals[0] if len(set(vals)) == 1 else vals


def friction_at_joints(friction_at, n: int) -> tuple:
    """Per joint, where ``F_R`` is evaluated.

    Parameters
    ----------
    friction_at : str or sequence of str
        As :func:`check_friction_at` (e.g. a controller's ``params.get("friction_at", "measured")``).
    n : int
        The joint count.

    Returns
    -------
    tuple of str
        ``n`` entries of :data:`FRICTION_AT`.

    Raises
    ------
    ConfigError
        As :func:`check_friction_at`.
    """
    v = check_friction_at(friction_at, n)
    return (v,) * n if isinstance(v, str) else v


def measured_joints(friction_at, n: int) -> np.ndarray:
    """Which joints evaluate ``F_R`` on the measured velocity (the only ones whose feed-forward has a
    slope in the feedback loop).

    Parameters
    ----------
    friction_at : str or sequence of str
        As :func:`check_friction_at` (e.g. a controller's ``params.get("friction_at", "measured")``).
    n : int
        The joint count.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True where the joint's entry is ``"measured"``.

    Raises
    ------
    ConfigError
        As :func:`check_friction_at`.
    """
    return np.array([f == "measured" for f in friction_at_joints(friction_at, n)], dtype=bool)


def friction_velocity(friction_at, qdot, qdot_des):
    """The velocity the nominal friction is evaluated at: ``qdot``, ``qdot_des`` or per joint either.

    ``F_R`` is diagonal (joint i's friction depends on joint i's velocity only), so a per-joint choice
    is ``F_R`` of the mixed vector.

    Parameters
    ----------
    friction_at : str or sequence of str
        As :func:`check_friction_at`.
    qdot, qdot_des : casadi.SX, shape (n, 1)
        Measured and desired joint velocity [rad/s].

    Returns
    -------
    casadi.SX, shape (n, 1)
        The velocity [rad/s] (``qdot`` itself for ``"measured"``, so the paper's expressions are unchanged).

    Raises
    ------
    ConfigError
        As :func:`check_friction_at`.
    """
    joints = friction_at_joints(friction_at, qdot.shape[0])
    if all(f == "measured" for f in joints):
        return qdot
    if all(f == "reference" for f in joints):
        return qdot_des
    return ca.vertcat(*[qdot_des[i] if f == "reference" else qdot[i] for i, f in enumerate(joints)])


def _check_setup(gains, network, model, compensation, network_optional: bool = True):
    """Types, the compensation choice, and every per-joint size against the arm; returns the model.

    ``nominal`` is checked by :func:`symbolic.control.controller.resolve_nominal` (after the model)."""
    check_instance("gains", gains, FNNSMCGains, what="an FNNSMCGains")
    if network is not None or not network_optional:
        check_instance("network", network, FNNSMCNetwork,
                       what="an FNNSMCNetwork or None" if network_optional else "an FNNSMCNetwork")
    model = paper_arm() if model is None else check_model("model", model)
    check_choice("compensation", compensation, COMPENSATIONS, ConfigError)
    gains.check_joints(model.n, f"the {model.n}-joint model {model.name!r}")
    if network is not None and network.fnn.n_out != model.n:
        raise ConfigError(f"network: expected an FNN with n_out = {model.n} outputs (one per joint of the "
                          f"{model.n}-joint model {model.name!r}), got n_out = {network.fnn.n_out}")
    return model


def _row_gains(values, rows: int, cols: int):
    """A per-joint column (DM or SX) as a (rows, cols) matrix: row r belongs to joint r mod n (inputs
    stacked by signal)."""
    n = values.shape[0]
    return ca.repmat(ca.vertcat(*[values[r % n] for r in range(rows)]), 1, cols)


def _box(b, n_in: int):
    """A centre bound (1 or n_in entries, DM or SX column) as an (n_in, 1) column."""
    return ca.repmat(b, n_in, 1) if b.shape[0] == 1 else b


def _joints(v, n: int):
    """One value per joint as an (n, 1) column: a scalar (float or 1x1 SX) broadcast, a column kept."""
    if isinstance(v, float):
        return ca.DM([v] * n)
    if isinstance(v, ca.DM):
        return v
    return ca.repmat(v, n, 1) if v.shape == (1, 1) else v


#: Run-time parameters of the sliding controllers, in their order in ``params`` (FNNSMCGains fields).
_PARAM_FIELDS = ("Lambda", "Kp", "Ks", "P", "Theta_w", "Theta_delta", "Theta_rho", "gamma", "robust_gain",
                 "alpha_w", "alpha_delta", "alpha_rho", "rho_min", "delta_min", "delta_max", "eps", "phi", "Ts")
#: Lower bound of ``rho_min`` (and so of every width) [FNN input unit]: the widths' gradient of a
#: Gaussian membership carries (x - delta)^2 / rho^3, 1e18 at rho = 1e-6, times (x - delta)^2 of
#: at most ~1e13 for inputs and centres within the ranges: 1e31 < FLT_MAX = 3.4e38; at
#: rho = 2e-19 (found by the fuzz target) 1/rho^3 is inf in float and inf * 0 = NaN made the step fail.
RHO_MIN_LO = 1e-6
#: Lower bound of ``alpha_w`` [N m]: the projection of W onto ||W||_F <= alpha_w divides by ||W||^2
#: (>= alpha_w^2 when it acts), 1e-12 at the bound, a normal float; at alpha_w = 3.4e-28 (found by
#: the fuzz target) ||W||^2 underflowed to 0 in float and the step failed (status 2).
ALPHA_W_LO = 1e-6
#: Bound of the centre box, ``-CENTRE_MAX <= delta_min[j], delta_max[j] <= CENTRE_MAX`` [FNN input
#: unit: rad or rad/s].  The projection moves every centre into the box, and a membership squares
#: its distance to the input, (x - delta)^2 / rho^2, whose widths' gradient carries (x - delta)^2 /
#: rho^3: with |delta| <= 1e4 and plausible inputs (|x| up to ~1e5 for s = edot + Lambda e at the
#: largest gains) (x - delta)^2 <= 1.3e10, and 1.3e10 / rho_min^3 <= 1.3e28 < FLT_MAX = 3.4e38.  The
#: box was unbounded before: delta_min[0] = 1.5e21 (found by the fuzz target, issue 24) put every
#: centre there, (x - delta)^2 = 2.2e42 overflowed single precision and the step failed (status 2)
#: with every entry inside its range.  1e4 rad/s is two orders above any joint speed of an arm.
CENTRE_MAX = 1e4
#: Valid ranges (lo, lo_open) of each; every one must be finite.
_PARAM_RANGES = {"Lambda": (0.0, True), "Kp": (0.0, True), "Ks": (0.0, False), "P": (0.0, False),
                 "Theta_w": (0.0, True), "Theta_delta": (0.0, True), "Theta_rho": (0.0, True), "gamma": (0.0, True),
                 "robust_gain": (0.0, False), "alpha_w": (ALPHA_W_LO, False), "alpha_delta": (0.0, True),
                 "alpha_rho": (0.0, True), "rho_min": (RHO_MIN_LO, False), "delta_min": (-CENTRE_MAX, False),
                 "delta_max": (-CENTRE_MAX, False), "eps": (1e-12, False), "phi": (0.0, True), "Ts": (0.0, True)}
#: Upper bounds of the ranges (+inf where absent).  The projection radii: eta of (20) squares and
#: sums them, (alpha_w^2 + alpha_delta^2 + alpha_rho^2) / 4, which at alpha = 1e20 overflows single
#: precision (3.4e38) and makes a step at rest fail; 1e9 keeps eta below 1e18.  eps >= 1e-12 (the
#: lower bound above): ||s||_eps = sqrt(s^T s + eps^2) at rest is eps, and eps^2 must stay a normal
#: float (eps = 1e-23 gives eps^2 = 0 in float and a division by zero at rest).
#: The gains: GAIN_MAX (symbolic.control.controller, where the bound is derived).
#: eps <= 1e6: eps^2 in ||s||_eps a finite float (at eps = 4.7e33, found by the fuzz target, it
#: overflowed and the step failed, status 2).
_PARAM_HI = {"alpha_w": 1e9, "alpha_delta": 1e9, "alpha_rho": 1e9, "Ts": TS_MAX, "eps": 1e6,
             "delta_min": CENTRE_MAX, "delta_max": CENTRE_MAX,
             **dict.fromkeys(("Lambda", "Kp", "Ks", "P", "Theta_w", "Theta_delta", "Theta_rho", "gamma",
                              "robust_gain"), GAIN_MAX)}

#: Meaning and unit of the sliding-surface slope (the FNN-SMC's, the SMC's and the AF's).
LAMBDA_MEANING = ("sliding-surface slope of eq. (13), s = edot + Lambda e", "1/s")
#: Meaning and unit of each gain field as a run-time parameter (the C header's documentation).
GAIN_MEANINGS = {
    "Lambda": LAMBDA_MEANING,
    "Kp": ("gain on s in eq. (17)", "N m s/rad"), "Ks": ("switching gain of eq. (20)", "N m"),
    "P": ("gain on sigma = int s dt in eq. (17)", "N m/rad"),
    "Theta_w": ("adaptation gain of W, eq. (22)", "1/s per rad/s"),
    "Theta_delta": ("adaptation gain of delta, eq. (22)", "1/(rad/s)"),
    "Theta_rho": ("adaptation gain of rho, eq. (22)", "1/(rad/s)"),
    "gamma": ("leakage lambda_w = lambda_delta = lambda_rho of eq. (22)", "1"),
    "robust_gain": ("gain k_r of the robust term k_r s/||s||_eps of eq. (20) (the paper: gamma eta)", "N m"),
    "alpha_w": ("projection radius of W (Assumption 1)", "N m"),
    "alpha_delta": ("bound of the centres' estimation error (Assumption 1), in eta of eq. (20)", FNN_INPUT_UNIT),
    "alpha_rho": ("bound of the widths' estimation error (Assumption 1), in eta of eq. (20)", FNN_INPUT_UNIT),
    "rho_min": ("lower clamp of the widths", FNN_INPUT_UNIT),
    "delta_min": ("lower bound of the centres", FNN_INPUT_UNIT),
    "delta_max": ("upper bound of the centres", FNN_INPUT_UNIT),
    "eps": ("regularisation of ||s||_eps", "rad/s"), "phi": ("boundary-layer width", "rad/s"),
    "Ts": TS_MEANING,
}


@dataclass(frozen=True, eq=False)
class FNNSMCValues:
    """The gains as the expressions use them: numbers (``from_gains``) or run-time parameter symbols
    (``declare``).

    Joint gains (``Lambda``, ``Kp``, ``Ks``, ``P``) are (n, 1) columns; the ``SCALAR_OR_JOINT_GAINS``
    a float / 1x1 SX when the gains give one number, else an (n, 1) column; ``robust_gain`` None
    when the gains give none; ``delta_min``/``delta_max`` columns of 1 or n_in bounds; ``eta`` the
    expression of (20).  Unused fields (the FNN's without a network) are None.
    """

    Lambda: object
    Kp: object
    Ks: object
    P: object
    Theta_w: object
    Theta_delta: object
    Theta_rho: object
    gamma: object
    robust_gain: object
    alpha_w: object
    alpha_delta: object
    alpha_rho: object
    rho_min: object
    delta_min: object
    delta_max: object
    eps: object
    phi: object
    Ts: object

    @property
    def eta(self):
        """``(alpha_w^2 + alpha_delta^2 + alpha_rho^2) / 4`` of (20)."""
        return (self.alpha_w ** 2 + self.alpha_delta ** 2 + self.alpha_rho ** 2) / 4.0

    @staticmethod
    def needed(gains: FNNSMCGains, with_network: bool) -> tuple:
        """The fields a step uses: the FNN's only with a network, ``eta``'s only for ``k_r = gamma eta``,
        ``phi`` only with a boundary layer.

        Parameters
        ----------
        gains : FNNSMCGains
            The gains (their ``sgn`` and ``robust_gain`` decide ``phi`` and ``eta``).
        with_network : bool
            Whether the step has an FNN (else its gains ``Theta_*``, ``alpha_*``, ... are not used).

        Returns
        -------
        tuple of str
            The used field names, in the order of the gain fields.
        """
        need = {"Lambda", "Kp", "Ks", "P", "eps", "Ts"}
        if gains.sgn != "sign":
            need.add("phi")
        if gains.robust_gain is None:
            need |= {"gamma", "alpha_w", "alpha_delta", "alpha_rho"}
        else:
            need.add("robust_gain")
        if with_network:
            need |= {"Theta_w", "Theta_delta", "Theta_rho", "gamma", "alpha_w", "rho_min", "delta_min", "delta_max"}
        return tuple(k for k in _PARAM_FIELDS if k in need)

    @classmethod
    def from_gains(cls, gains: FNNSMCGains) -> "FNNSMCValues":
        """The gains as numbers (DM columns for the joint gains and tuples, floats for scalars).

        Parameters
        ----------
        gains : FNNSMCGains
            The gains to convert.

        Returns
        -------
        FNNSMCValues
            Every field set from ``gains``.
        """
        vals = {}
        for k in _PARAM_FIELDS:
            v = getattr(gains, k)
            vals[k] = ca.DM(list(v)) if isinstance(v, tuple) else v
        return cls(**vals)

    @classmethod
    def declare(cls, gains: FNNSMCGains, pb, with_network: bool) -> "FNNSMCValues":
        """Declare the used gains as run-time parameters of ``pb`` and return their symbols.

        The defaults come from ``gains``; the centre box gets ``delta_min[j] < delta_max[j]``.

        Parameters
        ----------
        gains : FNNSMCGains
            The gains: which fields are used (:meth:`needed`) and their default values.
        pb : symbolic.control.controller.ParamBuilder
            The step's run-time parameter builder the symbols are declared on.
        with_network : bool
            Whether the step has an FNN (its gains are declared only then).

        Returns
        -------
        FNNSMCValues
            The declared symbols for the used fields, None for the others.
        """
        need = cls.needed(gains, with_network)
        vals = dict.fromkeys(_PARAM_FIELDS)
        for k in need:
            lo, lo_open = _PARAM_RANGES[k]
            vals[k] = pb.add(k, getattr(gains, k), lo=lo, lo_open=lo_open, hi=_PARAM_HI.get(k, math.inf),
                             meaning=GAIN_MEANINGS[k])
        if "delta_min" in need:
            a, b = len(gains.delta_min), len(gains.delta_max)
            for j in range(max(a, b)):
                pb.require_order(f"delta_min[{min(j, a - 1)}]", f"delta_max[{min(j, b - 1)}]")
        return cls(**vals)


def fnnsmc_torque_expr(gains: FNNSMCGains, network: FNNSMCNetwork | None, q, qdot, q_des, qdot_des, qddot_des,
                       sigma, W=None, delta=None, rho=None, *, model: RobotModel | None = None,
                       compensation: str = "paper", nominal: str = "auto",
                       values: FNNSMCValues | None = None, friction_at="measured") -> FNNSMCTerms:
    """The FNN-SMC torque (17) with (12), (13), (18), (20) as SX expressions of its arguments.

    The adaptive parameters are plain arguments, so they can be symbols (the step), numbers
    (frozen, for linearisation) or anything in between.

    Parameters
    ----------
    gains : FNNSMCGains
        Gains and discretisation of (17), (20), (22); their length is the joint count n.
    network : FNNSMCNetwork or None
        None switches the FNN off (``f_hat = 0``; ``W``, ``delta``, ``rho`` are then ignored).
    q, qdot, q_des, qdot_des, qddot_des : casadi.SX, shape (n, 1)
        Joint state [rad, rad/s] and reference [rad, rad/s, rad/s^2].
    sigma : casadi.SX, shape (n, 1)
        ``int s dt`` [rad].
    W : casadi.SX or DM, shape ``network.fnn.W_shape``
        Output weights of the FNN at this sample [N m] (``W-hat``).
    delta, rho : casadi.SX or DM, shape (n_in, m)
        Membership centres [units of the FNN input] (``delta-hat``).
        Membership widths [units of the FNN input] (``rho-hat``), > 0.
    model : RobotModel, optional
        The nominal model ``M_R, C_R, G_R, F_R`` (default: the derived paper arm,
        ``paper_arm()``, with sign friction).
    compensation : {"paper", "full"}
        The nominal terms of (17), see the module docstring (default ``"paper"``, eq. 17 as printed).
    nominal : {"auto", "matrix", "rnea"}
        How the nominal terms are formed (module docstring; default ``"auto"``).
    values : FNNSMCValues, optional
        The gains as the expressions use them (default: ``FNNSMCValues.from_gains(gains)``, the
        numbers; the step passes the run-time parameter symbols).
    friction_at : {"measured", "reference"} or sequence of them
        Where ``F_R`` is evaluated (:data:`FRICTION_AT`, all joints or one per joint): ``"measured"``
        (default, (17) as printed: ``F_R(qdot)``) or ``"reference"`` (``F_R(qdot_des)``, outside the loop).

    Returns
    -------
    FNNSMCTerms
        Every intermediate: ``e``, ``s``, ``r``, ``f_hat``, ``tau_s``, ``tau`` [N m] and the rest.

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel; ``nominal="rnea"`` for a model without a chain.
    ConfigError
        Gains of another joint count than the model (naming the gains), a network with another
        output count, wrong shapes, an unknown ``compensation``, ``nominal`` or ``friction_at``.
    """
    model = _check_setup(gains, network, model, compensation)
    form = resolve_nominal(model, nominal)
    n = model.n
    friction_at = check_friction_at(friction_at, n)
    for vname, v in (("q", q), ("qdot", qdot), ("q_des", q_des), ("qdot_des", qdot_des),
                     ("qddot_des", qddot_des), ("sigma", sigma)):
        _check_col(vname, v, n)
    gv = FNNSMCValues.from_gains(gains) if values is None else check_instance("values", values, FNNSMCValues)
    lam = gv.Lambda
    e = q_des - q                                    # (12)
    edot = qdot_des - qdot
    s = edot + lam * e                               # (13)
    if network is not None:
        cfg = network.fnn
        for pname, p, shape in (("W", W, cfg.W_shape), ("delta", delta, (cfg.n_in, cfg.m)),
                                ("rho", rho, (cfg.n_in, cfg.m))):
            if p is None or tuple(p.shape) != shape:
                raise ConfigError(f"{pname}: expected shape {shape}, got "
                                  f"{'None' if p is None else tuple(p.shape)}")
        signals = {"e": e, "edot": edot, "s": s, "q": q, "qdot": qdot, "q_des": q_des, "qdot_des": qdot_des,
                   "qddot_des": qddot_des}
        x = fnn_input_expr(network.inputs, signals)
        mu = membership_expr(cfg, x, ca.SX(delta), ca.SX(rho))   # (6)
        r = rules_expr(cfg, mu)                                   # (7)
        f_hat = output_expr(ca.SX(W), r, cfg)                     # (18) with W-hat, (9)
    else:
        x = mu = r = None
        f_hat = ca.SX.zeros(n, 1)
    s_norm = safe_norm(s, gv.eps)
    unit = s / s_norm
    sign_robust = 1.0 if gains.robust_term == "corrected" else -1.0
    if gains.robust_gain is None and isinstance(gains.gamma, float):
        robust = sign_robust * gv.gamma * gv.eta * unit        # the paper's scalar gamma eta
    elif isinstance(gains.robust_gain, float):
        robust = sign_robust * gv.robust_gain * unit
    else:                                                   # per-joint k_r: robust_gain, or gamma_i eta
        kr = _joints(gv.robust_gain, n) if gains.robust_gain is not None else _joints(gv.gamma, n) * gv.eta
        robust = sign_robust * (kr * unit)
    tau_s = robust + gv.Ks * sgn_expr(s, gains.sgn, gv.phi)  # (20)
    F_R = model.F(friction_velocity(friction_at, qdot, qdot_des))
    if form == "matrix":
        M_R = model.M(q)
        C_R = model.C(q, qdot)
        if compensation == "paper":
            nominal = F_R + model.G(q) - ca.mtimes(M_R, lam * qdot) - ca.mtimes(C_R, lam * q)
        else:   # M_R (q''_d + Lambda e') + C_R (q'_d + Lambda e) + G_R + F_R: (17) plus the nominal part of (16)
            nominal = (ca.mtimes(M_R, qddot_des + lam * edot) + ca.mtimes(C_R, qdot_des + lam * e) + model.G(q)
                       + F_R)
        kinetic = 0.5 * ca.mtimes([s.T, M_R, s])
    else:   # the same terms as one recursive Newton-Euler pass each (symbolic.model.rnea), no matrix formed
        M_R = None
        dyn = ChainDynamics(model.chain, q)
        if compensation == "paper":    # -M_R Lambda qdot - C_R(q, qdot) Lambda q + G_R
            mcg = dyn.mcg(-(lam * qdot), qdot, -(lam * q))
        else:                          # M_R (q''_d + Lambda e') + C_R(q, qdot) (q'_d + Lambda e) + G_R
            mcg = dyn.mcg(qddot_des + lam * edot, qdot, qdot_des + lam * e)
        nominal = F_R + mcg
        kinetic = dyn.kinetic_energy(s)
    tau = tau_s + gv.Kp * s + f_hat + gv.P * sigma + nominal      # (17)
    V = kinetic + 0.5 * ca.dot(sigma, gv.P * sigma)
    return FNNSMCTerms(e=e, edot=edot, s=s, x=x, mu=mu, r=r, f_hat=f_hat, s_norm=s_norm, tau_s=tau_s,
                       nominal=nominal, tau=tau, M_R=M_R, V=V)


@dataclass(frozen=True, eq=False)
class FNNSMCUpdate:
    """The adaptive laws (22) and their projected forward-Euler step (all casadi.SX).

    ``W_dot``, ``delta_dot``, ``rho_dot`` and the ``*_next`` W/delta/rho entries are None without an FNN.
    """

    sigma_dot: ca.SX
    W_dot: ca.SX | None
    delta_dot: ca.SX | None
    rho_dot: ca.SX | None
    sigma_next: ca.SX
    W_next: ca.SX | None
    delta_next: ca.SX | None
    rho_next: ca.SX | None


def fnnsmc_update_expr(gains: FNNSMCGains, network: FNNSMCNetwork | None, terms: FNNSMCTerms, sigma,
                       W=None, delta=None, rho=None, *, values: FNNSMCValues | None = None,
                       go=None) -> FNNSMCUpdate:
    """The adaptive laws (22), shape-corrected, and ``p_{k+1} = Proj(p_k + Ts pdot_k)``.

    ``s r^T`` of (22) is the gradient of ``s^T f_hat`` with respect to ``W``: ``diag(s) R`` with
    :func:`symbolic.control.fnn.rule_matrix` (the same as ``s r^T`` for ``"grid"`` and ``"paper"``; only
    each joint's own rules for ``"per_joint"``).  Per-joint ``Theta``'s and ``gamma`` scale the
    rows of ``W``, ``delta`` and ``rho`` of their joint (module docstring).

    Parameters
    ----------
    gains : FNNSMCGains
        Gains and discretisation of (17), (20), (22); their length is the joint count n. Give ``Theta_x``,
        ``gamma``, ``Ts``.
    network : FNNSMCNetwork or None
        The FNN (structure, inputs, initial parameters); None for the FNN-free ablation. (then only ``sigma``
        is updated).
    terms : FNNSMCTerms
        From :func:`fnnsmc_torque_expr` at the same (sigma, W, delta, rho).
    sigma, W, delta, rho
        The parameters at sample k (as given to :func:`fnnsmc_torque_expr`).
    values : FNNSMCValues, optional
        As in :func:`fnnsmc_torque_expr` (default: the numbers of ``gains``).
    go : casadi.SX, optional
        Scalar 0/1; 0 on a paused sample (the safety layer).  The W, delta, rho steps then use the
        rate 0 (a select, so a NaN or inf rate gives 0, not NaN) and the W projection the scale 1:
        ``W + Ts 0 = W``, and the box and ``rho_min`` projections leave an in-range value as it
        is, so the state is kept bit for bit (a ``-0.0`` entry becomes ``+0.0``).  One select per
        entry instead of a hold ``if_else(pause, p, p_next)`` of two.  None: no gating (the rates
        of (22) as they are).

    Returns
    -------
    FNNSMCUpdate
        The derivatives (22) and the projected next values, same shapes as the parameters
        (``*_dot`` ungated).
    """
    gv = FNNSMCValues.from_gains(gains) if values is None else check_instance("values", values, FNNSMCValues)
    s, sn, Ts, g = terms.s, terms.s_norm, gv.Ts, gv.gamma
    sigma_dot = s
    sigma_next = sigma + Ts * sigma_dot
    if network is None:
        return FNNSMCUpdate(sigma_dot, None, None, None, sigma_next, None, None, None)
    cfg = network.fnn
    W, delta, rho = ca.SX(W), ca.SX(delta), ca.SX(rho)
    if cfg.structure == "per_joint":
        grad = ca.repmat(s, 1, cfg.m) * rule_matrix(cfg, terms.r)    # s_i r_i^T for each joint's own rules
    else:
        grad = ca.mtimes(s, terms.r.T)
    n = s.shape[0]
    if gains.scalar_adaptation:
        W_dot = gv.Theta_w * (grad - g * sn * W)
        delta_dot = -g * gv.Theta_delta * sn * delta
        rho_dot = -g * gv.Theta_rho * sn * rho
    else:
        th_w, gam = _joints(gv.Theta_w, n), _joints(gv.gamma, n)
        rows, cols = cfg.W_shape
        W_dot = _row_gains(th_w, rows, cols) * (grad - sn * (_row_gains(gam, rows, cols) * W))
        delta_dot = -sn * (_row_gains(gam * _joints(gv.Theta_delta, n), cfg.n_in, cfg.m) * delta)
        rho_dot = -sn * (_row_gains(gam * _joints(gv.Theta_rho, n), cfg.n_in, cfg.m) * rho)
    rate = (lambda d: d) if go is None else (lambda d: ca.if_else(go, d, 0.0))  # noqa: E731 - (go ? d : 0)
    W_raw = W + Ts * rate(W_dot)
    # ||W||_F <= alpha_w by radial scaling; sqrt(fmax(.)) keeps the step differentiable at W = 0
    scale = gv.alpha_w / ca.sqrt(ca.fmax(ca.sumsqr(W_raw), gv.alpha_w ** 2))
    if go is not None:
        scale = ca.if_else(go, scale, 1.0)             # paused: W as it is, even within the check's tolerance
    W_next = scale * W_raw
    gains.delta_box(cfg.n_in)                          # 1 or n_in bounds, else ConfigError
    lo, hi = (_box(b, cfg.n_in) for b in (gv.delta_min, gv.delta_max))
    m = cfg.m
    delta_next = ca.fmin(ca.fmax(delta + Ts * rate(delta_dot), ca.repmat(lo, 1, m)), ca.repmat(hi, 1, m))
    rho_next = ca.fmax(rho + Ts * rate(rho_dot), gv.rho_min)
    return FNNSMCUpdate(sigma_dot, W_dot, delta_dot, rho_dot, sigma_next, W_next, delta_next, rho_next)


def fnnsmc_project_expr(W, delta, rho, gv: FNNSMCValues, lo, hi, m: int) -> tuple:
    """The learned parameters moved onto the projection set of new bounds (a parameter switch).

    ``W`` is scaled radially onto ``||W||_F <= alpha_w`` (the direction of what was learned kept,
    its size cut), each centre clamped into ``[delta_min, delta_max]``, each width raised to
    ``rho_min``: the projections of the adaptive laws' own step (:func:`fnnsmc_update_expr`), so
    the next step starts where its projection would have put the state.  A ``W`` that passes the
    state check (``||W||_F^2 <= alpha_w^2 (1 + STATE_CHECK_RTOL)``) is kept bit for bit (the
    scale is a select, not ``alpha_w / sqrt(alpha_w^2)``, which is not exactly 1 in float).

    Parameters
    ----------
    W, delta, rho : casadi.SX
        The state's consequent weights, centres and widths (matrices).
    gv : FNNSMCValues
        The (symbolic) run-time values of the gains.
    lo, hi : casadi.SX, shape (n_in, 1)
        The centre box.
    m : int
        Membership functions per input.

    Returns
    -------
    tuple of casadi.SX
        ``(W, delta, rho)`` projected, each row-major as in the state vector.
    """
    ss = pairwise_sumsqr(W)
    inside = ss <= gv.alpha_w ** 2 * (1.0 + STATE_CHECK_RTOL)
    scale = ca.if_else(inside, 1.0, gv.alpha_w / ca.sqrt(ca.fmax(ss, gv.alpha_w ** 2)))
    delta_p = clamp(delta, ca.repmat(lo, 1, m), ca.repmat(hi, 1, m))
    rho_p = ca.if_else(rho < gv.rho_min, gv.rho_min * ca.DM.ones(rho.shape), rho)
    return rowmajor(scale * W), rowmajor(delta_p), rowmajor(rho_p)


def fnnsmc_torque_function(gains: FNNSMCGains, network: FNNSMCNetwork, model: RobotModel | None = None,
                           name: str = "fnnsmc", compensation: str = "paper", nominal: str = "auto",
                           friction_at="measured") -> ca.Function:
    """``<name>_torque(q, qdot, q_des, qdot_des, qddot_des, sigma, W, delta, rho) -> (tau, s, tau_s, f_hat)``.

    The law (17) with the adaptive parameters as inputs (freeze them to linearise).

    Parameters
    ----------
    gains : FNNSMCGains
        Gains and discretisation of (17), (20), (22); their length is the joint count n.
    network : FNNSMCNetwork
        Gives the shapes of W (``fnn.W_shape``), delta and rho (n_in, m).
    model : RobotModel, optional
        Nominal model (default ``paper_arm()``).
    name : str
        C-identifier prefix.
    compensation : {"paper", "full"}
        Nominal terms of (17) (module docstring).
    nominal : {"auto", "matrix", "rnea"}
        How they are formed (module docstring).
    friction_at : {"measured", "reference"} or sequence of them
        Where ``F_R`` is evaluated, as :func:`fnnsmc_torque_expr` (default ``"measured"``).

    Returns
    -------
    casadi.Function
        Inputs as named above (q, qdot, q_des, qdot_des, qddot_des, sigma: (n, 1) [rad, rad/s,
        rad/s^2, rad]); outputs ``tau`` [N m], ``s`` [rad/s], ``tau_s`` [N m], ``f_hat`` [N m], each (n, 1).

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel; ``nominal="rnea"`` without a chain.
    ConfigError
        Wrong argument types, mismatched joint counts, bad name, compensation or nominal.
    """
    model = _check_setup(gains, network, model, compensation, network_optional=False)
    check_c_name("name", name, ConfigError)
    n, cfg = model.n, network.fnn
    q, qdot, qd, qdd, qddd, sigma = (ca.SX.sym(nm, n) for nm in ("q", "qdot", "q_des", "qdot_des", "qddot_des",
                                                                 "sigma"))
    W = ca.SX.sym("W", *cfg.W_shape)
    delta = ca.SX.sym("delta", cfg.n_in, cfg.m)
    rho = ca.SX.sym("rho", cfg.n_in, cfg.m)
    t = fnnsmc_torque_expr(gains, network, q, qdot, qd, qdd, qddd, sigma, W, delta, rho, model=model,
                           compensation=compensation, nominal=nominal, friction_at=friction_at)
    return ca.Function(f"{name}_torque", [q, qdot, qd, qdd, qddd, sigma, W, delta, rho],
                       [t.tau, t.s, t.tau_s, t.f_hat],
                       ["q", "qdot", "q_des", "qdot_des", "qddot_des", "sigma", "W", "delta", "rho"],
                       ["tau", "s", "tau_s", "f_hat"])


def fnnsmc_state_names(n: int, network: FNNSMCNetwork | None) -> list:
    """``sigma[i]``, then ``W[i,k]``, ``delta[i,j]``, ``rho[i,j]`` row-major (no FNN: sigma only), then
    ``tau_prev[i]`` (the previous torque, for the rate limit of the safety layer).

    Parameters
    ----------
    n : int
        Number of joints.
    network : FNNSMCNetwork or None
        The FNN (structure, inputs, initial parameters); None for the FNN-free ablation. (then ``sigma`` and
        ``tau_prev`` only).

    Returns
    -------
    list of str
        ``2 n + n_W + 2 n_in m`` names (``2 n`` without a network), ``n_W`` = the entries of
        ``fnn.W_shape`` (``n N``; ``n m`` for ``"per_joint"``).
    """
    names = [f"sigma[{i}]" for i in range(n)]
    if network is not None:
        cfg = network.fnn
        rows, cols = cfg.W_shape
        names += [f"W[{i},{k}]" for i in range(rows) for k in range(cols)]
        names += [f"delta[{i},{j}]" for i in range(cfg.n_in) for j in range(cfg.m)]
        names += [f"rho[{i},{j}]" for i in range(cfg.n_in) for j in range(cfg.m)]
    return names + [f"tau_prev[{i}]" for i in range(n)]


def fnnsmc_log_names(n: int) -> list:
    """``e[i], s[i], tau_s[i], f_hat[i]`` (i = 0..n-1), then ``V``, ``W_norm`` and ``sat[i]``.

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    list of str
        ``5 n + 2`` names.
    """
    return ([f"e[{i}]" for i in range(n)] + [f"s[{i}]" for i in range(n)] + [f"tau_s[{i}]" for i in range(n)]
            + [f"f_hat[{i}]" for i in range(n)] + ["V", "W_norm"] + [f"sat[{i}]" for i in range(n)])


def _gains_params(gains: FNNSMCGains) -> dict:
    return {k: getattr(gains, k) for k in gains.__dataclass_fields__} | {"eta": gains.eta}


def build_sliding_controller(gains: FNNSMCGains, network: FNNSMCNetwork | None, model: RobotModel | None,
                             name: str, kind: str, compensation: str = "paper", nominal: str = "auto",
                             limits: SafetyLimits | None = None, friction_at="measured") -> Controller:
    """The FNN-SMC step (``network`` given) or its FNN-free ablation (``network=None``).

    Parameters
    ----------
    gains : FNNSMCGains
        Gains and discretisation of (17), (20), (22); their length is the joint count n.
    network : FNNSMCNetwork or None
        The FNN (structure, inputs, initial parameters); None for the FNN-free ablation.
    model : RobotModel or None
        Nominal model (None: ``paper_arm()``).
    name : str
        C-identifier prefix.
    kind : str
        ``Controller.kind`` (``"fnnsmc"`` or ``"smc"``).
    compensation : {"paper", "full"}
        Nominal terms of (17) (module docstring).
    nominal : {"auto", "matrix", "rnea"}
        How they are formed (module docstring).
    limits : SafetyLimits, optional
        Defaults of the safety parameters (None: ``tau_max`` from ``model.tau_max`` when it has
        one, else off; ``sigma_max = tau_max / P``; the rest off).
    friction_at : {"measured", "reference"} or sequence of them
        Where ``F_R`` is evaluated (:data:`FRICTION_AT`; default ``"measured"``, (17) as printed).

    Returns
    -------
    Controller
        State and log as in the module docstring; ``params`` holds every gain field, ``eta``,
        ``model``, ``compensation``, ``nominal="rnea"`` when the recursions are used (absent: the
        matrix form, so the paper preset's parameters are unchanged), ``friction_at`` when it is
        not ``"measured"`` and (with a network) its structure.

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel; ``nominal="rnea"`` without a chain.
    ConfigError
        Wrong argument types, gains or network of another joint count than the model (the message
        names the gains and the joint count), initial parameters outside the projection set, a bad
        ``friction_at``.
    """
    model = _check_setup(gains, network, model, compensation)
    form = resolve_nominal(model, nominal)
    n = model.n
    friction_at = check_friction_at(friction_at, n)
    names = fnnsmc_state_names(n, network)
    sym = step_symbols(n, len(names))
    sigma = sym.state[0:n]
    tau_prev = sym.state[len(names) - n:]
    W = delta = rho = None
    x0 = [np.zeros(n)]
    if network is not None:
        cfg = network.fnn
        lo, hi = gains.delta_box(cfg.n_in)
        d0, r0, w0 = np.array(network.delta0), np.array(network.rho0), network.W0_array()
        if np.any(d0 < lo[:, None]) or np.any(d0 > hi[:, None]):
            raise ConfigError(f"delta0: expected centres inside the box [delta_min, delta_max] = "
                              f"[{lo.tolist()}, {hi.tolist()}], got {d0.tolist()}")
        if np.any(r0 < gains.rho_min):
            raise ConfigError(f"rho0: expected widths >= rho_min = {gains.rho_min}, got {r0.tolist()}")
        if np.linalg.norm(w0) > gains.alpha_w:
            raise ConfigError(f"W0: expected ||W0||_F <= alpha_w = {gains.alpha_w}, got {np.linalg.norm(w0)}")
        rows, cols = cfg.W_shape
        o = n
        W = from_rowmajor(sym.state[o:o + rows * cols], rows, cols)
        o += rows * cols
        delta = from_rowmajor(sym.state[o:o + cfg.n_in * cfg.m], cfg.n_in, cfg.m)
        o += cfg.n_in * cfg.m
        rho = from_rowmajor(sym.state[o:o + cfg.n_in * cfg.m], cfg.n_in, cfg.m)
        x0 += [w0.ravel(), d0.ravel(), r0.ravel()]
    pb = ParamBuilder()
    gv = FNNSMCValues.declare(gains, pb, network is not None)
    terms = fnnsmc_torque_expr(gains, network, sym.q, sym.qdot, sym.q_des, sym.qdot_des, sym.qddot_des, sigma,
                               W, delta, rho, model=model, compensation=compensation, nominal=form, values=gv,
                               friction_at=friction_at)
    sf = declare_safety(pb, limits, n, model_tau_max=model.tau_max, int_gain=gains.P, int_name="sigma_max")
    safe = safety_layer(sf, terms.tau, tau_prev, terms.e, gv.Ts)
    # paused: the adaptive laws' rates gated to 0 (one select per entry, the state kept bit for bit
    # when it is in range; a hold if_else(pause, p, p_next) costs two selects and an add per entry)
    up = fnnsmc_update_expr(gains, network, terms, sigma, W, delta, rho, values=gv, go=ca.logic_not(safe.pause))
    hold = lambda old, new: ca.if_else(safe.pause, old, new)  # noqa: E731 - paused: the state kept
    sigma_next = hold(sigma, clamp(up.sigma_next, -sf.int_max, sf.int_max))   # anti-windup
    ok = ca.logic_and(all_true(ca.fabs(sigma) <= sf.int_max), all_true(is_finite(tau_prev)))
    sigma_proj = clamp(sigma, -sf.int_max, sf.int_max)
    if network is None:
        state_next = ca.vertcat(sigma_next, safe.tau)
        w_norm = ca.SX(0)
        project = ca.vertcat(sigma_proj, tau_prev)
    else:
        state_next = ca.vertcat(sigma_next, rowmajor(up.W_next), rowmajor(up.delta_next), rowmajor(up.rho_next),
                                safe.tau)
        w_norm = ca.sqrt(ca.sumsqr(W))
        lo, hi = (_box(b, network.fnn.n_in) for b in (gv.delta_min, gv.delta_max))
        m = network.fnn.m
        ok = ca.logic_and(ok, pairwise_sumsqr(W) <= gv.alpha_w ** 2 * (1.0 + STATE_CHECK_RTOL))
        ok = ca.logic_and(ok, all_true(ca.vec(delta >= ca.repmat(lo, 1, m))))
        ok = ca.logic_and(ok, all_true(ca.vec(delta <= ca.repmat(hi, 1, m))))
        ok = ca.logic_and(ok, all_true(ca.vec(rho >= gv.rho_min)))
        project = ca.vertcat(sigma_proj, *fnnsmc_project_expr(W, delta, rho, gv, lo, hi, m), tau_prev)
    log = ca.vertcat(terms.e, terms.s, terms.tau_s, terms.f_hat, terms.V, w_norm, safe.sat)
    params = _gains_params(gains) | {"model": model.name, "compensation": compensation}
    if form == "rnea":
        params["nominal"] = form
    if friction_at != "measured":
        params["friction_at"] = friction_at
    if network is not None:
        params |= {"inputs": network.inputs, "m": network.fnn.m, "structure": network.fnn.structure,
                   "N": network.fnn.N, "rule_weights": network.fnn.rule_weights, "delta0": network.delta0,
                   "rho0": network.rho0}
    x0.append(np.zeros(n))                                             # tau_prev
    return make_controller(name, kind, sym, safe.tau, state_next, log, np.concatenate(x0), names,
                           fnnsmc_log_names(n), gains.Ts, params, pb, ok, feedforward=("M_R", "C_R", "G_R", "F_R"),
                           state_project=project, gravity=clamp(model.G(sym.q), -sf.tau_max, sf.tau_max),
                           nominal=model)


def fnnsmc_controller(gains: FNNSMCGains, network: FNNSMCNetwork, model: RobotModel | None = None,
                      name: str = "fnnsmc", compensation: str = "paper", nominal: str = "auto",
                      limits: SafetyLimits | None = None, friction_at="measured") -> Controller:
    """The FNN-SMC of Section III as one discrete step (see the module docstring).

    Parameters
    ----------
    gains : FNNSMCGains
        Gains and discretisation of (17), (20), (22); their length is the joint count n.
    network : FNNSMCNetwork
        The FNN: structure (``fnn``), inputs and initial ``W``, ``delta``, ``rho``.
    model : RobotModel, optional
        Nominal model of (17) (default ``paper_arm()``, the derived arm with sign friction).
    name : str
        C identifier; the step is ``<name>_step``.
    compensation : {"paper", "full"}
        ``"paper"`` (default): (17) as printed.  ``"full"``: ``M_R (qddot_des + Lambda edot) +
        C_R (qdot_des + Lambda e) + G_R + F_R``, the FNN learning only the model mismatch (module
        docstring).
    nominal : {"auto", "matrix", "rnea"}
        ``"matrix"``: ``M_R``, ``C_R`` inlined; ``"rnea"``: recursive Newton-Euler over
        ``model.chain``, no matrix formed (small C for 6-7 joints); ``"auto"`` (default): ``"rnea"``
        for a derived model with a chain and n >= 3 (module docstring).
    limits : SafetyLimits, optional
        Defaults of the safety layer's parameters (None: ``tau_max`` from ``model.tau_max`` when it
        has one, else off; ``sigma_max = tau_max / P``; the rate limit and ``e_max`` off).
    friction_at : {"measured", "reference"} or sequence of them
        Where ``F_R`` is evaluated (:data:`FRICTION_AT`): ``"measured"`` (default, (17) as printed,
        ``F_R(qdot)``), ``"reference"`` (``F_R(qdot_des)``: a feed-forward outside the feedback loop), or
        one per joint.  Recorded as ``params["friction_at"]`` when not ``"measured"``.

    Returns
    -------
    Controller
        ``kind = "fnnsmc"``, state and log as in the module docstring, ``x0`` =
        ``[0, W0, delta0, rho0, 0]``.

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel; ``nominal="rnea"`` for a model without a chain.
    ConfigError
        Mismatched sizes (the message names the gain or the network and the arm's joint count),
        initial parameters outside the projection set, bad name, compensation, nominal or friction_at.
    """
    if network is None:
        raise ConfigError("network: expected an FNNSMCNetwork, got None (use baselines.smc_controller "
                          "for the FNN-free ablation)")
    return build_sliding_controller(gains, network, model, name, "fnnsmc", compensation, nominal, limits,
                                    friction_at=friction_at)
