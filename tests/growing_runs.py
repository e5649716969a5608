"""A run that trains in a background thread one generation at a time, on demand, so that
the live page's tests see a run file grow while they look at it."""

from __future__ import annotations

import threading
from pathlib import Path

from gacar.config import TrainConfig
from gacar.runs.folder import RunRecorder, write_run
from gacar.trainer import Trainer


class GrowingRun:
    """Trains ``config`` into the run folder ``folder`` in a thread: the header at once,
    then one generation each :meth:`step` (and the summary with the last, as ``gacar
    train`` writes it on its way out)."""

    def __init__(self, config: TrainConfig, folder: Path) -> None:
        self.folder = folder
        self.trainer = Trainer(config)
        self.recorder = RunRecorder(self.trainer, folder / "run.msgpack")
        self._go = threading.Semaphore(0)
        self._written = threading.Semaphore(0)
        self._thread = threading.Thread(target=self._train, daemon=True)
        self._thread.start()

    def _gate(self, trainer: Trainer, generation: object) -> None:
        self._written.release()
        if not trainer.done:
            self._go.acquire()

    def _train(self) -> None:
        try:
            self._go.acquire()
            self.trainer.run([self.recorder, self._gate])
        finally:
            self.recorder.close()
            write_run(self.trainer, self.folder, 0.0)
            self._written.release()

    def step(self, generations: int = 1) -> None:
        """Lets ``generations`` more generations train, and waits until they are written."""
        for _ in range(generations):
            self._go.release()
            assert self._written.acquire(timeout=60)

    def finish(self) -> None:
        """Trains the rest and waits for the summary."""
        while not self.trainer.done:
            self.step()
        self._thread.join(timeout=60)
        assert not self._thread.is_alive()
