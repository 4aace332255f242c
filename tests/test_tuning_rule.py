"""The default-gain rule (issue 23, Build item 1): crossover from w Ts and tau_max, no inertia-ratio cap
for the model-based laws, the viscous feed-forward dropped where it acts too late, and every rule
controller checked on its closed loop before it is returned."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from symbolic.errors import ConfigError
from symbolic.model import robot
from symbolic.model.robot import Friction

from fnnsmc_cg import loop_checks as lc
from fnnsmc_cg import presets, tuning
from fnnsmc_cg.robot_formats import ROBOTS, PAPER_ROBOTS, resolve_robot
from fnnsmc_cg.scenarios import get_scenario

#: The shipped arms the rule serves (the paper arm's variants use the paper presets).
RULE_ROBOTS = tuple(e.name for e in ROBOTS if e.name not in PAPER_ROBOTS)
RULE_KINDS = ("pid", "ct", "fnnsmc", "smc")
Z1 = (Path(__import__("sys").prefix) / "lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots"
      / "z1_description/urdf/z1.urdf")


def test_the_served_robots_are_the_shipped_non_paper_arms():
    assert set(RULE_ROBOTS) == {"planar3", "planar3_rod", "puma560", "ur5", "panda", "scara"}
    assert set(RULE_KINDS) <= set(presets.FOR_ANY_ROBOT)


def test_crossover_from_the_sample_time_and_torque_limit():
    arm = robot.paper_arm()
    for Ts in (1e-3, 2e-3, 1e-2):
        r = tuning.gain_rule(arm, Ts)
        np.testing.assert_allclose(np.array(r.w) * Ts, tuning.CROSSOVER_FRACTION, rtol=1e-12)
    import dataclasses

    r = tuning.gain_rule(dataclasses.replace(arm, tau_max=(1.0, 1000.0)), 1e-3)
    assert r.limited_by == ("torque", "crossover")


def test_model_based_laws_have_no_inertia_ratio_cap():
    panda = resolve_robot("panda")
    fb, mb = tuning.gain_rule(panda, 1e-3), tuning.gain_rule(panda, 1e-3, model_based=True)
    assert fb.limited_by[0] == fb.limited_by[2] == "damping"
    assert not any("damping" in b for b in mb.limited_by)
    assert mb.w[0] > 5 * fb.w[0] and mb.w[2] > 5 * fb.w[2]
    # CT: Kp = w^2 with the model-based w
    ct = tuning.model_ct(panda, 1e-3, verify=False)
    kp = np.asarray(ct.p0)[[i for i, n in enumerate(ct.param_names) if n.startswith("Kp")]]
    np.testing.assert_allclose(kp, np.array(mb.w) ** 2, rtol=1e-12)


def test_friction_feedforward_dropped_where_it_acts_too_late():
    arm = robot.paper_arm().with_friction(Friction(coulomb=(0.0, 0.0), viscous=(0.01, 100.0)))
    # joint 2: Ts Fv max (M^-1)_22 = 1e-3 * 100 / 0.283 = 0.35 > FRICTION_FRACTION; joint 1: 1e-3 * 0.01 / 1.28 small
    assert tuning.friction_feedforward(arm, 1e-3) == ("kept", "dropped")
    assert tuning.friction_feedforward(arm, 1e-6) == ("kept", "kept")
    assert tuning.friction_feedforward(robot.paper_arm(), 1e-3) == ("none", "none")
    assert tuning.gain_rule(arm, 1e-3).friction_ff == ("kept", "dropped")


@pytest.mark.slow
def test_the_rule_backs_off_then_refuses(monkeypatch):
    arm = presets.get_model("planar3")
    seen = []

    def fails_twice(ctrl, model):
        seen.append(ctrl)
        return ("loop:fake", "made to fail") if len(seen) <= 2 else None

    try:
        tuning.register_loop_check(fails_twice)
        c = tuning.model_pid(arm, 1e-3)
        assert len(seen) == 3 and c is seen[-1]
        kd = lambda ctrl: np.asarray(ctrl.p0)[[i for i, n in enumerate(ctrl.param_names) if n.startswith("Kd")]]
        np.testing.assert_allclose(kd(c), kd(seen[0]) * tuning.BACKOFF ** 2, rtol=1e-12)
        tuning.register_loop_check(lambda ctrl, model: ("loop:fake", "never holds"))
        with pytest.raises(ConfigError, match=r"found no fnnsmc gains for 'planar3' .* pass loop:fake .*never holds"):
            tuning.model_fnnsmc(arm, 1e-3)
    finally:
        tuning.register_loop_check(lc.rule_check)
    with pytest.raises(ConfigError, match="check: expected a callable"):
        tuning.register_loop_check(3)


@pytest.mark.slow
@pytest.mark.parametrize("name", RULE_ROBOTS)
def test_every_rule_loop_is_stable_on_every_shipped_arm(name):
    model = resolve_robot(name)
    sc = get_scenario("sine", robot=model)
    for kind in RULE_KINDS:
        ctrl = presets.controller_for(kind, name)
        res = {r.name: r for r in lc.loop_checks(ctrl, sc, quick=True)}
        stab = res["loop:sampled_stability"]
        assert stab.holds or "linearisation" in stab.counterexample, (name, kind, stab.detail)
        assert res.get("loop:feedforward_peak") is None or res["loop:feedforward_peak"].holds, (name, kind)


@pytest.mark.slow
@pytest.mark.skipif(not Z1.exists(), reason="example-robot-data not installed")
def test_the_z1_with_its_friction():
    z1 = resolve_robot(Z1, tip="link06")
    assert tuning.friction_feedforward(z1, 1e-3)[5] == "dropped"
    for kind in RULE_KINDS:
        assert lc.rule_check(tuning.__dict__[f"model_{kind}"](z1, 1e-3), z1) is None, kind
