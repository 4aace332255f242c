"""The closed loop as a ``control.NonlinearIOSystem``: python-control's own tools on the toolkit's loop.

:func:`closed_loop_system` wraps the plant (1) and the controller step (CasADi Functions, the
step's run-time parameters at ``controller.p0``) as one python-control nonlinear system with the
signals of the linear models (:func:`~fnnsmc_cg.linearize.models.closed_labels`), so that
``control.linearize``, ``control.input_output_response`` and ``control.find_eqpt`` work on it:

* continuous (default): states ``q, qdot`` and the controller's dynamic entries ``z``
  (``zdot = (z_{k+1} - z_k) / Ts``, exact for the forward-Euler integrators), the torque of the
  step applied continuously; its ``linearize`` is :attr:`LinearLoop.closed`;
* sampled (``sampled=True``, ``dt = Ts``): one step of the controller, then the plant over ``Ts``
  with the torque held (RK4 with ``substeps`` sub-steps); its ``linearize`` is
  :func:`~fnnsmc_cg.linearize.sampled.discrete_loop` up to the RK4 error.

Inputs are ``De[i], q_des[i], qdot_des[i], qddot_des[i]`` and outputs ``e[i], tau[i], q[i]``, as
absolute values (:func:`equilibrium` gives the operating point of a :class:`LinearLoop`).  The
FNN's ``W, delta, rho`` and the rate limit's ``tau_prev`` keep the loop's frozen values.

``smooth=True`` (default) is the system the linear models describe: the controller's Coulomb
feed-forward ``F_R`` smoothed like the plant's friction (tanh, or dropped for ``none``), the relay
``Ks sgn(s)`` removed (derivative 0; a finite difference across ``s = 0`` would see its jump) and,
for ``robust="drop"``, the whole ``tau_s``.  ``smooth=False`` runs the step exactly as implemented.
"""
from __future__ import annotations

from dataclasses import replace

import casadi as ca
import control
import numpy as np

from symbolic.control.controller import step_call
from symbolic.errors import ConfigError, check_instance, check_positive

from fnnsmc_cg.linearize.models import LinearLoop, robust_names, closed_labels

__all__ = ["closed_loop_system", "equilibrium"]


def equilibrium(loop: LinearLoop) -> tuple:
    """The operating point of ``loop`` as the state and input of :func:`closed_loop_system`.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop.

    Returns
    -------
    tuple of numpy.ndarray
        ``x* = [q*, qdot*, z*]`` and ``u* = [De*, q_des*, qdot_des*, qddot_des*]`` (at rest:
        ``[0, q*, 0, 0]``; along the reference: the reference at ``t``).
    """
    pl, cl = loop.plant_lin, loop.ctrl_lin
    z = cl.state[list(cl.dynamic)]
    ref = _reference(loop)
    return np.concatenate([pl.q, pl.qdot, z]), np.concatenate([pl.De, *ref])


def _reference(loop: LinearLoop) -> tuple:
    pl = loop.plant_lin
    if loop.t is None:
        return pl.q, pl.qdot, np.zeros(loop.n)
    return pl.q, pl.qdot, pl.qddot


def _phi(model: str, width: float, v):
    if model == "tanh":
        return ca.tanh(v / width)
    if model == "sign":
        return ca.sign(v)
    return ca.SX.zeros(v.shape)


def _torque(loop: LinearLoop, t, q, qdot, qd, qdd, qddd, state, smooth: bool):
    """The step's ``(tau, state_next)`` with the adjustments of ``smooth`` (module docstring)."""
    ctrl = loop.controller_obj
    tau, state_next, log = step_call(ctrl, t, q, qdot, qd, qdd, qddd, state, loop.params)
    if not smooth:
        return tau, state_next
    nom = loop.nominal
    if nom is not None and nom.friction.model != "none" and any(loop.model.friction.coulomb):
        fc = ca.DM(nom.friction.coulomb)
        plant_fr = loop.model.friction
        tau = tau + fc * (_phi(plant_fr.model, plant_fr.width, qdot) - _phi(nom.friction.model, nom.friction.width,
                                                                              qdot))
    names = list(ctrl.log_names)
    if all(nm in names for nm in robust_names(ctrl.n)):
        ts = ca.vertcat(*[log[names.index(nm)] for nm in robust_names(ctrl.n)])
        if loop.robust == "drop":
            tau = tau - ts
        elif ctrl.params.get("sgn") == "sign" and all(f"s[{i}]" in names for i in range(ctrl.n)):
            s = ca.vertcat(*[log[names.index(f"s[{i}]")] for i in range(ctrl.n)])
            tau = tau - ca.DM(ctrl.params["Ks"]) * ca.sign(s)
    return tau, state_next


def _functions(loop: LinearLoop, sampled: bool, smooth: bool, substeps: int) -> ca.Function:
    n = loop.n
    cl = loop.ctrl_lin
    idx = list(cl.dynamic)
    nz = len(idx)
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 2 * n + nz)
    u = ca.SX.sym("u", 4 * n)
    q, qdot, z = x[:n], x[n:2 * n], x[2 * n:]
    De, qd, qdd, qddd = u[:n], u[n:2 * n], u[2 * n:3 * n], u[3 * n:]
    state = ca.SX(ca.DM(cl.state))
    for k, i in enumerate(idx):
        state[i] = z[k]
    tau, state_next = _torque(loop, t, q, qdot, qd, qdd, qddd, state, smooth)
    z_next = ca.vertcat(*[state_next[i] for i in idx]) if nz else ca.SX.zeros(0, 1)
    plant = loop.model
    y = ca.vertcat(qd - q, tau, q)
    if not sampled:
        rhs = ca.vertcat(qdot, plant.forward(q, qdot, tau, De), (z_next - z) / cl.Ts)
        return ca.Function(f"{loop.controller}_closed_rhs", [t, x, u], [rhs, y], ["t", "x", "u"], ["xdot", "y"])
    h = loop.Ts / substeps
    xp = ca.vertcat(q, qdot)

    def f(xx):
        return ca.vertcat(xx[n:], plant.forward(xx[:n], xx[n:], tau, De))

    for _ in range(substeps):  # classic RK4, the torque and De held over the sample
        k1 = f(xp)
        k2 = f(xp + h / 2 * k1)
        k3 = f(xp + h / 2 * k2)
        k4 = f(xp + h * k3)
        xp = xp + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function(f"{loop.controller}_closed_update", [t, x, u], [ca.vertcat(xp, z_next), y],
                       ["t", "x", "u"], ["x_next", "y"])


def closed_loop_system(loop: LinearLoop, *, sampled: bool = False, smooth: bool = True, substeps: int = 10,
                       Ts: float | None = None, name: str | None = None) -> control.NonlinearIOSystem:
    """The nonlinear closed loop of ``loop`` (its controller, plant and frozen parameters) for python-control.

    Parameters
    ----------
    loop : LinearLoop
        A loop from :func:`~fnnsmc_cg.linearize.models.linearize_loop` (its controller, plant model,
        frozen state entries and ``robust`` mode are used).
    sampled : bool
        False: continuous time (module docstring); True: the sampled loop with ``dt = loop.Ts``.
    smooth : bool
        True: the differentiable loop the linear models describe; False: the step as implemented.
    substeps : int
        RK4 sub-steps per sample of the sampled loop (>= 1).
    Ts : float, optional
        Sampled loop only: another sample time [s] (the step's run-time parameter ``Ts`` set to it,
        nothing rebuilt; default ``loop.Ts``).
    name : str, optional
        System name (default ``<controller>_closed``).

    Returns
    -------
    control.NonlinearIOSystem
        States ``q[i], qdot[i]`` and the controller's dynamic entries, inputs ``De[i], q_des[i],
        qdot_des[i], qddot_des[i]``, outputs ``e[i], tau[i], q[i]``;
        ``control.linearize(sys, *equilibrium(loop))`` reproduces the loop's matrices (pass
        ``copy_names=True`` to keep the signal names: python-control 0.10 numbers them otherwise).

    Raises
    ------
    ConfigError
        ``loop`` is not a LinearLoop (or carries no controller and model), ``substeps`` not an
        integer >= 1, ``Ts`` not a number > 0, or ``Ts`` for a continuous loop or a controller
        without the run-time parameter ``Ts``.

    Examples
    --------
    >>> import control, numpy as np
    >>> from fnnsmc_cg.linearize import closed_loop_system, equilibrium, linearize_loop
    >>> loop = linearize_loop("pid")
    >>> sys = closed_loop_system(loop)
    >>> lin = control.linearize(sys, *equilibrium(loop), copy_names=True)
    >>> lin.input_labels[:2], lin.state_labels[:2], lin.output_labels[0]
    (['De[0]', 'De[1]'], ['q[0]', 'q[1]'], 'e[0]')
    >>> bool(np.allclose(lin.A, loop.closed.A, rtol=1e-6, atol=1e-6 * np.abs(loop.closed.A).max()))
    True
    >>> control.linearize(sys, *equilibrium(loop)).input_labels[:2]     # without copy_names
    ['u[0]', 'u[1]']
    """
    check_instance("loop", loop, LinearLoop)
    if loop.controller_obj is None or loop.model is None:
        raise ConfigError("loop: expected a LinearLoop from linearize_loop (with its controller and model), "
                          "got one without them")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ConfigError(f"substeps: expected an integer >= 1, got {substeps!r}")
    dt = loop.Ts
    if Ts is not None:
        ctrl = loop.controller_obj
        if not sampled or "Ts" not in ctrl.param_names:
            raise ConfigError("Ts: expected only for a sampled loop whose controller has the run-time parameter Ts, "
                              f"got Ts = {Ts!r} (sampled={sampled}, "
                              f"parameters: {', '.join(ctrl.param_names) or 'none'})")
        dt = float(check_positive("Ts", Ts, ConfigError))
        p = np.array(ctrl.p0 if loop.params is None else loop.params, float)
        p[ctrl.param_names.index("Ts")] = dt
        loop = replace(loop, params=ctrl.check_params(p), Ts=dt)
    fn = _functions(loop, bool(sampled), bool(smooth), int(substeps))
    states, inputs, outputs = closed_labels(loop.ctrl_lin, loop.n)

    def upd(t, x, u, params=None):
        return np.array(fn(t, x, u)[0]).ravel()

    def out(t, x, u, params=None):
        return np.array(fn(t, x, u)[1]).ravel()

    return control.nlsys(upd, out, states=states, inputs=inputs, outputs=outputs,
                         dt=dt if sampled else 0, name=name or f"{loop.controller}_closed")
