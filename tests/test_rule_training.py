"""Training, storing, resuming, replaying and testing on roads with rules: a small
``gacar train --rules`` run end to end, its run file checked like any other, the test
system's obedience scores, and the settings refused by name."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

import gacar
from gacar.cli import main
from gacar.config import TerrainSettings, TrainConfig
from gacar.driving_score import (
    PEDESTRIAN_PENALTY,
    RED_LIGHT_PENALTY,
    STOP_SIGN_PENALTY,
    driving_score,
)
from gacar.fitness import Fitness
from gacar.rules import RULE_LAYERS, RuleSettings
from gacar.runs.codec import RunFileError, RunWriter, scan
from gacar.sensors import PAPER_RAYS
from gacar.simulator import MEASUREMENTS, RULE_MEASUREMENTS
from gacar.strategies import NEAT_DEFAULT_CONFIG, neat_default_text
from gacar.test_system import rule_following_driver, test_controller
from gacar.validation import DRIVING_SCORE_BAR

#: Trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

SMALL = ["--population", "12", "--roads", "5", "--candidates", "100",
         "--validation-terrains", "2", "--lifetime", "6", "--lifetime-step", "0"]  # fmt: skip


def train(folder: Path, generations: int, *extra: str) -> int:
    return main(["train", "--quiet", "--rules", *SMALL, "--generations", str(generations),
                 "--out", str(folder), *extra])  # fmt: skip


@pytest.fixture(scope="module")
def rule_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("rules")
    assert train(folder, 3) == 0
    return folder


def _write(path: Path, header: dict, records: list[dict]) -> Path:
    """A run file of these records, with valid checksums."""
    with RunWriter(path, header) as writer:
        for one in records:
            writer.append(one)
    return path


def test_a_rule_run_stores_its_rules_infractions_and_driving_scores(rule_run):
    run = gacar.load_run(rule_run)
    assert run.config.terrain.rules == RuleSettings()
    assert run.config.layers == RULE_LAYERS
    assert run.config.fitness == "rules+time"
    assert run.header["config"]["terrain"]["rules"] == RuleSettings().to_dict()
    for generation in run.generations:
        assert set(generation.measurements) == {*MEASUREMENTS, *RULE_MEASUREMENTS}
        score = generation.stats.validation
        assert score is not None and 0.0 <= score.driving_score <= 1.0
    summary = json.loads((rule_run / "summary.json").read_text())
    assert "driving_score" in summary["best_validation"]


def test_the_fitness_counts_the_infractions(rule_run):
    run = gacar.load_run(rule_run)
    last = run.generations[-1]
    per_road = []
    for k in range(len(last.terrain_seeds)):  # the mean over the generation's roads
        m = {name: values[k] for name, values in last.measurements.items()}
        penalties = (-50.0 * m["red_lights"] - 50.0 * m["stop_signs"]
                     - 100.0 * m["pedestrians_hit"] - 5.0 * m["speeding_time"])  # fmt: skip
        per_road.append(Fitness.preset("checkpoints-crash+time")(m) + penalties)
    assert len(per_road) == run.config.terrains == 2
    np.testing.assert_allclose(last.fitness, np.mean(per_road, axis=0), rtol=0, atol=1e-9)


def same(a: object, b: object) -> bool:
    """Equal values, arrays bit for bit (NaN included), mappings key by key."""
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.tobytes() == b.tobytes()
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    return a == b


def test_a_resumed_rule_run_equals_an_uninterrupted_one(rule_run, tmp_path):
    assert train(tmp_path, 2) == 0
    assert main(["train", "--quiet", "--resume", str(tmp_path), "--generations", "3"]) == 0
    resumed, whole = scan(tmp_path / "run.msgpack"), scan(rule_run / "run.msgpack")
    assert len(resumed.records) == len(whole.records) == 3
    for a, b in zip(resumed.records, whole.records, strict=True):
        a["stats"].pop("seconds"), b["stats"].pop("seconds")
        assert same(a, b)


def test_a_rule_run_replays_bit_for_bit(rule_run, capsys):
    assert main(["replay", str(rule_run), "--generation", "2"]) == 0
    assert "every measurement equals the run file" in capsys.readouterr().out


def test_the_test_system_scores_obedience(rule_run, capsys):
    assert main(["test", str(rule_run), "--rules", "--terrains", "3", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    for report in (document, document["baseline"]):
        scores = [row["driving_score"] for row in report["per_terrain"]]
        assert report["mean_driving_score"] == pytest.approx(np.mean(scores))
        assert set(report["infractions"]) >= {"pedestrians_hit", "red_lights", "stop_signs"}
        for row in report["per_terrain"]:
            i = row["infractions"]
            counts = [i[name] for name in ("pedestrians_hit", "red_lights", "stop_signs")]
            expected = driving_score(
                row["progress"], *counts, i["speeding_time"], row["alive_time"]
            )
            assert row["driving_score"] == pytest.approx(float(expected))
    assert document["baseline"]["driver"].startswith("rule-following")
    assert document["max_time"] == 240.0


def test_a_rule_network_is_refused_by_name_without_rules_and_the_other_way(rule_run, capsys):
    assert main(["test", str(rule_run), "--terrains", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "13 inputs" in err and "--rules" in err and "\n" not in err
    plain = rule_run.parent / "plain"
    assert main(["train", "--quiet", *SMALL, "--generations", "1", "--out", str(plain)]) == 0
    assert main(["test", str(plain), "--rules", "--terrains", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "10 inputs" in err and "without --rules" in err  # a new run's nine rays, the speed


def test_tampered_infractions_are_refused(rule_run, tmp_path):
    result = scan(rule_run / "run.msgpack", inflate=False)
    for name, value in [("red_lights", -1), ("pedestrians_hit", 2), ("speeding_time", 1e9)]:
        records = copy.deepcopy(result.records)
        records[-1]["measurements"][name][0, 0] = value
        path = _write(tmp_path / f"{name}.msgpack", result.header, records)
        with pytest.raises(RunFileError, match=f"measurement {name}"):
            gacar.load_run(path)


def test_tampered_rule_settings_in_the_header_are_refused(rule_run, tmp_path):
    result = scan(rule_run / "run.msgpack", inflate=False)
    header = copy.deepcopy(result.header)
    header["config"]["terrain"]["rules"]["lights"] = 2.0
    with pytest.raises(RunFileError, match="lights"):
        gacar.load_run(_write(tmp_path / "header.msgpack", header, result.records))


def test_a_run_without_rules_holds_no_rule_measurements(tmp_path):
    assert main(["train", "--quiet", *SMALL, "--generations", "1", "--out", str(tmp_path)]) == 0
    run = gacar.load_run(tmp_path)
    assert set(run.generations[0].measurements) == set(MEASUREMENTS)
    assert "rules" not in run.header["config"]["terrain"]
    assert run.generations[0].stats.validation.driving_score is None


RULED = {"rules": RuleSettings()}
#: A NEAT run of the fixed rule network's shape, its genomes of the shipped 6 inputs.
NEAT6 = {"strategy": "neat", "layers": RULE_LAYERS, "neat_config": NEAT_DEFAULT_CONFIG.read_text()}


@pytest.mark.parametrize(
    ("changes", "terrain", "message"),
    [
        ({"fitness": "checkpoint_score=1,red_lights=-5"}, {}, "red_lights are measured on roads"),
        ({"layers": (6, 5, 2)}, RULED, "13 inputs"),
        ({"layers": (13, 5, 2)}, {}, "6 inputs"),
        (NEAT6, RULED, r"num_inputs \(6\) must be the 13 inputs"),
        ({**NEAT6, "neat_config": neat_default_text(13)}, {}, "layers .* are the fixed network's"),
        ({}, {"rules": {"lights": -1}}, "lights must be a share"),
        ({}, {"rules": "busy"}, "RuleSettings, RoadRules or None"),
    ],
)
def test_bad_rule_configs_are_refused_by_name(changes, terrain, message):
    with pytest.raises(ValueError, match=message):  # cars of the paper's five rays
        TrainConfig(
            **{"rays": PAPER_RAYS, "layers": (6, 5, 2), **changes},
            terrain=TerrainSettings(**terrain),
        )


def test_with_rules_is_the_default_run_on_roads_with_rules():
    default = TrainConfig.with_rules()
    assert default.generations == 20 and default.fitness == "rules+time"
    assert default.imitate == "tuned_rule_following" and default.ga.mutation_scale == 0.2
    assert (default.terrains, default.validation_terrains) == (2, 100)
    assert (default.lifetime.initial, default.lifetime.step) == (240.0, 0.0)
    from gacar.cli import build_parser
    from gacar.commands.train import config_from_args

    args = build_parser().parse_args(["train", "--rules"])
    assert config_from_args(args) == default
    config = TrainConfig.with_rules(generations=7)
    assert config.terrain.rules == RuleSettings()
    assert config.layers == RULE_LAYERS and config.generations == 7
    assert config.sensors.inputs == RULE_LAYERS[0]
    assert TrainConfig.from_dict(config.to_dict()) == config


def test_the_driving_score_is_carlas_formula():
    assert driving_score(1.0, 0, 0, 0, 0.0, 50.0) == 1.0
    assert driving_score(0.5, 1, 2, 3, 10.0, 40.0) == pytest.approx(
        0.5 * PEDESTRIAN_PENALTY * RED_LIGHT_PENALTY**2 * STOP_SIGN_PENALTY**3 * 0.75
    )
    assert (PEDESTRIAN_PENALTY, RED_LIGHT_PENALTY, STOP_SIGN_PENALTY) == (0.5, 0.7, 0.8)
    assert driving_score(1.0, 0, 0, 0, 50.0, 50.0) == 0.0
    np.testing.assert_allclose(
        driving_score(np.array([1.0, 0.8]), [0, 1], [1, 0], [0, 0], [0.0, 0.0], [10.0, 0.0]),
        [0.7, 0.4],
    )


def test_the_rule_following_driver_obeys_on_unseen_roads():
    report = test_controller(rule_following_driver, terrains=6, rules=RuleSettings())
    assert report.completion_rate == 1.0
    totals = report.infraction_totals()
    assert totals["pedestrians_hit"]["total"] == 0
    assert totals["stop_signs"]["total"] == 0
    assert report.mean_driving_score > 0.9
    plain = test_controller(gacar.hand_written_driver, terrains=6, rules=RuleSettings())
    assert plain.mean_driving_score < report.mean_driving_score
    assert math.isclose(report.max_time, 240.0)


def test_the_shares_of_the_rules_are_options_that_imply_rules(tmp_path, capsys):
    folder = tmp_path / "busy"
    args = ["train", "--quiet", *SMALL, "--generations", "1", "--lights", "0.5",
            "--crossings", "1", "--out", str(folder)]  # fmt: skip
    assert main(args) == 0
    run = gacar.load_run(folder)
    assert run.config.terrain.rules == RuleSettings(lights=0.5, crossings=1.0)
    assert run.config.layers == RULE_LAYERS
    assert main(["train", "--resume", str(folder), "--generations", "2", "--lights", "0.1"]) == 2
    assert "drop --lights" in capsys.readouterr().err
    assert main(["train", "--quiet", *SMALL, "--lights", "2", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "lights must be a share in [0, 1], got 2.0" in err and "\n" not in err
    assert main(["terrain", "--seed", "3", "--lights", "1", "--stop-signs", "0"]) == 0
    assert "19 lights" in capsys.readouterr().out  # every entry after the first tile's


def test_gacar_test_drives_a_users_road_file(rule_run, tmp_path, capsys):
    road = tmp_path / "road.json"
    assert main(["terrain", "--seed", "3", "--rules", "--save", str(road)]) == 0
    capsys.readouterr()
    assert main(["test", str(rule_run), "--road", str(road), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["terrains"] == 1 and document["roads"] == 20
    assert document["rules"] == {"road": gacar.load_road(road).rules.counts()}
    assert document["baseline"]["driver"].startswith("rule-following")
    assert 0.0 <= document["mean_driving_score"] <= 1.0
    assert main(["test", str(rule_run), "--road", str(road), "--rules"]) == 2
    assert "own rules" in capsys.readouterr().err
    plain_road = tmp_path / "plain.json"
    assert main(["terrain", "--seed", "3", "--save", str(plain_road)]) == 0
    assert main(["test", str(rule_run), "--road", str(plain_road)]) == 2
    assert "a road without rules" in capsys.readouterr().err
    report = test_controller(gacar.hand_written_driver, road=gacar.load_road(plain_road))
    assert report.terrains == 1 and report.rules is None and report.max_time == 120.0


@pytest.fixture(scope="module")
def road_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A road file with rules (a hand-edited one: a stop sign put on tile 2) and a
    3-generation run trained on it alone."""
    folder = tmp_path_factory.mktemp("road")
    road = folder / "road.json"
    assert main(["terrain", "--seed", "5", "--rules", "--roads", "6", "--save", str(road)]) == 0
    document = json.loads(road.read_text())
    document["tiles"][2]["stop"] = "stop"
    road.write_text(json.dumps(document))
    run = folder / "run"
    small = ["--population", "12", "--generations", "3", "--lifetime", "30"]
    assert main(["train", "--quiet", "--road", str(road), *small, "--out", str(run)]) == 0
    return road, run


def test_a_run_trains_on_a_users_road_file_alone_with_its_rules(road_run):
    road_path, run_path = road_run
    road, run = gacar.load_road(road_path), gacar.load_run(run_path)
    assert run.terrain.tiles == road.terrain.tiles
    assert run.config.terrain.rules == road.rules  # the file's own, not drawn ones
    assert run.config.terrain.rules.tiles[2].stop == "stop"
    assert (run.config.terrains, run.config.new_terrains_every) == (1, 0)
    assert run.config.validation_terrains == 0 and run.config.layers == RULE_LAYERS
    assert all(g.terrain_seeds == (road.terrain.stats.seed,) for g in run.generations)


def test_a_road_run_replays_and_resumes_bit_for_bit(road_run, tmp_path, capsys):
    road_path, run_path = road_run
    assert main(["replay", str(run_path), "--generation", "2"]) == 0
    assert "every measurement equals the run file" in capsys.readouterr().out
    part = tmp_path / "part"
    small = ["--population", "12", "--generations", "2", "--lifetime", "30"]
    assert main(["train", "--quiet", "--road", str(road_path), *small, "--out", str(part)]) == 0
    assert main(["train", "--quiet", "--resume", str(part), "--generations", "3"]) == 0
    resumed, whole = scan(part / "run.msgpack"), scan(run_path / "run.msgpack")
    for a, b in zip(resumed.records, whole.records, strict=True):
        a["stats"].pop("seconds"), b["stats"].pop("seconds")
        assert same(a, b)


def test_road_rules_that_do_not_fit_the_header_road_are_refused(road_run, tmp_path):
    result = scan(road_run[1] / "run.msgpack", inflate=False)
    header = copy.deepcopy(result.header)
    header["config"]["terrain"]["rules"]["tiles"].pop()
    with pytest.raises(RunFileError, match="rules for 5 tiles on a road of 6 tiles"):
        gacar.load_run(_write(tmp_path / "short.msgpack", header, result.records))
    header = copy.deepcopy(result.header)
    header["config"]["terrain"]["rules"]["tiles"][1]["stop"] = "yield"
    with pytest.raises(RunFileError, match=r"tiles\[1\].stop"):
        gacar.load_run(_write(tmp_path / "yield.msgpack", header, result.records))


def test_a_road_without_rules_trains_the_plain_network(tmp_path):
    road = tmp_path / "plain.json"
    assert main(["terrain", "--seed", "5", "--roads", "6", "--save", str(road)]) == 0
    run = tmp_path / "run"
    small = ["--population", "12", "--generations", "1", "--lifetime", "10"]
    assert main(["train", "--quiet", "--road", str(road), *small, "--out", str(run)]) == 0
    loaded = gacar.load_run(run)
    # A new run's network: nine rays and the speed.
    assert loaded.config.terrain.rules is None and loaded.config.layers == (10, 5, 2)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--rules"], "--road FILE has its own rules"),
        (["--lights", "0.5"], "--road FILE has its own rules"),
        (["--terrains", "2"], "drop --terrains"),
        (["--validation-terrains", "3", "--roads", "9"], "drop --roads, --validation-terrains"),
    ],
)
def test_a_road_run_refuses_what_the_road_sets(road_run, tmp_path, capsys, extra, message):
    out = tmp_path / "run"
    assert main(["train", "--road", str(road_run[0]), *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_road_rules_are_only_for_a_run_on_that_road():
    road = gacar.rules.RoadRules((gacar.rules.TileRules(),) * 3)
    with pytest.raises(ValueError, match="for a run on that road alone"):
        TrainConfig.with_rules(terrain=TerrainSettings(rules=road))


def test_neat_grows_13_input_graphs_on_roads_with_rules(tmp_path, capsys):
    pytest.importorskip("neat")
    assert TrainConfig.with_rules(strategy="neat").imitate is None
    out = tmp_path / "neat"
    assert train(out, 2, "--strategy", "neat", "--population", "75") == 0
    run = gacar.load_run(out)
    assert run.config.strategy == "neat" and run.config.imitate is None
    assert "num_inputs = 13" in " ".join(run.config.neat_config.split())
    graphs = run.generations[-1].genomes
    assert isinstance(graphs, gacar.Graphs) and graphs.inputs == RULE_LAYERS[0]
    assert set(run.generations[-1].measurements) == {*MEASUREMENTS, *RULE_MEASUREMENTS}
    assert main(["replay", str(out), "--generation", "1"]) == 0
    assert "every measurement equals the run file" in capsys.readouterr().out
    network = gacar.load_network(out / "best_network.json")
    assert isinstance(network.genome, gacar.Graphs) and network.genome.inputs == 13
    assert main(["test", str(out), "--rules", "--terrains", "2", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["terrains"] == 2 and 0.0 <= document["mean_driving_score"] <= 1.0
    assert main(["test", str(out), "--terrains", "2"]) == 2
    assert "a network of 13 inputs, not the 6" in capsys.readouterr().err


def test_replay_drives_a_generation_on_a_road_file_and_shows_it(rule_run, road_run, capsys):
    road_path = road_run[0]
    assert main(["replay", str(rule_run), "--generation", "1", "--road", str(road_path)]) == 0
    out = capsys.readouterr().out
    assert f"12 cars driven on {road_path}" in out and "not checked" in out
    text = (rule_run / f"replay-1-{road_path.stem}.html").read_text()
    assert f"driven on {road_path}" in text and '"stop_lines"' in text
    run = gacar.load_run(rule_run)
    drive = gacar.runs.replay.drive_on_road(run, 1, gacar.load_road(road_path), "road")
    fitness = run.config.fitness_function()(drive.evaluation.measurements())
    assert drive.fitness.tobytes() == fitness.tobytes()  # this road's, not the stored one
    assert drive.fitness.tobytes() != run.generation(1).fitness.tobytes()


def test_replay_on_a_road_file_refuses_networks_of_other_inputs(rule_run, tmp_path, capsys):
    plain = tmp_path / "plain.json"
    assert main(["terrain", "--seed", "5", "--roads", "6", "--save", str(plain)]) == 0
    capsys.readouterr()
    assert main(["replay", str(rule_run), "--road", str(plain)]) == 2
    err = capsys.readouterr().err
    assert "networks of 13 inputs, not the 6 of cars on" in err and err.count("\n") == 1
    assert main(["replay", str(rule_run), "--road", str(plain), "--terrain", "1"]) == 2
    assert "--terrain picks a training terrain" in capsys.readouterr().err


def test_a_rule_run_keeps_its_bar_and_loads_the_generation_it_exported(rule_run):
    run = gacar.load_run(rule_run)
    assert run.header["config"]["driving_score_bar"] == DRIVING_SCORE_BAR
    summary = json.loads((rule_run / "summary.json").read_text())
    assert run.generation("best").stats.generation == summary["best_generation"]


def test_the_test_table_shows_four_decimals_of_the_driving_score(rule_run, capsys):
    # Networks and the rule-following driver differ in the fourth decimal (RESULTS.md).
    assert main(["test", str(rule_run), "--rules", "--terrains", "2", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert main(["test", str(rule_run), "--rules", "--terrains", "2"]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if "driving score" in line)
    network, baseline = document["mean_driving_score"], document["baseline"]["mean_driving_score"]
    assert row.split()[2:4] == [f"{network:.4f}", f"{baseline:.4f}"]
