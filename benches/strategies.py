"""The paper's GA, CMA-ES and NEAT on the same core, terrains and budget: RESULTS.md's table.

Each run is gacar's default training run (a new default terrain every generation, the
paper's growing lifetime, "racing" fitness, 10 validation terrains picking the exported
network) under one strategy (``TrainConfig.strategy``: ``ga``, ``cmaes`` with its
default step size 0.5 and 75 candidates, ``neat`` with the shipped config, 75 genomes),
run generation by generation until its training drives have used ``--budget``
agent-steps (validation drives not counted: every strategy validates 3 cars a
generation). Its exported network is then driven on 100 unseen terrains of each of the
three settings of ``gacar test`` (20 tiles at 40 % straight, 10 % straight, 35 tiles).
The settings and cells are benches/generalisation.py's. Every run is written as a run
folder (run file, summary, best network, charts) under ``--out``; prints a markdown table
and writes every figure to ``--out/strategies.json``.

    python benches/strategies.py --seeds 0 1 2 3 4 --out runs/strategies
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from generalisation import SETTINGS, cell, summary

from gacar.config import TrainConfig
from gacar.runs.folder import RUN_FILE, RunRecorder, write_run
from gacar.test_system import hand_written_driver, test_controller, test_network
from gacar.trainer import Trainer

STRATEGIES = ("ga", "cmaes", "neat")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/strategies"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--strategies", nargs="+", choices=STRATEGIES, default=STRATEGIES)
    parser.add_argument(
        "--budget", type=int, default=4_000_000, help="training agent-steps per run"
    )
    parser.add_argument("--terrains", type=int, default=100, help="unseen terrains per setting")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    baseline = {
        name: summary(test_controller(hand_written_driver, terrains=args.terrains, **kw))
        for name, kw in SETTINGS.items()
    }
    rows = []
    for strategy in args.strategies:
        for seed in args.seeds:
            rows.append(_run(strategy, seed, args.budget, args.out, args.terrains))
            print(json.dumps(rows[-1]), flush=True)
    (args.out / "strategies.json").write_text(
        json.dumps({"budget": args.budget, "baseline": baseline, "runs": rows}, indent=1) + "\n"
    )
    print(_table(rows, baseline))


def _run(strategy: str, seed: int, budget: int, out: Path, terrains: int) -> dict:
    """Trains one run to the budget, writes its folder and tests its exported network."""
    folder = out / f"{strategy}-seed{seed}"
    config = replace(TrainConfig(strategy=strategy, seed=seed), generations=10_000)
    started = time.perf_counter()
    trainer = Trainer(config)
    recorder = RunRecorder(trainer, folder / RUN_FILE)
    spent = 0
    while spent < budget:
        generation = trainer.step()
        recorder(trainer, generation)
        spent += generation.stats.agent_steps
    recorder.close()
    wall = time.perf_counter() - started
    run_summary = write_run(trainer, folder, wall)
    history = trainer.history
    validated = [s.generation for s in history if s.validation and s.validation.completed == 1]
    best = trainer.best_genome
    tests = {
        name: summary(test_network(best, config.layers, terrains=terrains, **kw))
        for name, kw in SETTINGS.items()
    }
    return {
        "strategy": strategy,
        "seed": seed,
        "generations": len(history),
        "agent_steps": spent,
        "wall_seconds": round(wall, 2),
        "first_training_finish": run_summary["first_completed_generation"],
        "first_all_validation": validated[0] if validated else None,
        "best_fitness": run_summary["best_fitness"],
        "final_max_fitness": history[-1].max_fitness,
        "best_generation": trainer.best_generation,
        "best_validation": run_summary["best_validation"],
        # Per generation: nodes, links of its exported car, population means (NEAT only).
        "network_sizes": trainer.network_sizes if strategy == "neat" else None,
        "tests": tests,
    }


def _table(rows: list[dict], baseline: dict) -> str:
    head = (
        "| strategy | seed | generations | first gen. all 10 validation roads | best fitness "
        "| wall (s) | " + " | ".join(SETTINGS) + " |"
    )
    lines = [head, "|" + " --- |" * (6 + len(SETTINGS))]
    for r in rows:
        cells = " | ".join(cell(r["tests"][name]) for name in SETTINGS)
        first = "never" if r["first_all_validation"] is None else r["first_all_validation"]
        lines.append(
            f"| {r['strategy']} | {r['seed']} | {r['generations']} | {first} "
            f"| {r['best_fitness']:.1f} | {r['wall_seconds']:.1f} | {cells} |"
        )
    for strategy in dict.fromkeys(r["strategy"] for r in rows):
        mine = [r for r in rows if r["strategy"] == strategy]
        cells = []
        for name in SETTINGS:
            done = np.mean([r["tests"][name]["completed"] for r in mine])
            times = [
                r["tests"][name]["finish_time"] for r in mine if r["tests"][name]["finish_time"]
            ]
            mean = f"{np.mean(times):.1f} s" if times else "-"
            cells.append(f"mean {done:.0%} / {mean}")
        wall = np.median([r["wall_seconds"] for r in mine])
        best = np.median([r["best_fitness"] for r in mine])
        lines.append(
            f"| **{strategy}, {len(mine)} seeds** | - | - | - | median {best:.1f} "
            f"| median {wall:.1f} | " + " | ".join(cells) + " |"
        )
    cells_ = " | ".join(cell(baseline[name]) for name in SETTINGS)
    lines.append(f"| hand-written driver (README) | - | - | - | - | - | {cells_} |")
    grown = [r for r in rows if r["network_sizes"]]
    return "\n".join(lines) + ("\n\n" + _size_table(grown) if grown else "")


#: Generations the size table samples (and the last one of each run).
SAMPLED = (0, 10, 25, 50, 75)


def _size_table(rows: list[dict]) -> str:
    """NEAT's networks over each run: nodes / links of each sampled generation's exported
    car (population means in brackets), the network the run exported, the largest
    exported car of any generation."""
    head = ["seed", *(f"gen. {g}" for g in SAMPLED), "last", "exported network", "largest"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]

    def at(sizes: list, g: int) -> str:
        nodes, links, mean_nodes, mean_links = sizes[g]
        return f"{nodes:.0f} / {links:.0f} ({mean_nodes:.1f} / {mean_links:.1f})"

    for r in rows:
        sizes = r["network_sizes"]
        best = sizes[r["best_generation"]]
        largest = max(range(len(sizes)), key=lambda g: (sizes[g][0], sizes[g][1]))
        cells = [
            str(r["seed"]),
            *(at(sizes, g) if g < len(sizes) else "-" for g in SAMPLED),
            f"{len(sizes) - 1}: {at(sizes, len(sizes) - 1)}",
            f"gen. {r['best_generation']}: {best[0]:.0f} / {best[1]:.0f}",
            f"gen. {largest}: {sizes[largest][0]:.0f} / {sizes[largest][1]:.0f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
