"""A run's rays in what shows its cars: replays and road drives sense with the run's rays
(bit for bit as it trained), a test's or the live page's drive shows the network with its
rays beside the baseline with the paper's five (each car its own, in the viewer data and
in a real browser), and pages of the paper's five carry no per-car rays."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from small_runs import SMALL, record

import gacar
from gacar.live.views import drive_page, training_road
from gacar.networks import member
from gacar.road_drives import HAND, NETWORK, report_data, terrain_drive_data
from gacar.runs.load import Run, load_run
from gacar.runs.replay import drive_on_road, replay_generation, viewer_data
from gacar.sensors import PAPER_RAYS, RaySettings
from gacar.simulator import MEASUREMENTS, Simulator
from gacar.test_system import test_network
from gacar.viewer import validate_viewer_data

#: Seven rays of 80 m (issue 20's), the network reading them and the speed.
RAYS = RaySettings((-90.0, -45.0, -20.0, 0.0, 20.0, 45.0, 90.0), 80.0)
LAYERS = (8, 5, 2)
#: The paper's five rays' angles as the core keeps them (float32 radians).
DEFAULT_ANGLES = gacar.SensorConfig().angles


def seven_ray_angles() -> list[float]:
    """:data:`RAYS`' angles in radians as float32 holds them, computed here from the
    degrees."""
    return [float(np.float32(math.radians(a))) for a in RAYS.angles]


@pytest.fixture(scope="module")
def seven_ray_run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    """A 3-generation run of the small settings whose cars sense :data:`RAYS`, every
    output recorded."""
    path = tmp_path_factory.mktemp("rays") / "run.msgpack"
    config = replace(SMALL, generations=3, rays=RAYS, layers=LAYERS, record_outputs=True,
                     terrains=2)  # fmt: skip
    record(config, path)
    return load_run(path)


def _best_network(run: Run) -> np.ndarray:
    best = run.generation("best")
    return member(best.genomes, best.stats.best_car)


def test_a_seven_ray_replay_is_its_evaluation_bit_for_bit(seven_ray_run: Run) -> None:
    run = seven_ray_run
    replay = replay_generation(run, 2, pose_every=4, terrain=1)
    assert replay.from_outputs  # the stored outputs drove the same trajectories too
    stored = replay.stored
    # The stored genomes on a simulator of the seven rays, made here: the run's measures.
    track = run.training_terrain(stored.terrain_seeds[1]).track()
    sensors = gacar.SensorConfig(angles=seven_ray_angles(), range=80.0)
    simulator = Simulator(track, sensors=sensors, layers=LAYERS)
    own = simulator.evaluate(stored.genomes, stored.stats.lifetime)
    for name in MEASUREMENTS:
        np.testing.assert_array_equal(getattr(replay.evaluation, name), getattr(own, name))
        np.testing.assert_array_equal(getattr(own, name), stored.measurements[name][1])
    assert replay.evaluation.rays.shape[-1] == 7
    data = validate_viewer_data(viewer_data(replay))
    assert data["sensor_angles"] == seven_ray_angles() and data["sensor_range"] == 80.0
    # Every car senses the page's rays: none carries its own.
    assert not any("sensor_angles" in car or "sensor_range" in car for car in data["cars"])
    assert {len(row) for car in data["cars"] for row in car["rays"]} == {7}
    labels = [node["label"] for node in data["cars"][0]["network"]["nodes"][:8]]
    assert labels == ["ray -90°", "ray -45°", "ray -20°", "ray 0°", "ray +20°", "ray +45°",
                      "ray +90°", "speed"]  # fmt: skip


def test_a_seven_ray_run_drives_a_road_with_its_rays(seven_ray_run: Run) -> None:
    run = seven_ray_run
    road = training_road(run, run.generations[0].terrain_seeds[0])
    replay = drive_on_road(run, "best", road, "its first training terrain")
    assert replay.simulator.sensors.angles == seven_ray_angles()
    assert replay.simulator.sensors.range == 80.0
    assert replay.evaluation.rays.shape[-1] == 7


def _drivers(data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {car["name"]: car for car in data["cars"]}


def test_a_test_drive_shows_the_network_with_its_rays_beside_the_baseline(
    seven_ray_run: Run,
) -> None:
    genome = _best_network(seven_ray_run)
    report = test_network(genome, LAYERS, terrains=1, seed=3, roads=5, candidates=100, rays=RAYS)
    data = validate_viewer_data(report_data(report))
    assert data["sensor_angles"] == seven_ray_angles() and data["sensor_range"] == 80.0
    cars = _drivers(data)
    assert "sensor_angles" not in cars[NETWORK] and "sensor_range" not in cars[NETWORK]
    assert {len(row) for row in cars[NETWORK]["rays"]} == {7}
    # The hand-written driver reads the five default rays: it carries them.
    assert cars[HAND]["sensor_angles"] == DEFAULT_ANGLES
    assert cars[HAND]["sensor_range"] == 40.0
    assert {len(row) for row in cars[HAND]["rays"]} == {5}
    # A baseline ray is as long as a 40 m ray can be; the network's reach 80 m.
    assert max(max(row) for row in cars[HAND]["rays"]) <= 40.0
    assert max(max(row) for row in cars[NETWORK]["rays"]) > 40.0


def test_the_live_drive_shows_the_runs_rays(seven_ray_run: Run) -> None:
    page = drive_page(seven_ray_run, 0)
    data = _embedded(page)
    assert data["sensor_angles"] == seven_ray_angles()
    cars = _drivers(data)
    assert "sensor_angles" not in cars[NETWORK]
    assert cars[HAND]["sensor_angles"] == DEFAULT_ANGLES


def _embedded(page: str) -> dict[str, Any]:
    from test_viewer import _embedded as embedded

    return embedded(page)


def test_pages_of_the_papers_five_rays_carry_no_rays_of_a_car(tmp_path: Path) -> None:
    # A new run's cars sense nine rays (the baseline beside them its own five); a run of
    # the paper's five draws every car with the page's.
    five = replace(SMALL, generations=2, rays=PAPER_RAYS, layers=(6, 5, 2))
    record(five, tmp_path / "run.msgpack")
    run = load_run(tmp_path / "run.msgpack")
    report = test_network(_best_network(run), run.config.layers, terrains=1, seed=3, roads=5,
                          candidates=100)  # fmt: skip
    terrain = gacar.generate_terrain(seed=2, roads=5, candidates=100)
    pages = [viewer_data(replay_generation(run, 1)), report_data(report),
             terrain_drive_data(terrain), _embedded(drive_page(run, 0))]  # fmt: skip
    for data in pages:
        assert data["sensor_angles"] == DEFAULT_ANGLES and data["sensor_range"] == 40.0
        for car in data["cars"]:
            assert {"sensor_angles", "sensor_range"}.isdisjoint(car)
            assert {len(row) for row in car["rays"]} == {5}


def test_a_cars_own_rays_set_the_width_of_its_ray_rows(seven_ray_run: Run) -> None:
    genome = _best_network(seven_ray_run)
    report = test_network(genome, LAYERS, terrains=1, seed=3, roads=5, candidates=100, rays=RAYS)
    data = report_data(report)
    hand = next(k for k, car in enumerate(data["cars"]) if car["name"] == HAND)
    wrong = {**data, "cars": list(data["cars"])}
    wrong["cars"][hand] = {**data["cars"][hand], "sensor_angles": seven_ray_angles()}
    with pytest.raises(ValueError, match=rf"cars\[{hand}\]\.rays\[0\]: expected 7 numbers"):
        validate_viewer_data(wrong)
    wrong["cars"][hand] = {**data["cars"][hand], "sensor_angles": []}
    with pytest.raises(ValueError, match=rf"cars\[{hand}\]\.sensor_angles: expected at least"):
        validate_viewer_data(wrong)
    wrong["cars"][hand] = {**data["cars"][hand], "sensor_range": 0.0}
    with pytest.raises(ValueError, match=rf"cars\[{hand}\]\.sensor_range: expected a number > 0"):
        validate_viewer_data(wrong)


#: Selects a car, then gives how many rays the track canvas drew and the angles the
#: selected car's ray list names.
SELECT_AND_READ = """
window.gacarViewer.select(arguments[0]);
const listed = [...document.querySelectorAll("#selected-rays dt")].map(e => e.textContent);
return [document.getElementById("track").dataset.rays, listed];
"""


@pytest.mark.slow
def test_a_page_of_seven_and_five_rays_draws_each_cars_own(
    seven_ray_run: Run, tmp_path: Path
) -> None:
    from test_viewer import viewer_page

    genome = _best_network(seven_ray_run)
    report = test_network(genome, LAYERS, terrains=1, seed=3, roads=5, candidates=100, rays=RAYS)
    data = report_data(report)
    names = [car["name"] for car in data["cars"]]
    for driver in viewer_page(tmp_path, data):
        assert driver.execute_script("return window.viewerErrors") == []
        severe = [entry for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]
        assert severe == []
        for name, count in ((NETWORK, 7), (HAND, 5), (NETWORK, 7)):
            # Selected, drawn and read in one go: the playing page redraws every frame.
            drawn, listed = driver.execute_script(SELECT_AND_READ, names.index(name))
            assert drawn == str(count)
            assert listed == (["-90°", "-45°", "-20°", "0°", "20°", "45°", "90°"] if count == 7
                              else ["-90°", "-45°", "0°", "45°", "90°"])  # fmt: skip
        assert driver.execute_script("return window.viewerErrors") == []
