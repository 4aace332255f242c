"""nominal="matrix"|"rnea"|"auto" in the FNN-SMC, SMC and CT controllers (issue 11, item 5).

The recursive Newton-Euler form (symbolic/model/rnea.py) must give the same step as the inlined
matrices, for both compensations; "auto" must keep the paper arm's exact expressions (its
generated C is byte-identical) and pick the recursions for a derived arm with n >= 3.
"""
import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from symbolic.control.baselines import CTGains, ct_controller, smc_controller
from symbolic.control.controller import NOMINAL_FORMS, RNEA_MIN_JOINTS, resolve_nominal, step_call
from symbolic.errors import ConfigError, ModelError
from symbolic.control.fnn import FNNConfig, evenly_spaced_centres, widths_for_overlap
from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_controller
from symbolic.model.robot import Friction, RobotModel, paper_arm, paper_arm_printed, planar_arm, puma560

# The two forms evaluate the same torque by different double operations (spatial recursions against
# expanded trigonometric polynomials): a few ulps of the largest term, 1e-11 relative to
# max(1, |value|) per output vector.  A wrong sign or term of the nominal part shows at >= 1e-3.
RTOL = 1e-11


def gains(n, **kw):
    base = dict(Lambda=(5.0,) * n, Kp=20.0, Ks=0.1, P=50.0, Theta_w=10.0, Theta_delta=1.0, Theta_rho=1.0,
                gamma=1e-3, alpha_w=100.0, alpha_delta=10.0, alpha_rho=10.0, rho_min=0.05, delta_min=-2.0,
                delta_max=2.0, eps=1e-2, phi=0.05, Ts=1e-3, sgn="sat")
    return FNNSMCGains(**(base | kw))


def network(n, m=3):
    c = evenly_spaced_centres(-2.0, 2.0, m, n_in=n)
    return FNNSMCNetwork(FNNConfig(n, n, m, "per_joint"), c, widths_for_overlap(c))


@pytest.fixture(scope="module")
def planar3():
    return planar_arm([1.0, 2.0, 1.5], [0.5, 0.4, 0.3], link="rod", name="planar3",
                      friction=Friction((0.3, 0.2, 0.1), (0.05, 0.04, 0.03), "tanh"))


@pytest.fixture(scope="module")
def puma():
    return puma560()


def close(a, b):
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    assert_allclose(a, b, rtol=0, atol=RTOL * max(1.0, float(np.abs(b).max())))


def compare_steps(c_matrix, c_rnea, n, seed=0, samples=3):
    """Both steps at random inputs (state with non-zero FNN weights): tau, state_next, log."""
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        x = c_matrix.x0 + 0.0
        x[:n] = rng.uniform(-0.1, 0.1, n)
        if any(s.startswith("W[") for s in c_matrix.state_names):
            sl = c_matrix.state_slice("W[")
            x[sl] = rng.uniform(-1.0, 1.0, sl.stop - sl.start)
        args = [0.0, rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n),
                rng.uniform(-2, 2, n), x]
        for a, b in zip(step_call(c_rnea, *args), step_call(c_matrix, *args)):
            close(a, b)


@pytest.mark.parametrize("compensation", ["paper", "full"])
@pytest.mark.slow
def test_fnnsmc_and_smc_rnea_equal_matrix_on_three_joints(planar3, compensation):
    n = 3
    for build in (lambda nom: fnnsmc_controller(gains(n), network(n), model=planar3, compensation=compensation,
                                                nominal=nom),
                  lambda nom: smc_controller(gains(n), model=planar3, compensation=compensation, nominal=nom)):
        c_m, c_r = build("matrix"), build("rnea")
        assert c_r.params["nominal"] == "rnea" and "nominal" not in c_m.params
        compare_steps(c_m, c_r, n)


def test_ct_rnea_equals_matrix(planar3):
    g = CTGains(Kp=(100.0, 80.0, 60.0), Kd=(20.0, 18.0, 16.0), Ki=(1.0, 2.0, 3.0), Ts=1e-3)
    compare_steps(ct_controller(g, planar3, nominal="matrix"), ct_controller(g, planar3, nominal="rnea"), 3)


@pytest.mark.parametrize("compensation", ["paper", "full"])
@pytest.mark.slow
def test_six_joint_fnnsmc_rnea_equals_matrix_and_is_smaller(puma, compensation):
    """Puma 560: the same step, and the recursions give < 1/4 of the instructions (measured 2486 vs 11853
    with the step's common subexpressions merged, ``casadi.cse``; 2545 vs 16145 before)."""
    c_m = fnnsmc_controller(gains(6), network(6), model=puma, compensation=compensation, nominal="matrix")
    c_r = fnnsmc_controller(gains(6), network(6), model=puma, compensation=compensation)   # auto -> rnea
    assert c_r.params["nominal"] == "rnea"
    compare_steps(c_m, c_r, 6, samples=2)
    assert 4 * c_r.step.n_instructions() < c_m.step.n_instructions()


def test_auto_keeps_the_paper_arm_expressions():
    """n = 2: "auto" is "matrix", the very same step (the generated C stays byte-identical)."""
    arm = paper_arm()
    g = gains(2)
    auto = fnnsmc_controller(g, network(2), model=arm)
    mat = fnnsmc_controller(g, network(2), model=arm, nominal="matrix")
    assert auto.step.serialize() == mat.step.serialize()
    assert "nominal" not in auto.params
    ct_g = CTGains(Kp=(100.0, 100.0), Kd=(20.0, 20.0), Ts=1e-3)
    assert ct_controller(ct_g, arm).step.serialize() == ct_controller(ct_g, arm, nominal="matrix").step.serialize()
    # the paper arm's chain gives the same torques when asked for explicitly
    compare_steps(mat, fnnsmc_controller(g, network(2), model=arm, nominal="rnea"), 2)


def test_resolve_nominal_rule(planar3):
    assert NOMINAL_FORMS == ("auto", "matrix", "rnea") and RNEA_MIN_JOINTS == 3
    assert resolve_nominal(planar3, "auto") == "rnea"
    assert resolve_nominal(paper_arm(), "auto") == "matrix"
    assert resolve_nominal(paper_arm_printed(), "auto") == "matrix"
    assert resolve_nominal(planar3, "matrix") == "matrix"


def test_rnea_refused_without_a_chain_or_for_printed_expressions(planar3):
    user = RobotModel.from_expressions(planar3.q, planar3.qdot, planar3.M_expr, planar3.C_expr, planar3.G_expr,
                                       name="user3")
    assert resolve_nominal(user, "auto") == "matrix"
    with pytest.raises(ModelError, match=r"^model: nominal='rnea' needs a model derived from a serial chain; 'user3' "
                                         r"has no serial chain"):
        smc_controller(gains(3), model=user, nominal="rnea")
    # a chain next to expressions that are not its own (kind other than "derived") is not used
    edited = dataclasses.replace(planar3, kind="user", name="edited3")
    assert resolve_nominal(edited, "auto") == "matrix"
    with pytest.raises(ModelError, match=r"^model: nominal='rnea' needs .* 'edited3' is kind='user', not derived"):
        ct_controller(CTGains(Kp=(1.0,) * 3, Kd=(1.0,) * 3, Ts=1e-3), edited, nominal="rnea")
    with pytest.raises(ConfigError, match=r"^nominal: expected one of auto, matrix, rnea, got 'crba'"):
        fnnsmc_controller(gains(3), network(3), model=planar3, nominal="crba")
