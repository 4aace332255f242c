"""Machine checks of the model properties of Section II (eqs. 2-5) and of the printed model.

* :func:`check_inertia` - Property 1, eq. (2): ``M`` symmetric and ``m1 ||x||^2 <= x^T M x <= m2 ||x||^2``.
* :func:`check_skew_symmetry` - Property 2, eq. (3): ``x^T (Mdot - 2C) x = 0``, and ``C qdot`` equal
  to the Coriolis/centripetal vector derived from ``M`` alone.
* :func:`check_bounds` - Property 3, eq. (4): the constants ``C_k``, ``G_k``, ``F_k``, ``F_0``.
* :func:`check_disturbance` - Property 4, eq. (5): ``d_e = sup ||De(t)||``.
* :func:`compare_printed` - the matrices printed in Section IV.A against a derivation.
* :func:`check_model` - P1-P3 (and the printed comparison for a printed model).

Exact checks use the canonical trigonometric-polynomial form of :mod:`symbolic.canonical`.  A
canonical difference whose coefficients are all below ``COEFF_RTOL`` times the coefficients of
the compared expressions is reported as holding "up to float rounding of the constants" (a
model typed in with float constants, e.g. ``(m1 + m2) * l1**2``, differs from a derivation in
the last bit of a coefficient); the figures then carry the largest coefficient difference.
The canonical form has a work budget (:data:`symbolic.canonical.DEFAULT_MAX_TERMS`); beyond it
Property 2 of a derived model is proven structurally (:func:`christoffel_lemma` exactly over
free symbols, plus ``C = Christoffel(M)`` at random points) and M's symmetry from identical SX
nodes.  Sampled checks draw reproducible points (``seed``), refine the worst ones with a local
maximisation (CasADi's Ipopt), and say in ``detail`` whether a Lipschitz certificate backs the
bound or the result is uncertified.
"""
from __future__ import annotations

import math
from fractions import Fraction
from typing import Sequence

import casadi as ca
import numpy as np

from .canonical import NotPolynomial, Poly, to_polys
from .checkresult import CheckResult
from .errors import ConfigError, ModelError, check_finite, check_int
from .robot import RobotModel, paper_arm

__all__ = [
    "COEFF_RTOL",
    "check_inertia",
    "check_skew_symmetry",
    "christoffel_lemma",
    "LINK_POINTS",
    "LINK_RTOL",
    "check_bounds",
    "check_disturbance",
    "compare_printed",
    "check_model",
]

#: Relative size of a canonical coefficient difference still attributed to float rounding of the
#: model's constants (about 4500 ulps of the largest coefficient).
COEFF_RTOL = 1e-12
#: Relative tolerance of a sampled identity (residual / scale of the compared terms): the
#: numeric evaluation of a few thousand operations on O(1..100) numbers is accurate to ~1e-13.
SAMPLE_RTOL = 1e-9

_DEFAULT_SAMPLES = 4096
_REFINE_STARTS = 4


# ---------------------------------------------------------------------------------------------
# helpers

def _check_model(model) -> RobotModel:
    if not isinstance(model, RobotModel):
        raise ModelError(f"model: expected a symbolic.robot.RobotModel, got {type(model).__name__}")
    return model


def _samples(samples, default: int = _DEFAULT_SAMPLES) -> int:
    return default if samples is None else check_int("samples", samples, 1, ConfigError)


def _jsonable(x):
    """Plain Python (float/int/bool/list/dict/str) for JSON."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating, Fraction)):
        return float(x)
    return x


def _batch(f: ca.Function, n_points: int) -> ca.Function:
    return f.map(n_points) if n_points > 1 else f


def _eval_matrices(f: ca.Function, args: Sequence[np.ndarray]) -> np.ndarray:
    """Evaluate f (matrix output of shape (r, c)) at N points; args are (dim, N); returns (N, r, c)."""
    n_points = args[0].shape[1]
    r, c = f.size_out(0)
    out = np.array(_batch(f, n_points)(*args))
    return out.reshape(r, n_points, c).transpose(1, 0, 2)


class _Objective:
    """A smooth objective f(x) to maximise, with optional box bounds on x (for the refinement)."""

    def __init__(self, obj, x, lbx=None, ubx=None):
        self.obj, self.x = obj, x
        self.lbx = -np.inf if lbx is None else lbx
        self.ubx = np.inf if ubx is None else ubx


def _objective(obj, x, lbx=None, ubx=None) -> _Objective:
    return _Objective(obj, x, lbx, ubx)


_IPOPT_OPTS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
               "ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": 200, "ipopt.tol": 1e-12,
               "ipopt.acceptable_tol": 1e-10, "error_on_fail": False}


def _refine(values: np.ndarray, points: np.ndarray, objective: _Objective, project=None,
            starts: int = _REFINE_STARTS) -> tuple:
    """Refine the best ``starts`` sampled points by local maximisation; (best_value, best_point, evals).

    Each start runs CasADi's bundled Ipopt (limited-memory quasi-Newton, box bounds only) on
    ``-objective``; ``project`` then maps the optimum to an equivalent point (angles wrapped, a
    scale-invariant vector normalised).  The value returned is the objective re-evaluated at the
    returned point and never below the best sample, so it is always a value the function takes.
    """
    order = np.argsort(values)[::-1][:starts]
    best_v, best_x = float(values[order[0]]), points[:, order[0]].copy()
    x = objective.x
    solver = ca.nlpsol("refine", "ipopt", {"x": x, "f": -objective.obj}, _IPOPT_OPTS)
    fval = ca.Function("objective", [x], [objective.obj])
    iters = 0
    for idx in order:
        sol = solver(x0=points[:, idx], lbx=objective.lbx, ubx=objective.ubx)
        iters += int(solver.stats().get("iter_count", 0))
        xs = np.array(sol["x"]).ravel()
        if project is not None:
            xs = project(xs)
        v = float(fval(xs))
        if math.isfinite(v) and v > best_v:
            best_v, best_x = v, xs
    return best_v, best_x, iters


def _torus(rng, n: int, count: int) -> np.ndarray:
    return rng.uniform(-np.pi, np.pi, (n, count))


def _unit(rng, n: int, count: int) -> np.ndarray:
    x = rng.standard_normal((n, count))
    return x / np.linalg.norm(x, axis=0)


def _wrap(q: np.ndarray) -> np.ndarray:
    return (q + np.pi) % (2 * np.pi) - np.pi


def _angles_and_unit(n: int):
    """Projection for points (q, v): q wrapped to [-pi, pi), v normalised (objective scale-invariant in v)."""
    def proj(x):
        y = np.array(x, dtype=float)
        y[:n] = _wrap(y[:n])
        nu = np.linalg.norm(y[n:])
        y[n:] = y[n:] / nu if nu > 0 else 1.0 / math.sqrt(n)
        return y
    return proj


def _angle_names(model: RobotModel) -> list:
    return [model.q[i].name() for i in range(model.n)]


def _periodic_dependence(polys: Sequence[Poly], model: RobotModel):
    """Angles the trig polynomials depend on, or None if they are not periodic trig polys in q only."""
    names = _angle_names(model)
    used = set()
    for p in polys:
        used.update(p.used_variables())
    allowed = {f"{f}({a})" for a in names for f in ("cos", "sin")}
    if not used <= allowed:
        return None
    return [k for k, a in enumerate(names) if f"cos({a})" in used or f"sin({a})" in used]


def _lipschitz(p: Poly, model: RobotModel, k: int) -> float:
    """Upper bound of |dp/dq_k| for a trig polynomial in cos/sin only: sum |coef| (e_cos + e_sin).

    d/dq (c^a s^b) = -a c^(a-1) s^(b+1) + b c^(a+1) s^(b-1), each factor at most 1 in magnitude.
    """
    a = model.q[k].name()
    ic, is_ = p.variables.index(f"cos({a})"), p.variables.index(f"sin({a})")
    return float(sum(abs(c) * (e[ic] + e[is_]) for e, c in p.items()))


def _grid(dep: Sequence[int], n: int, samples: int) -> tuple:
    """Regular grid over the torus in the dependent angles (others 0): (points (n, N), spacing)."""
    d = len(dep)
    if d == 0:
        return np.zeros((n, 1)), 0.0
    per = max(2, int(round(samples ** (1.0 / d))))
    h = 2 * np.pi / per
    axes = [-np.pi + h * np.arange(per)] * d
    mesh = np.meshgrid(*axes, indexing="ij")
    pts = np.zeros((n, per ** d))
    for k, m in zip(dep, mesh):
        pts[k] = m.ravel()
    return pts, h


def _certificate_delta(polys_2d: Sequence[Sequence[Poly]], model, dep, h: float) -> float:
    """Frobenius bound of the change of a trig-polynomial matrix within h/2 of a grid point (each angle)."""
    tot = 0.0
    for row in polys_2d:
        for p in row:
            tot += (sum(_lipschitz(p, model, k) for k in dep) * h / 2) ** 2
    return math.sqrt(tot)


def _coeff_verdict(diff: Sequence[Poly], refs: Sequence[Poly]) -> tuple:
    """(exactly_zero, zero_up_to_rounding, max_coeff_diff, coeff_scale)."""
    max_diff = max((float(p.max_abs_coeff()) for p in diff), default=0.0)
    scale = max((float(p.max_abs_coeff()) for p in refs), default=0.0)
    exact = all(p.is_zero() for p in diff)
    return exact, exact or max_diff <= COEFF_RTOL * max(scale, 1e-300), max_diff, scale


def _flat(pp) -> list:
    return [p for row in pp for p in row]


def _point(model: RobotModel, q=None, qdot=None, **extra) -> dict:
    out = {}
    if q is not None:
        out["q"] = [float(v) for v in np.ravel(q)]
    if qdot is not None:
        out["qdot"] = [float(v) for v in np.ravel(qdot)]
    out.update(extra)
    return _jsonable(out)


# ---------------------------------------------------------------------------------------------
# Property 1

def check_inertia(model: RobotModel, samples: int | None = None, *, seed: int = 0) -> CheckResult:
    """Property 1, eq. (2): M symmetric positive definite with bounds ``m1 <= eig(M(q)) <= m2``.

    Symmetry is exact when ``M`` is a trig polynomial within the canonical budget (canonical
    forms of ``M[i, j]`` and ``M[j, i]`` equal) or when every ``M[j, i]`` is the same SX node as
    ``M[i, j]`` (as :mod:`symbolic.robot` builds derived models), else sampled.  ``m1 = min_q lambda_min(M(q))``, ``m2 = max_q lambda_max(M(q))``:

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
    model = _check_model(model)
    samples = _samples(samples)
    n = model.n
    rng = np.random.default_rng(seed)
    Mf = model.M
    try:
        MP = to_polys(model.M_expr, model.q)
        sym_exact = True
        sym_ok = all(MP[i][j] == MP[j][i] for i in range(n) for j in range(i + 1, n))
        dep = _periodic_dependence(_flat(MP), model)
    except NotPolynomial:
        MP, sym_exact, sym_ok, dep = None, False, None, None
        if _structurally_symmetric(model.M_expr):   # M[j, i] the same SX node as M[i, j]
            sym_exact, sym_ok = True, True
    certified = dep is not None and len(dep) <= 3
    if certified:
        pts, h = _grid(dep, n, samples)
        delta = _certificate_delta(MP, model, dep, h)
        how = (f"grid of {pts.shape[1]} points over the torus of the angles M depends on "
               f"({', '.join(model.q[k].name() for k in dep) or 'none'}) with a Lipschitz certificate "
               f"(eigenvalues within delta = {delta:.3g} of the grid)")
    else:
        pts, delta = _torus(rng, n, samples), None
        how = f"{samples} random points on the torus + local refinement (no Lipschitz certificate)"
    Ms = _eval_matrices(Mf, [pts])
    if not sym_exact:
        asym = np.abs(Ms - Ms.transpose(0, 2, 1)).max()
        sym_ok = bool(asym <= SAMPLE_RTOL * max(1.0, np.abs(Ms).max()))
    eig, vec = np.linalg.eigh(0.5 * (Ms + Ms.transpose(0, 2, 1)))
    lmin, lmax = eig[:, 0], eig[:, -1]
    # refine the extremes of the Rayleigh quotient v^T M(q) v / v^T v over (q, v)
    v = ca.SX.sym("v", n)
    rq = ca.mtimes([v.T, model.M_expr, v]) / ca.sumsqr(v)
    xs = ca.vertcat(model.q, v)
    proj = _angles_and_unit(n)
    v1, x1, e1 = _refine(-lmin, np.vstack([pts, vec[:, :, 0].T]), _objective(-rq, xs), project=proj)
    v2, x2, e2 = _refine(lmax, np.vstack([pts, vec[:, :, -1].T]), _objective(rq, xs), project=proj)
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
        cex = _point(model, q=pts[:, k], M=Ms[k])
    elif not pd_ok:
        cex = _point(model, q=x1, min_eigenvalue=m1)
    if sym_exact:
        sym_text = ("exactly symmetric (" + ("trig canonical form" if MP is not None else
                                             "structurally identical entries") + ")") if sym_ok else \
            "NOT symmetric (exact: the canonical forms of M[i, j] and M[j, i] differ)"
    else:
        sym_text = ("symmetric at the samples (uncertified)" if sym_ok else
                    "NOT symmetric at a sample (M[i, j] != M[j, i], see the counterexample)")
    if certified:
        bound = f"m1 in [{figures['m1_lower']:.6g}, {m1:.6g}], m2 in [{m2:.6g}, {figures['m2_upper']:.6g}]"
    else:
        bound = (f"m1 = {m1:.6g}, m2 = {m2:.6g} (extremes found, uncertified: the true minimum can be below m1 "
                 f"and the true maximum above m2)")
    if not pd_ok:
        pd_text = "NOT positive definite"
    elif certified:
        pd_text = ("positive definiteness certified by the Lipschitz bound (m1_lower > 0)"
                   if figures["positive_definite_certified"] else
                   "positive definite at the grid, NOT certified (m1_lower <= 0: grid too coarse for the Lipschitz "
                   "bound)")
    else:
        pd_text = "positive definiteness only sampled, not certified"
    detail = f"M {sym_text}; {bound}; {pd_text}; {how}."
    return CheckResult("P1_inertia", holds, "sampled", int(pts.shape[1]), _jsonable(figures), cex, detail)


# ---------------------------------------------------------------------------------------------
# Property 2

def _coriolis_vector(model: RobotModel) -> ca.SX:
    """h(q, qdot) = Mdot qdot - 1/2 d(qdot^T M qdot)/dq: the Coriolis/centripetal vector from M alone."""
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


def _structurally_symmetric(M: ca.SX) -> bool:
    """True when every ``M[j, i]`` is the very same SX node as ``M[i, j]`` (or both are zero)."""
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
    if _structurally_symmetric(M):
        return "structurally identical entries"
    try:
        zero = all(p.is_zero() for p in _flat(to_polys(ca.vec(M - M.T), q)))
    except NotPolynomial:
        return None
    return "trig canonical form" if zero else False


def _christoffel_symbol(d, i: int, j: int, k: int):
    """c_ijk = 1/2 (d_ijk + d_ikj - d_jki), the formula of :func:`symbolic.robot.christoffel_C`."""
    return 0.5 * (d[(i, j, k)] + d[(i, k, j)] - d[(j, k, i)])


def christoffel_lemma(n: int) -> dict:
    """Prove exactly, for any ``n``, the algebra behind Property 2 for a Christoffel C.

    Over free symbols ``d_ijk = d_jik`` (standing for ``dM_ij/dq_k`` of a symmetric M) and
    ``u`` (standing for ``qdot``), with ``Mdot_ij = sum_k d_ijk u_k`` and
    ``C_ij = sum_k 1/2 (d_ijk + d_ikj - d_jki) u_k`` (the formula of
    :func:`symbolic.robot.christoffel_C`):

    * ``(Mdot - 2C) + (Mdot - 2C)^T == 0`` identically (eq. 3), and
    * ``C u == Mdot u - 1/2 d(u^T M u)/dq`` with ``d(u^T M u)/dq_i = sum_jk d_jki u_j u_k``.

    Both are reduced to canonical polynomial form (:mod:`symbolic.canonical`, no angles: the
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
    skew = _flat(to_polys(ca.vec(N + N.T), None))
    cor = _flat(to_polys(ca.mtimes(C, u) - h, None))
    return {"skew": all(p.is_zero() for p in skew), "coriolis": all(p.is_zero() for p in cor),
            "symbols": len(syms) + n}


def _christoffel_link(model: RobotModel, rng, points: int = LINK_POINTS) -> tuple:
    """(max relative deviation, points): the model's C against the Christoffel symbols of its M.

    Independent of :func:`symbolic.robot.christoffel_C`: a fresh ``casadi.jacobian`` of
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


def check_skew_symmetry(model: RobotModel, C=None, samples: int | None = None, *, seed: int = 0) -> CheckResult:
    """Property 2, eq. (3): ``x^T (Mdot - 2C) x = 0`` for all x, i.e. ``N + N^T = 0`` with ``N = Mdot - 2C``.

    Besides skew-symmetry, ``C qdot`` is compared with the Coriolis/centripetal vector derived from
    ``M`` alone, ``h = Mdot qdot - 1/2 d(qdot^T M qdot)/dq``, so a ``C`` that gives the right
    ``C qdot`` but breaks eq. (3) is told apart from a wrong ``C qdot``.  The check holds when
    both do.  Proofs, in order:

    1. the trig canonical form of ``N + N^T`` and ``C qdot - h`` (:mod:`symbolic.canonical`),
       within its work budget (enough for the paper arm, planar 3-link arms, the Puma 560);
    2. for the model's own C of a ``kind == "derived"`` model whose canonical form exceeds the
       budget (e.g. a general 6-joint DH arm): structural, for any n - :func:`christoffel_lemma`
       proves exactly that a Christoffel C of a symmetric M satisfies both identities, M is
       proven symmetric (identical SX nodes, or canonical form), and the model's C is checked to
       equal the Christoffel symbols of its M (independent Jacobian) at ``LINK_POINTS`` random
       points to ``LINK_RTOL`` relative;
    3. otherwise sampled: ``samples`` random points, uncertified (a violation confined between
       the samples can be missed).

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
    model = _check_model(model)
    samples = _samples(samples)
    n = model.n
    C_sym, C_fun, label = _user_C(model, C)
    figures: dict = {}
    skew_exact = cor_exact = False
    skew_ok = cor_ok = None
    proof = None
    structural_text = None
    h_expr = _coriolis_vector(model)
    if C_sym is not None:
        N = model.Mdot_expr - 2 * C_sym
        parts = [ca.vec(N + N.T), ca.vec(N), ca.mtimes(C_sym, model.qdot) - h_expr, h_expr]
        sizes = [p.numel() for p in parts]
        try:
            # one interpretation for all four: the shared sub-expressions are expanded once
            flat = _flat(to_polys(ca.vertcat(*parts), model.q))
            SP, NP_, DP, HP = (flat[a:a + k] for a, k in zip(np.cumsum([0] + sizes[:-1]), sizes))
            ex, ok, md, sc = _coeff_verdict(SP, NP_)
            skew_exact, skew_ok = True, ok
            figures.update(skew_max_coeff=md, skew_exactly_zero=ex)
            ex, ok, md, sc = _coeff_verdict(DP, HP)
            cor_exact, cor_ok = True, ok
            figures.update(coriolis_max_coeff=md, coriolis_exactly_zero=ex)
            proof = "trig canonical form"
        except NotPolynomial as err:
            figures["canonical_failed"] = str(err)
    if proof is None and C is None and model.kind == "derived":
        ok, sf, text = _structural_proof(model, seed)
        figures.update(sf)
        if ok:
            skew_exact = cor_exact = skew_ok = cor_ok = True
            proof, structural_text = "structural", text
        else:
            figures["structural_failed"] = text
    figures["proof"] = proof
    need_samples = not (skew_exact and cor_exact) or not skew_ok or not cor_ok
    cex = None
    n_samples = None
    if need_samples:
        Mdot_f = ca.Function("Mdot", [model.q, model.qdot], [model.Mdot_expr])
        h_f = ca.Function("h", [model.q, model.qdot], [h_expr])
        rng = np.random.default_rng(seed)
        Q, QD = _torus(rng, n, samples), rng.uniform(-2.0, 2.0, (n, samples))
        Md = _eval_matrices(Mdot_f, [Q, QD])
        Cs = _eval_matrices(C_fun, [Q, QD])
        Nn = Md - 2 * Cs
        S = Nn + Nn.transpose(0, 2, 1)
        res = np.abs(S).reshape(samples, -1).max(axis=1)
        scale_n = max(1.0, float(np.abs(Nn).max()))
        hv = _eval_matrices(h_f, [Q, QD])[:, :, 0]
        cq = np.einsum("kij,jk->ki", Cs, QD)
        cres = np.linalg.norm(cq - hv, axis=1)
        scale_h = max(1.0, float(np.abs(hv).max()))
        figures.update(max_abs_N_plus_NT=float(res.max()), max_coriolis_residual=float(cres.max()))
        if not skew_exact:
            skew_ok = bool(res.max() <= SAMPLE_RTOL * scale_n)
        if not cor_exact:
            cor_ok = bool(cres.max() <= SAMPLE_RTOL * scale_h)
        n_samples = samples
        if not skew_ok:
            k = int(np.argmax(res))
            w, V = np.linalg.eigh(0.5 * S[k])
            j = int(np.argmax(np.abs(w)))
            x = V[:, j]
            cex = _point(model, q=Q[:, k], qdot=QD[:, k], x=list(x), xT_N_x=float(x @ Nn[k] @ x),
                         N_plus_NT=S[k])
        elif not cor_ok:
            k = int(np.argmax(cres))
            cex = _point(model, q=Q[:, k], qdot=QD[:, k], C_qdot=cq[k], derived_coriolis_vector=hv[k])
    figures.update(skew_symmetric=skew_ok, coriolis_vector_matches=cor_ok,
                   skew_method="exact" if skew_exact else "sampled",
                   coriolis_method="exact" if cor_exact else "sampled")
    method = "exact" if (skew_exact and cor_exact) else "sampled"
    holds = bool(skew_ok and cor_ok)

    def say(ok, exact, what):
        if exact and proof == "structural":
            how = "exactly"
        elif exact:
            rounded = not figures.get(f"{what}_exactly_zero", True)
            how = "exactly (trig canonical form" + (", up to float rounding of the constants)" if rounded and ok else ")")
        else:
            r = figures["max_abs_N_plus_NT" if what == "skew" else "max_coriolis_residual"]
            how = (f"uncertified sampled check: {samples} points, max residual {r:.3g}; a violation confined "
                   f"between samples can be missed")
        if what == "skew":
            return f"Mdot - 2C {'is' if ok else 'is NOT'} skew-symmetric, {how}"
        return f"C qdot {'equals' if ok else 'differs from'} the Coriolis vector derived from M, {how}"

    detail = f"For {label}: {say(skew_ok, skew_exact, 'skew')}; {say(cor_ok, cor_exact, 'coriolis')}"
    if structural_text:
        detail += f" ({structural_text})"
    elif "canonical_failed" in figures and method == "sampled":
        detail += f" (no exact proof: {figures['canonical_failed']}" + (
            f"; structural proof not available: {figures['structural_failed']})" if "structural_failed" in figures
            else ")")
    return CheckResult("P2_skew_symmetry", holds, method, n_samples, _jsonable(figures), cex, detail + ".")


# ---------------------------------------------------------------------------------------------
# Property 3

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
    model = _check_model(model)
    samples = _samples(samples)
    n = model.n
    rng = np.random.default_rng(seed)
    qd = model.qdot
    cq_expr = ca.mtimes(model.C_expr, qd)
    cq_f = ca.Function("Cqdot", [model.q, qd], [cq_expr])
    # homogeneity of C qdot in qdot
    try:
        CP = _flat(to_polys(cq_expr, model.q))
        qd_idx = [CP[0].variables.index(qd[i].name()) for i in range(n) if qd[i].name() in CP[0].variables]
        homogeneous = all(sum(e[i] for i in qd_idx) == 2 for p in CP for e in p)
        hom_method = "exact"
    except NotPolynomial:
        Q, U = _torus(rng, n, 64), _unit(rng, n, 64)
        a = _eval_matrices(cq_f, [Q, U])
        b = _eval_matrices(cq_f, [Q, 2 * U])
        homogeneous = bool(np.abs(b - 4 * a).max() <= SAMPLE_RTOL * max(1.0, np.abs(b).max()))
        hom_method = "sampled"
    # C_k
    Q, U = _torus(rng, n, samples), _unit(rng, n, samples)
    cv = np.linalg.norm(_eval_matrices(cq_f, [Q, U])[:, :, 0], axis=1)

    c_obj = ca.sumsqr(cq_expr) / ca.sumsqr(qd) ** 2   # scale-invariant in qdot
    C_k2, xc, ec = _refine(cv ** 2, np.vstack([Q, U]), _objective(c_obj, ca.vertcat(model.q, qd)),
                           project=_angles_and_unit(n))
    C_k = math.sqrt(C_k2)
    # G_k
    try:
        GP = to_polys(model.G_expr, model.q)
        dep = _periodic_dependence(_flat(GP), model)
    except NotPolynomial:
        GP, dep = None, None
    certified = dep is not None and len(dep) <= 3
    if certified:
        pts, h = _grid(dep, n, samples)
        delta = _certificate_delta(GP, model, dep, h)
    else:
        pts, delta = _torus(rng, n, samples), None
    gv = np.linalg.norm(_eval_matrices(model.G, [pts])[:, :, 0], axis=1)
    G_k2, xg, eg = _refine(gv ** 2, pts, _objective(ca.sumsqr(model.G_expr), model.q), project=_wrap)
    G_k = math.sqrt(G_k2)
    # friction
    fr = model.friction
    F_k = max(fr.viscous) if fr.viscous else 0.0
    F_0 = 0.0 if fr.model == "none" else float(np.linalg.norm(fr.coulomb))
    QD = rng.uniform(-3.0, 3.0, (n, samples))
    fv = np.linalg.norm(_eval_matrices(model.F, [QD])[:, :, 0], axis=1)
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
        cex = _point(model, qdot=QD[:, k], F_norm=float(fv[k]))
    figures.update(C_k_certified=False, G_k_certified=bool(certified))
    g_how = (f"the largest value found on a {pts.shape[1]}-point grid + refinement, a lower estimate of "
             f"sup ||G||; certified upper bound G_k <= {figures['G_k_upper']:.6g} (Lipschitz)" if certified
             else f"the largest value found over {samples} random points + refinement: a lower estimate of "
                  f"sup ||G||, no certificate")
    detail = (f"C_k = {C_k:.6g} (the largest value found over {samples} random q and unit qdot + refinement: "
              f"a lower estimate of the supremum, no certificate; C qdot "
              f"{'is' if homogeneous else 'is NOT'} homogeneous of degree 2, {hom_method}), G_k = {G_k:.6g} "
              f"({g_how}), F_k = {F_k:.6g}, F_0 = {F_0:.6g} (from the {fr.model} friction model).")
    return CheckResult("P3_bounds", holds, "sampled", int(samples + pts.shape[1]), _jsonable(figures), cex, detail)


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
    if not isinstance(disturbance, ca.Function):
        raise ConfigError(f"disturbance: expected a casadi.Function t -> De, got {type(disturbance).__name__}")
    if disturbance.n_in() != 1 or disturbance.size_in(0) != (1, 1) or disturbance.n_out() < 1 \
            or disturbance.size_out(0)[1] != 1:
        raise ConfigError(f"disturbance: expected one scalar input t and a column output De, got inputs "
                          f"{[disturbance.size_in(i) for i in range(disturbance.n_in())]} and outputs "
                          f"{[disturbance.size_out(i) for i in range(disturbance.n_out())]}")
    tr = check_finite("t_range", t_range, ConfigError)
    if tr.shape != (2,) or not tr[0] < tr[1]:
        raise ConfigError(f"t_range: expected (t_min, t_max) with t_min < t_max, got {list(np.ravel(tr))}")
    samples = _samples(samples, 20001)
    t = np.linspace(tr[0], tr[1], max(samples, 2))
    vals = np.linalg.norm(np.array(_batch(disturbance, t.size)(t[None, :])), axis=0)

    try:
        ts = ca.SX.sym("t")
        de_sym = disturbance(ts)
    except (NotImplementedError, RuntimeError, TypeError):
        ts = ca.MX.sym("t")
        de_sym = disturbance(ts)
    d2, tb, evals = _refine(vals ** 2, t[None, :], _objective(ca.sumsqr(de_sym), ts, tr[0], tr[1]))
    d_e = math.sqrt(d2)
    holds = bool(math.isfinite(d_e))
    figures = {"d_e": d_e, "t_at_max": float(tb[0]), "t_range": [float(tr[0]), float(tr[1])],
               "refinement_iterations": evals}
    detail = (f"d_e = {d_e:.9g} = max ||De(t)|| over {t.size} grid times in [{tr[0]:.4g}, {tr[1]:.4g}] s "
              f"+ refinement (at t = {tb[0]:.6g} s).")
    return CheckResult(name, holds, "sampled", int(t.size), _jsonable(figures), None, detail)


# ---------------------------------------------------------------------------------------------
# printed vs derived

def compare_printed(printed: RobotModel, derived: RobotModel, samples: int | None = None, *,
                    seed: int = 0) -> list:
    """Compare every entry of a printed model's M, C, G with a derived model.

    Each entry's difference ``printed - derived`` (the printed symbols substituted by the derived
    ones) is reduced to canonical form: empty -> the entry is right (exact); coefficients all
    below ``COEFF_RTOL`` of the entries' coefficients -> right up to float rounding of the
    constants; otherwise a mismatch, reported with the canonical difference, the largest
    ``|difference|`` over ``samples`` random points (refined) and the point where it occurs.
    An entry that is not a trig polynomial is compared at the samples only.

    Parameters
    ----------
    printed : RobotModel
        The model typed in from the publication (e.g. :func:`symbolic.robot.paper_arm_printed`,
        the matrices of Section IV.A).
    derived : RobotModel
        The reference derivation with the same number of joints (e.g.
        :func:`symbolic.robot.paper_arm`).
    samples : int, optional
        Random points ``q`` on the torus, ``qdot`` in ``[-2, 2]`` rad/s (default 2048).
    seed : int
        Seed of the random points.

    Returns
    -------
    list of CheckResult
        Named ``printed_vs_derived:M[i,j]``, ``printed_vs_derived:C[i,j]``,
        ``printed_vs_derived:G[i]`` with 0-based indices (the paper's ``G1`` is ``G[0]``).

    Raises
    ------
    ModelError
        ``printed`` or ``derived`` is not a RobotModel, or their numbers of joints differ.
    ConfigError
        ``samples`` is not an integer >= 1.
    """
    printed, derived = _check_model(printed), _check_model(derived)
    if printed.n != derived.n:
        raise ModelError(f"derived: expected a model with {printed.n} joints like printed, got {derived.n}")
    samples = _samples(samples, 2048)
    n = derived.n
    q, qd = derived.q, derived.qdot
    sub_from = ca.vertcat(printed.q, printed.qdot)
    sub_to = ca.vertcat(q, qd)
    rng = np.random.default_rng(seed)
    Q, QD = _torus(rng, n, samples), rng.uniform(-2.0, 2.0, (n, samples))
    results = []
    for label, pe, de in (("M", printed.M_expr, derived.M_expr), ("C", printed.C_expr, derived.C_expr),
                          ("G", printed.G_expr, derived.G_expr)):
        pe = ca.substitute(pe, sub_from, sub_to)
        diff = pe - de
        try:
            DP, PP, RP = to_polys(diff, q), to_polys(pe, q), to_polys(de, q)
        except NotPolynomial:
            DP = PP = RP = None
        fd = ca.Function(f"diff_{label}", [q, qd], [diff, pe, de])
        Dv, Pv, Rv = (np.array(v).reshape(diff.shape[0], samples, diff.shape[1]).transpose(1, 0, 2)
                      for v in _batch(fd, samples)(Q, QD))
        for i in range(diff.shape[0]):
            for j in range(diff.shape[1]):
                entry = f"{label}[{i},{j}]" if label != "G" else f"{label}[{i}]"
                name = f"printed_vs_derived:{entry}"
                figures: dict = {}
                if DP is not None:
                    exact, ok, md, sc = _coeff_verdict([DP[i][j]], [PP[i][j], RP[i][j]])
                    figures.update(max_coeff_difference=md, difference=str(DP[i][j]), derived=str(RP[i][j]),
                                   printed=str(PP[i][j]))
                    method = "exact"
                else:
                    vals = np.abs(Dv[:, i, j])
                    ok = bool(vals.max() <= SAMPLE_RTOL * max(1.0, np.abs(Rv[:, i, j]).max()))
                    exact = False
                    method = "sampled"
                if ok:
                    how = ("identical in canonical form" if exact else
                           "identical up to float rounding of the constants (max coefficient difference "
                           f"{figures['max_coeff_difference']:.3g})" if method == "exact" else
                           f"equal at {samples} samples")
                    results.append(CheckResult(name, True, method, None if method == "exact" else samples,
                                               _jsonable(figures), None, f"Printed {entry} is right: {how}."))
                    continue
                vals = np.abs(Dv[:, i, j])
                pts = np.vstack([Q, QD])
                box = np.r_[np.full(n, np.inf), np.full(n, 2.0)]
                best2, xb, _ = _refine(vals ** 2, pts, _objective(diff[i, j] ** 2, ca.vertcat(q, qd), -box, box),
                                       project=lambda x: np.concatenate([_wrap(x[:n]), x[n:]]))
                best = math.sqrt(best2)
                dv, pv, rv = (float(v[i, j]) for v in fd(xb[:n], xb[n:]))
                uses_qdot = label == "C"
                cex = _point(derived, q=xb[:n], qdot=xb[n:] if uses_qdot else None, printed=pv, derived=rv,
                             difference=dv)
                figures.update(max_abs_difference=best)
                diff_text = f" (printed - derived = {figures['difference']})" if "difference" in figures else ""
                results.append(CheckResult(
                    name, False, method, samples, _jsonable(figures), cex,
                    f"Printed {entry} differs from the derivation{diff_text}; the largest |difference| found is "
                    f"{best:.6g} over {samples} samples + refinement (indices and symbols 0-based: G[0] is the "
                    f"paper's G1, q_0 its q1)."))
    return results


# ---------------------------------------------------------------------------------------------

def check_model(model: RobotModel, samples: int | None = None) -> list:
    """P1-P3 for ``model``; for a printed model also :func:`compare_printed` against
    :func:`symbolic.robot.paper_arm` with the same payload.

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
    model = _check_model(model)
    out = [check_inertia(model, samples), check_skew_symmetry(model, samples=samples), check_bounds(model, samples)]
    if model.kind == "printed":
        derived = paper_arm(payload=float(model.parameters.get("payload", 0.0)), friction=model.friction.model)
        out += compare_printed(model, derived, samples)
    return out
