"""Run files' bytes: an 8-byte signature, then one checksummed frame per record (the
header, then one per generation), each appended and flushed as its generation ends, so
that a killed run keeps every finished generation.

A frame is a 12-byte frame header, ``length``, ``crc`` and ``check`` (unsigned 32-bit,
little-endian), then ``length`` bytes of MessagePack: ``crc`` is the CRC-32 (zlib's, the
IEEE 802.3 polynomial) of those bytes and ``check`` the CRC-32 of the 8 bytes before it,
so that a damaged length is told from a file cut short. Any damage to a frame is an error
naming its record; only the last frame may be incomplete (a run killed mid-write).

Arrays are MessagePack extension objects holding their dtype, shape and raw little-endian
bytes (int8 arrays delta-coded and zlib-compressed, kept compressed until they are used);
only plain numeric dtypes are accepted back, every declared size is checked against a
memory budget before any memory is given to it, compressed arrays are inflated a bounded
piece at a time and never past their declared size, and nothing in a file is ever
executed. The writer holds an advisory lock (``fcntl.flock``) on its file for as long as
it writes; readers never lock. Every path read or continued must be a regular file
(:mod:`gacar.inputs`): a FIFO, a device or a folder is refused at once, never waited
on. What the records hold: the README and :mod:`gacar.runs.schema`.
"""

from __future__ import annotations

import math
import os
import struct
import warnings
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import msgpack
import numpy as np

from gacar._core import __version__
from gacar.documents import check_format
from gacar.errors import (
    RunExistsError,
    RunFileError,
    RunFileWarning,
    RunLockedError,
)
from gacar.inputs import open_input

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: runs are written without a lock
    fcntl = None  # type: ignore[assignment]

FORMAT = "gacar-run"
VERSION = 3
#: Version 1 (gacar 0.1) stored one terrain's measurements per generation; version 2
#: (gacar 0.2) came from a core whose networks and sensors rounded differently, so its
#: runs do not replay here: both refused.
OLDEST_VERSION = 3
#: What a refused older run file (or JSON run file) is told.
TOO_OLD = (
    "was written by gacar 0.2 or older, whose core drove the cars with other arithmetic "
    f"(its runs would not replay here); this gacar reads version {VERSION}: train the run "
    "again, or read it with the gacar that wrote it"
)
#: First bytes of every run file (0x89 and CR LF catch 7-bit and text-mode copies).
MAGIC = b"\x89GACAR\r\n"
#: A frame header: payload length, CRC-32 of the payload, CRC-32 of the 8 bytes before.
_FRAME = struct.Struct("<III")
FRAME_BYTES = _FRAME.size
ARRAY_EXT = 1
#: Extension type of int8 arrays: delta-coded along the first axis, then zlib-compressed.
CODES_EXT = 2
#: dtypes an array in a run file may have.
DTYPES = frozenset({"<f4", "<f8", "<i8", "<i4", "|i1", "|u1", "|b1"})
_ITEMSIZE = {name: np.dtype(name).itemsize for name in DTYPES}
#: Most dimensions an array may have.
MAX_NDIM = 8
#: Largest record accepted, both as MessagePack bytes and as the arrays it decodes to (a
#: generation of 75 cars is about 20 kB, about 100 kB with recorded outputs, which
#: decode to about 0.5 MB): larger declared sizes are refused before any memory is given
#: to them.
MAX_RECORD_BYTES = 256 * 1024 * 1024
#: Most array bytes one file may declare, all records together: sixteen times a
#: 600-generation run with every output recorded (about 170 MB decoded), so that a small
#: file of highly compressed arrays is refused before it is inflated.
MAX_FILE_ARRAY_BYTES = 4 * 1024**3
#: Longest string and largest list or map accepted in a record.
MAX_TEXT = 1024 * 1024
MAX_ITEMS = 1_000_000
#: Bytes inflated at a time.
_INFLATE_CHUNK = 1 << 20


@dataclass(frozen=True, eq=False)
class PackedCodes:
    """An int8 array as a run file holds it, delta-coded and zlib-compressed, with its
    declared shape; :meth:`inflate` gives the array (checked to expand to exactly its
    shape), and writing it again gives the same bytes."""

    shape: tuple[int, ...]
    data: bytes
    #: The MessagePack extension's bytes, as read.
    payload: bytes

    @property
    def nbytes(self) -> int:
        """Bytes the inflated array takes."""
        return math.prod(self.shape)

    def inflate(self) -> np.ndarray:
        """The int8 array; a stream that does not expand to its shape raises
        :class:`RunFileError`."""
        flat = _inflate(self.data, self.nbytes)
        codes = flat.reshape(self.shape)
        if len(codes) > 1:
            np.cumsum(codes, axis=0, dtype=np.uint8, out=codes)  # in place: no copy
        return codes.view(np.int8)


def encode_array(array: np.ndarray) -> msgpack.ExtType:
    """An array as a MessagePack extension: (dtype, shape, bytes), little-endian. int8
    arrays (the recorded commands, which change little from step to step) are stored as
    the zlib-compressed differences between consecutive rows."""
    array = np.asarray(array)
    dtype = array.dtype.newbyteorder("<") if array.dtype.byteorder == ">" else array.dtype
    if dtype.str not in DTYPES:
        raise ValueError(f"cannot store arrays of dtype {array.dtype} in a run file")
    data = np.ascontiguousarray(array, dtype=dtype)
    if dtype.str == "|i1":
        steps = data.view(np.uint8).copy()
        if len(steps) > 1:
            steps[1:] -= data.view(np.uint8)[:-1]  # wraps modulo 256, undone by cumsum
        payload = msgpack.packb([dtype.str, list(data.shape), zlib.compress(steps.tobytes())])
        return msgpack.ExtType(CODES_EXT, payload)
    payload = msgpack.packb([dtype.str, list(data.shape), data.tobytes()])
    return msgpack.ExtType(ARRAY_EXT, payload)


def decode_array(code: int, payload: bytes, limit: int = MAX_RECORD_BYTES) -> np.ndarray:
    """The array an :func:`encode_array` extension holds, at most ``limit`` bytes;
    anything else is refused."""
    value = _decode_ext(code, payload, limit)
    return value.inflate() if isinstance(value, PackedCodes) else value


def _decode_ext(code: int, payload: bytes, limit: int) -> np.ndarray | PackedCodes:
    """An extension's array (compressed ones left packed), its declared size checked
    against ``limit`` before anything is allocated."""
    if code not in (ARRAY_EXT, CODES_EXT):
        raise RunFileError(f"unknown MessagePack extension type {code}")
    try:
        dtype, shape, raw = msgpack.unpackb(payload, max_array_len=MAX_NDIM + 3)
    except (ValueError, TypeError, msgpack.UnpackException) as exc:
        raise RunFileError(f"damaged array ({exc})") from None
    if dtype not in DTYPES or not isinstance(raw, bytes) or not isinstance(shape, list):
        raise RunFileError(f"array of unsupported dtype {dtype!r}")
    if len(shape) > MAX_NDIM or not all(type(n) is int and n >= 0 for n in shape):
        raise RunFileError(f"array with a bad shape {shape!r}")
    expected = math.prod(shape) * _ITEMSIZE[dtype]
    if expected > limit:
        raise RunFileError(f"array of shape {shape} exceeds the {limit} bytes left to load")
    if code == CODES_EXT:
        if dtype != "|i1":
            raise RunFileError(f"compressed array of dtype {dtype} and shape {shape} refused")
        return PackedCodes(tuple(shape), raw, payload)
    if expected != len(raw):
        raise RunFileError(f"array of shape {shape} and dtype {dtype} holds {len(raw)} bytes")
    return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()


def _inflate(data: bytes, size: int) -> np.ndarray:
    """zlib data that must expand to exactly ``size`` bytes, inflated into one array a
    bounded piece at a time (and never let expand further, whatever it claims)."""
    out = np.empty(size, np.uint8)
    inflater = zlib.decompressobj()
    done, pending = 0, data
    try:
        while not inflater.eof:
            piece = inflater.decompress(pending, min(_INFLATE_CHUNK, size - done + 1))
            if len(piece) > size - done:
                raise RunFileError(f"compressed array does not expand to its {size} bytes")
            out[done : done + len(piece)] = np.frombuffer(piece, np.uint8)
            done += len(piece)
            if not piece and len(inflater.unconsumed_tail) == len(pending):
                break  # no progress: the stream is cut short
            pending = inflater.unconsumed_tail
    except zlib.error as exc:
        raise RunFileError(f"damaged compressed array ({exc})") from None
    if done != size or not inflater.eof or inflater.unused_data or inflater.unconsumed_tail:
        raise RunFileError(f"compressed array does not expand to its {size} bytes")
    return out


def _default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return encode_array(value)
    if isinstance(value, PackedCodes):
        return msgpack.ExtType(CODES_EXT, value.payload)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, int):  # MessagePack's integers stop at 64 bits
        raise _TooBig
    raise TypeError(f"cannot store {type(value).__name__} in a run file")


class _TooBig(ValueError):
    pass


def pack(record: dict[str, Any]) -> bytes:
    """One record as MessagePack bytes (the payload of its frame); a whole number that
    does not fit in 64 bits is a ValueError naming where it is."""
    try:
        return msgpack.packb(record, default=_default, use_bin_type=True)
    except _TooBig:
        raise ValueError(
            f"a run file holds whole numbers from -2**63 to 2**64 - 1: {_big_int(record)} "
            "is not one"
        ) from None


def _big_int(value: Any, path: str = "") -> str | None:
    """Where in ``value`` the first integer too large for MessagePack is."""
    if isinstance(value, dict):
        found = (_big_int(v, f"{path}.{k}" if path else str(k)) for k, v in value.items())
        return next((f for f in found if f), None)
    if isinstance(value, list | tuple):
        found = (_big_int(v, f"{path}[{i}]") for i, v in enumerate(value))
        return next((f for f in found if f), None)
    if isinstance(value, int) and not -(2**63) <= value < 2**64:
        return path or "the record"
    return None


def frame(payload: bytes) -> bytes:
    """A record's frame: the frame header, then the record's MessagePack bytes."""
    head = struct.pack("<II", len(payload), zlib.crc32(payload))
    return head + struct.pack("<I", zlib.crc32(head)) + payload


def header_record(config: dict[str, Any], terrain: dict[str, Any], created: str) -> dict:
    """The first record of a run file."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "gacar_version": __version__,
        "config": config,
        "terrain": terrain,
        "created": created,
    }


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
        self._budget = _ArrayBudget()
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
        writer._budget = _ArrayBudget()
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
        budget = _ArrayBudget()
        self._file.seek(0)
        try:
            scanned = _scan_stream(self._file, str(self.path), budget, end)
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
            record = _unpack(payload, self._budget, where, index)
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
                f"{where}: {_what(index)} is not written, its reader would refuse it "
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
        if not _is_leftover(file):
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
        return not _is_leftover(file)


def _is_leftover(file: IO[bytes]) -> bool:
    """Whether the file holds no complete header: empty, or cut inside its signature or
    its header's frame."""
    size = os.fstat(file.fileno()).st_size
    file.seek(0)
    start = file.read(len(MAGIC) + FRAME_BYTES)
    if size < len(MAGIC):
        return MAGIC.startswith(start)
    if not start.startswith(MAGIC):
        return False
    if size < len(MAGIC) + FRAME_BYTES:
        return True
    length, _, check = _FRAME.unpack(start[len(MAGIC) :])
    if zlib.crc32(start[len(MAGIC) : len(MAGIC) + 8]) != check:
        return False
    return len(MAGIC) + FRAME_BYTES + length > size


@dataclass
class Scan:
    """The records of a run file read so far: the header, the generation records, the
    byte offset where the last complete record ends, and whether the file was cut."""

    header: dict[str, Any]
    records: list[dict[str, Any]] = field(default_factory=list)
    end: int = 0
    truncated: bool = False


def scan(path: str | Path, *, inflate: bool = True) -> Scan:
    """Reads every complete record of a run file, checking every checksum and every
    declared size (``load_run`` checks what the records hold); compressed arrays are
    inflated, or with ``inflate=False`` left as :class:`PackedCodes`."""
    path = Path(path)
    with open_input(path, "run file", RunFileError) as f:
        result = _scan_stream(f, str(path))
    if inflate:
        result.records = [inflated(record, str(path)) for record in result.records]
    return result


def inflated(value: Any, where: str) -> Any:
    """``value`` (a record, or anything in one) with every :class:`PackedCodes` in it
    inflated, in new dicts and lists where it holds any (``value`` is left as it is)."""
    if isinstance(value, PackedCodes):
        try:
            return value.inflate()
        except RunFileError as exc:
            raise RunFileError(f"{where}: {exc}") from None
    if isinstance(value, dict):
        return {key: inflated(item, where) for key, item in value.items()}
    if isinstance(value, list):
        return [inflated(item, where) for item in value]
    return value


def frames_end(file: IO[bytes], where: str) -> int:
    """The byte offset where the last complete record of an open run file ends, every
    frame's checksum checked but no record decoded."""
    size = os.fstat(file.fileno()).st_size
    file.seek(0)
    _check_magic(file.read(len(MAGIC)), file, where)
    end = len(MAGIC)
    for index, payload, _ in _frames(file, size, where):
        if payload is None:
            if index == 0:
                raise RunFileError(f"{where}: empty or cut before its header, not a gacar run file")
            break
        end += FRAME_BYTES + len(payload)
    return end


def _what(index: int) -> str:
    return "the header" if index == 0 else f"generation {index - 1}"


def _frames(file: IO[bytes], size: int, where: str) -> Iterator[tuple[int, bytes | None, int]]:
    """Yields (record index, checked payload, end offset) for each frame after the
    signature, then (index, None, offset) once if the last frame is cut short."""
    offset = file.tell()
    index = 0
    while offset < size:
        if size - offset < FRAME_BYTES:
            yield index, None, offset
            return
        head = file.read(FRAME_BYTES)
        length, crc, check = _FRAME.unpack(head)
        if zlib.crc32(head[:8]) != check:
            raise RunFileError(
                f"{where}: the frame of {_what(index)} (at byte {offset}) fails its checksum; "
                "the file is damaged"
            )
        if length > MAX_RECORD_BYTES:
            raise RunFileError(
                f"{where}: {_what(index)} declares {length} bytes, more than a record holds "
                f"({MAX_RECORD_BYTES})"
            )
        if offset + FRAME_BYTES + length > size:
            yield index, None, offset
            return
        payload = file.read(length)
        if len(payload) != length:  # pragma: no cover - the file shrank while read
            yield index, None, offset
            return
        if zlib.crc32(payload) != crc:
            raise RunFileError(
                f"{where}: {_what(index)} fails its checksum (CRC-32); the file is damaged"
            )
        offset += FRAME_BYTES + length
        yield index, payload, offset
        index += 1


class _ArrayBudget:
    """Counts the bytes the arrays of a file declare: past the per-record or per-file
    limit, loading stops with an error before any memory is given to them."""

    def __init__(self) -> None:
        self.file_left = MAX_FILE_ARRAY_BYTES
        self.record_left = MAX_RECORD_BYTES

    def decode(self, code: int, payload: bytes) -> np.ndarray | PackedCodes:
        limit = min(self.file_left, self.record_left)
        array = _decode_ext(code, payload, limit)
        self.file_left -= array.nbytes
        self.record_left -= array.nbytes
        return array

    def next_record(self) -> None:
        self.record_left = MAX_RECORD_BYTES


def _unpack(payload: bytes, budget: _ArrayBudget, where: str, index: int) -> Any:
    try:
        return msgpack.unpackb(
            payload,
            ext_hook=budget.decode,
            raw=False,
            strict_map_key=True,
            max_bin_len=MAX_RECORD_BYTES,
            max_ext_len=MAX_RECORD_BYTES,
            max_str_len=MAX_TEXT,
            max_array_len=MAX_ITEMS,
            max_map_len=MAX_ITEMS,
            use_list=True,
        )
    except RunFileError as exc:
        raise RunFileError(f"{where}: {_what(index)}: {exc}") from None
    except (ValueError, TypeError, msgpack.UnpackException) as exc:
        raise RunFileError(f"{where}: {_what(index)} is damaged ({exc})") from None
    finally:
        budget.next_record()


def _check_magic(start: bytes, file: IO[bytes], where: str) -> None:
    """Refuses a file that does not start with the run-file signature, saying what it
    seems to be."""
    if start == MAGIC:
        return
    if len(start) < len(MAGIC):
        if MAGIC.startswith(start):
            raise RunFileError(f"{where}: empty or cut before its header, not a gacar run file")
        raise RunFileError(f"{where}: {NOT_A_RUN_FILE}")
    file.seek(0)
    legacy = _legacy_header(file.read(MAX_TEXT))
    if legacy is not None:
        check_header(legacy, where)  # older or newer: says so
        raise RunFileError(
            f"{where}: a run file without checksums (from a development version of gacar "
            f"0.3?), not a version {VERSION} run file: train the run again"
        )
    flipped = sum((a ^ b).bit_count() for a, b in zip(start, MAGIC, strict=True))
    if flipped <= 2:
        raise RunFileError(f"{where}: the run-file signature at its start is damaged")
    raise RunFileError(f"{where}: {NOT_A_RUN_FILE}")


#: What a file that is not a run file is told.
NOT_A_RUN_FILE = (
    "not a gacar run file (a run folder, its run.msgpack or a run's JSON form; a network "
    "file's name ends in .json)"
)


def _legacy_header(start: bytes) -> dict | None:
    """The header of a run file of gacar 0.2 or older (a plain MessagePack stream),
    when ``start`` begins with one."""
    unpacker = msgpack.Unpacker(
        raw=False, max_buffer_size=len(start) + 1, max_ext_len=0, max_bin_len=MAX_TEXT
    )
    unpacker.feed(start)
    try:
        header = unpacker.unpack()
    except Exception:  # anything undecodable is simply not a legacy header
        return None
    ok = isinstance(header, dict) and header.get("format") == FORMAT
    return header if ok else None


def _scan_stream(
    stream: IO[bytes], where: str, budget: _ArrayBudget | None = None, size: int | None = None
) -> Scan:
    """The records of a run file open at its start, up to byte ``size`` (default: its
    end), their arrays counted into ``budget``."""
    size = os.fstat(stream.fileno()).st_size if size is None else size
    _check_magic(stream.read(len(MAGIC)), stream, where)
    budget = _ArrayBudget() if budget is None else budget
    result: Scan | None = None
    for index, payload, end in _frames(stream, size, where):
        if payload is None:
            if result is None:
                break
            result.truncated = True
            return result
        record = _unpack(payload, budget, where, index)
        if result is None:
            check_header(record, where)
            result = Scan(record, end=end)
            continue
        check_place(record, index, where)
        result.records.append(record)
        result.end = end
    if result is None:
        raise RunFileError(f"{where}: empty or cut before its header, not a gacar run file")
    return result


def check_place(record: Any, index: int, where: str) -> None:
    """Refuses a generation record that is not the one its place in the file holds
    (record ``index``, the header being 0, holds generation ``index - 1``)."""
    if not isinstance(record, dict) or record.get("generation") != index - 1:
        raise RunFileError(
            f"{where}: record {index + 1} is not generation {index - 1}; the file is damaged"
        )


def check_header(header: Any, where: str) -> None:
    """Refuses anything but a gacar run header of a version this gacar reads."""
    check_format(
        header,
        fmt=FORMAT,
        version=VERSION,
        error=RunFileError,
        where=where,
        what="run file",
        oldest=OLDEST_VERSION,
        too_old=TOO_OLD,
    )
    for key in ("config", "terrain"):
        if not isinstance(header.get(key), dict):
            raise RunFileError(f"{where}: the header lacks its {key}")


def warn_if_truncated(result: Scan, where: str) -> None:
    """Warns that a cut file was only partly recovered."""
    if result.truncated:
        warnings.warn(
            f"{where} was cut short (a killed run?): recovered {len(result.records)} "
            "complete generations",
            RunFileWarning,
            stacklevel=3,
        )
