"""Opt-in tuned groups of ``fnnsmc-cg tune`` (:data:`fnnsmc_cg.tune.variables.OPTIONAL_GROUPS`): a
``--bound`` on a group that is not tuned by default (the FNN-SMC's ``Theta_delta``, ``Theta_rho``,
``gamma``, ``eps``) adds it to the decision variables, within those bounds; without one the default
set is unchanged; a group that is neither tuned nor optional is still refused in one line."""
import math

import numpy as np
import pytest

from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.tune import make_variables, parse_bound
from fnnsmc_cg.tune.variables import GROUP_EXPONENTS, OPTIONAL_GROUPS
from symbolic.errors import ConfigError


@pytest.fixture(scope="module")
def fnnsmc():
    return controller_for("fnnsmc", None)


def test_default_set_has_no_optional_group(fnnsmc):
    v = make_variables(fnnsmc, fnnsmc.p0)
    assert set(v.groups) == set(GROUP_EXPONENTS["fnnsmc"])
    assert not set(v.groups) & set(OPTIONAL_GROUPS["fnnsmc"])


@pytest.mark.parametrize("structure", ["joint", "bandwidth"])
def test_a_bound_opts_a_group_in(fnnsmc, structure):
    v = make_variables(fnnsmc, fnnsmc.p0, bounds=[parse_bound("Theta_delta=1:1000"), parse_bound("gamma=1e-5:1e-2")],
                       structure=structure)
    assert "Theta_delta" in v.groups and "gamma" in v.groups and "Theta_rho" not in v.groups
    assert np.array_equal(v.params(np.zeros(v.size)), fnnsmc.p0)
    name = "s[Theta_delta]" if structure == "joint" else "r[Theta_delta]"
    i = v.names.index(name)
    z = np.zeros(v.size)
    z[i] = math.log(7.0)
    p = v.params(z)
    k = fnnsmc.param_index("Theta_delta")
    assert p[k] == pytest.approx(70.0, rel=1e-12)
    assert np.count_nonzero(p != fnnsmc.p0) == 1
    z[i] = 50.0                                           # far out: the bound 1000 (not the span 100 x 10)
    assert v.params(z)[k] == pytest.approx(1000.0, rel=1e-9)
    assert v.upper[i] == pytest.approx(math.log(100.0), rel=1e-12)    # ln(1000 / 10)


def test_a_group_neither_tuned_nor_optional_is_refused(fnnsmc):
    with pytest.raises(ConfigError, match="not a tuned group.*Theta_delta"):
        make_variables(fnnsmc, fnnsmc.p0, bounds=[("alpha_delta", 1.0, 10.0)])


@pytest.mark.slow
def test_objective_rms_max_is_the_worst_joint(fnnsmc):
    """``--objective rms_max``: the worst joint's RMS, not the RMS over the joints (a mutation that
    computes either for the other fails); the per-joint figures are the same simulation's."""
    from fnnsmc_cg.tune import TuneSpec
    from fnnsmc_cg.tune.objective import evaluate_block
    P = np.vstack([fnnsmc.p0, fnnsmc.p0])
    P[1, fnnsmc.param_index("Kp[1]")] *= 0.2                  # joint 2 worse: the two objectives differ
    ev = {o: evaluate_block(TuneSpec("fnnsmc", None, ("nominal",), duration=0.05, objective=o), P)
          for o in ("rms", "rms_max")}
    rj = ev["rms"].rms_joint
    assert np.allclose(ev["rms_max"].rms_joint, rj, rtol=0, atol=0)
    assert np.allclose(ev["rms_max"].error, rj.max(axis=1), rtol=1e-12)
    assert np.allclose(ev["rms"].error, np.sqrt((rj ** 2).mean(axis=1)), rtol=1e-12)
    assert np.all(ev["rms_max"].error > ev["rms"].error * 1.001)


def test_objective_choice_is_checked():
    from fnnsmc_cg.tune import TuneSpec
    with pytest.raises(ConfigError, match="objective"):
        TuneSpec("fnnsmc", None, ("nominal",), objective="max")


@pytest.mark.slow
def test_chatter_per_joint_bounds_every_joint(fnnsmc):
    """``--chatter-per-joint``: ``g = max_j chatter_j / (R chatter_start_j) - 1`` (the report's per-joint
    index), where the mean bound lets one joint chatter more: with joint 2's Kp x0.3 one joint's index
    rises and the other's falls, and the per-joint g is the larger ratio's (a mutation that keeps the
    mean fails)."""
    import dataclasses

    from fnnsmc_cg.tune import TuneSpec, driver
    spec = TuneSpec("fnnsmc", None, ("nominal",), duration=0.05, max_chatter=1.0, disk_min=0.1, ms_max=10.0)
    v = make_variables(fnnsmc, fnnsmc.p0)
    z = np.zeros((1, v.size))
    z[0, v.names.index("s[Kp[1]]")] = math.log(0.3)
    with driver._Pool("local", 1, None) as pool:
        g = {}
        for per_joint in (False, True):
            s = dataclasses.replace(spec, chatter_per_joint=per_joint)
            ev = driver.Evaluator(s, fnnsmc, v, pool)
            ev.setup = dataclasses.replace(ev.setup, times=np.array([0.5]))
            c0 = ev.candidates(np.zeros((1, v.size)), simulate_all=True)[0]
            ev.chatter_start_joint = c0.chatter_joint
            ev.chatter_start = c0.chatter
            c = ev.candidates(z, simulate_all=True)[0]
            assert np.mean(c.chatter_joint) == pytest.approx(c.chatter, rel=1e-12)
            g[per_joint] = c.g["chatter"]
            ratio = c.chatter_joint / c0.chatter_joint
    assert g[False] == pytest.approx(c.chatter / c0.chatter - 1.0, rel=1e-9)
    assert g[True] == pytest.approx(float(ratio.max()) - 1.0, rel=1e-9)
    assert ratio.min() < 1.0 < ratio.max() and g[True] > g[False]


def test_e_max_is_an_opt_in_group_per_joint(fnnsmc):
    """``--bound e_max=LO:HI`` tunes the safety layer's error bound per joint (adaptation and the integral
    held above it: on the paper arm, below the initial 0.1 rad error, it holds the learning through the
    first transient); without the bound it stays the preset's 3 rad."""
    assert "e_max" not in make_variables(fnnsmc, fnnsmc.p0).groups
    v = make_variables(fnnsmc, fnnsmc.p0, bounds=[parse_bound("e_max=0.01:3")])
    assert "e_max" in v.groups and v.per_joint["e_max"]
    z = np.zeros(v.size)
    z[v.names.index("s[e_max[1]]")] = math.log(0.02)
    p = v.params(z)
    assert p[fnnsmc.param_index("e_max[1]")] == pytest.approx(0.06, rel=1e-12)
    assert p[fnnsmc.param_index("e_max[0]")] == 3.0
    assert v.upper[v.names.index("s[e_max[0]]")] == pytest.approx(0.0, abs=1e-12)     # the bound 3 = the start


@pytest.mark.parametrize("group, per_joint", [("sigma_max", True), ("alpha_w", False)])
def test_integral_bound_and_projection_radius_are_opt_in(fnnsmc, group, per_joint):
    """``--bound sigma_max=LO:HI`` (the integral's anti-windup bound, per joint) and ``alpha_w`` (the
    projection radius of W, a scalar) are tuned only when named, within the bound."""
    assert group not in make_variables(fnnsmc, fnnsmc.p0).groups
    v = make_variables(fnnsmc, fnnsmc.p0, bounds=[parse_bound(f"{group}=0.01:1000")])
    assert group in v.groups and v.per_joint[group] is per_joint
    name = f"s[{group}[1]]" if per_joint else f"s[{group}]"
    z = np.zeros(v.size)
    z[v.names.index(name)] = math.log(0.5)
    p = v.params(z)
    where = f"{group}[1]" if per_joint else group
    assert p[fnnsmc.param_index(where)] == pytest.approx(0.5 * fnnsmc.p0[fnnsmc.param_index(where)], rel=1e-12)
