"""The two search methods of ``fnnsmc-cg tune``.

:func:`cmaes`
    A batched (mu/mu_w, lambda) CMA-ES (Hansen's tutorial, arXiv:1604.00772, with its default
    weights and learning rates), written out here in ~80 lines: every generation's ``lambda``
    candidates are evaluated in one call of ``evaluate`` (one compiled closed loop, all candidates
    x all scenarios).  Box bounds: candidates are sampled freely and clipped for evaluation, the
    distance to the box added to the violation.  Ranking: feasibility first (Deb's rule): a feasible
    candidate by its objective, an infeasible one after every feasible one, by its total
    violation.  Derivative-free: the relay, the saturations and the FNN's projection make the real
    objective piecewise smooth at best.
:func:`ipopt_surrogate`
    Ipopt (``casadi.nlpsol``) on a smooth surrogate: the closed loop with the relay ``sgn(s)``
    replaced by ``tanh(s / phi)`` and without the torque saturation, over a short horizon,
    differentiated by CasADi through the symbolic loop (:meth:`BatchRollout.sample` under
    ``mapaccum``); the box of the variables as Ipopt's bounds.  Its result is only a proposal: the
    driver evaluates it on the real step, with every constraint, and keeps it only if it is better.
"""
from __future__ import annotations

import math
import time

import numpy as np

__all__ = ["RESTORE_FACTORS", "rank_key", "restore", "cmaes", "ipopt_surrogate"]

#: Factors tried on each variable by :func:`restore` (one batch per variable).
RESTORE_FACTORS = (1 / 10, 1 / 3, 3.0, 10.0, 30.0, 100.0)


def rank_key(f: float, v: float) -> tuple:
    """The ranking of a candidate: feasible ones (violation 0) by objective, the others after them by violation.

    Parameters
    ----------
    f : float
        Objective.
    v : float
        Total violation (>= 0).

    Returns
    -------
    tuple
        Sortable ``(0, f)`` or ``(1, v)``.
    """
    return (0, f) if v <= 0 else (1, v)


def restore(evaluate, x0, lower, upper, *, factors=RESTORE_FACTORS, deadline: float = math.inf,
            max_passes: int = 4, on_pass=None) -> dict:
    """Feasibility restoration by coordinate search: each variable in turn tried at ``x_i + log(f)``
    for every factor ``f`` (one batch), the best by rank kept, until a feasible point is found.

    The constraints that make the default rule infeasible on a real arm are mostly per joint (the
    disk margin of the loop broken at joint j depends mostly on joint j's gains: on the Z1 the
    wrist's ``Kp`` must grow 30-100 x), which a coordinate search finds in a few batches where a
    population method in 25 dimensions spends its budget; CMA-ES then continues from its point.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(Z) -> (f, v)`` as for :func:`cmaes`.
    x0 : array_like, shape (d,)
        The start.
    lower, upper : array_like, shape (d,)
        The box.
    factors : sequence of float
        Multiplicative steps tried per variable.
    deadline : float
        ``time.perf_counter()`` value at which to stop.
    max_passes : int
        Passes over all variables at most.
    on_pass : callable, optional
        ``on_pass(pass_index, best) -> None`` after each pass.

    Returns
    -------
    dict
        ``x``, ``f``, ``v`` (the best point), ``passes``, ``evaluations``.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    x = np.clip(np.asarray(x0, float), lower, upper)
    f0, v0 = evaluate(x[None, :])
    best = {"x": x.copy(), "f": float(f0[0]), "v": float(v0[0]), "passes": 0, "evaluations": 1}
    steps = np.log(np.asarray(factors, float))
    inert = set()                  # variables that changed nothing in a pass: not tried again
    t_batch = 0.0
    for it in range(1, max_passes + 1):
        improved = False
        for i in range(x.size):
            if best["v"] <= 0 or time.perf_counter() + t_batch >= deadline:
                break
            t_b = time.perf_counter()
            if i in inert:
                continue
            Z = np.repeat(best["x"][None, :], steps.size, axis=0)
            Z[:, i] = np.clip(Z[:, i] + steps, lower[i], upper[i])
            f, v = evaluate(Z)
            best["evaluations"] += steps.size
            if np.ptp(v) == 0 and float(v[0]) == best["v"]:
                inert.add(i)
            k = min(range(steps.size), key=lambda j: rank_key(float(f[j]), float(v[j])))
            if rank_key(float(f[k]), float(v[k])) < rank_key(best["f"], best["v"]):
                best.update(x=Z[k].copy(), f=float(f[k]), v=float(v[k]))
                improved = True
            t_batch = time.perf_counter() - t_b
        best["passes"] = it
        if on_pass is not None:
            on_pass(it, best)
        if best["v"] <= 0 or not improved or time.perf_counter() + t_batch >= deadline:
            break
    return best


def cmaes(evaluate, x0, lower, upper, *, sigma0: float = 0.7, popsize: int | None = None, seed: int = 0,
          deadline: float = math.inf, max_iter: int = 1000, on_iteration=None) -> dict:
    """Minimise with CMA-ES in the box ``[lower, upper]`` (see the module docstring).

    Parameters
    ----------
    evaluate : callable
        ``evaluate(Z) -> (f, v)`` for a (B, d) array of candidates: objectives and total violations, shape (B,).
    x0 : array_like, shape (d,)
        The initial mean.
    lower, upper : array_like, shape (d,)
        The box.
    sigma0 : float
        Initial step size (in the units of x; the box is about +-2.3 for a factor 10).
    popsize : int, optional
        lambda (default ``4 + floor(3 ln d)``).
    seed : int
        Of the samples.
    deadline : float
        ``time.perf_counter()`` value at which to stop: no generation starts that the last one's time
        says would end after it.
    max_iter : int
        Generations at most.
    on_iteration : callable, optional
        ``on_iteration(it, best) -> None`` after each generation (``best`` as returned).

    Returns
    -------
    dict
        ``x`` (best candidate, clipped), ``f``, ``v``, ``iterations``, ``evaluations``.
    """
    rng = np.random.default_rng(seed)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    m = np.clip(np.asarray(x0, float), lower, upper)
    d = m.size
    lam = popsize or 4 + int(3 * math.log(d))
    mu = lam // 2
    w = math.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
    w /= w.sum()
    mueff = 1.0 / np.sum(w ** 2)
    cc = (4 + mueff / d) / (d + 4 + 2 * mueff / d)
    cs = (mueff + 2) / (d + mueff + 5)
    c1 = 2 / ((d + 1.3) ** 2 + mueff)
    cmu = min(1 - c1, 2 * (mueff - 2 + 1 / mueff) / ((d + 2) ** 2 + mueff))
    damps = 1 + 2 * max(0.0, math.sqrt((mueff - 1) / (d + 1)) - 1) + cs
    chi = math.sqrt(d) * (1 - 1 / (4 * d) + 1 / (21 * d * d))
    pc, ps = np.zeros(d), np.zeros(d)
    C = np.eye(d)
    sigma = float(sigma0)
    best = {"x": m.copy(), "f": math.inf, "v": math.inf, "iterations": 0, "evaluations": 0}
    f0, v0 = evaluate(m[None, :])
    best.update(f=float(f0[0]), v=float(v0[0]), evaluations=1)
    t_gen = 0.0
    for it in range(1, max_iter + 1):
        if it > 1 and time.perf_counter() + t_gen > deadline:     # the next generation would end after it
            break
        t_it = time.perf_counter()
        evals, B = np.linalg.eigh(C)
        D = np.sqrt(np.maximum(evals, 1e-20))
        Y = rng.standard_normal((lam, d)) * D @ B.T          # rows ~ N(0, C)
        X = m + sigma * Y
        Xc = np.clip(X, lower, upper)
        f, v = evaluate(Xc)
        v = np.asarray(v, float) + np.linalg.norm(X - Xc, axis=1)   # outside the box: a violation
        keys = [rank_key(float(a), float(b)) for a, b in zip(f, v)]
        order = sorted(range(lam), key=lambda i: keys[i])
        best["evaluations"] += lam
        i0 = order[0]
        if rank_key(float(f[i0]), float(v[i0])) < rank_key(best["f"], best["v"]):
            best.update(x=Xc[i0].copy(), f=float(f[i0]), v=float(v[i0]))
        sel = Y[order[:mu]]
        yw = w @ sel
        m = m + sigma * yw
        invsqrt = B @ np.diag(1 / D) @ B.T
        ps = (1 - cs) * ps + math.sqrt(cs * (2 - cs) * mueff) * (invsqrt @ yw)
        hs = np.linalg.norm(ps) / math.sqrt(1 - (1 - cs) ** (2 * it)) / chi < 1.4 + 2 / (d + 1)
        pc = (1 - cc) * pc + (hs * math.sqrt(cc * (2 - cc) * mueff)) * yw
        C = ((1 - c1 - cmu) * C + c1 * (np.outer(pc, pc) + (not hs) * cc * (2 - cc) * C)
             + cmu * (sel.T * w) @ sel)
        C = (C + C.T) / 2
        sigma *= math.exp((cs / damps) * (np.linalg.norm(ps) / chi - 1))
        sigma = min(sigma, 2.0 * float(np.max(upper - lower)))
        best["iterations"] = it
        if on_iteration is not None:
            on_iteration(it, best, f, v)
        t_gen = time.perf_counter() - t_it
        if time.perf_counter() >= deadline or sigma * float(np.max(D)) < 1e-4:
            break
    return best


def ipopt_surrogate(rollout, variables, p_fixed, x0, *, theta=None, horizon: int = 500, chatter_weight: float = 0.0,
                    tau_scale=None, max_wall: float = 30.0, max_iter: int = 30, embed=None) -> dict:
    """Ipopt on the smooth surrogate of one scenario (see the module docstring).

    The objective is ``sqrt(mean_k ||e_k||^2 / n)`` over ``horizon`` samples (the RMS error) plus
    ``chatter_weight * mean_k,j ((tau_j,k - tau_j,k-1) / tau_scale_j)^2`` (a smooth torque-rate
    penalty), at the payloads ``theta`` (rows), through the closed-loop sample of ``rollout``.

    Parameters
    ----------
    rollout : BatchRollout
        Built on the surrogate controller (``sgn = "tanh"``), backend ``"vm"`` (its ``sample``).
    variables : Variables
        The map ``z -> params`` (:meth:`~fnnsmc_cg.tune.variables.Variables.params_symbolic`).
    p_fixed : numpy.ndarray
        The parameters not tuned (``tau_max`` set to inf: no saturation in the surrogate).
    x0 : array_like, shape (d,)
        Initial ``z``.
    theta : array_like, shape (K, 3), optional
        Plant parameters (default the rollout's own).
    horizon : int
        Samples (at most the rollout's).
    chatter_weight : float
        Weight of the squared relative torque steps.
    tau_scale : array_like, shape (n,), optional
        Torque scale of the penalty [N m] (default 1).
    max_wall : float
        Ipopt's ``max_wall_time`` [s].
    max_iter : int
        Ipopt iterations at most.
    embed : callable, optional
        ``embed(p) -> p_surrogate``: the surrogate controller's parameter vector from the real one's
        (a surrogate with a run-time parameter more, e.g. the ``tanh`` width ``phi``); default the identity.

    Returns
    -------
    dict
        ``x`` (Ipopt's point, clipped to the box), ``f`` (surrogate objective), ``status``, ``iterations``,
        ``seconds``.
    """
    import casadi as ca
    t0 = time.perf_counter()
    ro = rollout
    n = ro.ctrl.n
    if ro.n_loop_state != ro.ctrl.n_state:
        raise ValueError("the surrogate covers loops without sensing or actuation effects")
    th = np.atleast_2d(ro.theta0 if theta is None else theta)
    z = ca.MX.sym("z", variables.size)
    p = variables.params_symbolic(z, p_fixed)
    if embed is not None:
        p = embed(p)
    N = int(min(horizon, ro.N - 1))
    acc = ro.sample.mapaccum("tune_surrogate", N, [1, 2], [0, 1])
    T = np.zeros((ro.nt, N))
    T[0] = np.arange(N) * ro.Ts                    # noise numbers (if any) zero: the surrogate is noise-free
    tau_scale = np.ones(n) if tau_scale is None else np.asarray(tau_scale, float)
    J = 0
    s0 = np.asarray(ro.ctrl.x0, float)
    for k in range(th.shape[0]):
        X, _S, U = acc(ca.DM(T), ca.DM(ro.scenario.x0), ca.DM(s0), ca.DM(th[k]), p)
        E = ca.DM(ro.q_des[1:N + 1].T) - X[:n, :]   # X[:, k] is the state at t_{k+1}
        J = J + ca.sqrt(ca.sumsqr(E) / (n * N) + 1e-12)
        if chatter_weight > 0:
            dU = (U[:, 1:] - U[:, :-1]) / ca.repmat(ca.DM(tau_scale), 1, N - 1)
            J = J + chatter_weight * ca.sumsqr(dU) / (n * (N - 1))
    J = J / th.shape[0]
    solver = ca.nlpsol("tune_ipopt", "ipopt", {"x": z, "f": J},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": int(max_iter),
                        "ipopt.max_wall_time": float(max_wall), "ipopt.hessian_approximation": "limited-memory",
                        "ipopt.tol": 1e-6, "ipopt.sb": "yes"})
    sol = solver(x0=np.asarray(x0, float), lbx=variables.lower, ubx=variables.upper)
    st = solver.stats()
    x = np.clip(np.array(sol["x"]).ravel(), variables.lower, variables.upper)
    return {"x": x, "f": float(sol["f"]), "status": str(st.get("return_status")),
            "iterations": int(st.get("iter_count", 0)), "seconds": time.perf_counter() - t0}
