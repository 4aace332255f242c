"""No injection into generated C and Makefiles (issue 25, item 2): hostile names and paths.

Each escape of :mod:`codegen.escape` is checked by the tools that read its output (gcc with
warnings as errors, GNU make), and a whole bundle generated from a robot file in a hostile
directory is compiled and built by its Makefile without running or compiling anything injected.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from fnnsmc_cg import __version__

from codegen import escape
from symbolic.errors import ConfigError

CC = shutil.which("gcc") or shutil.which("cc")
MAKE = shutil.which("make")
needs_tools = pytest.mark.skipif(CC is None or MAKE is None, reason="needs a C compiler and make")
DATA = Path(__file__).resolve().parent / "data"

#: Texts that break out of a comment, a string or a Makefile line when pasted unescaped.
HOSTILE = [
    "inj/a*/ int pwned_c = 1; /*",
    "x */ int pwned_c = 1; /* y",
    "line\nint pwned_c = 1;",
    "line\npwned_rule:\n\ttouch PWNED\n",
    "$(shell touch PWNED)",
    "ends in a backslash \\",
    "splice \\\nint pwned_c = 1;",
    "nul\x00byte",
    "cr\rint pwned_c = 1;",
    "sep\u2028int pwned_c = 1;\u2029para\x85nel",
    "trigraph ??/",
    'quote " and \\ and ??= and \x7f\x9b',
    "non-ascii Müller 机器人 \U0001f916",
    "nested /* comment",
]


@pytest.mark.parametrize("text", HOSTILE)
def test_comment_escapes_are_one_printable_line(text):
    for fn in (escape.c_comment, escape.makefile_comment):
        out = fn(text)
        assert out.isascii() and out.isprintable() and len(out.splitlines()) <= 1, out
        assert not out.endswith("\\")
    c = escape.c_comment(text)
    assert "*/" not in c and "/*" not in c
    assert escape.c_comment("plain text: --robot arm_1 (x.urdf) 1/2") == "plain text: --robot arm_1 (x.urdf) 1/2"
    assert escape.makefile_comment("plain $(x) # text") == "plain $(x) # text"


@needs_tools
def test_escaped_text_compiles_and_makes_nothing_injected(tmp_path):
    """gcc -Werror compiles every hostile text in a comment and as a string (whose bytes are the
    text's UTF-8: the program prints them back), and make runs no injected rule."""
    lines, checks = [], []
    for i, text in enumerate(HOSTILE):
        lines.append(f"/* {escape.c_comment(text)} */")
        lines.append(f"static const char s{i}[] = {escape.c_string(text)};")
        checks.append(f'  printf("%u:", (unsigned)(sizeof s{i} - 1)); fwrite(s{i}, 1, sizeof s{i} - 1, stdout);')
    src = tmp_path / "t.c"
    src.write_text("#include <stdio.h>\n" + "\n".join(lines) + "\nint main(void) {\n" + "\n".join(checks)
                   + "\n  return 0;\n}\n")
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-o", str(tmp_path / "t"),
                    str(src)], check=True, capture_output=True)
    out = subprocess.run([str(tmp_path / "t")], check=True, capture_output=True).stdout
    got = []
    while out:
        size, _, out = out.partition(b":")
        got.append(out[:int(size)])
        out = out[int(size):]
    assert got == [t.encode("utf-8") for t in HOSTILE]
    nm = subprocess.run(["nm", str(tmp_path / "t")], capture_output=True, text=True).stdout
    assert "pwned" not in nm
    mk = tmp_path / "Makefile"
    mk.write_text("".join(f"# {escape.makefile_comment(t)}\n" for t in HOSTILE) + "all:\n\t@echo ok\n")
    res = subprocess.run([MAKE, "-s"], cwd=tmp_path, check=True, capture_output=True, text=True)
    assert res.stdout == "ok\n" and not (tmp_path / "PWNED").exists()
    values = [t for t in HOSTILE if escape.LINE_BREAKS.isdisjoint(t) and t.isprintable() and not t.endswith("\\")]
    assert values
    mk.write_text("".join(f"V{i} = {escape.makefile_value(t)}\n" for i, t in enumerate(values))
                  + "all:\n" + "".join(f"\t@printf '%s\\n' '$(V{i})'\n" for i in range(len(values))))
    res = subprocess.run([MAKE, "-s"], cwd=tmp_path, check=True, capture_output=True, text=True)
    assert res.stdout.splitlines() == values and not (tmp_path / "PWNED").exists()


@pytest.mark.parametrize("text", ["a\nb", "a\rb", "nul\x00", "a\u2028b", "tab\tx", "ends\\"])
def test_makefile_values_refuse_what_make_cannot_take(text):
    with pytest.raises(ConfigError, match=r"^text: expected (one line without control characters|a value that "
                                          r"does not end in a backslash)"):
        escape.makefile_value(text)


def test_escapes_refuse_non_strings():
    for fn in (escape.c_comment, escape.makefile_comment, escape.c_string, escape.makefile_value):
        with pytest.raises(ConfigError, match=r"^origin: expected a string, got int$"):
            fn(3, "origin")


#: A directory name that, unescaped in the banner, closes the comment and adds C and a make rule
#: (the issue's case), with the other hostile characters a file name can hold.
HOSTILE_DIR = ("inj/a*/ int pwned_c = 1; /*\npwned_c_rule:\n\ttouch PWNED\n"
               "$(shell touch PWNED2) \\\n\u2028 ??/ \x7f")


@needs_tools
@pytest.mark.slow
def test_a_bundle_from_a_hostile_path_builds_nothing_injected(tmp_path):
    """The issue's case: a robot file in a directory whose name closes the banner's comment and
    adds C and a make rule reaches every banner (the origin names the robot's path); the bundle
    compiles with warnings as errors, its Makefile builds it, and nothing injected is compiled or
    run.  The robot file itself is built from that path too."""
    from codegen.bundle import bundle_sources
    from fnnsmc_cg.export import build_robot_bundle
    d = tmp_path / HOSTILE_DIR
    d.mkdir(parents=True)
    urdf = d / "arm.urdf"
    shutil.copyfile(DATA / "paper_arm.urdf", urdf)
    build_robot_bundle(str(urdf), "pid")                     # a robot read from there: no error
    bundle = bundle_sources(*_pid_parts(), **_pid_options(), origin=f"fnnsmc-cg codegen --robot {urdf} --controller pid")
    for name, text in bundle.files.items():
        assert "pwned_c = 1; /*" not in text or name == "Makefile", name     # a '*/' in a '#' comment is text
        for line in text.splitlines():
            assert not line.startswith(("pwned", " int pwned", "$(shell", "\ttouch")), (name, line)
        assert text.isascii(), name
    assert "a*\\/ int pwned_c = 1; /\\* pwned_c_rule:" in bundle.files["main.c"].splitlines()[0].replace("\\x0a", " ")
    out = tmp_path / "b"
    bundle.write(out)
    subprocess.run([MAKE, "--no-print-directory", f"CC={CC}"], cwd=out, check=True, capture_output=True)
    assert not (out / "PWNED").exists() and not (out / "PWNED2").exists()
    assert "pwned" not in subprocess.run(["nm", str(out / "build" / "sim")], capture_output=True, text=True).stdout
    # a NUL and a CR, which no path can hold, through the origin argument itself
    origin = "x */ int pwned_c = 1; /* \x00 \r\n$(shell touch PWNED3)\\"
    b2 = bundle_sources(*_pid_parts(), **_pid_options(), origin=origin)
    for name, text in b2.files.items():
        assert "\x00" not in text and "\r" not in text, name
        assert "pwned_c = 1; /*" not in text or name == "Makefile", name
    assert b2.files["Makefile"].splitlines()[0].startswith(f"# Generated by fnnsmc-cg {__version__} (x */ int pwned_c = 1; /* "
                                                           "\\x00 \\x0d\\x0a$(shell touch PWNED3)\\) from")
    assert b2.files["main.c"].splitlines()[0].startswith(f"/* Generated by fnnsmc-cg {__version__} (x *\\/ int pwned_c = 1; /\\* "
                                                         "\\x00 \\x0d\\x0a$(shell touch PWNED3)\\) from")


def _pid_parts():
    from fnnsmc_cg import presets
    from fnnsmc_cg.scenarios import get_scenario
    sc = get_scenario("sine")
    ctrl = presets.controller_for("pid", None)
    return ctrl, sc.plant(), sc.reference_function(), sc.disturbance_function()


def _pid_options():
    from fnnsmc_cg.scenarios import get_scenario
    sc = get_scenario("sine")
    return dict(q0=sc.q0, qdot0=sc.qdot0, duration=0.01, n_sub=1, scenario=sc.name)


@pytest.mark.parametrize("meaning", [("gain */ int pwned = 1; /*", "1"), ("gain", "N\nm"), ("a /* b", "1"),
                                     ("gain", "s\u2028")])
def test_a_parameter_meaning_that_would_leave_its_comment_is_refused(meaning):
    from symbolic.control.controller import check_meaning
    with pytest.raises(ConfigError, match=r"^Kp: expected a meaning and unit of printable text without"):
        check_meaning("Kp", meaning)
    assert check_meaning("Kp", ("proportional gain (eq. 9)", "N m/rad")) == ("proportional gain (eq. 9)", "N m/rad")
