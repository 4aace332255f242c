"""A controller kind added from this file alone: PD with gravity compensation through every command.

``tau = Kp e + Kd edot + G_R(q)`` (``e = q_des - q``), its symbolic builder written here from the
public building blocks of :mod:`symbolic.control.controller`, its parameters' meanings and units
declared where they are declared, a default-gain rule for any arm, and one registration
(``presets.CONTROLLERS.registered``, undone after each test).  Nothing in the package is edited:
``simulate`` (API and CLI), ``codegen --robot``, ``linearize``, ``sweep`` and ``check`` take it as
they find it in the registry.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from codegen.bundle import bundle_sources
from fnnsmc_cg import presets, tuning
from fnnsmc_cg.cli import main
from fnnsmc_cg.export import build_robot_bundle
from fnnsmc_cg.registry import ControllerEntry, Registry
from fnnsmc_cg.report import claims
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim import numpy_ref
from fnnsmc_cg.sim.simulate import simulate
from symbolic.control.controller import (TS_MEANING, Controller, ParamBuilder, SafetyLimits, declare_safety,
                                         make_controller, safety_layer, step_call, step_symbols)
from symbolic.errors import ConfigError
from symbolic.model.robot import RobotModel, paper_arm

NAME = "pd_g"
ROBOT = "planar3"  # a registered 3-joint arm with gravity


# ---------------------------------------------------------------------------------------------
# the new kind, written from the public building blocks only

@dataclass(frozen=True)
class PDGGains:
    """Gains of ``tau = Kp e + Kd edot + G_R(q)``: Kp [N m/rad], Kd [N m s/rad] per joint, Ts [s]."""

    Kp: tuple
    Kd: tuple
    Ts: float


def pd_g_controller(gains: PDGGains, model: RobotModel, name: str = "pd_g", limits: SafetyLimits | None = None,
                    kd_meaning=("derivative gain", "N m s/rad")) -> Controller:
    """PD with the nominal model's gravity ``G_R(q)`` fed forward; state ``tau_prev[i]`` (the rate limit)."""
    n = model.n
    sym = step_symbols(n, n)
    pb = ParamBuilder()
    Kp = pb.add("Kp", gains.Kp, lo=0.0, meaning=("proportional gain", "N m/rad"))
    Kd = pb.add("Kd", gains.Kd, lo=0.0, meaning=kd_meaning)
    Ts = pb.add("Ts", gains.Ts, lo=0.0, lo_open=True, meaning=TS_MEANING)
    sf = declare_safety(pb, limits, n, model_tau_max=model.tau_max)
    e, edot = sym.q_des - sym.q, sym.qdot_des - sym.qdot
    safe = safety_layer(sf, Kp * e + Kd * edot + model.G(sym.q), sym.state, e, Ts)
    names = [f"tau_prev[{i}]" for i in range(n)]
    log_names = [f"e[{i}]" for i in range(n)] + [f"edot[{i}]" for i in range(n)] + [f"sat[{i}]" for i in range(n)]
    return make_controller(name, "pd_g", sym, safe.tau, safe.tau, ca.vertcat(e, edot, safe.sat), np.zeros(n),
                           names, log_names, gains.Ts, {"Kp": gains.Kp, "Kd": gains.Kd, "Ts": gains.Ts,
                                                        "model": model.name}, pb, feedforward=("G_R",))


def paper_pd_g(Ts: float = presets.TS, name: str = "paper_pd_g", limits: SafetyLimits = presets.SAFETY) -> Controller:
    """The preset on the paper arm: the PID preset's Kp and Kd (Section IV.A), gravity of the derived arm."""
    gains = PDGGains(Kp=presets.PID_GAINS["Kp"], Kd=presets.PID_GAINS["Kd"], Ts=Ts)
    return pd_g_controller(gains, paper_arm(), name=name, limits=limits)


def model_pd_g(model: RobotModel, Ts: float, *, name: str | None = None, limits: SafetyLimits | None = None,
               **kw) -> Controller:
    """Default gains for any arm by the toolkit's rule (``tuning.gain_rule``): Kp = m w^2, Kd = 2 m w."""
    r = tuning.gain_rule(model, Ts)
    m, w = np.asarray(r.m_max), np.asarray(r.w)
    gains = PDGGains(Kp=tuple(m * w ** 2), Kd=tuple(2 * m * w), Ts=Ts)
    return pd_g_controller(gains, model, name=name or f"{model.name}_pd_g",
                           limits=limits or tuning.safety_limits(model), **kw)


@pytest.fixture
def pd_g():
    """The kind registered for one test (then unregistered)."""
    with presets.CONTROLLERS.registered(NAME, "PD + gravity", paper_pd_g, "PD with gravity compensation",
                                        for_robot=model_pd_g, linearize=True) as entry:
        yield entry
    assert NAME not in presets.CONTROLLERS


# ---------------------------------------------------------------------------------------------
# the registry sees it, and forgets it

def test_registration_is_seen_by_every_list_and_undone(pd_g):
    assert isinstance(pd_g, ControllerEntry) and pd_g.kind == NAME and pd_g.numpy is None
    assert NAME in presets.CONTROLLER_NAMES and NAME in presets.LINEARIZED and NAME in presets.FOR_ANY_ROBOT
    assert NAME not in presets.NUMPY_KINDS and NAME not in claims.CONTROLLERS  # no twin, no role in the paper
    assert "pd_g (PD with gravity compensation)" in presets.CONTROLLERS.help()
    from fnnsmc_cg.export import BUNDLE_PRESETS
    assert BUNDLE_PRESETS[NAME] == NAME
    assert presets.get_controller(NAME).kind == NAME


def test_registered_context_and_unregister_undo_a_registration():
    r = Registry("gadget", entry_type=ControllerEntry)
    live = r.view()
    with pytest.raises(RuntimeError, match="boom"):
        with r.registered("a", "A", lambda: 1, "first"):
            assert live == ("a",)
            raise RuntimeError("boom")
    assert "a" not in r and live == ()
    r.register("b", "B", lambda: 2, "second", role="baseline")
    assert r.unregister("b").role == "baseline" and len(r) == 0
    with pytest.raises(ConfigError, match="gadget: expected one of , got 'b'"):
        r.unregister("b")
    with pytest.raises(ConfigError, match="gadget: unknown field numpi for 'c'; expected kind, numpy, linearize, role"):
        r.register("c", "C", lambda: 3, "third", numpi=None)
    with pytest.raises(ConfigError, match="role: expected one of proposed, baseline, ablation, got 'star'"):
        r.register("c", "C", lambda: 3, "third", role="star")
    assert "c" not in r


# ---------------------------------------------------------------------------------------------
# the law, and simulate (API and CLI)

def test_step_is_pd_plus_gravity(pd_g):
    model = presets.get_model(ROBOT)
    ctrl = presets.controller_for(NAME, ROBOT)
    assert ctrl.kind == NAME and ctrl.n == 3 and ctrl.feedforward == ("G_R",)
    assert ctrl.param_groups() == ("Kp", "Kd", "Ts", "tau_max", "dtau_max", "e_max") and not ctrl.missing_meanings()
    rng = np.random.default_rng(7)
    q, qdot, q_des, qdot_des = (rng.uniform(-0.05, 0.05, 3) for _ in range(4))
    tau = np.asarray(step_call(ctrl, 0.0, q, qdot, q_des, qdot_des, np.zeros(3), ctrl.x0)[0]).ravel()
    kp, kd = (np.asarray(ctrl.params[k]) for k in ("Kp", "Kd"))
    want = kp * (q_des - q) + kd * (qdot_des - qdot) + np.asarray(model.G(q)).ravel()
    # one expression graph evaluated in double: a few ulps of the largest term (|G| ~ 20 N m)
    assert_allclose(tau, want, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_simulate_api_and_cli(pd_g, tmp_path, capsys):
    sc = get_scenario("sine", robot=ROBOT)
    res = simulate(presets.controller_for(NAME, ROBOT), sc, backend="vm", duration=0.2)
    assert res.diverged is None and np.all(np.isfinite(res.tau))
    out = tmp_path / "pd_g.json"
    assert main(["simulate", "--controller", NAME, "--robot", ROBOT, "--backend", "vm", "--duration", "0.2",
                 "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["controller"] == NAME and doc["controller_name"] == "planar3_pd_g" and doc["diverged"] is None
    assert doc["samples"] == res.n_samples
    capsys.readouterr()
    # no NumPy twin: the numpy backend refuses it, listing the kinds that have one (from the registry)
    assert main(["simulate", "--controller", NAME, "--backend", "numpy", "--duration", "0.2"]) == 2
    assert ("backend: 'numpy' implements only the controllers pid, fnnsmc, got controller kind 'pd_g'"
            in capsys.readouterr().err)


@pytest.mark.slow
def test_simulate_compiled_backend(pd_g):
    # the paper arm and its preset (no --robot); the compiled loop agrees with the VM
    c, v = (simulate(NAME, "nominal", backend=b, duration=0.3) for b in ("c", "vm"))
    assert c.backend == "c" and c.diverged is None
    # the same expressions, compiled with -O2 vs. CasADi's VM: rounding only (|q| < 1 rad)
    assert_allclose(c.q, v.q, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# codegen: the header carries the meanings and units declared in the builder

@pytest.mark.parametrize("robot", [ROBOT, "paper"])
def test_codegen_header_documents_every_parameter(pd_g, robot, tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["codegen", "--robot", robot, "--controller", NAME, "--out", str(out)]) == 0
    ctrl = "planar3_pd_g" if robot == ROBOT else "paper_pd_g"
    n = 3 if robot == ROBOT else 2
    h = (out / "controller" / f"{ctrl}.h").read_text()
    assert f"(kind pd_g)" in h
    last = n - 1
    for line in (f"Kp[0] .. Kp[{last}]: proportional gain [N m/rad]; valid [0.0, inf)",
                 f"Kd[0] .. Kd[{last}]: derivative gain [N m s/rad]; valid [0.0, inf)",
                 "Ts: sample time [s]; valid (0.0, inf); default 0.001",
                 f"tau_max[0] .. tau_max[{last}]: torque limit |tau_i| <= tau_max[i] [N m]",
                 f"e_max[0] .. e_max[{last}]: tracking-error plausibility bound"):
        assert line in h, line
    assert f"{ctrl}_real Kp[{n}];" in h


def test_a_parameter_without_meaning_stops_the_bundle_writer(tmp_path, capsys):
    def builder(model, Ts, **kw):
        return model_pd_g(model, Ts, kd_meaning=None, **kw)   # Kd declared without its meaning

    sc = get_scenario("sine", robot=ROBOT)
    ctrl = builder(presets.get_model(ROBOT), presets.TS)
    assert ctrl.missing_meanings() == ("Kd",)
    with pytest.raises(ConfigError, match=r"controller.param_meanings: the parameter Kd of 'planar3_pd_g' "
                                          r"\(kind pd_g\) has no meaning and unit for the C header; declare them "
                                          r"where the parameter is declared, ParamBuilder.add\(\.\.\., meaning="):
        bundle_sources(ctrl, sc.plant(), sc.reference_function(), sc.disturbance_function(), q0=sc.q0,
                       qdot0=sc.qdot0, duration=0.1, n_sub=1)
    with presets.CONTROLLERS.registered("pd_g_undoc", "PD + G (undocumented)", paper_pd_g, "Kd without meaning",
                                        for_robot=builder):
        with pytest.raises(ConfigError, match="the parameter Kd of"):
            build_robot_bundle(ROBOT, "pd_g_undoc")
        out = tmp_path / "c"
        assert main(["codegen", "--robot", ROBOT, "--controller", "pd_g_undoc", "--out", str(out)]) == 2
        assert "the parameter Kd of 'planar3_pd_g' (kind pd_g) has no meaning and unit" in capsys.readouterr().err
        assert not out.exists()
    # a meaning without its unit (or of the wrong type) is refused where it is declared
    pb = ParamBuilder()
    with pytest.raises(ConfigError, match=r"Kd: expected a meaning with its unit \('1' when dimensionless"):
        pb.add("Kd", 1.0, meaning=("derivative gain", ""))
    with pytest.raises(ConfigError, match="Kd: expected its meaning as a pair"):
        pb.add("Kd", 1.0, meaning="derivative gain")
    assert pb.names == []


# ---------------------------------------------------------------------------------------------
# linearize, sweep, check

def test_linearize_api(pd_g):
    from fnnsmc_cg.linearize import linearize_loop

    from fnnsmc_cg.linearize import CONTROLLER_CHOICES

    assert NAME in CONTROLLER_CHOICES       # the CLI's choices: a live view of the registry
    model = presets.get_model(ROBOT)
    loop = linearize_loop(presets.controller_for(NAME, model), model=model, friction="none")
    assert loop.kind == NAME and loop.nominal is None   # no F_R in its torque: nothing to smooth
    A = loop.matrices()[0]
    assert np.all(np.linalg.eigvals(A).real < 0)        # PD + G at rest: stable, gravity cancelled


_HOLD = """name = "hold"
description = "hold one pose of planar3"
duration = 1.0
q0 = [0.25, -0.2, 0.1]
qdot0 = [0.0, 0.0, 0.0]
payload = 0.0
robot = "planar3"
""" + "".join(f"\n[[reference]]\noffset = {c}\nterms = []\n" for c in (0.3, -0.2, 0.1))


@pytest.mark.slow
def test_linearize_cli(pd_g, tmp_path, capsys):
    hold = tmp_path / "hold.toml"
    hold.write_text(_HOLD)
    out = tmp_path / "lin.json"
    assert main(["linearize", "--controller", NAME, "--robot", ROBOT, "--scenario", str(hold), "--at", "0.3,-0.2,0.1",
                 "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["kind"] == NAME and doc["stable"] is True and doc["controller"] == "planar3_pd_g"
    assert doc["along_reference"]["scenario"] == "hold"
    capsys.readouterr()
    # along a moving reference PD + G has no state that gives the inverse-dynamics torque at zero error
    # (no integrator, no M_R/C_R feed-forward): the along-trajectory analysis says so, naming the torque
    assert main(["linearize", "--controller", NAME, "--robot", ROBOT]) == 2
    assert "tau_star: the controller state cannot reach the equilibrium torque" in capsys.readouterr().err
    assert "pd_g (PD with gravity compensation)" in " ".join(_help("linearize").split())


def test_linearize_refuses_a_kind_registered_without_linearize(capsys):
    with presets.CONTROLLERS.registered(NAME, "PD + gravity", paper_pd_g, "PD with gravity compensation",
                                        for_robot=model_pd_g):
        assert main(["linearize", "--controller", NAME]) == 2
        assert "--controller: expected one of pid, af, fnnsmc, smc, ct, got 'pd_g'" in capsys.readouterr().err


@pytest.mark.slow
def test_sweep_cli(pd_g, tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", "--controller", NAME, "--controller", "pid", "--robot", ROBOT, "--runs", "2",
                 "--duration", "0.2", "--workers", "1", "--out", str(out), "--no-plot"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    text = json.dumps(summary)
    assert NAME in text and "pid" in text
    rows = (out / "sweep.csv").read_text().splitlines()
    assert sum(r.startswith(f"{NAME},") for r in rows) == 2


@pytest.mark.slow
def test_check_cli_on_the_arm(pd_g, capsys):
    # check is about the arm (Properties 1-3), not the controller: it runs unchanged next to the new kind
    assert main(["check", "--robot", ROBOT, "--samples", "8"]) == 0
    assert "P1_inertia" in capsys.readouterr().out


def test_run_time_parameters_are_checked_against_the_kind(pd_g):
    ctrl = presets.controller_for(NAME, ROBOT)
    p = ctrl.param_vector({"Kp": 10.0, "Kd[1]": 2.0})
    assert p[ctrl.param_index("Kp[2]")] == 10.0 and p[ctrl.param_index("Kd[1]")] == 2.0
    with pytest.raises(ConfigError, match=r"params: Kd\[0\] = -1.0 is outside its valid range \[0, inf\) "
                                          r"\(planar3_pd_g\)"):
        ctrl.param_vector({"Kd[0]": -1.0})


def _help(command: str) -> str:
    from fnnsmc_cg.cli import build_parser

    return build_parser(command)._subparsers._group_actions[0].choices[command].format_help()


def test_help_of_every_command_lists_it(pd_g):
    for command in ("simulate", "sweep", "linearize"):
        assert "pd_g (PD with gravity compensation)" in " ".join(_help(command).split()), command
    assert "pd_g" in " ".join(_help("codegen").split())
