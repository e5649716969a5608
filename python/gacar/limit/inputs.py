"""The arguments of the limit's functions, checked: a ``ValueError`` naming the one that
is not what it must be."""

from __future__ import annotations

from gacar._core import CarConfig
from gacar.terrain import Terrain


def checked_terrain(terrain: object) -> Terrain:
    """``terrain`` when it is a :class:`gacar.Terrain` (a road file's: ``road.terrain``)."""
    if not isinstance(terrain, Terrain):
        raise ValueError(
            f"terrain must be a gacar.Terrain (a road file's is road.terrain), got "
            f"{type(terrain).__name__}"
        )
    return terrain


def checked_car(car: object) -> CarConfig:
    """``car`` when it is a :class:`gacar.CarConfig`; None gives the default car."""
    if car is None:
        return CarConfig()
    if not isinstance(car, CarConfig):
        raise ValueError(f"car must be a gacar.CarConfig or None, got {type(car).__name__}")
    return car
