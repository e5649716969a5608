"""How close to the best possible drive: each road's limit time.

:func:`limit_time` is a provable lower bound of any finishing time on a road
(:mod:`gacar.limit.bound`); :func:`reference_drive` is a minimum-time drive under the
car model's limits (:mod:`gacar.limit.reference`, needs ``pip install "gacar[optimal]"``);
:class:`Planner` drives one through the core (:mod:`gacar.limit.planner`).
"""

from gacar.limit.bound import LowerBound, ShortestPath, limit_time, lower_bound
from gacar.limit.planner import Planner
from gacar.limit.reference import Reference, reference_drive

__all__ = [
    "LowerBound",
    "Planner",
    "Reference",
    "ShortestPath",
    "limit_time",
    "lower_bound",
    "reference_drive",
]
