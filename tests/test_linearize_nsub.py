"""``linearize --n-sub``: the sampled models on the plant map the simulator runs (RK4, n_sub sub-steps).

Checked against independent computations: central finite differences of a plain NumPy RK4 of the
arm's own forward dynamics (the map the simulator integrates), python-control's ``c2d`` for the
exact zero-order hold, the RK4 polynomial written out for a scalar mode, and RK4's real-axis
stability limit for the largest stable sample time of a stiff arm.
"""
import json
import os

import numpy as np
import pytest

control = pytest.importorskip("control")

from fnnsmc_cg import cli  # noqa: E402
from fnnsmc_cg.linearize import linearize_loop, max_stable_Ts, plant_map, rk4_hold, zoh  # noqa: E402
from fnnsmc_cg.linearize.models import plant_model  # noqa: E402
from fnnsmc_cg.linearize.summary import rk4_vs_exact  # noqa: E402
from fnnsmc_cg.sim.stiffness import RK4_REAL_LIMIT  # noqa: E402
from symbolic.errors import ConfigError  # noqa: E402

Z1 = ("/work/venv/lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots/z1_description/urdf/"
      "z1.urdf")


@pytest.fixture(scope="module")
def loop():
    return linearize_loop("fnnsmc")


def _rk4_map(model, x, tau, Ts, n_sub):
    """n_sub classic RK4 steps of the arm's forward dynamics over Ts, tau held (plain NumPy)."""
    n = model.n

    def f(x):
        acc = np.asarray(model.forward(x[:n], x[n:], tau, np.zeros(n))).ravel()
        return np.concatenate([x[n:], acc])

    h = Ts / n_sub
    for _ in range(n_sub):
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize("n_sub", [1, 3])
def test_rk4_map_is_the_jacobian_of_the_simulated_rk4(loop, n_sub):
    model = plant_model("smooth")                 # the arm as linearised (tanh friction)
    pl = loop.plant_lin
    x0, tau0, n = np.concatenate([pl.q, pl.qdot]), np.asarray(pl.tau, float), loop.n
    Ts, d = loop.Ts, 1e-6
    Ad_fd = np.column_stack([(_rk4_map(model, x0 + d * e, tau0, Ts, n_sub) - _rk4_map(model, x0 - d * e, tau0, Ts,
                                                                                       n_sub)) / (2 * d)
                             for e in np.eye(2 * n)])
    Bd_fd = np.column_stack([(_rk4_map(model, x0, tau0 + d * e, Ts, n_sub) - _rk4_map(model, x0, tau0 - d * e, Ts,
                                                                                       n_sub)) / (2 * d)
                             for e in np.eye(n)])
    Ad, Bd, _ = loop.with_n_sub(n_sub).plant_sampled_matrices(Ts)
    assert np.allclose(Ad, Ad_fd, rtol=0, atol=1e-8) and np.allclose(Bd, Bd_fd, rtol=1e-6, atol=1e-10)


def test_exact_map_is_control_c2d_and_rk4_differs_by_little(loop):
    Ts = loop.Ts
    P = control.ss(loop.plant_lin.A, np.hstack([loop.plant_lin.B, loop.plant_lin.E]), np.eye(2 * loop.n), 0)
    Pd = control.c2d(P, Ts, method="zoh")
    Ad, Bd, Ed = loop.plant_sampled_matrices(Ts)            # n_sub None: the exact ZOH
    assert np.allclose(Ad, Pd.A, rtol=1e-12, atol=1e-14) and np.allclose(np.hstack([Bd, Ed]), Pd.B, atol=1e-14)
    d1 = rk4_vs_exact(loop.with_n_sub(1))
    d4 = rk4_vs_exact(loop.with_n_sub(4))
    assert d1["plant_map_difference"] < 1e-5 and d1["max_pole_shift"] < 1e-4
    assert d4["plant_map_difference"] < d1["plant_map_difference"] / 100    # fourth order: 4^4 = 256 smaller
    assert abs(d1["spectral_radius_rk4"] - d1["spectral_radius_exact"]) < 1e-8
    # the sampled closed loop of the RK4 map is the one python-control closes from its parts
    lp = loop.with_n_sub(1)
    Pu, K = lp.feedback_systems(Ts)
    cl = control.feedback(Pu, K, sign=+1)
    assert np.allclose(np.sort_complex(cl.poles()), np.sort_complex(np.linalg.eigvals(lp.matrices(Ts)[0])), atol=1e-9)


def test_rk4_polynomial_on_a_stiff_scalar_mode():
    lam, Ts = -3529.0, 1e-3
    A, B = np.array([[lam]]), np.array([[1.0]])
    for n_sub in (1, 2, 5):
        z = lam * Ts / n_sub
        R = 1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24
        Ad, Bd = rk4_hold(A, B, Ts, n_sub)
        assert Ad[0, 0] == pytest.approx(R ** n_sub, rel=1e-12)
        assert Bd[0, 0] == pytest.approx((R ** n_sub - 1) / lam, rel=1e-9)   # held input: (Ad - 1) / lambda
    assert abs(rk4_hold(A, B, Ts, 1)[0][0, 0]) > 1 > abs(zoh(A, B, Ts)[0][0, 0])       # outside RK4's region
    assert plant_map(A, B, Ts)[0][0, 0] == pytest.approx(np.exp(lam * Ts), rel=1e-12)


def test_with_n_sub_refuses_bad_values(loop):
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ConfigError, match="n_sub: expected None"):
            loop.with_n_sub(bad) if not isinstance(bad, str) else type(loop)(**{**loop.__dict__, "n_sub": bad})
    assert loop.with_n_sub(3).n_sub == 3 and loop.with_n_sub(3).with_n_sub(None).n_sub is None
    assert loop.discretisation() == "exact ZOH" and "n_sub = 3" in loop.with_n_sub(3).discretisation()
    with pytest.raises(ConfigError, match="n_sub set"):
        rk4_vs_exact(loop)


def test_cli_n_sub_refused_before_any_work(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["linearize", "--n-sub", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--n-sub" in err and "expected auto or an integer" in err


@pytest.mark.slow
def test_cli_n_sub_auto_json(tmp_path, capsys):
    out = tmp_path / "lin.json"
    assert cli.main(["linearize", "--controller", "pid", "--discrete", "--n-sub", "auto", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "n_sub = 1 (auto)" in text and "RK4 with n_sub = 1 (the simulator's map) against the exact ZOH" in text
    doc = json.loads(out.read_text())
    assert doc["plant_discretisation"].startswith("RK4, n_sub = 1") and doc["model"]["plant_discretisation"]
    rk = doc["rk4_vs_exact"]
    assert rk["plant_map_difference"] < 1e-5 and rk["spectral_radius_rk4"] < 1 and rk["rk4_unstable_modes"] == []


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists(Z1), reason="example-robot-data is not installed")
def test_stiff_arm_rk4_mode_outside_the_unit_circle():
    """The 7-joint z1 (gripper included) at Ts = 1 ms: RK4 with n_sub = 1 maps its fast damped mode
    outside the unit circle (the simulation diverges), the exact ZOH and n_sub = 2 (auto) do not."""
    from fnnsmc_cg import presets
    from fnnsmc_cg.robot_formats import resolve_robot

    m = resolve_robot(Z1)
    lp = linearize_loop(presets.controller_for("pid", m), None, "viscous", model=m)
    lam = float(np.max(np.abs(np.linalg.eigvals(lp.plant_lin.A).real)))
    r1, r2 = rk4_vs_exact(lp.with_n_sub(1)), rk4_vs_exact(lp.with_n_sub(2))
    assert r1["plant_spectral_radius_rk4"] > 1.5 and r1["plant_spectral_radius_exact"] < 1.01
    assert r1["spectral_radius_rk4"] > 1.5 > 1 > r1["spectral_radius_exact"]
    assert r2["spectral_radius_rk4"] < 1
    # with n_sub = 1 fixed, the largest stable Ts is RK4's real-axis limit for the fastest plant mode
    assert max_stable_Ts(lp.with_n_sub(1)) == pytest.approx(RK4_REAL_LIMIT / lam, rel=2e-3)
    assert len(r1["rk4_unstable_modes"]) >= 1 and r2["rk4_unstable_modes"] == []
    assert max(abs(complex(*z)) for z in r1["rk4_unstable_modes"]) == pytest.approx(lam, rel=1e-6)
