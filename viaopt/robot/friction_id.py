"""Friction identification from a recorded motion (Johnson & Lorenz 1992, the paper's reference).

Per axis, the measured motor torque minus the model's rigid-body part (``gear/u + J_m u q̈``,
counterbalance and payload included) is fitted by least squares to ``f_c sgn(ω) + f_v ω`` with the
same smooth sign as the model (:data:`viaopt.robot.dynamics.FRICTION_SMOOTHING_RAD_S`); samples
where the axis barely moves (|ω| below ``min_speed``) carry no friction information and are left
out.  With motor temperatures, the fit is repeated per temperature band (the paper's Fig. 6/7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import dynamics as dyn
from .model import Robot


@dataclass(frozen=True)
class FrictionFit:
    """One axis' identified motor-side friction.

    ``coulomb_Nm`` [N·m], ``viscous_Nms`` [N·m·s/rad], fit quality ``r2`` [-] and ``rms_Nm``
    [N·m] of the residual, ``samples`` used, ``temperature_C`` (band mean, or None).
    """

    axis: str
    coulomb_Nm: float
    viscous_Nms: float
    r2: float
    rms_Nm: float
    samples: int
    temperature_C: float | None = None


def identify_friction(robot: Robot, q, qd, qdd, tau_motor, temperature=None, band_C: float | None = None,
                      min_speed: float = 1.0) -> list[FrictionFit]:
    """Fit ``f_c``, ``f_v`` per axis (and per temperature band) from measured motor torques.

    Parameters
    ----------
    q, qd, qdd : (N, n)
        Joint positions [rad], velocities [rad/s], accelerations [rad/s²].
    tau_motor : (N, n)
        Measured motor torque [N·m] (e.g. current × torque constant).
    temperature : (N, n), optional
        Motor temperatures [°C]; with ``band_C`` the fit is made per band of that width [°C].
    min_speed : float
        Motor speeds below this [rad/s] are left out.
    """
    q, qd, qdd, tau = (np.asarray(x, dtype=float) for x in (q, qd, qdd, tau_motor))
    gear = dyn.gear_torques(robot, q, qd, qdd)
    u = robot.gear_ratio
    rigid = gear / u + robot.rotor_inertia * u * qdd
    resid = tau - rigid
    omega = u * qd
    out = []
    for i, ax in enumerate(robot.axes):
        if temperature is not None and band_C:
            T = np.asarray(temperature, float)[:, i]
            edges = np.arange(np.floor(T.min() / band_C) * band_C, T.max() + band_C, band_C)
            bands = [(T >= a) & (T < a + band_C) for a in edges]
        else:
            T = None
            bands = [np.ones(q.shape[0], dtype=bool)]
        for sel in bands:
            sel = sel & (np.abs(omega[:, i]) > min_speed)
            if sel.sum() < 3:
                continue
            w = omega[sel, i]
            X = np.column_stack([np.tanh(w / dyn.FRICTION_SMOOTHING_RAD_S), w])
            y = resid[sel, i]
            coef, *_ = np.linalg.lstsq(X, y, rcond=None)
            fit = X @ coef
            ss_res = float(np.sum((y - fit) ** 2))
            ss_tot = float(np.sum((y - y.mean()) ** 2)) or 1e-300
            out.append(FrictionFit(axis=ax.name, coulomb_Nm=float(coef[0]), viscous_Nms=float(coef[1]),
                                   r2=1.0 - ss_res / ss_tot, rms_Nm=float(np.sqrt(ss_res / sel.sum())),
                                   samples=int(sel.sum()),
                                   temperature_C=float(T[sel].mean()) if T is not None else None))
    return out


def write_friction(path, fits: list[FrictionFit], template=None) -> None:
    """Update a drive file's friction in place of the old values, keeping its comments (tomlkit).

    One fit per axis sets ``coulomb_Nm``/``viscous_Nms`` with a provenance comment (R², samples, and
    when a fitted value was negative and written as 0, or R² is below :data:`R2_WARN`, that too);
    several (temperature bands) write a
    ``friction = [{temperature_C, coulomb_Nm, viscous_Nms}, …]`` list.  Written atomically.  When
    ``path`` does not exist it is created from ``template`` (a drive file), with the template's
    relative URDF path rewritten to stay valid from the new file's folder.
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
        fs = by_axis.get(name)
        if not fs:
            continue
        if len(fs) == 1 and fs[0].temperature_C is None:
            f = fs[0]
            for key, v, nd in (("coulomb_Nm", f.coulomb_Nm, 8), ("viscous_Nms", f.viscous_Nms, 10)):
                item = tomlkit.item(round(max(v, 0.0), nd))  # the old value's comment (an estimate) is replaced
                item.comment(f"[FIT identify-friction] R² {f.r2:.2f}, {f.samples} samples"
                             + (f"; fitted {v:.3g} < 0, written as 0" if v < 0 else "")
                             + (f"; R² below {R2_WARN}: doubtful" if f.r2 < R2_WARN else ""))
                ax[key] = item
        else:
            arr = tomlkit.array()
            for f in sorted(fs, key=lambda f: f.temperature_C or 0.0):
                t = tomlkit.inline_table()
                t.update({"temperature_C": round(f.temperature_C or 0.0, 2), "coulomb_Nm": round(max(f.coulomb_Nm, 0), 8),
                          "viscous_Nms": round(max(f.viscous_Nms, 0), 10)})
                arr.append(t)
            ax["friction"] = arr
    atomic_write_text(p, tomlkit.dumps(doc))


#: below this R² a friction fit is reported with a warning [-]
R2_WARN = 0.5
#: fewer moving samples than this do not identify an axis' friction
MIN_MOVING_SAMPLES = 8


@dataclass(frozen=True)
class AxisFriction:
    """One axis' friction fit with its verdict: ``coulomb_Nm`` [N·m], ``viscous_Nms`` [N·m·s/rad]
    (motor side, both ≥ 0; NaN when not identified), ``r2`` [-], ``rms_Nm`` [N·m], ``samples``;
    ``identified`` False with the ``reason`` when the log cannot determine it; ``warning`` when it is
    written but doubtful (R² below :data:`R2_WARN`, or a coefficient held at 0 by the constraint)."""

    axis: str
    coulomb_Nm: float
    viscous_Nms: float
    r2: float
    rms_Nm: float
    samples: int
    identified: bool
    reason: str | None = None
    warning: str | None = None
    max_speed_rad_s: float = float("nan")  # fastest joint speed among the fitted samples [rad/s]
    speed_range_rad_s: tuple[float, float] = (float("nan"), float("nan"))  # |q̇| of the fitted samples [rad/s]
    torque_range_Nm: tuple[float, float] = (float("nan"), float("nan"))    # measured motor torque fitted [N·m]
    condition: float = float("nan")         # the scaled regressor's condition number [-]
    not_identified: tuple[str, ...] = ()    # coefficients kept at the robot file's values


def fit_axis_friction(robot: Robot, q, qd, qdd, tau_motor, min_speed: float = 1.0,
                      cond_max: float | None = None) -> list[AxisFriction]:
    """Fit ``f_c, f_v ≥ 0`` per axis to measured motor torques minus the rigid-body model.

    As :func:`identify_friction` (one band), but every axis gets a verdict: too few samples above
    ``min_speed`` [rad/s, motor side] → not identified, with the reason; a coefficient the log does
    not determine (the scaled regressor ``[sgn ω, ω]`` worse conditioned than ``cond_max``, e.g. an
    axis that always moves at one speed) → kept at the robot file's value, with a warning
    (:func:`viaopt.energy.identify.bounded_lsq`); a negative unconstrained coefficient → the
    non-negative fit with a warning naming the unconstrained value; R² < :data:`R2_WARN` → a
    warning.  Nothing is dropped or clamped silently.  Each fit carries the joint-speed [rad/s] and
    motor-torque [N·m] ranges it was fitted on.

    Parameters
    ----------
    q, qd, qdd : (N, n)
        Joint positions [rad], velocities [rad/s], accelerations [rad/s²].
    tau_motor : (N, n)
        Measured motor torque [N·m].
    min_speed : float
        Motor speeds below this [rad/s] are left out.
    cond_max : float, optional
        Largest acceptable condition number [-] (default
        :data:`viaopt.energy.identify.COND_MAX`).
    """
    from ..energy.identify import COND_MAX, bounded_lsq

    q, qd, qdd, tau = (np.asarray(x, dtype=float) for x in (q, qd, qdd, tau_motor))
    u = robot.gear_ratio
    resid = tau - (dyn.gear_torques(robot, q, qd, qdd) / u + robot.rotor_inertia * u * qdd)
    omega = u * qd
    fc0, fv0 = robot.friction()
    out = []
    nan = float("nan")
    for i, ax in enumerate(robot.axes):
        sel = np.abs(omega[:, i]) > min_speed
        n = int(sel.sum())
        if n < MIN_MOVING_SAMPLES:
            top = float(np.max(np.abs(qd[:, i]))) if qd.size else 0.0
            out.append(AxisFriction(ax.name, nan, nan, nan, nan, n, False,
                                    f"moved faster than {min_speed / u[i]:.3g} rad/s in only {n} samples "
                                    f"(fastest {top:.3g} rad/s; {MIN_MOVING_SAMPLES} needed)"))
            continue
        w, y = omega[sel, i], resid[sel, i]
        X = np.column_stack([np.tanh(w / dyn.FRICTION_SMOOTHING_RAD_S), w])
        fit = bounded_lsq(X, y, ("coulomb_Nm", "viscous_Nms"), [0.0, 0.0], [np.inf, np.inf], [fc0[i], fv0[i]],
                          cond_max=COND_MAX if cond_max is None else cond_max)
        warn = [f"{name} {why}; kept the robot file's {fit[name]:.4g}" for name, why in fit.not_identified]
        if fit.identified.all():
            free, *_ = np.linalg.lstsq(X, y, rcond=None)
            if np.any(free < 0):
                warn.append(f"unconstrained fit f_c = {free[0]:.3g} N·m, f_v = {free[1]:.3g} N·m·s/rad has a negative "
                            "coefficient: non-negative fit used")
        elif fit.at_bound[fit.identified].any():
            warn.append("the fitted coefficient sits on its bound 0 (the unbounded fit is negative)")
        r2 = fit.r2
        if r2 < R2_WARN:
            warn.append(f"R² = {r2:.3f} < {R2_WARN}: friction explains little of the residual torque")
        aq = np.abs(qd[sel, i])
        out.append(AxisFriction(ax.name, fit["coulomb_Nm"], fit["viscous_Nms"], r2, fit.rms, n, True, None,
                                "; ".join(warn) or None, float(aq.max()), (float(aq.min()), float(aq.max())),
                                (float(tau[sel, i].min()), float(tau[sel, i].max())), fit.condition,
                                tuple(name for name, _ in fit.not_identified)))
    return out
