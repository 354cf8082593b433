"""benchmarks/fuzz_inputs.py (issue 23): its mutants are a function of (seed, index), its classifier finds every
figure that would print as null, and a few mutants run through the real pipeline give no INTERNAL outcome."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fuzz_inputs", ROOT / "benchmarks" / "fuzz_inputs.py")
fuzz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fuzz)


def test_property_mutants_are_a_function_of_seed_and_index():
    for n in (0, 1, 99, 1234):
        a, b = fuzz.plan_mutant(23, n, 100), fuzz.plan_mutant(23, n, 100)
        assert a["files"] == b["files"] and a["what"] == b["what"] and a["kind"] == b["kind"]
    kinds = {fuzz.plan_mutant(23, n, 100)["kind"] for n in range(200)}
    assert kinds == {"program", "robot", "optimize"}


def test_closed_form_null_figures_found_and_not_optimized_motions_counted_apart():
    res = {"travel_time_s": 1.0, "energy_J": math.inf, "robot": None, "motions": [
        {"index": 1, "energy_J": np.float64("nan"), "t_thr_s": 2.0, "q": np.array([0.0, np.inf])},
        {"index": 2, "improved": False, "message": "blends: not optimized", "evaluations": 0, "t_thr_s": None,
         "initial": None, "optimized": None},
        {"index": 3, "improved": True, "message": "ok", "evaluations": 5, "claimed": {}, "t_thr_s": None}]}
    assert fuzz.non_finite_figures(res) == [".energy_J", ".motions[0].energy_J", ".motions[0].q", ".motions[2].t_thr_s"]
    assert fuzz.not_optimized_nulls(res) == 3


def test_regression_a_few_mutants_through_the_pipeline_give_no_internal_error(tmp_path):
    fuzz._worker_init(60.0)
    out = [fuzz.run_mutant(23, n, 100, 10.0) for n in (0, 3, 7, 98, 99)]
    assert all(r["cls"] in ("result", "input_error") for r in out), out
    assert all(r["cls"] != "input_error" or r["message"] for r in out)
