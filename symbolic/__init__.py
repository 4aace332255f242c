"""Symbolic layer of fnnsmc-cg: CasADi SX models, controllers and machine-checked properties.

Imports neither ``codegen`` nor ``fnnsmc_cg``.  Modules: ``robot`` (dynamics, eq. 1),
``fnn`` (eqs. 6-9), ``controller`` (the step signature, PID), ``fnnsmc`` (eqs. 12-22),
``baselines`` (AF, SMC, computed torque), ``closed_loop`` (one sampled closed-loop step),
``linear`` (exact Jacobians), ``canonical`` (exact trig-polynomial canonical form),
``properties`` (Properties 1-4, printed vs derived), ``lyapunov`` (eqs. 23-28).
"""
from .baselines import AFGains, CTGains, af_controller, ct_controller, smc_controller
from .canonical import NotPolynomial, is_zero, to_poly
from .checkresult import CheckResult
from .controller import STEP_INPUTS, STEP_OUTPUTS, Controller, PIDGains, make_controller, pid_controller
from .errors import CompilerError, ConfigError, ModelError
from .fnn import FNNConfig, fnn_functions
from .fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_controller, fnnsmc_torque_expr
from .properties import (check_bounds, check_disturbance, check_inertia, check_model, check_skew_symmetry,
                         compare_printed)
from .robot import DHLink, Friction, RobotModel, dh_arm, paper_arm, paper_arm_printed, planar_arm, puma560

__all__ = [
    "AFGains", "CTGains", "af_controller", "ct_controller", "smc_controller",
    "NotPolynomial", "is_zero", "to_poly",
    "CheckResult",
    "STEP_INPUTS", "STEP_OUTPUTS", "Controller", "PIDGains", "make_controller", "pid_controller",
    "CompilerError", "ConfigError", "ModelError",
    "FNNConfig", "fnn_functions",
    "FNNSMCGains", "FNNSMCNetwork", "fnnsmc_controller", "fnnsmc_torque_expr",
    "check_bounds", "check_disturbance", "check_inertia", "check_model", "check_skew_symmetry", "compare_printed",
    "DHLink", "Friction", "RobotModel", "dh_arm", "paper_arm", "paper_arm_printed", "planar_arm", "puma560",
]
