"""Identification of the three energy constants from a synthetic noisy measurement (within 2 %)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from viaopt.energy import evaluate_trajectory
from viaopt.identify import identify_powers
from viaopt.planning import motion, plan


def test_identify_recovers_parameters_from_noisy_trace(kr210, paper, tmp_path):
    traj, _ = paper
    qa, qb = traj["T1"]
    ev = evaluate_trajectory(kr210, plan(kr210, qa, [motion(qb)]).trajectory, dt=0.002)
    rng = np.random.default_rng(5)
    E = kr210.energy
    idle = np.full(2000, E.P_idle_W)
    hold = np.full(2000, E.P_hold_W)
    mot = ev.energy.p_grid
    p = np.concatenate([idle, hold, mot, hold, idle]) + rng.normal(0, 15.0, 8000 + mot.size)
    ph = ["IDLE"] * 2000 + ["HOLD"] * 2000 + ["MOTION"] * mot.size + ["HOLD"] * 2000 + ["IDLE"] * 2000
    r = identify_powers(p, ph)
    assert r.P_l_grid_W == pytest.approx(E.P_l_grid_W, rel=0.02)
    assert r.P_l_DC_W == pytest.approx(E.P_l_DC_W, rel=0.02)
    assert r.P_brk_W == pytest.approx(E.P_brk_W, rel=0.02)
    f = tmp_path / "power.csv"
    t = np.arange(p.size) * 0.002
    f.write_text("t,p_grid,phase\n" + "\n".join(f"{a:.4f},{b:.3f},{c}" for a, b, c in zip(t, p, ph)) + "\n")
    out = subprocess.run([sys.executable, "-m", "viaopt.cli", "identify", str(f), "--json"], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert set(d) == {"P_idle_W", "P_hold_W", "P_gen_W", "P_l_grid_W", "P_l_DC_W", "P_brk_W"}


def test_identify_detects_phases_without_a_phase_column(kr210, paper):
    from viaopt.identify import detect_phases

    traj, _ = paper
    qa, qb = traj["T1"]
    ev = evaluate_trajectory(kr210, plan(kr210, qa, [motion(qb)]).trajectory, dt=0.002)
    E = kr210.energy
    rng = np.random.default_rng(11)
    mot = ev.energy.p_grid
    p = np.concatenate([np.full(1500, E.P_idle_W), np.full(1500, E.P_hold_W), mot, np.full(1500, E.P_hold_W),
                        np.full(1500, E.P_idle_W)]) + rng.normal(0, 10.0, 6000 + mot.size)
    t = np.arange(p.size) * 0.002
    ph = detect_phases(t, p)
    truth = np.array(["IDLE"] * 1500 + ["HOLD"] * 1500 + ["MOTION"] * mot.size + ["HOLD"] * 1500 + ["IDLE"] * 1500)
    assert np.mean(ph == truth) > 0.97
    r = identify_powers(p, ph)
    assert r.P_l_grid_W == pytest.approx(E.P_l_grid_W, rel=0.02)
    assert r.P_l_DC_W == pytest.approx(E.P_l_DC_W, rel=0.02)
    assert r.P_brk_W == pytest.approx(E.P_brk_W, rel=0.02)
