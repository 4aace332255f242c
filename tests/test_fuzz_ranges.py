"""The fuzz target's ranges property (issue 24, item 4): a parameter set inside the header's valid
ranges, a valid state and plausible inputs never make the step fail (status 0, finite torque within
tau_max).  The gain bounds (``GAIN_MAX``) and the centre box (``CENTRE_MAX``) are what makes it
hold: the same input that sets Lambda = 7.6e22 is rejected by the real bundle (ERR_PARAM) and
aborts the harness of a copy whose Lambda range is widened back to +inf (so the property's check
can fail); the counterexample a 5 s libFuzzer run found on 2026-12-24 (every gain 80, rho_min 80,
delta_min[0] = 1.5e21, delta_max[0] = 1.6e37, both inside the then unbounded centre box: the
projection put the centres of input 0 at 1.5e21, (x - delta)^2 = 2.2e42 overflowed single
precision and the step returned status 2) is replayed the same way."""
from __future__ import annotations

import base64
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
from symbolic.control.fnnsmc import CENTRE_MAX

FLAGS = "-std=c99 -O0 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all"
#: The input libFuzzer found (mode 0xff: the ranges property, two steps; the parameter bytes at the
#: end set every gain, alpha_*, rho_min to 80 and delta_min[0] = 1.5e21, delta_max[0] = 1.6e37).
COUNTEREXAMPLE = base64.b64decode(
    "/////////4SE//+EMISEhISEhISENoSEhISEhISEhISEhISEhISEhISEhISEhIQAhISEhISEhISEhISEhISEhISEhISEhISE"
    "cjaEhISEhISEhISEhISEhISEhISEhISEhISEhISEhISEhISEhISEhISEhISEhISExDH/SPk=")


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


def test_the_centre_box_is_bounded_and_rejects_the_counterexample():
    c = preset_controller("paper")
    p = c.param_vector()
    for name in ("delta_min[0]", "delta_min[1]", "delta_max[0]", "delta_max[1]"):
        i = c.param_index(name)
        assert c.param_lo[i] == -CENTRE_MAX and c.param_hi[i] == CENTRE_MAX and c.param_finite[i]
    i, j = c.param_index("delta_min[0]"), c.param_index("delta_max[0]")
    p[i], p[j] = 1.4757395e21, 1.5950736e37              # the counterexample's centre box
    with pytest.raises(Exception, match=r"delta_min\[0\]"):
        c.check_params(p)
    p[i], p[j] = -CENTRE_MAX, CENTRE_MAX                 # the range ends are valid
    c.check_params(p)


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
    box = np.isin(np.arange(len(c.p0)), [c.param_index(f"delta_{e}[{j}]") for e in ("min", "max") for j in (0, 1)])
    wide = dataclasses.replace(c, param_hi=np.where((np.arange(len(c.p0)) < 2) | box, math.inf, c.param_hi),
                               param_lo=np.where(box, -math.inf, c.param_lo))
    runs = {}
    for tag, ctrl in (("real", c), ("wide", wide)):
        d = tmp_path / tag
        b = _write(ctrl, d)
        rep = run_fuzzer(d, seconds=1, runs=1, flags=FLAGS)     # builds build/fuzz
        assert not rep.crashed, rep.output
        (d / "x").write_bytes(_input(c, b))
        (d / "ce").write_bytes(COUNTEREXAMPLE)
        runs[tag] = [subprocess.run(["build/fuzz", x], cwd=d, capture_output=True, text=True) for x in ("x", "ce")]
    for r in runs["real"]:
        assert r.returncode == 0, r.stderr[-2000:]
    for r in runs["wide"]:     # the Lambda input, and the counterexample with the centre box unbounded
        assert r.returncode != 0 and "ranges property: step 0 returned" in r.stderr, r.stderr[-2000:]
    # A timed fuzz run of the real bundle is not part of the suite (not deterministic):
    # `python -m codegen.fuzz <bundle> --seconds 120` runs one; docs/tutorials/embedded.md lists the
    # runs made and what they found.
