"""FNN-SMC for arms other than the paper's: FNN structures that scale, per-joint gains checked
against the arm, and the ``full`` compensation (issue 11, items 1, 2, 4)."""
import dataclasses
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose

from symbolic.control.baselines import smc_controller
from symbolic.control.controller import step_call
from symbolic.errors import ConfigError
from symbolic.control.fnn import (MAX_FNN_INSTRUCTIONS, FNNConfig, estimate_size, evenly_spaced_centres,
                                  widths_for_overlap)
from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_controller
from symbolic.model.robot import planar_arm, puma560

N6 = 6


def six_gains(**kw):
    """Gains for a 6-joint arm (values only need to be valid here; the light wrist gets a small k_r)."""
    base = dict(Lambda=(5.0,) * N6, Kp=50.0, Ks=0.01, P=100.0, Theta_w=10.0, Theta_delta=10.0, Theta_rho=10.0,
                gamma=1e-3, alpha_w=100.0, alpha_delta=10.0, alpha_rho=10.0, rho_min=0.05, delta_min=-2.0,
                delta_max=2.0, eps=1e-2, phi=0.05, Ts=1e-3, robust_gain=(0.5, 0.5, 0.5, 0.05, 0.05, 0.05))
    return FNNSMCGains(**(base | kw))


def six_network(structure="per_joint", m=5, inputs=("s",)):
    ni = N6 * len(inputs)
    c = evenly_spaced_centres(-2.0, 2.0, m, n_in=ni)
    return FNNSMCNetwork(FNNConfig(ni, N6, m, structure), c, widths_for_overlap(c), inputs=inputs)


@pytest.fixture(scope="module")
def puma():
    return puma560()


# ---------------------------------------------------------------------------------------------
# structures that scale

@pytest.mark.parametrize("structure,inputs", [("per_joint", ("s",)), ("per_joint", ("s", "e")), ("paper", ("s",))])
@pytest.mark.slow
def test_six_joint_fnn_is_small_and_its_size_was_estimated(puma, structure, inputs):
    net = six_network(structure, inputs=inputs)
    g = six_gains()
    f = fnnsmc_controller(g, net, model=puma, name="six")
    assert f.n == N6
    size = net.fnn.size
    assert f.n_state == N6 + size.adaptive_parameters + N6    # sigma, the FNN's, tau_prev
    # the FNN's part of the step (the FNN-free step is the same law with f_hat = 0, no adaptation)
    fnn_part = f.step.n_instructions() - smc_controller(g, model=puma, name="six_smc").step.n_instructions()
    assert_allclose(size.instructions, fnn_part, rtol=0.10)  # the estimate is fitted to within 3 %
    assert size.instructions < MAX_FNN_INSTRUCTIONS / 40   # 2.5 % of the limit


def test_six_joint_grid_is_refused_before_anything_is_built():
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=r"^structure: the 'grid' FNN \(m \*\* n_in = 5 \*\* 6, 6 outputs\) is too "
                                          r"big to generate: .*MAX_FNN_INSTRUCTIONS = 100000.*structure='per_joint'"):
        six_network("grid")
    assert time.perf_counter() - t0 < 0.05
    assert estimate_size(N6, N6, 5, "grid").rules == 15625


@pytest.mark.slow
def test_per_joint_fnn_output_i_depends_only_on_joint_i(puma):
    """Decoupled: perturbing s_j (j != i) leaves f_hat_i unchanged."""
    net = six_network("per_joint", m=3)
    ctrl = fnnsmc_controller(six_gains(), net, model=puma)
    rng = np.random.default_rng(0)
    x = ctrl.x0.copy()
    x[ctrl.state_slice("W[")] = rng.normal(size=N6 * 3)
    q = rng.uniform(-0.5, 0.5, N6)
    qd = np.zeros(N6)
    i_f = [ctrl.log_index(f"f_hat[{i}]") for i in range(N6)]

    def f_hat(q_des):
        return np.array(step_call(ctrl, 0.0, q, qd, q_des, qd, qd, x)[2]).ravel()[i_f]

    base = f_hat(q + 0.1)
    bumped = q + 0.1
    bumped[4] += 0.3
    changed = np.abs(f_hat(bumped) - base) > 0
    assert changed.tolist() == [False, False, False, False, True, False]


# ---------------------------------------------------------------------------------------------
# per-joint gains, checked against the arm

def test_two_joint_gains_on_a_six_joint_arm_name_every_gain(puma):
    g2 = FNNSMCGains(Lambda=(5.0, 5.0), Kp=50.0, Ks=0.09, P=1000.0, Theta_w=(10.0, 5.0), Theta_delta=10.0,
                     Theta_rho=10.0, gamma=1e-3, alpha_w=100.0, alpha_delta=5.0, alpha_rho=2.0, rho_min=0.06,
                     delta_min=-2.0, delta_max=2.0, eps=1e-2, phi=0.05, Ts=1e-3)
    msg = r"^Lambda, Kp, Ks, P, Theta_w: expected 6 entries each \(one per joint of the 6-joint model 'puma560'\), got 2$"
    with pytest.raises(ConfigError, match=msg):
        fnnsmc_controller(g2, six_network(), model=puma)
    with pytest.raises(ConfigError, match=msg):
        smc_controller(g2, model=puma)


def test_network_of_another_joint_count_is_named(puma):
    c = evenly_spaced_centres(-2.0, 2.0, 5, n_in=2)
    net2 = FNNSMCNetwork(FNNConfig(2, 2, 5), c, widths_for_overlap(c))
    with pytest.raises(ConfigError, match=r"^network: expected an FNN with n_out = 6 outputs \(one per joint of the "
                                          r"6-joint model 'puma560'\), got n_out = 2"):
        fnnsmc_controller(six_gains(), net2, model=puma)


@pytest.mark.parametrize("field", ["Theta_w", "Theta_delta", "Theta_rho", "gamma", "robust_gain", "Kp", "Ks", "P"])
def test_vector_gain_of_wrong_length_names_gain_and_joint_count(field):
    with pytest.raises(ConfigError, match=rf"^{field}: expected a scalar or 6 values \(one per joint; n = len\(Lambda\) "
                                          rf"= 6\), got shape \(5,\)"):
        six_gains(**{field: (1.0,) * 5})


def test_scalars_are_broadcast_and_scalar_adaptation_kept():
    g = six_gains()
    assert g.Kp == (50.0,) * N6 and g.Ks == (0.01,) * N6 and g.P == (100.0,) * N6
    assert g.Theta_w == 10.0 and g.scalar_adaptation           # kept a float: the paper's expressions
    assert_allclose(g.joint_vector("gamma"), [1e-3] * N6, rtol=0, atol=0)
    assert_allclose(g.robust_gains(), [0.5, 0.5, 0.5, 0.05, 0.05, 0.05], rtol=0, atol=0)
    g0 = six_gains(robust_gain=None, gamma=(1e-3,) * 3 + (2e-3,) * 3)
    assert not g0.scalar_adaptation
    assert_allclose(g0.robust_gains(), np.r_[[1e-3] * 3, [2e-3] * 3] * g0.eta, rtol=1e-15)  # k_r = gamma_i eta


@pytest.mark.slow
def test_per_joint_robust_gain_scales_each_joint(puma):
    """tau_s_i = k_r,i s_i / ||s||_eps + Ks_i sgn(s_i), with Ks = 0 here."""
    k = np.array([2.0, 1.0, 0.5, 0.1, 0.05, 0.01])
    g = six_gains(robust_gain=tuple(k), Ks=0.0)
    ctrl = smc_controller(g, model=puma)
    rng = np.random.default_rng(3)
    q, q_des = rng.uniform(-0.5, 0.5, N6), rng.uniform(-0.5, 0.5, N6)
    z = np.zeros(N6)
    log = np.array(step_call(ctrl, 0.0, q, z, q_des, z, z, ctrl.x0)[2]).ravel()
    s = 5.0 * (q_des - q)
    tau_s = log[[ctrl.log_index(f"tau_s[{i}]") for i in range(N6)]]
    assert_allclose(tau_s, k * s / np.sqrt(s @ s + g.eps ** 2), rtol=1e-13, atol=1e-15)  # one division apart


# ---------------------------------------------------------------------------------------------
# compensation="full"

@pytest.mark.parametrize("structure", ["per_joint", "paper"])
@pytest.mark.slow
def test_full_compensation_on_the_reference_is_the_inverse_dynamics(puma, structure):
    """At e = edot = sigma = 0 and W = 0, "full" gives M_R qddot_des + C_R qdot_des + G_R + F_R."""
    ctrl = fnnsmc_controller(six_gains(), six_network(structure), model=puma, compensation="full")
    rng = np.random.default_rng(5)
    q, qd, qdd = rng.uniform(-1, 1, N6), rng.uniform(-1, 1, N6), rng.uniform(-2, 2, N6)
    tau = np.array(step_call(ctrl, 0.0, q, qd, q, qd, qdd, ctrl.x0)[0]).ravel()
    assert_allclose(tau, puma.eval_inverse(q, qd, qdd), rtol=1e-10, atol=1e-10)  # two evaluations of one model


@pytest.mark.slow
def test_full_compensation_with_an_exact_model_tracks_with_the_fnn_nearly_idle():
    """Paper arm, no disturbance, plant = nominal model: "full" leaves the FNN (almost) nothing to learn.

    Measured (paper gains, 10 s): after the initial transient (t >= 3 s) RMS e = [1.3e-5, 6.1e-6] rad
    and max |f_hat| = [0.14, 0.08] N m with "full", against [0.022, 0.0099] rad and [0.75, 0.36] N m
    with "paper", whose FNN must learn f(x) of (16) and cannot at Theta_w = 10.
    """
    from fnnsmc_cg import presets, scenarios
    from fnnsmc_cg.sim.simulate import simulate

    net = presets.paper_fnnsmc_network()
    g = presets.paper_fnnsmc_gains(net)
    sc = dataclasses.replace(scenarios.nominal(), disturbances=(), name="exact")
    out = {}
    for comp in ("paper", "full"):
        res = simulate(fnnsmc_controller(g, net, name=f"exact_{comp}", compensation=comp), sc)
        late = res.t >= 3.0
        e = (res.q_des - res.q)[late]
        f_hat = res.log[late][:, [res.log_names.index(f"f_hat[{i}]") for i in range(2)]]
        out[comp] = (np.sqrt(np.mean(e ** 2, axis=0)), np.abs(f_hat).max(axis=0), np.abs(res.tau).max())
    rms_full, fhat_full, tau_peak = out["full"]
    rms_paper, fhat_paper, _ = out["paper"]
    assert np.all(rms_full < 1e-4)                      # measured <= 1.3e-5 rad
    assert np.all(rms_full < 0.01 * rms_paper)          # measured ratio <= 6e-4
    assert np.all(fhat_full < 2e-3 * tau_peak)          # measured 0.14 N m against a 166 N m peak
    assert np.all(fhat_full < 0.5 * fhat_paper)         # measured ratio 0.19 / 0.23


def test_compensation_other_than_paper_or_full_is_refused():
    arm = planar_arm([1.0, 1.0], [0.5, 0.5], name="p2")
    g = dataclasses.replace(six_gains(), Lambda=(5.0, 5.0), Kp=(1.0, 1.0), Ks=(0.0, 0.0), P=(0.0, 0.0),
                            robust_gain=None)
    with pytest.raises(ConfigError, match=r"^compensation: expected one of paper, full"):
        smc_controller(g, model=arm, compensation="exact")


def test_vector_gamma_with_the_default_robust_gain_warns_the_chain_is_not_covered():
    import warnings

    from fnnsmc_cg import presets
    from symbolic.control.fnnsmc import FNNSMCWarning

    with pytest.warns(FNNSMCWarning, match=r"robust_gain: min\(k_r\) = 2.5059 N m is below max\(gamma\) eta = 5.0118"):
        presets.paper_fnnsmc_gains(gamma=(0.001, 0.002))
    with warnings.catch_warnings():
        warnings.simplefilter("error", FNNSMCWarning)
        eta = presets.paper_fnnsmc_gains().eta                                          # the paper preset: none
        g = presets.paper_fnnsmc_gains(gamma=(0.001, 0.002), robust_gain=0.002 * eta)   # max(gamma) eta: none
        np.testing.assert_allclose(g.robust_gains(), [0.002 * eta] * 2, rtol=1e-15)
