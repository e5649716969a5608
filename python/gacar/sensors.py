"""The rays a car senses the road with, as a run setting: :class:`RaySettings` (their
angles in degrees from the heading and their range in metres), which the core's
``SensorConfig`` is built from for every car of a run, its validation and its tests.

Two sets of rays have names:

- :data:`PAPER_RAYS`, ``RaySettings()``: the paper's five rays (right, right diagonal,
  front, left diagonal, left) of 40 m. ``PAPER_RAYS.config()`` is the core's own
  ``SensorConfig()`` exactly, and they are what a run header or network file that names
  no rays means (every file before the setting existed): the paper's runs
  (``TrainConfig.paper``) and the runs on roads with rules sense them. The hand-written
  and rule-following drivers read these five rays by position, so they always drive
  with them, whatever a run's network senses.
- :data:`DEFAULT_RAYS`: a new run's rays (``TrainConfig()``, ``gacar train``), nine of
  40 m, the paper's five and four more ahead (-30, -15, 15, 30 degrees): issue 20's
  5-seed confirmation drove unseen roads at about 1.04-1.06 x the reference time with
  them, against about 1.19 x with the paper's five.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from gacar import _core
from gacar.checks import is_finite

#: Most rays a car may have (each is a network input and, when recorded, a column of
#: every recorded pose).
MAX_RAYS = 64
#: Longest ray range (m): the core gathers each car's near rails within the range.
MAX_RAY_RANGE = 500.0
#: The paper's five rays' angles (degrees, counter-clockwise from the heading), which
#: ``RaySettings()`` and the core's ``SensorConfig()`` have, and their range (m), every
#: ray's by default.
PAPER_ANGLES = (-90.0, -45.0, 0.0, 45.0, 90.0)
DEFAULT_RANGE = 40.0


@dataclass(frozen=True)
class RaySettings:
    """The rays of a run's cars: ``angles`` in degrees counter-clockwise from the heading
    (right is -90), each in [-180, 180] and none twice, 1 to :data:`MAX_RAYS` of them, in
    the order the network reads them; ``range`` in metres, above 0 and at most
    :data:`MAX_RAY_RANGE`."""

    angles: tuple[float, ...] = PAPER_ANGLES
    range: float = DEFAULT_RANGE

    def __post_init__(self) -> None:
        angles = self.angles
        if (
            isinstance(angles, (str, bytes, Mapping))
            or not isinstance(angles, Sequence)
            or not 1 <= len(angles) <= MAX_RAYS
            or not all(is_finite(a) and -180 <= a <= 180 for a in angles)
        ):
            raise ValueError(
                f"ray angles must be 1 to {MAX_RAYS} numbers of degrees in [-180, 180], "
                f"got {_shown(angles)}"
            )
        # -0.0 is 0.0: one angle, one way of writing it (and of storing it).
        plain = tuple(float(a) + 0.0 for a in angles)
        if len(set(plain)) != len(plain):
            raise ValueError(f"ray angles must differ from each other, got {list(plain)}")
        if not (is_finite(self.range) and 0 < self.range <= MAX_RAY_RANGE):
            raise ValueError(
                f"ray range must be a number of metres above 0 and at most "
                f"{MAX_RAY_RANGE:g}, got {_shown(self.range)}"
            )
        object.__setattr__(self, "angles", plain)
        object.__setattr__(self, "range", float(self.range))

    @property
    def is_paper(self) -> bool:
        """Whether these are the paper's five 40 m rays (:data:`PAPER_RAYS`), the rays a
        file that names none means."""
        return self == PAPER_RAYS

    @property
    def count(self) -> int:
        """Number of rays (network inputs before the speed)."""
        return len(self.angles)

    @property
    def angles_text(self) -> str:
        """The angles as ``gacar train --rays`` takes them and :meth:`parse` reads
        them back: comma-separated degrees, ``"-90,-45,0,45,90"``."""
        return ",".join(f"{a:g}" for a in self.angles)

    def config(self, channels: Sequence[str] | None = None) -> _core.SensorConfig:
        """The core's sensors of these rays, the speed and the rule ``channels``
        (``gacar._core.SENSOR_CHANNELS``); the paper's five give the core's own default
        angles, bit for bit."""
        if self.is_paper:
            return _core.SensorConfig(channels=None if channels is None else list(channels))
        return _core.SensorConfig(
            angles=[math.radians(a) for a in self.angles],
            range=self.range,
            channels=None if channels is None else list(channels),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON / MessagePack types: ``{"angles": [...], "range": m}``."""
        return {"angles": list(self.angles), "range": self.range}

    @classmethod
    def from_dict(cls, data: object) -> RaySettings:
        """The settings :meth:`to_dict` wrote; anything else a ValueError."""
        if not isinstance(data, Mapping) or set(data) != {"angles", "range"}:
            raise ValueError(f"rays must be a mapping of angles and range, got {_shown(data)}")
        angles = data["angles"]
        if not isinstance(angles, list):
            raise ValueError(f"ray angles must be a list of degrees, got {_shown(angles)}")
        return cls(tuple(angles), data["range"])

    @classmethod
    def parse(cls, text: str, metres: float = DEFAULT_RANGE) -> RaySettings:
        """The settings of ``text``, comma-separated angles in degrees as
        ``gacar train --rays`` takes them (``"-90,-45,-20,0,20,45,90"``), or a count
        ``N`` of rays spread evenly from -90 to 90 degrees (one ray: straight ahead), of
        range ``metres``."""
        words = [w.strip() for w in text.split(",")]
        try:
            if len(words) == 1 and words[0].isdigit():
                n = int(words[0])
                if n == 1:
                    return cls((0.0,), metres)
                return cls(tuple(-90.0 + 180.0 * k / (n - 1) for k in range(n)), metres)
            return cls(tuple(_degrees(w) for w in words), metres)
        except ValueError as exc:
            raise ValueError(
                f"{exc} (--rays takes comma-separated degrees such as -90,-45,0,45,90 or a "
                f"count of rays spread from -90 to 90)"
            ) from None


#: The paper's five rays of 40 m: ``RaySettings()``, the core's ``SensorConfig()``, and
#: what a run header or network file without rays means.
PAPER_RAYS = RaySettings()
#: A new run's rays (``TrainConfig()``'s, ``gacar train``'s): nine of 40 m, the paper's
#: five and -30, -15, 15, 30 degrees.
DEFAULT_RAYS = RaySettings((-90.0, -45.0, -30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 90.0), 40.0)


def _degrees(word: str) -> float:
    try:
        return float(word)
    except ValueError:
        raise ValueError(f"ray angle {word!r} is not a number of degrees") from None


def _shown(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
