"""``fnnsmc-cg sweep``: Monte Carlo robustness sweeps over plant variations and initial states.

Each run draws, from its own generator ``numpy.random.default_rng([seed, run])``, a payload
[kg] (on the paper arm added to each link, Section IV.B; on another arm a point mass at the
flange), a friction scale, a disturbance scale (uniform in the given ranges; a range ``X`` or
``X:X`` is fixed) and an initial position offset (uniform in ``[-q0_spread, q0_spread]`` rad per
joint), and simulates the scenario (default ``nominal``: Section IV.A) for every controller on
*the same* draws.  The runs of one controller are evaluated by one compiled closed loop
(:class:`fnnsmc_cg.sim.batch.BatchRollout`: the plant parameters are inputs, so the sweep compiles
once per controller, or finds the library in the cache), in blocks of :data:`BLOCK` runs
dispatched through a :class:`concurrent.futures.Executor`:

``--executor local``
    ``--workers 1``: a one-thread executor in this process; ``--workers K``: a process pool of K
    (forked after the closed loops are built, so the workers compile and build nothing).
``--executor dask``
    A :class:`distributed.Client` (the optional extra ``[distributed]``): ``--scheduler ADDRESS``
    connects to a running cluster (``dask scheduler`` and ``dask worker ADDRESS`` on the machines;
    each worker builds the closed loops once and compiles them into its own cache), without it a
    ``LocalCluster`` of ``--workers`` processes.  The client's ``get_executor()`` is the Executor.

Results stream: each finished block's metrics are written to ``sweep.csv`` (one row per run and
controller: the seed, the run, the drawn parameters, every metric per joint) in run order, and
only the columns of the quantile table are kept in memory, so memory does not grow with the
trajectories (a few floats per run).  A run depends only on ``(seed, run)``, so the CSV is the
same bit for bit for a given seed whatever the worker count or executor.

Sensing, actuation and model error (:mod:`fnnsmc_cg.sim.effects`): the scenario's tables, or the
effect options of ``fnnsmc-cg simulate`` (``SweepSpec.effects``), hold for every run of the sweep
(each setting is compiled into the loop); with measurement noise every run has its own noise numbers
(key ``(noise_seed, seed, run)``) and a noise factor drawn in ``--noise-scale LO:HI`` (a dimension
that compiles nothing: the numbers are inputs), written to the CSV as ``noise_scale``.

Sweep dimensions (``--param NAME=SPEC``, :class:`Dimension`, repeatable): any run-time parameter of
the controllers (``Theta_w``, ``Kp`` for every joint or ``Kp[1]`` for one, learning rates and bounds
included: nothing is rebuilt, the values are the per-run ``params`` of the compiled loop) and the
effect keys of :data:`EFFECT_DIMS` (``sensing.encoder``, ``actuation.lag``, ``model_error.inertial``,
...: constants of the compiled loop, so each distinct value compiles, or finds in the cache, one
loop).  ``SPEC`` is ``LO:HI`` (uniform per run), ``LO:HI:log`` (log-uniform), ``LO:HI:K`` or
``LO:HI:log:K`` (a grid of ``K`` levels, linear or log-spaced) or ``V1,V2,...`` (a grid of these
levels).  Random dimensions are drawn per run from ``numpy.random.default_rng([seed, run, 2])``
(one number per dimension, in the order given), like the payload; grid dimensions are crossed: the
sweep runs its ``runs`` draws in every *cell* of the grid (the product of the levels), the same
draws in every cell (common random numbers: run ``r`` has the same payload, initial offset, noise
numbers and random parameters in every cell), so runs are paired across cells and controllers.
An effect dimension must be a grid (a random effect would compile a loop per run).  A parameter
dimension applies to the controllers that have the parameter (the others run their own value:
``summary.json`` says which; ``NAME@CONTROLLER`` limits it to one: ``Kp@fnnsmc``, since PID's ``Kp``
is another gain); it never undoes an ablation's own setting (``--param P=0:1000`` leaves
``P = 0`` in ``fnnsmc_no_integral``).

Ablations (:data:`fnnsmc_cg.presets.ABLATIONS`): an ablation with a base runs on its base's compiled
loop with its settings as parameters (``fnnsmc_no_integral`` is the ``fnnsmc`` loop with ``P = 0``),
so it compiles nothing; a ``--params`` file of the base applies to its ablations.

Paired statistics (:func:`paired_stats`): per grid cell, payload band and joint, every controller
against a reference (default the first): the median of the per-run differences of the RMS error
(``A - reference``, pairs of the same run), the fraction of runs where ``A < reference`` and a
percentile bootstrap 95 % interval of the median difference (:data:`BOOTSTRAP` resamples, seeded by
``default_rng([seed, 3, cell, band, controller, joint])``).  ``summary.json`` names every randomised
input (:func:`random_inputs`) and holds the paired table.

The command's options and handler are :mod:`fnnsmc_cg.cli.sweep`; this module is the library.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import math
import multiprocessing
import os
import sys
import threading
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from symbolic import outputs
from symbolic.bounds import MAX_ABS
from symbolic.errors import ConfigError, check_choice, check_int
from symbolic.jsonable import write_json

from fnnsmc_cg.lifetime import exit_with_parent
from fnnsmc_cg.sim.batch import BatchRollout
from fnnsmc_cg.sim.effects import with_effect_tables
from fnnsmc_cg.sim.metrics import METRIC_NAMES, metrics_from_signals
from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.scenarios import get_scenario
from fnnsmc_cg.sim.simulate import DIVERGED_ERROR, DIVERGED_TORQUE

__all__ = ["PLANTS", "BLOCK", "OUTPUT_NAMES", "MAX_RUNS", "MAX_WORKERS", "TABLE_METRICS", "QUANTILES", "EXECUTORS",
           "SweepSpec", "SweepResult", "parse_range", "draw_run", "run_sweep", "quantile_table", "plot_sweep",
           "connect_client", "SCHEDULER_TIMEOUT", "CONNECT_GRACE", "WORKER_TIMEOUT", "BLOCK_TIMEOUT",
           "EFFECT_DIMS", "MAX_LEVELS", "MAX_CELLS", "MAX_LOOPS", "BOOTSTRAP", "Dimension", "parse_dimension",
           "rollout_for", "run_block", "controller_rollout", "check_dimensions", "random_inputs", "paired_stats",
           "paired_table", "payload_bands", "draw_dims"]

#: Runs per task (one call of the compiled loop's ``map`` per chunk of samples).
BLOCK = 8
#: The files a sweep writes into its ``out`` directory.
OUTPUT_NAMES = ("sweep.csv", "summary.json", "sweep.png")
#: The metrics of the quantile table (all of :data:`fnnsmc_cg.sim.metrics.METRIC_NAMES` are in the CSV).
TABLE_METRICS = ("rms_error", "max_error_last_half", "rms_torque", "chattering_index")
#: Quantiles of the table (empirical, no interpolation: ``numpy.quantile(method="inverted_cdf")``).
QUANTILES = (0.05, 0.5, 0.95, 1.0)
EXECUTORS = ("local", "dask")
#: ``plant``: the toolkit's compiled closed loop, or MuJoCo (:class:`fnnsmc_cg.sim.mujoco_plant.MujocoRollout`).
PLANTS = ("toolkit", "mujoco")
#: Runs per controller at most: the per-run metrics kept in memory for the table and the plot are
#: ``runs x controllers x (3 + 4 n)`` doubles (n joints), 0.2 GB per controller of 6 joints here.
MAX_RUNS = 1_000_000
#: Local worker processes at most (also never more than the CPU count and the blocks to run).
MAX_WORKERS = 256


#: The effect keys a sweep dimension may vary (``TABLE.KEY`` of :mod:`fnnsmc_cg.sim.effects`; one
#: value for every joint): constants of the compiled loop, one loop per distinct value.
EFFECT_DIMS = ("sensing.encoder", "sensing.noise", "sensing.delay", "sensing.velocity_time_constant",
               "sensing.velocity_bandwidth", "actuation.lag", "actuation.delay", "actuation.torque_step",
               "model_error.inertial", "model_error.friction", "model_error.seed")
#: Levels of one grid dimension at most.
MAX_LEVELS = 100
#: Cells of the grid (the product of the levels) at most.
MAX_CELLS = 10_000
#: Distinct compiled loops per controller at most (the product of the effect dimensions' levels):
#: each compiles once (a few seconds) or is found in the compile cache.
MAX_LOOPS = 64
#: Bootstrap resamples of the paired statistics.
BOOTSTRAP = 2000
_NAME = __import__("re").compile(r"^([A-Za-z_][A-Za-z0-9_]*)(\[[0-9]+\])?$|^[a-z_]+\.[a-z_]+$")


def _level(v: float) -> float:
    """A grid level rounded to 12 significant digits (``geomspace(10, 1e4, 4)`` gives 10, 100, 1000, 1e4).

    Parameters
    ----------
    v : float
        A computed level.

    Returns
    -------
    float
        ``v`` to 12 significant digits.
    """
    return float(f"{v:.12g}")


@dataclass(frozen=True)
class Dimension:
    """One sweep dimension (``--param NAME=SPEC``; module docstring).

    Attributes
    ----------
    name : str
        A controller run-time parameter (``Theta_w``, a group ``Kp`` for every joint, or ``Kp[1]``)
        or an effect key of :data:`EFFECT_DIMS`.
    lo, hi : float
        The range (for a grid: its smallest and largest level).
    log : bool
        Log spacing (draws log-uniform, grid levels geometric); needs ``lo > 0``.
    levels : tuple of float or None
        The grid levels (None: a random dimension, drawn per run).
    """

    name: str
    lo: float
    hi: float
    log: bool = False
    levels: tuple | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not _NAME.match(self.param) or \
                (self.only is not None and not _NAME.match(self.only)) or \
                (self.only is not None and "." in self.param):
            raise ConfigError(f"--param: expected NAME (a parameter such as Theta_w or Kp[0], optionally @CONTROLLER "
                              f"for one controller only, or an effect key such as sensing.encoder) before '=', got "
                              f"{self.name!r}")
        if self.param == "Ts":
            raise ConfigError("--param Ts: the sample time is not a sweep dimension (the plant is integrated over it: "
                              "another loop); use --Ts")
        if "." in self.name and self.name not in EFFECT_DIMS:
            raise ConfigError(f"--param {self.name}: unknown effect key; expected one of {', '.join(EFFECT_DIMS)} "
                              f"(or a controller parameter)")
        if self.levels is not None:
            lv = tuple(float(v) for v in self.levels)
            if not lv or len(lv) > MAX_LEVELS:
                raise ConfigError(f"--param {self.name}: expected 1 to {MAX_LEVELS} levels, got {len(lv)}")
            if any(math.isnan(v) for v in lv):
                raise ConfigError(f"--param {self.name}: expected numbers, got nan")
            if len(set(lv)) != len(lv):
                raise ConfigError(f"--param {self.name}: expected distinct levels, got {', '.join(f'{v:g}' for v in lv)}")
            object.__setattr__(self, "levels", lv)
        elif self.effect:
            raise ConfigError(f"--param {self.name}: an effect is compiled into the loop, so it cannot be drawn per "
                              f"run; give levels (V1,V2,... or LO:HI:K)")
        if self.log and not self.lo > 0:
            raise ConfigError(f"--param {self.name}: log spacing needs LO > 0, got {self.lo:g}")

    @property
    def param(self) -> str:
        """The parameter or effect key (the name without its ``@CONTROLLER``)."""
        return self.name.split("@", 1)[0] if isinstance(self.name, str) else ""

    @property
    def only(self) -> str | None:
        """The one controller the dimension applies to (``Kp@fnnsmc``), or None: every one that has it."""
        return self.name.split("@", 1)[1] if isinstance(self.name, str) and "@" in self.name else None

    @property
    def effect(self) -> bool:
        """Whether the dimension is an effect key (compiled into the loop)."""
        return "." in self.name

    @property
    def grid(self) -> bool:
        """Whether the dimension is a grid (crossed with the runs) rather than drawn per run."""
        return self.levels is not None

    def value(self, u: float) -> float:
        """The value of a random dimension at the uniform number ``u`` in [0, 1).

        Parameters
        ----------
        u : float
            A uniform draw.

        Returns
        -------
        float
            ``lo + (hi - lo) u``, or log-uniform with :attr:`log`.
        """
        if self.log:
            return float(math.exp(math.log(self.lo) + (math.log(self.hi) - math.log(self.lo)) * u))
        return float(self.lo + (self.hi - self.lo) * u)

    def describe(self) -> str:
        """A one-line description (``Theta_w: grid 10, 100, 1000, 10000``; ``Kp: log-uniform [10, 100]``).

        Returns
        -------
        str
            The name, the kind of sampling and the values.
        """
        if self.grid:
            return f"{self.name}: grid {', '.join(f'{v:g}' for v in self.levels)}"
        return f"{self.name}: {'log-uniform' if self.log else 'uniform'} [{self.lo:g}, {self.hi:g}]"


def parse_dimension(text) -> Dimension:
    """``"NAME=SPEC"`` (``--param``) -> :class:`Dimension` (module docstring for ``SPEC``).

    Parameters
    ----------
    text : str or Dimension
        ``Theta_w=1:1e4:log``, ``Theta_w=10:1e4:log:4``, ``P=0,500,1000``, ``sensing.encoder=1024,4096``.

    Returns
    -------
    Dimension
        The parsed dimension (a grid when ``SPEC`` gives levels or a count).

    Raises
    ------
    ConfigError
        No ``=``, a bad name, numbers that do not parse, ``LO > HI``, a non-finite range, a bad level
        count, log spacing with ``LO <= 0``, a random effect.
    """
    if isinstance(text, Dimension):
        return text
    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"--param: expected NAME=LO:HI, NAME=LO:HI:log, NAME=LO:HI[:log]:K or NAME=V1,V2,..., "
                          f"got {text!r}")
    name, spec = (part.strip() for part in text.split("=", 1))
    opt = f"--param {name}"
    Dimension(name, 0.0, 0.0, levels=(0.0,))           # the name first (one message for a bad name)
    levels = count = None
    log = False
    try:
        if "," in spec:
            levels = tuple(float(v) for v in spec.split(","))
        else:
            parts = spec.split(":")
            log = "log" in parts[2:]
            rest = [p for p in parts[2:] if p != "log"]
            if len(parts) == 1:
                levels = (float(parts[0]),)
            else:
                if len(rest) > 1 or parts.count("log") > 1:
                    raise ValueError
                lo, hi = float(parts[0]), float(parts[1])
                if rest:
                    count = int(rest[0])
    except ValueError:
        raise ConfigError(f"{opt}: expected LO:HI, LO:HI:log, LO:HI[:log]:K (K levels) or V1,V2,..., got {spec!r}") \
            from None
    if levels is not None:
        return Dimension(name, min(levels), max(levels), levels=levels)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"{opt}: expected a finite range, got {spec!r} (give infinite values as levels: V1,V2)")
    if lo > hi:
        raise ConfigError(f"{opt}: expected LO <= HI, got LO = {lo:g} > HI = {hi:g}")
    if log and not lo > 0:
        raise ConfigError(f"{opt}: log spacing needs LO > 0, got {lo:g}")
    if count is None:
        return Dimension(name, lo, hi, log=log)
    if not 1 <= count <= MAX_LEVELS:
        raise ConfigError(f"{opt}: expected 1 to {MAX_LEVELS} levels, got {count}")
    if count == 1:
        levels = (lo,)
    else:
        levels = np.geomspace(lo, hi, count) if log else np.linspace(lo, hi, count)
    return Dimension(name, lo, hi, log=log, levels=tuple(dict.fromkeys(_level(v) for v in levels)))


def parse_range(option: str, text, minimum: float | None = None) -> tuple:
    """``"LO:HI"`` or ``"X"`` -> ``(LO, HI)``, finite, ``LO <= HI`` (and ``LO >= minimum``).

    Parameters
    ----------
    option : str
        The option's name for the message (``"--payload"``).
    text : str or (float, float)
        The range as given.
    minimum : float, optional
        Smallest allowed value.

    Returns
    -------
    (float, float)
        ``(LO, HI)``.

    Raises
    ------
    ConfigError
        Not two numbers, not finite, ``LO > HI``, or below ``minimum``.
    """
    if isinstance(text, (tuple, list)):
        parts = list(text)
    else:
        parts = str(text).split(":")
    try:
        if len(parts) not in (1, 2):
            raise ValueError
        lo, hi = float(parts[0]), float(parts[-1])
    except (TypeError, ValueError):
        raise ConfigError(f"{option}: expected LO:HI or a single number, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"{option}: expected finite numbers, got {text!r}")
    if max(abs(lo), abs(hi)) > MAX_ABS:
        raise ConfigError(f"{option}: expected numbers within +-{MAX_ABS:g}, got {text!r}")
    if lo > hi:
        raise ConfigError(f"{option}: expected LO <= HI, got LO = {lo:g} > HI = {hi:g}")
    if minimum is not None and lo < minimum:
        raise ConfigError(f"{option}: expected values >= {minimum:g}, got LO = {lo:g}")
    return lo, hi


@dataclass(frozen=True)
class SweepSpec:
    """Every setting of a sweep (written to ``summary.json``; picklable for the workers).

    Attributes
    ----------
    controllers : tuple of str
        Controller presets (:data:`fnnsmc_cg.presets.CONTROLLERS`), each run on the same draws.
    robot : str or None
        ``--robot`` (None: the scenario's arm).
    scenario : str
        Scenario name or TOML path (default ``nominal``; ``sine`` with a robot).
    runs : int
        Runs per controller, >= 1.
    payload : (float, float) or None
        Range of the payload [kg] (None: the scenario's own).
    friction_scale, disturbance_scale : (float, float)
        Ranges of the scales [-] (default 1:1).
    q0_spread : float
        Half-width of the uniform initial position offset per joint [rad], >= 0.
    seed : int
        Seed; run ``i`` uses ``numpy.random.default_rng([seed, i])``.
    duration : float or None
        [s] per run (None: the scenario's).
    plant : {"toolkit", "mujoco"}
        The simulated arm: the toolkit's compiled closed loop, or the same arm in MuJoCo closed by the
        compiled controller step, run by run (:class:`fnnsmc_cg.sim.mujoco_plant.MujocoRollout`).
    Ts : float or None
        The controllers' sample time [s], their run-time parameter ``Ts``
        (:func:`fnnsmc_cg.export.with_sample_time`; None: their own).
    n_sub : int or None
        RK4 sub-steps of the plant per sample (None: :data:`~fnnsmc_cg.sim.simulate.DEFAULT_N_SUB`).
    effects : tuple of (str, str, value)
        ``(table, key, value)`` overrides of the scenario's ``[sensing]``, ``[actuation]``,
        ``[model_error]``, ``[limits]`` (:func:`fnnsmc_cg.sim.effects.with_effect_tables`), the
        same for every run (each setting compiles its own loop); list values as tuples.
    params : tuple of (str, tuple of float)
        ``(controller, run-time parameters)``: that controller's defaults replaced (``--params FILE``,
        :func:`fnnsmc_cg.export.with_params`; ``Ts`` above overrides the vector's Ts).
    build : tuple of (str, tuple of (str, str))
        ``(controller, ((keyword, value), ...))``: that controller built with these builder options
        (:func:`fnnsmc_cg.presets.controller_for`; a ``--params FILE``'s ``[for]`` build keys,
        :func:`fnnsmc_cg.params_file.build_options`: ``friction_ff``, ``compensation``), by
        :meth:`build_options`; an ablation of it runs on the loop so built.
    noise_scale : (float, float)
        With measurement noise: range of a factor of the noise standard deviation per run (default
        1:1), drawn from ``numpy.random.default_rng([seed, run, 1])``; every run has its own noise
        numbers (key ``(noise_seed, seed, run)``), so a sweep is also a Monte Carlo over them.
    dims : tuple of Dimension
        Sweep dimensions (``--param``; strings are parsed by :func:`parse_dimension`); grid
        dimensions are crossed (:attr:`n_cells` cells of ``runs`` runs each), random ones drawn per run.
    reference : str or None
        The controller the paired statistics compare every other one with (None: the first).
    bands : tuple of float or None
        Edges of the payload bands of the paired statistics [kg], increasing (None: four equal
        bands of the payload range, or one band when the payload is fixed).
    bootstrap : int
        Bootstrap resamples of the paired statistics (>= 100; default :data:`BOOTSTRAP`).
    """

    controllers: tuple
    robot: str | None = None
    scenario: str | None = None
    runs: int = 100
    payload: tuple | None = None
    friction_scale: tuple = (1.0, 1.0)
    disturbance_scale: tuple = (1.0, 1.0)
    q0_spread: float = 0.0
    seed: int = 0
    duration: float | None = None
    plant: str = "toolkit"
    Ts: float | None = None
    n_sub: int | None = None
    effects: tuple = ()
    noise_scale: tuple = (1.0, 1.0)
    params: tuple = ()
    build: tuple = ()
    dims: tuple = ()
    reference: str | None = None
    bands: tuple | None = None
    bootstrap: int = BOOTSTRAP

    def __post_init__(self):
        if isinstance(self.controllers, str):
            object.__setattr__(self, "controllers", (self.controllers,))
        if not self.controllers:
            raise ConfigError("controller: expected at least one controller, got none")
        object.__setattr__(self, "controllers", tuple(self.controllers))
        check_int("runs", self.runs, 1, ConfigError)
        if self.runs > MAX_RUNS:
            raise ConfigError(f"runs: expected at most {MAX_RUNS} runs per controller (MAX_RUNS: the per-run metrics "
                              f"are kept in memory), got {self.runs}")
        if self.q0_spread is not None and isinstance(self.q0_spread, (int, float)) and abs(self.q0_spread) > MAX_ABS:
            raise ConfigError(f"q0_spread: expected at most {MAX_ABS:g} [rad], got {self.q0_spread!r}")
        check_int("seed", self.seed, 0, ConfigError)
        if self.payload is not None:
            object.__setattr__(self, "payload", parse_range("payload", self.payload, 0.0))
        object.__setattr__(self, "friction_scale", parse_range("friction_scale", self.friction_scale, 0.0))
        object.__setattr__(self, "disturbance_scale", parse_range("disturbance_scale", self.disturbance_scale))
        q0s = self.q0_spread
        if isinstance(q0s, bool) or not isinstance(q0s, (int, float)) or not math.isfinite(q0s) or q0s < 0:
            raise ConfigError(f"q0_spread: expected a finite number >= 0 [rad], got {q0s!r}")
        if self.duration is not None and (not math.isfinite(self.duration) or self.duration <= 0):
            raise ConfigError(f"duration: expected a number > 0 [s], got {self.duration!r}")
        check_choice("plant", self.plant, PLANTS, ConfigError)
        if self.Ts is not None and (not math.isfinite(self.Ts) or self.Ts <= 0):
            raise ConfigError(f"Ts: expected a number > 0 [s], got {self.Ts!r}")
        if self.n_sub is not None:
            check_int("n_sub", self.n_sub, 1, ConfigError)
        object.__setattr__(self, "noise_scale", parse_range("noise_scale", self.noise_scale, 0.0))
        if isinstance(self.build, dict):
            object.__setattr__(self, "build", tuple(self.build.items()))
        try:
            build = tuple((str(c), tuple((str(k), str(v)) for k, v in (opts.items() if isinstance(opts, dict) else opts)))
                          for c, opts in self.build)
        except (TypeError, ValueError):
            raise ConfigError(f"build: expected (controller, ((keyword, value), ...)) pairs, got {self.build!r}") from None
        unknown = [c for c, _ in build if c not in self.controllers]
        if unknown:
            raise ConfigError(f"build: {unknown[0]!r} is not one of the sweep's controllers ({', '.join(self.controllers)})")
        object.__setattr__(self, "build", tuple((c, o) for c, o in build if o))
        eff = tuple((str(t), str(k), tuple(v) if isinstance(v, list) else v) for t, k, v in self.effects)
        object.__setattr__(self, "effects", eff)
        if isinstance(self.dims, (str, Dimension)):
            object.__setattr__(self, "dims", (self.dims,))
        dims = tuple(parse_dimension(d) for d in self.dims)
        names = [d.name for d in dims]
        for nm in names:
            if names.count(nm) > 1:
                raise ConfigError(f"--param {nm}: given more than once")
        object.__setattr__(self, "dims", dims)
        cells = 1
        for d in self.grid_dims:
            cells *= len(d.levels)
            if cells > MAX_CELLS:
                raise ConfigError(f"--param: expected at most {MAX_CELLS} grid cells (the product of the levels), got "
                                  f"more with {', '.join(x.name for x in self.grid_dims)}")
        loops = math.prod(len(d.levels) for d in dims if d.effect)
        if loops > MAX_LOOPS:
            raise ConfigError(f"--param: the effect dimensions make {loops} compiled loops per controller; expected at "
                              f"most {MAX_LOOPS} (MAX_LOOPS)")
        if dims and self.plant == "mujoco":
            raise ConfigError("--param: the MuJoCo plant runs run by run without the sensing, actuation and "
                              "model-error effects and without parameters per run; sweep dimensions need "
                              "--plant toolkit")
        if self.runs * cells > MAX_RUNS:
            raise ConfigError(f"runs: expected at most {MAX_RUNS} runs per controller (MAX_RUNS: the per-run metrics "
                              f"are kept in memory), got {self.runs} x {cells} grid cells")
        if self.reference is not None and self.reference not in self.controllers:
            raise ConfigError(f"reference: expected one of the sweep's controllers ({', '.join(self.controllers)}), "
                              f"got {self.reference!r}")
        if self.bands is not None:
            b = tuple(float(v) for v in self.bands)
            if len(b) < 2 or not all(math.isfinite(v) for v in b) or any(x >= y for x, y in zip(b, b[1:])):
                raise ConfigError(f"bands: expected two or more finite, increasing payload edges [kg], got {self.bands!r}")
            object.__setattr__(self, "bands", b)
        check_int("bootstrap", self.bootstrap, 100, ConfigError)

    def build_options(self, controller: str) -> dict:
        """The builder options of ``controller`` (:attr:`build`; ``{}``: the default build).

        Parameters
        ----------
        controller : str
            A controller of the sweep (or an ablation's base).

        Returns
        -------
        dict
            Keyword arguments for :func:`fnnsmc_cg.presets.controller_for`.
        """
        return dict(dict(self.build).get(controller, ()))

    @property
    def grid_dims(self) -> tuple:
        """The grid dimensions, in the order given (crossed; the last varies fastest)."""
        return tuple(d for d in self.dims if d.grid)

    @property
    def random_dims(self) -> tuple:
        """The dimensions drawn per run, in the order given."""
        return tuple(d for d in self.dims if not d.grid)

    @property
    def n_cells(self) -> int:
        """Cells of the grid (1 without grid dimensions)."""
        return math.prod(len(d.levels) for d in self.grid_dims)

    @property
    def total_runs(self) -> int:
        """Runs per controller: ``runs`` in each of the :attr:`n_cells` cells."""
        return self.runs * self.n_cells

    def cell_values(self, cell: int) -> dict:
        """The grid levels of cell ``cell``: ``{name: value}`` (mixed radix, the last dimension fastest).

        Parameters
        ----------
        cell : int
            ``0 <= cell < n_cells``.

        Returns
        -------
        dict
            One entry per grid dimension.
        """
        out, rest = {}, int(cell)
        for d in reversed(self.grid_dims):
            rest, i = divmod(rest, len(d.levels))
            out[d.name] = d.levels[i]
        return {d.name: out[d.name] for d in self.grid_dims}

    def cell_spec(self, cell: int) -> "SweepSpec":
        """The sweep of one cell's compiled loop: the cell's effect levels added to :attr:`effects`, no dimensions.

        Parameters
        ----------
        cell : int
            ``0 <= cell < n_cells``.

        Returns
        -------
        SweepSpec
            Equal for cells with the same effect levels (so they share the loop).
        """
        from dataclasses import replace

        extra = tuple((d.name.split(".")[0], d.name.split(".")[1], _effect_value(d.name, v))
                      for d, v in zip(self.grid_dims, self.cell_values(cell).values()) if d.effect)
        return replace(self, effects=self.effects + extra, dims=(), reference=None, bands=None)

    def effect_overrides(self) -> dict:
        """:attr:`effects` as ``{table: {key: value}}``."""
        out: dict = {}
        for table, key, value in self.effects:
            out.setdefault(table, {})[key] = list(value) if isinstance(value, tuple) else value
        return out

    @property
    def scenario_name(self) -> str:
        """The scenario actually run (``nominal``, or ``sine`` with a robot, when none is given)."""
        return self.scenario or ("nominal" if self.robot is None else "sine")


def _effect_value(name: str, v: float):
    """An effect level as the table wants it: a whole number for the integer keys.

    Parameters
    ----------
    name : str
        The effect key (``sensing.delay``).
    v : float
        The level.

    Returns
    -------
    int or float
        ``int(v)`` for a whole level of a delay or seed, else ``float(v)``.
    """
    if name in ("sensing.delay", "actuation.delay", "model_error.seed") and float(v).is_integer():
        return int(v)
    return float(v)


def draw_dims(spec: SweepSpec, run: int) -> dict:
    """The values of the random dimensions of run ``run`` (``default_rng([seed, run, 2])``, in order).

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    run : int
        Run index within a cell, >= 0.

    Returns
    -------
    dict
        ``{name: value}``; empty without random dimensions.
    """
    dims = spec.random_dims
    if not dims:
        return {}
    u = np.random.default_rng([spec.seed, run, 2]).random(len(dims))
    return {d.name: d.value(float(x)) for d, x in zip(dims, u)}


def draw_run(spec: SweepSpec, run: int, theta0, q0) -> tuple:
    """The parameters of run ``run``: ``(theta [payload, friction_scale, disturbance_scale], q0)``.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    run : int
        Run index, >= 0.
    theta0 : array-like, shape (3,)
        The scenario's own theta (its payload when ``spec.payload`` is None).
    q0 : array-like, shape (n,)
        The scenario's initial position [rad].

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``theta`` (3,) and the initial position (n,) [rad]; a function of ``(spec.seed, run)`` only.
    """
    rng = np.random.default_rng([spec.seed, run])
    u = rng.random(3 + len(q0))
    lo = np.array([spec.payload[0] if spec.payload else theta0[0], spec.friction_scale[0], spec.disturbance_scale[0]])
    hi = np.array([spec.payload[1] if spec.payload else theta0[0], spec.friction_scale[1], spec.disturbance_scale[1]])
    theta = lo + (hi - lo) * u[:3]
    q = np.asarray(q0, dtype=float) + spec.q0_spread * (2.0 * u[3:] - 1.0)
    return theta, q


# -- the worker side ---------------------------------------------------------------------------
#: Closed loops built in this process, by (controller, its registry entry, robot, scenario, duration).
_ROLLOUTS: dict = {}


def rollout_for(controller: str, spec: SweepSpec) -> BatchRollout:
    """The batch rollout of ``controller`` for the sweep ``spec`` (built once per process).

    Parameters
    ----------
    controller : str
        A controller preset.
    spec : SweepSpec
        The sweep.

    Returns
    -------
    BatchRollout
        Compiled (or found in the compile cache) on first use in this process.
    """
    from fnnsmc_cg.presets import CONTROLLERS

    # keyed by the registry entry too: a name registered again with another builder is built again
    key = (controller, CONTROLLERS.get(controller), spec.robot, spec.scenario_name, spec.duration, spec.plant, spec.Ts,
           spec.n_sub, spec.effects, spec.params, spec.build)
    if key not in _ROLLOUTS:
        from fnnsmc_cg.export import with_params, with_sample_time

        sc = with_effect_tables(get_scenario(spec.scenario_name, robot=spec.robot), spec.effect_overrides())
        ctrl = with_params(controller_for(controller, spec.robot if spec.robot is not None else sc.robot,
                                          **spec.build_options(controller)),
                           dict(spec.params).get(controller))
        if spec.plant == "mujoco":
            from fnnsmc_cg.sim.mujoco_plant import MujocoRollout  # MuJoCo (optional extra): only for that plant
            _ROLLOUTS[key] = MujocoRollout(with_sample_time(ctrl, spec.Ts), sc, duration=spec.duration, n_sub=spec.n_sub)
        else:
            _ROLLOUTS[key] = BatchRollout(with_sample_time(ctrl, spec.Ts), sc, duration=spec.duration, n_sub=spec.n_sub)
    return _ROLLOUTS[key]


def _columns(n: int) -> list:
    return [f"{name}[{j}]" for name in METRIC_NAMES for j in range(n)]


def _param_index(ctrl, name: str) -> list:
    """The entries of ``ctrl``'s parameter vector a dimension or setting ``name`` sets (a group: every joint).

    Parameters
    ----------
    ctrl : Controller
        A built controller.
    name : str
        A parameter (``Kp[1]``) or group (``Kp``) name.

    Returns
    -------
    list of int
        The indices into ``ctrl.param_names`` (empty: not a parameter of ``ctrl``).
    """
    names = tuple(ctrl.param_names) if ctrl.has_params else ()
    if name in names:
        return [names.index(name)]
    return [i for i, nm in enumerate(names) if nm.startswith(name + "[")]


#: Per process: (controller, cell spec, the loop) -> (p0, {dimension: indices}).
_PLANS: dict = {}


def controller_rollout(controller: str, spec: SweepSpec, cell: int = 0) -> tuple:
    """The compiled loop a controller of the sweep runs on in grid cell ``cell``, and its parameters.

    An ablation with a base (:func:`fnnsmc_cg.presets.ablation_of`) runs on its base's loop with
    its settings; every other controller on its own (:func:`rollout_for`).

    Parameters
    ----------
    controller : str
        A controller of the sweep.
    spec : SweepSpec
        The sweep.
    cell : int
        Grid cell (its effect levels choose the loop).

    Returns
    -------
    (BatchRollout, numpy.ndarray or None, dict)
        The loop, the controller's parameter vector (None: a step without run-time parameters) and,
        per parameter dimension that applies to it, the indices it sets.
    """
    from fnnsmc_cg.presets import CONTROLLERS, ablation_of

    cs = spec.cell_spec(cell)
    # the MuJoCo plant takes no parameters per run: an ablation runs its own step there (its
    # builder's defaults hold the settings), and parameter dimensions are refused (SweepSpec)
    base, settings = ablation_of(controller) if spec.plant != "mujoco" else (controller, ())
    ro = rollout_for(base, cs)            # its own cache: built once per process
    key = (controller, CONTROLLERS.get(controller), cs, tuple(d.name for d in spec.dims), id(ro))
    if key not in _PLANS:
        ctrl = ro.ctrl
        p0 = None
        fixed: set = set()
        # parameters per run only where something sets them (else the loop's own defaults, as before)
        if (settings or any(not d.effect for d in spec.dims)) and ctrl.has_params:
            p0 = np.array(ctrl.p0, dtype=float)
            for name, value in settings:
                p0[_param_index(ctrl, name)] = value
                fixed |= set(_param_index(ctrl, name))
        # an ablation's own settings win over a dimension (P = 0 stays 0 in fnnsmc_no_integral)
        index = {d.name: [i for i in _param_index(ctrl, d.param) if i not in fixed] for d in spec.dims
                 if not d.effect and d.only in (None, controller)}
        _PLANS[key] = (p0, {k: v for k, v in index.items() if v})
    return (ro, *_PLANS[key])


def check_dimensions(spec: SweepSpec) -> dict:
    """Check the sweep's dimensions before any work (nothing is compiled).

    Every parameter dimension must be a parameter of at least one controller, with every value
    (range ends or levels) inside that controller's valid range; every effect level must be a
    valid value of its key.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.

    Returns
    -------
    dict
        ``{dimension name: [controllers it applies to]}`` (effects: every controller).

    Raises
    ------
    ConfigError
        An unknown name (the message lists the valid ones), a value out of a controller's range,
        or a bad effect level (one line).
    """
    from fnnsmc_cg.presets import ablation_of, controller_for
    from fnnsmc_cg.sim.effects import scenario_controller

    sc = get_scenario(spec.scenario_name, robot=spec.robot)
    arm = spec.robot if spec.robot is not None else sc.robot
    ctrls, fixed = {}, {}
    for c in spec.controllers:
        base, settings = ablation_of(c)
        ctrl = scenario_controller(controller_for(base, arm, **spec.build_options(base)), sc)
        ctrls[c] = ctrl
        fixed[c] = {i for name, _ in settings for i in _param_index(ctrl, name)}
    applies: dict = {}
    for d in spec.dims:
        if d.effect:
            table, key = d.name.split(".")
            for v in d.levels:
                try:
                    with_effect_tables(sc, {**spec.effect_overrides(),
                                            table: {**spec.effect_overrides().get(table, {}), key: _effect_value(d.name, v)}})
                except ConfigError as err:
                    raise ConfigError(f"--param {d.name}={v:g}: {str(err).split(': ', 1)[-1]}") from None
            applies[d.name] = list(spec.controllers)
            continue
        if d.only is not None and d.only not in ctrls:
            raise ConfigError(f"--param {d.name}: {d.only!r} is not one of the sweep's controllers "
                              f"({', '.join(spec.controllers)})")
        known = [c for c, ctrl in ctrls.items() if _param_index(ctrl, d.param) and d.only in (None, c)]
        # an ablation's own settings win: a dimension of only those entries does not apply to it
        hit = [c for c in known if set(_param_index(ctrls[c], d.param)) - fixed[c]]
        if not known:
            valid = []
            for ctrl in ctrls.values():
                for nm in (ctrl.param_names if ctrl.has_params else ()):
                    if nm == "Ts":
                        continue
                    valid += [nm.split("[")[0], nm] if "[" in nm else [nm]
            raise ConfigError(f"--param {d.name}: not a run-time parameter of {d.only or ', '.join(spec.controllers)}; "
                              f"valid: "
                              f"{', '.join(dict.fromkeys(valid))}, or an effect {', '.join(EFFECT_DIMS)}")
        for c in hit:
            ctrl = ctrls[c]
            for i in set(_param_index(ctrl, d.param)) - fixed[c]:
                lo, hi = float(ctrl.param_lo[i]), float(ctrl.param_hi[i])
                opn = bool(ctrl.param_lo_open[i]) if len(ctrl.param_lo_open) else False
                for v in (d.levels if d.grid else (d.lo, d.hi)):
                    if v > hi or v < lo or (opn and v == lo):
                        raise ConfigError(f"--param {d.name}: {v:g} is outside the range of {ctrl.param_names[i]} of "
                                          f"{c}: {'(' if opn else '['}{lo:g}, {hi:g}]")
        applies[d.name] = hit
    return applies


_NOISY: dict = {}


def _noisy(spec: SweepSpec) -> bool:
    """Whether some cell of the sweep has measurement noise (then the CSV has the noise_scale column).

    Parameters
    ----------
    spec : SweepSpec
        The sweep.

    Returns
    -------
    bool
        True when the scenario, the effect options or a ``sensing.noise`` level give noise somewhere.
    """
    if spec in _NOISY:
        return _NOISY[spec]
    import itertools

    sc = get_scenario(spec.scenario_name, robot=spec.robot)
    eff = [d for d in spec.grid_dims if d.effect]
    out = False
    for levels in itertools.product(*(d.levels for d in eff)):   # the distinct loops only
        over = spec.effect_overrides()
        for d, v in zip(eff, levels):
            table, key = d.name.split(".")
            over.setdefault(table, {})[key] = _effect_value(d.name, v)
        se = with_effect_tables(sc, over).sensing
        if se is not None and se.noise and any(se.noise):
            out = True
            break
    _NOISY[spec] = out
    return out


def run_block(controller: str, spec: SweepSpec, runs) -> list:
    """Simulate the runs ``runs`` of ``controller`` and return one row of values per run.

    Parameters
    ----------
    controller : str
        A controller of the sweep.
    spec : SweepSpec
        The sweep.
    runs : sequence of int
        Run indices over all cells (``cell * spec.runs + r``; without grid dimensions the run ``r``).

    Returns
    -------
    list of list of float
        Per run: ``[payload, friction_scale, disturbance_scale, q0[0..n-1], (noise_scale), (the
        dimensions' values), diverged, max_abs_error, every metric per joint]`` (the CSV's columns
        after ``controller, seed, (cell), run``).  A run
        diverged (1.0) when a sample is not finite, a joint's error exceeds
        :data:`fnnsmc_cg.sim.simulate.DIVERGED_ERROR` or a torque :data:`~fnnsmc_cg.sim.simulate.DIVERGED_TORQUE`
        (the bounds of :func:`~fnnsmc_cg.sim.simulate.simulate`); its metrics are then ``inf``
        (unbounded, as :func:`~fnnsmc_cg.sim.metrics.compute_metrics` reports a diverged run).
    """
    runs = [int(g) for g in runs]
    out = {}
    by_cell: dict = {}
    for g in runs:
        by_cell.setdefault(g // spec.runs, []).append(g)
    noisy = _noisy(spec) if spec.dims else None
    for cell, glob in by_cell.items():
        for g, row in zip(glob, _run_cell(controller, spec, cell, [g % spec.runs for g in glob], noisy)):
            out[g] = row
    return [out[g] for g in runs]


def _run_cell(controller: str, spec: SweepSpec, cell: int, runs: list, noisy) -> list:
    """The rows of the runs ``runs`` (indices within the cell) of one grid cell.

    Parameters
    ----------
    controller : str
        A controller of the sweep.
    spec : SweepSpec
        The sweep.
    cell : int
        The grid cell.
    runs : list of int
        Run indices within the cell.
    noisy : bool or None
        Whether the CSV has the noise_scale column (None: whether this loop has noise).

    Returns
    -------
    list of list of float
        The rows of :func:`run_block`.
    """
    if spec.dims:
        ro, p0, index = controller_rollout(controller, spec, cell)
    else:                      # no dimensions: the sweep as before (an ablation on its base's loop)
        ro, p0, index = controller_rollout(controller, spec, 0)
    n = ro.ctrl.n
    draws = [draw_run(spec, r, ro.theta0, ro.scenario.q0) for r in runs]
    theta = np.array([d[0] for d in draws])
    x0 = np.array([np.r_[d[1], ro.scenario.qdot0] for d in draws])
    cell_vals = spec.cell_values(cell)
    dim_vals = [{**cell_vals, **draw_dims(spec, r)} for r in runs]
    params = None
    if p0 is not None and (index or not np.array_equal(p0, ro.ctrl.p0)):
        params = np.tile(p0, (len(runs), 1))
        for b, vals in enumerate(dim_vals):
            for name, idx in index.items():
                params[b, idx] = vals[name]
    lo, hi = spec.noise_scale
    scale = [lo + (hi - lo) * float(np.random.default_rng([spec.seed, r, 1]).random()) for r in runs]
    extra = {} if params is None else {"params": params}     # (the MuJoCo plant takes none)
    if ro.nt > 1:        # measurement noise: its own numbers and a drawn scale per run
        res = ro.run(theta=theta, x0=x0, **extra,
                     noise_keys=[(ro.effects.noise_seed, spec.seed, r) for r in runs], noise_scale=scale)
    else:
        res = ro.run(theta=theta, x0=x0, **extra)
    with_noise = (ro.nt > 1) if noisy is None else noisy
    rows, ok, tails = [], [], []
    with np.errstate(all="ignore"):       # a diverged run's inf/nan is reported, not an error
        for b in range(len(runs)):
            e = res.q_des - res.q[b]
            finite = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(res.tau[b])))
            max_err = float(np.max(np.abs(e))) if finite else math.inf
            diverged = not finite or max_err > DIVERGED_ERROR or float(np.max(np.abs(res.tau[b]))) > DIVERGED_TORQUE
            rows.append([*theta[b], *draws[b][1], *([scale[b]] if with_noise else []),
                         *(dim_vals[b][d.name] for d in spec.dims), float(diverged), max_err])
            tails.append([math.inf] * (len(METRIC_NAMES) * n))
            if not diverged:
                ok.append(b)
    if ok:
        # every metric is per column: one call over the runs side by side (run b's joints are
        # columns b n .. b n + n - 1) gives each run's values, with NumPy's loops over all of them
        e = np.concatenate([res.q_des - res.q[b] for b in ok], axis=1)
        u = np.concatenate([res.tau[b] for b in ok], axis=1)
        m = metrics_from_signals(res.t, e, u, res.Ts)
        for i, b in enumerate(ok):
            tails[b] = [v for name in METRIC_NAMES for v in getattr(m, name)[i * n:(i + 1) * n]]
    rows = [r + t for r, t in zip(rows, tails)]
    return rows


# -- executors ---------------------------------------------------------------------------------
#: How long to wait for a dask scheduler given by address.
SCHEDULER_TIMEOUT = "10s"
#: Deadlines of the remote waits of a dask sweep [s] (the deadline rule, :mod:`symbolic.outputs`):
#: the connection to the scheduler (its own timeout plus this grace: a listener that accepts and never
#: answers), the first worker to join, and each block of runs (building and compiling on a worker
#: included).  Each ends in one line (ConfigError), never a hang.
CONNECT_GRACE = 5.0
WORKER_TIMEOUT = 30.0
BLOCK_TIMEOUT = 900.0


def _seconds(text) -> float:
    """``"10s"`` or a number -> seconds.

    Parameters
    ----------
    text : str or float
        A duration.

    Returns
    -------
    float
        Seconds.
    """
    text = str(text).strip()
    return float(text[:-1]) if text.endswith("s") else float(text)


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0][:200]}" if text else type(err).__name__


def connect_client(distributed, address: str):
    """``distributed.Client(address)`` with a hard deadline (:data:`SCHEDULER_TIMEOUT` + :data:`CONNECT_GRACE`).

    The client is made in a daemon thread: a peer that accepts the connection but never answers,
    or answers with garbage (a frame length of 2^62 bytes), ends in one ConfigError line.

    Parameters
    ----------
    distributed : module
        ``dask.distributed``.
    address : str
        The scheduler (``tcp://host:8786``).

    Returns
    -------
    distributed.Client
        A connected client.

    Raises
    ------
    ConfigError
        No dask scheduler answered at ``address`` within the deadline, or the connection failed.
    """
    box: dict = {}

    def make():
        try:
            box["client"] = distributed.Client(address, timeout=SCHEDULER_TIMEOUT)
        except BaseException as err:            # noqa: BLE001 - reported in the caller's thread, one line
            box["error"] = err

    deadline = _seconds(SCHEDULER_TIMEOUT) + CONNECT_GRACE
    thread = threading.Thread(target=make, name="fnnsmc-dask-connect", daemon=True)
    thread.start()
    thread.join(deadline)
    if thread.is_alive():
        raise ConfigError(f"scheduler: no dask scheduler answered at {address!r} within {deadline:g} s "
                          f"(something accepted the connection but did not speak the dask protocol)")
    if "error" in box:
        raise ConfigError(f"scheduler: cannot reach the dask scheduler {address!r} ({_first_line(box['error'])})")
    return box["client"]


class _Executors:
    """The Executor of a sweep: :meth:`connect` (the dask client, before any work, so an unreachable
    scheduler is reported at once), then ``with ... as ex`` (and its cleanup).

    Parameters
    ----------
    kind : {"local", "dask"}
        The executor.
    workers : int
        Local processes, or LocalCluster workers.
    scheduler : str or None
        A dask scheduler's address.
    client : distributed.Client, optional
        An existing dask client (not closed here).
    """

    def __init__(self, kind: str, workers: int, scheduler: str | None, client=None):
        self.kind, self.workers, self.scheduler = kind, workers, scheduler
        self.client = client
        self.own_client = client is None
        self.executor = None
        if kind == "local":
            self.description = "local, this process" if workers == 1 else f"local, {workers} processes"
        elif client is not None:
            self.description = "dask, the given client"
        elif scheduler:
            self.description = f"dask, scheduler {scheduler}"
        else:
            self.description = f"dask, LocalCluster of {workers} processes"

    def connect(self) -> None:
        if self.kind != "dask" or self.client is not None:
            return
        try:
            import distributed  # optional extra [distributed]: only for --executor dask
        except ImportError:
            raise ImportError("--executor dask needs dask.distributed: pip install 'dask[distributed]>=2024.1'") from None
        if self.scheduler:
            self.client = connect_client(distributed, self.scheduler)
        else:
            cluster = distributed.LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                               dashboard_address=None)
            self.client = distributed.Client(cluster)

    def wait_for_workers(self) -> None:
        """A dask sweep needs a worker: one must join within :data:`WORKER_TIMEOUT` (one line otherwise)."""
        if self.kind != "dask" or self.client is None:
            return
        try:
            self.client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
        except Exception as err:                # distributed raises TimeoutError (or OSError when the scheduler went away)
            raise ConfigError(f"scheduler: no dask worker joined {self.description} within {WORKER_TIMEOUT:g} s "
                              f"({_first_line(err)})") from None

    def result(self, fut, what: str):
        """``fut.result()``; for dask with the deadline :data:`BLOCK_TIMEOUT` (one line on expiry).

        Parameters
        ----------
        fut : concurrent.futures.Future
            A submitted block.
        what : str
            What the block is, for the message.

        Returns
        -------
        object
            The block's result.

        Raises
        ------
        ConfigError
            A dask block not done within :data:`BLOCK_TIMEOUT`.
        """
        if self.kind != "dask":
            return fut.result()
        try:
            return fut.result(timeout=BLOCK_TIMEOUT)
        except cf.TimeoutError:
            raise ConfigError(f"dask: {what} was not done within {BLOCK_TIMEOUT:g} s on {self.description} (are its "
                              f"workers reachable from the scheduler?)") from None

    def __enter__(self) -> cf.Executor:
        if self.kind == "local":
            if self.workers == 1:
                self.executor = cf.ThreadPoolExecutor(max_workers=1)
            else:
                # fork: the children inherit the closed loops built (and compiled) by the parent
                ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() \
                    else None
                self.executor = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                                       initializer=exit_with_parent, initargs=(os.getpid(),))
            return self.executor
        self.connect()
        self.executor = self.client.get_executor()
        return self.executor

    def close(self) -> None:
        if self.executor is not None and self.kind == "local":
            self.executor.shutdown(wait=True)
        if self.client is not None and self.own_client:
            cluster = self.client.cluster if self.scheduler is None else None
            self.client.close()
            if cluster is not None:
                cluster.close()
            self.client = None

    def __exit__(self, *exc):
        self.close()
        return False


@dataclass
class SweepResult:
    """What a sweep produced.

    Attributes
    ----------
    spec : SweepSpec
    table : dict
        ``{controller: {metric: {"q05": .., "q50": .., "q95": .., "max": ..} per joint, "diverged": k}}``.
    csv_path, json_path, plot_path : pathlib.Path or None
    elapsed : float
        Wall time [s] (building and compiling included).
    build_time : float
        Wall time of building / compiling the closed loops in this process [s].
    executor : str
        The executor that ran the blocks.
    per_run_metrics : dict
        ``{controller: {column: array of total_runs}}``: the kept columns (payload, diverged, the
        table's metrics per joint), run ``cell * runs + r`` at index ``cell * runs + r``.
    applies : dict
        ``{dimension: [controllers it applies to]}`` (:func:`check_dimensions`).
    paired : list of dict
        The paired statistics (:func:`paired_stats`).
    random_inputs : list of dict
        Every randomised input of the sweep (:func:`random_inputs`).
    """

    spec: SweepSpec
    table: dict
    csv_path: Path | None
    json_path: Path | None
    plot_path: Path | None
    elapsed: float
    build_time: float
    executor: str
    per_run_metrics: dict = field(default_factory=dict)
    applies: dict = field(default_factory=dict)
    paired: list = field(default_factory=list)
    random_inputs: list = field(default_factory=list)


def _quantiles(v: np.ndarray) -> dict:
    # no interpolation: a diverged run's inf stays inf (inf - inf would give nan)
    q = np.nanquantile(v, QUANTILES, method="inverted_cdf") if v.size else np.full(len(QUANTILES), math.nan)
    return {"q05": float(q[0]), "q50": float(q[1]), "q95": float(q[2]), "max": float(q[3])}


def run_sweep(spec: SweepSpec, *, executor: str = "local", workers: int = 1, scheduler: str | None = None,
              client=None, out=None, progress: bool | None = None, plot: bool = True) -> SweepResult:
    """Run the sweep ``spec`` and write ``sweep.csv``, ``summary.json`` and ``sweep.png`` to ``out``.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    executor : {"local", "dask"}
        Local processes or a dask client.
    workers : int
        Processes (local) or LocalCluster workers (dask without ``scheduler``), >= 1.
    scheduler : str, optional
        Address of a running dask scheduler (``tcp://host:8786``); dask only.
    client : distributed.Client, optional
        An existing dask client to use (dask only; not closed here).
    out : path-like, optional
        Output directory (created); None: nothing written.
    progress : bool, optional
        A tqdm bar on stderr (default: when stderr is a terminal).
    plot : bool
        Write ``sweep.png`` (matplotlib) when ``out`` is given.

    Returns
    -------
    SweepResult
        The table, the paired statistics, the per-run metrics and the paths written.

    Raises
    ------
    ConfigError
        Unknown executor, ``workers < 1``, a scheduler for the local executor, an unreachable
        scheduler, or bad settings of the controllers / robot / scenario.
    CompilerError
        No working C compiler (a sweep in the VM would be silently slow).

    Notes
    -----
    The three files are one unit (:func:`symbolic.outputs.together`): they are written to
    temporary names and renamed into ``out`` at the end, so an interrupted or failed sweep leaves
    the previous sweep's files as they were and none of its own; an output name that cannot be
    written (a directory, a link) is refused before any run.
    """
    if out is not None:                   # before any work: a directory or a link where an output belongs
        for name in OUTPUT_NAMES:
            outputs.check_target(outputs.output_dir(out, "out", create=False) / name, "out")
    with outputs.together():              # sweep.csv, summary.json, sweep.png: all of them or none
        return _run_sweep(spec, executor=executor, workers=workers, scheduler=scheduler, client=client, out=out,
                          progress=progress, plot=plot)


def _run_sweep(spec: SweepSpec, *, executor, workers, scheduler, client, out, progress, plot) -> SweepResult:
    """The body of :func:`run_sweep` (inside its unit of outputs).

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    executor, workers, scheduler, client, out, progress, plot
        As :func:`run_sweep`.

    Returns
    -------
    SweepResult
        As :func:`run_sweep`.
    """
    t0 = time.perf_counter()
    if executor not in EXECUTORS:
        raise ConfigError(f"executor: expected one of {', '.join(EXECUTORS)}, got {executor!r}")
    workers = check_int("workers", workers, 1, ConfigError)
    if workers > MAX_WORKERS:
        raise ConfigError(f"workers: expected at most {MAX_WORKERS}, got {workers}")
    if scheduler is None and client is None:    # local processes or a LocalCluster: never more than cores or
        # blocks to run (the results do not change)
        workers = min(workers, os.cpu_count() or 1, len(spec.controllers) * spec.n_cells * -(-spec.runs // BLOCK))
    if (scheduler is not None or client is not None) and executor != "dask":
        raise ConfigError(f"scheduler: only with --executor dask, got the executor {executor!r}")
    pool = _Executors(executor, workers, scheduler, client)
    fh = bar = None
    files = contextlib.ExitStack()
    try:
        pool.connect()
        pool.wait_for_workers()
        # build (and compile) in this process: checks the settings before any worker starts, and
        # the forked local workers inherit the result
        applies = check_dimensions(spec) if spec.dims else {}
        # every distinct loop of every controller (one per effect level), before the workers fork
        loops = {}
        for cell in range(spec.n_cells):
            cs = spec.cell_spec(cell)
            for c in spec.controllers:
                if (c, cs) not in loops:
                    loops[(c, cs)] = controller_rollout(c, spec, cell)[0]
        build_time = time.perf_counter() - t0
        first = next(iter(loops.values()))
        n = first.ctrl.n
        noisy = _noisy(spec) if spec.dims else first.nt > 1
        lead = ["controller", "seed", *(["cell"] if spec.grid_dims else []), "run"]
        head = [*lead, "payload", "friction_scale", "disturbance_scale",
                *[f"q0[{j}]" for j in range(n)], *(["noise_scale"] if noisy else []), *(d.name for d in spec.dims),
                "diverged", "max_abs_error", *_columns(n)]
        # the columns kept in memory (a few floats per run) for the quantile table and the plot
        keep = {k: head.index(k) - len(lead) for k in ["payload", "diverged", "max_abs_error",
                                                        *(f"{m}[{j}]" for m in TABLE_METRICS for j in range(n))]}
        total = spec.total_runs
        kept = {c: {k: np.empty(total) for k in keep} for c in spec.controllers}
        out_dir = None if out is None else Path(out)
        if out_dir is not None:
            outputs.output_dir(out_dir, "out")
        csv_path = None if out_dir is None else out_dir / "sweep.csv"
        show = sys.stderr.isatty() if progress is None else progress
        from tqdm import tqdm  # progress bar: only imported for a sweep
        bar = tqdm(total=total * len(spec.controllers), disable=not show, unit="run", desc="sweep",
                   file=sys.stderr)
        # blocks never cross a cell (one loop per block)
        blocks = iter([(c, list(range(k * spec.runs + a, k * spec.runs + min(a + BLOCK, spec.runs))))
                       for c in spec.controllers for k in range(spec.n_cells) for a in range(0, spec.runs, BLOCK)])
        fh = None if csv_path is None else files.enter_context(outputs.atomic_open(csv_path, "w", newline=""))
        writer = None if fh is None else csv.writer(fh)
        if writer:
            writer.writerow(head)
        with pool as ex:
            pending: deque = deque()
            for blk in blocks:   # a bounded window of blocks in flight: memory does not grow with N
                pending.append((blk, ex.submit(run_block, blk[0], spec, blk[1])))
                if len(pending) >= max(2, 3 * workers):
                    break
            while pending:
                (c, runs), fut = pending.popleft()
                rows = pool.result(fut, f"the block of runs {runs[0]}..{runs[-1]} of {c}")  # in submission order
                nxt = next(blocks, None)
                if nxt is not None:
                    pending.append((nxt, ex.submit(run_block, nxt[0], spec, nxt[1])))
                for g, row in zip(runs, rows):
                    for k, i in keep.items():
                        kept[c][k][g] = row[i]
                    if writer:
                        cell, r = divmod(g, spec.runs)
                        writer.writerow([c, spec.seed, *([cell] if spec.grid_dims else []), r,
                                         *(repr(float(v)) for v in row)])
                bar.update(len(runs))
    finally:
        pool.close()
        if bar is not None:
            bar.close()
        files.close()               # the CSV's temporary file: renamed with the others at the end, or removed
    table = {}
    for c in spec.controllers:
        k = kept[c]
        table[c] = {"diverged": int(k["diverged"].sum()),
                    **{f"{m}[{j}]": _quantiles(k[f"{m}[{j}]"]) for m in TABLE_METRICS for j in range(n)}}
    result = SweepResult(spec=spec, table=table, csv_path=csv_path, json_path=None, plot_path=None,
                         elapsed=0.0, build_time=build_time, executor=pool.description,
                         per_run_metrics=kept, applies=applies)
    result.paired = paired_stats(result)
    result.random_inputs = random_inputs(spec, noisy, first)
    elapsed = result.elapsed = time.perf_counter() - t0
    if out_dir is not None:
        doc = {"settings": {**asdict(spec), "scenario": spec.scenario_name, "executor": executor,
                            "workers": workers, "scheduler": scheduler, "block": BLOCK,
                            "rng": "numpy.random.default_rng([seed, run])",
                            "payload_meaning": ("kg added to each link (Section IV.B)" if first.scenario.robot is None
                                                else "kg point mass at the flange"),
                            "diverged_error": DIVERGED_ERROR, "diverged_torque": DIVERGED_TORQUE},
               "samples_per_run": first.N, "Ts": first.Ts, "elapsed_s": elapsed, "build_s": build_time,
               "random_inputs": result.random_inputs,
               "dimensions": [{"name": d.name, "kind": "effect (compiled)" if d.effect else "run-time parameter",
                               "sampling": d.describe(), "applies_to": applies.get(d.name, [])} for d in spec.dims],
               "cells": [spec.cell_values(k) for k in range(spec.n_cells)] if spec.grid_dims else None,
               "quantiles": table, "paired": result.paired}
        result.json_path = write_json(out_dir / "summary.json", doc) or out_dir / "summary.json"
        if plot:
            result.plot_path = plot_sweep(result, out_dir / "sweep.png")
    return result


def payload_bands(spec: SweepSpec) -> tuple:
    """The payload bands of the paired statistics: ``((lo, hi), ...)`` [kg].

    Parameters
    ----------
    spec : SweepSpec
        Its :attr:`~SweepSpec.bands`, else four equal bands of its payload range (one band for a
        fixed payload or the scenario's own).

    Returns
    -------
    tuple of (float, float)
        A run belongs to ``[lo, hi)``, the last band to ``[lo, hi]``.
    """
    if spec.bands is not None:
        e = spec.bands
    elif spec.payload is not None and spec.payload[1] > spec.payload[0]:
        e = tuple(_level(v) for v in np.linspace(spec.payload[0], spec.payload[1], 5))
    else:
        return ((-math.inf, math.inf),)
    return tuple(zip(e[:-1], e[1:]))


def _in_band(p: np.ndarray, band: tuple, last: bool) -> np.ndarray:
    lo, hi = band
    return (p >= lo) & ((p <= hi) if last else (p < hi))


def paired_stats(result: SweepResult, metric: str = "rms_error") -> list:
    """Paired statistics of every controller against the reference, per grid cell, payload band and joint.

    Runs are paired by their index (same cell, same draws: payload, friction, disturbance, initial
    offset, noise numbers, random parameters).  For a controller A and the reference R on the pairs
    of a cell and band: ``d = metric_A - metric_R`` per run (a diverged run's metric is ``inf``; a
    pair where both diverged has no difference and is left out of the median and the interval, and
    counted).

    Parameters
    ----------
    result : SweepResult
        A finished sweep (its :attr:`~SweepResult.per_run_metrics`).
    metric : str
        A metric of :data:`TABLE_METRICS` (default the RMS tracking error).

    Returns
    -------
    list of dict
        One row per cell, band, controller other than the reference, joint: ``cell`` (the grid
        levels), ``band`` ``[lo, hi]`` [kg], ``controller``, ``reference``, ``joint`` (1-based),
        ``n`` (pairs), ``median`` and ``median_reference`` (of each one's metric), ``median_diff``
        (of ``d``), ``ci95`` (percentile bootstrap of ``median_diff``, ``spec.bootstrap`` resamples,
        ``default_rng([seed, 3, cell, band, controller, joint])``), ``frac_below`` (fraction of the
        pairs with ``A < R``), ``both_diverged``; and one row per cell, band and joint for the
        reference itself (``median`` only).

    Raises
    ------
    ConfigError
        ``metric`` is not one of :data:`TABLE_METRICS`.
    """
    check_choice("metric", metric, TABLE_METRICS, ConfigError)
    spec, kept = result.spec, result.per_run_metrics
    ref = spec.reference or spec.controllers[0]
    n = sum(1 for k in kept[ref] if k.startswith(f"{metric}["))
    bands = payload_bands(spec)
    rows = []
    for cell in range(spec.n_cells):
        sl = slice(cell * spec.runs, (cell + 1) * spec.runs)
        payload = kept[ref]["payload"][sl]
        cv = spec.cell_values(cell)
        for bi, band in enumerate(bands):
            mask = _in_band(payload, band, bi == len(bands) - 1)
            bl = [None if not math.isfinite(band[0]) else band[0], None if not math.isfinite(band[1]) else band[1]]
            for j in range(n):
                r = kept[ref][f"{metric}[{j}]"][sl][mask]
                rows.append({"cell": cv, "band": bl, "controller": ref, "reference": ref, "joint": j + 1,
                             "n": int(r.size), "median": float(np.median(r)) if r.size else math.nan})
                for ci, c in enumerate(spec.controllers):
                    if c == ref:
                        continue
                    a = kept[c][f"{metric}[{j}]"][sl][mask]
                    with np.errstate(invalid="ignore"):
                        d = a - r
                    both = ~np.isfinite(a) & ~np.isfinite(r)
                    dd = d[~both]
                    row = {"cell": cv, "band": bl, "controller": c, "reference": ref, "joint": j + 1,
                           "n": int(a.size), "median": float(np.median(a)) if a.size else math.nan,
                           "median_reference": float(np.median(r)) if r.size else math.nan,
                           "median_diff": math.nan, "ci95": [math.nan, math.nan],
                           "frac_below": float(np.mean(a < r)) if a.size else math.nan,
                           "both_diverged": int(both.sum())}
                    if dd.size:
                        rng = np.random.default_rng([spec.seed, 3, cell, bi, ci, j])
                        idx = rng.integers(0, dd.size, (spec.bootstrap, dd.size))
                        boot = np.median(dd[idx], axis=1)
                        lo, hi = np.quantile(boot, [0.025, 0.975], method="inverted_cdf")
                        row.update(median_diff=float(np.median(dd)), ci95=[float(lo), float(hi)])
                    rows.append(row)
    return rows


def paired_table(result: SweepResult, joint: int | None = None) -> str:
    """The paired statistics as Markdown: one row per cell, payload band, controller and joint.

    Parameters
    ----------
    result : SweepResult
        A finished sweep.
    joint : int, optional
        Only this joint (1-based); None: every joint.

    Returns
    -------
    str
        Columns: the grid levels, band [kg], controller, joint, runs, median RMS [rad], median of the
        paired difference against the reference with its bootstrap 95 % interval, and the fraction of
        runs below the reference; no trailing newline.
    """
    rows = result.paired or paired_stats(result)
    grid = [d.name for d in result.spec.grid_dims]
    ref = result.spec.reference or result.spec.controllers[0]
    head = [*grid, "payload [kg]", "controller", "joint", "runs", "median RMS [rad]",
            f"median diff vs {ref} [95 % CI]", f"runs below {ref}"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        if joint is not None and r["joint"] != joint:
            continue
        b = r["band"]
        band = "all" if b[0] is None and b[1] is None else f"{b[0]:g}-{b[1]:g}"
        if r["controller"] == r["reference"]:
            diff, below = "(reference)", ""
        else:
            lo, hi = r["ci95"]
            diff = f"{r['median_diff']:+.3g} [{lo:+.3g}, {hi:+.3g}]"
            below = f"{100 * r['frac_below']:.0f} %"
        lines.append("| " + " | ".join([*(f"{r['cell'][g]:g}" for g in grid), band, r["controller"], str(r["joint"]),
                                         str(r["n"]), f"{r['median']:.4g}", diff, below]) + " |")
    return "\n".join(lines)


def random_inputs(spec: SweepSpec, noisy: bool, rollout=None) -> list:
    """Every randomised input of the sweep, named: what it is, how it is drawn, from which generator.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    noisy : bool
        Whether some cell has measurement noise.
    rollout : BatchRollout, optional
        A loop of the sweep (for the scenario's own payload and model error).

    Returns
    -------
    list of dict
        ``{"name", "random" (bool), "sampling", "generator"}`` per input; a fixed input is listed
        with ``random`` False (so the reader sees it was not varied).
    """
    out = []

    def add(name, lo, hi, unit, draw):
        rnd = hi > lo
        out.append({"name": name, "random": bool(rnd),
                    "sampling": f"uniform [{lo:g}, {hi:g}]{unit}" if rnd else f"fixed {lo:g}{unit}",
                    "generator": f"numpy.random.default_rng([seed, run]), draw {draw}" if rnd else None})
    p0 = float(rollout.theta0[0]) if rollout is not None else 0.0
    pl = spec.payload or (p0, p0)
    add("payload", pl[0], pl[1], " kg", 0)
    add("friction_scale", *spec.friction_scale, "", 1)
    add("disturbance_scale", *spec.disturbance_scale, "", 2)
    out.append({"name": "q0 offset", "random": spec.q0_spread > 0,
                "sampling": f"uniform [-{spec.q0_spread:g}, {spec.q0_spread:g}] rad per joint" if spec.q0_spread > 0
                else "fixed 0 rad", "generator": "numpy.random.default_rng([seed, run]), draws 3..3+n-1"
                if spec.q0_spread > 0 else None})
    if noisy:
        seed = rollout.effects.noise_seed if rollout is not None and rollout.effects is not None else 0
        out.append({"name": "measurement noise numbers", "random": True,
                    "sampling": "Gaussian, the [sensing] noise standard deviation times noise_scale",
                    "generator": f"symbolic.control.sensing.noise_into, key (noise_seed = {seed}, seed, run)"})
        lo, hi = spec.noise_scale
        out.append({"name": "noise_scale", "random": hi > lo,
                    "sampling": f"uniform [{lo:g}, {hi:g}]" if hi > lo else f"fixed {lo:g}",
                    "generator": "numpy.random.default_rng([seed, run, 1])" if hi > lo else None})
    me = [d for d in spec.grid_dims if d.name.startswith("model_error.")]
    sc = rollout.scenario if rollout is not None else None
    mes = getattr(sc, "model_error", None)
    if mes is not None or me:
        seeds = next((d.levels for d in me if d.name == "model_error.seed"), None)
        out.append({"name": "model error draws", "random": True,
                    "sampling": "relative errors uniform in [-inertial, inertial] and [-friction, friction] per "
                                "parameter (symbolic.model.mismatch.with_model_error)",
                    "generator": (f"model_error.seed in the grid: {', '.join(f'{v:g}' for v in seeds)}" if seeds else
                                  f"model_error.seed = {mes.seed if mes is not None else 0}: one mismatched plant for "
                                  f"every run (vary it with --param model_error.seed=0,1,2)")})
    for k, d in enumerate(spec.random_dims):
        out.append({"name": d.name, "random": d.hi > d.lo, "sampling": d.describe().split(": ", 1)[1],
                    "generator": f"numpy.random.default_rng([seed, run, 2]), draw {k}"})
    for d in spec.grid_dims:
        out.append({"name": d.name, "random": False,
                    "sampling": d.describe().split(": ", 1)[1] + " (crossed: every run in every level)",
                    "generator": None})
    return out


def quantile_table(result: SweepResult) -> str:
    """The quantile table as Markdown: one row per controller, metric and joint.

    Parameters
    ----------
    result : SweepResult
        A finished sweep.

    Returns
    -------
    str
        Columns controller, metric, q05, median, q95, max, diverged runs; no trailing newline.
    """
    lines = [f"| controller | metric | 5 % | median | 95 % | max | diverged / {result.spec.total_runs} |",
             "|---|---|---|---|---|---|---|"]
    for c, tab in result.table.items():
        for key, q in tab.items():
            if key == "diverged":
                continue
            lines.append(f"| {c} | {key} | {q['q05']:.4g} | {q['q50']:.4g} | {q['q95']:.4g} | {q['max']:.4g} | "
                         f"{tab['diverged']} |")
    return "\n".join(lines)


def plot_sweep(result: SweepResult, path=None, fig=None):
    """The RMS tracking error per joint of every run against the payload (when the payload
    varies), else its box plot per controller (whiskers at 5 % and 95 %), log scale.

    Parameters
    ----------
    result : SweepResult
        A finished sweep.
    path : path-like, optional
        Write a PNG there (:func:`fnnsmc_cg.report.plots.save_png`) and return the path; else return the Figure.
    fig : matplotlib.figure.Figure, optional
        A figure to draw into (default a new one).

    Returns
    -------
    pathlib.Path or matplotlib.figure.Figure
        The PNG written, or the figure.
    """
    from matplotlib.figure import Figure  # matplotlib: only for the sweep's figure

    from fnnsmc_cg.report.plots import save_png
    kept = result.per_run_metrics
    ctrls = list(kept)
    n = sum(1 for k in next(iter(kept.values())) if k.startswith("rms_error["))
    spec = result.spec
    vs_payload = spec.payload is not None and spec.payload[1] > spec.payload[0]
    fig = fig or Figure(figsize=(4.2 * n, 3.4), layout="constrained")
    for j in range(n):
        ax = fig.add_subplot(1, n, j + 1)
        if vs_payload:
            for c in ctrls:
                y = kept[c][f"rms_error[{j}]"]
                ok = np.isfinite(y)
                ax.plot(kept[c]["payload"][ok], y[ok], ".", ms=3, alpha=0.6, label=c)
            ax.set_xlabel("payload [kg]")
            ax.legend(fontsize="small")
        else:
            data = [kept[c][f"rms_error[{j}]"] for c in ctrls]
            ax.boxplot([d[np.isfinite(d)] for d in data], whis=(5, 95))
            ax.set_xticks(range(1, len(ctrls) + 1), ctrls)
        finite = np.concatenate([kept[c][f"rms_error[{j}]"] for c in ctrls])
        if np.any(np.isfinite(finite) & (finite > 0)):
            ax.set_yscale("log")
        else:                       # every run diverged (or none moved): a result, said on the axes
            ax.text(0.5, 0.5, "no finite RMS error > 0:\nevery run diverged", transform=ax.transAxes,
                    ha="center", va="center")
        ax.set_title(f"joint {j + 1}: RMS error, {spec.runs} runs")
        ax.set_ylabel("RMS error [rad]")
    if path is None:
        return fig
    return save_png(fig, path)
