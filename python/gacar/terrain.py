"""Procedural terrain: a road of square tiles laid out by a seeded candidate search.

A terrain is a square grid of tiles (60 m by default). ``cell = (x, y)`` indexes the grid
with east = +x and north = +y. Road tiles are either *straight* (labelled by the travel
direction: ``N``, ``E``, ``S``, ``W``) or *turns* (labelled by the travel direction before
and after the turn: ``NE``, ``NW``, ``EN``, ``ES``, ``SE``, ``SW``, ``WN``, ``WS``); every
other cell of the bounding box is grass. Directions are stored as quarter turns
counter-clockwise from east (E = 0, N = 1, W = 2, S = 3), so a heading in radians is
``direction * pi / 2``.

Connection rule (general, not a table): a tile's entry direction (first letter) equals the
previous tile's exit direction (last letter), and it sits in the neighbouring cell along
that direction.

The search follows the paper: lay out ``candidates`` roads as numbers only, vectorised
over candidates with numpy, count each one's overlaps (tiles placed on an already occupied
cell), and keep the candidate with the fewest overlaps and, among those, the longest
straight-line distance from the start (middle of the first tile's entry edge) to the end
(middle of the last tile's exit edge). Ties go to the earliest candidate. The kept road
must be free of overlaps, otherwise :func:`generate_terrain` raises ``ValueError``.

Choices made here:

* **Straight share is exact per terrain**: every candidate has ``floor(straight_ratio *
  roads + 0.5)`` straight tiles (the nearest integer, halves rounded up) at shuffled
  positions; the rest are turns.
* **Each candidate starts in a random direction** and turns left or right with equal odds.
* **Rule tightening**: a turn tile can never lead back onto the previous cell (the exit is
  never opposite the entry), and *three turns in a row in the same direction are
  forbidden* (the third one is mirrored): they send the road fully back, so the tile after
  them would land on the cell just before them. A U-turn (two turns in a row the same
  way) is allowed: it steps into the neighbouring lane without overlap. Longer loops are
  left to the overlap count.
* Cells are shifted so that the bounding box starts at cell ``(0, 0)``; with the tile size
  this puts cell ``(0, 0)``'s lower-left corner at the origin and all coordinates >= 0.

The same arguments always give the same terrain: all randomness comes from one
``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from gacar.checks import is_real, is_whole
from gacar.documents import check_format
from gacar.geometry import TrackGeometry, track_geometry

if TYPE_CHECKING:
    from gacar._core import Track
    from gacar.rules import RoadRules

#: Direction letters indexed by quarter turns counter-clockwise from east.
DIRECTIONS = "ENWS"
#: Grid step (dx, dy) of each direction, indexed like :data:`DIRECTIONS`.
STEPS = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int64)
STRAIGHT_LABELS = tuple(DIRECTIONS)
TURN_LABELS = tuple(
    a + b for i, a in enumerate(DIRECTIONS) for j, b in enumerate(DIRECTIONS) if (i - j) % 2
)
LABELS = STRAIGHT_LABELS + TURN_LABELS

#: Narrowest road accepted (m): a car is 2 m wide.
MIN_ROAD_WIDTH = 1.0
#: The generator's defaults (the paper's 20-tile roads), which every other default names.
DEFAULT_ROADS = 20
DEFAULT_STRAIGHT_RATIO = 0.4
DEFAULT_CANDIDATES = 5000
#: The tile size and road width (m) of every generated terrain.
DEFAULT_TILE_SIZE = 60.0
DEFAULT_ROAD_WIDTH = 12.0
#: Largest tile accepted (m); the default is 60 m.
MAX_TILE_SIZE = 10_000.0
#: Most road tiles, and most tiles laid out by one candidate search (roads x candidates:
#: 20 times the default search, about 100 MB), so that every search ends soon.
MAX_ROADS = 1000
MAX_SEARCH_TILES = 2_000_000

#: ``format`` tag of :meth:`Terrain.to_dict`, and the version of that layout.
DICT_FORMAT = "gacar.terrain"
#: The keys of :meth:`Terrain.to_dict`'s mapping and of its search stats.
_DICT_KEYS = frozenset({"format", "version", "tile_size", "road_width", "tiles", "stats"})
_STATS_KEYS = frozenset(
    {"seed", "straight_ratio", "candidates", "free_candidates", "overlaps", "distance", "seconds"}
)
DICT_VERSION = 1

Cell = tuple[int, int]


@dataclass(frozen=True)
class Tile:
    """One road tile: its label (travel direction(s)) and the grid cell it occupies."""

    label: str
    cell: Cell

    def __post_init__(self) -> None:
        if self.label not in LABELS:
            raise ValueError(f"tile label must be one of {', '.join(LABELS)}, got {self.label!r}")
        if not (
            isinstance(self.cell, tuple) and len(self.cell) == 2 and all(map(is_whole, self.cell))
        ):
            raise ValueError(f"tile cell must be a tuple of two integers, got {self.cell!r}")

    @property
    def kind(self) -> str:
        """``"straight"`` or ``"turn"``."""
        return "straight" if len(self.label) == 1 else "turn"

    @property
    def entry_dir(self) -> int:
        """Travel direction on entering the tile, in quarter turns counter-clockwise from east."""
        return DIRECTIONS.index(self.label[0])

    @property
    def exit_dir(self) -> int:
        """Travel direction on leaving the tile, in quarter turns counter-clockwise from east."""
        return DIRECTIONS.index(self.label[-1])

    @property
    def next_cell(self) -> Cell:
        """The neighbouring cell the road leads into after this tile."""
        dx, dy = STEPS[self.exit_dir]
        return (self.cell[0] + int(dx), self.cell[1] + int(dy))


def connects(before: Tile, after: Tile) -> bool:
    """The connection rule: ``after`` enters the way ``before`` leaves, in the next cell."""
    return after.entry_dir == before.exit_dir and after.cell == before.next_cell


@dataclass(frozen=True)
class SearchStats:
    """How the kept terrain was found: the settings and the outcome of the candidate search.

    ``seconds`` is the wall-clock time of :func:`generate_terrain`; it does not take part
    in equality, so that the same arguments compare equal however long they took.
    """

    seed: int
    straight_ratio: float
    candidates: int
    free_candidates: int  # candidates without any overlap
    overlaps: int  # overlaps of the kept candidate
    distance: float  # start -> end straight-line distance of the kept candidate, metres
    seconds: float = field(compare=False)


@dataclass(frozen=True)
class Terrain:
    """A road of connected tiles in driving order on a grid whose bounding box starts at (0, 0).

    Construction validates the road (connection rule, each cell used once, normalised
    cells, sizes), so every ``Terrain`` is drivable.
    """

    tiles: tuple[Tile, ...]
    tile_size: float
    road_width: float
    stats: SearchStats

    def __post_init__(self) -> None:
        _check_sizes(self.tile_size, self.road_width)
        _check_road(self.tiles)
        if not isinstance(self.stats, SearchStats):
            raise ValueError(f"stats must be a SearchStats, got {type(self.stats).__name__}")

    def _repr_html_(self) -> str:
        """The terrain in a notebook: the viewer inline, the hand-written driver driving
        it to the end (:func:`gacar.road_drives.terrain_drive_data`)."""
        from gacar.road_drives import terrain_drive_data
        from gacar.viewer import viewer_iframe

        return viewer_iframe(terrain_drive_data(self))

    @property
    def grid_size(self) -> tuple[int, int]:
        """Width and height of the bounding box, in cells."""
        return (
            1 + max(t.cell[0] for t in self.tiles),
            1 + max(t.cell[1] for t in self.tiles),
        )

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the bounding box, metres."""
        width, height = self.grid_size
        return (0.0, 0.0, width * self.tile_size, height * self.tile_size)

    @property
    def empty_cells(self) -> tuple[Cell, ...]:
        """Grass cells of the bounding box, row by row from the south-west corner."""
        width, height = self.grid_size
        used = {t.cell for t in self.tiles}
        return tuple((x, y) for y in range(height) for x in range(width) if (x, y) not in used)

    @property
    def straight_share(self) -> float:
        """Fraction of the road tiles that are straight."""
        return sum(t.kind == "straight" for t in self.tiles) / len(self.tiles)

    def geometry(self, arc_segments: int = 8) -> TrackGeometry:
        """Rails, checkpoints, scores, start pose and finish line; see :mod:`gacar.geometry`."""
        return track_geometry(self, arc_segments)

    def track(
        self, arc_segments: int = 8, mid_finish: bool = False, rules: RoadRules | None = None
    ) -> Track:
        """The terrain as the Rust core's ``Track``, ready for simulation.

        With ``mid_finish`` the checkpoint in the middle of the road is the finish line
        that removes a car (the paper's efficiency mode); otherwise a car drives until the
        last checkpoint. ``rules`` (:class:`gacar.rules.RoadRules` for this terrain) put
        signs, lights and crossings on the road."""
        from gacar._core import Track

        g = self.geometry(arc_segments)
        return Track(
            rails=g.rails,
            checkpoints=g.checkpoints,
            scores=g.scores,
            start=g.start,
            finish=g.finish if mid_finish else None,
            rules=None if rules is None else rules.core(self),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON / MessagePack types (dict, list, str, int, float); see :meth:`from_dict`."""
        stats = self.stats
        return {
            "format": DICT_FORMAT,
            "version": DICT_VERSION,
            "tile_size": self.tile_size,
            "road_width": self.road_width,
            "tiles": [{"label": t.label, "cell": list(t.cell)} for t in self.tiles],
            "stats": {
                "seed": stats.seed,
                "straight_ratio": stats.straight_ratio,
                "candidates": stats.candidates,
                "free_candidates": stats.free_candidates,
                "overlaps": stats.overlaps,
                "distance": stats.distance,
                "seconds": stats.seconds,
            },
        }

    @classmethod
    def from_dict(cls, data: object) -> Terrain:
        """Rebuild a terrain written by :meth:`to_dict`; ``ValueError`` on malformed input."""
        root = _mapping(data, "terrain", _DICT_KEYS)
        check_format(
            root,
            fmt=DICT_FORMAT,
            version=DICT_VERSION,
            error=ValueError,
            where="terrain",
            what="terrain",
        )
        tiles_data = _value(root, "tiles", list, "a list")
        tiles = tuple(_tile_from_dict(item, i) for i, item in enumerate(tiles_data))
        stats = _mapping(root.get("stats"), "stats", _STATS_KEYS)
        return cls(
            tiles=tiles,
            tile_size=float(_value(root, "tile_size", is_real, "a number")),
            road_width=float(_value(root, "road_width", is_real, "a number")),
            stats=SearchStats(
                seed=_value(stats, "seed", is_whole, "an integer"),
                straight_ratio=float(_value(stats, "straight_ratio", is_real, "a number")),
                candidates=_value(stats, "candidates", is_whole, "an integer"),
                free_candidates=_value(stats, "free_candidates", is_whole, "an integer"),
                overlaps=_value(stats, "overlaps", is_whole, "an integer"),
                distance=float(_value(stats, "distance", is_real, "a number")),
                seconds=float(_value(stats, "seconds", is_real, "a number")),
            ),
        )


def _mapping(data: object, what: str, keys: frozenset[str] | None = None) -> dict[str, Any]:
    """``data`` as a dict (holding no key outside ``keys``, when given), or a ValueError
    naming ``what``."""
    if not isinstance(data, dict):
        raise ValueError(f"{what} must be a mapping, got {type(data).__name__}")
    unknown = set(map(str, data)) - keys if keys is not None else set()
    if unknown:
        raise ValueError(f"{what} holds unknown keys {', '.join(sorted(unknown))}")
    return data


def _value(
    data: dict[str, Any], key: str, accept: type | Callable[[object], bool], expected: str
) -> Any:
    """``data[key]`` if it is of the accepted type (a type or a predicate), else ValueError."""
    if key not in data:
        raise ValueError(f"terrain field {key!r} is missing")
    value = data[key]
    ok = isinstance(value, accept) if isinstance(accept, type) else accept(value)
    if not ok:
        raise ValueError(f"terrain field {key!r} must be {expected}, got {value!r}")
    return value


def _tile_from_dict(item: object, index: int) -> Tile:
    """One tile of :meth:`Terrain.to_dict`'s ``tiles`` list."""
    tile = _mapping(item, f"tile {index}", frozenset({"label", "cell"}))
    label = _value(tile, "label", str, "a string")
    cell = _value(tile, "cell", list, "a list [x, y]")
    return Tile(label, tuple(cell))


def _check_sizes(tile_size: object, road_width: object) -> None:
    """Tile size and road width must be positive, finite, and the road narrower than a tile."""
    if not (is_real(tile_size) and math.isfinite(tile_size) and 0 < tile_size <= MAX_TILE_SIZE):
        raise ValueError(
            f"tile_size must be a positive number of metres, at most {MAX_TILE_SIZE:g}, got "
            f"{tile_size!r}"
        )
    if not (is_real(road_width) and MIN_ROAD_WIDTH <= road_width < tile_size):
        raise ValueError(
            f"road_width must be a number in [{MIN_ROAD_WIDTH}, tile_size={tile_size}) metres, "
            f"got {road_width!r}"
        )


def _check_road(tiles: object) -> None:
    """A non-empty tuple of tiles, each connected to the previous, no cell used twice."""
    if not (isinstance(tiles, tuple) and tiles and all(isinstance(t, Tile) for t in tiles)):
        raise ValueError("tiles must be a non-empty tuple of Tile")
    if len(tiles) > MAX_ROADS:
        raise ValueError(f"a road has at most {MAX_ROADS} tiles, got {len(tiles)}")
    for i in range(1, len(tiles)):
        if not connects(tiles[i - 1], tiles[i]):
            raise ValueError(
                f"tile {i} ({tiles[i].label} at {tiles[i].cell}) does not connect to "
                f"tile {i - 1} ({tiles[i - 1].label} at {tiles[i - 1].cell})"
            )
    cells = [t.cell for t in tiles]
    if len(set(cells)) != len(cells):
        raise ValueError("tiles overlap: a cell is used by more than one tile")
    if min(x for x, _ in cells) != 0 or min(y for _, y in cells) != 0:
        raise ValueError("tile cells must be shifted so that the bounding box starts at (0, 0)")


def check_generation_args(
    seed: object, roads: object, straight_ratio: object, candidates: object
) -> None:
    """ValueError naming the argument and its accepted range for any bad search setting."""
    if not (is_whole(seed) and seed >= 0):
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    if not (is_whole(roads) and 1 <= roads <= MAX_ROADS):
        raise ValueError(f"roads must be an integer >= 1 and <= {MAX_ROADS}, got {roads!r}")
    if not (is_real(straight_ratio) and 0.0 <= straight_ratio <= 1.0):
        raise ValueError(f"straight_ratio must be a number in [0, 1], got {straight_ratio!r}")
    if not (is_whole(candidates) and candidates >= 1):
        raise ValueError(f"candidates must be an integer >= 1, got {candidates!r}")
    if roads * candidates > MAX_SEARCH_TILES:
        raise ValueError(
            f"roads x candidates must be at most {MAX_SEARCH_TILES:,} tiles, got "
            f"{roads} x {candidates}"
        )


def straight_count(roads: int, straight_ratio: float) -> int:
    """Number of straight tiles in each candidate: the nearest integer, halves rounded up."""
    return math.floor(straight_ratio * roads + 0.5)


def _turns(rng: np.random.Generator, candidates: int, roads: int, straights: int) -> np.ndarray:
    """Turn of every tile of every candidate: 0 straight, +1 left, -1 right, shape (C, R).

    Exactly ``straights`` zeros per row at shuffled positions; never three equal turns in a
    row (the tile after them would land on the cell before them).
    """
    is_straight = rng.permuted(np.tile(np.arange(roads) < straights, (candidates, 1)), axis=1)
    turns = np.where(is_straight, 0, rng.integers(0, 2, size=(candidates, roads)) * 2 - 1)
    for i in range(2, roads):
        loop = (
            (turns[:, i] != 0) & (turns[:, i] == turns[:, i - 1]) & (turns[:, i] == turns[:, i - 2])
        )
        turns[loop, i] *= -1
    return turns


@dataclass(frozen=True)
class _Candidates:
    """Candidate roads as numbers: directions and cells of every tile, shape (C, R[, 2])."""

    entry_dirs: np.ndarray
    exit_dirs: np.ndarray
    cells: np.ndarray

    @property
    def overlaps(self) -> np.ndarray:
        """Per candidate, the number of tiles placed on an already occupied cell."""
        span = 2 * self.cells.shape[1] + 1  # cells lie within +-roads of the origin
        keys = np.sort(self.cells[..., 0] * span + self.cells[..., 1], axis=1)
        return np.count_nonzero(keys[:, 1:] == keys[:, :-1], axis=1)

    @property
    def distances(self) -> np.ndarray:
        """Per candidate, start -> end straight-line distance in tiles (edge middles)."""
        start = -0.5 * STEPS[self.entry_dirs[:, 0]]
        end = self.cells[:, -1] + 0.5 * STEPS[self.exit_dirs[:, -1]]
        return np.hypot(*(end - start).T)


def _lay_out(rng: np.random.Generator, candidates: int, roads: int, straights: int) -> _Candidates:
    """Lay out ``candidates`` random roads from cell (0, 0), following the connection rule."""
    start_dirs = rng.integers(0, 4, size=(candidates, 1))
    exit_dirs = (start_dirs + np.cumsum(_turns(rng, candidates, roads, straights), axis=1)) % 4
    entry_dirs = np.concatenate([start_dirs, exit_dirs[:, :-1]], axis=1)
    steps = np.cumsum(STEPS[exit_dirs[:, :-1]], axis=1)
    cells = np.concatenate([np.zeros((candidates, 1, 2), dtype=np.int64), steps], axis=1)
    return _Candidates(entry_dirs=entry_dirs, exit_dirs=exit_dirs, cells=cells)


def _label(entry_dir: int, exit_dir: int) -> str:
    """Tile label from its entry and exit directions."""
    return DIRECTIONS[entry_dir] + ("" if entry_dir == exit_dir else DIRECTIONS[exit_dir])


def generate_terrain(
    seed: int = 0,
    roads: int = DEFAULT_ROADS,
    straight_ratio: float = DEFAULT_STRAIGHT_RATIO,
    candidates: int = DEFAULT_CANDIDATES,
    tile_size: float = DEFAULT_TILE_SIZE,
    road_width: float = DEFAULT_ROAD_WIDTH,
) -> Terrain:
    """The best of ``candidates`` random roads of ``roads`` tiles (see the module docstring).

    Raises ``ValueError`` for a bad argument, or when every candidate overlaps itself
    (then more candidates or fewer roads help).
    """
    began = time.perf_counter()
    check_generation_args(seed, roads, straight_ratio, candidates)
    _check_sizes(tile_size, road_width)
    rng = np.random.default_rng(seed)
    layout = _lay_out(rng, candidates, roads, straight_count(roads, straight_ratio))
    overlaps, distances = layout.overlaps, layout.distances
    best = int(np.lexsort((-distances, overlaps))[0])
    if overlaps[best]:
        raise ValueError(
            f"none of the {candidates} candidates of {roads} roads was free of overlaps; "
            "raise candidates or lower roads"
        )
    cells = layout.cells[best] - layout.cells[best].min(axis=0)
    tiles = tuple(
        Tile(_label(int(a), int(b)), (int(x), int(y)))
        for a, b, (x, y) in zip(layout.entry_dirs[best], layout.exit_dirs[best], cells, strict=True)
    )
    stats = SearchStats(
        seed=int(seed),
        straight_ratio=float(straight_ratio),
        candidates=int(candidates),
        free_candidates=int(np.count_nonzero(overlaps == 0)),
        overlaps=int(overlaps[best]),
        distance=float(distances[best] * tile_size),
        seconds=time.perf_counter() - began,
    )
    return Terrain(
        tiles=tiles, tile_size=float(tile_size), road_width=float(road_width), stats=stats
    )
