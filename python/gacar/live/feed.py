"""Following a run file as it grows: :class:`RunFeed` reads what another process (or a
thread of this one) is writing, never taking the writer's lock and never writing.

Each :meth:`RunFeed.poll` looks at the file's size and modification time; when they
changed it reads the frames after the last complete one it read, as
:func:`gacar.runs.codec.scan` reads a file (every checksum, every declared size; a cut
last frame being the record the writer is still writing, left for the next poll), and
checks them with the loader's own check (:func:`gacar.runs.load.check_generations`) and
the lifetime schedule followed from the last one: following a run of N generations reads
and checks each generation once, never the whole file again (a scan of a 400-generation
default run takes about half a second). A file that is another one now (another inode,
shorter, another header) is read whole again; so is one that a frame fails in, so that
its error names the record as the loader would. What it
gives is a :class:`~gacar.runs.load.Run` as :func:`~gacar.runs.load.load_run` would
load it at that moment, and the rows the live page draws.
"""

from __future__ import annotations

import math
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gacar.config import TrainConfig
from gacar.errors import RunFileError
from gacar.inputs import open_input
from gacar.lifetime import LifetimeSchedule
from gacar.networks import size_row
from gacar.runs.arrays import ArrayBudget
from gacar.runs.folder import is_complete
from gacar.runs.frames import FRAME_BYTES, MAGIC, check_place, iter_frames, scan, unpack_record
from gacar.runs.load import RUN_FILE, Run, check_generations, read_header, run_file
from gacar.runs.schema import StoredGeneration
from gacar.terrain import Terrain

#: Generations whose wall time gives the estimate of the time left.
ETA_WINDOW = 10


@dataclass(frozen=True)
class Snapshot:
    """What a feed knew at one poll: the run so far (None before its header could be
    read), the page's rows, whether the run has ended, and the error that stopped the
    reading (a damaged file), if any. ``version`` grows by one at every change."""

    version: int
    run: Run | None
    rows: tuple[dict[str, Any], ...]
    finished: bool
    error: str | None


class RunFeed:
    """The run file ``path`` (a run folder or its ``run.msgpack``) read as it grows.

    :meth:`poll` is called by one thread (the server's poller); :attr:`snapshot` may be
    read from any thread. A file that is not a run file, or a damaged one, raises
    :class:`RunFileError` at the first :meth:`poll` (:meth:`open` says so before a
    server starts) and is an ``error`` of the snapshot afterwards."""

    def __init__(self, path: str | Path) -> None:
        self.path = run_file(path)
        self._where = str(self.path)
        self._header: dict[str, Any] | None = None
        self._schedule: LifetimeSchedule | None = None
        self._generations: list[StoredGeneration] = []
        self._rows: list[dict[str, Any]] = []
        self._config: TrainConfig | None = None
        self._terrain: Terrain | None = None
        self._records: list[dict[str, Any]] = []
        self._end = 0  # where the last complete record read ends
        self._start = b""  # the file's signature and header frame head, as read
        self._budget = ArrayBudget()
        self._stamp: tuple[int, int, int] | None = None
        self._lock = threading.Lock()
        self._snapshot = Snapshot(0, None, (), False, None)

    @classmethod
    def open(cls, path: str | Path) -> RunFeed:
        """A feed of ``path`` that has read it once: a missing, foreign or damaged run
        file is a :class:`RunFileError` here."""
        feed = cls(path)
        feed.poll(strict=True)
        return feed

    @property
    def snapshot(self) -> Snapshot:
        """The latest snapshot."""
        with self._lock:
            return self._snapshot

    def poll(self, strict: bool = False) -> bool:
        """Reads what the file gained since the last poll; returns whether the snapshot
        changed. An unreadable file is an error of the snapshot (``strict``: raised)."""
        try:
            changed = self._read()
        except (RunFileError, OSError) as exc:
            if strict:
                raise
            message = str(exc)
            if message == self.snapshot.error:
                return False
            self._reset()
            self._publish(error=message)
            return True
        finished = bool(self._generations) and self._finished()
        if changed or finished != self.snapshot.finished or self.snapshot.error:
            self._publish(finished=finished)
            return True
        return False

    def _read(self) -> bool:
        """Reads the file when its size or time changed: from its start when it is new
        (or another file now), else its frames after the last complete one; whether
        generations were added (or the file was read from its start again)."""
        try:
            stat = os.stat(self.path)
        except (FileNotFoundError, NotADirectoryError):
            raise RunFileError(
                f"{self._where}: no such run file (a run folder or its {RUN_FILE})"
            ) from None
        stamp = (stat.st_ino, stat.st_size, stat.st_mtime_ns)
        if stamp == self._stamp:
            return False
        known = self._header is not None and self._stamp is not None
        if known and stat.st_ino == self._stamp[0] and stat.st_size >= self._end:
            try:
                reset, new = self._continued()
            except RunFileError:
                reset, new = self._scanned()  # the damage, named as the loader names it
        else:
            reset, new = self._scanned()
        self._stamp = stamp
        if new:
            assert self._schedule is not None and self._config is not None
            added = check_generations(new, self._config, self._terrain, self._where, self._schedule)
            self._schedule = added[-1].schedule  # followed only when every record passes
            self._generations += added
            self._rows += [generation_row(g) for g in added]
            self._records += new
        return reset or bool(new)

    def _scanned(self) -> tuple[bool, list[dict[str, Any]]]:
        """The whole file read (:func:`~gacar.runs.codec.scan`): whether it is another
        run than the one read so far, and the generation records not read yet."""
        result = scan(self.path, inflate=False)
        reset = result.header != self._header or len(result.records) < len(self._generations)
        if reset:  # a new file in its place, or one cut back: read from its start
            self._reset()
            config, terrain = read_header(result.header, self._where)
            self._header = result.header
            self._schedule = config.lifetime.schedule()
            self._config, self._terrain = config, terrain
        with open_input(self.path, "run file", RunFileError) as file:
            self._start = file.read(len(MAGIC) + FRAME_BYTES)
        self._end = result.end
        self._budget = ArrayBudget()  # the records' arrays past these count from here
        return reset, result.records[len(self._generations) :]

    def _continued(self) -> tuple[bool, list[dict[str, Any]]]:
        """The complete records after the last one read, each frame's checksum checked and
        its arrays counted as :func:`~gacar.runs.codec.scan` does (a cut last frame is
        the one being written: left for the next poll); the file's start must be the one
        read before (else it is read whole again)."""
        with open_input(self.path, "run file", RunFileError) as file:
            if file.read(len(MAGIC) + FRAME_BYTES) != self._start:
                return self._scanned()
            size = os.fstat(file.fileno()).st_size
            file.seek(self._end)
            first = 1 + len(self._records)  # the record index of the next one (header: 0)
            new = []
            for k, payload, end in iter_frames(file, size, self._where):
                if payload is None:
                    break
                record = unpack_record(payload, self._budget, self._where, first + k)
                check_place(record, first + k, self._where)
                new.append(record)
                self._end = end
        return False, new

    def _reset(self) -> None:
        self._stamp, self._header, self._schedule = None, None, None
        self._generations, self._rows, self._records = [], [], []

    def _finished(self) -> bool:
        """Whether the run has ended: all its generations are in, or the folder holds
        the summary of as many generations as the file (a run stopped early writes it
        on its way out)."""
        count = len(self._generations)
        return count >= self._config.generations or is_complete(self.path.parent, count)

    def _publish(self, finished: bool = False, error: str | None = None) -> None:
        run = None
        if self._header is not None:
            run = Run(
                self.path,
                self._header,
                self._config,
                self._terrain,
                list(self._generations),
                self._records,
                self._end,
            )
        with self._lock:
            version = self._snapshot.version + 1
            self._snapshot = Snapshot(version, run, tuple(self._rows), finished, error)


def generation_row(generation: StoredGeneration) -> dict[str, Any]:
    """What the live page draws of one generation, in plain JSON types (None for NaN):
    its fitness, lifetime, training finish time, the validation score of the car it
    would export, its wall time, panel size, and for NEAT the network sizes
    (:func:`gacar.networks.size_row`)."""
    s = generation.stats
    v = s.validation
    nodes, links, mean_nodes, mean_links = size_row(generation.genomes, s.best_car)
    row = {
        "generation": s.generation,
        "max_fitness": s.max_fitness,
        "mean_fitness": s.mean_fitness,
        "lifetime": s.lifetime,
        "min_finish_time": s.min_finish_time,
        "finished": s.finished,
        "crashed": s.crashed,
        "best_car": s.best_car,
        "cars": len(generation.fitness),
        "terrains": len(generation.terrain_seeds),
        "seconds": s.seconds,
        "validation_completed": None if v is None else v.completed,
        "validation_finish_time": None if v is None else v.finish_time,
        "validation_fitness": None if v is None else v.fitness,
        "best_nodes": nodes,
        "best_links": links,
        "mean_nodes": mean_nodes,
        "mean_links": mean_links,
    }
    return {k: _plain(value) for k, value in row.items()}


def _plain(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def run_state(snapshot: Snapshot) -> dict[str, Any]:
    """The state line of the page: generations done of how many, the time left, the
    generation exported so far (:meth:`~gacar.runs.load.Run.generation` ``"best"``) and
    its validation score, whether the run ended, and the reading error if any."""
    run = snapshot.run
    state: dict[str, Any] = {
        "version": snapshot.version,
        "finished": snapshot.finished,
        "error": snapshot.error,
        "done": len(snapshot.rows),
    }
    if run is None:
        return state
    config = run.config
    state.update(
        title=f"gacar {config.strategy} run, {config.mode} mode",
        path=str(run.path),
        total=config.generations,
        population=config.ga.population,
        validation_terrains=config.validation_terrains,
        neat=config.strategy == "neat",
    )
    rows = snapshot.rows
    left = max(config.generations - len(rows), 0)
    recent = [r["seconds"] for r in rows[-ETA_WINDOW:]]
    state["eta_seconds"] = (
        None if snapshot.finished or not recent else left * sum(recent) / len(recent)
    )
    if run.generations:
        best = run.generation("best").stats
        state["exported"] = {
            "generation": best.generation,
            "car": best.best_car,
            "fitness": best.max_fitness if best.validation is None else best.validation.fitness,
            "validation": None if best.validation is None else best.validation.to_dict(),
        }
    return state
