"""Everything a user holds pickles and copies, and a copy taken mid-episode steps on
exactly like the original (evaluation workers and RL frameworks copy environments)."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

import gacar
from gacar.envs import TRACK_ENV_ID, register_envs


def round_trips(value: object) -> list[object]:
    """``value`` through pickle and through deepcopy."""
    return [pickle.loads(pickle.dumps(value)), copy.deepcopy(value)]


def test_core_settings_and_terrains_round_trip_exactly():
    terrain = gacar.generate_terrain(seed=3)
    track = terrain.track()
    car = gacar.CarConfig(top_speed=31.5)
    sensors = gacar.SensorConfig(angles=[-0.4, 0.0, 0.4], range=22.0)
    for copied in round_trips(terrain):
        assert copied == terrain
    for copied in round_trips(track):
        for name in ("rails", "checkpoints", "scores", "start"):
            np.testing.assert_array_equal(getattr(copied, name), getattr(track, name))
        assert copied.finish == track.finish
    assert all(c == car for c in round_trips(car))
    assert all(c == sensors for c in round_trips(sensors))


def test_a_copied_simulator_evaluates_the_same():
    sim = gacar.Simulator(gacar.generate_terrain(seed=1).track(), layers=(6, 4, 2))
    genomes = np.random.default_rng(0).uniform(-1, 1, (20, sim.genome_size)).astype(np.float32)
    expected = sim.evaluate(genomes, 8.0)
    for copied in round_trips(sim):
        assert copied.layers == (6, 4, 2)
        got = copied.evaluate(genomes, 8.0)
        for name in (*gacar.MEASUREMENTS, "steps"):
            np.testing.assert_array_equal(getattr(got, name), getattr(expected, name))


def test_copied_graph_networks_compute_bit_for_bit_the_same():
    rng = np.random.default_rng(4)
    graphs = gacar.Graphs(
        [
            (
                [
                    (kind, "sum", float(rng.normal()), 0.7, [(0, 0.5), (3, float(rng.normal()))]),
                    ("relu", "sum", -0.25, 1.0, [(6, 1.5), (5, -0.75)]),
                ],
                [6, 7],
            )
            for kind in ("tanh", "sigmoid", "identity")
        ]
    )
    rows = rng.random((50, 6), dtype=np.float32)
    for copied in round_trips(graphs):
        assert [copied.graph(i) for i in range(3)] == [graphs.graph(i) for i in range(3)]
        assert copied.activate(rows).tobytes() == graphs.activate(rows).tobytes()


def test_a_batch_copied_mid_episode_steps_on_like_the_original():
    track = gacar.generate_terrain(seed=2).track()
    batch = gacar.BatchSim(track, 70, max_time=6.0, start_noise=(0.5, 0.05))
    batch.reset(seed=4)
    rng = np.random.default_rng(5)
    actions = rng.uniform([0.0, -0.6], [1.0, 0.6], (700, 70, 2))
    for step in actions[:150]:
        _, _, done = batch.step(step)
    copies = round_trips(batch)
    stopped = 0
    for step in actions[150:]:
        restarts = np.flatnonzero(done)
        stopped += len(restarts)
        expected = batch.step(step, restarts)
        for copied in copies:
            got = copied.step(step, restarts)
            np.testing.assert_array_equal(got[0], expected[0])
            np.testing.assert_array_equal(got[2], expected[2])
            for name in (*gacar.MEASUREMENTS, "steps"):
                np.testing.assert_array_equal(getattr(got[1], name), getattr(expected[1], name))
        done = expected[2]
    np.testing.assert_array_equal(copies[0].poses(), batch.poses())
    assert stopped > 70, "cars must crash, time out and restart on the way"


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_a_gym_env_copied_mid_episode_steps_on_like_the_original(render_mode):
    register_envs()
    env = gym.make(TRACK_ENV_ID, render_mode=render_mode, start_noise=(0.3, 0.05))
    env.reset(seed=7)
    for _ in range(40):
        env.step(np.array([0.8, 0.1]))
    if render_mode:
        env.render()
    copies = round_trips(env)
    rng = np.random.default_rng(8)
    episodes = 0
    for _ in range(600):
        action = rng.uniform([0.0, -0.5], [1.0, 0.5])
        expected = env.step(action)
        for copied in copies:
            got = copied.step(action)
            np.testing.assert_array_equal(got[0], expected[0])
            assert got[1:] == expected[1:]
        if expected[2] or expected[3]:
            episodes += 1
            seed = int(rng.integers(1000))
            first = env.reset(seed=seed)
            for copied in copies:
                np.testing.assert_array_equal(copied.reset(seed=seed)[0], first[0])
    assert episodes >= 2
    if render_mode:
        np.testing.assert_array_equal(copies[0].render(), env.render())


def test_a_vector_env_copied_mid_episode_steps_on_like_the_original():
    register_envs()
    envs = gym.make_vec(TRACK_ENV_ID, 16, vectorization_mode="vector_entry_point")
    envs.reset(seed=9)
    rng = np.random.default_rng(10)
    for _ in range(60):
        envs.step(rng.uniform([0.0, -0.5], [1.0, 0.5], (16, 2)))
    copies = round_trips(envs)
    autoresets = 0
    for _ in range(500):
        actions = rng.uniform([0.0, -0.5], [1.0, 0.5], (16, 2))
        expected = envs.step(actions)
        for copied in copies:
            got = copied.step(actions)
            for a, b in zip(got[:4], expected[:4], strict=True):
                np.testing.assert_array_equal(a, b)
            assert got[4].keys() == expected[4].keys()
            for key in expected[4]:
                np.testing.assert_array_equal(got[4][key], expected[4][key])
        autoresets += int(np.sum(expected[2] | expected[3]))
    assert autoresets >= 16, "sub-envs must end and autoreset on the way"
