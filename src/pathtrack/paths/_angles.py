"""Choosing the branch of an angular path parameter (circle-based coordinates)."""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def nearest_branch(s_raw: float, s_hint: float | None, s_range: tuple[float, float]) -> float:
    """Return ``s_raw + 2 pi k`` nearest to ``s_hint``, or to ``s_range`` without a hint.

    Args:
        s_raw: An angle known up to a multiple of 2 pi, in [rad].
        s_hint: The previous call's ``s``; None picks the smallest branch inside
            ``s_range`` (or the branch nearest to the range when none lies in it).
            A branch within ``1e-9`` rad below ``s0`` counts as inside, so the
            start of a full turn maps to ``s0``, not to ``sf``.
        s_range: The path's ``(s0, sf)``, in [rad].
    """
    if s_hint is not None:
        return s_hint + math.remainder(s_raw - s_hint, TWO_PI)
    s0, sf = s_range
    tol = 1e-9
    first = (s0 - tol) + (s_raw - (s0 - tol)) % TWO_PI  # smallest branch >= s0 - tol
    if first <= sf:
        return first
    below = first - TWO_PI  # largest branch < s0
    return below if s0 - below < first - sf else first
