"""How close to the best possible drive: each road's limit time.

:func:`limit_time` is a provable lower bound of any finishing time on a road
(:mod:`gacar.limit.bound`).
"""

from gacar.limit.bound import LowerBound, ShortestPath, limit_time, lower_bound

__all__ = ["LowerBound", "ShortestPath", "limit_time", "lower_bound"]
