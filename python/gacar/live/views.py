"""The replay pages the live page shows in its frames, made by re-simulating stored
generations: the trainer records nothing for them, so a watched run's file is the same,
bit for bit, as an unwatched one.

A generation's page is today's replay viewer (:func:`gacar.viewer.render_viewer` of
:func:`gacar.runs.replay.viewer_data`) of :func:`gacar.runs.replay.replay_generation`,
checked against the run file. A comparison drives two generations' exported cars on one
road (a training terrain of the first) to its end, as ``gacar replay --road`` drives a
road file. Pages are made one at a time (a page costs a
generation's simulation) and the last few are kept.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from gacar.errors import GacarError
from gacar.road_file import Road
from gacar.rules import RoadRules, RuleSettings
from gacar.runs.load import Run
from gacar.runs.replay import drive_on_road, replay_generation, viewer_data
from gacar.viewer import render_viewer

#: Steps between recorded poses in the live pages (as ``gacar replay``'s default).
POSE_EVERY = 5
#: Replay pages kept (each is about 0.1 to 1 MB of HTML).
CACHED_PAGES = 8


def generation_page(run: Run, generation: int, terrain: int) -> str:
    """The replay viewer of ``generation`` on training terrain ``terrain`` of its panel;
    a generation or terrain the run does not have is a :class:`GacarError`."""
    stored = _generation(run, generation)
    _terrain(stored.terrain_seeds, terrain, generation)
    return render_viewer(viewer_data(replay_generation(run, generation, POSE_EVERY, terrain)))


def comparison_page(run: Run, first: int, second: int, terrain: int, side: str) -> str:
    """One side (``"a"``: ``first``, ``"b"``: ``second``) of the comparison of two
    generations' exported cars on one road, training terrain ``terrain`` of ``first``'s
    panel with the run's rules on it, each driven to the end of the road
    (:func:`gacar.runs.replay.drive_on_road`); the page holds that one car."""
    a, b = _generation(run, first), _generation(run, second)
    seed = _terrain(a.terrain_seeds, terrain, first)
    if side not in ("a", "b"):
        raise GacarError(f"side must be 'a' or 'b', got {side[:20]!r}")
    shown = first if side == "a" else second
    road = training_road(run, seed)
    name = f"generation {first}'s training terrain {terrain}"
    data = viewer_data(drive_on_road(run, shown, road, name, POSE_EVERY))
    data["cars"] = [data["cars"][(a if side == "a" else b).stats.best_car]]
    return render_viewer(data)


def training_road(run: Run, seed: int) -> Road:
    """The training terrain of ``seed`` as a road with the rules the run drove on it
    (none, those its rule settings draw, or a road file's own)."""
    terrain = run.training_terrain(seed)
    settings = run.config.terrain.rules
    if isinstance(settings, RuleSettings):
        rules = settings.draw(terrain)
    elif isinstance(settings, RoadRules):
        rules = settings
    else:
        rules = RoadRules.none(terrain)
    return Road(terrain, rules)


def _generation(run: Run, generation: int) -> Any:
    if not 0 <= generation < len(run.generations):
        last = len(run.generations) - 1
        have = f"0 to {last}" if last >= 0 else "none yet"
        raise GacarError(f"no generation {generation} in the run (it has {have})")
    return run.generations[generation]


def _terrain(seeds: tuple[int, ...], terrain: int, generation: int) -> int:
    if not 0 <= terrain < len(seeds):
        raise GacarError(
            f"generation {generation} drove {len(seeds)} training terrains: terrain must be "
            f"0 to {len(seeds) - 1}, got {terrain}"
        )
    return seeds[terrain]


class PageCache:
    """Pages made one at a time, the last :data:`CACHED_PAGES` kept: two frames asking
    for the same page make it once, and many asking at once never run more than one
    simulation beside the training."""

    def __init__(self, size: int = CACHED_PAGES) -> None:
        self._size = size
        self._pages: OrderedDict[tuple, str] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: tuple, make: Callable[[], str]) -> str:
        """The page of ``key``, made by ``make`` when it is not kept."""
        with self._lock:
            page = self._pages.get(key)
            if page is None:
                page = make()
                self._pages[key] = page
                if len(self._pages) > self._size:
                    self._pages.popitem(last=False)
            self._pages.move_to_end(key)
            return page
