"""Symbolic serial-manipulator dynamics (CasADi SX), eq. (1) of the paper.

    M(q) qddot + C(q, qdot) qdot + G(q) + F(qdot) = tau - De                        (1)

``M`` is the Hessian of the kinetic energy in ``qdot``, ``C`` is built from the Christoffel symbols
of the first kind of ``M`` (so ``Mdot - 2C`` is skew-symmetric, Property 2, eq. 3), ``G`` is the
gradient of the potential energy.  Three families of arms:

* :func:`planar_arm` - planar n-link arms, point masses at the link ends (the paper's model,
  Section IV.A) or uniform rods;
* :func:`dh_arm` - general serial arms with revolute and prismatic joints from standard or modified
  Denavit-Hartenberg parameters, each link with mass, centre of mass, inertia tensor and optional
  motor (armature) inertia (Corke's conventions);
* :func:`symbolic.model.urdf.from_urdf` - a serial chain out of a URDF file (needs yourdfpy:
  :data:`symbolic.model.urdf.URDF_EXTRA`);
* :func:`from_chain` - any :class:`~symbolic.model.chain.SerialChain`, the one internal form the
  front ends above compile to (:mod:`symbolic.model.chain`), and :meth:`RobotModel.from_expressions`
  for M, C, G typed in by the user;
* :func:`paper_arm` / :func:`paper_arm_printed` - the two-link arm of Table I, derived, and with
  the matrices exactly as printed in Section IV.A (kept only to be checked against the derivation).

Every model is a :class:`RobotModel` exposing named ``casadi.Function`` objects
``M(q)``, ``C(q, qdot)``, ``G(q)``, ``F(qdot)``, ``forward(q, qdot, tau, De) -> qddot`` and
``inverse(q, qdot, qddot, De) -> tau``, NumPy evaluation helpers (``eval_M`` ...) that check their
arguments, and optional joint limits.

The paper arm (and every :func:`planar_arm`) keeps its own closed planar derivation for its
expressions, so the generated C of the paper preset stays byte-identical; its chain is attached
(``model.chain``) and tests check that the chain derivation gives the same M, C and G.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from symbolic import paper_data
from symbolic.model import rnea as _rnea
from symbolic.model.chain import (MODEL_BOUND, Body, Joint, RobotModelWarning, SerialChain, chain_energies,
                                  check_inertia_tensor, check_model_value, transform, warn_degrees)
from symbolic.errors import (ModelError, check_c_name, check_choice, check_finite, check_model, check_nonnegative,
                             check_positive, check_scalar, check_vector)

__all__ = [
    "Friction",
    "RobotModel",
    "DHLink",
    "planar_arm",
    "paper_arm",
    "paper_arm_printed",
    "dh_arm",
    "puma560",
    "dh_chain",
    "from_chain",
    "with_tool_payload",
    "christoffel_C",
    "solve_spd",
    "MODEL_KINDS",
    "DH_CONVENTIONS",
    "PAPER_MASSES",
    "PAPER_LENGTHS",
    "PAPER_GRAVITY",
    "PAPER_COULOMB",
]

#: Table I: link masses [kg] and lengths [m]; Section IV.A: g = 10 m/s^2 in the arm's plane
#: (aliases of :mod:`symbolic.paper_data`).
PAPER_MASSES = paper_data.MASSES
PAPER_LENGTHS = paper_data.LENGTHS
PAPER_GRAVITY = paper_data.GRAVITY
#: Section IV.A: F = [Fc1 sign(qdot1), Fc2 sign(qdot2)] [N m] (alias of ``paper_data.COULOMB``).
PAPER_COULOMB = paper_data.COULOMB

#: ``RobotModel.kind``: ``"derived"`` from energies (C from Christoffel symbols), ``"printed"``
#: typed in from a publication (compared with the derivation by ``symbolic.verify.properties``), ``"user"``
#: expressions given by the user (:meth:`RobotModel.from_expressions`).
MODEL_KINDS = ("derived", "printed", "user")
#: Denavit-Hartenberg conventions of :func:`dh_arm`.
DH_CONVENTIONS = ("standard", "modified")

_FRICTION_MODELS = ("sign", "tanh", "none")


@dataclass(frozen=True)
class Friction:
    """Joint friction ``F(qdot) = Fc * phi(qdot) + Fv * qdot`` (element-wise).

    Attributes
    ----------
    coulomb : tuple of float
        Coulomb levels ``Fc`` per joint [N m], 0 <= Fc <= :data:`~symbolic.model.chain.MODEL_BOUND`.
    viscous : tuple of float
        Viscous coefficients ``Fv`` per joint [N m s/rad], 0 <= Fv <= ``MODEL_BOUND``.
    model : {"sign", "tanh", "none"}
        ``phi = sign`` (the paper's model), ``phi = tanh(qdot / width)`` (smooth, for analysis and
        linearisation: the sign model is not differentiable at ``qdot = 0``), or no friction.
    width : float
        Velocity scale of the tanh model [rad/s], 0 < width <= ``MODEL_BOUND``.
    """

    coulomb: tuple
    viscous: tuple
    model: str = "sign"
    width: float = 0.01

    def __post_init__(self):
        c = check_nonnegative("friction.coulomb", self.coulomb)
        if c.ndim != 1:
            raise ModelError(f"friction.coulomb: expected a 1-D sequence (one level per joint), got shape {c.shape}")
        v = check_nonnegative("friction.viscous", self.viscous)
        if v.ndim != 1:
            raise ModelError(f"friction.viscous: expected a 1-D sequence (one coefficient per joint), "
                             f"got shape {v.shape}")
        if v.shape != c.shape:
            raise ModelError(
                f"friction.viscous: expected shape {c.shape} like friction.coulomb, got shape {v.shape}")
        check_model_value("friction.coulomb", c, "N m")
        check_model_value("friction.viscous", v, "N m s/rad")
        check_choice("friction.model", self.model, _FRICTION_MODELS, ModelError)
        width = check_scalar("friction.width", self.width, ModelError, "positive")
        check_model_value("friction.width", width, "rad/s")
        object.__setattr__(self, "coulomb", tuple(float(x) for x in c))
        object.__setattr__(self, "viscous", tuple(float(x) for x in v))
        object.__setattr__(self, "width", width)

    @classmethod
    def zero(cls, n: int) -> "Friction":
        """No friction on ``n`` joints.

        Parameters
        ----------
        n : int
            Number of joints.

        Returns
        -------
        Friction
            Zero levels, ``model="none"``.
        """
        return cls((0.0,) * n, (0.0,) * n, "none")

    def expr(self, qdot: ca.SX) -> ca.SX:
        """F(qdot) as an SX column of the length of ``coulomb``.

        Parameters
        ----------
        qdot : casadi.SX, shape (n, 1)
            Joint velocities [rad/s].

        Returns
        -------
        casadi.SX, shape (n, 1)
            Friction torques [N m].
        """
        n = len(self.coulomb)
        if self.model == "none":
            return ca.SX.zeros(n, 1)
        fc = ca.DM(self.coulomb)
        fv = ca.DM(self.viscous)
        phi = ca.sign(qdot) if self.model == "sign" else ca.tanh(qdot / self.width)
        return fc * phi + fv * qdot


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A manipulator model: symbolic matrices and the named CasADi Functions built from them.

    Built by the front ends (:func:`paper_arm`, :func:`planar_arm`, :func:`dh_arm`,
    :func:`symbolic.model.urdf.from_urdf`, :func:`from_chain`, :func:`symbolic.model.toml_file.load_robot_file`) or from
    user expressions with :meth:`from_expressions`; direct construction is validated the same way.

    Attributes
    ----------
    name : str
        Prefix of every Function name (``<name>_M``, ``<name>_forward``, ...), a C name.
    n : int
        Number of joints.
    q, qdot : casadi.SX
        The (n, 1) joint-position [rad or m] and joint-velocity [rad/s or m/s] symbols the
        expressions use (distinct pure symbols).
    M_expr, C_expr, G_expr : casadi.SX
        Inertia (n, n) [kg m^2], Coriolis/centripetal matrix (n, n) [kg m^2/s], gravity (n, 1) [N m]
        of eq. (1); M and G depend on ``q`` only, C on ``q`` and ``qdot``.
    friction : Friction
        ``F(qdot)`` of eq. (1), one entry per joint.
    kind : {"derived", "printed", "user"}
        See :data:`MODEL_KINDS`.
    parameters : mapping
        The physical parameters the model was built from (for reports).
    q_min, q_max : tuple of float or None
        Joint position limits [rad or m] (None: unknown).
    qdot_max : tuple of float or None
        Joint speed limits [rad/s or m/s], > 0 (None: unknown).
    tau_max : tuple of float or None
        Joint torque/force limits [N m or N], > 0 (None: unknown).
    chain : SerialChain or None
        The serial chain the model was derived from (None for expression-built models).
    joint_types : str
        One letter per joint, ``R`` revolute or ``P`` prismatic (default all ``R``, or the chain's).
    """

    __fnnsmc_robot_model__ = True  # symbolic.errors.MODEL_MARKER: what check_model() accepts

    name: str
    n: int
    q: ca.SX
    qdot: ca.SX
    M_expr: ca.SX
    C_expr: ca.SX
    G_expr: ca.SX
    friction: Friction
    kind: str = "derived"
    parameters: Mapping = field(default_factory=dict)
    q_min: tuple | None = None
    q_max: tuple | None = None
    qdot_max: tuple | None = None
    tau_max: tuple | None = None
    chain: SerialChain | None = None
    joint_types: str | None = None

    def __post_init__(self):
        check_c_name("name", self.name, ModelError)
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise ModelError(f"n: expected an integer >= 1 (the joint count), got {self.n!r}")
        n = int(self.n)
        object.__setattr__(self, "n", n)
        for key in ("q", "qdot"):
            v = getattr(self, key)
            if not isinstance(v, ca.SX) or v.shape != (n, 1) or not v.is_symbolic():
                got = (f"shape {v.shape}" if isinstance(v, ca.SX) and v.shape != (n, 1) else
                       "an SX that is not a column of pure symbols" if isinstance(v, ca.SX) else type(v).__name__)
                raise ModelError(f"{key}: expected an ({n}, 1) casadi.SX of pure symbols (ca.SX.sym), got {got}")
        qs = [self.q[i].element_hash() for i in range(n)]
        qds = [self.qdot[i].element_hash() for i in range(n)]
        if len(set(qs + qds)) != 2 * n:
            raise ModelError("q, qdot: expected 2n distinct symbols, got a symbol used twice")
        shapes = {"M_expr": (n, n), "C_expr": (n, n), "G_expr": (n, 1)}
        for key, shape in shapes.items():
            v = getattr(self, key)
            if isinstance(v, (ca.DM, np.ndarray, list, tuple, int, float)):
                try:
                    v = ca.SX(ca.DM(np.asarray(v, dtype=float).reshape(-1, 1) if key == "G_expr" else
                                    np.asarray(v, dtype=float)))
                except (ValueError, TypeError, NotImplementedError):
                    raise ModelError(f"{key}: expected a casadi.SX of shape {shape}, got {type(v).__name__}") from None
            if not isinstance(v, ca.SX):
                raise ModelError(f"{key}: expected a casadi.SX of shape {shape}, got {type(v).__name__}")
            if v.shape != shape:
                raise ModelError(f"{key}: expected shape {shape} ({n} joints), got shape {v.shape}")
            object.__setattr__(self, key, v)
        allowed_q = set(qs)
        for key, allowed, what in (("M_expr", allowed_q, "q"), ("G_expr", allowed_q, "q"),
                                   ("C_expr", allowed_q | set(qds), "q and qdot")):
            free = [s for s in ca.symvar(getattr(self, key)) if s.element_hash() not in allowed]
            if free:
                names = ", ".join(sorted({s.name() for s in free}))
                raise ModelError(f"{key}: expected an expression in {what} only, got the free symbol(s) {names}")
        check_choice("kind", self.kind, MODEL_KINDS, ModelError)
        if not isinstance(self.friction, Friction):
            raise ModelError(f"friction: expected a Friction, got {type(self.friction).__name__}")
        if len(self.friction.coulomb) != n:
            raise ModelError(
                f"friction.coulomb: expected {n} entries (one per joint), got {len(self.friction.coulomb)}")
        if not isinstance(self.parameters, Mapping):
            raise ModelError(f"parameters: expected a mapping, got {type(self.parameters).__name__}")
        for key, bound in (("q_min", None), ("q_max", None), ("qdot_max", "positive"), ("tau_max", "positive")):
            v = getattr(self, key)
            if v is None:
                continue
            arr = check_vector(key, v, n) if bound is None else check_positive(key, v)
            if arr.shape != (n,):
                raise ModelError(f"{key}: expected shape ({n},), got shape {arr.shape}")
            object.__setattr__(self, key, tuple(float(x) for x in arr))
        if self.q_min is not None and self.q_max is not None and not all(
                lo <= hi for lo, hi in zip(self.q_min, self.q_max)):
            raise ModelError(f"q_min: expected q_min <= q_max per joint, got {self.q_min} and {self.q_max}")
        if self.chain is not None:
            if not isinstance(self.chain, SerialChain):
                raise ModelError(f"chain: expected a SerialChain or None, got {type(self.chain).__name__}")
            if self.chain.n != n:
                raise ModelError(f"chain: expected {n} joints, got {self.chain.n}")
        jt = self.joint_types
        if jt is None:
            jt = self.chain.joint_types if self.chain is not None else "R" * n
        if not isinstance(jt, str) or len(jt) != n or set(jt) - {"R", "P"}:
            raise ModelError(f"joint_types: expected {n} letters R (revolute) or P (prismatic), got {jt!r}")
        object.__setattr__(self, "joint_types", jt)

    def __repr__(self) -> str:
        extra = ", chain" if self.chain is not None else ""
        lim = [k for k in ("q_min", "q_max", "qdot_max", "tau_max") if getattr(self, k) is not None]
        if lim:
            extra += f", limits={'/'.join(lim)}"
        return (f"RobotModel({self.name!r}, n={self.n}, joints={self.joint_types!r}, kind={self.kind!r}, "
                f"friction={self.friction.model!r}{extra})")

    @classmethod
    def from_expressions(cls, q, qdot, M, C=None, G=None, *, friction: "Friction | Mapping | None" = None,
                         name: str = "user_arm", kind: str | None = None, parameters: Mapping | None = None,
                         q_min=None, q_max=None, qdot_max=None, tau_max=None,
                         joint_types: str | None = None) -> "RobotModel":
        """A model from user expressions of eq. (1), validated.

        Parameters
        ----------
        q, qdot : casadi.SX, shape (n, 1)
            Pure joint-position and joint-velocity symbols (``ca.SX.sym("q", n)``).
        M : casadi.SX, shape (n, n)
            Inertia matrix in ``q`` [kg m^2] (kept as given: ``check_inertia`` tests its symmetry; a
            Christoffel C uses its upper triangle).
        C : casadi.SX, shape (n, n), optional
            Coriolis/centripetal matrix in ``q``, ``qdot``; None derives it from M's Christoffel
            symbols (then Property 2 holds and ``kind`` defaults to ``"derived"``).
        G : casadi.SX, shape (n, 1) or (n,), optional
            Gravity vector in ``q`` [N m] (None: zero).
        friction : Friction, mapping or None
            Joint friction (None: none).
        name : str
            Prefix of the Function names, a C name.
        kind : {"derived", "printed", "user"}, optional
            Default ``"derived"`` when C is None, else ``"user"``.
        parameters : mapping, optional
            Recorded for reports.
        q_min, q_max, qdot_max, tau_max : sequence of float, optional
            Joint limits (None: unknown).
        joint_types : str, optional
            ``R``/``P`` per joint (default all revolute).

        Returns
        -------
        RobotModel
            The model, with its CasADi Functions of M, C, G, F, forward and inverse dynamics.

        Raises
        ------
        ModelError
            Wrong shapes, symbols that are not pure or not distinct, expressions with other free
            symbols (or M, G depending on qdot), unknown ``kind``, bad friction, limits or name.
        """
        if not isinstance(q, ca.SX) or q.shape[1] != 1:
            raise ModelError(f"q: expected an (n, 1) casadi.SX of pure symbols, got "
                             f"{q.shape if isinstance(q, ca.SX) else type(q).__name__}")
        n = q.shape[0]
        if C is None:
            if not isinstance(M, ca.SX) or M.shape != (n, n):
                raise ModelError(f"M_expr: expected a casadi.SX of shape ({n}, {n}), got "
                                 f"{M.shape if hasattr(M, 'shape') else type(M).__name__}")
            if not isinstance(qdot, ca.SX) or qdot.shape != (n, 1):
                raise ModelError(f"qdot: expected an ({n}, 1) casadi.SX of pure symbols")
            C = christoffel_C(M, q, qdot)
            kind = "derived" if kind is None else kind
        if G is None:
            G = ca.SX.zeros(n, 1)
        elif isinstance(G, ca.SX) and G.shape == (1, n) and n > 1:
            G = G.T
        return cls(name=name, n=n, q=q, qdot=qdot, M_expr=M, C_expr=C, G_expr=G,
                   friction=_friction_arg(friction, n), kind="user" if kind is None else kind,
                   parameters=dict(parameters or {}), q_min=q_min, q_max=q_max, qdot_max=qdot_max,
                   tau_max=tau_max, joint_types=joint_types)

    # -- NumPy evaluation helpers ----------------------------------------------------------
    def _vec(self, name, value):
        return check_vector(name, value, self.n, ModelError)

    def eval_M(self, q) -> np.ndarray:
        """M(q) as a NumPy array.

        Parameters
        ----------
        q : sequence of n float
            Joint positions [rad or m].

        Returns
        -------
        numpy.ndarray, shape (n, n)
            The inertia matrix at ``q`` [kg m^2].

        Raises
        ------
        ModelError
            ``q`` not n finite numbers.
        """
        return np.array(self.M(self._vec("q", q)))

    def eval_C(self, q, qdot) -> np.ndarray:
        """C(q, qdot) as a NumPy array.

        Parameters
        ----------
        q : sequence of n float
            Joint positions [rad or m].
        qdot : sequence of n float
            Joint velocities [rad/s or m/s].

        Returns
        -------
        numpy.ndarray, shape (n, n)
            The Coriolis/centripetal matrix [kg m^2/s].

        Raises
        ------
        ModelError
            An argument not n finite numbers.
        """
        return np.array(self.C(self._vec("q", q), self._vec("qdot", qdot)))

    def eval_G(self, q) -> np.ndarray:
        """G(q) as a NumPy array.

        Parameters
        ----------
        q : sequence of n float
            Joint positions [rad or m].

        Returns
        -------
        numpy.ndarray, shape (n,)
            The gravity torques [N m or N].

        Raises
        ------
        ModelError
            ``q`` not n finite numbers.
        """
        return np.array(self.G(self._vec("q", q))).ravel()

    def eval_F(self, qdot) -> np.ndarray:
        """F(qdot) as a NumPy array.

        Parameters
        ----------
        qdot : sequence of n float
            Joint velocities [rad/s or m/s].

        Returns
        -------
        numpy.ndarray, shape (n,)
            The friction torques [N m or N].

        Raises
        ------
        ModelError
            ``qdot`` not n finite numbers.
        """
        return np.array(self.F(self._vec("qdot", qdot))).ravel()

    def eval_forward(self, q, qdot, tau, De=None) -> np.ndarray:
        """qddot = M^-1 (tau - De - C qdot - G - F), eq. (1).

        Parameters
        ----------
        q, qdot, tau : sequence of n float
            Joint positions, velocities and torques.
        De : sequence of n float, optional
            Disturbance torques (default zero).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The joint accelerations [rad/s^2 or m/s^2].

        Raises
        ------
        ModelError
            An argument not n finite numbers.
        """
        de = np.zeros(self.n) if De is None else self._vec("De", De)
        return np.array(self.forward(self._vec("q", q), self._vec("qdot", qdot), self._vec("tau", tau),
                                     de)).ravel()

    def eval_inverse(self, q, qdot, qddot, De=None) -> np.ndarray:
        """tau = M qddot + C qdot + G + F + De, eq. (1).

        Parameters
        ----------
        q : sequence of n float
            Joint positions [rad or m].
        qdot : sequence of n float
            Joint velocities [rad/s or m/s].
        qddot : sequence of n float
            Joint accelerations [rad/s^2 or m/s^2].
        De : sequence of n float, optional
            Disturbance torques [N m or N] (default zero).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The joint torques [N m or N] that produce ``qddot``.

        Raises
        ------
        ModelError
            An argument not n finite numbers.
        """
        de = np.zeros(self.n) if De is None else self._vec("De", De)
        return np.array(self.inverse(self._vec("q", q), self._vec("qdot", qdot), self._vec("qddot", qddot),
                                     de)).ravel()

    def limits(self) -> dict:
        """The joint limits, keys ``q_min``, ``q_max``, ``qdot_max``, ``tau_max`` (None: unknown)."""
        return {"q_min": self.q_min, "q_max": self.q_max, "qdot_max": self.qdot_max, "tau_max": self.tau_max}

    def joint_box(self) -> tuple:
        """``(lo, hi)``, the position range of each joint [rad or m]: the limits where the model
        gives finite ones, ``[-pi, pi]`` where it gives none (the box configurations are sampled from).

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
            Each shape (n,).
        """
        lo = np.full(self.n, -math.pi) if self.q_min is None else np.asarray(self.q_min, dtype=float)
        hi = np.full(self.n, math.pi) if self.q_max is None else np.asarray(self.q_max, dtype=float)
        return np.where(np.isfinite(lo), lo, -math.pi), np.where(np.isfinite(hi), hi, math.pi)

    def with_tool_payload(self, mass: float, com: Sequence[float] = (0.0, 0.0, 0.0)) -> "RobotModel":
        """The same arm with a point mass at ``com`` in its flange frame (:func:`with_tool_payload`).

        Parameters
        ----------
        mass : float
            Payload mass [kg], >= 0.
        com : sequence of 3 float
            Payload position in the flange frame [m].

        Returns
        -------
        RobotModel
            A new model: the payload merged into the last body, the dynamics derived again.
        """
        return with_tool_payload(self, mass, com)

    # -- symbolic pieces -------------------------------------------------------------------
    @cached_property
    def F_expr(self) -> ca.SX:
        """Friction torques ``F(qdot)`` of eq. (1) as an SX expression in :attr:`qdot`.

        Returns
        -------
        casadi.SX, shape (n, 1)
            ``friction.expr(qdot)`` [N m].
        """
        return self.friction.expr(self.qdot)

    def with_friction(self, friction: Friction | str) -> "RobotModel":
        """The same arm with another friction model.

        Parameters
        ----------
        friction : {"sign", "tanh", "none"} or Friction
            A model name keeps the Coulomb/viscous levels; a Friction replaces them.

        Returns
        -------
        RobotModel
            A new model with the same dynamics and limits and the other friction.

        Raises
        ------
        ModelError
            Unknown model name, not a Friction, or a Friction with the wrong number of joints.
        """
        if isinstance(friction, str):
            check_choice("friction", friction, _FRICTION_MODELS, ModelError)
            friction = replace(self.friction, model=friction)
        elif not isinstance(friction, Friction):
            raise ModelError(f"friction: expected one of {', '.join(_FRICTION_MODELS)} or a Friction, "
                             f"got {type(friction).__name__}")
        return replace(self, friction=friction)

    # -- named Functions -------------------------------------------------------------------
    @cached_property
    def M(self) -> ca.Function:
        """The inertia matrix ``M(q)`` of eq. (1) as the Function ``<name>_M``.

        Returns
        -------
        casadi.Function
            ``M(q) -> M``: input ``q`` (n, 1) [rad], output (n, n) [kg m^2], symmetric positive
            definite (Property 1, eq. 2).
        """
        return ca.Function(f"{self.name}_M", [self.q], [self.M_expr], ["q"], ["M"])

    @cached_property
    def C(self) -> ca.Function:
        """The Coriolis/centripetal matrix ``C(q, qdot)`` of eq. (1) as the Function ``<name>_C``.

        Returns
        -------
        casadi.Function
            ``C(q, qdot) -> C``: inputs ``q`` (n, 1) [rad] and ``qdot`` (n, 1) [rad/s], output (n, n)
            [kg m^2/s]; for a derived model ``Mdot - 2C`` is skew-symmetric (Property 2, eq. 3).
        """
        return ca.Function(f"{self.name}_C", [self.q, self.qdot], [self.C_expr], ["q", "qdot"], ["C"])

    @cached_property
    def G(self) -> ca.Function:
        """The gravity vector ``G(q)`` of eq. (1) as the Function ``<name>_G``.

        Returns
        -------
        casadi.Function
            ``G(q) -> G``: input ``q`` (n, 1) [rad], output (n, 1) [N m].
        """
        return ca.Function(f"{self.name}_G", [self.q], [self.G_expr], ["q"], ["G"])

    @cached_property
    def F(self) -> ca.Function:
        """The friction vector ``F(qdot)`` of eq. (1) as the Function ``<name>_F``.

        Returns
        -------
        casadi.Function
            ``F(qdot) -> F``: input ``qdot`` (n, 1) [rad/s], output (n, 1) [N m].
        """
        return ca.Function(f"{self.name}_F", [self.qdot], [self.F_expr], ["qdot"], ["F"])

    @cached_property
    def forward(self) -> ca.Function:
        """qddot = M^-1 (tau - De - C qdot - G - F), eq. (1) solved for the acceleration.

        The linear solve is symbolic (closed form for n <= 2, LDL^T otherwise, valid by Property 1).
        A model derived from a serial chain with at least ``RNEA_MIN_JOINTS`` joints
        (:attr:`dynamics_form` ``"rnea"``) forms no matrix expression: the recursive Newton-Euler bias,
        the composite-rigid-body M and an LDL^T solve (:func:`symbolic.model.rnea.forward_dynamics_function`;
        equal to the matrix form to 1e-12 in tests, and for a 6-joint arm 30 KB of C instead of 380 KB).

        Returns
        -------
        casadi.Function
            ``<name>_forward(q, qdot, tau, De) -> qddot``: inputs ``q`` [rad], ``qdot`` [rad/s],
            ``tau`` [N m] and ``De`` [N m], each (n, 1); output ``qddot`` (n, 1) [rad/s^2].
        """
        if self.dynamics_form == "rnea":
            return _rnea.forward_dynamics_function(self, method="crba")
        return self.forward_matrix

    @cached_property
    def forward_matrix(self) -> ca.Function:
        """:attr:`forward` from the matrix expressions (M^-1 by the symbolic solve), whatever :attr:`dynamics_form`.

        Returns
        -------
        casadi.Function
            As :attr:`forward`.
        """
        tau = ca.SX.sym("tau", self.n)
        de = ca.SX.sym("De", self.n)
        rhs = tau - de - ca.mtimes(self.C_expr, self.qdot) - self.G_expr - self.F_expr
        qddot = solve_spd(self.M_expr, rhs)
        return ca.Function(f"{self.name}_forward", [self.q, self.qdot, tau, de], [qddot],
                           ["q", "qdot", "tau", "De"], ["qddot"])

    @property
    def dynamics_form(self) -> str:
        """How :attr:`forward` and :attr:`inverse` are formed: ``"rnea"`` (the recursions of
        :mod:`symbolic.model.rnea` over :attr:`chain`, for a derived chain model with at least
        ``symbolic.model.rnea.RNEA_MIN_JOINTS`` joints) or ``"matrix"`` (from :attr:`M_expr`, :attr:`C_expr`,
        :attr:`G_expr`; the paper arm, so its generated C stays as it was).

        Returns
        -------
        str
            ``"rnea"`` or ``"matrix"``.
        """
        return _rnea.resolve_nominal(self, "auto")

    @cached_property
    def inverse(self) -> ca.Function:
        """tau = M qddot + C qdot + G + F + De, eq. (1) solved for the torque.

        Returns
        -------
        casadi.Function
            ``<name>_inverse(q, qdot, qddot, De) -> tau``: inputs ``q`` [rad], ``qdot`` [rad/s],
            ``qddot`` [rad/s^2] and ``De`` [N m], each (n, 1); output ``tau`` (n, 1) [N m].
            By recursive Newton-Euler for :attr:`dynamics_form` ``"rnea"``.
        """
        if self.dynamics_form == "rnea":
            return _rnea.inverse_dynamics_function(self)
        return self.inverse_matrix

    @cached_property
    def inverse_matrix(self) -> ca.Function:
        """:attr:`inverse` from the matrix expressions, whatever :attr:`dynamics_form`.

        Returns
        -------
        casadi.Function
            As :attr:`inverse`.
        """
        qddot = ca.SX.sym("qddot", self.n)
        de = ca.SX.sym("De", self.n)
        tau = ca.mtimes(self.M_expr, qddot) + ca.mtimes(self.C_expr, self.qdot) + self.G_expr + self.F_expr + de
        return ca.Function(f"{self.name}_inverse", [self.q, self.qdot, qddot, de], [tau],
                           ["q", "qdot", "qddot", "De"], ["tau"])

    @cached_property
    def Mdot_expr(self) -> ca.SX:
        """dM/dt = sum_k dM/dq_k qdot_k.

        Returns
        -------
        casadi.SX, shape (n, n)
            Time derivative of :attr:`M_expr` along ``qdot`` [kg m^2/s], in the symbols :attr:`q` and
            :attr:`qdot` (the ``Mdot`` of Property 2, eq. 3).
        """
        return _time_derivative(self.M_expr, self.q, self.qdot)

    def functions(self) -> dict[str, ca.Function]:
        """All named Functions of the model, keyed by quantity.

        Returns
        -------
        dict of str to casadi.Function
            Keys ``"M"``, ``"C"``, ``"G"``, ``"F"``, ``"forward"``, ``"inverse"``.
        """
        return {"M": self.M, "C": self.C, "G": self.G, "F": self.F,
                "forward": self.forward, "inverse": self.inverse}


# ---------------------------------------------------------------------------------------------
# helpers

def solve_spd(M: ca.SX, rhs: ca.SX) -> ca.SX:
    """Solve M x = rhs symbolically: closed form for n <= 2, symbolic LDL^T otherwise.

    The LDL^T factorisation (no pivoting) is valid because M is symmetric positive definite
    (Property 1); it keeps the generated code free of a generic QR.

    Parameters
    ----------
    M : casadi.SX, shape (n, n)
        Symmetric positive definite matrix (an inertia matrix [kg m^2]).
    rhs : casadi.SX, shape (n, 1)
        The right-hand side (torques [N m] for the forward dynamics).

    Returns
    -------
    casadi.SX, shape (n, 1)
        ``x = M^-1 rhs`` as an expression (accelerations [rad/s^2] for torques).
    """
    n = M.shape[0]
    if n == 1:
        return rhs / M
    if n == 2:
        det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
        return ca.vertcat(M[1, 1] * rhs[0] - M[0, 1] * rhs[1], M[0, 0] * rhs[1] - M[1, 0] * rhs[0]) / det
    L = [[ca.SX(0)] * n for _ in range(n)]
    D = [ca.SX(0)] * n
    for j in range(n):
        D[j] = M[j, j] - sum((L[j][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))) / D[j]
    y = [ca.SX(0)] * n
    for i in range(n):
        y[i] = rhs[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))
    x = [ca.SX(0)] * n
    for i in reversed(range(n)):
        x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
    return ca.vertcat(*x)


def _time_derivative(expr: ca.SX, q: ca.SX, qdot: ca.SX) -> ca.SX:
    rows, cols = expr.shape
    out = ca.SX.zeros(rows, cols)
    for i in range(rows):
        for j in range(cols):
            out[i, j] = ca.dot(ca.gradient(expr[i, j], q), qdot)
    return out


def _symmetrise(M: ca.SX) -> ca.SX:
    """Return M with M[j, i] the very same SX node as M[i, j] (i <= j)."""
    n = M.shape[0]
    S = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            S[i, j] = M[i, j]
            S[j, i] = M[i, j]
    return S


def christoffel_C(M: ca.SX, q: ca.SX, qdot: ca.SX) -> ca.SX:
    """C_ij = sum_k c_ijk qdot_k with c_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i).

    With this C, ``Mdot - 2C`` is skew-symmetric (Property 2, eq. 3).

    Parameters
    ----------
    M : casadi.SX, shape (n, n)
        Symmetric inertia matrix [kg m^2], an expression in ``q``.
    q : casadi.SX, shape (n, 1)
        Joint-position symbols [rad] ``M`` depends on.
    qdot : casadi.SX, shape (n, 1)
        Joint-velocity symbols [rad/s].

    Returns
    -------
    casadi.SX, shape (n, n)
        The Coriolis/centripetal matrix of eq. (1) [kg m^2/s].
    """
    n = M.shape[0]
    D = {}
    for i in range(n):
        for j in range(i, n):
            g = ca.gradient(M[i, j], q)
            for k in range(n):
                D[(i, j, k)] = D[(j, i, k)] = g[k]
    C = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            C[i, j] = sum((0.5 * (D[(i, j, k)] + D[(i, k, j)] - D[(j, k, i)]) * qdot[k] for k in range(n)),
                          ca.SX(0))
    return C


def _from_energies(name, q, qdot, kinetic_M, potential, friction, parameters, **extra) -> RobotModel:
    M = _symmetrise(kinetic_M)
    C = christoffel_C(M, q, qdot)
    G = ca.gradient(potential, q)
    return RobotModel(name=name, n=q.shape[0], q=q, qdot=qdot, M_expr=M, C_expr=C, G_expr=G,
                      friction=friction, kind="derived", parameters=dict(parameters), **extra)


def _friction_arg(friction, n: int) -> Friction:
    if friction is None:
        return Friction.zero(n)
    if isinstance(friction, Friction):
        return friction
    if isinstance(friction, Mapping):
        fields = ("coulomb", "viscous", "model", "width")
        unknown = sorted(str(k) for k in friction if k not in fields)
        if unknown:
            raise ModelError(f"friction: expected fields among {', '.join(fields)}, got unknown field(s) "
                             f"{', '.join(unknown)}")
        missing = [k for k in ("coulomb", "viscous") if k not in friction]
        if missing:
            raise ModelError(f"friction: expected the fields coulomb and viscous, missing {', '.join(missing)}")
        return Friction(**friction)
    raise ModelError(f"friction: expected a Friction, a mapping of its fields or None, got {type(friction).__name__}")


def _check_name(name: str) -> str:
    return check_c_name("name", name, ModelError)


# ---------------------------------------------------------------------------------------------
# planar arms

def planar_arm(masses: Sequence[float], lengths: Sequence[float], *, gravity: Sequence[float] = (0.0, -9.81),
               link: str = "point", friction: Friction | Mapping | None = None,
               name: str = "planar_arm") -> RobotModel:
    """Planar n-link arm with revolute joints; angles relative, ``q1`` measured from the x axis.

    Parameters
    ----------
    masses : sequence of float, shape (n,)
        Link masses [kg], 0 < m <= :data:`~symbolic.model.chain.MODEL_BOUND` (1e6).
    lengths : sequence of float, shape (n,)
        Link lengths [m], 0 < l <= ``MODEL_BOUND``.
    gravity : sequence of float, shape (2,)
        Gravity vector in the arm's (x, y) plane [m/s^2], each ``|g_k| <= MODEL_BOUND``; ``(0, -g)``
        for a vertical arm, ``(0, 0)`` for a horizontal one.
    link : {"point", "rod"}
        ``"point"``: the mass sits at the link's far end (the paper's model); ``"rod"``: uniform
        rod, centre of mass at mid-length, inertia m l^2 / 12 about it.
    friction : Friction, mapping or None
        Joint friction (None: no friction).
    name : str
        Prefix of the Function names.

    Returns
    -------
    RobotModel
        The arm with its derived M, C, G (Christoffel C: Property 2 holds) and its chain.

    Raises
    ------
    ModelError
        Non-positive, non-finite or out-of-range (above :data:`~symbolic.model.chain.MODEL_BOUND`) masses,
        lengths or gravity, mismatched shapes, unknown ``link``.
    """
    m = check_model_value("masses", check_positive("masses", masses), "kg")
    l = check_model_value("lengths", check_positive("lengths", lengths), "m")
    if m.ndim != 1 or m.size == 0:
        raise ModelError(f"masses: expected a 1-D sequence with one mass per link, got shape {m.shape}")
    if l.shape != m.shape:
        raise ModelError(f"lengths: expected shape {m.shape} like masses, got shape {l.shape}")
    g = check_model_value("gravity", check_vector("gravity", gravity, 2), "m/s^2")
    check_choice("link", link, ("point", "rod"), ModelError)
    _check_name(name)
    n = m.size
    fr = _friction_arg(friction, n)
    q = ca.SX.sym("q", n)
    qdot = ca.SX.sym("qdot", n)
    Mk = ca.SX.zeros(n, n)
    V = ca.SX(0)
    theta = ca.SX(0)
    base = ca.SX.zeros(2, 1)
    for i in range(n):
        theta = theta + q[i]
        direction = ca.vertcat(ca.cos(theta), ca.sin(theta))
        frac = 1.0 if link == "point" else 0.5
        pc = base + frac * float(l[i]) * direction
        Jv = ca.jacobian(pc, q)
        Mk = Mk + float(m[i]) * ca.mtimes(Jv.T, Jv)
        if link == "rod":
            Jw = ca.DM([[1.0 if k <= i else 0.0 for k in range(n)]])
            Mk = Mk + float(m[i]) * float(l[i]) ** 2 / 12.0 * ca.mtimes(Jw.T, Jw)
        V = V - float(m[i]) * ca.dot(ca.DM(g), pc)
        base = base + float(l[i]) * direction
    params = {"masses": tuple(map(float, m)), "lengths": tuple(map(float, l)), "gravity": tuple(map(float, g)),
              "link": link}
    return _from_energies(name, q, qdot, Mk, V, fr, params, chain=_planar_chain(m, l, g, link, name))


def _planar_chain(m, l, g, link: str, name: str) -> SerialChain:
    """The planar arm as a SerialChain: z joint axes, links along x, gravity in the (x, y) plane.

    The planar derivation above stays the source of the model's expressions (the paper arm's
    generated C must not change); tests check that :func:`chain_energies` of this chain gives the
    same M and G.  A rod's inertia about its centre is ``diag(0, m l^2/12, m l^2/12)`` (only the z
    moment acts in planar motion).
    """
    joints, bodies = [], []
    for i in range(len(m)):
        origin = transform((float(l[i - 1]), 0.0, 0.0)) if i > 0 else np.eye(4)
        joints.append(Joint(f"joint{i + 1}", "revolute", origin, (0.0, 0.0, 1.0)))
        frac = 1.0 if link == "point" else 0.5
        inertia = np.zeros((3, 3)) if link == "point" else np.diag([0.0, 1.0, 1.0]) * float(m[i]) * float(l[i]) ** 2 / 12
        bodies.append(Body(f"link{i + 1}", float(m[i]), (frac * float(l[i]), 0.0, 0.0), inertia))
    return SerialChain(tuple(joints), tuple(bodies), (float(g[0]), float(g[1]), 0.0),
                       tool=transform((float(l[-1]), 0.0, 0.0)), name=name)


def paper_arm(payload: float = 0.0, *, friction: str = "sign", name: str = "paper_arm") -> RobotModel:
    """The two-link arm of Section IV.A, derived: Table I point masses, g = 10 in the arm's plane.

    Parameters
    ----------
    payload : float
        Mass added to *each* link [kg], >= 0 (the first experiment adds 2 kg).
    friction : {"sign", "tanh", "none"}
        ``"sign"``: F = [0.8 sign(qdot1), 0.5 sign(qdot2)] as printed; ``"tanh"``: its smooth
        version for linearisation.
    name : str
        Prefix of the Function names.

    Returns
    -------
    RobotModel
        A derived 2-joint model of eq. (1) (C from Christoffel symbols, so Property 2 holds);
        ``parameters["payload"]`` records ``payload``.

    Raises
    ------
    ModelError
        Negative or non-finite ``payload``, unknown ``friction``, or ``name`` not a valid C name.
    """
    p = check_scalar("payload", payload, ModelError, "nonnegative")
    check_model_value("payload", p, "kg")
    check_choice("friction", friction, _FRICTION_MODELS, ModelError)
    masses = tuple(mi + p for mi in PAPER_MASSES)
    model = planar_arm(masses, PAPER_LENGTHS, gravity=(0.0, -PAPER_GRAVITY), link="point",
                       friction=Friction(PAPER_COULOMB, (0.0, 0.0), friction), name=name)
    model.parameters["payload"] = p
    return model


def paper_arm_printed(payload: float = 0.0, *, friction: str = "sign", name: str = "paper_arm_printed") -> RobotModel:
    """The two-link arm with M, C and G typed in exactly as printed in Section IV.A.

    Kept only to be compared with :func:`paper_arm` (``symbolic.verify.properties``); note the printed
    ``G1`` uses ``cos(q2)`` where the derivation gives ``cos(q1)``.

    Parameters
    ----------
    payload : float
        Mass added to *each* link [kg], >= 0.
    friction : {"sign", "tanh", "none"}
        Friction model with the printed Coulomb levels (0.8, 0.5) [N m].
    name : str
        Prefix of the Function names.

    Returns
    -------
    RobotModel
        A 2-joint model with ``kind="printed"``.

    Raises
    ------
    ModelError
        Negative or non-finite ``payload``, unknown ``friction``, or ``name`` not a valid C name.
    """
    p = check_scalar("payload", payload, ModelError, "nonnegative")
    check_model_value("payload", p, "kg")
    check_choice("friction", friction, _FRICTION_MODELS, ModelError)
    m1, m2 = (mi + p for mi in PAPER_MASSES)
    l1, l2 = PAPER_LENGTHS
    g = PAPER_GRAVITY
    q = ca.SX.sym("q", 2)
    qd = ca.SX.sym("qdot", 2)
    c2 = ca.cos(q[1])
    s2 = ca.sin(q[1])
    M = ca.blockcat([[(m1 + m2) * l1 ** 2 + m2 * l2 ** 2 + 2 * m2 * l1 * l2 * c2, m2 * l2 ** 2 + m2 * l1 * l2 * c2],
                     [m2 * l2 ** 2 + m2 * l1 * l2 * c2, m2 * l2 ** 2]])
    C = ca.blockcat([[-m2 * l1 * l2 * s2 * qd[1], -m2 * l1 * l2 * (qd[0] + qd[1]) * s2],
                     [m2 * l1 * l2 * s2 * qd[0], ca.SX(0)]])
    G = ca.vertcat((m1 + m2) * l1 * g * ca.cos(q[1]) + m2 * l2 * g * ca.cos(q[0] + q[1]),
                   m2 * l2 * g * ca.cos(q[0] + q[1]))
    params = {"masses": (m1, m2), "lengths": (l1, l2), "gravity": (0.0, -g), "payload": p}
    return RobotModel(name=_check_name(name), n=2, q=q, qdot=qd, M_expr=M, C_expr=C, G_expr=G,
                      friction=Friction(PAPER_COULOMB, (0.0, 0.0), friction), kind="printed", parameters=params)


# ---------------------------------------------------------------------------------------------
# Denavit-Hartenberg arms

_JOINTS = ("revolute", "prismatic")


@dataclass(frozen=True)
class DHLink:
    """One link in Denavit-Hartenberg form (Corke's Robotics Toolbox conventions).

    Standard DH (:func:`dh_arm` ``convention="standard"``): the link transform is
    ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``; modified DH (Craig, ``convention="modified"``):
    ``Rx(alpha) Tx(a) Rz(theta) Tz(d)`` with ``a``, ``alpha`` those of the previous link
    (``a_{i-1}``, ``alpha_{i-1}``).  A revolute joint's variable is ``theta = q + offset`` (``d``
    fixed); a prismatic joint's is ``d = q + offset`` (``theta`` fixed, Corke's ``PrismaticDH``).
    Every number must be finite with magnitude at most :data:`~symbolic.model.chain.MODEL_BOUND` (1e6,
    SI units); otherwise a :class:`ModelError` names the field.

    Attributes
    ----------
    d : float
        Link offset along z [m] (a prismatic link's joint variable: keep it 0 and put a constant
        displacement in ``offset``).
    a : float
        Link length along x [m].
    alpha : float
        Link twist about x [rad] (a value beyond 2 pi in magnitude warns: likely degrees).
    mass : float
        Link mass [kg], >= 0 (a massless link may still carry rotational inertia).
    com : tuple of 3 float
        Centre of mass in the link's own DH frame [m].
    inertia : 3x3 nested tuple
        Inertia tensor about the centre of mass, in the link's frame [kg m^2]; symmetric positive
        semidefinite (a 3-vector is its diagonal); one violating the triangle inequality warns.
    offset : float
        Joint-variable offset [rad for revolute, m for prismatic].
    joint : {"revolute", "prismatic"}
        The joint type.
    theta : float
        A prismatic joint's fixed angle about z [rad]; must be 0 for a revolute joint (use ``offset``).
    motor_inertia : float
        Motor rotor inertia ``Jm`` [kg m^2], >= 0; ``Jm G^2`` is added to ``M[i, i]`` (Corke's
        convention, motor-side inertia reflected through the gearbox).
    gear_ratio : float
        Gear ratio ``G`` (motor to link, any sign), used only through ``Jm G^2``.
    """

    d: float
    a: float
    alpha: float
    mass: float
    com: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    offset: float = 0.0
    joint: str = "revolute"
    theta: float = 0.0
    motor_inertia: float = 0.0
    gear_ratio: float = 1.0

    def __post_init__(self):
        for fname, unit in (("d", "m"), ("a", "m"), ("alpha", "rad"), ("offset", "rad or m"), ("theta", "rad"),
                            ("gear_ratio", "")):
            v = check_finite(f"DHLink.{fname}", getattr(self, fname))
            if v.ndim != 0:
                raise ModelError(f"DHLink.{fname}: expected a scalar, got shape {v.shape}")
            check_model_value(f"DHLink.{fname}", v, unit)
            object.__setattr__(self, fname, float(v))
        check_choice("DHLink.joint", self.joint, _JOINTS, ModelError)
        if self.joint == "revolute" and self.theta != 0.0:
            raise ModelError(f"DHLink.theta: expected 0 for a revolute link (its angle is q + offset: put a "
                             f"constant angle in offset), got {self.theta}")
        if self.joint == "prismatic" and self.d != 0.0:
            raise ModelError(f"DHLink.d: expected 0 for a prismatic link (its d is q + offset: put a constant "
                             f"displacement in offset), got {self.d}")
        warn_degrees("DHLink.alpha", self.alpha)
        warn_degrees("DHLink.theta", self.theta)
        if self.joint == "revolute":
            warn_degrees("DHLink.offset", self.offset)
        object.__setattr__(self, "mass", float(check_model_value(
            "DHLink.mass", check_scalar("DHLink.mass", self.mass, ModelError, "nonnegative"), "kg")))
        object.__setattr__(self, "motor_inertia", float(check_model_value(
            "DHLink.motor_inertia", check_scalar("DHLink.motor_inertia", self.motor_inertia, ModelError, "nonnegative"),
            "kg m^2")))
        com = check_model_value("DHLink.com", check_vector("DHLink.com", self.com, 3), "m")
        inertia = check_inertia_tensor("DHLink.inertia", self.inertia)
        object.__setattr__(self, "com", tuple(map(float, com)))
        object.__setattr__(self, "inertia", tuple(tuple(map(float, row)) for row in inertia))

    @property
    def armature(self) -> float:
        """The reflected rotor inertia ``Jm G^2`` added to the joint's diagonal of M."""
        return self.motor_inertia * self.gear_ratio ** 2


def _Rz(t: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(t), math.sin(t)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def _Rx(t: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(t), math.sin(t)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def _T(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def _snap_rot(T: np.ndarray) -> np.ndarray:
    """Exact zeros for the usual twists (0, +-pi/2, pi): keeps the expressions small."""
    T = np.array(T, dtype=float)
    T[np.abs(T) < 1e-15] = 0.0
    return T


def dh_chain(links: Sequence[DHLink], gravity: Sequence[float] = (0.0, 0.0, -9.81), *,
             convention: str = "standard", base=None, tool=None, name: str = "dh_arm") -> SerialChain:
    """The :class:`~symbolic.model.chain.SerialChain` of a DH table (see :func:`dh_arm`).

    Standard DH puts link i's frame at its far end, after ``Tx(a) Rx(alpha)``; the chain's body
    frame is the frame right after the joint motion, so the centre of mass and inertia are carried
    over through that fixed ``Tx(a) Rx(alpha)`` and the last one becomes the tool transform.
    Modified DH frames are the chain's body frames directly.

    Parameters
    ----------
    links, gravity, convention, base, tool, name
        As :func:`dh_arm`.

    Returns
    -------
    SerialChain
        The chain of the DH table's joints and bodies, with the base and tool transforms.

    Raises
    ------
    ModelError
        As :func:`dh_arm`.
    """
    try:
        links = list(links)
    except TypeError:
        raise ModelError(f"links: expected a sequence of DHLink, got {type(links).__name__}") from None
    if not links:
        raise ModelError("links: expected at least one DHLink, got an empty sequence")
    for i, lk in enumerate(links):
        if not isinstance(lk, DHLink):
            raise ModelError(f"links[{i}]: expected a DHLink, got {type(lk).__name__}")
    check_choice("convention", convention, DH_CONVENTIONS, ModelError)
    g = check_vector("gravity", gravity, 3)
    joints, bodies = [], []
    post = np.eye(4)                         # standard DH: Tx(a) Rx(alpha) of the previous link
    for i, lk in enumerate(links):
        if convention == "standard":
            fixed = _Rz(lk.offset) @ _T(z=lk.d) if lk.joint == "revolute" else _Rz(lk.theta) @ _T(z=lk.offset)
            origin = post @ fixed
            post = _snap_rot(_T(x=lk.a) @ _Rx(lk.alpha))
            R, p = post[:3, :3], post[:3, 3]
            com = R @ np.asarray(lk.com) + p
            inertia = R @ np.asarray(lk.inertia) @ R.T
        else:
            pre = _snap_rot(_Rx(lk.alpha)) @ _T(x=lk.a)
            origin = pre @ (_T(z=lk.d) @ _Rz(lk.offset) if lk.joint == "revolute" else _Rz(lk.theta) @ _T(z=lk.offset))
            com, inertia = np.asarray(lk.com), np.asarray(lk.inertia)
        joints.append(Joint(f"joint{i + 1}", lk.joint, _snap_rot(origin), (0.0, 0.0, 1.0), armature=lk.armature))
        with warnings.catch_warnings():
            # the link's own tensor was checked (and warned about) by DHLink; a rotation keeps its moments
            warnings.simplefilter("ignore", RobotModelWarning)
            bodies.append(Body(f"link{i + 1}", lk.mass, tuple(com), 0.5 * (inertia + inertia.T)))
    end = post if convention == "standard" else np.eye(4)
    tool_T = end if tool is None else end @ np.asarray(tool, dtype=float)
    return SerialChain(tuple(joints), tuple(bodies), tuple(g), base=np.eye(4) if base is None else base,
                       tool=tool_T, name=name)


def dh_arm(links: Sequence[DHLink], gravity: Sequence[float] = (0.0, 0.0, -9.81), *,
           convention: str = "standard", friction: Friction | Mapping | None = None, name: str = "dh_arm",
           base=None, tool=None, limits: Mapping | None = None) -> RobotModel:
    """Serial arm with revolute and prismatic joints from a standard or modified DH table.

    Parameters
    ----------
    links : sequence of DHLink, length n
        The links from base to tool; at least one, and the last must carry mass or inertia.
    gravity : sequence of float, shape (3,)
        Gravity vector in the base frame [m/s^2].
    convention : {"standard", "modified"}
        Standard DH ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` or modified (Craig) DH
        ``Rx(alpha) Tx(a) Rz(theta) Tz(d)`` (Corke's ``DHRobot`` with ``RevoluteDH`` /
        ``RevoluteMDH`` links).
    friction : Friction, mapping or None
        Joint friction (None: no friction).
    name : str
        Prefix of the Function names.
    base : array_like (4, 4), optional
        Fixed transform from the world (gravity) frame to the DH base frame.
    tool : array_like (4, 4), optional
        Flange pose in the last link's DH frame (where :func:`with_tool_payload` puts a payload).
    limits : mapping, optional
        Any of ``q_min``, ``q_max``, ``qdot_max``, ``tau_max`` (sequences of n floats).

    Returns
    -------
    RobotModel
        ``M = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i + diag(Jm_i G_i^2)`` (Hessian of the
        kinetic energy), C from Christoffel symbols, G = dP/dq with ``P = -sum_i m_i gravity . p_ci``
        (:func:`symbolic.model.chain.chain_energies` over :func:`dh_chain`).

    Raises
    ------
    ModelError
        ``links`` empty, not a sequence or holding a non-DHLink; trailing links without mass or inertia
        or an ``M(q)`` not positive definite at a generic configuration; bad ``gravity``, ``convention``,
        ``friction``, ``limits`` or ``name``.
    """
    chain = dh_chain(links, gravity, convention=convention, base=base, tool=tool, name=_check_name(name))
    links = list(links)
    moving = [lk.mass > 0 or any(any(row) for row in lk.inertia) for lk in links]
    if not moving[-1]:
        i = next(k for k in range(len(links)) if not any(moving[k:]))
        raise ModelError(f"links[{i}]: expected mass or inertia on link {i} or a later link; with zero mass and "
                         f"zero inertia on links {i}..{len(links) - 1} the joints from {i} on move no mass or "
                         f"inertia, so M(q) is singular")
    params = {"links": tuple(links), "gravity": tuple(map(float, chain.gravity)), "convention": convention}
    return _build(chain, friction, name, params, "links", limits)


def _limits_arg(limits, n: int) -> dict:
    if limits is None:
        return {}
    if not isinstance(limits, Mapping):
        raise ModelError(f"limits: expected a mapping with keys among q_min, q_max, qdot_max, tau_max, got "
                         f"{type(limits).__name__}")
    keys = ("q_min", "q_max", "qdot_max", "tau_max")
    unknown = sorted(str(k) for k in limits if k not in keys)
    if unknown:
        raise ModelError(f"limits: expected keys among {', '.join(keys)}, got unknown key(s) {', '.join(unknown)}")
    return {k: (None if v is None else tuple(v) if not isinstance(v, str) else v) for k, v in limits.items()}


def _build(chain: SerialChain, friction, name: str, params: Mapping, what: str, limits=None) -> RobotModel:
    """Derive the RobotModel of a chain (energies -> M, Christoffel C, G) and probe M's definiteness."""
    _check_name(name)
    n = chain.n
    fr = _friction_arg(friction, n)
    lim = dict(chain.limits())
    lim.update(_limits_arg(limits, n))
    q = ca.SX.sym("q", n)
    qdot = ca.SX.sym("qdot", n)
    Mk, V = chain_energies(chain, q)
    model = _from_energies(name, q, qdot, Mk, V, fr, params, chain=chain, **lim)
    # a structurally singular M (e.g. a point mass on its own joint axis) is singular at every q, so one
    # generic configuration finds it; a regular arm is singular there only with probability 0
    q_probe = 0.1 + 0.7 * np.sqrt(np.arange(2, n + 2))
    M_probe, G_probe = np.array(model.M(q_probe)), np.array(model.G(q_probe))
    if not (np.all(np.isfinite(M_probe)) and np.all(np.isfinite(G_probe))):
        raise ModelError(f"{what}: expected a finite M(q) and G(q), got non-finite values at q = "
                         f"{np.round(q_probe, 4).tolist()} (masses, lengths, inertias and gravity must be at most "
                         f"{MODEL_BOUND:g} in magnitude, SI units)")
    eig = np.linalg.eigvalsh(M_probe)
    if not eig.min() > 1e-12 * max(float(np.abs(eig).max()), 1e-300):
        raise ModelError(f"{what}: expected a positive definite M(q), got eigenvalues {eig.tolist()} at the generic "
                         f"configuration q = {np.round(q_probe, 4).tolist()}: some joint moves no mass or inertia")
    return model


def from_chain(chain: SerialChain, *, friction: Friction | Mapping | None = None, name: str | None = None,
               parameters: Mapping | None = None, limits: Mapping | None = None) -> RobotModel:
    """The RobotModel of a :class:`~symbolic.model.chain.SerialChain` (eq. 1 from its energies).

    Parameters
    ----------
    chain : SerialChain
        Joints, bodies, gravity, base and tool.
    friction : Friction, mapping or None
        Joint friction (None: none).
    name : str, optional
        Prefix of the Function names (default ``chain.name``).
    parameters : mapping, optional
        Recorded in ``model.parameters`` (default: the chain's joint types and total mass).
    limits : mapping, optional
        Overrides of the limits the joints carry (``q_min``, ``q_max``, ``qdot_max``, ``tau_max``).

    Returns
    -------
    RobotModel
        ``kind="derived"``; ``model.chain`` is ``chain``.

    Raises
    ------
    ModelError
        ``chain`` not a SerialChain, trailing bodies without mass or inertia, ``M(q)`` not positive
        definite at a generic configuration, bad friction, limits or name.
    """
    if not isinstance(chain, SerialChain):
        raise ModelError(f"chain: expected a SerialChain, got {type(chain).__name__}")
    moving = [b.moves_something for b in chain.bodies]
    if not moving[-1]:
        i = next(k for k in range(chain.n) if not any(moving[k:]))
        raise ModelError(f"bodies[{i}]: expected mass or inertia on body {chain.bodies[i].name!r} or a later one; "
                         f"the joints from {chain.joints[i].name!r} on move no mass or inertia, so M(q) is singular")
    params = dict(parameters) if parameters is not None else {
        "joints": chain.joint_types, "mass": sum(b.mass for b in chain.bodies), "gravity": chain.gravity}
    return _build(chain, friction, chain.name if name is None else name, params, "chain", limits)


def with_tool_payload(model: RobotModel, mass: float, com: Sequence[float] = (0.0, 0.0, 0.0)) -> RobotModel:
    """The same arm with a point mass ``mass`` at ``com`` in its flange (tool) frame.

    The payload joins the last body rigidly (parallel-axis theorem) and the model is derived again
    from the chain; name, friction and limits are kept, ``parameters["tool_payload"]`` records it.

    Parameters
    ----------
    model : RobotModel
        A model built from a chain (``model.chain`` not None: every front end but
        :meth:`RobotModel.from_expressions` and :func:`paper_arm_printed`).
    mass : float
        Payload mass [kg], >= 0.
    com : sequence of 3 float
        Payload position in the flange frame [m] (for planar arms: x along the last link).

    Returns
    -------
    RobotModel
        A new model: the payload merged into the last body, the dynamics derived again.

    Raises
    ------
    ModelError
        ``model`` not a RobotModel or without a chain; bad ``mass`` or ``com``.
    """
    check_model("model", model)
    if model.chain is None:
        raise ModelError(f"model: expected a model built from a serial chain (dh_arm, planar_arm, paper_arm, from_urdf, "
                         f"a robot file), got {model.name!r} (kind {model.kind!r}) without one: a tool payload needs "
                         f"the flange frame")
    chain = model.chain.with_tool_payload(mass, com)
    params = dict(model.parameters)
    params["tool_payload"] = {"mass": float(mass), "com": tuple(float(c) for c in np.ravel(com))}
    return from_chain(chain, friction=model.friction, name=model.name, parameters=params,
                      limits=model.limits())


def puma560(*, friction: Friction | Mapping | None = None, name: str = "puma560") -> RobotModel:
    """The Puma 560 in standard DH form with the dynamic parameters of Corke's ``mdl_puma560``.

    A 6-joint reference arm for tests and benchmarks (link 1 is massless with a rotor inertia,
    as in that model).

    Parameters
    ----------
    friction : Friction, mapping or None
        Joint friction for the 6 joints (None: no friction).
    name : str
        Prefix of the Function names.

    Returns
    -------
    RobotModel
        The derived 6-joint model (gravity ``(0, 0, -9.81)`` m/s^2 in the base frame).

    Raises
    ------
    ModelError
        Bad ``friction`` (wrong type, unknown fields or not 6 joints) or ``name`` not a valid C name.
    """
    pi2 = np.pi / 2
    with warnings.catch_warnings():
        # Corke's link 1 is a pure inertia (0, 0.35, 0) about its joint axis (a lumped rotor term) and link 3's
        # moments (0.066, 0.086, 0.0125) break the triangle inequality too: the warning would fire on every
        # build of this reference arm, whose published data it is
        warnings.simplefilter("ignore", RobotModelWarning)
        links = _puma_links(pi2)
    return dh_arm(links, gravity=(0.0, 0.0, -9.81), friction=friction, name=name)


def _puma_links(pi2: float) -> list:
    return [
        DHLink(0.0, 0.0, pi2, 0.0, (0, 0, 0), (0, 0.35, 0)),
        DHLink(0.0, 0.4318, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539)),
        DHLink(0.15005, 0.0203, -pi2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125)),
        DHLink(0.4318, 0.0, pi2, 0.82, (0, 0.019, 0), (1.8e-3, 1.3e-3, 1.8e-3)),
        DHLink(0.0, 0.0, -pi2, 0.34, (0, 0, 0), (0.3e-3, 0.4e-3, 0.3e-3)),
        DHLink(0.0, 0.0, 0.0, 0.09, (0, 0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3)),  # not paper data
    ]
