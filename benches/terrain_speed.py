"""Time ``generate_terrain()`` at the paper's defaults (5000 candidates x 20 roads).

Prints the median wall-clock time of several runs with different seeds; the paper's
figure is "under a second", this package's target is 0.5 s.

    python benches/terrain_speed.py [--runs N]
"""

from __future__ import annotations

import argparse
import statistics
import time

from gacar.terrain import generate_terrain


def main() -> None:
    """Run the benchmark and print the median time."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=21, help="timed runs (default: 21)")
    runs = parser.parse_args().runs
    generate_terrain(seed=0)  # warm-up: imports, first allocations
    seconds = []
    for seed in range(runs):
        began = time.perf_counter()
        generate_terrain(seed=seed)
        seconds.append(time.perf_counter() - began)
    print(
        f"generate_terrain() defaults: median {statistics.median(seconds) * 1000:.1f} ms "
        f"over {runs} runs (min {min(seconds) * 1000:.1f} ms, max {max(seconds) * 1000:.1f} ms)"
    )


if __name__ == "__main__":
    main()
