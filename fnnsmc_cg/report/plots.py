"""Figures in the manner of Figs. 4, 6, 7 (positions, tracking errors, torques per joint, several
controllers overlaid) and the FNN-SMC internals V(t) and ||W||(t).

Figures are built with :class:`matplotlib.figure.Figure` directly (no pyplot, no window, any
backend-free PNG via Agg).  Axes-level functions take ``ax=None`` and return the list of artists
they drew; figure-level functions take ``fig=None`` and return the Figure.
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from symbolic import outputs
from symbolic.errors import ConfigError

__all__ = [
    "plot_positions",
    "plot_errors",
    "plot_torques",
    "plot_comparison",
    "plot_lyapunov",
    "plot_weight_norm",
    "plot_fnnsmc_internals",
    "save_png",
    "envelope",
]


def _results(results) -> list:
    seq = [results] if hasattr(results, "q") else list(results)
    if not seq:
        raise ConfigError("results: expected at least one SimulationResult, got none")
    return seq


def _ax(ax):
    if ax is None:
        fig = Figure(figsize=(6.4, 3.2))
        ax = fig.add_subplot(1, 1, 1)
    return ax


def _check_joint(results, joint: int) -> None:
    n = results[0].q.shape[1]
    if isinstance(joint, bool) or not isinstance(joint, int) or not 0 <= joint < n:
        raise ConfigError(f"joint: expected an integer in 0..{n - 1}, got {joint!r}")


def _labels(results) -> list:
    """Legend labels: the controller names, or the scenarios when one controller is shown several times."""
    names = [r.controller for r in results]
    if len(set(names)) < len(names):
        return [f"{r.controller} ({r.scenario})" for r in results]
    return names


#: Margins and gaps [in] of the figure-level plots' grids: those matplotlib's constrained layout
#: chose for the paper's figures (tick labels of up to about 6 characters), fixed, so that saving a
#: figure draws it once instead of laying it out and drawing it twice (about 3x faster to save).
_COMPARISON_MARGINS = {"left": 0.80, "right": 0.08, "bottom": 0.48, "top": 0.51, "wgap": 0.83, "hgap": 0.34}
_TITLE_PAD = 0.04  # [in] from the figure's top edge to its suptitle's (constrained layout's pad)
_INTERNALS_MARGINS = {"left": 0.70, "right": 0.08, "bottom": 0.48, "top": 0.06, "wgap": 0.0, "hgap": 0.36}


def _grid(fig: Figure, nrows: int, ncols: int, left: float, right: float, bottom: float, top: float,
          wgap: float, hgap: float) -> dict:
    """``gridspec_kw`` placing an ``nrows x ncols`` grid by margins and gaps in inches on ``fig``.

    A figure with a layout engine of its own (a ``fig`` the caller made with one) keeps it: the
    engine then places the axes and these values are not used.
    """
    if fig.get_layout_engine() is not None:
        return {}
    width, height = fig.get_size_inches()
    ax_w = (width - left - right - (ncols - 1) * wgap) / ncols
    ax_h = (height - bottom - top - (nrows - 1) * hgap) / nrows
    if ax_w <= 0 or ax_h <= 0:  # a figure too small for the margins: matplotlib's default placement
        return {}
    return {"left": left / width, "right": 1.0 - right / width, "bottom": bottom / height, "top": 1.0 - top / height,
            "wspace": wgap / ax_w, "hspace": hgap / ax_h}


def plot_positions(results, joint: int = 0, ax=None) -> list:
    """``q_joint(t)`` of each result and the reference ``q_des`` (dashed, from the first result).

    Parameters
    ----------
    results : SimulationResult or sequence of them
        The runs to overlay (at least one); each is drawn on its own time axis ``t`` [s].
    joint : int
        Joint index, 0-based (``0 <= joint < n``); default 0.
    ax : matplotlib.axes.Axes, optional
        Drawn into; default the axes of a new 6.4 x 3.2 in Figure (no window).

    Returns
    -------
    list of matplotlib.lines.Line2D
        The reference first, then one line per result (positions [rad] against t [s]).

    Raises
    ------
    ConfigError
        ``results`` is empty or ``joint`` is not an integer in ``0..n-1``.
    """
    results = _results(results)
    _check_joint(results, joint)
    ax = _ax(ax)
    r0 = results[0]
    lines = ax.plot(r0.t, r0.q_des[:, joint], "k--", lw=1.0, label="reference")
    for r, lab in zip(results, _labels(results)):
        lines += ax.plot(r.t, r.q[:, joint], lw=1.0, label=lab)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"q{joint + 1} [rad]")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return lines


def plot_errors(results, joint: int = 0, ax=None) -> list:
    """Tracking error ``e = q_des - q`` (eq. 12) of each result; returns one Line2D per result.

    Parameters
    ----------
    results : SimulationResult or sequence of them
        The runs to overlay (at least one); each is drawn on its own time axis ``t`` [s].
    joint : int
        Joint index, 0-based (``0 <= joint < n``); default 0.
    ax : matplotlib.axes.Axes, optional
        Drawn into; default the axes of a new 6.4 x 3.2 in Figure (no window).

    Returns
    -------
    list of matplotlib.lines.Line2D
        One line per result, ``e_joint`` [rad] against t [s].

    Raises
    ------
    ConfigError
        ``results`` is empty or ``joint`` is not an integer in ``0..n-1``.
    """
    results = _results(results)
    _check_joint(results, joint)
    ax = _ax(ax)
    lines = []
    for r, lab in zip(results, _labels(results)):
        lines += ax.plot(r.t, r.q_des[:, joint] - r.q[:, joint], lw=1.0, label=lab)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"e{joint + 1} [rad]")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return lines


def plot_torques(results, joint: int = 0, ax=None, ylim: tuple | None = None) -> list:
    """Torque ``tau_joint`` of each result as a zero-order-hold staircase; one Line2D per result.

    ``ylim`` (N m) fixes the vertical range, e.g. to look past the PID's initial ``Kd qdot_des(0)`` spike.

    Parameters
    ----------
    results : SimulationResult or sequence of them
        The runs to overlay (at least one); each is drawn on its own time axis ``t`` [s].
    joint : int
        Joint index, 0-based (``0 <= joint < n``); default 0.
    ax : matplotlib.axes.Axes, optional
        Drawn into; default the axes of a new 6.4 x 3.2 in Figure (no window).
    ylim : (low, high), optional
        Vertical range [N m], ``low < high`` (default: automatic).

    Returns
    -------
    list of matplotlib.lines.Line2D
        One staircase per result, ``tau_joint`` [N m] against t [s].

    Raises
    ------
    ConfigError
        ``results`` is empty, ``joint`` is not an integer in ``0..n-1``, or ``ylim`` is not a
        pair with ``low < high``.
    """
    results = _results(results)
    _check_joint(results, joint)
    ax = _ax(ax)
    lines = []
    for r, lab in zip(results, _labels(results)):
        lines += ax.step(r.t, r.tau[:, joint], where="post", lw=0.8, label=lab)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"tau{joint + 1} [N m]")
    if ylim is not None:
        if not isinstance(ylim, (tuple, list)) or len(ylim) != 2 or not ylim[0] < ylim[1]:
            raise ConfigError(f"ylim: expected (low, high) with low < high, got {ylim!r}")
        ax.set_ylim(*ylim)
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return lines


def plot_comparison(results, fig=None, title: str | None = None, torque_ylim: tuple | None = None) -> Figure:
    """Figs. 4, 6, 7: rows position / error / torque, one column per joint, controllers overlaid.

    Parameters
    ----------
    results : SimulationResult or sequence of them
        Same scenario and joint count (not enforced: each is drawn on its own time axis).
    fig : matplotlib.figure.Figure, optional
        Drawn into (cleared first); default a new 3 x n figure of 5n x 8 in. Without a layout
        engine of its own the axes sit on a fixed grid (:data:`_COMPARISON_MARGINS`).
    title : str, optional
        Default ``"<scenario>"`` of the first result.
    torque_ylim : (low, high), optional
        Vertical range of the torque row [N m] (default: automatic).

    Returns
    -------
    matplotlib.figure.Figure
        ``fig`` (or the new figure) with 3 x n axes: q and q_des [rad], e [rad], tau [N m].

    Raises
    ------
    ConfigError
        ``results`` is empty or ``torque_ylim`` is not a pair with ``low < high``.
    """
    results = _results(results)
    n = results[0].q.shape[1]
    if fig is None:
        fig = Figure(figsize=(5.0 * n, 8.0))
    else:
        fig.clear()
    axes = fig.subplots(3, n, sharex=True, squeeze=False, gridspec_kw=_grid(fig, 3, n, **_COMPARISON_MARGINS))
    for j in range(n):
        plot_positions(results, j, axes[0][j])
        plot_errors(results, j, axes[1][j])
        plot_torques(results, j, axes[2][j], ylim=torque_ylim)
        axes[0][j].set_title(f"joint {j + 1}")
    kw = {} if fig.get_layout_engine() is not None else {"y": 1.0 - _TITLE_PAD / fig.get_size_inches()[1]}
    fig.suptitle(title if title is not None else f"scenario: {results[0].scenario}", **kw)
    return fig


def _log_line(results, name: str, ax, ylabel: str, logy: bool) -> list:
    results = _results(results)
    ax = _ax(ax)
    lines = []
    for r, lab in zip(results, _labels(results)):
        y = r.signal(name)
        lines += ax.plot(r.t, y, lw=1.0, label=lab)
    if logy:
        ax.set_yscale("symlog", linthresh=1e-6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    return lines


def plot_lyapunov(results, ax=None, logy: bool = True) -> list:
    """``V(t) = 1/2 s^T M_R s + 1/2 sigma^T P sigma`` (log entry ``"V"``) of FNN-SMC results.

    The sliding-variable and integral part of the Lyapunov function (23), with s of eq. (13).

    Parameters
    ----------
    results : SimulationResult or sequence of them
        FNN-SMC runs (at least one), each logging ``"V"``.
    ax : matplotlib.axes.Axes, optional
        Drawn into; default the axes of a new 6.4 x 3.2 in Figure (no window).
    logy : bool
        Symmetric-log vertical axis (linear below 1e-6); default True.

    Returns
    -------
    list of matplotlib.lines.Line2D
        One line per result, V [J] against t [s].

    Raises
    ------
    ConfigError
        A result without a ``"V"`` log entry (not an FNN-SMC run), or ``results`` is empty.
    """
    return _log_line(results, "V", ax, "V [J]", logy)


def plot_weight_norm(results, ax=None) -> list:
    """``||W||_F(t)`` (log entry ``"W_norm"``) of FNN-SMC results; one Line2D per result.

    W is the FNN output weight matrix of eq. (9), adapted by (22) and projected onto
    ``||W||_F <= alpha_w``.

    Parameters
    ----------
    results : SimulationResult or sequence of them
        FNN-SMC runs (at least one), each logging ``"W_norm"``.
    ax : matplotlib.axes.Axes, optional
        Drawn into; default the axes of a new 6.4 x 3.2 in Figure (no window).

    Returns
    -------
    list of matplotlib.lines.Line2D
        One line per result, ``||W||_F`` [N m] against t [s].

    Raises
    ------
    ConfigError
        ``results`` is empty or a result has no ``"W_norm"`` log entry.
    """
    return _log_line(results, "W_norm", ax, "||W||_F [N m]", False)


def plot_fnnsmc_internals(results, fig=None) -> Figure:
    """Two stacked axes: V(t) and ||W||(t).

    Parameters
    ----------
    results : SimulationResult or sequence of them
        FNN-SMC runs (at least one), logging ``"V"`` and ``"W_norm"``.
    fig : matplotlib.figure.Figure, optional
        Drawn into (cleared first); default a new 6.4 x 5.0 in figure. Without a layout engine
        of its own the axes sit on a fixed grid (:data:`_INTERNALS_MARGINS`).

    Returns
    -------
    matplotlib.figure.Figure
        Top: :func:`plot_lyapunov`; bottom: :func:`plot_weight_norm`.

    Raises
    ------
    ConfigError
        ``results`` is empty or lacks the ``"V"``/``"W_norm"`` log entries.
    """
    if fig is None:
        fig = Figure(figsize=(6.4, 5.0))
    else:
        fig.clear()
    ax1, ax2 = fig.subplots(2, 1, sharex=True, gridspec_kw=_grid(fig, 2, 1, **_INTERNALS_MARGINS))
    plot_lyapunov(results, ax1)
    plot_weight_norm(results, ax2)
    return fig


def envelope(x: np.ndarray, y: np.ndarray, buckets: int) -> tuple:
    """The min-max envelope of a time series: per bucket of samples, its smallest and largest value.

    A polyline through ``(x, y)`` with ``x`` increasing, drawn ``buckets`` pixels wide, is drawn
    the same through the envelope: in each of ``buckets`` equal runs of samples the first and last
    point and the points of the minimum and maximum, in time order (at most 4 per bucket; a
    non-finite value is never a minimum or maximum).  Used by
    :func:`save_png` for rendering only; the lines keep their data.

    Parameters
    ----------
    x, y : numpy.ndarray, shape (N,)
        The polyline, ``x`` non-decreasing.
    buckets : int
        Number of runs (about the drawn width in pixels), >= 1.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The kept points (the input itself when it has no more than ``4 buckets`` points).
    """
    n = len(x)
    if n <= 4 * buckets:
        return x, y
    k = n // buckets                      # samples per bucket; the remainder is one more bucket
    m = buckets * k
    lo = np.where(np.isfinite(y), y, np.inf)
    hi = np.where(np.isfinite(y), y, -np.inf)
    starts = np.arange(0, m, k)
    parts = [starts, starts + k - 1, starts + np.argmin(lo[:m].reshape(buckets, k), axis=1),
             starts + np.argmax(hi[:m].reshape(buckets, k), axis=1)]
    if m < n:
        parts += [np.array([m, n - 1, m + int(np.argmin(lo[m:])), m + int(np.argmax(hi[m:]))])]
    idx = np.unique(np.concatenate(parts))
    return x[idx], y[idx]


@contextlib.contextmanager
def _rendered_envelopes(fig: Figure, dpi: float):
    """Inside the block, the long time-series lines of ``fig`` hold their min-max envelope at the
    drawn width (:func:`envelope`, steps expanded first); their data is restored afterwards.
    Rendering a 10 s run at 1 kHz (20,000 step vertices per torque line) then costs what the pixels
    need, not what the samples are."""
    saved = []
    try:
        for ax in fig.axes:
            width = max(1, int(ax.get_position().width * fig.get_figwidth() * dpi))
            for line in ax.get_lines():
                x, y = np.asarray(line.get_xdata(orig=True), float), np.asarray(line.get_ydata(orig=True), float)
                if (len(x) <= 4 * width or line.get_marker() not in (None, "None", "", " ")
                        or np.any(np.diff(x) < 0)):
                    continue
                style = line.get_drawstyle()
                xs, ys = x, y
                if style == "steps-post":
                    xs, ys = np.repeat(x, 2)[1:], np.repeat(y, 2)[:-1]
                elif style != "default":
                    continue
                saved.append((line, x, y, style))
                ex, ey = envelope(xs, ys, width)
                line.set_drawstyle("default")
                line.set_data(ex, ey)
        yield
    finally:
        for line, x, y, style in saved:
            line.set_data(x, y)
            line.set_drawstyle(style)


def save_png(fig: Figure, path, dpi: int = 120) -> Path:
    """Write ``fig`` as PNG to ``path`` (parent directories created), atomically; returns the path.

    The image goes to a temporary file ``.<name>.*.tmp`` in the same directory, which then
    replaces ``path``: a reader never sees half an image, and a failed write leaves ``path`` as it
    was (the temporary file is removed).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save.
    path : str or path-like
        Output file, ending in ``.png`` (overwritten).
    dpi : int
        Resolution [dots per inch]; default 120.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    ConfigError
        ``fig`` is not a Figure or ``path`` does not end in ``.png``.
    OSError
        The file cannot be written (its ``filename`` is ``path``).
    """
    if not isinstance(fig, Figure):
        raise ConfigError(f"fig: expected a matplotlib Figure, got {type(fig).__name__}")
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ConfigError(f"path: expected a file name ending in .png, got {str(path)!r}")
    try:
        if not os.path.lexists(path.parent):
            path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        err.filename = err.filename or str(path)
        raise
    with outputs.atomic_open(path, "wb") as fh:     # temporary name, then rename; a link is refused
        with _rendered_envelopes(fig, dpi):  # render the pixels, not every sample (data restored)
            fig.savefig(fh, dpi=dpi, format="png")
    return path
