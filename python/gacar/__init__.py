"""gacar: evolve neural-network drivers with a genetic algorithm on procedural roads.

The simulation (cars on a rapier2d track, ray sensors, batched networks) runs in the Rust
extension ``gacar._core``; terrain, the genetic algorithm, fitness and save formats are
Python. Everything a user needs is importable from here::

    import gacar

    trainer = gacar.train(gacar.TrainConfig(generations=40))
    report = gacar.test_network(
        trainer.best_genome, trainer.config.layers, rays=trainer.config.rays
    )
"""

from gacar._core import (
    COMMAND_LEVELS,
    STEPS_PER_SECOND,
    CarConfig,
    Graphs,
    Rules,
    SensorConfig,
    Track,
    __version__,
    genome_size,
)
from gacar.batch import BatchSim
from gacar.config import TrainConfig
from gacar.envs.registration import register_envs
from gacar.errors import GacarError, GacarWarning
from gacar.limit import limit_time, reference_drive
from gacar.network_file import NetworkFileError, load_network, save_network
from gacar.road_file import Road, RoadFileError, load_road, save_road
from gacar.rules import RoadRules, RuleSettings
from gacar.runs.codec import RunFileError, RunFileWarning
from gacar.runs.load import load_run
from gacar.runs.replay import ReplayMismatch
from gacar.sensors import RaySettings
from gacar.simulator import (
    MEASUREMENTS,
    RULE_MEASUREMENTS,
    Evaluation,
    Record,
    Simulator,
    evaluate_panel,
)
from gacar.terrain import Terrain, generate_terrain
from gacar.test_system import hand_written_driver, test_controller, test_network
from gacar.trainer import Trainer, train

# Registers gacar/Track-v0 with Gymnasium when it is installed (pip install "gacar[gym]").
register_envs()

__all__ = [
    "COMMAND_LEVELS",
    "MEASUREMENTS",
    "RULE_MEASUREMENTS",
    "STEPS_PER_SECOND",
    "BatchSim",
    "CarConfig",
    "Evaluation",
    "GacarError",
    "GacarWarning",
    "Graphs",
    "NetworkFileError",
    "RaySettings",
    "Record",
    "ReplayMismatch",
    "Road",
    "RoadFileError",
    "RoadRules",
    "RuleSettings",
    "Rules",
    "RunFileError",
    "RunFileWarning",
    "SensorConfig",
    "Simulator",
    "Terrain",
    "Track",
    "TrainConfig",
    "Trainer",
    "__version__",
    "evaluate_panel",
    "generate_terrain",
    "genome_size",
    "hand_written_driver",
    "limit_time",
    "load_network",
    "load_road",
    "load_run",
    "reference_drive",
    "save_network",
    "save_road",
    "test_controller",
    "test_network",
    "train",
]
