"""Sampled loops: stability at the controller's Ts, the largest stable Ts (linear and nonlinear), re-discretisation."""
import control
import numpy as np
import pytest

from fnnsmc_cg import linearize as L
from fnnsmc_cg import presets
from tolerances import ROUNDOFF_RTOL


@pytest.mark.parametrize("controller, friction", [("pid", "smooth"), ("pid", "none"), ("fnnsmc", "smooth"),
                                                  ("fnnsmc", "none")])
def test_discrete_stable_at_1ms_unstable_above_max_Ts(controller, friction):
    loop = L.linearize_loop(controller, [0.0, 0.0], friction)
    Ts_max = L.max_stable_Ts(loop)
    assert 1e-3 < Ts_max < 1.0
    assert L.spectral_radius(loop, 1e-3) < 1.0
    assert L.spectral_radius(loop, 0.98 * Ts_max) < 1.0
    assert L.spectral_radius(loop, 1.02 * Ts_max) > 1.0
    # the interconnect()-built discrete closed loop has the same spectrum as the hand-assembled one
    rho = max(abs(control.poles(L.discrete_loop(loop, 1.02 * Ts_max))))
    np.testing.assert_allclose(rho, L.spectral_radius(loop, 1.02 * Ts_max), rtol=1e-9)


@pytest.mark.slow
def test_discrete_controller_redone_at_other_Ts_equals_rebuilt_preset():
    """Re-discretising the Euler rate at Ts' is the controller the preset builds at Ts'."""
    Ts2 = 5e-4
    for name in ("pid", "fnnsmc"):
        a = L.linearize_loop(presets.get_controller(name), [0.3, -0.2], "none")
        b = L.linearize_loop(presets.get_controller(name, Ts=Ts2), [0.3, -0.2], "none")
        for Ma, Mb in zip(a.ctrl_lin.discrete(Ts2), b.ctrl_lin.discrete()):
            np.testing.assert_allclose(Ma, Mb, rtol=ROUNDOFF_RTOL, atol=1e-15)  # same arithmetic up to round-off


def test_pid_unstable_in_nonlinear_simulation_above_max_Ts():
    """The linear bound on Ts shows in the nonlinear sampled loop (sign friction, RK4 plant)."""
    from fnnsmc_cg.sim.simulate import simulate

    Ts_max = L.max_stable_Ts(L.linearize_loop("pid", [0.0, 0.0], "none"))
    errs = {}
    for f in (0.8, 1.25):
        ctrl = presets.get_controller("pid", Ts=Ts_max * f)
        res = simulate(ctrl, "nominal", backend="vm", duration=0.6)
        errs[f] = float(np.abs(res.tau[-50:]).max())
    tau_max = min(ctrl.p0[ctrl.param_names.index(f"tau_max[{i}]")] for i in range(2))
    assert errs[0.8] < 200.0                  # bounded torques at 0.8 Ts_max
    assert errs[1.25] >= 0.999 * tau_max      # the z = -1 mode grows until the torque limit holds it
