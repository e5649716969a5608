"""gacar: evolve neural-network drivers with a genetic algorithm on procedural roads.

The simulation (cars on a rapier2d track, ray sensors, batched networks) runs in the Rust
extension ``gacar._core``; terrain, the genetic algorithm, fitness and save formats are
Python.
"""

from gacar._core import (
    COMMAND_LEVELS,
    STEPS_PER_SECOND,
    CarConfig,
    SensorConfig,
    Track,
    __version__,
    genome_size,
)
from gacar.batch import BatchSim
from gacar.envs.registration import register_envs
from gacar.simulator import MEASUREMENTS, Evaluation, Record, Simulator

# Registers gacar/Track-v0 with Gymnasium when it is installed (pip install "gacar[gym]").
register_envs()

__all__ = [
    "COMMAND_LEVELS",
    "MEASUREMENTS",
    "STEPS_PER_SECOND",
    "BatchSim",
    "CarConfig",
    "Evaluation",
    "Record",
    "SensorConfig",
    "Simulator",
    "Track",
    "__version__",
    "genome_size",
]
