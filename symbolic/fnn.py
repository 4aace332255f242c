"""The four-layer fuzzy neural network (FNN) of Section III.A, eqs. (6)-(9), in CasADi SX.

Layers
------
1. input ``x`` of length ``n_in`` (passed through);
2. memberships (6): ``mu[i, j] = exp(-(x_i - delta[i, j])^2 / rho[i, j]^2)``, ``delta`` and ``rho``
   of shape ``(n_in, m)``;
3. rules (7): ``r_k = prod_i wr[i, k] * mu[i, j_i(k)]``, ``k = 0..N-1``, with the rule weights
   ``wr`` (shape ``(n_in, N)``) fixed at build time (default 1);
4. output (8)-(9): ``f = W r``, ``W`` of shape ``(n_out, N)``.

Two rule structures (the paper's Fig. 1 does not say which membership of each input a rule
uses; eq. (7) only says "product over the inputs"):

* ``"grid"``: one rule per combination of memberships, ``N = m ** n_in``; rule ``k`` is the
  ``k``-th multi-index ``(j_1, ..., j_nin)`` of ``itertools.product(range(m), repeat=n_in)``
  (the first input varies slowest);
* ``"paper"``: one membership per rule, ``N = m``; rule ``k`` uses membership ``j_i = k`` of every
  input (the "one node per rule, fed by the k-th node of every input" reading of Fig. 1).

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

from .errors import ConfigError, check_c_name, check_choice, check_finite, check_int, check_scalar

__all__ = [
    "STRUCTURES",
    "MAX_RULES",
    "FNNConfig",
    "FNNFunctions",
    "membership_expr",
    "rules_expr",
    "output_expr",
    "fnn_functions",
    "evenly_spaced_centres",
    "widths_for_overlap",
]

STRUCTURES = ("grid", "paper")
#: Largest rule count accepted (a grid grows as m ** n_in; 625 rules already give a 14k-line C file).
MAX_RULES = 20000


@dataclass(frozen=True)
class FNNConfig:
    """Shape of the FNN of eqs. (6)-(9) (the adaptive parameters W, delta, rho are not part of it).

    Attributes
    ----------
    n_in : int
        Number of inputs ``x_i`` (Layer 1), >= 1.
    n_out : int
        Number of outputs ``f_i`` (Layer 4), >= 1; the controller uses ``n_out = n`` joints.
    m : int
        Memberships per input (Layer 2), >= 1.
    structure : {"grid", "paper"}
        Rule structure (Layer 3), see the module docstring.
    rule_weights : nested tuple of float, shape (n_in, N), or None
        The fixed weights ``w_ji^k`` between the membership and the rule layer (eq. 7),
        dimensionless; None means all ones.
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
        check_choice("structure", self.structure, STRUCTURES, ConfigError)
        n_rules = self.m ** self.n_in if self.structure == "grid" else self.m
        if n_rules > MAX_RULES:
            raise ConfigError(f"m: a grid of m ** n_in = {self.m} ** {self.n_in} = {n_rules} rules exceeds "
                              f"MAX_RULES = {MAX_RULES}; use fewer memberships or the 'paper' structure")
        if self.rule_weights is not None:
            wr = check_finite("rule_weights", self.rule_weights, ConfigError)
            if wr.shape != (self.n_in, n_rules):
                raise ConfigError(f"rule_weights: expected shape ({self.n_in}, {n_rules}) (n_in, N), "
                                  f"got shape {wr.shape}")
            object.__setattr__(self, "rule_weights", tuple(tuple(map(float, row)) for row in wr))

    @property
    def N(self) -> int:
        """Number of rules."""
        return self.m ** self.n_in if self.structure == "grid" else self.m

    @cached_property
    def rule_indices(self) -> tuple:
        """``rule_indices[k][i]`` = the membership ``j_i(k)`` of input ``i`` that rule ``k`` uses."""
        if self.structure == "grid":
            return tuple(itertools.product(range(self.m), repeat=self.n_in))
        return tuple((k,) * self.n_in for k in range(self.m))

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
        W : array_like, shape (n_out, N), optional
            Output weights [units of the output].
        delta, rho : array_like, shape (n_in, m), optional
            Centres and widths [units of the input]; widths must be non-zero.

        Raises
        ------
        ConfigError
            Non-numeric or non-finite entries, wrong shapes, a zero width.
        """
        for pname, value, shape in (("W", W, (self.n_out, self.N)), ("delta", delta, (self.n_in, self.m)),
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
    x : casadi.SX, shape (n_in, 1)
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
    mu : casadi.SX, shape (n_in, m)

    Returns
    -------
    casadi.SX, shape (N, 1)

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
            term = mu[i, j] if wr[i, k] == 1.0 else float(wr[i, k]) * mu[i, j]
            rk = term if rk is None else rk * term
        rows.append(rk)
    return ca.vertcat(*rows)


def output_expr(W, r) -> ca.SX:
    """Layer 4, eqs. (8)-(9): ``f = W r``.

    Parameters
    ----------
    W : casadi.SX, shape (n_out, N)
        Output weights [units of the output].
    r : casadi.SX, shape (N, 1)
        Rule activations (dimensionless).

    Returns
    -------
    casadi.SX, shape (n_out, 1)

    Raises
    ------
    ConfigError
        ``W`` and ``r`` do not multiply.
    """
    if W.shape[1] != r.shape[0] or r.shape[1] != 1:
        raise ConfigError(f"W: expected shape (n_out, {r.shape[0]}) to multiply r of shape {r.shape}, "
                          f"got shape {W.shape}")
    return ca.mtimes(W, r)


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
        ``<name>_fnn_f(x, W, delta, rho) -> f`` (n_out, 1), eqs. (8)-(9).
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
    name : str
        C-identifier prefix; the Functions are ``<name>_fnn_mu``, ``<name>_fnn_r``, ``<name>_fnn_f``.

    Returns
    -------
    FNNFunctions

    Raises
    ------
    ConfigError
        ``name`` is not a C identifier or ``config`` is not an FNNConfig.
    """
    if not isinstance(config, FNNConfig):
        raise ConfigError(f"config: expected an FNNConfig, got {type(config).__name__}")
    check_c_name("name", name, ConfigError)
    x = ca.SX.sym("x", config.n_in)
    W = ca.SX.sym("W", config.n_out, config.N)
    delta = ca.SX.sym("delta", config.n_in, config.m)
    rho = ca.SX.sym("rho", config.n_in, config.m)
    mu = membership_expr(config, x, delta, rho)
    r = rules_expr(config, mu)
    f = output_expr(W, r)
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
    overlap : float
        Membership value at the mid-point between two neighbouring centres, in (0, 1).

    Returns
    -------
    numpy.ndarray, shape (n_in, m)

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
