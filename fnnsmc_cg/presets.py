"""Every number of the paper in one place, with where it comes from, and every assumption.

Models (``get_model``) and controller presets (``get_controller``).  Numbers the paper does not
give are module constants marked ASSUMPTION and listed in the "Assumptions and
corrections" table (``docs/assumptions.md``); each says which measurement chose it (``bench/tune_*.py``).
"""
from __future__ import annotations

import inspect
from typing import Mapping

import numpy as np

from symbolic import paper_data as paper
from symbolic.model import robot
from symbolic.control.baselines import AFGains, CTGains, af_controller, ct_controller, smc_controller
from symbolic.control.controller import Controller, PIDGains, SafetyLimits, pid_controller
from symbolic.errors import ConfigError, ModelError, check_instance, check_int, check_scalar
from symbolic.control.fnn import FNNConfig, evenly_spaced_centres, widths_for_overlap
from symbolic.control.fnnsmc import FNNSMCGains, FNNSMCNetwork, fnnsmc_controller

from fnnsmc_cg import tuning
from fnnsmc_cg.registry import ControllerEntry, Registry
from fnnsmc_cg.robot_formats import PAPER_ROBOTS, ROBOTS, resolve_robot
from fnnsmc_cg.sim import numpy_ref

__all__ = [
    "TS",
    "TAU_MAX", "E_MAX", "SAFETY",
    "PID_GAINS",
    "ROBOTS",
    "CONTROLLERS",
    "MODEL_NAMES",
    "get_model",
    "paper_pid",
    "LAMBDA", "KP", "KS", "THETA_W", "THETA_DELTA", "THETA_RHO", "GAMMA",
    "FNN_INPUTS", "FNN_M", "FNN_STRUCTURE", "FNN_S_RANGE", "FNN_OVERLAP",
    "P", "ALPHA_W", "RHO_MIN_FRACTION", "EPS", "PHI",
    "paper_fnnsmc_network", "paper_fnnsmc_gains", "paper_fnnsmc", "paper_smc",
    "AF_PARAMS", "paper_af", "CT_PARAMS", "paper_ct",
    "CONTROLLER_NAMES",
    "LINEARIZED",
    "NUMPY_KINDS",
    "numpy_kinds",
    "numpy_controller",
    "FOR_ANY_ROBOT",
    "VARIANT_NAMES",
    "ABLATIONS", "ABLATION_NAMES", "ablation_of",
    "get_controller",
    "PAPER_ROBOTS",
    "controller_for",
]

#: ASSUMPTION: controller sample time [s]; the paper gives none.  1 kHz is a common joint-servo
#: rate; the linearised sampled loops are stable there, the PID's with little margin: largest
#: stable Ts 1.31 ms for the PID (its Kd = 500 makes the loop fast) and 1.63 ms for the FNN-SMC
#: (``fnnsmc-cg linearize --controller pid|af|fnnsmc|smc|ct``).
TS = 1e-3

#: ASSUMPTION: the torque limit of the safety layer for the paper presets [N m], both joints (the
#: paper's arm gives none).  Chosen never to bind in the paper's runs: the largest ``|tau|`` over every
#: run of ``fnnsmc-cg paper`` is 869 N m (PID, nominal; FNN-SMC 300, SMC 285, AF 150; CT 814 in the
#: three scenarios) (``python -m bench.bench_nominal --paper-peaks``); 2000 is 2.3 times that.
#: The integrator bounds follow as tau_max / (integral gain): sigma_max = 2000 / 1000 = 2 rad for
#: the FNN-SMC and SMC (largest ``|sigma|`` 0.27 rad), int_e_max = 2000 / Ki = (4000, 6667) rad s for
#: the PID (largest ``|int e|`` 3.9 rad s), inf for CT (Ki = 0).
TAU_MAX = 2000.0
#: ASSUMPTION: the tracking-error plausibility bound of the safety layer for the paper presets
#: [rad]: above it integration and adaptation pause for the sample.  The largest ``|e|`` over the
#: paper's runs is 0.67 rad (PID, payload; FNN-SMC 0.25) (same command); 3 rad is 4.4 times that.
E_MAX = 3.0
#: The safety-layer defaults of every paper preset (rate limit off: the PID's first sample jumps
#: to 869 N m, so any useful rate limit would bind).
SAFETY = SafetyLimits(tau_max=TAU_MAX, e_max=E_MAX)

#: Section IV.A: Kp = diag[70, 50], Ki = diag[0.5, 0.3], Kd = diag[500, 350] (symbolic.paper_data).
PID_GAINS = dict(Kp=paper.PID_KP, Ki=paper.PID_KI, Kd=paper.PID_KD)

#: The registered robot names (``check --model``).
MODEL_NAMES = ROBOTS.names()


def get_model(name: str) -> robot.RobotModel:
    """Build the named model.

    Parameters
    ----------
    name : str
        One of ``MODEL_NAMES`` (the :data:`ROBOTS` registry).

    Returns
    -------
    RobotModel
        The model of that name.

    Raises
    ------
    ModelError
        Unknown name.
    """
    return ROBOTS.build(name)


def paper_pid(Ts: float = TS, name: str = "paper_pid", limits: SafetyLimits = SAFETY) -> Controller:
    """The PID of Section IV.A (``PID_GAINS``).

    Parameters
    ----------
    Ts : float
        Sample time [s], > 0.
    name : str
        C-identifier prefix; the step is ``<name>_step``.
    limits : SafetyLimits
        Safety-layer defaults (default :data:`SAFETY`).

    Returns
    -------
    Controller
        See :func:`symbolic.control.controller.pid_controller`.

    Raises
    ------
    ConfigError
        Bad ``Ts`` or ``name``.
    """
    return pid_controller(PIDGains(Ts=Ts, **PID_GAINS), name=name, limits=limits)


# ---------------------------------------------------------------------------------------------
# FNN-SMC: numbers the paper gives (Section IV.A)

#: Section IV.A: lambda = diag[5, 5] (eq. 13) [1/s].
LAMBDA = paper.LAMBDA
#: Section IV.A: K_P = diag[50, 50] (eq. 17) [N m s/rad].
KP = paper.KP
#: Section IV.A: K_S = diag[0.09, 0.09] (eq. 20) [N m].
KS = paper.KS
#: Section IV.A: theta_w = theta_delta = theta_rho = 10 (eq. 22).
THETA_W = paper.THETA_W
THETA_DELTA = paper.THETA_DELTA
THETA_RHO = paper.THETA_RHO
#: Section IV.A: gamma = 0.001 (eqs. 20, 22; lambda_w = lambda_delta = lambda_rho = gamma, Theorem 1).
GAMMA = paper.GAMMA

# ---------------------------------------------------------------------------------------------
# FNN-SMC: numbers the paper leaves open (ASSUMPTIONS, measured by bench/tune_fnnsmc.py)

# Selection rule of every measured ASSUMPTION (bench/tune_common.py): minimise the nominal RMS
# tracking error subject to, in all three scenarios, mean |tau_{k+1} - tau_k| <= 0.5 N m per
# sample and peak |tau| <= the PID preset's nominal peak (869, 555) N m; candidates within 1 % of
# the best are ties and keep the spec/preset value.  Numbers quoted below:
# python -m bench.tune_fnnsmc (nominal-scenario RMS error per joint [rad]).

#: ASSUMPTION: FNN input x = s (n_in = 2): the shared spec's paper preset; the paper's f(x) (16)
#: does not say what x is, and Fig. 2 feeds the FNN from the sliding surface.  Measured: (s, q_des)
#: and (q_des, qdot_des) (625 rules) do no better (RMS [0.0239, 0.0160] and [0.0239, 0.0160]).
FNN_INPUTS = ("s",)
#: ASSUMPTION: m = 5 Gaussian memberships per input and grid rules, N = 25 (shared spec).  Measured
#: flat: m = 3 / 5 / 7 and the "paper" structure all give RMS [0.0237-0.0238, 0.0160].
FNN_M = 5
FNN_STRUCTURE = "grid"
#: ASSUMPTION: initial centres of each s_i evenly spaced over [-2, 2] rad/s: the span covers
#: s(0) = [1.07, 2.07] of the nominal scenario.  Measured flat: half-spans 0.5 / 1 / 2 / 4 give
#: RMS [0.0237-0.0238, 0.0160].
FNN_S_RANGE = 2.0
#: ASSUMPTION: initial widths make neighbouring memberships cross at 0.5 (widths_for_overlap).
FNN_OVERLAP = 0.5
#: ASSUMPTION: P = diag[1000, 1000] [N m/rad] (the paper only says "P is positive definite").
#: Measured: P = 10 / 100 / 300 / 1000 / 2000 give RMS [0.108, 0.052] / [0.106, 0.051] /
#: [0.068, 0.034] / [0.0237, 0.0160] / [0.0143, 0.0125]; P >= 2000 chatters with the payload
#: (mean ``|dtau|`` 0.66 N m/sample at 2000, 9.3 at 10^4), so the rule picks 1000.
P = (1000.0, 1000.0)
#: ASSUMPTION: alpha_w = 100 N m, the bound of Assumption 1 and the projection radius of W.
#: Measured: ||W||_F peaks at 1.9 / 10.3 / 12.2 N m (nominal / payload / disturbance), so the
#: projection never acts; alpha_w enters tau_s through eta = alpha^2/4 terms: alpha_w = 300 chatters
#: (mean ``|dtau|`` up to 11.9 N m/sample), 10 and 30 track slightly worse ([0.0241, 0.0161]).
ALPHA_W = 100.0
#: ASSUMPTION: rho_min = 0.1 x the initial width (0.060 rad/s).  Measured: the widths only shrink
#: under (22), from 0.600 to >= 0.573 rad/s in every scenario, so rho_min never acts.
RHO_MIN_FRACTION = 0.1
#: ASSUMPTION: ||s||_eps = sqrt(s^T s + eps^2) with eps = 0.01 rad/s.  Measured: eps = 1e-4 / 1e-3
#: / 1e-2 / 1e-1 give the same RMS (to 3 digits) and mean ``|dtau|`` [0.18, 0.19] / [0.17, 0.18] /
#: [0.085, 0.043] / [0.085, 0.042] N m per sample: 0.01 is the smallest without that chatter.
EPS = 1e-2
#: ASSUMPTION: boundary-layer width for sgn = "sat" | "tanh" [rad/s] (the preset uses the paper's
#: "sign"; with Ks = 0.09 N m the switching term is small: sat/tanh change RMS by < 0.1 %).
PHI = 0.05


def paper_fnnsmc_network(*, s_range: float = FNN_S_RANGE, m: int = FNN_M, structure: str = FNN_STRUCTURE,
                         overlap: float = FNN_OVERLAP, inputs=FNN_INPUTS, ranges=None, n: int = 2) -> FNNSMCNetwork:
    """The FNN of the paper preset: Gaussian memberships evenly spaced, W0 = 0.

    Parameters
    ----------
    s_range : float
        Centres of every ``s_i`` input over ``[-s_range, s_range]`` [rad/s].
    m, structure, overlap
        See :class:`symbolic.control.fnn.FNNConfig`, :func:`symbolic.control.fnn.widths_for_overlap`.
    inputs : tuple of str
        FNN input signals (:data:`symbolic.control.fnnsmc.SIGNALS`).
    ranges : mapping, optional
        Half-span of the centres for each input signal other than ``s`` (required for them).
    n : int
        Number of joints, >= 1.

    Returns
    -------
    FNNSMCNetwork
        ``n_in = len(inputs) * n`` inputs, ``m`` memberships each, ``W0 = None`` (zeros).

    Raises
    ------
    ConfigError
        Non-positive or non-scalar half-spans, a missing half-span, bad ``m``, ``n``, ``structure``,
        ``overlap`` or ``inputs``.
    """
    n = check_int("n", n, 1)
    if isinstance(inputs, str):
        inputs = (inputs,)
    try:
        inputs = tuple(inputs)
    except TypeError:
        raise ConfigError(f"inputs: expected a signal name or a sequence of them, got {type(inputs).__name__}") from None
    if ranges is not None and not isinstance(ranges, Mapping):
        raise ConfigError(f"ranges: expected a mapping of signal name to half-span, got {type(ranges).__name__}")
    spans = {"s": check_scalar("s_range", s_range, ConfigError, "positive")}
    for sig, span in (ranges or {}).items():
        spans[sig] = check_scalar(f"ranges[{sig!r}]", span, ConfigError, "positive")
    for sig in inputs:
        if not isinstance(sig, str):
            raise ConfigError(f"inputs: expected signal names (str), got {sig!r}")
        if sig not in spans:
            raise ConfigError(f"ranges: expected a centre half-span for the FNN input {sig!r}, got none")
    m = check_int("m", m, 1)
    half = np.repeat([spans[sig] for sig in inputs], n)
    centres = evenly_spaced_centres(-half, half, m)
    widths = widths_for_overlap(centres, overlap) if m > 1 else np.ones_like(centres) * half[:, None]
    cfg = FNNConfig(n_in=len(inputs) * n, n_out=n, m=m, structure=structure)
    return FNNSMCNetwork(fnn=cfg, delta0=centres, rho0=widths, inputs=inputs)


def paper_fnnsmc_gains(network: FNNSMCNetwork | None = None, Ts: float = TS, **overrides) -> FNNSMCGains:
    """The gains of the paper preset; ``overrides`` replace any FNNSMCGains field.

    Derived (not free) choices: ``alpha_delta = ||delta0||_F`` and ``alpha_rho = ||rho0||_F``
    (the smallest bounds that hold for the initial parameters, which (22) only shrinks), the centre
    box = the initial span of each input, ``rho_min = RHO_MIN_FRACTION * min(rho0)``.

    Parameters
    ----------
    network : FNNSMCNetwork, optional
        The FNN the derived fields come from (default :func:`paper_fnnsmc_network`).
    Ts : float
        Sample time [s], > 0.
    **overrides
        Any :class:`symbolic.control.fnnsmc.FNNSMCGains` field (units as documented there).

    Returns
    -------
    FNNSMCGains
        The Section IV.A gains with the overrides.

    Raises
    ------
    ConfigError
        Unknown override, bad values, a network that is not an FNNSMCNetwork, or one whose initial
        centres give a degenerate derived field (``m = 1``: all centres 0) that is not overridden.
    """
    if network is None:
        network = paper_fnnsmc_network()
    check_instance("network", network, FNNSMCNetwork, what="an FNNSMCNetwork")
    n, per_joint = network.fnn.n_out, ("Lambda", "Kp", "Ks", "P")
    if n != len(LAMBDA) and not set(per_joint) <= set(overrides):
        raise ConfigError(f"network: the paper's gains (Section IV.A) are for its {len(LAMBDA)} joints, the network has "
                          f"n_out = {n}; pass {', '.join(per_joint)} for {n} joints, or use "
                          "fnnsmc_cg.tuning.model_fnnsmc(model, Ts) for gains from the arm's model")
    d0, r0 = np.array(network.delta0), np.array(network.rho0)
    degenerate = [k for k, bad in (("alpha_delta", not np.linalg.norm(d0) > 0),
                                   ("delta_min/delta_max", np.any(d0.min(axis=1) >= d0.max(axis=1))))
                  if bad and not set(k.split("/")) <= set(overrides)]
    if degenerate:
        raise ConfigError(f"m: the preset derives alpha_delta = ||delta0||_F and the centre box from the spread of "
                          f"the initial centres, which m = {network.fnn.m} leaves degenerate "
                          f"({', '.join(degenerate)}); use m >= 2 or pass {' and '.join(degenerate)} explicitly")
    base = dict(Lambda=LAMBDA, Kp=KP, Ks=KS, P=P, Theta_w=THETA_W, Theta_delta=THETA_DELTA, Theta_rho=THETA_RHO,
                gamma=GAMMA, alpha_w=ALPHA_W, alpha_delta=float(np.linalg.norm(d0)),
                alpha_rho=float(np.linalg.norm(r0)), rho_min=RHO_MIN_FRACTION * float(r0.min()),
                delta_min=tuple(d0.min(axis=1)), delta_max=tuple(d0.max(axis=1)), eps=EPS, phi=PHI, Ts=Ts,
                robust_term="corrected", sgn="sign", robust_gain=None)
    unknown = set(overrides) - set(base)
    if unknown:
        raise ConfigError(f"overrides: expected FNNSMCGains fields ({', '.join(base)}), got {sorted(unknown)}")
    return FNNSMCGains(**(base | overrides))


def paper_fnnsmc(Ts: float = TS, *, robust_term: str = "corrected", sgn: str = "sign", model=None,
                 name: str = "paper_fnnsmc", network: FNNSMCNetwork | None = None, compensation: str = "paper",
                 limits: SafetyLimits = SAFETY, **overrides) -> Controller:
    """The FNN-SMC of Section III with the Section IV.A gains.

    Parameters
    ----------
    Ts : float
        Sample time [s], > 0.
    robust_term : {"corrected", "printed"}
        Sign of the ``gamma eta s/||s||`` term of eq. (20) (``"printed"``: as printed).
    sgn : {"sign", "sat", "tanh"}
        Switching function of (20).
    model : RobotModel, optional
        Nominal model of (17) (default ``paper_arm()``).
    name : str
        C-identifier prefix.
    network : FNNSMCNetwork, optional
        Default :func:`paper_fnnsmc_network`.
    compensation : {"paper", "full"}
        Eq. (17) as printed (default) or the full nominal compensation
        (:func:`symbolic.control.fnnsmc.fnnsmc_controller`).
    limits : SafetyLimits
        Safety-layer defaults (default :data:`SAFETY`; ``sigma_max = tau_max / P``).
    **overrides
        FNNSMCGains fields (see :func:`paper_fnnsmc_gains`).

    Returns
    -------
    Controller
        See :func:`symbolic.control.fnnsmc.fnnsmc_controller`.

    Raises
    ------
    ConfigError
        Bad values, unknown overrides, mismatched model or network.
    """
    network = paper_fnnsmc_network() if network is None else network
    gains = paper_fnnsmc_gains(network, Ts, robust_term=robust_term, sgn=sgn, **overrides)
    return fnnsmc_controller(gains, network, model=model, name=name, compensation=compensation, limits=limits)


def paper_smc(Ts: float = TS, *, robust_term: str = "corrected", sgn: str = "sign", model=None,
              name: str = "paper_smc", compensation: str = "paper", limits: SafetyLimits = SAFETY,
              **overrides) -> Controller:
    """Ablation: the paper FNN-SMC with the FNN switched off (same gains, same eta).

    Parameters
    ----------
    Ts, robust_term, sgn, model, name, compensation, limits, **overrides
        As :func:`paper_fnnsmc`.

    Returns
    -------
    Controller
        See :func:`symbolic.control.baselines.smc_controller`.

    Raises
    ------
    ConfigError
        Bad values, unknown overrides, mismatched model.
    """
    gains = paper_fnnsmc_gains(paper_fnnsmc_network(), Ts, robust_term=robust_term, sgn=sgn, **overrides)
    return smc_controller(gains, model=model, name=name, compensation=compensation, limits=limits)


# ---------------------------------------------------------------------------------------------
# AF and CT comparison controllers: the paper gives no numbers (ASSUMPTIONS, bench/tune_af.py,
# bench/tune_ct.py)

#: ASSUMPTION (all of it): the AF of [9]/[22] is not specified in the paper.  Lambda as FNN-SMC
#: (same sliding surface); every other entry is the coordinate-wise optimum of the selection rule
#: found by ``bench/tune_af.py --descend`` (a pass over all parameters changes nothing).  Nominal
#: RMS [0.0043, 0.0108] rad.  Notable: theta_max = 150 N m bounds the torque (100 cannot hold the
#: payload: RMS 0.55 rad; 1000 chatters); gamma = 1e5 chatters with the payload; k_s >= 400 all
#: saturate at theta_max (ties); k_sdot = 0 (the sdot input only shapes the rule base).
AF_PARAMS = dict(Lambda=LAMBDA, m=5, s_range=(1.0, 1.0), sdot_range=(5.0, 5.0), k_s=(400.0, 400.0),  # not paper data
                 k_sdot=(0.0, 0.0), gamma=(50000.0, 50000.0), theta_max=(150.0, 150.0), T_f=0.2)


def paper_af(Ts: float = TS, name: str = "paper_af", limits: SafetyLimits = SAFETY, **overrides) -> Controller:
    """Adaptive fuzzy sliding-mode control (:func:`symbolic.control.baselines.af_controller`) with AF_PARAMS.

    Parameters
    ----------
    Ts : float
        Sample time [s], > 0.
    name : str
        C-identifier prefix.
    limits : SafetyLimits
        Safety-layer defaults (default :data:`SAFETY`).
    **overrides
        :class:`symbolic.control.baselines.AFGains` fields replacing AF_PARAMS entries.

    Returns
    -------
    Controller
        The AF preset.

    Raises
    ------
    ConfigError
        Bad values or unknown fields.
    """
    unknown = set(overrides) - set(AF_PARAMS) - {"overlap"}
    if unknown:
        raise ConfigError(f"overrides: expected AFGains fields ({', '.join(AF_PARAMS)}, overlap), got {sorted(unknown)}")
    return af_controller(AFGains(Ts=Ts, **(AF_PARAMS | overrides)), name=name, limits=limits)


#: ASSUMPTION: computed torque outer loop Kp = w^2, Kd = 2 w (critically damped), Ki = 0, w = 80 rad/s
#: by the selection rule (bench/tune_ct.py): w = 5 / 10 / 20 / 40 / 80 give nominal RMS
#: [0.012, 0.046] / [0.0058, 0.020] / [0.0056, 0.011] / [0.0048, 0.0065] / [0.0037, 0.0043] rad;
#: w = 160 needs 3748 N m at t = 0 (above the PID's 869).
CT_PARAMS = dict(Kp=(6400.0, 6400.0), Kd=(160.0, 160.0), Ki=(0.0, 0.0))


def paper_ct(Ts: float = TS, *, model=None, name: str = "paper_ct", limits: SafetyLimits = SAFETY,
             **overrides) -> Controller:
    """Computed torque with the nominal (derived, payload-free) paper arm.

    Parameters
    ----------
    Ts : float
        Sample time [s], > 0.
    model : RobotModel, optional
        Nominal model (default ``paper_arm()``).
    name : str
        C-identifier prefix.
    limits : SafetyLimits
        Safety-layer defaults (default :data:`SAFETY`; ``int_e_max`` inf as ``Ki = 0``).
    **overrides
        :class:`symbolic.control.baselines.CTGains` fields (``Kp``, ``Kd``, ``Ki``) replacing CT_PARAMS.

    Returns
    -------
    Controller
        The computed-torque preset.

    Raises
    ------
    ConfigError
        Bad values, unknown fields, mismatched model.
    """
    unknown = set(overrides) - set(CT_PARAMS)
    if unknown:
        raise ConfigError(f"overrides: expected CTGains fields ({', '.join(CT_PARAMS)}), got {sorted(unknown)}")
    return ct_controller(CTGains(Ts=Ts, **(CT_PARAMS | overrides)), model=model, name=name, limits=limits)


def _fnnsmc_printed(Ts: float = TS, **kw) -> Controller:
    kw.setdefault("name", "paper_fnnsmc_printed")
    return paper_fnnsmc(Ts, robust_term="printed", **kw)


#: The controllers of the comparison and their variants: one entry each (name, report label, preset
#: builder, one-line description) with the facts of its kind (:class:`fnnsmc_cg.registry.ControllerEntry`:
#: the default-gain rule for any arm, the NumPy twin, whether ``linearize`` offers it, the role in the
#: paper's comparison).  The CLI's choices and help, the errors' lists and the report's labels and
#: roles come from here; the parameters' meanings and units from the Controller the builder returns.
CONTROLLERS = Registry("controller", entry_type=ControllerEntry)
CONTROLLERS.register("pid", "PID", paper_pid, "PID of Sec. IV.A", for_robot=tuning.model_pid,
                     numpy=numpy_ref.pid_twin, linearize=True, role="baseline")
CONTROLLERS.register("af", "AF", paper_af, "adaptive fuzzy sliding-mode control [9], [22]", linearize=True,
                     role="baseline")
CONTROLLERS.register("fnnsmc", "FNN-SMC", paper_fnnsmc, "the paper's FNN sliding-mode control, eqs. 12-22",
                     for_robot=tuning.model_fnnsmc, numpy=numpy_ref.fnnsmc_twin, linearize=True, role="proposed")
CONTROLLERS.register("smc", "SMC (FNN off)", paper_smc, "ablation: the FNN-SMC with the FNN switched off",
                     for_robot=tuning.model_smc, linearize=True, role="ablation")
CONTROLLERS.register("ct", "computed torque", paper_ct, "computed torque with the nominal model",
                     for_robot=tuning.model_ct, linearize=True)
CONTROLLERS.register("fnnsmc_printed", "FNN-SMC (printed eq. 20)", _fnnsmc_printed,
                     "the FNN-SMC with the robust term of eq. 20 exactly as printed", public=False, kind="fnnsmc")

#: Ablations of the FNN-SMC, one term of (17) ``tau = tau_s + Kp s + f_hat + P sigma + nominal``
#: (``tau_s = k_r s/||s|| + Ks sgn(s)``, eq. 20) switched off each; name -> ``(base, settings,
#: label, description)``.  ``base`` is the controller whose *step* the ablation runs and ``settings`` the
#: run-time parameters it sets (``Controller.param_vector`` names: a group name sets every joint), so
#: an ablation compiles nothing beyond its base: a sweep evaluates it on its base's compiled loop
#: with those parameters per run (:mod:`fnnsmc_cg.sim.sweep`).  ``base`` None: the term is not a
#: run-time parameter of the paper's step, and the ablation is its own step (built here).
#:
#: * ``smc`` (registered above): without the FNN, ``f_hat = 0`` (its own step: no network state).
#: * ``fnnsmc_no_robust``: without the robust term ``k_r s/||s||`` of (20) (``k_r = gamma eta =
#:   2.5 N m`` in the paper), ``robust_gain = 0``.  ``k_r`` is ``gamma * eta`` of the run-time
#:   ``gamma`` and alphas, and ``alpha_w`` is also the projection radius of ``W`` and ``gamma`` the
#:   leakage of (22): zeroing those would change the adaptation too, so the ablation is the step built
#:   with ``robust_gain`` as its own run-time parameter, 0 (the Lyapunov chain of (24)-(28) needs
#:   ``k_r >= gamma eta``: this ablation knowingly breaks it; the warning is not repeated).
#: * ``fnnsmc_no_integral``: without the integral term ``P sigma`` of (17), ``P = 0``.
#: * ``fnnsmc_no_switching``: "without the sliding term": without the switching (sliding-mode) term
#:   ``Ks sgn(s)`` of (20), ``Ks = 0``.  The sliding *surface* ``s = edot + Lambda e`` stays: every
#:   other term (``Kp s``, the FNN's input, ``sigma = int s``, the adaptive laws) is defined on it,
#:   so ``Lambda = 0`` would turn ``P sigma`` into a position feedback and remove the position term of
#:   ``Kp s``: another controller, not one term fewer.  ``Kp s`` is the law's linear feedback
#:   (``Kp > 0`` is required) and is not ablated.
ABLATIONS = {
    "fnnsmc_no_robust": (None, (("robust_gain", 0.0),), "FNN-SMC w/o robust term", "ablation: the FNN-SMC without the robust term k_r s/||s|| "
                                                         "of eq. 20 (robust_gain = 0)"),
    "fnnsmc_no_integral": ("fnnsmc", (("P", 0.0),), "FNN-SMC w/o integral term", "ablation: the FNN-SMC without the integral term P sigma of "
                                                    "eq. 17 (P = 0)"),
    "fnnsmc_no_switching": ("fnnsmc", (("Ks", 0.0),), "FNN-SMC w/o switching term", "ablation: the FNN-SMC without the switching (sliding-mode) "
                                                      "term Ks sgn(s) of eq. 20 (Ks = 0)"),
}


def ablation_of(name: str) -> tuple:
    """The base controller and the run-time settings of the ablation ``name`` (:data:`ABLATIONS`).

    Parameters
    ----------
    name : str
        A controller name.

    Returns
    -------
    (str, tuple of (str, float))
        ``(base, settings)``: the controller whose step runs and the parameters set on it; for a
        name that is not an ablation with a base (any other controller, or ``fnnsmc_no_robust``),
        ``(name, ())``.
    """
    base, settings, _, _ = ABLATIONS.get(name, (None, (), "", ""))
    return (name, ()) if base is None else (base, tuple(settings))


def _with_settings(ctrl: Controller, settings) -> Controller:
    """``ctrl`` with the run-time parameters ``settings`` as its defaults: the same step (nothing rebuilt).

    Parameters
    ----------
    ctrl : Controller
        A built controller.
    settings : sequence of (str, float)
        Parameter (or group) names and values.

    Returns
    -------
    Controller
        ``ctrl`` with those entries of ``p0`` replaced (checked against the ranges).
    """
    import dataclasses

    return dataclasses.replace(ctrl, p0=ctrl.param_vector(dict(settings)))


def _ablation_builders(name: str):
    """``(builder, for_robot)`` of the ablation ``name``: its base's, then the settings (or, for
    ``fnnsmc_no_robust``, the FNN-SMC built with ``robust_gain`` 0).

    Parameters
    ----------
    name : str
        A key of :data:`ABLATIONS`.

    Returns
    -------
    (callable, callable)
        The registry entry's ``builder(Ts=..., **options)`` and ``for_robot(model, Ts, **options)``.
    """
    import warnings

    base, settings, _, _ = ABLATIONS[name]
    if base is None:
        def builder(Ts: float = TS, **kw):
            kw.setdefault("name", f"paper_{name}")
            with warnings.catch_warnings():          # k_r = 0 < gamma eta: the point of the ablation
                warnings.filterwarnings("ignore", message="robust_gain: min")
                return paper_fnnsmc(Ts, **dict(settings), **kw)

        def for_robot(model, Ts: float, **kw):
            kw.setdefault("name", f"{model.name}_{name}")
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="robust_gain: min")
                return tuning.model_fnnsmc(model, Ts, **dict(settings), **kw)
        return builder, for_robot
    entry = CONTROLLERS.get(base)

    def builder(Ts: float = TS, **kw):
        return _with_settings(entry.builder(Ts=Ts, **kw), settings)

    def for_robot(model, Ts: float, **kw):
        return _with_settings(entry.for_robot(model, Ts, **kw), settings)
    return builder, for_robot


for _name, (_base, _settings, _label, _text) in ABLATIONS.items():
    _b, _fr = _ablation_builders(_name)
    CONTROLLERS.register(_name, _label, _b, _text, public=False, for_robot=_fr, kind="fnnsmc")
del _name, _base, _settings, _label, _text, _b, _fr

#: The public controllers (``pid, af, fnnsmc, smc, ct``): a live view of :data:`CONTROLLERS`, like
#: the lists below, so each also lists controllers registered after import.
CONTROLLER_NAMES = CONTROLLERS.view()
#: The controllers ``fnnsmc-cg linearize`` offers (registered with ``linearize=True``: ``pid, af, fnnsmc, smc, ct``).
LINEARIZED = CONTROLLERS.view(lambda e: e.linearize)
#: The controller kinds with a NumPy twin (registered with ``numpy=``: ``pid, fnnsmc``).
NUMPY_KINDS = CONTROLLERS.view(lambda e: e.numpy is not None, attr="kind")
#: The controllers with default gains for any arm (registered with ``for_robot=``: ``pid, fnnsmc, smc, ct``).
#: (The ablations, :data:`ABLATION_NAMES`, have them too: their base's.)
FOR_ANY_ROBOT = CONTROLLERS.view(lambda e: e.for_robot is not None and e.name not in ABLATIONS, public_only=False)
#: Further presets get_controller accepts (not public): the FNN-SMC with eq. (20) exactly as printed.
VARIANT_NAMES = CONTROLLERS.view(lambda e: not e.public and e.name not in ABLATIONS, public_only=False)
#: The ablations of the FNN-SMC one term each (:data:`ABLATIONS`; not public: ``--controller`` takes
#: them, the comparison, the bundles and the CLI's lists of the comparison do not include them).
ABLATION_NAMES = CONTROLLERS.view(lambda e: e.name in ABLATIONS, public_only=False)


def numpy_kinds() -> tuple:
    """The controller kinds with a NumPy twin: those registered with ``numpy=`` (now, in order).

    Returns
    -------
    tuple of str
        ``("pid", "fnnsmc")`` for the toolkit's own registry.
    """
    return tuple(NUMPY_KINDS)


def numpy_controller(controller):
    """The NumPy twin of a built :class:`symbolic.control.controller.Controller` (from its ``kind`` and ``params``).

    The twin is the ``numpy`` fact of the first registry entry of the controller's kind
    (:data:`CONTROLLERS`; :func:`fnnsmc_cg.sim.numpy_ref.pid_twin`, :func:`fnnsmc_cg.sim.numpy_ref.fnnsmc_twin`).

    Parameters
    ----------
    controller : symbolic.control.controller.Controller
        A built controller of a kind with a twin (:func:`numpy_kinds`: ``"pid"``, ``"fnnsmc"``).

    Returns
    -------
    PIDNumpy or FNNSMCNumpy
        An object with ``step(t, q, qdot, q_des, qdot_des, qddot_des, state) -> (tau, state_next,
        log)``, ``x0``, ``log_names``, ``param_names`` and ``p0`` (the controller's layout).

    Raises
    ------
    ConfigError
        The controller kind has no NumPy implementation (names ``backend``); for the FNN-SMC, a
        nominal model other than ``"paper_arm"`` or an ``x0`` of the wrong shape.
    """
    kind = getattr(controller, "kind", None)
    entry = CONTROLLERS.find(lambda e: e.kind == kind and e.numpy is not None)
    if entry is not None:
        ref = entry.numpy(controller)
        if ref.param_names != tuple(controller.param_names):
            raise ConfigError(f"controller: the NumPy {kind} parameters {', '.join(ref.param_names)} are not the "
                              f"step's {', '.join(controller.param_names)}")
        ref.use_params(controller.p0)     # the safety defaults (and anything else the preset chose)
        ref.p0 = ref._p_cur.copy()
        return ref
    raise ConfigError(f"backend: 'numpy' implements only the controllers {', '.join(numpy_kinds())}, "
                      f"got controller kind {kind!r}; use backend 'c' or 'vm'")



def get_controller(name: str, /, Ts: float = TS, **options) -> Controller:
    """Build the paper preset of the named controller.

    Parameters
    ----------
    name : str
        One of ``CONTROLLER_NAMES`` or ``VARIANT_NAMES``.
    Ts : float
        Sample time [s].
    **options
        Passed to the preset builder, e.g. ``robust_term="printed"`` or ``sgn="tanh"`` for
        ``"fnnsmc"``/``"smc"``, ``name=`` for any.

    Returns
    -------
    Controller
        Named ``paper_<name>`` unless ``name=`` is given.

    Raises
    ------
    ConfigError
        Unknown name or option.
    """
    builder = CONTROLLERS.get(name).builder
    try:
        inspect.signature(builder).bind(Ts=Ts, **options)
    except TypeError as err:
        raise ConfigError(f"options: the {name!r} preset does not take {sorted(options)} ({err})") from None
    return builder(Ts=Ts, **options)


#: The robots the paper's own presets are for (their controllers keep the nominal paper arm).


def controller_for(name: str, robot=None, /, Ts: float = TS, **options) -> Controller:
    """The controller ``name`` for an arm: the paper preset on the paper arm, default gains from the
    model (:mod:`fnnsmc_cg.tuning`) on any other.

    Parameters
    ----------
    name : str
        A controller of :data:`CONTROLLERS`.
    robot : str, path-like or RobotModel, optional
        The arm (:func:`fnnsmc_cg.robot_formats.resolve_robot`); None or one of :data:`PAPER_ROBOTS`: the
        paper preset (:func:`get_controller`).
    Ts : float
        Sample time [s].
    **options
        Passed to the builder.

    Returns
    -------
    Controller
        The preset, or the rule's controller for the arm.

    Raises
    ------
    ConfigError
        Unknown controller, or one with no rule for a general arm (the message lists those that have one).
    ModelError
        A robot that cannot be built.
    """
    if robot is None or (isinstance(robot, str) and robot in PAPER_ROBOTS):
        return get_controller(name, Ts=Ts, **options)

    entry = CONTROLLERS.get(name)
    model = resolve_robot(robot)
    if entry.for_robot is None:
        raise ConfigError(f"controller: {name!r} has no default gains for the robot {model.name!r} (the paper's gains "
                          f"are for its 2-joint arm); controllers with gains from the model: "
                          f"{', '.join(FOR_ANY_ROBOT)}")
    return entry.for_robot(model, Ts, **options)
