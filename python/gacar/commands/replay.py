"""``gacar replay RUN --generation N|best``: re-simulate a stored generation, check it
against the run file bit for bit, and write the HTML viewer; with ``--road FILE``, drive
the generation's cars on a road file instead and show that."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from gacar.errors import GacarError
from gacar.limit.reference import check_casadi, reference_drive
from gacar.outputs import HTML, check_output
from gacar.road_file import load_road
from gacar.runs.folder import run_file
from gacar.runs.load import load_run
from gacar.runs.replay import drive_on_road, replay_generation, viewer_data

#: Largest --pose-every (a pose every hour of driving).
MAX_POSE_EVERY = 180_000
#: The viewers ``gacar replay`` makes in the folder of the run it replays: its own files
#: there, re-made without --force (:mod:`gacar.outputs`).
VIEWERS = ("replay-*.html",)


def _generation(text: str) -> int | str:
    if text == "best":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a generation number or 'best', got {text!r}"
        ) from None


def register(subparsers: Any) -> None:
    """Adds the ``replay`` sub-command."""
    parser = subparsers.add_parser(
        "replay",
        help="re-simulate a stored generation, verify it, and write the HTML viewer",
        description=(
            "Re-simulate one generation of a run from its stored genomes (and from its "
            "stored outputs when the run recorded them), check that every measurement "
            "equals the run file bit for bit, and write a self-contained HTML viewer."
        ),
    )
    parser.add_argument("run_path", type=Path, metavar="RUN", help="a run folder or run.msgpack")
    parser.add_argument(
        "--generation",
        type=_generation,
        default="best",
        help="generation number or 'best' (default: best)",
    )
    parser.add_argument(
        "--terrain",
        type=int,
        default=0,
        metavar="K",
        help="which of the generation's training terrains the viewer shows, an index "
        "into its panel (default: 0); every terrain is re-simulated and checked",
    )
    parser.add_argument(
        "--html",
        type=Path,
        metavar="FILE",
        help="viewer file (default: RUN/replay-<generation>.html, re-made there at will); "
        "an existing HTML page elsewhere only with --force, never a run's or a network file",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="write over an existing HTML page given as --html",
    )
    parser.add_argument(
        "--pose-every",
        type=int,
        default=5,
        metavar="STEPS",
        help="keep a pose every this many steps for the viewer (default: 5)",
    )
    parser.add_argument(
        "--road",
        type=Path,
        metavar="FILE",
        help="drive the generation's cars on this road file (a user's road, gacar terrain "
        "--save) with its own rules to the end of the road instead, and show that (nothing "
        "to check it against: no bit check)",
    )
    parser.add_argument(
        "--reference",
        action="store_true",
        help="draw the road's reference drive (gacar.reference_drive, to the end of the "
        'road) over it, its line coloured by its speed; pip install "gacar[optimal]"',
    )
    parser.set_defaults(run=_run)  # fmt: skip


def _run(args: argparse.Namespace) -> int:
    if not 1 <= args.pose_every <= MAX_POSE_EVERY:
        raise ValueError(f"--pose-every must be from 1 to {MAX_POSE_EVERY}, got {args.pose_every}")
    # Checked before the run is read (or, for the default name, which needs the
    # generation's number, before it is re-simulated).
    if args.html is not None:
        check_output(args.html, HTML, option="--html", force=args.force,
                     home=run_file(args.run_path).parent, owned=VIEWERS)  # fmt: skip
    if args.reference:
        check_casadi()
    road = None if args.road is None else load_road(args.road)
    if road is not None and args.terrain != 0:
        raise GacarError("--terrain picks a training terrain; --road drives the road file")
    run = load_run(args.run_path)
    stored = run.generation(args.generation)
    n = stored.stats.generation
    terrains = len(stored.terrain_seeds)
    suffix = f"-terrain{args.terrain}" if terrains > 1 else ""
    if road is not None:
        suffix = f"-{args.road.stem}"
    html = args.html or run.path.parent / f"replay-{n}{suffix}.html"
    if args.html is None:
        check_output(html, HTML, force=args.force, home=run.path.parent, owned=VIEWERS)
    if road is not None:
        replay = drive_on_road(run, args.generation, road, str(args.road), args.pose_every)
        done = int(replay.evaluation.completed.sum())
        print(f"generation {n}: {len(replay.evaluation)} cars driven on {args.road} "
              f"(not checked: the run never drove it); {done} reached its end")  # fmt: skip
    else:
        replay = replay_generation(run, args.generation, args.pose_every, args.terrain)
        how = (
            "from the genomes and from the stored outputs"
            if replay.from_outputs
            else "from the genomes"
        )
        print(f"generation {n}: {len(replay.evaluation)} cars on {terrains} training "
              f"terrain(s) re-simulated {how}; every measurement equals the run file bit "
              "for bit")  # fmt: skip
    from gacar.viewer import reference_data, write_viewer

    data = viewer_data(replay)
    if args.reference:
        if replay.simulator.track.rules is not None:
            raise GacarError("--reference: the reference drive is for roads without rules")
        drive = reference_drive(replay.terrain, replay.simulator.car)
        data["terrain"]["reference"] = reference_data(drive)
        print(f"reference drive: {drive.total_time:.2f} s")
    write_viewer(html, data)
    print(f"viewer: {html}")
    return 0
