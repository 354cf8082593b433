"""Finite-difference checks of derivatives: counterbalance torque = -dU/dq, line coefficients,
the profile's derivatives, and continuity of travel time and energy in the inputs."""

import numpy as np
import pytest

from viaopt.energy import evaluate_trajectory
from viaopt.planning import motion, plan
from viaopt.planning.profiles import double_s
from viaopt.robot import dynamics as dyn


def test_finite_difference_counterbalance_torque_is_minus_dU_dq(kr210):
    cb = kr210.counterbalance
    q = np.radians(np.linspace(-139, -6, 40))
    h = 1e-6
    fd = -(cb.potential(q + h) - cb.potential(q - h)) / (2 * h)
    np.testing.assert_allclose(cb.torque(q), fd, rtol=1e-6, atol=1e-3)


def test_finite_difference_gravity_is_dPE_dq(kr210):
    rng = np.random.default_rng(3)
    q = rng.uniform(kr210.q_min, kr210.q_max)
    h = 1e-6
    for i in range(kr210.dof):
        e = np.zeros(kr210.dof)
        e[i] = h
        fd = (dyn.potential_energy(kr210, q + e) - dyn.potential_energy(kr210, q - e))[0] / (2 * h)
        expected = dyn.gravity(kr210, q)[i] - dyn.counterbalance_torque(kr210, q)[i]
        assert fd == pytest.approx(expected, rel=1e-5, abs=1e-2)


def test_finite_difference_profile_derivatives():
    p = double_s(1.0, 0.7, 0.9, 4.0)
    t = np.linspace(0.01, p.duration - 0.01, 200)
    h = 1e-6
    s0, v0, a0, j0 = p.at(t)
    sp, vp, ap, _ = p.at(t + h)
    sm, vm, am, _ = p.at(t - h)
    np.testing.assert_allclose((sp - sm) / (2 * h), v0, atol=1e-7)
    np.testing.assert_allclose((vp - vm) / (2 * h), a0, atol=1e-6)


def test_finite_difference_line_coefficients_match_rnea(kr210, paper):
    traj, _ = paper
    qa, qb = traj["T3"]
    lc = dyn.line_coefficients(kr210, qa, qb - qa)
    s = np.linspace(0, 1, 57)
    sd, sdd = 0.4 + 0.1 * s, -0.8 + 1.3 * s
    A, B, G = lc.at(s)
    fast = A * sdd[:, None] + B * (sd**2)[:, None] + G
    q = qa + s[:, None] * (qb - qa)
    direct = dyn.gear_torques(kr210, q, sd[:, None] * (qb - qa), sdd[:, None] * (qb - qa))
    err = np.abs(fast - direct).max(axis=0) / kr210.max_gear_torque
    assert err.max() < 2e-4, err


@pytest.mark.parametrize("name", ["T1", "T3"])
def test_finite_difference_time_and_energy_continuous(kr210, paper, name):
    """Travel time and energy change smoothly along random directions of the via-point."""
    traj, _ = paper
    qa, qb = traj[name]
    rng = np.random.default_rng(7)
    mid = 0.5 * (qa + qb) + np.radians([3, -4, 5, 2, -3, 2])
    for _ in range(2):
        d = rng.normal(size=6)
        d /= np.linalg.norm(d)
        ts, es = [], []
        hs = np.array([-2e-3, -1e-3, 0.0, 1e-3, 2e-3])
        for h in hs:
            res = plan(kr210, qa, [motion(mid + h * d, approximate=True), motion(qb)])
            ts.append(res.duration)
            es.append(evaluate_trajectory(kr210, res.trajectory, dt=0.01).energy_J)
        ts, es = np.array(ts), np.array(es)
        # second differences small against first differences: no jumps at this scale
        for y in (ts, es):
            d1 = np.abs(np.diff(y)).max()
            d2 = np.abs(np.diff(y, 2)).max()
            assert d2 <= 0.5 * d1 + 1e-9 * abs(y).max(), (name, y)
        # a one-sided and a central estimate of the slope agree
        for y in (ts, es):
            central = (y[3] - y[1]) / 2e-3
            wide = (y[4] - y[0]) / 4e-3
            assert abs(central - wide) <= 0.05 * abs(wide) + 1e-6 * abs(y[2]), (name, y)


# ----------------------------------------------------------------------------- viaopt.numeric

def test_forward_jacobian_of_a_linear_map_is_its_matrix_and_steps_inwards_at_the_upper_bound():
    from viaopt.numeric import forward_jacobian, forward_steps

    A = np.array([[1.0, -2.0, 0.5], [3.0, 0.0, -1.0]])
    x = np.array([0.25, 1.0, -0.5])
    upper = np.array([1.0, 1.0, 1.0])
    seen = []

    def f_many(points):
        seen.append([p.copy() for p in points])
        return [A @ p for p in points]

    J = forward_jacobian(f_many, x, 1e-3, upper)
    np.testing.assert_allclose(J, A, rtol=1e-9, atol=1e-12)
    assert len(seen) == 1 and len(seen[0]) == 4  # x and its three stepped points, in one batch
    np.testing.assert_array_equal(forward_steps(x, 1e-3, upper), [1e-3, -1e-3, 1e-3])
    assert seen[0][2][1] == 1.0 - 1e-3 and seen[0][2][0] == x[0]  # at its bound, A2 steps backwards only
    # f(x) given: only the stepped points are evaluated
    seen.clear()
    np.testing.assert_allclose(forward_jacobian(f_many, x, 1e-3, upper, f0=A @ x), A, rtol=1e-9, atol=1e-12)
    assert len(seen[0]) == 3


def test_forward_jacobian_of_a_scalar_is_a_gradient_with_the_forward_difference_error():
    from viaopt.numeric import forward_jacobian

    def f_many(points):
        return [float(p[0] ** 2 + np.sin(p[1])) for p in points]

    x, h = np.array([0.3, 0.2]), 1e-4
    g = forward_jacobian(f_many, x, np.array([h, h]), np.inf)
    assert g.shape == (2,)
    # forward difference: f'(x) + f''(x) h / 2 + O(h²)
    np.testing.assert_allclose(g, [2 * x[0] + h, np.cos(x[1]) - np.sin(x[1]) * h / 2], rtol=0, atol=1e-8)
