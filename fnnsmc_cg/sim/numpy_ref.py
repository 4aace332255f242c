"""A plain NumPy reference of the paper arm, the PID and the FNN-SMC, and of the sampled loop.

Written from the paper (Section IV.A, Section III) and the shared conventions, independently of
the symbolic code (it imports nothing from ``symbolic`` but the error class and the paper's
numbers, :mod:`symbolic.paper_data`), so that the symbolic / compiled path can be cross-checked
against it.  Which controller kind has which twin is a fact of its registry entry
(``numpy=`` of :data:`fnnsmc_cg.presets.CONTROLLERS`: :func:`pid_twin`, :func:`fnnsmc_twin`);
:func:`numpy_controller` looks it up there.

* :class:`PaperArmNumpy` - the hand-written closed forms of Section IV.A, with the corrected
  ``G1 = (m1 + m2) l1 g cos(q1) + m2 l2 g cos(q1 + q2)`` (the printed ``cos(q2)`` is a misprint);
* :class:`PIDNumpy` - ``tau = Kp e + Ki z + Kd edot``, ``z_{k+1} = z_k + Ts e_k``;
* :class:`FNNSMCNumpy` - the FNN-SMC of eqs. (6)-(9), (12)-(13), (17), (20), (22) with the
  conventions of the shared spec (corrected robust-term sign, shape-corrected adaptive law,
  forward-Euler updates followed by projection);
* :func:`simulate_loop` - the sampled loop (ZOH, ``n_sub`` RK4 sub-steps, ``De`` at the stage
  times), the same convention as :mod:`symbolic.control.closed_loop`.

Run-time parameters: each controller has ``param_names`` and ``p0`` (its own layout, written from
the shared spec; a test checks it against the symbolic step's) and ``step(..., state, params=None)``
(default: the current parameters, initially ``p0``).  Nothing here raises on a diverging run: the
arithmetic runs under ``np.errstate(all="ignore")`` and non-finite values propagate for the caller
to detect.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from symbolic import paper_data
from symbolic.errors import ConfigError

__all__ = [
    "PaperArmNumpy",
    "PIDNumpy",
    "FNNSMCNumpy",
    "NUMPY_KINDS",
    "pid_twin",
    "fnnsmc_twin",
    "LoopRecord",
    "simulate_loop",
]



# ---------------------------------------------------------------------------------------------
# plant

@dataclass(frozen=True)
class PaperArmNumpy:
    """The two-link arm of Section IV.A as closed forms (q1 from the horizontal, q2 relative).

    Attributes
    ----------
    m1, m2 : float
        Link (point) masses [kg], including any payload.
    l1, l2 : float
        Link lengths [m].
    g : float
        Gravity [m/s^2] in the arm's plane.
    coulomb, viscous : tuple of 2 float
        ``F_i = coulomb_i phi(qdot_i) + viscous_i qdot_i`` [N m], [N m s/rad].
    friction_model : {"sign", "tanh", "none"}
        ``phi = sign``, ``tanh(qdot / width)`` or no friction at all.
    width : float
        [rad/s] of the tanh model.
    """

    m1: float = paper_data.MASSES[0]
    m2: float = paper_data.MASSES[1]
    l1: float = paper_data.LENGTHS[0]
    l2: float = paper_data.LENGTHS[1]
    g: float = paper_data.GRAVITY
    coulomb: tuple = paper_data.COULOMB
    viscous: tuple = (0.0, 0.0)
    friction_model: str = "sign"
    width: float = 0.01

    n = 2

    @classmethod
    def from_scenario(cls, scenario) -> "PaperArmNumpy":
        """Table I masses plus the scenario's payload on each link, the scenario's friction.

        Parameters
        ----------
        scenario : fnnsmc_cg.scenarios.Scenario
            Supplies ``payload`` [kg] (added to both link masses), ``coulomb`` [N m], ``viscous``
            [N m s/rad] and ``friction_model``.

        Returns
        -------
        PaperArmNumpy
            The arm with ``m1 = 2 + payload``, ``m2 = 1 + payload`` [kg] and Table I lengths.
        """
        m1, m2 = paper_data.MASSES
        return cls(m1=m1 + scenario.payload, m2=m2 + scenario.payload, coulomb=tuple(scenario.coulomb),
                   viscous=tuple(scenario.viscous), friction_model=scenario.friction_model)

    def M(self, q) -> np.ndarray:
        """Inertia matrix ``M(q)`` of eq. (1), the closed form of Section IV.A.

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint positions [rad].

        Returns
        -------
        numpy.ndarray, shape (2, 2)
            Symmetric positive-definite ``M(q)`` [kg m^2].
        """
        m1, m2, l1, l2 = self.m1, self.m2, self.l1, self.l2
        c2 = np.cos(q[1])
        m12 = m2 * l2 ** 2 + m2 * l1 * l2 * c2
        return np.array([[(m1 + m2) * l1 ** 2 + m2 * l2 ** 2 + 2 * m2 * l1 * l2 * c2, m12],
                         [m12, m2 * l2 ** 2]])

    def C(self, q, qdot) -> np.ndarray:
        """Coriolis/centripetal matrix ``C(q, qdot)`` of eq. (1), the closed form of Section IV.A.

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint positions [rad].
        qdot : array_like, shape (2,)
            Joint velocities [rad/s].

        Returns
        -------
        numpy.ndarray, shape (2, 2)
            ``C(q, qdot)`` [kg m^2/s]; ``C qdot`` is the Coriolis/centripetal torque [N m].
        """
        h = self.m2 * self.l1 * self.l2 * np.sin(q[1])
        return np.array([[-h * qdot[1], -h * (qdot[0] + qdot[1])], [h * qdot[0], 0.0]])

    def G(self, q) -> np.ndarray:
        """Gravity torque ``G(q)`` of eq. (1), with the corrected ``cos(q1)`` in ``G1`` (Section IV.A).

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint positions [rad] (q1 from the horizontal, q2 relative to link 1).

        Returns
        -------
        numpy.ndarray, shape (2,)
            ``[(m1 + m2) l1 g cos(q1) + m2 l2 g cos(q1 + q2), m2 l2 g cos(q1 + q2)]`` [N m].
        """
        m1, m2, l1, l2, g = self.m1, self.m2, self.l1, self.l2, self.g
        c12 = np.cos(q[0] + q[1])
        return np.array([(m1 + m2) * l1 * g * np.cos(q[0]) + m2 * l2 * g * c12, m2 * l2 * g * c12])

    def F(self, qdot) -> np.ndarray:
        """Friction torque ``F(qdot)`` of eq. (1): ``coulomb_i phi(qdot_i) + viscous_i qdot_i``.

        Parameters
        ----------
        qdot : array_like, shape (2,)
            Joint velocities [rad/s].

        Returns
        -------
        numpy.ndarray, shape (2,)
            Friction torque [N m] (zeros for ``friction_model == "none"``; ``phi`` is ``sign`` or
            ``tanh(qdot / width)``).
        """
        qdot = np.asarray(qdot, dtype=float)
        if self.friction_model == "none":
            return np.zeros(2)
        phi = np.sign(qdot) if self.friction_model == "sign" else np.tanh(qdot / self.width)
        return np.asarray(self.coulomb) * phi + np.asarray(self.viscous) * qdot

    def forward(self, q, qdot, tau, De) -> np.ndarray:
        """``qddot = M^-1 (tau - De - C qdot - G - F)`` (eq. 1), by the explicit 2x2 inverse.

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint positions [rad].
        qdot : array_like, shape (2,)
            Joint velocities [rad/s].
        tau : array_like, shape (2,)
            Joint torques [N m].
        De : array_like, shape (2,)
            Input disturbance [N m] (subtracted from ``tau``, eq. (1)).

        Returns
        -------
        numpy.ndarray, shape (2,)
            Joint accelerations ``qddot`` [rad/s^2].
        """
        M = self.M(q)
        rhs = np.asarray(tau) - np.asarray(De) - self.C(q, qdot) @ np.asarray(qdot) - self.G(q) - self.F(qdot)
        det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
        return np.array([M[1, 1] * rhs[0] - M[0, 1] * rhs[1], M[0, 0] * rhs[1] - M[1, 0] * rhs[0]]) / det


# ---------------------------------------------------------------------------------------------
# controllers

class _ParamLayout:
    """Named run-time parameters: ``(attribute, value, scalar)`` groups unpacked from a flat vector."""

    def _layout(self, groups):
        names, self._slices, o = [], [], 0
        for attr, value, scalar in groups:
            k = 1 if scalar else int(np.size(value))
            names += [attr] if scalar else [f"{attr}[{i}]" for i in range(k)]
            self._slices.append((attr, slice(o, o + k), scalar))
            o += k
        self.param_names = tuple(names)
        self.p0 = np.concatenate([np.atleast_1d(np.asarray(v, float)) for _, v, _ in groups])
        self._p_cur = self.p0.copy()
        self._apply(self.p0)

    def _apply(self, p):
        for attr, sl, scalar in self._slices:
            setattr(self, attr, float(p[sl][0]) if scalar else p[sl].copy())

    def use_params(self, params) -> None:
        """Make ``params`` (by ``param_names``) the current run-time parameters.

        Parameters
        ----------
        params : array_like, shape (n_params,)

        Raises
        ------
        ConfigError
            Wrong shape.
        """
        p = np.asarray(params, dtype=float).ravel()
        if p.shape != self.p0.shape:
            raise ConfigError(f"params: expected shape {self.p0.shape} ({', '.join(self.param_names)}), "
                              f"got shape {np.shape(params)}")
        if not np.array_equal(p, self._p_cur, equal_nan=True):
            self._p_cur = p.copy()
            self._apply(p)

    @staticmethod
    def _safety_groups(n, limits, int_name):
        lim = {"tau_max": np.inf, "dtau_max": np.inf, "e_max": np.inf, int_name: np.inf} | dict(limits or {})
        return [(k, np.broadcast_to(np.asarray(lim[k], float), (n,)).copy(), False)
                for k in ("tau_max", "dtau_max", "e_max", int_name)]

    def _safety(self, raw, tau_prev, e):
        """The safety layer of the shared spec: rate limit about ``tau_prev``, then saturation; NaN kept.

        Returns ``(tau, sat, glitch, pause)``: ``sat`` 1.0 where ``tau != raw``, ``glitch`` some
        ``|e_i| > e_max_i``, ``pause`` glitch or any saturated joint."""
        step = self.dtau_max * self.Ts
        lo, hi = tau_prev - step, tau_prev + step
        t1 = np.where(raw > hi, hi, np.where(raw < lo, lo, raw))
        tau = np.where(t1 > self.tau_max, self.tau_max, np.where(t1 < -self.tau_max, -self.tau_max, t1))
        sat = (tau != raw).astype(float)
        glitch = bool(np.any(~(np.abs(e) <= self.e_max)))      # NaN counts as implausible
        return tau, sat, glitch, glitch or bool(np.any(sat))


class PIDNumpy(_ParamLayout):
    """PID of Section IV.A: ``tau = Kp e + Ki z + Kd edot``, ``e = q_des - q`` (12), with the safety layer.

    ``z`` (the integral of ``e``) is the state, forward Euler ``z_{k+1} = z_k + Ts e_k`` clipped to
    ``|z_i| <= int_e_max_i`` and held on a paused sample; ``tau_k`` uses ``z_k``.  State ``[z,
    tau_prev]``; log ``e[i], edot[i], sat[i]``.  Run-time parameters ``Kp[i], Ki[i], Kd[i], Ts,
    tau_max[i], dtau_max[i], e_max[i], int_e_max[i]``.

    Parameters
    ----------
    Kp, Ki, Kd : array_like, shape (n,)
        Proportional [N m/rad], integral [N m/(rad s)] and derivative [N m s/rad] gains per joint.
    Ts : float
        Sample time [s].
    limits : mapping, optional
        ``tau_max`` [N m], ``dtau_max`` [N m/s], ``e_max`` [rad] and ``int_e_max`` [rad s], scalars or
        per joint (default inf: that limit off).
    """

    def __init__(self, Kp, Ki, Kd, Ts: float, limits: Mapping | None = None):
        Kp, Ki, Kd = (np.asarray(v, dtype=float) for v in (Kp, Ki, Kd))
        self.n = n = Kp.size
        self._layout([("Kp", Kp, False), ("Ki", Ki, False), ("Kd", Kd, False), ("Ts", float(Ts), True)]
                     + self._safety_groups(n, limits, "int_e_max"))
        self.x0 = np.zeros(2 * n)
        self.log_names = (tuple(f"e[{i}]" for i in range(n)) + tuple(f"edot[{i}]" for i in range(n))
                          + tuple(f"sat[{i}]" for i in range(n)))

    def step(self, t, q, qdot, q_des, qdot_des, qddot_des, state, params=None):
        """One PID sample: ``tau_k = Kp e_k + Ki z_k + Kd edot_k``, ``z_{k+1} = z_k + Ts e_k``.

        Parameters
        ----------
        t : float
            Sample time ``t_k`` [s] (unused: the PID is time-invariant).
        q, qdot : numpy.ndarray, shape (n,)
            Measured joint positions [rad] and velocities [rad/s].
        q_des, qdot_des, qddot_des : numpy.ndarray, shape (n,)
            Reference position [rad], velocity [rad/s], acceleration [rad/s^2] (the last unused).
        state : numpy.ndarray, shape (2n,)
            The error integral ``z_k`` [rad s] and the previous torque [N m].
        params : numpy.ndarray, shape (n_params,), optional
            Run-time parameters by ``param_names`` (default: the current ones, initially ``p0``).

        Returns
        -------
        tau : numpy.ndarray, shape (n,)
            Torque [N m].
        state_next : numpy.ndarray, shape (2n,)
            ``[z_{k+1}, tau_k]``.
        log : numpy.ndarray, shape (3n,)
            ``[e, edot, sat]`` [rad], [rad/s], [-] (``e = q_des - q``, eq. (12)).
        """
        if params is not None:
            self.use_params(params)
        n = self.n
        state = np.asarray(state, float)
        z, tau_prev = state[:n], state[n:]
        with np.errstate(all="ignore"):
            e = q_des - q
            edot = qdot_des - qdot
            tau, sat, _, pause = self._safety(self.Kp * e + self.Ki * z + self.Kd * edot, tau_prev, e)
            z_next = z if pause else np.minimum(np.maximum(z + self.Ts * e, -self.int_e_max), self.int_e_max)
            return tau, np.concatenate([z_next, tau]), np.concatenate([e, edot, sat])


class FNNSMCNumpy(_ParamLayout):
    """The FNN-SMC of Section III.B written from the paper and the shared conventions.

    At sample k, with ``e = q_des - q`` (12), ``edot = qdot_des - qdot``, ``s = edot + Lambda e`` (13):

    * FNN input ``x``: the signals named in ``inputs`` stacked (paper: ``x = s``);
      memberships (6) ``mu[i, j] = exp(-(x_i - delta[i, j])^2 / rho[i, j]^2)``; rules (7)
      ``r_k = prod_i wr[i, k] mu[i, j_i(k)]`` over the multi-indices of
      ``itertools.product(range(m), repeat=n_in)`` ("grid") or ``j_i = k`` ("paper"); ``f_hat = W r`` (9), (18);
    * ``||s||_eps = sqrt(s^T s + eps^2)``; robust term (20) ``tau_s = +/- gamma eta s/||s||_eps + Ks sgn(s)``
      (``+`` corrected, ``-`` printed), ``eta = (alpha_w^2 + alpha_delta^2 + alpha_rho^2) / 4``;
    * torque (17) ``tau = tau_s + Kp s + f_hat + P sigma + F_R(qdot) + G_R(q) - M_R Lambda qdot - C_R Lambda q``
      with the nominal model = the paper arm without payload (:class:`PaperArmNumpy` defaults);
    * adaptive laws (22), shape-corrected: ``Wdot = Theta_w (s r^T - gamma ||s||_eps W)``,
      ``deltadot = -gamma Theta_delta ||s||_eps delta``, ``rhodot = -gamma Theta_rho ||s||_eps rho``,
      ``sigmadot = s``; forward Euler, then ``W`` scaled back to ``||W||_F <= alpha_w``, ``delta``
      clamped to its box, ``rho >= rho_min``;
    * safety layer: the torque rate-limited about ``tau_prev`` by ``dtau_max Ts``, then clipped to
      ``tau_max``; on a sample where a joint is clipped or some ``|e_i| > e_max_i`` the state
      ``sigma, W, delta, rho`` is kept; else ``sigma`` is clipped to ``|sigma_i| <= sigma_max_i``;
    * log ``e, s, tau_s, f_hat, V = 1/2 s^T M_R s + 1/2 sigma^T P sigma, W_norm = ||W_k||_F, sat``.

    Run-time parameters (``param_names``): ``Lambda[i], Kp[i], Ks[i], P[i], Theta_w, Theta_delta,
    Theta_rho, gamma, alpha_w, alpha_delta, alpha_rho, rho_min, delta_min[j], delta_max[j], eps``,
    ``phi`` (only with ``sgn`` "sat"/"tanh"), ``Ts``, ``tau_max[i], dtau_max[i], e_max[i],
    sigma_max[i]``; ``eta`` follows the alphas.

    Parameters
    ----------
    params : mapping
        ``Controller.params`` of an FNN-SMC (gains, ``inputs``, ``m``, ``structure``, ``N``; the
        rule weights are taken as ones unless ``params["rule_weights"]`` says otherwise).
    Ts : float
        Sample time [s].
    x0 : array_like
        The controller's initial state ``[sigma, W, delta, rho, tau_prev]`` (row-major).
    limits : mapping, optional
        ``tau_max``, ``dtau_max``, ``e_max``, ``sigma_max`` (scalars or per joint; default inf).
    """

    def __init__(self, params: Mapping, Ts: float, x0, limits: Mapping | None = None):
        p = dict(params)
        model = p.get("model", "paper_arm")
        if model != "paper_arm":
            raise ConfigError(f"backend: the numpy FNN-SMC knows only the nominal model 'paper_arm', "
                              f"got {model!r}; use backend 'c' or 'vm'")
        self.nominal = PaperArmNumpy()
        self.Lambda = np.asarray(p["Lambda"], float)
        self.n = n = self.Lambda.size
        unsupported = [f"{k} = {p.get(k)!r}" for k, ok in (
            ("structure", p.get("structure", "grid") in ("grid", "paper")),
            ("compensation", p.get("compensation", "paper") == "paper"),
            ("robust_gain", p.get("robust_gain") is None),
            *((k, np.ndim(p[k]) == 0) for k in ("Theta_w", "Theta_delta", "Theta_rho", "gamma"))) if not ok]
        if unsupported:
            raise ConfigError("backend: the 'numpy' FNN-SMC reference implements the paper's form only (grid or "
                              "paper structure, compensation 'paper', scalar Theta and gamma, robust gain gamma eta), "
                              f"got {', '.join(unsupported)}; use backend 'c' or 'vm'")
        self.robust_sign = {"corrected": 1.0, "printed": -1.0}[p.get("robust_term", "corrected")]
        self.sgn = p.get("sgn", "sign")
        self.inputs = tuple(p.get("inputs", ("s",)))
        self.m = int(p["m"])
        self.n_in = len(self.inputs) * n
        structure = p.get("structure", "grid")
        if structure == "grid":
            self.rule_idx = np.array(list(itertools.product(range(self.m), repeat=self.n_in)), dtype=int)
        else:
            self.rule_idx = np.array([[k] * self.n_in for k in range(self.m)], dtype=int)
        self.N = self.rule_idx.shape[0]
        wr = p.get("rule_weights")
        self.wr = np.ones((self.n_in, self.N)) if wr is None else np.asarray(wr, float)
        groups = [(k, np.asarray(p[k], float), False) for k in ("Lambda", "Kp", "Ks", "P")]
        groups += [(k, float(p[k]), True) for k in ("Theta_w", "Theta_delta", "Theta_rho", "gamma", "alpha_w",
                                                    "alpha_delta", "alpha_rho", "rho_min")]
        groups += [(k, np.atleast_1d(np.asarray(p[k], float)), False) for k in ("delta_min", "delta_max")]
        groups += [("eps", float(p["eps"]), True)]
        if self.sgn != "sign":
            groups += [("phi", float(p["phi"]), True)]
        else:
            self.phi = float(p.get("phi", 1.0))
        groups += [("Ts", float(Ts), True)] + self._safety_groups(n, limits, "sigma_max")
        self._layout(groups)
        self.x0 = np.asarray(x0, float)
        self.n_state = 2 * n + n * self.N + 2 * self.n_in * self.m
        if self.x0.shape != (self.n_state,):
            raise ConfigError(f"x0: expected shape ({self.n_state},) for the FNN-SMC state, got {self.x0.shape}")
        self.log_names = (tuple(f"e[{i}]" for i in range(n)) + tuple(f"s[{i}]" for i in range(n))
                          + tuple(f"tau_s[{i}]" for i in range(n)) + tuple(f"f_hat[{i}]" for i in range(n))
                          + ("V", "W_norm") + tuple(f"sat[{i}]" for i in range(n)))

    def _apply(self, p):
        super()._apply(p)
        self.eta = (self.alpha_w ** 2 + self.alpha_delta ** 2 + self.alpha_rho ** 2) / 4.0
        self.delta_lo = np.broadcast_to(self.delta_min, (self.n_in,))[:, None]
        self.delta_hi = np.broadcast_to(self.delta_max, (self.n_in,))[:, None]

    def unpack(self, state):
        """``sigma (n,), W (n, N), delta (n_in, m), rho (n_in, m)`` from the flat state.

        Parameters
        ----------
        state : numpy.ndarray, shape (n_state,)
            The flat controller state ``[sigma, W, delta, rho, tau_prev]``, each block row-major.

        Returns
        -------
        sigma : numpy.ndarray, shape (n,)
            Integral of ``s`` (the ``int_0^t s`` of eq. (17)) [rad].
        W : numpy.ndarray, shape (n, N)
            FNN output weights of eq. (9) [N m].
        delta : numpy.ndarray, shape (n_in, m)
            Membership centres of eq. (6) [unit of the FNN input].
        rho : numpy.ndarray, shape (n_in, m)
            Membership widths of eq. (6) [unit of the FNN input].
        """
        n, N, ni, m = self.n, self.N, self.n_in, self.m
        o = n
        W = state[o:o + n * N].reshape(n, N)
        o += n * N
        delta = state[o:o + ni * m].reshape(ni, m)
        o += ni * m
        rho = state[o:o + ni * m].reshape(ni, m)
        return state[:n], W, delta, rho

    def _sgn(self, s):
        if self.sgn == "sign":
            return np.sign(s)
        if self.sgn == "sat":
            return np.clip(s / self.phi, -1.0, 1.0)
        return np.tanh(s / self.phi)

    def step(self, t, q, qdot, q_des, qdot_des, qddot_des, state, params=None):
        """One FNN-SMC sample: torque (17) from (6)-(9), (12), (13), (20), then the laws (22).

        See the class docstring for the equations and the shared-spec conventions.

        Parameters
        ----------
        t : float
            Sample time ``t_k`` [s] (unused: the law is time-invariant).
        q, qdot : numpy.ndarray, shape (n,)
            Measured joint positions [rad] and velocities [rad/s].
        q_des, qdot_des, qddot_des : numpy.ndarray, shape (n,)
            Reference position [rad], velocity [rad/s], acceleration [rad/s^2].
        state : numpy.ndarray, shape (n_state,)
            Controller state ``[sigma, W, delta, rho, tau_prev]`` at ``t_k`` (see :meth:`unpack`).
        params : numpy.ndarray, shape (n_params,), optional
            Run-time parameters by ``param_names`` (default: the current ones, initially ``p0``).

        Returns
        -------
        tau : numpy.ndarray, shape (n,)
            Torque ``tau_k`` of eq. (17) [N m].
        state_next : numpy.ndarray, shape (n_state,)
            State at ``t_{k+1}``: forward-Euler step of eq. (22) (and ``sigmadot = s``) followed
            by the projection (kept on a paused sample), then ``tau_k``.
        log : numpy.ndarray, shape (5n + 2,)
            ``[e (n) [rad], s (n) [rad/s], tau_s (n) [N m], f_hat (n) [N m], V [J], W_norm [N m],
            sat (n)]``.
        """
        if params is not None:
            self.use_params(params)
        with np.errstate(all="ignore"):
            return self._step(q, qdot, q_des, qdot_des, qddot_des, np.asarray(state, float))

    def _step(self, q, qdot, q_des, qdot_des, qddot_des, state):
        sigma, W, delta, rho = self.unpack(state)
        tau_prev = state[self.n_state - self.n:]
        e = q_des - q                                            # (12)
        edot = qdot_des - qdot
        s = edot + self.Lambda * e                               # (13)
        signals = {"e": e, "edot": edot, "s": s, "q": q, "qdot": qdot, "q_des": q_des, "qdot_des": qdot_des,
                   "qddot_des": qddot_des}
        x = np.concatenate([signals[name] for name in self.inputs])
        mu = np.exp(-(x[:, None] - delta) ** 2 / rho ** 2)      # (6), (n_in, m)
        picked = mu[np.arange(self.n_in)[None, :], self.rule_idx]   # (N, n_in): mu[i, j_i(k)]
        r = np.prod(self.wr.T * picked, axis=1)                  # (7), (N,)
        f_hat = W @ r                                            # (9), (18)
        s_norm = np.sqrt(float(s @ s) + self.eps ** 2)
        tau_s = self.robust_sign * self.gamma * self.eta * s / s_norm + self.Ks * self._sgn(s)   # (20)
        arm = self.nominal
        M_R = arm.M(q)
        nominal = arm.F(qdot) + arm.G(q) - M_R @ (self.Lambda * qdot) - arm.C(q, qdot) @ (self.Lambda * q)
        tau, sat, _, pause = self._safety(tau_s + self.Kp * s + f_hat + self.P * sigma + nominal, tau_prev, e)  # (17)
        V = 0.5 * s @ M_R @ s + 0.5 * sigma @ (self.P * sigma)
        W_norm = np.sqrt(float(np.sum(W * W)))
        # (22), shape-corrected, forward Euler, then the projection
        Ts, g = self.Ts, self.gamma
        W_new = W + Ts * self.Theta_w * (np.outer(s, r) - g * s_norm * W)
        W_new = W_new * (self.alpha_w / np.sqrt(np.fmax(float(np.sum(W_new * W_new)), self.alpha_w ** 2)))
        d_new = np.clip(delta + Ts * (-g * self.Theta_delta * s_norm * delta), self.delta_lo, self.delta_hi)
        r_new = np.maximum(rho + Ts * (-g * self.Theta_rho * s_norm * rho), self.rho_min)
        if pause:
            sigma_new, W_new, d_new, r_new = sigma, W, delta, rho
        else:
            sigma_new = np.minimum(np.maximum(sigma + Ts * s, -self.sigma_max), self.sigma_max)
        state_next = np.concatenate([sigma_new, W_new.ravel(), d_new.ravel(), r_new.ravel(), tau])
        log = np.concatenate([e, s, tau_s, f_hat, [V, W_norm], sat])
        return tau, state_next, log


def pid_twin(controller) -> PIDNumpy:
    """The :class:`PIDNumpy` of a built PID (the ``numpy`` fact of the ``pid`` registry entry).

    Parameters
    ----------
    controller : symbolic.control.controller.Controller
        Of kind ``"pid"``; its ``params`` give ``Kp``, ``Ki``, ``Kd``, ``Ts``.

    Returns
    -------
    PIDNumpy
        The NumPy PID with the built controller's gains and sample time.
    """
    p = controller.params
    return PIDNumpy(p["Kp"], p["Ki"], p["Kd"], p["Ts"])


def fnnsmc_twin(controller) -> FNNSMCNumpy:
    """The :class:`FNNSMCNumpy` of a built FNN-SMC (the ``numpy`` fact of the ``fnnsmc`` registry entry).

    Parameters
    ----------
    controller : symbolic.control.controller.Controller
        Of kind ``"fnnsmc"``.

    Returns
    -------
    FNNSMCNumpy
        The NumPy FNN-SMC with the built controller's parameters, sample time and initial state.

    Raises
    ------
    ConfigError
        What :class:`FNNSMCNumpy` does not implement (another nominal model, ``compensation="full"``, ...).
    """
    return FNNSMCNumpy(controller.params, controller.Ts, controller.x0)


# ---------------------------------------------------------------------------------------------
# the sampled loop

@dataclass(frozen=True)
class LoopRecord:
    """What :func:`simulate_loop` recorded (shapes as in ``SimulationResult``)."""

    q: np.ndarray
    qdot: np.ndarray
    tau: np.ndarray
    log: np.ndarray
    x_final: np.ndarray
    state_final: np.ndarray


def simulate_loop(step: Callable, state0, plant: PaperArmNumpy, t: np.ndarray, ref: tuple,
                  disturbance: Callable, x0, Ts: float, n_sub: int,
                  progress: Callable | None = None, params=None) -> LoopRecord:
    """Run the sampled loop: at each ``t_k`` one controller step, then ``n_sub`` RK4 sub-steps.

    Parameters
    ----------
    step : callable
        ``step(t, q, qdot, q_des, qdot_des, qddot_des, state) -> (tau, state_next, log)``.
    state0 : array_like
        Initial controller state.
    plant : PaperArmNumpy
        The simulated arm.
    t : numpy.ndarray, shape (N,)
        Sample times ``t_k = k Ts`` [s].
    ref : tuple of 3 numpy.ndarray, each (N, n)
        ``q_des, qdot_des, qddot_des`` at ``t``.
    disturbance : callable
        ``De(t)``, vectorised: (M,) -> (M, n); evaluated at ``t_j, t_j + h/2, t_j + h`` with
        ``t_j = t_k + j h`` (the same floating-point operations as the symbolic sample).
    x0 : array_like, shape (2n,)
        Initial plant state ``[q; qdot]`` [rad], [rad/s].
    Ts : float
        Sample time [s]; ``tau_k`` is held over ``[t_k, t_k + Ts]``.
    n_sub : int
        RK4 sub-steps per sample (step ``h = Ts / n_sub``).
    progress : callable, optional
        ``progress(done, total)`` every 1000 samples.
    params : array_like, optional
        Passed to every ``step`` call as its last argument (default: not passed, the step's own).

    Returns
    -------
    LoopRecord
        ``q`` (N, n) [rad], ``qdot`` (N, n) [rad/s], ``tau`` (N, n) [N m] at ``t_k`` (before the
        step), ``log`` (N, n_log), ``x_final`` (2n,) the plant state at ``N Ts`` and
        ``state_final`` the controller state after the last step.
    """
    n = plant.n
    N = t.size
    h = Ts / n_sub
    # De at every stage time, precomputed (same expressions as the symbolic sample: t + j*h, + h/2, + h)
    de = []
    for j in range(n_sub):
        tj = t + j * h
        de.append((disturbance(tj), disturbance(tj + h / 2), disturbance(tj + h)))
    q_des, qdot_des, qddot_des = ref
    x = np.array(x0, dtype=float)
    state = np.array(state0, dtype=float)
    qs = np.empty((N, n))
    qds = np.empty((N, n))
    taus = np.empty((N, n))
    logs = []

    def xdot(xs, tau, d):
        return np.concatenate([xs[n:], plant.forward(xs[:n], xs[n:], tau, d)])

    extra = () if params is None else (np.asarray(params, float),)
    with np.errstate(all="ignore"):      # a diverging run propagates inf/NaN, the caller detects them
        for k in range(N):
            q, qd = x[:n], x[n:]
            qs[k], qds[k] = q, qd
            tau, state, log = step(t[k], q, qd, q_des[k], qdot_des[k], qddot_des[k], state, *extra)
            taus[k] = tau
            logs.append(log)
            for j in range(n_sub):
                d0, dm, d1 = de[j][0][k], de[j][1][k], de[j][2][k]
                k1 = xdot(x, tau, d0)
                k2 = xdot(x + (h / 2) * k1, tau, dm)
                k3 = xdot(x + (h / 2) * k2, tau, dm)
                k4 = xdot(x + h * k3, tau, d1)
                x = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
            if progress is not None and (k + 1) % 1000 == 0:
                progress(k + 1, N)
    log_arr = np.array(logs, dtype=float).reshape(N, -1)
    return LoopRecord(q=qs, qdot=qds, tau=taus, log=log_arr, x_final=x, state_final=state)
