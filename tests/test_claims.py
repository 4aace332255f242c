"""The claim tests of `fnnsmc-cg paper` (fnnsmc_cg.report.claims) on synthetic metrics, one claim at a time."""
import math

import pytest

from fnnsmc_cg.report import claims
from fnnsmc_cg.sim.metrics import METRIC_NAMES, Metrics
from fnnsmc_cg.presets import CONTROLLERS
from symbolic.verify.checkresult import CheckResult

#: The two claims judged on the machine checks, not on the metrics.
PROOF_CLAIMS = ("lyapunov_proof", "gain_condition")
METRIC_CLAIMS = tuple(k for k in claims.CLAIMS if k not in PROOF_CLAIMS)


def _metrics(value, **overrides):
    fields = {name: (value, value) for name in METRIC_NAMES}
    fields.update({k: (v, v) for k, v in overrides.items()})
    return Metrics(**fields)


def _table(levels):
    """levels: controller -> error level; torques and chattering scale with the same level; the
    disturbance doubles every level after the switch-on."""
    out = {}
    for sc in claims.SCENARIOS:
        for c in claims.CONTROLLERS:
            for w in (None, claims.AFTER):
                lv = levels[c] * (2.0 if sc == "disturbance" and w is not None else 1.0)
                out[(sc, c, w)] = _metrics(lv, hf_energy_fraction=1e-4)
    return out


CHECKS = [CheckResult("lyapunov_printed_robust_term", False, "sampled", 10),
          CheckResult("lyapunov_corrected_robust_term", True, "exact"),
          CheckResult("printed_eq:Ks_bound", False, "exact", detail="Ks < d_e")]
BEST = {"pid": 1.0, "af": 0.5, "fnnsmc": 0.1, "smc": 0.2}
WORST = {"pid": 0.1, "af": 0.1, "fnnsmc": 1.0, "smc": 0.1}


def _judge(key, levels, checks=CHECKS):
    return claims.CLAIMS[key](claims.Evidence(_table(levels), checks))


def test_claims_in_the_order_of_the_paper():
    assert list(claims.CLAIMS) == ["faster_convergence", "adaptation_improves", "better_tracking", "payload_tracking",
                                   "payload_torques", "disturbance_sensitivity", "disturbance_tracking",
                                   "chattering_removed", "lyapunov_proof", "gain_condition"]
    found = claims.evaluate_claims(_table(BEST), CHECKS)
    assert [c.key for c in found] == list(claims.CLAIMS)
    for c in found:
        test = claims.CLAIMS[c.key]
        assert (c.source, c.text) == (test.source, test.text) and c.test and c.numbers and c.verdicts


@pytest.mark.parametrize("key", METRIC_CLAIMS)
def test_each_metric_claim_holds_when_fnnsmc_is_best(key):
    claim = _judge(key, BEST)
    assert claim.holds and all(claim.verdicts.values()), claim.verdicts


@pytest.mark.parametrize("key", METRIC_CLAIMS)
def test_each_metric_claim_fails_when_fnnsmc_is_worst(key):
    claim = _judge(key, WORST)
    assert not claim.holds
    assert claim.to_dict()["holds"] is False


@pytest.mark.parametrize("key", METRIC_CLAIMS)
def test_each_metric_claim_needs_its_metrics(key):
    table = {k: v for k, v in _table(BEST).items() if k[1] != "fnnsmc"}
    with pytest.raises(KeyError):
        claims.CLAIMS[key](claims.Evidence(table, CHECKS))


@pytest.mark.parametrize("key", PROOF_CLAIMS)
def test_proof_claims_follow_the_checks_and_are_left_out_without_them(key):
    claim = _judge(key, BEST)
    assert not claim.holds                           # both checks of CHECKS fail
    assert _judge(key, BEST, checks=[]) is None
    passed = [CheckResult(r.name, True, r.method, detail=r.detail) for r in CHECKS]
    assert _judge(key, BEST, checks=passed).holds
    assert [c.key for c in claims.evaluate_claims(_table(BEST), [])] == list(METRIC_CLAIMS)


def test_verdict_labels_come_from_the_controller_registry():
    by = {c.key: c for c in claims.evaluate_claims(_table(BEST), CHECKS)}
    baselines = {CONTROLLERS.label(c) for c in claims.BASELINES}
    assert set(by["better_tracking"].verdicts) == baselines == {"PID", "AF"}
    assert set(by["adaptation_improves"].verdicts) == {CONTROLLERS.label("smc")}
    assert set(by["disturbance_sensitivity"].verdicts) == {CONTROLLERS.label("pid")}


def test_texts_use_the_paper_numbers():
    from symbolic import paper_data
    assert claims.T_SWITCH == paper_data.EXTRA_START and claims.AFTER == (paper_data.EXTRA_START, None)
    assert claims.CLAIMS["disturbance_sensitivity"].text.startswith(f"disturbance after {paper_data.EXTRA_START:g} s")
    assert claims.CLAIMS["gain_condition"].text.endswith(f"K_s = {paper_data.KS[0]:g}")


def test_claims_split_by_baseline():
    # AF better than FNN-SMC, PID worse: every comparative claim holds against PID only
    by = {c.key: c for c in claims.evaluate_claims(_table({"pid": 1.0, "af": 0.05, "fnnsmc": 0.1, "smc": 0.05}),
                                                   CHECKS)}
    for key in ("faster_convergence", "better_tracking", "payload_tracking", "disturbance_tracking"):
        assert by[key].verdicts == {"PID": True, "AF": False}, key
        assert not by[key].holds
    assert by["chattering_removed"].verdicts["(b) vs SMC (FNN off)"] is False


def test_ties_and_never_are_not_better():
    # equal errors, and "never settles" against "never settles", are no evidence of "better"/"faster"
    t = _table({"pid": 0.1, "af": 0.1, "fnnsmc": 0.1, "smc": 0.1})
    for key in list(t):
        if key[1] in ("pid", "fnnsmc") and key[0] == "nominal":
            t[key] = _metrics(0.1, settling_time=math.inf, hf_energy_fraction=1e-4)
    by = {c.key: c for c in claims.evaluate_claims(t, CHECKS)}
    assert by["faster_convergence"].verdicts["PID"] is False
    assert by["better_tracking"].verdicts == {"PID": False, "AF": False}
    assert by["adaptation_improves"].holds is False
    assert by["chattering_removed"].verdicts["(b) vs SMC (FNN off)"] is False
    assert "never" in by["faster_convergence"].numbers


@pytest.mark.parametrize("fnnsmc, holds", [(0.095, False), (0.08, True)])
def test_adaptation_threshold(fnnsmc, holds):
    # 5 % better than the ablation is not "effectively" (1 - EFFECTIVE = 10 %) better; 20 % is
    assert _judge("adaptation_improves", {"pid": 1.0, "af": 1.0, "fnnsmc": fnnsmc, "smc": 0.1}).holds is holds


def test_significance_threshold():
    # a factor of 1.5 is better but not "significantly" (SIGNIFICANT = 2) better
    levels = {"pid": 0.15, "af": 0.15, "fnnsmc": 0.1, "smc": 0.2}
    assert _judge("better_tracking", levels).holds and not _judge("payload_tracking", levels).holds
    levels["pid"] = levels["af"] = claims.SIGNIFICANT * 0.1
    assert _judge("payload_tracking", levels).holds


def test_chattering_needs_little_high_frequency_energy():
    t = _table(BEST)
    key = ("payload", "fnnsmc", None)
    t[key] = _metrics(0.1, hf_energy_fraction=claims.HF_CHATTER_LIMIT)   # at the limit: not below it
    claim = claims.CLAIMS["chattering_removed"](claims.Evidence(t, CHECKS))
    assert claim.verdicts == {"(a) HF energy < 1%": False, "(b) vs SMC (FNN off)": True}


@pytest.mark.parametrize("x, unit, text", [(0.123456, " rad", "0.1235 rad"), (math.inf, " s", "never"),
                                           (None, "", "never"), (12.0, "", "12")])
def test_fmt(x, unit, text):
    assert claims.fmt(x, unit) == text
    assert claims.fmt_joints([x, x], unit) == f"{text} / {text}"


def test_norm_rms():
    assert claims.norm_rms(_metrics(0.0, rms_error=3.0)) == pytest.approx(3.0 * math.sqrt(2.0), rel=1e-15)
