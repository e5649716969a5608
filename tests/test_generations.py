"""gacar.generations.generation_stats: the stats of generations from their arrays, the
one function the trainer and the loader's check both take them from."""

from __future__ import annotations

import math

import numpy as np

from gacar.generations import STATS_MEASUREMENTS, GenerationStats, generation_stats


def _panels(finish, completed, crashed, passed) -> dict[str, np.ndarray]:
    return dict(
        zip(
            ("finish_time", "completed", "crashed", "checkpoints_passed"),
            (np.array(finish, float), np.array(completed, bool), np.array(crashed, bool),
             np.array(passed, np.int64)),
            strict=True,
        )
    )  # fmt: skip


def test_the_stats_of_two_generations_are_the_ones_their_arrays_give():
    nan = math.nan
    fitness = np.array([[1.0, 4.0, 4.0, -2.0], [0.5, 0.5, 0.5, 0.5]])
    panels = _panels(  # 2 generations, 2 terrains, 4 cars
        finish=[[[nan, 31.5, nan, nan], [nan, 29.0, 40.0, nan]], [[nan] * 4, [nan] * 4]],
        completed=[[[0, 1, 0, 0], [0, 1, 1, 0]], [[0] * 4, [0] * 4]],
        crashed=[[[1, 0, 0, 1], [0, 0, 0, 1]], [[1, 1, 0, 0], [0] * 4]],
        passed=[[[3, 40, 12, 1], [5, 40, 40, 2]], [[1, 2, 3, 4], [7, 0, 0, 0]]],
    )
    stats = generation_stats(fitness, panels)
    assert set(panels) == set(STATS_MEASUREMENTS)
    assert stats["best_index"].tolist() == [1, 0]  # the first of tied fittest cars
    assert stats["max_fitness"].tolist() == [4.0, 0.5]
    assert stats["mean_fitness"].tolist() == [1.75, 0.5]
    assert stats["median_fitness"].tolist() == [2.5, 0.5]
    assert stats["completed"].tolist() == [3, 0]
    assert stats["finished"].tolist() == [3, 0]
    assert stats["crashed"].tolist() == [3, 2]
    assert stats["min_finish_time"][0] == 29.0 and math.isnan(stats["min_finish_time"][1])
    assert stats["max_checkpoints"].tolist() == [40, 7]
    names = {f for f in GenerationStats.__dataclass_fields__}
    assert set(stats) == names - {"generation", "lifetime", "agent_steps", "validation", "seconds"}
