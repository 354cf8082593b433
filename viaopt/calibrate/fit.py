"""Bounded least-squares calibration of a drive file against measured programs, with
cross-validation by group.

Residuals (all dimensionless):

* per row ``(t_model / t_measured − 1) / time_sigma`` and ``(E_model / E_measured − 1) / energy_sigma``;
* per row with a trace, K = 24 samples of ``(P_model − P_measured) / (trace_sigma · max|P_measured|) / √K``;
* per parameter the prior pull ``x / prior_sigma`` on its internal coordinate x (ln of the factor on
  the start value, or the offset in m): a Gaussian prior centred on the start file's values with a
  standard deviation of ``prior_sigma`` (default 0.5: a factor e^0.5 ≈ 1.65, or 0.5 m).

Solved by :func:`scipy.optimize.least_squares` (trust-region reflective, bounds), with a
forward-difference Jacobian whose columns run in parallel processes.  Uncertainties come from
the Jacobian at the solution: the posterior covariance ``(JᵀJ)⁻¹`` of the internal coordinates
(data and prior rows); a parameter whose posterior standard deviation is more than
``identifiable_ratio`` (default 0.5) of its prior's is reported as not identified by the data.

Steps (:func:`calibrate_in_steps`): a fit may match the travel times alone, the energies alone or
both (``residuals``); a two-step identification fits the planner's parameters to the travel times
(a time error is a planner error: no energy parameter can fix it), then the energy parameters to the
energies from the drive file the first step fitted.

Cross-validation: for each group g the same fit (every step of it), from the same start, on the rows
outside g only; the rows of g are then predicted with that fit.  The held-out rows' measured figures never
enter the fit that predicts them (the residuals of a fold are built from its training rows only).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._threads import pin_blas_threads
from ..errors import InputError, ViaoptError
from ..numeric import forward_jacobian
from ..parallel import WorkerPool
from .measurements import Measurement, read_measurements
from .parameters import DEFAULT_PARAMETERS, ParameterSet


#: the largest iteration budget of one least-squares solve
MAX_NFEV = 10000
#: what a fit may match (:attr:`CalibrationOptions.residuals`)
RESIDUALS = ("both", "time", "energy")


@dataclass(frozen=True)
class CalibrationOptions:
    """Settings of :func:`calibrate`.

    Attributes
    ----------
    parameters : sequence of str
        Parameter names (:mod:`viaopt.calibrate.parameters`).
    bounds : dict
        ``{name: (lower, upper)}`` in file units, overriding the default bounds.
    time_sigma, energy_sigma : float
        Relative measurement uncertainty of travel time and grid energy [-] (residual scales).
    trace_sigma : float
        Power-trace residual scale, as a share of the trace's peak power [-].
    prior_sigma : float
        Standard deviation of the prior on every internal coordinate (ln-factor or m).
    planner : dict
        Keyword options of :class:`viaopt.planning.controller.ControllerOptions` (the controller
        structure: ``sync``, ``policy``, ``blend_rule``, ``blend_acceleration_limit``, …).
    dt : float
        Sample spacing of the energy evaluation [s].
    cv : str or None
        Column of the table whose value groups the rows for leave-one-group-out
        cross-validation after the fit (e.g. ``group``); None: no cross-validation.
    max_nfev : int
        Iteration budget of each least-squares solve.
    diff_step : float
        Forward-difference step on the internal coordinates.
    workers : int
        Processes for the Jacobian columns (1: in this process).
    identifiable_ratio : float
        Posterior/prior standard-deviation ratio above which a parameter counts as not identified.
    peak_power_limit_W : float or None
        A one-sided datum on the largest grid power over the rows [W] (e.g. the paper's ~20 kW peak
        for its KR 210, Fig. 5): residual ``max(0, P_peak / limit − 1) / peak_power_sigma``.
    residuals : str
        Which measured figures the fit matches: ``"both"`` (default: travel times and energies, traces,
        the peak-power datum), ``"time"`` (travel times only: a planner identified from the times,
        which no energy parameter can fix) or ``"energy"`` (energies, traces and the peak-power datum:
        the energy parameters with the planner fixed).  See :func:`calibrate_in_steps`.
    """

    parameters: Sequence[str] = tuple(DEFAULT_PARAMETERS)
    bounds: dict = field(default_factory=dict)
    time_sigma: float = 0.02
    energy_sigma: float = 0.04
    trace_sigma: float = 0.1
    prior_sigma: float = 0.5
    planner: dict = field(default_factory=dict)
    dt: float = 0.004
    cv: str | None = None
    max_nfev: int = 40
    diff_step: float = 1e-3
    workers: int = min(2, os.cpu_count() or 1)
    identifiable_ratio: float = 0.5
    peak_power_limit_W: float | None = None
    peak_power_sigma: float = 0.05
    residuals: str = "both"

    def validate(self, names: dict[str, str] | None = None) -> CalibrationOptions:
        """These options, checked: an InputError naming the first field out of its range (as ``names``
        calls it: ``{"max_nfev": "--max-nfev", …}`` for the command line), else ``self``.  The parameter
        names and bounds are checked against the start file by :class:`ParameterSet`."""
        from ..planning.controller import ControllerPlanner

        def name(f: str) -> str:
            return (names or {}).get(f, f)

        try:
            ControllerPlanner(**self.planner)
        except (TypeError, ValueError) as e:
            raise InputError(f"{name('planner')}: {e}") from None
        if not (isinstance(self.max_nfev, int) and 1 <= self.max_nfev <= MAX_NFEV):
            raise InputError(f"{name('max_nfev')} = {self.max_nfev}: must be in [1, {MAX_NFEV}]")
        if self.residuals not in RESIDUALS:
            raise InputError(f"{name('residuals')} = {self.residuals!r}: must be one of {', '.join(RESIDUALS)}")
        if not (isinstance(self.workers, int) and self.workers >= 1):
            raise InputError(f"{name('workers')} = {self.workers}: must be a whole number ≥ 1")
        for f in ("time_sigma", "energy_sigma", "trace_sigma", "prior_sigma", "peak_power_sigma", "dt", "diff_step",
                  "identifiable_ratio"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name(f)} = {v}: must be a finite number > 0")
        return self


@dataclass(frozen=True)
class ParameterResult:
    """One fitted parameter (file units; ``uncertainty`` is one posterior standard deviation in
    file units, ``sensitivity`` the norm of the data residuals' derivative by the internal
    coordinate)."""

    name: str
    value: float
    start: float
    lower: float
    upper: float
    unit: str
    at_bound: bool
    uncertainty: float
    sensitivity: float
    identified: bool


@dataclass(frozen=True)
class RowFit:
    """Measured and predicted figures of one row (None where the model could not plan it)."""

    program: str
    group: str
    measured_travel_time_s: float
    measured_energy_J: float
    travel_time_s: float | None
    energy_J: float | None
    peak_power_W: float | None = None
    error: str | None = None

    @property
    def time_error_percent(self) -> float | None:
        return None if self.travel_time_s is None else 100.0 * (self.travel_time_s / self.measured_travel_time_s - 1)

    @property
    def energy_error_percent(self) -> float | None:
        return None if self.energy_J is None else 100.0 * (self.energy_J / self.measured_energy_J - 1)

    def as_dict(self) -> dict:
        return {"program": self.program, "group": self.group,
                "measured": {"travel_time_s": self.measured_travel_time_s, "energy_J": self.measured_energy_J},
                "predicted": {"travel_time_s": self.travel_time_s, "energy_J": self.energy_J},
                "time_error_percent": self.time_error_percent, "energy_error_percent": self.energy_error_percent,
                "peak_power_W": self.peak_power_W, "error": self.error}


@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` returns.

    Attributes
    ----------
    parameters : list of ParameterResult
    fit : list of RowFit
        Every row predicted by the fit on all rows (in-sample).
    cv : list of RowFit
        Every row predicted by the fit without its group (empty without ``options.cv``).
    success : bool
        The solver converged (or stopped on its budget with a finite cost).
    message : str
    cost : float
        Half the sum of squared residuals at the solution.
    not_identified : list of str
        Parameters the data do not determine (prior-dominated), with bound hits.
    doc : dict
        The fitted drive file (a dict as from tomllib), ready for :func:`write_robot_file`.
    nfev : int
        Model evaluations (all programs once) used by the main fit.
    step_fits : list of list of RowFit
        Every row predicted after each step of :func:`calibrate_in_steps` (one list per step; the last
        is ``fit``): what a later step moved, e.g. the travel times an energy step shifted.
    start : list of RowFit
        Every row predicted by the start file: what the fit is to be compared with.
    """

    parameters: list[ParameterResult]
    fit: list[RowFit]
    cv: list[RowFit]
    success: bool
    message: str
    cost: float
    not_identified: list[str]
    doc: dict = field(repr=False)
    nfev: int = 0
    x: np.ndarray = field(default=None, repr=False)
    step_fits: list = field(default_factory=list, repr=False)
    start: list = field(default_factory=list, repr=False)

    def rms(self, rows: str = "fit", time_sigma: float = 0.02, energy_sigma: float = 0.04) -> float:
        """One overall figure of ``rows`` (``"fit"``, ``"start"`` or ``"cv"``): the root mean square of
        ``Δt/time_sigma`` and ``ΔE/energy_sigma`` over the rows (Δ relative; a row not planned counts as a
        100 % error) [-], the residuals the fit weighs, without its prior."""
        return rows_rms(getattr(self, rows), time_sigma, energy_sigma)


def rows_rms(rows: Sequence["RowFit"], time_sigma: float = 0.02, energy_sigma: float = 0.04) -> float:
    """:meth:`CalibrationResult.rms` of a list of rows [-] (NaN without rows)."""
    r = []
    for f in rows:
        for e, sigma in ((f.time_error_percent, time_sigma), (f.energy_error_percent, energy_sigma)):
            r.append((100.0 if e is None else e) / 100.0 / sigma)
    return float(np.sqrt(np.mean(np.square(r)))) if r else float("nan")


# ---------------------------------------------------------------------------------- evaluation
def _predict_rows(pset: ParameterSet, path: Path, rows: Sequence[Measurement], planner: dict, dt: float,
                  x: np.ndarray) -> list[tuple]:
    """(time [s], energy [J], peak grid power [W], trace residual samples or None, error) per row."""
    from ..pipeline import plan_and_evaluate
    from ..planning.controller import ControllerOptions, ControllerPlanner
    from ..robot.model import robot_from_dict

    try:
        robot = robot_from_dict(pset.apply(x), path)
    except ViaoptError as e:
        return [(None, None, None, None, f"robot: {e}")] * len(rows)
    pl = ControllerPlanner(ControllerOptions(**planner))
    out = []
    for r in rows:
        try:
            res, ev = plan_and_evaluate(robot, pl, r.start, r.motions, dt)
        except ViaoptError as e:
            out.append((None, None, None, None, str(e)))
            continue
        p = ev.energy.p_grid
        tr = None
        if r.trace_t is not None:
            k = 24
            tk = np.linspace(0.0, min(r.trace_t[-1], ev.samples.t[-1]), k)
            pm = np.interp(tk, ev.samples.t, p)
            pr = np.interp(tk, r.trace_t, r.trace_p)
            tr = (pm - pr) / max(float(np.abs(r.trace_p).max()), 1.0) / math.sqrt(k)
        out.append((float(res.duration), float(ev.energy_J), float(p.max()), tr, None))
    return out


def _predict_item(state: dict, item) -> list[tuple]:
    """A worker's prediction (:func:`_predict_rows`) of the rows ``idx`` at ``x``: ``item`` is (x, idx)."""
    x, idx = item
    return _predict_rows(state["pset"], state["path"], [state["rows"][i] for i in idx], state["planner"],
                         state["dt"], x)


class _Problem:
    """Residuals and parallel forward-difference Jacobian of one fit (rows ``idx`` of the table)."""

    def __init__(self, pset: ParameterSet, rows, idx, opts: CalibrationOptions, pool: WorkerPool | None,
                 progress: Callable[[str], None] | None, label: str):
        self.pset, self.rows, self.idx, self.opts, self.pool = pset, rows, list(idx), opts, pool
        self.progress, self.label = progress, label
        self.path = None
        self._cache: dict[bytes, np.ndarray] = {}
        self.nfev = 0

    def _eval(self, xs: list[np.ndarray]) -> list[list[tuple]]:
        self.nfev += len(xs)
        if self.pool is None:
            return [_predict_rows(self.pset, self.path, [self.rows[i] for i in self.idx], self.opts.planner,
                                  self.opts.dt, x) for x in xs]
        # the workers get only the training rows' indices; the measured figures stay here
        return self.pool.map([(x, self.idx) for x in xs])

    def residual_from(self, x: np.ndarray, preds: list[tuple]) -> np.ndarray:
        o = self.opts
        times, energies = o.residuals != "energy", o.residuals != "time"
        r = []
        for i, (t, e, _pk, tr, _err) in zip(self.idx, preds):
            m = self.rows[i]
            if t is None:  # not plannable: a 100 % error on every figure fitted
                r += [1.0 / o.time_sigma] * times + [1.0 / o.energy_sigma] * energies
                if m.trace_t is not None and energies:
                    r += [1.0 / o.trace_sigma / math.sqrt(24)] * 24
                continue
            if times:
                r.append((t / m.travel_time_s - 1.0) / o.time_sigma)
            if energies:
                r.append((e / m.energy_J - 1.0) / o.energy_sigma)
                if tr is not None:
                    r += list(tr / o.trace_sigma)
        if o.peak_power_limit_W and energies:
            peak = max([pk for _t, _e, pk, _tr, _err in preds if pk is not None], default=0.0)
            r.append(max(0.0, peak / o.peak_power_limit_W - 1.0) / o.peak_power_sigma)
        return np.concatenate([np.asarray(r, float), np.asarray(x, float) / o.prior_sigma])

    def residuals(self, xs: list[np.ndarray]) -> list[np.ndarray]:
        """The residual vectors at many points, the points predicted in one batch."""
        return [self.residual_from(x, preds) for x, preds in zip(xs, self._eval(xs))]

    def fun(self, x: np.ndarray) -> np.ndarray:
        key = np.asarray(x, float).tobytes()
        if key not in self._cache:
            self._cache = {key: self.residual_from(x, self._eval([np.asarray(x, float)])[0])}
        return self._cache[key]

    def jac(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, float)
        f0 = self.fun(x)
        _lo, hi = self.pset.bounds()
        J = forward_jacobian(self.residuals, x, self.opts.diff_step, hi, f0=f0)  # inwards at an upper bound
        if self.progress:
            self.progress(f"{self.label}: cost {0.5 * float(f0 @ f0):.3f} after {self.nfev} evaluations")
        return J


def _solve(problem: _Problem, x0: np.ndarray):
    from scipy.optimize import least_squares

    lo, hi = problem.pset.bounds()
    x0 = np.clip(x0, lo + 1e-12, hi - 1e-12)
    return least_squares(problem.fun, x0, jac=problem.jac, bounds=(lo, hi), method="trf",
                         max_nfev=problem.opts.max_nfev, x_scale=1.0)


def _rowfits(rows, idx, preds) -> list[RowFit]:
    return [RowFit(str(rows[i].program), rows[i].group, rows[i].travel_time_s, rows[i].energy_J,
                   t, e, pk, err) for i, (t, e, pk, _tr, err) in zip(idx, preds)]


# ---------------------------------------------------------------------------------- entry point
def calibrate(measurements_path: str | Path | Sequence[Measurement], robot, options: CalibrationOptions | None = None,
              progress: Callable[[str], None] | None = None, robot_doc: dict | None = None) -> CalibrationResult:
    """Fit a robot's drive data to measured programs.

    Parameters
    ----------
    measurements_path : path or list of Measurement
        The measurement table (CSV or TOML; :func:`read_measurements`), or rows already read.
    robot : Robot
        The start robot; its drive file (``robot.source``) is the start and the prior centre.
    options : CalibrationOptions, optional
        Checked first (:meth:`CalibrationOptions.validate`).
    progress : callable(str), optional
        Called after every Jacobian (one line of text).
    robot_doc : dict, optional
        The start drive file as a dict (default: ``robot.source`` read with tomllib).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        Bad table (``file:line`` and field), unknown parameter or bounds.
    """
    return calibrate_in_steps(measurements_path, robot, [options or CalibrationOptions()], progress, robot_doc)


def calibrate_in_steps(measurements_path: str | Path | Sequence[Measurement], robot,
                       steps: Sequence[CalibrationOptions], progress: Callable[[str], None] | None = None,
                       robot_doc: dict | None = None) -> CalibrationResult:
    """Fit a robot's drive data in steps, each from the drive file the step before fitted: e.g. the
    planner's parameters from the travel times alone (``residuals="time"``), then the energy parameters
    from the energies with the planner fixed (``residuals="energy"``).

    Cross-validation (the first step's ``cv`` column) runs every step on a fold's training rows, each
    step from the fold's own result of the step before, and predicts the held-out rows with the last:
    no held-out figure enters any step that predicts it.

    Parameters
    ----------
    measurements_path, robot, progress, robot_doc
        As for :func:`calibrate`.
    steps : sequence of CalibrationOptions
        One per step (each checked by :meth:`CalibrationOptions.validate`); ``cv`` is the first step's,
        and the start file's rows (``start``) are predicted with the first step's ``planner`` and ``dt``
        (give every step the same planner: the structure being identified).

    Returns
    -------
    CalibrationResult
        The steps' parameters in order, the last step's in-sample and cross-validated rows, success if
        every step's solver succeeded, their messages and evaluations together, the last step's cost.
    """
    import tomllib

    pin_blas_threads()  # the least squares in this process on one BLAS thread, as the optimizer's solve
    steps = [s.validate() for s in steps]
    if not steps:
        raise InputError("no calibration step")
    first = steps[0]
    rows = list(measurements_path) if not isinstance(measurements_path, (str, Path)) else \
        read_measurements(measurements_path, robot, group_column=first.cv or "group")
    if not rows:
        raise InputError("no measurement rows")
    path = Path(robot.source)
    doc = robot_doc if robot_doc is not None else tomllib.loads(path.read_text(encoding="utf-8"))
    all_idx = list(range(len(rows)))
    params, not_ident, messages, success, nfev, xs, step_fits = [], [], [], True, 0, [], []
    d, sol, preds = doc, None, None
    start = _rowfits(rows, all_idx, _predict_rows(ParameterSet(doc, [], {}), path, rows, first.planner, first.dt,
                                                  np.zeros(0)))
    for k, opts in enumerate(steps):
        label = "fit" if len(steps) == 1 else f"fit, step {k + 1} ({opts.residuals})"
        pset, sol, J, preds, n = _fit(d, path, rows, all_idx, opts, progress, label, report=True)
        p_k, ni_k = _parameter_report(pset, sol.x, J, len(J) - len(pset), opts)
        params += p_k
        not_ident += ni_k
        messages.append(str(sol.message))
        success = success and bool(sol.status > 0)
        nfev += n
        xs.append(sol.x)
        d = pset.apply(sol.x)
        step_fits.append(_rowfits(rows, all_idx, preds))
    fit = step_fits[-1]
    cv: list = []
    if first.cv:
        groups = list(dict.fromkeys(r.group for r in rows))
        if len(groups) < 2:
            raise InputError(f"cross-validation by group needs at least two groups, found {groups}")
        for g in groups:
            train = [i for i in all_idx if rows[i].group != g]
            test = [i for i in all_idx if rows[i].group == g]
            dg = doc
            for k, opts in enumerate(steps):
                label = f"cv without {g}" if len(steps) == 1 else f"cv without {g}, step {k + 1}"
                pset_g, sol_g, _, _, _ = _fit(dg, path, rows, train, opts, progress, label)
                dg = pset_g.apply(sol_g.x)
            last = steps[-1]
            held = ParameterSet(dg, [], {})
            cv.extend(zip(test, _rowfits(rows, test, _predict_rows(held, path, [rows[i] for i in test],
                                                                  last.planner, last.dt, np.zeros(0)))))
        cv = [rf for _, rf in sorted(cv, key=lambda c: c[0])]
    x = np.concatenate(xs) if xs else np.zeros(0)
    message = messages[0] if len(messages) == 1 else "; ".join(f"step {k + 1}: {m}" for k, m in enumerate(messages))
    return CalibrationResult(params, fit, cv, success, message, float(sol.cost), not_ident, d, nfev, x, step_fits,
                             start)


def _fit(doc: dict, path: Path, rows, idx: list[int], opts: CalibrationOptions,
         progress: Callable[[str], None] | None, label: str, report: bool = False):
    """One bounded least-squares fit of ``opts.parameters`` over ``doc`` to the rows ``idx``, from the
    file's values: ``(pset, solution, Jacobian at it or None, predictions of the rows at it or None,
    evaluations)`` (the Jacobian and predictions where ``report``)."""
    pset = ParameterSet(doc, list(opts.parameters), opts.bounds)
    pool = None
    if opts.workers > 1:
        pool = WorkerPool(opts.workers, {"pset": ParameterSet(doc, list(opts.parameters), opts.bounds),
                                         "path": path, "rows": rows, "planner": dict(opts.planner), "dt": opts.dt},
                          _predict_item)
    try:
        prob = _Problem(pset, rows, idx, opts, pool, progress, label)
        prob.path = path
        sol = _solve(prob, np.zeros(len(pset)))
        J = preds = None
        if report:
            J = prob.jac(sol.x)
            preds = prob._eval([sol.x])[0]
    finally:
        if pool is not None:
            pool.close()
    return pset, sol, J, preds, prob.nfev


def _parameter_report(pset: ParameterSet, x: np.ndarray, J: np.ndarray, n_data: int, opts: CalibrationOptions):
    lo, hi = pset.bounds()
    Jd = J[:n_data]
    try:
        cov = np.linalg.inv(J.T @ J)
        sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        sd = np.full(x.size, opts.prior_sigma)
    out, not_ident = [], []
    for j, p in enumerate(pset.params):
        at = bool(min(x[j] - lo[j], hi[j] - x[j]) < 1e-6 * max(1.0, hi[j] - lo[j]))
        v = p.value(float(x[j]))
        unc = v * (math.exp(sd[j]) - 1.0) if p.kind == "log" else float(sd[j]) * p.scale
        ident = bool(sd[j] <= opts.identifiable_ratio * opts.prior_sigma) and not at
        if not ident:
            not_ident.append(p.name + (" (at a bound)" if at else ""))
        out.append(ParameterResult(p.name, v, p.start, p.lower, p.upper, p.unit, at, float(unc),
                                   float(np.linalg.norm(Jd[:, j])), ident))
    return out, not_ident
