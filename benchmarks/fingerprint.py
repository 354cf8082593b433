"""A fingerprint of viaopt's numbers, for refactors that must not change them.

    python benchmarks/fingerprint.py [--optimize] [--json]

Plans and evaluates every example and test program that evaluates (on kr210, kr210t and kr16, with
the controller planner), hashes every figure and every sampled array (times, torques, grid power) to
the last bit, and with ``--optimize`` also runs T1's and T3's energy optimization (the optimizer's
path: evaluations and optimum).  Prints one SHA-256 per case and one over all, as JSON with
``--json``.  Run it before and after a change: equal hashes mean equal numbers, bit for bit.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ("kr210", "kr210t", "kr16")


def _programs() -> list[Path]:
    return sorted((ROOT / "examples").glob("*.src")) + sorted((ROOT / "tests" / "data").rglob("*.src"))


def _hash_evaluation(h, ev) -> None:
    for m in ev.motions:
        h.update(repr(sorted(m.as_dict().items())).encode())
    for e in ev.evaluations:
        s = e.samples
        for arr in (s.t, s.tau, s.omega):
            h.update(np.ascontiguousarray(arr, dtype=float).tobytes())
        h.update(repr((e.travel_time_s, e.energy_J, e.max_torque_ratio, e.energy.E_resistor_J)).encode())


def fingerprint(optimize: bool = False) -> dict:
    from viaopt.app import evaluate_program, load_program
    from viaopt.errors import InputError, PlanningError
    from viaopt.planning import ControllerPlanner
    from viaopt.robot import load_robot

    cases: dict[str, str] = {}
    for name in ROBOTS:
        robot = load_robot(name)
        for path in _programs():
            h = hashlib.sha256()
            try:
                prog = load_program(path, robot)
                ev = evaluate_program(prog, robot, ControllerPlanner())
                _hash_evaluation(h, ev)
                h.update(repr((ev.travel_time_s, ev.energy_J)).encode())
            except (InputError, PlanningError) as e:
                h.update(f"{type(e).__name__}: {e}".encode())
            cases[f"{name}/{path.relative_to(ROOT)}"] = h.hexdigest()
    if optimize:
        from viaopt.app import optimize_program
        from viaopt.optimize import OptimizeOptions

        robot = load_robot("kr210")
        for stem in ("T1", "T3"):
            prog = load_program(ROOT / "examples" / f"{stem}.src", robot)
            res = optimize_program(prog, robot, OptimizeOptions(objective="energy", workers=1), ControllerPlanner())
            h = hashlib.sha256()
            h.update(res.src_bytes or b"")
            h.update(repr((res.evaluations, res.verified.travel_time_s, res.verified.energy_J)).encode())
            cases[f"optimize/{stem}/energy"] = h.hexdigest()
    total = hashlib.sha256("".join(f"{k}={v}\n" for k, v in sorted(cases.items())).encode()).hexdigest()
    return {"total": total, "cases": cases}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--optimize", action="store_true", help="also T1's and T3's energy optimization")
    ap.add_argument("--json", action="store_true", help="print every case's hash as JSON")
    a = ap.parse_args(argv)
    d = fingerprint(a.optimize)
    if a.json:
        json.dump(d, sys.stdout, indent=2)
        print()
    else:
        print(d["total"], f"({len(d['cases'])} cases)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
