"""The settings of a training run, validated when built and saved with the run.

Every field has the paper's value as its default, so ``TrainConfig()`` is the paper's
mode 1 run: 330 generations of 75 cars on the default 20-tile terrain, seed 0.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

from gacar import genome_size
from gacar.checks import is_whole
from gacar.fitness import Fitness
from gacar.ga import GAConfig
from gacar.lifetime import LifetimeSchedule

#: Most genes a population may hold (400 MB of float32).
MAX_GENES = 100_000_000

#: Training modes: the fitness preset each uses, and whether the mid-track checkpoint is
#: the finish line that removes a car (mode 2).
MODES: dict[str, tuple[str, bool]] = {
    "consistency": ("checkpoints-crash", False),
    "efficiency": ("checkpoints-crash+time", True),
}


@dataclass(frozen=True)
class TerrainSettings:
    """Arguments of :func:`gacar.terrain.generate_terrain` for the training road."""

    seed: int = 0
    roads: int = 20
    straight_ratio: float = 0.4
    candidates: int = 5000


@dataclass(frozen=True)
class LifetimeSettings:
    """The lifetime schedule: ``initial`` seconds, ``+step`` after ``patience``
    generations without a rise of the max fitness (the paper's GI), never past
    ``maximum`` (None: no cap)."""

    initial: float = 15.0
    step: float = 5.0
    patience: int = 15
    maximum: float | None = None

    def __post_init__(self) -> None:
        self.schedule()

    def schedule(self) -> LifetimeSchedule:
        """A fresh schedule with these settings."""
        return LifetimeSchedule(self.initial, self.step, self.patience, self.maximum)


@dataclass(frozen=True)
class TrainConfig:
    """A whole training run. ``seed`` fixes the GA's random numbers (and with the
    terrain seed, the whole run, bit for bit); ``fitness`` is a preset name or
    coefficients like ``"checkpoint_score=1,crash=-10"`` (None: the mode's preset);
    ``threads`` only changes the speed, never the result; ``record_outputs`` keeps every
    output of every car at every step in the run file (the paper's replay data)."""

    mode: str = "consistency"
    generations: int = 330
    seed: int = 0
    fitness: str | None = None
    layers: tuple[int, ...] = (6, 5, 2)
    threads: int | None = None
    record_outputs: bool = False
    terrain: TerrainSettings = field(default_factory=TerrainSettings)
    ga: GAConfig = field(default_factory=GAConfig)
    lifetime: LifetimeSettings = field(default_factory=LifetimeSettings)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        _whole("generations", self.generations, low=1)
        _whole("seed", self.seed, low=0)
        if self.threads is not None:
            _whole("threads", self.threads, low=1)
        if not isinstance(self.record_outputs, bool):
            raise ValueError(f"record_outputs must be True or False, got {self.record_outputs!r}")
        if not all(is_whole(n) for n in self.layers):
            raise ValueError(f"layers must be whole numbers, got {self.layers!r}")
        genes = self.ga.population * genome_size(self.layers)  # checks the sizes
        if genes > MAX_GENES:
            raise ValueError(
                f"population x genome size must be at most {MAX_GENES:,} genes, got {genes:,}"
            )
        self.fitness_function()

    def fitness_function(self) -> Fitness:
        """The fitness this run scores cars with."""
        return Fitness.parse(self.fitness or MODES[self.mode][0])

    @property
    def mid_finish(self) -> bool:
        """Whether the mid-track checkpoint ends a car's run (mode 2)."""
        return MODES[self.mode][1]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON / MessagePack types."""
        data = asdict(self)
        data["layers"] = list(self.layers)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """The config :meth:`to_dict` wrote; unknown or missing keys are errors."""
        if not isinstance(data, dict):
            raise ValueError(f"a train config must be a mapping, got {type(data).__name__}")
        parts = {"terrain": TerrainSettings, "ga": GAConfig, "lifetime": LifetimeSettings}
        values: dict[str, Any] = {}
        for f in fields(cls):
            if f.name not in data:
                raise ValueError(f"train config lacks {f.name!r}")
            value = data[f.name]
            if f.name in parts:
                value = _part(parts[f.name], f.name, value)
            elif f.name == "layers":
                value = tuple(value)
            values[f.name] = value
        unknown = set(data) - set(values)
        if unknown:
            raise ValueError(f"train config has unknown keys: {', '.join(sorted(unknown))}")
        return cls(**values)


def _part(kind: type, name: str, value: Any) -> Any:
    if not isinstance(value, dict):
        raise ValueError(f"train config {name} must be a mapping, got {value!r}")
    try:
        return kind(**value)
    except TypeError as exc:
        raise ValueError(f"train config {name}: {exc}") from None


def _whole(name: str, value: object, *, low: int) -> None:
    if not is_whole(value) or value < low:
        raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")
