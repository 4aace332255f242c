"""The result object every machine check returns (properties, printed-vs-derived, Lyapunov)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

from symbolic.jsonable import jsonable

__all__ = ["CheckResult"]


@dataclass(frozen=True)
class CheckResult:
    """Outcome of one machine check.

    Attributes
    ----------
    name : str
        Stable identifier, e.g. ``"P2_skew_symmetry"``, ``"printed_vs_derived:G[0]"``,
        ``"lyapunov_step:W_cancels"``.
    holds : bool
        Whether the property holds (for a sampled check: no counterexample among the samples).
    method : str
        ``"exact"`` (a symbolic reduction to an identity) or ``"sampled"`` (a certified search at
        ``samples`` points).
    samples : int or None
        Number of points for a sampled check, None for an exact one.
    figures : mapping
        The numbers the check measured (bounds, residuals, ...), JSON-serialisable.
    counterexample : mapping or None
        A point where the property fails (JSON-serialisable), None when it holds.
    detail : str
        One human-readable sentence.
    """

    name: str
    holds: bool
    method: str
    samples: int | None = None
    figures: Mapping[str, Any] = field(default_factory=dict)
    counterexample: Mapping[str, Any] | None = None
    detail: str = ""

    def __post_init__(self):
        if self.method not in ("exact", "sampled"):
            raise ValueError(f"method: expected 'exact' or 'sampled', got {self.method!r}")

    def to_dict(self) -> dict:
        """The fields as plain JSON values.

        Returns
        -------
        dict
            ``name``, ``holds``, ``method``, ``samples``, ``figures``, ``counterexample``,
            ``detail``, through :func:`symbolic.jsonable.jsonable` (non-finite floats as ``"inf"``,
            ``"-inf"``, ``"nan"``).
        """
        return jsonable(asdict(self))
