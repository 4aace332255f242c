"""Every front end against independent libraries: Pinocchio (the test extra) and Robotics Toolbox.

* URDF front end: the URDFs of tests/data parsed by ``symbolic.model.robot.from_urdf`` vs. the same files
  parsed by Pinocchio's own URDF parser (CRBA for M, RNEA for C qdot, G and the inverse dynamics).
* DH, robot-file and planar front ends: their chain written as URDF (``chain_to_urdf``) and handed
  to Pinocchio, armature set on Pinocchio's model (URDF has none).
* Robotics Toolbox's own DH models (Puma 560 with motor inertia, Stanford with a prismatic joint,
  Panda in modified DH): our ``dh_arm`` built from the toolbox's link parameters vs. its own
  ``inertia``, ``coriolis``, ``gravload`` and ``rne`` (skipped when ``roboticstoolbox`` is missing).
* example-robot-data's UR5 and Panda when that package is installed (skipped otherwise).

Tolerance: 1e-12 absolute on every quantity and 1e-12 relative; the measured worst case is ~2e-14 (N m
or kg m^2) on O(1..100) values, a wrong frame, sign or factor moves them at O(1e-3) or more.
All tests are slow: the Pinocchio import and the 6/7-joint symbolic builds take seconds.
"""
from pathlib import Path

import numpy as np
import pytest

from symbolic import paper_data
from symbolic.model import robot
from symbolic.model.toml_file import shipped_robots
from symbolic.model.urdf import chain_to_urdf
from symbolic.model.urdf import from_urdf
from symbolic.model.toml_file import load_robot_file

pin = pytest.importorskip("pinocchio", reason="Pinocchio is the oracle of these tests: pip install pin")

pytestmark = pytest.mark.slow

DATA = Path(__file__).resolve().parent / "data"
RTOL, ATOL = 1e-12, 1e-12
POINTS = 12


def _pin_q(pm, q):
    """Pinocchio's configuration: continuous joints are (cos q, sin q)."""
    out = []
    for j in pm.joints[1:]:
        out += [np.cos(q[j.idx_v]), np.sin(q[j.idx_v])] if j.nq == 2 else [q[j.idx_v]]
    return np.array(out)


def max_errors(model, pm, points=POINTS, seed=0) -> dict:
    """Largest |ours - Pinocchio| of M, C qdot, G and tau = ID(q, qdot, qddot) at random points."""
    d = pm.createData()
    rng = np.random.default_rng(seed)
    err = dict(M=0.0, Cqdot=0.0, G=0.0, inverse=0.0)
    n = model.n
    for _ in range(points):
        q, v, a = rng.uniform(-1.5, 1.5, n), rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        qp = _pin_q(pm, q)
        M = pin.crba(pm, d, qp)
        M = np.triu(M) + np.triu(M, 1).T
        G = pin.computeGeneralizedGravity(pm, d, qp).copy()
        Cv = pin.rnea(pm, d, qp, v, np.zeros(n)) - G
        tau = pin.rnea(pm, d, qp, v, a).copy()
        ours = dict(M=model.eval_M(q), Cqdot=model.eval_C(q, v) @ v, G=model.eval_G(q), inverse=model.eval_inverse(q, v, a))
        ref = dict(M=M, Cqdot=Cv, G=G, inverse=tau)
        for k in err:
            np.testing.assert_allclose(ours[k], ref[k], rtol=RTOL, atol=ATOL, err_msg=f"{model.name}: {k}")
            err[k] = max(err[k], float(np.abs(ours[k] - ref[k]).max()))
    return err


def _pin_from_file(path, gravity, lock=()):
    pm = pin.buildModelFromUrdf(str(path))
    if lock:
        pm = pin.buildReducedModel(pm, [pm.getJointId(name) for name in lock], pin.neutral(pm))
    pm.gravity.linear = np.asarray(gravity, float)
    return pm


def _pin_from_chain(model):
    pm = pin.buildModelFromXML(chain_to_urdf(model.chain))
    pm.gravity.linear = np.asarray(model.chain.gravity, float)
    pm.armature = np.array([j.armature for j in model.chain.joints])
    return pm


# ---------------------------------------------------------------------------------------------
# URDF front end on the shipped test URDFs

URDFS = {
    "paper_arm": dict(file="paper_arm.urdf", gravity=(0.0, -paper_data.GRAVITY, 0.0)),
    "ur5": dict(file="ur5.urdf", gravity=(0.0, 0.0, -9.81)),
    "panda": dict(file="panda.urdf", gravity=(0.0, 0.0, -9.81), tip="panda_hand",
                  lock=("panda_finger_joint1", "panda_finger_joint2")),
    "prismatic_fixed": dict(file="prismatic_fixed.urdf", gravity=(0.0, 0.0, -9.81)),
}


@pytest.mark.parametrize("key", list(URDFS))
def test_urdf_front_end_matches_pinocchio(key):
    pytest.importorskip("yourdfpy", reason="the URDF parser is an optional extra: pip install fnnsmc-cg[urdf]")
    spec = URDFS[key]
    model = from_urdf(DATA / spec["file"], gravity=spec["gravity"], tip=spec.get("tip"), friction=None)
    pm = _pin_from_file(DATA / spec["file"], spec["gravity"], spec.get("lock", ()))
    assert pm.nv == model.n
    err = max_errors(model, pm)
    assert max(err.values()) < ATOL


# ---------------------------------------------------------------------------------------------
# DH / robot-file / planar front ends through a URDF written from their chain

FRONT_ENDS = {
    "paper_arm (planar)": lambda: robot.paper_arm(friction="none"),
    "planar3_rod": lambda: robot.planar_arm([1.5, 1.0, 0.5], [0.6, 0.5, 0.3], link="rod"),
    "puma560 (standard DH)": robot.puma560,
    "ur5.toml (standard DH)": lambda: load_robot_file(shipped_robots()["ur5"]).with_friction("none"),
    "panda.toml (modified DH)": lambda: load_robot_file(shipped_robots()["panda"]).with_friction("none"),
    "scara.toml (prismatic, armature)": lambda: load_robot_file(shipped_robots()["scara"]).with_friction("none"),
    "ur5.toml + tool payload": lambda: load_robot_file(shipped_robots()["ur5"]).with_friction("none")
    .with_tool_payload(2.0, (0.01, -0.02, 0.05)),
}


@pytest.mark.parametrize("key", list(FRONT_ENDS))
def test_dh_and_file_front_ends_match_pinocchio(key):
    model = FRONT_ENDS[key]()
    err = max_errors(model, _pin_from_chain(model))
    assert max(err.values()) < ATOL


def test_the_planar_paper_arm_expressions_match_pinocchio():
    """The paper arm keeps its own planar derivation (byte-identical C): check *its* expressions too."""
    model = robot.paper_arm(payload=paper_data.PAYLOAD, friction="none")
    assert max(max_errors(model, _pin_from_chain(model)).values()) < ATOL


# ---------------------------------------------------------------------------------------------
# Robotics Toolbox's own DH models

def _from_rtb(r, name):
    links = []
    for lk in r.links:
        common = dict(mass=float(lk.m), com=tuple(np.ravel(lk.r)), inertia=np.asarray(lk.I), offset=float(lk.offset),
                      motor_inertia=float(lk.Jm), gear_ratio=float(lk.G), a=float(lk.a), alpha=float(lk.alpha))
        if lk.isprismatic:
            links.append(robot.DHLink(d=0.0, joint="prismatic", theta=float(lk.theta), **common))
        else:
            links.append(robot.DHLink(d=float(lk.d), **common))
    assert np.allclose(r.base.A, np.eye(4)), "the comparison assumes an identity base"
    return robot.dh_arm(links, gravity=tuple(r.gravity), convention="modified" if r.mdh else "standard", name=name)


# Corke's Puma 560 and Stanford inertias break the triangle inequality (lumped rotor terms): the
# warning is right and beside the point here
@pytest.mark.filterwarnings("ignore::symbolic.model.chain.RobotModelWarning")
@pytest.mark.parametrize("model_name", ["Puma560", "Stanford", "Panda"])
def test_dh_front_end_matches_robotics_toolbox(model_name):
    rtb = pytest.importorskip("roboticstoolbox", reason="Robotics Toolbox is optional: pip install roboticstoolbox-python")
    r = getattr(rtb.models.DH, model_name)().nofriction(coulomb=True, viscous=True)
    model = _from_rtb(r, model_name.lower())
    assert model.joint_types == "".join("P" if lk.isprismatic else "R" for lk in r.links)
    rng = np.random.default_rng(1)
    for _ in range(POINTS):
        q, v, a = rng.uniform(-1.5, 1.5, r.n), rng.uniform(-2, 2, r.n), rng.uniform(-2, 2, r.n)
        if model_name == "Stanford":
            q[2] = rng.uniform(0.1, 0.5)
        np.testing.assert_allclose(model.eval_M(q), r.inertia(q), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(model.eval_C(q, v) @ v, r.coriolis(q, v) @ v, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(model.eval_G(q), r.gravload(q), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(model.eval_inverse(q, v, a), r.rne(q, v, a), rtol=RTOL, atol=ATOL)


# ---------------------------------------------------------------------------------------------
# example-robot-data (too large for CI: not in any extra)

@pytest.mark.parametrize("name, tip", [("ur5", None), ("panda", "panda_hand")])
def test_example_robot_data(name, tip):
    erd = pytest.importorskip("example_robot_data",
                              reason="example-robot-data is not installed (too large for CI; pip install "
                                     "example-robot-data to run this comparison)")
    pytest.importorskip("yourdfpy", reason="the URDF parser is an optional extra: pip install fnnsmc-cg[urdf]")
    w = erd.load(name)
    path = w.urdf if isinstance(w.urdf, str) else getattr(w, "urdf_path", None)
    if not path or not Path(path).is_file():
        pytest.skip(f"example-robot-data's {name} robot wrapper does not expose its URDF path")
    model = from_urdf(path, tip=tip, friction=None, name=f"erd_{name}")
    pm = w.model
    if pm.nv != model.n:
        extra = [pm.names[j] for j in range(1, pm.njoints) if pm.names[j] not in model.parameters["joint_names"]]
        pm = pin.buildReducedModel(pm, [pm.getJointId(j) for j in extra], pin.neutral(pm))
    pm.gravity.linear = np.array([0.0, 0.0, -9.81])
    assert max(max_errors(model, pm).values()) < ATOL
