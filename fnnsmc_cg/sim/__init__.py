"""Simulation: closed-loop runs, batches, the NumPy reference, metrics and Monte Carlo sweeps.

``simulate`` (:func:`~fnnsmc_cg.sim.simulate.simulate`, the backends), ``batch`` (many runs in one
compiled loop), ``numpy_ref`` (the independent NumPy plant and controllers), ``metrics`` (RMS,
peaks, chattering, divergence), ``sweep`` (Monte Carlo sweeps over plant variations).

Submodules are imported by name (``from fnnsmc_cg.sim.simulate import simulate``); this package
imports none of them, so importing one does not import the others.
"""
