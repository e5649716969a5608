"""What a run file's generation records hold, typed: the stats, the evaluated generation
the trainer records and the stored generation a run file gives back, with the checks that
refuse a damaged record.

Values that must agree, agree: every measurement is one the simulation core can give
(see :func:`_check_measurements` for each bound), each generation's fitness is the one
its measurements and the config give, recomputed with the trainer's own functions
(:meth:`gacar.fitness.Fitness.on_panels`) and equal bit for bit, and the stats, best car
and lifetime follow from them. Every check runs over all generations at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from gacar._core import COMMAND_LEVELS, STEPS_PER_SECOND, genome_size, steps_in
from gacar.checks import is_whole
from gacar.config import TrainConfig
from gacar.generations import STATS_MEASUREMENTS, GenerationStats, generation_stats
from gacar.generations import Generation as Generation  # the evaluated generation, recorded
from gacar.generations import record_measurements as record_measurements
from gacar.geometry import STRAIGHT_CHECKPOINTS, TURN_SCORES
from gacar.lifetime import MAX_LIFETIME, LifetimeSchedule
from gacar.networks import (
    COMMAND_OUTPUTS,
    Population,
    graph_arrays,
    graphs_from_arrays,
)
from gacar.random_state import is_portable_state
from gacar.roads import seed64, time_limit, training_seeds
from gacar.runs.codec import PackedCodes, RunFileError
from gacar.terrain import MAX_ROADS
from gacar.validation import ValidationScore

if TYPE_CHECKING:
    from gacar.terrain import Terrain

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
    "red_lights": np.dtype("<i8"),
    "stop_signs": np.dtype("<i8"),
    "pedestrians_hit": np.dtype("<i8"),
    "speeding_time": np.dtype("<f8"),
    "speeding_distance": np.dtype("<f8"),
    "speeding_excess": np.dtype("<f8"),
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
    #: Genome rows, or a NEAT run's graph networks.
    genomes: Population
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
    #: The search strategy's state after this generation (see :class:`Generation`).
    strategy_state: dict | None = field(default=None, repr=False)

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


def _commands(codes: np.ndarray) -> np.ndarray:
    """Command codes as the float32 commands the cars acted on."""
    return codes.astype(np.float32) / np.float32(COMMAND_LEVELS)


def generation_record(generation: Generation) -> dict[str, Any]:
    """The run file record of an evaluated generation."""
    genomes = generation.genomes
    record: dict[str, Any] = {
        "generation": generation.stats.generation,
        "stats": generation.stats.to_dict(),
        "genomes": genomes if isinstance(genomes, np.ndarray) else graph_arrays(genomes),
        "fitness": generation.fitness,
        "terrain_seeds": list(generation.terrain_seeds),
        "measurements": generation.measurements(),
        "rng_state": generation.rng_state,
        "lifetime": generation.lifetime_state,
    }
    if generation.strategy_state is not None:
        record["strategy_state"] = generation.strategy_state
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
    schedule is updated in place). None skips those checks.

    ``terrain`` is the run's first training terrain (its header's): the drives on it are
    held to its exact checkpoints and their scores; None bounds them by what any road
    of the run's size could give (see :func:`_check_measurements`)."""
    return stored_generations([record], config, where, schedule, terrain)[0]


def stored_generations(
    records: list[dict[str, Any]],
    config: TrainConfig,
    where: str,
    schedule: LifetimeSchedule | None = None,
    terrain: Terrain | None = None,
) -> list[StoredGeneration]:
    """:func:`stored_generation` of every record of a run, in order, the schedule
    followed from one to the next; the measurements, fitness and stats of all of them
    are checked against each other at once."""
    generations = []
    for record in records:
        n = record.get("generation") if isinstance(record, dict) else None
        what = f"{where}: generation {n}"
        try:
            generations.append(_stored_generation(record, config, what, where, schedule))
        except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as exc:
            raise RunFileError(f"{what} is damaged ({exc!r})") from None
    if generations:
        try:
            panels = _panels(generations)
            _check_measurements(generations, panels, config, where, terrain)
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
    terrains = config.validation_terrains
    completed = validation.completed * terrains
    if (
        abs(completed - round(completed)) > 1e-9
        or math.isnan(validation.finish_time) != (round(completed) == 0)
        or validation.finish_time > time_limit(config.terrain.rules)
    ):
        raise RunFileError(
            f"{what}: a validation score of {validation.completed!r} of {terrains} terrains "
            f"completed in {validation.finish_time!r} s (at most "
            f"{time_limit(config.terrain.rules):g} s each)"
        )


#: The score of a checkpoint: 1 on a straight tile, the turn parabola's on a turn.
LEAST_SCORE, MOST_SCORE = min(1, *TURN_SCORES), max(1, *TURN_SCORES)
#: Checkpoints of a straight tile and of a turn (the fewest and the most a tile has).
LEAST_PER_TILE, MOST_PER_TILE = sorted((STRAIGHT_CHECKPOINTS, len(TURN_SCORES)))
#: How far the straight-line displacement may exceed the path driven, relative to it:
#: both are float32 lengths, each off by a few float32 roundings (2**-24 each) at most.
DISPLACEMENT_TOLERANCE = 1e-5


def _panels(generations: list[StoredGeneration]) -> dict[str, np.ndarray]:
    """Every measurement of every generation, ``(generations, terrains, P)``."""
    names = generations[0].measurements
    return {name: np.stack([g.measurements[name] for g in generations]) for name in names}


def _check_measurements(
    generations: list[StoredGeneration],
    m: dict[str, np.ndarray],
    config: TrainConfig,
    where: str,
    terrain: Terrain | None,
) -> None:
    """Refuses a measurement the simulation core (``rust/src/shard.rs``: ``after_move``
    and ``measurement``) cannot give, every drive of every generation at once (``m``:
    :func:`_panels`). A car drives step after step (``STEPS_PER_SECOND`` a second) until
    it crashes, finishes (crosses the finish line: the last checkpoint, or in the
    efficiency mode the mid-track one) or has driven the lifetime's
    ``steps_in(lifetime)`` steps; so, per drive:

    * ``alive_time`` is ``steps / STEPS_PER_SECOND`` for a whole number of steps from 1
      to the lifetime's, all of them unless the car crashed or finished;
    * ``finish_time`` is NaN unless the car finished, then its ``alive_time``; a car
      that crashed did not finish; ``completed`` (it passed the last checkpoint) means
      it finished, and outside the efficiency mode a finish is a completed road;
    * ``checkpoints_passed`` is 0 to the most checkpoints a road of the run's tile count
      has, :data:`MOST_PER_TILE` a tile (a turn's), and once completed at least
      :data:`LEAST_PER_TILE` a tile (a straight's). The tile count is the config's
      ``terrain.roads`` in a run that generates its terrains; a run on one road may
      drive a terrain of its own, so there it is :data:`~gacar.terrain.MAX_ROADS`
      without the ``terrain``. On the ``terrain`` given (the run's first training
      terrain), the bound is its exact count and the car completed exactly when it
      passed them all;
    * ``checkpoint_score`` is a whole number, :data:`LEAST_SCORE` to :data:`MOST_SCORE`
      times ``checkpoints_passed`` (the least and most a checkpoint scores); on the
      ``terrain`` given, exactly the sum of the scores of the checkpoints passed;
    * ``distance`` and ``displacement`` are finite and >= 0, the displacement at most
      the distance, within :data:`DISPLACEMENT_TOLERANCE`;
    * ``average_speed`` is ``distance / alive_time`` as the core divides (float64);

    and a generation's ``agent_steps`` are its drives' steps, which are also the lengths
    of its recorded outputs."""
    limits = np.array([steps_in(g.stats.lifetime) for g in generations])[:, None, None]
    alive, finish = m["alive_time"], m["finish_time"]
    crashed, completed = m["crashed"], m["completed"]
    passed, score = m["checkpoints_passed"], m["checkpoint_score"]
    distance, displacement = m["distance"], m["displacement"]
    one_road = config.terrains == 1 and config.new_terrains_every == 0
    tiles = MAX_ROADS if one_road else config.terrain.roads
    most = np.full(passed.shape, MOST_PER_TILE * tiles, np.int64)
    least = np.full(passed.shape, LEAST_PER_TILE * (1 if one_road else tiles), np.int64)
    exact = np.zeros(passed.shape, bool)
    expected = np.zeros(passed.shape)
    if terrain is not None:
        scores = np.concatenate([_tile_scores(t.kind) for t in terrain.tiles]).astype(float)
        sums = np.concatenate([[0.0], np.cumsum(scores)])
        seeds = np.array([g.terrain_seeds for g in generations], dtype=object)
        exact[:] = (seeds == seed64(config.terrain.seed))[:, :, None]
        most[exact] = least[exact] = len(scores)
        expected[exact] = sums[np.clip(passed[exact], 0, len(scores))]
    with np.errstate(all="ignore"):  # on hostile values; each is refused below
        steps = np.rint(np.where(np.isfinite(alive), alive, -1.0) * STEPS_PER_SECOND)
        finished = ~np.isnan(finish)
        speed = np.where(alive > 0, distance / np.where(alive > 0, alive, 1.0), 0.0)
        most_distance = distance * (1 + DISPLACEMENT_TOLERANCE)
        lifetime = f"its lifetime's {{limit}} steps of 1/{STEPS_PER_SECOND} s"
        checks = [
            ("alive_time",
             ~np.isfinite(alive) | (steps / STEPS_PER_SECOND != alive) | (steps < 1)
             | (steps > limits),
             f": not a whole number of steps from 1 to {lifetime}"),
            ("alive_time", ~crashed & ~finished & (steps != limits),
             f", but the car neither crashed nor finished, so it drove {lifetime}"),
            ("finish_time", finished & (finish != alive),
             ": neither NaN (did not finish) nor the car's alive_time"),
            ("finish_time", finished & crashed, ", a finish, but the car crashed"),
            ("finish_time", finished & ~completed & (not config.mid_finish),
             ", a finish, but the car did not complete the road (its end is the finish)"),
            ("completed", completed & ~finished, ", but the car did not finish"),
            ("checkpoints_passed", (passed < 0) | (passed > most),
             ": not 0 to {most}, the most checkpoints of its road"),
            ("checkpoints_passed", completed & (passed < least),
             ", but the car completed a road of at least {least} checkpoints"),
            ("completed", exact & (completed != (passed == most)),
             ", but the car passed {passed} of its road's {most} checkpoints"),
            ("checkpoint_score",
             ~np.isfinite(score) | (score != np.rint(score)) | (score < LEAST_SCORE * passed)
             | (score > MOST_SCORE * passed),
             f": not a whole {LEAST_SCORE} to {MOST_SCORE} for each of the {{passed}} "
             "checkpoints passed"),
            ("checkpoint_score", exact & (score != expected),
             ": not {expected}, the scores of the {passed} checkpoints passed"),
            ("distance", ~np.isfinite(distance) | ~(distance >= 0), ": not a length in metres"),
            ("displacement",
             ~np.isfinite(displacement) | ~(displacement >= 0) | (displacement > most_distance),
             ": not a length within the distance driven, {distance!r} m"),
            ("average_speed", m["average_speed"] != speed,
             ": not distance / alive_time, {speed!r}"),
        ]  # fmt: skip
        if "red_lights" in m:
            checks += _rule_checks(m, steps)
    for name, wrong, reason in checks:
        if wrong.any():
            at = tuple(int(i) for i in np.argwhere(wrong)[0])
            n, k, car = at
            text = reason.format(
                limit=int(limits[n, 0, 0]), most=int(most[at]), least=int(least[at]),
                passed=int(passed[at]), expected=expected[at].item(),
                distance=distance[at].item(), speed=speed[at].item(),
            )  # fmt: skip
            raise RunFileError(
                f"{where}: generation {generations[n].stats.generation}: measurement {name} "
                f"of car {car} on training terrain {k} is {m[name][at].item()!r}{text}"
            )
    drives = steps.sum(axis=(1, 2)).astype(np.int64)
    for g, total, mine in zip(generations, drives, steps, strict=True):
        lengths = g.output_lengths
        if g.stats.agent_steps != total or not (lengths is None or np.array_equal(lengths, mine)):
            raise RunFileError(
                f"{where}: generation {g.stats.generation}: {g.stats.agent_steps} agent steps "
                f"(and its output lengths) are not the {total} steps of its alive times"
            )


def _rule_checks(m: dict[str, np.ndarray], steps: np.ndarray) -> list[tuple]:
    """The infractions the core can give a drive of ``steps`` steps: counts >= 0, at
    most one pedestrian hit (it ends the run, as a crash unless the car finished in that
    step), a road has at most a stop line a tile and a car crosses each once (so at most
    :data:`~gacar.terrain.MAX_ROADS` of either), speeding a whole number of the steps
    driven, over at most the distance driven, by a finite excess >= 0 (0 without any
    speeding)."""
    time, metres, excess = m["speeding_time"], m["speeding_distance"], m["speeding_excess"]
    fast = np.rint(np.where(np.isfinite(time), time, -1.0) * STEPS_PER_SECOND)
    hit = m["pedestrians_hit"]
    return [
        (name, (m[name] < 0) | (m[name] > MAX_ROADS), f": not 0 to {MAX_ROADS} lines crossed")
        for name in ("red_lights", "stop_signs")
    ] + [
        ("pedestrians_hit", (hit < 0) | (hit > 1), ": not 0 or 1 (a hit ends the run)"),
        ("pedestrians_hit", (hit == 1) & ~m["crashed"] & np.isnan(m["finish_time"]),
         ", but the car neither crashed nor finished"),
        ("speeding_time", (fast / STEPS_PER_SECOND != time) | (fast < 0) | (fast > steps),
         ": not a whole number of the steps driven"),
        ("speeding_distance",
         ~np.isfinite(metres) | ~(metres >= 0) | (metres > m["distance"])
         | ((fast == 0) & (metres != 0)),
         ": not within the distance driven while speeding"),
        ("speeding_excess",
         ~np.isfinite(excess) | ~(excess >= 0) | ((fast == 0) & (excess != 0)),
         ": not a speed >= 0 over the limit (0 without speeding)"),
    ]  # fmt: skip


def _tile_scores(kind: str) -> tuple[float, ...]:
    """The scores of a tile's checkpoints in driving order (see :mod:`gacar.geometry`)."""
    return (1.0,) * STRAIGHT_CHECKPOINTS if kind == "straight" else TURN_SCORES


def _check_fitness(
    generations: list[StoredGeneration], m: dict[str, np.ndarray], config: TrainConfig, where: str
) -> None:
    """Refuses a fitness other than the one the trainer computes from the generation's
    measurements (``m``: :func:`_panels`) with the config's fitness and panel fitness,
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
    with (``panels``: :func:`_panels`), every generation at once, with the trainer's own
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
        schedule.update(stats.max_fitness, stats.finished > 0)
        expected = schedule.to_dict()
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
