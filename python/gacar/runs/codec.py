"""Run files' bytes: a MessagePack stream of one header record and one record per
generation, each appended and flushed as its generation ends, so that a killed run keeps
every finished generation.

Arrays are MessagePack extension objects holding their dtype, shape and raw little-endian
bytes (int8 arrays delta-coded and zlib-compressed); only plain numeric dtypes are
accepted back, sizes are bounded before any memory is given to them, and nothing in a
file is ever executed. What the records hold: the README and :mod:`gacar.runs.schema`.
"""

from __future__ import annotations

import io
import math
import warnings
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import msgpack
import numpy as np

from gacar._core import __version__
from gacar.checks import is_whole
from gacar.documents import check_format
from gacar.errors import GacarError, GacarWarning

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
ARRAY_EXT = 1
#: Extension type of int8 arrays: delta-coded along the first axis, then zlib-compressed.
CODES_EXT = 2
#: dtypes an array in a run file may have.
DTYPES = frozenset({"<f4", "<f8", "<i8", "<i4", "|i1", "|u1", "|b1"})
#: Largest single record accepted (a generation of 75 cars is about 20 kB, about 100 kB
#: with recorded outputs): larger declared sizes are refused before any memory is given
#: to them, and so are compressed arrays that would expand past it.
MAX_RECORD_BYTES = 512 * 1024 * 1024
#: Most array bytes one file may decode to, all records together: sixteen times a
#: 600-generation run with every output recorded (about 170 MB decoded), so that a small
#: file of highly compressed arrays cannot take all memory.
MAX_FILE_ARRAY_BYTES = 4 * 1024**3
#: Longest string and largest list or map accepted in a record.
MAX_TEXT = 1024 * 1024
MAX_ITEMS = 1_000_000


class RunFileError(GacarError):
    """A file that is not a gacar run file, of a newer version, or damaged."""


class RunFileWarning(GacarWarning):
    """A run file was cut short; the complete generations before the cut were loaded."""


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
    if code not in (ARRAY_EXT, CODES_EXT):
        raise RunFileError(f"unknown MessagePack extension type {code}")
    try:
        dtype, shape, raw = msgpack.unpackb(payload)
    except (ValueError, TypeError, msgpack.UnpackException) as exc:
        raise RunFileError(f"damaged array ({exc})") from None
    if dtype not in DTYPES or not isinstance(raw, bytes) or not isinstance(shape, list):
        raise RunFileError(f"array of unsupported dtype {dtype!r}")
    if not all(is_whole(n) and n >= 0 for n in shape):
        raise RunFileError(f"array with a bad shape {shape!r}")
    expected = math.prod(shape) * np.dtype(dtype).itemsize
    if expected > limit:
        raise RunFileError(f"array of shape {shape} exceeds the {limit} bytes left to load")
    if code == CODES_EXT:
        if dtype != "|i1":
            raise RunFileError(f"compressed array of dtype {dtype} and shape {shape} refused")
        raw = _inflate(raw, expected)
    if expected != len(raw):
        raise RunFileError(f"array of shape {shape} and dtype {dtype} holds {len(raw)} bytes")
    array = np.frombuffer(raw, dtype=dtype).reshape(shape)
    if code == CODES_EXT and len(array) > 1:
        return np.cumsum(array.view(np.uint8), axis=0, dtype=np.uint8).view(np.int8)
    return array.copy()


def _inflate(data: bytes, size: int) -> bytes:
    """zlib data that must expand to exactly ``size`` bytes (and is never let expand
    further, whatever it claims)."""
    inflater = zlib.decompressobj()
    try:
        raw = inflater.decompress(data, size + 1)
    except zlib.error as exc:
        raise RunFileError(f"damaged compressed array ({exc})") from None
    if len(raw) != size or inflater.unconsumed_tail or not inflater.eof:
        raise RunFileError(f"compressed array does not expand to its {size} bytes")
    return raw


def _default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return encode_array(value)
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__} in a run file")


def pack(record: dict[str, Any]) -> bytes:
    """One record as MessagePack bytes."""
    return msgpack.packb(record, default=_default, use_bin_type=True)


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


class RunWriter:
    """Appends records to a run file, flushing each one so that a killed run keeps it."""

    def __init__(self, path: str | Path, header: dict[str, Any] | None = None) -> None:
        """Starts a new file with ``header``, or (``header=None``) continues an existing
        one after its last complete record, dropping a torn tail."""
        self.path = Path(path)
        if header is None:
            end = scan(self.path).end
            self._file: IO[bytes] = open(self.path, "r+b")  # noqa: SIM115 - closed in close()
            self._file.truncate(end)
            self._file.seek(end)
        else:
            self._file = open(self.path, "xb")  # noqa: SIM115 - closed in close()
            self.append(header)

    def append(self, record: dict[str, Any]) -> None:
        """Writes one record and flushes it to the operating system."""
        self._file.write(pack(record))
        self._file.flush()

    def close(self) -> None:
        """Closes the file."""
        self._file.close()

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class Scan:
    """The records of a run file read so far: the header, the generation records, the
    byte offset where the last complete record ends, and whether the file was cut."""

    header: dict[str, Any]
    records: list[dict[str, Any]] = field(default_factory=list)
    end: int = 0
    truncated: bool = False


def scan(path: str | Path) -> Scan:
    """Reads every complete record of a run file (``load_run`` checks what they hold)."""
    path = Path(path)
    with open(path, "rb") as f:
        return _scan_stream(f, str(path))


def _records(stream: IO[bytes], where: str) -> Iterator[tuple[Any, int, bool]]:
    """Yields (record, end offset, cut) until the stream ends or a record is torn."""
    budget = _ArrayBudget()
    unpacker = msgpack.Unpacker(
        stream,
        ext_hook=budget.decode,
        raw=False,
        strict_map_key=True,
        max_buffer_size=MAX_RECORD_BYTES,
        max_bin_len=MAX_RECORD_BYTES,
        max_ext_len=MAX_RECORD_BYTES,
        max_str_len=MAX_TEXT,
        max_array_len=MAX_ITEMS,
        max_map_len=MAX_ITEMS,
        use_list=True,
    )
    end = 0
    while True:
        try:
            record = unpacker.unpack()
        except msgpack.OutOfData:
            if end != _stream_size(stream):
                yield None, end, True
            return
        except msgpack.BufferFull:
            raise RunFileError(
                f"{where}: a record declares more than {MAX_RECORD_BYTES} bytes"
            ) from None
        except RunFileError as exc:
            raise RunFileError(f"{where}: {exc}") from None
        except (ValueError, TypeError, msgpack.UnpackException) as exc:
            raise RunFileError(f"{where}: damaged record ({exc})") from None
        end = unpacker.tell()
        budget.next_record()
        yield record, end, False


class _ArrayBudget:
    """Decodes arrays while counting their bytes: past the per-record or per-file limit,
    loading stops with an error instead of taking more memory."""

    def __init__(self) -> None:
        self.file_left = MAX_FILE_ARRAY_BYTES
        self.record_left = MAX_RECORD_BYTES

    def decode(self, code: int, payload: bytes) -> np.ndarray:
        limit = min(self.file_left, self.record_left)
        array = decode_array(code, payload, limit)
        self.file_left -= array.nbytes
        self.record_left -= array.nbytes
        return array

    def next_record(self) -> None:
        self.record_left = MAX_RECORD_BYTES


def _stream_size(stream: IO[bytes]) -> int:
    position = stream.tell()
    size = stream.seek(0, io.SEEK_END)
    stream.seek(position)
    return size


def _scan_stream(stream: IO[bytes], where: str) -> Scan:
    records = _records(stream, where)
    first = next(records, None)
    if first is None or first[2]:
        raise RunFileError(f"{where}: empty or cut before its header, not a gacar run file")
    header, end, _ = first
    check_header(header, where)
    result = Scan(header, end=end)
    for record, end, cut in records:
        if cut:
            result.truncated = True
            break
        if not isinstance(record, dict) or record.get("generation") != len(result.records):
            raise RunFileError(
                f"{where}: record {len(result.records) + 1} is not generation "
                f"{len(result.records)}; the file is damaged"
            )
        result.records.append(record)
        result.end = end
    return result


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
