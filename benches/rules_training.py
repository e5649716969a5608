"""What trains an obedient driver on roads with rules: the experiment table of RESULTS.md
("Roads with rules: what trains an obedient driver").

Each variant is a :meth:`gacar.TrainConfig.with_rules` config with some fields changed
(see :data:`VARIANTS`); for every GA seed it trains one run (quiet, in this process) and
drives the exported network (picked on the run's validation roads by the driving score up
to ``TrainConfig.driving_score_bar``, then by time) on
unseen rule roads of each chosen setting (:data:`SETTINGS`), printing per seed and
setting the mean driving score, the completion, the mean finish time, the infractions
per kind and the run's wall time, then a markdown summary per variant and setting.

    python benches/rules_training.py --variants default --seeds 0 1 --terrains 30
    python benches/rules_training.py --variants default best --seeds 0 1 2 3 4 \\
        --terrains 100 --settings preset dense 35-tiles --baseline

``--baseline`` also drives the rule-following hand-written driver
(:func:`gacar.test_system.rule_following_driver`, slow: ~1 s per road) on the same roads.
``--json FILE`` writes every row. ``--list`` prints the variants.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

import numpy as np
from variants import Variants, expanded

import gacar
from gacar.config import TerrainSettings, TrainConfig
from gacar.rules import RULE_LAYERS, RuleSettings
from gacar.test_system import rule_following_driver, test_controller, test_network

#: Denser rules than the preset: twice the lights, stop signs, crossings, more signs.
DENSE = RuleSettings(limit_signs=0.5, lights=0.3, stop_signs=0.2, crossings=0.5)

#: The unseen test settings: rules and test_network keyword arguments.
SETTINGS: dict[str, tuple[RuleSettings, dict[str, Any]]] = {
    "preset": (RuleSettings(), {}),
    "dense": (DENSE, {}),
    "35-tiles": (RuleSettings(), {"roads": 35}),
}


def fitness(
    red: float = -20.0,
    stop: float = -20.0,
    pedestrian: float = -50.0,
    speeding: float = -1.0,
    speeding_term: str = "speeding_time",
    crash: float = -10.0,
    time_bonus: float = 5000.0,
    checkpoints: float = 1.0,
) -> str:
    """A linear fitness as text; the defaults are the ``rules`` preset."""
    terms = {
        "checkpoint_score": checkpoints,
        "crash": crash,
        "inverse_finish_time": time_bonus,
        "red_lights": red,
        "stop_signs": stop,
        "pedestrians_hit": pedestrian,
        speeding_term: speeding,
    }
    return ",".join(f"{k}={v!r}" for k, v in terms.items() if v != 0)


#: Variant name -> (what it changes, keyword changes to TrainConfig.with_rules). The
#: special keys ``population``, ``lifetime`` (a dict of LifetimeSettings fields),
#: ``hidden`` and ``train_rules`` (RuleSettings of the training and validation roads) are
#: expanded by :func:`config_of`.
VARIANTS = Variants(
    {
        "default": ("TrainConfig.with_rules() as it is", {}),
    }
)
variant = VARIANTS.add


# Penalty sizes.
variant("pen-x2.5", "red -50, stop -50, pedestrian -100, speeding -5/s",
        fitness=fitness(-50, -50, -100, -5))  # fmt: skip
variant("pen-x5", "red -100, stop -100, pedestrian -250, speeding -10/s",
        fitness=fitness(-100, -100, -250, -10))  # fmt: skip
variant("pen-speed5", "speeding -5/s only", fitness=fitness(speeding=-5))
variant("pen-dist", "speeding -0.5 per metre over the limit (speeding_distance)",
        fitness=fitness(speeding=-0.5, speeding_term="speeding_distance"))  # fmt: skip
variant("pen-excess", "speeding -20 per worst m/s over the limit (speeding_excess)",
        fitness=fitness(speeding=-20, speeding_term="speeding_excess"))  # fmt: skip
variant("no-time-bonus", "preset without the 5000/finish-time bonus",
        fitness=fitness(time_bonus=0))  # fmt: skip
#: The driving score's penalties made linear around a completed road worth ~700 points
#: (checkpoint_score of a default road; 100 s): a stop sign x0.8 is -0.2 x 700, a red
#: light x0.7 -0.3 x 700, a pedestrian x0.5 -0.5 x 700, a second of speeding -700/100.
PEN_DS = fitness(-210, -140, -350, -7)
variant("pen-ds", "DS-matched: red -210, stop -140, pedestrian -350, speeding -7/s",
        fitness=PEN_DS)  # fmt: skip
# Lifetime.
variant("life-60", "lifetime 60 s, +10 s after 10 stale gens",
        lifetime={"initial": 60.0, "step": 10.0, "patience": 10})  # fmt: skip
variant("life-120", "lifetime 120 s fixed", lifetime={"initial": 120.0, "step": 0.0})
variant("life-30-fast", "lifetime 30 s, +10 s after 5 stale gens",
        lifetime={"initial": 30.0, "step": 10.0, "patience": 5})  # fmt: skip
variant("life-240", "lifetime 240 s fixed (the test limit)",
        lifetime={"initial": 240.0, "step": 0.0})  # fmt: skip

variant("pen-ds+life-240", "pen-ds and lifetime 240 s fixed",
        fitness=PEN_DS, lifetime={"initial": 240.0, "step": 0.0})  # fmt: skip
variant("pen-x2.5+life-240", "pen-x2.5 and lifetime 240 s fixed",
        fitness=fitness(-50, -50, -100, -5), lifetime={"initial": 240.0, "step": 0.0})  # fmt: skip

#: Denser rules to train on (test on the preset): more stop signs, lights, crossings.
TRAIN_DENSE = RuleSettings(limit_signs=0.5, lights=0.3, stop_signs=0.3, crossings=0.5)
B = "pen-x2.5+life-240"
variant("B+dense-train", "training and validation roads with TRAIN_DENSE rules", B,
        train_rules=TRAIN_DENSE)  # fmt: skip
variant("B+terrains2", "2 training terrains per generation", B, terrains=2)
variant("B+hidden16", "layers (13, 16, 2)", B, hidden=16)
variant("B+val5x1", "validation_terrains 5, validation_candidates 1", B,
        validation_terrains=5, validation_candidates=1)  # fmt: skip
variant("B+gens160", "160 generations", B, generations=160)
variant("B+terrains2+gens120", "2 training terrains, 120 generations", B, terrains=2,
        generations=120)  # fmt: skip
variant("B+stop150+gens160", "stop signs -150, 160 generations", B, generations=160,
        fitness=fitness(-50, -150, -100, -5))  # fmt: skip
variant("B+pop40+gens240", "population 40, 240 generations", B, population=40,
        generations=240)  # fmt: skip
variant("default+dense-train", "training and validation roads with TRAIN_DENSE rules",
        train_rules=TRAIN_DENSE)  # fmt: skip

# Behaviour cloning of the rule-following driver first (gacar.imitation; imitate was
# "rule_following" in TrainConfig.with_rules() from here on, "tuned_rule_following" since
# RESULTS.md "A teacher tuned for the driving score"). The imitate-* rows of
# RESULTS.md were measured at commit 85abeba, whose defaults differed from today's (the
# fit on 20 roads x 1 car, every step kept, 20 epochs; 40 generations on 1 road each, 10
# validation roads, mutation scale 1): these variants change today's defaults instead.
variant("no-imitation", "random first generation (the defaults before gacar.imitation)",
        imitate=None)  # fmt: skip
variant("imitate-only", "the cloned network and its mutants, 1 generation", generations=1)
variant("imitate-g40", "40 generations", generations=40)
variant("imitate-g40-fine", "40 generations, mutation scale 0.1", generations=40,
        ga={"mutation_scale": 0.1})  # fmt: skip
variant("imitate-g40-tb20k", "40 generations, time bonus 20000/finish time", generations=40,
        fitness=fitness(-50, -50, -100, -5, time_bonus=20000.0))  # fmt: skip
variant("imitate-g40-speed1", "40 generations, speeding -1/s", generations=40,
        fitness=fitness(-50, -50, -100, -1))  # fmt: skip
variant("imitate-g40-tb20k-speed2",
        "40 generations, time bonus 20000/finish time, speeding -2/s (a second of speeding "
        "costs what a second of time does at 100 s)", generations=40,
        fitness=fitness(-50, -50, -100, -2, time_bonus=20000.0))  # fmt: skip
variant("rules-5k", "the rules preset (time bonus 5000/finish time), the default before rules+time",
        fitness="rules")  # fmt: skip
# Time pressure (RESULTS.md "Time pressure"): tb35k is the rules+time preset, the default now.
variant("tb20k", "time bonus 20000/finish time",
        fitness=fitness(-50, -50, -100, -5, time_bonus=20000.0))  # fmt: skip
variant("tb50k", "time bonus 50000/finish time",
        fitness=fitness(-50, -50, -100, -5, time_bonus=50000.0))  # fmt: skip
variant("tb50k-speed10", "time bonus 50000/finish time, speeding -10/s",
        fitness=fitness(-50, -50, -100, -10, time_bonus=50000.0))  # fmt: skip
variant("tb35k", "time bonus 35000/finish time",
        fitness=fitness(-50, -50, -100, -5, time_bonus=35000.0))  # fmt: skip
variant("tb50k-speed7", "time bonus 50000/finish time, speeding -7/s",
        fitness=fitness(-50, -50, -100, -7, time_bonus=50000.0))  # fmt: skip
variant("tb100k-speed10", "time bonus 100000/finish time, speeding -10/s",
        fitness=fitness(-50, -50, -100, -10, time_bonus=100000.0))  # fmt: skip
variant("tb100k", "time bonus 100000/finish time",
        fitness=fitness(-50, -50, -100, -5, time_bonus=100000.0))  # fmt: skip
variant("imitate-only-h16", "the cloned network of 16 hidden neurons, 1 generation", generations=1,
        hidden=16)  # fmt: skip
variant("h16", "layers (13, 16, 2)", hidden=16)
variant("h16-tb50k", "layers (13, 16, 2), time bonus 50000/finish time", hidden=16,
        fitness=fitness(-50, -50, -100, -5, time_bonus=50000.0))  # fmt: skip
variant("imitate-cmaes40", "CMA-ES from the cloned network, sigma 0.05, 40 generations",
        generations=40, strategy="cmaes", cmaes_sigma=0.05)  # fmt: skip
# More rays (RESULTS.md "More rays"): the default rule run's cars with 9 rays of 40 m (the
# five the teacher reads among them); the first layer follows.
NINE = [-90.0, -45.0, -30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 90.0]
variant("rays9", "9 rays (-90, -45, -30, -15, 0, 15, 30, 45, 90 degrees), 40 m", rays=(NINE, 40.0))


def config_of(name: str, seed: int, extra: dict[str, Any] | None = None) -> TrainConfig:
    """The config of variant ``name`` (with ``extra`` changes on top) for GA ``seed``."""
    changes = dict(VARIANTS[name][1])
    changes.update(extra or {})
    train_rules = changes.pop("train_rules", None)
    changes = expanded(changes, RULE_LAYERS)
    if train_rules is not None:
        changes["terrain"] = TerrainSettings(rules=train_rules)
    return TrainConfig.with_rules(seed=seed, **changes)


def summary(report: Any, wall: float | None = None) -> dict[str, Any]:
    """The figures of one test report."""
    totals = report.infraction_totals()
    scores = [r.driving_score for r in report.results]
    return {
        "driving_score": report.mean_driving_score,
        "min_driving_score": float(np.min(scores)),
        "completed": report.completion_rate,
        "crashed": report.crash_rate,
        "timeouts": report.timeout_rate,
        "finish_time": report.mean_finish_time,
        "red_lights": int(totals["red_lights"]["total"]),
        "stop_signs": int(totals["stop_signs"]["total"]),
        "pedestrians_hit": int(totals["pedestrians_hit"]["total"]),
        "roads_with_pedestrian_hit": sum(r.infractions.pedestrians_hit > 0 for r in report.results),
        "speeding_time": totals["speeding_time"]["total"],
        "speeding_share": float(
            sum(r.infractions.speeding_time for r in report.results)
            / max(sum(r.alive_time for r in report.results), 1e-9)
        ),
        "terrains": report.terrains,
        **({} if wall is None else {"test_wall": wall}),
    }


def run_one(name: str, seed: int, settings: list[str], terrains: int,
            extra: dict[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """Trains variant ``name`` with GA ``seed`` and tests its exported network."""
    config = config_of(name, seed, extra)
    started = time.perf_counter()
    trainer = gacar.train(config)
    wall = time.perf_counter() - started
    last = trainer.history[-1]
    row: dict[str, Any] = {
        "variant": name,
        "seed": seed,
        "wall": wall,
        "generations": len(trainer.history),
        "final_lifetime": last.lifetime,
        "best_generation": trainer.best_generation,
        "agent_steps": sum(s.agent_steps for s in trainer.history),
        "tests": {},
    }
    for setting in settings:
        rules, kw = SETTINGS[setting]
        t0 = time.perf_counter()
        report = test_network(
            trainer.best_genome, trainer.config.layers, terrains=terrains, rules=rules,
            rays=trainer.config.rays, **kw,
        )  # fmt: skip
        row["tests"][setting] = summary(report, time.perf_counter() - t0)
    return row


def baseline(settings: list[str], terrains: int) -> dict[str, Any]:
    """The rule-following driver on the same roads."""
    out = {}
    for setting in settings:
        rules, kw = SETTINGS[setting]
        t0 = time.perf_counter()
        report = test_controller(rule_following_driver, terrains=terrains, rules=rules, **kw)
        out[setting] = summary(report, time.perf_counter() - t0)
    return out


def _fmt_time(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def line(row: dict[str, Any], setting: str) -> str:
    """One printed row."""
    t = row["tests"][setting] if "tests" in row else row
    head = f"{row.get('variant', 'baseline'):>16} seed {row.get('seed', '-')!s:>2} {setting:>8}"
    return (
        f"{head}  DS {t['driving_score']:.3f} (min {t['min_driving_score']:.2f})  "
        f"done {t['completed']:.0%} crash {t['crashed']:.0%}  "
        f"finish {_fmt_time(t['finish_time'])} s  "
        f"red {t['red_lights']} stop {t['stop_signs']} ped {t['pedestrians_hit']} "
        f"speeding {t['speeding_share']:.1%}  "
        + (f"train {row['wall']:.0f} s life {row['final_lifetime']:.0f}" if "wall" in row else "")
    )


def table(rows: list[dict[str, Any]], base: dict[str, Any] | None, settings: list[str],
          terrains: int, seeds: list[int]) -> str:  # fmt: skip
    """Markdown: one line per variant and setting, over its seeds."""
    head = ("| variant | setting | seeds | driving score mean (range) | completion | "
            "finish (s) | red / stop / ped per road | speeding | wall (s) |")  # fmt: skip
    lines = [head, "|" + " --- |" * 9]
    for name in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == name]
        for setting in settings:
            tests = [r["tests"][setting] for r in mine]
            ds = [t["driving_score"] for t in tests]
            times = [t["finish_time"] for t in tests if t["finish_time"] is not None]
            lines.append(_cells(name, setting, mine, tests, ds, times))
    if base:
        for setting in settings:
            t = base[setting]
            lines.append(
                f"| rule-following driver | {setting} | - | {t['driving_score']:.3f} | "
                f"{t['completed']:.0%} | {_fmt_time(t['finish_time'])} | "
                f"{t['red_lights'] / t['terrains']:.2f} / {t['stop_signs'] / t['terrains']:.2f}"
                f" / {t['pedestrians_hit'] / t['terrains']:.2f} | {t['speeding_share']:.1%} | - |"
            )
    return "\n".join(lines)


def _cells(name, setting, mine, tests, ds, times) -> str:
    n = sum(t["terrains"] for t in tests)
    per = {k: sum(t[k] for t in tests) / n for k in ("red_lights", "stop_signs", "pedestrians_hit")}
    walls = [r["wall"] for r in mine]
    return (
        f"| {name} | {setting} | {','.join(str(r['seed']) for r in mine)} | "
        f"{np.mean(ds):.3f} ({min(ds):.2f}-{max(ds):.2f}) | "
        f"{np.mean([t['completed'] for t in tests]):.0%} | "
        f"{_fmt_time(float(np.mean(times)) if times else None)} | "
        f"{per['red_lights']:.2f} / {per['stop_signs']:.2f} / {per['pedestrians_hit']:.2f} | "
        f"{np.mean([t['speeding_share'] for t in tests]):.1%} | "
        f"{np.mean(walls):.0f} ({min(walls):.0f}-{max(walls):.0f}) |"
    )


def main() -> int:
    parser = VARIANTS.parser(__doc__.splitlines()[0])
    parser.add_argument("--settings", nargs="+", default=["preset"], choices=list(SETTINGS))
    parser.add_argument("--baseline", action="store_true", help="drive the rule-following driver")
    parser.add_argument("--json", default=None, help="write every row to this file")
    args = parser.parse_args()
    if VARIANTS.listed(parser, args):
        return 0
    rows = []
    for name in args.variants:
        for seed in args.seeds:
            row = run_one(name, seed, args.settings, args.terrains)
            rows.append(row)
            for setting in args.settings:
                print(line(row, setting), flush=True)
    base = baseline(args.settings, args.terrains) if args.baseline else None
    if base:
        for setting in args.settings:
            print(line(base[setting], setting), flush=True)
    print(table(rows, base, args.settings, args.terrains, args.seeds))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"args": vars(args), "rows": rows, "baseline": base}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
