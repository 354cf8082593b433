"""The paper's experiment (Tables 1–4) run on a robot model: T1–T4, every objective, the paper's
figures beside ours and the paper's own via-points evaluated on our model."""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from ..energy import evaluate_trajectory
from ..errors import InputError, PlanningError
from ..optimize import OptimizeOptions, optimize_motion
from ..planning.controller import ControllerPlanner
from ..planning.trajectory import motion
from ..report.paper import OBJECTIVE_ROWS, PAPER, PAPER_VIAS, TRAJECTORIES_DEG


def _paper_via_row(robot, qa, qb, via_deg, v, planner) -> dict:
    via = np.radians(via_deg)
    for i, a in enumerate(robot.axes):  # clip to our model's limits (e.g. A5 ±125° vs the paper's 151.7°)
        via[i] = min(max(via[i], a.min_rad), a.max_rad)
    try:
        res = planner.plan(robot, qa, [motion(via, vel=v, approximate=True), motion(qb, vel=v)])
        ev = evaluate_trajectory(robot, res.trajectory)
        return {"travel_time_s": res.duration, "energy_J": ev.energy_J}
    except (PlanningError, InputError) as e:  # the paper's via-point may not be plannable on our model
        return {"travel_time_s": None, "energy_J": None, "error": str(e)}


def _topp_row(robot, qa, qb, time_row: dict) -> dict:
    """The other planner policy: time-optimal TOPP-RA along the same paths (initial and time-optimized)."""
    from ..planning.topp import ToppPlanner

    topp = ToppPlanner()
    t_init = topp.plan(robot, qa, [motion(qb)]).duration
    vias = np.radians(time_row["via_points_deg"]) if time_row["via_points_deg"] else np.empty((0, robot.dof))
    t_via = topp.plan(robot, qa, [motion(v, approximate=True) for v in vias] + [motion(qb)]).duration
    return {"init_travel_time_s": t_init, "time_vias_travel_time_s": t_via,
            "saving_percent": 100 * (1 - t_via / t_init)}


def run_paper(robot, options: OptimizeOptions | None = None, trajectories=("T1", "T2", "T3", "T4"),
              objectives=OBJECTIVE_ROWS, progress: Callable[[str], None] | None = None, planner=None) -> dict:
    """Every objective on T1–T4; returns ``{"robot", "rows": [...]}`` per the ``paper`` JSON of docs/json.md."""
    base = options or OptimizeOptions()
    planner = planner or ControllerPlanner()
    rows = []
    for name in trajectories:
        a, b = TRAJECTORIES_DEG[name]
        qa, qb = np.radians(a), np.radians(b)
        init_res = planner.plan(robot, qa, [motion(qb)])
        init_ev = evaluate_trajectory(robot, init_res.trajectory)
        row = {"trajectory": name,
               "init": {"travel_time_s": init_res.duration, "energy_J": init_ev.energy_J,
                        "paper": {"travel_time_s": PAPER[name]["init"][0], "energy_J": PAPER[name]["init"][1]}}}
        for ob in objectives:
            if progress:
                progress(f"{name} {ob}")
            r = optimize_motion(robot, qa, motion(qb), replace(base, objective=ob.replace("_", "-")), planner=planner)
            o = r.optimized
            pt, pe = PAPER[name][ob]
            row[ob] = {"travel_time_s": o.travel_time_s, "energy_J": o.energy_J, "cycle_energy_J": o.cycle_energy_J,
                       "improved": r.improved, "via_points_deg": np.degrees(o.via_rad).tolist(),
                       "v_percent": o.v_percent, "a_percent": o.a_percent, "evaluations": r.nfev,
                       "wall_time_s": r.wall_time_s, "message": r.message,
                       "paper": {"travel_time_s": pt, "energy_J": pe}}
        if "time" in row:
            row["topp"] = _topp_row(robot, qa, qb, row["time"])
        pv = PAPER_VIAS[name]
        row["paper_vias"] = {"energy": _paper_via_row(robot, qa, qb, pv["energy"], pv["v"], planner),
                             "time": _paper_via_row(robot, qa, qb, pv["time"], 100.0, planner),
                             "inertia": _paper_via_row(robot, qa, qb, pv["inertia"], 100.0, planner)}
        rows.append(row)
    return {"robot": robot.name, "rows": rows}
