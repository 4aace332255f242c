"""Symbolic layer of fnnsmc-cg: CasADi SX models, controllers and machine-checked properties.

Imports neither ``codegen`` nor ``fnnsmc_cg``.  Modules: ``robot`` (dynamics, eq. 1),
``fnn`` (eqs. 6-9), ``controller`` (the step signature, PID), ``fnnsmc`` (eqs. 12-22),
``baselines`` (AF, SMC, computed torque), ``closed_loop`` (one sampled closed-loop step),
``linear`` (exact Jacobians), ``canonical`` (exact trig-polynomial canonical form),
``properties`` (Properties 1-4), ``skew`` (the proofs of Property 2), ``printed`` (printed vs
derived), ``sampling`` (grids, random samples, local refinement), ``lyapunov_derivation`` (V and
Vdot of eqs. 23-28), ``counterexample`` (the search for Vdot > 0), ``lyapunov`` (eqs. 23-28 step by
step for eq. 17 as printed), ``lyapunov_full`` (the same for the ``full`` compensation),
``lyapunov_common`` (the steps both share), ``rnea`` (recursive Newton-Euler, CRBA, ABA).  Robots: ``chain`` (the one internal serial-chain form), ``urdf`` and ``robot_file`` (the
URDF and TOML front ends).  Data: ``paper_data`` (every number of the paper); ``errors`` (the
exception classes and validation helpers); ``jsonable`` (the one JSON encoding).
"""

#: Marks this project's package (``fnnsmc_cg`` refuses another project's package of the same name).
__fnnsmc_cg__ = True

from symbolic.control.baselines import AFGains, CTGains, af_controller, ct_controller, smc_controller
from symbolic.verify.canonical import NotPolynomial, is_zero, to_poly
from symbolic.verify.checkresult import CheckResult
from symbolic.control.controller import (STEP_INPUTS, STEP_OUTPUTS, Controller, ParamBuilder, PIDGains, SafetyLimits,
                                         make_controller, pid_controller, step_call)
from symbolic.errors import CompilerError, ConfigError, ModelError
from symbolic.control.fnn import FNNConfig, fnn_functions
from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_controller, fnnsmc_torque_expr
from symbolic.verify.properties import (check_bounds, check_disturbance, check_inertia, check_model,
                                        check_skew_symmetry, compare_printed)
from symbolic.model.chain import Body, Joint, RobotModelWarning, SerialChain
from symbolic.verify.lyapunov import lyapunov_checks, lyapunov_full_checks, lyapunov_full_steps, lyapunov_steps
from symbolic.model.robot import (DHLink, Friction, RobotModel, dh_arm, from_chain,
                                  paper_arm, paper_arm_printed, planar_arm, puma560, with_tool_payload)
from symbolic.model.toml_file import load_robot_file, shipped_robots
from symbolic.model.urdf import from_urdf

__all__ = [
    "AFGains", "CTGains", "af_controller", "ct_controller", "smc_controller",
    "NotPolynomial", "is_zero", "to_poly",
    "CheckResult",
    "STEP_INPUTS", "STEP_OUTPUTS", "Controller", "PIDGains", "make_controller", "pid_controller",
    "ParamBuilder", "SafetyLimits", "step_call",
    "CompilerError", "ConfigError", "ModelError",
    "FNNConfig", "fnn_functions",
    "FNNSMCGains", "FNNSMCNetwork", "fnnsmc_controller", "fnnsmc_torque_expr",
    "check_bounds", "check_disturbance", "check_inertia", "check_model", "check_skew_symmetry", "compare_printed",
    "Body", "Joint", "RobotModelWarning", "SerialChain",
    "lyapunov_checks", "lyapunov_full_checks", "lyapunov_full_steps", "lyapunov_steps",
    "DHLink", "Friction", "RobotModel", "dh_arm", "from_chain", "from_urdf", "load_robot_file", "paper_arm",
    "paper_arm_printed", "planar_arm", "puma560", "with_tool_payload",
    "shipped_robots",
]
