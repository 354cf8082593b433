"""Comparison of the energy evaluation's fast paths against the straightforward computations they
replace: every profile evaluated at every sample, RNEA called per sample, sample grids built piece
by piece, phases compared as objects, the torque ratio taken over every sample."""

import math

import numpy as np
import pinocchio as pin
import pytest

from viaopt.energy import evaluate_trajectory
from viaopt.energy.grid import grid_energy
from viaopt.modes import Phase
from viaopt.planning import ControllerPlanner, motion
from viaopt.planning.profiles import double_s
from viaopt.planning.trajectory import hold_phases, piecewise_times
from viaopt.robot import dynamics as dyn
from viaopt.robot import load_robot


def _profile_at_reference(p, t):
    """Profile.at as first written: clamp, evaluate every sample, then overwrite outside [0, T]."""
    tb, j, p0, v0, a0 = p._state()
    t = np.asarray(t, dtype=float)
    T = tb[-1]
    tc = np.minimum(np.maximum(t, 0.0), T)
    k = np.searchsorted(tb[1:-1], tc, side="right")
    tau = tc - tb[k]
    jj, ak, vk = j[k], a0[k], v0[k]
    aa = ak + jj * tau
    vv = vk + tau * (ak + 0.5 * jj * tau)
    pp = p0[k] + tau * (vk + tau * (0.5 * ak + jj * tau / 6.0))
    after = t >= T
    inside = (t > 0.0) & ~after
    return (np.where(after, p.distance, np.where(inside, pp, 0.0)), np.where(inside, vv, 0.0),
            np.where(inside, aa, 0.0), np.where(inside, jj, 0.0))


def _at_full_reference(tr, t):
    """Every segment's profile at every sample, summed in segment order."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    out = [np.tile(tr.q0, (t.size, 1))] + [np.zeros((t.size, tr.q0.size)) for _ in range(3)]
    for seg in tr.segments:
        vals = seg.profile.at(t - seg.t0)
        for k, v in enumerate(vals):
            out[k] += (v[:, None] if v.ndim == 1 else v) * seg.dq
    return tuple(out)


def _rnea_loop(robot, q, qd, qdd):
    """Gear torques with one pinocchio.rnea call per sample."""
    s = robot.axis_sign
    out = np.array([pin.rnea(robot.model, robot.model.createData(), robot.to_urdf(a), b * s, c * s) * s
                    for a, b, c in zip(q, qd, qdd)]).reshape(q.shape)
    return out - dyn.counterbalance_torque(robot, q)


def _joint_torques_reference(robot, tr, t):
    """The line tables where exactly one segment with tables moves, RNEA per sample elsewhere."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    q, qd, qdd, _ = _at_full_reference(tr, t)
    active = sum(((t > s.t0) & (t < s.t_end)).astype(int) for s in tr.segments)
    gear = _rnea_loop(robot, q, np.where(active[:, None] > 0, qd, 0.0), np.where(active[:, None] > 0, qdd, 0.0))
    for seg in tr.segments:
        sel = (active == 1) & (t > seg.t0) & (t < seg.t_end)
        if seg.coeffs is None or not sel.any():
            continue
        s, sd, sdd, _ = seg.profile.at(t[sel] - seg.t0)
        if s.ndim != 1:
            continue
        A, B, G = seg.coeffs.at(s)
        gear[sel] = A * sdd[:, None] + B * (sd * sd)[:, None] + G
    return q, qd, qdd, gear


def _piecewise_times_reference(events, dt):
    """piecewise_times as first written: pieces of equal interval count together, then a sort."""
    ev = np.unique(np.asarray(events, dtype=float))
    lengths = np.diff(ev)
    counts = np.maximum(1, np.ceil(lengths / dt - 1e-9).astype(int))
    out = [(ev[:-1][counts == c, None] + lengths[counts == c, None] * (np.arange(c) / c)[None, :]).ravel()
           for c in np.unique(counts)]
    return np.sort(np.concatenate(out + [ev[-1:]]))


@pytest.fixture(scope="module")
def plans(kr210, paper):
    """Controller plans: one motion, one and three via-points with C_PTP, a WAIT SEC hold, and the
    time-synchronized robot (per-axis profiles, no line tables) with a via-point."""
    (traj, _) = paper
    a, b = traj["T3"]
    c = 0.5 * (a + b) + np.array([0.3, -0.1, 0.1, 0.2, 0.1, -0.2])
    d, e = 0.5 * (a + c), 0.5 * (c + b)
    kr210t = load_robot("kr210t")
    pl = ControllerPlanner()
    out = {
        "single": (kr210, pl.plan(kr210, a, [motion(b)])),
        "via": (kr210, pl.plan(kr210, a, [motion(c, vel=72, approximate=True), motion(b, vel=72)])),
        "three vias": (kr210, pl.plan(kr210, a, [motion(x, approximate=True) for x in (d, c, e)] + [motion(b)])),
        "hold": (kr210, pl.plan(kr210, a, [motion(b, hold_s=1.0), motion(a)])),
        "time sync": (kr210t, pl.plan(kr210t, a, [motion(c, approximate=True), motion(b)])),
    }
    return {k: (r, res.trajectory) for k, (r, res) in out.items()}


def test_comparison_profile_at_against_reference():
    rng = np.random.default_rng(3)
    for D, V, A, J in [(1.0, 1.5, 4.0, 30.0), (1.0, 50.0, 4.0, 30.0), (1.0, 50.0, 400.0, 30.0), (2.5, 0.7, 1.1, 9.0)]:
        p = double_s(D, V, A, J)
        t = np.concatenate([rng.uniform(-0.2, p.duration + 0.2, 500), p.boundaries, [0.0, p.duration, -0.0, 1e-300]])
        for ts in (t, np.sort(t), t[(t > 0) & (t < p.duration)], t.reshape(-1, 2)):
            for got, ref in zip(p.at(ts), _profile_at_reference(p, ts)):
                assert got.shape == ref.shape
                np.testing.assert_array_equal(got, ref)
        for x in (-1.0, 0.0, 0.3 * p.duration, p.duration, 2 * p.duration):
            assert [float(v) for v in p.at(x)] == [float(v) for v in _profile_at_reference(p, x)]


def test_comparison_segment_trajectory_at_full_against_every_profile_at_every_sample(plans):
    rng = np.random.default_rng(4)
    for name, (_robot, tr) in plans.items():
        t = tr.sample_times(0.004)
        shuffled = np.concatenate([rng.permutation(t)[:300], rng.uniform(-0.5, tr.duration + 0.5, 50), t[:5]])
        for ts in (t, shuffled):
            for got, ref in zip(tr.at_full(ts), _at_full_reference(tr, ts)):
                np.testing.assert_array_equal(got, ref, err_msg=name)
            for got, ref in zip(tr.at(ts), _at_full_reference(tr, ts)[:3]):
                np.testing.assert_array_equal(got, ref, err_msg=name)


def test_comparison_joint_torques_against_reference_with_rnea_per_sample(plans):
    rng = np.random.default_rng(5)
    for name, (robot, tr) in plans.items():
        t = tr.sample_times(0.004)
        for ts in (t, np.concatenate([rng.permutation(t)[:200], [0.0, tr.duration, tr.duration]])):
            got, ref = tr.joint_torques(robot, ts), _joint_torques_reference(robot, tr, ts)
            for g, r in zip(got[:3], ref[:3]):
                np.testing.assert_array_equal(g, r, err_msg=name)
            np.testing.assert_allclose(got[3], ref[3], rtol=1e-12, atol=1e-9, err_msg=name)


def test_comparison_batched_rnea_against_pinocchio_per_sample(kr210):
    rng = np.random.default_rng(6)
    q = rng.uniform(kr210.q_min, kr210.q_max, (40, 6))
    qd, qdd = rng.normal(size=(2, 40, 6))
    s = kr210.axis_sign
    ref = np.array([pin.rnea(kr210.model, kr210.model.createData(), kr210.to_urdf(a), b * s, c * s) * s
                    for a, b, c in zip(q, qd, qdd)])
    np.testing.assert_allclose(dyn.rnea(kr210, q, qd, qdd), ref, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(dyn.rnea(kr210, q[0], qd[0], qdd[0]), ref[0], rtol=1e-12, atol=1e-9)
    assert dyn.rnea(kr210, q[:0], qd[:0], qdd[:0]).shape == (0, 6)
    # the batch runs on a copy of the model: a model changed in place is noticed
    m = pin.Model(kr210.model)
    qu, vu = kr210.to_urdf(q), qd * s
    before = dyn.rnea_urdf(m, qu, vu, vu)
    m.inertias[3] = pin.Inertia(2.0 * m.inertias[3].mass, m.inertias[3].lever, m.inertias[3].inertia)
    after = dyn.rnea_urdf(m, qu, vu, vu)
    ref = np.array([pin.rnea(m, m.createData(), a, b, b) for a, b in zip(qu, vu)])
    np.testing.assert_allclose(after, ref, rtol=1e-12, atol=1e-9)
    assert np.abs(after - before).max() > 1.0


def test_comparison_piecewise_times_against_reference():
    rng = np.random.default_rng(7)
    for _ in range(30):
        ev = np.concatenate([[0.0], rng.uniform(0, 3, rng.integers(1, 20))])
        ev = np.concatenate([ev, ev[:3], [ev.max() + 1e-7]])  # duplicates, unsorted, a tiny piece
        for dt in (0.004, 0.0173, 1.0):
            np.testing.assert_array_equal(piecewise_times(ev, dt), _piecewise_times_reference(ev, dt))
            np.testing.assert_array_equal(piecewise_times(np.unique(ev), dt), _piecewise_times_reference(ev, dt))


def test_comparison_grid_energy_text_phases_against_phase_objects(kr210):
    rng = np.random.default_rng(8)
    t = np.cumsum(rng.uniform(0.001, 0.01, 400))
    p = rng.normal(0, 2000, 400)
    labels = rng.choice([Phase.MOTION, Phase.HOLD, Phase.IDLE], 400)
    labels[:150] = Phase.MOTION
    as_obj = np.array(list(labels), dtype=object)
    as_text = np.array([str(x) for x in labels], dtype="<U6")
    for ph in (as_obj[:150], as_obj):
        a, b = grid_energy(t[:ph.size], p[:ph.size], kr210.energy, ph), grid_energy(
            t[:ph.size], p[:ph.size], kr210.energy, as_text[:ph.size])
        assert (a.E_grid_J, a.E_resistor_J, a.E_recuperated_J, a.E_by_phase_J) == (
            b.E_grid_J, b.E_resistor_J, b.E_recuperated_J, b.E_by_phase_J)
        np.testing.assert_array_equal(a.p_grid, b.p_grid)
        np.testing.assert_array_equal(a.p_r, b.p_r)
    all_motion = grid_energy(t, p, kr210.energy, np.full(t.size, Phase.MOTION, dtype=object))
    none = grid_energy(t, p, kr210.energy)
    assert all_motion.E_by_phase_J == none.E_by_phase_J and all_motion.E_grid_J == none.E_grid_J
    assert none.E_by_phase_J[Phase.MOTION] == none.E_grid_J and none.E_by_phase_J[Phase.HOLD] == 0.0


def test_comparison_hold_phases_text_equals_phase_members():
    t = np.linspace(0, 3, 31)
    ph = hold_phases(t, [(1.0, 1.5), (2.0, 2.0)])
    want = [Phase.HOLD if (1.0 <= x <= 1.5) or x == 2.0 else Phase.MOTION for x in t]
    assert ph.shape == t.shape and all(a == b for a, b in zip(ph, want))
    assert math.isclose((ph == Phase.HOLD).sum(), 7)


def test_comparison_max_torque_ratio_against_every_sample(plans):
    for name, (robot, tr) in plans.items():
        ev = evaluate_trajectory(robot, tr, dt=0.004)
        s = ev.samples
        assert ev.max_torque_ratio == float(dyn.torque_ratio(robot, s.tau, s.gear).max()), name
        assert dyn.max_torque_ratio(robot, s.tau[:0], s.gear[:0]) == 0.0


def test_comparison_evaluation_against_reference_torques(plans):
    """The whole evaluation on the reference torques: the same energy to 1e-12."""
    for name, (robot, tr) in plans.items():
        ev = evaluate_trajectory(robot, tr, dt=0.004)
        q, qd, qdd, gear = _joint_torques_reference(robot, tr, ev.samples.t)
        st = dyn.motor_state_from_gear(robot, gear, qd, qdd)
        p_dc = np.sum(st.tau * st.omega, axis=1) + robot.copper_loss(st.tau)
        ref = grid_energy(ev.samples.t, p_dc, robot.energy, np.asarray(tr.phase(ev.samples.t), dtype=object))
        assert ev.energy_J == pytest.approx(ref.E_grid_J, rel=1e-12), name
        assert ev.energy.E_by_phase_J == pytest.approx(ref.E_by_phase_J, rel=1e-12), name
