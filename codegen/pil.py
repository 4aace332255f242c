"""Processor-in-the-loop: run a float bundle's controller on an emulated Cortex-M4F (QEMU ``mps2-an386``).

:func:`pil_sources` returns the extra files of a float bundle; with them, ``make -f pil.mk pil``
in the bundle directory

1. records the host's inputs: ``main.c``'s closed loop, unchanged, compiled with
   ``-D<ctrl>_step=pil_recorded_step`` so that every controller call goes through
   ``pil_record.c``, which runs the host ``<ctrl>_step`` and writes its inputs, parameters and
   outputs;
2. builds ``pil.elf`` for the board with ``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb
   -mfloat-abi=hard -mfpu=fpv4-sp-d16`` against newlib's libm, with its own startup file, linker
   script and semihosting glue (no newlib system calls);
3. runs it under ``qemu-system-arm -M mps2-an386 -nodefaults -display none -chardev
   file,id=pil,path=build/pil/target.txt -semihosting-config enable=on,target=native,chardev=pil
   -icount shift=6`` (the console is a file, printed afterwards: no terminal is touched, so
   ``make pil`` also runs in the background): ``<ctrl>_init``, then ``<ctrl>_step`` on each
   recorded input with its recorded parameters, the outputs written back through semihosting; it
   prints the stack high-water mark of the step (painted stack, libm included; also for one step
   with huge joint angles, libm's slow argument reduction) and the instructions per step (QEMU
   counts instructions, it does not model cycles);
4. compares the target's outputs with the host's: every status equal, tau, log and the state
   after every step within ``PIL_RTOL`` of each entry's scale (its largest magnitude over the
   run); prints the number of bit-identical values and the largest difference.

Into a bundle written without them: ``python -m codegen.pil BUNDLE_DIR`` (:func:`write_pil`),
then ``make -C BUNDLE_DIR -f pil.mk pil``.

Contract for the bundle writer (:mod:`codegen.bundle`): add ``pil_sources(header, controller=ctrl,
banner=banner, duration=duration)`` to the files of a ``precision="float"`` bundle, where
``header`` is the text of ``<ctrl>.h`` and ``duration`` the default of ``main.c``, and give the
Makefile a target ``pil:`` -> ``$(MAKE) -f pil.mk pil``.  The files (:data:`PIL_FILES`) need
``<ctrl>.c``, ``<ctrl>_kernel.c`` (or ``sources``), their headers, ``sim_kernels.c``/``.h`` and
``main.c`` with its usage ``sim [OUT.csv [DURATION_S]]``.  The step's C signature is read from
the header: any order of ``<ctrl>_params`` (optional), ``<ctrl>_in``, ``<ctrl>_state`` and
``<ctrl>_out`` pointers.  The parameters ``main.c`` passes are recorded with each input and
replayed on the target as raw bytes (``<ctrl>_params`` is a struct of reals, one layout on both
sides; the record size in each file's header, checked by the target, catches any other
struct).  The text is a pure function of the arguments (no paths, no dates).

Why not bit-identical: the controller's own arithmetic is the same IEEE single-precision
operations on both sides (``-std=c99`` implies ``-ffp-contract=off``: the ELF's only fused
multiply-adds are inside newlib's ``expf``/``sinf``/``cosf``; x86-64 has no excess precision in
SSE), but newlib's ``sinf``/``cosf``/``expf`` are not glibc's: they differ by 1 ulp on about 10 %
of arguments (measured on 1e5 each).  An ulp in tau also moves the adaptive state (W, delta,
rho, sigma), so differences persist over the run.  The PID bundle, which calls no libm function,
is bit-identical.  :data:`PIL_RTOL` is the stated tolerance.
"""
from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Mapping, Sequence

from symbolic.errors import ConfigError, check_c_name, check_duration, check_instance, check_scalar

__all__ = ["PIL_FILES", "PIL_RTOL", "PIL_STACK_SIZE", "PIL_HUGE_ANGLES", "StepSignature", "step_signature",
           "pil_sources", "write_pil", "main"]

PIL_FILES = ("pil_format.h", "pil_target.h", "pil_startup.c", "pil_semihost.c", "pil_main.c",
             "pil_mps2_an386.ld", "pil_record.c", "pil_compare.c", "pil.mk")
"""The files :func:`pil_sources` returns, in this order."""

PIL_RTOL = 1e-5
"""Default tolerance of ``make pil``: |target - host| <= PIL_RTOL * (the entry's largest |host| over the run).

Measured on the paper FNN-SMC's 10 s closed loop: 1.1e-7 (tau), 1.6e-7 (log and state); on the
UR5 FNN-SMC's: 3.1e-7 (tau).  They are the 1-ulp differences of newlib's and glibc's
sinf/cosf/expf carried through the adaptive state."""

PIL_STACK_SIZE = 16384
"""Bytes of stack the linker script reserves (and the reset handler paints) [B]."""

PIL_HUGE_ANGLES = (1.0e4, 1.0e30)
"""Joint angles [rad] of the extra steps that exercise libm's large-argument reduction."""

_TEMPLATE = re.compile(r"\{\{(\w+)\}\}")
_ROLES = ("params", "in", "state", "out")


def _render(name: str, values: Mapping[str, object]) -> str:
    text = resources.files("codegen").joinpath("templates").joinpath("pil").joinpath(name + ".in").read_text()

    def sub(m: re.Match) -> str:
        key = m.group(1)
        if key not in values:
            raise KeyError(f"template pil/{name}.in: no value for {{{{{key}}}}}")
        return str(values[key])

    return _TEMPLATE.sub(sub, text)


@dataclass(frozen=True)
class StepSignature:
    """The C signature of ``<ctrl>_step`` as the bundle's header declares it.

    Attributes
    ----------
    roles : tuple of str
        The parameters in declaration order, each ``"params"``, ``"in"``, ``"state"`` or ``"out"``.
    declaration : str
        The parameter list with a name for each parameter (the header's names where it gives them).
    names : tuple of str
        The parameter names of :attr:`declaration`, in order.
    """

    roles: tuple
    declaration: str
    names: tuple

    @property
    def has_params(self) -> bool:
        """True when the step takes a ``<ctrl>_params`` pointer (the run-time parameter API)."""
        return "params" in self.roles

    def call(self, function: str, args: Mapping[str, str]) -> str:
        """``function(...)`` with ``args[role]`` for each parameter, in declaration order."""
        return f"{function}({', '.join(args[r] for r in self.roles)})"


def step_signature(header: str, controller: str) -> StepSignature:
    """Parse the declaration of ``<controller>_step`` in a bundle header.

    Parameters
    ----------
    header : str
        The text of ``<controller>.h``.
    controller : str
        The controller name (prefix of the C API).

    Returns
    -------
    StepSignature
        The parameters' roles, in order, and a named declaration.

    Raises
    ------
    ConfigError
        The header declares no ``int <controller>_step(...)``, a parameter is not a pointer to one
        of ``<controller>_params``/``_in``/``_state``/``_out``, or a role is missing or repeated.
    """
    m = re.search(rf"\bint\s+{re.escape(controller)}_step\s*\(([^)]*)\)\s*;", header)
    if m is None:
        raise ConfigError(f"header: expected a declaration 'int {controller}_step(...);', found none")
    roles, names, decls = [], [], []
    for part in m.group(1).split(","):
        pm = re.fullmatch(r"\s*(const\s+)?(\w+)\s*\*\s*(\w*)\s*", part)
        role = pm and next((r for r in _ROLES if pm.group(2) == f"{controller}_{r}"), None)
        if role is None:
            raise ConfigError(f"header: expected each parameter of {controller}_step to be a pointer to "
                              f"{controller}_params, _in, _state or _out, got {part.strip()!r}")
        name = pm.group(3) or f"p_{role}"
        roles.append(role)
        names.append(name)
        decls.append(f"{pm.group(1) or ''}{pm.group(2)} *{name}")
    if sorted(roles) != sorted(set(roles)) or not {"in", "state", "out"} <= set(roles):
        raise ConfigError(f"header: expected {controller}_step to take one each of _in, _state, _out "
                          f"(and optionally _params), got {tuple(roles)}")
    return StepSignature(roles=tuple(roles), declaration=", ".join(decls), names=tuple(names))


def pil_sources(header: str, *, controller: str, banner: str = "", duration: float = 10.0,
                rtol: float = PIL_RTOL, sources: Sequence[str] | None = None) -> dict[str, str]:
    """The processor-in-the-loop files of a float bundle (see the module docstring for what they do).

    Parameters
    ----------
    header : str
        The text of the bundle's ``<controller>.h``; it must declare ``typedef float
        <controller>_real;`` and the step (:func:`step_signature`).
    controller : str
        The controller name, a C identifier.
    banner : str
        One line written at the top of each file (e.g. the bundle's "Generated by ..." line).
    duration : float
        Default recorded time of ``make -f pil.mk pil`` [s], > 0 (``PIL_DURATION`` overrides it).
    rtol : float
        Default ``PIL_RTOL`` of the comparison, >= 0.
    sources : sequence of str, optional
        The controller's C files (default ``<controller>.c`` and ``<controller>_kernel.c``); their
        headers are taken as the same names with ``.h``.

    Returns
    -------
    dict of str to str
        File name -> content, the names of :data:`PIL_FILES` in that order.

    Raises
    ------
    ConfigError
        ``controller`` is not a C identifier, the header is not a float bundle's or its step
        cannot be parsed, ``duration`` is not > 0, ``rtol`` is not >= 0, ``banner`` has a line
        break, or ``sources`` is empty or not ``.c`` names.
    """
    check_c_name("controller", controller, ConfigError)
    check_instance("header", header, str)
    check_instance("banner", banner, str)
    if "\n" in banner or "*/" in banner:
        raise ConfigError(f"banner: expected one line without '*/', got {banner!r}")
    if not re.search(rf"\btypedef\s+float\s+{re.escape(controller)}_real\s*;", header):
        raise ConfigError(f"header: expected a float bundle ('typedef float {controller}_real;'): the "
                          f"processor-in-the-loop run targets the Cortex-M4F's single-precision FPU")
    duration = check_duration("duration", duration)
    rtol = check_scalar("rtol", rtol, ConfigError, bound="nonnegative")
    sources = tuple(sources) if sources is not None else (f"{controller}.c", f"{controller}_kernel.c")
    if not sources or not all(isinstance(s, str) and re.fullmatch(r"[\w.-]+\.c", s) for s in sources):
        raise ConfigError(f"sources: expected one or more C file names ('name.c'), got {sources!r}")
    sig = step_signature(header, controller)

    ctrl, CTRL = controller, controller.upper()
    banner = banner or f"Processor-in-the-loop files of the controller {ctrl}, generated by fnnsmc-cg."
    target_args = {"params": "&params", "in": "&in", "state": "&state", "out": "&out"}
    host_args = dict(zip(sig.roles, sig.names))
    huge = ", ".join(f"{v:.1e}f".replace("e+", "e") for v in PIL_HUGE_ANGLES)
    common = dict(banner=banner, ctrl=ctrl, CTRL=CTRL, real="float")
    P = sig.has_params
    offset = f"v + 1 + 5 * {CTRL}_N"
    fmt = dict(
        params_layout=(f"then the step's {ctrl}_params (PIL_N_PARAMS reals)" if P
                       else "nothing else (the step takes no parameters)"),
        n_params=f"(sizeof({ctrl}_params) / sizeof({ctrl}_real))" if P else "0",
        params_check=(f"/* {ctrl}_params is a struct of reals: its bytes are a run of PIL_N_PARAMS reals. */\n"
                      f"typedef char pil_params_are_reals[sizeof({ctrl}_params) % sizeof({ctrl}_real) == 0 ? 1 : -1];\n"
                      if P else ""),
        params_what=", then the parameters' bytes" if P else "",
        params_arg=f", {ctrl}_params *params" if P else "",
        params_carg=f", const {ctrl}_params *params" if P else "",
        params_unpack=f"    memcpy(params, {offset}, sizeof *params);\n" if P else "",
        params_pack=f"    memcpy({offset}, params, sizeof *params);\n" if P else "")
    files = {
        "pil_format.h": _render("pil_format.h", dict(common, **fmt)),
        "pil_target.h": _render("pil_target.h", common),
        "pil_startup.c": _render("pil_startup.c", common),
        "pil_semihost.c": _render("pil_semihost.c", common),
        "pil_main.c": _render("pil_main.c", dict(
            common, huge=huge, huge_doc="q = " + ", ".join(f"{v:g}" for v in PIL_HUGE_ANGLES) + " rad",
            params_doc=" (with the parameters recorded with it)" if P else "",
            params_decl=f"static {ctrl}_params params;\n" if P else "",
            params_ref=", &params" if P else "",
            step_call=sig.call(f"{ctrl}_step", target_args),
            huge_call=sig.call(f"{ctrl}_step", dict(target_args, state="&scratch")))),
        "pil_mps2_an386.ld": _render("pil_mps2_an386.ld", dict(common, stack_size=PIL_STACK_SIZE)),
        "pil_record.c": _render("pil_record.c", dict(
            common, proto=sig.declaration, forward_call=sig.call(f"{ctrl}_step", host_args),
            in_arg=host_args["in"], out_arg=host_args["out"], state_arg=host_args["state"],
            params_in_arg=f", {host_args['params']}" if P else "")),
        "pil_compare.c": _render("pil_compare.c", common),
        "pil.mk": _render("pil.mk", dict(
            common, duration=repr(duration), rtol=repr(rtol), ctrl_src=" ".join(sources),
            ctrl_headers=" ".join(s[:-2] + ".h" for s in sources))),
    }
    return files


def write_pil(bundle_dir, *, duration: float = 10.0, rtol: float = PIL_RTOL) -> list[Path]:
    """Add the processor-in-the-loop files to a float bundle directory written without them.

    The controller is the bundle's ``<ctrl>.h`` that has a ``<ctrl>_kernel.h`` beside it; the
    banner of the PIL files is that header's first line (the bundle's "Generated by ..." line).

    Parameters
    ----------
    bundle_dir : str or path-like
        A float bundle (``codegen.bundle.write_bundle(..., precision="float")``).
    duration : float
        Default recorded time of ``make -f pil.mk pil`` [s], > 0.
    rtol : float
        Default ``PIL_RTOL``, >= 0.

    Returns
    -------
    list of pathlib.Path
        The files written (:data:`PIL_FILES`), overwriting files of the same names.

    Raises
    ------
    ConfigError
        ``bundle_dir`` is not a bundle directory (no single ``<ctrl>.h`` with ``<ctrl>_kernel.h``
        and ``main.c``), or as :func:`pil_sources`.
    """
    d = Path(bundle_dir)
    ctrls = sorted(p.name[:-len("_kernel.h")] for p in d.glob("*_kernel.h")) if d.is_dir() else []
    ctrls = [c for c in ctrls if (d / f"{c}.h").is_file()]
    if len(ctrls) != 1 or not (d / "main.c").is_file():
        raise ConfigError(f"bundle_dir: expected a bundle directory with one <ctrl>.h, <ctrl>_kernel.h and main.c, "
                          f"got {str(d)!r}")
    ctrl = ctrls[0]
    header = (d / f"{ctrl}.h").read_text()
    first = header.split("\n", 1)[0]
    banner = first[3:-3] if first.startswith("/* ") and first.endswith(" */") else ""
    paths = []
    for name, text in pil_sources(header, controller=ctrl, banner=banner, duration=duration, rtol=rtol).items():
        (d / name).write_text(text, newline="\n")
        paths.append(d / name)
    return paths


def main(argv=None) -> int:
    """``python -m codegen.pil BUNDLE_DIR [--duration S] [--rtol R]``: :func:`write_pil`.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on a :class:`ConfigError` (printed on one line to stderr).
    """
    ap = argparse.ArgumentParser(prog="python -m codegen.pil",
                                 description="Add the processor-in-the-loop files (make -f pil.mk pil) "
                                             "to a float bundle.")
    ap.add_argument("bundle_dir")
    ap.add_argument("--duration", type=float, default=10.0, help="default recorded time [s] (default 10)")
    ap.add_argument("--rtol", type=float, default=PIL_RTOL, help=f"default PIL_RTOL (default {PIL_RTOL:g})")
    args = ap.parse_args(argv)
    try:
        paths = write_pil(args.bundle_dir, duration=args.duration, rtol=args.rtol)
    except ConfigError as err:
        print(f"python -m codegen.pil: {err}", file=sys.stderr)
        return 2
    print(f"wrote {len(paths)} files; run: make -C {args.bundle_dir} -f pil.mk pil")
    return 0


if __name__ == "__main__":
    sys.exit(main())
