"""Trains the paper's experiment (``gacar train --paper``) in both modes over several GA
seeds on the default terrain and prints RESULTS.md's table: first completed generation,
final lifetime, best fitness, minimum finishing time and wall time of each run.

    python benches/paper_results.py --seeds 0 1 2 3 4 --out runs/results
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--modes", nargs="+", default=["consistency", "efficiency"])
    parser.add_argument("--generations", type=int, default=330)
    parser.add_argument("--out", type=Path, default=Path("runs/results"))
    args = parser.parse_args()
    import json

    print(
        "| mode | seed | first completed generation | final lifetime (s) | best fitness "
        "| min finishing time (s) | wall time (s) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for mode in args.modes:
        for seed in args.seeds:
            out = args.out / f"{mode}-seed{seed}"
            command = [
                sys.executable,
                "-m",
                "gacar.cli",
                "train",
                "--quiet",
                "--paper",
                "--mode",
                mode,
                "--seed",
                str(seed),
                "--generations",
                str(args.generations),
                "--out",
                str(out),
            ]
            subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
            s = json.loads((out / "summary.json").read_text())
            first = s["first_completed_generation"]
            finish = s["min_finish_time"]
            print(
                f"| {mode} | {seed} | {'never' if first is None else first} "
                f"| {s['final_lifetime']:.0f} | {s['best_fitness']:.1f} "
                f"| {'-' if finish is None else f'{finish:.2f}'} | {s['wall_seconds']:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
