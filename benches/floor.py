"""gacar's agent-steps per second against a C floor: the same work done by hand.

The floor (``shared/bench/limit_floor.c``, built with ``cc -O3 -march=native``) runs 1000
agents that each cast 5 rays against 12 rail segments, run a 6-5-2 tanh network and move a
bicycle model: an estimate of the least one agent-step can cost. In the same run gacar's
``Simulator.evaluate`` drives 1000 random genomes U(-1, 1) on the default terrain for 30 s
on one thread and on all threads (agent-steps/s as in ``benches/throughput.py``, median of
``--repeats``). Without a C compiler or the floor's source the benchmark says so and exits 0.

    python benches/floor.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from throughput import measure

import gacar
from gacar.terrain import generate_terrain

SOURCE = Path(__file__).resolve().parents[2] / "shared" / "bench" / "limit_floor.c"
AGENTS, SEGMENTS = 1000, 12


def floor_rate(binary: Path, steps: int) -> float:
    """Agent-steps per second the floor reports for ``steps`` steps of 1000 agents."""
    out = subprocess.run(
        [str(binary), str(AGENTS), str(SEGMENTS), str(steps)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return float(re.search(r"([\d.]+) agent-steps/s", out).group(1))


def measure_floor(compiler: str) -> float:
    """Builds the floor in a temporary folder and runs it for about one second."""
    with tempfile.TemporaryDirectory() as folder:
        binary = Path(folder) / "limit_floor"
        build = [compiler, "-O3", "-march=native", str(SOURCE), "-o", str(binary), "-lm"]
        subprocess.run(build, check=True)
        probe = floor_rate(binary, 20)
        return floor_rate(binary, max(1, round(probe / AGENTS)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    compiler = os.environ.get("CC") or shutil.which("cc")
    if compiler is None or not SOURCE.is_file():
        missing = "no C compiler (cc)" if compiler is None else f"{SOURCE} not found"
        print(f"skipped: {missing}")
        sys.exit(0)
    floor = measure_floor(compiler)
    sim = gacar.Simulator(generate_terrain(seed=0).track())
    one, _ = measure(sim, AGENTS, 30.0, 1, args.repeats)
    every, _ = measure(sim, AGENTS, 30.0, None, args.repeats)
    print(
        f"{AGENTS} agents; floor: {SEGMENTS} segments per ray; gacar: default terrain, "
        f"random genomes, 30 s, median of {args.repeats}, {os.cpu_count()} cores"
    )
    print("| run | agent-steps/s | / floor |")
    print("| --- | ---: | ---: |")
    for label, rate in [
        ("floor (C)", floor),
        ("gacar, 1 thread", one),
        (f"gacar, all threads ({os.cpu_count()})", every),
    ]:
        print(f"| {label} | {rate:,.0f} | {rate / floor:.2f} |")
    print(f"gacar all threads / 1 thread: {every / one:.2f}")


if __name__ == "__main__":
    main()
