"""Machine checks: the model's properties, the printed equations and the Lyapunov proof.

``canonical`` (exact trig-polynomial canonical form), ``checkresult`` (:class:`CheckResult`),
``sampling`` (grids, random samples, local refinement), ``properties`` (Properties 1-4, eqs. 2-5),
``skew`` (the proofs of Property 2), ``printed`` (printed vs derived), ``lyapunov_derivation``
(V and Vdot of eqs. 23-28), ``counterexample`` (the search for Vdot > 0), ``lyapunov`` (eqs. 23-28
step by step), ``lyapunov_full`` (the same for the ``full`` compensation), ``lyapunov_common``
(the steps both share), ``chain`` (the chain of a built FNN-SMC on any arm: its gains, its FNN, its
compensation; ``fnnsmc-cg check --controller``).
"""
from symbolic.verify.canonical import NotPolynomial, is_zero, to_poly
from symbolic.verify.checkresult import CheckResult
from symbolic.verify.lyapunov import lyapunov_checks, lyapunov_full_checks, lyapunov_full_steps, lyapunov_steps
from symbolic.verify.properties import (check_bounds, check_disturbance, check_inertia, check_model,
                                        check_skew_symmetry, compare_printed)

__all__ = ["NotPolynomial", "is_zero", "to_poly", "CheckResult",
           "lyapunov_checks", "lyapunov_full_checks", "lyapunov_full_steps", "lyapunov_steps",
           "check_bounds", "check_disturbance", "check_inertia", "check_model", "check_skew_symmetry",
           "compare_printed"]
