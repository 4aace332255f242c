"""``tune``'s ``joint_limits`` constraint: every run within the plant's position and speed limits (the
robot description's or a scenario's ``[limits]``), which ``fnnsmc-cg simulate`` enforces with exit 5.
Found: a tuned Z1 CT passed every other constraint while its first transient drove joint 4 to
3.45 rad/s against a 3.14 rad/s limit."""
import math

import numpy as np
import pytest

from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import simulate
from fnnsmc_cg.tune import TuneSpec, driver
from fnnsmc_cg.tune.objective import limit_ratio
from fnnsmc_cg.tune.variables import make_variables


def test_limit_ratio_speed_position_and_unknown_limits():
    q = np.array([[0.0, 0.0], [0.5, -0.2], [1.1, 0.0]])
    qd = np.array([[0.0, 0.0], [2.0, -3.0], [0.0, 1.0]])
    inf2 = np.full(2, math.inf)
    assert limit_ratio(q, qd, -inf2, inf2, inf2) == 0.0                       # no finite limit
    assert limit_ratio(q, qd, -inf2, inf2, np.array([4.0, 2.0])) == pytest.approx(1.5)   # |-3| / 2
    # joint 1's range [-1, 1]: 1.1 is past q_max by 5 % of the span
    assert limit_ratio(q, qd, np.array([-1.0, -math.inf]), np.array([1.0, math.inf]), inf2) == pytest.approx(1.05)
    assert limit_ratio(q, qd, np.array([-1.0, 0.0]), np.array([2.0, 1.0]), inf2) == pytest.approx(1.2)   # q2 -0.2
    assert limit_ratio(q * np.nan, qd, -inf2, inf2, inf2) == math.inf


@pytest.mark.slow
def test_the_constraint_sees_what_simulate_reports(tmp_path):
    """The paper arm's PID on a 0.3 s nominal run with ``[limits] qdot_max``: ``simulate`` reports the
    speed violation, and the tune's candidate has ``g["joint_limits"] > 0``; with loose limits both
    agree it holds.  Mutation: the constraint dropped from the evaluator (g = 0 or missing) fails."""
    pid = controller_for("pid", None)
    base = get_scenario("nominal").with_duration(0.3)
    peak = float(np.max(np.abs(simulate(pid, base, backend="c").qdot)))
    g = {}
    for label, vmax in (("tight", 0.5 * peak), ("loose", 2.0 * peak)):
        path = tmp_path / f"{label}.toml"
        path.write_text(base.to_toml() + f"\n[limits]\nqdot_max = [{vmax!r}, {vmax!r}]\n")
        res = simulate(pid, str(path), backend="c")
        spec = TuneSpec("pid", None, (str(path),), duration=0.3, disk_min=0.01, ms_max=100.0)
        v = make_variables(pid, pid.p0)
        with driver._Pool("local", 1, None) as pool:
            ev = driver.Evaluator(spec, pid, v, pool)
            ev.setup = __import__("dataclasses").replace(ev.setup, times=np.array([0.1]))
            c = ev.candidates(np.zeros((1, v.size)), simulate_all=True)[0]
        g[label] = c.g["joint_limits"]
        assert (g[label] > 0) == bool(res.limit_violations), (label, g[label], res.limit_violations)
    assert g["tight"] == pytest.approx(1.0, abs=0.02) and g["loose"] == pytest.approx(-0.5, abs=0.02)
