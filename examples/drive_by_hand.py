"""Drive ``gacar/Track-v0`` with a controller written by hand, no learning involved.

The driver steers towards the side with more room (the longer side rays) and sets the
throttle from the free distance ahead, braking when the road ahead closes in. Each episode
is on a new random terrain; the last frame can be saved as a PNG.

    python examples/drive_by_hand.py [--episodes 3] [--seed 0] [--frame last.png]
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import gacar  # importing gacar registers gacar/Track-v0
from gacar.test_system import hand_written_driver


def drive(observation: np.ndarray) -> np.ndarray:
    """Throttle and steer from the five rays (right to left) and the speed, all in [0, 1]:
    the rule of :func:`gacar.test_system.hand_written_driver`, the test system's baseline."""
    return hand_written_driver(observation[None, :])[0]


def ending(terminated: bool, info: dict[str, float]) -> str:
    """How an episode ended, in words."""
    if not terminated:
        return "out of time"
    return "finished" if math.isfinite(info["finish_time"]) else "crashed"


def main() -> None:
    """Drive a few episodes and print how each one went."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3, help="episodes (default 3)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first reset")
    parser.add_argument("--frame", help="write the last frame of the last episode here (PNG)")
    args = parser.parse_args()

    env = gym.make("gacar/Track-v0", terrain=None, render_mode="rgb_array")
    for episode in range(args.episodes):
        observation, _ = env.reset(seed=args.seed if episode == 0 else None)
        total, steps, ended = 0.0, 0, False
        while not ended:
            observation, reward, terminated, truncated, info = env.step(drive(observation))
            total, steps, ended = total + reward, steps + 1, terminated or truncated
        print(
            f"episode {episode}: {ending(terminated, info)} after "
            f"{steps / gacar.STEPS_PER_SECOND:.1f} s, "
            f"return {total:.0f}, progress {info['progress']:.0%}, "
            f"finish time {info['finish_time']:.2f} s"
        )
    if args.frame:
        import matplotlib.image

        matplotlib.image.imsave(args.frame, env.render())
        print(f"wrote {args.frame}")
    env.close()


if __name__ == "__main__":
    main()
