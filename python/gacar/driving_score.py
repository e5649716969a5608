"""The driving score of a drive on a road with rules, in the form of the CARLA
leaderboard's: route completion times a penalty factor for each infraction, times a
speed-compliance factor.

* Route completion is the share of the road's checkpoints passed (gacar's progress).
* Penalties, CARLA Leaderboard 2.x (evaluation v2.1, ``statistics_manager.py``): each
  pedestrian hit times :data:`PEDESTRIAN_PENALTY` (0.50), each red light run times
  :data:`RED_LIGHT_PENALTY` (0.70), each stop sign run times :data:`STOP_SIGN_PENALTY`
  (0.80).
* Speed compliance is gacar's: the share of the drive's time spent within the speed
  limit plus its tolerance, ``1 - speeding_time / alive_time`` — nuPlan scores over-speed
  against the lane's limit as one term of its closed-loop score; here it multiplies, so
  a car that speeds all the way scores 0 however far it gets.
"""

from __future__ import annotations

import numpy as np

#: CARLA Leaderboard 2.x penalty factors (per infraction).
PEDESTRIAN_PENALTY = 0.50
RED_LIGHT_PENALTY = 0.70
STOP_SIGN_PENALTY = 0.80


def driving_score(
    progress: np.ndarray | float,
    pedestrians_hit: np.ndarray | int,
    red_lights: np.ndarray | int,
    stop_signs: np.ndarray | int,
    speeding_time: np.ndarray | float,
    alive_time: np.ndarray | float,
) -> np.ndarray:
    """The driving score of each drive (arrays broadcast together), in [0, 1]."""
    alive = np.asarray(alive_time, dtype=float)
    compliance = np.where(
        alive > 0, 1.0 - np.asarray(speeding_time, dtype=float) / np.where(alive > 0, alive, 1), 1.0
    )
    penalty = (
        PEDESTRIAN_PENALTY ** np.asarray(pedestrians_hit, dtype=float)
        * RED_LIGHT_PENALTY ** np.asarray(red_lights, dtype=float)
        * STOP_SIGN_PENALTY ** np.asarray(stop_signs, dtype=float)
    )
    return np.asarray(progress, dtype=float) * penalty * np.clip(compliance, 0.0, 1.0)
