"""The paper's test system: drive a trained network on fresh random terrains.

A network that only learned its training road is of little use; this drives one network
(a genome and its layer sizes) on ``terrains`` roads it has never seen and reports how
often it gets to the end, how far it gets, how often it crashes and how fast it is.

Choices made here:

* **Terrain seeds** come from ``numpy.random.SeedSequence(seed).generate_state(terrains,
  dtype=uint64)``: 64-bit seeds that look random, so they meet a training terrain's seed
  (0, 1, 2 ... in practice) only by chance (odds about ``terrains / 2**64``), and the
  first ``n`` terrains of a larger test are the ``n`` terrains of a smaller one with the
  same ``seed``. A seed whose candidate search finds no road free of overlaps stops the
  test with that error, rather than being skipped, so that the seeds tested are always
  exactly these.
* **The whole road**: the finish is the last checkpoint (no mid-track finish line), and
  ``max_time`` defaults to :data:`MAX_TIME` (120 s), more than twice the 50 s that the
  best car of a 600-generation default run needs for its 20 tiles; a car still driving
  then counts as timed out.
* **Completed** means the car passed the road's last checkpoint without touching a rail
  (the simulator's ``completed``); **progress** is the share of the road's checkpoints
  it passed; the **finishing time** is averaged over completed terrains only (None when
  none was completed).

Each terrain is its own track, so every terrain gets its own one-car
:class:`gacar.Simulator`; terrains are generated and driven on a pool of threads (the
core releases the GIL), and results come back in seed order whatever the thread count.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gacar.errors import GacarError
from gacar.simulator import Simulator
from gacar.terrain import generate_terrain

#: Default time limit per terrain, seconds: enough to drive the whole default road.
MAX_TIME = 120.0
#: Default number of fresh terrains.
TERRAINS = 100


@dataclass(frozen=True)
class TerrainResult:
    """How the network did on one terrain: ``progress`` is the share of checkpoints
    passed, ``finish_time`` the time to the last checkpoint (None when not reached)."""

    seed: int
    checkpoints: int
    checkpoints_passed: int
    completed: bool
    crashed: bool
    alive_time: float
    finish_time: float | None

    @property
    def progress(self) -> float:
        """Share of the road's checkpoints passed."""
        return self.checkpoints_passed / self.checkpoints


@dataclass(frozen=True)
class TestReport:
    """The outcome of a test: the settings, the per-terrain results and their summary."""

    __test__ = False  # a domain name, not a pytest test class

    seed: int
    roads: int
    straight_ratio: float
    candidates: int
    max_time: float
    results: tuple[TerrainResult, ...]

    @property
    def terrains(self) -> int:
        """Number of terrains driven."""
        return len(self.results)

    @property
    def completion_rate(self) -> float:
        """Share of terrains whose last checkpoint the car reached."""
        return float(np.mean([r.completed for r in self.results]))

    @property
    def mean_progress(self) -> float:
        """Mean share of checkpoints passed."""
        return float(np.mean([r.progress for r in self.results]))

    @property
    def crash_rate(self) -> float:
        """Share of terrains where the car touched a rail."""
        return float(np.mean([r.crashed for r in self.results]))

    @property
    def timeout_rate(self) -> float:
        """Share of terrains where the car was still driving at ``max_time``."""
        return float(np.mean([not (r.completed or r.crashed) for r in self.results]))

    @property
    def mean_finish_time(self) -> float | None:
        """Mean finishing time over the completed terrains; None when none was completed."""
        times = [r.finish_time for r in self.results if r.completed and r.finish_time is not None]
        return float(np.mean(times)) if times else None

    def to_dict(self) -> dict[str, Any]:
        """The summary, the settings and every terrain's result, as plain JSON types."""
        return {
            "completion_rate": self.completion_rate,
            "mean_progress": self.mean_progress,
            "crash_rate": self.crash_rate,
            "mean_finish_time": self.mean_finish_time,
            "timeout_rate": self.timeout_rate,
            "terrains": self.terrains,
            "seed": self.seed,
            "roads": self.roads,
            "straight_ratio": self.straight_ratio,
            "candidates": self.candidates,
            "max_time": self.max_time,
            "per_terrain": [{**asdict(r), "progress": r.progress} for r in self.results],
        }


def terrain_seeds(seed: int, terrains: int) -> list[int]:
    """The terrain seeds of a test with ``seed`` (see the module docstring)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a whole number >= 0, got {seed!r}")
    if isinstance(terrains, bool) or not isinstance(terrains, int) or terrains < 1:
        raise ValueError(f"terrains must be a whole number >= 1, got {terrains!r}")
    state = np.random.SeedSequence(seed).generate_state(terrains, dtype=np.uint64)
    return [int(s) for s in state]


def test_network(
    genome: np.ndarray,
    layers: Sequence[int],
    terrains: int = TERRAINS,
    seed: int = 0,
    roads: int = 20,
    straight_ratio: float = 0.4,
    candidates: int = 5000,
    max_time: float = MAX_TIME,
    threads: int | None = None,
) -> TestReport:
    """Drives ``genome`` (float32, laid out as :mod:`gacar.simulator` says) on
    ``terrains`` fresh terrains of ``roads`` tiles and reports how it did; ``threads``
    (default: all cores) only changes the speed."""
    genome = np.asarray(genome)
    if genome.dtype != np.float32 or genome.ndim != 1:
        raise ValueError(f"genome must be a 1-D float32 array, got {genome.dtype} {genome.shape}")
    if not (isinstance(max_time, (int, float)) and math.isfinite(max_time) and max_time > 0):
        raise ValueError(f"max_time must be a number of seconds > 0, got {max_time!r}")
    if threads is not None and (
        isinstance(threads, bool) or not isinstance(threads, int) or threads < 1
    ):
        raise ValueError(f"threads must be a whole number >= 1, got {threads!r}")
    layers = tuple(layers)
    population = genome[None, :]

    def drive(terrain_seed: int) -> TerrainResult:
        try:
            terrain = generate_terrain(terrain_seed, roads, straight_ratio, candidates)
        except ValueError as exc:
            raise GacarError(f"terrain seed {terrain_seed}: {exc}") from None
        track = terrain.track()
        result = Simulator(track, layers=layers).evaluate(population, max_time, threads=1)
        finish = float(result.finish_time[0])
        return TerrainResult(
            seed=terrain_seed,
            checkpoints=len(track.checkpoints),
            checkpoints_passed=int(result.checkpoints_passed[0]),
            completed=bool(result.completed[0]),
            crashed=bool(result.crashed[0]),
            alive_time=float(result.alive_time[0]),
            finish_time=None if math.isnan(finish) else finish,
        )

    seeds = terrain_seeds(seed, terrains)
    with ThreadPoolExecutor(min(threads or os.cpu_count() or 1, len(seeds))) as pool:
        results = tuple(pool.map(drive, seeds))
    return TestReport(
        seed=seed,
        roads=roads,
        straight_ratio=float(straight_ratio),
        candidates=candidates,
        max_time=float(max_time),
        results=results,
    )


test_network.__test__ = False  # type: ignore[attr-defined]  # not a pytest test either
