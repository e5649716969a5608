"""A numpy generator's state as plain data: what a run file's records and the paper's
GA's saved state hold of the generator a run draws from, so that a resumed run draws the
numbers the uninterrupted one would have.

numpy gives a PCG64 generator's state with two 128-bit integers, which neither
MessagePack nor JSON holds; :func:`portable_state` writes them as decimal strings,
:func:`numpy_state` reads them back, and :func:`is_portable_state` tells whether
anything read from a file is such a state.
"""

from __future__ import annotations

import numpy as np


def portable_state(rng: np.random.Generator) -> dict:
    """The generator's state with its 128-bit integers as decimal strings, so that
    MessagePack and JSON can hold it."""
    state = rng.bit_generator.state
    return {**state, "state": {k: str(v) for k, v in state["state"].items()}}


def numpy_state(state: dict) -> dict:
    """Inverse of :func:`portable_state`."""
    return {**state, "state": {k: int(v) for k, v in state["state"].items()}}


def is_portable_state(state: object) -> bool:
    """Whether ``state`` is one :func:`portable_state` writes of a PCG64 generator (and
    a generator takes it)."""
    ok = (
        isinstance(state, dict)
        and set(state) == {"bit_generator", "state", "has_uint32", "uinteger"}
        and state["bit_generator"] == "PCG64"
        and isinstance(state["state"], dict)
        and set(state["state"]) == {"state", "inc"}
        and all(_is_u128(v) for v in state["state"].values())
        and int(state["state"]["inc"]) % 2 == 1
        and type(state["has_uint32"]) is int
        and state["has_uint32"] in (0, 1)
        and type(state["uinteger"]) is int
        and 0 <= state["uinteger"] < 2**32
    )
    if not ok:
        return False
    try:
        _PROBE.state = numpy_state(state)  # type: ignore[arg-type]
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError):
        return False
    return True


#: A generator states are tried on (its own state is never used).
_PROBE = np.random.PCG64(0)


def _is_u128(value: object) -> bool:
    """The decimal digits of a number below 2**128, as :func:`portable_state` writes it."""
    return (
        isinstance(value, str)
        and 0 < len(value) <= 39
        and value.isascii()
        and value.isdigit()
        and (value == "0" or value[0] != "0")
        and int(value) < 2**128
    )
