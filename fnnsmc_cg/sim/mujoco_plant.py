"""MuJoCo as an independent plant: the same arm in MuJoCo, closed by the compiled controller step.

``fnnsmc-cg simulate --plant mujoco`` and ``fnnsmc-cg sweep --plant mujoco`` (optional extra
:data:`MUJOCO_EXTRA`, ``pip install 'mujoco>=3.3'``; importing :mod:`fnnsmc_cg` never imports ``mujoco``).

The model
---------
:func:`mjcf` writes the plant's :class:`~symbolic.model.chain.SerialChain` (``RobotModel.chain``: the
paper arm, DH tables, URDF and robot files all have one) as MJCF: one body per joint at the joint's
``origin`` (the chain's ``base`` folded into the first), a ``hinge`` or ``slide`` joint on the chain's
axis, the body's mass, centre of mass and full inertia tensor as its ``<inertial>``; no geometry
(meshes stripped, contacts off), no joint limits (the toolkit's plant has none either).  Gravity is
the chain's.  Per joint: ``armature`` = the chain's armature (added to ``M[i, i]`` in both), ``damping``
= the viscous coefficient ``Fv`` [N m s/rad], ``frictionloss`` = the Coulomb level ``Fc`` [N m]
(whatever the toolkit's Coulomb shape, ``sign`` or ``tanh``: MuJoCo has one friction loss).
MuJoCo refuses a moving body with a zero mass or a singular inertia tensor (the paper arm's point
masses): such a body gets :data:`MIN_INERTIA` [kg m^2] on every principal axis (and
:data:`MIN_MASS` [kg] for a massless body), which changes ``M`` by 1e-12 relative on the paper arm.

The loop
--------
Each sample ``t_k = k Ts``: the controller step (backend ``"c"``: its C, as the bundles ship it,
compiled and loaded back by :func:`codegen.compile.compile_function`; ``"vm"``: the step Function in
the CasADi VM) gives ``tau_k`` from MuJoCo's ``qpos``, ``qvel`` and the scenario's reference at
``t_k``; ``tau_k`` is held (zero-order hold) as MuJoCo's ``qfrc_applied`` over ``n_sub`` calls of
``mj_step`` with ``integrator="RK4"`` and ``timestep = Ts / n_sub``.  The scenario's disturbance
enters as ``qfrc_applied = tau_k - De(t)`` set at every RK4 stage at its stage time (a
``mjcb_control`` callback, installed per chunk under a lock and then restored), like the toolkit's
``rk4_hold``.  The run goes through :func:`fnnsmc_cg.sim.simulate.drive`, so divergence, the
metrics-only mode, progress and the :class:`~fnnsmc_cg.sim.simulate.SimulationResult` (metrics,
CSV, JSON, plots) are the toolkit's; ``result.backend`` is ``"mujoco+c"`` or ``"mujoco+vm"``.
MuJoCo resets a state it finds bad (``mjWARN_BADQACC`` ...): that sample and the rest of the chunk
are reported non-finite (a divergence) instead.

Equality and the friction difference
------------------------------------
Without Coulomb friction MuJoCo's RK4 is the toolkit's RK4 on the same equations: the closed loops
agree to rounding.  ``tests/test_mujoco.py`` asserts max ``|q_mujoco - q_toolkit|`` <= 1e-9 rad; over
10 s with the FNN-SMC it is 4.4e-14 rad on the paper arm (``disturbance`` scenario, viscous 0.3 and
0.2 N m s/rad) and 1.1e-16 rad on the UR5 (``sine``, armature 0.05 kg m^2 and viscous 0.4 N m s/rad
on every joint).

With Coulomb friction they differ by model, not by error.  The toolkit's friction is a term of the
ODE, ``Fc sign(qdot)`` (or ``Fc tanh(qdot / w)``): a joint that should stand still rides a limit
cycle of the sign within each RK4 sub-step.  MuJoCo's ``frictionloss`` is a constraint solved at
every stage: up to ``Fc`` it holds the joint (stiction), softened by MuJoCo's default ``solref`` /
``solimp``, so a held joint creeps.  Measured on one 1 kg link at 1 m (no gravity), 0.4 N m against
``Fc = 0.8`` N m for 1 s at h = 1 ms: the toolkit's joint creeps at 1.3e-4 .. 5.3e-4 rad/s (q =
2.7e-4 rad after 1 s), MuJoCo's at a steady 4.2e-4 rad/s (4.2e-4 rad); at 1.2 N m both slide to
the exact 0.2 rad.  In closed loop (``python -m bench.bench_mujoco``, 10 s, RMS tracking
error per joint [rad], toolkit / MuJoCo):

* paper arm, ``nominal`` (Fc = 0.8, 0.5 N m): FNN-SMC 0.023721 / 0.023726 and 0.015969 / 0.015971,
  max ``|dq|`` 1.1e-4 rad; PID 0.17996 / 0.17996 and 0.12067 / 0.12066, max ``|dq|`` 2.7e-5 rad;
* UR5, ``sine`` with Fc = 2 N m and 0.5 N m s/rad on every joint (``--robot ur5 --coulomb 2
  --viscous 0.5``): FNN-SMC wrist (joint 6) 0.052465 / 0.051225 (2.4 %), the other joints within
  0.1 %, max ``|dq|`` 0.02 rad (wrist), <= 6.3e-4 rad elsewhere; PID wrist 0.16786 / 0.16708 (0.5 %).

The difference is largest where the inertia is smallest (the wrist): there the sign term's limit
cycle and the constraint's softness matter most.
"""
from __future__ import annotations

import math
import os
import threading
import time
import warnings
from dataclasses import replace

import numpy as np

from symbolic.errors import CompilerError, ConfigError, ModelError, check_int
from symbolic.model.robot import Friction, RobotModel

from fnnsmc_cg.sim import simulate as simulation

__all__ = ["MUJOCO_EXTRA", "PLANTS", "MIN_INERTIA", "MIN_MASS", "import_mujoco", "mjcf", "load_model",
           "simulate", "MujocoRollout", "friction_comparison", "refuse_effects"]

#: The pip extra that installs MuJoCo.
MUJOCO_EXTRA = "pip install 'mujoco>=3.3'"  # works wherever the user stands (the extra [mujoco] installs the same)
#: The plants of ``--plant``: the toolkit's own (the compiled closed loop) or MuJoCo.
PLANTS = ("toolkit", "mujoco")
#: Smallest principal moment of inertia given to MuJoCo [kg m^2] (it refuses a singular tensor,
#: e.g. a point mass): 1e-12, far above MuJoCo's mjMINVAL (1e-15), far below any arm's inertia.
MIN_INERTIA = 1e-12
#: Mass given to a massless moving body [kg] (MuJoCo refuses 0).
MIN_MASS = 1e-12

#: Held while a chunk runs with its ``mjcb_control`` callback and warning handler installed
#: (MuJoCo's callbacks are global to the process: MuJoCo runs in threads take turns).
_CALLBACK_LOCK = threading.Lock()


def import_mujoco():
    """The ``mujoco`` module, or an ImportError naming the extra to install.

    Returns
    -------
    module
        ``mujoco``.

    Raises
    ------
    ImportError
        MuJoCo is not installed (the message names :data:`MUJOCO_EXTRA`).
    """
    try:
        import mujoco  # optional extra [mujoco]: only for --plant mujoco
    except ImportError:
        raise ImportError(f"--plant mujoco needs MuJoCo: {MUJOCO_EXTRA}") from None
    return mujoco


def _f(x: float) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _quat(R: np.ndarray) -> tuple:
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s)
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = ((R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s)
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = ((R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = ((R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s)
    q = np.array(q)
    return tuple(q / np.linalg.norm(q))


def _inertia(I: np.ndarray) -> np.ndarray:
    """The inertia tensor, with :data:`MIN_INERTIA` added where a principal moment is below it."""
    I = 0.5 * (np.asarray(I, dtype=float) + np.asarray(I, dtype=float).T)
    w, V = np.linalg.eigh(I)
    if w.min() >= MIN_INERTIA:
        return I
    w = np.maximum(w, 0.0) + np.where(w < MIN_INERTIA, MIN_INERTIA, 0.0)
    return (V * w) @ V.T


def mjcf(model: RobotModel, timestep: float, *, friction: bool = True) -> str:
    """The plant as MJCF text (module docstring: what is mapped, and how).

    Parameters
    ----------
    model : RobotModel
        The plant; it must have a chain (``model.chain``: every robot built from a chain has one).
    timestep : float
        MuJoCo's time step [s] (``Ts / n_sub``), > 0.
    friction : bool
        False: no ``frictionloss`` (the Coulomb term left out; ``damping`` stays).

    Returns
    -------
    str
        An MJCF document (``integrator="RK4"``, contacts off, no geometry).

    Raises
    ------
    ConfigError
        ``model`` has no chain (typed-in matrices), or a non-positive ``timestep``.
    """
    if not isinstance(model, RobotModel):
        raise ConfigError(f"plant: expected a RobotModel, got {type(model).__name__}")
    chain = model.chain
    if chain is None:
        raise ConfigError(f"plant: MuJoCo needs the arm's kinematic chain, and the model {model.name!r} "
                          "has none (typed-in matrices); build it from a chain, DH table, URDF or robot file")
    if isinstance(timestep, bool) or not isinstance(timestep, (int, float)) or not timestep > 0 \
            or not math.isfinite(timestep):
        raise ConfigError(f"timestep: expected a number > 0 [s], got {timestep!r}")
    fr = model.friction
    n = chain.n
    coulomb = fr.coulomb if fr.model != "none" else (0.0,) * n
    viscous = fr.viscous if fr.model != "none" else (0.0,) * n
    lines = [f'<mujoco model="{chain.name}">',
             '  <compiler angle="radian" autolimits="true"/>',
             f'  <option timestep="{_f(timestep)}" integrator="RK4" gravity="{_vec(chain.gravity)}">',
             '    <flag contact="disable"/>', '  </option>', '  <worldbody>']
    indent = "    "
    for i, (j, b) in enumerate(zip(chain.joints, chain.bodies)):
        T = chain.base @ j.origin if i == 0 else j.origin
        lines.append(f'{indent}<body name="body{i}" pos="{_vec(T[:3, 3])}" quat="{_vec(_quat(T[:3, :3]))}">')
        attrs = [f'name="j{i}"', f'type="{"hinge" if j.type == "revolute" else "slide"}"',
                 f'axis="{_vec(j.axis)}"']
        if j.armature > 0:
            attrs.append(f'armature="{_f(j.armature)}"')
        if viscous[i] > 0:
            attrs.append(f'damping="{_f(viscous[i])}"')
        if friction and coulomb[i] > 0:
            attrs.append(f'frictionloss="{_f(coulomb[i])}"')
        lines.append(f'{indent}  <joint {" ".join(attrs)}/>')
        I = _inertia(b.inertia)
        lines.append(f'{indent}  <inertial pos="{_vec(b.com)}" mass="{_f(max(b.mass, MIN_MASS))}" '
                     f'fullinertia="{_vec((I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))}"/>')
        indent += "  "
    for i in range(n):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)


def load_model(model: RobotModel, timestep: float, *, friction: bool = True):
    """The plant as a compiled ``mujoco.MjModel`` (:func:`mjcf`).

    Parameters
    ----------
    model : RobotModel
        The arm to build in MuJoCo.
    timestep : float
        [s], > 0.
    friction : bool
        As :func:`mjcf`.

    Returns
    -------
    mujoco.MjModel
        The compiled MuJoCo model of the arm.

    Raises
    ------
    ImportError
        MuJoCo is not installed.
    ConfigError
        As :func:`mjcf`.
    ModelError
        MuJoCo refuses the model (its message).
    """
    mujoco = import_mujoco()
    text = mjcf(model, timestep, friction=friction)
    try:
        return mujoco.MjModel.from_xml_string(text)
    except ValueError as err:
        raise ModelError(f"plant: MuJoCo refuses the model {model.name!r}: {str(err).strip()}") from None


def _ignore(message) -> None:
    """MuJoCo's warning handler during a run (the run reads the warning counters instead)."""


class _Disturbance:
    """``De(t)`` of the scenario for one time, fast (the RK4 stages call it): sum of its terms."""

    def __init__(self, sc, scale: float):
        self.terms = [(d.start, math.inf if d.end is None else d.end, d.kind, d.omega, d.phase,
                       scale * np.asarray(d.amplitude, dtype=float)) for d in sc.disturbances]

    def __call__(self, t: float, out: np.ndarray) -> None:
        out[:] = 0.0
        for start, end, kind, omega, phase, amp in self.terms:
            if start <= t < end:
                out += amp * (math.sin(omega * t + phase) if kind == "sin" else 1.0)


#: The controller steps compiled and loaded in this process: (controller, environment) -> (Function,
#: backend that runs it, fallback reason or None).
_STEPS: dict = {}
_STEPS_LOCK = threading.Lock()


def _compiled_step(ctrl, backend: str) -> tuple:
    """The step Function to call: compiled (``"c"``, memoised per controller and compile environment;
    the VM with the compiler's message when it fails) or the step itself (``"vm"``)."""
    if backend != "c":
        return ctrl.step, "vm", None
    from codegen.compile import CACHE_ENV, CC_ENV, CFLAGS_ENV, compile_function  # only for the compiled step

    key = (ctrl, tuple(os.environ.get(v) for v in (CC_ENV, CFLAGS_ENV, CACHE_ENV, "XDG_CACHE_HOME", "HOME", "PATH")))
    with _STEPS_LOCK:
        hit = _STEPS.get(key)
    if hit is None:
        try:
            hit = (compile_function(ctrl.step), "c", None)
        except CompilerError as err:
            hit = (ctrl.step, "vm", str(err).replace("\n", " | "))
        with _STEPS_LOCK:
            _STEPS[key] = hit
    return hit


class _Step:
    """The controller step (compiled C, or the Function in the VM) called through its buffer."""

    def __init__(self, ctrl, backend: str, params):
        fn, ran, self.reason = _compiled_step(ctrl, backend)
        self.ran = ran
        n = ctrl.n
        self.t = np.zeros(1)
        self.q, self.qd = np.zeros(n), np.zeros(n)
        self.q_des, self.qdot_des, self.qddot_des = np.zeros(n), np.zeros(n), np.zeros(n)
        self.state = np.array(ctrl.x0, dtype=float)
        self.tau, self.state_next, self.log = np.zeros(n), np.zeros(ctrl.n_state), np.zeros(ctrl.n_log)
        self.buf, self.f_eval = fn.buffer()
        ins = [self.t, self.q, self.qd, self.q_des, self.qdot_des, self.qddot_des, self.state]
        if ctrl.has_params:
            self.params = np.array(ctrl.p0 if params is None else params, dtype=float)
            ins.append(self.params)
        for i, a in enumerate(ins):
            self.buf.set_arg(i, memoryview(a))
        for i, a in enumerate((self.tau, self.state_next, self.log)):
            self.buf.set_res(i, memoryview(a))


class _MujocoRunner:
    """The chunk runner of :func:`fnnsmc_cg.sim.simulate.drive` with MuJoCo as the plant."""

    def __init__(self, run, model: RobotModel, backend: str, disturbance_scale: float = 1.0):
        self.mujoco = import_mujoco()
        self.run, self.K = run, run.chunk
        self.m = load_model(model, run.Ts / run.n_sub)
        self.d = self.mujoco.MjData(self.m)
        self.step = _Step(run.ctrl, backend, run.params)
        # the step reads the joint state where MuJoCo keeps it (no copy per sample)
        self.qpos, self.qvel = self.d.qpos, self.d.qvel
        self.step.buf.set_arg(1, memoryview(self.qpos))
        self.step.buf.set_arg(2, memoryview(self.qvel))
        self.dist = _Disturbance(run.sc, disturbance_scale) if run.sc.disturbances else None
        self.de = np.zeros(run.ctrl.n)
        self.reference = run.sc.reference_function()
        self._ref = {}
        self.bad = [self.mujoco.mjtWarning.mjWARN_BADQACC, self.mujoco.mjtWarning.mjWARN_BADQPOS,
                    self.mujoco.mjtWarning.mjWARN_BADQVEL]

    def _reference(self, t: np.ndarray) -> tuple:
        K = t.size
        if K not in self._ref:
            self._ref[K] = self.reference.map(K)
        return tuple(np.array(v).T for v in self._ref[K](t[None, :]))

    def _control(self, m, d) -> None:
        self.dist(d.time, self.de)
        d.qfrc_applied[:] = self.step.tau - self.de

    def call(self, a: int, x: np.ndarray, state: np.ndarray, k_state: int, outs) -> np.ndarray:
        mujoco = self.mujoco
        # MuJoCo's callbacks and its warning handler are global to the process: installed for the
        # chunk under a lock, then restored.  The handler only keeps MuJoCo from writing
        # MUJOCO_LOG.TXT into the working directory: the run reads the warning counters of its data.
        with _CALLBACK_LOCK:
            previous = mujoco.get_mjcb_control(), mujoco.get_mju_user_warning()
            mujoco.set_mjcb_control(None if self.dist is None else self._control)
            mujoco.set_mju_user_warning(_ignore)
            try:
                return self._call(a, x, state, k_state, outs)
            finally:
                mujoco.set_mjcb_control(previous[0])
                mujoco.set_mju_user_warning(previous[1])

    def _call(self, a: int, x: np.ndarray, state: np.ndarray, k_state: int, outs) -> np.ndarray:
        mujoco, m, d, s = self.mujoco, self.m, self.d, self.step
        run, n, K = self.run, self.run.ctrl.n, self.K
        Xn, tau, log, ref = outs
        steps = min(K, run.N - a)
        t = np.arange(a, a + K) * run.Ts
        q_des, qdot_des, qddot_des = self._reference(t)
        ref[:, :n], ref[:, n:] = q_des, qdot_des
        qpos, qvel, qfrc = self.qpos, self.qvel, d.qfrc_applied
        qpos[:], qvel[:] = x[:n], x[n:]
        s.state[:] = state
        kept = state.copy()
        warn = [d.warning[w] for w in self.bad]
        for ws in warn:
            ws.number = 0
        n_sub, f_eval, st, st_next = run.n_sub, s.f_eval, s.state, s.state_next
        s_t, s_tau, s_log, s_qd, s_qdd, s_qddd = s.t, s.tau, s.log, s.q_des, s.qdot_des, s.qddot_des
        for j in range(steps):
            s_t[0] = t[j]
            s_qd[:], s_qdd[:], s_qddd[:] = q_des[j], qdot_des[j], qddot_des[j]
            f_eval()                                   # reads q, qdot straight from MuJoCo's qpos, qvel
            tau[j], log[j] = s_tau, s_log
            st[:] = st_next
            if j == k_state:
                kept = st_next.copy()
            d.time = t[j]
            qfrc[:] = s_tau
            mujoco.mj_step(m, d, n_sub)
            # MuJoCo resets a non-finite or huge state (or acceleration, e.g. from a non-finite
            # torque) and says so in a warning: that sample and the rest are a divergence
            if warn[0].number or warn[1].number or warn[2].number:
                Xn[j:].fill(np.nan)
                tau[j + 1:].fill(np.nan)
                log[j + 1:].fill(np.nan)
                return kept
            Xn[j, :n], Xn[j, n:] = qpos, qvel
        return kept

    def state_after(self, a: int, x, state, j: int) -> np.ndarray:
        outs = tuple(np.empty((self.K, c)) for c in (2 * self.run.ctrl.n, self.run.ctrl.n, self.run.ctrl.n_log,
                                                      2 * self.run.ctrl.n))
        return self._rerun(a, x, state, j, outs)

    def _rerun(self, a, x, state, j, outs):
        return np.array(self.call(a, x, state, j, outs), dtype=float)


def refuse_effects(sc) -> None:
    """The MuJoCo plant runs the ideal loop: a scenario with sensing, actuation, model-error or
    hard-stop effects (:mod:`fnnsmc_cg.sim.effects`) is refused, never run without them.

    Parameters
    ----------
    sc : Scenario
        The scenario to run on the MuJoCo plant.

    Raises
    ------
    ConfigError
        Naming the scenario's tables that the MuJoCo loop does not model.
    """
    have = [t for t in ("sensing", "actuation", "model_error") if getattr(sc, t, None) is not None]
    limits = getattr(sc, "limits", None)
    if limits is not None and getattr(limits, "hard_stop", False):
        have.append("limits.hard_stop")
    if have:
        raise ConfigError(f"plant: the MuJoCo plant runs without the scenario's {', '.join(have)} (the loop "
                          "effects of fnnsmc_cg.sim.effects live in the toolkit's compiled loop); drop them or use "
                          "the toolkit's plant")


def _run_with(backend: str, disturbance_scale: float = 1.0):
    """The ``run_with`` of :func:`fnnsmc_cg.sim.simulate.simulate`: the checked run on MuJoCo."""

    def run_mujoco(run, plant):
        if backend == "numpy":
            raise ConfigError("backend: the MuJoCo plant closes the loop with the controller step in C ('c') or "
                              "in the CasADi VM ('vm'), not 'numpy'")
        refuse_effects(run.sc)
        model = run.sc.plant() if plant is None else plant
        runner = _MujocoRunner(run, model, backend, disturbance_scale)
        if runner.step.reason is not None:
            warnings.warn(f"backend 'c': the compiled controller step is not available ({runner.step.reason}); "
                          "the MuJoCo loop calls it in the CasADi VM", RuntimeWarning, stacklevel=4)
        return simulation.drive(runner, run, f"mujoco+{runner.step.ran}")

    return run_mujoco


def simulate(controller, scenario, *, backend: str = "c", **options) -> simulation.SimulationResult:
    """:func:`fnnsmc_cg.sim.simulate.simulate` with MuJoCo as the plant (module docstring).

    Parameters
    ----------
    controller, scenario
        As :func:`fnnsmc_cg.sim.simulate.simulate`.
    backend : {"c", "vm"}
        The controller step: compiled C (default; the VM with a RuntimeWarning when no compiler
        works) or the CasADi VM.
    **options
        ``duration``, ``n_sub``, ``plant``, ``progress``, ``chunk`` (default
        :data:`~fnnsmc_cg.sim.simulate.DEFAULT_CHUNK`), ``log``, ``windows``, ``error_bound``,
        ``torque_bound``, ``params`` of :func:`fnnsmc_cg.sim.simulate.simulate`.

    Returns
    -------
    SimulationResult
        ``backend`` is ``"mujoco+c"`` or ``"mujoco+vm"``.

    Raises
    ------
    ImportError
        MuJoCo is not installed (names :data:`MUJOCO_EXTRA`).
    ConfigError
        As :func:`fnnsmc_cg.sim.simulate.simulate`, ``backend="numpy"``, or a plant without a chain.
    ModelError
        MuJoCo refuses the model.
    """
    import_mujoco()             # before any work: the missing extra is the first thing said
    options.setdefault("chunk", simulation.DEFAULT_CHUNK)
    return simulation.simulate(controller, scenario, backend=backend, run_with=_run_with(backend), **options)


class MujocoRollout:
    """The sweep's rollout (``fnnsmc-cg sweep --plant mujoco``) with MuJoCo as the plant.

    The interface of :class:`fnnsmc_cg.sim.batch.BatchRollout` that the sweep uses: ``ctrl``,
    ``scenario``, ``N``, ``Ts``, ``theta0`` and :meth:`run`.  Each run builds the plant at its
    ``theta`` (payload as :func:`fnnsmc_cg.sim.batch.plant_models`: on the paper arm added to each
    link, on another arm at the flange; Coulomb and viscous friction scaled; the disturbance scaled)
    and runs it through :func:`simulate` (log on, no divergence bounds: the sweep judges the run).

    Parameters
    ----------
    controller : Controller or str
        The controller (built, or a preset name).
    scenario : Scenario or str
        The scenario (or its name).
    duration : float, optional
        [s] (default: the scenario's).
    n_sub : int, optional
        MuJoCo steps per sample (default :data:`fnnsmc_cg.sim.simulate.DEFAULT_N_SUB`).

    Raises
    ------
    ImportError
        MuJoCo is not installed.
    CompilerError
        The controller step does not compile (as the toolkit's sweep, no silent fallback to the VM).
    ConfigError, ModelError
        Bad arguments, or an arm MuJoCo refuses.
    """

    def __init__(self, controller, scenario="nominal", *, duration: float | None = None, n_sub: int | None = None):
        from fnnsmc_cg.scenarios import get_scenario
        from fnnsmc_cg.sim.batch import scenario_payload

        t0 = time.perf_counter()
        import_mujoco()
        self.ctrl = simulation.resolve_controller(controller)
        sc = get_scenario(scenario)
        if duration is not None:
            sc = sc.with_duration(duration)
        if sc.n != self.ctrl.n:
            raise ConfigError(f"scenario: expected {self.ctrl.n} joints like the controller {self.ctrl.name!r}, "
                              f"got {sc.n}")
        refuse_effects(sc)         # the MuJoCo loop has none of the toolkit loop's effects
        self.scenario = sc
        #: Rows of the loop's time input (1: no measurement noise; the sweep asks, as of BatchRollout).
        self.nt = 1
        self.Ts = self.ctrl.Ts
        self.N = int(round(sc.duration / self.Ts))
        self.n_sub = simulation.DEFAULT_N_SUB if n_sub is None else check_int("n_sub", n_sub, 1, ConfigError)
        self.theta0 = np.array([scenario_payload(sc), 1.0, 1.0])
        self.t = np.arange(self.N) * self.Ts
        reason = _compiled_step(self.ctrl, "c")[2]      # compile (or find in the cache) before any worker
        if reason is not None:          # as the toolkit's sweep: no silent fallback to the VM
            raise CompilerError(reason)
        load_model(sc.plant(), self.Ts / self.n_sub)    # MuJoCo accepts the arm, before any worker
        self.build_time = time.perf_counter() - t0

    def plant_at(self, theta) -> RobotModel:
        """The plant at ``theta = [payload [kg], friction_scale, disturbance_scale]``.

        Parameters
        ----------
        theta : array-like, shape (3,)
            ``[payload [kg], friction_scale, disturbance_scale]``.

        Returns
        -------
        RobotModel
            The scenario's arm with that payload and its friction scaled by ``theta[1]``.
        """
        sc = self.scenario
        p, s_f = float(theta[0]), float(theta[1])
        arm = (replace(sc, payload=p) if sc.robot is None else replace(sc, tool_mass=p)).plant()
        fr = arm.friction
        return arm.with_friction(Friction(tuple(s_f * c for c in fr.coulomb), tuple(s_f * v for v in fr.viscous),
                                          fr.model, fr.width))

    def run(self, theta=None, x0=None):
        """The runs, one after the other, as a :class:`fnnsmc_cg.sim.batch.BatchResult`.

        Parameters
        ----------
        theta : array-like, shape (3,) or (B, 3), optional
            Per run (default :attr:`theta0`).
        x0 : array-like, shape (2n,) or (B, 2n), optional
            Initial plant state per run (default the scenario's).

        Returns
        -------
        BatchResult
            A run that diverged holds NaN from the sample where it did.
        """
        from fnnsmc_cg.sim.batch import BatchResult

        n, N = self.ctrl.n, self.N
        th = np.atleast_2d(np.array(self.theta0 if theta is None else theta, dtype=float))
        xs = np.atleast_2d(np.array(self.scenario.x0 if x0 is None else x0, dtype=float))
        B = max(th.shape[0], xs.shape[0])
        th, xs = np.broadcast_to(th, (B, 3)), np.broadcast_to(xs, (B, 2 * n))
        q, qdot, tau = np.full((B, N, n), np.nan), np.full((B, N, n), np.nan), np.full((B, N, n), np.nan)
        x_final = np.full((B, 2 * n), np.nan)
        state_final = np.full((B, self.ctrl.n_state), np.nan)
        q_des = None
        t0 = time.perf_counter()
        base = replace(self.scenario, payload=0.0, tool_mass=0.0)
        for b in range(B):
            # the checked request of simulate(), built here: the plant is given with the scenario's arm
            sc = replace(base, q0=tuple(xs[b, :n]), qdot0=tuple(xs[b, n:]))
            spec = simulation.RunSpec(ctrl=self.ctrl, sc=sc, Ts=self.Ts, N=N, n_sub=self.n_sub,
                                      chunk=simulation.DEFAULT_CHUNK, progress=None, t_start=time.perf_counter(),
                                      error_bound=math.inf, torque_bound=math.inf)
            res = _run_with("c", float(th[b, 2]))(spec, self.plant_at(th[b]))
            k = res.n_samples
            q[b, :k], qdot[b, :k], tau[b, :k] = res.q, res.qdot, res.tau
            x_final[b], state_final[b] = res.x_final, res.state_final
            if k == N:
                q_des = res.q_des
        if q_des is None:
            q_des = np.array(self.scenario.reference_function().map(N)(self.t[None, :])[0]).T
        return BatchResult(t=self.t, q=q, qdot=qdot, q_des=np.array(q_des), tau=tau, x_final=x_final,
                           state_final=state_final, Ts=self.Ts, loop_time=time.perf_counter() - t0)


def friction_comparison(controller: str, robot=None, *, duration: float | None = None, coulomb=None,
                        viscous=None) -> dict:
    """The same controller on the toolkit's plant and on MuJoCo's, with the Coulomb friction and without.

    Parameters
    ----------
    controller : str
        A controller preset.
    robot : str or RobotModel, optional
        ``--robot`` (None: the paper arm in ``nominal``; else the ``sine`` scenario on it).
    duration : float, optional
        [s] (default: the scenario's, 10 s).
    coulomb, viscous : sequence of float, optional
        The plant's Coulomb levels [N m] and viscous coefficients [N m s/rad] (default: the arm's own).

    Returns
    -------
    dict
        ``{"friction": {...}, "no_coulomb": {...}}``, each ``{"rms_toolkit", "rms_mujoco"`` (RMS
        tracking error per joint [rad]), ``"max_dq"`` (max over the run of ``|q_mujoco - q_toolkit|``
        per joint [rad]), ``"loop_toolkit_s", "loop_mujoco_s"`` (wall time of the sample loops [s]),
        ``"samples"}``; ``"no_coulomb"`` keeps the viscous friction.
    """
    from fnnsmc_cg.presets import controller_for
    from fnnsmc_cg.scenarios import get_scenario
    from fnnsmc_cg.sim.metrics import compute_metrics

    sc = get_scenario("nominal" if robot is None else "sine", robot=robot)
    fr = sc.plant().friction
    c = tuple(fr.coulomb if coulomb is None else coulomb)
    v = tuple(fr.viscous if viscous is None else viscous)
    ctrl = controller_for(controller, robot if robot is not None else sc.robot)
    out = {}
    for label, levels in (("friction", c), ("no_coulomb", (0.0,) * sc.n)):
        case = replace(sc, coulomb=tuple(float(x) for x in levels), viscous=tuple(float(x) for x in v),
                       friction_model="sign")
        a = simulation.simulate(ctrl, case, duration=duration)
        b = simulate(ctrl, case, duration=duration)
        k = min(a.n_samples, b.n_samples)
        out[label] = {"rms_toolkit": [float(x) for x in compute_metrics(a).rms_error],
                      "rms_mujoco": [float(x) for x in compute_metrics(b).rms_error],
                      "max_dq": [float(x) for x in np.abs(a.q[:k] - b.q[:k]).max(axis=0)],
                      "loop_toolkit_s": a.loop_time, "loop_mujoco_s": b.loop_time, "samples": k}
    return out
