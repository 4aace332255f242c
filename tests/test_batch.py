"""Batch rollouts (fnnsmc_cg.sim.batch) and the parametric plant (symbolic.model.plant_params)."""
from dataclasses import replace

import numpy as np
import pytest

import codegen.compile
from fnnsmc_cg.sim.batch import BatchRollout, plant_models
from fnnsmc_cg.sim.metrics import compute_metrics
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import simulate
from symbolic.model import robot
from symbolic.errors import ConfigError, ModelError
from symbolic.model.plant_params import PLANT_PARAM_DEFAULTS, parametric_plant

#: The affine payload form M0 + m (M1 - M0) rounds differently from M at m: a few ulps per sample.
RTOL_AFFINE = 1e-12
#: Batch (compiled) against simulate() (VM) over a 0.5 s closed loop: rounding differences grow
#: through the adaptive laws and the sign friction, but stay far below this.
RTOL_LOOP, ATOL_LOOP = 1e-9, 1e-12
DURATION = 0.5


def _varied(sc, payload, friction_scale, disturbance_scale, q0=None):
    """The scenario that simulate() runs for one parameter set."""
    return replace(sc, payload=payload, coulomb=tuple(friction_scale * c for c in sc.coulomb),
                   q0=sc.q0 if q0 is None else tuple(q0),
                   disturbances=tuple(replace(d, amplitude=tuple(disturbance_scale * a for a in d.amplitude))
                                      for d in sc.disturbances))


@pytest.fixture(scope="module")
def fnnsmc_batch():
    return BatchRollout("fnnsmc", "nominal", duration=DURATION, threads=2)


def _points(n, rng, k=5):
    return [(rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n), rng.uniform(-1, 1, n))
            for _ in range(k)]


@pytest.mark.slow
def test_parametric_paper_arm_equals_paper_arm():
    rng = np.random.default_rng(1)
    pp = parametric_plant(robot.paper_arm(0.0), robot.paper_arm(1.0))
    for payload in (0.7, 4.3):
        arm = robot.paper_arm(payload)
        for q, qd, tau, de in _points(2, rng, 3):
            got = np.array(pp.forward_p(q, qd, tau, de, [payload, 1.0, 1.0])).ravel()
            np.testing.assert_allclose(got, arm.eval_forward(q, qd, tau, de), rtol=RTOL_AFFINE, atol=1e-12)
    q, qd, tau, de = _points(2, rng, 1)[0]    # theta = (0, 1, 1) is the payload-0 arm bit for bit
    np.testing.assert_array_equal(np.array(pp.forward_p(q, qd, tau, de, PLANT_PARAM_DEFAULTS)).ravel(),
                                  robot.paper_arm(0.0).eval_forward(q, qd, tau, de))


@pytest.mark.slow
def test_parametric_chain_tool_payload_and_scales():
    """A 3-joint chain with a flange payload off the axis; friction and disturbance scales."""
    rng = np.random.default_rng(2)
    base = robot.planar_arm((1.0, 0.8, 0.5), (0.5, 0.4, 0.3), friction=robot.Friction((0.3, 0.2, 0.1),
                                                                                        (0.05, 0.02, 0.01)))
    com = (0.05, 0.02, 0.0)
    pp = parametric_plant(base.with_tool_payload(0.0, com), base.with_tool_payload(1.0, com))
    m, sf, sd = 2.4, 0.6, 1.8
    arm = base.with_tool_payload(m, com).with_friction(
        robot.Friction(tuple(sf * c for c in base.friction.coulomb), tuple(sf * v for v in base.friction.viscous)))
    for q, qd, tau, de in _points(3, rng):
        got = np.array(pp.forward_p(q, qd, tau, de, [m, sf, sd])).ravel()
        np.testing.assert_allclose(got, arm.eval_forward(q, qd, tau, sd * de), rtol=RTOL_AFFINE, atol=1e-10)


@pytest.mark.slow
def test_parametric_plant_rejects_models_that_differ_in_friction():
    with pytest.raises(ModelError, match="model1: expected the friction of model0"):
        parametric_plant(robot.paper_arm(0.0), robot.paper_arm(1.0, friction="tanh"))
    with pytest.raises(ModelError, match="model1"):
        parametric_plant(robot.paper_arm(0.0), "paper")


@pytest.mark.slow
def test_batch_equals_simulate_per_parameter_set(fnnsmc_batch):
    sc = get_scenario("nominal", duration=DURATION)
    sets = [(*PLANT_PARAM_DEFAULTS, None), (2.0, 0.5, 2.0, (0.2, -0.05)), (3.5, 1.6, 0.0, (0.0, 0.1))]
    theta = np.array([s[:3] for s in sets])
    x0 = np.array([np.r_[sc.q0 if s[3] is None else s[3], sc.qdot0] for s in sets])
    res = fnnsmc_batch.run(theta=theta, x0=x0)
    assert res.q.shape == (3, int(round(DURATION / 1e-3)), 2)
    for b, (m, sf, sd, q0) in enumerate(sets):
        ref = simulate("fnnsmc", _varied(sc, m, sf, sd, q0), backend="vm")
        np.testing.assert_allclose(res.q[b], ref.q, rtol=RTOL_LOOP, atol=ATOL_LOOP)
        np.testing.assert_allclose(res.tau[b], ref.tau, rtol=RTOL_LOOP, atol=ATOL_LOOP)
        np.testing.assert_allclose(res.x_final[b], ref.x_final, rtol=RTOL_LOOP, atol=ATOL_LOOP)
        np.testing.assert_allclose(res.state_final[b], ref.state_final, rtol=RTOL_LOOP, atol=ATOL_LOOP)
        np.testing.assert_allclose(res.metrics(b).rms_error, compute_metrics(ref).rms_error, rtol=RTOL_LOOP)


@pytest.mark.slow
def test_second_parameter_set_compiles_nothing(fnnsmc_batch, monkeypatch):
    first = fnnsmc_batch.run(theta=[1.0, 1.0, 1.0])

    def refuse(*args, **kwargs):
        raise AssertionError("a batch run with new parameters must not generate or compile code")
    for name in ("compile_library", "compile_function", "generate_source"):
        monkeypatch.setattr(codegen.compile, name, refuse)
    monkeypatch.setattr("fnnsmc_cg.sim.batch.CompiledLoop", refuse)
    monkeypatch.setattr("codegen.rollout.compile_library", refuse)
    monkeypatch.setattr("subprocess.run", refuse)
    second = fnnsmc_batch.run(theta=[[2.5, 0.8, 1.2], [0.5, 1.0, 1.0], [1.0, 1.0, 1.0]])
    assert np.abs(second.q[0] - first.q[0]).max() > 1e-6      # a different plant, a different run
    np.testing.assert_array_equal(second.q[2], first.q[0])     # the same parameters, the same bits


@pytest.mark.slow
def test_controller_params_per_run_equal_simulate_with_params(fnnsmc_batch):
    ctrl = fnnsmc_batch.ctrl
    rows = np.array([ctrl.param_vector(Kp=35.0), ctrl.p0, ctrl.param_vector({"Lambda[1]": 8.0})])
    res = fnnsmc_batch.run(theta=[1.5, 1.0, 1.0], params=rows)
    sc = _varied(get_scenario("nominal", duration=DURATION), 1.5, 1.0, 1.0)
    for b, p in enumerate(rows):
        ref = simulate(ctrl, sc, backend="vm", params=p)
        np.testing.assert_allclose(res.tau[b], ref.tau, rtol=RTOL_LOOP, atol=ATOL_LOOP)
    assert np.abs(res.tau[0] - res.tau[1]).max() > 1e-3
    with pytest.raises(ConfigError, match="params: Ts must stay"):
        fnnsmc_batch.run(params=ctrl.param_vector(Ts=2e-3))


@pytest.mark.slow
def test_plant_models_paper_arm_payload_per_link():
    m0, m1 = plant_models(get_scenario("payload"))
    assert (m0.parameters["payload"], m1.parameters["payload"]) == (0.0, 1.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(theta=[1.0, 1.0]), r"theta: expected shape \(3,\) or \(B, 3\)"),
    (dict(theta=[[1.0, 1.0, 1.0]] * 2, x0=[[0.1, -0.1, 0, 0]] * 3), "theta: expected 3 rows like the other inputs, got 2"),
    (dict(theta=[np.nan, 1.0, 1.0]), "theta: expected finite numbers"),
    (dict(params=[1.0]), "params: the controller"),
])
def test_run_rejects_bad_inputs(kwargs, match):
    batch = BatchRollout.__new__(BatchRollout)  # the checks need no compiled loop
    batch.ctrl = type("C", (), {"has_params": False, "n": 2, "name": "c"})()
    batch.theta0 = np.array([0.0, 1.0, 1.0])
    batch.scenario = get_scenario("nominal")
    with pytest.raises(ConfigError, match=match):
        batch.run(**kwargs)


def test_batch_rejects_bad_arguments():
    with pytest.raises(ConfigError, match="backend: expected one of"):
        BatchRollout("pid", backend="numpy")
    with pytest.raises(ConfigError, match="threads"):
        BatchRollout("pid", threads=0)
