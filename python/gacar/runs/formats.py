"""The paper's save format comparison (Fig. 8): the first ``step``, ``2 * step`` ...
generations of a run written as a MessagePack and as a JSON run file, read back, timed
and sized.

The run is read and checked by :func:`~gacar.runs.load.load_run`, as every command reads
it; the generations compared are held decoded in memory, at most
:data:`MAX_COMPARED_BYTES` of arrays. Each write or read is timed whole with the garbage
collector off, as ``timeit`` does; a point is the median of up to ``repeats`` tries,
fewer once it has taken :data:`REPEAT_BUDGET` seconds of wall time. Files are read right after they
are written, from the operating system's cache: this compares encoding and decoding,
not the disk.
"""

from __future__ import annotations

import gc
import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from gacar.figures import png
from gacar.runs.codec import PackedCodes, RunFileError, RunWriter, inflated, scan
from gacar.runs.json_form import read_run_json, write_run_json
from gacar.runs.load import load_run

T = TypeVar("T")

MESSAGEPACK = "MessagePack"
JSON = "JSON"
FORMATS = (MESSAGEPACK, JSON)
#: Seconds after which a point is not repeated further.
REPEAT_BUDGET = 2.0
#: Most array bytes the compared generations may decode to (a 600-generation run with
#: every output recorded is about 170 MB).
MAX_COMPARED_BYTES = 1024**3
#: Chart file names by measured quantity.
CHARTS = {
    "read_seconds": "formats_read_time.png",
    "write_seconds": "formats_write_time.png",
    "size_bytes": "formats_file_size.png",
}


@dataclass(frozen=True)
class FormatMeasurement:
    """One format at one number of generations: seconds to write and read it back (the
    median of the tries) and its size in bytes."""

    format: str
    generations: int
    write_seconds: float
    read_seconds: float
    size_bytes: int
    tries: int


def generation_counts(total: int, step: int) -> list[int]:
    """``step, 2 * step, ...`` below ``total``, then ``total`` itself."""
    if isinstance(step, bool) or not isinstance(step, int) or step < 1:
        raise ValueError(f"step must be a whole number >= 1, got {step!r}")
    if total < 1:
        raise RunFileError("the run holds no complete generation to compare")
    return [*range(step, total, step), total]


def compare_formats(
    run_path: str | Path, step: int = 100, generations: int | None = None, repeats: int = 3
) -> list[FormatMeasurement]:
    """Measures both formats for the first ``step``, ``2 * step`` ... of the first
    ``generations`` (None: all) generations of a run file or run folder."""
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be a whole number >= 1, got {repeats!r}")
    if generations is not None and (
        isinstance(generations, bool) or not isinstance(generations, int) or generations < 1
    ):
        raise ValueError(f"generations must be a whole number >= 1, got {generations!r}")
    run = load_run(run_path)
    where = str(run.path)
    records = run.records[:generations]
    size = sum(_array_bytes(record) for record in records)
    if size > MAX_COMPARED_BYTES:
        raise RunFileError(
            f"{where}: its first {len(records)} generations decode to {size:,} bytes of arrays, "
            f"more than formats compares ({MAX_COMPARED_BYTES:,}); use --generations"
        )
    records = [inflated(record, where) for record in records]
    measurements = []
    with tempfile.TemporaryDirectory(prefix="gacar-formats-") as scratch:
        for n in generation_counts(len(records), step):
            part = records[:n]
            for name in FORMATS:
                path = Path(scratch) / f"run-{n}.{_SUFFIXES[name]}"
                measurements.append(_measure(name, path, run.header, part, repeats))
    return measurements


def _array_bytes(value: Any) -> int:
    """Bytes the arrays in ``value`` take decoded."""
    if isinstance(value, dict):
        return sum(_array_bytes(v) for v in value.values())
    if isinstance(value, list):
        return sum(_array_bytes(v) for v in value)
    return value.nbytes if isinstance(value, np.ndarray | PackedCodes) else 0


def _measure(
    name: str, path: Path, header: dict[str, Any], records: list[dict[str, Any]], repeats: int
) -> FormatMeasurement:
    """Writes and reads one format up to ``repeats`` times; the medians and the size."""
    write, read = _CODECS[name]
    writes: list[float] = []
    reads: list[float] = []
    size = 0
    began = time.perf_counter()  # the budget counts the garbage collections between tries
    while len(writes) < repeats and time.perf_counter() - began < REPEAT_BUDGET:
        path.unlink(missing_ok=True)
        writes.append(_timed(lambda: write(path, header, records))[0])
        size = path.stat().st_size
        seconds, loaded = _timed(lambda: read(path))
        reads.append(seconds)
        if loaded != len(records):
            raise RunFileError(f"{path}: read back {loaded} generations, wrote {len(records)}")
    path.unlink()
    return FormatMeasurement(
        name, len(records), statistics.median(writes), statistics.median(reads), size, len(writes)
    )


def _timed(action: Callable[[], T]) -> tuple[float, T]:
    """Seconds ``action`` takes, with the garbage collector off, and its result."""
    gc.collect()
    gc.disable()
    try:
        began = time.perf_counter()
        result = action()
        return time.perf_counter() - began, result
    finally:
        gc.enable()


def _write_msgpack(path: Path, header: dict[str, Any], records: list[dict[str, Any]]) -> None:
    with RunWriter(path, header) as writer:
        for record in records:
            writer.append(record)


def _read_msgpack(path: Path) -> int:
    return len(scan(path).records)


def _read_json(path: Path) -> int:
    return len(read_run_json(path).records)


#: How each format is written and read back (the reader returns the generations read).
_CODECS: dict[str, tuple[Callable[[Path, dict, list], None], Callable[[Path], int]]] = {
    MESSAGEPACK: (_write_msgpack, _read_msgpack),
    JSON: (write_run_json, _read_json),
}
_SUFFIXES = {MESSAGEPACK: "msgpack", JSON: "json"}


def format_table(measurements: Sequence[FormatMeasurement]) -> str:
    """Both formats side by side, one row per number of generations; ``size x`` is the
    JSON file's size over the MessagePack file's."""
    rows = _by_generations(measurements)
    lines = [
        f"{'':>11}  {'------ MessagePack ------':>29}  {'---------- JSON ---------':>29}",
        f"{'generations':>11}  {'write s':>9} {'read s':>9} {'MB':>9}  "
        f"{'write s':>9} {'read s':>9} {'MB':>9}  {'size x':>7}",
    ]
    for n, pair in rows.items():
        packed, text = pair[MESSAGEPACK], pair[JSON]
        lines.append(
            f"{n:>11}  {packed.write_seconds:>9.3f} {packed.read_seconds:>9.3f} "
            f"{packed.size_bytes / 1e6:>9.2f}  {text.write_seconds:>9.3f} "
            f"{text.read_seconds:>9.3f} {text.size_bytes / 1e6:>9.2f}  "
            f"{text.size_bytes / packed.size_bytes:>7.2f}"
        )
    return "\n".join(lines)


def draw_format_charts(measurements: Sequence[FormatMeasurement], out: Path) -> list[Path]:
    """Fig. 8: read time, write time and file size against generations, both formats;
    returns the PNG paths."""
    titles = {
        "read_seconds": ("Read times", "seconds"),
        "write_seconds": ("Write times", "seconds"),
        "size_bytes": ("File sizes", "MB"),
    }
    scale = {"read_seconds": 1.0, "write_seconds": 1.0, "size_bytes": 1e-6}
    paths = []
    for quantity, filename in CHARTS.items():
        with png(out / filename, figsize=(6, 4), dpi=120) as figure:
            ax = figure.add_subplot()
            for name, marker in zip(FORMATS, "os", strict=True):
                points = [m for m in measurements if m.format == name]
                ax.plot(
                    [m.generations for m in points],
                    [asdict(m)[quantity] * scale[quantity] for m in points],
                    marker=marker,
                    label=name,
                )
            title, unit = titles[quantity]
            ax.set(xlabel="generations", ylabel=unit, title=title)
            ax.set_ylim(bottom=0)
            ax.grid(alpha=0.3)
            ax.legend(loc="upper left")
        paths.append(out / filename)
    return paths


def _by_generations(
    measurements: Sequence[FormatMeasurement],
) -> dict[int, dict[str, FormatMeasurement]]:
    rows: dict[int, dict[str, FormatMeasurement]] = {}
    for m in measurements:
        rows.setdefault(m.generations, {})[m.format] = m
    return rows
