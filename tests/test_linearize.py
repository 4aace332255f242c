"""Linearisation: exact Jacobians, hand-derived PID poles, sampled loop, margins, prediction vs simulation, CLI."""
import json
import math

import control
import numpy as np
import pytest

from fnnsmc_cg import cli, presets
from fnnsmc_cg import linearize as L
from symbolic import linear, robot
from symbolic.errors import ConfigError, ModelError

M1, M2, L1, L2, G = 2.0, 1.0, 0.8, 1.0, 10.0  # Table I, Section IV.A (typed in again, not imported)
FC = (0.8, 0.5)


# ---------------------------------------------------------------------------------------------
# plant Jacobians against central finite differences

def _models():
    return {
        "paper_tanh": robot.paper_arm().with_friction("tanh"),
        "paper_none": robot.paper_arm().with_friction("none"),
        "planar3_rod_tanh": robot.planar_arm(
            [1.5, 1.0, 0.5], [0.6, 0.5, 0.3], link="rod",
            friction=robot.Friction((0.3, 0.2, 0.1), (0.05, 0.05, 0.05), "tanh", 0.05)),
    }


@pytest.mark.parametrize("name", list(_models()))
def test_plant_jacobian_matches_central_differences(name):
    arm = _models()[name]
    n = arm.n
    f = linear.plant_jacobian_function(arm)
    rng = np.random.default_rng(11)

    def xdot(x, u, d):
        return np.r_[x[n:], np.array(arm.forward(x[:n], x[n:], u, d)).ravel()]

    h = 1e-6
    for _ in range(15):
        q = rng.uniform(-np.pi, np.pi, n)
        # half the velocities on the tanh width scale, where the friction curvature is largest
        qd = rng.normal(0, 1, n) * np.where(rng.random(n) < 0.5, 0.01, 1.0)
        tau, de = rng.uniform(-20, 20, n), rng.uniform(-1, 1, n)
        _, A, B, E, _ = (np.array(v) for v in f(q, qd, tau, de))
        x0 = np.r_[q, qd]
        Afd = np.column_stack([(xdot(x0 + h * e, tau, de) - xdot(x0 - h * e, tau, de)) / (2 * h)
                               for e in np.eye(2 * n)])
        Bfd = np.column_stack([(xdot(x0, tau + h * e, de) - xdot(x0, tau - h * e, de)) / (2 * h) for e in np.eye(n)])
        # Tolerance 1e-6 of the Jacobian's scale: with h = 1e-6 the central-difference truncation is
        # h^2 |f'''| / 6, at most ~1e-7 even where tanh(qdot/0.01) bends hardest (f''' ~ Fc/width^3), and
        # round-off is ~1e-16 |f| / h ~ 1e-9; measured worst 5e-9.  A wrong entry is off by O(1).
        np.testing.assert_allclose(A, Afd, rtol=0, atol=1e-6 * max(1.0, np.abs(A).max()))
        np.testing.assert_allclose(B, Bfd, rtol=0, atol=1e-6 * max(1.0, np.abs(B).max()))
        np.testing.assert_array_equal(E, -B)  # De enters as tau - De: exactly -B


def test_plant_ss_names_and_equilibrium():
    arm = robot.paper_arm().with_friction("tanh")
    P = L.linear_plant(arm, [0.3, -0.2])
    assert P.state_labels == ["q[0]", "q[1]", "qdot[0]", "qdot[1]"]
    assert P.input_labels == ["tau[0]", "tau[1]"] and P.output_labels == ["q[0]", "q[1]"]
    lin = linear.linearize_plant(arm, [0.3, -0.2])
    # at rest with tau* = G(q*) the acceleration is zero (to round-off)
    np.testing.assert_allclose(lin.qddot, 0, atol=1e-12)
    # the tanh slope at rest is Fc / width (the viscous-like term the docs warn about)
    np.testing.assert_allclose(lin.friction_slope, np.array(FC) / arm.friction.width, rtol=1e-12)


def test_plant_along_reference_uses_inverse_dynamics():
    arm = robot.paper_arm().with_friction("tanh")
    t = np.array([0.0, 0.5, 0.8])
    q = 0.5 * np.sin(np.pi * t)[:, None] * [1, 1]
    qd = 0.5 * np.pi * np.cos(np.pi * t)[:, None] * [1, 1]
    qdd = -0.5 * np.pi ** 2 * np.sin(np.pi * t)[:, None] * [1, 1]
    lins = linear.linearize_plant_along(arm, t, q, qd, qdd)
    for k, lin in enumerate(lins):
        np.testing.assert_allclose(lin.qddot, qdd[k], rtol=1e-10, atol=1e-10)  # round-trip of inverse/forward
    # reversal (t = 0.5 s): full tanh slope; moving at 1.57 rad/s: slope ~ 0 (sech^2(157) underflows)
    np.testing.assert_allclose(lins[1].friction_slope, np.array(FC) / 0.01, rtol=1e-9)
    assert np.all(lins[0].friction_slope < 1e-30)
    Ps = L.linear_plant_along(arm, t)
    assert len(Ps) == 3 and all(isinstance(P, control.StateSpace) for P in Ps)


# ---------------------------------------------------------------------------------------------
# PID poles against a hand derivation

def _hand_M_dG(q):
    c2 = np.cos(q[1])
    s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
    M = np.array([[(M1 + M2) * L1 ** 2 + M2 * L2 ** 2 + 2 * M2 * L1 * L2 * c2, M2 * L2 ** 2 + M2 * L1 * L2 * c2],
                  [M2 * L2 ** 2 + M2 * L1 * L2 * c2, M2 * L2 ** 2]])
    dG = np.array([[-(M1 + M2) * L1 * G * s1 - M2 * L2 * G * s12, -M2 * L2 * G * s12],
                   [-M2 * L2 * G * s12, -M2 * L2 * G * s12]])
    return M, dG


def _hand_pid_poles(q, fv):
    """Roots of det(M s^3 + (Kd + Fv) s^2 + (Kp + dG/dq) s + Ki).

    Linearising M qdd + C qdot + G + F = tau about rest (C qdot and dM/dq qdd are second order),
    with tau = Kp e + Ki int(e) + Kd edot, e = -dq:  (M s^2 + Fv s + dG/dq) q = -(Kp + Ki/s + Kd s) q.
    """
    M, dG = _hand_M_dG(q)
    Kp, Ki, Kd = (np.diag(presets.PID_GAINS[k]) for k in ("Kp", "Ki", "Kd"))
    Fv = np.diag(fv)
    P = [[np.array([M[i, j], Kd[i, j] + Fv[i, j], Kp[i, j] + dG[i, j], Ki[i, j]]) for j in range(2)] for i in range(2)]
    det = np.polysub(np.polymul(P[0][0], P[1][1]), np.polymul(P[0][1], P[1][0]))
    return np.roots(det)


@pytest.mark.parametrize("friction", ["none", "smooth"])
@pytest.mark.parametrize("at", [(0.0, 0.0), (0.3, -0.2), (-0.6, 1.1)])
def test_pid_poles_match_hand_derivation(at, friction):
    loop = L.linearize_loop("pid", np.array(at), friction)
    fv = np.zeros(2) if friction == "none" else np.array(FC) / 0.01
    hand = _hand_pid_poles(np.array(at), fv)
    got = L.closed_loop_poles(loop)
    assert got.size == hand.size == 6
    for p in hand:  # match each hand pole to the nearest computed one
        k = np.argmin(np.abs(got - p))
        # rtol 1e-6: the poles span 6e-3 .. 2e3 rad/s; np.roots on the degree-6 polynomial loses a
        # few digits on the smallest ones (coefficients span 1e-1 .. 1e6); a wrong term moves them O(1).
        np.testing.assert_allclose(got[k], p, rtol=1e-6, atol=0)
        got = np.delete(got, k)


def test_pid_integrator_equilibrium_is_G_over_Ki():
    q = np.array([0.3, -0.2])
    loop = L.linearize_loop("pid", q, "none")
    G_hand = np.array([(M1 + M2) * L1 * G * np.cos(q[0]) + M2 * L2 * G * np.cos(q.sum()),
                       M2 * L2 * G * np.cos(q.sum())])
    z = loop.ctrl_lin.state[list(loop.ctrl_lin.dynamic)]
    np.testing.assert_allclose(z, G_hand / np.array(presets.PID_GAINS["Ki"]), rtol=1e-10)  # Newton to 1e-10


# ---------------------------------------------------------------------------------------------
# FNN-SMC torque Jacobian by hand

def test_fnnsmc_jacobian_by_hand_at_rest():
    """At q* = 0, W = 0: tau = (Kp + g) s + P sigma - M_R Lambda qdot + ..., g = gamma eta / eps.

    s = -qdot - Lambda q; G_R, C_R Lambda q have zero slope at q = 0, qdot = 0; Ks sgn(s) drops out.
    """
    c = presets.get_controller("fnnsmc")
    p = c.params
    loop = L.linearize_loop(c, [0.0, 0.0], "none")
    g = p["gamma"] * p["eta"] / p["eps"]
    lam, kp = np.diag(p["Lambda"]), np.diag(p["Kp"])
    M, _ = _hand_M_dG(np.zeros(2))
    Dy_hand = np.hstack([-(kp + g * np.eye(2)) @ lam, -(kp + g * np.eye(2)) - M @ lam])
    # rtol 1e-12: the same few products of O(1..1e3) numbers, evaluated two ways
    np.testing.assert_allclose(loop.ctrl_lin.Dy, Dy_hand, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(loop.ctrl_lin.Dz, np.diag(p["P"]), rtol=1e-12)
    np.testing.assert_allclose(L.robust_slope(loop), [g, g], rtol=1e-12)
    dropped = L.linearize_loop(c, [0.0, 0.0], "none", robust="drop")
    np.testing.assert_allclose(dropped.ctrl_lin.Dy, np.hstack([-kp @ lam, -kp - M @ lam]), rtol=1e-12, atol=1e-9)


def test_controller_jacobian_matches_finite_differences():
    c = presets.get_controller("fnnsmc")
    rng = np.random.default_rng(5)
    state = c.x0.copy()
    sl = c.state_slice("W[")
    state[sl] = rng.normal(0, 5, sl.stop - sl.start)
    q, qd = np.array([0.2, -0.4]), np.array([0.05, -0.03])
    h = 1e-7

    def fd(q_des):
        def tau(y):
            return np.array(c.step(0.0, y[:2], y[2:], q_des, qd, np.zeros(2), state)[0]).ravel()
        y0 = np.r_[q, qd]
        return np.column_stack([(tau(y0 + h * e) - tau(y0 - h * e)) / (2 * h) for e in np.eye(4)])

    # away from s = 0 (s = Lambda (q_des - q) = [0.1, -0.05]) every term is smooth
    q_des = q + np.array([0.02, -0.01])
    lin = linear.linearize_controller(c, q, qd, q_des, qd, state=state)
    # atol 1e-4 of entries up to ~1.5e3: truncation h^2 |f'''| / 6 ~ 1e-14 * gamma eta / |s|^3 ~ 1e-10,
    # round-off ~1e-16 * 1e3 / h ~ 1e-6; a wrong term is off by >= 1
    np.testing.assert_allclose(lin.Dy, fd(q_des), rtol=0, atol=1e-4)
    # at s = 0 the relay Ks sgn(s) jumps by 2 Ks between the two FD points: its derivative is what
    # the Jacobian drops (d sign/ds = 0), so FD - Jacobian = -Ks / h on each joint's own q and qdot
    lin0 = linear.linearize_controller(c, q, qd, state=state)
    diff = fd(q) - lin0.Dy
    ks = np.array(c.params["Ks"])
    np.testing.assert_allclose(diff[:, :2], -np.diag(ks) / h, rtol=1e-6, atol=1e-2)
    np.testing.assert_allclose(diff[:, 2:], -np.diag(ks) / h, rtol=1e-6, atol=1e-2)


# ---------------------------------------------------------------------------------------------
# sampled loop

@pytest.mark.parametrize("controller, friction", [("pid", "smooth"), ("pid", "none"), ("fnnsmc", "smooth"),
                                                  ("fnnsmc", "none")])
def test_discrete_stable_at_1ms_unstable_above_max_Ts(controller, friction):
    loop = L.linearize_loop(controller, [0.0, 0.0], friction)
    Ts_max = L.max_stable_Ts(loop)
    assert 1e-3 < Ts_max < 1.0
    assert L.spectral_radius(loop, 1e-3) < 1.0
    assert L.spectral_radius(loop, 0.98 * Ts_max) < 1.0
    assert L.spectral_radius(loop, 1.02 * Ts_max) > 1.0
    # the interconnect()-built discrete closed loop has the same spectrum as the hand-assembled one
    rho = max(abs(control.poles(L.discrete_loop(loop, 1.02 * Ts_max))))
    np.testing.assert_allclose(rho, L.spectral_radius(loop, 1.02 * Ts_max), rtol=1e-9)


def test_discrete_controller_redone_at_other_Ts_equals_rebuilt_preset():
    """Re-discretising the Euler rate at Ts' is the controller the preset builds at Ts'."""
    Ts2 = 5e-4
    for name in ("pid", "fnnsmc"):
        a = L.linearize_loop(presets.get_controller(name), [0.3, -0.2], "none")
        b = L.linearize_loop(presets.get_controller(name, Ts=Ts2), [0.3, -0.2], "none")
        for Ma, Mb in zip(a.ctrl_lin.discrete(Ts2), b.ctrl_lin.discrete()):
            np.testing.assert_allclose(Ma, Mb, rtol=1e-12, atol=1e-15)  # same arithmetic up to round-off


def test_pid_unstable_in_nonlinear_simulation_above_max_Ts():
    """The linear bound on Ts shows in the nonlinear sampled loop (sign friction, RK4 plant)."""
    from fnnsmc_cg.simulate import simulate

    Ts_max = L.max_stable_Ts(L.linearize_loop("pid", [0.0, 0.0], "none"))
    errs = {}
    for f in (0.8, 1.25):
        Ts = Ts_max * f
        res = simulate(presets.get_controller("pid", Ts=Ts), "nominal", backend="vm", duration=0.6)
        errs[f] = float(np.abs(res.tau[-50:]).max())
    assert errs[0.8] < 200.0          # bounded torques at 0.8 Ts_max
    assert not errs[1.25] < 1e4       # the z = -1 mode grows without bound at 1.25 Ts_max (or overflows)


# ---------------------------------------------------------------------------------------------
# margins

def test_margins_agree_with_python_control():
    loop = L.linearize_loop("pid", [0.3, -0.2], "smooth")
    for m in L.joint_margins(loop):
        gm, pm, _, _, wgc, _ = control.stability_margins(L.broken_loop(loop, m.joint))
        # rtol 1e-6: both find the same crossing of the exact response (bisection vs polynomial roots)
        np.testing.assert_allclose(m.phase_margin_deg, pm, rtol=1e-6)
        np.testing.assert_allclose(m.w_gain_crossover[0], wgc, rtol=1e-6)
        np.testing.assert_allclose(m.delay_margin_s, np.deg2rad(pm) / wgc, rtol=1e-6)


@pytest.mark.parametrize("controller, Ts", [("pid", 1e-3), ("pid", None), ("fnnsmc", 1e-3)])
def test_gain_margins_are_where_the_loop_goes_unstable(controller, Ts):
    loop = L.linearize_loop(controller, [0.3, -0.2], "none")
    for m in L.joint_margins(loop, Ts):
        Lj = L.broken_loop(loop, m.joint, Ts)
        stable = lambda k: _stable(control.feedback(k * Lj, 1))  # noqa: E731
        assert stable(1.0)
        if math.isfinite(m.gain_margin_upper):
            assert stable(0.99 * m.gain_margin_upper) and not stable(1.01 * m.gain_margin_upper)
        if m.gain_margin_lower > 0:
            assert stable(1.01 * m.gain_margin_lower) and not stable(0.99 * m.gain_margin_lower)


def _stable(sys):
    p = control.poles(sys)
    return bool(np.all(np.abs(p) < 1)) if sys.isdtime(strict=True) else bool(np.all(p.real < 0))


def test_sensitivity_identity_and_peaks():
    loop = L.linearize_loop("fnnsmc", [0.0, 0.0], "none", robust="drop")
    sens = L.sensitivity(loop)
    # S + T = I: the largest singular values obey |sigma(S) - sigma(T)| <= 1 (triangle inequality)
    assert np.all(np.abs(sens.sigma_S[0] - sens.sigma_T[0]) <= 1 + 1e-9)
    assert sens.Ms == pytest.approx(sens.sigma_S[0].max()) and sens.Ms >= 1.0 - 1e-9


# ---------------------------------------------------------------------------------------------
# prediction vs nonlinear simulation

@pytest.fixture(scope="module")
def disturbance_runs():
    from fnnsmc_cg.simulate import simulate

    return {name: simulate(name, "disturbance", backend="vm") for name in ("pid", "fnnsmc")}


@pytest.mark.parametrize("controller, learned, factor", [
    # PID is linear; the residual nonlinearity is M(q), C(q, qdot) along the motion and the sign friction
    ("pid", False, 1.1),
    # FNN-SMC: the saturated robust term is not exactly zero (describing-function gain ~ 4 gamma eta /
    # (pi |s|)), and W adapts during the run; with the learned W the model is closer
    ("fnnsmc", False, 1.25),
    ("fnnsmc", True, 1.1),
])
def test_disturbance_prediction_matches_simulation(disturbance_runs, controller, learned, factor):
    run = disturbance_runs[controller]
    pred = L.predict_disturbance(controller, friction="none", simulation=run,
                                 state=run.state_final if learned else None)
    ratio = pred.simulated / pred.predicted
    assert np.all(ratio < factor) and np.all(ratio > 1 / factor), ratio
    # the spread along the reference brackets a narrow band around the mean-configuration value
    assert np.all(pred.spread_min <= pred.predicted * 1.001) and np.all(pred.spread_max >= pred.predicted * 0.999)
    # sampled and continuous predictions agree at 15 rad/s << pi / Ts (ZOH phase 15 * Ts / 2 = 0.4 deg)
    np.testing.assert_allclose(pred.predicted_discrete, pred.predicted, rtol=0.03)


def test_fnnsmc_auto_drops_the_robust_slope(disturbance_runs):
    """The small-signal slope gamma eta / eps needs |s| << eps; the disturbance makes |s| >> eps."""
    pred = L.predict_disturbance("fnnsmc", friction="none")
    assert pred.robust == "drop"
    keep = L.predict_disturbance("fnnsmc", friction="none", robust="keep", simulation=disturbance_runs["fnnsmc"])
    assert np.all(keep.simulated / keep.predicted > 3)  # the small-signal model underestimates badly


def test_sinusoid_amplitude_recovers_a_known_component():
    t = np.arange(0, 10, 1e-3)
    y = np.c_[0.02 * np.sin(15 * t + 0.3) + 0.4 * np.sin(np.pi * t) + 0.05 * np.sin(5 * np.pi * t) + 0.01 * t,
              0.5 * np.cos(15 * t)]
    amp = L.sinusoid_amplitude(t, y, 15.0, t_start=5.0, nuisance=[np.pi, 5 * np.pi])
    np.testing.assert_allclose(amp, [0.02, 0.5], rtol=1e-9)  # exact model: LS recovers it to round-off


# ---------------------------------------------------------------------------------------------
# CLI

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
    assert isinstance(d["max_stable_Ts"], float) and d["max_stable_Ts"] > 1e-3
    # the JSON poles are the closed loop's
    np.testing.assert_allclose(sorted(p[0] for p in d["poles"]),
                               sorted(L.closed_loop_poles(L.linearize_loop("pid", [0.3, -0.2])).real), rtol=1e-12)


def test_cli_discrete_fnnsmc_with_plots(tmp_path, capsys):
    out = tmp_path / "lin.json"
    plots = tmp_path / "plots"
    rc = cli.main(["linearize", "--controller", "fnnsmc", "--friction", "none", "--discrete", "--json", str(out),
                   "--plot", str(plots)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["time_domain"] == "discrete" and d["friction"]["model"] == "none"
    assert d["spectral_radius"] < 1 and d["stable"]
    assert d["robust_dropped"]["robust_term"]["mode"] == "drop"
    assert d["robust_dropped"]["max_stable_Ts"] > d["max_stable_Ts"]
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


def test_cli_bad_controller_exits_2(capsys):
    assert cli.main(["linearize", "--controller", "af"]) == 2
    assert "--controller: expected one of pid, fnnsmc" in capsys.readouterr().err


@pytest.mark.parametrize("call, exc, match", [
    (lambda: linear.linearize_plant(robot.paper_arm(), [0, 0]), ModelError, "not differentiable at qdot = 0"),
    (lambda: linear.linearize_plant(robot.paper_arm().with_friction("none"), [0, 0, 0]), ModelError,
     r"q: expected shape \(2,\)"),
    (lambda: linear.linearize_plant(robot.paper_arm().with_friction("none"), [0, 0], qdot=[1, 0]), ModelError,
     "tau: expected the torque at a moving operating point"),
    (lambda: L.linearize_loop("pid", friction="sign"), ConfigError, "friction: expected one of smooth, none"),
    (lambda: L.linearize_loop("xyz"), ConfigError, "controller: expected one of pid, fnnsmc"),
    (lambda: L.linearize_loop("pid", robust="drop"), ConfigError, "robust: 'drop' needs the robust term tau_s"),
    (lambda: L.linearize_loop("pid", robust="maybe"), ConfigError, "robust: expected one of keep, drop"),
    (lambda: L.linearize_loop("pid", [0.1, 0.2, 0.3]), ConfigError, r"--at: expected shape \(2,\)"),
    (lambda: L.broken_loop(L.linearize_loop("pid"), 2), ConfigError, r"joint: expected an integer in \[0, 2\)"),
    (lambda: L.spectral_radius(L.linearize_loop("pid"), -1e-3), ConfigError, "Ts: expected values > 0"),
    (lambda: L.sinusoid_amplitude([0, 1, 2], [0, 1, 2], 15.0, t_start=1.0), ConfigError, "at least 10 samples"),
    (lambda: L.disturbance_gain(L.linearize_loop("pid"), amplitude=[1, 2, 3]), ConfigError,
     r"amplitude: expected shape \(2,\)"),
])
def test_bad_inputs_raise(call, exc, match):
    with pytest.raises(exc, match=match):
        call()


def test_report_section_has_both_numbers(disturbance_runs):
    md = L.linearization_report_section(simulations=disturbance_runs)
    assert md.startswith("## Linearised closed loops")
    assert "| pid | none | 0 |" in md and "| fnnsmc | none, drop, learned | 1 |" in md
    assert "max stable Ts" in md and "tanh(qdot/0.01)" in md
    assert "| pid | smooth | -0.00" in md and "| fnnsmc | none, drop |" in md  # both frictions, both models
    assert "frozen at 8 points of one period" in md
