"""A short coverage-guided fuzzing run of the C step (libFuzzer + ASan + UBSan, clang) in the suite.

The full-length run is ``python -m codegen.fuzz generated/paper/double --seconds 60`` (figures in
``docs/tutorials/embedded.md``); here a 2-second run of the paper bundle must find nothing, and the same harness must
find the failure planted in a copy of the PID bundle whose error path leaves tau = 1 (so this test
can fail).
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from codegen.fuzz import fuzzer_available, run_fuzzer
from fnnsmc_cg.export import preset_controller
from symbolic.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
#: Unoptimised but sanitized: the paper kernel builds in about 1 s instead of 5 s at -O1.
FLAGS = "-std=c99 -O0 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all"


@pytest.fixture(scope="module")
def fuzzer():
    """Skip (with the reason) unless clang's libFuzzer and make are there; checked once, at first use."""
    if shutil.which("make") is None or not fuzzer_available():
        pytest.skip("needs clang with libFuzzer (-fsanitize=fuzzer) and make")


@pytest.mark.slow
def test_short_fuzz_run_of_the_paper_step_finds_nothing(fuzzer, tmp_path):
    d = tmp_path / "paper"
    shutil.copytree(GENERATED / "paper" / "double", d)
    rep = run_fuzzer(d, seconds=2, flags=FLAGS)
    assert not rep.crashed, rep.output
    assert rep.runs > 1000, rep.output  # measured about 25,000 inputs/s on one loaded core


@pytest.mark.slow
def test_the_harness_finds_a_planted_bug(fuzzer, tmp_path):
    """fail() planted to leave tau = 1 instead of 0 on an error status: the first rejected input shows it."""
    ctrl = preset_controller("pid").name
    d = tmp_path / "pid"
    shutil.copytree(GENERATED / "pid" / "double", d)
    src = (d / "controller" / f"{ctrl}.c").read_text()
    planted = src.replace("        out->tau[i] = 0;", "        out->tau[i] = 1;")
    assert planted != src
    (d / "controller" / f"{ctrl}.c").write_text(planted)
    rep = run_fuzzer(d, seconds=20, flags=FLAGS)
    assert rep.crashed and rep.crash_file is not None, rep.output
    assert (d / rep.crash_file).is_file()


def test_run_fuzzer_bad_arguments(tmp_path):
    with pytest.raises(ConfigError, match="bundle_dir: expected a bundle with fuzz/fuzz.c"):
        run_fuzzer(tmp_path)
    d = tmp_path / "b"
    d.mkdir()
    (d / "fuzz").mkdir()
    (d / "fuzz" / "fuzz.c").write_text("")
    (d / "Makefile").write_text("")
    with pytest.raises(ConfigError, match="seconds: expected a time >= 1 s"):
        run_fuzzer(d, seconds=0.5)
    with pytest.raises(ConfigError, match="runs: expected an integer >= -1"):
        run_fuzzer(d, runs=-2)
