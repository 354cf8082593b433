"""The guard rails of every linear fit of the identification: bounded, column-scaled least squares
with an identifiability verdict (a parameter the data do not determine is named and kept at the
starting file's value, never fitted to noise)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: a scaled regressor (unit-norm columns) with a larger condition number does not determine all its
#: parameters: those along its weakest direction are kept at the starting file's values [-]
COND_MAX = 100.0


@dataclass(frozen=True)
class BoundedFit:
    """A bounded, scaled linear least-squares fit with its identifiability verdict.

    ``names`` of the parameters, ``value`` (those not identified at their ``base`` value), ``se``
    their standard errors (unconstrained, NaN where not fitted), ``identified`` per parameter,
    ``at_bound`` per parameter (a fitted value on its physical bound), ``condition`` the condition
    number of the scaled regressor of all parameters and ``condition_fitted`` of those fitted [-],
    ``r2`` [-] and ``rms`` (the data's unit) of the residual, ``not_identified`` ``(name, reason)``.
    """

    names: tuple[str, ...]
    value: np.ndarray
    se: np.ndarray
    identified: np.ndarray
    at_bound: np.ndarray
    condition: float
    condition_fitted: float
    r2: float
    rms: float
    not_identified: tuple[tuple[str, str], ...] = ()

    def __getitem__(self, name: str) -> float:
        return float(self.value[self.names.index(name)])


def _condition(X: np.ndarray, norm: np.ndarray, cols: list[int]) -> tuple[float, np.ndarray | None]:
    """Condition number [-] of the unit-norm columns ``cols`` of ``X`` and their weakest right
    singular vector (``(1, None)`` for no columns)."""
    if not cols:
        return 1.0, None
    sv, vt = np.linalg.svd(X[:, cols] / norm[cols], full_matrices=False)[1:]
    return (float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")), vt[-1]


def _fix_weak(X: np.ndarray, norm: np.ndarray, names: tuple[str, ...], free: list[int], why: dict[int, str],
              rank: dict[str, int], cond_max: float, strict) -> None:
    """Move parameters from ``free`` to ``why`` (with the reason) until the scaled regressor of the
    rest has a condition number of at most ``cond_max`` [-] (see :func:`bounded_lsq`)."""
    p = len(names)
    while free:
        c, v = _condition(X, norm, free)
        if c <= cond_max:
            break
        share = np.abs(v)
        cand = [free[k] for k in range(len(free)) if names[free[k]] in strict and share[k] >= 0.1 * share.max()]
        cand = cand or [free[k] for k in range(len(free)) if share[k] >= 0.5 * share.max()]
        drop = max(cand, key=lambda j: rank.get(names[j], p))
        partners = [names[free[k]] for k in range(len(free)) if free[k] != drop and share[k] >= 0.1 * share.max()]
        why[drop] = (f"not determined by the log: the scaled regressor's condition number is {c:.3g} > {cond_max:g}"
                     + (f" (nearly a combination of {', '.join(partners)})" if partners else ""))
        free.remove(drop)


def _solve_free(X, y, norm, b, lo, hi, free: list[int]):
    """Solve for the ``free`` parameters within their bounds, the others held at ``b``: (value,
    standard errors, at-bound flags, residual) (:func:`scipy.optimize.lsq_linear`, scaled)."""
    from scipy.optimize import lsq_linear

    p = b.size
    value = b.copy()
    fixed = [j for j in range(p) if j not in free]
    known = X[:, fixed] @ np.where(np.isfinite(b[fixed]), b[fixed], 0.0) if fixed else np.zeros_like(y)
    r = y - known
    se = np.full(p, np.nan)
    at = np.zeros(p, bool)
    if free:
        A = X[:, free] / norm[free]
        sol = lsq_linear(A, r, bounds=(lo[free] * norm[free], hi[free] * norm[free]), method="bvls")
        value[free] = sol.x / norm[free]
        r = r - A @ sol.x
        dof = max(y.size - len(free), 1)
        cov = float(r @ r) / dof * np.linalg.pinv(A.T @ A)
        se[free] = np.sqrt(np.maximum(np.diag(cov), 0.0)) / norm[free]
        tol = 1e-9 * np.maximum(1.0, np.abs(value[free]))
        at[free] = (np.abs(value[free] - lo[free]) <= tol) | (np.abs(value[free] - hi[free]) <= tol)
    return value, se, at, r


def bounded_lsq(X, y, names, lower, upper, base, keep_order=None, cond_max: float = COND_MAX, strict=(),
                fixed=None) -> BoundedFit:
    """Fit ``y ≈ X θ`` with ``lower ≤ θ ≤ upper``, fixing what the data cannot determine at ``base``.

    The columns are scaled to unit norm (so the verdict does not depend on the parameters' units).
    While the scaled regressor of the free parameters has a condition number above ``cond_max``
    (or a zero column), the parameter with the largest share of its weakest right singular vector
    — among those with at least half the largest share, the one last in ``keep_order`` — is fixed
    at its ``base`` value and moved to the known side.  The rest is solved by
    :func:`scipy.optimize.lsq_linear` within the bounds (in the scaled variables).

    Parameters
    ----------
    X : (N, p)
        Regressor (any units; rows with a non-finite entry are left out).
    y : (N,)
        Data.
    names : sequence of str, length p
        Parameter names (for the verdicts).
    lower, upper : (p,)
        Physical bounds (``-inf``/``inf`` for none); ``lower < upper``.
    base : (p,)
        The starting file's values, used for parameters the data do not determine (clipped into
        the bounds; NaN means "none": such a parameter is then reported NaN).
    keep_order : sequence of str, optional
        Names from the one to keep longest to the one to fix first (default ``names``).
    cond_max : float
        Largest acceptable condition number of the scaled regressor [-].
    strict : sequence of str
        Parameters that are not determined as soon as they take part in the weakest direction at
        all (a share of at least 0.1 of its largest): fixing a partner at a guessed value would
        bias them (a torque constant against the controller's unknown friction feed-forward).
    fixed : dict, optional
        ``{name: reason}``: parameters held at ``base`` from the start (the caller's own verdict).

    Returns
    -------
    BoundedFit
        The values, their standard errors and the verdict per parameter.
    """
    X = np.asarray(X, float)
    y = np.asarray(y, float)
    names = tuple(names)
    p = len(names)
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    b = np.clip(np.asarray(base, float), lo, hi)
    rank = {n: k for k, n in enumerate(keep_order or names)}
    ok = np.all(np.isfinite(X), axis=1) & np.isfinite(y)
    X, y = X[ok], y[ok]
    norm = np.sqrt(np.sum(X * X, axis=0))
    why: dict[int, str] = {names.index(n): r for n, r in (fixed or {}).items()}
    free = [j for j in range(p) if j not in why]
    for j in list(free):
        if not norm[j] > 0 or y.size < p:
            why[j] = ("its regressor is zero throughout the log" if not norm[j] > 0
                      else f"only {y.size} samples for {p} parameters")
            free.remove(j)
    cond_all = _condition(X, norm, [j for j in range(p) if norm[j] > 0])[0]
    _fix_weak(X, norm, names, free, why, rank, cond_max, strict)
    value, se, at, r = _solve_free(X, y, norm, b, lo, hi, free)
    cond_fit = _condition(X, norm, free)[0]
    ss_tot = float(np.sum((y - y.mean()) ** 2)) if y.size else 0.0
    return BoundedFit(names=names, value=value, se=se, identified=np.isin(np.arange(p), free), at_bound=at,
                      condition=cond_all, condition_fitted=cond_fit,
                      r2=1.0 - float(r @ r) / ss_tot if ss_tot > 0 else float("nan"),
                      rms=float(np.sqrt(np.mean(r * r))) if y.size else float("nan"),
                      not_identified=tuple((names[j], why[j]) for j in range(p) if j in why))
