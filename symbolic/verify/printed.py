"""The matrices printed in a publication against a derivation: Section IV.A of the paper.

:func:`compare_printed` reduces every entry's difference ``printed - derived`` of ``M``, ``C`` and
``G`` to the canonical form of :mod:`symbolic.verify.canonical` (exact), and, for an entry that differs,
finds the largest ``|difference|`` by random samples refined with :func:`symbolic.verify.sampling.refine`.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from symbolic.verify.canonical import NotPolynomial, coefficient_verdict, to_polys
from symbolic.verify.checkresult import CheckResult
from symbolic.errors import check_model
from symbolic.jsonable import jsonable
from symbolic.model.robot import RobotModel
from symbolic.verify.sampling import SAMPLE_RTOL, Objective, batch, point, refine, sample_count, torus, wrap

__all__ = ["compare_printed"]


def compare_printed(printed: RobotModel, derived: RobotModel, samples: int | None = None, *,
                    seed: int = 0) -> list:
    """Compare every entry of a printed model's M, C, G with a derived model.

    Each entry's difference ``printed - derived`` (the printed symbols substituted by the derived
    ones) is reduced to canonical form: empty -> the entry is right (exact); coefficients all
    below :data:`symbolic.verify.canonical.COEFF_RTOL` of the entries' coefficients -> right up to float rounding of the
    constants; otherwise a mismatch, reported with the canonical difference, the largest
    ``|difference|`` over ``samples`` random points (refined) and the point where it occurs.
    An entry that is not a trig polynomial is compared at the samples only.

    Parameters
    ----------
    printed : RobotModel
        The model typed in from the publication (e.g. :func:`symbolic.model.robot.paper_arm_printed`,
        the matrices of Section IV.A).
    derived : RobotModel
        The reference derivation with the same number of joints (e.g.
        :func:`symbolic.model.robot.paper_arm`).
    samples : int, optional
        Random points ``q`` on the torus, ``qdot`` in ``[-2, 2]`` rad/s (default 2048).
    seed : int
        Seed of the random points.

    Returns
    -------
    list of CheckResult
        Named ``printed_vs_derived:M[i,j]``, ``printed_vs_derived:C[i,j]``,
        ``printed_vs_derived:G[i]`` with 0-based indices (the paper's ``G1`` is ``G[0]``).

    Raises
    ------
    ModelError
        ``printed`` or ``derived`` is not a RobotModel, or ``derived`` has another number of joints.
    ConfigError
        ``samples`` is not an integer >= 1.
    """
    printed = check_model("printed", printed)
    derived = check_model("derived", derived, n=printed.n)
    samples = sample_count(samples, 2048)
    q, qd = derived.q, derived.qdot
    rng = np.random.default_rng(seed)
    pts = np.vstack([torus(rng, derived.n, samples), rng.uniform(-_QDOT_BOX, _QDOT_BOX, (derived.n, samples))])
    sub_from, sub_to = ca.vertcat(printed.q, printed.qdot), ca.vertcat(q, qd)
    results = []
    for label, pe, de in (("M", printed.M_expr, derived.M_expr), ("C", printed.C_expr, derived.C_expr),
                          ("G", printed.G_expr, derived.G_expr)):
        mat = _Matrix(label, ca.substitute(pe, sub_from, sub_to), de, q, qd, pts)
        for i in range(mat.diff.shape[0]):
            for j in range(mat.diff.shape[1]):
                results.append(_compare_entry(mat, i, j))
    return results


#: Joint velocities of the samples and of the refinement box [rad/s].
_QDOT_BOX = 2.0


class _Matrix:
    """One printed matrix against the derived one: canonical forms and values at the samples."""

    def __init__(self, label: str, printed, derived, q, qd, pts: np.ndarray):
        self.label, self.q, self.qd, self.pts = label, q, qd, pts
        self.diff = printed - derived
        try:
            self.polys = tuple(to_polys(e, q) for e in (self.diff, printed, derived))
        except NotPolynomial:
            self.polys = None
        self.f = ca.Function(f"diff_{label}", [q, qd], [self.diff, printed, derived])
        n, N = q.numel(), pts.shape[1]
        r, c = self.diff.shape
        self.values = [np.array(v).reshape(r, N, c).transpose(1, 0, 2)
                       for v in batch(self.f, N)(pts[:n], pts[n:])]

    def entry(self, i: int, j: int) -> str:
        return f"{self.label}[{i}]" if self.label == "G" else f"{self.label}[{i},{j}]"


def _compare_entry(mat: _Matrix, i: int, j: int) -> CheckResult:
    """The verdict on one entry: exact in canonical form when possible, else at the samples."""
    entry = mat.entry(i, j)
    name = f"printed_vs_derived:{entry}"
    samples = mat.pts.shape[1]
    figures: dict = {}
    Dv, _, Rv = mat.values
    if mat.polys is not None:
        DP, PP, RP = mat.polys
        exact, ok, md, _ = coefficient_verdict([DP[i][j]], [PP[i][j], RP[i][j]])
        figures.update(max_coeff_difference=md, difference=str(DP[i][j]), derived=str(RP[i][j]),
                       printed=str(PP[i][j]))
        method = "exact"
    else:
        ok = bool(np.abs(Dv[:, i, j]).max() <= SAMPLE_RTOL * max(1.0, np.abs(Rv[:, i, j]).max()))
        exact, method = False, "sampled"
    if ok:
        how = ("identical in canonical form" if exact else
               "identical up to float rounding of the constants (max coefficient difference "
               f"{figures['max_coeff_difference']:.3g})" if method == "exact" else
               f"equal at {samples} samples")
        return CheckResult(name, True, method, None if method == "exact" else samples, jsonable(figures), None,
                           f"Printed {entry} is right: {how}.")
    best, cex = _largest_difference(mat, i, j)
    figures.update(max_abs_difference=best)
    diff_text = f" (printed - derived = {figures['difference']})" if "difference" in figures else ""
    return CheckResult(
        name, False, method, samples, jsonable(figures), cex,
        f"Printed {entry} differs from the derivation{diff_text}; the largest |difference| found is "
        f"{best:.6g} over {samples} samples + refinement (indices and symbols 0-based: G[0] is the "
        f"paper's G1, q_0 its q1).")


def _largest_difference(mat: _Matrix, i: int, j: int) -> tuple:
    """(largest |printed - derived| of entry (i, j) found, the point): samples + refinement."""
    n = mat.q.numel()
    box = np.r_[np.full(n, np.inf), np.full(n, _QDOT_BOX)]
    best2, xb, _, _ = refine(np.abs(mat.values[0][:, i, j]) ** 2, mat.pts,
                             Objective(mat.diff[i, j] ** 2, ca.vertcat(mat.q, mat.qd), -box, box),
                             project=lambda x: np.concatenate([wrap(x[:n]), x[n:]]))
    dv, pv, rv = (float(v[i, j]) for v in mat.f(xb[:n], xb[n:]))
    uses_qdot = mat.label == "C"
    cex = point(q=xb[:n], qdot=xb[n:] if uses_qdot else None, printed=pv, derived=rv, difference=dv)
    return math.sqrt(best2), cex
