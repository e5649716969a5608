"""Evolve a linear driver through the vector env with the cross-entropy method.

A policy is ``tanh(W @ observation + b)``: 6 inputs, 2 outputs (throttle, steer), 14
numbers. Each generation samples one policy per car from a Gaussian, drives all of them at
once in one ``gacar/Track-v0`` vector env (one core world, one call per step), scores each
car by the return of its first episode, and refits the Gaussian to the best quarter.
Finally the mean policy drives a terrain it has never seen. With the defaults the best
car reaches the end of the road within a few generations and the mean return climbs
after it; the whole run takes about 10 s.

    python examples/evolve_vector_env.py [--generations 25] [--cars 64] [--max-time 60]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import gacar  # noqa: F401  (importing gacar registers gacar/Track-v0)

INPUTS, OUTPUTS = 6, 2
GENES = OUTPUTS * INPUTS + OUTPUTS


def act(genomes: np.ndarray, observations: np.ndarray) -> np.ndarray:
    """Actions ``(cars, 2)`` of one linear tanh policy per car, genomes ``(cars, 14)``."""
    weights = genomes[:, : OUTPUTS * INPUTS].reshape(-1, OUTPUTS, INPUTS)
    biases = genomes[:, OUTPUTS * INPUTS :]
    return np.tanh(np.einsum("coi,ci->co", weights, observations) + biases).astype(np.float32)


def first_episode_returns(
    envs: gym.vector.VectorEnv, genomes: np.ndarray, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Return and final progress of each car's first episode, car ``i`` driven by
    ``genomes[i]``. Cars that ended keep driving (autoreset) but no longer count."""
    observations, _ = envs.reset(seed=seed)
    returns, progress = np.zeros(len(genomes)), np.zeros(len(genomes))
    running = np.ones(len(genomes), dtype=bool)
    while running.any():
        observations, rewards, terminated, truncated, info = envs.step(act(genomes, observations))
        returns += np.where(running, rewards, 0.0)
        progress = np.where(running, info["progress"], progress)
        running &= ~(terminated | truncated)
    return returns, progress


def main() -> None:
    """Evolve, print each generation, then test the mean policy on a new terrain."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=25)
    parser.add_argument("--cars", type=int, default=64, help="policies per generation")
    parser.add_argument("--max-time", type=float, default=60.0, help="lifetime, seconds")
    parser.add_argument("--terrain", type=int, default=0, help="training terrain seed")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    envs = gym.make_vec(
        "gacar/Track-v0",
        num_envs=args.cars,
        vectorization_mode="vector_entry_point",
        terrain=args.terrain,
        max_time=args.max_time,
    )
    mean, spread = np.zeros(GENES), np.ones(GENES)
    elites = max(2, args.cars // 4)
    began = time.perf_counter()
    for generation in range(args.generations):
        genomes = mean + spread * rng.standard_normal((args.cars, GENES))
        returns, progress = first_episode_returns(envs, genomes, seed=generation)
        best = np.argsort(returns)[::-1][:elites]
        mean, spread = genomes[best].mean(axis=0), genomes[best].std(axis=0) + 0.05
        print(
            f"generation {generation:2d}: best return {returns[best[0]]:6.0f} "
            f"(progress {progress[best[0]]:4.0%}), mean {returns.mean():6.0f}, "
            f"{time.perf_counter() - began:5.1f} s"
        )
    envs.close()

    unseen = args.terrain + 1000
    test = gym.make_vec(
        "gacar/Track-v0",
        num_envs=1,
        vectorization_mode="vector_entry_point",
        terrain=unseen,
        max_time=args.max_time,
    )
    returns, progress = first_episode_returns(test, mean[np.newaxis], seed=0)
    print(f"mean policy on unseen terrain {unseen}: return {returns[0]:.0f}, ", end="")
    print(f"progress {progress[0]:.0%}")
    test.close()


if __name__ == "__main__":
    main()
