"""Agent-steps per second of the core: random genomes on the default 20-tile terrain.

Counts the steps actually simulated (a car stops counting when it crashes or finishes),
for 75 and 1000 cars, on one thread and on all threads; prints the median of several
repeats of one ``Simulator.evaluate`` call each.

    python benches/throughput.py [--repeats 5] [--horizon 30]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import gacar
from gacar.terrain import generate_terrain


def measure(sim: gacar.Simulator, cars: int, horizon: float, threads: int | None, repeats: int):
    """Median agent-steps per second and the agent-steps of one call."""
    genomes = np.random.default_rng(0).uniform(-1, 1, (cars, sim.genome_size)).astype(np.float32)
    rates = []
    for _ in range(repeats):
        started = time.perf_counter()
        result = sim.evaluate(genomes, horizon, threads=threads)
        rates.append(result.agent_steps / (time.perf_counter() - started))
    return statistics.median(rates), result.agent_steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--horizon", type=float, default=30.0, help="max_time in seconds")
    args = parser.parse_args()
    sim = gacar.Simulator(generate_terrain(seed=0).track())
    print(
        f"default terrain, random genomes U(-1, 1), horizon {args.horizon:g} s, "
        f"median of {args.repeats}, {os.cpu_count()} cores"
    )
    print("| cars | threads | agent-steps per call | agent-steps/s |")
    print("| ---: | ---: | ---: | ---: |")
    for cars in (75, 1000):
        for threads in (1, None):
            rate, steps = measure(sim, cars, args.horizon, threads, args.repeats)
            label = "1" if threads == 1 else f"all ({os.cpu_count()})"
            print(f"| {cars} | {label} | {steps:,} | {rate:,.0f} |")


if __name__ == "__main__":
    main()
