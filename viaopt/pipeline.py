"""Plan, then evaluate: the one step every figure of viaopt comes from.

A chain of motions from a start configuration is planned by a
:class:`~viaopt.planning.trajectory.Planner` and the trajectory evaluated on the robot (dynamics,
DC-bus and grid power, exact energy integration).  ``viaopt evaluate`` (per chain of a program), the
optimizer (per candidate) and the calibration (per measured row) all call :func:`plan_and_evaluate`;
what each does with the figures afterwards is its own.

Sits above ``planning`` and ``energy`` and below ``optimize``, ``calibrate`` and ``app``.
"""

from __future__ import annotations

from typing import Sequence

from .energy import Evaluation, evaluate_trajectory
from .planning.trajectory import Motion, Planner, PlanResult

#: the planner used where a caller names none (``viaopt evaluate --planner`` has the same default)
DEFAULT_PLANNER = "controller"


def default_planner() -> Planner:
    """The planner :data:`DEFAULT_PLANNER` names: the controller emulation with the robot's own
    synchronization."""
    from .planning.controller import ControllerPlanner

    return ControllerPlanner()


def plan_and_evaluate(robot, planner: Planner, start, motions: Sequence[Motion], dt: float) -> tuple[PlanResult,
                                                                                                       Evaluation]:
    """The chain ``motions`` from ``start`` [rad] planned by ``planner`` and evaluated on ``robot``.

    Parameters
    ----------
    robot : Robot
    planner : Planner
    start : array (n,)
        Start configuration [rad].
    motions : sequence of Motion
    dt : float
        Largest sample spacing of the evaluation [s].

    Returns
    -------
    (PlanResult, Evaluation)
        The plan (duration, per-motion reports, trajectory) and its evaluation (samples, powers,
        energy).

    Raises
    ------
    PlanningError
        The chain cannot be planned within the robot's limits.
    """
    plan = planner.plan(robot, start, list(motions))
    return plan, evaluate_trajectory(robot, plan.trajectory, dt=dt)
