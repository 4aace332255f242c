"""One whole sample of the closed loop: sampled controller, zero-order hold, RK4 plant.

The simulation convention (shared by every backend: the compiled C, the CasADi VM and the NumPy
reference)::

    t_k = k Ts
    (q_des, qdot_des, qddot_des) = reference(t_k)
    tau_k, state_{k+1}, log_k = step(t_k, q_k, qdot_k, q_des, qdot_des, qddot_des, state_k, params)
    x_{k+1} = RK4^{n_sub}(x_k; tau_k held)           # zero-order hold over [t_k, t_k + Ts]

with ``x = [q; qdot]``, ``xdot = [qdot; forward(q, qdot, tau_k, De(t))]`` (eq. 1 solved for
``qddot``), ``n_sub`` classic RK4 sub-steps of ``h = Ts / n_sub``; sub-step ``j`` starts at
``t_j = t_k + j h`` and evaluates ``De`` at the stage times ``t_j, t_j + h/2, t_j + h/2, t_j + h``.
``params`` is the controller's run-time parameter vector: ``controller.p0`` baked in, or the sample
Function's last input (``params_input=True``); then ``Ts`` of the hold is the ``"Ts"`` parameter, so
the caller's time grid ``t_k = k Ts`` must use the same value.
"""
from __future__ import annotations

import casadi as ca

from symbolic.control.controller import Controller, step_call
from symbolic.errors import ConfigError, check_instance, check_int, check_model
from symbolic.model.robot import RobotModel
from symbolic.control.sensing import LoopEffects, StoppedPlant

__all__ = ["SAMPLE_INPUTS", "SAMPLE_OUTPUTS", "SAMPLE_INPUTS_PARAMS", "closed_loop_sample", "rk4_hold"]

SAMPLE_INPUTS = ("t", "x", "state")
#: The inputs with ``params_input=True``.
SAMPLE_INPUTS_PARAMS = SAMPLE_INPUTS + ("params",)
SAMPLE_OUTPUTS = ("x_next", "state_next", "tau", "log")


def _check_time_function(name: str, f, n_out: int, n: int) -> None:
    if not isinstance(f, ca.Function):
        raise ConfigError(f"{name}: expected a casadi.Function (t) -> ..., got {type(f).__name__}")
    if f.n_in() != 1 or f.size_in(0) != (1, 1):
        raise ConfigError(f"{name}: expected one scalar input t, got inputs {[f.size_in(i) for i in range(f.n_in())]}")
    if f.n_out() != n_out or any(f.size_out(i) != (n, 1) for i in range(n_out)):
        raise ConfigError(f"{name}: expected {n_out} output(s) of shape ({n}, 1), "
                          f"got {[f.size_out(i) for i in range(f.n_out())]}")


def rk4_hold(plant: RobotModel, disturbance: ca.Function, t, x, tau, Ts: float, n_sub: int):
    """``n_sub`` classic RK4 sub-steps of the plant over ``[t, t + Ts]`` with ``tau`` held.

    Parameters
    ----------
    plant : RobotModel
        The simulated arm (its forward dynamics ``forward(q, qdot, tau, De)``).
    disturbance : casadi.Function
        ``(t) -> De``, evaluated at the stage times (see the module docstring).
    t, x, tau : casadi.SX
        Sample start time [s], state ``[q; qdot]`` (2n, 1), held torque (n, 1) [N m].
    Ts : float or casadi.SX
        Sample time [s] (a number, or the scalar ``"Ts"`` parameter symbol).
    n_sub : int
        Number of sub-steps, >= 1.

    Returns
    -------
    casadi.SX
        The state at ``t + Ts``, shape (2n, 1).
    """
    n = plant.n
    h = Ts / n_sub

    def xdot(ts, xs):
        q, qd = xs[:n], xs[n:]
        return ca.vertcat(qd, plant.forward(q, qd, tau, disturbance(ts)))

    xk = x
    for j in range(n_sub):
        tj = t + j * h
        k1 = xdot(tj, xk)
        k2 = xdot(tj + h / 2, xk + (h / 2) * k1)
        k3 = xdot(tj + h / 2, xk + (h / 2) * k2)
        k4 = xdot(tj + h, xk + h * k3)
        xk = xk + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    return xk


def closed_loop_sample(controller: Controller, plant: RobotModel, reference: ca.Function,
                       disturbance: ca.Function, n_sub: int, *, params_input: bool = False,
                       effects: LoopEffects | None = None) -> ca.Function:
    """One whole sample of the closed loop as a casadi.Function ``<controller.name>_sample``.

    Parameters
    ----------
    controller : Controller
        Its ``step`` and sample time ``Ts`` are used.
    plant : RobotModel
        The simulated arm (``forward`` of eq. 1), with ``plant.n == controller.n``.
    reference : casadi.Function
        ``(t) -> (q_des, qdot_des, qddot_des)``, each (n, 1).
    disturbance : casadi.Function
        ``(t) -> (De)``, (n, 1) [N m].
    n_sub : int
        RK4 sub-steps per sample, >= 1.
    params_input : bool
        False (default): the controller's defaults ``p0`` are baked in.  True: the Function has a
        last input ``params`` (n_params, 1), the controller's run-time parameters, and the hold
        lasts their ``"Ts"`` (when the controller has one).
    effects : LoopEffects, optional
        Sensing, actuation and hard-stop effects (:mod:`symbolic.control.sensing`).  When any is on,
        the time input ``t`` has ``1 + effects.n_noise`` rows ``[t; w]`` (``w``: the standard normal
        noise numbers of this sample) and the state input is the controller's state followed by the
        effects' (``effects.n_aux`` entries: delay buffers, actuator lag); ``tau`` is the controller's
        command.  None or all off: the sample without effects, the same expression graph.

    Returns
    -------
    casadi.Function
        ``(t, x, state[, params]) -> (x_next, state_next, tau, log)`` with ``x = [q; qdot]``
        (2n, 1), as in the module docstring; SX, so the controller step and the plant are inlined.

    Raises
    ------
    ConfigError
        Wrong types, mismatched joint counts or Function shapes, ``n_sub < 1``.
    """
    check_instance("controller", controller, Controller)
    check_model("plant", plant)
    n = controller.n
    if plant.n != n:
        raise ConfigError(f"plant: expected {n} joints like the controller {controller.name!r}, got {plant.n}")
    _check_time_function("reference", reference, 3, n)
    _check_time_function("disturbance", disturbance, 1, n)
    n_sub = check_int("n_sub", n_sub, 1, ConfigError)

    if effects is not None:
        check_instance("effects", effects, LoopEffects)
        if effects.n != n:
            raise ConfigError(f"effects: expected {n} joints like the controller {controller.name!r}, got {effects.n}")
        if effects.active:
            return _sample_with_effects(controller, plant, reference, disturbance, n_sub, params_input, effects)
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 2 * n)
    state = ca.SX.sym("state", controller.n_state)
    q, qd = x[:n], x[n:]
    q_des, qdot_des, qddot_des = reference(t)
    if params_input:
        params = ca.SX.sym("params", controller.n_params)
        Ts = params[controller.param_index("Ts")] if "Ts" in controller.param_names else controller.Ts
    else:
        params, Ts = ca.SX(ca.DM(controller.p0).reshape((controller.n_params, 1))), controller.Ts
    tau, state_next, log = step_call(controller, t, q, qd, q_des, qdot_des, qddot_des, state, params)
    x_next = rk4_hold(plant, disturbance, t, x, tau, Ts, n_sub)
    ins, names = [t, x, state], list(SAMPLE_INPUTS)
    if params_input:
        ins, names = ins + [params], list(SAMPLE_INPUTS_PARAMS)
    return ca.Function(f"{controller.name}_sample", ins, [x_next, state_next, tau, log], names, list(SAMPLE_OUTPUTS))


def _sample_with_effects(controller: Controller, plant: RobotModel, reference: ca.Function, disturbance: ca.Function,
                         n_sub: int, params_input: bool, fx: LoopEffects) -> ca.Function:
    """:func:`closed_loop_sample` with sensing, actuation and hard stops (:mod:`symbolic.control.sensing`)."""
    n, ns = controller.n, controller.n_state
    tw = ca.SX.sym("t", 1 + fx.n_noise)
    t, w = tw[0], tw[1:]
    x = ca.SX.sym("x", 2 * n)
    state = ca.SX.sym("state", ns + fx.n_aux)
    cs, aux = state[:ns], state[ns:]
    q, qd = x[:n], x[n:]
    q_des, qdot_des, qddot_des = reference(t)
    if params_input:
        params = ca.SX.sym("params", controller.n_params)
        Ts = params[controller.param_index("Ts")] if "Ts" in controller.param_names else controller.Ts
    else:
        params, Ts = ca.SX(ca.DM(controller.p0).reshape((controller.n_params, 1))), controller.Ts
    n_meas = fx.n_measure
    q_seen, qd_seen, aux_m = fx.measure(q, qd, w, aux[:n_meas])
    tau, state_next, log = step_call(controller, t, q_seen, qd_seen, q_des, qdot_des, qddot_des, cs, params)
    applied, aux_a = fx.actuate(tau, Ts, aux[n_meas:])
    arm = StoppedPlant(plant, fx) if fx.hard_stop else plant
    x_next = rk4_hold(arm, disturbance, t, x, applied, Ts, n_sub)
    state_next = ca.vertcat(state_next, *aux_m, *aux_a)
    ins, names = [tw, x, state], list(SAMPLE_INPUTS)
    if params_input:
        ins, names = ins + [params], list(SAMPLE_INPUTS_PARAMS)
    return ca.Function(f"{controller.name}_fx_sample", ins, [x_next, state_next, tau, log], names,
                       list(SAMPLE_OUTPUTS))
