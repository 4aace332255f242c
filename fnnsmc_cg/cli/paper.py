"""``fnnsmc-cg paper``: its options and its handler; the job itself is :mod:`fnnsmc_cg.report.paper`.

The job's second process (a "spawn" interpreter) runs functions of :mod:`fnnsmc_cg.report.paper`,
pickled by that module's path; nothing of this module is sent to it.
"""
from __future__ import annotations

import sys

from fnnsmc_cg import presets
from fnnsmc_cg.report import paper
from fnnsmc_cg.report.claims import label
from fnnsmc_cg.sim.simulate import EXIT_DIVERGED

__all__ = ["add_arguments", "run"]

#: What ``fnnsmc-cg paper --help`` says the command does (its description).
DESCRIPTION = """\
Reproduce the paper: the machine checks, the embedded C bundle, PID, AF, FNN-SMC and the
FNN-off ablation in the nominal, payload and disturbance scenarios, the metrics, the paper's figures,
the learning-rate study and the linearised analysis, and report.md saying which of the paper's
claims hold. The outputs are moved into place only when the whole job has succeeded."""
#: Examples of ``fnnsmc-cg paper`` (the help's epilog; each line is parsed by ``tests/test_docs.py``).
EXAMPLES = """\
fnnsmc-cg paper                                  # writes paper_out/
fnnsmc-cg paper --out /tmp/paper --duration 2    # a quick look: 2 s per run
fnnsmc-cg paper --backend vm                     # the runs in the CasADi VM"""


def add_arguments(pp) -> None:
    """Declare the options of ``fnnsmc-cg paper`` on the argparse parser ``pp``.

    Parameters
    ----------
    pp : argparse.ArgumentParser
        The ``paper`` sub-command's parser.
    """
    pp.add_argument("--out", default="paper_out", metavar="DIR", help="output directory (default: paper_out)")
    pp.add_argument("--backend", choices=("c", "vm"), default="c",
                    help="simulation backend (numpy implements only "  # the kinds registered with numpy=
                         f"{' and '.join(presets.CONTROLLERS.select(lambda e: e.numpy is not None, attr='label'))}, "
                         "so it is not offered here)")
    pp.add_argument("--duration", type=float, default=None, help="seconds per run (default: 10)")
    pp.add_argument("--no-flips", dest="flips", action="store_false",
                    help="skip the search for the parameter values at which the claims' verdicts change (about "
                         "250 batched runs; the verdicts and numbers are the same without it)")


def run(args) -> int:
    """``fnnsmc-cg paper [--out DIR] [--backend c|vm] [--duration S] [--no-flips]``: run
    :func:`fnnsmc_cg.report.paper.run_paper`, print a summary.

    Parameters
    ----------
    args : argparse.Namespace
        ``out``, ``backend``, ``duration`` (seconds or None), ``flips`` (False with ``--no-flips``).

    Returns
    -------
    int
        0 (the job ran; claims that do not hold are findings, not errors), or
        :data:`fnnsmc_cg.sim.simulate.EXIT_DIVERGED` (3) when a run of the comparison diverged (the
        outputs are written; the report's ``diverged`` column says which and when).

    Raises
    ------
    ConfigError
        ``duration`` not above 3 s (the disturbance starts at 3 s), and what
        :func:`~fnnsmc_cg.report.paper.run_paper` raises.
    """
    def log(msg):
        sys.stderr.write(f"paper: {msg}\n")
        sys.stderr.flush()

    job = paper.run_paper(args.out, backend=args.backend, duration=args.duration, log=log,
                          flips=getattr(args, "flips", True))
    print(f"wrote {job.n_files} files to {job.out} in {job.timings['total']:.1f} s")
    for cl in job.claims:
        verdict = ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in cl.verdicts.items())
        print(f"  {'holds         ' if cl.holds else 'not reproduced'}  {cl.text} ({verdict})")
    print(f"report: {job.out / 'report.md'}")
    bad = [(sc, c) for (sc, c, w), met in job.metrics.items() if w is None and met.diverged is not None]
    if bad:
        sc, c = bad[0]
        sys.stderr.write(f"fnnsmc-cg paper: {len(bad)} run(s) diverged, first {label(c)} in {sc} at "
                         f"t = {job.metrics[(sc, c, None)].diverged['t']:g} s (report.md, column diverged)\n")
        return EXIT_DIVERGED
    return 0
