"""Which terrains a run trains on, which it validates on, and which ``gacar test`` drives
(and how long a drive to the end of a validation or test road may take: :func:`time_limit`).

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

A seed is any whole number from 0 up to :data:`MAX_SEED_BITS` bits. Generators and run
files take unsigned 64-bit seeds: a seed below 2⁶⁴ is used as it is, a larger one stands
for the 64 bits of entropy ``SeedSequence(seed)`` draws from it (:func:`seed64`); files
store such a seed as given, as a decimal string (:func:`stored_seed`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from gacar.checks import is_whole
from gacar.errors import GacarError
from gacar.terrain import Terrain, generate_terrain

if TYPE_CHECKING:
    from gacar.rules import RoadRules, RuleSettings

#: Default number of fresh terrains of ``gacar test``.
TEST_TERRAINS = 100
#: Most terrains one test drives.
MAX_TEST_TERRAINS = 1_000_000
#: Largest number of validation terrains a run may use.
MAX_VALIDATION_TERRAINS = 1000
#: Spawn key of the validation stream, distinct from the test system's (none).
VALIDATION_STREAM = 1
#: How many seeds from its terrain seed on a run may train on.
TRAINING_SPAN = 2**32
#: Seeds from here on are not 64-bit: they stand for the entropy drawn from them.
SEED_LIMIT = 2**64
#: Largest seed accepted, in bits (a number of 1234 digits).
MAX_SEED_BITS = 4096


#: Default time limit of a drive to the end of a road, seconds (a validation or a test
#: drive's): enough to drive the whole default road.
MAX_TIME = 120.0
#: The same on roads with rules, where speed limits, lights, stop signs and crossings
#: hold a car up (the rule-following driver needs 78-118 s on default roads).
RULES_MAX_TIME = 240.0


def time_limit(rules: RuleSettings | RoadRules | None) -> float:
    """The default time limit per terrain of roads with ``rules`` (None: without)."""
    return MAX_TIME if rules is None else RULES_MAX_TIME


def check_seed(name: str, value: object) -> int:
    """``value`` if it is a seed (a whole number >= 0 of at most :data:`MAX_SEED_BITS`
    bits), else a ValueError naming ``name``."""
    if not is_whole(value) or value < 0 or int(value).bit_length() > MAX_SEED_BITS:
        raise ValueError(
            f"{name} must be a whole number from 0 to 2**{MAX_SEED_BITS} - 1, got {_shown(value)}"
        )
    return int(value)


def seed64(seed: int) -> int:
    """The unsigned 64-bit seed ``seed`` stands for: itself below 2⁶⁴, else 64 bits of
    the entropy of ``numpy.random.SeedSequence(seed)``."""
    seed = check_seed("seed", seed)
    return seed if seed < SEED_LIMIT else _entropy64(seed)


@lru_cache(maxsize=64)
def _entropy64(seed: int) -> int:
    return int(np.random.SeedSequence(seed).generate_state(1, dtype=np.uint64)[0])


def stored_seed(seed: int) -> int | str:
    """A seed as files store it: a number below 2⁶⁴, else its decimal digits."""
    return seed if seed < SEED_LIMIT else str(seed)


def read_seed(name: str, value: object) -> int:
    """Inverse of :func:`stored_seed`: a number below 2⁶⁴, or the decimal digits of a
    larger seed; anything else is a ValueError naming ``name``."""
    if isinstance(value, str):
        digits = len(str(2**MAX_SEED_BITS))
        if not (0 < len(value) <= digits and value.isascii() and value.isdigit()):
            raise ValueError(f"{name} must be a seed, got {_shown(value)}")
        number = int(value)
        if number < SEED_LIMIT or str(number) != value:
            raise ValueError(f"{name}: a seed below 2**64 is stored as a number, got {value!r}")
        return check_seed(name, number)
    if is_whole(value) and 0 <= value < SEED_LIMIT:  # type: ignore[operator]
        return int(value)  # type: ignore[call-overload]
    raise ValueError(f"{name} must be a seed, got {_shown(value)}")


def _shown(value: object) -> str:
    """``repr(value)``, cut short."""
    text = repr(value) if not is_whole(value) or int(value).bit_length() < 256 else "a larger one"
    return text if len(text) <= 80 else text[:77] + "..."


def training_seeds(seed: int, terrains: int, new_every: int, generation: int) -> list[int]:
    """The terrain seeds generation ``generation`` trains on (see the module docstring);
    ``new_every = 0`` keeps one panel for the whole run."""
    base = seed64(seed)
    block = 0 if new_every == 0 else generation // new_every
    first = base + block * terrains
    if first + terrains > base + TRAINING_SPAN:
        raise ValueError(f"generation {generation} would train past {TRAINING_SPAN} terrains")
    if first + terrains > SEED_LIMIT:
        raise ValueError(
            f"terrain seed {_shown(seed)}: generation {generation} would train on terrain "
            "seeds past 2**64 - 1; choose a smaller terrain seed"
        )
    return list(range(first, first + terrains))


def training_seed_range(seed: int) -> range:
    """Every seed a run with terrain seed ``seed`` may train on."""
    base = seed64(seed)
    return range(base, base + TRAINING_SPAN)


def test_seeds(seed: int, terrains: int) -> list[int]:
    """The terrain seeds of a test with ``seed``: 64-bit, and the first ``n`` of a larger
    test are those of a smaller one with the same seed."""
    check_seed("seed", seed)
    _check_count("terrains", terrains, low=1)
    if terrains > MAX_TEST_TERRAINS:
        raise ValueError(f"terrains must be at most {MAX_TEST_TERRAINS:,}, got {terrains}")
    state = np.random.SeedSequence(seed).generate_state(terrains, dtype=np.uint64)
    return [int(s) for s in state]


def validation_seeds(terrain_seed: int, count: int, training: range) -> list[int]:
    """``count`` validation seeds of a run whose terrain seed is ``terrain_seed`` and
    whose training seeds lie in ``training``, disjoint from those and from the default
    test's seeds."""
    terrain_seed = seed64(check_seed("terrain_seed", terrain_seed))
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
    """The terrain of ``seed`` (:func:`seed64` of it); a seed whose candidate search finds
    no road free of overlaps is a :class:`GacarError` naming the seed."""
    try:
        return generate_terrain(seed64(seed), roads, straight_ratio, candidates)
    except ValueError as exc:
        raise GacarError(f"terrain seed {_shown(seed)}: {exc}") from None


test_seeds.__test__ = False  # type: ignore[attr-defined]  # not a pytest test


def _check_count(name: str, value: object, *, low: int) -> None:
    if not is_whole(value) or value < low:
        raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")
