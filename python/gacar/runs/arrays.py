"""Arrays in a run file: MessagePack extension objects holding their dtype, shape and
raw little-endian bytes, int8 arrays (the recorded commands) delta-coded and
zlib-compressed and kept compressed (:class:`PackedCodes`) until they are used.

Only plain numeric dtypes are accepted back; every declared size is checked against a
memory budget (:class:`ArrayBudget`: per record and per file) before any memory is
given to it, and compressed arrays are inflated a bounded piece at a time and never past
their declared size.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from typing import Any

import msgpack
import numpy as np

from gacar.errors import RunFileError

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


class ArrayBudget:
    """Counts the bytes the arrays of a file declare: past the per-record or per-file
    limit, loading stops with an error before any memory is given to them."""

    def __init__(self) -> None:
        self.file_left = MAX_FILE_ARRAY_BYTES
        self.record_left = MAX_RECORD_BYTES

    def decode(self, code: int, payload: bytes) -> np.ndarray | PackedCodes:
        """An extension's array (a MessagePack ``ext_hook``), counted."""
        limit = min(self.file_left, self.record_left)
        array = _decode_ext(code, payload, limit)
        self.file_left -= array.nbytes
        self.record_left -= array.nbytes
        return array

    def next_record(self) -> None:
        """Starts counting the next record's arrays."""
        self.record_left = MAX_RECORD_BYTES
