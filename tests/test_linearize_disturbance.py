"""The disturbance prediction (read from the scenario) against the nonlinear simulation, and the report section."""
from dataclasses import replace

import numpy as np
import pytest

from fnnsmc_cg import linearize as L
from fnnsmc_cg.scenarios import get_scenario
from symbolic import paper_data
from symbolic.errors import ConfigError
from tolerances import ROUNDOFF_RTOL


@pytest.fixture(scope="module")
def disturbance_runs(paper_run):
    """The 10 s runs of the disturbance scenario (vm backend), shared with the session (conftest)."""
    return {name: paper_run(name, "disturbance") for name in ("pid", "fnnsmc")}


@pytest.mark.parametrize("controller, learned, factor", [
    # PID is linear; the residual nonlinearity is M(q), C(q, qdot) along the motion and the sign friction
    ("pid", False, 1.1),
    # FNN-SMC: the saturated robust term is not exactly zero (describing-function gain ~ 4 gamma eta /
    # (pi |s|)), and W adapts during the run; with the learned W the model is closer
    ("fnnsmc", False, 1.25),
    ("fnnsmc", True, 1.1),
])
@pytest.mark.slow
def test_disturbance_prediction_matches_simulation(disturbance_runs, controller, learned, factor):
    run = disturbance_runs[controller]
    pred = L.predict_disturbance(controller, friction="none", simulation=run,
                                 state=run.state_final if learned else None)
    ratio = pred.simulated / pred.predicted
    assert np.all(ratio < factor) and np.all(ratio > 1 / factor), ratio
    # the spread along the reference brackets a narrow band around the mean-configuration value
    assert np.all(pred.spread_min <= pred.predicted * 1.001) and np.all(pred.spread_max >= pred.predicted * 0.999)
    # sampled and continuous predictions agree at 15 rad/s << pi / Ts (ZOH phase 15 * Ts / 2 = 0.4 deg)
    np.testing.assert_allclose(pred.predicted_discrete, pred.predicted, rtol=0.03)
    # the fit window starts FIT_DELAY after the switch-on (3 s) and runs to the end
    assert pred.fit_window == (paper_data.EXTRA_START + L.FIT_DELAY, float(run.t[-1]))


@pytest.mark.slow
def test_fnnsmc_auto_drops_the_robust_slope(disturbance_runs):
    """The small-signal slope gamma eta / eps needs |s| << eps; the disturbance makes |s| >> eps."""
    pred = L.predict_disturbance("fnnsmc", friction="none")
    assert pred.robust == "drop"
    keep = L.predict_disturbance("fnnsmc", friction="none", robust="keep", simulation=disturbance_runs["fnnsmc"])
    assert np.all(keep.simulated / keep.predicted > 3)  # the small-signal model underestimates badly


def test_sinusoid_amplitude_recovers_a_known_component():
    """The paper's 15 rad/s next to the reference's pi and 5 pi = 15.7 rad/s, an offset and a trend."""
    w = paper_data.EXTRA_OMEGA
    t = np.arange(0, 10, 1e-3)
    y = np.c_[0.02 * np.sin(w * t + 0.3) + 0.4 * np.sin(np.pi * t) + 0.05 * np.sin(5 * np.pi * t) + 0.01 * t,
              0.5 * np.cos(w * t)]
    amp = L.sinusoid_amplitude(t, y, w, t_start=5.0, nuisance=[np.pi, 5 * np.pi])
    np.testing.assert_allclose(amp, [0.02, 0.5], rtol=1e-9)  # exact model: LS recovers it to round-off


# ---------------------------------------------------------------------------------------------
# the disturbance comes from the scenario object

def test_prediction_term_is_the_scenarios_switched_on_sinusoid():
    term = L.prediction_term()
    assert (term.amplitude, term.omega, term.start) == (paper_data.EXTRA_AMPLITUDE, paper_data.EXTRA_OMEGA,
                                                        paper_data.EXTRA_START)


def _other_disturbance():
    """The disturbance scenario with its switched-on term at 12 rad/s, twice as large, from 2.5 s."""
    sc = get_scenario("disturbance")
    dist = tuple(replace(d, omega=12.0, amplitude=tuple(2 * a for a in d.amplitude), start=2.5) if d.start > 0 else d
                 for d in sc.disturbances)
    return replace(sc, disturbances=dist), dist


@pytest.mark.slow
def test_prediction_follows_another_scenario():
    sc, dist = _other_disturbance()
    loop = L.linearize_loop("pid", [0.0, 0.0], "none")
    amp = 2 * np.array(paper_data.EXTRA_AMPLITUDE)
    # the default omega / amplitude are the scenario's; the response is linear in the amplitude
    np.testing.assert_array_equal(L.disturbance_gain(loop, scenario=sc), L.disturbance_gain(loop, 12.0, amp))
    np.testing.assert_allclose(L.disturbance_gain(loop, scenario=sc), 2 * L.disturbance_gain(loop, 12.0),
                               rtol=ROUNDOFF_RTOL)
    pred = L.predict_disturbance("pid", scenario=sc, along_times=[0.0, 0.5])
    assert pred.omega == 12.0 and pred.amplitude == tuple(amp) and pred.fit_window[0] == 2.5 + L.FIT_DELAY
    np.testing.assert_allclose(pred.predicted, L.disturbance_gain(loop, 12.0, amp), rtol=ROUNDOFF_RTOL)
    summary = L.loop_summary(loop, max_Ts=1e-3, scenario=sc)
    assert summary["disturbance_gain"]["omega"] == 12.0 and summary["disturbance_gain"]["amplitude"] == list(amp)


def test_scenario_without_a_switched_on_term_is_rejected():
    with pytest.raises(ConfigError, match="scenario: expected one disturbance term switched on at t > 0"):
        L.prediction_term("nominal")
    with pytest.raises(ConfigError, match="scenario: expected one disturbance term switched on at t > 0"):
        L.predict_disturbance("pid", scenario="nominal")


# ---------------------------------------------------------------------------------------------
# report section

@pytest.mark.slow
def test_report_section_has_both_numbers(disturbance_runs):
    md = L.linearization_report_section(simulations=disturbance_runs)
    assert md.startswith("## Linearised closed loops")
    assert "| pid | none | 0 |" in md and "| fnnsmc | none, drop, learned | 1 |" in md
    assert "max stable Ts" in md and "tanh(qdot/0.01)" in md
    # every margin of the table is continuous and says whether it stands for the loop sampled at Ts:
    # PID joint 1 (w_c Ts = 1.09, PM 113.7 deg continuous against 66.6 deg sampled) is flagged
    assert "every one of this table is of the continuous-time loop" in md
    pid1 = next(row for row in md.splitlines() if row.startswith("|  | | | |  | 1 |") and "113.7" in row)
    assert "**NOT VALID** at Ts = 0.001 s: w_c Ts = 1.09 > 0.3; PM 113.7 deg vs 66.63 deg sampled" in pid1
    stab = [row for row in md.splitlines() if row.count("|") == 19 and row.startswith(("| pid", "| fnnsmc", "|  |"))]
    assert stab and all(row.rstrip(" |").split("|")[-1].strip().startswith(("yes", "**NOT VALID**")) for row in stab)
    assert "| pid | smooth | -0.00" in md and "| fnnsmc | none, drop |" in md  # both frictions, both models
    # the prose is built from the named defaults and the scenario
    assert f"frozen at {L.SPREAD_POINTS} points of one period" in md
    assert f"its range over {L.ALONG_POINTS} frozen-time models" in md
    assert "under De = [25.0, 50.0] sin(15 t) from 3 s" in md and "over t in [5 s, end]" in md
    assert "the velocity reversals t = 0.5 s, 1.5 s" in md and "the mean of q_des = 0.5 sin(pi t)" in md
