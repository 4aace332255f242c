"""Cross-compile an embedded bundle for an ARM Cortex-M4F and measure it.

Uses Debian's ``gcc-arm-none-eabi`` (with ``libnewlib-arm-none-eabi`` for the link): the bundle's
``make arm`` target compiles the controller with ``-mcpu=cortex-m4 -mthumb -mfloat-abi=hard
-mfpu=fpv4-sp-d16 -O2 -fstack-usage``, links it with a firmware stub (``--specs=nosys.specs
-Wl,--gc-sections``), and :func:`cross_build` parses ``arm-none-eabi-size`` and the ``.su`` files.

Run ``python -m codegen.cross BUNDLE_DIR [--install]`` to print the numbers (``--install`` runs
``apt-get update && apt-get install -y gcc-arm-none-eabi libnewlib-arm-none-eabi`` when the
toolchain is missing; it needs root).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from symbolic.errors import CompilerError, ConfigError

__all__ = ["ARM_CC", "ARM_PACKAGES", "SizeRow", "CrossReport", "arm_toolchain_available", "install_arm_toolchain",
           "cross_build", "controller_name", "readme_row", "main"]

ARM_CC = "arm-none-eabi-gcc"
ARM_PACKAGES = ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi")


@dataclass(frozen=True)
class SizeRow:
    """One line of ``arm-none-eabi-size`` (Berkeley format), bytes."""

    text: int
    data: int
    bss: int


@dataclass(frozen=True)
class CrossReport:
    """What ``make arm`` measured.

    Attributes
    ----------
    sizes : mapping of str to SizeRow
        Per file (``<ctrl>.o``, ``<ctrl>_kernel.o``, ``<ctrl>.elf``): text/data/bss [bytes].
    stack : mapping of str to int
        Static stack frame of each function [bytes] (``-fstack-usage``).
    undefined : mapping of str to tuple of str
        Undefined symbols of each controller object (``arm-none-eabi-nm -u``).
    step_stack : int
        Frame of ``<ctrl>_step`` plus the larger frame of the two kernels it calls one after the
        other, ``<ctrl>_kernel`` and ``<ctrl>_kernel_state_check`` (the step's deepest own call
        chain; the libm routines it calls are not counted) [bytes].
    """

    sizes: Mapping[str, SizeRow]
    stack: Mapping[str, int]
    undefined: Mapping[str, tuple]
    step_stack: int


def arm_toolchain_available() -> bool:
    """True if ``arm-none-eabi-gcc`` and ``arm-none-eabi-size`` are on PATH.

    Returns
    -------
    bool
        Whether both tools resolve with :func:`shutil.which` (nothing is run).
    """
    return shutil.which(ARM_CC) is not None and shutil.which("arm-none-eabi-size") is not None


def install_arm_toolchain() -> None:
    """``apt-get update && apt-get install -y gcc-arm-none-eabi libnewlib-arm-none-eabi`` (root only).

    Does nothing when :func:`arm_toolchain_available` is already true.

    Returns
    -------
    None
        Nothing: on return the packages are installed (or the toolchain already was).

    Raises
    ------
    CompilerError
        Not root, no apt-get, or the installation failed.
    """
    if arm_toolchain_available():
        return
    apt = shutil.which("apt-get")
    if apt is None or not hasattr(os, "geteuid") or os.geteuid() != 0:
        raise CompilerError(f"{ARM_CC}: not installed, and apt-get as root is not available here to install "
                            f"{' '.join(ARM_PACKAGES)}")
    for cmd in ([apt, "update"], [apt, "install", "-y", *ARM_PACKAGES]):
        try:
            subprocess.run(cmd, check=True, cwd="/", capture_output=True, text=True)
        except subprocess.CalledProcessError as err:
            raise CompilerError(f"{' '.join(cmd)} failed with exit code {err.returncode}:\n"
                                f"{(err.stderr or err.stdout).strip()}") from None


def controller_name(bundle_dir) -> str:
    """The controller's name of a bundle directory (its one ``controller/<ctrl>_kernel.c``).

    Parameters
    ----------
    bundle_dir : path-like
        A bundle directory.

    Returns
    -------
    str
        ``<ctrl>``.

    Raises
    ------
    ConfigError
        Not exactly one ``controller/<ctrl>_kernel.c``.
    """
    bundle_dir = Path(bundle_dir)
    kernels = sorted((bundle_dir / "controller").glob("*_kernel.c"))
    if len(kernels) != 1:
        raise ConfigError(f"bundle_dir: expected a bundle directory with one controller/<ctrl>_kernel.c, got {str(bundle_dir)!r}")
    return kernels[0].name[: -len("_kernel.c")]


def cross_build(bundle_dir, build_dir=None) -> CrossReport:
    """Run the bundle's ``make arm`` and parse its size and stack-usage output.

    Parameters
    ----------
    bundle_dir : path-like
        A bundle written by :func:`codegen.bundle.write_bundle` (it is not modified: the build
        goes to ``build_dir``).
    build_dir : path-like, optional
        Where the objects go (default: a temporary directory, removed afterwards).

    Returns
    -------
    CrossReport
        Section sizes [bytes] per object and ELF, stack frames [bytes] per function, undefined
        symbols per controller object, and the step's own stack depth [bytes].

    Raises
    ------
    CompilerError
        The toolchain is missing or the build fails (with the compiler's message).
    ConfigError
        ``bundle_dir`` does not hold exactly one ``controller/<ctrl>_kernel.c``.
    """
    bundle_dir = Path(bundle_dir).resolve()
    ctrl = controller_name(bundle_dir)
    if not arm_toolchain_available():
        raise CompilerError(f"{ARM_CC}: not found on PATH; install it with `make -C {bundle_dir} arm-toolchain` "
                            f"or `python -m codegen.cross --install {bundle_dir}`")
    tmp = None
    if build_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="fnnsmc-cg-arm-")
        build_dir = tmp.name
    build_dir = Path(build_dir).resolve()
    try:
        try:
            proc = subprocess.run(["make", "--no-print-directory", "arm", f"BUILD={build_dir}"], check=True,
                                  cwd=bundle_dir, capture_output=True, text=True)
        except subprocess.CalledProcessError as err:
            raise CompilerError(f"make arm in {bundle_dir} failed with exit code {err.returncode}:\n"
                                f"{(err.stderr or err.stdout).strip()}") from None
        sizes = {}
        for line in proc.stdout.splitlines():
            m = re.match(r"\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+[0-9a-f]+\s+(\S+)$", line)
            if m:
                sizes[Path(m.group(4)).name] = SizeRow(int(m.group(1)), int(m.group(2)), int(m.group(3)))
        stack = {}
        for su in sorted((build_dir / "arm").glob("*.su")):
            for line in su.read_text().splitlines():
                parts = line.split("\t")
                if len(parts) >= 2:
                    stack[parts[0].rsplit(":", 1)[-1]] = int(parts[1])
        undefined = {}
        nm = shutil.which("arm-none-eabi-nm")
        for obj in (f"{ctrl}.o", f"{ctrl}_kernel.o"):
            if nm is None:
                break
            out = subprocess.run([nm, "-u", str(build_dir / "arm" / obj)], check=True, cwd=build_dir,
                                 capture_output=True, text=True).stdout
            undefined[obj] = tuple(sorted(line.split()[-1] for line in out.splitlines() if line.strip()))
        step_stack = stack.get(f"{ctrl}_step", 0) + max(stack.get(f"{ctrl}_kernel", 0),
                                                         stack.get(f"{ctrl}_kernel_state_check", 0))
        return CrossReport(sizes=sizes, stack=stack, undefined=undefined, step_stack=step_stack)
    finally:
        if tmp is not None:
            tmp.cleanup()


def readme_row(label: str, rep: CrossReport, ctrl: str) -> str:
    """One row of the size table of ``generated/README.md`` (``python -m codegen.cross --table``).

    Parameters
    ----------
    label : str
        The bundle's name in the first column (``paper/float``).
    rep : CrossReport
        :func:`cross_build` of that bundle.
    ctrl : str
        Its controller name.

    Returns
    -------
    str
        ``| label | <ctrl>.o text | <ctrl>_kernel.o text | data+bss of both | elf text / data / bss |
        step stack |``.
    """
    o, k, elf = rep.sizes[f"{ctrl}.o"], rep.sizes[f"{ctrl}_kernel.o"], rep.sizes[f"{ctrl}.elf"]
    step, kern = rep.stack.get(ctrl + "_step"), rep.step_stack - (rep.stack.get(ctrl + "_step") or 0)
    return (f"| {label} | {o.text} | {k.text} | {o.data + o.bss + k.data + k.bss} | {elf.text} / {elf.data} / "
            f"{elf.bss} | {step} + {kern} = {rep.step_stack} |")


def main(argv=None) -> int:
    """``python -m codegen.cross BUNDLE_DIR [--install]``: print the sizes and the step's stack;
    ``--table DIR...``: the size table of ``generated/README.md``, one row per bundle.

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit code, 0 on success (the size table and the stack line go to stdout).

    Raises
    ------
    CompilerError
        The toolchain is missing (and ``--install`` could not install it) or the build fails.
    ConfigError
        ``BUNDLE_DIR`` is not a bundle directory.
    SystemExit
        Bad command-line arguments (from :mod:`argparse`).
    """
    p = argparse.ArgumentParser(description="Cortex-M4F code size and stack use of an embedded bundle")
    p.add_argument("bundle_dir", nargs="+")
    p.add_argument("--install", action="store_true", help="install the toolchain with apt-get when missing")
    p.add_argument("--table", action="store_true",
                   help="print generated/README.md's size table, one row per bundle (labelled by its last two "
                        "path parts)")
    args = p.parse_args(argv)
    if args.install:
        install_arm_toolchain()
    if args.table:
        print("| bundle | `<ctrl>.o` text | `<ctrl>_kernel.o` text | data+bss of both | linked .elf text/data/bss "
              "| step stack |")
        print("|---|---|---|---|---|---|")
        for d in args.bundle_dir:
            path = Path(d)
            print(readme_row("/".join(path.resolve().parts[-2:]), cross_build(path), controller_name(path)))
        return 0
    if len(args.bundle_dir) != 1:
        p.error("expected one BUNDLE_DIR without --table")
    args.bundle_dir = args.bundle_dir[0]
    rep = cross_build(args.bundle_dir)
    print("| file | text | data | bss |")
    print("|---|---|---|---|")
    for name, row in rep.sizes.items():
        print(f"| {name} | {row.text} | {row.data} | {row.bss} |")
    ctrl = controller_name(Path(args.bundle_dir))
    check = rep.stack.get(ctrl + "_kernel_state_check")
    print(f"stack: {ctrl}_step {rep.stack.get(ctrl + '_step')} B + {ctrl}_kernel {rep.stack.get(ctrl + '_kernel')} B"
          + (f" (or {ctrl}_kernel_state_check {check} B, the larger counts)" if check is not None else "")
          + f" = {rep.step_stack} B (libm calls not counted)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
