"""Compiler failure modes of :mod:`codegen.compile` (issue 13, item 2; FNNSMC_CFLAGS from item 3).

A compiler that exits 0 without writing a loadable library is a ``CompilerError`` (and the
simulator's usual fallback to the CasADi VM); flags that would not give a shared library and
``FNNSMC_CFLAGS`` that do not split into words are a ``ConfigError`` before anything is cached.
"""
import shutil
import warnings

import casadi as ca
import numpy as np
import pytest

from codegen import compile as cg
from symbolic.errors import CompilerError, ConfigError

GCC = shutil.which("gcc") or shutil.which("cc")
needs_cc = pytest.mark.skipif(GCC is None, reason="no gcc/cc to wrap")

#: What the fake compiler does instead of compiling (``$out`` is the path after ``-o``).
FAKES = {
    "nothing": "exit 0",
    "text": 'echo "not a library" > "$out"',
    "object": '"$real" -c -x c /dev/null -o "$out"',                        # a relocatable object
    "no-symbol": 'echo "int unrelated(void) { return 1; }" | "$real" -shared -fPIC -x c - -o "$out"',
}


def _fake_compiler(tmp_path, kind: str):
    """A compiler that answers ``--version`` like gcc and exits 0 after doing ``FAKES[kind]``."""
    script = tmp_path / f"fakecc-{kind}"
    script.write_text(f"""#!/bin/sh
real={GCC}
case "$*" in *--version*) exec "$real" "$@";; esac
out=""; prev=""
for a in "$@"; do [ "$prev" = "-o" ] && out="$a"; prev="$a"; done
{FAKES[kind]}
exit 0
""")
    script.chmod(0o755)
    return script


def _function():
    x = ca.SX.sym("x")
    return ca.Function("failsq", [x], [x * x], ["x"], ["y"])


@needs_cc
@pytest.mark.parametrize("kind, message", [
    ("nothing", "no library was written"),
    ("text", "the file is not an ELF shared library"),
    ("object", r"the file is an ELF file of type 1, not a shared object \(type 3\)"),
])
def test_a_compiler_that_exits_0_without_a_library_is_a_compiler_error(tmp_path, kind, message):
    cc = _fake_compiler(tmp_path, kind)
    cache = tmp_path / "cache"
    with pytest.raises(CompilerError, match=rf"compiling failsq with .*fakecc-{kind}.*: the compiler exited with "
                                            rf"status 0 but {message}"):
        cg.compile_function(_function(), compiler=cc, cache_dir=cache)
    assert not list(cache.iterdir()), "nothing is cached under the key"


@needs_cc
@pytest.mark.slow
def test_a_library_without_the_function_is_a_compiler_error_and_is_removed(tmp_path):
    cc = _fake_compiler(tmp_path, "no-symbol")
    cache = tmp_path / "cache"
    with pytest.raises(CompilerError, match=r"compiler: what it built for failsq does not load as a library with "
                                            r"that Function .*removed .*failsq_\w+\.so.* from the cache"):
        cg.compile_function(_function(), compiler=cc, cache_dir=cache)
    assert not list(cache.iterdir())


@needs_cc
@pytest.mark.slow
def test_the_simulation_falls_back_to_the_vm(tmp_path, monkeypatch):
    from fnnsmc_cg.sim.simulate import simulate

    monkeypatch.setenv(cg.CC_ENV, str(_fake_compiler(tmp_path, "nothing")))
    monkeypatch.setenv(cg.CACHE_ENV, str(tmp_path / "cache"))
    with pytest.warns(RuntimeWarning, match=r"backend 'c': .*exited with status 0 but no library was written.*"
                                            r"falling back to the CasADi VM"):
        r = simulate("pid", "nominal", backend="c", duration=0.02)
    assert r.backend == "vm" and np.all(np.isfinite(r.q))    # the VM's numbers: tests/test_simulate.py


@pytest.mark.parametrize("value, word", [
    ("-O2 '-DX=a b", None), ('-O2 "-DX', None), ("-O2 \\", None),
    ("-O2 -c", "-c"), ("-E", "-E"), ("-S -O1", "-S"), ("-o x.so", "-o"), ("-ofile.so", "-ofile.so"),
    ("-fsyntax-only", "-fsyntax-only"), ("--help", "--help"), ("-MM", "-MM"),
])
def test_bad_fnnsmc_cflags_are_a_config_error_before_anything_is_cached(tmp_path, monkeypatch, value, word):
    monkeypatch.setenv(cg.CFLAGS_ENV, value)
    cache = tmp_path / "cache"
    if word is None:
        match = r"FNNSMC_CFLAGS: expected compiler flags as shell words, got .* \((No closing quotation|No escaped " \
                r"character)\)"
    else:
        match = rf"FNNSMC_CFLAGS: '{word}' would not give a shared library"
    with pytest.raises(ConfigError, match=match):
        cg.compile_function(_function(), cache_dir=cache)
    assert not cache.exists()


@pytest.mark.parametrize("flags", [["-c"], ["-O2", "-E"], ["-S"], ["-o", "lib.so"], ["-###"], ["-dumpversion"]])
def test_non_library_flags_are_a_config_error(tmp_path, flags):
    with pytest.raises(ConfigError, match=rf"flags: '{flags[-1] if flags[0] != '-o' else '-o'}' would not give a "
                                          r"shared library \(expected compile flags such as -O2"):
        cg.compile_library("int x;\n", "x", flags=flags, cache_dir=tmp_path / "cache")
    assert not (tmp_path / "cache").exists()


def test_flags_that_are_not_a_sequence():
    with pytest.raises(ConfigError, match="flags: expected a sequence of separate words .*got int"):
        cg.resolve_flags(3)


def test_ordinary_flags_pass(monkeypatch):
    monkeypatch.setenv(cg.CFLAGS_ENV, "-O2 -Wall -DNAME='a b' -fopenmp-simd -march=native")
    assert cg.resolve_flags() == ("-O2", "-Wall", "-DNAME=a b", "-fopenmp-simd", "-march=native")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cg.resolve_flags(["-O3", "-ffast-math"]) == ("-O3", "-ffast-math")
