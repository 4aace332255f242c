"""Is the plant's RK4 sub-step inside its stability region?  The stiffness of eq. (1), and ``n_sub``.

The simulated plant advances each sample ``Ts`` by ``n_sub`` classic RK4 sub-steps of
``h = Ts / n_sub`` with the torque held.  RK4 applied to ``x' = lambda x`` multiplies by
``R(h lambda)``, ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``; a decaying mode (``Re lambda < 0``)
is integrated stably only where ``|R(h lambda)| <= 1`` (on the negative real axis up to
``h |lambda| = 2.785``).  The fast modes of an arm are its damped ones: viscous joint damping (and
the slope of a smooth friction model) through the inverse inertia, ``-M(q)^-1 D``; a light wrist
or gripper link with a large damping coefficient makes them fast.

:func:`plant_modes` linearises the plant's forward dynamics (its own ``forward`` Function, exact
CasADi Jacobians) about rest at seeded sample poses within the joint limits, and at a slow motion
from there; :func:`rk4_check` tells whether a given ``n_sub`` keeps every decaying mode inside
the region with a margin, and :func:`auto_n_sub` picks the smallest ``n_sub`` that does.  Modes
with ``Re lambda >= 0`` (gravity's unstable equilibria, rigid-body modes) are not a stability
question of the integrator (the controller stabilises them); for them the check asks
``h |lambda| <= ACCURACY_LIMIT``.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from symbolic.errors import ConfigError, check_int, check_model, check_scalar

__all__ = ["RK4_REAL_LIMIT", "MARGIN", "ACCURACY_LIMIT", "MAX_N_SUB", "SAMPLES", "rk4_factor", "plant_modes",
           "PlantModes", "RK4Check", "rk4_check", "auto_n_sub"]

#: RK4's stability limit on the negative real axis: ``|R(-x)| = 1`` at ``x = 2.7852935634``.
RK4_REAL_LIMIT = 2.785293563405282
#: The sub-step keeps every decaying mode inside ``MARGIN`` times the region (``h lambda / MARGIN``
#: inside it): 0.8 leaves 20 % for modes between the sampled poses and for payload changes.
MARGIN = 0.8
#: Largest ``h |lambda|`` accepted for a mode that does not decay (accuracy, not stability).
ACCURACY_LIMIT = 1.0
#: Largest ``n_sub`` :func:`auto_n_sub` proposes (a plant that needs more is refused: too stiff to
#: simulate this way, say so instead of running for hours).
MAX_N_SUB = 1000
#: Sample poses (seeded, uniform within the joint limits, or within [-pi, pi] where a joint has none).
SAMPLES = 32


def rk4_factor(z) -> np.ndarray:
    """``|R(z)|`` of classic RK4: one step's amplification of the mode ``x' = lambda x``, ``z = h lambda``.

    Parameters
    ----------
    z : complex or array_like of complex
        ``h lambda``: step [s] times eigenvalue [1/s].

    Returns
    -------
    numpy.ndarray
        ``|1 + z + z^2/2 + z^3/6 + z^4/24|`` per entry (stable where <= 1).
    """
    z = np.asarray(z, dtype=complex)
    return np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)


@dataclass(frozen=True)
class PlantModes:
    """The linearised plant's eigenvalues at the sampled states.

    Attributes
    ----------
    eigenvalues : numpy.ndarray, complex, shape (S, 2 n)
        ``eig(d[qdot; qddot]/d[q; qdot])`` at each sampled state [1/s].
    q : numpy.ndarray, shape (S, n)
        The sampled poses [rad or m].
    qdot : numpy.ndarray, shape (S, n)
        The sampled velocities (0 for the first half: rest).
    """

    eigenvalues: np.ndarray
    q: np.ndarray
    qdot: np.ndarray

    @property
    def fastest_decay(self) -> float:
        """Largest ``|lambda|`` of a decaying mode (``Re lambda < 0``) [1/s]; 0 if there is none."""
        lam = self.eigenvalues[self.eigenvalues.real < 0]
        return float(np.max(np.abs(lam))) if lam.size else 0.0


def _poses(model, samples: int, rng) -> np.ndarray:
    lo, hi = model.joint_box()
    mid = (lo + hi) / 2
    return np.vstack([mid, lo + (hi - lo) * rng.random((samples - 1, model.n))])


def plant_modes(model, *, samples: int = SAMPLES, seed: int = 0) -> PlantModes:
    """Eigenvalues of the plant (eq. 1) linearised about sampled states.

    Half of the states are at rest (``qdot = 0``, the torque that holds the pose, where a smooth
    friction model has its steepest slope); the other half move slowly (``|qdot| ~ 0.5 rad/s``, so
    the velocity-dependent Coriolis terms enter).

    Parameters
    ----------
    model : RobotModel
        The plant (its ``forward`` and ``inverse`` Functions).
    samples : int
        Number of poses, at least 1 (the first is the middle of the joint ranges).
    seed : int
        Seed of the pose and velocity draws.

    Returns
    -------
    PlantModes
        The eigenvalues [1/s] at each sampled state, with the poses and velocities.

    Raises
    ------
    ModelError
        ``model`` is not a RobotModel.
    ConfigError
        ``samples`` < 1.
    """
    model = check_model("model", model)
    samples = check_int("samples", samples, 1, ConfigError)
    rng = np.random.default_rng(seed)
    q = _poses(model, samples, rng)
    qd = np.vstack([np.zeros((samples, model.n)), 0.5 * rng.standard_normal((samples, model.n))])
    q = np.vstack([q, q])
    x = ca.SX.sym("x", 2 * model.n)
    tau = ca.SX.sym("tau", model.n)
    n = model.n
    acc = model.forward(x[:n], x[n:], tau, ca.SX.zeros(n))
    jac = ca.Function("plant_modes_jac", [x, tau], [ca.jacobian(ca.vertcat(x[n:], acc), x)])
    eigs = []
    for qi, qdi in zip(q, qd):
        hold = np.asarray(model.inverse(qi, qdi, np.zeros(n), np.zeros(n))).ravel()  # qddot = 0 there
        A = np.asarray(jac(np.concatenate([qi, qdi]), hold))
        eigs.append(np.linalg.eigvals(A))
    return PlantModes(np.array(eigs), q, qd)


@dataclass(frozen=True)
class RK4Check:
    """Whether ``n_sub`` RK4 sub-steps per sample keep the plant's modes where RK4 is stable.

    Attributes
    ----------
    ok : bool
        Every decaying mode has ``|R(h lambda / MARGIN)| <= 1`` and every other ``h |lambda| <=
        ACCURACY_LIMIT``.
    Ts, n_sub : float, int
        The sample time [s] and sub-steps checked.
    needed : int or None
        The smallest sub-step count that passes (:func:`auto_n_sub`); None above ``MAX_N_SUB``.
    fastest_decay : float
        Largest ``|lambda|`` of a decaying mode [1/s].
    worst_factor : float
        Largest ``|R(h lambda)|`` over the decaying modes at this ``n_sub`` (> 1: that mode grows).
    """

    ok: bool
    Ts: float
    n_sub: int
    needed: int | None
    fastest_decay: float
    worst_factor: float

    def message(self) -> str:
        """One line for the user."""
        h = self.Ts / self.n_sub
        head = (f"plant RK4 sub-step h = Ts / n_sub = {self.Ts:g} / {self.n_sub} = {h:.3g} s; fastest decaying "
                f"plant mode |lambda| = {self.fastest_decay:.4g} 1/s (h |lambda| = {h * self.fastest_decay:.3g}, "
                f"RK4 is stable up to {RK4_REAL_LIMIT:.3f} on the real axis)")
        if self.ok:
            return head + f": inside the stability region with a {1 - MARGIN:.0%} margin"
        fix = f"n_sub >= {self.needed}" if self.needed is not None else f"more than {MAX_N_SUB} sub-steps"
        return head + f": OUTSIDE it (|R(h lambda)| up to {self.worst_factor:.3g} per sub-step); use {fix}"


def _passes(lam: np.ndarray, h: float) -> bool:
    decay = lam[lam.real < 0]
    other = lam[lam.real >= 0]
    return bool(np.all(rk4_factor(h * decay / MARGIN) <= 1.0 + 1e-12)
                and np.all(h * np.abs(other) <= ACCURACY_LIMIT))


def _needed(lam: np.ndarray, Ts: float) -> int | None:
    for n in range(1, MAX_N_SUB + 1):
        if _passes(lam, Ts / n):
            return n
    return None


def rk4_check(model, Ts: float, n_sub: int, *, modes: PlantModes | None = None) -> RK4Check:
    """Check the plant's RK4 sub-step ``Ts / n_sub`` against its stability region.

    Parameters
    ----------
    model : RobotModel
        The plant.
    Ts : float
        Sample time [s], > 0.
    n_sub : int
        RK4 sub-steps per sample, >= 1.
    modes : PlantModes, optional
        Precomputed :func:`plant_modes` of ``model`` (default: computed).

    Returns
    -------
    RK4Check
        Whether the sub-step passes (``ok``), the smallest ``n_sub`` that does (``needed``), the fastest mode.

    Raises
    ------
    ConfigError
        ``Ts`` not a positive finite number, ``n_sub`` < 1.
    """
    Ts = check_scalar("Ts", Ts, ConfigError, "positive")
    n_sub = check_int("n_sub", n_sub, 1, ConfigError)
    modes = plant_modes(model) if modes is None else modes
    lam = modes.eigenvalues.ravel()
    h = Ts / n_sub
    decay = lam[lam.real < 0]
    worst = float(np.max(rk4_factor(h * decay))) if decay.size else 0.0
    return RK4Check(ok=_passes(lam, h), Ts=Ts, n_sub=n_sub, needed=_needed(lam, Ts),
                    fastest_decay=modes.fastest_decay, worst_factor=worst)


def auto_n_sub(model, Ts: float, *, modes: PlantModes | None = None) -> int:
    """The smallest ``n_sub`` that keeps the plant's modes inside RK4's region with the margin.

    Parameters
    ----------
    model : RobotModel
        The plant.
    Ts : float
        Sample time [s], > 0.
    modes : PlantModes, optional
        Precomputed :func:`plant_modes` of ``model`` (default: computed).

    Raises
    ------
    ConfigError
        No ``n_sub`` up to :data:`MAX_N_SUB` does (the message gives the fastest mode).
    """
    check = rk4_check(model, Ts, 1, modes=modes)
    if check.needed is None:
        raise ConfigError(f"n_sub: the plant {model.name!r} has a decaying mode of |lambda| = "
                          f"{check.fastest_decay:.4g} 1/s; at Ts = {Ts:g} s more than {MAX_N_SUB} RK4 sub-steps "
                          "would be needed (lower Ts or the damping)")
    return check.needed
