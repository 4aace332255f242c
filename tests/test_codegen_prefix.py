"""``fnnsmc-cg codegen --prefix NAME`` (issue 24, item 5): the C symbol prefix through the command
line and :func:`fnnsmc_cg.export.build_bundle`; two bundles of the same controller with different
prefixes compile and link into one program without a symbol clash (and without one, they clash)."""
from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from fnnsmc_cg import cli
from fnnsmc_cg.export import build_bundle

CC = shutil.which("gcc") or shutil.which("cc")

_TWO = """#include <math.h>
#include <stdio.h>
#include <string.h>
#include "a/controller/{A}.h"
#include "b/controller/{B}.h"
int main(void) {{
    {A}_params pa; {A}_state sa; {A}_in ia; {A}_out oa;
    {B}_params pb; {B}_state sb; {B}_in ib; {B}_out ob;
    int i, ra, rb;
    memset(&ia, 0, sizeof ia); memset(&ib, 0, sizeof ib);
    {A}_params_default(&pa); {B}_params_default(&pb);
    {A}_init(&sa); {B}_init(&sb);
    ia.q[0] = 0.1f; ib.q[0] = 0.1f;
    ra = (int){A}_step(&pa, &ia, &sa, &oa);
    rb = (int){B}_step(&pb, &ib, &sb, &ob);
    for (i = 0; i < {N}; ++i) if (oa.tau[i] != ob.tau[i]) return 3;
    printf("%d %d %g\\n", ra, rb, (double)oa.tau[0]);
    return 0;
}}
"""


def _link_two(tmp_path, a, b, pa, pb):
    """Write bundles ``a``, ``b`` (prefixes ``pa``, ``pb``) to tmp_path/a, /b and link both into one program."""
    a.write(tmp_path / "a")
    b.write(tmp_path / "b")
    n = int(re.search(rf"#define {pa.upper()}_N (\d+)", a.files[f"{pa}.h"]).group(1))
    (tmp_path / "two.c").write_text(_TWO.format(A=pa, B=pb, N=n))
    srcs = ["two.c", f"a/controller/{pa}.c", f"a/controller/{pa}_kernel.c", f"b/controller/{pb}.c",
            f"b/controller/{pb}_kernel.c"]
    return subprocess.run([CC, "-std=c99", "-O1", "-Wall", "-Werror", *srcs, "-o", "two", "-lm"], cwd=tmp_path,
                          capture_output=True, text=True)


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="needs a C compiler")
def test_two_prefixed_bundles_link_into_one_program(tmp_path, capsys):
    # one through the command line, one through the library
    assert cli.main(["codegen", "--preset", "paper", "--precision", "float", "--prefix", "arm_left",
                     "--out", str(tmp_path / "cli")]) == 0
    capsys.readouterr()
    files = {p.name for p in (tmp_path / "cli" / "controller").iterdir()}
    assert {"arm_left.h", "arm_left.c", "arm_left_kernel.c", "arm_left_kernel.h"} == files
    assert "--prefix arm_left" in (tmp_path / "cli" / "controller" / "arm_left.h").read_text().split("\n", 1)[0]
    a = build_bundle("paper", "float", prefix="arm_left")
    assert a.files["arm_left.h"] == (tmp_path / "cli" / "controller" / "arm_left.h").read_text()
    b = build_bundle("paper", "float", prefix="arm_right")
    r = _link_two(tmp_path, a, b, "arm_left", "arm_right")
    assert r.returncode == 0, r.stderr
    out = subprocess.run(["./two"], cwd=tmp_path, check=True, capture_output=True, text=True).stdout.split()
    assert out[:2] == ["0", "0"] and float(out[2]) != 0.0
    # the mutation: the same prefix twice clashes at link time (what --prefix is for)
    same = tmp_path / "same"
    same.mkdir()
    r = _link_two(same, a, a, "arm_left", "arm_left")
    assert r.returncode != 0 and "multiple definition" in r.stderr


@pytest.mark.parametrize("prefix", ["9bad", "a-b", "", "x y"])
def test_bad_prefix_is_one_line_exit_2_before_any_work(tmp_path, capsys, prefix):
    code = cli.main(["codegen", "--preset", "paper", "--prefix", prefix, "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert code == cli.EXIT_USAGE == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fnnsmc-cg codegen: error: ") and "prefix" in lines[0], lines
    assert out == "" and not (tmp_path / "o").exists()


def test_prefix_needs_preset_or_robot(tmp_path, capsys):
    code = cli.main(["codegen", "--prefix", "arm", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--prefix: goes with --preset or --robot" in err[0]


@pytest.mark.slow
def test_controller_only_writes_the_four_controller_sources(tmp_path, capsys):
    assert cli.main(["codegen", "--preset", "pid", "--controller-only", "--prefix", "j0",
                     "--out", str(tmp_path / "only")]) == 0
    capsys.readouterr()
    full = build_bundle("pid", "double", prefix="j0")
    written = {p.name: p.read_text() for p in (tmp_path / "only").iterdir()}
    assert sorted(written) == sorted(full.controller_files) == ["j0.c", "j0.h", "j0_kernel.c", "j0_kernel.h"]
    for name, text in written.items():                 # the same files as in the whole bundle
        assert text == full.files[name], name


def test_controller_only_needs_a_preset_or_a_robot(tmp_path, capsys):
    assert cli.main(["codegen", "--controller-only", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "--controller-only: goes with --preset or --robot" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()
