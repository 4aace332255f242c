"""codegen.rollout: the compiled C loop over a sample Function against the same loop in Python."""
from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np
import pytest

import codegen.compile as cg
from codegen.compile import STRICT_FLAGS
from codegen.rollout import CompiledLoop, loop_source
from symbolic.errors import ConfigError

pytestmark = pytest.mark.skipif(not cg.compiler_available(), reason="no C compiler: the loop cannot be built")


def _sample():
    """A small nonlinear sample with two held inputs and two recorded outputs: the state is a
    running sum and a product (it depends on every past sample), x a damped pendulum."""
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 2)
    s = ca.SX.sym("s", 3)
    a = ca.SX.sym("a", 2)
    b = ca.SX.sym("b")
    u = a[0] * ca.sin(x[0]) + b * s[0] - a[1] * x[1] + ca.cos(3 * t)
    x_next = ca.vertcat(x[0] + 1e-2 * x[1], x[1] + 1e-2 * u)
    s_next = ca.vertcat(s[0] + x[0], s[1] * 0.999 + u * u, ca.fmax(s[2], x[1]))
    return ca.Function("rl_sample", [t, x, s, a, b], [x_next, s_next, u, ca.vertcat(u * t, ca.exp(-x[0] ** 2))],
                       ["t", "x", "state", "a", "b"], ["x_next", "state_next", "u", "extra"])


def _python_loop(f, t, x0, s0, held, k_state):
    B, K = x0.shape[0], t.shape[0]
    X, S = np.empty((B, K, 2)), np.empty((B, 3))
    U, E = np.empty((B, K, 1)), np.empty((B, K, 2))
    for b in range(B):
        x, s = x0[b], s0[b]
        for k in range(K):
            xn, sn, u, e = f(t[k], x, s, *(h[b] for h in held))
            X[b, k], U[b, k], E[b, k] = np.ravel(xn), np.ravel(u), np.ravel(e)
            x, s = np.ravel(xn), np.ravel(sn)
            if k == k_state:
                S[b] = s
    return X, S, U, E


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    return CompiledLoop(_sample(), cache_dir=tmp_path_factory.mktemp("rollout_cache"))


def _inputs(B, K, seed=0):
    rng = np.random.default_rng(seed)
    return (np.arange(K) * 1e-2, rng.normal(size=(B, 2)), rng.normal(size=(B, 3)),
            [rng.normal(size=(B, 2)), rng.normal(size=(B, 1))])


@pytest.mark.parametrize("k_state", [0, 17, 39])
def test_loop_equals_the_vm_bit_for_bit(loop, k_state):
    f = _sample()
    t, x0, s0, held = _inputs(3, 40)
    X, S = np.empty((3, 40, 2)), np.empty((3, 3))
    U, E = np.empty((3, 40, 1)), np.empty((3, 40, 2))
    loop(t, x0, s0, held, k_state, X, S, [U, E])
    Xr, Sr, Ur, Er = _python_loop(f, t, x0, s0, held, k_state)
    for got, want in ((X, Xr), (S, Sr), (U, Ur), (E, Er)):
        np.testing.assert_array_equal(got, want)


def test_runs_are_independent_and_threads_agree(loop):
    t, x0, s0, held = _inputs(8, 200, seed=1)
    X, S, U, E = np.empty((8, 200, 2)), np.empty((8, 3)), np.empty((8, 200, 1)), np.empty((8, 200, 2))
    loop(t, x0, s0, held, 199, X, S, [U, E])
    # one run alone equals its row of the batch
    X1, S1, U1, E1 = np.empty((1, 200, 2)), np.empty((1, 3)), np.empty((1, 200, 1)), np.empty((1, 200, 2))
    loop(t, x0[5:6], s0[5:6], [h[5:6] for h in held], 199, X1, S1, [U1, E1])
    np.testing.assert_array_equal(X1[0], X[5])
    np.testing.assert_array_equal(S1[0], S[5])
    # four threads on slices of the runs, each with its own work arrays, give the same bits
    Xt, St, Ut, Et = np.empty_like(X), np.empty_like(S), np.empty_like(U), np.empty_like(E)

    def part(i):
        sl = slice(2 * i, 2 * i + 2)
        loop(t, x0[sl], s0[sl], [h[sl] for h in held], 199, Xt[sl], St[sl], [Ut[sl], Et[sl]], loop.work())
    with ThreadPoolExecutor(4) as pool:
        list(pool.map(part, range(4)))
    for got, want in ((Xt, X), (St, S), (Ut, U), (Et, E)):
        np.testing.assert_array_equal(got, want)


def test_source_is_deterministic_and_strict_clean(tmp_path):
    src = loop_source(_sample(), "rl_loop")
    assert src == loop_source(_sample(), "rl_loop")
    assert "static inline casadi_real casadi_fmax" in src and "fmax(x, y)" not in src   # inline, no libm call
    cg.compile_library(src, "rl_loop", flags=STRICT_FLAGS + ("-O2",), cache_dir=tmp_path)


@pytest.mark.parametrize("change, match", [
    (lambda a: a.update(t=np.arange(4.0)[:, None]), r"t: expected a C-contiguous float64 array of shape \(4,\)"),
    (lambda a: a.update(t=np.arange(5.0)), r"rec\[0\]: expected a C-contiguous float64 array of shape \(2, 5, 1\)"),
    (lambda a: a.update(x0=np.zeros((2, 3))), r"x0: expected a C-contiguous float64 array of shape \(2, 2\)"),
    (lambda a: a.update(X=np.zeros((2, 4, 2), dtype=np.float32)), r"X: expected a C-contiguous float64"),
    (lambda a: a.update(X=np.zeros((2, 2, 4)).transpose(0, 2, 1)), r"X: expected a C-contiguous"),
    (lambda a: a.update(held=a["held"][:1]), r"held/rec: expected 2 held and 2 recorded arrays, got 1 and 2"),
    (lambda a: a.update(k_state=4), r"k_state: expected a sample index in 0..3, got 4"),
    (lambda a: a.update(k_state=-1), r"k_state: expected a sample index in 0..3, got -1"),
])
def test_bad_arrays_are_refused_before_the_call(loop, change, match):
    t, x0, s0, held = _inputs(2, 4)
    args = dict(t=t, x0=x0, s0=s0, held=held, k_state=3, X=np.zeros((2, 4, 2)), s_out=np.zeros((2, 3)),
                rec=[np.zeros((2, 4, 1)), np.zeros((2, 4, 2))])
    change(args)
    X_before = np.array(args["X"])
    with pytest.raises(ConfigError, match=match):
        loop(args["t"], args["x0"], args["s0"], args["held"], args["k_state"], args["X"], args["s_out"], args["rec"])
    np.testing.assert_array_equal(args["X"], X_before)        # nothing written


def test_bad_samples_are_refused():
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 2)
    with pytest.raises(ConfigError, match=r"sample: expected a casadi.Function, got str"):
        loop_source("f", "l")
    with pytest.raises(ConfigError, match=r"sample: expected \(t, x, state, \*held\)"):
        loop_source(ca.Function("g", [t, x], [x]), "l")
    s = ca.SX.sym("s", 1)
    with pytest.raises(ConfigError, match=r"expected x_next \(2\) and state_next \(1\)"):
        loop_source(ca.Function("g", [t, x, s], [x[0], s]), "l")
    with pytest.raises(ConfigError, match=r"name: expected a name other than the sample's 'g'"):
        loop_source(ca.Function("g", [t, x, s], [x, s]), "g")
    with pytest.raises(ConfigError, match=r"dense column vectors, input 1 is 1x2"):
        loop_source(ca.Function("g", [t, x.T, s], [x.T, s]), "l")


def test_a_stateless_sample_runs(tmp_path):
    t, x, s = ca.SX.sym("t"), ca.SX.sym("x", 1), ca.SX.sym("s", 0)
    f = ca.Function("rl_stateless", [t, x, s], [0.5 * x + t, s, x * x])
    loop = CompiledLoop(f, cache_dir=tmp_path)
    X, S, U = np.empty((2, 5, 1)), np.empty((2, 0)), np.empty((2, 5, 1))
    loop(np.arange(5.0), np.array([[1.0], [2.0]]), np.empty((2, 0)), [], 4, X, S, [U])
    for b, x0 in enumerate((1.0, 2.0)):
        xs = [x0]
        for k in range(5):
            xs.append(0.5 * xs[-1] + k)
        np.testing.assert_array_equal(X[b, :, 0], xs[1:])
        np.testing.assert_array_equal(U[b, :, 0], np.square(xs[:-1]))


def test_inline_fmax_fmin_keep_the_vm_values_on_nan_zeros_and_inf(tmp_path):
    t, x, s = ca.SX.sym("t"), ca.SX.sym("x", 1), ca.SX.sym("s", 0)
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    f = ca.Function("rl_minmax", [t, x, s, a, b], [x, s, ca.vertcat(ca.fmax(a, b), ca.fmin(a, b))])
    loop = CompiledLoop(f, cache_dir=tmp_path)
    vals = [np.nan, -0.0, 0.0, np.inf, -np.inf, 1.0, -2.5]
    pairs = np.array([(u, v) for u in vals for v in vals])
    B = len(pairs)
    X, U = np.empty((B, 1, 1)), np.empty((B, 1, 2))
    loop(np.zeros(1), np.zeros((B, 1)), np.empty((B, 0)), [pairs[:, :1].copy(), pairs[:, 1:].copy()], 0, X,
         np.empty((B, 0)), [U])
    for (u, v), got in zip(pairs, U[:, 0]):
        want = np.ravel(f(0.0, 0.0, np.empty((0, 1)), u, v)[2])
        np.testing.assert_array_equal(got, want)
        assert np.array_equal(np.signbit(got), np.signbit(want)), (u, v, got, want)
