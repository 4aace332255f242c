"""A velocity estimator in front of a controller step: the controller sees ``qdot_hat`` from the measured ``q``.

:func:`with_velocity_estimator` wraps any :class:`~symbolic.control.controller.Controller` into
another one whose step takes the measured joint positions ``q`` (its ``qdot`` input is ignored),
keeps the estimator's memory in the controller state (appended after the wrapped controller's own
state, so the wrapped layout is unchanged), and feeds ``qdot_hat`` to the wrapped step.  The
simulation (:mod:`symbolic.control.closed_loop`) and the embedded bundle (:mod:`codegen.bundle`)
both run this wrapped step, so the firmware runs exactly the estimator that was simulated.

Estimators (per joint, sample time ``Ts`` [s], measured position ``y_k`` [rad or m])::

    "difference":  v_k = (y_k - y_{k-1}) (1 / Ts)
    "filter":      v_k = a v_{k-1} + ((1 - a) / Ts) (y_k - y_{k-1}),   a = exp(-Ts / T_v)
                   (the backward difference through a first-order low-pass of time constant T_v,
                   discretised exactly for a held input)
    "observer":    an alpha-beta tracking observer (a second-order Luenberger observer of the double
                   integrator y'' = 0) with both discrete poles at p = exp(-omega_v Ts):
                   y_p = y_hat + Ts v_hat;  r = y_k - y_p
                   y_hat <- y_p + alpha r;  v_hat <- v_hat + (beta / Ts) r
                   (the constants 1 / Ts, (1 - a) / Ts, beta / Ts computed once per sample)
                   alpha = 1 - p^2, beta = (1 - p)^2

At the first sample (``vest_init = 0``, the state after ``init``) the memory is set to ``y_0`` and
``v_0 = 0``: the bundle's ``init`` does not know the arm's position, so nothing depends on the
initial state but the measurement.

State entries appended (documented in the bundle's header, :data:`STATE_MEANINGS`):

* ``vest_y[i]``: the previous measured position (``"difference"``, ``"filter"``) or the observer's
  position estimate (``"observer"``) [rad or m];
* ``vest_v[i]``: the previous velocity estimate [rad/s or m/s] (``"filter"``, ``"observer"``);
* ``vest_init``: 1 once the memory holds a measurement, else 0.

Run-time parameter appended (when the wrapped step has parameters): ``T_v`` [s] (``"filter"``) or
``omega_v`` [rad/s] (``"observer"``); the sample time is the wrapped controller's ``"Ts"``.
"""
from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np

from symbolic.control.controller import STEP_INPUTS, STEP_OUTPUTS, Controller, step_call
from symbolic.errors import ConfigError, check_choice, check_instance

__all__ = ["ESTIMATORS", "VELOCITY_KINDS", "STATE_MEANINGS", "PARAM_MEANINGS", "with_velocity_estimator",
           "estimator_numpy"]

#: The velocity the controller can see: ``"exact"`` (the plant's qdot: no estimator) and the estimators.
VELOCITY_KINDS = ("exact", "difference", "filter", "observer")
#: The estimators :func:`with_velocity_estimator` builds.
ESTIMATORS = VELOCITY_KINDS[1:]
#: Meaning and unit of the estimator's state groups (the bundle's header prints them).
STATE_MEANINGS = {
    "vest_y": ("velocity estimator: previous measured position (difference, filter) or observer position "
               "estimate, per joint", "rad or m"),
    "vest_v": ("velocity estimator: previous velocity estimate qdot_hat, per joint", "rad/s or m/s"),
    "vest_init": ("1 once the velocity estimator holds a measurement (set at the first sample), else 0", "1"),
}
#: Meaning and unit of the estimator's run-time parameter.
PARAM_MEANINGS = {
    "T_v": ("time constant of the velocity estimator's first-order low-pass", "s"),
    "omega_v": ("bandwidth of the velocity observer (both discrete poles at exp(-omega_v Ts))", "rad/s"),
}
_PARAM = {"filter": "T_v", "observer": "omega_v"}


def _check_constant(kind: str, value) -> float:
    if kind == "difference":
        return 0.0
    name = _PARAM[kind]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{name}: expected a finite number > 0 ({PARAM_MEANINGS[name][1]}) for the "
                          f"{kind!r} velocity estimator, got {value!r}")
    return float(value)


def _estimate(kind: str, c, Ts, y, ey, ev, init):
    """``(qdot_hat, ey_next, ev_next)`` of one sample (SX or NumPy: the same operations)."""
    # the constants once per sample (folded when Ts and the constant are numbers): no division per joint
    num = isinstance(Ts, float) and isinstance(c, float)
    if kind == "difference":
        v = init * ((y - ey) * (1.0 / Ts))
        return v, y, ev
    if kind == "filter":
        a = np.exp(-Ts / c) if num else ca.exp(-Ts / c)
        g = (1 - a) / Ts
        v = init * (a * ev + g * (y - ey))
        return v, y, v
    p = np.exp(-c * Ts) if num else ca.exp(-c * Ts)
    alpha, gb = 1 - p * p, (1 - p) * (1 - p) / Ts
    yp = ey + Ts * ev
    r = y - yp
    yh = init * (yp + alpha * r) + (1 - init) * y
    v = init * (ev + gb * r)
    return v, yh, v


def with_velocity_estimator(controller: Controller, kind: str, constant: float | None = None) -> Controller:
    """``controller`` behind a velocity estimator (module docstring).

    Parameters
    ----------
    controller : Controller
        The controller to wrap (any kind).
    kind : {"exact", "difference", "filter", "observer"}
        ``"exact"`` returns ``controller`` unchanged.
    constant : float, optional
        ``T_v`` [s] of ``"filter"`` or ``omega_v`` [rad/s] of ``"observer"``, > 0 (required for those).

    Returns
    -------
    Controller
        Named ``<name>_<kind>``; state ``controller.state_names`` then ``vest_y[i]``, ``vest_v[i]``,
        ``vest_init``; parameters ``controller.param_names`` then ``T_v`` / ``omega_v`` (when the
        wrapped step has parameters); the same log; ``params["velocity_estimator"]`` records the choice.

    Raises
    ------
    ConfigError
        Not a Controller, an unknown ``kind``, a missing or non-positive ``constant``.
    """
    check_instance("controller", controller, Controller)
    check_choice("velocity", kind, VELOCITY_KINDS, ConfigError)
    if kind == "exact":
        return controller
    c = _check_constant(kind, constant)
    n, ns, npar = controller.n, controller.n_state, controller.n_params
    sx = {nm: ca.SX.sym(nm, controller.step.size_in(i)) for i, nm in enumerate(STEP_INPUTS[:-2])}
    est_names = [f"vest_y[{i}]" for i in range(n)] + [f"vest_v[{i}]" for i in range(n)] + ["vest_init"]
    state = ca.SX.sym("state", ns + 2 * n + 1)
    with_p = controller.has_params and npar > 0
    params = ca.SX.sym("params", npar + (1 if kind != "difference" and with_p else 0))
    if with_p:
        Ts = params[controller.param_index("Ts")] if "Ts" in controller.param_names else controller.Ts
        cc = params[npar] if kind != "difference" else 0.0
        inner_p = params[:npar]
    else:
        Ts, cc, inner_p = controller.Ts, c, None
    inner_s = state[:ns]
    ey, ev, init = state[ns:ns + n], state[ns + n:ns + 2 * n], state[ns + 2 * n]
    y = sx["q"]
    v, ey_next, ev_next = _estimate(kind, cc, Ts, y, ey, ev, init)
    tau, s_next, log = step_call(controller, sx["t"], y, v, sx["q_des"], sx["qdot_des"], sx["qddot_des"], inner_s,
                                 inner_p)
    state_next = ca.vertcat(s_next, ey_next, ev_next, ca.SX(1.0))
    name = f"{controller.name}_{kind}"
    ins = [sx[nm] for nm in STEP_INPUTS[:-2]] + [state, params]
    tau, state_next, log = ca.cse([ca.SX(tau), ca.SX(state_next), ca.SX(log)])
    step = ca.Function(f"{name}_step", ins, [tau, state_next, log], list(STEP_INPUTS), list(STEP_OUTPUTS))
    # the wrapped state check, and a finite estimator memory
    chk_s, chk_p = ca.SX.sym("state", state.shape[0]), ca.SX.sym("params", params.shape[0])
    ok = ca.SX(1.0)
    if controller.state_check is not None:
        ok = controller.state_check(chk_s[:ns], chk_p[:npar]) if npar else controller.state_check(chk_s[:ns], ca.SX(0, 1))
    mem = chk_s[ns:]
    finite = ca.SX(1.0)
    for i in range(mem.shape[0]):
        finite = finite * (mem[i] == mem[i]) * (ca.fabs(mem[i]) < ca.inf)
    check = ca.Function(f"{name}_state_check", [chk_s, chk_p], [ok * finite], ["state", "params"], ["ok"])
    # the wrapped state projection (the estimator memory is kept as it is) and gravity fail-safe
    project = None
    if controller.state_project is not None:
        inner = controller.state_project(chk_s[:ns], chk_p[:npar] if npar else ca.SX(0, 1))
        project = ca.Function(f"{name}_state_project", [chk_s, chk_p], [ca.vertcat(inner, chk_s[ns:])],
                              ["state", "params"], ["projected"])
    gravity = None
    if controller.gravity is not None:
        gq = ca.SX.sym("q", n)
        gravity = ca.Function(f"{name}_gravity", [gq, chk_p],
                              [controller.gravity(gq, chk_p[:npar] if npar else ca.SX(0, 1))], ["q", "params"], ["tau"])
    extra = kind != "difference" and with_p
    pname = _PARAM.get(kind)
    meta = dict(controller.params)
    meta["velocity_estimator"] = {"kind": kind, **({pname: c} if pname else {})}
    return replace(controller, name=name, step=step,
                   x0=np.concatenate([np.asarray(controller.x0, float), np.zeros(2 * n + 1)]),
                   state_names=tuple(controller.state_names) + tuple(est_names), params=meta,
                   param_names=tuple(controller.param_names) + ((pname,) if extra else ()),
                   p0=np.concatenate([controller.p0, [c] if extra else []]),
                   param_lo=np.concatenate([controller.param_lo, [0.0] if extra else []]),
                   param_hi=np.concatenate([controller.param_hi, [math.inf] if extra else []]),
                   param_lo_open=np.concatenate([controller.param_lo_open, [True] if extra else []]).astype(bool),
                   param_finite=np.concatenate([controller.param_finite, [True] if extra else []]).astype(bool),
                   state_check=check, state_project=project, gravity=gravity,
                   param_meanings={**dict(controller.param_meanings), **({pname: PARAM_MEANINGS[pname]} if extra else {})})


def estimator_numpy(kind: str, constant: float | None, Ts: float, y: np.ndarray, memory: np.ndarray) -> tuple:
    """One sample of the estimator in NumPy (the reference of the tests): ``(qdot_hat, memory_next)``.

    Parameters
    ----------
    kind : {"difference", "filter", "observer"}
    constant : float or None
        ``T_v`` [s] or ``omega_v`` [rad/s].
    Ts : float
        Sample time [s].
    y : numpy.ndarray, shape (n,)
        Measured position.
    memory : numpy.ndarray, shape (2n + 1,)
        ``[vest_y; vest_v; vest_init]``.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``qdot_hat`` (n,) and the next memory (2n + 1,).
    """
    check_choice("velocity", kind, ESTIMATORS, ConfigError)
    c = _check_constant(kind, constant)
    n = y.shape[0]
    ey, ev, init = memory[:n], memory[n:2 * n], float(memory[2 * n])
    v, ey_n, ev_n = _estimate(kind, c, float(Ts), y, ey, ev, init)
    return v, np.concatenate([ey_n, ev_n, [1.0]])
