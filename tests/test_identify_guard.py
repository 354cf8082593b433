"""Identification with guard rails (issue #23): bounded, scaled least squares, a condition-number
check that names what a log cannot determine, the fitted ranges, compressed and binary files.

The UR5 case is a synthetic CB-series log (tests/ur5_log.py: slow servoJ-like moves, |q̇| ≤ 1 rad/s,
17–32 % rests, nearly collinear copper-loss and constant-power regressors) on which the unguarded
fit gave a negative ``P_l_DC_W`` and refused to write the file.
"""

import gzip
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ur5_log import UR5, write_ur5_log
from viaopt.identify import COND_MAX, bounded_lsq, identify_log, validate_logs, write_identified
from viaopt.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
UR3E = ROOT / "examples" / "robots" / "ur3e.toml"
LOGS = sorted((ROOT.parent / "shared" / "power-data" / "ur3e-rad-dsn2022").glob("*.csv"))
needs_logs = pytest.mark.skipif(not LOGS, reason="../shared/power-data is not beside this checkout")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "viaopt.cli", *map(str, args)], capture_output=True, text=True)


# --------------------------------------------------------------------------- bounded_lsq

def test_closed_form_bounded_lsq_recovers_a_well_posed_fit_and_names_a_collinear_parameter():
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, 200)
    X = np.column_stack([np.ones_like(x), x, 2.0 * x + 1e-9 * rng.normal(size=x.size)])  # col 3 ≈ 2 × col 2
    y = 3.0 + 0.5 * x + 0.25 * X[:, 2]  # = 3 + 1.0 x
    f = bounded_lsq(X, y, ("a", "b", "c"), [0, 0, 0], [np.inf] * 3, [1.0, 1.0, 0.25])
    assert f.condition > 1e6 and f.condition_fitted < COND_MAX
    assert [n for n, _ in f.not_identified] == ["c"] and "condition number" in f.not_identified[0][1]
    assert "b" in f.not_identified[0][1]  # its partner is named
    np.testing.assert_allclose(f.value, [3.0, 0.5, 0.25], atol=1e-6)  # c kept at its base value
    assert list(f.identified) == [True, True, False]
    well = bounded_lsq(X[:, :2], 3.0 + 1.0 * x, ("a", "b"), [0, 0], [np.inf] * 2, [0.0, 0.0])
    np.testing.assert_allclose(well.value, [3.0, 1.0], atol=1e-10)
    assert well.not_identified == () and well.r2 == pytest.approx(1.0)


def test_closed_form_bounded_lsq_puts_a_negative_optimum_on_its_bound():
    x = np.linspace(0, 1, 50)
    X = np.column_stack([np.ones_like(x), x])
    f = bounded_lsq(X, 2.0 - 1.0 * x, ("p", "s"), [0, 0], [np.inf, np.inf], [0, 0])
    assert f["s"] == 0.0 and f.at_bound[1] and not f.at_bound[0]
    assert f["p"] == pytest.approx(1.5)  # the bounded optimum: the mean of y


def test_closed_form_bounded_lsq_keeps_a_parameter_whose_regressor_is_zero():
    X = np.column_stack([np.ones(10), np.zeros(10)])
    f = bounded_lsq(X, np.full(10, 4.0), ("p", "s"), [0, 0], [np.inf, np.inf], [0.0, 0.7])
    assert f["s"] == 0.7 and "zero throughout" in dict(f.not_identified)["s"] and f["p"] == pytest.approx(4.0)


@given(st.integers(0, 10_000), st.floats(-3, 3), st.floats(-3, 3), st.floats(1e-12, 1.0))
def test_property_bounded_lsq_stays_in_its_bounds_however_collinear(seed, a, b, spread):
    rng = np.random.default_rng(seed)
    x = 5.0 + spread * rng.normal(size=80)  # nearly constant for a small spread: nearly collinear with 1
    X = np.column_stack([np.ones_like(x), x])
    y = a + b * x + 0.01 * rng.normal(size=x.size)
    f = bounded_lsq(X, y, ("p", "s"), [0.0, 0.0], [10.0, np.inf], [1.0, 0.5])
    assert np.all(np.isfinite(f.value)) and np.all(f.value >= 0.0) and f.value[0] <= 10.0
    assert f.identified[0]  # the constant is kept longest
    assert f.identified[1] == (f.condition <= COND_MAX)


@given(st.integers(0, 10_000), st.floats(1.0, 3.0), st.floats(0.5, 3.0))
def test_property_bounded_lsq_equals_least_squares_inside_its_bounds(seed, a, b):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 2.0, 80)
    X = np.column_stack([np.ones_like(x), x])
    y = a + b * x + 0.01 * rng.normal(size=x.size)
    free, *_ = np.linalg.lstsq(X, y, rcond=None)
    f = bounded_lsq(X, y, ("p", "s"), [0.0, 0.0], [10.0, np.inf], [0.0, 0.0])
    assert f.condition <= COND_MAX and 0 < free[0] < 10 and free[1] > 0  # the premise, not a filter
    np.testing.assert_allclose(f.value, free, rtol=1e-7, atol=1e-10)
    assert not f.at_bound.any()


def test_finite_difference_bounded_lsq_standard_errors_match_the_sensitivity_to_the_data():
    """se² = s² Σ_k (∂θ/∂y_k)²: the reported standard errors against the finite-difference
    sensitivity of the solution to each data point (an interior, well-conditioned fit)."""
    rng = np.random.default_rng(8)
    x = rng.uniform(0, 2, 40)
    X = np.column_stack([np.ones_like(x), x])
    y = 1.0 + 2.0 * x + 0.05 * rng.normal(size=x.size)
    f = bounded_lsq(X, y, ("p", "s"), [0, 0], [np.inf, np.inf], [0, 0])
    h = 1e-6
    J = np.empty((2, y.size))
    for k in range(y.size):
        e = np.zeros_like(y)
        e[k] = h
        J[:, k] = (bounded_lsq(X, y + e, ("p", "s"), [0, 0], [np.inf] * 2, [0, 0]).value - f.value) / h
    s2 = f.rms**2 * y.size / (y.size - 2)
    np.testing.assert_allclose(f.se, np.sqrt(s2 * np.sum(J * J, axis=1)), rtol=1e-4)


# --------------------------------------------------------------------------- the UR5 log of issue #23

@pytest.fixture(scope="module")
def ur5(tmp_path_factory):
    d = tmp_path_factory.mktemp("ur5")
    info = {"fit": write_ur5_log(d / "fit.csv", seed=7, rest_fraction=0.32),
            "held": write_ur5_log(d / "held.csv", seed=2, rest_fraction=0.17)}
    return d, info


def _power_regressors(log, monkeypatch):
    """Run identify_log, capturing the arm-power fit's data (to fit them without guard rails)."""
    import viaopt.identify.fitted_file as ident_mod  # where identify_log looks fit_arm_power up

    seen = {}
    orig = ident_mod.fit_arm_power

    def spy(p, pm, pc, standstill=None, **kw):
        seen.update(p=np.asarray(p), pm=np.asarray(pm), pc=np.asarray(pc))
        return orig(p, pm, pc, standstill, **kw)

    monkeypatch.setattr(ident_mod, "fit_arm_power", spy)
    return identify_log(log, UR5), seen


def test_comparison_ur5_log_properties_are_those_of_the_issue(ur5):
    d, info = ur5
    for k in ("fit", "held"):
        assert 0.17 <= info[k]["rest_fraction"] <= 0.32 + 0.01
        assert info[k]["max_speed_rad_s"] <= 1.0
    head = (d / "fit.csv").read_text().split("\n", 1)[0].split()
    for col in ("target_moment_0", "actual_current_5", "actual_robot_voltage", "actual_robot_current",
                "target_current_0", "timestamp"):
        assert col in head
    assert float((d / "fit.csv").read_text().split("\n")[2].split()[0]) - 5000.0 == pytest.approx(1 / 125.0)


def test_comparison_ur5_unguarded_fit_is_negative_and_the_guarded_one_keeps_every_parameter_physical(ur5,
                                                                                                     monkeypatch):
    d, _ = ur5
    ident, seen = _power_regressors(d / "fit.csv", monkeypatch)
    # the same data fitted without guard rails (the code before issue #23): a negative constant power
    X = np.column_stack([np.ones_like(seen["pc"]), seen["pc"]])
    free, *_ = np.linalg.lstsq(X, seen["p"] - seen["pm"], rcond=None)
    assert free[0] < 0 and free[1] > 0
    # guarded: the copper-loss scale is named as not determined, kept at the base file's (off) ...
    pf = ident.power_fit
    assert pf.condition > COND_MAX and pf.identified == ("P_const_W",)
    assert "resistance_scale" in dict(pf.not_identified) and pf.resistance_scale == 0.0
    assert any(k.startswith("copper losses") and "condition number" in k for k in ident.kept)
    # ... and every parameter is in its physical range
    rb = ident.robot
    e = rb.energy
    assert 0 <= e.P_l_DC_W and 0 <= e.P_brk_W and not e.copper_losses
    assert pf.P_const_W == pytest.approx(float(np.mean(seen["p"] - seen["pm"])), rel=1e-9)
    assert all(a.torque_constant_Nm_per_A > 0 for a in rb.axes)
    fc, fv = rb.friction()
    assert np.all(fc >= 0) and np.all(fv >= 0) and rb.payload.mass_kg >= 0


@pytest.mark.slow
def test_comparison_ur5_fitted_file_is_written_and_predicts_a_held_out_log_within_5_percent(ur5, tmp_path):
    d, info = ur5
    out = tmp_path / "ur5-fit.toml"
    r = _cli("identify", d / "fit.csv", "--robot-file", UR5, "--write", out, "--json")
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert j["written"] == str(out) and out.exists() and j["P_l_DC_W"] >= 0
    assert set(j["coverage"]) == {"axes", "duration_s", "samples", "rest_fraction"}
    assert [a["axis"] for a in j["coverage"]["axes"]] == [f"J{i}" for i in range(1, 7)]
    assert j["coverage"]["axes"][5]["speed_range_rad_s"][1] <= 1.0
    assert j["power_fit"]["identified"] == ["P_const_W"]
    res = validate_logs(load_robot(robot_file=out), [d / "held.csv"])
    assert abs(res["logs"][0]["energy_error_percent"]) < 5.0, res
    assert res["fitted_on"] == "fit.csv" and isinstance(res["logs"][0]["covered_by_fit"], bool)
    base = validate_logs(load_robot(robot_file=UR5), [d / "held.csv"])
    assert abs(base["logs"][0]["energy_error_percent"]) > 10.0  # the shipped estimates are far off


def test_comparison_identify_text_names_the_ranges_and_closes_with_validate(ur5, tmp_path):
    d, _ = ur5
    r = _cli("identify", d / "fit.csv", "--robot-file", UR5)
    assert r.returncode == 0, r.stderr
    assert "per axis |q̇| [rad/s] and torque [N·m]" in r.stderr and "J6: |q̇| 0.000–0.950" in r.stderr
    assert r.stderr.rstrip().splitlines()[-1].startswith("next: validate on held-out logs")
    assert "not determined: copper losses" in r.stderr


# --------------------------------------------------------------------------- compressed and binary files

def test_comparison_a_gzip_log_identifies_as_the_plain_one(ur5, tmp_path):
    d, _ = ur5
    gz = tmp_path / "fit.csv.gz"
    gz.write_bytes(gzip.compress((d / "fit.csv").read_bytes()))
    plain, packed = identify_log(d / "fit.csv", UR5), identify_log(gz, UR5)
    assert packed.power_fit.P_const_W == plain.power_fit.P_const_W
    np.testing.assert_array_equal([f.coulomb_Nm for f in packed.friction], [f.coulomb_Nm for f in plain.friction])
    named = tmp_path / "renamed.csv"  # told by its magic bytes, not its name
    named.write_bytes(gz.read_bytes())
    assert identify_log(named, UR5).power_fit.P_const_W == plain.power_fit.P_const_W


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["binary", "truncated-gzip", "binary-gzip"])
def test_a_binary_file_is_refused_naming_it_and_what_was_expected_never_its_bytes(ur5, tmp_path, kind):
    d, _ = ur5
    blob = bytes(range(256)) * 8 + b"PK\x03\x04 secret-bytes"
    f = tmp_path / f"log-{kind}.csv.gz"
    f.write_bytes({"binary": blob, "truncated-gzip": gzip.compress((d / "fit.csv").read_bytes())[:200],
                   "binary-gzip": gzip.compress(blob)}[kind])
    out = tmp_path / "never.toml"
    for args in (("identify", f, "--robot-file", UR5, "--write", out, "--json"),
                 ("validate", f, "--robot-file", UR5, "--json")):
        r = _cli(*args)
        assert r.returncode == 2, r.stderr
        msg = json.loads(r.stdout)["error"]["message"]
        assert str(f) in msg and ("expected" in msg or "not a text CSV" in msg)
        assert "secret" not in msg and "PK" not in msg and "\\x" not in msg and "\ufffd" not in msg
    assert not out.exists()


def test_a_text_file_of_no_known_kind_names_what_was_expected(tmp_path):
    f = tmp_path / "other.csv"
    f.write_text("a,b\n1,2\n")
    r = _cli("identify", f, "--robot-file", UR5, "--json")
    assert r.returncode == 2
    msg = json.loads(r.stdout)["error"]["message"]
    assert msg.startswith(f"{f}:") and "RTDE" in msg and "p_grid" in msg


# --------------------------------------------------------------------------- the real UR3e logs

@pytest.fixture(scope="module")
def folds(tmp_path_factory):
    d = tmp_path_factory.mktemp("folds")
    out = {}
    for fit in LOGS:
        ident = identify_log(fit, UR3E)
        f = d / f"{fit.stem}.toml"
        f.write_bytes(write_identified(ident, f, UR3E))
        out[fit.name] = (ident, load_robot(robot_file=f), validate_logs(load_robot(robot_file=f),
                                                                          [p for p in LOGS if p != fit]))
    return out


@needs_logs
def test_comparison_every_real_log_fits_every_parameter_in_its_physical_range(folds):
    assert len(folds) == 5
    for name, (ident, rb, _) in folds.items():
        e = rb.energy
        assert e.P_l_DC_W >= 0 and e.P_brk_W >= 0 and e.P_l_grid_W == 0, name
        fc, fv = rb.friction()
        assert np.all(fc >= 0) and np.all(fv >= 0), name
        assert all(a.torque_constant_Nm_per_A > 0 and a.winding_resistance_ohm >= 0 for a in rb.axes), name
        assert 0 <= rb.payload.mass_kg < 3.0, name  # the UR3e's rated payload is 3 kg
        pf = ident.power_fit
        assert 0 <= pf.P_const_W <= pf.power_range_W[1] and pf.resistance_scale >= 0, name
        assert all(math.isfinite(x) for a in ident.coverage["axes"] for x in a["speed_range_rad_s"]), name


@needs_logs
def test_comparison_leave_one_log_out_held_out_energy_on_the_real_ur3e_logs(folds):
    """Measured (this data, this code): 18 of the 20 held-out energies within ±5 %; the two outside
    (L1L2 → L4L5 +6.9 %, L4L5 → L0L1 +5.1 %) are held-out logs faster than the fitting log; no
    fitting log covers another's speeds in every joint (each log is one different single move)."""
    rows = [(fit, Path(r["log"]).name, r["energy_error_percent"], r["covered_by_fit"], r["outside_fit"])
            for fit, (_, _, res) in folds.items() for r in res["logs"]]
    assert len(rows) == 20
    assert all(isinstance(c, bool) for *_, c, _ in rows)
    assert [r for r in rows if r[3]] == []  # none covered: the ±5 % target is not asserted on extrapolations
    within = [r for r in rows if abs(r[2]) <= 5.0]
    assert len(within) >= 18, rows
    assert max(abs(r[2]) for r in rows) < 8.0, rows


def test_regression_a_gzip_that_inflates_past_the_cap_is_refused_before_it_fills_the_memory(tmp_path, monkeypatch):
    import gzip

    from viaopt import fileio
    from viaopt.errors import InputError

    bomb = tmp_path / "bomb.csv.gz"
    bomb.write_bytes(gzip.compress(b"t,p\n" + b"0,0\n" * 250_000))  # 1 MB of text, a few kB packed
    monkeypatch.setattr(fileio, "MAX_MEASUREMENT_BYTES", 100_000)
    with pytest.raises(InputError, match=r"bomb\.csv\.gz: more than [0-9.]+ MiB of text once decompressed"):
        fileio.read_text_file(bomb)
    monkeypatch.setattr(fileio, "MAX_MEASUREMENT_BYTES", 2_000_000)
    assert fileio.read_text_file(bomb).startswith("t,p\n0,0\n")
