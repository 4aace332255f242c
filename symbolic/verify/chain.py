"""The Lyapunov chain of the FNN-SMC actually built, on any arm (checks ``lyapunov_<compensation>:*``).

:func:`controller_chain_checks` checks Theorem 1's chain for one controller: its gains (per joint
or not), its FNN (sizes and structure, ``"grid"``/``"paper"`` or ``"per_joint"``), its compensation
(the paper's (17) or ``"full"``) and its switching function, with the arm it drives:

* the closed loop (21) from the plant (1) and the law (17) of that compensation, and what the FNN
  learns (exact, on free symbols of the controller's sizes: ``n`` joints, its ``N``, ``n_in``, ``m``);
* ``step_controller_matches_chain``: the controller's own torque, robust term (20) and adaptive
  laws (22) (:func:`symbolic.control.fnnsmc.fnnsmc_torque_expr` and
  :func:`~symbolic.control.fnnsmc.fnnsmc_update_expr`, with the gains' numbers) against the
  chain's, at random points of the real arm (sampled: the controller's nominal terms are the
  arm's float-coefficient dynamics, where an exact zero test of two algebraically equal forms
  fails on rounding);
* the steps (24)-(27) with per-joint gains (exact, free symbols of the controller's sizes,
  :mod:`symbolic.verify.lyapunov_full`);
* ``gain_condition``: ``min(k_r) >= max(gamma) eta`` and ``min(Ks) >= d_e + xi_0`` for the gains'
  numbers (exact arithmetic on the figures);
* ``final_claim`` (exact norm) and ``final_claim_eps`` (the toolkit's ``||s||_eps``, the law the
  controller runs): proved by the exact chain when every condition holds and ``sgn = sign``,
  otherwise decided by the counterexample search on the real arm (with the allowance of the
  boundary layer for ``sat``/``tanh``).

Every number comes from the gains and the network under test (:meth:`LyapunovBounds.from_gains`):
nothing is replaced by a value that would make a step hold.  ``d_e`` (Property 4) and ``xi_0``
((11)) are the theorem's bounds for the motion, which the gains cannot give: arguments.
"""
from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from symbolic.control.fnn import rule_matrix
from symbolic.control.fnnsmc import (FNNSMCGains, FNNSMCNetwork, fnnsmc_torque_expr, fnnsmc_update_expr)
from symbolic.errors import ConfigError, check_choice, check_instance, check_int, check_model, check_nonnegative
from symbolic.model.robot import RobotModel
from symbolic.verify import lyapunov as paper_chain
from symbolic.verify import lyapunov_full as full_chain
from symbolic.verify.checkresult import CheckResult
from symbolic.verify.counterexample import LyapunovBounds
from symbolic.verify.lyapunov_common import result as _result
from symbolic.verify.lyapunov_derivation import (JOINT_VARIANTS, JointGainSymbols, fnn_output, joint_adaptive_laws,
                                                 joint_gain_symbols, joint_robust_term, lyapunov_symbols)

__all__ = ["COMPENSATIONS", "MATCH_SAMPLES", "MATCH_RTOL", "chain_symbols", "check_controller_matches_chain",
           "controller_chain_checks"]

#: The compensations of (17) with a chain: the paper's and ``"full"``.
COMPENSATIONS = ("paper", "full")
#: Random points of :func:`check_controller_matches_chain`.
MATCH_SAMPLES = 64
#: Its relative tolerance: the same arithmetic in two orders (the controller's RNEA or matrix
#: terms and the chain's matrices) agrees to ~1e-15 relative; a wrong sign or gain is O(1).
MATCH_RTOL = 1e-9


def chain_symbols(network: FNNSMCNetwork) -> JointGainSymbols:
    """Free symbols of the proof with the sizes and the output layer of ``network``.

    Parameters
    ----------
    network : FNNSMCNetwork
        The controller's FNN: ``n = fnn.n_out`` joints, ``N = fnn.N`` rules, ``fnn.n_in`` inputs
        with ``fnn.m`` memberships; ``"per_joint"`` gives ``W`` and the rule matrix (n, m).

    Returns
    -------
    JointGainSymbols
        Fresh per-joint gain symbols over proof symbols of the network's sizes.

    Raises
    ------
    ConfigError
        ``network`` is not an FNNSMCNetwork, or has rule weights (not covered by the chain).
    """
    check_instance("network", network, FNNSMCNetwork, what="a symbolic.control.fnnsmc.FNNSMCNetwork")
    cfg = network.fnn
    if cfg.rule_weights is not None:
        raise ConfigError("network: the chain covers FNNs without rule_weights (rules in [0, 1]), got rule_weights")
    structure = "per_joint" if cfg.structure == "per_joint" else "grid"
    return joint_gain_symbols(lyapunov_symbols(cfg.n_out, cfg.N, cfg.n_in, cfg.m, structure))


def _renamed(results, prefix: str) -> list:
    """The results with ``lyapunov_full:`` / ``lyapunov_step:`` replaced by ``prefix``."""
    out = []
    for r in results:
        head, _, tail = r.name.partition(":")
        tail = tail if head == "lyapunov_full" else f"step_{tail}"
        out.append(replace(r, name=prefix + tail))
    return out


def _sgn(s, mode: str, phi):
    return {"sign": lambda: ca.sign(s), "sat": lambda: ca.fmin(1, ca.fmax(-1, s / phi)),
            "tanh": lambda: ca.tanh(s / phi)}[mode]()


def check_controller_matches_chain(gains: FNNSMCGains, network: FNNSMCNetwork, model: RobotModel, *,
                                   compensation: str = "paper", nominal: str = "auto",
                                   samples: int = MATCH_SAMPLES, seed: int = 0,
                                   name: str | None = None) -> CheckResult:
    """The controller's torque (17), robust term (20) and laws (22) are the chain's, on the real arm.

    The controller side is :func:`symbolic.control.fnnsmc.fnnsmc_torque_expr` (with ``nominal``
    and ``compensation`` as built) and :func:`~symbolic.control.fnnsmc.fnnsmc_update_expr`; the
    chain side is ``tau = tau_s + Kp s + f-hat + P sigma + nominal`` with the nominal terms of the
    chain (``F + G - M Lambda q' - C Lambda q``; full: ``M (q''_d + Lambda e') + C (q'_d + Lambda e)
    + G + F``, ``M``, ``C``, ``G``, ``F`` the arm's), :func:`joint_robust_term` and
    :func:`joint_adaptive_laws` of the ``"eps"`` variant with the gains' numbers, the rules and
    ``||s||_eps`` taken from the controller's terms.  Compared at ``samples`` random points
    (``q`` a full turn, the other signals and ``W``, ``delta``, ``rho`` normal).

    Parameters
    ----------
    gains : FNNSMCGains
        The controller's gains.
    network : FNNSMCNetwork
        The controller's FNN (its sizes and output layer).
    model : RobotModel
        The arm (its nominal model is the controller's).
    compensation : {"paper", "full"}
        The controller's compensation.
    nominal : {"auto", "matrix", "rnea"}
        How the controller forms its nominal terms (as built).
    samples : int
        Random points, >= 1.
    seed : int
        Seed of the random points.
    name : str, optional
        Result name (default ``lyapunov_<compensation>:step_controller_matches_chain``).

    Returns
    -------
    CheckResult
        Method ``"sampled"``; figures ``max_rel_diff`` per quantity (``tau``, ``s``, ``tau_s``,
        ``W_dot``, ``delta_dot``, ``rho_dot``), ``rtol``; the worst point as counterexample.

    Raises
    ------
    ConfigError
        Bad gains, network, compensation or samples.
    ModelError
        ``model`` is not a RobotModel with the network's joint count.
    """
    check_instance("gains", gains, FNNSMCGains, what="a symbolic.control.fnnsmc.FNNSMCGains")
    compensation = check_choice("compensation", compensation, COMPENSATIONS, ConfigError)
    samples = check_int("samples", samples, 1)
    jsym = chain_symbols(network)
    sym = jsym.base
    n, cfg = sym.n, network.fnn
    model = check_model("model", model, n=n)
    name = name or f"lyapunov_{compensation}:step_controller_matches_chain"
    q, qd = model.q, model.qdot
    q_des, qdot_des, qddot_des, sigma = (ca.SX.sym(k, n) for k in ("q_des", "qdot_des", "qddot_des", "sigma"))
    W = ca.SX.sym("W", *cfg.W_shape)
    delta, rho = ca.SX.sym("delta", cfg.n_in, cfg.m), ca.SX.sym("rho", cfg.n_in, cfg.m)
    t = fnnsmc_torque_expr(gains, network, q, qd, q_des, qdot_des, qddot_des, sigma, W, delta, rho, model=model,
                           compensation=compensation, nominal=nominal)
    u = fnnsmc_update_expr(gains, network, t, sigma, W, delta, rho)
    # the chain's side, with the gains' numbers and the controller's rules
    b = LyapunovBounds.from_gains(gains)
    lam = ca.DM(np.broadcast_to(np.asarray(gains.Lambda, float), (n,)))
    e, edot = q_des - q, qdot_des - qd
    s = edot + lam * e
    R = rule_matrix(cfg, t.r) if sym.structure == "per_joint" else t.r
    subs_old = [jsym.gamma, jsym.k_r, jsym.Ks, *jsym.theta.values(), sym.s, sym.s_norm_eps, sym.s_norm_eps_inv,
                sym.sgn, sym.r, *sym.hat.values()]
    subs_new = [ca.DM(b.joint_vector("gamma")), ca.DM(b.robust_gains()), ca.DM(b.switching_gains()),
                *[ca.DM(b.joint_vector(k)) for k in ("theta_w", "theta_delta", "theta_rho")], s, t.s_norm,
                1 / t.s_norm, _sgn(s, gains.sgn, gains.phi), R, W, delta, rho]
    laws = joint_adaptive_laws(jsym, "eps")
    chain = [joint_robust_term(jsym, "eps"), laws["W"], laws["delta"], laws["rho"], fnn_output(sym, sym.hat["W"])]
    chain = ca.substitute(chain, subs_old, [ca.SX(v) for v in subs_new])
    tau_s, W_dot, delta_dot, rho_dot, f_hat = chain
    M, C = model.M(q), model.C(q, qd)
    if compensation == "paper":
        nom = model.F(qd) + model.G(q) - ca.mtimes(M, lam * qd) - ca.mtimes(C, lam * q)
    else:
        nom = ca.mtimes(M, qddot_des + lam * edot) + ca.mtimes(C, qdot_des + lam * e) + model.G(q) + model.F(qd)
    kp, pp = (ca.DM(np.broadcast_to(np.asarray(v, float), (n,))) for v in (gains.Kp, gains.P))
    tau = tau_s + kp * s + f_hat + pp * sigma + nom
    pairs = {"tau": (t.tau, tau), "s": (t.s, s), "tau_s": (t.tau_s, tau_s), "W_dot": (u.W_dot, W_dot),
             "delta_dot": (u.delta_dot, delta_dot), "rho_dot": (u.rho_dot, rho_dot)}
    ins = [q, qd, q_des, qdot_des, qddot_des, sigma, ca.vec(W), ca.vec(delta), ca.vec(rho)]
    outs = []
    for a, c in pairs.values():
        outs += [ca.vec(a - c), ca.vec(c)]
    f = ca.Function("match", [ca.vertcat(*ins)], outs)
    rng = np.random.default_rng(seed)
    nz = sum(v.numel() for v in ins)
    Z = rng.normal(size=(nz, samples))
    Z[:n] = rng.uniform(-np.pi, np.pi, (n, samples))
    off = 6 * n
    Z[off:off + W.numel()] *= b.alpha_w / max(1.0, np.sqrt(W.numel()))
    Z[off + W.numel():] = np.abs(Z[off + W.numel():]) + 0.1      # centres and widths; widths > 0
    vals = f.map(samples)(Z)
    figures, worst, worst_k = {}, 0.0, 0
    for i, key in enumerate(pairs):
        d, c = np.abs(np.array(vals[2 * i])), np.abs(np.array(vals[2 * i + 1]))
        rel = d / (np.max(c, axis=0, keepdims=True) + 1e-300)
        k = int(np.argmax(np.max(rel, axis=0)))
        figures[f"max_rel_diff_{key}"] = float(np.max(rel))
        if np.max(rel) > worst:
            worst, worst_k = float(np.max(rel)), k
    figures.update(rtol=MATCH_RTOL, samples=samples, model=model.name, compensation=compensation,
                   sgn=gains.sgn, structure=cfg.structure)
    ok = bool(worst <= MATCH_RTOL)
    bad = [k for k in pairs if figures[f"max_rel_diff_{k}"] > MATCH_RTOL]
    detail = (f"On {model.name} ({n} joints, {cfg.structure} FNN, N = {cfg.N}): the controller's tau (17), s (13), "
              f"tau_s (20) with its ||s||_eps and {gains.sgn}, and the laws (22) {'equal' if ok else 'do NOT all equal'} "
              "the chain's with the gains' numbers "
              f"at {samples} random points (max relative difference {worst:.2e} "
              + ("<=" if ok else ">") + f" {MATCH_RTOL})" + ("." if ok else f": {', '.join(bad)} differ."))
    cex = None if ok else {"z": Z[:, worst_k].tolist(), "differs": bad}
    return _result(name, ok, detail, figures, cex, "sampled", samples)


def controller_chain_checks(gains: FNNSMCGains, network: FNNSMCNetwork, model: RobotModel, *,
                            compensation: str = "paper", nominal: str = "auto", d_e: float = 0.0,
                            xi_0: float = 0.1, samples: int | None = None, seed: int = 0,
                            final_claims: bool = True) -> list:
    """Theorem 1's chain for one built FNN-SMC on its arm (see the module docstring).

    Parameters
    ----------
    gains : FNNSMCGains
        The gains in use (per joint or not; ``robust_gain``, ``Ks``, ``sgn``/``phi`` as given).
    network : FNNSMCNetwork
        Its FNN.
    model : RobotModel
        The arm (the search's ``M``, ``C``, ``Mdot``; the controller's nominal model).
    compensation : {"paper", "full"}
        The controller's compensation.
    nominal : {"auto", "matrix", "rnea"}
        How the controller forms its nominal terms.
    d_e : float
        Property 4: ``||De|| <= d_e`` along the motion [N m], >= 0.
    xi_0 : float
        (11): ``||xi|| <= xi_0`` [N m], >= 0 (an assumption: the FNN's approximation error,
        including the rule mismatch and, for ``"paper"``, what the FNN cannot learn of f).
    samples : int, optional
        Random samples per search (default 4000).
    seed : int
        Seed of the random samples of the searches.
    final_claims : bool
        False: the steps and the gain condition only (no search).

    Returns
    -------
    list of CheckResult
        ``lyapunov_<compensation>:step_*`` (closed loop, controller match, (24)-(27)), ``gain_condition``,
        ``final_claim``, ``final_claim_eps``.

    Raises
    ------
    ConfigError
        Bad gains, network, compensation, bounds or samples.
    ModelError
        ``model`` is not a RobotModel with the network's joint count.
    """
    check_instance("gains", gains, FNNSMCGains, what="a symbolic.control.fnnsmc.FNNSMCGains")
    compensation = check_choice("compensation", compensation, COMPENSATIONS, ConfigError)
    d_e = float(check_nonnegative("d_e", d_e, ConfigError))
    xi_0 = float(check_nonnegative("xi_0", xi_0, ConfigError))
    jsym = chain_symbols(network)
    sym = jsym.base
    model = check_model("model", model, n=sym.n)
    bounds = LyapunovBounds.from_gains(gains, d_e=d_e, xi_0=xi_0)
    prefix = f"lyapunov_{compensation}:"
    if compensation == "full":
        out = full_chain.check_full_error_dynamics(sym)
    else:   # the paper's (14), (21); its printed forms are the paper reproduction's, not this controller's
        steps = [r for r in paper_chain.check_error_dynamics(sym) if r.name.startswith("lyapunov_step:")]
        out = _renamed(steps, prefix)
    out.append(check_controller_matches_chain(gains, network, model, compensation=compensation, nominal=nominal,
                                              seed=seed, name=prefix + "step_controller_matches_chain"))
    steps = [step(jsym) for step in (full_chain.check_joint_derivative, full_chain.check_joint_vdot,
                                     full_chain.check_joint_adaptive_laws, full_chain.check_row_bounds,
                                     full_chain.check_row_norms, full_chain.check_joint_robust_gains)]
    out += _renamed(steps, prefix)
    out += _renamed([full_chain.check_gain_condition(bounds)], prefix)
    for variant in JOINT_VARIANTS if final_claims else ():
        out.append(full_chain.check_full_final_claim(variant, bounds, samples, seed=seed, jsym=jsym, model=model,
                                                     name_prefix=prefix))
    return out
