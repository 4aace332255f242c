"""Machine check of the Lyapunov proof of Theorem 1 (Section III.B, eqs. (12)-(28)).

The proof is rebuilt symbolically (CasADi SX) and every step is checked as an *exact polynomial
identity* with the canonical form of :mod:`symbolic.verify.canonical`, plus named sign facts:

* the closed loop (14), (15), (21) from the plant (1) and the control law (17);
* ``V`` of (23) and its time derivative by the chain rule, compared with (24) and (25);
* Property 2 (``Mdot - 2C`` skew) in (25), on free symbols and on the derived paper arm;
* the cancellations that the adaptive laws (22) (shape-corrected) and the integral term buy;
* the inequalities of (26)-(28): the trace (Cauchy-Schwarz) inequality, the completion of squares
  and the domination of ``De + xi`` by ``Ks sgn(s)``;
* the final claim ``Vdot <= -s^T Kp s`` with the robust term (20) as printed and corrected.

Sizes and symbols
-----------------
``n = 2`` joints, ``N = 3`` rules, ``n_in = 2`` FNN inputs with ``m = 3`` memberships each (small
concrete sizes; every *entry* is a free symbol, so the identities hold for all values).  ``M``
(symmetric), ``Mdot`` (symmetric), ``C``, ``P`` (symmetric), ``Kp`` (diagonal), ``Lambda``
(diagonal), ``G``, ``F``, the nominal model ``M_R, C_R, G_R, F_R``, the optimal parameters
``W*, delta*, rho*``, the approximation error ``xi``, the disturbance ``De`` and the rule vector
``r`` are free symbols; ``Theta_*`` and ``gamma`` are free positive scalars (the paper's
"diagonal" ``Theta``'s are all ``10 I``, and ``1/(2 Theta_w)`` in (23) only parses for a scalar).

The non-polynomial atoms are fresh symbols with their defining relations as side conditions:
``ns = ||s||`` (``ns^2 = s^T s``, ``ns >= 0``), ``ins = 1/||s||`` (``ins ns = 1``), ``sgn_i``
with ``s_i sgn_i = a_i = |s_i|`` (``a_i >= 0``, ``a_i^2 = s_i^2``), ``iTheta = 1/Theta``
(``iTheta Theta = 1``), the norms ``||x~||``, ``||x*||``, ``||De||``, ``||xi||`` (squares equal
to the sums of squares, non-negative), and ``sdot`` with the closed-loop relation
``M sdot = (21)``.  An identity ``E = 0`` "modulo the relations" is certified by explicit
cofactors: ``E - sum_k c_k g_k`` is the zero polynomial (a relation ``inv * base = 1`` is
eliminated by the substitution ``inv = 1/base``, see :func:`identity_holds`).  Each inequality
step is an identity plus named elementary facts (a square is >= 0, a norm is >= 0, sqrt is
monotone, the hypotheses ``||W*|| <= alpha_w``, ``||De|| <= d_e``, ``||xi|| <= xi_0``,
``Ks >= d_e + xi_0``).

The final claims are checked twice: as a chain ``Vdot + s^T Kp s = sum of terms`` (an exact
identity) whose terms are each ``= 0`` or ``<= 0`` by a step above, and by a search for
counterexamples over the bounded sets (:func:`symbolic.verify.counterexample.search_counterexample`:
random samples, then projected gradient ascent from the best ones) on the *real* derived paper
arm, where ``Vdot`` is evaluated from the same symbolic derivation with ``||s||``, ``sign``,
``1/Theta`` and the arm's ``M(q)``, ``C(q, qdot)``, ``Mdot(q, qdot)`` substituted.

Modules: the symbols and the derivation of ``V`` and ``Vdot`` are in
:mod:`symbolic.verify.lyapunov_derivation`, the bounded sets and the counterexample search in
:mod:`symbolic.verify.counterexample`, the exact identity test and the pieces of the steps that both
chains share in :mod:`symbolic.verify.lyapunov_common`, the chain of ``compensation="full"`` with
per-joint gains (checks ``lyapunov_full:*``) in :mod:`symbolic.verify.lyapunov_full`; this module checks
the paper's steps and final claims.  The public names of all of them stay importable from here.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from symbolic.verify import lyapunov_common as common
from symbolic.verify.canonical import NotPolynomial, is_zero
from symbolic.verify.checkresult import CheckResult
from symbolic.verify.counterexample import (CEX_MARGIN, LyapunovBounds, SearchResult, joint_margin_function,
                                            point_vector, search_counterexample, vdot_margin_function)
from symbolic.errors import ConfigError, check_instance, check_model, check_nonnegative
from symbolic.verify.lyapunov_common import identity_holds
from symbolic.verify.lyapunov_common import exact as _exact
from symbolic.verify.lyapunov_common import exact_all as _exact_all
from symbolic.verify.lyapunov_common import lagrange as _lagrange
from symbolic.verify.lyapunov_common import misprint as _misprint
from symbolic.verify.lyapunov_common import result as _result
from symbolic.verify.lyapunov_common import witness as _witness
from symbolic.verify.lyapunov_derivation import (JOINT_VARIANTS, PARAMS, VARIANTS, JointGainSymbols, LyapunovSymbols,
                                                 adaptive_laws, closed_loop_rhs, eta_expr, joint_gain_symbols,
                                                 joint_vdot_margin, lyapunov_derivative, lyapunov_function,
                                                 lyapunov_symbols, raw_derivative, robust_term, vdot_margin)
from symbolic.verify.lyapunov_derivation import check_symbols as _check_symbols
from symbolic.verify.lyapunov_derivation import check_variant as _check_variant
from symbolic.verify.lyapunov_derivation import fnn_output
from symbolic.verify.lyapunov_derivation import frobenius_dot as _dot
from symbolic.verify.lyapunov_derivation import norm_and_inverse as _norm_and_inverse
from symbolic.verify.lyapunov_full import (check_full_error_dynamics, check_full_final_claim,
                                           check_full_law_matches_controller, check_gain_condition,
                                           check_joint_adaptive_laws, check_joint_derivative, check_joint_robust_gains,
                                           check_joint_vdot, check_row_bounds, check_row_norms, joint_chain_holds,
                                           lyapunov_full_checks, lyapunov_full_steps)
from symbolic.paper_data import DE_AMPLITUDE, DE_OMEGA, KS
from symbolic.model.robot import RobotModel, paper_arm

__all__ = [
    "identity_holds",
    "check_error_dynamics",
    "check_estimate_equations",
    "check_derivative",
    "check_vdot",
    "check_skew",
    "check_skew_paper_arm",
    "check_integral_cancels",
    "check_adaptive_cancellations",
    "check_law_shapes",
    "check_unit_vector",
    "check_completion_of_squares",
    "check_trace_inequality",
    "check_robust_domination",
    "check_rule_mismatch",
    "check_paper_gains",
    "chain_holds",
    "check_final_claim",
    "lyapunov_steps",
    "lyapunov_checks",
    # defined in symbolic.verify.lyapunov_full (the chain of compensation="full"); importable from here as before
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
    # defined in symbolic.verify.lyapunov_derivation and symbolic.verify.counterexample; importable from here as before
    "PARAMS",
    "VARIANTS",
    "LyapunovSymbols",
    "lyapunov_symbols",
    "eta_expr",
    "robust_term",
    "adaptive_laws",
    "closed_loop_rhs",
    "lyapunov_function",
    "lyapunov_derivative",
    "vdot_margin",
    "LyapunovBounds",
    "SearchResult",
    "CEX_MARGIN",
    "vdot_margin_function",
    "search_counterexample",
    "point_vector",
    "JOINT_VARIANTS",
    "JointGainSymbols",
    "joint_gain_symbols",
    "joint_vdot_margin",
    "joint_margin_function",
]


# ---------------------------------------------------------------------------------------------
# steps: the closed loop (14), (15), (21)

def check_error_dynamics(sym: LyapunovSymbols | None = None) -> list:
    """(14), (15), (21): the error dynamics from the plant (1) and the control law (17).

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    list of CheckResult
        ``lyapunov_step:error_dynamics_14`` (14) along (1); ``lyapunov_step:error_dynamics_21``
        (17) into (14) gives the second line of (21) when ``f - f_hat = W~ r + xi``, with
        ``f = M qdd_d + (M Lambda + C) qd_d + C Lambda q_d + (F - F_R) + (G - G_R)
        - (M - M_R) Lambda qdot - (C - C_R) Lambda q`` (= (16) for an exact nominal model);
        ``printed_eq:15`` (15) with ``f`` of (16); ``printed_eq:21`` the first line of (21).

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    p = common.plant_level(sym)
    M, C, lam = sym.M, sym.C, sym.Lambda
    s, sdot, plant = p["s"], p["sdot"], p["plant"]
    qd, qdd_d, qdd_des = sym.q_des, sym.qdot_des, sym.qddot_des
    rhs14 = (ca.mtimes(M, qdd_des) + ca.mtimes(ca.mtimes(M, lam) + C, qdd_d) + ca.mtimes(ca.mtimes(C, lam), qd)
             + sym.F + sym.G - ca.mtimes(ca.mtimes(M, lam), sym.qdot) - ca.mtimes(ca.mtimes(C, lam), sym.q)
             - sym.tau + sym.De)
    out = [_exact("lyapunov_step:error_dynamics_14", ca.mtimes(M, sdot) + ca.mtimes(C, s) - rhs14,
                  "(14) holds along the plant (1): M sdot + C s equals its right-hand side, exactly, modulo "
                  "the relation (1) (M, C, G, F, Lambda free symbols).",
                  "(14) does not follow from (1).", relations=[(plant, -1)])]
    # (17) into (14) -> (21), with f - f_hat = W~ r + xi
    f_hat = fnn_output(sym, sym.hat["W"])                                                    # (18) corrected
    comp_R = sym.F_R + sym.G_R - ca.mtimes(ca.mtimes(sym.M_R, lam), sym.qdot) - ca.mtimes(ca.mtimes(sym.C_R, lam), sym.q)
    f = common.lumped_f(sym)
    approx = f - fnn_output(sym, sym.star["W"]) - sym.xi                                     # (10): f = W* r + xi
    plant17 = ca.substitute(plant, sym.tau, common.law_17(sym, s, comp_R))                  # (17)
    out.append(_exact(
        "lyapunov_step:error_dynamics_21", ca.mtimes(M, sdot) - common.closed_loop_21(sym, s),
        "Substituting (17) into the plant (1) gives M sdot = W~ r - (Kp + C) s - tau_s - P int(s) + De + xi "
        "(second line of (21)) exactly, modulo (1) and f - f_hat = W~ r + xi, for the lumped "
        "f = M qdd_d + (M Lambda + C) qd_d + C Lambda q_d + (F - F_R) + (G - G_R) - (M - M_R) Lambda qdot "
        "- (C - C_R) Lambda q, which is (16) when the nominal model is exact.",
        "(21) does not follow from (1) and (17).", relations=[(plant17, -1), (approx, 1)]))
    # printed (15) with f of (16) and an exact nominal model
    f16 = ca.mtimes(M, qdd_des) + ca.mtimes(ca.mtimes(M, lam) + C, qdd_d) + ca.mtimes(ca.mtimes(C, lam), qd)
    # residual of (15) after using (1): (M sdot from (1)) - (f16 - tau + De - C s)
    msdot = rhs14 - ca.mtimes(C, s)   # = M sdot along (1)
    res15 = (f16 - sym.tau + sym.De - ca.mtimes(C, s)) - msdot
    out.append(_misprint(
        "printed_eq:15", res15,
        "(15) M sdot = f(x) - tau + De - C s with f of (16) misses F + G - M Lambda qdot - C Lambda q "
        "(printed minus derived = -(F + G - M Lambda qdot - C Lambda q)); these are the terms the model "
        "compensation F + G_R - M_R Lambda qdot - C_R Lambda q of (17) cancels, so (15) holds only with tau "
        "read as tau minus that compensation. The toolkit lumps them into f (see error_dynamics_21).",
        {"missing_terms": "F + G - M Lambda qdot - C Lambda q"}))
    # printed first line of (21): "... + D_e Cs" read as "+ De + C s"
    line1_printed = f - (sym.tau_s + ca.mtimes(sym.Kp, s) + f_hat + ca.mtimes(sym.P, sym.sigma)) + sym.De + ca.mtimes(C, s)
    line1_derived = f - (sym.tau_s + ca.mtimes(sym.Kp, s) + f_hat + ca.mtimes(sym.P, sym.sigma)) + sym.De - ca.mtimes(C, s)
    ok_derived = identity_holds(ca.mtimes(M, sdot) - line1_derived, relations=[(plant17, -1)])
    out.append(_misprint(
        "printed_eq:21", line1_printed - line1_derived,
        "the first line of (21) prints '+ D_e Cs': the operator before C s is missing; the derivation gives "
        "'+ De - C s' (printed '+ C s' minus derived = 2 C s). The second line of (21) is right "
        f"(error_dynamics_21); the corrected first line {'holds' if ok_derived else 'FAILS'} exactly along (1).",
        {"first_line_corrected_holds": ok_derived}))
    return out


def check_estimate_equations(sym: LyapunovSymbols | None = None) -> list:
    """(18), (19): the estimate ``f_hat`` and the estimation error.

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    list of CheckResult
        ``printed_eq:18`` (``f_hat = W~ r`` as printed; ``W-hat r`` is meant) and ``printed_eq:19``
        (``f* - f_hat = W~ r + xi`` as printed; ``f - f_hat`` is meant).

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    Wt, Wh, Ws, r, xi = sym.tilde("W"), sym.hat["W"], sym.star["W"], sym.r, sym.xi
    f = ca.mtimes(Ws, r) + xi                      # (10) with the proof's fixed r
    f_star = ca.mtimes(Ws, r)
    target = ca.mtimes(Wt, r) + xi                 # right-hand side of (19)
    res18 = (f - ca.mtimes(Wt, r)) - target        # (19) with f_hat = W~ r as printed in (18)
    res19 = (f_star - ca.mtimes(Wh, r)) - target   # (19) as printed: f* - f_hat
    ok_corr = bool(is_zero((f - ca.mtimes(Wh, r)) - target))
    return [
        _misprint("printed_eq:18", res18,
                  "(18) prints f_hat = W~ r (W-tilde); with it f - f_hat = W-hat r + xi, not W~ r + xi as (19)/(21) "
                  "need (printed minus derived = (2 W-hat - W*) r). With f_hat = W-hat r the identity f - f_hat = W~ r + xi "
                  f"{'holds' if ok_corr else 'FAILS'} exactly.", {"corrected_holds": ok_corr}),
        _misprint("printed_eq:19", res19,
                  "(19) prints f~ = f* - f_hat = W~ r + xi; since f* = W* r, f* - f_hat = W~ r exactly (no xi): "
                  "the left side must be f - f_hat (f = f* + xi, (10)); printed minus derived = -xi.",
                  {"corrected_holds": ok_corr}),
    ]


# ---------------------------------------------------------------------------------------------
# steps: V and its derivative (23)-(25)

def check_derivative(sym: LyapunovSymbols | None = None) -> CheckResult:
    """(24): the chain-rule derivative of (23) equals the printed (24).

    ``dV/dt = s^T M sdot + 1/2 s^T Mdot s + s^T P sigma + sum_x 1/Theta_x tr(x~^T x~dot)`` with
    ``x~dot = -x-hat-dot`` (generic rates; needs ``M`` and ``P`` symmetric).

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_step:derivative_24``, method ``"exact"``.

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    printed = common.subtract_traces(sym, common.derivative_24_terms(sym), sym.hat_dot)
    return _exact("lyapunov_step:derivative_24", raw_derivative(sym, sym.hat_dot) - printed,
                  "The time derivative of V (23) by the chain rule (state s, int(s), W-hat, delta-hat, rho-hat "
                  "with generic rates, and M(t)) equals the printed (24) exactly (M, P symmetric, W* etc. "
                  "constant, x~dot = -x-hat-dot).", "The derivative of (23) differs from the printed (24).")


def check_vdot(sym: LyapunovSymbols | None = None) -> list:
    """(25): Vdot along the closed loop (21), and the printed signs of its trace terms.

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    list of CheckResult
        ``lyapunov_step:vdot_25`` (``Vdot = -s^T Kp s + 1/2 s^T (Mdot - 2C) s - s^T tau_s + s^T (De +
        xi) + s^T W~ r - sum_x 1/Theta_x tr(x~^T x-hat-dot)``, generic tau_s and rates, and free of
        ``sdot``) and ``printed_eq:25`` (the printed ``- 1/Theta tr(x~^T x~dot)``).

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    vd = lyapunov_derivative(sym, None)
    derived = common.subtract_traces(sym, common.vdot_25_terms(sym), sym.hat_dot)
    printed = common.subtract_traces(sym, common.vdot_25_terms(sym),                  # "- tr(x~^T x~dot)"
                                     {k: -sym.hat_dot[k] for k in PARAMS})
    free_of_sdot = bool(is_zero(ca.jacobian(vd, sym.sdot)))
    r1 = _exact("lyapunov_step:vdot_25", vd - derived,
                "Substituting (21) into (24) (relation M sdot = rhs(21), cofactor s) gives exactly "
                "Vdot = -s^T Kp s + 1/2 s^T (Mdot - 2C) s - s^T tau_s + s^T (De + xi) + s^T W~ r "
                "- sum_x tr(x~^T x-hat-dot)/Theta_x, free of sdot.",
                "Vdot along (21) differs from the derived (25).", figures={"free_of_sdot": free_of_sdot})
    r1 = common.require_free_of_sdot(r1, free_of_sdot)
    r2 = _misprint("printed_eq:25", printed - derived,
                   "(25) prints '- 1/Theta_w tr(W~^T W~dot)' (and the same for delta, rho) right after "
                   "'since W~dot = -W-hat-dot'; (24) gives + tr(W~^T W~dot)/Theta_w = - tr(W~^T W-hat-dot)/Theta_w: "
                   "the dot must sit on the hat (printed minus derived = 2 sum tr(x~^T x-hat-dot)/Theta_x). "
                   "The rest of (25) is right (vdot_25); (26) then proceeds with the hat form.")
    return [r1, r2]


def check_skew(sym: LyapunovSymbols | None = None) -> CheckResult:
    """Property 2 in (25): ``1/2 s^T (Mdot - 2C) s = 0`` on free symbols.

    Hypothesis: ``Mdot = C + C^T`` (for symmetric ``M`` this is equivalent to ``Mdot - 2C``
    skew-symmetric, eq. (3)); entered as the relation ``Mdot - C - C^T = 0`` with cofactor
    ``1/2 s s^T``.

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_step:skew_free``, method ``"exact"``.

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    s = sym.s
    term = 0.5 * ca.mtimes([s.T, sym.Mdot - 2 * sym.C, s])
    rel = sym.Mdot - sym.C - sym.C.T
    return _exact("lyapunov_step:skew_free", term,
                  "1/2 s^T (Mdot - 2C) s = 0 exactly for free M, C, given Property 2 as Mdot = C + C^T "
                  "(equivalent to (3) for symmetric M).",
                  "1/2 s^T (Mdot - 2C) s does not vanish under Mdot = C + C^T.",
                  relations=[(rel, 0.5 * ca.mtimes(s, s.T))])


def check_skew_paper_arm(model: RobotModel | None = None) -> CheckResult:
    """Property 2 in (25) on a real model: ``x^T (Mdot(q, qdot) - 2 C(q, qdot)) x = 0``.

    Exact in the trigonometric canonical form (angles ``q``), for the derived paper arm by
    default (:func:`symbolic.model.robot.paper_arm`); also checks ``Mdot = C + C^T`` entry-wise.

    Parameters
    ----------
    model : RobotModel, optional
        The arm (default :func:`symbolic.model.robot.paper_arm`).

    Returns
    -------
    CheckResult
        ``lyapunov_step:skew_paper_arm``, method ``"exact"``; figures ``quadratic_form_zero``,
        ``Mdot_equals_C_plus_CT``, ``model``; on failure the counterexample gives ``q``, ``qdot``,
        ``x`` and ``xT_N_x`` at a random point.  A model that is not a trigonometric polynomial
        gives ``holds=False``.

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel.
    """
    model = paper_arm() if model is None else check_model("model", model)
    x = ca.SX.sym("x", model.n)
    N = model.Mdot_expr - 2 * model.C_expr
    quad = ca.mtimes([x.T, N, x])
    try:
        ok_quad = bool(is_zero(quad, model.q))
        ok_sym = bool(is_zero(model.Mdot_expr - model.C_expr - model.C_expr.T, model.q))
    except NotPolynomial as err:
        return _result("lyapunov_step:skew_paper_arm", False, f"Not a trigonometric polynomial: {err}")
    ok = ok_quad and ok_sym
    cex = None
    if not ok:
        f = ca.Function("skew", [model.q, model.qdot, x], [quad])
        rng = np.random.default_rng(0)
        q, qd, xv = rng.uniform(-np.pi, np.pi, model.n), rng.uniform(-2, 2, model.n), rng.normal(size=model.n)
        cex = {"q": q.tolist(), "qdot": qd.tolist(), "x": xv.tolist(), "xT_N_x": float(f(q, qd, xv))}
    return _result("lyapunov_step:skew_paper_arm", ok,
                   f"On {model.name} (derived, {model.n} joints): x^T (Mdot - 2C) x = 0 "
                   f"{'and Mdot = C + C^T hold exactly' if ok else 'FAILS'} (trig canonical form in q).",
                   {"quadratic_form_zero": ok_quad, "Mdot_equals_C_plus_CT": ok_sym, "model": model.name}, cex)


def check_integral_cancels(sym: LyapunovSymbols | None = None) -> CheckResult:
    """The ``P int(s)`` terms of (24) and (21) cancel: Vdot along (21) does not depend on P.

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_step:integral_cancels``, method ``"exact"`` (``dVdot/dP`` is the zero polynomial).

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    vd = lyapunov_derivative(sym, None)
    return _exact("lyapunov_step:integral_cancels", ca.jacobian(vd, sym.P_vec),
                  "s^T P int(s) from (24) cancels -s^T P int(s) from (21): Vdot along the closed loop does not "
                  "depend on P at all (exact, P symmetric).",
                  "Vdot along (21) still depends on P.")


def check_adaptive_cancellations(sym: LyapunovSymbols | None = None) -> list:
    """(22) in (25)-(26): the W law cancels ``s^T W~ r``; the leakage laws give the trace terms.

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    list of CheckResult
        ``lyapunov_step:W_cancels``: ``s^T W~ r - tr(W~^T W-hat-dot)/Theta_w = gamma ||s|| tr(W~^T
        W-hat)``; ``lyapunov_step:leakage_laws``: ``- tr(x~^T x-hat-dot)/Theta_x = gamma ||s||
        tr(x~^T x-hat) = gamma ||s|| tr(x~^T (x* - x~))`` for delta, rho (and W's leakage part);
        ``printed_eq:26`` (the printed ``tr(W~^T (gamma ||s|| W~))``).  All modulo ``iTheta Theta = 1``.

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    laws = adaptive_laws(sym, "corrected")
    ns, g = sym.s_norm, sym.gamma
    inv_w = [(sym.theta_inv["W"], sym.theta["W"])]
    lhs = {k: common.law_trace(sym, laws, k) for k in PARAMS}
    r_w = _exact("lyapunov_step:W_cancels", lhs["W"] - common.leakage(sym, "W", sym.hat["W"]),
                 "With W-hat-dot = Theta_w (s r^T - gamma ||s|| W-hat): s^T W~ r - tr(W~^T W-hat-dot)/Theta_w "
                 "= gamma ||s|| tr(W~^T W-hat) exactly (mod Theta_w iTheta_w = 1): the s^T W~ r term cancels.",
                 "The W law does not cancel s^T W~ r.", inverses=inv_w)
    exprs = [lhs[k] - common.leakage(sym, k, x)
             for k in ("delta", "rho") for x in (sym.hat[k], sym.star[k] - sym.tilde(k))]
    exprs.append(lhs["W"] - common.leakage(sym, "W", sym.star["W"] - sym.tilde("W")))
    r_l = _exact("lyapunov_step:leakage_laws", ca.vertcat(*exprs),
                 "-tr(delta~^T delta-hat-dot)/Theta_delta = gamma ||s|| tr(delta~^T delta-hat) = gamma ||s|| "
                 "tr(delta~^T (delta* - delta~)), the same for rho and for W's leakage: the third form of (26), "
                 "exactly (mod Theta iTheta = 1).", "The leakage laws do not give the trace terms of (26).",
                 inverses=sym.theta_inverses())
    printed = sum((g * ns * _dot(sym.tilde(k), sym.tilde(k)) for k in PARAMS), ca.SX(0))
    derived = sum((g * ns * _dot(sym.tilde(k), sym.hat[k]) for k in PARAMS), ca.SX(0))
    r_p = _misprint("printed_eq:26", printed - derived,
                    "the first two lines of (26) write tr(W~^T (gamma ||s|| W~)) (and delta~, rho~): the leakage "
                    "laws give tr(W~^T (gamma ||s|| W-hat)); the third line tr(W~^T (W* - W~)) is right "
                    "(leakage_laws). With the printed (20) the '+ gamma ||s|| eta' of (26) is consistent; it is "
                    "what breaks (28).")
    return [r_w, r_l, r_p]


def check_law_shapes(sym: LyapunovSymbols | None = None) -> CheckResult:
    """``printed_eq:22``: the shape of ``Theta_w r s^T`` against ``W`` (n x N).

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    CheckResult
        ``printed_eq:22``; ``holds`` when the printed ``r s^T`` has the shape of ``W`` (only for
        ``n = N``); figures ``W_shape``, ``r_sT_shape``, ``s_rT_shape``.

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    printed_term = sym.theta["W"] * ca.mtimes(sym.r, sym.s.T)
    W_shape = tuple(sym.hat["W"].shape)
    p_shape = tuple(printed_term.shape)
    corrected_shape = tuple(ca.mtimes(sym.s, sym.r.T).shape)
    ok = p_shape == W_shape
    return _result("printed_eq:22", ok,
                   ("" if ok else "Misprint: ") + f"(22) prints W-hat-dot = -gamma Theta_w ||s|| W-hat + Theta_w r s^T; "
                   f"r s^T is {p_shape[0]} x {p_shape[1]} while W is {W_shape[0]} x {W_shape[1]} (n x N, (9)): the "
                   f"law needs s r^T ({corrected_shape[0]} x {corrected_shape[1]}), which is what cancels s^T W~ r "
                   "(W_cancels). (With W stored as N x n and f_hat = W^T r the printed form would fit.)",
                   {"W_shape": list(W_shape), "r_sT_shape": list(p_shape), "s_rT_shape": list(corrected_shape)},
                   None if ok else {"n": sym.n, "N": sym.n_rules})


# ---------------------------------------------------------------------------------------------
# steps: the inequalities (26)-(28)

def check_unit_vector(sym: LyapunovSymbols | None = None) -> CheckResult:
    """``s^T (s/||s||) = ||s||`` and ``s^T s/||s||_eps = ||s||_eps - eps^2/||s||_eps``.

    Relations ``ns^2 = s^T s``, ``ins ns = 1``, ``ns_eps^2 = s^T s + eps^2``, ``ins_eps ns_eps = 1``
    with explicit cofactors.

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_step:s_unit``, method ``"exact"`` (figure ``identities``: 2).

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    s, ns, ins = sym.s, sym.s_norm, sym.s_norm_inv
    ne, ie, eps = sym.s_norm_eps, sym.s_norm_eps_inv, sym.eps
    sts = ca.dot(s, s)
    # s^T s ins - ns = -ins (ns^2 - s^T s) + ns (ins ns - 1)
    # s^T s ie - (ne - eps^2 ie) = -ie (ne^2 - s^T s - eps^2) + ne (ie ne - 1)
    return _exact_all("lyapunov_step:s_unit", [
        (sts * ins - ns, [(ns ** 2 - sts, -ins), (ins * ns - 1, ns)]),
        (sts * ie - (ne - eps ** 2 * ie), [(ne ** 2 - sts - eps ** 2, -ie), (ie * ne - 1, ne)]),
    ], "s^T s/||s|| = ||s|| and s^T s/||s||_eps = ||s||_eps - eps^2/||s||_eps exactly, modulo the definitions of "
       "the norms (explicit cofactors).", "The unit-vector identity fails.")


def check_completion_of_squares(sym: LyapunovSymbols | None = None) -> list:
    """(28): ``x (alpha - x) - alpha^2/4 = -(x - alpha/2)^2``; and the printed ``+ alpha^2/4``.

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    list of CheckResult
        ``lyapunov_step:completion_of_squares`` and ``printed_eq:28``.

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    x, a = sym.tilde_norm["W"], sym.alpha["W"]
    ok = _exact("lyapunov_step:completion_of_squares", common.square_completion(x, a),
                "x (alpha - x) - alpha^2/4 = -(x - alpha/2)^2 exactly, so each bracket of (28) is <= 0 "
                "once eta = sum alpha^2/4 is SUBTRACTED.", "The completion of squares fails.")
    # printed (28): -s^T Kp s + gamma||s|| sum alpha^2/4 + gamma||s|| sum x(alpha - x) <= -s^T Kp s - gamma||s|| sum (x - alpha/2)^2
    lhs = x * (a - x) + a ** 2 / 4
    rhs = -(x - a / 2) ** 2
    pr = _misprint("printed_eq:28", lhs - rhs,
                   "(28) passes from gamma||s|| [eta + sum ||x~|| (alpha_x - ||x~||)] to -gamma||s|| sum "
                   "(||x~|| - alpha_x/2)^2, but x (alpha - x) + alpha^2/4 = -(x - alpha/2)^2 + alpha^2/2: the step "
                   "needs -eta, i.e. tau_s with +gamma eta s/||s|| (lyapunov_corrected_robust_term); with the "
                   "printed (20) the left side exceeds the right by gamma ||s|| sum alpha_x^2/2 = 2 gamma ||s|| eta.",
                   {"printed_minus_claimed": "alpha^2/2 per parameter group"})
    return [ok, pr]


def check_trace_inequality(sym: LyapunovSymbols | None = None) -> CheckResult:
    """``tr(x~^T (x* - x~)) <= ||x~|| ||x*|| - ||x~||^2 <= ||x~|| (alpha_x - ||x~||)`` for W, delta, rho.

    Proof by identity plus known inequalities (not sampled):

    1. Lagrange's identity ``||a||^2 ||b||^2 - (a^T b)^2 = 1/2 sum_ij (a_i b_j - a_j b_i)^2 >= 0``
       (exact; ``a = vec x~``, ``b = vec x*``), hence, sqrt being monotone, ``tr(x~^T x*) <=
       ||x~|| ||x*||`` (Cauchy-Schwarz);
    2. ``tr(x~^T (x* - x~)) - (||x~|| alpha - ||x~||^2) = (tr(x~^T x*) - ||x~|| ||x*||)
       + ||x~|| (||x*|| - alpha)`` (exact, modulo ``||x~||^2 = tr(x~^T x~)``); the first bracket
       is <= 0 by 1., the second since ``||x~|| >= 0`` and ``||x*|| <= alpha`` (Assumption 1).

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_step:trace_inequality``, method ``"exact"`` (figure ``identities``: 2 per group).

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    items = []
    for k in PARAMS:
        items += common.trace_bound_items(sym.tilde(k), sym.star[k], sym.tilde_norm[k], sym.star_norm[k], sym.alpha[k])
    return _exact_all("lyapunov_step:trace_inequality", items,
                      "tr(x~^T (x* - x~)) <= ||x~|| ||x*|| - ||x~||^2 <= ||x~|| (alpha_x - ||x~||) for x = W, delta, "
                      "rho: proof by identity + known inequality (Lagrange's identity, exact, gives Cauchy-Schwarz; "
                      "the remainder splits exactly into (tr(x~^T x*) - ||x~|| ||x*||) + ||x~|| (||x*|| - alpha_x), "
                      "each <= 0 by Cauchy-Schwarz and Assumption 1).", "The trace inequality decomposition fails.")


def check_robust_domination(sym: LyapunovSymbols | None = None) -> CheckResult:
    """(26)-(27): ``s^T Ks sgn(s) >= s^T (De + xi)`` when ``Ks >= d_e + xi_0``.

    Exact decomposition, modulo ``s_i sgn_i = |s_i|``::

        Ks s^T sgn(s) - s^T (De + xi) = (Ks - d_e - xi_0) ||s||_1 + (d_e + xi_0)(||s||_1 - ||s||)
            + (d_e - ||De||) ||s|| + (xi_0 - ||xi||) ||s|| + (||De|| ||s|| - s^T De) + (||xi|| ||s|| - s^T xi)

    every bracket >= 0: the hypotheses, ``||s||_1 >= ||s||_2`` (from the exact identity
    ``||s||_1^2 - ||s||^2 = 2 sum_{i<j} |s_i| |s_j|`` modulo ``|s_i|^2 = s_i^2``,
    ``ns^2 = s^T s``), and Cauchy-Schwarz (Lagrange's identity for ``s``, ``De`` and ``s``, ``xi``).

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_step:Ks_dominates``, method ``"exact"`` (figure ``identities``).

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    s, ns, a = sym.s, sym.s_norm, sym.s_abs
    n1 = ca.sum1(a)
    Ks, de, x0, nD, nX = sym.Ks, sym.d_e, sym.xi_0, sym.De_norm, sym.xi_norm
    E = Ks * ca.dot(s, sym.sgn) - ca.dot(s, sym.De + sym.xi)
    D = ((Ks - de - x0) * n1 + (de + x0) * (n1 - ns) + (de - nD) * ns + (x0 - nX) * ns
         + (nD * ns - ca.dot(s, sym.De)) + (nX * ns - ca.dot(s, sym.xi)))
    n = sym.n
    cross = sum((2 * a[i] * a[j] for i in range(n) for j in range(i + 1, n)), ca.SX(0))
    items = [
        # E - D = Ks sum_i (s_i sgn_i - |s_i|)
        (E - D, [(s * sym.sgn - a, Ks)]),
        # ||s||_1^2 - ||s||^2 - 2 sum_{i<j} |s_i||s_j| = sum_i (|s_i|^2 - s_i^2) - (ns^2 - s^T s)
        (n1 ** 2 - ns ** 2 - cross, [(a ** 2 - s ** 2, 1), (ns ** 2 - ca.dot(s, s), -1)]),
        (_lagrange(s, sym.De), []),
        (_lagrange(s, sym.xi), []),
    ]
    return _exact_all("lyapunov_step:Ks_dominates", items,
                      "Ks s^T sgn(s) = Ks ||s||_1 >= Ks ||s||_2 >= (d_e + xi_0) ||s|| >= s^T (De + xi) when "
                      "Ks >= d_e + xi_0, ||De|| <= d_e, ||xi|| <= xi_0: exact decomposition into non-negative "
                      "brackets (hypotheses, ||s||_1 >= ||s||_2 by an exact identity, Cauchy-Schwarz by Lagrange's "
                      "identity); this is (27).", "The domination decomposition fails.")


def check_rule_mismatch(sym: LyapunovSymbols | None = None) -> list:
    """The gap: ``f* = W* r(x, delta*, rho*)`` but ``f_hat = W-hat r(x, delta-hat, rho-hat)``.

    The proof writes one ``r`` for both.  The toolkit absorbs the mismatch into the approximation
    error: ``f - f_hat = W~ r-hat + xi'`` with ``xi' = xi + W* (r* - r-hat)`` (exact), and
    ``||W* (r* - r-hat)|| <= ||W*||_F ||r* - r-hat|| <= alpha_w sqrt(N)`` because
    ``0 <= r_k <= 1`` (memberships in (0, 1], rule weights 1): exact identities (Lagrange per row
    of ``W*``; ``N - ||d||^2 = sum_k (1 - d_k)(1 + d_k)`` with ``1 - d_k = (1 - r*_k) + r-hat_k >= 0``,
    ``1 + d_k = r*_k + (1 - r-hat_k) >= 0``).  So (11) must hold with ``xi_0 + alpha_w sqrt(N)``
    in place of ``xi_0`` (and ``Ks`` accordingly); the looser ``2 alpha_w sqrt(N)`` (triangle
    inequality on ``||r*|| + ||r-hat||``) is also valid.

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    list of CheckResult
        ``printed_gap:r_fixed`` (holds=False: the printed proof has this gap) and
        ``lyapunov_step:r_mismatch_absorbed``.

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    Ws, Wh, Wt = sym.star["W"], sym.hat["W"], sym.tilde("W")
    rs, rh = sym.r_star, sym.r
    f = ca.mtimes(Ws, rs) + sym.xi
    f_hat = ca.mtimes(Wh, rh)
    d = rs - rh
    N = sym.n_rules
    ident = (f - f_hat) - (ca.mtimes(Wt, rh) + sym.xi + ca.mtimes(Ws, d))
    # ||W*||_F^2 ||d||^2 - ||W* d||^2 = sum_i Lagrange(w_i, d) >= 0
    rows = [Ws[i, :].T for i in range(sym.n)]
    e_sub = (ca.dot(ca.vec(Ws), ca.vec(Ws)) * ca.dot(d, d) - ca.dot(ca.mtimes(Ws, d), ca.mtimes(Ws, d))
             - sum((ca.dot(w, w) * ca.dot(d, d) - ca.dot(w, d) ** 2 for w in rows), ca.SX(0)))
    lag = ca.vertcat(*[_lagrange(w, d) for w in rows])
    e_box = (N - ca.dot(d, d)) - sum(((1 - rs[k] + rh[k]) * (rs[k] + 1 - rh[k]) for k in range(N)), ca.SX(0))
    ok = identity_holds(ca.vertcat(ident, e_sub, lag, e_box))
    gap_residual = ca.mtimes(Ws, rs) - f_hat - ca.mtimes(Wt, rh)    # f* - f_hat - W~ r-hat = W* (r* - r-hat)
    figures = {"bound": "||W*(r* - r_hat)|| <= alpha_w * sqrt(N)", "N_here": N, "sqrt_N_paper_grid_25": 5.0}
    return [
        _result("printed_gap:r_fixed", bool(is_zero(gap_residual)),
                "Proof gap: (19)-(21) use one r for f* = W* r(x, delta*, rho*) and f_hat = W-hat r(x, delta-hat, "
                "rho-hat); delta and rho enter r nonlinearly and their laws (22) are pure leakage, so f - f_hat = "
                "W~ r-hat + xi + W*(r* - r-hat): the last term is not in the printed xi (see r_mismatch_absorbed).",
                figures, _witness(gap_residual)),
        _result("lyapunov_step:r_mismatch_absorbed", ok,
                ("f - f_hat = W~ r-hat + xi' with xi' = xi + W*(r* - r-hat) exactly, and ||W*(r* - r-hat)|| <= "
                 "alpha_w sqrt(N) for r, r* in [0, 1]^N (exact identities + Cauchy-Schwarz): the toolkit reads "
                 "(11) as ||xi'|| <= xi_0 with this mismatch included." if ok else
                 "The mismatch identity or its bound fails."), figures),
    ]


def check_paper_gains(d_e: float | None = None, xi_0: float = 0.0) -> CheckResult:
    """``printed_eq:Ks_bound``: the paper's ``Ks = 0.09`` against ``Ks >= d_e + xi_0``.

    ``d_e = sup_t ||0.5 sin(t) [1, 1]|| = 0.5 sqrt(2)`` (attained at ``t = pi/2``), eq. (29) and
    Section IV.A; also the per-joint bound 0.5 (a component-wise argument needs ``Ks_i >= |De_i|``).

    Parameters
    ----------
    d_e : float, optional
        Disturbance bound (5) [N m], >= 0 (default: ``0.5 sqrt 2`` of (29), the counterexample then
        gives the time ``t = pi/2`` and ``De`` there).
    xi_0 : float
        Approximation-error bound (11) [N m], >= 0.

    Returns
    -------
    CheckResult
        ``printed_eq:Ks_bound``, method ``"exact"``; ``holds`` when ``0.09 >= d_e + xi_0``; figures
        ``Ks``, ``d_e``, ``d_e_per_joint``, ``xi_0``, ``Ks_required`` [N m].

    Raises
    ------
    ConfigError
        ``d_e`` or ``xi_0`` negative or not finite.
    """
    if d_e is None:
        t = math.pi / (2 * DE_OMEGA)
        De = [a * math.sin(DE_OMEGA * t) for a in DE_AMPLITUDE]
        d_e = math.hypot(*De)
    else:
        d_e = float(check_nonnegative("d_e", d_e, ConfigError))
        t, De = None, None
    xi_0 = float(check_nonnegative("xi_0", xi_0, ConfigError))
    ks = min(KS)           # Ks = diag[0.09, 0.09]: the scalar argument of (27) needs the smallest entry
    ok = ks >= d_e + xi_0
    return _result("printed_eq:Ks_bound", ok,
                   ("" if ok else "Inconsistent gain: ") + f"the paper's Ks = {ks} (Section IV.A) but its "
                   f"disturbance De = 0.5 sin(t) [1, 1] has d_e = sup ||De|| = {d_e:.4f} (per joint 0.5), so "
                   f"Ks >= d_e + xi_0 (below (20), needed in (27)) fails for the paper's own gains even with xi_0 = "
                   f"{xi_0}.", {"Ks": ks, "d_e": d_e, "d_e_per_joint": max(DE_AMPLITUDE), "xi_0": xi_0,
                                "Ks_required": d_e + xi_0},
                   None if ok else ({"t": t, "De": De, "norm_De": d_e} if t is not None else {"d_e": d_e}))


# ---------------------------------------------------------------------------------------------
# the final claim: chain of terms

def _chain_terms(sym: LyapunovSymbols, variant: str) -> list:
    """The terms of ``Vdot + s^T Kp s`` with the step that gives each one's sign.

    Returns a list of (label, expr, sign, step) with sign "== 0" or "<= 0".
    """
    ns, ins = _norm_and_inverse(sym, variant)
    g, eta = sym.gamma, eta_expr(sym)
    terms = [common.skew_term(sym)]
    for k in PARAMS:
        terms += common.leakage_terms(k, g, ns, sym.tilde(k), sym.star[k], sym.tilde_norm[k], sym.alpha[k],
                                      "lyapunov_step:trace_inequality", "lyapunov_step:completion_of_squares")
    if variant == "eps":
        terms.append(common.unit_term("unit_eps", g * eta, sym, ns, ins, sym.eps ** 2))
    else:
        sign = -1 if variant == "printed" else 1
        terms.append(common.unit_term("unit", sign * g * eta, sym, ns, ins, ca.SX(0)))
    terms.append(common.robust_chain_term(sym, sym.Ks))
    return terms


def _chain_remainder(sym: LyapunovSymbols, variant: str) -> tuple:
    """What is left of ``Vdot + s^T Kp s`` after the signed terms (exact), and its description."""
    g, eta = sym.gamma, eta_expr(sym)
    if variant == "printed":
        return 2 * g * eta * sym.s_norm, "+2 gamma eta ||s|| (> 0 for s != 0)"
    if variant == "eps":
        return g * eta * sym.eps ** 2 * sym.s_norm_eps_inv, "+gamma eta eps^2/||s||_eps (<= gamma eta eps)"
    return ca.SX(0), "0"


def chain_holds(sym: LyapunovSymbols, variant: str) -> bool:
    """Exact identity ``Vdot + s^T Kp s = sum of the signed terms + remainder`` for ``variant``.

    The terms (each ``= 0`` or ``<= 0`` by a named step) and the remainder (0 for
    ``"corrected"``, ``+2 gamma eta ||s||`` for ``"printed"``, ``gamma eta eps^2/||s||_eps`` for
    ``"eps"``) are listed in the figures of :func:`check_final_claim`; the identity is taken
    modulo ``Theta_x iTheta_x = 1``.

    Parameters
    ----------
    sym : LyapunovSymbols or None
        The proof's free symbols (None: a fresh :func:`lyapunov_symbols`).
    variant : {"printed", "corrected", "eps"}
        Robust term (20) and norm in (22).

    Returns
    -------
    bool
        True when the identity (28)'s chain is exact for ``variant``.

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols or ``variant`` is not one of :data:`VARIANTS`.
    """
    sym = _check_symbols(sym)
    _check_variant(variant)
    return common.chain_identity(vdot_margin(sym, variant), _chain_terms(sym, variant),
                                 _chain_remainder(sym, variant)[0], sym.theta_inverses())


# ---------------------------------------------------------------------------------------------
# the final claims

_FINAL_NAMES = {"printed": "lyapunov_printed_robust_term", "corrected": "lyapunov_corrected_robust_term",
                "eps": "lyapunov_eps_robust_term"}


def check_final_claim(variant: str, bounds: LyapunovBounds | None = None, samples: int | None = None, *,
                      seed: int = 0, sym: LyapunovSymbols | None = None) -> CheckResult:
    """Theorem 1's claim ``Vdot <= -s^T Kp s`` (28) with the robust term (20) of ``variant``.

    First the exact chain ``Vdot + s^T Kp s = sum of signed terms + remainder`` (identity modulo
    ``Theta iTheta = 1``; terms from :func:`_chain_terms`, each signed by a step); then the search
    of :func:`search_counterexample`.

    * ``"corrected"``: remainder 0, so the claim holds (method "exact"); the search must find no
      margin above :data:`CEX_MARGIN` (a consistency check, figures).
    * ``"printed"``: remainder ``+2 gamma eta ||s||``: the chain does not close; the claim is
      decided by the search (method "sampled"); a counterexample is a point with margin
      > :data:`CEX_MARGIN`.
    * ``"eps"``: the toolkit's ``||s||_eps``: remainder ``gamma eta eps^2/||s||_eps <= gamma eta
      eps``; the result holds for the weaker claim ``Vdot <= -s^T Kp s + gamma eta eps`` (uniform
      ultimate boundedness; the strict claim is not made).

    Parameters
    ----------
    variant : {"printed", "corrected", "eps"}
        Robust term (20) and norm in (22).
    bounds : LyapunovBounds, optional
        Bounded sets and gains of the search (default ``LyapunovBounds()``).
    samples : int, optional
        Random samples of the search (default 4000).
    seed : int
        Seed of the search.
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    CheckResult
        ``lyapunov_corrected_robust_term`` / ``lyapunov_printed_robust_term`` /
        ``lyapunov_eps_robust_term``; figures ``chain_identity_exact``, ``remainder``, ``terms``,
        ``search_max_margin`` [W], the search counts, ``cex_margin``, ``bounds``, ``sizes`` (and
        ``gamma_eta_eps`` for ``"eps"``); for ``"printed"`` the counterexample is the maximiser.

    Raises
    ------
    ConfigError
        ``variant`` unknown, ``sym`` not a LyapunovSymbols, ``bounds`` not a LyapunovBounds (or with
        per-joint gains, naming the gain: they are checked by :func:`lyapunov_full_checks`) or
        ``samples`` not an integer >= 1.
    """
    _check_variant(variant)
    sym = _check_symbols(sym)
    bounds, samples = common.claim_inputs(bounds, samples, scalar=True)
    name = _FINAL_NAMES[variant]
    chain_ok = chain_holds(sym, variant)
    rem_desc = _chain_remainder(sym, variant)[1]
    res = search_counterexample(variant, bounds, samples, seed=seed, sym=sym)
    figures = common.claim_figures({"chain_identity_exact": chain_ok, "remainder": rem_desc},
                                   _chain_terms(sym, variant), res, bounds, sym)
    if variant != "printed" and (not bounds.Ks_condition or bounds.phi is not None):
        return _undecided_claim(name, variant, chain_ok, res, bounds, figures)
    if variant == "corrected":
        ok = chain_ok and res.max_margin <= CEX_MARGIN
        detail = ("With tau_s = +gamma eta s/||s|| + Ks sgn(s): Vdot + s^T Kp s = 1/2 s^T (Mdot - 2C) s "
                  "+ sum_x gamma||s|| [tr(x~^T(x* - x~)) - ||x~||(alpha_x - ||x~||)] - sum_x gamma||s|| "
                  "(||x~|| - alpha_x/2)^2 - [Ks s^T sgn(s) - s^T (De + xi)] + gamma eta (||s|| - s^T s/||s||) exactly "
                  "(mod Theta iTheta = 1), each term = 0 or <= 0 by the steps named in figures.terms: Vdot <= -s^T Kp s "
                  f"holds. The search ({res.samples} evaluations on the paper arm) found max margin "
                  f"{res.max_margin:.3e} <= {CEX_MARGIN}.")
        if not chain_ok:
            detail = "The chain identity for the corrected robust term does not close."
        return _result(name, ok, detail, figures, None, "exact")
    if variant == "eps":
        ok = chain_ok
        ge = bounds.gamma * bounds.eta * bounds.eps
        figures["gamma_eta_eps"] = ge
        figures["search_max_margin_minus_gamma_eta_eps"] = res.max_margin - ge
        ok = ok and res.max_margin - ge <= CEX_MARGIN
        detail = ("With the toolkit's ||s||_eps in (20) and (22): Vdot + s^T Kp s = (terms <= 0) + gamma eta eps^2/"
                  "||s||_eps exactly, so Vdot <= -s^T Kp s + gamma eta eps (= "
                  f"{ge:.3e} W for these bounds): uniform ultimate boundedness, not the asymptotic claim. Search "
                  f"({res.samples} evaluations) max margin {res.max_margin:.3e}.")
        return _result(name, ok, detail, figures, None, "exact")
    # printed
    found = res.max_margin > CEX_MARGIN
    cex = common.claim_counterexample(res, bounds) if found else None
    detail = ("With tau_s EXACTLY as printed in (20) (-gamma eta s/||s|| + Ks sgn(s)), -s^T tau_s contributes "
              "+gamma eta ||s||, which adds to the trace terms instead of cancelling them: the exact chain leaves "
              f"Vdot + s^T Kp s = (terms <= 0) {rem_desc} ({'identity exact' if chain_ok else 'identity FAILED'}), "
              "so the completion of squares in (28) fails. ")
    if found:
        detail += (f"Counterexample found by the search ({res.random_samples} random samples + "
                   f"{res.ascent_evaluations} ascent evaluations, paper arm): Vdot + s^T Kp s = {res.max_margin:.4e} > 0 "
                   "at the point in counterexample.")
    else:
        detail += f"The search found no margin above {CEX_MARGIN} (max {res.max_margin:.3e})."
    return _result(name, not found, detail, figures, cex, "sampled", res.samples)


def _undecided_claim(name: str, variant: str, chain_ok: bool, res: SearchResult, bounds: LyapunovBounds,
                     figures: dict) -> CheckResult:
    """The corrected / eps claim when the chain's hypotheses are not met by the gains under test.

    ``min(Ks) < d_e + xi_0`` (the chain's ``Ks_dominates`` term is then not <= 0) or ``sgn =
    sat/tanh(s/phi)`` (the chain is for ``sign(s)``; ``s sat(s/phi) >= |s| - phi/4`` gives up at most
    ``Ks phi/4`` per joint): the search decides, against the claim plus its allowances.
    """
    layer = bounds.boundary_layer_allowance
    allowance = (bounds.gamma * bounds.eta * bounds.eps if variant == "eps" else 0.0) + layer
    excess = res.max_margin - allowance
    found = excess > CEX_MARGIN
    figures.update(Ks_condition=bounds.Ks_condition, Ks_min=bounds.Ks_min, Ks_required=bounds.Ks_required,
                   allowance=allowance, boundary_layer_allowance=layer)
    why = (f"min(Ks) = {bounds.Ks_min:.6g} < d_e + xi_0 = {bounds.Ks_required:.6g}, so Ks sgn(s) need not dominate "
           "De + xi (27)" if not bounds.Ks_condition else
           f"sgn = {bounds.sgn}(s/phi) (phi = {bounds.phi:g}) in place of sign(s) (allowance {layer:.3e}, "
           "LyapunovBounds.boundary_layer_allowance)")
    detail = (f"The chain (identity {'exact' if chain_ok else 'FAILED'}) does not prove the claim for these gains: {why}; "
              "the search decides: " +
              (f"counterexample with Vdot + s^T Kp s = {res.max_margin:.4e} > allowance {allowance:.3e} "
               f"({res.random_samples} random samples + {res.ascent_evaluations} ascent evaluations)." if found else
               f"no margin above the allowance {allowance:.3e} + {CEX_MARGIN} found (max {res.max_margin:.3e})."))
    cex = common.claim_counterexample(res, bounds) if found else None
    return _result(name, not found, detail, figures, cex, "sampled", res.samples)


def lyapunov_steps(sym: LyapunovSymbols | None = None) -> list:
    """Every exact step of the Lyapunov proof and every printed equation it relies on (no search).

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    list of CheckResult
        ``lyapunov_step:*`` (each step, exact), ``printed_eq:*`` and ``printed_gap:r_fixed``, in
        the order of the proof.

    Raises
    ------
    ConfigError
        ``sym`` is not a LyapunovSymbols.
    """
    sym = _check_symbols(sym)
    out = []
    for step in _STEPS:
        r = step() if step in (check_skew_paper_arm, check_paper_gains) else step(sym)
        out += r if isinstance(r, list) else [r]
    return out


#: The steps of :func:`lyapunov_steps`, in the order of the proof (the two without symbols run on
#: the derived paper arm and on the paper's gains).
_STEPS = (check_error_dynamics, check_estimate_equations, check_derivative, check_vdot, check_skew,
          check_skew_paper_arm, check_integral_cancels, check_adaptive_cancellations, check_law_shapes,
          check_unit_vector, check_completion_of_squares, check_trace_inequality, check_robust_domination,
          check_rule_mismatch, check_paper_gains)


def lyapunov_checks(bounds: LyapunovBounds | None = None, samples: int | None = None, *, seed: int = 0) -> list:
    """Every step of the Lyapunov proof (Section III.B) and every printed equation it relies on.

    :func:`lyapunov_steps`, then :func:`check_final_claim` for the corrected, printed and eps
    robust terms.

    Parameters
    ----------
    bounds : LyapunovBounds, optional
        Bounded sets and gains for the counterexample searches (default ``LyapunovBounds()``).
    samples : int, optional
        Random samples per search (default 4000).
    seed : int
        Seed of the counterexample searches.

    Returns
    -------
    list of CheckResult
        ``lyapunov_step:*`` (each step, exact), ``lyapunov_printed_robust_term`` (holds=False with a
        counterexample), ``lyapunov_corrected_robust_term``, ``lyapunov_eps_robust_term``,
        ``printed_eq:*`` and ``printed_gap:r_fixed``.

    Raises
    ------
    ConfigError
        ``bounds`` is not a LyapunovBounds (or has per-joint gains, naming the gain: see
        :func:`lyapunov_full_checks`) or ``samples`` not an integer >= 1.
    """
    if bounds is not None:
        check_instance("bounds", bounds, LyapunovBounds).require_scalar()
    sym = lyapunov_symbols()
    out = lyapunov_steps(sym)
    for variant in ("corrected", "printed", "eps"):
        out.append(check_final_claim(variant, bounds, samples, seed=seed, sym=sym))
    return out
