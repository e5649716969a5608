"""Trains the paper's experiment (``gacar train --paper``) in both modes over several GA
seeds on the default terrain and prints RESULTS.md's table: first completed generation,
final lifetime, best fitness, minimum finishing time and wall time of each run.

    python benches/paper_results.py --seeds 0 1 2 3 4 --out runs/results

``--backend ray`` runs the seeds as parallel Ray jobs (``--ray-address``, default a
local Ray), each a local ``gacar train`` of ``--cpus-per-run`` threads; the table is the
same, rows in the same order (only the wall times differ). On a cluster of several
machines, ``--out`` must be a folder every node sees (a shared file system).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any


def train(
    mode: str, seed: int, generations: int, out: Path, threads: int | None, retry: bool = False
) -> dict:
    """One ``gacar train --paper`` run; its summary. ``retry``: a run file already in
    ``out`` (left by a worker that died) is resumed, which gives the same run."""
    cli = [sys.executable, "-m", "gacar.cli", "train", "--quiet"]
    if retry and (out / "run.msgpack").exists():
        command = [*cli, "--resume", str(out)]
    else:
        command = [*cli, "--paper", "--mode", mode, "--seed", str(seed), "--out", str(out)]
    command += ["--generations", str(generations)]
    command += ["--threads", str(threads)] if threads else []
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "summary.json").read_text())


def row(mode: str, seed: int, s: dict[str, Any]) -> str:
    first = s["first_completed_generation"]
    finish = s["min_finish_time"]
    return (
        f"| {mode} | {seed} | {'never' if first is None else first} "
        f"| {s['final_lifetime']:.0f} | {s['best_fitness']:.1f} "
        f"| {'-' if finish is None else f'{finish:.2f}'} | {s['wall_seconds']:.1f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--modes", nargs="+", default=["consistency", "efficiency"])
    parser.add_argument("--generations", type=int, default=330)
    parser.add_argument("--out", type=Path, default=Path("runs/results"))
    parser.add_argument("--backend", choices=["local", "ray"], default="local")
    parser.add_argument("--ray-address", metavar="ADDR")
    parser.add_argument("--cpus-per-run", type=int, default=1, help="with --backend ray")
    args = parser.parse_args()
    jobs = [(mode, seed) for mode in args.modes for seed in args.seeds]

    def out(mode: str, seed: int) -> Path:
        return (args.out / f"{mode}-seed{seed}").resolve()

    print(
        "| mode | seed | first completed generation | final lifetime (s) | best fitness "
        "| min finishing time (s) | wall time (s) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    if args.backend == "local":
        for mode, seed in jobs:
            print(row(mode, seed, train(mode, seed, args.generations, out(mode, seed), None)))
            sys.stdout.flush()
        return
    try:
        import ray
    except ImportError:
        print(
            '--backend ray needs Ray, which is not installed: pip install "gacar[ray]"',
            file=sys.stderr,
        )
        sys.exit(2)
    try:
        ray.init(address=args.ray_address, include_dashboard=False, log_to_driver=False)
    except Exception as exc:
        print(f"cannot start or reach the Ray cluster: {str(exc).splitlines()[0]}", file=sys.stderr)
        sys.exit(2)
    remote = ray.remote(train).options(num_cpus=args.cpus_per_run, max_retries=3)
    futures = [
        remote.remote(mode, seed, args.generations, out(mode, seed), args.cpus_per_run, True)
        for mode, seed in jobs
    ]
    for (mode, seed), future in zip(jobs, futures, strict=True):
        print(row(mode, seed, ray.get(future)), flush=True)


if __name__ == "__main__":
    main()
