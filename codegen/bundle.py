"""The embedded C bundle: controller API over caller-owned structs, generated plant, closed-loop main.

:func:`bundle_sources` returns the files of one bundle (one controller, one precision) as text;
:func:`write_bundle` writes them.  For a controller named ``<ctrl>`` (``controller.name``), in the
folders of :data:`BUNDLE_FOLDERS` (the controller's sources alone in ``controller/``: what
firmware needs, :meth:`Bundle.controller_only`; the harnesses in ``sim/``, ``bench/``, ``fuzz/``,
``pil/``; the ``Makefile``, ``pil.mk`` and ``verification.json`` at the top):

================================  ==============================================================
file                              content
================================  ==============================================================
``controller/<ctrl>.h``, ``.c``   the API: ``<ctrl>_params_default(params*)``,
                                  ``<ctrl>_init(state*)``, ``<ctrl>_step(const params*, const
                                  in*, state*, out*)`` returning a status code;
                                  ``<ctrl>_params_apply(next*, active*, state*)`` (a parameter
                                  switch that projects the state onto the new bounds) and the
                                  double-buffered ``<ctrl>_param_bank`` (``_bank_init``,
                                  ``_bank_stage`` from a writer context, ``_bank_step`` in the
                                  step's context); sizes as
                                  ``#define``; the parameters (meaning, unit, valid range,
                                  default), state slots (meaning, unit), FNN rules and log
                                  documented.  Bad parameters, non-finite inputs, out-of-range
                                  states and non-finite results each have their status code.
``controller/<ctrl>_kernel.c``    CasADi's code of the step as ``<ctrl>_kernel`` (the parameters
                                  an input; the state range check its fourth output ``ok``) and
                                  of the check alone as ``<ctrl>_kernel_state_check`` (the error
                                  path of a failing kernel, the fuzzer's oracle; :func:`kernel_unit`),
                                  and the projection ``<ctrl>_kernel_state_project`` (``params_apply``).
``sim/sim_kernels.c``, ``.h``     CasADi's code of the plant's ``<plant>_forward`` and the
                                  scenario's ``<scenario>_reference`` and ``<scenario>_disturbance``.
``sim/main.c``                    the closed loop in C alone (controller, plant, RK4, CSV).
``bench/bench.c``                 host nanoseconds per step (``make bench``).
``fuzz/fuzz.c``                   the libFuzzer harness of the step (``make fuzz``,
                                  :mod:`codegen.fuzz`).
``bench/arm_stub.c``              a firmware stub, only to measure the Cortex-M4F footprint.
``pil/pil_*``, ``pil.mk``         float bundles: processor-in-the-loop (:mod:`codegen.pil`).
``Makefile``                      ``all``, ``run``, ``sanitize``, ``arm``, ``arm-toolchain``,
                                  ``bench``, ``fuzz``, ``pil``, ``clean``.
================================  ==============================================================

A controller whose step takes no ``params`` input gets a parameter struct with ``Ts`` only
(checked, not used).  :meth:`Bundle.write` is atomic.

Every file is a pure function of its inputs: no timestamps, no absolute paths, ordering fixed,
so regenerating gives byte-identical files.  ``precision="float"`` generates ``casadi_real =
float`` and runs :func:`codegen.precision.to_single_precision` over CasADi's output; the API's
literals are written with an ``f`` suffix.  ``casadi_int`` is ``int`` (the embedded ABI; the
shared libraries of :mod:`codegen.compile` keep CasADi's ``long long``).
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from symbolic.control.estimator import STATE_MEANINGS as ESTIMATOR_STATE_MEANINGS
from symbolic.control.controller import FNN_INPUT_UNIT, STEP_INPUTS, STEP_OUTPUTS, TS_MEANING, Controller, check_meaning
from symbolic.errors import (ConfigError, check_c_name, check_choice, check_duration, check_instance, check_int,
                             check_model, check_vector)
from symbolic.model.robot import RobotModel
from symbolic import outputs

from codegen import escape
from codegen import measured
from codegen.pil import pil_sources
from codegen.precision import to_single_precision
from codegen.spdx import with_spdx

__all__ = ["PRECISIONS", "STATE_MEANINGS", "BUNDLE_FOLDERS", "BundleFiles", "bundle_folder", "bundle_path",
           "Bundle", "bundle_sources", "write_bundle",
           "kernel_function", "state_check_function", "state_project_function", "gravity_function",
           "FAILSAFE_MODES", "FIRMWARE_LIMIT_MAX", "firmware_controller", "kernel_unit", "bundle_banner", "bundle_digests",
           "toolkit_version",
           "reduce_trig_arguments", "fast_exponentials", "c_guards", "c_literal"]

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


def kernel_function(controller: Controller, *, params_input: bool = False) -> ca.Function:
    """The controller's step as the Function ``<ctrl>_kernel`` (same expressions, same I/O names).

    An SX step is rebuilt on its own input symbols (the generated body is identical to the
    step's); any other Function is wrapped.  A step with the run-time ``params`` input (last)
    keeps it with ``params_input=True``; otherwise ``controller.p0`` is baked in, so the kernel
    has the seven other inputs and computes what the step computes at its default parameters.

    Parameters
    ----------
    controller : Controller
        The controller whose ``step`` Function is renamed.
    params_input : bool
        Keep the step's ``params`` input (default False: bake ``controller.p0`` in).  Ignored for a
        step without one.

    Returns
    -------
    casadi.Function
        Named ``<controller.name>_kernel``, with the step's input and output names and shapes
        (without ``params`` unless ``params_input``).
    """
    f = controller.step
    name = f"{controller.name}_kernel"
    ins = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    names = list(f.name_in())
    if controller.has_params and not params_input:
        k = names.index("params")
        p0 = ca.DM(np.asarray(controller.p0, dtype=float)).reshape(f.size_in(k))
        p0 = ca.SX(p0) if f.is_a("SXFunction") else ca.MX(p0)
        outs = f.call([p0 if i == k else x for i, x in enumerate(ins)])
        del ins[k], names[k]
        return ca.Function(name, ins, outs, names, f.name_out())
    return ca.Function(name, ins, f.call(ins), names, f.name_out())


def state_check_function(controller: Controller) -> ca.Function | None:
    """``controller.state_check`` renamed ``<ctrl>_kernel_state_check`` (None when it has none).

    Parameters
    ----------
    controller : Controller
        The controller; ``state_check(state, params) -> ok`` when not None.

    Returns
    -------
    casadi.Function or None
        ``(state, params) -> ok`` (ok = 1 when the state is in its documented range), or None.

    Raises
    ------
    ConfigError
        ``state_check`` does not have the inputs ``(state, params)`` of the controller's sizes and
        one scalar output.
    """
    f = controller.state_check
    if f is None:
        return None
    n_p = len(controller.param_names)
    if not isinstance(f, ca.Function) or f.n_in() != 2 or f.n_out() != 1 or f.size_out(0) != (1, 1) \
            or f.size_in(0) != (controller.n_state, 1) or f.numel_in(1) != n_p:
        raise ConfigError(f"controller.state_check: expected a casadi.Function (state ({controller.n_state}, 1), "
                          f"params ({n_p}, 1)) -> ok (1, 1), got {f}")
    ins = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    return ca.Function(f"{controller.name}_kernel_state_check", ins, f.call(ins), ["state", "params"], ["ok"])


def state_project_function(controller: Controller) -> ca.Function | None:
    """``controller.state_project`` renamed ``<ctrl>_kernel_state_project`` (None when it has none).

    Parameters
    ----------
    controller : Controller
        The controller; ``state_project(state, params) -> projected`` when not None.

    Returns
    -------
    casadi.Function or None
        ``(state, params) -> projected``: the state moved onto the bounds of ``state_check``.

    Raises
    ------
    ConfigError
        ``state_project`` does not map ``(state, params)`` of the controller's sizes to a state.
    """
    f = controller.state_project
    if f is None:
        return None
    n_p, n_x = len(controller.param_names), controller.n_state
    if not isinstance(f, ca.Function) or f.n_in() != 2 or f.n_out() != 1 or f.size_out(0) != (n_x, 1) \
            or f.size_in(0) != (n_x, 1) or f.numel_in(1) != n_p:
        raise ConfigError(f"controller.state_project: expected a casadi.Function (state ({n_x}, 1), "
                          f"params ({n_p}, 1)) -> projected ({n_x}, 1), got {f}")
    ins = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    return ca.Function(f"{controller.name}_kernel_state_project", ins, f.call(ins), ["state", "params"],
                       ["projected"])


def _kernel_with_check(kernel: ca.Function, check_fn: ca.Function | None) -> ca.Function:
    """``kernel`` with the state range check as a fourth output ``ok`` (``kernel`` itself without one).

    The check is evaluated on the kernel's own ``state`` and ``params`` inputs, and for an SX kernel
    the four outputs go through ``casadi.cse``, which merges structurally equal nodes only (the
    squares of ``W`` the check and the logged ``||W||`` both use): every output is the same number,
    bit for bit, as the kernel's and the check's, and the wrapper makes one call instead of two.
    """
    if check_fn is None:
        return kernel
    sx = kernel.is_a("SXFunction") and check_fn.is_a("SXFunction")
    ins = kernel.sx_in() if sx else kernel.mx_in()
    names = list(kernel.name_in())
    outs = kernel.call(ins) + check_fn.call([ins[names.index("state")], ins[names.index("params")]])
    if sx:
        outs = ca.cse([ca.SX(o) for o in outs])
    return ca.Function(kernel.name(), ins, outs, names, [*kernel.name_out(), "ok"])


def toolkit_version() -> str:
    """The version of fnnsmc-cg (:data:`symbolic.version.__version__`, the one source: the same whether
    the package is installed or run from a source tree)."""
    from symbolic.version import __version__

    return __version__


def bundle_digests(controller: Controller, kernel_files: Mapping[str, str], sim_files: Mapping[str, str]) -> dict:
    """SHA-256 digests (first 16 hex digits) of a bundle's inputs, for its banner.

    ``controller``: the kernel unit's C (the step's expressions, the nominal model inside it, the
    state check, projection and fail-safe torque); ``parameters``: the parameter names, defaults
    and valid ranges; ``model``: the simulated plant and scenario (``sim_kernels``).  Each is a
    function of the generated text and the numbers only, so regenerating gives the same digests.

    Parameters
    ----------
    controller : Controller
        The controller (its parameter metadata).
    kernel_files, sim_files : mapping of str to str
        The texts of the kernel units (:func:`kernel_unit`).

    Returns
    -------
    dict of str to str
        ``{"model": ..., "controller": ..., "parameters": ...}``.
    """
    def digest(*parts) -> str:
        h = hashlib.sha256()
        for part in parts:
            h.update(part if isinstance(part, bytes) else str(part).encode())
            h.update(b"\0")
        return h.hexdigest()[:16]

    params = [controller.param_names, np.asarray(controller.p0, "<f8").tobytes(),
              np.asarray(controller.param_lo, "<f8").tobytes(), np.asarray(controller.param_hi, "<f8").tobytes(),
              np.asarray(controller.param_lo_open, bool).tobytes()]
    return {"model": digest(*(sim_files[k] for k in sorted(sim_files))),
            "controller": digest(*(kernel_files[k] for k in sorted(kernel_files))),
            "parameters": digest(*params)}


def bundle_banner(controller: Controller, precision: str, origin: str, digests: Mapping[str, str],
                  extra: Sequence[str] = ()) -> str:
    """The one-line banner at the top of every file a bundle's writer renders.

    Parameters
    ----------
    controller : Controller
        The controller (name, kind).
    precision : str
        ``"double"`` or ``"float"``.
    origin : str
        What generated the bundle (e.g. the CLI command); empty: not named.
    digests : mapping of str to str
        :func:`bundle_digests`.
    extra : sequence of str
        Further clauses appended before "Do not edit" (e.g. a verification line), each one line.

    Returns
    -------
    str
        Generator, origin, controller and kind, precision, fnnsmc-cg and CasADi versions, the
        digests, then "Do not edit: regenerate.": the raw text, to be escaped for each file's
        comment syntax (:func:`codegen.escape.c_comment`, :func:`codegen.escape.makefile_comment`).
    """
    parts = [f"Generated by fnnsmc-cg {toolkit_version()}{(' (' + origin + ')') if origin else ''} from the "
             f"controller {controller.name} (kind {controller.kind}), {precision} precision",
             f"CasADi {ca.__version__}",
             "sha256 " + ", ".join(f"{k} {v}" for k, v in digests.items()), *extra]
    return "; ".join(parts) + ". Do not edit: regenerate."


#: Upper bound of each safety-layer limit in a firmware bundle (issue 24, items 4 and 6), in the
#: limit's own unit; a limit whose toolkit default is inf ("off") gets this value as its bundle
#: default, and inf is outside the bundle's range (ERR_PARAM), so one corrupted float word cannot
#: switch a limit off.  Each is far above what an arm can use and far below what the arithmetic
#: of a single-precision step bears (FLT_MAX = 3.4e38, gains <= GAIN_MAX = 1e6):
#:
#: * ``tau_max`` 1e6 [N m or N]: two orders above the largest industrial joint (~1e4 N m); the
#:   torque before saturation is at most a few gains times a signal (~1e22), the saturated one
#:   feeds the next sample's rate limit.
#: * ``dtau_max`` 1e12 [N m/s]: with the rate limit at dtau_max Ts per sample, 1e12 never binds for
#:   Ts >= 2e-6 s within +-tau_max (a swing of 2e6 N m): the same as off; tau_prev +- dtau_max Ts
#:   <= 1e6 + 1e11, finite.
#: * ``e_max`` 1e4 [rad or m]: the tracking-error plausibility bound (adaptation and integration
#:   paused above it); 1e4 rad is 1,600 turns.  Lambda e in s stays <= 1e10.
#: * ``sigma_max`` / ``int_e_max`` 1e6 [rad or rad s]: the integrator's bound; the integral term
#:   P sigma (Ki int_e) <= 1e12 before the saturation.
FIRMWARE_LIMIT_MAX = {"tau_max": 1e6, "dtau_max": 1e12, "e_max": 1e4, "sigma_max": 1e6, "int_e_max": 1e6}


def firmware_controller(controller: Controller) -> Controller:
    """``controller`` with the firmware's tighter ranges: every safety-layer limit finite and bounded.

    In the toolkit a limit set to inf is off (``tau_max = inf`` switches the saturation off in the
    simulations of the paper); in firmware one corrupted float word would do the same, so the
    bundle's check rejects inf (``ERR_PARAM``) for ``tau_max``, ``dtau_max``, ``e_max``,
    ``sigma_max`` and ``int_e_max``, bounds each by :data:`FIRMWARE_LIMIT_MAX` (a value above it
    is ERR_PARAM as well), and a default of inf (a joint without a known torque limit, the rate
    limit off, no plausibility bound) becomes that bound: the largest value the step's arithmetic
    is known to bear (the fuzz target's ranges property checks it), for a limit that is off in
    effect but cannot be switched off by a corrupted word.

    Parameters
    ----------
    controller : Controller
        Any controller; one without these limits is returned as it is.

    Returns
    -------
    Controller
        Its ``param_finite`` true, ``param_hi`` at most :data:`FIRMWARE_LIMIT_MAX` and ``p0`` at most
        that bound for the limits' entries.
    """
    names = [nm.split("[", 1)[0] for nm in controller.param_names]
    idx = [i for i, nm in enumerate(names) if nm in FIRMWARE_LIMIT_MAX]
    if not idx:
        return controller
    fin = np.array(_param_finite(controller), dtype=bool)
    hi = np.array(controller.param_hi, dtype=float)
    p0 = np.array(controller.p0, dtype=float)
    for i in idx:
        top = FIRMWARE_LIMIT_MAX[names[i]]
        fin[i] = True
        hi[i] = min(hi[i], top)
        p0[i] = min(p0[i], top)
    meanings = {k: (text.replace(" (inf = off)", ""), unit) if k in FIRMWARE_LIMIT_MAX else (text, unit)
                for k, (text, unit) in dict(controller.param_meanings).items()}
    return dataclasses.replace(controller, param_finite=fin, param_hi=hi, p0=p0, param_meanings=meanings)


def _renamed(controller: Controller, name: str) -> Controller:
    """``controller`` under the C prefix ``name``: its Functions renamed (the expressions kept)."""
    def rename(f, suffix):
        if f is None:
            return None
        ins = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
        return ca.Function(f"{name}_{suffix}", ins, f.call(ins), f.name_in(), f.name_out())

    return dataclasses.replace(controller, name=name, step=rename(controller.step, "step"),
                               state_check=rename(controller.state_check, "state_check"),
                               state_project=rename(getattr(controller, "state_project", None), "state_project"),
                               gravity=rename(getattr(controller, "gravity", None), "gravity"))


def _with_params(controller: Controller) -> Controller:
    """A controller without run-time parameters as one with the single (unused) parameter ``Ts``."""
    if controller.has_params:
        return controller
    f = controller.step
    ins = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    p = ca.SX.sym("params", 1) if f.is_a("SXFunction") else ca.MX.sym("params", 1)
    step = ca.Function(f.name(), [*ins, p], f.call(ins), [*f.name_in(), "params"], f.name_out())
    return dataclasses.replace(controller, step=step, param_names=("Ts",), p0=np.array([controller.Ts]),
                               param_lo=np.zeros(1), param_hi=np.full(1, np.inf),
                               param_lo_open=np.ones(1, dtype=bool), state_check=None, state_project=None,
                               gravity=None,
                               param_meanings={"Ts": TS_MEANING})


# ---------------------------------------------------------------------------------------------
# the kernels' C: CasADi's code made hygienic

_CODEGEN_OPTIONS = {"verbose": False, "with_header": True, "static_aux": True, "with_export": False}
_REAL_BLOCK = re.compile(r"#ifndef casadi_real\n#define casadi_real (\w+)\n#endif\n\n"
                         r"#ifndef casadi_int\n#define casadi_int ([\w ]+)\n#endif\n")
_ARG_GUARD = re.compile(r"arg\[(\w+)\]\? arg\[\1\]\[(\w+)\] : 0")
_RES_GUARD = re.compile(r"if \(res\[(\w+)\]!=0\) (res\[\1\])")
_BOOL_OPS = (  # CasADi's logic on reals, written as explicit comparisons (clang -Wfloat-conversion)
    (re.compile(r"\((a\d+)(&&|\|\|)(a\d+)\)"), r"(\1!=0\2\3!=0)"),
    (re.compile(r"\((a\d+)\?"), r"(\1!=0?"),
    (re.compile(r"\(!(a\d+)\)"), r"(\1==0)"),
)
#: A statement whose value is a 0/1 truth value: a comparison of two reals, CasADi's logic on reals
#: (after _BOOL_OPS).  In float it is written as a select of the reals 1 and 0 (see kernel_unit).
_TRUTH_STMT = re.compile(r"^(  a\d+=)(\(a\d+(?:<=|>=|==|!=|<|>)a\d+\)|\(a\d+!=0(?:&&|\|\|)a\d+!=0\)|\(a\d+==0\));$",
                         re.M)
_UNUSED_SIG = re.compile(r"^((?:static )?int \w+\(const casadi_real\*\* arg, casadi_real\*\* res, "
                         r"casadi_int\* iw, casadi_real\* w, int mem\) ?\{)$", re.M)
_RELEASE_SIG = re.compile(r"^((?:\w+ )*void \w+_release\(int mem\) ?\{)$", re.M)
_C_GUARD = """#if !defined(__cplusplus) && (!defined(__STDC_VERSION__) || __STDC_VERSION__ < 199901L)
#error "{what} needs C99 or later (<math.h> float functions, isfinite); compile with -std=c99"
#endif
#if defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__
#error "{what}: do not compile with -ffast-math/-ffinite-math-only: it removes the NaN/inf checks"
#endif
"""


def c_guards(what: str) -> str:
    """The preprocessor lines every generated header starts with: ``#error`` before C99 and
    under ``__FINITE_MATH_ONLY__`` (``-ffast-math``), naming ``what``.

    Parameters
    ----------
    what : str
        The file or API named in the messages.

    Returns
    -------
    str
        Four ``#if``/``#error``/``#endif`` blocks, newline-terminated.
    """
    return _C_GUARD.format(what=what)


#: The reduction of a sin/cos argument to [-pi, pi] (two-constant Cody-Waite), per precision:
#: (1/(2 pi), C1, C2, round-to-nearest magic 1.5 2^p, turns below which the magic rounding holds).
#: C1 has few significant bits (float 8: 6.28125; double 33: fdlibm's 4 pio2_1), so k C1 is exact
#: for |k| < 2^16 (float) / 2^20 (double) turns; C2 = 2 pi - C1 rounded.
_TRIG_REDUCTION = {
    "float": ("0.159154943f", "6.28125f", "1.93530718e-3f", "12582912.0f", "4194304.0f"),
    "double": ("0.15915494309189535", "6.28318530693650246", "2.4308402026024769e-10", "6755399441055744.0",
               "2251799813685248.0"),
}
_TRIG_CALL = re.compile(r"=(sinf?|cosf?)\((a\d+)\);")
_TRIG_HELPER = """
/* The argument of sin/cos reduced to about [-pi, pi] (fnnsmc-cg, issue 24: the execution time of
 * libm's sin/cos must not depend on the joint angle): x - k 2 pi, k the nearest integer to
 * x / (2 pi) by the magic-number rounding, 2 pi split in two constants (Cody-Waite) so that k C1
 * is exact while k is small (float: |x| < 4e5 rad; double: |x| < 6e6 rad).  |x| <= pi gives
 * k = 0 and x itself, bit for bit.  Beyond MAGIC/3 turns (float 2.6e7 rad, where the ulp of x
 * exceeds 2 rad and its angle carries no information) the result is x * 0 (0, or NaN for a NaN or
 * an inf): bounded time, NaN kept.  Only the trig arguments are reduced; the linear terms of the
 * step (the errors, eq. (17)'s C_R Lambda q) see the unwrapped angle. */
static casadi_real casadi_trig_arg(casadi_real x) {{
  casadi_real t = x * {inv};
  casadi_real k = (t + {magic}) - {magic};
  casadi_real r = (x - k * {c1}) - k * {c2};
  return (t < {lim} && t > -{lim}) ? r : x * {zero};
}}
"""


_EXP_CALL = re.compile(r"=expf\((a\d+)\);")
_EXP_HELPER = """
/* exp(x) in single precision without a libm call (fnnsmc-cg, issue 24: the memberships' 30
 * exponentials were a fifth of the UR5 step): x = k ln2 + r, |r| <= ln2/2 (k by the magic-number
 * rounding, ln2 in two constants), exp(r) by its Taylor polynomial of degree 7 (truncation below
 * 0.1 ulp), times 2^k built in the exponent field.  Within 2 ulp of expf on (-87, 88); x <= -87
 * gives 0 (exp(-87) = 1.6e-38, the smallest normal float is 1.2e-38) and NaN stays NaN; x >= 88
 * calls expf (overflow to inf at 88.7).  Bounded time: no loop, no table. */
static casadi_real casadi_exp_r(casadi_real x) {
  union { casadi_real f; unsigned int u; } s;
  casadi_real k, r, p;
  if (!(x > -87.0f)) return x * 0.0f;
  if (!(x < 88.0f)) return expf(x);
  k = (x * 1.44269504f + 12582912.0f) - 12582912.0f;
  r = (x - k * 0.693145752f) - k * 1.42860677e-6f;
  p = 1.0f + r * (1.0f + r * (0.5f + r * (0.166666672f + r * (0.0416666679f + r * (0.00833333377f
      + r * (0.00138888892f + r * 0.000198412701f))))));
  s.u = (unsigned int)((int)k + 127) << 23;
  return p * s.f;
}
"""


def fast_exponentials(c_src: str) -> str:
    """``a=expf(b);`` of a float kernel's C as ``a=casadi_exp_r(b);`` (:data:`_EXP_HELPER`, defined
    after the ``casadi_int`` line); unchanged when it calls no ``expf``.

    Parameters
    ----------
    c_src : str
        A float kernel unit's C (after :func:`codegen.precision.to_single_precision`).

    Returns
    -------
    str
        The source calling the inline exponential.
    """
    if not _EXP_CALL.search(c_src):
        return c_src
    marker = re.search(r"#define casadi_int \w+\n", c_src)
    if marker is None:
        raise ConfigError("c_src: expected CasADi's '#define casadi_int' line before the kernels")
    c_src = c_src[:marker.end()] + _EXP_HELPER + c_src[marker.end():]
    return _EXP_CALL.sub(r"=casadi_exp_r(\1);", c_src)


def reduce_trig_arguments(c_src: str, precision: str) -> str:
    """``a=sin(b);``/``a=cos(b);`` (or ``sinf``/``cosf``) of CasADi's C as ``sin(casadi_trig_arg(b))``,
    with the reduction defined after the ``casadi_int`` line (:data:`_TRIG_REDUCTION`).

    Parameters
    ----------
    c_src : str
        A kernel unit's C, after :func:`codegen.precision.to_single_precision` for float.
    precision : {"double", "float"}
        The constants' precision.

    Returns
    -------
    str
        The source with every sin/cos argument reduced (unchanged when it calls neither).
    """
    check_choice("precision", precision, PRECISIONS, ConfigError)
    if not _TRIG_CALL.search(c_src):
        return c_src
    inv, c1, c2, magic, lim = _TRIG_REDUCTION[precision]
    helper = _TRIG_HELPER.format(inv=inv, c1=c1, c2=c2, magic=magic, lim=lim,
                                 zero="0.0f" if precision == "float" else "0.0")
    marker = re.search(r"#define casadi_int \w+\n", c_src)
    if marker is None:
        raise ConfigError("c_src: expected CasADi's '#define casadi_int' line before the kernels")
    c_src = c_src[:marker.end()] + helper + c_src[marker.end():]
    return _TRIG_CALL.sub(r"=\1(casadi_trig_arg(\2));", c_src)


def kernel_unit(functions, name: str, precision: str, *, reduce_trig: bool = False) -> dict[str, str]:
    """CasADi's C of ``functions`` as ``<name>.c``/``<name>.h``, made fit for an embedded build.

    CasADi's code is changed in these ways only (tested by the round trip of every bundle: the C
    closed loop equals the Python simulation):

    * the header has an include guard and ``#error`` before C99 and under ``-ffast-math``, and
      declares the types ``<name>_real`` and ``<name>_int`` instead of the global macros
      ``casadi_real``/``casadi_int`` (the ``.c`` maps those to its own types after including its
      header, so nothing leaks to the includer);
    * CasADi's helpers are ``static`` (``static_aux``), no DLL export macro (``with_export``);
    * the per-access null checks ``arg[i] ? arg[i][k] : 0`` and ``if (res[i]!=0) res[i][k]=...`` are
      removed: the wrapper (``<ctrl>.c``, ``main.c``) passes a valid pointer for every input and
      output, which the header states as the kernel's contract;
    * CasADi's logic on reals (``a?b:c``, ``!a``, ``a&&b``, ``a||b`` with ``a`` a real) is written
      with explicit comparisons (``a!=0?b:c``, ``a==0``, ...): the same values (a NaN is true in
      both forms), and clean under clang's ``-Wfloat-conversion``; ``casadi_inf``/``casadi_nan``
      are cast to the real type (``-Wdouble-promotion``);
    * in float, a statement that stores a truth value (a comparison, CasADi's logic on reals) is
      written as the select ``(cond?(casadi_real)1:(casadi_real)0)``, the same 0 or 1: gcc folds a
      chain of those into integer logic, while ``(float)(a < b) != 0`` it cannot fold (int to float
      is not exact in general), which cost the paper float step 7 % (measured; in double the plain
      form folds and the select is 3 % slower, so double keeps it);
    * CasADi's ``casadi_fmax``/``casadi_fmin`` compute inline what C99's ``fmax``/``fmin`` do (a
      NaN argument gives the other; of two zeros either may be returned, as C99 allows), instead of
      calling libm, whose ``fmax`` is a function call on x86-64 and on the Cortex-M4 (measured: the
      paper kernel 11 % faster on the host);
    * with ``reduce_trig=True`` (the controller's unit) every ``sin``/``cos`` argument is reduced
      to about ``[-pi, pi]`` first (:func:`reduce_trig_arguments`): libm's time no longer depends on
      the angle, and an argument within ``[-pi, pi]`` is passed unchanged, bit for bit;
    * unused kernel parameters are marked ``(void)`` (``-Wunused-parameter``), and
      ``precision="float"`` rewrites literals and math calls to single precision
      (:func:`codegen.precision.to_single_precision`).

    Parameters
    ----------
    functions : sequence of casadi.Function
        The Functions of the unit, emitted in this order.
    name : str
        Stem of the two files; a C identifier.
    precision : {"double", "float"}
        ``casadi_real``.
    reduce_trig : bool
        Reduce every ``sin``/``cos`` argument first (:func:`reduce_trig_arguments`), and in float
        compute ``expf`` inline (:func:`fast_exponentials`); default False (the sim kernels).

    Returns
    -------
    dict of str to str
        ``{"<name>.c": ..., "<name>.h": ...}``, deterministic.

    Raises
    ------
    ConfigError
        Bad name or precision; CasADi's output not in the expected form.
    """
    check_c_name("name", name, ConfigError)
    check_choice("precision", precision, PRECISIONS, ConfigError)
    cg = ca.CodeGenerator(name, dict(_CODEGEN_OPTIONS, casadi_real=precision, casadi_int="int"))
    for f in functions:
        cg.add(f)
    with tempfile.TemporaryDirectory(prefix="fnnsmc-cg-kernel-") as tmp:
        cg.generate(tmp + os.sep)
        c_src = Path(tmp, name + ".c").read_text()
        h_src = Path(tmp, name + ".h").read_text()
    real_t, int_t = f"{name}_real", f"{name}_int"
    if not _REAL_BLOCK.search(c_src) or not _REAL_BLOCK.search(h_src):
        raise ConfigError(f"{name}: CasADi's generated code has no casadi_real/casadi_int block (CasADi "
                          f"{ca.__version__}; expected 3.8)")
    c_src = _REAL_BLOCK.sub(f'#include "{name}.h"\n\n#define casadi_real {real_t}\n#define casadi_int {int_t}\n',
                            c_src, count=1)
    c_src = _ARG_GUARD.sub(r"arg[\1][\2]", c_src)
    c_src = _RES_GUARD.sub(r"\2", c_src)
    for pattern, repl in _BOOL_OPS:
        c_src = pattern.sub(repl, c_src)
    if precision == "float":  # truth values as selects: gcc folds them, not (float)(int) != 0
        c_src = _TRUTH_STMT.sub(r"\1(\2?(casadi_real)1:(casadi_real)0);", c_src)
    # fmax/fmin inline with C99's meaning (a NaN argument gives the other one): libm's are calls
    c_src = c_src.replace("  return fmax(x, y);", "  return (x > y || isnan(y)) ? x : y;")
    c_src = c_src.replace("  return fmin(x, y);", "  return (x < y || isnan(y)) ? x : y;")
    # INFINITY and NAN are float constants: cast, so a double kernel is clean under -Wdouble-promotion
    c_src = re.sub(r"(#define casadi_(?:inf|nan)) (INFINITY|NAN)\b", r"\1 ((casadi_real)\2)", c_src)
    c_src = _UNUSED_SIG.sub(r"\1\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;", c_src)
    c_src = _RELEASE_SIG.sub(r"\1\n  (void)mem;", c_src)
    guard = name.upper() + "_H"
    h_src = _REAL_BLOCK.sub(f"typedef {precision} {real_t};\ntypedef int {int_t};\n", h_src, count=1)
    h_src = re.sub(r"\bcasadi_real\b", real_t, h_src)
    h_src = re.sub(r"\bcasadi_int\b", int_t, h_src)
    banner_end = h_src.index("*/\n") + 3
    h_src = (h_src[:banner_end] + f"#ifndef {guard}\n#define {guard}\n\n" + c_guards(f"{name}.h")
             + "\n/* Contract: every arg[i] and res[i] of a call is a valid pointer (no null checks inside). */\n"
             + h_src[banner_end:].rstrip("\n") + f"\n\n#endif /* {guard} */\n")
    if precision == "float":
        c_src, h_src = to_single_precision(c_src), to_single_precision(h_src)
    if reduce_trig:
        c_src = reduce_trig_arguments(c_src, precision)
        if precision == "float":
            c_src = fast_exponentials(c_src)
    return {f"{name}.c": c_src, f"{name}.h": h_src}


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


#: Meaning and unit of a state group, by its name (the part of a state name before ``[``).
STATE_MEANINGS = {
    "sigma": ("sigma = integral of the sliding variable s dt, the P term of eq. (17)", "rad"),
    "W": ("FNN output weights W[i,k] of joint i, rule k, eqs. (8), (22)", "N m"),
    "delta": ("membership centres delta[i,j] of FNN input i, membership j, eqs. (6), (22)",
              FNN_INPUT_UNIT),
    "rho": ("membership widths rho[i,j] of FNN input i, membership j, eqs. (6), (22)", FNN_INPUT_UNIT),
    "int_e": ("integral of the tracking error e = q_des - q", "rad s"),
    "tau_prev": ("torque of the previous sample (the rate limit's memory)", "N m"),
    "z": ("derivative filter state of s, sdot_hat = (s - z) / T_f", "rad/s"),
    "z_init": ("1 once the filter z has been set to s at the first sample, else 0", "1"),
    "theta": ("fuzzy consequents theta[i,l] of joint i, rule l", "N m"),
    **ESTIMATOR_STATE_MEANINGS,         # a controller behind a velocity estimator (symbolic.control.estimator)
}

#: Units of the FNN inputs by name (``controller.params["inputs"]``).
_INPUT_UNITS = {"s": "rad/s", "e": "rad", "edot": "rad/s", "q": "rad", "qdot": "rad/s"}

def _group_meaning(table: Mapping[str, tuple], group: str, input_unit: str) -> tuple[str, str]:
    meaning, unit = table.get(group, ("", ""))
    return meaning, unit.replace(FNN_INPUT_UNIT, input_unit)


def _input_unit(controller: Controller) -> str:
    inputs = tuple(controller.params.get("inputs", ()) or ())
    units = sorted({_INPUT_UNITS.get(str(i), "?") for i in inputs})
    return units[0] if len(units) == 1 else FNN_INPUT_UNIT


def _check_meanings(controller: Controller) -> None:
    """Every parameter group has the meaning and unit its builder declared (``param_meanings``)."""
    meanings = getattr(controller, "param_meanings", None)
    if not isinstance(meanings, Mapping):
        raise ConfigError(f"controller.param_meanings: expected a mapping of parameter group to (meaning, unit), "
                          f"got {type(meanings).__name__}")
    missing = controller.missing_meanings()
    if missing:
        raise ConfigError(f"controller.param_meanings: the parameter{'s' if len(missing) > 1 else ''} "
                          f"{', '.join(missing)} of {controller.name!r} (kind {controller.kind}) "
                          f"{'have' if len(missing) > 1 else 'has'} no meaning and unit for the C header; declare "
                          "them where the parameter is declared, ParamBuilder.add(..., meaning=(text, unit)) "
                          "(symbolic.control.controller.UNDOCUMENTED for an explicit none)")
    for g in controller.param_groups():
        check_meaning(f"controller.param_meanings[{g!r}]", meanings[g])


def _state_layout(controller: Controller) -> tuple[str, str]:
    ctrl, names = controller.name, controller.state_names
    CTRL = ctrl.upper()
    unit_in = _input_unit(controller)
    rows, defines, seen = [], [], set()
    for g, a, b in _groups(names):
        span = f"{a}" if a == b else f"{a}..{b}"
        first_last = names[a] if a == b else f"{names[a]} .. {names[b]}"
        meaning, unit = _group_meaning(STATE_MEANINGS, g, unit_in)
        rows.append(f" *   x[{span}]  {first_last}" + (f": {meaning} [{unit}]" if meaning else ""))
        macro = _macro(g)
        if macro in seen:  # a group name that recurs later: number the later runs
            macro = f"{macro}_AT_{a}"
        seen.add(macro)
        defines.append(f"#define {CTRL}_STATE_{macro} {a}")
        defines.append(f"#define {CTRL}_STATE_{macro}_LEN {b - a + 1}")
    if any("," in nm for nm in names):
        rows.append(" *   Two indices [i,j] are stored row-major: x[first + i * columns + j].")
    return "\n".join(rows), "\n".join(defines)


def _rule_doc(controller: Controller) -> str:
    """The rule -> membership map of an FNN controller as a C comment ('' without an FNN)."""
    prm = controller.params
    if not {"m", "structure", "delta0"} <= set(prm):
        return ""
    from symbolic.control.fnn import FNNConfig
    cfg = FNNConfig(n_in=len(prm["delta0"]), n_out=controller.n, m=int(prm["m"]), structure=str(prm["structure"]),
                    rule_weights=prm.get("rule_weights"))
    inputs = tuple(prm.get("inputs", ()) or ())
    per_input = len(inputs) and cfg.n_in % len(inputs) == 0
    labels = [f"{inputs[i // controller.n]}[{i % controller.n}]" if per_input else f"x[{i}]" for i in range(cfg.n_in)]
    lines = [f"/* FNN rules ({cfg.structure!r}, {cfg.N} rules, {cfg.n_in} inputs x {cfg.m} memberships): rule k uses "
             f"membership j_i of input i,", " * mu[i, j] = exp(-(x_i - delta[i,j])^2 / rho[i,j]^2) of eq. (6); inputs "
             + ", ".join(f"{i} = {lab}" for i, lab in enumerate(labels)) + "."]
    cells = [f"{k}: (" + ", ".join("-" if j is None else str(j) for j in idx) + ")"
             for k, idx in enumerate(cfg.rule_indices)]
    for i in range(0, len(cells), 8):
        lines.append(" *   " + "  ".join(cells[i:i + 8]))
    return "\n".join(lines) + " */\n"


def _field_name(group: str, used: set) -> str:
    name = re.sub(r"[^0-9A-Za-z_]+", "_", group).strip("_") or "p"
    if name[0].isdigit():
        name = "p_" + name
    base, k = name, 1
    while name in used:
        name, k = f"{base}_{k}", k + 1
    used.add(name)
    return name


def _range_text(lo: float, hi: float, lo_open: bool, inf_ok: bool, lit) -> str:
    """``(0, inf)``, ``[0, 1]``, ``[0, inf]`` (inf valid: an "off" default)."""
    left = "(-inf" if not np.isfinite(lo) else ("(" if lo_open else "[") + lit(lo).rstrip("f")
    right = ("inf]" if inf_ok else "inf)") if not np.isfinite(hi) else lit(hi).rstrip("f") + "]"
    return f"{left}, {right}"


def _param_finite(controller: Controller) -> list[bool]:
    """Per parameter: must it be finite (``param_finite``; without it: where the default is finite)."""
    fin = np.asarray(getattr(controller, "param_finite", ()), dtype=bool)
    if fin.shape != (len(controller.param_names),):
        fin = np.isfinite(np.asarray(controller.p0, dtype=float))
    return [bool(f) for f in fin]


def _param_order(controller: Controller) -> list[tuple[int, int, bool]]:
    """The cross-entry constraints ``(i, j, strict)`` of ``param_order``: ``p[i] < p[j]`` or ``<=``."""
    return [(int(i), int(j), bool(st)) for i, j, st in getattr(controller, "param_order", ())]


#: Shortest run of must-be-finite parameters checked by one ``all_finite`` (:func:`_param_layout`).
_FINITE_RUN = 8


def _param_layout(controller: Controller, lit) -> dict[str, str]:
    """The ``<ctrl>_params`` struct: fields, defaults, the copy into the kernel's vector and its check."""
    names = controller.param_names
    p0 = np.asarray(controller.p0, dtype=float)
    lo, hi = np.asarray(controller.param_lo, dtype=float), np.asarray(controller.param_hi, dtype=float)
    lo_open = np.asarray(controller.param_lo_open, dtype=bool)
    meanings = controller.param_meanings
    unit_in = _input_unit(controller)
    huge = "HUGE_VALF" if lit(1.0).endswith("f") else "HUGE_VAL"

    def value(v: float) -> str:
        return lit(v) if np.isfinite(v) else ("-" if v < 0 else "") + huge

    finite = _param_finite(controller)
    fields, access, used = [], [None] * len(names), set()
    for g, a, b in _groups(names):
        run = list(names[a:b + 1])
        if a == b and run[0] == g:
            f = _field_name(g, used)
            decl, entries = f"{f};", [(a, f)]
        elif run == [f"{g}[{j}]" for j in range(b - a + 1)]:
            f = _field_name(g, used)
            decl, entries = f"{f}[{b - a + 1}];", [(a + j, f"{f}[{j}]") for j in range(b - a + 1)]
        else:
            entries = [(a + j, _field_name(nm, used)) for j, nm in enumerate(run)]
            decl = ", ".join(e for _, e in entries) + ";"
        for i, acc in entries:
            access[i] = acc
        meaning, unit = _group_meaning(meanings, g, unit_in)
        rng = sorted({_range_text(lo[i], hi[i], bool(lo_open[i]), not finite[i], lit)
                      for i in range(a, b + 1)})
        default = ", ".join(value(v) for v in p0[a:b + 1]).replace(huge, "inf")
        doc = f"{meaning} [{unit}]; " if meaning else ""
        span = run[0] if a == b else f"{run[0]} .. {run[-1]}"
        fields.append(f"    {controller.name}_real {decl}  /* {span}: "
                      f"{doc}valid {' / '.join(rng)}; default {default} */")
    finite = _param_finite(controller)
    twins = []
    for i, j, strict in _param_order(controller):
        op = "<" if strict else "<="
        twins.append(f"    ok &= v[{i}] {op} v[{j}];  /* {names[i]} {op} {names[j]} */")

    def rows(values) -> str:
        return ",\n".join("    " + ", ".join(values[i:i + 6]) for i in range(0, len(values), 6))

    # Branch-free straight-line check in four accumulators: each entry against its own constant
    # bounds, NaN failing every comparison.  An entry that must be finite: in a run of at least
    # _FINITE_RUN such entries, by one all_finite of the run (x * 0 summed: measured cheaper than
    # two comparisons each for the paper FNN-SMC's 22, dearer for PID's 7), else its infinite
    # bounds replaced by the largest finite real (so +-inf fails).  An entry with neither a bound
    # nor the finiteness rule is tested for NaN alone.
    big = lit(float(np.finfo(np.float32 if huge == "HUGE_VALF" else np.float64).max))
    runs = [(a, b) for a, b in _runs([i for i in range(len(names)) if finite[i]]) if b - a >= _FINITE_RUN]
    in_run = {i for a, b in runs for i in range(a, b)}
    checks = [f"    ok{k % 4} &= all_finite(v + {a}, {b - a});  /* {names[a]} .. {names[b - 1]} finite */"
              for k, (a, b) in enumerate(runs)]
    for i in range(len(names)):
        fin = finite[i] and i not in in_run
        low = lit(lo[i]) if np.isfinite(lo[i]) else ("-" + big if fin else None)
        high = lit(hi[i]) if np.isfinite(hi[i]) else (big if fin else None)
        conds = ([f"(v[{i}] {'>' if lo_open[i] and np.isfinite(lo[i]) else '>='} {low})"] if low else []) \
            + ([f"(v[{i}] <= {high})"] if high else [])
        if not conds and not finite[i]:
            conds = [f"(v[{i}] == v[{i}])"]
        if conds:
            checks.append(f"    ok{i % 4} &= {' & '.join(conds)};  /* {names[i]} */")
    tables = "\n".join(checks)
    init = []
    for g, a, b in _groups(names):
        vals = [value(v) for v in p0[a:b + 1]]
        init.append("{" + ", ".join(vals) + "}" if "[" in access[a] and access[a].endswith("[0]")
                    and len({acc.split("[")[0] for acc in access[a:b + 1]}) == 1 else ", ".join(vals))
    init_text = "{\n" + ",\n".join("    " + x for x in init) + "\n}"
    example = access[0] + " = " + value(p0[0]).replace(huge, "inf")
    return dict(param_fields="\n".join(fields), param_tables=tables, param_twins="\n".join(twins),
                param_init=init_text, example_param=example + ";", access=tuple(access))


def _log_layout(ctrl: str, names: Sequence[str]) -> tuple[str, str]:
    CTRL = ctrl.upper()
    macros = [_macro(nm) for nm in names]
    if len(set(macros)) != len(macros):
        macros = [f"{m}_{i}" for i, m in enumerate(macros)]
    rows = [f" *   log[{i}]  {nm}" for i, nm in enumerate(names)]
    defines = [f"#define {CTRL}_LOG_{m} {i}" for i, m in enumerate(macros)]
    return "\n".join(rows), "\n".join(defines)


def _c_string(text: str) -> str:
    return escape.c_string(text)


#: The bundle's folders (issue 24, item 6): the controller's sources alone in ``controller/``
#: (what firmware needs), each harness in its own; the Makefiles, ``verification.json`` and files
#: not named here at the top.
BUNDLE_FOLDERS = {"controller": "the controller's API and kernel: <ctrl>.h, <ctrl>.c, <ctrl>_kernel.h/.c",
                  "sim": "the C-only closed loop: main.c and the plant's and scenario's sim_kernels.c/.h",
                  "bench": "host timing (bench.c) and the Cortex-M4F footprint stub (arm_stub.c)",
                  "fuzz": "the libFuzzer harness fuzz.c",
                  "pil": "processor-in-the-loop sources (pil_*.c/.h/.ld; pil.mk stays at the top)"}


def bundle_folder(name: str, controller: str) -> str:
    """The folder of the bundle file ``name`` (a base name) of the controller ``controller``.

    Parameters
    ----------
    name : str
        A file name without folder (``"main.c"``, ``"paper_fnnsmc.h"``).
    controller : str
        The controller's name (its files' prefix).

    Returns
    -------
    str
        A key of :data:`BUNDLE_FOLDERS`, or ``""`` for the top (``Makefile``, ``pil.mk``,
        ``verification.json`` and any other file).
    """
    if name in (f"{controller}.h", f"{controller}.c", f"{controller}_kernel.h", f"{controller}_kernel.c"):
        return "controller"
    if name in ("main.c", "sim_kernels.c", "sim_kernels.h"):
        return "sim"
    if name in ("bench.c", "arm_stub.c"):
        return "bench"
    if name == "fuzz.c":
        return "fuzz"
    if name.startswith("pil_"):
        return "pil"
    return ""


def bundle_path(name: str, controller: str) -> str:
    """``folder/name`` of the bundle file ``name`` (:func:`bundle_folder`; ``name`` itself at the top).

    Parameters
    ----------
    name : str
        A file name without folder.
    controller : str
        The controller's name.

    Returns
    -------
    str
        The file's path relative to the bundle directory.
    """
    folder = bundle_folder(name, controller)
    return f"{folder}/{name}" if folder else name


class BundleFiles(Mapping):
    """A bundle's files: relative path -> text, in the order written; a file may also be looked up by
    its base name when that is unique (``files["main.c"]`` is ``files["sim/main.c"]``).

    Parameters
    ----------
    files : mapping of str to str
        Relative path -> content.
    """

    def __init__(self, files: Mapping[str, str]):
        self._files = dict(files)
        names: dict[str, list[str]] = {}
        for path in self._files:
            names.setdefault(Path(path).name, []).append(path)
        self._by_name = {k: v[0] for k, v in names.items() if len(v) == 1}

    def __getitem__(self, key: str) -> str:
        """The text of the file at path ``key``, or of the one file whose base name is ``key``.

        Parameters
        ----------
        key : str
            A relative path, or a unique base name.

        Returns
        -------
        str
            The file's content.

        Raises
        ------
        KeyError
            No such file (or an ambiguous base name).
        """
        if key in self._files:
            return self._files[key]
        return self._files[self._by_name[key]]

    def __iter__(self):
        """The relative paths, in the order written.

        Returns
        -------
        iterator of str
            The paths.
        """
        return iter(self._files)

    def __len__(self) -> int:
        """The number of files.

        Returns
        -------
        int
            How many files the bundle has.
        """
        return len(self._files)

    def path(self, key: str) -> str:
        """The relative path of the file ``key`` (a path or a unique base name).

        Parameters
        ----------
        key : str
            A relative path, or a unique base name.

        Returns
        -------
        str
            Its path relative to the bundle directory.

        Raises
        ------
        KeyError
            No such file.
        """
        return key if key in self._files else self._by_name[key]

    def __repr__(self) -> str:
        """``BundleFiles([...paths...])``.

        Returns
        -------
        str
            The paths.
        """
        return f"BundleFiles({list(self._files)!r})"


@dataclass(frozen=True)
class Bundle:
    """The files of one embedded bundle.

    Attributes
    ----------
    controller : str
        Controller name, the prefix of the API symbols.
    precision : {"double", "float"}
        ``casadi_real`` of the generated code.
    files : BundleFiles
        Relative path (``controller/<ctrl>.h``, ``sim/main.c``, ``Makefile``: :data:`BUNDLE_FOLDERS`)
        -> content, in the order written; a plain mapping given is wrapped (a unique base name
        looks a file up too).
    """

    controller: str
    precision: str
    files: Mapping[str, str]

    def __post_init__(self):
        if not isinstance(self.files, BundleFiles):
            object.__setattr__(self, "files", BundleFiles(self.files))

    @property
    def controller_files(self) -> tuple:
        """The names of the files firmware needs: ``<ctrl>.h``, ``<ctrl>.c``, ``<ctrl>_kernel.c``/``.h``
        (the simulation, PIL, fuzz and bench harnesses are the rest), base names as in ``controller/``.

        Returns
        -------
        tuple of str
            The base names present in the bundle.
        """
        ctrl = self.controller
        return tuple(nm for nm in (f"{ctrl}.h", f"{ctrl}.c", f"{ctrl}_kernel.h", f"{ctrl}_kernel.c") if nm in self.files)

    def controller_only(self) -> "Bundle":
        """This bundle with the controller's files alone (:attr:`controller_files`), flat: what to drop
        into a firmware project (``Bundle.controller_only().write(dir)`` writes ``dir/<ctrl>.h`` ...).

        Returns
        -------
        Bundle
            The four files under their base names.
        """
        return Bundle(controller=self.controller, precision=self.precision,
                      files={nm: self.files[nm] for nm in self.controller_files})

    def write(self, out_dir) -> list[Path]:
        """Write the files into ``out_dir`` (created if needed), atomically; returns the paths written.

        Every file is first written into a temporary directory inside ``out_dir``, then renamed into
        place (the files it replaces are moved aside first).  When anything fails, the files already
        renamed are removed, the replaced ones put back, the temporary directory and an ``out_dir``
        this call created are removed: a failed write leaves no partial bundle of its own.

        Parameters
        ----------
        out_dir : str or path-like
            Target directory; created with its parents if missing.  Existing files of the same
            names are replaced (with ``\\n`` line endings); other files are left alone.  A file
            name may hold sub-directories (``paper/double/Makefile``), created as needed.

        Returns
        -------
        list of pathlib.Path
            The files written, in the order of :attr:`files`.

        Raises
        ------
        ConfigError
            ``out_dir`` exists and is not a directory, or it cannot be created or written (the
            message names it and the reason).
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise ConfigError(f"out: expected a directory, got the file {str(out)!r}")
        outputs.output_dir(out, "out", create=False)      # a symlinked output directory is refused
        for name in self.files:
            if Path(name).is_absolute() or ".." in Path(name).parts or not Path(name).parts:
                raise ConfigError(f"files: expected relative file names inside the bundle, got {name!r}")
            outputs.check_tree(out, name, "out")            # so is a planted link on the way
        created = [p for p in (out, *out.parents) if not p.exists()]
        moved: list[tuple[Path, Path | None]] = []  # (target, its previous version in the backup or None)
        tmp = None
        try:
            out.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=".fnnsmc-cg-bundle-", dir=out))
            (tmp / "new").mkdir()
            (tmp / "old").mkdir()
            for name, text in self.files.items():
                (tmp / "new" / name).parent.mkdir(parents=True, exist_ok=True)
                (tmp / "new" / name).write_text(text, newline="\n")
            for name in self.files:
                target = out / name
                sub = [p for p in target.parents if p != out and out in p.parents and not p.exists()]
                outputs.output_subdir(out, Path(name).parent, "out")     # never through a link
                created[:0] = sub  # removed (innermost first) on failure
                backup = None
                if target.exists():
                    backup = tmp / "old" / name
                    backup.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(target, backup)
                moved.append((target, backup))
                os.replace(tmp / "new" / name, target)
        except BaseException as exc:
            for target, backup in reversed(moved):
                try:
                    if target.exists():
                        target.unlink()
                    if backup is not None:
                        os.replace(backup, target)
                except OSError:
                    pass
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            for p in created:  # innermost first: only the directories this call made
                try:
                    p.rmdir()
                except OSError:
                    break
            if isinstance(exc, OSError):
                raise ConfigError(f"out: cannot write the bundle to {str(out)!r}: "
                                  f"{exc.strerror or exc}") from exc
            raise
        shutil.rmtree(tmp, ignore_errors=True)
        return [out / name for name in self.files]


def _check_time_function(name: str, f, n_out: int, n: int) -> None:
    if not isinstance(f, ca.Function):
        raise ConfigError(f"{name}: expected a casadi.Function (t) -> ..., got {type(f).__name__}")
    if f.n_in() != 1 or f.size_in(0) != (1, 1) or f.n_out() != n_out \
            or any(f.size_out(i) != (n, 1) for i in range(n_out)):
        raise ConfigError(f"{name}: expected (t) -> {n_out} output(s) of shape ({n}, 1), got {f}")


def _zero_extra(array: str, size: int, used: int, indent: int) -> str:
    """C lines that null the work pointers a call does not use (none for CasADi's SX kernels)."""
    if size <= used:
        return ""
    pad = " " * indent
    return f"{pad}{{\n{pad}    int j;\n{pad}    for (j = {used}; j < {size}; ++j) {{\n{pad}        {array}[j] = 0;\n" \
           f"{pad}    }}\n{pad}}}\n"


def _state_slots_not_checked(controller: Controller, check_fn) -> list[int]:
    """The state slots whose NaN/+inf/-inf the state range check does not reject on its own.

    Measured at generation: each slot alone set to NaN, +inf and -inf in the initial state (which
    must pass the check) with the default parameters.  The wrapper checks the finiteness of these
    slots explicitly and leaves the others to the range check (a failed check then tells
    ``ERR_INPUT`` from ``ERR_STATE`` by a full finiteness test, on the error path only).
    """
    every = list(range(controller.n_state))
    if check_fn is None:
        return every
    x0 = np.asarray(controller.x0, dtype=float)
    p0 = np.asarray(controller.p0, dtype=float)
    if float(check_fn(x0, p0)) != 1.0:
        return every
    out = []
    for i in every:
        for bad in (np.nan, np.inf, -np.inf):
            x = x0.copy()
            x[i] = bad
            if float(check_fn(x, p0)) != 0.0:
                out.append(i)
                break
    return out


def _runs(indices: Sequence[int]) -> list[tuple[int, int]]:
    """[0, 1, 2, 5] -> [(0, 3), (5, 6)]: half-open runs of consecutive indices."""
    runs: list[list[int]] = []
    for i in indices:
        if runs and runs[-1][1] == i:
            runs[-1][1] = i + 1
        else:
            runs.append([i, i + 1])
    return [(a, b) for a, b in runs]


_KERNEL_FAILED_C = """/* The status of a step whose kernel reported an error: what the separate state range check
 * {f} says first (as when it ran before the kernel), else {C}_ERR_KERNEL.
 * Only on this error path; the step's own kernel computes the same check as its output ok. */
static {ctrl}_status kernel_failed(const {ctrl}_params *params, const {ctrl}_real *pv, const {ctrl}_state *state,
                                   {ctrl}_out *out)
{{
    const kreal *carg[SZ1({f}_SZ_ARG)];
    kreal *cres[SZ1({f}_SZ_RES)];
    kint ciw[SZ1({f}_SZ_IW)];
    kreal cw[SZ1({f}_SZ_W)];
    kreal ok = 0;
{zero}    fail(params, state, out);
    carg[0] = state->x;
    carg[1] = pv;
    cres[0] = &ok;
    if ({f}(carg, cres, ciw, cw, 0) != 0 || ok != 0) {{
        return {C}_ERR_KERNEL;
    }}
    return all_finite(state->x, {C}_N_STATE) ? {C}_ERR_STATE : {C}_ERR_INPUT;
}}
"""

_OK_CHECK_C = """    if (!(ok != 0)) {{
        fail(params, state, out);
        return all_finite(state->x, {C}_N_STATE) ? {C}_ERR_STATE : {C}_ERR_INPUT;
    }}
"""


def _state_check_c(check_fn, kernel: ca.Function, ctrl: str, CTRL: str) -> dict[str, str]:
    """The wrapper's parts for the state range check: the kernel's output ``ok`` (the kernel of
    :func:`_kernel_with_check`), its test, and the error path of a failing kernel.

    CasADi's code of an SX Function always returns 0, so its kernel cannot fail and that path is
    ``ERR_KERNEL`` alone; any other kernel's failure first runs the separate check, so the status
    is the one of the check-before-kernel order (``ERR_STATE``/``ERR_INPUT`` for a bad state).
    """
    direct = "        fail(params, state, out);\n        return {C}_ERR_KERNEL;".format(C=CTRL)
    if check_fn is None:
        return dict(ok_decl="", ok_res="    /* this controller has no state range check */\n", ok_check="",
                    kernel_failed_fn="", kernel_failed=direct)
    if kernel.is_a("SXFunction"):
        return dict(ok_decl="    kreal ok = 0;  /* the state range check: the kernel's output ok */\n",
                    ok_res="    res[3] = &ok;\n", ok_check=_OK_CHECK_C.format(C=CTRL), kernel_failed_fn="",
                    kernel_failed="        /* not reached: CasADi's code of an SX Function returns 0 */\n" + direct)
    zero = _zero_extra("carg", check_fn.sz_arg(), 2, 4) + _zero_extra("cres", check_fn.sz_res(), 1, 4)
    return dict(ok_decl="    kreal ok = 0;  /* the state range check: the kernel's output ok */\n",
                ok_res="    res[3] = &ok;\n", ok_check=_OK_CHECK_C.format(C=CTRL),
                kernel_failed_fn="\n" + _KERNEL_FAILED_C.format(f=check_fn.name(), C=CTRL, ctrl=ctrl, zero=zero),
                kernel_failed="        return kernel_failed(params, pv, state, out);")


_PROJECT_C = """
/* *state moved onto the state bounds of the parameter vector pv ({f}): 1 on success (the
 * projected state finite{checked}), *state then overwritten; 0 and *state unchanged otherwise. */
static int project_state(const {ctrl}_real *pv, {ctrl}_state *state)
{{
    const kreal *parg[SZ1({f}_SZ_ARG)];
    kreal *pres[SZ1({f}_SZ_RES)];
    kint piw[SZ1({f}_SZ_IW)];
    kreal pw[SZ1({f}_SZ_W)];
    {ctrl}_real x[{C}_N_STATE];
{zero}    parg[0] = state->x;
    parg[1] = pv;
    pres[0] = x;
    if ({f}(parg, pres, piw, pw, 0) != 0 || !all_finite(x, {C}_N_STATE)) {{
        return 0;
    }}
{check}    commit(state->x, x);
    return 1;
}}
"""

_PROJECT_CHECK_C = """    {{
        const kreal *carg[SZ1({g}_SZ_ARG)];
        kreal *cres[SZ1({g}_SZ_RES)];
        kint ciw[SZ1({g}_SZ_IW)];
        kreal cw[SZ1({g}_SZ_W)];
        kreal ok = 0;
{zero}        carg[0] = x;
        carg[1] = pv;
        cres[0] = &ok;
        if ({g}(carg, cres, ciw, cw, 0) != 0 || !(ok != 0)) {{
            return 0;
        }}
    }}
"""

_NO_PROJECT_C = """
/* This controller's state has no bounds that depend on the parameters: nothing to project. */
static int project_state(const {ctrl}_real *pv, {ctrl}_state *state)
{{
    (void)pv;
    return all_finite(state->x, {C}_N_STATE);
}}
"""


def _project_c(project_fn, check_fn, ctrl: str, CTRL: str) -> str:
    """The wrapper's ``project_state``: the generated projection, then the state check on its result
    (so ``<ctrl>_params_apply`` returning OK means the next step cannot fail on the state's range)."""
    if project_fn is None:
        return _NO_PROJECT_C.format(ctrl=ctrl, C=CTRL)
    check = ""
    if check_fn is not None:
        zero = _zero_extra("carg", check_fn.sz_arg(), 2, 8) + _zero_extra("cres", check_fn.sz_res(), 1, 8)
        check = _PROJECT_CHECK_C.format(g=check_fn.name(), zero=zero)
    zero = _zero_extra("parg", project_fn.sz_arg(), 2, 4) + _zero_extra("pres", project_fn.sz_res(), 1, 4)
    return _PROJECT_C.format(f=project_fn.name(), ctrl=ctrl, C=CTRL, zero=zero, check=check,
                             checked=" and inside the range check" if check_fn is not None else "")


#: The fail-safe outputs (``<ctrl>_params.failsafe``): code, C name, what the step writes to tau.
FAILSAFE_MODES = ((0, "ZERO", "zero torque"),
                  (1, "HOLD", "the torque of the last OK sample"),
                  (2, "GRAVITY", "G_R(q of the last OK sample), saturated at tau_max"))


def gravity_function(controller: Controller) -> ca.Function | None:
    """``controller.gravity`` renamed ``<ctrl>_kernel_gravity`` (None when it has none).

    Parameters
    ----------
    controller : Controller
        The controller; ``gravity(q, params) -> tau`` when not None.

    Returns
    -------
    casadi.Function or None
        ``(q, params) -> tau``, the fail-safe output ``GRAVITY``.

    Raises
    ------
    ConfigError
        ``gravity`` does not map ``(q, params)`` of the controller's sizes to a torque.
    """
    f = getattr(controller, "gravity", None)
    if f is None:
        return None
    n, n_p = controller.n, len(controller.param_names)
    if not isinstance(f, ca.Function) or f.n_in() != 2 or f.n_out() != 1 or f.size_out(0) != (n, 1) \
            or f.size_in(0) != (n, 1) or f.numel_in(1) != n_p:
        raise ConfigError(f"controller.gravity: expected a casadi.Function (q ({n}, 1), params ({n_p}, 1)) -> "
                          f"tau ({n}, 1), got {f}")
    ins = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    return ca.Function(f"{controller.name}_kernel_gravity", ins, f.call(ins), ["q", "params"], ["tau"])


_GRAVITY_C = """
/* tau = the fail-safe GRAVITY torque ({f}) at state->q_good, with *params when valid, else with
 * the preset's parameters (an invalid set: its tau_max may be NaN); zero if it is not finite. */
static void gravity_torque(const {ctrl}_params *params, const {ctrl}_state *state, {ctrl}_real *tau)
{{
    const kreal *garg[SZ1({f}_SZ_ARG)];
    kreal *gres[SZ1({f}_SZ_RES)];
    kint giw[SZ1({f}_SZ_IW)];
    kreal gw[SZ1({f}_SZ_W)];
    {ctrl}_real pv[{C}_N_PARAMS];
    int i;
{zero}    if (!params_vector(params, pv)) {{
        (void)params_vector(&{ctrl}_p0, pv);
    }}
    garg[0] = state->q_good;
    garg[1] = pv;
    gres[0] = tau;
    if ({f}(garg, gres, giw, gw, 0) != 0 || !all_finite(tau, {C}_N)) {{
        for (i = 0; i < {C}_N; ++i) {{
            tau[i] = 0;
        }}
    }}
}}
"""


def _failsafe_c(controller: Controller, gravity_fn, ctrl: str, CTRL: str, lit) -> dict[str, str]:
    """The fail-safe output's parts: the parameter entry ``failsafe`` (C only, after the kernel's
    vector), its check, its default (GRAVITY with a nominal model, else ZERO), the wrapper's
    ``gravity_torque`` and the header's documentation."""
    modes = FAILSAFE_MODES if gravity_fn is not None else FAILSAFE_MODES[:2]
    # "last OK sample": the last sample whose step returned OK since init
    default = 2 if gravity_fn is not None else 0
    codes = ", ".join(f"{c} {nm}" for c, nm, _ in modes)
    field = f"    {ctrl}_real failsafe;  /* fail-safe output on any status but OK: {codes} (above); default {default} */"
    defines = "\n".join(f"#define {CTRL}_FAILSAFE_{nm} {c} /* {what} */" for c, nm, what in modes)
    check = " | ".join(f"(p->failsafe == ({ctrl}_real){c})" for c, _, _ in modes)
    if gravity_fn is None:
        grav_fn = ""
        grav_call = ""
    else:
        zero = _zero_extra("garg", gravity_fn.sz_arg(), 2, 4) + _zero_extra("gres", gravity_fn.sz_res(), 1, 4)
        grav_fn = _GRAVITY_C.format(f=gravity_fn.name(), ctrl=ctrl, C=CTRL, zero=zero)
        grav_call = (f"    }} else if (params->failsafe == ({ctrl}_real){CTRL}_FAILSAFE_GRAVITY) {{\n"
                     f"        gravity_torque(params, state, out->tau);\n")
    if gravity_fn is not None:
        why = ("GRAVITY: it holds the arm against gravity where it was last measured well\n"
               " * (ZERO drops an arm under gravity; HOLD keeps pushing with a dynamic torque, which under a\n"
               " * lasting fault accelerates the arm), it is bounded by tau_max, and it reads no input of the\n"
               " * failing sample.  Engage the brakes or stop on a lasting fault.")
    else:
        why = ("ZERO: this controller has no nominal model (no GRAVITY); HOLD keeps pushing\n"
               " * with the last torque, which under a lasting fault accelerates the arm.  Engage the brakes\n"
               " * or stop on a lasting fault.")
    table = "\n".join(f" *   {CTRL}_FAILSAFE_{nm:<8} {c}  {what}." for c, nm, what in modes)
    return dict(failsafe_table=table, failsafe_field=field, failsafe_defines=defines, failsafe_check=check, failsafe_default=lit(default),
                gravity_fn=grav_fn, gravity_call=grav_call, failsafe_why=why)


def _reads_t(kernel: ca.Function) -> bool:
    """Whether any output of the kernel depends on its input ``t`` (an MX kernel: assumed so)."""
    if not kernel.is_a("SXFunction"):
        return True
    ins = kernel.sx_in()
    t = ins[list(kernel.name_in()).index("t")]
    return any(ca.depends_on(o, t) for o in kernel.call(ins))


def _t_parts(uses_t: bool) -> dict[str, str]:
    """The wrapper's and the header's text for the input ``t``: checked only when the step reads it."""
    if uses_t:
        return dict(t_term="in->t * 0", t_checked=", and t", t_doc="",
                    t_note="")
    return dict(t_term="0", t_checked="; t is not read by this controller, so it is not checked",
                t_doc="; not read by this controller, not checked",
                t_note="\n * The law of this controller does not read in->t: it is not checked (a NaN there is not an error).")


def _check_param_fields(controller: Controller) -> None:
    k = len(controller.param_names)
    for field in ("p0", "param_lo", "param_hi", "param_lo_open"):
        if np.shape(getattr(controller, field)) != (k,):
            raise ConfigError(f"controller.{field}: expected shape ({k},) like param_names, "
                              f"got {np.shape(getattr(controller, field))}")
    if controller.step.numel_in(controller.step.n_in() - 1) != k:
        raise ConfigError(f"controller.step: expected a params input of {k} entries like param_names, got "
                          f"{controller.step.numel_in(controller.step.n_in() - 1)}")
    if np.isnan(np.asarray(controller.p0, dtype=float)).any():
        raise ConfigError("controller.p0: expected no NaN in the default parameters")


def _order_doc(controller: Controller) -> str:
    pairs = [f"{controller.param_names[i]} {'<' if st else '<='} {controller.param_names[j]}"
             for i, j, st in _param_order(controller)]
    return (":\n *                           " + ", ".join(pairs)) if pairs else " (none in this controller)"


def _state_check_doc(check_fn) -> str:
    if check_fn is None:
        return "this controller has no\n *                           range check, never returned"
    return (f"the state range check (the\n *                           kernel's output ok, the same as {check_fn.name()};\n"
            " *                           the controller's state_check: the projection bounds of the\n"
            " *                           adaptive laws, the integrator bounds) gave 0")


def _safety_doc(controller: Controller) -> str:
    groups = {nm.split("[", 1)[0] for nm in controller.param_names}
    parts = []
    if "tau_max" in groups:
        parts.append("per-joint torque saturation |tau_i| <= tau_max[i]")
    if "dtau_max" in groups:
        parts.append("rate limit |tau_i,k - tau_i,k-1| <= dtau_max[i] Ts")
    if "sigma_max" in groups or "int_e_max" in groups:
        parts.append("the integral state bounded (anti-windup)")
    if "e_max" in groups:
        parts.append("integration and adaptation paused on a sample where a joint saturates or\n"
                     " * |q_des_i - q_i| > e_max[i], so one glitched sample cannot wreck what was learned")
    if not parts:
        return "none in this controller (it has no tau_max parameter)."
    return ";\n * ".join(parts) + "."


def _eq17_doc(controller: Controller) -> str:
    if controller.params.get("compensation") != "paper":
        return ""
    return (" * Eq. (17) as printed: the nominal part F_R + G_R - M_R Lambda qdot - C_R Lambda q depends on\n"
            " * the absolute angle q, not only on the error: measure q in the model's frame (calibrated zero,\n"
            " * no wrapping); an offset in q changes the torque even at zero tracking error.  The kernel reduces\n"
            " * the arguments of sin/cos itself (to [-pi, pi], an angle within it bit for bit), so the step's\n"
            " * execution time does not depend on the angle; the linear terms see q as given.\n")


def bundle_sources(controller: Controller, plant: RobotModel, reference: ca.Function, disturbance: ca.Function,
                   *, q0, qdot0, duration: float, n_sub: int, precision: str = "double",
                   scenario: str = "nominal", origin: str = "", verification: str = "",
                   prefix: str | None = None, pil_record: Mapping | None = None) -> Bundle:
    """All files of the embedded bundle for one controller and one precision.

    Parameters
    ----------
    controller : Controller
        The controller, at most 32 joints; its step must have the standard signature (the seven
        inputs of ``STEP_INPUTS``, then ``params`` when it has run-time parameters ->
        ``STEP_OUTPUTS``), and ``p0``/``param_lo``/``param_hi``/``param_lo_open`` one entry per
        ``param_names`` entry.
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
    verification : str
        Text appended to the banner line (the checks that held and failed for exactly this
        controller and plant, e.g. ``fnnsmc_cg.loop_checks.banner_line``); empty: none.
    prefix : str, optional
        The C symbol prefix of the API and the file names (``<prefix>_step``, ``<prefix>.h``; a C
        identifier); None: ``controller.name``.
    pil_record : mapping, optional
        The PIL measurement record (:func:`codegen.measured.load_record`) whose entry for exactly this
        bundle's code (:func:`codegen.measured.record_key`) the header's execution-time clause
        states; None: the checked-in record.  No entry: the header says "not measured" and names
        the command.

    Returns
    -------
    Bundle
        The file names and contents (deterministic: regenerating gives identical text).

    Raises
    ------
    ConfigError
        Bad precision, shapes, names, durations or sub-step counts; more than 32 joints; parameter
        metadata that does not match ``param_names``; a parameter group without the meaning and
        unit its builder declares (``controller.param_meanings``, the message names it); a
        ``state_check`` of the wrong signature.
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
    if not isinstance(verification, str) or any(c in verification for c in ("\n", "\r", "*/", "/*")):
        raise ConfigError(f"verification: expected one line of text without comment delimiters, got {verification!r}")
    if prefix is not None:
        check_c_name("prefix", prefix, ConfigError)
        controller = _renamed(controller, prefix)

    ctrl = controller.name
    CTRL = ctrl.upper()
    if n > 32:
        raise ConfigError(f"controller: expected at most 32 joints (out.sat is a 32-bit mask), got {n}")
    built_in = not controller.has_params
    controller = _with_params(controller)
    _check_param_fields(controller)
    controller = firmware_controller(controller)
    _check_meanings(controller)
    check_fn = state_check_function(controller)
    project_fn = state_project_function(controller)
    gravity_fn = gravity_function(controller)
    kernel = _kernel_with_check(kernel_function(controller, params_input=True), check_fn)
    fwd = plant.forward
    lit = lambda v: c_literal(v, precision)  # noqa: E731

    files: dict[str, str] = {}
    kfiles = kernel_unit([kernel] + [f for f in (check_fn, project_fn, gravity_fn) if f is not None],
                         f"{ctrl}_kernel", precision, reduce_trig=True)
    sfiles = kernel_unit([fwd, reference, disturbance], "sim_kernels", precision)
    banner_text = bundle_banner(controller, precision, origin, bundle_digests(controller, kfiles, sfiles),
                                extra=[verification.rstrip(".")] if verification else ())
    banner = escape.c_comment(banner_text, "origin")      # user paths reach it: escaped (codegen.escape)

    state_table, state_defines = _state_layout(controller)
    log_table, log_defines = _log_layout(ctrl, controller.log_names)
    x0 = controller.x0
    x0_rows = [",\n".join("    " + ", ".join(lit(v) for v in x0[i:i + 4]) for i in range(0, len(x0), 4))]
    names = controller.param_names
    Ts0 = float(controller.p0[names.index("Ts")]) if "Ts" in names else controller.Ts
    uses_t = _reads_t(kernel)
    common = dict(banner=banner, ctrl=ctrl, CTRL=CTRL, GUARD=CTRL, real=precision, n=n,
                  n_state=controller.n_state, n_log=controller.n_log, n_params=len(names), Ts=lit(Ts0),
                  kernel=kernel.name(), scenario=scenario, duration=repr(duration))
    desc = f"discrete-time {controller.kind} controller step, {controller.n_state} states, {n} joints"
    if built_in:
        desc += ".\n * Its step has its gains built in: the one parameter, Ts, is range-checked but not used"
    params = _param_layout(controller, lit)
    failsafe = _failsafe_c(controller, gravity_fn, ctrl, CTRL, lit)
    params["param_init"] = params["param_init"][:-2] + f",\n    {failsafe['failsafe_default']}\n}}"
    files[f"{ctrl}.h"] = _render("controller.h.in", dict(
        common, description=desc, state_table=state_table, state_defines=state_defines, log_table=log_table,
        log_defines=log_defines, rule_doc=_rule_doc(controller), c_guards=c_guards(f"{ctrl}.h"),
        state_check_doc=_state_check_doc(check_fn), safety_doc=_safety_doc(controller),
        order_doc=_order_doc(controller),
        eq17_doc=_eq17_doc(controller), pil_doc=measured.PLACEHOLDER, **failsafe, **_t_parts(uses_t), **params))
    sat = [(i, j) for j, nm in enumerate(controller.log_names) for i in range(n) if nm == f"sat[{i}]"]
    sat_bits = ["    out->sat = 0;"] + [f"    out->sat |= (uint32_t)(out->log[{j}] != 0) << {i};" for i, j in sat]
    state_check = _state_check_c(check_fn, kernel, ctrl, CTRL)
    unchecked = _state_slots_not_checked(controller, check_fn)
    state_finite = "".join(f"\n          & all_finite(state->x + {a}, {b - a})" for a, b in _runs(unchecked))
    files[f"{ctrl}.c"] = _render("controller.c.in", dict(
        common, x0=x0_rows[0], state_finite=state_finite, sat_bits="\n".join(sat_bits), **state_check,
        project_fn=_project_c(project_fn, check_fn, ctrl, CTRL), **failsafe, **_t_parts(uses_t),
        arg_zero=_zero_extra("arg", kernel.sz_arg(), 8, 4) + _zero_extra("res", kernel.sz_res(), kernel.n_out(), 4),
        **params))
    files.update(kfiles)
    files.update(sfiles)
    h = controller.Ts / n_sub
    files["main.c"] = _render("main.c.in", dict(
        common, forward=fwd.name(), reference=reference.name(), disturbance=disturbance.name(), n_sub=n_sub,
        h=lit(h), h2=lit(h / 2), h6=lit(h / 6), q0=", ".join(lit(v) for v in q0),
        qdot0=", ".join(lit(v) for v in qdot0), csv_default="trajectory.csv",
        fmt="%.9g" if precision == "float" else "%.17g", sqrt="sqrtf" if precision == "float" else "sqrt",
        log_names=", ".join(_c_string(s) for s in controller.log_names)))
    pv_lines = [f"    pv[{i}] = p.{acc};" for i, acc in enumerate(params["access"])]
    files["bench.c"] = _render("bench.c.in", dict(common, bench_pv="\n".join(pv_lines)))
    if check_fn is None:
        fuzz_check = "    (void)p;\n    (void)st;\n    return 1;"
    else:
        cname = check_fn.name()
        fuzz_check = "\n".join(
            [f"    const {ctrl}_kernel_real *arg[{cname}_SZ_ARG > 2 ? {cname}_SZ_ARG : 2] = {{0}};",
             f"    {ctrl}_kernel_real *res[{cname}_SZ_RES > 1 ? {cname}_SZ_RES : 1] = {{0}};",
             f"    {ctrl}_kernel_int iw[{cname}_SZ_IW > 0 ? {cname}_SZ_IW : 1];",
             f"    {ctrl}_kernel_real w[{cname}_SZ_W > 0 ? {cname}_SZ_W : 1];",
             f"    real pv[{CTRL}_N_PARAMS], ok = 0;"]
            + [ln.replace("p.", "p->") for ln in pv_lines]
            + ["    arg[0] = st->x;", "    arg[1] = pv;", "    res[0] = &ok;",
               f"    return {cname}(arg, res, iw, w, 0) == 0 && ok != 0;"])
    set_param = "\n".join(f"        if (which == {i}) p.{acc} = v;" for i, acc in enumerate(params["access"])) \
        + f"\n        if (which == {len(params['access'])}) p.failsafe = v;"
    files["fuzz.c"] = _render("fuzz.c.in", dict(common, fuzz_state_check=fuzz_check, fuzz_set_param=set_param))
    files["arm_stub.c"] = _render("arm_stub.c.in", common)
    files["Makefile"] = _render("Makefile.in", dict(common, banner=escape.makefile_comment(banner_text, "origin")))
    # the execution-time clause: the checked-in PIL record's entry for exactly this code (codegen.measured)
    keyed = {k: files[k] for k in (f"{ctrl}.h", f"{ctrl}.c", *kfiles, *sfiles, "main.c")}
    key = measured.record_key(precision, ctrl, keyed, pil_sources(files[f"{ctrl}.h"], controller=ctrl,
                                                                  duration=duration), banner)
    entry = measured.lookup(key, pil_record)
    files[f"{ctrl}.h"] = files[f"{ctrl}.h"].replace(
        measured.PLACEHOLDER, measured.header_clause(key, entry, has_pil=precision == "float"))
    if precision == "float":
        files.update(pil_sources(files[f"{ctrl}.h"], controller=ctrl, banner=banner, duration=duration))
    files = with_spdx(files, kernel_units=(*kfiles, *sfiles))
    return Bundle(controller=ctrl, precision=precision,
                  files={bundle_path(name, ctrl): text for name, text in files.items()})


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
