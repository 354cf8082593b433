"""Reading measurements: UR RTDE logs, power CSVs, and the recordings friction is fitted to.

Every reader refuses bad input where it is read, naming ``file:line`` (:class:`~viaopt.errors.InputError`);
a log may be gzip-compressed (:func:`viaopt.fileio.read_text_file`).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..fileio import read_csv_table, read_text_file
from ..planning.external import SampledTrajectory, differentiate, read_trace

# Universal Robots RTDE logs (the CSV that UR's ``record.py`` writes): detected by the header
# (``timestamp`` and ``actual_q_0`` … present), space- or comma-separated, LF/CRLF/CR line ends.
# Columns used when present: ``timestamp`` [s], ``actual_q_i`` [rad], ``actual_qd_i`` [rad/s],
# ``actual_current_i`` [A], ``target_moment_i`` [N·m, the controller's model torque],
# ``joint_temperatures_i`` [°C], ``actual_robot_voltage`` [V], ``actual_robot_current`` [A],
# ``target_q/qd/qdd_i`` and ``target_current_i`` [A] (the controller's set points), ``payload`` [kg] and
# ``payload_cog_0..2`` [m] (the payload configured on the controller; its first sample).
# Arm power = voltage × current [W].


@dataclass(frozen=True)
class RtdeLog:
    """An RTDE recording; arrays (N,) or (N, n); optional columns are None when absent."""

    path: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None
    current: np.ndarray | None
    target_moment: np.ndarray | None
    temperature: np.ndarray | None
    voltage: np.ndarray | None
    robot_current: np.ndarray | None
    target_q: np.ndarray | None = None
    target_qd: np.ndarray | None = None
    target_qdd: np.ndarray | None = None
    target_current: np.ndarray | None = None
    payload_kg: float | None = None
    payload_cog_m: tuple[float, float, float] | None = None

    @property
    def power(self) -> np.ndarray:
        """Arm power ``actual_robot_voltage × actual_robot_current`` [W]."""
        if self.voltage is None or self.robot_current is None:
            raise InputError(f"{self.path}: no actual_robot_voltage/actual_robot_current columns for the arm power")
        return self.voltage * self.robot_current


def is_rtde(path: str | Path) -> bool:
    """Whether a file looks like an RTDE log (its header has ``timestamp`` and ``actual_q_0``); False
    for a file that cannot be read as text."""
    try:
        head = read_text_file(Path(path)).split("\n", 1)[0]
    except InputError:
        return False
    cols = head.replace(",", " ").split()
    return "timestamp" in cols and "actual_q_0" in cols


def read_rtde(path: str | Path, n_axes: int = 6) -> RtdeLog:
    """Read an RTDE CSV (space- or comma-separated, plain or gzip-compressed).

    Parameters
    ----------
    path : path-like
        The log.
    n_axes : int
        Axes to read (``actual_q_0`` … ``actual_q_{n-1}`` and the other per-joint blocks).

    Returns
    -------
    RtdeLog
        Times [s], joint data [rad, rad/s, A, N·m, °C], arm voltage [V] and current [A]; a block
        whose columns are not all present is None.

    Raises
    ------
    InputError
        Naming ``file:line`` for a missing header column, a non-number, or timestamps that do
        not increase.
    """
    p = Path(path)
    text = read_text_file(p)
    first = text.split("\n", 1)[0]
    delim = "," if first.count(",") >= first.count(" ") else " "
    rows = list(csv.reader(io.StringIO(text), delimiter=delim, skipinitialspace=True))
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"{p}: empty file")
    header = [h.strip() for h in rows[0]]
    idx = {h: i for i, h in enumerate(header)}
    if "timestamp" not in idx or "actual_q_0" not in idx:
        raise InputError(f"{p}:1: not an RTDE log (needs timestamp and actual_q_0 … columns)")

    def col(name):
        i = idx[name]
        out = np.empty(len(rows) - 1)
        for k, r in enumerate(rows[1:], start=2):
            try:
                out[k - 2] = float(r[i])
            except (ValueError, IndexError):
                raise InputError(f"{p}:{k}: column {name!r}: expected a number") from None
        return out

    def block(prefix):
        names = [f"{prefix}_{i}" for i in range(n_axes)]
        if not all(n in idx for n in names):
            return None
        return np.column_stack([col(n) for n in names])

    t = col("timestamp")
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise InputError(f"{p}: timestamps must increase")
    return RtdeLog(path=str(p), t=t, q=block("actual_q"), qd=block("actual_qd"), current=block("actual_current"),
                   target_moment=block("target_moment"), temperature=block("joint_temperatures"),
                   voltage=col("actual_robot_voltage") if "actual_robot_voltage" in idx else None,
                   robot_current=col("actual_robot_current") if "actual_robot_current" in idx else None,
                   target_q=block("target_q"), target_qd=block("target_qd"), target_qdd=block("target_qdd"),
                   target_current=block("target_current"),
                   payload_kg=float(col("payload")[0]) if "payload" in idx else None,
                   payload_cog_m=tuple(float(col(f"payload_cog_{i}")[0]) for i in range(3))
                   if all(f"payload_cog_{i}" in idx for i in range(3)) else None)


def read_power_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read a power CSV: ``(t [s], p_grid [W], phase or None)`` from its columns ``t``, ``p_grid`` and
    the optional ``phase`` (IDLE/HOLD/MOTION); errors name ``file:line``."""
    tab = read_csv_table(path)
    t, pg = tab.column("t"), tab.column("p_grid")
    return t, pg, (np.array(tab.text("phase")) if tab.has("phase") else None)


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
    """A recorded trajectory (trace CSV or RTDE log, ``n_axes`` joints; time from 0 [s]) and the clock
    value of its first sample [s]."""
    if is_rtde(path):
        log = read_rtde(path, n_axes)
        return rtde_trajectory(log), float(log.t[0])
    return read_trace(path, n_axes), 0.0


def load_power(path: Path, n_axes: int, t0: float):
    """(t [s] on the trajectory's clock, power [W], phase or None) of a power CSV or an RTDE log;
    ``t0`` [s] is the trajectory's first clock value (:func:`load_trajectory`)."""
    if is_rtde(path):
        log = read_rtde(path, n_axes)
        return log.t - t0, log.power, None
    return read_power_csv(path)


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
