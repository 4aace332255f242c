"""The python-control idioms documented in ``fnnsmc_cg.linearize`` run as written (python-control 0.10.x):
the docstrings' Examples sections, executed by :mod:`doctest`."""
from __future__ import annotations

import doctest

import numpy as np
import pytest

control = pytest.importorskip("control")

from fnnsmc_cg import linearize as L  # noqa: E402
from fnnsmc_cg.linearize import margins, models, nonlinear  # noqa: E402

#: The docstrings whose Examples are the documented idioms (feedback / interconnect by signal name,
#: step responses by name, the sampled controller with dt = Ts, labels kept, MIMO disk margins
#: without slycot, sampled against continuous margins, the default operating point).
DOCSTRINGS = {
    "LinearLoop.ctrl": models.LinearLoop.ctrl,
    "LinearLoop.feedback_systems": models.LinearLoop.feedback_systems,
    "LinearLoop.closed": models.LinearLoop.closed,
    "default_point": models.default_point,
    "closed_loop_system": nonlinear.closed_loop_system,
    "mimo_disk_margin": margins.mimo_disk_margin,
    "sampled_validity": margins.sampled_validity,
}


def _run(name: str, obj) -> doctest.TestResults:
    parser = doctest.DocTestParser()
    test = parser.get_doctest(obj.__doc__, dict(vars(models)), name, None, 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    runner.run(test)
    return runner.summarize(verbose=False), len(test.examples)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(DOCSTRINGS))
def test_documented_idiom_runs(name):
    res, n = _run(name, DOCSTRINGS[name])
    assert n >= 2, f"{name}: expected an Examples section"
    assert res.failed == 0 and res.attempted == n


def test_a_wrong_idiom_fails_the_doctest():
    """The runner is not vacuous: the old documented form (``control.feedback(loop.plant, loop.ctrl)``)
    and a wrong number fail."""
    class Bad:
        __doc__ = """
        >>> from fnnsmc_cg.linearize import linearize_loop
        >>> import control
        >>> loop = linearize_loop("pid")
        >>> _ = control.feedback(loop.plant, loop.ctrl, sign=+1)
        >>> loop.ctrl_sampled.dt
        0
        """
    res, n = _run("bad", Bad)
    assert res.failed == 2


def test_feedback_pair_matches_the_closed_loop_sampled():
    loop = L.linearize_loop("pid", [0.3, -0.2])
    P, K = loop.feedback_systems(loop.Ts)
    cl = control.feedback(P, K, sign=L.FEEDBACK_SIGN)
    np.testing.assert_allclose(np.sort_complex(cl.poles()), np.sort_complex(np.linalg.eigvals(loop.matrices(loop.Ts)[0])),
                               rtol=1e-9, atol=1e-12)
    # the ZOH plant is python-control's own c2d
    Pd = control.c2d(loop.plant, loop.Ts)
    np.testing.assert_allclose(loop.plant_sampled.A, Pd.A, rtol=1e-12)
    assert loop.plant_sampled.input_labels == loop.plant.input_labels


@pytest.mark.slow
def test_mimo_disk_margin_of_a_decoupled_loop_is_the_worst_siso_one():
    loop = L.linearize_loop("pid")
    Ls = [L.broken_loop(loop, j, loop.Ts) for j in range(loop.n)]
    a, gm, pm, _ = L.mimo_disk_margin(control.append(*Ls))
    DM, DGM, DPM = control.disk_margins(Ls[1], np.array([np.pi / loop.Ts]), skew=0.0, returnall=True)
    siso = [L.disk_margins(x)[0] for x in Ls]
    assert a == pytest.approx(min(siso), rel=1e-6)
    assert (a, gm, pm) == pytest.approx((DM[0], DGM[0], DPM[0]), rel=1e-6)
    # coupled: below the loop-at-a-time margin (perturbing all inputs at once)
    ac = L.mimo_disk_margin(L.input_loop(loop, loop.Ts))[0]
    assert ac < min(siso)
