"""Agent-steps per CPU second of the core on one thread, and a digest of the results' bits.

Wall-time rates move with whatever else the machine runs; the process's CPU time
(``time.process_time``) moves far less, so two builds compared on a shared machine are
compared by it (BENCHMARKS.md, "Third pass"). ``Simulator.evaluate`` drives ``--cars``
random genomes U(-1, 1) (numpy seed 0, as ``benches/throughput.py`` draws them) on the
default terrain (seed 0) for 30 s on one thread, ``--calls`` times; the line printed gives
the best and the median rate and a digest of the measurements of the last call, which
two builds that keep every trajectory print alike.

    python benches/cpu_rate.py [--cars 1000] [--calls 5]
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import time

import numpy as np

import gacar
from gacar.terrain import generate_terrain

DIGESTED = ("checkpoint_score", "alive_time", "distance", "displacement", "steps", "crashed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cars", type=int, default=1000)
    parser.add_argument("--calls", type=int, default=5)
    args = parser.parse_args()
    sim = gacar.Simulator(generate_terrain(seed=0).track())
    genomes = np.random.default_rng(0).uniform(-1, 1, (args.cars, sim.genome_size))
    genomes = genomes.astype(np.float32)
    rates = []
    for _ in range(args.calls):
        started = time.process_time()
        result = sim.evaluate(genomes, 30.0, threads=1)
        rates.append(result.agent_steps / (time.process_time() - started))
    digest = hashlib.sha256()
    for name in DIGESTED:
        digest.update(np.ascontiguousarray(getattr(result, name)).tobytes())
    print(
        f"{args.cars} cars, {result.agent_steps:,} agent-steps a call: "
        f"best {max(rates):,.0f}, median {statistics.median(rates):,.0f} agent-steps per "
        f"CPU second; digest {digest.hexdigest()[:12]}"
    )


if __name__ == "__main__":
    main()
