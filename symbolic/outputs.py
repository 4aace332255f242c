"""The one rule for every file the toolkit writes: outputs, links, bounds and deadlines.

This module is where the rules are stated (and where the output rule is implemented); each rule
has its test module, ``tests/test_rule_<rule>.py``.

Outputs (``tests/test_rule_outputs.py``)
    * Every output file is written to a temporary name in its own directory (created by
      ``mkstemp``: ``O_CREAT | O_EXCL``, so never through an existing name) and renamed over the
      target at the end: a reader never sees half a file, and a failed write leaves the target as
      it was and no temporary file.
    * The outputs of one command are one unit (:func:`together`; the CLI wraps every command in
      it except ``bench``, whose checkpoints must survive a kill, and ``paper``, which stages its
      whole output itself): the renames are deferred until every output was written, so a
      failure (a full disk, Ctrl-C, a bad result) leaves none of them, not some, and not the
      directories made for them.  A sweep's ``sweep.csv``, ``summary.json`` and ``sweep.png``
      are one unit in the API too.
    * ``-`` is standard output for ``--json`` and ``--csv`` (:data:`STDOUT`).  An existing
      character device or FIFO given by its own path (``/dev/null``) is written into, never
      renamed over.

Links (``tests/test_rule_links.py``)
    * A link we did not create is never followed and never replaced: an output path that is a
      symbolic link (``/dev/stdout`` included: use ``-``), an output directory that is one, or a
      link inside an output directory where a subdirectory or file belongs, is refused with one
      line naming it (:class:`symbolic.errors.ConfigError`).  The directories above the one the
      user named are the user's choice and are not checked.
    * Loaded code (the compile cache, :mod:`codegen.compile`) follows the stricter rule of loaded
      code: every directory on the way is trusted (this user's or root's, not writable by others
      unless sticky), links only of this user or root, and exactly the verified bytes are loaded.
      A link on the way to the cache is followed only if it is this user's or root's (a system's
      ``/tmp -> private/tmp``); another user's link is refused.
    * User text that reaches generated code is escaped for its context or refused
      (:mod:`codegen.escape`; ``tests/test_escape.py``).

Bounds (``tests/test_rule_bounds.py``; the limits and checks are :mod:`symbolic.bounds`)
    * Every number read from a file or the command line is finite and within a documented
      range (:data:`~symbolic.bounds.MAX_ABS`, 1e6 in its unit, unless the option documents a
      tighter one: the sample time is in [1e-6, 1e6] s); counts are bounded before anything is
      allocated (sweep runs by memory, workers by cores and runs, joints by
      :data:`~symbolic.bounds.MAX_JOINTS`); files are bounded in size before they are read
      (:data:`~symbolic.bounds.MAX_FILE_BYTES`); names that become file or symbol names are bounded
      in length (:data:`~symbolic.bounds.MAX_NAME`), and two names that become one C name after
      sanitising name one robot or are refused.  A duration that is not a whole number of samples
      is refused (or said).

Deadlines (``tests/test_rule_deadlines.py``, ``tests/test_worker_lifetime.py``)
    * Every wait on another process or machine has a deadline and ends in one line on stderr
      (exit 2), never a hang or a traceback: a dask scheduler must answer within its timeout plus
      a grace (``fnnsmc_cg.sim.sweep.SCHEDULER_TIMEOUT``, ``CONNECT_GRACE``), a worker must join
      within ``WORKER_TIMEOUT`` and every block of runs must come back within ``BLOCK_TIMEOUT``.
    * A worker process ends with its parent (:mod:`fnnsmc_cg.lifetime`): a killed command leaves
      no process behind that goes on writing.
"""
from __future__ import annotations

import contextlib
import contextvars
import os
import stat
import sys
import tempfile
from pathlib import Path

from symbolic.bounds import MAX_ABS, MAX_FILE_BYTES, MAX_JOINTS, MAX_NAME
from symbolic.errors import ConfigError

__all__ = ["STDOUT", "MAX_ABS", "MAX_JOINTS", "MAX_FILE_BYTES", "MAX_NAME", "is_stdout", "check_target",
           "output_dir", "output_subdir", "check_tree", "stdout_is", "atomic_open", "write_text", "together", "read_bounded"]

#: The path that means standard output (``--json -``, ``--csv -``).
STDOUT = "-"

_PENDING: contextvars.ContextVar = contextvars.ContextVar("fnnsmc_outputs_pending", default=None)
_STDOUT: contextvars.ContextVar = contextvars.ContextVar("fnnsmc_outputs_stdout", default=None)


@contextlib.contextmanager
def stdout_is(stream):
    """Inside the block, ``"-"`` writes to ``stream`` (the CLI keeps the real standard output for
    ``--json -`` while its messages go to stderr).

    Parameters
    ----------
    stream : text file object
        With a ``buffer`` attribute for binary outputs.

    Yields
    ------
    None
    """
    token = _STDOUT.set(stream)
    try:
        yield
    finally:
        _STDOUT.reset(token)


def is_stdout(path) -> bool:
    """Whether ``path`` is :data:`STDOUT` (``"-"``).

    Parameters
    ----------
    path : str or path-like
        An output path as given (``"-"``, a file name or a Path).

    Returns
    -------
    bool
        True only for the string ``"-"``.
    """
    return isinstance(path, str) and path == STDOUT


def _link_message(what: str, p, kind: str) -> str:
    return (f"{what}: {str(p)!r} is a symbolic link; {kind} never follows or replaces a link it did not create "
            f"(give the link's target{', or - for standard output' if kind == 'an output' else ''})")


def check_target(path, what: str = "path") -> Path:
    """Check an output file's path: not a link, not a directory.

    Parameters
    ----------
    path : str or path-like
        The output file (it need not exist).
    what : str
        The argument or option for the message (``"--json"``).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ConfigError
        ``path`` is a symbolic link or a directory.
    """
    p = Path(path)
    try:
        st = os.lstat(p)
    except (FileNotFoundError, NotADirectoryError):     # checked by the writer (or the CLI) with its reason
        return p
    except OSError as err:
        raise ConfigError(f"{what}: cannot check {str(p)!r} ({err.strerror or err})") from None
    if stat.S_ISLNK(st.st_mode):
        raise ConfigError(_link_message(what, p, "an output"))
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(f"{what}: expected a file path, got the directory {str(p)!r}")
    return p


def output_dir(path, what: str = "out", create: bool = True) -> Path:
    """An output directory: not a link, created (with its parents) if ``create``.

    Parameters
    ----------
    path : str or path-like
        The directory to use.
    what : str
        The argument or option for the message.
    create : bool
        Make it if missing (default True).

    Returns
    -------
    pathlib.Path
        ``path`` as a Path (now an existing directory unless ``create`` is False).

    Raises
    ------
    ConfigError
        ``path`` is a symbolic link or exists and is not a directory.
    OSError
        It cannot be created.
    """
    p = Path(path)
    for attempt in (0, 1):
        try:
            st = os.lstat(p)
        except (FileNotFoundError, NotADirectoryError):
            if not create or attempt:
                return p
            missing = [a for a in (p, *p.parents) if not os.path.lexists(a)]
            os.makedirs(p, exist_ok=True)
            pending = _PENDING.get()
            if pending is not None:         # removed again if the unit fails
                pending.made.extend(missing)
            continue
        if stat.S_ISLNK(st.st_mode):
            raise ConfigError(_link_message(what, p, "an output directory"))
        if not stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{what}: expected a directory, got the file {str(p)!r}")
        return p
    return p


def output_subdir(root, rel, what: str = "out") -> Path:
    """``root / rel``, each directory of ``rel`` created by us or an existing directory, never a link.

    Parameters
    ----------
    root : path-like
        An output directory (as from :func:`output_dir`).
    rel : str or path-like
        A relative path of directories inside it.
    what : str
        The argument or option for the message.

    Returns
    -------
    pathlib.Path
        ``root / rel``, every directory of it existing.

    Raises
    ------
    ConfigError
        ``rel`` is absolute or climbs out of ``root``, or a component is a link or a file.
    """
    rel = Path(rel)
    if rel.is_absolute() or ".." in rel.parts:
        raise ConfigError(f"{what}: expected a relative path inside {str(root)!r}, got {str(rel)!r}")
    current = Path(root)
    for part in rel.parts:
        current = current / part
        try:
            st = os.lstat(current)
        except FileNotFoundError:
            with contextlib.suppress(FileExistsError):
                os.mkdir(current)
            st = os.lstat(current)
        if stat.S_ISLNK(st.st_mode):
            raise ConfigError(_link_message(what, current, "an output directory"))
        if not stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{what}: expected a directory, got the file {str(current)!r}")
    return current


def check_tree(root, rel, what: str = "out") -> Path:
    """Check (creating nothing) that the existing directories of ``rel`` under ``root`` and the file
    ``root / rel`` itself are not links.

    Parameters
    ----------
    root : path-like
        An output directory.
    rel : str or path-like
        A relative file path inside it (``paper/double/Makefile``).
    what : str
        The argument or option for the message.

    Returns
    -------
    pathlib.Path
        ``root / rel``.

    Raises
    ------
    ConfigError
        ``rel`` is absolute or climbs out of ``root``; a component is a link, or a directory
        component is a file.
    """
    rel = Path(rel)
    if rel.is_absolute() or ".." in rel.parts or not rel.parts:
        raise ConfigError(f"{what}: expected a relative path inside {str(root)!r}, got {str(rel)!r}")
    current = Path(root)
    for k, part in enumerate(rel.parts):
        current = current / part
        try:
            st = os.lstat(current)
        except FileNotFoundError:
            break
        if stat.S_ISLNK(st.st_mode):
            kind = "an output" if k == len(rel.parts) - 1 else "an output directory"
            raise ConfigError(_link_message(what, current, kind))
        if k < len(rel.parts) - 1 and not stat.S_ISDIR(st.st_mode):
            raise ConfigError(f"{what}: expected a directory, got the file {str(current)!r}")
    return Path(root) / rel


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


class _Pending:
    """The deferred renames of one :func:`together` block: target -> its temporary file."""

    def __init__(self):
        self.moves: dict[str, tuple[str, Path]] = {}
        self.made: list[Path] = []          # directories made for the outputs, innermost first

    def add(self, tmp: str, target: Path) -> None:
        key = os.path.abspath(target)
        old = self.moves.pop(key, None)
        if old is not None:                 # written twice: the later version wins
            with contextlib.suppress(OSError):
                os.unlink(old[0])
        self.moves[key] = (tmp, target)

    def commit(self) -> None:
        for tmp, target in self.moves.values():
            check_target(target)
        for tmp, target in list(self.moves.values()):
            os.replace(tmp, target)
            del self.moves[os.path.abspath(target)]

    def discard(self) -> None:
        for tmp, _ in self.moves.values():
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self.moves.clear()
        for d in self.made:                 # only if empty: nothing of anyone else is removed
            with contextlib.suppress(OSError):
                os.rmdir(d)
        self.made.clear()


@contextlib.contextmanager
def together():
    """Make the outputs written inside the block one unit: all renamed into place at its end, or
    (on any exception) none, their temporary files removed.

    Yields
    ------
    None
    """
    if _PENDING.get() is not None:         # nested: the outer block commits
        yield
        return
    pending = _Pending()
    token = _PENDING.set(pending)
    try:
        yield
        pending.commit()
    except BaseException:
        pending.discard()
        raise
    finally:
        _PENDING.reset(token)


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", *, what: str = "path", encoding: str | None = None,
                newline: str | None = None):
    """Open an output for writing by the rule of this module (temporary name, then rename).

    Parameters
    ----------
    path : str or path-like
        The output file; :data:`STDOUT` (``"-"``) is standard output.
    mode : {"w", "wb"}
    what : str
        The argument or option for messages.
    encoding, newline
        As :func:`open` (text mode).

    Yields
    ------
    file object

    Raises
    ------
    ConfigError
        ``path`` is a link or a directory.
    OSError
        The directory cannot be written or the write fails (its ``filename`` is ``path``); the
        temporary file is removed and ``path`` is as it was.
    """
    if mode not in ("w", "wb"):
        raise ConfigError(f"mode: expected 'w' or 'wb', got {mode!r}")
    binary = mode == "wb"
    if is_stdout(path):
        stream = _STDOUT.get() or sys.stdout
        stream = stream.buffer if binary else stream
        yield stream
        stream.flush()
        return
    p = check_target(path, what)
    try:
        st = os.stat(p)
    except OSError:
        st = None
    if st is not None and (stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode)):
        fd = os.open(p, os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0))
        with open(fd, mode, encoding=None if binary else (encoding or "utf-8"), newline=newline) as fh:
            yield fh
        return
    parent = p.parent if str(p.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=parent)
    except OSError as err:
        err.filename = str(p)
        raise
    try:
        with open(fd, mode, encoding=None if binary else (encoding or "utf-8"), newline=newline) as fh:
            yield fh
        os.chmod(tmp, _umask_mode())        # mkstemp makes 0600; give the file the usual permissions
        pending = _PENDING.get()
        if pending is not None:
            pending.add(tmp, p)
        else:
            os.replace(tmp, p)
    except BaseException as err:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(err, OSError) and err.filename in (None, tmp):
            err.filename = str(p)
        raise


def write_text(path, text: str, *, what: str = "path", newline: str | None = None) -> Path | str:
    """Write ``text`` to ``path`` by the rule of this module; returns ``path`` (``"-"``: standard output).

    Parameters
    ----------
    path : str or path-like
        The output file, or ``"-"`` for standard output.
    text : str
        The whole content to write.
    what : str
        The argument or option for messages.
    newline : str, optional
        As :func:`open`.

    Returns
    -------
    pathlib.Path or str
        ``path`` as a Path, or ``"-"``.

    Raises
    ------
    ConfigError, OSError
        As :func:`atomic_open`.
    """
    with atomic_open(path, "w", what=what, newline=newline) as fh:
        fh.write(text)
    return STDOUT if is_stdout(path) else Path(path)


def read_bounded(path, what: str = "path", limit: int = MAX_FILE_BYTES, errors: type = ConfigError) -> bytes:
    """Read a whole input file, refusing it before reading when it is larger than ``limit`` bytes.

    Parameters
    ----------
    path : str or path-like
        The input file.
    what : str
        The argument for the message.
    limit : int
        Bytes (default :data:`MAX_FILE_BYTES`).
    errors : type
        The exception class to raise (a ConfigError or ModelError).

    Returns
    -------
    bytes
        The file's whole content.

    Raises
    ------
    errors
        The file is not a regular file or is larger than ``limit`` (also if it grows while read).
    OSError
        It cannot be opened.
    """
    with open(path, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise errors(f"{what}: expected a regular file, got {str(path)!r}")
        if st.st_size > limit:
            raise errors(f"{what}: expected a file of at most {limit} bytes, got {st.st_size} bytes in {str(path)!r}")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise errors(f"{what}: expected a file of at most {limit} bytes, got more in {str(path)!r}")
    return data
