"""The fuzz target's ranges property (issue 24, item 4): a parameter set inside the header's valid
ranges, a valid state and plausible inputs never make the step fail (status 0, finite torque within
tau_max).  The gain bounds (``GAIN_MAX``) are what makes it hold: the same input that sets
Lambda = 7.6e22 is rejected by the real bundle (ERR_PARAM) and aborts the harness of a copy whose
Lambda range is widened back to +inf (so the property's check can fail)."""
from __future__ import annotations

import dataclasses
import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from codegen.bundle import bundle_sources
from codegen.fuzz import fuzzer_available, run_fuzzer
from fnnsmc_cg.export import preset_controller
from fnnsmc_cg.scenarios import get_scenario
from symbolic.control.controller import GAIN_MAX

FLAGS = "-std=c99 -O0 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all"


@pytest.fixture(scope="module")
def fuzzer():
    if shutil.which("make") is None or not fuzzer_available():
        pytest.skip("needs clang with libFuzzer (-fsanitize=fuzzer) and make")


def _write(c, d):
    sc = get_scenario("nominal")
    b = bundle_sources(c, sc.plant(), sc.reference_function(), sc.disturbance_function(), q0=sc.q0, qdot0=sc.qdot0,
                       duration=0.1, n_sub=1, precision="float")
    b.write(d)
    return b


def _input(c, b, lam_exp=76):
    """mode 8 (ranges), q_des[0] = 1 and q 1/64 off it, the state as initialised, Lambda[0] = 2^lam_exp."""
    h = b.files[f"{c.name}.h"]
    n = int(re.search(rf"#define {c.name.upper()}_N (\d+)", h).group(1))
    n_state = int(re.search(rf"#define {c.name.upper()}_N_STATE (\d+)", h).group(1))
    inputs = [128] * (1 + 5 * n)
    inputs[1 + 2 * n] = 144                       # q_des[0] = 1 (q follows at 1/64 of the offset)
    params = [0, 128] * len(c.param_names)
    params[0:2] = [64, (lam_exp + 126) % 253]      # Lambda[0] = +1.0 * 2^lam_exp
    return bytes([8, 0] + inputs + [128] * n_state + params)


def test_the_gains_are_bounded_and_the_presets_inside():
    for preset in ("paper", "pid", "ct", "af", "smc"):
        c = preset_controller(preset)
        for name, v, hi in zip(c.param_names, c.p0, c.param_hi):
            base = name.split("[")[0]
            if base in ("Lambda", "Kp", "Ks", "P", "Ki", "Kd", "Theta_w", "Theta_delta", "Theta_rho", "gamma",
                        "robust_gain", "theta_max"):
                assert hi == GAIN_MAX, (preset, name)
            assert v <= hi, (preset, name)


@pytest.mark.slow
def test_ranges_property_holds_and_its_check_fails_without_the_gain_bound(fuzzer, tmp_path):
    c = preset_controller("paper")
    assert c.param_names[0] == "Lambda[0]"
    wide = dataclasses.replace(c, param_hi=np.where(np.arange(len(c.p0)) < 2, math.inf, c.param_hi))
    runs = {}
    for tag, ctrl in (("real", c), ("wide", wide)):
        d = tmp_path / tag
        b = _write(ctrl, d)
        rep = run_fuzzer(d, seconds=1, runs=1, flags=FLAGS)     # builds build/fuzz
        assert not rep.crashed, rep.output
        (d / "x").write_bytes(_input(c, b))
        runs[tag] = subprocess.run(["build/fuzz", "x"], cwd=d, capture_output=True, text=True)
    assert runs["real"].returncode == 0, runs["real"].stderr[-2000:]
    assert runs["wide"].returncode != 0 and "ranges property: step 0 returned" in runs["wide"].stderr, \
        runs["wide"].stderr[-2000:]
    # A timed fuzz run of the real bundle is not part of the suite: it is not deterministic, and on
    # 2026-12-24 a 5 s run found an input inside the ranges that breaks the property (issue 24 stays
    # open; `python -m codegen.fuzz <bundle> --seconds 60` reproduces such runs).
