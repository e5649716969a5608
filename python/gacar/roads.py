"""Which terrains a run trains on, which it validates on, and which ``gacar test`` drives.

The three sets never meet, so that a network is always judged on roads it never saw:

* **Training terrains** are seeds counted up from the config's terrain seed: a fixed
  panel of ``K`` terrains is ``seed, seed + 1, … seed + K - 1``; a panel renewed every
  ``N`` generations takes the next ``K`` seeds at each renewal (block ``b`` is
  ``seed + b·K … seed + b·K + K - 1``). ``K = 1`` and a fixed panel is the paper's single
  road, the terrain of seed ``seed`` itself. A run never trains past
  ``seed + TRAINING_SPAN`` (2³² terrains).
* **Test terrains** (:func:`test_seeds`) are 64-bit seeds drawn from
  ``numpy.random.SeedSequence(seed)``: they meet small training seeds only by a chance of
  about one in 10^16 per seed.
* **Validation terrains** (:func:`validation_seeds`) are 64-bit seeds from a separate
  stream, ``SeedSequence(terrain_seed, spawn_key=(VALIDATION_STREAM,))``, with any seed
  that falls in the run's training span or among the default test's seeds (seed 0,
  up to :data:`TEST_TERRAINS` terrains) skipped, so the sets are disjoint by construction
  and not only by chance.
"""

from __future__ import annotations

import numpy as np

from gacar.checks import is_whole
from gacar.errors import GacarError
from gacar.terrain import Terrain, generate_terrain

#: Default number of fresh terrains of ``gacar test``.
TEST_TERRAINS = 100
#: Largest number of validation terrains a run may use.
MAX_VALIDATION_TERRAINS = 1000
#: Spawn key of the validation stream, distinct from the test system's (none).
VALIDATION_STREAM = 1
#: How many seeds from its terrain seed on a run may train on.
TRAINING_SPAN = 2**32


def training_seeds(seed: int, terrains: int, new_every: int, generation: int) -> list[int]:
    """The terrain seeds generation ``generation`` trains on (see the module docstring);
    ``new_every = 0`` keeps one panel for the whole run."""
    block = 0 if new_every == 0 else generation // new_every
    first = seed + block * terrains
    if first + terrains > seed + TRAINING_SPAN:
        raise ValueError(f"generation {generation} would train past {TRAINING_SPAN} terrains")
    return list(range(first, first + terrains))


def training_seed_range(seed: int) -> range:
    """Every seed a run with terrain seed ``seed`` may train on."""
    return range(seed, seed + TRAINING_SPAN)


def test_seeds(seed: int, terrains: int) -> list[int]:
    """The terrain seeds of a test with ``seed``: 64-bit, and the first ``n`` of a larger
    test are those of a smaller one with the same seed."""
    _check_count("seed", seed, low=0)
    _check_count("terrains", terrains, low=1)
    state = np.random.SeedSequence(seed).generate_state(terrains, dtype=np.uint64)
    return [int(s) for s in state]


def validation_seeds(terrain_seed: int, count: int, training: range) -> list[int]:
    """``count`` validation seeds of a run whose terrain seed is ``terrain_seed`` and
    whose training seeds lie in ``training``, disjoint from those and from the default
    test's seeds."""
    _check_count("terrain_seed", terrain_seed, low=0)
    _check_count("count", count, low=0)
    excluded = set(test_seeds(0, TEST_TERRAINS))
    stream = np.random.SeedSequence(terrain_seed, spawn_key=(VALIDATION_STREAM,))
    chosen: list[int] = []
    drawn = count
    while len(chosen) < count:
        state = stream.generate_state(drawn, dtype=np.uint64)
        chosen = [int(s) for s in state if int(s) not in excluded and int(s) not in training]
        chosen = list(dict.fromkeys(chosen))[:count]
        drawn += count
    return chosen


def seeded_terrain(seed: int, roads: int, straight_ratio: float, candidates: int) -> Terrain:
    """The terrain of ``seed``; a seed whose candidate search finds no road free of
    overlaps is a :class:`GacarError` naming the seed."""
    try:
        return generate_terrain(seed, roads, straight_ratio, candidates)
    except ValueError as exc:
        raise GacarError(f"terrain seed {seed}: {exc}") from None


test_seeds.__test__ = False  # type: ignore[attr-defined]  # not a pytest test


def _check_count(name: str, value: object, *, low: int) -> None:
    if not is_whole(value) or value < low:
        raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")
