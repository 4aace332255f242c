"""Symbolic serial-manipulator dynamics (CasADi SX), eq. (1) of the paper.

    M(q) qddot + C(q, qdot) qdot + G(q) + F(qdot) = tau - De                        (1)

``M`` is the Hessian of the kinetic energy in ``qdot``, ``C`` is built from the Christoffel symbols
of the first kind of ``M`` (so ``Mdot - 2C`` is skew-symmetric, Property 2, eq. 3), ``G`` is the
gradient of the potential energy.  Three families of arms:

* :func:`planar_arm` - planar n-link arms, point masses at the link ends (the paper's model,
  Section IV.A) or uniform rods;
* :func:`dh_arm` - general serial arms with revolute joints from standard Denavit-Hartenberg
  parameters, each link with mass, centre of mass and inertia tensor (Corke's convention);
* :func:`paper_arm` / :func:`paper_arm_printed` - the two-link arm of Table I, derived, and with
  the matrices exactly as printed in Section IV.A (kept only to be checked against the derivation).

Every model is a :class:`RobotModel` exposing named ``casadi.Function`` objects
``M(q)``, ``C(q, qdot)``, ``G(q)``, ``F(qdot)``, ``forward(q, qdot, tau, De) -> qddot`` and
``inverse(q, qdot, qddot, De) -> tau``.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from .errors import (ModelError, check_c_name, check_choice, check_finite, check_matrix, check_nonnegative, check_positive,
                     check_scalar, check_vector)

__all__ = [
    "Friction",
    "RobotModel",
    "DHLink",
    "planar_arm",
    "paper_arm",
    "paper_arm_printed",
    "dh_arm",
    "puma560",
    "PAPER_MASSES",
    "PAPER_LENGTHS",
    "PAPER_GRAVITY",
    "PAPER_COULOMB",
]

#: Table I: link masses [kg] and lengths [m]; Section IV.A: g = 10 m/s^2 in the arm's plane.
PAPER_MASSES = (2.0, 1.0)
PAPER_LENGTHS = (0.8, 1.0)
PAPER_GRAVITY = 10.0
#: Section IV.A: F = [0.8 sign(qdot1), 0.5 sign(qdot2)] [N m].
PAPER_COULOMB = (0.8, 0.5)

_FRICTION_MODELS = ("sign", "tanh", "none")


@dataclass(frozen=True)
class Friction:
    """Joint friction ``F(qdot) = Fc * phi(qdot) + Fv * qdot`` (element-wise).

    Attributes
    ----------
    coulomb : tuple of float
        Coulomb levels ``Fc`` per joint [N m], >= 0.
    viscous : tuple of float
        Viscous coefficients ``Fv`` per joint [N m s/rad], >= 0.
    model : {"sign", "tanh", "none"}
        ``phi = sign`` (the paper's model), ``phi = tanh(qdot / width)`` (smooth, for analysis and
        linearisation: the sign model is not differentiable at ``qdot = 0``), or no friction.
    width : float
        Velocity scale of the tanh model [rad/s], > 0.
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
        check_choice("friction.model", self.model, _FRICTION_MODELS, ModelError)
        width = check_scalar("friction.width", self.width, ModelError, "positive")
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

    Attributes
    ----------
    name : str
        Prefix of every Function name (``<name>_M``, ``<name>_forward``, ...).
    n : int
        Number of joints.
    q, qdot : casadi.SX
        The (n, 1) joint-position [rad] and joint-velocity [rad/s] symbols the expressions use.
    M_expr, C_expr, G_expr : casadi.SX
        Inertia (n, n) [kg m^2], Coriolis/centripetal matrix (n, n) [kg m^2/s], gravity (n, 1) [N m].
    friction : Friction
    kind : {"derived", "printed"}
        ``"derived"``: built from the energies (C from Christoffel symbols); ``"printed"``: entries
        typed in from a publication.
    parameters : mapping
        The physical parameters the model was built from (for reports).
    """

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

    def __post_init__(self):
        if len(self.friction.coulomb) != self.n:
            raise ModelError(
                f"friction.coulomb: expected {self.n} entries (one per joint), got {len(self.friction.coulomb)}")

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

        Returns
        -------
        casadi.Function
            ``<name>_forward(q, qdot, tau, De) -> qddot``: inputs ``q`` [rad], ``qdot`` [rad/s],
            ``tau`` [N m] and ``De`` [N m], each (n, 1); output ``qddot`` (n, 1) [rad/s^2].
        """
        tau = ca.SX.sym("tau", self.n)
        de = ca.SX.sym("De", self.n)
        rhs = tau - de - ca.mtimes(self.C_expr, self.qdot) - self.G_expr - self.F_expr
        qddot = _solve_spd(self.M_expr, rhs)
        return ca.Function(f"{self.name}_forward", [self.q, self.qdot, tau, de], [qddot],
                           ["q", "qdot", "tau", "De"], ["qddot"])

    @cached_property
    def inverse(self) -> ca.Function:
        """tau = M qddot + C qdot + G + F + De, eq. (1) solved for the torque.

        Returns
        -------
        casadi.Function
            ``<name>_inverse(q, qdot, qddot, De) -> tau``: inputs ``q`` [rad], ``qdot`` [rad/s],
            ``qddot`` [rad/s^2] and ``De`` [N m], each (n, 1); output ``tau`` (n, 1) [N m].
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

def _solve_spd(M: ca.SX, rhs: ca.SX) -> ca.SX:
    """Solve M x = rhs symbolically: closed form for n <= 2, symbolic LDL^T otherwise.

    The LDL^T factorisation (no pivoting) is valid because M is symmetric positive definite
    (Property 1); it keeps the generated code free of a generic QR.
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


def _from_energies(name, q, qdot, kinetic_M, potential, friction, parameters) -> RobotModel:
    M = _symmetrise(kinetic_M)
    C = christoffel_C(M, q, qdot)
    G = ca.gradient(potential, q)
    return RobotModel(name=name, n=q.shape[0], q=q, qdot=qdot, M_expr=M, C_expr=C, G_expr=G,
                      friction=friction, kind="derived", parameters=dict(parameters))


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
        Link masses [kg], > 0.
    lengths : sequence of float, shape (n,)
        Link lengths [m], > 0.
    gravity : sequence of float, shape (2,)
        Gravity vector in the arm's (x, y) plane [m/s^2]; ``(0, -g)`` for a vertical arm,
        ``(0, 0)`` for a horizontal one.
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

    Raises
    ------
    ModelError
        Non-positive or non-finite masses or lengths, mismatched shapes, unknown ``link``.
    """
    m = check_positive("masses", masses)
    l = check_positive("lengths", lengths)
    if m.ndim != 1 or m.size == 0:
        raise ModelError(f"masses: expected a 1-D sequence with one mass per link, got shape {m.shape}")
    if l.shape != m.shape:
        raise ModelError(f"lengths: expected shape {m.shape} like masses, got shape {l.shape}")
    g = check_vector("gravity", gravity, 2)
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
    return _from_energies(name, q, qdot, Mk, V, fr, params)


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
    check_choice("friction", friction, _FRICTION_MODELS, ModelError)
    masses = tuple(mi + p for mi in PAPER_MASSES)
    model = planar_arm(masses, PAPER_LENGTHS, gravity=(0.0, -PAPER_GRAVITY), link="point",
                       friction=Friction(PAPER_COULOMB, (0.0, 0.0), friction), name=name)
    model.parameters["payload"] = p
    return model


def paper_arm_printed(payload: float = 0.0, *, friction: str = "sign", name: str = "paper_arm_printed") -> RobotModel:
    """The two-link arm with M, C and G typed in exactly as printed in Section IV.A.

    Kept only to be compared with :func:`paper_arm` (``symbolic.properties``); note the printed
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

@dataclass(frozen=True)
class DHLink:
    """One revolute link in standard Denavit-Hartenberg form (Corke's Robotics Toolbox convention).

    The link transform is ``Rz(q + offset) Tz(d) Tx(a) Rx(alpha)``.

    Attributes
    ----------
    d : float
        Link offset along the previous z axis [m].
    a : float
        Link length along the new x axis [m].
    alpha : float
        Link twist about the new x axis [rad].
    mass : float
        Link mass [kg], >= 0 (a massless link may still carry rotational inertia).
    com : tuple of 3 float
        Centre of mass in the link's own DH frame [m].
    inertia : 3x3 nested tuple
        Inertia tensor about the centre of mass, in the link's frame [kg m^2]; symmetric positive
        semidefinite.
    offset : float
        Joint-angle offset [rad].
    """

    d: float
    a: float
    alpha: float
    mass: float
    com: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    offset: float = 0.0

    def __post_init__(self):
        for fname in ("d", "a", "alpha", "offset"):
            v = check_finite(f"DHLink.{fname}", getattr(self, fname))
            if v.ndim != 0:
                raise ModelError(f"DHLink.{fname}: expected a scalar, got shape {v.shape}")
            object.__setattr__(self, fname, float(v))
        object.__setattr__(self, "mass", check_scalar("DHLink.mass", self.mass, ModelError, "nonnegative"))
        com = check_vector("DHLink.com", self.com, 3)
        inertia = check_finite("DHLink.inertia", self.inertia)
        if inertia.shape == (3,):
            inertia = np.diag(inertia)
        inertia = check_matrix("DHLink.inertia", inertia, (3, 3))
        if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * max(1.0, np.abs(inertia).max())):
            raise ModelError(f"DHLink.inertia: expected a symmetric 3x3 tensor, got {inertia.tolist()}")
        if np.linalg.eigvalsh(inertia).min() < -1e-12 * max(1.0, np.abs(inertia).max()):
            raise ModelError(f"DHLink.inertia: expected a positive semidefinite tensor, got {inertia.tolist()}")
        object.__setattr__(self, "com", tuple(map(float, com)))
        object.__setattr__(self, "inertia", tuple(tuple(map(float, row)) for row in inertia))


def _rot_z(th):
    c, s = ca.cos(th), ca.sin(th)
    return ca.blockcat([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _rot_x(al: float):
    c, s = np.cos(al), np.sin(al)
    # exact zeros/ones for the usual twists (0, +-pi/2, pi) keep the expressions small
    c = 0.0 if abs(c) < 1e-15 else c
    s = 0.0 if abs(s) < 1e-15 else s
    return ca.DM([[1, 0, 0], [0, c, -s], [0, s, c]])


def dh_arm(links: Sequence[DHLink], gravity: Sequence[float] = (0.0, 0.0, -9.81), *,
           friction: Friction | Mapping | None = None, name: str = "dh_arm") -> RobotModel:
    """Serial arm with revolute joints from standard DH parameters.

    Parameters
    ----------
    links : sequence of DHLink, length n
        The links from base to tool; at least one, and the last must carry mass or inertia.
    gravity : sequence of float, shape (3,)
        Gravity vector in the base frame [m/s^2].
    friction : Friction, mapping or None
        Joint friction (None: no friction).
    name : str
        Prefix of the Function names.

    Returns
    -------
    RobotModel
        ``M = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i`` (Hessian of the kinetic energy),
        C from Christoffel symbols, G = dP/dq with ``P = -sum_i m_i gravity . p_ci``.

    Raises
    ------
    ModelError
        ``links`` empty, not a sequence or holding a non-DHLink; trailing links without mass or inertia
        or an ``M(q)`` not positive definite at a generic configuration; bad ``gravity``, ``friction``
        or ``name``.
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
    moving = [lk.mass > 0 or any(any(row) for row in lk.inertia) for lk in links]
    if not moving[-1]:
        i = next(k for k in range(len(links)) if not any(moving[k:]))
        raise ModelError(f"links[{i}]: expected mass or inertia on link {i} or a later link; with zero mass and "
                         f"zero inertia on links {i}..{len(links) - 1} the joints from {i} on move no mass or "
                         f"inertia, so M(q) is singular")
    g = check_vector("gravity", gravity, 3)
    _check_name(name)
    n = len(links)
    fr = _friction_arg(friction, n)
    q = ca.SX.sym("q", n)
    qdot = ca.SX.sym("qdot", n)
    R = ca.SX.eye(3)
    p = ca.SX.zeros(3, 1)
    z_axes = []
    Mk = ca.SX.zeros(n, n)
    V = ca.SX(0)
    for i, lk in enumerate(links):
        z_axes.append(R[:, 2])
        Rz = _rot_z(q[i] + lk.offset)
        # origin of frame i: p + R Rz (a, 0, d)
        p = p + ca.mtimes(R, ca.mtimes(Rz, ca.vertcat(lk.a, 0, 0)) + ca.vertcat(0, 0, lk.d))
        R = ca.mtimes(ca.mtimes(R, Rz), _rot_x(lk.alpha))
        pc = p + ca.mtimes(R, ca.DM(lk.com))
        Jw = ca.horzcat(*[z_axes[k] if k <= i else ca.SX.zeros(3, 1) for k in range(n)])
        inertia = ca.DM(lk.inertia)
        if lk.mass > 0:
            Jv = ca.jacobian(pc, q)
            Mk = Mk + lk.mass * ca.mtimes(Jv.T, Jv)
            V = V - lk.mass * ca.dot(ca.DM(g), pc)
        if float(np.abs(np.asarray(lk.inertia)).max()) > 0:
            Iw = ca.mtimes(ca.mtimes(R, inertia), R.T)
            Mk = Mk + ca.mtimes(ca.mtimes(Jw.T, Iw), Jw)
    params = {"links": tuple(links), "gravity": tuple(map(float, g))}
    model = _from_energies(name, q, qdot, Mk, V, fr, params)
    # a structurally singular M (e.g. a point mass on its own joint axis) is singular at every q, so one
    # generic configuration finds it; a regular arm is singular there only with probability 0
    q_probe = 0.1 + 0.7 * np.sqrt(np.arange(2, n + 2))
    eig = np.linalg.eigvalsh(np.array(model.M(q_probe)))
    if not eig.min() > 1e-12 * max(float(np.abs(eig).max()), 1e-300):
        raise ModelError(f"links: expected a positive definite M(q), got eigenvalues {eig.tolist()} at the generic "
                         f"configuration q = {np.round(q_probe, 4).tolist()}: some joint moves no mass or inertia")
    return model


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
    links = [
        DHLink(0.0, 0.0, pi2, 0.0, (0, 0, 0), (0, 0.35, 0)),
        DHLink(0.0, 0.4318, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539)),
        DHLink(0.15005, 0.0203, -pi2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125)),
        DHLink(0.4318, 0.0, pi2, 0.82, (0, 0.019, 0), (1.8e-3, 1.3e-3, 1.8e-3)),
        DHLink(0.0, 0.0, -pi2, 0.34, (0, 0, 0), (0.3e-3, 0.4e-3, 0.3e-3)),
        DHLink(0.0, 0.0, 0.0, 0.09, (0, 0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3)),
    ]
    return dh_arm(links, gravity=(0.0, 0.0, -9.81), friction=friction, name=name)
