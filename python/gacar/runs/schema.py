"""What a run file's generation records hold, typed: the stats, the evaluated generation
the trainer records and the stored generation a run file gives back, with the checks that
refuse a damaged record."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from gacar._core import COMMAND_LEVELS, STEPS_PER_SECOND, genome_size
from gacar.checks import is_real, is_whole
from gacar.config import TrainConfig
from gacar.roads import training_seeds
from gacar.runs.codec import RunFileError
from gacar.simulator import MEASUREMENTS, Evaluation
from gacar.validation import ValidationScore


@dataclass(frozen=True)
class GenerationStats:
    """What a generation achieved. Counts are over every (car, training terrain) drive:
    ``finished`` those that reached the mode's finish line (the end of the road, or the
    mid-track line in mode 2), ``completed`` those that passed the last checkpoint,
    ``crashed`` those that touched a rail; ``min_finish_time`` is the shortest of those
    finishes (NaN without finishers), ``max_checkpoints`` the most checkpoints one drive
    passed. ``validation`` is the best validated car of the generation (None when the
    run has no validation terrains)."""

    generation: int
    lifetime: float
    max_fitness: float
    mean_fitness: float
    median_fitness: float
    best_index: int
    completed: int
    finished: int
    crashed: int
    min_finish_time: float
    max_checkpoints: int
    agent_steps: int
    validation: ValidationScore | None
    #: Wall time of the evaluation; not part of equality (it is not a result).
    seconds: float = field(compare=False)

    @property
    def best_car(self) -> int:
        """The car this generation would export: its best validated car, or without
        validation its fittest."""
        return self.best_index if self.validation is None else self.validation.index

    def rank(self) -> tuple:
        """Larger is a better generation to export from: by the validation score when the
        run validates, else by the max fitness; the earlier generation wins ties."""
        if self.validation is not None:
            return (*self.validation.key(), -self.generation)
        return (self.max_fitness, -self.generation)

    def to_dict(self) -> dict:
        """Plain JSON types; NaN becomes None."""
        data = {
            k: None if isinstance(v, float) and math.isnan(v) else v
            for k, v in asdict(self).items()
        }
        data["validation"] = None if self.validation is None else self.validation.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict, population: int) -> GenerationStats:
        """Inverse of :meth:`to_dict`; a missing, unknown or mistyped field, or a car
        index outside ``population``, is a ValueError."""
        if not isinstance(data, dict):
            raise ValueError(f"generation stats must be a mapping, got {type(data).__name__}")
        values = {}
        for f in fields(cls):
            if f.name not in data:
                raise ValueError(f"generation stats lack {f.name!r}")
            value = data[f.name]
            if f.name == "validation":
                if value is not None:
                    value = ValidationScore.from_dict(value, population)
            elif f.type == "int":
                if not is_whole(value) or value < 0:
                    raise ValueError(f"generation stats: {f.name} must be a count, got {value!r}")
            elif value is None:
                value = math.nan
            elif not is_real(value):
                raise ValueError(f"generation stats: {f.name} must be a number, got {value!r}")
            values[f.name] = value
        if set(data) - set(values):
            raise ValueError(
                f"generation stats have unknown keys {sorted(set(data) - set(values))}"
            )
        if not (math.isfinite(values["lifetime"]) and values["lifetime"] > 0):
            raise ValueError(f"generation stats: bad lifetime {values['lifetime']!r}")
        if values["best_index"] >= population:
            raise ValueError(
                f"generation stats: best_index must be a car 0 to {population - 1}, "
                f"got {values['best_index']}"
            )
        return cls(**values)


@dataclass(frozen=True)
class Generation:
    """One evaluated generation: its genomes, their fitness, its training terrains'
    seeds with one :class:`Evaluation` per terrain, and the state a resumed run restarts
    from (the GA generator's state before it bred the next generation, and the lifetime
    schedule's state after this one)."""

    stats: GenerationStats
    genomes: np.ndarray
    fitness: np.ndarray
    terrain_seeds: tuple[int, ...]
    evaluations: tuple[Evaluation, ...]
    rng_state: dict
    lifetime_state: dict

    def measurements(self) -> dict[str, np.ndarray]:
        """Every measurement as a ``(terrains, P)`` array, terrains in panel order."""
        return {
            name: np.stack([getattr(e, name) for e in self.evaluations]) for name in MEASUREMENTS
        }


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
        ``terrain_seeds``) as int8 codes ``(P, T, 2)``, 0 past each car's length, with the
        lengths ``(P,)``, as :meth:`gacar.Simulator.drive` takes them."""
        codes, lengths = self.output_codes, self.output_lengths
        if codes is None or lengths is None:
            raise RunFileError("this run did not record outputs (train with --record-outputs)")
        first = int(lengths[:terrain].sum())
        mine = lengths[terrain]
        padded = np.zeros((len(mine), int(mine.max(initial=0)), 2), np.int8)
        mask = np.arange(padded.shape[1])[None, :] < mine[:, None]
        padded[mask] = codes[first : first + int(mine.sum())]
        return padded, mine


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
            codes.append(outputs[mask])
            lengths.append(mine.astype(np.int64))
        record["output_codes"] = np.concatenate(codes)
        record["output_lengths"] = np.stack(lengths)
    return record


def stored_generation(record: dict[str, Any], config: TrainConfig, where: str) -> StoredGeneration:
    """The generation a run file record holds, checked against its run's ``config``; a
    damaged record raises :class:`RunFileError` naming ``where``."""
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


def portable_state(rng: np.random.Generator) -> dict:
    """The generator's state with its 128-bit integers as decimal strings, so that
    MessagePack and JSON can hold it."""
    state = rng.bit_generator.state
    return {**state, "state": {k: str(v) for k, v in state["state"].items()}}


def numpy_state(state: dict) -> dict:
    """Inverse of :func:`portable_state`."""
    return {**state, "state": {k: int(v) for k, v in state["state"].items()}}
