"""The URDF front end (symbolic/model/urdf.py, robot.from_urdf): structure, merging rules and errors.

Tests that parse a URDF are marked slow: importing the parser (yourdfpy, which imports trimesh
and scipy) alone takes about 3 s.  The numerical comparison with Pinocchio is tests/test_pinocchio.py.
"""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from closed_form import paper_F, paper_MCG
from symbolic import paper_data
from symbolic.model import robot
from symbolic.model.chain import rpy_matrix
from symbolic.errors import ModelError
from symbolic.model.urdf import URDF_EXTRA, c_name, chain_to_urdf, matrix_rpy
from symbolic.model.urdf import from_urdf
from symbolic.model.toml_file import load_robot_file

DATA = Path(__file__).resolve().parent / "data"
RTOL, ATOL = 1e-12, 1e-12     # see test_chain.py


# ---------------------------------------------------------------------------------------------
# fast: no parser needed

def test_missing_file_is_a_model_error():
    with pytest.raises(ModelError, match="path: expected an existing URDF file"):
        from_urdf(DATA / "no_such.urdf")


def test_missing_parser_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "yourdfpy", None)        # import yourdfpy -> ImportError
    with pytest.raises(ImportError, match=r"pip install 'yourdfpy>=0\.0\.56'"):
        from_urdf(DATA / "paper_arm.urdf")
    assert URDF_EXTRA == "pip install 'yourdfpy>=0.0.56'"


@pytest.mark.parametrize("text, expected", [("panda-arm 2", "panda_arm_2"), ("2link", "r2link"), ("__", "urdf_arm"),
                                            ("ur5", "ur5")])
def test_c_name(text, expected):
    assert c_name(text) == expected


@pytest.mark.parametrize("rpy", [(0.3, -0.4, 1.1), (0.0, math.pi / 2, 0.2), (1.0, -math.pi / 2, 0.0), (3.0, 0.1, -3.0)])
def test_matrix_rpy_round_trip(rpy):
    R = rpy_matrix(rpy)
    # 1e-14: a handful of trig evaluations; gimbal lock (pitch +-pi/2) changes the angles, not the matrix
    np.testing.assert_allclose(rpy_matrix(matrix_rpy(R)), R, rtol=0, atol=1e-14)


def test_chain_to_urdf_text():
    text = chain_to_urdf(robot.puma560().chain)
    assert text.count('type="revolute"') == 6 and '<link name="flange"/>' in text and 'robot name="puma560"' in text


# ---------------------------------------------------------------------------------------------
# slow: parse the files

def _need_parser():
    pytest.importorskip("yourdfpy", reason=f"the URDF parser is an optional extra: {URDF_EXTRA}")


@pytest.mark.slow
def test_paper_arm_urdf_matches_closed_form_with_its_friction():
    _need_parser()
    arm = from_urdf(DATA / "paper_arm.urdf", gravity=(0.0, -paper_data.GRAVITY, 0.0))
    assert arm.name == "paper_arm" and arm.joint_types == "RR" and arm.q_min is None and arm.qdot_max is None
    assert arm.friction.coulomb == paper_data.COULOMB and arm.friction.model == "sign"
    rng = np.random.default_rng(9)
    for _ in range(10):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        M, C, G = paper_MCG(q, qd)
        np.testing.assert_allclose(arm.eval_M(q), M, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(arm.eval_C(q, qd), C, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(arm.eval_G(q), G, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(arm.eval_F(qd), paper_F(qd), rtol=0, atol=0)


@pytest.mark.slow
def test_ur5_structure_limits_and_tip():
    _need_parser()
    arm = from_urdf(DATA / "ur5.urdf")
    assert arm.n == 6 and arm.name == "ur5" and arm.friction.model == "none"
    assert arm.parameters["joint_names"][0] == "shoulder_pan_joint" and arm.parameters["joint_names"][-1] == "wrist_3_joint"
    assert arm.tau_max == (150.0, 150.0, 150.0, 28.0, 28.0, 28.0) and arm.qdot_max[0] == 3.15
    assert arm.q_min[2] == pytest.approx(-3.14159265359, abs=0) and arm.q_max[0] == pytest.approx(6.28318530718, abs=0)
    np.testing.assert_array_equal(arm.chain.tool, np.eye(4))
    # tip = tool0 (a fixed frame beyond the last joint): same dynamics, the flange moves to tool0
    arm0 = from_urdf(DATA / "ur5.urdf", tip="tool0", name="ur5_tool0")
    np.testing.assert_allclose(arm0.chain.tool[:3, 3], [0.0, 0.0823, 0.0], atol=1e-15)
    q = np.linspace(-1, 1, 6)
    np.testing.assert_allclose(arm0.eval_M(q), arm.eval_M(q), rtol=RTOL, atol=ATOL)


@pytest.mark.slow
def test_prismatic_fixed_merging_and_friction():
    _need_parser()
    arm = from_urdf(DATA / "prismatic_fixed.urdf")
    ch = arm.chain
    assert ch.joint_types == "RPRR" and [j.name for j in ch.joints] == ["yaw", "lift", "elbow", "wrist"]
    # base and column never move (before the first joint); camera merges into the turret, the spacer into
    # the carriage, flange (and the massless tcp) into the hand
    masses = [b.mass for b in ch.bodies]
    np.testing.assert_allclose(masses, [3.0 + 0.4, 1.5 + 0.8, 1.2, 0.5 + 0.3], rtol=1e-15)
    assert arm.friction.coulomb == (0.5, 2.0, 0.3, 0.0) and arm.friction.viscous == (0.2, 5.0, 0.1, 0.0)
    assert arm.q_min is None                   # the continuous elbow has no position limits
    assert arm.tau_max is None                 # ... nor an effort limit
    np.testing.assert_allclose(np.linalg.norm(ch.joints[1].axis), 1.0, rtol=1e-15)


@pytest.mark.slow
def test_panda_needs_a_tip_and_locks_the_fingers():
    _need_parser()
    with pytest.raises(ModelError, match=r"tip: the moving joints do not form one chain .*panda_finger_joint"):
        from_urdf(DATA / "panda.urdf")
    arm = from_urdf(DATA / "panda.urdf", tip="panda_hand")
    assert arm.n == 7 and arm.joint_types == "R" * 7
    # hand and fingers merged into link 7
    np.testing.assert_allclose(arm.chain.bodies[-1].mass, 0.735522 + 0.73 + 2 * 0.015, rtol=1e-14)
    assert arm.tau_max == (87.0,) * 4 + (12.0,) * 3
    with pytest.raises(ModelError, match="joint 'panda_finger_joint2': mimic joints are not supported"):
        from_urdf(DATA / "panda.urdf", tip="panda_rightfinger")


@pytest.mark.slow
def test_chain_to_urdf_round_trip_through_the_parser(tmp_path):
    _need_parser()
    dh = load_robot_file(Path(robot.__file__).parent / "shipped" / "scara.toml")
    path = tmp_path / "scara.urdf"
    path.write_text(chain_to_urdf(dh.chain))
    back = from_urdf(path, friction=None, name="scara_back")
    assert back.joint_types == "RRPR"
    rng = np.random.default_rng(10)
    for _ in range(5):
        q, qd = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
        # armature is not part of URDF: compare without it
        arm = np.diag([j.armature for j in dh.chain.joints])
        np.testing.assert_allclose(back.eval_M(q), dh.eval_M(q) - arm, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(back.eval_C(q, qd), dh.eval_C(q, qd), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(back.eval_G(q), dh.eval_G(q), rtol=RTOL, atol=ATOL)


_HEAD = '<?xml version="1.0"?>\n<robot name="t">\n'
_L = '<link name="{0}"><inertial><mass value="1"/><origin xyz="0.1 0 0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>\n'
_J = ('<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/><axis xyz="0 0 1"/>'
      '<limit lower="-1" upper="1" effort="1" velocity="1"/>{4}</joint>\n')


def _write(tmp_path, body, name="t.urdf"):
    p = tmp_path / name
    p.write_text(_HEAD + body + "</robot>\n")
    return p


@pytest.mark.slow
@pytest.mark.parametrize("body, kwargs, match", [
    ('<link name="base"/>' + _L.format("a") + _J.format("free", "floating", "base", "a", ""), {},
     "joint 'free': type 'floating' is not supported"),
    ('<link name="base"/>' + _L.format("a") + _J.format("slide", "planar", "base", "a", ""), {},
     "joint 'slide': type 'planar' is not supported"),
    ('<link name="base"/>' + _L.format("a") + _L.format("b") + _J.format("j1", "revolute", "base", "a", "")
     + _J.format("j2", "revolute", "a", "b", '<mimic joint="j1"/>'), {}, "joint 'j2': mimic joints are not supported"),
    ('<link name="base"/><link name="a"/>' + _J.format("j1", "revolute", "base", "a", ""), {},
     r"link 'a': expected an <inertial> element on the body moved by joint 'j1'"),
    ('<link name="base"/>' + _L.format("a") + _L.format("b") + _J.format("j1", "revolute", "base", "a", "")
     + _J.format("j2", "revolute", "base", "b", ""), {}, r"tip: the moving joints do not form one chain"),
    ('<link name="base"/>' + _L.format("a") + _J.format("j1", "revolute", "base", "a", ""), {"root": "nope"},
     "root: expected a link of the URDF, got 'nope'"),
    ('<link name="base"/>' + _L.format("a") + _J.format("j1", "revolute", "base", "a", ""), {"tip": "nope"},
     "tip: expected a link of the URDF, got 'nope'"),
    ('<link name="base"/>' + _L.format("a") + _J.format("j1", "fixed", "base", "a", ""), {},
     "path: expected at least one revolute, continuous or prismatic joint"),
    ('<link name="base"/>' + _L.format("a") + _J.format("j1", "revolute", "base", "a", ""), {"gravity": (0, 0)},
     r"gravity: expected shape \(3,\)"),
    ('<link name="a"/><joint name="j" type="revolute"><child link="a"/></joint>', {}, "path: could not read"),
    ('<link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="zz"/></joint>', {},
     "joint 'j': expected its parent and child among the links, got the unknown link 'zz'"),
    ('<link name="base"/><link name="b2"/>' + _L.format("a") + _J.format("j1", "revolute", "base", "a", ""), {},
     r"root: expected one root link in the URDF, got \['base', 'b2'\]"),
    # bounds: |value| <= MODEL_BOUND = 1e6 (SI units)
    ('<link name="base"/>' + _L.format("a").replace('value="1"', 'value="1e200"')
     + _J.format("j1", "revolute", "base", "a", ""), {}, r"body a: mass: expected \|value\| <= 1e\+06 kg, got 1e\+200"),
    ('<link name="base"/>' + _L.format("a").replace('izz="0.01"', 'izz="1e9"')
     + _J.format("j1", "revolute", "base", "a", ""), {}, r"body a: inertia: expected \|value\| <= 1e\+06 kg m\^2"),
    ('<link name="base"/>' + _L.format("a") + _J.format("j1", "revolute", "base", "a", '<origin xyz="0 0 1e300"/>'),
     {}, r"joint j1: origin translation: expected \|value\| <= 1e\+06 m"),
    ('<link name="base"/>' + _L.format("a") + _J.format("j1", "revolute", "base", "a", '<dynamics friction="1e30"/>'),
     {}, r"joint 'j1': dynamics friction: expected \|value\| <= 1e\+06 N m, got 1e\+30"),
    ('<link name="base"/>' + _L.format("a") + _J.format("j1", "revolute", "base", "a", '<dynamics damping="1e7"/>'),
     {}, r"joint 'j1': dynamics damping: expected \|value\| <= 1e\+06 N m s/rad"),
    ('<link name="base"/>' + _L.format("a").replace('value="1"', 'value="nan"')
     + _J.format("j1", "revolute", "base", "a", ""), {}, r"body a: mass: expected finite values"),
    ('<link name="base"/>' + _L.format("a") + _J.format("j1", "revolute", "base", "a", ""), {"gravity": (0, 0, 1e9)},
     r"gravity: expected \|value\| <= 1e\+06 m/s\^2"),
])
def test_urdf_errors_name_the_element(tmp_path, body, kwargs, match):
    _need_parser()
    with pytest.raises(ModelError, match=match):
        from_urdf(_write(tmp_path, body), **kwargs)
