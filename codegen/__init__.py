"""casadi.Function -> C source -> compiled shared library (cached) -> loaded back; embedded bundle.

Imports ``symbolic`` only.
"""
