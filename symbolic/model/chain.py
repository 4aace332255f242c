"""The one internal form every robot front end compiles to: a serial kinematic chain.

A :class:`SerialChain` is a fixed ``base`` transform, then for each joint ``i``

    T_i = T_{i-1} @ origin_i @ motion_i(q_i),      motion = Rot(axis_i, q_i) | Trans(axis_i q_i),

(the URDF convention: ``origin`` is the fixed transform from the parent body's frame to the joint
frame, the motion acts about/along the unit ``axis`` given in the joint frame), with one rigid
:class:`Body` attached to the frame ``T_i`` (mass, centre of mass and inertia tensor about the centre
of mass, both in that frame), an optional armature (reflected rotor inertia ``J_m G^2``) per joint and
a fixed ``tool`` transform from the last body's frame to the flange.

:func:`chain_energies` derives the inertia matrix (the Hessian of the kinetic energy, eq. 1) and
the potential energy over a chain; :func:`symbolic.model.robot.from_chain` turns them into a
:class:`~symbolic.model.robot.RobotModel` (C from the Christoffel symbols, so Property 2, eq. 3, holds).
The standard and modified Denavit-Hartenberg tables (:func:`symbolic.model.robot.dh_arm`), URDF
(:func:`symbolic.model.urdf.from_urdf`) and robot files (:mod:`symbolic.model.toml_file`) all build one.

This module imports no other front end and no RobotModel: it is the bottom of the robot layer.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from typing import Sequence

import casadi as ca
import numpy as np

from symbolic.bounds import MAX_JOINTS, check_name_length
from symbolic.errors import (ModelError, check_bounded, check_c_name, check_choice, check_finite, check_matrix,
                             check_scalar, check_vector)

__all__ = [
    "JOINT_TYPES",
    "MODEL_BOUND",
    "check_model_value",
    "RobotModelWarning",
    "Joint",
    "Body",
    "SerialChain",
    "transform",
    "rpy_matrix",
    "check_inertia_tensor",
    "warn_degrees",
    "chain_energies",
    "chain_poses",
]

#: The joint types of a chain.
JOINT_TYPES = ("revolute", "prismatic")

#: Largest magnitude of any number that describes a robot, in SI units: masses [kg], lengths,
#: positions and translations [m], angles [rad], inertias and armatures [kg m^2], friction
#: [N m, N m s/rad], gravity [m/s^2], DH gear ratios.  1e6 is far beyond any manipulator and keeps
#: M, C and G finite in double precision (a 1e6 kg mass at 1e6 m gives 1e18 kg m^2); a value beyond
#: it (``planar_arm(lengths=[1e200, 1e200])`` would give an infinite M) is a ModelError naming the
#: argument.  Joint limits (position, velocity, effort) only need to be finite.
MODEL_BOUND = 1e6

_ZERO = 1e-15          # |entry| below this in a fixed transform is an exact zero (keeps expressions small)


class RobotModelWarning(UserWarning):
    """Robot data that is legal but suspicious (an inertia violating the triangle inequality, a
    twist that looks like degrees)."""


# ---------------------------------------------------------------------------------------------
# small numeric helpers

def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Rotation of URDF roll-pitch-yaw angles: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

    Parameters
    ----------
    rpy : sequence of 3 float
        Roll, pitch, yaw [rad] (fixed-axis x, y, z rotations, applied in that order).

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        The rotation matrix.
    """
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def transform(xyz: Sequence[float] = (0.0, 0.0, 0.0), rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Homogeneous transform of a translation ``xyz`` [m] and URDF ``rpy`` angles [rad].

    Parameters
    ----------
    xyz : sequence of 3 float
        Translation [m].
    rpy : sequence of 3 float
        Roll, pitch, yaw [rad] (:func:`rpy_matrix`).

    Returns
    -------
    numpy.ndarray, shape (4, 4)
        The 4x4 homogeneous transform ``[R p; 0 1]``.
    """
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy)
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


def check_model_value(name: str, value, unit: str) -> np.ndarray:
    """A finite robot number (or array) with ``|value| <= MODEL_BOUND`` (:data:`MODEL_BOUND`).

    Parameters
    ----------
    name : str
        Argument name for the message.
    value : real number or array_like
        As :func:`symbolic.errors.check_finite`.
    unit : str
        SI unit for the message (``"kg"``, ``"m"``, ``"kg m^2"``).

    Returns
    -------
    numpy.ndarray
        ``value`` as a float array, checked.

    Raises
    ------
    ModelError
        Not finite numbers, or a magnitude above :data:`MODEL_BOUND`.
    """
    return check_bounded(name, value, MODEL_BOUND, ModelError, unit)


def _snap(T: np.ndarray) -> np.ndarray:
    T = np.array(T, dtype=float)
    T[np.abs(T) < _ZERO] = 0.0
    return T


def _check_transform(name: str, value) -> np.ndarray:
    T = check_finite(name, value)
    if T.shape == (3, 4):
        T = np.vstack([T, [0.0, 0.0, 0.0, 1.0]])
    T = check_matrix(name, T, (4, 4))
    if not np.array_equal(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise ModelError(f"{name}: expected a homogeneous transform with last row [0, 0, 0, 1], got {T[3].tolist()}")
    check_model_value(f"{name} translation", T[:3, 3], "m")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), rtol=0, atol=1e-9) or not np.linalg.det(R) > 0:
        raise ModelError(f"{name}: expected a rotation (orthonormal, det +1) in the upper-left 3x3 block, "
                         f"got {R.tolist()}")
    return _snap(T)


def check_inertia_tensor(name: str, value, *, warn: bool = True) -> np.ndarray:
    """A symmetric positive semidefinite 3x3 inertia tensor (a 3-vector is its diagonal).

    Parameters
    ----------
    name : str
        Argument name for messages.
    value : array_like, shape (3, 3) or (3,)
        Inertia tensor about the centre of mass [kg m^2].
    warn : bool
        Warn (:class:`RobotModelWarning`) when the principal moments violate the triangle
        inequality ``I_a + I_b >= I_c``, which every rigid body satisfies.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        The inertia tensor [kg m^2] (a diagonal matrix for a 3-vector).

    Raises
    ------
    ModelError
        Not finite, not 3x3 (or 3), an entry above :data:`MODEL_BOUND` in magnitude, not symmetric,
        or not positive semidefinite.
    """
    inertia = check_finite(name, value)
    if inertia.shape == (3,):
        inertia = np.diag(inertia)
    inertia = check_matrix(name, inertia, (3, 3))
    check_model_value(name, inertia, "kg m^2")
    scale = max(1.0, float(np.abs(inertia).max()))
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * scale):
        raise ModelError(f"{name}: expected a symmetric 3x3 tensor, got {inertia.tolist()}")
    eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if eig.min() < -1e-12 * scale:
        raise ModelError(f"{name}: expected a positive semidefinite tensor, got {inertia.tolist()}")
    if warn and eig.max() > 0:
        a, b, c = np.sort(eig)
        if a + b < c * (1 - 1e-9) - 1e-15:
            warnings.warn(f"{name}: the principal moments {[float(a), float(b), float(c)]} violate the triangle "
                          f"inequality I1 + I2 >= I3 that every rigid body satisfies (a unit or frame mistake?)",
                          RobotModelWarning, stacklevel=4)
    return inertia


def warn_degrees(name: str, value: float) -> None:
    """Warn (:class:`RobotModelWarning`) when an angle exceeds 2 pi in magnitude: likely degrees.

    Parameters
    ----------
    name : str
        The angle's name for the warning.
    value : float
        The angle [rad].
    """
    if abs(value) > 2 * math.pi + 1e-9:
        warnings.warn(f"{name}: {value} rad is more than 2 pi in magnitude; angles are in radians "
                      f"(did you give degrees? {value} deg = {math.radians(value):.6g} rad)",
                      RobotModelWarning, stacklevel=4)


# ---------------------------------------------------------------------------------------------
# the chain

def _limit(name: str, value):
    if value is None:
        return None
    v = check_scalar(name, value, ModelError)
    return float(v)


@dataclass(frozen=True)
class Joint:
    """One joint of a :class:`SerialChain`.

    Attributes
    ----------
    name : str
        Joint name (from the URDF or ``joint<i>``), for messages and reports.
    type : {"revolute", "prismatic"}
        Rotation about ``axis`` [rad] or translation along it [m].
    origin : numpy.ndarray, shape (4, 4)
        Fixed transform from the parent body's frame to the joint frame (applied before the motion).
    axis : tuple of 3 float
        Unit axis in the joint frame (normalised on construction; a zero axis is an error).
    armature : float
        Reflected rotor inertia ``J_m G^2`` added to ``M[i, i]`` [kg m^2 or kg], >= 0.
    lower, upper : float or None
        Position limits [rad or m] (None: unknown).
    velocity : float or None
        Speed limit [rad/s or m/s], > 0 (None: unknown).
    effort : float or None
        Torque/force limit [N m or N], > 0 (None: unknown).
    """

    name: str
    type: str = "revolute"
    origin: np.ndarray = field(default_factory=lambda: np.eye(4))
    axis: tuple = (0.0, 0.0, 1.0)
    armature: float = 0.0
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"Joint.name: expected a non-empty string, got {self.name!r}")
        check_choice(f"joint {self.name}: type", self.type, JOINT_TYPES, ModelError)
        object.__setattr__(self, "origin", _check_transform(f"joint {self.name}: origin", self.origin))
        ax = check_model_value(f"joint {self.name}: axis", check_vector(f"joint {self.name}: axis", self.axis, 3), "")
        nrm = float(np.linalg.norm(ax))
        if not nrm > 1e-9:
            raise ModelError(f"joint {self.name}: axis: expected a non-zero vector, got {ax.tolist()}")
        ax = ax / nrm
        ax[np.abs(ax) < _ZERO] = 0.0
        ax[np.abs(np.abs(ax) - 1.0) < _ZERO] = np.sign(ax[np.abs(np.abs(ax) - 1.0) < _ZERO])
        object.__setattr__(self, "axis", tuple(float(v) for v in ax))
        armature = check_scalar(f"joint {self.name}: armature", self.armature, ModelError, "nonnegative")
        check_model_value(f"joint {self.name}: armature", armature, "kg m^2")
        object.__setattr__(self, "armature", armature)
        for key in ("lower", "upper"):
            object.__setattr__(self, key, _limit(f"joint {self.name}: {key}", getattr(self, key)))
        for key in ("velocity", "effort"):
            v = getattr(self, key)
            object.__setattr__(self, key, None if v is None else
                               check_scalar(f"joint {self.name}: {key}", v, ModelError, "positive"))
        if self.lower is not None and self.upper is not None and not self.lower <= self.upper:
            raise ModelError(f"joint {self.name}: lower: expected lower <= upper, got {self.lower} > {self.upper}")


@dataclass(frozen=True)
class Body:
    """The rigid body carried by one joint, in the joint's moving frame.

    Attributes
    ----------
    name : str
        Body (link) name.
    mass : float
        Mass [kg], >= 0.
    com : tuple of 3 float
        Centre of mass [m].
    inertia : numpy.ndarray, shape (3, 3)
        Inertia tensor about the centre of mass [kg m^2], symmetric positive semidefinite.
    """

    name: str
    mass: float = 0.0
    com: tuple = (0.0, 0.0, 0.0)
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self):
        mass = check_scalar(f"body {self.name}: mass", self.mass, ModelError, "nonnegative")
        check_model_value(f"body {self.name}: mass", mass, "kg")
        object.__setattr__(self, "mass", mass)
        com = check_vector(f"body {self.name}: com", self.com, 3)
        check_model_value(f"body {self.name}: com", com, "m")
        object.__setattr__(self, "com", tuple(float(v) for v in com))
        object.__setattr__(self, "inertia", check_inertia_tensor(f"body {self.name}: inertia", self.inertia))

    @property
    def moves_something(self) -> bool:
        """True when the body has mass or a non-zero inertia tensor."""
        return self.mass > 0 or bool(np.any(self.inertia != 0))

    def merged(self, other: "Body", T: np.ndarray, name: str | None = None) -> "Body":
        """This body rigidly joined with ``other``, whose frame is ``T`` (4x4) in this body's frame.

        The combined centre of mass is the mass-weighted mean, the inertia about it follows from the
        parallel-axis theorem ``I = sum_k R_k I_k R_k^T + m_k (|d_k|^2 E - d_k d_k^T)``.

        Parameters
        ----------
        other : Body
            The body to add.
        T : numpy.ndarray, shape (4, 4)
            Pose of ``other``'s frame in this body's frame.
        name : str, optional
            Name of the result (default: this body's).

        Returns
        -------
        Body
            One body of the summed mass, the combined centre of mass and inertia.
        """
        R, p = T[:3, :3], T[:3, 3]
        c1 = np.asarray(self.com)
        c2 = R @ np.asarray(other.com) + p
        m = self.mass + other.mass
        c = (self.mass * c1 + other.mass * c2) / m if m > 0 else c1
        I = np.zeros((3, 3))
        for mk, ck, Ik in ((self.mass, c1, self.inertia), (other.mass, c2, R @ other.inertia @ R.T)):
            d = ck - c
            I = I + Ik + mk * (float(d @ d) * np.eye(3) - np.outer(d, d))
        return Body(name or self.name, m, tuple(c), 0.5 * (I + I.T))


@dataclass(frozen=True, eq=False)
class SerialChain:
    """A serial chain of joints and bodies (see the module docstring for the kinematics).

    Attributes
    ----------
    joints : tuple of Joint
        Base to tip, at least one.
    bodies : tuple of Body
        ``bodies[i]`` rides on ``joints[i]``.
    gravity : tuple of 3 float
        Gravity in the base frame [m/s^2].
    base : numpy.ndarray, shape (4, 4)
        Fixed transform from the world (gravity) frame to the first joint's parent frame.
    tool : numpy.ndarray, shape (4, 4)
        Flange pose in the last body's frame (where :func:`symbolic.model.robot.with_tool_payload` puts
        a payload).
    name : str
        A C name for the model built from it.
    """

    joints: tuple
    bodies: tuple
    gravity: tuple = (0.0, 0.0, -9.81)
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = "chain"

    def __post_init__(self):
        joints, bodies = tuple(self.joints), tuple(self.bodies)
        if not joints:
            raise ModelError("joints: expected at least one joint, got none")
        if len(joints) > MAX_JOINTS:
            raise ModelError(f"joints: expected at most {MAX_JOINTS} joints (MAX_JOINTS), got {len(joints)}")
        for i, j in enumerate(joints):
            if not isinstance(j, Joint):
                raise ModelError(f"joints[{i}]: expected a Joint, got {type(j).__name__}")
        if len(bodies) != len(joints):
            raise ModelError(f"bodies: expected {len(joints)} bodies (one per joint), got {len(bodies)}")
        for i, b in enumerate(bodies):
            if not isinstance(b, Body):
                raise ModelError(f"bodies[{i}]: expected a Body, got {type(b).__name__}")
        names = [j.name for j in joints]
        dup = sorted({x for x in names if names.count(x) > 1})
        if dup:
            raise ModelError(f"joints: expected unique joint names, got {', '.join(dup)} more than once")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "bodies", bodies)
        g = check_model_value("gravity", check_vector("gravity", self.gravity, 3), "m/s^2")
        object.__setattr__(self, "gravity", tuple(float(v) for v in g))
        object.__setattr__(self, "base", _check_transform("base", self.base))
        object.__setattr__(self, "tool", _check_transform("tool", self.tool))
        check_c_name("name", self.name, ModelError)
        check_name_length("name", self.name, ModelError)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def joint_types(self) -> str:
        """One letter per joint, ``R`` revolute or ``P`` prismatic (``"RRPR"``)."""
        return "".join("R" if j.type == "revolute" else "P" for j in self.joints)

    def limits(self) -> dict:
        """Per-joint limits as tuples, None where any joint's limit is unknown.

        Returns
        -------
        dict
            Keys ``q_min``, ``q_max``, ``qdot_max``, ``tau_max``.
        """
        def col(key):
            vals = [getattr(j, key) for j in self.joints]
            return None if any(v is None for v in vals) else tuple(vals)
        return {"q_min": col("lower"), "q_max": col("upper"), "qdot_max": col("velocity"), "tau_max": col("effort")}

    def with_tool_payload(self, mass: float, com: Sequence[float] = (0.0, 0.0, 0.0)) -> "SerialChain":
        """This chain with a point mass ``mass`` [kg] at ``com`` [m] in the flange frame.

        Parameters
        ----------
        mass : float
            Payload mass [kg], >= 0.
        com : sequence of 3 float
            Its position in the flange (tool) frame [m].

        Returns
        -------
        SerialChain
            A new chain whose last body carries the payload.

        Raises
        ------
        ModelError
            Negative or non-finite mass, com not 3 finite numbers.
        """
        m = check_scalar("mass", mass, ModelError, "nonnegative")
        check_model_value("mass", m, "kg")
        c = check_model_value("com", check_vector("com", com, 3), "m")
        payload = Body("tool_payload", m, tuple(c), np.zeros((3, 3)))
        last = self.bodies[-1].merged(payload, self.tool)
        return replace(self, bodies=self.bodies[:-1] + (last,))

    def __repr__(self) -> str:
        return (f"SerialChain(name={self.name!r}, n={self.n}, joints={self.joint_types!r}, "
                f"mass={sum(b.mass for b in self.bodies):.6g} kg, gravity={self.gravity})")


# ---------------------------------------------------------------------------------------------
# kinematics and energies

def _mul_num_sym(A: np.ndarray, B):
    """A (numeric) @ B (SX) skipping zero coefficients and unit factors (small expression graphs)."""
    rows, inner = A.shape
    cols = B.shape[1]
    out = ca.SX.zeros(rows, cols)
    for i in range(rows):
        for j in range(cols):
            acc = None
            for k in range(inner):
                a = float(A[i, k])
                if a == 0.0:
                    continue
                term = B[k, j] if a == 1.0 else (-B[k, j] if a == -1.0 else a * B[k, j])
                acc = term if acc is None else acc + term
            if acc is not None:
                out[i, j] = acc
    return out


def _motion(joint: Joint, qi) -> tuple:
    """(R, p) of the joint's motion: Rodrigues' rotation about the unit axis, or a translation."""
    k = np.asarray(joint.axis)
    if joint.type == "prismatic":
        p = ca.SX.zeros(3, 1)
        for r in range(3):
            if k[r] != 0.0:
                p[r] = qi if k[r] == 1.0 else k[r] * qi
        return None, p
    c, s = ca.cos(qi), ca.sin(qi)
    # R = c E + s [k]x + (1 - c) k k^T, entry by entry: (E - k k^T)_rs c + [k]x_rs s + (k k^T)_rs
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    kk = np.outer(k, k)
    R = ca.SX.zeros(3, 3)
    for r in range(3):
        for col in range(3):
            terms = []
            a = (1.0 if r == col else 0.0) - kk[r, col]
            if abs(a) > _ZERO:
                terms.append(c if a == 1.0 else a * c)
            b = K[r, col]
            if abs(b) > _ZERO:
                terms.append(s if b == 1.0 else (-s if b == -1.0 else b * s))
            d = kk[r, col]
            if abs(d) > _ZERO:
                terms.append(ca.SX(d))
            if terms:
                e = terms[0]
                for t in terms[1:]:
                    e = e + t
                R[r, col] = e
    return R, ca.SX.zeros(3, 1)


def chain_poses(chain: SerialChain, q) -> list:
    """Poses of the joint frames and body frames as SX, in the world frame.

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, base and tool transforms, gravity).
    q : casadi.SX, shape (n, 1)
        Joint variables [rad or m].

    Returns
    -------
    list of tuple
        Per joint ``(R_joint, p_joint, R_body, p_body)``: the joint frame before the motion (where
        the axis lives) and the body frame after it, each a (3, 3) rotation and (3, 1) position.
    """
    R = ca.SX(ca.DM(chain.base[:3, :3]))
    p = ca.SX(ca.DM(chain.base[:3, 3]))
    out = []
    first = True
    for i, joint in enumerate(chain.joints):
        O = joint.origin
        if first and np.array_equal(chain.base, np.eye(4)):
            Rj = ca.SX(ca.DM(O[:3, :3]))
            pj = ca.SX(ca.DM(O[:3, 3]))
        else:
            Rj = _mul_num_sym(O[:3, :3].T, R.T).T          # R @ O_R
            pj = p + _mul_num_sym(O[:3, 3:4].T, R.T).T     # p + R @ O_p
        first = False
        Rm, pm = _motion(joint, q[i])
        if Rm is None:
            Rb = Rj
            pb = pj + ca.mtimes(Rj, pm)
        else:
            Rb = ca.mtimes(Rj, Rm)
            pb = pj
        out.append((Rj, pj, Rb, pb))
        R, p = Rb, pb
    return out


def chain_energies(chain: SerialChain, q, qdot=None) -> tuple:
    """The kinetic-energy Hessian M(q) and the potential energy P(q) of a chain.

    ``M = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i + diag(armature)`` with ``Jv_i`` the
    Jacobian of body i's centre of mass and ``Jw_i`` the columns ``R_joint_k axis_k`` of the revolute
    joints k <= i; ``P = -sum_i m_i gravity . p_ci``.

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, base and tool transforms, gravity).
    q : casadi.SX, shape (n, 1)
        Joint variables.
    qdot : casadi.SX, optional
        Unused (kept for a uniform signature).

    Returns
    -------
    tuple
        ``(M, P)``: casadi.SX (n, n) [kg m^2] and scalar [J].
    """
    n = chain.n
    poses = chain_poses(chain, q)
    g = ca.DM(chain.gravity)
    Mk = ca.SX.zeros(n, n)
    V = ca.SX(0)
    axes = []
    for i, (joint, body) in enumerate(zip(chain.joints, chain.bodies)):
        Rj, pj, Rb, pb = poses[i]
        if joint.type == "revolute":
            axes.append(_mul_num_sym(np.asarray(joint.axis)[None, :], Rj.T).T)
        else:
            axes.append(None)
        if body.mass > 0:
            pc = pb + _mul_num_sym(np.asarray(body.com)[None, :], Rb.T).T if any(body.com) else pb
            Jv = ca.jacobian(pc, q)
            Mk = Mk + body.mass * ca.mtimes(Jv.T, Jv)
            V = V - body.mass * ca.dot(g, pc)
        if np.any(body.inertia != 0):
            Jw = ca.horzcat(*[axes[k] if (k <= i and axes[k] is not None) else ca.SX.zeros(3, 1)
                              for k in range(n)])
            RI = _mul_num_sym(body.inertia, Rb.T).T          # R I  (I symmetric)
            Iw = ca.mtimes(RI, Rb.T)
            Mk = Mk + ca.mtimes(ca.mtimes(Jw.T, Iw), Jw)
    for i, joint in enumerate(chain.joints):
        if joint.armature > 0:
            Mk[i, i] = Mk[i, i] + joint.armature
    return Mk, V
