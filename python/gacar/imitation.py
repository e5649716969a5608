"""Behaviour cloning: a first generation that already drives as a hand-written driver does.

A run with ``imitate`` set (:data:`TEACHERS`; ``gacar train --rules`` sets
``"tuned_rule_following"``) does not start from random genomes. It first fits its network to
the commands of the teacher by DAgger (Ross, Gordon & Bagnell, 2011, "A Reduction of
Imitation Learning and Structured Prediction to No-Regret Online Learning"):

1. the teacher drives :data:`CARS_PER_ROAD` cars on each of :data:`ROADS` of the run's
   own training roads, each car's commands jittered by :data:`TEACHER_NOISE` so that the
   data hold the way back from small errors, and every :data:`ROW_EVERY`-th state it
   passes is a row ``(observation, teacher's command)``;
2. the network is fitted to all rows (:func:`gacar._core.fit_mlp`: least squares,
   mini-batch Adam);
3. for :data:`ROUNDS` rounds, the network fitted so far drives the same roads (jittered
   by :data:`STUDENT_NOISE`), the teacher labels every state the network reached, the
   rows are added and the network is fitted again.

Evolution then starts from the fitted network and mutants of it (:func:`first_population`)
and takes it on from there: the penalties and the time bonus of the run's fitness, not
the teacher, decide what it becomes. Measured in RESULTS.md ("Roads with rules",
"Imitation first").

The teachers read the paper's five rays (:data:`gacar.sensors.PAPER_RAYS`) by position:
a run whose cars sense other rays imitates only when those five (at their 40 m) are
among them, the teacher reading just their columns (:func:`teacher_of`); a new run's
nine rays (:data:`gacar.sensors.DEFAULT_RAYS`) hold them.

Deterministic: the roads are the run's training seeds, the jitter comes from a generator
of the run's seed of its own (the GA's draws are untouched), the teacher's arithmetic is
element-wise, and the core drives and fits without anything that depends on the machine or
the thread count, so a seed gives the same first generation everywhere.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType

import numpy as np

from gacar import _core
from gacar.batch import BatchSim
from gacar.ga import GAConfig, mutate
from gacar.sensors import DEFAULT_RANGE, PAPER_ANGLES, PAPER_RAYS, RaySettings
from gacar.test_system import (
    Controller,
    hand_written_driver,
    rule_following_driver,
    tuned_rule_driver,
)

#: The drivers a run can start from, by the name ``TrainConfig.imitate`` takes.
TEACHERS: Mapping[str, Controller] = MappingProxyType(
    {
        "hand_written": hand_written_driver,
        "rule_following": rule_following_driver,
        "tuned_rule_following": tuned_rule_driver,
    }
)
#: The teachers that read the rule channels (a run imitating one needs terrain rules).
RULE_TEACHERS = frozenset({"rule_following", "tuned_rule_following"})
#: Training roads the teacher and the network drive to make the data, and cars on each.
ROADS, CARS_PER_ROAD = 10, 4
#: Rounds in which the network drives and the teacher labels (after the teacher's own).
ROUNDS = 4
#: Half-width of the uniform jitter added to the teacher's commands, and to the network's
#: (uniform: plain arithmetic on every machine, where a normal draw calls ``exp``).
TEACHER_NOISE, STUDENT_NOISE = 0.17, 0.09
#: A row is kept every this many steps of a drive (at 50 steps a second, consecutive
#: states are nearly the same: a quarter of them fit as well at a quarter of the cost).
ROW_EVERY = 4
#: Each fit: passes over the rows, rows per Adam step, Adam's step size. 40 passes since
#: the tuned rule driver became the rules run's teacher (a fit of a stiffer speed law
#: scored 0.9928 with 40, 0.9892 with 10: RESULTS.md "Time pressure"); every teacher's
#: fit takes them, the measurements of RESULTS.md "Imitation first" had 10 or 20.
EPOCHS, BATCH, LEARNING_RATE = 40, 256, 3e-3
#: Generation 0's genes before the first fit: ``U(-INIT_SCALE, INIT_SCALE)``.
INIT_SCALE = 0.5
#: The spawn key of the jitter's generator: a stream of the run's seed of its own.
NOISE_STREAM = 0x1A17A7E


def check_teacher(name: object) -> str | None:
    """``name`` if it names a teacher (or is None), else a ValueError naming them."""
    if name is None or (isinstance(name, str) and name in TEACHERS):
        return name
    raise ValueError(
        f"imitate (--imitate) must be one of {', '.join(map(repr, TEACHERS))} or None, got {name!r}"
    )


def paper_ray_columns(rays: RaySettings) -> list[int] | None:
    """Where the paper's five rays are among ``rays`` (the columns a teacher reads, in
    the paper's order), or None when ``rays`` lack one of their angles or their range."""
    if rays.range != DEFAULT_RANGE or not set(PAPER_ANGLES) <= set(rays.angles):
        return None
    return [rays.angles.index(a) for a in PAPER_ANGLES]


def teacher_of(name: str, rays: RaySettings) -> Controller:
    """The teacher ``name`` (:data:`TEACHERS`) driving cars that sense ``rays``: the
    teachers read the paper's five rays by position (then the speed and the rule
    channels), so ``rays`` must hold those five angles at their 40 m, in any order among
    others (:func:`paper_ray_columns`; a new run's nine do); the teacher then reads just
    those columns. Else a ValueError naming ``imitate`` and the rays."""
    teacher = TEACHERS[name]
    if rays.is_paper:
        return teacher
    read = paper_ray_columns(rays)
    if read is None:
        raise ValueError(
            f"imitate (--imitate) {name!r} reads the paper's five rays "
            f"({PAPER_RAYS.angles_text} degrees, {DEFAULT_RANGE:g} m), "
            f"which the rays {rays.angles_text} of {rays.range:g} m "
            "lack: give rays that include them, or no imitate"
        )

    def taught(observations: np.ndarray) -> np.ndarray:
        seen = np.asarray(observations)
        return teacher(seen[:, read + list(range(rays.count, seen.shape[1]))])

    return taught


def clone_driver(
    teacher: Controller,
    tracks: Sequence[_core.Track],
    layers: Sequence[int],
    sensors: _core.SensorConfig,
    seed: int,
    max_time: float,
) -> np.ndarray:
    """The genome (float32, an MLP of ``layers``) fitted to ``teacher``'s commands by DAgger
    on ``tracks`` (see the module docstring), each drive at most ``max_time`` s, with cars
    sensing ``sensors``; the same arguments give the same genome."""
    layers = [int(n) for n in layers]
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(NOISE_STREAM,)))
    genome = rng.uniform(-INIT_SCALE, INIT_SCALE, _core.genome_size(layers)).astype(np.float32)
    observations, commands = _drive(teacher, teacher, tracks, sensors, max_time, rng, TEACHER_NOISE)
    for round_ in range(ROUNDS + 1):
        genome = _core.fit_mlp(layers, genome, observations, commands, EPOCHS, BATCH, LEARNING_RATE)
        if round_ == ROUNDS:
            break
        fitted = genome.copy()

        def student(seen: np.ndarray, fitted: np.ndarray = fitted) -> np.ndarray:
            return _core.mlp_outputs(layers, fitted, np.ascontiguousarray(seen))

        more = _drive(student, teacher, tracks, sensors, max_time, rng, STUDENT_NOISE)
        observations = np.concatenate([observations, more[0]])
        commands = np.concatenate([commands, more[1]])
    return genome


def first_population(start: np.ndarray, ga: GAConfig, rng: np.random.Generator) -> np.ndarray:
    """Generation 0 of a run that starts from ``start``: the genome itself, then
    ``population - 1`` mutants of it under ``ga``'s mutation, drawn from ``rng``."""
    population = np.repeat(start[None].astype(np.float32), ga.population, axis=0)
    population[1:], _ = mutate(population[1:], rng, ga.mutation_rate, ga.mutation_scale)
    return population


def _drive(
    driver: Controller,
    teacher: Controller,
    tracks: Sequence[_core.Track],
    sensors: _core.SensorConfig,
    max_time: float,
    rng: np.random.Generator,
    noise: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``driver`` on every track at once (:data:`CARS_PER_ROAD` cars each, each car's
    commands jittered by ``noise`` on its own, so that they part ways) until every car
    stops: the observations the running cars met (every :data:`ROW_EVERY`-th step's) and
    ``teacher``'s commands for them, float32 rows."""
    batches = [BatchSim(track, CARS_PER_ROAD, sensors=sensors, max_time=max_time)
               for track in tracks]  # fmt: skip
    seen = np.stack([b.reset() for b in batches])  # (roads, cars, inputs)
    running = np.ones(seen.shape[:2], dtype=bool)
    rows = []
    step = 0
    while running.any():
        roads = np.flatnonzero(running.any(axis=1))
        if step % ROW_EVERY == 0:
            rows.append(seen[running])
        step += 1
        commands = np.asarray(driver(seen[roads].reshape(-1, seen.shape[2])), np.float32)
        jitter = rng.uniform(-noise, noise, commands.shape).astype(np.float32)
        commands = np.clip(commands + jitter, -1.0, 1.0).reshape(len(roads), CARS_PER_ROAD, 2)
        for k, road in enumerate(roads):
            seen[road], _, done = batches[road].step(commands[k])
            running[road] = ~done
    observations = np.ascontiguousarray(np.concatenate(rows))
    commands = np.asarray(teacher(observations), dtype=np.float32)
    return observations, np.ascontiguousarray(commands)
