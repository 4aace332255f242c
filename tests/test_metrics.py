"""Metrics against hand-computed values on synthetic signals."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from fnnsmc_cg.sim.metrics import METRIC_NAMES, compute_metrics, metrics_from_signals
from symbolic.errors import ConfigError
from symbolic.jsonable import from_jsonable

TS = 1e-3
N = 4000                      # 4 s: an integer number of periods of every sine below
T = np.arange(N) * TS
# 1e-12: sums of 4000 O(1) terms in double precision (error ~ N * eps ~ 1e-12 relative).
RTOL = 1e-12


def _two(x, y):
    return np.column_stack([x, y])


def test_sine_rms_max_and_constant_signals():
    A, f = 0.3, 2.0
    e = _two(A * np.sin(2 * np.pi * f * T), np.full(N, -0.05))
    tau = _two(np.full(N, 2.0), 5.0 * np.cos(2 * np.pi * f * T))
    m = metrics_from_signals(T, e, tau, TS)
    # mean of sin^2 over whole periods on a uniform grid is exactly 1/2
    np.testing.assert_allclose(m.rms_error, [A / math.sqrt(2), 0.05], rtol=RTOL)
    np.testing.assert_allclose(m.max_error, [A * np.abs(np.sin(2 * np.pi * f * T)).max(), 0.05], rtol=RTOL)
    np.testing.assert_allclose(m.rms_torque, [2.0, 5.0 / math.sqrt(2)], rtol=RTOL)
    np.testing.assert_allclose(m.max_torque, [2.0, 5.0], rtol=RTOL)
    # integral of tau^2 over 4 s: 4 * 4 = 16 and 25 / 2 * 4 = 50 (rectangle rule exact for these sums)
    np.testing.assert_allclose(m.control_energy, [16.0, 50.0], rtol=RTOL)
    # IAE of a constant 0.05 over 4 s = 0.2; of A |sin| -> 2 A / pi * 4 s up to the rectangle rule,
    # whose relative error on |sin| (kinks at the zeros) is below (2 pi f Ts)^2 = 1.6e-4
    np.testing.assert_allclose(m.iae[1], 0.2, rtol=RTOL)
    np.testing.assert_allclose(m.iae[0], 2 * A / math.pi * 4.0, rtol=1.6e-4)
    # ITAE of a constant c: c Ts^2 sum k = c Ts^2 N (N - 1) / 2
    np.testing.assert_allclose(m.itae[1], 0.05 * TS**2 * N * (N - 1) / 2, rtol=RTOL)


def test_settling_time_exponential_never_and_always():
    e = _two(np.exp(-T), np.ones(N) * 0.5)
    m = metrics_from_signals(T, e, np.zeros((N, 2)), TS, band=0.01)
    # exp(-t) < 0.01 for t > ln 100 = 4.605...: not within 4 s -> never (inf -> "inf" in JSON)
    assert m.settling_time == (math.inf, math.inf)
    assert m.to_dict()["settling_time"] == ["inf", "inf"]
    m = metrics_from_signals(T, e, np.zeros((N, 2)), TS, band=0.1)
    # exp(-t_k) < 0.1 first for t_k > ln 10; the settling time is the first sample after the last violation
    k = int(np.flatnonzero(np.exp(-T) >= 0.1)[-1]) + 1
    assert m.settling_time[0] == pytest.approx(T[k], abs=0) and T[k] - math.log(10) <= TS
    assert m.settling_time[1] == math.inf
    m = metrics_from_signals(T, e, np.zeros((N, 2)), TS, band=2.0)
    assert m.settling_time == (0.0, 0.0)


def test_settling_needs_the_hold_time():
    # |e| enters the band only 17 ms before the end: no settling with the 1 s hold, settled without
    e = _two(np.where(T < T[-1] - 0.017, 0.05, 0.001), np.where(T < 2.0, 0.05, 0.001))
    m = metrics_from_signals(T, e, np.zeros((N, 2)), TS, band=0.01)
    assert m.settling_time[0] == math.inf
    assert m.settling_time[1] == pytest.approx(2.0, abs=TS)  # 2 s inside the band >= 1 s
    m0 = metrics_from_signals(T, e, np.zeros((N, 2)), TS, band=0.01, hold=0.0)
    assert m0.settling_time[0] == pytest.approx(T[-1] - 0.017, abs=1.5 * TS)
    m3 = metrics_from_signals(T, e, np.zeros((N, 2)), TS, band=0.01, hold=2.5)
    assert m3.settling_time == (math.inf, math.inf)
    with pytest.raises(ConfigError, match="hold: expected a number >= 0"):
        metrics_from_signals(T, e, np.zeros((N, 2)), TS, hold=-1.0)


def test_max_error_last_half_on_a_ramp():
    e = _two(1.0 - T / 4.0, T)
    m = metrics_from_signals(T, e, np.zeros((N, 2)), TS)
    # second half: t_k >= 2 s -> joint 1: 1 - 2/4 = 0.5 (at t = 2 s), joint 2: the last sample 3.999
    np.testing.assert_allclose(m.max_error_last_half, [0.5, T[-1]], rtol=RTOL)


def test_chattering_index_and_hf_fraction():
    alt = np.where(np.arange(N) % 2 == 0, 1.0, -1.0)               # switching at the sample rate
    lo = np.sin(2 * np.pi * 1.0 * T)                                # 1 Hz
    hi = np.sin(2 * np.pi * 100.0 * T)                              # 100 Hz, same amplitude
    m = metrics_from_signals(T, np.zeros((N, 2)), _two(alt, lo + hi), TS, cutoff_hz=20.0)
    np.testing.assert_allclose(m.chattering_index[0], 2.0, rtol=RTOL)
    # whole periods -> each sine sits in one FFT bin: energy split 1:1, all of alt is at 500 Hz
    np.testing.assert_allclose(m.hf_energy_fraction, [1.0, 0.5], rtol=1e-10)
    expect = np.abs(np.diff(lo + hi)).mean()
    np.testing.assert_allclose(m.chattering_index[1], expect, rtol=RTOL)
    smooth = metrics_from_signals(T, np.zeros((N, 2)), _two(lo, np.full(N, 3.0)), TS)
    np.testing.assert_allclose(smooth.hf_energy_fraction, [0.0, 0.0], atol=1e-20)


def test_window_counts_only_its_samples():
    e = _two(np.where(T < 3.0, 1.0, 0.02), np.where(T < 3.0, 0.0, -0.5))
    tau = _two(np.where(T < 3.0, 10.0, 1.0), np.zeros(N))
    m = metrics_from_signals(T, e, tau, TS, window=(3.0, None), band=0.05)
    k = int(np.sum(T < 3.0))
    np.testing.assert_allclose(m.rms_error, [0.02, 0.5], rtol=RTOL)
    np.testing.assert_allclose(m.iae, [0.02 * (N - k) * TS, 0.5 * (N - k) * TS], rtol=RTOL)
    np.testing.assert_allclose(m.max_torque, [1.0, 0.0], rtol=RTOL)
    assert m.settling_time == (T[k], math.inf) and m.window == (3.0, None)
    whole = metrics_from_signals(T, e, tau, TS)
    np.testing.assert_allclose(whole.max_torque, [10.0, 0.0], rtol=RTOL)
    part = metrics_from_signals(T, e, tau, TS, window=(1.0, 2.0))
    np.testing.assert_allclose(part.rms_error, [1.0, 0.0], rtol=RTOL)


def test_to_dict_is_json_and_complete():
    m = metrics_from_signals(T, np.ones((N, 2)), np.ones((N, 2)), TS)
    d = m.to_dict()
    assert list(d) == list(METRIC_NAMES)
    assert all(len(v) == 2 for v in d.values())
    json.dumps(d, allow_nan=False)
    assert m.settings() == {"window": [0.0, None], "band": 0.01, "cutoff_hz": 20.0, "hold": 1.0}


def test_to_dict_follows_the_one_json_rule():
    # inf, -inf and nan stay distinguishable ("inf", "-inf", "nan"), and read back to the floats
    m = metrics_from_signals(T, np.ones((N, 2)), np.ones((N, 2)), TS)
    m = replace(m, settling_time=(math.inf, -math.inf), hf_energy_fraction=(math.nan, 0.25))
    d = json.loads(json.dumps(m.to_dict(), allow_nan=False))
    assert d["settling_time"] == ["inf", "-inf"] and d["hf_energy_fraction"] == ["nan", 0.25]
    back = from_jsonable(d)
    assert back["settling_time"] == [math.inf, -math.inf] and math.isnan(back["hf_energy_fraction"][0])


def test_compute_metrics_uses_result_fields():
    class R:
        t = T
        q_des = _two(np.ones(N), np.zeros(N))
        q = _two(np.zeros(N), np.zeros(N))
        tau = np.zeros((N, 2))
        Ts = TS
    m = compute_metrics(R())
    np.testing.assert_allclose(m.rms_error, [1.0, 0.0], rtol=RTOL)


@pytest.mark.parametrize("kwargs, match", [
    (dict(Ts=0.0), r"Ts: expected a number > 0"),
    (dict(band=-0.1), r"band: expected a number > 0"),
    (dict(cutoff_hz=float("nan")), r"cutoff_hz: expected a number > 0"),
    (dict(window=(20.0, None)), r"window: expected at least one sample"),
    (dict(window=(2.0, 1.0)), r"window: expected t_end > t_start"),
    (dict(window=3.0), r"window: expected \(t_start, t_end or None\)"),
    (dict(tau=np.zeros((N, 3))), r"e: expected e and tau of shape"),
])
def test_bad_input(kwargs, match):
    args = dict(t=T, e=np.zeros((N, 2)), tau=np.zeros((N, 2)), Ts=TS) | kwargs
    with pytest.raises(ConfigError, match=match):
        metrics_from_signals(args.pop("t"), args.pop("e"), args.pop("tau"), args.pop("Ts"), **args)
