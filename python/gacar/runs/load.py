"""Loading a saved run: ``load_run(path)`` reads a run file (or a run folder's) into a
:class:`Run`; a file cut short by a killed run loads every complete generation and warns
how many it recovered."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gacar.config import TrainConfig
from gacar.roads import seeded_terrain
from gacar.runs.codec import RunFileError, scan, warn_if_truncated
from gacar.runs.folder import run_file
from gacar.runs.schema import StoredGeneration, stored_generation
from gacar.terrain import Terrain


@dataclass(frozen=True)
class Run:
    """A saved run: its header, config, terrain and stored generations."""

    path: Path
    header: dict[str, Any]
    config: TrainConfig
    terrain: Terrain
    generations: list[StoredGeneration]

    def generation(self, which: int | str) -> StoredGeneration:
        """Generation ``which`` (an index, or ``"best"``: the one the run exported its
        best network from, see :meth:`~gacar.runs.schema.GenerationStats.rank`)."""
        if not self.generations:
            raise RunFileError(f"{self.path}: holds no complete generation")
        if which == "best":
            return max(self.generations, key=lambda g: g.stats.rank())
        if not isinstance(which, int) or not 0 <= which < len(self.generations):
            raise RunFileError(
                f"{self.path}: generation must be 0 to {len(self.generations) - 1} or 'best', "
                f"got {which!r}"
            )
        return self.generations[which]

    def training_terrain(self, seed: int) -> Terrain:
        """The training terrain of ``seed``: the header's own terrain for the first one,
        generated from the config's terrain settings for the others."""
        if seed == self.config.terrain.seed:
            return self.terrain
        t = self.config.terrain
        return seeded_terrain(seed, t.roads, t.straight_ratio, t.candidates)


def load_run(path: str | Path) -> Run:
    """Reads a run file; a damaged, foreign or newer file raises :class:`RunFileError`."""
    path = run_file(path)
    where = str(path)
    try:
        result = scan(path)
    except FileNotFoundError:
        raise RunFileError(f"{where}: no such run file") from None
    try:
        config = TrainConfig.from_dict(result.header["config"])
        terrain = Terrain.from_dict(result.header["terrain"])
    except (ValueError, TypeError) as exc:
        raise RunFileError(f"{where}: bad header ({exc})") from None
    generations = [stored_generation(r, config, where) for r in result.records]
    warn_if_truncated(result, where)
    return Run(path, result.header, config, terrain, generations)
