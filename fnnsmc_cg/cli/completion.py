"""``fnnsmc-cg completion``: print a shell completion script generated from the argparse parsers.

The script is plain bash (no dependency: no argcomplete, nothing runs Python at completion time),
so it is generated again after an upgrade.  It completes the commands, each command's options
(the visible spellings; the deprecated ones are hidden), the values of options with ``choices``,
the registered names of ``--controller``, ``--robot``, ``--scenario`` and ``--preset`` (with file
names for the robot and the scenario, which may be files), file names for ``FILE`` options and
directory names for ``DIR`` ones.
"""
from __future__ import annotations

import argparse
import re
import sys

from fnnsmc_cg import cli as common

__all__ = ["add_arguments", "run", "command_words", "bash_script", "SHELLS"]

#: The shells a script is written for.
SHELLS = ("bash",)

#: What ``fnnsmc-cg completion --help`` says the command does (its description).
DESCRIPTION = """\
Print a bash completion script for fnnsmc-cg, generated from its argparse parsers: the commands,
every command's options, the choices of options that have them, the registered controller, robot,
scenario and preset names, and file or directory names where an option takes a path. Load it in
the running shell with eval, or save it where bash-completion looks (zsh: run bashcompinit first)."""
#: Examples of ``fnnsmc-cg completion`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg completion         # the bash script on standard output; load it now: eval "$(fnnsmc-cg completion)"
fnnsmc-cg completion bash    # the same; save it as ~/.local/share/bash-completion/completions/fnnsmc-cg"""


def add_arguments(c) -> None:
    """Declare the options of ``fnnsmc-cg completion`` on the argparse parser ``c``.

    Parameters
    ----------
    c : argparse.ArgumentParser
        The ``completion`` sub-command's parser.
    """
    c.add_argument("shell", nargs="?", choices=SHELLS, default="bash", help="the shell the script is for (default bash)")


def _registry_names() -> dict:
    """``{dest or (command, dest): (names, also files)}`` of the options whose values are
    registered names (a command's own entry first)."""
    from fnnsmc_cg.checks import COMPENSATION_CHOICES
    from fnnsmc_cg.export import BUNDLE_PRESETS
    from fnnsmc_cg.presets import CONTROLLERS, LINEARIZED
    from fnnsmc_cg.robot_formats import ROBOTS
    from fnnsmc_cg.scenarios import SCENARIOS
    return {"controller": (tuple(CONTROLLERS.names()), False), ("linearize", "controller"): (tuple(LINEARIZED), False),
            "robot": (tuple(ROBOTS.names()), True), "scenario": (tuple(SCENARIOS.names()), True),
            "preset": (tuple(BUNDLE_PRESETS), False), "compensation": (tuple(COMPENSATION_CHOICES), False)}


def _subcommands(parser) -> dict:
    """``{command: parser}`` of a parser's sub-commands (its sub-parsers action, by its choices)."""
    for action in parser._actions:  # argparse has no public accessor for its actions
        if not action.option_strings and isinstance(action.choices, dict):
            return dict(action.choices)
    return {}


def command_words(parser, names: dict | None = None) -> dict:
    """What the script completes, per command, read from the parsers.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        ``fnnsmc-cg``'s parser (:func:`fnnsmc_cg.cli.build_parser`) or one of its shape.
    names : dict, optional
        ``{dest or (command, dest): (names, also files)}`` of the options whose values are
        registered names (default: the registries').

    Returns
    -------
    dict
        ``{"": top-level words, command: {"words": the options and positional choices,
        "values": {option: (words, "f" | "d" | "")}, "plain": options that take a value with
        nothing to complete}}``.
    """
    names = _registry_names() if names is None else names
    top = [s for a in parser._actions for s in a.option_strings if a.help != argparse.SUPPRESS]
    out = {"": sorted(top) + list(_subcommands(parser))}
    for command, sub in _subcommands(parser).items():
        words, values, plain = [], {}, []
        for action in sub._actions:
            if not action.option_strings:
                words += [str(c) for c in action.choices or ()]
                continue
            if action.help != argparse.SUPPRESS:  # a hidden (deprecated) spelling: not offered, its value is
                words += action.option_strings
            if action.nargs == 0:
                continue
            metavar = str(action.metavar or "")
            kind = "d" if "DIR" in metavar else "f" if re.search(r"FILE|\.toml|\.urdf", metavar) else ""
            choices = [str(c) for c in action.choices] if action.choices is not None else []
            known = names.get((command, action.dest), names.get(action.dest))
            if not choices and known is not None:
                choices, files = known
                choices, kind = list(choices), ("f" if files else kind)
            for option in action.option_strings:
                if choices or kind:
                    values[option] = (choices, kind)
                else:
                    plain.append(option)
        out[command] = {"words": words, "values": values, "plain": plain}
    return out


def _case(patterns) -> str:
    return "|".join(patterns)


def bash_script(parser, prog: str = "fnnsmc-cg", names: dict | None = None) -> str:
    """The bash completion script of ``parser`` (:func:`command_words`), for the command ``prog``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser, with sub-commands.
    prog : str, optional
        The command the script completes (default ``fnnsmc-cg``).
    names : dict, optional
        As for :func:`command_words`.

    Returns
    -------
    str
        The script: a function ``_fnnsmc_cg`` and its ``complete -F`` line.
    """
    words = command_words(parser, names)
    commands = [c for c in words if c]
    fn = "_" + re.sub(r"\W", "_", prog)
    lines = [f"# bash completion for {prog}, generated from its parsers by `{prog} completion bash`;",
             "# generate it again after an upgrade.",
             f"{fn}()", "{",
             '    local cur="${COMP_WORDS[COMP_CWORD]}" prev="" cmd="" words="" files="" i',
             '    (( COMP_CWORD > 0 )) && prev="${COMP_WORDS[COMP_CWORD-1]}"',
             "    for ((i = 1; i < COMP_CWORD; i++)); do",
             '        case "${COMP_WORDS[i]}" in',
             f'            {_case(commands)}) cmd="${{COMP_WORDS[i]}}"; break ;;',
             "        esac",
             "    done",
             "    COMPREPLY=()",
             '    case "$cmd" in',
             f'        "") words="{" ".join(words[""])}" ;;']
    for command in commands:
        w = words[command]
        lines += [f"        {command})", '            case "$prev" in']
        by_value = {}
        for option, (choices, kind) in w["values"].items():
            by_value.setdefault((tuple(choices), kind), []).append(option)
        for (choices, kind), options in by_value.items():
            parts = ([f'words="{" ".join(choices)}"'] if choices else []) + ([f"files={kind}"] if kind else [])
            lines.append(f"                {_case(options)}) {'; '.join(parts)} ;;")
        if w["plain"]:
            lines.append(f"                {_case(w['plain'])}) return 0 ;;  # a value: nothing to complete")
        lines += [f'                *) words="{" ".join(w["words"])}" ;;', "            esac ;;"]
    lines += ["    esac",
              '    [[ -n $words ]] && COMPREPLY=($(compgen -W "$words" -- "$cur"))',
              '    if [[ $files == f ]]; then',
              '        compopt -o filenames 2>/dev/null; COMPREPLY+=($(compgen -f -- "$cur"))',
              '    elif [[ $files == d ]]; then',
              '        compopt -o filenames 2>/dev/null; COMPREPLY+=($(compgen -d -- "$cur"))',
              "    fi",
              "    return 0",
              "}",
              f"complete -F {fn} {prog}", ""]
    return "\n".join(lines)


def run(args) -> int:
    """``fnnsmc-cg completion SHELL``: print the completion script (:func:`bash_script`) of the
    whole parser (:func:`fnnsmc_cg.cli.build_parser`, every command's options).

    Parameters
    ----------
    args : argparse.Namespace
        ``shell`` (one of :data:`SHELLS`).

    Returns
    -------
    int
        0.
    """
    sys.stdout.write(bash_script(common.build_parser()))
    return 0
