"""The paper's test system: drive a trained network on fresh random terrains.

:func:`test_network` drives one network (a genome and its layer sizes) in one call into
the core on ``terrains`` roads it has never seen (:func:`gacar.roads.test_seeds`), to
the end of the road, and reports how often it completes them, how far it gets, how often
it crashes and how fast it is. :func:`test_controller` drives any Python controller on
the same terrains; :func:`hand_written_driver` is the baseline ``gacar test`` reports
beside the network. :func:`test_planner` drives each road's reference drive there
(:mod:`gacar.limit`), and :func:`road_limits` gives each road's lower bound and
reference time, against which every driver's time is a ratio. The choices (seeds,
time limit, what counts as completed) are in the README.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from gacar._core import CarConfig, Graphs, Measurements, SensorConfig, Track
from gacar.batch import BatchSim
from gacar.driving_score import driving_score
from gacar.limit.bound import limit_time
from gacar.limit.planner import Planner
from gacar.limit.reference import DEFAULT_STEP, reference_drive
from gacar.networks import DEFAULT_LAYERS, SENSOR_INPUTS, Genome, as_population
from gacar.roads import MAX_TIME as MAX_TIME  # the time limits a test drives with
from gacar.roads import RULES_MAX_TIME as RULES_MAX_TIME
from gacar.roads import TEST_TERRAINS, seeded_terrain, test_seeds, time_limit
from gacar.rules import RoadRules, RuleSettings, road_track, rule_sensors
from gacar.sensors import RaySettings
from gacar.simulator import Evaluation, Simulator, evaluate_panel
from gacar.terrain import (
    DEFAULT_CANDIDATES,
    DEFAULT_ROADS,
    DEFAULT_STRAIGHT_RATIO,
    Terrain,
    check_generation_args,
)

if TYPE_CHECKING:
    from gacar.evaluators import Evaluator
    from gacar.road_file import Road

#: The car and sensors every test drives with.
_DEFAULT_CAR, _DEFAULT_SENSORS = CarConfig(), SensorConfig()
#: Inputs the rule channels add to the sensors' (:data:`gacar.rules.RULE_CHANNELS`).
RULE_INPUTS = rule_sensors(RuleSettings()).inputs - SENSOR_INPUTS
#: Default number of fresh terrains.
TERRAINS = TEST_TERRAINS

#: A driver written in Python: observations ``(n, inputs)`` in [0, 1] (the rays right to
#: left, then the speed) to actions ``(n, 2)`` (throttle, steer in [-1, 1]).
Controller = Callable[[np.ndarray], np.ndarray]


def hand_written_driver(observations: np.ndarray) -> np.ndarray:
    """The README's rule, for a batch: steer towards the side with more room, throttle
    from the free distance ahead, braking as the road ahead closes in."""
    right, right_diagonal, front, left_diagonal, left, speed = np.asarray(observations).T[:6]
    steer = 3.0 * ((right + right_diagonal) - (left_diagonal + left))  # + steers right
    throttle = 2.0 * front - speed
    return np.clip(np.stack([throttle, steer], axis=1), -1.0, 1.0).astype(np.float32)


#: The rule-following driver's planned braking (m/s²), well inside the car's 12.
PLANNED_BRAKING = 5.0
#: How far before a stop line (m) it plans to stand still: within a stop sign's 4 m.
STOP_MARGIN = 2.0


def rule_following_driver(observations: np.ndarray) -> np.ndarray:
    """The README's rule on roads with rules, for a batch of the 13 inputs of cars that
    sense them (``SensorConfig(channels=["speed_limit", "stop_line"])``, the default
    car and sensors): it steers as :func:`hand_written_driver` does and caps its speed at
    the least of the zone's limit (less a margin under the tolerance), what lets it stop
    :data:`STOP_MARGIN` m before a red light, a yellow one it can still stop for, a stop
    sign it has not yet stood still at or a crossing someone walks on (braking
    :data:`PLANNED_BRAKING` m/s²)."""
    return _capped_driver(observations, lambda limit: limit - 0.3, 0.5)


#: The tuned driver's cruise: this far under the limit (m/s), ...
TUNED_UNDER_LIMIT = 0.5
#: ... in the lowest zones (at most :data:`TUNED_LOW_ZONE` km/h) this far over it, inside
#: the 2 km/h (0.56 m/s) tolerance: no lower limit can follow, so no sign can catch the car
#: too fast there ...
TUNED_LOW_ZONE, TUNED_OVER_LOW_LIMIT = 30.0, 0.45
#: ... and never above this speed (m/s), what it keeps to where there is no limit: a lower
#: limit met from there is the costliest speeding.
TUNED_TOP = 20.0
#: Its throttle per m/s under the target (the README rule's: 0.5).
TUNED_GAIN = 4.0


def tuned_rule_driver(observations: np.ndarray) -> np.ndarray:
    """:func:`rule_following_driver` with its speed law tuned for the driving score: a
    car that cannot see the next sign speeds only when it enters a lower limit too fast,
    so this driver cruises close to a limit where no lower one can follow (the 30 km/h
    zones of :class:`~gacar.rules.RuleSettings`' limits, :data:`TUNED_OVER_LOW_LIMIT` over
    it), :data:`TUNED_UNDER_LIMIT` under it elsewhere and at most :data:`TUNED_TOP` m/s,
    holding its target with a stiffer throttle (:data:`TUNED_GAIN`). It stops as the
    rule-following driver does. The teacher of ``gacar train --rules`` (``imitate =
    "tuned_rule_following"``); RESULTS.md ("A teacher tuned for the driving score")
    measures it: 4 % faster than the rule-following driver at a higher driving score."""
    low = TUNED_LOW_ZONE / 3.6 + 1e-3  # a 30 km/h limit, read back from float32 inputs

    def cruise(limit: np.ndarray) -> np.ndarray:
        offset = np.where(limit <= low, TUNED_OVER_LOW_LIMIT, -TUNED_UNDER_LIMIT)
        return np.minimum(limit + offset, TUNED_TOP)

    return _capped_driver(observations, cruise, TUNED_GAIN)


def _capped_driver(
    observations: np.ndarray, cruise: Callable[[np.ndarray], np.ndarray], gain: float
) -> np.ndarray:
    """:func:`hand_written_driver`'s commands with the throttle capped at ``gain`` times
    the m/s under a target speed: ``cruise`` of the zone's limit (both in m/s), or less
    where the car must stop at the line ahead (see :func:`rule_following_driver`)."""
    observations = np.asarray(observations)
    if observations.shape[1] != SENSOR_INPUTS + RULE_INPUTS:
        raise ValueError(
            f"the rule-obeying drivers read the {SENSOR_INPUTS + RULE_INPUTS} inputs of "
            f"cars sensing the rules, got {observations.shape[1]}"
        )
    base = hand_written_driver(observations)
    top, reach = _DEFAULT_CAR.top_speed, _DEFAULT_SENSORS.range
    speed = observations[:, 5] * top
    limit = observations[:, 6] * top
    line, red, yellow, _, stop, occupied = (observations[:, 7 + k] for k in range(6))
    gap = np.maximum(line * reach - STOP_MARGIN, 0.0)
    # Yellow: stop whenever full braking still stops the front before the line.
    can_stop = speed**2 / (2 * _DEFAULT_CAR.brake_accel) <= line * reach
    halt = (red > 0) | (stop > 0) | (occupied > 0) | ((yellow > 0) & can_stop)
    free = cruise(limit)
    target = np.where(halt, np.minimum(free, np.sqrt(2 * PLANNED_BRAKING * gap)), free)
    throttle = np.minimum(base[:, 0], gain * (target - speed))
    return np.clip(np.stack([throttle, base[:, 1]], axis=1), -1.0, 1.0).astype(np.float32)


@dataclass(frozen=True)
class Infractions:
    """The road rules one drive broke, and the metres it drove (for rates per km)."""

    red_lights: int
    stop_signs: int
    pedestrians_hit: int
    speeding_time: float
    speeding_distance: float
    distance: float

    #: The counted infractions, as ``gacar test`` reports them.
    KINDS = ("pedestrians_hit", "red_lights", "stop_signs")


@dataclass(frozen=True)
class TerrainResult:
    """How the network did on one terrain: ``progress`` is the share of checkpoints
    passed, ``finish_time`` the time to the last checkpoint (None when not reached)."""

    seed: int
    checkpoints: int
    checkpoints_passed: int
    completed: bool
    crashed: bool
    alive_time: float
    finish_time: float | None
    #: On a road with rules, what the drive broke (None on a road without).
    infractions: Infractions | None = None

    @property
    def progress(self) -> float:
        """Share of the road's checkpoints passed."""
        return self.checkpoints_passed / self.checkpoints

    @property
    def driving_score(self) -> float | None:
        """The CARLA-form driving score (:mod:`gacar.driving_score`) on a road with
        rules; None on one without."""
        i = self.infractions
        if i is None:
            return None
        score = driving_score(self.progress, i.pedestrians_hit, i.red_lights, i.stop_signs,
                              i.speeding_time, self.alive_time)  # fmt: skip
        return float(score)


@dataclass(frozen=True)
class TestDrive:
    """What a test drove, kept with its report to show it driving (:mod:`gacar.road_drives`):
    the roads, each drive's time limit and the driver, a ``network`` with its ``layers``
    or a ``controller`` (None for the planner)."""

    __test__ = False  # a domain name, not a pytest test class

    terrains: tuple[Terrain, ...]
    tracks: tuple[Track, ...]
    max_time: float
    network: Genome | None = None
    layers: tuple[int, ...] = DEFAULT_LAYERS
    controller: Controller | None = None


@dataclass(frozen=True)
class TestReport:
    """The outcome of a test: the settings, the per-terrain results and their summary;
    in a notebook, the driver on the first road (:meth:`_repr_html_`)."""

    __test__ = False  # a domain name, not a pytest test class

    seed: int
    roads: int
    straight_ratio: float
    candidates: int
    max_time: float
    results: tuple[TerrainResult, ...]
    #: The rules the roads had: the settings that drew them, a road file's own, or None.
    rules: RuleSettings | RoadRules | None = None
    #: What was driven, to show it again (None: a report made by hand).
    drove: TestDrive | None = field(default=None, compare=False, repr=False)
    #: The rays the tested network sensed the roads with (:func:`test_network`'s
    #: ``rays``; a controller's and the planner's are always the paper's five).
    rays: RaySettings = field(default_factory=RaySettings)

    def _repr_html_(self) -> str | None:
        """The driver on the first road, to the end, in the viewer inline (beside a
        network, the baseline of :func:`gacar.road_drives.report_data`); None (the plain
        repr) for a report that did not keep what it drove or of the planner."""
        from gacar.road_drives import report_data
        from gacar.viewer import viewer_iframe

        if self.drove is None or (self.drove.network is None and self.drove.controller is None):
            return None
        return viewer_iframe(report_data(self))

    @property
    def terrains(self) -> int:
        """Number of terrains driven."""
        return len(self.results)

    @property
    def completion_rate(self) -> float:
        """Share of terrains whose last checkpoint the car reached."""
        return float(np.mean([r.completed for r in self.results]))

    @property
    def mean_progress(self) -> float:
        """Mean share of checkpoints passed."""
        return float(np.mean([r.progress for r in self.results]))

    @property
    def crash_rate(self) -> float:
        """Share of terrains where the car touched a rail."""
        return float(np.mean([r.crashed for r in self.results]))

    @property
    def timeout_rate(self) -> float:
        """Share of terrains where the car was still driving at ``max_time``."""
        return float(np.mean([not (r.completed or r.crashed) for r in self.results]))

    @property
    def mean_finish_time(self) -> float | None:
        """Mean finishing time over the completed terrains; None when none was completed."""
        times = [r.finish_time for r in self.results if r.completed and r.finish_time is not None]
        return float(np.mean(times)) if times else None

    @property
    def mean_driving_score(self) -> float | None:
        """Mean driving score over the terrains, on roads with rules (else None)."""
        if self.rules is None:
            return None
        return float(np.mean([r.driving_score for r in self.results]))

    def infraction_totals(self) -> dict[str, dict[str, float]]:
        """Each kind of infraction (and the speeding time and distance), in total and per
        km driven over every terrain; empty on roads without rules."""
        if self.rules is None:
            return {}
        found = [r.infractions for r in self.results if r.infractions is not None]
        km = sum(i.distance for i in found) / 1000.0
        names = (*Infractions.KINDS, "speeding_time", "speeding_distance")
        totals = {name: float(sum(getattr(i, name) for i in found)) for name in names}
        return {
            name: {"total": total, "per_km": total / km if km > 0 else 0.0}
            for name, total in totals.items()
        }

    def to_dict(self) -> dict[str, Any]:
        """The summary, the settings and every terrain's result, as plain JSON types (on
        roads with rules, the driving score and the infractions too; the ``rays`` when
        they are not the paper's five)."""
        document = self._plain_dict()
        if not self.rays.is_paper:
            document["rays"] = self.rays.to_dict()
        if self.rules is not None:
            rules = self.rules
            document["rules"] = (
                rules.to_dict() if isinstance(rules, RuleSettings) else {"road": rules.counts()}
            )
            document["mean_driving_score"] = self.mean_driving_score
            document["infractions"] = self.infraction_totals()
            for row, r in zip(document["per_terrain"], self.results, strict=True):
                row["driving_score"] = r.driving_score
        else:
            for row in document["per_terrain"]:
                del row["infractions"]
        return document

    def _plain_dict(self) -> dict[str, Any]:
        return {
            "completion_rate": self.completion_rate,
            "mean_progress": self.mean_progress,
            "crash_rate": self.crash_rate,
            "mean_finish_time": self.mean_finish_time,
            "timeout_rate": self.timeout_rate,
            "terrains": self.terrains,
            "seed": self.seed,
            "roads": self.roads,
            "straight_ratio": self.straight_ratio,
            "candidates": self.candidates,
            "max_time": self.max_time,
            "per_terrain": [{**asdict(r), "progress": r.progress} for r in self.results],
        }


def test_network(
    genome: Genome,
    layers: Sequence[int] = DEFAULT_LAYERS,
    terrains: int = TERRAINS,
    seed: int = 0,
    roads: int = DEFAULT_ROADS,
    straight_ratio: float = DEFAULT_STRAIGHT_RATIO,
    candidates: int = DEFAULT_CANDIDATES,
    max_time: float | None = None,
    threads: int | None = None,
    evaluator: Evaluator | None = None,
    rules: RuleSettings | None = None,
    road: Road | None = None,
    rays: RaySettings | None = None,
) -> TestReport:
    """Drives ``genome`` (float32 of an MLP with ``layers``, laid out as
    :mod:`gacar.simulator` says, or a ``Graphs`` of one graph network, which ignores
    ``layers``) on ``terrains`` fresh terrains of ``roads`` tiles and reports how it did;
    ``threads`` (default: all cores) and ``evaluator`` (default: this machine, see
    :mod:`gacar.evaluators`) only change the speed. With ``rules`` the terrains carry
    the rules these settings draw for them, the car senses them (its network takes the
    rule channels' inputs) and the report scores its obedience. With ``road`` (a
    :class:`gacar.Road`, as :func:`gacar.load_road` reads one) it drives that road alone,
    with its own rules. ``max_time`` is each drive's limit (None: :func:`time_limit`'s).
    The car senses the roads with ``rays`` (a :class:`gacar.sensors.RaySettings`, the
    run's ``TrainConfig.rays`` or a network file's; None: the paper's five), which
    the network's inputs must match."""
    if rays is None:
        rays = RaySettings()
    elif not isinstance(rays, RaySettings):
        raise ValueError(
            f"rays must be gacar.sensors.RaySettings or None, got {type(rays).__name__}"
        )
    if isinstance(genome, Graphs):
        if len(genome) != 1:
            raise ValueError(f"test one graph network at a time, got {len(genome)}")
        # The simulators' MLP shape, unused by a graph but for its inputs.
        layers = (genome.inputs, *DEFAULT_LAYERS[1:])
    else:
        genome = np.asarray(genome)
        if genome.dtype != np.float32 or genome.ndim != 1:
            raise ValueError(
                f"genome must be a 1-D float32 array, got {genome.dtype} {genome.shape}"
            )
    plan = _plan(terrains, seed, roads, straight_ratio, candidates, max_time, threads, rules, road)
    sensors = rule_sensors(plan.rules is not None, rays)
    simulators = [Simulator(t, sensors=sensors, layers=tuple(layers)) for t in plan.tracks]
    evaluations = (
        evaluate_panel(simulators, as_population(genome), plan.max_time, threads=threads)
        if evaluator is None
        else evaluator.evaluate(simulators, as_population(genome), plan.max_time)
    )
    results = tuple(
        _result(s, len(track.checkpoints), e, plan.rules is not None)
        for s, track, e in zip(plan.seeds, plan.tracks, evaluations, strict=True)
    )
    return plan.report(results, plan.drive(network=genome, layers=tuple(layers)), rays)


def test_controller(
    controller: Controller,
    terrains: int = TERRAINS,
    seed: int = 0,
    roads: int = DEFAULT_ROADS,
    straight_ratio: float = DEFAULT_STRAIGHT_RATIO,
    candidates: int = DEFAULT_CANDIDATES,
    max_time: float | None = None,
    threads: int | None = None,
    rules: RuleSettings | None = None,
    road: Road | None = None,
) -> TestReport:
    """Drives a Python ``controller`` (default of ``gacar test``: :func:`hand_written_driver`,
    with ``rules`` :func:`rule_following_driver`) on the terrains :func:`test_network`
    would use with the same arguments. All terrains advance together, one controller call
    per step for every car still driving."""
    plan = _plan(terrains, seed, roads, straight_ratio, candidates, max_time, threads, rules, road)
    sensors = rule_sensors(plan.rules is not None)
    batches = [BatchSim(t, 1, sensors=sensors, max_time=plan.max_time) for t in plan.tracks]
    results = _drive(plan, batches, lambda cars, seen: controller(seen))
    return plan.report(results, plan.drive(controller=controller))


def test_planner(
    terrains: int = TERRAINS,
    seed: int = 0,
    roads: int = DEFAULT_ROADS,
    straight_ratio: float = DEFAULT_STRAIGHT_RATIO,
    candidates: int = DEFAULT_CANDIDATES,
    max_time: float | None = None,
    threads: int | None = None,
    road: Road | None = None,
    step: float = DEFAULT_STEP,
) -> TestReport:
    """Drives the planner (:class:`gacar.limit.planner.Planner`) of each road's
    reference drive (:func:`gacar.reference_drive`, stations ``step`` m apart) on the
    terrains :func:`test_network` would use, roads without rules only, in the core as
    every car is driven: what each reference is worth in gacar's physics."""
    if road is not None and road.has_rules:
        raise ValueError("the planner drives roads without rules; this road file has rules")
    plan = _plan(terrains, seed, roads, straight_ratio, candidates, max_time, threads, None, road)
    planners = [Planner(reference_drive(t, step=step)) for t in plan.terrains]
    batches = [BatchSim(t, 1, max_time=plan.max_time) for t in plan.tracks]
    top_speed = _DEFAULT_CAR.top_speed

    def act(cars: list[int], seen: np.ndarray) -> np.ndarray:
        return np.stack(
            [
                planners[k](batches[k].poses()[0], float(row[SENSOR_INPUTS - 1]) * top_speed)
                for k, row in zip(cars, seen, strict=True)
            ]
        )

    return plan.report(_drive(plan, batches, act), plan.drive())


def road_limits(
    terrains: int = TERRAINS,
    seed: int = 0,
    roads: int = DEFAULT_ROADS,
    straight_ratio: float = DEFAULT_STRAIGHT_RATIO,
    candidates: int = DEFAULT_CANDIDATES,
    threads: int | None = None,
    road: Road | None = None,
    step: float = DEFAULT_STEP,
) -> Limits:
    """Each road's lower bound (:func:`gacar.limit_time`) and reference time
    (:func:`gacar.reference_drive`, stations ``step`` m apart), for the terrains
    :func:`test_network` would use."""
    plan = _plan(terrains, seed, roads, straight_ratio, candidates, None, threads, None, road)
    return Limits(
        seeds=tuple(plan.seeds),
        lower_bounds=tuple(limit_time(t) for t in plan.terrains),
        references=tuple(reference_drive(t, step=step).total_time for t in plan.terrains),
    )


@dataclass(frozen=True)
class Limits:
    """The limit of each road of a test: its lower bound and reference time (s)."""

    seeds: tuple[int, ...]
    lower_bounds: tuple[float, ...]
    references: tuple[float, ...]

    def ratios(self, report: TestReport) -> list[float | None]:
        """Each road's finishing time in ``report`` over its reference time (None where
        the road was not completed)."""
        return [
            None if r.finish_time is None else r.finish_time / reference
            for r, reference in zip(report.results, self.references, strict=True)
        ]

    def mean_ratio(self, report: TestReport) -> float | None:
        """The mean of :meth:`ratios` over the completed roads (None: none completed)."""
        ratios = [r for r in self.ratios(report) if r is not None]
        return float(np.mean(ratios)) if ratios else None

    def to_dict(self) -> dict[str, Any]:
        """The means and every road's values, as plain JSON types."""
        rows = zip(self.seeds, self.lower_bounds, self.references, strict=True)
        return {
            "mean_lower_bound": float(np.mean(self.lower_bounds)),
            "mean_reference": float(np.mean(self.references)),
            "per_terrain": [
                {"seed": seed, "lower_bound": bound, "reference": reference}
                for seed, bound, reference in rows
            ],
        }


def _drive(
    plan: _Plan, batches: list[BatchSim], act: Callable[[list[int], np.ndarray], np.ndarray]
) -> tuple[TerrainResult, ...]:
    """Drives one car on each of ``batches`` to its end, all advancing together: each
    step ``act(cars, observations)`` gives the actions ``(len(cars), 2)`` of the cars
    still driving (indices into ``batches``) from their observations."""
    observations = np.concatenate([b.reset() for b in batches])
    final: list[Measurements | None] = [None] * len(batches)
    driving = list(range(len(batches)))
    while driving:
        actions = np.asarray(act(driving, observations[driving]), dtype=np.float32)
        if actions.shape != (len(driving), 2):
            raise ValueError(
                f"the controller must return actions of shape ({len(driving)}, 2), got "
                f"{actions.shape}"
            )
        still = []
        for row, k in enumerate(driving):
            seen, measurements, done = batches[k].step(actions[row : row + 1])
            observations[k] = seen[0]
            if done[0]:
                final[k] = measurements
            else:
                still.append(k)
        driving = still
    return tuple(
        _result(s, len(track.checkpoints), m, plan.rules is not None)
        for s, track, m in zip(plan.seeds, plan.tracks, final, strict=True)
        if m is not None
    )


test_network.__test__ = False  # type: ignore[attr-defined]  # not a pytest test either
test_controller.__test__ = False  # type: ignore[attr-defined]
test_planner.__test__ = False  # type: ignore[attr-defined]


def _result(
    seed: int, checkpoints: int, m: Measurements | Evaluation, ruled: bool
) -> TerrainResult:
    """One terrain's result from the measurements of its one car (its infractions too
    on a road with rules: those the core measured there)."""
    finish = float(m.finish_time[0])
    infractions = Infractions(
        red_lights=int(m.red_lights[0]),
        stop_signs=int(m.stop_signs[0]),
        pedestrians_hit=int(m.pedestrians_hit[0]),
        speeding_time=float(m.speeding_time[0]),
        speeding_distance=float(m.speeding_distance[0]),
        distance=float(m.distance[0]),
    )
    return TerrainResult(
        seed=seed,
        checkpoints=checkpoints,
        checkpoints_passed=int(m.checkpoints_passed[0]),
        completed=bool(m.completed[0]),
        crashed=bool(m.crashed[0]),
        alive_time=float(m.alive_time[0]),
        finish_time=None if math.isnan(finish) else finish,
        infractions=infractions if ruled else None,
    )


@dataclass(frozen=True)
class _Plan:
    """What a test drives: the seeds and tracks, the rules on them (the settings that
    drew them, a road file's own, or None) and the settings the report names."""

    seeds: list[int]
    terrains: list[Terrain]
    tracks: list[Track]
    rules: RuleSettings | RoadRules | None
    seed: int
    roads: int
    straight_ratio: float
    candidates: int
    #: Each drive's time limit (s).
    max_time: float

    def report(
        self,
        results: tuple[TerrainResult, ...],
        drove: TestDrive,
        rays: RaySettings | None = None,
    ) -> TestReport:
        """The report of these roads' ``results``, keeping what ``drove`` them (a
        network sensing ``rays``; None: the paper's five)."""
        shape = (self.seed, self.roads, self.straight_ratio, self.candidates)
        return TestReport(*shape, self.max_time, results, self.rules, drove, rays or RaySettings())

    def drive(self, **driver: Any) -> TestDrive:
        """These roads driven by ``driver`` (:class:`TestDrive`'s network and layers, or
        controller)."""
        return TestDrive(tuple(self.terrains), tuple(self.tracks), self.max_time, **driver)


def _plan(
    terrains: int,
    seed: int,
    roads: int,
    straight_ratio: float,
    candidates: int,
    max_time: object,
    threads: object,
    rules: RuleSettings | None,
    road: Road | None,
) -> _Plan:
    """The roads of a test (after checking its time limit, None: :func:`time_limit`'s,
    and thread count), the same for a network and for a controller: ``road`` alone when
    given (its rules, if it has any, are the test's), else ``terrains`` fresh terrains
    with the rules ``rules`` draw."""
    if road is not None and rules is not None:
        raise ValueError("a road file has its own rules: give rules or a road, not both")
    ruled = rules if road is None else (road.rules if road.has_rules else None)
    limit = time_limit(ruled) if max_time is None else max_time
    _check_run_args(limit, threads)
    if road is not None:
        terrain = road.terrain
        track = terrain.track(rules=ruled)
        shape = (len(terrain.tiles), terrain.straight_share, terrain.stats.candidates)
        return _Plan(
            [terrain.stats.seed],
            [terrain],
            [track],
            ruled,
            terrain.stats.seed,
            *shape,
            float(limit),
        )
    check_generation_args(0, roads, straight_ratio, candidates)  # before any seed is named
    seeds = test_seeds(seed, terrains)
    terrain_list = _terrains(tuple(seeds), roads, straight_ratio, candidates, threads)
    tracks = [road_track(t, rules) for t in terrain_list]
    shape = (seed, roads, float(straight_ratio), candidates)
    return _Plan(seeds, list(terrain_list), tracks, rules, *shape, float(limit))


def _check_run_args(max_time: object, threads: object) -> None:
    if not (
        isinstance(max_time, (int, float))
        and not isinstance(max_time, bool)
        and math.isfinite(max_time)
        and max_time > 0
    ):
        raise ValueError(f"max_time must be a number of seconds > 0, got {max_time!r}")
    if threads is not None and (
        isinstance(threads, bool) or not isinstance(threads, int) or threads < 1
    ):
        raise ValueError(f"threads must be a whole number >= 1, got {threads!r}")


@functools.lru_cache(maxsize=4)
def _terrains(
    seeds: tuple[int, ...], roads: int, straight_ratio: float, candidates: int, threads: int | None
) -> tuple[Terrain, ...]:
    """The test terrains of these seeds, generated on a pool of threads (kept for the
    next call, so the network and the baseline of one ``gacar test`` share them)."""

    def generate(terrain_seed: int) -> Terrain:
        return seeded_terrain(terrain_seed, roads, straight_ratio, candidates)

    with ThreadPoolExecutor(min(threads or os.cpu_count() or 1, len(seeds))) as pool:
        return tuple(pool.map(generate, seeds))
