"""Controllers: one discrete-time step signature for every controller.

``controller`` (the step signature, :class:`Controller`, run-time parameters, the safety layer,
PID), ``fnn`` (the four-layer FNN, eqs. 6-9), ``fnnsmc`` (the FNN-SMC, eqs. 12-22), ``baselines``
(adaptive fuzzy, plain SMC, computed torque), ``closed_loop`` (one sampled closed-loop step),
``linear`` (exact Jacobians of plant and step for linearisation).
"""
from symbolic.control.baselines import AFGains, CTGains, af_controller, ct_controller, smc_controller
from symbolic.control.controller import (STEP_INPUTS, STEP_OUTPUTS, TS_MEANING, UNDOCUMENTED, Controller, ParamBuilder,
                                         PIDGains, SafetyLimits, declare_safety, make_controller, pid_controller,
                                         safety_layer, step_call, step_symbols)
from symbolic.control.fnn import FNNConfig, fnn_functions
from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_controller, fnnsmc_torque_expr

__all__ = ["AFGains", "CTGains", "af_controller", "ct_controller", "smc_controller",
           "STEP_INPUTS", "STEP_OUTPUTS", "TS_MEANING", "UNDOCUMENTED", "Controller", "ParamBuilder", "PIDGains",
           "SafetyLimits", "declare_safety", "make_controller", "pid_controller", "safety_layer", "step_call",
           "step_symbols",
           "FNNConfig", "fnn_functions", "FNNSMCGains", "FNNSMCNetwork", "fnnsmc_controller", "fnnsmc_torque_expr"]
