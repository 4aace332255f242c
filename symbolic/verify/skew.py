"""Property 2 of Section II, eq. (3): ``Mdot - 2C`` skew-symmetric, and ``C qdot`` from ``M`` alone.

:func:`check_skew_symmetry` tries the proof strategies in order, each a function of its own:

1. :func:`prove_by_canonical_form` - the trig canonical form of :mod:`symbolic.verify.canonical`
   (within its work budget: the paper arm, planar 3-link arms, the Puma 560);
2. :func:`prove_by_structure` - for a derived model beyond that budget (a general 6-joint DH
   arm): :func:`christoffel_lemma` exactly over free symbols, M symmetric, and the model's C
   equal to the Christoffel symbols of its M at :data:`LINK_POINTS` random points;
3. :func:`sample_skew` - random points, uncertified; it also supplies the counterexample when an
   exact proof shows that an identity fails.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from symbolic.verify.canonical import NotPolynomial, coefficient_verdict, flatten, to_polys
from symbolic.verify.checkresult import CheckResult
from symbolic.errors import ModelError, check_int, check_model
from symbolic.jsonable import jsonable
from symbolic.model.robot import RobotModel
from symbolic.verify.sampling import SAMPLE_RTOL, eval_matrices, point, sample_count, torus

__all__ = [
    "LINK_POINTS",
    "LINK_RTOL",
    "SkewProof",
    "coriolis_vector",
    "structurally_symmetric",
    "christoffel_lemma",
    "prove_by_canonical_form",
    "prove_by_structure",
    "SkewSamples",
    "sample_skew",
    "check_skew_symmetry",
]


def coriolis_vector(model: RobotModel) -> ca.SX:
    """``h(q, qdot) = Mdot qdot - 1/2 d(qdot^T M qdot)/dq``: the Coriolis/centripetal vector from M alone.

    Parameters
    ----------
    model : RobotModel
        Supplies ``M``, ``Mdot``, ``q``, ``qdot``.

    Returns
    -------
    casadi.SX, shape (n, 1)
        What ``C qdot`` must equal for any valid ``C`` (Lagrange's equations).
    """
    qd = model.qdot
    kin = ca.mtimes([qd.T, model.M_expr, qd])
    return ca.mtimes(model.Mdot_expr, qd) - 0.5 * ca.gradient(kin, model.q)


def _user_C(model: RobotModel, C):
    """(C as SX in the model's symbols or None, numeric batch evaluator (q, qdot) -> (N, n, n), label).

    Raises ModelError (one line) for anything that is not an (n, n) SX expression of the model's
    ``q``/``qdot`` or a Function ``(q (n, 1), qdot (n, 1)) -> (n, n)`` without free symbols.
    """
    n = model.n
    if C is None:
        return model.C_expr, model.C, "the model's own C"
    expected = (f"C: expected a casadi.Function (q, qdot) -> ({n}, {n}) or an SX expression of model.q and "
                f"model.qdot, got")
    allowed = {model.q[i].element_hash() for i in range(n)} | {model.qdot[i].element_hash() for i in range(n)}

    def foreign(expr) -> list:
        return sorted(v.name() for v in ca.symvar(expr) if v.element_hash() not in allowed)

    if isinstance(C, ca.SX):
        if C.shape != (n, n):
            raise ModelError(f"{expected} an SX matrix of shape {C.shape}")
        bad = foreign(C)
        if bad:
            raise ModelError(f"{expected} an SX expression of other symbols {bad}")
        return C, ca.Function("user_C", [model.q, model.qdot], [C]), "the given C expression"
    if isinstance(C, ca.Function):
        if C.n_in() != 2 or C.n_out() < 1 or C.size_in(0) != (n, 1) or C.size_in(1) != (n, 1) \
                or C.size_out(0) != (n, n):
            raise ModelError(f"{expected} a Function {C.name()} with inputs "
                             f"{[C.size_in(i) for i in range(C.n_in())]} and outputs "
                             f"{[C.size_out(i) for i in range(C.n_out())]}")
        if C.has_free():
            raise ModelError(f"{expected} a Function {C.name()} with free symbols {list(C.get_free())}")
        try:
            expr = C(model.q, model.qdot)
        except (NotImplementedError, RuntimeError, TypeError):
            expr = None  # e.g. an MX or external Function: numeric only
        if expr is not None:
            bad = foreign(expr)
            if bad:
                raise ModelError(f"{expected} a Function {C.name()} whose output uses other symbols {bad}")
        return expr, C, f"the Function {C.name()}"
    raise ModelError(f"{expected} {type(C).__name__}")


#: Random points at which the structural proof of Property 2 checks ``C = Christoffel(M)``.
LINK_POINTS = 32
#: Relative tolerance of that check: two evaluations of the same Christoffel formula through
#: different derivative code (reverse-mode gradients vs a forward Jacobian) agree to ~1e-15.
LINK_RTOL = 1e-12


def structurally_symmetric(M: ca.SX) -> bool:
    """True when every ``M[j, i]`` is the very same SX node as ``M[i, j]`` (or both are zero).

    Parameters
    ----------
    M : casadi.SX, shape (n, n)
        The matrix (as :mod:`symbolic.model.robot` builds a derived model's inertia matrix).

    Returns
    -------
    bool
        An exact proof of symmetry when True; False proves nothing.
    """
    n = M.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            a, b = M[i, j], M[j, i]
            if not (ca.is_equal(a, b, 0) or (a.is_zero() and b.is_zero())):
                return False
    return True


def _exact_symmetry(M: ca.SX, q: ca.SX):
    """How M is proven symmetric ("structurally identical entries" / "trig canonical form"),
    False when it is proven NOT symmetric, None when neither proof applies within the budget."""
    if structurally_symmetric(M):
        return "structurally identical entries"
    try:
        zero = all(p.is_zero() for p in flatten(to_polys(ca.vec(M - M.T), q)))
    except NotPolynomial:
        return None
    return "trig canonical form" if zero else False


def _christoffel_symbol(d, i: int, j: int, k: int):
    """c_ijk = 1/2 (d_ijk + d_ikj - d_jki), the formula of :func:`symbolic.model.robot.christoffel_C`."""
    return 0.5 * (d[(i, j, k)] + d[(i, k, j)] - d[(j, k, i)])


def christoffel_lemma(n: int) -> dict:
    """Prove exactly, for any ``n``, the algebra behind Property 2 for a Christoffel C.

    Over free symbols ``d_ijk = d_jik`` (standing for ``dM_ij/dq_k`` of a symmetric M) and
    ``u`` (standing for ``qdot``), with ``Mdot_ij = sum_k d_ijk u_k`` and
    ``C_ij = sum_k 1/2 (d_ijk + d_ikj - d_jki) u_k`` (the formula of
    :func:`symbolic.model.robot.christoffel_C`):

    * ``(Mdot - 2C) + (Mdot - 2C)^T == 0`` identically (eq. 3), and
    * ``C u == Mdot u - 1/2 d(u^T M u)/dq`` with ``d(u^T M u)/dq_i = sum_jk d_jki u_j u_k``.

    Both are reduced to canonical polynomial form (:mod:`symbolic.verify.canonical`, no angles: the
    polynomials have at most ``3 n^2`` terms per entry).

    Parameters
    ----------
    n : int
        Number of joints, >= 1.

    Returns
    -------
    dict
        ``skew`` and ``coriolis`` (bool: the identity holds exactly), ``symbols`` (number of free
        symbols).

    Raises
    ------
    ModelError
        ``n`` is not an integer >= 1.
    """
    n = check_int("n", n, 1, ModelError)
    d = {}
    syms = []
    for i in range(n):
        for j in range(i, n):
            for k in range(n):
                v = ca.SX.sym(f"d_{i}_{j}_{k}")
                syms.append(v)
                d[(i, j, k)] = d[(j, i, k)] = v
    u = ca.SX.sym("u", n)
    Md = ca.SX.zeros(n, n)
    C = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            Md[i, j] = sum((d[(i, j, k)] * u[k] for k in range(n)), ca.SX(0))
            C[i, j] = sum((_christoffel_symbol(d, i, j, k) * u[k] for k in range(n)), ca.SX(0))
    N = Md - 2 * C
    grad = ca.vertcat(*[sum((d[(j, k, i)] * u[j] * u[k] for j in range(n) for k in range(n)), ca.SX(0))
                        for i in range(n)])
    h = ca.mtimes(Md, u) - 0.5 * grad
    skew = flatten(to_polys(ca.vec(N + N.T), None))
    cor = flatten(to_polys(ca.mtimes(C, u) - h, None))
    return {"skew": all(p.is_zero() for p in skew), "coriolis": all(p.is_zero() for p in cor),
            "symbols": len(syms) + n}


def _christoffel_link(model: RobotModel, rng, points: int = LINK_POINTS) -> tuple:
    """(max relative deviation, points): the model's C against the Christoffel symbols of its M.

    Independent of :func:`symbolic.model.robot.christoffel_C`: a fresh ``casadi.jacobian`` of
    ``vec(M)`` gives ``d_ijk = dM_ij/dq_k`` numerically (DM evaluation at each point) and the
    Christoffel formula is applied in NumPy; the model's ``C`` Function is evaluated at the same
    random ``(q, qdot)``.
    """
    n = model.n
    J = ca.Function("dM_dq", [model.q], [ca.jacobian(ca.vec(model.M_expr), model.q)])
    worst = 0.0
    for _ in range(points):
        qv = rng.uniform(-np.pi, np.pi, n)
        uv = rng.uniform(-2.0, 2.0, n)
        Jv = np.array(J(ca.DM(qv)))                      # row i + n j, column k (vec is column-major)
        dv = Jv.reshape(n, n, n, order="F")              # dv[i, j, k] = dM_ij / dq_k
        # c_ijk = 1/2 (d_ijk + d_ikj - d_jki)
        c3 = 0.5 * (dv + np.einsum("ikj->ijk", dv) - np.einsum("jki->ijk", dv))
        ref = np.einsum("ijk,k->ij", c3, uv)
        got = np.array(model.C(ca.DM(qv), ca.DM(uv)))
        scale = max(float(np.abs(ref).max()), float(np.abs(got).max()))
        if scale > 0:                                    # scale 0: both exactly zero
            worst = max(worst, float(np.abs(got - ref).max()) / scale)
    return worst, points


def _structural_proof(model: RobotModel, seed: int) -> tuple:
    """Structural exact proof of Property 2 for a derived model: (ok, figures, text or reason)."""
    figures: dict = {}
    sym = _exact_symmetry(model.M_expr, model.q)
    figures["M_symmetry_proof"] = sym if sym else ("NOT symmetric" if sym is False else "unproven")
    if not sym:
        return False, figures, ("M is not symmetric" if sym is False else
                                "the symmetry of M could not be proven within the canonical budget")
    lemma = christoffel_lemma(model.n)
    figures.update(lemma_skew=lemma["skew"], lemma_coriolis=lemma["coriolis"], lemma_symbols=lemma["symbols"])
    if not (lemma["skew"] and lemma["coriolis"]):
        return False, figures, "the Christoffel lemma failed"       # cannot happen: the algebra is exact
    dev, k = _christoffel_link(model, np.random.default_rng(seed + 1))
    figures.update(link_points=k, link_max_rel_error=dev)
    if not dev <= LINK_RTOL:
        return False, figures, (f"the model's C differs from the Christoffel symbols of its M "
                                f"(relative deviation {dev:.3g} at {k} points)")
    return True, figures, (f"structural: Christoffel lemma exact over free symbols + C = Christoffel(M) checked at "
                           f"{k} points (max relative deviation {dev:.2g}), M symmetric ({sym})")


@dataclass
class SkewProof:
    """What one proof strategy of Property 2 established.

    Attributes
    ----------
    skew, coriolis : bool or None
        ``N + N^T = 0`` and ``C qdot = h`` (None: not decided by this strategy).
    figures : dict
        The strategy's figures (merged into the check's figures).
    proof : str or None
        ``"trig canonical form"`` or ``"structural"`` when the strategy decided both identities
        exactly, else None.
    text : str or None
        How the structural proof went (for the detail).
    """

    skew: bool | None = None
    coriolis: bool | None = None
    figures: dict = field(default_factory=dict)
    proof: str | None = None
    text: str | None = None


def prove_by_canonical_form(model: RobotModel, C_sym, h_expr) -> SkewProof:
    """Proof 1: the trig canonical forms of ``N + N^T`` and ``C qdot - h`` (``N = Mdot - 2C``).

    Parameters
    ----------
    model : RobotModel
        Supplies ``Mdot``, ``q``, ``qdot``.
    C_sym : casadi.SX (n, n) or None
        The C checked, in the model's symbols (None: nothing to reduce, undecided).
    h_expr : casadi.SX (n, 1)
        The Coriolis/centripetal vector derived from ``M`` alone.

    Returns
    -------
    SkewProof
        Decided (``proof = "trig canonical form"``, figures ``skew_max_coeff``,
        ``skew_exactly_zero``, ``coriolis_max_coeff``, ``coriolis_exactly_zero``) unless an entry
        is not a trig polynomial or exceeds the budget (figure ``canonical_failed``).
    """
    if C_sym is None:
        return SkewProof()
    N = model.Mdot_expr - 2 * C_sym
    parts = [ca.vec(N + N.T), ca.vec(N), ca.mtimes(C_sym, model.qdot) - h_expr, h_expr]
    sizes = [p.numel() for p in parts]
    try:
        # one interpretation for all four: the shared sub-expressions are expanded once
        flat = flatten(to_polys(ca.vertcat(*parts), model.q))
    except NotPolynomial as err:
        return SkewProof(figures={"canonical_failed": str(err)})
    SP, NP_, DP, HP = (flat[a:a + k] for a, k in zip(np.cumsum([0] + sizes[:-1]), sizes))
    ex_s, skew_ok, md_s, _ = coefficient_verdict(SP, NP_)
    ex_c, cor_ok, md_c, _ = coefficient_verdict(DP, HP)
    figures = {"skew_max_coeff": md_s, "skew_exactly_zero": ex_s, "coriolis_max_coeff": md_c,
               "coriolis_exactly_zero": ex_c}
    return SkewProof(skew_ok, cor_ok, figures, "trig canonical form")


def prove_by_structure(model: RobotModel, seed: int = 0) -> SkewProof:
    """Proof 2, for the model's own C of a derived model: Christoffel lemma + ``C = Christoffel(M)``.

    Parameters
    ----------
    model : RobotModel
        A ``kind == "derived"`` model.
    seed : int
        Seed of the link points (``seed + 1``).

    Returns
    -------
    SkewProof
        Decided true (``proof = "structural"``) or undecided with figure ``structural_failed``;
        figures ``M_symmetry_proof``, ``lemma_*``, ``link_points``, ``link_max_rel_error``.
    """
    ok, figures, text = _structural_proof(model, seed)
    if ok:
        return SkewProof(True, True, figures, "structural", text)
    return SkewProof(figures=figures | {"structural_failed": text})


@dataclass
class SkewSamples:
    """Residuals of Property 2 at random points (:func:`sample_skew`), and the worst point of each identity.

    Attributes
    ----------
    figures : dict
        ``max_abs_N_plus_NT``, ``max_coriolis_residual``.
    skew, coriolis : bool
        The sampled verdicts of ``N + N^T = 0`` and ``C qdot = h``.
    skew_cex, coriolis_cex : dict
        The worst point of each (JSON values).
    """

    figures: dict
    skew: bool
    coriolis: bool
    skew_cex: dict
    coriolis_cex: dict


def sample_skew(model: RobotModel, C_fun: ca.Function, h_expr, samples: int, seed: int = 0) -> SkewSamples:
    """Proof 3 (uncertified): ``N + N^T`` and ``C qdot - h`` at ``samples`` random points.

    Parameters
    ----------
    model : RobotModel
        Supplies ``Mdot``.
    C_fun : casadi.Function
        ``(q, qdot) -> C``.
    h_expr : casadi.SX (n, 1)
        The Coriolis/centripetal vector derived from ``M``.
    samples : int
        Random ``q`` on the torus, ``qdot`` in ``[-2, 2]`` rad/s.
    seed : int
        Seed of the points.

    Returns
    -------
    SkewSamples
        ``figures`` (``max_abs_N_plus_NT``, ``max_coriolis_residual``), the sampled verdicts
        ``skew``, ``coriolis`` (residuals within :data:`symbolic.verify.sampling.SAMPLE_RTOL` of the
        terms' scale) and the worst points ``skew_cex`` (``q``, ``qdot``, the vector ``x``,
        ``xT_N_x``, ``N_plus_NT``) and ``coriolis_cex``.
    """
    n = model.n
    Mdot_f = ca.Function("Mdot", [model.q, model.qdot], [model.Mdot_expr])
    h_f = ca.Function("h", [model.q, model.qdot], [h_expr])
    rng = np.random.default_rng(seed)
    Q, QD = torus(rng, n, samples), rng.uniform(-2.0, 2.0, (n, samples))
    Md = eval_matrices(Mdot_f, [Q, QD])
    Cs = eval_matrices(C_fun, [Q, QD])
    Nn = Md - 2 * Cs
    S = Nn + Nn.transpose(0, 2, 1)
    res = np.abs(S).reshape(samples, -1).max(axis=1)
    scale_n = max(1.0, float(np.abs(Nn).max()))
    hv = eval_matrices(h_f, [Q, QD])[:, :, 0]
    cq = np.einsum("kij,jk->ki", Cs, QD)
    cres = np.linalg.norm(cq - hv, axis=1)
    scale_h = max(1.0, float(np.abs(hv).max()))
    k = int(np.argmax(res))
    w, V = np.linalg.eigh(0.5 * S[k])
    x = V[:, int(np.argmax(np.abs(w)))]
    skew_cex = point(q=Q[:, k], qdot=QD[:, k], x=list(x), xT_N_x=float(x @ Nn[k] @ x), N_plus_NT=S[k])
    kc = int(np.argmax(cres))
    cor_cex = point(q=Q[:, kc], qdot=QD[:, kc], C_qdot=cq[kc], derived_coriolis_vector=hv[kc])
    return SkewSamples({"max_abs_N_plus_NT": float(res.max()), "max_coriolis_residual": float(cres.max())},
                    bool(res.max() <= SAMPLE_RTOL * scale_n), bool(cres.max() <= SAMPLE_RTOL * scale_h),
                    skew_cex, cor_cex)


def check_skew_symmetry(model: RobotModel, C=None, samples: int | None = None, *, seed: int = 0) -> CheckResult:
    """Property 2, eq. (3): ``x^T (Mdot - 2C) x = 0`` for all x, i.e. ``N + N^T = 0`` with ``N = Mdot - 2C``.

    Besides skew-symmetry, ``C qdot`` is compared with the Coriolis/centripetal vector derived from
    ``M`` alone, ``h = Mdot qdot - 1/2 d(qdot^T M qdot)/dq``, so a ``C`` that gives the right
    ``C qdot`` but breaks eq. (3) is told apart from a wrong ``C qdot``.  The check holds when
    both do.  Proofs, in order:

    1. :func:`prove_by_canonical_form`: the trig canonical form of ``N + N^T`` and ``C qdot - h``
       (:mod:`symbolic.verify.canonical`), within its work budget (enough for the paper arm, planar
       3-link arms, the Puma 560);
    2. :func:`prove_by_structure`, for the model's own C of a ``kind == "derived"`` model whose
       canonical form exceeds the budget (e.g. a general 6-joint DH arm): structural, for any n -
       :func:`christoffel_lemma` proves exactly that a Christoffel C of a symmetric M satisfies
       both identities, M is proven symmetric (identical SX nodes, or canonical form), and the
       model's C is checked to equal the Christoffel symbols of its M (independent Jacobian) at
       ``LINK_POINTS`` random points to ``LINK_RTOL`` relative;
    3. otherwise :func:`sample_skew`: ``samples`` random points, uncertified (a violation confined
       between the samples can be missed).  The samples also give the counterexample when an
       exact proof shows an identity fails.

    Parameters
    ----------
    model : RobotModel
        The arm whose ``Mdot`` and ``C`` are checked.
    C : None, casadi.SX (n, n) or casadi.Function (q, qdot) -> C
        The C to check (default: the model's own).  An SX Function is expanded symbolically in
        the model's symbols; a Function that cannot be called on SX is checked by sampling.
    samples : int, optional
        Sample points for a sampled check or to find a counterexample (default 4096).
    seed : int
        Seed of the random points.

    Returns
    -------
    CheckResult
        ``"P2_skew_symmetry"``; method ``"exact"`` when proof 1 or 2 applies (figure ``proof``
        names it).  Figures: ``skew_symmetric``, ``coriolis_vector_matches``, the methods, the
        largest sampled residual ``max_abs_N_plus_NT`` (when sampled) and the canonical
        coefficient differences.  On failure the counterexample gives ``q``, ``qdot``, the vector
        ``x`` (eigenvector of the symmetric part of N) and ``xT_N_x``.

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel, or ``C`` is not an (n, n) SX expression of
        ``model.q``/``model.qdot`` or a Function ``(q, qdot) -> (n, n)`` without free symbols.
    ConfigError
        ``samples`` is not an integer >= 1.
    """
    model = check_model("model", model)
    samples = sample_count(samples)
    C_sym, C_fun, label = _user_C(model, C)
    h_expr = coriolis_vector(model)
    figures: dict = {}
    exact = prove_by_canonical_form(model, C_sym, h_expr)
    figures.update(exact.figures)
    if exact.proof is None and C is None and model.kind == "derived":
        exact = prove_by_structure(model, seed)
        figures.update(exact.figures)
    figures["proof"] = exact.proof
    skew_ok, cor_ok = exact.skew, exact.coriolis
    cex = n_samples = None
    if exact.proof is None or not (skew_ok and cor_ok):
        sampled = sample_skew(model, C_fun, h_expr, samples, seed)
        figures.update(sampled.figures)
        if exact.proof is None:
            skew_ok, cor_ok = sampled.skew, sampled.coriolis
        cex = sampled.skew_cex if not skew_ok else sampled.coriolis_cex if not cor_ok else None
        n_samples = samples
    is_exact = exact.proof is not None
    figures.update(skew_symmetric=skew_ok, coriolis_vector_matches=cor_ok,
                   skew_method="exact" if is_exact else "sampled",
                   coriolis_method="exact" if is_exact else "sampled")
    method = "exact" if is_exact else "sampled"
    detail = _skew_detail(label, figures, skew_ok, cor_ok, exact, samples)
    return CheckResult("P2_skew_symmetry", bool(skew_ok and cor_ok), method, n_samples, jsonable(figures), cex,
                       detail)


def _skew_detail(label: str, figures: dict, skew_ok: bool, cor_ok: bool, exact: SkewProof, samples: int) -> str:
    """The one-sentence detail of :func:`check_skew_symmetry`."""
    def say(ok, what):
        if exact.proof == "structural":
            how = "exactly"
        elif exact.proof is not None:
            rounded = not figures.get(f"{what}_exactly_zero", True)
            how = "exactly (trig canonical form" + (", up to float rounding of the constants)" if rounded and ok
                                                    else ")")
        else:
            r = figures["max_abs_N_plus_NT" if what == "skew" else "max_coriolis_residual"]
            how = (f"uncertified sampled check: {samples} points, max residual {r:.3g}; a violation confined "
                   f"between samples can be missed")
        if what == "skew":
            return f"Mdot - 2C {'is' if ok else 'is NOT'} skew-symmetric, {how}"
        return f"C qdot {'equals' if ok else 'differs from'} the Coriolis vector derived from M, {how}"

    detail = f"For {label}: {say(skew_ok, 'skew')}; {say(cor_ok, 'coriolis')}"
    if exact.text:
        detail += f" ({exact.text})"
    elif "canonical_failed" in figures and exact.proof is None:
        detail += f" (no exact proof: {figures['canonical_failed']}" + (
            f"; structural proof not available: {figures['structural_failed']})" if "structural_failed" in figures
            else ")")
    return detail + "."
