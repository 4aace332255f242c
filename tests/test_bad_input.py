"""Bad input through the command line: every case exits 2 with one line naming the option or key,
no traceback, nothing on stdout and no file written (issue 13).

Each class of bad input is one parametrised test; the "Bad input: what the user gets"
table of ``docs/development.md`` counts the cases of each (``pytest tests/test_bad_input.py --collect-only -q``).
"""
import errno
import re

import pytest

from fnnsmc_cg import checks, cli, robot_formats as robots, scenarios
from fnnsmc_cg.report import paper, plots
from fnnsmc_cg.checks import MAX_CHECK_SAMPLES
from symbolic.errors import ConfigError, ModelError

_SIM = ["simulate", "--controller", "pid", "--backend", "vm"]

#: A valid scenario body (the paper arm); the TOML cases below add or replace one piece of it.
_REFS = "[[reference]]\nterms = [{amplitude = 0.5, omega = 3.0}]\n" * 2


def _toml(head="q0 = [0.1, -0.1]\n", refs=_REFS, tail=""):
    return head + refs + tail


def drive(argv, tmp_path, monkeypatch, capsys):
    """Run ``main(argv)`` in ``tmp_path``; return (exit code, stderr lines, files created)."""
    monkeypatch.chdir(tmp_path)
    before = set(tmp_path.rglob("*"))
    code = cli.main(argv)
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    return code, err.strip().splitlines(), set(tmp_path.rglob("*")) - before


def _assert_one_line(code, lines, created, command, match):
    assert code == cli.EXIT_USAGE
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"fnnsmc-cg {command}: error: "), lines[0]
    assert re.search(match, lines[0]), lines[0]
    assert not created, created


# -- output paths: writable, the right kind, the right extension --------------------------------------------------
OUTPUT_CASES = [
    (_SIM + ["--plot", "x.svg"], r"--plot: expected a file name ending in \.png, got 'x\.svg'"),
    (_SIM + ["--plot", "x"], r"--plot: expected a file name ending in \.png"),
    (_SIM + ["--json", "a.json", "--csv", "b.csv", "--plot", "p.svg"], r"--plot: .*\.png"),
    (_SIM + ["--json", "/dev/full"], r"--json: expected a regular file .* character device '/dev/full'"),
    (_SIM + ["--csv", "/dev/null"], r"--csv: expected a regular file .* character device"),
    (["check", "--json", "/dev/full"], r"--json: expected a regular file"),
    # the first linearize command of a session imports python-control (seconds): the cost moves here, it is not added
    (["linearize", "--json", "/dev/full"], r"--json: expected a regular file"),
    (_SIM + ["--json", "."], r"--json: expected a file path, got the directory"),
    (_SIM + ["--csv", "missing/x.csv"], r"--csv: expected a file in an existing directory, but 'missing' does not"),
    (["codegen", "--out", "/dev/null"], r"--out: expected a directory, got the character device"),
    (["paper", "--out", "/dev/null/x"], r"--out: cannot create the directory"),
    (_SIM + ["--json", ""], r"--json: expected a non-empty"),
    (_SIM + ["--json", "r.txt", "--csv", "./r.txt"], r"--csv: names the same path as --json \('\./r\.txt'\)"),
    (["paper", "--out", ""], r"--out: expected a non-empty"),
]


@pytest.mark.parametrize("argv, match", OUTPUT_CASES)
def test_output_paths(argv, match, tmp_path, monkeypatch, capsys):
    _assert_one_line(*drive(argv, tmp_path, monkeypatch, capsys), argv[0], match)


# -- option values: empty, out of range, too large ------------------------------------------------------------------
VALUE_CASES = [
    (["codegen", "--preset", "", "--out", "g"], r"--preset: expected a non-empty value, got ''"),
    (["codegen", "--preset", " ", "--out", "g"], r"--preset: expected a non-empty value"),
    (["check", "--robot", ""], r"--robot: expected a non-empty value"),
    (["simulate", "--controller", ""], r"--controller: expected a non-empty value"),
    (_SIM + ["--scenario", ""], r"--scenario: expected a non-empty value"),
    (["linearize", "--at", ""], r"--at: expected a non-empty value"),
    (["check", "--samples", "0"], r"samples: expected an integer >= 1, got 0"),
    (["check", "--samples", "-5"], r"samples: expected an integer >= 1"),
    (["check", "--samples", str(MAX_CHECK_SAMPLES + 1)], rf"samples: expected an integer in \[1, {MAX_CHECK_SAMPLES}\]"),
    (["check", "--samples", "9" * 400], rf"samples: expected an integer in \[1, {MAX_CHECK_SAMPLES}\]"),
    (_SIM + ["--duration", "nan"], r"duration: expected a time > 0 s"),
    (_SIM + ["--duration", "-1"], r"duration: expected a time > 0 s"),
    (_SIM + ["--duration", "inf"], r"duration: expected a time > 0 s"),
    (["paper", "--duration", "1e9"], r"duration: expected at most 1e\+07 samples"),
    (["paper", "--duration", "3"], r"duration: expected a time > 3 s"),
    (["check", "--robot", "bogus"], r"robot: expected one of .* or a path to a \.toml or \.urdf file"),
]


@pytest.mark.parametrize("argv, match", VALUE_CASES)
def test_option_values(argv, match, tmp_path, monkeypatch, capsys):
    _assert_one_line(*drive(argv, tmp_path, monkeypatch, capsys), argv[0], match)


# -- option conflicts -----------------------------------------------------------------------------------------------
CONFLICT_CASES = [
    (["check", "--list-models", "--model", "bogus"], r"--list-models: cannot be combined with --robot"),
    (["check", "--list-models", "--robot", "paper"], r"--list-models: cannot be combined with --robot"),
    (["check", "--list-models", "--json", "x.json"], r"--list-models: cannot be combined with --json"),
    (["check", "--list-mod", "--samples", "9"], r"--list-models: cannot be combined with --samples"),
    (["codegen", "--preset", "pid", "--robot", "ur5", "--out", "g"], r"preset: .*with --robot use --controller"),
    (["codegen", "--controller", "pid", "--out", "g"], r"--controller and --scenario go with --robot"),
]


@pytest.mark.parametrize("argv, match", CONFLICT_CASES)
def test_option_conflicts(argv, match, tmp_path, monkeypatch, capsys):
    _assert_one_line(*drive(argv, tmp_path, monkeypatch, capsys), argv[0], match)


# -- scenario TOML files: numbers, sizes, nesting, structure --------------------------------------------------------
_BIG_INT = "1" * 400
TOML_CASES = {
    "overflow_1e308": (_toml(tail="[[disturbance]]\namplitude = [1e308, 1e308]\nomega = 1e308\n"),
                       r"disturbance\[0\]\.amplitude\[0\]: expected a number of magnitude <= 1e\+06"),
    "overflow_reference": (_toml(refs="[[reference]]\nterms = [{amplitude = 1e308, omega = 1e308}]\n" * 2),
                           r"reference\[0\]\.terms\[0\]\.amplitude: expected a number of magnitude"),
    "int_400_digits": (_toml(head=f"q0 = [{_BIG_INT}, 0.1]\n"), r"q0\[0\]: expected a number of magnitude <= 1e\+06"),
    "int_5000_digits": (_toml(head=f"q0 = [{'7' * 5000}, 0.1]\n"), r"scenario: .* not a valid scenario TOML: Exceeds"),
    "omega_above_limit": (_toml(refs="[[reference]]\nterms = [{amplitude = 0.5, omega = 2e6}]\n" * 2),
                          r"reference\[0\]\.terms\[0\]\.omega: expected a number of magnitude <= 1e\+06"),
    "duration_above_limit": (_toml(head="q0 = [0.1, -0.1]\nduration = 1e7\n"), r"duration: expected a number of "
                                                                              r"magnitude"),
    "nan": (_toml(head="q0 = [nan, 0.1]\n"), r"q0\[0\]: expected a finite number"),
    "inf_phase": (_toml(refs="[[reference]]\nterms = [{amplitude = 0.5, omega = 1.0, phase = inf}]\n" * 2),
                  r"reference\[0\]\.terms\[0\]\.phase: expected a finite number"),
    "negative_payload": (_toml(head="q0 = [0.1, -0.1]\npayload = -1.0\n"), r"payload: expected a number >= 0"),
    "zero_duration": (_toml(head="q0 = [0.1, -0.1]\nduration = 0\n"), r"duration: expected a number > 0"),
    "end_before_start": (_toml(tail="[[disturbance]]\namplitude = [1, 1]\nstart = 2.0\nend = 1.0\n"),
                         r"disturbance\[0\]\.end: expected a time > start"),
    "too_many_disturbance_terms": (_toml(tail="[[disturbance]]\namplitude = [1, 1]\n" * (scenarios.MAX_TERMS + 1)),
                                   rf"disturbance: expected at most {scenarios.MAX_TERMS} \[\[disturbance\]\] terms "
                                   rf".*got {scenarios.MAX_TERMS + 1}"),
    "too_many_reference_terms": (_toml(refs="[[reference]]\nterms = [" + ", ".join(
        ["{amplitude = 0.1, omega = 1.0}"] * (scenarios.MAX_TERMS + 1)) + "]\n" + _REFS.split("\n", 2)[2]),
        rf"reference\[0\]\.terms: expected at most {scenarios.MAX_TERMS} sine terms"),
    "deep_nesting": (_toml(head="q0 = " + "[" * 5000 + "]" * 5000 + "\n"), r"nested too deeply"),
    "nested_list_value": (_toml(head="q0 = [[[[0.1]]], 0.1]\n"), r"q0\[0\]: expected a real number, got \[\[\["),
    "file_too_large": ("#" * (scenarios.MAX_TOML_BYTES + 1) + "\n", r"at most 1048576 \(MAX_TOML_BYTES\)"),
    "q0_outside_joint_limits": ('robot = "scara"\nq0 = [0.0, 0.0, 0.5, 0.0]\n' + "[[reference]]\n" * 4,
                                r"q0\[2\]: expected a position within the joint limits \[0, 0\.2\] of the robot 'scara'"),
    "unknown_key": (_toml(head="q0 = [0.1, -0.1]\nspeed = 3\n"), r"speed: unknown key"),
    "missing_reference": ("q0 = [0.1, -0.1]\n", r"reference: missing required key"),
    "wrong_joint_count": (_toml(head="q0 = [0.1, -0.1, 0.0]\n"), r"qdot0: expected 3 entries|reference: expected 3"),
    "invalid_toml": ("q0 = [0.1,\n", r"is not valid TOML"),
    "not_utf8": (b"q0 = [0.1]\n\xff\xfe", r"is not UTF-8 text"),
    "bad_kind": (_toml(tail="[[disturbance]]\nkind = \"square\"\namplitude = [1, 1]\n"),
                 r"disturbance\[0\]\.kind: expected one of sin, constant, got 'square'"),
    "bool_amplitude": (_toml(refs="[[reference]]\nterms = [{amplitude = true, omega = 1.0}]\n" * 2),
                       r"reference\[0\]\.terms\[0\]\.amplitude: expected a real number, got True"),
}


@pytest.mark.parametrize("case", list(TOML_CASES))
def test_scenario_files(case, tmp_path, monkeypatch, capsys):
    text, match = TOML_CASES[case]
    path = tmp_path / "bad.toml"
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    argv = _SIM + ["--scenario", str(path), "--json", "out.json", "--csv", "out.csv", "--plot", "out.png"]
    _assert_one_line(*drive(argv, tmp_path, monkeypatch, capsys), "simulate", match)


# -- interruption, a closed stdout, a failing write -----------------------------------------------------------------
def _handler_raising(monkeypatch, exc):
    from fnnsmc_cg.cli import check

    def boom(args):
        raise exc
    monkeypatch.setattr(check, "run", boom)


def test_ctrl_c_is_one_line_and_130(tmp_path, monkeypatch, capsys):
    _handler_raising(monkeypatch, KeyboardInterrupt())
    code, lines, created = drive(["check"], tmp_path, monkeypatch, capsys)
    assert (code, lines, created) == (cli.EXIT_INTERRUPTED, ["fnnsmc-cg check: interrupted (Ctrl-C)"], set())


def test_broken_pipe_is_quiet_and_141(tmp_path, monkeypatch, capsys):
    _handler_raising(monkeypatch, BrokenPipeError(errno.EPIPE, "Broken pipe"))
    code, lines, created = drive(["check"], tmp_path, monkeypatch, capsys)
    assert (code, lines, created) == (cli.EXIT_BROKEN_PIPE, [], set())


@pytest.mark.parametrize("filename, match", [
    (None, r"--json: cannot write 'r\.json': No space left on device"),       # write() names no file
    ("r.json", r"--json: cannot write 'r\.json': No space left on device"),
    (".r.json.k2j3.tmp", r"--json: cannot write 'r\.json'"),                   # the temporary name
])
def test_a_failed_write_names_its_option(filename, match, tmp_path, monkeypatch, capsys):
    _handler_raising(monkeypatch, OSError(errno.ENOSPC, "No space left on device", filename))
    _assert_one_line(*drive(["check", "--json", "r.json"], tmp_path, monkeypatch, capsys), "check", match)


def test_a_failed_write_among_several_outputs_names_them(tmp_path, monkeypatch, capsys):
    from fnnsmc_cg.cli import simulate

    def boom(args):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(simulate, "run", boom)
    argv = _SIM + ["--json", "a.json", "--csv", "b.csv"]
    _assert_one_line(*drive(argv, tmp_path, monkeypatch, capsys), "simulate",
                     r"No space left on device \(writing --json or --csv\)")


# -- the Python API of the same modules: the same messages, as exceptions ------------------------------------------
_s = scenarios
API_CASES = [
    (lambda: _s.SineTerm(1e308, 1.0), ConfigError, r"SineTerm\.amplitude: expected a number of magnitude <= 1e\+06"),
    (lambda: _s.SineTerm(10 ** 400, 1.0), ConfigError, r"SineTerm\.amplitude: expected a number of magnitude"),
    (lambda: _s.SineTerm(0.1, float("nan")), ConfigError, r"SineTerm\.omega: expected a finite number, got nan"),
    (lambda: _s.JointReference(0.0, (_s.SineTerm(0.1, 1.0),) * (_s.MAX_TERMS + 1)), ConfigError,
     rf"JointReference\.terms: expected at most {_s.MAX_TERMS} sine terms"),
    (lambda: _s.JointReference(0.0, (1.0,)), ConfigError, r"JointReference\.terms\[0\]: expected a SineTerm"),
    (lambda: _s.DisturbanceTerm((1.0, 1e7)), ConfigError, r"DisturbanceTerm\.amplitude\[1\]: expected a number of"),
    (lambda: _s.DisturbanceTerm((1.0,), start=-1.0), ConfigError, r"DisturbanceTerm\.start: expected a number >= 0"),
    (lambda: _s.DisturbanceTerm((1.0,), kind="square"), ConfigError, r"DisturbanceTerm\.kind: expected one of sin"),
    (lambda: _s.DisturbanceTerm((1.0,), start=2.0, end=1.0), ConfigError, r"DisturbanceTerm\.end: expected a time >"),
    (lambda: _s.nominal(duration=1e308), ConfigError, r"duration: expected a number of magnitude"),
    (lambda: _s.get_scenario("nominal", duration=float("inf")), ConfigError, r"duration: expected a finite number"),
    (lambda: _s.get_scenario("bogus"), ConfigError, r"scenario: expected one of nominal, .* or a path to a TOML"),
    (lambda: _s.get_scenario(3), ConfigError, r"scenario: expected a Scenario, a name or a TOML path, got int"),
    (lambda: _s.scenario_from_dict([1, 2]), ConfigError, r"scenario: expected a table, got \[1, 2\]"),
    (lambda: _s.scenario_from_dict({"q0": [0.1], "reference": [{}], "disturbance": [{"amplitude": [1.0]}] * 101}),
     ConfigError, r"disturbance: expected at most 100"),
    (lambda: checks.run_checks("paper", 0), ConfigError, r"samples: expected an integer >= 1, got 0"),
    (lambda: checks.run_checks("paper", 10 ** 6), ConfigError, r"samples: expected an integer in \[1, 100000\]"),
    (lambda: checks.run_checks("paper", 2.5), ConfigError, r"samples: expected an integer >= 1, got 2\.5"),
    (lambda: checks.run_checks("paper", True), ConfigError, r"samples: expected an integer >= 1, got True"),
    (lambda: robots.resolve_robot(""), ModelError, r"robot: expected a robot name or a \.toml or \.urdf file"),
    (lambda: robots.resolve_robot("arm.stl"), ModelError, r"robot: expected one of .* or a path to a \.toml or"),
    (lambda: paper.check_paper_duration(1e9), ConfigError, r"duration: expected at most 1e\+07 samples"),
    (lambda: paper.run_paper("/dev/null"), ConfigError, r"out: expected a directory, got the file '/dev/null'"),
    (lambda: plots.save_png(None, "x.png"), ConfigError, r"fig: expected a matplotlib Figure, got NoneType"),
]


@pytest.mark.parametrize("call, exc, match", API_CASES)
def test_python_api(call, exc, match, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(exc, match=match):
        call()
    assert list(tmp_path.iterdir()) == []
