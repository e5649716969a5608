"""``gacar formats RUN``: the paper's MessagePack versus JSON comparison (Fig. 8)."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from gacar.outputs import JSON, PNG, check_output_folder
from gacar.runs.folder import run_file
from gacar.runs.formats import CHARTS, compare_formats, draw_format_charts, format_table

#: The figures' file beside the charts.
FIGURES = "formats.json"


def register(subparsers: Any) -> None:
    """Adds the ``formats`` sub-command."""
    parser = subparsers.add_parser(
        "formats",
        help="compare MessagePack and JSON run files (write, read, size)",
        description=(
            "Write the first 100, 200, ... generations of a run as MessagePack and as JSON, "
            "read them back, print write time, read time and file size, and draw the "
            "paper's Fig. 8 (formats_read_time.png, formats_write_time.png, "
            "formats_file_size.png) with the figures in formats.json."
        ),
    )
    add = parser.add_argument
    add("run_folder", type=Path, metavar="RUN", help="a gacar train output folder or run file")
    add("--steps", type=int, default=100, help="generations between points (default: 100)")
    add("--generations", type=int, help="use only the first N generations (default: all)")
    add("--repeats", type=int, default=3, help="tries per point, median kept (default: 3)")
    add(
        "--out",
        type=Path,
        help="where to draw (default: the run folder, where its figures are re-made at will; "
        "elsewhere existing ones need --force, and another run's are never written over)",
    )
    add("--force", action="store_true", help="write over existing figures in the --out folder")
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    home = run_file(args.run_folder).parent
    out = args.out or home
    files = {FIGURES: JSON, **dict.fromkeys(CHARTS.values(), PNG)}
    option = "--out" if args.out else None
    check_output_folder(out, files, option=option, force=args.force, home=home)
    measurements = compare_formats(args.run_folder, args.steps, args.generations, args.repeats)
    out.mkdir(parents=True, exist_ok=True)
    print(format_table(measurements))
    figures = out / FIGURES
    figures.write_text(json.dumps([asdict(m) for m in measurements], indent=1) + "\n")
    for path in [*draw_format_charts(measurements, out), figures]:
        print(path)
    return 0
