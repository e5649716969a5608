"""The faster core gives the same bits: batches split over cores, the GIL released."""

from __future__ import annotations

import threading
import time

import numpy as np
from tracks import random_genomes

import gacar
from gacar.terrain import generate_terrain


def default_track() -> gacar.Track:
    return generate_terrain(seed=0).track()


def test_a_large_batch_steps_like_small_batches():
    # 200 cars make several shards stepped in parallel; batches of 50 are stepped in one
    # shard on the calling thread. Every car must see and do the same in both.
    track = default_track()
    big = gacar.BatchSim(track, 200, max_time=8.0)
    smalls = [gacar.BatchSim(track, 50, max_time=8.0) for _ in range(4)]
    starts = np.asarray(track.start) + np.random.default_rng(1).normal(size=(200, 3)) * 0.3
    big.reset(starts=starts)
    for k, small in enumerate(smalls):
        small.reset(starts=starts[50 * k : 50 * (k + 1)])
    actions = np.random.default_rng(2).uniform([0.0, -1.0], [1.0, 1.0], (300, 200, 2))
    for step in actions:
        obs, measurements, done = big.step(step)
        parts = [small.step(step[50 * k : 50 * (k + 1)]) for k, small in enumerate(smalls)]
        np.testing.assert_array_equal(obs, np.concatenate([p[0] for p in parts]))
        np.testing.assert_array_equal(done, np.concatenate([p[2] for p in parts]))
        for name in (*gacar.MEASUREMENTS, "steps"):
            pieces = [getattr(p[1], name) for p in parts]
            np.testing.assert_array_equal(getattr(measurements, name), np.concatenate(pieces))
    np.testing.assert_array_equal(big.poses(), np.concatenate([s.poses() for s in smalls]))
    np.testing.assert_array_equal(
        big.ray_lengths(), np.concatenate([s.ray_lengths() for s in smalls])
    )
    assert measurements.crashed.any() and not measurements.crashed.all()


def test_a_large_batch_replays_an_evaluation():
    track = default_track()
    run = gacar.Simulator(track).evaluate(
        random_genomes(300, seed=4), 10.0, record=gacar.Record(outputs=True)
    )
    batch = gacar.BatchSim(track, 300, max_time=10.0)
    batch.reset()
    for t in range(run.outputs.shape[1]):
        _, measurements, _ = batch.step(run.outputs[:, t] / gacar.COMMAND_LEVELS)
    for name in gacar.MEASUREMENTS:
        np.testing.assert_array_equal(getattr(measurements, name), getattr(run, name), err_msg=name)


def test_stepping_a_batch_releases_the_gil():
    # A thread woken just as a long step begins runs while it lasts if the step lets go of
    # the GIL; otherwise it waits for the step to return. The step is long (50,000 cars)
    # so that a busy machine's scheduling delay stays well inside it.
    world = gacar.BatchSim(default_track(), 50_000)
    world.reset()
    actions = np.tile([1.0, 0.0], (50_000, 1))
    woken = threading.Event()
    stamps: list[float] = []

    def wait_then_stamp() -> None:
        woken.wait()
        stamps.append(time.perf_counter())

    helper = threading.Thread(target=wait_then_stamp)
    helper.start()
    began = time.perf_counter()
    woken.set()
    world.step(actions)
    ended = time.perf_counter()
    helper.join()
    assert stamps[0] - began < 0.75 * (ended - began)
