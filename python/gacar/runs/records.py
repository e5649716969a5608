"""A generation record of a run file: :func:`generation_record` writes an evaluated
generation as one, and :class:`StoredGeneration` is one as a run file gives it back
(checked by :mod:`gacar.runs.record_checks`), each measurement of the dtype
:data:`MEASUREMENT_DTYPES` gives.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from gacar._core import COMMAND_LEVELS
from gacar._core import MEASUREMENT_DTYPES as MEASUREMENT_CODES
from gacar.generations import Generation, GenerationStats
from gacar.lifetime import LifetimeSchedule
from gacar.networks import Population, graph_arrays
from gacar.runs.arrays import PackedCodes
from gacar.runs.codec import RunFileError

#: The dtype of each measurement, as the simulator gives them (the core's own table).
MEASUREMENT_DTYPES = {name: np.dtype(code) for name, code in MEASUREMENT_CODES.items()}


@dataclass(frozen=True)
class StoredGeneration:
    """One generation as a run file keeps it: ``terrain_seeds`` are its training
    terrains in panel order, and every measurement is a ``(terrains, P)`` array; the
    recorded outputs (when the run kept them) have ``output_lengths (terrains, P)``.

    The recorded outputs stay compressed, as the file holds them, until
    :attr:`output_codes` is first read; a compressed stream that does not give what its
    record declares raises :class:`RunFileError` then."""

    stats: GenerationStats
    #: Genome rows, or a NEAT run's graph networks.
    genomes: Population
    fitness: np.ndarray
    terrain_seeds: tuple[int, ...]
    measurements: dict[str, np.ndarray]
    rng_state: dict
    lifetime_state: dict
    output_lengths: np.ndarray | None = None
    #: The recorded outputs as stored (see :attr:`output_codes`).
    packed_codes: PackedCodes | np.ndarray | None = field(default=None, repr=False)
    #: Where the generation was read from, for error messages.
    source: str = field(default="", repr=False, compare=False)
    #: The search strategy's state after this generation (see :class:`Generation`).
    strategy_state: dict | None = field(default=None, repr=False)

    @cached_property
    def output_codes(self) -> np.ndarray | None:
        """Every step's (throttle, steer) of every car on every terrain as int8 command
        codes (multiples of 1/127), ``(sum of output_lengths, 2)``; None when the run did
        not record outputs."""
        codes = self.packed_codes
        if not isinstance(codes, PackedCodes):
            return codes
        what = f"{self.source}: generation {self.stats.generation}: output codes"
        try:
            array = codes.inflate()
        except RunFileError as exc:
            raise RunFileError(f"{what}: {exc}") from None
        if array.size and int(array.min()) < -COMMAND_LEVELS:
            raise RunFileError(f"{what} go past +-{COMMAND_LEVELS}")
        return array

    @property
    def schedule(self) -> LifetimeSchedule:
        """The lifetime schedule as this generation left it (giving the next one's
        lifetime): what a resumed run, and the check of the next record, go on from."""
        return LifetimeSchedule.from_dict(self.lifetime_state)

    @property
    def outputs(self) -> np.ndarray | None:
        """Every step's (throttle, steer) of every car on every terrain, concatenated
        terrain after terrain and car after car, ``(sum of output_lengths, 2)`` float32:
        the commands the cars acted on."""
        codes = self.output_codes
        if codes is None:
            return None
        return _commands(codes)

    def padded_outputs(self, terrain: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The outputs recorded on training terrain ``terrain`` (an index into
        ``terrain_seeds``) as int8 codes ``(P, T, 2)``, 0 past each car's length, with the
        lengths ``(P,)``, as :meth:`gacar.Simulator.drive` takes them."""
        codes, lengths = self.output_codes, self.output_lengths
        if codes is None or lengths is None:
            raise RunFileError("this run did not record outputs (train with --record-outputs)")
        first = int(lengths[:terrain].sum())
        mine = lengths[terrain]
        padded = np.zeros((len(mine), int(mine.max(initial=0)), 2), np.int8)
        mask = np.arange(padded.shape[1])[None, :] < mine[:, None]
        padded[mask] = codes[first : first + int(mine.sum())]
        return padded, mine


def _commands(codes: np.ndarray) -> np.ndarray:
    """Command codes as the float32 commands the cars acted on."""
    return codes.astype(np.float32) / np.float32(COMMAND_LEVELS)


def generation_record(generation: Generation) -> dict[str, Any]:
    """The run file record of an evaluated generation."""
    genomes = generation.genomes
    record: dict[str, Any] = {
        "generation": generation.stats.generation,
        "stats": generation.stats.to_dict(),
        "genomes": genomes if isinstance(genomes, np.ndarray) else graph_arrays(genomes),
        "fitness": generation.fitness,
        "terrain_seeds": list(generation.terrain_seeds),
        "measurements": generation.measurements(),
        "rng_state": generation.rng_state,
        "lifetime": generation.lifetime_state,
    }
    if generation.strategy_state is not None:
        record["strategy_state"] = generation.strategy_state
    if generation.evaluations[0].outputs is not None:
        codes, lengths = [], []
        for evaluation in generation.evaluations:
            outputs, mine = np.asarray(evaluation.outputs), np.asarray(evaluation.output_lengths)
            mask = np.arange(outputs.shape[1])[None, :] < mine[:, None]
            codes.append(outputs[mask])
            lengths.append(mine.astype(np.int64))
        record["output_codes"] = np.concatenate(codes)
        record["output_lengths"] = np.stack(lengths)
    return record
