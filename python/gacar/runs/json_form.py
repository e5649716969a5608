"""Run files as JSON, as the paper first saved its replay data: the records of
``run.msgpack`` in one strict JSON document, every array as ``{"__array__": {"dtype",
"shape", "data"}}`` with its data as nested lists of numbers, loading back bit for bit,
and a CRC-32 digest of every record (layout in the README). Unlike the MessagePack
stream, a JSON document cut short cannot be partly recovered: it raises
:class:`~gacar.runs.codec.RunFileError`.

A record's digest is the CRC-32 of its values, not of its text (so that a document
indented again still reads): of the record's MessagePack encoding with every array as
its raw little-endian bytes (``[dtype, shape, bytes]`` in extension type 1, NaN as the
one NaN JSON can give back).
"""

from __future__ import annotations

import json
import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

from gacar.checks import is_whole
from gacar.documents import check_format
from gacar.inputs import read_input
from gacar.runs.codec import (
    ARRAY_EXT,
    DTYPES,
    TOO_OLD,
    PackedCodes,
    RunFileError,
    RunWriter,
    check_header,
    inflated,
)
from gacar.runs.load import check_run, load_run

FORMAT = "gacar-run-json"
VERSION = 3
#: Older versions are refused, as in the run file (:data:`gacar.runs.codec.OLDEST_VERSION`).
OLDEST_VERSION = 3
ARRAY_KEY = "__array__"
_ARRAY_FIELDS = frozenset({"dtype", "shape", "data"})
DIGEST_KEY = "crc32"
_KEYS = frozenset({"format", "version", "header", "generations", DIGEST_KEY})


@dataclass(frozen=True)
class RunContent:
    """A run file's header and generation records, arrays as numpy arrays."""

    header: dict[str, Any]
    records: list[dict[str, Any]]


def write_run_json(path: str | Path, header: dict[str, Any], records: list[dict[str, Any]]) -> None:
    """Writes ``header`` and ``records`` (as :func:`~gacar.runs.codec.scan` gives them) as
    one JSON document, a record at a time so that only one is ever held as text."""
    where = str(path)
    with open(path, "w", encoding="utf-8") as f:
        f.write(f'{{"format":"{FORMAT}","version":{VERSION},"header":{_dumps(header)},')
        f.write('"generations":[')
        digests = []
        for i, record in enumerate(records):
            record = inflated(record, where)
            f.write(("\n" if i == 0 else ",\n") + _dumps(record))
            digests.append(digest(record))
        f.write(f'\n],"{DIGEST_KEY}":{{"header":{digest(header)},"generations":{digests}}}}}\n')


def digest(record: dict[str, Any]) -> int:
    """The CRC-32 of a record's values (see the module docstring)."""
    return zlib.crc32(msgpack.packb(record, default=_raw_array, use_bin_type=True))


def _raw_array(value: Any) -> Any:
    if isinstance(value, PackedCodes):
        value = value.inflate()
    if isinstance(value, np.generic):
        return value.item()
    if not isinstance(value, np.ndarray):
        raise TypeError(f"cannot store {type(value).__name__} in a run file")
    dtype = value.dtype.newbyteorder("<") if value.dtype.byteorder == ">" else value.dtype
    data = np.ascontiguousarray(value, dtype=dtype)
    if dtype.kind == "f" and np.isnan(data).any():
        data = np.where(np.isnan(data), dtype.type(math.nan), data)
    return msgpack.ExtType(ARRAY_EXT, msgpack.packb([dtype.str, list(data.shape), data.tobytes()]))


def read_run_json(path: str | Path) -> RunContent:
    """Reads a JSON run file; anything malformed raises :class:`RunFileError`."""
    where = str(path)
    text = read_input(path, "JSON run file", RunFileError)
    try:
        document = json.loads(text, object_hook=_decode_arrays)
    except RunFileError as exc:
        raise RunFileError(f"{where}: {exc}") from None
    except RecursionError:
        raise RunFileError(f"{where}: nested too deeply, not a gacar JSON run file") from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise RunFileError(f"{where}: not a gacar JSON run file, or damaged ({exc})") from None
    return _content(document, where)


def msgpack_to_json(
    run_msgpack_path: str | Path, json_path: str | Path, generations: int | None = None
) -> int:
    """Writes a run file (or a run folder's ``run.msgpack``), read and checked as
    :func:`~gacar.runs.load.load_run` reads it, as JSON: its first ``generations``
    generations (None: all); returns how many were written."""
    if generations is not None and (
        isinstance(generations, bool) or not isinstance(generations, int) or generations < 0
    ):
        raise ValueError(f"generations must be a whole number >= 0, got {generations!r}")
    run = load_run(run_msgpack_path)
    records = run.records[:generations]
    write_run_json(json_path, run.header, records)
    return len(records)


def json_to_msgpack(json_path: str | Path, run_msgpack_path: str | Path) -> int:
    """Writes a JSON run file back as a MessagePack run file (a new file: an existing one
    is an error), after checking it as ``load_run`` checks a run file; returns how many
    generations were written."""
    content = read_run_json(json_path)
    check_run(content.header, content.records, str(json_path))
    with RunWriter(run_msgpack_path, content.header) as writer:
        for record in content.records:
            writer.append(record)
    return len(content.records)


def _dumps(value: Any) -> str:
    return json.dumps(value, default=_encode_array, allow_nan=False, separators=(",", ":"))


def _encode_array(value: Any) -> Any:
    """The JSON form of an array: floats as the float64 of the same value (exact), NaN as
    ``null``, infinities as ``"Infinity"`` / ``"-Infinity"``; numpy scalars as numbers."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, PackedCodes):
        value = value.inflate()
    if not isinstance(value, np.ndarray):
        raise TypeError(f"cannot store {type(value).__name__} in a run file")
    dtype = value.dtype.newbyteorder("<") if value.dtype.byteorder == ">" else value.dtype
    if dtype.str not in DTYPES:
        raise ValueError(f"cannot store arrays of dtype {value.dtype} in a run file")
    if dtype.kind == "f":
        wide = value.astype(np.float64)
        finite = np.isfinite(wide)
        if finite.all():
            data = wide.tolist()
        else:
            items = wide.astype(object)
            items[np.isnan(wide)] = None
            items[wide == math.inf] = "Infinity"
            items[wide == -math.inf] = "-Infinity"
            data = items.tolist()
    else:
        data = value.tolist()
    return {ARRAY_KEY: {"dtype": dtype.str, "shape": list(value.shape), "data": data}}


def _decode_arrays(obj: dict[str, Any]) -> Any:
    """``json.loads`` object hook: an array wrapper becomes its array. numpy reads
    ``null`` in float data as NaN and the infinity strings (or any numeral given as a
    string) as their value; anything else that is not a number is refused."""
    if ARRAY_KEY not in obj:
        return obj
    spec = obj[ARRAY_KEY]
    if len(obj) != 1 or not isinstance(spec, dict) or set(spec) != _ARRAY_FIELDS:
        raise RunFileError(f"an array must be {{{ARRAY_KEY!r}: {{dtype, shape, data}}}}")
    dtype, shape, data = spec["dtype"], spec["shape"], spec["data"]
    if dtype not in DTYPES:
        raise RunFileError(f"array of unsupported dtype {dtype!r}")
    if not isinstance(shape, list) or not all(is_whole(n) and n >= 0 for n in shape):
        raise RunFileError(f"array with a bad shape {shape!r}")
    try:
        array = np.array(data, dtype=dtype)
    except (ValueError, TypeError, OverflowError) as exc:
        raise RunFileError(f"array data of shape {shape} is damaged ({exc})") from None
    if array.shape != tuple(shape):
        if array.size or math.prod(shape):
            raise RunFileError(f"array data of shape {array.shape} declared as {shape}")
        array = array.reshape(shape)  # an empty array's data is [] whatever its shape
    return array


def _content(document: Any, where: str) -> RunContent:
    """Checks the document's frame and record numbering, as :func:`scan` does."""
    check_format(
        document,
        fmt=FORMAT,
        version=VERSION,
        error=RunFileError,
        where=where,
        what="JSON run file",
        oldest=OLDEST_VERSION,
        too_old=TOO_OLD,
    )
    header = document.get("header")
    check_header(header, where)
    records = document.get("generations")
    if not isinstance(records, list):
        raise RunFileError(f"{where}: the generations must be a list")
    for i, record in enumerate(records):
        if not isinstance(record, dict) or record.get("generation") != i:
            raise RunFileError(f"{where}: record {i + 1} is not generation {i}; damaged")
    if set(document) != _KEYS:
        raise RunFileError(
            f"{where}: a JSON run file holds {', '.join(sorted(_KEYS))}; damaged or not ours"
        )
    digests = document[DIGEST_KEY]
    if (
        not isinstance(digests, dict)
        or set(digests) != {"header", "generations"}
        or not isinstance(digests["generations"], list)
        or len(digests["generations"]) != len(records)
    ):
        raise RunFileError(f"{where}: bad {DIGEST_KEY} digests (one per record); damaged")
    for what, value, stored in (
        ("the header", header, digests["header"]),
        *(
            (f"generation {i}", r, d)
            for i, (r, d) in enumerate(zip(records, digests["generations"], strict=True))
        ),
    ):
        try:
            found = digest(value)
        except (TypeError, ValueError, OverflowError) as exc:
            raise RunFileError(f"{where}: {what} holds values a run file cannot ({exc})") from None
        if type(stored) is not int or stored != found:
            raise RunFileError(f"{where}: {what} fails its checksum (CRC-32); the file is damaged")
    return RunContent(header, records)
