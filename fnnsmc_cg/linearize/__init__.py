"""Linearised closed-loop analysis with python-control: poles, margins, sensitivities, sampling.

The plant (1) and the controller step are linearised by exact CasADi Jacobians
(:mod:`symbolic.control.linear`) and wrapped as named ``control.StateSpace`` objects
(:mod:`~fnnsmc_cg.linearize.models`):

* plant: states ``q[i], qdot[i]``, inputs ``tau[i]`` (and ``De[i]``), outputs ``q[i]`` (and ``qdot[i]``);
* controller: the Jacobians of the symbolic torque of the step as implemented with respect to
  ``(q, qdot, z)`` and the reference ``(q_des, qdot_des, qddot_des)``, ``z`` its integrator states
  (PID ``int_e[i]``, FNN-SMC ``sigma[i]``, eq. 17); the FNN's adaptive parameters ``W, delta,
  rho`` and the rate limit's ``tau_prev`` are frozen (default: the preset's initial values; or a
  given state, e.g. the one at the end of a simulation); the step's run-time parameters are
  ``controller.p0`` or given; the operating point is regulation (``q_des = q*``) or a point of a
  scenario's reference;
* closed loop (:attr:`LinearLoop.closed`, built from the matrices): inputs ``De[i], q_des[i],
  qdot_des[i], qddot_des[i]``, outputs ``e[i] = q_des - q``, ``tau[i]`` and ``q[i]``; the controller
  outputs the torque it applies, so ``control.feedback(plant, ctrl, sign=+1)`` closes the loop
  (:meth:`LinearLoop.feedback_systems`: the plant from ``tau`` to ``q, qdot``, the controller from
  ``q, qdot`` to ``tau``; with the disturbance and reference inputs, ``control.interconnect`` by
  signal name); :attr:`LinearLoop.ctrl_sampled` and :attr:`LinearLoop.plant_sampled` are the
  controller as implemented and the ZOH plant, ``dt = Ts``;
* the same loop as a ``control.NonlinearIOSystem`` (:mod:`~fnnsmc_cg.linearize.nonlinear`) for
  python-control's own ``linearize``, ``input_output_response`` and ``find_eqpt``.

Friction.  The paper's ``Fc sign(qdot)`` is not differentiable at ``qdot = 0``: ``--friction
smooth`` uses ``Fc tanh(qdot / width)`` (width 0.01 rad/s, the toolkit default), whose slope at
rest is ``Fc / width`` = 80 and 50 N m s/rad for the paper arm - a viscous-like damping as large
as a sixth of the PID's Kd, present only for ``|qdot| < ~width``; ``--friction none`` drops it
(the better model of an arm in motion, where the Coulomb force is a constant offset).  The
controller's own Coulomb feed-forward ``F_R = Fc_R sign(qdot)`` (FNN-SMC, SMC, CT) is smoothed
exactly the same way in every model (:attr:`LinearLoop.ff_friction_slope`).

Non-smooth controller terms.  The linearisation differentiates the step as implemented with
CasADi's derivative rules: ``Ks sgn(s)`` (a relay, derivative 0 for ``s != 0``, undefined at 0)
drops out, and the FNN-SMC's ``gamma eta s / ||s||_eps`` with ``||s||_eps = sqrt(s^T s + eps^2)``
is smooth and contributes its slope ``gamma eta / eps`` at ``s = 0``.  With ``robust="drop"`` the
whole robust term ``tau_s`` (eq. 20; its Jacobian read from the step's ``tau_s[i]`` log) is removed.

The modules, one topic each (every public name is re-exported here):

* :mod:`~fnnsmc_cg.linearize.models`: plant and controller ``StateSpace``, :class:`LinearLoop`,
  :func:`linearize_loop`, :func:`linearize_loop_along`;
* :mod:`~fnnsmc_cg.linearize.nonlinear`: :func:`closed_loop_system`, :func:`equilibrium`;
* :mod:`~fnnsmc_cg.linearize.margins`: poles, damping, per-joint margins (classical and disk),
  input sensitivities, tracking bandwidth;
* :mod:`~fnnsmc_cg.linearize.sampled`: the sampled loop (ZOH plant, controller as implemented),
  the largest stable ``Ts`` and the exact sampled delay margin;
* :mod:`~fnnsmc_cg.linearize.disturbance`: the disturbance response predicted at the scenario's
  switched-on frequency (Section IV.B, second case: 15 rad/s) against the nonlinear simulation,
  and the spread of the linear picture along the reference;
* :mod:`~fnnsmc_cg.linearize.plots`: Bode, Nyquist, S/T, pole maps (s-plane; z-plane with the unit
  circle for a sampled loop) and a one-figure overview;
* :mod:`~fnnsmc_cg.linearize.summary`: the JSON of ``fnnsmc-cg linearize`` and its printout
  (the command's options and handler are :mod:`fnnsmc_cg.cli.linearize`);
  :mod:`~fnnsmc_cg.linearize.report`: the ``fnnsmc-cg paper`` report section.
"""
from __future__ import annotations

from fnnsmc_cg.linearize.disturbance import (FIT_DELAY, NUISANCE_HARMONICS, PREDICTION_SCENARIO, SPREAD_POINTS,
                                             DisturbancePrediction, TrajectorySpread, disturbance_gain,
                                             predict_disturbance, prediction_term, sinusoid_amplitude,
                                             trajectory_spread)
from fnnsmc_cg.linearize.margins import (MARGIN_GRID, JointMargins, Sensitivity, Tracking, broken_loop,
                                         closed_loop_poles, damping, disk_margins, frequency_response, input_loop,
                                         joint_margins, mimo_disk_margin, sampled_validity, sensitivity, to_db,
                                         tracking_bandwidth, MATERIAL, WC_TS_MAX)
from fnnsmc_cg.linearize.models import (ALONG_POINTS, CONTROLLER_CHOICES, FEEDBACK_SIGN, FRICTION_CHOICES,
                                        LOOP_CONVENTION, REFERENCE_PERIOD, ROBUST_CHOICES, LinearLoop, closed_labels,
                                        closed_matrices, controller_ss, default_point, default_scenario, linear_plant,
                                        linear_plant_along, linearize_loop, linearize_loop_along, parse_at, plant_model,
                                        plant_map, plant_ss, rk4_hold, robust_slope, zoh)
from fnnsmc_cg.linearize.nonlinear import closed_loop_system, equilibrium
from fnnsmc_cg.linearize.plots import (plot_bode, plot_nyquist, plot_overview, plot_poles, plot_sensitivity,
                                       save_overview, save_plots)
from fnnsmc_cg.linearize.report import linearization_report_section
from fnnsmc_cg.linearize.sampled import (NEUTRAL_TOL, discrete_loop, has_neutral_mode, max_stable_Ts, sampled_delay_margin,
                                         spectral_radius, stable_Ts_limit)
from fnnsmc_cg.linearize.summary import along_reference, has_robust_term, loop_summary, parse_gains, print_summary

__all__ = [
    # models
    "FRICTION_CHOICES",
    "CONTROLLER_CHOICES",
    "ROBUST_CHOICES",
    "REFERENCE_PERIOD",
    "ALONG_POINTS",
    "parse_at",
    "default_point",
    "plant_model",
    "plant_ss",
    "linear_plant",
    "linear_plant_along",
    "controller_ss",
    "LinearLoop",
    "linearize_loop",
    "linearize_loop_along",
    "robust_slope",
    "LOOP_CONVENTION",
    "FEEDBACK_SIGN",
    "closed_labels",
    "closed_matrices",
    "zoh",
    "rk4_hold",
    "plant_map",
    "default_scenario",
    # nonlinear
    "closed_loop_system",
    "equilibrium",
    # margins
    "to_db",
    "JointMargins",
    "Sensitivity",
    "closed_loop_poles",
    "damping",
    "broken_loop",
    "joint_margins",
    "input_loop",
    "frequency_response",
    "sensitivity",
    "MARGIN_GRID",
    "disk_margins",
    "Tracking",
    "tracking_bandwidth",
    "WC_TS_MAX",
    "MATERIAL",
    "sampled_validity",
    "mimo_disk_margin",
    # sampled
    "discrete_loop",
    "spectral_radius",
    "max_stable_Ts",
    "sampled_delay_margin",
    "NEUTRAL_TOL",
    "has_neutral_mode",
    "stable_Ts_limit",
    # disturbance
    "PREDICTION_SCENARIO",
    "SPREAD_POINTS",
    "FIT_DELAY",
    "NUISANCE_HARMONICS",
    "prediction_term",
    "disturbance_gain",
    "sinusoid_amplitude",
    "DisturbancePrediction",
    "predict_disturbance",
    "TrajectorySpread",
    "trajectory_spread",
    # plots
    "plot_bode",
    "plot_nyquist",
    "plot_sensitivity",
    "plot_poles",
    "plot_overview",
    "save_overview",
    "save_plots",
    # summary, report
    "loop_summary",
    "print_summary",
    "parse_gains",
    "has_robust_term",
    "along_reference",
    "linearization_report_section",
]
