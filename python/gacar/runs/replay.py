"""Replaying a stored generation, checked against what the run file recorded.

The core is deterministic, so re-simulating a generation's stored genomes with the
lifetime it had must give the stored measurements bit for bit; a run that recorded its
outputs can also be re-driven from them without networks (the paper's replay), which
must follow the same trajectory. Anything else is an error, never a warning: it means
the file, the build or the platform changed the physics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gacar._core import STEPS_PER_SECOND, Measurements, Rules, SensorConfig
from gacar.errors import GacarError, ReplayMismatch
from gacar.geometry import road_outlines
from gacar.network_drawing import drawn_networks
from gacar.road_file import Road
from gacar.roads import time_limit
from gacar.rules import KMH, REPORTED_INFRACTIONS, road_simulator, rule_sensors
from gacar.runs.load import Run
from gacar.runs.schema import StoredGeneration
from gacar.simulator import MEASUREMENTS, Evaluation, Record, Simulator, evaluate_panel
from gacar.terrain import Terrain


@dataclass(frozen=True)
class Replay:
    """A re-simulated generation: what was stored, the training terrain shown (an index
    into the generation's ``terrain_seeds``) and its recorded trajectories."""

    run: Run
    stored: StoredGeneration
    terrain_index: int
    terrain: Terrain
    simulator: Simulator
    evaluation: Evaluation
    from_outputs: bool
    pose_every: int
    #: Each car's time limit (s): the generation's lifetime, or on a road file the test's.
    max_time: float
    #: The road file driven instead of a training terrain (:func:`drive_on_road`).
    road_name: str | None = None

    @property
    def fitness(self) -> np.ndarray:
        """Each car's fitness on what is shown: the stored one on a training terrain, the
        run's fitness function of this drive on a road file."""
        if self.road_name is None:
            return self.stored.fitness
        return self.run.config.fitness_function()(self.evaluation.measurements())

    def _repr_html_(self) -> str:
        """The viewer of this replay inline, for a notebook (:func:`gacar.viewer.viewer_iframe`)."""
        from gacar.viewer import viewer_iframe

        return viewer_iframe(viewer_data(self))


def replay_generation(run: Run, which: int | str, pose_every: int = 5, terrain: int = 0) -> Replay:
    """Re-simulates generation ``which`` (an index or ``"best"``) on every training
    terrain it had, recording poses and rays every ``pose_every`` steps on terrain
    ``terrain`` (an index into its panel); raises :class:`ReplayMismatch` unless it
    reproduces every stored measurement exactly (and, with stored outputs, the same
    trajectories)."""
    stored = run.generation(which)
    seeds = stored.terrain_seeds
    if not isinstance(terrain, int) or not 0 <= terrain < len(seeds):
        raise GacarError(
            f"terrain must be an index 0 to {len(seeds) - 1} into the generation's "
            f"{len(seeds)} training terrains, got {terrain!r}"
        )
    terrains = [run.training_terrain(seed) for seed in seeds]
    c = run.config
    simulators = [road_simulator(t, c.terrain.rules, c.layers, c.mid_finish, c.rays)
                  for t in terrains]  # fmt: skip
    lifetime = stored.stats.lifetime
    evaluations = evaluate_panel(simulators, stored.genomes, lifetime)
    for k, evaluation in enumerate(evaluations):
        _check(stored.measurements, k, evaluation, "re-simulating the stored genomes")
    record = Record(pose_every=pose_every, rays=True)
    shown = simulators[terrain].evaluate(stored.genomes, lifetime, record=record)
    _check(stored.measurements, terrain, shown, "re-simulating the stored genomes")
    from_outputs = stored.output_codes is not None
    if from_outputs:
        for k, simulator in enumerate(simulators):
            outputs, lengths = stored.padded_outputs(k)
            driven = simulator.drive(outputs, lengths, record=record)
            _check(stored.measurements, k, driven, "driving the stored outputs")
            if k == terrain and not np.array_equal(driven.poses, shown.poses, equal_nan=True):
                raise ReplayMismatch(
                    f"generation {stored.stats.generation}: driving the stored outputs gives "
                    "other trajectories than the networks"
                )
    return Replay(
        run,
        stored,
        terrain,
        terrains[terrain],
        simulators[terrain],
        shown,
        from_outputs,
        pose_every,
        lifetime,
    )


def drive_on_road(
    run: Run, which: int | str, road: Road, road_name: str, pose_every: int = 5
) -> Replay:
    """Drives generation ``which``'s networks on ``road`` (a road file's, with its own
    rules) to the end of the road, at most :func:`gacar.roads.time_limit` s,
    recording poses and rays every ``pose_every`` steps, the cars sensing with the run's
    rays: nothing is stored to check it against. A network that senses other channels
    than cars on that road is a :class:`GacarError` naming both."""
    stored = run.generation(which)
    rules = road.rules if road.has_rules else None
    rays = run.config.rays
    needed, given = rule_sensors(rules, rays).inputs, run.config.sensors.inputs
    if needed != given:
        ruled = "with" if rules else "without"
        raise GacarError(
            f"{run.path}: networks of {given} inputs, not the {needed} of cars on "
            f"{road_name}, a road {ruled} rules"
        )
    simulator = road_simulator(road.terrain, rules, run.config.layers, rays=rays)
    record = Record(pose_every=pose_every, rays=True)
    max_time = time_limit(rules)
    evaluation = simulator.evaluate(stored.genomes, max_time, record=record)
    return Replay(run, stored, 0, road.terrain, simulator, evaluation, False, pose_every,
                  max_time, road_name)  # fmt: skip


def _check(expected: dict[str, np.ndarray], terrain: int, got: Evaluation, how: str) -> None:
    for name in MEASUREMENTS:
        a, b = expected[name][terrain], getattr(got, name)
        same = a == b
        if a.dtype.kind == "f":
            same |= np.isnan(a) & np.isnan(b)
        if a.dtype != b.dtype or not same.all():
            raise ReplayMismatch(
                f"{how} does not reproduce the run file: {name} differs on training "
                f"terrain {terrain} for cars "
                f"{np.flatnonzero(~same)[:10].tolist()}"
            )


#: How many cars of a replay the viewer draws the network of (the fittest): each pose of a
#: drawn car carries a value per node, so the page holds it for a few only.
DRAWN_NETWORKS = 5


def viewer_data(replay: Replay, drawn: int = DRAWN_NETWORKS) -> dict[str, Any]:
    """The data the HTML viewer shows (schema in :mod:`gacar.viewer`), with the network of
    the ``drawn`` fittest cars (the earliest of ties first) and its node values as they
    drove (:func:`gacar.network_drawing.drawn_networks`)."""
    run, stored, ev = replay.run, replay.stored, replay.evaluation
    fitness = replay.fitness
    fittest = np.argsort(-np.asarray(fitness), kind="stable")[:drawn].tolist()
    networks = drawn_networks(replay.simulator, stored.genomes, fittest, ev, replay.max_time,
                              replay.pose_every)  # fmt: skip
    ruled = replay.simulator.track.rules is not None
    cars = []
    for i in range(len(ev)):
        n = int(ev.pose_lengths[i])
        cars.append(car_data(ev, i, ev.poses[i, :n], ev.rays[i, :n], float(fitness[i]), ruled,
                             networks.get(i)))  # fmt: skip
    history = [g.stats for g in run.generations]
    title = f"gacar {run.config.mode} run, generation {stored.stats.generation}"
    if replay.road_name is not None:
        title += f", driven on {replay.road_name}"
    elif len(stored.terrain_seeds) > 1:
        seed = stored.terrain_seeds[replay.terrain_index]
        title += f", training terrain {replay.terrain_index} (seed {seed})"
    finish = run.config.mid_finish and replay.road_name is None
    return {
        "title": title,
        "generation": stored.stats.generation,
        **scene_data(replay.simulator, replay.terrain, replay.pose_every, finish),
        "cars": cars,
        "chart": {
            "generations": [s.generation for s in history],
            "max_fitness": [s.max_fitness for s in history],
            "mean_fitness": [s.mean_fitness for s in history],
        },
    }


def scene_data(
    simulator: Simulator, terrain: Terrain, pose_every: int, mid_finish: bool
) -> dict[str, Any]:
    """The viewer's entries of what the cars drive (schema in :mod:`gacar.viewer`):
    ``dt``, ``pose_every``, the ``terrain`` (its rules as ``simulator``'s track has them;
    the mid-track finish line marked where ``mid_finish``), the sensors and the car."""
    geometry = terrain.geometry()
    rules = simulator.track.rules
    terrain_data: dict[str, Any] = {
        "bounds": list(terrain.bounds),
        "roads": [np.asarray(p).round(3).tolist() for p in road_outlines(terrain)],
        "rails": geometry.rails.round(3).tolist(),
        "checkpoints": geometry.checkpoints.round(3).tolist(),
        "scores": geometry.scores.tolist(),
        "start": list(geometry.start),
        "finish": geometry.finish if mid_finish else None,
    }
    if rules is not None:
        terrain_data["rules"] = rules_data(rules)
    car = simulator.car
    return {
        "dt": 1.0 / STEPS_PER_SECOND,
        "pose_every": pose_every,
        "terrain": terrain_data,
        **sensor_data(simulator.sensors),
        "car_size": [float(car.length), float(car.width)],
    }


def sensor_data(sensors: SensorConfig) -> dict[str, Any]:
    """The viewer's entries of the rays of cars with ``sensors`` (schema in
    :mod:`gacar.viewer`): ``sensor_angles`` (radians) and ``sensor_range`` (m), a page's
    or a car's own."""
    return {
        "sensor_angles": [float(a) for a in sensors.angles],
        "sensor_range": float(sensors.range),
    }


def car_data(
    ev: Evaluation | Measurements,
    i: int,
    poses: np.ndarray,
    rays: np.ndarray,
    fitness: float,
    ruled: bool,
    network: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Car ``i`` of ``ev`` as the viewer shows it (schema in :mod:`gacar.viewer`): its
    recorded ``poses`` and ``rays``, ``fitness``, its measurements and, where ``ruled`` (a
    road with rules), its infractions; with ``network``
    (:func:`gacar.network_drawing.drawn_networks`' entry) where given."""
    finish_time = float(ev.finish_time[i])
    data: dict[str, Any] = {
        "poses": np.asarray(poses, dtype=float).round(3).tolist(),
        "rays": np.asarray(rays, dtype=float).round(3).tolist(),
        "fitness": fitness,
        "checkpoint_score": float(ev.checkpoint_score[i]),
        "crashed": bool(ev.crashed[i]),
        "finished": bool(np.isfinite(finish_time)),
        "finish_time": finish_time if np.isfinite(finish_time) else None,
        "alive_time": float(ev.alive_time[i]),
    }
    if ruled:
        data["infractions"] = {name: getattr(ev, name)[i].item() for name in REPORTED_INFRACTIONS}
    if network is not None:
        data["network"] = network
    return data


def rules_data(rules: Rules) -> dict[str, Any]:
    """A track's rules as the viewer draws them (schema in :mod:`gacar.viewer`): limits in
    km/h, None for "no limit"."""
    signs = [
        [*(round(float(v), 3) for v in row[:4]), None if np.isinf(row[4]) else row[4] * KMH]
        for row in rules.limit_signs
    ]
    return {
        "limit_signs": signs,
        "stop_lines": rules.stop_lines.round(6).tolist(),
        "pedestrians": rules.pedestrians.tolist(),
    }
