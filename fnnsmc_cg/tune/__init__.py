"""``fnnsmc-cg tune``: run-time parameters chosen by optimisation over the compiled closed loop.

One topic per module:

* :mod:`~fnnsmc_cg.tune.problem`: :class:`TuneSpec` (the settings, picklable), the start controller,
  the scenarios at the tuning horizon, the constraint bounds (:func:`disk_alpha`);
* :mod:`~fnnsmc_cg.tune.variables`: the decision variables (log scales around the start, box bounds);
* :mod:`~fnnsmc_cg.tune.objective`: the batched simulation of a population (error, chattering,
  peak torque);
* :mod:`~fnnsmc_cg.tune.constraints`: margins, sample-time limit, Lyapunov gain conditions;
* :mod:`~fnnsmc_cg.tune.solvers`: CMA-ES and Ipopt on the smooth surrogate;
* :mod:`~fnnsmc_cg.tune.driver`: :func:`tune` and :func:`verify`.

The command's options and handler are :mod:`fnnsmc_cg.cli.tune`; the file it writes is
:mod:`fnnsmc_cg.params_file`'s, with the tables ``[tune]`` and ``[verification]``.
"""
from __future__ import annotations

from fnnsmc_cg.tune.driver import METHODS, Candidate, StartReport, TuneResult, tune, verify
from fnnsmc_cg.tune.problem import OBJECTIVES, TuneSpec, disk_alpha
from fnnsmc_cg.tune.variables import GROUP_EXPONENTS, Variables, make_variables, parse_bound

__all__ = ["tune", "verify", "TuneSpec", "TuneResult", "Candidate", "StartReport", "METHODS", "OBJECTIVES",
           "disk_alpha", "GROUP_EXPONENTS", "Variables", "make_variables", "parse_bound"]
