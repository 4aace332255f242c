"""``tune``'s ``tracking`` constraint: every run tracks at least as well as holding the start pose
(:func:`fnnsmc_cg.tune.objective.hold_ratio`).  Found: on the paper arm, from the preset under the
issue's margins with ``--span 1e4``, the search's first candidate that met the linear constraints had
3.5 rad RMS error against the reference's 0.35 rad, and was kept as the feasible best."""
import math

import numpy as np
import pytest

from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.tune import TuneSpec, driver
from fnnsmc_cg.tune.objective import hold_ratio
from fnnsmc_cg.tune.variables import make_variables


def test_hold_ratio_against_standing_still():
    t = np.linspace(0.0, 2.0, 201)
    q_des = np.stack([0.5 * np.sin(np.pi * t), 0.2 * t], axis=1)
    still = np.zeros_like(q_des)
    assert hold_ratio(q_des, still) == pytest.approx(1.0, rel=1e-12)            # holding q(0) = 0 is the unit
    assert hold_ratio(q_des, q_des) == 0.0
    # the run's start is q(0) = 0.01 (the pose it would hold)
    assert hold_ratio(q_des, q_des + 0.01) == pytest.approx(0.01 / np.sqrt(np.mean((q_des - 0.01) ** 2)), rel=1e-12)
    assert hold_ratio(q_des, -q_des) == pytest.approx(2.0, rel=1e-12)          # the mirror image: twice as bad
    assert hold_ratio(np.zeros((5, 2)), np.full((5, 2), 0.3)) == pytest.approx(1.0)   # it held its start pose
    assert hold_ratio(np.zeros((5, 2)), np.zeros((5, 2))) == 0.0             # the reference is the start: nothing to track
    assert math.isnan(hold_ratio(q_des, q_des * np.nan))


@pytest.mark.slow
def test_a_candidate_that_tracks_worse_than_standing_still_is_infeasible():
    """The paper arm's PID over 0.5 s: the preset tracks (``g["tracking"] < 0``); with every gain
    divided by 1e4 the arm barely moves while the reference does, and sinks under gravity: the linear
    margins say nothing of it here (the tune's own linear constraints are loosened), the tracking
    constraint fails it.  Mutation: the constraint dropped from the evaluator (g = 0 or missing)."""
    pid = controller_for("pid", None)
    spec = TuneSpec("pid", None, ("nominal",), duration=0.5, disk_min=1e-6, ms_max=1e9)
    v = make_variables(pid, pid.p0, span=1e5)
    with driver._Pool("local", 1, None) as pool:
        ev = driver.Evaluator(spec, pid, v, pool)
        ev.setup = __import__("dataclasses").replace(ev.setup, times=np.array([0.1]))
        Z = np.vstack([np.zeros(v.size), np.full(v.size, -math.log(1e4))])
        good, weak = ev.candidates(Z, simulate_all=True)
    assert good.g["tracking"] < -0.5
    assert weak.g["tracking"] > 0.0, weak.g
