"""The four-layer fuzzy neural network (FNN) of Section III.A, eqs. (6)-(9), in CasADi SX.

Layers
------
1. input ``x`` of length ``n_in`` (passed through);
2. memberships (6): ``mu[i, j] = exp(-(x_i - delta[i, j])^2 / rho[i, j]^2)``, ``delta`` and ``rho``
   of shape ``(n_in, m)``;
3. rules (7): ``r_k = prod_i wr[i, k] * mu[i, j_i(k)]``, ``k = 0..N-1``, with the rule weights
   ``wr`` (shape ``(n_in, N)``) fixed at build time (default 1);
4. output (8)-(9): ``f = W r``, ``W`` of shape ``(n_out, N)`` (``"per_joint"``: see below).

Three rule structures (the paper's Fig. 1 does not say which membership of each input a rule
uses; eq. (7) only says "product over the inputs"):

* ``"grid"``: one rule per combination of memberships, ``N = m ** n_in``; rule ``k`` is the
  ``k``-th multi-index ``(j_1, ..., j_nin)`` of ``itertools.product(range(m), repeat=n_in)``
  (the first input varies slowest).  It grows exponentially: 5 memberships on the 6 inputs
  ``s_i`` of a 6-joint arm are 15,625 rules (and 93,750 output weights);
* ``"paper"``: one membership per rule, ``N = m``; rule ``k`` uses membership ``j_i = k`` of every
  input (the "one node per rule, fed by the k-th node of every input" reading of Fig. 1);
* ``"per_joint"``: one decoupled FNN per output (joint).  The inputs are stacked signal by signal,
  ``n_in = k * n_out`` (``x = [s_0..s_{n-1}, e_0..e_{n-1}, ...]``), and output ``i`` owns the
  ``k`` inputs ``i, n_out + i, ..., (k-1) n_out + i``.  Each joint has ``m`` rules, the paper's
  one-membership-per-rule structure over its own inputs: rule ``k = i m + j`` is
  ``r_k = prod_c wr[c n_out + i, k] * mu[c n_out + i, j]`` (``N = n_out m``, joint-major).  Output
  ``i`` only sees its own rules: ``f_i = sum_j W[i, j] r[i m + j]`` with ``W`` of shape
  ``(n_out, m)``, which is eq. (9) with the block-diagonal ``W`` of a decoupled network stored
  without its zeros.  Rule weights of inputs a rule does not use are ignored.

Size before building
--------------------
:func:`estimate_size` (also ``FNNConfig.size``) counts rules, inputs, weights and adaptive
parameters and estimates the number of SX instructions the FNN adds to an FNN-SMC step (forward
pass (6)-(9) plus the adaptive laws (22) and the projection).  :class:`FNNConfig` refuses, before
anything is built, a structure above :data:`MAX_RULES` rules or :data:`MAX_FNN_INSTRUCTIONS`
estimated instructions; the error names the limit and the alternatives (``structure="per_joint"``,
``structure="paper"``, a smaller ``m``).

The membership and rule Functions take ``(x, delta, rho)``, the output Function
``(x, W, delta, rho)``; they are named ``<name>_fnn_mu``, ``<name>_fnn_r`` and ``<name>_fnn_f``.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from symbolic.errors import (ConfigError, check_c_name, check_choice, check_finite, check_instance, check_int,
                             check_scalar)

__all__ = [
    "STRUCTURES",
    "MAX_RULES",
    "MAX_FNN_INSTRUCTIONS",
    "FNNConfig",
    "FNNSize",
    "FNNFunctions",
    "estimate_size",
    "membership_expr",
    "rules_expr",
    "output_expr",
    "rule_matrix",
    "fnn_functions",
    "evenly_spaced_centres",
    "widths_for_overlap",
]

STRUCTURES = ("grid", "paper", "per_joint")
#: Largest rule count :class:`FNNConfig` accepts, a hard cap (for more than one output the
#: instruction limit :data:`MAX_FNN_INSTRUCTIONS` binds first).  A grid grows as ``m ** n_in``:
#: 625 rules already give a 14k-line C file (gcc -O3: about 6 s); 15,625 rules (5 memberships on
#: 6 inputs, 6 outputs) gave 45 MB of C and gcc ran out of memory at 18.6 GB.
MAX_RULES = 20000
#: Largest estimated number of SX instructions the FNN may add to an FNN-SMC step
#: (:func:`estimate_size`; forward pass (6)-(9), adaptive laws (22), projection).  About one line
#: of generated C each (25-40 bytes).  The limit is five times the 625-rule, 2-output grid
#: (``m = 5`` on the inputs ``(s, q_des)`` of the paper arm: 2.0e4 instructions, a 14k-line C file,
#: about 6 s of gcc -O3).  A 5 ** 6 grid on the ``s_i`` of a 6-joint arm is 1.4e6 and is refused; the
#: 6-joint ``"per_joint"`` and ``"paper"`` FNNs with m = 5 are about 1.0e3.
MAX_FNN_INSTRUCTIONS = 100_000

# Per-entry instruction counts of :func:`estimate_size`, fitted to ``casadi.Function.n_instructions``
# of FNN-SMC steps minus the FNN-free step (measured within 3 % for grid/paper/per_joint, 1-6 outputs,
# 1-3 inputs per joint, m = 3..7; tests/test_fnnsmc_scaling.py checks it within 10 %); refitted with
# the run-time parameters and the safety layer's hold of the adaptive state (+6 per membership, +4
# per weight, +10 fixed on the 6-joint steps of that test); refitted with the pause as gated rates
# (one select per adapted entry instead of a hold of two selects and an add: -2 per membership, -2 per
# weight; exact on those steps).
_OPS_FIXED = 19               # ||W||_F of the log, the projection's scale factor, the parameters' setup
_OPS_PER_MEMBERSHIP = 23      # (6) and the delta/rho updates of (22) with their clamps and gates
_OPS_PER_RULE_FACTOR = 1      # one product per membership factor of (7) beyond the first
_OPS_PER_WEIGHT = 16          # (9) multiply-add, (22) W update, the projection, ||W||_F and the gate


@dataclass(frozen=True)
class FNNSize:
    """How big an FNN is, computed from its shape alone (nothing is built).

    Attributes
    ----------
    structure : str
    n_in, n_out, m : int
        Inputs, outputs, memberships per input.
    rules : int
        Rules ``N`` (Layer 3).
    memberships : int
        ``n_in * m`` Gaussians (Layer 2).
    weights : int
        Entries of the output weight matrix ``W`` (Layer 4).
    adaptive_parameters : int
        ``weights + 2 * n_in * m`` (W, delta, rho): the FNN part of the controller state.
    instructions : int
        Estimated SX instructions the FNN adds to an FNN-SMC step (forward pass, adaptive laws (22),
        projection), about one line of generated C each.
    """

    structure: str
    n_in: int
    n_out: int
    m: int
    rules: int
    memberships: int
    weights: int
    adaptive_parameters: int
    instructions: int

    def describe(self) -> str:
        """One line: ``'grid' FNN: 25 rules, 2 inputs x 5 memberships, 50 weights, ~1.2e3 instructions``."""
        return (f"{self.structure!r} FNN: {self.rules} rules, {self.n_in} inputs x {self.m} memberships, "
                f"{self.weights} weights, ~{self.instructions:.2g} instructions")


def _rule_count(structure: str, n_in: int, n_out: int, m: int) -> int:
    if structure == "grid":
        return m ** n_in
    if structure == "paper":
        return m
    return n_out * m


def _size(structure: str, n_in: int, n_out: int, m: int) -> FNNSize:
    rules = _rule_count(structure, n_in, n_out, m)
    factors = {"grid": n_in, "paper": n_in, "per_joint": max(n_in // n_out, 1)}[structure]
    weights = n_out * (m if structure == "per_joint" else rules)
    instructions = (_OPS_FIXED + _OPS_PER_MEMBERSHIP * n_in * m + _OPS_PER_RULE_FACTOR * rules * (factors - 1)
                    + _OPS_PER_WEIGHT * weights)
    return FNNSize(structure=structure, n_in=n_in, n_out=n_out, m=m, rules=rules, memberships=n_in * m,
                   weights=weights, adaptive_parameters=weights + 2 * n_in * m, instructions=int(instructions))


def estimate_size(n_in: int, n_out: int, m: int, structure: str = "grid") -> FNNSize:
    """The size of an FNN of this shape, before (and without) building it.

    Parameters
    ----------
    n_in, n_out, m : int
        Inputs, outputs, memberships per input, each >= 1.
    structure : {"grid", "paper", "per_joint"}
        Rule structure (module docstring).

    Returns
    -------
    FNNSize
        Rules, memberships, weights, adaptive parameters and the estimated instruction count;
        pure integer arithmetic (a 5 ** 6 grid costs nothing to estimate).

    Raises
    ------
    ConfigError
        Bad integers, unknown structure, or ``"per_joint"`` with ``n_in`` not a multiple of ``n_out``.
    """
    n_in = check_int("n_in", n_in, 1)
    n_out = check_int("n_out", n_out, 1)
    m = check_int("m", m, 1)
    check_choice("structure", structure, STRUCTURES, ConfigError)
    if structure == "per_joint" and n_in % n_out:
        raise ConfigError(f"n_in: the 'per_joint' structure needs n_in = k * n_out (k inputs per output), "
                          f"got n_in = {n_in} for n_out = {n_out}")
    return _size(structure, n_in, n_out, m)


def _too_big(size: FNNSize) -> str | None:
    if size.rules > MAX_RULES:
        return f"{size.rules} rules exceed MAX_RULES = {MAX_RULES}"
    if size.instructions > MAX_FNN_INSTRUCTIONS:
        return (f"an estimated {size.instructions} instructions exceed MAX_FNN_INSTRUCTIONS = "
                f"{MAX_FNN_INSTRUCTIONS}")
    return None


def _alternatives(size: FNNSize) -> str:
    alts = []
    k = size.n_in // size.n_out if size.n_in % size.n_out == 0 else None
    if size.structure != "per_joint" and k is not None:
        pj = _size("per_joint", size.n_in, size.n_out, size.m)
        alts.append(f"structure='per_joint' (one FNN per output, {pj.rules} rules, ~{pj.instructions} "
                    f"instructions)")
    if size.structure != "paper":
        pp = _size("paper", size.n_in, size.n_out, size.m)
        alts.append(f"structure='paper' ({pp.rules} rules, ~{pp.instructions} instructions)")
    fits = [mm for mm in range(size.m - 1, 0, -1) if _too_big(_size(size.structure, size.n_in, size.n_out, mm))
            is None]
    if fits:
        alts.append(f"a smaller m (m = {fits[0]} gives {_rule_count(size.structure, size.n_in, size.n_out, fits[0])}"
                    f" rules)")
    if not alts:
        return "fewer inputs or outputs"
    return alts[0] if len(alts) == 1 else ", ".join(alts[:-1]) + " or " + alts[-1]


@dataclass(frozen=True)
class FNNConfig:
    """Shape of the FNN of eqs. (6)-(9) (the adaptive parameters W, delta, rho are not part of it).

    The size is estimated (:func:`estimate_size`) and checked against :data:`MAX_RULES` and
    :data:`MAX_FNN_INSTRUCTIONS` before anything is built.

    Attributes
    ----------
    n_in : int
        Number of inputs ``x_i`` (Layer 1), >= 1; a multiple of ``n_out`` for ``"per_joint"``.
    n_out : int
        Number of outputs ``f_i`` (Layer 4), >= 1; the controller uses ``n_out = n`` joints.
    m : int
        Memberships per input (Layer 2), >= 1.
    structure : {"grid", "paper", "per_joint"}
        Rule structure (Layer 3), see the module docstring.
    rule_weights : nested tuple of float, shape (n_in, N), or None
        The fixed weights ``w_ji^k`` between the membership and the rule layer (eq. 7),
        dimensionless; None means all ones.

    Raises
    ------
    ConfigError
        Bad integers or structure, rule weights of the wrong shape, or a structure above
        ``MAX_RULES`` / ``MAX_FNN_INSTRUCTIONS`` (the message names the limit and the alternatives).
    """

    n_in: int
    n_out: int
    m: int
    structure: str = "grid"
    rule_weights: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "n_in", check_int("n_in", self.n_in, 1))
        object.__setattr__(self, "n_out", check_int("n_out", self.n_out, 1))
        object.__setattr__(self, "m", check_int("m", self.m, 1))
        size = estimate_size(self.n_in, self.n_out, self.m, self.structure)
        why = _too_big(size)
        if why is not None:
            shape = (f"m ** n_in = {self.m} ** {self.n_in}" if self.structure == "grid"
                     else f"m = {self.m} memberships on n_in = {self.n_in} inputs")
            raise ConfigError(f"structure: the {self.structure!r} FNN ({shape}, {self.n_out} outputs) is too big to "
                              f"generate: {why} (symbolic.control.fnn); use {_alternatives(size)}")
        n_rules = size.rules
        if self.rule_weights is not None:
            wr = check_finite("rule_weights", self.rule_weights, ConfigError)
            if wr.shape != (self.n_in, n_rules):
                raise ConfigError(f"rule_weights: expected shape ({self.n_in}, {n_rules}) (n_in, N), "
                                  f"got shape {wr.shape}")
            object.__setattr__(self, "rule_weights", tuple(tuple(map(float, row)) for row in wr))

    @property
    def N(self) -> int:
        """Number of rules."""
        return _rule_count(self.structure, self.n_in, self.n_out, self.m)

    @property
    def size(self) -> FNNSize:
        """The size estimate (:func:`estimate_size`)."""
        return _size(self.structure, self.n_in, self.n_out, self.m)

    @property
    def inputs_per_output(self) -> int:
        """``k = n_in / n_out`` inputs of each joint's FNN (``"per_joint"``); ``n_in`` otherwise."""
        return self.n_in // self.n_out if self.structure == "per_joint" else self.n_in

    @property
    def W_shape(self) -> tuple:
        """Shape of the output weights: ``(n_out, N)``, or ``(n_out, m)`` for ``"per_joint"``."""
        return (self.n_out, self.m) if self.structure == "per_joint" else (self.n_out, self.N)

    @cached_property
    def rule_indices(self) -> tuple:
        """``rule_indices[k][i]`` = the membership ``j_i(k)`` of input ``i`` that rule ``k`` uses
        (None: rule ``k`` does not use input ``i``, only with ``"per_joint"``)."""
        if self.structure == "grid":
            return tuple(itertools.product(range(self.m), repeat=self.n_in))
        if self.structure == "paper":
            return tuple((k,) * self.n_in for k in range(self.m))
        n = self.n_out
        return tuple(tuple(j if c % n == i else None for c in range(self.n_in))
                     for i in range(n) for j in range(self.m))

    def weights_array(self) -> np.ndarray:
        """The rule weights ``wr`` of eq. (7).

        Returns
        -------
        numpy.ndarray, shape (n_in, N)
            Dimensionless weights (ones when ``rule_weights`` is None).
        """
        if self.rule_weights is None:
            return np.ones((self.n_in, self.N))
        return np.array(self.rule_weights, dtype=float)

    def check_parameters(self, W=None, delta=None, rho=None) -> None:
        """Raise ConfigError unless the given numeric parameters have this FNN's shapes.

        Parameters
        ----------
        W : array_like, shape ``W_shape``, optional
            Output weights [units of the output].
        delta, rho : array_like, shape (n_in, m), optional
            Centres and widths [units of the input]; widths must be non-zero.

        Raises
        ------
        ConfigError
            Non-numeric or non-finite entries, wrong shapes, a zero width.
        """
        for pname, value, shape in (("W", W, self.W_shape), ("delta", delta, (self.n_in, self.m)),
                                    ("rho", rho, (self.n_in, self.m))):
            if value is None:
                continue
            arr = check_finite(pname, value, ConfigError)
            if arr.shape != shape:
                raise ConfigError(f"{pname}: expected shape {shape}, got shape {arr.shape}")
        if rho is not None and not np.all(np.asarray(rho, float) != 0):
            raise ConfigError(f"rho: expected non-zero widths, got {np.asarray(rho).tolist()}")


def _check_sx(name: str, value, shape) -> None:
    if tuple(value.shape) != tuple(shape):
        raise ConfigError(f"{name}: expected shape {tuple(shape)}, got shape {tuple(value.shape)}")


def membership_expr(config: FNNConfig, x, delta, rho) -> ca.SX:
    """Layer 2, eq. (6): ``mu[i, j] = exp(-(x_i - delta[i, j])^2 / rho[i, j]^2)``.

    Parameters
    ----------
    config : FNNConfig
        The FNN's structure (inputs, memberships, rules).
    x : casadi.SX, shape (n_in, 1)
        The FNN input [its signals' units].
    delta, rho : casadi.SX, shape (n_in, m)
        Centres and widths (in the units of the corresponding input).

    Returns
    -------
    casadi.SX, shape (n_in, m)
        Membership values in (0, 1].

    Raises
    ------
    ConfigError
        Wrong shapes.
    """
    _check_sx("x", x, (config.n_in, 1))
    _check_sx("delta", delta, (config.n_in, config.m))
    _check_sx("rho", rho, (config.n_in, config.m))
    xm = ca.repmat(x, 1, config.m)
    return ca.exp(-((xm - delta) ** 2) / (rho ** 2))


def rules_expr(config: FNNConfig, mu) -> ca.SX:
    """Layer 3, eq. (7): ``r_k = prod_i wr[i, k] * mu[i, j_i(k)]``.

    Parameters
    ----------
    config : FNNConfig
        The FNN's structure (inputs, memberships, rules).
    mu : casadi.SX, shape (n_in, m)
        The memberships of :func:`membership_expr`, in [0, 1].

    Returns
    -------
    casadi.SX, shape (N, 1)
        The rule firing strengths ``r``.

    Raises
    ------
    ConfigError
        ``mu`` has the wrong shape.
    """
    _check_sx("mu", mu, (config.n_in, config.m))
    wr = config.weights_array()
    rows = []
    for k, idx in enumerate(config.rule_indices):
        rk = None
        for i, j in enumerate(idx):
            if j is None:           # "per_joint": input i belongs to another joint's FNN
                continue
            term = mu[i, j] if wr[i, k] == 1.0 else float(wr[i, k]) * mu[i, j]
            rk = term if rk is None else rk * term
        rows.append(rk)
    return ca.vertcat(*rows)


def output_expr(W, r, config: FNNConfig | None = None) -> ca.SX:
    """Layer 4, eqs. (8)-(9): ``f = W r`` (``"per_joint"``: ``f_i = sum_j W[i, j] r[i m + j]``).

    Parameters
    ----------
    W : casadi.SX, shape (n_out, N), or (n_out, m) for ``"per_joint"``
        Output weights [units of the output].
    r : casadi.SX, shape (N, 1)
        Rule activations (dimensionless).
    config : FNNConfig, optional
        Needed for ``"per_joint"``; None (or another structure) means the full product ``W r``.

    Returns
    -------
    casadi.SX, shape (n_out, 1)
        The FNN output ``f`` (in the units of ``W``, [N m] in the controller).

    Raises
    ------
    ConfigError
        ``W`` and ``r`` do not fit.
    """
    if config is not None and config.structure == "per_joint":
        if tuple(W.shape) != config.W_shape or tuple(r.shape) != (config.N, 1):
            raise ConfigError(f"W: expected shape {config.W_shape} with r of shape ({config.N}, 1) (per_joint), "
                              f"got W {tuple(W.shape)} and r {tuple(r.shape)}")
        return ca.sum2(W * rule_matrix(config, r))
    if W.shape[1] != r.shape[0] or r.shape[1] != 1:
        raise ConfigError(f"W: expected shape (n_out, {r.shape[0]}) to multiply r of shape {r.shape}, "
                          f"got shape {W.shape}")
    return ca.mtimes(W, r)


def rule_matrix(config: FNNConfig, r) -> ca.SX:
    """The rules each output sees, as a matrix of the shape of ``W``: ``f_i = sum_k W[i, k] R[i, k]``.

    ``R[i, :] = r^T`` for ``"grid"`` and ``"paper"`` (every output sees every rule);
    ``R[i, j] = r[i m + j]`` for ``"per_joint"``.  The gradient of ``s^T f`` with respect to ``W``
    is ``diag(s) R``, which the adaptive law (22) uses.

    Parameters
    ----------
    config : FNNConfig
        The FNN's structure (inputs, memberships, rules).
    r : casadi.SX, shape (N, 1)
        The rule firing strengths of :func:`rules_expr`.

    Returns
    -------
    casadi.SX, shape ``config.W_shape``
        ``R`` with ``f_i = sum_k W[i, k] R[i, k]``.

    Raises
    ------
    ConfigError
        ``r`` has the wrong shape.
    """
    _check_sx("r", r, (config.N, 1))
    if config.structure == "per_joint":
        return ca.reshape(r, config.m, config.n_out).T
    return ca.repmat(r.T, config.n_out, 1)


@dataclass(frozen=True, eq=False)
class FNNFunctions:
    """The named Functions of one FNN.

    Attributes
    ----------
    config : FNNConfig
    mu : casadi.Function
        ``<name>_fnn_mu(x, delta, rho) -> mu`` (n_in, m), eq. (6).
    r : casadi.Function
        ``<name>_fnn_r(x, delta, rho) -> r`` (N, 1), eq. (7).
    f : casadi.Function
        ``<name>_fnn_f(x, W, delta, rho) -> f`` (n_out, 1), eqs. (8)-(9); ``W`` of shape
        ``config.W_shape``.
    """

    config: FNNConfig
    mu: ca.Function
    r: ca.Function
    f: ca.Function


def fnn_functions(config: FNNConfig, name: str = "fnn") -> FNNFunctions:
    """Build the membership, rule and output Functions of the FNN (eqs. 6-9).

    Parameters
    ----------
    config : FNNConfig
        The FNN's structure (inputs, memberships, rules).
    name : str
        C-identifier prefix; the Functions are ``<name>_fnn_mu``, ``<name>_fnn_r``, ``<name>_fnn_f``.

    Returns
    -------
    FNNFunctions
        The three Functions ``<name>_fnn_mu`` (6), ``<name>_fnn_r`` (7) and ``<name>_fnn_f`` (8)-(9).

    Raises
    ------
    ConfigError
        ``name`` is not a C identifier or ``config`` is not an FNNConfig.
    """
    check_instance("config", config, FNNConfig, what="an FNNConfig")
    check_c_name("name", name, ConfigError)
    x = ca.SX.sym("x", config.n_in)
    W = ca.SX.sym("W", *config.W_shape)
    delta = ca.SX.sym("delta", config.n_in, config.m)
    rho = ca.SX.sym("rho", config.n_in, config.m)
    mu = membership_expr(config, x, delta, rho)
    r = rules_expr(config, mu)
    f = output_expr(W, r, config)
    return FNNFunctions(
        config=config,
        mu=ca.Function(f"{name}_fnn_mu", [x, delta, rho], [mu], ["x", "delta", "rho"], ["mu"]),
        r=ca.Function(f"{name}_fnn_r", [x, delta, rho], [r], ["x", "delta", "rho"], ["r"]),
        f=ca.Function(f"{name}_fnn_f", [x, W, delta, rho], [f], ["x", "W", "delta", "rho"], ["f"]),
    )


def evenly_spaced_centres(lo, hi, m: int, n_in: int | None = None) -> np.ndarray:
    """Initial centres ``delta``: ``m`` points evenly spaced over ``[lo_i, hi_i]`` for every input.

    Parameters
    ----------
    lo, hi : float or sequence of float, shape (n_in,)
        Range of each input (same units as the input); ``lo < hi`` when ``m > 1``.
    m : int
        Memberships per input, >= 1 (``m = 1`` puts the single centre at the mid-point).
    n_in : int, optional
        Number of inputs when ``lo`` and ``hi`` are scalars (default 1).

    Returns
    -------
    numpy.ndarray, shape (n_in, m)
        The centres, row i evenly spaced from ``lo_i`` to ``hi_i`` (the middle for m = 1).

    Raises
    ------
    ConfigError
        Non-finite bounds, ``lo >= hi``, mismatched lengths, bad ``m`` or ``n_in``.
    """
    m = check_int("m", m, 1)
    lo_a = np.atleast_1d(check_finite("lo", lo, ConfigError)).astype(float)
    hi_a = np.atleast_1d(check_finite("hi", hi, ConfigError)).astype(float)
    if lo_a.ndim != 1:
        raise ConfigError(f"lo: expected a scalar or a 1-D sequence, got shape {np.shape(lo)}")
    if hi_a.ndim != 1 or (lo_a.size > 1 and hi_a.size not in (1, lo_a.size)):
        raise ConfigError(f"hi: expected a scalar or shape ({lo_a.size},) like lo, got shape {np.shape(hi)}")
    k = max(lo_a.size, hi_a.size)
    if n_in is not None:
        n_in = check_int("n_in", n_in, 1)
        if k not in (1, n_in):
            raise ConfigError(f"n_in: expected {k} to match the length of lo/hi, got {n_in}")
        k = n_in
    lo_a = np.broadcast_to(lo_a, (k,))
    hi_a = np.broadcast_to(hi_a, (k,))
    if m > 1 and not np.all(lo_a < hi_a):
        raise ConfigError(f"hi: expected hi > lo for every input, got lo={lo_a.tolist()}, hi={hi_a.tolist()}")
    if m == 1:
        return ((lo_a + hi_a) / 2.0)[:, None].copy()
    return np.stack([np.linspace(a, b, m) for a, b in zip(lo_a, hi_a)])


def widths_for_overlap(centres, overlap: float = 0.5) -> np.ndarray:
    """Initial widths ``rho`` such that neighbouring memberships cross at the level ``overlap``.

    For centres ``d`` apart, ``exp(-(d/2)^2 / rho^2) = overlap`` gives
    ``rho = (d / 2) / sqrt(-ln(overlap))``; each membership takes the mean spacing of its input.

    Parameters
    ----------
    centres : array_like, shape (n_in, m), m >= 2, strictly increasing along each row
        The membership centres (:func:`evenly_spaced_centres`).
    overlap : float
        Membership value at the mid-point between two neighbouring centres, in (0, 1).

    Returns
    -------
    numpy.ndarray, shape (n_in, m)
        The widths ``rho`` [the centres' units], > 0.

    Raises
    ------
    ConfigError
        ``m < 2``, centres not increasing, or ``overlap`` outside (0, 1).
    """
    c = check_finite("centres", centres, ConfigError)
    if c.ndim != 2 or c.shape[1] < 2:
        raise ConfigError(f"centres: expected shape (n_in, m) with m >= 2, got shape {c.shape}")
    if not np.all(np.diff(c, axis=1) > 0):
        raise ConfigError(f"centres: expected strictly increasing centres along each row, got {c.tolist()}")
    ov = check_scalar("overlap", overlap, ConfigError, "positive")
    if not ov < 1.0:
        raise ConfigError(f"overlap: expected a value in (0, 1), got {overlap!r}")
    spacing = (c[:, -1] - c[:, 0]) / (c.shape[1] - 1)
    rho = (spacing / 2.0) / math.sqrt(-math.log(ov))
    return np.repeat(rho[:, None], c.shape[1], axis=1)
