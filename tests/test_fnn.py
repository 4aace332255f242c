"""The four-layer FNN (eqs. 6-9) against a hand-written NumPy FNN, and its helpers' contracts."""
import itertools
import math

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from symbolic.errors import ConfigError
from symbolic.fnn import (MAX_RULES, FNNConfig, evenly_spaced_centres, fnn_functions, membership_expr, rules_expr,
                          widths_for_overlap)

# Element-wise products and exponentials of O(1) numbers in double precision: agreement to a few
# ulps is expected; 1e-12 relative leaves room for different operation orders.
RTOL = 1e-12
ATOL = 1e-14


def numpy_fnn(x, W, delta, rho, structure, m, wr=None):
    """Eqs. (6)-(9) written out with loops."""
    n_in = x.size
    mu = np.empty((n_in, m))
    for i in range(n_in):
        for j in range(m):
            mu[i, j] = math.exp(-(x[i] - delta[i, j]) ** 2 / rho[i, j] ** 2)
    if structure == "grid":
        combos = list(itertools.product(range(m), repeat=n_in))
    else:
        combos = [(k,) * n_in for k in range(m)]
    wr = np.ones((n_in, len(combos))) if wr is None else wr
    r = np.array([np.prod([wr[i, k] * mu[i, c[i]] for i in range(n_in)]) for k, c in enumerate(combos)])
    return mu, r, W @ r


CASES = [("grid", 2, 3, 5), ("grid", 3, 2, 3), ("paper", 2, 2, 5), ("paper", 4, 3, 7), ("grid", 1, 1, 4)]


@pytest.mark.parametrize("structure,n_in,n_out,m", CASES)
@pytest.mark.parametrize("weighted", [False, True])
def test_layers_match_numpy(structure, n_in, n_out, m, weighted):
    rng = np.random.default_rng(7 + n_in + m)
    N = m ** n_in if structure == "grid" else m
    wr = rng.uniform(0.5, 1.5, (n_in, N)) if weighted else None
    cfg = FNNConfig(n_in, n_out, m, structure, rule_weights=wr)
    assert cfg.N == N
    fns = fnn_functions(cfg, name="t")
    for _ in range(5):
        x = rng.uniform(-2, 2, n_in)
        W = rng.normal(size=(n_out, N))
        delta = rng.uniform(-2, 2, (n_in, m))
        rho = rng.uniform(0.3, 2.0, (n_in, m))
        mu_ref, r_ref, f_ref = numpy_fnn(x, W, delta, rho, structure, m, wr)
        assert_allclose(np.array(fns.mu(x, delta, rho)), mu_ref, rtol=RTOL, atol=ATOL)
        assert_allclose(np.array(fns.r(x, delta, rho)).ravel(), r_ref, rtol=RTOL, atol=ATOL)
        assert_allclose(np.array(fns.f(x, W, delta, rho)).ravel(), f_ref, rtol=RTOL, atol=ATOL)


def test_function_names_and_io():
    fns = fnn_functions(FNNConfig(2, 2, 5), name="paper_fnnsmc")
    assert fns.mu.name() == "paper_fnnsmc_fnn_mu"
    assert fns.r.name() == "paper_fnnsmc_fnn_r"
    assert fns.f.name() == "paper_fnnsmc_fnn_f"
    assert fns.f.name_in() == ["x", "W", "delta", "rho"]
    assert fns.r.size_out(0) == (25, 1)
    assert fns.f.size_in(1) == (2, 25)


def test_grid_rule_order_first_input_slowest():
    cfg = FNNConfig(2, 1, 3)
    assert cfg.rule_indices[:4] == ((0, 0), (0, 1), (0, 2), (1, 0))
    assert FNNConfig(3, 1, 4, "paper").rule_indices[2] == (2, 2, 2)


def test_centres_and_widths_overlap():
    c = evenly_spaced_centres([-2.0, -1.0], [2.0, 3.0], 5)
    assert_allclose(c, [[-2, -1, 0, 1, 2], [-1, 0, 1, 2, 3]], rtol=0, atol=1e-15)  # linspace of exact numbers
    rho = widths_for_overlap(c, 0.5)
    # neighbouring memberships cross at the requested level at the mid-point
    mid = 0.5 * (c[:, 0] + c[:, 1])
    level = np.exp(-(mid - c[:, 0]) ** 2 / rho[:, 0] ** 2)
    assert_allclose(level, [0.5, 0.5], rtol=1e-12)  # closed form, rounding only
    assert_allclose(evenly_spaced_centres(-1.0, 3.0, 1), [[1.0]], rtol=0, atol=0)
    assert evenly_spaced_centres(-1.0, 1.0, 3, n_in=4).shape == (4, 3)


def test_expression_builders_accept_sx():
    cfg = FNNConfig(2, 1, 3, "paper")
    x = ca.SX.sym("x", 2)
    mu = membership_expr(cfg, x, ca.SX.ones(2, 3), ca.SX.ones(2, 3))
    assert mu.shape == (2, 3)
    assert rules_expr(cfg, mu).shape == (3, 1)


@pytest.mark.parametrize("kwargs,match", [
    (dict(n_in=0, n_out=1, m=3), "n_in"),
    (dict(n_in=True, n_out=1, m=3), "n_in"),
    (dict(n_in=2, n_out=0, m=3), "n_out"),
    (dict(n_in=2, n_out=1, m=1.5), "m"),
    (dict(n_in=2, n_out=1, m=3, structure="tree"), "structure"),
    (dict(n_in=2, n_out=1, m=3, rule_weights=np.ones((2, 8))), "rule_weights"),
    (dict(n_in=2, n_out=1, m=3, rule_weights=[[1.0, float("nan")] * 4 + [1.0]] * 2), "rule_weights"),
    (dict(n_in=8, n_out=1, m=5), "m"),  # 5 ** 8 rules > MAX_RULES
])
def test_config_bad_inputs(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        FNNConfig(**kwargs)


def test_max_rules_is_a_limit_not_a_typo():
    assert 5 ** 6 <= MAX_RULES < 5 ** 8
    FNNConfig(8, 1, 5, "paper")  # the paper structure does not grow


@pytest.mark.parametrize("call,match", [
    (lambda: evenly_spaced_centres(1.0, 1.0, 3), "hi"),
    (lambda: evenly_spaced_centres([0, 0], [1, 1, 1], 3), "hi"),
    (lambda: evenly_spaced_centres(0.0, 1.0, 0), "m"),
    (lambda: evenly_spaced_centres(0.0, float("inf"), 3), "hi"),
    (lambda: evenly_spaced_centres([0.0, 0.0], [1.0, 1.0], 3, n_in=3), "n_in"),
    (lambda: widths_for_overlap([[0.0]], 0.5), "centres"),
    (lambda: widths_for_overlap([[1.0, 0.0]], 0.5), "centres"),
    (lambda: widths_for_overlap([[0.0, 1.0]], 1.0), "overlap"),
    (lambda: widths_for_overlap([[0.0, 1.0]], 0.0), "overlap"),
    (lambda: fnn_functions("cfg"), "config"),
    (lambda: fnn_functions(FNNConfig(1, 1, 2), name="1bad"), "name"),
    (lambda: membership_expr(FNNConfig(2, 1, 3), ca.SX.sym("x", 3), ca.SX.ones(2, 3), ca.SX.ones(2, 3)), "x"),
    (lambda: membership_expr(FNNConfig(2, 1, 3), ca.SX.sym("x", 2), ca.SX.ones(3, 3), ca.SX.ones(2, 3)), "delta"),
    (lambda: membership_expr(FNNConfig(2, 1, 3), ca.SX.sym("x", 2), ca.SX.ones(2, 3), ca.SX.ones(2, 2)), "rho"),
    (lambda: FNNConfig(2, 1, 3).check_parameters(W=np.ones((1, 8))), "W"),
    (lambda: FNNConfig(2, 1, 3).check_parameters(rho=np.zeros((2, 3))), "rho"),
])
def test_helper_bad_inputs(call, match):
    with pytest.raises(ConfigError, match=match):
        call()


@pytest.mark.parametrize("call,match", [
    (lambda: widths_for_overlap([[0.0, 1.0]], [0.5]), r"^overlap: expected a scalar"),
    (lambda: widths_for_overlap([[0.0, 1.0]], "0.5"), "^overlap: expected a real number"),
    (lambda: widths_for_overlap([[0.0, "1"]], 0.5), "^centres: expected a real number"),
    (lambda: evenly_spaced_centres("0", 1.0, 3), "^lo: expected a real number"),
    (lambda: evenly_spaced_centres(0.0, True, 3), "^hi: expected a real number"),
    (lambda: FNNConfig(1, 1, 2, rule_weights=[[True, True]]), "^rule_weights: expected a real number"),
    (lambda: FNNConfig(1, 1, 2).check_parameters(delta=[["a", "b"]]), "^delta: expected a real number"),
])
def test_helper_rejects_strings_bools_and_lists_for_scalars(call, match):
    with pytest.raises(ConfigError, match=match):
        call()
