"""An exact canonical form for CasADi SX expressions that are trigonometric polynomials.

``casadi.simplify`` does not prove trigonometric identities (it leaves ``sin^2 + cos^2`` alone), so
the exact property checks (Property 2, eq. 3; printed-vs-derived comparison of Section IV.A)
need a normal form of their own.  :func:`to_poly` interprets the instruction list of a scalar SX
expression as a polynomial with exact rational coefficients (``fractions.Fraction``; every IEEE
double is a dyadic rational, so ``Fraction(float)`` is exact) in the variables

* for each symbol listed in ``angles``: ``q_i`` itself, ``c_i = cos(q_i)`` and ``s_i = sin(q_i)``;
* every other symbol (velocities, parameters, ...) as a plain polynomial variable.

``sin`` / ``cos`` of an argument that is an integer linear combination of angle symbols plus a
constant are expanded by the addition formulas; ``s_i^2`` is rewritten as ``1 - c_i^2`` so each
monomial has ``s_i`` to the power 0 or 1.  Since ``q_i`` is transcendental over the ring of
trigonometric polynomials in ``q_i`` and ``sin^2 + cos^2 = 1`` generates every algebraic relation
between ``cos q_i`` and ``sin q_i``, the resulting monomials are linearly independent functions:
the form is canonical and an expression is identically zero if and only if its form is empty.

Exactness caveat for constant offsets: ``cos``/``sin`` of a constant offset ``c0`` (e.g. a DH joint
offset ``q + pi/2``) are exact ``0``/``+1``/``-1`` when ``c0`` is within ``1e-12`` of a multiple of
``pi/2`` (the float ``pi/2`` is not exactly ``pi/2``: this snaps it); any other offset contributes
``Fraction(math.cos(c0))`` / ``Fraction(math.sin(c0))``, the exact value of the *rounded* double,
so identities that rely on other offsets hold only up to that rounding.  Every other constant is
taken as the exact value of its double.

Supported operations: ``+ - *``, negation, ``sq``, ``twice``, division by a non-zero constant,
integer powers >= 0 (``constpow``/``pow`` with a constant exponent), ``sin``/``cos`` as above.
Anything else (``sign``, ``sqrt``, ``tanh``, division by a non-constant, ...) raises
:class:`NotPolynomial` naming the operation.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from fractions import Fraction
from typing import Iterator, Sequence

import casadi as ca

__all__ = ["NotPolynomial", "BudgetExceeded", "DEFAULT_MAX_TERMS", "DEFAULT_MAX_WORK", "COEFF_RTOL", "Poly", "to_poly",
           "to_polys", "is_zero", "flatten", "coefficient_verdict"]

#: Default budget of :func:`to_polys` on the size of any intermediate polynomial [terms].  The
#: property checks of the paper arm, the 3-link planar arms and the Puma 560 need at most 1232
#: terms (Puma 560, Property 2), the Lyapunov steps of :mod:`symbolic.verify.lyapunov` up to 6275; a
#: general 4-joint DH arm needs 6105 terms for Property 2, a general 6-joint arm far more.
DEFAULT_MAX_TERMS = 20000
#: Default budget on the work [term multiplications, summed over all products of one call]: 2e6
#: is about 2-3 s of pure Python.  The Puma 560's Property 2 needs 3.8e5, a general 4-joint DH
#: arm 4.5e6, the Lyapunov steps at most 5.2e4.
DEFAULT_MAX_WORK = 2_000_000
#: Relative size of a canonical coefficient difference still attributed to float rounding of the
#: model's constants (about 4500 ulps of the largest coefficient); see :func:`coefficient_verdict`.
COEFF_RTOL = 1e-12


class NotPolynomial(ValueError):
    """The expression is not a trigonometric polynomial in the sense of :func:`to_poly`."""


class BudgetExceeded(NotPolynomial):
    """The expression may be a trigonometric polynomial, but its canonical form exceeds ``max_terms``."""


# op code -> name, for messages
_OP_NAMES = {getattr(ca, n): n[3:].lower() for n in dir(ca) if n.startswith("OP_")}

_B = 16                      # bits per exponent field of a packed monomial
_FIELD = (1 << _B) - 1
_MAX_DEGREE = (1 << (_B - 1)) - 1  # a total-degree bound below this keeps every field in range
_MAX_POW = 1000
_HALF_PI = math.pi / 2
_SNAP = 1e-12


class Poly(Mapping):
    """A canonical trigonometric polynomial: mapping monomial -> exact coefficient.

    Keys are tuples of non-negative integer exponents aligned with :attr:`variables` (names
    such as ``"q_0"``, ``"cos(q_0)"``, ``"sin(q_0)"``, ``"qdot_1"``); values are
    ``fractions.Fraction``.  Exponents of ``sin(q_i)`` are 0 or 1 (``sin^2 = 1 - cos^2`` applied),
    zero coefficients are never stored, so the zero polynomial is the empty mapping.

    Parameters
    ----------
    variables : sequence of str
        The variable names, one per exponent position.
    packed : dict
        Monomial -> coefficient with each monomial's exponents packed into one integer (the
        internal form :func:`to_poly` builds; read through the mapping interface).
    """

    __slots__ = ("variables", "_packed", "_terms")

    def __init__(self, variables: Sequence[str], packed: dict):
        self.variables = tuple(variables)
        self._packed = packed
        self._terms = None

    def _unpacked(self) -> dict:
        if self._terms is None:
            nv = len(self.variables)
            self._terms = {tuple((m >> (_B * v)) & _FIELD for v in range(nv)): c for m, c in self._packed.items()}
        return self._terms

    def __getitem__(self, key):
        return self._unpacked()[key]

    def __iter__(self) -> Iterator[tuple]:
        return iter(self._unpacked())

    def __len__(self) -> int:
        return len(self._packed)

    @property
    def n_terms(self) -> int:
        """Number of monomials with a non-zero coefficient."""
        return len(self._packed)

    def is_zero(self) -> bool:
        """True when the polynomial is identically zero (no terms).

        Returns
        -------
        bool
            ``True`` for the empty mapping (the form is canonical, so this is an exact zero test).
        """
        return not self._packed

    def max_abs_coeff(self) -> Fraction:
        """Largest coefficient magnitude (0 for the zero polynomial).

        Returns
        -------
        fractions.Fraction
            ``max |c|`` over the stored coefficients, exact.
        """
        return max((abs(c) for c in self._packed.values()), default=Fraction(0))

    def degree(self, variable: str) -> int:
        """Highest exponent of ``variable`` over the terms (0 for the zero polynomial).

        Parameters
        ----------
        variable : str
            One of :attr:`variables` (e.g. ``"qdot_1"`` or ``"cos(q_0)"``).

        Returns
        -------
        int
            The largest exponent of ``variable`` in any monomial (0 or 1 for a ``sin(q_i)`` variable).

        Raises
        ------
        ValueError
            ``variable`` is not in :attr:`variables` (from ``tuple.index``).
        """
        v = self.variables.index(variable)
        return max(((m >> (_B * v)) & _FIELD for m in self._packed), default=0)

    def used_variables(self) -> tuple:
        """Names of the variables that occur with a non-zero exponent.

        Returns
        -------
        tuple of str
            The subset of :attr:`variables` that appear in some monomial, in the order of
            :attr:`variables`.
        """
        acc = 0
        for m in self._packed:
            acc |= m
        return tuple(name for v, name in enumerate(self.variables) if (acc >> (_B * v)) & _FIELD)

    def __eq__(self, other):
        if isinstance(other, Poly):
            return self.variables == other.variables and self._packed == other._packed
        return NotImplemented

    __hash__ = None

    def __repr__(self) -> str:
        return f"Poly({self})"

    def __str__(self) -> str:
        if not self._packed:
            return "0"
        parts = []
        for key in sorted(self._unpacked(), reverse=True):
            c = self._terms[key]
            factors = [name if e == 1 else f"{name}^{e}" for name, e in zip(self.variables, key) if e]
            mag = abs(c)
            num = str(mag) if mag.denominator == 1 else f"{float(mag):.15g}"
            if factors and mag == 1:
                body = "*".join(factors)
            else:
                body = "*".join([num] + factors)
            parts.append(("- " if c < 0 else "+ ") + body)
        text = " ".join(parts)
        return text[2:] if text.startswith("+ ") else "-" + text[2:]


# ---------------------------------------------------------------------------------------------
# the interpreter

class _Lin:
    """An affine combination of angle symbols: sum_k a[k] q_k + const (exact).

    The interpreter keeps affine values in this form (the fast path: no polynomial arithmetic)
    as long as only ``+``, ``-`` and products with constants combine them, so that ``sin``/``cos``
    of an affine argument can be expanded by the addition formulas.
    """

    __slots__ = ("a", "const")

    def __init__(self, a: dict, const: Fraction):
        self.a = a
        self.const = const

    def plus(self, other: "_Lin", sign: int = 1) -> "_Lin":
        """``self + sign * other`` (zero coefficients dropped)."""
        a = dict(self.a)
        for j, c in other.a.items():
            a[j] = a.get(j, 0) + sign * c
        return _Lin({j: c for j, c in a.items() if c}, self.const + sign * other.const)

    def scaled(self, k: Fraction) -> "_Lin":
        """``k * self`` for a constant ``k`` (zero coefficients dropped)."""
        return _Lin({j: k * c for j, c in self.a.items() if k * c}, k * self.const)

    def constant(self) -> Fraction | None:
        """The value when no angle occurs, else None."""
        return self.const if not any(self.a.values()) else None


class _Ctx:
    """Variable layout and caches for one interpretation."""

    def __init__(self, n_angles: int, n_other: int, max_terms: int | None = None, max_work: int | None = None):
        self.na = n_angles
        self.max_terms = max_terms
        self.max_work = max_work
        self.work_left = max_work
        self.q_unit = [1 << (_B * (3 * k)) for k in range(n_angles)]
        self.c_unit = [1 << (_B * (3 * k + 1)) for k in range(n_angles)]
        self.s_unit = [1 << (_B * (3 * k + 2)) for k in range(n_angles)]
        self.p_unit = [1 << (_B * (3 * n_angles + j)) for j in range(n_other)]
        self.s_high = sum(2 * u for u in self.s_unit)
        self.trig_cache: dict = {}
        self.multiple_cache: dict = {}

    # -- polynomial arithmetic on packed polys (nums: dict monomial -> int, den: int > 0) ---
    def _budget(self, nums: dict) -> None:
        if self.max_terms is not None and len(nums) > self.max_terms:
            raise BudgetExceeded(
                f"work budget: an intermediate polynomial has more than {self.max_terms} terms "
                f"(max_terms = {self.max_terms}); the canonical form is too large for this expression")

    def _reduce_into(self, out: dict, m: int, c: int) -> None:
        """Add c * monomial m to out, rewriting s_k^2 = 1 - c_k^2 where an s exponent is 2."""
        hi = m & self.s_high
        if not hi:
            v = out.get(m)
            if v is None:
                out[m] = c
            else:
                v += c
                if v:
                    out[m] = v
                else:
                    del out[m]
            return
        bit = hi & -hi               # the "2" bit of one s field (= 2 * s_unit)
        base = m - bit               # s exponent 2 -> 0
        c_unit = bit >> (_B + 1)     # unit of the matching cos field (one field below)
        self._reduce_into(out, base, c)
        self._reduce_into(out, base + 2 * c_unit, -c)

    def mul(self, p: tuple, r: tuple) -> tuple:
        pn, rn = p[0], r[0]
        if not pn or not rn:
            return _ZERO
        if len(pn) < len(rn):
            pn, rn = rn, pn
        if self.work_left is not None:
            self.work_left -= len(pn) * len(rn)
            if self.work_left < 0:
                raise BudgetExceeded(
                    f"work budget: more than {self.max_work} term multiplications (max_work = {self.max_work}); "
                    f"the canonical form is too large for this expression")
        out: dict = {}
        s_high = self.s_high
        get = out.get
        reduce_into = self._reduce_into
        budget = self._budget
        for m2, c2 in rn.items():
            budget(out)
            for m1, c1 in pn.items():
                m = m1 + m2
                if m & s_high:
                    reduce_into(out, m, c1 * c2)
                else:
                    v = get(m)
                    if v is None:
                        out[m] = c1 * c2
                    else:
                        v += c1 * c2
                        if v:
                            out[m] = v
                        else:
                            del out[m]
        budget(out)
        return _normal(out, p[1] * r[1])

    def add(self, p: tuple, r: tuple, sign: int = 1) -> tuple:
        if not r[0]:
            return p
        if not p[0]:
            return r if sign > 0 else (_scale_nums(r[0], -1), r[1])
        pd, rd = p[1], r[1]
        if pd == rd:
            out, fr = dict(p[0]), sign
        else:
            lcm = pd * rd // math.gcd(pd, rd)
            fp, fr = lcm // pd, sign * (lcm // rd)
            out = _scale_nums(p[0], fp) if fp != 1 else dict(p[0])
            pd = lcm
        get = out.get
        for m, c in r[0].items():
            v = get(m)
            if v is None:
                out[m] = c * fr
            else:
                v += c * fr
                if v:
                    out[m] = v
                else:
                    del out[m]
        self._budget(out)
        return _normal(out, pd)

    @staticmethod
    def scale(p: tuple, k) -> tuple:
        k = Fraction(k)
        if not k or not p[0]:
            return _ZERO
        return _normal(_scale_nums(p[0], k.numerator), p[1] * k.denominator)

    # -- trigonometric expansion -------------------------------------------------------------
    def _multiple(self, k: int, n: int) -> tuple:
        """(cos(n q_k), sin(n q_k)) as packed polys, n >= 0."""
        key = (k, n)
        hit = self.multiple_cache.get(key)
        if hit is not None:
            return hit
        if n == 0:
            res = (_ONE, _ZERO)
        else:
            cp, sp = self._multiple(k, n - 1)
            c1 = ({self.c_unit[k]: 1}, 1)
            s1 = ({self.s_unit[k]: 1}, 1)
            res = (self.add(self.mul(cp, c1), self.mul(sp, s1), -1),
                   self.add(self.mul(sp, c1), self.mul(cp, s1)))
        self.multiple_cache[key] = res
        return res

    def trig(self, lin: _Lin, op: str) -> dict:
        key = (tuple(sorted(lin.a.items())), lin.const)
        hit = self.trig_cache.get(key)
        if hit is None:
            cos_acc, sin_acc = _const_trig(lin.const)
            for k, a in sorted(lin.a.items()):
                if a.denominator != 1:
                    raise NotPolynomial(
                        f"cos/sin argument: expected an integer combination of the angles, got coefficient {a} "
                        f"on angle {k}")
                n = int(a)
                cn, sn = self._multiple(k, abs(n))
                if n < 0:
                    sn = self.scale(sn, -1)
                cos_acc, sin_acc = (self.add(self.mul(cos_acc, cn), self.mul(sin_acc, sn), -1),
                                    self.add(self.mul(sin_acc, cn), self.mul(cos_acc, sn)))
            hit = (cos_acc, sin_acc)
            self.trig_cache[key] = hit
        return hit[0] if op == "cos" else hit[1]

    def lin_to_poly(self, lin: _Lin) -> tuple:
        out = {self.q_unit[k]: a for k, a in lin.a.items() if a}
        if lin.const:
            out[0] = lin.const
        return _from_fractions(out)


_ZERO = ({}, 1)
_ONE = ({0: 1}, 1)


def _scale_nums(nums: dict, k: int) -> dict:
    return {m: c * k for m, c in nums.items()}


def _normal(nums: dict, den: int) -> tuple:
    """(nums, den) with gcd(den, all nums) = 1 (the zero polynomial is ({}, 1))."""
    if not nums:
        return _ZERO
    if den == 1:
        return nums, 1
    g = math.gcd(den, *nums.values())
    if g == 1:
        return nums, den
    return {m: c // g for m, c in nums.items()}, den // g


def _from_fractions(coeffs: dict) -> tuple:
    if not coeffs:
        return _ZERO
    den = math.lcm(*(c.denominator for c in coeffs.values()))
    return _normal({m: int(c * den) for m, c in coeffs.items()}, den)


def _to_fractions(p: tuple) -> dict:
    nums, den = p
    return {m: Fraction(c, den) for m, c in nums.items()}


def _const_trig(c0: Fraction) -> tuple:
    """(cos c0, sin c0) as constant packed polys; exact at multiples of pi/2 (within 1e-12)."""
    x = float(c0)
    k = round(x / _HALF_PI)
    if abs(x - k * _HALF_PI) <= _SNAP:
        cv, sv = ((1, 0), (0, 1), (-1, 0), (0, -1))[k % 4]
        return _from_fractions({0: Fraction(cv)} if cv else {}), _from_fractions({0: Fraction(sv)} if sv else {})
    cv, sv = Fraction(math.cos(x)), Fraction(math.sin(x))
    return _from_fractions({0: cv} if cv else {}), _from_fractions({0: sv} if sv else {})


def _constant_of(v) -> Fraction | None:
    """The value of a constant work value, else None."""
    if isinstance(v, _Lin):
        return v.constant()
    nums, den = v[0]
    if not nums:
        return Fraction(0)
    if len(nums) == 1 and 0 in nums:
        return Fraction(nums[0], den)
    return None


def _symbols(angles) -> list:
    if angles is None:
        return []
    if isinstance(angles, ca.SX):
        elems = [angles[i] for i in range(angles.numel())]
    else:
        try:
            elems = list(angles)
        except TypeError:
            raise ValueError(f"angles: expected a casadi.SX vector or a sequence of SX symbols, "
                             f"got {type(angles).__name__}") from None
        flat = []
        for e in elems:
            if not isinstance(e, ca.SX):
                raise ValueError(f"angles: expected casadi.SX symbols, got an element of type {type(e).__name__}")
            flat.extend(e[i] for i in range(e.numel()))
        elems = flat
    seen = set()
    for e in elems:
        if not e.is_symbolic():
            raise ValueError(f"angles: expected symbolic primitives, got the expression {e}")
        h = e.element_hash()
        if h in seen:
            raise ValueError(f"angles: expected distinct symbols, got {e.name()} twice")
        seen.add(h)
    return elems


def _as_sx(expr) -> ca.SX:
    if isinstance(expr, ca.SX):
        return expr
    if isinstance(expr, (ca.DM, int, float)) or hasattr(expr, "__array__"):
        try:
            return ca.SX(ca.DM(expr))
        except (NotImplementedError, RuntimeError, TypeError):
            pass
    raise ValueError(f"expr: expected a casadi.SX expression (or a constant), got {type(expr).__name__}")


def _check_budget(name: str, value):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name}: expected an integer >= 1 or None, got {value!r}")
    return value


def to_polys(expr, angles=None, *, max_terms: int | None = DEFAULT_MAX_TERMS,
             max_work: int | None = DEFAULT_MAX_WORK) -> list:
    """Canonical forms of every entry of an SX matrix, sharing work between entries.

    Parameters
    ----------
    expr : casadi.SX, shape (r, c)
        The expressions (structural zeros are zero polynomials).
    angles : casadi.SX vector or sequence of SX symbols, optional
        The symbols to treat as angles (``q_i``, ``cos q_i``, ``sin q_i`` variables).
    max_terms : int or None
        Budget: :class:`BudgetExceeded` is raised as soon as an intermediate polynomial has more
        than this many terms (default :data:`DEFAULT_MAX_TERMS`; None: no limit).
    max_work : int or None
        Budget: :class:`BudgetExceeded` is raised as soon as the products done so far exceed this
        many term multiplications (default :data:`DEFAULT_MAX_WORK`, a few seconds; None: no
        limit, which for a general 6-joint arm can take more than 20 minutes and gigabytes).

    Returns
    -------
    list of list of Poly
        ``out[i][j]`` is the canonical form of ``expr[i, j]``.

    Raises
    ------
    NotPolynomial
        An entry uses an operation outside the supported set (named in the message).
    BudgetExceeded
        (a NotPolynomial) an intermediate polynomial exceeds ``max_terms`` or the work exceeds
        ``max_work``.
    ValueError
        ``expr`` is not an SX expression, ``angles`` are not distinct SX symbols, or a budget is
        not an integer >= 1 or None.
    """
    max_terms = _check_budget("max_terms", max_terms)
    max_work = _check_budget("max_work", max_work)
    expr = _as_sx(expr)
    ang = _symbols(angles)
    ang_hash = {a.element_hash() for a in ang}
    others = [s for s in ca.symvar(expr) if s.element_hash() not in ang_hash]
    names = []
    for a in ang:
        names += [a.name(), f"cos({a.name()})", f"sin({a.name()})"]
    names += [s.name() for s in others]
    rows, cols = expr.shape
    outs = [expr[i, j] for i in range(rows) for j in range(cols)]
    f = ca.Function("canonical", ang + others, outs)
    run = _Interpreter(f, _Ctx(len(ang), len(others), max_terms, max_work), [a.name() for a in ang])
    flat = [Poly(names, _to_fractions(p)) for p in run.results()]
    return [[flat[i * cols + j] for j in range(cols)] for i in range(rows)]


class _Interpreter:
    """One interpretation of a Function's instruction list as trig polynomials.

    Work values (by register) are either a :class:`_Lin` (affine in the angles) or a pair
    ``(packed poly, degree bound)``.  Each opcode has one handler method, found in
    :data:`_HANDLERS`; an opcode without a handler is not supported (:class:`NotPolynomial`).
    """

    def __init__(self, f: ca.Function, ctx: _Ctx, angle_names: list):
        self.f = f
        self.ctx = ctx
        self.na = len(angle_names)
        self.angle_names = angle_names
        self.work: dict = {}
        self.out = [_ZERO] * f.n_out()   # a structurally zero output has no OUTPUT instruction

    def results(self) -> list:
        """Run every instruction; the packed polys of the outputs."""
        f = self.f
        for k in range(f.n_instructions()):
            op = f.instruction_id(k)
            handler = _HANDLERS.get(op)
            if handler is None:
                raise NotPolynomial(f"{_OP_NAMES.get(op, op)}: operation not supported by the canonical form")
            handler(self, op, k, f.instruction_input(k), f.instruction_output(k))
        return self.out

    # -- helpers on work values ---------------------------------------------------------------
    def poly(self, v) -> tuple:
        """The packed poly of a work value."""
        return self.ctx.lin_to_poly(v) if isinstance(v, _Lin) else v[0]

    @staticmethod
    def deg(v) -> int:
        """Degree bound of a work value (1 for an affine one)."""
        return 1 if isinstance(v, _Lin) else v[1]

    def scaled(self, v, k):
        """``k * v`` for a constant ``k``, affine values staying affine."""
        return v.scaled(k) if isinstance(v, _Lin) else (self.ctx.scale(v[0], k), v[1])

    # -- one handler per opcode ---------------------------------------------------------------
    def op_const(self, op, k, iin, iout):
        value = self.f.instruction_constant(k)
        if not math.isfinite(value):
            raise NotPolynomial(f"const: expected a finite constant, got {value}")
        self.work[iout[0]] = _Lin({}, Fraction(value))

    def op_input(self, op, k, iin, iout):
        j = iin[0]
        self.work[iout[0]] = (_Lin({j: Fraction(1)}, Fraction(0)) if j < self.na
                              else (({self.ctx.p_unit[j - self.na]: 1}, 1), 1))

    def op_output(self, op, k, iin, iout):
        self.out[iout[0]] = self.poly(self.work[iin[0]])

    def op_add_sub(self, op, k, iin, iout):
        x, y = self.work[iin[0]], self.work[iin[1]]
        sign = 1 if op == ca.OP_ADD else -1
        if isinstance(x, _Lin) and isinstance(y, _Lin):
            self.work[iout[0]] = x.plus(y, sign)
        else:
            self.work[iout[0]] = (self.ctx.add(self.poly(x), self.poly(y), sign), max(self.deg(x), self.deg(y)))

    def op_neg(self, op, k, iin, iout):
        self.work[iout[0]] = self.scaled(self.work[iin[0]], -1)

    def op_twice(self, op, k, iin, iout):
        self.work[iout[0]] = self.scaled(self.work[iin[0]], 2)

    def op_mul(self, op, k, iin, iout):
        x = self.work[iin[0]]
        y = x if op == ca.OP_SQ else self.work[iin[1]]
        cx, cy = _constant_of(x), _constant_of(y)
        if cx is not None:
            self.work[iout[0]] = self.scaled(y, cx)
        elif cy is not None:
            self.work[iout[0]] = self.scaled(x, cy)
        else:
            d = self.deg(x) + self.deg(y)
            if d > _MAX_DEGREE:
                raise NotPolynomial(f"{_OP_NAMES[op]}: degree {d} exceeds the supported {_MAX_DEGREE}")
            self.work[iout[0]] = (self.ctx.mul(self.poly(x), self.poly(y)), d)

    def op_div(self, op, k, iin, iout):
        x = self.work[iin[0]] if op == ca.OP_DIV else _Lin({}, Fraction(1))
        y = self.work[iin[1]] if op == ca.OP_DIV else self.work[iin[0]]
        cy = _constant_of(y)
        if cy is None:
            raise NotPolynomial(f"{_OP_NAMES[op]}: division by a non-constant expression is not polynomial")
        if cy == 0:
            raise NotPolynomial(f"{_OP_NAMES[op]}: division by the constant zero")
        self.work[iout[0]] = self.scaled(x, 1 / cy)

    def op_pow(self, op, k, iin, iout):
        x, y = self.work[iin[0]], self.work[iin[1]]
        e = _constant_of(y)
        if e is None or e.denominator != 1 or e < 0:
            raise NotPolynomial(f"{_OP_NAMES[op]}: expected a constant integer exponent >= 0, "
                                f"got {'a non-constant exponent' if e is None else e}")
        e = int(e)
        if e > _MAX_POW or self.deg(x) * e > _MAX_DEGREE:
            raise NotPolynomial(f"{_OP_NAMES[op]}: exponent {e} too large for the canonical form")
        d = self.deg(x) * e
        base = self.poly(x)
        acc = _ONE
        while e:
            if e & 1:
                acc = self.ctx.mul(acc, base)
            e >>= 1
            if e:
                base = self.ctx.mul(base, base)
        self.work[iout[0]] = (acc, d)

    def op_trig(self, op, k, iin, iout):
        x = self.work[iin[0]]
        name = "sin" if op == ca.OP_SIN else "cos"
        if not isinstance(x, _Lin):
            raise NotPolynomial(f"{name}: the argument is not an affine combination of the angle symbols "
                                f"(angles={self.angle_names})")
        self.work[iout[0]] = (self.ctx.trig(x, name), sum(abs(int(a)) for a in x.a.values()))


#: opcode -> handler of :class:`_Interpreter`; every other opcode raises :class:`NotPolynomial`.
_HANDLERS = {
    ca.OP_CONST: _Interpreter.op_const,
    ca.OP_INPUT: _Interpreter.op_input,
    ca.OP_OUTPUT: _Interpreter.op_output,
    ca.OP_ADD: _Interpreter.op_add_sub,
    ca.OP_SUB: _Interpreter.op_add_sub,
    ca.OP_NEG: _Interpreter.op_neg,
    ca.OP_TWICE: _Interpreter.op_twice,
    ca.OP_MUL: _Interpreter.op_mul,
    ca.OP_SQ: _Interpreter.op_mul,
    ca.OP_DIV: _Interpreter.op_div,
    ca.OP_INV: _Interpreter.op_div,
    ca.OP_CONSTPOW: _Interpreter.op_pow,
    ca.OP_POW: _Interpreter.op_pow,
    ca.OP_SIN: _Interpreter.op_trig,
    ca.OP_COS: _Interpreter.op_trig,
}


def to_poly(expr, angles=None, *, max_terms: int | None = DEFAULT_MAX_TERMS,
            max_work: int | None = DEFAULT_MAX_WORK) -> Poly:
    """Canonical form of a scalar SX expression.

    Parameters
    ----------
    expr : casadi.SX, shape (1, 1)
        The scalar expression.
    angles : casadi.SX vector or sequence of SX symbols, optional
        Symbols whose ``sin``/``cos`` are expanded (joint angles).
    max_terms, max_work : int or None
        Budgets, as in :func:`to_polys`.

    Returns
    -------
    Poly
        The canonical form: the zero polynomial exactly when ``expr`` is identically 0.

    Raises
    ------
    NotPolynomial
        The expression uses an unsupported operation (named in the message), or
        (:class:`BudgetExceeded`) the canonical form exceeds a budget.
    ValueError
        ``expr`` is not a scalar.
    """
    sx = _as_sx(expr)
    if sx.shape != (1, 1):
        raise ValueError(f"expr: expected a scalar (1, 1) expression, got shape {sx.shape}")
    return to_polys(sx, angles, max_terms=max_terms, max_work=max_work)[0][0]


def is_zero(expr, angles=None, *, max_terms: int | None = DEFAULT_MAX_TERMS,
            max_work: int | None = DEFAULT_MAX_WORK) -> bool:
    """True when ``expr`` (every entry of a matrix) is identically zero as a trig polynomial.

    Raises :class:`NotPolynomial` when the canonical form does not apply, and
    :class:`BudgetExceeded` when it exceeds ``max_terms`` or ``max_work`` (see :func:`to_polys`).
    This is the exact test behind the identity checks (e.g. Property 2, eq. 3).

    Parameters
    ----------
    expr : casadi.SX, shape (r, c)
        The expression(s) to test; every entry must be a trigonometric polynomial.
    angles : casadi.SX vector or sequence of SX symbols, optional
        Symbols whose ``sin``/``cos`` are expanded (joint angles).
    max_terms, max_work : int or None
        Budgets, as in :func:`to_polys`.

    Returns
    -------
    bool
        ``True`` when every entry's canonical form is empty, i.e. the entry vanishes for all values
        of its symbols (up to the rounding caveat for constant offsets in the module docstring).

    Raises
    ------
    NotPolynomial
        An entry uses an unsupported operation (named in the message).
    BudgetExceeded
        (a NotPolynomial) the canonical form exceeds ``max_terms`` or ``max_work``.
    ValueError
        ``expr`` is not an SX expression, ``angles`` are not distinct SX symbols, or a budget is
        not an integer >= 1 or None.
    """
    return all(p.is_zero() for row in to_polys(expr, angles, max_terms=max_terms, max_work=max_work)
               for p in row)


def flatten(polys) -> list:
    """The entries of :func:`to_polys`'s nested list, row by row.

    Parameters
    ----------
    polys : list of list of Poly
        As returned by :func:`to_polys`.

    Returns
    -------
    list of Poly
        The polynomials, row by row.
    """
    return [p for row in polys for p in row]


def coefficient_verdict(diff, refs, rtol: float = COEFF_RTOL) -> tuple:
    """Whether canonical differences vanish exactly, or up to float rounding of the constants.

    A model typed in with float constants (e.g. ``(m1 + m2) * l1**2``) differs from a derivation
    in the last bit of a coefficient: a difference whose coefficients are all below ``rtol``
    times the largest coefficient of the compared expressions counts as zero up to rounding.

    Parameters
    ----------
    diff : sequence of Poly
        Canonical forms of the differences.
    refs : sequence of Poly
        Canonical forms of the compared expressions (their coefficient scale).
    rtol : float
        Relative tolerance (default :data:`COEFF_RTOL`).

    Returns
    -------
    (bool, bool, float, float)
        ``(exactly_zero, zero_up_to_rounding, max_coeff_diff, coeff_scale)``.
    """
    max_diff = max((float(p.max_abs_coeff()) for p in diff), default=0.0)
    scale = max((float(p.max_abs_coeff()) for p in refs), default=0.0)
    exact = all(p.is_zero() for p in diff)
    return exact, exact or max_diff <= rtol * max(scale, 1e-300), max_diff, scale
