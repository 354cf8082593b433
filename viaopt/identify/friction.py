"""Friction identification from a recorded motion (Johnson & Lorenz 1992, the paper's reference).

The one friction fitter of viaopt (:func:`fit_friction`, for both ``viaopt identify`` and
``viaopt identify-friction``).  Per axis, the measured motor torque minus the model's rigid-body part
(``gear/u + J_m u q̈``, counterbalance and payload included) is fitted by least squares to
``f_c sgn(ω) + f_v ω`` with the same smooth sign as the model
(:data:`viaopt.robot.dynamics.FRICTION_SMOOTHING_RAD_S`); samples where the axis barely moves (|ω|
below ``min_speed``) carry no friction information and are left out.  With motor temperatures, the
fit is repeated per temperature band (the paper's Fig. 6/7).  :func:`write_friction` puts the fits
into a drive file.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..robot import dynamics as dyn
from ..robot.model import Robot
from .lsq import COND_MAX, bounded_lsq

#: below this R² a friction fit is reported with a warning [-]
R2_WARN = 0.5
#: fewer moving samples than this do not identify an axis' friction (guarded fit)
MIN_MOVING_SAMPLES = 8

_NAN = float("nan")


@dataclass(frozen=True)
class FrictionFit:
    """One axis' (and temperature band's) identified motor-side friction.

    Attributes
    ----------
    axis : str
        The axis name.
    coulomb_Nm, viscous_Nms : float
        Coulomb [N·m] and viscous [N·m·s/rad] coefficient, motor side (NaN when not identified;
        both ≥ 0 from the guarded fit, free signs from the plain one).
    r2, rms_Nm : float
        Fit quality [-] and RMS residual [N·m].
    samples : int
        Moving samples fitted.
    identified : bool
        False, with the ``reason``, when the log cannot determine it.
    warning : str or None
        Why a written fit is doubtful (R² below :data:`R2_WARN`, a coefficient held at 0 by the
        constraint or kept at the robot file's value).
    max_speed_rad_s : float
        The fastest joint speed among the fitted samples [rad/s].
    speed_range_rad_s, torque_range_Nm : (float, float)
        ``|q̇|`` [rad/s] and the measured motor torque [N·m] of the fitted samples.
    condition : float
        The scaled regressor's condition number [-].
    not_identified : tuple of str
        Coefficients kept at the robot file's values.
    temperature_C : float or None
        The band's mean motor temperature [°C], None without bands.
    """

    axis: str
    coulomb_Nm: float
    viscous_Nms: float
    r2: float
    rms_Nm: float
    samples: int
    identified: bool = True
    reason: str | None = None
    warning: str | None = None
    max_speed_rad_s: float = _NAN
    speed_range_rad_s: tuple[float, float] = (_NAN, _NAN)
    torque_range_Nm: tuple[float, float] = (_NAN, _NAN)
    condition: float = _NAN
    not_identified: tuple[str, ...] = ()
    temperature_C: float | None = None

    def as_dict(self, keys: tuple[str, ...]) -> dict:
        """The fields named in ``keys`` (:data:`IDENTIFY_KEYS` or :data:`BAND_KEYS`), in field order."""
        return {k: v for k, v in asdict(self).items() if k in keys}


#: the fields of one axis in ``viaopt identify --json`` ``friction`` (docs/json.md)
IDENTIFY_KEYS = ("axis", "coulomb_Nm", "viscous_Nms", "r2", "rms_Nm", "samples", "identified", "reason", "warning",
                 "max_speed_rad_s", "speed_range_rad_s", "torque_range_Nm", "condition", "not_identified")
#: the fields of one fit in ``viaopt identify-friction --json`` ``fits`` (docs/json.md)
BAND_KEYS = ("axis", "coulomb_Nm", "viscous_Nms", "r2", "rms_Nm", "samples", "temperature_C")


def _bands(temperature, band_C: float | None, i: int, n_samples: int) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """``[(samples of the band, axis i's temperatures [°C] or None)]``: one per band of width
    ``band_C`` [°C] when temperatures are given, else one of all samples."""
    if temperature is not None and band_C:
        T = np.asarray(temperature, float)[:, i]
        edges = np.arange(np.floor(T.min() / band_C) * band_C, T.max() + band_C, band_C)
        return [((T >= a) & (T < a + band_C), T) for a in edges]
    return [(np.ones(n_samples, dtype=bool), None)]


def _regressor(w: np.ndarray) -> np.ndarray:
    """``[sgn ω, ω]`` with the model's smooth sign, shape (N, 2), of motor speeds ``w`` [rad/s]."""
    return np.column_stack([np.tanh(w / dyn.FRICTION_SMOOTHING_RAD_S), w])


def _guarded_fit(axis: str, w, y, aq, tau, base, cond_max: float, temperature_C: float | None) -> FrictionFit:
    """``f_c, f_v ≥ 0`` by :func:`~viaopt.identify.lsq.bounded_lsq` of the residual torques ``y``
    [N·m] at motor speeds ``w`` [rad/s], with its warnings; ``aq`` the fitted |q̇| [rad/s], ``tau``
    the fitted measured torques [N·m], ``base`` the robot file's ``(f_c, f_v)``."""
    X = _regressor(w)
    fit = bounded_lsq(X, y, ("coulomb_Nm", "viscous_Nms"), [0.0, 0.0], [np.inf, np.inf], base, cond_max=cond_max)
    warn = [f"{name} {why}; kept the robot file's {fit[name]:.4g}" for name, why in fit.not_identified]
    if fit.identified.all():
        free, *_ = np.linalg.lstsq(X, y, rcond=None)
        if np.any(free < 0):
            warn.append(f"unconstrained fit f_c = {free[0]:.3g} N·m, f_v = {free[1]:.3g} N·m·s/rad has a negative "
                        "coefficient: non-negative fit used")
    elif fit.at_bound[fit.identified].any():
        warn.append("the fitted coefficient sits on its bound 0 (the unbounded fit is negative)")
    if fit.r2 < R2_WARN:
        warn.append(f"R² = {fit.r2:.3f} < {R2_WARN}: friction explains little of the residual torque")
    return FrictionFit(axis=axis, coulomb_Nm=fit["coulomb_Nm"], viscous_Nms=fit["viscous_Nms"], r2=fit.r2,
                       rms_Nm=fit.rms, samples=int(y.size), warning="; ".join(warn) or None,
                       max_speed_rad_s=float(aq.max()), speed_range_rad_s=(float(aq.min()), float(aq.max())),
                       torque_range_Nm=(float(tau.min()), float(tau.max())), condition=fit.condition,
                       not_identified=tuple(name for name, _ in fit.not_identified), temperature_C=temperature_C)


def fit_friction(robot: Robot, q, qd, qdd, tau_motor, temperature=None, band_C: float | None = None,
                 min_speed: float = 1.0, cond_max: float | None = None) -> list[FrictionFit]:
    """Fit ``f_c``, ``f_v`` per axis (and per temperature band) to measured motor torques minus the
    rigid-body model.

    The one friction fit of ``viaopt identify`` and ``viaopt identify-friction``: every axis (band) gets
    a verdict: fewer than
    :data:`MIN_MOVING_SAMPLES` samples above ``min_speed`` → not identified, with the reason; a
    coefficient the log does not determine (the scaled regressor ``[sgn ω, ω]`` worse conditioned
    than ``cond_max``, e.g. an axis that always moves at one speed) → kept at the robot file's value,
    with a warning; ``f_c, f_v ≥ 0``, and a negative unconstrained coefficient gives the
    non-negative fit with a warning naming the unconstrained value; R² < :data:`R2_WARN` → a
    warning.  Nothing is dropped or clamped silently.

    Parameters
    ----------
    robot : Robot
        The model (its rigid-body part is subtracted; its friction is what an undetermined
        coefficient keeps).
    q, qd, qdd : (N, n)
        Joint positions [rad], velocities [rad/s], accelerations [rad/s²].
    tau_motor : (N, n)
        Measured motor torque [N·m] (e.g. current × torque constant).
    temperature : (N, n), optional
        Motor temperatures [°C]; with ``band_C`` the fit is made per band of that width [°C].
    min_speed : float
        Motor speeds below this [rad/s] are left out.
    cond_max : float, optional
        Largest acceptable condition number [-] of the fit (default
        :data:`viaopt.identify.lsq.COND_MAX`).

    Returns
    -------
    list of FrictionFit
        Per axis, and per band within an axis.
    """
    q, qd, qdd, tau = (np.asarray(x, dtype=float) for x in (q, qd, qdd, tau_motor))
    u = robot.gear_ratio
    resid = tau - (dyn.gear_torques(robot, q, qd, qdd) / u + robot.rotor_inertia * u * qdd)
    omega = u * qd
    cond = COND_MAX if cond_max is None else cond_max
    out = []
    for i, ax in enumerate(robot.axes):
        for band, T in _bands(temperature, band_C, i, q.shape[0]):
            sel = band & (np.abs(omega[:, i]) > min_speed)
            n = int(sel.sum())
            t_C = float(T[sel].mean()) if T is not None and n else None
            if n < MIN_MOVING_SAMPLES:
                top = float(np.max(np.abs(qd[band, i]))) if qd[band, i].size else 0.0
                out.append(FrictionFit(ax.name, _NAN, _NAN, _NAN, _NAN, n, False,
                                       f"moved faster than {min_speed / u[i]:.3g} rad/s in only {n} samples "
                                       f"(fastest {top:.3g} rad/s; {MIN_MOVING_SAMPLES} needed)", temperature_C=t_C))
            else:
                out.append(_guarded_fit(ax.name, omega[sel, i], resid[sel, i], np.abs(qd[sel, i]), tau[sel, i],
                                        list(ax.friction_at(t_C)), cond, t_C))  # the file's, at the band's temperature
    return out


#: a band of the file within this of a fitted band's temperature [°C] is replaced by the fit; the
#: file's other bands are kept
BAND_MERGE_C = 5.0


def _merged_bands(ax, fits: list[FrictionFit]):
    """The axis' ``friction`` band list: the fitted bands, plus the file's bands (a list, or its single
    set at the reference temperature) that no fitted band lies within :data:`BAND_MERGE_C` of."""
    import tomlkit

    rows = [(float(f.temperature_C or 0.0), max(f.coulomb_Nm, 0.0), max(f.viscous_Nms, 0.0)) for f in fits]
    old = ax.get("friction")
    if old is None and "coulomb_Nm" in ax:
        old = [{"temperature_C": ax.get("temperature_C", 60.0), "coulomb_Nm": ax["coulomb_Nm"],
                "viscous_Nms": ax.get("viscous_Nms", 0.0)}]
    for b in old or ():
        t = float(b.get("temperature_C", 60.0))
        if all(abs(t - r[0]) > BAND_MERGE_C for r in rows):
            rows.append((t, float(b["coulomb_Nm"]), float(b["viscous_Nms"])))
    arr = tomlkit.array()
    for t, c, v in sorted(rows):
        tab = tomlkit.inline_table()
        tab.update({"temperature_C": round(t, 2), "coulomb_Nm": round(c, 8), "viscous_Nms": round(v, 10)})
        arr.append(tab)
    return arr


def write_friction(path, fits: list[FrictionFit], template=None) -> None:
    """Update a drive file's friction in place of the old values, keeping its comments (tomlkit).

    One fit per axis sets ``coulomb_Nm``/``viscous_Nms`` with a provenance comment (R², samples, and
    when a fitted value was negative and written as 0, or R² is below :data:`R2_WARN`, that too);
    several (temperature bands) write a ``friction = [{temperature_C, coulomb_Nm, viscous_Nms}, …]``
    list.  Written atomically.

    Parameters
    ----------
    path : path-like
        The drive file to update, or to create.
    fits : list of FrictionFit
        From :func:`fit_friction` (coefficients [N·m], [N·m·s/rad]; temperatures [°C]).
    template : path-like, optional
        The drive file a missing ``path`` is created from, its relative URDF path rewritten to stay
        valid from the new file's folder; without it a missing ``path`` raises FileNotFoundError.
    """
    import os
    from pathlib import Path

    import tomlkit

    from ..fileio import atomic_write_text

    p = Path(path)
    if p.exists():
        doc = tomlkit.parse(p.read_text(encoding="utf-8"))
    else:  # a new file: the template (the robot's own drive file), its URDF path made relative to p
        if template is None:
            raise FileNotFoundError(p)
        src = Path(template)
        doc = tomlkit.parse(src.read_text(encoding="utf-8"))
        urdf = doc.get("robot", {}).get("urdf")
        if isinstance(urdf, str) and ":" not in urdf and not Path(urdf).is_absolute():
            target = (src.parent / urdf).resolve()
            doc["robot"]["urdf"] = os.path.relpath(target, p.resolve().parent)
    by_axis: dict[str, list[FrictionFit]] = {}
    for f in fits:
        by_axis.setdefault(f.axis, []).append(f)
    for i, ax in enumerate(doc["axes"]):
        name = ax.get("name", f"A{i + 1}")
        # an axis (band) the recording did not identify keeps the file's friction
        fs = [f for f in by_axis.get(name, ()) if f.identified and np.isfinite([f.coulomb_Nm, f.viscous_Nms]).all()]
        if not fs:
            continue
        if len(fs) == 1 and fs[0].temperature_C is None:
            f = fs[0]
            for key, v, nd in (("coulomb_Nm", f.coulomb_Nm, 8), ("viscous_Nms", f.viscous_Nms, 10)):
                item = tomlkit.item(round(max(v, 0.0), nd))  # the old value's comment (an estimate) is replaced
                item.comment(f"[FIT identify-friction] R² {f.r2:.2f}, {f.samples} samples"
                             + (f"; fitted {v:.3g} < 0, written as 0" if v < 0 else "")
                             + (f"; {f.warning}" if f.warning else "")
                             + (f"; R² below {R2_WARN}: doubtful" if f.r2 < R2_WARN else ""))
                ax[key] = item
            if "friction" in ax:  # the loader would prefer the old band list to the new fit
                del ax["friction"]
        else:
            ax["friction"] = _merged_bands(ax, fs)
            for key in ("coulomb_Nm", "viscous_Nms"):  # the band list replaces a single set
                if key in ax:
                    del ax[key]
    atomic_write_text(p, tomlkit.dumps(doc))
