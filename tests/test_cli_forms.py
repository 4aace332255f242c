"""One form for repeatable options in every command (the flag repeated), ``--plot`` options that take
what their names say, and the deprecated spellings kept for one release (issue 27)."""
import argparse

import pytest

from fnnsmc_cg import cli
from fnnsmc_cg.cli import bench as bench_cli


def _parse(argv):
    return cli.build_parser(argv[0]).parse_args(argv)


def _commands():
    p = cli.build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


@pytest.mark.slow  # the whole parser imports python-control (about 3 s)
def test_every_repeatable_option_is_the_flag_repeated():
    """No visible option of any command takes a variable number of values; every repeatable one is
    ``cli.Append`` (the deprecated spellings are hidden)."""
    repeatable = set()
    for name, parser in _commands().items():
        for action in parser._actions:
            if not action.option_strings or action.help == argparse.SUPPRESS:
                continue
            assert action.nargs not in ("+", "*", argparse.REMAINDER), (name, action.option_strings)
            assert not isinstance(action, argparse._AppendAction), (name, action.option_strings)
            if isinstance(action, cli.Append):
                repeatable.add((name, action.option_strings[0]))
    assert {("bench", "--rule"), ("bench", "--robot"), ("sweep", "--controller"), ("linearize", "--gain"),
            ("check", "--gain")} <= repeatable


def test_bench_repeated_flags_and_the_old_spelling(capsys):
    new = _parse(["bench", "--rule", "25", "--rule", "100", "--robot", "paper", "--robot", "ur5"])
    assert capsys.readouterr().err == ""
    old = _parse(["bench", "--rules", "25", "100", "--robots", "paper", "ur5"])
    err = capsys.readouterr().err.splitlines()
    assert (new.rules, new.robots) == (old.rules, old.robots) == ([25, 100], ["paper", "ur5"])
    assert err == ["fnnsmc-cg bench: warning: --rules is deprecated; use --rule K (repeatable)",
                   "fnnsmc-cg bench: warning: --robots is deprecated; use --robot ROBOT (repeatable)"]
    mixed = _parse(["bench", "--robot", "paper", "--robots", "ur5", "panda", "--robot", "planar3"])
    assert mixed.robots == ["paper", "ur5", "panda", "planar3"]


def test_bench_defaults_and_given_values_reach_run_bench(monkeypatch, capsys):
    seen = []

    def fake_run_bench(**kw):
        seen.append((kw["rules"], kw["robots"]))
        return {}
    monkeypatch.setattr(bench_cli.timing, "run_bench", fake_run_bench)
    monkeypatch.setattr(bench_cli.timing, "bench_table", lambda doc: "table")
    assert cli.main(["bench", "--quick"]) == 0
    assert cli.main(["bench", "--quick", "--rule", "100", "--robot", "ur5", "--robot", "paper"]) == 0
    assert seen == [(bench_cli.RULES, bench_cli.ROBOTS), ((100,), ("ur5", "paper"))]
    assert bench_cli.RULES == (25, 100, 225, 625) and bench_cli.ROBOTS == ("paper", "planar3", "ur5", "panda")
    capsys.readouterr()


def test_linearize_plot_dir_and_its_deprecated_alias(tmp_path, capsys):
    assert _parse(["linearize", "--plot-dir", "figs"]).plot_dir == "figs"
    assert capsys.readouterr().err == ""
    assert _parse(["linearize", "--plot", "figs"]).plot_dir == "figs"
    assert capsys.readouterr().err == "fnnsmc-cg linearize: warning: --plot is deprecated; use --plot-dir DIR\n"
    f = tmp_path / "a_file"
    f.write_text("x")
    assert cli.main(["linearize", "--plot", str(f)]) == 2  # still checked as a directory, before any work
    err = capsys.readouterr().err.splitlines()
    assert err[0].endswith("warning: --plot is deprecated; use --plot-dir DIR")
    assert err[1].startswith("fnnsmc-cg linearize: error: --plot-dir: expected a directory, got the file")


@pytest.mark.slow
def test_plot_options_name_what_they_take():
    """A ``--plot`` takes a file (simulate: a PNG); a directory is a ``--plot-dir``."""
    for name, parser in _commands().items():
        for action in parser._actions:
            if action.help == argparse.SUPPRESS:
                continue
            for opt in action.option_strings:
                if opt == "--plot":
                    assert action.metavar == "FILE", (name, action.metavar)
                if opt == "--plot-dir":
                    assert action.metavar == "DIR", (name, action.metavar)
