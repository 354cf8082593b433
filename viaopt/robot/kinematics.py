"""Forward and inverse kinematics of 6R arms with a spherical wrist, with KUKA's Status and Turn.

Pure functions over the immutable :class:`~viaopt.robot.model.Robot`.  Forward kinematics is
Pinocchio's on the robot's own URDF.  The inverse is closed form (product of exponentials with
Paden–Kahan subproblems) on the geometry that :func:`spherical_wrist_geometry` reads off the URDF's
joint placements at the zero position of the axes, followed by a Newton refinement on Pinocchio's
forward kinematics to 1e-12 (m and rad).

Frames (``docs/kinematics.md``): ``pose`` is the TCP in the BASE frame, ``tool`` the TCP in the
flange frame (KUKA ``$TOOL``), ``base`` the BASE in the robot root frame (KUKA ``$BASE`` with
``$WORLD = $ROBROOT``).  The flange is the robot's ``tcp_frame`` (``flange`` of the kroshu
descriptions: X out of the flange face, as KUKA's FLANGE system).  So::

    flange_in_root = base · pose · tool⁻¹        pose = base⁻¹ · flange_in_root · tool

Status ``S`` (KUKA, see ``docs/kinematics.md`` for the sources and edge conventions)::

    bit 0 = 1  wrist point behind axis 1: x < 0 in the A1 coordinate system (overhead area)
    bit 1 = 1  A3 ≥ φ: wrist point in front of the line through A2 and A3 (φ from the geometry)
    bit 2 = 1  A5 < 0

Turn ``T``: bit i = 1 when axis i+1 is < 0.

Functions
---------
forward_kinematics(robot, q, tool=None, base=None) : (4, 4) TCP pose in BASE [m]
status_turn(robot, q) : (S, T)
inverse_kinematics(robot, pose, status=None, turn=None, tool=None, base=None, q_near=None) : (6,) [rad]
inverse_kinematics_all(robot, pose, tool=None, base=None) : every solution inside the joint limits
spherical_wrist_geometry(robot) : :class:`WristGeometry`, or :class:`KinematicsError`
"""

from __future__ import annotations

import itertools
import math
import weakref
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..frames import inverse, kuka_from_frame
from .model import Robot

TWO_PI = 2.0 * math.pi
# geometry checks on the URDF: directions [-] and distances [m]; the URDF's rounded rpy values
# (1.5707963267948963) deviate by ~1e-16, real non-spherical wrists (UR) by centimetres
_DIR_TOL = 1e-7
_DIST_TOL = 1e-6
# |sin| below which a subproblem is singular (its angle free) and KUKA's rule fixes it
_SING_TOL = 1e-9
# Newton refinement: stop at this pose error (m and rad), accept at most _NEWTON_ACCEPT
_NEWTON_TOL = 1e-13
_NEWTON_ACCEPT = 1e-12
_SINGULAR_ACCEPT = 1e-8
# an axis angle this close to 0 [rad] matches either sign of its Turn bit (the sign of a rounded zero)
_ZERO_TOL = 1e-9
# joint limits: a solution this close outside a limit [rad] counts as inside (and is clipped onto it).
# A .dat stores a pose as REALs (7 significant digits: 0.1 µm … 0.1 mm, 1e-5 deg), so a point taught
# at a software limit comes back from the IK up to ~1e-6 rad outside it; 1e-5 rad (0.0006 deg)
# covers that and is far below anything a limit switch resolves.
_LIMIT_TOL = 1e-5


class KinematicsError(InputError):
    """A pose has no inverse kinematics solution (unreachable, or none with the requested Status and
    Turn inside the joint limits), or the arm is not a 6R arm with a spherical wrist.  The message
    names the pose (mm, deg) and why; the KRL reader adds ``file:line``."""


@dataclass(frozen=True, eq=False)
class WristGeometry:
    """Closed-form parameters of a 6R arm with a spherical wrist, read off its URDF.

    All vectors are in the robot root frame (``$ROBROOT``) at the zero position of the axes
    (``q = 0`` in the robot's axis convention, KUKA A1..A6).

    Attributes
    ----------
    points : (6, 3) ndarray
        A point on each joint axis (the URDF joint origin) [m].
    axes : (6, 3) ndarray
        Unit direction of each joint axis, oriented so that a positive axis angle turns right-handed
        about it [-].
    wrist_center : (3,) ndarray
        Intersection of axes 4, 5, 6 (KUKA's wrist root point) [m].
    wrist_center_in_link3 : (3,) ndarray
        The same point in the frame of joint 3 (it is fixed in link 3) [m].
    wrist_center_in_flange : (3,) ndarray
        The same point in the flange frame [m].
    flange_zero : (4, 4) ndarray
        Flange pose in the root frame at q = 0 [m].
    phi3_rad : float
        The A3 angle at which the wrist point lies on the line from A2 through A3 (stretched arm);
        Status bit 1 is set for A3 ≥ φ [rad].
    shoulder_offset_m : float
        Distance between axes 1 and 2 (KUKA's A1–A2 offset) [m].
    upper_arm_m : float
        Distance between axes 2 and 3 [m].
    forearm_m : float
        Distance of the wrist point from axis 3 [m].
    lateral_offset_m : float
        Offset of the wrist point from the plane of axes 2 and 3 along axis 2 [m] (0 on KUKA arms).
    wrist_to_flange_m : float
        Distance from the wrist point to the flange origin [m].
    forward_x : (3,) ndarray
        The root frame's x axis projected perpendicular to axis 1: the x axis of KUKA's A1
        coordinate system at A1 = 0 (Status bit 0) [-].
    """

    points: np.ndarray
    axes: np.ndarray
    wrist_center: np.ndarray
    wrist_center_in_link3: np.ndarray
    wrist_center_in_flange: np.ndarray
    flange_zero: np.ndarray
    phi3_rad: float
    shoulder_offset_m: float
    upper_arm_m: float
    forearm_m: float
    lateral_offset_m: float
    wrist_to_flange_m: float
    forward_x: np.ndarray


@dataclass(frozen=True)
class Solution:
    """One inverse kinematics solution.

    Attributes
    ----------
    q : (6,) ndarray
        Axis angles [rad].
    status, turn : int
        Its KUKA Status and Turn.
    free_status, free_turn : int
        Bits of S and T that do not discriminate at a singular pose (overhead: S bit 0 and T bit 0,
        A1 set to 0; wrist: S bit 2 and T bits 3, 4, A4 set to 0; stretched elbow: S bit 1).
    """

    q: np.ndarray
    status: int
    turn: int
    free_status: int = 0
    free_turn: int = 0

    def matches(self, status: int | None, turn: int | None) -> bool:
        """Whether this solution has the requested Status and Turn (``None``: any)."""
        if status is not None and (status ^ self.status) & 7 & ~self.free_status:
            return False
        return turn is None or not (turn ^ self.turn) & 63 & ~self.free_turn


# --------------------------------------------------------------------------- small helpers


def _rot(w: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about the unit vector w by angle [rad] (Rodrigues), (3, 3)."""
    x, y, z = w
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross is slow for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _wrap(a: float) -> float:
    """Angle a [rad] mapped into [-π, π)."""
    return (a + math.pi) % TWO_PI - math.pi


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _cos_sin(A: float, B: float, K: float) -> tuple[list[float], str]:
    """Solutions θ of ``A cos θ + B sin θ = K``: (two angles, "") or ([], "free"|"none")."""
    rho = math.hypot(A, B)
    if rho < 1e-12:
        return [], "free"
    x = K / rho
    if abs(x) > 1.0 + 1e-12:
        return [], "none"
    base = math.atan2(B, A)
    g = math.acos(min(1.0, max(-1.0, x)))
    return [base + g, base - g], ""


def _angle_about(w: np.ndarray, u: np.ndarray, v: np.ndarray) -> float:
    """Angle [rad] that turns the projection of u onto the projection of v about the unit axis w."""
    up = u - (w @ u) * w
    vp = v - (w @ v) * w
    return math.atan2(w @ _cross(up, vp), up @ vp)


def _pose_text(T: np.ndarray) -> str:
    x, y, z, a, b, c = kuka_from_frame(T)
    return f"{{X {x:.3f}, Y {y:.3f}, Z {z:.3f}, A {a:.3f}, B {b:.3f}, C {c:.3f}}}"


def _st_text(status: int | None, turn: int | None) -> str:
    parts = []
    if status is not None:
        parts.append(f"S {status} ('B{status:03b}')")
    if turn is not None:
        parts.append(f"T {turn} ('B{turn:06b}')")
    return ", ".join(parts) if parts else "no S/T"


def _frame_arg(T, what: str) -> np.ndarray:
    if T is None:
        return np.eye(4)
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{what}: expected a finite (4, 4) homogeneous transform, got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0 or np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-12:
        raise InputError(f"{what}: not a rigid transform (rotation part not orthonormal)")
    return T


def _q_arg(robot: Robot, q, what: str = "q") -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.dof,) or not np.all(np.isfinite(q)):
        raise InputError(f"{what}: expected {robot.dof} finite axis angles [rad], got {q!r}")
    return q


# --------------------------------------------------------------------------- geometry

_GEOMETRY: weakref.WeakKeyDictionary[Robot, WristGeometry | KinematicsError] = weakref.WeakKeyDictionary()
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}


def spherical_wrist_geometry(robot: Robot) -> WristGeometry:
    """The closed-form geometry of a 6R arm with a spherical wrist, derived from its URDF.

    Checks, on the joint placements at the zero position of the axes: six revolute joints in one
    chain; axes 2 and 3 parallel, axis 1 not parallel to them; axes 4, 5, 6 meeting in one point
    (spherical wrist) with axes 4 and 6 aligned at A5 = 0 (KUKA's wrist zero, needed for Status
    bit 2 to tell the wrist branches apart); the TCP frame on link 6.

    Parameters
    ----------
    robot : Robot

    Returns
    -------
    WristGeometry

    Raises
    ------
    KinematicsError
        When a check fails; the message names the check and the measured value (e.g. a UR arm:
        "axes 4, 5, 6 do not meet in one point").
    """
    cached = _GEOMETRY.get(robot)
    if cached is None:
        try:
            cached = _derive_geometry(robot)
        except KinematicsError as e:
            cached = e
        _GEOMETRY[robot] = cached
    if isinstance(cached, KinematicsError):
        raise KinematicsError(str(cached))
    return cached


def _joint_axes_at_zero(robot: Robot, refuse) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The URDF checked for a serial 6R arm with the TCP on link 6, then at A1..A6 = 0: the joints'
    points (6, 3) [m], their unit axes (6, 3) in viaopt's sign convention, and the TCP pose (4, 4)."""
    import pinocchio as pin

    model, data = robot.model, robot.data
    if robot.dof != 6 or model.nq != 6 or model.nv != 6 or model.njoints != 7:
        raise refuse(f"{robot.dof} axes / {model.nq} URDF joint coordinates, not 6 revolute joints")
    for j in range(1, 7):
        kind = model.joints[j].shortname()
        if kind not in _REVOLUTE:
            raise refuse(f"URDF joint {model.names[j]!r} is {kind}, not a bounded revolute joint")
        if model.parents[j] != j - 1:
            raise refuse(f"URDF joint {model.names[j]!r} does not follow joint {j - 1} in one chain")
    if model.frames[robot.tcp_frame_id].parentJoint != 6:
        raise refuse(f"the TCP frame {robot.tcp_frame!r} is not on link 6")
    q0 = robot.to_urdf(np.zeros(6))
    pin.computeJointJacobians(model, data, q0)
    pin.updateFramePlacements(model, data)
    points = np.array([data.oMi[j].translation for j in range(1, 7)])
    axes = np.empty((6, 3))
    for j in range(1, 7):
        Jj = pin.getJointJacobian(model, data, j, pin.WORLD)
        axes[j - 1] = robot.axis_sign[j - 1] * _unit(Jj[3:, j - 1])
    return points, axes, data.oMf[robot.tcp_frame_id].homogeneous.copy()


def _wrist_point(w: np.ndarray, p: np.ndarray, refuse) -> np.ndarray:
    """The least-squares intersection (3,) [m] of axes 4, 5, 6 (points ``p``, unit axes ``w``), refused
    where they do not meet in one point or axes 4 and 6 are not aligned at A5 = 0."""
    M = np.zeros((3, 3))
    rhs = np.zeros(3)
    for k in (3, 4, 5):
        P = np.eye(3) - np.outer(w[k], w[k])
        M += P
        rhs += P @ p[k]
    c0 = np.linalg.solve(M, rhs)
    dists = [np.linalg.norm((np.eye(3) - np.outer(w[k], w[k])) @ (c0 - p[k])) for k in (3, 4, 5)]
    if max(dists) > _DIST_TOL:
        raise refuse("no spherical wrist: axes 4, 5, 6 do not meet in one point (distances "
                     + ", ".join(f"{d * 1e3:.3f}" for d in dists) + " mm from their best common point)")
    if np.linalg.norm(_cross(w[3], w[5])) > _DIR_TOL:
        raise refuse("axes 4 and 6 are not aligned at A5 = 0 (KUKA's Status bit 2, the sign of A5, "
                     "would not separate the two wrist branches)")
    return c0


def _derive_geometry(robot: Robot) -> WristGeometry:
    name = robot.name

    def refuse(why: str) -> KinematicsError:
        return KinematicsError(f"{name}: no closed-form inverse kinematics: {why}; "
                               "it needs a 6R arm with a spherical wrist (axes 4, 5, 6 meeting in one point)")

    p, w, flange0 = _joint_axes_at_zero(robot, refuse)
    if np.linalg.norm(_cross(w[1], w[2])) > _DIR_TOL:
        ang = math.degrees(math.asin(min(1.0, np.linalg.norm(_cross(w[1], w[2])))))
        raise refuse(f"axes 2 and 3 are not parallel ({ang:.4f} deg apart)")
    if np.linalg.norm(_cross(w[0], w[1])) < 1e-3:
        raise refuse("axes 1 and 2 are parallel")
    for a, b in ((3, 4), (4, 5)):
        if np.linalg.norm(_cross(w[a], w[b])) < 1e-3:
            raise refuse(f"axes {a + 1} and {b + 1} are parallel")
    c0 = _wrist_point(w, p, refuse)

    # A3 angle φ of the stretched arm: the wrist point on the ray from axis 2 through axis 3
    w3 = w[2]
    a_vec = p[2] - p[1]
    a_vec = a_vec - (w3 @ a_vec) * w3
    b_vec = c0 - p[2]
    b_vec = b_vec - (w3 @ b_vec) * w3
    if np.linalg.norm(a_vec) < 1e-6 or np.linalg.norm(b_vec) < 1e-6:
        raise refuse("axis 3 coincides with axis 2 or passes through the wrist point")
    phi = math.atan2(w3 @ _cross(b_vec, a_vec), b_vec @ a_vec)

    # the x axis of KUKA's A1 coordinate system at A1 = 0: $ROBROOT's x, perpendicular to axis 1
    ex = np.array([1.0, 0.0, 0.0])
    fx = ex - (w[0] @ ex) * w[0]
    if np.linalg.norm(fx) < 1e-6:
        raise refuse("axis 1 is along the root frame's x axis (no A1 coordinate system x axis)")
    fx = _unit(fx)

    n12 = _cross(w[0], w[1])
    shoulder = abs(n12 @ (p[1] - p[0])) / np.linalg.norm(n12)
    oM3 = robot.data.oMi[3]
    c_l3 = oM3.rotation.T @ (c0 - oM3.translation)
    c_fl = flange0[:3, :3].T @ (c0 - flange0[:3, 3])
    return WristGeometry(
        points=p, axes=w, wrist_center=c0, wrist_center_in_link3=c_l3, wrist_center_in_flange=c_fl,
        flange_zero=flange0, phi3_rad=phi, shoulder_offset_m=float(shoulder),
        upper_arm_m=float(np.linalg.norm(a_vec)), forearm_m=float(np.linalg.norm(b_vec)),
        lateral_offset_m=float(w[1] @ (c0 - p[1])), wrist_to_flange_m=float(np.linalg.norm(c_fl)),
        forward_x=fx,
    )


# --------------------------------------------------------------------------- forward, S and T


def _flange_pose(robot: Robot, q: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    pin.forwardKinematics(robot.model, robot.data, robot.to_urdf(q))
    return pin.updateFramePlacement(robot.model, robot.data, robot.tcp_frame_id).homogeneous.copy()


def forward_kinematics(robot: Robot, q, *, tool=None, base=None) -> np.ndarray:
    """TCP pose in the BASE frame for axis angles q (Pinocchio on the robot's URDF).

    Parameters
    ----------
    robot : Robot
    q : (n,) array_like
        Axis angles in the robot's convention (KUKA A1..A6) [rad].
    tool : (4, 4) array_like, optional
        TCP in the flange frame (KUKA ``$TOOL``) [m]; None = identity (the flange).
    base : (4, 4) array_like, optional
        BASE in the robot root frame (KUKA ``$BASE`` with ``$WORLD = $ROBROOT``) [m]; None = identity.

    Returns
    -------
    (4, 4) ndarray
        ``base⁻¹ · flange(q) · tool`` [m].
    """
    q = _q_arg(robot, q)
    tool = _frame_arg(tool, "tool")
    base = _frame_arg(base, "base")
    return inverse(base) @ _flange_pose(robot, q) @ tool


def _wrist_bits(robot: Robot, geom: WristGeometry, q: np.ndarray) -> int:
    """Status bits 0 and 1 of q (they do not change when an axis turns by 2π)."""
    import pinocchio as pin

    pin.forwardKinematics(robot.model, robot.data, robot.to_urdf(q))
    c = robot.data.oMi[3].act(geom.wrist_center_in_link3)
    x_a1 = (_rot(geom.axes[0], q[0]) @ geom.forward_x) @ (c - geom.points[0])
    return (1 if x_a1 < 0.0 else 0) | (2 if _wrap(q[2] - geom.phi3_rad) >= 0.0 else 0)


def _turn(q: np.ndarray) -> int:
    return sum(1 << i for i in range(6) if q[i] < 0.0)


def _status_turn_geom(robot: Robot, geom: WristGeometry, q: np.ndarray) -> tuple[int, int]:
    return _wrist_bits(robot, geom, q) | (4 if q[4] < 0.0 else 0), _turn(q)


def status_turn(robot: Robot, q) -> tuple[int, int]:
    """KUKA Status and Turn of a joint configuration.

    Parameters
    ----------
    robot : Robot
    q : (6,) array_like
        Axis angles (KUKA A1..A6) [rad].

    Returns
    -------
    (S, T) : tuple of int
        S bit 0: wrist point at x < 0 in the A1 coordinate system (overhead area; x = 0 counts as
        basic area); bit 1: A3 ≥ φ (:attr:`WristGeometry.phi3_rad`); bit 2: A5 < 0.  T bit i:
        axis i+1 < 0.
    """
    geom = spherical_wrist_geometry(robot)
    return _status_turn_geom(robot, geom, _q_arg(robot, q))


# --------------------------------------------------------------------------- closed form


@dataclass(frozen=True)
class _Branch:
    q: np.ndarray  # principal angles [rad]
    free_status: int
    free_turn: int


def _closed_form(geom: WristGeometry, Tf: np.ndarray) -> tuple[list[_Branch], str]:
    """The closed-form branches (up to 8) for the flange pose Tf in the root frame.

    Returns the branches and, when there is none, the reason.
    """
    w, p = geom.axes, geom.points
    c_t = Tf[:3, :3] @ geom.wrist_center_in_flange + Tf[:3, 3]
    # q1: axis 2 turned about axis 1 must keep the wrist point at its lateral offset from the arm plane
    r = c_t - p[0]
    w12 = w[1] @ w[0]
    A = w[1] @ r - w12 * (w[0] @ r)
    B = -(w[1] @ _cross(w[0], r))
    K = geom.lateral_offset_m + w[1] @ (p[1] - p[0]) - w12 * (w[0] @ r)
    free_s = free_t = 0
    if math.hypot(A, B) < _SING_TOL:
        q1s = [0.0]  # overhead singularity (wrist point on axis 1): KUKA $SINGUL_POS[1] = 0 sets A1 to 0
        free_s, free_t = 1, 1
    else:
        q1s, _ = _cos_sin(A, B, K)
        if not q1s:
            return [], (f"the wrist point is {math.hypot(A, B) * 1e3:.3f} mm from axis 1, closer than the "
                        f"lateral offset {abs(K) * 1e3:.3f} mm")
    out: list[_Branch] = []
    reasons = []
    u = geom.wrist_center - p[2]
    v = p[1] - p[2]
    w3 = w[2]
    u_par, v_par = w3 @ u, w3 @ v
    u_p, v_p = u - u_par * w3, v - v_par * w3
    for q1 in q1s:
        R1 = _rot(w[0], q1)
        c1 = p[0] + R1.T @ (c_t - p[0])  # wrist target with axis 1 undone
        D2 = float((c1 - p[1]) @ (c1 - p[1]))
        Kq3 = 0.5 * (u_p @ u_p + v_p @ v_p + (u_par - v_par) ** 2 - D2)
        q3s, _ = _cos_sin(u_p @ v_p, _cross(w3, u_p) @ v_p, Kq3)
        if not q3s:
            lo = math.sqrt(max(0.0, (np.linalg.norm(u_p) - np.linalg.norm(v_p)) ** 2 + (u_par - v_par) ** 2))
            hi = math.sqrt((np.linalg.norm(u_p) + np.linalg.norm(v_p)) ** 2 + (u_par - v_par) ** 2)
            reasons.append((math.sqrt(D2), lo, hi))
            continue
        elbow_free = 2 if abs(_wrap(q3s[0] - q3s[1])) < 1e-9 else 0
        for q3 in q3s:
            R3 = _rot(w3, q3)
            y = p[2] + R3 @ u
            q2 = _angle_about(w[1], y - p[1], c1 - p[1])
            R2 = _rot(w[1], q2)
            RM = (R1 @ R2 @ R3).T @ Tf[:3, :3] @ geom.flange_zero[:3, :3].T
            w4, w5, w6 = w[3], w[4], w[5]
            # q5: the angle between axis 4 and the turned axis 6 (axes 4 and 6 are aligned at A5 = 0,
            # checked in the geometry); atan2 of sine and cosine stays accurate at A5 = 0 where acos
            # loses half the digits
            v6 = RM @ w6
            q5 = math.atan2(np.linalg.norm(_cross(w4, v6)), (w4 @ w6) * (w4 @ v6))
            q5s = [q5, -q5]
            for q5 in q5s:
                R5 = _rot(w5, q5)
                a = R5 @ w6
                wrist_free = np.linalg.norm(_cross(w4, a)) < _SING_TOL
                if wrist_free:
                    q4 = 0.0  # wrist singularity: KUKA $SINGUL_POS[3] = 0 sets A4 to 0, A6 takes the rest
                else:
                    q4 = _angle_about(w4, a, RM @ w6)
                R4 = _rot(w4, q4)
                RX = R5.T @ R4.T @ RM
                e = _unit(w5 - (w5 @ w6) * w6)
                q6 = _angle_about(w6, e, RX @ e)
                q = np.array([q1, q2, q3, q4, q5, q6])
                fs = free_s | elbow_free | (4 if wrist_free else 0)
                ft = free_t | ((8 | 16) if wrist_free else 0)
                out.append(_Branch(np.array([_wrap(x) for x in q]), fs, ft))
    why = ""
    if not out and reasons:
        d, lo, hi = reasons[0]
        other = "".join(f" ({r[0] * 1e3:.3f} mm reaching over axis 1)" for r in reasons[1:2])
        why = (f"the wrist point is {d * 1e3:.3f} mm from axis 2{other}; the arm reaches "
               f"{lo * 1e3:.3f} to {hi * 1e3:.3f} mm")
    return out, why


def _refine(robot: Robot, q: np.ndarray, Tf: np.ndarray, fixed: tuple[int, ...] = ()) -> tuple[np.ndarray, float]:
    """Newton refinement of axis angles q [rad] on Pinocchio's forward kinematics to the flange pose Tf.

    Axes in ``fixed`` keep their value (set by KUKA's singularity rule).  Returns q and the final
    pose error (norm of the SE(3) log, m and rad mixed).
    """
    import pinocchio as pin

    model, data, fid = robot.model, robot.data, robot.tcp_frame_id
    target = pin.SE3(Tf[:3, :3].copy(), Tf[:3, 3].copy())
    free = [i for i in range(6) if i not in fixed]
    q = q.copy()
    err = math.inf
    for _ in range(12):
        qu = robot.to_urdf(q)
        pin.forwardKinematics(model, data, qu)
        M = pin.updateFramePlacement(model, data, fid)
        e = pin.log6(M.actInv(target)).vector
        err = float(np.linalg.norm(e))
        if err < _NEWTON_TOL:
            break
        J = pin.computeFrameJacobian(model, data, qu, fid, pin.LOCAL) * robot.axis_sign
        dq = np.linalg.lstsq(J[:, free], e, rcond=1e-10)[0]
        if np.abs(dq).max() > 1e-2:  # not a small correction: the closed form did not fit this URDF
            break
        q[free] += dq
    return q, err


def _solutions(robot: Robot, geom: WristGeometry, Tf: np.ndarray) -> tuple[list[Solution], list[tuple[np.ndarray, int, int]], str]:
    """Every solution inside the joint limits for the flange pose Tf, the principal solutions of all
    branches (q, S, T) whatever the limits, and the reason when no branch exists."""
    branches, why = _closed_form(geom, Tf)
    inside: list[Solution] = []
    principal: list[tuple[np.ndarray, int, int]] = []
    seen = set()
    lo, hi = robot.q_min - _LIMIT_TOL, robot.q_max + _LIMIT_TOL
    for br in branches:
        fixed = tuple(i for i, bit in ((0, 1), (3, 8)) if br.free_turn & bit)
        q, err = _refine(robot, br.q, Tf, fixed)
        # with an axis fixed by a singularity rule the pose is met within the distance from the exact
        # singularity, which _SING_TOL bounds
        if err > (_SINGULAR_ACCEPT if fixed else _NEWTON_ACCEPT):
            why = why or f"the Newton refinement on the URDF stopped at a pose error of {err:.2e}"
            continue
        if br.free_turn & 16:
            q[4] = 0.0 if abs(q[4]) < 0.5 * math.pi else q[4]
        q = np.array([_wrap(x) for x in q])
        key = tuple(np.round(q, 9))
        if key in seen:
            continue
        seen.add(key)
        s01 = _wrist_bits(robot, geom, q)
        principal.append((q, s01 | (4 if q[4] < 0.0 else 0), _turn(q)))
        reps = []
        for i in range(6):
            ks = range(math.ceil((lo[i] - q[i]) / TWO_PI), math.floor((hi[i] - q[i]) / TWO_PI) + 1)
            reps.append([q[i] + TWO_PI * k for k in ks])
        for combo in itertools.product(*reps):
            qq = np.clip(np.array(combo), robot.q_min, robot.q_max)
            # an axis at 0 (to rounding) matches either Turn sign; A5 at 0 either Status bit 2
            zero = sum(1 << i for i in range(6) if abs(qq[i]) < _ZERO_TOL)
            fs = br.free_status | (4 if zero & 16 else 0)
            inside.append(Solution(qq, s01 | (4 if qq[4] < 0.0 else 0), _turn(qq), fs, br.free_turn | zero))
    return inside, principal, why


def _flange_target(robot: Robot, pose, tool, base) -> tuple[np.ndarray, np.ndarray]:
    pose = _frame_arg(pose, "pose")
    tool = _frame_arg(tool, "tool")
    base = _frame_arg(base, "base")
    return pose, base @ pose @ inverse(tool)


def inverse_kinematics_all(robot: Robot, pose, *, tool=None, base=None) -> list[Solution]:
    """Every inverse kinematics solution inside the joint limits (all branches and turn values).

    Parameters are those of :func:`inverse_kinematics`.  Returns an empty list when the pose is
    unreachable.
    """
    geom = spherical_wrist_geometry(robot)
    _, Tf = _flange_target(robot, pose, tool, base)
    return _solutions(robot, geom, Tf)[0]


def _check_bits(value, name: str, bits: int) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= int(value) < (1 << bits):
        raise InputError(f"{name} = {value!r}: expected an integer 0..{(1 << bits) - 1}")
    return int(value)


def inverse_kinematics(robot: Robot, pose, status=None, turn=None, *, tool=None, base=None,
                       q_near=None) -> np.ndarray:
    """Axis angles for a TCP pose, resolved by KUKA's Status and Turn as a KR C4 does.

    Parameters
    ----------
    robot : Robot
        A 6R arm with a spherical wrist (:func:`spherical_wrist_geometry`).
    pose : (4, 4) array_like
        TCP pose in the BASE frame [m].
    status : int, optional
        KUKA S (0..31; bits 0–2 are used, bits 3–4 carry no configuration).  None: the Status of
        ``q_near`` (KUKA keeps the previous Status); without ``q_near``, any.
    turn : int, optional
        KUKA T (0..63).  None: for each axis the angle nearest ``q_near`` (KUKA: the shortest
        PTP path); without ``q_near``, nearest the middle of the joint range.
    tool : (4, 4) array_like, optional
        TCP in the flange frame [m] (None = the flange).
    base : (4, 4) array_like, optional
        BASE in the robot root frame [m] (None = the root frame).
    q_near : (6,) array_like, optional
        The axis position the motion starts from [rad].

    Returns
    -------
    (6,) ndarray
        Axis angles [rad], inside the joint limits; the flange pose matches to 1e-12 (m, rad).

    Raises
    ------
    KinematicsError
        Unreachable pose, or no solution with the requested (or inherited) Status and Turn inside
        the joint limits.  The message names the pose in the BASE frame (mm, deg) and the reason.
    InputError
        Malformed arguments.
    """
    geom = spherical_wrist_geometry(robot)
    status = _check_bits(status, "status", 5)
    turn = _check_bits(turn, "turn", 6)
    status = None if status is None else status & 7
    pose_m, Tf = _flange_target(robot, pose, tool, base)
    if q_near is not None:
        q_near = _q_arg(robot, q_near, "q_near")
    where = f"pose {_pose_text(pose_m)}"
    inside, principal, why = _solutions(robot, geom, Tf)
    if not principal:
        raise KinematicsError(f"{where}: unreachable: {why or 'no inverse kinematics solution'}")
    inherited = ""
    if status is None and q_near is not None:
        status = _status_turn_geom(robot, geom, q_near)[0]
        inherited = " (the Status of the start position, which KUKA keeps when S is not programmed)"
    cands = [s for s in inside if s.matches(status, turn)]
    if not cands:
        raise KinematicsError(f"{where}: no solution with {_st_text(status, turn)}{inherited} inside the "
                              f"joint limits; {_explain(robot, principal, inside, status, turn)}")
    ref = q_near if q_near is not None else 0.5 * (robot.q_min + robot.q_max)
    best = min(cands, key=lambda s: (float(np.sum((s.q - ref) ** 2)), tuple(s.q)))
    return best.q.copy()


def _explain(robot: Robot, principal, inside: list[Solution], status, turn) -> str:
    """Why no candidate matched: the axis outside its limits, or the S/T values that exist."""
    if status is not None:
        same = [q for q, s, _ in principal if s == status]
        if not same:
            have = sorted({s for _, s, _ in principal})
            return "the reachable branches have S " + ", ".join(map(str, have))
        if not any(s.status == status for s in inside):
            q = same[0]
            for i, a in enumerate(robot.axes):
                reps = [q[i] + TWO_PI * k for k in (-1, 0, 1)]
                if not any(a.min_rad - _LIMIT_TOL <= x <= a.max_rad + _LIMIT_TOL for x in reps):
                    return (f"that branch needs {a.name} = {math.degrees(q[i]):.3f} deg, outside "
                            f"[{math.degrees(a.min_rad):.3f}, {math.degrees(a.max_rad):.3f}] deg")
    have = sorted({(s.status, s.turn) for s in inside})
    if not have:
        return "every branch leaves the joint limits"
    return "solutions inside the limits have " + ", ".join(f"S {s} T {t}" for s, t in have)
