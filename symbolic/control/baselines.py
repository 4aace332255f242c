"""Comparison controllers with the common step signature: adaptive fuzzy SMC, plain SMC, computed torque.

* :func:`af_controller` - adaptive fuzzy sliding-mode control ("AF", the paper's comparison [9],
  [22], given there without equations);
* :func:`smc_controller` - the FNN-SMC with its FNN switched off (``W = 0``, no adaptation): the
  ablation that shows what the FNN adds;
* :func:`ct_controller` - computed torque with the nominal model, a model-based reference.

All three follow the shared discretisation: ``tau_k`` uses the state ``x_k``; internal ODEs are
stepped by forward Euler, ``x_{k+1} = Proj(x_k + Ts xdot_k)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from symbolic.control.controller import (GAIN_MAX, TS_MAX, TS_MEANING, Controller, ParamBuilder, SafetyLimits, clamp,
                                         declare_safety, is_finite, make_controller, resolve_nominal, safety_layer,
                                         step_symbols)
from symbolic.control.controller import all_true
from symbolic.errors import (ConfigError, check_instance, check_int, check_model, check_nonnegative, check_positive,
                             check_vector)
from symbolic.control.fnn import evenly_spaced_centres, widths_for_overlap
from symbolic.control.fnnsmc import (LAMBDA_MEANING, FNNSMCGains, build_sliding_controller, check_friction_at,
                                     friction_velocity, from_rowmajor, rowmajor)
from symbolic.model.rnea import rnea_mcg
from symbolic.model.robot import RobotModel, paper_arm

__all__ = [
    "AFGains",
    "af_basis_expr",
    "af_initial_consequents",
    "af_controller",
    "smc_controller",
    "CTGains",
    "ct_controller",
]


def _pos_vector(name, value, n=None):
    v = check_positive(name, value, ConfigError)
    if v.ndim != 1 or v.size == 0 or (n is not None and v.size != n):
        want = f"shape ({n},)" if n is not None else "a 1-D sequence (one entry per joint)"
        raise ConfigError(f"{name}: expected {want}, got shape {v.shape}")
    return tuple(map(float, v))


def _pos_scalar(name, value):
    v = check_positive(name, value, ConfigError)
    if v.ndim != 0:
        raise ConfigError(f"{name}: expected a scalar, got shape {v.shape}")
    return float(v)


# ---------------------------------------------------------------------------------------------
# adaptive fuzzy sliding-mode control

@dataclass(frozen=True)
class AFGains:
    """Parameters of the adaptive fuzzy sliding-mode controller (:func:`af_controller`).

    Attributes
    ----------
    Lambda : tuple of float, shape (n,)
        Sliding-surface slopes ``s = edot + Lambda e`` [1/s], > 0.
    m : int
        Gaussian memberships per fuzzy input (``m * m`` rules per joint), >= 2.
    s_range : tuple of float, shape (n,)
        Membership centres of ``s_i`` evenly spaced over ``[-s_range_i, s_range_i]`` [rad/s], > 0.
    sdot_range : tuple of float, shape (n,)
        Membership centres of ``sdot_i`` over ``[-sdot_range_i, sdot_range_i]`` [rad/s^2], > 0.
    k_s : tuple of float, shape (n,)
        Slope in ``s`` of the initial rule table (reaching condition) [N m s/rad], >= 0.
    k_sdot : tuple of float, shape (n,)
        Slope in ``sdot`` of the initial rule table [N m s^2/rad], >= 0.
    gamma : tuple of float, shape (n,)
        Adaptation rates of the consequents [N m / rad], > 0.
    theta_max : tuple of float, shape (n,)
        Box projection ``|theta_i,l| <= theta_max_i`` of every consequent [N m], > 0.
    T_f : float
        Time constant of the filtered derivative of ``s`` [s], > 0 and ``>= Ts`` (forward Euler of
        the filter is then monotone).
    Ts : float
        Sample time [s], > 0.
    overlap : float
        Neighbouring memberships cross at this level, in (0, 1).
    """

    Lambda: tuple
    m: int
    s_range: tuple
    sdot_range: tuple
    k_s: tuple
    k_sdot: tuple
    gamma: tuple
    theta_max: tuple
    T_f: float
    Ts: float
    overlap: float = 0.5

    def __post_init__(self):
        lam = _pos_vector("Lambda", self.Lambda)
        n = len(lam)
        object.__setattr__(self, "Lambda", lam)
        object.__setattr__(self, "m", check_int("m", self.m, 2))
        for vname in ("s_range", "sdot_range", "gamma", "theta_max"):
            object.__setattr__(self, vname, _pos_vector(vname, getattr(self, vname), n))
        for vname in ("k_s", "k_sdot"):
            v = check_vector(vname, getattr(self, vname), n, ConfigError)
            check_nonnegative(vname, v, ConfigError)
            object.__setattr__(self, vname, tuple(map(float, v)))
        object.__setattr__(self, "Ts", _pos_scalar("Ts", self.Ts))
        object.__setattr__(self, "T_f", _pos_scalar("T_f", self.T_f))
        if self.T_f < self.Ts:
            raise ConfigError(f"T_f: expected a filter time constant >= Ts = {self.Ts}, got {self.T_f}")
        ov = _pos_scalar("overlap", self.overlap)
        if not ov < 1.0:
            raise ConfigError(f"overlap: expected a value in (0, 1), got {self.overlap!r}")
        object.__setattr__(self, "overlap", ov)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.Lambda)

    @property
    def n_rules(self) -> int:
        """Rules per joint, ``m * m``."""
        return self.m * self.m


def _check_af_joint(gains, i) -> None:
    check_instance("gains", gains, AFGains, what="an AFGains")
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < gains.n:
        raise ConfigError(f"i: expected a joint index in 0..{gains.n - 1}, got {i!r}")


def _af_sets(gains: AFGains, i: int):
    cs = evenly_spaced_centres(-gains.s_range[i], gains.s_range[i], gains.m)[0]
    cd = evenly_spaced_centres(-gains.sdot_range[i], gains.sdot_range[i], gains.m)[0]
    ws = widths_for_overlap(cs[None, :], gains.overlap)[0]
    wd = widths_for_overlap(cd[None, :], gains.overlap)[0]
    return cs, ws, cd, wd


def af_basis_expr(gains: AFGains, i: int, s_i, sdot_i) -> ca.SX:
    """Normalised fuzzy basis functions of joint ``i``: ``xi_l = mu_j(s_i) mu_k(sdot_i) / sum``.

    Rule ``l = j * m + k`` (the ``s`` membership varies slowest).  Each input is first clamped to
    the span of its centres (outside it the fuzzy system keeps its edge value, and the Gaussians
    cannot underflow to 0/0); a NaN input stays NaN.

    Parameters
    ----------
    gains : AFGains
        The AF controller's parameters (slopes, membership ranges, initial-table slopes, adaptation rates, bounds).
    i : int
        Joint index, ``0 <= i < gains.n``.
    s_i : casadi.SX, scalar
        Sliding variable of joint ``i`` [rad/s].
    sdot_i : casadi.SX, scalar
        Its (filtered) derivative [rad/s^2].

    Returns
    -------
    casadi.SX, shape (m * m, 1)
        Basis values in [0, 1] summing to 1.

    Raises
    ------
    ConfigError
        ``gains`` is not an AFGains or ``i`` is out of range.
    """
    _check_af_joint(gains, i)
    cs, ws, cd, wd = _af_sets(gains, i)
    xs = clamp(s_i, float(cs[0]), float(cs[-1]))         # NaN kept (fmin/fmax would make it an edge value)
    xd = clamp(sdot_i, float(cd[0]), float(cd[-1]))
    mus = [ca.exp(-((xs - c) ** 2) / w ** 2) for c, w in zip(cs, ws)]
    mud = [ca.exp(-((xd - c) ** 2) / w ** 2) for c, w in zip(cd, wd)]
    den = ca.sum1(ca.vertcat(*mus)) * ca.sum1(ca.vertcat(*mud))
    return ca.vertcat(*[mus[j] * mud[k] for j in range(gains.m) for k in range(gains.m)]) / den


def af_initial_consequents(gains: AFGains) -> np.ndarray:
    """Initial rule table from the sliding-mode reaching condition, shape (n, m*m).

    ``theta0[i, j*m + k] = k_s[i] c^s_j + k_sdot[i] c^sdot_k`` clipped to ``theta_max``: a rule
    whose premise has ``s`` (or ``sdot``) positive outputs a positive torque, which drives
    ``s sdot < 0`` since ``M sdot = ... - tau``.

    Parameters
    ----------
    gains : AFGains
        The AF controller's parameters (slopes, membership ranges, initial-table slopes, adaptation rates, bounds).

    Returns
    -------
    numpy.ndarray, shape (n, m * m)
        Initial consequents [N m], row ``i`` for joint ``i``, rule ``l = j * m + k``.

    Raises
    ------
    ConfigError
        ``gains`` is not an AFGains.
    """
    check_instance("gains", gains, AFGains, what="an AFGains")
    rows = []
    for i in range(gains.n):
        cs, _, cd, _ = _af_sets(gains, i)
        table = gains.k_s[i] * cs[:, None] + gains.k_sdot[i] * cd[None, :]
        rows.append(np.clip(table.ravel(), -gains.theta_max[i], gains.theta_max[i]))
    return np.stack(rows)


def af_controller(gains: AFGains, name: str = "af", limits: SafetyLimits | None = None) -> Controller:
    """Adaptive fuzzy sliding-mode control (AF), one fuzzy system per joint on ``(s_i, sdot_i)``.

    The paper compares with "adaptive fuzzy (AF) control [9]" / "[22]" without giving its
    equations; its summary of [22] (a fuzzy approximator fed by the sliding variable and its
    derivative, rules initialised from the reaching condition) is the scheme of

        Y. Guo and P.-Y. Woo, "An adaptive fuzzy sliding mode controller for robotic
        manipulators," IEEE Transactions on Systems, Man, and Cybernetics - Part A: Systems and
        Humans, vol. 33, no. 2, pp. 149-159, 2003,

    with the direct adaptive fuzzy law and fuzzy basis functions of

        L.-X. Wang, "Stable adaptive fuzzy control of nonlinear systems," IEEE Transactions on
        Fuzzy Systems, vol. 1, no. 2, pp. 146-155, 1993.

    The equations below are the standard Lyapunov design of that family, written here from
    those principles (the cited texts were not available to check term by term)::

        s_i    = edot_i + Lambda_i e_i
        tau_i  = theta_i^T xi_i(s_i, sdot_i)                  (fuzzy controller, m*m rules)
        theta_i_dot = gamma_i s_i xi_i(s_i, sdot_i)           (from V = 1/2 s^T M s
                                                               + sum_i |theta*_i - theta_i|^2 / (2 gamma_i))
        theta_i_{k+1} = clamp(theta_i_k + Ts theta_i_dot, -theta_max_i, theta_max_i)

    ``xi_i`` are normalised Gaussian basis functions (:func:`af_basis_expr`); the initial table
    comes from the reaching condition (:func:`af_initial_consequents`).  ``sdot`` is not measured:
    it is the filtered derivative ``sdot_hat = (s - z) / T_f``, ``z_dot = sdot_hat``
    (``s p / (T_f p + 1)``), forward Euler ``z_{k+1} = z_k + Ts (s_k - z_k) / T_f``, with
    ``z`` set to ``s_0`` at the first sample (the flag ``z_init`` in the state) so the filter
    starts without a spike.

    Safety layer (:func:`symbolic.control.controller.safety_layer`): the torque is rate-limited and
    saturated; on a sample where a joint saturates or ``|e_i| > e_max_i`` the consequents'
    adaptation and the filter ``z`` (and its start flag) are paused (a glitched measurement would
    otherwise stay in the filter for ``T_f``).  The consequents' pause gates their Euler step to 0
    (a select, NaN-safe), so an in-range table (the state check's) is kept bit for bit.

    State: ``z[i]``, ``z_init``, ``theta[i,l]`` row-major, ``tau_prev[i]``.  Log: ``e[i], s[i],
    sdot_hat[i], theta_norm, sat[i]``.  Parameters: ``Lambda[i], gamma[i], theta_max[i], T_f, Ts``
    (``Ts <= T_f``), ``tau_max[i], dtau_max[i], e_max[i]``; the membership functions (``m``,
    ``s_range``, ``sdot_range``, ``overlap``) and the initial table (``k_s``, ``k_sdot``) are
    fixed at build time (the structure and the initial state, not gains).  State check:
    ``|theta_i,l| <= theta_max_i``, ``z`` and ``tau_prev`` finite, ``z_init`` 0 or 1.

    Parameters
    ----------
    gains : AFGains
        ``n = len(gains.Lambda)`` joints.
    name : str
        C-identifier prefix; the step is ``<name>_step``.
    limits : SafetyLimits, optional
        Defaults of the safety parameters (None: all off).

    Returns
    -------
    Controller
        ``kind = "af"``; state of length ``2 n + 1 + n m^2`` (``z`` [rad/s], flag, ``theta`` [N m],
        ``tau_prev`` [N m]); ``x0 = [0, 0, theta0, 0]`` (:func:`af_initial_consequents`); ``tau``
        (n,) [N m].

    Raises
    ------
    ConfigError
        ``gains`` is not an AFGains, ``name`` is not a valid name, or bad ``limits``.
    """
    check_instance("gains", gains, AFGains, what="an AFGains")
    n, L = gains.n, gains.n_rules
    names = ([f"z[{i}]" for i in range(n)] + ["z_init"]
             + [f"theta[{i},{l}]" for i in range(n) for l in range(L)] + [f"tau_prev[{i}]" for i in range(n)])
    sym = step_symbols(n, len(names))
    pb = ParamBuilder()
    lam = pb.add("Lambda", gains.Lambda, lo=0.0, lo_open=True, hi=GAIN_MAX, meaning=LAMBDA_MEANING)
    gamma = pb.add("gamma", gains.gamma, lo=0.0, lo_open=True, hi=GAIN_MAX,
                   meaning=("adaptation rate of the consequents, theta_dot = gamma s xi", "N m/rad"))
    tmax = pb.add("theta_max", gains.theta_max, lo=0.0, lo_open=True, hi=GAIN_MAX,
                  meaning=("box projection |theta_i,l| <= theta_max[i] of the consequents", "N m"))
    T_f = pb.add("T_f", gains.T_f, lo=0.0, lo_open=True,
                 meaning=("time constant of the filtered derivative of s (>= Ts)", "s"))
    Ts = pb.add("Ts", gains.Ts, lo=0.0, lo_open=True, hi=TS_MAX, meaning=TS_MEANING)
    pb.require_order("Ts", "T_f", strict=False)
    sf = declare_safety(pb, limits, n)
    z = sym.state[0:n]
    flag = sym.state[n]
    theta = from_rowmajor(sym.state[n + 1:n + 1 + n * L], n, L)
    tau_prev = sym.state[n + 1 + n * L:]
    e = sym.q_des - sym.q
    s = (sym.qdot_des - sym.qdot) + lam * e
    z_eff = ca.if_else(flag > 0.5, z, s)
    sdot = (s - z_eff) / T_f
    taus, xis = [], []
    for i in range(n):
        xi = af_basis_expr(gains, i, s[i], sdot[i])
        xis.append(xi)
        taus.append(ca.dot(theta[i, :].T, xi))
    safe = safety_layer(sf, ca.vertcat(*taus), tau_prev, e, Ts)
    go = ca.logic_not(safe.pause)
    theta_next = []
    for i in range(n):
        # paused: the step gated to 0 by a select (NaN-safe), so th + 0 = th and the projection keeps
        # an in-range th as it is: one select per consequent instead of a hold of two and an add
        th = theta[i, :].T
        raw = th + ca.if_else(go, Ts * gamma[i] * s[i] * xis[i], 0.0)
        theta_next.append(ca.fmin(ca.fmax(raw, -tmax[i]), tmax[i]).T)
    z_next = ca.if_else(safe.pause, z, z_eff + Ts * sdot)
    theta_new = ca.vertcat(*theta_next)
    state_next = ca.vertcat(z_next, ca.if_else(safe.pause, flag, 1.0), rowmajor(theta_new), safe.tau)
    log = ca.vertcat(e, s, sdot, ca.sqrt(ca.sumsqr(theta)), safe.sat)
    log_names = ([f"e[{i}]" for i in range(n)] + [f"s[{i}]" for i in range(n)]
                 + [f"sdot_hat[{i}]" for i in range(n)] + ["theta_norm"] + [f"sat[{i}]" for i in range(n)])
    x0 = np.concatenate([np.zeros(n + 1), af_initial_consequents(gains).ravel(), np.zeros(n)])
    params = {k: getattr(gains, k) for k in gains.__dataclass_fields__}
    ok = ca.logic_and(all_true(ca.vec(ca.fabs(theta) <= ca.repmat(tmax, 1, L))), all_true(is_finite(tau_prev)))
    ok = ca.logic_and(ok, ca.logic_and(all_true(is_finite(z)), ca.logic_or(flag == 0, flag == 1)))
    # a parameter switch: each consequent clamped into its new box |theta_i,l| <= theta_max_i
    tbox = ca.repmat(tmax, 1, L)
    project = ca.vertcat(z, flag, rowmajor(clamp(theta, -tbox, tbox)), tau_prev)
    return make_controller(name, "af", sym, safe.tau, state_next, log, x0, names, log_names, gains.Ts, params, pb,
                           ok, state_project=project)


# ---------------------------------------------------------------------------------------------
# plain SMC (FNN-SMC ablation)

def smc_controller(gains: FNNSMCGains, model: RobotModel | None = None, name: str = "smc",
                   compensation: str = "paper", nominal: str = "auto", limits: SafetyLimits | None = None,
                   friction_at="measured") -> Controller:
    """The FNN-SMC law (17), (20) with the FNN switched off: ``f_hat = W r = 0``, no adaptation.

    Same gains, nominal terms, robust term (including ``gamma eta s/||s||_eps``) and integral of
    ``s`` as :func:`symbolic.control.fnnsmc.fnnsmc_controller`; the state is ``sigma[i]`` only and the log
    has the FNN-SMC names (``f_hat`` and ``W_norm`` are 0), so the two can be plotted together.

    Parameters
    ----------
    gains : FNNSMCGains
        The FNN-SMC gains (the adaptation and projection fields are unused; ``Ks`` and
        ``robust_gain`` may be per joint).
    model : RobotModel, optional
        Nominal model of (17) (default ``paper_arm()``, sign friction).
    name : str
        C-identifier prefix; the step is ``<name>_step``.
    compensation : {"paper", "full"}
        Nominal terms of (17), as :func:`symbolic.control.fnnsmc.fnnsmc_controller` (default ``"paper"``).
    nominal : {"auto", "matrix", "rnea"}
        How they are formed, as :func:`symbolic.control.fnnsmc.fnnsmc_controller` (default ``"auto"``:
        recursive Newton-Euler for a derived model with a chain and n >= 3).
    limits : SafetyLimits, optional
        Defaults of the safety parameters, as :func:`symbolic.control.fnnsmc.fnnsmc_controller`.
    friction_at : {"measured", "reference"} or sequence of them
        Where ``F_R`` is evaluated, as :func:`symbolic.control.fnnsmc.fnnsmc_controller` (default
        ``"measured"``).

    Returns
    -------
    Controller
        ``kind = "smc"``; state ``sigma[i]`` [rad], ``tau_prev[i]`` [N m], ``x0 = 0``; log as
        :func:`symbolic.control.fnnsmc.fnnsmc_log_names`; ``tau`` (n,) [N m].

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel; ``nominal="rnea"`` for a model without a chain.
    ConfigError
        ``gains`` is not an FNNSMCGains or has another joint count than ``model`` (the message names
        the gains and the joint count), bad ``name``, ``compensation``, ``nominal`` or ``friction_at``.
    """
    return build_sliding_controller(gains, None, model, name, "smc", compensation, nominal, limits,
                                    friction_at=friction_at)


# ---------------------------------------------------------------------------------------------
# computed torque

@dataclass(frozen=True)
class CTGains:
    """Gains of the computed-torque law (:func:`ct_controller`), diagonal.

    Attributes
    ----------
    Kp : tuple of float, shape (n,)
        Position gains [1/s^2], >= 0.
    Kd : tuple of float, shape (n,)
        Velocity gains [1/s], >= 0.
    Ki : tuple of float, shape (n,), optional
        Integral gains [1/s^3], >= 0 (default zeros: the plain PD outer loop).
    Ts : float
        Sample time [s], > 0.
    """

    Kp: tuple
    Kd: tuple
    Ts: float
    Ki: tuple | None = None

    def __post_init__(self):
        kp = check_nonnegative("Kp", self.Kp, ConfigError)
        if kp.ndim != 1 or kp.size == 0:
            raise ConfigError(f"Kp: expected a 1-D sequence (one gain per joint), got shape {kp.shape}")
        n = kp.size
        ki = np.zeros(n) if self.Ki is None else self.Ki
        for gname, val in (("Kp", kp), ("Kd", self.Kd), ("Ki", ki)):
            v = check_vector(gname, val, n, ConfigError)
            check_nonnegative(gname, v, ConfigError)
            object.__setattr__(self, gname, tuple(map(float, v)))
        object.__setattr__(self, "Ts", _pos_scalar("Ts", self.Ts))

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.Kp)


def ct_controller(gains: CTGains, model: RobotModel | None = None, name: str = "ct",
                  nominal: str = "auto", limits: SafetyLimits | None = None, friction_at="measured") -> Controller:
    """Computed torque with the nominal model::

        tau = M_R(q) (qddot_des + Kd edot + Kp e + Ki z) + C_R(q, qdot) qdot + G_R(q) + F_R(qdot),
        z_{k+1} = z_k + Ts e_k   (z = int e dt; Ki = 0 in the preset)

    (``F_R(qdot_des)`` instead with ``friction_at="reference"``: the friction feed-forward on the
    desired velocity, outside the feedback loop.)

    ``model`` defaults to the derived paper arm with sign friction.  State ``int_e[i]`` (kept even
    when ``Ki = 0`` so the state is never empty); log ``e[i]``, ``edot[i]``.  With
    ``nominal="rnea"`` the inverse dynamics ``M_R v + C_R qdot + G_R`` is one recursive
    Newton-Euler pass over ``model.chain`` (:func:`symbolic.model.rnea.rnea_mcg`) instead of the
    inlined matrices.

    Parameters
    ----------
    gains : CTGains
        Outer-loop gains; ``n = len(gains.Kp)`` joints.
    model : RobotModel, optional
        The nominal model ``M_R, C_R, G_R, F_R`` (default ``paper_arm()``).
    name : str
        C-identifier prefix; the step is ``<name>_step``.
    nominal : {"auto", "matrix", "rnea"}
        How the inverse dynamics is formed (:data:`symbolic.control.controller.NOMINAL_FORMS`; default
        ``"auto"``: recursive Newton-Euler for a derived model with a chain and n >= 3).
    limits : SafetyLimits, optional
        Defaults of the safety parameters (None: ``tau_max`` from ``model.tau_max`` when it has
        one, else off; ``int_e_max = tau_max / Ki`` (inf for ``Ki = 0``); the rest off).
    friction_at : {"measured", "reference"} or sequence of them
        Where ``F_R`` is evaluated (:data:`symbolic.control.fnnsmc.FRICTION_AT`, all joints or one per
        joint; default ``"measured"``).  Recorded as ``params["friction_at"]`` when not ``"measured"``.

    Returns
    -------
    Controller
        ``kind = "ct"``; state ``int_e[i]`` [rad s], ``tau_prev[i]`` [N m], ``x0 = 0``; log
        ``e[i]`` [rad], ``edot[i]`` [rad/s], ``sat[i]``; ``tau`` (n,) [N m]; parameters ``Kp[i],
        Kd[i], Ki[i], Ts``, then the safety layer's ``tau_max[i], dtau_max[i], e_max[i],
        int_e_max[i]`` (``int_e`` projected onto ``|int_e_i| <= int_e_max_i`` and held on a paused
        sample).

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel; ``nominal="rnea"`` for a model without a chain.
    ConfigError
        ``gains`` is not a CTGains or has another joint count than ``model`` (the message names the
        gains and the joint count), bad ``name``, ``nominal`` or ``friction_at``.
    """
    check_instance("gains", gains, CTGains)
    model = paper_arm() if model is None else check_model("model", model)
    n = gains.n
    if model.n != n:
        raise ConfigError(f"Kp, Kd, Ki: expected {model.n} {'entry' if model.n == 1 else 'entries'} each (one per "
                          f"joint of the {model.n}-joint model {model.name!r}), got {n}")
    form = resolve_nominal(model, nominal)
    friction_at = check_friction_at(friction_at, n)
    sym = step_symbols(n, 2 * n)
    pb = ParamBuilder()
    Kp = pb.add("Kp", gains.Kp, lo=0.0, hi=GAIN_MAX, meaning=("proportional gain", "1/s^2"))
    Kd = pb.add("Kd", gains.Kd, lo=0.0, hi=GAIN_MAX, meaning=("derivative gain", "1/s"))
    Ki = pb.add("Ki", gains.Ki, lo=0.0, hi=GAIN_MAX, meaning=("integral gain", "1/s^3"))
    Ts = pb.add("Ts", gains.Ts, lo=0.0, lo_open=True, hi=TS_MAX, meaning=TS_MEANING)
    sf = declare_safety(pb, limits, n, model_tau_max=model.tau_max, int_gain=gains.Ki, int_name="int_e_max")
    e = sym.q_des - sym.q
    edot = sym.qdot_des - sym.qdot
    z, tau_prev = sym.state[:n], sym.state[n:]
    v = sym.qddot_des + Kd * edot + Kp * e + Ki * z
    F_R = model.F(friction_velocity(friction_at, sym.qdot, sym.qdot_des))
    if form == "matrix":
        tau = ca.mtimes(model.M(sym.q), v) + ca.mtimes(model.C(sym.q, sym.qdot), sym.qdot) + model.G(sym.q) \
            + F_R
    else:
        tau = rnea_mcg(model.chain, sym.q, v, sym.qdot) + F_R
    safe = safety_layer(sf, tau, tau_prev, e, Ts)
    z_next = ca.if_else(safe.pause, z, clamp(z + Ts * e, -sf.int_max, sf.int_max))
    names = [f"int_e[{i}]" for i in range(n)] + [f"tau_prev[{i}]" for i in range(n)]
    log_names = [f"e[{i}]" for i in range(n)] + [f"edot[{i}]" for i in range(n)] + [f"sat[{i}]" for i in range(n)]
    params = {"Kp": gains.Kp, "Kd": gains.Kd, "Ki": gains.Ki, "Ts": gains.Ts, "model": model.name}
    if form == "rnea":
        params["nominal"] = form
    if friction_at != "measured":
        params["friction_at"] = friction_at
    ok = ca.logic_and(all_true(ca.fabs(z) <= sf.int_max), all_true(is_finite(tau_prev)))
    return make_controller(name, "ct", sym, safe.tau, ca.vertcat(z_next, safe.tau), ca.vertcat(e, edot, safe.sat),
                           np.zeros(2 * n), names, log_names, gains.Ts, params, pb, ok,
                           feedforward=("M_R", "C_R", "G_R", "F_R"), nominal=model,
                           state_project=ca.vertcat(clamp(z, -sf.int_max, sf.int_max), tau_prev),
                           gravity=clamp(model.G(sym.q), -sf.tau_max, sf.tau_max))
