"""The checks that refuse a damaged generation record: :func:`stored_generations` gives
the generations a run file's records hold, each checked against its run's config before
anything is computed from it.

Values that must agree, agree: every measurement is one the simulation core can give
(:func:`~gacar.runs.measurement_checks.check_measurements` for each bound), each
generation's fitness is the one its measurements and the config give, recomputed with
the trainer's own functions (:meth:`gacar.fitness.Fitness.on_panels`) and equal bit for
bit, and the stats (:func:`gacar.generations.generation_stats`), best car and lifetime
follow from them. Every check runs over all generations at once.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from gacar._core import COMMAND_LEVELS, genome_size, steps_in
from gacar.checks import is_whole
from gacar.config import TrainConfig
from gacar.generations import (
    STATS_MEASUREMENTS,
    GenerationStats,
    generation_stats,
    record_measurements,
)
from gacar.lifetime import MAX_LIFETIME, LifetimeSchedule
from gacar.networks import COMMAND_OUTPUTS, Population, graphs_from_arrays
from gacar.random_state import is_portable_state
from gacar.roads import time_limit, training_seeds
from gacar.runs.arrays import PackedCodes
from gacar.runs.codec import RunFileError
from gacar.runs.measurement_checks import check_measurements
from gacar.runs.records import MEASUREMENT_DTYPES, StoredGeneration
from gacar.validation import ValidationScore

if TYPE_CHECKING:
    from gacar.terrain import Terrain


def stored_generation(
    record: dict[str, Any],
    config: TrainConfig,
    where: str,
    schedule: LifetimeSchedule | None = None,
    terrain: Terrain | None = None,
) -> StoredGeneration:
    """The generation a run file record holds, checked against its run's ``config``
    (shapes, dtypes, seeds, car indices, every measurement within what the simulation
    gives, the fitness against the measurements, the stats against the arrays they were
    computed from) before anything is computed from it; a damaged record raises
    :class:`RunFileError` naming ``where`` and the generation.

    ``schedule`` is the run's lifetime schedule as it stood before this generation (its
    state after the previous one): the record's lifetime must be the one it gives, and
    its stored schedule state the one updating it with the record's stats gives (the
    schedule itself is not changed). None skips those checks.

    ``terrain`` is the run's first training terrain (its header's): the drives on it are
    held to its exact checkpoints and their scores; None bounds them by what any road
    of the run's size could give (see :func:`~gacar.runs.measurement_checks.check_measurements`)."""
    return stored_generations([record], config, where, schedule, terrain)[0]


def stored_generations(
    records: list[dict[str, Any]],
    config: TrainConfig,
    where: str,
    schedule: LifetimeSchedule | None = None,
    terrain: Terrain | None = None,
) -> list[StoredGeneration]:
    """:func:`stored_generation` of every record of a run, in order, each record's
    schedule the one its predecessor's state gives; the measurements, fitness and stats
    of all of them are checked against each other at once."""
    generations = []
    for record in records:
        n = record.get("generation") if isinstance(record, dict) else None
        what = f"{where}: generation {n}"
        try:
            generation = _stored_generation(record, config, what, where, schedule)
        except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as exc:
            raise RunFileError(f"{what} is damaged ({exc!r})") from None
        generations.append(generation)
        if schedule is not None:
            schedule = generation.schedule
    if generations:
        try:
            panels = measurement_panels(generations)
            check_measurements(generations, panels, config, where, terrain)
            _check_fitness(generations, panels, config, where)
            _check_stats(generations, panels, config, where)
        except (TypeError, ValueError, OverflowError) as exc:
            raise RunFileError(f"{where}: damaged generation stats ({exc!r})") from None
    return generations


def _stored_generation(
    record: dict[str, Any],
    config: TrainConfig,
    what: str,
    where: str,
    schedule: LifetimeSchedule | None,
) -> StoredGeneration:
    terrains = config.terrains
    keys = set(record)
    if not keys >= _RECORD_KEYS or keys - _RECORD_KEYS - _OUTPUT_KEYS - {"strategy_state"}:
        raise RunFileError(
            f"{what}: a record holds {', '.join(sorted(_RECORD_KEYS))} and the recorded "
            f"outputs, got {', '.join(sorted(map(str, keys)))}"
        )
    population = config.ga.population
    genomes = _genomes(record["genomes"], config, what)
    stats = GenerationStats.from_dict(record["stats"], population)
    if not is_whole(record["generation"]) or stats.generation != record["generation"]:
        raise RunFileError(f"{what}: its stats say generation {stats.generation}")
    if stats.lifetime > MAX_LIFETIME:
        raise RunFileError(f"{what}: lifetime {stats.lifetime!r} s is over {MAX_LIFETIME:g} s")
    if schedule is not None and stats.lifetime != schedule.lifetime:
        raise RunFileError(
            f"{what}: lifetime {stats.lifetime!r} s is not the {schedule.lifetime!r} s its "
            "lifetime schedule gives"
        )
    lifetime_steps = steps_in(stats.lifetime)
    fitness = _array(record, "fitness", _FLOAT64, (population,), what)
    if not np.isfinite(fitness).all():
        raise RunFileError(f"{what}: fitness must be finite")
    seeds = record["terrain_seeds"]
    if not isinstance(seeds, list) or len(seeds) != terrains or not all(map(is_whole, seeds)):
        raise RunFileError(f"{what}: terrain_seeds must list its {terrains} terrains")
    if seeds != training_seeds(
        config.terrain.seed, terrains, config.new_terrains_every, stats.generation
    ):
        raise RunFileError(f"{what}: terrain_seeds are not the ones its config trains on")
    panel = (terrains, population)
    measurements = record["measurements"]
    names = record_measurements(config)
    if not isinstance(measurements, dict) or set(measurements) != set(names):
        raise RunFileError(f"{what}: measurements must be {', '.join(names)}")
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
    most = terrains * population * lifetime_steps
    if stats.agent_steps > most:
        raise RunFileError(f"{what}: {stats.agent_steps} agent steps, more than {most}")
    if not math.isfinite(stats.seconds) or stats.seconds < 0:
        raise RunFileError(f"{what}: bad evaluation time {stats.seconds!r}")
    _check_validation(stats.validation, config, what)
    _check_rng_state(record["rng_state"], what)
    lifetime = _check_lifetime(record["lifetime"], stats, config, schedule, what)
    codes, lengths = record.get("output_codes"), record.get("output_lengths")
    if (codes is None) != (lengths is None) or (codes is not None) != config.record_outputs:
        raise RunFileError(
            f"{what}: a run that records its outputs has output_codes and output_lengths, "
            "another neither"
        )
    if lengths is not None:
        lengths = _array(record, "output_lengths", _INT64, panel, what)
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
            codes = _array(record, "output_codes", _INT8, shape, what)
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
        _strategy_state(record.get("strategy_state"), config, what),
    )


def _genomes(genomes: Any, config: TrainConfig, what: str) -> Population:
    """A record's networks: ``ga.population`` genome rows of the config's layers, or for
    a NEAT run as many graph networks (neat-python 2 breeds exactly ``pop_size``) in the
    arrays of :func:`gacar.networks.graph_arrays`."""
    population = config.ga.population
    if config.strategy == "neat":
        try:
            return graphs_from_arrays(genomes, config.sensors.inputs, COMMAND_OUTPUTS, population)
        except ValueError as exc:
            raise RunFileError(f"{what}: {exc}") from None
    genes = genome_size(config.layers)
    if (
        not isinstance(genomes, np.ndarray)
        or genomes.dtype != _FLOAT32
        or genomes.shape != (population, genes)
        or not np.isfinite(genomes).all()
    ):
        raise RunFileError(
            f"{what}: genomes must be {population} rows of finite float32, {genes} per row"
        )
    return genomes


def _strategy_state(state: object, config: TrainConfig, what: str) -> dict | None:
    """A record's strategy state: none for the paper's GA, a mapping naming the run's
    strategy for any other."""
    if config.strategy == "ga":
        if state is not None:
            raise RunFileError(f"{what}: a GA run's record holds no strategy_state")
        return None
    if not isinstance(state, dict) or state.get("strategy") != config.strategy:
        raise RunFileError(f"{what}: strategy_state must be the {config.strategy} state")
    return state


def _check_validation(validation: ValidationScore | None, config: TrainConfig, what: str) -> None:
    """Refuses a validation score the run's validation could not have given."""
    if (validation is None) != (config.validation_terrains == 0):
        raise RunFileError(
            f"{what}: a validation score is there exactly when the run has validation terrains"
        )
    if validation is None:
        return
    if (validation.driving_score is None) != (config.terrain.rules is None):
        raise RunFileError(
            f"{what}: a validation score has a driving score exactly when the roads have rules"
        )
    confirming = config.confirmation_terrains
    if validation.confirmed is not None and (
        confirming == 0 or not _counts(validation.confirmed, confirming)
    ):
        raise RunFileError(
            f"{what}: a validation score confirmed on {validation.confirmed!r} of the run's "
            f"{confirming} confirmation terrains"
        )
    terrains = config.validation_terrains
    if (
        not _counts(validation.completed, terrains)
        or math.isnan(validation.finish_time) != (round(validation.completed * terrains) == 0)
        or validation.finish_time > time_limit(config.terrain.rules)
    ):
        raise RunFileError(
            f"{what}: a validation score of {validation.completed!r} of {terrains} terrains "
            f"completed in {validation.finish_time!r} s (at most "
            f"{time_limit(config.terrain.rules):g} s each)"
        )


def _counts(share: float, terrains: int) -> bool:
    """Whether ``share`` of ``terrains`` is a whole number of them (to rounding)."""
    return abs(share * terrains - round(share * terrains)) <= 1e-9


def measurement_panels(generations: list[StoredGeneration]) -> dict[str, np.ndarray]:
    """Every measurement of every generation, ``(generations, terrains, P)``."""
    names = generations[0].measurements
    return {name: np.stack([g.measurements[name] for g in generations]) for name in names}


def _check_fitness(
    generations: list[StoredGeneration], m: dict[str, np.ndarray], config: TrainConfig, where: str
) -> None:
    """Refuses a fitness other than the one the trainer computes from the generation's
    measurements (``m``: :func:`measurement_panels`) with the config's fitness and panel fitness,
    bit for bit."""
    fitness = config.fitness_function()
    computed = fitness.on_panels(m, config.panel_fitness)
    stored = np.stack([g.fitness for g in generations])
    wrong = computed.view(np.uint64) != stored.view(np.uint64)
    if wrong.any():
        n, car = (int(i) for i in np.argwhere(wrong)[0])
        raise RunFileError(
            f"{where}: generation {generations[n].stats.generation}: fitness of car {car} is "
            f"{stored[n, car].item()!r}, but its measurements give {computed[n, car].item()!r} "
            f"(fitness {fitness}, panel {config.panel_fitness})"
        )


def _check_stats(
    generations: list[StoredGeneration],
    panels: dict[str, np.ndarray],
    config: TrainConfig,
    where: str,
) -> None:
    """Refuses stats that are not the ones the trainer computes from the arrays they go
    with (``panels``: :func:`measurement_panels`), every generation at once, with the trainer's own
    :func:`~gacar.generations.generation_stats`."""
    fitness = np.stack([g.fitness for g in generations])  # (N, P)
    expected = generation_stats(fitness, {name: panels[name] for name in STATS_MEASUREMENTS})
    # No finisher (NaN) compares as infinity, as a stored NaN does below.
    fastest = expected["min_finish_time"]
    expected["min_finish_time"] = np.where(np.isnan(fastest), np.inf, fastest)
    # The mean and median within a rounding of the trainer's (a JSON form's decimals).
    near = {name: expected.pop(name) for name in ("mean_fitness", "median_fitness")}
    ranked = np.sort(fitness, axis=1)
    population = fitness.shape[1]
    tolerance = 1e-9 * (1.0 + np.maximum(np.abs(ranked[:, 0]), np.abs(ranked[:, -1])))
    for name, values in (*expected.items(), *near.items()):
        stored = np.array([getattr(g.stats, name) for g in generations], dtype=values.dtype)
        infinite = np.isinf(stored) if name == "min_finish_time" else False
        if name == "min_finish_time":
            stored = np.where(np.isnan(stored), np.inf, stored)  # NaN: none finished
        wrong = stored != values if name in expected else ~(np.abs(stored - values) <= tolerance)
        wrong |= infinite
        if wrong.any():
            k = int(np.argmax(wrong))
            raise RunFileError(
                f"{where}: generation {generations[k].stats.generation}: stats say {name} "
                f"{getattr(generations[k].stats, name)!r}, its arrays {values[k].item()!r}"
            )
    scored = [(k, g.stats.validation) for k, g in enumerate(generations) if g.stats.validation]
    if scored:
        index = np.array([v.index for _, v in scored])
        mine = fitness[[k for k, _ in scored]]
        chosen = mine[np.arange(len(scored)), index]
        # The stable order of the trainer's argsort(-fitness): fitter first, ties by index.
        ahead = np.count_nonzero(mine > chosen[:, None], axis=1) + np.count_nonzero(
            (mine == chosen[:, None]) & (np.arange(population) < index[:, None]), axis=1
        )
        told = np.array([v.fitness for _, v in scored])
        wrong = (ahead >= config.validation_candidates) | (told != chosen)
        if wrong.any():
            k, score = scored[int(np.argmax(wrong))]
            raise RunFileError(
                f"{where}: generation {generations[k].stats.generation}: validation car "
                f"{score.index} is not one of its {config.validation_candidates} fittest "
                "cars, with their fitness"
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
    if schedule is not None:
        expected = schedule.after(stats.max_fitness, stats.finished > 0).to_dict()
        same = set(state) == set(expected) and all(
            type(state[k]) is type(v) and state[k] == v for k, v in expected.items()
        )
        if not same:
            raise RunFileError(
                f"{what}: the lifetime schedule state is not the one its stats lead to"
            )
        return dict(state)
    try:
        stored = LifetimeSchedule.from_dict(state)
    except (TypeError, ValueError) as exc:
        raise RunFileError(f"{what}: bad lifetime schedule state ({exc})") from None
    if config.lifetime.schedule().to_dict() != {**stored.to_dict(), **_FRESH}:
        raise RunFileError(f"{what}: the lifetime schedule's settings are not its config's")
    return dict(state)


#: The state of a schedule that has seen no generation.
_FRESH = {"growths": 0, "stale_generations": 0, "best": None, "frozen": False}


def _check_rng_state(state: object, what: str) -> None:
    """Refuses a GA generator state other than one
    :func:`~gacar.random_state.portable_state` writes of a PCG64 generator."""
    if not is_portable_state(state):
        raise RunFileError(f"{what}: bad random generator state")


_FLOAT32, _FLOAT64, _INT64, _INT8 = map(np.dtype, ("<f4", "<f8", "<i8", "|i1"))


#: What every generation record holds, and what a run that records its outputs adds.
_RECORD_KEYS = frozenset(
    {"generation", "stats", "genomes", "fitness", "terrain_seeds"}
    | {"measurements", "rng_state", "lifetime"}
)


_OUTPUT_KEYS = frozenset({"output_codes", "output_lengths"})


def _array(
    record: dict, key: str, dtype: np.dtype, shape: tuple[int, ...], what: str
) -> np.ndarray:
    value = record[key]
    if not isinstance(value, np.ndarray) or value.dtype != dtype or value.shape != shape:
        raise RunFileError(f"{what}: {key} must be a {dtype} array of shape {shape}")
    return value
