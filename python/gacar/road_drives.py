"""Drives to the end of a road, as the viewer shows them: a tested network with the baseline
beside it (``gacar test --html``, a :class:`gacar.TestReport` in a notebook), or a
terrain driven by the hand-written driver (a :class:`gacar.Terrain` in a notebook).

A network is driven by the simulator with its own rays (poses and rays recorded by the
core, its network drawn with the node values it drove by, :mod:`gacar.network_drawing`); a
Python controller by a :class:`gacar.BatchSim` car with the paper's five rays (the baselines
read those five by position), its poses and rays recorded as the core records them (at
the start, every ``pose_every`` steps and where it stops); a car whose rays differ from
the page's carries its own. A test has no fitness function: each car's ``fitness`` in the
page is its checkpoint score.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from gacar._core import SensorConfig, Track
from gacar.batch import BatchSim
from gacar.errors import GacarError
from gacar.network_drawing import drawn_networks
from gacar.networks import DEFAULT_LAYERS, Genome, as_population
from gacar.rules import rule_sensors
from gacar.runs.replay import car_data, scene_data, sensor_data
from gacar.sensors import RaySettings
from gacar.simulator import Record, Simulator
from gacar.terrain import Terrain
from gacar.test_system import (
    MAX_TIME,
    Controller,
    TestReport,
    hand_written_driver,
    rule_following_driver,
)

#: Steps between two recorded poses of a drive shown.
POSE_EVERY = 5
#: How the drivers are named in the page.
NETWORK, HAND, RULE_HAND = "network", "hand-written driver", "rule-following driver"


def controller_drive(
    track: Track, sensors: SensorConfig, controller: Controller, max_time: float, pose_every: int
) -> tuple[Any, np.ndarray, np.ndarray]:
    """``controller`` driving one car on ``track`` to its end (at most ``max_time`` s):
    its measurements, and its poses ``(n, 3)`` and ray lengths ``(n, rays)`` at the start,
    every ``pose_every`` steps and where it stopped."""
    batch = BatchSim(track, 1, sensors=sensors, max_time=max_time)
    seen = batch.reset()
    poses, rays = [batch.poses()[0]], [batch.ray_lengths()[0]]
    steps, done = 0, False
    while not done:
        seen, measured, stopped = batch.step(np.asarray(controller(seen), dtype=np.float32))
        steps, done = steps + 1, bool(stopped[0])
        if done or steps % pose_every == 0:
            poses.append(batch.poses()[0])
            rays.append(batch.ray_lengths()[0])
    return measured, np.array(poses), np.array(rays)


def drive_data(
    terrain: Terrain,
    track: Track,
    max_time: float,
    title: str,
    network: Genome | None = None,
    layers: tuple[int, ...] = DEFAULT_LAYERS,
    controllers: Mapping[str, Controller] | None = None,
    pose_every: int = POSE_EVERY,
    rays: RaySettings | None = None,
) -> dict[str, Any]:
    """The viewer data (:mod:`gacar.viewer`) of ``network`` (an MLP of ``layers`` or a
    ``Graphs`` of one; its network drawn), sensing with ``rays`` (None: the paper's
    five; the page's rays), and each of ``controllers`` (name -> controller, with the
    paper's five rays) driving ``terrain`` (as ``track``, with its rules if it has any) to its
    end, at most ``max_time`` s each."""
    ruled = track.rules is not None
    simulator = Simulator(track, sensors=rule_sensors(ruled, rays), layers=layers)
    scene = scene_data(simulator, terrain, pose_every, mid_finish=False)
    sensors = rule_sensors(ruled)
    own = sensor_data(sensors)
    if all(own[key] == scene[key] for key in own):
        own = {}  # the page's rays: written once, not a car
    cars = []
    if network is not None:
        population = as_population(network)
        record = Record(pose_every=pose_every, rays=True)
        ev = simulator.evaluate(population, max_time, record=record)
        drawn = drawn_networks(simulator, population, [0], ev, max_time, pose_every)
        n = int(ev.pose_lengths[0])
        score = float(ev.checkpoint_score[0])
        car = car_data(ev, 0, ev.poses[0, :n], ev.rays[0, :n], score, ruled, drawn[0])
        cars.append({**car, "name": NETWORK})
    for name, controller in (controllers or {}).items():
        measured, poses, rays = controller_drive(track, sensors, controller, max_time, pose_every)
        score = float(measured.checkpoint_score[0])
        cars.append({**car_data(measured, 0, poses, rays, score, ruled), "name": name, **own})
    if not cars:
        raise ValueError("a drive shows a network or a controller, got neither")
    return {
        "title": title,
        "generation": 0,
        **scene,
        "cars": cars,
        "chart": {"generations": [], "max_fitness": [], "mean_fitness": []},
    }


def baseline(ruled: bool) -> dict[str, Controller]:
    """The baseline ``gacar test`` drives beside a network on roads with rules (``ruled``)
    or without, by its name in the page."""
    return {RULE_HAND: rule_following_driver} if ruled else {HAND: hand_written_driver}


def report_data(
    report: TestReport,
    road: int = 0,
    controllers: Mapping[str, Controller] | None = None,
    pose_every: int = POSE_EVERY,
) -> dict[str, Any]:
    """The viewer data of the driver of ``report`` (a network's, or a controller's)
    driving its road ``road`` (an index into its roads) to the end, with ``controllers``
    beside it (None: beside a network, its :func:`baseline`)."""
    drove = report.drove
    if drove is None or (drove.network is None and drove.controller is None):
        raise GacarError("this report did not keep the network or the controller it drove")
    roads = len(drove.terrains)
    if isinstance(road, bool) or not isinstance(road, int) or not 0 <= road < roads:
        raise GacarError(
            f"the road to show must be 0 to {roads - 1} (the test's roads), got {road!r}"
        )
    track = drove.tracks[road]
    network_rays = report.rays if drove.network is not None else None
    drivers = dict(controllers or {})
    if drove.network is None:
        drivers = {"controller": drove.controller, **drivers}  # type: ignore[dict-item]
    elif controllers is None:
        drivers = baseline(track.rules is not None)
    seed = report.results[road].seed
    title = (
        f"gacar test: road {road} of {roads} (seed {seed}) to the end, at most {drove.max_time:g} s"
    )
    return drive_data(drove.terrains[road], track, drove.max_time, title, drove.network,
                      drove.layers, drivers, pose_every, network_rays)  # fmt: skip


def terrain_drive_data(terrain: Terrain, pose_every: int = POSE_EVERY) -> dict[str, Any]:
    """The viewer data of the hand-written driver driving ``terrain`` to its end (at most
    :data:`gacar.test_system.MAX_TIME` s): a terrain shown with a car on it."""
    stats = terrain.stats
    title = f"gacar terrain: {len(terrain.tiles)} tiles (seed {stats.seed}), the {HAND}"
    return drive_data(terrain, terrain.track(), MAX_TIME, title, controllers=baseline(False),
                      pose_every=pose_every)  # fmt: skip
