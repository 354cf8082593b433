"""Identification: the model's constants from measurements, and the model checked against them.

- :mod:`~viaopt.identify.logs` — reading UR RTDE logs, power CSVs and friction recordings;
- :mod:`~viaopt.identify.lsq` — the bounded, scaled least squares with its identifiability verdict
  that every fit below uses;
- :mod:`~viaopt.identify.energy` — the grid-side constant powers, and on the arm side the torque
  constants and the constant arm power with the copper losses;
- :mod:`~viaopt.identify.payload` — the payload from the controller's model torques;
- :mod:`~viaopt.identify.friction` — the one friction fitter (``identify`` and ``identify-friction``);
- :mod:`~viaopt.identify.fitted_file` — one log → a fitted robot file;
- :mod:`~viaopt.identify.coverage` — what a log covers, recorded in the fitted file;
- :mod:`~viaopt.identify.validate` — the energy model against measured power.

Imports ``robot``, ``energy``, ``planning.external`` (a recording's derivatives) and ``fileio``;
never ``app``, ``cli`` or ``report``.
"""

from .coverage import fitted_coverage, log_coverage
from .energy import ArmPowerFit, IdentifyResult, TorqueConstantFit, detect_phases, fit_arm_power, \
    fit_torque_constants, identify_powers
from .fitted_file import LogIdentification, identify_log, identify_power_csv, write_identified
from .friction import BAND_KEYS, IDENTIFY_KEYS, FrictionFit, fit_friction, write_friction
from .logs import FrictionData, RtdeLog, is_rtde, load_friction_data, read_power_csv, read_rtde, rtde_trajectory
from .lsq import COND_MAX, BoundedFit, bounded_lsq
from .payload import PayloadFit, fit_payload
from .validate import ValidationResult, validate, validate_logs, validate_recording

__all__ = ["BAND_KEYS", "COND_MAX", "IDENTIFY_KEYS", "ArmPowerFit", "BoundedFit", "FrictionData", "FrictionFit", "IdentifyResult",
           "LogIdentification", "PayloadFit", "RtdeLog", "TorqueConstantFit", "ValidationResult", "bounded_lsq",
           "detect_phases", "fit_arm_power", "fit_friction", "fit_payload", "fit_torque_constants",
           "fitted_coverage", "identify_log", "identify_power_csv", "identify_powers", "is_rtde",
           "load_friction_data", "log_coverage", "read_power_csv", "read_rtde", "rtde_trajectory", "validate",
           "validate_logs", "validate_recording", "write_friction", "write_identified"]
