"""NEAT runs end to end: ``gacar train --strategy neat``, graph networks in run files and
network files, and ``gacar test``/``replay``/``plot`` on them (``--resume`` bit for bit:
test_strategy_training)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mutations import set_at
from small_runs import NEAT, POPULATION, neat_text, record, same_networks

from gacar.cli import main
from gacar.config import TrainConfig
from gacar.ga import GAConfig
from gacar.network_file import NetworkFileError, load_network, save_network
from gacar.networks import member
from gacar.runs.codec import RunFileError, RunWriter, scan
from gacar.runs.load import load_run
from gacar.runs.replay import replay_generation
from gacar.sensors import PAPER_RAYS
from gacar.simulator import Graphs
from gacar.strategies import NEAT_DEFAULT_CONFIG, neat_default_text
from gacar.test_system import test_network as drive_test
from gacar.trainer import Trainer

neat_strategy = pytest.importorskip("gacar.strategies.neat")

#: Trains runs and starts gacar in subprocesses: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow


def write_run_file(path, header: dict, records: list[dict]) -> None:
    """A run file of ``header`` and ``records``, as the trainer writes one."""
    writer = RunWriter(path, header)
    for r in records:
        writer.append(r)
    writer.close()


def test_a_neat_config_is_stored_with_the_run_and_its_pop_size_is_the_population():
    data = NEAT.to_dict()
    assert data["strategy"] == "neat" and data["neat_config"] == NEAT.neat_config
    assert TrainConfig.from_dict(data) == NEAT
    with pytest.raises(ValueError, match=r"population \(75\) must be the NEAT config's pop_size"):
        replace(NEAT, ga=GAConfig())
    with pytest.raises(ValueError, match="neat_config is for strategy 'neat'"):
        replace(NEAT, strategy="ga")
    with pytest.raises(ValueError, match=r"\[DefaultGenome\] num_outputs must be 2"):
        replace(NEAT, neat_config=neat_text(num_outputs="3"))
    shipped = TrainConfig(strategy="neat")  # the shipped config, 75 cars, stored as text
    assert shipped.neat_config == neat_default_text(10)  # a new run's 10 inputs
    assert TrainConfig.from_dict(shipped.to_dict()) == shipped
    # The paper's five rays: the shipped file's text, as it always was.
    five = TrainConfig(strategy="neat", rays=PAPER_RAYS, layers=(6, 5, 2))
    assert five.neat_config == NEAT_DEFAULT_CONFIG.read_text()
    with pytest.raises(ValueError, match="NEAT grows its own"):
        replace(NEAT, layers=(6, 8, 2))


def test_neat_trains_graph_networks_and_the_run_file_holds_them(tmp_path):
    trainer = record(NEAT, tmp_path / "run.msgpack")
    assert isinstance(trainer.genomes, Graphs) and len(trainer.genomes) == POPULATION
    assert max(trainer.genomes.nodes) > 2  # grown past the 6-2 start
    run = load_run(tmp_path / "run.msgpack")
    assert [g.stats for g in run.generations] == trainer.history
    best = run.generation("best")
    assert isinstance(best.genomes, Graphs)
    assert same_networks(member(best.genomes, best.stats.best_car), trainer.best_genome)
    # The stored graphs drive as they did: replay re-simulates them bit for bit.
    replay = replay_generation(run, "best")
    assert replay.evaluation.agent_steps > 0
    again = Trainer(replace(NEAT, threads=1))
    again.run()
    assert again.history == trainer.history  # seeded: the threads change nothing


def test_a_damaged_graph_in_a_run_file_is_refused_naming_the_generation(tmp_path):
    record(replace(NEAT, generations=2), tmp_path / "run.msgpack")
    scanned = scan(tmp_path / "run.msgpack")
    for change, message in [
        (lambda g: g["slot"].__setitem__(0, 10_000), "reads slot 10000"),
        (lambda g: g.__setitem__("nodes", g["nodes"][:-1]), "nodes of 12 graphs"),
        (lambda g: g["weight"].__setitem__(0, np.nan), "finite float32"),
        (lambda g: g["activation"].__setitem__(0, 9), "activations 0 to 3"),
    ]:
        records = [dict(r) for r in scanned.records]
        genomes = {k: v.copy() if isinstance(v, np.ndarray) else v
                   for k, v in records[1]["genomes"].items()}  # fmt: skip
        change(genomes)
        records[1]["genomes"] = genomes
        path = tmp_path / "damaged.msgpack"
        path.unlink(missing_ok=True)
        write_run_file(path, scanned.header, records)
        with pytest.raises(RunFileError, match=f"generation 1: .*{message}"):
            load_run(path)


def test_a_graph_network_file_round_trips_and_refuses_tampering(tmp_path):
    strategy = neat_strategy.NEAT(neat_text(), seed=4)
    for _ in range(4):
        strategy.ask()
        strategy.tell(np.arange(POPULATION, dtype=float))
    graph = member(strategy.ask(), 5)
    save_network(tmp_path / "net.json", graph, (), {"generation": 3}, NEAT.rays)
    network = load_network(tmp_path / "net.json")
    assert same_networks(network.genome, graph) and network.meta == {"generation": 3}
    assert network.rays == NEAT.rays  # a new run's nine: 10 inputs
    rows = np.random.default_rng(1).random((64, 10), dtype=np.float32)
    assert network.genome.activate(rows).tobytes() == graph.activate(rows).tobytes()
    document = json.loads((tmp_path / "net.json").read_text())
    document["graph"]["nodes"][0]["bias"] += 0.5
    (tmp_path / "bad.json").write_text(json.dumps(document))
    with pytest.raises(NetworkFileError, match="sha256"):
        load_network(tmp_path / "bad.json")
    del document["sha256"]
    document["graph"]["nodes"][0]["links"] = [[len(document["graph"]["nodes"]) + 10, 1.0]]
    (tmp_path / "bad.json").write_text(json.dumps(document))
    with pytest.raises(NetworkFileError, match="feed-forward"):
        load_network(tmp_path / "bad.json")
    document["graph"]["nodes"][0]["links"] = [[0, "1.0"]]
    (tmp_path / "bad.json").write_text(json.dumps(document))
    with pytest.raises(NetworkFileError, match=r"graph.nodes\[0\].links\[0\]\[1\] is a string"):
        load_network(tmp_path / "bad.json")


def test_gacar_train_strategy_neat_from_the_command_line(tmp_path, capsys):
    config = tmp_path / "neat.ini"
    config.write_text(neat_text())
    out = tmp_path / "run"
    args = ["train", "--quiet", "--generations", "3", "--roads", "5", "--candidates", "100",
            "--terrain-seed", "1", "--validation-terrains", "2", "--strategy", "neat",
            "--neat-config", str(config), "--record-outputs", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    run = load_run(out)
    assert run.config.strategy == "neat" and run.config.ga.population == POPULATION
    assert run.config.neat_config == config.read_text()
    best = run.generation("best")
    network = load_network(out / "best_network.json")
    assert same_networks(network.genome, member(best.genomes, best.stats.best_car))
    # The run and its exported network test the same, and the network file tests as one.
    report = drive_test(network.genome, terrains=3, roads=5, candidates=100, rays=network.rays)
    capsys.readouterr()
    for source in (out, out / "best_network.json"):
        assert main(["test", str(source), "--terrains", "3", "--roads", "5",
                     "--candidates", "100", "--json", "--no-baseline"]) == 0  # fmt: skip
        tested = json.loads(capsys.readouterr().out)
        assert tested["completion_rate"] == report.completion_rate
        assert tested["mean_progress"] == report.mean_progress
    assert main(["plot", str(out), "--out", str(tmp_path / "charts")]) == 0
    assert (tmp_path / "charts" / "network_size.png").stat().st_size > 0
    assert not (out / "network_size.png").exists() or (out / "network_size.png").stat().st_size
    assert main(["replay", str(out), "--html", str(tmp_path / "view.html")]) == 0
    assert "from the genomes and from the stored outputs" in capsys.readouterr().out
    assert main(["train", "--quiet", "--resume", str(out), "--generations", "4"]) == 0
    assert len(load_run(out).generations) == 4


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--neat-config", "{bad}"], "bad.ini: Error interpreting config item 'conn_add_prob'"),
        (["--neat-config", "{missing}"], "missing.ini: no such NEAT config"),
        (["--neat-config", "{fifo}"], "fifo.ini: a special file (a device, a pipe)"),
        (["--neat-config", "{good}", "--population", "20"], "pop_size (12): give --population 12"),
        (["--neat-config", "{good}", "--strategy", "ga"], "--neat-config is the config of"),
    ],
)
def test_neat_settings_that_cannot_work_are_one_line_and_no_run(tmp_path, capsys, extra, message):
    (tmp_path / "bad.ini").write_text(neat_text(conn_add_prob="often"))
    (tmp_path / "good.ini").write_text(neat_text())
    os.mkfifo(tmp_path / "fifo.ini")  # read, it would wait for a writer for ever
    names = {"bad": tmp_path / "bad.ini", "good": tmp_path / "good.ini",
             "missing": tmp_path / "missing.ini", "fifo": tmp_path / "fifo.ini"}  # fmt: skip
    extra = [e.format(**names) for e in extra]
    out = tmp_path / "run"
    args = ["train", "--quiet", "--generations", "2", "--strategy", "neat", *extra,
            "--out", str(out)]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_without_neat_python_training_names_the_extra_and_runs_still_test(
    monkeypatch, capsys, tmp_path
):
    record(replace(NEAT, generations=2), tmp_path / "neat" / "run.msgpack")
    monkeypatch.setitem(sys.modules, "neat", None)  # import neat now fails
    monkeypatch.delitem(sys.modules, "gacar.strategies.neat")
    monkeypatch.delitem(sys.modules, "gacar.strategies.neat_graph", raising=False)
    assert main(["train", "--quiet", "--strategy", "neat", "--out", str(tmp_path / "r")]) == 2
    assert 'pip install "gacar[neat]"' in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
    test = ["--terrains", "2", "--roads", "5", "--candidates", "100", "--no-baseline"]
    assert main(["test", str(tmp_path / "neat"), *test]) == 0
    assert main(["replay", str(tmp_path / "neat")]) == 0
    assert main(["train", "--quiet", "--resume", str(tmp_path / "neat")]) == 2
    assert 'pip install "gacar[neat]"' in capsys.readouterr().err


@pytest.mark.parametrize(
    ("changes", "messages"),
    [
        # Many tiny species: neat-python cannot give each of them min_species_size cars.
        ({"compatibility_threshold": "0.5"}, ["cannot breed generation", "min_species_size"]),
        (
            {"reset_on_extinction": "false", "max_stagnation": "1", "species_elitism": "0"},
            ["every species went extinct", "reset_on_extinction"],
        ),
    ],
    ids=["species minimum", "extinction"],
)
def test_a_neat_config_that_cannot_breed_stops_the_run_in_one_line(
    tmp_path, capsys, changes, messages
):
    config = tmp_path / "neat.ini"
    config.write_text(neat_text(**changes))
    args = ["train", "--quiet", "--generations", "8", "--roads", "5", "--candidates", "100",
            "--terrain-seed", "1", "--strategy", "neat", "--neat-config", str(config),
            "--out", str(tmp_path / "run")]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert all(m in err for m in messages) and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize(
    "change",
    [
        set_at(("genomes", 0, "connections", 0, 2), "x"),  # a weight that is text
        set_at(("genomes", 0, "nodes", 0, 0), "k"),  # a node key neat-python cannot find
        set_at(("genomes", 0, "nodes", 0, 3), "softmax"),  # an activation it does not know
        lambda s: s["random"].__setitem__("words", s["random"]["words"][:5]),
        # Records hold no config text (the header's is the run's); an old record carrying
        # another config's text is refused.
        lambda s: s.__setitem__("config", neat_text(pop_size="20")),
    ],
    ids=["weight text", "node key", "activation", "random state", "other config"],
)
def test_a_damaged_neat_state_is_one_line_on_resume(tmp_path, capsys, change):
    record(replace(NEAT, generations=2), tmp_path / "run.msgpack")
    scanned = scan(tmp_path / "run.msgpack")
    records = [dict(r) for r in scanned.records]
    state = json.loads(json.dumps(records[-1]["strategy_state"]))  # a deep copy
    change(state)
    records[-1]["strategy_state"] = state
    folder = tmp_path / "damaged"
    folder.mkdir()
    write_run_file(folder / "run.msgpack", scanned.header, records)
    assert main(["train", "--quiet", "--resume", str(folder), "--generations", "3"]) == 2
    err = capsys.readouterr().err
    assert "generation 1's neat state is damaged" in err, err
    assert len(err.strip().splitlines()) == 1
    assert len(load_run(folder).generations) == 2  # nothing lost, nothing added


def test_the_neat_python_loop_example_runs():
    example = Path(__file__).parents[1] / "examples" / "neat_python_loop.py"
    done = subprocess.run(
        [sys.executable, str(example), "--generations", "2", "--terrains", "2"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "generation   1: best" in done.stdout and "hand-written driver: " in done.stdout
