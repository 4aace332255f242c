"""The fail-safe table of the generated C step (issue 12): each bad case driven through the compiled
bundle, its status and output recorded and checked against the header's contract.

Cases: a nominal sample; an extreme joint angle; a one-sample glitch and the samples until the torque
equals an unglitched controller's again; incoming states out of range (checked against the
controller's Python ``state_check``); NaN and inf inputs and state; an overflowing input; bad
parameters (checked against ``param_lo``/``param_hi``).  :func:`failsafe_rows` gives the rows the
table of ``docs/tutorials/embedded.md`` is made from::

    python -c "from tests.test_bundle_failsafe import print_table; print_table('paper', 'float')"
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.bundle import c_literal
from fnnsmc_cg.export import preset_controller

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="needs a C compiler")

OK, ERR_INPUT, ERR_OUTPUT, ERR_KERNEL, ERR_PARAM, ERR_STATE = range(6)
GLITCH_AT, N_SAMPLES = 100, 300
#: Recovered from the glitch: |tau - tau_unglitched| <= RECOVERED_TOL (1 N m + |tau_unglitched|) on all
#: later samples.  The paused sample's integration and adaptation are not made up, so a small offset stays
#: (the FNN-SMC: P s Ts, about 0.04 N m here); the harness prints the largest offset of the last sample.
RECOVERED_TOL = 1e-2


def _lit(v: float, precision: str) -> str:
    if np.isnan(v):
        return "(R)NAN"
    if np.isinf(v):
        return "(R)INFINITY" if v > 0 else "-(R)INFINITY"
    return c_literal(v, precision)


def _bad_states(c):
    """(label, state) pairs of incoming states that may be outside the range, from x0."""
    x0 = np.asarray(c.x0, dtype=float)
    out = []
    names = c.state_names

    def with_(label, idx, value):
        x = x0.copy()
        x[idx] = value
        out.append((label, x))

    if any(nm.startswith("W[") for nm in names):
        alpha = float(c.params["alpha_w"])
        sl = c.state_slice("W[")
        with_(f"||W|| = 7.07 alpha_w (all W = {alpha:g})", sl, alpha)
    if any(nm.startswith("rho[") for nm in names):
        i = c.state_slice("rho[").start
        with_("rho[0,0] = 0", i, 0.0)
        with_("rho[0,0] = -0.5", i, -0.5)
    if any(nm.startswith("delta[") for nm in names):
        i = c.state_slice("delta[").start
        with_("delta[0,0] = delta_max + 1", i, float(np.max(c.params["delta_max"])) + 1.0)
    for g in ("sigma[", "int_e[", "theta["):
        if any(nm.startswith(g) for nm in names):
            with_(f"{g}0] = 1e6" if g != "theta[" else "theta[0,0] = 1e6", c.state_slice(g).start, 1e6)
    return out


def _bad_params(c):
    """(label, name, value) of parameter changes that are each outside the valid range."""
    names = list(c.param_names)
    lo, hi = np.asarray(c.param_lo, dtype=float), np.asarray(c.param_hi, dtype=float)
    out = [(f"{names[0]} = NaN", names[0], np.nan)]
    for nm in ("Kp[0]", "Ts", "tau_max[0]", "e_max[0]", "alpha_w"):
        if nm in names:
            i = names.index(nm)
            bad = lo[i] - 1.0 if np.isfinite(lo[i]) else (hi[i] + 1.0 if np.isfinite(hi[i]) else None)
            if bad is not None:
                out.append((f"{nm} = {bad:g}", nm, bad))
    if "Ts" in names:
        out.append(("Ts = 0", "Ts", 0.0))
    return out


def _harness(c, precision: str) -> str:
    """C that runs every case and prints ``label, status, tau..., sat, state unchanged`` (tab-separated)."""
    ctrl, U, n = c.name, c.name.upper(), c.n
    big = 3e38 if precision == "float" else 1e308
    lit = lambda v: _lit(v, precision)  # noqa: E731
    cases = []
    # (label, C statements applied to in/st/p before the step)
    cases.append(("nominal sample", ""))
    cases.append(("extreme q[0] = 1e6 rad", "in.q[0] = (R)1e6;"))
    cases.append((f"overflow: q[0] = {big:g}", f"in.q[0] = {lit(big)};"))
    cases.append((f"overflow: qddot_des[0] = {big:g}", f"in.qddot_des[0] = {lit(big)};"))
    cases.append(("NaN input qdot[1]", f"in.qdot[{min(1, n - 1)}] = (R)NAN;"))
    cases.append(("inf input q[0]", "in.q[0] = (R)INFINITY;"))
    cases.append(("NaN state x[0]", "st.x[0] = (R)NAN;"))
    for label, x in _bad_states(c):
        body = " ".join(f"st.x[{i}] = {lit(v)};" for i, v in enumerate(x) if v != c.x0[i])
        cases.append((f"state: {label}", body))
    for label, nm, v in _bad_params(c):
        cases.append((f"param: {label}", f"p.{nm} = {lit(v)};"))
    blocks = []
    for k, (label, body) in enumerate(cases):
        blocks.append(f"""    warm(&p, &st);
    sample(&in, {GLITCH_AT});
    {body}
    memcpy(&before, &st, sizeof st);
    s = {ctrl}_step(&p, &in, &st, &out);
    show("{label}", s, &out, memcmp(&before, &st, sizeof st) == 0);
    {ctrl}_params_default(&p);""")
    return f"""#include <math.h>
#include <stdio.h>
#include <string.h>
#include "{ctrl}.h"
typedef {ctrl}_real R;
static void sample({ctrl}_in *in, int k) {{
    int i;
    double t = (double)k * (double){U}_TS;
    in->t = (R)t;
    for (i = 0; i < {U}_N; ++i) {{
        double w = 1.0 + 0.5 * (double)i;
        in->q_des[i] = (R)(0.5 * sin(w * t));
        in->qdot_des[i] = (R)(0.5 * w * cos(w * t));
        in->qddot_des[i] = (R)(-0.5 * w * w * sin(w * t));
        in->q[i] = (R)(0.5 * sin(w * t) + 0.01 * cos(3.0 * t));
        in->qdot[i] = (R)(0.5 * w * cos(w * t) - 0.03 * sin(3.0 * t));
    }}
}}
static void warm(const {ctrl}_params *p, {ctrl}_state *st) {{
    {ctrl}_in in;
    {ctrl}_out out;
    int k;
    {ctrl}_init(st);
    for (k = 0; k < {GLITCH_AT}; ++k) {{
        sample(&in, k);
        if ({ctrl}_step(p, &in, st, &out) != {U}_OK) printf("warm-up failed\\n");
    }}
}}
static void show(const char *label, int s, const {ctrl}_out *out, int unchanged) {{
    int i;
    printf("%s\\t%d\\t", label, s);
    for (i = 0; i < {U}_N; ++i) printf("%s%.9g", i ? "," : "", (double)out->tau[i]);
    printf("\\t%lu\\t%d\\n", (unsigned long)out->sat, unchanged);
}}
int main(void) {{
    {ctrl}_params p;
    {ctrl}_state st, before, ref;
    {ctrl}_in in;
    {ctrl}_out out, rout;
    int s, k, i, last_diff = -1;
    double peak = 0, offset = 0;
    {ctrl}_params_default(&p);
{chr(10).join(blocks)}
    /* the glitch: q[0] = 1e6 on sample GLITCH_AT only, against an unglitched twin */
    {ctrl}_init(&st);
    {ctrl}_init(&ref);
    for (k = 0; k < {N_SAMPLES}; ++k) {{
        int sr, sg;
        sample(&in, k);
        sr = {ctrl}_step(&p, &in, &ref, &rout);
        if (k == {GLITCH_AT}) in.q[0] = (R)1e6;
        sg = {ctrl}_step(&p, &in, &st, &out);
        if (k == {GLITCH_AT}) {{
            for (i = 0; i < {U}_N; ++i) if (fabs((double)out.tau[i]) > peak) peak = fabs((double)out.tau[i]);
            printf("glitch sample\\t%d\\t", sg);
            for (i = 0; i < {U}_N; ++i) printf("%s%.9g", i ? "," : "", (double)out.tau[i]);
            printf("\\t%lu\\t0\\n", (unsigned long)out.sat);
        }}
        for (i = 0; i < {U}_N; ++i) {{
            double d = fabs((double)out.tau[i] - (double)rout.tau[i]);
            if (sr != sg || !(d <= {RECOVERED_TOL} * (1.0 + fabs((double)rout.tau[i])))) last_diff = k;
        }}
    }}
    for (i = 0; i < {U}_N; ++i) {{
        double d = fabs((double)out.tau[i] - (double)rout.tau[i]);
        if (d > offset) offset = d;
    }}
    printf("recovery\\t%d\\t%g,%g\\t0\\t%d\\n", last_diff < 0 ? 0 : last_diff - {GLITCH_AT} + 1, peak, offset,
           {N_SAMPLES} - {GLITCH_AT});
    return 0;
}}
"""


def failsafe_rows(preset: str, precision: str, tmp: Path):
    """Compile the harness against ``generated/<preset>/<precision>`` and return its rows
    ``(label, status, tau tuple, sat mask, state unchanged)``."""
    c = preset_controller(preset)
    bundle = GENERATED / preset / precision
    (tmp / "failsafe.c").write_text(_harness(c, precision))
    exe = tmp / "failsafe"
    subprocess.run([CC, "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-I", str(bundle / "controller"), "failsafe.c",
                    str(bundle / "controller" / f"{c.name}.c"), str(bundle / "controller" / f"{c.name}_kernel.c"), "-o", str(exe), "-lm"],
                   check=True, cwd=tmp, capture_output=True)
    out = subprocess.run([str(exe)], cwd=tmp, capture_output=True, text=True, check=True).stdout
    rows = []
    for ln in out.splitlines():
        label, status, tau, sat, unchanged = ln.split("\t")
        rows.append((label, int(status), tuple(float(v) for v in tau.split(",")), int(sat), unchanged == "1"))
    return c, rows


def print_table(preset: str = "paper", precision: str = "float") -> None:
    """Print the fail-safe table as Markdown (for ``docs/tutorials/embedded.md``)."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        _, rows = failsafe_rows(preset, precision, Path(tmp))
    print("| case | status | tau [N m] | sat | state unchanged |\n|---|---|---|---|---|")
    for label, status, tau, sat, unchanged in rows:
        if label == "recovery":
            print(f"| glitch: the first sample after it from which tau stays within {RECOVERED_TOL:g} (1 + \\|tau\\|) of the unglitched "
                  f"controller's | {int(status)} | peak \\|tau\\| {tau[0]:.4g} at the glitch, {tau[1]:.3g} offset at "
                  f"the last sample | | |")
            continue
        print(f"| {label.replace('|', chr(92) + '|')} | {status} | {', '.join(f'{v:.4g}' for v in tau)} | {sat} | {'yes' if unchanged else 'no'} |")


@pytest.mark.parametrize("preset,precision", [("paper", "float"), ("pid", "double")])
@pytest.mark.slow
def test_failsafe_table(preset, precision, tmp_path):
    c, rows = failsafe_rows(preset, precision, tmp_path)
    by = {r[0]: r for r in rows}
    groups = {nm.split("[", 1)[0] for nm in c.param_names}
    p0 = np.asarray(c.p0, dtype=float)
    tau_max = p0[[c.param_names.index(f"tau_max[{i}]") for i in range(c.n)]] if "tau_max" in groups else None

    # the fail-safe output (the default of params.failsafe): GRAVITY at the last good q (the warm-up's
    # last sample) with a nominal model, else ZERO
    if c.gravity is not None:
        t = (GLITCH_AT - 1) * float(c.Ts)
        w = 1.0 + 0.5 * np.arange(c.n)
        q_good = 0.5 * np.sin(w * t) + 0.01 * np.cos(3.0 * t)
        if precision == "float":
            q_good = q_good.astype(np.float32).astype(float)
        tau_fs = np.asarray(c.gravity(q_good, p0), dtype=float).ravel()
        assert np.all(np.abs(tau_fs) > 1.0)           # not zero: the check below can tell them apart
    else:
        tau_fs = np.zeros(c.n)

    def failed(label, status):
        _, s, tau, sat, unchanged = by[label]
        assert s == status, (label, s)
        np.testing.assert_allclose(tau, tau_fs, rtol=1e-5, atol=1e-6, err_msg=label)
        assert sat == 0 and unchanged, by[label]

    assert by["nominal sample"][1] == OK and not by["nominal sample"][4]
    for label in ("NaN input qdot[1]", "inf input q[0]", "NaN state x[0]"):
        failed(label, ERR_INPUT)
    for label, s, tau, sat, unchanged in rows:
        if label.startswith("param: "):
            failed(label, ERR_PARAM)
        if label.startswith("overflow") or label == "extreme q[0] = 1e6 rad":
            # either caught (ERR_OUTPUT, tau = 0) or a finite torque, inside the limits when there are limits
            assert s in (OK, ERR_OUTPUT), (label, s)
            if s == ERR_OUTPUT:
                failed(label, ERR_OUTPUT)
            else:
                assert np.all(np.isfinite(tau)), (label, tau)
                if tau_max is not None:
                    assert np.all(np.abs(tau) <= tau_max * (1 + 1e-6)), (label, tau, tau_max)
                    if label == "extreme q[0] = 1e6 rad":
                        assert sat & 1, (label, sat)  # joint 0 saturated
    # out-of-range states: the C agrees with the Python state_check on every case
    bad = dict(_bad_states(c))
    assert bad, "no out-of-range state case for this controller"
    for label, x in bad.items():
        row = by[f"state: {label}"]
        in_range = c.state_check is None or float(c.state_check(x, p0)) == 1.0
        if in_range:
            assert row[1] in (OK, ERR_OUTPUT), row
        else:
            failed(row[0], ERR_STATE)
    rec = by["recovery"]
    if "e_max" in groups and "dtau_max" in groups and np.all(np.isinf(p0[[c.param_names.index(f"dtau_max[{i}]")
                                                                      for i in range(c.n)]])):
        # safety layer, rate limit off: the sample after the glitch is already the unglitched torque
        assert rec[1] <= 1, rec


def _param_cases(c):
    """Parameter vectors around every entry's bounds, and each order constraint's edge."""
    p0 = np.asarray(c.p0, dtype=float)
    cases = [p0.copy()]
    for i in range(len(p0)):
        lo, hi = float(c.param_lo[i]), float(c.param_hi[i])
        for v in {lo, np.nextafter(lo, np.inf), lo - 1.0, hi, np.nextafter(hi, -np.inf), hi + 1.0,
                  np.inf, -np.inf, np.nan, 0.0}:
            p = p0.copy()
            p[i] = v
            cases.append(p)
    for i, j, _ in getattr(c, "param_order", ()):
        for v in (p0[j], np.nextafter(p0[j], -np.inf), np.nextafter(p0[j], np.inf)):
            p = p0.copy()
            p[i] = v
            cases.append(p)
    return cases


@pytest.mark.parametrize("preset", ["paper", "af"])
@pytest.mark.slow
def test_c_parameter_check_equals_check_params(preset, tmp_path):
    """The C step's ERR_PARAM is exactly Controller.check_params's ConfigError, on every edge case."""
    from codegen.bundle import firmware_controller
    from fnnsmc_cg.export import build_bundle
    from symbolic.errors import ConfigError
    c = firmware_controller(preset_controller(preset))     # the firmware's ranges: tau_max finite
    bundle = tmp_path / "b"
    build_bundle(preset, "double").write(bundle)
    cases = _param_cases(c)
    rows = ",\n".join("{" + ", ".join(_lit(v, "double") for v in p) + "}" for p in cases)
    (tmp_path / "pc.c").write_text(f"""#include <math.h>
#include <stdio.h>
#include <string.h>
#include "{c.name}.h"
typedef {c.name}_real R;
static const R cases[{len(cases)}][{c.name.upper()}_N_PARAMS] = {{
{rows}
}};
int main(void) {{
    int k;
    for (k = 0; k < {len(cases)}; ++k) {{
        {c.name}_params p;
        {c.name}_state st;
        {c.name}_in in;
        {c.name}_out out;
        memset(&in, 0, sizeof in);
        {c.name}_params_default(&p);
        memcpy(&p, cases[k], sizeof cases[k]);  /* the kernel's entries; failsafe its default */
        {c.name}_init(&st);
        printf("%d\\n", {c.name}_step(&p, &in, &st, &out));
    }}
    return 0;
}}
""")
    subprocess.run([CC, "-std=c99", "-O0", "-I", str(bundle / "controller"), "pc.c", str(bundle / "controller" / f"{c.name}.c"),
                    str(bundle / "controller" / f"{c.name}_kernel.c"), "-o", "pc", "-lm"], check=True, cwd=tmp_path,
                   capture_output=True)
    statuses = [int(s) for s in subprocess.run(["./pc"], cwd=tmp_path, capture_output=True, text=True,
                                               check=True).stdout.split()]
    n_bad = 0
    for p, s in zip(cases, statuses):
        try:
            c.check_params(p)
            valid = True
        except ConfigError:
            valid, n_bad = False, n_bad + 1
        assert (s == ERR_PARAM) == (not valid), (dict(zip(c.param_names, p)), s)
    assert n_bad > len(c.param_names)  # the cases do reach both sides
