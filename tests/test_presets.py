"""Presets: the paper's numbers reach the controllers, every preset builds, names and bad inputs."""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from fnnsmc_cg import presets
from symbolic.control.controller import Controller, step_call
from symbolic.errors import ConfigError, ModelError

KINDS = {"pid": "pid", "af": "af", "fnnsmc": "fnnsmc", "smc": "smc", "ct": "ct", "fnnsmc_printed": "fnnsmc"}


@pytest.mark.parametrize("name", presets.CONTROLLER_NAMES + presets.VARIANT_NAMES)
@pytest.mark.parametrize("Ts", [presets.TS, 2e-3])
def test_every_preset_builds(name, Ts):
    ctrl = presets.get_controller(name, Ts=Ts)
    assert isinstance(ctrl, Controller)
    assert ctrl.kind == KINDS[name]
    assert ctrl.name == f"paper_{name}" and ctrl.name.isidentifier()
    assert ctrl.Ts == Ts and ctrl.n == 2
    assert ctrl.x0.shape == (ctrl.n_state,)


def test_paper_numbers_reach_the_fnnsmc():
    """Section IV.A: lambda = diag[5, 5], K_P = diag[50, 50], K_S = diag[0.09, 0.09], theta = 10, gamma = 0.001."""
    p = presets.get_controller("fnnsmc").params
    assert p["Lambda"] == (5.0, 5.0) and p["Kp"] == (50.0, 50.0) and p["Ks"] == (0.09, 0.09)
    assert p["Theta_w"] == p["Theta_delta"] == p["Theta_rho"] == 10.0 and p["gamma"] == 0.001
    assert p["robust_term"] == "corrected" and p["sgn"] == "sign" and p["model"] == "paper_arm"
    assert p["inputs"] == ("s",) and p["m"] == 5 and p["structure"] == "grid" and p["N"] == 25
    q = presets.get_controller("pid").params
    assert q["Kp"] == (70.0, 50.0) and q["Ki"] == (0.5, 0.3) and q["Kd"] == (500.0, 350.0)


def test_printed_variant_and_keyword_agree():
    a = presets.get_controller("fnnsmc_printed")
    b = presets.get_controller("fnnsmc", robust_term="printed", name="paper_fnnsmc_printed")
    assert a.params["robust_term"] == b.params["robust_term"] == "printed"
    args = (0.0, [0.1, -0.1], [0.0, 0.0], [0.0, 0.0], [1.5, 1.5], [0.0, 0.0], a.x0)
    # the same expression graph: identical numbers
    assert_allclose(np.array(step_call(a, *args)[0]), np.array(step_call(b, *args)[0]), rtol=0, atol=0)


def test_fnnsmc_initial_state_is_inside_the_projection_set():
    ctrl = presets.get_controller("fnnsmc")
    p = ctrl.params
    W0 = ctrl.x0[ctrl.state_slice("W[")]
    d0 = ctrl.x0[ctrl.state_slice("delta[")]
    r0 = ctrl.x0[ctrl.state_slice("rho[")]
    assert np.linalg.norm(W0) <= p["alpha_w"]
    assert np.all(d0 >= min(p["delta_min"])) and np.all(d0 <= max(p["delta_max"]))
    assert np.all(r0 >= p["rho_min"])
    # Assumption 1 bounds derived from the initial parameters (which (22) only shrinks)
    assert p["alpha_delta"] >= np.linalg.norm(d0) * (1 - 1e-12)
    assert p["alpha_rho"] >= np.linalg.norm(r0) * (1 - 1e-12)
    assert_allclose(p["eta"], (p["alpha_w"] ** 2 + p["alpha_delta"] ** 2 + p["alpha_rho"] ** 2) / 4, rtol=1e-15)


def test_smc_is_the_fnnsmc_without_fnn():
    f, s = presets.get_controller("fnnsmc"), presets.get_controller("smc")
    for k in ("Lambda", "Kp", "Ks", "P", "gamma", "alpha_w", "eps", "eta"):
        assert f.params[k] == s.params[k]
    assert s.state_names == ("sigma[0]", "sigma[1]", "tau_prev[0]", "tau_prev[1]")


def test_overrides_reach_the_gains():
    ctrl = presets.paper_fnnsmc(P=(5.0, 6.0), sgn="tanh", network=presets.paper_fnnsmc_network(m=3))
    assert ctrl.params["P"] == (5.0, 6.0) and ctrl.params["sgn"] == "tanh" and ctrl.params["N"] == 9
    assert presets.paper_af(T_f=0.5).params["T_f"] == 0.5
    assert presets.paper_ct(Kp=(1.0, 2.0)).params["Kp"] == (1.0, 2.0)


@pytest.mark.parametrize("name", presets.MODEL_NAMES)
@pytest.mark.slow
def test_models_build(name):
    assert presets.get_model(name).n >= 2


@pytest.mark.parametrize("call,exc,match", [
    (lambda: presets.get_controller("lqr"), ConfigError, "controller"),
    (lambda: presets.get_controller("pid", robust_term="printed"), ConfigError, "options"),
    (lambda: presets.get_controller("fnnsmc", Ts=0.0), ConfigError, "Ts"),
    (lambda: presets.paper_fnnsmc_gains(kappa=1.0), ConfigError, "overrides"),
    (lambda: presets.paper_fnnsmc_network(inputs=("s", "e")), ConfigError, "ranges"),
    (lambda: presets.get_model("scara9"), ModelError, "model"),
])
def test_bad_inputs(call, exc, match):
    with pytest.raises(exc, match=match):
        call()


@pytest.mark.parametrize("call,exc,match", [
    (lambda: presets.paper_fnnsmc_network(n=0), ConfigError, "^n: expected an integer >= 1, got 0"),
    (lambda: presets.paper_fnnsmc_network(n=True), ConfigError, "^n: expected an integer"),
    (lambda: presets.paper_fnnsmc_network(s_range="x"), ConfigError, "^s_range: expected a real number"),
    (lambda: presets.paper_fnnsmc_network(s_range=-1.0), ConfigError, "^s_range: expected values > 0"),
    (lambda: presets.paper_fnnsmc_network(s_range=[2.0]), ConfigError, "^s_range: expected a scalar"),
    (lambda: presets.paper_fnnsmc_network(m=0), ConfigError, "^m: expected an integer >= 1"),
    (lambda: presets.paper_fnnsmc_network(inputs=None), ConfigError, "^inputs: expected a signal name"),
    (lambda: presets.paper_fnnsmc_network(inputs=[1]), ConfigError, "^inputs: expected signal names"),
    (lambda: presets.paper_fnnsmc_network(inputs=("s", "e"), ranges=[1.0]), ConfigError,
     "^ranges: expected a mapping"),
    (lambda: presets.paper_fnnsmc_network(inputs=("s", "e"), ranges={"e": "x"}), ConfigError,
     r"^ranges\['e'\]: expected a real number"),
    (lambda: presets.paper_fnnsmc_network(inputs=("s", "e"), ranges={"e": 0.0}), ConfigError,
     r"^ranges\['e'\]: expected values > 0"),
    # m = 1 puts the single centre at 0: the derived alpha_delta and centre box degenerate; blame m
    (lambda: presets.paper_fnnsmc(network=presets.paper_fnnsmc_network(m=1)), ConfigError, "^m: .*m = 1"),
    (lambda: presets.paper_fnnsmc_gains(network=5), ConfigError, "^network: expected an FNNSMCNetwork"),
    (lambda: presets.paper_fnnsmc_gains(Ts="0.001"), ConfigError, "^Ts: expected a real number"),
    (lambda: presets.paper_fnnsmc_gains(Ts=True), ConfigError, "^Ts: expected a real number"),
    (lambda: presets.paper_fnnsmc_gains(Lambda=(True, True)), ConfigError, "^Lambda: expected a real number"),
    (lambda: presets.paper_pid(Ts=[1e-3]), ConfigError, "^Ts: expected a scalar"),
    (lambda: presets.paper_af(theta=1.0), ConfigError, "^overrides: expected AFGains fields"),
    (lambda: presets.paper_ct(Kv=(1.0, 1.0)), ConfigError, "^overrides: expected CTGains fields"),
    (lambda: presets.get_controller("af", kappa=1.0), ConfigError, "^overrides"),
    (lambda: presets.get_model(None), ModelError, "^model: expected one of"),
])
def test_bad_inputs_name_the_argument(call, exc, match):
    with pytest.raises(exc, match=match):
        call()


def test_single_membership_works_with_explicit_bounds():
    # m = 1 is usable once the fields the preset would derive from the centres' spread are given
    net = presets.paper_fnnsmc_network(m=1)
    ctrl = presets.paper_fnnsmc(network=net, alpha_delta=1.0, delta_min=-1.0, delta_max=1.0)
    assert ctrl.params["N"] == 1 and ctrl.params["alpha_delta"] == 1.0
