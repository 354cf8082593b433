"""Issue 23: the double-S profile refuses distances and limits that are no usable numbers (zero, subnormal,
overflowing, NaN) with the project's own error naming the axis and the limit, never a bare ValueError,
ZeroDivisionError or OverflowError; the planner passes it on as a PlanningError (exit 2 from the CLI)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from viaopt.errors import PlanningError, ProfileLimitError
from viaopt.planning import ControllerPlanner, motion
from viaopt.planning.profiles import LIMIT_RANGE, MAX_PROFILE_S, double_s, double_s_phases, time_synchronized

ROOT = Path(__file__).resolve().parents[1]
HOME = np.radians([0, -90, 90, 0, 0, 0])
TARGET = np.radians([40, -70, 80, 10, 20, 0])


@pytest.mark.parametrize("args,name,kind", [
    ((1.0, 0.7, 0.9, 5e-324), "jerk limit J = 5e-324", "too small"),
    ((1.0, 0.7, 0.9, 1e-308), "jerk limit J = 1e-308", "too small"),
    ((1.0, 0.7, 0.9, 0.0), "jerk limit J = 0.0", "zero"),
    ((1.0, 0.7, 4.9e-324, 4.0), "acceleration limit A = 5e-324", "too small"),
    ((1.0, 1e308, 0.9, 4.0), "velocity limit V = 1e+308", "too large"),
    ((1.0, 0.7, 0.9, math.inf), "jerk limit J = inf", "too large"),
    ((1.0, math.nan, 0.9, 4.0), "velocity limit V = nan", "NaN"),
    ((-1.0, 0.7, 0.9, 4.0), "distance = -1.0", "negative"),
])
def test_regression_unusable_limit_is_a_profile_limit_error_naming_it(args, name, kind):
    with pytest.raises(ProfileLimitError) as e:
        double_s_phases(*args, axis="A3")
    msg = str(e.value)
    assert msg.startswith(f"axis A3: motion profile {name}") and f"is {kind} after the overrides" in msg, msg
    assert issubclass(ProfileLimitError, PlanningError)
    with pytest.raises(ProfileLimitError, match=name.replace("+", r"\+")):
        double_s(*args)


def test_regression_profile_longer_than_any_plan_is_refused_not_overflowing():
    # within LIMIT_RANGE, but T ~ 1e20 s: its phase states (T³) would overflow a float power
    with pytest.raises(ProfileLimitError, match=r"would last .* s, more than 1e\+12 s"):
        double_s(1.0, 1e-20, 1e-40, 1e-60)


def test_regression_time_synchronized_names_the_axis():
    V, A, J = np.array([0.7, 0.5]), np.array([0.9, 0.0]), np.array([4.0, 3.0])
    with pytest.raises(ProfileLimitError, match=r"^axis A2: motion profile acceleration limit A = 0\.0"):
        time_synchronized(V, A, J, np.array([True, True]))


@pytest.mark.parametrize("sync", ["phase", "time"])
@pytest.mark.parametrize("override", [{"acc": 4.9e-324}, {"vel": 1e-320}, {"acc": 1e-45}])
def test_regression_denormal_overrides_reach_the_planner_as_a_planning_error(kr210, sync, override):
    from viaopt.planning.controller import ControllerOptions

    planner = ControllerPlanner(ControllerOptions(sync=sync))
    with pytest.raises(PlanningError):
        planner.plan(kr210, HOME, [motion(TARGET, **override)])


@pytest.mark.slow
def test_regression_cli_denormal_acc_axis_exits_2_without_traceback(tmp_path):
    src = tmp_path / "r.src"
    src.write_text("DEF r( )\nPTP {A1 0, A2 -90, A3 90, A4 0, A5 0, A6 0}\n$ACC_AXIS[1]=4.9E-324\n"
                   "PTP {A1 40, A2 -70, A3 80, A4 10, A5 20, A6 0}\nEND\n")
    r = subprocess.run([sys.executable, "-m", "viaopt.cli", "evaluate", str(src)], capture_output=True, text=True,
                       cwd=ROOT)
    assert r.returncode == 2 and str(src) in r.stderr and "Traceback" not in r.stderr, r.stderr


_LOG = st.floats(math.log10(LIMIT_RANGE[0]), math.log10(LIMIT_RANGE[1]))


@settings(max_examples=400, deadline=None)
@given(_LOG, _LOG, _LOG, _LOG)
def test_property_limits_in_range_give_finite_phases_or_a_profile_limit_error(ld, lv, la, lj):
    """Anywhere in LIMIT_RANGE the closed form either gives finite, non-negative phases summing to at most
    MAX_PROFILE_S (and a profile whose states are finite) or refuses with ProfileLimitError."""
    D, V, A, J = 10.0 ** ld, 10.0 ** lv, 10.0 ** la, 10.0 ** lj
    try:
        Tj, Tc, Tv, a_peak, v_peak = double_s_phases(D, V, A, J)
    except ProfileLimitError as e:
        assert "would last" in str(e)
        return
    phases = np.array([Tj, Tc, Tj, Tv, Tj, Tc, Tj])
    assert np.all(np.isfinite(phases)) and np.all(phases >= 0) and phases.sum() <= MAX_PROFILE_S
    assert math.isfinite(a_peak) and math.isfinite(v_peak)
    p = double_s(D, V, A, J)
    assert all(np.all(np.isfinite(x)) for x in p._state())
