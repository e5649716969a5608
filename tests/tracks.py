"""Hand-built tracks for the core's tests (independent of the terrain generator)."""

from __future__ import annotations

import numpy as np

import gacar


def corridor(length: float = 300.0, half_width: float = 6.0, finish: int | None = None):
    """A straight road along +x from x = 0 to ``length``, closed at both ends, with a
    checkpoint scoring 1 every 10 m and the start at (5, 0) heading east."""
    w = half_width
    rails = [[0, -w, length, -w], [0, w, length, w], [0, -w, 0, w], [length, -w, length, w]]
    xs = np.arange(10.0, length, 10.0)
    checkpoints = np.stack([xs, -w * np.ones_like(xs), xs, w * np.ones_like(xs)], axis=1)
    return gacar.Track(
        rails=rails,
        checkpoints=checkpoints,
        scores=np.ones(len(xs)),
        start=(5.0, 0.0, 0.0),
        finish=finish,
    )


def elbow(half_width: float = 6.0):
    """East 100 m, then a right-angle turn north for 100 m: a road that needs a left turn."""
    w = half_width
    rails = [
        [0, -w, 100 + w, -w],
        [100 + w, -w, 100 + w, 100],
        [0, w, 100 - w, w],
        [100 - w, w, 100 - w, 100],
        [0, -w, 0, w],
        [100 - w, 100, 100 + w, 100],
    ]
    east = [[x, -w, x, w] for x in range(10, 100, 10)]
    north = [[100 - w, y, 100 + w, y] for y in range(10, 100, 10)]
    checkpoints = east + north
    return gacar.Track(
        rails=rails,
        checkpoints=checkpoints,
        scores=np.ones(len(checkpoints)),
        start=(5.0, 0.0, 0.0),
    )


def random_genomes(n: int, seed: int = 0, layers=(6, 5, 2)) -> np.ndarray:
    """``n`` genomes with weights uniform in [-1, 1]."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (n, gacar.genome_size(layers))).astype(np.float32)
