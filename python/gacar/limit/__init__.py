"""How close to the best possible drive: each road's limit time.

:func:`limit_time` is a provable lower bound of any finishing time on a road
(:mod:`gacar.limit.bound`); :func:`reference_drive` is a minimum-time drive under the
car model's limits (:mod:`gacar.limit.reference`, needs ``pip install "gacar[optimal]"``).
"""

from gacar.limit.bound import LowerBound, ShortestPath, limit_time, lower_bound
from gacar.limit.reference import Reference, reference_drive

__all__ = [
    "LowerBound",
    "Reference",
    "ShortestPath",
    "limit_time",
    "lower_bound",
    "reference_drive",
]
