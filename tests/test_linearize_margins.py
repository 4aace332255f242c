"""Margins per joint (against python-control and against the closed loop's stability), dB, sensitivities."""
import json
import math

import control
import numpy as np
import pytest

from fnnsmc_cg import linearize as L
from symbolic.jsonable import dumps, from_jsonable


def test_margins_agree_with_python_control():
    loop = L.linearize_loop("pid", [0.3, -0.2], "smooth")
    for m in L.joint_margins(loop):
        gm, pm, _, _, wgc, _ = control.stability_margins(L.broken_loop(loop, m.joint))
        # rtol 1e-6: both find the same crossing of the exact response (bisection vs polynomial roots)
        np.testing.assert_allclose(m.phase_margin_deg, pm, rtol=1e-6)
        np.testing.assert_allclose(m.w_gain_crossover[0], wgc, rtol=1e-6)
        np.testing.assert_allclose(m.delay_margin_s, np.deg2rad(pm) / wgc, rtol=1e-6)


@pytest.mark.parametrize("controller, Ts", [("pid", 1e-3), ("pid", None), ("fnnsmc", 1e-3)])
def test_gain_margins_are_where_the_loop_goes_unstable(controller, Ts):
    loop = L.linearize_loop(controller, [0.3, -0.2], "none")
    for m in L.joint_margins(loop, Ts):
        Lj = L.broken_loop(loop, m.joint, Ts)
        stable = lambda k: _stable(control.feedback(k * Lj, 1))  # noqa: E731
        assert stable(1.0)
        if math.isfinite(m.gain_margin_upper):
            assert stable(0.99 * m.gain_margin_upper) and not stable(1.01 * m.gain_margin_upper)
        if m.gain_margin_lower > 0:
            assert stable(1.01 * m.gain_margin_lower) and not stable(0.99 * m.gain_margin_lower)


def _stable(sys):
    p = control.poles(sys)
    return bool(np.all(np.abs(p) < 1)) if sys.isdtime(strict=True) else bool(np.all(p.real < 0))


def test_to_db():
    assert L.to_db(0.0) == -math.inf and L.to_db(math.inf) == math.inf
    np.testing.assert_allclose([L.to_db(10.0), L.to_db(0.5)], [20.0, -6.020599913279624], rtol=1e-15)


def test_infinite_margins_are_written_as_inf_strings():
    """No phase crossover and no lower margin: the JSON rule writes "inf" / "-inf", never null."""
    m = L.JointMargins(joint=0, gain_margin=math.inf, gain_margin_upper=math.inf, gain_margin_lower=0.0,
                       phase_margin_deg=60.0, delay_margin_s=0.01, w_gain_crossover=(100.0,), w_phase_crossover=())
    d = m.to_dict()
    assert d["gain_margin_db"] == math.inf and d["gain_margin_lower_db"] == -math.inf
    text = dumps(d)
    assert '"gain_margin_upper_db": "inf"' in text and '"gain_margin_lower_db": "-inf"' in text
    # null only where not applicable: no disk margin computed, no exact sampled delay margin (continuous)
    assert d["disk"] is None and d["delay_margin_exact_s"] is None
    assert text.count("null") == 2 and "Infinity" not in text
    assert from_jsonable(json.loads(text)) == d


def test_sensitivity_identity_and_peaks():
    loop = L.linearize_loop("fnnsmc", [0.0, 0.0], "none", robust="drop")
    sens = L.sensitivity(loop)
    # S + T = I: the largest singular values obey |sigma(S) - sigma(T)| <= 1 (triangle inequality)
    assert np.all(np.abs(sens.sigma_S[0] - sens.sigma_T[0]) <= 1 + 1e-9)
    assert sens.Ms == pytest.approx(sens.sigma_S[0].max()) and sens.Ms >= 1.0 - 1e-9
