"""MISRA C:2012 (cppcheck's addon, Debian's cppcheck) on the checked-in bundles' controller sources:
no rule's count above its deviation record (generated/MISRA/), no rule outside it (issue 24, item 7)."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from codegen.misra import DEVIATIONS, check_counts, misra_available, misra_counts, parse_record, record_text

ROOT = Path(__file__).resolve().parents[1]
needs_cppcheck = pytest.mark.skipif(not misra_available(), reason="needs cppcheck (Debian: apt-get install cppcheck)")


def test_record_format_round_trips_and_the_check_fails_on_growth():
    counts = {"10.3": 5, "15.5": 2}
    rec = parse_record(record_text(counts, "x"))
    assert rec == counts and check_counts(counts, rec) == []
    assert check_counts({"10.3": 6, "15.5": 2}, rec) == ["10.3: 6 findings, 5 recorded"]
    assert check_counts({**counts, "21.6": 1}, rec) == ["21.6: 1 findings, not in the record"]
    assert check_counts({"10.3": 4}, rec) == []                                      # fewer is fine
    assert "NOT IN THE RECORD" in record_text({"21.6": 1}, "x")
    for rule, (where, why) in DEVIATIONS.items():
        assert where and len(why) > 20, rule


@needs_cppcheck
@pytest.mark.slow
@pytest.mark.parametrize("bundle", ["paper/float", "pid/float"])
def test_misra_counts_do_not_grow(bundle):
    counts = misra_counts(ROOT / "generated" / bundle)
    recorded = parse_record((ROOT / "generated" / "MISRA" / f"{bundle.replace('/', '_')}.txt").read_text())
    assert counts and check_counts(counts, recorded) == [], counts


@needs_cppcheck
@pytest.mark.slow
def test_a_new_finding_fails_the_check(tmp_path):
    """The mutation: an unused macro and a goto added to the PID's wrapper."""
    src = ROOT / "generated" / "pid" / "float" / "controller"
    for name in ("paper_pid.c", "paper_pid.h", "paper_pid_kernel.c", "paper_pid_kernel.h"):
        shutil.copyfile(src / name, tmp_path / name)
    c = tmp_path / "paper_pid.c"
    c.write_text(c.read_text() + "\n#define PAPER_PID_UNUSED_MACRO 1\n"
                 "int paper_pid_extra(int x);\nint paper_pid_extra(int x)\n{\n    if (x) {\n        goto out;\n    }\n"
                 "out:\n    return x;\n}\n")
    bad = check_counts(misra_counts(tmp_path),
                       parse_record((ROOT / "generated" / "MISRA" / "pid_float.txt").read_text()))
    assert any(b.startswith("2.5:") for b in bad) and any("15.1" in b for b in bad), bad
