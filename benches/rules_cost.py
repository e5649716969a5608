"""What the road rules cost the core: the time of the core's steps for the same cars on
the same terrains without rules and with ``RuleSettings()``'s, rounds alternated, medians.

Two populations: random genomes (most crash on the first tile, which holds no rules) and
cars driven along the whole road by the rule-following hand-written driver through
``BatchSim`` (only the core's ``step`` calls are timed, not the driver), so that the cars
meet every sign, light, stop sign and crossing on the way.

    python benches/rules_cost.py [--rounds 5] [--terrains 5] [--cars 1000] [--threads 1]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import gacar
from gacar.rules import rule_sensors
from gacar.test_system import rule_following_driver

#: Steps the driven cars take (60 s of driving).
DRIVEN_STEPS = 3000


def random_rate(simulators: list[gacar.Simulator], genomes: np.ndarray, threads: int) -> float:
    """Agent-steps per second of one panel evaluation of random genomes."""
    started = time.perf_counter()
    results = gacar.evaluate_panel(simulators, genomes, 30.0, threads=threads)
    return sum(r.agent_steps for r in results) / (time.perf_counter() - started)


def driven_rate(tracks: list[gacar.Track], cars: int) -> float:
    """Agent-steps per second of the core's steps of ``cars`` rule-following cars on each
    track (the rule sensors on: the driver reads them), the driver's time left out."""
    seconds = steps = 0.0
    for track in tracks:
        batch = gacar.BatchSim(track, cars, sensors=rule_sensors(True), start_noise=(0.5, 0.02))
        observations = batch.reset(seed=0)
        for _ in range(DRIVEN_STEPS):
            actions = rule_following_driver(observations)
            started = time.perf_counter()
            observations, _, done = batch.step(actions)
            seconds += time.perf_counter() - started
            steps += cars - int(done.sum())
    return steps / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--terrains", type=int, default=5)
    parser.add_argument("--cars", type=int, default=1000)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    terrains = [gacar.generate_terrain(seed=seed) for seed in range(args.terrains)]
    settings = gacar.RuleSettings()
    plain = [gacar.Simulator(t.track()) for t in terrains]
    ruled = [gacar.Simulator(t.track(rules=settings.draw(t))) for t in terrains]
    rng = np.random.default_rng(0)
    genomes = rng.uniform(-1, 1, (args.cars, plain[0].genome_size)).astype(np.float32)
    names = [
        "random genomes, without rules",
        "random genomes, with RuleSettings()",
        "rule-following cars (BatchSim, all threads), without rules",
        "rule-following cars (BatchSim, all threads), with RuleSettings()",
    ]
    rates: dict[str, list[float]] = {name: [] for name in names}
    for _ in range(args.rounds):
        rates[names[0]].append(random_rate(plain, genomes, args.threads))
        rates[names[1]].append(random_rate(ruled, genomes, args.threads))
        rates[names[2]].append(driven_rate([s.track for s in plain], args.cars // 10))
        rates[names[3]].append(driven_rate([s.track for s in ruled], args.cars // 10))
    print(f"{args.cars} random genomes ({args.cars // 10} driven cars) on {args.terrains} "
          f"default terrains, {args.threads} thread(s), median of {args.rounds} alternated "
          "rounds")  # fmt: skip
    print("| cars and road | agent-steps/s |\n| --- | ---: |")
    medians = {name: statistics.median(values) for name, values in rates.items()}
    for name, value in medians.items():
        print(f"| {name} | {value:,.0f} |")
    for kind, (off, on) in {"random genomes": names[:2], "rule-following cars": names[2:]}.items():
        print(f"{kind}: time per agent-step with rules / without: "
              f"{medians[off] / medians[on]:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
