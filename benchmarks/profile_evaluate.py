"""Where a candidate evaluation's time goes, per case of ``benchmarks/evaluate.py``: segment planning
(``plan_segment``: line tables and torque adaptation), the rest of the plan (C_PTP blend search),
and the energy evaluation (dynamics and grid energy at 4 ms).  Prints JSON.

    python benchmarks/profile_evaluate.py [--robot kr210] [--repeat 20] [--reference]

``--reference`` uses the plain bisection of full blend checks, one start per check (the reference of
the blend search).
"""

import argparse
import json
import sys
import time
from pathlib import Path

from evaluate import cases

from viaopt.energy import evaluate_trajectory
from viaopt.planning import ControllerPlanner
from viaopt.robot import load_robot


def parts(robot, planner, start, motions, repeat):
    seg_time = [0.0]
    plan_segment = planner.plan_segment

    def timed_segment(*a, **k):
        t0 = time.perf_counter()
        try:
            return plan_segment(*a, **k)
        finally:
            seg_time[0] += time.perf_counter() - t0

    planner.plan_segment = timed_segment
    best = None
    try:
        for _ in range(repeat):
            seg_time[0] = 0.0
            planner.__dict__.pop("_line_cache", None)  # every repetition a new point: no line table reused
            t0 = time.perf_counter()
            res = planner.plan(robot, start, motions)
            t1 = time.perf_counter()
            evaluate_trajectory(robot, res.trajectory, dt=0.004)
            t2 = time.perf_counter()
            row = {"total_ms": 1e3 * (t2 - t0), "segments_ms": 1e3 * seg_time[0],
                   "blends_ms": 1e3 * (t1 - t0 - seg_time[0]), "energy_ms": 1e3 * (t2 - t1)}
            if best is None or row["total_ms"] < best["total_ms"]:
                best = row
    finally:
        del planner.plan_segment
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--robot", default="kr210")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--reference", action="store_true")
    a = ap.parse_args()
    robot = load_robot(a.robot)
    if a.reference:  # the plain bisection of the blend search (tests/blend_reference.py)
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
        from blend_reference import ReferenceBlendPlanner

        planner = ReferenceBlendPlanner()
    else:
        planner = ControllerPlanner()
    out = {"robot": robot.name, "bisection_levels_per_pass": getattr(planner, "_bisection_levels", None), "cases": {}}
    for name, (start, motions) in cases(robot).items():
        out["cases"][name] = parts(robot, planner, start, motions, a.repeat)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
