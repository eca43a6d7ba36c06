"""The statistical rules the paper's claims are judged by.

Every rule works on points ``(x, mean, std, n)`` — a group of runs equal in everything but
the seed, ``std`` the sample standard deviation over its seeds (the paper's error bar) — and
returns a verdict ``holds``, ``fails`` or ``inconclusive`` with the reason. Two means differ
*significantly* when they differ by more than ``K`` = 2 combined standard deviations,
σ_c = √(σ₁² + σ₂²). A rule needs at least :data:`MIN_POINTS` points, each with a standard
deviation (≥ 2 seeds); otherwise it is ``inconclusive``: no verdict is drawn from a curve
whose scatter is unknown.

* :func:`trend` — *monotonic*: no adjacent pair (in x order) reverses the stated direction by
  more than K σ_c (else ``fails``), and the last point is above (or below) the first by more
  than K σ_c (else ``inconclusive``: flat within the scatter).
* :func:`minimum` — *an interior minimum*: some interior point lies below a point on its left
  and a point on its right, each by more than K σ_c (``holds``); ``fails`` when the curve is
  significantly monotonic by :func:`trend` (either direction); else ``inconclusive``.
"""

from __future__ import annotations

import math
from typing import Sequence

from .select import Point

__all__ = ["K", "MIN_POINTS", "HOLDS", "FAILS", "INCONCLUSIVE", "trend", "minimum", "sigma", "usable"]

K = 2.0
MIN_POINTS = 3
HOLDS, FAILS, INCONCLUSIVE = "holds", "fails", "inconclusive"

RULE_TEXT = {
    "trend": "monotonic: no adjacent pair reverses by more than 2 combined sigma (sigma = std over seeds) "
             "and the ends differ by more than 2 combined sigma in the stated direction; >= 3 points with >= 2 seeds",
    "minimum": "interior minimum: an interior point lies more than 2 combined sigma below a point on each side "
               "(holds); fails if the curve is monotonic by the same rule; >= 3 points with >= 2 seeds",
}


def sigma(a: Point, b: Point) -> float:
    """The combined standard deviation √(σ_a² + σ_b²) of two points."""
    return math.hypot(a.std or 0.0, b.std or 0.0)


def usable(points: Sequence[Point]) -> tuple[list[Point], str | None]:
    """The points with a mean; the reason they cannot be judged, or ``None``."""
    pts = [p for p in points if p.mean is not None and math.isfinite(p.mean)]
    if len(pts) < MIN_POINTS:
        return pts, f"{len(pts)} point(s) with a value; the rule needs {MIN_POINTS}"
    lone = [p for p in pts if p.std is None or not math.isfinite(p.std) or p.n < 2]
    if lone:
        return pts, (f"{len(lone)} of {len(pts)} points have fewer than 2 seeds (no standard deviation): "
                     "their scatter is unknown")
    return pts, None


def trend(points: Sequence[Point], direction: int = +1) -> tuple[str, str]:
    """Whether ``mean`` is monotonic in ``x`` in ``direction`` (+1 increasing, −1 decreasing)."""
    pts, why = usable(points)
    if why:
        return INCONCLUSIVE, why
    word = "increasing" if direction > 0 else "decreasing"
    rev = [(a, b) for a, b in zip(pts, pts[1:]) if direction * (b.mean - a.mean) < -K * sigma(a, b)]
    if rev:
        a, b = rev[0]
        return FAILS, (f"not {word}: from x = {a.x:.3g} to {b.x:.3g} the mean goes {a.mean:.5g} -> {b.mean:.5g}, "
                       f"a reversal of {abs(b.mean - a.mean) / max(sigma(a, b), 1e-300):.1f} combined sigma"
                       + (f" ({len(rev)} reversing pair(s))" if len(rev) > 1 else ""))
    first, last = pts[0], pts[-1]
    if direction * (last.mean - first.mean) > K * sigma(first, last):
        return HOLDS, (f"{word}: no adjacent pair reverses by more than {K:g} sigma, and {first.mean:.5g} -> "
                       f"{last.mean:.5g} over x = {first.x:.3g} ... {last.x:.3g}")
    return INCONCLUSIVE, (f"no reversal beyond {K:g} sigma, but the ends ({first.mean:.5g}, {last.mean:.5g}) do not "
                          f"differ by more than {K:g} combined sigma: flat within the scatter")


def minimum(points: Sequence[Point]) -> tuple[str, str]:
    """Whether ``mean`` has an interior minimum in ``x``."""
    pts, why = usable(points)
    if why:
        return INCONCLUSIVE, why
    for i in range(1, len(pts) - 1):
        c = pts[i]
        left = [p for p in pts[:i] if p.mean - c.mean > K * sigma(p, c)]
        right = [p for p in pts[i + 1:] if p.mean - c.mean > K * sigma(p, c)]
        if left and right:
            return HOLDS, (f"minimum at x = {c.x:.3g} (mean {c.mean:.5g}): below x = {left[0].x:.3g} "
                           f"({left[0].mean:.5g}) and x = {right[0].x:.3g} ({right[0].mean:.5g}) by more than {K:g} "
                           "combined sigma")
    for d in (+1, -1):
        v, text = trend(pts, d)
        if v == HOLDS:
            return FAILS, f"no interior minimum: the curve is monotonic ({text})"
    return INCONCLUSIVE, f"no interior point lies more than {K:g} sigma below both sides, nor is the curve monotonic"
