"""The friction feed-forward on the reference velocity (``friction_at="reference"``): ``F_R(qdot_des)``
instead of (17)'s ``F_R(qdot)`` in the computed torque and the sliding-mode laws; the linear analysis
gives such joints no feed-forward slope on the measured velocity; the tuning choice
``friction_ff="reference"`` and its parameter file."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from symbolic.control import baselines, fnnsmc
from symbolic.control.baselines import CTGains, ct_controller
from symbolic.errors import ConfigError
from symbolic.model.robot import paper_arm

N = 2
Q, QD = np.array([0.3, -0.4]), np.array([0.2, -0.05])
Q_DES, QD_DES, QDD_DES = np.array([0.35, -0.3]), np.array([-0.1, 0.15]), np.array([0.5, -0.2])


def _arm(model: str = "sign", width: float = 0.01):
    """The paper arm with Coulomb and viscous friction (the paper's has no viscous part)."""
    m = paper_arm()
    return m.with_friction(dataclasses.replace(m.friction, viscous=(0.3, 0.2), model=model, width=width))


def _tau(ctrl, q=Q, qd=QD, state=None):
    """The step's torque at the module's reference point [N m]."""
    x = ctrl.x0 if state is None else state
    return np.array(ctrl.step(0.0, q, qd, Q_DES, QD_DES, QDD_DES, x, ctrl.p0)[0]).ravel()


def _F(model, v):
    return np.array(model.F(v)).ravel()


@pytest.fixture(scope="module")
def arm():
    return _arm()


@pytest.fixture(scope="module")
def ct_pair(arm):
    g = CTGains(Kp=(100.0, 80.0), Kd=(20.0, 18.0), Ts=1e-3)
    return {at: ct_controller(g, model=arm, friction_at=at) for at in ("measured", "reference")}


def test_ct_reference_torque_is_the_law_with_the_friction_at_the_desired_velocity(arm, ct_pair):
    """tau_ref - tau_meas = F_R(qdot_des) - F_R(qdot) (the other terms are the same), the recorded
    ``params["friction_at"]``, and F_R(qdot_des) alone in the torque with respect to ``qdot``."""
    meas, ref = ct_pair["measured"], ct_pair["reference"]
    np.testing.assert_allclose(_tau(ref) - _tau(meas), _F(arm, QD_DES) - _F(arm, QD), atol=1e-12)
    assert ref.params["friction_at"] == "reference" and "friction_at" not in meas.params
    # the reference form's torque does not see the friction at the measured velocity
    qd2 = QD + np.array([-0.4, 0.3])         # both joints' measured velocity reversed
    np.testing.assert_allclose(_tau(ref, qd=qd2) - _tau(ref), _tau(meas, qd=qd2) - _tau(meas)
                               - (_F(arm, qd2) - _F(arm, QD)), atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("compensation,nominal", [("paper", "matrix"), ("full", "matrix"), ("paper", "rnea"),
                                                  ("full", "rnea")])
def test_sliding_reference_torque(arm, compensation, nominal):
    """FNN-SMC and SMC, both compensations, matrix and recursive Newton-Euler forms: the same law
    with F_R(qdot_des); per joint, one joint on each."""
    from fnnsmc_cg import tuning
    net = tuning.model_fnnsmc_network(arm, 1e-3)
    gains = tuning.model_fnnsmc_gains(arm, net, 1e-3)
    build = lambda at: fnnsmc.fnnsmc_controller(gains, net, model=arm, compensation=compensation,  # noqa: E731
                                                nominal=nominal, friction_at=at)
    meas, ref, mixed = build("measured"), build("reference"), build(("reference", "measured"))
    assert ref.params["friction_at"] == "reference" and mixed.params["friction_at"] == ("reference", "measured")
    d = _F(arm, QD_DES) - _F(arm, QD)
    np.testing.assert_allclose(_tau(ref) - _tau(meas), d, atol=1e-10)
    np.testing.assert_allclose(_tau(mixed) - _tau(meas), [d[0], 0.0], atol=1e-10)
    smc = {at: baselines.smc_controller(gains, model=arm, compensation=compensation, nominal=nominal, friction_at=at)
           for at in ("measured", "reference")}
    np.testing.assert_allclose(_tau(smc["reference"]) - _tau(smc["measured"]), d, atol=1e-10)


def test_bad_friction_at_is_refused_in_one_line(arm):
    g = CTGains(Kp=(1.0, 1.0), Kd=(1.0, 1.0), Ts=1e-3)
    for bad, match in (("desired", "friction_at: expected one of measured, reference, got 'desired'"),
                       (("reference",), "friction_at: expected one of measured, reference or 2 of them"),
                       (3, "friction_at: expected one of measured, reference or one per joint")):
        with pytest.raises(ConfigError, match=match) as exc:
            ct_controller(g, model=arm, friction_at=bad)
        assert "\n" not in str(exc.value)
    assert fnnsmc.check_friction_at(("reference", "reference"), 2) == "reference"
    assert fnnsmc.friction_at_joints("measured", 3) == ("measured",) * 3
    from fnnsmc_cg import tuning
    with pytest.raises(ConfigError, match="friction_ff: expected one of rule, measured, viscous, none, reference"):
        tuning.friction_at("desired")


@pytest.mark.slow
def test_the_compiled_c_step_equals_the_symbolic_one(ct_pair):
    """The reference form's step compiled to C (the codegen's compiler and cache) gives the CasADi
    step's outputs."""
    import codegen as cg
    if not cg.compiler_available():
        pytest.skip("no C compiler")
    ref = ct_pair["reference"]
    lib = cg.compile_function(ref.step)
    x = np.array([0.01, -0.02, 1.0, -2.0])
    args = (0.0, Q, QD, Q_DES, QD_DES, QDD_DES, x, ref.p0)
    for a, b in zip(ref.step(*args), lib(*args)):
        np.testing.assert_allclose(np.array(b), np.array(a), rtol=1e-13, atol=1e-13)


# -- the linear analysis: no feed-forward slope on qdot for the reference form -------------------

def _fd_dqdot(ctrl, state, q, h=1e-6):
    """Central finite difference of the step's torque w.r.t. the measured velocity at ``q``, rest,
    regulation (q_des = q, qdot_des = qddot_des = 0) [N m s/rad]."""
    z = np.zeros(N)
    cols = []
    for j in range(N):
        dv = np.zeros(N)
        dv[j] = h
        tp, tm = (np.array(ctrl.step(0.0, q, s * dv, q, z, z, state, ctrl.p0)[0]).ravel() for s in (1, -1))
        cols.append((tp - tm) / (2 * h))
    return np.array(cols).T


@pytest.mark.slow
def test_linearisation_gives_the_reference_form_no_feedforward_slope(arm, monkeypatch):
    """At rest (a velocity reversal) the plant's smoothed Coulomb slope Fc/width is the largest.  The
    measured form's linearised Dy on qdot equals the finite difference of the same law built with a
    tanh nominal (the correction stands in for CasADi's sign'=0); the reference form's equals the
    finite difference of its own step (no F_R(qdot) at all), and its ``ff_friction_slope`` is 0.
    Mutation: the correction applied to the reference form too (every joint treated as measured)."""
    from fnnsmc_cg.linearize import models
    plant = _arm("tanh", 0.01)             # what linearize's "smooth" makes of the arm
    g = CTGains(Kp=(100.0, 80.0), Kd=(20.0, 18.0), Ts=1e-3)
    q = np.array([0.2, -0.3])

    def dy(at):
        ctrl = ct_controller(g, model=arm, friction_at=at)
        loop = models.linearize_loop(ctrl, q, model=arm, nominal=arm)
        return ctrl, loop, loop.ctrl_lin.Dy[:, N:]

    ctrl_t = ct_controller(g, model=plant)
    ctrl_m, loop_m, dy_m = dy("measured")
    np.testing.assert_allclose(dy_m, _fd_dqdot(ctrl_t, loop_m.ctrl_lin.state, q), rtol=1e-6, atol=1e-4)
    ctrl_r, loop_r, dy_r = dy("reference")
    fd_r = _fd_dqdot(ctrl_r, loop_r.ctrl_lin.state, q)
    np.testing.assert_allclose(dy_r, fd_r, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(loop_r.ff_friction_slope, 0.0)
    assert any("F_R on the reference velocity (joints 1, 2)" in n for n in loop_r.notes)
    assert np.all(np.diag(dy_m - dy_r) > 40.0)        # Fc/width = 80, 50 N m s/rad plus Fv in the measured form
    # mutation: the reference form corrected like the measured one
    monkeypatch.setattr(models, "measured_joints", lambda at, n: np.ones(n, dtype=bool))
    mutated = models.linearize_loop(ctrl_r, q, model=arm, nominal=arm).ctrl_lin.Dy[:, N:]
    assert not np.allclose(mutated, fd_r, rtol=1e-6, atol=1e-4)


@pytest.mark.slow
def test_the_rule_loop_radius_skips_the_reference_joints(arm, monkeypatch):
    """:func:`fnnsmc_cg.tuning.loop_radius` (the rule's own check, its own linearisation): with the
    nominal model given, the reference form's radius is that of its step as CasADi differentiates it
    (``nominal=None``: no correction; exact, the step has no F_R(qdot)), while the measured form's
    differs (its sign() slope corrected to the plant's tanh); mutation: the correction applied to the
    reference form anyway."""
    from fnnsmc_cg import tuning
    g = CTGains(Kp=(100.0, 80.0), Kd=(20.0, 18.0), Ki=(200.0, 150.0), Ts=1e-3)   # Ki: no neutral mode
    ref, meas = (ct_controller(g, model=arm, friction_at=at) for at in ("reference", "measured"))
    r_ref = tuning.loop_radius(ref, arm, nominal=arm, points=4)
    assert np.all(r_ref < 1.0)
    np.testing.assert_allclose(r_ref, tuning.loop_radius(ref, arm, nominal=None, points=4), rtol=1e-12)
    assert not np.allclose(tuning.loop_radius(meas, arm, nominal=arm, points=4),
                           tuning.loop_radius(meas, arm, nominal=None, points=4), rtol=1e-9)
    monkeypatch.setattr(tuning, "measured_joints", lambda at, n: np.ones(n, dtype=bool))
    assert not np.allclose(tuning.loop_radius(ref, arm, nominal=arm, points=4), r_ref, rtol=1e-9)


# -- tuning and parameter files ------------------------------------------------------------------

@pytest.mark.slow
def test_rule_reference_builds_the_whole_friction_on_the_desired_velocity(tmp_path):
    """``friction_ff="reference"``: the nominal model is the arm itself (nothing dropped), the step
    takes ``friction_at="reference"``, the controller records ``friction_ff``; a parameter file marked
    ``for.friction_feedforward = "reference"`` builds it in the consumers (``build_options``) and the
    rule's build refuses it in one line (SCARA CT, a shipped arm with friction)."""
    from fnnsmc_cg import presets, tuning
    from fnnsmc_cg.params_file import build_options, design_model, params_text, read_overrides
    arm = design_model("scara")
    ctrl = presets.controller_for("ct", "scara", friction_ff="reference")
    assert ctrl.params["friction_ff"] == "reference" and ctrl.params["friction_at"] == "reference"
    assert tuning.nominal_model(arm, ctrl.Ts, "reference") is arm
    f = tmp_path / "r.toml"
    text = params_text(ctrl, "ct", arm)                  # params_text writes the build keys itself
    assert 'friction_feedforward = "reference"' in text
    f.write_text(text)
    assert build_options(f, "ct", "scara") == {"friction_ff": "reference"}
    read_overrides(f, ctrl, "ct", arm)
    with pytest.raises(ConfigError, match="this run built 'rule'") as exc:
        read_overrides(f, presets.controller_for("ct", "scara"), "ct", arm)
    assert "\n" not in str(exc.value)
    with pytest.raises(ConfigError, match="this run built 'viscous'"):
        read_overrides(f, presets.controller_for("ct", "scara", friction_ff="viscous"), "ct", arm)


@pytest.mark.slow
def test_the_rule_is_the_reference_form_and_measured_is_the_papers():
    """On an arm with friction the rule's controller is the reference form (the same step as
    ``friction_ff="reference"``); ``"measured"`` builds (17)'s F_R(qdot) with the rule's drops; the
    tune's choices: ``auto`` is the rule's, ``measured`` refused on the paper arm."""
    from fnnsmc_cg import tuning
    from fnnsmc_cg.cli.tune import friction_choices
    from fnnsmc_cg.tune import TuneSpec
    arm = _arm()
    rule, ref, meas = (tuning.model_ct(arm, 1e-3, friction_ff=f, verify=False) for f in ("rule", "reference", "measured"))
    assert rule.params["friction_at"] == "reference" and "friction_at" not in meas.params
    np.testing.assert_array_equal(_tau(rule), _tau(ref))
    np.testing.assert_allclose(_tau(rule) - _tau(meas), _F(arm, QD_DES) - _F(arm, QD), atol=1e-12)
    spec = TuneSpec("ct", "tests/data/paper_arm.urdf", ("sine",))
    assert friction_choices("auto", spec) == ("rule",)
    assert friction_choices("measured", spec) == ("measured",)
    with pytest.raises(ConfigError, match="--friction-feedforward measured: the paper arm"):
        friction_choices("measured", TuneSpec("ct", None, ("nominal",)))


@pytest.mark.slow
def test_format_1_file_of_an_arm_with_friction_is_refused_not_loaded_into_the_new_law(tmp_path):
    """``for.format`` (:data:`fnnsmc_cg.params_file.FORMAT`): every written file has ``format = 2``;
    a file without it (format 1, written when the rule's friction feed-forward was on the measured
    velocity) for the rule's reference-form controller, and without ``for.friction_feedforward``, is
    refused in one line; with ``friction_feedforward = "measured"`` it builds and loads the measured
    law, with ``format = 2`` it loads into the rule's. A format-1 file of a controller without the
    reference form (the paper arm's) still loads; a format above 2 or not an integer is refused."""
    from fnnsmc_cg import presets
    from fnnsmc_cg.params_file import FORMAT, build_options, design_model, params_text, read_overrides
    assert FORMAT == 2
    arm = design_model("scara")
    rule = presets.controller_for("ct", "scara")
    assert rule.params["friction_at"] == "reference"
    text = params_text(rule, "ct", arm)
    assert "\nformat = 2\n" in text
    f = tmp_path / "v.toml"
    f.write_text(text)
    read_overrides(f, rule, "ct", arm)
    old = text.replace("format = 2\n", "")
    f.write_text(old)
    with pytest.raises(ConfigError, match=r"format-1 file .* friction_feedforward = \"measured\"") as exc:
        read_overrides(f, rule, "ct", arm)
    assert "\n" not in str(exc.value)
    f.write_text(old.replace("[for]\n", '[for]\nfriction_feedforward = "measured"\n'))
    built = build_options(f, "ct", "scara")
    assert built == {"friction_ff": "measured"}
    read_overrides(f, presets.controller_for("ct", "scara", **built), "ct", arm)
    f.write_text(old.replace("[for]\n", "[for]\nformat = 2\n"))
    read_overrides(f, rule, "ct", arm)
    for bad in ("3", '"2"', "0", "true"):
        f.write_text(old.replace("[for]\n", f"[for]\nformat = {bad}\n"))
        with pytest.raises(ConfigError, match="for.format: expected an integer from 1 to 2"):
            read_overrides(f, rule, "ct", arm)
    paper = presets.controller_for("fnnsmc", None)
    pm = design_model(None)
    f.write_text(params_text(paper, "fnnsmc", pm).replace("format = 2\n", ""))
    read_overrides(f, paper, "fnnsmc", pm)
