"""T2's A1 (issue #25): the distance of calibration/t2_a1_check.py in closed form, and the alternative
reading's programs (examples/paper/T2_*_a1m15.src) against the printed ones."""

import csv
import importlib.util
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from viaopt.cli import app

ROOT = Path(__file__).resolve().parents[1]
PAPER_DIR = ROOT / "examples" / "paper"
KINDS = ("init", "energy", "time", "inertia")


def _script():
    spec = importlib.util.spec_from_file_location("t2_a1_check", ROOT / "calibration" / "t2_a1_check.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


check = _script()


# --------------------------------------------------------------------------- closed form


def test_closed_form_distance_to_a_straight_polyline():
    # the x axis from 0 to 2 m in 2001 points; a point 0.3 m above x = 0.7 m is 0.3 m away
    line = np.column_stack([np.linspace(0.0, 2.0, 2001), np.zeros(2001), np.zeros(2001)])
    assert check.polyline_distance([0.7, 0.3, 0.0], line) == pytest.approx(0.3, abs=1e-15)
    # between two samples (0.70025 m) and off in y and z: the distance is sqrt(0.3² + 0.4²) = 0.5 m
    assert check.polyline_distance([0.70025, 0.3, 0.4], line) == pytest.approx(0.5, abs=1e-15)
    # beyond the end: the distance to the end point, sqrt(1² + 1²)
    assert check.polyline_distance([3.0, 1.0, 0.0], line) == pytest.approx(math.sqrt(2.0), abs=1e-15)
    # on the line
    assert check.polyline_distance([1.234, 0.0, 0.0], line) == pytest.approx(0.0, abs=1e-15)


def test_closed_form_distance_to_a_bent_polyline_with_repeated_vertices():
    # an L: (0,0,0) -> (1,0,0) -> (1,0,0) -> (1,1,0); the point (0.2, 0.5, 0) is 0.5 m from the first leg,
    # 0.8 m from the second; a single vertex is a point
    line = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    assert check.polyline_distance([0.2, 0.5, 0.0], line) == pytest.approx(0.5, abs=1e-15)
    assert check.polyline_distance([1.8, 0.5, 0.0], line) == pytest.approx(0.8, abs=1e-15)
    assert check.polyline_distance([0.0, 3.0, 4.0], line[:1]) == pytest.approx(5.0, abs=1e-15)


def test_closed_form_a1_between_and_its_excess():
    assert check.a1_check(-55.0, 15.0, -20.0) == {"a1_between": True, "a1_outside_deg": 0.0}
    assert check.a1_check(15.0, -55.0, 20.0) == {"a1_between": False, "a1_outside_deg": 5.0}
    # a start and end at one A1: only that A1 is between; T2's printed inertia via-point is 150.1° off
    assert check.a1_check(-150.0, -150.0, 0.1) == {"a1_between": False, "a1_outside_deg": 150.1}
    assert check.a1_check(0.0, 0.0, -0.0)["a1_between"]


def test_closed_form_via_at_the_joint_midpoint_lies_on_the_path_and_a1_turns_the_whole_picture(kr210):
    # T3's inertia via-point has A1–A3 at the joint-space midpoint of start and end, so its wrist centre is on
    # the initial path; turning A1 of start, end and via-point by the same angle changes no distance
    tools = check.point_tools(kr210)
    qs, qe = check.TRAJECTORIES_DEG["T3"]
    mid = list(0.5 * (np.asarray(qs) + np.asarray(qe)))
    d = check.via_distances(kr210, tools, qs, qe, {"mid": mid}, 201)["mid"]["distance_m"]
    assert d == {"flange": 0.0, "wrist_centre": 0.0, "load_com": 0.0}
    via = check.PAPER_VIAS["T2"]["inertia"]
    turned = check.via_distances(kr210, tools, *check.t2_reading(-150.0 + 40.0), {"v": [via[0] + 40.0, *via[1:]]}, 201)
    printed = check.via_distances(kr210, tools, *check.t2_reading(-150.0), {"v": via}, 201)
    assert turned["v"]["distance_m"] == pytest.approx(printed["v"]["distance_m"], abs=2e-4)


# --------------------------------------------------------------------------- comparison with the printed programs

_TOKEN = re.compile(r"-?\d+(?:\.\d+)?|[A-Za-z_$&][\w$]*|\S")


def _tokens(path: Path) -> list[tuple[int, str]]:
    """(code line number, token) of a KRL file, comments (``;`` to the end of the line) dropped."""
    code = [line.split(";", 1)[0] for line in path.read_text().splitlines()]
    code = [line for line in code if line.strip()]
    return [(i, t) for i, line in enumerate(code) for t in _TOKEN.findall(line)]


@pytest.mark.parametrize("kind", KINDS)
def test_comparison_alternative_program_differs_only_in_a1_of_start_and_end(kind):
    printed = _tokens(PAPER_DIR / f"T2_{kind}.src")
    alt = _tokens(PAPER_DIR / f"T2_{kind}_a1m15.src")
    assert [i for i, _ in printed] == [i for i, _ in alt]  # same code lines, same token count per line
    ptp_lines = sorted({i for i, t in printed if t == "PTP"})
    start, end = ptp_lines[0], ptp_lines[-1]
    diffs = [(k, a, b) for k, ((i, a), (_, b)) in enumerate(zip(printed, alt)) if a != b]
    assert [(a, b) for _, a, b in diffs] == [(f"T2_{kind}", f"T2_{kind}_a1m15"), ("-150", "-15"), ("-150", "-15")]
    for k, _, _ in diffs[1:]:  # each one the value right after "A1" of the first or the last PTP
        assert printed[k - 1][1] == "A1" and printed[k][0] in (start, end)
    assert {printed[k][0] for k, _, _ in diffs[1:]} == {start, end}
    # the script writes the same code
    assert check.alternative_program((PAPER_DIR / f"T2_{kind}.src").read_text(), -15.0).replace(
        f"DEF T2_{kind}( )", f"DEF T2_{kind}_a1m15( )").split("\n")[-8:] == \
        (PAPER_DIR / f"T2_{kind}_a1m15.src").read_text().split("\n")[-8:]


def test_comparison_measurements_table_differs_only_in_the_t2_programs():
    with open(PAPER_DIR / "measurements.csv", newline="") as f:
        printed = list(csv.DictReader(f))
    with open(PAPER_DIR / "measurements-T2-a1m15.csv", newline="") as f:
        alt = list(csv.DictReader(f))
    assert len(alt) == len(printed) == 13
    for p, a in zip(printed, alt):
        if p["group"] == "T2":
            assert a["program"] == p["program"].replace(".src", "_a1m15.src")
            assert (PAPER_DIR / a["program"]).exists()
            assert {k: v for k, v in a.items() if k != "program"} == {k: v for k, v in p.items() if k != "program"}
        else:
            assert a == p


def _evaluate(path: Path):
    r = CliRunner().invoke(app, ["evaluate", str(path), "--json"])
    return r.exit_code, json.loads(r.stdout)


@pytest.mark.parametrize("kind", ("init", "energy", "time"))
def test_comparison_alternative_program_evaluates(kind):
    code, doc = _evaluate(PAPER_DIR / f"T2_{kind}_a1m15.src")
    assert code == 0, doc
    assert doc["travel_time_s"] > 0 and doc["energy_J"] > 0
    if kind == "init":  # A1 does not move and is the vertical axis: the printed program's figures exactly
        code_p, printed = _evaluate(PAPER_DIR / "T2_init.src")
        assert code_p == 0
        assert doc["travel_time_s"] == pytest.approx(printed["travel_time_s"], rel=1e-9)
        assert doc["energy_J"] == pytest.approx(printed["energy_J"], rel=1e-9)


def test_comparison_alternative_inertia_program_is_refused_as_the_printed_one():
    # Table 3's A5 = 151.7° is beyond ±125° in both readings (examples/paper/README.md): refused alike
    runs = [CliRunner().invoke(app, ["evaluate", str(PAPER_DIR / name)]) for name in
            ("T2_inertia_a1m15.src", "T2_inertia.src")]
    assert runs[0].exit_code == runs[1].exit_code == 2
    why = [re.search(r"\.src:\d+:\d+: (.*)", r.stderr).group(1) for r in runs]
    assert why[0] == why[1] == "A5 = 151.7 deg is outside the robot's limits [-125, 125] deg"
