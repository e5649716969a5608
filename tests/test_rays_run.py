"""The rays as a run setting (``TrainConfig.rays``, ``gacar train --rays``): a run of 7
rays trains, holds them in its header and its best network, resumes bit for bit, and
``gacar test`` drives its network with them; a run of the paper's five rays keeps the
header and the network file it always had, and a new run's nine are held as any other."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from small_runs import SMALL

import gacar
from gacar import _core
from gacar.cli import main
from gacar.commands.test import network_to_test
from gacar.config import TrainConfig
from gacar.imitation import teacher_of
from gacar.runs.frames import scan
from gacar.runs.load import load_run
from gacar.sensors import RaySettings
from gacar.terrain import generate_terrain
from gacar.test_system import hand_written_driver
from gacar.trainer import Trainer

#: The rays of the run below: the paper's five and two at +-20 degrees, of 60 m.
SEVEN = RaySettings((-90.0, -45.0, -20.0, 0.0, 20.0, 45.0, 90.0), 60.0)
#: ``gacar train``'s options of a small run with them (12 cars on 5-tile roads).
SMALL_RUN = ["train", "--quiet", "--population", "12", "--roads", "5", "--candidates", "100",
             "--validation-terrains", "2", "--lifetime", "4", "--lifetime-step", "2",
             "--rays", "-90,-45,-20,0,20,45,90", "--ray-range", "60"]  # fmt: skip
#: ``gacar test``'s options of a small test.
SMALL_TEST = ["--terrains", "3", "--roads", "5", "--candidates", "100", "--json"]
SMALL_ROADS = {"terrains": 3, "roads": 5, "candidates": 100}


@pytest.fixture(scope="module")
def rays_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder of a 3-generation run of :data:`SEVEN` rays."""
    folder = tmp_path_factory.mktemp("rays") / "run"
    assert main([*SMALL_RUN, "--generations", "3", "--out", str(folder)]) == 0
    return folder


def test_a_run_of_seven_rays_holds_them_in_its_header_and_senses_them(rays_run):
    header = scan(rays_run / "run.msgpack").header["config"]
    assert header["rays"] == {"angles": [-90.0, -45.0, -20.0, 0.0, 20.0, 45.0, 90.0],
                              "range": 60.0}  # fmt: skip
    assert header["layers"] == [8, 5, 2]  # 7 rays and the speed
    run = load_run(rays_run)
    assert run.config.rays == SEVEN and run.config.layers == (8, 5, 2)
    simulator = Trainer(run.config).simulators(0)[0]
    np.testing.assert_allclose(np.degrees(simulator.sensors.angles), SEVEN.angles, atol=1e-5)
    assert simulator.sensors.range == 60.0


def test_its_best_network_file_holds_the_rays(rays_run):
    document = json.loads((rays_run / "best_network.json").read_text())
    assert document["version"] == 2 and document["rays"] == SEVEN.to_dict()
    network = gacar.load_network(rays_run / "best_network.json")
    assert network.rays == SEVEN and network.layers == (8, 5, 2)


def test_a_resumed_run_of_seven_rays_equals_the_whole_one(rays_run, tmp_path):
    part = tmp_path / "part"
    assert main([*SMALL_RUN, "--generations", "2", "--out", str(part)]) == 0
    assert main(["train", "--quiet", "--resume", str(part), "--generations", "3"]) == 0
    whole, resumed = load_run(rays_run), load_run(part)
    assert resumed.config.rays == SEVEN  # the header keeps the config the run started with
    assert replace(resumed.config, generations=3) == whole.config
    assert len(resumed.generations) == len(whole.generations) == 3
    for a, b in zip(whole.generations, resumed.generations, strict=True):
        assert a.genomes.tobytes() == b.genomes.tobytes()
        assert a.fitness.tobytes() == b.fitness.tobytes()


def test_gacar_test_drives_the_run_and_its_network_file_with_their_rays(rays_run, capsys):
    assert main(["test", str(rays_run), *SMALL_TEST, "--no-baseline"]) == 0
    from_run = json.loads(capsys.readouterr().out)
    assert main(["test", str(rays_run / "best_network.json"), *SMALL_TEST, "--no-baseline"]) == 0
    from_file = json.loads(capsys.readouterr().out)
    genome, layers, _, rays = network_to_test(rays_run)
    assert rays == SEVEN
    report = gacar.test_network(genome, layers, **SMALL_ROADS, rays=SEVEN)
    expected = json.loads(json.dumps(report.to_dict()))
    assert from_run["rays"] == SEVEN.to_dict()
    assert {k: v for k, v in from_run.items() if k != "network"} == expected
    assert {k: v for k, v in from_file.items() if k != "network"} == expected
    # The rays matter: the same network sensing 40 m instead drives otherwise.
    shorter = gacar.test_network(genome, layers, **SMALL_ROADS, rays=RaySettings(SEVEN.angles))
    assert shorter.results != report.results


def test_the_baseline_beside_a_seven_ray_network_drives_with_the_default_rays(rays_run, capsys):
    assert main(["test", str(rays_run), *SMALL_TEST]) == 0
    baseline = json.loads(capsys.readouterr().out)["baseline"]
    alone = gacar.test_controller(hand_written_driver, **SMALL_ROADS).to_dict()
    assert "rays" not in baseline
    assert {k: v for k, v in baseline.items() if k != "driver"} == json.loads(json.dumps(alone))


def test_a_network_of_other_inputs_than_its_rays_is_one_line(rays_run, tmp_path, capsys):
    network = gacar.load_network(rays_run / "best_network.json")
    path = tmp_path / "five.json"
    with pytest.raises(gacar.NetworkFileError, match=r"must be 6 .* got 8"):
        gacar.save_network(path, network.genome, network.layers)  # 8 inputs, the paper's rays
    # The same file written by hand: its rays dropped, as a version-1 file of five.
    document = json.loads((rays_run / "best_network.json").read_text())
    del document["rays"]
    document["version"] = 1
    path.write_text(json.dumps(document))
    assert main(["test", str(path), *SMALL_TEST]) == 2
    err = capsys.readouterr().err
    assert "layers' first (the inputs) must be 6 (the cars' sensors) or 13" in err
    assert len(err.strip().splitlines()) == 1


def test_a_run_of_the_papers_five_keeps_its_header_and_a_new_one_holds_its_nine():
    five = replace(SMALL, rays=RaySettings(), layers=(6, 5, 2))
    assert "rays" not in five.to_dict()
    assert TrainConfig.from_dict(five.to_dict()) == five
    nine = TrainConfig.from_dict(SMALL.to_dict())
    assert nine == SMALL and nine.rays.count == 9 and nine.layers == (10, 5, 2)


def test_the_default_network_file_is_version_1_whatever_says_the_default(tmp_path):
    genome = np.linspace(-1, 1, gacar.genome_size((6, 5, 2)), dtype=np.float32)
    gacar.save_network(tmp_path / "plain.json", genome, (6, 5, 2), {"a": 1})
    gacar.save_network(tmp_path / "given.json", genome, (6, 5, 2), {"a": 1}, RaySettings())
    plain = (tmp_path / "plain.json").read_bytes()
    assert (tmp_path / "given.json").read_bytes() == plain
    assert json.loads(plain)["version"] == 1 and b"rays" not in plain


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--rays", "1,1"], "--rays: ray angles must differ from each other"),
        (["--rays=-90,ahead"], "--rays: ray angle 'ahead' is not a number of degrees"),
        (["--rays", "0"], "--rays: ray angles must be 1 to 64"),
        (["--rays", "65"], "--rays: ray angles must be 1 to 64"),
        (["--rays=-200,0"], "--rays: ray angles must be 1 to 64 numbers of degrees in"),
        (["--ray-range", "0"], "--ray-range: ray range must be a number of metres above 0"),
        (["--ray-range", "inf"], "--ray-range: ray range must be a number of metres above 0"),
        (["--rays", "3", "--imitate", "hand_written"], "imitate (--imitate) 'hand_written'"),
        (
            ["--ray-range", "60", "--imitate", "hand_written"],
            "rays -90,-45,-30,-15,0,15,30,45,90 of 60",
        ),
        (
            ["--paper", "--ray-range", "60", "--imitate", "hand_written"],
            "rays -90,-45,0,45,90 of 60",
        ),
    ],
)
def test_bad_rays_are_one_line_naming_the_option(tmp_path, capsys, options, message):
    assert main(["train", "--quiet", *options, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_resume_refuses_the_rays(rays_run, capsys):
    for option in (["--rays", "3"], ["--ray-range", "50"]):
        assert main(["train", "--resume", str(rays_run), *option]) == 2
        assert f"drop {option[0]}" in capsys.readouterr().err


def test_a_count_of_rays_spreads_them_and_sizes_the_first_layer(tmp_path):
    from gacar.cli import build_parser
    from gacar.commands.train import config_from_args

    args = build_parser().parse_args(["train", "--rays", "7", "--ray-range", "80"])
    config = config_from_args(args)
    assert config.rays == RaySettings((-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0), 80.0)
    assert config.layers == (8, 5, 2)
    args = build_parser().parse_args(["train", "--rules", "--rays", "7"])
    ruled = config_from_args(args)
    # 7 rays, the speed and the 7 rule inputs; the teacher reads the paper's five, which
    # these rays lack: the run starts from random genomes.
    assert ruled.layers == (15, 8, 2) and ruled.imitate is None


@pytest.mark.parametrize(
    ("options", "angles", "layers"),
    [
        ([], (-90, -45, -30, -15, 0, 15, 30, 45, 90), (10, 5, 2)),  # a new run's nine
        (["--ray-range", "60"], (-90, -45, -30, -15, 0, 15, 30, 45, 90), (10, 5, 2)),
        (["--paper"], (-90, -45, 0, 45, 90), (6, 5, 2)),
        (["--paper", "--ray-range", "60"], (-90, -45, 0, 45, 90), (6, 5, 2)),
        (["--rules"], (-90, -45, 0, 45, 90), (13, 8, 2)),
        (["--rays", "-90,-45,0,45,90"], (-90, -45, 0, 45, 90), (6, 5, 2)),
        (["--paper", "--rays", "3"], (-90, 0, 90), (4, 5, 2)),
    ],
)
def test_gacar_train_senses_the_rays_of_the_run_it_starts(options, angles, layers):
    from gacar.cli import build_parser
    from gacar.commands.train import config_from_args

    config = config_from_args(build_parser().parse_args(["train", *options]))
    metres = 60.0 if "--ray-range" in options else 40.0
    assert config.rays == RaySettings(angles, metres) and config.layers == layers


def test_a_resumed_run_of_the_papers_five_keeps_them(tmp_path):
    # A --paper run's header holds no rays, as every header before the setting: it
    # resumes with the paper's five, not a new run's nine.
    folder = tmp_path / "paper"
    small = ["--population", "12", "--roads", "5", "--candidates", "100", "--lifetime", "4"]
    assert main(["train", "--quiet", "--paper", *small, "--generations", "1",
                 "--out", str(folder)]) == 0  # fmt: skip
    assert "rays" not in scan(folder / "run.msgpack").header["config"]
    assert main(["train", "--quiet", "--resume", str(folder), "--generations", "2"]) == 0
    run = load_run(folder)
    assert len(run.generations) == 2
    assert run.config.rays == RaySettings() and run.config.layers == (6, 5, 2)
    assert run.generations[-1].genomes.shape == (12, gacar.genome_size((6, 5, 2)))


def test_rules_with_the_papers_five_among_the_rays_keep_their_teacher():
    rays = RaySettings(SEVEN.angles)  # of 40 m
    config = TrainConfig.with_rules(rays=rays)
    assert config.imitate == "tuned_rule_following" and config.layers == (15, 8, 2)
    assert TrainConfig.with_rules(rays=SEVEN).imitate is None  # 60 m: not the teacher's


def test_the_teacher_reads_the_papers_five_among_other_rays():
    # A car sensing SEVEN's angles at 40 m reads at columns 0, 1, 3, 5, 6 what a car of
    # the paper's five rays reads: the taught driver drives it as the hand-written one drives.
    track = generate_terrain(seed=3, roads=5, candidates=100).track()
    seven = gacar.BatchSim(track, 1, sensors=RaySettings(SEVEN.angles).config(), max_time=20.0)
    five = gacar.BatchSim(track, 1, sensors=_core.SensorConfig(), max_time=20.0)
    taught = teacher_of("hand_written", RaySettings(SEVEN.angles))
    seen_seven, seen_five = seven.reset(), five.reset()
    np.testing.assert_array_equal(seen_seven[:, [0, 1, 3, 5, 6, 7]], seen_five)
    done = False
    steps = 0
    while not done:
        seen_seven, _, _ = seven.step(taught(seen_seven))
        seen_five, measured, finished = five.step(hand_written_driver(seen_five))
        np.testing.assert_array_equal(seen_seven[:, [0, 1, 3, 5, 6, 7]], seen_five)
        done = bool(finished[0])
        steps += 1
    assert steps > 50 and measured.checkpoints_passed[0] > 0


def test_neat_takes_the_rays_input_count():
    pytest.importorskip("neat")
    config = TrainConfig(strategy="neat", rays=SEVEN, layers=(8, 5, 2))
    assert "num_inputs = 8" in " ".join(config.neat_config.split())
    six = re.sub(r"(?m)^num_inputs\s*=.*$", "num_inputs = 6", config.neat_config)
    with pytest.raises(ValueError, match=r"num_inputs \(6\) must be the 8 inputs of .* 7 rays"):
        replace(config, neat_config=six)
    with pytest.raises(ValueError, match=r"leave them \(8, 5, 2\)"):
        replace(config, layers=(6, 5, 2))
