"""The ``fnnsmc-cg`` command line: ``check``, ``codegen``, ``simulate``, ``linearize``, ``paper``.

Each sub-command's work lives in its own module (``checks``, ``bundle``, ``simulate``,
``linearize``, ``paper``); this module only parses arguments and turns the toolkit's errors into
one line on stderr with exit code 2 (no traceback).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
from pathlib import Path

from symbolic.errors import CompilerError, ConfigError, ModelError

__all__ = ["main", "build_parser", "check_output_path", "robot_help", "choices_text"]

#: sub-command -> (module, handler function, help); the module also has ``add_arguments(parser)``.
_HANDLERS = {
    "check": ("fnnsmc_cg.checks", "cli_check",
              "machine-check the model properties, the printed equations and the Lyapunov proof"),
    "codegen": ("fnnsmc_cg.bundle", "cli_codegen", "write the embedded C bundle"),
    "simulate": ("fnnsmc_cg.simulate", "cli_simulate", "closed-loop simulation of one controller in one scenario"),
    "linearize": ("fnnsmc_cg.linearize", "cli_linearize", "linearised closed-loop analysis with python-control"),
    "paper": ("fnnsmc_cg.paper", "cli_paper",
              "the main job: checks, code generation, the paper's comparison and report"),
}


#: sub-command -> {option: "file" | "dir"}: output paths checked before any work is done.
_OUTPUTS = {
    "check": {"json": "file"},
    "simulate": {"json": "file", "csv": "file", "plot": "file"},
    "linearize": {"json": "file", "plot": "dir"},
    "codegen": {"out": "dir"},
    "paper": {"out": "dir"},
}


def check_output_path(option: str, path, kind: str) -> Path:
    """Check that an output path can be written before the command does any work.

    An output path the command can write: a file in an existing, writable directory, or a
    directory that exists or can be created (its nearest existing ancestor is a writable directory).

    Parameters
    ----------
    option : str
        The option's name without dashes (``"json"``, ``"out"``), used in the message.
    path : str or path-like
        The path given on the command line.
    kind : {"file", "dir"}
        Whether the option names a file or a directory.

    Returns
    -------
    pathlib.Path
        ``path`` as a Path (nothing is created).

    Raises
    ------
    ConfigError
        Naming ``--<option>`` and what is wrong with the path.
    """
    flag = f"--{option}"
    if not isinstance(path, (str, os.PathLike)) or str(path) == "":
        raise ConfigError(f"{flag}: expected a non-empty path, got {path!r}")
    p = Path(path)
    if kind == "file":
        if p.is_dir():
            raise ConfigError(f"{flag}: expected a file path, got the directory {str(p)!r}")
        parent = p.parent
        if not parent.is_dir():
            why = "does not exist" if not parent.exists() else "is not a directory"
            raise ConfigError(f"{flag}: expected a file in an existing directory, but {str(parent)!r} {why}")
        if not os.access(parent, os.W_OK):
            raise ConfigError(f"{flag}: cannot write into the directory {str(parent)!r}")
        return p
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{flag}: expected a directory, got the file {str(p)!r}")
    anc = p if p.exists() else next((a for a in p.absolute().parents if a.exists()), None)
    if anc is None or not anc.is_dir():
        raise ConfigError(f"{flag}: cannot create the directory {str(p)!r}: {str(anc)!r} is not a directory")
    if not os.access(anc, os.W_OK):
        raise ConfigError(f"{flag}: cannot write into the directory {str(anc)!r}")
    return p


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def choices_text(registry) -> str:
    """``"a, b or c"`` from a registry's public names (for help texts)."""
    names = registry.names()
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


def robot_help() -> str:
    """The help text of a ``--robot`` option: the registered names, a robot file or a URDF."""
    from .presets import ROBOTS
    return f"{choices_text(ROBOTS)}, a robot file (.toml) or a URDF (.urdf)"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fnnsmc-cg`` with its sub-commands.

    Each sub-command's options are declared by ``add_arguments(parser)`` in the module that
    handles it (:data:`_HANDLERS`); the names the options accept and their help come from the
    registries (:data:`fnnsmc_cg.presets.ROBOTS`, :data:`~fnnsmc_cg.presets.CONTROLLERS`,
    :data:`fnnsmc_cg.scenarios.SCENARIOS`).

    Returns
    -------
    argparse.ArgumentParser
        Parser with the required sub-commands of :data:`_HANDLERS`; its errors print one line to
        stderr and exit with code 2.
    """
    p = _Parser(prog="fnnsmc-cg", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for command, (module, _func, help_text) in _HANDLERS.items():
        parser = sub.add_parser(command, help=help_text)
        importlib.import_module(module).add_arguments(parser)
    return p


def main(argv=None) -> int:
    """Run ``fnnsmc-cg``: parse the arguments, check the output paths, call the sub-command.

    The sub-command ``<cmd>`` is handled by ``cli_<cmd>(args)`` in its module; the toolkit's
    errors (:class:`ModelError`, :class:`ConfigError`, :class:`CompilerError`), ``OSError`` and the
    ``ImportError`` of an optional extra that is not installed become one line ``fnnsmc-cg <cmd>: error: ...`` on stderr and exit code 2.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The handler's exit code (0 on success), or 2 after a toolkit error or an ``OSError``.

    Raises
    ------
    SystemExit
        Code 2 on bad command-line arguments (one line on stderr, no usage dump).
    """
    args = build_parser().parse_args(argv)
    module, func, _help = _HANDLERS[args.command]
    try:
        for option, kind in _OUTPUTS.get(args.command, {}).items():
            if getattr(args, option, None) is not None:
                check_output_path(option, getattr(args, option), kind)
        handler = getattr(importlib.import_module(module), func)
        return int(handler(args) or 0)
    except (ModelError, ConfigError, CompilerError) as err:
        msg = str(err).replace("\n", " | ")
        sys.stderr.write(f"fnnsmc-cg {args.command}: error: {msg}\n")
        return 2
    except OSError as err:  # a file the command reads or writes: name it, one line
        what = err.strerror or str(err)
        where = f": {err.filename!r}" if err.filename else ""
        sys.stderr.write(f"fnnsmc-cg {args.command}: error: {what}{where}\n")
        return 2
    except ImportError as err:  # an optional extra that is not installed (e.g. the URDF parser): say which
        sys.stderr.write(f"fnnsmc-cg {args.command}: error: {err}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
