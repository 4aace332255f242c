"""The compile cache verifies what it loads and trusts only directories and entries of this user.

Issue 13, item 2: a corrupt entry (truncated, flipped bytes, empty, a foreign library) is rebuilt
with a one-line :class:`codegen.compile.CacheWarning`, never loaded; a cache directory that is
group/world-writable or another user's is refused for a private one; new directories are 0700.

The entries are built with :func:`compile_library` (which never loads them) and loaded once by
:func:`compile_function` afterwards: a process that has a library loaded keeps its mapping, so a
test must not corrupt a library it has already loaded (the real case is a later process).  The C
compiler runs twice (the fixture); the entries and rebuilds here use a "compiler" that copies the
good library to ``-o`` (the cache logic does not depend on which compiler wrote the bytes, and a
copy takes milliseconds where gcc takes a few hundred).
"""
import hashlib
import os
import shutil
import stat
import textwrap

import casadi as ca
import numpy as np
import pytest

from codegen import compile as cg

# slow: the module fixture compiles twice (about 0.5 s); the tests after it take milliseconds each
pytestmark = [pytest.mark.skipif(not cg.compiler_available(), reason="no C compiler (cc/gcc or $FNNSMC_CC)"),
              pytest.mark.slow]

IS_ROOT = hasattr(os, "getuid") and os.getuid() == 0
NOBODY = 65534              # the conventional uid of "nobody": another user than the test's


def _function(name: str = "cachesq", power: int = 2) -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function(name, [x], [x ** power + 1.0], ["x"], ["y"])


def _check_numbers(g: ca.Function) -> None:
    # x**2 + 1 at (3, -2); the foreign library computing x**3 + 1 would give (28, -7): exact in binary
    np.testing.assert_array_equal(np.asarray(g([3.0, -2.0])).ravel(), [10.0, 5.0])


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """``(lib, foreign, marker, cc)``: one good entry of ``cachesq`` (built under umask 022 by ``cc``,
    never loaded here); a foreign library exporting the same symbol that computes x**3 + 1 and whose
    constructor creates ``marker`` if it is ever loaded; ``cc``, a compiler that copies the good
    library (compiled by the real compiler) to its ``-o``.  Tests copy the entry (the key does not
    depend on the directory)."""
    root = tmp_path_factory.mktemp("built")
    good = cg.compile_library(cg.generate_source(_function()), "cachesq", cache_dir=root / "gcc")
    marker = root / "constructor-ran"
    evil = cg.generate_source(_function(power=3)) + textwrap.dedent(f"""
        #include <stdio.h>
        __attribute__((constructor)) static void planted(void) {{
          FILE* fh = fopen("{marker}", "w"); if (fh) fclose(fh);
        }}
        """)
    foreign = cg.compile_library(evil, "cachesq", cache_dir=root / "foreign")
    cc = root / "copycc"
    cc.write_text(f"""#!/bin/sh
case "$*" in *--version*) echo "copycc 1 (copies a prebuilt library)"; exit 0;; esac
out=""; prev=""
for a in "$@"; do [ "$prev" = "-o" ] && out="$a"; prev="$a"; done
exec cp {good} "$out"
""")
    cc.chmod(0o755)
    old = os.umask(0o022)
    try:
        lib = cg.compile_library(cg.generate_source(_function()), "cachesq", compiler=cc,
                                 cache_dir=root / "a" / "b" / "cache")
    finally:
        os.umask(old)
    return lib, foreign, marker, cc


def _entry(built, cache):
    """Copy the good entry into ``cache`` (mode 0700); return the library path there."""
    cache.mkdir(mode=0o700, parents=True, exist_ok=True)
    lib = built[0]
    for p in (lib, lib.with_suffix(".c")):
        shutil.copy2(p, cache / p.name)
    return cache / lib.name


def _truncate(lib, foreign):
    with open(lib, "r+b") as fh:
        fh.truncate(os.path.getsize(lib) // 2)


def _flip(lib, foreign):
    data = bytearray(lib.read_bytes())
    for k in range(len(data) // 3, len(data) // 3 + 64):
        data[k] ^= 0xFF
    lib.write_bytes(bytes(data))


def _empty(lib, foreign):
    lib.write_bytes(b"")


def _foreign(lib, foreign):
    shutil.copyfile(foreign, lib)


@pytest.mark.parametrize("corrupt", [_truncate, _flip, _empty, _foreign],
                         ids=["truncated", "flipped", "empty", "foreign"])
def test_a_corrupt_entry_is_rebuilt_never_loaded(built, tmp_path, corrupt):
    lib = _entry(built, tmp_path / "cache")
    corrupt(lib, built[1])
    assert cg.verify_library(lib) is not None
    with pytest.warns(cg.CacheWarning, match=r"cache: not loading .*cachesq_\w+\.so.*(differs|empty).*rebuilding it"):
        g = cg.compile_function(_function(), compiler=built[3], cache_dir=lib.parent)
    _check_numbers(g)
    assert cg.verify_library(lib) is None
    assert sorted(p.suffix for p in lib.parent.iterdir()) == [".c", ".so"]       # no temporary left
    assert not built[2].exists(), "the foreign library was loaded"


def test_verify_library_names_each_problem(built, tmp_path):
    lib = _entry(built, tmp_path / "cache")
    assert cg.verify_library(lib) is None
    src = lib.with_suffix(".c")
    text = src.read_text()
    digest = hashlib.sha256(lib.read_bytes()).hexdigest()
    assert text.splitlines()[-1] == cg.HASH_LINE.format(digest)
    src.write_text(text.replace(digest, "0" * 64))
    assert cg.verify_library(lib) == ("its sha256 differs from the one recorded when it was built "
                                      "(truncated, modified or replaced)")
    src.write_text(text.replace(cg.HASH_LINE.format(digest), ""))
    assert cg.verify_library(lib) == "no recorded hash"       # an older version's entry: rebuilt without a warning
    src.unlink()
    assert cg.verify_library(lib) == "its source (which holds the hash) is missing"
    src.write_text(text)
    assert cg.verify_library(lib) is None
    lib.chmod(0o766)
    assert cg.verify_library(lib) == "the library is group- or world-writable (mode 0766)"
    lib.chmod(0o700)
    lib.write_bytes(b"!<arch>\n" + bytes(100))                              # a static archive
    assert cg.verify_library(lib) == "the file is not an ELF shared library"
    lib.write_bytes(built[0].read_bytes()[:16] + b"\x01\x00" + bytes(100))  # ELF header of a relocatable (-c)
    assert cg.verify_library(lib) == "the file is an ELF file of type 1, not a shared object (type 3)"
    lib.unlink()
    lib.symlink_to(built[0])
    assert cg.verify_library(lib) == "the library is not a regular file"
    assert cg.verify_library(tmp_path / "none.so") == "the library is missing"


def test_an_entry_without_a_record_is_rebuilt_quietly(built, tmp_path, recwarn):
    """An entry of an older version (source without the hash line) is rebuilt without a warning."""
    lib = _entry(built, tmp_path / "cache")
    src = lib.with_suffix(".c")
    src.write_text("\n".join(src.read_text().splitlines()[:-1]) + "\n")
    assert cg.verify_library(lib) == "no recorded hash"
    g = cg.compile_function(_function(), compiler=built[3], cache_dir=lib.parent)
    _check_numbers(g)
    assert cg.verify_library(lib) is None                   # rebuilt: the record is back
    assert not [w for w in recwarn if issubclass(w.category, cg.CacheWarning)]


def test_new_cache_directories_are_private(built):
    cache = built[0].parent                                  # made by compile_library under umask 022
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert stat.S_IMODE(cache.parent.stat().st_mode) == 0o755   # only the cache itself is made private
    for p in cache.iterdir():
        assert not p.stat().st_mode & (stat.S_IWGRP | stat.S_IWOTH), p


def test_a_world_writable_cache_directory_is_refused(built, tmp_path, monkeypatch):
    """The issue's case: a library planted under the predictable name (with a forged hash record) in
    a world-writable FNNSMC_CACHE_DIR is not loaded (its constructor does not run); the run uses
    the private per-user cache and gives the right numbers."""
    lib_good, planted, marker, _ = built
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    lib = shared / lib_good.name                           # the name the victim will look up
    shutil.copyfile(planted, lib)
    lib.with_suffix(".c").write_text(cg.generate_source(_function())
                                     + cg.HASH_LINE.format(hashlib.sha256(lib.read_bytes()).hexdigest()) + "\n")
    assert cg.verify_library(lib) is None                   # a perfect forgery: only the directory betrays it
    _entry(built, tmp_path / "xdg" / "fnnsmc-cg")
    monkeypatch.setenv(cg.CACHE_ENV, str(shared))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    with pytest.warns(cg.CacheWarning, match=r"FNNSMC_CACHE_DIR: not using the library cache .*shared.*group- or "
                                             r"world-writable \(mode 0777\).*using the private cache .*xdg/fnnsmc-cg"):
        g = cg.compile_function(_function(), compiler=built[3])
    _check_numbers(g)
    assert not marker.exists()


def test_a_refused_default_falls_back_to_a_fresh_private_directory(built, tmp_path, monkeypatch):
    monkeypatch.delenv(cg.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    default = tmp_path / "fnnsmc-cg"
    default.mkdir(mode=0o700)
    default.chmod(0o775)
    monkeypatch.setattr(cg, "_FALLBACK", [])
    fallback = cg._private_fallback(default)                # the default itself is refused: a fresh mkdtemp
    try:
        assert fallback.name.startswith("fnnsmc-cg-cache-") and fallback.parent != tmp_path
        assert stat.S_IMODE(fallback.stat().st_mode) == 0o700
        assert cg._private_fallback(default) == fallback    # one per process
        lib = _entry(built, fallback)
        source = cg.generate_source(_function())
        with pytest.warns(cg.CacheWarning, match=r"cache directory: not using .*fnnsmc-cg.*mode 0775.*using the "
                                                 r"private cache .*fnnsmc-cg-cache-"):
            assert cg.compile_library(source, "cachesq", compiler=built[3]) == lib    # found there, verified
        assert not list(default.iterdir())
    finally:
        shutil.rmtree(fallback)


@pytest.mark.skipif(not IS_ROOT, reason="chown to another user needs root")
def test_a_cache_directory_or_entry_of_another_user_is_refused(built, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    mine = _entry(built, tmp_path / "xdg" / "fnnsmc-cg")
    theirs = tmp_path / "theirs"
    theirs.mkdir(mode=0o700)
    os.chown(theirs, NOBODY, NOBODY)
    source = cg.generate_source(_function())
    with pytest.warns(cg.CacheWarning, match=rf"cache_dir: not using .*theirs.*owned by uid {NOBODY}"):
        assert cg.compile_library(source, "cachesq", compiler=built[3], cache_dir=theirs) == mine
    assert not list(theirs.iterdir())
    # an entry of another user inside our own directory is not trusted (rebuilt like a corrupt one)
    os.chown(mine, NOBODY, NOBODY)
    assert cg.verify_library(mine) == f"the library is owned by uid {NOBODY}, not by this user (uid {os.getuid()})"
    os.chown(mine, os.getuid(), os.getgid())
    os.chown(mine.with_suffix(".c"), NOBODY, NOBODY)
    assert cg.verify_library(mine).startswith(f"its source (which holds the hash) is owned by uid {NOBODY}")




def test_an_entry_that_cannot_be_replaced_is_a_compiler_error(built, tmp_path):
    """A directory where the library belongs: never loaded, and the failed install is a CompilerError
    (the simulator's fallback to the VM), not an OSError traceback."""
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    (cache / built[0].name).mkdir()
    with pytest.warns(cg.CacheWarning, match="the library is not a regular file; rebuilding it"):
        with pytest.raises(cg.CompilerError, match=r"cache_dir: cannot install .*cachesq_\w+\.so.* \(Is a directory\)"):
            cg.compile_library(cg.generate_source(_function()), "cachesq", compiler=built[3], cache_dir=cache)
    assert sorted(p.name for p in cache.iterdir()) == [built[0].name]      # no temporary left


# -- issue 25, item 1: load exactly the verified bytes; every directory on the way is trusted ------

class _SwapAfterHash:
    """``hashlib`` for :mod:`codegen.compile` whose sha256 of the library's bytes, once computed,
    swaps the file on disk for the foreign library: the attacker winning the race between the
    check and the load (deterministically)."""

    def __init__(self, lib, foreign, at):
        self.lib, self.foreign, self.size, self.swapped = lib, foreign, os.path.getsize(lib), False
        self.at = at                    # swap after the at-th hash of the library's bytes

    def __getattr__(self, name):
        return getattr(hashlib, name)

    def sha256(self, data=b""):
        h = hashlib.sha256(data)
        if len(data) == self.size and not self.swapped:
            self.at -= 1
        if self.at == 0 and not self.swapped:
            tmp = self.lib.with_name(".swap")
            shutil.copyfile(self.foreign, tmp)
            os.chmod(tmp, 0o700)
            os.replace(tmp, self.lib)
            self.swapped = True
        return h


@pytest.mark.parametrize("at", [1, 2], ids=["after-the-cache-check", "after-the-load-check"])
def test_the_loaded_bytes_are_the_verified_bytes(built, tmp_path, monkeypatch, at):
    """The library is swapped for a foreign one right after its hash was checked: the foreign
    library never runs.  Swapped after the cache's check, the load's own check refuses it (one
    line); swapped after the load's check, what is loaded is still the verified library (a private
    copy of exactly the bytes that were hashed)."""
    lib = _entry(built, tmp_path / "cache")
    swap = _SwapAfterHash(lib, built[1], at)
    monkeypatch.setattr(cg, "hashlib", swap)
    try:
        g = cg.compile_function(_function(), compiler=built[3], cache_dir=lib.parent)
    except cg.CompilerError as err:
        assert at == 1 and "sha256 differs" in str(err) and "\n" not in str(err)
    else:
        _check_numbers(g)
    assert swap.swapped
    assert not built[2].exists(), "the foreign library's constructor ran"


def test_the_rollout_loop_loads_the_verified_bytes(built, tmp_path, monkeypatch):
    """codegen.rollout loads through the same private copy (not the cache path)."""
    from codegen import rollout
    seen = []
    monkeypatch.setattr(rollout.ctypes, "CDLL", lambda path: seen.append(path) or (_ for _ in ()).throw(OSError("x")))
    monkeypatch.setattr(rollout, "compile_library", lambda *a, **k: _entry(built, tmp_path / "cache"))
    t, x, s = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("s", 1)
    sample = ca.Function("rl", [t, x, s], [x + t, s], ["t", "x", "s"], ["x_next", "s_next"])
    with pytest.raises(cg.CompilerError, match="does not load"):
        rollout.CompiledLoop(sample, name="cachesq")
    assert len(seen) == 1 and os.path.dirname(seen[0]) != str(tmp_path / "cache")
    assert open(seen[0], "rb").read() == built[0].read_bytes()


def test_path_trust_problem_rules(tmp_path):
    assert cg.path_trust_problem("/") is None
    assert cg.path_trust_problem(tmp_path) is None           # /tmp is sticky; pytest's directories are ours
    open_dir = tmp_path / "open"
    open_dir.mkdir()
    open_dir.chmod(0o777)
    assert cg.path_trust_problem(open_dir / "cache") == (f"{open_dir} is writable by other users (mode 0777) "
                                                         f"and not sticky")
    sticky = tmp_path / "sticky"
    sticky.mkdir()
    sticky.chmod(0o1777)
    (sticky / "mine").mkdir()
    assert cg.path_trust_problem(sticky / "mine") is None
    (tmp_path / "link").symlink_to(sticky / "mine")            # our own link in our directory: followed
    assert cg.path_trust_problem(tmp_path / "link" / "x") is None
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    assert "too many levels of symbolic links" in cg.path_trust_problem(tmp_path / "loop")


@pytest.mark.skipif(not IS_ROOT, reason="chown to another user needs root")
def test_a_cache_under_another_users_directory_is_refused(built, tmp_path, monkeypatch):
    """The issue's case: FNNSMC_CACHE_DIR (ours, 0700) inside a directory another user owns (who
    can swap our directory for theirs at any time) is refused; so is one in a sticky directory
    whose entry is theirs, and a cache path that is another user's symlink."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    mine = _entry(built, tmp_path / "xdg" / "fnnsmc-cg")
    source = cg.generate_source(_function())
    theirs = tmp_path / "theirs"
    theirs.mkdir(mode=0o755)
    cache = theirs / "cache"
    cache.mkdir(mode=0o700)
    os.chown(theirs, NOBODY, NOBODY)
    monkeypatch.setenv(cg.CACHE_ENV, str(cache))
    with pytest.warns(cg.CacheWarning, match=rf"FNNSMC_CACHE_DIR: not using .*theirs/cache.*{theirs} is owned by "
                                             rf"uid {NOBODY}"):
        assert cg.compile_library(source, "cachesq", compiler=built[3]) == mine
    assert not list(cache.iterdir())
    sticky = tmp_path / "sticky"
    sticky.mkdir()
    sticky.chmod(0o1777)
    (sticky / "d").mkdir(mode=0o755)
    (sticky / "d" / "cache").mkdir(mode=0o700)
    os.chown(sticky / "d", NOBODY, NOBODY)
    with pytest.warns(cg.CacheWarning, match=rf"{sticky}/d is owned by uid {NOBODY}"):
        assert cg.compile_library(source, "cachesq", compiler=built[3], cache_dir=sticky / "d" / "cache") == mine
    (tmp_path / "mycache").mkdir(mode=0o700)
    link = sticky / "link"
    link.symlink_to(tmp_path / "mycache")
    os.lchown(link, NOBODY, NOBODY)
    with pytest.warns(cg.CacheWarning, match=rf"{link} is a symbolic link of uid {NOBODY}"):
        assert cg.compile_library(source, "cachesq", compiler=built[3], cache_dir=link) == mine
    assert not list((tmp_path / "mycache").iterdir())


@pytest.mark.skipif(not IS_ROOT, reason="chown to another user needs root")
def test_trust_is_checked_at_every_use(built, tmp_path):
    """A directory trusted at first use and handed to another user later is refused at the next use."""
    parent = tmp_path / "p"
    cache = parent / "cache"
    lib = _entry(built, cache)
    source = cg.generate_source(_function())
    assert cg.compile_library(source, "cachesq", compiler=built[3], cache_dir=cache) == lib
    os.chown(parent, NOBODY, NOBODY)
    with pytest.warns(cg.CacheWarning, match=rf"{parent} is owned by uid {NOBODY}"):
        assert cg.compile_library(source, "cachesq", compiler=built[3], cache_dir=cache) != lib


def test_load_verified_refuses_an_entry_in_a_directory_others_can_write(built, tmp_path):
    """A forged record beside a planted library proves nothing in a world-writable directory."""
    lib_good, planted, marker, _ = built
    shared = tmp_path / "shared"
    shared.mkdir()
    lib = shared / lib_good.name
    shutil.copyfile(planted, lib)
    lib.chmod(0o700)
    lib.with_suffix(".c").write_text(cg.generate_source(_function())
                                     + cg.HASH_LINE.format(hashlib.sha256(lib.read_bytes()).hexdigest()) + "\n")
    assert cg.load_verified(lib).read_bytes() == lib.read_bytes()      # in our 0755 directory: its own record holds
    shared.chmod(0o777)
    with pytest.raises(cg.CompilerError, match=r"its directory is not trusted \(.*shared is writable by other users \(mode 0777\) and not sticky\)"):
        cg.load_verified(lib)
    assert not marker.exists()
