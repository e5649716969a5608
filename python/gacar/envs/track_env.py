"""``gacar/Track-v0``: one car on a gacar road, as a Gymnasium environment.

* **Observation** ``Box(0, 1, (6,), float32)``: the five ray distances over the sensor
  range (right to left) and the speed over the top speed, as the core feeds them to the
  evolved networks (one value a ray of ``rays``, a :class:`gacar.sensors.RaySettings`,
  say 8 of 7 rays: a network file's ``network.rays`` for its network to drive; or of
  the core ``sensors`` given).
* **Action** ``Box(-1, 1, (2,), float32)``: throttle and steer (+ = forward / right). The
  core clamps values outside [-1, 1]; NaN, infinity or a wrong shape raise ``ValueError``.
* **Reward** of a step: ``checkpoint_reward`` times the checkpoint score gained in the
  step, minus ``crash_penalty`` on the step the car touches a rail.
* **Ends**: ``terminated`` on a crash or at the finish, ``truncated`` when the lifetime
  ``max_time`` runs out.
* **info** (reset and step): ``checkpoint_score`` so far, ``progress`` (share of the
  checkpoints passed) and ``finish_time`` (s to the finish; ``inf`` until it is reached,
  where the core says NaN: NaN never equals itself, so two equal infos would compare
  unequal, in Gymnasium's determinism checks among others).
* **Roads with rules** (``rules=gacar.RuleSettings()``, or a ``gacar.Track`` made with
  rules, as ``gacar.load_road(FILE)`` gives one): every road carries its rules, the
  observation has the rule channels too (13 values:
  ``gacar.rules.rule_sensors``), ``info`` the episode's infractions so far
  (``red_lights``, ``stop_signs``, ``pedestrians_hit``, ``speeding_time``) and a step's
  reward loses :data:`gacar.fitness.RULE_PENALTIES` times the infractions the step
  added (a pedestrian hit also ends the episode, as a crash).
* **Rendering**: ``render_mode="rgb_array"`` frames from above, ``render_size`` pixels
  a side, of the whole track (``render_camera="track"``, the default) or of
  ``render_view`` metres around the car (``render_camera="follow"``: the car to scale,
  its rays whole, each ending in a dot where it hits, the car's own rays in either);
  ``render_mode="human"`` shows
  them in a window, in real time, where there is a display (a warning saying so where
  there is none).

The road is chosen by ``terrain``: a seed (default 0) for one generated terrain used in
every episode; ``None`` for a new terrain every episode, its seed drawn from the env's
``np_random`` so that ``reset(seed=...)`` reproduces it; a :class:`~gacar.terrain.Terrain`;
or a :class:`gacar.Track`, used as given (its ``finish`` included). A generated terrain's
episode ends at the end of the road, not at the mid-track finish line of the paper's
"efficiency" mode.

This module also holds what the vector environment shares with the single one
(:class:`EnvSettings`, :class:`EpisodeTrack`), so that both compute transitions with the
same code: :meth:`gacar.BatchSim.step_episodes`, rewards and episode ends computed in the
core's step from the running totals of :class:`gacar.batch.Episodes`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from gacar import _core
from gacar.batch import BatchSim, Episodes, check_start_noise, jittered_starts
from gacar.checks import is_finite, is_whole
from gacar.envs.registration import TRACK_ENV_ID
from gacar.envs.render import (
    TopDownRenderer,
    check_camera,
    check_render_size,
    check_view,
    follow_view,
)
from gacar.envs.window import FrameWindow
from gacar.fitness import CRASH_PENALTY, RULE_PENALTIES
from gacar.rules import REPORTED_INFRACTIONS, RuleSettings, road_track, rule_sensors
from gacar.sensors import RaySettings
from gacar.simulator import shown
from gacar.terrain import (
    DEFAULT_CANDIDATES,
    DEFAULT_ROADS,
    DEFAULT_STRAIGHT_RATIO,
    Terrain,
    generate_terrain,
)

#: How many seeds a per-episode terrain tries before giving up (a seed fails when none of
#: its candidate roads is free of overlaps: with the defaults, practically never).
TERRAIN_TRIES = 20

#: ``info`` right after a reset, before any step.
START_INFO: dict[str, float] = {
    "checkpoint_score": 0.0,
    "progress": 0.0,
    "finish_time": math.inf,
}


#: The infractions ``info`` carries on roads with rules, none right after a reset.
RULE_START_INFO: dict[str, float] = dict.fromkeys(REPORTED_INFRACTIONS, 0.0)


@dataclass(frozen=True)
class EpisodeTrack:
    """What an episode drives: its track (:class:`gacar.Track`, any rules on it) and, when
    it was made from a terrain, that terrain (drawn by the renderer)."""

    track: _core.Track
    terrain: Terrain | None = None

    @classmethod
    def of_terrain(cls, terrain: Terrain, rules: RuleSettings | None = None) -> EpisodeTrack:
        """``terrain`` as a track whose last checkpoint ends the episode, with the rules
        ``rules`` draw for it (None: none)."""
        return cls(road_track(terrain, rules), terrain)


@dataclass(frozen=True)
class EnvSettings:
    """Options of :class:`TrackEnv` and :class:`~gacar.envs.vector_env.TrackVectorEnv`,
    given to either as keyword arguments (``gymnasium.make(id, **settings)``).

    Attributes:
        terrain: the road: a terrain seed (fixed terrain), ``None`` (a new terrain per
            episode; the vector env draws one per ``reset()`` for all its cars), a
            ``Terrain`` or a ``gacar.Track``.
        roads, straight_ratio, candidates: settings of generated terrains (see
            :func:`gacar.terrain.generate_terrain`); the paper's defaults. 5000
            candidates take about 10 ms, small beside an episode, so per-episode terrains
            use them too.
        max_time: the car's lifetime in seconds (the episode is truncated after it);
            ``None`` never truncates. A careful driver needs about 57 s for a default
            20-tile road; 90 s leaves room for slower ones.
        checkpoint_reward: reward per point of checkpoint score gained.
        crash_penalty: subtracted on the crash step; the default is the fitness modes'
            :data:`gacar.fitness.CRASH_PENALTY`, one turn's apex checkpoint.
        start_noise: ``(position_sigma, heading_sigma)`` (m, rad) jitter of the start pose
            at each reset, drawn from the episode's ``np_random``; none by default; at most
            :data:`gacar.batch.MAX_POSITION_NOISE` m and
            :data:`gacar.batch.MAX_HEADING_NOISE` rad.
        car, sensors: core settings (defaults: the paper's car and five rays).
        rays: the cars' rays (:class:`gacar.sensors.RaySettings`: angles in degrees and
            range), with the rule channels on roads with rules, as a run of these rays
            senses them (a network file's ``network.rays``); None: the paper's five 40 m
            rays. Give either ``rays`` or ``sensors``, not both.
        render_size: side of the square frames (``rgb_array`` and the ``human``
            window), pixels, 32 to :data:`gacar.envs.render.MAX_RENDER_SIZE`.
        render_camera: what a frame shows: ``"track"`` (default) the whole track, the
            car a few pixels long in a ring; ``"follow"`` a square of ``render_view``
            metres around the car, north up, the car drawn to scale and its rays whole.
        render_view: side of the follow camera's square, metres, from
            :data:`gacar.envs.render.MIN_VIEW` to :data:`~gacar.envs.render.MAX_VIEW`;
            None (the default): :func:`gacar.envs.render.follow_view` of the rays'
            range, 100 m for rays of 40 m (a 4.4 m car 22 pixels long in a
            512-pixel frame) and wider for longer rays, so that they show whole.
        rules: road rules drawn on every generated road (:class:`gacar.RuleSettings`;
            None: none); the default sensors then sense them.
    """

    terrain: int | Terrain | _core.Track | None = 0
    roads: int = DEFAULT_ROADS
    straight_ratio: float = DEFAULT_STRAIGHT_RATIO
    candidates: int = DEFAULT_CANDIDATES
    max_time: float | None = 90.0
    checkpoint_reward: float = 1.0
    crash_penalty: float = CRASH_PENALTY
    start_noise: tuple[float, float] = (0.0, 0.0)
    car: _core.CarConfig | None = None
    sensors: _core.SensorConfig | None = None
    render_size: int = 512
    render_camera: str = "track"
    render_view: float | None = None
    rules: RuleSettings | None = None
    rays: RaySettings | None = None

    def __post_init__(self) -> None:
        if not (self.rules is None or isinstance(self.rules, RuleSettings)):
            raise ValueError(f"rules must be gacar.RuleSettings or None, got {shown(self.rules)}")
        if not (self.rays is None or isinstance(self.rays, RaySettings)):
            raise ValueError(
                f"rays must be gacar.sensors.RaySettings or None, got {shown(self.rays)}"
            )
        if self.rays is not None and self.sensors is not None:
            raise ValueError(
                "give rays (the rays of a run, with the rule channels of its roads) or "
                "sensors (the core's SensorConfig as it is), not both"
            )
        t = self.terrain
        if not (t is None or isinstance(t, Terrain | _core.Track) or (is_whole(t) and t >= 0)):
            raise TypeError(
                "terrain must be a seed >= 0, None (a new terrain per episode), a Terrain or a "
                f"gacar.Track, got {t!r}"
            )
        for name in ("checkpoint_reward", "crash_penalty"):
            if not is_finite(getattr(self, name)):
                raise ValueError(f"{name} must be a finite number, got {getattr(self, name)!r}")
        check_start_noise(self.start_noise)  # here, before a per-episode road makes a batch
        check_render_size(self.render_size, "render_size")
        check_camera(self.render_camera, "render_camera")
        if self.render_view is not None:
            check_view(self.render_view, "render_view")

    def fixed_track(self) -> EpisodeTrack | None:
        """The track of every episode, or ``None`` when each episode draws its own."""
        if self.terrain is None:
            return None
        if isinstance(self.terrain, _core.Track):
            return EpisodeTrack(self.terrain)
        if isinstance(self.terrain, Terrain):
            return EpisodeTrack.of_terrain(self.terrain, self.rules)
        return EpisodeTrack.of_terrain(self._generate(int(self.terrain)), self.rules)

    def draw_track(self, rng: np.random.Generator) -> EpisodeTrack:
        """A new terrain from seeds drawn from ``rng``; the next seed when one has no
        overlap-free candidate."""
        for _ in range(TERRAIN_TRIES):
            try:
                return EpisodeTrack.of_terrain(self._generate(int(rng.integers(2**31))), self.rules)
            except ValueError as error:
                failure = error
        raise ValueError(
            f"no terrain in {TERRAIN_TRIES} seeds with roads={self.roads}, "
            f"straight_ratio={self.straight_ratio}, candidates={self.candidates}: {failure}"
        ) from failure

    def _generate(self, seed: int) -> Terrain:
        """The terrain of ``seed`` with these road settings."""
        return generate_terrain(
            seed=seed,
            roads=self.roads,
            straight_ratio=self.straight_ratio,
            candidates=self.candidates,
        )

    @property
    def ruled(self) -> bool:
        """Whether the roads have rules: drawn by ``rules``, or on a given ``Track``."""
        given = isinstance(self.terrain, _core.Track) and self.terrain.rules is not None
        return self.rules is not None or given

    @property
    def car_sensors(self) -> _core.SensorConfig:
        """The cars' sensors: ``sensors``, or those of ``rays`` (the paper's five if
        None), with the rule channels on roads with rules."""
        return self.sensors or rule_sensors(self.ruled, self.rays)

    def batch_sim(self, episode: EpisodeTrack, n: int) -> BatchSim:
        """``n`` cars on ``episode``'s track with these car, sensor, lifetime and start
        settings."""
        track = episode.track
        return BatchSim(track, n, self.car, self.car_sensors, self.max_time, self.start_noise)

    def start_info(self) -> dict[str, float]:
        """``info`` right after a reset: :data:`START_INFO`, and no infraction yet on roads
        with rules."""
        return {**START_INFO, **RULE_START_INFO} if self.ruled else START_INFO

    def episodes(self, n: int) -> Episodes:
        """The reward and episode-end keeper of ``n`` cars with these settings."""
        penalties = [RULE_PENALTIES[name] for name in REPORTED_INFRACTIONS] if self.ruled else []
        return Episodes(n, self.checkpoint_reward, self.crash_penalty, penalties)

    def renderer(self, episode: EpisodeTrack) -> TopDownRenderer:
        """Draws cars with these car and sensor settings on ``episode``'s track: their
        rays as they sense, the follow camera ``render_view`` metres wide (None: wide
        enough for the rays, :func:`gacar.envs.render.follow_view`)."""
        sensors = self.car_sensors
        view = self.render_view
        return TopDownRenderer(
            episode.track,
            episode.terrain,
            size=self.render_size,
            car=self.car,
            sensors=sensors,
            camera=self.render_camera,
            view=follow_view(sensors.range) if view is None else view,
        )

    def spaces(self) -> tuple[spaces.Box, spaces.Box]:
        """Observation and action space of one car."""
        observation = spaces.Box(0.0, 1.0, (self.car_sensors.inputs,), np.float32)
        action = spaces.Box(-1.0, 1.0, (2,), np.float32)
        return observation, action


def renderer_for(env: Any) -> TopDownRenderer | None:
    """The renderer of a :class:`TrackEnv` or vector env, made on first use; ``None``
    (with Gymnasium's warning) when the env has no render mode."""
    if env.render_mode is None:
        gym.logger.warn(
            "render() was called without a render mode; make the env with "
            'render_mode="rgb_array" (or "human" for a window)'
        )
        return None
    if env._sim is None or env._episode is None:
        raise ResetNeeded("call reset() before render()")
    if env._renderer is None:
        env._renderer = env.settings.renderer(env._episode)
    return env._renderer


def start_poses(
    sim: BatchSim, generators: Sequence[np.random.Generator], start_noise: tuple[float, float]
) -> np.ndarray | None:
    """Start poses ``(k, 3)`` for the cars whose episode generators are ``generators``, each
    jittered from its own generator so that a car's start does not depend on which others
    restart with it; ``None`` (the track's start) without start noise or cars."""
    if not any(start_noise) or not generators:
        return None
    noise = np.asarray(start_noise, dtype=np.float64)
    return np.concatenate([jittered_starts(sim.track.start, noise, rng, 1) for rng in generators])


def start_cars(
    sim: BatchSim,
    indices: Sequence[int],
    generators: Sequence[np.random.Generator],
    start_noise: tuple[float, float],
) -> np.ndarray:
    """Puts cars ``indices`` back at the start (:func:`start_poses`); returns the
    observations of all cars."""
    return sim.reset(indices=list(indices), starts=start_poses(sim, generators, start_noise))


def checked_actions(actions: object, shape: tuple[int, ...]) -> np.ndarray:
    """``actions`` as a float64 array of ``shape`` (rows of throttle, steer), or a
    ``ValueError`` that says what is wrong with them: real numbers only, as the core
    takes them (a complex number is refused, never taken as its real part; booleans and
    strings too)."""
    try:
        raw = np.asarray(actions)
        if raw.dtype.kind not in "iufO":
            raise TypeError(f"{raw.dtype} values")
        values = raw.astype(np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"actions must be numbers (throttle, steer: real, not complex) of shape {shape}, "
            f"got {shown(actions)}"
        ) from error
    if values.shape != shape:
        raise ValueError(
            f"actions must have shape {shape} (throttle, steer), got shape {values.shape}"
        )
    if not np.isfinite(values).all():
        bad = ~np.isfinite(values)
        where = "" if values.ndim == 1 else f" in sub-env {int(np.argwhere(bad)[0, 0])}"
        raise ValueError(f"actions must be finite, got {values[bad][0]}{where}")
    return values


class TrackEnv(gym.Env[np.ndarray, np.ndarray]):
    """One car on a gacar road; see the module docstring and :class:`EnvSettings`.

    ``render_mode="rgb_array"`` makes :meth:`render` return a top-down ``(S, S, 3)``
    uint8 frame of the track, the car and its rays (``S`` is ``render_size``), through
    the ``render_camera``: the whole track, or ``"follow"``, ``render_view`` metres
    around the car, drawn to scale. ``render_mode="human"`` shows those frames in a
    window (matplotlib's; :mod:`gacar.envs.window`) at every reset and step, in real
    time; where there is no display to open it on, making the env warns so
    (:class:`gacar.errors.GacarWarning`) and nothing is drawn.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["human", "rgb_array"],
        "render_fps": _core.STEPS_PER_SECOND,
    }

    def __init__(self, render_mode: str | None = None, **settings: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.settings = EnvSettings(**settings)
        self.observation_space, self.action_space = self.settings.spaces()
        self._fixed_track = self.settings.fixed_track()
        self._episode = self._fixed_track
        self._sim = None if self._episode is None else self.settings.batch_sim(self._episode, 1)
        self._episodes = self.settings.episodes(1)
        self._renderer: TopDownRenderer | None = None
        self._window = self._open_window() if render_mode == "human" else None

    @property
    def track(self) -> _core.Track | None:
        """The track of the current episode (``None`` before the first reset of an env that
        draws a terrain per episode)."""
        return None if self._episode is None else self._episode.track

    @property
    def terrain(self) -> Terrain | None:
        """The terrain the current episode's track was made from (``None`` for a given
        ``Track``, or before the first reset of an env that draws a terrain per episode)."""
        return None if self._episode is None else self._episode.terrain

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, float]]:
        """Starts an episode: a new terrain first if ``terrain=None``; ``options`` unused."""
        super().reset(seed=seed)
        if self._fixed_track is None:
            self._episode = self.settings.draw_track(self.np_random)
            self._sim = self.settings.batch_sim(self._episode, 1)
            self._renderer = None
        assert self._sim is not None
        observations = start_cars(self._sim, [0], [self.np_random], self.settings.start_noise)
        self._episodes.start([0])
        if self.render_mode == "human":
            self.render()
        return observations[0], dict(self.settings.start_info())

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, float]]:
        """Drives 1/50 s with ``action`` (throttle, steer)."""
        if self._sim is None or self._episode is None:
            raise ResetNeeded("call reset() before step()")
        actions = checked_actions(action, (2,))[np.newaxis]
        step = self._sim.step_episodes(actions, self._episodes)
        observations, rewards, terminated, truncated, values = step
        info = {key: float(value[0]) for key, value in values.items()}
        if self.render_mode == "human":
            self.render()
        return observations[0], float(rewards[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self) -> np.ndarray | None:
        """The current frame for ``render_mode="rgb_array"``; for ``"human"`` the frame
        shown in the window, returning ``None`` (Gymnasium's convention: reset and step
        call it); ``None`` (with a warning) without a render mode."""
        renderer = renderer_for(self)
        if renderer is None:
            return None
        if self.render_mode == "rgb_array":
            return self._frame(renderer)
        if self._window is None:  # after unpickling or closing
            self._window = self._open_window()
        if self._window.is_open:  # not without a display, nor once the user closed it
            self._window.show(self._frame(renderer))
        return None

    def _frame(self, renderer: TopDownRenderer) -> np.ndarray:
        """The car as it is now, drawn by ``renderer``."""
        assert self._sim is not None
        time = float(self._sim.clock()[0])
        return renderer.frame(self._sim.poses()[0], self._sim.ray_lengths()[0], time)

    def _open_window(self) -> FrameWindow:
        """The window of ``render_mode="human"``."""
        fps = self.metadata["render_fps"]
        return FrameWindow(self.settings.render_size, fps, TRACK_ENV_ID)

    def close(self) -> None:
        """Lets go of the renderer's figure and closes the window."""
        self._renderer = None
        if self._window is not None:
            self._window.close()
            self._window = None

    def __getstate__(self) -> dict[str, Any]:
        """Pickles everything but the renderer and the window, made again on the next
        render."""
        return {**self.__dict__, "_renderer": None, "_window": None}
