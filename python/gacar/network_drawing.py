"""The network that drives a car, drawn: its nodes, its weighted links and every node's value
as the car drives (the viewer's network panel, what neat-python's ``visualize.draw_net``
shows, with the activations live).

:func:`network_graph` lays out one network, a genome row of the MLP of ``layers`` or a
``Graphs`` of one (NEAT's), as nodes in columns and links ``[source, target, weight]``:
the inputs first (labelled: each ray by its angle, the speed, the rule channels' values),
then the hidden nodes, then the outputs (throttle, steer). A node's index is its *slot*:
the inputs ``0 .. inputs``, then the MLP's layers in turn, or the graph's nodes in
evaluation order (as :mod:`gacar.networks` numbers them).

:func:`node_values` computes every node's value for rows of inputs *by the core itself*:
an MLP one layer at a time, each layer a one-layer MLP of the core (``_core.mlp_outputs``
on the layer's slice of the genome, the same arithmetic as the whole network's), a graph
as a ``Graphs`` whose outputs are all its nodes. Nothing here evaluates a network a
second way. :func:`driven_values` drives cars on a simulator's track with the commands
those values give and checks that every measurement equals what the simulator's own run
of the same networks measured, bit for bit: the values shown are the ones the cars drove
by. :func:`drawn_networks` gives the viewer's ``network`` entries of a few cars (a page
holds one for the fittest few only: every pose carries a value per node).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from gacar._core import Graphs, SensorConfig, mlp_outputs
from gacar.batch import BatchSim
from gacar.errors import ReplayMismatch
from gacar.networks import Genome, Population, member
from gacar.simulator import MEASUREMENTS, RULE_MEASUREMENTS, Evaluation, Simulator

#: What the network's outputs command, in order.
OUTPUT_LABELS = ("throttle", "steer")
#: The labels of each rule channel's inputs (:data:`gacar._core.SENSOR_CHANNELS`), in the
#: order the core observes them.
CHANNEL_LABELS = {
    "speed_limit": ("speed limit",),
    "stop_line": ("stop line", "red", "yellow", "green", "stop sign", "crossing busy"),
}
#: Most decimals of a ray's angle (degrees) in its label: the core's float32 angles hold
#: no more.
MAX_DECIMALS = 5
#: Decimals the viewer keeps of a link's weight and a node's value.
DECIMALS = 4


def input_labels(sensors: SensorConfig) -> list[str]:
    """The network inputs of cars with ``sensors``, labelled in the core's order: each ray
    by its angle from the heading (:func:`ray_labels`), the speed, the channels' (a
    channel of other inputs than :data:`CHANNEL_LABELS` names, by its name and number)."""
    labels = ray_labels(sensors.angles)
    labels.append("speed")
    for channel in sensors.channels:
        count = SensorConfig(angles=[0.0], channels=[channel]).inputs - 2  # less ray, speed
        named = CHANNEL_LABELS.get(channel, ())
        labels += named if len(named) == count else [f"{channel} {k + 1}" for k in range(count)]
    return labels


def ray_labels(angles: Sequence[float]) -> list[str]:
    """Rays at ``angles`` (radians from the heading) labelled by their angle in degrees
    (negative: to the right): whole degrees, a tenth where an angle is not whole, and
    where that still names two rays alike, as many more decimals as set every ray apart
    (up to :data:`MAX_DECIMALS`; rays at one angle are told apart by their number)."""
    degrees = [math.degrees(angle) for angle in angles]
    for decimals in range(1, MAX_DECIMALS + 1):
        labels = [f"ray {_degrees_text(d, decimals)}°" for d in degrees]
        if len(set(labels)) == len(labels):
            return labels
    return [f"{label} (ray {k + 1})" for k, label in enumerate(labels)]


def _degrees_text(degrees: float, decimals: int) -> str:
    """``degrees`` to ``decimals`` decimals, signed, the trailing zeros left out (a whole
    number without its point); zero unsigned."""
    text = f"{degrees:+.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text in ("+0", "-0") else text


def network_graph(network: Genome, layers: Sequence[int], sensors: SensorConfig) -> dict[str, Any]:
    """``network`` (a genome row of an MLP of ``layers``, or a ``Graphs`` of one, which
    ignores ``layers``) for cars with ``sensors``, as the viewer draws it:
    ``{"nodes": [{"label", "kind", "layer"}, ...], "links": [[source, target, weight],
    ...]}``, nodes by slot, every link from a lower layer to a higher one."""
    labels = input_labels(sensors)
    if isinstance(network, Graphs):
        return _graph_drawing(network, labels)
    layers = tuple(layers)
    if layers[0] != len(labels) or layers[-1] != len(OUTPUT_LABELS):
        raise ValueError(
            f"an MLP of layers {layers} for cars of {len(labels)} inputs and "
            f"{len(OUTPUT_LABELS)} commands"
        )
    nodes = [_node(label, "input", 0) for label in labels]
    links = []
    first = 0  # the slot of the layer's first node
    for k, (weights, _) in enumerate(_layer_slices(network, layers)):
        kind = "output" if k == len(layers) - 2 else "hidden"
        here = len(nodes)
        for n in range(len(weights)):
            label = OUTPUT_LABELS[n] if kind == "output" else f"h{k + 1}.{n + 1}"
            nodes.append(_node(label, kind, k + 1))
        for n, row in enumerate(weights.tolist()):
            links += [[first + m, here + n, _rounded(w)] for m, w in enumerate(row)]
        first = here
    return {"nodes": nodes, "links": links}


def _graph_drawing(graph: Graphs, labels: list[str]) -> dict[str, Any]:
    """A graph network's drawing: each node one column right of the deepest node it reads
    (an input's column is 0), the outputs all in the last column."""
    if len(graph) != 1:
        raise ValueError(f"draw one graph network at a time, got {len(graph)}")
    if graph.inputs != len(labels) or graph.outputs != len(OUTPUT_LABELS):
        raise ValueError(
            f"a graph network of {graph.inputs} inputs and {graph.outputs} outputs for cars "
            f"of {len(labels)} inputs and {len(OUTPUT_LABELS)} commands"
        )
    spec, outputs = graph.graph(0)
    depth = [0] * len(labels)
    links = []
    for slot, (_, _, _, _, reads) in enumerate(spec, start=len(labels)):
        depth.append(1 + max((depth[source] for source, _ in reads), default=0))
        links += [[source, slot, _rounded(w)] for source, w in reads]
    last = max(depth[len(labels) :], default=1)
    nodes = [_node(label, "input", 0) for label in labels]
    nodes += [_node(f"n{k + 1}", "hidden", depth[slot]) for k, slot in
              enumerate(range(len(labels), len(depth)))]  # fmt: skip
    for name, slot in zip(OUTPUT_LABELS, outputs, strict=True):
        node = nodes[slot]
        if node["kind"] == "input":  # an input read straight out as a command
            node["label"] += f" = {name}"
        elif node["kind"] == "output":  # one node driving both commands
            node["label"] += f", {name}"
        else:
            nodes[slot] = _node(name, "output", last)
    return {"nodes": nodes, "links": links}


def _node(label: str, kind: str, layer: int) -> dict[str, Any]:
    return {"label": label, "kind": kind, "layer": layer}


def _rounded(value: float) -> float:
    return round(float(value), DECIMALS)


def _layer_slices(genome: np.ndarray, layers: Sequence[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each layer's weights ``(out, in)`` and biases of a genome row laid out as
    :mod:`gacar.simulator` says: ``[W1 (row-major), b1, W2, b2, ...]``."""
    genome = np.asarray(genome, dtype=np.float32)
    slices, at = [], 0
    for fan_in, fan_out in itertools.pairwise(layers):
        weights = genome[at : at + fan_in * fan_out].reshape(fan_out, fan_in)
        at += fan_in * fan_out
        slices.append((weights, genome[at : at + fan_out]))
        at += fan_out
    if at != genome.size:
        raise ValueError(f"a genome of {genome.size} values for layers {tuple(layers)}")
    return slices


def node_values(network: Genome, layers: Sequence[int], inputs: np.ndarray) -> np.ndarray:
    """Every node's value, float32 ``(N, nodes)`` by slot (the inputs first), for each row
    of ``inputs`` ``(N, inputs)``, as the core computes them when the network drives."""
    inputs = np.ascontiguousarray(inputs, dtype=np.float32)
    if isinstance(network, Graphs):
        spec, _ = network.graph(0)
        if not spec:
            return inputs.copy()
        every = Graphs([(spec, list(range(network.inputs, network.inputs + len(spec))))],
                       network.inputs, len(spec))  # fmt: skip
        return np.concatenate([inputs, every.activate(inputs)[0]], axis=1)
    columns = [inputs]
    for fan_in, (weights, bias) in zip(layers[:-1], _layer_slices(network, layers), strict=True):
        layer = np.concatenate([weights.reshape(-1), bias])
        columns.append(mlp_outputs([fan_in, len(bias)], layer, columns[-1]))
    return np.concatenate(columns, axis=1)


def output_slots(network: Genome, layers: Sequence[int]) -> list[int]:
    """The slots of ``network``'s outputs (throttle, steer)."""
    if isinstance(network, Graphs):
        return list(network.graph(0)[1])
    total = sum(layers)
    return list(range(total - layers[-1], total))


def driven_values(
    simulator: Simulator,
    population: Population,
    cars: Sequence[int],
    max_time: float,
    expected: Evaluation,
) -> list[np.ndarray]:
    """Drives ``population``'s networks ``cars`` (indices) on ``simulator``'s track (its
    car and sensors) for at most ``max_time`` s with the commands :func:`node_values`
    gives, and returns each car's node values at every step it drove, ``(steps,
    nodes)``; raises :class:`ReplayMismatch` unless every measurement equals the one of
    ``expected`` (the simulator's evaluation of ``population``) bit for bit."""
    layers = simulator.layers
    networks = [member(population, k) for k in cars]
    batch = BatchSim(simulator.track, len(networks), car=simulator.car,
                     sensors=simulator.sensors, max_time=max_time)  # fmt: skip
    seen = batch.reset()
    slots = [output_slots(network, layers) for network in networks]
    rows: list[list[np.ndarray]] = [[] for _ in networks]
    done = np.zeros(len(networks), dtype=bool)
    while not done.all():
        actions = np.zeros((len(networks), 2), dtype=np.float32)
        for k in np.flatnonzero(~done):
            values = node_values(networks[k], layers, seen[k : k + 1])[0]
            rows[k].append(values)
            actions[k] = values[slots[k]]
        seen, measured, done = batch.step(actions)
    for name in (*MEASUREMENTS, *RULE_MEASUREMENTS, "steps"):
        got, want = np.asarray(getattr(measured, name)), getattr(expected, name)[list(cars)]
        if not np.array_equal(got, want, equal_nan=want.dtype.kind == "f"):
            raise ReplayMismatch(
                "driving by the drawn networks' node values does not reproduce the "
                f"simulator's run: {name} differs"
            )
    return [np.array(car_rows, dtype=np.float32) for car_rows in rows]


def pose_values(values: np.ndarray, pose_every: int) -> np.ndarray:
    """The rows of ``values`` (a car's node values at each step it drove) at its recorded
    poses (:mod:`gacar.viewer`: pose ``j`` after ``min(j * pose_every, steps)`` steps):
    the values the network computed there, the last step's at the final pose, where the
    car no longer drives."""
    steps = len(values)
    at = np.minimum(np.arange(1 + math.ceil(steps / pose_every)) * pose_every, steps - 1)
    return values[at]


def drawn_networks(
    simulator: Simulator,
    population: Population,
    cars: Sequence[int],
    evaluation: Evaluation,
    max_time: float,
    pose_every: int,
) -> dict[int, dict[str, Any]]:
    """The viewer's ``network`` entry (:mod:`gacar.viewer`) of each of ``cars`` (indices
    into ``population``, whose run on ``simulator`` for ``max_time`` s is
    ``evaluation``): its drawing and its node values at each recorded pose, checked by
    :func:`driven_values`."""
    chosen = [int(k) for k in cars]
    values = driven_values(simulator, population, chosen, max_time, evaluation) if chosen else []
    entries = {}
    for k, car_values in zip(chosen, values, strict=True):
        network = member(population, k)
        drawing = network_graph(network, simulator.layers, simulator.sensors)
        shown = pose_values(car_values, pose_every).astype(np.float64).round(DECIMALS)
        entries[k] = {**drawing, "activations": shown.tolist()}
    return entries
