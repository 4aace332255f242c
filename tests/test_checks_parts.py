"""The machine checks as independent parts (fnnsmc_cg.checks.check_parts / run_check_part), which
``fnnsmc-cg paper`` shares between its two processes: the parts in order are run_checks."""
import pytest

from fnnsmc_cg import checks
from symbolic.verify.checkresult import CheckResult
from symbolic.errors import ConfigError

SAMPLES = 16  # a few points per sampled check: the parts, not the checks' accuracy, are under test


def _fields(results):
    return [(r.name, r.holds, r.method, r.samples, r.figures, r.counterexample, r.detail) for r in results]


def test_the_paper_parts_are_the_model_then_each_extra_provider():
    assert checks.check_parts("paper") == ("model", "paper_printed", "paper_disturbances", "paper_lyapunov",
                                           "paper_lyapunov_full")
    assert checks.check_parts("planar3_rod") == ("model",)  # no extra checks


@pytest.mark.slow
def test_parts_run_in_any_order_then_put_in_order_are_run_checks(monkeypatch):
    first = CheckResult("lyapunov_step:first", True, "exact")
    second = CheckResult("lyapunov_step:second", False, "exact", None, {"x": 1.5}, None, "d")
    # two providers with the same function name: the second part is told apart by "#2"
    monkeypatch.setitem(checks.EXTRA_CHECKS, "paper_printed", [lambda samples: [first], lambda samples: [second]])
    parts = checks.check_parts("paper_printed")
    assert parts == ("model", "<lambda>", "<lambda>#2")
    whole = checks.run_checks("paper_printed", samples=SAMPLES)
    backward = {p: checks.run_check_part("paper_printed", p, SAMPLES) for p in reversed(parts)}
    assert _fields(whole) == _fields([r for p in parts for r in backward[p]])
    assert [r.name for r in whole[-2:]] == ["lyapunov_step:first", "lyapunov_step:second"]


@pytest.mark.slow
def test_an_extra_part_of_the_paper_model_alone():
    results = checks.run_check_part("paper", "paper_disturbances", SAMPLES)
    assert [r.name for r in results] == ["P4_disturbance_bound", "P4_disturbance_bound:experiment2"]


@pytest.mark.parametrize("part, samples, match", [
    ("lyapunov", None, r"part: expected one of model, paper_printed, paper_disturbances, paper_lyapunov, "
                       r"paper_lyapunov_full, got 'lyapunov'"),
    ("model", 0, r"samples"),
    ("model", checks.MAX_CHECK_SAMPLES + 1, r"samples: expected an integer in \[1, 100000\]"),
])
def test_bad_part_or_samples(part, samples, match):
    with pytest.raises(ConfigError, match=match):
        checks.run_check_part("paper", part, samples)
