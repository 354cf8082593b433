"""A synthetic UR5 (CB-series) RTDE log with the properties of the real logs of issue #23.

servoJ record/replay motions: smooth point-to-point moves (minimum-jerk profiles) with every joint
speed |q̇| ≤ 1 rad/s, separated by rests that take 17–32 % of the time, recorded at 125 Hz with the
full CB-series recipe (``target_q/qd/qdd``, ``target_current``, ``target_moment``, ``actual_q/qd``,
``actual_current``, ``joint_temperatures``, ``actual_main_voltage``, ``actual_robot_voltage``,
``actual_robot_current``, ``robot_mode``, …).  The shoulder and elbow (J2, J3) move only a little,
so the static holding currents dominate the copper losses: the copper-loss regressor ``Σ I²`` is
nearly constant, nearly collinear with the constant arm power, and the true per-axis resistances
differ from one common scale (the wrist motors' windings are of higher resistance), and the drives
lose ``V · Σ |I|`` more, which the model does not have: the motion-dependent part of the measured
power is larger than ``s Σ R I²`` can explain at the holding currents' scale.  That is what made
the unguarded fit return a large copper-loss scale and a negative ``P_l_DC_W``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import tomlkit

from viaopt.robot import dynamics as dyn
from viaopt.robot.model import robot_from_dict

ROOT = Path(__file__).resolve().parents[1]
UR5 = ROOT / "examples" / "robots" / "ur5.toml"
FS = 125.0  # Hz, the RTDE rate of the CB series
K_JOINT = np.array([13.2, 13.4, 12.9, 9.3, 9.1, 9.2])           # N·m/A joint side (ur5.toml: none)
COULOMB = np.array([0.055, 0.060, 0.045, 0.010, 0.011, 0.009])   # N·m motor side (ur5.toml 0.074 / 0.014)
VISCOUS = np.array([9e-5, 1.0e-4, 7e-5, 1.5e-5, 1.4e-5, 1.2e-5])  # N·m·s/rad motor side
R_OHM = np.array([0.30, 0.30, 0.35, 3.0, 3.0, 3.0])               # Ω per motor (ur5.toml: none)
P_CONST = 38.0                                                     # W arm electronics + brakes
PAYLOAD_KG, PAYLOAD_COM = 2.5, (0.0, 0.0, 0.05)                    # kg, m in the TCP frame
#: the amplitude of each joint's moves [rad]: J2/J3 nearly still, J1 and the wrists far
AMPLITUDE = np.array([0.15, 0.0, 0.0, 0.0, 0.0, 1.8])
Q0 = np.array([0.0, -0.6, 0.6, -1.57, -1.57, 0.0])  # rad: upper arm tilted out, the shoulder loaded
#: the drives' conduction losses, ``V · Σ |I|``, which the model (``Σ R I²``) does not have [V]
V_CONDUCTION = 1.2


def true_robot():
    """The UR5 that 'recorded' the logs: ``ur5.toml`` with other friction, torque constants,
    resistances, constant power and a payload."""
    doc = tomlkit.parse(UR5.read_text())
    doc["payload"]["mass_kg"] = PAYLOAD_KG
    doc["payload"]["com_m"] = list(PAYLOAD_COM)
    doc["energy"]["P_l_DC_W"] = P_CONST - doc["energy"]["P_brk_W"]
    doc["energy"]["copper_losses"] = True
    for i, ax in enumerate(doc["axes"]):
        ax["torque_constant_Nm_per_A"] = float(K_JOINT[i] / ax["gear_ratio"])
        ax["winding_resistance_ohm"] = float(R_OHM[i])
        ax["coulomb_Nm"], ax["viscous_Nms"] = float(COULOMB[i]), float(VISCOUS[i])
    return robot_from_dict(doc.unwrap(), UR5)


def servoj_motion(seed: int, moves: int = 8, rest_fraction: float = 0.25, speed_scale: float = 1.0):
    """Rest, move, rest, move …: (t [s], q [rad], qd [rad/s], qdd [rad/s²]) at :data:`FS`.

    Each move goes to a random target within :data:`AMPLITUDE` of :data:`Q0` on a minimum-jerk
    profile whose duration puts the fastest joint at ``speed_scale`` × 0.95 rad/s (≤ 1 rad/s); the
    rests between the moves take ``rest_fraction`` of the total time."""
    rng = np.random.default_rng(seed)
    segs_q, segs_qd, segs_qdd = [], [], []
    q = Q0.copy()
    durations = []
    targets = []
    for _ in range(moves):
        target = Q0 + AMPLITUDE * rng.uniform(-1, 1, 6)
        d = np.abs(target - q).max()
        durations.append(max(1.875 * d / (0.95 * speed_scale), 0.3))  # min-jerk peak speed 1.875 Δq / T
        targets.append(target)
        q = target
    rest_total = rest_fraction / (1 - rest_fraction) * sum(durations)
    rests = rest_total * rng.dirichlet(np.ones(moves + 1))
    q = Q0.copy()
    for k in range(moves + 1):
        n = int(round(rests[k] * FS))
        segs_q.append(np.repeat(q[None], n, 0))
        segs_qd.append(np.zeros((n, 6)))
        segs_qdd.append(np.zeros((n, 6)))
        if k == moves:
            break
        T, target = durations[k], targets[k]
        s = np.arange(int(round(T * FS))) / FS / T
        dq = target - q
        pos = 10 * s**3 - 15 * s**4 + 6 * s**5
        vel = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
        acc = (60 * s - 180 * s**2 + 120 * s**3) / T**2
        segs_q.append(q + pos[:, None] * dq)
        segs_qd.append(vel[:, None] * dq)
        segs_qdd.append(acc[:, None] * dq)
        q = target
    q, qd, qdd = (np.vstack(x) for x in (segs_q, segs_qd, segs_qdd))
    return np.arange(q.shape[0]) / FS, q, qd, qdd


def write_ur5_log(path: Path, seed: int, moves: int = 8, rest_fraction: float = 0.25, speed_scale: float = 1.0,
                  robot=None) -> dict:
    """Write a CB-series RTDE log (space-separated, as UR's ``record.py`` writes) of the true robot.

    Noise: arm power 1.5 W, motor currents 10 mA, current set points 3 mA; the controller's model
    torques are exact (computed).  Returns ``{energy_J, rest_fraction, max_speed_rad_s}``.
    """
    robot = robot or true_robot()
    rng = np.random.default_rng(1000 + seed)
    t, q, qd, qdd = servoj_motion(seed, moves, rest_fraction, speed_scale)
    gear = dyn.gear_torques(robot, q, qd, qdd)
    st = dyn.motor_state_from_gear(robot, gear, qd, qdd)
    kt = K_JOINT / robot.gear_ratio
    cur = st.tau / kt
    power = (P_CONST + np.sum(st.tau * st.omega, axis=1) + np.sum(R_OHM * cur**2, axis=1)
             + V_CONDUCTION * np.sum(np.abs(cur), axis=1))
    ff = 0.15 * np.tanh(robot.gear_ratio * qd / 0.5) + 0.25 * qd  # the controller's friction feed-forward [A]
    n = t.size
    cols = {"timestamp": 5000.0 + t}
    for name, arr in (("target_q", q), ("target_qd", qd), ("target_qdd", qdd)):
        cols |= {f"{name}_{i}": arr[:, i] for i in range(6)}
    cols |= {f"target_current_{i}": gear[:, i] / K_JOINT[i] + ff[:, i] + rng.normal(0, 0.003, n) for i in range(6)}
    cols |= {f"target_moment_{i}": gear[:, i] for i in range(6)}
    cols |= {f"actual_q_{i}": q[:, i] + rng.normal(0, 2e-5, n) for i in range(6)}
    cols |= {f"actual_qd_{i}": qd[:, i] + rng.normal(0, 2e-5, n) for i in range(6)}
    cols |= {f"actual_current_{i}": cur[:, i] + rng.normal(0, 0.01, n) for i in range(6)}
    cols |= {f"joint_control_output_{i}": cur[:, i] for i in range(6)}
    cols |= {f"actual_TCP_pose_{i}": np.zeros(n) for i in range(6)}
    cols |= {f"joint_temperatures_{i}": np.full(n, 31.0 + i) for i in range(6)}
    cols |= {"actual_execution_time": np.full(n, 0.8), "robot_mode": np.full(n, 7.0), "safety_mode": np.ones(n),
             "actual_main_voltage": np.full(n, 48.3), "actual_robot_voltage": np.full(n, 47.9),
             "actual_robot_current": (power + rng.normal(0, 1.5, n)) / 47.9}
    names = list(cols)
    rows = np.column_stack([cols[k] for k in names])
    path.write_text(" ".join(names) + "\n" + "\n".join(" ".join(f"{x:.9g}" for x in r) for r in rows) + "\n")
    return {"energy_J": float(np.trapezoid(power, t)), "rest_fraction": float(np.mean(np.all(qd == 0, axis=1))),
            "max_speed_rad_s": float(np.abs(qd).max())}
