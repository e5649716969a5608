"""Evaluate whole generations of networks on a track in one call into the Rust core.

A genome is one float32 vector holding every layer of a tanh multilayer perceptron in
turn, ``[W1 (row-major, out x in), b1, W2, b2, ...]``: layers ``(6, 5, 2)`` take
``5*6 + 5 + 2*5 + 2 = 47`` values. The six inputs are the five ray distances over the
sensor range (right to left) and the speed over the car's top speed; output 0 is the
throttle, output 1 the steer (+ = forward / right). Networks of any feed-forward
topology (NEAT's) are driven as :class:`Graphs` instead, one graph per car, wherever a
genome array is taken.

Time advances in fixed steps of 1/50 s. A car stops at its first contact with a rail
(crash), when it crosses the finish checkpoint (the track's ``finish``, or the last
checkpoint when none is set; in the same step as a rail contact the finish wins), or at
``max_time``. Checkpoints count when the car's centre crosses them, in track order, once
each.

**Bounds.** ``threads`` is ``None`` (all cores) or 1 to :data:`MAX_THREADS`, and a track
holds at most :data:`MAX_RAILS` rails, here as in the CLI: anything else is a
``ValueError`` naming the value and the cap (:func:`check_threads`, :func:`check_track`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from gacar import _core
from gacar.checks import is_whole
from gacar.networks import DEFAULT_LAYERS

#: A population of graph networks, one per car (NEAT's feed-forward networks compiled to
#: node lists, see :mod:`gacar.strategies.neat_graph`): the core's class itself.
Graphs = _core.Graphs

#: Per-car measurement names, as fitness functions see them (the core's list).
MEASUREMENTS: tuple[str, ...] = tuple(_core.MEASUREMENTS)
#: Per-car road-rule infractions (the core's list; all zero on a road without rules):
#: red lights and stop signs run, pedestrians hit, seconds and metres over the speed
#: limit plus its tolerance, and the worst excess over the limit (m/s).
RULE_MEASUREMENTS: tuple[str, ...] = tuple(_core.RULE_MEASUREMENTS)
#: Most simulation threads a call takes (``--threads``, a run file's, the API's): the
#: core starts that many, and a million of them never finish starting.
MAX_THREADS: int = _core.MAX_THREADS
#: Most rails of a track gacar drives: a generated road of the most tiles
#: (:data:`gacar.terrain.MAX_ROADS`) has about 16,000 at the default 8 chords per turn.
MAX_RAILS: int = _core.MAX_RAILS


def shown(value: object) -> str:
    """``value`` for a message: its repr on one line, cut to 60 characters; an integer
    too long to print (Python refuses past 4,300 digits) by its digit count."""
    if is_whole(value):
        number = int(value)  # type: ignore[call-overload]
        bits = abs(number).bit_length()
        return str(number) if bits <= 200 else f"an integer of about {int(bits * 0.30103):,} digits"
    text = " ".join(repr(value).split())  # one line: an array's repr has several
    return text if len(text) <= 60 else text[:57] + "..."


def check_count(name: str, value: object, low: int, high: int) -> int:
    """``value`` as an ``int`` when it is a whole number from ``low`` to ``high``, else a
    ``ValueError`` naming ``name``, the value and the range."""
    if not (is_whole(value) and low <= value <= high):  # type: ignore[operator]
        raise ValueError(
            f"{name} must be a whole number from {low:,} to {high:,}, got {shown(value)}"
        )
    return int(value)  # type: ignore[call-overload]


def check_threads(threads: object) -> int | None:
    """``threads`` as the core takes it: ``None`` (all cores) or 1 to
    :data:`MAX_THREADS`; anything else is a ``ValueError`` naming it and the cap."""
    if threads is None:
        return None
    if not (is_whole(threads) and 1 <= threads <= MAX_THREADS):  # type: ignore[operator]
        got = f"the boolean {threads}" if isinstance(threads, bool) else shown(threads)
        raise ValueError(
            f"threads must be >= 1 and at most {MAX_THREADS}, a whole number (None: all "
            f"cores), got {got}"
        )
    return int(threads)  # type: ignore[call-overload]


def check_track(track: _core.Track) -> _core.Track:
    """``track`` when it holds at most :data:`MAX_RAILS` rails, else a ``ValueError``
    naming its count and the cap (anything but a track is left to the core to refuse)."""
    if not isinstance(track, _core.Track):
        return track
    rails = len(track.rails)
    if rails > MAX_RAILS:
        raise ValueError(f"a track has at most {MAX_RAILS:,} rails, got {rails:,}")
    return track


@dataclass(frozen=True)
class Record:
    """What to keep of each car's run besides its measurements.

    ``pose_every``: keep ``(x, y, heading)`` at the start, every this many steps and at
    the end. ``rays``: with each pose, keep the sensor ray lengths (m) seen from it.
    ``outputs``: keep every step's ``(throttle, steer)``, from which
    :meth:`Simulator.drive` replays the run.
    """

    pose_every: int | None = None
    outputs: bool = False
    rays: bool = False


@dataclass(frozen=True)
class Evaluation:
    """Per-car results of one generation, each array of length P (cars in genome order).

    ``poses (P, L, 3)`` / ``pose_lengths (P,)`` and ``rays (P, L, rays)`` (lengths as the
    poses', NaN past them) and ``outputs (P, T, 2)`` / ``output_lengths (P,)`` are present
    when recorded; the outputs are the int8 codes of the commands the cars acted on,
    ``round(command * COMMAND_LEVELS)``, 0 past each car's length.
    ``agent_steps`` counts the steps actually simulated (stopped cars excluded). The
    infractions (:data:`RULE_MEASUREMENTS`) are zero on a road without rules.
    """

    checkpoint_score: np.ndarray
    checkpoints_passed: np.ndarray
    crashed: np.ndarray
    alive_time: np.ndarray
    completed: np.ndarray
    finish_time: np.ndarray
    distance: np.ndarray
    displacement: np.ndarray
    average_speed: np.ndarray
    steps: np.ndarray
    red_lights: np.ndarray
    stop_signs: np.ndarray
    pedestrians_hit: np.ndarray
    speeding_time: np.ndarray
    speeding_distance: np.ndarray
    speeding_excess: np.ndarray
    agent_steps: int
    poses: np.ndarray | None = None
    pose_lengths: np.ndarray | None = None
    rays: np.ndarray | None = None
    outputs: np.ndarray | None = None
    output_lengths: np.ndarray | None = None

    @classmethod
    def from_core(cls, result: _core.Evaluation) -> Evaluation:
        """The core's result, field by field: a field the core no longer has is an
        ``AttributeError`` here, not a silent ``None``."""
        names = (*MEASUREMENTS, *RULE_MEASUREMENTS, "steps")
        measured = {name: getattr(result.measurements, name) for name in names}
        rest = {f.name: getattr(result, f.name) for f in fields(cls) if f.name not in measured}
        return cls(**measured, **rest)

    def measurements(self) -> dict[str, np.ndarray]:
        """The per-car measurements by name, the infractions too, for fitness functions
        (the run file keeps what :func:`gacar.generations.record_measurements` says)."""
        return {name: getattr(self, name) for name in (*MEASUREMENTS, *RULE_MEASUREMENTS)}

    def __len__(self) -> int:
        return len(self.alive_time)


class Simulator:
    """A track, car and sensor settings and a network shape, ready to evaluate genomes.

    ``evaluate`` runs a whole generation in one call into Rust with the GIL released, the
    population split into shards over all cores; a car's result does not depend on the
    other cars nor on the number of threads.
    """

    def __init__(
        self,
        track: _core.Track,
        car: _core.CarConfig | None = None,
        sensors: _core.SensorConfig | None = None,
        layers: tuple[int, ...] = DEFAULT_LAYERS,
    ) -> None:
        self._core = _core.Simulator(check_track(track), car, sensors, list(layers))

    @property
    def track(self) -> _core.Track:
        """The track."""
        return self._core.track

    @property
    def car(self) -> _core.CarConfig:
        """The car settings."""
        return self._core.car

    @property
    def sensors(self) -> _core.SensorConfig:
        """The sensor settings."""
        return self._core.sensors

    @property
    def layers(self) -> tuple[int, ...]:
        """Layer sizes of the networks."""
        return tuple(self._core.layers)

    @property
    def genome_size(self) -> int:
        """Genome values per network."""
        return self._core.genome_size

    def evaluate(
        self,
        genomes: np.ndarray | Graphs,
        max_time: float = 15.0,
        threads: int | None = None,
        record: Record | None = None,
    ) -> Evaluation:
        """Drives every genome (float32 ``(P, G)``, or every graph of :class:`Graphs`) for
        at most ``max_time`` seconds."""
        record = record or Record()
        threads = check_threads(threads)
        result = self._core.evaluate(
            genomes, max_time, threads, record.pose_every, record.outputs, record.rays
        )
        return Evaluation.from_core(result)

    def drive(
        self,
        outputs: np.ndarray,
        lengths: np.ndarray,
        threads: int | None = None,
        record: Record | None = None,
    ) -> Evaluation:
        """Re-drives cars from recorded outputs (the int8 codes ``(P, T, 2)`` of
        :attr:`Evaluation.outputs`), car ``i`` for its first ``lengths[i]`` steps, without
        networks: the paper's replay. Fed what :meth:`evaluate` recorded, it reproduces
        that evaluation bit for bit."""
        record = record or Record()
        threads = check_threads(threads)
        lengths = np.asarray(lengths).reshape(-1).tolist()
        result = self._core.drive(
            outputs, lengths, threads, record.pose_every, record.outputs, record.rays
        )
        return Evaluation.from_core(result)


def evaluate_panel(
    simulators: Sequence[Simulator],
    genomes: np.ndarray | Graphs,
    max_time: float = 15.0,
    threads: int | None = None,
    record: Record | None = None,
) -> list[Evaluation]:
    """Drives every genome (float32 ``(P, G)``, or every graph of :class:`Graphs`) on the
    track of every simulator, in one call into the core: the shards of all tracks run
    together on all cores, so a panel of K terrains costs one generation's worth of
    overhead, not K. Returns one :class:`Evaluation` per simulator, in order; each equals
    what that simulator's :meth:`Simulator.evaluate` gives, bit for bit. The simulators
    must share the layers (or, for graphs, the sensors)."""
    record = record or Record()
    threads = check_threads(threads)
    results = _core.evaluate_panel(
        [s._core for s in simulators],
        genomes,
        max_time,
        threads,
        record.pose_every,
        record.outputs,
        record.rays,
    )
    return [Evaluation.from_core(result) for result in results]
