"""Comparison with independent implementations: Pinocchio RNEA against M q̈ + c + g from CRBA,
the planner's profile durations against Ruckig."""

import numpy as np
import pinocchio as pin
import pytest
from ruckig import InputParameter, Result, Ruckig, Trajectory as RTraj

from viaopt.planning import motion, plan
from viaopt.planning.profiles import double_s
from viaopt.robot import dynamics as dyn


def test_comparison_rnea_against_crba_model(kr210):
    rng = np.random.default_rng(0)
    m, d = kr210.model, kr210.model.createData()
    for _ in range(10):
        q = rng.uniform(kr210.q_min, kr210.q_max)
        qd, qdd = rng.normal(size=(2, 6))
        M = dyn.mass_matrix(kr210, q)
        nle = pin.nonLinearEffects(m, d, q, qd)  # c + g (Coriolis/centrifugal + gravity)
        np.testing.assert_allclose(dyn.rnea(kr210, q, qd, qdd), M @ qdd + nle, rtol=1e-9, atol=1e-7)
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_finite_difference_rnea_against_lagrange_from_crba(kr210):
    """Independent of RNEA: c(q, q̇) = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q with M from CRBA differentiated by central
    differences, g = ∂U/∂q from the potential energy; then RNEA = M q̈ + c + g."""
    rng = np.random.default_rng(5)
    h = 1e-6
    n = kr210.dof
    light = kr210  # payload included; RNEA has no counterbalance, and neither has U here
    for _ in range(4):
        q = rng.uniform(kr210.q_min, kr210.q_max)
        qd, qdd = rng.normal(size=(2, n))
        M = dyn.mass_matrix(light, q)
        Mdot = (dyn.mass_matrix(light, q + h * qd) - dyn.mass_matrix(light, q - h * qd)) / (2 * h)
        dKdq = np.array([(qd @ dyn.mass_matrix(light, q + h * e) @ qd - qd @ dyn.mass_matrix(light, q - h * e) @ qd)
                         / (4 * h) for e in np.eye(n)])
        c = Mdot @ qd - dKdq
        dU = np.array([(pin.computePotentialEnergy(light.model, light.data, light.to_urdf(q + h * e))
                        - pin.computePotentialEnergy(light.model, light.data, light.to_urdf(q - h * e))) / (2 * h)
                       for e in np.eye(n)])
        np.testing.assert_allclose(dyn.rnea(light, q, qd, qdd), M @ qdd + c + dU, rtol=1e-5, atol=1e-3)


def _ruckig_duration(dq, vmax, amax, jmax):
    n = len(dq)
    otg = Ruckig(n)
    inp = InputParameter(n)
    inp.current_position = [0.0] * n
    inp.target_position = list(dq)
    inp.max_velocity = list(vmax)
    inp.max_acceleration = list(amax)
    inp.max_jerk = list(jmax)
    tr = RTraj(n)
    assert otg.calculate(inp, tr) == Result.Working
    return tr.duration


@pytest.mark.parametrize("D,V,A,J", [(2.0, 1.5, 1.0, 5.0), (0.2, 1.5, 1.0, 5.0), (5.0, 0.5, 3.0, 2.0),
                                     (0.05, 2.0, 2.0, 50.0)])
def test_comparison_double_s_against_ruckig(D, V, A, J):
    assert double_s(D, V, A, J).duration == pytest.approx(_ruckig_duration([D], [V], [A], [J]), rel=1e-6)


def test_comparison_kinematic_planner_against_ruckig(kr210, paper):
    """Single-axis and proportional motions: same duration as Ruckig with the same limits."""
    traj, _ = paper
    qa, qb = traj["T1"]  # only A2 moves
    res = plan(kr210, qa, [motion(qb)], policy="none")
    dq = qb - qa
    i = 1
    assert res.duration == pytest.approx(
        _ruckig_duration([dq[i]], [kr210.v_max[i]], [kr210.a_max[i]], [kr210.j_max[i]]), rel=1e-6)


def _blend_chains(robot, paper):
    """The paper's trajectories through their Table 1 via-points and through seeded random ones."""
    from viaopt.report.paper import PAPER_VIAS

    traj, _ = paper
    rng = np.random.default_rng(7)
    chains = []
    for name, (qa, qb) in traj.items():
        pv = PAPER_VIAS[name]
        for via_deg, v in ((pv["energy"], pv["v"]), (pv["time"], 100.0)):
            via = np.clip(np.radians(via_deg), robot.q_min + 1e-6, robot.q_max - 1e-6)
            chains.append((qa, [motion(via, vel=v, approximate=True), motion(qb, vel=v)]))
        for _ in range(3):
            via = np.clip(0.5 * (qa + qb) + rng.normal(0.0, 0.4, qa.size), robot.q_min + 1e-6, robot.q_max - 1e-6)
            chains.append((qa, [motion(via, vel=rng.uniform(40, 100), approximate=True), motion(qb)]))
    return chains


def test_comparison_blend_search_against_bisection_of_full_checks(kr210, paper):
    """The blend search that follows three bisection levels per vectorized pass finds the start a
    plain bisection of single window checks finds, on 20 blends of T1–T4."""
    from viaopt.planning import ControllerPlanner

    fast, reference = ControllerPlanner(), ControllerPlanner()
    reference._bisection_levels = 1
    for start, motions in _blend_chains(kr210, paper):
        a, b = fast.plan(kr210, start, motions), reference.plan(kr210, start, motions)
        assert a.duration == pytest.approx(b.duration, rel=1e-12)
        assert a.motions[0].blend_overlap_s == pytest.approx(b.motions[0].blend_overlap_s, rel=1e-9, abs=1e-12)
