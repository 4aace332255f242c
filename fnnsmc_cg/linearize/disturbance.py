"""The linear prediction of the disturbance response, checked against simulation, and the spread of
the linear picture along the reference.

The disturbance is read from a scenario (default ``"disturbance"``, Section IV.B, second case): its
one term switched on at ``start > 0`` (the paper's ``[25, 50] sin(15 t)`` from 3 s).  The
prediction is ``|H(j omega) d|`` from ``De`` to ``e`` at the mean configuration (and over
frozen-time models along the reference), next to the ``omega`` component fitted to ``e`` of a
nonlinear run of that scenario.  The FNN-SMC needs the large-signal model there
(``robust="drop"``): the disturbance drives ``|s|`` far above ``eps``, where
``gamma eta s / ||s||_eps`` saturates and its small-signal slope does not apply.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from symbolic.errors import ConfigError, check_choice, check_finite, check_positive, check_vector

from fnnsmc_cg.scenarios import Scenario, get_scenario
from fnnsmc_cg.linearize.models import (ROBUST_CHOICES, LinearLoop, linearized_controller, has_robust_log, preset_model,
                                        reference_period, default_scenario, linearize_loop, linearize_loop_along)
from fnnsmc_cg.linearize.sampled import stable_Ts_limit

__all__ = [
    "PREDICTION_SCENARIO",
    "SPREAD_POINTS",
    "FIT_DELAY",
    "NUISANCE_HARMONICS",
    "prediction_term",
    "disturbance_gain",
    "sinusoid_amplitude",
    "DisturbancePrediction",
    "predict_disturbance",
    "TrajectorySpread",
    "trajectory_spread",
]

#: The scenario whose switched-on disturbance term the prediction is about (Section IV.B, second case).
PREDICTION_SCENARIO = "disturbance"
#: Frozen-time loops over one reference period in :func:`trajectory_spread` (the velocity reversals
#: at a quarter and three quarters of the period among them).
SPREAD_POINTS = 8
#: The simulated amplitude is fitted from this long after the switch-on to the end of the run [s].
FIT_DELAY = 2.0
#: Harmonics of each reference frequency fitted alongside the disturbance frequency (friction
#: reversals make odd ones; for the paper, 5 pi = 15.7 rad/s is close to 15 rad/s).
NUISANCE_HARMONICS = 8
#: Shortest fit window before a short run falls back to the second half after the switch-on [s].
_MIN_FIT_WINDOW = 0.5


def switched_term(sc: Scenario):
    """The scenario's one disturbance term that is switched on after t = 0 (the paper's: after 3 s).

    Parameters
    ----------
    sc : Scenario
        The scenario whose ``disturbances`` are searched.

    Returns
    -------
    DisturbanceTerm
        The term with ``start > 0``: ``amplitude`` [N m] per joint, ``omega`` [rad/s], ``start`` [s].

    Raises
    ------
    ConfigError
        The scenario has none or more than one such term, or it is not a sinusoid with omega > 0.
    """
    terms = [d for d in sc.disturbances if d.start > 0]
    if len(terms) != 1:
        raise ConfigError(f"scenario: expected one disturbance term switched on at t > 0 (the one the linear "
                          f"prediction is about), got {len(terms)} in {sc.name!r}")
    term = terms[0]
    if term.kind != "sin" or not term.omega > 0:
        raise ConfigError(f"scenario: expected the disturbance term switched on at {term.start:g} s to be a "
                          f"sinusoid with omega > 0, got kind {term.kind!r}, omega {term.omega:g} in {sc.name!r}")
    return term


def prediction_term(scenario=PREDICTION_SCENARIO):
    """The disturbance term the linear prediction is about: the scenario's one term with ``start > 0``.

    Parameters
    ----------
    scenario : Scenario or str
        Name, TOML path or Scenario (default ``"disturbance"``: ``[25, 50] sin(15 t)`` N m from 3 s,
        Section IV.B, second case).

    Returns
    -------
    DisturbanceTerm
        With ``amplitude`` [N m] per joint, ``omega`` [rad/s] and ``start`` [s].

    Raises
    ------
    ConfigError
        Unknown scenario, not exactly one term with ``start > 0``, or that term not a sinusoid.
    """
    return switched_term(get_scenario(scenario))


def reference_frequencies(sc: Scenario) -> list:
    """The distinct frequencies of the scenario's reference [rad/s] (the paper's: pi).

    Parameters
    ----------
    sc : Scenario
        The scenario (the sinusoid terms of its reference, every joint).

    Returns
    -------
    list of float
        The positive angular frequencies [rad/s], ascending, each once.
    """
    return sorted({s.omega for r in sc.reference for s in r.terms if s.omega > 0})


def other_frequencies(sc: Scenario, term) -> tuple:
    """The frequencies of the scenario's other sinusoidal disturbances [rad/s] (the paper's: 1, eq. 29).

    Parameters
    ----------
    sc : Scenario
        The scenario whose ``disturbances`` are read.
    term : DisturbanceTerm
        The term the prediction is about (:func:`switched_term`), left out (by identity).

    Returns
    -------
    tuple of float
        The angular frequencies [rad/s] of the other ``sin`` terms with ``omega > 0``, in the
        scenario's order (repeats kept).
    """
    return tuple(d.omega for d in sc.disturbances if d is not term and d.kind == "sin" and d.omega > 0)


def _nuisance(sc: Scenario, term) -> tuple:
    """Frequencies fitted along with ``term.omega``: :data:`NUISANCE_HARMONICS` harmonics of each
    reference frequency, then the scenario's other sinusoidal disturbances."""
    harmonics = tuple(k * w for w in reference_frequencies(sc) for k in range(1, NUISANCE_HARMONICS + 1))
    return tuple(w for w in dict.fromkeys(harmonics + other_frequencies(sc, term)) if w != term.omega)


def disturbance_gain(loop: LinearLoop, omega: float | None = None, amplitude=None, Ts: float | None = None, *,
                     scenario=PREDICTION_SCENARIO) -> np.ndarray:
    """Predicted amplitude of ``e[i]`` for ``De = amplitude * sin(omega t)`` (all joints in phase).

    ``|H(j omega) d|`` with ``H`` the closed loop from ``De`` to ``e`` (discrete: at
    ``exp(j omega Ts)``).  [rad]

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    omega : float, optional
        Disturbance frequency [rad/s], > 0 (default: that of :func:`prediction_term` of ``scenario``,
        15 rad/s for Section IV.B, second case).
    amplitude : array_like, shape (n,), optional
        Disturbance amplitude per joint [N m] (default: that of :func:`prediction_term`, ``(25, 50)``).
    Ts : float, optional
        None (default): continuous time; a number: the sampled loop at that sample time [s]
        (ZOH plant, discrete controller as implemented).
    scenario : Scenario or str
        Where the defaults of ``omega`` and ``amplitude`` come from (default ``"disturbance"``).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Predicted amplitude of each ``e[i]`` [rad].

    Raises
    ------
    ConfigError
        ``amplitude`` not ``n`` finite numbers, ``omega`` or ``Ts`` not a number > 0, or a scenario
        without a switched-on sinusoid (when a default is needed).
    """
    if omega is None or amplitude is None:
        term = prediction_term(scenario)
        omega = term.omega if omega is None else omega
        amplitude = term.amplitude if amplitude is None else amplitude
    n = loop.n
    d = check_vector("amplitude", amplitude, n, ConfigError)
    omega = float(check_positive("omega", omega, ConfigError))
    if Ts is not None:
        Ts = float(check_positive("Ts", Ts, ConfigError))
    return np.abs(_de_to_e(loop, omega, Ts) @ d)


def _de_to_e(loop: LinearLoop, omega: float, Ts: float | None) -> np.ndarray:
    """``H(j omega)`` from ``De`` to ``e`` (n, n) of the continuous or sampled closed loop."""
    n = loop.n
    A, B, C, _ = loop.matrices(Ts)
    s = 1j * omega if Ts is None else np.exp(1j * omega * Ts)
    return C[:n] @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B[:, :n])


def sinusoid_amplitude(t, y, omega: float, *, t_start: float, t_end: float | None = None,
                       nuisance: Sequence[float] = ()) -> np.ndarray:
    """Amplitude of the ``omega`` component of each column of ``y`` by a least-squares fit.

    Regressors on ``t_start <= t <= t_end``: 1, t, sin/cos(omega t) and sin/cos of every
    ``nuisance`` frequency (e.g. the reference's harmonics), so those do not leak into the estimate.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    y : array_like, shape (N,) or (N, n)
        The signal(s), e.g. the tracking error ``e = q_des - q`` [rad].
    omega : float
        Frequency of the component to measure [rad/s].
    t_start : float
        Start of the fit window [s].
    t_end : float, optional
        End of the fit window [s] (default: the last sample).
    nuisance : sequence of float
        Further frequencies [rad/s] fitted alongside.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Amplitude ``sqrt(a^2 + b^2)`` of ``a sin(omega t) + b cos(omega t)`` per column, in ``y``'s unit.

    Raises
    ------
    ConfigError
        Non-finite ``t`` or ``y``, or fewer than 10 samples in the fit window.
    """
    t = check_finite("t", t, ConfigError).ravel()
    y = check_finite("y", y, ConfigError)
    y = y.reshape(t.size, -1)
    sel = (t >= t_start) & (t <= (t[-1] if t_end is None else t_end))
    tt = t[sel]
    if tt.size < 10:
        raise ConfigError(f"t_start: expected at least 10 samples in the fit window, got {tt.size}")
    cols = [np.ones_like(tt), tt - tt.mean()]
    for w in (omega, *nuisance):
        cols += [np.sin(w * tt), np.cos(w * tt)]
    X = np.stack(cols, axis=1)
    coef = np.linalg.lstsq(X, y[sel], rcond=None)[0]
    return np.hypot(coef[2], coef[3])


@dataclass(frozen=True, eq=False)
class DisturbancePrediction:
    """Predicted vs simulated tracking-error amplitude under ``d sin(omega t)`` (Section IV.B, case 2).

    Attributes
    ----------
    controller : str
    omega : float
        [rad/s]
    amplitude : tuple of float
        Disturbance amplitude per joint [N m].
    operating_point : numpy.ndarray
        ``q*`` of the prediction [rad].
    friction : str
    robust : str
        ``keep`` or ``drop`` (the robust term in the linear model, see :func:`predict_disturbance`).
    frozen : str
        ``initial`` or ``given`` FNN parameters.
    predicted : numpy.ndarray, shape (n,)
        Continuous-time closed loop at ``q*`` [rad].
    predicted_discrete : numpy.ndarray, shape (n,)
        Sampled loop at the controller's Ts [rad].
    spread_min, spread_max : numpy.ndarray, shape (n,)
        Range of the prediction over the frozen-time models along the reference [rad].
    simulated : numpy.ndarray or None, shape (n,)
        The ``omega`` component of ``e`` in the nonlinear simulation [rad].
    fit_window : tuple of float
        The fit window of the simulated amplitude [s].
    """

    controller: str
    omega: float
    amplitude: tuple
    operating_point: np.ndarray
    friction: str
    robust: str
    frozen: str
    predicted: np.ndarray
    predicted_discrete: np.ndarray
    spread_min: np.ndarray
    spread_max: np.ndarray
    simulated: np.ndarray | None
    fit_window: tuple

    @property
    def ratio(self) -> np.ndarray | None:
        """simulated / predicted, per joint.

        Returns
        -------
        numpy.ndarray, shape (n,), or None
            ``simulated / predicted`` [-]; None when there is no simulation.
        """
        return None if self.simulated is None else self.simulated / self.predicted

    def to_dict(self) -> dict:
        """The prediction as a JSON-safe dict.

        Returns
        -------
        dict
            Every attribute (arrays as lists, ``robust`` as ``robust_term``, ``frozen`` as
            ``frozen_parameters``) plus ``ratio``; missing arrays are None.
        """
        lst = lambda a: None if a is None else [float(v) for v in a]  # noqa: E731
        return {"controller": self.controller, "omega": self.omega, "amplitude": list(self.amplitude),
                "operating_point": lst(self.operating_point), "friction": self.friction,
                "robust_term": self.robust, "frozen_parameters": self.frozen,
                "predicted": lst(self.predicted), "predicted_discrete": lst(self.predicted_discrete),
                "spread_min": lst(self.spread_min), "spread_max": lst(self.spread_max),
                "simulated": lst(self.simulated), "ratio": lst(self.ratio), "fit_window": list(self.fit_window)}


def _auto_robust(ctrl_obj, at, friction: str, state, term, model=None) -> str:
    """``keep`` if the predicted ``|s| = |(j omega + Lambda) e|`` stays below ``eps``, else ``drop``."""
    loop = linearize_loop(ctrl_obj, at, friction, state=state, robust="keep", model=model)
    e = _de_to_e(loop, term.omega, None) @ np.asarray(term.amplitude, float)
    lam = np.asarray(ctrl_obj.params.get("Lambda", np.zeros(ctrl_obj.n)), float)
    s_amp = np.abs((1j * term.omega + lam) * e)
    eps = float(ctrl_obj.params.get("eps", 0.0))
    return "keep" if np.all(s_amp < eps) else "drop"


def _simulated_amplitude(simulation, term, t_fit, nuisance: tuple):
    """``(amplitude, t_end)`` of the ``term.omega`` component of ``e`` in ``simulation``."""
    e = np.asarray(simulation.q_des) - np.asarray(simulation.q)
    t_last = float(np.asarray(simulation.t)[-1])
    t_start = t_fit[0]
    if t_start > t_last - _MIN_FIT_WINDOW:
        # a short run (e.g. `fnnsmc-cg paper --duration 4`): fit over the second half of what
        # follows the switch-on instead of failing
        t_start = term.start + 0.5 * max(t_last - term.start, 0.0)
    sim = sinusoid_amplitude(simulation.t, e, term.omega, t_start=t_start, t_end=t_fit[1], nuisance=nuisance)
    return sim, (t_last if t_fit[1] is None else t_fit[1])


def predict_disturbance(controller="pid", *, at=None, friction: str = "none", robust: str = "auto",
                        simulation=None, t_fit=None, state=None, along_times=None,
                        scenario=PREDICTION_SCENARIO, model=None) -> DisturbancePrediction:
    """The linear prediction of the tracking-error amplitude at the disturbance frequency, next to the
    simulated one.

    Parameters
    ----------
    controller : str or Controller
        A name of :data:`~fnnsmc_cg.linearize.models.CONTROLLER_CHOICES` (the registry's
        ``linearize=True`` entries: ``pid``, ``fnnsmc``) or a built controller of any kind.
    at : array_like, optional
        Operating point (default zeros, the mean configuration of ``0.5 sin(pi t)``).
    friction : {"smooth", "none"}
        Default ``none``: in the simulation the arm moves, where the Coulomb force has no slope.
    robust : {"auto", "keep", "drop"}
        ``auto`` (default): ``keep`` the robust term's small-signal slope ``gamma eta / eps`` only if
        the predicted ``|s| = |(j omega + Lambda) e|`` stays below ``eps`` (where that slope holds);
        otherwise ``drop`` it: for ``|s| >> eps`` the term ``gamma eta s / ||s||_eps`` saturates at
        ``gamma eta`` and its describing-function gain ``~ 4 gamma eta / (pi |s|)`` is small against Kp.
        Controllers without a robust term always use ``keep``.
    simulation : object with ``t``, ``q``, ``q_des`` (N, n) arrays, optional
        A nonlinear run of ``scenario`` (e.g. ``fnnsmc_cg.sim.simulate.simulate(...)``); its
        ``e = q_des - q`` gives ``simulated`` by :func:`sinusoid_amplitude`.
    t_fit : (float, float or None), optional
        Fit window [s] (default from :data:`FIT_DELAY` after the switch-on, 5 s for the paper's
        scenario, to the end; for a run ending less than 0.5 s after the window's start, the
        second half of the time after the switch-on).
    state : array_like, optional
        Controller state for the frozen FNN parameters (default the preset's initial values; e.g.
        ``simulation.state_final`` for the learned ones).
    along_times : array_like, optional
        Times of the frozen-time models for the spread (default
        :data:`~fnnsmc_cg.linearize.models.ALONG_POINTS` over one reference period).
    scenario : Scenario or str
        The disturbance (:func:`prediction_term`) and the reference of the spread (default
        ``"disturbance"``, Section IV.B, second case; for another arm a TOML scenario with a
        switched-on sinusoid).
    model : RobotModel, optional
        The plant (default: the paper arm).

    Returns
    -------
    DisturbancePrediction
        ``predicted`` (continuous) and ``predicted_discrete`` (sampled at the controller's Ts)
        amplitudes of ``e`` at ``omega`` [rad], shape (n,), their spread along the reference, and
        ``simulated`` [rad] (None without ``simulation``).

    Raises
    ------
    ConfigError
        Unknown controller / friction / robust choice or scenario, bad ``at`` or ``state``,
        non-finite ``along_times``, or fewer than 10 samples of ``simulation`` in the fit window.
    ModelError
        As :func:`~fnnsmc_cg.linearize.models.linearize_loop`.
    """
    ctrl_obj = linearized_controller(controller)
    check_choice("robust", robust, ("auto",) + ROBUST_CHOICES, ConfigError)
    sc = get_scenario(scenario)
    term = switched_term(sc)
    t_fit = (term.start + FIT_DELAY, None) if t_fit is None else t_fit
    if not has_robust_log(ctrl_obj):
        robust = "keep"
    elif robust == "auto":
        robust = _auto_robust(ctrl_obj, at, friction, state, term, model)
    loop = linearize_loop(ctrl_obj, at, friction, state=state, robust=robust, model=model)
    d = np.asarray(term.amplitude, float)
    pred = np.abs(_de_to_e(loop, term.omega, None) @ d)
    pred_d = np.abs(_de_to_e(loop, term.omega, loop.Ts) @ d)
    loops = linearize_loop_along(ctrl_obj, along_times, friction, scenario=sc, state=state, robust=robust,
                                 model=model)
    spread = np.array([np.abs(_de_to_e(lp, term.omega, None) @ d) for lp in loops])
    sim, t_end = None, t_fit[1]
    if simulation is not None:
        sim, t_end = _simulated_amplitude(simulation, term, t_fit, _nuisance(sc, term))
    return DisturbancePrediction(controller=loop.controller, omega=term.omega, amplitude=tuple(term.amplitude),
                                 operating_point=loop.operating_point, friction=friction, robust=robust,
                                 frozen=loop.frozen, predicted=pred, predicted_discrete=pred_d,
                                 spread_min=spread.min(axis=0), spread_max=spread.max(axis=0), simulated=sim,
                                 fit_window=(float(t_fit[0]), t_end))


@dataclass(frozen=True, eq=False)
class TrajectorySpread:
    """Frozen-time closed loops along the reference: how much the linear picture moves.

    Attributes
    ----------
    times : numpy.ndarray, shape (K,)
        Sample times on the reference [s].
    slowest_pole : numpy.ndarray, shape (K,)
        Largest real part of the closed-loop poles at each time [rad/s] (frozen-time; not a
        stability proof for the time-varying loop).
    fastest_pole : numpy.ndarray, shape (K,)
        Smallest real part [rad/s].
    max_stable_Ts : numpy.ndarray, shape (K,)
        :func:`~fnnsmc_cg.linearize.sampled.max_stable_Ts` of each frozen-time loop [s].
    friction_slope : numpy.ndarray, shape (K, n)
        The plant's friction slope at each point [N m s/rad].
    """

    times: np.ndarray
    slowest_pole: np.ndarray
    fastest_pole: np.ndarray
    max_stable_Ts: np.ndarray
    friction_slope: np.ndarray


def trajectory_spread(controller="pid", friction: str = "smooth", *, times=None, robust: str = "keep", state=None,
                      scenario=None, model=None, params=None) -> TrajectorySpread:
    """Poles and largest stable Ts of the frozen-time loops along the reference (default
    :data:`SPREAD_POINTS` times over one period, the velocity reversals at a quarter and three
    quarters of it included).

    Parameters
    ----------
    controller : str or Controller
        A name of :data:`~fnnsmc_cg.linearize.models.CONTROLLER_CHOICES` (the registry's
        ``linearize=True`` entries: ``pid``, ``fnnsmc``) or a built controller of any kind.
    friction : {"smooth", "none"}
        Plant friction in the linearisation.
    times : array_like, shape (K,), optional
        Times on the reference [s] (default ``k REFERENCE_PERIOD / SPREAD_POINTS``: ``0, 0.25, ..., 1.75``).
    robust : {"keep", "drop"}
        See the package docstring.
    state : array_like, shape (n_state,), optional
        Controller state for the frozen FNN parameters (default: the preset's ``x0``).
    scenario : Scenario or str, optional
        The scenario whose reference is followed (default
        :func:`~fnnsmc_cg.linearize.models.default_scenario`: ``nominal`` on the paper arm,
        ``sine`` on another).
    model : RobotModel, optional
        The plant (default: the paper arm).
    params : array_like, optional
        The step's run-time parameters (default ``controller.p0``).

    Returns
    -------
    TrajectorySpread
        Slowest / fastest pole [rad/s], largest stable Ts [s] and friction slope per time.

    Raises
    ------
    ConfigError
        As :func:`~fnnsmc_cg.linearize.models.linearize_loop_along` (bad choices, non-finite
        ``times``, bad ``state``).
    ModelError
        As :func:`~fnnsmc_cg.linearize.models.linearize_loop_along`.
    """
    if times is None:
        base = preset_model("paper") if model is None else model
        sc = get_scenario(default_scenario(base)) if scenario is None else get_scenario(scenario)
        t = np.arange(SPREAD_POINTS) * (reference_period(sc) / SPREAD_POINTS)
    else:
        t = check_finite("times", times, ConfigError).ravel()
    loops = linearize_loop_along(controller, t, friction, scenario=scenario, robust=robust, state=state, model=model,
                                 params=params)
    poles = [np.linalg.eigvals(lp.matrices()[0]) for lp in loops]
    return TrajectorySpread(times=t, slowest_pole=np.array([p.real.max() for p in poles]),
                            fastest_pole=np.array([p.real.min() for p in poles]),
                            max_stable_Ts=np.array([stable_Ts_limit(lp, rtol=1e-3) for lp in loops]),
                            friction_slope=np.array([lp.plant_lin.friction_slope for lp in loops]))
