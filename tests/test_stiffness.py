"""The plant's RK4 sub-step against its stability region (fnnsmc_cg.sim.stiffness), confirmed by
integrating the plant itself."""
from __future__ import annotations

import numpy as np
import pytest

from fnnsmc_cg.sim.stiffness import (RK4_REAL_LIMIT, auto_n_sub, plant_modes, rk4_check, rk4_factor)
from symbolic.errors import ConfigError, ModelError
from symbolic.model.robot import Friction, paper_arm, planar_arm

TS = 1e-3


def _stiff_arm(viscous=(0.5, 40.0)):
    """A 2-link planar arm whose light outer link has a large viscous damping (a gripper-like mode)."""
    return planar_arm([2.0, 0.05], [0.5, 0.1], friction=Friction(coulomb=(0.0, 0.0), viscous=viscous),
                      name="stiff2")


def _rk4_run(model, Ts, n_sub, samples=200):
    """The plant alone at rest under its holding torque, started with a small velocity: RK4 with
    ``n_sub`` sub-steps per sample, as the simulator integrates it.  Returns max |qdot| at the end."""
    n = model.n
    q0 = np.full(n, 0.3)
    tau = np.asarray(model.inverse(q0, np.zeros(n), np.zeros(n), np.zeros(n))).ravel()
    f = model.forward

    def rhs(x):
        return np.concatenate([x[n:], np.asarray(f(x[:n], x[n:], tau, np.zeros(n))).ravel()])

    x = np.concatenate([q0, np.full(n, 0.01)])
    h = Ts / n_sub
    for _ in range(samples * n_sub):
        k1 = rhs(x)
        k2 = rhs(x + h / 2 * k1)
        k3 = rhs(x + h / 2 * k2)
        k4 = rhs(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e6:
            return np.inf
    return float(np.max(np.abs(x[n:])))


def test_rk4_factor_region_edge():
    assert rk4_factor(-RK4_REAL_LIMIT) == pytest.approx(1.0, abs=1e-12)
    assert rk4_factor(-RK4_REAL_LIMIT * 0.99) < 1 < rk4_factor(-RK4_REAL_LIMIT * 1.01)
    assert rk4_factor(0.0) == 1.0


def test_paper_arm_is_not_stiff():
    c = rk4_check(paper_arm(), TS, 1)
    assert c.ok and c.needed == 1
    assert "inside the stability region" in c.message()


@pytest.mark.slow
def test_stiff_arm_needs_sub_steps_and_the_plant_agrees():
    model = _stiff_arm()
    modes = plant_modes(model)
    # the outer link's damping through its small inertia: |lambda| ~ viscous / inertia, thousands of 1/s
    assert modes.fastest_decay > RK4_REAL_LIMIT / TS
    check = rk4_check(model, TS, 1, modes=modes)
    assert not check.ok and check.worst_factor > 1
    assert f"use n_sub >= {check.needed}" in check.message()
    n = auto_n_sub(model, TS, modes=modes)
    assert n == check.needed >= 2
    assert rk4_check(model, TS, n, modes=modes).ok
    # confirmed on the plant itself: n_sub = 1 blows up, the chosen n_sub decays
    assert _rk4_run(model, TS, 1) == np.inf
    assert _rk4_run(model, TS, n) < 0.01


@pytest.mark.slow
def test_margin_matters():
    """Inside RK4's region but within 20 % of its edge: the plant still decays, the check refuses."""
    model = _stiff_arm()
    lam = plant_modes(model).fastest_decay
    Ts = 2.5 / lam   # h |lambda| = 2.5 < 2.785 at n_sub = 1
    assert not rk4_check(model, Ts, 1).ok
    assert rk4_check(model, Ts, 2).ok
    assert _rk4_run(model, Ts, 1, samples=2000) < 0.01


def test_too_stiff_is_refused():
    with pytest.raises(ConfigError, match=r"n_sub: the plant 'stiff2' has a decaying mode .* more than 1000"):
        auto_n_sub(_stiff_arm(viscous=(0.5, 1e6)), 1.0)


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(Ts=0.0, n_sub=1), ConfigError, "Ts: expected values > 0"),
    (dict(Ts=1e-3, n_sub=0), ConfigError, "n_sub: expected"),
])
def test_bad_input(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        rk4_check(paper_arm(), **kwargs)


def test_not_a_model():
    with pytest.raises(ModelError, match="model: expected a RobotModel"):
        plant_modes("paper")
