"""Motion inputs, trajectories and plan results (plain typed records, Ruckig style).

A controller-style trajectory is a superposition of straight joint-space segments,
``q(t) = q_0 + Σ_k Δq_k s_k(t − t0_k)``, each ``s_k`` a jerk-limited profile from 0 to 1.
Without approximation the segments follow each other; with ``C_PTP`` the next one starts
before the previous one has ended and their motions add up (the blend).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol, Sequence

import numpy as np

from ..modes import PHASE_TEXT, Phase
from ..robot import dynamics as dyn
from .. import _native
from .profiles import Profile, TimeSyncProfile

MOTION, HOLD, IDLE = Phase.MOTION, Phase.HOLD, Phase.IDLE

# Bounds on what one plan may ask for, so absurd inputs fail fast instead of exhausting memory or time.
MAX_MOTIONS = 10_000  # motions in one chain
MAX_MOTION_S = 3600.0  # duration of one motion [s] (e.g. an override of 1e-3 % gives hours)
MAX_HOLD_S = 3600.0  # one WAIT SEC hold [s]
MAX_SAMPLES = 2_000_000  # samples of one trajectory (memory: ~1 kB per sample in the evaluation)


def check_motions(start, motions: Sequence[Motion]) -> None:
    """Validate a planner's inputs: :class:`~viaopt.errors.InputError` naming the motion and value.

    Start and targets finite with one value per axis; ``vel_percent``/``acc_percent`` in (0, 100];
    ``cptp_percent`` finite; ``0 <= hold_s <= MAX_HOLD_S``; at most ``MAX_MOTIONS`` motions.
    """
    from ..errors import InputError

    q0 = np.asarray(start, dtype=float)
    if q0.ndim != 1 or not np.all(np.isfinite(q0)):
        raise InputError(f"start configuration {q0.tolist()}: must be finite, one value per axis")
    if len(motions) > MAX_MOTIONS:
        raise InputError(f"{len(motions)} motions in one chain: at most {MAX_MOTIONS} are planned")
    if _motions_valid(q0, motions):  # every motion at once; the loop below names the first bad one
        return
    for k, m in enumerate(motions):
        def where(k=k, m=m):
            return f"line {m.line}" if m.line is not None else f"motion {k + 1} of the chain"

        tq = np.asarray(m.target, dtype=float)
        if tq.shape != q0.shape or not np.isfinite(tq).all():
            raise InputError(f"{where()}: target must be finite, {q0.size} joint values")
        for name, val in (("vel_percent", m.vel_percent), ("acc_percent", m.acc_percent)):
            v = np.asarray(val, dtype=float)
            if v.shape != q0.shape:
                v = np.broadcast_to(v, q0.shape)
            if not (v.size == 0 or (v.min() > 0.0 and v.max() <= 100.0)):  # NaN fails both
                raise InputError(f"{where()}: {name} = {np.asarray(val).tolist()}: must be in (0, 100] %")
        if not math.isfinite(m.cptp_percent):
            raise InputError(f"{where()}: cptp_percent = {m.cptp_percent}: must be finite")
        if not 0.0 <= m.hold_s <= MAX_HOLD_S:
            raise InputError(f"{where()}: the hold after the motion (WAIT SEC) = {m.hold_s:g} s: must be in "
                             f"[0, {MAX_HOLD_S:g}] s")


def _motions_valid(q0: np.ndarray, motions: Sequence[Motion]) -> bool:
    """Whether every motion passes :func:`check_motions`, checked on the stacked settings (a few array
    operations for the whole chain instead of a few per motion); False also where the settings do not
    stack (the per-motion checks then decide)."""
    if not motions:
        return True
    n = q0.size
    try:
        T = np.array([m.target for m in motions], dtype=float)
        V = np.array([m.vel_percent for m in motions], dtype=float)
        A = np.array([m.acc_percent for m in motions], dtype=float)
    except (ValueError, TypeError):
        return False
    shape = (len(motions), n)
    if T.shape != shape or V.shape != shape or A.shape != shape or not np.isfinite(T).all():
        return False
    if not (V.min() > 0.0 and V.max() <= 100.0 and A.min() > 0.0 and A.max() <= 100.0):  # NaN fails
        return False
    return all(math.isfinite(m.cptp_percent) and 0.0 <= m.hold_s <= MAX_HOLD_S for m in motions)


def piecewise_times(events, dt: float, still=()) -> np.ndarray:
    """Sample times [s]: every piece between consecutive (sorted, unique) events gets
    ``ceil(length/dt)`` equal intervals, so samples are locked to the events.

    ``still``: ``(t0, t1)`` intervals [s] in which the robot stands still (holds): a piece inside one
    gets a single interval, since every sampled quantity is constant there and the piecewise-linear
    energy integral of a constant is exact with its two ends (an hour's hold costs two samples, not
    900 000)."""
    ev = np.asarray(events, dtype=float).ravel()
    if not (ev.size < 2 or bool(np.all(ev[1:] > ev[:-1]))):  # (already sorted and unique: as is)
        ev = np.unique(ev)
    if ev.size < 2:
        return ev
    if not (math.isfinite(dt) and dt > 0) or not np.all(np.isfinite(ev)):
        from ..errors import InputError

        raise InputError(f"sample spacing dt = {dt} s and event times must be finite and positive")
    lengths = np.diff(ev)
    standing = np.zeros(lengths.shape, dtype=bool)  # pieces inside a hold: one interval each
    for t0, t1 in still:
        standing |= (ev[:-1] >= t0) & (ev[1:] <= t1)
    total = float(np.sum(np.where(standing, 1.0, np.ceil(lengths / dt))))
    if total > MAX_SAMPLES:
        from ..errors import PlanningError

        raise PlanningError(f"a {ev[-1] - ev[0]:.6g} s trajectory at dt = {dt:g} s needs {total:.3g} samples: at most "
                            f"{MAX_SAMPLES} are evaluated (use a larger dt or shorter holds)")
    counts = np.maximum(1, np.ceil(lengths / dt - 1e-9).astype(int))
    counts[standing] = 1
    # sample j of piece i (of c_i intervals) at ev_i + L_i (j / c_i), all pieces at once
    piece = np.repeat(np.arange(counts.size), counts)
    c = counts[piece]
    j = np.arange(piece.size) - (np.cumsum(counts) - counts)[piece]
    out = np.empty(piece.size + 1)
    np.add(ev[:-1][piece], lengths[piece] * (j / c), out=out[:-1])
    out[-1] = ev[-1]
    if np.any(out[1:] < out[:-1]):  # rounding at a piece's end (never seen): order as a sort would
        out.sort()
    return out


def profile_bank(profiles, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Profiles as the compiled kernels take them: ``bank`` (P, 50), one :meth:`Profile._record` per
    distinct profile, and ``pidx`` (S, n) int64, the record of each profile's axis (one for every axis of
    a phase-synchronous :class:`Profile`, each axis' own for a :class:`TimeSyncProfile`, −1 for its still
    axes)."""
    records: list = []
    index: dict = {}

    def record(p) -> int:
        if p is None:
            return -1
        if id(p) not in index:
            index[id(p)] = len(records)
            records.append(p._record())
        return index[id(p)]

    pidx = np.array([[record(p.profiles[i]) for i in range(n)] if isinstance(p, TimeSyncProfile)
                     else [record(p)] * n for p in profiles], dtype=np.int64).reshape(len(profiles), n)
    bank = np.ascontiguousarray(np.array(records, dtype=float).reshape(-1, 50))
    return bank, pidx


def hold_phases(t, holds) -> np.ndarray:
    """MOTION, or HOLD inside any ``(t0, t1)`` of ``holds`` (ends included), for times t [s].

    A text array (``<U6``, as :mod:`viaopt.modes` promises, each element equals its
    :class:`~viaopt.modes.Phase`), which numpy compares without a Python call per sample.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    ph = np.full(t.shape, PHASE_TEXT[MOTION], dtype="<U6")
    for a, b in holds:
        ph[(t >= a) & (t <= b)] = PHASE_TEXT[HOLD]
    return ph


#: why a motion whose target is its start is not optimized (the planner times it as 0 s)
ZERO_LENGTH_MESSAGE = "zero-length motion (its target is its start): timed as 0 s, nothing to optimize"


@dataclass(frozen=True)
class Motion:
    """One PTP motion to a joint target with the settings in force.

    Attributes
    ----------
    target : ndarray, (n,)
        Joint target [rad] in the robot's convention.
    vel_percent, acc_percent : ndarray, (n,)
        ``$VEL_AXIS[i]`` and ``$ACC_AXIS[i]`` [% of machine data], in (0, 100].
    approximate : bool
        ``C_PTP``: the next motion may start before this target is reached.
    cptp_percent : float
        ``$APO.CPTP`` [%] in [1, 100]: the blend may start when the remaining distance is
        this share of half the motion's distance (100 % = half way).
    hold_s : float
        ``WAIT SEC`` after the motion [s] (robot in HOLD; no approximation across it).
    line : int or None
        Source line of the motion in the program, for reports.
    """

    target: np.ndarray
    vel_percent: np.ndarray
    acc_percent: np.ndarray
    approximate: bool = False
    cptp_percent: float = 100.0
    hold_s: float = 0.0
    line: int | None = None


def motion(target, vel=100.0, acc=100.0, approximate=False, cptp=100.0, hold_s=0.0, line=None, n=None) -> Motion:
    """Convenience constructor: scalar or per-axis percentages broadcast to n axes."""
    target = np.asarray(target, dtype=float)
    n = n or target.size
    return Motion(target=target, vel_percent=np.broadcast_to(np.asarray(vel, float), (n,)).copy(),
                  acc_percent=np.broadcast_to(np.asarray(acc, float), (n,)).copy(),
                  approximate=bool(approximate), cptp_percent=float(cptp), hold_s=float(hold_s), line=line)


@dataclass(frozen=True)
class Segment:
    """A straight joint-space segment ``q_start + s(t − t0) Δq`` with a double-S profile in s."""

    q_start: np.ndarray
    dq: np.ndarray
    profile: Profile
    t0: float
    motion_index: int
    coeffs: Any = None  # LineCoefficients of the segment's line (fast dynamics), optional

    @property
    def t_end(self) -> float:
        """End time [s]."""
        return self.t0 + self.profile.duration


@dataclass(frozen=True)
class Hold:
    """A standstill in HOLD (``WAIT SEC``) from ``t0`` to ``t1`` [s] at configuration ``q``."""

    t0: float
    t1: float
    q: np.ndarray


class Trajectory(Protocol):
    """What every planner returns: a continuous-time joint trajectory.

    ``duration`` [s]; ``at(t)`` gives q [rad], qd [rad/s], qdd [rad/s²], each (N, n);
    ``sample_times(dt)`` a sample grid with spacing at most dt [s]; ``phase(t)`` the
    operating phase of each sample (MOTION or HOLD).
    """

    duration: float
    n_axes: int

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def sample_times(self, dt: float) -> np.ndarray: ...

    def phase(self, t) -> np.ndarray: ...


@dataclass(frozen=True)
class SegmentTrajectory:
    """Superposition of segments plus holds: the controller emulation's output.

    Attributes
    ----------
    q0 : ndarray, (n,)
        Start configuration [rad].
    segments : tuple of Segment
    holds : tuple of Hold
    duration : float
        End of the last segment or hold [s].
    """

    q0: np.ndarray
    segments: tuple[Segment, ...]
    holds: tuple[Hold, ...] = ()
    duration: float = 0.0

    @property
    def n_axes(self) -> int:
        return self.q0.size

    def _segment_ends(self) -> tuple[tuple[float, np.ndarray | float], ...]:
        """Per segment ``(T, s_end)`` (cached): the time [s] after its start from which every axis'
        profile has ended (the last profile boundary) and the profile's value from then on (its
        distance, or per-axis distances, 0 for an axis that does not move)."""
        ends = self.__dict__.get("_ends")
        if ends is None:
            ends = []
            for seg in self.segments:
                prof = seg.profile
                T = float(prof.boundaries[-1])
                # a Profile ends at its distance (Profile.at); any other profile is asked
                ends.append((T, prof.distance if isinstance(prof, Profile) else prof.at(np.array([T]))[0][0]))
            ends = tuple(ends)
            object.__setattr__(self, "_ends", ends)
        return ends

    def _kernel_chain(self):
        """The segments as the kernel ``chain_samples`` takes them (cached; :func:`viaopt._native.chain_samples`),
        or None where a kernel cannot evaluate them (no segments, or a profile other than :class:`Profile` and
        :class:`TimeSyncProfile`)."""
        if "_kch" in self.__dict__:
            return self.__dict__["_kch"]
        ch = None
        segs, n = self.segments, self.q0.size
        if segs and all(type(sg.profile) in (Profile, TimeSyncProfile) for sg in segs):
            bank, pidx = profile_bank([sg.profile for sg in segs], n)
            ends = self._segment_ends()
            c = np.ascontiguousarray
            s_end = np.empty((len(segs), n))
            for row, (_, e) in zip(s_end, ends):
                row[:] = e  # a profile's distance on every axis, or per-axis ends
            ch = (bank, c([sg.t0 for sg in segs], dtype=float), c([sg.dq for sg in segs], dtype=float), pidx,
                  c(self.q0, dtype=float), len(segs), n, c([T for T, _ in ends], dtype=float),
                  c([sg.t_end for sg in segs], dtype=float), s_end,
                  c([isinstance(sg.profile, Profile) for sg in segs], dtype=np.uint8))
        object.__setattr__(self, "_kch", ch)
        return ch

    def _evaluate(self, t: np.ndarray, jerk: bool):
        """q, qd, qdd (and jerk, or None) at sorted times t (N,) [s], and per segment the samples
        ``[a, e)`` where its profile was evaluated with the values ``(s, ṡ, s̈, s⃛)`` there.

        Each segment's profile is evaluated only from the first sample after its start (``a``)
        up to the first one at which both every axis' profile has ended and ``t ≥ t_end`` (``e``);
        from ``e`` on the segment adds its end position.  The sums are taken in segment order,
        so the numbers are those of evaluating every profile at every sample (the terms skipped
        are zeros).  Without jerk the planner's trajectories are evaluated compiled
        (:func:`viaopt._native.chain_samples`, the same numbers).
        """
        N, n = t.size, self.q0.size
        # built axis-major, (derivative, axis, sample), so that every update runs along samples
        K = 4 if jerk else 3
        out = np.zeros((K, n, N))
        out[0] = self.q0[:, None]
        dqs = [seg.dq[None, :, None] for seg in self.segments]
        spans = []
        for seg, dq, (T, s_end) in zip(self.segments, dqs, self._segment_ends()):
            tau = t - seg.t0
            a = int(np.searchsorted(tau, 0.0, side="right"))  # first sample inside (t > t0)
            e = max(a, int(np.searchsorted(tau, T, side="left")), int(np.searchsorted(t, seg.t_end, side="left")))
            vals = seg.profile.at(tau[a:e]) if e > a else None
            if vals is not None:
                v = np.stack(vals[:K])  # (K, m): one profile for all axes; (K, m, n): per axis
                out[:, :, a:e] += (v[:, None, :] if v.ndim == 2 else v.transpose(0, 2, 1)) * dq
            if e < N:
                out[0, :, e:] += (s_end * seg.dq)[:, None]
            spans.append((a, e, vals))
        out = out.transpose(0, 2, 1).copy()  # (K, N, n), each (N, n) block C-ordered
        return out[0], out[1], out[2], (out[3] if jerk else None), spans

    @staticmethod
    def _sorted(t) -> tuple[np.ndarray, np.ndarray | None]:
        """Times as a sorted 1-D float array [s], and the permutation that sorted them (None if
        they already were)."""
        t = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        if t.size < 2 or bool(np.all(t[1:] >= t[:-1])):
            return t, None
        order = np.argsort(t, kind="stable")
        return t[order], order

    @staticmethod
    def _unsort(order, *arrays):
        """Undo :meth:`_sorted` on per-sample arrays (rows)."""
        if order is None:
            return arrays
        out = []
        for x in arrays:
            y = np.empty_like(x)
            y[order] = x
            out.append(y)
        return tuple(out)

    def at_full(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd, jerk at times t [s], each (N, n)."""
        ts, order = self._sorted(t)
        q, qd, qdd, qddd, _ = self._evaluate(ts, jerk=True)
        return self._unsort(order, q, qd, qdd, qddd)

    def at(self, t):
        """q [rad], qd [rad/s], qdd [rad/s²] at times t [s], each (N, n)."""
        ts, order = self._sorted(t)
        q, qd, qdd, _, _ = _native.chain_samples(self, ts)
        return self._unsort(order, q, qd, qdd)

    def joint_torques(self, robot, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q [rad], qd [rad/s], qdd [rad/s²] and the gear torques ``M q̈ + c + g − τ_cb`` [N·m,
        joint side] at times t [s], each (N, n): the fast exact path energy evaluation uses.

        Where exactly one straight segment moves (``t0 < t < t_end``) and it carries its line's
        :class:`~viaopt.robot.dynamics.LineCoefficients`, the torque is ``A(s) s̈ + B(s) ṡ² + G(s)``
        (exact on the line up to the tables' interpolation); elsewhere (blends, per-axis profiles,
        segments without tables) Pinocchio's RNEA in one batched call, and gravity alone at rest
        (once per run of equal configurations, e.g. a hold).
        """
        ts, order = self._sorted(t)
        q, qd, qdd, _, spans = _native.chain_samples(self, ts)
        N = ts.size
        bounds = []
        count = np.zeros(N + 1, dtype=int)
        for seg, (a, _, _) in zip(self.segments, spans):
            b = max(a, int(np.searchsorted(ts, seg.t_end, side="left")))  # moving: t0 < t < t_end
            bounds.append(b)
            count[a] += 1
            count[b] -= 1
        active = np.cumsum(count[:-1])
        gear = np.empty_like(q)
        done = np.zeros(N, dtype=bool)
        for seg, (a, _, vals), b in zip(self.segments, spans, bounds):
            if seg.coeffs is None or b <= a or vals is None or np.ndim(vals[0]) != 1:  # per-axis profiles: no single
                # path parameter
                continue
            loc = np.flatnonzero(active[a:b] == 1)  # alone on its line there
            if loc.size == 0:
                continue
            if loc[-1] - loc[0] + 1 == loc.size:  # one run (the usual case): slices, no gathers
                loc = slice(int(loc[0]), int(loc[-1]) + 1)
            s, sd, sdd = vals[0][loc], vals[1][loc], vals[2][loc]
            idx = slice(a + loc.start, a + loc.stop) if isinstance(loc, slice) else a + loc
            gear[idx] = _native.line_gear(seg.coeffs, s, sd, sdd)
            done[idx] = True
        # RNEA for the rest, in one batch: at rest gravity (zero rates), elsewhere (blends, per-axis
        # profiles, no tables) in full
        need = np.flatnonzero(~done)
        if need.size:
            still = active[need] == 0
            Q, V, Acc = q[need], qd[need], qdd[need]
            V[still] = 0.0
            Acc[still] = 0.0
            if np.count_nonzero(still) > 2:  # a hold repeats one configuration: once per run of equal rows
                keep = np.ones(need.size, dtype=bool)
                keep[1:] = ~(still[1:] & still[:-1] & np.all(Q[1:] == Q[:-1], axis=1))
                gear[need] = dyn.gear_torques(robot, Q[keep], V[keep], Acc[keep])[np.cumsum(keep) - 1]
            else:
                gear[need] = dyn.gear_torques(robot, Q, V, Acc)
        return self._unsort(order, q, qd, qdd, gear)

    def _raw_events(self) -> np.ndarray:
        """Every time [s] where a profile phase, segment or hold begins or ends, unsorted, repeats kept."""
        ev = [np.array([0.0, self.duration])]
        for seg in self.segments:
            ev.append(seg.t0 + seg.profile.boundaries)
        for h in self.holds:
            ev.append(np.array([h.t0, h.t1]))
        return np.concatenate(ev)

    def events(self) -> np.ndarray:
        """Sorted times [s] where a profile phase, segment or hold begins or ends."""
        ev = np.unique(self._raw_events())
        return ev[(ev >= 0.0) & (ev <= self.duration)]

    def sample_times(self, dt: float = 0.004) -> np.ndarray:
        """Phase-locked sample times [s].

        Each piece between consecutive events gets ``ceil(length/dt)`` equal intervals, so samples
        move continuously with the profile's phase boundaries instead of snapping to a fixed grid; a
        hold, where the robot stands still, gets one (:func:`piecewise_times`).
        """
        if self.holds:
            return piecewise_times(self.events(), dt, still=[(h.t0, h.t1) for h in self.holds])
        return _native.sample_grid(self, dt, MAX_SAMPLES)  # piecewise_times(self.events(), dt)

    def phase(self, t) -> np.ndarray:
        """MOTION or HOLD for each time t [s]."""
        return hold_phases(t, [(h.t0, h.t1) for h in self.holds])


@dataclass(frozen=True)
class MotionReport:
    """What the planner did for one motion.

    Attributes
    ----------
    index : int
        0-based motion index.
    line : int or None
        Source line.
    t_start, t_end : float
        When the motion starts and when the next one starts (or this one ends) [s].
    duration : float
        ``t_end − t_start`` [s].
    leading_axis : int
        1-based axis that sets the kinematic duration.
    limiting_axis : int
        1-based axis at its limit on the final profile (torque axis when torque-limited).
    limit : str
        ``velocity``, ``acceleration``, ``jerk``, or ``torque`` (and how it was met in
        ``adaptation``: ``acceleration-scale`` or ``time-scale``).
    torque_scale : float
        Acceleration scale κ of the dynamic adaptation (1 = none).
    time_scale : float
        Uniform time stretch λ of the dynamic adaptation (1 = none).
    max_torque_ratio : float
        Largest |motor torque|/limit or |gear torque|/limit on the motion [-].
    blend_overlap_s : float
        How long this motion overlaps the next one (C_PTP) [s].
    """

    index: int
    line: int | None
    t_start: float
    t_end: float
    duration: float
    leading_axis: int
    limiting_axis: int
    limit: str
    adaptation: str
    torque_scale: float
    time_scale: float
    max_torque_ratio: float
    blend_overlap_s: float = 0.0


@dataclass(frozen=True)
class PlanResult:
    """A planner's output: the trajectory and one report per motion."""

    trajectory: Trajectory
    motions: tuple[MotionReport, ...]
    planner: str
    extra: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Travel time of the whole sequence [s]."""
        return float(self.trajectory.duration)


class Planner(Protocol):
    """Anything that maps (robot, start, motions) to a :class:`PlanResult`."""

    name: str

    def plan(self, robot, start: np.ndarray, motions: Sequence[Motion]) -> PlanResult: ...
