"""The step-wise batch API for external controllers."""

from __future__ import annotations

import numpy as np
import pytest
from tracks import corridor, elbow, random_genomes

import gacar
from gacar.batch import Episodes
from gacar.fitness import RULE_PENALTIES
from gacar.rules import REPORTED_INFRACTIONS, road_track, rule_sensors
from gacar.terrain import generate_terrain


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


def reference_transitions(episodes, measurements, done, restarts, checkpoints):
    """A step's rewards, ends and info by the numpy expressions the envs used before the
    core computed them (``episodes`` holds the totals, a dict changed in place)."""
    m = measurements
    crash_step = m.crashed & ~episodes["crashed"]
    rewards = 2.0 * (m.checkpoint_score - episodes["score"]) - 15.0 * crash_step
    info = {
        "checkpoint_score": m.checkpoint_score,
        "progress": m.checkpoints_passed / checkpoints,
        "finish_time": np.where(np.isnan(m.finish_time), np.inf, m.finish_time),
    }
    for name, penalty in RULE_PENALTIES.items():
        now = getattr(m, name).astype(np.float64)
        rewards = rewards + penalty * (now - episodes[name])
        episodes[name] = now
        info[name] = now
    terminated = m.crashed | np.isfinite(m.finish_time)
    truncated = done & ~terminated
    episodes["score"], episodes["crashed"] = m.checkpoint_score.copy(), m.crashed.copy()
    for totals in episodes.values():
        totals[restarts] = 0
    rewards[restarts], terminated[restarts], truncated[restarts] = 0.0, False, False
    return rewards, terminated, truncated, info


def test_step_episodes_gives_the_numpy_transitions_bit_for_bit():
    rules = gacar.RuleSettings(limit_signs=0.8, lights=0.4, stop_signs=0.4, crossings=1.0,
                               limits=(30.0,))  # fmt: skip
    track = road_track(generate_terrain(seed=4, roads=6, candidates=200), rules)
    sensors = rule_sensors(True)
    cars = 96
    sims = [gacar.BatchSim(track, cars, sensors=sensors, max_time=6.0) for _ in range(2)]
    for sim in sims:
        sim.reset(seed=1)
    penalties = [RULE_PENALTIES[name] for name in REPORTED_INFRACTIONS]
    episodes = Episodes(cars, 2.0, 15.0, penalties)
    totals = {"score": np.zeros(cars), "crashed": np.zeros(cars, bool)}
    totals.update({name: np.zeros(cars) for name in REPORTED_INFRACTIONS})
    rng = np.random.default_rng(5)
    restarts = np.array([], dtype=int)
    seen = np.zeros(4)
    for _ in range(900):
        actions = rng.uniform([0.3, -0.4], [1.0, 0.4], (cars, 2))
        obs, measurements, done = sims[0].step(actions, restarts)
        expected = reference_transitions(
            totals, measurements, done, restarts, len(track.checkpoints)
        )
        got_obs, *got = sims[1].step_episodes(actions, episodes, restarts)
        assert got_obs.tobytes() == obs.tobytes()
        for value, want in zip(got[:3], expected[:3], strict=True):
            assert value.dtype == want.dtype and value.tobytes() == want.tobytes()
        assert list(got[3]) == list(expected[3])
        for key, want in expected[3].items():
            assert got[3][key].dtype == np.float64 and got[3][key].tobytes() == want.tobytes()
        seen += [expected[1].sum(), expected[2].sum(), len(restarts), (expected[0] < -40).sum()]
        restarts = np.flatnonzero(expected[1] | expected[2])
    # Crashes, time-outs, restarts and rule penalties all came up.
    assert (seen > 0).all(), seen
