"""``fnnsmc-cg completion bash``: the script, run by bash itself, completes exactly the words the
argparse parsers declare (commands, options, choices, registered names, paths)."""
from __future__ import annotations

import argparse
import shlex
import shutil
import subprocess

import pytest

from fnnsmc_cg import cli
from fnnsmc_cg.cli import completion

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def _complete(script: str, queries, cwd) -> list:
    """What bash's ``COMPREPLY`` holds for each command line (a list of words, the last one being
    completed), with ``script`` sourced: one bash process for all of them."""
    driver = [script, 'q() { COMP_WORDS=("$@"); COMP_CWORD=$(( $# - 1 )); COMPREPLY=(); _fnnsmc_cg; '
              'printf "%s\\n" "${COMPREPLY[*]}"; }']
    driver += ["q " + " ".join(shlex.quote(w) for w in ["fnnsmc-cg", *q]) for q in queries]
    out = subprocess.run(["bash", "--norc", "--noprofile", "-c", "\n".join(driver)], cwd=cwd, check=True,
                         capture_output=True, text=True).stdout
    lines = out.split("\n")[:-1]
    assert len(lines) == len(queries), out
    return [sorted(line.split()) for line in lines]


def _toy():
    p = argparse.ArgumentParser(prog="fnnsmc-cg")
    p.add_argument("--version", action="version", version="1")
    sub = p.add_subparsers(dest="command")
    a = sub.add_parser("run")
    a.add_argument("--mode", choices=("fast", "slow"), help="x")
    a.add_argument("--controller", help="x")
    a.add_argument("--json", metavar="FILE", help="x")
    a.add_argument("--out", metavar="DIR", help="x")
    a.add_argument("--n", type=int, help="x")
    a.add_argument("--old", help=argparse.SUPPRESS)
    a.add_argument("--quick", action="store_true", help="x")
    b = sub.add_parser("other")
    b.add_argument("shell", choices=("bash",))
    return p


def test_script_of_a_small_parser(tmp_path):
    (tmp_path / "afile.json").write_text("{}")
    (tmp_path / "adir").mkdir()
    script = completion.bash_script(_toy(), names={"controller": (("pid", "fnnsmc"), False)})
    got = _complete(script, [[""], ["r"], ["run", "--"], ["run", "--mode", ""], ["run", "--controller", ""],
                             ["run", "--json", "a"], ["run", "--out", "a"], ["run", "--n", ""],
                             ["run", "--quick", "--q"], ["other", ""], ["run", "--old", ""], ["run", "--ol"]], tmp_path)
    assert got == [["--help", "--version", "-h", "other", "run"], ["run"],
                   ["--controller", "--help", "--json", "--mode", "--n", "--out", "--quick"],
                   ["fast", "slow"], ["fnnsmc", "pid"], ["adir", "afile.json"], ["adir"], [],
                   ["--quick"], ["--help", "-h", "bash"], [], []]


def test_words_can_fail():
    """A parser with one more option has other words (the comparison below is not vacuous)."""
    p = _toy()
    before = completion.command_words(p, names={})
    next(a for a in p._actions if a.dest == "command").choices["run"].add_argument("--new", help="x")
    after = completion.command_words(p, names={})
    assert set(after["run"]["words"]) - set(before["run"]["words"]) == {"--new"}
    assert after["run"]["plain"] == before["run"]["plain"] + ["--new"]


@pytest.mark.slow
def test_script_matches_the_parsers(tmp_path, capsys):
    """Every command's options (without the hidden deprecated spellings), every option's choices and
    registered names, as bash completes them with the script ``fnnsmc-cg completion bash`` prints."""
    assert cli.main(["completion", "bash"]) == 0
    script = capsys.readouterr().out
    parser = cli.build_parser()
    assert script == completion.bash_script(parser)
    commands = completion._subcommands(parser)
    assert list(commands) == list(cli._HANDLERS)
    queries, expected = [[""]], [sorted(["-h", "--help", "--version", *cli._HANDLERS])]
    for name, sub in commands.items():
        visible = [a for a in sub._actions if a.option_strings and a.help != argparse.SUPPRESS]
        queries.append([name, "--"])
        expected.append(sorted(s for a in visible for s in a.option_strings if s.startswith("--")))
        for a in visible:
            if a.choices is not None:
                queries.append([name, a.option_strings[-1], ""])
                expected.append(sorted(map(str, a.choices)))
        hidden = [s for a in sub._actions if a.help == argparse.SUPPRESS for s in a.option_strings]
        assert not set(hidden) & set(expected[queries.index([name, "--"])])
    from fnnsmc_cg.presets import CONTROLLERS, LINEARIZED
    from fnnsmc_cg.robot_formats import ROBOTS
    (tmp_path / "arm.urdf").write_text("<robot/>")
    queries += [["sweep", "--controller", ""], ["linearize", "--controller", ""], ["simulate", "--robot", ""],
                ["check", "--model", "p"], ["bench", "--rules", ""], ["bench", "--"], ["completion", ""]]
    expected += [sorted(CONTROLLERS.names()), sorted(LINEARIZED), sorted([*ROBOTS.names(), "arm.urdf"]),
                 sorted(n for n in ROBOTS.names() if n.startswith("p")),
                 [], ["--help", "--json", "--paper", "--quick", "--robot", "--rule"], ["--help", "-h", "bash"]]
    assert _complete(script, queries, tmp_path) == expected
