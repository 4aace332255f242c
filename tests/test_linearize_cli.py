"""``fnnsmc-cg linearize``: the JSON (one JSON rule), plots, and every bad input naming its argument."""
import json

import numpy as np
import pytest

from fnnsmc_cg import cli
from fnnsmc_cg import linearize as L
from symbolic.control import linear
from symbolic.model import robot
from symbolic.errors import ConfigError, ModelError
from tolerances import ROUNDOFF_RTOL


@pytest.mark.slow
def test_cli_json_schema(tmp_path, capsys):
    out = tmp_path / "lin.json"
    assert cli.main(["linearize", "--controller", "pid", "--at", "0.3,-0.2", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "poles" in text and "margins" in text and "tanh(qdot/0.01)" in text
    d = json.loads(out.read_text())
    assert d["time_domain"] == "continuous"
    assert len(d["poles"]) == 6 and all(len(p) == 2 and all(isinstance(v, float) for v in p) for p in d["poles"])
    assert d["operating_point"]["q"] == [0.3, -0.2]
    assert d["friction"]["model"] == "tanh" and d["friction"]["width"] == 0.01
    assert len(d["margins"]) == 2
    for m in d["margins"]:
        for key in ("gain_margin", "phase_margin_deg", "delay_margin_s", "w_gain_crossover", "w_phase_crossover"):
            assert key in m
        assert m["phase_margin_deg"] > 0 and m["delay_margin_s"] > 0
        # the PID's phase never crosses -180 deg above 1: an infinite upper margin, written "inf"
        assert m["gain_margin_upper"] == "inf" and m["gain_margin_upper_db"] == "inf"
        assert all(v is not None for k, v in m.items() if k != "delay_margin_exact_s"), m
        assert m["delay_margin_exact_s"] is None    # continuous: PM / w_c is exact, the sampled one n/a
        assert m["disk"]["alpha"] > 0 and m["grid_rad_s"] == [1e-4, 1e6]
    assert isinstance(d["max_stable_Ts"], float) and d["max_stable_Ts"] > 1e-3
    # the matrices with their labels, the convention and the sign control.feedback needs
    mdl = d["model"]
    assert mdl["states"] == ["q[0]", "q[1]", "qdot[0]", "qdot[1]", "int_e[0]", "int_e[1]"]
    assert mdl["inputs"][:4] == ["De[0]", "De[1]", "q_des[0]", "q_des[1]"] and len(mdl["inputs"]) == 8
    assert mdl["outputs"] == ["e[0]", "e[1]", "tau[0]", "tau[1]", "q[0]", "q[1]"]
    assert np.array(mdl["A"]).shape == (6, 6) and np.array(mdl["D"]).shape == (6, 8)
    assert mdl["feedback_sign"] == 1 and "sign=+1" in mdl["convention"] and mdl["dt"] == 0.0
    np.testing.assert_allclose(np.linalg.eigvals(np.array(mdl["A"])).real.max(), max(p[0] for p in d["poles"]),
                               rtol=ROUNDOFF_RTOL)
    assert len(d["tracking"]["w_B"]) == 2 and d["pole_plane"] == "s"
    assert d["along_reference"]["scenario"] == "disturbance" and len(d["along_reference"]["times"]) == L.SPREAD_POINTS
    assert d["robust_term"]["slope_dtau_s_ds"] is None  # not applicable: the PID has no robust term
    # the JSON poles are the closed loop's
    poles = L.closed_loop_poles(L.linearize_loop("pid", [0.3, -0.2]))
    np.testing.assert_allclose(sorted(p[0] for p in d["poles"]), sorted(poles.real), rtol=ROUNDOFF_RTOL)


def _strings(x):
    if isinstance(x, dict):
        return [s for v in x.values() for s in _strings(v)]
    if isinstance(x, list):
        return [s for v in x for s in _strings(v)]
    return [x] if isinstance(x, str) else []


@pytest.mark.slow
def test_cli_discrete_fnnsmc_with_plots(tmp_path, capsys):
    out = tmp_path / "lin.json"
    plots = tmp_path / "plots"
    rc = cli.main(["linearize", "--controller", "fnnsmc", "--friction", "none", "--discrete", "--json", str(out),
                   "--plot-dir", str(plots)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["time_domain"] == "discrete" and d["friction"]["model"] == "none"
    assert d["spectral_radius"] < 1 and d["stable"]
    assert d["robust_dropped"]["robust_term"]["mode"] == "drop"
    assert d["robust_dropped"]["max_stable_Ts"] > d["max_stable_Ts"]
    # a lower gain margin of 0 (none) is -inf dB, written "-inf"; a finite one stays a number
    for m in d["margins"] + d["robust_dropped"]["margins"]:
        assert (m["gain_margin_lower_db"] == "-inf") == (m["gain_margin_lower"] == 0.0), m
        assert isinstance(m["gain_margin_lower_db"], float) or m["gain_margin_lower"] == 0.0, m
    assert "nan" not in _strings(d) and None not in [m[k] for m in d["margins"] for k in m]
    pngs = sorted(p.name for p in plots.glob("*.png"))
    assert len(pngs) == 6 and all(p.startswith("linearize_fnnsmc_discrete") for p in pngs)
    assert all((plots / p).stat().st_size > 1000 for p in pngs)


@pytest.mark.parametrize("at, match", [("0.3", "--at: expected 2 comma-separated numbers"),
                                        ("0.3,x", "--at: expected 2 comma-separated numbers"),
                                        ("1,2,3", "got 3"),
                                        ("nan,0", "--at: expected finite numbers"),
                                        ("", "--at: expected 2")])
def test_cli_bad_at_exits_2(at, match, capsys):
    assert cli.main(["linearize", "--at", at]) == 2
    err = capsys.readouterr().err
    assert "--at" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ConfigError, match=match):
        L.parse_at(at)


def test_parse_gains_sets_run_time_parameters_and_names_bad_ones():
    from fnnsmc_cg import presets
    ctrl = presets.get_controller("pid")
    p = L.parse_gains(ctrl, ["Kp=80,60", "Kd[1]=300"])
    names = list(ctrl.param_names)
    assert p[names.index("Kp[0]")] == 80.0 and p[names.index("Kp[1]")] == 60.0 and p[names.index("Kd[1]")] == 300.0
    assert p[names.index("Ki[0]")] == ctrl.p0[names.index("Ki[0]")]
    assert L.parse_gains(ctrl, None) is None
    for bad, match in [(["Kp"], "--gain: expected NAME=VALUE"), (["Kp=x"], "--gain: expected numbers after Kp="),
                       (["Ts=0.002"], "--gain: the sample time is --Ts"),
                       (["Zz=1"], "--gain: .*'Zz' is not a parameter"),
                       (["Kp=-1"], "--gain: .*Kp\\[0\\] = -1.0 is outside its valid range")]:
        with pytest.raises(ConfigError, match=match):
            L.parse_gains(ctrl, bad)
    # the gains reach the Jacobians: a larger Kp, a larger -dtau/dq
    loop = L.linearize_loop(ctrl, [0.0, 0.0], "none", params=p)
    np.testing.assert_allclose(-loop.ctrl_lin.Dy[0, 0], 80.0, rtol=ROUNDOFF_RTOL)


def test_cli_bad_controller_exits_2(capsys):
    assert cli.main(["linearize", "--controller", "fnnsmc_printed"]) == 2
    assert "--controller: expected one of pid, af, fnnsmc, smc, ct" in capsys.readouterr().err


@pytest.mark.parametrize("call, exc, match", [
    (lambda: linear.linearize_plant(robot.paper_arm(), [0, 0]), ModelError, "not differentiable at qdot = 0"),
    (lambda: linear.linearize_plant(robot.paper_arm().with_friction("none"), [0, 0, 0]), ModelError,
     r"q: expected shape \(2,\)"),
    (lambda: linear.linearize_plant(robot.paper_arm().with_friction("none"), [0, 0], qdot=[1, 0]), ModelError,
     "tau: expected the torque at a moving operating point"),
    (lambda: L.linearize_loop("pid", friction="sign"), ConfigError, "friction: expected one of smooth, none"),
    (lambda: L.linearize_loop("xyz"), ConfigError, "controller: expected one of pid, af, fnnsmc, smc, ct"),
    (lambda: L.linearize_loop("pid", robust="drop"), ConfigError, "robust: 'drop' needs the robust term tau_s"),
    (lambda: L.linearize_loop("pid", robust="maybe"), ConfigError, "robust: expected one of keep, drop"),
    (lambda: L.linearize_loop("pid", [0.1, 0.2, 0.3]), ConfigError, "--at: expected 2 comma-separated numbers"),
    (lambda: L.parse_at([True, False]), ConfigError, "--at: expected 2 numbers in rad, not bools"),
    (lambda: L.parse_at(True), ConfigError, "--at: expected 2 numbers in rad, not bools"),
    (lambda: L.parse_at(["0.1", 0.2]), ConfigError, "not bools, strings or None"),
    (lambda: L.linearize_loop("pid", model="paper"), ModelError, "model: expected a RobotModel, got str"),
    (lambda: L.plant_model("none", 3), ModelError, "model: expected a RobotModel, got int"),
    (lambda: L.linear_plant(None, [0, 0]), ModelError, "model: expected a RobotModel, got NoneType"),
    (lambda: L.linear_plant_along("arm", [0.0]), ModelError, "model: expected a RobotModel, got str"),
    (lambda: L.broken_loop(L.linearize_loop("pid"), 2), ConfigError, r"joint: expected an integer in \[0, 2\)"),
    (lambda: L.spectral_radius(L.linearize_loop("pid"), -1e-3), ConfigError, "Ts: expected values > 0"),
    (lambda: L.sinusoid_amplitude([0, 1, 2], [0, 1, 2], 12.0, t_start=1.0), ConfigError, "at least 10 samples"),
    (lambda: L.disturbance_gain(L.linearize_loop("pid"), amplitude=[1, 2, 3]), ConfigError,
     r"amplitude: expected shape \(2,\)"),
])
def test_bad_inputs_raise(call, exc, match):
    with pytest.raises(exc, match=match):
        call()
