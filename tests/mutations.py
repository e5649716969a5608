"""Edits of decoded documents (run records, terrains, states) for tests of what a loader
refuses."""

from __future__ import annotations

from collections.abc import Callable

#: An edit of a decoded document, in place; returns the document.
Mutation = Callable[[dict], object]


def set_at(path: tuple[object, ...], value: object) -> Mutation:
    """A mutation that sets ``data[path...] = value``."""

    def mutate(data: dict) -> dict:
        target = data
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
        return data

    return mutate
