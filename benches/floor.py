"""gacar's agent-steps per second against two C floors: the same work done by hand.

The floors (``shared/bench/limit_floor.c`` and ``shared/bench/limit_floor_simd.c``, built
with ``cc -O3 -march=native``) run 1000 agents that each cast 5 rays against 12 rail
segments, run a 6-5-2 tanh network and move a bicycle model: the scalar floor as a plain
loop per agent, the vectorised floor in structure-of-arrays blocks of 8 agents, with the
crash test (the car's 4 edges against the same segments) and the next checkpoint's
crossing test besides: two estimates of the least one agent-step can cost. In the same run
gacar's ``Simulator.evaluate`` drives 1000 random genomes U(-1, 1) on the default terrain
for 30 s on one thread and on all threads (agent-steps/s as in ``benches/throughput.py``),
and the 1024-car ``TrackVectorEnv`` takes its random actions on all threads (car-steps/s
as in ``benches/gym_speed.py``'s row, one car-step being one agent-step; in a process of
its own each round, as the floors are: stepping the env in this process slowed the
``Simulator.evaluate`` rows after it, all threads 10 M agent-steps/s against 13 M);
every row is the median of ``--repeats`` rounds, each round measuring every row once, so
that floors and gacar are alternated. Without a C compiler or a floor's source the
benchmark says so and exits 0.

    python benches/floor.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from throughput import measure

import gacar
from gacar.terrain import generate_terrain

BENCH = Path(__file__).resolve().parents[2] / "shared" / "bench"
FLOORS = {"scalar floor (C)": "limit_floor.c", "vectorised floor (C)": "limit_floor_simd.c"}
AGENTS, SEGMENTS = 1000, 12
#: The vector env's row: ``gym_speed.py``'s 1024 cars, 48 steps a timed run (its 50,000 car-steps).
ENV_CARS, ENV_STEPS = 1024, 48
VECTOR_ENV = f"gacar TrackVectorEnv, {ENV_CARS} cars, all threads"
#: The script that prints the vector env's car-steps per second, after a warm-up run.
ENV_RATE = f"""
from gym_speed import random_actions, time_vector
from gacar.envs import register_envs
register_envs()
actions = random_actions({ENV_STEPS}, {ENV_CARS})
time_vector(actions, "vector_entry_point")
print({ENV_STEPS * ENV_CARS} / time_vector(actions, "vector_entry_point"))
"""


def floor_rate(binary: Path, steps: int) -> float:
    """Agent-steps per second the floor reports for ``steps`` steps of 1000 agents."""
    out = subprocess.run(
        [str(binary), str(AGENTS), str(SEGMENTS), str(steps)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return float(re.search(r"([\d.]+) agent-steps/s", out).group(1))


def vector_env_rate() -> float:
    """The 1024-car vector env's car-steps per second, measured in a new process."""
    out = subprocess.run(
        [sys.executable, "-c", ENV_RATE],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).parent,
    ).stdout
    return float(out)


def build_floor(compiler: str, source: Path, folder: Path) -> tuple[Path, int]:
    """Builds a floor in ``folder``; returns the binary and the steps that take about 1 s."""
    binary = folder / source.stem
    build = [compiler, "-O3", "-march=native", str(source), "-o", str(binary), "-lm"]
    subprocess.run(build, check=True)
    probe = floor_rate(binary, 20)
    return binary, max(1, round(probe / AGENTS))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    compiler = os.environ.get("CC") or shutil.which("cc")
    missing = [name for name in FLOORS.values() if not (BENCH / name).is_file()]
    if compiler is None or missing:
        why = "no C compiler (cc)" if compiler is None else f"{BENCH / missing[0]} not found"
        print(f"skipped: {why}")
        sys.exit(0)
    sim = gacar.Simulator(generate_terrain(seed=0).track())
    rates: dict[str, list[float]] = {label: [] for label in FLOORS}
    threads = {"gacar, 1 thread": 1, f"gacar, all threads ({os.cpu_count()})": None}
    rates.update({label: [] for label in threads})
    rates[VECTOR_ENV] = []
    with tempfile.TemporaryDirectory() as folder:
        floors = {
            label: build_floor(compiler, BENCH / name, Path(folder))
            for label, name in FLOORS.items()
        }
        # Round by round, so that every rate is measured across the same stretch of time.
        for _ in range(args.repeats):
            for label, (binary, steps) in floors.items():
                rates[label].append(floor_rate(binary, steps))
            for label, count in threads.items():
                rates[label].append(measure(sim, AGENTS, 30.0, count, 1)[0])
            rates[VECTOR_ENV].append(vector_env_rate())
    median = {label: statistics.median(values) for label, values in rates.items()}
    scalar, vector = (median[label] for label in FLOORS)
    print(
        f"{AGENTS} agents; floors: {SEGMENTS} segments per ray; gacar: default terrain, "
        f"random genomes, 30 s; medians of {args.repeats} alternated rounds, "
        f"{os.cpu_count()} cores"
    )
    print("| run | agent-steps/s | / scalar floor | / vectorised floor |")
    print("| --- | ---: | ---: | ---: |")
    for label, rate in median.items():
        print(f"| {label} | {rate:,.0f} | {rate / scalar:.2f} | {rate / vector:.2f} |")
    one, every = (median[label] for label in threads)
    print(f"gacar all threads / 1 thread: {every / one:.2f}")


if __name__ == "__main__":
    main()
