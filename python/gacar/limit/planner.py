"""A planner that drives a reference through the core: :class:`Planner`.

The reference (:mod:`gacar.limit.reference`) is a plan in continuous time; what it is
worth in gacar's physics is the time a car takes following it in the simulator, with
the commands every car has (steps of 1/127). The planner is a tracking controller:

* **Steering**: the reference's curvature one step ahead, corrected by the lateral and
  heading errors from the nearest point of the reference's path (a linear
  path-following law, critically damped over :data:`TRACKING_LENGTH` m plus
  :data:`TRACKING_TIME` s of travel), turned into a steering angle through the bicycle
  model (``tan(angle) = curvature x wheelbase``).
* **Speed**: the reference's speed one step ahead, reached in one step by inverting the
  core's speed law (engine or brake, drag and rolling resistance), and never faster than
  the grip allows on the curvature commanded.
"""

from __future__ import annotations

import math

import numpy as np

from gacar._core import COMMAND_LEVELS, STEPS_PER_SECOND, CarConfig
from gacar.limit.inputs import checked_car
from gacar.limit.reference import Reference

#: The tracking law's length scale (m), and its growth with speed (s).
TRACKING_LENGTH = 3.0
TRACKING_TIME = 0.15
#: How far ahead of the car's projection (m, beyond one step's travel) the speed target
#: is read, so that a car at rest is asked to move off.
SPEED_LEAD = 0.1
#: Reference points searched behind and ahead of the last match.
_WINDOW = (2, 40)


def quantised(command: np.ndarray) -> np.ndarray:
    """Commands clamped to [-1, 1] in the core's steps of ``1 / COMMAND_LEVELS``."""
    return (np.round(np.clip(command, -1.0, 1.0) * COMMAND_LEVELS) / COMMAND_LEVELS).astype(
        np.float32
    )


class Planner:
    """Drives ``car`` along ``reference``: call it with the car's pose ``(x, y,
    heading)`` and speed (m/s) each step for its ``(throttle, steer)`` (see the module
    docstring). It keeps the last matched point, so one planner drives one car."""

    def __init__(self, reference: Reference, car: CarConfig | None = None) -> None:
        if not isinstance(reference, Reference):
            raise ValueError(
                f"reference must be a gacar.limit.Reference (gacar.reference_drive's), got "
                f"{type(reference).__name__}"
            )
        self.reference = reference
        self.car = checked_car(car)
        self._points = reference.points
        self._distance = reference.distance
        self._heading = reference.heading
        # The square of the speed runs linearly between stations (a constant acceleration).
        self._speed_squared = reference.speed**2
        self._curvature = np.append(reference.curvature, reference.curvature[-1])
        self._index = 0

    def __call__(self, pose: np.ndarray, speed: float) -> np.ndarray:
        """The command ``(throttle, steer)`` (float32, in steps of 1/127) for a car at
        ``pose`` moving at ``speed``."""
        car, dt = self.car, 1.0 / STEPS_PER_SECOND
        where, lateral, heading_error = self._match(np.asarray(pose, dtype=float))
        ahead = where + speed * dt
        length = TRACKING_LENGTH + TRACKING_TIME * speed
        curvature = (
            self._at(self._curvature, ahead) - 2 * heading_error / length - lateral / length**2
        )
        steer = -math.atan(curvature * car.wheelbase) / car.max_steer_angle
        target = math.sqrt(self._at(self._speed_squared, ahead + SPEED_LEAD))
        drag = car.engine_accel * speed * abs(speed) / car.top_speed**2
        accel = (target - speed) / dt + drag + (car.rolling_resistance if speed > 0 else 0.0)
        throttle = accel / (car.engine_accel if accel >= 0 else car.brake_accel)
        return quantised(np.array([throttle, steer]))

    def _match(self, pose: np.ndarray) -> tuple[float, float, float]:
        """The distance along the reference of the point nearest the car, the car's
        offset from it (m, + left) and its heading less the reference's (rad)."""
        behind, ahead = _WINDOW
        low = max(self._index - behind, 0)
        high = min(self._index + ahead, len(self._points) - 1)
        a, b = self._points[low:high], self._points[low + 1 : high + 1]
        edge = b - a
        u = np.clip(
            np.einsum("ij,ij->i", pose[:2] - a, edge) / np.einsum("ij,ij->i", edge, edge), 0, 1
        )
        gaps = np.linalg.norm(a + edge * u[:, None] - pose[:2], axis=1)
        best = int(np.argmin(gaps))
        self._index = low + best
        i, t = self._index, float(u[best])
        tangent = edge[best] / np.linalg.norm(edge[best])
        offset = pose[:2] - (a[best] + edge[best] * t)
        lateral = float(tangent[0] * offset[1] - tangent[1] * offset[0])
        heading = self._heading[i] + t * (self._heading[i + 1] - self._heading[i])
        error = (pose[2] - heading + math.pi) % (2 * math.pi) - math.pi
        return (
            float(self._distance[i] + t * (self._distance[i + 1] - self._distance[i])),
            lateral,
            error,
        )

    def _at(self, values: np.ndarray, distance: float) -> float:
        """``values`` (one per reference point) at ``distance`` along the path."""
        return float(np.interp(distance, self._distance, values))
