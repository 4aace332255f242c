"""Plausible parameter ranges (issue 24, item 4), through the compiled float bundle at rest.

The values the issue found to pass the range check and fail at run time (``alpha_delta``/``alpha_rho``
= 1e20, ``eps`` = 1e-23: status 2 at rest; ``Ts`` = 1.0 or 1e30: status 0 and +-tau_max chatter) are
now outside their ranges (status 4), while the range ends themselves (alpha = 1e9, eps = 1e-12,
Ts = 0.1) give status 0 with a finite torque: the bounds are within what single precision bears.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from fnnsmc_cg.export import preset_controller

GENERATED = Path(__file__).resolve().parents[1] / "generated"
CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="needs a C compiler")

CASES = [  # (entry, value, expected status)
    ("alpha_delta", "1e20f", 4), ("alpha_rho", "1e20f", 4), ("eps", "1e-23f", 4), ("Ts", "1.0f", 4),
    ("Ts", "1e30f", 4), ("alpha_delta", "1e9f", 0), ("alpha_rho", "1e9f", 0), ("alpha_w", "1e9f", 0),
    ("eps", "1e-12f", 0), ("Ts", "0.1f", 0),
    ("tau_max[0]", "INFINITY", 4), ("tau_max[1]", "3e38f", 4),      # firmware: the saturation cannot be off
    ("tau_max[1]", "1e6f", 0), ("dtau_max[0]", "INFINITY", 4), ("dtau_max[0]", "1e12f", 0),
    ("e_max[0]", "INFINITY", 4), ("e_max[1]", "1e4f", 0), ("sigma_max[0]", "INFINITY", 4),
    ("sigma_max[1]", "1e6f", 0),                                   # every limit finite (FIRMWARE_LIMIT_MAX)
    ("delta_min[0]", "1.5e21f", 4), ("delta_max[1]", "1e4f", 0),   # the centre box (the fuzz counterexample)
]


@pytest.mark.slow
def test_the_range_ends_step_and_the_old_failures_are_rejected(tmp_path):
    c = preset_controller("paper")
    bundle = GENERATED / "paper" / "float"
    blocks = "\n".join(f"""    paper_fnnsmc_params_default(&p);
    p.{name} = {value};
    paper_fnnsmc_init(&st);
    s = paper_fnnsmc_step(&p, &in, &st, &out);
    printf("%s %s %d %d\\n", "{name.replace('[', '_').replace(']', '')}", "{value}", s, isfinite(out.tau[0]) && isfinite(out.tau[1]));""" for name, value, _ in CASES)
    (tmp_path / "r.c").write_text(f"""#include <math.h>
#include <stdio.h>
#include <string.h>
#include "paper_fnnsmc.h"
int main(void) {{
    paper_fnnsmc_params p;
    paper_fnnsmc_state st;
    paper_fnnsmc_in in;
    paper_fnnsmc_out out;
    int i, s;
    memset(&in, 0, sizeof in);
    for (i = 0; i < PAPER_FNNSMC_N; ++i) {{ in.q[i] = 0.3f; in.q_des[i] = 0.3f; }}
{blocks}
    return 0;
}}
""")
    subprocess.run([CC, "-std=c99", "-O1", "-I", str(bundle / "controller"), "r.c", str(bundle / "controller" / f"{c.name}.c"),
                    str(bundle / "controller" / f"{c.name}_kernel.c"), "-o", "r", "-lm"], check=True, cwd=tmp_path, capture_output=True)
    rows = subprocess.run(["./r"], cwd=tmp_path, check=True, capture_output=True, text=True).stdout.split("\n")
    for (name, value, want), row in zip(CASES, rows):
        _, _, status, finite = row.split()
        assert int(status) == want, row
        assert want != 0 or finite == "1", row


def test_a_firmware_bundle_keeps_every_limit_finite():
    import dataclasses

    from codegen.bundle import FIRMWARE_LIMIT_MAX, firmware_controller
    c = preset_controller("pid")
    i0, i1 = c.param_index("tau_max[0]"), c.param_index("tau_max[1]")
    assert firmware_controller(c).param_finite[i0]
    assert not c.param_finite[i0]                                   # the toolkit keeps inf = off
    p0 = c.p0.copy()
    p0[i1] = float("inf")                                           # a joint without a known limit
    f = firmware_controller(dataclasses.replace(c, p0=p0))
    assert f.param_finite[i0] and f.param_finite[i1]                # inf is not a firmware value
    assert f.p0[i1] == FIRMWARE_LIMIT_MAX["tau_max"] and f.p0[i0] == c.p0[i0]
    for i, name in enumerate(f.param_names):                        # every limit finite and bounded
        base = name.split("[")[0]
        if base in FIRMWARE_LIMIT_MAX:
            assert f.param_finite[i] and f.param_hi[i] <= FIRMWARE_LIMIT_MAX[base] and f.p0[i] <= f.param_hi[i]
            assert "inf" not in f.param_meanings[base][0]
    assert {"dtau_max", "e_max", "int_e_max"} <= {nm.split("[")[0] for nm in f.param_names}
