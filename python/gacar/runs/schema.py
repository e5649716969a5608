"""What a run file's generation records hold, typed, in one public module: the stats and
the evaluated generation the trainer records (:mod:`gacar.generations`), the record it
writes and the stored generation a run file gives back (:mod:`.records`), and the checks
that refuse a damaged record (:mod:`.record_checks`, the measurements' bounds in
:mod:`.measurement_checks`).
"""

from __future__ import annotations

from gacar.generations import Generation, GenerationStats, record_measurements
from gacar.runs.measurement_checks import (
    DISPLACEMENT_TOLERANCE,
    LEAST_PER_TILE,
    LEAST_SCORE,
    MOST_PER_TILE,
    MOST_SCORE,
)
from gacar.runs.record_checks import stored_generation, stored_generations
from gacar.runs.records import MEASUREMENT_DTYPES, StoredGeneration, generation_record

__all__ = [
    "DISPLACEMENT_TOLERANCE",
    "LEAST_PER_TILE",
    "LEAST_SCORE",
    "MEASUREMENT_DTYPES",
    "MOST_PER_TILE",
    "MOST_SCORE",
    "Generation",
    "GenerationStats",
    "StoredGeneration",
    "generation_record",
    "record_measurements",
    "stored_generation",
    "stored_generations",
]
