"""Plots: what they draw and return (Agg only, no windows)."""
import numpy as np
import pytest
from matplotlib.figure import Figure

from fnnsmc_cg.report import plots
from fnnsmc_cg.sim.simulate import simulate
from symbolic.errors import ConfigError


@pytest.fixture(scope="module")
def results():
    return [simulate(c, "disturbance", backend="vm", duration=0.3) for c in ("pid", "fnnsmc")]


@pytest.mark.parametrize("func", [plots.plot_positions, plots.plot_errors, plots.plot_torques])
@pytest.mark.parametrize("joint", [0, 1])
def test_axes_functions_draw_one_line_per_result(results, func, joint):
    lines = func(results, joint)
    extra = 1 if func is plots.plot_positions else 0          # the reference
    assert len(lines) == len(results) + extra
    ax = lines[0].axes
    assert all(line.axes is ax for line in lines)
    labels = [line.get_label() for line in lines]
    assert labels[extra:] == [r.controller for r in results]
    # the data drawn are the recorded signals
    y = {plots.plot_positions: results[1].q, plots.plot_errors: results[1].q_des - results[1].q,
         plots.plot_torques: results[1].tau}[func][:, joint]
    np.testing.assert_array_equal(lines[-1].get_ydata(), y)


def test_given_axes_are_used(results):
    fig = Figure()
    ax = fig.add_subplot(1, 1, 1)
    lines = plots.plot_torques(results[0], 1, ax=ax)
    assert lines[0].axes is ax and len(ax.lines) == 1


@pytest.mark.slow
def test_comparison_figure_layout(results):
    fig = plots.plot_comparison(results, title="Fig. 7")
    assert isinstance(fig, Figure)
    axes = fig.get_axes()
    assert len(axes) == 6                                    # 3 rows x 2 joints
    assert [len(a.lines) for a in axes] == [3, 3, 2, 2, 2, 2]  # subplots in row-major order
    assert fig._suptitle.get_text() == "Fig. 7"
    _assert_laid_out(fig)
    again = plots.plot_comparison(results[:1], fig=fig)
    assert again is fig and len(fig.get_axes()) == 6 and len(fig.get_axes()[0].lines) == 2
    own = plots.plot_comparison(results, fig=Figure(figsize=(10.0, 8.0), layout="constrained"))
    assert own.get_layout_engine() is not None  # a caller's layout engine is kept (it places the axes)


def _assert_laid_out(fig):
    """The fixed grid of the figure-level plots: every axes with its tick labels, axis labels and
    title inside the figure, no two overlapping, the suptitle above every axes title."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    whole = fig.bbox
    boxes = [ax.get_tightbbox(renderer) for ax in fig.get_axes()]
    for box in boxes:
        assert whole.x0 <= box.x0 and box.x1 <= whole.x1 and whole.y0 <= box.y0 and box.y1 <= whole.y1, box
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert a.x1 <= b.x0 or b.x1 <= a.x0 or a.y1 <= b.y0 or b.y1 <= a.y0, (a, b)
    if fig._suptitle is not None:
        title = fig._suptitle.get_window_extent(renderer)
        assert title.y1 <= whole.y1 and all(title.y0 >= ax.title.get_window_extent(renderer).y1
                                            for ax in fig.get_axes())


@pytest.mark.slow
def test_torque_ylim(results):
    fig = plots.plot_comparison(results, torque_ylim=(-100.0, 150.0))
    assert fig.get_axes()[4].get_ylim() == (-100.0, 150.0)
    with pytest.raises(ConfigError, match=r"ylim: expected \(low, high\) with low < high"):
        plots.plot_torques(results, 0, ylim=(5.0, 1.0))


@pytest.mark.slow
def test_fnnsmc_internals(results, tmp_path):
    lines = plots.plot_lyapunov(results[1])
    np.testing.assert_array_equal(lines[0].get_ydata(), results[1].signal("V"))
    wl = plots.plot_weight_norm(results[1])
    np.testing.assert_array_equal(wl[0].get_ydata(), results[1].signal("W_norm"))
    fig = plots.plot_fnnsmc_internals([results[1]])
    assert len(fig.get_axes()) == 2
    _assert_laid_out(fig)
    path = plots.save_png(fig, tmp_path / "sub" / "fnnsmc.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("call, match", [
    (lambda r: plots.plot_lyapunov(r[0]), r"name: expected one of the log names"),  # PID has no V
    (lambda r: plots.plot_positions(r, 2), r"joint: expected an integer in 0..1"),
    (lambda r: plots.plot_errors([], 0), r"results: expected at least one SimulationResult"),
    (lambda r: plots.save_png(Figure(), "out.pdf"), r"path: expected a file name ending in .png"),
    (lambda r: plots.save_png("not a figure", "x.png"), r"fig: expected a matplotlib Figure"),
])
def test_bad_input(results, call, match):
    with pytest.raises(ConfigError, match=match):
        call(results)


def test_envelope_keeps_the_ends_and_every_buckets_extremes_in_time_order():
    import numpy as np

    from fnnsmc_cg.report.plots import envelope
    x = np.arange(10003.0)
    y = np.sin(x / 7.0) + np.random.default_rng(0).normal(size=x.size)
    y[17] = np.nan
    ex, ey = envelope(x, y, 1000)
    assert ex[0] == 0 and ex[-1] == x[-1] and len(ex) <= 4 * 1001
    assert np.all(np.diff(ex) > 0)                             # a subsequence, in time order
    assert np.nanmax(ey) == np.nanmax(y) and np.nanmin(ey) == np.nanmin(y)
    k = 10                                                     # 10003 // 1000 samples per bucket
    for b in (0, 1, 500, 999):
        seg = slice(b * k, (b + 1) * k)
        kept = ey[(ex >= b * k) & (ex < (b + 1) * k)]
        assert np.nanmax(kept) == np.nanmax(y[seg]) and np.nanmin(kept) == np.nanmin(y[seg])
    short = np.arange(50.0)
    assert envelope(short, short, 20)[0] is short              # nothing to thin


def test_save_png_renders_envelopes_but_leaves_the_lines_data_and_style(tmp_path):
    import numpy as np
    from matplotlib.figure import Figure

    from fnnsmc_cg.report.plots import save_png
    fig = Figure(figsize=(4, 2))
    ax = fig.add_subplot(1, 1, 1)
    t = np.linspace(0, 10, 20000)
    (line,) = ax.step(t, np.sign(np.sin(50 * t)), where="post")
    (marks,) = ax.plot(t[:3000], t[:3000], "x")
    save_png(fig, tmp_path / "f.png", dpi=50)
    assert line.get_drawstyle() == "steps-post" and len(line.get_xdata()) == 20000
    np.testing.assert_array_equal(line.get_ydata(), np.sign(np.sin(50 * t)))
    assert len(marks.get_xdata()) == 3000
    assert (tmp_path / "f.png").stat().st_size > 0
