"""The identification commands (``viaopt identify``, ``validate``, ``identify-friction``): options →
:mod:`viaopt.identify` → the JSON dictionary and the files to write.  Everything that fits or reads a
log is in :mod:`viaopt.identify`; this layer adds the plot and the command-line rules."""

from __future__ import annotations

import io
from pathlib import Path

from ..errors import InputError
from ..fileio import read_csv_table
from ..identify import (BAND_KEYS, ValidationResult, fit_friction, identify_log, identify_power_csv, is_rtde,
                        load_friction_data, validate_logs, validate_recording, write_friction, write_identified)


def run_validate(robot, trajectory: Path, power: Path, offset_s: float = 0.0,
                 plot: Path | None = None) -> tuple[ValidationResult, bytes | None]:
    """Validate the energy model on a recording (:func:`~viaopt.identify.validate.validate_recording`);
    returns the result and the bytes of a plot of both powers in ``plot``'s format (or None)."""
    res = validate_recording(robot, trajectory, power, offset_s)
    if plot is None:
        return res, None
    from ..report.plots import plot_validation

    buf = io.BytesIO()
    plot_validation(res, buf, f"{robot.name}: energy error {res.energy_error_percent:+.1f} %",
                    fmt=plot.suffix.lstrip(".") or "png")
    return res, buf.getvalue()


def identify_command(log: Path, base: Path | str | None, write: Path | None) -> tuple[dict, dict]:
    """``viaopt identify``: the JSON dict and the files to write ({path: bytes}).

    Without a base drive file only a power CSV can be identified, as before (the six powers)."""
    if base is None:
        if write is not None:
            raise InputError("--write needs a base robot (--robot-file BASE.toml or --robot NAME)")
        if is_rtde(log) or not read_csv_table(log).has("p_grid"):
            raise InputError(f"{log}: identifying from a robot log needs --robot-file BASE.toml (its URDF and drives)")
        return identify_power_csv(log).as_dict(), {}
    ident = identify_log(log, base)
    d = ident.as_dict()
    d["written"] = str(write) if write is not None else None
    return d, ({write: write_identified(ident, write, base)} if write is not None else {})


def validate_command(robot, logs, trajectory, power, offset_s: float = 0.0, plot=None) -> tuple[dict, dict]:
    """``viaopt validate``: several RTDE logs (each its own trajectory and power) or one
    trajectory/power pair (with an optional plot); returns the JSON dict and the files to write."""
    if logs:
        if trajectory or power or plot:
            raise InputError("give either LOGS or --trajectory/--power (--plot needs the latter)")
        return validate_logs(robot, logs, offset_s), {}
    if trajectory is None or power is None:
        raise InputError("validate needs LOGS, or both --trajectory and --power")
    res, png = run_validate(robot, trajectory, power, offset_s, plot)
    return res.as_dict(), ({plot: png} if png is not None else {})


def friction_command(robot, trace: Path, torque_constant: float | None = None, band_C: float | None = None,
                     write: Path | None = None) -> dict:
    """``viaopt identify-friction``: the guarded friction fit (``f_c, f_v >= 0``, what the recording does
    not determine kept at the robot file's values) per axis (and per motor-temperature band of ``band_C``
    [°C]) of a recording, currents scaled by ``torque_constant`` [N·m/A] (default the robot file's);
    ``write`` updates or creates that drive file.  Returns the JSON dict."""
    fd = load_friction_data(trace, robot, torque_constant)
    fits = fit_friction(robot, fd.q, fd.qd, fd.qdd, fd.tau, temperature=fd.temperature if band_C else None,
                        band_C=band_C)
    if write is not None:
        write_friction(write, fits, template=robot.source)
    return {"robot": robot.name, "fits": [f.as_dict(BAND_KEYS) for f in fits], "written": str(write) if write else None}
