"""What a run file's generation records hold, typed: the stats, the evaluated generation
the trainer records and the stored generation a run file gives back, with the checks that
refuse a damaged record."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from functools import cached_property
from typing import Any

import numpy as np

from gacar._core import COMMAND_LEVELS, STEPS_PER_SECOND, genome_size
from gacar.checks import is_real, is_whole
from gacar.config import TrainConfig
from gacar.lifetime import MAX_LIFETIME, LifetimeSchedule
from gacar.roads import training_seeds
from gacar.runs.codec import PackedCodes, RunFileError
from gacar.simulator import MEASUREMENTS, Evaluation
from gacar.test_system import MAX_TIME as VALIDATION_TIME
from gacar.validation import ValidationScore

#: The dtype of each measurement, as the simulator gives them.
MEASUREMENT_DTYPES = {
    "checkpoint_score": np.dtype("<f8"),
    "checkpoints_passed": np.dtype("<i8"),
    "crashed": np.dtype("|b1"),
    "alive_time": np.dtype("<f8"),
    "completed": np.dtype("|b1"),
    "finish_time": np.dtype("<f8"),
    "distance": np.dtype("<f8"),
    "displacement": np.dtype("<f8"),
    "average_speed": np.dtype("<f8"),
}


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
    recorded outputs (when the run kept them) have ``output_lengths (terrains, P)``.

    The recorded outputs stay compressed, as the file holds them, until
    :attr:`output_codes` is first read; a compressed stream that does not give what its
    record declares raises :class:`RunFileError` then."""

    stats: GenerationStats
    genomes: np.ndarray
    fitness: np.ndarray
    terrain_seeds: tuple[int, ...]
    measurements: dict[str, np.ndarray]
    rng_state: dict
    lifetime_state: dict
    output_lengths: np.ndarray | None = None
    #: The recorded outputs as stored (see :attr:`output_codes`).
    packed_codes: PackedCodes | np.ndarray | None = field(default=None, repr=False)
    #: Where the generation was read from, for error messages.
    source: str = field(default="", repr=False, compare=False)

    @cached_property
    def output_codes(self) -> np.ndarray | None:
        """Every step's (throttle, steer) of every car on every terrain as int8 command
        codes (multiples of 1/127), ``(sum of output_lengths, 2)``; None when the run did
        not record outputs."""
        codes = self.packed_codes
        if not isinstance(codes, PackedCodes):
            return codes
        what = f"{self.source}: generation {self.stats.generation}: output codes"
        try:
            array = codes.inflate()
        except RunFileError as exc:
            raise RunFileError(f"{what}: {exc}") from None
        if array.size and int(array.min()) < -COMMAND_LEVELS:
            raise RunFileError(f"{what} go past +-{COMMAND_LEVELS}")
        return array

    @property
    def outputs(self) -> np.ndarray | None:
        """Every step's (throttle, steer) of every car on every terrain, concatenated
        terrain after terrain and car after car, ``(sum of output_lengths, 2)`` float32:
        the commands the cars acted on."""
        codes = self.output_codes
        if codes is None:
            return None
        return _commands(codes)

    def padded_outputs(self, terrain: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The outputs recorded on training terrain ``terrain`` (an index into
        ``terrain_seeds``) as ``(P, T, 2)`` float32, NaN past each car's length, with the
        lengths ``(P,)``, as :meth:`gacar.Simulator.drive` takes them."""
        codes, lengths = self.output_codes, self.output_lengths
        if codes is None or lengths is None:
            raise RunFileError("this run did not record outputs (train with --record-outputs)")
        first = int(lengths[:terrain].sum())
        mine = lengths[terrain]
        outputs = _commands(codes[first : first + int(mine.sum())])
        padded = np.full((len(mine), int(mine.max(initial=0)), 2), np.nan, np.float32)
        mask = np.arange(padded.shape[1])[None, :] < mine[:, None]
        padded[mask] = outputs
        return padded, mine


def _commands(codes: np.ndarray) -> np.ndarray:
    """Command codes as the float32 commands the cars acted on."""
    return codes.astype(np.float32) / np.float32(COMMAND_LEVELS)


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


def stored_generation(
    record: dict[str, Any],
    config: TrainConfig,
    where: str,
    schedule: LifetimeSchedule | None = None,
) -> StoredGeneration:
    """The generation a run file record holds, checked against its run's ``config``
    (shapes, dtypes, seeds, car indices, the stats against the arrays they were computed
    from) before anything is computed from it; a damaged record raises
    :class:`RunFileError` naming ``where`` and the generation.

    ``schedule`` is the run's lifetime schedule as it stood before this generation (its
    state after the previous one): the record's lifetime must be the one it gives, and
    its stored schedule state the one updating it with the record's stats gives (the
    schedule is updated in place). None skips those checks."""
    n = record.get("generation") if isinstance(record, dict) else None
    what = f"{where}: generation {n}"
    try:
        return _stored_generation(record, config, what, where, schedule)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as exc:
        raise RunFileError(f"{what} is damaged ({exc!r})") from None


def _stored_generation(
    record: dict[str, Any],
    config: TrainConfig,
    what: str,
    where: str,
    schedule: LifetimeSchedule | None,
) -> StoredGeneration:
    population, terrains = config.ga.population, config.terrains
    expected = {"generation", "stats", "genomes", "fitness", "terrain_seeds"}
    expected |= {"measurements", "rng_state", "lifetime"}
    outputs = {"output_codes", "output_lengths"}
    keys = set(record)
    if not expected <= keys or keys - expected - outputs:
        raise RunFileError(
            f"{what}: a record holds {', '.join(sorted(expected))} and the recorded outputs, "
            f"got {', '.join(sorted(map(str, keys)))}"
        )
    stats = GenerationStats.from_dict(record["stats"], population)
    if stats.generation != record["generation"]:
        raise RunFileError(f"{what}: its stats say generation {stats.generation}")
    if stats.lifetime > MAX_LIFETIME:
        raise RunFileError(f"{what}: lifetime {stats.lifetime!r} s is over {MAX_LIFETIME:g} s")
    if schedule is not None and stats.lifetime != schedule.lifetime:
        raise RunFileError(
            f"{what}: lifetime {stats.lifetime!r} s is not the {schedule.lifetime!r} s its "
            "lifetime schedule gives"
        )
    lifetime_steps = round(stats.lifetime * STEPS_PER_SECOND)
    genes = genome_size(config.layers)
    genomes = record["genomes"]
    if (
        not isinstance(genomes, np.ndarray)
        or genomes.dtype != np.float32
        or genomes.shape != (population, genes)
        or not np.isfinite(genomes).all()
    ):
        raise RunFileError(
            f"{what}: genomes must be {population} rows of finite float32, {genes} per row"
        )
    fitness = _array(record, "fitness", np.float64, (population,), what)
    if not np.isfinite(fitness).all():
        raise RunFileError(f"{what}: fitness must be finite")
    seeds = record["terrain_seeds"]
    if not isinstance(seeds, list) or len(seeds) != terrains:
        raise RunFileError(f"{what}: terrain_seeds must list its {terrains} terrains")
    if seeds != training_seeds(
        config.terrain.seed, terrains, config.new_terrains_every, stats.generation
    ):
        raise RunFileError(f"{what}: terrain_seeds are not the ones its config trains on")
    panel = (terrains, population)
    measurements = record["measurements"]
    if not isinstance(measurements, dict) or set(measurements) != set(MEASUREMENTS):
        raise RunFileError(f"{what}: measurements must be {', '.join(MEASUREMENTS)}")
    for name, values in measurements.items():
        if (
            not isinstance(values, np.ndarray)
            or values.shape != panel
            or values.dtype != MEASUREMENT_DTYPES[name]
        ):
            raise RunFileError(
                f"{what}: measurement {name} must be a {MEASUREMENT_DTYPES[name]} array of "
                f"shape {panel}"
            )
    _check_stats(stats, fitness, measurements, config, lifetime_steps, what)
    _check_rng_state(record["rng_state"], what)
    lifetime = _check_lifetime(record["lifetime"], stats, config, schedule, what)
    codes, lengths = record.get("output_codes"), record.get("output_lengths")
    if (codes is None) != (lengths is None) or (codes is not None) != config.record_outputs:
        raise RunFileError(
            f"{what}: a run that records its outputs has output_codes and output_lengths, "
            "another neither"
        )
    if lengths is not None:
        lengths = _array(record, "output_lengths", np.int64, panel, what)
        rows = int(lengths.sum())
        if (
            lengths.min(initial=1) < 1
            or lengths.max(initial=1) > lifetime_steps
            or rows != stats.agent_steps
        ):
            raise RunFileError(
                f"{what}: output codes do not match their lengths (1 to {lifetime_steps} "
                f"steps each, {stats.agent_steps} in all)"
            )
        shape = (rows, 2)
        if isinstance(codes, PackedCodes):
            if codes.shape != shape:  # checked before anything is inflated
                raise RunFileError(f"{what}: output codes of shape {codes.shape}, not {shape}")
        else:
            codes = _array(record, "output_codes", np.int8, shape, what)
            if codes.size and int(codes.min()) < -COMMAND_LEVELS:
                raise RunFileError(f"{what}: output codes go past +-{COMMAND_LEVELS}")
    return StoredGeneration(
        stats,
        genomes,
        fitness,
        tuple(seeds),
        measurements,
        dict(record["rng_state"]),
        lifetime,
        lengths,
        codes,
        where,
    )


def _check_stats(
    stats: GenerationStats,
    fitness: np.ndarray,
    measurements: dict[str, np.ndarray],
    config: TrainConfig,
    lifetime_steps: int,
    what: str,
) -> None:
    """Refuses stats that are not the ones the trainer computes from these arrays."""
    best = int(np.argmax(fitness))
    low, high = float(fitness.min()), float(fitness.max())
    finish = measurements["finish_time"]
    finished = np.isfinite(finish)
    expected = {
        "best_index": best,
        "max_fitness": float(fitness[best]),
        "completed": int(measurements["completed"].sum()),
        "crashed": int(measurements["crashed"].sum()),
        "finished": int(finished.sum()),
        "max_checkpoints": int(measurements["checkpoints_passed"].max()),
    }
    for name, value in expected.items():
        if getattr(stats, name) != value:
            raise RunFileError(
                f"{what}: stats say {name} {getattr(stats, name)!r}, its arrays {value!r}"
            )
    minimum = float(finish[finished].min()) if finished.any() else math.nan
    same = (
        math.isnan(stats.min_finish_time)
        if math.isnan(minimum)
        else minimum == stats.min_finish_time
    )
    if not same:
        raise RunFileError(
            f"{what}: stats say min_finish_time {stats.min_finish_time!r}, its arrays {minimum!r}"
        )
    # Sums may round differently elsewhere: these two are checked to a tolerance.
    tolerance = 1e-9 * (1.0 + max(abs(low), abs(high)))
    for name, value in (("mean_fitness", fitness.mean()), ("median_fitness", np.median(fitness))):
        if not abs(getattr(stats, name) - float(value)) <= tolerance:
            raise RunFileError(
                f"{what}: stats say {name} {getattr(stats, name)!r}, its fitness {float(value)!r}"
            )
    most = config.terrains * config.ga.population * lifetime_steps
    if stats.agent_steps > most:
        raise RunFileError(f"{what}: {stats.agent_steps} agent steps, more than {most}")
    if not math.isfinite(stats.seconds) or stats.seconds < 0:
        raise RunFileError(f"{what}: bad evaluation time {stats.seconds!r}")
    validation = stats.validation
    if (validation is None) != (config.validation_terrains == 0):
        raise RunFileError(
            f"{what}: a validation score is there exactly when the run has validation terrains"
        )
    if validation is not None:
        terrains = config.validation_terrains
        completed = validation.completed * terrains
        if (
            abs(completed - round(completed)) > 1e-9
            or math.isnan(validation.finish_time) != (round(completed) == 0)
            or validation.finish_time > VALIDATION_TIME
        ):
            raise RunFileError(
                f"{what}: a validation score of {validation.completed!r} of {terrains} terrains "
                f"completed in {validation.finish_time!r} s (at most {VALIDATION_TIME:g} s each)"
            )
        order = np.argsort(-fitness, kind="stable")[: config.validation_candidates]
        if validation.index not in order or validation.fitness != float(fitness[validation.index]):
            raise RunFileError(
                f"{what}: validation car {validation.index} is not one of its "
                f"{config.validation_candidates} fittest cars, with their fitness"
            )


def _check_lifetime(
    state: Any,
    stats: GenerationStats,
    config: TrainConfig,
    schedule: LifetimeSchedule | None,
    what: str,
) -> dict:
    """The record's lifetime schedule state, which must be a schedule of the config's
    settings and (given the schedule before this generation) the state the trainer
    reached with these stats."""
    if not isinstance(state, dict):
        raise RunFileError(f"{what}: the lifetime schedule state must be a mapping")
    try:
        stored = LifetimeSchedule.from_dict(state)
    except (TypeError, ValueError) as exc:
        raise RunFileError(f"{what}: bad lifetime schedule state ({exc})") from None
    if config.lifetime.schedule().to_dict() != {**stored.to_dict(), **_FRESH}:
        raise RunFileError(f"{what}: the lifetime schedule's settings are not its config's")
    if schedule is not None:
        schedule.update(stats.max_fitness, stats.finished > 0)
        if stored.to_dict() != schedule.to_dict():
            raise RunFileError(
                f"{what}: the lifetime schedule state is not the one its stats lead to"
            )
    return dict(state)


#: The state of a schedule that has seen no generation.
_FRESH = {"growths": 0, "stale_generations": 0, "best": None, "frozen": False}


def _check_rng_state(state: object, what: str) -> None:
    """Refuses a GA generator state other than one :func:`portable_state` writes of a
    PCG64 generator."""
    ok = (
        isinstance(state, dict)
        and set(state) == {"bit_generator", "state", "has_uint32", "uinteger"}
        and state["bit_generator"] == "PCG64"
        and isinstance(state["state"], dict)
        and set(state["state"]) == {"state", "inc"}
        and all(_is_u128(v) for v in state["state"].values())
        and int(state["state"]["inc"]) % 2 == 1
        and type(state["has_uint32"]) is int
        and state["has_uint32"] in (0, 1)
        and type(state["uinteger"]) is int
        and 0 <= state["uinteger"] < 2**32
    )
    if ok:
        try:
            np.random.PCG64().state = numpy_state(state)  # type: ignore[arg-type]
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError):
            ok = False
    if not ok:
        raise RunFileError(f"{what}: bad random generator state")


def _is_u128(value: object) -> bool:
    """The decimal digits of a number below 2**128, as :func:`portable_state` writes it."""
    return (
        isinstance(value, str)
        and 0 < len(value) <= 39
        and value.isascii()
        and value.isdigit()
        and (value == "0" or value[0] != "0")
        and int(value) < 2**128
    )


def _array(record: dict, key: str, dtype: type, shape: tuple[int, ...], what: str) -> np.ndarray:
    value = record[key]
    if not isinstance(value, np.ndarray) or value.dtype != dtype or value.shape != shape:
        raise RunFileError(f"{what}: {key} must be a {np.dtype(dtype)} array of shape {shape}")
    return value


def portable_state(rng: np.random.Generator) -> dict:
    """The generator's state with its 128-bit integers as decimal strings, so that
    MessagePack and JSON can hold it."""
    state = rng.bit_generator.state
    return {**state, "state": {k: str(v) for k, v in state["state"].items()}}


def numpy_state(state: dict) -> dict:
    """Inverse of :func:`portable_state`."""
    return {**state, "state": {k: int(v) for k, v in state["state"].items()}}
