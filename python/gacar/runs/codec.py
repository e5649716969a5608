"""Run files' bytes, one public module for the three that make them: an 8-byte
signature, then one checksummed frame per record (:mod:`gacar.runs.frames`: the header,
then one per generation), arrays as MessagePack extensions (:mod:`gacar.runs.arrays`),
and the locked writer that appends and flushes each record as its generation ends, so
that a killed run keeps every finished generation (:mod:`gacar.runs.writer`).

Any damage to a frame is an error naming its record; only the last frame may be
incomplete (a run killed mid-write). Every declared size is checked against a memory
budget before any memory is given to it, and nothing in a file is ever executed. What
the records hold: the file formats page of the docs and :mod:`gacar.runs.schema`.
"""

from __future__ import annotations

from gacar.errors import RunExistsError, RunFileError, RunFileWarning, RunLockedError
from gacar.runs.arrays import (
    ARRAY_EXT,
    CODES_EXT,
    DTYPES,
    MAX_FILE_ARRAY_BYTES,
    MAX_NDIM,
    MAX_RECORD_BYTES,
    PackedCodes,
    decode_array,
    encode_array,
    inflated,
)
from gacar.runs.frames import (
    FORMAT,
    FRAME_BYTES,
    MAGIC,
    MAX_ITEMS,
    MAX_TEXT,
    NOT_A_RUN_FILE,
    OLDEST_VERSION,
    TOO_OLD,
    VERSION,
    Scan,
    check_header,
    check_place,
    frame,
    frames_end,
    header_record,
    pack,
    scan,
    warn_if_truncated,
)
from gacar.runs.writer import RecordCheck, RunWriter, holds_run

__all__ = [
    "ARRAY_EXT",
    "CODES_EXT",
    "DTYPES",
    "FORMAT",
    "FRAME_BYTES",
    "MAGIC",
    "MAX_FILE_ARRAY_BYTES",
    "MAX_ITEMS",
    "MAX_NDIM",
    "MAX_RECORD_BYTES",
    "MAX_TEXT",
    "NOT_A_RUN_FILE",
    "OLDEST_VERSION",
    "TOO_OLD",
    "VERSION",
    "PackedCodes",
    "RecordCheck",
    "RunExistsError",
    "RunFileError",
    "RunFileWarning",
    "RunLockedError",
    "RunWriter",
    "Scan",
    "check_header",
    "check_place",
    "decode_array",
    "encode_array",
    "frame",
    "frames_end",
    "header_record",
    "holds_run",
    "inflated",
    "pack",
    "scan",
    "warn_if_truncated",
]
