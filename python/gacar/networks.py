"""What drives the cars: genome rows of the fixed MLP, or graph networks (NEAT's).

A *population* is either float32 genome rows ``(P, G)`` laid out as
:mod:`gacar.simulator` says, or a :class:`gacar._core.Graphs` of ``P`` graph networks;
both go to ``Simulator.evaluate`` as they are. One *network* is one genome row ``(G,)``
or a ``Graphs`` of one. The helpers here let the trainer, validation and the test system
treat both alike.

Graphs leave the process as plain data, in two forms:

- **arrays** (run files, :func:`graph_arrays` / :func:`graphs_from_arrays`): a mapping of
  flat arrays over the population, nodes graph after graph in evaluation order and links
  node after node: ``nodes`` int32 ``(P,)`` nodes per graph, ``activation`` uint8 ``(N,)``
  (an index into :data:`gacar._core.ACTIVATIONS`), ``bias`` and ``response`` float32
  ``(N,)``, ``links`` int32 ``(N,)`` links per node, ``slot`` int32 ``(L,)`` and ``weight``
  float32 ``(L,)``, ``outputs`` int32 ``(P, outputs)`` output slots, and ``inputs`` (the
  number of input slots);
- **JSON** (network files, :func:`graph_document`; read back by
  :mod:`gacar.network_file`):
  ``{"inputs", "outputs": [slot, ...], "nodes": [{"activation", "aggregation", "bias",
  "response", "links": [[slot, weight], ...]}, ...]}``.

Slots ``0 .. inputs`` hold the inputs, slot ``inputs + k`` node ``k``'s value, and a node
computes ``activation(bias + response * sum of weight * slot)`` (neat-python's
definitions; aggregation is always ``sum``, the one the core computes).
"""

from __future__ import annotations

import hashlib
import math
from typing import Any, TypeAlias

import numpy as np

from gacar._core import ACTIVATIONS, SENSOR_CHANNELS, Graphs, SensorConfig
from gacar.sensors import DEFAULT_RAYS

#: Genome rows ``(P, G)`` or ``P`` graph networks.
Population: TypeAlias = np.ndarray | Graphs
#: One car's genome: a genome row ``(G,)`` of an MLP's weights and biases, or a
#: ``Graphs`` of one graph network (a NEAT genome). A network file's whole contents (the
#: genome with its layers and metadata) are a :class:`gacar.network_file.Network`.
Genome: TypeAlias = np.ndarray | Graphs

#: What the core's default sensors give and every network gives: the sensors of the
#: paper's five rays and the speed (``SensorConfig()``, :data:`DEFAULT_LAYERS`) and the
#: commands (throttle, steer).
SENSOR_INPUTS, COMMAND_OUTPUTS = 6, 2
#: The inputs a driver may read: the sensors alone, or with every rule channel (roads
#: with rules: :data:`gacar.rules.RULE_LAYERS`).
DRIVER_INPUTS = (SENSOR_INPUTS, SensorConfig(channels=list(SENSOR_CHANNELS)).inputs)
#: The paper's fixed network: the core's default sensors (the paper's five rays and the
#: speed), 5 hidden tanh neurons, the commands. The core's API (``Simulator``,
#: ``test_network``, ``mlp_as_graph``) and the paper's runs keep it.
DEFAULT_LAYERS = (SENSOR_INPUTS, 5, COMMAND_OUTPUTS)
#: A new run's fixed network (``TrainConfig()``'s, ``gacar train``'s): the nine rays of
#: :data:`gacar.sensors.DEFAULT_RAYS` and the speed, 5 hidden tanh neurons, the commands.
RUN_LAYERS = (DEFAULT_RAYS.count + 1, 5, COMMAND_OUTPUTS)

#: Most nodes, and most links, one graph network may have in a file (a NEAT network
#: of the paper's task has tens), and a whole population: larger declared sizes are
#: refused before anything is built from them.
MAX_GRAPH_ITEMS = 100_000
MAX_POPULATION_ITEMS = 1_000_000

_DTYPES = {
    "nodes": "<i4",
    "activation": "|u1",
    "bias": "<f4",
    "response": "<f4",
    "links": "<i4",
    "slot": "<i4",
    "weight": "<f4",
    "outputs": "<i4",
}
_KEYS = tuple(_DTYPES)


def member(population: Population, index: int) -> Genome:
    """Network ``index`` of ``population`` (a copy)."""
    if isinstance(population, Graphs):
        return population.select([index])
    return population[index].copy()


def members(population: Population, indices: list[int]) -> Population:
    """The networks at ``indices``, in that order, as a population."""
    if isinstance(population, Graphs):
        return population.select(indices)
    return population[indices]


def as_population(network: Genome) -> Population:
    """One network as a population of one, to evaluate."""
    return network if isinstance(network, Graphs) else network[None, :]


def identity(network: Genome) -> bytes:
    """Bytes that are equal exactly when two networks compute the same (same numbers, same
    structure): what validation remembers a scored network by."""
    if isinstance(network, Graphs):
        return graph_digest(network).encode()
    return network.tobytes()


def size_row(population: Population, car: int) -> tuple[float, float, float, float]:
    """Nodes (inputs excluded) and links of graph network ``car``, then their means over
    the population; NaN for genome rows, whose size is fixed."""
    if not isinstance(population, Graphs):
        return (math.nan,) * 4
    nodes, links = population.nodes, population.links
    return (
        float(nodes[car]),
        float(links[car]),
        float(np.mean(nodes)),
        float(np.mean(links)),
    )


def graph_arrays(graphs: Graphs) -> dict[str, Any]:
    """``graphs`` as the flat arrays of the run file (see the module docstring)."""
    code = {name: k for k, name in enumerate(ACTIVATIONS)}
    nodes: list[tuple[str, str, float, float, list[tuple[int, float]]]] = []
    outputs = []
    for g in range(len(graphs)):
        mine, slots = graphs.graph(g)
        nodes += mine
        outputs.append(slots)
    links = [link for node in nodes for link in node[4]]
    return {
        "inputs": graphs.inputs,
        "nodes": np.array(graphs.nodes, "<i4"),
        "activation": np.array([code[n[0]] for n in nodes], "|u1"),
        "bias": np.array([n[2] for n in nodes], "<f4"),
        "response": np.array([n[3] for n in nodes], "<f4"),
        "links": np.array([len(n[4]) for n in nodes], "<i4"),
        "slot": np.array([s for s, _ in links], "<i4"),
        "weight": np.array([w for _, w in links], "<f4"),
        "outputs": np.array(outputs, "<i4").reshape(len(graphs), graphs.outputs),
    }


def graphs_from_arrays(arrays: Any, inputs: int, outputs: int, population: int) -> Graphs:
    """The ``population`` graphs :func:`graph_arrays` wrote, every array checked (dtypes,
    shapes, counts that add up, at most :data:`MAX_GRAPH_ITEMS` nodes and links per
    graph and :data:`MAX_POPULATION_ITEMS` in all) before anything is built, then every
    graph by the core (feed-forward slots, finite numbers); ``inputs`` and ``outputs``
    are what the cars need. Anything else is a ``ValueError`` saying what."""
    if not isinstance(arrays, dict) or set(arrays) != {"inputs", *_KEYS}:
        raise ValueError(f"graph networks are a mapping of inputs, {', '.join(_KEYS)}")
    if type(arrays["inputs"]) is not int or arrays["inputs"] != inputs:
        raise ValueError(f"graph networks must read the cars' {inputs} inputs")
    for key, dtype in _DTYPES.items():
        value = arrays[key]
        if not isinstance(value, np.ndarray) or value.dtype != np.dtype(dtype):
            raise ValueError(f"graph networks: {key} must be a {np.dtype(dtype)} array")
    counts, links = arrays["nodes"], arrays["links"]
    if counts.shape != (population,):
        raise ValueError(f"graph networks: nodes must count the nodes of {population} graphs")
    if arrays["outputs"].shape != (len(counts), outputs):
        raise ValueError(f"graph networks: outputs must be {outputs} slots per graph")
    if counts.min() < 0 or counts.max() > MAX_GRAPH_ITEMS:
        raise ValueError(f"graph networks: a graph has 0 to {MAX_GRAPH_ITEMS} nodes")
    total = int(counts.sum())
    if total > MAX_POPULATION_ITEMS:
        raise ValueError(f"graph networks: at most {MAX_POPULATION_ITEMS} nodes in all")
    for key in ("activation", "bias", "response", "links"):
        if arrays[key].shape != (total,):
            raise ValueError(f"graph networks: {key} must hold one value per node ({total})")
    if total and (links.min() < 0 or int(arrays["activation"].max()) >= len(ACTIVATIONS)):
        raise ValueError(
            f"graph networks: link counts must be >= 0 and activations 0 to {len(ACTIVATIONS) - 1}"
        )
    starts = np.concatenate([[0], np.cumsum(counts, dtype=np.int64)])
    linked = np.concatenate([[0], np.cumsum(links, dtype=np.int64)])
    if (linked[starts[1:]] - linked[starts[:-1]]).max() > MAX_GRAPH_ITEMS:
        raise ValueError(f"graph networks: a graph has 0 to {MAX_GRAPH_ITEMS} links")
    link_total = int(linked[-1])
    if link_total > MAX_POPULATION_ITEMS:
        raise ValueError(f"graph networks: at most {MAX_POPULATION_ITEMS} links in all")
    for key in ("slot", "weight"):
        if arrays[key].shape != (link_total,):
            raise ValueError(f"graph networks: {key} must hold one value per link ({link_total})")
    names = [ACTIVATIONS[a] for a in arrays["activation"].tolist()]
    bias, response = arrays["bias"].tolist(), arrays["response"].tolist()
    pairs = list(zip(arrays["slot"].tolist(), arrays["weight"].tolist(), strict=True))
    ends, starts = linked.tolist(), starts.tolist()
    nodes = [
        (names[k], "sum", bias[k], response[k], pairs[ends[k] : ends[k + 1]]) for k in range(total)
    ]
    output_slots = arrays["outputs"].tolist()
    graphs = [(nodes[starts[g] : starts[g + 1]], output_slots[g]) for g in range(len(counts))]
    return Graphs(graphs, inputs, outputs)


def graph_digest(graph: Graphs) -> str:
    """The hex SHA-256 of a graph network's canonical bytes: ``b"graph"``, the inputs as
    little-endian uint32, then the arrays of :func:`graph_arrays` in the order nodes,
    activation, bias, response, links, slot, weight, outputs (little-endian)."""
    arrays = graph_arrays(graph)
    data = b"graph" + np.asarray([arrays["inputs"]], "<u4").tobytes()
    return hashlib.sha256(data + b"".join(arrays[k].tobytes() for k in _KEYS)).hexdigest()


def graph_document(graph: Graphs) -> dict[str, Any]:
    """The JSON form of a network file's graph (see the module docstring); numbers are
    the float64 of each float32, exact."""
    if len(graph) != 1:
        raise ValueError(f"a network file holds one graph network, got {len(graph)}")
    nodes, outputs = graph.graph(0)
    return {
        "inputs": graph.inputs,
        "outputs": list(outputs),
        "nodes": [
            {
                "activation": activation,
                "aggregation": aggregation,
                "bias": bias,
                "response": response,
                "links": [[slot, weight] for slot, weight in links],
            }
            for activation, aggregation, bias, response, links in nodes
        ],
    }
