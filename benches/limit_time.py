"""Each road's limit against the drivers, on ``gacar test``'s unseen default roads.

For every road: the lower bound (:func:`gacar.limit_time`) and its compute time, the
reference time (:func:`gacar.reference_drive`, step 2 m) and its compute time, the
reference at half the step (the convergence check), and the finishing times of the
planner, the hand-written driver and a network (the default ``gacar train`` driver,
trained here on one thread unless ``--network`` names one). Then the network's time over
the reference by kind of tile: each tile's time from its entry edge to the next (the last
tile's to the finish line), straights, lone turns, U-turns (two turns the same way) and
S-bends (two turns opposite ways), turns paired in driving order.

    python benches/limit_time.py [--terrains 100] [--network RUN|NETWORK.json] [--no-half]
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

import gacar
from gacar import test_system
from gacar.cli import main as gacar_main
from gacar.commands.test import network_to_test
from gacar.geometry import entry_line
from gacar.limit import reference_drive
from gacar.limit.bound import limit_time
from gacar.limit.reference import DEFAULT_STEP
from gacar.networks import as_population
from gacar.roads import test_seeds
from gacar.rules import rule_sensors
from gacar.simulator import Record, Simulator, evaluate_panel
from gacar.terrain import DEFAULT_CANDIDATES, DEFAULT_ROADS, DEFAULT_STRAIGHT_RATIO, Terrain

KINDS = ("straight", "turn", "U-turn", "S-bend")


def tile_kinds(terrain: Terrain) -> list[str]:
    """Each tile's kind: straight, or a turn paired with the next turn in driving order
    (U-turn the same way, S-bend the other way), or a lone turn."""
    kinds = ["straight" if t.kind == "straight" else "" for t in terrain.tiles]
    turns = [(t.exit_dir - t.entry_dir) % 4 for t in terrain.tiles]
    i = 0
    while i < len(kinds):
        if kinds[i] == "":
            if i + 1 < len(kinds) and kinds[i + 1] == "":
                pair = "U-turn" if turns[i] == turns[i + 1] else "S-bend"
                kinds[i] = kinds[i + 1] = pair
                i += 2
                continue
            kinds[i] = "turn"
        i += 1
    return kinds


def crossing_time(times: np.ndarray, points: np.ndarray, line: np.ndarray) -> float | None:
    """When a drive through ``points`` at ``times`` first crosses ``line`` (x1, y1, x2,
    y2), linear between its points; None if it never does."""
    a, b = points[:-1], points[1:]
    c, d = line[:2], line[2:]
    move, edge = b - a, d - c
    denominator = move[:, 0] * edge[1] - move[:, 1] * edge[0]
    gap = c - a
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (gap[:, 0] * edge[1] - gap[:, 1] * edge[0]) / denominator
        v = (gap[:, 0] * move[:, 1] - gap[:, 1] * move[:, 0]) / denominator
    found = np.flatnonzero((u >= 0) & (u < 1) & (v >= 0) & (v <= 1))
    if not found.size:
        return None
    k = int(found[0])
    return float(times[k] + u[k] * (times[k + 1] - times[k]))


def tile_times(
    terrain: Terrain, times: np.ndarray, points: np.ndarray, finish: float
) -> list[float | None]:
    """Each tile's time (s) of a drive through ``points`` at ``times``: entry edge to
    entry edge, the last tile's to ``finish``; None for a tile not driven through."""
    entries: list[float | None] = [0.0]
    for tile in terrain.tiles[1:]:
        line = entry_line(tile, terrain.tile_size, terrain.road_width)
        entries.append(crossing_time(times, points, line))
    entries.append(finish)
    return [None if a is None or b is None else b - a for a, b in itertools.pairwise(entries)]


def network_source(path: Path | None, folder: Path) -> Path:
    """``path``, or a default driver trained into ``folder`` on one thread."""
    if path is not None:
        return path
    began = time.perf_counter()
    assert gacar_main(["train", "--quiet", "--threads", "1", "--out", str(folder)]) == 0
    print(f"trained the default driver in {time.perf_counter() - began:.1f} s: {folder}")
    return folder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--terrains", type=int, default=100)
    parser.add_argument("--network", type=Path, help="a run folder or network file")
    parser.add_argument("--no-half", action="store_true", help="skip the convergence check")
    args = parser.parse_args()

    seeds = test_seeds(0, args.terrains)
    shape = (DEFAULT_ROADS, DEFAULT_STRAIGHT_RATIO, DEFAULT_CANDIDATES, 1)
    terrains = test_system._terrains(tuple(seeds), *shape)
    bounds, bound_seconds, references, reference_seconds, changes = [], [], [], [], []
    for terrain in terrains:
        began = time.perf_counter()
        bounds.append(limit_time(terrain))
        bound_seconds.append(time.perf_counter() - began)
        began = time.perf_counter()
        references.append(reference_drive(terrain))
        reference_seconds.append(time.perf_counter() - began)
        if not args.no_half:
            half = reference_drive(terrain, step=DEFAULT_STEP / 2).total_time
            changes.append(abs(references[-1].total_time - half) / half)
    reference_times = np.array([r.total_time for r in references])

    settings = {"terrains": args.terrains, "threads": 1}
    planner = test_system.test_planner(**settings)
    hand = test_system.test_controller(test_system.hand_written_driver, **settings)
    with tempfile.TemporaryDirectory() as folder:
        tested = network_to_test(network_source(args.network, Path(folder)))
    network = test_system.test_network(tested.genome, tested.layers, rays=tested.rays, **settings)

    print(f"{args.terrains} default test roads (seed 0); network: {tested.description}")
    print(f"lower bound      mean {np.mean(bounds):7.3f} s")
    print(f"reference        mean {reference_times.mean():7.3f} s (step {DEFAULT_STEP:g} m)")
    if changes:
        print(
            f"halving the step: relative change mean {np.mean(changes):.2e}, max {max(changes):.2e}"
        )
    for name, report in (("planner", planner), ("hand-written", hand), ("network", network)):
        times = np.array(
            [np.nan if r.finish_time is None else r.finish_time for r in report.results]
        )
        ratio = times / reference_times
        below = int(np.sum(times < np.array(bounds)))
        print(
            f"{name:<13} completed {report.completion_rate:6.1%}  mean {np.nanmean(times):7.3f} s  "
            f"over reference mean {np.nanmean(ratio):.4f} max {np.nanmax(ratio):.4f}  "
            f"below the bound on {below} roads"
        )
    planner_times = np.array([r.finish_time or np.inf for r in planner.results])
    within = np.sum((np.array(bounds) <= planner_times) & (planner_times <= 1.03 * reference_times))
    print(f"lower bound <= planner <= 1.03 x reference on {within} of {args.terrains} roads")
    print(
        f"compute per road: bound mean {np.mean(bound_seconds):.3f} s max "
        f"{max(bound_seconds):.3f} s; reference mean {np.mean(reference_seconds):.2f} s max "
        f"{max(reference_seconds):.2f} s"
    )

    # The network's time over the reference's by kind of tile.
    sensors = rule_sensors(None, tested.rays)
    simulators = [Simulator(t.track(), sensors=sensors, layers=tested.layers) for t in terrains]
    drives = evaluate_panel(
        simulators, as_population(tested.genome), test_system.MAX_TIME, threads=1,
        record=Record(pose_every=1),
    )  # fmt: skip
    sums: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0])
    for terrain, drive, reference in zip(terrains, drives, references, strict=True):
        if not drive.completed[0]:
            continue
        steps = int(drive.pose_lengths[0])
        points = drive.poses[0, :steps, :2].astype(float)
        car = tile_times(terrain, np.arange(steps) / gacar.STEPS_PER_SECOND, points,
                         float(drive.finish_time[0]))  # fmt: skip
        planned = tile_times(terrain, reference.time, reference.points, reference.total_time)
        for kind, a, b in zip(tile_kinds(terrain), car, planned, strict=True):
            if a is not None and b is not None:
                sums[kind][0] += a
                sums[kind][1] += b
                sums[kind][2] += 1
    print("kind of tile   tiles  network s  reference s  network / reference")
    for kind in KINDS:
        car_s, ref_s, count = sums[kind]
        if count:
            print(f"{kind:<13} {count:6d}  {car_s:9.1f}  {ref_s:11.1f}  {car_s / ref_s:8.3f}")


if __name__ == "__main__":
    main()
