"""The network drawn: its nodes and links, every node's value as the core computes it, and
the values of a drive agreeing with what the simulator's cars did."""

from __future__ import annotations

import numpy as np
import pytest
from tracks import elbow, random_genomes

import gacar
from gacar import _core
from gacar.errors import ReplayMismatch
from gacar.network_drawing import (
    drawn_networks,
    driven_values,
    input_labels,
    network_graph,
    node_values,
    pose_values,
    ray_labels,
)
from gacar.rules import rule_sensors
from gacar.sensors import RaySettings

LAYERS = (6, 5, 2)
#: A graph of two hidden nodes (slots 6 and 7) and two outputs (slots 8 and 9), each
#: written out below by hand.
GRAPH = [
    ("tanh", "sum", 0.5, 1.0, [(0, 1.5), (2, -2.0)]),  # 6
    ("sigmoid", "sum", -0.25, 2.0, [(6, 1.0), (5, 0.5)]),  # 7
    ("tanh", "sum", 0.0, 1.0, [(7, 3.0), (1, -1.0)]),  # 8: throttle
    ("identity", "sum", 0.1, 0.5, [(6, -1.0), (4, 2.0)]),  # 9: steer
]


def rows(n: int, width: int = 6, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).random((n, width), dtype=np.float32)


def test_the_mlp_drawn_has_every_neuron_and_weight() -> None:
    genome = random_genomes(1)[0]
    drawing = network_graph(genome, LAYERS, gacar.SensorConfig())
    nodes = drawing["nodes"]
    assert len(nodes) == 13 and len(drawing["links"]) == 6 * 5 + 5 * 2
    assert [n["label"] for n in nodes[:6]] == [
        "ray -90°", "ray -45°", "ray 0°", "ray +45°", "ray +90°", "speed"
    ]  # fmt: skip
    assert [n["kind"] for n in nodes] == ["input"] * 6 + ["hidden"] * 5 + ["output"] * 2
    assert [n["label"] for n in nodes[11:]] == ["throttle", "steer"]
    # The weight from input 2 to hidden neuron 3 is W1[3, 2], gene 3 * 6 + 2.
    link = next(link for link in drawing["links"] if link[:2] == [2, 6 + 3])
    assert link[2] == pytest.approx(float(genome[3 * 6 + 2]), abs=1e-4)
    # From hidden neuron 4 to the steer: W2[1, 4], after W1 and b1.
    link = next(link for link in drawing["links"] if link[:2] == [6 + 4, 12])
    assert link[2] == pytest.approx(float(genome[35 + 1 * 5 + 4]), abs=1e-4)


def test_rule_inputs_are_labelled() -> None:
    labels = input_labels(rule_sensors(True))
    assert len(labels) == 13
    assert labels[6:] == ["speed limit", "stop line", "red", "yellow", "green", "stop sign",
                          "crossing busy"]  # fmt: skip


def _labels(*degrees: float) -> list[str]:
    """The labels of rays at ``degrees``, through the core's float32 radians."""
    return ray_labels(RaySettings(degrees).config().angles)


def test_rays_at_any_angle_are_labelled_apart() -> None:
    assert _labels(-90, -45, -20, 0, 20, 45, 90) == [
        "ray -90°", "ray -45°", "ray -20°", "ray 0°", "ray +20°", "ray +45°", "ray +90°"
    ]  # fmt: skip
    # A tenth where an angle is not whole; more decimals only where a tenth names two alike.
    assert _labels(-22.5, 0, 22.5, 180) == ["ray -22.5°", "ray 0°", "ray +22.5°", "ray +180°"]
    assert _labels(10.04, 10.03, 12.3) == ["ray +10.04°", "ray +10.03°", "ray +12.3°"]
    assert _labels(10.05, 10.04) == ["ray +10.1°", "ray +10°"]
    assert _labels(0, 0.04, -0.04) == ["ray 0°", "ray +0.04°", "ray -0.04°"]
    assert _labels(179.99, 180, -180) == ["ray +179.99°", "ray +180°", "ray -180°"]
    # Angles one float32 apart in radians are told apart by their numbers.
    assert _labels(0, 1e-7) == ["ray 0° (ray 1)", "ray 0° (ray 2)"]
    sensors = RaySettings((-30, 0, 30), 60).config(["speed_limit"])
    assert input_labels(sensors) == ["ray -30°", "ray 0°", "ray +30°", "speed", "speed limit"]


def test_mlp_node_values_are_the_cores() -> None:
    genome = random_genomes(1, seed=3, layers=(6, 4, 3, 2))[0]
    inputs = rows(50)
    values = node_values(genome, (6, 4, 3, 2), inputs)
    assert values.shape == (50, 6 + 4 + 3 + 2) and values.dtype == np.float32
    np.testing.assert_array_equal(values[:, :6], inputs)
    # The outputs: the core's whole network, bit for bit.
    np.testing.assert_array_equal(values[:, -2:], _core.mlp_outputs([6, 4, 3, 2], genome, inputs))
    # The first hidden layer by numpy's tanh (the core's approximation is within 1e-6).
    w1, b1 = genome[:24].reshape(4, 6), genome[24:28]
    np.testing.assert_allclose(values[:, 6:10], np.tanh(inputs @ w1.T + b1), atol=1e-5)


def test_graph_node_values_are_the_cores() -> None:
    graph = gacar.Graphs([(GRAPH, [8, 9])])
    inputs = rows(40, seed=1)
    values = node_values(graph, LAYERS, inputs)
    assert values.shape == (40, 10)
    np.testing.assert_array_equal(values[:, [8, 9]], graph.activate(inputs)[0])
    x = inputs.astype(np.float64)
    # neat-python's activations: tanh(2.5 z), 1 / (1 + exp(-5 z)).
    n6 = np.tanh(2.5 * (0.5 + 1.5 * x[:, 0] - 2.0 * x[:, 2]))
    n7 = 1 / (1 + np.exp(-5 * (-0.25 + 2.0 * (n6 + 0.5 * x[:, 5]))))
    np.testing.assert_allclose(values[:, 6], n6, atol=1e-5)
    np.testing.assert_allclose(values[:, 7], n7, atol=1e-5)
    np.testing.assert_allclose(values[:, 9], 0.1 + 0.5 * (-n6 + 2.0 * x[:, 4]), atol=1e-5)


def test_the_graph_drawn_goes_left_to_right() -> None:
    drawing = network_graph(gacar.Graphs([(GRAPH, [8, 9])]), LAYERS, gacar.SensorConfig())
    nodes = drawing["nodes"]
    assert len(nodes) == 10 and len(drawing["links"]) == 8
    assert [n["layer"] for n in nodes[6:]] == [1, 2, 3, 3]  # the outputs in the last column
    assert [n["label"] for n in nodes[8:]] == ["throttle", "steer"]
    assert all(nodes[a]["layer"] < nodes[b]["layer"] for a, b, _ in drawing["links"])
    # An output read straight from an input is labelled on the input.
    direct = network_graph(gacar.Graphs([(GRAPH[:1], [5, 6])]), LAYERS, gacar.SensorConfig())
    assert direct["nodes"][5]["label"] == "speed = throttle"


def test_a_drive_by_the_values_is_the_simulators() -> None:
    track = elbow()
    sim = gacar.Simulator(track)
    genomes = random_genomes(8, seed=5)
    recorded = sim.evaluate(genomes, 12.0, record=gacar.Record(outputs=True))
    cars = [1, 4, 6]
    values = driven_values(sim, genomes, cars, 12.0, recorded)
    for k, car_values in zip(cars, values, strict=True):
        steps = int(recorded.steps[k])
        assert car_values.shape == (steps, 13)
        # The commands the simulator's car acted on, as its recorded codes, are those the
        # values give: round(output * 127), halves away from zero.
        scaled = np.clip(car_values[:, 11:], -1, 1) * np.float32(gacar.COMMAND_LEVELS)
        codes = np.sign(scaled) * np.floor(np.abs(scaled.astype(np.float64)) + 0.5)
        np.testing.assert_array_equal(codes, recorded.outputs[k, :steps])
    tampered = sim.evaluate(genomes[::-1].copy(), 12.0)  # the cars in another order
    with pytest.raises(ReplayMismatch, match="does not reproduce the simulator's run"):
        driven_values(sim, genomes, cars, 12.0, tampered)


def test_drawn_networks_follow_the_recorded_poses() -> None:
    sim = gacar.Simulator(elbow())
    genomes = random_genomes(6, seed=7)
    evaluation = sim.evaluate(genomes, 8.0, record=gacar.Record(pose_every=4, rays=True))
    entries = drawn_networks(sim, genomes, [0, 2], evaluation, 8.0, 4)
    assert sorted(entries) == [0, 2]
    for k, entry in entries.items():
        n = int(evaluation.pose_lengths[k])
        activations = np.array(entry["activations"])
        assert activations.shape == (n, 13)
        # The ray inputs at each pose (the last excepted: the car no longer drives there)
        # are the rays the simulator recorded there, over the range.
        rays = evaluation.rays[k, : n - 1] / sim.sensors.range
        np.testing.assert_allclose(activations[:-1, :5], rays, atol=1e-4)
        # The outputs there: the core's network of those inputs (to the page's 1e-4).
        inputs = activations[:, :6].astype(np.float32)
        np.testing.assert_allclose(
            activations[:, 11:], _core.mlp_outputs(LAYERS, genomes[k], inputs), atol=2e-3
        )


def test_pose_values_pick_each_poses_step() -> None:
    values = np.arange(11, dtype=np.float32)[:, None]  # 11 steps driven
    assert pose_values(values, 4)[:, 0].tolist() == [0, 4, 8, 10]  # poses after 0, 4, 8, 11
    assert pose_values(values, 11)[:, 0].tolist() == [0, 10]


@pytest.mark.parametrize(
    ("network", "layers", "message"),
    [
        (random_genomes(1)[0], (6, 5, 3), "an MLP of layers"),
        (random_genomes(1)[0], (6, 4, 2), "a genome of 47 values"),
        (gacar.Graphs([(GRAPH, [8, 9])] * 2), LAYERS, "one graph network at a time"),
    ],
)
def test_networks_that_do_not_fit_are_refused(network, layers, message) -> None:
    with pytest.raises(ValueError, match=message):
        network_graph(network, layers, gacar.SensorConfig())
