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
from fnnsmc_cg.sim.metrics import METRIC_NAMES, compute_metrics, metrics_from_signals
from fnnsmc_cg.scenarios import get_scenario, scenario_from_dict
from fnnsmc_cg.sim.simulate import DIVERGED_ERROR, DIVERGED_TORQUE, EXIT_DIVERGED, simulate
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
    """The nominal scenario started at 1e4 rad/s: the Coriolis terms square the speed every sample
    (non-finite within a few samples without bounds)."""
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
    free = dict(error_bound=math.inf, torque_bound=math.inf)
    runs = {}
    for b in _BACKENDS:
        runs[b, "bound"] = simulate("pid", _blowup(), backend=b, chunk=50)
        runs[b, "free"] = simulate("pid", _blowup(), backend=b, chunk=50, **free)     # on past the bounds
        runs[b, "spin"] = simulate("pid", _spin(), backend=b, chunk=50, **free)
    return runs


def _first_beyond(r) -> tuple:
    """The oracle: the first sample of a run without bounds whose |e| or |tau| passes the default bounds."""
    over_e = np.abs(r.e) > DIVERGED_ERROR
    over_u = np.abs(r.tau) > DIVERGED_TORQUE
    k = int(np.argmax(over_e.any(axis=1) | over_u.any(axis=1)))
    assert over_e[k].any() or over_u[k].any(), "the run without bounds never passes them"
    return k, (f"e[{int(np.argmax(over_e[k]))}]" if over_e[k].any() else f"tau[{int(np.argmax(over_u[k]))}]")


@pytest.mark.slow
@pytest.mark.parametrize("backend", _BACKENDS)
def test_every_backend_stops_at_the_same_sample(blowup_runs, backend):
    r, free = blowup_runs[backend, "bound"], blowup_runs[backend, "free"]
    k, signal = _first_beyond(free)
    assert 0 < k < free.t.size
    assert r.diverged == {"t": free.t[k], "reason": "bound", "signal": signal}
    assert r.q.shape == (k, 2) and r.tau.shape == (k, 2) and r.log.shape[0] == k and r.t.size == k
    # up to the divergence it is the same run, and every recorded value is finite and inside the bounds
    np.testing.assert_array_equal(r.q, free.q[:k])
    np.testing.assert_array_equal(r.x_final, np.concatenate([free.q[k], free.qdot[k]]))
    assert np.abs(r.e).max() <= DIVERGED_ERROR and np.isfinite(r.log).all()
    # without bounds it goes non-finite later: the samples before are finite, x_final is not; the numpy
    # loop stops before it evaluates math.cos(inf)
    assert free.diverged["reason"] == "non-finite" and free.diverged["t"] == free.t.size * free.Ts
    assert np.isfinite(free.q).all() and np.isfinite(free.tau).all() and not np.isfinite(free.x_final).all()
    spin = blowup_runs[backend, "spin"]
    assert spin.diverged["reason"] == "non-finite" and np.isfinite(spin.q).all()
    assert not np.isfinite(spin.x_final).all()
    # every backend stops at the same sample for the same reason, with the same recorded samples
    ref = blowup_runs["vm", "bound"]
    assert r.diverged == ref.diverged and blowup_runs[backend, "spin"].diverged == blowup_runs["vm", "spin"].diverged
    np.testing.assert_allclose(r.q, ref.q, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.state_final, ref.state_final, rtol=1e-12, atol=1e-12)


def test_a_run_can_diverge_at_its_first_sample():
    # a torque bound below PID's first torque: diverged at t = 0, nothing recorded
    r = simulate("pid", "nominal", backend="vm", duration=0.05, torque_bound=1.0)
    assert r.diverged == {"t": 0.0, "reason": "bound", "signal": "tau[0]"} and r.q.shape == (0, 2)
    np.testing.assert_array_equal(r.x_final, get_scenario("nominal").x0)
    assert compute_metrics(r).rms_error == (math.inf, math.inf)


@pytest.mark.slow
def test_diverged_metrics_are_unbounded_and_windows_before_are_not(blowup_runs):
    r = blowup_runs["vm", "bound"]
    m = compute_metrics(r)
    assert m.diverged == r.diverged
    for name in METRIC_NAMES:
        vals = getattr(m, name)
        assert all(math.isnan(v) for v in vals) if name == "hf_energy_fraction" else vals == (math.inf, math.inf)
    half = (0.0, r.diverged["t"] / 2)
    before = compute_metrics(r, window=half)
    assert before.diverged is None and all(math.isfinite(v) for v in before.rms_error)
    after = compute_metrics(r, window=(0.3, None))       # no sample recorded there: still the divergence
    assert after.settling_time == (math.inf, math.inf) and after.diverged == r.diverged


@pytest.mark.slow
def test_metrics_only_run_diverges_alike(blowup_runs):
    ref = blowup_runs["vm", "bound"]
    half = (0.0, ref.diverged["t"] / 2)
    r = simulate("pid", _blowup(), backend="vm", chunk=50, log=False, windows=[half])
    assert r.diverged == ref.diverged and r.n_samples == ref.t.size and r.q.shape == (0, 2)
    np.testing.assert_array_equal(r.x_final, ref.x_final)
    assert compute_metrics(r).settling_time == (math.inf, math.inf)
    np.testing.assert_allclose(compute_metrics(r, window=half).rms_error,
                               compute_metrics(ref, window=half).rms_error, rtol=1e-12, atol=0)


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
    sc = _blowup(duration=0.2)
    path = tmp_path / "blowup.toml"
    path.write_text(sc.to_toml())
    j, c = tmp_path / "r.json", tmp_path / "r.csv"
    rc = main(["simulate", "--controller", "pid", "--scenario", str(path), "--backend", "numpy",
               "--json", str(j), "--csv", str(c)])
    cap = capsys.readouterr()
    ref = simulate("pid", sc, backend="numpy")                  # the same run through the API
    d, k = ref.diverged, ref.t.size
    assert rc == EXIT_DIVERGED == 3 and d["reason"] == "bound"
    assert cap.err.count("\n") == 1
    assert cap.err.startswith(f"fnnsmc-cg simulate: diverged: {d['signal']} is beyond its divergence bound "
                              f"at t = {d['t']:g} s")
    assert f"DIVERGED at t = {d['t']:g} s" in cap.out and "never" in cap.out
    doc = json.loads(j.read_text())
    assert doc["diverged"] == d and doc["samples"] == k
    assert doc["metrics"]["rms_error"] == ["inf", "inf"] and doc["metrics"]["settling_time"] == ["inf", "inf"]
    rows = list(csv.reader(c.open()))
    assert len(rows) == 1 + k and rows[-1][0] == repr(float(ref.t[-1]))


def test_cli_finished_run_says_not_diverged(tmp_path):
    j = tmp_path / "r.json"
    assert main(["simulate", "--controller", "pid", "--backend", "numpy", "--duration", "0.05", "--json", str(j)]) == 0
    assert json.loads(j.read_text())["diverged"] is None
