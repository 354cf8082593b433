"""Measurements into the model: recorded trajectories and logs, validation, friction identification."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..energy.identify import IdentifyResult, detect_phases, identify_powers
from ..energy.validate import ValidationResult, validate
from ..errors import InputError
from ..fileio import RtdeLog, is_rtde, read_csv_table, read_power_csv, read_rtde
from ..planning.external import SampledTrajectory, differentiate, read_trace

#: a model whose energy differs from the measurement by more than this factor is the wrong model
VALIDATE_FACTOR = 2.0


def rtde_trajectory(log: RtdeLog) -> SampledTrajectory:
    """The recorded joint trajectory of an RTDE log, time from its first sample; accelerations from
    the measured velocities by the Savitzky–Golay differentiator (the positions' second derivative
    at 125 Hz is mostly noise)."""
    t = log.t - log.t[0]
    if log.qd is not None:
        qd = log.qd
        qdd = differentiate(t, qd)[0]
    else:
        qd, qdd = differentiate(t, log.q)
    return SampledTrajectory(t=t, q=log.q, qd=qd, qdd=qdd)


def load_trajectory(path: Path, n_axes: int) -> tuple[SampledTrajectory, float]:
    """A recorded trajectory (trace CSV or RTDE log) and the clock value of its first sample [s]."""
    if is_rtde(path):
        log = read_rtde(path, n_axes)
        return rtde_trajectory(log), float(log.t[0])
    return read_trace(path, n_axes), 0.0


def load_power(path: Path, n_axes: int, t0: float):
    """(t [s] on the trajectory's clock, power [W], phase or None) of a power CSV or an RTDE log."""
    if is_rtde(path):
        log = read_rtde(path, n_axes)
        return log.t - t0, log.power, None
    return read_power_csv(path)


def run_validate(robot, trajectory: Path, power: Path, offset_s: float = 0.0,
                 plot: Path | None = None) -> tuple[ValidationResult, bytes | None]:
    """Validate the energy model on a recording; returns the result and the plot's bytes (or None).

    Raises InputError when model and measurement differ by more than :data:`VALIDATE_FACTOR`
    (the wrong robot, or grid-side constants against an arm-side log)."""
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
    data = None
    if plot is not None:
        from ..report.plots import plot_validation

        buf = io.BytesIO()
        plot_validation(res, buf, f"{robot.name}: energy error {res.energy_error_percent:+.1f} %",
                        fmt=plot.suffix.lstrip(".") or "png")
        data = buf.getvalue()
    return res, data


def run_identify(power: Path):
    """Identify the energy constants from one power measurement with IDLE, HOLD and MOTION phases."""
    t, p, ph = read_power_csv(power)
    if ph is None:
        ph = detect_phases(t, p)
    return identify_powers(p, ph)


@dataclass(frozen=True)
class FrictionData:
    """A recording for friction identification: t [s], q [rad], qd [rad/s], qdd [rad/s²] (N, n),
    motor-side torque [N·m] (N, n), motor temperatures [°C] (N, n) or None."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    temperature: np.ndarray | None


def load_friction_data(path: Path, robot, torque_constant: float | None = None) -> FrictionData:
    """Read an RTDE log (currents) or a CSV (``tau_meas1..n`` [N·m] or ``current1..n`` [A]); currents
    become torques with ``torque_constant`` [N·m/A] or the robot file's per axis."""
    n = robot.dof
    kt = np.full(n, torque_constant) if torque_constant else np.array([a.torque_constant_Nm_per_A for a in robot.axes])
    temp, tau, cur = None, None, None
    if is_rtde(path):
        log = read_rtde(path, n)
        if log.current is None:
            raise InputError(f"{path}: no actual_current_i columns")
        tr = rtde_trajectory(log)
        t, q, qd, qdd, cur, temp = tr.t, log.q, tr.qd, tr.qdd, log.current, log.temperature
    else:
        tab = read_csv_table(path)
        tab.require("t", *[f"q{i + 1}" for i in range(n)])
        t = tab.column("t")
        q = tab.columns([f"q{i + 1}" for i in range(n)])
        qd, qdd = differentiate(t, q)
        meas, amps = [f"tau_meas{i + 1}" for i in range(n)], [f"current{i + 1}" for i in range(n)]
        if tab.has(*meas):
            tau = tab.columns(meas)
        elif tab.has(*amps):
            cur = tab.columns(amps)
        else:
            raise InputError(f"{path}:1: needs tau_meas1..{n} [N·m] or current1..{n} [A] columns")
        temps = [f"temp{i + 1}" for i in range(n)]
        if tab.has(*temps):
            temp = tab.columns(temps)
    if tau is None:
        if np.any(~(kt > 0)):
            raise InputError(f"{path}: current columns need a torque constant: --torque-constant or "
                             "torque_constant_Nm_per_A in the robot file")
        tau = cur * kt
    return FrictionData(t=t, q=q, qd=qd, qdd=qdd, tau=tau, temperature=temp)


# --------------------------------------------------------------------------- one log → a fitted robot file

@dataclass
class LogIdentification:
    """What one log determined (``viaopt identify --json``).

    ``side`` "arm" (a UR RTDE log: the 48 V arm input) or "grid" (a power CSV: the controller's
    grid input); ``powers`` the DESIGN contract's six powers [W]; ``torque_constants``, ``payload``,
    ``friction`` and ``power_fit`` the fit records (None when the log has no such data); ``kept``
    the quantities the log does not determine (kept from the robot file, with the reason);
    ``warnings`` every doubtful fit; ``coverage`` the joint speeds [rad/s] and torques [N·m] the
    log covers (:func:`log_coverage`; None for a power CSV); ``doc`` the fitted drive file (tomlkit)
    and ``robot`` built from it.
    """

    source: str
    side: str
    powers: IdentifyResult
    torque_constants: list | None = None
    payload: object | None = None
    friction: list | None = None
    power_fit: object | None = None
    kept: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    coverage: dict | None = None
    doc: object | None = field(default=None, repr=False)
    robot: object | None = field(default=None, repr=False)

    def as_dict(self) -> dict:
        from dataclasses import asdict

        d = {**self.powers.as_dict(), "side": self.side, "log": self.source}
        for k in ("torque_constants", "friction"):
            v = getattr(self, k)
            d[k] = [asdict(x) for x in v] if v is not None else None
        for k in ("payload", "power_fit"):
            v = getattr(self, k)
            d[k] = asdict(v) if v is not None else None
        d["kept"], d["warnings"] = list(self.kept), list(self.warnings)
        d["coverage"] = self.coverage
        return d


def _set(table, key: str, value, comment: str) -> None:
    """Set ``table[key]`` with a trailing provenance comment (replacing the old value and comment)."""
    import tomlkit

    item = tomlkit.item(value)
    item.comment(comment)
    table[key] = item


def _robot_of(doc, base: Path):
    from ..robot.model import robot_from_dict

    return robot_from_dict(doc.unwrap(), base)


def _standstill(qd: np.ndarray, tol_rad_s: float = 0.005) -> np.ndarray:
    return np.all(np.abs(qd) < tol_rad_s, axis=1)


def identify_log(path: Path, base_file: Path | str) -> LogIdentification:
    """Identify from ONE log what it determines, starting from the drive file ``base_file``.

    A UR RTDE log (arm side): torque constants (``target_moment``/``target_current``), the payload
    (``target_moment`` vs the bare arm), friction per axis (``actual_current``), then the constant
    arm power and the copper-loss resistances (``actual_robot_voltage × actual_robot_current``).
    A power CSV (grid side, today's ``viaopt identify``): ``P_l,grid``, ``P_l,DC``, ``P_brk``.
    The returned :attr:`LogIdentification.doc` is the base file with the fitted values and their
    provenance comments (write it with :func:`write_identified`).
    """
    import tomlkit

    base = Path(base_file)
    try:
        doc = tomlkit.parse(base.read_text(encoding="utf-8"))
    except OSError as e:
        raise InputError(f"{base}: cannot read robot file: {e.strerror}") from None
    tag = f"[FIT {Path(path).name}]"
    if not is_rtde(path) and not read_csv_table(path).has("p_grid"):
        if not read_csv_table(path).has("t"):
            raise InputError(f"{path}:1: expected a UR RTDE log (timestamp, actual_q_0 … columns), a power CSV "
                             "(t, p_grid) or a trace CSV (t, q1..qn with tau_meas1..n or current1..n); its header "
                             "has none of these")
        return _identify_trace(path, base, doc, tag)
    if not is_rtde(path):
        res = run_identify(path)
        en = doc["energy"]
        _set(en, "side", "grid", f"{tag} a power CSV: the controller's grid input")
        for k in ("P_l_grid_W", "P_l_DC_W", "P_brk_W"):
            _set(en, k, round(getattr(res, k), 3), f"{tag} identify (IDLE/HOLD/MOTION plateaus)")
        out = LogIdentification(str(path), "grid", res, doc=doc, robot=_robot_of(doc, base))
        out.kept.append("friction, payload, torque constants: a power CSV has no joint data")
        return out
    robot0 = _robot_of(doc, base)
    log = read_rtde(path, robot0.dof)
    out = LogIdentification(str(path), "arm", IdentifyResult(*[float("nan")] * 6), doc=doc)
    out.coverage = log_coverage(robot0, rtde_trajectory(log), log.target_moment)
    kt = _fit_kt(log, robot0, doc, out, tag)
    _fit_payload_into(log, base, doc, out, tag)
    robot = _robot_of(doc, base)
    _fit_friction_into(log, robot, kt, doc, out, tag)
    robot = _robot_of(doc, base)
    _fit_power_into(log, robot, doc, out, tag)
    out.robot = _robot_of(doc, base)
    e = out.robot.energy
    out.powers = IdentifyResult(P_idle_W=e.P_idle_W, P_hold_W=e.P_hold_W, P_gen_W=e.P_gen_W, P_l_grid_W=e.P_l_grid_W,
                                P_l_DC_W=e.P_l_DC_W, P_brk_W=e.P_brk_W)
    return out


def log_coverage(robot, traj: SampledTrajectory, torque=None) -> dict:
    """What a log covers, per axis: the joint-speed range ``|q̇|`` [rad/s] and the joint-torque range
    [N·m] (the controller's ``target_moment`` when given, else the model's gear torques), plus the
    duration [s], the samples and the fraction of samples at rest [-] (no axis faster than 0.005
    rad/s).  A model fitted on one log extrapolates on a log that leaves these ranges."""
    from ..robot import dynamics as dyn

    qd = np.asarray(traj.qd, float)
    tau = np.asarray(torque, float) if torque is not None else dyn.gear_torques(robot, traj.q, traj.qd, traj.qdd)
    aq = np.abs(qd)
    axes = [{"axis": a.name, "speed_range_rad_s": [float(aq[:, i].min()), float(aq[:, i].max())],
             "torque_range_Nm": [float(np.nanmin(tau[:, i])), float(np.nanmax(tau[:, i]))]}
            for i, a in enumerate(robot.axes)]
    return {"axes": axes, "duration_s": float(traj.t[-1] - traj.t[0]), "samples": int(qd.shape[0]),
            "rest_fraction": float(np.mean(_standstill(qd)))}


def _speed_text(out: LogIdentification) -> str:
    if not out.coverage:
        return "n/a"
    return ", ".join(f"{a['axis']} {a['speed_range_rad_s'][1]:.2f}" for a in out.coverage["axes"]) + " rad/s"


def _identify_trace(path: Path, base: Path, doc, tag: str) -> LogIdentification:
    """A trace CSV with measured torques or currents: friction only (side unknown, powers NaN)."""
    robot = _robot_of(doc, base)
    fd = load_friction_data(path, robot)
    out = LogIdentification(str(path), "unknown", IdentifyResult(*[float("nan")] * 6), doc=doc)
    out.coverage = log_coverage(robot, SampledTrajectory(t=fd.t, q=fd.q, qd=fd.qd, qdd=fd.qdd))
    _friction_into(robot, fd.q, fd.qd, fd.qdd, fd.tau, np.ones(robot.dof, bool), doc, out, tag)
    out.kept.append("energy constants: a trace CSV has no power column (p_grid)")
    out.kept.append("payload and torque constants: a trace CSV has no controller model torques")
    out.robot = _robot_of(doc, base)
    return out


def identify_command(log: Path, base: Path | str | None, write: Path | None) -> tuple[dict, dict]:
    """``viaopt identify``: the JSON dict and the files to write ({path: bytes}).

    Without a base drive file only a power CSV can be identified, as before (the six powers)."""
    if base is None:
        if write is not None:
            raise InputError("--write needs a base robot (--robot-file BASE.toml or --robot NAME)")
        if is_rtde(log) or not read_csv_table(log).has("p_grid"):
            raise InputError(f"{log}: identifying from a robot log needs --robot-file BASE.toml (its URDF and drives)")
        return run_identify(log).as_dict(), {}
    ident = identify_log(log, base)
    d = ident.as_dict()
    d["written"] = str(write) if write is not None else None
    return d, ({write: write_identified(ident, write, base)} if write is not None else {})


def validate_logs(robot, logs: list[Path], offset_s: float = 0.0) -> dict:
    """Validate on several RTDE logs (each holds both trajectory and power): one row per log and the
    largest absolute energy error [%].

    Each row also has the log's top joint speeds ``max_speed_rad_s`` ``{axis: rad/s}`` and, when
    the robot file was written by ``viaopt identify`` (its header records the fitting log's top
    speeds), ``covered_by_fit`` (no joint faster than :data:`COVERAGE_SLACK` × the fitting log's
    plus :data:`COVERAGE_ABS_SLACK_RAD_S`) and ``outside_fit`` (the joints that are); both None
    for another robot file.  ``fitted_on`` names the fitting log (or None)."""
    fitted = fitted_coverage(robot)
    rows = []
    for p in logs:
        res, _ = run_validate(robot, p, p, offset_s)
        row = {"log": str(p), **res.as_dict()}
        log = read_rtde(p, robot.dof)
        top = {a.name: float(np.max(np.abs(rtde_trajectory(log).qd[:, i]))) for i, a in enumerate(robot.axes)}
        row["max_speed_rad_s"] = top
        if fitted is not None:
            lim = fitted.get("max_speed_rad_s", {})
            outside = [a for a, v in top.items() if a in lim and v > COVERAGE_SLACK * lim[a] + COVERAGE_ABS_SLACK_RAD_S]
            row["covered_by_fit"], row["outside_fit"] = not outside, outside
        else:
            row["covered_by_fit"], row["outside_fit"] = None, None
        rows.append(row)
    return {"robot": robot.name, "logs": rows, "fitted_on": fitted["log"] if fitted else None,
            "max_abs_error_percent": max(abs(r["energy_error_percent"]) for r in rows)}


def _same_size(robot, i: int, candidates) -> int | None:
    """An axis among ``candidates`` with axis i's joint size (equal gear ratio and torque limits), or None."""
    a = robot.axes[i]
    for j in candidates:
        b = robot.axes[j]
        if j != i and (b.gear_ratio, b.max_gear_torque_Nm, b.max_motor_torque_Nm) == (
                a.gear_ratio, a.max_gear_torque_Nm, a.max_motor_torque_Nm):
            return j
    return None


def _fit_kt(log: RtdeLog, robot, doc, out: LogIdentification, tag: str) -> np.ndarray:
    """Motor torque constants [N·m/A] per axis (NaN where neither the log nor the file gives one)."""
    from ..energy.identify import fit_torque_constants

    names = [a.name for a in robot.axes]
    kt = np.array([a.torque_constant_Nm_per_A or np.nan for a in robot.axes])
    if log.target_moment is None or log.target_current is None or log.qd is None:
        out.kept.append("torque constants: the log has no target_moment/target_current columns")
        return kt
    qd = log.target_qd if log.target_qd is not None else log.qd
    out.torque_constants = fit_torque_constants(names, robot.gear_ratio, qd, log.target_moment, log.target_current,
                                                base_k_motor=kt)
    fits = out.torque_constants
    good = sorted((j for j, f in enumerate(fits) if f.identified), key=lambda j: fits[j].rel_se)
    for i, f in enumerate(fits):
        if f.identified:
            kt[i] = f.k_motor_Nm_per_A
            _set(doc["axes"][i], "torque_constant_Nm_per_A", round(kt[i], 6),
                 f"{tag} target_moment/target_current ({f.k_joint_Nm_per_A:.3f} N·m/A joint side, "
                 f"± {100 * f.rel_se:.1f} %)")
        elif (j := _same_size(robot, i, good)) is not None:
            kt[i] = fits[j].k_motor_Nm_per_A
            out.warnings.append(f"{f.axis} torque constant: {f.reason}; taken from {fits[j].axis} (same joint size)")
            _set(doc["axes"][i], "torque_constant_Nm_per_A", round(kt[i], 6),
                 f"{tag} not determined ({f.reason}): {fits[j].axis}'s, the same joint size")
        else:
            out.kept.append(f"{f.axis} torque constant: {f.reason}; kept the robot file's "
                            f"{robot.axes[i].torque_constant_Nm_per_A:g} N·m/A")
    return kt


def _fit_payload_into(log: RtdeLog, base: Path, doc, out: LogIdentification, tag: str) -> None:
    import tomlkit

    from ..robot import load_robot
    from ..robot.payload_id import fit_payload

    if log.target_moment is None or log.target_q is None or log.target_qd is None or log.target_qdd is None:
        out.kept.append("payload: the log has no target_q/qd/qdd and target_moment columns")
        return
    bare = load_robot(robot_file=base, payload_kg=0.0)
    fit = fit_payload(bare, log.target_q, log.target_qd, log.target_qdd, log.target_moment)
    out.payload = fit
    if not fit.identified:
        out.kept.append(f"payload: {fit.reason}; kept the robot file's")
        return
    out.warnings.extend(fit.notes)
    pl = doc.get("payload")
    if pl is None:
        doc["payload"] = pl = tomlkit.table()
    conf = (f"; the controller was configured with {log.payload_kg:g} kg at {list(log.payload_cog_m)} m"
            if log.payload_kg is not None and log.payload_cog_m is not None else "")
    _set(pl, "mass_kg", round(fit.mass_kg, 4), f"{tag} target_moment vs the bare arm, ± {fit.mass_se_kg:.3f} kg{conf}")
    _set(pl, "com_m", [round(x, 4) for x in fit.com_m], f"{tag} centre of mass in the TCP frame")


def _fit_friction_into(log: RtdeLog, robot, kt: np.ndarray, doc, out: LogIdentification, tag: str) -> None:
    if log.current is None:
        out.kept.append("friction: the log has no actual_current columns")
        return
    tr = rtde_trajectory(log)
    known = np.isfinite(kt) & (kt > 0)
    _friction_into(robot, tr.q, tr.qd, tr.qdd, log.current * np.where(known, kt, 0.0), known, doc, out, tag)


def _friction_into(robot, q, qd, qdd, tau, known, doc, out: LogIdentification, tag: str) -> None:
    """Fit friction per axis (:func:`~viaopt.robot.friction_id.fit_axis_friction`) into ``doc``."""
    from ..robot.friction_id import AxisFriction, fit_axis_friction

    fits = fit_axis_friction(robot, q, qd, qdd, tau)
    nan = float("nan")
    fits = [f if known[i] else AxisFriction(f.axis, nan, nan, nan, nan, 0, False, "no torque constant (neither "
                                                                                     "the log nor the robot file gives one)")
            for i, f in enumerate(fits)]
    good = sorted((j for j, f in enumerate(fits) if f.identified), key=lambda j: -fits[j].r2)
    out.friction = fits
    for i, f in enumerate(fits):
        ax = doc["axes"][i]
        if not f.identified:
            j = _same_size(robot, i, good)
            if j is None:
                out.kept.append(f"{f.axis} friction: {f.reason}; kept the robot file's")
                continue
            g = fits[j]
            out.warnings.append(f"{f.axis} friction: {f.reason}; taken from {g.axis} (same joint size)")
            why = f"{tag} not determined ({f.reason}): {g.axis}'s, the same joint size"
            if "friction" in ax:
                del ax["friction"]
            _set(ax, "coulomb_Nm", round(g.coulomb_Nm, 8), why)
            _set(ax, "viscous_Nms", round(g.viscous_Nms, 10), why)
            continue
        if f.warning:
            out.warnings.append(f"{f.axis} friction: {f.warning}")
        if "friction" in ax:
            del ax["friction"]
        note = (f"{tag} R² {f.r2:.2f}, {f.samples} samples up to {f.max_speed_rad_s:.2f} rad/s"
                + (" (see warnings)" if f.warning else ""))
        _set(ax, "coulomb_Nm", round(f.coulomb_Nm, 8), note)
        _set(ax, "viscous_Nms", round(f.viscous_Nms, 10), note)


def _fit_power_into(log: RtdeLog, robot, doc, out: LogIdentification, tag: str) -> None:
    from ..energy.evaluate import sample_dynamics
    from ..energy.identify import fit_arm_power

    tr = rtde_trajectory(log)
    smp = sample_dynamics(robot, tr, times=tr.t)
    kt = np.array([a.torque_constant_Nm_per_A for a in robot.axes])
    R = R0 = np.array([a.winding_resistance_ohm for a in robot.axes])
    if not np.all(kt > 0):
        out.kept.append("copper losses: a torque constant is missing; constant arm power fitted without them")
        R, kt = np.zeros_like(R), np.ones_like(kt)
    elif not np.any(R > 0):
        R = np.ones_like(R)  # no starting resistances: fit one common resistance [Ω]
    p_mech = np.sum(smp.tau * smp.omega, axis=1)
    p_cu = np.sum(R * (smp.tau / kt) ** 2, axis=1)
    e0 = robot.energy
    base_scale = 1.0 if e0.copper_losses and np.any(R0 > 0) else 0.0
    fit = fit_arm_power(log.power, p_mech, p_cu, _standstill(tr.qd), base_P_const_W=e0.P_l_DC_W + e0.P_brk_W,
                        base_scale=base_scale)
    out.power_fit = fit
    if fit.warning:
        out.warnings.append(f"arm power fit: {fit.warning}")
    scale_fitted = "resistance_scale" in fit.identified
    if not scale_fitted:
        why = dict(fit.not_identified).get("resistance_scale", "")
        out.kept.append(f"copper losses (winding resistances) {why}; kept the robot file's "
                        + ("resistances" if base_scale else "(none: the constant arm power absorbs their mean)"))
    en = doc["energy"]
    p_brk = robot.energy.P_brk_W
    if fit.P_const_W < p_brk:
        out.warnings.append(f"constant arm power {fit.P_const_W:.1f} W is below the robot file's P_brk_W = {p_brk:g} "
                            "W: P_brk_W set to 0")
        p_brk = 0.0
    _set(en, "side", "arm", f"{tag} a UR RTDE log measures the 48 V arm input, not the control box")
    _set(en, "P_l_grid_W", 0.0, f"{tag} arm side: the control box's own draw is not in the log")
    _set(en, "P_l_DC_W", round(max(fit.P_const_W - p_brk, 0.0), 3),
         f"{tag} constant arm power {fit.P_const_W:.2f} W minus P_brk_W (fit RMS {fit.rms_W:.2f} W, condition "
         f"{fit.condition:.3g}; arm power {fit.power_range_W[0]:.1f}–{fit.power_range_W[1]:.1f} W, joint speeds "
         f"up to {_speed_text(out)})")
    old = en["P_brk_W"].trivia.comment.lstrip("# ") if "P_brk_W" in en else ""
    _set(en, "P_brk_W", round(p_brk, 3), f"kept{' (' + old + ')' if old else ''}: not determined by a log with the "
                                         "brakes released throughout")
    out.kept.append("P_brk_W: brakes released throughout the log; only P_l_DC_W + P_brk_W is determined")
    _set(en, "recuperation_efficiency", 1.0, f"{tag} arm side: generated power returns to the control box's bus")
    if scale_fitted and not fit.resistance_scale > 0 and e0.copper_losses:
        _set(en, "copper_losses", False, f"{tag} the copper-loss scale fitted on its bound 0")
    if np.all(kt > 0) and fit.resistance_scale > 0 and scale_fitted:
        _set(en, "copper_losses", True, f"{tag} I²R of the motors, fitted")
        for i, ax in enumerate(doc["axes"]):
            _set(ax, "winding_resistance_ohm", round(float(R[i] * fit.resistance_scale), 5),
                 f"{tag} one scale on the robot file's resistances ({fit.resistance_scale:.3g}x; per-axis split "
                 "not determined by one log)")
    out.kept.append("rotor inertias: not separable from the link inertias in one short log")


def write_identified(ident: LogIdentification, target: Path, base_file: Path | str) -> bytes:
    """The fitted drive file's bytes for ``target``: a header naming the log, the URDF path made
    relative to ``target``'s folder (a new file may sit anywhere)."""
    import datetime
    import os

    import tomlkit

    doc = ident.doc
    base = Path(base_file)
    urdf = doc.get("robot", {}).get("urdf")
    if isinstance(urdf, str) and ":" not in urdf and not Path(urdf).is_absolute():
        doc["robot"]["urdf"] = os.path.relpath((base.parent / urdf).resolve(), Path(target).resolve().parent)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    head = (f"# Fitted by `viaopt identify` on {stamp} from {Path(ident.source).name} ({ident.side} side), "
            f"starting from {base.name}.\n# Values marked [FIT ...] come from that log; everything else is the "
            "base file's.\n")
    for k in ident.kept:
        head += f"#   not determined by the log: {k}\n"
    if ident.coverage:
        head += ("# Fitted on joint speeds |qd| up to " + _speed_text(ident) + "; `viaopt validate` on held-out "
                 "logs says which of them leave this range (the fit extrapolates there).\n")
        cov = {a["axis"]: a["speed_range_rad_s"][1] for a in ident.coverage["axes"]}
        head += f"# {COVERAGE_TAG} {json.dumps({'log': Path(ident.source).name, 'max_speed_rad_s': cov})}\n"
    return (head + "\n" + tomlkit.dumps(doc)).encode()


#: the machine-readable header line of a fitted file: the fitting log's top joint speeds [rad/s]
COVERAGE_TAG = "viaopt-identify-coverage:"
#: a held-out log is covered when no joint is faster than COVERAGE_SLACK × the fitting log's top speed
#: plus COVERAGE_ABS_SLACK_RAD_S (a joint that stays below about 1 deg/s in both logs is at rest for
#: the energy, whatever its noise) [-, rad/s]
COVERAGE_SLACK = 1.05
COVERAGE_ABS_SLACK_RAD_S = 0.02


def fitted_coverage(robot) -> dict | None:
    """The fitting log's coverage recorded in a fitted robot file's header (``{log, max_speed_rad_s:
    {axis: rad/s}}``), or None for a file not written by ``viaopt identify``."""
    src = getattr(robot, "source", None)
    try:
        text = Path(src).read_text(encoding="utf-8") if src else ""
    except (OSError, TypeError, ValueError):
        return None
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        if COVERAGE_TAG in line:
            try:
                return json.loads(line.split(COVERAGE_TAG, 1)[1])
            except ValueError:
                return None
    return None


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
