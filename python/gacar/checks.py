"""The type tests behind every argument check: numbers, but never booleans.

``True`` is an ``int`` to Python, and numpy's integers and floats are not ``int`` and
``float``; these predicates say what gacar accepts as a count or a number everywhere.
"""

from __future__ import annotations

import math
from numbers import Integral, Real


def is_whole(value: object) -> bool:
    """An integer (numpy's included), not a bool."""
    return isinstance(value, Integral) and not isinstance(value, bool)


def is_real(value: object) -> bool:
    """A real number (numpy's included), not a bool."""
    return isinstance(value, Real) and not isinstance(value, bool)


def is_finite(value: object) -> bool:
    """A finite real number, not a bool (an integer too large for a float is not)."""
    try:
        return is_real(value) and math.isfinite(value)  # type: ignore[arg-type]
    except OverflowError:
        return False
