"""The forward-difference Jacobian of viaopt, written once (the optimizer's gradients and constraint
Jacobians, the calibration's residual Jacobian).

Coordinate ``i`` is stepped by ``+steps[i]``, or by ``-steps[i]`` where that would leave the upper
bound (so the points stay inside a box the solver keeps its iterates in); column ``i`` is
``(f(x + h_i e_i) − f(x)) / h_i``.  The stepped points are handed to the caller's function in one
batch, so it can evaluate them side by side (:mod:`viaopt.parallel`).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np


def forward_steps(x: np.ndarray, steps, upper) -> np.ndarray:
    """The signed step of every coordinate: ``steps``, negated where ``x + steps`` exceeds ``upper``."""
    x = np.asarray(x, dtype=float)
    steps = np.broadcast_to(np.asarray(steps, dtype=float), x.shape)
    return np.where(x + steps <= upper, steps, -steps)


def forward_points(x: np.ndarray, h: np.ndarray) -> list[np.ndarray]:
    """``x`` with coordinate ``i`` moved by ``h[i]``, for every i (the other coordinates copied as they are)."""
    x = np.asarray(x, dtype=float)
    out = []
    for i in range(x.size):
        q = x.copy()
        q[i] += h[i]
        out.append(q)
    return out


def forward_jacobian(f_many: Callable[[list[np.ndarray]], Sequence], x: np.ndarray, steps, upper,
                     f0=None) -> np.ndarray:
    """Forward-difference derivative of ``f`` at ``x``.

    Parameters
    ----------
    f_many : callable(list of points) -> list of values
        ``f`` at every point of the list, in order (a value is a float or a 1-D array).
    x : array (n,)
    steps : float or array (n,)
        Step sizes (positive).
    upper : float or array (n,)
        Upper bounds: a coordinate at which ``x + step`` exceeds its bound is stepped backwards.
    f0 : float or array, optional
        ``f(x)`` when the caller has it; otherwise ``x`` is evaluated first, in the same batch as the
        stepped points.

    Returns
    -------
    array
        The gradient (n,) of a scalar ``f``, the Jacobian (m, n) of a vector one.
    """
    x = np.asarray(x, dtype=float)
    h = forward_steps(x, steps, upper)
    points = forward_points(x, h)
    if f0 is None:
        values = list(f_many([x] + points))
        f0, values = values[0], values[1:]
    else:
        values = list(f_many(points))
    if np.ndim(f0) == 0:
        return np.array([(v - f0) / hi for v, hi in zip(values, h)])
    return np.column_stack([(np.asarray(v) - f0) / hi for v, hi in zip(values, h)])
