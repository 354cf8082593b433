"""What a log covers (joint speeds and torques), and the fitting log's coverage recorded in the header
of a robot file written by ``viaopt identify``: a model fitted on one log extrapolates on a log that
leaves these ranges, and ``viaopt validate`` says which held-out logs do."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..planning.external import SampledTrajectory
from ..robot import dynamics as dyn

#: the machine-readable header line of a fitted file: the fitting log's top joint speeds [rad/s]
COVERAGE_TAG = "viaopt-identify-coverage:"
#: a held-out log is covered when no joint is faster than COVERAGE_SLACK × the fitting log's top speed
#: plus COVERAGE_ABS_SLACK_RAD_S (a joint that stays below about 1 deg/s in both logs is at rest for
#: the energy, whatever its noise) [-, rad/s]
COVERAGE_SLACK = 1.05
COVERAGE_ABS_SLACK_RAD_S = 0.02


def standstill(qd: np.ndarray, tol_rad_s: float = 0.005) -> np.ndarray:
    """Per sample, whether no axis moves faster than ``tol_rad_s`` [rad/s]; ``qd`` (N, n) [rad/s]."""
    return np.all(np.abs(qd) < tol_rad_s, axis=1)


def log_coverage(robot, traj: SampledTrajectory, torque=None) -> dict:
    """What a log covers, per axis: the joint-speed range ``|q̇|`` [rad/s] and the joint-torque range
    [N·m] (the controller's ``target_moment`` when given, else the model's gear torques), plus the
    duration [s], the samples and the fraction of samples at rest [-] (no axis faster than 0.005
    rad/s).  A model fitted on one log extrapolates on a log that leaves these ranges.

    Parameters
    ----------
    robot : Robot
        Names the axes (and gives the gear torques without ``torque``).
    traj : SampledTrajectory
        The log's trajectory (t [s], q [rad], qd [rad/s], qdd [rad/s²]).
    torque : (N, n), optional
        Joint torques [N·m].

    Returns
    -------
    dict
        ``{axes: [{axis, speed_range_rad_s, torque_range_Nm}], duration_s, samples, rest_fraction}``
        (the ``coverage`` of ``viaopt identify --json``).
    """
    qd = np.asarray(traj.qd, float)
    tau = np.asarray(torque, float) if torque is not None else dyn.gear_torques(robot, traj.q, traj.qd, traj.qdd)
    aq = np.abs(qd)
    axes = [{"axis": a.name, "speed_range_rad_s": [float(aq[:, i].min()), float(aq[:, i].max())],
             "torque_range_Nm": [float(np.nanmin(tau[:, i])), float(np.nanmax(tau[:, i]))]}
            for i, a in enumerate(robot.axes)]
    return {"axes": axes, "duration_s": float(traj.t[-1] - traj.t[0]), "samples": int(qd.shape[0]),
            "rest_fraction": float(np.mean(standstill(qd)))}


def top_speeds_text(coverage: dict | None) -> str:
    """The top joint speed of every axis of a :func:`log_coverage`, in words [rad/s] ("n/a" without)."""
    if not coverage:
        return "n/a"
    return ", ".join(f"{a['axis']} {a['speed_range_rad_s'][1]:.2f}" for a in coverage["axes"]) + " rad/s"


def coverage_header(source: str, coverage: dict) -> str:
    """The header lines of a fitted robot file that record the fitting log ``source``'s top speeds."""
    head = ("# Fitted on joint speeds |qd| up to " + top_speeds_text(coverage) + "; `viaopt validate` on held-out "
            "logs says which of them leave this range (the fit extrapolates there).\n")
    cov = {a["axis"]: a["speed_range_rad_s"][1] for a in coverage["axes"]}
    return head + f"# {COVERAGE_TAG} {json.dumps({'log': Path(source).name, 'max_speed_rad_s': cov})}\n"


def fitted_coverage(robot) -> dict | None:
    """The fitting log's coverage recorded in a fitted robot file's header (``{log, max_speed_rad_s:
    {axis: rad/s}}``), or None for a file not written by ``viaopt identify``."""
    src = getattr(robot, "source", None)
    try:
        text = Path(src).read_text(encoding="utf-8") if src else ""
    except (OSError, TypeError, ValueError):
        return None
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        if COVERAGE_TAG in line:
            try:
                return json.loads(line.split(COVERAGE_TAG, 1)[1])
            except ValueError:
                return None
    return None


def outside_fit(top: dict, fitted: dict) -> list[str]:
    """The axes of ``top`` (``{axis: rad/s}``, a held-out log's top joint speeds) faster than
    :data:`COVERAGE_SLACK` × the fitting log's (``fitted``, :func:`fitted_coverage`) plus
    :data:`COVERAGE_ABS_SLACK_RAD_S`."""
    lim = fitted.get("max_speed_rad_s", {})
    return [a for a, v in top.items() if a in lim and v > COVERAGE_SLACK * lim[a] + COVERAGE_ABS_SLACK_RAD_S]
