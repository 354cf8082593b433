"""One log → a fitted robot file (``viaopt identify``).

From ONE log, what it determines, starting from a base drive file: a UR RTDE log (arm side) gives
the torque constants, the payload, friction per axis and the constant arm power with the copper
losses, in that order (each fit's values go into the next); a power CSV (grid side) the three
constant powers; a trace CSV friction only.  The fitted drive file keeps the base file's comments,
each fitted value with its ``[FIT log]`` provenance, and a header naming what the log did not
determine.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..energy.evaluate import sample_dynamics
from ..errors import InputError
from ..fileio import read_csv_table
from ..planning.external import SampledTrajectory
from ..robot import load_robot
from ..robot.model import robot_from_dict
from .coverage import coverage_header, log_coverage, standstill, top_speeds_text
from .energy import IdentifyResult, detect_phases, fit_arm_power, fit_torque_constants, identify_powers
from .friction import IDENTIFY_KEYS, FrictionFit, fit_friction
from .logs import RtdeLog, is_rtde, load_friction_data, read_power_csv, read_rtde, rtde_trajectory
from .payload import fit_payload


def identify_power_csv(power: Path) -> IdentifyResult:
    """The grid-side energy constants [W] from one power CSV (``t`` [s], ``p_grid`` [W], optional
    ``phase``; IDLE, HOLD and MOTION phases detected when absent)."""
    t, p, ph = read_power_csv(power)
    if ph is None:
        ph = detect_phases(t, p)
    return identify_powers(p, ph)


@dataclass
class LogIdentification:
    """What one log determined (``viaopt identify --json``).

    ``side`` "arm" (a UR RTDE log: the 48 V arm input) or "grid" (a power CSV: the controller's
    grid input); ``powers`` the six powers of docs/json.md [W]; ``torque_constants``, ``payload``,
    ``friction`` and ``power_fit`` the fit records (None when the log has no such data); ``kept``
    the quantities the log does not determine (kept from the robot file, with the reason);
    ``warnings`` every doubtful fit; ``coverage`` the joint speeds [rad/s] and torques [N·m] the
    log covers (:func:`~viaopt.identify.coverage.log_coverage`; None for a power CSV); ``doc`` the
    fitted drive file (tomlkit) and ``robot`` built from it.
    """

    source: str
    side: str
    powers: IdentifyResult
    torque_constants: list | None = None
    payload: object | None = None
    friction: list[FrictionFit] | None = None
    power_fit: object | None = None
    kept: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    coverage: dict | None = None
    doc: object | None = field(default=None, repr=False)
    robot: object | None = field(default=None, repr=False)

    def as_dict(self) -> dict:
        """The ``viaopt identify --json`` object (docs/json.md)."""
        d = {**self.powers.as_dict(), "side": self.side, "log": self.source}
        tc, fr = self.torque_constants, self.friction
        d["torque_constants"] = [asdict(x) for x in tc] if tc is not None else None
        d["friction"] = [x.as_dict(IDENTIFY_KEYS) for x in fr] if fr is not None else None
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
    """The robot of a drive file's tomlkit document ``doc``, its relative paths from ``base``."""
    return robot_from_dict(doc.unwrap(), base)


def identify_log(path: Path, base_file: Path | str) -> LogIdentification:
    """Identify from ONE log what it determines, starting from the drive file ``base_file``.

    A UR RTDE log (arm side): torque constants (``target_moment``/``target_current``), the payload
    (``target_moment`` vs the bare arm), friction per axis (``actual_current``), then the constant
    arm power and the copper-loss resistances (``actual_robot_voltage × actual_robot_current``).
    A power CSV (grid side): ``P_l,grid``, ``P_l,DC``, ``P_brk`` [W].  A trace CSV: friction only.
    The returned :attr:`LogIdentification.doc` is the base file with the fitted values and their
    provenance comments (write it with :func:`write_identified`).

    Parameters
    ----------
    path : Path
        The log (RTDE log, power CSV or trace CSV; plain or gzip-compressed).
    base_file : path-like
        The drive file (TOML) the fit starts from; it is not modified.

    Raises
    ------
    InputError
        For a file of no known kind, an unreadable base file, or bad data in the log.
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
        res = identify_power_csv(path)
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
    """The payload [kg, m] from ``target_moment`` vs the bare arm into ``doc``."""
    import tomlkit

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
    """Friction from ``actual_current`` × the torque constants ``kt`` [N·m/A] into ``doc``."""
    if log.current is None:
        out.kept.append("friction: the log has no actual_current columns")
        return
    tr = rtde_trajectory(log)
    known = np.isfinite(kt) & (kt > 0)
    _friction_into(robot, tr.q, tr.qd, tr.qdd, log.current * np.where(known, kt, 0.0), known, doc, out, tag)


def _friction_into(robot, q, qd, qdd, tau, known, doc, out: LogIdentification, tag: str) -> None:
    """Fit friction per axis (:func:`~viaopt.identify.friction.fit_friction`, guarded) into ``doc``;
    an axis not ``known`` (no torque constant) is not identified."""
    fits = fit_friction(robot, q, qd, qdd, tau)
    nan = float("nan")
    fits = [f if known[i] else FrictionFit(f.axis, nan, nan, nan, nan, 0, False, "no torque constant (neither the "
                                                                                   "log nor the robot file gives one)")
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
    """The constant arm power and the copper-loss scale from the measured arm power into ``doc``."""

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
    fit = fit_arm_power(log.power, p_mech, p_cu, standstill(tr.qd), base_P_const_W=e0.P_l_DC_W + e0.P_brk_W,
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
         f"up to {top_speeds_text(out.coverage)})")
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
        head += coverage_header(ident.source, ident.coverage)
    return (head + "\n" + tomlkit.dumps(doc)).encode()
