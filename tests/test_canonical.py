"""The exact canonical trig-polynomial form (symbolic.verify.canonical)."""
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest

from symbolic.model import robot
from symbolic.verify.canonical import (DEFAULT_MAX_TERMS, DEFAULT_MAX_WORK, BudgetExceeded, NotPolynomial, Poly,
                                       is_zero, to_poly, to_polys)

q = ca.SX.sym("q", 3)
qd = ca.SX.sym("qd", 2)
x = ca.SX.sym("x")
s, c = ca.sin, ca.cos


def eval_poly(p: Poly, values: dict) -> float:
    """Evaluate a Poly from its mapping interface (independent of the interpreter)."""
    total = 0.0
    for key, coef in p.items():
        term = float(coef)
        for name, e in zip(p.variables, key):
            term *= values[name] ** e
        total += term
    return total


def values_at(qv, others=None) -> dict:
    vals = {}
    for i, v in enumerate(qv):
        vals[f"q_{i}"], vals[f"cos(q_{i})"], vals[f"sin(q_{i})"] = v, np.cos(v), np.sin(v)
    vals.update(others or {})
    return vals


@pytest.mark.parametrize("expr", [
    s(q[0]) ** 2 + c(q[0]) ** 2 - 1,
    s(q[0] + q[1]) - (s(q[0]) * c(q[1]) + c(q[0]) * s(q[1])),
    c(q[0] - q[1]) - (c(q[0]) * c(q[1]) + s(q[0]) * s(q[1])),
    c(2 * q[0]) - (1 - 2 * s(q[0]) ** 2),
    s(3 * q[0]) - (3 * s(q[0]) - 4 * s(q[0]) ** 3),
    c(q[0] + np.pi / 2) + s(q[0]),
    s(q[0] - np.pi) + s(q[0]),
    c(q[0] + q[1] + q[2]) - c(q[0]) * c(q[1] + q[2]) + s(q[0]) * s(q[1] + q[2]),
    (qd[0] * c(q[0])) ** 2 + (qd[0] * s(q[0])) ** 2 - qd[0] ** 2,
    ca.constpow(s(q[1]), 4) - (1 - c(q[1]) ** 2) ** 2,
    x / 3 * 3 - x,
    q[0] * s(q[0]) ** 2 + q[0] * c(q[0]) ** 2 - q[0],
], ids=["pythagoras", "sin_sum", "cos_diff", "cos_double", "sin_triple", "offset_pi_2", "offset_pi", "cos_sum3",
        "velocity_weighted", "constpow", "division", "raw_angle"])
def test_identities_reduce_to_zero(expr):
    assert is_zero(expr, q)
    assert to_poly(expr, q).is_zero() and to_poly(expr, q).n_terms == 0 and str(to_poly(expr, q)) == "0"


@pytest.mark.parametrize("expr", [
    s(q[0]) ** 2 + c(q[0]) ** 2 - 1 + 1e-15,       # exactness: a 1e-15 residue is not rounded away
    s(2 * q[0]) - 2 * s(q[0]),
    c(q[0] + q[1]) - (c(q[0]) * c(q[1]) + s(q[0]) * s(q[1])),   # sign error in the addition formula
    s(q[0]) * qd[0] - s(q[0]) * qd[1],
    x / 3 - x * (1 / 3),                             # 1/3 as a double is not 1/3
], ids=["tiny_residue", "double_angle_wrong", "addition_sign", "different_variables", "third"])
def test_non_identities_are_not_zero(expr):
    assert not is_zero(expr, q)
    assert to_poly(expr, q).n_terms > 0


def test_sin_sum_expansion_terms():
    p = to_poly(s(q[0] + q[1]), q[:2])
    assert p.variables == ("q_0", "cos(q_0)", "sin(q_0)", "q_1", "cos(q_1)", "sin(q_1)")
    # sin(q0 + q1) = cos(q0) sin(q1) + sin(q0) cos(q1), coefficients exactly 1
    assert dict(p) == {(0, 1, 0, 0, 0, 1): Fraction(1), (0, 0, 1, 0, 1, 0): Fraction(1)}
    assert str(p) == "cos(q_0)*sin(q_1) + sin(q_0)*cos(q_1)"


def test_sine_square_is_reduced():
    # sin^2 -> 1 - cos^2: only exponents 0/1 of sin remain, so equal functions give equal forms
    p1, p2 = to_poly(c(2 * q[0]), q), to_poly(1 - 2 * s(q[0]) ** 2, q)
    assert p1 == p2
    assert all(key[2] <= 1 for key in to_poly(s(q[0]) ** 5 * c(q[0]), q))


def test_coefficients_are_exact_doubles():
    p = to_poly(0.1 * x, None)
    assert dict(p) == {(1,): Fraction(0.1)}        # the exact value of the double 0.1, not 1/10
    assert Fraction(0.1) != Fraction(1, 10)
    off = to_poly(c(q[0] + 0.3), q[:1])
    assert off[(0, 1, 0)] == Fraction(np.cos(0.3)) and off[(0, 0, 1)] == -Fraction(np.sin(0.3))


@pytest.mark.parametrize("make", [robot.paper_arm, robot.puma560], ids=["paper", "puma560"])
@pytest.mark.slow
def test_canonical_form_evaluates_like_the_expression(make):
    """The canonical form of M, evaluated from its terms, equals the CasADi evaluation of M."""
    arm = make()
    polys = to_polys(arm.M_expr, arm.q)
    rng = np.random.default_rng(3)
    for _ in range(5):
        qv = rng.uniform(-np.pi, np.pi, arm.n)
        vals = values_at(qv)
        got = np.array([[eval_poly(p, vals) for p in row] for row in polys])
        # 1e-12: both sides are O(100) double operations on O(1..10) numbers
        np.testing.assert_allclose(got, np.array(arm.M(qv)), rtol=1e-12, atol=1e-12)


def test_matrix_is_zero_means_every_entry():
    m = ca.vertcat(s(q[0]) ** 2 + c(q[0]) ** 2 - 1, ca.SX(0))
    assert is_zero(m, q)
    assert not is_zero(ca.vertcat(m, s(q[0])), q)
    assert to_polys(ca.horzcat(ca.SX(2), x), None)[0][1].used_variables() == ("x",)
    sparse = ca.SX(2, 2)          # structural zeros have no output instruction
    sparse[0, 1] = x
    assert [[str(p) for p in row] for row in to_polys(sparse)] == [["0", "x"], ["0", "0"]]
    assert is_zero(ca.SX(3, 1))


@pytest.mark.parametrize("expr, match", [
    (ca.sign(q[0]), "sign"),
    (ca.sqrt(qd[0]), "sqrt"),
    (ca.tanh(qd[0]), "tanh"),
    (ca.fabs(qd[0]), "fabs"),
    (ca.exp(q[0]), "exp"),
    (1 / q[0], "division by a non-constant"),
    (qd[0] / qd[1], "division by a non-constant"),
    (s(q[0] / 2), "integer combination"),
    (s(qd[0]), "sin: the argument is not an affine combination"),
    (s(q[0] * q[1]), "sin: the argument is not an affine combination"),
    (qd[0] ** 1.5, "integer exponent"),
    (ca.power(qd[0], qd[1]), "integer exponent"),
], ids=["sign", "sqrt", "tanh", "fabs", "exp", "inv", "div", "half_angle", "sin_of_velocity", "sin_of_product",
        "fractional_power", "symbolic_power"])
def test_not_polynomial(expr, match):
    with pytest.raises(NotPolynomial, match=match):
        to_poly(expr, q)
    assert issubclass(NotPolynomial, ValueError)


def test_bad_arguments():
    with pytest.raises(ValueError, match="expr: expected a scalar"):
        to_poly(q, q)
    with pytest.raises(ValueError, match="angles: expected symbolic primitives"):
        to_poly(q[0], ca.vertcat(q[0] + 1))
    with pytest.raises(ValueError, match="angles: expected distinct symbols"):
        to_poly(q[0], [q[0], q[0]])
    with pytest.raises(ValueError, match="angles: expected casadi.SX"):
        to_poly(q[0], [1.0])
    with pytest.raises(ValueError, match="expr: expected a casadi.SX"):
        to_poly("sin(q)", q)


def test_constants():
    assert str(to_poly(ca.SX(2.5))) == "2.5"
    assert to_poly(3.0).is_zero() is False
    assert to_poly(ca.DM(0)).is_zero()


# ---------------------------------------------------------------------------------------------
# work budget

def test_budget_on_terms():
    big = ca.constpow(sum(c(q[i]) + s(q[i]) for i in range(3)) + qd[0] + qd[1], 6)
    full = to_poly(big, q, max_terms=None)
    assert full.n_terms > 100
    assert to_poly(big, q, max_terms=full.n_terms * 4) == full     # a budget that fits changes nothing
    with pytest.raises(BudgetExceeded, match="more than 50 terms"):
        to_poly(big, q, max_terms=50)
    with pytest.raises(BudgetExceeded, match="more than 50 terms"):
        is_zero(big - 1, q, max_terms=50)
    with pytest.raises(NotPolynomial, match="max_terms = 50"):   # a BudgetExceeded is a NotPolynomial
        to_polys(ca.vertcat(big, x), q, max_terms=50)


@pytest.mark.slow
def test_budget_on_work():
    # 1000 products of 2-term polynomials (4 term multiplications each) whose sum stays at 2 terms:
    # the term budget never fires, the cumulative work budget does
    expr = sum((c(q[0]) + s(q[0])) * (c(q[0]) - s(q[0])) * (i + 1) for i in range(1000))
    with pytest.raises(BudgetExceeded, match="more than 3000 term multiplications"):
        to_poly(expr, q, max_terms=3, max_work=3000)
    assert to_poly(expr, q, max_terms=3, max_work=5000).n_terms == 2
    assert to_poly(expr, q).n_terms == 2               # defaults
    assert DEFAULT_MAX_WORK >= 1_000_000 and DEFAULT_MAX_TERMS >= 10_000


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "10"])
@pytest.mark.parametrize("which", ["max_terms", "max_work"])
def test_budget_bad_argument(bad, which):
    with pytest.raises(ValueError, match=f"{which}: expected an integer >= 1 or None"):
        to_poly(q[0], q, **{which: bad})
