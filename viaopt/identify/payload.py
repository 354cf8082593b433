"""Payload identification from the controller's model torques (a UR RTDE log's ``target_moment``).

The torques a controller computes for its own set points include the payload it was told about.
The gear torque is linear in the inertial parameters of the link that carries the TCP (Atkeson et
al. 1986; Pinocchio's ``computeJointTorqueRegressor``), so the difference between the controller's
torques and the model of the bare arm, ``Δτ = Y(q, q̇, q̈) π``, is fitted by least squares for the
payload's mass ``m ≥ 0`` and first moment ``m c`` (bounded and guarded:
:func:`viaopt.identify.lsq.bounded_lsq`); the payload is taken as a point mass, whose
rotational inertia about the link origin, ``m (|c|² 1 − c cᵀ)``, is moved to the known side and the
fit repeated until ``c`` settles (an own rotational inertia of a small payload is below the noise
of a short log and is not fitted).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot import dynamics as dyn
from ..robot.model import Robot
from .lsq import bounded_lsq

#: a payload lighter than this, or one whose mass has a larger relative standard error, is "none" [kg, -]
MIN_MASS_KG = 0.05
MAX_MASS_REL_SE = 0.2
#: a centre-of-mass component with a larger standard error is not determined by the log [m]
MAX_COM_SE_M = 0.03


@dataclass(frozen=True)
class PayloadFit:
    """Identified payload: ``mass_kg`` [kg], ``com_m`` [m, in the TCP frame], the standard error of
    the mass [kg], R² of the torque difference explained [-], RMS residual [N·m], samples;
    ``identified`` False with the ``reason`` when the log shows no payload (then mass 0).
    ``com_se_m`` [m] are the standard errors of the centre of mass in the link frame; a component
    above :data:`MAX_COM_SE_M` is not determined by the log and set to 0 (``notes`` says which).
    """

    mass_kg: float
    com_m: tuple[float, float, float]
    mass_se_kg: float
    r2: float
    rms_Nm: float
    samples: int
    identified: bool
    reason: str | None = None
    com_se_m: tuple[float, float, float] = (float("nan"),) * 3
    notes: tuple[str, ...] = ()


def payload_regressor(robot: Robot, q, qd, qdd) -> np.ndarray:
    """Regressor of the gear torques on the 10 inertial parameters (Pinocchio's order ``m, m c,
    I_xx, I_xy, I_yy, I_xz, I_yz, I_zz`` about the link origin) of a load on the TCP's link, in that
    link's joint frame: shape (N·n, 10)."""
    import pinocchio as pin

    q, qd, qdd = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd))
    sign = robot.axis_sign
    joint = robot.model.frames[robot.tcp_frame_id].parentJoint
    cols = slice(10 * (joint - 1), 10 * joint)
    data = robot.model.createData()
    rows = []
    for k in range(q.shape[0]):
        Y = pin.computeJointTorqueRegressor(robot.model, data, robot.to_urdf(q[k]), qd[k] * sign, qdd[k] * sign)
        rows.append(np.asarray(Y)[:, cols] * sign[:, None])
    return np.vstack(rows)


def fit_payload(bare: Robot, q, qd, qdd, tau_controller) -> PayloadFit:
    """Fit a payload to the controller's model torques.

    Parameters
    ----------
    bare : Robot
        The arm without payload (``load_robot(..., payload_kg=0)``).
    q, qd, qdd : (N, n)
        The controller's set points [rad, rad/s, rad/s²] (``target_q/qd/qdd``).
    tau_controller : (N, n)
        The controller's model torques [N·m, joint side] (``target_moment``).
    """
    import pinocchio as pin

    tau = np.asarray(tau_controller, float)
    dtau = (tau - dyn.gear_torques(bare, q, qd, qdd)).reshape(-1)
    Y10 = payload_regressor(bare, q, qd, qdd)
    ok = np.all(np.isfinite(Y10), axis=1) & np.isfinite(dtau)
    Y10, dtau = Y10[ok], dtau[ok]
    Y, Yi = Y10[:, :4], Y10[:, 4:]
    rot = np.zeros(6)  # the point mass's rotational inertia about the link origin
    names = ("m", "m c_x", "m c_y", "m c_z")
    for _ in range(20):  # mass ≥ 0; a first moment the log does not determine is held at 0 (no payload)
        fit = bounded_lsq(Y, dtau - Yi @ rot, names, [0.0, -np.inf, -np.inf, -np.inf], [np.inf] * 4, np.zeros(4))
        coef = fit.value
        m0 = coef[0]
        if not m0 > 0:
            break
        new = pin.Inertia(m0, np.asarray(coef[1:4]) / m0, np.zeros((3, 3))).toDynamicParameters()[4:]
        if np.allclose(new, rot, rtol=1e-9, atol=1e-12):
            break
        rot = new
    r = dtau - Y @ coef - Yi @ rot
    dof = max(dtau.size - 4, 1)
    cov = float(r @ r) / dof * np.linalg.pinv(Y.T @ Y)
    se = float(np.sqrt(max(cov[0, 0], 0.0)))
    ss_tot = float(dtau @ dtau) or 1e-300
    r2 = 1.0 - float(r @ r) / ss_tot
    rms = float(np.sqrt(np.mean(r * r)))
    m = float(coef[0])
    n = int(np.asarray(q).shape[0])
    if not fit.identified[0]:
        return PayloadFit(0.0, (0.0, 0.0, 0.0), se, r2, rms, n, False, f"mass {dict(fit.not_identified)['m']}")
    if m < MIN_MASS_KG or se > MAX_MASS_REL_SE * m:
        why = (f"fitted mass {m:.3g} ± {se:.2g} kg: below {MIN_MASS_KG} kg or not determined "
               f"(relative error > {100 * MAX_MASS_REL_SE:.0f} %)")
        return PayloadFit(0.0, (0.0, 0.0, 0.0), se, r2, rms, n, False, why)
    c_joint = np.asarray(coef[1:4]) / m
    c_se = np.sqrt(np.maximum(np.diag(cov)[1:4], 0.0)) / m
    notes = [f"centre of mass: {n} {why}; set to 0" for n, why in fit.not_identified]
    for k, axis in enumerate("xyz"):
        if not fit.identified[k + 1]:
            c_joint[k] = 0.0
        elif c_se[k] > MAX_COM_SE_M:
            notes.append(f"centre of mass {axis} (link frame) not determined by the log: {c_joint[k]:+.3f} ± "
                         f"{c_se[k]:.3f} m (> {MAX_COM_SE_M} m); set to 0")
            c_joint[k] = 0.0
    frame = bare.model.frames[bare.tcp_frame_id]
    c_tcp = frame.placement.actInv(pin.SE3(np.eye(3), c_joint)).translation  # joint frame → TCP frame
    return PayloadFit(m, tuple(float(x) for x in c_tcp), se, r2, rms, n, True, None,
                      tuple(float(x) for x in c_se), tuple(notes))
