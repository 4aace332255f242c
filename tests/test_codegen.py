"""codegen.compile and codegen.precision: round trips, the cache, compiler errors, float rewriting."""
from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from codegen import compile as cg
from codegen.precision import to_single_precision
from fnnsmc_cg import presets
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import chunk_function
from symbolic.control.closed_loop import closed_loop_sample
from symbolic.errors import CompilerError, ConfigError
from symbolic.model.robot import paper_arm

GCC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(GCC is None, reason="no C compiler (gcc/cc) on PATH")

#: Round trips compile with warnings as errors (and -O1, the default optimisation).
ROUND_TRIP_FLAGS = cg.STRICT_FLAGS + ("-O1",)
#: Compiled vs CasADi VM: the same IEEE-754 double operations in the same order and the same libm,
#: so the results agree to the last bit on x86-64 (measured: max difference 0.0); 1e-12 leaves
#: room for a platform whose compiler contracts a*b+c into an FMA (one rounding less per
#: operation, well-conditioned functions of O(1..1e3) values).
RTOL, ATOL = 1e-12, 1e-12


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("codegen-cache")


def _controller_functions():
    return [(f"{name}_step", lambda name=name: presets.get_controller(name).step) for name in presets.CONTROLLER_NAMES]


def _plant_functions():
    out = []
    for q in ("M", "C", "G", "F", "forward", "inverse"):
        out.append((f"paper_arm_{q}", lambda q=q: paper_arm().functions()[q]))
    out.append(("planar3_forward", lambda: presets.get_model("planar3").forward))  # n = 3: the LDL^T solve
    return out


def _sample(name):
    sc = get_scenario("nominal")
    return closed_loop_sample(presets.get_controller(name), sc.plant(), sc.reference_function(),
                              sc.disturbance_function(), 1)


def _loop_functions():
    out = [(f"{name}_sample", lambda name=name: _sample(name)) for name in presets.CONTROLLER_NAMES]
    # the simulator's chunk: an MX Function around a mapaccum (renamed functions inside)
    out.append(("fnnsmc_chunk", lambda: chunk_function(_sample("fnnsmc"), get_scenario("nominal").reference_function(),
                                                       20, "fnnsmc_nominal_chunk20")))
    return out


ALL_FUNCTIONS = _controller_functions() + _plant_functions() + _loop_functions()


def _random_inputs(f: ca.Function, rng, x0=None):
    args = []
    for i in range(f.n_in()):
        name, shape = f.name_in(i), f.size_in(i)
        if name == "t":
            a = rng.uniform(0.0, 10.0, shape)
        elif name in ("state", "state0") and x0 is not None:
            # around the initial state (adaptive widths etc. must stay positive): +-5 %, +-0.05
            a = (np.asarray(x0) * (1 + 0.05 * rng.uniform(-1, 1, x0.shape)) + 0.05 * rng.uniform(-1, 1, x0.shape))
            a = a.reshape(shape)
        elif name == "k_state":
            a = np.array([[float(rng.integers(0, f.size_in(0)[1]))]])
        else:
            a = rng.uniform(-1.5, 1.5, shape)
        args.append(a)
    return args


def _x0_for(label):
    for name in presets.CONTROLLER_NAMES:
        if label.startswith(name + "_"):
            return presets.get_controller(name).x0
    return None


@pytest.mark.parametrize("label,build", ALL_FUNCTIONS, ids=[a for a, _ in ALL_FUNCTIONS])
@pytest.mark.slow
def test_round_trip(label, build, cache):
    """Generate, compile with -Wall -Wextra -Wpedantic -Werror, load, compare with the symbolic Function."""
    f = build()
    g = cg.compile_function(f, flags=ROUND_TRIP_FLAGS, cache_dir=cache)
    assert g.name() == f.name()
    assert g.name_in() == f.name_in() and g.name_out() == f.name_out()
    rng = np.random.default_rng(zlib.crc32(label.encode()))
    x0 = _x0_for(label)
    for _ in range(5):
        args = _random_inputs(f, rng, x0)
        want = f.call(args)
        got = g.call(args)
        for i, (w, h) in enumerate(zip(want, got)):
            np.testing.assert_allclose(np.asarray(h), np.asarray(w), rtol=RTOL, atol=ATOL,
                                       err_msg=f"{label}: output {f.name_out(i)}")


@pytest.mark.parametrize("label,build", ALL_FUNCTIONS[:5] + _plant_functions()[4:5],
                         ids=[a for a, _ in ALL_FUNCTIONS[:5] + _plant_functions()[4:5]])
@pytest.mark.slow
def test_float_source_is_single_precision(label, build, tmp_path):
    """real='float' compiles clean under -Wdouble-promotion -Wconversion and calls no double libm routine."""
    src = cg.generate_source(build(), real="float", int_type="int")
    c = tmp_path / "k.c"
    c.write_text(src)
    subprocess.run([GCC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion",
                    "-Werror", "-c", "k.c", "-o", "k.o"], check=True, cwd=tmp_path, capture_output=True)
    undefined = subprocess.run(["nm", "-u", "k.o"], check=True, cwd=tmp_path, capture_output=True,
                               text=True).stdout.split()
    from codegen.precision import MATH_FUNCTIONS
    assert not set(undefined) & set(MATH_FUNCTIONS), undefined
    # and the double source of the same Function does use the double routines (the check can fail)
    if "sin" in cg.generate_source(build()) or "exp(" in cg.generate_source(build()):
        assert any(s.endswith("f") and s[:-1] in MATH_FUNCTIONS for s in undefined) or "sincosf" in undefined


def test_float_postprocessing_rules():
    src = textwrap.dedent("""\
        /* f:(x[2])->(y) 3.5 stays */
        a1=5.0000000000000000e-01; a2=(2.*a1); a3=sin(a2); a4=casadi_fmin(a3,1e-3);
        a5=fmax(a4,.5); i=arg[3][1]; s="sqrt(2.0)"; a6=exp (a5); x.sin(1);
        """)
    out = to_single_precision(src)
    assert "/* f:(x[2])->(y) 3.5 stays */" in out
    assert "a1=5.0000000000000000e-01f;" in out and "(2.f*a1)" in out and "sinf(a2)" in out
    assert "casadi_fmin(a3,1e-3f)" in out and "fmaxf(a4,.5f)" in out and "arg[3][1]" in out
    assert '"sqrt(2.0)"' in out and "expf (a5)" in out and "x.sin(1)" in out
    assert to_single_precision(out) == out  # idempotent


def test_generate_source_is_deterministic_and_relocatable():
    f = presets.get_controller("fnnsmc").step
    a, b = cg.generate_source(f), cg.generate_source(f)
    assert a == b
    assert os.getcwd() not in a and "/tmp" not in a and str(Path.home()) not in a


# ---------------------------------------------------------------------------------------------
# cache

def _logging_compiler(tmp_path: Path, extra: str = "") -> tuple[Path, Path]:
    """A compiler wrapper that appends one line per compile (not per --version) to a log."""
    log = tmp_path / "cc.log"
    script = tmp_path / "logcc"
    script.write_text(textwrap.dedent(f"""\
        #!/bin/sh
        case "$*" in *--version*) exec {GCC} "$@";; esac
        echo "$*" >> {log}
        {extra}
        exec {GCC} "$@"
        """))
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return script, log


def _compiles(log: Path) -> int:
    return len(log.read_text().splitlines()) if log.exists() else 0


@pytest.mark.slow
def test_second_run_compiles_nothing(tmp_path):
    cc_path, log = _logging_compiler(tmp_path)
    f = presets.get_controller("pid").step
    cache = tmp_path / "cache"
    g1 = cg.compile_function(f, compiler=cc_path, cache_dir=cache)
    g2 = cg.compile_function(f, compiler=cc_path, cache_dir=cache)
    assert _compiles(log) == 1
    # a second process compiles nothing either
    code = ("import sys; from codegen.compile import compile_function; from fnnsmc_cg.presets import get_controller; "
            "compile_function(get_controller('pid').step, compiler=sys.argv[1], cache_dir=sys.argv[2])")
    subprocess.run([sys.executable, "-c", code, str(cc_path), str(cache)], check=True, cwd=tmp_path)
    assert _compiles(log) == 1
    # other flags are another key
    cg.compile_function(f, compiler=cc_path, flags=("-O2",), cache_dir=cache)
    assert _compiles(log) == 2
    args = [np.ones(f.size_in(i)) for i in range(f.n_in())]
    np.testing.assert_array_equal(np.asarray(g1.call(args)[0]), np.asarray(g2.call(args)[0]))  # same library
    assert sorted(p.suffix for p in cache.iterdir()) == [".c", ".c", ".so", ".so"]  # no temporary left


@pytest.mark.slow
def test_two_processes_build_the_same_key_at_once(tmp_path):
    """Both compile at the same time (the wrapper waits until both are inside), both succeed."""
    barrier = tmp_path / "barrier"
    barrier.mkdir()
    wait = (f'touch {barrier}/$$; i=0; while [ "$(ls {barrier} | wc -l)" -lt 2 ] && [ $i -lt 200 ]; '
            f'do sleep 0.05; i=$((i+1)); done')
    cc_path, log = _logging_compiler(tmp_path, wait)
    cache = tmp_path / "cache"
    code = textwrap.dedent("""\
        import sys, numpy as np
        from codegen.compile import compile_function
        from fnnsmc_cg.presets import get_controller
        f = get_controller('fnnsmc').step
        g = compile_function(f, compiler=sys.argv[1], cache_dir=sys.argv[2])
        c = get_controller('fnnsmc')
        args = [0.3, [0.1, -0.2], [0.0, 0.4], [0.2, 0.1], [0.1, 0.0], [0.0, 0.0], c.x0, c.p0]
        for a, b in zip(f.call(args), g.call(args)):
            assert np.array_equal(np.asarray(a), np.asarray(b))
        """)
    procs = [subprocess.Popen([sys.executable, "-c", code, str(cc_path), str(cache)], cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert _compiles(log) == 2  # really concurrent: both compiled the same key
    assert len(list(barrier.iterdir())) == 2
    libs = sorted(p.name for p in cache.iterdir())
    assert len(libs) == 2 and libs[0].endswith(".c") and libs[1].endswith(".so"), libs  # one key, no temporaries


def test_cache_key_covers_source_compiler_version_and_flags():
    base = ("int x;", "/usr/bin/gcc", "gcc (Debian 12.2.0) 12.2.0", ("-O1",))
    k = cg.cache_key(*base)
    assert k == cg.cache_key(*base)
    for i, other in enumerate(("int y;", "/usr/bin/cc", "gcc (Debian 13.1.0) 13.1.0", ("-O2",))):
        changed = list(base)
        changed[i] = other
        assert cg.cache_key(*changed) != k, i


@pytest.mark.slow
def test_environment_overrides(tmp_path, monkeypatch):
    monkeypatch.delenv(cg.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cg.default_cache_dir() == tmp_path / "xdg" / "fnnsmc-cg"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cg.default_cache_dir() == Path.home() / ".cache" / "fnnsmc-cg"
    monkeypatch.setenv(cg.CACHE_ENV, str(tmp_path / "mine"))
    assert cg.default_cache_dir() == tmp_path / "mine"
    monkeypatch.setenv(cg.CFLAGS_ENV, "-O2 -DX='a b'")
    assert cg.resolve_flags() == ("-O2", "-DX=a b")
    assert cg.resolve_flags(["-O3"]) == ("-O3",)
    monkeypatch.delenv(cg.CFLAGS_ENV)
    assert cg.resolve_flags() == cg.DEFAULT_FLAGS
    cc_path, log = _logging_compiler(tmp_path)
    monkeypatch.setenv(cg.CC_ENV, str(cc_path))
    assert cg.find_compiler() == str(cc_path)
    cg.compile_function(presets.get_controller("pid").step)  # compiler and cache from the environment
    assert _compiles(log) == 1
    assert any(p.suffix == ".so" for p in (tmp_path / "mine").iterdir())


# ---------------------------------------------------------------------------------------------
# errors

def test_missing_compiler_raises_compiler_error(tmp_path):
    f = presets.get_controller("pid").step
    bogus = tmp_path / "no-such-cc"
    with pytest.raises(CompilerError, match="no-such-cc.*not an executable"):
        cg.compile_function(f, compiler=bogus, cache_dir=tmp_path)
    assert not cg.compiler_available(bogus)
    assert cg.compiler_available()


def test_compiler_that_cannot_run(tmp_path):
    fake = tmp_path / "fakecc"
    fake.write_text("#!/bin/sh\necho 'fakecc: internal meltdown' >&2\nexit 3\n")
    fake.chmod(0o755)
    with pytest.raises(CompilerError, match=r"(?s)fakecc --version failed with exit code 3.*internal meltdown"):
        cg.compile_function(presets.get_controller("pid").step, compiler=fake, cache_dir=tmp_path)
    assert not cg.compiler_available(fake)


def test_broken_flags_show_the_compiler_message(tmp_path):
    with pytest.raises(CompilerError, match=r"(?s)-fno-such-option.*unrecognized command[- ]line option"):
        cg.compile_function(presets.get_controller("pid").step, flags=["-fno-such-option"], cache_dir=tmp_path)
    assert not any(tmp_path.iterdir()), "a failed build leaves nothing in the cache"


def test_broken_source_shows_the_compiler_message(tmp_path):
    with pytest.raises(CompilerError, match=r"(?s)compiling broken.*error"):
        cg.compile_library("int f(void) { return x; }\n", "broken", cache_dir=tmp_path)


def test_unwritable_cache_raises_compiler_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(CompilerError, match="cache_dir: cannot write the library cache"):
        cg.compile_function(presets.get_controller("pid").step, cache_dir=blocker / "cache")


def test_bad_arguments():
    with pytest.raises(ConfigError, match="f: expected a casadi.Function"):
        cg.compile_function("paper_pid_step")
    with pytest.raises(ConfigError, match="flags: expected a sequence of separate words"):
        cg.resolve_flags("-O2 -Wall")
    with pytest.raises(ConfigError, match="flags: expected strings"):
        cg.resolve_flags(["-O2", 3])
    with pytest.raises(ConfigError, match="real: expected one of double, float"):
        cg.generate_source(presets.get_controller("pid").step, real="long double")
    with pytest.raises(ConfigError, match="name: expected a name of ASCII letters"):
        cg.compile_library("int x;", "not a name")
    with pytest.raises(ConfigError, match="source: expected C source text"):
        cg.compile_library(b"int x;", "x")
    with pytest.raises(ConfigError, match="functions: expected at least one"):
        cg.generate_files([], "empty")
    with pytest.raises(CompilerError, match="compiler: expected a command name or a path"):
        cg.find_compiler("")
