"""Type stubs of the Rust extension ``gacar._core`` (kept by hand, see rust/src/python)."""

from collections.abc import Sequence
from typing import Any, Self, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "ACTIVATIONS",
    "COMMAND_LEVELS",
    "MAX_CARS",
    "MAX_EPOCHS",
    "MAX_LAYERS",
    "MAX_LAYER_SIZE",
    "MAX_RAILS",
    "MAX_RAIL_OVERLAPS",
    "MAX_THREADS",
    "MEASUREMENTS",
    "MEASUREMENT_DTYPES",
    "RULE_MEASUREMENTS",
    "SENSOR_CHANNELS",
    "STEPS_PER_SECOND",
    "STOPPED_SPEED",
    "STOP_REACH",
    "BatchSim",
    "CarConfig",
    "Evaluation",
    "Graphs",
    "Measurements",
    "Rules",
    "SensorConfig",
    "Simulator",
    "Track",
    "__version__",
    "evaluate_panel",
    "fit_mlp",
    "genome_size",
    "mlp_outputs",
    "steps_in",
]
__version__: str
STEPS_PER_SECOND: int
#: Throttle and steer act in steps of 1 / COMMAND_LEVELS (clamped to [-1, 1]).
COMMAND_LEVELS: int
#: Most neurons in a layer, and most layers (inputs and outputs included), of a network.
MAX_LAYER_SIZE: int
MAX_LAYERS: int
#: Most rails a Track holds, threads a call takes and cars a BatchSim holds.
MAX_RAILS: int
#: Most pairs of a Track's rails whose bounding boxes overlap (building the rail map keeps
#: each pair: 100,000 crossing rails would take gigabytes).
MAX_RAIL_OVERLAPS: int
MAX_THREADS: int
MAX_CARS: int
#: Most passes over the data one ``fit_mlp`` makes.
MAX_EPOCHS: int

#: The per-car measurement names a fitness function sees (``Measurements`` has them and
#: ``steps``).
MEASUREMENTS: list[str]
#: The road-rule infractions, attributes of ``Measurements`` too (zero without rules).
RULE_MEASUREMENTS: list[str]
#: numpy's name (``dtype.str``) of each measurement's element type, by name.
MEASUREMENT_DTYPES: dict[str, str]
#: The rule channels a ``SensorConfig`` may add to the network inputs.
SENSOR_CHANNELS: list[str]
#: Below this speed (m/s) a car stands still, for a stop sign.
STOPPED_SPEED: float
#: How far before a stop sign's line (m) a car must have stood still.
STOP_REACH: float
#: The node activations ``Graphs`` computes, by neat-python's names.
ACTIVATIONS: list[str]

def genome_size(layers: Sequence[int]) -> int:
    """Number of genome values of a network with these layer sizes."""

def steps_in(seconds: float) -> int:
    """Whole simulation steps in ``seconds`` (nearest, at least one), as the core counts
    every ``max_time``."""

def mlp_outputs(
    layers: Sequence[int], genome: npt.NDArray[np.float32], inputs: npt.NDArray[np.float32]
) -> npt.NDArray[np.float32]:
    """The outputs ``(N, outputs)`` of the network ``genome`` (an MLP of ``layers``) for
    each row of ``inputs`` (float32 ``(N, inputs)``), as a car's network computes them."""

def fit_mlp(
    layers: Sequence[int],
    genome: npt.NDArray[np.float32],
    inputs: npt.NDArray[np.float32],
    targets: npt.NDArray[np.float32],
    epochs: int,
    batch: int,
    learning_rate: float,
) -> npt.NDArray[np.float32]:
    """``genome`` fitted to ``targets`` (float32 ``(N, outputs)``) for ``inputs`` (float32
    ``(N, inputs)``) by least squares: ``epochs`` passes of mini-batch Adam, batches of
    about ``batch`` rows, step size ``learning_rate``; the same data give the same genome
    bit for bit on every machine."""

@final
class Measurements:
    """Per-car measurements, one array of length P per field, cars in order."""

    @property
    def checkpoint_score(self) -> npt.NDArray[np.float64]: ...
    @property
    def checkpoints_passed(self) -> npt.NDArray[np.int64]: ...
    @property
    def crashed(self) -> npt.NDArray[np.bool_]: ...
    @property
    def alive_time(self) -> npt.NDArray[np.float64]: ...
    @property
    def completed(self) -> npt.NDArray[np.bool_]: ...
    @property
    def finish_time(self) -> npt.NDArray[np.float64]: ...
    @property
    def distance(self) -> npt.NDArray[np.float64]: ...
    @property
    def displacement(self) -> npt.NDArray[np.float64]: ...
    @property
    def average_speed(self) -> npt.NDArray[np.float64]: ...
    @property
    def steps(self) -> npt.NDArray[np.int64]: ...
    @property
    def red_lights(self) -> npt.NDArray[np.int64]: ...
    @property
    def stop_signs(self) -> npt.NDArray[np.int64]: ...
    @property
    def pedestrians_hit(self) -> npt.NDArray[np.int64]: ...
    @property
    def speeding_time(self) -> npt.NDArray[np.float64]: ...
    @property
    def speeding_distance(self) -> npt.NDArray[np.float64]: ...
    @property
    def speeding_excess(self) -> npt.NDArray[np.float64]: ...

@final
class Evaluation:
    """One generation's runs (see ``gacar.Evaluation``): measurements, steps simulated and
    what was recorded (poses and rays NaN-padded, outputs int8 codes 0-padded)."""

    @property
    def measurements(self) -> Measurements: ...
    @property
    def agent_steps(self) -> int: ...
    @property
    def poses(self) -> npt.NDArray[np.float32] | None: ...
    @property
    def pose_lengths(self) -> npt.NDArray[np.int64] | None: ...
    @property
    def rays(self) -> npt.NDArray[np.float32] | None: ...
    @property
    def outputs(self) -> npt.NDArray[np.int8] | None: ...
    @property
    def output_lengths(self) -> npt.NDArray[np.int64] | None: ...

@final
class Track:
    """Rails ``(S, 4)`` and checkpoint lines ``(C, 4)`` as segments ``(x1, y1, x2, y2)``
    in metres, checkpoint ``scores (C,)`` in driving order, the ``start`` pose
    ``(x, y, heading)`` (heading in radians counter-clockwise from +x) and the index of the
    ``finish`` checkpoint (None: the last one ends a car's run), and the road's ``rules``
    (None: none)."""

    def __new__(
        cls,
        *,
        rails: npt.ArrayLike,
        checkpoints: npt.ArrayLike,
        scores: npt.ArrayLike,
        start: npt.ArrayLike,
        finish: int | None = None,
        rules: Rules | None = None,
    ) -> Self: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, Any]]: ...
    @property
    def rails(self) -> npt.NDArray[np.float64]: ...
    @property
    def checkpoints(self) -> npt.NDArray[np.float64]: ...
    @property
    def scores(self) -> npt.NDArray[np.float64]: ...
    @property
    def start(self) -> npt.NDArray[np.float64]: ...
    @property
    def finish(self) -> int | None: ...
    @property
    def rules(self) -> Rules | None: ...

@final
class Rules:
    """A road's rules as rows of numbers, lines in driving order: ``limit_signs (Z, 5)``
    ``x1, y1, x2, y2, limit`` (m/s, ``inf``: no limit); ``stop_lines (K, 9)`` ``x1, y1,
    x2, y2, kind, green, yellow, red, offset`` (kind 0 stop sign, 1 traffic light);
    ``pedestrians (W, 8)`` ``x1, y1, x2, y2, speed, wait, offset, radius``; ``tolerance``
    the speed over a limit (m/s) that is not yet speeding (None: 0). Times are each car's
    clock."""

    def __new__(
        cls,
        *,
        limit_signs: npt.ArrayLike | None = None,
        stop_lines: npt.ArrayLike | None = None,
        pedestrians: npt.ArrayLike | None = None,
        tolerance: float | None = None,
    ) -> Self: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, Any]]: ...
    @property
    def limit_signs(self) -> npt.NDArray[np.float64]: ...
    @property
    def stop_lines(self) -> npt.NDArray[np.float64]: ...
    @property
    def pedestrians(self) -> npt.NDArray[np.float64]: ...
    @property
    def tolerance(self) -> float: ...
    def pedestrian_positions(self, t: float) -> npt.NDArray[np.float64]:
        """Where each pedestrian is at time ``t`` (s), ``(W, 2)``."""
    def signals(self, t: float) -> list[int]:
        """Each stop line's state at time ``t``: 0 red, 1 yellow, 2 green, 3 stop sign."""

@final
class CarConfig:
    """Arcade car parameters (metres, seconds, radians); keyword arguments override the
    defaults shown."""

    length: float  # 4.4 m, body box
    width: float  # 2.0 m, body box
    wheelbase: float  # 2.6 m, sets the turning circle
    engine_accel: float  # 8.0 m/s² at full throttle from rest
    brake_accel: float  # 12.0 m/s² at full throttle against the motion
    top_speed: float  # 25.0 m/s, where drag cancels full throttle
    reverse_speed: float  # 5.0 m/s, fastest backwards
    max_steer_angle: float  # 0.6 rad, front wheels at |steer| = 1
    lateral_grip: float  # 12.0 m/s², most sideways acceleration of the tyres
    rolling_resistance: float  # 0.5 m/s²
    def __new__(cls, **values: float) -> Self: ...
    def to_dict(self) -> dict[str, float]: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, float]]: ...

@final
class SensorConfig:
    """Ray ``angles`` (radians from the heading, counter-clockwise positive; default
    -90°, -45°, 0°, 45°, 90°, i.e. right to left), their ``range`` (default 40 m) and the
    rule ``channels`` after the rays and the speed (``SENSOR_CHANNELS``; default none)."""

    def __new__(
        cls,
        angles: Sequence[float] | None = None,
        range: float | None = None,
        channels: Sequence[str] | None = None,
    ) -> Self: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, Any]]: ...
    @property
    def angles(self) -> list[float]: ...
    @property
    def range(self) -> float: ...
    @property
    def channels(self) -> list[str]: ...
    @property
    def inputs(self) -> int: ...
    def to_dict(self) -> dict[str, Any]: ...

#: A node as ``Graphs`` takes it: activation and aggregation names (neat-python's),
#: bias, response, and links ``(slot, weight)``.
_Node = tuple[str, str, float, float, Sequence[tuple[int, float]]]

@final
class Graphs:
    """Graph networks (NEAT's feed-forward networks), one per car, as node lists in
    evaluation order (see ``gacar.strategies.neat_graph``): slots ``0 .. inputs`` hold the
    inputs, slot ``inputs + k`` node ``k``'s value, ``activation(bias + response * sum of
    weight * slot)``. Activations identity, tanh, sigmoid, relu (neat-python's), aggregation
    sum; a node reads only earlier slots, so no cycle."""

    def __new__(
        cls,
        graphs: Sequence[tuple[Sequence[_Node], Sequence[int]]],
        inputs: int = 6,
        outputs: int = 2,
    ) -> Self: ...
    def __len__(self) -> int: ...
    def __getnewargs__(
        self,
    ) -> tuple[
        list[tuple[list[tuple[str, str, float, float, list[tuple[int, float]]]], list[int]]],
        int,
        int,
    ]: ...
    @property
    def inputs(self) -> int: ...
    @property
    def outputs(self) -> int: ...
    @property
    def nodes(self) -> list[int]: ...
    @property
    def links(self) -> list[int]: ...
    def graph(
        self, index: int
    ) -> tuple[list[tuple[str, str, float, float, list[tuple[int, float]]]], list[int]]:
        """Graph ``index`` in the form ``Graphs`` takes (numbers exact): what a run file
        stores to drive it again without neat-python."""
    def select(self, indices: Sequence[int]) -> Graphs:
        """The graphs at ``indices``, in that order (repeats allowed)."""
    def activate(self, inputs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Every graph on every row of ``inputs`` ``(N, inputs)``, without a car:
        ``(len, N, outputs)``."""

@final
class Simulator:
    """Evaluates populations of networks on one track (see ``gacar.Simulator``)."""

    def __new__(
        cls,
        track: Track,
        car: CarConfig | None = None,
        sensors: SensorConfig | None = None,
        layers: Sequence[int] = (6, 5, 2),
    ) -> Self: ...
    def __getnewargs__(self) -> tuple[Track, CarConfig, SensorConfig, list[int]]: ...
    @property
    def track(self) -> Track: ...
    @property
    def car(self) -> CarConfig: ...
    @property
    def sensors(self) -> SensorConfig: ...
    @property
    def layers(self) -> list[int]: ...
    @property
    def genome_size(self) -> int: ...
    def evaluate(
        self,
        genomes: npt.NDArray[np.float32] | Graphs,
        max_time: float = 15.0,
        threads: int | None = None,
        pose_every: int | None = None,
        outputs: bool = False,
        rays: bool = False,
    ) -> Evaluation: ...
    def drive(
        self,
        codes: npt.NDArray[np.int8],
        lengths: Sequence[int],
        threads: int | None = None,
        pose_every: int | None = None,
        outputs: bool = False,
        rays: bool = False,
    ) -> Evaluation: ...

def evaluate_panel(
    simulators: Sequence[Simulator],
    genomes: npt.NDArray[np.float32] | Graphs,
    max_time: float = 15.0,
    threads: int | None = None,
    pose_every: int | None = None,
    outputs: bool = False,
    rays: bool = False,
) -> list[Evaluation]:
    """One generation on every simulator's track in one call (see
    ``gacar.evaluate_panel``); one result per simulator, in order."""

@final
class BatchSim:
    """``n`` cars on one track, stepped from outside (see ``gacar.BatchSim``)."""

    def __new__(
        cls,
        track: Track,
        n: int,
        car: CarConfig | None = None,
        sensors: SensorConfig | None = None,
        max_time: float | None = None,
    ) -> Self: ...
    def __getnewargs_ex__(self) -> tuple[tuple[Track, int], dict[str, Any]]: ...
    def __getstate__(self) -> npt.NDArray[np.float64]: ...
    def __setstate__(self, state: npt.ArrayLike) -> None: ...
    @property
    def n(self) -> int: ...
    def reset(
        self, starts: npt.ArrayLike | None = None, indices: Sequence[int] | None = None
    ) -> npt.NDArray[np.float32]: ...
    def step(
        self,
        actions: npt.ArrayLike,
        restarts: list[int] | None = None,
        starts: npt.ArrayLike | None = None,
    ) -> tuple[npt.NDArray[np.float32], Measurements, npt.NDArray[np.bool_]]: ...
    def step_episodes(
        self,
        actions: npt.ArrayLike,
        restarts: list[int],
        starts: npt.ArrayLike | None,
        score: npt.NDArray[np.float64],
        crashed: npt.NDArray[np.bool_],
        broken: npt.NDArray[np.float64],
        checkpoint_reward: float,
        crash_penalty: float,
        penalties: list[float],
    ) -> tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        dict[str, npt.NDArray[np.float64]],
    ]: ...
    def observe(self) -> npt.NDArray[np.float32]: ...
    def measurements(self) -> Measurements: ...
    def done(self) -> npt.NDArray[np.bool_]: ...
    def poses(self) -> npt.NDArray[np.float32]: ...
    def ray_lengths(self) -> npt.NDArray[np.float32]: ...
