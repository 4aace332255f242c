"""Processor-in-the-loop: run a bundle's controller on an emulated Cortex-M4F (QEMU ``mps2-an386``).

:func:`pil_sources` returns the extra files of a float bundle (a double one works too: the M4F
computes its doubles in software); with them, ``make -f pil.mk pil`` in the bundle directory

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
import shutil
import subprocess
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Mapping, Sequence

from codegen.spdx import with_spdx
from symbolic.errors import CompilerError, ConfigError, check_c_name, check_duration, check_instance, check_int, \
    check_scalar

__all__ = ["PIL_FILES", "PIL_RTOL", "PIL_RTOL_DOUBLE", "PIL_STACK_SIZE", "PIL_HUGE_ANGLES", "PIL_TOOLS",
           "StepSignature", "step_signature", "pil_sources", "pil_path", "write_pil", "PilGroup", "PilReport", "parse_pil_output",
           "pil_available", "run_pil", "main"]

PIL_FILES = ("pil_format.h", "pil_target.h", "pil_startup.c", "pil_semihost.c", "pil_main.c",
             "pil_mps2_an386.ld", "pil_record.c", "pil_compare.c", "pil.mk")
"""The files :func:`pil_sources` returns, in this order."""

PIL_RTOL = 1e-5
"""Default tolerance of ``make pil``: ``|target - host|`` <= PIL_RTOL * (the entry's largest ``|host|`` over the run).

Measured on the paper FNN-SMC's 10 s closed loop: 1.1e-7 (tau), 1.6e-7 (log and state); on the
UR5 FNN-SMC's: 3.1e-7 (tau).  They are the 1-ulp differences of newlib's and glibc's
sinf/cosf/expf carried through the adaptive state."""

PIL_RTOL_DOUBLE = 1e-12
"""The same for a double bundle.  Measured on the paper FNN-SMC's 10 s loop: 2.1e-16 (tau), 6.1e-16
(log), 4e-16 (state): newlib's double sin/cos/exp against glibc's."""

PIL_STACK_SIZE = 16384
"""Bytes of stack the linker script reserves (and the reset handler paints) [B]."""

PIL_HUGE_ANGLES = (1.0e4, 1.0e30)
"""Joint angles [rad] of the extra steps that exercise libm's large-argument reduction."""

PIL_ANGLES = (0.5, 100.0, 250.0, 1.0e4)
"""Joint angles [rad] at which one step's instructions are counted (every joint at the angle, the
reference at the same angle plus the last recorded tracking error): the execution time must not
depend on the angle (the bundle reduces the arguments of sin/cos)."""

PIL_TOOLS = ("make", "cc", "arm-none-eabi-gcc", "qemu-system-arm")
"""The programs ``make -f pil.mk pil`` runs (Debian: make, gcc, gcc-arm-none-eabi with
libnewlib-arm-none-eabi, qemu-system-arm)."""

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
    returns : str
        The return type: ``"int"`` or the bundle's status enum ``<ctrl>_status``.
    """

    roles: tuple
    declaration: str
    names: tuple
    returns: str = "int"

    @property
    def has_params(self) -> bool:
        """True when the step takes a ``<ctrl>_params`` pointer (the run-time parameter API)."""
        return "params" in self.roles

    def call(self, function: str, args: Mapping[str, str]) -> str:
        """``function(...)`` with ``args[role]`` for each parameter, in declaration order.

        Parameters
        ----------
        function : str
            The C function to call (``<ctrl>_step`` or a wrapper with the same parameters).
        args : mapping of str to str
            The C expression to pass for each role of :attr:`roles` (``"in"``, ``"out"``, ...).

        Returns
        -------
        str
            The C call expression, without a trailing semicolon.
        """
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
    c = re.escape(controller)
    m = re.search(rf"\b(int|{c}_status)\s+{c}_step\s*\(([^)]*)\)\s*;", header)
    if m is None:
        raise ConfigError(f"header: expected a declaration 'int {controller}_step(...);' (or "
                          f"'{controller}_status {controller}_step(...);'), found none")
    returns = m.group(1)
    roles, names, decls = [], [], []
    for part in m.group(2).split(","):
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
    return StepSignature(roles=tuple(roles), declaration=", ".join(decls), names=tuple(names), returns=returns)


def pil_sources(header: str, *, controller: str, banner: str = "", duration: float = 10.0,
                rtol: float | None = None, sources: Sequence[str] | None = None) -> dict[str, str]:
    """The processor-in-the-loop files of a bundle (see the module docstring for what they do).

    Parameters
    ----------
    header : str
        The text of the bundle's ``<controller>.h``; it must declare ``typedef float
        <controller>_real;`` (or ``double``) and the step (:func:`step_signature`).
    controller : str
        The controller name, a C identifier.
    banner : str
        One line written at the top of each file (e.g. the bundle's "Generated by ..." line).
    duration : float
        Default recorded time of ``make -f pil.mk pil`` [s], > 0 (``PIL_DURATION`` overrides it).
    rtol : float, optional
        Default ``PIL_RTOL`` of the comparison, >= 0 (default :data:`PIL_RTOL` for a float
        bundle, :data:`PIL_RTOL_DOUBLE` for a double one).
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
        ``controller`` is not a C identifier, the header is not a bundle's or its step
        cannot be parsed, ``duration`` is not > 0, ``rtol`` is not >= 0, ``banner`` has a line
        break, or ``sources`` is empty or not ``.c`` names.
    """
    check_c_name("controller", controller, ConfigError)
    check_instance("header", header, str)
    check_instance("banner", banner, str)
    if "\n" in banner or "*/" in banner:
        raise ConfigError(f"banner: expected one line without '*/', got {banner!r}")
    m = re.search(rf"\btypedef\s+(float|double)\s+{re.escape(controller)}_real\s*;", header)
    if m is None:
        raise ConfigError(f"header: expected a bundle header that declares 'typedef float {controller}_real;' "
                          f"(or double), found none")
    precision = m.group(1)
    rtol = (PIL_RTOL if precision == "float" else PIL_RTOL_DOUBLE) if rtol is None else \
        check_scalar("rtol", rtol, ConfigError, bound="nonnegative")
    duration = check_duration("duration", duration)
    sources = tuple(sources) if sources is not None else (f"{controller}.c", f"{controller}_kernel.c")
    if not sources or not all(isinstance(s, str) and re.fullmatch(r"[\w.-]+\.c", s) for s in sources):
        raise ConfigError(f"sources: expected one or more C file names ('name.c'), got {sources!r}")
    sig = step_signature(header, controller)

    ctrl, CTRL = controller, controller.upper()
    banner = banner or f"Processor-in-the-loop files of the controller {ctrl}, generated by fnnsmc-cg."
    target_args = {"params": "&params", "in": "&in", "state": "&state", "out": "&out"}
    host_args = dict(zip(sig.roles, sig.names))
    suffix = "f" if precision == "float" else ""
    huge = ", ".join(f"{v:.1e}{suffix}".replace("e+", "e") for v in PIL_HUGE_ANGLES)
    angles = ", ".join(f"{v:.1e}{suffix}".replace("e+", "e") for v in PIL_ANGLES)
    common = dict(banner=banner, ctrl=ctrl, CTRL=CTRL, real=precision)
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
            common, huge=huge, angles=angles, n_angles=len(PIL_ANGLES),
            angle_names=", ".join(f'"{v:g}"' for v in PIL_ANGLES),
            angles_doc=", ".join(f"{v:g}" for v in PIL_ANGLES), huge_doc="q = " + ", ".join(f"{v:g}" for v in PIL_HUGE_ANGLES) + " rad",
            params_doc=" (with the parameters recorded with it)" if P else "",
            params_decl=f"static {ctrl}_params params;\n" if P else "",
            params_ref=", &params" if P else "",
            step_call=sig.call(f"{ctrl}_step", target_args),
            huge_call=sig.call(f"{ctrl}_step", dict(target_args, state="&scratch")))),
        "pil_mps2_an386.ld": _render("pil_mps2_an386.ld", dict(common, stack_size=PIL_STACK_SIZE)),
        "pil_record.c": _render("pil_record.c", dict(
            common, proto=sig.declaration, ret=sig.returns, forward_call=sig.call(f"{ctrl}_step", host_args),
            in_arg=host_args["in"], out_arg=host_args["out"], state_arg=host_args["state"],
            params_in_arg=f", {host_args['params']}" if P else "",
            fault_list="q[0] = NaN, qdot[n-1] = inf" + (", the first parameter NaN" if P else ""),
            n_faults=3 if P else 2,
            fault_params_copy=(f"        {ctrl}_params bad_params = *{host_args['params']};\n"
                               f"        const {ctrl}_real nan = NAN;\n" if P else ""),
            fault_params_case=("        case 2:\n            memcpy(&bad_params, &nan, sizeof nan);\n"
                               "            break;\n" if P else ""),
            fault_call=sig.call("record_step", dict(host_args, params="&bad_params", **{"in": "&bad_in"})),
            record_call=sig.call("record_step", host_args))),
        "pil_compare.c": _render("pil_compare.c", common),
        "pil.mk": _render("pil.mk", dict(
            common, duration=repr(duration), rtol=repr(rtol), ctrl_src=" ".join(sources),
            fault_mk=", a NaN parameter" if P else "",
            ctrl_headers=" ".join(s[:-2] + ".h" for s in sources))),
    }
    return with_spdx(files)


def pil_path(name: str) -> str:
    """Where the PIL file ``name`` (one of :data:`PIL_FILES`) lives in a bundle: ``pil/`` for the
    sources, the top for ``pil.mk`` (run from the bundle directory, beside the ``Makefile``).

    Parameters
    ----------
    name : str
        A base name of :data:`PIL_FILES`.

    Returns
    -------
    str
        The path relative to the bundle directory.
    """
    return name if name == "pil.mk" else f"pil/{name}"


def write_pil(bundle_dir, *, duration: float = 10.0, rtol: float | None = None) -> list[Path]:
    """Add the processor-in-the-loop files to a bundle directory written without them.

    The controller is the bundle's ``controller/<ctrl>.h`` that has a ``<ctrl>_kernel.h`` beside it; the
    banner of the PIL files is that header's first line (the bundle's "Generated by ..." line).

    Parameters
    ----------
    bundle_dir : str or path-like
        A bundle (``codegen.bundle.write_bundle``), float or double.
    duration : float
        Default recorded time of ``make -f pil.mk pil`` [s], > 0.
    rtol : float, optional
        Default ``PIL_RTOL``, >= 0 (default by precision, as :func:`pil_sources`).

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
    c = d / "controller"
    ctrls = sorted(p.name[:-len("_kernel.h")] for p in c.glob("*_kernel.h")) if c.is_dir() else []
    ctrls = [k for k in ctrls if (c / f"{k}.h").is_file()]
    if len(ctrls) != 1 or not (d / "sim" / "main.c").is_file():
        raise ConfigError(f"bundle_dir: expected a bundle directory with one controller/<ctrl>.h, "
                          f"controller/<ctrl>_kernel.h and sim/main.c, got {str(d)!r}")
    ctrl = ctrls[0]
    header = (c / f"{ctrl}.h").read_text()
    first = header.split("\n", 1)[0]
    banner = first[3:-3] if first.startswith("/* ") and first.endswith(" */") else ""
    paths = []
    for name, text in pil_sources(header, controller=ctrl, banner=banner, duration=duration, rtol=rtol).items():
        path = d / pil_path(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, newline="\n")
        paths.append(path)
    return paths


@dataclass(frozen=True)
class PilGroup:
    """The comparison of one group of values (``"tau"``, ``"log"`` or ``"state"``) over a PIL run.

    Attributes
    ----------
    name : str
        The group.
    n, identical : int
        Values compared, and how many of them are bit-identical.
    abs_max : float
        Largest ``|target - host|`` (0.0 when all are identical; inf for a NaN on one side).
    rel_max : float
        Largest ``|target - host|`` / (the entry's largest ``|host|`` over the run).
    ok : bool
        ``rel_max <= rtol``.
    """

    name: str
    n: int
    identical: int
    abs_max: float
    rel_max: float
    ok: bool


@dataclass(frozen=True)
class PilReport:
    """What ``make -f pil.mk pil`` printed, parsed (:func:`parse_pil_output`).

    Attributes
    ----------
    samples : int
        Steps run on the target.
    stack, stack_huge, stack_program : int
        Stack high-water mark [B], painted, libm included: of the step on the recorded inputs, of
        the step with huge joint angles (:data:`PIL_HUGE_ANGLES`), of the whole program.
    instructions : tuple of int
        (min, mean, max) instructions per step (QEMU ``-icount``; not cycles).
    angle_instructions : tuple of (float, int, int)
        ``(angle [rad], instructions, status)`` of one step at each of :data:`PIL_ANGLES`.
    calibration : int
        What the counter gave for a loop of 2000 instructions (2001 with its setup).
    groups : mapping of str to PilGroup
        ``"tau"``, ``"log"``, ``"state"``.
    status_equal : bool
        The step's status was the same on every sample.
    not_ok : int
        Samples whose status (on the host) was not OK (0 unless ``PIL_FAULTS=1``).
    passed : bool
        Every status equal and every group within the tolerance.
    output : str
        The full output.
    """

    samples: int
    stack: int
    stack_huge: int
    stack_program: int
    instructions: tuple
    calibration: int
    angle_instructions: tuple
    groups: Mapping[str, PilGroup]
    status_equal: bool
    not_ok: int
    passed: bool
    output: str


_RE_STEPS = re.compile(r"^pil: (\d+) steps of \w+ on the target", re.M)
_RE_STACK = re.compile(r"libm included\): (\d+) B on the recorded inputs, (\d+) B with huge joint angles; "
                       r"whole program (\d+) B")
_RE_INSN = re.compile(r"not cycles\): min (\d+), mean (\d+), max (\d+) \(check: a loop of \d+ instructions "
                      r"counted as (\d+)\)")
_RE_ANGLE = re.compile(r"^pil: instructions at q = (\S+) rad: (\d+) \(status (\d+)\)$", re.M)
_RE_STATUS = re.compile(r"^pil: status (\d+)/(\d+) equal, (\d+) of them not OK on the host -> (ok|FAIL)$", re.M)
_RE_GROUP = re.compile(r"^pil: (tau|log|state) +(\d+)/(\d+) bit-identical(?:; largest difference (\S+) absolute, "
                       r"(\S+) of its scale \(sample \d+, entry \d+\))? -> (ok|OUTSIDE RTOL)$", re.M)


def parse_pil_output(text: str) -> PilReport:
    """Parse the output of ``make -f pil.mk pil`` (the target's report and the comparison).

    Parameters
    ----------
    text : str
        Everything ``make`` printed (stdout and stderr).

    Returns
    -------
    PilReport
        The figures, named.

    Raises
    ------
    CompilerError
        The output lacks the target's report or the comparison (the build or the run failed);
        the message ends with the output's last lines.
    """
    steps, stack, insn, status = (_RE_STEPS.search(text), _RE_STACK.search(text), _RE_INSN.search(text),
                                  _RE_STATUS.search(text))
    groups = {m.group(1): PilGroup(name=m.group(1), n=int(m.group(3)), identical=int(m.group(2)),
                                   abs_max=float(m.group(4) or 0.0), rel_max=float(m.group(5) or 0.0),
                                   ok=m.group(6) == "ok") for m in _RE_GROUP.finditer(text)}
    if steps is None or stack is None or insn is None or status is None or set(groups) != {"tau", "log", "state"}:
        tail = "\n".join(text.strip().splitlines()[-15:])
        raise CompilerError(f"make -f pil.mk pil: the target's report or the comparison is missing; its output "
                            f"ends with:\n{tail}")
    status_equal = status.group(4) == "ok"
    return PilReport(samples=int(steps.group(1)), stack=int(stack.group(1)), stack_huge=int(stack.group(2)),
                     stack_program=int(stack.group(3)), instructions=tuple(int(insn.group(i)) for i in (1, 2, 3)),
                     calibration=int(insn.group(4)),
                     angle_instructions=tuple((float(m.group(1)), int(m.group(2)), int(m.group(3)))
                                              for m in _RE_ANGLE.finditer(text)),
                     groups=groups, status_equal=status_equal,
                     not_ok=int(status.group(3)),
                     passed=status_equal and all(g.ok for g in groups.values()), output=text)


def pil_available() -> bool:
    """True when every program of :data:`PIL_TOOLS` is on PATH (nothing is run)."""
    return all(shutil.which(t) is not None for t in PIL_TOOLS)


def run_pil(bundle_dir, *, duration: float | None = None, rtol: float | None = None, faults: bool = False,
            jobs: int = 2, timeout: float = 900.0) -> PilReport:
    """Run ``make -f pil.mk pil`` in a bundle directory and parse what it printed.

    Parameters
    ----------
    bundle_dir : str or path-like
        A bundle with the PIL files (:func:`write_pil`); the build goes to its ``build/pil/``.
    duration : float, optional
        Recorded time [s] (``PIL_DURATION``; default the one in ``pil.mk``).
    rtol : float, optional
        ``PIL_RTOL`` (default the one in ``pil.mk``).
    faults : bool
        ``PIL_FAULTS=1``: every 50th sample is preceded by one recorded step on faulty inputs (a
        NaN q, an infinite qdot, a NaN parameter), so the error paths are compared too.
    jobs : int
        ``make -j``, >= 1.
    timeout : float
        Seconds before the whole run is stopped, > 0.

    Returns
    -------
    PilReport
        The figures; ``passed`` is False when the comparison failed (make's exit status 1).

    Raises
    ------
    ConfigError
        ``bundle_dir`` has no ``pil.mk``, or a bad ``duration``, ``rtol``, ``jobs`` or ``timeout``.
    CompilerError
        A program of :data:`PIL_TOOLS` is missing, or the build or the QEMU run failed (with
        the output).
    """
    d = Path(bundle_dir)
    if not (d / "pil.mk").is_file():
        raise ConfigError(f"bundle_dir: expected a bundle with pil.mk (python -m codegen.pil DIR adds it), "
                          f"got {str(d)!r}")
    jobs = check_int("jobs", jobs, 1, ConfigError)
    timeout = check_scalar("timeout", timeout, ConfigError, bound="positive")
    cmd = ["make", f"-j{jobs}", "-f", "pil.mk", "pil", f"PIL_FAULTS={1 if faults else 0}"]
    if duration is not None:
        cmd.append(f"PIL_DURATION={check_duration('duration', duration)!r}")
    if rtol is not None:
        cmd.append(f"PIL_RTOL={check_scalar('rtol', rtol, ConfigError, bound='nonnegative')!r}")
    missing = [t for t in PIL_TOOLS if shutil.which(t) is None]
    if missing:
        raise CompilerError(f"{', '.join(missing)}: not found on PATH; the processor-in-the-loop run needs "
                            f"{', '.join(PIL_TOOLS)} (Debian: apt-get install make gcc gcc-arm-none-eabi "
                            f"libnewlib-arm-none-eabi qemu-system-arm, as root)")
    # check=False: a failed comparison (exit 1) is a result; parse_pil_output raises for the rest
    run = subprocess.run(cmd, cwd=d, capture_output=True, text=True, timeout=timeout, check=False)
    report = parse_pil_output(run.stdout + run.stderr)
    if run.returncode != 0 and report.passed:
        raise CompilerError(f"{' '.join(cmd)}: exit status {run.returncode} after a passing comparison:\n"
                            f"{(run.stderr or run.stdout).strip()}")
    return report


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
                                             "to a bundle.")
    ap.add_argument("bundle_dir")
    ap.add_argument("--duration", type=float, default=10.0, help="default recorded time [s] (default 10)")
    ap.add_argument("--rtol", type=float, default=None,
                    help=f"default PIL_RTOL (default {PIL_RTOL:g} for float, {PIL_RTOL_DOUBLE:g} for double)")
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
