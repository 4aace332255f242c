"""URDF front end: a URDF file to the internal :class:`~symbolic.model.chain.SerialChain`, and back.

Parsing uses ``yourdfpy`` (:data:`URDF_EXTRA`; ``pip install ".[urdf]"`` in a checkout), imported lazily, with
every mesh and scene graph switched off.  :func:`urdf_chain` does the tree work:

* the chain runs from ``root`` (default: the tree's root link) to ``tip`` (default: the leaf end of
  the only path that holds every moving joint); revolute, continuous and prismatic joints move;
* fixed joints are merged into their parent body (parallel-axis theorem), including fixed branches
  hanging off the chain (sensors, fingers, flanges) and everything beyond the tip; moving joints off
  the chain (a gripper's fingers when a ``tip`` is chosen) are locked at 0 and merged the same way;
  links before the first moving joint never move and are ignored;
* inertial origins may carry rpy (``I_body = R I R^T``), axes may be any non-zero vector
  (normalised);
* floating and planar joints anywhere below ``root``, mimic joints on the chain, moving joints on
  branches when no ``tip`` is chosen, and moving bodies without any ``<inertial>`` raise a
  :class:`~symbolic.errors.ModelError` naming the element;
* every mass, inertia, origin, friction and damping must be finite and at most
  :data:`~symbolic.model.chain.MODEL_BOUND` (1e6, SI units) in magnitude (a ModelError names the link or
  joint); limits need only be finite.

:func:`chain_to_urdf` writes a chain as URDF text (used by the tests to hand DH arms to Pinocchio,
and by users to export a DH table).
"""
from __future__ import annotations

import logging
import math
import os
import re
from typing import Sequence

import numpy as np

from symbolic.model import robot as _robot
from symbolic.model.chain import MODEL_BOUND, Body, Joint, SerialChain, check_model_value
from symbolic.errors import ModelError, check_vector
from symbolic.outputs import read_bounded

__all__ = ["URDF_EXTRA", "from_urdf", "urdf_chain", "chain_to_urdf", "matrix_rpy", "c_name"]

#: The pip extra that installs the URDF parser.
URDF_EXTRA = "pip install 'yourdfpy>=0.0.56'"  # works wherever the user stands (the extra [urdf] installs the same)

_MOVING = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}


def c_name(text: str, default: str = "urdf_arm") -> str:
    """``text`` made a CasADi/C name: ASCII letters, digits, single inner underscores, no leading digit.

    Parameters
    ----------
    text : str
        Any name (a URDF robot name such as ``"panda-arm 2"``).
    default : str
        Returned when nothing usable is left.

    Returns
    -------
    str
        A valid C identifier (``default`` when nothing usable is left).
    """
    s = re.sub(r"[^A-Za-z0-9]+", "_", str(text or ""))
    s = re.sub(r"_+", "_", s).strip("_")
    if not s:
        return default
    if s[0].isdigit():
        s = "r" + s
    return s


def _load(path):
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise ModelError(f"path: expected an existing URDF file, got {p!r}")
    try:
        # lazy: an optional extra (pip install ".[urdf]"); its import alone takes ~3 s (trimesh, scipy)
        import yourdfpy
    except ImportError as err:
        raise ImportError(f"from_urdf needs the URDF parser yourdfpy: {URDF_EXTRA}") from err
    from lxml import etree  # yourdfpy's own XML library, a dependency of it
    root = _strict_xml(p, etree)
    quiet = logging.getLogger("yourdfpy")             # its log lines would break the one-line rule
    level = quiet.level
    quiet.setLevel(logging.CRITICAL + 1)
    try:
        robot = yourdfpy.URDF._parse_robot(xml_element=root)   # the strictly parsed tree, not its recovery
        urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, build_collision_scene_graph=False,
                             load_meshes=False, load_collision_meshes=False, mesh_dir=os.path.dirname(p))
    except (etree.XMLSyntaxError, ValueError, KeyError, AttributeError, TypeError, IndexError) as err:
        raise ModelError(f"path: could not read {p!r} as URDF: {type(err).__name__}: {' '.join(str(err).split())}") \
            from None
    finally:
        quiet.setLevel(level)
    return urdf.robot


def _strict_xml(p: str, etree):
    """The root element of the URDF at ``p``, parsed strictly: the file's size bounded before it is
    read (:data:`symbolic.outputs.MAX_FILE_BYTES`), malformed XML refused (no recovery: a truncated
    file is not a shorter robot), no DTD, entity, network access or XInclude."""
    data = read_bounded(p, "path", errors=ModelError)
    parser = etree.XMLParser(remove_blank_text=True, resolve_entities=False, load_dtd=False, no_network=True,
                             huge_tree=False, recover=False, remove_comments=True)
    try:
        root = etree.fromstring(data, parser=parser)
    except etree.XMLSyntaxError as err:
        raise ModelError(f"path: could not read {p!r} as URDF: malformed XML ({' '.join(str(err).split())})") from None
    info = root.getroottree().docinfo
    if info.doctype or info.internalDTD is not None or any(True for _ in root.iter(etree.Entity)):
        raise ModelError(f"path: could not read {p!r} as URDF: a DOCTYPE or an entity is not accepted in a robot "
                         f"file")
    if root.tag != "robot":
        raise ModelError(f"path: could not read {p!r} as URDF: expected the root element <robot>, got <{root.tag}>")
    etree.cleanup_namespaces(root)
    _check_numbers(p, root)
    return root


#: The numeric attributes of a URDF: (element, attribute) -> bounded by MODEL_BOUND (True) or only
#: finite (False: limits, calibration, safety and mimic values, as documented).
#: (Origins' xyz, axes, masses, inertias, damping and friction are checked on the model, where the
#: message names the quantity and its unit; rpy is not: yourdfpy turns any angle into a rotation.)
_NUMBERS = {("origin", "rpy"): True,
            **{("limit", k): False for k in ("lower", "upper", "effort", "velocity")},
            ("mimic", "multiplier"): False, ("mimic", "offset"): False,
            ("calibration", "rising"): False, ("calibration", "falling"): False,
            **{("safety_controller", k): False for k in ("soft_lower_limit", "soft_upper_limit", "k_position",
                                                         "k_velocity")}}


def _check_numbers(p: str, root) -> None:
    """The numeric attributes the model does not check itself (:data:`_NUMBERS`): rpy at most
    MODEL_BOUND in magnitude, limits (and mimic, calibration, safety values) finite:
    ``rpy="1e300 0 0"`` or ``effort="nan"`` is refused, not reduced or dropped."""
    for el in root.iter("origin", "limit", "mimic", "calibration", "safety_controller"):
        for attr, value in el.attrib.items():
            bounded = _NUMBERS.get((el.tag, attr))
            if bounded is None:
                continue
            owner = next((a for a in el.iterancestors() if a.tag in ("link", "joint")), None)
            where = f"<{el.tag} {attr}> of the {owner.tag} {owner.get('name')!r}" if owner is not None else \
                f"<{el.tag} {attr}>"
            try:
                vals = [float(v) for v in value.split()]
            except ValueError:
                raise ModelError(f"path: could not read {p!r} as URDF: {where}: expected numbers, "
                                 f"got {value[:40]!r}") from None
            if not all(math.isfinite(v) for v in vals):
                raise ModelError(f"path: could not read {p!r} as URDF: {where}: expected finite numbers, "
                                 f"got {value[:40]!r}")
            if bounded and any(abs(v) > MODEL_BOUND for v in vals):
                raise ModelError(f"path: could not read {p!r} as URDF: {where}: expected numbers within "
                                 f"+-{MODEL_BOUND:g} (MODEL_BOUND), got {value[:40]!r}")


def _inertial_body(link) -> Body | None:
    """The link's <inertial> as a Body in the link frame (None without one)."""
    inn = link.inertial
    if inn is None:
        return None
    T = np.eye(4) if inn.origin is None else np.asarray(inn.origin, dtype=float)
    R = T[:3, :3]
    I = np.zeros((3, 3)) if inn.inertia is None else np.asarray(inn.inertia, dtype=float)
    mass = 0.0 if inn.mass is None else float(inn.mass)
    return Body(link.name, mass, tuple(T[:3, 3]), R @ I @ R.T)


def _origin(joint) -> np.ndarray:
    return np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)


def urdf_chain(path, *, root: str | None = None, tip: str | None = None,
               gravity: Sequence[float] = (0.0, 0.0, -9.81), name: str | None = None) -> tuple:
    """The serial chain of a URDF file, and the friction its joints' ``<dynamics>`` give.

    Parameters
    ----------
    path : str or os.PathLike
        URDF file.
    root : str, optional
        Base link (default: the tree's root).
    tip : str, optional
        Last link of the chain (default: the only leaf end of the path through every moving joint).
    gravity : sequence of 3 float
        Gravity in the root link's frame [m/s^2].
    name : str, optional
        Chain/model name (default: the robot's name made a C name).

    Returns
    -------
    tuple
        ``(chain, friction)``: a :class:`SerialChain` and a mapping ``{"coulomb", "viscous",
        "model"}`` from ``<dynamics friction= damping=>`` (None when every joint has zeros).

    Raises
    ------
    ModelError
        See the module docstring.
    ImportError
        yourdfpy missing.
    """
    g = check_vector("gravity", gravity, 3)
    robot = _load(path)
    links = {lk.name: lk for lk in robot.links}
    joints = list(robot.joints)
    parent_joint = {}
    children = {name_: [] for name_ in links}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise ModelError(f"joint {j.name!r}: expected its parent and child among the links, got the unknown "
                                 f"link {end!r}")
        if j.child in parent_joint:
            raise ModelError(f"link {j.child!r}: expected one parent joint (a tree), got {parent_joint[j.child].name!r} "
                             f"and {j.name!r}")
        parent_joint[j.child] = j
        children[j.parent].append(j)
    roots = [lk for lk in links if lk not in parent_joint]
    if root is None:
        if len(roots) != 1:
            raise ModelError(f"root: expected one root link in the URDF, got {roots}: choose root=")
        root = roots[0]
    elif root not in links:
        raise ModelError(f"root: expected a link of the URDF, got {root!r} (links: {', '.join(links)})")

    def subtree_joints(link):
        out = []
        stack = [link]
        while stack:
            lk = stack.pop()
            for j in children[lk]:
                out.append(j)
                stack.append(j.child)
        return out

    below = subtree_joints(root)
    for j in below:
        if j.type in ("floating", "planar"):
            raise ModelError(f"joint {j.name!r}: type {j.type!r} is not supported (expected revolute, continuous, "
                             f"prismatic or fixed joints)")
        if j.type not in _MOVING and j.type != "fixed":
            raise ModelError(f"joint {j.name!r}: unknown type {j.type!r} (expected revolute, continuous, prismatic "
                             f"or fixed)")

    def path_to(link):
        """Joints from root down to ``link`` (ModelError if link is not below root).

        Parameters
        ----------
        link : str
            A link name of the URDF.

        Returns
        -------
        list
            The joints on the path, root first.
        """
        out = []
        lk = link
        while lk != root:
            if lk not in parent_joint:
                raise ModelError(f"tip: expected a link below root {root!r}, got {link!r}")
            j = parent_joint[lk]
            out.append(j)
            lk = j.parent
        return out[::-1]

    moving = [j for j in below if j.type in _MOVING]
    if tip is None:
        if not moving:
            raise ModelError(f"path: expected at least one revolute, continuous or prismatic joint below {root!r}, "
                             f"got none")
        # the deepest moving joint must have every other moving joint on its path
        deepest = max(moving, key=lambda j: len(path_to(j.child)))
        on_path = {j.name for j in path_to(deepest.child)}
        off = [j.name for j in moving if j.name not in on_path]
        if off:
            raise ModelError(f"tip: the moving joints do not form one chain (joint(s) {', '.join(off)} branch off the "
                             f"path to {deepest.child!r}): choose tip= (a link name) to pick the chain")
        path = path_to(deepest.child)
        tip = deepest.child
    else:
        if tip not in links:
            raise ModelError(f"tip: expected a link of the URDF, got {tip!r}")
        path = path_to(tip)
        if not any(j.type in _MOVING for j in path):
            raise ModelError(f"tip: expected a moving joint between root {root!r} and tip {tip!r}, got only fixed ones")
    for j in path:
        if j.mimic is not None and j.type in _MOVING:
            raise ModelError(f"joint {j.name!r}: mimic joints are not supported (it mimics {j.mimic.joint!r})")
    path_names = {j.name for j in path}
    path_links = [root] + [j.child for j in path]

    # -- walk the path ---------------------------------------------------------------------
    out_joints, out_bodies, coulomb, viscous = [], [], [], []
    body: Body | None = None         # the current moving body, in its frame
    has_inertial = False
    T = np.eye(4)                    # pose of the current link in the current body's (or root's) frame

    def merge_subtree(link, T_link, skip):
        """Merge ``link``'s inertial and its off-path subtree (joints locked at 0) into ``body``.

        Parameters
        ----------
        link : str
            The link whose inertial is merged.
        T_link : numpy.ndarray, shape (4, 4)
            Its pose in the current body's frame.
        skip : collection of str
            The names of the chain's path joints: their children are bodies of their own, not merged.
        """
        nonlocal body, has_inertial
        stack = [(link, T_link)]
        while stack:
            lk, Tl = stack.pop()
            b = _inertial_body(links[lk])
            if b is not None:
                has_inertial = True
                body = body.merged(b, Tl)
            for j in children[lk]:
                if j.name in skip:
                    continue
                stack.append((j.child, Tl @ _origin(j)))

    for k, lk in enumerate(path_links):
        if k > 0:
            j = path[k - 1]
            if j.type in _MOVING:
                if body is not None:
                    _finish(out_bodies, body, has_inertial, out_joints[-1])
                lim = j.limit
                lower = upper = velocity = effort = None
                if lim is not None:
                    if j.type != "continuous":
                        lower, upper = lim.lower, lim.upper
                    velocity = lim.velocity if lim.velocity and lim.velocity > 0 else None
                    effort = lim.effort if lim.effort and lim.effort > 0 else None
                axis = (1.0, 0.0, 0.0) if j.axis is None else tuple(np.asarray(j.axis, dtype=float))
                out_joints.append(Joint(j.name, _MOVING[j.type], T @ _origin(j), axis, lower=lower, upper=upper,
                                        velocity=velocity, effort=effort))
                dyn = j.dynamics
                for attr, out, unit in (("friction", coulomb, "N m"), ("damping", viscous, "N m s/rad")):
                    value = float(getattr(dyn, attr) or 0.0) if dyn is not None else 0.0
                    out.append(float(check_model_value(f"joint {j.name!r}: dynamics {attr}", value, unit)))
                body = Body(lk, 0.0)
                has_inertial = False
                T = np.eye(4)
            else:
                T = T @ _origin(j)
        if body is not None:
            # this path link and its off-path branches (beyond the tip: everything)
            merge_subtree(lk, T, path_names)
    _finish(out_bodies, body, has_inertial, out_joints[-1])
    robot_name = c_name(robot.name) if name is None else name
    chain = SerialChain(tuple(out_joints), tuple(out_bodies), tuple(g), tool=T, name=robot_name)
    friction = None
    if any(coulomb) or any(viscous):
        friction = {"coulomb": tuple(coulomb), "viscous": tuple(viscous), "model": "sign"}
    return chain, friction


def from_urdf(path, *, root: str | None = None, tip: str | None = None,
              gravity: Sequence[float] = (0.0, 0.0, -9.81), name: str | None = None,
              friction: Friction | Mapping | str | None = "urdf") -> RobotModel:
    """A serial arm from a URDF file (revolute, continuous and prismatic joints).

    Fixed joints are merged into their parent body, including fixed branches hanging off the chain
    (sensors, fingers, flanges); inertial origins may carry rpy; axes may be any unit vector.
    Parsed with ``yourdfpy`` (:data:`URDF_EXTRA`; ``pip install ".[urdf]"`` in a checkout), meshes never loaded.
    See :func:`symbolic.model.urdf.urdf_chain` for the details.

    Parameters
    ----------
    path : str or os.PathLike
        The URDF file.
    root : str, optional
        Name of the base link (default: the tree's root).
    tip : str, optional
        Name of the last link of the chain (default: the only leaf reached through moving joints).
    gravity : sequence of 3 float
        Gravity in the root link's frame [m/s^2].
    name : str, optional
        Prefix of the Function names (default: the URDF robot name made a C name).
    friction : "urdf", Friction, mapping or None
        ``"urdf"``: the joints' ``<dynamics friction= damping=>`` as Coulomb and viscous levels
        (sign model; none when all are zero); otherwise as :func:`symbolic.model.robot.dh_arm`.

    Returns
    -------
    RobotModel
        ``kind="derived"``, with the limits of the URDF ``<limit>`` elements (None where absent).

    Raises
    ------
    ModelError
        Unreadable file, floating/planar/mimic joints, ambiguous branches without ``tip``, moving
        bodies without inertia, unknown ``root``/``tip``, bad gravity or name.
    ImportError
        ``yourdfpy`` is not installed (the message names :data:`URDF_EXTRA`, ``pip install 'yourdfpy>=0.0.56'``).
    """
    chain, urdf_friction = urdf_chain(path, root=root, tip=tip, gravity=gravity, name=name)
    if isinstance(friction, str) and friction == "urdf":
        friction = urdf_friction
    params = {"urdf": str(path), "root": root, "tip": tip, "joints": chain.joint_types,
              "joint_names": tuple(j.name for j in chain.joints), "gravity": chain.gravity}
    return _robot.from_chain(chain, friction=friction, name=chain.name, parameters=params)


def _finish(out_bodies: list, body: Body, has_inertial: bool, joint: Joint) -> None:
    if not has_inertial:
        raise ModelError(f"link {body.name!r}: expected an <inertial> element on the body moved by joint "
                         f"{joint.name!r} (on the link or a link fixed to it), got none")
    out_bodies.append(body)


# ---------------------------------------------------------------------------------------------
# writing

def matrix_rpy(R) -> tuple:
    """URDF roll-pitch-yaw angles of a rotation matrix (inverse of :func:`symbolic.model.chain.rpy_matrix`).

    Parameters
    ----------
    R : array_like, shape (3, 3)
        A rotation matrix.

    Returns
    -------
    tuple of 3 float
        ``(roll, pitch, yaw)`` [rad]; at pitch = +-pi/2 the yaw is set to 0.
    """
    R = np.asarray(R, dtype=float)
    cp = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cp)
    if cp > 1e-12:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:
        yaw = 0.0
        roll = math.atan2(-R[1, 2], R[1, 1])
    return roll, pitch, yaw


def _f(x: float) -> str:
    return repr(float(x))


def _origin_xml(T) -> str:
    T = np.asarray(T, dtype=float)
    xyz = " ".join(_f(v) for v in T[:3, 3])
    rpy = " ".join(_f(v) for v in matrix_rpy(T[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def chain_to_urdf(chain: SerialChain, robot_name: str | None = None) -> str:
    """A chain as URDF text: ``base_link``, one link per body, a fixed ``flange`` link at the tool pose.

    The base transform is folded into the first joint's origin; gravity is not part of URDF (set it
    in the consumer).  Numbers are written with 17 significant digits (round trip exact).

    Parameters
    ----------
    chain : SerialChain
        The chain to write.
    robot_name : str, optional
        The ``<robot name>`` (default ``chain.name``).

    Returns
    -------
    str
        URDF XML.
    """
    lines = ['<?xml version="1.0"?>', f'<robot name="{robot_name or chain.name}">', '  <link name="base_link"/>']
    parent = "base_link"
    for i, (j, b) in enumerate(zip(chain.joints, chain.bodies)):
        origin = chain.base @ j.origin if i == 0 else j.origin
        child = f"body{i + 1}_{c_name(b.name, 'link')}"
        lim = ""
        if j.type == "revolute" or j.type == "prismatic":
            lo = -1e3 if j.lower is None else j.lower
            hi = 1e3 if j.upper is None else j.upper
            lim = (f'<limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(j.effort or 1e3)}" '
                   f'velocity="{_f(j.velocity or 1e3)}"/>')
        I = b.inertia
        lines += [
            f'  <joint name="{j.name}" type="{j.type}">',
            f'    <parent link="{parent}"/>', f'    <child link="{child}"/>',
            f'    {_origin_xml(origin)}',
            f'    <axis xyz="{" ".join(_f(v) for v in j.axis)}"/>',
            f'    {lim}', '  </joint>',
            f'  <link name="{child}">', '    <inertial>',
            f'      <origin xyz="{" ".join(_f(v) for v in b.com)}" rpy="0 0 0"/>',
            f'      <mass value="{_f(b.mass)}"/>',
            f'      <inertia ixx="{_f(I[0, 0])}" ixy="{_f(I[0, 1])}" ixz="{_f(I[0, 2])}" iyy="{_f(I[1, 1])}" '
            f'iyz="{_f(I[1, 2])}" izz="{_f(I[2, 2])}"/>',
            '    </inertial>', '  </link>']
        parent = child
    lines += ['  <joint name="flange_fixed" type="fixed">', f'    <parent link="{parent}"/>',
              '    <child link="flange"/>', f'    {_origin_xml(chain.tool)}', '  </joint>',
              '  <link name="flange"/>', '</robot>', '']
    return "\n".join(lines)
