"""Robot specs with loader options (``--root``/``--tip``), robot files on top of a URDF (issue 22, items 5-6).

* ``resolve_robot(spec, root=, tip=)`` passes the options to a loader that takes them (URDF), refuses
  them for one that does not (a robot TOML, a registered name) with one line naming the option, and
  gives back the spec a model came from (``robot_spec_of``).
* A robot TOML naming a URDF adds armature (or Jm G^2), friction and limits per joint by name: M with
  the armature equals Pinocchio's ``crba`` with ``model.armature`` set, to 1e-12.
* The new keys are fuzzed with hypothesis like the other parsers: one bad value always raises a
  ModelError naming the key, never another exception.
"""
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symbolic.errors import ModelError
from symbolic.model.toml_file import read_robot_file

from fnnsmc_cg.robot_formats import (RobotSpec, joint_labels, joints_line, register_format, resolve_robot,
                                     robot_spec_of, unregister_format)

pytest.importorskip("yourdfpy", reason="the URDF parser is an optional extra: pip install fnnsmc-cg[urdf]")

DATA = Path(__file__).resolve().parent / "data"
UR5 = DATA / "ur5.urdf"
PANDA = DATA / "panda.urdf"
UR5_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint")


def _write(tmp_path, text: str, name: str = "arm.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# -- loader options ------------------------------------------------------------------------------

def test_tip_reaches_the_loader_and_the_spec_comes_back():
    full = resolve_robot(PANDA, tip="panda_hand")
    assert full.n == 7
    spec = robot_spec_of(full)
    assert spec == RobotSpec(str(PANDA.resolve()), None, "panda_hand")
    assert resolve_robot(spec) is full                       # one model per spec and file version
    assert robot_spec_of(resolve_robot("ur5")) == "ur5"
    assert joint_labels(full)[0] == "1 (panda_joint1)" and len(joint_labels(full)) == 7
    assert joints_line(full).startswith(f"{full.name}: 7 controlled joints: 1 (panda_joint1), 2 (panda_joint2)")


def test_root_moves_the_chain():
    sub = resolve_robot(UR5, root="upper_arm_link")
    assert sub.n == 4 and [j.name for j in sub.chain.joints] == list(UR5_JOINTS[2:])


@pytest.mark.parametrize("kw, start", [
    (dict(tip="no_such_link"), "tip: expected a link of the URDF"),
    (dict(root="forearm_link", tip="base_link"), "tip: expected a link below root 'forearm_link'"),
    (dict(root="nope"), "root: expected a link of the URDF"),
    (dict(tip=""), "tip: expected a link name"),
    (dict(tip=3), "tip: expected a link name"),
])
def test_bad_links_name_the_option(kw, start):
    with pytest.raises(ModelError) as err:
        resolve_robot(UR5, **kw)
    assert str(err.value).startswith(start), str(err.value)


def test_options_refused_where_the_format_takes_none(tmp_path):
    toml = DATA.parent.parent / "symbolic" / "model" / "shipped" / "ur5.toml"
    with pytest.raises(ModelError, match=r"^tip: a robot file \(\.toml\) takes no --tip"):
        resolve_robot(toml, tip="x")
    with pytest.raises(ModelError, match=r"^root: the registered robot 'ur5' takes no --root"):
        resolve_robot("ur5", root="x")
    # a plug-in format without options: refused by name before its loader runs
    called = []
    register_format(".fake", "a fake file", lambda path: called.append(path))
    try:
        f = _write(tmp_path, "x", "a.fake")
        with pytest.raises(ModelError, match=r"^tip: a fake file \(\.fake\) takes no --tip"):
            resolve_robot(f, tip="t")
        assert called == []
    finally:
        unregister_format(".fake")


# -- a robot file on top of a URDF -----------------------------------------------------------------

ARMATURE = {"shoulder_pan_joint": 0.05, "elbow_joint": 0.02, "wrist_3_joint": 0.003}


def _overlay(tmp_path, extra: str = "") -> Path:
    rows = "\n".join(f"[joints.{k}]\narmature = {v}\n" for k, v in ARMATURE.items())
    return _write(tmp_path, f'urdf = "{UR5}"\nname = "ur5_geared"\n{extra}\n{rows}')


def test_armature_adds_to_the_diagonal(tmp_path):
    plain = resolve_robot(UR5)
    geared = resolve_robot(_overlay(tmp_path))
    assert geared.name == "ur5_geared" and geared.n == 6
    rng = np.random.default_rng(1)
    arm = np.array([ARMATURE.get(j, 0.0) for j in UR5_JOINTS])
    for _ in range(3):
        q = rng.uniform(-2, 2, 6)
        np.testing.assert_allclose(geared.eval_M(q) - plain.eval_M(q), np.diag(arm), atol=1e-13)


def test_motor_inertia_and_gear_ratio_reflect_as_jm_g2(tmp_path):
    f = _write(tmp_path, f'urdf = "{UR5}"\n[joints.elbow_joint]\nmotor_inertia = 2e-5\ngear_ratio = -50.0\n')
    m, plain = resolve_robot(f), resolve_robot(UR5)
    q = np.linspace(-1, 1, 6)
    d = m.eval_M(q) - plain.eval_M(q)
    assert d[2, 2] == pytest.approx(2e-5 * 50.0 ** 2, abs=1e-14)
    d[2, 2] = 0.0
    assert np.abs(d).max() < 1e-14


def test_armature_matches_pinocchio(tmp_path):
    pin = pytest.importorskip("pinocchio", reason="Pinocchio is the oracle: pip install pin")
    model = resolve_robot(_overlay(tmp_path))
    pm = pin.buildModelFromUrdf(str(UR5))
    pm.gravity.linear = np.array([0.0, 0.0, -9.81])
    arm = np.zeros(pm.nv)
    for name, v in ARMATURE.items():
        arm[pm.joints[pm.getJointId(name)].idx_v] = v
    pm.armature = arm
    d = pm.createData()
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(8):
        q = rng.uniform(-1.5, 1.5, 6)
        M = pin.crba(pm, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        worst = max(worst, float(np.abs(model.eval_M(q) - M).max()))
    assert worst < 1e-12
    # and without the armature set on Pinocchio's model the difference is the armature itself
    pm.armature = np.zeros(pm.nv)
    M0 = pin.crba(pm, pm.createData(), q)
    assert np.abs(np.triu(M0) + np.triu(M0, 1).T - model.eval_M(q)).max() == pytest.approx(0.05, abs=1e-9)


@pytest.mark.slow
def test_friction_limits_and_tip_from_the_file(tmp_path):
    (tmp_path / "urdf").mkdir()
    (tmp_path / "urdf" / PANDA.name).write_text(PANDA.read_text())
    f = _write(tmp_path, f'''urdf = "urdf/{PANDA.name}"
tip = "panda_hand"
[friction]
model = "tanh"
width = 0.02
[joints.panda_joint2]
coulomb = 0.7
viscous = 0.3
q_min = -1.0
q_max = 1.5
qdot_max = 2.0
tau_max = 40.0
''')
    m = resolve_robot(f)                         # the URDF is found relative to the TOML
    assert m.n == 7
    assert m.friction.coulomb[1] == 0.7 and m.friction.viscous[1] == 0.3 and m.friction.model == "tanh"
    assert m.q_min[1] == -1.0 and m.q_max[1] == 1.5 and m.qdot_max[1] == 2.0 and m.tau_max[1] == 40.0
    base = resolve_robot(tmp_path / "urdf" / PANDA.name, tip="panda_hand")
    assert m.q_min[0] == base.q_min[0] and m.tau_max[3] == base.tau_max[3]


@pytest.mark.parametrize("text, start", [
    ('urdf = "U"\n[joints.nope]\narmature = 0.1\n', "arm.toml: joints.nope: not a controlled joint"),
    ('urdf = "U"\n[joints.elbow_joint]\nmass = 1.0\n', "arm.toml: joints.elbow_joint.mass: unknown key"),
    ('urdf = "U"\n[joints.elbow_joint]\narmature = -0.1\n', "arm.toml: joints.elbow_joint.armature: expected"),
    ('urdf = "U"\n[joints.elbow_joint]\narmature = 0.1\nmotor_inertia = 1e-4\n',
     "arm.toml: joints.elbow_joint.armature: give either"),
    ('urdf = "U"\n[joints.elbow_joint]\ngear_ratio = 10.0\n', "arm.toml: joints.elbow_joint.gear_ratio: goes with"),
    ('urdf = "U"\n[joints.elbow_joint]\nq_min = 2.0\nq_max = 1.0\n', "arm.toml: joints.elbow_joint.q_min: expected q_min"),
    ('urdf = "U"\ntip = "nowhere"\n', "arm.toml: tip: expected a link of the URDF"),
    ('urdf = "U"\n[[dh]]\nd = 0.1\n', "arm.toml: dh: unknown key"),
    ('urdf = "missing.urdf"\n', "arm.toml: urdf: the file"),
    ('urdf = 3\n', "arm.toml: urdf: expected the path of a .urdf file"),
    ('name = "x"\ntip = "a"\n[[joint]]\nmass = 1.0\n', "arm.toml: tip: only with urdf"),
])
def test_bad_overlay_keys_are_named(tmp_path, text, start):
    f = _write(tmp_path, text.replace('"U"', f'"{UR5}"'))
    with pytest.raises(ModelError) as err:
        read_robot_file(f)
    assert str(err.value).startswith(start), str(err.value)


# -- fuzz: one bad value of a new key always names that key ------------------------------------------

FUZZ = settings(derandomize=True, database=None, deadline=None, max_examples=30,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

BAD_NUMBERS = st.one_of(st.just(math.nan), st.just(math.inf), st.just(-math.inf), st.just(-1.0), st.just(2e7),
                        st.text(max_size=3), st.booleans().map(lambda b: [b]), st.just({"a": 1}))
KEYS = ("armature", "motor_inertia", "coulomb", "viscous", "qdot_max", "tau_max", "q_min", "gear_ratio")


def _toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return {math.inf: "inf", -math.inf: "-inf"}.get(v, "nan" if math.isnan(v) else repr(v))
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    return repr(v)


def _valid_for(key: str, value, joint: str) -> bool:
    """Whether ``value`` is a valid value of ``key`` (then the file must load)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return False
    if key == "q_min":      # any finite number up to the URDF's upper limit
        return value <= resolve_robot(UR5).q_max[UR5_JOINTS.index(joint)]
    if key == "gear_ratio":
        return abs(value) <= 1e6
    if key in ("qdot_max", "tau_max"):
        return value > 0
    return 0 <= value <= 1e6


@pytest.mark.slow
@FUZZ
@given(key=st.sampled_from(KEYS), value=BAD_NUMBERS, joint=st.sampled_from(UR5_JOINTS))
def test_fuzzed_overlay_values_name_the_key(tmp_path, key, value, joint):
    extra = "motor_inertia = 1e-5\n" if key == "gear_ratio" else ""
    f = _write(tmp_path, f'urdf = "{UR5}"\n[joints.{joint}]\n{extra}{key} = {_toml_value(value)}\n')
    if _valid_for(key, value, joint):
        read_robot_file(f)
        return
    with pytest.raises(ModelError) as err:
        read_robot_file(f)
    assert str(err.value).startswith(f"arm.toml: joints.{joint}.{key}"), str(err.value)
