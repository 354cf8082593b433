"""Free functions on a :class:`~viaopt.robot.model.Robot`: inverse dynamics, motor torques,
forward kinematics, energies and the operational-space inertia.

Conventions (docs/model.md, paper eq. 2–4): joint angles in the robot's own convention [rad];
motor speed ``omega = u_G * qd`` [rad/s]; motor torque [N·m]

    tau = (M q̈ + c + g − tau_cb) / u_G + J_m u_G q̈ + f_c sgn(omega) + f_v omega

with friction identified on the motor side and opposing the motor *velocity* (the paper's
``sign(ω̇)`` is a misprint).  ``sgn`` is ``tanh(omega / omega_s)`` with a small velocity scale
``omega_s`` (default :data:`FRICTION_SMOOTHING_RAD_S`) so that travel time and energy are
smooth in the optimizer's parameters; ``omega_s = 0`` gives the exact sign.

Batched arrays have shape (N, n): N samples of n axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _native
from .model import Robot, per_thread

#: Motor-side velocity scale of the smooth Coulomb sign [rad/s] (0.5 rad/s at the motor is
#: about 0.1 °/s at the joint of a 250:1 axis).
FRICTION_SMOOTHING_RAD_S = 0.5


def _as2d(x, n: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return x.reshape(-1, n) if x.ndim != 2 else x


def _model_pool(model):
    """The calling thread's one-entry ``pinocchio.ModelPool`` for ``model``: the batched RNEA's
    own copy of the model and its work data.

    The pool holds a *copy* of the model, so it is checked against ``model`` on every use
    (``Model ==`` compares every field, about 1.5 µs) and rebuilt if the model was changed.
    """
    import pinocchio as pin

    return per_thread("rnea-pool", model, lambda m: pin.ModelPool(m, 1), lambda pool: pool.getModel(0) == model)


def rnea_urdf(model, qu: np.ndarray, vu: np.ndarray, au: np.ndarray) -> np.ndarray:
    """Pinocchio's RNEA ``M q̈ + c + g`` of N samples in one call, in URDF coordinates.

    ``qu`` (N, nq) [rad], ``vu``, ``au`` (N, nv) [rad/s, rad/s²], float64; returns (N, nv) [N·m].  One
    ``pinocchio.rneaInParallel`` call on one thread (the same RNEA per sample as ``pinocchio.rnea``,
    without a Python call per sample: about half the per-sample cost of a Python loop).
    """
    import pinocchio as pin

    N = qu.shape[0]
    if N == 0:
        return np.empty((0, model.nv))
    tau = np.empty((model.nv, N), order="F")
    # (N, nv) C-ordered arrays are (nv, N) Fortran-ordered ones: no copies
    pin.rneaInParallel(1, _model_pool(model), np.ascontiguousarray(qu).T, np.ascontiguousarray(vu).T,
                       np.ascontiguousarray(au).T, tau)
    return tau.T


def rnea(robot: Robot, q, qd, qdd) -> np.ndarray:
    """Rigid-body inverse dynamics ``M q̈ + c + g`` in axis coordinates [N·m, joint side].

    Pinocchio's RNEA per sample (payload included), batched in one call (:func:`rnea_urdf`);
    shapes (N, n) or (n,).
    """
    single = np.ndim(q) == 1
    n = robot.dof
    q, qd, qdd = _as2d(q, n), _as2d(qd, n), _as2d(qdd, n)
    out = rnea_urdf(robot.model, *_native.urdf_inputs(robot, q, qd, qdd))  # (N, n) C-ordered
    _native.scale_columns(out, robot.axis_sign)
    return out[0] if single else out


def gravity(robot: Robot, q) -> np.ndarray:
    """Gravity torques g(q) [N·m, joint side], shape like q."""
    z = np.zeros_like(np.asarray(q, dtype=float))
    return rnea(robot, q, z, z)


def counterbalance_torque(robot: Robot, q) -> np.ndarray:
    """Counterbalance torques tau_cb(q) [N·m, joint side], zero except on the balanced axis."""
    q = np.asarray(q, dtype=float)
    out = np.zeros_like(q)
    cb = robot.counterbalance
    if cb is not None:
        out[..., cb.axis] = cb.torque(q[..., cb.axis])
    return out


def gear_torques(robot: Robot, q, qd, qdd) -> np.ndarray:
    """Gear output torques ``M q̈ + c + g − tau_cb`` [N·m, joint side]."""
    out = rnea(robot, q, qd, qdd)
    _subtract_counterbalance(robot, out, q)
    return out


def _subtract_counterbalance(robot: Robot, out: np.ndarray, q) -> None:
    """``out −= counterbalance_torque(robot, q)`` in place, on the balanced axis' column alone (the
    other columns would subtract zeros: the same numbers)."""
    cb = robot.counterbalance
    if cb is None:
        return
    _native.subtract_counterbalance(out, q, cb)


def friction_torque(robot: Robot, omega, temperature_C: float | None = None,
                    smoothing: float = FRICTION_SMOOTHING_RAD_S) -> np.ndarray:
    """Motor-side friction ``f_c sgn(omega) + f_v omega`` [N·m] at motor speeds omega [rad/s]."""
    fc, fv = robot.friction(temperature_C)
    omega = np.asarray(omega, dtype=float)
    sgn = np.tanh(omega / smoothing) if smoothing > 0 else np.sign(omega)
    return fc * sgn + fv * omega


@dataclass(frozen=True)
class MotorState:
    """Motor torques and speeds along samples.

    Attributes
    ----------
    tau : ndarray, (N, n)
        Motor torques [N·m].
    omega : ndarray, (N, n)
        Motor speeds [rad/s].
    gear : ndarray, (N, n)
        Gear output torques ``M q̈ + c + g − tau_cb`` [N·m, joint side].
    friction : ndarray, (N, n)
        Motor-side friction torques [N·m] (included in ``tau``).
    """

    tau: np.ndarray
    omega: np.ndarray
    gear: np.ndarray
    friction: np.ndarray

    @property
    def p_mech(self) -> np.ndarray:
        """Mechanical motor powers ``tau * omega`` [W], (N, n) (eq. 5)."""
        return self.tau * self.omega


def motor_state_from_gear(robot: Robot, gear: np.ndarray, qd, qdd, temperature_C: float | None = None,
                          smoothing: float = FRICTION_SMOOTHING_RAD_S) -> MotorState:
    """Motor torques from gear torques [N·m] and joint rates (eq. 2 with rotor inertia, friction)."""
    qd = np.asarray(qd, dtype=float)
    qdd = np.asarray(qdd, dtype=float)
    tau, omega, fr = _native.motor_torques(robot, gear, qd, qdd, temperature_C, smoothing)
    return MotorState(tau=tau, omega=omega, gear=gear, friction=fr)


axis_array = _native.axis_array


def bus_power_and_peak(robot: Robot, tau: np.ndarray, omega: np.ndarray, gear: np.ndarray) -> tuple[np.ndarray, float]:
    """The mechanical DC-bus power ``Σ τ_i ω_i`` per sample [W] (N,) and :func:`max_torque_ratio` [-] of
    motor torques ``tau`` [N·m], speeds ``omega`` [rad/s] and gear torques ``gear`` [N·m], each (N, n):
    (:func:`viaopt._native.bus_power`)."""
    return _native.bus_power(robot, tau, omega, gear)


def motor_state(robot: Robot, q, qd, qdd, temperature_C: float | None = None,
                smoothing: float = FRICTION_SMOOTHING_RAD_S) -> MotorState:
    """Motor torques [N·m] and speeds [rad/s] for joint samples q, qd, qdd (eq. 2–4)."""
    return motor_state_from_gear(robot, gear_torques(robot, q, qd, qdd), qd, qdd, temperature_C, smoothing)


def motor_torques(robot: Robot, q, qd, qdd, temperature_C: float | None = None,
                  smoothing: float = FRICTION_SMOOTHING_RAD_S) -> np.ndarray:
    """Motor torques [N·m], shape like q (eq. 2)."""
    return motor_state(robot, q, qd, qdd, temperature_C, smoothing).tau


@dataclass(frozen=True)
class LineCoefficients:
    """Dynamics along a straight joint-space line ``q(s) = q_a + s Δq``.

    Gear torque ``= A(s) s̈ + B(s) ṡ² + G(s)`` [N·m, joint side], sampled on ``s`` (shape (K,)),
    each coefficient of shape (K, n).  Cubic Hermite interpolation in s (with the exact
    derivative of the samples estimated by finite differences of the grid) is used by
    :meth:`at`; the interpolation error is tested against direct RNEA.
    """

    s: np.ndarray
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    dq: np.ndarray

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A, B, G at path parameters s in [0, 1], each (N, n)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        C = self._poly()
        K = self.s.size
        x = s * (K - 1)
        i = np.minimum(x.astype(int), K - 2)
        t = (x - i)[:, None]
        c = C[i]  # (N, 4, 3n)
        y = c[:, 0] + t * (c[:, 1] + t * (c[:, 2] + t * c[:, 3]))
        n = self.dq.size
        return y[:, :n], y[:, n:2 * n], y[:, 2 * n:]

    def _poly(self) -> np.ndarray:
        """Per-interval cubic coefficients (K−1, 4, 3n) of the Hermite interpolant in the local t ∈ [0, 1]."""
        C = self.__dict__.get("_C")
        if C is None:
            Y = np.hstack([self.A, self.B, self.G])
            h = 1.0 / (self.s.size - 1)
            dY = _gradient(Y, self.s) * h
            y0, y1, d0, d1 = Y[:-1], Y[1:], dY[:-1], dY[1:]
            C = np.empty((y0.shape[0], 4, Y.shape[1]))
            C[:, 0] = y0
            C[:, 1] = d0
            C[:, 2] = 3 * (y1 - y0) - 2 * d0 - d1
            C[:, 3] = 2 * (y0 - y1) + d0 + d1
            object.__setattr__(self, "_C", C)
        return C


def _gradient(Y: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``np.gradient(Y, s, axis=0, edge_order=2)`` (the same numbers), written out for an equally
    spaced s (numpy's formulas; numpy itself otherwise)."""
    dx = np.diff(s)
    if Y.shape[0] < 3 or not (dx == dx[0]).all():
        return np.gradient(Y, s, axis=0, edge_order=2)
    dx = dx[0]
    out = np.empty_like(Y)
    out[1:-1] = (Y[2:] - Y[:-2]) / (2.0 * dx)
    out[0] = -1.5 / dx * Y[0] + 2.0 / dx * Y[1] + -0.5 / dx * Y[2]
    out[-1] = 0.5 / dx * Y[-3] + -2.0 / dx * Y[-2] + 1.5 / dx * Y[-1]
    return out


def line_coefficients(robot: Robot, q_a, dq, n_grid: int = 33) -> LineCoefficients:
    """A(s), B(s), G(s) of the gear torque along ``q_a + s Δq`` from three RNEA passes a node.

    ``G = RNEA(q, 0, 0) − tau_cb`` (Pinocchio's generalized gravity, the same numbers),
    ``B = RNEA(q, Δq, 0) − RNEA(q, 0, 0)``, ``A = RNEA(q, 0, Δq) − RNEA(q, 0, 0)``.

    Parameters
    ----------
    robot : Robot
    q_a, dq : array_like, (n,)
        Start and displacement of the line [rad].
    n_grid : int
        Nodes, equally spaced in s ∈ [0, 1].

    Returns
    -------
    LineCoefficients
        Tables of shape (n_grid, n) [N·m, joint side]; ``s`` is a shared read-only grid.
    """
    q_a = np.asarray(q_a, dtype=float)
    dq = np.asarray(dq, dtype=float)
    s = _line_grid(n_grid)
    Q = q_a + s[:, None] * dq
    sign = robot.axis_sign
    QU = robot.to_urdf(Q)
    K, n = QU.shape
    z = np.zeros((K, n))
    du = np.broadcast_to(dq * sign, (K, n))
    # the three passes in one batched call (the same numbers as three pin.rnea calls a node)
    out = rnea_urdf(robot.model, np.concatenate([QU, QU, QU]), np.concatenate([z, du, z]),
                    np.concatenate([z, z, du]))
    G = out[:K].copy()
    B = out[K:2 * K] - G
    A = out[2 * K:] - G
    G *= sign
    B *= sign
    A *= sign
    _subtract_counterbalance(robot, G, Q)
    return LineCoefficients(s=s, A=A, B=B, G=G, dq=dq)


_LINE_GRIDS: dict[int, np.ndarray] = {}


def _line_grid(n_grid: int) -> np.ndarray:
    """``linspace(0, 1, n_grid)``, one read-only array per size."""
    s = _LINE_GRIDS.get(n_grid)
    if s is None:
        s = np.linspace(0.0, 1.0, n_grid)
        s.setflags(write=False)
        s = _LINE_GRIDS[n_grid] = s
    return s


# --------------------------------------------------------------------------- kinematics


def frame_positions(robot: Robot, q, frame: str | None = None) -> np.ndarray:
    """World positions [m] of a frame (default the TCP frame) for axis angles q, shape (N, 3) or (3,)."""
    import pinocchio as pin

    single = np.ndim(q) == 1
    Q = robot.to_urdf(_as2d(q, robot.dof))
    fid = robot.tcp_frame_id if frame is None else robot.model.getFrameId(frame)
    out = np.empty((Q.shape[0], 3))
    for k in range(Q.shape[0]):
        pin.forwardKinematics(robot.model, robot.data, Q[k])
        out[k] = pin.updateFramePlacement(robot.model, robot.data, fid).translation
    return out[0] if single else out


def frame_pose(robot: Robot, q, frame: str | None = None):
    """Pinocchio SE3 of a frame (default TCP) in the world for one configuration q [rad]."""
    import pinocchio as pin

    fid = robot.tcp_frame_id if frame is None else robot.model.getFrameId(frame)
    pin.forwardKinematics(robot.model, robot.data, robot.to_urdf(np.asarray(q, dtype=float)))
    return pin.updateFramePlacement(robot.model, robot.data, fid).copy()


def joint_positions(robot: Robot, q) -> np.ndarray:
    """World positions [m] of every joint origin for one configuration, shape (n, 3)."""
    import pinocchio as pin

    pin.forwardKinematics(robot.model, robot.data, robot.to_urdf(np.asarray(q, dtype=float)))
    return np.array([robot.data.oMi[j].translation for j in range(1, robot.model.njoints)])


def mass_matrix(robot: Robot, q) -> np.ndarray:
    """Joint-space inertia M(q) [kg·m²] in axis coordinates (CRBA), shape (n, n)."""
    import pinocchio as pin

    sign = robot.axis_sign
    M = pin.crba(robot.model, robot.data, robot.to_urdf(np.asarray(q, dtype=float)))
    M = np.triu(M) + np.triu(M, 1).T
    return M * np.outer(sign, sign)


def cartesian_inertia(robot: Robot, q, include_rotors: bool = False) -> np.ndarray:
    """Operational-space inertia ``Λ = (J M⁻¹ Jᵀ)⁻¹`` of the TCP, shape (6, 6).

    Rows/columns: x, y, z [kg], then rotations about x, y, z [kg·m²], in the world-aligned
    TCP frame.  With ``include_rotors`` the reflected rotor inertias ``J_m u_G²`` are added
    to the diagonal of M.  A singular pose gives a large, finite value (pseudo-inverse).
    """
    import pinocchio as pin

    qu = robot.to_urdf(np.asarray(q, dtype=float))
    M = mass_matrix(robot, q)
    if include_rotors:
        M = M + np.diag(robot.rotor_inertia * robot.gear_ratio**2)
    J = pin.computeFrameJacobian(robot.model, robot.data, qu, robot.tcp_frame_id,
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    J = J * robot.axis_sign
    Minv_Jt = np.linalg.solve(M, J.T)
    return np.linalg.pinv(J @ Minv_Jt, rcond=1e-10)


def kinetic_energy(robot: Robot, q, qd, include_rotors: bool = True) -> np.ndarray:
    """Kinetic energy [J] of links, payload and (optionally) rotors, shape (N,)."""
    import pinocchio as pin

    n = robot.dof
    Q, V = _as2d(q, n), _as2d(qd, n)
    sign = robot.axis_sign
    QU, VU = robot.to_urdf(Q), V * sign
    out = np.array([pin.computeKineticEnergy(robot.model, robot.data, QU[k], VU[k]) for k in range(Q.shape[0])])
    if include_rotors:
        out += 0.5 * np.sum(robot.rotor_inertia * (robot.gear_ratio * V) ** 2, axis=1)
    return out


def potential_energy(robot: Robot, q) -> np.ndarray:
    """Gravitational plus counterbalance potential energy [J], shape (N,)."""
    import pinocchio as pin

    Q = _as2d(q, robot.dof)
    QU = robot.to_urdf(Q)
    out = np.array([pin.computePotentialEnergy(robot.model, robot.data, QU[k]) for k in range(Q.shape[0])])
    cb = robot.counterbalance
    if cb is not None:
        out += cb.potential(Q[:, cb.axis])
    return out


def torque_ratio(robot: Robot, tau, gear, qd=None) -> np.ndarray:
    """Utilization ``max(|τ|/τ_max(q̇), |τ_gear|/τ_gear,max)`` per sample and axis [-].

    ``tau`` motor torques [N·m, motor side] and ``gear`` gear torques [N·m, joint side], (N, n) or
    (n,); the one rule for "how close to its torque limit is an axis".  ``qd`` the axis speeds [rad/s]
    of the samples, the same shape: where the robot has torque–speed curves the motor limit falls with
    speed (:func:`motor_limit_share`); None, or a robot without curves: the constant limit.
    """
    tmax = robot.max_motor_torque
    if qd is not None and robot_has_torque_speed_curves(robot):
        tmax = tmax * motor_limit_share(robot, qd)
    return np.maximum(np.abs(tau) / tmax, np.abs(gear) / robot.max_gear_torque)


def robot_has_torque_speed_curves(robot: Robot) -> bool:
    """Whether any axis' motor limit falls with speed (``Axis.torque_speed_curve`` not empty)."""
    return robot.has_torque_speed_curves


def motor_limit_share(robot: Robot, qd) -> np.ndarray:
    """The share of its peak motor torque an axis can give at axis speed ``qd`` [rad/s] (any shape,
    last axis the robot's axes) [-]: the axis' torque–speed curve (gear-side torque [N·m] at axis speeds
    [rad/s], KR C4 ``$DYN_DAT[423–492]``) over its first point, interpolated linearly between the points,
    flat below the first and beyond the last; 1 for an axis without a curve.  The peak
    (``max_motor_torque``) scales the whole curve, so a calibrated factor on it keeps the curve's shape.

    The one implementation of the speed-dependent limit: the planner's line and blend checks call it
    (the compiled kernels do not model it; a robot with curves takes their NumPy fallbacks)."""
    w = np.abs(np.asarray(qd, dtype=float))
    out = np.ones_like(w)
    for i, curve in enumerate(robot.torque_speed_shares):
        if curve is not None:
            out[..., i] = np.interp(w[..., i], *curve)
    return out


def max_torque_ratio(robot: Robot, tau, gear) -> float:
    """The largest :func:`torque_ratio` over all samples and axes [-] (0 without samples).

    ``tau`` [N·m, motor side] and ``gear`` [N·m, joint side], (N, n).  Dividing by a positive limit
    is monotone in floating point too, so the column maxima of ``|τ|`` and ``|τ_gear|`` are divided
    instead of every sample: the same number as ``torque_ratio(robot, tau, gear).max()``.
    """
    tau = np.asarray(tau, dtype=float)
    gear = np.asarray(gear, dtype=float)
    if tau.size == 0:
        return 0.0
    # column maxima over an axis-major copy: numpy reduces (n, N) rows far faster than (N, n) columns
    tau_max = np.abs(np.ascontiguousarray(tau.reshape(-1, tau.shape[-1]).T)).max(axis=1)
    gear_max = np.abs(np.ascontiguousarray(gear.reshape(-1, gear.shape[-1]).T)).max(axis=1)
    return float(np.maximum(tau_max / robot.max_motor_torque, gear_max / robot.max_gear_torque).max())
