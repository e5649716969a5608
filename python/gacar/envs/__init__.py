"""Gymnasium environments on gacar roads (optional extra ``gacar[gym]``).

* :class:`TrackEnv` (id ``gacar/Track-v0``): one car, for RL libraries and controllers
  written by hand.
* :class:`TrackVectorEnv` (the id's ``vector_entry_point``): N cars stepped in one core
  world in one call, all on one terrain.
* :class:`EnvSettings`: the options both take.

Importing this package does not import Gymnasium; the classes load on first use, so that
``import gacar`` works without the extra.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from gacar.envs.registration import TRACK_ENV_ID, register_envs
from gacar.errors import install_hint

if TYPE_CHECKING:
    from gacar.envs.track_env import EnvSettings, TrackEnv
    from gacar.envs.vector_env import TrackVectorEnv

__all__ = ["TRACK_ENV_ID", "EnvSettings", "TrackEnv", "TrackVectorEnv", "register_envs"]

_LAZY = {
    "EnvSettings": "gacar.envs.track_env",
    "TrackEnv": "gacar.envs.track_env",
    "TrackVectorEnv": "gacar.envs.vector_env",
}


def __getattr__(name: str) -> Any:
    """Imports the environment classes (and with them Gymnasium) on first access."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    try:
        module = importlib.import_module(_LAZY[name])
    except ModuleNotFoundError as error:
        if error.name != "gymnasium":
            raise
        raise ImportError(f"gacar.envs.{name} needs Gymnasium: {install_hint('gym')}") from error
    return getattr(module, name)
