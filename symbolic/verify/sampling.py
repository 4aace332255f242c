"""Sampling, local refinement and Lipschitz certificates shared by the sampled machine checks.

The sampled checks (Properties 1, 3, 4 of :mod:`symbolic.verify.properties`, the printed-vs-derived
comparison of :mod:`symbolic.verify.printed`, the counterexample search of :mod:`symbolic.verify.counterexample`)
all follow one recipe:

1. evaluate the quantity at reproducible points: a regular :func:`grid` over the torus of the
   angles it depends on, or random points (:func:`torus`, :func:`unit`, :func:`ball`);
2. refine the best ones by a local maximisation (:func:`refine_starts`): :func:`refine` with
   CasADi's bundled Ipopt (limited-memory quasi-Newton, box bounds) for smooth objectives, the
   optimum mapped to an equivalent point (``project``) and re-evaluated there;
   :func:`projected_ascent` (block-coordinate gradient steps, each kept only if it raises the
   objective, every point projected into the set) for objectives with kinks such as ``sign(s)``
   in the Lyapunov margin;
3. when the quantity is a trigonometric polynomial in at most a few angles, bound its change
   between grid points by a Lipschitz constant read off the canonical form
   (:func:`lipschitz`, :func:`certificate_delta`): the grid extreme plus that bound is then a
   certified bound of the supremum.
"""
from __future__ import annotations

import math
from typing import Mapping, NamedTuple, Sequence

import casadi as ca
import numpy as np

from symbolic.verify.canonical import Poly
from symbolic.errors import ConfigError, check_int
from symbolic.jsonable import jsonable

__all__ = [
    "SAMPLE_RTOL",
    "DEFAULT_SAMPLES",
    "REFINE_STARTS",
    "IPOPT_OPTIONS",
    "sample_count",
    "batch",
    "eval_matrices",
    "Objective",
    "Refined",
    "refine_starts",
    "refine_starts_batch",
    "refine",
    "projected_ascent",
    "projected_ascent_batch",
    "torus",
    "unit",
    "ball",
    "project_ball",
    "wrap",
    "angles_and_unit",
    "angle_names",
    "periodic_dependence",
    "lipschitz",
    "grid",
    "certificate_delta",
    "point",
]

#: Relative tolerance of a sampled identity (residual / scale of the compared terms): the
#: numeric evaluation of a few thousand operations on O(1..100) numbers is accurate to ~1e-13.
SAMPLE_RTOL = 1e-9
#: Default number of sample points of the model property checks.
DEFAULT_SAMPLES = 4096
#: Default number of best samples :func:`refine` starts a local maximisation from.
REFINE_STARTS = 4
#: Options of the refinement's Ipopt (quiet, quasi-Newton, tight tolerances, never an exception on
#: a failed solve: the refinement only ever improves on the samples).
IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                 "ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": 200, "ipopt.tol": 1e-12,
                 "ipopt.acceptable_tol": 1e-10, "error_on_fail": False}


def sample_count(samples, default: int = DEFAULT_SAMPLES) -> int:
    """``default`` for None, else ``samples`` checked to be an integer >= 1.

    Parameters
    ----------
    samples : int or None
        Requested number of points.
    default : int
        Used when ``samples`` is None.

    Returns
    -------
    int
        The number of points to sample (>= 1).

    Raises
    ------
    ConfigError
        ``samples`` is not an integer >= 1.
    """
    return default if samples is None else check_int("samples", samples, 1, ConfigError)


def batch(f: ca.Function, n_points: int) -> ca.Function:
    """``f`` mapped over ``n_points`` columns (``f`` itself for one point).

    Parameters
    ----------
    f : casadi.Function
        The function of one point.
    n_points : int
        Number of points (columns of each input).

    Returns
    -------
    casadi.Function
        A function of ``n_points`` columns per input (``f`` for one point).
    """
    return f.map(n_points) if n_points > 1 else f


def eval_matrices(f: ca.Function, args: Sequence[np.ndarray]) -> np.ndarray:
    """Evaluate ``f`` (first output of shape (r, c)) at N points.

    Parameters
    ----------
    f : casadi.Function
        The function of one point.
    args : sequence of numpy.ndarray, each (dim_i, N)
        The inputs, one column per point.

    Returns
    -------
    numpy.ndarray, shape (N, r, c)
        The first output at each point, stacked along the first axis.
    """
    n_points = args[0].shape[1]
    r, c = f.size_out(0)
    out = np.array(batch(f, n_points)(*args))
    return out.reshape(r, n_points, c).transpose(1, 0, 2)


class Objective:
    """A smooth objective ``f(x)`` to maximise by :func:`refine`, with optional box bounds on ``x``.

    Parameters
    ----------
    obj : casadi.SX or casadi.MX, scalar
        The objective in the symbols ``x``.
    x : casadi.SX or casadi.MX, column
        The decision variables.
    lbx, ubx : float or array_like, optional
        Box bounds of ``x`` (default unbounded).
    """

    def __init__(self, obj, x, lbx=None, ubx=None):
        self.obj, self.x = obj, x
        self.lbx = -np.inf if lbx is None else lbx
        self.ubx = np.inf if ubx is None else ubx


class Refined(NamedTuple):
    """Outcome of :func:`refine`.

    Attributes
    ----------
    value : float
        The best objective value: the best sample's or, when higher, the objective re-evaluated
        at a projected local optimum.
    point : numpy.ndarray
        Where ``value`` is taken.
    iterations : int
        Ipopt iterations, summed over the starts.
    evaluations : int
        Objective and gradient evaluations of Ipopt, summed over the starts (plus one
        re-evaluation per start).
    """

    value: float
    point: np.ndarray
    iterations: int
    evaluations: int


def refine_starts(values: np.ndarray, points: np.ndarray, local, starts: int = REFINE_STARTS) -> Refined:
    """Run a local maximiser from the ``starts`` best samples; the best value found.

    The skeleton shared by :func:`refine` (Ipopt) and :func:`projected_ascent`: the samples are
    ranked by value, ``local(x0, v0) -> Refined`` runs from each of the best, and the result is
    the best of the best sample and the local results (a non-finite local value is ignored).

    Parameters
    ----------
    values : numpy.ndarray, shape (N,)
        The objective at the samples.
    points : numpy.ndarray, shape (dim, N)
        The samples.
    local : callable
        ``(x0 (dim,), value at x0) -> Refined`` for one start.
    starts : int
        Number of best samples refined.

    Returns
    -------
    Refined
        Iterations and evaluations summed over the starts.
    """
    values = np.asarray(values, dtype=float)
    order = np.argsort(values)[::-1][:starts]
    best_v, best_x = float(values[order[0]]), points[:, order[0]].copy()
    iters = evals = 0
    for idx in order:
        res = local(points[:, idx].copy(), float(values[idx]))
        iters += res.iterations
        evals += res.evaluations
        if math.isfinite(res.value) and res.value > best_v:
            best_v, best_x = res.value, res.point
    return Refined(best_v, best_x, iters, evals)


def refine(values: np.ndarray, points: np.ndarray, objective: Objective, project=None,
           starts: int = REFINE_STARTS, max_iter: int | None = None) -> Refined:
    """Refine the best ``starts`` sampled points by local maximisation with Ipopt.

    Each start runs CasADi's bundled Ipopt (limited-memory quasi-Newton, box bounds only) on
    ``-objective``; ``project`` then maps the optimum to an equivalent or admissible point
    (angles wrapped, a scale-invariant vector normalised).  The value returned is the objective
    re-evaluated at the returned point and never below the best sample, so it is always a
    value the function takes.  For a smooth objective; see :func:`projected_ascent` for one
    with kinks.

    Parameters
    ----------
    values : numpy.ndarray, shape (N,)
        The objective at the samples.
    points : numpy.ndarray, shape (dim, N)
        The samples.
    objective : Objective
        What is maximised, in the variables of which ``points`` are values.
    project : callable, optional
        ``x -> x`` applied to each local optimum before it is re-evaluated.
    starts : int
        Number of best samples refined.
    max_iter : int, optional
        Ipopt iterations per start (default 200, :data:`IPOPT_OPTIONS`).

    Returns
    -------
    Refined
        The best value and point (never below the best sample), with Ipopt's counts.
    """
    x = objective.x
    opts = IPOPT_OPTIONS if max_iter is None else IPOPT_OPTIONS | {"ipopt.max_iter": max_iter}
    solver = ca.nlpsol("refine", "ipopt", {"x": x, "f": -objective.obj}, opts)
    fval = ca.Function("objective", [x], [objective.obj])

    def local(x0, v0):
        sol = solver(x0=x0, lbx=objective.lbx, ubx=objective.ubx)
        stats = solver.stats()
        xs = np.array(sol["x"]).ravel()
        if project is not None:
            xs = project(xs)
        evals = int(stats.get("n_call_nlp_f", 0)) + int(stats.get("n_call_nlp_grad_f", 0)) + 1
        return Refined(float(fval(xs)), xs, int(stats.get("iter_count", 0)), evals)

    return refine_starts(values, points, local, starts)


def projected_ascent(x0: np.ndarray, f0: float, fun, grad, blocks: Mapping[str, slice], project,
                     scale: Mapping[str, float], iterations: int) -> Refined:
    """Projected block-coordinate gradient ascent from one start, for objectives with kinks.

    Each sweep takes one gradient and tries a step along it block by block (in the order of
    ``blocks``), each block with its own step length (initially ``0.1 scale[b]``; x1.5 on
    success, x0.5 on failure; a step is kept only if it raises the objective, so no line search
    or smoothness is needed: ``sign``, norms at 0 and the like do not stall it where a
    quasi-Newton method does).  Every trial point is ``project``-ed into the searched set.  Stops
    after ``iterations`` sweeps, or when no block moved and every step is below ``1e-13 scale``.

    Parameters
    ----------
    x0 : numpy.ndarray, shape (dim,)
        Start (inside the searched set).
    f0 : float
        ``fun(x0)``.
    fun : callable
        ``x -> float``.
    grad : callable
        ``x -> gradient`` (array_like of ``dim`` values).
    blocks : mapping of str to slice
        The blocks of ``x``.
    project : callable
        ``x -> x`` into the searched set.
    scale : mapping of str to float
        Size of each block's set (initial step ``0.1 scale``).
    iterations : int
        Largest number of sweeps, >= 0.

    Returns
    -------
    Refined
        The last accepted point and its value; ``iterations`` the sweeps, ``evaluations`` the
        gradient and objective evaluations.
    """
    x, fx = x0.copy(), float(f0)
    h = {b: 0.1 * scale[b] for b in blocks}
    evals = sweeps = 0
    for _ in range(iterations):
        gvec = np.array(grad(x)).ravel()
        evals += 1
        sweeps += 1
        moved = False
        for b, sl in blocks.items():
            gb = gvec[sl]
            gn = np.linalg.norm(gb)
            if gn == 0 or h[b] < 1e-13 * scale[b]:
                continue
            y = x.copy()
            y[sl] += h[b] * gb / gn
            y = project(y)
            fy = fun(y)
            evals += 1
            if fy > fx:
                x, fx, moved = y, fy, True
                h[b] *= 1.5
            else:
                h[b] *= 0.5
        if not moved and all(h[b] < 1e-13 * scale[b] for b in blocks):
            break
    return Refined(fx, x, sweeps, evals)


def projected_ascent_batch(X0: np.ndarray, f0: np.ndarray, fun_batch, grad_batch, blocks: Mapping[str, slice],
                           project, scale: Mapping[str, float], iterations: int) -> list:
    """:func:`projected_ascent` from several starts at once, in lockstep: one batched call per step.

    Each start follows exactly the arithmetic of :func:`projected_ascent` (same trial points, same
    accept/reject, same step lengths, same stopping rule), so each result is bit-identical to the
    sequential run from that start; only the objective and gradient evaluations are batched: one
    ``grad_batch`` call per sweep and one ``fun_batch`` call per block for all starts (a start that
    has stopped, or skips a block, is evaluated at its current point and the value ignored).  With
    CasADi Functions evaluated through ``Function.map`` this replaces ``starts`` calls from Python by
    one, which is where the time of a sequential search goes (tens of microseconds per call).

    Parameters
    ----------
    X0 : numpy.ndarray, shape (dim, S)
        The starts, one per column (inside the searched set).
    f0 : numpy.ndarray, shape (S,)
        The objective at the starts.
    fun_batch : callable
        ``X (dim, S) -> values`` (array_like of ``S`` values).
    grad_batch : callable
        ``X (dim, S) -> gradients`` (array_like, shape (dim, S)).
    blocks, project, scale, iterations
        As for :func:`projected_ascent`.

    Returns
    -------
    list of Refined
        One per start, equal to ``projected_ascent`` from that start.
    """
    X0 = np.asarray(X0, dtype=float)
    S = X0.shape[1]
    xs = [X0[:, j].copy() for j in range(S)]
    fx = [float(v) for v in np.asarray(f0, dtype=float).ravel()]
    h = [{b: 0.1 * scale[b] for b in blocks} for _ in range(S)]
    evals, sweeps = [0] * S, [0] * S
    active = [True] * S
    for _ in range(iterations):
        run = [j for j in range(S) if active[j]]
        if not run:
            break
        G = np.array(grad_batch(np.column_stack(xs)))
        moved = [False] * S
        for j in run:
            evals[j] += 1
            sweeps[j] += 1
        for b, sl in blocks.items():
            trials = {}
            for j in run:
                gb = G[sl, j]
                gn = np.linalg.norm(gb)
                if gn == 0 or h[j][b] < 1e-13 * scale[b]:
                    continue
                y = xs[j].copy()
                y[sl] += h[j][b] * gb / gn
                trials[j] = project(y)
            if not trials:
                continue
            Y = np.column_stack([trials.get(j, xs[j]) for j in range(S)])
            fy_all = np.array(fun_batch(Y), dtype=float).ravel()
            for j, y in trials.items():
                fy = float(fy_all[j])
                evals[j] += 1
                if fy > fx[j]:
                    xs[j], fx[j], moved[j] = y, fy, True
                    h[j][b] *= 1.5
                else:
                    h[j][b] *= 0.5
        for j in run:
            if not moved[j] and all(h[j][b] < 1e-13 * scale[b] for b in blocks):
                active[j] = False
    return [Refined(fx[j], xs[j], sweeps[j], evals[j]) for j in range(S)]


def refine_starts_batch(values: np.ndarray, points: np.ndarray, local_batch, starts: int = REFINE_STARTS) -> Refined:
    """:func:`refine_starts` with the local runs done together: ``local_batch(X0, f0) -> [Refined]``.

    Same ranking of the samples and the same choice of the best result as :func:`refine_starts`
    (the starts in order of their sampled value, a later one kept only if strictly better, a
    non-finite local value ignored), with all starts handed to ``local_batch`` at once (e.g.
    :func:`projected_ascent_batch`).

    Parameters
    ----------
    values : numpy.ndarray, shape (N,)
        The objective at the samples.
    points : numpy.ndarray, shape (dim, N)
        The samples, one column per point.
    local_batch : callable
        ``(X0 (dim, S), f0 (S,)) -> list of Refined``, one per start.
    starts : int
        Number of best samples refined.

    Returns
    -------
    Refined
        Iterations and evaluations summed over the starts.
    """
    values = np.asarray(values, dtype=float)
    order = np.argsort(values)[::-1][:starts]
    best_v, best_x = float(values[order[0]]), points[:, order[0]].copy()
    results = local_batch(points[:, order].copy(), values[order].astype(float))
    iters = evals = 0
    for res in results:
        iters += res.iterations
        evals += res.evaluations
        if math.isfinite(res.value) and res.value > best_v:
            best_v, best_x = res.value, res.point
    return Refined(best_v, best_x, iters, evals)


# ---------------------------------------------------------------------------------------------
# random points and projections

def torus(rng: np.random.Generator, n: int, count: int) -> np.ndarray:
    """``count`` uniform points on the torus ``[-pi, pi)^n``.

    Parameters
    ----------
    rng : numpy.random.Generator
        The random source.
    n : int
        Dimension (number of angles).
    count : int
        Number of points.

    Returns
    -------
    numpy.ndarray, shape (n, count)
        Angles [rad], one point per column.
    """
    return rng.uniform(-np.pi, np.pi, (n, count))


def unit(rng: np.random.Generator, n: int, count: int) -> np.ndarray:
    """``count`` uniform points on the unit sphere of R^n.

    Parameters
    ----------
    rng : numpy.random.Generator
        The random source.
    n : int
        Dimension.
    count : int
        Number of points.

    Returns
    -------
    numpy.ndarray, shape (n, count)
        Unit vectors, one per column.
    """
    x = rng.standard_normal((n, count))
    return x / np.linalg.norm(x, axis=0)


def ball(rng: np.random.Generator, dim: int, count: int, radius: float) -> np.ndarray:
    """``count`` uniform points in the ball ``||x|| <= radius`` of R^dim.

    Parameters
    ----------
    rng : numpy.random.Generator
        The random source.
    dim : int
        Dimension.
    count : int
        Number of points.
    radius : float
        Radius of the ball (in the units of the points), >= 0.

    Returns
    -------
    numpy.ndarray, shape (dim, count)
        One point per column.
    """
    u = rng.normal(size=(dim, count))
    u /= np.linalg.norm(u, axis=0, keepdims=True)
    return u * radius * rng.uniform(0, 1, count) ** (1.0 / dim)


def project_ball(x: np.ndarray, radius: float) -> np.ndarray:
    """The nearest point of the ball ``||x|| <= radius`` (``x`` itself when inside).

    Parameters
    ----------
    x : numpy.ndarray, shape (dim,)
        The point.
    radius : float
        Radius of the ball (in the units of ``x``), >= 0.

    Returns
    -------
    numpy.ndarray, shape (dim,)
        ``x``, or ``x`` scaled onto the sphere of ``radius``.
    """
    nrm = math.sqrt(x.dot(x))  # what numpy.linalg.norm computes for a real vector, without its overhead
    return x if nrm <= radius else x * (radius / nrm)


def wrap(q: np.ndarray) -> np.ndarray:
    """Angles wrapped to ``[-pi, pi)``.

    Parameters
    ----------
    q : numpy.ndarray
        Angles [rad], any shape.

    Returns
    -------
    numpy.ndarray
        The same angles modulo 2 pi, in ``[-pi, pi)`` [rad].
    """
    return (q + np.pi) % (2 * np.pi) - np.pi


def angles_and_unit(n: int):
    """Projection for points ``(q, v)``: ``q`` wrapped to ``[-pi, pi)``, ``v`` normalised.

    For an objective scale-invariant in ``v`` (a Rayleigh quotient, ``||C(q, v) v|| / ||v||^2``).

    Parameters
    ----------
    n : int
        Length of ``q`` (and of ``v``).

    Returns
    -------
    callable
        ``x (2n,) -> x (2n,)``.
    """
    def proj(x):
        y = np.array(x, dtype=float)
        y[:n] = wrap(y[:n])
        nu = np.linalg.norm(y[n:])
        y[n:] = y[n:] / nu if nu > 0 else 1.0 / math.sqrt(n)
        return y
    return proj


def point(q=None, qdot=None, **extra) -> dict:
    """A counterexample point as plain JSON values (:func:`symbolic.jsonable.jsonable`).

    Parameters
    ----------
    q, qdot : array_like, optional
        Joint angles [rad] and velocities [rad/s] (flattened to lists).
    **extra
        Further entries (matrices, values at the point).

    Returns
    -------
    dict
        ``"q"``, ``"qdot"`` (when given) and the extra entries, as lists and floats.
    """
    out = {}
    if q is not None:
        out["q"] = [float(v) for v in np.ravel(q)]
    if qdot is not None:
        out["qdot"] = [float(v) for v in np.ravel(qdot)]
    out.update(extra)
    return jsonable(out)


# ---------------------------------------------------------------------------------------------
# grids and Lipschitz certificates for trig polynomials in the joint angles

def angle_names(model) -> list:
    """The names of a model's joint-angle symbols ``q_0``, ..., ``q_{n-1}``.

    Parameters
    ----------
    model : RobotModel
        The model (its symbols ``model.q``).

    Returns
    -------
    list of str
        One name per joint.
    """
    return [model.q[i].name() for i in range(model.n)]


def periodic_dependence(polys: Sequence[Poly], model):
    """The angles trig polynomials depend on, or None if they are not trig polys in cos/sin of q only.

    Parameters
    ----------
    polys : sequence of Poly
        Canonical forms (:func:`symbolic.verify.canonical.to_polys` with ``model.q`` as angles).
    model : RobotModel
        The model whose angles they use.

    Returns
    -------
    list of int or None
        Indices ``k`` of the angles whose ``cos``/``sin`` occur; None when another variable
        (a velocity, an angle itself) occurs.
    """
    names = angle_names(model)
    used = set()
    for p in polys:
        used.update(p.used_variables())
    allowed = {f"{f}({a})" for a in names for f in ("cos", "sin")}
    if not used <= allowed:
        return None
    return [k for k, a in enumerate(names) if f"cos({a})" in used or f"sin({a})" in used]


def lipschitz(p: Poly, model, k: int) -> float:
    """Upper bound of ``|dp/dq_k|`` for a trig polynomial in cos/sin only: ``sum |coef| (e_cos + e_sin)``.

    ``d/dq (c^a s^b) = -a c^(a-1) s^(b+1) + b c^(a+1) s^(b-1)``, each factor at most 1 in magnitude.

    Parameters
    ----------
    p : Poly
        Canonical form in the variables ``cos(q_k)``, ``sin(q_k)``.
    model : RobotModel
        The model whose angle ``q_k`` is meant.
    k : int
        Angle index.

    Returns
    -------
    float
        A bound of ``|dp/dq_k|`` over every angle (in the units of ``p`` per radian).
    """
    a = model.q[k].name()
    ic, is_ = p.variables.index(f"cos({a})"), p.variables.index(f"sin({a})")
    return float(sum(abs(c) * (e[ic] + e[is_]) for e, c in p.items()))


def grid(dep: Sequence[int], n: int, samples: int) -> tuple:
    """A regular grid over the torus in the dependent angles (the others 0).

    Parameters
    ----------
    dep : sequence of int
        The angles gridded.
    n : int
        Number of angles.
    samples : int
        About this many points (``round(samples ** (1 / len(dep)))`` per angle, at least 2).

    Returns
    -------
    (numpy.ndarray (n, N), float)
        The points and the spacing ``h`` [rad] (0 when no angle is gridded: one point).
    """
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


def certificate_delta(polys_2d: Sequence[Sequence[Poly]], model, dep: Sequence[int], h: float) -> float:
    """Frobenius bound of the change of a trig-polynomial matrix within ``h/2`` of a grid point.

    Parameters
    ----------
    polys_2d : sequence of sequence of Poly
        The matrix entries' canonical forms.
    model : RobotModel
        The model whose angles they use.
    dep : sequence of int
        The gridded angles.
    h : float
        Grid spacing [rad].

    Returns
    -------
    float
        ``sqrt(sum_ij (sum_k L_ijk h/2)^2)`` with ``L_ijk`` from :func:`lipschitz`.
    """
    tot = 0.0
    for row in polys_2d:
        for p in row:
            tot += (sum(lipschitz(p, model, k) for k in dep) * h / 2) ** 2
    return math.sqrt(tot)
