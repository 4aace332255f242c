"""``fnnsmc-cg check``: machine-check a model's properties (Section II, eqs. 2-5) and the printed model.

:func:`run_checks` runs P1-P3 (:func:`symbolic.verify.properties.check_model`) on any robot
(:func:`fnnsmc_cg.robot_formats.resolve_robot`: a registered name, a robot file or a URDF); for the paper
model it adds the result providers listed in :data:`EXTRA_CHECKS` (the printed-vs-derived
comparison of Section IV.A, Property 4 for the paper's two disturbances, the Lyapunov steps of
eqs. 23-28 for eq. 17 as printed and for the ``full`` compensation).  Adding a further list of
results for a model is one line in :data:`EXTRA_CHECKS`.

The paper's chains check the proof *under its hypothesis* ``Ks = d_e + xi_0`` (the paper's own
``Ks = 0.09`` is reported by ``printed_eq:Ks_bound``).  :func:`prepare_chain` and :func:`run_chain`
(``check --controller NAME``) check the chain of a controller as built for any arm, with every
number its own (gains, ``Ks``, FNN sizes and structure, compensation, switching function):
:func:`symbolic.verify.chain.controller_chain_checks`.  Controllers without a chain
(:data:`CHAIN_KINDS`) get one line saying so.

The command's options and handler are :mod:`fnnsmc_cg.cli.check`; this module is the library.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from symbolic import paper_data as paper
from symbolic.model import robot
from symbolic.verify.checkresult import CheckResult
from symbolic.control.fnnsmc import COMPENSATIONS
from symbolic.errors import ConfigError, check_int
from symbolic.jsonable import dumps
from symbolic.jsonable import write_json as write_json_file
from symbolic.verify.properties import check_disturbance, check_model, compare_printed

from fnnsmc_cg import scenarios
from fnnsmc_cg.robot_formats import resolve_robot

__all__ = ["EXTRA_CHECKS", "FIGURES_WIDTH", "MAX_CHECK_SAMPLES", "run_checks", "check_parts", "run_check_part",
           "format_table", "write_json", "CHAIN_KINDS", "COMPENSATION_CHOICES", "CHAIN_XI_0", "ChainSetup",
           "prepare_chain", "run_chain"]


def _paper_printed(samples):
    """Section IV.A: the printed M, C, G against the derivation (Table I, no payload)."""
    return compare_printed(robot.paper_arm_printed(), robot.paper_arm(), samples)


def _paper_disturbances(samples):
    """Property 4, eq. (5), for eq. (29) and for the second experiment of Section IV.B.

    The nominal ``De = 0.5 sin(t)`` is 2 pi-periodic: ``t in [0, 2 pi]`` covers all t.  The
    experiment adds ``[25, 50] sin(15 t)`` from ``t = 3 s``; the sum is 2 pi-periodic after the
    switch, so ``t in [0, 3 + 2 pi]`` covers all t >= 0.
    """
    return [
        check_disturbance(scenarios.nominal().disturbance_function(), (0.0, 2 * math.pi), samples,
                          name="P4_disturbance_bound"),
        check_disturbance(scenarios.disturbance().disturbance_function(), (0.0, paper.EXTRA_START + 2 * math.pi),
                          samples,
                          name="P4_disturbance_bound:experiment2"),
    ]


def _paper_lyapunov(samples):
    """Eqs. (23)-(28): every step of the proof, both forms of the robust term (20), and the printed
    equations the proof relies on, with the bounds of the paper preset (alpha_w, gamma, Theta, Kp,
    P, eps of ``fnnsmc_cg.presets``; d_e of the paper's De = 0.5 sin t)."""
    from symbolic.verify.lyapunov import LyapunovBounds, lyapunov_checks

    from fnnsmc_cg.presets import paper_fnnsmc_gains

    # the proof under its hypothesis Ks = d_e + xi_0; the paper's own Ks = 0.09 is printed_eq:Ks_bound (fails)
    return lyapunov_checks(LyapunovBounds.from_gains(paper_fnnsmc_gains(), switching_gain=None, phi=None),
                           samples=samples)


def _paper_lyapunov_full(samples):
    """``compensation="full"``: its own chain (the FNN learns the model mismatch; per-joint gains allowed), with
    the bounds of the paper preset (its gains are one number for all joints) and the preset's Lambda in the
    check against the controller's nominal terms."""
    from symbolic.verify.lyapunov import LyapunovBounds, lyapunov_full_checks

    from fnnsmc_cg.presets import paper_fnnsmc_gains

    gains = paper_fnnsmc_gains()
    # as _paper_lyapunov: the proof under Ks = d_e + xi_0; `check --controller fnnsmc` takes the gains' own Ks
    return lyapunov_full_checks(LyapunovBounds.from_gains(gains, switching_gain=None, phi=None), samples=samples,
                                gains=gains)


#: model name -> result providers ``(samples) -> list[CheckResult]`` run after P1-P3.
EXTRA_CHECKS: dict[str, list[Callable]] = {
    "paper": [_paper_printed, _paper_disturbances, _paper_lyapunov, _paper_lyapunov_full],
}


#: Largest ``samples`` of :func:`run_checks` (``check --samples``): the sampled checks hold every
#: point in memory at once.  Measured on the paper model (2 cores): 4,096 samples 26 s and 186 MB
#: peak, 65,536 samples 43 s and 486 MB, about 5 KB and 0.3 ms per sample; 100,000 is about 0.7 GB.
MAX_CHECK_SAMPLES = 100_000


def run_checks(model_name="paper", samples: int | None = None) -> list:
    """Run every check for a model.

    P1-P3 are Properties 1-3 of Section II (eqs. (2)-(4)); the paper model adds Property 4
    (eq. (5)) for the disturbances of eq. (29) and Section IV.B, the printed-vs-derived model of
    Section IV.A and the Lyapunov steps (23)-(28), for eq. (17) as printed and for the ``full``
    compensation.

    Parameters
    ----------
    model_name : str, path-like or RobotModel
        A registered robot (:data:`fnnsmc_cg.presets.MODEL_NAMES`), a robot file (.toml), a URDF
        (.urdf) or a RobotModel (:func:`fnnsmc_cg.robot_formats.resolve_robot`).
    samples : int, optional
        Sample count of the sampled checks (None: each check's default).

    Returns
    -------
    list of CheckResult
        P1_inertia, P2_skew_symmetry, P3_bounds (and ``printed_vs_derived:*`` for a printed
        model), then the :data:`EXTRA_CHECKS` of the model.

    Raises
    ------
    ModelError
        Unknown model name, a robot file that cannot be read.
    ConfigError
        ``samples`` not an integer in [1, :data:`MAX_CHECK_SAMPLES`].
    """
    samples = _check_samples(samples)
    model = resolve_robot(model_name)
    return [r for part in check_parts(model_name) for r in run_check_part(model_name, part, samples, model=model)]


def _check_samples(samples):
    if samples is not None:
        samples = check_int("samples", samples, 1, ConfigError)
        if samples > MAX_CHECK_SAMPLES:
            raise ConfigError(f"samples: expected an integer in [1, {MAX_CHECK_SAMPLES}] (the sampled checks hold "
                              f"every point in memory), got {samples}")
    return samples


def _providers(model_name) -> dict:
    """Part name -> provider, in the order of :data:`EXTRA_CHECKS` (a repeated name gets ``#2``, ``#3``, ...)."""
    out = {}
    for f in EXTRA_CHECKS.get(model_name if isinstance(model_name, str) else None, ()):
        name = getattr(f, "__name__", "provider").lstrip("_")
        key, k = name, 1
        while key in out or key == "model":
            k += 1
            key = f"{name}#{k}"
        out[key] = f
    return out


def check_parts(model_name="paper") -> tuple:
    """The independent parts of :func:`run_checks` for a model, in the order of its results.

    ``"model"`` (P1-P3 and the printed model) first, then one part per :data:`EXTRA_CHECKS`
    provider of the model (its function name without the leading underscore, e.g.
    ``"paper_lyapunov"``).  The parts share nothing (each search has its own seed), so they can
    run in any order and in different processes: concatenating the :func:`run_check_part`
    results in this order gives :func:`run_checks`, bit for bit.

    Parameters
    ----------
    model_name : str, path-like or RobotModel
        As for :func:`run_checks` (only a registered name has extra parts).

    Returns
    -------
    tuple of str
        The part names.
    """
    return ("model", *_providers(model_name))


def run_check_part(model_name, part: str, samples: int | None = None, *, model=None) -> list:
    """One part of :func:`run_checks` (:func:`check_parts`).

    Parameters
    ----------
    model_name : str, path-like or RobotModel
        As for :func:`run_checks`.
    part : str
        One of ``check_parts(model_name)``.
    samples : int, optional
        Sample count of the sampled checks (None: each check's default).
    model : RobotModel, optional
        ``resolve_robot(model_name)`` when the caller has it already (part ``"model"`` only).

    Returns
    -------
    list of CheckResult
        The part's results, in the order :func:`run_checks` lists them.

    Raises
    ------
    ModelError
        As for :func:`run_checks`.
    ConfigError
        ``part`` not one of the model's parts; ``samples`` as for :func:`run_checks`.
    """
    samples = _check_samples(samples)
    if part == "model":
        return list(check_model(resolve_robot(model_name) if model is None else model, samples))
    providers = _providers(model_name)
    if part not in providers:
        raise ConfigError(f"part: expected one of {', '.join(check_parts(model_name))}, got {part!r}")
    return list(providers[part](samples))


_SUMMARY_KEYS = {
    "P1_inertia": ("m1", "m2", "m1_lower", "m2_upper"),
    "P2_skew_symmetry": ("skew_symmetric", "coriolis_vector_matches", "max_abs_N_plus_NT"),
    "P3_bounds": ("C_k", "G_k", "F_k", "F_0"),
}


#: Result prefixes of a controller's chain whose table cells pick their own figures (the paper run's
#: ``lyapunov_full:*`` rows keep theirs).
_CHAIN_PREFIXES = ("lyapunov_paper:",)


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _summary(r: CheckResult) -> str:
    f = r.figures
    if r.name.startswith("P4_disturbance_bound"):
        keys = ("d_e",)
    elif r.name.startswith("printed_vs_derived:"):
        if r.holds:
            return "matches the derivation"
        return f"printed - derived = {f.get('difference', '?')}; max |diff| = {_fmt(f.get('max_abs_difference'))}"
    elif r.name.startswith(_CHAIN_PREFIXES) and r.name.endswith(":gain_condition"):
        keys = ("k_min", "gamma_max_eta", "Ks_min", "Ks_required")
    elif r.name.startswith(_CHAIN_PREFIXES) and ":final_claim" in r.name:
        keys = ("chain_identity_exact", "gain_condition", "search_max_margin", "allowance", "k_min_eps",
                "boundary_layer_allowance")
    else:
        keys = _SUMMARY_KEYS.get(r.name, tuple(f)[:3])
    return ", ".join(f"{k} = {_fmt(f[k])}" for k in keys if k in f)


#: Longest figures cell of the table [characters]; longer summaries end in "..." (the JSON keeps everything).
FIGURES_WIDTH = 100


def _cap(text: str, width: int = FIGURES_WIDTH) -> str:
    return text if len(text) <= width else text[:width - 3] + "..."


#: Characters of a counterexample printed under the table (the JSON keeps it whole).
COUNTEREXAMPLE_WIDTH = 300


def format_table(results: Sequence[CheckResult]) -> str:
    """A plain-text table: check, holds, method, samples, main figures; then the failures' details.

    The figures cell is cut to :data:`FIGURES_WIDTH` characters (ending in "..."); the JSON of
    :func:`write_json` keeps every figure.

    Parameters
    ----------
    results : sequence of CheckResult
        The results to tabulate, in order (as from :func:`run_checks`).

    Returns
    -------
    str
        The table, a ``"<k> of <n> checks hold."`` line, then each failed check's detail and
        counterexample (cut to :data:`COUNTEREXAMPLE_WIDTH` characters); no trailing newline.
    """
    rows = [("check", "holds", "method", "samples", "figures")]
    for r in results:
        rows.append((r.name, "yes" if r.holds else "NO", r.method, "-" if r.samples is None else str(r.samples),
                     _cap(_summary(r))))
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = []
    for k, row in enumerate(rows):
        lines.append("  ".join(c.ljust(w) for c, w in zip(row[:4], widths)) + "  " + row[4])
        if k == 0:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 7)
    failed = [r for r in results if not r.holds]
    lines.append("")
    lines.append(f"{len(results) - len(failed)} of {len(results)} checks hold.")
    for r in failed:
        lines.append(f"{r.name}: {r.detail}")
        if r.counterexample:
            point = dumps(r.counterexample)
            if len(point) > COUNTEREXAMPLE_WIDTH:
                point = point[:COUNTEREXAMPLE_WIDTH - 3] + "... (the whole point is in --json)"
            lines.append(f"  counterexample: {point}")
    return "\n".join(lines)


def write_json(results: Sequence[CheckResult], path, extra: dict | None = None) -> Path:
    """Write ``{"results": [{"name", "holds", "method", "samples", "figures", "counterexample", "detail"}]}``.

    The toolkit's one JSON rule (:mod:`symbolic.jsonable`): NumPy values become plain numbers and
    lists, non-finite floats the strings ``"inf"``, ``"-inf"``, ``"nan"``.

    Parameters
    ----------
    results : sequence of CheckResult
        The results to write.
    path : str or path-like
        Output file (overwritten).
    extra : dict, optional
        Further top-level keys (``check --controller``: ``"controller"``, :meth:`ChainSetup.summary`).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    keys = ("name", "holds", "method", "samples", "figures", "counterexample", "detail")
    return write_json_file(path, {"results": [{k: getattr(r, k) for k in keys} for r in results]} | dict(extra or {}))


# ---------------------------------------------------------------------------------------------
# the Lyapunov chain of a built controller (``check --controller NAME``)

#: The compensations of (17) that ``check --compensation`` takes: the FNN-SMC builder's
#: (:data:`symbolic.control.fnnsmc.COMPENSATIONS`).
COMPENSATION_CHOICES = COMPENSATIONS
#: Default ``xi_0`` of (11) for a controller's chain [N m]: the FNN's approximation error bound, an
#: assumption (the paper gives none; the paper reproduction's chain takes the same 0.1).
CHAIN_XI_0 = 0.1


def _fnnsmc_parts(ctrl, params) -> tuple:
    """``(FNNSMCGains, FNNSMCNetwork)`` of a built FNN-SMC, with the run-time ``params`` as its gains
    (None: the controller's run-time defaults ``p0``, which ``--params FILE`` sets to the file's values
    through :func:`fnnsmc_cg.export.with_params`; the builder's record ``ctrl.params`` keeps the gains
    it was built with)."""
    from symbolic.control.fnn import FNNConfig
    from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork

    if params is None and ctrl.has_params:
        params = ctrl.p0
    P = ctrl.params
    groups = ctrl.param_groups()
    fields = {}
    for f in dataclasses.fields(FNNSMCGains):
        value = P[f.name]
        if f.name in groups and params is not None:
            vals = [float(params[i]) for i, nm in enumerate(ctrl.param_names) if nm.split("[", 1)[0] == f.name]
            value = tuple(vals) if isinstance(value, tuple) else vals[0]
        fields[f.name] = value
    cfg = FNNConfig(n_in=len(P["delta0"]), n_out=ctrl.n, m=P["m"], structure=P["structure"],
                    rule_weights=P["rule_weights"])
    network = FNNSMCNetwork(fnn=cfg, delta0=P["delta0"], rho0=P["rho0"], inputs=P["inputs"])
    return FNNSMCGains(**fields), network


def _fnnsmc_chain(setup: "ChainSetup", samples, seed) -> list:
    from symbolic.verify.chain import controller_chain_checks

    gains, network = _fnnsmc_parts(setup.controller, setup.params)
    return controller_chain_checks(gains, network, setup.model, compensation=setup.compensation,
                                   nominal=setup.controller.params.get("nominal", "auto"), d_e=setup.d_e,
                                   xi_0=setup.xi_0, samples=samples, seed=seed)


#: Controller kind (:attr:`symbolic.control.controller.Controller.kind`) -> its chain
#: ``(setup, samples, seed) -> list[CheckResult]``.  The paper's proof (Theorem 1) is for the FNN-SMC;
#: PID, AF, plain SMC and computed torque have none here (``check`` says so in one line).
CHAIN_KINDS: dict[str, Callable] = {"fnnsmc": _fnnsmc_chain}


def _disturbance_bound(robot) -> tuple:
    """``(d_e, source)``: ``sum_k ||amplitude_k||`` of the default scenario's disturbance terms (>= sup ||De||).

    The paper arm: ``nominal`` (eq. 29, ``0.5 sqrt 2``); any other arm: ``sine`` (no disturbance: 0).
    """
    import numpy as np

    from fnnsmc_cg.robot_formats import PAPER_ROBOTS

    paper_arm = robot is None or (isinstance(robot, str) and robot in PAPER_ROBOTS)
    sc = scenarios.nominal() if paper_arm else scenarios.sine(robot_spec=robot)
    d_e = float(sum(np.linalg.norm(np.asarray(d.amplitude, float)) for d in sc.disturbances))
    return d_e, f"sum of the disturbance amplitudes of the scenario {sc.name!r}"


@dataclass(frozen=True, eq=False)
class ChainSetup:
    """A controller prepared for its chain: everything checked before any work.

    Attributes
    ----------
    name : str
        The controller's registry name (``--controller``).
    controller : Controller
        Built for the arm (:func:`fnnsmc_cg.presets.controller_for`).
    model : RobotModel
        The arm.
    params : numpy.ndarray or None
        The run-time parameters from ``--gain`` (None: the controller's defaults).
    compensation : str or None
        The controller's compensation (None for a controller without one).
    d_e, xi_0 : float
        The theorem's bounds (5), (11) [N m]; ``d_e_source`` says where ``d_e`` comes from.
    note : str or None
        The one line for a controller without a chain (then :func:`run_chain` returns []).
    """

    name: str
    controller: object
    model: object
    params: object
    compensation: str | None
    d_e: float
    xi_0: float
    d_e_source: str
    note: str | None

    @property
    def has_chain(self) -> bool:
        """Whether the controller's kind has a chain (:data:`CHAIN_KINDS`)."""
        return self.note is None

    def summary(self) -> dict:
        """The JSON key ``"controller"``: name, kind, compensation, chain or not, the note, the bounds, the gains."""
        c = self.controller
        p = c.p0 if self.params is None else self.params
        gains = {g: [float(p[i]) for i, nm in enumerate(c.param_names) if nm.split("[", 1)[0] == g]
                 for g in c.param_groups()}
        return {"name": self.name, "kind": c.kind, "robot": self.model.name, "compensation": self.compensation,
                "chain": self.has_chain, "note": self.note, "d_e": self.d_e, "d_e_source": self.d_e_source,
                "xi_0": self.xi_0, "gains": gains}


def prepare_chain(robot, controller: str, *, compensation: str | None = None, gains: Sequence[str] | None = None,
                  d_e: float | None = None, xi_0: float = CHAIN_XI_0, samples: int | None = None,
                  build: dict | None = None) -> ChainSetup:
    """Check a ``check --controller`` request and build the controller (no check runs yet).

    Parameters
    ----------
    robot : str, path-like or RobotModel
        The arm (:func:`fnnsmc_cg.robot_formats.resolve_robot`).
    controller : str
        A controller of :data:`fnnsmc_cg.presets.CONTROLLERS`.
    compensation : {"paper", "full"}, optional
        The FNN-SMC's compensation (None: the controller's default).
    gains : sequence of str, optional
        ``NAME=VALUE`` overrides of the run-time gains (:func:`fnnsmc_cg.linearize.summary.parse_gains`).
    d_e : float, optional
        Disturbance bound (5) [N m], >= 0 (default: from the default scenario of the arm, see ``d_e_source``).
    xi_0 : float
        Approximation-error bound (11) [N m], >= 0 (default :data:`CHAIN_XI_0`, an assumption).
    samples : int, optional
        Checked as for :func:`run_checks` (so that a bad count stops before the controller is built).
    build : dict, optional
        Further options of the controller's builder (``friction_ff`` from a parameter file:
        :func:`fnnsmc_cg.params_file.build_options`).

    Returns
    -------
    ChainSetup
        The built controller with its gains, bounds and sample count, ready for :func:`run_chain`.

    Raises
    ------
    ConfigError
        Unknown controller or compensation, a compensation for a controller without one, a gain the
        controller does not have or of the wrong length (naming ``--gain``), a negative bound.
    ModelError
        A robot that cannot be built.
    """
    from symbolic.errors import check_nonnegative

    from fnnsmc_cg import presets

    _check_samples(samples)
    entry = presets.CONTROLLERS.get(controller)            # unknown name: ConfigError listing the known ones
    if compensation is not None and compensation not in COMPENSATION_CHOICES:
        raise ConfigError(f"--compensation: expected one of {', '.join(COMPENSATION_CHOICES)}, got {compensation!r}")
    xi_0 = float(check_nonnegative("xi_0", xi_0, ConfigError))
    if d_e is None:
        d_e, source = _disturbance_bound(robot)
    else:
        d_e, source = float(check_nonnegative("d_e", d_e, ConfigError)), "given"
    options = ({} if compensation is None else {"compensation": compensation}) | dict(build or {})
    model = resolve_robot(robot)
    if compensation is not None:
        import inspect

        from fnnsmc_cg.robot_formats import PAPER_ROBOTS

        paper_arm = isinstance(robot, str) and robot in PAPER_ROBOTS
        builder = entry.builder if paper_arm or entry.for_robot is None else entry.for_robot
        if "compensation" not in inspect.signature(builder).parameters:
            raise ConfigError(f"--compensation: the controller {controller!r} has no model compensation, got "
                              f"{compensation!r}")
    ctrl = presets.controller_for(controller, robot, **options)
    params = None
    if gains:   # linearize (python-control) imports in ~3 s: only when there are gains to parse
        from fnnsmc_cg.linearize.summary import parse_gains

        params = parse_gains(ctrl, gains)
    del entry
    note = None if ctrl.kind in CHAIN_KINDS else (f"{controller}: no Lyapunov chain (the paper's proof is for the "
                                             "FNN-SMC); model and closed-loop checks only")
    comp = ctrl.params.get("compensation") if isinstance(ctrl.params, dict) else None
    return ChainSetup(controller, ctrl, model, params, comp, d_e, xi_0, source, note)


def run_chain(setup: ChainSetup, samples: int | None = None, *, seed: int = 0) -> list:
    """The chain of a prepared controller (:func:`prepare_chain`); [] when its kind has none.

    Parameters
    ----------
    setup : ChainSetup
        What :func:`prepare_chain` built.
    samples : int, optional
        Random samples per search (None: 4000), checked as for :func:`run_checks`.
    seed : int
        Seed of the random samples of the searches.

    Returns
    -------
    list of CheckResult
        ``lyapunov_<compensation>:*`` (:func:`symbolic.verify.chain.controller_chain_checks`).
    """
    samples = _check_samples(samples)
    if not setup.has_chain:
        return []
    return CHAIN_KINDS[setup.controller.kind](setup, samples, seed)
