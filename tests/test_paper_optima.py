"""The speed work of issue #12 keeps the optima: ``viaopt paper`` on kr210 against the figures the same
command gave before it (``tests/data/paper_optima_650de16.json``, commit 650de16)."""

import json
from pathlib import Path

import pytest

from viaopt.app import run_paper
from viaopt.optimize import OptimizeOptions
from viaopt.robot import load_robot

REFERENCE = Path(__file__).parent / "data" / "paper_optima_650de16.json"
TOLERANCE_PP = 0.1  # percentage points (the bound)


def _savings(init: dict, res: dict, objective: str) -> dict:
    """Savings [%] of a result against the initial motion, by what the objective optimizes."""
    energy = 100.0 * (1.0 - res["cycle_energy_J"] / init["energy_J"])
    time = 100.0 * (1.0 - res["travel_time_s"] / init["travel_time_s"])
    if objective == "time":
        return {"time": time}
    if objective == "inertia":
        return {"time": time, "energy": energy}
    return {"energy": energy}


@pytest.fixture(scope="module")
def paper_now():
    return run_paper(load_robot("kr210"), OptimizeOptions(workers=2))


@pytest.mark.parametrize("name", ["T1", "T2", "T3", "T4"])
def test_comparison_paper_optima_within_a_tenth_of_a_point_of_the_reference(paper_now, name):
    ref = json.loads(REFERENCE.read_text())["rows"][name]
    row = next(r for r in paper_now["rows"] if r["trajectory"] == name)
    assert row["init"]["travel_time_s"] == pytest.approx(ref["init"]["travel_time_s"], rel=1e-6)
    assert row["init"]["energy_J"] == pytest.approx(ref["init"]["energy_J"], rel=1e-6)
    for objective in ("energy", "time", "time_slowed", "inertia"):
        assert row[objective]["improved"] == ref[objective]["improved"], (name, objective)
        now = _savings(row["init"], row[objective], objective)
        before = _savings(ref["init"], ref[objective], objective)
        for key in now:
            assert abs(now[key] - before[key]) <= TOLERANCE_PP, (name, objective, key, now[key], before[key])
