"""Write the CLI reference (``docs/cli.rst``) at build time from ``fnnsmc_cg.cli.build_parser()``.

Every sub-command gets its usage line, its description, one row per option (the spellings, the
value, the default, the help text) and the examples of its epilog, exactly as ``fnnsmc-cg
<command> --help`` prints them, so the page cannot drift from the parsers.
"""
from __future__ import annotations

import argparse
import os
import re
import textwrap


def _subparsers(parser):
    for action in parser._actions:  # argparse has no public accessor for its actions
        if isinstance(action, argparse._SubParsersAction):
            return action
    raise RuntimeError("fnnsmc-cg has no sub-commands")


def _escape(text: str) -> str:
    """Plain help text as reStructuredText that shows it verbatim (no emphasis, links or substitutions)."""
    text = text.replace("\\", "\\\\")
    for ch in "*`|":
        text = text.replace(ch, "\\" + ch)
    return re.sub(r"(\w)_(?=\W|$)", r"\1\\_", text)


def _option_row(action) -> tuple:
    spellings = ", ".join(f"``{s}``" for s in action.option_strings) or f"``{action.dest}``"
    if action.nargs == 0:
        value = ""
    elif action.choices is not None and not isinstance(action.choices, dict):
        value = " | ".join(f"``{c}``" for c in action.choices)
    else:
        metavar = action.metavar or action.dest.upper()
        if isinstance(metavar, tuple):
            metavar = " ".join(metavar)
        value = f"``{metavar}``"
        if action.nargs in ("+", "*"):
            value += " ..."
    from fnnsmc_cg.cli import Append

    if isinstance(action, (argparse._AppendAction, Append)):
        value += " (repeatable)"
    default = ""
    if action.default not in (None, False, argparse.SUPPRESS) and action.nargs != 0:
        default = f"``{action.default}``"
    helptext = _escape((action.help or "").replace("%(default)s", str(action.default)).replace("%%", "%"))
    if action.required:
        helptext = "**required**. " + helptext
    return spellings, value, default, helptext


def _table(rows) -> list:
    out = [".. list-table::", "   :header-rows: 1", "   :widths: 22 22 12 44", "",
           "   * - option", "     - value", "     - default", "     - meaning"]
    for row in rows:
        first = True
        for cell in row:
            cell = " ".join(cell.split()) or " "
            out.append(f"   {'* -' if first else '  -'} {cell}")
            first = False
    return out


def _literal(text: str) -> list:
    return [".. code-block:: text", ""] + [f"   {line}" if line.strip() else "" for line in text.rstrip().splitlines()] + [""]


def render() -> str:
    from fnnsmc_cg.cli import build_parser

    parser = build_parser()
    lines = ["CLI reference", "=============", "",
             "Generated from the argparse parsers (``fnnsmc_cg.cli.build_parser()``, by "
             "``docs/_ext/cliref.py``); ``fnnsmc-cg <command> --help`` prints the same.", ""]
    lines += _literal(parser.format_usage())
    lines += [parser.description or "", ""]
    sub = _subparsers(parser)
    helps = {a.dest: a.help for a in sub._choices_actions}
    for name, p in sub.choices.items():
        title = f"``fnnsmc-cg {name}``"
        lines += [f".. _cli-{name}:", "", title, "-" * len(title), "", helps.get(name, "") + ".", ""]
        lines += _literal(p.format_usage())
        if p.description:
            lines += [_escape(" ".join(p.description.split())), ""]
        rows = [_option_row(a) for a in p._actions if a.dest != "help" and a.help != argparse.SUPPRESS]
        if rows:  # the positional arguments too (completion's SHELL)
            lines += _table(rows) + [""]
        old = [f"``{a.option_strings[0]}`` (use ``{getattr(a, 'use', '')}``)"
               for a in p._actions if a.option_strings and a.help == argparse.SUPPRESS]
        if old:
            lines += ["Deprecated spellings, accepted for one release with a warning: " + ", ".join(old) + ".", ""]
        if p.epilog:
            examples = p.epilog.split("\n", 1)[1] if p.epilog.startswith("examples:") else p.epilog
            lines += ["**Examples**", ""] + _literal(textwrap.dedent(examples))
    return "\n".join(lines) + "\n"


def generate(app) -> None:
    path = os.path.join(app.srcdir, "cli.rst")
    text = render()
    old = open(path, encoding="utf-8").read() if os.path.exists(path) else None
    if old != text:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)


def setup(app):
    app.connect("builder-inited", generate)
    return {"parallel_read_safe": True, "version": "1"}
