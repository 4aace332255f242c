"""Closed-loop sample vs a hand loop, backend agreement, the compiler fallback, the CLI."""
import csv
import json
import warnings

import numpy as np
import pytest

from codegen import compile as cg
from fnnsmc_cg import presets
from fnnsmc_cg.cli import main
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import SimulationResult, simulate
from symbolic import paper_data
from symbolic.model import robot
from symbolic.control.closed_loop import closed_loop_sample
from symbolic.control.controller import step_call
from symbolic.errors import ConfigError, ModelError
from symbolic.jsonable import NONFINITE

from tolerances import AGREE_Q_ATOL, AGREE_QDOT_ATOL, AGREE_TAU_ATOL, ROUNDOFF_ATOL, ROUNDOFF_RTOL

HAVE_CC = cg.compiler_available()
needs_cc = pytest.mark.skipif(not HAVE_CC, reason="no C compiler (cc/gcc or $FNNSMC_CC) on this machine")

# -- the closed-loop sample against a loop written out by hand -------------------------------


def _hand_sample(ctrl, plant, sc, t, x, state, n_sub):
    n = ctrl.n
    qd, qdd, qddd = (np.array(v).ravel() for v in sc.reference_function()(t))
    tau, sn, log = (np.array(v).ravel() for v in step_call(ctrl, t, x[:n], x[n:], qd, qdd, qddd, state))
    de = sc.disturbance_function()
    h = ctrl.Ts / n_sub

    def f(ts, xs):
        return np.concatenate([xs[n:], np.array(plant.forward(xs[:n], xs[n:], tau, de(ts))).ravel()])
    for j in range(n_sub):
        tj = t + j * h
        k1 = f(tj, x)
        k2 = f(tj + h / 2, x + h / 2 * k1)
        k3 = f(tj + h / 2, x + h / 2 * k2)
        k4 = f(tj + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x, sn, tau, log


@pytest.mark.parametrize("n_sub", [1, 3])
@pytest.mark.parametrize("cname", ["pid", "fnnsmc"])
@pytest.mark.parametrize("sname", ["nominal", "disturbance"])
def test_closed_loop_sample_matches_hand_loop(cname, sname, n_sub):
    ctrl = presets.get_controller(cname)
    sc = get_scenario(sname)
    plant = sc.plant()
    f = closed_loop_sample(ctrl, plant, sc.reference_function(), sc.disturbance_function(), n_sub)
    assert f.name() == f"{ctrl.name}_sample"
    assert [f.name_in(i) for i in range(3)] == ["t", "x", "state"]
    assert [f.name_out(i) for i in range(4)] == ["x_next", "state_next", "tau", "log"]
    rng = np.random.default_rng(6)
    for t in (0.0, 2.9995, 3.0, 7.3):    # 2.9995: a stage time crosses the 3 s switch-on inside the sample
        x = np.concatenate([rng.uniform(-0.5, 0.5, 2), rng.uniform(-2, 2, 2)])
        state = ctrl.x0 + (rng.uniform(-0.01, 0.01, ctrl.n_state) if cname == "fnnsmc" else rng.uniform(-1, 1, ctrl.n_state))
        got = [np.array(v).ravel() for v in f(t, x, state)]
        for a, b in zip(got, _hand_sample(ctrl, plant, sc, t, x, state, n_sub)):
            np.testing.assert_allclose(a, b, rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)


def test_closed_loop_sample_bad_input():
    ctrl = presets.get_controller("pid")
    sc = get_scenario("nominal")
    ref, de = sc.reference_function(), sc.disturbance_function()
    with pytest.raises(ConfigError, match=r"plant: expected 2 joints like the controller"):
        closed_loop_sample(ctrl, robot.planar_arm([1, 1, 1], [1, 1, 1]), ref, de, 1)
    with pytest.raises(ConfigError, match=r"n_sub: expected an integer >= 1"):
        closed_loop_sample(ctrl, sc.plant(), ref, de, 0)
    with pytest.raises(ConfigError, match=r"reference: expected 3 output\(s\) of shape \(2, 1\)"):
        closed_loop_sample(ctrl, sc.plant(), de, de, 1)
    with pytest.raises(ConfigError, match=r"disturbance: expected a casadi.Function"):
        closed_loop_sample(ctrl, sc.plant(), ref, lambda t: 0, 1)
    with pytest.raises(ConfigError, match=r"controller: expected a Controller"):
        closed_loop_sample("pid", sc.plant(), ref, de, 1)


# -- backends agree -------------------------------------------------------------------------------

_BACKENDS = ["vm", "numpy"] + (["c"] if HAVE_CC else [])


@pytest.fixture(scope="module")
def runs(paper_run):
    """The 10 s nominal runs of PID and FNN-SMC on every backend (shared with other files via conftest)."""
    return {(cname, b): paper_run(cname, "nominal", b) for cname in ("pid", "fnnsmc") for b in _BACKENDS}


@pytest.mark.slow
@pytest.mark.parametrize("pair", [("vm", "numpy"), ("vm", "c"), ("c", "numpy")], ids="-".join)
@pytest.mark.parametrize("cname", ["pid", "fnnsmc"])
def test_backends_agree_over_10_s(runs, cname, pair):
    if "c" in pair and not HAVE_CC:
        pytest.skip("no C compiler (cc/gcc or $FNNSMC_CC): the 'c' backend cannot be checked here")
    a, b = runs[cname, pair[0]], runs[cname, pair[1]]
    assert (a.backend, b.backend) == pair
    assert a.q.shape == (10000, 2) and a.t[-1] == pytest.approx(9.999, abs=1e-12)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=AGREE_Q_ATOL)
    np.testing.assert_allclose(a.qdot, b.qdot, rtol=0, atol=AGREE_QDOT_ATOL)
    np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=AGREE_TAU_ATOL)
    np.testing.assert_allclose(a.x_final, b.x_final, rtol=0, atol=AGREE_QDOT_ATOL)
    np.testing.assert_allclose(a.state_final, b.state_final, rtol=0, atol=AGREE_TAU_ATOL)
    np.testing.assert_allclose(a.log, b.log, rtol=0, atol=AGREE_TAU_ATOL)
    if pair == ("vm", "c"):
        # the compiled loop evaluates the VM's expression graph, operation for operation: the same bits
        for field in ("q", "qdot", "tau", "log", "q_des", "qdot_des", "x_final", "state_final"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


@pytest.mark.slow
def test_result_records_the_convention(runs):
    r = runs["fnnsmc", "vm"]
    sc = get_scenario("nominal")
    np.testing.assert_array_equal(r.t, np.arange(10000) * 1e-3)
    q_des, qdot_des, _ = sc.reference_numpy(r.t)
    # 1e-14: the reference from the loop (CasADi sin) vs numpy sin of the same argument
    np.testing.assert_allclose(r.q_des, q_des, rtol=0, atol=1e-14)
    np.testing.assert_allclose(r.qdot_des, qdot_des, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(r.q[0], paper_data.Q0)
    np.testing.assert_array_equal(r.qdot[0], paper_data.QDOT0)
    np.testing.assert_array_equal(r.signal("e[0]"), r.log[:, r.log_names.index("e[0]")])
    np.testing.assert_allclose(r.signal("e[1]"), r.e[:, 1], rtol=0, atol=0)
    assert r.signal("V").shape == (10000,) and r.signal("W_norm")[0] == 0.0
    with pytest.raises(ConfigError, match=r"name: expected one of the log names"):
        r.signal("nope")
    assert r.controller == "paper_fnnsmc" and r.scenario == "nominal" and r.Ts == 1e-3 and r.n_sub == 1


@pytest.mark.parametrize("backend", ["vm"] + (["c"] if HAVE_CC else []))
def test_chunking_and_padding_do_not_change_the_run(backend):
    ctrl = presets.get_controller("fnnsmc")
    whole = simulate(ctrl, "disturbance", backend="vm", duration=0.137, chunk=1000)
    parts = simulate(ctrl, "disturbance", backend=backend, duration=0.137, chunk=40)   # 4 chunks, last padded
    assert parts.backend == backend and parts.t.size == 137
    for field in ("q", "qdot", "tau", "log", "x_final", "state_final", "q_des"):
        # identical operations in the same order: bit-for-bit in the VM, ulps in C
        np.testing.assert_allclose(getattr(parts, field), getattr(whole, field), rtol=0, atol=1e-13)


def test_plant_override_and_payload_differ():
    ctrl = presets.get_controller("pid")
    base = simulate(ctrl, "nominal", backend="vm", duration=0.5)
    heavy = simulate(ctrl, "nominal", backend="vm", duration=0.5, plant=robot.paper_arm(2.0, name="heavy"))
    pay = simulate(ctrl, "payload", backend="vm", duration=0.5)
    np.testing.assert_allclose(heavy.q, pay.q, rtol=0, atol=1e-15)
    assert np.abs(base.q - pay.q).max() > 1e-3


@pytest.mark.parametrize("kwargs, match", [
    (dict(backend="gpu"), r"backend: expected one of c, vm, numpy"),
    (dict(duration=-1.0), r"duration: expected a time > 0 s"),
    (dict(duration=1e-5), r"duration: expected at least one sample"),
    (dict(n_sub=0), r"n_sub: expected an integer >= 1"),
    (dict(controller="lqr"), r"controller: expected one of pid, af, fnnsmc, smc, ct"),
    (dict(controller=3), r"controller: expected a Controller or a preset name"),
    (dict(scenario="calm"), r"scenario: expected one of nominal, payload, disturbance"),
    (dict(controller="ct", backend="numpy"), r"backend: 'numpy' implements only the controllers pid, fnnsmc"),
    (dict(backend="numpy", plant=robot.paper_arm()), r"backend: 'numpy' simulates only the paper arm"),
])
def test_simulate_bad_input(kwargs, match):
    args = dict(controller="pid", scenario="nominal", backend="vm", duration=0.01) | kwargs
    with pytest.raises(ConfigError, match=match):
        simulate(args.pop("controller"), args.pop("scenario"), **args)


@pytest.mark.parametrize("plant, match", [
    (robot.planar_arm([1, 1, 1], [1, 1, 1]), r"plant: expected a RobotModel with 2 joints, got 'planar_arm' with 3"),
    ("paper", r"plant: expected a RobotModel, got str"),
])
@pytest.mark.parametrize("backend", ["vm", "c"])
def test_simulate_bad_plant_is_a_model_error(plant, match, backend):
    # the rule of symbolic.errors: a model/plant argument is robot-model content -> ModelError
    with pytest.raises(ModelError, match=match):
        simulate("pid", "nominal", backend=backend, duration=0.01, plant=plant)


@pytest.mark.skipif(not HAVE_CC, reason="no C compiler: the fallback path is what runs anyway")
def test_missing_compiler_falls_back_to_vm_with_a_warning(monkeypatch, tmp_path):
    monkeypatch.setenv(cg.CC_ENV, str(tmp_path / "no-such-cc"))
    monkeypatch.setenv(cg.CACHE_ENV, str(tmp_path / "cache"))   # a fresh cache: nothing compiled before
    with pytest.warns(RuntimeWarning, match=r"backend 'c': .*no-such-cc.*falling back to the CasADi VM"):
        r = simulate("pid", "nominal", backend="c", duration=0.05)
    assert r.backend == "vm"
    ref = simulate("pid", "nominal", backend="vm", duration=0.05)
    np.testing.assert_array_equal(r.q, ref.q)


@needs_cc
def test_c_backend_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert simulate("pid", "nominal", backend="c", duration=0.01).backend == "c"


# -- CLI ------------------------------------------------------------------------------------------

@pytest.mark.slow
def test_cli_json_csv_plot(tmp_path, capsys):
    j, c, p = tmp_path / "r.json", tmp_path / "r.csv", tmp_path / "r.png"
    # backend c: the library the paper runs compile (3.5 s of the VM took 8 s of this test)
    backend = "c" if HAVE_CC else "vm"
    rc = main(["simulate", "--controller", "fnnsmc", "--scenario", "disturbance", "--backend", backend,
               "--duration", "3.5", "--json", str(j), "--csv", str(c), "--plot", str(p)])
    assert rc == 0
    out = capsys.readouterr().out
    assert "rms_error" in out and f"backend {backend}" in out
    doc = json.loads(j.read_text())
    assert {"controller", "scenario", "backend", "metrics", "diverged"} <= set(doc) and doc["diverged"] is None
    assert (doc["controller"], doc["scenario"], doc["backend"]) == ("fnnsmc", "disturbance", backend)
    from fnnsmc_cg.sim.metrics import METRIC_NAMES
    assert set(doc["metrics"]) == set(METRIC_NAMES)
    for name, vals in doc["metrics"].items():
        # the one JSON rule: numbers, or "inf" / "-inf" / "nan" for the non-finite ones (never null)
        assert len(vals) == 2 and all(isinstance(v, float) or v in NONFINITE for v in vals), name
    assert doc["windows"][0]["window"] == [3.0, None] and set(doc["windows"][0]["metrics"]) == set(METRIC_NAMES)
    rows = list(csv.reader(c.open()))
    assert rows[0][:3] == ["t", "q[0]", "q[1]"] and len(rows) == 3501 and "W_norm" in rows[0]
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_toml_scenario(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(get_scenario("nominal", duration=0.2).to_toml().replace('name = "nominal"', 'name = "short"'))
    j = tmp_path / "r.json"
    assert main(["simulate", "--controller", "pid", "--scenario", str(path), "--backend", "numpy",
                 "--json", str(j)]) == 0
    doc = json.loads(j.read_text())
    assert doc["scenario"] == "short" and doc["samples"] == 200 and doc["backend"] == "numpy"


@pytest.mark.parametrize("argv, match", [
    (["--controller", "lqr", "--scenario", "nominal"], "controller: expected one of pid, af, fnnsmc, smc, ct"),
    (["--controller", "pid", "--scenario", "/nonexistent/x.toml"], "scenario: TOML file"),
    (["--controller", "pid", "--scenario", "nominal", "--duration=-1"], "duration: expected a time > 0 s"),
    (["--controller", "pid", "--scenario", "nominal", "--duration", "nan"], "duration: expected a time > 0 s"),
    (["--controller", "ct", "--scenario", "nominal", "--backend", "numpy"], "backend: 'numpy' implements only"),
])
def test_cli_bad_input_exit_2_one_line(argv, match, capsys):
    rc = main(["simulate", *argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and match in err and err.startswith("fnnsmc-cg simulate: error:")


def test_progress_per_chunk():
    calls = []
    simulate("pid", "nominal", backend="vm", duration=0.25, chunk=100, progress=lambda d, n: calls.append((d, n)))
    assert calls == [(100, 250), (200, 250), (250, 250)]
    import io

    from fnnsmc_cg.cli.simulate import ProgressLine
    buf = io.StringIO()
    simulate("pid", "nominal", backend="vm", duration=0.2, chunk=100, progress=ProgressLine(after=0.0, stream=buf))
    assert buf.getvalue().splitlines() == ["simulate: 100/200 samples (50%)", "simulate: 200/200 samples (100%)"]


def test_every_backend_has_one_run_function():
    from fnnsmc_cg.sim import simulate as sim
    assert tuple(sim._BACKEND_RUNS) == sim.BACKENDS
    assert len(set(sim._BACKEND_RUNS.values())) == len(sim.BACKENDS)


def test_result_type_fields():
    r = simulate("pid", "nominal", backend="vm", duration=0.01)
    assert isinstance(r, SimulationResult)
    assert r.tau.shape == (10, 2) and r.log.shape == (10, 6) and r.x_final.shape == (4,)   # e, edot, sat


def test_duration_cap_is_a_config_error():
    with pytest.raises(ConfigError, match="duration: expected at most 1e\\+07 samples"):
        simulate("pid", "nominal", backend="vm", duration=2e4)
