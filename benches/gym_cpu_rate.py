"""Car-steps per CPU second of the 1024-car vector env, and a digest of everything it returned.

Wall-time rates move with whatever else the machine runs; the process's CPU time moves far
less, so two builds compared on a shared machine are compared by it (as ``cpu_rate.py``
compares the core's ``Simulator.evaluate``). The run is ``gym_speed.py``'s 1024-car row:
``TrackVectorEnv`` on the default terrain, random actions (throttle U(0, 1), steer
U(-0.5, 0.5), numpy seed 0) for ``--steps`` steps after ``reset(seed=0)``, ``--runs``
times; the rate is CPU seconds of the steps alone (``time.process_time``; run it with
``RAYON_NUM_THREADS=1`` for one thread's). The digest covers the observations, rewards,
episode ends and info of every step of the last run: two builds that keep every
transition print the same one.

    RAYON_NUM_THREADS=1 python benches/gym_cpu_rate.py [--cars 1024] [--steps 48] [--runs 40]
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import time

import gymnasium as gym
import numpy as np
from gym_speed import random_actions

from gacar.envs import TRACK_ENV_ID, register_envs


def digest_of(steps: list[tuple]) -> str:
    """The first 12 hex digits of a SHA-256 over every array of ``steps``' transitions."""
    digest = hashlib.sha256()
    for observations, rewards, terminated, truncated, info in steps:
        for value in (observations, rewards, terminated, truncated, *info.values()):
            digest.update(np.ascontiguousarray(value).tobytes())
        digest.update(" ".join(info).encode())
    return digest.hexdigest()[:12]


def main() -> None:
    """Run the benchmark and print one line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cars", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=48, help="steps per run (default 48)")
    parser.add_argument("--runs", type=int, default=40, help="timed runs (default 40)")
    args = parser.parse_args()
    register_envs()
    actions = random_actions(args.steps, args.cars)
    envs = gym.make_vec(TRACK_ENV_ID, args.cars, vectorization_mode="vector_entry_point")
    rates = []
    for _ in range(args.runs):
        envs.reset(seed=0)
        started = time.process_time()
        steps = [envs.step(batch) for batch in actions]
        rates.append(args.steps * args.cars / (time.process_time() - started))
    print(
        f"{args.cars} cars, {args.runs} runs of {args.steps} steps: "
        f"{max(rates):,.0f} best, {statistics.median(rates):,.0f} median car-steps per CPU "
        f"second; digest {digest_of(steps)}"
    )


if __name__ == "__main__":
    main()
