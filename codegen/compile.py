"""casadi.Function -> C source -> shared library (cached) -> casadi.Function loaded back.

Three layers, each usable alone:

* :func:`generate_source` - the C text of a Function (CasADi's ``CodeGenerator``), post-processed
  so that it compiles clean under ``-Wall -Wextra -Werror`` (CasADi leaves the ``iw``/``w``/``mem``
  parameters of its kernels unused) and, for ``real="float"``, so that it really computes in single
  precision (:func:`codegen.precision.to_single_precision`).
* :func:`compile_library` - compile a C source into a shared library in the per-user cache,
  keyed by a hash of the source, the compiler (resolved path and ``--version``) and the flags; the
  library is built into a temporary file inside the cache directory and moved into place with
  ``os.replace``, so two processes building the same key at once both succeed and a reader never
  sees a half-written library.
* :func:`compile_function` - both, then ``casadi.external(f.name(), path)``.

Configuration (argument > environment > default):

=================  ==========================  ===========================================
what               environment variable        default
=================  ==========================  ===========================================
compiler           ``FNNSMC_CC``               ``cc``, else ``gcc``
flags              ``FNNSMC_CFLAGS`` (shell    :data:`DEFAULT_FLAGS` (chosen by
                   words)                      ``bench/bench_codegen.py``)
cache directory    ``FNNSMC_CACHE_DIR``        ``$XDG_CACHE_HOME/fnnsmc-cg``, else
                                               ``~/.cache/fnnsmc-cg``
=================  ==========================  ===========================================

``-fPIC -shared`` and ``-lm`` are always added (they make it a loadable library); flags that would
make something else (:data:`NON_LIBRARY_FLAGS`: ``-c``, ``-E``, ``-S``, ``-o`` ...) and
``FNNSMC_CFLAGS`` that do not split into shell words are a :class:`symbolic.errors.ConfigError`
before anything is compiled.  A missing compiler, a failing compile, or a compiler that exits 0
without writing a shared library (checked: an ELF ``ET_DYN`` / Mach-O dylib file, then loaded)
raises :class:`symbolic.errors.CompilerError` carrying the compiler's own message;
:func:`compiler_available` lets a caller (the simulator) decide to fall back to the CasADi VM
before trying, and the simulator falls back on any ``CompilerError``.

The cache verifies what it loads
--------------------------------
* Each entry is ``<name>_<key>.so`` and its source ``<name>_<key>.c``; the source is written
  after the library (both by ``os.replace``) and its last line records the library's SHA-256
  (:data:`HASH_LINE`).  Before a cached library is returned (and so before ``casadi.external``)
  its bytes are hashed and compared with that record; a mismatch, a truncated, empty or foreign
  file, a missing record, or an entry that is not a regular file of ours writable only by us, is
  never loaded: it is rebuilt with a one-line :class:`CacheWarning`.  Installs and checks of one
  cache directory are serialised by an advisory ``flock`` on the directory, so a reader never
  sees a library with another build's record.
* Cache directories are created ``0700``.  An existing cache directory that another user owns or
  that is group- or world-writable is refused with a :class:`CacheWarning` naming it, and the
  private per-user default (``$XDG_CACHE_HOME/fnnsmc-cg``), else a fresh ``mkdtemp`` directory
  (``0700``, removed at exit), is used instead.
* Every directory on the way to the cache is trusted too (:func:`path_trust_problem`, checked at
  every use, not only the first): owned by this user or root, and not writable by group or others
  unless sticky (like ``/tmp``), in which case the entry under it must be this user's or root's.
  A symbolic link on the way is followed only if it is this user's or root's and sits in a trusted
  directory; another user's link is refused.  A user who can rename a directory on the way could
  otherwise swap the verified cache for theirs between the check and the load.
* What is loaded is exactly what was verified (:func:`load_verified`): the library and its record
  are opened once each (``O_NOFOLLOW``), checked through the descriptors (``fstat``), the library's
  bytes read once and hashed, and those bytes written to a private ``0700`` directory of this
  process, from which ``casadi.external`` and ``ctypes`` load them.  Swapping the cache file after
  the check changes nothing that is loaded.
"""
from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import os
import re
import shlex
import shutil
import stat
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import casadi as ca

try:
    import fcntl                        # POSIX: the advisory lock on the cache directory
except ImportError:                     # pragma: no cover - not POSIX: installs are still atomic renames
    fcntl = None

from symbolic.errors import CompilerError, ConfigError, check_c_name, check_choice

__all__ = [
    "DEFAULT_FLAGS",
    "STRICT_FLAGS",
    "CC_ENV",
    "CFLAGS_ENV",
    "CACHE_ENV",
    "NON_LIBRARY_FLAGS",
    "HASH_LINE",
    "CacheWarning",
    "find_compiler",
    "compiler_version",
    "compiler_available",
    "resolve_flags",
    "default_cache_dir",
    "generate_source",
    "generate_files",
    "compile_library",
    "compile_function",
    "cache_key",
    "verify_library",
    "load_verified",
    "path_trust_problem",
]

#: Optimisation flags used when neither ``flags=`` nor ``FNNSMC_CFLAGS`` is given.  ``-O1``,
#: measured with ``bench/bench_codegen.py --repeat 21`` (gcc 12, 2 cores): on the FNN-SMC step
#: and on the simulator's 1000-sample closed-loop chunk, ``-O2``/``-O3`` run only 4-13 % faster
#: (0.50/0.49 vs 0.56 us per step, 1.11/1.08 vs 1.15 us per sample) but compile 1.5-1.8 times
#: longer (0.37-0.42 s vs 0.24 s); a 10 s simulation runs 10^4 samples (about 10 ms), so the
#: compile dominates.  ``-O0`` runs 2.4-2.7 times slower.  The embedded Makefile uses -O2.  On the
#: simulator's compiled loop (:mod:`codegen.rollout`, 1,890 lines): -O1 12.1 ms per 10 s run, -O2
#: and -O3 within 3 %, -Og 15.9, -O0 32.3; compile 1.1 s (-O1, loaded machine), 0.7 (-Og), 0.4 (-O0).
DEFAULT_FLAGS = ("-O1",)
#: The warnings-as-errors set every generated source must pass (the round-trip tests use it).
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror")
CC_ENV = "FNNSMC_CC"
CFLAGS_ENV = "FNNSMC_CFLAGS"
CACHE_ENV = "FNNSMC_CACHE_DIR"

#: Compiler words that would not give a shared library at ``-o`` (compile/preprocess/assemble only,
#: another output, dependency or help output): rejected in ``flags`` and ``FNNSMC_CFLAGS``; the
#: ``-o`` prefix covers ``-ofile``.
NON_LIBRARY_FLAGS = ("-c", "-E", "-S", "-o", "-M", "-MM", "-fsyntax-only", "-###", "--help", "--version",
                     "-dumpversion", "-dumpmachine", "-print-search-dirs")
#: The record of a library's SHA-256, the last line of its ``.c`` beside it (``{}``: 64 hex digits).
HASH_LINE = "/* fnnsmc-cg: sha256 of the library {} */"
_HASH_RE = re.compile(r"/\* fnnsmc-cg: sha256 of the library ([0-9a-f]{64}) \*/\n?\Z")


class CacheWarning(UserWarning):
    """A cache directory or entry was not trusted (refused, or rebuilt instead of loaded)."""


_LIB_FLAGS = ("-fPIC", "-shared")
_LIBS = ("-lm",)
_LIB_SUFFIX = ".dylib" if sys.platform == "darwin" else ".so"
_VERSION_CACHE: dict[tuple, str] = {}


# ---------------------------------------------------------------------------------------------
# compiler, flags, cache directory

def find_compiler(compiler: str | os.PathLike | None = None) -> str:
    """Resolve the C compiler to an absolute path.

    Parameters
    ----------
    compiler : str or path-like, optional
        A command name looked up on ``PATH`` or a path.  Default: ``$FNNSMC_CC``, else ``cc``,
        else ``gcc``.

    Returns
    -------
    str
        The absolute path of an executable file.

    Raises
    ------
    CompilerError
        No such executable.
    """
    if compiler is None:
        compiler = os.environ.get(CC_ENV) or None
    if compiler is None:
        for cand in ("cc", "gcc"):
            path = shutil.which(cand)
            if path:
                return os.path.abspath(path)
        raise CompilerError(f"compiler: no C compiler found (tried cc, gcc on PATH; set {CC_ENV} or pass compiler=)")
    if not isinstance(compiler, (str, os.PathLike)) or not str(compiler):
        raise CompilerError(f"compiler: expected a command name or a path, got {compiler!r}")
    path = shutil.which(str(compiler))
    if path is None:
        raise CompilerError(f"compiler: {str(compiler)!r} is not an executable file or a command on PATH")
    return os.path.abspath(path)


def compiler_version(compiler: str | os.PathLike | None = None) -> str:
    """First line of ``<compiler> --version`` (memoised per path, size and mtime).

    Parameters
    ----------
    compiler : str or path-like, optional
        A command name looked up on ``PATH`` or a path, resolved by :func:`find_compiler`.
        Default: ``$FNNSMC_CC``, else ``cc``, else ``gcc``.

    Returns
    -------
    str
        The first line of the compiler's ``--version`` output (empty if it printed nothing).

    Raises
    ------
    CompilerError
        The compiler cannot be run or rejects ``--version``.
    """
    path = find_compiler(compiler)
    st = os.stat(path)
    memo = (path, st.st_size, st.st_mtime_ns)
    if memo not in _VERSION_CACHE:
        out = _run([path, "--version"], cwd=os.path.dirname(path) or ".", what=f"{path} --version")
        lines = out.strip().splitlines()
        _VERSION_CACHE[memo] = lines[0] if lines else ""
    return _VERSION_CACHE[memo]


def compiler_available(compiler: str | os.PathLike | None = None) -> bool:
    """True if the compiler resolves and answers ``--version`` (does not compile anything).

    Parameters
    ----------
    compiler : str or path-like, optional
        A command name looked up on ``PATH`` or a path.  Default: ``$FNNSMC_CC``, else ``cc``,
        else ``gcc``.

    Returns
    -------
    bool
        ``True`` if :func:`compiler_version` succeeds, ``False`` if it raises
        :class:`~symbolic.errors.CompilerError` (never raises itself).
    """
    try:
        compiler_version(compiler)
    except CompilerError:
        return False
    return True


def _check_library_flags(where: str, flags: tuple) -> tuple:
    for word in flags:
        if word in NON_LIBRARY_FLAGS or word.startswith(("-o", "--help")):
            raise ConfigError(f"{where}: {word!r} would not give a shared library (expected compile flags "
                              f"such as -O2 or -Wall; not any of {', '.join(NON_LIBRARY_FLAGS)}), got {list(flags)!r}")
    return flags


def resolve_flags(flags=None) -> tuple[str, ...]:
    """The compile flags: ``flags`` if given, else ``$FNNSMC_CFLAGS`` (shell words), else :data:`DEFAULT_FLAGS`.

    Parameters
    ----------
    flags : sequence of str, optional
        Separate compiler words such as ``["-O2", "-Wall"]``; ``None`` selects the environment
        variable or the default.

    Returns
    -------
    tuple of str
        The optimisation/warning flags (without the always-added ``-fPIC -shared`` and ``-lm``).

    Raises
    ------
    ConfigError
        ``flags`` is a bare string or holds non-strings (give a sequence of separate words);
        ``$FNNSMC_CFLAGS`` does not split into shell words (an unclosed quote); a word would not
        give a shared library (:data:`NON_LIBRARY_FLAGS`, ``-o<file>``).  The message names
        ``flags`` or ``FNNSMC_CFLAGS``.
    """
    if flags is None:
        env = os.environ.get(CFLAGS_ENV)
        if env is None:
            return DEFAULT_FLAGS
        try:
            words = tuple(shlex.split(env))
        except ValueError as err:       # shlex: "No closing quotation", "No escaped character"
            raise ConfigError(f"{CFLAGS_ENV}: expected compiler flags as shell words, got {env!r} ({err})") from None
        return _check_library_flags(CFLAGS_ENV, words)
    if isinstance(flags, (str, bytes)):
        raise ConfigError(f"flags: expected a sequence of separate words like ['-O2', '-Wall'], got the string {flags!r}")
    try:
        flags = tuple(flags)
    except TypeError:
        raise ConfigError(f"flags: expected a sequence of separate words like ['-O2', '-Wall'], got "
                          f"{type(flags).__name__}") from None
    if not all(isinstance(x, str) for x in flags):
        raise ConfigError(f"flags: expected strings, got {flags!r}")
    return _check_library_flags("flags", flags)


def default_cache_dir() -> Path:
    """``$FNNSMC_CACHE_DIR``, else ``$XDG_CACHE_HOME/fnnsmc-cg``, else ``~/.cache/fnnsmc-cg``.

    Returns
    -------
    pathlib.Path
        The per-user library cache directory (not created here; :func:`compile_library` creates
        it on first use).
    """
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "fnnsmc-cg"


def _run(cmd: list, *, cwd, what: str) -> str:
    try:
        proc = subprocess.run(cmd, check=True, cwd=cwd, capture_output=True, text=True)
    except FileNotFoundError as err:
        raise CompilerError(f"compiler: cannot run {cmd[0]!r}: {err.strerror}") from None
    except PermissionError as err:
        raise CompilerError(f"compiler: cannot run {cmd[0]!r}: {err.strerror}") from None
    except OSError as err:
        raise CompilerError(f"compiler: cannot run {cmd[0]!r}: {err}") from None
    except subprocess.CalledProcessError as err:
        msg = (err.stderr or "").strip() or (err.stdout or "").strip() or "(no output)"
        raise CompilerError(f"{what} failed with exit code {err.returncode}:\n{msg}") from None
    return proc.stdout + proc.stderr


# ---------------------------------------------------------------------------------------------
# source generation

_KERNEL_SIG = re.compile(
    r"^((?:static )?int \w+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
    r"casadi_real\* w, int mem\) ?\{)$", re.M)
_RELEASE_SIG = re.compile(r"^((?:\w+ )*void \w+_release\(int mem\) ?\{)$", re.M)


def _warning_clean(src: str) -> str:
    """Mark CasADi's possibly-unused kernel parameters as used (``-Wunused-parameter``)."""
    src = _KERNEL_SIG.sub(r"\1\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;", src)
    return _RELEASE_SIG.sub(r"\1\n  (void)mem;", src)


def _codegen_options(real: str, int_type: str | None, header: bool) -> dict:
    check_choice("real", real, ("double", "float"), ConfigError)
    opts = {"verbose": False, "with_header": bool(header), "casadi_real": real}
    if int_type is not None:
        check_choice("int_type", int_type, ("int", "long int", "long long int"), ConfigError)
        opts["casadi_int"] = int_type
    return opts


def _check_function(f) -> None:
    if not isinstance(f, ca.Function):
        raise ConfigError(f"f: expected a casadi.Function, got {type(f).__name__}")


def _postprocess(text: str, real: str) -> str:
    text = _warning_clean(text)
    if real == "float":
        from codegen.precision import to_single_precision
        text = to_single_precision(text)
    return text


def generate_source(f: ca.Function, *, real: str = "double", int_type: str | None = None) -> str:
    """The C source of ``f`` (one translation unit, no header), post-processed.

    Parameters
    ----------
    f : casadi.Function
        Any Function CasADi can generate code for.
    real : {"double", "float"}
        ``casadi_real``; ``"float"`` also rewrites literals and math calls to single precision.
    int_type : str, optional
        ``casadi_int`` (``"int"`` for embedded use); default CasADi's own (``long long int``),
        which :func:`casadi.external` requires.

    Returns
    -------
    str
        Deterministic text (CasADi writes no timestamps or paths); the internal symbols are
        prefixed with ``f.name()``.

    Raises
    ------
    ConfigError
        ``f`` is not a ``casadi.Function``, or ``real``/``int_type`` is not one of the choices.
    """
    _check_function(f)
    cg = ca.CodeGenerator(f"{f.name()}.c", _codegen_options(real, int_type, False))
    cg.add(f)
    return _postprocess(cg.dump(), real)


def generate_files(functions, name: str, *, real: str = "double", int_type: str | None = None) -> dict[str, str]:
    """C source and header for several Functions in one unit: ``{"<name>.c": ..., "<name>.h": ...}``.

    The header declares each Function's CasADi entry point and its work sizes
    (``<f>_SZ_ARG``, ``<f>_SZ_RES``, ``<f>_SZ_IW``, ``<f>_SZ_W``).

    Parameters
    ----------
    functions : iterable of casadi.Function
        The Functions to put in the unit (at least one), in the order they are emitted.
    name : str
        Stem of the two files; a C identifier.
    real : {"double", "float"}
        ``casadi_real``; ``"float"`` also rewrites literals and math calls to single precision.
    int_type : {"int", "long int", "long long int"}, optional
        ``casadi_int``; default CasADi's own (``long long int``).

    Returns
    -------
    dict of str to str
        ``{"<name>.c": source text, "<name>.h": header text}``, both post-processed like
        :func:`generate_source` (deterministic).

    Raises
    ------
    ConfigError
        ``name`` is not a C identifier, ``functions`` is empty or holds something that is not a
        ``casadi.Function``, or ``real``/``int_type`` is not one of the choices.
    """
    check_c_name("name", name, ConfigError)
    functions = list(functions)
    if not functions:
        raise ConfigError("functions: expected at least one casadi.Function, got none")
    for f in functions:
        _check_function(f)
    cg = ca.CodeGenerator(name, _codegen_options(real, int_type, True))
    for f in functions:
        cg.add(f)
    with tempfile.TemporaryDirectory(prefix="fnnsmc-cg-gen-") as tmp:
        cg.generate(tmp + os.sep)
        out = {}
        for suffix in (".c", ".h"):
            text = Path(tmp, name + suffix).read_text()
            out[name + suffix] = _postprocess(text, real)
    return out


# ---------------------------------------------------------------------------------------------
# compilation and the cache

def cache_key(source: str, compiler_path: str, version: str, flags) -> str:
    """Hex digest identifying one build: source, compiler path and version, and all flags.

    Parameters
    ----------
    source : str
        C source text (hashed with SHA-256).
    compiler_path : str
        Absolute path of the compiler (as from :func:`find_compiler`).
    version : str
        The compiler's version line (as from :func:`compiler_version`).
    flags : sequence of str
        The resolved compile flags (as from :func:`resolve_flags`); the always-added library
        flags and the platform are included too.

    Returns
    -------
    str
        32 lowercase hex digits (a truncated SHA-256), used in the library's file name.
    """
    blob = json.dumps({"source": hashlib.sha256(source.encode()).hexdigest(), "compiler": compiler_path,
                       "version": version, "flags": list(flags), "lib": list(_LIB_FLAGS + _LIBS),
                       "platform": sys.platform}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


# -- the cache directory: ours, 0700, never group/world-writable ------------------------------

_FALLBACK: list = []            # the mkdtemp fallback directory of this process (made at most once)


def _trust_problem(st: os.stat_result) -> str | None:
    """Why a cache directory or entry with this ``stat`` must not be trusted (None: it is ours, writable only by us)."""
    uid = os.getuid() if hasattr(os, "getuid") else None
    if uid is not None and st.st_uid != uid:
        return f"owned by uid {st.st_uid}, not by this user (uid {uid})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"group- or world-writable (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


_MAX_LINKS = 40                 # as the kernel's ELOOP limit


def path_trust_problem(path) -> str | None:
    """Why the directories on the way to ``path`` must not be trusted (None: they can be).

    Parameters
    ----------
    path : path-like
        A file or directory; it and its last component need not exist (only the existing
        directories on the way are checked; the last component itself is checked by the caller).

    Returns
    -------
    str or None
        ``None`` when every existing directory from ``/`` down to the parent of ``path`` is owned
        by this user or root and is not writable by group or others unless it is sticky (``/tmp``),
        and every symbolic link on the way (the last component's included) belongs to this user or
        root.  Otherwise the first untrusted directory or link and why.
    """
    uid = os.getuid() if hasattr(os, "getuid") else None
    trusted = (0, uid)
    todo = [c for c in reversed(str(os.path.join(os.getcwd(), os.fspath(path))).split(os.sep)) if c]
    current, links = os.sep, 0
    while True:
        if uid is not None:
            try:
                st = os.lstat(current)
            except FileNotFoundError:
                return None                 # not made yet: whoever makes it is this process
            except OSError as err:
                return f"{current} cannot be checked ({err.strerror or err})"
            if st.st_uid not in trusted:
                return f"{current} is owned by uid {st.st_uid}, not by this user (uid {uid}) or root"
            if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) and not st.st_mode & stat.S_ISVTX and todo:
                return (f"{current} is writable by other users (mode {stat.S_IMODE(st.st_mode):04o}) "
                        f"and not sticky")
        if not todo:
            return None
        comp = todo.pop()
        if comp == ".":
            continue
        if comp == "..":
            current = os.path.dirname(current)
            continue
        nxt = os.path.join(current, comp)
        try:
            st = os.lstat(nxt)
        except FileNotFoundError:
            return None
        except OSError as err:
            return f"{nxt} cannot be checked ({err.strerror or err})"
        if stat.S_ISLNK(st.st_mode):
            if uid is not None and st.st_uid not in trusted:
                return f"{nxt} is a symbolic link of uid {st.st_uid}, not of this user (uid {uid}) or root"
            links += 1
            if links > _MAX_LINKS:
                return f"{nxt}: too many levels of symbolic links"
            target = os.readlink(nxt)
            if os.path.isabs(target):
                current = os.sep
            todo.extend(c for c in reversed(target.split(os.sep)) if c)
            continue
        if not todo:                        # the last component: the caller checks it
            return None
        current = nxt


def _prepare_dir(cache: Path) -> str | None:
    """Create ``cache`` (mode 0700) if missing; return why it is not trusted (None: trusted)."""
    try:
        os.makedirs(cache, mode=0o700, exist_ok=True)
        st = os.stat(cache)
    except OSError as err:
        raise CompilerError(f"cache_dir: cannot write the library cache {str(cache)!r} ({err.strerror or err}); "
                            f"set {CACHE_ENV} or pass cache_dir=") from None
    if not stat.S_ISDIR(st.st_mode):
        raise CompilerError(f"cache_dir: cannot write the library cache {str(cache)!r} (not a directory); "
                            f"set {CACHE_ENV} or pass cache_dir=")
    return path_trust_problem(cache) or _trust_problem(st)


def _private_fallback(refused: Path) -> Path:
    """The per-user default cache if it is not ``refused`` and is trusted, else one fresh mkdtemp directory."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    default = (Path(xdg) if xdg else Path.home() / ".cache") / "fnnsmc-cg"
    if os.path.abspath(default) != os.path.abspath(refused):
        try:
            if _prepare_dir(default) is None:
                return default
        except CompilerError:
            pass                         # cannot create the default: the temporary directory below
    if not _FALLBACK:
        tmp = Path(tempfile.mkdtemp(prefix="fnnsmc-cg-cache-"))     # mode 0700
        atexit.register(shutil.rmtree, tmp, ignore_errors=True)
        _FALLBACK.append(tmp)
    return _FALLBACK[0]


def _cache_dir(cache_dir) -> Path:
    """The cache directory to use: ``cache_dir``/the default, created 0700; a refused one is replaced
    by :func:`_private_fallback` with a :class:`CacheWarning`."""
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    problem = _prepare_dir(cache)
    if problem is None:
        return cache
    where = "cache_dir" if cache_dir is not None else CACHE_ENV if os.environ.get(CACHE_ENV) else "cache directory"
    fallback = _private_fallback(cache)
    warnings.warn(f"{where}: not using the library cache {str(cache)!r}: it is {problem}, so another user could "
                  f"plant a library there; using the private cache {str(fallback)!r} instead", CacheWarning,
                  stacklevel=4)
    return fallback


@contextlib.contextmanager
def _locked(cache: Path, exclusive: bool):
    """An advisory ``flock`` on the cache directory: installs exclusive, checks shared (no-op without fcntl)."""
    if fcntl is None:
        yield
        return
    fd = os.open(cache, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        yield
    finally:
        os.close(fd)                    # closing releases the lock


# -- the entries: a library and its source, whose last line records the library's sha256 -------------

_LEGACY = "no recorded hash"


def _not_a_library(path: Path) -> str | None:
    """Why ``path`` is not a shared library for this platform (None: it is one, by its header)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
    except FileNotFoundError:
        return "no library was written"
    except OSError as err:
        return f"the library cannot be read ({err.strerror or err})"
    return _not_a_library_head(head)


def _not_a_library_head(head: bytes) -> str | None:
    """Why a file starting with ``head`` (its first 64 bytes) is not a shared library (None: it is one)."""
    if not head:
        return "the library is empty"
    if sys.platform == "darwin":
        if head[:4] in (b"\xca\xfe\xba\xbe", b"\xbe\xba\xfe\xca"):         # universal (fat) binary
            return None
        if head[:4] not in (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe") or len(head) < 16:
            return "the file is not a Mach-O library"
        ftype = int.from_bytes(head[12:16], "little")
        return None if ftype in (6, 8) else f"the file is a Mach-O file of type {ftype}, not a dylib or bundle"
    if head[:4] != b"\x7fELF" or len(head) < 18:
        return "the file is not an ELF shared library"
    e_type = int.from_bytes(head[16:18], "little" if head[5] == 1 else "big")
    return None if e_type == 3 else f"the file is an ELF file of type {e_type}, not a shared object (type 3)"


def _open_entry(path: Path, what: str):
    """Open a cache file without following a link; ``(fd, None)`` or ``(None, why it is refused)``."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        return None, f"{what} is missing"
    except OSError as err:
        if os.path.islink(path):
            return None, f"{what} is not a regular file"
        return None, f"{what} cannot be read ({err.strerror or err})"
    st = os.fstat(fd)
    problem = None if stat.S_ISREG(st.st_mode) else f"{what} is not a regular file"
    if problem is None:
        trust = _trust_problem(st)
        problem = None if trust is None else f"{what} is {trust}"
    if problem is not None:
        os.close(fd)
        return None, problem
    return fd, None


def _read_fd(fd: int, offset: int = 0) -> bytes:
    chunks = []
    os.lseek(fd, offset, os.SEEK_SET)
    while True:
        chunk = os.read(fd, 1 << 20)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def _read_verified(lib) -> tuple[bytes | None, str | None]:
    """``(the library's bytes, None)`` if they match the record, else ``(None, the reason)``.

    Each file is opened once without following links and checked through its descriptor, and the
    bytes that are hashed are the bytes returned (nothing is read again by path)."""
    lib = Path(lib)
    lfd, problem = _open_entry(lib, "the library")
    if problem is not None:
        return None, problem
    try:
        sfd, problem = _open_entry(lib.with_suffix(".c"), "its source (which holds the hash)")
        if problem is not None:
            return None, problem
        try:
            data = _read_fd(lfd)
            tail = _read_fd(sfd, max(0, os.fstat(sfd).st_size - 256)).decode("ascii", errors="replace")
        except OSError as err:
            return None, f"the entry cannot be read ({err.strerror or err})"
        finally:
            os.close(sfd)
    finally:
        os.close(lfd)
    problem = _not_a_library_head(data[:64])
    if problem is not None:
        return None, problem
    m = _HASH_RE.search(tail)
    if m is None:
        return None, _LEGACY
    if hashlib.sha256(data).hexdigest() != m.group(1):
        return None, "its sha256 differs from the one recorded when it was built (truncated, modified or replaced)"
    return data, None


def verify_library(lib) -> str | None:
    """Check a cached library against the SHA-256 recorded in its ``.c`` beside it.

    Parameters
    ----------
    lib : path-like
        ``<cache>/<name>_<key>.so``.

    Returns
    -------
    str or None
        ``None`` when the library and its source are regular files owned by this user, writable
        only by it, the library is a shared library and its SHA-256 equals the record; otherwise
        the reason it must not be loaded (missing, empty, truncated, modified, foreign, ...).
    """
    return _read_verified(lib)[1]


_LOAD_DIR: list = []            # this process's private directory of verified copies (made at most once)


def _load_dir() -> Path:
    if not _LOAD_DIR:
        try:
            tmp = Path(tempfile.mkdtemp(prefix="fnnsmc-cg-load-"))     # mode 0700, ours
        except OSError as err:
            raise CompilerError(f"cache: cannot make a private directory to load libraries from "
                                f"({err.strerror or err}); set TMPDIR") from None
        problem = path_trust_problem(tmp)
        if problem is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            raise CompilerError(f"cache: not loading libraries from {str(tmp)!r}: {problem}; set TMPDIR to a "
                                f"private directory")
        atexit.register(shutil.rmtree, tmp, ignore_errors=True)
        _LOAD_DIR.append(tmp)
    return _LOAD_DIR[0]


def load_verified(lib) -> Path:
    """Verify a cached library and return a private copy of exactly the bytes that were verified.

    Parameters
    ----------
    lib : path-like
        ``<cache>/<name>_<key>.so`` (as from :func:`compile_library`).

    Returns
    -------
    pathlib.Path
        ``<private dir>/<name>_<key>_<sha256 prefix>.so`` in a ``0700`` directory of this process
        (removed at exit), holding the bytes whose SHA-256 matched the record: the path to give to
        ``casadi.external`` or ``ctypes.CDLL``.

    Raises
    ------
    CompilerError
        The entry fails :func:`verify_library` (the message says why), a directory on the way to
        it is not trusted (:func:`path_trust_problem`; its own directory must be this user's and
        writable only by it), or no private directory can be made.
    """
    lib = Path(lib)
    try:
        where = path_trust_problem(lib) or _trust_problem(os.stat(lib.parent))
    except OSError as err:
        where = f"its directory cannot be checked ({err.strerror or err})"
    if where is not None:               # a record in a directory others can write proves nothing
        raise CompilerError(f"cache: not loading {str(lib)!r}: its directory is not trusted ({where})")
    with _locked(lib.parent, exclusive=False):
        data, reason = _read_verified(lib)
    if reason is not None:
        raise CompilerError(f"cache: not loading {str(lib)!r}: {reason}")
    digest = hashlib.sha256(data).hexdigest()
    folder = _load_dir()
    dest = folder / f"{lib.stem}_{digest[:16]}{_LIB_SUFFIX}"
    if not os.path.lexists(dest):
        tmp = None
        try:
            fd, tmp = tempfile.mkstemp(prefix=".load_", suffix=_LIB_SUFFIX, dir=folder)
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.chmod(tmp, 0o500)
            os.replace(tmp, dest)
        except BaseException as err:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
            if isinstance(err, OSError):
                raise CompilerError(f"cache: cannot copy {str(lib)!r} to the private directory {str(folder)!r} to "
                                    f"load it ({err.strerror or err}); set TMPDIR") from None
            raise
    return dest


def compile_library(source: str, name: str, *, compiler=None, flags=None, cache_dir=None) -> Path:
    """Compile ``source`` to a shared library in the cache (or return the verified cached one).

    Parameters
    ----------
    source : str
        C source text.
    name : str
        Stem of the library file (``<name>_<key>.so``); a C identifier.
    compiler, flags, cache_dir
        See the module docstring for their defaults and environment overrides.

    Returns
    -------
    pathlib.Path
        The library.  Its source is kept beside it as ``<name>_<key>.c``, whose last line records
        the library's SHA-256 (:data:`HASH_LINE`).  A cached library is returned only if
        :func:`verify_library` passes; otherwise it is rebuilt (a :class:`CacheWarning`, except for
        an entry of an older version that recorded no hash).

    Raises
    ------
    CompilerError
        The compiler is missing or fails (the message holds its output), exits 0 without writing a
        shared library, or the cache directory cannot be written.
    ConfigError
        ``source`` is not a str, ``name`` is not a C identifier, or ``flags`` (or
        ``$FNNSMC_CFLAGS``) is malformed or would not give a shared library.

    Warns
    -----
    CacheWarning
        The cache directory was refused (another user's, or group/world-writable: a private one is
        used instead), or a cached entry failed verification and was rebuilt.
    """
    if not isinstance(source, str):
        raise ConfigError(f"source: expected C source text (str), got {type(source).__name__}")
    check_c_name("name", name, ConfigError)
    flags = resolve_flags(flags)
    cc = find_compiler(compiler)
    version = compiler_version(cc)
    cache = _cache_dir(cache_dir)
    key = cache_key(source, cc, version, flags)
    lib = cache / f"{name}_{key}{_LIB_SUFFIX}"
    if os.path.lexists(lib):
        with _locked(cache, exclusive=False):
            reason = verify_library(lib)
        if reason is None:
            return lib
        if reason != _LEGACY:
            warnings.warn(f"cache: not loading {str(lib)!r}: {reason}; rebuilding it", CacheWarning, stacklevel=3)
    try:
        fd, tmp_src = tempfile.mkstemp(prefix=f".{name}_", suffix=".c", dir=cache)
    except OSError as err:
        raise CompilerError(f"cache_dir: cannot write the library cache {str(cache)!r} ({err.strerror or err}); "
                            f"set {CACHE_ENV} or pass cache_dir=") from None
    tmp_lib = tmp_src[:-2] + _LIB_SUFFIX
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        what = f"compiling {name} with {shlex.join([cc, *flags])}"
        cmd = [cc, *flags, *_LIB_FLAGS, os.path.basename(tmp_src), "-o", os.path.basename(tmp_lib), *_LIBS]
        _run(cmd, cwd=cache, what=what)
        problem = _not_a_library(Path(tmp_lib))
        if problem is not None:
            raise CompilerError(f"{what}: the compiler exited with status 0 but {problem}")
        os.chmod(tmp_lib, 0o700)
        with open(tmp_lib, "rb") as fh:
            digest = hashlib.sha256(fh.read()).hexdigest()
        with open(tmp_src, "a") as fh:
            fh.write(("" if source.endswith("\n") or not source else "\n") + HASH_LINE.format(digest) + "\n")
        try:
            with _locked(cache, exclusive=True):
                os.replace(tmp_lib, lib)                        # the library first,
                os.replace(tmp_src, cache / f"{name}_{key}.c")  # then its record
        except OSError as err:                                  # e.g. a directory where the entry belongs
            raise CompilerError(f"cache_dir: cannot install {str(lib)!r} in the library cache "
                                f"({err.strerror or err}); remove it, set {CACHE_ENV} or pass cache_dir=") from None
    except OSError as err:              # a full disk while writing the source or hashing: name the cache
        raise CompilerError(f"cache_dir: cannot write the library cache {str(cache)!r} ({err.strerror or err}); "
                            f"set {CACHE_ENV} or pass cache_dir=") from None
    finally:
        for leftover in (tmp_src, tmp_lib):
            if os.path.exists(leftover):
                os.unlink(leftover)
    return lib


def compile_function(f: ca.Function, *, compiler=None, flags=None, cache_dir=None) -> ca.Function:
    """Generate C for ``f``, compile it (cached, verified) and load it back with ``casadi.external``.

    Parameters
    ----------
    f : casadi.Function
        The Function to compile; its name becomes the library stem and the external's name.
    compiler : str or path-like, optional
        Default ``$FNNSMC_CC``, else ``cc``/``gcc``.
    flags : sequence of str, optional
        Default ``$FNNSMC_CFLAGS``, else :data:`DEFAULT_FLAGS`.
    cache_dir : path-like, optional
        Default :func:`default_cache_dir`.

    Returns
    -------
    casadi.Function
        Same name, inputs and outputs as ``f``, evaluated by the compiled code.

    Raises
    ------
    CompilerError
        The compiler is missing or fails, or what it wrote does not load as a library with the
        Function (the entry is then removed from the cache).
    ConfigError
        ``f`` is not a ``casadi.Function`` or ``flags`` is malformed.

    Warns
    -----
    CacheWarning
        As :func:`compile_library`.
    """
    _check_function(f)
    lib = compile_library(generate_source(f), f.name(), compiler=compiler, flags=flags, cache_dir=cache_dir)
    private = load_verified(lib)
    try:
        return ca.external(f.name(), str(private))
    except RuntimeError as err:         # casadi's loader: the library (verified above) does not load
        for path in (lib, lib.with_suffix(".c")):
            try:
                os.unlink(path)
            except FileNotFoundError:
                pass
        first = next((ln.strip() for ln in str(err).splitlines() if "Cannot load" in ln or "symbol" in ln),
                     str(err).strip().splitlines()[0] if str(err).strip() else "")
        raise CompilerError(f"compiler: what it built for {f.name()} does not load as a library with that "
                            f"Function ({first}); removed {str(lib)!r} from the cache") from None
