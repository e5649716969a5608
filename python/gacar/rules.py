"""Roads with rules: speed-limit signs, traffic lights, stop signs and zebra crossings
placed on a terrain's tiles, drawn from the terrain seed, and laid out for the core.

Where each rule stands:

* **Speed-limit signs** stand on a tile's entry edge and start a zone of their limit
  (km/h, or ``inf``: no limit) that holds until the next sign; before the first sign
  there is no limit.
* **Stop lines** (a traffic light or a stop sign) stand on a tile's entry edge too, at
  most one per edge. A light cycles green, yellow, red from its own offset; running it is
  crossing the line with the car's front while it is red (yellow is legal). A stop sign
  asks the car to stand still (below ``STOPPED_SPEED`` m/s) with its front within
  ``STOP_REACH`` m before the line before it crosses.
* **Zebra crossings** lie across the middle of straight tiles; their pedestrians walk
  to and fro between points :data:`SIDEWALK` m outside either rail, waiting at each side.
  The sensor rays see them and touching one ends a car's run as a crash; the crossing is
  also a stop line, which reads "occupied" while one of them walks across.

The first tile holds nothing: cars start on it. Every time is the car's own clock from
its start, so every car of a generation meets the same world. Rules are drawn from
``SeedSequence(terrain seed, spawn_key=(RULES_STREAM,))``, a stream of their own, so a
terrain is the same with or without its rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from gacar import _core
from gacar._core import Track
from gacar.checks import is_finite, is_real, is_whole
from gacar.geometry import entry_line, middle_line
from gacar.sensors import RaySettings
from gacar.simulator import Simulator, shown
from gacar.terrain import Terrain

#: Spawn key of the rules' random stream (the validation seeds use 1).
RULES_STREAM = 2
#: How far outside the rails (m) a crossing's pedestrians wait.
SIDEWALK = 1.0
#: Radius of a pedestrian's disc (m).
PEDESTRIAN_RADIUS = 0.3
#: Seconds between the pedestrians of a drawn crossing, who walk as a group.
GROUP_SPACING = 1.5
#: km/h in one m/s.
KMH = 3.6
#: Kinds of stop line.
STOP_SIGN, LIGHT = "stop", "light"
#: What a car on a road with rules senses of them besides its rays and speed (see
#: ``gacar.SensorConfig``): the zone's limit and the next stop line.
RULE_CHANNELS: tuple[str, ...] = tuple(_core.SENSOR_CHANNELS)
#: The stop-line kinds of the core's ``Rules.stop_lines`` (their fifth column).
STOP_SIGN_KIND, LIGHT_KIND, CROSSING_KIND = 0.0, 1.0, 2.0
#: The infractions a drive on a road with rules is reported by (``info`` of the envs,
#: the viewer's table): counted ones, then the seconds of speeding.
REPORTED_INFRACTIONS = ("red_lights", "stop_signs", "pedestrians_hit", "speeding_time")
#: The car's top speed (km/h): the highest speed limit a sign can give.
TOP_SPEED = _core.CarConfig().top_speed * KMH


def rule_sensors(
    settings: RuleSettings | RoadRules | bool | None, rays: RaySettings | None = None
) -> _core.SensorConfig:
    """The sensors of a car on roads with rules (drawn by ``settings``, a road's own, or
    ``True``): the ``rays`` (default: the paper's five, :data:`~gacar.sensors.PAPER_RAYS`), the
    speed and the :data:`RULE_CHANNELS`; on roads without (None or ``False``): the rays
    and the speed."""
    return (rays or RaySettings()).config(list(RULE_CHANNELS) if settings else None)


#: The network of a driver for roads with rules: the 13 inputs of the rule sensors (5
#: rays, the speed, the limit, the next stop line's distance and what stands there, one
#: of 5), a hidden layer, throttle and steer.
RULE_LAYERS = (rule_sensors(True).inputs, 8, 2)


def road_track(
    terrain: Terrain, settings: RuleSettings | RoadRules | None, mid_finish: bool = False
) -> Track:
    """``terrain``'s track with the rules ``settings`` draw for it, or with the rules of
    that road itself (:class:`RoadRules`, a road file's), or none (None)."""
    rules = settings.draw(terrain) if isinstance(settings, RuleSettings) else settings
    return terrain.track(mid_finish=mid_finish, rules=rules)


def road_simulator(
    terrain: Terrain,
    settings: RuleSettings | RoadRules | None,
    layers: tuple[int, ...],
    mid_finish: bool = False,
    rays: RaySettings | None = None,
) -> Simulator:
    """A simulator of ``terrain`` with the rules ``settings`` draw for it (or those
    :class:`RoadRules` of the road itself; None: none), its cars sensing them with
    ``rays`` (default: the paper's five), driving networks of ``layers``."""
    track = road_track(terrain, settings, mid_finish)
    return Simulator(track, sensors=rule_sensors(settings, rays), layers=layers)


@dataclass(frozen=True)
class Light:
    """A traffic light's cycle (s): green, then yellow, then red, ``offset`` s into it at
    time 0."""

    green: float
    yellow: float
    red: float
    offset: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not is_finite(value) or (f.name != "offset" and value < 0):
                raise ValueError(f"light {f.name} must be finite seconds >= 0, got {value!r}")
        if self.green + self.yellow + self.red <= 0:
            raise ValueError("a light's cycle (green + yellow + red) must be > 0 s")


@dataclass(frozen=True)
class Pedestrian:
    """One pedestrian of a crossing: walking ``speed`` (m/s), ``wait`` (s) at each side,
    ``offset`` (s) into its walk at time 0, starting from the left side of the road (as
    the car drives) or, with ``from_right``, the right."""

    speed: float
    wait: float
    offset: float = 0.0
    from_right: bool = False

    def __post_init__(self) -> None:
        if not (is_finite(self.speed) and self.speed > 0):
            raise ValueError(f"pedestrian speed must be finite and > 0 m/s, got {self.speed!r}")
        if not (is_finite(self.wait) and self.wait >= 0):
            raise ValueError(f"pedestrian wait must be finite seconds >= 0, got {self.wait!r}")
        if not is_finite(self.offset):
            raise ValueError(f"pedestrian offset must be finite seconds, got {self.offset!r}")
        if not isinstance(self.from_right, bool):
            raise ValueError(
                f"pedestrian from_right must be true or false, got {self.from_right!r}"
            )


@dataclass(frozen=True)
class TileRules:
    """What stands on one tile: a speed-limit sign on its entry edge (``limit`` km/h,
    ``inf`` for "no limit", None for no sign), a stop line there (a :class:`Light`,
    ``"stop"`` or None) and a zebra crossing across its middle (its pedestrians; straight
    tiles only)."""

    limit: float | None = None
    stop: Light | str | None = None
    crossing: tuple[Pedestrian, ...] = ()

    def __post_init__(self) -> None:
        if self.limit is not None and not (is_real(self.limit) and self.limit > 0):
            raise ValueError(f"a speed limit must be > 0 km/h or inf, got {self.limit!r}")
        if not (self.stop is None or self.stop == STOP_SIGN or isinstance(self.stop, Light)):
            raise ValueError(f"a stop line is a light, 'stop' or none, got {self.stop!r}")

    @property
    def empty(self) -> bool:
        """Whether nothing stands on the tile."""
        return self.limit is None and self.stop is None and not self.crossing


@dataclass(frozen=True)
class RoadRules:
    """The rules of a road: one :class:`TileRules` per tile in driving order, and the
    speed ``tolerance`` (km/h) over a limit that is not yet speeding."""

    tiles: tuple[TileRules, ...]
    tolerance: float = 2.0

    def __post_init__(self) -> None:
        if not (is_finite(self.tolerance) and self.tolerance >= 0):
            raise ValueError(f"tolerance must be finite km/h >= 0, got {self.tolerance!r}")
        if self.tiles and not self.tiles[0].empty:
            raise ValueError("the first tile holds no rules: cars start on it")

    @classmethod
    def none(cls, terrain: Terrain) -> RoadRules:
        """No rules on ``terrain``'s tiles."""
        return cls((TileRules(),) * len(terrain.tiles))

    def check_road(self, terrain: Terrain) -> None:
        """ValueError unless these rules fit ``terrain``: one entry per tile, crossings on
        straight tiles only."""
        if len(self.tiles) != len(terrain.tiles):
            raise ValueError(
                f"rules for {len(self.tiles)} tiles on a road of {len(terrain.tiles)} tiles"
            )
        for k, (rules, tile) in enumerate(zip(self.tiles, terrain.tiles, strict=True)):
            if rules.crossing and tile.kind != "straight":
                raise ValueError(f"tile {k} ({tile.label}) is a turn: crossings lie on straights")

    def core(self, terrain: Terrain) -> _core.Rules:
        """The core's rules for these rules on ``terrain``."""
        self.check_road(terrain)
        size, width = terrain.tile_size, terrain.road_width
        signs, lines, walkers = [], [], []
        for rules, tile in zip(self.tiles, terrain.tiles, strict=True):
            entry = entry_line(tile, size, width)
            if rules.limit is not None:
                signs.append([*entry, rules.limit / KMH])
            if isinstance(rules.stop, Light):
                light = rules.stop
                timing = [light.green, light.yellow, light.red, light.offset]
                lines.append([*entry, LIGHT_KIND, *timing])
            elif rules.stop == STOP_SIGN:
                lines.append([*entry, STOP_SIGN_KIND, 0.0, 0.0, 0.0, 0.0])
            if rules.crossing:
                # The crossing is a stop line too, occupied while one of its pedestrians
                # walks across.
                line = middle_line(tile, size, width)
                lines.append([*line, CROSSING_KIND, len(walkers), len(rules.crossing), 0.0, 0.0])
                left_x, left_y, right_x, right_y = middle_line(tile, size, width + 2 * SIDEWALK)
                for p in rules.crossing:
                    ends = [right_x, right_y, left_x, left_y] if p.from_right else [
                        left_x, left_y, right_x, right_y]  # fmt: skip
                    walkers.append([*ends, p.speed, p.wait, p.offset, PEDESTRIAN_RADIUS])
        return _core.Rules(
            limit_signs=np.array(signs, dtype=float).reshape(-1, 5),
            stop_lines=np.array(lines, dtype=float).reshape(-1, 9),
            pedestrians=np.array(walkers, dtype=float).reshape(-1, 8),
            tolerance=self.tolerance / KMH,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (a run header's ``terrain.rules`` for a run on one road):
        ``{"tiles": [...], "tolerance": km/h}``, each tile as :func:`tile_rules_dict`."""
        return {"tiles": [tile_rules_dict(t) for t in self.tiles], "tolerance": self.tolerance}

    @classmethod
    def from_dict(cls, data: object, where: str = "rules") -> RoadRules:
        """Rules written by :meth:`to_dict`; ValueError naming the field."""
        root = _mapping(data, where)
        _only(root, {"tiles", "tolerance"}, where)
        tiles = root.get("tiles")
        if not isinstance(tiles, list):
            raise ValueError(f"{where}.tiles must be a list, got {shown(tiles)}")
        rules = []
        for k, item in enumerate(tiles):
            at = f"{where}.tiles[{k}]"
            _only(_mapping(item, at), {"limit", "stop", "crossing"}, at)
            rules.append(tile_rules_from_dict(item, at))
        tolerance = root.get("tolerance", cls.tolerance)
        if not is_finite(tolerance):
            raise ValueError(f"{where}.tolerance must be a finite number, got {shown(tolerance)}")
        return cls(tuple(rules), float(tolerance))

    def counts(self) -> dict[str, int]:
        """How many of each kind of rule the road holds."""
        return {
            "limit_signs": sum(t.limit is not None for t in self.tiles),
            "lights": sum(isinstance(t.stop, Light) for t in self.tiles),
            "stop_signs": sum(t.stop == STOP_SIGN for t in self.tiles),
            "crossings": sum(bool(t.crossing) for t in self.tiles),
            "pedestrians": sum(len(t.crossing) for t in self.tiles),
        }


@dataclass(frozen=True)
class RuleSettings:
    """How many rules a generated road holds and how they behave.

    ``limit_signs``, ``lights`` and ``stop_signs`` are shares of the tile entries after
    the first tile (``lights + stop_signs`` at most 1: one stop line per entry);
    ``crossings`` the share of straight tiles after the first with a zebra crossing.
    ``limits`` are the signs' limits to draw from, km/h (``inf``: no limit, the car's top
    speed); ``green``, ``yellow``, ``red`` a light's seconds of each (each light starts at
    a random point of its cycle); ``pedestrians`` per crossing, walking ``pedestrian_speed``
    m/s and waiting ``pedestrian_wait`` s at each side, as a group (:data:`GROUP_SPACING`
    s apart) from a random point of their walk; ``tolerance`` the km/h over a
    limit that is not yet speeding.
    """

    limit_signs: float = 0.3
    lights: float = 0.15
    stop_signs: float = 0.1
    crossings: float = 0.25
    limits: tuple[float, ...] = (30.0, 50.0, 70.0, math.inf)
    green: float = 8.0
    yellow: float = 2.0
    red: float = 6.0
    pedestrians: int = 2
    pedestrian_speed: float = 1.4
    pedestrian_wait: float = 15.0
    tolerance: float = 2.0

    def __post_init__(self) -> None:
        for name in ("limit_signs", "lights", "stop_signs", "crossings"):
            value = getattr(self, name)
            if not (is_real(value) and 0 <= value <= 1):
                raise ValueError(f"{name} must be a share in [0, 1], got {value!r}")
        if self.lights + self.stop_signs > 1:
            raise ValueError(
                f"lights + stop_signs must be at most 1 (one stop line per tile entry), got "
                f"{self.lights!r} + {self.stop_signs!r}"
            )
        if not isinstance(self.limits, tuple) or not self.limits:
            raise ValueError(f"limits must be a tuple of one or more km/h, got {self.limits!r}")
        for limit in self.limits:
            if not (is_real(limit) and (0 < limit <= TOP_SPEED or limit == math.inf)):
                raise ValueError(
                    f"limits must be > 0 and at most the top speed {TOP_SPEED:g} km/h "
                    f"(inf: no limit), got {limit!r}"
                )
        Light(self.green, self.yellow, self.red)  # checks the durations
        if not (is_whole(self.pedestrians) and 0 <= self.pedestrians <= MAX_PEDESTRIANS):
            raise ValueError(
                f"pedestrians must be a whole number 0 to {MAX_PEDESTRIANS} per crossing, got "
                f"{self.pedestrians!r}"
            )
        Pedestrian(self.pedestrian_speed, self.pedestrian_wait)  # checks speed and wait
        RoadRules((), self.tolerance)  # checks the tolerance

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (``inf`` limits as the string "inf")."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        data["limits"] = [_limit_text(v) for v in self.limits]
        return data

    @classmethod
    def from_dict(cls, data: object) -> RuleSettings:
        """Settings written by :meth:`to_dict`; ValueError naming the field."""
        root = _mapping(data, "rules")
        known = {f.name for f in fields(cls)}
        _only(root, known, "rules")
        values = dict(root)
        if "limits" in values:
            if not isinstance(values["limits"], list):
                raise ValueError(f"rules.limits must be a list, got {values['limits']!r}")
            values["limits"] = tuple(_limit_value(v, "rules.limits") for v in values["limits"])
        return cls(**values)

    def draw(self, terrain: Terrain) -> RoadRules:
        """The rules of ``terrain``, drawn from its seed (see the module docstring): the
        same terrain and settings always give the same rules."""
        rng = np.random.default_rng(
            np.random.SeedSequence(terrain.stats.seed, spawn_key=(RULES_STREAM,))
        )
        cycle = self.green + self.yellow + self.red
        tiles = [TileRules()]
        for tile in terrain.tiles[1:]:
            # The same draws for every tile, whatever they decide, so that one setting's
            # change moves no other rule.
            sign, stop, crossing, light_offset, walk_offset = rng.random(5)
            limit = self.limits[int(rng.integers(len(self.limits)))]
            # A crossing's pedestrians walk as a group, one behind the other, all from
            # the same side, at a random point of their walk.
            walk = (terrain.road_width + 2 * SIDEWALK) / self.pedestrian_speed
            start = float(walk_offset * 2 * (self.pedestrian_wait + walk))
            walks = [
                Pedestrian(self.pedestrian_speed, self.pedestrian_wait, start + j * GROUP_SPACING)
                for j in range(self.pedestrians)
            ]
            kind: Light | str | None = None
            if stop < self.lights:
                kind = Light(self.green, self.yellow, self.red, float(light_offset * cycle))
            elif stop < self.lights + self.stop_signs:
                kind = STOP_SIGN
            tiles.append(
                TileRules(
                    limit=float(limit) if sign < self.limit_signs else None,
                    stop=kind,
                    crossing=tuple(walks)
                    if tile.kind == "straight" and crossing < self.crossings
                    else (),
                )
            )
        return RoadRules(tuple(tiles), self.tolerance)


#: Most pedestrians on one crossing.
MAX_PEDESTRIANS = 16


def _limit_text(limit: float | None) -> float | str | None:
    return "inf" if limit == math.inf else limit


def _limit_value(value: object, where: str) -> float:
    if value == "inf":
        return math.inf
    if not is_finite(value):
        raise ValueError(f'{where} holds {value!r}: a limit is a number of km/h or "inf"')
    return float(value)  # type: ignore[arg-type]


def tile_rules_dict(rules: TileRules) -> dict[str, Any]:
    """A tile's rules as plain JSON types: only what stands there (see
    :func:`tile_rules_from_dict`)."""
    data: dict[str, Any] = {}
    if rules.limit is not None:
        data["limit"] = _limit_text(rules.limit)
    if isinstance(rules.stop, Light):
        data["stop"] = {"light": [rules.stop.green, rules.stop.yellow, rules.stop.red],
                        "offset": rules.stop.offset}  # fmt: skip
    elif rules.stop is not None:
        data["stop"] = rules.stop
    if rules.crossing:
        data["crossing"] = [
            {"speed": p.speed, "wait": p.wait, "offset": p.offset, "from_right": p.from_right}
            for p in rules.crossing
        ]
    return data


def tile_rules_from_dict(item: dict[str, Any], at: str) -> TileRules:
    """The rules of a tile's mapping (its keys ``limit``, ``stop``, ``crossing``; others
    are the caller's); ValueError naming ``at`` and the key."""
    limit = item.get("limit")
    stop = item.get("stop")
    try:
        if isinstance(stop, dict):
            _only(stop, {"light", "offset"}, f"{at}.stop")
            phases = stop.get("light")
            if not (isinstance(phases, list) and len(phases) == 3):
                raise ValueError(f"{at}.stop.light must be [green, yellow, red] seconds")
            stop = Light(*phases, offset=stop.get("offset", 0.0))
        elif stop is not None and stop != STOP_SIGN:
            raise ValueError(f'{at}.stop must be "stop" or {{"light": [g, y, r]}}, got {stop!r}')
        walks = item.get("crossing", [])
        if not isinstance(walks, list) or len(walks) > MAX_PEDESTRIANS:
            raise ValueError(f"{at}.crossing must list at most {MAX_PEDESTRIANS} pedestrians")
        pedestrians = []
        for j, walk in enumerate(walks):
            w = _mapping(walk, f"{at}.crossing[{j}]")
            _only(w, {"speed", "wait", "offset", "from_right"}, f"{at}.crossing[{j}]")
            pedestrians.append(Pedestrian(**w))
        return TileRules(
            limit=None if limit is None else _limit_value(limit, f"{at}.limit"),
            stop=stop,
            crossing=tuple(pedestrians),
        )
    except (TypeError, ValueError) as exc:
        message = str(exc)
        raise ValueError(message if message.startswith(at) else f"{at}: {message}") from None


def _mapping(data: object, where: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a mapping, got {type(data).__name__}")
    return data


def _only(data: dict[str, Any], keys: set[str], where: str) -> None:
    unknown = set(map(str, data)) - keys
    if unknown:
        raise ValueError(
            f"{where} holds {', '.join(sorted(unknown))}; it may hold {', '.join(sorted(keys))}"
        )
