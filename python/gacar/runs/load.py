"""Loading a saved run: ``load_run(path)`` reads a run file (or a run folder's) into a
:class:`Run`; a file cut short by a killed run loads every complete generation and warns
how many it recovered.

Loading is one validation pass over everything the file declares, before anything is
computed from it: every checksum, every size against the memory budget
(:mod:`gacar.runs.codec`), the header's config and terrain within the bounds the trainer
and the terrain generator themselves keep to, then each generation against the config
(:func:`gacar.runs.schema.stored_generations`), its lifetime and lifetime schedule state
replayed from the stats of the generations before it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from gacar.checks import is_finite, is_real, is_whole
from gacar.config import TrainConfig
from gacar.geometry import min_arc_segments
from gacar.lifetime import LifetimeSchedule
from gacar.network_file import check_genome_size
from gacar.roads import SEED_LIMIT, seed64
from gacar.rules import RoadRules
from gacar.runs.codec import RunFileError, scan, warn_if_truncated
from gacar.runs.schema import StoredGeneration, stored_generations
from gacar.simulator import MAX_THREADS as MAX_THREADS  # most a run file may name (none)
from gacar.terrain import DEFAULT_ROAD_WIDTH, DEFAULT_TILE_SIZE, Terrain

#: Chords per turn rail of the tracks a run drives (:meth:`Terrain.track`'s default).
ARC_SEGMENTS = 8
#: The run file of a run folder.
RUN_FILE = "run.msgpack"
#: What a header holds.
HEADER_KEYS = frozenset({"format", "version", "gacar_version", "config", "terrain", "created"})


@dataclass(frozen=True)
class Run:
    """A saved run: its header, config, terrain and stored generations; ``records`` are
    the generation records as read (checked, compressed arrays left packed) and ``end``
    the byte offset where the last complete one ends."""

    path: Path
    header: dict[str, Any]
    config: TrainConfig
    terrain: Terrain
    generations: list[StoredGeneration]
    records: list[dict[str, Any]] = field(default_factory=list, repr=False, compare=False)
    end: int = field(default=0, repr=False, compare=False)

    def generation(self, which: int | str) -> StoredGeneration:
        """Generation ``which`` (an index, or ``"best"``: the one the run exported its
        best network from, see :meth:`~gacar.generations.GenerationStats.rank`)."""
        if not self.generations:
            raise RunFileError(f"{self.path}: holds no complete generation")
        if which == "best":
            bar = self.config.driving_score_bar
            return max(self.generations, key=lambda g: g.stats.rank(bar))
        if not isinstance(which, int) or not 0 <= which < len(self.generations):
            raise RunFileError(
                f"{self.path}: generation must be 0 to {len(self.generations) - 1} or 'best', "
                f"got {which!r}"
            )
        return self.generations[which]

    def _repr_html_(self) -> str:
        """The run in a notebook: the viewer inline of its best generation on its first
        training terrain, re-simulated and checked (:func:`gacar.runs.replay.replay_generation`),
        the fittest cars' networks drawn."""
        from gacar.runs.replay import replay_generation

        return replay_generation(self, "best")._repr_html_()

    def training_terrain(self, seed: int) -> Terrain:
        """The training terrain of ``seed``: the header's own terrain for the first one,
        generated from the config's terrain settings for the others."""
        if seed == seed64(self.config.terrain.seed):
            return self.terrain
        return self.config.terrain.terrain_of(seed)


def run_file(path: str | Path) -> Path:
    """The run file ``path`` names: itself, or the ``run.msgpack`` of a run folder."""
    path = Path(path)
    return path / RUN_FILE if path.is_dir() else path


def load_run(path: str | Path) -> Run:
    """Reads a run file; a damaged, foreign or newer file raises :class:`RunFileError`."""
    path = run_file(path)
    where = str(path)
    result = scan(path, inflate=False)  # a path that is no regular file: refused, not opened
    config, terrain, generations = check_run(result.header, result.records, where)
    warn_if_truncated(result, where)
    return Run(path, result.header, config, terrain, generations, result.records, result.end)


def check_run(
    header: dict[str, Any], records: list[dict[str, Any]], where: str
) -> tuple[TrainConfig, Terrain, list[StoredGeneration]]:
    """The config, terrain and generations of a run's header and records (as
    :func:`~gacar.runs.codec.scan` reads them), all checked; anything that could not
    have been written by gacar raises :class:`RunFileError` naming ``where``."""
    config, terrain = read_header(header, where)
    schedule = config.lifetime.schedule()
    return config, terrain, check_generations(records, config, terrain, where, schedule)


def check_generations(
    records: list[dict[str, Any]],
    config: TrainConfig,
    terrain: Terrain,
    where: str,
    schedule: LifetimeSchedule,
) -> list[StoredGeneration]:
    """The generations of a run's records (as :func:`~gacar.runs.codec.scan` reads them)
    after the header that gave ``config`` and ``terrain``, checked as a loaded run's are,
    ``schedule`` the lifetime schedule as it stood before the first of them (the last
    generation's :attr:`~gacar.runs.records.StoredGeneration.schedule` is where it stands
    after them): the loader's check, and the writer's of each record before it is appended
    (:class:`gacar.runs.recorder.RunRecorder`)."""
    return stored_generations(records, config, where, schedule, terrain)


def read_header(header: dict[str, Any], where: str) -> tuple[TrainConfig, Terrain]:
    """The config and first training terrain of a run header, every value checked
    against what the trainer and the terrain generator could have written."""
    if set(header) != HEADER_KEYS:
        raise RunFileError(
            f"{where}: bad header (it holds {', '.join(sorted(map(str, header)))}, not "
            f"{', '.join(sorted(HEADER_KEYS))})"
        )
    for key in ("gacar_version", "created"):
        if not isinstance(header[key], str):
            raise RunFileError(f"{where}: bad header ({key} must be a string)")
    try:
        config = TrainConfig.from_dict(header["config"])
        if config.threads is not None and config.threads > MAX_THREADS:
            raise ValueError(f"threads must be 1 to {MAX_THREADS}, got {config.threads}")
        # A run's networks are what `gacar test RUN` drives and its best network file holds.
        check_genome_size(config.layers)
        config.terrain.check_generation()
        terrain = Terrain.from_dict(header["terrain"])
        _check_terrain(terrain, config)
    except (ValueError, TypeError, AttributeError, OverflowError, RecursionError) as exc:
        raise RunFileError(f"{where}: bad header ({exc})") from None
    return config, terrain


def _check_terrain(terrain: Terrain, config: TrainConfig) -> None:
    """The header's terrain must be drivable as a run drives it and its search stats
    plausible; a run that generates its terrains must hold the one its config gives."""
    least = min_arc_segments(terrain.tile_size, terrain.road_width)
    if least > ARC_SEGMENTS:
        raise ValueError(
            f"a road {terrain.road_width:g} m wide on {terrain.tile_size:g} m tiles needs "
            f"{least} chords per turn, runs drive {ARC_SEGMENTS}"
        )
    stats = terrain.stats
    counts = (stats.candidates, stats.free_candidates, stats.overlaps)
    if not (
        is_whole(stats.seed)
        and 0 <= stats.seed < SEED_LIMIT
        and all(is_whole(n) and n >= 0 for n in counts)
        and stats.candidates >= 1
        and stats.free_candidates <= stats.candidates
        and is_real(stats.straight_ratio)
        and 0 <= stats.straight_ratio <= 1
        and is_finite(stats.distance)
        and stats.distance >= 0
        and is_finite(stats.seconds)
        and stats.seconds >= 0
    ):
        raise ValueError(f"implausible terrain search stats {stats}")
    road = config.terrain
    if isinstance(road.rules, RoadRules):
        road.rules.check_road(terrain)  # a road's own rules fit its tiles
    if config.terrains == 1 and config.new_terrains_every == 0:
        return  # a run on one road may drive a terrain of its own
    generated = (seed64(road.seed), road.roads, road.straight_ratio, road.candidates,
                 DEFAULT_TILE_SIZE, DEFAULT_ROAD_WIDTH)  # fmt: skip
    found = (stats.seed, len(terrain.tiles), stats.straight_ratio, stats.candidates,
             terrain.tile_size, terrain.road_width)  # fmt: skip
    if found != generated or stats.overlaps != 0 or stats.free_candidates < 1:
        raise ValueError(
            "the first training terrain is not one its config's terrain settings generate "
            f"(seed, roads, straight share, candidates, tile size, road width {found}, not "
            f"{generated})"
        )
    # The same search again (cached): its tiles and stats, all but its wall time.
    expected = road.terrain_of(generated[0])
    if terrain.tiles != expected.tiles or replace(stats, seconds=0.0) != replace(
        expected.stats, seconds=0.0
    ):
        raise ValueError(
            "the first training terrain is not the one its seed generates (its tiles or "
            "search stats differ)"
        )
