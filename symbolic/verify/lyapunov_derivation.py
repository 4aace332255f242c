"""The free symbols of the Lyapunov proof of Theorem 1 and the derivation of ``Vdot`` (eqs. (20)-(25)).

:func:`lyapunov_symbols` creates the proof's free symbols (see :mod:`symbolic.verify.lyapunov` for the
sizes and the non-polynomial atoms); the functions below build from them the robust term (20),
the adaptive laws (22), the closed loop (21), ``V`` of (23), its derivative (24)-(25) and the
margin ``Vdot + s^T Kp s`` that Theorem 1 claims is <= 0.  :mod:`symbolic.verify.lyapunov` checks each
step exactly; :mod:`symbolic.verify.counterexample` evaluates the margin numerically on a real arm.

Per-joint gains (the toolkit's :class:`symbolic.control.fnnsmc.FNNSMCGains` with vector ``Theta_*``,
``gamma``, ``robust_gain``): :func:`joint_gain_symbols` adds one symbol per joint for
``gamma_j``, ``Theta_{x,j}``, ``k_r,j`` and ``Ks_j``; the ``joint_*`` functions build the same
objects with diagonal gain matrices acting on the rows of ``W``, ``delta``, ``rho`` (row ``r``
belongs to joint ``r mod n``, as in :func:`symbolic.control.fnnsmc.fnnsmc_update_expr`), for the chain
of the ``compensation="full"`` law (:func:`symbolic.verify.lyapunov_full.lyapunov_full_checks`).

The gain interface: :class:`LyapunovSymbols` (one scalar gain for all joints) and
:class:`JointGainSymbols` (per-joint gains) both give ``base`` (the proof's symbols),
``theta_trace(name, a, b)`` (``tr(a^T Theta_x^-1 b)``), ``gamma_matrix(name)`` (``Gamma`` on the
rows of ``x``) and ``theta_inverses()`` (the pairs ``(1/Theta, Theta)``), so that ``V`` (23), its
derivative (24)-(25) and the steps of both chains are written once for either kind of gain.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import casadi as ca

from symbolic.errors import ConfigError, check_instance, check_int

__all__ = [
    "PARAMS",
    "VARIANTS",
    "LyapunovSymbols",
    "lyapunov_symbols",
    "check_symbols",
    "check_variant",
    "frobenius_dot",
    "fnn_output",
    "fnn_gradient",
    "STRUCTURES",
    "eta_expr",
    "norm_and_inverse",
    "robust_term",
    "adaptive_laws",
    "closed_loop_rhs",
    "lyapunov_function",
    "raw_derivative",
    "lyapunov_derivative",
    "vdot_margin",
    "JOINT_VARIANTS",
    "JointGainSymbols",
    "joint_gain_symbols",
    "check_joint_symbols",
    "check_joint_variant",
    "joint_robust_term",
    "joint_adaptive_laws",
    "joint_lyapunov_function",
    "joint_raw_derivative",
    "joint_lyapunov_derivative",
    "joint_vdot_margin",
]

#: The three adaptive parameter groups of (22) / (23).
PARAMS = ("W", "delta", "rho")
#: Robust terms (20): "printed" (minus sign, as printed), "corrected" (plus sign), "eps" (plus sign
#: with the toolkit's ``||s||_eps = sqrt(s^T s + eps^2)`` in (20) and (22)).
VARIANTS = ("printed", "corrected", "eps")
#: Robust terms of the per-joint chain: the corrected sign of (20) with the exact norm, or with the
#: ``||s||_eps`` of the toolkit's law (the printed sign fails already with one gain for all joints).
JOINT_VARIANTS = ("corrected", "eps")
#: FNN output layers of the proof: ``"grid"`` (``f-hat = W r``, ``W`` (n, N), ``r`` (N, 1): the paper's,
#: also its ``"paper"`` structure) and ``"per_joint"`` (one FNN per joint, ``f-hat_i = sum_k W[i, k] R[i, k]``,
#: ``W`` and ``R`` (n, m): row i holds joint i's own rules; :func:`symbolic.control.fnn.rule_matrix`).
STRUCTURES = ("grid", "per_joint")


# ---------------------------------------------------------------------------------------------
# symbols

def _sym_symmetric(name: str, n: int) -> tuple:
    """An (n, n) symmetric SX matrix whose (i, j) and (j, i) entries are the same symbol."""
    v = ca.SX.sym(name, n * (n + 1) // 2)
    M = ca.SX(n, n)
    k = 0
    for i in range(n):
        for j in range(i, n):
            M[i, j] = v[k]
            M[j, i] = v[k]
            k += 1
    return M, v


@dataclass(frozen=True, eq=False)
class LyapunovSymbols:
    """The free symbols of the proof (all casadi.SX).

    Attributes
    ----------
    n, n_rules, n_in, n_mf : int
        Joints, rules N, FNN inputs, memberships per input.
    s, sigma, sdot : (n, 1)
        Sliding variable (13), ``sigma = int s dt`` and the symbol standing for ``ds/dt``.
    s_norm, s_norm_inv : scalar
        ``||s||`` and ``1/||s||`` (relations ``s_norm^2 = s^T s``, ``s_norm_inv s_norm = 1``).
    s_norm_eps, s_norm_eps_inv, eps : scalar
        ``||s||_eps = sqrt(s^T s + eps^2)``, its inverse, ``eps``.
    sgn, s_abs : (n, 1)
        ``sign(s)`` and ``|s|`` (relations ``s_i sgn_i = |s_i|``, ``|s_i|^2 = s_i^2``).
    hat, star, hat_dot : dict of str -> SX
        ``W-hat`` (n, N), ``delta-hat``, ``rho-hat`` (n_in, m); the optimal values ``W*``,
        ``delta*``, ``rho*``; generic symbols for the rates ``d/dt hat``.
    theta, theta_inv, alpha, tilde_norm, star_norm : dict of str -> SX scalar
        ``Theta_x``, ``1/Theta_x``, the bounds ``alpha_x`` of Assumption 1, ``||x~||_F``,
        ``||x*||_F``.
    r, r_star : (N, 1)
        Rule outputs (7) at the estimated and at the optimal centres/widths.
    xi, De : (n, 1)
        Approximation error (10) and disturbance (1); ``xi_norm``, ``De_norm`` their norms.
    d_e, xi_0, Ks, gamma : scalar
        Bounds (5), (11), switching gain of (20), gain of (20)/(22).
    M, Mdot, C : (n, n)
        Inertia (symmetric), its time derivative (symmetric), Coriolis matrix; ``m_vec``,
        ``mdot_vec`` the independent entries of ``M`` and ``Mdot``.
    Kp, P, Lambda : (n, n)
        Diagonal, symmetric, diagonal gains; ``P_vec`` the independent entries of ``P``.
    q, qdot, qddot, q_des, qdot_des, qddot_des, tau, tau_s, G, F : (n, 1)
        Plant-level symbols for (1), (14)-(17), (21) (``tau_s`` a generic robust term).
    M_R, C_R, G_R, F_R
        The nominal model of (16)-(17) (``M_R`` symmetric).
    shapes : dict
        ``"W"``, ``"delta"``, ``"rho"`` (and ``"r"``) -> shape.
    structure : {"grid", "per_joint"}
        The FNN output layer (:data:`STRUCTURES`): ``r`` is (N, 1) for ``"grid"``, the (n, m) rule
        matrix ``R`` for ``"per_joint"`` (``N = n m``).
    """

    n: int
    n_rules: int
    n_in: int
    n_mf: int
    s: ca.SX
    sigma: ca.SX
    sdot: ca.SX
    s_norm: ca.SX
    s_norm_inv: ca.SX
    s_norm_eps: ca.SX
    s_norm_eps_inv: ca.SX
    eps: ca.SX
    sgn: ca.SX
    s_abs: ca.SX
    hat: dict
    star: dict
    hat_dot: dict
    theta: dict
    theta_inv: dict
    alpha: dict
    tilde_norm: dict
    star_norm: dict
    r: ca.SX
    r_star: ca.SX
    xi: ca.SX
    De: ca.SX
    xi_norm: ca.SX
    De_norm: ca.SX
    d_e: ca.SX
    xi_0: ca.SX
    Ks: ca.SX
    gamma: ca.SX
    M: ca.SX
    Mdot: ca.SX
    C: ca.SX
    m_vec: ca.SX
    mdot_vec: ca.SX
    Kp: ca.SX
    P: ca.SX
    P_vec: ca.SX
    Lambda: ca.SX
    q: ca.SX
    qdot: ca.SX
    qddot: ca.SX
    q_des: ca.SX
    qdot_des: ca.SX
    qddot_des: ca.SX
    tau: ca.SX
    tau_s: ca.SX
    G: ca.SX
    F: ca.SX
    M_R: ca.SX
    C_R: ca.SX
    G_R: ca.SX
    F_R: ca.SX
    shapes: dict = field(default_factory=dict)
    structure: str = "grid"

    def tilde(self, name: str) -> ca.SX:
        """``x~ = x* - x-hat`` (the paper's convention below (19) and (23)).

        Parameters
        ----------
        name : {"W", "delta", "rho"}
            The parameter group.

        Returns
        -------
        casadi.SX
            ``star[name] - hat[name]``, shape ``shapes[name]`` ((n, N) for W, (n_in, m) otherwise).

        Raises
        ------
        KeyError
            ``name`` is not one of :data:`PARAMS`.
        """
        return self.star[name] - self.hat[name]

    @property
    def base(self) -> "LyapunovSymbols":
        """The proof's symbols: ``self`` (as :attr:`JointGainSymbols.base`, for code taking either gain kind)."""
        return self

    def theta_trace(self, name: str, a, b, scale=1.0) -> ca.SX:
        """``scale tr(a^T Theta_x^-1 b)`` with the scalar ``Theta_x`` of group ``name`` (the symbol ``iTheta_x``).

        Parameters
        ----------
        name : {"W", "delta", "rho"}
            The parameter group.
        a, b : casadi.SX
            Matrices of the group's shape.
        scale : float
            A factor in front (``1/2`` in V of (23)).

        Returns
        -------
        casadi.SX, scalar
            The trace term (in the units of V [J] when ``a``, ``b`` are parameter matrices).
        """
        return scale * self.theta_inv[name] * frobenius_dot(a, b)

    def gamma_matrix(self, name: str) -> ca.SX:
        """``Gamma`` acting on the rows of group ``name``: the scalar ``gamma`` (one gain for all joints).

        Parameters
        ----------
        name : {"W", "delta", "rho"}
            The parameter group (the scalar gain is the same for every group).

        Returns
        -------
        casadi.SX, scalar
            The symbol ``gamma``.
        """
        return self.gamma

    def theta_inverses(self) -> list:
        """The pairs ``(iTheta_x, Theta_x)``: the relations ``iTheta_x Theta_x = 1``.

        For the ``inverses`` of :func:`symbolic.verify.lyapunov_common.identity_holds`.
        """
        return [(self.theta_inv[k], self.theta[k]) for k in PARAMS]


def lyapunov_symbols(n: int = 2, n_rules: int = 3, n_in: int = 2, n_mf: int = 3,
                     structure: str = "grid") -> LyapunovSymbols:
    """Create the free symbols of the proof.

    Parameters
    ----------
    n : int
        Joints (>= 1; the paper: 2).
    n_rules : int
        Rules N (>= 1; ``n n_mf`` for ``"per_joint"``).
    n_in, n_mf : int
        FNN inputs and memberships per input: ``delta``, ``rho`` are (n_in, n_mf).
    structure : {"grid", "per_joint"}
        The FNN output layer (:data:`STRUCTURES`): ``W`` (n, N) and ``r`` (N, 1), or ``W`` and the
        rule matrix ``r`` both (n, n_mf).

    Returns
    -------
    LyapunovSymbols
        Fresh symbols of the given sizes (every block a distinct ``casadi.SX`` symbol).

    Raises
    ------
    ConfigError
        A size is not an integer >= 1, ``structure`` unknown, or ``n_rules != n n_mf`` for ``"per_joint"``.
    """
    n = check_int("n", n, 1)
    N = check_int("n_rules", n_rules, 1)
    n_in = check_int("n_in", n_in, 1)
    m = check_int("n_mf", n_mf, 1)
    if structure not in STRUCTURES:
        raise ConfigError(f"structure: expected one of {', '.join(STRUCTURES)}, got {structure!r}")
    if structure == "per_joint" and N != n * m:
        raise ConfigError(f"n_rules: expected n * n_mf = {n * m} rules for structure='per_joint', got {N}")
    sx = ca.SX.sym
    r_shape = (N, 1) if structure == "grid" else (n, m)
    shapes = {"W": (n, N) if structure == "grid" else (n, m), "delta": (n_in, m), "rho": (n_in, m), "r": r_shape}
    M, m_vec = _sym_symmetric("M", n)
    Mdot, mdot_vec = _sym_symmetric("Mdot", n)
    P, P_vec = _sym_symmetric("P", n)
    M_R, _ = _sym_symmetric("M_R", n)
    return LyapunovSymbols(
        n=n, n_rules=N, n_in=n_in, n_mf=m,
        s=sx("s", n), sigma=sx("sigma", n), sdot=sx("sdot", n),
        s_norm=sx("ns"), s_norm_inv=sx("ins"), s_norm_eps=sx("ns_eps"), s_norm_eps_inv=sx("ins_eps"),
        eps=sx("eps"), sgn=sx("sgn", n), s_abs=sx("abs_s", n),
        hat={k: sx(f"{k}_hat", *shapes[k]) for k in PARAMS},
        star={k: sx(f"{k}_star", *shapes[k]) for k in PARAMS},
        hat_dot={k: sx(f"{k}_hat_dot", *shapes[k]) for k in PARAMS},
        theta={k: sx(f"Theta_{k}") for k in PARAMS},
        theta_inv={k: sx(f"iTheta_{k}") for k in PARAMS},
        alpha={k: sx(f"alpha_{k}") for k in PARAMS},
        tilde_norm={k: sx(f"n_{k}_tilde") for k in PARAMS},
        star_norm={k: sx(f"n_{k}_star") for k in PARAMS},
        r=sx("r", *r_shape), r_star=sx("r_star", *r_shape), xi=sx("xi", n), De=sx("De", n),
        xi_norm=sx("n_xi"), De_norm=sx("n_De"), d_e=sx("d_e"), xi_0=sx("xi_0"), Ks=sx("Ks"), gamma=sx("gamma"),
        M=M, Mdot=Mdot, C=sx("C", n, n), m_vec=m_vec, mdot_vec=mdot_vec,
        Kp=ca.diag(sx("Kp", n)), P=P, P_vec=P_vec, Lambda=ca.diag(sx("Lambda", n)),
        q=sx("q", n), qdot=sx("qdot", n), qddot=sx("qddot", n), q_des=sx("q_des", n), qdot_des=sx("qdot_des", n),
        qddot_des=sx("qddot_des", n), tau=sx("tau", n), tau_s=sx("tau_s", n), G=sx("G", n), F=sx("F", n),
        M_R=M_R, C_R=sx("C_R", n, n), G_R=sx("G_R", n), F_R=sx("F_R", n), shapes=shapes, structure=structure)


def check_symbols(sym) -> LyapunovSymbols:
    """``sym``, or fresh :func:`lyapunov_symbols` for None.

    Parameters
    ----------
    sym : LyapunovSymbols or None
        The proof's free symbols.

    Returns
    -------
    LyapunovSymbols
        ``sym`` itself, or fresh symbols of the paper's sizes.

    Raises
    ------
    ConfigError
        ``sym`` is neither None nor a LyapunovSymbols.
    """
    return _given_or_fresh("sym", sym, LyapunovSymbols, lyapunov_symbols)


def _given_or_fresh(name: str, value, cls: type, make):
    if value is None:
        return make()
    return check_instance(name, value, cls, what=f"{cls.__name__} (from {make.__name__}())")


def check_variant(variant: str) -> str:
    """``variant`` when it is one of :data:`VARIANTS`.

    Parameters
    ----------
    variant : str
        A robust-term variant of (20).

    Returns
    -------
    str
        ``variant``, unchanged.

    Raises
    ------
    ConfigError
        ``variant`` is not one of :data:`VARIANTS`.
    """
    return _check_choice(variant, VARIANTS)


def _check_choice(variant: str, choices: tuple, what: str = "") -> str:
    if variant not in choices:
        raise ConfigError(f"variant: expected one of {', '.join(choices)}{what}, got {variant!r}")
    return variant


def frobenius_dot(a, b) -> ca.SX:
    """Frobenius inner product ``tr(a^T b)`` (vectors: ``a^T b``).

    Parameters
    ----------
    a, b : casadi.SX
        Matrices of one shape.

    Returns
    -------
    casadi.SX, scalar
        ``tr(a^T b)``, the sum of the element-wise products.
    """
    return ca.dot(ca.SX(a), ca.SX(b))


# ---------------------------------------------------------------------------------------------
# the controller, the closed loop and V

def fnn_output(sym: LyapunovSymbols, W) -> ca.SX:
    """The FNN output (9) with weights ``W`` at the rules ``sym.r``: ``W r`` (grid) or ``sum2(W o R)`` (per joint).

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols (:func:`lyapunov_symbols`). Gives the rules ``r`` and the structure.
    W : casadi.SX, shape ``sym.shapes["W"]``
        ``W-hat``, ``W*`` or ``W~``.

    Returns
    -------
    casadi.SX, shape (n, 1)
        The FNN output ``f-hat`` [N m], one entry per joint.
    """
    if sym.structure == "per_joint":
        return ca.sum2(W * sym.r)
    return ca.mtimes(W, sym.r)


def fnn_gradient(sym: LyapunovSymbols) -> ca.SX:
    """``d(s^T f-hat)/dW``: ``s r^T`` (grid) or ``diag(s) R`` (per joint), the shape of ``W``.

    With it the law (22) ``W-hat-dot = Theta_W (fnn_gradient - ||s|| Gamma W-hat)`` cancels
    ``s^T W~ r`` in (25) for either structure (:func:`symbolic.control.fnnsmc.fnnsmc_update_expr`).

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols (:func:`lyapunov_symbols`).

    Returns
    -------
    casadi.SX, shape ``sym.shapes["W"]``
        The gradient, one entry per weight.
    """
    if sym.structure == "per_joint":
        return ca.repmat(sym.s, 1, sym.shapes["W"][1]) * sym.r
    return ca.mtimes(sym.s, sym.r.T)


def eta_expr(sym: LyapunovSymbols) -> ca.SX:
    """``eta_alpha = (alpha_w^2 + alpha_delta^2 + alpha_rho^2) / 4`` of (20).

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols (``alpha`` used).

    Returns
    -------
    casadi.SX, scalar
        ``eta_alpha`` in the symbols ``alpha_W``, ``alpha_delta``, ``alpha_rho``.
    """
    return sum((sym.alpha[k] ** 2 for k in PARAMS), ca.SX(0)) / 4


def norm_and_inverse(sym: LyapunovSymbols, variant: str) -> tuple:
    """``(||s||, 1/||s||)`` of ``variant``: the ``||s||_eps`` symbols for ``"eps"``, else the exact ones.

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols.
    variant : {"printed", "corrected", "eps"}
        Robust term (20) and norm in (22).

    Returns
    -------
    (casadi.SX, casadi.SX)
        ``||s||`` [rad/s] and its inverse, as symbols of ``sym``.
    """
    return (sym.s_norm_eps, sym.s_norm_eps_inv) if variant == "eps" else (sym.s_norm, sym.s_norm_inv)


def robust_term(sym: LyapunovSymbols, variant: str = "corrected") -> ca.SX:
    """The robust term (20): ``tau_s = -/+ gamma eta s / ||s|| + Ks sgn(s)``.

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols.
    variant : {"printed", "corrected", "eps"}
        ``"printed"``: minus sign, exactly as printed in (20); ``"corrected"``: plus sign;
        ``"eps"``: plus sign with ``1/||s||_eps``.

    Returns
    -------
    casadi.SX, shape (n, 1)
        The robust torque ``tau_s`` [N m], one entry per joint.

    Raises
    ------
    ConfigError
        ``variant`` is not one of :data:`VARIANTS`.
    """
    check_variant(variant)
    _, inv = norm_and_inverse(sym, variant)
    sign = -1 if variant == "printed" else 1
    return sign * sym.gamma * eta_expr(sym) * sym.s * inv + sym.Ks * sym.sgn


def adaptive_laws(sym: LyapunovSymbols, variant: str = "corrected") -> dict:
    """The adaptive laws (22), shape-corrected, and ``sigmadot = s``.

    ``W-hat-dot = Theta_w (s r^T - gamma ||s|| W-hat)`` (the printed ``Theta_w r s^T`` is N x n),
    ``delta-hat-dot = -gamma Theta_delta ||s|| delta-hat``,
    ``rho-hat-dot = -gamma Theta_rho ||s|| rho-hat``; ``||s||`` is ``||s||_eps`` for ``"eps"``.

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols.
    variant : {"printed", "corrected", "eps"}
        ``"eps"`` uses ``||s||_eps``; the other two ``||s||`` (the laws (22) do not depend on the
        sign of (20)).

    Returns
    -------
    dict
        Keys ``"W"``, ``"delta"``, ``"rho"``, ``"sigma"``.

    Raises
    ------
    ConfigError
        ``variant`` is not one of :data:`VARIANTS`.
    """
    check_variant(variant)
    ns, _ = norm_and_inverse(sym, variant)
    g = sym.gamma
    return {
        "W": sym.theta["W"] * (fnn_gradient(sym) - g * ns * sym.hat["W"]),
        "delta": -g * sym.theta["delta"] * ns * sym.hat["delta"],
        "rho": -g * sym.theta["rho"] * ns * sym.hat["rho"],
        "sigma": sym.s,
    }


def closed_loop_rhs(sym: LyapunovSymbols, tau_s=None) -> ca.SX:
    """Right-hand side of (21): ``M sdot = W~ r - (Kp + C) s - tau_s - P sigma + De + xi``.

    ``tau_s`` defaults to the generic symbol ``sym.tau_s``.

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols.
    tau_s : casadi.SX, shape (n, 1), optional
        The robust term (e.g. :func:`robust_term`).

    Returns
    -------
    casadi.SX, shape (n, 1)
        The right-hand side of (21), with ``W~ = W* - W-hat`` and ``sigma`` for ``int s dt``.
    """
    tau_s = sym.tau_s if tau_s is None else tau_s
    return (fnn_output(sym, sym.tilde("W")) - ca.mtimes(sym.Kp + sym.C, sym.s) - tau_s
            - ca.mtimes(sym.P, sym.sigma) + sym.De + sym.xi)


def lyapunov_function(sym: LyapunovSymbols) -> ca.SX:
    """``V`` of (23), with the scalars ``1/Theta_x`` as the symbols ``iTheta_x``.

    ``V = 1/2 s^T M s + 1/2 sigma^T P sigma + sum_x 1/(2 Theta_x) tr(x~^T x~)``.

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols.

    Returns
    -------
    casadi.SX, scalar
        ``V`` of (23) in the symbols ``s``, ``sigma``, ``M`` (symmetric), ``P``, ``x-hat``, ``x*`` and
        ``iTheta_x``.
    """
    return _lyapunov_function(sym)


def _lyapunov_function(gains) -> ca.SX:
    """``V`` of (23) for either gain kind (``1/2 tr(x~^T Theta_x^-1 x~)`` by ``gains.theta_trace``)."""
    sym = gains.base
    V = 0.5 * ca.mtimes([sym.s.T, sym.M, sym.s]) + 0.5 * ca.mtimes([sym.sigma.T, sym.P, sym.sigma])
    for k in PARAMS:
        xt = sym.tilde(k)
        V = V + gains.theta_trace(k, xt, xt, 0.5)
    return V


def raw_derivative(sym: LyapunovSymbols, rates: Mapping) -> ca.SX:
    """``dV/dt`` by the chain rule: state ``[s, sigma, x-hat]`` with rates ``[sdot, s, rates]``, plus M.

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols.
    rates : mapping
        ``d/dt x-hat`` for each of :data:`PARAMS`.

    Returns
    -------
    casadi.SX, scalar
        ``dV/dt`` of (24) in terms of the symbol ``sdot`` (and ``Mdot``).
    """
    return _raw_derivative(sym, rates)


def _raw_derivative(gains, rates: Mapping) -> ca.SX:
    """``dV/dt`` of :func:`_lyapunov_function` by the chain rule, for either gain kind."""
    sym = gains.base
    V = _lyapunov_function(gains)
    z = ca.vertcat(sym.s, sym.sigma, *[ca.vec(sym.hat[k]) for k in PARAMS])
    zdot = ca.vertcat(sym.sdot, sym.s, *[ca.vec(ca.SX(rates[k])) for k in PARAMS])
    return ca.jtimes(V, z, zdot) + ca.jtimes(V, sym.m_vec, sym.mdot_vec)


def lyapunov_derivative(sym: LyapunovSymbols, variant: str | None = "corrected", *, rates: Mapping | None = None,
                        tau_s=None) -> ca.SX:
    """``dV/dt`` of (23) along the closed loop (21), as a polynomial free of ``sdot``.

    The chain rule gives ``dV/dt`` in terms of the symbol ``sdot``; along (21) the relation
    ``g = M sdot - rhs(21) = 0`` holds, so ``dV/dt - s^T g`` equals ``dV/dt`` on trajectories and
    no longer depends on ``sdot`` (checked in :func:`check_vdot`).

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols.
    variant : {"printed", "corrected", "eps"} or None
        Robust term (20) and norm in (22); None: the generic symbols ``tau_s`` and the generic
        rates ``hat_dot`` (unless ``rates``/``tau_s`` are given).
    rates : mapping, optional
        The parameter rates (default: the laws (22) of ``variant``).
    tau_s : SX, optional
        The robust term (default: (20) of ``variant``).

    Returns
    -------
    casadi.SX scalar
        ``dV/dt`` [W] along (21), free of the symbol ``sdot``.

    Raises
    ------
    ConfigError
        ``variant`` is neither None nor one of :data:`VARIANTS`.
    """
    if variant is not None:
        check_variant(variant)
    return _derivative_along(sym, variant, rates, tau_s, adaptive_laws, robust_term)


def _derivative_along(gains, variant, rates, tau_s, laws, robust) -> ca.SX:
    """``dV/dt - s^T (M sdot - rhs(21))`` for either gain kind; ``laws``/``robust`` give the defaults of ``variant``."""
    sym = gains.base
    if rates is None:
        rates = sym.hat_dot if variant is None else laws(gains, variant)
    if tau_s is None:
        tau_s = sym.tau_s if variant is None else robust(gains, variant)
    g = ca.mtimes(sym.M, sym.sdot) - closed_loop_rhs(sym, tau_s)
    return _raw_derivative(gains, rates) - ca.dot(sym.s, g)


def vdot_margin(sym: LyapunovSymbols, variant: str = "corrected") -> ca.SX:
    """``Vdot + s^T Kp s`` along the closed loop: Theorem 1 claims it is <= 0.

    Parameters
    ----------
    sym : LyapunovSymbols
        The proof's free symbols.
    variant : {"printed", "corrected", "eps"}
        Robust term (20) and norm in (22), as in :func:`robust_term`.

    Returns
    -------
    casadi.SX, scalar
        ``lyapunov_derivative(sym, variant) + s^T Kp s`` (24)-(25) along (21) with the laws (22).

    Raises
    ------
    ConfigError
        ``variant`` is not one of :data:`VARIANTS`.
    """
    return lyapunov_derivative(sym, variant) + ca.mtimes([sym.s.T, sym.Kp, sym.s])


# ---------------------------------------------------------------------------------------------
# per-joint (diagonal) gains

@dataclass(frozen=True, eq=False)
class JointGainSymbols:
    """Per-joint gains of (20), (22), (23) on top of the proof's symbols (all casadi.SX).

    Attributes
    ----------
    base : LyapunovSymbols
        The proof's free symbols (``s``, ``M``, ``W-hat``, ...).
    gamma : (n, 1)
        ``gamma_j`` of (20)/(22), one per joint.
    theta, theta_inv : dict of str -> (n, 1)
        ``Theta_{x,j}`` and the symbols ``1/Theta_{x,j}`` (relations ``Theta iTheta = 1``).
    k_r : (n, 1)
        The gains of ``s/||s||`` in (20) (``robust_gain``; ``gamma eta`` in the paper).
    Ks : (n, 1)
        The switching gains of (20).
    gamma_max, k_min : scalar
        Symbols standing for ``max_j gamma_j`` and ``min_j k_r,j`` (facts ``gamma_j <= gamma_max``,
        ``k_r,j >= k_min``).
    row_star_norm, row_tilde_norm : dict of str -> (rows, 1)
        ``||x*_r||`` and ``||x~_r||`` of each row ``r`` of ``x = W, delta, rho`` (squares equal to
        the row sums of squares, non-negative).
    """

    base: LyapunovSymbols
    gamma: ca.SX
    theta: dict
    theta_inv: dict
    k_r: ca.SX
    Ks: ca.SX
    gamma_max: ca.SX
    k_min: ca.SX
    row_star_norm: dict
    row_tilde_norm: dict

    @property
    def n(self) -> int:
        """Joints."""
        return self.base.n

    def rows(self, name: str) -> int:
        """Rows of the parameter group ``name`` (n for W, n_in for delta and rho).

        Parameters
        ----------
        name : {"W", "delta", "rho"}
            The parameter group.

        Returns
        -------
        int
            The number of rows of the group's matrix.
        """
        return self.base.shapes[name][0]

    def joint_of_row(self, row: int) -> int:
        """The joint whose gains act on ``row`` (``row mod n``).

        W row i is joint i's output; delta/rho row ``c n + i`` is input ``c`` of joint i.

        Parameters
        ----------
        row : int
            A row of a parameter group's matrix (>= 0).

        Returns
        -------
        int
            The joint, in 0..n-1.
        """
        return row % self.base.n

    def row_matrix(self, name: str, values) -> ca.SX:
        """A (rows, cols) SX whose row ``r`` repeats ``values[joint_of_row(r)]`` (a diagonal gain on the rows).

        Parameters
        ----------
        name : {"W", "delta", "rho"}
            The parameter group giving the shape.
        values : casadi.SX, shape (n, 1)
            One entry per joint.

        Returns
        -------
        casadi.SX, shape ``base.shapes[name]``
            The row gains as a matrix the shape of group ``name``.
        """
        rows, cols = self.base.shapes[name]
        return ca.repmat(ca.vertcat(*[values[self.joint_of_row(r)] for r in range(rows)]), 1, cols)

    def theta_trace(self, name: str, a, b, scale=1.0) -> ca.SX:
        """``scale tr(a^T Theta_x^-1 b)`` with the diagonal ``Theta_x`` of the row gains (``iTheta_{x,j}``).

        Parameters
        ----------
        name : {"W", "delta", "rho"}
            The parameter group.
        a, b : casadi.SX
            Matrices of the group's shape.
        scale : float
            A factor in front (``1/2`` in V of (23)).

        Returns
        -------
        casadi.SX, scalar
            The trace term (in the units of V [J] when ``a``, ``b`` are parameter matrices).
        """
        return scale * frobenius_dot(a, self.row_matrix(name, self.theta_inv[name]) * b)

    def gamma_matrix(self, name: str) -> ca.SX:
        """``Gamma`` acting on the rows of group ``name``: :meth:`row_matrix` of the ``gamma_j``.

        Parameters
        ----------
        name : {"W", "delta", "rho"}
            The parameter group giving the shape.

        Returns
        -------
        casadi.SX, shape ``base.shapes[name]``
            Row ``r`` holds ``gamma`` of the joint of row ``r``.
        """
        return self.row_matrix(name, self.gamma)

    def theta_inverses(self) -> list:
        """The pairs ``(iTheta_{x,j}, Theta_{x,j})``: the relations ``iTheta_{x,j} Theta_{x,j} = 1``.

        For the ``inverses`` of :func:`symbolic.verify.lyapunov_common.identity_holds`.
        """
        return [(self.theta_inv[k][j], self.theta[k][j]) for k in PARAMS for j in range(self.n)]


def joint_gain_symbols(sym: LyapunovSymbols | None = None) -> JointGainSymbols:
    """Per-joint gain symbols on top of ``sym``.

    Parameters
    ----------
    sym : LyapunovSymbols, optional
        The proof's free symbols (default: a fresh :func:`lyapunov_symbols`).

    Returns
    -------
    JointGainSymbols
        Fresh per-joint gain symbols (``k_r``, ``Ks``, ``gamma``, ``Theta_x`` one per joint) over ``sym``.

    Raises
    ------
    ConfigError
        ``sym`` is neither None nor a LyapunovSymbols.
    """
    sym = check_symbols(sym)
    n = sym.n
    sx = ca.SX.sym
    return JointGainSymbols(
        base=sym, gamma=sx("gamma_j", n), theta={k: sx(f"Theta_{k}_j", n) for k in PARAMS},
        theta_inv={k: sx(f"iTheta_{k}_j", n) for k in PARAMS}, k_r=sx("k_r", n), Ks=sx("Ks_j", n),
        gamma_max=sx("gamma_max"), k_min=sx("k_min"),
        row_star_norm={k: sx(f"n_{k}_star_row", sym.shapes[k][0]) for k in PARAMS},
        row_tilde_norm={k: sx(f"n_{k}_tilde_row", sym.shapes[k][0]) for k in PARAMS})


def check_joint_symbols(jsym) -> JointGainSymbols:
    """``jsym``, or fresh :func:`joint_gain_symbols` for None.

    Parameters
    ----------
    jsym : JointGainSymbols or None
        The per-joint gain symbols, or None for fresh ones.

    Returns
    -------
    JointGainSymbols
        ``jsym`` itself, or fresh per-joint gain symbols.

    Raises
    ------
    ConfigError
        ``jsym`` is neither None nor a JointGainSymbols.
    """
    return _given_or_fresh("jsym", jsym, JointGainSymbols, joint_gain_symbols)


def check_joint_variant(variant: str) -> str:
    """``variant`` when it is one of :data:`JOINT_VARIANTS`.

    Parameters
    ----------
    variant : str
        A robust-term variant of (20) with per-joint gains.

    Returns
    -------
    str
        ``variant``, unchanged.

    Raises
    ------
    ConfigError
        ``variant`` is not one of :data:`JOINT_VARIANTS`.
    """
    return _check_choice(variant, JOINT_VARIANTS, " for per-joint gains")


def joint_robust_term(jsym: JointGainSymbols, variant: str = "corrected") -> ca.SX:
    """The robust term (20) with per-joint gains: ``tau_s,j = k_r,j s_j/||s|| + Ks_j sgn(s_j)``.

    This is :func:`symbolic.control.fnnsmc.fnnsmc_torque_expr`'s ``tau_s`` with ``robust_term="corrected"``
    (``k_r = gamma eta`` when ``robust_gain`` is None).

    Parameters
    ----------
    jsym : JointGainSymbols
        The per-joint gain symbols over the proof's symbols (:func:`joint_gain_symbols`).
    variant : {"corrected", "eps"}
        ``1/||s||`` or ``1/||s||_eps``.

    Returns
    -------
    casadi.SX, shape (n, 1)
        The robust torque ``tau_s`` [N m], one entry per joint.

    Raises
    ------
    ConfigError
        ``variant`` is not one of :data:`JOINT_VARIANTS`.
    """
    check_joint_variant(variant)
    sym = jsym.base
    _, inv = norm_and_inverse(sym, variant)
    return jsym.k_r * sym.s * inv + jsym.Ks * sym.sgn


def joint_adaptive_laws(jsym: JointGainSymbols, variant: str = "corrected") -> dict:
    """The adaptive laws (22), shape-corrected, with per-joint gains on the rows (as in ``fnnsmc_update_expr``).

    ``W-hat-dot = Theta_W (s r^T - ||s|| Gamma W-hat)``, ``delta-hat-dot = -||s|| Gamma Theta_delta
    delta-hat``, ``rho-hat-dot = -||s|| Gamma Theta_rho rho-hat``, each ``Theta``/``Gamma`` the
    diagonal matrix of the row gains (:meth:`JointGainSymbols.row_matrix`); ``sigmadot = s``.

    Parameters
    ----------
    jsym : JointGainSymbols
        The per-joint gain symbols over the proof's symbols (:func:`joint_gain_symbols`).
    variant : {"corrected", "eps"}
        ``||s||`` or ``||s||_eps`` in the leakage terms.

    Returns
    -------
    dict
        Keys ``"W"``, ``"delta"``, ``"rho"``, ``"sigma"``.

    Raises
    ------
    ConfigError
        ``variant`` is not one of :data:`JOINT_VARIANTS`.
    """
    check_joint_variant(variant)
    sym = jsym.base
    ns, _ = norm_and_inverse(sym, variant)
    R = jsym.row_matrix
    return {
        "W": R("W", jsym.theta["W"]) * (fnn_gradient(sym) - ns * (R("W", jsym.gamma) * sym.hat["W"])),
        "delta": -ns * (R("delta", jsym.gamma) * R("delta", jsym.theta["delta"]) * sym.hat["delta"]),
        "rho": -ns * (R("rho", jsym.gamma) * R("rho", jsym.theta["rho"]) * sym.hat["rho"]),
        "sigma": sym.s,
    }


def joint_lyapunov_function(jsym: JointGainSymbols) -> ca.SX:
    """``V`` of (23) with diagonal ``Theta``'s.

    ``V = 1/2 s^T M s + 1/2 sigma^T P sigma + sum_x 1/2 tr(x~^T Theta_x^-1 x~)``.

    Parameters
    ----------
    jsym : JointGainSymbols
        The per-joint gain symbols over the proof's symbols (:func:`joint_gain_symbols`).

    Returns
    -------
    casadi.SX, scalar
        In the symbols ``s``, ``sigma``, ``M``, ``P``, ``x-hat``, ``x*`` and ``iTheta_{x,j}``.
    """
    return _lyapunov_function(jsym)


def joint_raw_derivative(jsym: JointGainSymbols, rates: Mapping) -> ca.SX:
    """``dV/dt`` of :func:`joint_lyapunov_function` by the chain rule (as :func:`raw_derivative`).

    Parameters
    ----------
    jsym : JointGainSymbols
        The per-joint gain symbols over the proof's symbols (:func:`joint_gain_symbols`).
    rates : mapping
        ``d/dt x-hat`` for each of :data:`PARAMS`.

    Returns
    -------
    casadi.SX, scalar
        In terms of the symbol ``sdot`` (and ``Mdot``).
    """
    return _raw_derivative(jsym, rates)


def joint_lyapunov_derivative(jsym: JointGainSymbols, variant: str | None = "corrected", *,
                              rates: Mapping | None = None, tau_s=None) -> ca.SX:
    """``dV/dt`` along the closed loop (21) with per-joint gains, free of ``sdot`` (as :func:`lyapunov_derivative`).

    The closed loop is (21) for both compensations (for ``"full"`` with the model mismatch in
    place of ``f``, :func:`symbolic.verify.lyapunov_full.check_full_error_dynamics`).

    Parameters
    ----------
    jsym : JointGainSymbols
        The per-joint gain symbols over the proof's symbols (:func:`joint_gain_symbols`).
    variant : {"corrected", "eps"} or None
        None: the generic ``tau_s`` and rates ``hat_dot`` (unless given).
    rates : mapping, optional
        Parameter rates (default: :func:`joint_adaptive_laws` of ``variant``).
    tau_s : SX, optional
        Robust term (default: :func:`joint_robust_term` of ``variant``).

    Returns
    -------
    casadi.SX scalar
        ``dV/dt`` [W] along (21), free of the symbol ``sdot``.

    Raises
    ------
    ConfigError
        ``variant`` is neither None nor one of :data:`JOINT_VARIANTS`.
    """
    if variant is not None:
        check_joint_variant(variant)
    return _derivative_along(jsym, variant, rates, tau_s, joint_adaptive_laws, joint_robust_term)


def joint_vdot_margin(jsym: JointGainSymbols, variant: str = "corrected") -> ca.SX:
    """``Vdot + s^T Kp s`` along the closed loop with per-joint gains (claimed <= 0, or <= k_min eps for ``"eps"``).

    Parameters
    ----------
    jsym : JointGainSymbols
        The per-joint gain symbols over the proof's symbols (:func:`joint_gain_symbols`).
    variant : {"corrected", "eps"}
        ``||s||`` (corrected) or ``||s||_eps`` (eps) in (20) and (22).

    Returns
    -------
    casadi.SX, scalar
        ``Vdot + s^T Kp s`` [W] as a polynomial in the symbols.

    Raises
    ------
    ConfigError
        ``variant`` is not one of :data:`JOINT_VARIANTS`.
    """
    sym = jsym.base
    return joint_lyapunov_derivative(jsym, variant) + ca.mtimes([sym.s.T, sym.Kp, sym.s])
