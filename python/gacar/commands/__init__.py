"""Sub-commands of the ``gacar`` CLI; each module has ``register(subparsers)``."""

from __future__ import annotations

import argparse

from gacar.config import TerrainSettings
from gacar.evaluators import BACKENDS, Evaluator, make_evaluator
from gacar.rules import RuleSettings
from gacar.runs.load import MAX_THREADS  # most simulation threads a command takes


def threads_argument(text: str) -> int:
    """``--threads``: a whole number from 1 to :data:`MAX_THREADS`."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= MAX_THREADS:
        raise argparse.ArgumentTypeError(
            f"must be a whole number from 1 to {MAX_THREADS}, got {text[:40]!r}"
        )
    return value


def add_road_options(parser: argparse.ArgumentParser, with_defaults: bool = True) -> None:
    """``--roads``, ``--straight`` and ``--candidates``, the terrain generator's settings,
    with :class:`~gacar.config.TerrainSettings`' defaults (or ``None`` defaults, for a
    command that must tell whether they were given)."""
    road = TerrainSettings()
    parser.add_argument(
        "--roads",
        type=int,
        default=road.roads if with_defaults else None,
        help=f"road tiles (default: {road.roads})",
    )
    parser.add_argument(
        "--straight",
        type=float,
        default=road.straight_ratio if with_defaults else None,
        metavar="RATIO",
        help=f"share of straight tiles in [0, 1] (default: {road.straight_ratio})",
    )
    parser.add_argument(
        "--candidates",
        type=int,
        default=road.candidates if with_defaults else None,
        help=f"candidate layouts searched (default: {road.candidates})",
    )


#: The shares of a road's rules the CLI sets (:class:`~gacar.rules.RuleSettings` fields).
RULE_SHARES = ("limit_signs", "lights", "stop_signs", "crossings")


def add_rule_options(parser: argparse.ArgumentParser, what: str) -> None:
    """``--rules`` (``what`` it does for the command) and the shares of the rules on a
    road, ``--limit-signs``, ``--lights``, ``--stop-signs``, ``--crossings``, each of which
    puts rules on the roads too, with :class:`~gacar.rules.RuleSettings`' defaults for
    the others."""
    parser.add_argument("--rules", action="store_true", default=None, help=what)
    defaults = RuleSettings()
    kinds = {
        "limit_signs": "tile entries with a speed-limit sign",
        "lights": "tile entries with a traffic light",
        "stop_signs": "tile entries with a stop sign",
        "crossings": "straight tiles with a zebra crossing",
    }
    for name in RULE_SHARES:
        parser.add_argument(
            f"--{name.replace('_', '-')}",
            type=float,
            metavar="SHARE",
            help=f"share of {kinds[name]}, in [0, 1] (default {getattr(defaults, name)}; "
            "implies --rules)",
        )


def rule_settings(args: argparse.Namespace) -> RuleSettings | None:
    """The rules the options ask for (:func:`add_rule_options`), or None for none."""
    given = {name: getattr(args, name) for name in RULE_SHARES if getattr(args, name) is not None}
    if not (args.rules or given):
        return None
    try:
        return RuleSettings(**given)
    except ValueError as exc:  # named as the options the user typed
        message = str(exc)
        for name in RULE_SHARES:
            message = message.replace(name, f"--{name.replace('_', '-')}")
        raise ValueError(message) from None


def add_backend_options(parser: argparse.ArgumentParser) -> None:
    """Adds ``--backend`` and ``--ray-address`` to a command's parser."""
    parser.add_argument(
        "--backend",
        choices=list(BACKENDS),
        default="local",
        help="where cars are driven: local (this machine's cores, default) or ray (a Ray "
        'cluster; pip install "gacar[ray]"); changes the speed, never a result',
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="the Ray cluster of --backend ray (default: start a local Ray)",
    )


def evaluator_from_args(args: argparse.Namespace) -> Evaluator | None:
    """The evaluator of ``--backend``/``--ray-address`` (None: the local default)."""
    if args.backend == "local" and args.ray_address is None:
        return None
    return make_evaluator(args.backend, args.ray_address, args.threads)
