"""Robot description files (symbolic/model/toml_file.py), the shipped robots, and P1-P4 for every front end."""
import importlib.util
import math
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from symbolic.verify import properties as P
from symbolic.model import robot
from symbolic.model.chain import chain_poses
from symbolic.errors import ModelError
from symbolic.model.toml_file import DH_KEYS, JOINT_KEYS, ROBOTS_DIR, TOP_KEYS, read_robot_file, shipped_robots
from symbolic.model.urdf import from_urdf
from symbolic.model.toml_file import load_robot_file

DATA = Path(__file__).resolve().parent / "data"


def test_shipped_robots_are_listed():
    assert list(shipped_robots()) == ["panda", "scara", "ur5"]
    assert all(p.parent == ROBOTS_DIR and p.suffix == ".toml" for p in shipped_robots().values())


@pytest.mark.parametrize("name, n, joints, convention", [("ur5", 6, "RRRRRR", "standard"),
                                                         ("panda", 7, "RRRRRRR", "modified"),
                                                         ("scara", 4, "RRPR", "standard")])
def test_shipped_robot_files_parse(name, n, joints, convention):
    spec = read_robot_file(shipped_robots()[name])
    ch = spec["chain"]
    assert spec["name"] == name and ch.n == n and ch.joint_types == joints
    assert spec["parameters"]["convention"] == convention and set(spec["limits"]) == {"q_min", "q_max", "qdot_max",
                                                                                      "tau_max"}


@pytest.mark.slow
def test_panda_file_carries_limits_friction_and_flange():
    arm = load_robot_file(shipped_robots()["panda"])
    assert arm.tau_max == (87.0,) * 4 + (12.0,) * 3 and arm.q_min[3] == -3.0718 and arm.qdot_max[-1] == 2.61
    assert arm.friction.model == "sign" and arm.friction.coulomb[0] == 0.245 and arm.friction.viscous[5] == 0.0
    np.testing.assert_allclose(arm.chain.tool[:3, 3], [0.0, 0.0, 0.107], atol=0)
    assert arm.parameters["label"] == "Panda" and repr(arm).startswith("RobotModel('panda', n=7")


def test_scara_gravity_acts_on_the_prismatic_joint_only():
    arm = load_robot_file(shipped_robots()["scara"])
    G = arm.eval_G([0.3, -0.5, 0.1, 0.7])
    # alpha2 = pi turns z2 downwards: the quill's variable grows downwards, gravity pulls it along +q3
    np.testing.assert_allclose(G, [0.0, 0.0, -(1.0 + 0.5) * 9.81, 0.0], rtol=1e-12, atol=1e-12)
    # armature Jm G^2 on joints 1 and 2
    assert arm.chain.joints[0].armature == pytest.approx(3e-5 * 80.0 ** 2, rel=1e-14)


def _write(tmp_path, text, name="arm.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


_ROW = "[[dh]]\nd = 0.1\na = 0.5\nalpha = 0.0\nmass = 1.0\n"


@pytest.mark.parametrize("text, match", [
    ('name = "a"\nmas = 1\n' + _ROW, r"arm.toml: mas: unknown key \(expected one of name, label"),
    ('name = "a"\n' + _ROW + "mas = 1.0\n", r"arm.toml: dh\[0\].mas: unknown key \(expected one of joint, d, a"),
    ('name = "a"\n' + _ROW + "mass = -1.0\n", None),        # duplicate key: invalid TOML
    ('name = "a"\n' + _ROW.replace("mass = 1.0", "mass = -1.0"), r"arm.toml: dh\[0\].mass: expected values >= 0"),
    ('name = "a"\n' + _ROW.replace("mass = 1.0", 'mass = "heavy"'), r"arm.toml: dh\[0\].mass: expected a real number"),
    ('name = "a"\n' + _ROW + "com = [0, 0]\n", r"arm.toml: dh\[0\].com: expected shape \(3,\)"),
    ('name = "a"\n' + _ROW + "inertia = [1, -1, 1]\n", r"arm.toml: dh\[0\].inertia: expected a positive semidefinite"),
    ('name = "a"\n' + _ROW + 'joint = "ball"\n', r"arm.toml: dh\[0\].joint: expected one of revolute, prismatic"),
    ('name = "a"\n' + _ROW + "coulomb = -0.1\n", r"arm.toml: dh\[0\].coulomb: expected values >= 0"),
    ('name = "a"\n' + _ROW + "tau_max = 0.0\n", r"arm.toml: dh\[0\].tau_max: expected values > 0"),
    ('name = "a"\n' + _ROW + "q_min = 1.0\nq_max = 0.0\n", r"arm.toml: dh\[0\].q_min: expected q_min <= q_max"),
    ('name = "a"\n' + _ROW + "tau_max = 5.0\n" + _ROW, r"arm.toml: dh\[1\].tau_max: missing \(give tau_max for every"),
    ('name = "a"\nconvention = "craig"\n' + _ROW, "arm.toml: convention: expected one of standard, modified"),
    ('name = "a"\ngravity = [0, -9.81]\n' + _ROW, r"arm.toml: gravity: expected shape \(3,\)"),
    ('name = "a"\ntool = { xyz = [0, 0, 1], rot = [0, 0, 0] }\n' + _ROW, r"arm.toml: tool.rot: unknown key"),
    ('name = "a"\ntool = [0, 0, 1]\n' + _ROW, r"arm.toml: tool: expected a table"),
    ('name = "a"\n[friction]\nmodel = "stick"\n' + _ROW, "arm.toml: friction.model: expected one of sign, tanh, none"),
    ('name = "a"\n[friction]\nmu = 1\n' + _ROW, r"arm.toml: friction.mu: unknown key \(expected one of model, width\)"),
    ('label = "x"\n' + _ROW, r"arm.toml: name: missing"),
    ('name = "my arm"\n' + _ROW, "arm.toml: name: expected a name of ASCII letters"),
    ('name = "a"\n', r"arm.toml: dh: expected either \[\[dh\]\] rows .* got neither"),
    ('name = "a"\n' + _ROW + '[[joint]]\nname = "j"\n', "arm.toml: dh: expected either .* got both"),
    ('name = "a"\ndh = 5\n', r"arm.toml: dh: expected an array of tables"),
    ('name = "a"\n[[joint]]\ntype = "revolute"\nxyz = [0, 0]\nmass = 1.0\n', r"arm.toml: joint\[0\].xyz: expected shape"),
    ('name = "a"\n[[joint]]\naxis = [0, 0, 0]\nmass = 1.0\n', r"arm.toml: joint\[0\].axis: expected a non-zero vector"),
    ('name = "a"\n[[joint]]\nmass = 1.0\nspeed = 2\n', r"arm.toml: joint\[0\].speed: unknown key \(expected one of name"),
    ('name = "a"\nconvention = "standard"\n[[joint]]\nmass = 1.0\n', "arm.toml: convention: only for"),
    ('name = "a"\n[[dh]]\nd = 0.0\na = 1.0\nalpha = 0.0\nmass = 1.0\ncom = [-1.0, 0.0, 0.0]\n',
     r"arm.toml: chain: expected a positive definite M\(q\)"),
    # bounds: |value| <= MODEL_BOUND = 1e6 (SI units); limits need only be finite
    ('name = "a"\n' + _ROW.replace("mass = 1.0", "mass = 1e200"), r"arm.toml: dh\[0\].mass: expected \|value\| <= 1e\+06 kg"),
    ('name = "a"\n' + _ROW.replace("mass = 1.0", "mass = " + "9" * 400), r"arm.toml: dh\[0\].mass: expected finite"),
    ('name = "a"\n' + _ROW.replace("a = 0.5", "a = 2e6"), r"arm.toml: dh\[0\].a: expected \|value\| <= 1e\+06 m"),
    ('name = "a"\n' + _ROW + "inertia = [1e7, 1e7, 1e7]\n", r"arm.toml: dh\[0\].inertia: expected \|value\| <= 1e\+06"),
    ('name = "a"\n' + _ROW + "coulomb = 1e9\n", r"arm.toml: dh\[0\].coulomb: expected \|value\| <= 1e\+06 N m"),
    ('name = "a"\n' + _ROW + "viscous = 1e9\n", r"arm.toml: dh\[0\].viscous: expected \|value\| <= 1e\+06 N m s/rad"),
    ('name = "a"\ngravity = [0, 0, -1e300]\n' + _ROW, r"arm.toml: gravity: expected \|value\| <= 1e\+06 m/s\^2"),
    ('name = "a"\ntool = { xyz = [0, 0, 1e9] }\n' + _ROW, r"arm.toml: tool.xyz: expected \|value\| <= 1e\+06 m"),
    ('name = "a"\n[[joint]]\nxyz = [1e9, 0, 0]\nmass = 1.0\ncom = [1, 0, 0]\n',
     r"arm.toml: joint\[0\].xyz: expected \|value\| <= 1e\+06 m"),
    ('name = "a"\n[[joint]]\nrpy = [0, 0, 1e9]\nmass = 1.0\ncom = [1, 0, 0]\n',
     r"arm.toml: joint\[0\].rpy: expected \|value\| <= 1e\+06 rad"),
    ('name = "a"\n[[joint]]\nmass = 1e9\ncom = [1, 0, 0]\n', r"arm.toml: joint\[0\].mass: expected \|value\| <= 1e\+06 kg"),
    ('name = "a"\n[[joint]]\nmass = 1.0\ncom = [1, 0, 0]\narmature = 1e9\n',
     r"arm.toml: joint\[0\].armature: expected \|value\| <= 1e\+06 kg m\^2"),
    ('name = "a"\ngravity = ' + "[" * 5000 + "]" * 5000 + "\n" + _ROW, "arm.toml: not valid TOML for a robot file: arrays "
     "or tables nested too deeply"),
])
def test_bad_robot_files_name_the_key(tmp_path, text, match):
    p = _write(tmp_path, text)
    with pytest.raises(ModelError, match=match if match else "arm.toml: not valid TOML"):
        load_robot_file(p)


def test_unreadable_file(tmp_path):
    with pytest.raises(ModelError, match="path: could not read the robot file"):
        load_robot_file(tmp_path / "missing.toml")
    with pytest.raises(ModelError, match="path: could not read the robot file .*Is a directory"):
        load_robot_file(tmp_path)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b'name = "a"\n\xff\xfe\n')
    with pytest.raises(ModelError, match=r"bin.toml: not valid TOML: not UTF-8 text \(invalid start byte at byte 11\)"):
        load_robot_file(binary)
    with pytest.raises(ModelError, match=r"path: expected a robot file of at most 1000000 bytes, got a larger one "
                                         r"'/dev/zero'"):
        load_robot_file("/dev/zero")


def test_keys_are_documented():
    assert "dh" in TOP_KEYS and "motor_inertia" in DH_KEYS and "armature" in JOINT_KEYS


def test_chain_form_file_equals_the_dh_form(tmp_path):
    """A 2-link arm written as [[joint]] rows (explicit origins) and as a standard DH table."""
    dh = ('name = "two"\n[[dh]]\nd = 0.0\na = 0.6\nalpha = 0.0\nmass = 2.0\ncom = [-0.3, 0.0, 0.0]\n'
          'inertia = [0.001, 0.06, 0.06]\n[[dh]]\nd = 0.0\na = 0.4\nalpha = 0.0\nmass = 1.0\ncom = [-0.2, 0.0, 0.0]\n'
          'inertia = [0.001, 0.0134, 0.0134]\nmotor_inertia = 1e-4\ngear_ratio = 30.0\n')
    chain = ('name = "two_chain"\n[[joint]]\nname = "shoulder"\naxis = [0, 0, 1]\nmass = 2.0\ncom = [0.3, 0.0, 0.0]\n'
             'inertia = [0.001, 0.06, 0.06]\n[[joint]]\nname = "elbow"\nxyz = [0.6, 0.0, 0.0]\nmass = 1.0\n'
             'com = [0.2, 0.0, 0.0]\ninertia = [[0.001, 0, 0], [0, 0.0134, 0], [0, 0, 0.0134]]\narmature = 0.09\n')
    a = load_robot_file(_write(tmp_path, dh, "dh.toml"))
    b = load_robot_file(_write(tmp_path, chain, "chain.toml"))
    assert [j.name for j in b.chain.joints] == ["shoulder", "elbow"]
    q, qd = np.array([0.4, -1.1]), np.array([0.7, 0.2])
    # 1e-12: the same physics through two frame conventions (O(1) numbers)
    np.testing.assert_allclose(b.eval_M(q), a.eval_M(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.eval_C(q, qd), a.eval_C(q, qd), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.eval_G(q), a.eval_G(q), rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_ur5_file_kinematics_equal_the_ur5_urdf():
    """UR's DH table and ur_description's URDF describe one arm: the link origins agree at any q (the URDF's
    base_link is the DH base turned by pi about z), and the DH frames are fixed quarter turns of the URDF link
    frames - the rotations the ur5.toml inertias were carried through."""
    pytest.importorskip("yourdfpy", reason="the URDF parser is an optional extra: pip install fnnsmc-cg[urdf]")
    from symbolic.model.urdf import urdf_chain

    dh = load_robot_file(shipped_robots()["ur5"]).chain
    ur, _ = urdf_chain(DATA / "ur5.urdf")
    q = ca.SX.sym("q", 6)
    f = ca.Function("f", [q], [ca.horzcat(*[ca.horzcat(Rb, pb) for (_, _, Rb, pb) in chain_poses(c, q)])
                               for c in (dh, ur)])
    Rz = np.array([[-1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]])
    rng = np.random.default_rng(2)
    first = None
    for _ in range(5):
        A, B = (np.array(x) for x in f(rng.uniform(-np.pi, np.pi, 6)))
        rel, off = [], []
        for i in range(6):
            Rd, pd = Rz @ A[:, 4 * i:4 * i + 3], Rz @ A[:, 4 * i + 3]
            Ru, pu = B[:, 4 * i:4 * i + 3], B[:, 4 * i + 3]
            rel.append(Rd.T @ Ru)           # URDF link frame in the DH body frame
            off.append(Rd.T @ (pu - pd))    # URDF link origin in the DH body frame
        rel, off = np.array(rel), np.array(off)
        # quarter turns: every entry 0 or +-1 (1e-9: the URDF's pi/2 is typed as 1.57079632679)
        np.testing.assert_allclose(np.abs(rel), np.round(np.abs(rel)), atol=1e-9)
        if first is None:
            first = (rel, off)
        # the same at every q: both describe one rigid body per joint (a wrong DH row breaks this at O(0.1))
        np.testing.assert_allclose(rel, first[0], atol=1e-9)
        np.testing.assert_allclose(off, first[1], atol=1e-9)


# ---------------------------------------------------------------------------------------------
# P1-P4 and the exact P2 for every front end

def _de(n):
    t = ca.SX.sym("t")
    return ca.Function("De", [t], [0.5 * ca.sin(t) * ca.DM.ones(n, 1)])


def _expressions_model():
    arm = robot.paper_arm()
    return robot.RobotModel.from_expressions(arm.q, arm.qdot, arm.M_expr, G=arm.G_expr, name="expr")


def _front_ends():
    out = {
        "planar (paper_arm)": robot.paper_arm,
        "robot file, standard DH + prismatic + armature (scara)": lambda: load_robot_file(shipped_robots()["scara"]),
        "robot file, standard DH, 6 joints (ur5)": lambda: load_robot_file(shipped_robots()["ur5"]),
        "robot file, modified DH, 7 joints (panda)": lambda: load_robot_file(shipped_robots()["panda"]),
        "from_expressions": _expressions_model,
    }
    # The URDF front end once (its UR5 and Panda equal the robot files' to 1e-14 against Pinocchio,
    # tests/test_pinocchio.py, so their P1-P4 would repeat the two rows above at 13-16 s each); the
    # Puma 560 and the tool payload are checked in tests/test_properties.py and tests/test_pinocchio.py.
    if importlib.util.find_spec("yourdfpy") is not None:      # optional extra; importing it here costs ~3 s
        out["URDF, prismatic + fixed links"] = lambda: from_urdf(DATA / "prismatic_fixed.urdf")
    return out


TIMES = {}
#: Samples of the sampled checks here.
SAMPLES = 512


@pytest.mark.slow
@pytest.mark.parametrize("key", list(_front_ends()))
def test_properties_hold_for_every_front_end(key):
    t0 = time.perf_counter()
    model = _front_ends()[key]()
    t1 = time.perf_counter()
    # 512 samples for the sampled P1/P3 (the CLI's default is 4096): the exact P2 is what this test is for.
    # From 6 joints on, P1 and P3 (sampled, 10 s for the Panda) are left to tests/test_properties.py's
    # six-joint tests: here the exact P2 of the front end's model, and P4
    if model.n >= 6:
        results = [P.check_skew_symmetry(model), P.check_disturbance(_de(model.n), samples=SAMPLES)]
    else:
        results = P.check_model(model, SAMPLES) + [P.check_disturbance(_de(model.n), samples=SAMPLES)]
    t2 = time.perf_counter()
    TIMES[key] = (t1 - t0, t2 - t1)
    print(f"\n{key}: n = {model.n}, build {t1 - t0:.2f} s, P1-P4 {t2 - t1:.2f} s")
    by = {r.name: r for r in results}
    assert set(by) >= ({"P2_skew_symmetry", "P4_disturbance_bound"} if model.n >= 6 else
                       {"P1_inertia", "P2_skew_symmetry", "P3_bounds", "P4_disturbance_bound"})
    assert all(r.holds for r in results), [(r.name, r.detail) for r in results if not r.holds]
    p2 = by["P2_skew_symmetry"]
    assert p2.method == "exact" and p2.figures["proof"] in ("trig canonical form", "structural"), p2.detail
    assert by["P4_disturbance_bound"].figures["d_e"] == pytest.approx(0.5 * math.sqrt(model.n), rel=1e-6)
