"""The training variants of the experiment benches (``benches/rules_training.py``,
``benches/limit_gap.py``): :class:`Variants` names each variant's keyword changes and
gives the benches' common options (``--variants``, ``--seeds``, ``--terrains``,
``--list``), and :func:`expanded` turns the changes into :class:`gacar.TrainConfig`
fields: ``population`` and ``ga`` (a dict of GAConfig fields)
into ``ga``, ``lifetime`` (a dict of LifetimeSettings fields) into ``lifetime``, ``rays``
(``(angles in degrees, range in m)``) into ``rays`` and ``hidden`` (a hidden layer size or
sizes) into ``layers``, whose first size follows the rays."""

from __future__ import annotations

import argparse
from typing import Any

from gacar.config import LifetimeSettings
from gacar.ga import GAConfig
from gacar.sensors import RaySettings


def expanded(changes: dict[str, Any], layers: tuple[int, ...]) -> dict[str, Any]:
    """``changes`` with the special keys above turned into TrainConfig fields (a copy),
    for a run whose layers are ``layers`` with the default rays."""
    changes = dict(changes)
    population = changes.pop("population", None)
    ga = changes.pop("ga", None)
    lifetime = changes.pop("lifetime", None)
    hidden = changes.pop("hidden", None)
    rays = changes.pop("rays", None)
    inputs = layers[0]
    if rays is not None:
        changes["rays"] = RaySettings(*rays)
        inputs += changes["rays"].count - RaySettings().count
        hidden = layers[1:-1] if hidden is None else hidden
    if population is not None or ga is not None:
        changes["ga"] = GAConfig(
            **{**(ga or {}), **({"population": population} if population else {})}
        )
    if lifetime is not None:
        changes["lifetime"] = LifetimeSettings(**lifetime)
    if hidden is not None:
        sizes = (hidden,) if isinstance(hidden, int) else tuple(hidden)
        changes["layers"] = (inputs, *sizes, 2)
    return changes


class Variants(dict[str, tuple[str, dict[str, Any]]]):
    """Each variant's description and keyword changes, by name."""

    def add(self, name: str, what: str, base: str | None = None, **changes: Any) -> None:
        """Adds a variant: ``base``'s changes (a variant name), then these."""
        inherited = dict(self[base][1]) if base else {}
        self[name] = (f"{base} + {what}" if base else what, {**inherited, **changes})

    def parser(self, description: str) -> argparse.ArgumentParser:
        """A command-line parser with the options every experiment bench takes."""
        parser = argparse.ArgumentParser(description=description)
        parser.add_argument("--variants", nargs="+", default=["default"])
        parser.add_argument("--seeds", type=int, nargs="+", default=[0])
        parser.add_argument("--terrains", type=int, default=30, help="unseen roads per setting")
        parser.add_argument("--list", action="store_true", help="list the variants")
        return parser

    def listed(self, parser: argparse.ArgumentParser, args: argparse.Namespace) -> bool:
        """Whether ``--list`` asked for the variants (then printed); a parser error for
        an unknown variant."""
        if args.list:
            width = max(map(len, self))
            for name, (what, changes) in self.items():
                print(f"{name:>{width}}: {what}  {changes}")
            return True
        unknown = [v for v in args.variants if v not in self]
        if unknown:
            parser.error(f"unknown variants {unknown}; --list shows them")
        return False
