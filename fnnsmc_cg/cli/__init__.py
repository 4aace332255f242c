"""The ``fnnsmc-cg`` command line: check, generate C for, simulate and analyse the FNN-SMC of robot arms.

Each sub-command has its own module in this package, ``fnnsmc_cg.cli.<command>`` (``check``,
``codegen``, ``simulate``, ``linearize``, ``paper``, ``bench``, ``sweep``, ``params``, ``completion``), with ``add_arguments(parser)``
(its options) and ``run(args)`` (its handler, which calls the library: :mod:`fnnsmc_cg.checks`,
:mod:`fnnsmc_cg.export`, :mod:`fnnsmc_cg.sim.simulate`, :mod:`fnnsmc_cg.linearize`,
:mod:`fnnsmc_cg.report.paper`, :mod:`fnnsmc_cg.timing`, :mod:`fnnsmc_cg.sim.sweep`), registered in
:data:`_HANDLERS`; no library module imports :mod:`argparse` or this package.  This module parses
the arguments, checks every option that can be checked before any work (output paths and their
extensions, empty values, option conflicts), holds the helpers the command modules share
(:func:`check_output_path`, :func:`output_option`, :func:`names_file`, :func:`robot_help`,
:func:`choices_text`, the exit codes) and turns the toolkit's errors into one line on stderr (no traceback).

Exit codes: 0 success; 2 bad input or a failed read/write (one line naming the option or key);
:data:`EXIT_INTERRUPTED` (130) after Ctrl-C (one line); :data:`EXIT_BROKEN_PIPE` (141) when
stdout was closed by its reader (``fnnsmc-cg simulate ... | head -1``: nothing printed, as a shell
reports a command ended by SIGPIPE); a sub-command may return its own documented code.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import stat
import sys
import warnings
from pathlib import Path

from symbolic import outputs as output_rule
from symbolic.errors import CompilerError, ConfigError, ModelError

__all__ = ["main", "build_parser", "command_module", "check_output_path", "check_no_empty_values", "output_option",
           "names_file", "robot_help", "choices_text", "EXIT_USAGE", "EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE",
           "add_robot_options", "robot_option", "add_Ts_option", "Ts_option", "MAX_TS", "add_n_sub_option",
           "n_sub_option", "sample_params", "add_params_option", "file_params", "build_options", "Append", "Deprecated", "flag_name"]

#: Exit code of bad input and of a failed read or write (one line on stderr).
EXIT_USAGE = 2
#: Exit code after Ctrl-C (128 + SIGINT, what a shell reports for a command ended by Ctrl-C).
EXIT_INTERRUPTED = 130
#: Exit code when stdout was closed by its reader (128 + SIGPIPE, what a shell reports for a
#: command ended by SIGPIPE); nothing is printed.
EXIT_BROKEN_PIPE = 141

#: sub-command -> help; the sub-command ``<command>`` is the module ``fnnsmc_cg.cli.<command>``
#: (:func:`command_module`), with ``add_arguments(parser)`` and ``run(args)``.
_HANDLERS = {
    "check": "machine-check the model properties, the printed equations and the Lyapunov proof",
    "codegen": "write the embedded C bundle",
    "simulate": "closed-loop simulation of one controller in one scenario",
    "linearize": "linearised closed-loop analysis with python-control",
    "paper": "the main job: checks, code generation, the paper's comparison and report",
    "bench": "time the controller step, the closed loop and the build, side by side",
    "sweep": "Monte Carlo robustness sweep over plant variations and initial states",
    "params": "write a controller's run-time parameters as a TOML file for --params",
    "tune": "choose the run-time parameters by optimisation over the closed loop, verified, as a --params file",
    "completion": "print a bash completion script (generated from these parsers)",
}


def command_module(command: str) -> str:
    """The module of a sub-command: ``fnnsmc_cg.cli.<command>`` (imported only when that command runs).

    Parameters
    ----------
    command : str
        A sub-command of :data:`_HANDLERS`.

    Returns
    -------
    str
        The module's dotted name.
    """
    return f"{__name__}.{command}"


#: The file options for which ``-`` is standard output (:data:`symbolic.outputs.STDOUT`).
STDOUT_OPTIONS = ("json", "csv")
#: Commands whose outputs are not one unit of :func:`symbolic.outputs.together`: ``bench`` writes
#: checkpoints as it goes (they survive a kill); ``paper`` stages its whole output itself.
CHECKPOINTED = ("bench", "paper")

#: sub-command -> {option: "file" | "dir" | ("file", extensions)}: output paths checked before any
#: work is done; a file option with extensions (lower case, with the dot) must end in one of them.
_OUTPUTS = {
    "check": {"json": "file"},
    "simulate": {"json": "file", "csv": "file", "plot": ("file", (".png",))},
    "linearize": {"json": "file", "plot_dir": "dir"},
    "codegen": {"out": "dir"},
    "paper": {"out": "dir"},
    "bench": {"json": "file"},
    "sweep": {"out": "dir"},
    "params": {"out": ("file", (".toml",))},
    "tune": {"out": ("file", (".toml",))},
}


def check_output_path(option: str, path, kind: str, extensions=None) -> Path:
    """Check that an output path can be written before the command does any work.

    An output path the command can write: a file in an existing, writable directory (if the file
    exists, a regular file: outputs are written to a temporary name and renamed over it, so a
    device such as ``/dev/full`` or a FIFO is refused), or a directory that exists or can be
    created (its nearest existing ancestor is a writable directory).

    Parameters
    ----------
    option : str
        The option's name without dashes (``"json"``, ``"out"``), used in the message.
    path : str or path-like
        The path given on the command line.
    kind : {"file", "dir"}
        Whether the option names a file or a directory.
    extensions : sequence of str, optional
        For a file: the accepted suffixes, lower case with the dot (``(".png",)``); None: any.

    Returns
    -------
    pathlib.Path
        ``path`` as a Path (nothing is created).

    Raises
    ------
    ConfigError
        Naming ``--<option>`` and what is wrong with the path (or the accepted extensions).
    """
    flag = flag_name(option)
    if not isinstance(path, (str, os.PathLike)) or str(path) == "":
        raise ConfigError(f"{flag}: expected a non-empty path, got {path!r}")
    if kind == "file" and option in STDOUT_OPTIONS and output_rule.is_stdout(path):
        return path                                 # "-": standard output
    p = Path(path)
    if kind == "file":
        output_rule.check_target(p, flag)           # a link is never followed or replaced
        if p.is_dir():
            raise ConfigError(f"{flag}: expected a file path, got the directory {str(p)!r}")
        if extensions and p.suffix.lower() not in extensions:
            raise ConfigError(f"{flag}: expected a file name ending in {' or '.join(extensions)}, got {str(p)!r}")
        if p.exists() and not p.is_file():
            what = _file_kind(p)
            raise ConfigError(f"{flag}: expected a regular file (outputs are written to a temporary name and "
                              f"renamed over it), got the {what} {str(p)!r}")
        parent = p.parent
        if not parent.is_dir():
            why = "does not exist" if not parent.exists() else "is not a directory"
            raise ConfigError(f"{flag}: expected a file in an existing directory, but {str(parent)!r} {why}")
        if not os.access(parent, os.W_OK):
            raise ConfigError(f"{flag}: cannot write into the directory {str(parent)!r}")
        return p
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{flag}: expected a directory, got the {_file_kind(p)} {str(p)!r}")
    output_rule.output_dir(p, flag, create=False)   # nor a symlinked output directory
    anc = p if p.exists() else next((a for a in p.absolute().parents if a.exists()), None)
    if anc is None or not anc.is_dir():
        raise ConfigError(f"{flag}: cannot create the directory {str(p)!r}: {str(anc)!r} is not a directory")
    if not os.access(anc, os.W_OK):
        raise ConfigError(f"{flag}: cannot write into the directory {str(anc)!r}")
    return p


@contextlib.contextmanager
def _one_unit(command: str, given: dict):
    """The outputs of one command as one unit (:func:`symbolic.outputs.together`; not for the
    commands that checkpoint, :data:`CHECKPOINTED`); with an output ``-`` the command's messages
    go to stderr and standard output holds that output alone."""
    unit = contextlib.nullcontext() if command in CHECKPOINTED else output_rule.together()
    with unit:
        if any(output_rule.is_stdout(p) for p, _kind in given.values()):
            with output_rule.stdout_is(sys.stdout), contextlib.redirect_stdout(sys.stderr):
                yield
        else:
            yield


def _file_kind(p: Path) -> str:
    """``"file"``, ``"character device"``, ``"FIFO"``, ... of an existing path (for messages)."""
    mode = p.stat().st_mode
    for test, name in ((stat.S_ISREG, "file"), (stat.S_ISCHR, "character device"), (stat.S_ISBLK, "block device"),
                       (stat.S_ISFIFO, "FIFO"), (stat.S_ISSOCK, "socket")):
        if test(mode):
            return name
    return "special file"


def _outputs(command: str) -> dict:
    """``{option: (kind, extensions)}`` of a sub-command, from :data:`_OUTPUTS`."""
    spec = {}
    for option, kind in _OUTPUTS.get(command, {}).items():
        spec[option] = (kind, None) if isinstance(kind, str) else (kind[0], tuple(kind[1]))
    return spec


def _flags(parser: argparse.ArgumentParser) -> dict:
    """``{dest: "--option"}`` of a parser's optional arguments (the first long spelling)."""
    out = {}
    for action in parser._actions:  # argparse has no public accessor for its actions
        longs = [o for o in action.option_strings if o.startswith("--")]
        if longs and action.dest not in out:
            out[action.dest] = longs[0]
    return out


def flag_name(dest: str) -> str:
    """The option of a dest: ``"plot_dir"`` -> ``"--plot-dir"``.

    Parameters
    ----------
    dest : str
        An ``argparse`` destination name.

    Returns
    -------
    str
        The long option spelling, underscores as dashes.
    """
    return "--" + dest.replace("_", "-")


class Append(argparse.Action):
    """The one form of a repeatable option in every command: the flag repeated, ``--robot A --robot B``.

    The values are kept in order (also when the default is not a list: the conflict check re-parses
    with a marker default).  ``use="--new V (repeatable)"`` marks an old spelling kept for one
    release (``nargs="+"``: its values extend the list): using it prints one warning line.  (Not
    named ``deprecated``: Python 3.13's ``argparse.Action`` has an attribute of that name.)

    Parameters
    ----------
    *args
        Passed to :class:`argparse.Action` (the option strings).
    use : str, optional
        The new spelling to name in the warning; None (default) for a current option.
    **kwargs
        Passed to :class:`argparse.Action` (``dest``, ``nargs``, ``default``, ``help``, ...).
    """

    def __init__(self, *args, use: str | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.use = use

    def __call__(self, parser, namespace, values, option_string=None):
        if self.use:
            sys.stderr.write(f"{parser.prog}: warning: {option_string} is deprecated; use {self.use}\n")
        items = getattr(namespace, self.dest, None)
        new = list(values) if isinstance(values, list) else [values]
        setattr(namespace, self.dest, (list(items) if isinstance(items, list) else []) + new)


class Deprecated(argparse.Action):
    """An old spelling of a one-value option, kept for one release.

    It stores the value on the new option's dest and prints one warning line naming ``use`` (the
    new spelling).

    Parameters
    ----------
    *args
        Passed to :class:`argparse.Action` (the option strings).
    use : str
        The new spelling, named in the warning.
    **kwargs
        Passed to :class:`argparse.Action` (``dest`` of the new option, ``help``, ...).
    """

    def __init__(self, *args, use: str, **kwargs):
        super().__init__(*args, **kwargs)
        self.use = use

    def __call__(self, parser, namespace, values, option_string=None):
        sys.stderr.write(f"{parser.prog}: warning: {option_string} is deprecated; use {self.use}\n")
        setattr(namespace, self.dest, values)


def check_no_empty_values(args: argparse.Namespace, flags: dict) -> None:
    """Reject an option given an empty string (``--preset ''``): no option of ``fnnsmc-cg`` means
    "the default" by an empty value, so it is an error, not the default.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments.
    flags : dict
        ``{dest: "--option"}`` of the sub-command's options.

    Raises
    ------
    ConfigError
        Naming the option.
    """
    for dest, flag in flags.items():
        value = getattr(args, dest, None)
        if isinstance(value, str) and value.strip() == "":
            raise ConfigError(f"{flag}: expected a non-empty value, got {value!r}")


def output_option(filename, outputs: dict):
    """The output option (``"--json"``) a failed file operation belongs to, or None.

    A file belongs to a file option when it is that file or one of the temporary names it is
    written to first (``.<name>.*`` in the same directory), and to a directory option when it is
    inside that directory or inside its staging directory (``.<name>.*`` beside it).

    Parameters
    ----------
    filename : str, path-like or None
        ``OSError.filename``.
    outputs : dict
        ``{option: path}`` of the output options given.

    Returns
    -------
    str or None
        ``"--<option>"``.
    """
    if filename is None:
        return None
    try:
        f = Path(os.fsdecode(filename)).absolute()
    except (TypeError, ValueError):
        return None
    for option, (path, kind) in outputs.items():
        p = Path(path).absolute()
        if kind == "file":
            if f == p or (f.parent == p.parent and f.name.startswith(f".{p.name}.")):
                return flag_name(option)
        elif f == p or p in f.parents or any(a.name.startswith(f".{p.name}.") for a in (f, *f.parents)):
            return flag_name(option)
    return None


@contextlib.contextmanager
def names_file(path):
    """``with names_file(path):`` an ``OSError`` raised inside without a file name gets ``path``
    (a full disk fails in ``write()``, which names no file), so the CLI can name the option.

    Parameters
    ----------
    path : str or path-like
        The file being written.
    """
    try:
        yield
    except OSError as err:
        if err.filename is None:
            err.filename = os.fspath(path)
        raise


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def choices_text(registry) -> str:
    """``"a, b or c"`` from a registry's public names (for help texts).

    Parameters
    ----------
    registry : fnnsmc_cg.registry.Registry
        The registry whose :meth:`~fnnsmc_cg.registry.Registry.names` are listed.

    Returns
    -------
    str
        The names joined by commas and a final "or".
    """
    names = registry.names()
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


def robot_help() -> str:
    """The help text of a ``--robot`` option: the registered names, a robot file or a URDF."""
    from fnnsmc_cg.robot_formats import robot_spec_help
    return robot_spec_help()


# -- the options several commands share: --root/--tip, --Ts, --n-sub ---------------------------

#: Largest ``--Ts`` [s]: 0.1 s (10 Hz).  Slower is not a joint servo loop (the model-based default
#: gains are for 1 ms, :data:`fnnsmc_cg.presets.TS`; the linearised loops of the paper's presets are
#: unstable above 1.3-1.6 ms already); a larger value is far more likely a unit slip (ms for s).
MAX_TS = 0.1


def add_robot_options(parser) -> None:
    """Declare ``--root`` and ``--tip`` (the chain of a URDF given to ``--robot``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The (sub-command's) parser the option is added to.
    """
    parser.add_argument("--root", default=None, metavar="LINK",
                        help="with a URDF --robot: the base link of the controlled chain (default: the tree's root)")
    parser.add_argument("--tip", default=None, metavar="LINK",
                        help="with a URDF --robot: the tip link of the controlled chain; joints beyond it (a gripper) "
                             "are locked and their bodies merged (default: the one chain of moving joints)")


def robot_option(args, *, default=None):
    """The robot of ``--robot`` with ``--root``/``--tip``, checked and loaded before any work.

    Parameters
    ----------
    args : argparse.Namespace
        ``robot`` (str or None), ``root``, ``tip`` (str or None).
    default : str, optional
        The robot when ``--robot`` is not given (``check``: ``"paper"``).

    Returns
    -------
    str, RobotSpec or None
        ``--robot`` as given (a name or a file) or, with ``--root``/``--tip``, a
        :class:`fnnsmc_cg.robot_formats.RobotSpec` of the file's absolute path and the links; None
        when no robot was given and there is no default.

    Raises
    ------
    ConfigError
        ``--root``/``--tip`` without ``--robot``, or for a robot that takes none (a name, a robot
        TOML), or a link the URDF does not have, or a tip not below the root: one line naming the
        option.
    ModelError
        The robot cannot be read (naming the file and key).
    """
    from fnnsmc_cg.robot_formats import RobotSpec, resolve_robot
    spec = getattr(args, "robot", None)
    opts = {k: getattr(args, k, None) for k in ("root", "tip") if getattr(args, k, None) is not None}
    if spec is None:
        if opts:
            raise ConfigError(f"--{next(iter(opts))}: goes with --robot FILE.urdf (the chain of that URDF)")
        return default
    try:
        resolve_robot(spec, **opts)
    except ModelError as err:
        msg = str(err)
        if msg.startswith(("root:", "tip:")):
            msg = "--" + msg
        raise ConfigError(msg) from None
    return RobotSpec(str(Path(spec).resolve()), **opts) if opts else spec


def add_Ts_option(parser, default_help: str = "the controller's own, 0.001") -> None:
    """Declare ``--Ts SECONDS`` (the controller's sample time, a run-time parameter).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The (sub-command's) parser the option is added to.
    default_help : str
        What the help text says the default is.
    """
    parser.add_argument("--Ts", type=float, default=None, metavar="SECONDS",
                        help=f"the controller's sample time [s], 0 < Ts <= {MAX_TS:g}: its run-time parameter Ts, "
                             f"nothing rebuilt, the gains kept (default: {default_help})")


def Ts_option(args):
    """``--Ts`` checked: None (not given) or a finite number in [:data:`symbolic.bounds.MIN_TS`,
    :data:`MAX_TS`] [s].

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (``Ts``: a float or None).

    Raises
    ------
    ConfigError
        Not finite, below ``MIN_TS`` or above :data:`MAX_TS` (one line naming ``--Ts``).
    """
    import math

    from symbolic.bounds import MIN_TS
    Ts = getattr(args, "Ts", None)
    if Ts is None:
        return None
    if not math.isfinite(Ts) or not MIN_TS <= Ts <= MAX_TS:
        raise ConfigError(f"--Ts: expected a sample time in [{MIN_TS:g}, {MAX_TS:g}] s, got {Ts!r}")
    return float(Ts)


def sample_params(ctrl, Ts):
    """The controller's run-time parameters with the sample time ``Ts`` (None: its own, ``None`` back).

    The one path of ``--Ts``: ``Ts`` is the run-time parameter ``"Ts"`` of ``params``
    (``ctrl.param_vector(Ts=...)``, range-checked with every cross-entry constraint such as AF's
    ``Ts <= T_f``); the controller and its gains are not rebuilt.

    Parameters
    ----------
    ctrl : symbolic.control.controller.Controller
        The built controller.
    Ts : float or None
        The sample time [s] from ``--Ts`` (:func:`Ts_option`); None: the controller's own.

    Raises
    ------
    ConfigError
        A controller without the parameter ``Ts``, or a value the controller refuses (prefixed ``--Ts``).
    """
    if Ts is None:
        return None
    if not ctrl.has_params or "Ts" not in ctrl.param_names:
        raise ConfigError(f"--Ts: the controller {ctrl.name!r} has no run-time parameter Ts")
    try:
        return ctrl.param_vector(Ts=Ts)
    except ConfigError as err:
        raise ConfigError(f"--Ts: {err}") from None


def add_params_option(parser) -> None:
    """Declare ``--params FILE`` (a run-time parameter file, :mod:`fnnsmc_cg.params_file`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The (sub-command's) parser the option is added to.
    """
    parser.add_argument("--params", default=None, metavar="FILE",
                        help="the controller's run-time parameters from a TOML file (fnnsmc-cg params writes one), "
                             "nothing rebuilt; a file for another robot, controller or model is refused; a parameter "
                             "it leaves out keeps its default; --Ts overrides the file's Ts")


def build_options(args, controller_name: str, robot) -> dict:
    """The builder options ``--params FILE`` asks for (``{}`` without ``--params``): its ``[for]`` build
    keys (``friction_feedforward``, ``compensation``), so that the command builds the controller the file is for.

    Parameters
    ----------
    args : argparse.Namespace
        ``params`` (a path or None).
    controller_name : str
        The controller the command builds.
    robot : str, path-like, RobotModel or None
        The arm it builds it for (None: the paper arm).

    Returns
    -------
    dict
        Keyword arguments for :func:`fnnsmc_cg.presets.controller_for`
        (:func:`fnnsmc_cg.params_file.build_options`).

    Raises
    ------
    ConfigError
        One line naming ``--params``; also when the command's own ``--compensation`` (``check``) is
        not the file's ``for.compensation`` (the file's gains are for the controller built its way).
    """
    path = getattr(args, "params", None)
    if path is None:
        return {}
    from fnnsmc_cg.params_file import build_options as file_build_options
    options = file_build_options(path, controller_name, robot)
    given = getattr(args, "compensation", None)
    if given is not None and given != options.get("compensation", "paper"):
        raise ConfigError(f"--compensation {given}: the file --params {path} is for the controller built with "
                          f"for.compensation = {options.get('compensation', 'paper')!r}; drop --compensation or "
                          "give the file's")
    return options


def file_params(args, ctrl, controller_name: str, robot, Ts):
    """:func:`sample_params` with ``--params``: the file's parameters, then ``--Ts`` over its Ts.

    Parameters
    ----------
    args : argparse.Namespace
        ``params`` (a path or None).
    ctrl : Controller
        The built controller the parameters are for.
    controller_name : str
        Its registry name (the file's ``for.controller``).
    robot : str, RobotSpec or None
        The arm (None: the paper arm); its model's hash must be the file's.
    Ts : float or None
        ``--Ts`` (:func:`Ts_option`).

    Returns
    -------
    numpy.ndarray or None
        None when neither ``--params`` nor ``--Ts`` is given (the controller's own).

    Raises
    ------
    ConfigError
        One line naming ``--params`` (:func:`fnnsmc_cg.params_file.read_overrides`) or ``--Ts``.
    """
    path = getattr(args, "params", None)
    if path is None:
        return sample_params(ctrl, Ts)
    from fnnsmc_cg.params_file import design_model, read_overrides
    overrides = read_overrides(path, ctrl, controller_name, design_model(robot))
    if Ts is not None:
        sample_params(ctrl, Ts)              # --Ts alone is valid for this controller
        overrides["Ts"] = Ts
    try:
        return ctrl.param_vector(overrides)
    except ConfigError as err:
        raise ConfigError(f"--Ts with --params {path}: {err}") from None


def _n_sub_text(text: str) -> str:
    """``--n-sub``'s argparse type: ``auto`` or an integer in [1, MAX_N_SUB], checked at parse time."""
    from fnnsmc_cg.sim.stiffness import MAX_N_SUB
    text = text.strip()
    if text != "auto":
        try:
            ok = 1 <= int(text) <= MAX_N_SUB
        except ValueError:
            ok = False
        if not ok:
            raise argparse.ArgumentTypeError(f"expected auto or an integer in [1, {MAX_N_SUB}], got {text!r}")
    return text


def add_n_sub_option(parser) -> None:
    """Declare ``--n-sub N|auto`` (the plant's RK4 sub-steps per sample).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The (sub-command's) parser the option is added to.
    """
    parser.add_argument("--n-sub", dest="n_sub", default="auto", metavar="N|auto", type=_n_sub_text,
                        help="RK4 sub-steps of the simulated plant per sample: an integer >= 1, or auto (default): "
                             "the smallest that keeps the plant's modes inside RK4's stability region with a 20%% "
                             "margin (1 for the paper arm); a given N outside it is run with a warning")


def n_sub_option(args, plant, Ts: float, *, command: str, out=None) -> int:
    """``--n-sub`` resolved for ``plant`` at the sample time ``Ts``: ``auto`` picks and prints it
    (:func:`fnnsmc_cg.sim.stiffness.auto_n_sub`); a given N outside RK4's stability region gets a
    one-line warning on stderr (:meth:`~fnnsmc_cg.sim.stiffness.RK4Check.message`).

    Parameters
    ----------
    args : argparse.Namespace
        ``n_sub``: ``"auto"`` or an integer text.
    plant : RobotModel
        The simulated arm.
    Ts : float
        Sample time [s].
    command : str
        For the warning's prefix.
    out : file-like, optional
        Where the ``auto`` line goes (default stdout).

    Returns
    -------
    int
        The RK4 sub-steps per sample (>= 1).

    Raises
    ------
    ConfigError
        Not ``auto`` nor an integer in [1, MAX_N_SUB]; ``auto`` for a plant that needs more.
    """
    from fnnsmc_cg.sim import stiffness
    text = str(getattr(args, "n_sub", "auto")).strip()
    modes = stiffness.plant_modes(plant)
    if text == "auto":
        try:
            n_sub = stiffness.auto_n_sub(plant, Ts, modes=modes)
        except ConfigError as err:
            raise ConfigError(f"--n-sub auto: {str(err).removeprefix('n_sub: ')}") from None
        check = stiffness.rk4_check(plant, Ts, n_sub, modes=modes)
        print(f"n_sub = {n_sub} (auto): {check.message()}", file=out if out is not None else sys.stdout)
        return n_sub
    try:
        n_sub = int(text)
    except ValueError:
        n_sub = None
    if n_sub is None or not 1 <= n_sub <= stiffness.MAX_N_SUB:
        raise ConfigError(f"--n-sub: expected auto or an integer in [1, {stiffness.MAX_N_SUB}], got {text!r}")
    check = stiffness.rk4_check(plant, Ts, n_sub, modes=modes)
    if not check.ok:
        _say(command, f"warning: --n-sub {n_sub}: {check.message()}")
    return n_sub


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``fnnsmc-cg`` with its sub-commands.

    Each sub-command's options are declared by ``add_arguments(parser)`` in its module
    ``fnnsmc_cg.cli.<command>`` (:data:`_HANDLERS`, :func:`command_module`); the names the options
    accept and their help come from the registries (:data:`fnnsmc_cg.presets.ROBOTS`,
    :data:`~fnnsmc_cg.presets.CONTROLLERS`, :data:`fnnsmc_cg.scenarios.SCENARIOS`).

    Parameters
    ----------
    only : str, optional
        A sub-command: only its module is imported and only its options are declared (the
        others are listed without options), so ``fnnsmc-cg check`` does not import
        python-control; None (default): every sub-command complete.

    Returns
    -------
    argparse.ArgumentParser
        Parser with the required sub-commands of :data:`_HANDLERS`; its errors print one line to
        stderr and exit with code 2.
    """
    from fnnsmc_cg import __version__

    p = _Parser(prog="fnnsmc-cg", description=__doc__.splitlines()[0].replace("``", ""),
                epilog="Each command's options, description and examples: fnnsmc-cg COMMAND --help.")
    p.add_argument("--version", action="version", version=f"fnnsmc-cg {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for command, help_text in _HANDLERS.items():
        parser = sub.add_parser(command, help=help_text)
        if only is None or command == only:  # import only the module of the command that runs
            module = importlib.import_module(command_module(command))
            module.add_arguments(parser)
            _describe(parser, module)
    return p


class _HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, which fills the description to the terminal's width, but keeps the
    examples of the epilog one command a line."""

    def _fill_text(self, text, width, indent):
        if text.startswith("examples:"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def _describe(parser: argparse.ArgumentParser, module) -> None:
    """A sub-command's help text: its module's ``DESCRIPTION`` and, as the epilog, its ``EXAMPLES``."""
    parser.formatter_class = _HelpFormatter
    parser.description = getattr(module, "DESCRIPTION", None)
    examples = getattr(module, "EXAMPLES", None)
    parser.epilog = "examples:\n" + "\n".join(f"  {line}" for line in examples.splitlines()) if examples else None


#: sub-command -> {option: the options it cannot be given with} (dests, as in ``args``).
_CONFLICTS = {
    "check": {"list_models": ("robot", "json", "samples", "controller", "compensation", "gain", "d_e", "xi_0")},
}

_UNSET = object()

#: errno values of a failed write() (which names no file).
_WRITE_ERRNOS = frozenset(getattr(errno, e) for e in ("ENOSPC", "EDQUOT", "EFBIG", "EIO", "EROFS") if hasattr(errno, e))


def _given(parser: argparse.ArgumentParser, argv) -> set:
    """The dests of the options given on the command line (not left at their defaults): ``argv``
    parsed again by ``parser`` with every default replaced by a marker."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    command = next(a for a in argv if a in sub.choices)
    saved = {}
    for action in sub.choices[command]._actions:
        if action.option_strings and action.dest != "help":
            saved[action] = action.default
            action.default = _UNSET
    try:
        ns = parser.parse_args(argv)
    finally:
        for action, default in saved.items():
            action.default = default
    return {dest for dest, value in vars(ns).items() if value is not _UNSET and dest != "command"}


def _check_distinct(option: str, path, outputs: dict) -> None:
    """Two output options may not name one path (the second would overwrite the first)."""
    here = os.path.realpath(path)
    for other, (other_path, _kind) in outputs.items():
        if os.path.realpath(other_path) == here:
            raise ConfigError(f"{flag_name(option)}: names the same path as {flag_name(other)} ({str(path)!r}); give each output its "
                              "own file")


def _check_conflicts(command: str, given: set, flags: dict) -> None:
    for option, others in _CONFLICTS.get(command, {}).items():
        if option in given:
            clash = [flags.get(o, o) for o in others if o in given]
            if clash:
                raise ConfigError(f"{flags.get(option, option)}: cannot be combined with {', '.join(clash)} "
                                  "(it only lists, it runs nothing)")


def _say(command, message: str) -> None:
    prefix = "fnnsmc-cg" if command is None else f"fnnsmc-cg {command}"
    try:
        sys.stderr.write(f"{prefix}: {message}\n")
        sys.stderr.flush()
    except (OSError, ValueError):  # stderr closed too: nothing left to tell
        pass


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush is silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout without a file descriptor (a test's capture)
        pass


def main(argv=None) -> int:
    """Run ``fnnsmc-cg``: parse the arguments, check what can be checked up front, call the sub-command.

    Before the sub-command runs: every output path of :data:`_OUTPUTS` (writable, a regular file or
    a directory, the right extension, no two options naming one path), no option given an empty
    string, no conflicting options (:data:`_CONFLICTS`).  The sub-command ``<cmd>`` is handled by
    ``run(args)`` of ``fnnsmc_cg.cli.<cmd>``; the toolkit's errors (:class:`ModelError`,
    :class:`ConfigError`, :class:`CompilerError`), ``OSError`` (naming the output option the file
    belongs to) and the ``ImportError`` of an optional extra that is not installed become one line
    ``fnnsmc-cg <cmd>: error: ...`` on stderr and exit code 2.  Ctrl-C gives one line and
    :data:`EXIT_INTERRUPTED`; a closed stdout (a pipe whose reader quit) gives nothing and
    :data:`EXIT_BROKEN_PIPE`.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The handler's exit code (0 on success, 3 when a simulation of ``simulate`` or ``paper``
        diverged: :data:`fnnsmc_cg.sim.simulate.EXIT_DIVERGED`), 2 after bad input, a toolkit error or
        an ``OSError``, 130 after Ctrl-C, 141 after a broken stdout pipe.

    Raises
    ------
    SystemExit
        Code 2 on bad command-line arguments (one line on stderr, no usage dump).
    """
    previous = warnings.formatwarning
    warnings.formatwarning = _one_line_warning  # a toolkit warning (e.g. a rebuilt cache entry) is one line
    try:
        return _main(argv)
    finally:
        warnings.formatwarning = previous


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    """``warnings.formatwarning`` for the CLI: ``fnnsmc-cg: warning: <Category>: <message>`` on one line."""
    text = str(message).replace("\n", " | ")
    return f"fnnsmc-cg: warning: {category.__name__}: {text}\n"


def _main(argv) -> int:
    """The body of :func:`main` (see there)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if a in _HANDLERS), None)  # for messages until the arguments are parsed
    outputs = {}
    try:
        parser = build_parser(command)  # only the running command's module is imported (python-control is slow to import)
        args = parser.parse_args(argv)
        command = args.command
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
        flags = _flags(sub)
        check_no_empty_values(args, flags)
        if command in _CONFLICTS:
            _check_conflicts(command, _given(parser, argv), flags)
        for option, (kind, extensions) in _outputs(command).items():
            if getattr(args, option, None) is not None:
                check_output_path(option, getattr(args, option), kind, extensions)
                _check_distinct(option, getattr(args, option), outputs)
                outputs[option] = (getattr(args, option), kind)
        handler = importlib.import_module(command_module(command)).run
        with _one_unit(command, outputs):
            code = int(handler(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's final flush
        return code
    except KeyboardInterrupt:
        _say(command, "interrupted (Ctrl-C)")
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader of stdout went away (| head): stop quietly
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except (ModelError, ConfigError, CompilerError) as err:
        msg = str(err).replace("\n", " | ")
        _say(command, f"error: {msg}")
        return EXIT_USAGE
    except RecursionError:  # a structure nested too deeply for Python (the parsers say which key first)
        _say(command, "error: input nested too deeply (Python's recursion limit)")
        return EXIT_USAGE
    except OSError as err:  # a file the command reads or writes: name its option (or the file), one line
        what = err.strerror or str(err)
        option = output_option(err.filename, outputs) or output_option(err.filename2, outputs)
        if option is None and err.filename is None and err.errno in _WRITE_ERRNOS and len(outputs) == 1:
            option = flag_name(next(iter(outputs)))  # a full disk fails in write(), which names no file
        if option is not None:
            path = outputs[option[2:].replace("-", "_")][0]
            _say(command, f"error: {option}: cannot write {str(path)!r}: {what}")
        else:
            where = f": {err.filename!r}" if err.filename else ""
            if err.filename is None and outputs:
                where = " (writing " + " or ".join(flag_name(o) for o in outputs) + ")"
            _say(command, f"error: {what}{where}")
        return EXIT_USAGE
    except ImportError as err:  # an optional extra that is not installed (e.g. the URDF parser): say which
        _say(command, f"error: {err}")
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
