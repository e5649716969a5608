"""The core's graph networks against neat-python's own FeedForwardNetwork, and on the road.

Tolerance: the core computes in float32 what neat-python computes in float64; over the
evolved genomes below (weights and biases up to ±30, hidden nodes, four activations) the
outputs agree within ``TOLERANCE`` absolute on every input row.
"""

from __future__ import annotations

import random

import numpy as np
import pytest
from small_runs import neat_text
from tracks import corridor

neat = pytest.importorskip("neat")

import gacar  # noqa: E402
from gacar import _core  # noqa: E402
from gacar.simulator import Graphs, Simulator, evaluate_panel  # noqa: E402
from gacar.strategies.neat_config import load_config  # noqa: E402
from gacar.strategies.neat_graph import (  # noqa: E402
    compile_genome,
    compile_population,
    mlp_as_graph,
)

#: Largest absolute difference allowed between the core's float32 outputs and
#: neat-python's float64 ones: the worst measured here is 3.3e-6; the bound, 1/400 of a
#: command step (1/127), leaves room for other genomes.
TOLERANCE = 2e-5


@pytest.fixture
def evolved() -> tuple[list, neat.Config]:
    """Genomes of a few generations of NEAT under random fitness: grown hidden nodes,
    mixed activations, disabled links."""
    config = load_config(
        neat_text(
            num_inputs="6",  # the core's default sensors: the paper's five rays, the speed
            pop_size="75",
            activation_options="tanh sigmoid relu identity",
            activation_mutate_rate="0.3",
            response_mutate_rate="0.5",
            response_mutate_power="0.5",
            node_add_prob="0.6",
            conn_add_prob="0.6",
            enabled_mutate_rate="0.1",
        )
    )
    population = neat.Population(config, seed=7)
    rng = random.Random(3)

    def fitness(genomes, _config):
        for _, g in genomes:
            g.fitness = rng.random()

    population.run(fitness, 8)
    genomes = list(population.population.values())
    assert max(len(g.nodes) for g in genomes) > 3, "no hidden node grew"
    return genomes, config


def inputs(rows: int, seed: int = 0) -> np.ndarray:
    """Sensor-like rows: 5 rays over range in [0, 1], speed over top speed in [-0.2, 1]."""
    rng = np.random.default_rng(seed)
    x = rng.random((rows, 6), dtype=np.float32)
    x[:, 5] = x[:, 5] * 1.2 - 0.2
    return x


def test_outputs_match_neat_python(evolved):
    genomes, config = evolved
    rows = inputs(2000)
    graphs = compile_population(genomes, config)
    core = graphs.activate(rows)
    assert core.shape == (len(genomes), len(rows), 2)
    worst = 0.0
    for g, genome in enumerate(genomes):
        net = neat.nn.FeedForwardNetwork.create(genome, config)
        expected = np.array([net.activate(row.tolist()) for row in rows.astype(np.float64)])
        worst = max(worst, float(np.abs(core[g] - expected).max()))
    print(f"worst difference from neat-python: {worst:.2e}")
    assert worst <= TOLERANCE, worst
    # The comparison has something to compare: the outputs vary.
    assert core.std() > 0.1
    assert set(graphs.nodes) != {2}


def test_cycles_and_unsupported_functions_are_refused(evolved):
    genomes, config = evolved
    genome = max(genomes, key=lambda g: len(g.nodes))
    hidden = next(k for k in genome.nodes if k not in config.genome_config.output_keys)
    cyclic = neat.DefaultGenome(genome.key)
    cyclic.nodes = dict(genome.nodes)
    cyclic.connections = dict(genome.connections)
    gene = config.genome_config.connection_gene_type((0, hidden), 0)
    gene.weight, gene.enabled = 1.0, True
    cyclic.connections[(0, hidden)] = gene
    gene = config.genome_config.connection_gene_type((hidden, 0), 0)
    gene.weight, gene.enabled = 1.0, True
    cyclic.connections[(hidden, 0)] = gene
    with pytest.raises(ValueError, match="has a cycle"):
        compile_genome(cyclic, config)
    nodes, outputs = compile_genome(genome, config)
    nodes[0] = ("sin", *nodes[0][1:])
    with pytest.raises(ValueError, match=r"activation \"sin\" is not supported"):
        Graphs([(nodes, outputs)])


@pytest.mark.parametrize(
    ("graph", "message"),
    [
        (([("tanh", "sum", float("nan"), 1.0, [])], [6, 6]), "bias must be a finite"),
        (([("tanh", "sum", 0.0, 1.0, [(7, 1.0)])], [6, 6]), "feed-forward"),
        (([("tanh", "sum", 0.0, 1.0, [(-1, 1.0)])], [6, 6]), "slot -1"),
        (([("tanh", "max", 0.0, 1.0, [])], [6, 6]), 'aggregation "max"'),
        (([("tanh", "sum", 0.0, 1.0, [])], [6, 9]), "output slot 9"),
        (([("tanh", "sum", 0.0, 1.0, [(0, float("inf"))])], [6, 6]), "link 0 weight"),
    ],
)
def test_bad_graphs_are_value_errors(graph, message):
    with pytest.raises(ValueError, match=message):
        Graphs([graph])
    with pytest.raises(ValueError, match="got -1 and 2"):
        Graphs([graph], inputs=-1)


def mlp(genome: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The MLP of ``genome`` in float64."""
    h = np.tanh(rows @ genome[:30].reshape(5, 6).T + genome[30:35])
    return np.tanh(h @ genome[35:45].reshape(2, 5).T + genome[45:47])


def test_a_graph_drives_like_the_mlp_it_copies():
    rng = np.random.default_rng(5)
    genomes = rng.normal(0, 1, (40, 47)).astype(np.float32)
    graphs = Graphs([mlp_as_graph(g) for g in genomes])
    rows = inputs(500, seed=1)
    for g, genome in enumerate(genomes):
        expected = mlp(genome.astype(np.float64), rows.astype(np.float64))
        assert np.abs(graphs.activate(rows)[g] - expected).max() <= TOLERANCE
    sim = Simulator(corridor(300.0))
    as_mlp = sim.evaluate(genomes, 10.0)
    as_graph = sim.evaluate(graphs, 10.0)
    # float32 rounding differs, so a command code may flip and a run drift; most cars
    # must still end where their MLP ends.
    same = as_mlp.checkpoints_passed == as_graph.checkpoints_passed
    assert same.mean() >= 0.9, (as_mlp.checkpoints_passed, as_graph.checkpoints_passed)
    assert len(set(as_graph.checkpoints_passed.tolist())) > 1


def test_graph_evaluation_is_deterministic_across_threads(evolved):
    genomes, config = evolved
    graphs = compile_population(genomes, config)
    sim = Simulator(corridor(200.0))
    record = gacar.Record(pose_every=10, outputs=True)
    one = sim.evaluate(graphs, 8.0, threads=1, record=record)
    two = sim.evaluate(graphs, 8.0, threads=2, record=record)
    assert len(one) == len(genomes)
    panel = evaluate_panel([sim], graphs, 8.0, threads=2, record=record)[0]
    for b in (two, panel):
        for name in ("alive_time", "distance", "poses", "outputs"):
            assert np.array_equal(getattr(one, name), getattr(b, name), equal_nan=True), name
    assert one.agent_steps > 0


def test_graphs_must_fit_the_sensors():
    graph = ([("tanh", "sum", 0.0, 1.0, [(0, 1.0)])], [5, 5])
    sim = Simulator(corridor(100.0))
    with pytest.raises(ValueError, match="6 inputs"):
        sim.evaluate(_core.Graphs([graph], inputs=5), 1.0)


def test_unbounded_outputs_are_clamped_and_nan_is_no_command():
    # Identity outputs: throttle 1e30 (full), steer inf - inf = NaN (no steer).
    huge = ("identity", "sum", 3e38, 1.0, [(0, 0.0)])
    nodes = [huge, ("identity", "sum", -3e38, 1.0, [(0, 0.0)])]
    nodes.append(("identity", "sum", 0.0, 1.0, [(6, 10.0), (7, 10.0)]))
    graphs = Graphs([([*nodes, ("identity", "sum", 1e30, 1.0, [])], [9, 8])])
    assert np.isnan(graphs.activate(inputs(1))[0, 0, 1])
    result = Simulator(corridor(300.0)).evaluate(graphs, 3.0, record=gacar.Record(outputs=True))
    assert result.outputs is not None
    assert (result.outputs[0, : result.output_lengths[0]] == [127, 0]).all()


def f32(x: float) -> float:
    """``x`` as the core keeps it."""
    return float(np.float32(x))


def test_graphs_give_back_their_form_and_subsets(evolved):
    genomes, config = evolved
    graphs = compile_population(genomes, config)
    rows = inputs(50)
    outputs = graphs.activate(rows)
    again = Graphs([graphs.graph(i) for i in range(len(graphs))])
    assert again.activate(rows).tobytes() == outputs.tobytes()
    nodes, slots = compile_genome(genomes[3], config)
    stored = [
        (act, agg, f32(bias), f32(response), [(i, f32(w)) for i, w in links])
        for act, agg, bias, response, links in nodes
    ]
    assert graphs.graph(3) == (stored, slots)
    picked = graphs.select([4, 1, 4])
    assert picked.nodes == [graphs.nodes[i] for i in (4, 1, 4)]
    assert picked.activate(rows).tobytes() == outputs[[4, 1, 4]].tobytes()
    for bad in (len(graphs), -1):
        with pytest.raises(ValueError, match=f"graph index {bad} is out of range"):
            graphs.select([bad])
        with pytest.raises(ValueError, match="out of range"):
            graphs.graph(bad)
