"""The paper's GA (:mod:`gacar.ga`) behind the ask/tell seam of
:class:`gacar.strategies.Strategy`.

It draws from the generator it is given (the trainer's, seeded with the run's seed), so
that a run under it is bit for bit the run the trainer made before strategies existed:
the first population from :meth:`GAConfig.random_population`, every next one from
:meth:`GAConfig.next_generation`. Its state is the generator's and the current genomes.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from gacar._core import genome_size
from gacar.ga import GAConfig
from gacar.random_state import numpy_state, portable_state
from gacar.strategies import check_fitness


class PaperGA:
    """The paper's GA with ``config`` over MLPs with ``layers``, drawing from ``rng``;
    generation 0 is ``first`` when given (a run that starts from a teacher,
    :func:`gacar.imitation.first_population`), else random genomes."""

    def __init__(
        self,
        config: GAConfig,
        layers: tuple[int, ...],
        rng: np.random.Generator,
        first: np.ndarray | None = None,
    ) -> None:
        self.config = config
        self.layers = tuple(layers)
        self.rng = rng
        size = genome_size(list(layers))
        if first is not None and first.shape != (config.population, size):
            raise ValueError(
                f"the first population must have shape ({config.population}, {size}), "
                f"got {first.shape}"
            )
        self.genomes = config.random_population(rng, size) if first is None else first
        self._asked = False

    def ask(self) -> np.ndarray:
        """This generation's genomes, float32 ``(population, genome size)``."""
        self._asked = True
        return self.genomes

    def tell(self, fitness: np.ndarray) -> None:
        """Breeds the next generation from the fitness of the asked one."""
        if not self._asked:
            raise RuntimeError("tell comes after ask")
        values = check_fitness(fitness, len(self.genomes))
        self.genomes, _ = self.config.next_generation(self.genomes, values, self.rng)
        self._asked = False

    def settings(self) -> dict[str, Any]:
        """What the GA was made with: its settings and the network's layers."""
        return {**asdict(self.config), "layers": list(self.layers)}

    def state(self) -> dict[str, Any]:
        """The GA settings, the generator's state and the genomes to ask next, taken
        between generations."""
        if self._asked:
            raise RuntimeError("state is taken between generations: tell the asked genomes first")
        return {
            "strategy": "ga",
            "settings": self.settings(),
            "random": portable_state(self.rng),
            "genomes": self.genomes.copy(),
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> PaperGA:
        """The GA ``state`` was taken from, as it was."""
        if state.get("strategy") != "ga":
            raise ValueError(f"not a GA state: strategy {state.get('strategy')!r}")
        settings = dict(state["settings"])
        layers = tuple(settings.pop("layers"))
        rng = np.random.default_rng()
        strategy = cls.__new__(cls)
        strategy.config, strategy.layers, strategy.rng = GAConfig(**settings), layers, rng
        rng.bit_generator.state = numpy_state(state["random"])
        strategy.genomes = np.asarray(state["genomes"], dtype=np.float32).copy()
        strategy._asked = False
        return strategy
