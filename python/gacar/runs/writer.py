"""Writing a run file: :class:`RunWriter` appends framed records (:mod:`gacar.runs.frames`)
and flushes each one, so that a killed run keeps every finished generation, and holds an
advisory lock (``fcntl.flock``) on its file for as long as it writes (readers never
lock); a checking writer writes nothing its reader would refuse. Every path continued
must be a regular file (:mod:`gacar.inputs`): a FIFO, a device or a folder is refused at
once, never waited on.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from gacar.errors import RunExistsError, RunFileError, RunLockedError
from gacar.inputs import open_input
from gacar.runs.arrays import MAX_RECORD_BYTES, ArrayBudget
from gacar.runs.frames import (
    MAGIC,
    check_header,
    check_place,
    frame,
    frames_end,
    is_leftover,
    pack,
    record_name,
    scan_stream,
    unpack_record,
)

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: runs are written without a lock
    fcntl = None  # type: ignore[assignment]

#: What a checking :class:`RunWriter` gives each record to before writing it: its index
#: (0 the header, then 1 + its generation) and the record as its reader reads it back.
RecordCheck = Callable[[int, Any], None]


class RunWriter:
    """Appends records to a run file, flushing each one so that a killed run keeps it,
    and holding the file's lock until :meth:`close`: a second writer is refused with
    :class:`RunLockedError`.

    A checking writer (``check``, or :meth:`checking`) writes nothing its reader would
    refuse: each record is packed, read back as :func:`scan` reads it (the same text,
    count and array limits, the file's array budget counted over every record, the
    header's format, the generation's place in the file) and given to ``check``, which
    raises :class:`RunFileError` for a record the loader would refuse; a refused record
    is one error line naming the file and the record, and nothing is written. A writer
    without a check writes whatever it is given (the tests write hostile files so)."""

    def __init__(
        self,
        path: str | Path,
        header: dict[str, Any] | None = None,
        check: RecordCheck | None = None,
    ) -> None:
        """Starts a new file with ``header`` (a file already there is a
        :class:`RunExistsError`, unless it is what a start that failed before its header
        was complete left), or (``header=None``) continues an existing one after its last
        complete record, dropping a torn tail."""
        self.path = Path(path)
        #: Generation records this writer appended.
        self.appended = 0
        #: The header as its reader reads it back (a checking writer's; else None).
        self.header: dict[str, Any] | None = None
        self._new = header is not None
        self._check: RecordCheck | None = None
        self._budget = ArrayBudget()
        self._records = 0  # records in the file (the header counts): the next one's index
        if header is None:
            self._file = _open_locked(self.path)
            try:
                self.continue_at(frames_end(self._file, str(self.path)))
                if check is not None:
                    self.checking(check)
            except BaseException:
                self._file.close()
                raise
        else:
            # Packed (and checked) before the file is made, so that a header that cannot
            # be stored leaves no file behind.
            self._check = check
            first = self._framed(header)
            self._file = _create_locked(self.path, MAGIC + first)
            self._records = 1

    @classmethod
    def locking(cls, path: str | Path) -> RunWriter:
        """The writer of an existing run file, holding its lock but not yet placed:
        read the file, then :meth:`continue_at` the end of its last complete record."""
        writer = cls.__new__(cls)
        writer.path = Path(path)
        writer.appended = 0
        writer.header = None
        writer._new = False
        writer._check = None
        writer._budget = ArrayBudget()
        writer._records = 0
        writer._file = _open_locked(writer.path)
        return writer

    def continue_at(self, end: int) -> None:
        """Drops everything from byte ``end`` on (a torn last record) and appends there."""
        self._file.truncate(end)
        self._file.seek(end)

    def checking(self, check: RecordCheck) -> None:
        """Checks every record appended from now on (see the class): the file, up to
        where the writer is placed (the end of its last complete record), is scanned
        first as :func:`scan` reads it, for its array sizes and its count, and its header
        is given to ``check`` (a check learns the run's config from it)."""
        end = self._file.tell()
        budget = ArrayBudget()
        self._file.seek(0)
        try:
            scanned = scan_stream(self._file, str(self.path), budget, end)
        finally:
            self._file.seek(end)
        check(0, scanned.header)
        self.header, self._check, self._budget = scanned.header, check, budget
        self._records = 1 + len(scanned.records)

    def append(self, record: dict[str, Any]) -> None:
        """Writes one record and flushes it to the operating system."""
        self._file.write(self._framed(record))
        self._file.flush()
        self._records += 1
        self.appended += 1

    def _framed(self, record: dict[str, Any]) -> bytes:
        """The record's frame, read back and checked first when the writer checks."""
        payload = pack(record)
        framed = _framed(payload, self.path)
        if self._check is not None:
            self._read_back(payload, self._check)
        return framed

    def _read_back(self, payload: bytes, check: RecordCheck) -> None:
        """Reads ``payload`` back as the next record, as :func:`scan` and then the loader
        would, counting its arrays into the file's budget only when it passes."""
        where, index = str(self.path), self._records
        left = self._budget.file_left
        try:
            record = unpack_record(payload, self._budget, where, index)
            if index == 0:
                check_header(record, where)
                self.header = record
            else:
                check_place(record, index, where)
            check(index, record)
        except RunFileError as exc:
            self._budget.file_left = left
            kept = {0: "", 1: "", 2: "; the generation before it is kept"}.get(
                index, f"; the {index - 1} generations before it are kept"
            )
            raise RunFileError(
                f"{where}: {record_name(index)} is not written, its reader would refuse it "
                f"({str(exc).removeprefix(f'{where}: ')}){kept}"
            ) from None

    def discard(self) -> None:
        """Removes a new file that holds no generation yet (a run that failed before
        its first one), then closes it; otherwise just closes."""
        if self._new and self.appended == 0 and not self._file.closed:
            self.path.unlink(missing_ok=True)
        self.close()

    def close(self) -> None:
        """Closes the file, releasing its lock (again: nothing)."""
        self._file.close()

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _framed(payload: bytes, path: Path) -> bytes:
    if len(payload) > MAX_RECORD_BYTES:
        raise RunFileError(
            f"{path}: a record of {len(payload)} bytes is larger than a run file holds "
            f"({MAX_RECORD_BYTES})"
        )
    return frame(payload)


def _lock(file: IO[bytes], path: Path) -> None:
    """Takes the file's advisory lock without waiting; a filesystem without locks is
    written without one."""
    if fcntl is None:  # pragma: no cover
        return
    try:
        fcntl.flock(file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise RunLockedError(
            f"{path} is being written by another gacar (it holds the file's lock); a run "
            "file takes one writer at a time"
        ) from None
    except OSError:  # pragma: no cover - no lock support (some network filesystems)
        return


def _open_locked(path: Path) -> IO[bytes]:
    file = open_input(path, "run file", RunFileError, writable=True)
    try:
        _lock(file, path)
    except BaseException:
        file.close()
        raise
    return file


def _create_locked(path: Path, first: bytes) -> IO[bytes]:
    """A new run file holding ``first``, locked; a leftover of a start that failed before
    its header was complete (nothing, or a header cut short) is taken over."""
    try:
        file = os.fdopen(os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o666), "r+b")
    except FileExistsError:  # a regular file only: a FIFO there would block its reading
        file = open_input(path, "run file", RunFileError, writable=True)
    try:
        _lock(file, path)
    except BaseException:
        file.close()  # never unlinked: the file is another writer's now
        raise
    try:
        if not is_leftover(file):
            raise RunExistsError(f"{path} already holds a run")
        file.truncate(0)
        file.write(first)
        file.flush()
    except RunExistsError:
        file.close()
        raise
    except BaseException:
        path.unlink(missing_ok=True)
        file.close()
        raise
    return file


def holds_run(path: str | Path) -> bool:
    """Whether ``path`` is a file that a new run may not replace: anything but nothing,
    or what a start that failed before its header was complete left. Anything there but
    a regular file (a FIFO, a device, a folder) is a :class:`RunFileError`, never opened."""
    if not os.path.exists(path):
        return False
    with open_input(path, "run file", RunFileError) as file:
        return not is_leftover(file)
