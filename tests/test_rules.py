"""Roads with rules from Python: settings refused by name, rules drawn from the terrain
seed, road files read and written, and the core's infractions on hand-made roads driven
by scripted cars (the core's own tests, rust/src/rule_tests.rs, cover each rule's edge
cases)."""

from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest

import gacar
from gacar import _core
from gacar.road_file import Road, RoadFileError, load_road, save_road
from gacar.rules import KMH, Light, Pedestrian, RoadRules, RuleSettings, TileRules

STRAIGHT_EAST = [{"label": "E", "cell": [k, 0]} for k in range(5)]


def road_file(tmp_path, tiles, **extra) -> str:
    path = tmp_path / "road.json"
    document = {"format": "gacar-road", "version": 1, "tiles": tiles, **extra}
    path.write_text(json.dumps(document))
    return str(path)


def with_rule(k: int, **rule) -> list[dict]:
    tiles = [dict(t) for t in STRAIGHT_EAST]
    tiles[k].update(rule)
    return tiles


def drive_full_throttle(road: Road, seconds: float = 30.0) -> _core.Measurements:
    """A car at full throttle, straight ahead, to the end of the road."""
    batch = gacar.BatchSim(road.terrain.track(rules=road.rules), 1, max_time=seconds)
    batch.reset()
    done = np.array([False])
    while not done.all():
        _, measurements, done = batch.step(np.array([[1.0, 0.0]], dtype=np.float32))
    return measurements


@pytest.mark.parametrize(
    ("settings", "field"),
    [
        ({"lights": 1.5}, "lights"),
        ({"crossings": -0.1}, "crossings"),
        ({"lights": 0.6, "stop_signs": 0.6}, "lights + stop_signs"),
        ({"limits": (30.0, 200.0)}, "limits"),
        ({"limits": (0.0,)}, "limits"),
        ({"green": -1.0}, "green"),
        ({"green": 0.0, "yellow": 0.0, "red": 0.0}, "cycle"),
        ({"pedestrian_speed": 0.0}, "pedestrian speed"),
        ({"pedestrian_wait": math.nan}, "pedestrian wait"),
        ({"pedestrians": 2.5}, "pedestrians"),
        ({"tolerance": -1.0}, "tolerance"),
    ],
)
def test_bad_rule_settings_name_the_field(settings, field):
    with pytest.raises(ValueError, match=field.replace("+", r"\+")):
        RuleSettings(**settings)


def test_rules_are_drawn_from_the_terrain_seed_and_leave_the_terrain_as_it_was():
    settings = RuleSettings()
    terrain = gacar.generate_terrain(seed=3)
    again = gacar.generate_terrain(seed=3)
    assert terrain.tiles == again.tiles
    first, second = settings.draw(terrain), settings.draw(again)
    assert first == second
    assert first != settings.draw(gacar.generate_terrain(seed=4))
    assert first.tiles[0].empty
    for tile, rules in zip(terrain.tiles, first.tiles, strict=True):
        assert not rules.crossing or tile.kind == "straight"


def test_the_drawn_shares_follow_the_settings():
    settings = RuleSettings(limit_signs=0.5, lights=0.2, stop_signs=0.3, crossings=0.5)
    counts = {"limit_signs": 0, "lights": 0, "stop_signs": 0, "crossings": 0}
    entries = straights = 0
    for seed in range(60):
        terrain = gacar.generate_terrain(seed=seed, candidates=200)
        rules = settings.draw(terrain)
        for name, n in rules.counts().items():
            if name in counts:
                counts[name] += n
        entries += len(terrain.tiles) - 1
        straights += sum(t.kind == "straight" for t in terrain.tiles[1:])
    # Binomial shares within about four standard deviations.
    expected = [
        ("limit_signs", 0.5, entries),
        ("lights", 0.2, entries),
        ("stop_signs", 0.3, entries),
        ("crossings", 0.5, straights),
    ]
    for name, share, of in expected:
        assert abs(counts[name] / of - share) < 4 * math.sqrt(share * (1 - share) / of), name
    none = RuleSettings(limit_signs=0, lights=0, stop_signs=0, crossings=0)
    assert all(t.empty for t in none.draw(gacar.generate_terrain(seed=1)).tiles)


def test_rule_lines_stand_on_the_tile_entries_and_crossings_mid_tile(tmp_path):
    tiles = with_rule(2, limit=50, stop={"light": [8, 2, 6], "offset": 1.5})
    tiles[3]["crossing"] = [{"speed": 1.4, "wait": 4.0}, {"speed": 1.0, "wait": 2.0,
                            "offset": 3.0, "from_right": True}]  # fmt: skip
    road = load_road(road_file(tmp_path, tiles))
    core = road.rules.core(road.terrain)
    # Tiles of 60 m, road 12 m wide, along +x at y = 30: tile 2 is entered at x = 120.
    # The core keeps limits in float32, as the speeds it compares them with.
    np.testing.assert_array_equal(core.limit_signs, [[120, 36, 120, 24, np.float32(50 / KMH)]])
    # The light on tile 2's entry, then tile 3's crossing: pedestrians 0 and 1 walk on it.
    np.testing.assert_array_equal(
        core.stop_lines, [[120, 36, 120, 24, 1, 8, 2, 6, 1.5], [210, 36, 210, 24, 2, 0, 2, 0, 0]]
    )
    np.testing.assert_array_equal(core.pedestrians[:, :4], [[210, 37, 210, 23], [210, 23, 210, 37]])
    np.testing.assert_array_equal(core.pedestrians[:, 4:7], [[1.4, 4.0, 0.0], [1.0, 2.0, 3.0]])
    assert core.tolerance == pytest.approx(2.0 / KMH)


def test_light_phases_and_pedestrian_positions_follow_their_closed_form(tmp_path):
    tiles = with_rule(2, stop={"light": [8, 2, 6], "offset": 1.5})
    tiles[3]["crossing"] = [{"speed": 1.4, "wait": 4.0, "offset": 0.25}]
    road = load_road(road_file(tmp_path, tiles))
    core = road.rules.core(road.terrain)
    width = 12.0 + 2 * 1.0
    walk = width / 1.4
    for t in np.arange(0.0, 60.0, 0.37):
        u = (t + 1.5) % 16.0
        expected = 2 if u < 8 else 1 if u < 10 else 0
        assert core.signals(t)[0] == expected, t
        v = (t + 0.25) % (2 * (4.0 + walk))
        along = v - 4.0 if v < 4.0 + walk else v - (4.0 + walk) - 4.0
        share = min(max(along, 0.0) / walk, 1.0)
        y = 37 - width * share if v < 4.0 + walk else 23 + width * share
        x, got_y = core.pedestrian_positions(t)[0]
        assert x == 210.0
        assert got_y == pytest.approx(y, abs=1e-4), t


def test_a_red_light_run_is_counted_and_a_yellow_one_is_not(tmp_path):
    red = load_road(road_file(tmp_path, with_rule(2, stop={"light": [0, 0, 5]})))
    assert drive_full_throttle(red).red_lights.tolist() == [1]
    yellow = load_road(road_file(tmp_path, with_rule(2, stop={"light": [0, 5, 0]})))
    assert drive_full_throttle(yellow).red_lights.tolist() == [0]


def test_a_stop_sign_and_a_speed_limit_are_measured(tmp_path):
    road = load_road(road_file(tmp_path, with_rule(1, stop="stop", limit=30)))
    m = drive_full_throttle(road)
    assert m.stop_signs.tolist() == [1]
    assert m.speeding_time[0] > 1.0 and m.speeding_distance[0] > 20.0
    assert m.speeding_excess[0] > 25 - 30 / KMH - 1.0
    assert not gacar.RuleSettings().draw(road.terrain).tiles[0].limit


def test_a_pedestrian_on_the_road_ends_the_run(tmp_path):
    tiles = with_rule(2, crossing=[{"speed": 0.01, "wait": 0.0, "offset": 700.0}])
    road = load_road(road_file(tmp_path, tiles))
    m = drive_full_throttle(road)
    assert m.pedestrians_hit.tolist() == [1]
    assert m.crashed.tolist() == [True]
    assert not m.completed[0]


def test_the_rule_world_is_the_same_for_every_thread_count_and_crowd():
    terrain = gacar.generate_terrain(seed=5)
    rules = RuleSettings(limit_signs=0.5, lights=0.3, stop_signs=0.3, crossings=0.8).draw(terrain)
    simulator = gacar.Simulator(terrain.track(rules=rules))
    rng = np.random.default_rng(0)
    genomes = rng.uniform(-1, 1, (1000, simulator.genome_size)).astype(np.float32)
    one = simulator.evaluate(genomes, 40.0, threads=1)
    two = simulator.evaluate(genomes, 40.0, threads=2)
    alone = simulator.evaluate(genomes[7:8], 40.0, threads=1)
    for name in (*gacar.MEASUREMENTS, *gacar.RULE_MEASUREMENTS):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name), err_msg=name)
        np.testing.assert_array_equal(getattr(one, name)[7:8], getattr(alone, name), name)
    infractions = sum(int(getattr(one, n).sum() > 0) for n in gacar.RULE_MEASUREMENTS)
    assert infractions >= 2, "random drivers on a busy road break more than one rule"


def test_a_road_without_rules_measures_no_infraction():
    simulator = gacar.Simulator(gacar.generate_terrain(seed=2).track())
    genomes = np.random.default_rng(1).uniform(-1, 1, (50, 47)).astype(np.float32)
    result = simulator.evaluate(genomes, 20.0)
    for name in gacar.RULE_MEASUREMENTS:
        assert not getattr(result, name).any(), name


def test_tracks_with_rules_pickle_exactly(tmp_path):
    tiles = with_rule(2, limit="inf", stop="stop", crossing=[{"speed": 1.2, "wait": 1.0}])
    road = load_road(road_file(tmp_path, tiles))
    track = road.terrain.track(rules=road.rules)
    copy = pickle.loads(pickle.dumps(track))
    for name in ("limit_signs", "stop_lines", "pedestrians"):
        np.testing.assert_array_equal(getattr(copy.rules, name), getattr(track.rules, name))
    assert copy.rules.tolerance == track.rules.tolerance
    assert math.isinf(track.rules.limit_signs[0, 4])


def test_a_road_file_round_trips(tmp_path):
    terrain = gacar.generate_terrain(seed=11)
    road = Road(terrain, RuleSettings(crossings=1.0, lights=0.5).draw(terrain))
    path = tmp_path / "saved.json"
    save_road(path, road)
    again = load_road(path)
    assert again.rules == road.rules
    assert again.terrain.tiles == road.terrain.tiles
    np.testing.assert_array_equal(
        again.terrain.track(rules=again.rules).rules.pedestrians,
        road.terrain.track(rules=road.rules).rules.pedestrians,
    )


@pytest.mark.parametrize(
    ("tiles", "extra", "message"),
    [
        (with_rule(0, limit=50), {}, "first tile holds no rules"),
        (with_rule(2, limit=-5), {}, r"tiles\[2\].*speed limit"),
        (with_rule(2, stop="go"), {}, r"tiles\[2\].stop"),
        (with_rule(2, stop={"light": [1, 2]}), {}, r"tiles\[2\].stop.light"),
        (with_rule(2, stop={"light": [-1, 2, 3]}), {}, "light green"),
        (with_rule(2, crossing=[{"speed": 0, "wait": 1}]), {}, "pedestrian speed"),
        (with_rule(2, crossing=[{"speed": 1, "wait": 1, "age": 3}]), {}, "age"),
        (with_rule(2, colour="red"), {}, "colour"),
        ([*STRAIGHT_EAST[:2], {"label": "N", "cell": [2, 0]}], {}, "connect"),
        (STRAIGHT_EAST, {"tolerance": -2}, "tolerance"),
        (STRAIGHT_EAST, {"lanes": 2}, "lanes"),
        # The fuzz finding of a cell of 10**56 (math.dist's OverflowError), and its kin.
        ([*STRAIGHT_EAST[:2], {"label": "E", "cell": [10**56, 0]}], {}, r"tiles\[2\].cell"),
        ([*STRAIGHT_EAST[:2], {"label": "E", "cell": [2.0, 0]}], {}, "whole numbers"),
        ([*STRAIGHT_EAST[:2], {"label": "E", "cell": [True, 0]}], {}, "whole numbers"),
        ([*STRAIGHT_EAST[:2], {"label": "E", "cell": [-1, 0]}], {}, "from 0 to"),
    ],
)
def test_a_bad_road_file_is_one_line_naming_what_is_wrong(tmp_path, tiles, extra, message):
    with pytest.raises(RoadFileError, match=message) as error:
        load_road(road_file(tmp_path, tiles, **extra))
    assert "\n" not in str(error.value)


def test_a_crossing_on_a_turn_is_refused():
    terrain = gacar.generate_terrain(seed=0)
    turn = next(k for k, t in enumerate(terrain.tiles) if t.kind == "turn" and k > 0)
    tiles = [TileRules() for _ in terrain.tiles]
    tiles[turn] = TileRules(crossing=(Pedestrian(1.4, 2.0),))
    with pytest.raises(ValueError, match="is a turn"):
        Road(terrain, RoadRules(tuple(tiles)))
    with pytest.raises(ValueError, match="rules for 3 tiles"):
        Road(terrain, RoadRules((TileRules(),) * 3))


def test_files_that_are_not_road_files_are_refused(tmp_path):
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(RoadFileError, match="not a road file"):
        load_road(tmp_path / "x.json")
    with pytest.raises(RoadFileError, match="not a road file"):
        load_road(tmp_path)
    (tmp_path / "other.json").write_text(json.dumps({"format": "gacar-network", "version": 1}))
    with pytest.raises(RoadFileError, match="not a gacar road file"):
        load_road(tmp_path / "other.json")


def test_sensor_channels_add_their_inputs_and_bad_ones_are_named():
    sensors = gacar.SensorConfig(channels=["speed_limit", "stop_line"])
    assert sensors.channels == ["speed_limit", "stop_line"]
    assert sensors.inputs == 13 and gacar.SensorConfig().inputs == 6
    assert list(_core.SENSOR_CHANNELS) == ["speed_limit", "stop_line"]
    with pytest.raises(ValueError, match="sensor channels are"):
        gacar.SensorConfig(channels=["horn"])
    with pytest.raises(ValueError, match="twice"):
        gacar.SensorConfig(channels=["stop_line", "stop_line"])
    simulator = gacar.Simulator(gacar.generate_terrain(seed=1).track(), sensors=sensors,
                                layers=(13, 5, 2))  # fmt: skip
    genomes = np.zeros((3, simulator.genome_size), dtype=np.float32)
    assert len(simulator.evaluate(genomes, 1.0)) == 3


def test_core_rules_refuse_bad_values_by_name():
    with pytest.raises(ValueError, match="kind"):
        _core.Rules(stop_lines=[[0, 0, 0, 1, 3, 0, 0, 0, 0]])
    with pytest.raises(ValueError, match="crossing's pedestrians"):
        _core.Rules(stop_lines=[[0, 0, 0, 1, 2, 0, 1, 0, 0]])  # a crossing without any
    with pytest.raises(ValueError, match="whole numbers"):
        _core.Rules(stop_lines=[[0, 0, 0, 1, 2, 0.5, 1, 0, 0]])
    with pytest.raises(ValueError, match="speed limits"):
        _core.Rules(limit_signs=[[0, 0, 0, 1, 0]])
    with pytest.raises(ValueError, match="pedestrian speed"):
        _core.Rules(pedestrians=[[0, 0, 0, 1, -1, 1, 0, 0.3]])
    with pytest.raises(ValueError, match="within"):
        far = _core.Rules(limit_signs=[[1e9, 0, 0, 1, 5]])
        gacar.Track(rails=[[0, 0, 1, 0]], checkpoints=[[0, 0, 0, 1]], scores=[1], start=[0, 0, 0],
                    rules=far)  # fmt: skip
    assert Light(1, 1, 1).offset == 0.0


def test_gacar_terrain_draws_saves_and_reads_roads_with_rules(tmp_path, capsys):
    from gacar.cli import main

    png, road = tmp_path / "t.png", tmp_path / "road.json"
    args = ["terrain", "--seed", "3", "--rules", "--png", str(png), "--save", str(road)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "lights" in out and png.read_bytes()[:4] == b"\x89PNG"
    saved = load_road(road)
    terrain = gacar.generate_terrain(seed=3)
    assert saved.rules == RuleSettings().draw(terrain)
    assert saved.terrain.tiles == terrain.tiles
    assert main(["terrain", "--road", str(road)]) == 0
    assert "lights" in capsys.readouterr().out
    before = road.read_bytes()
    assert main(["terrain", "--seed", "4", "--save", str(road)]) == 2  # no --force
    assert "--force" in capsys.readouterr().err and road.read_bytes() == before
    assert main(["terrain", "--seed", "4", "--save", str(road), "--force"]) == 0
    assert all(t.empty for t in load_road(road).rules.tiles)  # no --rules: none
    assert main(["terrain", "--road", str(road), "--rules"]) == 2
    assert main(["terrain", "--road", str(tmp_path / "missing.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "no such road file" in err[-1]


def test_recorded_rays_are_the_rays_with_rule_channels_on(tmp_path):
    road = load_road(road_file(tmp_path, with_rule(2, stop={"light": [0, 0, 5]}, limit=30)))
    sensors = gacar.SensorConfig(channels=["speed_limit", "stop_line"])
    track = road.terrain.track(rules=road.rules)
    simulator = gacar.Simulator(track, sensors=sensors, layers=(13, 4, 2))
    genomes = np.random.default_rng(4).uniform(-1, 1, (3, simulator.genome_size))
    result = simulator.evaluate(genomes.astype(np.float32), 5.0, record=gacar.Record(5, rays=True))
    assert result.rays.shape[2] == 5
    probe = gacar.BatchSim(track, 1, sensors=sensors)
    for car in range(3):
        n = result.pose_lengths[car]
        for pose, rays in zip(result.poses[car, :n], result.rays[car, :n], strict=True):
            # No crossing on this road: what the rays see depends on the pose alone.
            probe._core.reset(starts=pose[None, :].astype(np.float64), indices=[0])
            np.testing.assert_allclose(rays, probe.ray_lengths()[0], atol=1e-3)
