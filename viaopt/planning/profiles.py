"""Jerk-limited rest-to-rest profiles (trapezoidal acceleration, "double S").

A :class:`Profile` moves a scalar from 0 to ``distance`` in seven phases of constant jerk
``[+J, 0, −J, 0, −J, 0, +J]`` (Biagiotti & Melchiorri 2008, §3.4, zero boundary velocities):
continuous position, velocity and acceleration, discontinuous jerk.  The time-optimal profile
for limits (V, A, J) is closed-form; its duration is continuous in (distance, V, A, J).

Units are whatever the caller uses (the planner uses the path parameter s ∈ [0, 1], so V is in
1/s, A in 1/s², J in 1/s³).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _native
from ..errors import ProfileLimitError

#: accepted magnitudes of a profile's distance and limits (in the caller's units): inside them the
#: closed form's powers and quotients (A³/J², V J, distance/V) neither overflow nor underflow
LIMIT_RANGE = (1e-60, 1e60)
#: longest profile [s] built (the phase states hold T³): far beyond any plan (the planner caps at 3600 s)
MAX_PROFILE_S = 1e12

_SIGNS = np.array([1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0])


@dataclass(frozen=True)
class Profile:
    """A rest-to-rest double-S profile.

    Attributes
    ----------
    distance : float
        Travelled distance (> 0).
    durations : ndarray, (7,)
        Phase durations [s].
    jerk : float
        Jerk magnitude used [unit/s³].
    v_peak, a_peak : float
        Reached peak velocity and acceleration.
    limits : tuple
        The (V, A, J) limits it was planned with.
    jerks : ndarray, (7,), optional
        Each phase's jerk [unit/s³] where it is not the double S's ``[+J, 0, −J, 0, −J, 0, +J]``
        (a :class:`FilteredProfile`); None: the double S's.
    """

    distance: float
    durations: np.ndarray
    jerk: float
    v_peak: float
    a_peak: float
    limits: tuple[float, float, float]
    jerks: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """Total duration [s] (the seven phases summed as numpy sums them; cached)."""
        d = self.__dict__.get("_dur")
        if d is None:
            d = float(self.durations.sum())
            object.__setattr__(self, "_dur", d)
        return d

    @property
    def boundaries(self) -> np.ndarray:
        """Phase boundary times, shape (8,), from 0 to ``duration`` [s]."""
        return self._state()[0]

    @property
    def setpoint_duration(self) -> float:
        """The planner's setpoint's duration [s]: ``duration`` (no filter between setpoint and motion)."""
        return self.duration

    def _state(self):
        """Per-phase start states, cached: ``(tb, j, p0, v0, a0)`` with ``tb`` (8,) the phase
        boundaries [s] and ``j``, ``p0``, ``v0``, ``a0`` (7,) each phase's jerk and its position,
        velocity and acceleration at the phase start."""
        st = self.__dict__.get("_st")
        if st is None:
            tb = np.empty(8)
            tb[0] = 0.0
            np.cumsum(self.durations, out=tb[1:])
            j = _SIGNS * self.jerk if self.jerks is None else np.asarray(self.jerks, dtype=float)
            # the recurrences in Python floats (the same IEEE operations as on numpy scalars, faster)
            jl, dl = j.tolist(), np.asarray(self.durations, dtype=float).tolist()
            p0, v0, a0 = [], [], []
            p, v, a = 0.0, 0.0, 0.0
            for k in range(7):
                p0.append(p)
                v0.append(v)
                a0.append(a)
                T = dl[k]
                p = p + v * T + a * T * T / 2 + jl[k] * T**3 / 6
                v = v + a * T + jl[k] * T * T / 2
                a = a + jl[k] * T
            st = (tb, j, np.array(p0), np.array(v0), np.array(a0))
            object.__setattr__(self, "_st", st)
        return st

    def _packed(self):
        """``(T, inner, table)``: the duration [s], the 6 inner phase boundaries [s] and the
        phase start states of :meth:`_state` stacked (6, 7) as rows ``tb[:-1], j, a0, v0, p0, a0/2``,
        so that :meth:`at` gathers once per call instead of five times (cached)."""
        pk = self.__dict__.get("_pk")
        if pk is None:
            tb, j, p0, v0, a0 = self._state()
            pk = (float(tb[-1]), tb[1:-1].copy(), np.stack([tb[:-1], j, a0, v0, p0, 0.5 * a0]))
            object.__setattr__(self, "_pk", pk)
        return pk

    def _record(self) -> np.ndarray:
        """The profile as the compiled kernels take it (cached): 50 floats, the duration [s], the
        distance, the 6 inner phase boundaries [s] and the (6, 7) table of :meth:`_packed`."""
        rec = self.__dict__.get("_rec")
        if rec is None:
            T, inner, table = self._packed()
            rec = np.ascontiguousarray(np.concatenate([[T, self.distance], inner, table.ravel()]))
            object.__setattr__(self, "_rec", rec)
        return rec

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration, jerk at times t [s] (clamped: 0 before, distance after).

        ``t`` any shape; each output has its shape.  At a time exactly 0 every output is 0, at
        ``duration`` or later the position is ``distance`` and the rest 0.
        """
        T, inner, table = self._packed()
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            return tuple(x[0] for x in self.at(t.reshape(1)))
        inside = t.size == 0 or bool(t.min() > 0.0 and t.max() < T)
        tc = t if inside else np.minimum(np.maximum(t, 0.0), T)
        k = np.searchsorted(inner, tc, side="right")  # phase index 0..6
        rows = np.take(table, k, axis=1)
        jj = rows[1]
        pp, vv, aa = _phase_polynomials(rows, tc)
        if not inside:  # some samples clamped (or not numbers)
            out = ~((t > 0.0) & (t < T))
            pp[out] = 0.0
            pp[t >= T] = self.distance
            vv[out] = 0.0
            aa[out] = 0.0
            jj = np.where(out, 0.0, jj)
        return pp, vv, aa, jj

    def time_at_position(self, p: float) -> float:
        """The time [s] at which the profile reaches position p ∈ [0, distance] (continuous)."""
        if p <= 0.0:
            return 0.0
        if p >= self.distance:
            return self.duration
        return _native.time_at_position(self, p)  # the phase's cubic by safeguarded Newton

    def scaled_in_time(self, lam: float) -> "Profile":
        """The same path stretched in time by ``lam`` (> 1 is slower): limits (V/λ, A/λ², J/λ³)."""
        V, A, J = self.limits
        return double_s(self.distance, V / lam, A / lam**2, J / lam**3)

    def setpoint_time_at_position(self, p: float) -> float:
        """When the planner's setpoint reaches position p [s]: :meth:`time_at_position` (no filter
        between the setpoint and the motion)."""
        return self.time_at_position(p)

    def shaped_by(self) -> str:
        """The kinematic limit that shapes the profile: ``"velocity"`` (it cruises), ``"acceleration"``
        (a constant-acceleration plateau, no cruise) or ``"jerk"`` (neither)."""
        if self.durations[3] > 1e-12:
            return "velocity"
        if self.durations[1] > 1e-12:
            return "acceleration"
        return "jerk"


@dataclass(frozen=True)
class FilteredProfile(Profile):
    """A trapezoidal velocity profile (the planner's setpoint: acceleration A, cruise at V, deceleration
    D) passed through the controller's PTP setpoint filter, a moving average of length ``filter_s``.

    The moving average of a piecewise-constant acceleration is piecewise linear: each acceleration step
    ΔA at time tᵢ becomes a ramp of jerk ΔA / T_f over [tᵢ, tᵢ + T_f].  So the filtered motion is exactly
    a profile of seven constant-jerk phases between the eight times {tᵢ, tᵢ + T_f} (the four steps of the
    trapezoid at 0, T_a, T_a + T_c and T_a + T_c + T_d), with jerk the sum of the ramps active in the
    phase (both where two ramps overlap: a short cruise).  It lasts ``T_f`` longer than the setpoint,
    reaches no higher velocity, acceleration or deceleration, and its jerk is at most (A + D) / T_f.

    Attributes
    ----------
    filter_s : float
        Filter length T_f [s] (KR C4 ``$DEF_FLT_PTP``, read as milliseconds).
    setpoint : tuple of float
        ``(T_a, T_c, A, T_d, D)``: the trapezoid's acceleration, cruise and deceleration durations [s],
        its acceleration and its deceleration (magnitudes).
    """

    filter_s: float = 0.0
    setpoint: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def scaled_in_time(self, lam: float) -> "FilteredProfile":
        """The setpoint stretched in time by ``lam`` (V/λ, A/λ², D/λ²), filtered by the same filter (so the
        motion is not a plain stretch of this one: the filter's length stays)."""
        V, A, _ = self.limits
        D = self.setpoint[4]
        return filtered_trapezoid(self.distance, V / lam, A / lam**2, self.filter_s, deceleration=D / lam**2)

    @property
    def setpoint_duration(self) -> float:
        """The setpoint's duration ``T_a + T_c + T_d`` [s] (the motion's less the filter's length)."""
        Ta, Tc, _, Td, _ = self.setpoint
        return Ta + Tc + Td

    def setpoint_time_at_position(self, p: float) -> float:
        """When the setpoint trapezoid (before the filter) reaches position p ∈ [0, distance] [s]
        (closed form)."""
        Ta, Tc, A, Td, D = self.setpoint
        if p <= 0.0:
            return 0.0
        d = self.distance
        T = Ta + Tc + Td
        if p >= d:
            return T
        up, down = 0.5 * A * Ta * Ta, 0.5 * D * Td * Td  # distances of the two ramps
        if p <= up:
            return math.sqrt(2.0 * p / A)
        if p <= d - down:
            return Ta + (p - up) / (A * Ta)
        return T - math.sqrt(2.0 * max(d - p, 0.0) / D)

    def shaped_by(self) -> str:
        """``"velocity"`` where the setpoint cruises, else ``"acceleration"`` (the jerk is the filter's)."""
        return "velocity" if self.setpoint[1] > 1e-12 else "acceleration"


#: longest PTP setpoint filter accepted [s]
MAX_FILTER_S = 10.0


def filtered_trapezoid(distance: float, V: float, A: float, filter_s: float, axis: str | None = None,
                       deceleration: float | None = None) -> FilteredProfile:
    """The time-optimal trapezoidal setpoint over ``distance`` with limits V, A (and a deceleration D,
    default A; all > 0), through a moving average of length ``filter_s`` [s] (> 0): see
    :class:`FilteredProfile`.

    The setpoint: ``T_a = V/A``, ``T_d = V/D`` and cruise ``T_c = (distance − V²/2A − V²/2D)/V`` where the
    distance allows V, else the triangle with peak ``v = sqrt(2 distance A D / (A + D))``, ``T_a = v/A``,
    ``T_d = v/D``, ``T_c = 0``.  The filtered profile lasts ``T_a + T_c + T_d + filter_s``, continuous in
    every argument.

    Raises
    ------
    ProfileLimitError
        A distance or limit outside :data:`LIMIT_RANGE`, a filter length outside (0, MAX_FILTER_S], or a
        profile longer than :data:`MAX_PROFILE_S`; the message names ``axis`` when given.
    """
    D = A if deceleration is None else deceleration
    lo, hi = LIMIT_RANGE
    if not (lo <= distance <= hi and lo <= V <= hi and lo <= A <= hi and lo <= D <= hi):
        raise _limit_error(distance, V, min(A, D), 1.0, axis)
    if not 0.0 < filter_s <= MAX_FILTER_S:
        where = f"axis {axis}: " if axis else ""
        raise ProfileLimitError(f"{where}PTP filter length {filter_s!r} s: must be in (0, {MAX_FILTER_S:g}] s")
    ramps = 0.5 * V * V * (1.0 / A + 1.0 / D)  # distance of both ramps at V
    if distance >= ramps:
        Ta, Td = V / A, V / D
        Tc = (distance - ramps) / V
    else:
        v = math.sqrt(2.0 * distance * A * D / (A + D))
        Ta, Td, Tc = v / A, v / D, 0.0
    Tc = max(Tc, 0.0)
    T = Ta + Tc + Td
    if not T + filter_s <= MAX_PROFILE_S:
        where = f"axis {axis}: " if axis else ""
        raise ProfileLimitError(
            f"{where}a profile over {distance:g} with limits V = {V:g}, A = {A:g} would last "
            f"{T + filter_s:.4g} s, more than {MAX_PROFILE_S:g} s: check the robot's "
            "velocity and acceleration limits and $VEL_AXIS/$ACC_AXIS")
    steps = (0.0, Ta, Ta + Tc, T)
    jumps = (A / filter_s, -A / filter_s, -D / filter_s, D / filter_s)  # each step's ramp jerk
    bounds = sorted(steps + tuple(t + filter_s for t in steps))
    durations = np.diff(bounds)
    np.maximum(durations, 0.0, out=durations)
    jerks = np.zeros(7)
    for k in range(7):
        if durations[k] > 0.0:
            mid = bounds[k] + 0.5 * durations[k]
            jerks[k] = sum(j for t, j in zip(steps, jumps) if t <= mid < t + filter_s)
    # the ramps give the same acceleration on either side of a tie in the bounds: its phase has no length
    prof = FilteredProfile(distance=float(distance), durations=durations, jerk=float(np.abs(jerks).max()),
                           v_peak=0.0, a_peak=0.0, limits=(float(V), float(A), float(max(A, D) / filter_s)),
                           jerks=jerks,
                           filter_s=float(filter_s), setpoint=(float(Ta), float(Tc), float(A), float(Td), float(D)))
    tb, _, _, v0, a0 = prof._state()
    # the peak velocity where the filtered acceleration crosses zero (piecewise linear: inside one phase)
    k = int(np.flatnonzero(np.r_[a0[1:], 0.0] <= 0.0)[0])
    tz = tb[k] + (a0[k] / -jerks[k] if jerks[k] < 0.0 and a0[k] > 0.0 else 0.0)
    object.__setattr__(prof, "v_peak", float(prof.at(min(tz, prof.duration))[1]))
    object.__setattr__(prof, "a_peak", float(np.abs(a0).max()))  # piecewise linear: peaks at phase starts
    return prof


def _phase_polynomials(rows, tc):
    """Position, velocity and acceleration at clamped times ``tc`` from the gathered phase start states
    ``rows`` = (phase start time, jerk, a0, v0, p0, a0/2), each shaped like ``tc`` (constant jerk in
    the phase)."""
    t0, jj, ak, vk, pk, hak = rows
    tau = tc - t0
    jt = jj * tau
    aa = ak + jt
    vv = vk + tau * (ak + 0.5 * jt)
    pp = pk + tau * (vk + tau * (hak + jt / 6.0))
    return pp, vv, aa


def double_s(distance: float, V: float, A: float, J: float, axis: str | None = None) -> Profile:
    """Time-optimal rest-to-rest jerk-limited profile over ``distance`` with limits V, A, J (> 0).

    Closed form (Biagiotti & Melchiorri 2008, eq. 3.30 ff., q̇0 = q̇1 = 0):
    the velocity limit is reached when ``distance ≥ V (T_j + V/A)``-type conditions hold,
    otherwise the cruise phase vanishes; the acceleration limit is reached when
    ``distance ≥ 2 A³/J²``.

    Raises
    ------
    ProfileLimitError
        A distance or limit outside :data:`LIMIT_RANGE` (zero, subnormal, infinite, NaN), or a profile
        longer than :data:`MAX_PROFILE_S`; the message names ``axis`` when given (``"A3"``).
    """
    Tj, Tc, Tv, a_peak, v_peak = double_s_phases(distance, V, A, J, axis)
    d = np.array([Tj, Tc, Tj, Tv, Tj, Tc, Tj])
    return Profile(distance=float(distance), durations=d, jerk=float(J), v_peak=float(v_peak),
                   a_peak=float(a_peak), limits=(float(V), float(A), float(J)))


def double_s_phases(distance: float, V: float, A: float, J: float,
                    axis: str | None = None) -> tuple[float, float, float, float, float]:
    """The closed form of :func:`double_s` without building a :class:`Profile` (for root finding).

    Parameters
    ----------
    distance, V, A, J : float
        Distance and limits as for :func:`double_s`, each in :data:`LIMIT_RANGE` (units of the caller's:
        the planner's path parameter gives 1, 1/s, 1/s², 1/s³).
    axis : str, optional
        The axis the profile is for, named in an error.

    Returns
    -------
    Tj, Tc, Tv, a_peak, v_peak : float
        Jerk-phase, constant-acceleration and cruise durations [s] (the seven phases are
        ``[Tj, Tc, Tj, Tv, Tj, Tc, Tj]``, total ``double_s_duration``), peak acceleration and
        velocity.

    Raises
    ------
    ProfileLimitError
        As :func:`double_s`.
    """
    lo, hi = LIMIT_RANGE
    if not (lo <= distance <= hi and lo <= V <= hi and lo <= A <= hi and lo <= J <= hi):
        raise _limit_error(distance, V, A, J, axis)
    # acceleration phase that reaches V
    if V * J >= A * A:
        Tj = A / J
        Ta = Tj + V / A
    else:
        Tj = math.sqrt(V / J)
        Ta = 2 * Tj
    Tv = distance / V - Ta
    if Tv <= 0.0:
        Tv = 0.0
        if distance >= 2 * A**3 / J**2:
            Tj = A / J
            Ta = 0.5 * (Tj + math.sqrt(Tj * Tj + 4 * distance / A))
        else:
            Tj = (distance / (2 * J)) ** (1.0 / 3.0)
            Ta = 2 * Tj
    a_peak = J * Tj
    v_peak = a_peak * (Ta - Tj)
    Tc = max(Ta - 2 * Tj, 0.0)
    if not Tj + Tc + Tj + Tv + Tj + Tc + Tj <= MAX_PROFILE_S:
        where = f"axis {axis}: " if axis else ""
        raise ProfileLimitError(
            f"{where}a profile over {distance:g} with limits V = {V:g}, A = {A:g}, J = {J:g} would last "
            f"{Tj + Tc + Tj + Tv + Tj + Tc + Tj:.4g} s, more than {MAX_PROFILE_S:g} s: check the robot's "
            "velocity, acceleration and jerk limits and $VEL_AXIS/$ACC_AXIS")
    return Tj, Tc, Tv, a_peak, v_peak


def _limit_error(distance: float, V: float, A: float, J: float, axis: str | None) -> ProfileLimitError:
    """The error for a distance or limit outside :data:`LIMIT_RANGE`, naming the first such and the axis."""
    lo, hi = LIMIT_RANGE
    named = (("distance", "", distance), ("velocity limit V", "1/s", V), ("acceleration limit A", "1/s^2", A),
             ("jerk limit J", "1/s^3", J))
    name, unit, x = next(c for c in named if not lo <= c[2] <= hi)
    x = float(x)
    kind = "NaN" if x != x else "zero" if x == 0 else "negative" if x < 0 else "too small" if x < lo else "too large"
    where = f"axis {axis}: " if axis else ""
    per = f" [{unit} of the travelled distance]" if unit else ""
    return ProfileLimitError(
        f"{where}motion profile {name} = {x!r}{per} is {kind} after the overrides and the normalization: a "
        f"profile needs {lo:g} to {hi:g} (check the robot's limits, $VEL_AXIS/$ACC_AXIS and the distance)")


def double_s_duration(distance: float, V: float, A: float, J: float) -> float:
    """``double_s(distance, V, A, J).duration`` [s], bit for bit, without building the profile."""
    Tj, Tc, Tv, _, _ = double_s_phases(distance, V, A, J)
    # the phases summed in order, as numpy sums the seven durations
    return Tj + Tc + Tj + Tv + Tj + Tc + Tj


@dataclass(frozen=True)
class TimeSyncProfile:
    """Per-axis double-S profiles (each normalized to distance 1) that start and end together.

    The leading axis (longest own time) keeps its time-optimal profile; every other axis gets the
    profile with its own acceleration and jerk limits and the velocity limit lowered (continuous
    root finding) so that it takes exactly as long.  Unlike phase synchronization the path is
    not a straight line in joint space.  ``at(t)`` returns arrays of shape (N, n).
    """

    profiles: tuple
    lead: int

    @property
    def distance(self) -> float:
        return 1.0

    @property
    def duration(self) -> float:
        return self.profiles[self.lead].duration

    @property
    def durations(self) -> np.ndarray:
        """Phase durations of the leading axis' profile."""
        return self.profiles[self.lead].durations

    @property
    def setpoint_duration(self) -> float:
        """The leading axis' setpoint's duration [s] (:attr:`Profile.setpoint_duration`)."""
        return self.profiles[self.lead].setpoint_duration

    @property
    def boundaries(self) -> np.ndarray:
        """Union of every axis' phase boundaries [s]."""
        return np.unique(np.concatenate([p.boundaries for p in self.profiles if p is not None]))

    def _stacked(self):
        """The moving axes' :meth:`Profile._packed` tables stacked (cached): ``(axes (m,), T (m, 1),
        inner (m, 6), table (6, m·7), distance (m, 1))``, the table's column ``7 i + k`` phase k of
        moving axis i."""
        st = self.__dict__.get("_stk")
        if st is None:
            axes = np.array([i for i, p in enumerate(self.profiles) if p is not None], dtype=np.intp)
            packed = [self.profiles[i]._packed() for i in axes]
            T = np.array([[pk[0]] for pk in packed])
            inner = np.stack([pk[1] for pk in packed])
            table = np.concatenate([pk[2] for pk in packed], axis=1)
            dist = np.array([[self.profiles[i].distance] for i in axes])
            st = (axes, T, inner, table, dist)
            object.__setattr__(self, "_stk", st)
        return st

    def at(self, t):
        """Per-axis position, velocity, acceleration, jerk at times t (N,) [s], each (N, n): every
        axis as :meth:`Profile.at` (the same arithmetic, the axes in one pass); 0 for still axes."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = len(self.profiles)
        axes, T, inner, table, dist = self._stacked()
        m = axes.size
        out = [np.zeros((t.size, n)) for _ in range(4)]
        if m == 0:
            return tuple(out)
        tt = np.broadcast_to(t[None, :], (m, t.size))  # axis-major (m, N)
        tc = np.minimum(np.maximum(tt, 0.0), T)
        k = np.empty((m, t.size), dtype=np.intp)
        for i in range(m):
            k[i] = np.searchsorted(inner[i], tc[i], side="right") + 7 * i  # column of the phase
        rows = np.take(table, k, axis=1)  # (6, m, N)
        jj = rows[1]
        pp, vv, aa = _phase_polynomials(rows, tc)
        outside = ~((tt > 0.0) & (tt < T))
        if outside.any():
            pp = np.where(outside, 0.0, pp)
            pp = np.where(tt >= T, dist, pp)
            vv = np.where(outside, 0.0, vv)
            aa = np.where(outside, 0.0, aa)
            jj = np.where(outside, 0.0, jj)
        for o, v in zip(out, (pp, vv, aa, jj)):
            o[:, axes] = v.T
        return tuple(out)

    def time_at_position(self, p: float) -> float:
        """When the leading axis reaches the share p of its travel [s]."""
        return self.profiles[self.lead].time_at_position(p)

    def setpoint_time_at_position(self, p: float) -> float:
        """When the leading axis' setpoint reaches the share p of its travel [s]
        (:meth:`Profile.setpoint_time_at_position`)."""
        return self.profiles[self.lead].setpoint_time_at_position(p)

    def shaped_by(self) -> str:
        """The kinematic limit that shapes the leading axis' profile (:meth:`Profile.shaped_by`)."""
        return self.profiles[self.lead].shaped_by()

    def scaled_in_time(self, lam: float) -> "TimeSyncProfile":
        return TimeSyncProfile(tuple(p.scaled_in_time(lam) if p is not None else None for p in self.profiles),
                               self.lead)


def time_synchronized(V, A, J, moving, filter_s: float = 0.0) -> TimeSyncProfile:
    """Time-synchronized profiles for per-axis normalized limits V, A, J (arrays, 1/s^k); with a PTP
    setpoint filter (``filter_s`` > 0 [s]) each axis' setpoint is a trapezoid (J unused), the slower ones'
    cruise velocity lowered in closed form (:func:`_trapezoid_velocity_for_duration`) so that every
    setpoint lasts the leading one's, each filtered (:func:`filtered_trapezoid`)."""
    if filter_s > 0.0:
        return _time_synchronized_filtered(V, A, moving, filter_s)
    own = [double_s(1.0, V[i], A[i], J[i], f"A{i + 1}") if moving[i] else None for i in range(len(V))]
    T = max(p.duration for p in own if p is not None)
    lead = int(np.argmax([p.duration if p is not None else -1.0 for p in own]))
    out = []
    for i, p in enumerate(own):
        if p is None or i == lead or p.duration >= T * (1 - 1e-12):
            out.append(p)
            continue
        vi = _velocity_for_duration(T, float(A[i]), float(J[i]), float(V[i]))
        out.append(double_s(1.0, vi, A[i], J[i], f"A{i + 1}"))
    return TimeSyncProfile(tuple(out), lead)


def _time_synchronized_filtered(V, A, moving, filter_s: float) -> TimeSyncProfile:
    """:func:`time_synchronized` with the setpoint filter."""
    own = [filtered_trapezoid(1.0, V[i], A[i], filter_s, f"A{i + 1}") if moving[i] else None for i in range(len(V))]
    lead = int(np.argmax([p.setpoint_duration if p is not None else -1.0 for p in own]))
    T = own[lead].setpoint_duration
    out = []
    for i, p in enumerate(own):
        if p is None or i == lead or p.setpoint_duration >= T * (1 - 1e-12):
            out.append(p)
            continue
        v = _trapezoid_velocity_for_duration(T, float(A[i]))
        out.append(filtered_trapezoid(1.0, min(v, float(V[i])), A[i], filter_s, f"A{i + 1}"))
    return TimeSyncProfile(tuple(out), lead)


def _trapezoid_velocity_for_duration(T: float, A: float) -> float:
    """The cruise velocity at which the rest-to-rest trapezoid over 1 with acceleration A lasts T [s]
    (T at least the triangle's 2/√A): the smaller root of ``v²/A − T v + 1 = 0`` (``T = 1/v + v/A``),
    written without cancellation as ``2 / (T + sqrt(T² − 4/A))``."""
    disc = max(T * T - 4.0 / A, 0.0)
    return 2.0 / (T + math.sqrt(disc))


def _velocity_for_duration(T: float, A: float, J: float, v_hi: float) -> float:
    """The velocity limit v ∈ (1/T, v_hi) at which ``double_s(1, v, A, J)`` lasts T [s], for a T
    longer than the profile at v_hi lasts.

    The root lies where the profile cruises: there the duration ``T_a(v) + 1/v`` (``T_a = A/J +
    v/A`` for ``v J ≥ A²``, else ``2 sqrt(v/J)``) is strictly decreasing in v.  Newton's method from
    the closed form of the first branch, safeguarded by bisection in the bracket, to rounding
    (brentq to 1e-13 did the same with ten times the work).
    """
    lo, hi = 1.0 / T, v_hi  # at 1/T the ramps alone make it longer than T
    b = T - A / J
    disc = b * b - 4.0 / A
    v = 2.0 / (b + math.sqrt(disc)) if b > 0.0 and disc >= 0.0 else 0.5 * (lo + hi)
    if not (lo < v < hi):
        v = 0.5 * (lo + hi)
    for _ in range(200):
        Tj, Tc, Tv, _, _ = double_s_phases(1.0, v, A, J)
        g = Tj + Tc + Tj + Tv + Tj + Tc + Tj - T
        if g == 0.0:
            return v
        if g > 0.0:
            lo = v
        else:
            hi = v
        vn = 0.5 * (lo + hi)
        if Tv > 0.0:
            dg = (1.0 / A if v * J >= A * A else 1.0 / math.sqrt(v * J)) - 1.0 / (v * v)
            if dg < 0.0 and lo < v - g / dg < hi:
                vn = v - g / dg
        if abs(vn - v) <= 1e-15 * v or hi - lo <= 1e-15 * v:
            return vn
        v = vn
    return v
