"""The default-gain rule (issue 23, Build item 1): crossover from w Ts, the torque limit from a budget on
the design reference, no inertia-ratio cap for the model-based laws, the viscous feed-forward dropped
where it acts too late, and every rule controller checked on its sampled closed loop before it is
returned (the rule's own check, built on symbolic.control.linear, cross-checked against
fnnsmc_cg.loop_checks)."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from symbolic.errors import ConfigError
from symbolic.model import robot
from symbolic.model.robot import Friction

from fnnsmc_cg import presets, tuning
from fnnsmc_cg.robot_formats import ROBOTS, PAPER_ROBOTS, resolve_robot

#: The shipped arms the rule serves (the paper arm's variants use the paper presets).
RULE_ROBOTS = tuple(e.name for e in ROBOTS if e.name not in PAPER_ROBOTS)
RULE_KINDS = ("pid", "ct", "fnnsmc", "smc")
#: The kinds the stability test builds: SMC is the FNN-SMC law with the FNN off and the same gains, and the
#: linearised FNN-SMC has its FNN frozen at W0 = 0, so its loop is the SMC's (the same spectral radii).
CHECKED_KINDS = ("pid", "ct", "fnnsmc")
ERD = Path(__import__("sys").prefix) / "lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots"
Z1 = ERD / "z1_description/urdf/z1.urdf"
SO101 = ERD / "so_arm_description/urdf/so101.urdf"
#: Points of the tests' own stability verdict: not the rule's CHECK_POINTS, so the test looks where the rule did not.
VERIFY_POINTS = 5


def nominal_of(ctrl, model):
    """The controller's nominal model as the rule built it.

    Parameters
    ----------
    ctrl : Controller
        A rule controller.
    model : RobotModel
        Its arm.

    Returns
    -------
    RobotModel or None
        None for PID, which has none.
    """
    return None if ctrl.kind == "pid" else tuning.nominal_model(model, ctrl.Ts)


def unstable_rule_loops(model, kinds=CHECKED_KINDS) -> list:
    """The rule's controllers for ``model`` whose sampled loop is unstable at one of VERIFY_POINTS points.

    Parameters
    ----------
    model : RobotModel
        The arm.
    kinds : sequence of str
        The controller kinds to build by the rule (``tuning.model_<kind>``).

    Returns
    -------
    list of (str, float)
        ``(kind, worst spectral radius)`` per unstable loop; empty when all are stable.
    """
    bad = []
    for kind in kinds:
        ctrl = getattr(tuning, f"model_{kind}")(model, 1e-3)
        rho = tuning.loop_radius(ctrl, model, nominal=nominal_of(ctrl, model), points=VERIFY_POINTS)
        if rho.max() >= 1.0 + tuning.NEUTRAL_TOL:
            bad.append((kind, float(rho.max())))
    return bad


def test_the_served_robots_are_the_shipped_non_paper_arms():
    assert set(RULE_ROBOTS) == {"planar3", "planar3_rod", "puma560", "ur5", "panda", "scara"}
    assert set(RULE_KINDS) <= set(presets.FOR_ANY_ROBOT)


def test_crossover_from_the_sample_time_and_torque_limit():
    arm = robot.paper_arm()
    for Ts in (1e-3, 2e-3, 1e-2):
        r = tuning.gain_rule(arm, Ts)
        np.testing.assert_allclose(np.array(r.w) * Ts, tuning.CROSSOVER_FRACTION, rtol=1e-12)
    r = tuning.gain_rule(dataclasses.replace(arm, tau_max=(200.0, 1000.0)), 1e-3)
    assert r.limited_by == ("torque", "crossover") and r.w[0] < 50.0


def test_error_response_is_the_critically_damped_solution():
    w, e0, v0 = np.array([3.0, 40.0]), np.array([0.05, -0.05]), np.array([0.3, 0.6])
    t = np.linspace(0.0, 0.3, 3001)
    c = v0 + w * e0
    e = (e0 + c * t[:, None]) * np.exp(-w * t[:, None])
    dd = np.gradient(np.gradient(e, t, axis=0), t, axis=0)
    np.testing.assert_allclose(tuning._error_accel(w, e0, v0, t)[5:-5], dd[5:-5], rtol=0, atol=2e-2 * np.abs(dd).max())


@pytest.mark.slow
def test_torque_budget_keeps_the_prediction_within_the_margin():
    ur5 = resolve_robot("ur5")
    free = dataclasses.replace(ur5, tau_max=None)
    lim = tuning.TORQUE_MARGIN * np.array(ur5.tau_max)
    for kw, ff in ((dict(), False), (dict(model_based=True), True), (dict(compensation="paper"), True)):
        mb = kw.get("model_based", False)
        r = tuning.gain_rule(ur5, 1e-3, **kw)
        assert ("torque" in r.limited_by) == ("compensation" not in kw), kw    # the paper compensation's 20 rad/s fits
        assert np.all(tuning.predicted_torque(ur5, r.w, model_based=mb, feedforward=ff) <= lim * (1 + 1e-9)), kw
        # without the limit the same rule predicts more than the margin on a joint the budget lowered
        over = tuning.predicted_torque(ur5, tuning.gain_rule(free, 1e-3, **kw).w, model_based=mb, feedforward=ff)
        assert np.any((over > lim) & np.array(r.limited)) or "compensation" in kw, kw
    # PID has no model in its law: at t = 0 its torque is Kp e0 + Kd e0' alone, not that plus the reference's
    w = tuning.gain_rule(free, 1e-3).w
    assert tuning.predicted_torque(ur5, w, feedforward=False)[1] > tuning.predicted_torque(ur5, w)[1]
    assert tuning.torque_budget(resolve_robot("planar3"), (50.0,) * 3) is None     # no tau_max: no budget


@pytest.mark.slow
def test_model_based_laws_have_no_inertia_ratio_cap():
    panda = resolve_robot("panda")
    fb, mb = tuning.gain_rule(panda, 1e-3), tuning.gain_rule(panda, 1e-3, model_based=True)
    assert fb.limited_by[0] == fb.limited_by[2] == "damping"
    assert not any("damping" in b for b in mb.limited_by)
    assert mb.w[0] > 5 * fb.w[0] and mb.w[2] > 5 * fb.w[2]
    # the selective coupled-damping scaling leaves the wrist joints at the crossover
    assert fb.limited_by[4:] == ("crossover",) * 3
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


def test_coulomb_feedforward_dropped_where_its_one_sample_step_exceeds_the_speed():
    arm = robot.paper_arm().with_friction(Friction(coulomb=(1.0, 200.0), viscous=(0.0, 0.0)))
    # joint 2: Ts Fc max (M^-1)_22 = 1e-3 * 200 / 0.283 = 0.71 rad/s > the sine's 0.3 * 1.25 rad/s; joint 1 far below
    assert tuning.coulomb_feedforward(arm, 1e-3) == ("kept", "dropped")
    assert tuning.coulomb_feedforward(arm, 1e-4) == ("kept", "kept")
    assert tuning.coulomb_feedforward(robot.paper_arm().with_friction("none"), 1e-3) == ("none", "none")
    # the rule: the whole friction on the reference velocity, nothing dropped
    assert tuning.nominal_model(arm, 1e-3) is arm and tuning.rule_friction_at(arm, 1e-3) == "reference"
    assert tuning.rule_friction_at(robot.paper_arm().with_friction("none"), 1e-3) == "measured"
    # "measured" (the paper's F_R(qdot)): the Coulomb part dropped where it acts too late
    assert tuning.nominal_model(arm, 1e-3, "measured").friction.coulomb == (1.0, 0.0)
    assert tuning.friction_at("measured", arm, 1e-3) == "measured"
    # "viscous": (the kept viscous part) on the measured velocity, no Coulomb part
    assert tuning.nominal_model(arm, 1e-3, "viscous").friction.coulomb == (0.0, 0.0)


@pytest.mark.slow
def test_the_rule_backs_off_then_refuses(monkeypatch):
    arm = presets.get_model("planar3")
    seen = []

    def fails_twice(ctrl, model, **kw):
        seen.append(ctrl)
        return "made to fail" if len(seen) <= 2 else None

    monkeypatch.setattr(tuning, "rule_check", fails_twice)
    c = tuning.model_pid(arm, 1e-3)
    assert len(seen) == 3 and c is seen[-1]
    kd = lambda ctrl: np.asarray(ctrl.p0)[[i for i, n in enumerate(ctrl.param_names) if n.startswith("Kd")]]
    np.testing.assert_allclose(kd(c), kd(seen[0]) * tuning.BACKOFF ** 2, rtol=1e-12)
    monkeypatch.setattr(tuning, "rule_check", lambda ctrl, model, **kw: "never holds")
    with pytest.raises(ConfigError, match=r"found no fnnsmc gains for 'planar3' .*stable sampled loop.*never holds"):
        tuning.model_fnnsmc(arm, 1e-3)


@pytest.mark.slow
def test_the_rule_check_agrees_with_the_linearize_package():
    """The rule's own linearised loop (symbolic.control.linear + ZOH) against fnnsmc_cg.linearize's
    (what loop:sampled_stability and ``fnnsmc-cg linearize`` use): the same spectral radii at the same
    points, for every kind, on an arm with Coulomb friction (the smoothed feed-forward slope included)."""
    from fnnsmc_cg import linearize as lz

    arm = resolve_robot("scara")
    sc = tuning.design_reference(arm)
    period = 2 * np.pi / min(t.omega for r in sc.reference for t in r.terms)
    times = np.arange(2) * (period / 2)
    for kind in RULE_KINDS:
        ctrl = getattr(tuning, f"model_{kind}")(arm, 1e-3, verify=False)
        nominal = nominal_of(ctrl, arm)
        loops = lz.linearize_loop_along(ctrl, times, model=arm, scenario=sc, nominal=nominal)
        mine = tuning.loop_radius(ctrl, arm, nominal=nominal, points=2)
        np.testing.assert_allclose(mine, [lz.spectral_radius(lp, 1e-3) for lp in loops], rtol=0, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", RULE_ROBOTS)
def test_every_rule_loop_is_stable_on_every_shipped_arm(name):
    assert unstable_rule_loops(resolve_robot(name)) == []


@pytest.mark.slow
def test_the_stability_test_fails_when_the_check_is_disabled(monkeypatch):
    """The mutation: crossover x 20 (w Ts = 1) with the rule's check made to pass everything: the
    rule returns unstable loops and the test above sees them; with the check on, it backs off.

    Parameters
    ----------
    monkeypatch : pytest.MonkeyPatch
        Sets the mutated constants and the disabled check.
    """
    arm = resolve_robot("planar3")
    monkeypatch.setattr(tuning, "CROSSOVER_FRACTION", 20 * tuning.CROSSOVER_FRACTION)
    monkeypatch.setattr(tuning, "SAMPLE_FRACTION", 20 * tuning.SAMPLE_FRACTION)
    assert unstable_rule_loops(arm, ("ct",)) == []                           # the back-off finds a stable w
    assert "closed-loop check" in tuning.gain_rule(arm, 1e-3, model_based=True, scale=tuning.BACKOFF).limited_by[0]
    monkeypatch.setattr(tuning, "rule_check", lambda ctrl, model, **kw: None)
    bad = unstable_rule_loops(arm, ("ct",))
    assert bad and bad[0][1] > 1.0


@pytest.mark.slow
@pytest.mark.skipif(not Z1.exists(), reason="example-robot-data not installed")
@pytest.mark.parametrize("spec", [(Z1, "link06"), (Z1, None), (SO101, None)], ids=["z1", "z1_gripper", "so101"])
def test_third_party_arms(spec):
    path, tip = spec
    arm = resolve_robot(path, tip=tip) if tip else resolve_robot(path)
    r = tuning.gain_rule(arm, 1e-3)
    if path == Z1:
        assert arm.n == (6 if tip else 7) and r.friction_ff[5] == "dropped" and r.coulomb_ff[5] == "dropped"
    assert unstable_rule_loops(arm, ("ct", "fnnsmc")) == []


@pytest.mark.slow
def test_the_checks_read_the_nominal_model_the_controller_was_built_from():
    """``loop_checks.nominal_model`` returns ``Controller.nominal`` (the built feed-forward's model):
    a SCARA CT built without the Coulomb part of its friction feed-forward is analysed without it.
    Mutation: a controller that does not record its nominal model falls back to the plant, whose
    Coulomb friction the controller does not feed forward."""
    import dataclasses

    from fnnsmc_cg import loop_checks, presets, tuning

    arm = presets.get_model("scara") if "scara" in presets.PAPER_ROBOTS else None
    if arm is None:
        from fnnsmc_cg.robot_formats import resolve_robot
        arm = resolve_robot("scara")
    ctrl = tuning.model_ct(arm, 1e-3, friction_ff="viscous", verify=False)
    nom = loop_checks.nominal_model(ctrl, arm)
    assert nom is ctrl.nominal
    assert max(abs(c) for c in nom.friction.coulomb) == 0.0 < max(arm.friction.coulomb)
    unrecorded = dataclasses.replace(ctrl, nominal=None)
    assert max(loop_checks.nominal_model(unrecorded, arm).friction.coulomb) > 0.0
