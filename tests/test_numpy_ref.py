"""The NumPy reference (plant, PID, FNN-SMC) against the symbolic Functions at random points."""
import numpy as np
import pytest

from fnnsmc_cg.sim import numpy_ref
from fnnsmc_cg import presets
from fnnsmc_cg.scenarios import nominal, payload, scenario_from_dict
from fnnsmc_cg.sim.simulate import simulate
from symbolic import paper_data
from symbolic.model import robot
from symbolic.control.controller import PIDGains, pid_controller, step_call
from symbolic.errors import ConfigError

import closed_form
from tolerances import AGREE_Q_ATOL, AGREE_QDOT_ATOL, AGREE_TAU_ATOL, ROUNDOFF_ATOL, ROUNDOFF_RTOL

# Plant: ROUNDOFF_RTOL / ROUNDOFF_ATOL (tests/tolerances.py). Both sides are a few dozen double
# operations on O(1..100) numbers (the 2x2 solve is conditioned ~10 at these masses), so they agree
# to a few ulps; a wrong sign, mass or length shows at O(1).
# Controller steps: 1e-10 absolute on torques up to ~1e3 N m and states up to ~1e2: the FNN path
# sums 25 products of exponentials and the nominal-model terms; round-off is ~1e-13, a wrong
# term or index is >= 1e-3.
STEP_RTOL, STEP_ATOL = 1e-10, 1e-10


def _user_scenario():
    """Smooth (tanh) plus viscous friction, a payload, a phased two-term reference and a windowed
    constant disturbance: every scenario feature the two paper cases leave at their defaults."""
    return scenario_from_dict({
        "name": "user_tanh", "duration": 1.0, "q0": [0.2, -0.3], "qdot0": [0.1, 0.0], "payload": 0.5,
        "friction": {"coulomb": [0.6, 0.4], "viscous": [0.3, 0.2], "model": "tanh"},
        "reference": [{"offset": 0.1, "terms": [{"amplitude": 0.4, "omega": 2.0, "phase": 0.3},
                                                  {"amplitude": 0.1, "omega": 7.0}]},
                      {"terms": [{"amplitude": 0.3, "omega": 3.0, "phase": -0.5}]}],
        "disturbance": [{"kind": "constant", "amplitude": [2.0, -1.0], "start": 0.3, "end": 0.7},
                        {"kind": "sin", "amplitude": [1.0, 0.5], "omega": 9.0, "phase": 0.2}],
    })


@pytest.mark.parametrize("sc", [nominal(), payload(), _user_scenario()], ids=["nominal", "payload", "user_tanh"])
def test_plant_closed_forms_match_symbolic(sc):
    arm = sc.plant()
    ref = numpy_ref.PaperArmNumpy.from_scenario(sc)
    rng = np.random.default_rng(3)
    for _ in range(40):
        q, qd, tau, de = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-50, 50, 2), \
            rng.uniform(-5, 5, 2)
        np.testing.assert_allclose(ref.M(q), np.array(arm.M(q)), rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)
        np.testing.assert_allclose(ref.C(q, qd), np.array(arm.C(q, qd)), rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)
        np.testing.assert_allclose(ref.G(q), np.array(arm.G(q)).ravel(), rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)
        np.testing.assert_allclose(ref.F(qd), np.array(arm.F(qd)).ravel(), rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)
        np.testing.assert_allclose(ref.forward(q, qd, tau, de), np.array(arm.forward(q, qd, tau, de)).ravel(),
                                   rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)


def test_plant_gravity_is_the_corrected_one():
    # q1 from the horizontal: at q = (pi/2, 0) the arm points straight up -> no gravity torque;
    # the printed G1 (cos(q2)) would give (m1 + m2) l1 g = 24 N m there.
    np.testing.assert_allclose(numpy_ref.PaperArmNumpy().G([np.pi / 2, 0.0]), [0.0, 0.0], atol=1e-14)
    np.testing.assert_allclose(numpy_ref.PaperArmNumpy().G([0.0, 0.0]), closed_form.paper_G([0.0, 0.0]),
                               rtol=1e-15)


@pytest.mark.parametrize("sc", [nominal(), payload()], ids=["nominal", "payload"])
def test_plant_matches_the_shared_closed_form(sc):
    # the NumPy backend's arm against the hand-written oracle of tests/closed_form.py (no shared code)
    arm = numpy_ref.PaperArmNumpy.from_scenario(sc)
    rng = np.random.default_rng(8)
    for _ in range(40):
        q, qd, tau, de = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-50, 50, 2), \
            rng.uniform(-5, 5, 2)
        M, C, G = closed_form.paper_MCG(q, qd, sc.payload)
        np.testing.assert_allclose(arm.M(q), M, rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)
        np.testing.assert_allclose(arm.C(q, qd), C, rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)
        np.testing.assert_allclose(arm.G(q), G, rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)
        np.testing.assert_allclose(arm.F(qd), closed_form.paper_F(qd), rtol=ROUNDOFF_RTOL, atol=ROUNDOFF_ATOL)
        # forward dynamics: the torque that produces arm.forward's acceleration is tau again
        qdd = arm.forward(q, qd, tau, de)
        np.testing.assert_allclose(closed_form.paper_inverse(q, qd, qdd, sc.payload, De=de), tau,
                                   rtol=ROUNDOFF_RTOL, atol=1e-10)


def _random_step_inputs(rng, n_state):
    return (rng.uniform(0, 10), rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2), rng.uniform(-1, 1, 2),
            rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2))


def _compare_steps(ctrl, states, rng):
    ref = presets.numpy_controller(ctrl)
    for state in states:
        t, q, qd, qdes, qddes, qdddes = _random_step_inputs(rng, ctrl.n_state)
        tau, sn, log = (np.array(v).ravel() for v in step_call(ctrl, t, q, qd, qdes, qddes, qdddes, state))
        tau_r, sn_r, log_r = ref.step(t, q, qd, qdes, qddes, qdddes, np.asarray(state, float))
        np.testing.assert_allclose(tau_r, tau, rtol=STEP_RTOL, atol=STEP_ATOL)
        np.testing.assert_allclose(sn_r, sn, rtol=STEP_RTOL, atol=STEP_ATOL)
        np.testing.assert_allclose(log_r, log, rtol=STEP_RTOL, atol=STEP_ATOL)
    assert tuple(ref.log_names) == tuple(ctrl.log_names)


def test_pid_step_matches_symbolic():
    ctrl = pid_controller(PIDGains(Kp=paper_data.PID_KP, Ki=paper_data.PID_KI, Kd=paper_data.PID_KD, Ts=2e-3))
    rng = np.random.default_rng(4)
    _compare_steps(ctrl, [rng.uniform(-1, 1, 4) for _ in range(20)], rng)   # int_e, tau_prev


def _fnnsmc_variants():
    yield "preset", presets.get_controller("fnnsmc")
    yield "printed_sat", presets.paper_fnnsmc(robust_term="printed", sgn="sat")
    yield "paper_structure", presets.paper_fnnsmc(network=presets.paper_fnnsmc_network(structure="paper"))
    yield "inputs_e_edot_tanh", presets.paper_fnnsmc(
        network=presets.paper_fnnsmc_network(inputs=("e", "edot"), ranges={"e": 0.5, "edot": 2.0}, m=3), sgn="tanh")


@pytest.mark.parametrize("variant", list(_fnnsmc_variants()), ids=lambda v: v[0])
def test_fnnsmc_step_matches_symbolic(variant):
    _, ctrl = variant
    p = ctrl.params
    rng = np.random.default_rng(5)
    ref = presets.numpy_controller(ctrl)
    states = [ctrl.x0]
    for scale in (0.1, 3.0):   # 3.0 pushes W outside ||W|| <= alpha_w and delta outside its box: projection active
        for _ in range(10):
            sigma = rng.uniform(-0.5, 0.5, ctrl.n)
            W = rng.normal(0, scale * p["alpha_w"] / np.sqrt(ref.N * ctrl.n), (ctrl.n, ref.N))
            delta = ref.unpack(ctrl.x0)[2] * rng.uniform(0.5, 1.0 + scale, (ref.n_in, ref.m))
            rho = ref.unpack(ctrl.x0)[3] * rng.uniform(0.05 if scale > 1 else 0.5, 1.5, (ref.n_in, ref.m))
            states.append(np.concatenate([sigma, W.ravel(), delta.ravel(), rho.ravel(), rng.uniform(-50, 50, ctrl.n)]))
    # the projection branches really are exercised by some of the states
    unpacked = [ref.unpack(x) for x in states]
    assert any(np.linalg.norm(W) > p["alpha_w"] for _, W, _, _ in unpacked)
    assert any(np.any(d > ref.delta_hi) for _, _, d, _ in unpacked)
    assert any(np.any(r < p["rho_min"]) for _, _, _, r in unpacked)
    _compare_steps(ctrl, states, rng)


@pytest.mark.parametrize("name", ["smc", "ct", "af"])
def test_other_controllers_refused_naming_backend(name):
    with pytest.raises(ConfigError, match=r"backend: 'numpy' implements only the controllers pid, fnnsmc"):
        presets.numpy_controller(presets.get_controller(name))


def test_fnnsmc_with_another_nominal_model_refused():
    ctrl = presets.paper_fnnsmc(model=robot.paper_arm(0.5, name="other_arm"))
    with pytest.raises(ConfigError, match=r"backend: the numpy FNN-SMC knows only the nominal model 'paper_arm'"):
        presets.numpy_controller(ctrl)


@pytest.mark.parametrize("controller", ["pid", "fnnsmc"])
@pytest.mark.slow
def test_backends_agree_on_a_user_scenario(controller):
    # the whole loop on the user scenario, NumPy against the CasADi VM; the tolerances of
    # test_simulate's backend agreement (the same operations up to rounding, 1000 samples;
    # measured: 1.1e-16 rad on q, 2.3e-13 N m on tau)
    sc = _user_scenario()
    a = simulate(controller, sc, backend="numpy")
    b = simulate(controller, sc, backend="vm")
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=AGREE_Q_ATOL)
    np.testing.assert_allclose(a.qdot, b.qdot, rtol=0, atol=AGREE_QDOT_ATOL)
    np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=AGREE_TAU_ATOL)
    np.testing.assert_allclose(a.log, b.log, rtol=0, atol=AGREE_TAU_ATOL)


def test_a_diverging_loop_never_raises_and_its_non_finite_values_propagate():
    """The NumPy loop on an unstable PID (gains x 1e4, every limit off): no exception and no warning
    (np.errstate; numpy's cos/sin, not math's, on an overflowed angle), inf/NaN in the record."""
    import warnings

    ref = numpy_ref.PIDNumpy(np.array(paper_data.PID_KP) * 1e4, paper_data.PID_KI, np.array(paper_data.PID_KD) * 1e4,
                             1e-3)
    t = np.arange(150) * 1e-3
    ref_sig = tuple(np.column_stack([np.sin(t), np.cos(t)]) for _ in range(3))
    arm = numpy_ref.PaperArmNumpy()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = numpy_ref.simulate_loop(ref.step, ref.x0, arm, t, ref_sig, lambda tt: np.zeros((np.size(tt), 2)),
                                      [0.0, 0.0, 0.0, 0.0], 1e-3, 1)
    assert not np.all(np.isfinite(rec.q)) and not np.all(np.isfinite(rec.tau))
    assert np.all(np.isfinite(rec.q[:2]))          # it starts finite and diverges
