"""Recursive Newton-Euler dynamics over a :class:`~symbolic.model.chain.SerialChain`, in CasADi SX.

The matrix form of eq. (1), ``M(q) qddot + C(q, qdot) qdot + G(q) + F(qdot) = tau``, inlines
``M`` (n^2 entries) and the Christoffel ``C`` (n^2 entries, each a sum over n derivatives): for six
joints its generated C grows to hundreds of kilobytes.  The recursions here compute the *products*
a controller or a plant needs without forming either matrix, in O(n) operations:

* :func:`rnea` - the inverse dynamics ``M qddot + C(q, qdot) qdot + G`` (Featherstone's RNEA);
* :func:`rnea_cv` - ``C(q, v) w`` with two distinct velocities, the Christoffel ``C`` of
  :func:`symbolic.model.robot.christoffel_C` (so ``Mdot - 2C`` stays skew-symmetric, Property 2, eq. 3);
* :func:`rnea_mcg` - ``M(q) a + C(q, v) w + G(q)`` in one pass (what the FNN-SMC law (17) and the
  computed-torque law need);
* :func:`gravity_expr`, :func:`mass_times`, :func:`kinetic_energy` - ``G(q)``, ``M(q) a`` and
  ``1/2 v^T M(q) v`` (the first term of the Lyapunov function (23));
* :func:`mass_matrix_expr` - ``M(q)`` on the composite-rigid-body principle (only the lower
  triangle is computed), and :func:`forward_dynamics_expr` - ``qddot = M^-1 (tau - C qdot - G - ...)``
  by that ``M`` and an ``L D L^T`` solve (valid by Property 1), or by the articulated-body
  algorithm (``method="aba"``).

Two velocities.  The Christoffel ``C(q, v) w = sum_jk Gamma_ijk v_k w_j`` is symmetric in
``(v, w)`` (``Gamma_ijk = Gamma_ikj``), and ``C(q, x) x = h(q, x)`` is the velocity product of the
RNEA with zero acceleration and gravity.  A symmetric bilinear form is fixed by its quadratic
form (polarisation), so ``C(q, v) w`` is the RNEA with every quadratic term ``b(x) = l1(x) x l2(x)``
replaced by ``1/2 (l1(v) x l2(w) + l1(w) x l2(v))``: the spatial velocities ``V_i(v)``, ``V_i(w)``
are propagated side by side, the bias accelerations are ``1/2 (V_i(v) x S_i w_i + V_i(w) x S_i v_i)``
and the bias forces ``1/2 (V_i(v) x* I_i V_i(w) + V_i(w) x* I_i V_i(v))``.  With ``v = w`` it is
the ordinary RNEA term (which is computed then, at half the cost).

Conventions (the chain's own, :mod:`symbolic.model.chain`): body ``i``'s frame is
``T_i = T_{i-1} origin_i motion_i(q_i)`` with ``T_0 = base``; spatial motion vectors
``[omega; v_O]`` and forces ``[n_O; f]`` are in body coordinates; the joint's motion subspace is
``S_i = [axis; 0]`` (revolute) or ``[0; axis]`` (prismatic); gravity is ``chain.gravity`` in the
world frame (the base transform's parent), entered as the base acceleration ``-base_R^T g``; an
armature ``J_m G^2`` adds ``armature_i a_i`` to joint i (the diagonal of ``M``, as
:func:`symbolic.model.chain.chain_energies` models it).  Friction ``F(qdot)`` is not part of a chain: add
the model's ``F`` (``RobotModel.F``).

Sharing.  Every function builds a :class:`ChainDynamics` of ``(chain, q)``; build one yourself and
call its methods to share the joint rotations (one ``cos``/``sin`` per revolute joint) between
several products of the same step.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from symbolic.model.chain import MODEL_BOUND, SerialChain
from symbolic.errors import ConfigError, ModelError, check_bounded, check_choice, check_instance, check_vector

__all__ = [
    "NOMINAL_FORMS",
    "RNEA_MIN_JOINTS",
    "resolve_nominal",
    "FORWARD_METHODS",
    "ChainDynamics",
    "rnea",
    "rnea_cv",
    "rnea_mcg",
    "gravity_expr",
    "mass_times",
    "kinetic_energy",
    "mass_matrix_expr",
    "forward_dynamics_expr",
    "solve_ldl",
    "inverse_dynamics_function",
    "forward_dynamics_function",
]

#: Methods of :func:`forward_dynamics_expr`: composite-rigid-body M + LDL^T solve, or articulated-body.
FORWARD_METHODS = ("crba", "aba")


# ---------------------------------------------------------------------------------------------
# 3-vector helpers on SX columns (CasADi folds the products with 0 and 1 away)

def _nmv(A: np.ndarray, x) -> ca.SX:
    """A (numeric 3x3) @ x (SX 3-vector), skipping zero coefficients and unit factors."""
    out = []
    for r in range(3):
        acc = ca.SX(0)
        for c in range(3):
            a = float(A[r, c])
            if a == 0.0:
                continue
            acc = acc + (x[c] if a == 1.0 else (-x[c] if a == -1.0 else a * x[c]))
        out.append(acc)
    return ca.vertcat(*out)


def _cross(a, b) -> ca.SX:
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b) -> ca.SX:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _vec3(values) -> ca.SX:
    return ca.SX(ca.DM([float(v) for v in values]))


def _zero3() -> ca.SX:
    return ca.SX.zeros(3, 1)


def _skew(c: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])


# spatial vectors are pairs (angular, linear) of SX 3-vectors

def _crm(v, m):
    """Spatial motion cross product ``v x m``."""
    return _cross(v[0], m[0]), _cross(v[0], m[1]) + _cross(v[1], m[0])


def _crf(v, f):
    """Spatial force cross product ``v x* f``."""
    return _cross(v[0], f[0]) + _cross(v[1], f[1]), _cross(v[0], f[1])


def _sadd(*vs):
    ang = vs[0][0]
    lin = vs[0][1]
    for v in vs[1:]:
        ang = ang + v[0]
        lin = lin + v[1]
    return ang, lin


def _sscale(k: float, v):
    return k * v[0], k * v[1]


@dataclass(frozen=True)
class _Link:
    """The numbers of one joint/body pair, precomputed for the recursions."""

    revolute: bool
    k: np.ndarray          # unit axis (joint and body frame)
    P: np.ndarray          # k k^T
    Q: np.ndarray          # E - k k^T
    K: np.ndarray          # [k]x
    OR: np.ndarray         # origin rotation (parent body frame -> joint frame)
    Op: np.ndarray         # origin translation
    mass: float
    h: np.ndarray          # first moment m c (body frame)
    Io: np.ndarray         # rotational inertia about the body origin
    armature: float
    has_inertia: bool


def _links(chain: SerialChain) -> tuple:
    out = []
    for joint, body in zip(chain.joints, chain.bodies):
        k = np.asarray(joint.axis, float)
        c = np.asarray(body.com, float)
        m = float(body.mass)
        Io = np.asarray(body.inertia, float) + m * (float(c @ c) * np.eye(3) - np.outer(c, c))
        P = np.outer(k, k)
        out.append(_Link(joint.type == "revolute", k, _clean(P), _clean(np.eye(3) - P), _skew(k),
                         np.asarray(joint.origin[:3, :3], float), np.asarray(joint.origin[:3, 3], float), m,
                         m * c, _clean(0.5 * (Io + Io.T)), float(joint.armature), body.moves_something))
    return tuple(out)


def _clean(A: np.ndarray) -> np.ndarray:
    A = np.array(A, float)
    A[np.abs(A) < 1e-15] = 0.0
    A[np.abs(A - 1.0) < 1e-15] = 1.0
    A[np.abs(A + 1.0) < 1e-15] = -1.0
    return A


def _gravity(gravity) -> np.ndarray:
    """A gravity override: 3 finite numbers of magnitude at most MODEL_BOUND [m/s^2] (ConfigError)."""
    return check_bounded("gravity", check_vector("gravity", gravity, 3, ConfigError), MODEL_BOUND, ConfigError, "m/s^2")


def _column(name: str, x, n: int) -> ca.SX:
    if isinstance(x, ca.MX):
        raise ConfigError(f"{name}: expected a casadi.SX (or numbers) of shape ({n}, 1), got a casadi.MX")
    try:
        v = ca.SX(x) if isinstance(x, (ca.SX, ca.DM)) else ca.SX(ca.DM(np.asarray(x, float).reshape(-1, 1)))
    except (TypeError, ValueError, NotImplementedError):
        raise ConfigError(f"{name}: expected a casadi.SX (or numbers) of shape ({n}, 1), "
                          f"got {type(x).__name__}") from None
    if v.shape == (1, n) and n > 1:
        v = v.T
    if v.shape != (n, 1):
        raise ConfigError(f"{name}: expected shape ({n}, 1) (one entry per joint), got shape {v.shape}")
    return v


class ChainDynamics:
    """The recursions of one chain at one joint position ``q`` (the module docstring).

    The joint rotations (``cos q_i``, ``sin q_i``) are built once and shared by every product
    asked of the same object, so one step's products cost one set of trigonometric calls.

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, gravity) the recursions run over.
    q : casadi.SX, shape (n, 1)
        Joint positions [rad or m].

    Raises
    ------
    ModelError
        ``chain`` is not a SerialChain.
    ConfigError
        ``q`` is not an (n, 1) column.
    """

    def __init__(self, chain: SerialChain, q):
        check_instance("chain", chain, SerialChain, exc=ModelError, what="a SerialChain")
        self.chain = chain
        self.n = chain.n
        self.q = _column("q", q, self.n)
        self._links = _links(chain)
        self._cs = []
        self._r = []
        for i, L in enumerate(self._links):
            qi = self.q[i]
            if L.revolute:
                self._cs.append((ca.cos(qi), ca.sin(qi)))
                self._r.append(_vec3(L.Op))
            else:
                self._cs.append(None)
                self._r.append(_vec3(L.Op) + _nmv(L.OR, _vec3(L.k) * qi))
        base_R = np.asarray(chain.base[:3, :3], float)
        self._g_base = base_R.T @ np.asarray(chain.gravity, float)

    # -- transforms ---------------------------------------------------------------------------
    def _rot_in(self, i: int, x) -> ca.SX:
        """Parent-frame coordinates -> body-frame coordinates of a free vector: ``E_i x``."""
        L = self._links[i]
        y = _nmv(L.OR.T, x)
        if not L.revolute:
            return y
        c, s = self._cs[i]
        # Rm^T y = P y + c Q y - s K y
        return _nmv(L.P, y) + c * _nmv(L.Q, y) - s * _nmv(L.K, y)

    def _rot_out(self, i: int, x) -> ca.SX:
        """Body-frame -> parent-frame coordinates: ``E_i^T x``."""
        L = self._links[i]
        if L.revolute:
            c, s = self._cs[i]
            x = _nmv(L.P, x) + c * _nmv(L.Q, x) + s * _nmv(L.K, x)
        return _nmv(L.OR, x)

    def _X(self, i: int, v):
        """Spatial motion transform parent -> body i: ``[E w; E (v_O + w x r)]``."""
        w, vo = v
        return self._rot_in(i, w), self._rot_in(i, vo + _cross(w, self._r[i]))

    def _Xt(self, i: int, f):
        """Spatial force transform body i -> parent: ``[E^T n + r x E^T f; E^T f]``."""
        n, fl = f
        f_p = self._rot_out(i, fl)
        return self._rot_out(i, n) + _cross(self._r[i], f_p), f_p

    def _S(self, i: int, x):
        """The joint's motion ``S_i x`` (x a scalar)."""
        L = self._links[i]
        kx = _vec3(L.k) * x
        return (kx, _zero3()) if L.revolute else (_zero3(), kx)

    def _St(self, i: int, f) -> ca.SX:
        L = self._links[i]
        return _dot(_vec3(L.k), f[0] if L.revolute else f[1])

    def _inertia(self, i: int, v):
        """Spatial inertia of body i about its origin times ``v = [w; v_O]``: ``[Io w + h x v_O; m v_O - h x w]``."""
        L = self._links[i]
        w, vo = v
        h = _vec3(L.h)
        return _nmv(L.Io, w) + _cross(h, vo), L.mass * vo - _cross(h, w)

    # -- recursions ---------------------------------------------------------------------------
    def _velocities(self, x) -> tuple:
        """Spatial body velocities ``V_i`` of the joint velocity x, and the parent's ``X_i V_p`` (None at i = 0).

        The bias acceleration ``V_i x S_i y = (X_i V_p) x S_i y`` (``S_i x_i x S_i y = 0``) is built from
        the second list, which avoids terms that cancel only numerically for a skew axis.
        """
        V, XV = [], []
        v = None
        for i in range(self.n):
            Sx = self._S(i, x[i])
            xv = None if v is None else self._X(i, v)
            v = Sx if xv is None else _sadd(xv, Sx)
            V.append(v)
            XV.append(xv)
        return V, XV

    def mcg(self, a=None, v=None, w=None, gravity=None) -> ca.SX:
        """``M(q) a + C(q, v) w + G(q)`` by one recursive Newton-Euler pass.

        Parameters
        ----------
        a : casadi.SX, shape (n, 1), optional
            Acceleration-like vector [rad/s^2] (None: zero).
        v, w : casadi.SX, shape (n, 1), optional
            The velocity of ``C`` and the vector it multiplies [rad/s]; ``w=None`` means ``w = v``
            (the ordinary RNEA velocity term), ``v=None`` drops the term.
        gravity : sequence of 3 float, optional
            Gravity in the world frame [m/s^2] (None: ``chain.gravity``; zeros drop ``G``).

        Returns
        -------
        casadi.SX, shape (n, 1)
            [N m or N].

        Raises
        ------
        ConfigError
            Wrong shapes, ``w`` without ``v``, a gravity that is not 3 numbers of magnitude <= MODEL_BOUND.
        """
        n = self.n
        a = None if a is None else _column("a", a, n)
        if v is None and w is not None:
            raise ConfigError("w: expected None when v is None (C(q, v) w needs the velocity v)")
        v = None if v is None else _column("v", v, n)
        polar = w is not None and not (isinstance(w, ca.SX) and w.shape == v.shape and ca.is_equal(w, v))
        w = (None if not polar else _column("w", w, n))
        g = self._g_base if gravity is None else np.asarray(self.chain.base[:3, :3], float).T @ _gravity(gravity)
        V, XV = self._velocities(v) if v is not None else (None, None)
        U, XU = self._velocities(w) if polar else (None, None)
        acc = (_zero3(), _vec3(-g)) if np.any(g != 0) else None
        forces = []
        for i in range(n):
            parts = []
            if acc is not None:
                parts.append(self._X(i, acc))
            if a is not None:
                parts.append(self._S(i, a[i]))
            if V is not None and i > 0:      # V_0 x S_0 y = 0
                if polar:
                    parts.append(_sscale(0.5, _sadd(_crm(XV[i], self._S(i, w[i])), _crm(XU[i], self._S(i, v[i])))))
                else:
                    parts.append(_crm(XV[i], self._S(i, v[i])))
            acc = _sadd(*parts) if parts else None
            f = self._inertia(i, acc) if acc is not None else None
            if V is not None:
                if polar:
                    b = _sscale(0.5, _sadd(_crf(V[i], self._inertia(i, U[i])), _crf(U[i], self._inertia(i, V[i]))))
                else:
                    b = _crf(V[i], self._inertia(i, V[i]))
                f = b if f is None else _sadd(f, b)
            forces.append(f if f is not None else (_zero3(), _zero3()))
        tau = [None] * n
        for i in reversed(range(n)):
            f = forces[i]
            tau[i] = self._St(i, f)
            if a is not None and self._links[i].armature > 0:
                tau[i] = tau[i] + self._links[i].armature * a[i]
            if i > 0:
                forces[i - 1] = _sadd(forces[i - 1], self._Xt(i, f))
        return ca.vertcat(*tau)

    def kinetic_energy(self, v) -> ca.SX:
        """``1/2 v^T M(q) v`` by the forward velocity pass only (bodies plus armatures).

        Parameters
        ----------
        v : casadi.SX, shape (n, 1)
            Joint velocity [rad/s or m/s].

        Returns
        -------
        casadi.SX, scalar
            [J].
        """
        v = _column("v", v, self.n)
        V, _ = self._velocities(v)
        total = ca.SX(0)
        for i, L in enumerate(self._links):
            if L.has_inertia:
                Iv = self._inertia(i, V[i])
                total = total + _dot(V[i][0], Iv[0]) + _dot(V[i][1], Iv[1])
            if L.armature > 0:
                total = total + L.armature * v[i] * v[i]
        return 0.5 * total

    def mass_matrix(self) -> ca.SX:
        """``M(q)`` on the composite-rigid-body principle, one column per joint, lower triangle only.

        Column ``j`` below the diagonal is the RNEA of ``a = e_j`` without velocity and gravity,
        evaluated only on the bodies from joint ``j`` on (the composite body of the CRBA, whose
        inertia is not formed): ``M_ij = S_i^T f_i`` for ``i >= j``.  The upper triangle is the
        same SX nodes (symmetry).  O(n^2) operations like the CRBA.

        Returns
        -------
        casadi.SX, shape (n, n)
            [kg m^2], symmetric.
        """
        n = self.n
        Mx = ca.SX.zeros(n, n)
        for j in range(n):
            acc = None
            forces = {}
            for i in range(j, n):
                acc = self._S(i, ca.SX(1.0)) if acc is None else self._X(i, acc)
                forces[i] = self._inertia(i, acc)
            for i in reversed(range(j, n)):
                f = forces[i]
                val = self._St(i, f)
                if i == j and self._links[i].armature > 0:
                    val = val + self._links[i].armature
                Mx[i, j] = val
                Mx[j, i] = val
                if i > j:
                    forces[i - 1] = _sadd(forces[i - 1], self._Xt(i, f))
        return Mx

    def forward(self, qd, tau, method: str = "crba", gravity=None) -> ca.SX:
        """``qddot`` with ``M(q) qddot + C(q, qd) qd + G(q) = tau`` (see :func:`forward_dynamics_expr`).

        Parameters
        ----------
        qd, tau : casadi.SX, shape (n, 1)
            Joint velocities and net joint torques.
        method : {"crba", "aba"}
            ``"crba"`` (mass matrix and LDL solve) or ``"aba"`` (articulated-body algorithm).
        gravity : sequence of 3 float, optional
            Gravity in the world frame [m/s^2] (None: ``chain.gravity``).

        Returns
        -------
        casadi.SX, shape (n, 1)
            Joint accelerations [rad/s^2 or m/s^2].

        Raises
        ------
        ConfigError
            Wrong shapes, unknown ``method``.
        """
        check_choice("method", method, FORWARD_METHODS, ConfigError)
        qd = _column("qd", qd, self.n)
        tau = _column("tau", tau, self.n)
        if method == "crba":
            bias = self.mcg(None, qd, None, gravity)
            return solve_ldl(self.mass_matrix(), tau - bias)
        return self._aba(qd, tau, gravity)

    def _aba(self, qd, tau, gravity) -> ca.SX:
        """Featherstone's articulated-body algorithm (spatial 6x6 articulated inertias as SX)."""
        n = self.n
        g = self._g_base if gravity is None else np.asarray(self.chain.base[:3, :3], float).T @ _gravity(gravity)
        V, XV = self._velocities(qd)
        c = []                # velocity-product accelerations
        IA = []               # articulated inertias (6x6 SX, [ang; lin] ordering)
        pA = []               # bias forces (6-vectors)
        for i in range(n):
            c.append(_crm(XV[i], self._S(i, qd[i])) if i > 0 else (_zero3(), _zero3()))
            IA.append(self._inertia_matrix(i))
            b = _crf(V[i], self._inertia(i, V[i]))
            pA.append(ca.vertcat(b[0], b[1]))
        U, D, u = [None] * n, [None] * n, [None] * n
        for i in reversed(range(n)):
            L = self._links[i]
            sel = slice(0, 3) if L.revolute else slice(3, 6)
            kk = _vec3(L.k)
            U[i] = ca.mtimes(IA[i][:, sel], kk)                     # I^A S
            D[i] = _dot(kk, U[i][sel]) + L.armature                 # S^T I^A S + armature
            u[i] = tau[i] - _dot(kk, pA[i][sel])
            if i > 0:
                Ia = IA[i] - ca.mtimes(U[i], U[i].T) / D[i]
                cvec = ca.vertcat(c[i][0], c[i][1])
                pa = pA[i] + ca.mtimes(Ia, cvec) + U[i] * (u[i] / D[i])
                XT = self._Xt_matrix(i)
                IA[i - 1] = IA[i - 1] + ca.mtimes([XT, Ia, XT.T])
                pA[i - 1] = pA[i - 1] + ca.mtimes(XT, pa)
        qdd = [None] * n
        acc = ca.vertcat(_zero3(), _vec3(-g))
        for i in range(n):
            ap = self._X(i, (acc[0:3], acc[3:6]))
            ap = ca.vertcat(ap[0], ap[1]) + ca.vertcat(c[i][0], c[i][1])
            qdd[i] = (u[i] - ca.dot(U[i], ap)) / D[i]
            Sq = self._S(i, qdd[i])
            acc = ap + ca.vertcat(Sq[0], Sq[1])
        return ca.vertcat(*qdd)

    def _inertia_matrix(self, i: int) -> ca.SX:
        L = self._links[i]
        H = _skew(L.h)
        top = np.hstack([L.Io, H])
        bot = np.hstack([-H, L.mass * np.eye(3)])
        return ca.SX(ca.DM(np.vstack([top, bot])))

    def _Xt_matrix(self, i: int) -> ca.SX:
        """The 6x6 force transform body i -> parent as SX (columns = images of the unit forces)."""
        cols = []
        for k in range(6):
            e = np.zeros(6)
            e[k] = 1.0
            f = self._Xt(i, (_vec3(e[:3]), _vec3(e[3:])))
            cols.append(ca.vertcat(f[0], f[1]))
        return ca.horzcat(*cols)


# ---------------------------------------------------------------------------------------------
# public functions

def rnea(chain: SerialChain, q, qd, qdd, gravity: Sequence[float] | None = None) -> ca.SX:
    """Inverse dynamics ``tau = M(q) qdd + C(q, qd) qd + G(q)`` (no friction) by the RNEA.

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, gravity) the recursions run over.
    q, qd, qdd : casadi.SX, shape (n, 1)
        Joint positions [rad or m], velocities [rad/s or m/s], accelerations [rad/s^2 or m/s^2].
    gravity : sequence of 3 float, optional
        Gravity in the world frame [m/s^2] (None: ``chain.gravity``; ``(0, 0, 0)`` drops ``G``).

    Returns
    -------
    casadi.SX, shape (n, 1)
        Joint torques/forces [N m or N].

    Raises
    ------
    ModelError
        ``chain`` is not a SerialChain.
    ConfigError
        Wrong shapes or gravity.
    """
    return ChainDynamics(chain, q).mcg(qdd, qd, None, gravity)


def rnea_cv(chain: SerialChain, q, v, w) -> ca.SX:
    """``C(q, v) w`` with the Christoffel ``C`` (module docstring), for distinct ``v`` and ``w``.

    ``C(q, v) w = C(q, w) v``; ``C(q, v) v`` is the velocity term of :func:`rnea`.

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, gravity) the recursions run over.
    q, v, w : casadi.SX, shape (n, 1)
        Joint positions, the velocity of ``C`` and the vector it multiplies.

    Returns
    -------
    casadi.SX, shape (n, 1)
        [N m or N].

    Raises
    ------
    ModelError
        ``chain`` is not a SerialChain.
    ConfigError
        Wrong shapes.
    """
    return ChainDynamics(chain, q).mcg(None, v, w, (0.0, 0.0, 0.0))


def rnea_mcg(chain: SerialChain, q, a=None, v=None, w=None, gravity: Sequence[float] | None = None) -> ca.SX:
    """``M(q) a + C(q, v) w + G(q)`` in one pass (:meth:`ChainDynamics.mcg`).

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, gravity) the recursions run over.
    q : casadi.SX, shape (n, 1)
        Joint positions [rad or m].
    a, v, w : casadi.SX, shape (n, 1), optional
        None drops ``a``; ``w=None`` means ``w = v``; ``v=None`` drops the ``C`` term.
    gravity : sequence of 3 float, optional
        None: ``chain.gravity``; ``(0, 0, 0)`` drops ``G``.

    Returns
    -------
    casadi.SX, shape (n, 1)
        Joint torques/forces [N m or N].

    Raises
    ------
    ModelError
        ``chain`` is not a SerialChain.
    ConfigError
        Wrong shapes, ``w`` without ``v``.
    """
    return ChainDynamics(chain, q).mcg(a, v, w, gravity)


def gravity_expr(chain: SerialChain, q) -> ca.SX:
    """``G(q) = rnea(q, 0, 0)``.

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, gravity) the recursions run over.
    q : casadi.SX, shape (n, 1)
        Joint positions [rad or m].

    Returns
    -------
    casadi.SX, shape (n, 1)
        [N m or N].
    """
    return ChainDynamics(chain, q).mcg()


def mass_times(chain: SerialChain, q, a) -> ca.SX:
    """``M(q) a`` (RNEA without velocity and gravity, armature included).

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, gravity) the recursions run over.
    q, a : casadi.SX, shape (n, 1)
        Joint positions [rad or m].
        Joint accelerations [rad/s^2 or m/s^2].

    Returns
    -------
    casadi.SX, shape (n, 1)
        Joint torques/forces [N m or N] of the inertia alone.
    """
    return ChainDynamics(chain, q).mcg(a, None, None, (0.0, 0.0, 0.0))


def kinetic_energy(chain: SerialChain, q, v) -> ca.SX:
    """``1/2 v^T M(q) v`` (:meth:`ChainDynamics.kinetic_energy`).

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, gravity) the recursions run over.
    q, v : casadi.SX, shape (n, 1)
        Joint positions [rad or m].
        Joint velocities [rad/s or m/s].

    Returns
    -------
    casadi.SX, scalar
        [J].
    """
    return ChainDynamics(chain, q).kinetic_energy(v)


def mass_matrix_expr(chain: SerialChain, q) -> ca.SX:
    """``M(q)`` by the composite-rigid-body algorithm (:meth:`ChainDynamics.mass_matrix`).

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, gravity) the recursions run over.
    q : casadi.SX, shape (n, 1)
        Joint positions [rad or m].

    Returns
    -------
    casadi.SX, shape (n, n)
        [kg m^2], ``M[j, i]`` the same nodes as ``M[i, j]``.
    """
    return ChainDynamics(chain, q).mass_matrix()


def solve_ldl(M, rhs) -> ca.SX:
    """Solve ``M x = rhs`` for a symmetric positive definite SX ``M`` by ``L D L^T`` (no pivoting).

    Valid for an inertia matrix by Property 1 (eq. 2); no square root and no generic QR.

    Parameters
    ----------
    M : casadi.SX, shape (n, n)
        Symmetric positive definite (only the lower triangle is read).
    rhs : casadi.SX, shape (n, 1)
        The right-hand side.

    Returns
    -------
    casadi.SX, shape (n, 1)
        The solution ``x = M^-1 rhs``.

    Raises
    ------
    ConfigError
        ``M`` not square or ``rhs`` of another length.
    """
    n = M.shape[0]
    if M.shape != (n, n) or rhs.shape != (n, 1):
        raise ConfigError(f"rhs: expected a square M and an ({n}, 1) right-hand side, got {M.shape} and {rhs.shape}")
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        acc = M[j, j]
        for k in range(j):
            acc = acc - L[j][k] * L[j][k] * D[k]
        D[j] = acc
        for i in range(j + 1, n):
            acc = M[i, j]
            for k in range(j):
                acc = acc - L[i][k] * L[j][k] * D[k]
            L[i][j] = acc / D[j]
    y = [None] * n
    for i in range(n):
        acc = rhs[i]
        for k in range(i):
            acc = acc - L[i][k] * y[k]
        y[i] = acc
    x = [None] * n
    for i in reversed(range(n)):
        acc = y[i] / D[i]
        for k in range(i + 1, n):
            acc = acc - L[k][i] * x[k]
        x[i] = acc
    return ca.vertcat(*x)


def forward_dynamics_expr(chain: SerialChain, q, qd, tau, *, method: str = "crba",
                          gravity: Sequence[float] | None = None) -> ca.SX:
    """``qddot`` with ``M(q) qddot + C(q, qd) qd + G(q) = tau`` (eq. 1 without friction).

    Parameters
    ----------
    chain : SerialChain
        The kinematic tree (joints, bodies, gravity) the recursions run over.
    q, qd : casadi.SX, shape (n, 1)
        Joint positions and velocities.
    tau : casadi.SX, shape (n, 1)
        The net joint torque [N m or N] (subtract friction and disturbance before: ``tau - F - De``).
    method : {"crba", "aba"}
        ``"crba"``: the RNEA bias ``C qd + G`` and ``M`` of :func:`mass_matrix_expr`, solved by
        :func:`solve_ldl`; ``"aba"``: the articulated-body algorithm.
    gravity : sequence of 3 float, optional
        None: ``chain.gravity``.

    Returns
    -------
    casadi.SX, shape (n, 1)
        [rad/s^2 or m/s^2].

    Raises
    ------
    ModelError
        ``chain`` is not a SerialChain.
    ConfigError
        Wrong shapes, unknown ``method``.
    """
    return ChainDynamics(chain, q).forward(qd, tau, method, gravity)


def _model_parts(model) -> SerialChain:
    """The chain of a RobotModel (duck-typed: this module sits below symbolic.model.robot, which may use it)."""
    if not (hasattr(model, "chain") and hasattr(model, "F_expr") and hasattr(model, "qdot")):
        raise ModelError(f"model: expected a RobotModel with a serial chain, got {type(model).__name__}")
    if not isinstance(model.chain, SerialChain):
        raise ModelError(f"model: expected a model built from a serial chain (model.chain), got {model.name!r} "
                         f"without one")
    return model.chain


def inverse_dynamics_function(model, name: str | None = None) -> ca.Function:
    """``<name>_inverse(q, qdot, qddot, De) -> tau = RNEA + F(qdot) + De``, as ``RobotModel.inverse``.

    Parameters
    ----------
    model : RobotModel
        A model with a chain (its friction is added).
    name : str, optional
        Prefix (default ``model.name``).

    Returns
    -------
    casadi.Function
        Same inputs/outputs as ``model.inverse``.

    Raises
    ------
    ModelError
        Not a RobotModel or without a chain.
    """
    chain = _model_parts(model)
    n = model.n
    q, qd, qdd, de = (ca.SX.sym(k, n) for k in ("q", "qdot", "qddot", "De"))
    F = ca.substitute(model.F_expr, model.qdot, qd)
    tau = rnea(chain, q, qd, qdd) + F + de
    return ca.Function(f"{name or model.name}_inverse", [q, qd, qdd, de], [tau], ["q", "qdot", "qddot", "De"],
                       ["tau"])


def forward_dynamics_function(model, name: str | None = None, method: str = "crba") -> ca.Function:
    """``<name>_forward(q, qdot, tau, De) -> qddot``, as ``RobotModel.forward`` but from the chain.

    Parameters
    ----------
    model : RobotModel
        A model with a chain (its friction is subtracted).
    name : str, optional
        Prefix (default ``model.name``).
    method : {"crba", "aba"}
        See :func:`forward_dynamics_expr`.

    Returns
    -------
    casadi.Function
        Same inputs/outputs as ``model.forward``.

    Raises
    ------
    ModelError
        Not a RobotModel or without a chain.
    ConfigError
        Unknown ``method``.
    """
    chain = _model_parts(model)
    n = model.n
    q, qd, tau, de = (ca.SX.sym(k, n) for k in ("q", "qdot", "tau", "De"))
    F = ca.substitute(model.F_expr, model.qdot, qd)
    qdd = forward_dynamics_expr(chain, q, qd, tau - de - F, method=method)
    return ca.Function(f"{name or model.name}_forward", [q, qd, tau, de], [qdd], ["q", "qdot", "tau", "De"],
                       ["qddot"])


#: How a model-based controller forms its nominal terms: ``"matrix"`` (the model's ``M_R``, ``C_R``
#: expressions, inlined), ``"rnea"`` (the recursions of :mod:`symbolic.model.rnea` over ``model.chain``,
#: no matrix formed) or ``"auto"`` (``"rnea"`` for a derived model with a chain and at least
#: :data:`RNEA_MIN_JOINTS` joints, else ``"matrix"``).
NOMINAL_FORMS = ("auto", "matrix", "rnea")
#: Joint count from which ``nominal="auto"`` uses the recursions: below it the matrices are as small
#: (the two-link paper arm keeps its exact expressions and byte-identical C).
RNEA_MIN_JOINTS = 3


def resolve_nominal(model, nominal: str) -> str:
    """The form ``"matrix"`` or ``"rnea"`` a controller uses for the nominal terms of ``model``.

    Parameters
    ----------
    model : RobotModel
        The nominal model (its ``chain``, ``kind`` and ``n`` decide ``"auto"``).
    nominal : {"auto", "matrix", "rnea"}
        See :data:`NOMINAL_FORMS`.

    Returns
    -------
    str
        ``"matrix"`` or ``"rnea"``.

    Raises
    ------
    ConfigError
        Unknown ``nominal``.
    ModelError
        ``nominal="rnea"`` for a model without a chain, or whose expressions are not the chain's
        (``kind`` other than ``"derived"``, e.g. the printed paper arm).
    """
    check_choice("nominal", nominal, NOMINAL_FORMS, ConfigError)
    chain = getattr(model, "chain", None)
    usable = chain is not None and getattr(model, "kind", None) == "derived"
    if nominal == "auto":
        return "rnea" if usable and model.n >= RNEA_MIN_JOINTS else "matrix"
    if nominal == "rnea" and not usable:
        why = "has no serial chain (model.chain is None)" if chain is None else f"is kind={model.kind!r}, not derived"
        raise ModelError(f"model: nominal='rnea' needs a model derived from a serial chain; {model.name!r} {why} "
                         f"(use nominal='matrix')")
    return nominal
