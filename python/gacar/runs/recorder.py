"""The run file of a training run, written as it trains: :class:`RunRecorder`, a trainer
callback that appends each generation's record, written only when the loader would
read it back (the loader's own checks of the header and of each record).
"""

from __future__ import annotations

import copy
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gacar.runs.codec import RunWriter, header_record
from gacar.runs.load import check_generations, read_header
from gacar.runs.schema import Generation, generation_record

if TYPE_CHECKING:
    from gacar.config import TrainConfig
    from gacar.terrain import Terrain
    from gacar.trainer import Trainer


class RunRecorder:
    """A trainer callback that appends each generation to the run file at ``path``; a new
    run writes the header first, a resumed one continues the file after its last complete
    record (or where ``writer``, the file's writer already holding its lock, is placed).
    The file stays locked against other writers until :meth:`close`.

    Nothing is written that the loader would refuse: the header goes through the loader's
    header check (:func:`~gacar.runs.load.read_header`), and each generation record, as
    its reader reads it back, through the loader's own check of generations
    (:func:`~gacar.runs.load.check_generations`) against the header's config and terrain
    and the lifetime schedule as it stood (the trainer's when the recorder is made, then
    followed record by record). A refused record is a
    :class:`~gacar.runs.codec.RunFileError` naming the file and the generation, and the
    file keeps every generation before it."""

    def __init__(
        self, trainer: Trainer, path: Path, resume: bool = False, writer: RunWriter | None = None
    ) -> None:
        self.path = Path(path)
        self._header: tuple[TrainConfig, Terrain] | None = None  # once it is read
        self._schedule = copy.copy(trainer.schedule)
        if writer is not None:
            self._writer = writer
            writer.checking(self._check)
        elif resume:
            self._writer = RunWriter(self.path, check=self._check)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            header = header_record(
                # Threads belong to the machine, not to the run: never stored.
                {**trainer.config.to_dict(), "threads": None},
                trainer.terrain.to_dict(),
                datetime.now(timezone.utc).isoformat(timespec="seconds"),
            )
            self._writer = RunWriter(self.path, header, check=self._check)

    def _check(self, index: int, record: dict[str, Any]) -> None:
        """The loader's checks of record ``index`` (0: the header) as it reads it."""
        where = str(self.path)
        if index == 0:
            self._header = read_header(record, where)
            return
        assert self._header is not None  # the writer gives the header first
        checked = check_generations([record], *self._header, where, self._schedule)
        self._schedule = checked[-1].schedule  # followed only when the record is written

    def __call__(self, trainer: Trainer, generation: Generation) -> None:
        self._writer.append(generation_record(generation))

    def close(self) -> None:
        """Closes the file."""
        self._writer.close()

    def discard(self) -> None:
        """Closes the file, removing it if it is a new run's that holds no generation (a
        run that failed before its first one leaves nothing behind)."""
        self._writer.discard()
