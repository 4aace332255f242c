"""Machine checks of the model properties of Section II (eqs. 2-5) and of the printed model.

* :func:`check_inertia` - Property 1, eq. (2): ``M`` symmetric and ``m1 ||x||^2 <= x^T M x <= m2 ||x||^2``.
* :func:`check_skew_symmetry` - Property 2, eq. (3): ``x^T (Mdot - 2C) x = 0``, and ``C qdot`` equal
  to the Coriolis/centripetal vector derived from ``M`` alone (defined in :mod:`symbolic.verify.skew`).
* :func:`check_bounds` - Property 3, eq. (4): the constants ``C_k``, ``G_k``, ``F_k``, ``F_0``.
* :func:`check_disturbance` - Property 4, eq. (5): ``d_e = sup ||De(t)||``.
* :func:`compare_printed` - the matrices printed in Section IV.A against a derivation (defined in
  :mod:`symbolic.verify.printed`).
* :func:`check_model` - P1-P3 (and the printed comparison for a printed model).

Exact checks use the canonical trigonometric-polynomial form of :mod:`symbolic.verify.canonical`.  A
canonical difference whose coefficients are all below ``COEFF_RTOL`` times the coefficients of
the compared expressions is reported as holding "up to float rounding of the constants" (a
model typed in with float constants, e.g. ``(m1 + m2) * l1**2``, differs from a derivation in
the last bit of a coefficient); the figures then carry the largest coefficient difference.
The canonical form has a work budget (:data:`symbolic.verify.canonical.DEFAULT_MAX_TERMS`); beyond it
Property 2 of a derived model is proven structurally (:func:`christoffel_lemma` exactly over
free symbols, plus ``C = Christoffel(M)`` at random points) and M's symmetry from identical SX
nodes.  Sampled checks (:mod:`symbolic.verify.sampling`) draw reproducible points (``seed``), refine the
worst ones with a local maximisation (CasADi's Ipopt), and say in ``detail`` whether a Lipschitz
certificate backs the bound or the result is uncertified.
"""
from __future__ import annotations

import math
from typing import Sequence

import casadi as ca
import numpy as np

from symbolic import errors
from symbolic.verify.canonical import COEFF_RTOL, NotPolynomial, flatten, to_polys
from symbolic.verify.checkresult import CheckResult
from symbolic.errors import ConfigError, check_finite
from symbolic.jsonable import jsonable
from symbolic.verify.printed import compare_printed
from symbolic.model.robot import RobotModel, paper_arm
from symbolic.verify.sampling import (SAMPLE_RTOL, Objective, angles_and_unit, batch, certificate_delta, eval_matrices,
                                      grid, periodic_dependence, point, refine, sample_count, torus, unit, wrap)
from symbolic.verify.skew import LINK_POINTS, LINK_RTOL, check_skew_symmetry, christoffel_lemma, structurally_symmetric

__all__ = [
    "check_inertia",
    "check_bounds",
    "check_disturbance",
    "check_model",
    # defined in symbolic.verify.canonical, symbolic.verify.sampling, symbolic.verify.skew and symbolic.verify.printed; importable
    # from here as before
    "COEFF_RTOL",
    "SAMPLE_RTOL",
    "check_skew_symmetry",
    "christoffel_lemma",
    "LINK_POINTS",
    "LINK_RTOL",
    "compare_printed",
]


# ---------------------------------------------------------------------------------------------
# Property 1

def check_inertia(model: RobotModel, samples: int | None = None, *, seed: int = 0) -> CheckResult:
    """Property 1, eq. (2): M symmetric positive definite with bounds ``m1 <= eig(M(q)) <= m2``.

    Symmetry is exact when ``M`` is a trig polynomial within the canonical budget (canonical
    forms of ``M[i, j]`` and ``M[j, i]`` equal) or when every ``M[j, i]`` is the same SX node as
    ``M[i, j]`` (as :mod:`symbolic.model.robot` builds derived models), else sampled.  ``m1 = min_q lambda_min(M(q))``, ``m2 = max_q lambda_max(M(q))``:

    * when ``M`` depends on at most 3 angles only through cos/sin, a regular grid over those
      angles (about ``samples`` points) with a Lipschitz certificate: by Weyl's inequality the
      eigenvalues move by at most ``delta = ||M(q) - M(q_grid)||_F <= sqrt(sum_ij (sum_k L_ijk h/2)^2)``
      with ``L_ijk`` a bound of ``|dM_ij/dq_k|`` read off the canonical form, so
      ``m1 >= m1_lower = grid min - delta`` and ``m2 <= m2_upper = grid max + delta`` rigorously
      (up to the eigen-solver's rounding, ~1e-15 relative); positive definiteness is certified
      when ``m1_lower > 0`` (figure ``positive_definite_certified``);
    * otherwise ``samples`` uniform random points on the torus plus local refinement of the
      extreme ones (no certificate).

    Parameters
    ----------
    model : RobotModel
        The arm whose inertia matrix is checked.
    samples : int, optional
        Number of grid / random points (default 4096).
    seed : int
        Seed of the random points.

    Returns
    -------
    CheckResult
        ``"P1_inertia"``; ``holds`` when M is symmetric and positive definite at every point
        evaluated (a sampled check); the detail says whether positive definiteness is certified
        by the Lipschitz bound (figure ``positive_definite_certified``) or only sampled.  Figures ``m1``, ``m2`` (extreme eigenvalues found), ``m1_lower`` and
        ``m2_upper`` (certified, when a certificate exists), ``symmetric``, ``condition``.

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel.
    ConfigError
        ``samples`` is not an integer >= 1.
    """
    model = errors.check_model("model", model)
    samples = sample_count(samples)
    n = model.n
    rng = np.random.default_rng(seed)
    Mf = model.M
    try:
        MP = to_polys(model.M_expr, model.q)
        sym_exact = True
        sym_ok = all(MP[i][j] == MP[j][i] for i in range(n) for j in range(i + 1, n))
        dep = periodic_dependence(flatten(MP), model)
    except NotPolynomial:
        MP, sym_exact, sym_ok, dep = None, False, None, None
        if structurally_symmetric(model.M_expr):   # M[j, i] the same SX node as M[i, j]
            sym_exact, sym_ok = True, True
    certified = dep is not None and len(dep) <= 3
    if certified:
        pts, h = grid(dep, n, samples)
        delta = certificate_delta(MP, model, dep, h)
        how = (f"grid of {pts.shape[1]} points over the torus of the angles M depends on "
               f"({', '.join(model.q[k].name() for k in dep) or 'none'}) with a Lipschitz certificate "
               f"(eigenvalues within delta = {delta:.3g} of the grid)")
    else:
        pts, delta = torus(rng, n, samples), None
        how = f"{samples} random points on the torus + local refinement (no Lipschitz certificate)"
    Ms = eval_matrices(Mf, [pts])
    if not sym_exact:
        asym = np.abs(Ms - Ms.transpose(0, 2, 1)).max()
        sym_ok = bool(asym <= SAMPLE_RTOL * max(1.0, np.abs(Ms).max()))
    eig, vec = np.linalg.eigh(0.5 * (Ms + Ms.transpose(0, 2, 1)))
    lmin, lmax = eig[:, 0], eig[:, -1]
    # refine the extremes of the Rayleigh quotient v^T M(q) v / v^T v over (q, v)
    v = ca.SX.sym("v", n)
    rq = ca.mtimes([v.T, model.M_expr, v]) / ca.sumsqr(v)
    xs = ca.vertcat(model.q, v)
    proj = angles_and_unit(n)
    v1, x1, e1, _ = refine(-lmin, np.vstack([pts, vec[:, :, 0].T]), Objective(-rq, xs), project=proj)
    v2, x2, e2, _ = refine(lmax, np.vstack([pts, vec[:, :, -1].T]), Objective(rq, xs), project=proj)
    x1, x2 = x1[:n], x2[:n]
    m1, m2 = -v1, v2
    figures = {"m1": m1, "m2": m2, "symmetric": sym_ok, "symmetry_method": "exact" if sym_exact else "sampled",
               "condition": m2 / m1 if m1 > 0 else math.inf, "q_at_m1": list(x1), "q_at_m2": list(x2),
               "refinement_iterations": e1 + e2}
    if certified:
        margin = 1e-12 * max(abs(m2), 1.0)
        figures.update(m1_lower=float(lmin.min()) - delta - margin, m2_upper=float(lmax.max()) + delta + margin,
                       lipschitz_delta=delta, grid_spacing=h, dependent_angles=[model.q[k].name() for k in dep])
        figures["positive_definite_certified"] = bool(figures["m1_lower"] > 0)
    else:
        figures["positive_definite_certified"] = False
    pd_ok = m1 > 0
    holds = bool(sym_ok and pd_ok)
    cex = None
    if not sym_ok:
        k = int(np.argmax(np.abs(Ms - Ms.transpose(0, 2, 1)).reshape(Ms.shape[0], -1).max(axis=1)))
        cex = point(q=pts[:, k], M=Ms[k])
    elif not pd_ok:
        cex = point(q=x1, min_eigenvalue=m1)
    detail = _inertia_detail(figures, how, sym_exact, sym_ok, MP is not None, certified, pd_ok)
    return CheckResult("P1_inertia", holds, "sampled", int(pts.shape[1]), jsonable(figures), cex, detail)


def _inertia_detail(f: dict, how: str, sym_exact: bool, sym_ok: bool, canonical: bool, certified: bool,
                    pd_ok: bool) -> str:
    """The one-sentence detail of :func:`check_inertia` from its figures ``f``."""
    if sym_exact:
        sym_text = ("exactly symmetric (" + ("trig canonical form" if canonical else
                                             "structurally identical entries") + ")") if sym_ok else \
            "NOT symmetric (exact: the canonical forms of M[i, j] and M[j, i] differ)"
    else:
        sym_text = ("symmetric at the samples (uncertified)" if sym_ok else
                    "NOT symmetric at a sample (M[i, j] != M[j, i], see the counterexample)")
    if certified:
        bound = f"m1 in [{f['m1_lower']:.6g}, {f['m1']:.6g}], m2 in [{f['m2']:.6g}, {f['m2_upper']:.6g}]"
    else:
        bound = (f"m1 = {f['m1']:.6g}, m2 = {f['m2']:.6g} (extremes found, uncertified: the true minimum can be "
                 f"below m1 and the true maximum above m2)")
    if not pd_ok:
        pd_text = "NOT positive definite"
    elif certified:
        pd_text = ("positive definiteness certified by the Lipschitz bound (m1_lower > 0)"
                   if f["positive_definite_certified"] else
                   "positive definite at the grid, NOT certified (m1_lower <= 0: grid too coarse for the Lipschitz "
                   "bound)")
    else:
        pd_text = "positive definiteness only sampled, not certified"
    return f"M {sym_text}; {bound}; {pd_text}; {how}."


# ---------------------------------------------------------------------------------------------
# Property 3

#: Work budget of the canonical forms P3 tries (the exact homogeneity of C qdot, the trig polynomial
#: of G for the Lipschitz certificate): both are optional refinements with a sampled fallback, so
#: the budget is a tenth of the canonical form's default.  Measured: the 7-joint Panda's C qdot
#: outgrows the full budget after 7.8 s and this one after 0.5 s; the UR5's fits in either (1-1.4 s).
BOUNDS_MAX_WORK = 200_000


def check_bounds(model: RobotModel, samples: int | None = None, *, seed: int = 0) -> CheckResult:
    """Property 3, eq. (4): ``||C qdot|| <= C_k ||qdot||^2``, ``||G|| <= G_k``, ``||F|| <= F_k ||qdot|| + F_0``.

    * ``C_k = sup ||C(q, u) u||`` over q on the torus and unit u: valid because ``C qdot`` is
      homogeneous of degree 2 in ``qdot`` (checked exactly in canonical form when possible, else
      at the samples); random points + local refinement: the figure is the largest value found,
      a lower estimate of the supremum (no certificate, figure ``C_k_certified`` False).
    * ``G_k = sup_q ||G(q)||``: the largest value found (a lower estimate); a grid + Lipschitz
      certificate gives the upper bound ``G_k_upper`` (``G_k_certified``) when G depends on at
      most 3 angles through cos/sin, else random + refinement only.
    * ``F_k = max viscous coefficient``, ``F_0 = ||Fc||`` for the sign/tanh friction models
      (``|sign|, |tanh| <= 1``; 0 for no friction), confirmed at the samples.

    Parameters
    ----------
    model : RobotModel
        The arm whose C, G and F are bounded.
    samples : int, optional
        Number of random / grid points (default 4096).
    seed : int
        Seed of the random points.

    Returns
    -------
    CheckResult
        ``"P3_bounds"``, figures ``C_k`` [kg m^2], ``G_k`` [N m], ``F_k`` [N m s/rad], ``F_0``
        [N m], ``C_k_certified``, ``G_k_certified`` (and ``G_k_upper`` [N m]).

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel.
    ConfigError
        ``samples`` is not an integer >= 1.
    """
    model = errors.check_model("model", model)
    samples = sample_count(samples)
    n = model.n
    rng = np.random.default_rng(seed)
    qd = model.qdot
    cq_expr = ca.mtimes(model.C_expr, qd)
    cq_f = ca.Function("Cqdot", [model.q, qd], [cq_expr])
    # homogeneity of C qdot in qdot
    try:
        CP = flatten(to_polys(cq_expr, model.q, max_work=BOUNDS_MAX_WORK))
        qd_idx = [CP[0].variables.index(qd[i].name()) for i in range(n) if qd[i].name() in CP[0].variables]
        homogeneous = all(sum(e[i] for i in qd_idx) == 2 for p in CP for e in p)
        hom_method = "exact"
    except NotPolynomial:
        Q, U = torus(rng, n, 64), unit(rng, n, 64)
        a = eval_matrices(cq_f, [Q, U])
        b = eval_matrices(cq_f, [Q, 2 * U])
        homogeneous = bool(np.abs(b - 4 * a).max() <= SAMPLE_RTOL * max(1.0, np.abs(b).max()))
        hom_method = "sampled"
    # C_k
    Q, U = torus(rng, n, samples), unit(rng, n, samples)
    cv = np.linalg.norm(eval_matrices(cq_f, [Q, U])[:, :, 0], axis=1)

    c_obj = ca.sumsqr(cq_expr) / ca.sumsqr(qd) ** 2   # scale-invariant in qdot
    C_k2, xc, ec, _ = refine(cv ** 2, np.vstack([Q, U]), Objective(c_obj, ca.vertcat(model.q, qd)),
                           project=angles_and_unit(n))
    C_k = math.sqrt(C_k2)
    # G_k
    try:
        GP = to_polys(model.G_expr, model.q, max_work=BOUNDS_MAX_WORK)
        dep = periodic_dependence(flatten(GP), model)
    except NotPolynomial:
        GP, dep = None, None
    certified = dep is not None and len(dep) <= 3
    if certified:
        pts, h = grid(dep, n, samples)
        delta = certificate_delta(GP, model, dep, h)
    else:
        pts, delta = torus(rng, n, samples), None
    gv = np.linalg.norm(eval_matrices(model.G, [pts])[:, :, 0], axis=1)
    G_k2, xg, eg, _ = refine(gv ** 2, pts, Objective(ca.sumsqr(model.G_expr), model.q), project=wrap)
    G_k = math.sqrt(G_k2)
    # friction
    fr = model.friction
    F_k = max(fr.viscous) if fr.viscous else 0.0
    F_0 = 0.0 if fr.model == "none" else float(np.linalg.norm(fr.coulomb))
    QD = rng.uniform(-3.0, 3.0, (n, samples))
    fv = np.linalg.norm(eval_matrices(model.F, [QD])[:, :, 0], axis=1)
    f_slack = float((fv - (F_k * np.linalg.norm(QD, axis=0) + F_0)).max())
    f_ok = f_slack <= 1e-12 * max(1.0, F_0)
    figures = {"C_k": C_k, "G_k": G_k, "F_k": F_k, "F_0": F_0, "C_qdot_homogeneous_degree2": homogeneous,
               "homogeneity_method": hom_method, "q_qdot_at_C_k": list(xc), "q_at_G_k": list(xg),
               "friction_model": fr.model, "friction_bound_max_slack": f_slack}
    if certified:
        figures.update(G_k_upper=float(gv.max()) + delta + 1e-12 * max(1.0, G_k), G_grid_points=int(pts.shape[1]),
                       G_lipschitz_delta=delta)
    finite = all(math.isfinite(v) for v in (C_k, G_k, F_k, F_0))
    holds = bool(finite and homogeneous and f_ok)
    cex = None
    if not homogeneous:
        cex = {"reason": "C qdot is not homogeneous of degree 2 in qdot: no C_k with ||C qdot|| <= C_k ||qdot||^2"}
    elif not f_ok:
        k = int(np.argmax(fv - (F_k * np.linalg.norm(QD, axis=0) + F_0)))
        cex = point(qdot=QD[:, k], F_norm=float(fv[k]))
    figures.update(C_k_certified=False, G_k_certified=bool(certified))
    g_how = (f"the largest value found on a {pts.shape[1]}-point grid + refinement, a lower estimate of "
             f"sup ||G||; certified upper bound G_k <= {figures['G_k_upper']:.6g} (Lipschitz)" if certified
             else f"the largest value found over {samples} random points + refinement: a lower estimate of "
                  f"sup ||G||, no certificate")
    detail = (f"C_k = {C_k:.6g} (the largest value found over {samples} random q and unit qdot + refinement: "
              f"a lower estimate of the supremum, no certificate; C qdot "
              f"{'is' if homogeneous else 'is NOT'} homogeneous of degree 2, {hom_method}), G_k = {G_k:.6g} "
              f"({g_how}), F_k = {F_k:.6g}, F_0 = {F_0:.6g} (from the {fr.model} friction model).")
    return CheckResult("P3_bounds", holds, "sampled", int(samples + pts.shape[1]), jsonable(figures), cex, detail)


# ---------------------------------------------------------------------------------------------
# Property 4

def check_disturbance(disturbance: ca.Function, t_range: Sequence[float] = (0.0, 2 * math.pi),
                      samples: int | None = None, *, name: str = "P4_disturbance_bound") -> CheckResult:
    """Property 4, eq. (5): ``d_e = sup_t ||De(t)||`` over ``t_range``, sampled.

    A uniform grid of ``samples`` times (endpoints included) and a local refinement of the
    largest values (restricted to the range).  For a disturbance periodic with a period dividing
    the range length the supremum over the range is the supremum over all t.

    Parameters
    ----------
    disturbance : casadi.Function
        ``t (1x1) -> De (n x 1)`` [N m].
    t_range : (float, float)
        ``t_min < t_max`` [s].
    samples : int, optional
        Grid size (default 20001).
    name : str
        Name of the result (e.g. ``"P4_disturbance_bound:experiment2"``).

    Returns
    -------
    CheckResult
        Named ``name``, method ``"sampled"``; ``holds`` when the supremum found is finite.
        Figures ``d_e`` (the largest ``||De(t)||`` found, a lower estimate of the supremum) [N m],
        ``t_at_max`` [s], ``t_range`` [s] and ``refinement_iterations``.

    Raises
    ------
    ConfigError
        ``disturbance`` is not a Function of one scalar input with a column output, ``t_range``
        is not a finite pair with ``t_min < t_max``, or ``samples`` is not an integer >= 1.
    """
    errors.check_instance("disturbance", disturbance, ca.Function, what="a casadi.Function t -> De")
    if disturbance.n_in() != 1 or disturbance.size_in(0) != (1, 1) or disturbance.n_out() < 1 \
            or disturbance.size_out(0)[1] != 1:
        raise ConfigError(f"disturbance: expected one scalar input t and a column output De, got inputs "
                          f"{[disturbance.size_in(i) for i in range(disturbance.n_in())]} and outputs "
                          f"{[disturbance.size_out(i) for i in range(disturbance.n_out())]}")
    tr = check_finite("t_range", t_range, ConfigError)
    if tr.shape != (2,) or not tr[0] < tr[1]:
        raise ConfigError(f"t_range: expected (t_min, t_max) with t_min < t_max, got {list(np.ravel(tr))}")
    samples = sample_count(samples, 20001)
    t = np.linspace(tr[0], tr[1], max(samples, 2))
    vals = np.linalg.norm(np.array(batch(disturbance, t.size)(t[None, :])), axis=0)

    try:
        ts = ca.SX.sym("t")
        de_sym = disturbance(ts)
    except (NotImplementedError, RuntimeError, TypeError):
        ts = ca.MX.sym("t")
        de_sym = disturbance(ts)
    d2, tb, evals, _ = refine(vals ** 2, t[None, :], Objective(ca.sumsqr(de_sym), ts, tr[0], tr[1]))
    d_e = math.sqrt(d2)
    holds = bool(math.isfinite(d_e))
    figures = {"d_e": d_e, "t_at_max": float(tb[0]), "t_range": [float(tr[0]), float(tr[1])],
               "refinement_iterations": evals}
    detail = (f"d_e = {d_e:.9g} = max ||De(t)|| over {t.size} grid times in [{tr[0]:.4g}, {tr[1]:.4g}] s "
              f"+ refinement (at t = {tb[0]:.6g} s).")
    return CheckResult(name, holds, "sampled", int(t.size), jsonable(figures), None, detail)


# ---------------------------------------------------------------------------------------------

def check_model(model: RobotModel, samples: int | None = None) -> list:
    """P1-P3 for ``model``; for a printed model also :func:`compare_printed` against
    :func:`symbolic.model.robot.paper_arm` with the same payload.

    Runs :func:`check_inertia` (eq. 2), :func:`check_skew_symmetry` (eq. 3) and
    :func:`check_bounds` (eq. 4) with their default seeds.

    Parameters
    ----------
    model : RobotModel
        The arm to check; ``kind == "printed"`` adds the printed-vs-derived comparison.
    samples : int, optional
        Sample count passed to every check (default: each check's own).

    Returns
    -------
    list of CheckResult
        ``P1_inertia``, ``P2_skew_symmetry``, ``P3_bounds``, then (printed model) the
        ``printed_vs_derived:*`` entries.

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel.
    ConfigError
        ``samples`` is not an integer >= 1.
    """
    model = errors.check_model("model", model)
    out = [check_inertia(model, samples), check_skew_symmetry(model, samples=samples), check_bounds(model, samples)]
    if model.kind == "printed":
        derived = paper_arm(payload=float(model.parameters.get("payload", 0.0)), friction=model.friction.model)
        out += compare_printed(model, derived, samples)
    return out
