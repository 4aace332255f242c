"""Rebuild the test URDFs of this folder: ``python tests/data/make_urdfs.py``.

The files are written out from the tables below as plain URDF text (only the paper's numbers come from
``symbolic.paper_data``; no toolkit code is used, so the files are an independent input for both
``symbolic.model.urdf.from_urdf`` and Pinocchio's own parser).

* ``paper_arm.urdf``: the two-link arm of Table I (point masses at the link ends, z joint axes,
  the paper's plane is the URDF x-y plane; gravity (0, -g, 0) is given to the loaders).
* ``ur5.urdf``: a 6-joint industrial arm in the style of ``ur_description``'s ``ur5_robot.urdf``
  (its joint origins, axes, limits and inertials), with its fixed ``world``, ``base``, ``ee_link``
  and ``tool0`` links (fixed branches beside the chain).
* ``panda.urdf``: a 7-joint arm in the style of ``franka_description`` (Franka's modified-DH
  kinematics as rpy origins) with the inertial estimates of Gaz et al. (IEEE RA-L 4(4), 2019), a
  fixed flange and hand, and two prismatic fingers (the second a mimic): choose ``tip``.
* ``prismatic_fixed.urdf``: revolute, prismatic and continuous joints with odd axes, fixed links
  between moving ones, a fixed sensor branch beside the chain, inertial origins with rpy.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from symbolic import paper_data  # noqa: E402  (the paper's numbers, Table I and Section IV.A)

HERE = Path(__file__).resolve().parent
PI2 = math.pi / 2


def inertial(mass, xyz=(0, 0, 0), rpy=(0, 0, 0), I=(0, 0, 0, 0, 0, 0)):
    ixx, ixy, ixz, iyy, iyz, izz = I
    return (f'    <inertial>\n      <origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>\n'
            f'      <mass value="{mass}"/>\n'
            f'      <inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/>\n'
            f'    </inertial>\n')


def link(name, inert=None):
    if inert is None:
        return f'  <link name="{name}"/>\n'
    return f'  <link name="{name}">\n{inert}  </link>\n'


def joint(name, type_, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None, limit=None, dynamics=None,
          mimic=None):
    s = (f'  <joint name="{name}" type="{type_}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
         f'    <origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>\n')
    if axis is not None:
        s += f'    <axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>\n'
    if limit is not None:
        lo, hi, eff, vel = limit
        s += (f'    <limit lower="{lo}" upper="{hi}" effort="{eff}" velocity="{vel}"/>\n' if lo is not None else
              f'    <limit effort="{eff}" velocity="{vel}"/>\n')
    if dynamics is not None:
        s += f'    <dynamics damping="{dynamics[0]}" friction="{dynamics[1]}"/>\n'
    if mimic is not None:
        s += f'    <mimic joint="{mimic}"/>\n'
    return s + '  </joint>\n'


def robot(name, body):
    return f'<?xml version="1.0"?>\n<!-- written by tests/data/make_urdfs.py: do not edit -->\n<robot name="{name}">\n{body}</robot>\n'


def paper_arm():
    # Table I masses and lengths, Section IV.A Coulomb friction as <dynamics friction=>
    (m1, m2), (l1, l2), (f1, f2) = paper_data.MASSES, paper_data.LENGTHS, paper_data.COULOMB
    b = link("base")
    b += joint("joint1", "continuous", "base", "link1", axis=(0, 0, 1), dynamics=(0.0, f1))
    b += link("link1", inertial(m1, (l1, 0, 0)))
    b += joint("joint2", "continuous", "link1", "link2", xyz=(l1, 0, 0), axis=(0, 0, 1), dynamics=(0.0, f2))
    b += link("link2", inertial(m2, (l2, 0, 0)))
    return robot("paper_arm", b)


def ur5():
    pi = 3.14159265359
    h = 1.57079632679
    b = link("world")
    b += joint("world_joint", "fixed", "world", "base_link")
    b += link("base_link", inertial(4.0, I=(0.00443333156, 0, 0, 0.00443333156, 0, 0.0072)))
    b += joint("base_link-base_fixed_joint", "fixed", "base_link", "base", rpy=(0, 0, -pi))
    b += link("base")
    lim1 = (-6.28318530718, 6.28318530718, 150.0, 3.15)
    lim2 = (-6.28318530718, 6.28318530718, 28.0, 3.2)
    b += joint("shoulder_pan_joint", "revolute", "base_link", "shoulder_link", xyz=(0, 0, 0.089159), axis=(0, 0, 1),
               limit=lim1)
    b += link("shoulder_link", inertial(3.7, I=(0.010267495893, 0, 0, 0.010267495893, 0, 0.00666)))
    b += joint("shoulder_lift_joint", "revolute", "shoulder_link", "upper_arm_link", xyz=(0, 0.13585, 0),
               rpy=(0, h, 0), axis=(0, 1, 0), limit=lim1)
    b += link("upper_arm_link", inertial(8.393, (0, 0, 0.28), I=(0.22689067591, 0, 0, 0.22689067591, 0, 0.0151074)))
    b += joint("elbow_joint", "revolute", "upper_arm_link", "forearm_link", xyz=(0, -0.1197, 0.425), axis=(0, 1, 0),
               limit=(-pi, pi, 150.0, 3.15))
    b += link("forearm_link", inertial(2.275, (0, 0, 0.25), I=(0.049443313556, 0, 0, 0.049443313556, 0, 0.004095)))
    b += joint("wrist_1_joint", "revolute", "forearm_link", "wrist_1_link", xyz=(0, 0, 0.39225), rpy=(0, h, 0),
               axis=(0, 1, 0), limit=lim2)
    b += link("wrist_1_link", inertial(1.219, I=(0.111172755531, 0, 0, 0.111172755531, 0, 0.21942)))
    b += joint("wrist_2_joint", "revolute", "wrist_1_link", "wrist_2_link", xyz=(0, 0.093, 0), axis=(0, 0, 1),
               limit=lim2)
    b += link("wrist_2_link", inertial(1.219, I=(0.111172755531, 0, 0, 0.111172755531, 0, 0.21942)))
    b += joint("wrist_3_joint", "revolute", "wrist_2_link", "wrist_3_link", xyz=(0, 0, 0.09465), axis=(0, 1, 0),
               limit=lim2)
    b += link("wrist_3_link", inertial(0.1879, I=(0.0171364731454, 0, 0, 0.0171364731454, 0, 0.033822)))
    b += joint("ee_fixed_joint", "fixed", "wrist_3_link", "ee_link", xyz=(0, 0.0823, 0), rpy=(0, 0, h))
    b += link("ee_link")
    b += joint("wrist_3_link-tool0_fixed_joint", "fixed", "wrist_3_link", "tool0", xyz=(0, 0.0823, 0), rpy=(-h, 0, 0))
    b += link("tool0")
    return robot("ur5", b)


# Franka: modified DH (a_{i-1}, d_i, alpha_{i-1}); Gaz et al. 2019 inertials (mass, com, Ixx Ixy Ixz Iyy Iyz Izz)
PANDA_DH = [(0.0, 0.333, 0.0), (0.0, 0.0, -PI2), (0.0, 0.316, PI2), (0.0825, 0.0, PI2), (-0.0825, 0.384, -PI2),
            (0.0, 0.0, PI2), (0.088, 0.0, PI2)]
PANDA_INERTIA = [
    (4.970684, (3.875e-03, 2.081e-03, -4.762e-02), (7.0337e-01, -1.3900e-04, 6.7720e-03, 7.0661e-01, 1.9169e-02, 9.1170e-03)),
    (0.646926, (-3.141e-03, -2.872e-02, 3.495e-03), (7.9620e-03, -3.9250e-03, 1.0254e-02, 2.8110e-02, 7.0400e-04, 2.5995e-02)),
    (3.228604, (2.7518e-02, 3.9252e-02, -6.6502e-02), (3.7242e-02, -4.7610e-03, -1.1396e-02, 3.6155e-02, -1.2805e-02, 1.0830e-02)),
    (3.587895, (-5.317e-02, 1.04419e-01, 2.7454e-02), (2.5853e-02, 7.7960e-03, -1.3320e-03, 1.9552e-02, 8.6410e-03, 2.8323e-02)),
    (1.225946, (-1.1953e-02, 4.1065e-02, -3.8437e-02), (3.5549e-02, -2.1170e-03, -4.0370e-03, 2.9474e-02, 2.2900e-04, 8.6270e-03)),
    (1.666555, (6.0149e-02, -1.4117e-02, -1.0517e-02), (1.9640e-03, 1.0900e-04, -1.1580e-03, 4.3540e-03, 3.4100e-04, 5.4330e-03)),
    (7.35522e-01, (1.0517e-02, -4.252e-03, 6.1597e-02), (1.2516e-02, -4.2800e-04, -1.1960e-03, 1.0027e-02, -7.4100e-04, 4.8150e-03)),
]
PANDA_LIMITS = [(-2.8973, 2.8973, 87, 2.1750), (-1.7628, 1.7628, 87, 2.1750), (-2.8973, 2.8973, 87, 2.1750),
                (-3.0718, -0.0698, 87, 2.1750), (-2.8973, 2.8973, 12, 2.6100), (-0.0175, 3.7525, 12, 2.6100),
                (-2.8973, 2.8973, 12, 2.6100)]


def panda():
    # link 0 never moves (fixed base): its inertial is only there to be ignored
    b = link("panda_link0", inertial(0.629769, (-0.041018, -0.00014, 0.049974),
                                     I=(0.00315, 8.2904e-07, 0.00015, 0.00388, 8.2299e-06, 0.004285)))
    for i, ((a, d, al), (m, c, I), lim) in enumerate(zip(PANDA_DH, PANDA_INERTIA, PANDA_LIMITS)):
        # Rx(alpha) Tx(a) Tz(d): origin xyz = (a, -d sin(alpha), d cos(alpha)), rpy = (alpha, 0, 0)
        xyz = (a, round(-d * math.sin(al), 15) + 0.0, round(d * math.cos(al), 15) + 0.0)
        b += joint(f"panda_joint{i + 1}", "revolute", f"panda_link{i}", f"panda_link{i + 1}", xyz=xyz, rpy=(al, 0, 0),
                   axis=(0, 0, 1), limit=lim)
        b += link(f"panda_link{i + 1}", inertial(m, c, I=I))
    b += joint("panda_joint8", "fixed", "panda_link7", "panda_link8", xyz=(0, 0, 0.107))
    b += link("panda_link8")
    b += joint("panda_hand_joint", "fixed", "panda_link8", "panda_hand", rpy=(0, 0, -math.pi / 4))
    # ASSUMPTION: the Franka Hand's datasheet mass 0.73 kg; its centre of mass and inertia are rough estimates
    b += link("panda_hand", inertial(0.73, (-0.01, 0, 0.03), I=(0.001, 0, 0, 0.0025, 0, 0.0017)))
    b += joint("panda_finger_joint1", "prismatic", "panda_hand", "panda_leftfinger", xyz=(0, 0, 0.0584),
               axis=(0, 1, 0), limit=(0.0, 0.04, 20, 0.2))
    b += link("panda_leftfinger", inertial(0.015, (0, 0.01, 0.02), I=(2.375e-06, 0, 0, 2.375e-06, 0, 7.5e-07)))
    b += joint("panda_finger_joint2", "prismatic", "panda_hand", "panda_rightfinger", xyz=(0, 0, 0.0584),
               axis=(0, -1, 0), limit=(0.0, 0.04, 20, 0.2), mimic="panda_finger_joint1")
    b += link("panda_rightfinger", inertial(0.015, (0, -0.01, 0.02), I=(2.375e-06, 0, 0, 2.375e-06, 0, 7.5e-07)))
    return robot("panda", b)


def prismatic_fixed():
    b = link("base", inertial(5.0, (0, 0, 0.05), I=(0.1, 0, 0, 0.1, 0, 0.1)))
    b += joint("mount", "fixed", "base", "column", xyz=(0.0, 0.0, 0.2), rpy=(0.0, 0.0, 0.3))
    b += link("column", inertial(2.0, (0, 0, 0.1), I=(0.02, 0, 0, 0.02, 0, 0.01)))
    b += joint("yaw", "revolute", "column", "turret", xyz=(0.0, 0.0, 0.2), axis=(0, 0, 1), limit=(-3.0, 3.0, 80, 2.0),
               dynamics=(0.2, 0.5))
    b += link("turret", inertial(3.0, (0.02, -0.01, 0.05), (0.1, -0.2, 0.3), I=(0.03, 0.001, -0.002, 0.025, 0.003, 0.02)))
    # a fixed sensor beside the chain, hanging off the turret
    b += joint("camera_mount", "fixed", "turret", "camera", xyz=(0.1, 0.05, 0.12), rpy=(0.4, -0.2, 0.1))
    b += link("camera", inertial(0.4, (0.01, 0, 0.0), (0.0, 0.5, 0.0), I=(0.0004, 0, 0, 0.0003, 0, 0.0002)))
    b += joint("lift", "prismatic", "turret", "carriage", xyz=(0.05, 0.0, 0.1), rpy=(0.0, 0.2, 0.0), axis=(0, 1, 1),
               limit=(-0.1, 0.4, 300, 0.5), dynamics=(5.0, 2.0))
    b += link("carriage", inertial(1.5, (0.0, 0.03, 0.0), (0.3, 0.0, -0.4), I=(0.004, 0.0005, 0.0, 0.005, -0.0004, 0.006)))
    # a fixed spacer between two moving joints, itself with mass, rotated
    b += joint("spacer_joint", "fixed", "carriage", "spacer", xyz=(0.1, 0.0, 0.05), rpy=(PI2, 0.0, 0.25))
    b += link("spacer", inertial(0.8, (0.05, 0.0, 0.0), I=(0.001, 0, 0, 0.002, 0, 0.002)))
    b += joint("elbow", "continuous", "spacer", "forearm", xyz=(0.2, 0.0, 0.0), rpy=(0.0, 0.0, -0.5),
               axis=(0.3, 0.4, 0.866), dynamics=(0.1, 0.3))
    b += link("forearm", inertial(1.2, (0.15, 0.0, 0.01), (0.2, 0.3, -0.1), I=(0.002, 0.0, 0.0001, 0.01, 0.0, 0.011)))
    b += joint("wrist", "revolute", "forearm", "hand", xyz=(0.3, 0.0, 0.0), rpy=(-0.3, 0.0, PI2), axis=(1, 0, 0),
               limit=(-2.5, 2.5, 10, 4.0))
    b += link("hand", inertial(0.5, (0.03, 0.01, 0.0), I=(0.0005, 0.0, 0.0, 0.0006, 0.0, 0.0007)))
    # a massive tool flange fixed beyond the last moving joint, and a massless tcp frame beyond it
    b += joint("flange_joint", "fixed", "hand", "flange", xyz=(0.06, 0.0, 0.0), rpy=(0.0, -PI2, 0.0))
    b += link("flange", inertial(0.3, (0.0, 0.0, 0.02), I=(0.0002, 0.0, 0.0, 0.0002, 0.0, 0.0001)))
    b += joint("tcp_joint", "fixed", "flange", "tcp", xyz=(0.0, 0.0, 0.1))
    b += link("tcp")
    return robot("prismatic_fixed", b)


FILES = {"paper_arm.urdf": paper_arm, "ur5.urdf": ur5, "panda.urdf": panda, "prismatic_fixed.urdf": prismatic_fixed}

if __name__ == "__main__":
    for fname, make in FILES.items():
        (HERE / fname).write_text(make())
        print("wrote", HERE / fname)
