"""NEAT genomes as the core's graph networks: compiled once per generation, driven in Rust.

:func:`compile_genome` turns a neat-python genome into the node list the core evaluates
(:class:`gacar._core.Graphs`): neat-python's own ``FeedForwardNetwork.create`` picks the
nodes and their order, so the core computes exactly what ``FeedForwardNetwork.activate``
computes, in float32. Slots ``0 .. inputs`` hold the inputs (neat-python's input keys
``-1, -2, ...`` in that order), slot ``inputs + k`` the ``k``-th evaluated node.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from typing import Any

import numpy as np
from neat.nn import FeedForwardNetwork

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
    net = FeedForwardNetwork.create(genome, config)
    slots = {key: k for k, key in enumerate(genome_config.input_keys)}
    nodes: list[Node] = []
    for key, _act, _agg, bias, response, links in net.node_evals:
        gene = genome.nodes[key]
        wired = [(slots[source], float(weight)) for source, weight in links]
        nodes.append((gene.activation, gene.aggregation, float(bias), float(response), wired))
        slots[key] = len(slots)
    outputs = []
    for key in genome_config.output_keys:
        if key not in slots:
            nodes.append(("identity", "sum", 0.0, 1.0, []))
            slots[key] = len(slots)
        outputs.append(slots[key])
    return nodes, outputs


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
