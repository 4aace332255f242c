"""Divergence is a result: metrics of non-finite signals, runs that stop at the first bad sample in
every backend, the CLI's exit code 3 (issue 13, item 1)."""
import csv
import json
import math
import tomllib

import numpy as np
import pytest

from codegen import compile as cg
from fnnsmc_cg.cli import main
from fnnsmc_cg.metrics import METRIC_NAMES, compute_metrics, metrics_from_signals
from fnnsmc_cg.scenarios import get_scenario, scenario_from_dict
from fnnsmc_cg.simulate import DIVERGED_ERROR, EXIT_DIVERGED, simulate
from symbolic.errors import ConfigError

HAVE_CC = cg.compiler_available()
TS = 1e-3


def _blowup(amplitude: float = 1e6, duration: float = 0.5):
    """The nominal scenario with a disturbance no controller can hold: the arm runs away."""
    d = tomllib.loads(get_scenario("nominal").to_toml())
    d.update(name="blowup", duration=duration)
    d["disturbance"] = [{"kind": "sin", "amplitude": [amplitude, amplitude], "omega": 1.0, "phase": 0.0,
                         "start": 0.0}]
    return scenario_from_dict(d)


def _spin(duration: float = 0.5):
    """The nominal scenario started at 1e4 rad/s: the Coriolis terms square the speed every sample."""
    d = tomllib.loads(get_scenario("nominal").to_toml())
    d.update(name="spin", duration=duration, qdot0=[1e4, 1e4])
    return scenario_from_dict(d)


# -- metrics of signals with non-finite samples ----------------------------------------------------

def test_nan_at_the_end_never_settles():
    # the reported bug: a NaN tail compared false against the band and counted as settled (0.501)
    t = np.arange(1000) * TS
    e = np.column_stack([np.where(t < 0.5, 0.1, 0.0), np.zeros(1000)])
    e[700:, 0] = np.nan
    m = metrics_from_signals(t, e, np.ones((1000, 2)), TS, hold=0.1)
    assert m.settling_time[0] == math.inf and m.settling_time[1] == 0.0
    assert m.diverged == {"t": t[700], "reason": "non-finite"}
    for name in ("rms_error", "iae", "itae", "max_error", "max_error_last_half"):
        assert getattr(m, name)[0] == math.inf, name
        assert math.isfinite(getattr(m, name)[1]), name
    assert m.rms_torque == (1.0, 1.0) and m.hf_energy_fraction == (0.0, 0.0)


def test_nonfinite_torque_and_early_nan():
    t = np.arange(500) * TS
    tau = np.ones((500, 1))
    tau[3, 0] = np.inf
    e = np.zeros((500, 1))
    e[0, 0] = np.nan                                  # only in the first half: the last half stays finite
    m = metrics_from_signals(t, e, tau, TS, hold=0.1)
    assert m.diverged == {"t": 0.0, "reason": "non-finite"}
    assert m.max_error == (math.inf,) and m.max_error_last_half == (0.0,) and m.itae == (math.inf,)
    assert m.settling_time == (pytest.approx(0.001, abs=1e-15),)     # outside at t = 0 only
    assert m.max_torque == (math.inf,) and m.chattering_index == (math.inf,) and m.control_energy == (math.inf,)
    assert math.isnan(m.hf_energy_fraction[0])
    # every value stays JSON-safe by the one rule
    assert m.to_dict()["max_error"] == ["inf"] and m.to_dict()["hf_energy_fraction"] == ["nan"]


def test_finite_signals_are_not_flagged():
    t = np.arange(100) * TS
    assert metrics_from_signals(t, np.zeros((100, 2)), np.zeros((100, 2)), TS, hold=0.0).diverged is None


# -- runs that diverge -------------------------------------------------------------------------

_BACKENDS = ["vm", "numpy"] + (["c"] if HAVE_CC else [])


@pytest.fixture(scope="module")
def blowup_runs():
    runs = {}
    for b in _BACKENDS:
        runs[b, "bound"] = simulate("pid", _blowup(), backend=b, chunk=50)
        runs[b, "nonfinite"] = simulate("pid", _spin(), backend=b, chunk=50, error_bound=math.inf,
                                        torque_bound=math.inf)
    return runs


@pytest.mark.slow
@pytest.mark.parametrize("backend", _BACKENDS)
def test_every_backend_stops_at_the_same_sample(blowup_runs, backend):
    r = blowup_runs[backend, "bound"]
    # PID against 1e6 N m: |e[1]| passes DIVERGED_ERROR = 10 rad at t = 98 ms (measured, all backends)
    assert r.diverged == {"t": pytest.approx(0.098, abs=1e-12), "reason": "bound", "signal": "e[1]"}
    assert r.q.shape == (98, 2) and r.tau.shape == (98, 2) and r.log.shape[0] == 98 and r.t.size == 98
    assert np.abs(r.e).max() <= DIVERGED_ERROR and np.isfinite(r.log).all()
    assert np.abs(get_scenario("nominal").x0[0] - r.q[0, 0]) == 0.0
    assert np.abs(r.x_final[:2]).max() > 5.0     # x_final is x_k, the state whose error crossed the bound
    n = blowup_runs[backend, "nonfinite"]
    # without bounds, 1e4 rad/s goes non-finite at the third sample; the numpy loop stops before math.cos(inf)
    assert n.diverged == {"t": pytest.approx(0.003, abs=1e-12), "reason": "non-finite", "signal": "q[0]"}
    assert n.q.shape == (3, 2) and np.isfinite(n.q).all() and np.isfinite(n.tau).all()
    assert not np.isfinite(n.x_final).all()
    ref = blowup_runs["vm", "bound"]
    np.testing.assert_allclose(r.q, ref.q, rtol=1e-12, atol=1e-12)        # same samples as the VM
    np.testing.assert_allclose(r.state_final, ref.state_final, rtol=1e-12, atol=1e-12)


def test_a_run_can_diverge_at_its_first_sample():
    r = simulate("pid", _spin(), backend="vm", chunk=50)
    assert r.diverged == {"t": 0.0, "reason": "bound", "signal": "tau[0]"} and r.q.shape == (0, 2)
    np.testing.assert_array_equal(r.x_final, _spin().x0)
    assert compute_metrics(r).rms_error == (math.inf, math.inf)


@pytest.mark.slow
def test_diverged_metrics_are_unbounded_and_windows_before_are_not(blowup_runs):
    r = blowup_runs["vm", "bound"]
    m = compute_metrics(r)
    assert m.diverged == r.diverged
    for name in METRIC_NAMES:
        vals = getattr(m, name)
        assert all(math.isnan(v) for v in vals) if name == "hf_energy_fraction" else vals == (math.inf, math.inf)
    before = compute_metrics(r, window=(0.0, 0.05))
    assert before.diverged is None and all(math.isfinite(v) for v in before.rms_error)
    after = compute_metrics(r, window=(0.3, None))       # no sample recorded there: still the divergence
    assert after.settling_time == (math.inf, math.inf) and after.diverged == r.diverged


@pytest.mark.slow
def test_metrics_only_run_diverges_alike(blowup_runs):
    r = simulate("pid", _blowup(), backend="vm", chunk=50, log=False, windows=[(0.0, 0.05)])
    ref = blowup_runs["vm", "bound"]
    assert r.diverged == ref.diverged and r.n_samples == 98 and r.q.shape == (0, 2)
    np.testing.assert_array_equal(r.x_final, ref.x_final)
    assert compute_metrics(r).settling_time == (math.inf, math.inf)
    np.testing.assert_allclose(compute_metrics(r, window=(0.0, 0.05)).rms_error,
                               compute_metrics(ref, window=(0.0, 0.05)).rms_error, rtol=1e-12, atol=0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(error_bound=0.0), r"error_bound: expected a number > 0 \(inf: no bound\), got 0.0"),
    (dict(torque_bound=float("nan")), r"torque_bound: expected a number > 0"),
    (dict(torque_bound="big"), r"torque_bound: expected a number > 0"),
])
def test_bad_bounds(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        simulate("pid", "nominal", backend="vm", duration=0.01, **kwargs)


# -- the CLI ----------------------------------------------------------------------------------------

@pytest.mark.slow
def test_cli_exit_3_one_line_json_and_csv_up_to_the_divergence(tmp_path, capsys):
    path = tmp_path / "blowup.toml"
    path.write_text(_blowup(duration=0.2).to_toml())
    j, c = tmp_path / "r.json", tmp_path / "r.csv"
    rc = main(["simulate", "--controller", "pid", "--scenario", str(path), "--backend", "numpy",
               "--json", str(j), "--csv", str(c)])
    cap = capsys.readouterr()
    assert rc == EXIT_DIVERGED == 3
    assert cap.err.count("\n") == 1
    assert cap.err.startswith("fnnsmc-cg simulate: diverged: e[1] is beyond its divergence bound at t = 0.098 s")
    assert "DIVERGED at t = 0.098 s" in cap.out and "never" in cap.out
    doc = json.loads(j.read_text())
    assert doc["diverged"] == {"t": 0.098, "reason": "bound", "signal": "e[1]"} and doc["samples"] == 98
    assert doc["metrics"]["rms_error"] == ["inf", "inf"] and doc["metrics"]["settling_time"] == ["inf", "inf"]
    rows = list(csv.reader(c.open()))
    assert len(rows) == 1 + 98 and rows[-1][0] == repr(97 * 1e-3)


def test_cli_finished_run_says_not_diverged(tmp_path):
    j = tmp_path / "r.json"
    assert main(["simulate", "--controller", "pid", "--backend", "numpy", "--duration", "0.05", "--json", str(j)]) == 0
    assert json.loads(j.read_text())["diverged"] is None
