"""What the road rules cost the core: agent-steps/s of the same genomes on the same
terrains without rules and with ``RuleSettings()``'s, rounds alternated, medians.

    python benches/rules_cost.py [--rounds 5] [--terrains 5] [--cars 1000] [--threads 1]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import gacar


def rate(simulators: list[gacar.Simulator], genomes: np.ndarray, threads: int) -> float:
    """Agent-steps per second of one panel evaluation."""
    started = time.perf_counter()
    results = gacar.evaluate_panel(simulators, genomes, 30.0, threads=threads)
    return sum(r.agent_steps for r in results) / (time.perf_counter() - started)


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
    rates: dict[str, list[float]] = {"without rules": [], "with RuleSettings()": []}
    for _ in range(args.rounds):
        rates["without rules"].append(rate(plain, genomes, args.threads))
        rates["with RuleSettings()"].append(rate(ruled, genomes, args.threads))
    print(f"{args.cars} random genomes on {args.terrains} default terrains, 30 s, "
          f"{args.threads} thread(s), median of {args.rounds} alternated rounds")  # fmt: skip
    print("| road | agent-steps/s |\n| --- | ---: |")
    medians = {name: statistics.median(values) for name, values in rates.items()}
    for name, value in medians.items():
        print(f"| {name} | {value:,.0f} |")
    slower = medians["without rules"] / medians["with RuleSettings()"]
    print(f"time per agent-step with rules / without: {slower:.2f}")


if __name__ == "__main__":
    main()
