"""Mutation suite: every check of symbolic/verify can fail (issue 21, part 1).

For each check (model properties P1-P4, printed vs derived, each step and final claim of the
paper's chain, of the ``full`` chain and of the chain of a built controller) at least one
mutation of the model, the gains, the controller or the proof's step as written must change its
verdict ("kill" it).  A check that survives every mutation fails the suite.  ``pytest -s`` prints
the table check -> mutations that kill it (``MUTATION_TABLE=path`` also writes it).

A mutation is applied by building a mutated model or gains, or by monkeypatching one function of
the derivation / the controller (the law as the toolkit writes it), never the checker's test
(``identity_holds``, ``is_zero``, the search).  For the paper's misprints (``printed_eq:*``, which
do not hold) the mutation is the corrected paper (printed := derived): the verdict must flip.

Sizes are the small ones of the paper's proof (2 joints, N = 3) and short searches (100 samples);
the mutations of the symbolic steps run the steps only (no search).
"""
from __future__ import annotations

import dataclasses
import math
import os
from contextlib import ExitStack
from unittest import mock

import casadi as ca
import pytest

from fnnsmc_cg import scenarios
from fnnsmc_cg.presets import paper_fnnsmc_gains, paper_fnnsmc_network
from symbolic.control import fnnsmc as fnnsmc_mod
from symbolic.errors import ConfigError
from symbolic.model import robot
from symbolic.model.robot import RobotModel
from symbolic.verify import chain as chain_mod
from symbolic.verify import lyapunov as L
from symbolic.verify import lyapunov_common as common
from symbolic.verify import lyapunov_derivation as D
from symbolic.verify import lyapunov_full as F
from symbolic.verify.counterexample import LyapunovBounds
from symbolic.verify.properties import check_disturbance, check_model, compare_printed

pytestmark = pytest.mark.slow

SEARCH = 100          # random samples per search
MODEL_SAMPLES = 256   # samples of the sampled model checks


# ---------------------------------------------------------------------------------------------
# mutated models and patches

def _arm(M=None, C=None, G=None, *, name="mutant") -> RobotModel:
    a = robot.paper_arm(friction="none")
    return RobotModel.from_expressions(a.q, a.qdot, a.M_expr if M is None else M(a),
                                       a.C_expr if C is None else C(a), a.G_expr if G is None else G(a), name=name)


def _skew_broken(a):
    return a.C_expr + ca.diag(a.qdot)          # Mdot - 2C no longer skew


def _patches(*items):
    """A context manager applying ``(module, name, replacement)`` patches."""
    def enter():
        stack = ExitStack()
        for mod, name, new in items:
            stack.enter_context(mock.patch.object(mod, name, new))
        return stack
    return enter


def _flip_delta(laws_fn):
    def laws(*args, **kwargs):
        out = dict(laws_fn(*args, **kwargs))
        out["delta"] = -out["delta"]
        return out
    return laws


_orig = {"law_17": common.law_17, "plant_level": common.plant_level, "V": D._lyapunov_function,
         "closed_loop_rhs": D.closed_loop_rhs, "laws": D.adaptive_laws, "joint_laws": D.joint_adaptive_laws,
         "robust_term": D.robust_term, "lumped_f": common.lumped_f, "square": common.square_completion,
         "lagrange": common.lagrange, "misprint": L._misprint, "symbols": L.lyapunov_symbols,
         "update": fnnsmc_mod.fnnsmc_update_expr, "torque": F.fnnsmc_torque_expr,
         "trace_items": common.trace_bound_items, "eta": D.eta_expr, "grad": D.fnn_gradient,
         "L_exact": L._exact, "L_exact_all": L._exact_all, "F_exact": F._exact, "F_exact_all": F._exact_all}


def _kp_flipped(sym, s, compensation):
    return _orig["law_17"](sym, s, compensation) - 2 * ca.mtimes(sym.Kp, s)


def _s_flipped(sym):
    p = dict(_orig["plant_level"](sym))
    p["s"] = p["edot"] - ca.mtimes(sym.Lambda, p["e"])
    return p


def _V_no_half(gains):
    sym = gains.base
    return _orig["V"](gains) + 0.5 * ca.mtimes([sym.s.T, sym.M, sym.s])


def _de_flipped(sym, tau_s=None):
    return _orig["closed_loop_rhs"](sym, tau_s) - 2 * sym.De


def _printed_corrected(sym, variant="corrected"):
    return _orig["robust_term"](sym, "corrected" if variant == "printed" else variant)


def _lumped_f_short(sym):
    return _orig["lumped_f"](sym) - ca.mtimes(ca.mtimes(sym.C, sym.Lambda), sym.q_des)


def _square_off(x, a):
    return _orig["square"](x, a) + 1e-3 * x


def _lagrange_off(a, b):
    return _orig["lagrange"](a, b) + 1e-3 * ca.dot(ca.vec(a), ca.vec(a))


def _trace_items_off(xt, xs, t, ns, alpha):
    items = _orig["trace_items"](xt, xs, t, ns, alpha)
    return items[:-1] + [(items[-1][0] + 1e-3 * t, items[-1][1])]


def _grad_flipped(sym):
    return -_orig["grad"](sym)


def _integral_doubled(sym, tau_s=None):
    return _orig["closed_loop_rhs"](sym, tau_s) - ca.mtimes(sym.P, sym.sigma)


def _square_rules(*args, **kwargs):
    return _orig["symbols"](n=2, n_rules=2)


#: Steps that are identities of the proof on free symbols, reading no model or gain: the mutation is the
#: step's claimed identity perturbed by 1e-3 times one of its symbols (the exact test must see it).
PURE_STEPS = ("lyapunov_step:skew_free", "lyapunov_step:s_unit", "lyapunov_full:step_row_norms",
              "lyapunov_full:step_robust_gains", "lyapunov_full:step_row_bounds")


def _perturb(expr):
    e = ca.SX(expr)
    v = ca.symvar(e)[0]
    return e + 1e-3 * v * ca.SX.ones(*e.shape)


def _exact_off(orig):
    def exact(name, expr, *args, **kwargs):
        return orig(name, _perturb(expr) if name in PURE_STEPS else expr, *args, **kwargs)
    return exact


def _exact_all_off(orig):
    def exact_all(name, items, *args, **kwargs):
        if name in PURE_STEPS:
            items = [(_perturb(items[0][0]), items[0][1]), *items[1:]]
        return orig(name, items, *args, **kwargs)
    return exact_all


def _eta_off(sym):
    return _orig["eta"](sym) * 0.5


def _misprint_fixed(name, residual, detail, figures=None, *, seed=0):
    return _orig["misprint"](name, 0 * ca.SX(residual), detail, figures, seed=seed)


def _one_r(*args, **kwargs):
    sym = _orig["symbols"](*args, **kwargs)
    return dataclasses.replace(sym, r_star=sym.r)


def _update_delta_flipped(*args, **kwargs):
    u = _orig["update"](*args, **kwargs)
    return dataclasses.replace(u, delta_dot=-u.delta_dot)


def _torque_nominal_off(*args, **kwargs):
    t = _orig["torque"](*args, **kwargs)
    return dataclasses.replace(t, nominal=t.nominal + 1e-3 * args[3])  # + 1e-3 qdot


# ---------------------------------------------------------------------------------------------
# the families: (baseline runner, [(label, runner or (patch, runner))])

def _model(model=None):
    return check_model(robot.paper_arm(friction="none") if model is None else model, MODEL_SAMPLES)


def _p4(f=None):
    f = scenarios.nominal().disturbance_function() if f is None else f
    return [check_disturbance(f, (0.0, 2 * math.pi), 2001)]


def _inf_disturbance():
    t = ca.SX.sym("t")
    return ca.Function("bad", [t], [ca.vertcat(ca.inf * ca.sin(t), 0)])


def _printed(entry=None):
    printed, derived = robot.paper_arm_printed(), robot.paper_arm()
    if entry is not None:
        kind, idx, fix = entry
        mats = {"M": printed.M_expr, "C": printed.C_expr, "G": printed.G_expr}
        mat = ca.SX(mats[kind])
        if fix:   # the entry fails: the corrected paper (printed := derived)
            dmat = {"M": derived.M_expr, "C": derived.C_expr, "G": derived.G_expr}[kind]
            dmat = ca.substitute(dmat, ca.vertcat(derived.q, derived.qdot), ca.vertcat(printed.q, printed.qdot))
            mat[idx] = dmat[idx]
        else:     # the entry holds: one printed entry changed
            mat[idx] = mat[idx] + 0.1
        mats[kind] = mat
        printed = RobotModel.from_expressions(printed.q, printed.qdot, mats["M"], mats["C"], mats["G"],
                                              name="paper_arm_printed", kind="printed")
    return compare_printed(printed, derived, MODEL_SAMPLES)


def _paper_chain(bounds=None):
    return L.lyapunov_checks(LyapunovBounds() if bounds is None else bounds, samples=SEARCH)


def _paper_steps():
    return L.lyapunov_steps(L.lyapunov_symbols())


def _full_chain(bounds=None, gains=None):
    gains = paper_fnnsmc_gains() if gains is None else gains
    if bounds is None:
        bounds = LyapunovBounds.from_gains(gains, switching_gain=None)
    return F.lyapunov_full_checks(bounds, SEARCH, gains=gains)


#: The controller of the built-chain family: the paper's gains with d_e = 0, xi_0 = 0.05 (Ks = 0.09 dominates).
CTRL_BOUNDS = {"d_e": 0.0, "xi_0": 0.05}


#: Small FNNs of the paper arm for the built-controller families (m = 2: N = 4 rules): per joint
#: (compensation "paper") and the grid (compensation "full").
NETWORKS = {"paper": paper_fnnsmc_network(m=2, structure="per_joint"), "full": paper_fnnsmc_network(m=2)}


def _ctrl_gains(compensation="paper", **kw):
    return paper_fnnsmc_gains(NETWORKS[compensation], **kw)


def _controller_chain(gains=None, model=None, compensation="paper", final_claims=True):
    gains = _ctrl_gains(compensation) if gains is None else gains
    model = robot.paper_arm(friction="none") if model is None else model
    return chain_mod.controller_chain_checks(gains, NETWORKS[compensation], model, compensation=compensation,
                                             nominal="matrix", samples=SEARCH, final_claims=final_claims,
                                             **CTRL_BOUNDS)


def _full_steps():
    gains = paper_fnnsmc_gains()
    jsym = D.joint_gain_symbols(D.lyapunov_symbols())
    return F.lyapunov_full_steps(jsym, gains=gains)


def _controller_steps(compensation="paper", gains=None):
    return _controller_chain(gains, compensation=compensation, final_claims=False)


def _gains(**kw):
    return paper_fnnsmc_gains(**kw)


def _refused(make):
    """A mutation that the gains' or the bounds' validation refuses: the pseudo-check ``validation``."""
    def run():
        try:
            make()
        except ConfigError:
            return [_Verdict("validation:refuses_bad_gains", False)]
        return [_Verdict("validation:refuses_bad_gains", True)]
    return run


@dataclasses.dataclass
class _Verdict:
    name: str
    holds: bool


g0 = paper_fnnsmc_gains()
ETA = LyapunovBounds.from_gains(g0).eta
P_LAWS = ((D, "adaptive_laws", _flip_delta(_orig["laws"])), (L, "adaptive_laws", _flip_delta(_orig["laws"])))
J_LAWS = ((D, "joint_adaptive_laws", _flip_delta(_orig["joint_laws"])),
          (F, "joint_adaptive_laws", _flip_delta(_orig["joint_laws"])),
          (chain_mod, "joint_adaptive_laws", _flip_delta(_orig["joint_laws"])))
COMMON = [
    ("Kp sign flipped in (17)", _patches((common, "law_17", _kp_flipped))),
    ("s = e' - Lambda e in (13)", _patches((common, "plant_level", _s_flipped))),
    ("V with s^T M s (no 1/2)", _patches((D, "_lyapunov_function", _V_no_half))),
    ("De sign flipped in the closed loop (21)", _patches((D, "closed_loop_rhs", _de_flipped))),
    ("lumped f without C Lambda q_d", _patches((common, "lumped_f", _lumped_f_short))),
    ("completion of squares off by 1e-3 x", _patches((common, "square_completion", _square_off),
                                                     (L.common, "square_completion", _square_off))),
    ("Lagrange identity off (Cauchy-Schwarz step)", _patches((common, "lagrange", _lagrange_off),
                                                             (L, "_lagrange", _lagrange_off))),
    ("trace split off by 1e-3 ||x~||", _patches((common, "trace_bound_items", _trace_items_off))),
    ("eta halved in the robust term", _patches((D, "eta_expr", _eta_off), (L, "eta_expr", _eta_off),
                                                (F, "eta_expr", _eta_off))),
    ("s r^T sign flipped in the W law (22)", _patches((D, "fnn_gradient", _grad_flipped))),
    ("integral term doubled in (21)", _patches((D, "closed_loop_rhs", _integral_doubled))),
    ("sign flipped in the joint delta law (22)", _patches(*J_LAWS)),
    ("the step's identity perturbed by 1e-3 (pure identities)",
     _patches((L, "_exact", _exact_off(_orig["L_exact"])), (L, "_exact_all", _exact_all_off(_orig["L_exact_all"])),
              (F, "_exact", _exact_off(_orig["F_exact"])), (F, "_exact_all", _exact_all_off(_orig["F_exact_all"])))),
]

FAMILIES = {
    "model": (_model, [
        ("M negated (not positive definite)", lambda: _model(_arm(M=lambda a: -a.M_expr))),
        ("C + diag(qdot) (Mdot - 2C not skew)", lambda: _model(_arm(C=_skew_broken))),
        ("C + I (C qdot not homogeneous in qdot)", lambda: _model(_arm(C=lambda a: a.C_expr + ca.SX.eye(2)))),
    ]),
    "P4": (_p4, [("De = inf sin t (unbounded)", lambda: _p4(_inf_disturbance()))]),
    "printed": (_printed, [(f"printed {k}{list(i)} {'corrected' if fix else 'changed by 0.1'}",
                            (lambda k=k, i=i, fix=fix: _printed((k, i, fix))))
                           for k, i, fix in [("M", (0, 0), False), ("M", (0, 1), False), ("M", (1, 0), False),
                                             ("M", (1, 1), False), ("C", (0, 0), False), ("C", (0, 1), False),
                                             ("C", (1, 0), False), ("C", (1, 1), False), ("G", (0, 0), True),
                                             ("G", (1, 0), False)]]),
    "paper_chain": (_paper_chain, [
        ("Ks = 0 (the gains')", lambda: _paper_chain(LyapunovBounds(switching_gain=0.0))),
        ("sign flipped in the delta law (22)", (_patches(*P_LAWS), _paper_steps)),
        ("printed robust term given the corrected sign", (_patches((D, "robust_term", _printed_corrected),
                                                                   (L, "robust_term", _printed_corrected)),
                                                          _paper_chain)),
        ("C + diag(qdot) on the paper arm", (_patches((L, "paper_arm", lambda: _arm(C=_skew_broken))), _paper_steps)),
        ("the paper corrected (printed := derived)", (_patches((L, "_misprint", _misprint_fixed)), _paper_steps)),
        ("one r for f* and f-hat (r* = r-hat)", (_patches((L, "lyapunov_symbols", _one_r)), _paper_steps)),
        ("the paper's Ks raised to 1.0", (_patches((L, "KS", (1.0, 1.0))), _paper_steps)),
        ("N = n = 2 rules (r s^T fits W)", (_patches((L, "lyapunov_symbols", _square_rules)), _paper_steps)),
        *[(label, (p, _paper_steps)) for label, p in COMMON],
    ]),
    "full_chain": (_full_chain, [
        ("Ks = 0 (the gains')", lambda: _full_chain(LyapunovBounds.from_gains(_gains(Ks=0.0)))),
        ("k_r = 0.99 max(gamma) eta", lambda: _full_chain(LyapunovBounds.from_gains(
            g0, switching_gain=None, robust_gain=0.99 * g0.gamma * ETA))),
        ("gamma = (1e-3, 1e-2), robust_gain=None", lambda: _full_chain(LyapunovBounds.from_gains(
            g0, switching_gain=None, gamma=(1e-3, 1e-2)))),
        ("the controller's full nominal torque off by 1e-3 qdot",
         (_patches((F, "fnnsmc_torque_expr", _torque_nominal_off)), _full_steps)),
        *[(label, (p, _full_steps)) for label, p in COMMON],
    ]),
    "controller_chain": (_controller_chain, [
        ("Ks = 0", lambda: _controller_chain(_ctrl_gains(Ks=0.0))),
        ("k_r = 0.99 max(gamma) eta", lambda: _controller_steps(gains=_ctrl_gains(robust_gain=0.99 * g0.gamma * ETA))),
        ("gamma = (1e-3, 1e-2), robust_gain=None", lambda: _controller_steps(gains=_ctrl_gains(gamma=(1e-3, 1e-2)))),
        ("C + diag(qdot) on the arm", lambda: _controller_chain(model=_arm(C=_skew_broken))),
        ("sign flipped in the controller's delta law",
         (_patches((chain_mod, "fnnsmc_update_expr", _update_delta_flipped)), _controller_steps)),
        ("Lambda = -1 (refused)", _refused(lambda: _gains(Lambda=-1.0))),
        ("Kp = 0 (refused)", _refused(lambda: LyapunovBounds.from_gains(g0, Kp=(0.0, 1.0)))),
        *[(label, (p, _controller_steps)) for label, p in COMMON],
    ]),
}
FAMILIES["controller_chain_full"] = (lambda: _controller_chain(compensation="full"), [
    ("Ks = 0", lambda: _controller_chain(_ctrl_gains("full", Ks=0.0), compensation="full")),
    ("C + diag(qdot) on the arm", lambda: _controller_chain(model=_arm(C=_skew_broken), compensation="full")),
    ("sign flipped in the controller's delta law",
     (_patches((chain_mod, "fnnsmc_update_expr", _update_delta_flipped)), lambda: _controller_steps("full"))),
    *[(label, (p, lambda: _controller_steps("full"))) for label, p in COMMON],
])


def _run(mutation):
    if callable(mutation):
        return mutation()
    enter, runner = mutation
    with enter():
        return runner()


def _verdicts(results) -> dict:
    return {r.name: bool(r.holds) for r in results}


_TABLE: dict = {}


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_check_is_killed_by_a_mutation(family):
    base_fn, mutations = FAMILIES[family]
    base = _verdicts(base_fn())
    base.setdefault("validation:refuses_bad_gains", True) if family == "controller_chain" else None
    killers = {name: [] for name in base}
    for label, mutation in mutations:
        try:
            got = _verdicts(_run(mutation))
        except ConfigError:
            continue                        # refused input is not a verdict (see the 'validation' row)
        for name, holds in got.items():
            if name in base and holds != base[name]:
                killers[name].append(label)
    _TABLE[family] = (base, killers)
    lines = [f"[{family}] check -> mutations that kill it"]
    for name, ks in killers.items():
        lines.append(f"  {name:48s} {'holds' if base[name] else 'fails'}  -> {'; '.join(ks) if ks else 'SURVIVES'}")
    text = "\n".join(lines)
    print(text)
    path = os.environ.get("MUTATION_TABLE")
    if path:
        with open(path, "a", encoding="utf-8") as fh:
            fh.write(text + "\n")
    survivors = [n for n, ks in killers.items() if not ks]
    assert not survivors, f"checks no mutation kills: {survivors}"
