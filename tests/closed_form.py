"""One hand-written closed form of the paper's two-link arm (Table I, Section IV.A), in NumPy.

Tests import it (``from closed_form import paper_M, paper_C, paper_G, paper_MCG``; pytest puts
``tests/`` on ``sys.path``) as an oracle that shares no code with ``symbolic.model.robot``.  Every number
comes from :mod:`symbolic.paper_data`.

The arm (eq. 1): point masses ``m_i`` at the far ends of links of length ``l_i``, relative joint
angles, ``q1`` from the horizontal x axis, gravity ``g`` along -y in the arm's plane:

    M11 = (m1 + m2) l1^2 + m2 l2^2 + 2 m2 l1 l2 cos q2,   M12 = M21 = m2 l2^2 + m2 l1 l2 cos q2,
    M22 = m2 l2^2,
    C   = h [[-qdot2, -(qdot1 + qdot2)], [qdot1, 0]]   with  h = m2 l1 l2 sin q2  (Christoffel form),
    G1  = (m1 + m2) l1 g cos q1 + m2 l2 g cos(q1 + q2),   G2 = m2 l2 g cos(q1 + q2),
    F   = Fc * sign(qdot).

Note the printed G1 of Section IV.A has ``cos q2`` where this (the derivation) has ``cos q1``.
"""
from __future__ import annotations

import numpy as np

from symbolic import paper_data

__all__ = ["paper_parameters", "paper_M", "paper_C", "paper_G", "paper_F", "paper_MCG", "paper_inverse"]


def paper_parameters(payload: float = 0.0):
    """(m1, m2, l1, l2, g) of Table I with ``payload`` [kg] added to each link mass."""
    m1, m2 = (m + payload for m in paper_data.MASSES)
    l1, l2 = paper_data.LENGTHS
    return m1, m2, l1, l2, paper_data.GRAVITY


def paper_M(q, payload: float = 0.0) -> np.ndarray:
    """Inertia matrix M(q), shape (2, 2) [kg m^2]."""
    m1, m2, l1, l2, _ = paper_parameters(payload)
    c2 = np.cos(q[1])
    return np.array([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m2 * l2**2 + m2 * l1 * l2 * c2],
                     [m2 * l2**2 + m2 * l1 * l2 * c2, m2 * l2**2]])


def paper_C(q, qdot, payload: float = 0.0) -> np.ndarray:
    """Coriolis/centripetal matrix C(q, qdot) from Christoffel symbols, shape (2, 2) [kg m^2/s]."""
    _, m2, l1, l2, _ = paper_parameters(payload)
    h = m2 * l1 * l2 * np.sin(q[1])
    return np.array([[-h * qdot[1], -h * (qdot[0] + qdot[1])], [h * qdot[0], 0.0]])


def paper_G(q, payload: float = 0.0) -> np.ndarray:
    """Gravity vector G(q), shape (2,) [N m]."""
    m1, m2, l1, l2, g = paper_parameters(payload)
    return np.array([(m1 + m2) * l1 * g * np.cos(q[0]) + m2 * l2 * g * np.cos(q[0] + q[1]),
                     m2 * l2 * g * np.cos(q[0] + q[1])])


def paper_F(qdot) -> np.ndarray:
    """Coulomb friction of Section IV.A, shape (2,) [N m]."""
    return np.asarray(paper_data.COULOMB) * np.sign(np.asarray(qdot, dtype=float))


def paper_MCG(q, qdot, payload: float = 0.0):
    """(M, C, G) of eq. (1) at (q, qdot)."""
    return paper_M(q, payload), paper_C(q, qdot, payload), paper_G(q, payload)


def paper_inverse(q, qdot, qddot, payload: float = 0.0, *, friction: bool = True, De=None) -> np.ndarray:
    """tau = M qddot + C qdot + G (+ F) (+ De), eq. (1) solved for the torque, shape (2,) [N m]."""
    M, C, G = paper_MCG(q, qdot, payload)
    tau = M @ np.asarray(qddot, float) + C @ np.asarray(qdot, float) + G
    if friction:
        tau = tau + paper_F(qdot)
    if De is not None:
        tau = tau + np.asarray(De, float)
    return tau
