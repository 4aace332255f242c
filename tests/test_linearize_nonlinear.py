"""The closed loop as a python-control NonlinearIOSystem, and the linear analysis cross-checked against
python-control's own ``linearize`` of it: PID and FNN-SMC on the paper arm and on a 6-joint arm (Puma 560)."""
import functools
import math

import control
import numpy as np
import pytest

from fnnsmc_cg import linearize as L
from fnnsmc_cg import presets
from fnnsmc_cg.robot_formats import resolve_robot
from symbolic.errors import ConfigError

# control.linearize differentiates by forward differences with eps = 1e-6: its Jacobians carry an
# error of about eps * (second derivative); relative to the largest entry that is below 1e-6 here
FD_RTOL = 2e-6
# RK4 with 8 sub-steps of 125 us against the exact ZOH of the sampled loop: (|lambda| h)^5 / 120 < 1e-6
# for the fastest closed-loop pole here (|lambda| < 2000 rad/s)
SUBSTEPS = 8
RK4_RTOL = 5e-6


def _close(M, ref, rtol):
    M, ref = np.asarray(M), np.asarray(ref)
    assert M.shape == ref.shape
    assert np.abs(M - ref).max() <= rtol * max(1.0, np.abs(ref).max()), np.abs(M - ref).max()


@functools.lru_cache(maxsize=None)
def _loop(case):
    """The loop of a case, built once for both tests (the 6-joint FNN-SMC takes about a second)."""
    name, arm = case
    if arm == "paper":
        return L.linearize_loop(name, [0.3, -0.2], "smooth")
    puma = resolve_robot(arm)
    at = np.linspace(0.1, -0.2, puma.n)
    return L.linearize_loop(presets.controller_for(name, puma), at, "smooth", model=puma)


CASES = [("pid", "paper"), ("fnnsmc", "paper"), ("pid", "puma560"), ("fnnsmc", "puma560")]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=["-".join(c) for c in CASES])
def test_python_control_linearize_agrees_with_the_exact_jacobians(case):
    loop = _loop(case)
    x0, u0 = L.equilibrium(loop)
    sys_c = L.closed_loop_system(loop)
    np.testing.assert_allclose(sys_c._rhs(0.0, x0, u0), 0.0, atol=1e-9)   # an equilibrium of the nonlinear loop
    lin = control.linearize(sys_c, x0, u0, copy_names=True)
    assert list(lin.state_labels) == loop.labels()[0] and list(lin.input_labels) == loop.labels()[1]
    for M, ref in zip((lin.A, lin.B, lin.C, lin.D), loop.matrices()):
        _close(M, ref, FD_RTOL)
    # the sampled system at the controller's Ts against the ZOH loop
    lin_d = control.linearize(L.closed_loop_system(loop, sampled=True, substeps=SUBSTEPS), x0, u0)
    for M, ref in zip((lin_d.A, lin_d.B, lin_d.C, lin_d.D), loop.matrices(loop.Ts)):
        _close(M, ref, FD_RTOL + RK4_RTOL)
    # poles: the linearised nonlinear loop's eigenvalues
    p_ref = L.closed_loop_poles(loop)
    p = np.linalg.eigvals(lin.A)
    p = p[np.lexsort((p.imag, p.real))]
    np.testing.assert_allclose(p, p_ref, rtol=1e-4, atol=1e-6 * np.abs(p_ref).max())


def _T(lin, j, w):
    """De[j] -> tau[j] of the linearised nonlinear loop: L_j / (1 + L_j) (the loop broken at joint j)."""
    n = lin.ninputs // 4
    H = L.frequency_response(lin, np.atleast_1d(w))
    return H[:, n + j, j]


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=["-".join(c) for c in CASES])
def test_margins_bandwidth_and_largest_Ts_against_the_nonlinear_system(case):
    """Each figure of the linear analysis, recomputed from control.linearize of closed_loop_system."""
    loop = _loop(case)
    x0, u0 = L.equilibrium(loop)
    lin = control.linearize(L.closed_loop_system(loop), x0, u0)
    n = loop.n
    for m in L.joint_margins(loop):
        for wc in m.w_gain_crossover:   # classical: |L_j| = 1 there, with the phase margin
            T = _T(lin, m.joint, wc)[0]
            Lj = T / (1 - T)
            assert abs(abs(Lj) - 1) < 1e-4
            if wc == m.w_gain_crossover[np.argmin(np.abs([m.phase_margin_deg]))]:
                pm = (np.degrees(np.angle(Lj)) + 360.0) % 360.0 - 180.0
                assert min(abs(pm - m.phase_margin_deg), 360 - abs(pm - m.phase_margin_deg)) < 1e-2
        # disk: alpha = 1 / |S - 1/2| at the worst frequency, S = 1 - T, and no grid point is worse
        S = 1 - _T(lin, m.joint, m.w_disk)[0]
        assert 1 / abs(S - 0.5) == pytest.approx(m.disk_margin, rel=1e-4)
        w = np.logspace(-4, 6, 400)
        assert (1 / np.abs(1 - _T(lin, m.joint, w) - 0.5)).min() >= m.disk_margin * (1 - 1e-4)
    tr = L.tracking_bandwidth(loop)
    for i in range(n):   # |e_i / q_des_i| = 1/sqrt(2) at w_B, the reference with its derivatives
        w = tr.w_B[i]
        H = L.frequency_response(lin, np.array([w]))[0]
        T = H[2 * n + i, n + i] + 1j * w * H[2 * n + i, 2 * n + i] - w ** 2 * H[2 * n + i, 3 * n + i]
        assert abs(1 - T) == pytest.approx(1 / math.sqrt(2), rel=1e-4)
    # the largest stable Ts: the sampled nonlinear loop (its run-time Ts set) on either side of it
    Ts_max = L.max_stable_Ts(loop)
    rho = {}
    for f in (0.98, 1.02):
        sys_d = L.closed_loop_system(loop, sampled=True, substeps=4, Ts=f * Ts_max)
        rho[f] = np.abs(np.linalg.eigvals(control.linearize(sys_d, x0, u0).A)).max()
    assert rho[0.98] < 1.0 < rho[1.02]


@pytest.mark.slow
def test_closed_loop_system_simulates_like_the_sampled_linear_loop():
    """input_output_response of the sampled nonlinear loop: a small q_des step as the linear sampled loop predicts."""
    loop = L.linearize_loop("pid", [0.0, 0.0], "none")
    sys_d = L.closed_loop_system(loop, sampled=True, substeps=4)
    x0, u0 = L.equilibrium(loop)
    t = np.arange(100) * loop.Ts
    du = np.zeros((8, t.size))
    du[2] = 1e-4                                      # q_des[0] + 0.1 mrad
    res = control.input_output_response(sys_d, t, u0[:, None] + du, x0)
    lin = control.forced_response(L.discrete_loop(loop), t, du)
    dq = res.outputs[4] - x0[0]
    assert dq[-1] > 1e-7
    # small signal: nonlinear = linear up to the second-order terms and RK4 (4 sub-steps)
    np.testing.assert_allclose(dq, lin.outputs[4], rtol=0, atol=1e-3 * np.abs(lin.outputs[4]).max())


def test_closed_loop_system_rejects_bad_input():
    loop = L.linearize_loop("pid", [0.0, 0.0], "none")
    with pytest.raises(ConfigError, match="substeps: expected an integer >= 1, got 0"):
        L.closed_loop_system(loop, substeps=0)
    with pytest.raises(ConfigError, match="Ts: expected only for a sampled loop"):
        L.closed_loop_system(loop, Ts=2e-3)
    with pytest.raises(ConfigError, match="loop: expected"):
        L.closed_loop_system("pid")


def test_reference_channels_give_tracking_step_responses():
    loop = L.linearize_loop("pid", [0.0, 0.0], "none")
    n = loop.n
    assert loop.closed.input_labels[n:2 * n] == ["q_des[0]", "q_des[1]"]
    assert loop.closed.output_labels[2 * n:] == ["q[0]", "q[1]"]
    # integral action: q follows a constant q_des without steady-state error (DC gain q_des[0] -> q[0] = 1)
    np.testing.assert_allclose(control.dcgain(loop.closed[2 * n, n]), 1.0, rtol=1e-9)
    r = control.step_response(loop.closed[2 * n, n], T=np.linspace(0, 2, 200))
    assert np.all(np.diff(r.outputs) >= -1e-12) and r.outputs[-1] > 0
    A, B, C, D = loop.matrices()
    assert D[0, n] == 1.0 and D[0, n + 1] == 0.0          # e = q_des - q: unit feed-through from q_des
    assert repr(loop).startswith("LinearLoop('paper_pid', kind='pid', n=2") and len(repr(loop)) < 160
    # python-control's find_eqpt on the nonlinear loop, from a perturbed start, finds the operating point
    x0, u0 = L.equilibrium(loop)
    xe, _ue = control.find_eqpt(L.closed_loop_system(loop), x0 + np.r_[0.01, -0.01, 0.0, 0.0, 1.0, 1.0], u0)
    np.testing.assert_allclose(xe, x0, rtol=1e-8, atol=1e-8)


def test_sampled_pole_map_is_the_z_plane_with_the_unit_circle():
    loop = L.linearize_loop("pid", [0.0, 0.0], "none")
    pts, circle = L.plot_poles(loop, Ts=loop.Ts)
    np.testing.assert_allclose(np.hypot(circle.get_xdata(), circle.get_ydata()), 1.0, rtol=1e-12)
    z = pts.get_xdata() + 1j * pts.get_ydata()
    np.testing.assert_allclose(np.sort(np.abs(z)), np.sort(np.abs(np.linalg.eigvals(loop.matrices(loop.Ts)[0]))),
                               rtol=1e-12)
    assert np.abs(z).max() < 1 and "z-plane" in pts.axes.get_title()
