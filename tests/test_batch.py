"""The step-wise batch API for external controllers."""

from __future__ import annotations

import numpy as np
import pytest
from tracks import corridor, elbow, random_genomes

import gacar


def test_reset_observes_the_corridor_walls():
    sim = gacar.BatchSim(corridor(half_width=6.0), 3)
    obs = sim.reset()
    assert obs.shape == (3, 6) and obs.dtype == np.float32
    # Right and left rails 6 m away, diagonals 6*sqrt(2), the front beyond the 40 m range,
    # speed zero.
    expected = [6 / 40, 6 * 2**0.5 / 40, 1.0, 6 * 2**0.5 / 40, 6 / 40, 0.0]
    np.testing.assert_allclose(obs, np.tile(expected, (3, 1)), atol=1e-6)


def test_stepping_moves_cars_and_reports_done():
    sim = gacar.BatchSim(corridor(), 2, max_time=1.0)
    sim.reset()
    actions = np.array([[1.0, 0.0], [0.0, 0.0]], np.float32)
    for _ in range(10):
        obs, measurements, done = sim.step(actions)
    assert obs[0, 5] > 0 and obs[1, 5] == 0
    assert measurements.distance[0] > 0 and measurements.distance[1] == 0
    assert not done.any()
    for _ in range(40):
        _, measurements, done = sim.step(actions)
    assert done.all() and measurements.steps.tolist() == [50, 50]


def test_actions_are_checked():
    sim = gacar.BatchSim(corridor(), 2)
    sim.reset()
    with pytest.raises(ValueError, match="actions must be finite, car 1"):
        sim.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 2\)"):
        sim.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="actions must be an array of numbers"):
        sim.step([["fast", "left"], [0, 0]])


def test_batch_stepping_matches_the_replay_of_the_same_outputs():
    track = elbow()
    run = gacar.Simulator(track).evaluate(
        random_genomes(8, seed=2), 10.0, record=gacar.Record(outputs=True)
    )
    sim = gacar.BatchSim(track, 8, max_time=10.0)
    sim.reset()
    for t in range(run.outputs.shape[1]):
        actions = run.outputs[:, t] / gacar.COMMAND_LEVELS
        _, measurements, _ = sim.step(actions)
    for name in gacar.MEASUREMENTS:
        np.testing.assert_array_equal(getattr(measurements, name), getattr(run, name), err_msg=name)


def test_partial_reset_and_seeded_start_noise():
    sim = gacar.BatchSim(corridor(), 4, start_noise=(0.5, 0.05))
    a = sim.reset(seed=11)
    b = sim.reset(seed=11)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(sim.reset(seed=12), a)
    sim.step(np.tile([1.0, 0.0], (4, 1)))
    moved = sim.poses()
    sim.reset(indices=[2])
    poses = sim.poses()
    np.testing.assert_array_equal(poses[[0, 1, 3]], moved[[0, 1, 3]])
    assert abs(poses[2, 0] - 5.0) < 3.0
    with pytest.raises(ValueError, match=r"indices must be in 0\.\.4"):
        sim.reset(indices=[4])
    with pytest.raises(ValueError, match="start_noise"):
        gacar.BatchSim(corridor(), 1, start_noise=(-1.0, 0.0))
    with pytest.raises(ValueError, match="n must be 1 to"):
        gacar.BatchSim(corridor(), 0)


def test_ray_lengths_are_metres():
    sim = gacar.BatchSim(corridor(half_width=6.0), 1)
    sim.reset()
    np.testing.assert_allclose(sim.ray_lengths()[0, [0, 2, 4]], [6.0, 40.0, 6.0], atol=1e-5)
