"""Agent-steps per second of graph networks (NEAT's form) against the fixed MLP.

Three populations of 75 cars on the default 20-tile terrain: random 6-5-2 MLP genomes
U(-1, 1); the same networks as graphs (``mlp_as_graph``: 7 nodes, 40 links each, so the
cars drive the same roads and the difference is the network's cost); and NEAT's first
generation under the shipped config (6-2 direct, 12 links). Prints the median rate of
several repeats of one ``Simulator.evaluate`` call each (the populations taking turns),
and the MLP's rate over each one's (the target: graphs within 2x of the MLP).

    python benches/graph_speed.py [--repeats 5] [--horizon 30] [--threads N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import gacar
from gacar.simulator import Graphs
from gacar.strategies.neat import NEAT
from gacar.strategies.neat_graph import mlp_as_graph
from gacar.terrain import generate_terrain


def measure(
    sim: gacar.Simulator,
    populations: dict[str, np.ndarray | Graphs],
    horizon: float,
    threads: int | None,
    repeats: int,
) -> dict[str, tuple[float, int]]:
    """Median agent-steps per second and the agent-steps of one call, per population; the
    populations take turns (after one warm-up call each), so that a machine whose speed
    drifts slows them alike."""
    rates: dict[str, list[float]] = {name: [] for name in populations}
    steps = {
        name: sim.evaluate(p, horizon, threads=threads).agent_steps
        for name, p in populations.items()
    }
    for _ in range(repeats):
        for name, population in populations.items():
            started = time.perf_counter()
            result = sim.evaluate(population, horizon, threads=threads)
            rates[name].append(result.agent_steps / (time.perf_counter() - started))
    return {name: (statistics.median(rates[name]), steps[name]) for name in populations}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--horizon", type=float, default=30.0, help="max_time in seconds")
    parser.add_argument("--threads", type=int, default=1, help="0 for all cores")
    args = parser.parse_args()
    threads = args.threads or None
    sim = gacar.Simulator(generate_terrain(seed=0).track())
    genomes = np.random.default_rng(0).uniform(-1, 1, (75, sim.genome_size)).astype(np.float32)
    populations = {
        "MLP 6-5-2": genomes,
        "same MLPs as graphs": Graphs([mlp_as_graph(g) for g in genomes]),
        "NEAT first generation": NEAT(seed=0).ask(),
    }
    print(
        f"default terrain, 75 cars, horizon {args.horizon:g} s, median of {args.repeats}, "
        f"threads {threads or 'all'}, {os.cpu_count()} cores"
    )
    print("| population | links per car | agent-steps per call | agent-steps/s | MLP / this |")
    print("| --- | ---: | ---: | ---: | ---: |")
    measured = measure(sim, populations, args.horizon, threads, args.repeats)
    baseline = measured["MLP 6-5-2"][0]
    for name, population in populations.items():
        rate, steps = measured[name]
        links = 40 if isinstance(population, np.ndarray) else np.mean(population.links)
        print(f"| {name} | {links:g} | {steps:,} | {rate:,.0f} | {baseline / rate:.2f} |")


if __name__ == "__main__":
    main()
