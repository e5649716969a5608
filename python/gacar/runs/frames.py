"""A run file's frames: an 8-byte signature, then one checksummed frame per record (the
header, then one per generation), each record MessagePack (:func:`pack`) with its
arrays as :mod:`gacar.runs.arrays` stores them.

A frame is a 12-byte frame header, ``length``, ``crc`` and ``check`` (unsigned 32-bit,
little-endian), then ``length`` bytes of MessagePack: ``crc`` is the CRC-32 (zlib's, the
IEEE 802.3 polynomial) of those bytes and ``check`` the CRC-32 of the 8 bytes before it,
so that a damaged length is told from a file cut short. Any damage to a frame is an error
naming its record; only the last frame may be incomplete (a run killed mid-write).
:func:`scan` reads every complete record of a file, checking every checksum, every
declared size and the header's format, and never executes anything in it.
"""

from __future__ import annotations

import os
import struct
import warnings
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import msgpack
import numpy as np

from gacar._core import __version__
from gacar.documents import check_format
from gacar.errors import RunFileError, RunFileWarning
from gacar.inputs import open_input
from gacar.runs.arrays import (
    CODES_EXT,
    MAX_RECORD_BYTES,
    ArrayBudget,
    PackedCodes,
    encode_array,
    inflated,
)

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
#: Longest string and largest list or map accepted in a record.
MAX_TEXT = 1024 * 1024
MAX_ITEMS = 1_000_000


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
        result = scan_stream(f, str(path))
    if inflate:
        result.records = [inflated(record, str(path)) for record in result.records]
    return result


def frames_end(file: IO[bytes], where: str) -> int:
    """The byte offset where the last complete record of an open run file ends, every
    frame's checksum checked but no record decoded."""
    size = os.fstat(file.fileno()).st_size
    file.seek(0)
    _check_magic(file.read(len(MAGIC)), file, where)
    end = len(MAGIC)
    for index, payload, _ in iter_frames(file, size, where):
        if payload is None:
            if index == 0:
                raise RunFileError(f"{where}: empty or cut before its header, not a gacar run file")
            break
        end += FRAME_BYTES + len(payload)
    return end


def record_name(index: int) -> str:
    """Record ``index`` of a file as a message names it (0 is the header)."""
    return "the header" if index == 0 else f"generation {index - 1}"


def iter_frames(file: IO[bytes], size: int, where: str) -> Iterator[tuple[int, bytes | None, int]]:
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
                f"{where}: the frame of {record_name(index)} (at byte {offset}) fails its "
                "checksum; the file is damaged"
            )
        if length > MAX_RECORD_BYTES:
            raise RunFileError(
                f"{where}: {record_name(index)} declares {length} bytes, more than a record holds "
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
                f"{where}: {record_name(index)} fails its checksum (CRC-32); the file is damaged"
            )
        offset += FRAME_BYTES + length
        yield index, payload, offset
        index += 1


def unpack_record(payload: bytes, budget: ArrayBudget, where: str, index: int) -> Any:
    """Record ``index``'s MessagePack ``payload`` decoded within the text, count and
    array limits, its arrays counted into ``budget``; anything else is a
    :class:`RunFileError` naming ``where`` and the record."""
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
        raise RunFileError(f"{where}: {record_name(index)}: {exc}") from None
    except (ValueError, TypeError, msgpack.UnpackException) as exc:
        raise RunFileError(f"{where}: {record_name(index)} is damaged ({exc})") from None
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


def scan_stream(
    stream: IO[bytes], where: str, budget: ArrayBudget | None = None, size: int | None = None
) -> Scan:
    """The records of a run file open at its start, up to byte ``size`` (default: its
    end), their arrays counted into ``budget``."""
    size = os.fstat(stream.fileno()).st_size if size is None else size
    _check_magic(stream.read(len(MAGIC)), stream, where)
    budget = ArrayBudget() if budget is None else budget
    result: Scan | None = None
    for index, payload, end in iter_frames(stream, size, where):
        if payload is None:
            if result is None:
                break
            result.truncated = True
            return result
        record = unpack_record(payload, budget, where, index)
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


def is_leftover(file: IO[bytes]) -> bool:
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
