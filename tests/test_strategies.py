"""The ask/tell contract every search strategy keeps (the paper's GA, CMA-ES and NEAT),
and what is particular to CMA-ES and NEAT."""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import Any

import msgpack
import numpy as np
import pytest
from small_runs import neat_text
from tracks import corridor

from gacar.ga import GAConfig
from gacar.runs import codec
from gacar.simulator import Graphs, Simulator
from gacar.strategies import NEAT_DEFAULT_CONFIG
from gacar.strategies.paper_ga import PaperGA

cmaes = pytest.importorskip("gacar.strategies.cmaes")
neat_strategy = pytest.importorskip("gacar.strategies.neat")

STRATEGIES: dict[str, Callable[[int], Any]] = {
    "ga": lambda seed: PaperGA(GAConfig(), (6, 5, 2), np.random.default_rng(seed)),
    "cmaes": lambda seed: cmaes.CMAES(seed=seed),
    "neat": lambda seed: neat_strategy.NEAT(seed=seed),
}
GENERATIONS = 4

ROWS = np.random.default_rng(0).random((32, 6), dtype=np.float32)


def fitness(population: Any) -> np.ndarray:
    """A fitness that depends on every member's network: how close its outputs on fixed
    rows come to (0.5, -0.25)."""
    if isinstance(population, Graphs):
        outputs = population.activate(ROWS)
    else:
        w1, b1 = population[:, :30].reshape(-1, 5, 6), population[:, 30:35]
        w2, b2 = population[:, 35:45].reshape(-1, 2, 5), population[:, 45:47]
        hidden = np.tanh(np.einsum("pjk,nk->pnj", w1, ROWS) + b1[:, None])
        outputs = np.tanh(np.einsum("pjk,pnk->pnj", w2, hidden) + b2[:, None])
    return -np.abs(outputs - np.array([0.5, -0.25])).mean(axis=(1, 2))


def fingerprint(population: Any) -> list[Any]:
    """Everything an ask says, as comparable bits."""
    if isinstance(population, Graphs):
        return [population.nodes, population.links, population.activate(ROWS).tobytes()]
    return [population.dtype.str, population.shape, population.tobytes()]


def run(strategy: Any, generations: int) -> list[list[Any]]:
    """The fingerprints of ``generations`` asks, each told its fitness."""
    asks = []
    for _ in range(generations):
        population = strategy.ask()
        asks.append(fingerprint(population))
        strategy.tell(fitness(population))
    return asks


def stored(state: dict[str, Any]) -> dict[str, Any]:
    """``state`` after a trip through a run file's MessagePack."""
    data = codec.pack(state)
    return msgpack.unpackb(data, ext_hook=codec.decode_array, strict_map_key=False)


def is_plain(value: Any) -> bool:
    if value is None or type(value) in (bool, int, float, str):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype != object
    if type(value) is list:
        return all(is_plain(v) for v in value)
    if type(value) is dict:
        return all(type(k) in (str, int) and is_plain(v) for k, v in value.items())
    return False


@pytest.fixture(params=sorted(STRATEGIES))
def make(request) -> Callable[[int], Any]:
    return STRATEGIES[request.param]


def test_asks_a_population_of_75_networks_for_the_cars(make):
    population = make(1).ask()
    assert len(population) == 75
    if isinstance(population, Graphs):
        assert (population.inputs, population.outputs) == (6, 2)
    else:
        assert population.dtype == np.float32 and population.shape == (75, 47)
    evaluation = Simulator(corridor(100.0)).evaluate(population, 2.0)
    assert len(evaluation) == 75


def test_asks_the_same_until_told(make):
    strategy = make(1)
    first = fingerprint(strategy.ask())
    assert fingerprint(strategy.ask()) == first
    strategy.tell(fitness(strategy.ask()))
    assert fingerprint(strategy.ask()) != first


def test_tell_takes_fitness_in_ask_order(make):
    straight, reversed_ = make(2), make(2)
    for _ in range(2):
        values = fitness(straight.ask())
        reversed_.ask()
        straight.tell(values)
        reversed_.tell(values[::-1])
    assert fingerprint(straight.ask()) != fingerprint(reversed_.ask())


def test_tell_refuses_what_does_not_fit(make):
    strategy = make(3)
    with pytest.raises(RuntimeError, match="after ask"):
        strategy.tell(np.zeros(75))
    strategy.ask()
    with pytest.raises(ValueError, match="one value per member"):
        strategy.tell(np.zeros(74))
    with pytest.raises(ValueError, match="finite"):
        strategy.tell(np.full(75, np.nan))


def test_a_seed_fixes_every_ask(make):
    assert run(make(5), GENERATIONS) == run(make(5), GENERATIONS)
    assert run(make(5), 1) != run(make(6), 1)


def test_a_restored_state_asks_what_the_original_asks(make):
    original = make(7)
    run(original, GENERATIONS)
    state = original.state()
    assert is_plain(state), state
    restored = type(original).from_state(stored(state))
    assert run(restored, GENERATIONS) == run(original, GENERATIONS)
    assert same(stored(restored.state()), stored(original.state()))


def same(a: Any, b: Any) -> bool:
    """Whether plain ``a`` and ``b`` hold the same data, arrays bit for bit."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return a == b or (a != a and b != b)  # NaN is NaN


def test_state_is_taken_between_generations(make):
    strategy = make(8)
    strategy.ask()
    with pytest.raises(RuntimeError, match="between generations"):
        strategy.state()


def test_strategies_leave_the_global_generators_alone(make):
    np.random.seed(11)
    random.seed(11)
    expected = (np.random.random(), random.random())
    np.random.seed(11)
    random.seed(11)
    run(make(9), 2)
    assert (np.random.random(), random.random()) == expected


def test_cmaes_improves_on_a_smooth_fitness():
    strategy = cmaes.CMAES(seed=1)
    first = fitness(strategy.mean[None])[0]
    run(strategy, 15)
    assert fitness(strategy.mean[None])[0] > first


def test_neat_grows_networks_and_keeps_species():
    strategy = neat_strategy.NEAT(seed=3)
    assert set(strategy.ask().nodes) == {2}
    run(strategy, 10)
    state = strategy.state()
    assert max(strategy.ask().nodes) > 2
    assert state["species"] and state["innovations"]["counter"] > 12
    assert state["generation"] == 10


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("pop_size              = 75", "pop_size = lots", "pop_size"),
        ("pop_size              = 75", "", "pop_size"),
        ("conn_add_prob           = 0.5", "conn_add_prob = often", "conn_add_prob"),
        ("num_inputs              = 6", "num_inputs = 1", "num_inputs must be the inputs"),
        ("activation_options      = tanh", "activation_options = tanh sin", "'sin' not supported"),
        ("feed_forward            = true", "feed_forward = false", "feed_forward"),
        ("no_fitness_termination = true", "no_fitness_termination = false", "decides when"),
    ],
)
def test_a_bad_neat_config_is_one_line_naming_the_key(tmp_path, old, new, message):
    text = NEAT_DEFAULT_CONFIG.read_text()
    assert old in text
    path = tmp_path / "bad.ini"
    path.write_text(text.replace(old, new))
    with pytest.raises(neat_strategy.NeatConfigError, match=message) as caught:
        neat_strategy.NEAT.read_config(path)
    assert "\n" not in str(caught.value) and "Traceback" not in str(caught.value)
    assert str(caught.value).startswith(str(path))


def test_a_restored_neat_state_goes_on_as_the_original_when_elites_are_scored_again():
    # Noisy fitness: an elite carried over is scored anew, and neat-python's best genome
    # is that same elite object, so the restored one must be too.
    text = NEAT_DEFAULT_CONFIG.read_text().replace("pop_size              = 75", "pop_size = 12")
    draws = np.random.default_rng(0).random((8, 12))

    def run_(cut: int | None) -> bytes:
        strategy = neat_strategy.NEAT(text, seed=5)
        for generation in range(8):
            if generation == cut:
                strategy = neat_strategy.NEAT.from_state(stored(strategy.state()))
            strategy.ask()
            strategy.tell(draws[generation])
        return codec.pack(strategy.state())

    assert all(run_(cut) == run_(None) for cut in (2, 3, 5))


def test_a_path_given_for_the_config_text_says_it_takes_the_text():
    with pytest.raises(neat_strategy.NeatConfigError, match="takes the config's text, not a path"):
        neat_strategy.NEAT.config_of("configs/neat.ini")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"species_fitness_func": "maxx"}, "'maxx' is not one of min, max, mean"),
        ({"num_hidden": "0\nbogus_key = 1"}, r"\[DefaultGenome\] unknown key 'bogus_key'"),
        ({"initial_connection": "ful_direct"}, "'ful_direct' is not one of unconnected"),
        ({"initial_connection": "partial_direct"}, "with a fraction from 0 to 1"),
        ({"activation_default": "tahn"}, "'tahn' not supported by the core"),
        ({"activation_default": "sigmoid"}, "'sigmoid' must be one of its activation_options"),
        # A value on an INI continuation line (found by benches/fuzz.py): shown as written.
        ({"activation_default": "\n tanh"}, r"'\\ntanh' not supported by the core"),
        ({"weight_min_value": "40"}, "is below weight_min_value"),
        ({"conn_add_prob": "2"}, "conn_add_prob must be a probability from 0 to 1"),
        ({"num_hidden": "-1"}, "num_hidden must be at least 0"),
        ({"survival_threshold": "2"}, "survival_threshold must be above 0 and at most 1"),
        ({"min_species_size": "0"}, "min_species_size must be at least 1"),
    ],
)
def test_a_neat_config_neat_python_takes_or_fails_on_late_is_refused_at_once(changes, message):
    with pytest.raises(neat_strategy.NeatConfigError, match=message) as caught:
        neat_strategy.NEAT.config_of(neat_text(**changes))
    assert "\n" not in str(caught.value)
