"""The decision variables of ``fnnsmc-cg tune``: a compact, scaled set of a controller's run-time gains.

A candidate is a vector ``z`` of logarithms of scale factors of the tuned gains around the start
``p_start`` (the default rule's, :func:`fnnsmc_cg.presets.controller_for`, or a ``--params`` file):
``log p_e = log p_start,e + (A z)_e`` for every tuned entry ``e``.  Two structures
(``--variables``):

``joint`` (default)
    One scale per entry of a per-joint gain group (``s[Kp[2]]``) and one per scalar group
    (``s[Theta_w]``): ``A = I``.
``bandwidth``
    One *bandwidth scale* ``b_j`` per joint and one *group scale* ``r_g`` per group::

        p[g][j] = p_start[g][j] * b_j ** k_g * r_g        (a per-joint group, exponent k_g)
        p[g]    = p_start[g] * r_g                        (a scalar group)

    The exponents ``k_g`` (:data:`GROUP_EXPONENTS`) are how the rule's gains scale with the target
    bandwidth ``w`` (``Kp = m w^2`` and ``Kd = 2 m w`` for PID: 2 and 1; ``Lambda = w/2``, ``Kp = 2 m
    w``, ``P = m w^2``, ``Ks ~ m w`` for the FNN-SMC): ``b_j`` moves joint j's bandwidth with the
    ratios of the rule kept, ``r_g`` changes one ratio for every joint.  Fewer variables (n + groups),
    but it cannot move one gain of one joint alone.

Opt-in groups (:data:`OPTIONAL_GROUPS`): a group of the controller that is not tuned by default
(the FNN-SMC's adaptation rates ``Theta_delta``, ``Theta_rho``, the leakage ``gamma`` of (22), which
also sets the robust gain ``k_r = gamma eta`` of (20), the norm's regularisation ``eps``, and the
safety layer's ``e_max``, above which adaptation and the integral are held, its anti-windup bound
``sigma_max`` of the integral, and the projection radius ``alpha_w`` of ``W``, which also enters ``eta``
of (20) and so ``k_r``) becomes a decision
variable when ``--bound GROUP=LO:HI`` names it, within those bounds and the span.  ``e_max`` below
the initial error holds the learning through the first transient: on the paper arm, with the other
groups of the paper-target run, 0.437x -> 0.409x the preset's worst-joint RMS at the same per-joint
chattering.  On the paper arm they move little alone (nominal 10 s, the preset with ``Theta_delta`` or
``Theta_rho`` x100 or /100, ``gamma`` /1000 or ``eps`` x10 or x100: each joint's RMS within 3 %,
its chattering within 2 %), so the default keeps the smaller set.

Box bounds: ``|z| <= ln(span)`` (default :data:`SPAN`), intersected with the user's absolute bounds
of a group (``--bound Kp=LO:HI``) and the controller's own valid ranges.  Groups whose start is 0
(the rule's CT ``Ki = 0``) or that are not gains (``Ts``, the safety limits, the FNN's centres)
are not tuned.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from symbolic.errors import ConfigError

__all__ = ["GROUP_EXPONENTS", "OPTIONAL_GROUPS", "SPAN", "STRUCTURES", "Variables", "parse_bound", "make_variables"]

#: Controller kind -> {group: bandwidth exponent k_g}: the tuned groups and how they scale with w.
GROUP_EXPONENTS = {
    "fnnsmc": {"Lambda": 1, "Kp": 1, "P": 2, "Ks": 1, "Theta_w": 0},
    "smc": {"Lambda": 1, "Kp": 1, "P": 2, "Ks": 1},
    "ct": {"Kp": 2, "Kd": 1, "Ki": 3},
    "pid": {"Kp": 2, "Kd": 1, "Ki": 3},
}
#: Controller kind -> {group: exponent}: groups tuned only when a ``--bound GROUP=LO:HI`` names them.
#: ``gamma`` keeps the chain's ``k_r >= max(gamma) eta`` by construction when ``k_r = gamma eta`` (no
#: ``robust_gain``); with a ``robust_gain`` the ``lyapunov_kr`` constraint holds it.
OPTIONAL_GROUPS = {
    "fnnsmc": {"Theta_delta": 0, "Theta_rho": 0, "gamma": 0, "eps": 0, "e_max": 0, "phi": 0, "sigma_max": 0,
               "alpha_w": 0},
    "smc": {"gamma": 0, "eps": 0, "phi": 0},
}
#: Default half-width of the box of every scale: a factor [1/SPAN, SPAN] around the start (the rule
#: can be far off: on the Z1's wrist the sampled disk margin needs Kp x 30-100).
SPAN = 100.0
#: ``--variables``: one scale per gain entry, or per joint (a bandwidth) and per group.
STRUCTURES = ("joint", "bandwidth")


def parse_bound(text: str) -> tuple:
    """``"GROUP=LO:HI"`` -> ``(group, lo, hi)`` (absolute bounds of each entry of a group).

    Parameters
    ----------
    text : str
        As given to ``--bound``.

    Returns
    -------
    (str, float, float)
        The group and its bounds.

    Raises
    ------
    ConfigError
        Not ``NAME=LO:HI`` with finite numbers ``0 < LO <= HI`` (one line naming ``--bound``).
    """
    name, sep, rng = str(text).partition("=")
    lo_s, sep2, hi_s = rng.partition(":")
    try:
        if not (sep and sep2 and name.strip()):
            raise ValueError
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise ConfigError(f"--bound: expected GROUP=LO:HI (e.g. Kp=10:500), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ConfigError(f"--bound {text}: expected finite numbers 0 < LO <= HI, got LO = {lo:g}, HI = {hi:g}")
    return name.strip(), lo, hi


@dataclass(frozen=True, eq=False)
class Variables:
    """The map ``z -> params`` of one controller (see the module docstring).

    Attributes
    ----------
    names : tuple of str
        One per entry of ``z``: ``"b[j]"`` (joint j's bandwidth scale) and ``"r[<group>]"``.
    groups : tuple of str
        The tuned parameter groups, in the controller's order.
    exponents : dict of str to int
        ``k_g`` per tuned group.
    index : dict of str to numpy.ndarray
        Group -> its indices into the controller's parameter vector.
    p_start : numpy.ndarray, shape (n_params,)
        The parameters at ``z = 0``.
    lower, upper : numpy.ndarray, shape (n_z,)
        The box of ``z``.
    n : int
        Joints.
    """

    names: tuple
    groups: tuple
    exponents: dict
    index: dict
    p_start: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    n: int
    per_joint: dict = field(default_factory=dict)
    p_lo: np.ndarray | None = None
    p_hi: np.ndarray | None = None
    entries: np.ndarray | None = None
    A: np.ndarray | None = None
    structure: str = "joint"

    @property
    def size(self) -> int:
        """The number of decision variables ``n + len(groups)``."""
        return len(self.names)

    def params(self, z) -> np.ndarray:
        """The run-time parameter vector of the candidate ``z``.

        Parameters
        ----------
        z : array_like, shape (size,)
            Log scales (clipped to the box).

        Returns
        -------
        numpy.ndarray, shape (n_params,)
            The start with the tuned entries scaled.
        """
        z = np.clip(np.asarray(z, float), self.lower, self.upper)
        p = self.p_start.copy()
        p[self.entries] = self.p_start[self.entries] * np.exp(self.A @ z)
        if self.p_lo is not None:
            p = np.minimum(np.maximum(p, self.p_lo), self.p_hi)
        return p

    def params_symbolic(self, z, p_fixed):
        """:meth:`params` on a CasADi expression ``z`` (for the gradient method).

        Parameters
        ----------
        z : casadi.MX or casadi.SX, shape (size, 1)
            Symbolic log scales.
        p_fixed : numpy.ndarray, shape (n_params,)
            The entries not tuned (normally :attr:`p_start`).

        Returns
        -------
        casadi expression, shape (n_params, 1)
            The parameter vector as a function of ``z``.
        """
        import casadi as ca
        entries = [ca.DM(float(v)) for v in p_fixed]
        logs = ca.mtimes(ca.DM(self.A), z)
        for r, i in enumerate(self.entries):
            v = float(self.p_start[i]) * ca.exp(logs[r])
            if self.p_lo is not None and (math.isfinite(self.p_lo[i]) or math.isfinite(self.p_hi[i])):
                v = ca.fmin(ca.fmax(v, float(self.p_lo[i])), float(self.p_hi[i]))
            entries[int(i)] = v
        return ca.vertcat(*entries)

    def to_dict(self) -> dict:
        """Names, groups, exponents and the box (for the ``[tune]`` table).

        Returns
        -------
        dict
            ``structure``, ``variables``, ``groups``, ``exponents``, ``lower``, ``upper``.
        """
        return {"structure": self.structure, "variables": list(self.names), "groups": list(self.groups),
                "exponents": [int(self.exponents[g]) for g in self.groups],
                "lower": [float(v) for v in self.lower], "upper": [float(v) for v in self.upper]}


def make_variables(ctrl, p_start, *, span: float = SPAN, bounds=(), structure: str = "joint") -> Variables:
    """The decision variables of ``ctrl`` around ``p_start``.

    Parameters
    ----------
    ctrl : Controller
        Its ``kind`` selects :data:`GROUP_EXPONENTS` (another kind: every per-joint group with a
        positive start, exponent 0); ``param_names``, ``param_lo``/``param_hi`` the ranges.
    p_start : array_like, shape (n_params,)
        The parameters at ``z = 0``.
    span : float
        Every scale within ``[1/span, span]``, > 1.
    bounds : sequence of (str, float, float)
        Absolute bounds ``(group, lo, hi)`` of the entries of a tuned group (:func:`parse_bound`); a
        bound on a group of :data:`OPTIONAL_GROUPS` adds that group to the tuned ones.
    structure : {"joint", "bandwidth"}
        ``"joint"``: one log scale per entry of a per-joint group and per scalar group;
        ``"bandwidth"``: the compact form of the module docstring.

    Returns
    -------
    Variables
        The map ``z -> params`` and its box.

    Raises
    ------
    ConfigError
        ``span <= 1``, an unknown structure, a bound for a group that is not tuned, or bounds that
        leave no candidate (one line naming ``--bound`` and the group).
    """
    if not (isinstance(span, (int, float)) and math.isfinite(span) and span > 1):
        raise ConfigError(f"--span: expected a number > 1, got {span!r}")
    if structure not in STRUCTURES:
        raise ConfigError(f"--variables: expected one of {', '.join(STRUCTURES)}, got {structure!r}")
    p_start = np.asarray(ctrl.check_params(p_start), float)
    n = ctrl.n
    table = GROUP_EXPONENTS.get(ctrl.kind)
    index = {}
    for i, nm in enumerate(ctrl.param_names):
        index.setdefault(nm.split("[", 1)[0], []).append(i)
    if table is None:
        table = {g: 0 for g, idx in index.items() if len(idx) == n and g not in ("tau_max", "dtau_max", "e_max")}
    optional = OPTIONAL_GROUPS.get(ctrl.kind, {})
    asked = {g for g, _lo, _hi in bounds}
    table = {**table, **{g: k for g, k in optional.items() if g in asked and g not in table}}
    groups = tuple(g for g in index if g in table and np.all(p_start[index[g]] > 0)
                   and np.all(np.isfinite(p_start[index[g]])))
    if not groups:
        raise ConfigError(f"controller: {ctrl.name!r} has no positive run-time gains to tune")
    per_joint = {g: len(index[g]) == n and ctrl.param_names[index[g][0]] != g for g in groups}
    bmap = {}
    for g, lo, hi in bounds:
        if g not in groups:
            raise ConfigError(f"--bound {g}={lo:g}:{hi:g}: {g!r} is not a tuned group of {ctrl.name}; expected one of "
                              f"{', '.join(groups + tuple(k for k in optional if k in index and k not in groups))}")
        bmap[g] = (lo, hi)
    entries = [i for g in groups for i in index[g]]
    if structure == "joint":
        names = [f"s[{ctrl.param_names[i]}]" for i in entries]
        A = np.eye(len(entries))
    else:
        names = [f"b[{j}]" for j in range(n)] + [f"r[{g}]" for g in groups]
        A = np.zeros((len(entries), n + len(groups)))
        r = 0
        for g_i, g in enumerate(groups):
            for k, _i in enumerate(index[g]):
                if per_joint[g]:
                    A[r, k] = table[g]
                A[r, n + g_i] = 1.0
                r += 1
    L = math.log(span)
    lower = np.full(len(names), -L)
    upper = np.full(len(names), L)
    # the entries' own ranges and the user's bounds: the box of each variable that alone moves an
    # entry (every entry in "joint"; the group scale in "bandwidth", the joints' scales then move
    # within what is left, the bounds enforced by clipping)
    r = 0
    for g_i, g in enumerate(groups):
        idx = np.array(index[g])
        lo = np.maximum(ctrl.param_lo[idx], bmap.get(g, (0.0, math.inf))[0])
        hi = np.minimum(ctrl.param_hi[idx], bmap.get(g, (0.0, math.inf))[1])
        with np.errstate(divide="ignore"):
            zlo = np.log(np.maximum(lo, 1e-300) / p_start[idx])
            zhi = np.log(hi / p_start[idx])
        cols = range(r, r + len(idx)) if structure == "joint" else [n + g_i]
        if structure == "joint":
            lower[r:r + len(idx)] = np.maximum(lower[r:r + len(idx)], zlo)
            upper[r:r + len(idx)] = np.minimum(upper[r:r + len(idx)], zhi)
        else:
            lower[n + g_i] = max(lower[n + g_i], float(np.max(zlo)))
            upper[n + g_i] = min(upper[n + g_i], float(np.min(zhi)))
        if any(lower[c] > upper[c] for c in cols):
            where = f"--bound {g}={bmap[g][0]:g}:{bmap[g][1]:g}" if g in bmap else f"the range of {g}"
            raise ConfigError(f"{where}: leaves no candidate: the start has {g} = "
                              f"{np.round(p_start[idx], 6).tolist()}, a factor 1/{span:g}..{span:g} around it "
                              "does not reach the bounds for every entry")
        r += len(idx)
    p_lo = np.full(len(p_start), -math.inf)
    p_hi = np.full(len(p_start), math.inf)
    for g, (lo, hi) in bmap.items():
        p_lo[index[g]], p_hi[index[g]] = lo, hi
    return Variables(names=tuple(names), groups=groups, exponents={g: int(table[g]) for g in groups},
                     index={g: np.array(index[g]) for g in groups}, p_start=p_start, lower=lower, upper=upper,
                     n=n, per_joint=per_joint, p_lo=p_lo, p_hi=p_hi, entries=np.array(entries), A=A,
                     structure=structure)
