"""The Lyapunov chain of a built FNN-SMC on any arm (symbolic.verify.chain, issue 21 parts 1-2).

Every number is the gains' own (the Ks defect: Ks = 0 used to give 12 of 12 holding); the exact
steps hold on free symbols of the controller's sizes, per-joint FNN included; the final claims are
decided by the search on the real arm when a condition fails, and a counterexample found there is
re-evaluated by the margin Function at that point.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fnnsmc_cg import checks
from fnnsmc_cg.presets import paper_fnnsmc_gains, paper_fnnsmc_network
from symbolic.errors import ConfigError
from symbolic.model import robot
from symbolic.verify import chain as C
from symbolic.verify import counterexample as X
from symbolic.verify import lyapunov as L
from symbolic.verify import lyapunov_derivation as D
from symbolic.verify import lyapunov_full as F

STEPS = ["step_derivative_24", "step_vdot_25", "step_adaptive_laws", "step_row_bounds", "step_row_norms",
         "step_robust_gains"]


# ---------------------------------------------------------------------------------------------
# the defect: the full chain with Ks = 0

@pytest.mark.slow
def test_full_chain_with_Ks_zero_fails_now():
    """Issue 21: Ks = (0, 0) gave all 12 results holding, final_claim "exact"."""
    gains = dataclasses.replace(paper_fnnsmc_gains(), Ks=(0.0, 0.0))
    b = L.LyapunovBounds.from_gains(gains)
    assert b.Ks == (0.0, 0.0) and not b.Ks_condition and b.Ks_required == pytest.approx(b.d_e + b.xi_0)
    res = {r.name: r for r in L.lyapunov_full_checks(b, samples=200, gains=gains)}
    assert not res["lyapunov_full:gain_condition"].holds
    for name in ("lyapunov_full:final_claim", "lyapunov_full:final_claim_eps"):
        r = res[name]
        assert not r.holds and r.method == "sampled" and r.counterexample is not None
        # the counterexample is a point of the bounded sets where the margin exceeds the allowance
        assert r.counterexample["margin_Vdot_plus_sT_Kp_s"] > X.CEX_MARGIN
    # the proof under its hypothesis Ks = d_e + xi_0 (what the paper reproduction checks) still holds
    theorem = L.LyapunovBounds.from_gains(gains, switching_gain=None)
    assert L.check_full_final_claim("corrected", theorem, 200).holds


def test_bounds_read_Ks_and_the_switching_function():
    g = paper_fnnsmc_gains(sgn="sat", phi=0.05, Ks=(0.5, 0.7))
    b = L.LyapunovBounds.from_gains(g)
    assert b.switching_gain == (0.5, 0.7) and b.sgn == "sat" and b.phi == 0.05
    np.testing.assert_allclose(b.boundary_layer_allowance, (0.5 + 0.7) * 0.05 / 4, rtol=1e-15)
    assert b.to_dict()["Ks"] == [0.5, 0.7] and b.to_dict()["sgn"] == "sat"
    assert b.per_joint_fields == ["switching_gain"]          # the paper's scalar chain refuses unequal Ks
    t = L.LyapunovBounds.from_gains(paper_fnnsmc_gains(sgn="tanh", phi=0.1))
    np.testing.assert_allclose(t.boundary_layer_allowance, 0.18 * 0.1 * X.TANH_LAYER, rtol=1e-12)
    x = np.linspace(0, 5, 200001)
    assert np.max(x * (1 - np.tanh(x))) <= X.TANH_LAYER <= np.max(x * (1 - np.tanh(x))) + 1e-8   # grid 2.5e-5
    with pytest.raises(ConfigError, match="switching_gain: expected a scalar or 2 entries"):
        L.LyapunovBounds(switching_gain=(1.0, 2.0, 3.0))
    with pytest.raises(ConfigError, match="switching_gain: expected"):
        L.LyapunovBounds(switching_gain=-1.0)
    with pytest.raises(ConfigError, match="phi: expected a boundary layer exactly when sgn is not 'sign'"):
        L.LyapunovBounds(sgn="sat")
    with pytest.raises(ConfigError, match="sgn: expected one of sign, sat, tanh"):
        L.LyapunovBounds(sgn="relay")


@pytest.mark.slow
def test_paper_chain_with_the_gains_Ks_is_decided_by_search():
    own = L.LyapunovBounds.from_gains(paper_fnnsmc_gains())
    r = L.check_final_claim("corrected", own, 200)
    assert not r.holds and r.method == "sampled" and r.figures["Ks_min"] == 0.09
    ok = L.LyapunovBounds.from_gains(paper_fnnsmc_gains(Ks=1.0))
    r = L.check_final_claim("corrected", ok, 200)
    assert r.holds and r.method == "exact"


# ---------------------------------------------------------------------------------------------
# the per-joint FNN in the derivation

def test_per_joint_symbols_and_steps_hold_exactly():
    sym = D.lyapunov_symbols(3, 6, 3, 2, "per_joint")
    assert sym.shapes["W"] == (3, 2) and sym.r.shape == (3, 2) and set(sym.hat) == {"W", "delta", "rho"}
    jsym = D.joint_gain_symbols(sym)
    out = F.check_full_error_dynamics(sym)
    out += [st(jsym) for st in (F.check_joint_derivative, F.check_joint_vdot, F.check_joint_adaptive_laws,
                                F.check_row_bounds, F.check_row_norms, F.check_joint_robust_gains)]
    assert all(r.holds for r in out), [r.name for r in out if not r.holds]
    assert F.joint_chain_holds(jsym, "corrected") and F.joint_chain_holds(jsym, "eps")
    with pytest.raises(ConfigError, match="n_rules: expected n \\* n_mf = 6 rules for structure='per_joint'"):
        D.lyapunov_symbols(3, 5, 3, 2, "per_joint")
    with pytest.raises(ConfigError, match="structure: expected one of grid, per_joint"):
        D.lyapunov_symbols(structure="paper")


# ---------------------------------------------------------------------------------------------
# the chain of a built controller

@pytest.mark.slow
@pytest.mark.parametrize("structure,compensation", [("per_joint", "paper"), ("grid", "full")])
def test_controller_chain_on_the_paper_arm(structure, compensation):
    net = paper_fnnsmc_network(m=2, structure=structure)
    gains = paper_fnnsmc_gains(net)
    arm = robot.paper_arm(friction="none")
    res = C.controller_chain_checks(gains, net, arm, compensation=compensation, nominal="matrix", d_e=0.0, xi_0=0.05,
                                    samples=200)
    prefix = f"lyapunov_{compensation}:"
    names = [r.name for r in res]
    assert all(n.startswith(prefix) for n in names)
    assert [prefix + s for s in STEPS] == [n for n in names if n.split(":")[1] in STEPS]
    assert names[-3:] == [prefix + "gain_condition", prefix + "final_claim", prefix + "final_claim_eps"]
    assert all(r.holds for r in res), [r.name for r in res if not r.holds]
    assert res[-1].method == "exact" and res[-1].figures["sizes"] == {"n": 2, "N": 4, "n_in": 2, "m": 2}
    # the gains' Ks below d_e + xi_0: the search on the arm finds the counterexample, re-evaluated here
    bad = C.controller_chain_checks(gains, net, arm, compensation=compensation, nominal="matrix", d_e=0.5, xi_0=0.05,
                                    samples=200)
    claim = bad[-2]
    assert not bad[-3].holds and not claim.holds and claim.method == "sampled"
    jsym = C.chain_symbols(net)
    f = X.joint_margin_function("corrected", model=arm, jsym=jsym)
    b = L.LyapunovBounds.from_gains(gains, d_e=0.5, xi_0=0.05)
    z = X.point_vector(claim.counterexample, jsym.base)
    np.testing.assert_allclose(float(f(z, b.joint_param_vector())), claim.counterexample["margin_Vdot_plus_sT_Kp_s"],
                               rtol=1e-9, atol=1e-12)


def test_controller_match_catches_a_wrong_gain(monkeypatch):
    """The controller's laws against the chain's: a controller gain the chain does not use is caught."""
    net = paper_fnnsmc_network(m=2, structure="per_joint")
    gains = paper_fnnsmc_gains(net)
    arm = robot.paper_arm(friction="none")
    ok = C.check_controller_matches_chain(gains, net, arm, nominal="matrix")
    assert ok.holds and ok.method == "sampled" and ok.figures["max_rel_diff_tau"] <= C.MATCH_RTOL
    orig = C.fnnsmc_torque_expr

    def torque(g, *args, **kwargs):
        return orig(dataclasses.replace(g, Kp=(51.0, 50.0)), *args, **kwargs)

    monkeypatch.setattr(C, "fnnsmc_torque_expr", torque)
    bad = C.check_controller_matches_chain(gains, net, arm, nominal="matrix")
    assert not bad.holds and "tau" in bad.counterexample["differs"]


@pytest.mark.slow
def test_ur5_default_gains_chain_for_six_joints():
    """The UR5 with its default FNN-SMC (6 joints, per-joint FNN, sat): the exact steps hold at its sizes,
    its Ks (min 4.3e-3 N m since issue 23's rule, w = 50 rad/s on the wrist) is below xi_0 = 0.1 N m: gain_condition and the final claims fail on the arm."""
    setup = checks.prepare_chain("ur5", "fnnsmc")
    res = {r.name: r for r in checks.run_chain(setup, 300)}
    assert res["lyapunov_paper:final_claim"].figures["sizes"] == {"n": 6, "N": 30, "n_in": 6, "m": 5}
    assert all(r.holds for n, r in res.items() if ":step_" in n)
    assert not res["lyapunov_paper:gain_condition"].holds
    assert res["lyapunov_paper:gain_condition"].figures["Ks_min"] == pytest.approx(0.004284118286350005)
    assert not res["lyapunov_paper:final_claim_eps"].holds
    assert res["lyapunov_paper:final_claim_eps"].counterexample["margin_Vdot_plus_sT_Kp_s"] > X.CEX_MARGIN


@pytest.mark.slow    # the --gain cases import linearize (python-control, ~3 s alone)
def test_prepare_chain_bad_input():
    with pytest.raises(ConfigError, match="controller: expected one of"):
        checks.prepare_chain("planar3", "nope")
    with pytest.raises(ConfigError, match="--compensation: expected one of paper, full"):
        checks.prepare_chain("planar3", "fnnsmc", compensation="half")
    with pytest.raises(ConfigError, match="--compensation: the controller 'pid' has no model compensation"):
        checks.prepare_chain("planar3", "pid", compensation="full")
    with pytest.raises(ConfigError, match="--gain: .*'Foo' is not a parameter"):
        checks.prepare_chain("planar3", "fnnsmc", gains=["Foo=1"])
    with pytest.raises(ConfigError, match="--gain: .*Kp expected a scalar or 3 values"):
        checks.prepare_chain("planar3", "fnnsmc", gains=["Kp=1,2"])
    with pytest.raises(ConfigError, match="xi_0"):
        checks.prepare_chain("planar3", "fnnsmc", xi_0=-1.0)
    pid = checks.prepare_chain("planar3", "pid")
    assert not pid.has_chain and "no Lyapunov chain" in pid.note and checks.run_chain(pid) == []


@pytest.mark.slow
def test_gain_overrides_reach_the_chain():
    setup = checks.prepare_chain("planar3", "fnnsmc", gains=["Ks=0.5,0.6,0.7"], xi_0=0.0)
    assert setup.summary()["gains"]["Ks"] == [0.5, 0.6, 0.7]
    res = {r.name: r for r in checks.run_chain(setup, 100)}
    assert res["lyapunov_paper:gain_condition"].figures["Ks"] == [0.5, 0.6, 0.7]


@pytest.mark.slow
def test_printed_robust_term_controller_is_not_proved():
    """fnnsmc_printed (the printed sign of (20)): the chain reads the sign, the search on the arm finds Vdot > 0."""
    setup = checks.prepare_chain("paper", "fnnsmc_printed", d_e=0.0, xi_0=0.0)
    res = {r.name: r for r in checks.run_chain(setup, 300)}
    assert res["lyapunov_paper:step_controller_matches_chain"].holds
    gc = res["lyapunov_paper:gain_condition"]
    assert not gc.holds and gc.figures["k_min"] < 0 and "printed sign" in gc.detail
    claim = res["lyapunov_paper:final_claim"]
    assert not claim.holds and claim.counterexample["margin_Vdot_plus_sT_Kp_s"] > 1.0
