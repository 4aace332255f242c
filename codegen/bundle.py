"""The embedded C bundle: controller API over caller-owned structs, generated plant, closed-loop main.

:func:`bundle_sources` returns the files of one bundle (one controller, one precision) as text;
:func:`write_bundle` writes them.  For a controller named ``<ctrl>`` (``controller.name``):

================================  ==============================================================
file                              content
================================  ==============================================================
``<ctrl>.h``, ``<ctrl>.c``        the API: ``<ctrl>_init(state*)``, ``<ctrl>_step(const in*,
                                  state*, out*)`` returning a status code, sizes as ``#define``,
                                  the state and log layouts documented; non-finite inputs and
                                  outputs are caught.
``<ctrl>_kernel.c``, ``.h``       CasADi's code of the step, as the Function ``<ctrl>_kernel``
                                  (the step renamed so that ``<ctrl>_step`` is free for the API).
``sim_kernels.c``, ``.h``         CasADi's code of the plant's ``<plant>_forward`` and the
                                  scenario's ``<scenario>_reference`` and ``<scenario>_disturbance``.
``main.c``                        the closed loop in C alone (controller, plant, RK4, CSV).
``arm_stub.c``                    a firmware stub, only to measure the Cortex-M4F footprint.
``Makefile``                      ``all``, ``run``, ``sanitize``, ``arm``, ``arm-toolchain``, ``clean``.
================================  ==============================================================

Every file is a pure function of its inputs: no timestamps, no absolute paths, ordering fixed,
so regenerating gives byte-identical files.  ``precision="float"`` generates ``casadi_real =
float`` and runs :func:`codegen.precision.to_single_precision` over CasADi's output; the API's
literals are written with an ``f`` suffix.  ``casadi_int`` is ``int`` (the embedded ABI; the
shared libraries of :mod:`codegen.compile` keep CasADi's ``long long``).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Mapping, Sequence

import casadi as ca

from symbolic.controller import STEP_INPUTS, STEP_OUTPUTS, Controller
from symbolic.errors import (ConfigError, check_c_name, check_choice, check_duration, check_instance, check_int,
                             check_model, check_vector)
from symbolic.robot import RobotModel

from .compile import generate_files

__all__ = ["PRECISIONS", "Bundle", "bundle_sources", "write_bundle", "kernel_function", "c_literal"]

PRECISIONS = ("double", "float")
_BASE_INPUTS = tuple(nm for nm in STEP_INPUTS if nm != "params")  # the seven inputs before the params
_TEMPLATE = re.compile(r"\{\{(\w+)\}\}")


def c_literal(value: float, precision: str) -> str:
    """A C floating literal for ``value``: shortest round-trip decimal, ``f`` suffix for float.

    Parameters
    ----------
    value : float
        A finite real number (anything ``float()`` accepts).
    precision : {"double", "float"}
        ``"float"`` appends the ``f`` suffix; any other value writes a double literal.

    Returns
    -------
    str
        The literal, always with a ``.`` or an exponent (``1`` -> ``"1.0"``/``"1.0f"``).

    Raises
    ------
    ConfigError
        ``value`` is infinite or NaN.
    """
    text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise ConfigError(f"value: expected a finite number for a C literal, got {text}")
    if "." not in text and "e" not in text:
        text += ".0"
    return text + ("f" if precision == "float" else "")


def _render(name: str, values: Mapping[str, object]) -> str:
    text = resources.files("codegen").joinpath("templates").joinpath(name).read_text()

    def sub(m: re.Match) -> str:
        key = m.group(1)
        if key not in values:
            raise KeyError(f"template {name}: no value for {{{{{key}}}}}")
        return str(values[key])

    return _TEMPLATE.sub(sub, text)


def kernel_function(controller: Controller) -> ca.Function:
    """The controller's step as the Function ``<ctrl>_kernel`` (same expressions, same I/O names).

    An SX step is rebuilt on its own input symbols (the generated body is identical to the
    step's); any other Function is wrapped.  A step with the run-time ``params`` input (last) gets
    ``controller.p0`` baked in, so the kernel has the seven other inputs and computes what the
    step computes at its default parameters.

    Parameters
    ----------
    controller : Controller
        The controller whose ``step`` Function is renamed.

    Returns
    -------
    casadi.Function
        Named ``<controller.name>_kernel``, with the step's input and output names and shapes
        (without ``params``).
    """
    f = controller.step
    name = f"{controller.name}_kernel"
    ins = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    names = list(f.name_in())
    if controller.has_params:  # the C API has no params struct yet: bake the defaults p0 in
        k = names.index("params")
        p0 = ca.DM(controller.p0).reshape(f.size_in(k))
        p0 = ca.SX(p0) if f.is_a("SXFunction") else ca.MX(p0)
        outs = f.call([p0 if i == k else x for i, x in enumerate(ins)])
        del ins[k], names[k]
        return ca.Function(name, ins, outs, names, f.name_out())
    return ca.Function(name, ins, f.call(ins), names, f.name_out())


def _macro(name: str) -> str:
    """``"tau_s[1]"`` -> ``"TAU_S_1"``, ``"W[0,3]"`` -> ``"W_0_3"``."""
    s = re.sub(r"[^0-9A-Za-z]+", "_", name).strip("_").upper()
    return s if s and not s[0].isdigit() else "_" + s


def _groups(names: Sequence[str]) -> list[tuple[str, int, int]]:
    """Consecutive runs of names sharing the part before ``[``: (group, first index, last index)."""
    out: list[tuple[str, int, int]] = []
    for i, nm in enumerate(names):
        g = nm.split("[", 1)[0]
        if out and out[-1][0] == g and out[-1][2] == i - 1:
            out[-1] = (g, out[-1][1], i)
        else:
            out.append((g, i, i))
    return out


def _state_layout(ctrl: str, names: Sequence[str]) -> tuple[str, str]:
    CTRL = ctrl.upper()
    rows, defines, seen = [], [], set()
    for g, a, b in _groups(names):
        span = f"{a}" if a == b else f"{a}..{b}"
        first_last = names[a] if a == b else f"{names[a]} .. {names[b]}"
        rows.append(f" *   x[{span}]  {first_last}")
        macro = _macro(g)
        if macro in seen:  # a group name that recurs later: number the later runs
            macro = f"{macro}_AT_{a}"
        seen.add(macro)
        defines.append(f"#define {CTRL}_STATE_{macro} {a}")
        defines.append(f"#define {CTRL}_STATE_{macro}_LEN {b - a + 1}")
    return "\n".join(rows), "\n".join(defines)


def _log_layout(ctrl: str, names: Sequence[str]) -> tuple[str, str]:
    CTRL = ctrl.upper()
    macros = [_macro(nm) for nm in names]
    if len(set(macros)) != len(macros):
        macros = [f"{m}_{i}" for i, m in enumerate(macros)]
    rows = [f" *   log[{i}]  {nm}" for i, nm in enumerate(names)]
    defines = [f"#define {CTRL}_LOG_{m} {i}" for i, m in enumerate(macros)]
    return "\n".join(rows), "\n".join(defines)


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


@dataclass(frozen=True)
class Bundle:
    """The files of one embedded bundle.

    Attributes
    ----------
    controller : str
        Controller name, the prefix of the API symbols.
    precision : {"double", "float"}
        ``casadi_real`` of the generated code.
    files : mapping of str to str
        File name -> content, in the order written.
    """

    controller: str
    precision: str
    files: Mapping[str, str]

    def write(self, out_dir) -> list[Path]:
        """Write the files into ``out_dir`` (created if needed); returns the paths written.

        Parameters
        ----------
        out_dir : str or path-like
            Target directory; created with its parents if missing.  Existing files of the same
            names are overwritten (with ``\\n`` line endings).

        Returns
        -------
        list of pathlib.Path
            The files written, in the order of :attr:`files`.

        Raises
        ------
        ConfigError
            ``out_dir`` exists and is not a directory.
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise ConfigError(f"out: expected a directory, got the file {str(out)!r}")
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for name, text in self.files.items():
            p = out / name
            p.write_text(text, newline="\n")
            paths.append(p)
        return paths


def _check_time_function(name: str, f, n_out: int, n: int) -> None:
    if not isinstance(f, ca.Function):
        raise ConfigError(f"{name}: expected a casadi.Function (t) -> ..., got {type(f).__name__}")
    if f.n_in() != 1 or f.size_in(0) != (1, 1) or f.n_out() != n_out \
            or any(f.size_out(i) != (n, 1) for i in range(n_out)):
        raise ConfigError(f"{name}: expected (t) -> {n_out} output(s) of shape ({n}, 1), got {f}")


def bundle_sources(controller: Controller, plant: RobotModel, reference: ca.Function, disturbance: ca.Function,
                   *, q0, qdot0, duration: float, n_sub: int, precision: str = "double",
                   scenario: str = "nominal", origin: str = "") -> Bundle:
    """All files of the embedded bundle for one controller and one precision.

    Parameters
    ----------
    controller : Controller
        The controller; its step must have the standard signature (``STEP_INPUTS`` ->
        ``STEP_OUTPUTS``).
    plant : RobotModel
        The simulated arm (its ``forward`` is generated for ``main.c``).
    reference, disturbance : casadi.Function
        ``(t) -> (q_des, qdot_des, qddot_des)`` and ``(t) -> (De)``, each output (n, 1).
    q0, qdot0 : array_like, shape (n,)
        Initial plant state [rad], [rad/s].
    duration : float
        Default simulated time of ``main.c`` [s], > 0.
    n_sub : int
        RK4 sub-steps per sample, >= 1.
    precision : {"double", "float"}
        ``casadi_real`` of every generated file (``"float"``: single-precision literals and math).
    scenario : str
        Scenario name written in the comments; a C identifier.
    origin : str
        What generated the bundle (e.g. the CLI command), written in each file's banner.

    Returns
    -------
    Bundle
        The file names and contents (deterministic: regenerating gives identical text).

    Raises
    ------
    ConfigError
        Bad precision, shapes, names, durations or sub-step counts.
    """
    check_instance("controller", controller, Controller)
    check_model("plant", plant)
    check_choice("precision", precision, PRECISIONS, ConfigError)
    n = controller.n
    if plant.n != n:
        raise ConfigError(f"plant: expected {n} joints like the controller {controller.name!r}, got {plant.n}")
    step = controller.step
    inputs = _BASE_INPUTS + (("params",) if controller.has_params else ())
    if tuple(step.name_in()) != inputs or tuple(step.name_out()) != STEP_OUTPUTS:
        raise ConfigError(f"controller.step: expected inputs {inputs} and outputs {STEP_OUTPUTS}, "
                          f"got {tuple(step.name_in())} -> {tuple(step.name_out())}")
    _check_time_function("reference", reference, 3, n)
    _check_time_function("disturbance", disturbance, 1, n)
    q0 = check_vector("q0", q0, n, ConfigError)
    qdot0 = check_vector("qdot0", qdot0, n, ConfigError)
    duration = check_duration("duration", duration)
    n_sub = check_int("n_sub", n_sub, 1, ConfigError)
    check_c_name("scenario", scenario, ConfigError)

    ctrl = controller.name
    CTRL = ctrl.upper()
    kernel = kernel_function(controller)
    fwd = plant.forward
    banner = (f"Generated by fnnsmc-cg{(' (' + origin + ')') if origin else ''} from the controller {ctrl} "
              f"(kind {controller.kind}), {precision} precision. Do not edit: regenerate.")
    lit = lambda v: c_literal(v, precision)  # noqa: E731

    files: dict[str, str] = {}
    kfiles = generate_files([kernel], f"{ctrl}_kernel", real=precision, int_type="int")
    sfiles = generate_files([fwd, reference, disturbance], "sim_kernels", real=precision, int_type="int")

    state_table, state_defines = _state_layout(ctrl, controller.state_names)
    log_table, log_defines = _log_layout(ctrl, controller.log_names)
    x0 = controller.x0
    x0_rows = [",\n".join("    " + ", ".join(lit(v) for v in x0[i:i + 4]) for i in range(0, len(x0), 4))]
    common = dict(banner=banner, ctrl=ctrl, CTRL=CTRL, GUARD=CTRL, real=precision, n=n,
                  n_state=controller.n_state, n_log=controller.n_log, Ts=lit(controller.Ts),
                  kernel=kernel.name(), scenario=scenario, duration=repr(duration))
    desc = f"discrete-time {controller.kind} controller step, {controller.n_state} states, {n} joints"
    files[f"{ctrl}.h"] = _render("controller.h.in", dict(common, description=desc, state_table=state_table,
                                                           state_defines=state_defines, log_table=log_table,
                                                           log_defines=log_defines))
    files[f"{ctrl}.c"] = _render("controller.c.in", dict(common, x0=x0_rows[0]))
    files.update(kfiles)
    files.update(sfiles)
    h = controller.Ts / n_sub
    files["main.c"] = _render("main.c.in", dict(
        common, forward=fwd.name(), reference=reference.name(), disturbance=disturbance.name(), n_sub=n_sub,
        h=lit(h), h2=lit(h / 2), h6=lit(h / 6), q0=", ".join(lit(v) for v in q0),
        qdot0=", ".join(lit(v) for v in qdot0), csv_default="trajectory.csv",
        fmt="%.9g" if precision == "float" else "%.17g",
        log_names=", ".join(_c_string(s) for s in controller.log_names)))
    files["arm_stub.c"] = _render("arm_stub.c.in", common)
    files["Makefile"] = _render("Makefile.in", common)
    return Bundle(controller=ctrl, precision=precision, files=files)


def write_bundle(out_dir, controller: Controller, plant: RobotModel, reference: ca.Function,
                 disturbance: ca.Function, **options) -> list[Path]:
    """:func:`bundle_sources` then :meth:`Bundle.write` into ``out_dir``; returns the paths.

    Parameters
    ----------
    out_dir : str or path-like
        Target directory (created if needed).
    controller : Controller
        The controller to generate.
    plant : RobotModel
        The simulated arm.
    reference, disturbance : casadi.Function
        ``(t) -> (q_des, qdot_des, qddot_des)`` and ``(t) -> (De)``, each output (n, 1).
    **options
        The keyword arguments of :func:`bundle_sources` (``q0``, ``qdot0``, ``duration``,
        ``n_sub``, ``precision``, ``scenario``, ``origin``).

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    ConfigError
        As :func:`bundle_sources` and :meth:`Bundle.write`.
    """
    return bundle_sources(controller, plant, reference, disturbance, **options).write(out_dir)
