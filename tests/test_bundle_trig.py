"""The reduction of sin/cos arguments in the controller's kernel (issue 24, item 3), on the host.

``casadi_trig_arg`` as the bundle writes it, compiled with the kernel's flags: an argument in
``[-pi, pi]`` passes bit for bit; beyond, ``sin``/``cos`` of the reduced argument equal the
double-precision ``sin``/``cos`` of the same float within a few ulp of 1 (up to 4e5 rad in float,
the range of exact ``k C1``); NaN stays NaN.  And the controller's kernel reduces every
sin/cos call and no other (the linear terms see the unwrapped angle).
"""
from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from codegen.bundle import reduce_trig_arguments
from symbolic.errors import ConfigError

CC = shutil.which("gcc") or shutil.which("cc")

SRC = """#include <math.h>
#define casadi_real {real}
#define casadi_int int
"""


def _program(precision: str) -> str:
    real = precision
    fn = "sinf" if precision == "float" else "sin"
    body = reduce_trig_arguments(SRC.format(real=real) + "static void f(casadi_real* r, casadi_real a0) {\n"
                                 f"  casadi_real a1;\n  a1={fn}(a0);\n  r[0]=a1;\n}}\n", precision)
    return body + f"""#include <stdio.h>
#include <stdlib.h>
#include <math.h>
int main(int argc, char **argv) {{
    int i;
    (void)argc;
    for (i = 1; argv[i]; ++i) {{
        casadi_real x = ({real})strtod(argv[i], 0), r = casadi_trig_arg(x);
        printf("%.17g %.17g %.17g\\n", (double)r, (double)sin{"f" if real == "float" else ""}(r),
               (double)cos{"f" if real == "float" else ""}(r));
    }}
    (void)f;
    return 0;
}}
"""


@pytest.mark.skipif(CC is None, reason="needs a C compiler")
@pytest.mark.parametrize("precision", ["float", "double"])
def test_reduced_argument_gives_the_same_sine(tmp_path, precision):
    (tmp_path / "t.c").write_text(_program(precision))
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "t.c", "-o", "t",
                    "-lm"], cwd=tmp_path, check=True, capture_output=True)
    rng = np.random.default_rng(5)
    ft = np.float32 if precision == "float" else np.float64
    small = np.concatenate([rng.uniform(-np.pi, np.pi, 40), [0.0, -0.0, 3.14159, -3.14159]]).astype(ft)
    large = np.concatenate([rng.uniform(-4e5, 4e5, 40), [100.0, 250.0, 1e4, -1e4, 7.0, -7.0]]).astype(ft)
    xs = np.concatenate([small, large])
    out = subprocess.run([str(tmp_path / "t"), *(repr(float(x)) for x in xs), "nan", "1e30"], capture_output=True,
                         text=True, check=True).stdout.split("\n")
    rows = np.array([[float(v) for v in ln.split()] for ln in out[:len(xs)]])
    r, s, c = rows.T
    np.testing.assert_array_equal(r[:len(small)].astype(ft), small)            # [-pi, pi]: x itself
    assert np.all(np.abs(r) <= np.pi * (1 + 1e-6))
    # the reference: sin/cos in double of the float x (exact reduction of the stored value); in float
    # the reduction's error grows with k (k ulp(C2)/2 + ulp(k C2)/2: 1.5e-5 rad at 4e5 rad, where
    # the ulp of x itself is 0.03 rad), near pi it is 1 ulp of the result
    atol = np.where(np.abs(xs) <= np.pi, 4e-7, 2e-5) if precision == "float" else 1e-12
    ref = xs.astype(np.float64)
    assert np.all(np.abs(s - np.sin(ref)) <= atol) and np.all(np.abs(c - np.cos(ref)) <= atol)
    nan_row, huge_row = (ln.split() for ln in out[len(xs):len(xs) + 2])
    assert nan_row[0] == "nan" or nan_row[0] == "-nan"
    assert float(huge_row[0]) == 0.0          # 1e30 rad: beyond the rounding's range, x * 0



def test_every_trig_call_is_reduced_and_nothing_else():
    src = SRC.format(real="float") + "  a1=sinf(a0);\n  a2=cosf(a0);\n  a3=expf(a0);\n  a4=(a0*a1);\n"
    out = reduce_trig_arguments(src, "float")
    assert "a1=sinf(casadi_trig_arg(a0));" in out and "a2=cosf(casadi_trig_arg(a0));" in out
    assert "a3=expf(a0);" in out and "a4=(a0*a1);" in out
    assert out.index("static casadi_real casadi_trig_arg") > out.index("#define casadi_int")
    assert reduce_trig_arguments("  a3=expf(a0);\n", "float") == "  a3=expf(a0);\n"      # no trig: unchanged
    with pytest.raises(ConfigError, match="casadi_int"):
        reduce_trig_arguments("  a1=sin(a0);\n", "double")


def test_the_controller_kernels_reduce_their_trig_and_the_sim_kernels_do_not():
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "generated" / "paper"
    for precision, fn in (("float", "sinf"), ("double", "sin")):
        kernel = (root / precision / "controller" / "paper_fnnsmc_kernel.c").read_text()
        calls = re.findall(r"=(?:sin|cos)f?\(([^;]*)\);", kernel)
        assert calls and all(c.startswith("casadi_trig_arg(") for c in calls)
        assert f"={fn}(a" not in kernel
        sim = (root / precision / "sim" / "sim_kernels.c").read_text()
        assert "casadi_trig_arg" not in sim


@pytest.mark.skipif(CC is None, reason="needs a C compiler")
def test_inline_exponential_is_within_two_ulp_of_exp(tmp_path):
    from codegen.bundle import fast_exponentials
    body = fast_exponentials(SRC.format(real="float") + "static void f(casadi_real* r, casadi_real a0) {\n"
                             "  casadi_real a1;\n  a1=expf(a0);\n  r[0]=a1;\n}\n")
    assert "a1=casadi_exp_r(a0);" in body
    (tmp_path / "e.c").write_text(body + """#include <stdio.h>
#include <stdlib.h>
int main(int argc, char **argv) {
    int i;
    (void)argc;
    (void)f;
    for (i = 1; argv[i]; ++i) {
        float x = strtof(argv[i], 0);
        printf("%.9g\\n", (double)casadi_exp_r(x));
    }
    return 0;
}
""")
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "e.c", "-o", "e",
                    "-lm"], cwd=tmp_path, check=True, capture_output=True)
    rng = np.random.default_rng(2)
    xs = np.concatenate([rng.uniform(-87, 88, 300), rng.uniform(-3, 0, 300), [0.0, -1e-8, 1e-8, -86.9, 87.9]])
    xs = xs.astype(np.float32)
    out = subprocess.run([str(tmp_path / "e"), *(repr(float(x)) for x in xs), "-90", "nan", "89"],
                         capture_output=True, text=True, check=True).stdout.split()
    got = np.array([float(v) for v in out[:len(xs)]])
    ref = np.exp(xs.astype(np.float64))
    ulp = np.spacing(ref.astype(np.float32)).astype(np.float64)
    assert np.all(np.abs(got - ref) <= 2 * ulp), np.max(np.abs(got - ref) / ulp)
    assert float(out[len(xs)]) == 0.0 and out[len(xs) + 1] in ("nan", "-nan") and float(out[len(xs) + 2]) > 4e38
