"""Machine check of the Lyapunov chain of ``compensation="full"`` with per-joint gains (checks ``lyapunov_full:*``).

With ``tau = tau_s + Kp s + W-hat r + P sigma + M_R (q''_d + Lambda e') + C_R (q'_d + Lambda e) + G_R
+ F_R`` (:mod:`symbolic.control.fnnsmc`, ``compensation="full"``) the plant (1) gives exactly
``M s' = Delta - (Kp + C) s - tau_s - P sigma - W-hat r + De`` with the model mismatch
``Delta = (M - M_R)(q''_d + Lambda e') + (C - C_R)(q'_d + Lambda e) + (G - G_R) + (F - F_R)``; the FNN
approximates ``Delta`` (``Delta = W* r + xi``, (10)-(11) with ``Delta`` in place of f of (16)), and
the closed loop is (21) again.  For the paper's (17) the lumped target is ``f = Delta +
M_R (q''_d + Lambda q'_d) + C_R (q'_d + Lambda q_d)``; ``Delta`` is zero for an exact model.  The
gains may be per joint (:class:`symbolic.control.fnnsmc.FNNSMCGains`): ``V`` of (23) uses the diagonal
matrices ``Theta_x`` of the row gains, (22) the diagonal ``Gamma``, (20) ``K_r = diag(k_r)`` and
``Ks = diag(Ks_j)``.  The chain is ``Vdot + s^T Kp s = 1/2 s^T (Mdot - 2C) s + sum_rows gamma_j
||s|| [x~_r^T (x*_r - x~_r) - ||x~_r|| (||x*_r|| - ||x~_r||)] - sum_rows gamma_j ||s|| (||x~_r|| -
||x*_r||/2)^2 + ||s|| sum_rows (gamma_j - max gamma) ||x*_r||^2/4 + ||s|| max(gamma) sum_x
(||x*||_F^2 - alpha_x^2)/4 + (max(gamma) eta - min(k_r)) ||s|| + sum_j (min(k_r) - k_r,j) s_j^2/||s||
- sum_j (Ks_j - d_e - xi_0) |s_j| - [(d_e + xi_0) ||s||_1 - s^T (De + xi)]`` (exact), so
``Vdot <= -s^T Kp s`` needs ``min(k_r) >= max(gamma) eta`` and ``min(Ks) >= d_e + xi_0`` besides
Assumption 1; with one ``gamma`` and ``k_r = gamma eta`` it is the paper's chain.  The paper's own
final claims (:func:`symbolic.verify.lyapunov.check_final_claim`) refuse per-joint gains, naming the gain.

The steps are those of the paper's chain (:mod:`symbolic.verify.lyapunov`) written once for either gain
kind in :mod:`symbolic.verify.lyapunov_common`, here with the per-joint symbols
(:class:`symbolic.verify.lyapunov_derivation.JointGainSymbols`); the steps without any gain in them
(Property 2, the unit vector, ``Ks_dominates``, the rule mismatch) are the paper chain's.  Every
name is importable from :mod:`symbolic.verify.lyapunov` too.
"""
from __future__ import annotations

import casadi as ca

from symbolic.verify import lyapunov_common as common
from symbolic.verify.canonical import is_zero
from symbolic.verify.checkresult import CheckResult
from symbolic.verify.counterexample import CEX_MARGIN, LyapunovBounds, search_counterexample
from symbolic.errors import check_instance, check_model
from symbolic.control.fnnsmc import FNNSMCGains, fnnsmc_torque_expr
from symbolic.verify.lyapunov_common import exact as _exact
from symbolic.verify.lyapunov_common import exact_all as _exact_all
from symbolic.verify.lyapunov_common import result as _result
from symbolic.verify.lyapunov_derivation import (JOINT_VARIANTS, PARAMS, JointGainSymbols, LyapunovSymbols,
                                                 check_joint_symbols, check_joint_variant, eta_expr,
                                                 joint_adaptive_laws, joint_gain_symbols, joint_lyapunov_derivative,
                                                 joint_raw_derivative, joint_vdot_margin, lyapunov_symbols)
from symbolic.verify.lyapunov_derivation import check_symbols as _check_symbols
from symbolic.verify.lyapunov_derivation import fnn_output
from symbolic.verify.lyapunov_derivation import frobenius_dot as _dot
from symbolic.verify.lyapunov_derivation import norm_and_inverse as _norm_and_inverse
from symbolic.paper_data import LAMBDA
from symbolic.model.robot import RobotModel, paper_arm

__all__ = [
    "check_full_error_dynamics",
    "check_full_law_matches_controller",
    "check_joint_derivative",
    "check_joint_vdot",
    "check_joint_adaptive_laws",
    "check_row_bounds",
    "check_row_norms",
    "check_joint_robust_gains",
    "check_gain_condition",
    "joint_chain_holds",
    "check_full_final_claim",
    "lyapunov_full_steps",
    "lyapunov_full_checks",
]


# ---------------------------------------------------------------------------------------------
# the closed loop of the full law, and what the FNN learns

def _reference_terms(lam, q, qdot, q_des, qdot_des, qddot_des) -> dict:
    """``a = q''_d + Lambda e'``, ``w = q'_d + Lambda e`` and their parts ``a_d``, ``w_d`` without ``q``, ``q'``.

    ``Lambda`` is a matrix (diagonal); ``M a_d + C w_d`` is what the full law adds to the paper's (17).
    """
    return {"a": qddot_des + ca.mtimes(lam, qdot_des - qdot), "w": qdot_des + ca.mtimes(lam, q_des - q),
            "a_d": qddot_des + ca.mtimes(lam, qdot_des), "w_d": qdot_des + ca.mtimes(lam, q_des)}


def _model_terms(M, C, G, F, ref: dict) -> ca.SX:
    """``M a + C w + G + F`` (the full law's nominal torque; with the differences, the mismatch ``Delta``)."""
    return ca.mtimes(M, ref["a"]) + ca.mtimes(C, ref["w"]) + G + F


def _moved_terms(M, C, ref: dict) -> ca.SX:
    """``M (q''_d + Lambda q'_d) + C (q'_d + Lambda q_d)``: what the full law adds to the paper's (17)."""
    return ca.mtimes(M, ref["a_d"]) + ca.mtimes(C, ref["w_d"])


def _full_terms(sym: LyapunovSymbols) -> dict:
    """The ``compensation="full"`` law (17) and the model mismatch ``Delta`` on the proof's symbols."""
    p = common.plant_level(sym)
    ref = _reference_terms(sym.Lambda, sym.q, sym.qdot, sym.q_des, sym.qdot_des, sym.qddot_des)
    tau = common.law_17(sym, p["s"], _model_terms(sym.M_R, sym.C_R, sym.G_R, sym.F_R, ref))
    delta = _model_terms(sym.M - sym.M_R, sym.C - sym.C_R, sym.G - sym.G_R, sym.F - sym.F_R, ref)
    return {"plant": p, "tau": tau, "Delta": delta, "ref": ref}


def check_full_error_dynamics(sym: LyapunovSymbols | None = None) -> list:
    """(21) for ``compensation="full"``, and what the FNN learns then (the model mismatch, not (16)'s f).

    The full law is ``tau = tau_s + Kp s + W-hat r + P sigma + M_R (q''_d + Lambda e') + C_R (q'_d
    + Lambda e) + G_R + F_R``; along (1) it gives ``M s' = Delta - (Kp + C) s - tau_s - P sigma - f_hat
    + De`` with the model mismatch ``Delta = (M - M_R)(q''_d + Lambda e') + (C - C_R)(q'_d + Lambda e)
    + (G - G_R) + (F - F_R)``; with ``Delta = W* r + xi`` ((10) for ``Delta`` in place of f) this is
    exactly the second line of (21), so the rest of the chain is the one of (21).

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    list of CheckResult
        ``lyapunov_full:step_error_dynamics`` (the identity modulo (1) and ``Delta = W* r + xi``)
        and ``lyapunov_full:step_fnn_target`` (``f - Delta = M_R (q''_d + Lambda q'_d) + C_R (q'_d +
        Lambda q_d)`` for the lumped f of ``error_dynamics_21``, and ``Delta = 0`` for an exact
        nominal model, where f of (16) is not).

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    t = _full_terms(sym)
    M, C = sym.M, sym.C
    s, sdot = t["plant"]["s"], t["plant"]["sdot"]
    plant = ca.substitute(t["plant"]["plant"], sym.tau, t["tau"])
    approx = t["Delta"] - fnn_output(sym, sym.star["W"]) - sym.xi
    r1 = _exact("lyapunov_full:step_error_dynamics", ca.mtimes(M, sdot) - common.closed_loop_21(sym, s),
                "With compensation='full' (tau = tau_s + Kp s + W-hat r + P int(s) + M_R (qdd_d + Lambda e') "
                "+ C_R (qd_d + Lambda e) + G_R + F_R) the plant (1) gives M sdot = W~ r - (Kp + C) s - tau_s "
                "- P int(s) + De + xi (the second line of (21)) exactly, modulo (1) and Delta = W* r + xi, where Delta = (M - M_R)(qdd_d + "
                "Lambda e') + (C - C_R)(qd_d + Lambda e) + (G - G_R) + (F - F_R) is the model mismatch: the FNN "
                "approximates Delta instead of f of (16).",
                "(21) does not follow from (1) and the full compensation.", relations=[(plant, -1), (approx, 1)])
    f = common.lumped_f(sym)
    moved = _moved_terms(sym.M_R, sym.C_R, t["ref"])
    n = sym.n
    upper = [(i, j) for i in range(n) for j in range(i, n)]
    nominal_syms = ca.vertcat(*[sym.M_R[i, j] for i, j in upper], ca.vec(sym.C_R), sym.G_R, sym.F_R)
    plant_syms = ca.vertcat(*[M[i, j] for i, j in upper], ca.vec(C), sym.G, sym.F)
    delta_exact = ca.substitute(t["Delta"], nominal_syms, plant_syms)
    r2 = _exact_all("lyapunov_full:step_fnn_target", [(f - t["Delta"] - moved, []), (delta_exact, [])],
                    "What the FNN learns: for the paper's (17) the lumped f = Delta + M_R (qdd_d + Lambda qd_d) + "
                    "C_R (qd_d + Lambda q_d) exactly (f of (16) when the model is exact: not zero, and growing with "
                    "the reference); with compensation='full' those terms are in the torque and the target is the "
                    "mismatch Delta alone, which is exactly 0 for an exact nominal model (M_R = M, C_R = C, G_R = G, "
                    "F_R = F): then W* = 0, xi = 0 satisfy (10), (11) and Assumption 1 for any alpha.",
                    "The FNN target of the full compensation is not the model mismatch.",
                    figures={"target_paper": "f = Delta + M_R (qdd_d + Lambda qd_d) + C_R (qd_d + Lambda q_d)",
                             "target_full": "Delta = (M - M_R)(qdd_d + Lambda e') + (C - C_R)(qd_d + Lambda e) "
                                            "+ (G - G_R) + (F - F_R)"})
    return [r1, r2]


def _law_gains(Lambda) -> FNNSMCGains:
    """FNN-SMC gains with the slopes ``Lambda`` (the nominal terms of (17) depend on nothing else)."""
    placeholders = {name: 1.0 for name in ("Kp", "Theta_w", "Theta_delta", "Theta_rho", "gamma", "alpha_w",
                                           "alpha_delta", "alpha_rho", "rho_min", "delta_max", "eps", "phi", "Ts")}
    return FNNSMCGains(Lambda=Lambda, Ks=0.0, P=0.0, delta_min=-1.0, **placeholders)


def check_full_law_matches_controller(gains: FNNSMCGains | None = None, model: RobotModel | None = None) -> CheckResult:
    """The controller's ``compensation="full"`` nominal terms are the law of :func:`check_full_error_dynamics`.

    Exact in the trigonometric canonical form on a real arm: the ``nominal`` of
    :func:`symbolic.control.fnnsmc.fnnsmc_torque_expr` with ``compensation="full"`` equals
    ``M_R(q) (q''_d + Lambda e') + C_R(q, q') (q'_d + Lambda e) + G_R(q) + F_R(q')``, and minus the
    ``"paper"`` one it is ``M_R (q''_d + Lambda q'_d) + C_R (q'_d + Lambda q_d)``.

    Parameters
    ----------
    gains : FNNSMCGains, optional
        Gains whose ``Lambda`` is used (default: the paper's ``Lambda``, Section IV.A).
    model : RobotModel, optional
        The nominal model, a trigonometric polynomial (default: the derived paper arm without
        friction: ``sign`` is not polynomial; ``F_R`` enters both forms as the same ``+ F_R(q')``).

    Returns
    -------
    CheckResult
        ``lyapunov_full:step_law_matches_controller``, method ``"exact"`` (figures ``identities``,
        ``model``); ``holds=False`` for a model that is not a trigonometric polynomial.

    Raises
    ------
    ConfigError
        ``gains`` is not an FNNSMCGains or has another joint count than ``model``.
    ModelError
        ``model`` is not a RobotModel.
    """
    model = paper_arm(friction="none") if model is None else check_model("model", model)
    gains = _law_gains(LAMBDA) if gains is None else check_instance("gains", gains, FNNSMCGains)
    q, qd, n = model.q, model.qdot, model.n
    q_des, qdot_des, qddot_des, sigma = (ca.SX.sym(k, n) for k in ("q_des", "qdot_des", "qddot_des", "sigma"))
    args = (q, qd, q_des, qdot_des, qddot_des, sigma)
    full = fnnsmc_torque_expr(gains, None, *args, model=model, compensation="full").nominal
    paper = fnnsmc_torque_expr(gains, None, *args, model=model, compensation="paper").nominal
    ref = _reference_terms(ca.diag(ca.DM(gains.Lambda)), q, qd, q_des, qdot_des, qddot_des)
    M, C = model.M(q), model.C(q, qd)
    law = _model_terms(M, C, model.G(q), model.F(qd), ref)
    moved = _moved_terms(M, C, ref)
    res = _exact_all("lyapunov_full:step_law_matches_controller", [(full - law, []), ((full - paper) - moved, [])],
                     f"On {model.name} ({n} joints): symbolic.control.fnnsmc's compensation='full' nominal torque is exactly "
                     "M_R (qdd_d + Lambda e') + C_R (qd_d + Lambda e) + G_R + F_R, the law of "
                     "lyapunov_full:step_error_dynamics, and exceeds the paper's (17) by M_R (qdd_d + Lambda qd_d) + "
                     "C_R (qd_d + Lambda q_d) (trig canonical form in q).",
                     f"On {model.name}: the controller's full compensation is not the law of the chain.",
                     angles=q, figures={"model": model.name})
    return res


# ---------------------------------------------------------------------------------------------
# steps with per-joint gains: V and its derivative (23)-(25), the laws (22), the bounds (26)-(28)

def check_joint_derivative(jsym: JointGainSymbols | None = None) -> CheckResult:
    """(24) with diagonal ``Theta``'s, generic rates.

    ``dV/dt = s^T M sdot + 1/2 s^T Mdot s + s^T P sigma - sum_x tr(x~^T Theta_x^-1 x-hat-dot)``.

    Parameters
    ----------
    jsym : JointGainSymbols, optional
        Per-joint symbols (default: fresh :func:`joint_gain_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_full:step_derivative_24``, method ``"exact"``.

    Raises
    ------
    ConfigError
        ``jsym`` is not a JointGainSymbols.
    """
    jsym = check_joint_symbols(jsym)
    sym = jsym.base
    expected = common.subtract_traces(jsym, common.derivative_24_terms(sym), sym.hat_dot)
    return _exact("lyapunov_full:step_derivative_24", joint_raw_derivative(jsym, sym.hat_dot) - expected,
                  "V = 1/2 s^T M s + 1/2 int(s)^T P int(s) + sum_x 1/2 tr(x~^T Theta_x^-1 x~) with Theta_x "
                  "the diagonal matrix of the per-joint gains on the rows of x: its chain-rule derivative is s^T M sdot + 1/2 s^T "
                  "Mdot s + s^T P int(s) - sum_x tr(x~^T Theta_x^-1 x-hat-dot) exactly (generic rates).",
                  "The derivative of V with diagonal Theta's differs from (24).")


def check_joint_vdot(jsym: JointGainSymbols | None = None) -> CheckResult:
    """(25) with diagonal ``Theta``'s along (21): free of ``sdot`` and of ``P``.

    Parameters
    ----------
    jsym : JointGainSymbols, optional
        Per-joint symbols (default: fresh :func:`joint_gain_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_full:step_vdot_25``, method ``"exact"`` (figures ``free_of_sdot``, ``identities``).

    Raises
    ------
    ConfigError
        ``jsym`` is not a JointGainSymbols.
    """
    jsym = check_joint_symbols(jsym)
    sym = jsym.base
    vd = joint_lyapunov_derivative(jsym, None)
    derived = common.subtract_traces(jsym, common.vdot_25_terms(sym), sym.hat_dot)
    free_of_sdot = bool(is_zero(ca.jacobian(vd, sym.sdot)))
    r = _exact_all("lyapunov_full:step_vdot_25", [(vd - derived, []), (ca.jacobian(vd, sym.P_vec), [])],
                   "Along (21): Vdot = -s^T Kp s + 1/2 s^T (Mdot - 2C) s - s^T tau_s + s^T (De + xi) + s^T W~ "
                   "r - sum_x tr(x~^T Theta_x^-1 x-hat-dot) exactly, free of sdot, and the P int(s) terms cancel (no P left).",
                   "Vdot along (21) with diagonal Theta's differs from (25).", figures={"free_of_sdot": free_of_sdot})
    return common.require_free_of_sdot(r, free_of_sdot)


def check_joint_adaptive_laws(jsym: JointGainSymbols | None = None) -> CheckResult:
    """(22) with per-joint gains in (25)-(26): ``s^T W~ r`` cancels, the leakage gives the row-weighted traces.

    ``s^T W~ r - tr(W~^T Theta_W^-1 W-hat-dot) = ||s|| tr(W~^T Gamma W-hat)`` and
    ``-tr(x~^T Theta_x^-1 x-hat-dot) = ||s|| tr(x~^T Gamma x-hat)`` (delta, rho), each
    ``= ||s|| sum_r gamma_j(r) x~_r^T (x*_r - x~_r)``; modulo ``Theta_{x,j} iTheta_{x,j} = 1``.

    Parameters
    ----------
    jsym : JointGainSymbols, optional
        Per-joint symbols (default: fresh :func:`joint_gain_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_full:step_adaptive_laws``, method ``"exact"`` (figure ``identities``).

    Raises
    ------
    ConfigError
        ``jsym`` is not a JointGainSymbols.
    """
    jsym = check_joint_symbols(jsym)
    sym = jsym.base
    laws = joint_adaptive_laws(jsym, "corrected")
    items = []
    for k in PARAMS:
        xt = sym.tilde(k)
        rows = sum((jsym.gamma[jsym.joint_of_row(r)] * ca.dot(xt[r, :], sym.star[k][r, :] - xt[r, :])
                    for r in range(jsym.rows(k))), ca.SX(0))
        items += [(common.law_trace(jsym, laws, k) - common.leakage(jsym, k, sym.hat[k]), []),
                  (_dot(xt, jsym.gamma_matrix(k) * sym.hat[k]) - rows, [])]
    return _exact_all("lyapunov_full:step_adaptive_laws", items,
                      "With W-hat-dot = Theta_W (s r^T - ||s|| Gamma W-hat), delta-hat-dot = -||s|| Gamma Theta_delta "
                      "delta-hat, rho-hat-dot = -||s|| Gamma Theta_rho rho-hat (per-joint gains on the rows, as in "
                      "symbolic.control.fnnsmc): s^T W~ r cancels and the three trace terms of (26) become ||s|| sum_rows "
                      "gamma_j(row) x~_row^T (x*_row - x~_row), exactly (mod Theta_{x,j} iTheta_{x,j} = 1).",
                      "The per-joint adaptive laws do not give the trace terms.", inverses=jsym.theta_inverses())


def check_row_bounds(jsym: JointGainSymbols | None = None) -> CheckResult:
    """Per row: ``x~_r^T (x*_r - x~_r) <= t_r (a_r - t_r) = a_r^2/4 - (t_r - a_r/2)^2``.

    ``t_r = ||x~_r||``, ``a_r = ||x*_r||`` for every row ``r`` of ``x = W, delta, rho``.

    Lagrange's identity (Cauchy-Schwarz for the row), the exact split
    ``x~_r^T (x*_r - x~_r) - t_r (a_r - t_r) = (x~_r^T x*_r - t_r a_r)`` modulo ``t_r^2 = ||x~_r||^2``,
    and the completion of squares; so ``gamma_j x~_r^T (x*_r - x~_r) <= gamma_j a_r^2/4 <=
    gamma_max a_r^2/4``.

    Parameters
    ----------
    jsym : JointGainSymbols, optional
        Per-joint symbols (default: fresh :func:`joint_gain_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_full:step_row_bounds``, method ``"exact"`` (figure ``identities``: 3 per row).

    Raises
    ------
    ConfigError
        ``jsym`` is not a JointGainSymbols.
    """
    jsym = check_joint_symbols(jsym)
    sym = jsym.base
    items = []
    for k in PARAMS:
        xt, xs = sym.tilde(k), sym.star[k]
        for r in range(jsym.rows(k)):
            t, al = jsym.row_tilde_norm[k][r], jsym.row_star_norm[k][r]
            items += common.trace_bound_items(xt[r, :].T, xs[r, :].T, t, al, al)     # ||x*_r|| is its own bound
            items.append((common.square_completion(t, al), []))
    return _exact_all("lyapunov_full:step_row_bounds", items,
                      "For every row of W, delta, rho: x~_r^T (x*_r - x~_r) <= ||x~_r|| (||x*_r|| - ||x~_r||) "
                      "(Cauchy-Schwarz by Lagrange's identity, exact split mod ||x~_r||^2 = x~_r^T x~_r) = "
                      "||x*_r||^2/4 - (||x~_r|| - ||x*_r||/2)^2 (completion of squares): each row's leakage term is at most "
                      "gamma_j(r) ||x*_r||^2/4 <= max(gamma) ||x*_r||^2/4.", "A row bound fails.")


def check_row_norms(jsym: JointGainSymbols | None = None) -> CheckResult:
    """``sum_r ||x*_r||^2 = ||x*||_F^2`` (exact, modulo the row-norm definitions), so Assumption 1 bounds the rows' sum.

    With ``||x*||_F <= alpha_x``: ``max(gamma) sum_x sum_r ||x*_r||^2/4 <= max(gamma) eta``.

    Parameters
    ----------
    jsym : JointGainSymbols, optional
        Per-joint symbols (default: fresh :func:`joint_gain_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_full:step_row_norms``, method ``"exact"``.

    Raises
    ------
    ConfigError
        ``jsym`` is not a JointGainSymbols.
    """
    jsym = check_joint_symbols(jsym)
    sym = jsym.base
    items = []
    for k in PARAMS:
        xs, a = sym.star[k], jsym.row_star_norm[k]
        rels = [(a[r] ** 2 - ca.dot(xs[r, :], xs[r, :]), 1) for r in range(jsym.rows(k))]
        items.append((ca.dot(a, a) - _dot(xs, xs), rels))
    return _exact_all("lyapunov_full:step_row_norms", items,
                      "sum_rows ||x*_row||^2 = ||x*||_F^2 exactly for W, delta, rho, so Assumption 1 (||x*||_F <= "
                      "alpha_x) gives max(gamma) sum_x sum_rows ||x*_row||^2/4 <= max(gamma) eta.",
                      "The row norms do not sum to the Frobenius norm.")


def check_joint_robust_gains(jsym: JointGainSymbols | None = None) -> CheckResult:
    """The per-joint robust term (20) against the leakage bound ``max(gamma) eta ||s||``; per-joint ``Ks``.

    Exact identities:
    ``max(gamma) eta ||s|| - sum_j k_j s_j^2/||s|| = (max(gamma) eta - k_min) ||s|| + sum_j (k_min - k_j)
    s_j^2/||s|| + k_min (||s|| - s^T s/||s||)`` (the same with ``||s||_eps`` and the remainder
    ``k_min eps^2/||s||_eps``), and ``sum_j Ks_j s_j sgn_j - s^T (De + xi) = sum_j (Ks_j - k0) |s_j| +
    (k0 s^T sgn(s) - s^T (De + xi))`` with ``k0 = d_e + xi_0`` modulo ``s_j sgn_j = |s_j|``; the
    brackets are <= 0 / >= 0 when ``k_j >= k_min >= max(gamma) eta`` and ``Ks_j >= k0``
    (``lyapunov_step:Ks_dominates`` for the last one).

    Parameters
    ----------
    jsym : JointGainSymbols, optional
        Per-joint symbols (default: fresh :func:`joint_gain_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_full:step_robust_gains``, method ``"exact"`` (figure ``identities``: 3).

    Raises
    ------
    ConfigError
        ``jsym`` is not a JointGainSymbols.
    """
    jsym = check_joint_symbols(jsym)
    sym = jsym.base
    s, k, km, gm = sym.s, jsym.k_r, jsym.k_min, jsym.gamma_max
    eta = eta_expr(sym)
    sts = ca.dot(s, s)
    items = []
    for ns, ins, extra in ((sym.s_norm, sym.s_norm_inv, ca.SX(0)),
                           (sym.s_norm_eps, sym.s_norm_eps_inv, sym.eps ** 2)):
        lhs = gm * eta * ns - ca.dot(k, s * s) * ins
        rhs = ((gm * eta - km) * ns + ca.dot(km - k, s * s) * ins + km * (ns - (sts + extra) * ins)
               + km * extra * ins)
        items.append((lhs - rhs, []))
    k0 = sym.d_e + sym.xi_0
    lhs = ca.dot(jsym.Ks, s * sym.sgn) - ca.dot(s, sym.De + sym.xi)
    rhs = ca.dot(jsym.Ks - k0, sym.s_abs) + (k0 * ca.dot(s, sym.sgn) - ca.dot(s, sym.De + sym.xi))
    items.append((lhs - rhs, [(s * sym.sgn - sym.s_abs, jsym.Ks - k0)]))
    return _exact_all("lyapunov_full:step_robust_gains", items,
                      "max(gamma) eta ||s|| - s^T K_r s/||s|| = (max(gamma) eta - min(k_r)) ||s|| + sum_j (min(k_r) - "
                      "k_r,j) s_j^2/||s|| + min(k_r) (||s|| - s^T s/||s||) (= 0; with ||s||_eps the remainder min(k_r) eps^2/||s||_eps), and s^T Ks sgn(s) - "
                      "s^T (De + xi) = sum_j (Ks_j - d_e - xi_0) |s_j| + [(d_e + xi_0) ||s||_1 - s^T (De + "
                      "xi)], exactly: with min(k_r) >= max(gamma) eta and min(Ks) >= d_e + xi_0 every bracket has the sign the chain "
                      "needs.", "A robust-gain identity fails.")


# ---------------------------------------------------------------------------------------------
# the gain condition, the chain and the final claims

def check_gain_condition(bounds: LyapunovBounds | None = None) -> CheckResult:
    """``lyapunov_full:gain_condition``: ``min(k_r) >= max(gamma) eta`` for the given gains.

    Parameters
    ----------
    bounds : LyapunovBounds, optional
        Gains and bounds (default ``LyapunovBounds()``).

    Returns
    -------
    CheckResult
        Method ``"exact"``; figures ``k_r``, ``k_min``, ``gamma_max``, ``eta``, ``gamma_max_eta`` [N m].

    Raises
    ------
    ConfigError
        ``bounds`` is not a LyapunovBounds.
    """
    bounds = LyapunovBounds() if bounds is None else check_instance("bounds", bounds, LyapunovBounds)
    kr_ok = bounds.gain_condition
    ks_ok = bounds.Ks_condition
    ok = kr_ok and ks_ok
    kr = bounds.robust_gains()
    figures = {"k_r": kr.tolist(), "k_min": bounds.k_min, "gamma_max": bounds.gamma_max, "eta": bounds.eta,
               "gamma_max_eta": bounds.gamma_max * bounds.eta}
    detail = (f"min(k_r) = {bounds.k_min:.6g} N m {'>=' if kr_ok else '<'} max(gamma) eta = "
              f"{bounds.gamma_max * bounds.eta:.6g} N m: the leakage of (22) adds at most max(gamma) eta ||s|| to "
              "Vdot and the robust term removes at least min(k_r) ||s||")
    if kr_ok:
        detail += "."
    elif bounds.robust_term == "printed":
        detail += (": with the printed sign of (20) (-k_r s/||s||) the robust term adds k_r ||s|| instead of removing it "
                   "(k_r counted negative): the chain does not close.")
    else:
        detail += (": the per-joint chain does not close (k_r = gamma_j eta per joint falls short when the gammas "
                   "differ; robust_gain = max(gamma) eta meets it).")
    cex = None if kr_ok else {"k_r": kr.tolist(), "gamma": bounds.joint_vector("gamma").tolist(), "eta": bounds.eta}
    if bounds.switching_gain is not None:   # the gains' own Ks (None: the theorem's Ks = d_e + xi_0, nothing to check)
        figures.update(Ks=bounds.switching_gains().tolist(), Ks_min=bounds.Ks_min, Ks_required=bounds.Ks_required,
                       d_e=bounds.d_e, xi_0=bounds.xi_0)
        detail += (f" min(Ks) = {bounds.Ks_min:.6g} N m {'>=' if ks_ok else '<'} d_e + xi_0 = "
                   f"{bounds.Ks_required:.6g} N m" + (": Ks sgn(s) dominates De + xi (26)-(27)." if ks_ok else
                                                      ": Ks sgn(s) does not dominate De + xi, (27) fails."))
        if not ks_ok:
            cex = dict(cex or {}, Ks=bounds.switching_gains().tolist(), d_e=bounds.d_e, xi_0=bounds.xi_0)
    return _result("lyapunov_full:gain_condition", ok, detail, figures, cex)


def _joint_chain_terms(jsym: JointGainSymbols, variant: str) -> list:
    """The terms of the per-joint ``Vdot + s^T Kp s`` with the step or fact that signs each one."""
    sym = jsym.base
    s = sym.s
    ns, ins = _norm_and_inverse(sym, variant)
    gm, km = jsym.gamma_max, jsym.k_min
    terms = [common.skew_term(sym)]
    for k in PARAMS:
        xt, xs = sym.tilde(k), sym.star[k]
        for r in range(jsym.rows(k)):
            g = jsym.gamma[jsym.joint_of_row(r)]
            t, a = jsym.row_tilde_norm[k][r], jsym.row_star_norm[k][r]
            terms += common.leakage_terms(f"{k}_{r}", g, ns, xt[r, :], xs[r, :], t, a,
                                          "lyapunov_full:step_row_bounds", "lyapunov_full:step_row_bounds")
            terms.append((f"gamma_max_{k}_{r}", ns * (g - gm) * a ** 2 / 4, "<= 0", "gamma_j <= max(gamma)"))
        terms.append((f"assumption1_{k}", ns * gm * (ca.dot(jsym.row_star_norm[k], jsym.row_star_norm[k])
                                                     - sym.alpha[k] ** 2) / 4, "<= 0",
                      "lyapunov_full:step_row_norms + Assumption 1"))
    terms.append(("gain_condition", (gm * eta_expr(sym) - km) * ns, "<= 0", "lyapunov_full:gain_condition"))
    terms.append(("k_min", ca.dot(km - jsym.k_r, s * s) * ins, "<= 0", "lyapunov_full:step_robust_gains"))
    terms.append(common.unit_term("unit", km, sym, ns, ins, sym.eps ** 2 if variant == "eps" else ca.SX(0)))
    k0 = sym.d_e + sym.xi_0
    terms.append(("Ks_joints", -ca.dot(jsym.Ks - k0, s * sym.sgn), "<= 0", "lyapunov_full:step_robust_gains"))
    terms.append(common.robust_chain_term(sym, k0))
    return terms


def _joint_chain_remainder(jsym: JointGainSymbols, variant: str) -> tuple:
    if variant == "eps":
        sym = jsym.base
        return jsym.k_min * sym.eps ** 2 * sym.s_norm_eps_inv, "+min(k_r) eps^2/||s||_eps (<= min(k_r) eps)"
    return ca.SX(0), "0"


def joint_chain_holds(jsym: JointGainSymbols | None, variant: str) -> bool:
    """Exact identity ``Vdot + s^T Kp s = sum of the signed terms + remainder`` with per-joint gains.

    Parameters
    ----------
    jsym : JointGainSymbols or None
        Per-joint symbols (None: fresh :func:`joint_gain_symbols`).
    variant : {"corrected", "eps"}
        Norm in (20) and (22).

    Returns
    -------
    bool
        True when the identity is exact (modulo ``Theta_{x,j} iTheta_{x,j} = 1``).

    Raises
    ------
    ConfigError
        ``jsym`` is not a JointGainSymbols or ``variant`` is not one of :data:`JOINT_VARIANTS`.
    """
    jsym = check_joint_symbols(jsym)
    check_joint_variant(variant)
    return common.chain_identity(joint_vdot_margin(jsym, variant), _joint_chain_terms(jsym, variant),
                                 _joint_chain_remainder(jsym, variant)[0], jsym.theta_inverses())


_FULL_FINAL_NAMES = {"corrected": "lyapunov_full:final_claim", "eps": "lyapunov_full:final_claim_eps"}


def check_full_final_claim(variant: str = "corrected", bounds: LyapunovBounds | None = None,
                           samples: int | None = None, *, seed: int = 0,
                           jsym: JointGainSymbols | None = None, model: RobotModel | None = None,
                           name_prefix: str = "lyapunov_full:") -> CheckResult:
    """``Vdot <= -s^T Kp s`` for ``compensation="full"`` with per-joint gains (``+ min(k_r) eps`` for ``"eps"``).

    The exact chain (:func:`joint_chain_holds`), the gain condition ``min(k_r) >= max(gamma) eta``
    of ``bounds``, then the search of :func:`search_counterexample` with ``per_joint=True`` on the
    derived paper arm.  When the condition holds the claim is proved (method ``"exact"``; the
    search is a consistency check); when it fails the search decides (method ``"sampled"``) and a
    counterexample is reported.

    Parameters
    ----------
    variant : {"corrected", "eps"}
        Norm in (20) and (22): exact, or the toolkit's ``||s||_eps``.
    bounds : LyapunovBounds, optional
        Bounded sets and gains (scalars or per joint; default ``LyapunovBounds()``).
    samples : int, optional
        Random samples of the search (default 4000).
    seed : int
        Seed of the search.
    jsym : JointGainSymbols, optional
        Per-joint symbols (default: fresh :func:`joint_gain_symbols`).
    model : RobotModel, optional
        The arm of the search (default: the derived paper arm), with ``jsym.n`` joints.
    name_prefix : str
        Prefix of the result's name (``"lyapunov_paper:"`` for the same chain after the paper's (17)).

    Returns
    -------
    CheckResult
        ``lyapunov_full:final_claim`` / ``lyapunov_full:final_claim_eps``; figures
        ``chain_identity_exact``, ``gain_condition``, ``k_min``, ``gamma_max_eta``, ``remainder``,
        ``terms``, ``search_max_margin`` [W], the search counts, ``cex_margin``, ``bounds``, ``sizes``
        (and ``k_min_eps`` for ``"eps"``).

    Raises
    ------
    ConfigError
        ``variant`` not one of :data:`JOINT_VARIANTS`, ``bounds`` not a LyapunovBounds (or for
        another joint count), ``samples`` not an integer >= 1, ``jsym`` not a JointGainSymbols.
    """
    check_joint_variant(variant)
    jsym = check_joint_symbols(jsym)
    bounds, samples = common.claim_inputs(bounds, samples)
    name = name_prefix + _FULL_FINAL_NAMES[variant].split(":", 1)[1]
    arm = "paper arm" if model is None else model.name
    chain_ok = joint_chain_holds(jsym, variant)
    cond = bounds.gain_condition and bounds.Ks_condition
    res = search_counterexample(variant, bounds, samples, seed=seed, jsym=jsym, model=model)
    layer = bounds.boundary_layer_allowance
    allowance = (bounds.k_min * bounds.eps if variant == "eps" else 0.0) + layer
    excess = res.max_margin - allowance
    found = excess > CEX_MARGIN
    head = {"chain_identity_exact": chain_ok, "gain_condition": cond, "k_min": bounds.k_min,
            "gamma_max_eta": bounds.gamma_max * bounds.eta, "remainder": _joint_chain_remainder(jsym, variant)[1]}
    if bounds.switching_gain is not None:
        head.update(Ks_condition=bounds.Ks_condition, Ks_min=bounds.Ks_min, Ks_required=bounds.Ks_required)
    figures = common.claim_figures(head, _joint_chain_terms(jsym, variant), res, bounds, jsym.base)
    claim = "Vdot <= -s^T Kp s" if variant == "corrected" else "Vdot <= -s^T Kp s + min(k_r) eps"
    if variant == "eps":
        figures["k_min_eps"] = allowance - layer
        figures["search_max_margin_minus_k_min_eps"] = excess
    if bounds.phi is not None:
        # sat/tanh(s/phi) for sign(s): s_j sat(s_j/phi) >= |s_j| - phi/4 (tanh: - 0.2785 phi), so the chain's Ks
        # terms give up at most the boundary_layer_allowance; the exact chain is for sign(s), the search decides
        figures["boundary_layer_allowance"] = layer
        claim += " + boundary layer"
        cond = False
    law = ("compensation='paper' (the FNN learns the lumped f; the closed loop (21) is the same)"
           if name_prefix == "lyapunov_paper:" else "compensation='full' (FNN on the model mismatch Delta)")
    head = (f"{law}, per-joint gains (diagonal Theta_x, Gamma, K_r, "
            f"Ks){', ||s||_eps in (20), (22)' if variant == 'eps' else ''}: Vdot + s^T Kp s = 1/2 s^T (Mdot - 2C) s + "
            "sum_rows gamma_j ||s|| [x~_r^T(x*_r - x~_r) - ||x~_r||(||x*_r|| - ||x~_r||)] - sum_rows gamma_j ||s|| "
            "(||x~_r|| - ||x*_r||/2)^2 + ||s|| sum_rows (gamma_j - max gamma) ||x*_r||^2/4 + ||s|| max(gamma) sum_x "
            "(sum_rows ||x*_r||^2 - alpha_x^2)/4 + (max(gamma) eta - min(k_r)) ||s|| + sum_j (min(k_r) - k_r,j) "
            "s_j^2/||s|| - sum_j (Ks_j - d_e - xi_0) |s_j| - [(d_e + xi_0) ||s||_1 - s^T (De + xi)] + "
            f"{figures['remainder']} ({'exact' if chain_ok else 'identity FAILED'}, mod Theta iTheta = 1). ")
    if chain_ok and cond:
        ok = not found
        detail = head + (f"Each term is = 0 or <= 0 by the step in figures.terms under Assumption 1 and min(k_r) = "
                         f"{bounds.k_min:.6g} >= max(gamma) eta = {bounds.gamma_max * bounds.eta:.6g}: {claim} holds. "
                         f"The search ({res.samples} evaluations on the {arm}) found max margin "
                         f"{res.max_margin:.3e}" + (f" - min(k_r) eps = {excess:.3e}" if variant == "eps" else "")
                         + f" {'<=' if ok else '>'} {CEX_MARGIN}.")
        return _result(name, ok, detail, figures, None, "exact")
    cex = common.claim_counterexample(res, bounds) if found else None
    if not chain_ok:
        why = "the chain identity fails"
    elif not bounds.gain_condition:
        why = f"min(k_r) = {bounds.k_min:.6g} < max(gamma) eta = {bounds.gamma_max * bounds.eta:.6g} (gain_condition)"
    elif not bounds.Ks_condition:
        why = f"min(Ks) = {bounds.Ks_min:.6g} < d_e + xi_0 = {bounds.Ks_required:.6g} (gain_condition)"
    else:
        why = (f"sgn = {bounds.sgn}(s/phi) (phi = {bounds.phi:g}): the exact chain is for sign(s); the boundary layer "
               f"may add up to {layer:.3e} (LyapunovBounds.boundary_layer_allowance)")
    detail = head + f"The chain does not prove {claim}: {why}; the search decides: "
    detail += (f"counterexample with Vdot + s^T Kp s = {res.max_margin:.4e} ({res.random_samples} random samples + "
               f"{res.ascent_evaluations} ascent evaluations, {arm})." if found else
               f"no margin above {CEX_MARGIN} found (max {excess:.3e}).")
    return _result(name, not found, detail, figures, cex, "sampled", res.samples)


def lyapunov_full_steps(jsym: JointGainSymbols | None = None, *, gains: FNNSMCGains | None = None,
                        model: RobotModel | None = None) -> list:
    """The exact steps of the chain for ``compensation="full"`` with per-joint gains (no search).

    Parameters
    ----------
    jsym : JointGainSymbols, optional
        Per-joint symbols (default: fresh :func:`joint_gain_symbols`).
    gains : FNNSMCGains, optional
        Gains whose ``Lambda`` the controller check uses (default: the paper's ``Lambda``).
    model : RobotModel, optional
        Model of the controller check (default: the derived paper arm without friction).

    Returns
    -------
    list of CheckResult
        ``lyapunov_full:step_*`` in the order of the proof.

    Raises
    ------
    ConfigError
        ``jsym`` is not a JointGainSymbols, ``gains`` not an FNNSMCGains.
    ModelError
        ``model`` is not a RobotModel.
    """
    jsym = check_joint_symbols(jsym)
    out = check_full_error_dynamics(jsym.base)
    out.append(check_full_law_matches_controller(gains, model))
    for step in (check_joint_derivative, check_joint_vdot, check_joint_adaptive_laws, check_row_bounds,
                 check_row_norms, check_joint_robust_gains):
        out.append(step(jsym))
    return out


def lyapunov_full_checks(bounds: LyapunovBounds | None = None, samples: int | None = None, *, seed: int = 0,
                         gains: FNNSMCGains | None = None) -> list:
    """The machine-checked chain of ``compensation="full"`` (scalar or per-joint gains).

    :func:`lyapunov_full_steps`, :func:`check_gain_condition`, then :func:`check_full_final_claim`
    for the exact norm and for the toolkit's ``||s||_eps``.  The steps the two chains share
    without any gain in them (Property 2 ``lyapunov_step:skew_free``, the unit vector
    ``lyapunov_step:s_unit``, ``lyapunov_step:Ks_dominates``, the rule mismatch
    ``lyapunov_step:r_mismatch_absorbed``) are those of :func:`lyapunov_steps`.

    Assumptions: the mismatch ``Delta`` is approximated by the FNN on the compact set of the
    motion, ``Delta = W* r(x, delta*, rho*) + xi`` with ``||xi|| <= xi_0`` ((10)-(11) with ``Delta`` for
    f; ``xi`` also holds the rule mismatch ``W*(r* - r-hat)`` and what a continuous FNN cannot
    represent, e.g. a Coulomb-friction jump of ``F - F_R``); Assumption 1 on ``W*``, ``delta*``,
    ``rho*`` (bounds ``alpha_x``); Property 2; ``||De|| <= d_e``; ``min(Ks) >= d_e + xi_0``;
    ``min(k_r) >= max(gamma) eta``.

    Parameters
    ----------
    bounds : LyapunovBounds, optional
        Bounded sets and gains for the searches (default ``LyapunovBounds()``).
    samples : int, optional
        Random samples per search (default 4000).
    seed : int
        Seed of the searches.
    gains : FNNSMCGains, optional
        The controller gains whose ``Lambda`` the controller check uses (default: the paper's).

    Returns
    -------
    list of CheckResult
        ``lyapunov_full:step_*``, ``lyapunov_full:gain_condition``, ``lyapunov_full:final_claim``,
        ``lyapunov_full:final_claim_eps``.

    Raises
    ------
    ConfigError
        ``bounds`` is not a LyapunovBounds (or not for 2 joints), ``samples`` not an integer >= 1,
        ``gains`` not an FNNSMCGains.
    """
    jsym = joint_gain_symbols(lyapunov_symbols())
    out = lyapunov_full_steps(jsym, gains=gains)
    out.append(check_gain_condition(bounds))
    for variant in JOINT_VARIANTS:
        out.append(check_full_final_claim(variant, bounds, samples, seed=seed, jsym=jsym))
    return out
