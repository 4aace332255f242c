"""The shared sampling / refinement / certificate helpers (symbolic.verify.sampling)."""
import math

import casadi as ca
import numpy as np
import pytest

from symbolic.model import robot
from symbolic.verify import sampling as S
from symbolic.verify.canonical import flatten, to_polys
from symbolic.errors import ConfigError


def test_refine_reaches_a_smooth_maximum_within_box_bounds():
    """max of -(x0 - 0.3)^2 - (x1 - 2)^2 with x1 <= 1: at (0.3, 1), value -1."""
    x = ca.SX.sym("x", 2)
    obj = -(x[0] - 0.3) ** 2 - (x[1] - 2.0) ** 2
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (2, 50))
    vals = np.array([-(p[0] - 0.3) ** 2 - (p[1] - 2.0) ** 2 for p in pts.T])
    res = S.refine(vals, pts, S.Objective(obj, x, [-5.0, -5.0], [5.0, 1.0]))
    # the interior-point method stops about 1e-8 inside the active bound x1 <= 1, where the slope is 2:
    # the value to 1e-7 relative, the point to 1e-6
    np.testing.assert_allclose(res.point, [0.3, 1.0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.value, -1.0, rtol=1e-7)
    assert res.value >= vals.max() and res.iterations > 0 and res.evaluations > 0


def test_refine_starts_keeps_the_best_sample_over_worse_or_nonfinite_local_results():
    vals = np.array([0.0, 3.0, 1.0])
    pts = np.arange(3.0)[None, :]
    calls = []

    def local(x0, v0):
        calls.append(float(x0[0]))
        return S.Refined(math.nan if v0 == 3.0 else v0 - 1.0, x0 + 10, 1, 2)

    res = S.refine_starts(vals, pts, local, starts=2)
    assert calls == [1.0, 2.0]                       # the two best samples, best first
    assert res.value == 3.0 and res.point.tolist() == [1.0]
    assert (res.iterations, res.evaluations) == (2, 4)


def test_projected_ascent_climbs_a_kink_into_the_set():
    """max of -|x0 - 0.3| - |x1| - |x2 + 2| over ||(x0, x1)|| <= 1, |x2| <= 1 (two blocks): the kinks of the
    first block are climbed to (0.3, 0), the second block is held at its bound x2 = -1 by the projection."""
    blocks = {"a": slice(0, 2), "b": slice(2, 3)}

    def fun(x):
        return -abs(x[0] - 0.3) - abs(x[1]) - abs(x[2] + 2.0)

    def grad(x):
        return [-np.sign(x[0] - 0.3), -np.sign(x[1]), -np.sign(x[2] + 2.0)]

    def project(x):
        y = x.copy()
        y[0:2] = S.project_ball(y[0:2], 1.0)
        y[2] = np.clip(y[2], -1.0, 1.0)
        return y

    x0 = np.array([-0.5, 0.4, 0.5])
    res = S.projected_ascent(x0, fun(x0), fun, grad, blocks, project, {"a": 1.0, "b": 1.0}, 500)
    # 1e-9: the step lengths halve down to 1e-13 of the block scale
    np.testing.assert_allclose(res.point, [0.3, 0.0, -1.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.value, -1.0, rtol=1e-9)
    assert res.iterations < 500                    # stopped when no block moved and every step was tiny
    # zero sweeps: the start
    r0 = S.projected_ascent(x0, fun(x0), fun, grad, blocks, project, {"a": 1.0, "b": 1.0}, 0)
    assert r0.point.tolist() == x0.tolist() and r0.evaluations == 0


@pytest.mark.slow
def test_projected_ascent_batch_is_bit_identical_to_the_sequential_ascent_from_each_start():
    """The lockstep version (one batched evaluation per step) follows each start's own arithmetic:
    same point, value, sweeps and evaluations as projected_ascent, bit for bit, including starts that
    stop early (a start at the maximum) and blocks skipped (a zero gradient)."""
    blocks = {"a": slice(0, 2), "b": slice(2, 3)}
    x = ca.SX.sym("x", 3)
    f = ca.Function("f", [x], [-ca.fabs(x[0] - 0.3) - (x[1] - 0.1) ** 2 - ca.fabs(x[2] + 2.0)])
    g = ca.Function("g", [x], [ca.gradient(f(x), x)])

    def project(y):
        y = y.copy()
        y[0:2] = S.project_ball(y[0:2], 1.0)
        y[2] = min(max(y[2], -1.0), 1.0)
        return y

    X0 = np.array([[-0.5, 0.4, 0.5], [0.3, 0.1, -1.0], [0.9, -0.2, 0.0], [0.0, 0.0, 0.7]]).T
    f0 = np.array([float(f(X0[:, j])) for j in range(4)])
    scale = {"a": 1.0, "b": 2.0}
    for iterations in (0, 7, 120):
        seq = [S.projected_ascent(X0[:, j].copy(), f0[j], lambda v: float(f(v)), g, blocks, project, scale,
                                  iterations) for j in range(4)]
        bat = S.projected_ascent_batch(X0, f0, f.map(4), g.map(4), blocks, project, scale, iterations)
        for a, b in zip(seq, bat):
            assert a.value == b.value and a.point.tolist() == b.point.tolist()
            assert (a.iterations, a.evaluations) == (b.iterations, b.evaluations)
    assert len({r.iterations for r in bat}) > 1           # the starts stopped after different sweeps
    # refine_starts_batch ranks and keeps the best like refine_starts
    vals, pts = f0, X0
    best_seq = S.refine_starts(vals, pts, lambda x0, v0: S.projected_ascent(
        x0, v0, lambda v: float(f(v)), g, blocks, project, scale, 50), starts=3)
    best_bat = S.refine_starts_batch(vals, pts, lambda X, v: S.projected_ascent_batch(
        X, v, f.map(3), g.map(3), blocks, project, scale, 50), starts=3)
    assert best_seq.value == best_bat.value and best_seq.point.tolist() == best_bat.point.tolist()
    assert (best_seq.iterations, best_seq.evaluations) == (best_bat.iterations, best_bat.evaluations)


def test_ball_points_are_inside_and_project_ball_is_the_nearest_point():
    rng = np.random.default_rng(1)
    pts = S.ball(rng, 3, 2000, 2.5)
    norms = np.linalg.norm(pts, axis=0)
    assert norms.max() <= 2.5 * (1 + 1e-15) and norms.min() >= 0
    # uniform in the ball: the fraction inside half the radius is (1/2)^3; 2000 samples: 4 sigma ~ 0.03
    assert abs(np.mean(norms <= 1.25) - 0.125) < 0.03
    np.testing.assert_allclose(S.project_ball(np.array([3.0, 4.0]), 1.0), [0.6, 0.8], rtol=1e-15)
    assert S.project_ball(np.array([0.1, 0.2]), 1.0).tolist() == [0.1, 0.2]


@pytest.mark.slow
def test_grid_certificate_brackets_the_true_maximum():
    """||G||^2 of the paper arm on a coarse grid: grid max + Lipschitz delta bounds the dense maximum."""
    arm = robot.paper_arm()
    GP = to_polys(arm.G_expr, arm.q)
    dep = S.periodic_dependence(flatten(GP), arm)
    assert dep == [0, 1]
    pts, h = S.grid(dep, arm.n, 100)
    assert pts.shape == (2, 100) and h == pytest.approx(2 * np.pi / 10, rel=1e-15)
    delta = S.certificate_delta(GP, arm, dep, h)
    coarse = np.linalg.norm(S.eval_matrices(arm.G, [pts])[:, :, 0], axis=1).max()
    dense_pts, _ = S.grid(dep, arm.n, 400 ** 2)
    dense = np.linalg.norm(S.eval_matrices(arm.G, [dense_pts])[:, :, 0], axis=1).max()
    assert coarse <= dense <= coarse + delta
    assert delta > 0


def test_periodic_dependence_rejects_velocities():
    arm = robot.paper_arm()
    cq = to_polys(ca.mtimes(arm.C_expr, arm.qdot), arm.q)
    assert S.periodic_dependence(flatten(cq), arm) is None


def test_sample_count_and_point():
    assert S.sample_count(None) == S.DEFAULT_SAMPLES and S.sample_count(None, 7) == 7 and S.sample_count(3) == 3
    with pytest.raises(ConfigError, match="samples: expected an integer >= 1"):
        S.sample_count(0)
    p = S.point(q=np.array([1.0, 2.0]), M=np.eye(2), bad=math.inf)
    assert p == {"q": [1.0, 2.0], "M": [[1.0, 0.0], [0.0, 1.0]], "bad": "inf"}
    np.testing.assert_allclose(S.wrap(np.array([np.pi, -np.pi, 3 * np.pi + 0.5])), [-np.pi, -np.pi, -np.pi + 0.5],
                               rtol=0, atol=1e-12)
