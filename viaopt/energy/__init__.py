"""The paper's grid-energy model (§2): rectifier with brake resistor, exact integration (identification
and validation against measurements: :mod:`viaopt.identify`)."""

from .breakdown import energy_breakdown
from .evaluate import Evaluation, Samples, evaluate_trajectory, sample_dynamics
from .grid import EnergyResult, cycle_energy, grid_energy, grid_power

__all__ = ["EnergyResult", "Evaluation", "cycle_energy", "energy_breakdown", "Samples", "evaluate_trajectory",
           "grid_energy", "grid_power",
           "sample_dynamics"]
