"""The replay pages the live page shows in its frames, made by re-simulating stored
generations: the trainer records nothing for them, so a watched run's file is the same,
bit for bit, as an unwatched one. The run's networks sense with the run's rays in every
page; the baseline beside them with the paper's five.

A generation's page is today's replay viewer (:func:`gacar.viewer.render_viewer` of
:func:`gacar.runs.replay.viewer_data`) of :func:`gacar.runs.replay.replay_generation`,
checked against the run file. A comparison drives two generations' exported cars on one
road (a training terrain of the first) to its end, as ``gacar replay --road`` drives a
road file. A drive shows the run's exported network so far and the baseline ``gacar test``
drives beside it (:func:`gacar.road_drives.baseline`) on one of the run's validation roads
(those its trainer validates on), each to the end of the road, in one viewer page
(:func:`gacar.road_drives.drive_data`, as ``gacar test --html`` shows a test road).
Pages are made one at a time (a page costs a generation's simulation) and the last few
are kept.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from gacar.errors import GacarError
from gacar.networks import member
from gacar.road_drives import NETWORK, baseline, drive_data
from gacar.road_file import Road
from gacar.roads import time_limit, training_seed_range, validation_seeds
from gacar.rules import RoadRules, RuleSettings, road_track
from gacar.runs.load import Run
from gacar.runs.replay import drive_on_road, replay_generation, viewer_data
from gacar.terrain import Terrain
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


def drive_page(run: Run, road: int) -> str:
    """The viewer of the run's exported network so far (the best validated car of
    :meth:`~gacar.runs.load.Run.generation` ``"best"``, the one ``best_network.json``
    holds) and the baseline beside it (the hand-written driver, or on roads with rules
    the rule-following one) driving validation road ``road`` of the run to its end, at
    most the validation's time limit each; a road the run does not validate on, or a run
    with no generation yet, is a :class:`GacarError`."""
    seeds = validation_road_seeds(run)
    if not 0 <= road < len(seeds):
        have = f"0 to {len(seeds) - 1}" if seeds else "none: it trained with validation_terrains=0"
        raise GacarError(f"no validation road {road} in the run (it has {have})")
    best = run.generation("best")
    car = best.stats.best_car
    terrain = validation_terrain(run, seeds[road])
    rules = run.config.terrain.rules
    track = road_track(terrain, rules)
    drivers = baseline(track.rules is not None)
    limit = time_limit(rules)
    title = (
        f"gacar {run.config.mode} run: the exported {NETWORK} (generation "
        f"{best.stats.generation}, car {car}) and the {', '.join(drivers)} on validation road "
        f"{road} of {len(seeds)} (seed {seeds[road]}) to the end, at most {limit:g} s"
    )
    network = member(best.genomes, car)
    layers, rays = run.config.layers, run.config.rays
    return render_viewer(
        drive_data(terrain, track, limit, title, network, layers, drivers, POSE_EVERY, rays)
    )


def validation_road_seeds(run: Run) -> list[int]:
    """The seeds of the run's validation roads, as its trainer's validator draws them
    (:func:`gacar.roads.validation_seeds`, apart from every seed it may train on)."""
    config = run.config
    seed = config.terrain.seed
    return validation_seeds(seed, config.validation_terrains, training_seed_range(seed))


def validation_terrain(run: Run, seed: int) -> Terrain:
    """The validation road of ``seed``, generated from the run's terrain settings."""
    return run.config.terrain.terrain_of(seed)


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
