"""NEAT genomes as the core's graph networks: compiled once per generation, driven in Rust.

:func:`compile_genome` turns a neat-python genome into the node list the core evaluates
(:class:`gacar._core.Graphs`): the nodes neat-python's ``FeedForwardNetwork.create``
evaluates (those an output needs), in the layers its ``feed_forward_layers`` forms (a
node after every node it reads), each node reading its links in the genome's order, so
the core computes exactly what ``FeedForwardNetwork.activate`` computes, in float32.
Within a layer (nodes that do not read one another, so their order changes no value) the
nodes go by key, where neat-python takes a set's order. It does so in time linear in the
genome's size: neat-python's own scans every connection once per layer and per node,
quadratic in a deep genome's size (12 s for a chain of 5,000 nodes). Slots ``0 ..
inputs`` hold the inputs (neat-python's input keys ``-1, -2, ...`` in that order), slot
``inputs + k`` the ``k``-th evaluated node.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from typing import Any

import numpy as np

from gacar import _core
from gacar.networks import DEFAULT_LAYERS

#: One node as the core takes it: activation, aggregation, bias, response, links.
Node = tuple[str, str, float, float, list[tuple[int, float]]]
#: One graph as the core takes it: its nodes in evaluation order, its output slots.
Graph = tuple[list[Node], list[int]]


def _cycle(genome: Any) -> list[int] | None:
    """A cycle of the genome's enabled connections, as node keys, or ``None``."""
    edges: dict[int, list[int]] = {}
    for cg in genome.connections.values():
        if cg.enabled:
            edges.setdefault(cg.key[0], []).append(cg.key[1])
    state: dict[int, int] = {}  # 1: on the current path, 2: done
    for root in sorted(edges):
        if root in state:
            continue
        path, stack = [root], [iter(edges.get(root, ()))]
        state[root] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            elif nxt not in state:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(edges.get(nxt, ())))
    return None


def compile_genome(genome: Any, config: Any) -> Graph:
    """The core's form of ``genome`` (a neat-python ``DefaultGenome`` under ``config``).

    Refuses (``ValueError``) a genome whose enabled connections form a cycle, which a
    feed-forward network cannot compute (neat-python would silently leave the nodes of
    the cycle out). An output neat-python never evaluates reads as 0.0 there, so it gets
    a constant node of value 0 here.
    """
    cycle = _cycle(genome)
    if cycle is not None:
        raise ValueError(
            f"genome {genome.key} has a cycle {' -> '.join(map(str, cycle))}: "
            "a feed-forward network needs an acyclic genome (feed_forward = True)"
        )
    genome_config = config.genome_config
    order, incoming = evaluation_order(genome, genome_config.input_keys, genome_config.output_keys)
    slots = {key: k for k, key in enumerate(genome_config.input_keys)}
    nodes: list[Node] = []
    for key in order:
        gene = genome.nodes.get(key)
        if gene is None:
            raise ValueError(f"genome {genome.key} links node {key}, which it does not have")
        wired = [(slots[source], float(weight)) for source, weight in incoming.get(key, ())]
        nodes.append(
            (gene.activation, gene.aggregation, float(gene.bias), float(gene.response), wired)
        )
        slots[key] = len(slots)
    outputs = []
    for key in genome_config.output_keys:
        if key not in slots:
            nodes.append(("identity", "sum", 0.0, 1.0, []))
            slots[key] = len(slots)
        outputs.append(slots[key])
    return nodes, outputs


def evaluation_order(
    genome: Any, inputs: list[int], outputs: list[int]
) -> tuple[list[int], dict[int, list[tuple[int, float]]]]:
    """The keys of the nodes of acyclic ``genome`` that ``outputs`` need, in the order
    :func:`compile_genome` evaluates them, and each one's links (source, weight) in the
    genome's order; in time linear in the genome's size.

    The nodes are neat-python's ``required_for_output`` (those an output reads through
    enabled connections, not through an input) and its layers are ``feed_forward_layers``'
    (first the nodes that read nothing, then each node one layer past the last of those it
    reads), each layer by key."""
    enabled = [(cg.key, cg.weight) for cg in genome.connections.values() if cg.enabled]
    is_input = set(inputs)
    sources: dict[int, list[int]] = {}
    for (a, b), _ in enabled:
        sources.setdefault(b, []).append(a)
    required = set(outputs)
    stack = list(outputs)
    while stack:
        for a in sources.get(stack.pop(), ()):
            if a not in is_input and a not in required:
                required.add(a)
                stack.append(a)
    incoming: dict[int, list[tuple[int, float]]] = {}
    readers: dict[int, list[int]] = {}
    waiting: dict[int, int] = dict.fromkeys(required, 0)
    for (a, b), weight in enabled:
        if b in required and (a in required or a in is_input):
            incoming.setdefault(b, []).append((a, weight))
            if a in required:
                readers.setdefault(a, []).append(b)
                waiting[b] += 1
    # First the nodes that read nothing (neat-python's bias neurons), then the layers: a
    # node joins the one after that of its last source (an input's being none).
    bias = sorted(n for n in required if n not in sources)
    order = list(bias)
    layer = sorted(
        [n for n in required if n in sources and waiting[n] == 0]
        + _released(bias, readers, waiting)
    )
    while layer:
        order.extend(layer)
        layer = sorted(_released(layer, readers, waiting))
    return order, incoming


def _released(
    layer: list[int], readers: dict[int, list[int]], waiting: dict[int, int]
) -> list[int]:
    """The nodes whose last unevaluated source is in ``layer``, now evaluated."""
    released = []
    for n in layer:
        for reader in readers.get(n, ()):
            waiting[reader] -= 1
            if waiting[reader] == 0:
                released.append(reader)
    return released


def compile_population(genomes: Iterable[Any], config: Any) -> _core.Graphs:
    """Every genome of ``genomes`` (in order) as one population of the core's graphs."""
    genome_config = config.genome_config
    return _core.Graphs(
        [compile_genome(g, config) for g in genomes],
        len(genome_config.input_keys),
        len(genome_config.output_keys),
    )


def mlp_as_graph(genome: np.ndarray, layers: tuple[int, ...] = DEFAULT_LAYERS) -> Graph:
    """The tanh MLP of ``genome`` (the core's layout, ``[W1, b1, W2, b2, ...]``) as a
    graph computing the same, up to float32 rounding: neat-python's ``tanh`` is
    tanh(2.5 z), so each node takes response 0.4 and bias / 2.5. For seeding NEAT from
    a trained network, and for comparing the two drivers like for like."""
    genome = np.asarray(genome, dtype=np.float64).reshape(-1)
    size = _core.genome_size(list(layers))
    if genome.shape != (size,):
        raise ValueError(f"genome must have {size} values for layers {layers}, got {genome.size}")
    nodes: list[Node] = []
    sources = list(range(layers[0]))
    offset = 0
    for n_in, n_out in itertools.pairwise(layers):
        weights = genome[offset : offset + n_out * n_in].reshape(n_out, n_in)
        biases = genome[offset + n_out * n_in : offset + n_out * (n_in + 1)]
        offset += n_out * (n_in + 1)
        first = layers[0] + len(nodes)
        for j in range(n_out):
            links = [(slot, float(w)) for slot, w in zip(sources, weights[j], strict=True)]
            nodes.append(("tanh", "sum", float(biases[j]) / 2.5, 0.4, links))
        sources = list(range(first, first + n_out))
    return nodes, sources
