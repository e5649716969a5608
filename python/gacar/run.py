"""Saved runs: what a run file holds, typed, and the callback that writes one.

``load_run(path)`` reads ``run.msgpack`` (see :mod:`gacar.runfile` for the format) into a
:class:`Run`: its config, terrain and every stored generation with its genomes, fitness,
measurements and stats. A file cut short by a killed run loads every complete generation
and warns how many it recovered.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from gacar import COMMAND_LEVELS, STEPS_PER_SECOND, genome_size
from gacar.config import TrainConfig
from gacar.roads import seeded_terrain, training_seeds
from gacar.runfile import RunFileError, RunWriter, header_record, scan, warn_if_truncated
from gacar.simulator import MEASUREMENTS
from gacar.terrain import Terrain
from gacar.trainer import Generation, GenerationStats, Trainer, numpy_state

RUN_FILE = "run.msgpack"


@dataclass(frozen=True)
class StoredGeneration:
    """One generation as a run file keeps it: ``terrain_seeds`` are its training
    terrains in panel order, and every measurement is a ``(terrains, P)`` array; the
    recorded outputs (when the run kept them) have ``output_lengths (terrains, P)``."""

    stats: GenerationStats
    genomes: np.ndarray
    fitness: np.ndarray
    terrain_seeds: tuple[int, ...]
    measurements: dict[str, np.ndarray]
    rng_state: dict
    lifetime_state: dict
    output_codes: np.ndarray | None = None
    output_lengths: np.ndarray | None = None

    @property
    def outputs(self) -> np.ndarray | None:
        """Every step's (throttle, steer) of every car on every terrain, concatenated
        terrain after terrain and car after car, ``(sum of output_lengths, 2)`` float32:
        the commands the cars acted on."""
        if self.output_codes is None:
            return None
        return self.output_codes.astype(np.float32) / np.float32(COMMAND_LEVELS)

    def padded_outputs(self, terrain: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The outputs recorded on training terrain ``terrain`` (an index into
        ``terrain_seeds``) as ``(P, T, 2)`` float32, NaN past each car's length, with the
        lengths ``(P,)``, as :meth:`gacar.Simulator.drive` takes them."""
        outputs, lengths = self.outputs, self.output_lengths
        if outputs is None or lengths is None:
            raise RunFileError("this run did not record outputs (train with --record-outputs)")
        first = int(lengths[:terrain].sum())
        mine = lengths[terrain]
        outputs = outputs[first : first + int(mine.sum())]
        padded = np.full((len(mine), int(mine.max(initial=0)), 2), np.nan, np.float32)
        mask = np.arange(padded.shape[1])[None, :] < mine[:, None]
        padded[mask] = outputs
        return padded, mine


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
        best network from, see :meth:`GenerationStats.rank`)."""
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
    path = Path(path)
    if path.is_dir():
        path = path / RUN_FILE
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
    generations = [_stored(r, config, where) for r in result.records]
    warn_if_truncated(result, where)
    return Run(path, result.header, config, terrain, generations)


def _stored(record: dict[str, Any], config: TrainConfig, where: str) -> StoredGeneration:
    n = record.get("generation")
    what = f"{where}: generation {n}"
    population = config.ga.population
    try:
        stats = GenerationStats.from_dict(record["stats"], population)
        if stats.generation != n:
            raise RunFileError(f"{what}: its stats say generation {stats.generation}")
        lifetime_steps = round(stats.lifetime * STEPS_PER_SECOND)
        genomes = _array(record, "genomes", np.float32, 2, what)
        if genomes.shape[1] != genome_size(config.layers) or not np.isfinite(genomes).all():
            raise RunFileError(
                f"{what}: genomes must be finite, {genome_size(config.layers)} per row"
            )
        _check_rng_state(record["rng_state"], what)
        fitness = _array(record, "fitness", np.float64, 1, what)
        seeds = record["terrain_seeds"]
        if not isinstance(seeds, list) or len(seeds) != config.terrains:
            raise RunFileError(f"{what}: terrain_seeds must list its {config.terrains} terrains")
        if seeds != training_seeds(
            config.terrain.seed, config.terrains, config.new_terrains_every, stats.generation
        ):
            raise RunFileError(f"{what}: terrain_seeds are not the ones its config trains on")
        panel = (config.terrains, population)
        measurements = record["measurements"]
        if not isinstance(measurements, dict) or set(measurements) != set(MEASUREMENTS):
            raise RunFileError(f"{what}: measurements must be {', '.join(MEASUREMENTS)}")
        for name, values in measurements.items():
            if not isinstance(values, np.ndarray) or values.shape != panel:
                raise RunFileError(f"{what}: measurement {name} must have shape {panel}")
        codes = record.get("output_codes")
        lengths = record.get("output_lengths")
        if codes is not None:
            codes = _array(record, "output_codes", np.int8, 2, what)
            lengths = _array(record, "output_lengths", np.int64, 2, what)
            if (
                lengths.shape != panel
                or lengths.min(initial=1) < 1
                or lengths.max(initial=1) > lifetime_steps
                or codes.shape != (lengths.sum(), 2)
                or np.abs(codes.astype(np.int16)).max(initial=0) > COMMAND_LEVELS
            ):
                raise RunFileError(f"{what}: output codes do not match their lengths")
        if genomes.shape[0] != population or fitness.shape != (population,):
            raise RunFileError(f"{what}: expected {population} genomes and fitness values")
        return StoredGeneration(
            stats,
            genomes,
            fitness,
            tuple(seeds),
            measurements,
            dict(record["rng_state"]),
            dict(record["lifetime"]),
            codes,
            lengths,
        )
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise RunFileError(f"{what} is damaged ({exc!r})") from None


def _check_rng_state(state: object, what: str) -> None:
    """Refuses a GA generator state that numpy's PCG64 would not take."""
    try:
        np.random.PCG64().state = numpy_state(state)  # type: ignore[arg-type]
    except (KeyError, TypeError, ValueError, AttributeError):
        raise RunFileError(f"{what}: bad random generator state") from None


def _array(record: dict, key: str, dtype: type, ndim: int, what: str) -> np.ndarray:
    value = record[key]
    if not isinstance(value, np.ndarray) or value.dtype != dtype or value.ndim != ndim:
        raise RunFileError(f"{what}: {key} must be a {ndim}-D {np.dtype(dtype)} array")
    return value


def generation_record(generation: Generation) -> dict[str, Any]:
    """The run file record of an evaluated generation."""
    record: dict[str, Any] = {
        "generation": generation.stats.generation,
        "stats": generation.stats.to_dict(),
        "genomes": generation.genomes,
        "fitness": generation.fitness,
        "terrain_seeds": list(generation.terrain_seeds),
        "measurements": generation.measurements(),
        "rng_state": generation.rng_state,
        "lifetime": generation.lifetime_state,
    }
    if generation.evaluations[0].outputs is not None:
        codes, lengths = [], []
        for evaluation in generation.evaluations:
            outputs, mine = np.asarray(evaluation.outputs), np.asarray(evaluation.output_lengths)
            mask = np.arange(outputs.shape[1])[None, :] < mine[:, None]
            # The core records the commands the cars acted on: exact multiples of 1/127.
            codes.append(np.rint(outputs[mask] * COMMAND_LEVELS).astype(np.int8))
            lengths.append(mine.astype(np.int64))
        record["output_codes"] = np.concatenate(codes)
        record["output_lengths"] = np.stack(lengths)
    return record


class RunRecorder:
    """A trainer callback that appends each generation to the run file at ``path``; a new
    run writes the header first, a resumed one continues the file after its last complete
    record."""

    def __init__(self, trainer: Trainer, path: Path, resume: bool = False) -> None:
        self.path = Path(path)
        if resume:
            self._writer = RunWriter(self.path)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            header = header_record(
                trainer.config.to_dict(),
                trainer.terrain.to_dict(),
                datetime.now(timezone.utc).isoformat(timespec="seconds"),
            )
            self._writer = RunWriter(self.path, header)

    def __call__(self, trainer: Trainer, generation: Generation) -> None:
        self._writer.append(generation_record(generation))

    def close(self) -> None:
        """Closes the file."""
        self._writer.close()
