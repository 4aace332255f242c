"""The four-layer FNN (eqs. 6-9) against a hand-written NumPy FNN, and its helpers' contracts."""
import itertools
import math

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from symbolic.errors import ConfigError
from symbolic.control.fnn import (MAX_FNN_INSTRUCTIONS, MAX_RULES, FNNConfig, estimate_size, evenly_spaced_centres,
                                  fnn_functions, membership_expr, output_expr, rule_matrix, rules_expr,
                                  widths_for_overlap)

# Element-wise products and exponentials of O(1) numbers in double precision: agreement to a few
# ulps is expected; 1e-12 relative leaves room for different operation orders.
RTOL = 1e-12
ATOL = 1e-14


def numpy_fnn(x, W, delta, rho, structure, m, wr=None):
    """Eqs. (6)-(9) written out with loops (``per_joint``: one paper-structure FNN per output)."""
    n_in = x.size
    mu = np.empty((n_in, m))
    for i in range(n_in):
        for j in range(m):
            mu[i, j] = math.exp(-(x[i] - delta[i, j]) ** 2 / rho[i, j] ** 2)
    if structure == "per_joint":
        n_out = W.shape[0]
        own = [[c for c in range(n_in) if c % n_out == i] for i in range(n_out)]   # inputs of joint i
        wr = np.ones((n_in, n_out * m)) if wr is None else wr
        r = np.array([np.prod([wr[c, i * m + j] * mu[c, j] for c in own[i]]) for i in range(n_out) for j in range(m)])
        f = np.array([sum(W[i, j] * r[i * m + j] for j in range(m)) for i in range(n_out)])
        return mu, r, f
    if structure == "grid":
        combos = list(itertools.product(range(m), repeat=n_in))
    else:
        combos = [(k,) * n_in for k in range(m)]
    wr = np.ones((n_in, len(combos))) if wr is None else wr
    r = np.array([np.prod([wr[i, k] * mu[i, c[i]] for i in range(n_in)]) for k, c in enumerate(combos)])
    return mu, r, W @ r


CASES = [("grid", 2, 3, 5), ("grid", 3, 2, 3), ("paper", 2, 2, 5), ("paper", 4, 3, 7), ("grid", 1, 1, 4),
         ("per_joint", 3, 3, 4), ("per_joint", 4, 2, 3), ("per_joint", 1, 1, 5)]
RULES = {"grid": lambda n_in, n_out, m: m ** n_in, "paper": lambda n_in, n_out, m: m,
         "per_joint": lambda n_in, n_out, m: n_out * m}


@pytest.mark.parametrize("structure,n_in,n_out,m", CASES)
@pytest.mark.parametrize("weighted", [False, True])
def test_layers_match_numpy(structure, n_in, n_out, m, weighted):
    rng = np.random.default_rng(7 + n_in + m)
    N = RULES[structure](n_in, n_out, m)
    wr = rng.uniform(0.5, 1.5, (n_in, N)) if weighted else None
    cfg = FNNConfig(n_in, n_out, m, structure, rule_weights=wr)
    assert cfg.N == N
    assert cfg.W_shape == ((n_out, m) if structure == "per_joint" else (n_out, N))
    fns = fnn_functions(cfg, name="t")
    for _ in range(5):
        x = rng.uniform(-2, 2, n_in)
        W = rng.normal(size=cfg.W_shape)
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


def test_per_joint_rules_use_only_their_joints_inputs():
    # 2 joints, inputs (s_0, s_1, e_0, e_1): joint 1 owns inputs 1 and 3; rule k = i m + j
    cfg = FNNConfig(4, 2, 3, "per_joint")
    assert cfg.N == 6 and cfg.inputs_per_output == 2
    assert cfg.rule_indices[0] == (0, None, 0, None)
    assert cfg.rule_indices[4] == (None, 1, None, 1)
    # the rule matrix R (shape of W) holds each output's own rules: f = sum(W * R, axis 1)
    r = ca.SX.sym("r", 6)
    R = ca.Function("R", [r], [rule_matrix(cfg, r)])
    assert_allclose(np.array(R(np.arange(6.0))), [[0, 1, 2], [3, 4, 5]], rtol=0, atol=0)
    G = ca.Function("G", [r], [rule_matrix(FNNConfig(2, 2, 3, "paper"), r[:3])])
    assert_allclose(np.array(G(np.arange(6.0))), [[0, 1, 2], [0, 1, 2]], rtol=0, atol=0)


def test_per_joint_output_matches_block_diagonal_product():
    """(9) with the block-diagonal W of a decoupled network equals the compact per_joint output."""
    cfg = FNNConfig(3, 3, 2, "per_joint")
    rng = np.random.default_rng(1)
    W = rng.normal(size=(3, 2))
    r = rng.uniform(0, 1, 6)
    W_full = np.zeros((3, 6))
    for i in range(3):
        W_full[i, 2 * i:2 * i + 2] = W[i]
    f = np.array(ca.evalf(output_expr(ca.DM(W), ca.DM(r), cfg))).ravel()
    assert_allclose(f, W_full @ r, rtol=1e-14, atol=1e-15)  # the same three two-term sums


def test_size_estimate_counts():
    size = estimate_size(6, 6, 5, "grid")
    assert (size.rules, size.memberships, size.weights) == (5 ** 6, 30, 6 * 5 ** 6)
    assert size.adaptive_parameters == 6 * 5 ** 6 + 60
    pj = estimate_size(6, 6, 5, "per_joint")
    assert (pj.rules, pj.weights, pj.adaptive_parameters) == (30, 30, 90)
    assert FNNConfig(6, 6, 5, "per_joint").size == pj
    assert "30 rules" in pj.describe()
    with pytest.raises(ConfigError, match="^n_in: the 'per_joint' structure needs n_in = k [*] n_out"):
        estimate_size(5, 2, 3, "per_joint")


def test_unreasonable_grid_is_refused_at_once_naming_limit_and_alternatives():
    """5 ** 6 rules for a 6-joint arm: refused from the shape alone, before any rule is formed."""
    import time
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        FNNConfig(6, 6, 5, "grid")
    elapsed = time.perf_counter() - t0
    msg = str(info.value)
    assert elapsed < 0.05, elapsed  # integer arithmetic only (building 15,625 rules takes seconds)
    assert msg.startswith("structure: the 'grid' FNN (m ** n_in = 5 ** 6, 6 outputs)")
    assert "MAX_FNN_INSTRUCTIONS = 100000" in msg
    assert "structure='per_joint'" in msg and "structure='paper'" in msg and "a smaller m (m = 3 gives 729 rules)" in msg
    assert "\n" not in msg
    assert estimate_size(6, 6, 5).instructions > MAX_FNN_INSTRUCTIONS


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
    (dict(n_in=8, n_out=1, m=5), "MAX_RULES = 20000"),  # 5 ** 8 rules
    (dict(n_in=6, n_out=1, m=5), "MAX_FNN_INSTRUCTIONS = 100000"),  # 15,625 rules <= MAX_RULES, ~3e5 instructions
    (dict(n_in=3, n_out=2, m=3, structure="per_joint"), "n_in"),
])
def test_config_bad_inputs(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        FNNConfig(**kwargs)


def test_limits_are_limits_not_typos():
    assert 5 ** 6 <= MAX_RULES < 5 ** 8
    # the paper preset's measured alternative (s, q_des) grid, 625 rules, stays accepted
    assert estimate_size(4, 2, 5).instructions < MAX_FNN_INSTRUCTIONS
    FNNConfig(4, 2, 5)
    FNNConfig(8, 1, 5, "paper")  # the paper structure does not grow
    FNNConfig(12, 6, 7, "per_joint")  # nor the per-joint one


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
