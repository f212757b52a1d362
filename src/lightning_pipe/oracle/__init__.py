"""The Oracle: the optimal intensity schedule of a sequence by exact min-sum DP.

Pure cores: :mod:`.dp` (solver), :mod:`.energy` (terms, weights; the power model is
:mod:`lightning_pipe.power`); :mod:`.baselines` (constant and brightness-feedback schedules);
:mod:`.figure` draws a schedule with representative frames; :mod:`.cli` the commands.
"""

from lightning_pipe.oracle.dp import optimal_schedule, schedule_energy
from lightning_pipe.oracle.energy import (
    Weights,
    energy_terms,
    read_weights_file,
    schedule_energy_from_scores,
)
from lightning_pipe.power import PowerModel

__all__ = ["PowerModel", "Weights", "energy_terms", "optimal_schedule", "read_weights_file",
           "schedule_energy", "schedule_energy_from_scores"]
