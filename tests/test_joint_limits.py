"""Joint limits: violations reported per run (metrics, JSON, CLI exit 5) and the hard-stop plant model."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fnnsmc_cg.cli import main as cli_main
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.effects import joint_limits
from fnnsmc_cg.sim.metrics import LimitWatch, compute_metrics
from fnnsmc_cg.sim.simulate import EXIT_LIMITS, simulate
from symbolic.errors import ConfigError

TIGHT = dict(q_min=[-0.3, -1.0], q_max=[0.3, 1.0], qdot_max=[1.0, 10.0])


def test_limit_watch_first_time_value_and_peak_chunk_by_chunk():
    Ts = 0.01
    q = np.array([0.0, 0.2, 0.6, 0.4, 0.9, 0.1])
    X = np.column_stack([q, -q, np.zeros(6), np.array([0, 0, 0, 3.0, -5.0, 0])])   # n = 2: q0, q1, qd0, qd1
    whole = LimitWatch(("a", "b"), (-1.0, -0.5), (0.5, 1.0), (10.0, 4.0), Ts)
    whole.add(0, X[0], X[1:])
    parts = LimitWatch(("a", "b"), (-1.0, -0.5), (0.5, 1.0), (10.0, 4.0), Ts)
    parts.add(0, X[0], X[1:3])
    parts.add(3, X[3], X[4:])
    assert whole.result() == parts.result()
    got = {(v["joint"], v["limit"]): v for v in whole.result()}
    assert set(got) == {("a", "q_max"), ("b", "q_min"), ("b", "qdot_max")}
    assert got[("a", "q_max")]["t"] == pytest.approx(0.02) and got[("a", "q_max")]["value"] == 0.6
    assert got[("a", "q_max")]["peak"] == 0.9 and got[("a", "q_max")]["t_peak"] == pytest.approx(0.04)
    assert got[("b", "q_min")]["peak"] == -0.9
    assert got[("b", "qdot_max")]["value"] == -5.0
    none = LimitWatch(("a", "b"), (-math.inf,) * 2, (math.inf,) * 2, (math.inf,) * 2, Ts)
    none.add(0, X[0], X[1:])
    assert none.result() == ()


@pytest.mark.parametrize("log", [True, False])
def test_violations_are_reported_the_same_by_every_backend(log):
    runs = [simulate("pid", "nominal", backend=b, duration=1.6, limits=TIGHT, log=log) for b in ("c", "vm")]
    assert runs[0].limit_violations == runs[1].limit_violations
    v = {(x["joint"], x["limit"]): x for x in runs[0].limit_violations}
    assert set(v) == {("joint1", "qdot_max"), ("joint1", "q_max"), ("joint1", "q_min")}
    assert v[("joint1", "q_max")]["value"] > 0.3 and v[("joint1", "q_max")]["peak"] == pytest.approx(0.565, abs=1e-3)
    r = simulate("pid", "nominal", backend="vm", duration=1.6, limits=TIGHT)
    assert compute_metrics(r).limit_violations == r.limit_violations
    if log:   # the first time is the first recorded sample beyond the limit
        k = int(round(v[("joint1", "q_max")]["t"] / r.Ts))
        assert r.q[k, 0] > 0.3 and (r.q[:k, 0] <= 0.3).all()
    free = simulate("pid", "nominal", backend="vm", duration=1.6)
    assert free.limit_violations == ()          # the paper arm has no limits of its own


@pytest.mark.slow
def test_robot_limits_come_from_the_description():
    sc = get_scenario("sine", robot="ur5")
    names, lo, hi, vmax = joint_limits(sc, sc.plant())
    assert len(names) == 6 and hi[2] == pytest.approx(math.pi) and vmax[0] == 3.15
    from fnnsmc_cg.presets import controller_for
    r = simulate(controller_for("pid", "ur5"), sc, backend="c", duration=0.3, limits=dict(qdot_max=0.05))
    assert r.limit_violations and {v["joint"] for v in r.limit_violations} <= set(names)
    assert all(v["limit"] == "qdot_max" for v in r.limit_violations)


def test_hard_stop_holds_the_joint_at_its_limit():
    kw = dict(duration=1.6, limits=dict(TIGHT, hard_stop=True))
    rc, rv = (simulate("pid", "nominal", backend=b, **kw) for b in ("c", "vm"))
    assert np.array_equal(rc.q, rv.q) and rc.diverged is None
    # the stop's penetration: torque / K, a few mrad at the controller's torques
    assert 0.3 < rc.q[:, 0].max() < 0.31 and -0.31 < rc.q[:, 0].min() < -0.3
    K = rc.effects["hard_stop"]["stiffness"][0]
    assert rc.q[:, 0].max() - 0.3 < 1.2 * np.abs(rc.tau[:, 0]).max() / K
    free = simulate("pid", "nominal", backend="vm", duration=1.6, limits=TIGHT)
    assert free.q[:, 0].max() > 0.5
    with pytest.raises(ConfigError, match="limits.hard_stop: the robot has no position limits"):
        simulate("pid", "nominal", backend="vm", duration=0.1, limits=dict(hard_stop=True))


def test_cli_exit_code_summary_and_json(tmp_path, capsys):
    sc = get_scenario("nominal").to_dict()
    sc["limits"] = TIGHT
    from fnnsmc_cg.scenarios import scenario_from_dict
    p = tmp_path / "tight.toml"
    p.write_text(scenario_from_dict(sc).to_toml())
    out = tmp_path / "r.json"
    rc = cli_main(["simulate", "--controller", "pid", "--scenario", str(p), "--duration", "1.6", "--json", str(out)])
    io = capsys.readouterr()
    assert rc == EXIT_LIMITS == 5
    assert "LIMIT joint 1 (joint1): q_max = 0.3 [rad or m] left at t = " in io.out
    assert "joint limits: 3 violation(s)" in io.err and len(io.err.strip().splitlines()) == 1
    doc = json.loads(out.read_text())
    assert {v["limit"] for v in doc["limit_violations"]} == {"q_max", "q_min", "qdot_max"}
    rc = cli_main(["simulate", "--controller", "pid", "--scenario", str(p), "--duration", "1.6", "--hard-stop"])
    assert rc == EXIT_LIMITS     # the stop is stiff, not rigid: a few mrad beyond the limit still count
    assert cli_main(["simulate", "--controller", "pid", "--duration", "0.2"]) == 0


def test_a_stop_too_stiff_for_rk4_is_warned_about():
    kw = dict(duration=0.05)
    with pytest.warns(RuntimeWarning, match=r"limits.stop_stiffness: joint 1's stop has h \|lambda\|"):
        simulate("pid", "nominal", backend="vm", limits=dict(TIGHT, hard_stop=True, stop_stiffness=1e9), **kw)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        simulate("pid", "nominal", backend="vm", limits=dict(TIGHT, hard_stop=True), **kw)         # the defaults


def test_encoder_counts_or_metres_by_joint_type():
    from fnnsmc_cg.sim.effects import Sensing

    se = Sensing(n=4, encoder=[4096, 0, 1e-5, 1024])
    r = se.resolution("RRPR")
    assert r == (2 * math.pi / 4096, 0.0, 1e-5, 2 * math.pi / 1024)
    sc = get_scenario("sine", robot="scara")
    from fnnsmc_cg.sim.effects import loop_effects
    from dataclasses import replace
    fx = loop_effects(replace(sc, sensing=se), sc.plant(), 1e-3, 1, 100)
    assert fx.resolution == r
