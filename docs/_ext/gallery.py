"""Write ``docs/gallery.md`` and its figures at build time by running the toolkit: the paper's figures.

The figures are the ones ``fnnsmc-cg paper`` writes (``fig_<scenario>.png`` for PID, AF and FNN-SMC
in each scenario of Section IV, cf. Figs. 4, 6, 7, and ``fig_fnnsmc_internals.png``): the same
simulations (:func:`fnnsmc_cg.sim.simulate.simulate` of every controller of
:data:`fnnsmc_cg.report.claims.COMPARED` in every scenario of
:data:`fnnsmc_cg.report.claims.SCENARIOS`, each scenario's own duration, the ``"c"`` backend) drawn
by the same functions (:func:`fnnsmc_cg.report.plots.plot_comparison`,
:func:`~fnnsmc_cg.report.plots.plot_fnnsmc_internals`, :func:`~fnnsmc_cg.report.plots.save_png`).
Nothing on the page is typed by hand: the captions name the command and the settings the figures
were made with.

The PNGs go to ``docs/_gallery/`` (not in the repository) together with ``key.json``: :func:`source_key`, a SHA-256 of
the package sources, this file and the settings, and the figures' captions. A build whose key matches reuses them (about 6 s
saved on two cores), any change of the code draws them again.  ``FNNSMC_GALLERY_DURATION=SECONDS``
makes shorter runs (the captions then say so).
"""
from __future__ import annotations

import hashlib
import os
import pathlib
import time

PAGE = "gallery.md"
FIG_DIR = "_gallery"
BACKEND = "c"
DURATION_ENV = "FNNSMC_GALLERY_DURATION"
PACKAGES = ("symbolic", "codegen", "fnnsmc_cg")


def source_key(root: str, duration, backend: str = BACKEND) -> str:
    """The cache key of the figures: SHA-256 over the package sources, this file and the settings.

    Parameters
    ----------
    root : str
        The project's checkout (the directory holding ``symbolic/``, ``codegen/``, ``fnnsmc_cg/``).
    duration : float or None
        Seconds per run; None for each scenario's own duration (what ``fnnsmc-cg paper`` runs).
    backend : str
        The simulation backend (``"c"``, ``"vm"``).

    Returns
    -------
    str
        64 hexadecimal digits; equal keys mean equal inputs of the figures.
    """
    import matplotlib

    h = hashlib.sha256(f"{duration!r} {backend} matplotlib {matplotlib.__version__}\n".encode())
    files = [("docs/_ext/gallery.py", pathlib.Path(__file__))]
    for pkg in PACKAGES:
        files += [(p.relative_to(root).as_posix(), p) for p in sorted((pathlib.Path(root) / pkg).rglob("*.py"))]
    for name, path in files:
        h.update(f"{name}\n".encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def figures(out_dir: str, duration=None, backend: str = BACKEND) -> list:
    """Simulate the paper's comparison and draw its figures into ``out_dir``, as ``fnnsmc-cg paper`` does.

    Parameters
    ----------
    out_dir : str
        Directory of the PNG files (created).
    duration : float or None
        Seconds per run (more than :data:`fnnsmc_cg.report.claims.T_SWITCH`, when the disturbance
        starts); None for each scenario's own duration, the paper's runs.
    backend : str
        The simulation backend (``"c"``: the compiled closed loop, what ``fnnsmc-cg paper`` uses).

    Returns
    -------
    list of dict
        One entry per figure, in the order of the report: ``file`` (the PNG's name), ``scenario``
        (a scenario name, or None for the internals), ``controllers`` (their labels), ``duration``
        (the simulated time [s]), ``samples`` (per run) and ``backend`` (the one that ran: ``"vm"`` when
        the C compiler is missing, :func:`~fnnsmc_cg.sim.simulate.simulate`'s fallback).
    """
    import numpy as np

    from fnnsmc_cg.report.claims import COMPARED, SCENARIOS, label
    from fnnsmc_cg.report.paper import T_SKIP_PLOT
    from fnnsmc_cg.report.plots import plot_comparison, plot_fnnsmc_internals, save_png
    from fnnsmc_cg.sim.simulate import simulate

    out = pathlib.Path(out_dir)
    entries, internals = [], []
    for sc in SCENARIOS:
        shown = [simulate(c, sc, backend=backend, duration=duration) for c in COMPARED]
        internals.append(next(r for r, c in zip(shown, COMPARED) if c == "fnnsmc"))
        # the torque axis as in report/paper.py: from T_SKIP_PLOT on, padded by 10 %
        vals = np.concatenate([r.tau[r.t >= T_SKIP_PLOT].ravel() for r in shown])
        lo, hi = float(vals.min()), float(vals.max())
        pad = 0.1 * (hi - lo or 1.0)
        title = (f"{sc}: PID, AF and FNN-SMC (cf. Figs. 4, 6, 7); torque axis from t >= {T_SKIP_PLOT:g} s "
                 "(PID's Kd qdot_des(0) spike clipped)")
        name = f"fig_{sc}.png"
        save_png(plot_comparison(shown, torque_ylim=(lo - pad, hi + pad), title=title), out / name)
        entries.append({"file": name, "scenario": sc, "controllers": [label(c) for c in COMPARED],
                        "duration": float(shown[0].duration), "samples": int(shown[0].t.size),
                        "backend": shown[0].backend})
    save_png(plot_fnnsmc_internals(internals), out / "fig_fnnsmc_internals.png")
    entries.append({"file": "fig_fnnsmc_internals.png", "scenario": None, "controllers": [label("fnnsmc")],
                    "duration": float(internals[0].duration), "samples": int(internals[0].t.size),
                    "backend": internals[0].backend})
    return entries


_WHAT = {
    "nominal": ("Sec. IV.A, cf. Fig. 4: q_des = 0.5 sin(pi t) [rad] on both joints from q(0) = [0.1, -0.1] rad, "
                "De = 0.5 sin(t) [N m] (eq. 29) and the paper's Coulomb friction"),
    "payload": ("Sec. IV.B, cf. Fig. 6: as nominal with 2 kg added to each link of the plant; "
                "the controllers keep their nominal model"),
    "disturbance": "Sec. IV.B, cf. Fig. 7: as nominal plus d_e(t) = [25, 50] sin(15 t) [N m] from t = 3 s",
}


def render(entries: list, duration, backend: str, seconds: float, cached: bool) -> str:
    """The page ``gallery.md`` for the figures :func:`figures` made.

    Parameters
    ----------
    entries : list of dict
        What :func:`figures` returned (or the cached copy of it).
    duration : float or None
        The ``duration`` the figures were made with (None: the scenarios' own, the paper's).
    backend : str
        The simulation backend they were made with.
    seconds : float
        Wall time of making them [s] (reported on the page).
    cached : bool
        Whether this build reused figures of an earlier build with the same inputs.

    Returns
    -------
    str
        The Markdown (MyST) page: an introduction, then one figure directive per entry with a
        caption naming the command and the settings.
    """
    command = "fnnsmc-cg paper" + ("" if backend == "c" else f" --backend {backend}")
    if duration is not None:
        command += f" --duration {duration:g}"
    shorter = ("" if duration is None else
               f" **These runs are shorter than the paper's** ({DURATION_ENV}={duration:g} was set for this build.)")
    lines = ["# Gallery: the paper's figures", "",
             "Made by this documentation build, not copied in: `docs/_ext/gallery.py` runs the same simulations "
             f"as `{command}` for its figures (PID, AF and FNN-SMC in the nominal, payload and disturbance scenarios, "
             f"backend `{backend}`) and draws them with "
             "`fnnsmc_cg.report.plots`, so they show what the code of this version does. "
             f"Making them took {seconds:.1f} s{' (in an earlier build of the same sources; reused here)' if cached else ''}."
             f"{shorter} `{command} --out DIR` writes the same files to `DIR/`, with `report.md` judging "
             "each of the paper's claims; [Reproduce the paper](tutorials/reproduce.md) explains them.", ""]
    for e in entries:
        if e["scenario"] is not None:
            what = (f"Scenario `{e['scenario']}`: {_WHAT.get(e['scenario'], 'a scenario of the paper')}. "
                    f"Rows: joint positions q and q_des [rad], tracking errors e [rad], torques tau [N m]; "
                    f"one column per joint; {', '.join(e['controllers'])} overlaid.")
        else:
            what = ("FNN-SMC's internals in the three scenarios: the Lyapunov function V(t) of eq. (23) and the "
                    "Frobenius norm of the FNN weights ||W||_F(t).")
        lines += [f"```{{figure}} {FIG_DIR}/{e['file']}", f":alt: {e['file']}", ":width: 100%", "",
                  f"{what} Made by `{command}` ({e['duration']:g} s per run, {e['samples']} samples, "
                  f"backend `{backend}`): `{e['file']}` of its output.", "```", ""]
    return "\n".join(lines)


def duration_from_env():
    """``FNNSMC_GALLERY_DURATION`` checked as ``fnnsmc-cg paper --duration`` is.

    Returns
    -------
    float or None
        Seconds per run; None when the variable is unset or empty (the scenarios' own durations).

    Raises
    ------
    symbolic.errors.ConfigError
        Not a number, or not a duration the paper's runs accept (more than 3 s), naming the variable.
    """
    from fnnsmc_cg.report.paper import check_paper_duration
    from symbolic.errors import ConfigError

    text = os.environ.get(DURATION_ENV)
    if not text:
        return None
    try:
        return check_paper_duration(float(text))
    except (ValueError, ConfigError) as err:
        raise ConfigError(f"{DURATION_ENV}: {err}") from None


def generate(app) -> None:
    """Make the figures (or reuse them when the key matches) and write ``gallery.md``.

    Parameters
    ----------
    app : sphinx.application.Sphinx
        The application (``builder-inited``); its ``srcdir`` is ``docs/``.
    """
    import json

    src = pathlib.Path(app.srcdir)
    root = str(src.parent)
    duration = duration_from_env()
    fig_dir = src / FIG_DIR
    key = source_key(root, duration)
    meta = fig_dir / "key.json"
    cached = False
    if meta.exists():
        doc = json.loads(meta.read_text(encoding="utf-8"))
        cached = doc.get("key") == key and all((fig_dir / e["file"]).exists() for e in doc["entries"])
    t0 = time.perf_counter()
    if cached:
        entries, seconds = doc["entries"], doc["seconds"]
    else:
        entries = figures(str(fig_dir), duration)
        seconds = time.perf_counter() - t0
        meta.write_text(json.dumps({"key": key, "entries": entries, "seconds": seconds}, indent=1),
                        encoding="utf-8")
    text = render(entries, duration, entries[0].get("backend", BACKEND), seconds, cached)
    out = src / PAGE
    old = out.read_text(encoding="utf-8") if out.exists() else None
    if old != text:
        out.write_text(text, encoding="utf-8")


def setup(app):
    app.connect("builder-inited", generate)
    return {"parallel_read_safe": True, "version": "1"}
