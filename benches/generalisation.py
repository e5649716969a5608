"""Which training scheme drives roads it has never seen: the experiment table of RESULTS.md.

Each scheme is a ``gacar train`` command line; every run's exported network
(``best_network.json``) is then driven by the test system on 100 unseen terrains of
each of three settings (the default 20 tiles at 40 % straight, 10 % straight, and 35
tiles), and so is the README's hand-written driver, the baseline. Prints markdown tables
and writes every figure to ``--out/generalisation.json``.

    python benches/generalisation.py --out runs/generalisation            # schemes, seed 0
    python benches/generalisation.py --seeds 0 1 2 3 4 --schemes default  # the default
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from gacar.network_file import load_network
from gacar.test_system import hand_written_driver, test_controller, test_network

DEFAULT = "default (new terrain every generation, growing lifetime)"
FIXED_4 = ["--terrains", "4", "--new-terrains-every", "0"]
LIFE_60 = ["--lifetime", "60", "--lifetime-step", "0"]
#: Scheme name -> the ``gacar train`` options that make it (on top of the defaults).
SCHEMES: dict[str, list[str]] = {
    "paper (1 road, mode 1, 330 gens)": ["--paper"],
    DEFAULT: [],
    "1 fixed terrain": ["--new-terrains-every", "0"],
    "4 fixed terrains": FIXED_4,
    "8 fixed terrains": ["--terrains", "8", "--new-terrains-every", "0"],
    "16 fixed terrains": ["--terrains", "16", "--new-terrains-every", "0"],
    "4 new terrains every generation": ["--terrains", "4"],
    "4 terrains, new every 10 gens": ["--terrains", "4", "--new-terrains-every", "10"],
    "4 fixed terrains, min fitness": [*FIXED_4, "--panel-fitness", "min"],
    "fixed 60 s lifetime": LIFE_60,
    "4 fixed terrains, fixed 60 s lifetime": [*FIXED_4, *LIFE_60],
    "mode 1 fitness (no time bonus)": ["--mode", "consistency"],
    "no validation (fittest car exported)": ["--validation-terrains", "0"],
}
#: The unseen settings, as test_network keyword arguments.
SETTINGS: dict[str, dict[str, float]] = {
    "20 tiles, 40 % straight": {},
    "20 tiles, 10 % straight": {"straight_ratio": 0.1},
    "35 tiles, 40 % straight": {"roads": 35},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/generalisation"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="GA seeds")
    parser.add_argument(
        "--schemes", nargs="+", default=None, help="'default' or scheme names (default: all)"
    )
    parser.add_argument("--terrains", type=int, default=100, help="unseen terrains per setting")
    args = parser.parse_args()
    if args.schemes == ["default"]:
        schemes = {DEFAULT: []}
    elif args.schemes:
        schemes = {name: SCHEMES[name] for name in args.schemes}
    else:
        schemes = SCHEMES
    args.out.mkdir(parents=True, exist_ok=True)
    baseline = {
        name: summary(test_controller(hand_written_driver, terrains=args.terrains, **kw))
        for name, kw in SETTINGS.items()
    }
    rows = []
    for scheme, options in schemes.items():
        for seed in args.seeds:
            rows.append(_run(scheme, options, seed, args.out, args.terrains))
            print(json.dumps(rows[-1]), flush=True)
    (args.out / "generalisation.json").write_text(
        json.dumps({"baseline": baseline, "runs": rows}, indent=1) + "\n"
    )
    print(_table(rows, baseline))


def _run(scheme: str, options: list[str], seed: int, out: Path, terrains: int) -> dict:
    """Trains one run and tests its exported network on every setting."""
    folder = out / f"{_slug(scheme)}-seed{seed}"
    command = [sys.executable, "-m", "gacar.cli", "train", "--quiet", "--seed", str(seed)]
    command += ["--out", str(folder), *options]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    run_summary = json.loads((folder / "summary.json").read_text())
    network = load_network(folder / "best_network.json")
    tests = {
        name: summary(test_network(network.genome, network.layers, terrains=terrains, **kw))
        for name, kw in SETTINGS.items()
    }
    return {
        "scheme": scheme,
        "options": " ".join(options),
        "seed": seed,
        "generations": run_summary["generations"],
        "wall_seconds": run_summary["wall_seconds"],
        "agent_steps": run_summary["agent_steps"],
        "best_generation": run_summary["best_generation"],
        "tests": tests,
    }


def summary(report) -> dict:
    return {"completed": report.completion_rate, "finish_time": report.mean_finish_time}


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text.lower()).strip("-")[:40]


def cell(test: dict) -> str:
    time = "-" if test["finish_time"] is None else f"{test['finish_time']:.1f} s"
    return f"{test['completed']:.0%} / {time}"


def _table(rows: list[dict], baseline: dict) -> str:
    head = "| scheme | options | seed | wall (s) | " + " | ".join(SETTINGS) + " |"
    lines = [head, "|" + " --- |" * (4 + len(SETTINGS))]
    for r in rows:
        cells = " | ".join(cell(r["tests"][name]) for name in SETTINGS)
        options = f"`{r['options']}`" if r["options"] else "(defaults)"
        lines.append(
            f"| {r['scheme']} | {options} | {r['seed']} | {r['wall_seconds']:.1f} | {cells} |"
        )
    cells = " | ".join(cell(baseline[name]) for name in SETTINGS)
    lines.append(f"| hand-written driver (README) | - | - | - | {cells} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
