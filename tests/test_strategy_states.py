"""Strategy states and settings that cannot fool gacar (issue 24, round two).

A CMA-ES or NEAT state is checked whole before numpy, ``cma`` or neat-python sees any of
it: a damaged field is one line naming the run file, the generation and the field, exit
code 2, no traceback, within 10 s, and the run file is left as it was; a random
generator's state outside its domain (which crashed numpy with a segmentation fault) is
among them, run in a fresh process. Whatever the libraries still raise inside ask or
tell is one line too, warnings folded in. NEAT configs have caps (nodes, genomes, text)
and checked numbers, CMA-ES a range of step sizes, each named by the option the user
typed; NEAT's compilation of a genome for the core, which a resume runs first, is linear
in the genome's size. The tampered files are written with the codec's own ``scan``,
``pack`` and ``frame``, so their checksums are valid.
"""

from __future__ import annotations

import copy
import math
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from small_runs import POPULATION, neat_text, same_networks

from gacar.cli import main
from gacar.runs.codec import MAGIC, MAX_TEXT, frame, pack, scan
from gacar.runs.load import load_run
from gacar.strategies import (
    CMAES_SIGMA_RANGE,
    NEAT_DEFAULT_CONFIG,
    LibraryError,
    check_numpy_mt19937,
    check_python_random,
    portable,
    restored,
)
from gacar.trainer import Trainer

cmaes = pytest.importorskip("gacar.strategies.cmaes")
neat_strategy = pytest.importorskip("gacar.strategies.neat")
neat_config = pytest.importorskip("gacar.strategies.neat_config")
neat_graph = pytest.importorskip("gacar.strategies.neat_graph")
neat = pytest.importorskip("neat")

#: Trains runs and starts gacar in subprocesses: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

#: What any refused input may cost a command, at most.
MAX_SECONDS = 10.0
SMALL_ARGS = ["--population", "12", "--roads", "5", "--candidates", "100",
              "--validation-terrains", "2"]  # fmt: skip

Change = Callable[[dict], object]


def tampered(source: Path, folder: Path, change: Change) -> Path:
    """A copy of the run file ``source`` in ``folder`` with ``change`` made to the
    strategy state of its last record, checksums valid."""
    scanned = scan(source, inflate=False)
    records = [dict(r) for r in scanned.records]
    state = copy.deepcopy(records[-1]["strategy_state"])
    change(state)
    records[-1]["strategy_state"] = state
    folder.mkdir(parents=True, exist_ok=True)
    frames = [frame(pack(scanned.header)), *(frame(pack(r)) for r in records)]
    path = folder / "run.msgpack"
    path.write_bytes(MAGIC + b"".join(frames))
    return path


def set_at(*path: Any, value: Any) -> Change:
    """A change setting ``state[path...] = value``; an array on the way is copied
    first (the decoded ones are read-only)."""

    def change(state: dict) -> None:
        target: Any = state
        for i, key in enumerate(path[:-1]):
            item = target[key]
            if isinstance(item, np.ndarray):
                item = item.copy()
                target[key] = item
            target = item
            if isinstance(target, np.ndarray):
                target[path[i + 1 :]] = value
                return
        target[path[-1]] = value

    return change


def one_error_line(capsys: pytest.CaptureFixture[str], command: list[str]) -> str:
    """Runs ``gacar COMMAND`` in this process: exit code 2 within MAX_SECONDS and one
    stderr line, no traceback; gives the line."""
    began = time.monotonic()
    code = main(command)
    seconds = time.monotonic() - began
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("gacar "), err
    assert "Traceback" not in err
    assert seconds < MAX_SECONDS, seconds
    return lines[0]


def refused_resume(capsys: pytest.CaptureFixture[str], path: Path) -> str:
    """``gacar train --resume`` of the run at ``path``: one error line naming the file
    and the damaged generation, the file left byte for byte."""
    before = path.read_bytes()
    line = one_error_line(capsys, ["train", "--quiet", "--resume", str(path.parent),
                                   "--generations", "4"])  # fmt: skip
    assert str(path) in line and "generation 1's" in line, line
    assert path.read_bytes() == before
    return line


# --- CMA-ES states ----------------------------------------------------------------------

CMAES_DAMAGE = [
    (set_at("parts", "sm", "C", 0, 0, value=math.nan), "parts.sm.C must be finite", "C nan"),
    (set_at("parts", "sm", "C", 3, 3, value=math.inf), "parts.sm.C must be finite", "C inf"),
    (set_at("parts", "sm", "C", 0, 0, value=-1.0), "C must be positive definite", "C not pd"),
    (set_at("parts", "sm", "C", 0, 1, value=0.5), "parts.sm.C must be symmetric", "C skew"),
    (set_at("parts", "", "pc", 0, value=math.nan), "parts.es.pc must be finite", "path nan"),
    (set_at("parts", "adapt_sigma", "ps", 1, value=-math.inf), "ps must be finite", "ps inf"),
    (set_at("parts", "", "sigma", value=0.0), "parts.es.sigma must be positive", "sigma 0"),
    (set_at("parts", "", "sigma", value=-0.5), "parts.es.sigma must be positive", "sigma < 0"),
    (set_at("parts", "", "sigma", value=1e-320), "parts.es.sigma must be at least", "sigma tiny"),
    (set_at("parts", "", "sigma", value=math.nan), "sigma must be finite", "sigma nan"),
    (set_at("parts", "", "countiter", value=-1), "countiter must be from 0", "countiter < 0"),
    (set_at("parts", "", "countiter", value="2"), "countiter must be a whole", "countiter text"),
    (set_at("parts", "", "countevals", value=2.5), "countevals must be a whole", "evals 2.5"),
    (set_at("parts", "sm", "D", 0, value=-1.0), "parts.sm.D must be positive", "scale < 0"),
    (set_at("parts", "", "mean", value=np.zeros(3)), "mean must have shape (67,)", "mean shape"),
    (set_at("parts", "", "ask", value=3), "unknown key 'ask'", "method overwritten"),
    (set_at("parts", "sm", "_parameters", "c1", value="x"), "c1 must be a number", "c1 text"),
    (set_at("random", "state", "key", 0, value=-1), "random.state.key must be words", "key < 0"),
    (set_at("random", "bit_generator", value="PCG64"), "must be 'MT19937'", "generator name"),
    (set_at("settings", "layers", value=[6, 100_000, 2]), "past CMA-ES's 2,000", "huge layers"),
    (set_at("settings", "population", value=10**9), "settings.population must be", "huge pop"),
    (
        set_at("settings", "sigma", value=1e-320),
        "settings.sigma must be at least",
        "settings sigma",
    ),
    # Finite and well formed, but its genomes overflow float32: cma's ask is refused.
    (set_at("parts", "", "mean", 0, value=1e300), "genomes past float32", "mean 1e300"),
]


@pytest.mark.parametrize(
    ("change", "message"),
    [c[:2] for c in CMAES_DAMAGE],
    ids=[c[2] for c in CMAES_DAMAGE],
)
def test_a_damaged_cmaes_state_is_one_line_on_resume(cmaes_run, tmp_path, capsys, change, message):
    path = tampered(cmaes_run, tmp_path / "run", change)
    line = refused_resume(capsys, path)
    assert "cmaes state is damaged" in line and message in line, line
    assert len(load_run(path).generations) == 2


def test_a_random_position_past_the_state_is_refused_not_a_segfault(cmaes_run, tmp_path):
    # numpy reads key[pos] unchecked: pos = 10**6 crashed the process (exit 139).
    path = tampered(cmaes_run, tmp_path / "run", set_at("random", "state", "pos", value=10**6))
    before = path.read_bytes()
    began = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "gacar.cli", "train", "--quiet", "--resume", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=6 * MAX_SECONDS,
    )
    seconds = time.monotonic() - began
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "random.state.pos must be from 0 to 624, got 1000000" in lines[0]
    assert str(path) in lines[0] and "generation 1's cmaes state is damaged" in lines[0]
    assert seconds < 3 * MAX_SECONDS  # a fresh interpreter imports everything first
    assert path.read_bytes() == before


def test_every_genuine_cmaes_state_is_accepted_and_resumes_bit_for_bit():
    rng = np.random.default_rng(0)
    for seed, kind in enumerate(("random", "flat", "steps")):
        strategy = cmaes.CMAES(population=POPULATION, seed=seed)
        assert np.array_equal(cmaes.CMAES.from_state(strategy.state()).ask(), strategy.ask())
        for _ in range(25):
            genomes = strategy.ask()
            fitness = {
                "random": rng.normal(size=POPULATION),
                "flat": np.zeros(POPULATION),
                "steps": np.floor(genomes[:, 0] * 3.0),
            }[kind]
            strategy.tell(fitness)
            state = restored(portable(strategy.state()))
            again = cmaes.CMAES.from_state(state)
            assert np.array_equal(again.ask(), strategy.ask())


@pytest.mark.parametrize("sigma", ["1e-320", "1e308", "1e7"])
def test_a_cmaes_step_size_cma_cannot_take_is_one_line_naming_the_option(tmp_path, capsys, sigma):
    out = tmp_path / "run"
    line = one_error_line(capsys, ["train", "--quiet", "--generations", "2", *SMALL_ARGS,
                                   "--strategy", "cmaes", "--cmaes-sigma", sigma,
                                   "--out", str(out)])  # fmt: skip
    low, high = CMAES_SIGMA_RANGE
    assert "--cmaes-sigma" in line and f"from {low:g} to {high:g}" in line, line
    assert "genomes" not in line and "warning" not in line
    assert not (out / "run.msgpack").exists()


def test_the_step_size_range_holds_the_default_and_runs_at_both_ends():
    low, high = CMAES_SIGMA_RANGE
    assert low <= 0.5 <= high and low <= 1e-3 and high >= 1e3
    for sigma in (low, high):
        strategy = cmaes.CMAES(population=POPULATION, sigma=sigma)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # nothing overflows
            for _ in range(3):
                strategy.tell(-np.abs(strategy.ask()).sum(axis=1).astype(float))
        assert np.isfinite(strategy.ask()).all()
    with pytest.raises(ValueError, match=r"cmaes_sigma \(--cmaes-sigma\)"):
        cmaes.CMAES(sigma=high * 10)
    with pytest.raises(ValueError, match="at most 2,000 genes"):
        cmaes.CMAES(layers=(6, 400, 2))


def test_an_exception_cma_raises_inside_tell_is_one_line_with_its_warnings(
    tmp_path, capsys, monkeypatch
):
    def tell(self: Any, *args: Any, **kwargs: Any) -> None:
        warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=1)
        raise AssertionError  # as cma's bare asserts do

    monkeypatch.setattr(cmaes.cma.CMAEvolutionStrategy, "tell", tell)
    strategy = cmaes.CMAES(population=POPULATION)
    strategy.ask()
    with pytest.raises(LibraryError) as caught:
        strategy.tell(np.zeros(POPULATION))
    message = str(caught.value)
    assert message.startswith("cma cannot take the fitness of generation 0: AssertionError in ")
    assert "test_strategy_states.py line" in message and "overflow encountered" in message
    assert "\n" not in message
    out = tmp_path / "run"
    line = one_error_line(capsys, ["train", "--quiet", "--generations", "2", *SMALL_ARGS,
                                   "--strategy", "cmaes", "--out", str(out)])  # fmt: skip
    assert "cma cannot take the fitness of generation 0: AssertionError" in line, line


def test_a_library_error_in_a_resumed_run_names_its_file_and_keeps_it(
    tmp_path, capsys, monkeypatch
):
    out = tmp_path / "run"
    command = ["train", "--quiet", *SMALL_ARGS, "--strategy", "cmaes", "--out", str(out)]
    assert main([*command, "--generations", "2"]) == 0
    before = (out / "run.msgpack").read_bytes()

    def tell(self: Any, *args: Any, **kwargs: Any) -> None:
        raise AssertionError

    monkeypatch.setattr(cmaes.cma.CMAEvolutionStrategy, "tell", tell)
    resume = ["train", "--quiet", "--resume", str(out), "--generations", "4"]
    line = one_error_line(capsys, resume)
    assert line.startswith(f"gacar train: error: {out / 'run.msgpack'}: cma cannot take"), line
    assert "kept in the file" in line
    assert (out / "run.msgpack").read_bytes() == before
    assert len(load_run(out).generations) == 2


def test_an_exception_cma_raises_inside_ask_is_one_line(monkeypatch):
    strategy = cmaes.CMAES(population=POPULATION)

    def ask(*args: Any, **kwargs: Any) -> None:
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(strategy._es, "ask", ask)
    with pytest.raises(LibraryError, match="cma cannot ask generation 0: ZeroDivisionError: float"):
        strategy.ask()


# --- NEAT states ------------------------------------------------------------------------


def _swap_species(state: dict) -> None:
    first = state["genome_to_species"][0]
    first[1] = first[1] + 1


def _duplicate_key(state: dict) -> None:
    state["genomes"][1]["key"] = state["genomes"][0]["key"]


def _member_twice(state: dict) -> None:
    state["species"][0]["members"].append(state["species"][0]["members"][0])


def _dangling_link(state: dict) -> None:
    state["genomes"][0]["connections"][0][0] = [-1, 999]


def _no_output(state: dict) -> None:
    state["genomes"][0]["nodes"] = state["genomes"][0]["nodes"][1:]


NEAT_DAMAGE = [
    (set_at("next_node", value=0), "next_node must be from 2", "next_node 0"),
    (set_at("next_node", value="9"), "next_node must be a whole number", "next_node text"),
    (set_at("genomes", 0, "nodes", 0, 1, value="1.5"), "nodes[0][1] must be a finite", "bias text"),
    (set_at("genomes", 0, "nodes", 0, 1, value=math.nan), "must be a finite number", "bias nan"),
    (set_at("genomes", 0, "nodes", 0, 2, value=1e300), "must be at least -1e+06", "response 1e300"),
    (set_at("genomes", 0, "nodes", 0, 3, value="softmax"), "must be one of tanh", "activation"),
    (set_at("genomes", 0, "fitness", value="x"), "genomes[0].fitness must be a finite", "fitness"),
    (set_at("genomes", 0, "connections", 0, 3, value="yes"), "must be true or false", "enabled"),
    (set_at("genomes", 0, "connections", 0, 1, value=-4), "[1] must be from 1", "innovation < 1"),
    (set_at("species", 0, "created", value="x"), "species[0].created must be a whole", "created"),
    (set_at("species", 0, "last_improved", value=99), "last_improved must be from 0 to 2", "later"),
    (set_at("species", 0, "fitness_history", value=[math.inf]), "fitness_history[0]", "history"),
    (set_at("innovations", "counter", value="x"), "innovations.counter must be", "counter text"),
    (set_at("generation", value=-1), "generation must be from 0", "generation < 0"),
    (set_at("random", "gauss", value="x"), "random.gauss must be a finite number", "gauss"),
    (set_at("random", "words", 624, value=10**6), "random.words[624] must be from 0", "position"),
    (set_at("random", "words", 3, value=2**32), "random.words must be words", "word"),
    (set_at("random", "version", value=2), "random.version must be 3", "version"),
    (set_at("best", value={"member": 10**6}), "best.member must be the key", "best"),
    (set_at("ancestors", 0, 1, value=[1, 2, 3]), "no parent or two", "ancestors"),
    (set_at("gene_fields", "node", value=["key"]), "gene_fields must be", "gene fields"),
    (_duplicate_key, "genomes[1].key repeats genome", "duplicate key"),
    (_member_twice, "is in two species", "member twice"),
    (_swap_species, "genome_to_species[0] must say each genome's species", "wrong species"),
    (_dangling_link, "connections[0][0] feeds 999, not a node", "dangling link"),
    (_no_output, "genomes[0].nodes lack output node 0", "no output"),
]


@pytest.mark.parametrize(
    ("change", "message"),
    [c[:2] for c in NEAT_DAMAGE],
    ids=[c[2] for c in NEAT_DAMAGE],
)
def test_a_damaged_neat_state_is_one_line_naming_the_field(
    neat_run, tmp_path, capsys, change, message
):
    path = tampered(neat_run, tmp_path / "run", change)
    line = refused_resume(capsys, path)
    assert "neat state is damaged" in line and message in line, line
    assert len(load_run(path).generations) == 2


NEAT_CONFIGS = [
    {},
    {"node_add_prob": "0.8", "conn_add_prob": "0.8", "enabled_mutate_rate": "0.3"},
    {"compatibility_threshold": "2.0", "min_species_size": "1", "elitism": "1"},
    {"max_stagnation": "1", "species_elitism": "0"},  # species go extinct, then reset
    {"initial_connection": "unconnected", "num_hidden": "2"},
]


@pytest.mark.parametrize("changes", NEAT_CONFIGS, ids=["shipped", "growing", "species",
                                                      "extinction", "unconnected"])  # fmt: skip
def test_every_genuine_neat_state_is_accepted_and_resumes_bit_for_bit(changes):
    strategy = neat_strategy.NEAT(neat_text(**changes), seed=5)
    rng = np.random.default_rng(1)
    for generation in range(12):
        strategy.ask()
        strategy.tell(rng.normal(size=POPULATION) if generation % 3 else np.zeros(POPULATION))
        state = restored(portable(strategy.state()))
        again = neat_strategy.NEAT.from_state(copy.deepcopy(state))
        assert pack(again.state()) == pack(strategy.state())
        assert same_networks(again.ask(), strategy.ask())


def test_an_exception_neat_python_raises_inside_tell_is_one_line(tmp_path, capsys, monkeypatch):
    def run(self: Any, fitness: Any, n: Any = None) -> None:
        warnings.warn("invalid value encountered in divide", RuntimeWarning, stacklevel=1)
        return 1.0 - "x"  # type: ignore[operator]

    monkeypatch.setattr(neat.Population, "run", run)
    strategy = neat_strategy.NEAT(neat_text())
    strategy.ask()
    with pytest.raises(LibraryError) as caught:
        strategy.tell(np.zeros(POPULATION))
    message = str(caught.value)
    assert message.startswith("neat-python cannot breed generation 1: TypeError: unsupported")
    assert "invalid value encountered in divide" in message
    config = tmp_path / "neat.ini"
    config.write_text(neat_text())
    out = tmp_path / "run"
    line = one_error_line(capsys, ["train", "--quiet", "--generations", "2", *SMALL_ARGS,
                                   "--strategy", "neat", "--neat-config", str(config),
                                   "--out", str(out)])  # fmt: skip
    assert "neat-python cannot breed generation 1: TypeError" in line, line


# --- NEAT configs -----------------------------------------------------------------------

CONFIG_DAMAGE = [
    (
        {"num_hidden": "100000"},
        "num_hidden must be at most 1,000 nodes a genome starts with, got 100,000",
    ),
    ({"pop_size": "200000"}, "pop_size must be from 1 to 10,000 genomes, got 200,000"),
    (
        {"pop_size": "75", "num_hidden": "500"},
        "pop_size 75 genomes of 500 hidden nodes "
        # 75 x (502 nodes + 10 x 500 + 500 x 2 + 10 x 2 links) of the run's 10 inputs
        "([DefaultGenome] num_hidden) start with up to 489,150 genes, more than the 200,000",
    ),
    (
        {"weight_max_value": "nan"},
        "weight_max_value must be a number from -1e+06 to 1e+06, got nan",
    ),
    ({"weight_init_stdev": "-1"}, "weight_init_stdev must be a number from 0 to 1e+06, got -1.0"),
    ({"bias_mutate_power": "-0.5"}, "bias_mutate_power must be a number from 0"),
    (
        {"bias_max_value": "1e300"},
        "bias_max_value must be a number from -1e+06 to 1e+06, got 1e+300",
    ),
    ({"bias_init_mean": "inf"}, "bias_init_mean must be a number from -1e+06 to 1e+06, got inf"),
    ({"compatibility_threshold": "nan"}, "compatibility_threshold must be a positive number"),
    ({"compatibility_weight_coefficient": "-1"}, "compatibility_weight_coefficient must be"),
    (
        {"bias_init_mean": "%(nonexistent)s"},
        "bias_init_mean = %(nonexistent)s: %(nonexistent)s names no key of [DefaultGenome]",
    ),
    ({"bias_init_mean": "50%"}, "bias_init_mean = 50%: '%' must be followed by"),
]


@pytest.mark.parametrize(
    ("changes", "message"),
    CONFIG_DAMAGE,
    ids=[" ".join(f"{k}={v}" for k, v in c.items()) for c, _ in CONFIG_DAMAGE],
)
def test_a_neat_config_past_its_caps_or_numbers_is_one_line_naming_the_key(
    tmp_path, capsys, changes, message
):
    config = tmp_path / "bad.ini"
    config.write_text(neat_text(**changes))
    out = tmp_path / "run"
    line = one_error_line(capsys, ["train", "--quiet", "--generations", "2", "--strategy", "neat",
                                   "--neat-config", str(config), "--out", str(out)])  # fmt: skip
    assert f"{config}: " in line and message in line, line
    assert not (out / "run.msgpack").exists()
    began = time.monotonic()
    with pytest.raises(ValueError, match="NEAT config: "):
        neat_strategy.NEAT(neat_text(**changes))
    assert time.monotonic() - began < 1.0


def test_the_caps_leave_the_shipped_and_the_tests_configs_far_inside():
    shipped = neat_strategy.NEAT.config_of()
    genome = shipped.genome_config
    assert shipped.pop_size * 100 <= neat_config.MAX_POP_SIZE
    assert genome.num_hidden == 0 and neat_config.MAX_HIDDEN >= 1000
    genes = shipped.pop_size * (genome.num_outputs + genome.num_inputs * genome.num_outputs)
    assert genes == 1_050 and genes * 100 <= neat_config.MAX_INITIAL_GENES
    assert neat_config.MAX_GENE_VALUE >= 30 * 1000
    assert all(abs(getattr(genome, f"{n}_max_value")) <= 30 for n in ("bias", "response", "weight"))
    assert len(NEAT_DEFAULT_CONFIG.read_bytes()) * 100 < MAX_TEXT
    # A config near the caps (108,168 genes to start with) starts in seconds.
    began = time.monotonic()
    neat_strategy.NEAT(neat_text(num_hidden="1000"))
    assert time.monotonic() - began < MAX_SECONDS
    with pytest.raises(ValueError, match="more than the 1,048,576 a run file holds"):
        neat_config.load_config(neat_text() + "#" * MAX_TEXT)


# --- NEAT resume, linear -----------------------------------------------------------------


def chain(length: int) -> Change:
    """A change giving the first genome ``length`` hidden nodes in a chain from input -1
    to output 0, numbered past every taken node and innovation."""

    def change(state: dict) -> None:
        genome = state["genomes"][0]
        first, counter = state["next_node"], state["innovations"]["counter"]
        keys = list(range(first, first + length))
        genome["nodes"] += [[k, 0.1, 1.0, "tanh", "sum", 1.0] for k in keys]
        for source, target in zip([-1, *keys], [*keys, 0], strict=True):
            counter += 1
            genome["connections"].append([[source, target], counter, 0.5, True])
        state["next_node"], state["innovations"]["counter"] = first + length, counter

    return change


def test_resuming_a_neat_state_with_a_5000_node_genome_is_linear(neat_run, tmp_path):
    # neat-python's FeedForwardNetwork.create scans every connection once per layer and per
    # node: 17.5 s for this resume before (12 s for the one genome), 0.6 s now.
    path = tampered(neat_run, tmp_path / "run", chain(5000))
    run = load_run(path)
    began = time.monotonic()
    trainer = Trainer.resume(run, 3)
    assert time.monotonic() - began < 3.0
    assert max(trainer.genomes.nodes) == 5002
    genome = trainer.strategy.genomes()[0]
    nodes, _ = neat_graph.compile_genome(genome, trainer.strategy.config)
    assert len(nodes) == 5002  # every node of the chain, and the other output
    # Four times the chain compiles in well under a second (neat-python's create: 16
    # times 12 s).
    grown = _chain_genome(trainer.strategy.config, 20_000)
    began = time.monotonic()
    nodes, _ = neat_graph.compile_genome(grown, trainer.strategy.config)
    assert time.monotonic() - began < 3.0 and len(nodes) == 20_002


def _chain_genome(config: Any, length: int) -> Any:
    genome_config = config.genome_config
    genome = neat.DefaultGenome(1)
    keys = [0, 1, *range(2, 2 + length)]
    for key in keys:
        gene = genome_config.node_gene_type(key)
        gene.bias, gene.response, gene.activation, gene.aggregation = 0.1, 1.0, "tanh", "sum"
        gene.time_constant = 1.0
        genome.nodes[key] = gene
    for source, target in zip([-1, *keys[2:]], [*keys[2:], 0], strict=True):
        gene = genome_config.connection_gene_type((source, target), 1)
        gene.weight, gene.enabled = 0.5, True
        genome.connections[gene.key] = gene
    return genome


def test_the_linear_compilation_evaluates_what_neat_python_does_in_its_layers():
    config = neat_config.load_config(
        neat_text(pop_size="75", node_add_prob="0.8", conn_add_prob="0.8",
                  node_delete_prob="0.1", enabled_mutate_rate="0.2",
                  activation_options="tanh sigmoid relu", activation_mutate_rate="0.2")
    )  # fmt: skip
    population = neat.Population(config, seed=7)
    seen = 0

    def fitness(genomes: list, _config: Any) -> None:
        nonlocal seen
        genome_config = config.genome_config
        for i, (_, genome) in enumerate(genomes):
            genome.fitness = float(i % 7)
            order, incoming = neat_graph.evaluation_order(
                genome, genome_config.input_keys, genome_config.output_keys
            )
            net = neat.nn.FeedForwardNetwork.create(genome, config)
            assert {n: links for n, *_, links in net.node_evals} == {
                n: incoming.get(n, []) for n in order
            }
            enabled = [cg.key for cg in genome.connections.values() if cg.enabled]
            layers, _ = neat.graphs.feed_forward_layers(
                genome_config.input_keys, genome_config.output_keys, enabled
            )
            assert order == [n for layer in layers for n in sorted(layer)]
            seen += 1

    population.run(fitness, 15)
    assert seen == 75 * 15


# --- the checks themselves ----------------------------------------------------------------


def test_random_states_outside_their_generators_domain_are_named():
    state = np.random.MT19937(3).state
    check_numpy_mt19937(state, "random")
    for path, value, message in [
        (("state", "pos"), 625, "random.state.pos must be from 0 to 624"),
        (("state", "pos"), True, "random.state.pos must be a whole number"),
        (("state", "key"), np.zeros(623, np.uint32), "random.state.key must be 624"),
        (("state", "key"), np.full(624, 2.0), "random.state.key must be 624 whole numbers"),
        (("bit_generator",), "PCG64", "random.bit_generator must be 'MT19937'"),
    ]:
        bad = copy.deepcopy(state)
        bad[path[0]] = {**bad[path[0]], path[1]: value} if len(path) == 2 else value
        with pytest.raises(ValueError, match=message):
            check_numpy_mt19937(bad, "random")
    version, words, gauss = __import__("random").Random(4).getstate()
    saved = {"version": version, "words": list(words), "gauss": gauss}
    check_python_random(saved, "random")
    for key, value, message in [
        ("words", [*words[:624], 625], r"random.words\[624\] must be from 0 to 624"),
        ("words", list(words[:600]), "must hold 625 items"),
        ("gauss", math.inf, "random.gauss must be a finite number"),
        ("version", "3", "random.version must be 3"),
    ]:
        with pytest.raises(ValueError, match=message):
            check_python_random({**saved, key: value}, "random")
    with pytest.raises(ValueError, match="holds an unknown key 'extra'"):
        check_python_random({**saved, "extra": 1}, "random")
