"""The bounds of what the simulation core can measure of a drive, checked over every
drive of every stored generation at once (:func:`check_measurements`), so that a run
file's measurements are ones a car could have driven.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gacar._core import STEPS_PER_SECOND, steps_in
from gacar.config import TrainConfig
from gacar.geometry import STRAIGHT_CHECKPOINTS, TURN_SCORES
from gacar.roads import seed64
from gacar.runs.codec import RunFileError
from gacar.runs.records import StoredGeneration
from gacar.terrain import MAX_ROADS

if TYPE_CHECKING:
    from gacar.terrain import Terrain

#: The score of a checkpoint: 1 on a straight tile, the turn parabola's on a turn.
LEAST_SCORE, MOST_SCORE = min(1, *TURN_SCORES), max(1, *TURN_SCORES)
#: Checkpoints of a straight tile and of a turn (the fewest and the most a tile has).
LEAST_PER_TILE, MOST_PER_TILE = sorted((STRAIGHT_CHECKPOINTS, len(TURN_SCORES)))
#: How far the straight-line displacement may exceed the path driven, relative to it:
#: both are float32 lengths, each off by a few float32 roundings (2**-24 each) at most.
DISPLACEMENT_TOLERANCE = 1e-5


def check_measurements(
    generations: list[StoredGeneration],
    m: dict[str, np.ndarray],
    config: TrainConfig,
    where: str,
    terrain: Terrain | None,
) -> None:
    """Refuses a measurement the simulation core (``rust/src/shard.rs``: ``after_move``
    and ``measurement``) cannot give, every drive of every generation at once (``m``:
    :func:`measurement_panels`). A car drives step after step (``STEPS_PER_SECOND`` a second) until
    it crashes, finishes (crosses the finish line: the last checkpoint, or in the
    efficiency mode the mid-track one) or has driven the lifetime's
    ``steps_in(lifetime)`` steps; so, per drive:

    * ``alive_time`` is ``steps / STEPS_PER_SECOND`` for a whole number of steps from 1
      to the lifetime's, all of them unless the car crashed or finished;
    * ``finish_time`` is NaN unless the car finished, then its ``alive_time``; a car
      that crashed did not finish; ``completed`` (it passed the last checkpoint) means
      it finished, and outside the efficiency mode a finish is a completed road;
    * ``checkpoints_passed`` is 0 to the most checkpoints a road of the run's tile count
      has, :data:`MOST_PER_TILE` a tile (a turn's), and once completed at least
      :data:`LEAST_PER_TILE` a tile (a straight's). The tile count is the config's
      ``terrain.roads`` in a run that generates its terrains; a run on one road may
      drive a terrain of its own, so there it is :data:`~gacar.terrain.MAX_ROADS`
      without the ``terrain``. On the ``terrain`` given (the run's first training
      terrain), the bound is its exact count and the car completed exactly when it
      passed them all;
    * ``checkpoint_score`` is a whole number, :data:`LEAST_SCORE` to :data:`MOST_SCORE`
      times ``checkpoints_passed`` (the least and most a checkpoint scores); on the
      ``terrain`` given, exactly the sum of the scores of the checkpoints passed;
    * ``distance`` and ``displacement`` are finite and >= 0, the displacement at most
      the distance, within :data:`DISPLACEMENT_TOLERANCE`;
    * ``average_speed`` is ``distance / alive_time`` as the core divides (float64);

    and a generation's ``agent_steps`` are its drives' steps, which are also the lengths
    of its recorded outputs."""
    limits = np.array([steps_in(g.stats.lifetime) for g in generations])[:, None, None]
    alive, finish = m["alive_time"], m["finish_time"]
    crashed, completed = m["crashed"], m["completed"]
    passed, score = m["checkpoints_passed"], m["checkpoint_score"]
    distance, displacement = m["distance"], m["displacement"]
    one_road = config.terrains == 1 and config.new_terrains_every == 0
    tiles = MAX_ROADS if one_road else config.terrain.roads
    most = np.full(passed.shape, MOST_PER_TILE * tiles, np.int64)
    least = np.full(passed.shape, LEAST_PER_TILE * (1 if one_road else tiles), np.int64)
    exact = np.zeros(passed.shape, bool)
    expected = np.zeros(passed.shape)
    if terrain is not None:
        scores = np.concatenate([_tile_scores(t.kind) for t in terrain.tiles]).astype(float)
        sums = np.concatenate([[0.0], np.cumsum(scores)])
        seeds = np.array([g.terrain_seeds for g in generations], dtype=object)
        exact[:] = (seeds == seed64(config.terrain.seed))[:, :, None]
        most[exact] = least[exact] = len(scores)
        expected[exact] = sums[np.clip(passed[exact], 0, len(scores))]
    with np.errstate(all="ignore"):  # on hostile values; each is refused below
        steps = np.rint(np.where(np.isfinite(alive), alive, -1.0) * STEPS_PER_SECOND)
        finished = ~np.isnan(finish)
        speed = np.where(alive > 0, distance / np.where(alive > 0, alive, 1.0), 0.0)
        most_distance = distance * (1 + DISPLACEMENT_TOLERANCE)
        lifetime = f"its lifetime's {{limit}} steps of 1/{STEPS_PER_SECOND} s"
        checks = [
            ("alive_time",
             ~np.isfinite(alive) | (steps / STEPS_PER_SECOND != alive) | (steps < 1)
             | (steps > limits),
             f": not a whole number of steps from 1 to {lifetime}"),
            ("alive_time", ~crashed & ~finished & (steps != limits),
             f", but the car neither crashed nor finished, so it drove {lifetime}"),
            ("finish_time", finished & (finish != alive),
             ": neither NaN (did not finish) nor the car's alive_time"),
            ("finish_time", finished & crashed, ", a finish, but the car crashed"),
            ("finish_time", finished & ~completed & (not config.mid_finish),
             ", a finish, but the car did not complete the road (its end is the finish)"),
            ("completed", completed & ~finished, ", but the car did not finish"),
            ("checkpoints_passed", (passed < 0) | (passed > most),
             ": not 0 to {most}, the most checkpoints of its road"),
            ("checkpoints_passed", completed & (passed < least),
             ", but the car completed a road of at least {least} checkpoints"),
            ("completed", exact & (completed != (passed == most)),
             ", but the car passed {passed} of its road's {most} checkpoints"),
            ("checkpoint_score",
             ~np.isfinite(score) | (score != np.rint(score)) | (score < LEAST_SCORE * passed)
             | (score > MOST_SCORE * passed),
             f": not a whole {LEAST_SCORE} to {MOST_SCORE} for each of the {{passed}} "
             "checkpoints passed"),
            ("checkpoint_score", exact & (score != expected),
             ": not {expected}, the scores of the {passed} checkpoints passed"),
            ("distance", ~np.isfinite(distance) | ~(distance >= 0), ": not a length in metres"),
            ("displacement",
             ~np.isfinite(displacement) | ~(displacement >= 0) | (displacement > most_distance),
             ": not a length within the distance driven, {distance!r} m"),
            ("average_speed", m["average_speed"] != speed,
             ": not distance / alive_time, {speed!r}"),
        ]  # fmt: skip
        if "red_lights" in m:
            checks += _rule_checks(m, steps)
    for name, wrong, reason in checks:
        if wrong.any():
            at = tuple(int(i) for i in np.argwhere(wrong)[0])
            n, k, car = at
            text = reason.format(
                limit=int(limits[n, 0, 0]), most=int(most[at]), least=int(least[at]),
                passed=int(passed[at]), expected=expected[at].item(),
                distance=distance[at].item(), speed=speed[at].item(),
            )  # fmt: skip
            raise RunFileError(
                f"{where}: generation {generations[n].stats.generation}: measurement {name} "
                f"of car {car} on training terrain {k} is {m[name][at].item()!r}{text}"
            )
    drives = steps.sum(axis=(1, 2)).astype(np.int64)
    for g, total, mine in zip(generations, drives, steps, strict=True):
        lengths = g.output_lengths
        if g.stats.agent_steps != total or not (lengths is None or np.array_equal(lengths, mine)):
            raise RunFileError(
                f"{where}: generation {g.stats.generation}: {g.stats.agent_steps} agent steps "
                f"(and its output lengths) are not the {total} steps of its alive times"
            )


def _rule_checks(m: dict[str, np.ndarray], steps: np.ndarray) -> list[tuple]:
    """The infractions the core can give a drive of ``steps`` steps: counts >= 0, at
    most one pedestrian hit (it ends the run, as a crash unless the car finished in that
    step), a road has at most a stop line a tile and a car crosses each once (so at most
    :data:`~gacar.terrain.MAX_ROADS` of either), speeding a whole number of the steps
    driven, over at most the distance driven, by a finite excess >= 0 (0 without any
    speeding)."""
    time, metres, excess = m["speeding_time"], m["speeding_distance"], m["speeding_excess"]
    fast = np.rint(np.where(np.isfinite(time), time, -1.0) * STEPS_PER_SECOND)
    hit = m["pedestrians_hit"]
    return [
        (name, (m[name] < 0) | (m[name] > MAX_ROADS), f": not 0 to {MAX_ROADS} lines crossed")
        for name in ("red_lights", "stop_signs")
    ] + [
        ("pedestrians_hit", (hit < 0) | (hit > 1), ": not 0 or 1 (a hit ends the run)"),
        ("pedestrians_hit", (hit == 1) & ~m["crashed"] & np.isnan(m["finish_time"]),
         ", but the car neither crashed nor finished"),
        ("speeding_time", (fast / STEPS_PER_SECOND != time) | (fast < 0) | (fast > steps),
         ": not a whole number of the steps driven"),
        ("speeding_distance",
         ~np.isfinite(metres) | ~(metres >= 0) | (metres > m["distance"])
         | ((fast == 0) & (metres != 0)),
         ": not within the distance driven while speeding"),
        ("speeding_excess",
         ~np.isfinite(excess) | ~(excess >= 0) | ((fast == 0) & (excess != 0)),
         ": not a speed >= 0 over the limit (0 without speeding)"),
    ]  # fmt: skip


def _tile_scores(kind: str) -> tuple[float, ...]:
    """The scores of a tile's checkpoints in driving order (see :mod:`gacar.geometry`)."""
    return (1.0,) * STRAIGHT_CHECKPOINTS if kind == "straight" else TURN_SCORES
