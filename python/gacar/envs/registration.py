"""Registers gacar's environment ids with Gymnasium, when Gymnasium is installed.

``import gacar`` calls :func:`register_envs`, so ``gymnasium.make("gacar/Track-v0")`` and
``gymnasium.make_vec("gacar/Track-v0", num_envs=N, vectorization_mode="vector_entry_point")``
work right after it. Gymnasium is the optional extra ``gacar[gym]``: without it this is a
no-op, and the rest of gacar works as before.
"""

from __future__ import annotations

#: The one-car track environment; its ``vector_entry_point`` steps N cars in one world.
TRACK_ENV_ID = "gacar/Track-v0"


def register_envs() -> None:
    """Registers :data:`TRACK_ENV_ID` if Gymnasium is importable; safe to call repeatedly.

    Entry points are given as strings, so registering imports neither the environments nor
    matplotlib; they load on the first ``make``.
    """
    try:
        import gymnasium
    except ImportError:
        return
    if TRACK_ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=TRACK_ENV_ID,
        entry_point="gacar.envs.track_env:TrackEnv",
        vector_entry_point="gacar.envs.vector_env:TrackVectorEnv",
    )
