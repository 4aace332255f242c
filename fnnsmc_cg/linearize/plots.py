"""Plots of a linear loop: Bode and Nyquist of each joint's broken loop, S/T singular values, the pole map.

Every plot function takes ``ax=None`` (a new Agg figure, never a window) and returns what it drew;
:func:`save_plots` writes them all as PNG.
"""
from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np

from symbolic import outputs
from symbolic.errors import ConfigError, check_positive

from fnnsmc_cg.linearize.margins import (broken_loop, closed_loop_poles, frequency_response, joint_margins, sensitivity,
                                         to_db)
from fnnsmc_cg.linearize.models import LinearLoop

__all__ = ["plot_bode", "plot_nyquist", "plot_sensitivity", "plot_poles", "plot_overview", "save_overview",
           "save_plots"]


def _new_axes(nrows: int = 1, ncols: int = 1, figsize=(6.4, 4.8)):
    # lazy: matplotlib is only needed for plots, and importing it would slow down every `import`
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def plot_bode(loop: LinearLoop, joint: int, ax=None, Ts: float | None = None, label: str | None = None):
    """Bode plot of :func:`broken_loop` ``L_joint``; ``ax``: 2 axes (magnitude, phase).

    python-control draws the crossover markers; the title gives the margins of
    :func:`joint_margins` (python-control's own title misses a phase crossover exactly at the
    Nyquist frequency of a sampled loop).

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    joint : int
        The joint whose torque input is broken, ``0 <= joint < n`` (the index; titles number joints from 1).
    ax : array_like of 2 matplotlib.axes.Axes, optional
        Magnitude and phase axes (default: a new Agg figure).
    Ts : float, optional
        None: continuous time (up to 1e5 rad/s); a number: the sampled loop [s] (up to ``pi / Ts``).
    label : str, optional
        The joint's label in the title (:func:`fnnsmc_cg.robot_formats.joint_labels`: ``"1 (joint1)"``);
        default its number from 1.

    Returns
    -------
    control.ControlPlot
        What ``control.bode_plot`` drew (lines, axes, figure).

    Raises
    ------
    ConfigError
        Bad ``joint`` or ``Ts`` (:func:`broken_loop`).
    """
    L = broken_loop(loop, joint, Ts)
    if ax is None:
        _fig, axs = _new_axes(2, 1)
        ax = axs
    ax = np.asarray(ax).reshape(2, 1)
    hi = 1e5 if Ts is None else math.pi / Ts
    cp = control.bode_plot(L, np.logspace(-3, math.log10(hi), 800), ax=ax, display_margins=True)
    m = joint_margins(loop, Ts, disk=False, exact_delay=False)[joint]
    up = "inf" if not math.isfinite(m.gain_margin_upper) else f"{to_db(m.gain_margin_upper):+.3g} dB"
    lo = "" if m.gain_margin_lower == 0 else f", down {to_db(m.gain_margin_lower):+.3g} dB"
    ax[0, 0].set_title(f"GM up {up}{lo}, PM {m.phase_margin_deg:.4g} deg (at {m.w_gain_crossover[0]:.4g} rad/s), "
                       f"DM {m.delay_margin_s:.3g} s" if m.w_gain_crossover else f"GM up {up}{lo}", fontsize=9)
    cp.set_plot_title(f"{loop.controller} ({'Ts = %g s' % Ts if Ts else 'continuous'}), loop broken at joint {_label(joint, label)}")
    return cp


def _label(joint: int, label) -> str:
    """A joint as every output labels it: ``label`` (``"2 (joint2)"``, :func:`fnnsmc_cg.robot_formats.joint_labels`)
    or its number from 1 (``joint + 1``)."""
    return str(joint + 1) if label is None else str(label)


def plot_nyquist(loop: LinearLoop, joint: int, ax=None, Ts: float | None = None, label: str | None = None):
    """Nyquist plot of ``L_joint``.

    The encirclement warning of ``control.nyquist_plot`` is switched off: ``L`` has open-loop
    poles on the stability boundary (the plant's and the controller's integrators) that the
    eigenvalue solver puts at +-1e-14 off it, which breaks python-control's count; closed-loop
    stability is decided from the closed-loop poles instead.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    joint : int
        The joint whose torque input is broken, ``0 <= joint < n`` (the index; titles number joints from 1).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: a new Agg figure).
    Ts : float, optional
        None: continuous time; a number: the sampled loop [s].
    label : str, optional
        The joint's label in the title (:func:`fnnsmc_cg.robot_formats.joint_labels`: ``"1 (joint1)"``);
        default its number from 1.

    Returns
    -------
    control.ControlPlot
        What ``control.nyquist_plot`` drew.

    Raises
    ------
    ConfigError
        Bad ``joint`` or ``Ts`` (:func:`broken_loop`).
    """
    L = broken_loop(loop, joint, Ts)
    if ax is None:
        _fig, axs = _new_axes()
        ax = axs[0, 0]
    cp = control.nyquist_plot(L, ax=ax, warn_encirclements=False)
    ax.set_title(f"{loop.controller}: Nyquist, loop broken at joint {_label(joint, label)}")
    return cp


def plot_sensitivity(loop: LinearLoop, ax=None, Ts: float | None = None):
    """Singular values of S and T at the torque inputs over frequency; returns the lines.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: a new Agg figure); log-log, frequency in [rad/s].
    Ts : float, optional
        None: continuous time; a number: the sampled loop [s] (see :func:`sensitivity`).

    Returns
    -------
    list of matplotlib.lines.Line2D
        ``2 n`` lines: the singular values of S and of T [-], alternating per index.

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    sens = sensitivity(loop, Ts=Ts)
    if ax is None:
        _fig, axs = _new_axes()
        ax = axs[0, 0]
    lines = []
    for i in range(loop.n):
        lines += ax.loglog(sens.omega, sens.sigma_S[i], "C0", lw=1.5 - 0.5 * i, label="sigma(S)" if i == 0 else None)
        lines += ax.loglog(sens.omega, sens.sigma_T[i], "C1", lw=1.5 - 0.5 * i, label="sigma(T)" if i == 0 else None)
    ax.axhline(sens.Ms, color="C0", ls=":", lw=0.8)
    ax.set_xlabel("omega [rad/s]")
    ax.set_ylabel("singular value")
    ax.set_title(f"{loop.controller}: Ms = {sens.Ms:.3g}, Mt = {sens.Mt:.3g}")
    ax.legend()
    ax.grid(True, which="both", lw=0.3)
    return lines


def plot_poles(loop: LinearLoop, ax=None, Ts: float | None = None):
    """Closed-loop poles: the s-plane (continuous, symlog real axis) or, with ``Ts``, the z-plane with the unit circle.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: a new Agg figure).
    Ts : float, optional
        None: the continuous loop's poles [rad/s]; a number: the sampled loop's at that sample
        time (ZOH plant, controller as implemented), drawn with the unit circle (stable inside).

    Returns
    -------
    list of matplotlib.lines.Line2D
        The marker line of the poles (then, sampled, the unit circle).

    Raises
    ------
    ConfigError
        ``Ts`` is not a number > 0.
    """
    if ax is None:
        _fig, axs = _new_axes()
        ax = axs[0, 0]
    if Ts is None:
        p = closed_loop_poles(loop)
        pts = ax.plot(p.real, p.imag, "x", ms=8)
        ax.set_xscale("symlog", linthresh=1e-2)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_xlabel("Re [rad/s]")
        ax.set_ylabel("Im [rad/s]")
        ax.set_title(f"{loop.controller}: closed-loop poles")
    else:
        Ts = float(check_positive("Ts", Ts, ConfigError))
        p = np.linalg.eigvals(loop.matrices(Ts)[0])
        th = np.linspace(0, 2 * math.pi, 361)
        pts = ax.plot(p.real, p.imag, "x", ms=8)
        pts += ax.plot(np.cos(th), np.sin(th), "k", lw=0.6)
        ax.set_aspect("equal")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
        ax.set_title(f"{loop.controller}: closed-loop poles, z-plane (Ts = {Ts:g} s), "
                     f"max |z| = {np.abs(p).max():.6g}", fontsize=9)
    ax.grid(True, lw=0.3)
    return pts


def _tick_text(v: float, _pos=None) -> str:
    """A tick label without mathtext: ``1e+03`` style for powers of ten, else ``%g``."""
    if v == 0:
        return "0"
    k = math.log10(abs(v))
    if abs(k - round(k)) < 1e-9 and abs(k) >= 3:
        return ("-" if v < 0 else "") + f"1e{int(round(k))}"
    return f"{v:g}"


def plot_overview(loop: LinearLoop, axs=None):
    """One figure of a loop: ``|L_j|`` and phase of every joint's broken loop, S/T singular values, poles.

    Drawn with plain Matplotlib on the exact frequency response, with few ticks, no minor ticks
    and no legends (the figures go in the titles), so that the ``fnnsmc-cg paper`` report needs one
    quick figure per controller.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (continuous time).
    axs : array of 4 matplotlib.axes.Axes, optional
        ``[[magnitude, S/T], [phase, poles]]`` (default: a new 2 x 2 Agg figure).

    Returns
    -------
    list of matplotlib.lines.Line2D
        Every line drawn.
    """
    # lazy: matplotlib only for plots
    from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, MaxNLocator, NullLocator

    if axs is None:
        _fig, axs = _new_axes(2, 2, (9.6, 6.4))
    axs = np.asarray(axs).reshape(2, 2)
    w = np.logspace(-3, 5, 400)
    lines = []
    ms = joint_margins(loop, disk=False)
    for j in range(loop.n):
        H = frequency_response(broken_loop(loop, j), w)[:, 0, 0]
        lines += axs[0, 0].semilogx(w, 20 * np.log10(np.abs(H)), lw=1)
        lines += axs[1, 0].semilogx(w, np.degrees(np.unwrap(np.angle(H))), lw=1)
    pms = ", ".join(f"{m.phase_margin_deg:.4g}" for m in ms)
    axs[0, 0].axhline(0, color="k", lw=0.5)
    axs[0, 0].set_ylabel("|L_j| [dB]")
    axs[0, 0].set_title(f"{loop.controller} ({loop.friction}, {loop.robust}): L_j, PM {pms} deg", fontsize=9)
    axs[1, 0].axhline(-180, color="k", lw=0.5)
    axs[1, 0].set_ylabel("phase L_j [deg]")
    axs[1, 0].set_xlabel("omega [rad/s]")
    sens = sensitivity(loop, omega=w)
    lines += axs[0, 1].loglog(w, sens.sigma_S[0], "C0", lw=1)
    lines += axs[0, 1].loglog(w, sens.sigma_T[0], "C1", lw=1)
    axs[0, 1].set_title(f"max sigma of S (blue, Ms = {sens.Ms:.3g}) and T (orange, Mt = {sens.Mt:.3g})", fontsize=9)
    axs[0, 1].set_xlabel("omega [rad/s]")
    p = closed_loop_poles(loop)
    lines += axs[1, 1].plot(p.real, p.imag, "x", ms=8)
    axs[1, 1].set_xscale("symlog", linthresh=1e-2)
    lo = math.floor(math.log10(max(-p.real.min(), 1e-2)))
    axs[1, 1].xaxis.set_major_locator(FixedLocator([-(10.0 ** k) for k in range(lo, -2, -2)] + [0.0]))
    axs[1, 1].axvline(0, color="k", lw=0.5)
    axs[1, 1].set_xlabel("Re [rad/s]")
    axs[1, 1].set_ylabel("Im [rad/s]")
    axs[1, 1].set_title("closed-loop poles", fontsize=9)
    plain = FuncFormatter(_tick_text)   # plain tick labels: mathtext (10^k) costs more than the rest of the figure
    for a in axs.ravel():
        if a.get_xscale() == "log":
            a.xaxis.set_major_locator(LogLocator(numticks=5))
        if a.get_yscale() == "log":
            a.yaxis.set_major_locator(LogLocator(numticks=5))
        elif a is not axs[1, 1]:
            a.yaxis.set_major_locator(MaxNLocator(5))
        for axis in (a.xaxis, a.yaxis):
            axis.set_minor_locator(NullLocator())
            axis.set_major_formatter(plain)
        a.grid(True, lw=0.3)
    return lines


def save_overview(loop: LinearLoop, directory, tag: str | None = None):
    """Write :func:`plot_overview` of ``loop`` as ``linearize_<tag>_overview.png``.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop.
    directory : str or os.PathLike
        Output directory (created if missing).
    tag : str, optional
        File-name tag (default ``loop.kind``).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    d = outputs.output_dir(directory, "plot")     # created if missing; a symlinked directory is refused
    fig, axs = _new_axes(2, 2, (9.6, 6.4))
    plot_overview(loop, axs)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.95, wspace=0.22, hspace=0.25)
    path = d / f"linearize_{tag or loop.kind}_overview.png"
    _save(fig, path, 80)
    return path


def _save(fig, path: Path, dpi: int) -> None:
    """``fig`` as PNG by the output rule (:mod:`symbolic.outputs`: a temporary name, then renamed)."""
    with outputs.atomic_open(path, "wb") as fh:
        fig.savefig(fh, dpi=dpi, format="png")


def save_plots(loop: LinearLoop, directory, *, discrete: bool = False, labels=None) -> list:
    """Write Bode and Nyquist plots per joint, the S/T singular values and the pole map as PNG.

    Parameters
    ----------
    loop : LinearLoop
        The linearised loop (:func:`~fnnsmc_cg.linearize.models.linearize_loop`).
    directory : str or os.PathLike
        Output directory (created if missing).
    discrete : bool
        Plot the sampled loop at ``loop.Ts`` instead of the continuous-time one (the pole map in
        the z-plane with the unit circle).
    labels : sequence of str, optional
        One label per joint for the Bode and Nyquist titles (:func:`fnnsmc_cg.robot_formats.joint_labels`);
        default the joints' numbers from 1.

    Returns
    -------
    list of pathlib.Path
        The ``2 n + 2`` files written, ``linearize_<kind>_<continuous|discrete>_*.png``.
    """
    d = outputs.output_dir(directory, "plot")     # created if missing; a symlinked directory is refused
    Ts = loop.Ts if discrete else None
    tag = f"{loop.kind}_{'discrete' if discrete else 'continuous'}"
    paths = []
    for j in range(loop.n):
        fig, axs = _new_axes(2, 1, (6.4, 6.4))
        label = None if labels is None else labels[j]
        plot_bode(loop, j, axs, Ts, label)
        paths.append(d / f"linearize_{tag}_bode_joint{j + 1}.png")
        _save(fig, paths[-1], 100)
        fig, axs = _new_axes()
        plot_nyquist(loop, j, axs[0, 0], Ts, label)
        paths.append(d / f"linearize_{tag}_nyquist_joint{j + 1}.png")
        _save(fig, paths[-1], 100)
    fig, axs = _new_axes()
    plot_sensitivity(loop, axs[0, 0], Ts)
    paths.append(d / f"linearize_{tag}_sensitivity.png")
    _save(fig, paths[-1], 100)
    fig, axs = _new_axes()
    plot_poles(loop, axs[0, 0], Ts)
    paths.append(d / f"linearize_{tag}_poles.png")
    _save(fig, paths[-1], 100)
    return paths
