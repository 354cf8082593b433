"""Validate the energy model against a measurement (paper §2.3, Fig. 4/5).

A recorded joint trajectory (only ``t``, ``q1..qn`` needed; derivatives by the Savitzky–Golay
differentiator of :func:`viaopt.planning.external.differentiate` when absent) is run through the
model; its grid power is compared with the measured one on the measurement's time stamps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..energy.evaluate import evaluate_trajectory
from ..errors import InputError
from ..robot.model import Robot
from .coverage import fitted_coverage, outside_fit
from .logs import is_rtde, load_power, load_trajectory, read_rtde, rtde_trajectory

#: a model whose energy differs from the measurement by more than this factor is the wrong model
VALIDATE_FACTOR = 2.0


@dataclass(frozen=True)
class ValidationResult:
    """Measured vs. modelled grid energy [J] over the common time span, their error [%] and the RMS
    power error [W]; ``t`` [s], ``p_measured``/``p_model`` [W] on the measurement's samples."""

    measured_energy_J: float
    model_energy_J: float
    energy_error_percent: float
    power_rms_error_W: float
    t: np.ndarray
    p_measured: np.ndarray
    p_model: np.ndarray

    def as_dict(self) -> dict:
        return {"measured_energy_J": self.measured_energy_J, "model_energy_J": self.model_energy_J,
                "energy_error_percent": self.energy_error_percent, "power_rms_error_W": self.power_rms_error_W}


def validate(robot: Robot, trajectory, t_power, p_power, phase_power=None, dt: float = 0.004,
             time_offset_s: float = 0.0) -> ValidationResult:
    """Compare the model's grid power along ``trajectory`` with measured samples.

    Parameters
    ----------
    robot : Robot
        The model.
    trajectory : Trajectory or SampledTrajectory
        The recorded motion (time from 0 [s]).
    t_power, p_power : (M,)
        The measurement's time stamps [s] and power [W].
    phase_power : (M,) of str, optional
        Phases; samples whose phase is IDLE are modelled with ``P_idle``.
    dt : float
        The model's sampling step [s].
    time_offset_s : float
        Shifts the measurement's clock onto the trajectory's (t_traj = t_power − offset) [s].

    Raises
    ------
    ValueError
        When the measurement does not overlap the trajectory in time.
    """
    ev = evaluate_trajectory(robot, trajectory, dt=dt)
    tp = np.asarray(t_power, float) - time_offset_s
    pp = np.asarray(p_power, float)
    sel = (tp >= 0.0) & (tp <= trajectory.duration)
    if sel.sum() < 2:
        raise ValueError("the power measurement does not overlap the trajectory in time")
    tp, pp = tp[sel], pp[sel]
    pm = np.interp(tp, ev.energy.t, ev.energy.p_grid)
    if phase_power is not None:
        ph = np.asarray([str(x).strip().upper() for x in phase_power])[sel]
        pm = np.where(ph == "IDLE", robot.energy.P_idle_W, pm)
    em = float(np.trapezoid(pp, tp))
    emod = float(np.trapezoid(pm, tp))
    return ValidationResult(measured_energy_J=em, model_energy_J=emod,
                            energy_error_percent=100.0 * (emod - em) / em if em else float("nan"),
                            power_rms_error_W=float(np.sqrt(np.mean((pm - pp) ** 2))), t=tp, p_measured=pp,
                            p_model=pm)


def validate_recording(robot, trajectory: Path, power: Path, offset_s: float = 0.0) -> ValidationResult:
    """Validate the energy model on a recording: a trajectory file and a power file [W] (a trace or
    power CSV, or a UR RTDE log for either), the power clock ``offset_s`` [s] ahead.

    Raises
    ------
    InputError
        When model and measurement differ by more than :data:`VALIDATE_FACTOR` (the wrong robot, or
        grid-side constants against an arm-side log), or do not overlap in time.
    """
    tr, t0 = load_trajectory(trajectory, robot.dof)
    tp, pp, ph = load_power(power, robot.dof, t0)
    try:
        res = validate(robot, tr, tp, pp, ph, time_offset_s=offset_s)
    except ValueError as e:
        raise InputError(f"{power}: {e}") from None
    m, e = res.model_energy_J, res.measured_energy_J
    if not (np.isfinite(m) and np.isfinite(e)) or e <= 0 or m <= 0 or max(m / e, e / m) > VALIDATE_FACTOR:
        side = ("; the robot's constants are grid side (energy.side) but an RTDE log measures the arm input"
                if is_rtde(power) and robot.energy.side == "grid" else "")
        raise InputError(f"{power}: model energy {m:.0f} J vs measured {e:.0f} J differ by more than a factor "
                         f"{VALIDATE_FACTOR:g}: likely the wrong robot (--robot/--robot-file: {robot.name}), its "
                         "energy constants measured on the other side (grid vs arm input), or a clock offset "
                         f"(--offset){side}")
    return res


def validate_logs(robot, logs: list[Path], offset_s: float = 0.0) -> dict:
    """Validate on several RTDE logs (each holds both trajectory and power): one row per log and the
    largest absolute energy error [%].

    Each row also has the log's top joint speeds ``max_speed_rad_s`` ``{axis: rad/s}`` and, when
    the robot file was written by ``viaopt identify`` (its header records the fitting log's top
    speeds), ``covered_by_fit`` (no joint faster than
    :data:`~viaopt.identify.coverage.COVERAGE_SLACK` × the fitting log's plus
    :data:`~viaopt.identify.coverage.COVERAGE_ABS_SLACK_RAD_S`) and ``outside_fit`` (the joints
    that are); both None for another robot file.  ``fitted_on`` names the fitting log (or None)."""
    fitted = fitted_coverage(robot)
    rows = []
    for p in logs:
        res = validate_recording(robot, p, p, offset_s)
        row = {"log": str(p), **res.as_dict()}
        log = read_rtde(p, robot.dof)
        top = {a.name: float(np.max(np.abs(rtde_trajectory(log).qd[:, i]))) for i, a in enumerate(robot.axes)}
        row["max_speed_rad_s"] = top
        if fitted is not None:
            outside = outside_fit(top, fitted)
            row["covered_by_fit"], row["outside_fit"] = not outside, outside
        else:
            row["covered_by_fit"], row["outside_fit"] = None, None
        rows.append(row)
    return {"robot": robot.name, "logs": rows, "fitted_on": fitted["log"] if fitted else None,
            "max_abs_error_percent": max(abs(r["energy_error_percent"]) for r in rows)}
