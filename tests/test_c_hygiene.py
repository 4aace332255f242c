"""C hygiene of the generated bundle (issue 12 item 3): C++ linkage, include guards, no leaking
macros, prototypes for every external function (gcc and clang), the kernel including its own
header, no per-access null checks, and the #error guards against pre-C99 and -ffast-math builds."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from fnnsmc_cg.export import preset_controller

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
GCC, CLANG, GXX = shutil.which("gcc"), shutil.which("clang"), shutil.which("g++")
pytestmark = pytest.mark.skipif(GCC is None, reason="needs gcc")
WARN = ["-std=c99", "-O0", "-Wall", "-Wextra", "-Wpedantic", "-Wmissing-prototypes", "-Wstrict-prototypes",
        "-Wconversion", "-Wdouble-promotion", "-Werror"]
SOURCES = ("{c}.c", "{c}_kernel.c", "sim_kernels.c", "main.c")


def _bundle(preset="paper", precision="float"):
    c = preset_controller(preset).name
    return c, GENERATED / preset / precision


def _at(bundle: Path, name: str) -> Path:
    """The bundle file ``name`` in its folder (controller/, sim/, ...: codegen.bundle.BUNDLE_FOLDERS)."""
    (path,) = bundle.rglob(name)
    return path


def _inc(bundle: Path) -> list:
    return ["-I", str(bundle / "controller"), "-I", str(bundle / "sim")]


def _compile(cc, bundle: Path, tmp: Path, flags, names):
    objs = []
    for name in names:
        o = tmp / (Path(name).stem + f"-{Path(cc).name}.o")
        r = subprocess.run([cc, *flags, *_inc(bundle), "-c", str(_at(bundle, name)), "-o", str(o)],
                           capture_output=True, text=True)
        assert r.returncode == 0, (cc, name, r.stderr[-2000:])
        objs.append(o)
    return objs


@pytest.mark.slow
@pytest.mark.skipif(CLANG is None, reason="clang not installed")
def test_prototypes_and_strict_warnings_with_clang(tmp_path):
    """-Wmissing-prototypes -Wstrict-prototypes (and the bundle's strict set) clean under clang, float
    and double (gcc: the same flags in tests/test_bundle.py's object checks)."""
    for precision in ("float", "double"):
        c, bundle = _bundle("paper", precision)
        _compile(CLANG, bundle, tmp_path, WARN, [s.format(c=c) for s in SOURCES])


@pytest.mark.slow
@pytest.mark.skipif(GXX is None, reason="needs g++")
def test_cxx_harness_links_against_the_c_objects(tmp_path):
    c, bundle = _bundle("pid", "double")
    objs = _compile(GCC, bundle, tmp_path, ["-std=c99", "-O1"], [f"{c}.c", f"{c}_kernel.c"])
    (tmp_path / "h.cpp").write_text(f"""#include <cstdio>
#include "{c}.h"
#include "{c}.h"
int main() {{
    {c}_params p;
    {c}_state st;
    {c}_in in = {{}};
    {c}_out out;
    {c}_params_default(&p);
    {c}_init(&st);
    int s = {c}_step(&p, &in, &st, &out);
    std::printf("status %d\\n", s);
    return s;
}}
""")
    r = subprocess.run([GXX, "-std=c++11", "-Wall", "-Werror", *_inc(bundle), "h.cpp", *map(str, objs),
                        "-o", "h", "-lm"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    run = subprocess.run([str(tmp_path / "h")], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout == "status 0\n", (run.returncode, run.stdout)


def _preprocess(flags, text: str, bundle: Path, tmp: Path):
    src = tmp / "t.c"
    src.write_text(text)
    return subprocess.run([GCC, *flags, "-E", *_inc(bundle), str(src), "-o", str(tmp / "t.i")],
                          capture_output=True, text=True)


@pytest.mark.parametrize("precision", ["float", "double"])
def test_headers_guarded_and_leak_no_casadi_macros(precision, tmp_path):
    c, bundle = _bundle("paper", precision)
    headers = [f"{c}.h", f"{c}_kernel.h", "sim_kernels.h"]
    body = "".join(f'#include "{h}"\n' for h in headers * 2)
    body += "#if defined(casadi_real) || defined(casadi_int) || defined(CASADI_PREFIX)\n#error leak\n#endif\n"
    r = _preprocess(["-std=c99"], body, bundle, tmp_path)
    assert r.returncode == 0, r.stderr
    for h in headers:
        text = _at(bundle, h).read_text()
        guard = re.search(r"^#ifndef (\w+_H)\n#define \1$", text, re.M)
        assert guard and text.rstrip().endswith(f"#endif /* {guard.group(1)} */"), h
        assert 'extern "C"' in text, h
        assert not re.search(r"^#define casadi_(real|int)\b", text, re.M), h


@pytest.mark.slow
@pytest.mark.parametrize("flags,message", [
    (["-std=c89"], "needs C99 or later"),
    (["-std=c99", "-ffast-math"], "do not compile with -ffast-math"),
    (["-std=c99", "-ffinite-math-only"], "do not compile with -ffast-math"),
])
def test_c89_and_fast_math_are_refused(flags, message, tmp_path):
    """Each public header and each kernel source stops the build with its #error."""
    c, bundle = _bundle("paper", "float")
    for name in (f"{c}.h", f"{c}_kernel.c", "sim_kernels.c"):
        r = _preprocess(flags, f'#include "{name}"\n', bundle, tmp_path)
        assert r.returncode != 0 and message in r.stderr, (name, flags, r.stderr[-500:])
    assert _preprocess(["-std=c99"], f'#include "{c}.h"\n', bundle, tmp_path).returncode == 0


def test_kernel_sources_include_their_header_and_have_no_null_guards():
    for preset, precision in (("paper", "float"), ("paper", "double"), ("pid", "double")):
        c, bundle = _bundle(preset, precision)
        for stem in (f"{c}_kernel", "sim_kernels"):
            src = _at(bundle, f"{stem}.c").read_text()
            assert f'#include "{stem}.h"' in src, stem
            assert not re.search(r"arg\[\w+\]\s*\?", src), stem
            assert not re.search(r"if \(res\[\w+\]\s*!=\s*0\)", src), stem
