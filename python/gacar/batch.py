"""Step-wise control of a batch of cars, for controllers that live outside gacar.

``BatchSim`` puts ``n`` cars on one track in one core world and steps them together with
actions chosen in Python (Gymnasium wrappers, hand-written drivers, other evolution
strategies). Cars never interact, so each car behaves as if it were alone.

**Bounds**, the same here as in the environments (:mod:`gacar.envs`): at most
:data:`MAX_CARS` cars, a track of at most :data:`gacar.simulator.MAX_RAILS` rails, and a
start noise of at most :data:`MAX_POSITION_NOISE` metres and :data:`MAX_HEADING_NOISE`
radians; anything else is a ``ValueError`` naming the value and the cap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gacar import _core
from gacar.checks import is_real, is_whole
from gacar.simulator import check_track, shown

#: Most cars of one batch (``BatchSim(n=)``, a vector env's ``num_envs``): each holds
#: about 1.5 KB of the core's state and costs about 15 µs to make, so this many take
#: 150 MB and a second and a half.
MAX_CARS: int = _core.MAX_CARS
#: Largest position noise of a start (m, a standard deviation): the core's coordinate
#: bound, every rail and checkpoint lying within ±10 km of the origin.
MAX_POSITION_NOISE = 10_000.0
#: Largest heading noise of a start (rad, a standard deviation): one full turn (more is
#: no more random).
MAX_HEADING_NOISE = 2 * math.pi


def check_start_noise(start_noise: object) -> np.ndarray:
    """``start_noise = (position_sigma, heading_sigma)`` as a float64 array ``(2,)``: two
    real numbers from 0 to :data:`MAX_POSITION_NOISE` m and :data:`MAX_HEADING_NOISE`
    rad; anything else is a ``ValueError`` naming the value and the caps."""
    noise = None
    if isinstance(start_noise, np.ndarray) and start_noise.dtype.kind in "iuf":
        noise = start_noise.astype(np.float64)
    elif isinstance(start_noise, tuple | list) and all(is_real(v) for v in start_noise):
        noise = np.array(start_noise, dtype=np.float64)
    caps = np.array([MAX_POSITION_NOISE, MAX_HEADING_NOISE])
    if (
        noise is None
        or noise.shape != (2,)
        or not np.all(np.isfinite(noise))
        or np.any(noise < 0)
        or np.any(noise > caps)
    ):
        raise ValueError(
            "start_noise must be (position_sigma, heading_sigma), two real numbers from 0 "
            f"to {MAX_POSITION_NOISE:g} m and from 0 to {MAX_HEADING_NOISE:.4f} rad (2 pi), "
            f"got {shown(start_noise)}"
        )
    return noise


def jittered_starts(
    start: np.ndarray, noise: np.ndarray, rng: np.random.Generator, count: int
) -> np.ndarray:
    """``count`` poses around ``start = (x, y, heading)``: normal noise of standard
    deviation ``noise[0]`` metres on x and y and ``noise[1]`` radians on the heading."""
    sigma = np.array([noise[0], noise[0], noise[1]], dtype=np.float64)
    return np.asarray(start, dtype=np.float64) + rng.normal(size=(count, 3)) * sigma


class Episodes:
    """Every car's running totals of its episode (checkpoint score, crash and, on roads
    with rules, the reported infractions) and what a step's reward counts, for
    :meth:`BatchSim.step_episodes`.

    A step's reward is ``checkpoint_reward`` times the checkpoint score gained, minus
    ``crash_penalty`` on the step the car crashes, plus ``penalties[k]`` times the
    infractions ``REPORTED_INFRACTIONS[k]`` added (no penalties: a road without rules,
    whose ``info`` reports no infractions).
    """

    def __init__(
        self,
        n: int,
        checkpoint_reward: float,
        crash_penalty: float,
        penalties: Sequence[float] = (),
    ) -> None:
        self._score = np.zeros(n)
        self._crashed = np.zeros(n, dtype=bool)
        self._broken = np.zeros((len(penalties), n))
        self._scoring = (float(checkpoint_reward), float(crash_penalty), list(penalties))

    def start(self, indices: Sequence[int] | np.ndarray) -> None:
        """Cars ``indices`` begin a new episode."""
        self._score[indices] = 0.0
        self._crashed[indices] = False
        self._broken[:, indices] = 0.0

    def core_arguments(self) -> tuple[object, ...]:
        """The totals (changed in place by the core) and the scoring, as the core's
        ``BatchSim.step_episodes`` takes them."""
        return (self._score, self._crashed, self._broken, *self._scoring)


class BatchSim:
    """``n`` cars on ``track``, driven one step of 1/50 s at a time.

    ``start_noise = (position_sigma, heading_sigma)`` (metres, radians) jitters the start
    poses at each reset, drawn from the seed given to :meth:`reset`; with the default
    ``(0, 0)`` every car starts on the track's start pose and the seed changes nothing.
    ``max_time`` (s) stops each car after that long; ``None`` never does.
    """

    def __init__(
        self,
        track: _core.Track,
        n: int,
        car: _core.CarConfig | None = None,
        sensors: _core.SensorConfig | None = None,
        max_time: float | None = None,
        start_noise: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        noise = check_start_noise(start_noise)
        if is_whole(n) and n > MAX_CARS:  # the core refuses fewer than one, and non-integers
            raise ValueError(f"n must be at most {MAX_CARS:,} cars, got {shown(n)}")
        self._core = _core.BatchSim(check_track(track), n, car, sensors, max_time)
        self._track = track
        self._noise = noise
        self._rng = np.random.default_rng()

    @property
    def n(self) -> int:
        """Number of cars."""
        return self._core.n

    @property
    def track(self) -> _core.Track:
        """The track."""
        return self._track

    def reset(
        self,
        seed: int | None = None,
        indices: Sequence[int] | None = None,
        starts: np.ndarray | None = None,
    ) -> np.ndarray:
        """Puts all cars (or those in ``indices``) back at the start, or at the given
        ``starts`` poses ``(k, 3)``; returns the observations of all cars, float32
        ``(n, inputs)``. A seed reseeds the start noise (unused with explicit starts)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        count = self.n if indices is None else len(indices)
        index_list = None if indices is None else np.asarray(indices).reshape(-1).tolist()
        return self._core.reset(self._starts(starts, count), index_list)

    def step(
        self,
        actions: np.ndarray,
        restarts: Sequence[int] | np.ndarray = (),
        starts: np.ndarray | None = None,
    ) -> tuple[np.ndarray, _core.Measurements, np.ndarray]:
        """Advances every running car with ``actions (n, 2)`` (throttle, steer in [-1, 1]),
        then restarts the stopped cars ``restarts`` as :meth:`reset` does, in one call; returns
        ``(observations, measurements, done)``. Other stopped cars stay where they stopped."""
        restart_list = np.asarray(restarts).reshape(-1).tolist()
        return self._core.step(actions, restart_list, self._starts(starts, len(restart_list)))

    def step_episodes(
        self,
        actions: np.ndarray,
        episodes: Episodes,
        restarts: Sequence[int] | np.ndarray = (),
        starts: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """:meth:`step`, for Gymnasium's environments: returns every car's transition,
        ``(observations, rewards, terminated, truncated, info)``, computed in the core from
        its measurements and ``episodes``' running totals, which move on to this step's
        (the cars ``restarts`` begin new episodes). ``info`` holds ``(n,)`` float64 arrays:
        ``checkpoint_score``, ``progress``, ``finish_time`` (``inf`` until reached) and, on
        roads with rules, the :data:`gacar.rules.REPORTED_INFRACTIONS`."""
        restart_list = np.asarray(restarts).reshape(-1).tolist()
        starts = self._starts(starts, len(restart_list))
        return self._core.step_episodes(actions, restart_list, starts, *episodes.core_arguments())

    def _starts(self, starts: np.ndarray | None, count: int) -> np.ndarray | None:
        """``starts``, or ``count`` start poses jittered by the start noise (``None``, the
        track's start, without noise or cars)."""
        if starts is None and count and np.any(self._noise > 0):
            return jittered_starts(self._track.start, self._noise, self._rng, count)
        return starts

    def observe(self) -> np.ndarray:
        """Observations of all cars, float32 ``(n, inputs)`` in [0, 1]."""
        return self._core.observe()

    def clock(self) -> np.ndarray:
        """Each car's time since its start (s, float64 ``(n,)``): the clock its road's
        lights and pedestrians run on; a stopped car's clock stops with it."""
        return self._core.measurements().alive_time

    def poses(self) -> np.ndarray:
        """Poses ``(n, 3)``: x, y (m) and heading (rad)."""
        return self._core.poses()

    def ray_lengths(self) -> np.ndarray:
        """Sensor ray lengths in metres ``(n, rays)``."""
        return self._core.ray_lengths()
