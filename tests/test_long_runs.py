"""Long runs (issue 13, item 6): 600 s stay finite with bounded adaptive parameters, and the
metrics-only mode's memory does not grow with the duration (the logged mode's grows per sample).

``docs/measurements.md`` has the 600 s figures of every controller in every scenario; the suite runs one
controller per scenario (each about 0.5 s compiled on a quiet 2-core machine)."""
import tracemalloc

import numpy as np
import pytest

from codegen import compile as cg
from fnnsmc_cg import presets
from fnnsmc_cg.sim.simulate import simulate

pytestmark = pytest.mark.skipif(not cg.compiler_available(), reason="no C compiler: 600 s in the VM take minutes")


def _block(ctrl, state, prefix):
    return np.array([v for name, v in zip(ctrl.state_names, state) if name.startswith(prefix)])


@pytest.mark.slow
@pytest.mark.parametrize("cname, sname", [("pid", "nominal"), ("af", "payload"), ("fnnsmc", "disturbance")])
def test_600_s_stay_finite_and_bounded(cname, sname):
    ctrl = presets.get_controller(cname)
    r = simulate(ctrl, sname, duration=600.0, log=False)
    assert r.diverged is None and r.n_samples == 600_000
    assert np.isfinite(r.x_final).all() and np.isfinite(r.state_final).all()
    m = r.streamed[None]
    assert all(np.isfinite(getattr(m, name)).all() for name in ("rms_error", "max_error", "max_torque"))
    # the tracking error of the second half stays that of a working controller (measured: PID 0.074,
    # AF 0.003, FNN-SMC 0.030 rad; the bound is the paper's PID error scale, far from a runaway)
    assert max(m.max_error_last_half) < 0.3
    if cname == "fnnsmc":
        # the projection keeps ||W||_F <= alpha_w (up to rounding of the radial scaling)
        assert np.linalg.norm(_block(ctrl, r.state_final, "W[")) <= presets.ALPHA_W * (1 + 1e-12)
    if cname == "af":
        assert np.abs(_block(ctrl, r.state_final, "theta[")).max() <= max(presets.AF_PARAMS["theta_max"])


def _peak(**kwargs) -> tuple:
    tracemalloc.start()
    try:
        r = simulate("pid", "nominal", **kwargs)
        return tracemalloc.get_traced_memory()[1], r
    finally:
        tracemalloc.stop()


@pytest.mark.slow
def test_metrics_only_memory_does_not_grow_and_logged_memory_is_per_sample():
    simulate("pid", "nominal", duration=1.0)                    # build, compile and load first
    short, _ = _peak(duration=10.0, log=False)
    long, r = _peak(duration=100.0, log=False)
    assert r.n_samples == 100_000 and r.t.size == 0
    # measured 0.15 MB for both: one chunk and the sums; 10 times the samples may not add 10 %
    assert long < 1.1 * short + 50_000
    logged, r = _peak(duration=10.0)
    ctrl = presets.get_controller("pid")
    per_sample = 8 * (5 * ctrl.n + ctrl.n_log + 1)    # x, tau, log, reference and t (module docstring)
    # the record itself plus one chunk and the sums (the metrics-only peak): nothing copied at the end
    assert logged <= per_sample * r.n_samples + 1.1 * short + 50_000
    assert logged >= per_sample * r.n_samples


def _table() -> None:
    """Print the 600 s table of ``docs/measurements.md``: every controller in every scenario, backend c, logged."""
    import time

    from fnnsmc_cg.sim.metrics import compute_metrics
    print("| scenario | controller | max \\|e\\| [rad] | max \\|e\\|, last 300 s | max \\|tau\\| [N m] | adaptive norm, max "
          "| integrator at 600 s | wall [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for sname in ("nominal", "payload", "disturbance"):
        for cname in ("pid", "af", "fnnsmc", "smc", "ct"):
            ctrl = presets.get_controller(cname)
            t0 = time.perf_counter()
            r = simulate(ctrl, sname, duration=600.0)
            wall = time.perf_counter() - t0
            if r.diverged is not None or not (np.isfinite(r.log).all() and np.isfinite(r.state_final).all()):
                raise SystemExit(f"{cname} in {sname}: diverged {r.diverged}")
            m = compute_metrics(r)
            norm = next((nm for nm in ("W_norm", "theta_norm") if nm in r.log_names), None)
            adapt = f"{norm.split('_')[0]} {np.max(r.signal(norm)):.4g}" if norm else "-"
            ints = [v for nm, v in zip(ctrl.state_names, r.state_final) if nm.startswith(("int_e", "sigma"))]
            print(f"| {sname} | {cname} | {max(m.max_error):.3g} | {max(m.max_error_last_half):.3g} | "
                  f"{max(m.max_torque):.4g} | {adapt} | {', '.join(f'{v:.3g}' for v in ints) or '-'} | {wall:.1f} |",
                  flush=True)
    for dur, log in ((60.0, False), (600.0, False), (60.0, True)):
        simulate("fnnsmc", "nominal", duration=1.0, log=log)
        tracemalloc.start()
        r = simulate("fnnsmc", "nominal", duration=dur, log=log)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"fnnsmc nominal {dur:g} s log={log}: tracemalloc peak {peak / 1e6:.3f} MB "
              f"({peak / r.n_samples:.1f} B per sample)")


if __name__ == "__main__":        # python tests/test_long_runs.py: the README's figures
    _table()
