"""The energy constants and torque constants from a measurement (paper §2.1, and a UR RTDE log's
arm side).

Grid side: the three constant powers of the energy model from one grid-power measurement with IDLE,
HOLD and MOTION phases, ``P_l,grid = P_idle``, ``P_brk = P_gen − P_idle``, ``P_l,DC = P_hold − P_gen``,
where ``P_gen`` is the plateau the grid power sits on while the drives generate (the rectifier
clamps it there).  Robust to noise: plateaus are medians; the noise level is the MAD of the HOLD
samples, and ``P_gen`` is the median of the MOTION samples within 3 σ of the lowest MOTION level,
the window shifted onto that plateau until it settles.

Arm side (a UR RTDE log): the torque constants from the controller's set points and the constant
arm power with the copper losses from the measured arm power, each a bounded, guarded fit
(:func:`viaopt.identify.lsq.bounded_lsq`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .lsq import COND_MAX, bounded_lsq


@dataclass(frozen=True)
class IdentifyResult:
    """Identified powers [W] (the ``viaopt identify --json`` fields)."""

    P_idle_W: float
    P_hold_W: float
    P_gen_W: float
    P_l_grid_W: float
    P_l_DC_W: float
    P_brk_W: float

    def as_dict(self) -> dict:
        """The six powers [W] by name (docs/json.md)."""
        return dict(self.__dict__)


def identify_powers(p_grid, phase) -> IdentifyResult:
    """Identify P_l,grid, P_l,DC, P_brk [W] from grid power samples and their phases.

    Parameters
    ----------
    p_grid : (N,)
        Grid power [W].
    phase : (N,) of str
        ``IDLE``, ``HOLD`` or ``MOTION`` per sample (case and blanks ignored); all three needed.

    Returns
    -------
    IdentifyResult
        The plateaus ``P_idle_W``, ``P_hold_W``, ``P_gen_W`` and the model's three constants [W].
    """
    p = np.asarray(p_grid, dtype=float)
    ph = np.asarray([str(x).strip().upper() for x in phase])
    for name in ("IDLE", "HOLD", "MOTION"):
        if not np.any(ph == name):
            raise InputError(f"identify: the measurement has no {name} samples (phases IDLE, HOLD and MOTION needed)")
    p_idle = float(np.median(p[ph == "IDLE"]))
    hold = p[ph == "HOLD"]
    p_hold = float(np.median(hold))
    sigma = 1.4826 * float(np.median(np.abs(hold - p_hold))) + 1e-9
    mot = np.sort(p[ph == "MOTION"])
    p_gen = float(mot[max(int(0.02 * mot.size), 0)])
    for _ in range(20):  # shift the window's centre onto the plateau (the noise biases the start low)
        plateau = mot[np.abs(mot - p_gen) <= 3 * sigma]
        if not plateau.size:
            break
        new = float(np.median(plateau))
        if abs(new - p_gen) < 1e-6 * max(1.0, abs(new)):
            break
        p_gen = new
    return IdentifyResult(P_idle_W=p_idle, P_hold_W=p_hold, P_gen_W=p_gen, P_l_grid_W=p_idle,
                          P_l_DC_W=p_hold - p_gen, P_brk_W=p_gen - p_idle)


def detect_phases(t, p_grid, min_run_s: float = 0.5, window_s: float = 0.1) -> np.ndarray:
    """IDLE / HOLD / MOTION per sample from grid power alone.

    Standstills are runs of at least ``min_run_s`` where the power stays within 4 σ of the run's
    median (σ from the median absolute deviation of sample-to-sample differences).  The lowest
    standstill level is IDLE, the highest HOLD (``P_hold > P_gen > P_idle``); runs at other levels
    (a long generator plateau) and everything else are MOTION.

    Parameters
    ----------
    t, p_grid : (N,)
        Time [s] and grid power [W].
    min_run_s : float
        Shortest standstill [s].
    window_s : float
        Width of the median filter the runs are found on [s].

    Raises
    ------
    InputError
        Without two standstill levels (IDLE and HOLD) in the trace.
    """
    t = np.asarray(t, float)
    p = np.asarray(p_grid, float)
    d = np.diff(p)
    sigma = 1.4826 * float(np.median(np.abs(d - np.median(d)))) / np.sqrt(2) + 1e-9
    h = float(np.median(np.diff(t)))
    w = max(3, int(round(window_s / h)))
    from scipy.ndimage import median_filter

    smooth = median_filter(p, size=w, mode="nearest")
    runs = []
    k = 0
    while k < p.size:
        j = k
        while j + 1 < p.size and abs(smooth[j + 1] - smooth[k]) <= 4 * sigma:
            j += 1
        if t[j] - t[k] >= min_run_s:
            runs.append((k, j, float(np.median(p[k:j + 1]))))
        k = j + 1
    ph = np.full(p.size, "MOTION", dtype=object)
    if len(runs) < 2:
        raise InputError("identify: cannot detect IDLE and HOLD standstills in the power trace; add a phase column")
    levels = [r[2] for r in runs]
    lo, hi = min(levels), max(levels)
    tol = max(6 * sigma, 0.02 * (hi - lo))
    if hi - lo <= tol:
        raise InputError("identify: only one standstill level found (need both IDLE and HOLD); add a phase column")
    for a, b, lev in runs:
        if abs(lev - lo) <= tol:
            ph[a:b + 1] = "IDLE"
        elif abs(lev - hi) <= tol:
            ph[a:b + 1] = "HOLD"
    return ph


# --------------------------------------------------------------------------- arm-side (UR RTDE) fits

#: a torque constant whose relative standard error exceeds this is not identified [-]
KT_MAX_REL_SE = 0.15
#: the torque-constant fit's condition limit [-]: higher than :data:`COND_MAX`, since its model is
#: the controller's own computation (set point = model torque / k + feed-forward), nearly exact, so
#: an ill-conditioned regressor amplifies little model error (its noise is in ``rel_se``)
KT_COND_MAX = 1000.0


@dataclass(frozen=True)
class TorqueConstantFit:
    """One axis' torque constant from the controller's own set points.

    ``k_joint_Nm_per_A`` [N·m/A, joint side] and ``k_motor_Nm_per_A`` (= joint / gear ratio) [N·m/A],
    ``rel_se`` its relative standard error [-], ``r2`` of the fit [-]; ``identified`` False with the
    ``reason`` when the log does not determine it (then the k fields are NaN).  ``speed_range_rad_s``
    and ``torque_range_Nm`` are the ranges of ``|q̇|`` [rad/s] and ``target_moment`` [N·m] fitted.
    """

    axis: str
    k_joint_Nm_per_A: float
    k_motor_Nm_per_A: float
    rel_se: float
    r2: float
    identified: bool
    reason: str | None = None
    speed_range_rad_s: tuple[float, float] = (float("nan"), float("nan"))  # |q̇| fitted [rad/s]
    torque_range_Nm: tuple[float, float] = (float("nan"), float("nan"))    # target_moment fitted [N·m]
    condition: float = float("nan")                                       # scaled regressor's [-]
    not_identified: tuple[str, ...] = ()                                  # of 1/k, c_c, c_v, c_0


def fit_torque_constants(axes: list[str], gear_ratio, qd, target_moment, target_current,
                         smoothing_rad_s: float = 0.5, base_k_motor=None,
                         cond_max: float = KT_COND_MAX) -> list[TorqueConstantFit]:
    """Torque constants from ``target_current = target_moment / k + c_c sgn(ω) + c_v q̇ + c_0`` per axis.

    The controller's current set point is its model torque divided by the joint-side torque constant
    plus its own friction feed-forward (Coulomb and viscous, in A); a plain ratio
    ``target_moment/target_current`` is therefore biased wherever friction is comparable to the
    torque, and the least-squares fit with the friction terms is used instead.

    Parameters
    ----------
    axes : list of str
        Axis names, length n.
    gear_ratio : (n,)
        ``u_G`` [-]; ``k_motor = k_joint / u_G``.
    qd, target_moment, target_current : (N, n)
        Joint velocities [rad/s], the controller's model torques [N·m, joint side], its current set
        points [A].
    smoothing_rad_s : float
        Motor speed of the smooth sign ``tanh(ω/…)`` of the feed-forward [rad/s].
    base_k_motor : (n,), optional
        The starting file's motor torque constants [N·m/A] (0 or NaN: none).
    cond_max : float
        Largest acceptable condition number of the scaled regressor [-].
    """
    qd, tm, tc = (np.asarray(x, float) for x in (qd, target_moment, target_current))
    u = np.asarray(gear_ratio, float)
    kb = np.full(len(axes), np.nan) if base_k_motor is None else np.asarray(base_k_motor, float)
    out = []
    nan = float("nan")
    for i, name in enumerate(axes):
        w = u[i] * qd[:, i]
        X = np.column_stack([tm[:, i], np.tanh(w / smoothing_rad_s), qd[:, i], np.ones_like(w)])
        y = tc[:, i]
        ok = np.all(np.isfinite(X), axis=1) & np.isfinite(y)
        X, y = X[ok], y[ok]
        speed = (float(np.min(np.abs(qd[ok, i]))), float(np.max(np.abs(qd[ok, i])))) if y.size else (nan, nan)
        torque = (float(np.min(X[:, 0])), float(np.max(X[:, 0]))) if y.size else (nan, nan)
        if y.size < 8:
            out.append(TorqueConstantFit(name, nan, nan, nan, nan, False, f"only {y.size} samples",
                                         speed_range_rad_s=speed, torque_range_Nm=torque))
            continue
        base_a = 1.0 / (kb[i] * u[i]) if kb[i] > 0 else nan
        fit = bounded_lsq(X, y, ("1/k", "c_c", "c_v", "c_0"), [0.0, 0.0, 0.0, -np.inf], [np.inf] * 4,
                          [base_a, 0.0, 0.0, 0.0], keep_order=("1/k", "c_0", "c_v", "c_c"),
                          cond_max=cond_max, strict=("1/k",))
        a, sa = fit.value[0], fit.se[0]
        rel = float(sa / abs(a)) if a != 0 and fit.identified[0] else float("inf")
        if not fit.identified[0]:
            reason = "1/k " + dict(fit.not_identified)["1/k"]
        elif not a > 0:
            reason = "target_current does not rise with target_moment (slope on its bound 0 A/N·m)"
        elif rel > KT_MAX_REL_SE:
            reason = (f"target_moment varies too little (std {np.std(X[:, 0]):.3g} N·m): relative standard "
                      f"error {100 * rel:.0f} % > {100 * KT_MAX_REL_SE:.0f} %")
        else:
            reason = None
        k = 1.0 / a if reason is None else nan
        out.append(TorqueConstantFit(name, k, k / u[i], rel, fit.r2, reason is None, reason, speed, torque,
                                     fit.condition, tuple(n for n, _ in fit.not_identified)))
    return out


#: a copper-loss scale with a larger standard error is not determined by the log (kept) [-]
SCALE_MAX_SE = 0.5


@dataclass(frozen=True)
class ArmPowerFit:
    """Arm-side power balance ``P = P_0 + Σ τ_i ω_i + s Σ R_i (τ_i/k_t,i)²`` fitted to a measurement.

    ``P_const_W`` = ``P_0`` [W] (constant arm electronics and brakes: the arm-side HOLD power without
    copper losses), ``resistance_scale`` ``s`` [-] on the given winding resistances, ``r2`` and
    ``rms_W`` [W] of the power fit, ``P_standstill_W`` the measured power while no axis moves [W]
    (NaN without such samples), ``warning`` when a parameter sits on its bound or is not determined.
    Both are bounded, ``0 ≤ P_0 ≤ max P`` and ``s ≥ 0``; ``condition`` is the condition number of
    the scaled regressor ``[1, Σ R I²]`` [-], ``identified`` names the parameters the log determines
    (one it does not is kept at the starting file's value, ``not_identified`` says why), and
    ``power_range_W`` the measured power range fitted [W].
    """

    P_const_W: float
    resistance_scale: float
    r2: float
    rms_W: float
    P_standstill_W: float
    samples: int
    warning: str | None = None
    condition: float = float("nan")
    identified: tuple[str, ...] = ()
    not_identified: tuple[tuple[str, str], ...] = ()
    P_const_se_W: float = float("nan")
    resistance_scale_se: float = float("nan")
    power_range_W: tuple[float, float] = (float("nan"), float("nan"))


def fit_arm_power(p_measured, p_mech, p_copper_unit, standstill=None, base_P_const_W: float = float("nan"),
                  base_scale: float = 0.0, cond_max: float = COND_MAX) -> ArmPowerFit:
    """Fit ``p_measured = P_0 + p_mech + s · p_copper_unit`` for ``P_0`` [W] and ``s`` [-], bounded.

    ``0 ≤ P_0 ≤ max(p_measured)`` and ``s ≥ 0`` (:func:`bounded_lsq`); when the copper-loss
    regressor is nearly constant (slow motions with long rests: the holding currents dominate, and
    ``Σ R I²`` is nearly collinear with the constant), ``s`` is not determined and kept at
    ``base_scale`` (the starting file's), and ``P_0`` absorbs the mean copper loss; so is an ``s``
    whose standard error exceeds :data:`SCALE_MAX_SE` (a short log).

    Parameters
    ----------
    p_measured : (N,)
        Measured arm power [W] (RTDE voltage × current).
    p_mech : (N,)
        The model's mechanical motor power ``Σ τ ω`` [W] (recuperated on the arm side: coefficient 1).
    p_copper_unit : (N,)
        Copper losses with the starting resistances ``Σ R_i I_i²`` [W].
    standstill : (N,) bool, optional
        Samples where no axis moves (their measured median is reported).
    base_P_const_W : float
        The starting file's constant arm power ``P_l_DC + P_brk`` [W] (kept only when even the
        constant is not determined, e.g. a log of fewer than 2 samples).
    base_scale : float
        The starting file's scale on the resistances [-]: 1 with its copper losses on, 0 without.
    cond_max : float
        Largest acceptable condition number of the scaled regressor [-].
    """
    p, pm, pc = (np.asarray(x, float) for x in (p_measured, p_mech, p_copper_unit))
    y = p - pm
    top = float(np.nanmax(p)) if p.size else 0.0
    args = (np.column_stack([np.ones_like(y), pc]), y, ("P_const_W", "resistance_scale"), [0.0, 0.0],
            [max(top, 1e-9), np.inf], [base_P_const_W, base_scale])
    fit = bounded_lsq(*args, cond_max=cond_max)
    if fit.identified[1] and fit.se[1] > SCALE_MAX_SE:
        fit = bounded_lsq(*args, cond_max=cond_max, fixed={"resistance_scale": (
            f"not determined by the log: {fit.value[1]:.3g} ± {fit.se[1]:.3g} (standard error > {SCALE_MAX_SE:g})")})
    warn = [f"{n}: {why}; kept the robot file's {fit[n]:.4g}" for n, why in fit.not_identified]
    for k, n in enumerate(fit.names):
        if fit.at_bound[k] and fit.identified[k]:
            warn.append(f"{n} fitted on its physical bound ({fit[n]:.4g}; the unbounded fit lies outside)")
    st = np.asarray(standstill, bool) if standstill is not None else np.zeros(p.size, bool)
    ss_tot = float(np.sum((p - p.mean()) ** 2)) or 1e-300  # R² of the power itself, as before
    return ArmPowerFit(P_const_W=fit["P_const_W"], resistance_scale=fit["resistance_scale"],
                       r2=1.0 - p.size * fit.rms**2 / ss_tot,
                       rms_W=fit.rms, P_standstill_W=float(np.median(p[st])) if st.sum() >= 3 else float("nan"),
                       samples=int(p.size), warning="; ".join(warn) or None, condition=fit.condition,
                       identified=tuple(n for k, n in enumerate(fit.names) if fit.identified[k]),
                       not_identified=fit.not_identified, P_const_se_W=float(fit.se[0]),
                       resistance_scale_se=float(fit.se[1]),
                       power_range_W=(float(np.nanmin(p)), top) if p.size else (float("nan"),) * 2)
