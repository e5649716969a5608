"""Steps per second of ``gacar/Track-v0``: the vector env (N cars, one core world, one call
per step) against the single env, and against Gymnasium's SyncVectorEnv of N single envs.

Every car drives the default terrain at random (throttle U(0, 1), steer U(-0.5, 0.5), drawn
beforehand so that only the environments are timed); crashes end episodes every few
seconds, so autoresets are part of the figures. A "car step" is one car advanced by 1/50 s.
Each row is the median of several timed runs after one warm-up run.

    python benches/gym_speed.py [--repeats N] [--car-steps K]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from functools import partial

import gymnasium as gym
import numpy as np

from gacar.envs import TRACK_ENV_ID, register_envs


def random_actions(steps: int, cars: int, seed: int = 0) -> np.ndarray:
    """``(steps, cars, 2)`` float32 actions: throttle U(0, 1), steer U(-0.5, 0.5)."""
    rng = np.random.default_rng(seed)
    low, high = np.array([0.0, -0.5]), np.array([1.0, 0.5])
    return rng.uniform(low, high, (steps, cars, 2)).astype(np.float32)


def time_single(actions: np.ndarray) -> float:
    """Seconds for one TrackEnv (through ``gym.make``) to take ``len(actions)`` steps."""
    env = gym.make(TRACK_ENV_ID)
    env.reset(seed=0)
    began = time.perf_counter()
    for action in actions[:, 0]:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return time.perf_counter() - began


def time_vector(actions: np.ndarray, mode: str) -> float:
    """Seconds for a vector env of ``actions.shape[1]`` cars to take ``len(actions)`` steps."""
    envs = gym.make_vec(TRACK_ENV_ID, actions.shape[1], vectorization_mode=mode)
    envs.reset(seed=0)
    began = time.perf_counter()
    for batch in actions:
        envs.step(batch)
    seconds = time.perf_counter() - began
    envs.close()
    return seconds


def median_seconds(run: Callable[[np.ndarray], float], actions: np.ndarray, repeats: int) -> float:
    """Median wall-clock seconds of ``repeats`` runs after a warm-up run."""
    run(actions)
    return statistics.median(run(actions) for _ in range(repeats))


def main() -> None:
    """Run the benchmark and print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per row (default 5)")
    parser.add_argument(
        "--car-steps", type=int, default=50_000, help="car steps per run (default 50000)"
    )
    args = parser.parse_args()
    register_envs()
    rows = [
        ("TrackEnv (gym.make)", 1, time_single),
        ("SyncVectorEnv", 64, partial(time_vector, mode="sync")),
        ("TrackVectorEnv", 64, partial(time_vector, mode="vector_entry_point")),
        ("TrackVectorEnv", 1024, partial(time_vector, mode="vector_entry_point")),
    ]
    print(f"gacar/Track-v0 on {os.cpu_count()} CPUs, median of {args.repeats} runs")
    print(f"{'env':<20} {'cars':>5} {'env steps/s':>12} {'car steps/s':>12} {'vs single':>9}")
    single = None
    for name, cars, run in rows:
        actions = random_actions(max(1, args.car_steps // cars), cars)
        seconds = median_seconds(run, actions, args.repeats)
        calls, car_steps = len(actions) / seconds, len(actions) * cars / seconds
        single = single or car_steps
        print(
            f"{name:<20} {cars:>5} {calls:>12,.0f} {car_steps:>12,.0f} {car_steps / single:>8.1f}x"
        )


if __name__ == "__main__":
    main()
