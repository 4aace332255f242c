"""The fail-safe output chosen in the parameters (issue 24, item 2), through the compiled bundle.

After a warm-up, one sample with a NaN velocity (ERR_INPUT) under each ``params.failsafe``:
ZERO gives 0, HOLD the torque of the last OK sample, GRAVITY the controller's Python ``gravity``
(the nominal G_R, saturated) at the last OK q; before any OK sample every mode gives 0; a value
that is not a mode (0.5, 3, NaN, and 2 for a controller without a nominal model) is ERR_PARAM
with zero torque.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fnnsmc_cg.export import preset_controller

GENERATED = Path(__file__).resolve().parents[1] / "generated"
CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="needs a C compiler")


def _run(c, bundle: Path, tmp: Path):
    ctrl, U = c.name, c.name.upper()
    src = f"""#include <math.h>
#include <stdio.h>
#include <string.h>
#include "{ctrl}.h"
typedef {ctrl}_real R;
static void sample({ctrl}_in *in, int k) {{
    int i;
    double t = (double)k * (double){U}_TS;
    in->t = (R)t;
    for (i = 0; i < {U}_N; ++i) {{
        in->q_des[i] = (R)(0.4 * sin(t + i));
        in->qdot_des[i] = (R)(0.4 * cos(t + i));
        in->qddot_des[i] = (R)(-0.4 * sin(t + i));
        in->q[i] = (R)(0.4 * sin(t + i) + 0.02);
        in->qdot[i] = (R)(0.4 * cos(t + i));
    }}
}}
static void show(const char *label, int s, const {ctrl}_out *out, const {ctrl}_in *in) {{
    int i;
    printf("%s %d", label, s);
    for (i = 0; i < {U}_N; ++i) printf(" %.17g", (double)out->tau[i]);
    for (i = 0; i < {U}_N; ++i) printf(" %.17g", (double)in->q[i]);
    printf("\\n");
}}
int main(void) {{
    static const double modes[] = {{0, 1, 2, 0.5, 3, NAN}};
    {ctrl}_params p;
    {ctrl}_state st;
    {ctrl}_in in;
    {ctrl}_out out;
    int m, k, s;
    for (m = 0; m < 6; ++m) {{
        {ctrl}_params_default(&p);
        p.failsafe = (R)modes[m];
        {ctrl}_init(&st);
        sample(&in, 0);
        in.qdot[0] = (R)NAN;
        s = {ctrl}_step(&p, &in, &st, &out);
        show("first", s, &out, &in);
        {ctrl}_params_default(&p);
        for (k = 0; k < 50; ++k) {{
            sample(&in, k);
            s = {ctrl}_step(&p, &in, &st, &out);
        }}
        show("last_ok", s, &out, &in);
        p.failsafe = (R)modes[m];
        sample(&in, 50);
        in.qdot[0] = (R)NAN;
        s = {ctrl}_step(&p, &in, &st, &out);
        show("failed", s, &out, &in);
    }}
    return 0;
}}
"""
    (tmp / "fs.c").write_text(src)
    subprocess.run([CC, "-std=c99", "-O1", "-Wall", "-Wextra", "-I", str(bundle / "controller"), "fs.c", str(bundle / "controller" / f"{ctrl}.c"),
                    str(bundle / "controller" / f"{ctrl}_kernel.c"), "-o", "fs", "-lm"], check=True, cwd=tmp, capture_output=True)
    out = subprocess.run(["./fs"], cwd=tmp, check=True, capture_output=True, text=True).stdout.split("\n")
    rows = [ln.split() for ln in out if ln]
    n = c.n
    return [(r[0], int(r[1]), np.array(r[2:2 + n], float), np.array(r[2 + n:], float)) for r in rows]


@pytest.mark.slow
@pytest.mark.parametrize("preset,precision", [("paper", "float"), ("paper", "double"), ("pid", "float")])
def test_each_failsafe_mode_gives_its_torque(tmp_path, preset, precision):
    c = preset_controller(preset)
    rows = _run(c, GENERATED / preset / precision, tmp_path)
    has_gravity = c.gravity is not None
    rtol = 1e-5 if precision == "float" else 1e-12
    for m, mode in enumerate((0, 1, 2, 0.5, 3, float("nan"))):
        first, last_ok, failed = rows[3 * m:3 * m + 3]
        assert last_ok[1] == 0
        valid = mode in (0, 1) or (mode == 2 and has_gravity)
        want_status = 1 if valid else 4                     # ERR_INPUT, or ERR_PARAM for the entry itself
        assert first[1] == want_status and np.all(first[2] == 0), (mode, first)     # no OK sample yet: zero
        assert failed[1] == want_status, (mode, failed)
        if not valid or mode == 0:
            want = np.zeros(c.n)
        elif mode == 1:
            want = last_ok[2]
        else:
            want = np.asarray(c.gravity(last_ok[3], c.p0), dtype=float).ravel()
            assert np.all(np.abs(want) > 1.0) and not np.allclose(want, last_ok[2])
        np.testing.assert_allclose(failed[2], want, rtol=rtol, atol=rtol, err_msg=f"mode {mode}")


def test_the_default_is_gravity_with_a_model_and_zero_without():
    for preset, want in (("paper", "2.0f"), ("pid", "0.0f")):
        h = (GENERATED / preset / "float" / "controller" / f"paper_{'fnnsmc' if preset == 'paper' else 'pid'}.c").read_text()
        init = h[h.index("_p0 = {"):h.index("};", h.index("_p0 = {"))]
        assert init.rstrip().endswith(want), init[-40:]
