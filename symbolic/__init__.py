"""Symbolic layer of fnnsmc-cg: CasADi SX models, controllers and machine-checked properties.

Imports neither ``codegen`` nor ``fnnsmc_cg``.
"""
from .errors import CompilerError, ConfigError, ModelError
from .robot import DHLink, Friction, RobotModel, dh_arm, paper_arm, paper_arm_printed, planar_arm, puma560

__all__ = [
    "CompilerError", "ConfigError", "ModelError",
    "DHLink", "Friction", "RobotModel", "dh_arm", "paper_arm", "paper_arm_printed", "planar_arm", "puma560",
]
