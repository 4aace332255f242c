"""The embedded C bundle in generated/: reproducible, warning-free, heap- and global-free, float really
float, and its C-only closed loop equal to the Python simulation."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from codegen.bundle import bundle_sources
from codegen.precision import MATH_FUNCTIONS
from fnnsmc_cg import presets
from fnnsmc_cg.export import BUNDLE_PRESETS, CHECKED_IN, build_bundle, preset_controller
from fnnsmc_cg.cli import main as cli_main
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import simulate
from symbolic.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None or shutil.which("make") is None, reason="needs a C compiler and make")
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Werror"]
#: The strict warnings (and the prototype ones, issue 12) without optimisation: the object-level
#: checks (undefined math symbols, no mutable data) hold at -O0 as well, and it compiles 3x faster.
STRICT_O0 = ["-std=c99", "-O0", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion",
             "-Wmissing-prototypes", "-Wstrict-prototypes", "-Werror"]
IDS = [f"{p}-{r}" for p, r in CHECKED_IN]
SAN_O0 = "-std=c99 -O0 -fsanitize=address,undefined -fno-sanitize-recover=all -Wall -Wextra -Wpedantic -Werror"


def _read_csv(path: Path):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:] if not ln.startswith("#")])
    final = [ln for ln in lines if ln.startswith("# x_final")]
    return header, rows, np.array([float(v) for v in final[0].split(",")[1:]])


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Each checked-in bundle copied to a tmp dir, built by its Makefile (strict flags) and run."""
    out = {}
    for preset, precision in CHECKED_IN:
        d = tmp_path_factory.mktemp(f"{preset}-{precision}")
        shutil.copytree(GENERATED / preset / precision, d, dirs_exist_ok=True)
        subprocess.run(["make", "--no-print-directory", f"CC={CC}"], check=True, cwd=d, capture_output=True)
        run = subprocess.run(["build/sim", "build/trajectory.csv"], check=True, cwd=d, capture_output=True, text=True)
        (d / "build" / "stdout.txt").write_text(run.stdout)
        out[(preset, precision)] = d
    return out


@pytest.mark.parametrize("preset,precision", CHECKED_IN, ids=IDS)
@pytest.mark.slow
def test_regenerated_bundle_is_byte_identical(preset, precision, tmp_path, capsys):
    rc = cli_main(["codegen", "--preset", preset, "--precision", precision, "--out", str(tmp_path / "b")])
    assert rc == 0
    checked = GENERATED / preset / precision
    new = sorted(str(p.relative_to(tmp_path / "b")) for p in (tmp_path / "b").rglob("*") if p.is_file())
    assert new == sorted(str(p.relative_to(checked)) for p in checked.rglob("*") if p.is_file())
    assert any(n.startswith("controller/") for n in new) and "Makefile" in new     # the folders of the layout
    for name in new:
        assert (tmp_path / "b" / name).read_bytes() == (checked / name).read_bytes(), \
            f"generated/{preset}/{precision}/{name} is stale: run fnnsmc-cg codegen --preset {preset} " \
            f"--precision {precision} --out generated/{preset}/{precision}"
    text = "".join((checked / n).read_text() for n in new)
    assert str(ROOT) not in text and "/tmp/" not in text and str(Path.home()) + "/" not in text


@pytest.mark.parametrize("preset", ["paper", "pid"])
@pytest.mark.slow
def test_c_closed_loop_equals_python_simulation(preset, built):
    """main.c (double) vs simulate(..., backend="vm"): every recorded column and the final state.

    Tolerance atol = rtol = 1e-9: both evaluate the same IEEE-754 double operations in the same
    order (main.c's RK4 mirrors symbolic.control.closed_loop.rk4_hold term by term, the plant, reference and
    disturbance are the same generated expressions, the same glibc libm); measured difference 0.0.
    The margin covers a platform that contracts a*b+c into FMA: a rounding-level difference that
    the sign() friction and sliding terms can amplify along 10^4 samples, but not to 1e-9 here.
    """
    header, rows, x_final = _read_csv(built[(preset, "double")] / "build" / "trajectory.csv")
    res = simulate(BUNDLE_PRESETS[preset], "nominal", backend="vm")
    py = np.column_stack([res.t, res.q, res.qdot, res.q_des, res.qdot_des, res.tau, res.log])
    assert rows.shape == py.shape
    assert header[-len(res.log_names):] == list(res.log_names)
    np.testing.assert_allclose(rows, py, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(x_final, res.x_final, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("preset", ["paper", "pid"])
@pytest.mark.slow
def test_float_trajectory_drift(preset, built):
    """The float build differs from the double one, and stays close to it.

    Bounds: |q_float - q_double| <= 1e-4 rad, |tau| drift <= 0.5 N m.  Measured over the 10 s
    nominal run: paper 1.3e-6 rad, 4.9e-6 rad/s, 1.8e-3 N m; pid 1.5e-6 rad, 2.1e-3 N m (float
    epsilon 6e-8 times the O(10) gains and O(100) N m torques, plus the switching terms sgn(s) and
    the plant's sign friction, which can turn a rounding difference of s or qdot near 0 into a
    torque step of Ks = 0.09 N m for a sample: hence the wide tau bound); the bounds leave a factor
    of about 80 on q.  The lower bound checks that the float bundle is not the double one; that it
    computes in float is checked by its -Wdouble-promotion -Werror build, by nm (no double libm
    routine) and on the Cortex-M4F by the absence of soft-double helpers (test_cross).
    """
    _, d, xd = _read_csv(built[(preset, "double")] / "build" / "trajectory.csv")
    _, f, xf = _read_csv(built[(preset, "float")] / "build" / "trajectory.csv")
    assert d.shape == f.shape
    dq = np.abs(f[:, 1:3] - d[:, 1:3]).max()
    dtau = np.abs(f[:, 9:11] - d[:, 9:11]).max()
    assert 1e-8 < dq < 1e-4, dq
    assert dtau < 0.5, dtau
    np.testing.assert_allclose(xf[:2], xd[:2], atol=1e-4, rtol=0)  # final positions [rad], as above


def _objects(bundle: Path, tmp: Path, flags):
    objs = []
    for c in sorted(bundle.rglob("*.c")):
        if c.parent.name in ("bench", "fuzz", "pil"):  # the harnesses: not of the controller or the loop
            continue
        o = tmp / (c.stem + ".o")
        subprocess.run([CC, *flags, "-Icontroller", "-Isim", "-c", str(c), "-o", str(o)], check=True, cwd=bundle,
                       capture_output=True)
        objs.append(o)
    return objs


def _nm(obj: Path, *extra) -> list[tuple[str, str]]:
    out = subprocess.run(["nm", *extra, str(obj)], check=True, cwd=obj.parent, capture_output=True, text=True).stdout
    return [(ln.split()[-2], ln.split()[-1]) for ln in out.splitlines() if ln.strip()]


@pytest.mark.parametrize("preset", ["paper", "pid"])
@pytest.mark.slow
def test_float_objects_call_no_double_math(preset, tmp_path):
    bundle = GENERATED / preset / "float"
    for o in _objects(bundle, tmp_path, STRICT_O0):
        undefined = {name for _, name in _nm(o, "-u")}
        assert not undefined & set(MATH_FUNCTIONS), (o.name, undefined & set(MATH_FUNCTIONS))
    double = {name for o in _objects(GENERATED / preset / "double", tmp_path, STRICT_O0) for _, name in _nm(o, "-u")}
    if preset == "paper":  # the check can fail: the double build does call sin/exp/sqrt
        assert {"exp", "sqrt"} <= double


@pytest.mark.parametrize("preset,precision", CHECKED_IN, ids=IDS)
@pytest.mark.slow
def test_controller_has_no_heap_io_or_mutable_globals(preset, precision, tmp_path):
    bundle = GENERATED / preset / precision
    ctrl = preset_controller(preset).name
    srcs = [bundle / "controller" / f"{ctrl}.c", bundle / "controller" / f"{ctrl}_kernel.c"]
    text = "\n".join(s.read_text() for s in srcs)
    for word in ("malloc", "calloc", "realloc", "free(", "printf", "FILE", "stdio.h"):
        assert word not in text, word
    for src in srcs:
        o = tmp_path / (src.stem + ".o")
        subprocess.run([CC, *STRICT_O0, "-c", src.name, "-o", str(o)], check=True, cwd=src.parent, capture_output=True)
        kinds = {kind for kind, _ in _nm(o, "--defined-only")}
        # T/t code, R/r read-only data (CasADi's static const tables, the initial state); no
        # B/b/D/d/C/G/g/S/s (bss, data, common, small data) = no mutable global or static state
        assert kinds <= set("TtRr"), (src.name, kinds)


def test_header_documents_sizes_and_layout():
    c = preset_controller("paper")
    h = (GENERATED / "paper" / "double" / "controller" / f"{c.name}.h").read_text()
    U = c.name.upper()
    assert f"#define {U}_N_STATE {c.n_state} " in h and f"#define {U}_N_LOG {c.n_log} " in h
    assert f"#define {U}_N {c.n} " in h
    for name in (c.state_names[0], c.state_names[-1], *c.log_names):
        assert name in h
    for group in ("SIGMA", "W", "DELTA", "RHO"):
        assert f"#define {U}_STATE_{group} {c.state_slice(group.lower() + '[' if group != 'W' else 'W[').start}" in h


@pytest.mark.slow
def test_sim_arguments(built):
    d = built[("pid", "double")]
    ok = subprocess.run(["build/sim", "build/short.csv", "0.5"], cwd=d, capture_output=True, text=True)
    assert ok.returncode == 0
    _, rows, _ = _read_csv(d / "build" / "short.csv")
    assert rows.shape[0] == 500
    bad = subprocess.run(["build/sim", "build/x.csv", "-1"], cwd=d, capture_output=True, text=True)
    assert bad.returncode == 2 and "DURATION_S: expected a number > 0" in bad.stderr
    bad = subprocess.run(["build/sim", str(d / "no" / "dir" / "x.csv")], cwd=d, capture_output=True, text=True)
    assert bad.returncode == 2 and "cannot open" in bad.stderr


_SUMMARY = re.compile(r"^build/sim: (\d+) samples \((\S+) s\) -> build/trajectory\.csv; tracking e = q - q_des:"
                      r"((?: joint \d+ rms \S+ max \S+[;\n])+)$")


@pytest.mark.slow
@pytest.mark.parametrize("preset,precision", CHECKED_IN, ids=IDS)
def test_run_prints_the_tracking_summary_of_its_csv(preset, precision, built):
    """main.c's one-line summary (issue 27), joints numbered from 1 (issue 22), equals the RMS and max |q - q_des| of the CSV it wrote."""
    d = built[(preset, precision)]
    text = (d / "build" / "stdout.txt").read_text()
    m = _SUMMARY.match(text)
    assert m is not None, text
    header, rows, _ = _read_csv(d / "build" / "trajectory.csv")
    n = sum(h.startswith("q[") for h in header)
    e = rows[:, [header.index(f"q[{i}]") for i in range(n)]] - rows[:, [header.index(f"q_des[{i}]") for i in range(n)]]
    assert int(m.group(1)) == rows.shape[0] and float(m.group(2)) == pytest.approx(rows[-1, 0] + rows[1, 0])
    joints = re.findall(r"joint (\d+) rms (\S+) max (\S+?)[;\n]", m.group(3))
    assert [int(j) for j, _, _ in joints] == list(range(1, n + 1))  # numbered from 1, as every command does
    np.testing.assert_allclose([float(r) for _, r, _ in joints], np.sqrt(np.mean(e ** 2, axis=0)), rtol=1e-3)
    np.testing.assert_allclose([float(x) for _, _, x in joints], np.max(np.abs(e), axis=0), rtol=1e-3)


@pytest.mark.slow
def test_sanitizers_clean(built):
    """ASan + UBSan (at -O0: the 25-rule kernel builds in 1 s instead of 5 s at the Makefile's -O1)
    over the first 1.5 s of the paper closed loop (double and float), equal to the plain build's rows;
    the step itself is fuzzed under the same sanitizers (tests/test_fuzz_c.py)."""
    for precision in ("double", "float"):
        d = built[("paper", precision)]
        subprocess.run(["make", "--no-print-directory", f"CC={CC}", f"SAN_FLAGS={SAN_O0}", "build/sim-asan"],
                       check=True, cwd=d, capture_output=True)
        subprocess.run(["build/sim-asan", "build/trajectory-asan.csv", "1.5"], check=True, cwd=d, capture_output=True)
        _, rows, _ = _read_csv(d / "build" / "trajectory-asan.csv")
        _, ref, _ = _read_csv(d / "build" / "trajectory.csv")
        assert rows.shape[0] == 1500
        np.testing.assert_allclose(rows, ref[:1500], rtol=0, atol=1e-12 if precision == "double" else 1e-3)


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
@pytest.mark.slow
def test_valgrind_clean(built):
    """memcheck over 0.2 s of the paper closed loop: no invalid access, no uninitialised use, no leak."""
    d = built[("paper", "double")]
    out = subprocess.run(["valgrind", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=all",
                          "build/sim", "build/vg.csv", "0.2"], cwd=d, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "ERROR SUMMARY: 0 errors" in out.stderr


def test_cli_codegen_errors(tmp_path, capsys):
    assert cli_main(["codegen", "--preset", "bogus", "--out", str(tmp_path)]) == 2
    assert "preset: expected one of paper" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    assert cli_main(["codegen", "--preset", "pid", "--out", str(f)]) == 2
    assert "out: expected a directory" in capsys.readouterr().err


def test_bundle_sources_bad_inputs():
    sc = get_scenario("nominal")
    c = presets.get_controller("pid")
    args = (c, sc.plant(), sc.reference_function(), sc.disturbance_function())
    kw = dict(q0=sc.q0, qdot0=sc.qdot0, duration=1.0, n_sub=1)
    with pytest.raises(ConfigError, match="precision: expected one of double, float"):
        bundle_sources(*args, **kw, precision="half")
    with pytest.raises(ConfigError, match="n_sub: expected an integer >= 1"):
        bundle_sources(*args, **dict(kw, n_sub=0))
    with pytest.raises(ConfigError, match="duration: expected a time > 0 s"):
        bundle_sources(*args, **dict(kw, duration=0.0))
    with pytest.raises(ConfigError, match=r"q0: expected shape \(2,\)"):
        bundle_sources(*args, **dict(kw, q0=(0.1,)))
    with pytest.raises(ConfigError, match="controller: expected a Controller"):
        bundle_sources("pid", *args[1:], **kw)
    with pytest.raises(ConfigError, match="plant: expected 2 joints"):
        bundle_sources(c, presets.get_model("planar3"), *args[2:], **kw)
    t = ca.SX.sym("t")
    with pytest.raises(ConfigError, match="reference: expected"):
        bundle_sources(c, args[1], ca.Function("r", [t], [t]), args[3], **kw)
    with pytest.raises(ConfigError, match="scenario: expected a name of ASCII letters"):
        bundle_sources(*args, **kw, scenario="no good")
    with pytest.raises(ConfigError, match="precision: expected one of"):
        build_bundle("pid", "quad")


def _with_params(c):
    """``c`` with an 8-input step (params last, n entries added to tau) and p0 = (0.5, -0.25, ...)."""
    import dataclasses
    from codegen.bundle import kernel_function
    c = dataclasses.replace(c, step=kernel_function(c))  # the 7-input step at c.p0
    ins = c.step.sx_in()
    p = ca.SX.sym("params", c.n)
    tau, xn, log = c.step.call(ins)
    step = ca.Function(c.step.name(), [*ins, p], [tau + p, xn, log], [*c.step.name_in(), "params"],
                       c.step.name_out())
    p0 = np.array([0.5 * (-0.5) ** i for i in range(c.n)])
    return dataclasses.replace(c, step=step, param_names=tuple(f"b[{i}]" for i in range(c.n)), p0=p0,
                               param_lo=np.full(c.n, -np.inf), param_hi=np.full(c.n, np.inf),
                               param_lo_open=np.zeros(c.n, dtype=bool),
                               param_meanings={"b": ("torque bias added to tau", "N m")})


@pytest.mark.slow
def test_kernel_bakes_in_p0_when_the_step_takes_params():
    """Before the C params struct: the kernel of an 8-input step is the step at p0, with 7 inputs."""
    import dataclasses
    from codegen.bundle import kernel_function
    c = presets.get_controller("pid")
    c = dataclasses.replace(c, step=kernel_function(c), param_names=(), p0=np.zeros(0), state_check=None,
                            state_project=None)
    c8 = _with_params(c)
    k = kernel_function(c8)
    assert k.n_in() == 7 and tuple(k.name_in()) == tuple(c.step.name_in()) and k.name() == f"{c.name}_kernel"
    rng = np.random.default_rng(3)
    args = [0.01, *(rng.normal(size=c.n) for _ in range(5)), c.x0 + rng.normal(size=c.n_state)]
    for got, want in zip(k(*args), c8.step(*args, c8.p0)):
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.asarray(k(*args)[0]) - np.asarray(c.step(*args)[0]), c8.p0[:, None],
                               rtol=0, atol=1e-12)
    sc = get_scenario("nominal")
    b = bundle_sources(c8, sc.plant(), sc.reference_function(), sc.disturbance_function(), q0=sc.q0,
                       qdot0=sc.qdot0, duration=1.0, n_sub=1)
    assert f"{c.name}_kernel.c" in b.files


def test_write_is_atomic(tmp_path, monkeypatch):
    """A failure in the middle of Bundle.write leaves the previous files and nothing of its own."""
    import os

    from codegen.bundle import Bundle
    old = Bundle("c", "double", {"a.c": "old a\n", "b.c": "old b\n"})
    new = Bundle("c", "double", {"a.c": "new a\n", "b.c": "new b\n", "c.c": "new c\n"})
    out = tmp_path / "out"
    old.write(out)
    (out / "keep.txt").write_text("mine")
    real_replace, calls = os.replace, []

    def flaky(src, dst):
        calls.append(dst)
        if len(calls) == 4:  # a.c moved aside and replaced, b.c moved aside, then the disk fails
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(ConfigError, match="out: cannot write the bundle to .*No space left on device"):
        new.write(out)
    monkeypatch.setattr(os, "replace", real_replace)
    assert sorted(p.name for p in out.iterdir()) == ["a.c", "b.c", "keep.txt"]
    assert (out / "a.c").read_text() == "old a\n" and (out / "b.c").read_text() == "old b\n"
    fresh = tmp_path / "x" / "y"
    monkeypatch.setattr(os, "replace", lambda s, d: (_ for _ in ()).throw(OSError(13, "Permission denied")))
    with pytest.raises(ConfigError, match="Permission denied"):
        new.write(fresh)
    assert not (tmp_path / "x").exists()
    monkeypatch.setattr(os, "replace", real_replace)
    assert [p.name for p in new.write(fresh)] == ["a.c", "b.c", "c.c"]
    assert sorted(p.name for p in fresh.iterdir()) == ["a.c", "b.c", "c.c"]


@pytest.mark.slow
def test_regenerate_writes_all_bundles_or_nothing(tmp_path, monkeypatch):
    import os

    from fnnsmc_cg.export import regenerate
    real_replace, calls = os.replace, []

    def flaky(src, dst):
        calls.append(dst)
        if str(dst).endswith("pid/float/Makefile"):  # late in the last bundle
            raise OSError(5, "Input/output error")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(ConfigError, match="out: cannot write the bundle .*Input/output error"):
        regenerate(tmp_path / "g")
    assert len(calls) > 20 and not (tmp_path / "g").exists()


def test_bundle_sources_bad_parameter_metadata():
    import dataclasses
    sc = get_scenario("nominal")
    c = presets.get_controller("pid")
    args = (sc.plant(), sc.reference_function(), sc.disturbance_function())
    kw = dict(q0=sc.q0, qdot0=sc.qdot0, duration=1.0, n_sub=1)
    with pytest.raises(ConfigError, match=r"controller.param_hi: expected shape \(\d+,\) like param_names"):
        bundle_sources(dataclasses.replace(c, param_hi=c.param_hi[:-1]), *args, **kw)
    with pytest.raises(ConfigError, match="controller.p0: expected no NaN"):
        bundle_sources(dataclasses.replace(c, p0=np.full_like(c.p0, np.nan)), *args, **kw)
    s = ca.SX.sym("s", c.n_state)
    with pytest.raises(ConfigError, match=r"controller.state_check: expected a casadi.Function \(state"):
        bundle_sources(dataclasses.replace(c, state_check=ca.Function("chk", [s], [s[0]])), *args, **kw)


_AB_HARNESS = r"""#include <math.h>
#include <stdio.h>
#include <string.h>
#include "%(c)s.h"
typedef %(c)s_real R;
int main(void) {
    %(c)s_params p;
    %(c)s_state st, before;
    %(c)s_in in;
    %(c)s_out out;
    int k, i, s;
    for (k = 0; k < 4; ++k) {
        %(c)s_params_default(&p);
        %(c)s_init(&st);
        memset(&in, 0, sizeof in);
        for (i = 0; i < %(C)s_N; ++i) {
            in.q_des[i] = (R)0.1;
            in.q[i] = (R)0.05 * (R)(i + 1);
        }
        if (k == 1) st.x[0] = (R)1e6;    /* out of range (the test checks it against state_check) */
        if (k == 2) st.x[0] = (R)NAN;
        if (k == 3) p.Ts = (R)-1;
        memcpy(&before, &st, sizeof st);
        s = %(c)s_step(&p, &in, &st, &out);
        printf("%%d %%d", s, memcmp(&before, &st, sizeof st) == 0);
        for (i = 0; i < %(C)s_N; ++i) printf(" %%a", (double)out.tau[i]);
        for (i = 0; i < %(C)s_N_STATE; ++i) printf(" %%a", (double)st.x[i]);
        printf("\n");
    }
    return 0;
}
"""


@pytest.mark.slow
def test_a_step_that_is_not_sx_keeps_the_check_before_kernel_statuses(tmp_path):
    """The state range check is the kernel's output ok; an SX kernel cannot fail, so the step calls
    nothing else, while a kernel that can (an MX step) runs the separate check on its error path.
    Both bundles give the same statuses and bits: OK, ERR_STATE (state unchanged), ERR_INPUT, ERR_PARAM."""
    import dataclasses
    c = presets.get_controller("pid")
    x_bad = np.array(c.x0, dtype=float)
    x_bad[0] = 1e6
    assert float(c.state_check(x_bad, c.p0)) == 0.0  # the harness's case 1 is out of range
    ins = c.step.mx_in()
    mx = dataclasses.replace(c, step=ca.Function(c.step.name(), ins, c.step.call(ins), c.step.name_in(),
                                                 c.step.name_out()))
    sc = get_scenario("nominal")
    rows = {}
    for tag, ctrl in (("sx", c), ("mx", mx)):
        d = tmp_path / tag
        bundle_sources(ctrl, sc.plant(), sc.reference_function(), sc.disturbance_function(), q0=sc.q0,
                       qdot0=sc.qdot0, duration=1.0, n_sub=1).write(d)
        src = (d / "controller" / f"{c.name}.c").read_text()
        step_body = src[src.index(f"{c.name}_status {c.name}_step("):]
        assert "res[3] = &ok;" in step_body
        assert ("kernel_failed(params, pv, state, out)" in step_body) == (tag == "mx"), tag
        assert f"{c.name}_kernel_state_check(" not in step_body, tag  # one kernel call per step
        (d / "ab.c").write_text(_AB_HARNESS % dict(c=c.name, C=c.name.upper()))
        subprocess.run([CC, *STRICT_O0, "-Icontroller", "-o", "ab", "ab.c", f"controller/{c.name}.c",
                        f"controller/{c.name}_kernel.c", "-lm"], check=True,
                       cwd=d, capture_output=True)
        rows[tag] = subprocess.run(["./ab"], cwd=d, check=True, capture_output=True, text=True).stdout.splitlines()
    assert rows["sx"] == rows["mx"]
    assert [r.split()[:2] for r in rows["sx"]] == [["0", "0"], ["5", "1"], ["1", "1"], ["4", "1"]]
