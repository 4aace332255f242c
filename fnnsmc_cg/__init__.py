"""fnnsmc-cg: presets, scenarios, simulation, metrics, plots, linearisation, reports and the CLI.

Calls ``codegen`` and ``symbolic``; never the other way round.
"""
from symbolic.errors import CompilerError, ConfigError, ModelError

__all__ = ["CompilerError", "ConfigError", "ModelError"]
__version__ = "0.1.0"
