"""Small training runs the tests share: a GA run of 12 cars on 5-tile roads (sensing a new
run's nine rays: 10-5-2 networks), the same under CMA-ES and under NEAT (neat-python's
shipped config for 12 genomes of the run's 10 inputs), and the
settings of the small recorded run that conftest's ``small_run`` makes once a session."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from gacar.config import LifetimeSettings, TerrainSettings, TrainConfig
from gacar.ga import GAConfig
from gacar.networks import Population, graph_arrays
from gacar.runs.folder import RunRecorder
from gacar.simulator import Graphs
from gacar.strategies import neat_default_text
from gacar.trainer import Trainer

POPULATION = 12

#: Generations of the small recorded run every module shares (conftest's ``small_run``).
RECORDED_GENERATIONS = 4
#: ``gacar train``'s options for it: 12 cars on 5-tile roads, 2 validation roads, every
#: output recorded (so that its records hold every kind of array), a lifetime growing
#: from 4 s.
RECORDED_RUN = ["train", "--quiet", "--generations", str(RECORDED_GENERATIONS),
                "--population", str(POPULATION), "--roads", "5", "--candidates", "100",
                "--validation-terrains", "2", "--record-outputs",
                "--lifetime", "4", "--lifetime-step", "2"]  # fmt: skip

SMALL = TrainConfig(
    generations=5,
    terrain=TerrainSettings(seed=1, roads=5, candidates=100),
    ga=GAConfig(population=POPULATION),
    lifetime=LifetimeSettings(initial=4.0, step=2.0, patience=2),
    validation_terrains=2,
)
CMAES = replace(SMALL, strategy="cmaes")


def neat_text(**changes: str) -> str:
    """The shipped NEAT config for a population of 12 genomes of :data:`SMALL`'s inputs,
    with ``changes`` of its keys."""
    text = neat_default_text(SMALL.sensors.inputs)
    for key, value in {"pop_size": str(POPULATION), **changes}.items():
        lines = [line for line in text.splitlines() if line.split("=")[0].strip() == key]
        assert len(lines) == 1, key
        text = text.replace(lines[0], f"{key} = {value}")
    return text


NEAT = replace(SMALL, strategy="neat", neat_config=neat_text(node_add_prob="0.6"))


def same_networks(a: Population, b: Population) -> bool:
    """Whether two populations (genome rows or graph networks) are the same, bit for bit."""
    if isinstance(a, Graphs) != isinstance(b, Graphs):
        return False
    if isinstance(a, Graphs):
        x, y = graph_arrays(a), graph_arrays(b)
        return x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def record(config: TrainConfig, file: Path) -> Trainer:
    """Trains ``config`` whole, writing its run file to ``file``."""
    trainer = Trainer(config)
    recorder = RunRecorder(trainer, file)
    trainer.run([recorder])
    recorder.close()
    return trainer
