"""Tiles, connection rule, candidate search and serialisation of :mod:`gacar.terrain`."""

from __future__ import annotations

import copy
import itertools
import json
import math
import re
import statistics
import time

import msgpack
import numpy as np
import pytest
from hypothesis import example, given, reject, settings
from hypothesis import strategies as st
from mutations import Mutation, set_at

from gacar.terrain import SearchStats, Terrain, Tile, generate_terrain

#: Grid step of each travel direction, north = +y, east = +x (written out independently).
STEP = {"N": (0, 1), "E": (1, 0), "S": (0, -1), "W": (-1, 0)}
TURN_LABELS = {"NE", "NW", "EN", "ES", "SE", "SW", "WN", "WS"}
REVERSE = {"N": "S", "S": "N", "E": "W", "W": "E"}

seeds = st.integers(0, 2**32 - 1)
roads = st.integers(1, 40)
ratios = st.floats(0.0, 1.0)


def make(seed: int, n_roads: int, ratio: float, candidates: int = 200) -> Terrain:
    """A terrain from a small search; a search without overlap-free candidates is rejected."""
    try:
        return generate_terrain(
            seed=seed, roads=n_roads, straight_ratio=ratio, candidates=candidates
        )
    except ValueError as exc:
        if "free of overlaps" not in str(exc):
            raise
        reject()


@settings(max_examples=60, deadline=None)
@given(seeds, roads, ratios)
def test_consecutive_tiles_connect(seed: int, n_roads: int, ratio: float) -> None:
    tiles = make(seed, n_roads, ratio).tiles
    for before, after in itertools.pairwise(tiles):
        assert after.label[0] == before.label[-1]
        dx, dy = STEP[before.label[-1]]
        assert after.cell == (before.cell[0] + dx, before.cell[1] + dy)


@settings(max_examples=60, deadline=None)
@given(seeds, roads, ratios)
def test_labels_kinds_and_cells(seed: int, n_roads: int, ratio: float) -> None:
    terrain = make(seed, n_roads, ratio)
    assert len(terrain.tiles) == n_roads
    cells = [t.cell for t in terrain.tiles]
    assert len(set(cells)) == len(cells)
    for tile in terrain.tiles:
        assert tile.label in set(STEP) | TURN_LABELS
        assert tile.kind == ("straight" if tile.label in STEP else "turn")
    width, height = terrain.grid_size
    assert min(x for x, _ in cells) == 0 and min(y for _, y in cells) == 0
    grid = {(x, y) for x in range(width) for y in range(height)}
    assert set(cells) | set(terrain.empty_cells) == grid
    assert not set(cells) & set(terrain.empty_cells)
    assert terrain.bounds == (0.0, 0.0, width * 60.0, height * 60.0)


@settings(max_examples=60, deadline=None)
@given(seeds, roads, ratios)
@example(seed=0, n_roads=5, ratio=0.5)  # 2.5 straight tiles round up to 3
@example(seed=0, n_roads=21, ratio=0.5)
def test_straight_share_is_exact(seed: int, n_roads: int, ratio: float) -> None:
    terrain = make(seed, n_roads, ratio)
    straights = sum(t.kind == "straight" for t in terrain.tiles)
    assert straights == math.floor(ratio * n_roads + 0.5)
    assert abs(terrain.straight_share - ratio) <= 0.5 / n_roads + 1e-12


@settings(max_examples=60, deadline=None)
@given(seeds, roads, st.floats(0.0, 0.5))
def test_never_three_equal_turns_in_a_row(seed: int, n_roads: int, ratio: float) -> None:
    order = "ENWS"
    turns = [
        (order.index(t.label[-1]) - order.index(t.label[0])) % 4
        for t in make(seed, n_roads, ratio).tiles
    ]
    for i in range(2, len(turns)):
        assert not (turns[i] != 0 and turns[i] == turns[i - 1] == turns[i - 2])


@settings(max_examples=40, deadline=None)
@given(seeds, roads, ratios)
def test_stats_describe_the_kept_candidate(seed: int, n_roads: int, ratio: float) -> None:
    terrain = make(seed, n_roads, ratio)
    stats = terrain.stats
    assert stats.overlaps == 0
    assert 1 <= stats.free_candidates <= stats.candidates == 200
    assert (stats.seed, stats.straight_ratio) == (seed, ratio)
    first, last = terrain.tiles[0], terrain.tiles[-1]
    start = np.add(first.cell, 0.5) - 0.5 * np.array(STEP[first.label[0]])
    end = np.add(last.cell, 0.5) + 0.5 * np.array(STEP[last.label[-1]])
    assert stats.distance == pytest.approx(60.0 * np.hypot(*(end - start)))
    assert stats.seconds > 0


def test_defaults_follow_the_paper() -> None:
    terrain = generate_terrain()
    assert len(terrain.tiles) == 20
    assert terrain.straight_share == 0.4
    assert terrain.stats.candidates == 5000
    assert terrain.tile_size == 60.0


def test_wider_search_ends_further() -> None:
    """The kept terrain maximises start-to-end distance, so more candidates find longer ones."""
    small = [generate_terrain(seed=s, candidates=10).stats.distance for s in range(20)]
    large = [generate_terrain(seed=s, candidates=2000).stats.distance for s in range(20)]
    assert statistics.mean(large) > statistics.mean(small)
    assert max(large) <= 20 * 60.0  # never further than the road is long


@settings(max_examples=20, deadline=None)
@given(seeds, roads, ratios)
def test_same_arguments_same_terrain(seed: int, n_roads: int, ratio: float) -> None:
    assert make(seed, n_roads, ratio) == make(seed, n_roads, ratio)


def test_seeds_give_different_terrains() -> None:
    layouts = {
        tuple(t.label for t in generate_terrain(seed=s, candidates=50).tiles) for s in range(10)
    }
    assert len(layouts) > 5


def test_search_is_fast_enough() -> None:
    """The paper's defaults (5000 candidates x 20 roads) take at most half a second."""
    times = []
    for seed in range(3):
        began = time.perf_counter()
        generate_terrain(seed=seed)
        times.append(time.perf_counter() - began)
    assert statistics.median(times) <= 0.5


def test_no_free_candidate_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match=r"none of the 1 candidates .* free of overlaps"):
        generate_terrain(roads=300, candidates=1)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"roads": 0}, "roads must be an integer >= 1"),
        ({"roads": -3}, "roads must be an integer >= 1"),
        ({"roads": 2.0}, "roads must be an integer >= 1"),
        ({"roads": True}, "roads must be an integer >= 1"),
        ({"straight_ratio": -0.01}, "straight_ratio must be a number in [0, 1]"),
        ({"straight_ratio": 1.01}, "straight_ratio must be a number in [0, 1]"),
        ({"straight_ratio": math.nan}, "straight_ratio must be a number in [0, 1]"),
        ({"straight_ratio": "0.4"}, "straight_ratio must be a number in [0, 1]"),
        ({"candidates": 0}, "candidates must be an integer >= 1"),
        ({"candidates": 10.5}, "candidates must be an integer >= 1"),
        ({"seed": -1}, "seed must be an integer >= 0"),
        ({"seed": 1.5}, "seed must be an integer >= 0"),
        ({"tile_size": 0.0}, "tile_size must be a positive number"),
        ({"tile_size": -60.0}, "tile_size must be a positive number"),
        ({"tile_size": math.inf}, "tile_size must be a positive number"),
        ({"road_width": 0.0}, "road_width must be a number in [1.0, tile_size=60.0)"),
        ({"road_width": -1.0}, "road_width must be a number in [1.0, tile_size=60.0)"),
        ({"road_width": 60.0}, "road_width must be a number in [1.0, tile_size=60.0)"),
        ({"road_width": 80.0}, "road_width must be a number in [1.0, tile_size=60.0)"),
        ({"road_width": math.nan}, "road_width must be a number in [1.0, tile_size=60.0)"),
        ({"road_width": 0.5}, "road_width must be a number in [1.0, tile_size=60.0)"),
    ],
)
def test_bad_arguments_raise(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        generate_terrain(**{"candidates": 10, **kwargs})


def plain_types_only(value: object) -> bool:
    """Whether ``value`` is built of dict (str keys), list, str, int and float only."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and plain_types_only(v) for k, v in value.items())
    if isinstance(value, list):
        return all(map(plain_types_only, value))
    return type(value) in (str, int, float)


@settings(max_examples=30, deadline=None)
@given(seeds, roads, ratios)
def test_dict_round_trip(seed: int, n_roads: int, ratio: float) -> None:
    terrain = make(seed, n_roads, ratio)
    data = terrain.to_dict()
    assert plain_types_only(data)
    for decoded in (
        data,
        json.loads(json.dumps(data)),
        msgpack.unpackb(msgpack.packb(data)),
    ):
        again = Terrain.from_dict(decoded)
        assert again == terrain
        assert again.stats.seconds == terrain.stats.seconds
        a, b = again.geometry(), terrain.geometry()
        assert np.array_equal(a.rails, b.rails)
        assert np.array_equal(a.checkpoints, b.checkpoints)
        assert np.array_equal(a.scores, b.scores)
        assert (a.start, a.finish) == (b.start, b.finish)


def _delete(*path: object) -> Mutation:
    """A mutation that deletes ``data[path...]``."""

    def mutate(data: dict) -> dict:
        target = data
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]
        return data

    return mutate


@pytest.mark.parametrize(
    "mutate",
    [
        lambda d: [d],
        set_at(("format",), "something.else"),
        set_at(("version",), 99),
        _delete("tiles"),
        set_at(("tiles",), []),
        set_at(("tiles",), "N E"),
        set_at(("tiles", 0), "N"),
        set_at(("tiles", 0, "label"), "NS"),
        set_at(("tiles", 0, "label"), 3),
        _delete("tiles", 0, "cell"),
        set_at(("tiles", 0, "cell"), [0, 0, 0]),
        set_at(("tiles", 0, "cell"), [0.0, 0]),
        set_at(("tiles", 0, "cell"), [True, 0]),
        set_at(("tiles", 1, "cell"), [5, 5]),  # breaks the connection rule
        lambda d: set_at(("tiles", 1, "label"), REVERSE[d["tiles"][0]["label"][-1]])(d),
        set_at(("tile_size",), "60"),
        set_at(("tile_size",), -60.0),
        set_at(("road_width",), 60.0),
        _delete("road_width"),
        _delete("stats"),
        set_at(("stats",), None),
        set_at(("stats", "seed"), "0"),
        _delete("stats", "overlaps"),
        set_at(("stats", "distance"), None),
    ],
)
def test_from_dict_rejects_malformed_input(mutate: Mutation) -> None:
    data = generate_terrain(roads=5, candidates=50).to_dict()
    with pytest.raises(ValueError):
        Terrain.from_dict(mutate(copy.deepcopy(data)))


def _stats() -> SearchStats:
    return SearchStats(
        seed=0,
        straight_ratio=0.0,
        candidates=1,
        free_candidates=1,
        overlaps=0,
        distance=0.0,
        seconds=0.0,
    )


def test_terrain_rejects_overlapping_and_unshifted_roads() -> None:
    loop = ("WN", "NW", "WS", "SE", "EN")  # a 2 x 2 loop back onto the first cell
    cells = ((1, 0), (1, 1), (0, 1), (0, 0), (1, 0))
    with pytest.raises(ValueError, match="overlap"):
        Terrain(tuple(map(Tile, loop, cells)), 60.0, 12.0, _stats())
    with pytest.raises(ValueError, match=r"\(0, 0\)"):
        Terrain((Tile("E", (1, 0)),), 60.0, 12.0, _stats())


def test_hand_built_terrain_matches_the_rule() -> None:
    tiles = (Tile("E", (0, 0)), Tile("EN", (1, 0)), Tile("N", (1, 1)))
    terrain = Terrain(tiles, 60.0, 12.0, _stats())
    assert terrain.empty_cells == ((0, 1),)
    assert [t.kind for t in tiles] == ["straight", "turn", "straight"]
