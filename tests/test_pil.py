"""Processor-in-the-loop files (codegen.pil) and ``make -f pil.mk pil`` on QEMU's mps2-an386.

The run test copies the checked-in float bundle of the paper preset, adds the PIL files and runs
the whole chain on a short recording (0.2 s); it is skipped without qemu-system-arm,
arm-none-eabi-gcc, cc or make (``.ci/run`` installs them from Debian).  The 10 s figures of
``docs/measurements.md`` come from the same command with the default PIL_DURATION.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen.cross import arm_toolchain_available
from codegen.pil import (PIL_ANGLES, PIL_FILES, PIL_RTOL, PIL_RTOL_DOUBLE, main, parse_pil_output, pil_available,
                         pil_sources, run_pil, step_signature, write_pil)
from symbolic.errors import CompilerError, ConfigError

BUNDLE = Path(__file__).resolve().parents[1] / "generated" / "paper" / "float"
CTRL = "paper_fnnsmc"

#: A header with the run-time parameter API (issue 12): the step's parameters in another order,
#: unnamed, and the defaults function the target program calls.
PARAMS_HEADER = """
typedef float x_real;
typedef struct { x_real Ts; } x_params;
void x_params_default(x_params *p);
int x_step(const x_params *, const x_in *in,
           x_state *state, x_out *out);
"""

needs_pil = pytest.mark.skipif(
    not arm_toolchain_available() or not pil_available(),
    reason="processor-in-the-loop needs qemu-system-arm, arm-none-eabi-gcc, cc and make "
           "(apt-get install qemu-system-arm gcc-arm-none-eabi libnewlib-arm-none-eabi, as root)")


def _header() -> str:
    return (BUNDLE / "controller" / f"{CTRL}.h").read_text()


def test_step_signature_of_the_checked_in_header():
    sig = step_signature(_header(), CTRL)
    expected = ("params", "in", "state", "out") if "params" in sig.roles else ("in", "state", "out")
    assert sig.roles == expected
    assert sig.call("f", {"params": "P", "in": "I", "state": "S", "out": "O"}) == \
        "f(" + ", ".join({"params": "P", "in": "I", "state": "S", "out": "O"}[r] for r in expected) + ")"


def test_params_api_is_followed():
    sig = step_signature(PARAMS_HEADER, "x")
    assert sig.roles == ("params", "in", "state", "out") and sig.has_params
    assert sig.declaration == "const x_params *p_params, const x_in *in, x_state *state, x_out *out"
    files = pil_sources(PARAMS_HEADER, controller="x", banner="b")
    main = files["pil_main.c"]
    assert "static x_params params;" in main and "pil_unpack_in(rec_in, &in, &params);" in main
    assert "status = (int)x_step(&params, &in, &state, &out);" in main
    assert "x_step(&params, &in, &scratch, &out)" in main
    rec = files["pil_record.c"]
    assert "int pil_recorded_step(const x_params *p_params, const x_in *in, x_state *state, x_out *out)" in rec
    assert "status = x_step(p_params, in, state, out);" in rec and "pil_pack_in(in, p_params, rec_in);" in rec
    fmt = files["pil_format.h"]
    assert "#define PIL_N_PARAMS (sizeof(x_params) / sizeof(x_real))" in fmt
    assert "memcpy(v + 1 + 5 * X_N, params, sizeof *params);" in fmt


def test_double_bundle():
    files = pil_sources(PARAMS_HEADER.replace("typedef float x_real;", "typedef double x_real;"), controller="x")
    assert f"PIL_RTOL ?= {PIL_RTOL_DOUBLE!r}" in files["pil.mk"] and "(double)" in files["pil.mk"]
    assert "huge[] = { 1.0e04, 1.0e30 }" in files["pil_main.c"]  # double literals (-Wdouble-promotion)
    assert "host double build" in files["pil_compare.c"]
    assert "huge[] = { 1.0e04f, 1.0e30f }" in pil_sources(PARAMS_HEADER, controller="x")["pil_main.c"]


def test_sources_are_deterministic_and_relocatable():
    a = pil_sources(_header(), controller=CTRL, banner="banner line")
    b = pil_sources(_header(), controller=CTRL, banner="banner line")
    assert a == b and tuple(a) == PIL_FILES
    for name, text in a.items():
        assert "{{" not in text, name
        assert not re.search(r"/(work|tmp|home|usr)/", text), name
        assert text.startswith(("/* banner line */", "# banner line")), name
    assert f"PIL_RTOL ?= {PIL_RTOL!r}" in a["pil.mk"] and "PIL_DURATION ?= 10.0" in a["pil.mk"]
    assert "PIL_DURATION ?= 0.5" in pil_sources(_header(), controller=CTRL, duration=0.5)["pil.mk"]


@pytest.mark.parametrize("header,kwargs,match", [
    ("typedef float x_real; int y_step(const y_in *in);", {},
     r"header: expected a declaration 'int x_step\(\.\.\.\);' \(or 'x_status x_step\(\.\.\.\);'\), found none"),
    (PARAMS_HEADER.replace("typedef float x_real;", "typedef int x_real;"), {},
     r"header: expected a bundle header that declares 'typedef float x_real;' \(or double\), found none"),
    (PARAMS_HEADER.replace("const x_in *in", "const double *in"), {},
     r"expected each parameter of x_step to be a pointer to x_params, _in, _state or _out, got 'const double \*in'"),
    (PARAMS_HEADER.replace("x_out *out", "x_in *out"), {}, r"to take one each of _in, _state, _out"),
    (PARAMS_HEADER, {"duration": 0.0}, r"duration: expected a time > 0 s, got 0"),
    (PARAMS_HEADER, {"rtol": -1.0}, r"rtol: expected values >= 0, got -1"),
    (PARAMS_HEADER, {"banner": "two\nlines"}, r"banner: expected one line without"),
    (PARAMS_HEADER, {"sources": ["x.c", "/abs/y.c"]}, r"sources: expected one or more C file names"),
    (PARAMS_HEADER, {"controller": "not a name"}, r"controller: expected a name of ASCII letters.*got 'not a name'"),
])
def test_bad_arguments(header, kwargs, match):
    kwargs = {"controller": "x", **kwargs}
    with pytest.raises(ConfigError, match=match):
        pil_sources(header, **kwargs)


def test_write_pil_needs_a_bundle(tmp_path, capsys):
    with pytest.raises(ConfigError, match="bundle_dir: expected a bundle directory with one controller/<ctrl>.h"):
        write_pil(tmp_path)
    assert main([str(tmp_path / "missing")]) == 2
    assert "bundle_dir: expected a bundle directory" in capsys.readouterr().err


#: What make -f pil.mk pil prints at the end (a passing run, then a failing comparison).
OUTPUT = """\
pil: 200 steps of paper_fnnsmc on the target (QEMU mps2-an386, Cortex-M4F)
pil: stack high-water mark of paper_fnnsmc_step (painted, libm included): 1160 B on the recorded inputs, \
1604 B with huge joint angles; whole program 1272 B
pil: instructions per step (QEMU -icount, not cycles): min 5261, mean 5346, max 5416 (check: a loop of 2000 \
instructions counted as 2001)
pil: instructions at q = 0.5 rad: 4555 (status 0)
pil: instructions at q = 10000 rad: 4316 (status 0)
pil: 200 samples compared, host float build against the target (RTOL 1e-05)
pil: status 200/200 equal, 0 of them not OK on the host -> ok
pil: tau    380/400 bit-identical; largest difference 7.63e-06 absolute, 5.55e-08 of its scale \
(sample 135, entry 0) -> ok
pil: log    2000/2000 bit-identical -> ok
pil: state  14000/14400 bit-identical; largest difference 1.49e-08 absolute, 1.5e-07 of its scale \
(sample 9, entry 39) -> ok
"""


def test_parse_pil_output():
    r = parse_pil_output(OUTPUT)
    assert (r.samples, r.stack, r.stack_huge, r.stack_program) == (200, 1160, 1604, 1272)
    assert r.instructions == (5261, 5346, 5416) and r.calibration == 2001
    assert r.angle_instructions == ((0.5, 4555, 0), (1e4, 4316, 0))
    assert r.groups["tau"].identical == 380 and r.groups["tau"].n == 400 and r.groups["tau"].rel_max == 5.55e-08
    assert r.groups["log"].abs_max == 0.0 and r.groups["state"].abs_max == 1.49e-08
    assert r.passed and r.status_equal and r.not_ok == 0
    bad = OUTPUT.replace("(sample 135, entry 0) -> ok", "(sample 135, entry 0) -> OUTSIDE RTOL")
    assert not parse_pil_output(bad).passed and not parse_pil_output(bad).groups["tau"].ok
    bad = OUTPUT.replace("200/200 equal, 0 of them not OK on the host -> ok", "199/200 equal, 3 of them not OK "
                         "on the host -> FAIL")
    assert not parse_pil_output(bad).passed and not parse_pil_output(bad).status_equal
    assert parse_pil_output(bad).not_ok == 3
    with pytest.raises(CompilerError, match=r"(?s)the target's report or the comparison is missing; its output ends "
                                            r"with:\npil: 200 steps.*\nmake: \*\*\* \[pil.mk:40: pil\] Error 2$"):
        parse_pil_output(OUTPUT.split("pil: 200 samples compared")[0] + "make: *** [pil.mk:40: pil] Error 2\n")


def test_run_pil_errors(tmp_path, monkeypatch):
    with pytest.raises(ConfigError, match="bundle_dir: expected a bundle with pil.mk"):
        run_pil(tmp_path)
    (tmp_path / "pil.mk").write_text("pil:\n")
    with pytest.raises(ConfigError, match="jobs: expected an integer >= 1"):
        run_pil(tmp_path, jobs=0)
    with pytest.raises(ConfigError, match="duration: expected a time > 0 s"):
        run_pil(tmp_path, duration=-1.0)
    monkeypatch.setenv("PATH", str(tmp_path))  # nothing on PATH
    with pytest.raises(CompilerError, match="make, cc, arm-none-eabi-gcc, qemu-system-arm: not found on PATH"):
        run_pil(tmp_path)


def _outputs(path: Path, n_out: int):
    """(status, values) of a PIL output file (pil_format.h): per sample, tau, log and the state after."""
    rec = np.frombuffer(path.read_bytes()[16:], dtype=np.dtype([("status", "<i4"), ("v", "<f4", (n_out,))]))
    return rec["status"], rec["v"]


@pytest.mark.cross
@pytest.mark.slow
@needs_pil
def test_make_pil_on_qemu(tmp_path):
    """The chain runs, the target matches the host within PIL_RTOL, and the comparison can fail."""
    bundle = tmp_path / "bundle"
    shutil.copytree(BUNDLE, bundle, ignore=shutil.ignore_patterns("build"))
    paths = write_pil(bundle)
    assert [p.name for p in paths] == list(PIL_FILES)
    assert (bundle / "pil.mk").read_text().split("\n", 1)[0] == "# " + _header().split("\n", 1)[0][3:-3]
    r = run_pil(bundle, duration=0.2)
    out = r.output
    assert r.passed and r.samples == 200, out
    # the step's own frames alone are ~900 B (make arm); the painted figure adds libm, and the
    # huge-angle argument reduction of sinf/cosf needs more (measured 1160 B and 1604 B)
    assert 500 < r.stack <= r.stack_huge < r.stack_program + 1000 < 16384, out
    assert 0 < r.instructions[0] <= r.instructions[1] <= r.instructions[2], out
    # bounded execution time: the instructions at q = 1e4 rad within 10 % of q = 0.5 rad
    assert [a for a, _, _ in r.angle_instructions] == list(PIL_ANGLES), out
    small = r.angle_instructions[0][1]
    assert all(abs(k - small) <= 0.1 * small and st == 0 for _, k, st in r.angle_instructions), out
    assert abs(r.calibration - 2000) <= 2 and "WARNING" not in out, out  # the loop's setup: 1 instruction
    assert r.groups["tau"].n == 400 and r.groups["state"].n == 200 * int(
        re.search(r"#define PAPER_FNNSMC_N_STATE (\d+)", _header()).group(1)), out

    pil = bundle / "build" / "pil"
    header = _header()
    n = int(re.search(r"#define PAPER_FNNSMC_N (\d+)", header).group(1))
    n_log = int(re.search(r"#define PAPER_FNNSMC_N_LOG (\d+)", header).group(1))
    n_state = int(re.search(r"#define PAPER_FNNSMC_N_STATE (\d+)", header).group(1))
    # the inputs carry the parameters main.c passed (its defaults), which the target replays
    m = re.search(r"#define PAPER_FNNSMC_N_PARAMS (\d+)", header)
    n_params = int(m.group(1)) + 1 if m else 0  # the struct: the kernel's entries, then failsafe
    n_in = 1 + 5 * n + n_params
    inputs = np.frombuffer((pil / "inputs.bin").read_bytes()[16:], "<f4").reshape(200, n_in)
    # t_k = k Ts, computed in float as main.c does
    np.testing.assert_array_equal(inputs[:, 0], np.arange(200, dtype=np.float32) * np.float32(1e-3))
    if n_params:
        assert np.all(inputs[:, 1 + 5 * n:] == inputs[0, 1 + 5 * n:])  # the same parameters every sample
        assert np.float32(1e-3) in inputs[0, 1 + 5 * n:]  # Ts among them
    # the recording is main.c's closed loop: the host outputs are the trajectory's torques
    traj = np.genfromtxt(pil / "trajectory.csv", delimiter=",", names=True, comments="#")
    n_out = n + n_log + n_state
    status, values = _outputs(pil / "host_out.bin", n_out)
    assert len(traj) == 200 and np.all(status == 0)
    for i in range(n):
        # the CSV prints %.9g, which round-trips a float exactly
        np.testing.assert_array_equal(values[:, i], traj[f"tau{i}"].astype(np.float32))
    # target and host differ only by newlib's libm against glibc's: far inside PIL_RTOL
    t_status, t_values = _outputs(pil / "target_out.bin", n_out)
    np.testing.assert_array_equal(t_status, status)
    # (each entry against its largest magnitude over the run, as pil_compare judges it)
    excess = np.abs(t_values - values) - PIL_RTOL * np.abs(values).max(axis=0)
    assert excess.max() <= 0, f"entry {np.unravel_index(excess.argmax(), excess.shape)} outside PIL_RTOL"
    assert np.mean(t_values[:, :n] == values[:, :n]) > 0.5  # most torques bit-identical (measured 95 %)

    # the target's exit status reaches make: no inputs -> status 2 and the reason on the console
    (pil / "inputs.bin").unlink()
    qemu = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nodefaults", "-display", "none", "-chardev",
                           "file,id=c,path=console.txt", "-semihosting-config", "enable=on,target=native,chardev=c",
                           "-kernel", "build/pil/pil.elf"], cwd=bundle, capture_output=True, text=True, timeout=60)
    assert qemu.returncode == 2, qemu.stderr
    assert (bundle / "console.txt").read_text() == "pil: cannot read build/pil/inputs.bin\n"

    # a target torque off by 1e-4 of its scale is caught
    raw = bytearray((pil / "target_out.bin").read_bytes())
    k, j = 100, 1
    off = 16 + k * 4 * (1 + n_out) + 4 + 4 * j
    bad = np.float32(values[k, j] + 1e-4 * np.abs(values[:, j]).max())
    raw[off:off + 4] = bad.tobytes()
    (pil / "bad_out.bin").write_bytes(bytes(raw))
    cmp = subprocess.run([str(pil / "compare"), "host_out.bin", "bad_out.bin", repr(PIL_RTOL)], cwd=pil,
                         capture_output=True, text=True, timeout=60)
    assert cmp.returncode == 1, cmp.stdout + cmp.stderr
    assert re.search(r"pil: tau .*of its scale \(sample 100, entry 1\) -> OUTSIDE RTOL", cmp.stdout), cmp.stdout

    # so is a different status
    raw = bytearray((pil / "target_out.bin").read_bytes())
    off = 16 + 150 * 4 * (1 + n_out)
    raw[off:off + 4] = np.int32(1).tobytes()
    (pil / "status_out.bin").write_bytes(bytes(raw))
    cmp = subprocess.run([str(pil / "compare"), "host_out.bin", "status_out.bin", repr(PIL_RTOL)], cwd=pil,
                         capture_output=True, text=True, timeout=60)
    assert cmp.returncode == 1 and "status differs on 1 samples (first: sample 150) -> FAIL" in cmp.stdout, cmp.stdout

    # so is a NaN early in the run (later, finite differences do not hide it)
    raw = bytearray((pil / "target_out.bin").read_bytes())
    off = 16 + 10 * 4 * (1 + n_out) + 4
    raw[off:off + 4] = np.float32(np.nan).tobytes()
    (pil / "nan_out.bin").write_bytes(bytes(raw))
    cmp = subprocess.run([str(pil / "compare"), "host_out.bin", "nan_out.bin", repr(PIL_RTOL)], cwd=pil,
                         capture_output=True, text=True, timeout=60)
    assert cmp.returncode == 1, cmp.stdout + cmp.stderr
    assert re.search(r"pil: tau .*largest difference inf absolute, inf of its scale \(sample 10, entry 0\) -> OUTSIDE",
                     cmp.stdout), cmp.stdout

    # faults injected before samples 50, 100 and 150 (NaN q, inf qdot, NaN parameter or NaN q again):
    # the target's error statuses and fail-safe outputs equal the host's, and the loop goes on
    r = run_pil(bundle, duration=0.2, faults=True)
    assert r.passed and r.samples == 203 and r.not_ok == 3, r.output
    status, values = _outputs(pil / "host_out.bin", n_out)
    bad = np.flatnonzero(status)
    np.testing.assert_array_equal(bad, [50, 101, 152])  # each fault record precedes its sample
    # log = 0 on an error, tau the fail-safe output (GRAVITY by default: finite, not zero)
    assert np.all(values[bad, n:n + n_log] == 0) and np.all(np.isfinite(values[bad, :n]))
    assert np.all(values[bad, :n] != 0)
    np.testing.assert_array_equal(values[bad, n + n_log:], values[bad - 1, n + n_log:])  # state unchanged


@pytest.mark.cross
@pytest.mark.slow
@needs_pil
def test_without_the_angle_reduction_the_time_depends_on_the_angle(tmp_path):
    """The mutation of the bounded-time check: the kernel's sin/cos called on the raw angle."""
    bundle = tmp_path / "bundle"
    shutil.copytree(BUNDLE, bundle, ignore=shutil.ignore_patterns("build"))
    kernel = bundle / "controller" / "paper_fnnsmc_kernel.c"
    text = kernel.read_text()
    assert "sinf(casadi_trig_arg(" in text
    kernel.write_text(re.sub(r"(sinf|cosf)\(casadi_trig_arg\((a\d+)\)\)", r"\1(\2)", text)
                      .replace("static casadi_real casadi_trig_arg", "static inline casadi_real casadi_trig_arg_unused"))
    r = run_pil(bundle, duration=0.05)
    small = r.angle_instructions[0][1]
    assert max(k for _, k, _ in r.angle_instructions) > 1.5 * small, r.output
