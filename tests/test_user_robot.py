"""The user's robot through the toolkit: resolve_robot, scenarios with a robot, default gains, --robot."""
from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest

from fnnsmc_cg import presets, robot_formats as robots, scenarios, tuning
from fnnsmc_cg.export import build_robot_bundle
from fnnsmc_cg.cli import main
from symbolic.model import robot
from symbolic.errors import ConfigError, ModelError


def test_resolve_robot_names_and_models():
    arm = robots.resolve_robot("planar3")
    assert arm.n == 3 and arm.name == "planar3"
    assert robots.resolve_robot(arm) is arm


@pytest.mark.parametrize("spec, match", [
    ("scara9", "robot: expected one of paper, .* or a path to a .toml or .urdf file, got 'scara9'"),
    ("arm.xml", "robot: expected one of"),
    ("missing.urdf", "robot: the file 'missing.urdf' does not exist"),
    ("", "robot: expected a robot name"),
    (3, "robot: expected a robot name"),
])
def test_resolve_robot_bad(spec, match):
    with pytest.raises(ModelError, match=match):
        robots.resolve_robot(spec)


def test_sine_scenario_any_arm():
    sc = scenarios.get_scenario("sine", robot="planar3")
    assert sc.n == 3 and sc.robot_name == "planar3"
    q, qd, _ = (np.asarray(v).ravel() for v in sc.reference_function()(0.0))
    np.testing.assert_allclose(q, 0.0, atol=0)
    np.testing.assert_allclose(qd, [scenarios.SINE_AMPLITUDE * (scenarios.SINE_OMEGA + scenarios.SINE_OMEGA_STEP * i)
                                    for i in range(3)], rtol=1e-15)
    np.testing.assert_allclose(np.array(sc.q0), [0.05, -0.05, 0.05], rtol=1e-15)
    assert sc.coulomb is None and sc.plant().friction.model == robot.paper_arm().with_friction("none").friction.model


def test_paper_scenario_on_another_arm_is_refused():
    with pytest.raises(ConfigError, match=r"scenario: 'nominal' has 2 joints, the robot 'planar3' has 3 .*sine"):
        scenarios.get_scenario("nominal", robot="planar3")


def test_paper_scenario_on_the_paper_arm_is_unchanged():
    a, b = scenarios.get_scenario("nominal"), scenarios.get_scenario("nominal", robot="paper")
    x = np.array([0.3, -0.2, 0.1, 0.4])
    fa = np.asarray(a.plant().forward(x[:2], x[2:], [1.0, 2.0], [0.0, 0.0]))
    fb = np.asarray(b.plant().forward(x[:2], x[2:], [1.0, 2.0], [0.0, 0.0]))
    np.testing.assert_array_equal(fa, fb)


def test_scenario_toml_robot_key_and_wrong_length(tmp_path):
    good = tmp_path / "s.toml"
    good.write_text('robot = "planar3"\nq0 = [0.0, 0.1, 0.2]\n'
                    + "[[reference]]\n" * 3)
    sc = scenarios.get_scenario(good)
    assert sc.robot_name == "planar3" and sc.n == 3 and sc.coulomb is None
    bad = tmp_path / "b.toml"
    bad.write_text('robot = "planar3"\nq0 = [0.0, 0.1]\n' + "[[reference]]\n" * 2)
    with pytest.raises(ConfigError, match=r"q0: expected 3 entries \(the robot 'planar3' has 3 joints\), got 2"):
        scenarios.get_scenario(bad)
    fr = tmp_path / "f.toml"
    fr.write_text('robot = "planar3"\nq0 = [0.0, 0.1, 0.2]\n[friction]\ncoulomb = [1.0, 2.0]\n'
                  + "[[reference]]\n" * 3)
    with pytest.raises(ConfigError, match=r"friction.coulomb: expected 3 entries \(one per joint\), got 2"):
        scenarios.get_scenario(fr)


def test_payload_and_tool_payload_rules():
    with pytest.raises(ConfigError, match="payload: the per-link payload .* use tool_payload"):
        scenarios.Scenario(name="x", q0=(0, 0, 0), qdot0=(0, 0, 0),
                           reference=(scenarios.JointReference(0.0),) * 3, robot="planar3", payload=1.0)
    with pytest.raises(ConfigError, match="tool_payload: the paper arm has no flange"):
        scenarios.Scenario(name="x", q0=(0, 0), qdot0=(0, 0), reference=(scenarios.JointReference(0.0),) * 2,
                           tool_mass=1.0)


def test_tool_payload_changes_the_plant():
    sc = scenarios.get_scenario("sine", robot="planar3")
    heavy = scenarios.Scenario(**{**sc.__dict__, "tool_mass": 2.0})
    q = np.array([0.3, -0.2, 0.5])
    M0, M1 = (np.asarray(s.plant().M(q)) for s in (sc, heavy))
    # a 2 kg point at the flange of a planar arm adds 2 (sum of the link lengths from joint i)^2 to M_ii at q = 0 ...
    assert np.all(np.diag(M1 - M0) > 0)
    np.testing.assert_allclose(M1 - M1.T, 0, atol=1e-12)


def test_gain_rule_on_the_paper_arm():
    r = tuning.gain_rule(robot.paper_arm(), 1e-3)
    # the paper arm (Table I): M11 = (m1 + m2) l1^2 + m2 l2^2 + 2 m2 l1 l2 cos q2, largest at q2 = 0
    m1, m2, l1, l2 = 2.0, 1.0, 0.8, 1.0
    assert r.m_max[0] <= (m1 + m2) * l1 ** 2 + m2 * l2 ** 2 + 2 * m2 * l1 * l2 + 1e-12
    assert r.m_max[0] == pytest.approx((m1 + m2) * l1 ** 2 + m2 * l2 ** 2 + 2 * m2 * l1 * l2, rel=1e-12)
    assert r.m_max[1] == pytest.approx(m2 * l2 ** 2, rel=1e-12)
    # the crossover w Ts = CROSSOVER_FRACTION (no fixed 20 rad/s since issue 23)
    assert r.w == (tuning.CROSSOVER_FRACTION / 1e-3,) * 2 and r.limited_by == ("crossover", "crossover")
    assert tuning.gain_rule(robot.paper_arm(), 0.01).w == (5.0, 5.0)  # w Ts = 0.05 at 10 ms
    assert tuning.gain_rule(robot.paper_arm(), 1e-3, bandwidth=20.0).w == (20.0, 20.0)  # an explicit target
    # the FNN-SMC with the paper's compensation keeps 20 rad/s (its nominal term feeds Lambda across joints)
    paper = tuning.gain_rule(robot.paper_arm(), 1e-3, compensation="paper")
    assert paper.w == (tuning.PAPER_BANDWIDTH,) * 2 and paper.limited_by == ("paper compensation",) * 2


def test_gain_rule_torque_limit():
    arm = robot.paper_arm()
    import dataclasses

    limited = dataclasses.replace(arm, tau_max=(200.0, 1000.0))
    r = tuning.gain_rule(limited, 1e-3)
    assert r.limited == (True, False)
    # the torque predicted on the design reference fits TORQUE_MARGIN tau_max; at the unlimited w it does not
    assert tuning.predicted_torque(limited, r.w)[0] <= tuning.TORQUE_MARGIN * 200.0
    assert tuning.predicted_torque(limited, tuning.gain_rule(arm, 1e-3).w)[0] > tuning.TORQUE_MARGIN * 200.0
    # a limit the reference alone exceeds (its inverse dynamics need more): w is left (lowering it cannot help)
    assert tuning.gain_rule(dataclasses.replace(arm, tau_max=(1.0, 1000.0)), 1e-3).limited == (False, False)


@pytest.mark.slow
def test_controller_for():
    assert presets.controller_for("pid").name == "paper_pid"
    c = presets.controller_for("pid", "planar3")
    assert c.name == "planar3_pid" and c.n == 3
    with pytest.raises(ConfigError, match="controller: 'af' has no default gains for the robot 'planar3'"):
        presets.controller_for("af", "planar3")


@pytest.mark.slow
def test_robot_bundle_c_loop_tracks(tmp_path):
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    build_robot_bundle("planar3", "ct").write(tmp_path)
    subprocess.run(["make", "-s", "run"], cwd=tmp_path, check=True, capture_output=True)
    data = np.genfromtxt(tmp_path / "build" / "trajectory.csv", delimiter=",", names=True, comments="#")
    e = np.stack([data[f"e{i}"] for i in range(3)])
    # computed torque with the exact model: the error decays from 0.05 rad with w = 20 rad/s
    assert np.max(np.abs(e[:, data["t"] > 2.0])) < 1e-4


def test_cli_codegen_robot_errors(tmp_path, capsys):
    assert main(["codegen", "--robot", "planar3", "--controller", "af", "--out", str(tmp_path / "a")]) == 2
    assert "no default gains" in capsys.readouterr().err
    assert main(["codegen", "--controller", "pid", "--out", str(tmp_path / "b")]) == 2
    assert "go with --robot" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.slow
def test_cli_linearize_and_simulate_robot(tmp_path, capsys):
    import json

    assert main(["linearize", "--robot", "planar3", "--json", str(tmp_path / "l.json")]) == 0
    doc = json.loads((tmp_path / "l.json").read_text())
    assert doc["stable"] and len(doc["margins"]) == 3 and doc["disturbance_gain"] is None
    assert doc["operating_point"]["q"] == [0.0, 0.0, 0.0]
    # the equilibrium torque is the arm's gravity at q = 0 (planar3: masses 1.5, 1, 0.5 at 0.6, 0.5, 0.3 m)
    g, m, l = 9.81, (1.5, 1.0, 0.5), (0.6, 0.5, 0.3)
    lever = [sum(m[k] * sum(l[i:k + 1]) for k in range(i, 3)) for i in range(3)]
    np.testing.assert_allclose(doc["operating_point"]["tau"], [g * v for v in lever], rtol=1e-12)
    capsys.readouterr()
    assert main(["linearize", "--robot", "planar3", "--at", "0.1,0.2"]) == 2
    assert "--at: expected 3 comma-separated numbers" in capsys.readouterr().err
    assert main(["simulate", "--robot", "planar3", "--controller", "pid", "--duration", "1",
                 "--json", str(tmp_path / "s.json")]) == 0
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["robot"] == "planar3" and s["scenario"] == "sine" and len(s["metrics"]["rms_error"]) == 3
    assert max(s["metrics"]["rms_error"]) < 0.05


def test_model_fnnsmc_gains_shapes_and_lyapunov_condition():
    arm = presets.get_model("planar3")
    net = tuning.model_fnnsmc_network(arm, 1e-3)
    g = tuning.model_fnnsmc_gains(arm, net, 1e-3)
    r = tuning.gain_rule(arm, 1e-3, compensation="paper")
    assert net.fnn.structure == "per_joint" and net.fnn.n_out == 3
    assert len(g.Lambda) == len(g.Kp) == len(g.Ks) == len(g.P) == len(g.Theta_w) == 3
    np.testing.assert_allclose(g.Kp, 2 * np.array(r.m_max) * np.array(r.w), rtol=1e-15)
    # eq. (20): gamma eta is the smallest switching gain, so k_r = gamma eta >= max(gamma) eta holds
    eta = (g.alpha_w ** 2 + g.alpha_delta ** 2 + g.alpha_rho ** 2) / 4
    assert g.gamma * eta == pytest.approx(min(g.Ks), rel=1e-12)
    with pytest.raises(ConfigError, match="overrides: expected FNNSMCGains fields"):
        tuning.model_fnnsmc_gains(arm, net, 1e-3, Kq=1.0)


def test_paper_gains_refuse_another_joint_count():
    net = tuning.model_fnnsmc_network(presets.get_model("planar3"), 1e-3)
    with pytest.raises(ConfigError, match=r"network: the paper's gains \(Section IV.A\) are for its 2 joints, "
                                          r"the network has n_out = 3"):
        presets.paper_fnnsmc_gains(net)


@pytest.mark.slow
def test_model_fnnsmc_tracks_the_paper_arm():
    from fnnsmc_cg.sim.metrics import compute_metrics
    from fnnsmc_cg.sim.simulate import simulate

    m = compute_metrics(simulate(tuning.model_fnnsmc(robot.paper_arm(), 1e-3, name="pa_model"), "nominal"))
    # measured 0.0095 / 0.0210 rad (README "Default gains from the model"); the paper preset gives 0.0237 / 0.0160
    assert max(m.rms_error) < 0.03 and max(m.max_error_last_half) < 0.05


def test_numpy_reference_refuses_what_it_does_not_implement():
    from fnnsmc_cg.presets import numpy_controller

    c = presets.get_controller("fnnsmc", compensation="full", name="pf")
    with pytest.raises(ConfigError, match=r"backend: the 'numpy' FNN-SMC reference .* got compensation = 'full'"):
        numpy_controller(c)
    c = presets.get_controller("fnnsmc", Theta_w=(10.0, 20.0), name="pv")
    with pytest.raises(ConfigError, match=r"got Theta_w = \(10.0, 20.0\)"):
        numpy_controller(c)


@pytest.mark.slow
def test_gain_rule_keeps_the_coupled_sampled_damping_loop_stable_on_the_panda():
    import casadi as ca

    arm = robots.resolve_robot("panda")
    r = tuning.gain_rule(arm, 1e-3)
    # joints 1 and 3 of the Panda align near q2 = 0: the inertia they see with the others free is far below M_11
    assert r.limited_by[0] == "damping" and r.limited_by[2] == "damping" and r.limited_by[4:] == ("crossover",) * 3
    kd = 2 * np.array(r.m_max) * np.array(r.w)
    rng = np.random.default_rng(1)
    lo, hi = np.array(arm.q_min), np.array(arm.q_max)
    for q in [np.zeros(7), *(lo + (hi - lo) * rng.random(7) for _ in range(50))]:
        Minv = np.linalg.inv(np.asarray(arm.M(ca.DM(q))))
        rho = 1e-3 * np.linalg.eigvalsh(np.sqrt(kd)[:, None] * Minv * np.sqrt(kd)[None, :]).max()
        assert rho < 2.0  # the sampled velocity loop v+ = (I - Ts M^-1 Kd) v is stable


@pytest.mark.slow
def test_six_joint_bundle_c_loop_equals_python_simulation(tmp_path):
    """codegen --robot ur5 (FNN-SMC, RNEA controller and plant): main.c alone against simulate(..., backend="vm").

    (Computed torque on 6 joints gives the same agreement; the planar3 CT bundle is tested above.)

    The same tolerance as the paper bundle's test (tests/test_bundle.py): both evaluate the same
    generated expressions in the same order, so they agree to rounding.
    """
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    from fnnsmc_cg.sim.simulate import simulate

    controller = "fnnsmc"
    build_robot_bundle("ur5", controller).write(tmp_path)
    subprocess.run(["make", "-s", "run"], cwd=tmp_path, check=True, capture_output=True)
    lines = (tmp_path / "build" / "trajectory.csv").read_text().splitlines()
    rows = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:] if not ln.startswith("#")])
    res = simulate(presets.controller_for(controller, "ur5"), scenarios.get_scenario("sine", robot="ur5"),
                   backend="vm")
    py = np.column_stack([res.t, res.q, res.qdot, res.q_des, res.qdot_des, res.tau])
    np.testing.assert_allclose(rows[:, :py.shape[1]], py, rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(res.e)) < 0.1  # and it tracks (from 0.05 rad off)
