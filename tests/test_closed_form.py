"""Closed-form cases: a one-link pendulum's torque, double-S durations, the rectifier rule."""

import math

import numpy as np
import pytest

from viaopt.energy.grid import grid_energy, grid_power
from viaopt.planning.profiles import double_s
from viaopt.robot import dynamics as dyn
from viaopt.robot.model import EnergyParams


def test_closed_form_pendulum_torque(pendulum):
    m, c, Ic, g = 2.0, 0.5, 0.1, 9.81
    inertia = Ic + m * c * c
    rng = np.random.default_rng(1)
    q, qd, qdd = rng.uniform(-2, 2, (3, 20, 1))
    tau = dyn.rnea(pendulum, q, qd, qdd)[:, 0]
    expected = inertia * qdd[:, 0] - m * g * c * np.cos(q[:, 0])
    np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-10)
    # motor side (eq. 2-4): /u + rotor inertia + friction opposing the motor velocity
    u, Jm, fc, fv = 10.0, 0.001, 0.2, 0.01
    st = dyn.motor_state(pendulum, q, qd, qdd, smoothing=0.0)
    om = u * qd[:, 0]
    np.testing.assert_allclose(st.omega[:, 0], om)
    np.testing.assert_allclose(st.tau[:, 0], expected / u + Jm * u * qdd[:, 0] + fc * np.sign(om) + fv * om,
                               rtol=1e-10, atol=1e-10)


def test_closed_form_pendulum_fk(pendulum):
    p = dyn.frame_positions(pendulum, np.array([math.pi / 2]))
    np.testing.assert_allclose(p, [0.0, 0.0, -1.0], atol=1e-12)


@pytest.mark.parametrize("D,V,A,J", [(10.0, 2.0, 1.0, 1.0), (10.0, 2.0, 1.0, 100.0), (0.5, 2.0, 1.0, 1e6),
                                     (0.01, 2.0, 1.0, 1.0), (100.0, 1.0, 50.0, 10.0)])
def test_closed_form_double_s_durations(D, V, A, J):
    p = double_s(D, V, A, J)
    # end state and limits
    s, v, a, _ = p.at(np.linspace(0, p.duration, 20001))
    assert abs(p.at(np.array([p.duration]))[0][0] - D) < 1e-9
    assert np.abs(v).max() <= V * (1 + 1e-9) and np.abs(a).max() <= A * (1 + 1e-9)
    # reference durations from the textbook cases
    if J > 1e5:  # (nearly) trapezoidal velocity
        if D >= V * V / A:
            expected = D / V + V / A
        else:
            expected = 2 * math.sqrt(D / A)
        assert p.duration == pytest.approx(expected, rel=2e-3)
    elif D == 0.01:  # pure jerk profile: T = 4 (D/(2J))^(1/3)
        assert p.duration == pytest.approx(4 * (D / (2 * J)) ** (1 / 3), rel=1e-12)
    elif V * J >= A * A and D >= V * (V / A + A / J):  # all three limits reached
        assert p.duration == pytest.approx(D / V + V / A + A / J, rel=1e-12)
    assert p.time_at_position(D / 2) == pytest.approx(p.duration / 2, rel=1e-9)


def test_closed_form_rectifier_rule():
    P = EnergyParams(P_l_grid_W=400.0, P_l_DC_W=300.0, P_brk_W=100.0)
    pg, pr = grid_power(np.array([1000.0, -200.0, -1000.0]), P)
    np.testing.assert_allclose(pg, [1000 + 300 + 400 + 100, (-200 + 300) + 500, 500])
    np.testing.assert_allclose(pr, [0.0, 0.0, 700.0])
    # sign change inside one interval: x = P_DC + P_l,DC goes from +700 to -300 over 1 s
    e = grid_energy(np.array([0.0, 1.0]), np.array([400.0, -600.0]), P)
    # positive part: triangle 0.7 s x 700 W / 2 = 245 J; plus P_gen = 500 W for 1 s
    assert e.E_grid_J == pytest.approx(245.0 + 500.0, rel=1e-12)
    assert e.E_resistor_J == pytest.approx(0.3 * 300 / 2, rel=1e-12)
    # HOLD: P_DC = 0 gives P_hold
    e = grid_energy(np.array([0.0, 2.0]), np.array([0.0, 0.0]), P, phase=["HOLD", "HOLD"])
    assert e.E_grid_J == pytest.approx(2 * P.P_hold_W) and e.E_by_phase_J["HOLD"] == pytest.approx(1600.0)
    e = grid_energy(np.array([0.0, 2.0]), np.array([0.0, 0.0]), P, phase=["IDLE", "IDLE"])
    assert e.E_grid_J == pytest.approx(2 * 400.0)


def test_closed_form_recuperation_and_capacitor():
    P = EnergyParams(P_l_grid_W=400.0, P_l_DC_W=300.0, P_brk_W=100.0, recuperation_efficiency=0.5)
    e = grid_energy(np.array([0.0, 1.0]), np.array([-1300.0, -1300.0]), P)  # x = -1000 W for 1 s
    assert e.E_grid_J == pytest.approx(500.0 - 500.0)
    assert e.E_resistor_J == pytest.approx(500.0) and e.E_recuperated_J == pytest.approx(500.0)
    # capacitor: 1 mF between 560 V and 760 V stores 0.5e-3 (760^2 - 560^2) = 132.0 J
    C = EnergyParams(P_l_grid_W=400.0, P_l_DC_W=300.0, P_brk_W=100.0, dc_capacitance_F=1e-3)
    cap = 0.5e-3 * (760**2 - 560**2)
    t = np.array([0.0, 1.0, 1.0, 2.0])
    p = np.array([-400.0, -400.0, 700.0, 700.0])  # x = -100 W for 1 s, then +1000 W for 1 s
    e = grid_energy(t, p, C)
    base = grid_energy(t, p, EnergyParams(P_l_grid_W=400.0, P_l_DC_W=300.0, P_brk_W=100.0))
    assert e.E_grid_J == pytest.approx(base.E_grid_J - 100.0)  # the 100 J fit in the capacitor (< cap)
    assert cap > 100.0


def test_closed_form_time_synchronized_duration_is_the_slowest_axis():
    from viaopt.planning.profiles import time_synchronized

    V = np.array([2.0, 0.5, 1.0])
    A = np.array([4.0, 1.0, 0.3])
    J = np.array([40.0, 10.0, 3.0])
    own = [double_s(1.0, V[i], A[i], J[i]).duration for i in range(3)]
    ts = time_synchronized(V, A, J, np.array([True, True, True]))
    assert ts.duration == pytest.approx(max(own), rel=1e-12) and ts.lead == int(np.argmax(own))
    for p in ts.profiles:
        assert p.duration == pytest.approx(max(own), rel=1e-9)
        s, v, a, _ = p.at(np.linspace(0, p.duration, 2001))
        assert abs(s[-1] - 1.0) < 1e-9


@pytest.mark.parametrize("acc_limit", [True, False])
def test_closed_form_collinear_blend_starts_half_way(pendulum, acc_limit):
    """Two equal collinear motions (20° each, triangular velocity 60 °/s < 90 °/s) with C_PTP 100:
    in the overlap one motion decelerates at −a_max while the other accelerates at +a_max, so the
    superposed acceleration is 0 and the velocity stays at the peak: no limit is touched, and the
    second motion starts half way through the first (CPTP % × ½).  The travel time is then
    1.5 × one motion's duration.  (A blend check with a sampling margin on the limits would see the
    first motion's own −a_max plateau as a violation and delay the blend to the exact stop.)"""
    from viaopt.planning import motion, plan

    q0, q1, q2 = np.radians([0.0]), np.radians([20.0]), np.radians([40.0])
    single = plan(pendulum, q0, [motion(q1)], policy="none")
    res = plan(pendulum, q0, [motion(q1, approximate=True, cptp=100), motion(q2)], policy="none",
               blend_acceleration_limit=acc_limit)
    T = single.duration
    assert res.motions[0].blend_overlap_s == pytest.approx(T / 2, rel=1e-6)
    assert res.duration == pytest.approx(1.5 * T, rel=1e-6)
    t = np.linspace(0, res.duration, 2001)
    _, qd, qdd, _ = res.trajectory.at_full(t)
    assert np.abs(qd).max() <= pendulum.v_max[0] * (1 + 1e-9)
    assert np.abs(qdd).max() <= pendulum.a_max[0] * (1 + 1e-9)


@pytest.mark.parametrize("x,text", [(-0.04, "0.0 %"), (0.04, "0.0 %"), (-0.0, "0.0 %"), (0.05001, "+0.1 %"),
                                    (-7.67, "-7.7 %"), (12.1, "+12.1 %")])
def test_closed_form_signed_percent_has_no_signed_zero(x, text):
    from viaopt.report.numbers import change_percent, signed_percent

    assert signed_percent(x) == text
    assert change_percent(2.916, 2.917) == "0.0 %" and change_percent(8997.0, 9744.0) == "-7.7 %"
    assert change_percent(1.0, 0.0) is None
