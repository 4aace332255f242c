"""The conditions of each claim and the flip search (fnnsmc_cg.report.claims.find_flips).

The search logic runs on a fake runner with known thresholds (fast); one slow test runs the real
batched loop and checks the bracket it finds with the ordinary simulator on both sides.
"""
import math
from dataclasses import replace

import pytest

from fnnsmc_cg import presets
from fnnsmc_cg.report import claims
from symbolic.errors import ConfigError

from tests.test_claims import BEST, CHECKS, _table


# -- FlipSpec ------------------------------------------------------------------------------------

@pytest.mark.parametrize("kw, match", [
    (dict(parameter="Kp"), "parameter: expected one of payload"),
    (dict(lo=3.0, hi=1.0), "lo, hi: expected finite numbers"),
    (dict(lo=-1.0), "lo, hi"),
    (dict(lo=math.nan), "lo, hi"),
    (dict(log=True, lo=0.0), "lo > 0 on a log grid"),
    (dict(scenarios=("sine",)), "scenarios: expected names of nominal"),
    (dict(scenarios=()), "scenarios"),
    (dict(fixed=(("payload", 1.0),)), "fixed: expected"),
    (dict(fixed=(("Kd", 1.0),)), "fixed: expected"),
    (dict(points=1), "points: expected an integer >= 2"),
])
def test_flipspec_refuses_bad_input(kw, match):
    args = dict(parameter="payload", lo=0.0, hi=6.0, scenarios=("payload",))
    args.update(kw)
    with pytest.raises(ConfigError, match=match):
        claims.FlipSpec(**args)


def test_grid_has_the_tested_value_and_its_neighbours():
    spec = claims.FlipSpec("payload", 0.0, 6.0, ("payload",), points=7)
    assert spec.tested() == 2.0                                  # the payload scenario's own payload
    assert spec.grid() == [0.0, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0]
    th = claims.FlipSpec("Theta_w", 1.0, 1e4, ("nominal",), log=True)
    assert th.tested() == presets.get_controller("fnnsmc").params["Theta_w"] == 10.0
    assert th.grid() == pytest.approx([1.0, 8.0, 10.0, 12.5, 100.0, 1000.0, 1e4])
    assert claims.FlipSpec("disturbance_scale", 0.0, 4.0, ("disturbance",)).tested() == 1.0


def test_every_simulated_claim_has_a_search_and_the_proofs_none():
    for key, test in claims.CLAIMS.items():
        if key in ("lyapunov_proof", "gain_condition"):
            assert test.flips == ()
        else:
            assert test.flips and all(set(s.scenarios) <= set(test.scenarios) for s in test.flips), key


# -- the search on a fake runner ---------------------------------------------------------------------

class _Fake:
    """verdicts(test, spec, values): ``{"PID": rule(v)}`` per value, counting the values asked."""

    def __init__(self, rule):
        self.rule, self.asked = rule, []

    def verdicts(self, test, spec, values):
        self.asked += list(values)
        return [{"PID": bool(self.rule(v))} for v in values]


def _claim(verdict=True):
    return claims.Claim("payload_tracking", "s", "t", "test", {"PID": verdict}, "n")


def _search(rule, spec=None, rounds=claims.FLIP_ROUNDS):
    spec = spec or claims.FlipSpec("payload", 0.0, 6.0, ("payload",), points=7)
    fake = _Fake(rule)
    (entry,) = claims._search(claims.CLAIMS["payload_tracking"], _claim(rule(spec.tested())), spec, fake, None,
                              rounds, claims.FLIP_SPLIT)
    return entry, fake


def test_search_brackets_a_threshold_above():
    e, fake = _search(lambda v: v < 3.22)
    assert e["verdict_at_tested"] is True and e["side"] == "above" and e["verdict_beyond"] is False
    lo, hi = e["bracket"]
    assert lo < 3.22 <= hi and hi - lo == pytest.approx(1.0 / (claims.FLIP_SPLIT + 1) ** claims.FLIP_ROUNDS)
    assert lo <= e["flips_at"] <= hi and e["grid_changes"] == 1 and not e["fragile"]
    assert "fails above payload = 3.2" in e["text"] and "kg" in e["text"]
    assert len(fake.asked) == 9 + claims.FLIP_ROUNDS * claims.FLIP_SPLIT


def test_search_brackets_a_threshold_below_and_flags_it_fragile():
    e, _ = _search(lambda v: v > 1.7)
    assert e["side"] == "below" and e["bracket"][0] < 1.7 <= e["bracket"][1]
    assert e["fragile"] and "fragile" in e["text"]       # within 25 % of the tested 2 kg


def test_search_takes_the_nearest_of_several_changes():
    e, _ = _search(lambda v: 0.6 < v < 4.4)              # changes at 0.6 (1.4 away) and 4.4 (2.4 away)
    assert e["side"] == "below" and e["bracket"][0] < 0.6 <= e["bracket"][1]
    assert e["grid_changes"] == 2 and "changes 2 times on the grid" in e["text"]


def test_search_without_a_change_says_the_range():
    e, fake = _search(lambda v: True)
    assert e["flips_at"] is None and e["bracket"] is None and not e["fragile"]
    assert e["text"] == "PID: holds at payload = 2 kg; no flip found in [0, 6] kg"
    assert len(fake.asked) == 9                         # no bisection without a bracket


def test_search_on_a_log_grid_bisects_geometrically():
    spec = claims.FlipSpec("Theta_w", 1.0, 1e4, ("nominal",), log=True)
    e, _ = _search(lambda v: v > 165.0, spec)
    lo, hi = e["bracket"]
    assert lo < 165.0 <= hi and hi / lo == pytest.approx(10 ** (1 / (claims.FLIP_SPLIT + 1) ** 2))
    assert e["flips_at"] == pytest.approx(math.sqrt(lo * hi)) and e["grid"] == "log"


def test_held_parameters_are_named():
    spec = claims.FlipSpec("payload", 0.0, 6.0, ("payload",), points=7, fixed=(("Theta_w", 1e4),))
    e, _ = _search(lambda v: v < 4.41, spec)
    assert e["held"] == {"Theta_w": 1e4} and "payload = 2 kg, Theta_w = 10000; fails above" in e["text"]


# -- conditions --------------------------------------------------------------------------------------

def test_conditions_state_scenarios_gains_and_integration():
    found = {c.key: c for c in claims.evaluate_claims(_table(BEST), CHECKS, duration=4.0, n_sub=2)}
    pt = found["payload_tracking"].conditions
    assert pt["basis"] == "simulation" and list(pt["scenarios"]) == ["payload"]
    assert pt["scenarios"]["payload"]["payload_kg"] == 2.0 and pt["scenarios"]["payload"]["duration_s"] == 4.0
    assert pt["scenarios"]["payload"]["disturbance"] == ["0.5 sin(t) N m"]
    assert set(pt["controllers"]) == {"PID", "AF", "FNN-SMC"}
    fnn = pt["controllers"]["FNN-SMC"]
    assert fnn["Theta_w"] == presets.get_controller("fnnsmc").params["Theta_w"] and fnn["tau_max_Nm"] == [2000.0] * 2
    assert pt["controllers"]["PID"]["Kp"] == [70.0, 50.0]
    assert (pt["Ts_s"], pt["n_sub"]) == (presets.TS, 2) and "RK4" in pt["integrator"]
    dist = found["disturbance_tracking"].conditions["scenarios"]["disturbance"]["disturbance"]
    assert dist == ["0.5 sin(t) N m", "[25, 50] sin(15 t) N m from t = 3 s"]
    assert set(found["adaptation_improves"].conditions["controllers"]) == {"FNN-SMC", "SMC (FNN off)"}
    assert found["lyapunov_proof"].conditions["basis"] == "machine check"
    assert "n_sub" not in found["lyapunov_proof"].conditions
    text = claims.conditions_text(pt, gains=False)
    assert "`payload` (payload 2 kg per link" in text and "FNN-SMC (Theta_w = 10)" in text and "n_sub = 2" in text


def test_new_keys_come_after_the_old_ones_unchanged():
    (cl,) = [c for c in claims.evaluate_claims(_table(BEST), CHECKS) if c.key == "better_tracking"]
    bare = replace(cl, conditions=None).to_dict()
    assert list(bare) == ["key", "source", "text", "test", "verdicts", "holds", "numbers"]
    full = replace(cl, flips=({"text": "x"},)).to_dict()
    assert list(full)[:7] == list(bare) and {k: full[k] for k in bare} == bare
    assert list(full)[7:] == ["conditions", "flips"]


def test_analytic_flips_of_the_proof_claims():
    found, stats = claims.find_flips([c for c in claims.evaluate_claims(_table(BEST), CHECKS)
                                      if c.key in ("lyapunov_proof", "gain_condition")], {})
    assert stats["runs"] == 0
    gain = found[1].flips[0]
    assert gain["parameter"] == "Ks" and gain["flips_at"] == pytest.approx(0.5 * math.sqrt(2), rel=1e-12)
    assert found[0].flips[0]["parameter"] is None and "structural" in found[0].flips[0]["text"]


# -- the real batched loop ---------------------------------------------------------------------------

@pytest.mark.slow
def test_flip_bracket_agrees_with_the_simulator():
    """payload_tracking against PID on 3.5 s runs: the bracket's ends, rerun with simulate() on a
    scenario whose payload is set there, give the two verdicts the search says."""
    from fnnsmc_cg.scenarios import get_scenario
    from fnnsmc_cg.sim.metrics import compute_metrics
    from fnnsmc_cg.sim.simulate import simulate

    dur = 3.5
    metrics = {}
    for c in claims.COMPARED:
        r = simulate(c, "payload", duration=dur)
        metrics[("payload", c, None)] = compute_metrics(r)
    test = claims.CLAIMS["payload_tracking"]
    spec = claims.FlipSpec("payload", 0.0, 6.0, ("payload",), points=4)
    small = replace(test, flips=(spec,))
    claim = small(claims.Evidence(metrics))
    runner = claims._FlipRunner(metrics, "c", dur, None)
    (pid, _af) = claims._search(small, claim, spec, runner, None, 1, 2)
    assert pid["against"] == "PID" and pid["verdict_at_tested"] is True and pid["flips_at"] is not None
    lo, hi = pid["bracket"]
    for value, expect in ((lo, True), (hi, False)):
        sc = replace(get_scenario("payload"), payload=value)
        m = dict(metrics)
        for c in claims.COMPARED:
            m[("payload", c, None)] = compute_metrics(simulate(c, sc, duration=dur))
        assert test(claims.Evidence(m)).verdicts["PID"] is expect, value
