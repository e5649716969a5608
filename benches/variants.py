"""The keyword changes of a training variant, as the experiment benches write them
(``benches/rules_training.py``, ``benches/limit_gap.py``), turned into
:class:`gacar.TrainConfig` fields: ``population`` and ``ga`` (a dict of GAConfig fields)
into ``ga``, ``lifetime`` (a dict of LifetimeSettings fields) into ``lifetime``, ``hidden``
(a hidden layer size or sizes) into ``layers`` for networks of ``inputs`` inputs."""

from __future__ import annotations

from typing import Any

from gacar.config import LifetimeSettings
from gacar.ga import GAConfig


def expanded(changes: dict[str, Any], inputs: int) -> dict[str, Any]:
    """``changes`` with the special keys above turned into TrainConfig fields (a copy)."""
    changes = dict(changes)
    population = changes.pop("population", None)
    ga = changes.pop("ga", None)
    lifetime = changes.pop("lifetime", None)
    hidden = changes.pop("hidden", None)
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
