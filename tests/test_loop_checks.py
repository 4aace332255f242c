"""The closed-loop checks (fnnsmc_cg.loop_checks): each holds on the paper presets and fails under
at least one mutation of the gains, the sample time or the plant."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fnnsmc_cg import loop_checks as lc
from fnnsmc_cg import presets
from fnnsmc_cg.scenarios import get_scenario
from symbolic.model.robot import Friction, planar_arm

SC = get_scenario("nominal")
PLANT = SC.plant()


def _with(ctrl, **values):
    p = ctrl.p0.copy()
    for name, v in values.items():
        for i, nm in enumerate(ctrl.param_names):
            if nm == name or nm.split("[", 1)[0] == name:
                p[i] = v
    return p


@pytest.fixture(scope="module")
def pid():
    return presets.get_controller("pid")


@pytest.fixture(scope="module")
def fnnsmc():
    return presets.get_controller("fnnsmc")


def test_sampled_stability_holds_and_reads_the_gains(pid):
    r = lc.sampled_stability_check(pid, PLANT, SC, points=4)
    assert r.holds and r.name == "loop:sampled_stability"
    # the PID's largest stable Ts on the paper arm is 1.30 ms (issue 21; linearize --discrete)
    assert 1.25e-3 < r.figures["max_stable_Ts"] < 1.35e-3
    assert 0 < r.figures["disk_margin"] < 2 and r.figures["Ms"] > 1
    assert "small signal" in r.detail


@pytest.mark.parametrize("mutation", [{"Ts": 1.5e-3}, {"Kd": 3000.0}])
def test_sampled_stability_mutations_fail(pid, mutation):
    """A too-large Ts (past the 1.30 ms limit) and a derivative gain too large for 1 ms both fail."""
    r = lc.sampled_stability_check(pid, PLANT, SC, _with(pid, **mutation), points=4)
    assert not r.holds
    assert r.figures["worst_spectral_radius"] >= 1.0 and r.counterexample is not None


@pytest.mark.slow
def test_robustness_holds_and_mutation(pid):
    assert lc.robustness_check(lc.sampled_stability_check(pid, PLANT, SC, points=4)).holds
    # Ts just under the 1.30 ms limit: still stable, but with almost no margin left
    near = lc.sampled_stability_check(pid, PLANT, SC, _with(pid, Ts=1.29e-3), points=4)
    assert near.holds
    r = lc.robustness_check(near)
    assert not r.holds and (r.figures["disk_margin"] < lc.DISK_MARGIN_MIN or r.figures["Ms"] > lc.MS_MAX)
    unstable = lc.sampled_stability_check(pid, PLANT, SC, _with(pid, Ts=1.5e-3), points=4)
    assert not lc.robustness_check(unstable).holds


def _stiff_arm():
    """A 2-link planar arm with a light, heavily damped outer link (a gripper-like fast mode)."""
    return planar_arm([2.0, 0.05], [0.5, 0.1], friction=Friction(coulomb=(0.0, 0.0), viscous=(0.5, 40.0)),
                      name="stiff2")


def test_integrator_check_mutation():
    assert lc.integrator_check(PLANT, 1e-3, 1).holds
    r = lc.integrator_check(_stiff_arm(), 1e-3, 1)
    assert not r.holds and r.figures["n_sub_needed"] >= 2
    assert lc.integrator_check(_stiff_arm(), 1e-3, r.figures["n_sub_needed"]).holds


def test_feedforward_peak_against_an_independent_sum(fnnsmc):
    r = lc.feedforward_check(fnnsmc, PLANT, SC)
    assert r.holds
    # M qdd + C qd + G + F on the reference, from the model's own matrices (not its inverse dynamics)
    nom = presets.get_model("paper")
    t = np.linspace(0.0, SC.duration, 400)
    qd, qdd, qddd = SC.reference_numpy(t)
    peak = np.zeros(2)
    for k in range(t.size):
        tau = (np.asarray(nom.M(qd[k])) @ qddd[k] + np.asarray(nom.C(qd[k], qdd[k])) @ qdd[k]
               + np.asarray(nom.G(qd[k])).ravel() + np.asarray(nom.F(qdd[k])).ravel())
        peak = np.maximum(peak, np.abs(tau))
    np.testing.assert_allclose(r.figures["peak"], peak, rtol=1e-9)  # same arithmetic up to rounding


def test_feedforward_peak_mutation(fnnsmc):
    peak = max(lc.feedforward_check(fnnsmc, PLANT, SC).figures["peak"])
    r = lc.feedforward_check(fnnsmc, PLANT, SC, _with(fnnsmc, tau_max=0.5 * peak))
    assert not r.holds and "saturates" in r.detail


def test_feedforward_not_for_pid(pid):
    assert lc.feedforward_check(pid, PLANT, SC) is None


@pytest.mark.slow
def test_ts_limit_confirmed_for_pid_and_not_for_fnnsmc(pid, fnnsmc):
    r = lc.ts_limit_check(pid, PLANT, SC)
    assert r.holds and r.figures["sharp"], r.detail
    r = lc.ts_limit_check(fnnsmc, PLANT, SC)
    assert r.holds and not r.figures["sharp"]
    assert "does not describe the nonlinear loop" in r.detail


@pytest.mark.slow
def test_ts_limit_mutation(pid):
    """A linear claim three times too large: the nonlinear loop bursts at 0.9 x of it."""
    true = lc.sampled_stability_check(pid, PLANT, SC, points=4).figures["max_stable_Ts"]
    r = lc.ts_limit_check(pid, PLANT, SC, ts_linear=3 * true)
    assert not r.holds and "not a safe limit" in r.detail


@pytest.mark.slow
def test_small_signal_range_and_mutation(fnnsmc):
    r = lc.small_signal_check(fnnsmc, PLANT, SC, steps=(1e-5, 1e-3, 1e-2, 1e-1))
    assert r.holds and r.figures["valid_from"] > 1e-5      # the relay dominates the smallest step
    assert r.figures["relative_error"][0] > lc.VALIDITY_TOLERANCE
    tiny = lc.small_signal_check(fnnsmc, PLANT, SC, steps=(1e-5, 2e-5))
    assert not tiny.holds                                  # steps where the relay dominates: the model holds for none


def test_loop_checks_quick_names(pid):
    rs = lc.loop_checks(pid, SC, quick=True)
    assert [r.name for r in rs] == ["loop:sampled_stability", "loop:robustness", "loop:plant_rk4"]


def test_cache_and_key(tmp_path, pid):
    rs, key, cached = lc.cached_loop_checks(pid, SC, cache_dir=tmp_path)
    assert not cached and len(key) == 64
    rs2, key2, cached2 = lc.cached_loop_checks(pid, SC, cache_dir=tmp_path)
    assert cached2 and key2 == key and [r.to_dict() for r in rs2] == [r.to_dict() for r in rs]
    other = lc.verification_key(pid, PLANT, SC, _with(pid, Kp=71.0))
    assert other != key                                    # the gains are in the key
    heavy = dataclasses.replace(SC, payload=2.0)
    assert lc.verification_key(pid, heavy.plant(), heavy) != key   # so is the plant


def test_untrusted_cache_is_not_used(tmp_path, pid):
    d = tmp_path / "open"
    d.mkdir()
    d.chmod(0o777)
    lc.cached_loop_checks(pid, SC, cache_dir=d)
    assert not list(d.iterdir())


def test_gate_line_and_banner():
    ok = lc.CheckResult("loop:plant_rk4", True, "sampled", figures={"h_lambda": 0.1, "n_sub": 1})
    bad = lc.CheckResult("loop:feedforward_peak", False, "sampled", figures={"ratio": [0.1, 2.0]})
    assert lc.gate_line([ok], "simulate") is None
    line = lc.gate_line([ok, bad], "simulate")
    assert "\n" not in line and "loop:feedforward_peak" in line and "2 x tau_max at joint 1" in line
    text = lc.banner_line([ok, bad], "ab" * 32)
    assert "held loop:plant_rk4" in text and "FAILED loop:feedforward_peak" in text and "*/" not in text


@pytest.mark.slow
def test_corrupt_cache_entry_is_recomputed(tmp_path, pid):
    rs, key, _ = lc.cached_loop_checks(pid, SC, cache_dir=tmp_path)
    (entry,) = tmp_path.iterdir()
    entry.write_text("{not json")
    rs2, key2, cached = lc.cached_loop_checks(pid, SC, cache_dir=tmp_path)
    assert not cached and key2 == key and [r.holds for r in rs2] == [r.holds for r in rs]
