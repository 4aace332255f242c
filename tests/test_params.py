"""Run-time parameters of every controller step (issue 12, item 1): names, defaults, ranges, and a
changed parameter giving exactly what a controller rebuilt with that gain gives."""
import functools

import numpy as np
import pytest
from numpy.testing import assert_allclose

from fnnsmc_cg.sim import numpy_ref
from fnnsmc_cg import presets
from fnnsmc_cg.scenarios import get_scenario
from symbolic.control.closed_loop import closed_loop_sample
from symbolic.control.controller import STEP_INPUTS, ParamBuilder, PIDGains, pid_controller, step_call
from symbolic.errors import ConfigError

KINDS = ("pid", "af", "fnnsmc", "smc", "ct")


@functools.lru_cache(maxsize=None)
def preset(kind: str):
    """The paper preset ``kind``, built once per session (tests/test_safety.py shares it)."""
    return presets.get_controller(kind)


@pytest.fixture(scope="module")
def ctrls():
    return {k: preset(k) for k in KINDS}


def _inputs(c, seed=0):
    rng = np.random.default_rng(seed)
    return [0.01, *(rng.uniform(-0.5, 0.5, c.n) for _ in range(5)), c.x0 + 0.01 * rng.uniform(-1, 1, c.n_state)]


def _out(c, args, p=None):
    return [np.array(v).ravel() for v in step_call(c, *args, params=p)]


def test_every_step_takes_params_last_with_defaults_in_range(ctrls):
    for k, c in ctrls.items():
        assert tuple(c.step.name_in()) == STEP_INPUTS and c.has_params, k
        assert c.step.size_in(7) == (c.n_params, 1) and c.n_params == len(c.p0) == len(c.param_lo) > 0, k
        assert_allclose(c.check_params(c.p0), c.p0, rtol=0, atol=0)
        assert "Ts" in c.param_names and c.p0[c.param_index("Ts")] == c.Ts, k
    assert ctrls["pid"].param_groups()[:4] == ("Kp", "Ki", "Kd", "Ts")
    assert ctrls["fnnsmc"].param_groups()[:4] == ("Lambda", "Kp", "Ks", "P")
    # the FNN-free ablation has no FNN parameters
    assert not {"Theta_w", "rho_min", "delta_min"} & set(ctrls["smc"].param_groups())


@pytest.mark.parametrize("kind, gain, value, build", [
    ("pid", "Kp", (60.0, 40.0), lambda v: pid_controller(PIDGains(Kp=v, Ki=presets.PID_GAINS["Ki"],
                                                                 Kd=presets.PID_GAINS["Kd"], Ts=presets.TS))),
    ("ct", "Kd", (100.0, 120.0), lambda v: presets.paper_ct(Kd=v)),
    ("af", "gamma", (1000.0, 2000.0), lambda v: presets.paper_af(gamma=v)),
    ("fnnsmc", "Kp", (20.0, 30.0), lambda v: presets.paper_fnnsmc(Kp=v)),
    ("fnnsmc", "Theta_w", 100.0, lambda v: presets.paper_fnnsmc(Theta_w=v)),
    ("fnnsmc", "alpha_w", 0.05, lambda v: presets.paper_fnnsmc(alpha_w=v)),
    ("smc", "P", (10.0, 20.0), lambda v: presets.paper_smc(P=v)),
])
def test_a_changed_parameter_equals_the_rebuilt_controller(ctrls, kind, gain, value, build):
    """The same arithmetic with the number as an input instead of a constant: equal to the last bit
    or to 1 ulp-level rounding (rtol 1e-14; constant folding may round eta once more)."""
    c, rebuilt = ctrls[kind], build(value)
    p = c.param_vector({gain: value})
    assert not np.array_equal(p, c.p0)
    args = _inputs(c, 1)
    for got, want in zip(_out(c, args, p), _out(rebuilt, args)):
        assert_allclose(got, want, rtol=1e-14, atol=1e-14)


def test_the_sample_time_is_a_parameter(ctrls):
    c = ctrls["fnnsmc"]
    rebuilt = presets.paper_fnnsmc(Ts=2e-3)
    args = _inputs(c, 2)
    for got, want in zip(_out(c, args, c.param_vector(Ts=2e-3)), _out(rebuilt, args)):
        assert_allclose(got, want, rtol=1e-14, atol=1e-14)


def test_param_vector_groups_entries_and_keywords(ctrls):
    c = ctrls["fnnsmc"]
    i0, i1 = c.param_index("Kp[0]"), c.param_index("Kp[1]")
    assert c.param_vector({"Kp": 7.0})[[i0, i1]].tolist() == [7.0, 7.0]
    assert c.param_vector({"Kp": [7.0, 8.0]})[[i0, i1]].tolist() == [7.0, 8.0]
    p = c.param_vector({"Kp[1]": 9.0}, Ts=2e-3)
    assert p[[i0, i1]].tolist() == [c.p0[i0], 9.0] and p[c.param_index("Ts")] == 2e-3
    assert_allclose(c.param_vector(), c.p0, rtol=0, atol=0)


@pytest.mark.parametrize("kind, overrides, match", [
    ("fnnsmc", {"Kp": 0.0}, r"Kp\[0\] = 0\.0 is outside its valid range \(0, 1e\+06\]"),
    ("fnnsmc", {"Ks": 3e38}, r"Ks\[0\] = 3e\+38 is outside its valid range \[0, 1e\+06\]"),   # overflowed in float
    ("fnnsmc", {"rho_min": 2e-19}, r"rho_min = 2e-19 is outside its valid range \[1e-06, inf\)"),
    ("fnnsmc", {"alpha_w": 1e-28}, r"alpha_w = 1e-28 is outside its valid range \[1e-06, 1e\+09\]"),
    ("fnnsmc", {"eps": 1e30}, r"eps = 1e\+30 is outside its valid range \[1e-12, 1e\+06\]"),
    ("pid", {"Ki": 2e6}, r"Ki\[0\] = 2000000\.0 is outside its valid range \[0, 1e\+06\]"),
    ("ct", {"Kp": 1e7}, r"Kp\[0\] = 10000000\.0 is outside its valid range \[0, 1e\+06\]"),
    ("af", {"gamma": 1e7}, r"gamma\[0\] = 10000000\.0 is outside its valid range \(0, 1e\+06\]"),
    ("fnnsmc", {"Ts": -1e-3}, r"Ts = -0\.001 is outside its valid range \(0, 0\.1\]"),
    ("fnnsmc", {"Ts": 1.0}, r"Ts = 1\.0 is outside its valid range \(0, 0\.1\]"),        # seconds for ms
    ("pid", {"Ts": 1e30}, r"Ts = 1e\+30 is outside its valid range \(0, 0\.1\]"),
    ("fnnsmc", {"alpha_delta": 1e20}, r"alpha_delta = 1e\+20 is outside its valid range \(0, 1e\+09\]"),
    ("fnnsmc", {"alpha_rho": 2e9}, r"alpha_rho = 2000000000\.0 is outside its valid range \(0, 1e\+09\]"),
    ("fnnsmc", {"eps": 1e-23}, r"eps = 1e-23 is outside its valid range \[1e-12, 1e\+06\]"),
    ("fnnsmc", {"Ks[1]": float("nan")}, r"Ks\[1\] = nan is outside"),
    ("fnnsmc", {"P": float("inf")}, r"P\[0\] = inf is outside its valid range \[0, 1e\+06\]"),
    ("fnnsmc", {"delta_min[0]": 5.0}, r"delta_min\[0\] < delta_max\[0\], got delta_min\[0\] = 5\.0"),
    ("pid", {"Kd[0]": -1.0}, r"Kd\[0\] = -1\.0 is outside its valid range \[0, 1e\+06\]"),
    ("af", {"T_f": 1e-4}, r"Ts <= T_f"),
    ("fnnsmc", {"Kp": [1.0, 2.0, 3.0]}, r"Kp expected a scalar or 2 values, got shape \(3,\)"),
    ("fnnsmc", {"Kq": 1.0}, r"'Kq' is not a parameter of paper_fnnsmc; expected one of Lambda, Kp"),
    ("fnnsmc", {"Kp": "x"}, r"Kp expected a number"),
])
def test_bad_parameters_name_the_entry_value_and_range(ctrls, kind, overrides, match):
    with pytest.raises(ConfigError, match=match):
        ctrls[kind].param_vector(overrides)


def test_check_params_shape_and_type(ctrls):
    c = ctrls["pid"]
    with pytest.raises(ConfigError, match=r"params: expected shape \(15,\)"):
        c.check_params(np.zeros(3))
    with pytest.raises(ConfigError, match=r"overrides: expected a mapping"):
        c.param_vector([1.0])
    with pytest.raises(ConfigError, match=r"name: expected a parameter of paper_pid"):
        c.param_index("Kx")


def test_param_builder_refuses_bad_declarations():
    pb = ParamBuilder()
    pb.add("Kp", (1.0, 2.0), lo=0.0, lo_open=True)
    with pytest.raises(ConfigError, match="declared twice"):
        pb.add("Kp", 1.0)
    with pytest.raises(ConfigError, match=r"Ki\[1\]: expected a value in \(0, inf\], got 0\.0"):
        pb.add("Ki", (1.0, 0.0), lo=0.0, lo_open=True)
    with pytest.raises(ConfigError, match="no parameter 'x'"):
        pb.require_order("Kp[0]", "x")
    assert pb.names == ["Kp[0]", "Kp[1]"] and pb.symbol.shape == (2, 1)


def test_closed_loop_sample_takes_params_and_its_ts(ctrls):
    c, sc = ctrls["pid"], get_scenario("nominal")
    mk = lambda ctrl, **kw: closed_loop_sample(ctrl, sc.plant(), sc.reference_function(),  # noqa: E731
                                               sc.disturbance_function(), 2, **kw)
    baked, free = mk(c), mk(c, params_input=True)
    assert free.name_in() == ["t", "x", "state", "params"] and baked.name_in() == ["t", "x", "state"]
    args = [0.01, np.r_[sc.q0, sc.qdot0], c.x0 + 0.1]
    for a, b in zip(baked(*args), free(*args, c.p0)):
        assert_allclose(np.array(a), np.array(b), rtol=0, atol=0)
    # Ts = 2 ms as a parameter: the hold lasts 2 ms, as for the controller built at 2 ms
    other = mk(presets.get_controller("pid", Ts=2e-3))
    for a, b in zip(other(*args), free(*args, c.param_vector(Ts=2e-3))):
        assert_allclose(np.array(a), np.array(b), rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("kind, overrides", [("pid", {"Kp": 10.0, "Ts": 2e-3}),
                                             ("fnnsmc", {"Kp": 20.0, "alpha_w": 0.05, "Ts": 2e-3})])
def test_numpy_reference_takes_the_same_params(ctrls, kind, overrides):
    c = ctrls[kind]
    ref = presets.numpy_controller(c)
    assert ref.param_names == c.param_names
    assert_allclose(ref.p0, c.p0, rtol=0, atol=0)
    p = c.param_vector(overrides)
    args = _inputs(c, 3)
    want = _out(c, args, p)
    got = ref.step(*args, params=p)
    for g, w in zip(got, want):
        assert_allclose(g, w, rtol=1e-12, atol=1e-12)
    # the defaults again (the reference keeps the last parameters it was given until told otherwise)
    for g, w in zip(ref.step(*args, params=c.p0), _out(c, args)):
        assert_allclose(g, w, rtol=1e-12, atol=1e-12)
