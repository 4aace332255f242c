"""The metrics-only mode (log=False) and the per-process memo of built and loaded chunk Functions."""
import math

import numpy as np
import pytest

from codegen import compile as cg
from fnnsmc_cg import presets
from fnnsmc_cg.sim import simulate as sim
from fnnsmc_cg.sim.metrics import METRIC_NAMES, MetricsStream, compute_metrics
from symbolic.errors import ConfigError

HAVE_CC = cg.compiler_available()


@pytest.mark.slow
@pytest.mark.parametrize("cname", ["pid", "fnnsmc"])
def test_metrics_only_equals_the_logged_metrics(cname):
    ctrl = presets.get_controller(cname)
    logged = sim.simulate(ctrl, "disturbance", backend="vm", duration=4.0, chunk=300)
    only = sim.simulate(ctrl, "disturbance", backend="vm", duration=4.0, chunk=300, log=False,
                        windows=[(3.0, None), (0.5, 2.25)])
    assert not only.logged and only.q.shape == (0, 2) and only.n_samples == 4000 and only.duration == 4.0
    np.testing.assert_array_equal(only.x_final, logged.x_final)
    np.testing.assert_array_equal(only.state_final, logged.state_final)
    for w in (None, (3.0, None), (0.5, 2.25)):
        a, b = compute_metrics(logged, window=w), compute_metrics(only, window=w)
        assert a.window == b.window
        for name in METRIC_NAMES:
            if name == "hf_energy_fraction":          # needs the whole signal: nan in this mode
                assert all(math.isnan(v) for v in getattr(b, name))
                continue
            # the same sums in another order (chunk by chunk): a few ulps
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-13, atol=0, err_msg=name)


def test_stream_matches_signals_on_odd_chunks():
    rng = np.random.default_rng(3)
    Ts, N = 1e-3, 997
    t = np.arange(N) * Ts
    e = 0.02 * np.exp(-t)[:, None] * rng.standard_normal((N, 2))
    tau = rng.standard_normal((N, 2))
    from fnnsmc_cg.sim.metrics import metrics_from_signals
    for w in (None, (0.1005, 0.7), (0.5, None)):
        st = MetricsStream(2, N, Ts, window=w, hold=0.05)
        for a in range(0, N, 61):
            st.add(a, e[a:a + 61], tau[a:a + 61])
        got, ref = st.result(), metrics_from_signals(t, e, tau, Ts, window=w, hold=0.05)
        for name in METRIC_NAMES[:-1]:
            np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=1e-13, atol=0, err_msg=name)


def test_metrics_only_bad_requests():
    with pytest.raises(ConfigError, match=r"windows: only for the metrics-only mode"):
        sim.simulate("pid", "nominal", backend="vm", duration=0.01, windows=[(0.0, None)])
    with pytest.raises(ConfigError, match=r"window: expected at least one sample in \[5.0, None\]"):
        sim.simulate("pid", "nominal", backend="vm", duration=0.01, log=False, windows=[(5.0, None)])
    with pytest.raises(ConfigError, match=r"log: expected True or False"):
        sim.simulate("pid", "nominal", backend="vm", duration=0.01, log=0)
    r = sim.simulate("pid", "nominal", backend="vm", duration=0.01, log=False)
    with pytest.raises(ConfigError, match=r"window: a metrics-only run \(log=False\) has the metrics it was asked"):
        compute_metrics(r, window=(0.0, 0.005))
    with pytest.raises(ConfigError, match=r"a metrics-only run"):
        compute_metrics(r, band=0.1)


def test_cli_no_log_conflicts_are_one_line(tmp_path, capsys):
    from fnnsmc_cg.cli import main
    rc = main(["simulate", "--controller", "pid", "--no-log", "--csv", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--no-log: records nothing, so it cannot write --csv" in err
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_CC, reason="no C compiler: nothing is compiled, so nothing to memoise")
def test_a_warm_call_builds_and_compiles_nothing(monkeypatch, tmp_path):
    ctrl = presets.get_controller("pid")
    sim.simulate(ctrl, "nominal", duration=0.02)
    calls, built = [], []
    real = sim.compile_loop
    monkeypatch.setattr(sim, "compile_loop", lambda f, **kw: calls.append(f.name()) or real(f, **kw))
    real_sample = sim.sample_for
    monkeypatch.setattr(sim, "sample_for", lambda *a: built.append(a) or real_sample(*a))
    a = sim.simulate(ctrl, "nominal", duration=0.05)
    b = sim.simulate(ctrl, "nominal", duration=0.03)           # another duration: the same library
    d = sim.simulate(ctrl, "nominal", duration=0.05, chunk=7)  # another chunk: the same loop too
    assert calls == [] and built == [] and a.backend == b.backend == d.backend == "c"
    np.testing.assert_array_equal(a.q[:30], b.q)
    np.testing.assert_array_equal(a.q, d.q)
    # another compile environment (here the cache directory) is another entry, built and compiled
    # again (into the new cache directory)
    monkeypatch.setenv(cg.CACHE_ENV, str(tmp_path / "cache"))
    c = sim.simulate(ctrl, "nominal", duration=0.05, chunk=25)
    sim.simulate(ctrl, "nominal", duration=0.04, chunk=25)
    assert len(calls) == 1 and len(built) == 1 and c.backend == "c"
    assert len(list((tmp_path / "cache").glob("*_loop_*.so"))) == 1
    np.testing.assert_array_equal(c.q, a.q)
    sim.clear_memo()
    sim.simulate(ctrl, "nominal", duration=0.05, chunk=25)
    assert len(calls) == 2 and len(built) == 2


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_CC, reason="no C compiler: the library that serves every gain is not built here")
def test_run_time_params_one_library_for_any_gains(monkeypatch):
    ctrl = presets.get_controller("pid")
    base = sim.simulate(ctrl, "nominal", duration=0.3)
    same = sim.simulate(ctrl, "nominal", duration=0.3, params=ctrl.p0)       # the params-input library
    # p0 baked in vs p0 as an input: the same operations up to constant folding (ulps)
    np.testing.assert_allclose(same.q, base.q, rtol=0, atol=1e-13)
    calls = []
    real = sim.compile_loop
    monkeypatch.setattr(sim, "compile_loop", lambda f, **kw: calls.append(f.name()) or real(f, **kw))
    stiff = ctrl.param_vector(Kp=2.0 * ctrl.p0[ctrl.param_index("Kp[0]")])
    a = sim.simulate(ctrl, "nominal", duration=0.3, params=stiff)
    # (Kd = 750 on both joints would diverge: the sampled derivative loop of joint 2 goes unstable
    # at 11 ms, |tau[1]| > 1e6 N m, a diverged result like any other)
    b = sim.simulate(ctrl, "nominal", duration=0.3, params=ctrl.param_vector({"Kd[0]": 600.0}))
    assert calls == [] and a.backend == b.backend == "c" and a.diverged is None and b.diverged is None
    assert np.abs(a.q - base.q).max() > 1e-4 and np.abs(b.q - a.q).max() > 1e-4
    ref = sim.simulate(ctrl, "nominal", backend="numpy", duration=0.3, params=stiff)
    np.testing.assert_allclose(a.q, ref.q, rtol=0, atol=1e-10)       # the NumPy twin takes them too
    with pytest.raises(ConfigError, match=r"params: Kp\[0\] = -1.0 is outside its valid range"):
        sim.simulate(ctrl, "nominal", duration=0.3, params=ctrl.param_vector({"Kp[0]": -1.0}))
