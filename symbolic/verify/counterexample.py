"""The counterexample search of Theorem 1's final claim, on a real arm (eq. (28)).

:func:`vdot_margin_function` turns the symbolic margin ``Vdot + s^T Kp s`` of
:mod:`symbolic.verify.lyapunov_derivation` into a numeric Function on a robot model (default: the
derived paper arm): the fresh symbols ``||s||``, ``sign(s)``, ``1/Theta``, ... are replaced by
what they stand for, ``M``, ``C``, ``Mdot`` by the arm's.  :func:`search_counterexample` then
looks for a point of the bounded sets of Theorem 1 (:class:`LyapunovBounds`) where the margin
is positive: uniform random samples, then a local maximisation from the best ones with the
shared :func:`symbolic.verify.sampling.refine_starts_batch` and :func:`symbolic.verify.sampling.projected_ascent_batch`
(every trial point projected into the bounded sets).
With the robust term (20) as printed the search finds counterexamples; with the corrected sign
it must find none (:func:`symbolic.verify.lyapunov.check_final_claim`).  :func:`joint_margin_function`
is the margin with per-joint gains (``gamma``, ``Theta``'s and ``k_r`` of
:class:`LyapunovBounds` one per joint, :func:`symbolic.verify.lyapunov_derivation.joint_vdot_margin`),
searched with ``search_counterexample(..., per_joint=True)`` for the chain of
:func:`symbolic.verify.lyapunov_full.lyapunov_full_checks`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from symbolic.errors import (ConfigError, check_instance, check_int, check_model, check_nonnegative, check_positive,
                             check_vector)
from symbolic.control.fnnsmc import FNNSMCGains
from symbolic.verify.lyapunov_derivation import (PARAMS, JointGainSymbols, LyapunovSymbols, check_joint_symbols,
                                                 check_joint_variant, check_symbols, check_variant, joint_gain_symbols,
                                                 joint_vdot_margin, vdot_margin)
from symbolic.paper_data import DE_AMPLITUDE, GAMMA, KP, THETA_DELTA, THETA_RHO, THETA_W
from symbolic.model.robot import RobotModel, paper_arm
from symbolic.verify.sampling import ball, project_ball, projected_ascent_batch, refine_starts_batch

__all__ = ["CEX_MARGIN", "JOINT_FIELDS", "SGN_MODES", "TANH_LAYER", "LyapunovBounds", "SearchResult", "vdot_margin_function",
           "joint_margin_function", "search_counterexample", "point_vector"]

#: A sampled value of ``Vdot + s^T Kp s`` counts as a counterexample only above this [W]: the
#: float64 evaluation of the few hundred operations on O(1..100) numbers errs by < 1e-12.
CEX_MARGIN = 1e-9


# ---------------------------------------------------------------------------------------------
# bounds for the numeric search

#: Switching functions of (20) the search evaluates (:func:`symbolic.control.fnnsmc.sgn_expr`).
SGN_MODES = ("sign", "sat", "tanh")
#: ``max_x x (1 - tanh x)`` (at x = 0.6392...): ``|s| - s tanh(s/phi) <= TANH_LAYER phi``.
TANH_LAYER = 0.2784645427610738

#: LyapunovBounds fields that may be one number for all joints or one per joint.
JOINT_FIELDS = ("gamma", "theta_w", "theta_delta", "theta_rho", "robust_gain")
#: The matching :class:`symbolic.control.fnnsmc.FNNSMCGains` fields.
_GAIN_FIELDS = {"gamma": "gamma", "theta_w": "Theta_w", "theta_delta": "Theta_delta", "theta_rho": "Theta_rho",
                "robust_gain": "robust_gain"}


@dataclass(frozen=True)
class LyapunovBounds:
    """The bounded sets of Theorem 1 and the gains, for the counterexample search.

    Attributes
    ----------
    alpha_w, alpha_delta, alpha_rho : float
        Assumption 1: ``||W*||_F <= alpha_w`` [N m], ``||delta*||_F <= alpha_delta``,
        ``||rho*||_F <= alpha_rho`` [units of the FNN input]; > 0.
    d_e : float
        Property 4, (5): ``||De|| <= d_e`` [N m], >= 0 (default: the paper's ``0.5 sqrt 2``).
    xi_0 : float
        (11): ``||xi|| <= xi_0`` [N m], >= 0.
    gamma, theta_w, theta_delta, theta_rho : float or tuple of float, shape (n,)
        (20), (22) gains, > 0 (default: the paper's 0.001 and 10): one number for all joints (the
        paper's chain) or one per joint (the per-joint chain,
        :func:`symbolic.verify.lyapunov_full.lyapunov_full_checks`; the paper's chain refuses them).
    Kp, P : tuple of float, shape (n,)
        Diagonal gains of (17) (they do not enter ``Vdot + s^T Kp s``), ``Kp > 0``, ``P >= 0``; the
        length of ``Kp`` is the joint count ``n``.
    eps : float
        ``||s||_eps`` regularisation of the ``"eps"`` variant [rad/s], > 0.
    s_max : float
        Radius of the ball of ``s`` searched [rad/s], > 0 (``Vdot + s^T Kp s`` is positively
        homogeneous of degree 1 in ``s`` for the exact-norm variants).
    hat_factor : float
        The estimates are searched in the balls ``||x-hat||_F <= hat_factor * alpha_x``, > 0.
    qdot_max : float
        Joint velocities searched in ``[-qdot_max, qdot_max]`` [rad/s], > 0 (angles: a full turn).
    robust_gain : None, float or tuple of float, shape (n,)
        The gain ``k_r`` of ``s/||s||`` in (20) [N m], >= 0; None (default): ``gamma eta`` (eq. 20,
        per joint when ``gamma`` is), the only value the paper's chain takes.
    switching_gain : None, float or tuple of float, shape (n,)
        The switching gain ``Ks`` of (20) under test [N m], >= 0 (one number or one per joint).
        None (default): the theorem's hypothesis ``Ks = d_e + xi_0`` (the paper's definition below
        (20)): the chain is then checked *as a proof* under its hypothesis, and whether given gains
        meet it is a check of its own (``printed_eq:Ks_bound``).  :meth:`from_gains` gives the
        gains' own ``Ks``, so that a ``Ks`` too small makes the final claims fail.
    phi : None or float
        Boundary layer of ``sgn = sat(s/phi)`` or ``tanh(s/phi)`` in (20) [rad/s], > 0; None
        (default): ``sign(s)``.
    sgn : {"sign", "sat", "tanh"}
        The switching function of (20) (:func:`symbolic.control.fnnsmc.sgn_expr`); ``phi`` is given
        exactly when it is not ``"sign"``.
    robust_term : {"corrected", "printed"}
        The sign of ``k_r s/||s||`` in (20): ``+`` (corrected) or ``-`` as printed; the per-joint
        margin then takes ``-k_r`` (:meth:`robust_gains` is signed), so the gain condition and the
        search see the law the controller runs.  The paper's own chain takes the sign as its variant.

    The defaults for ``alpha_*``, ``xi_0`` and ``eps`` are assumptions of this check (the paper
    gives none); the claims are for any positive bounds.
    """

    alpha_w: float = 2.0
    alpha_delta: float = 1.0
    alpha_rho: float = 1.0
    d_e: float = math.hypot(*DE_AMPLITUDE)
    xi_0: float = 0.1
    gamma: float = GAMMA
    theta_w: float = THETA_W
    theta_delta: float = THETA_DELTA
    theta_rho: float = THETA_RHO
    Kp: tuple = KP
    P: tuple = (1.0, 1.0)
    eps: float = 1e-3
    s_max: float = 1.0
    hat_factor: float = 2.0
    qdot_max: float = 2.0
    robust_gain: object = None
    switching_gain: object = None
    phi: object = None
    sgn: str = "sign"
    robust_term: str = "corrected"

    def __post_init__(self):
        for name in ("alpha_w", "alpha_delta", "alpha_rho", "eps", "s_max", "hat_factor", "qdot_max"):
            v = check_positive(name, getattr(self, name), ConfigError)
            if v.ndim != 0:
                raise ConfigError(f"{name}: expected a scalar, got shape {v.shape}")
            object.__setattr__(self, name, float(v))
        for name in ("d_e", "xi_0"):
            v = check_nonnegative(name, getattr(self, name), ConfigError)
            if v.ndim != 0:
                raise ConfigError(f"{name}: expected a scalar, got shape {v.shape}")
            object.__setattr__(self, name, float(v))
        kp = check_vector("Kp", self.Kp, None, ConfigError)
        if kp.size == 0:
            raise ConfigError("Kp: expected one gain per joint (at least one), got an empty sequence")
        n = kp.size
        for name, check in (("Kp", check_positive), ("P", check_nonnegative)):
            v = check_vector(name, getattr(self, name), n, ConfigError)
            check(name, v, ConfigError)
            object.__setattr__(self, name, tuple(map(float, v)))
        for name in JOINT_FIELDS:
            value = getattr(self, name)
            if value is None and name == "robust_gain":
                continue
            check = check_nonnegative if name == "robust_gain" else check_positive
            v = check(name, value, ConfigError)
            if v.ndim == 0:
                object.__setattr__(self, name, float(v))
            elif v.ndim == 1 and v.size == n:
                object.__setattr__(self, name, tuple(map(float, v)))
            else:
                raise ConfigError(f"{name}: expected a scalar or {n} entries (one per joint, n = len(Kp)), "
                                  f"got shape {v.shape}")
        if self.switching_gain is not None:
            v = check_nonnegative("switching_gain", self.switching_gain, ConfigError)
            if v.ndim == 0:
                object.__setattr__(self, "switching_gain", float(v))
            elif v.ndim == 1 and v.size == n:
                object.__setattr__(self, "switching_gain", tuple(map(float, v)))
            else:
                raise ConfigError(f"switching_gain: expected a scalar or {n} entries (one per joint, n = len(Kp)), "
                                  f"got shape {v.shape}")
        if self.robust_term not in ("corrected", "printed"):
            raise ConfigError(f"robust_term: expected one of corrected, printed, got {self.robust_term!r}")
        if self.sgn not in SGN_MODES:
            raise ConfigError(f"sgn: expected one of {', '.join(SGN_MODES)}, got {self.sgn!r}")
        if (self.phi is None) != (self.sgn == "sign"):
            raise ConfigError(f"phi: expected a boundary layer exactly when sgn is not 'sign' (sgn = {self.sgn!r}), "
                              f"got {self.phi!r}")
        if self.phi is not None:
            v = check_positive("phi", self.phi, ConfigError)
            if v.ndim != 0:
                raise ConfigError(f"phi: expected a scalar, got shape {v.shape}")
            object.__setattr__(self, "phi", float(v))

    @property
    def n(self) -> int:
        """Joint count (the length of ``Kp``)."""
        return len(self.Kp)

    @property
    def Ks(self):
        """The switching gain ``Ks`` [N m]: ``switching_gain`` as given, or ``d_e + xi_0`` (the theorem's) when None."""
        return self.d_e + self.xi_0 if self.switching_gain is None else self.switching_gain

    def switching_gains(self) -> np.ndarray:
        """``Ks`` per joint [N m] (:attr:`Ks` broadcast).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The switching gain of each joint [N m].
        """
        return np.broadcast_to(np.asarray(self.Ks, float), (self.n,)).copy()

    @property
    def Ks_min(self) -> float:
        """``min_j Ks_j`` [N m]."""
        return float(np.min(self.switching_gains()))

    @property
    def Ks_required(self) -> float:
        """``d_e + xi_0`` [N m]: what (26)-(27) need of every ``Ks_j``."""
        return self.d_e + self.xi_0

    @property
    def Ks_condition(self) -> bool:
        """``min(Ks) >= d_e + xi_0`` (always true for ``switching_gain=None``, the theorem's ``Ks``)."""
        return self.switching_gain is None or self.Ks_min >= self.Ks_required * (1 - 1e-12)

    @property
    def boundary_layer_allowance(self) -> float:
        """``c phi sum_j Ks_j`` [W]: what ``sat``/``tanh(s/phi)`` in place of ``sign(s)`` may add to Vdot.

        ``sup_s (|s| - s sat(s/phi)) = phi/4`` (for ``|s| < phi`` it is ``|s| - s^2/phi = phi/4 -
        (|s| - phi/2)^2/phi``, zero beyond), ``sup_s (|s| - s tanh(s/phi)) = c_tanh phi`` with
        :data:`TANH_LAYER` ``= max_x x (1 - tanh x)``; 0 with ``sign``.
        """
        if self.phi is None:
            return 0.0
        c = 0.25 if self.sgn == "sat" else TANH_LAYER
        return float(np.sum(self.switching_gains())) * self.phi * c

    @property
    def eta(self) -> float:
        """``eta_alpha`` of (20)."""
        return (self.alpha_w ** 2 + self.alpha_delta ** 2 + self.alpha_rho ** 2) / 4.0

    @property
    def per_joint_fields(self) -> list:
        """The fields of :data:`JOINT_FIELDS` given per joint, or ``robust_gain`` given at all.

        These are what the paper's chain (one ``gamma``, ``Theta``'s multiple of the identity and
        ``k_r = gamma eta``) cannot take.
        """
        out = [k for k in JOINT_FIELDS if isinstance(getattr(self, k), tuple)
               or (k == "robust_gain" and self.robust_gain is not None)]
        if self.robust_term != "corrected":
            out.append("robust_term")
        if isinstance(self.switching_gain, tuple) and len(set(self.switching_gain)) > 1:
            out.append("switching_gain")
        return out

    def joint_vector(self, name: str) -> np.ndarray:
        """A field of :data:`JOINT_FIELDS` as one value per joint (``robust_gain``: :meth:`robust_gains`).

        Parameters
        ----------
        name : str
            One of :data:`JOINT_FIELDS`.

        Returns
        -------
        numpy.ndarray, shape (n,)
            The field's value for each joint (a scalar repeated n times).

        Raises
        ------
        ConfigError
            ``name`` is not one of :data:`JOINT_FIELDS`.
        """
        if name not in JOINT_FIELDS:
            raise ConfigError(f"name: expected one of {', '.join(JOINT_FIELDS)}, got {name!r}")
        if name == "robust_gain":
            return self.robust_gains()
        return np.broadcast_to(np.asarray(getattr(self, name), float), (self.n,)).copy()

    def robust_gains(self) -> np.ndarray:
        """The effective ``k_r`` per joint: ``robust_gain`` broadcast, or ``gamma_j eta`` when it is None [N m].

        Negated for ``robust_term="printed"`` (the printed sign of (20)).

        Returns
        -------
        numpy.ndarray, shape (n,)
            ``k_r`` of each joint [N m].
        """
        sign = -1.0 if self.robust_term == "printed" else 1.0
        if self.robust_gain is None:
            return sign * self.joint_vector("gamma") * self.eta
        return sign * np.broadcast_to(np.asarray(self.robust_gain, float), (self.n,)).copy()

    @property
    def gamma_max(self) -> float:
        """``max_j gamma_j``."""
        return float(np.max(self.joint_vector("gamma")))

    @property
    def k_min(self) -> float:
        """``min_j k_r,j`` [N m]."""
        return float(np.min(self.robust_gains()))

    @property
    def gain_condition(self) -> bool:
        """``min(k_r) >= max(gamma) eta``: what the per-joint chain needs of the robust gains (always
        true for one ``gamma`` and ``k_r = gamma eta``)."""
        return self.k_min >= self.gamma_max * self.eta * (1 - 1e-12)

    def require_scalar(self, what: str = "the paper's chain (20)-(28)") -> "LyapunovBounds":
        """``self`` when every gain of :data:`JOINT_FIELDS` is one number and ``robust_gain`` is None.

        Parameters
        ----------
        what : str
            What needs scalar gains (for the message).

        Returns
        -------
        LyapunovBounds
            ``self``, unchanged.

        Raises
        ------
        ConfigError
            Naming the first per-joint gain, e.g. ``"gamma: <what> takes one value for all joints
            (Theta_x = Theta I, k_r = gamma eta), got (0.001, 0.002); per-joint gains are checked by
            symbolic.verify.lyapunov.lyapunov_full_checks"``.
        """
        bad = self.per_joint_fields
        if bad:
            name = bad[0]
            raise ConfigError(f"{name}: {what} takes one value for all joints (Theta_x = Theta I, k_r = gamma eta), "
                              f"got {getattr(self, name)!r}; per-joint gains are checked by "
                              "symbolic.verify.lyapunov.lyapunov_full_checks")
        return self

    @classmethod
    def from_gains(cls, gains, d_e: float | None = None, xi_0: float = 0.1, **overrides) -> "LyapunovBounds":
        """The bounds of a :class:`symbolic.control.fnnsmc.FNNSMCGains`.

        ``alpha_*``, ``gamma``, ``Theta_*``, ``robust_gain`` (scalars or per joint), ``Kp``, ``P``,
        ``eps``, the switching gain ``Ks`` (``switching_gain``) and, for ``sgn="sat"``, ``phi``
        come from ``gains``: every quantity of the controller under test.  ``d_e`` (default: the
        paper's ``0.5 sqrt 2``) and ``xi_0`` are the theorem's bounds.  To check the chain as a
        proof under the theorem's hypothesis ``Ks = d_e + xi_0`` instead (the paper's reproduction
        does, and reports the paper's own ``Ks`` in ``printed_eq:Ks_bound``), pass
        ``switching_gain=None`` (and ``phi=None``) explicitly.

        Parameters
        ----------
        gains : symbolic.control.fnnsmc.FNNSMCGains
            Controller gains.
        d_e : float, optional
            Disturbance bound (5) [N m] (default: the paper's ``0.5 sqrt 2``).
        xi_0 : float
            Approximation-error bound (11) [N m].
        **overrides
            Further :class:`LyapunovBounds` fields, taking precedence over the values from ``gains``.

        Returns
        -------
        LyapunovBounds
            The bounds of the controller under test (validated).

        Raises
        ------
        ConfigError
            ``gains`` is not an FNNSMCGains, or a resulting field fails validation.
        """
        check_instance("gains", gains, FNNSMCGains, what="a symbolic.control.fnnsmc.FNNSMCGains")
        fields = dict(alpha_w=gains.alpha_w, alpha_delta=gains.alpha_delta, alpha_rho=gains.alpha_rho,
                      gamma=gains.gamma, theta_w=gains.Theta_w, theta_delta=gains.Theta_delta,
                      theta_rho=gains.Theta_rho, Kp=gains.Kp, P=gains.P,
                      eps=gains.eps, xi_0=xi_0, switching_gain=gains.Ks,
                      phi=None if gains.sgn == "sign" else gains.phi, sgn=gains.sgn, robust_term=gains.robust_term)
        if gains.robust_gain is not None:
            fields["robust_gain"] = gains.robust_gain
        if d_e is not None:
            fields["d_e"] = d_e
        return cls(**(fields | overrides))

    def to_dict(self) -> dict:
        """The fields and ``Ks`` as plain JSON-serialisable values.

        Returns
        -------
        dict
            Every field (tuples as lists; ``robust_gain`` only when it is given) plus ``"Ks"``.
        """
        Ks = list(self.Ks) if isinstance(self.Ks, tuple) else self.Ks
        return ({k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()
                 if not ((k in ("robust_gain", "switching_gain", "phi") and v is None) or (k == "sgn" and v == "sign")
                     or (k == "robust_term" and v == "corrected"))}
                | {"Ks": Ks})

    def param_vector(self) -> np.ndarray:
        """The ``p`` input of :func:`vdot_margin_function` (the paper's chain: scalar gains only).

        Returns
        -------
        numpy.ndarray, shape (12 + 2 n,)
            ``[gamma, Theta_w, Theta_delta, Theta_rho, alpha_w, alpha_delta, alpha_rho, d_e, xi_0,
            Kp (n), P (n), eps, Ks, phi]`` (``phi`` 1 when ``sgn = sign``: unused).

        Raises
        ------
        ConfigError
            A per-joint gain (:meth:`require_scalar`).
        """
        self.require_scalar()
        return np.array([self.gamma, self.theta_w, self.theta_delta, self.theta_rho, self.alpha_w, self.alpha_delta,
                         self.alpha_rho, self.d_e, self.xi_0, *self.Kp, *self.P, self.eps, self.Ks_min,
                         1.0 if self.phi is None else self.phi], float)

    def joint_param_vector(self) -> np.ndarray:
        """The ``p`` input of :func:`joint_margin_function` (scalars broadcast to every joint).

        Returns
        -------
        numpy.ndarray, shape (7 + 8 n,)
            ``[gamma (n), Theta_w (n), Theta_delta (n), Theta_rho (n), alpha_w, alpha_delta,
            alpha_rho, d_e, xi_0, Kp (n), P (n), eps, k_r (n), Ks (n), phi]`` (``phi`` 1 when
            ``sgn = sign``: unused).
        """
        jv = self.joint_vector
        return np.concatenate([jv("gamma"), jv("theta_w"), jv("theta_delta"), jv("theta_rho"),
                               [self.alpha_w, self.alpha_delta, self.alpha_rho, self.d_e, self.xi_0],
                               self.Kp, self.P, [self.eps], self.robust_gains(), self.switching_gains(),
                               [1.0 if self.phi is None else self.phi]]).astype(float)


# ---------------------------------------------------------------------------------------------
# the margin on a real arm

_BLOCKS = ("q", "qdot", "s", "sigma", "W_hat", "W_star", "delta_hat", "delta_star", "rho_hat", "rho_star", "r",
           "De", "xi")


def _layout(sym: LyapunovSymbols) -> dict:
    n, N = sym.n, sym.n_rules
    sizes = {"q": n, "qdot": n, "s": n, "sigma": n, "r": N, "De": n, "xi": n}
    for k in PARAMS:
        rows, cols = sym.shapes[k]
        sizes[f"{k}_hat"] = sizes[f"{k}_star"] = rows * cols
    out, off = {}, 0
    for b in _BLOCKS:
        out[b] = slice(off, off + sizes[b])
        off += sizes[b]
    return out


def _arm_blocks(sym: LyapunovSymbols, model: RobotModel) -> tuple:
    """The ``z`` symbol, its blocks and the arm's ``M``, ``C``, ``Mdot`` at ``z``'s ``q``, ``qdot``."""
    lay = _layout(sym)
    nz = max(sl.stop for sl in lay.values())
    z = ca.SX.sym("z", nz)
    blk = {b: z[lay[b]] for b in _BLOCKS}
    q, qd = blk["q"], blk["qdot"]
    arm = {key: ca.substitute(expr, ca.vertcat(model.q, model.qdot), ca.vertcat(q, qd))
           for key, expr in (("M", model.M_expr), ("C", model.C_expr), ("Mdot", model.Mdot_expr))}
    return z, blk, arm


def _common_substitutions(sym: LyapunovSymbols, blk: dict, arm: dict, al: dict, kp, pp, eps, put, phi=None,
                          sgn: str = "sign") -> tuple:
    """``put`` the substitutions shared by both margins (state, norms, arm, ``alpha``, ``Kp``, ``P``, ``sdot``).

    The symbol ``sgn`` becomes ``sign(s)``, ``sat(s/phi)`` or ``tanh(s/phi)`` (``sgn``, ``phi`` a symbol).

    Returns ``(||s||, ||s||_eps)``.
    """
    n = sym.n
    s = blk["s"]
    M, C, Md = arm["M"], arm["C"], arm["Mdot"]
    ns = ca.norm_2(s)
    ne = ca.sqrt(ca.dot(s, s) + eps ** 2)
    put(sym.s, s)
    put(sym.sigma, blk["sigma"])
    for k in PARAMS:
        rows, cols = sym.shapes[k]
        put(sym.hat[k], ca.reshape(blk[f"{k}_hat"], rows, cols))
        put(sym.star[k], ca.reshape(blk[f"{k}_star"], rows, cols))
        put(sym.alpha[k], al[k])
    put(sym.r, ca.reshape(blk["r"], *sym.r.shape))
    put(sym.De, blk["De"])
    put(sym.xi, blk["xi"])
    put(sym.s_norm, ns)
    put(sym.s_norm_inv, 1 / ns)
    put(sym.s_norm_eps, ne)
    put(sym.s_norm_eps_inv, 1 / ne)
    put(sym.eps, eps)
    put(sym.sgn, {"sign": lambda: ca.sign(s), "sat": lambda: ca.fmin(1, ca.fmax(-1, s / phi)),
                  "tanh": lambda: ca.tanh(s / phi)}[sgn]())
    put(sym.m_vec, ca.vertcat(*[M[i, j] for i in range(n) for j in range(i, n)]))
    put(sym.mdot_vec, ca.vertcat(*[Md[i, j] for i in range(n) for j in range(i, n)]))
    put(sym.C, C)
    put(ca.diag(sym.Kp), kp)
    put(sym.P_vec, ca.vertcat(*[(pp[i] if i == j else 0) for i in range(n) for j in range(i, n)]))
    put(sym.sdot, ca.SX.zeros(n, 1))      # the margin is free of sdot (check_vdot)
    return ns, ne


def _margin(name: str, T: ca.SX, z: ca.SX, p: ca.SX, old: list, new: list) -> ca.Function:
    """``T`` with ``old`` replaced by ``new`` as the Function ``name(z, p) -> margin``."""
    Tn = ca.substitute([T], [ca.vertcat(*old)], [ca.vertcat(*new)])[0]
    left = [v.name() for v in ca.symvar(Tn) if v.name() not in ("z", "p") and not v.name().startswith(("z_", "p_"))]
    if left:
        raise ConfigError(f"internal: symbols left in the margin: {left}")
    return ca.Function(name, [z, p], [Tn], ["z", "p"], ["margin"])


def _collector() -> tuple:
    old, new = [], []

    def put(a, b):
        old.append(ca.vec(ca.SX(a)))
        new.append(ca.vec(ca.SX(b)))

    return old, new, put


def vdot_margin_function(variant: str = "corrected", *, model: RobotModel | None = None,
                         sym: LyapunovSymbols | None = None, sgn: str = "sign") -> ca.Function:
    """``Vdot + s^T Kp s`` of the symbolic derivation as a numeric Function on a real model.

    The fresh symbols are replaced by what they stand for: ``||s||``, ``1/||s||`` (or the
    ``eps`` versions), ``sign(s)``, ``1/Theta``, ``Ks = d_e + xi_0``; ``M``, ``C``, ``Mdot`` by the
    model's ``M(q)``, ``C(q, qdot)``, ``Mdot(q, qdot)`` (default: the derived paper arm).

    Parameters
    ----------
    variant : {"printed", "corrected", "eps"}
        Robust term (20) and norm in (22).
    model : RobotModel, optional
        The arm supplying ``M``, ``C``, ``Mdot`` (default :func:`symbolic.model.robot.paper_arm`), with
        ``sym.n`` joints.
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).
    sgn : {"sign", "sat", "tanh"}
        The switching function (``phi`` from ``p``).

    Returns
    -------
    casadi.Function
        ``lyapunov_<variant>_margin(z, p) -> margin``; ``z`` stacks the blocks ``q, qdot, s, sigma,
        W_hat, W_star, delta_hat, delta_star, rho_hat, rho_star, r, De, xi`` (matrices
        column-major), ``p`` as :meth:`LyapunovBounds.param_vector`.

    Raises
    ------
    ConfigError
        ``variant`` unknown or ``sym`` not a LyapunovSymbols.
    ModelError
        ``model`` is not a RobotModel with ``sym.n`` joints.
    """
    check_variant(variant)
    sym = check_symbols(sym)
    model = paper_arm() if model is None else check_model("model", model, n=sym.n)
    n = sym.n
    z, blk, arm = _arm_blocks(sym, model)
    p = ca.SX.sym("p", 12 + 2 * n)
    gamma, th = p[0], {"W": p[1], "delta": p[2], "rho": p[3]}
    al = {"W": p[4], "delta": p[5], "rho": p[6]}
    kp, pp, eps = p[9:9 + n], p[9 + n:9 + 2 * n], p[9 + 2 * n]
    Ks, phi = p[10 + 2 * n], p[11 + 2 * n]
    old, new, put = _collector()
    _common_substitutions(sym, blk, arm, al, kp, pp, eps, put, phi, sgn)
    for k in PARAMS:
        put(sym.theta[k], th[k])
        put(sym.theta_inv[k], 1 / th[k])
    put(sym.Ks, Ks)
    put(sym.gamma, gamma)
    return _margin(f"lyapunov_{variant}_margin", vdot_margin(sym, variant), z, p, old, new)


def joint_margin_function(variant: str = "corrected", *, model: RobotModel | None = None,
                          jsym: JointGainSymbols | None = None, sgn: str = "sign") -> ca.Function:
    """``Vdot + s^T Kp s`` with per-joint gains (:func:`joint_vdot_margin`) as a numeric Function on a real model.

    As :func:`vdot_margin_function`, with ``Theta_{x,j}``, ``1/Theta_{x,j}``, ``gamma_j``,
    ``k_r,j`` and ``Ks_j`` from ``p`` (:meth:`LyapunovBounds.joint_param_vector`: the gains under test).

    Parameters
    ----------
    variant : {"corrected", "eps"}
        Norm in (20) and (22).
    model : RobotModel, optional
        The arm (default :func:`symbolic.model.robot.paper_arm`) with ``jsym.n`` joints.
    jsym : JointGainSymbols, optional
        The per-joint symbols (default: fresh :func:`joint_gain_symbols`).
    sgn : {"sign", "sat", "tanh"}
        The switching function (``phi`` from ``p``).

    Returns
    -------
    casadi.Function
        ``lyapunov_joint_<variant>_margin(z, p) -> margin``; ``z`` as in
        :func:`vdot_margin_function`, ``p`` as :meth:`LyapunovBounds.joint_param_vector`.

    Raises
    ------
    ConfigError
        ``variant`` not one of :data:`JOINT_VARIANTS`, ``jsym`` not a JointGainSymbols.
    ModelError
        ``model`` is not a RobotModel with ``jsym.n`` joints.
    """
    check_joint_variant(variant)
    jsym = check_joint_symbols(jsym)
    sym = jsym.base
    model = paper_arm() if model is None else check_model("model", model, n=sym.n)
    n = sym.n
    z, blk, arm = _arm_blocks(sym, model)
    p = ca.SX.sym("p", 7 + 8 * n)
    gamma = p[0:n]
    th = {"W": p[n:2 * n], "delta": p[2 * n:3 * n], "rho": p[3 * n:4 * n]}
    o = 4 * n
    al = {"W": p[o], "delta": p[o + 1], "rho": p[o + 2]}
    kp, pp, eps, k_r = p[o + 5:o + 5 + n], p[o + 5 + n:o + 5 + 2 * n], p[o + 5 + 2 * n], p[o + 6 + 2 * n:o + 6 + 3 * n]
    Ks, phi = p[o + 6 + 3 * n:o + 6 + 4 * n], p[o + 6 + 4 * n]
    old, new, put = _collector()
    _common_substitutions(sym, blk, arm, al, kp, pp, eps, put, phi, sgn)
    for k in PARAMS:
        put(jsym.theta[k], th[k])
        put(jsym.theta_inv[k], 1 / th[k])
    put(jsym.gamma, gamma)
    put(jsym.k_r, k_r)
    put(jsym.Ks, Ks)
    return _margin(f"lyapunov_joint_{variant}_margin", joint_vdot_margin(jsym, variant), z, p, old, new)


@dataclass(frozen=True)
class SearchResult:
    """Outcome of :func:`search_counterexample`.

    Attributes
    ----------
    variant : str
    max_margin : float
        Largest ``Vdot + s^T Kp s`` found [W].
    point : dict
        The maximiser, block by block (``q``, ``qdot``, ``s``, ``sigma``, ``W_hat`` (n x N),
        ``W_star``, ``delta_hat``, ``delta_star``, ``rho_hat``, ``rho_star`` (n_in x m), ``r``,
        ``De``, ``xi``) as nested lists.
    random_samples, ascent_evaluations : int
        Points drawn uniformly in the bounded sets, and margin and gradient evaluations spent in
        the ascent (summed over the starts).
    bounds : LyapunovBounds
    """

    variant: str
    max_margin: float
    point: dict
    random_samples: int
    ascent_evaluations: int
    bounds: LyapunovBounds

    @property
    def samples(self) -> int:
        """Total number of margin evaluations of the search.

        Returns
        -------
        int
            ``random_samples + ascent_evaluations``.
        """
        return self.random_samples + self.ascent_evaluations


# ---------------------------------------------------------------------------------------------
# the search

class _SearchSpace:
    """The bounded sets of Theorem 1 in the ``z`` layout: random points, step scales, projection.

    ``||s|| = s_max`` for the exact-norm variants (the margin is positively homogeneous of
    degree 1 in ``s``: every term has one factor ``s`` or ``||s||``, the quadratic
    ``1/2 s^T (Mdot - 2C) s`` vanishes, so its sign is decided on the sphere), ``s_min <= ||s|| <=
    s_max`` with ``s_min = 1e-6 s_max`` for ``"eps"`` (its remainder peaks near ``s = 0``);
    ``||x*||_F <= alpha_x``, ``||x-hat||_F <= hat_factor alpha_x``, ``||De|| <= d_e``,
    ``||xi|| <= xi_0``; ``r in [0, 1]^N``, ``|qdot_i| <= qdot_max``, ``|sigma_i| <= 1``; ``q`` free.
    """

    def __init__(self, variant: str, bounds: LyapunovBounds, sym: LyapunovSymbols):
        self.variant, self.bounds, self.sym = variant, bounds, sym
        self.lay = _layout(sym)
        self.nz = max(sl.stop for sl in self.lay.values())
        self.radius = {"s": bounds.s_max, "De": bounds.d_e, "xi": bounds.xi_0}
        al = {"W": bounds.alpha_w, "delta": bounds.alpha_delta, "rho": bounds.alpha_rho}
        for k in PARAMS:
            self.radius[f"{k}_star"] = al[k]
            self.radius[f"{k}_hat"] = bounds.hat_factor * al[k]
        # the sphere suffices where the margin is positively homogeneous in s (exact norm, sign);
        # ||s||_eps and sat(s/phi) are not: search the ball down to 1e-6 s_max
        self.sphere = variant != "eps" and bounds.phi is None
        self.s_min = bounds.s_max if self.sphere else 1e-6 * bounds.s_max
        self.box = {"qdot": (-bounds.qdot_max, bounds.qdot_max), "sigma": (-1.0, 1.0), "r": (0.0, 1.0)}

    def sample(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` uniform random points of the sets, shape (nz, count)."""
        lay, sym = self.lay, self.sym
        Z = np.zeros((self.nz, count))
        Z[lay["q"]] = rng.uniform(-np.pi, np.pi, (sym.n, count))
        Z[lay["qdot"]] = rng.uniform(*self.box["qdot"], (sym.n, count))
        Z[lay["sigma"]] = rng.uniform(*self.box["sigma"], (sym.n, count))
        Z[lay["r"]] = rng.uniform(*self.box["r"], (sym.n_rules, count))
        for b, rad in self.radius.items():
            sl = lay[b]
            Z[sl] = ball(rng, sl.stop - sl.start, count, rad)
        ns = np.linalg.norm(Z[lay["s"]], axis=0)
        if self.sphere:
            Z[lay["s"]] *= self.s_min / ns
        else:
            Z[lay["s"]] *= np.maximum(1.0, self.s_min / np.maximum(ns, 1e-300))
        return Z

    def scale(self) -> dict:
        """Size of each block's set: the ball radii, a half turn for ``q``, the box half-widths."""
        out = {b: self.radius.get(b, 1.0) for b in _BLOCKS}
        out.update(q=np.pi, qdot=self.bounds.qdot_max, r=1.0, sigma=1.0)
        return out

    def project(self, x: np.ndarray) -> np.ndarray:
        """The nearest point of the sets, block by block."""
        x = x.copy()
        lay = self.lay
        for b, rad in self.radius.items():
            x[lay[b]] = project_ball(x[lay[b]], rad)
        sv = x[lay["s"]]
        nsv = math.sqrt(sv.dot(sv))  # = numpy.linalg.norm(sv), without its overhead
        if nsv < self.s_min or (self.sphere and nsv != self.s_min):
            x[lay["s"]] = sv * (self.s_min / nsv) if nsv > 0 else np.r_[self.s_min, np.zeros(self.sym.n - 1)]
        for b, (lo, hi) in self.box.items():
            sl = lay[b]
            x[sl] = np.minimum(np.maximum(x[sl], lo), hi)  # = numpy.clip for the finite points searched
        return x

    def unpack(self, x: np.ndarray) -> dict:
        """The blocks of ``z`` as nested lists, matrices in their natural shape."""
        point = {}
        for b in _BLOCKS:
            v = x[self.lay[b]]
            key = b.replace("_hat", "").replace("_star", "")
            if key in PARAMS or (key == "r" and self.sym.structure == "per_joint"):
                rows, cols = self.sym.shapes[key]
                v = v.reshape(cols, rows).T       # z stores matrices column-major
            point[b] = v.tolist()
        return point


def search_counterexample(variant: str, bounds: LyapunovBounds | None = None, samples: int = 4000, *,
                          starts: int = 4, iterations: int = 200, seed: int = 0,
                          model: RobotModel | None = None, sym: LyapunovSymbols | None = None,
                          per_joint: bool = False, jsym: JointGainSymbols | None = None) -> SearchResult:
    """Search the bounded sets of Theorem 1 for a point with ``Vdot + s^T Kp s > 0``.

    ``samples`` points are drawn uniformly: ``||s|| = s_max`` (``||s|| <= s_max`` for ``"eps"``),
    ``||x*||_F <= alpha_x``, ``||x-hat||_F <= hat_factor alpha_x``, ``||De|| <= d_e``,
    ``||xi|| <= xi_0``, ``r in [0, 1]^N``, ``q`` a full turn, ``|qdot_i| <= qdot_max``,
    ``|sigma_i| <= 1``.  From the ``starts`` best ones (:func:`symbolic.verify.sampling.refine_starts_batch`)
    :func:`symbolic.verify.sampling.projected_ascent_batch` runs for at most ``iterations`` sweeps: each sweep
    takes one gradient and tries a step along it block by block (``s``, ``W_hat``, ``De``, ...),
    each block with its own step length (x1.5 on success, x0.5 on failure; a step is kept only if
    it raises the margin), every trial point projected into the sets.  (Not Ipopt, as the
    smooth property checks use: the margin has the kinks ``sign(s)`` and saddles at
    ``x~ = x* = 0``, where a quasi-Newton method stalls below the supremum.)  The margin is
    evaluated by :func:`vdot_margin_function` on ``model`` (default: the derived paper arm), or
    with ``per_joint=True`` by :func:`joint_margin_function` (per-joint ``gamma``, ``Theta``'s,
    ``k_r`` of ``bounds``, scalars broadcast).

    Parameters
    ----------
    variant : {"printed", "corrected", "eps"}
        Robust term (20) and norm in (22) (per joint: ``"corrected"`` or ``"eps"``).
    bounds : LyapunovBounds, optional
        The bounded sets and gains (default ``LyapunovBounds()``), for ``sym.n`` joints; one value
        of each gain for all joints unless ``per_joint``.
    samples : int
        Uniform random points, >= 1.
    starts : int
        Best points the ascent starts from, >= 1.
    iterations : int
        Largest number of ascent sweeps per start, >= 0.
    seed : int
        Seed of the random points.
    model : RobotModel, optional
        The arm (default :func:`symbolic.model.robot.paper_arm`).
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`; ``jsym.base`` when
        ``jsym`` is given).
    per_joint : bool
        Search the margin of the per-joint chain (:func:`joint_margin_function`).
    jsym : JointGainSymbols, optional
        Its symbols (default: :func:`joint_gain_symbols` of ``sym``); implies ``per_joint``.

    Returns
    -------
    SearchResult
        The largest margin found [W], the maximiser and the search's counts.

    Raises
    ------
    ConfigError
        ``variant`` unknown, ``bounds`` not a LyapunovBounds (or with per-joint gains without
        ``per_joint``, naming the gain; or for another joint count than ``sym.n``),
        ``samples``/``starts``/``iterations`` not integers in range, or ``sym``/``jsym`` of the
        wrong type.
    ModelError
        ``model`` is not a RobotModel with ``sym.n`` joints.
    """
    per_joint = bool(per_joint) or jsym is not None
    (check_joint_variant if per_joint else check_variant)(variant)
    bounds = LyapunovBounds() if bounds is None else check_instance("bounds", bounds, LyapunovBounds)
    samples = check_int("samples", samples, 1)
    starts = check_int("starts", starts, 1)
    iterations = check_int("iterations", iterations, 0)
    if per_joint:
        jsym = joint_gain_symbols(sym) if jsym is None else check_joint_symbols(jsym)
        sym = jsym.base
    else:
        sym = check_symbols(sym)
        bounds.require_scalar()
    if bounds.n != sym.n:
        raise ConfigError(f"bounds: expected gains for {sym.n} joints (the proof's n), got Kp with {bounds.n}")
    if per_joint:
        f = joint_margin_function(variant, model=model, jsym=jsym, sgn=bounds.sgn)
        pvec = bounds.joint_param_vector()
    else:
        f = vdot_margin_function(variant, model=model, sym=sym, sgn=bounds.sgn)
        pvec = bounds.param_vector()
    space = _SearchSpace(variant, bounds, sym)
    Z = space.sample(np.random.default_rng(seed), samples)
    vals = np.array(f.map(samples)(Z, np.tile(pvec[:, None], (1, samples)))).ravel()
    z_sym = ca.MX.sym("z", space.nz)
    grad = ca.Function("grad", [z_sym], [ca.gradient(f(z_sym, ca.DM(pvec)), z_sym)])
    blocks = {b: space.lay[b] for b in _BLOCKS}
    scale = space.scale()

    S = min(starts, samples)
    f_batch, grad_batch = f.map(S), grad.map(S)  # all starts in one call per step (bit-identical per start)
    P = np.tile(pvec[:, None], (1, S))

    def local_batch(X0, f0):
        return projected_ascent_batch(X0, f0, lambda X: f_batch(X, P), grad_batch, blocks, space.project, scale,
                                      iterations)

    best = refine_starts_batch(vals, Z, local_batch, starts)
    return SearchResult(variant, best.value, space.unpack(best.point), samples, best.evaluations, bounds)


def point_vector(point: Mapping, sym: LyapunovSymbols | None = None) -> np.ndarray:
    """The ``z`` vector of :func:`vdot_margin_function` from a :attr:`SearchResult.point`.

    Parameters
    ----------
    point : mapping of str to array_like
        One entry per block (``q``, ``qdot``, ``s``, ``sigma``, ``W_hat``, ``W_star``, ``delta_hat``,
        ``delta_star``, ``rho_hat``, ``rho_star``, ``r``, ``De``, ``xi``), matrices as nested lists
        with their natural shape.
    sym : LyapunovSymbols, optional
        The proof's free symbols giving the sizes (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    numpy.ndarray, shape (nz,)
        The stacked blocks, matrices column-major.

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    KeyError
        A block is missing from ``point``.
    """
    sym = check_symbols(sym)
    lay = _layout(sym)
    z = np.zeros(max(sl.stop for sl in lay.values()))
    for b in _BLOCKS:
        z[lay[b]] = np.asarray(point[b], float).T.ravel()
    return z
