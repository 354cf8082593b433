"""The blend search's reference: every step of a plain bisection checks the torques too (the planner
checks the kinematic limits first and refines with false-position probes).  Used by
tests/test_comparison.py and ``benchmarks/profile_evaluate.py --reference``; not part of viaopt."""

from __future__ import annotations

import numpy as np

from viaopt.planning.controller import _SCAN_THETA, BLEND_XTOL, ControllerPlanner


class ReferenceBlendPlanner(ControllerPlanner):
    """The controller planner with the plain bisection of the blend's start (one start a check)."""

    _bisection_levels = 1

    def _delayed_start(self, c, t_b: float, seg_end: float) -> float:
        span = seg_end - t_b
        theta = _SCAN_THETA

        def signs(xs):
            smp = c.samples(t_b + np.asarray(xs) * span)
            v = [c.violation(smp, j) for j in range(len(xs))]
            return lambda j: v[j] > 0

        scan = c.samples(t_b + theta * span)
        i = next((j for j in range(theta.size) if c.violation(scan, j) > 0), None)
        if i is None:
            return t_b
        if i == 0:
            return seg_end
        return t_b + _bisect(signs, theta[i], theta[i - 1], BLEND_XTOL, self._bisection_levels) * span


def _bisect(signs, bad: float, good: float, xtol: float, levels_per_pass: int = 1) -> float:
    """The admissible end of a bracket [bad, good] (either order), bisected below ``xtol``: the
    reference search of the comparison tests (the planner itself uses :func:`_refine`).

    ``signs(xs)`` prepares points xs (J,) and returns ``is_bad(j)``, True where point j violates;
    ``bad`` violates, ``good`` does not.  Returns the bisection's admissible end (within ``xtol`` of a
    crossing).  With ``levels_per_pass`` L > 1 each call of ``signs`` prepares the 2^L − 1 points
    that split the bracket into 2^L equal parts and the bisection's next L steps are followed on
    them: the same result up to rounding (every point the bisection could visit is prepared), and
    only the L points on the bisection's path are asked.

    Bisection, not Brent's method: the violation of a blend is a maximum over samples, so its slope
    jumps where the binding sample changes (often at the crossing itself: on the admissible side a
    plateau just below zero where a motion runs at its own limit, on the other the superposition's
    rising peak), and it jumps where a velocity reversal enters the window.  On the benchmark's
    blends Brent's method took 4–37 evaluations after the scan, bisection a fixed 9–19.
    """
    width = abs(good - bad)
    while width > xtol:
        levels = 1
        while levels < levels_per_pass and width / 2.0**levels > xtol:
            levels += 1
        n = 2**levels
        xs = bad + (good - bad) * (np.arange(1, n) / n)
        is_bad = signs(xs)
        lo, hi = 0, n
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if is_bad(mid - 1):
                lo = mid
            else:
                hi = mid
        bad, good = (xs[lo - 1] if lo > 0 else bad), (xs[hi - 1] if hi < n else good)
        width = abs(good - bad)
    return good
