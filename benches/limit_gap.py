"""How close the evolved driver comes to the reference drive: issue 20's "close the gap".

Each variant is a :class:`gacar.TrainConfig` with some fields changed (see
:data:`VARIANTS`); for every GA seed it trains one run (quiet, in this process, its wall
time measured) and drives the exported network on unseen roads of each of the three test
settings of ``benches/generalisation.py`` (20 tiles at 40 % straight, 10 % straight,
35 tiles). Each road's reference drive (:func:`gacar.reference_drive`) is computed once
per process (about 1.3 s a default road) and gives the measure: the network's finishing
time over the reference, per road (mean over the completed roads), and by kind of tile
(:func:`limit_time.tile_kinds`, :func:`limit_time.tile_times`: summed tile times over
summed reference tile times). ``--baseline`` adds the hand-written driver and the planner
on the same roads.

    python benches/limit_gap.py --variants default hidden8 --seeds 0 1 --terrains 30
    python benches/limit_gap.py --variants default --seeds 0 1 2 3 4 --terrains 100 --baseline

``--json FILE`` writes every row. ``--list`` prints the variants. ``--teachers`` drives
observation-only Python drivers (:data:`TEACHERS`, candidates to imitate) on the default
setting's roads instead of training. ``--cache FILE`` keeps
the reference times (and their tile times) of the roads in a JSON file between processes
(without ``--baseline`` only: the planner needs the drives themselves).
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from generalisation import SETTINGS
from limit_time import KINDS, tile_kinds, tile_times
from variants import Variants, expanded

import gacar
from gacar import test_system
from gacar.config import TrainConfig
from gacar.limit import reference_drive
from gacar.networks import DEFAULT_LAYERS, as_population
from gacar.roads import test_seeds
from gacar.sensors import PAPER_ANGLES
from gacar.simulator import Record, Simulator, evaluate_panel
from gacar.terrain import DEFAULT_CANDIDATES, DEFAULT_ROADS, DEFAULT_STRAIGHT_RATIO, Terrain


def fitness(time_bonus: float = 5000.0, crash: float = -10.0) -> str:
    """The racing fitness as text with these coefficients."""
    return f"checkpoint_score=1.0,crash={crash!r},inverse_finish_time={time_bonus!r}"


#: Variant name -> (what it changes, keyword changes to TrainConfig). The special keys
#: ``population``, ``ga`` (GAConfig fields), ``lifetime`` (LifetimeSettings fields) and
#: ``hidden`` (the hidden layer sizes) are expanded by :func:`config_of`.
VARIANTS = Variants(
    {
        "default": ("TrainConfig() as it is", {}),
        # The default run before issue 20: every variant below changes it, not TrainConfig().
        "old-default": (
            "80 generations, lifetime 15 s +5 s after 15 stale generations",
            {
                "generations": 80,
                "lifetime": {"initial": 15.0, "step": 5.0, "patience": 15},
                "rays": (list(PAPER_ANGLES), 40.0),  # the paper's five, then the default
            },
        ),
    }
)
variant = VARIANTS.add


OLD = "old-default"
variant("hidden8", "layers (6, 8, 2)", OLD, hidden=8)
variant("hidden16", "layers (6, 16, 2)", OLD, hidden=16)
variant("gens200", "200 generations", OLD, generations=200)
variant("life15-fixed-g200", "lifetime 15 s fixed, 200 generations", OLD,
        lifetime={"initial": 15.0, "step": 0.0}, generations=200)  # fmt: skip
variant("life30-fixed-g200", "lifetime 30 s fixed, 200 generations", OLD,
        lifetime={"initial": 30.0, "step": 0.0}, generations=200)  # fmt: skip
variant("life60-tb50k-g200", "lifetime 60 s fixed, time bonus 50000/time, 200 generations", OLD,
        lifetime={"initial": 60.0, "step": 0.0}, fitness=fitness(50000.0),
        generations=200)  # fmt: skip
variant("life60-g200", "lifetime 60 s fixed, 200 generations", OLD,
        lifetime={"initial": 60.0, "step": 0.0}, generations=200)  # fmt: skip
variant("imitate-hand-g200", "imitate the hand-written driver, 200 generations", OLD,
        imitate="hand_written", generations=200)  # fmt: skip

L30 = {"initial": 30.0, "step": 0.0}
variant("life30-fixed-g400", "lifetime 30 s fixed, 400 generations", OLD, lifetime=L30,
        generations=400)  # fmt: skip
variant("life30-fixed-g200-h8", "lifetime 30 s fixed, 200 generations, layers (6, 8, 2)", OLD,
        lifetime=L30, generations=200, hidden=8)  # fmt: skip
variant("life30-fixed-g200-fine", "lifetime 30 s fixed, 200 generations, mutation scale 0.3", OLD,
        lifetime=L30, generations=200, ga={"mutation_scale": 0.3})  # fmt: skip
variant("cmaes-hand-g200",
        "CMA-ES from the cloned hand-written driver, sigma 0.1, lifetime 30 s fixed, 200 gens",
        OLD, strategy="cmaes", imitate="hand_written", cmaes_sigma=0.1, generations=200,
        lifetime=L30)  # fmt: skip
# The rays (RESULTS.md "More rays"): the default run (400 generations, lifetime 30 s) with
# other rays; the first layer follows their count.
FORWARD = [-90.0, -45.0, -20.0, 0.0, 20.0, 45.0, 90.0]
variant("rays7", "7 rays (-90, -45, -20, 0, 20, 45, 90 degrees), 40 m", rays=(FORWARD, 40.0))
variant("rays7-range80", "7 rays (-90, -45, -20, 0, 20, 45, 90 degrees), 80 m",
        rays=(FORWARD, 80.0))  # fmt: skip
variant("range80", "the five rays, 80 m", rays=([-90.0, -45.0, 0.0, 45.0, 90.0], 80.0))
variant("rays7-15", "7 rays (-90, -45, -15, 0, 15, 45, 90 degrees), 40 m",
        rays=([-90.0, -45.0, -15.0, 0.0, 15.0, 45.0, 90.0], 40.0))  # fmt: skip
variant("rays7-even", "7 rays 30 degrees apart (-90 to 90), 40 m",
        rays=([-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0], 40.0))  # fmt: skip
variant("rays9", "9 rays (-90, -45, -30, -15, 0, 15, 30, 45, 90 degrees), 40 m",
        rays=([-90.0, -45.0, -30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 90.0], 40.0))  # fmt: skip
variant("rays9-val30", "9 rays, 30 validation roads", "rays9", validation_terrains=30)
variant("rays9-2roads", "9 rays, 2 training roads a generation", "rays9", terrains=2)
variant("rays9-crash100", "9 rays, crash -100", "rays9", fitness=fitness(crash=-100.0))
variant("rays7-2roads", "7 rays, 2 training roads a generation", "rays7", terrains=2)


def rule_teacher(gain: float, reach: float, push: float) -> Any:
    """The hand-written rule with other gains: steering ``gain`` x the room right less
    left (rays and diagonals), throttle ``push`` x (``reach`` x front - speed); the README's
    rule is (3, 2, 1)."""

    def drive(observations: np.ndarray) -> np.ndarray:
        right, right_diagonal, front, left_diagonal, left, speed = np.asarray(observations).T[:6]
        steer = gain * ((right + right_diagonal) - (left_diagonal + left))
        throttle = push * (reach * front - speed)
        return np.clip(np.stack([throttle, steer], axis=1), -1, 1).astype(np.float32)

    return drive


def speed_teacher(gain: float, turn_speed: float, braking: float, margin: float) -> Any:
    """An observation-only driver shaped on the reference (full speed until a wall is in
    sight, then braking for the turn): the rule's steering x ``gain``, and full throttle
    or brake (10 x the speed error) towards a target speed, the top speed while the front
    ray sees nothing, else the speed from which braking ``braking`` m/s^2 comes down to
    ``turn_speed`` m/s ``margin`` m before the wall ahead."""
    top, reach = gacar.CarConfig().top_speed, gacar.SensorConfig().range

    def drive(observations: np.ndarray) -> np.ndarray:
        right, right_diagonal, front, left_diagonal, left, speed = np.asarray(observations).T[:6]
        steer = gain * ((right + right_diagonal) - (left_diagonal + left))
        room = np.maximum(front * reach - margin, 0.0)
        target = np.where(front >= 0.999, 1.0, np.sqrt(turn_speed**2 + 2 * braking * room) / top)
        throttle = 10.0 * (target - speed)
        return np.clip(np.stack([throttle, steer], axis=1), -1, 1).astype(np.float32)

    return drive


#: The teachers ``--teachers`` drives: name -> controller.
TEACHERS: dict[str, Any] = {
    **{
        f"rule gain {g:g} reach {c:g} push {k:g}": rule_teacher(g, c, k)
        for g, c, k in itertools.product((2, 3, 5), (1.5, 2, 3), (1, 3))
    },
    **{
        f"speed gain {g:g} turn {v:g} m/s braking {a:g} margin {m:g}": speed_teacher(g, v, a, m)
        for g, v, a, m in itertools.product((3, 5), (10, 13, 16, 19), (4, 8, 12), (0, 8))
    },
}


def drive_teachers(count: int, refs: dict[str, Any]) -> None:
    """Each of :data:`TEACHERS` on the default setting's roads: completion, time over
    the reference."""
    shape = {**setting_shape(next(iter(SETTINGS))), "terrains": count, "threads": 1}
    for name, teacher in TEACHERS.items():
        result = controller_ratio(test_system.test_controller(teacher, **shape), refs)
        print(f"{name:>50}  completed {result['completed']:4.0%}  "
              f"over reference {_ratio(result['over_reference'])}", flush=True)  # fmt: skip


def config_of(name: str, seed: int) -> TrainConfig:
    """The config of variant ``name`` for GA ``seed``."""
    return TrainConfig(seed=seed, **expanded(VARIANTS[name][1], DEFAULT_LAYERS))


def setting_shape(setting: str) -> dict[str, Any]:
    """test_network's road keyword arguments of a setting, all of them."""
    kw = SETTINGS[setting]
    return {
        "roads": int(kw.get("roads", DEFAULT_ROADS)),
        "straight_ratio": float(kw.get("straight_ratio", DEFAULT_STRAIGHT_RATIO)),
        "candidates": DEFAULT_CANDIDATES,
    }


def terrains_of(setting: str, count: int) -> tuple[Terrain, ...]:
    """The unseen test roads of a setting (``gacar test``'s seeds, seed 0)."""
    shape = setting_shape(setting)
    return test_system._terrains(
        tuple(test_seeds(0, count)), shape["roads"], shape["straight_ratio"],
        shape["candidates"], 1,
    )  # fmt: skip


def references(setting: str, count: int, cache: dict[str, Any]) -> dict[str, Any]:
    """Each road's reference time and reference tile times, from ``cache`` or computed."""
    key = f"{setting}|{count}"
    if key not in cache:
        began = time.perf_counter()
        totals, tiles = [], []
        for terrain in terrains_of(setting, count):
            reference = reference_drive(terrain)
            totals.append(reference.total_time)
            tiles.append(
                tile_times(terrain, reference.time, reference.points, reference.total_time)
            )
        cache[key] = {"total": totals, "tiles": tiles}
        print(f"references of {setting} ({count} roads): {time.perf_counter() - began:.0f} s",
              flush=True)  # fmt: skip
    return cache[key]


def measure(
    genome: Any, config: TrainConfig, setting: str, count: int, refs: dict[str, Any]
) -> dict[str, Any]:
    """A network of a run of ``config`` (its layers and rays): its completion and time
    over the reference on a setting's roads, per road and per kind of tile."""
    terrains = terrains_of(setting, count)
    simulators = [
        Simulator(t.track(), sensors=config.sensors, layers=config.layers) for t in terrains
    ]
    drives = evaluate_panel(
        simulators, as_population(genome), test_system.MAX_TIME, threads=1,
        record=Record(pose_every=1),
    )  # fmt: skip
    ratios: list[float | None] = []
    sums: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0])
    for terrain, drive, total, planned in zip(
        terrains, drives, refs["total"], refs["tiles"], strict=True
    ):
        if not drive.completed[0]:
            ratios.append(None)
            continue
        finish = float(drive.finish_time[0])
        ratios.append(finish / total)
        steps = int(drive.pose_lengths[0])
        points = drive.poses[0, :steps, :2].astype(float)
        car = tile_times(terrain, np.arange(steps) / gacar.STEPS_PER_SECOND, points, finish)
        for kind, a, b in zip(tile_kinds(terrain), car, planned, strict=True):
            if a is not None and b is not None:
                sums[kind][0] += a
                sums[kind][1] += b
    done = [r for r in ratios if r is not None]
    return {
        "completed": len(done) / count,
        "over_reference": float(np.mean(done)) if done else None,
        "max_over_reference": float(np.max(done)) if done else None,
        "kinds": {k: sums[k][0] / sums[k][1] for k in KINDS if sums[k][1] > 0},
        "kind_seconds": {k: sums[k] for k in KINDS if k in sums},
    }


def controller_ratio(report: Any, refs: dict[str, Any]) -> dict[str, Any]:
    """A test report's completion and mean time over the reference."""
    done = [
        r.finish_time / total
        for r, total in zip(report.results, refs["total"], strict=True)
        if r.finish_time is not None
    ]
    return {
        "completed": report.completion_rate,
        "over_reference": float(np.mean(done)) if done else None,
    }


def run_one(name: str, seed: int, count: int, refs: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Trains variant ``name`` with GA ``seed`` and measures its exported network."""
    config = config_of(name, seed)
    began = time.perf_counter()
    trainer = gacar.train(config)
    wall = time.perf_counter() - began
    row: dict[str, Any] = {
        "variant": name,
        "seed": seed,
        "wall": wall,
        "generations": len(trainer.history),
        "final_lifetime": trainer.history[-1].lifetime,
        "best_generation": trainer.best_generation,
        "tests": {},
    }
    for setting in SETTINGS:
        row["tests"][setting] = measure(
            trainer.best_genome, trainer.config, setting, count, refs[setting]
        )
    return row


def _ratio(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def line(row: dict[str, Any]) -> str:
    """One printed row: a run's three settings."""
    cells = "  ".join(
        f"{t['completed']:.0%} {_ratio(t['over_reference'])}" for t in row["tests"].values()
    )
    kinds = row["tests"][next(iter(SETTINGS))]["kinds"]
    return (
        f"{row['variant']:>20} seed {row['seed']}  {cells}  kinds(20 tiles) "
        + " ".join(f"{k} {v:.3f}" for k, v in kinds.items())
        + f"  wall {row['wall']:.1f} s, best gen {row['best_generation']}, "
        f"life {row['final_lifetime']:.0f} s"
    )


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown: one line per variant, over its seeds (mean of the seeds' ratios)."""
    head = (
        "| variant | seeds | "
        + " | ".join(f"{s}: completed / time over reference" for s in SETTINGS)
        + " | straight / turn / U-turn / S-bend (20 tiles) | wall (s) |"
    )
    lines = [head, "|" + " --- |" * (4 + len(SETTINGS))]
    for name in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == name]
        cells = []
        for setting in SETTINGS:
            tests = [r["tests"][setting] for r in mine]
            ratios = [t["over_reference"] for t in tests if t["over_reference"] is not None]
            cells.append(
                f"{np.mean([t['completed'] for t in tests]):.0%} / "
                f"{_ratio(float(np.mean(ratios)) if ratios else None)}"
            )
        first = [r["tests"][next(iter(SETTINGS))]["kind_seconds"] for r in mine]
        kinds = " / ".join(
            _ratio(sum(f[k][0] for f in first if k in f) / sum(f[k][1] for f in first if k in f))
            if any(k in f for f in first) else "-"
            for k in KINDS
        )  # fmt: skip
        walls = [r["wall"] for r in mine]
        lines.append(
            f"| {name} | {','.join(str(r['seed']) for r in mine)} | {' | '.join(cells)} | "
            f"{kinds} | {np.mean(walls):.0f} ({min(walls):.0f}-{max(walls):.0f}) |"
        )
    return "\n".join(lines)


def main() -> int:
    parser = VARIANTS.parser(__doc__.splitlines()[0])
    parser.add_argument("--baseline", action="store_true", help="the hand-written and planner")
    parser.add_argument("--cache", type=Path, default=None, help="reference times JSON file")
    parser.add_argument("--json", type=Path, default=None, help="write every row to this file")
    parser.add_argument("--teachers", action="store_true", help="drive the teachers, no runs")
    args = parser.parse_args()
    if VARIANTS.listed(parser, args):
        return 0
    use_cache = args.cache is not None and not args.baseline
    cache = json.loads(args.cache.read_text()) if use_cache and args.cache.exists() else {}
    refs = {s: references(s, args.terrains, cache) for s in SETTINGS}
    if use_cache:
        args.cache.write_text(json.dumps(cache))
    if args.teachers:
        drive_teachers(args.terrains, refs[next(iter(SETTINGS))])
        return 0
    base: dict[str, Any] = {}
    if args.baseline:
        for setting in SETTINGS:
            shape = {**setting_shape(setting), "terrains": args.terrains, "threads": 1}
            hand = test_system.test_controller(test_system.hand_written_driver, **shape)
            planner = test_system.test_planner(**shape)
            base[setting] = {
                "hand-written": controller_ratio(hand, refs[setting]),
                "planner": controller_ratio(planner, refs[setting]),
                "mean_reference": float(np.mean(refs[setting]["total"])),
            }
            print(f"{setting}: {json.dumps(base[setting])}", flush=True)
    rows = []
    for name in args.variants:
        for seed in args.seeds:
            rows.append(run_one(name, seed, args.terrains, refs))
            print(line(rows[-1]), flush=True)
    print(table(rows))
    if args.json:
        args.json.write_text(
            json.dumps({"args": {**vars(args), "cache": str(args.cache), "json": str(args.json)},
                        "baseline": base, "rows": rows}, indent=1)
        )  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
