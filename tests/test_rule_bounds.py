"""The bounds rule (:mod:`symbolic.bounds`, stated in :mod:`symbolic.outputs`): every input is
bounded before work or memory depends on it (issue 25, items 9, 10, 11 and 13)."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from fnnsmc_cg import cli
from fnnsmc_cg.sim import sweep
from symbolic import bounds
from symbolic.errors import ConfigError, ModelError
from symbolic.model.chain import Body, Joint, SerialChain

DATA = Path(__file__).resolve().parent / "data"
PAPER_URDF = (DATA / "paper_arm.urdf").read_text()


def _one_line_exit_2(argv, capfd, match):
    try:
        rc = cli.main(argv)
    except SystemExit as exc:
        rc = exc.code
    err = capfd.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert match in err, err
    return err


# -- item 9: joints, file sizes, runs, workers, every number ------------------------------------------

def _chain(n):
    return SerialChain(joints=tuple(Joint(f"j{i}", "revolute", axis=(0, 0, 1)) for i in range(n)),
                       bodies=tuple(Body(f"b{i}", 1.0, (0.1, 0, 0), np.eye(3) * 0.01) for i in range(n)))


def test_a_chain_of_more_than_max_joints_is_refused():
    assert _chain(bounds.MAX_JOINTS).n == bounds.MAX_JOINTS
    with pytest.raises(ModelError, match=rf"^joints: expected at most {bounds.MAX_JOINTS} joints \(MAX_JOINTS\), got 33$"):
        _chain(bounds.MAX_JOINTS + 1)


def test_a_robot_file_of_200_joints_is_refused_before_any_model(tmp_path, capfd):
    dh = "".join("[[dh]]\na = 0.1\nd = 0.0\nalpha = 0.0\nmass = 1.0\ncom = [0.05, 0.0, 0.0]\n"
                 "inertia = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]]\n\n" for _ in range(200))
    path = tmp_path / "long.toml"
    path.write_text(f'name = "long"\nconvention = "standard"\n\n{dh}')
    _one_line_exit_2(["simulate", "--controller", "pid", "--robot", str(path), "--backend", "vm", "--duration", "0.01"],
                     capfd, "at most 32 joints")


def test_a_urdf_larger_than_the_bound_is_refused_before_it_is_read(tmp_path):
    pytest.importorskip("yourdfpy")
    from symbolic.model.urdf import from_urdf
    big = tmp_path / "big.urdf"
    with open(big, "wb") as fh:                     # sparse: nothing is written but its size
        fh.truncate(bounds.MAX_FILE_BYTES + 1)
    with pytest.raises(ModelError, match=rf"^path: expected a file of at most {bounds.MAX_FILE_BYTES} bytes, got "
                                         rf"{bounds.MAX_FILE_BYTES + 1} bytes"):
        from_urdf(big)


@pytest.mark.parametrize("runs", [10 ** 23, 10 ** 9, getattr(sweep, "MAX_RUNS", 10 ** 6) + 1])
def test_sweep_runs_are_bounded_by_memory(runs, capfd, tmp_path):
    _one_line_exit_2(["sweep", "--controller", "pid", "--runs", str(runs), "--out", str(tmp_path / "o")], capfd,
                     f"runs: expected at most {sweep.MAX_RUNS} runs per controller")
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_sweep_workers_are_bounded_by_cores_and_runs(tmp_path):
    res = sweep.run_sweep(sweep.SweepSpec(("pid",), runs=2, duration=0.02), workers=40, plot=False)
    assert res.executor == "local, this process"             # 2 runs are one block: one worker, not 40
    with pytest.raises(ConfigError, match=rf"workers: expected at most {sweep.MAX_WORKERS}"):
        sweep.run_sweep(sweep.SweepSpec(("pid",), runs=2), workers=sweep.MAX_WORKERS + 1)


@pytest.mark.parametrize("argv, match", [
    (["sweep", "--controller", "pid", "--runs", "2", "--payload", "0:1e7"], "--payload: expected numbers within +-1e+06"),
    (["sweep", "--controller", "pid", "--runs", "2", "--disturbance-scale=1e300"], "--disturbance-scale: expected numbers"),
    (["sweep", "--controller", "pid", "--runs", "2", "--friction-scale=0:2e6"], "--friction-scale: expected numbers"),
    (["sweep", "--controller", "pid", "--runs", "2", "--q0-spread", "1e300"], "q0_spread: expected at most"),
    (["linearize", "--gain", "Kp=1e300"], "--gain: Kp: expected a finite number within +-1e+06"),
    (["linearize", "--gain", "Kp=80,1e7"], "--gain: Kp: expected a finite number within +-1e+06"),
    (["linearize", "--Ts", "1e308"], "--Ts: expected a sample time in [1e-06, 0.1] s"),
    (["linearize", "--Ts", "1e-300", "--discrete"], "--Ts: expected a sample time in [1e-06, 0.1] s"),
    (["linearize", "--at", "1e300,0"], "--at: expected numbers within +-1e+06 rad"),
])
def test_every_number_is_bounded(argv, match, capfd, tmp_path):
    _one_line_exit_2([*argv, *(["--out", str(tmp_path / "o")] if argv[0] == "sweep" else [])], capfd, match)


@pytest.mark.parametrize("old, new, match", [
    ('<origin xyz="0.8 0 0" rpy="0 0 0"/>\n    <axis', '<origin xyz="0.8 0 0" rpy="1e300 0 0"/>\n    <axis',
     r"<origin rpy> of the joint 'joint2': expected numbers within \+-1e\+06"),
    ('<dynamics damping="0.0" friction="0.5"/>', '<dynamics damping="0.0" friction="0.5"/><limit effort="nan" '
     'velocity="1" lower="-1" upper="1"/>', r"<limit effort> of the joint 'joint2': expected finite numbers"),
    ('<dynamics damping="0.0" friction="0.5"/>', '<dynamics damping="0.0" friction="0.5"/><limit effort="inf" '
     'velocity="1" lower="-1" upper="1"/>', r"<limit effort> of the joint 'joint2': expected finite numbers"),
])
def test_urdf_numbers_beyond_the_bound_or_not_finite_are_refused(old, new, match, tmp_path):
    pytest.importorskip("yourdfpy")
    from symbolic.model.urdf import from_urdf
    i = PAPER_URDF.rindex(old)
    path = tmp_path / "arm.urdf"
    path.write_text(PAPER_URDF[:i] + new + PAPER_URDF[i + len(old):])
    with pytest.raises(ModelError, match=match):
        from_urdf(path)


# -- item 10: name lengths where file names are made from them -----------------------------------------

def test_a_245_character_robot_name_is_refused_in_one_line(tmp_path, capfd):
    pytest.importorskip("yourdfpy")
    path = tmp_path / "long.urdf"
    path.write_text(PAPER_URDF.replace('<robot name="paper_arm">', f'<robot name="{"a" * 245}">'))
    for command in (["codegen", "--robot", str(path), "--out", str(tmp_path / "b")],
                    ["simulate", "--controller", "pid", "--robot", str(path), "--duration", "0.01"]):
        _one_line_exit_2(command, capfd, f"name: expected a name of at most {bounds.MAX_NAME} characters")
    assert not (tmp_path / "b").exists()
    path.write_text(PAPER_URDF.replace('<robot name="paper_arm">', f'<robot name="{"a" * bounds.MAX_NAME}">'))
    from symbolic.model.urdf import from_urdf
    assert from_urdf(path).name == "a" * bounds.MAX_NAME


def test_a_long_scenario_name_is_refused(tmp_path):
    from fnnsmc_cg.scenarios import load_scenario
    path = tmp_path / "s.toml"
    path.write_text(f'name = "{"s" * 49}"\nq0 = [0.0, 0.0]\n[[reference]]\noffset = 0.0\n[[reference]]\noffset = 0.0\n')
    with pytest.raises(ConfigError, match=f"name: expected a name of at most {bounds.MAX_NAME} characters"):
        load_scenario(path)


@pytest.mark.slow
def test_the_longest_names_still_compile_and_run(tmp_path):
    """A robot and a scenario of MAX_NAME characters each: the derived C and cache file names fit."""
    pytest.importorskip("yourdfpy")
    from fnnsmc_cg.sim.simulate import simulate
    from fnnsmc_cg.presets import controller_for
    from fnnsmc_cg.scenarios import get_scenario
    path = tmp_path / "long.urdf"
    path.write_text(PAPER_URDF.replace('<robot name="paper_arm">', f'<robot name="{"r" * bounds.MAX_NAME}">'))
    sc = get_scenario(_long_scenario(tmp_path), robot=str(path))
    res = simulate(controller_for("pid", str(path)), sc, backend="c", duration=0.01)
    assert res.backend == "c"


def _long_scenario(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(f'name = "{"s" * bounds.MAX_NAME}"\nq0 = [0.0, 0.0]\n[[reference]]\noffset = 0.1\n'
                 f'[[reference]]\noffset = 0.1\n')
    return p


# -- item 11: two robots that are one C name -------------------------------------------------------------

def test_two_robots_of_one_c_name_are_refused(tmp_path, capfd):
    """A scenario naming ``arm-1`` and ``--robot`` naming ``arm 1`` (ten times the masses) are two
    robots with one C name: refused, not A's plant run with B's gains."""
    pytest.importorskip("yourdfpy")
    a = tmp_path / "a.urdf"
    a.write_text(PAPER_URDF.replace('<robot name="paper_arm">', '<robot name="arm-1">'))
    b = tmp_path / "b.urdf"
    b.write_text(PAPER_URDF.replace('<robot name="paper_arm">', '<robot name="arm 1">')
                 .replace('<mass value="2.0"/>', '<mass value="20.0"/>').replace('<mass value="1.0"/>',
                                                                                 '<mass value="10.0"/>'))
    sc = tmp_path / "sc.toml"
    sc.write_text(f'name = "mixed"\nrobot = "{a}"\nq0 = [0.0, 0.0]\nduration = 0.01\n'
                  '[[reference]]\noffset = 0.1\n[[reference]]\noffset = 0.1\n')
    _one_line_exit_2(["simulate", "--controller", "pid", "--scenario", str(sc), "--robot", str(b), "--backend", "vm"],
                     capfd, "name two different robots that are both 'arm_1' as C names")
    # the same robot by two paths is still one robot
    c = tmp_path / "c.urdf"
    c.write_text(a.read_text())
    assert cli.main(["simulate", "--controller", "pid", "--scenario", str(sc), "--robot", str(c),
                     "--backend", "vm"]) == 0


# -- item 13: checks that came late -------------------------------------------------------------------

@pytest.mark.parametrize("argv, match", [
    (["paper", "--duration", "3.0000001"], "duration: expected a whole number of samples of Ts = 0.001 s"),
    (["paper", "--duration", "3.001"], "duration: expected at least 3.002 s"),
    (["bench", "--quick", "--robot", "nonexist"], "robots: expected names of"),
    (["bench", "--rule", "1000000000000"], "rules: expected at most 20000 rules (MAX_RULES)"),
    (["bench", "--rule", "19881"], "(MAX_FNN_INSTRUCTIONS), got 19881 rules"),
    (["simulate", "--controller", "pid", "--duration", "0.0015"],
     "--duration: expected a whole number of samples of Ts = 0.001 s, got 0.0015 s (1.5 samples); give 0.001 or 0.002"),
])
def test_late_checks_come_first(argv, match, capfd, tmp_path, monkeypatch):
    """Refused in one line before any work (the paper job, the bench's timings, the simulation)."""
    from fnnsmc_cg import timing
    from fnnsmc_cg.report import paper
    monkeypatch.setattr(timing, "c_step_ns", lambda *a, **k: pytest.fail("the bench ran"))
    monkeypatch.setattr(paper, "_run_into", lambda *a, **k: pytest.fail("the paper job ran"))
    _one_line_exit_2([*argv, *(["--out", str(tmp_path / "p")] if argv[0] == "paper" else [])], capfd, match)


def test_whole_samples():
    assert bounds.check_whole_samples("d", 0.002, 0.001) == 2
    assert bounds.check_whole_samples("d", 10.0, 0.001) == 10000
    with pytest.raises(ConfigError, match=r"^d: expected at least one sample of Ts = 0.001 s, got 0.0004 s$"):
        bounds.check_whole_samples("d", 0.0004, 0.001)
