"""Parameter changes that cannot lock the controller (issue 24, item 1): the generated
``<ctrl>_params_apply`` and the double-buffered ``<ctrl>_param_bank``, driven through the compiled
bundle by a C harness.

Each case warms the controller up for 100 samples, then lowers one bound of the state below the
learned state (``sigma_max[i]`` / ``int_e_max[i]`` to half of ``|sigma_i|``, ``alpha_w`` to half of
``||W||``, ``rho_min`` above every width, the centre box narrowed to its middle half).  Written
directly into the parameters, the next step returns ``ERR_STATE`` (the lock the issue found);
through ``params_apply`` (and through the bank) it returns ``OK`` from the next sample on, and the
projected state is the Python ``state_project`` of the same state and passes ``state_check``.
"""
from __future__ import annotations

import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.bundle import bundle_sources
from fnnsmc_cg.export import preset_controller

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="needs a C compiler")
OK, ERR_STATE = 0, 5
WARM, AFTER = 100, 50


def _cases(c):
    """(label, C statements that lower bounds in q from the warmed-up state st) of the controller."""
    names, states = list(c.param_names), list(c.state_names)
    P = lambda nm: f"Q[{names.index(nm)}]"  # noqa: E731
    X = lambda nm: f"st.x[{states.index(nm)}]"  # noqa: E731
    out = []
    for integ, bound in (("sigma", "sigma_max"), ("int_e", "int_e_max")):
        for i in range(c.n):
            if f"{bound}[{i}]" in names:
                out.append((f"{bound}[{i}] = |{integ}[{i}]|/2",
                            f"{P(f'{bound}[{i}]')} = (R)(fabs((double){X(f'{integ}[{i}]')}) * 0.5);"))
    for i in range(c.n):
        th = [k for k, nm in enumerate(states) if nm.startswith(f"theta[{i},")]
        if th and f"theta_max[{i}]" in names:
            out.append((f"theta_max[{i}] = max|theta[{i},:]|/2",
                        f"{{ double m = 0; int k; for (k = {th[0]}; k <= {th[-1]}; ++k) "
                        f"if (fabs((double)st.x[k]) > m) m = fabs((double)st.x[k]); "
                        f"{P(f'theta_max[{i}]')} = (R)(0.5 * m); }}"))
    w = [k for k, nm in enumerate(states) if nm.startswith("W[")]
    if w and "alpha_w" in names:
        out.append(("alpha_w = ||W||/2", f"{{ double ss = 0; int k; for (k = {w[0]}; k <= {w[-1]}; ++k) "
                                         f"ss += (double)st.x[k] * (double)st.x[k]; "
                                         f"{P('alpha_w')} = (R)(0.5 * sqrt(ss)); }}"))
    r = [k for k, nm in enumerate(states) if nm.startswith("rho[")]
    if r and "rho_min" in names:
        out.append(("rho_min = max(rho) + 0.05", f"{{ double m = -1e30; int k; for (k = {r[0]}; k <= {r[-1]}; ++k) "
                                                 f"if ((double)st.x[k] > m) m = (double)st.x[k]; "
                                                 f"{P('rho_min')} = (R)(m + 0.05); }}"))
    if any(nm.startswith("delta[") for nm in states) and "delta_min[0]" in names:
        m = int(c.params["m"])
        n_in = sum(1 for nm in states if nm.startswith("delta[") and nm.endswith(",0]"))
        d0 = states.index("delta[0,0]")
        for j in range(n_in):
            if f"delta_min[{j}]" not in names:
                continue
            out.append((f"centre box {j} narrowed to its middle half",
                        f"{{ double lo = 1e30, hi = -1e30; int k; for (k = 0; k < {m}; ++k) {{ "
                        f"double v = (double)st.x[{d0 + j * m} + k]; if (v < lo) lo = v; if (v > hi) hi = v; }} "
                        f"{P(f'delta_min[{j}]')} = (R)(lo + 0.25 * (hi - lo)); "
                        f"{P(f'delta_max[{j}]')} = (R)(hi - 0.25 * (hi - lo)); }}"))
    return out


def _harness(c, precision: str) -> str:
    ctrl, U = c.name, c.name.upper()
    fmt = "%.9g" if precision == "float" else "%.17g"
    blocks = []
    for label, body in _cases(c):
        blocks.append(f"""    warm(&p, &st);
    q = p;
    {body}
    x = st;
    sample(&in, {WARM});
    direct = {ctrl}_step(&q, &in, &x, &out);
    before = st;
    applied = {ctrl}_params_apply(&q, &a, &st);
    n_ok = 0;
    for (k = 0; k < {AFTER}; ++k) {{ sample(&in, {WARM} + k); n_ok += {ctrl}_step(&a, &in, &st, &out) == {U}_OK; }}
    {ctrl}_bank_init(&bank, &p);
    x = before;
    staged = {ctrl}_bank_stage(&bank, &q);
    busy = {ctrl}_bank_stage(&bank, &q);
    sample(&in, {WARM});
    banked = {ctrl}_bank_step(&bank, &in, &x, &out);
    printf("%s\\t%d\\t%d\\t%d\\t%d\\t%d\\t%d\\t", "{label}", direct, applied, n_ok, staged, busy, banked);
    show(&before, &q);""")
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
        in->q[i] = (R)(0.5 * sin(w * t) + 0.05 * cos(3.0 * t) + 0.05);
        in->qdot[i] = (R)(0.5 * w * cos(w * t) - 0.15 * sin(3.0 * t));
    }}
}}
static void warm(const {ctrl}_params *p, {ctrl}_state *st) {{
    {ctrl}_in in;
    {ctrl}_out out;
    int k;
    {ctrl}_init(st);
    for (k = 0; k < {WARM}; ++k) {{
        sample(&in, k);
        if ({ctrl}_step(p, &in, st, &out) != {U}_OK) printf("warm-up failed\\n");
    }}
}}
static void show(const {ctrl}_state *before, const {ctrl}_params *q) {{
    const R *Q = (const R *)(const void *)q;
    int i;
    for (i = 0; i < {U}_N_STATE; ++i) printf("%s{fmt}", i ? "," : "", (double)before->x[i]);
    printf("\\t");
    for (i = 0; i < {U}_N_PARAMS; ++i) printf("%s{fmt}", i ? "," : "", (double)Q[i]);
    printf("\\n");
}}
int main(void) {{
    {ctrl}_params p, q, a;
    {ctrl}_state st, x, before, same;
    {ctrl}_param_bank bank;
    {ctrl}_in in;
    {ctrl}_out out;
    R *Q = (R *)(void *)&q;
    int direct, applied, staged, busy, banked, n_ok, k;
    {ctrl}_params_default(&p);
    /* the same set applied again keeps the state bit for bit */
    warm(&p, &st);
    same = st;
    printf("same\\t%d\\t%d\\n", {ctrl}_params_apply(&p, &p, &st), memcmp(&same, &st, sizeof st) == 0);
{chr(10).join(blocks)}
    return 0;
}}
"""


def apply_rows(c, bundle: Path, precision: str, tmp: Path):
    """Compile the harness against ``bundle`` and return (same-set row, case rows)."""
    (tmp / "apply.c").write_text(_harness(c, precision))
    exe = tmp / "apply"
    subprocess.run([CC, "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-I", str(bundle / "controller"), "apply.c",
                    str(bundle / "controller" / f"{c.name}.c"), str(bundle / "controller" / f"{c.name}_kernel.c"), "-o", str(exe), "-lm"],
                   check=True, cwd=tmp, capture_output=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.splitlines()
    same = lines[0].split("\t")
    rows = []
    for ln in lines[1:]:
        label, *codes, x, q = ln.split("\t")
        rows.append((label, [int(v) for v in codes], np.array(x.split(","), float), np.array(q.split(","), float)))
    return (int(same[1]), int(same[2])), rows


@pytest.mark.parametrize("preset,precision", [("paper", "float"), ("paper", "double"), ("pid", "float"),
                                              ("af", "float"), ("ct", "float")])
@pytest.mark.slow
def test_lowering_each_bound_mid_run_gives_status_ok_from_the_next_sample(tmp_path, preset, precision):
    from fnnsmc_cg.export import build_bundle
    c = preset_controller(preset)
    bundle = GENERATED / preset / precision
    if not bundle.is_dir():                                  # not checked in: generated here
        bundle = tmp_path / "bundle"
        build_bundle(preset, precision).write(bundle)
    same, rows = apply_rows(c, bundle, precision, tmp_path)
    assert same == (OK, 1)
    expected = {lbl for lbl, _ in _cases(c)}
    assert {r[0] for r in rows} == expected and len(rows) >= {"paper": 6}.get(preset, 2)
    locked = 0
    for label, (direct, applied, n_ok, staged, busy, banked), x, q in rows:
        if float(c.state_check(x, q)) == 1.0:
            assert direct == OK, label              # nothing learned beyond the bound (CT's int_e stays 0)
        else:
            assert direct == ERR_STATE, label       # written directly: the lock of issue 24
            locked += 1
        assert applied == OK and n_ok == AFTER, label
        assert (staged, busy, banked) == (OK, 6, OK), label
        xp = np.array(c.state_project(x, q)).ravel()
        assert float(c.state_check(xp, q)) == 1.0, label
        assert np.array_equal(np.array(c.state_project(xp, q)).ravel(), xp), label   # idempotent
    assert locked >= (0 if preset == "ct" else 2), rows


@pytest.mark.slow
def test_without_the_projection_the_applied_set_still_locks(tmp_path):
    """The mutation: a bundle whose controller has no ``state_project`` (apply only validates)."""
    c = preset_controller("pid")
    from fnnsmc_cg.export import build_bundle
    ref = build_bundle("pid", "float")
    mutated = dataclasses.replace(c, state_project=None)
    import casadi as ca
    sc = ca.Function("sine_ref", [ca.SX.sym("t")], [ca.SX.zeros(c.n), ca.SX.zeros(c.n), ca.SX.zeros(c.n)])
    dist = ca.Function("no_dist", [ca.SX.sym("t")], [ca.SX.zeros(c.n)])
    from symbolic.model.robot import paper_arm
    b = bundle_sources(mutated, paper_arm(), sc, dist, q0=np.zeros(c.n), qdot0=np.zeros(c.n), duration=0.1,
                       n_sub=1, precision="float")
    d = tmp_path / "b"
    b.write(d)
    assert ref.files[f"{c.name}.c"] != b.files[f"{c.name}.c"]
    _, rows = apply_rows(c, d, "float", tmp_path)
    assert rows and all(codes[1] == OK and codes[2] == 0 for _, codes, _, _ in rows)
