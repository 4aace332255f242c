"""Shared fixtures: the 10 s closed-loop runs that several test files need, computed once per session.

``paper_run(controller, scenario="nominal", backend="vm")`` returns the full-length
(:data:`symbolic.paper_data.DURATION` = 10 s) :class:`fnnsmc_cg.sim.simulate.SimulationResult` of a
preset controller in a named scenario, simulated on first use and then cached for the session.
Tests must not modify the arrays of a shared result.
"""
import pytest

from fnnsmc_cg.sim.simulate import simulate


@pytest.fixture(scope="session")
def paper_run():
    """``paper_run(controller, scenario="nominal", backend="vm") -> SimulationResult`` (cached 10 s runs)."""
    cache = {}

    def run(controller: str, scenario: str = "nominal", backend: str = "vm"):
        key = (controller, scenario, backend)
        if key not in cache:
            cache[key] = simulate(controller, scenario, backend=backend)
        return cache[key]

    return run
