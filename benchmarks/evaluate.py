"""Benchmark: one candidate evaluation (plan + dynamics + grid energy, 4 ms sampling) against the
floor of Pinocchio's RNEA alone over the same samples (one ``pin.rnea`` call per sample), with
the plan and the energy evaluation also timed alone, and the batched RNEA the evaluation uses
(``rnea_batched_ms``: Pinocchio's ``rneaInParallel`` on one thread, about half the loop's cost).
Prints JSON.

Cases: T1 as a single motion; T1–T4 with the paper's energy via-point (Table 1, at the §4
velocity override) and with its time via-point; T3 with three via-points (the energy via and two
more on the legs' midpoints).  The headline is the worst ratio with one via-point.  ``--curve``
adds the cost against the number of via-points (1 … 5 on T3) and against the sample spacing.

    python benchmarks/evaluate.py --json [--robot kr210] [--repeat 20] [--curve]
"""

import argparse
import json
import time

import numpy as np
import pinocchio as pin

from viaopt.energy import evaluate_trajectory
from viaopt.planning import ControllerPlanner, motion
from viaopt.report.paper import PAPER_VIAS, TRAJECTORIES_DEG
from viaopt.robot import load_robot
from viaopt.robot.dynamics import rnea_urdf


def best_of_interleaved(fs, n):
    """The best time [s] of each function over n rounds, every round calling each once in turn."""
    best = [float("inf")] * len(fs)
    for _ in range(n):
        for i, f in enumerate(fs):
            t0 = time.perf_counter()
            f()
            best[i] = min(best[i], time.perf_counter() - t0)
    return best


def clip(robot, q):
    return np.clip(q, robot.q_min + 1e-6, robot.q_max - 1e-6)


def chain(robot, name, vias_deg, v=100.0):
    a, b = TRAJECTORIES_DEG[name]
    vias = [clip(robot, np.radians(x)) for x in vias_deg]
    return np.radians(a), [motion(q, vel=v, approximate=True) for q in vias] + [motion(np.radians(b), vel=v)]


def cases(robot):
    out = {"T1 single motion": chain(robot, "T1", [])}
    for n in ("T1", "T2", "T3", "T4"):
        out[f"{n} energy via"] = chain(robot, n, [PAPER_VIAS[n]["energy"]], PAPER_VIAS[n]["v"])
        out[f"{n} time via"] = chain(robot, n, [PAPER_VIAS[n]["time"]])
    out["T3 three vias"] = chain(robot, "T3", k_vias("T3", 3), PAPER_VIAS["T3"]["v"])
    return out


def k_vias(name, k):
    """The paper's energy via-point plus k − 1 more at the midpoints of the longest legs [deg]."""
    a, b = (np.array(x) for x in TRAJECTORIES_DEG[name])
    pts = [a, np.array(PAPER_VIAS[name]["energy"]), b]
    while len(pts) - 2 < k:
        legs = [np.abs(q - p).max() for p, q in zip(pts, pts[1:])]
        i = int(np.argmax(legs))
        pts.insert(i + 1, 0.5 * (pts[i] + pts[i + 1]))
    return [list(p) for p in pts[1:-1]]


def fresh(planner):
    """A planner with the same options and empty memo caches: every timed plan computes its line tables
    as an optimizer's candidate (a new point) does, none is reused from the previous repetition."""
    return type(planner)(planner.options)


def measure(robot, planner, start, motions, dt, repeat):
    def full():
        res = fresh(planner).plan(robot, start, motions)
        return evaluate_trajectory(robot, res.trajectory, dt=dt)

    ev = full()
    s = ev.samples
    qu, vu, au = robot.to_urdf(s.q), s.qd * robot.axis_sign, s.qdd * robot.axis_sign
    m, d = robot.model, robot.model.createData()

    def floor():
        for k in range(s.t.size):
            pin.rnea(m, d, qu[k], vu[k], au[k])

    def batched():
        rnea_urdf(m, qu, vu, au)

    res = planner.plan(robot, start, motions)
    # interleaved rounds, the best of each: a drift of the machine's speed hits all five alike
    e, f, fb, p, en = best_of_interleaved([full, floor, batched, lambda: fresh(planner).plan(robot, start, motions),
                                           lambda: evaluate_trajectory(robot, res.trajectory, dt=dt)], repeat)
    return {"samples": int(s.t.size), "eval_ms": 1e3 * e, "rnea_floor_ms": 1e3 * f, "ratio": e / f,
            "rnea_batched_ms": 1e3 * fb, "plan_ms": 1e3 * p, "energy_ms": 1e3 * en,
            "travel_time_s": ev.travel_time_s, "energy_J": ev.energy_J}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--robot", default="kr210")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--curve", action="store_true", help="cost against via-points and sample spacing")
    a = ap.parse_args()
    robot = load_robot(a.robot)
    planner = ControllerPlanner()
    out = {"robot": robot.name, "cases": {}}
    for name, (start, motions) in cases(robot).items():
        out["cases"][name] = measure(robot, planner, start, motions, 0.004, a.repeat)
    one = [v["ratio"] for k, v in out["cases"].items() if k.endswith(" via")]
    out["worst_ratio_one_via"] = max(one)
    out["ratio_single_motion"] = out["cases"]["T1 single motion"]["ratio"]
    out["ratio_three_vias"] = out["cases"]["T3 three vias"]["ratio"]
    if a.curve:
        out["vias_curve"] = []
        for k in range(1, 6):
            start, motions = chain(robot, "T3", k_vias("T3", k), PAPER_VIAS["T3"]["v"])
            out["vias_curve"].append({"vias": k, **measure(robot, planner, start, motions, 0.004, a.repeat)})
        out["dt_curve"] = []
        start, motions = cases(robot)["T3 energy via"]
        for dt in (0.016, 0.008, 0.004, 0.002, 0.001):
            out["dt_curve"].append({"dt_s": dt, **measure(robot, planner, start, motions, dt, max(3, a.repeat // 4))})
    print(json.dumps(out, indent=2) if a.json else out)


if __name__ == "__main__":
    main()
