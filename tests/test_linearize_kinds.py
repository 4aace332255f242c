"""``linearize`` for every controller kind with a smooth loop, the default operating point, neutral
modes, and continuous margins flagged against the sampled loop."""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("control")

from fnnsmc_cg import cli, presets  # noqa: E402
from fnnsmc_cg import linearize as L  # noqa: E402
from fnnsmc_cg.linearize import margins  # noqa: E402
from symbolic.control import linear  # noqa: E402


def test_registry_linearize_facts():
    assert set(presets.LINEARIZED) == {"pid", "af", "fnnsmc", "smc", "ct"}


@pytest.mark.slow
def test_ct_with_Ki_0_linearises_and_its_integrator_is_a_neutral_mode():
    c = presets.get_controller("ct")
    assert not np.any(c.p0[list(c.param_names).index("Ki[0]")])
    loop = L.linearize_loop(c)
    p = np.linalg.eigvals(loop.matrices()[0])
    assert np.sum(np.abs(p) <= L.NEUTRAL_TOL) == 2 and np.all(p[np.abs(p) > L.NEUTRAL_TOL].real < 0)
    assert L.has_neutral_mode(loop) and not L.has_neutral_mode(L.linearize_loop("pid"))
    s = L.loop_summary(loop, discrete=True)
    assert s["neutral_modes"] == 2 and s["stable"] is False
    assert s["max_stable_Ts"] > loop.Ts          # neutral modes allowed; strict: 0
    assert L.max_stable_Ts(loop) == 0.0


def test_newton_step_on_a_singular_jacobian():
    Dz = np.array([[2.0, 0.0], [0.0, 0.0]])       # the second integrator has no effect (Ki = 0)
    np.testing.assert_allclose(linear.newton_step(Dz, np.array([4.0, 1.0])), [2.0, 0.0])
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.solve(Dz, np.array([4.0, 1.0]))


def test_ct_loop_check_holds_on_the_paper_arm():
    from fnnsmc_cg import loop_checks
    from fnnsmc_cg.scenarios import get_scenario
    r = loop_checks.sampled_stability_check(presets.get_controller("ct"), presets.get_model("paper"),
                                            get_scenario("nominal"), points=4)
    assert r.holds, r.detail


def test_default_point_middle_of_the_limits():
    m = presets.get_model("paper")
    q, src = L.default_point(m)
    assert src.startswith("zeros") and not np.any(q)

    class Limited:
        n = 2

        def limits(self):
            return {"q_min": (-1.0, 0.0), "q_max": (3.0, 2.0), "qdot_max": None, "tau_max": None}

    q, src = L.default_point(Limited())
    np.testing.assert_allclose(q, [1.0, 1.0])
    assert src == "middle of the joint ranges"


@pytest.mark.slow
def test_sampled_validity_flags_the_fast_joint(tmp_path, capsys):
    out = tmp_path / "lin.json"
    assert cli.main(["linearize", "--controller", "pid", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    doc = json.loads(out.read_text())
    m = doc["margins"]
    assert [x["time_domain"] for x in m] == ["continuous", "continuous"]
    v = m[1]["sampled_validity"]
    assert v["valid"] is False and v["wc_Ts"] > margins.WC_TS_MAX
    assert v["sampled"]["phase_margin_deg"] == pytest.approx(66.63, abs=0.01)
    assert "joint 2 (joint2) [continuous]" in text and "NOT VALID for the loop sampled at Ts = 0.001 s" in text
    assert "default: zeros (no joint limits)" in text
    assert doc["mimo_disk_margin"]["alpha"] < min(x["disk"]["alpha"] for x in m)


def test_sampled_validity_passes_equal_figures_and_fails_a_larger_continuous_pm():
    loop = L.linearize_loop("pid")
    s = L.joint_margins(loop, loop.Ts, exact_delay=False)[0]
    same = L.sampled_validity(s, s, 1e-6)              # identical figures, w_c Ts tiny: valid
    assert same["valid"] and same["reasons"] == []
    from dataclasses import replace
    bigger = replace(s, phase_margin_deg=s.phase_margin_deg + 2 * margins.MATERIAL["phase_margin_deg"])
    r = L.sampled_validity(bigger, s, 1e-6)
    assert not r["valid"] and r["reasons"][0].startswith("PM")
    assert not L.sampled_validity(s, s, margins.WC_TS_MAX / max(s.w_gain_crossover) * 1.01)["valid"]


@pytest.mark.parametrize("kind", ["smc", "af"])
def test_other_kinds_linearise(kind):
    loop = L.linearize_loop(kind)
    A = loop.matrices(loop.Ts)[0]
    assert np.max(np.abs(np.linalg.eigvals(A))) <= 1 + L.NEUTRAL_TOL
