"""Values of a run file that must agree, agree: each generation's fitness is the one its
measurements and the config give, bit for bit, and every measurement is one the
simulation core can give.

Genuine files of every mode and strategy load (the recomputed fitness is the stored one);
files tampered with the codec's own writer, so that every checksum is valid and every
other value is made consistent with the change (fitness, stats, best car, lifetime),
are refused naming the file, the generation and the value, by ``load_run`` and by every
command that reads a run, which leave the file as it was.
"""

from __future__ import annotations

import copy
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from small_runs import SMALL, neat_text, record

from gacar._core import STEPS_PER_SECOND, steps_in
from gacar.cli import main
from gacar.fitness import RULE_TERMS, TERMS, Fitness, panel_fitness
from gacar.ga import GAConfig
from gacar.lifetime import LifetimeSchedule
from gacar.runs.codec import RunFileError, RunWriter, scan
from gacar.runs.load import load_run, read_header
from gacar.runs.schema import GenerationStats, stored_generations

#: Trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

BASE = ["train", "--quiet", "--population", "12", "--roads", "5", "--candidates", "100",
        "--validation-terrains", "2", "--lifetime", "20"]  # fmt: skip
#: Every term, so that every measurement counts.
#: Every term a run on roads without rules measures.
EVERY_TERM = ",".join(
    f"{term}={k + 1.5!r}" for k, term in enumerate(TERMS) if term not in RULE_TERMS
)

#: Genuine runs: the CLI's options of each mode, panel fitness and strategy.
GENUINE = {
    "ga": ["--generations", "12", "--record-outputs"],
    "paper": ["--paper", "--generations", "8", "--lifetime", "15"],
    "efficiency": ["--mode", "efficiency", "--generations", "8"],
    "panel mean": ["--terrains", "3", "--new-terrains-every", "2", "--generations", "6"],
    "panel min": ["--terrains", "3", "--new-terrains-every", "2", "--generations", "6",
                  "--panel-fitness", "min", "--record-outputs"],
    "every term": ["--terrains", "9", "--new-terrains-every", "3", "--generations", "4",
                   "--fitness", EVERY_TERM],
    "cmaes": ["--strategy", "cmaes", "--generations", "5"],
    "neat": ["--strategy", "neat", "--generations", "5"],
}  # fmt: skip


@pytest.fixture(scope="module", params=[*GENUINE, "one car"])
def genuine(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> tuple[str, Path]:
    """The kind and the run file of one genuine run."""
    kind = request.param
    folder = tmp_path_factory.mktemp("genuine")
    if kind == "one car":  # one car on nine terrains: sums of one element
        lone = GAConfig(population=1, elites=1)
        config = replace(SMALL, ga=lone, validation_terrains=0, terrains=9,
                         new_terrains_every=2, generations=4, fitness=EVERY_TERM)  # fmt: skip
        record(config, folder / "run.msgpack")
        return kind, folder / "run.msgpack"
    options = GENUINE[kind]
    if kind == "neat":
        (folder / "neat.ini").write_text(neat_text(node_add_prob="0.6"))
        options = [*options, "--neat-config", str(folder / "neat.ini")]
    assert main([*BASE, *options, "--out", str(folder / "run")]) == 0
    return kind, folder / "run" / "run.msgpack"


def _trainers_fitness(fitness: Fitness, measurements: dict, how: str) -> np.ndarray:
    """A generation's fitness computed as :meth:`gacar.trainer.Trainer.step` computes it:
    one call per terrain, then the panel's mean or minimum over the terrains."""
    terrains = len(next(iter(measurements.values())))
    per_terrain = np.stack(
        [fitness({name: values[k] for name, values in measurements.items()}) for k in
         range(terrains)]
    )  # fmt: skip
    return per_terrain.mean(axis=0) if how == "mean" else per_terrain.min(axis=0)


def test_every_genuine_run_loads_with_the_fitness_its_measurements_give(genuine):
    kind, path = genuine
    run = load_run(path)
    config = run.config
    fitness = config.fitness_function()
    for generation in run.generations:
        mine = _trainers_fitness(fitness, generation.measurements, config.panel_fitness)
        assert mine.tobytes() == generation.fitness.tobytes()
    # The drives on the header's terrain also meet its exact checkpoints and scores.
    schedule = config.lifetime.schedule()
    stored_generations(run.records, config, str(path), schedule, run.terrain)
    finished = sum(g.stats.finished for g in run.generations)
    completed = sum(g.stats.completed for g in run.generations)
    if kind == "ga":  # finishes are checked too: at the end of the road ...
        assert finished > 0 and completed == finished
    if kind == "efficiency":  # ... and at the mid-track finish line
        assert finished > 0 and completed == 0


@pytest.mark.parametrize("terrains", [1, 2, 3, 8, 9, 16])
@pytest.mark.parametrize("cars", [1, 2, 3, 12])
@pytest.mark.parametrize("how", ["mean", "min"])
def test_many_generations_at_once_are_scored_as_one_at_a_time(terrains, cars, how):
    rng = np.random.default_rng(terrains * 100 + cars)
    shape = (5, terrains, cars)
    measurements = {name: rng.standard_normal(shape) * 10.0 ** rng.integers(-3, 4, shape)
                    for name in TERMS if name not in ("crash", "inverse_finish_time")}  # fmt: skip
    measurements["crashed"] = rng.random(shape) < 0.5
    measurements["finish_time"] = np.where(rng.random(shape) < 0.5, np.nan, rng.random(shape))
    fitness = Fitness({term: float(rng.standard_normal()) for term in TERMS})
    together = fitness.on_panels(measurements, how)
    for n in range(shape[0]):
        alone = _trainers_fitness(fitness, {k: v[n] for k, v in measurements.items()}, how)
        assert together[n].tobytes() == alone.tobytes()


def test_the_panel_fitness_is_the_mean_or_the_min():
    per_terrain = np.array([[1.0, 4.0], [3.0, -2.0]])
    assert panel_fitness(per_terrain, "mean").tolist() == [2.0, 1.0]
    assert panel_fitness(per_terrain, "min").tolist() == [1.0, -2.0]
    with pytest.raises(ValueError, match="mean, min"):
        panel_fitness(per_terrain, "max")


# --- tampered files ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def tamper_base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A racing run without validation (its fittest car is its exported one), its cars
    sensing the paper's five rays: in its last generation some car neither crashes nor
    finishes (a new run's nine-ray cars all do one or the other by then)."""
    folder = tmp_path_factory.mktemp("base")
    argv = [*BASE[:-4], "--validation-terrains", "0", "--lifetime", "20", "--generations", "6",
            "--rays=-90,-45,0,45,90"]  # fmt: skip
    assert main([*argv, "--out", str(folder)]) == 0
    return folder / "run.msgpack"


def _consistent(records: list[dict], config: Any, fitness: np.ndarray | None = None) -> dict:
    """The last record made consistent with its (edited) measurements, or with
    ``fitness``: the fitness its measurements give, the stats, the lifetime state."""
    last = records[-1]
    m = last["measurements"]
    if fitness is None:
        fitness = config.fitness_function().on_panels(m, config.panel_fitness)
    alive, finish = m["alive_time"], m["finish_time"]
    finished = ~np.isnan(finish)
    best = int(np.argmax(fitness))
    stats = {
        **last["stats"],
        "max_fitness": float(fitness[best]),
        "mean_fitness": float(fitness.mean()),
        "median_fitness": float(np.median(fitness)),
        "best_index": best,
        "completed": int(m["completed"].sum()),
        "finished": int(finished.sum()),
        "crashed": int(m["crashed"].sum()),
        "min_finish_time": float(finish[finished].min()) if finished.any() else None,
        "max_checkpoints": int(m["checkpoints_passed"].max()),
        "agent_steps": int(np.rint(alive * STEPS_PER_SECOND).sum()),
    }
    if len(records) > 1:
        schedule = LifetimeSchedule.from_dict(records[-2]["lifetime"])
    else:
        schedule = config.lifetime.schedule()
    schedule.update(stats["max_fitness"], stats["finished"] > 0)
    return {**last, "fitness": fitness, "stats": stats, "lifetime": schedule.to_dict()}


def _swap_fitness(records, config):
    fitness = records[-1]["fitness"].copy()
    best = int(np.argmax(fitness))
    other = int(np.argmin(fitness))
    fitness[[best, other]] = fitness[[other, best]]
    return _consistent(records, config, fitness), f"fitness of car {min(best, other)}"


def _timed_out(record: dict, lifetime: float) -> tuple[int, int]:
    """(terrain, car) of a drive that neither crashed nor finished."""
    m = record["measurements"]
    out = ~m["crashed"] & np.isnan(m["finish_time"])
    assert out.any()
    assert (np.rint(m["alive_time"][out] * STEPS_PER_SECOND) == steps_in(lifetime)).all()
    k, car = np.argwhere(out)[0]
    return int(k), int(car)


def _negative_checkpoints(records, config):
    record = copy.deepcopy(records[-1])
    record["measurements"]["checkpoints_passed"][0, 3] = -5
    return _consistent([*records[:-1], record], config), "measurement checkpoints_passed"


def _more_checkpoints_than_the_road(records, config):
    record = copy.deepcopy(records[-1])
    most = 9 * config.terrain.roads  # every tile a turn: nine checkpoints each
    record["measurements"]["checkpoints_passed"][0, 3] = most + 1
    return _consistent([*records[:-1], record], config), "measurement checkpoints_passed"


def _alive_past_the_lifetime(records, config):
    record = copy.deepcopy(records[-1])
    k, car = _timed_out(record, record["stats"]["lifetime"])
    m = record["measurements"]
    m["alive_time"][k, car] += 1.0
    m["average_speed"][k, car] = m["distance"][k, car] / m["alive_time"][k, car]
    return _consistent([*records[:-1], record], config), "measurement alive_time"


def _finish_without_completing(records, config):
    record = copy.deepcopy(records[-1])
    k, car = _timed_out(record, record["stats"]["lifetime"])
    m = record["measurements"]
    assert not m["completed"][k, car]
    m["finish_time"][k, car] = m["alive_time"][k, car]
    return _consistent([*records[:-1], record], config), "measurement finish_time"


TAMPERS = {
    "swapped fitness": _swap_fitness,
    "negative checkpoints": _negative_checkpoints,
    "more checkpoints than the road": _more_checkpoints_than_the_road,
    "alive past the lifetime": _alive_past_the_lifetime,
    "finish without completing": _finish_without_completing,
}


def _write(path: Path, header: dict, records: list[dict]) -> Path:
    """A run file of these records, with valid checksums."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)
    with RunWriter(path, header) as writer:
        for one in records:
            writer.append(one)
    return path


def _tampered(tamper_base: Path, folder: Path, tamper) -> tuple[Path, str, int]:
    result = scan(tamper_base, inflate=False)
    config, _ = read_header(result.header, str(tamper_base))
    records = [copy.deepcopy(r) for r in result.records]
    edited, names = tamper(records, config)
    path = _write(folder / "run.msgpack", result.header, [*records[:-1], edited])
    return path, names, edited["generation"]


def test_making_an_unchanged_record_consistent_changes_nothing(tamper_base, tmp_path):
    result = scan(tamper_base, inflate=False)
    config, _ = read_header(result.header, str(tamper_base))
    last = _consistent(result.records, config)
    path = _write(tmp_path / "run.msgpack", result.header, [*result.records[:-1], last])
    assert path.read_bytes() == tamper_base.read_bytes()


@pytest.mark.parametrize("tamper", TAMPERS)
def test_a_tampered_file_is_refused_naming_the_value(tamper_base, tmp_path, tamper):
    path, names, generation = _tampered(tamper_base, tmp_path, TAMPERS[tamper])
    pattern = f"^{re.escape(str(path))}: generation {generation}: {names} "
    with pytest.raises(RunFileError, match=pattern):
        load_run(path)


@pytest.mark.parametrize("tamper", TAMPERS)
def test_every_command_refuses_a_tampered_file_in_one_line(tamper_base, tmp_path, tamper, capsys):
    path, names, generation = _tampered(tamper_base, tmp_path / "run", TAMPERS[tamper])
    before = path.read_bytes()
    listing = sorted(p.name for p in path.parent.iterdir())
    commands = {
        "test": ["test", str(path), "--terrains", "2", "--roads", "5", "--candidates", "100"],
        "plot": ["plot", str(path)],
        "replay": ["replay", str(path)],
        "train": ["train", "--quiet", "--resume", str(path), "--generations", "9"],
    }
    capsys.readouterr()
    for command, argv in commands.items():
        assert main(argv) == 2, command
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert len(lines) == 1, err
        assert lines[0].startswith(f"gacar {command}: error: {path}: generation {generation}: ")
        assert f": {names} " in lines[0] and "Traceback" not in err
        assert path.read_bytes() == before, command
        assert sorted(p.name for p in path.parent.iterdir()) == listing, command


def test_a_score_off_the_header_terrain_is_refused_with_it(tamper_base):
    result = scan(tamper_base, inflate=False)
    where = str(tamper_base)
    config, terrain = read_header(result.header, where)
    records = [copy.deepcopy(result.records[0])]  # the generation on the header's terrain
    m = records[-1]["measurements"]
    k, car = np.argwhere(m["checkpoints_passed"] >= 2)[0]
    score, passed = m["checkpoint_score"][k, car], m["checkpoints_passed"][k, car]
    # Another whole score within the bounds of any road: 1 to 10 per checkpoint.
    m["checkpoint_score"][k, car] = score + 1 if score < 10 * passed else score - 1
    records[-1] = _consistent(records, config)
    stored_generations(records, config, where, config.lifetime.schedule())  # a bound only
    with pytest.raises(RunFileError, match=f"measurement checkpoint_score of car {car} "):
        stored_generations(records, config, where, config.lifetime.schedule(), terrain)


def test_stats_still_follow_the_fitness(tamper_base, tmp_path):
    result = scan(tamper_base, inflate=False)
    records = [copy.deepcopy(r) for r in result.records]
    stats = GenerationStats.from_dict(records[-1]["stats"], 12)
    records[-1]["stats"]["best_index"] = (stats.best_index + 1) % 12
    path = _write(tmp_path / "run.msgpack", result.header, records)
    with pytest.raises(RunFileError, match="stats say best_index"):
        load_run(path)
