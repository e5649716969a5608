"""N cars of ``gacar/Track-v0`` in one core world, stepped in one call.

``gymnasium.make_vec("gacar/Track-v0", num_envs=N, vectorization_mode="vector_entry_point")``
builds a :class:`TrackVectorEnv`: one :class:`gacar.BatchSim` holds all N cars, so a step is
a single call into the Rust core instead of N Python environments. Cars never touch each
other, so each sub-env behaves exactly like its own :class:`~gacar.envs.track_env.TrackEnv`.

* **One terrain for all cars**: a core world holds one track. With a fixed ``terrain``
  (seed, Terrain or Track) sub-env ``i`` after ``reset(seed=s)`` gives the same
  transitions as ``TrackEnv`` after ``reset(seed=s + i)``, autoresets included (the
  convention of Gymnasium's ``SyncVectorEnv``). With ``terrain=None`` each ``reset()``
  draws one new terrain for all cars from the vector env's ``np_random``; autoresets keep it.
* **Autoreset** is Gymnasium's default, ``AutoresetMode.NEXT_STEP``: the step after a
  sub-env terminates or truncates resets it, returning its first observation with reward
  0, not terminated, not truncated and the start ``info``; its action in that step is
  ignored.
* **info** holds each key of the single env's info as an ``(N,)`` array, with the boolean
  ``_key`` mask beside it (all True), as ``SyncVectorEnv`` gives it.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from gacar import _core
from gacar.batch import MAX_CARS
from gacar.envs.render import TopDownRenderer
from gacar.envs.track_env import (
    EnvSettings,
    checked_actions,
    renderer_for,
    start_cars,
    start_poses,
)
from gacar.simulator import check_count
from gacar.terrain import Terrain


class TrackVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """``num_envs`` cars on one road (1 to :data:`gacar.batch.MAX_CARS`); options as
    :class:`~gacar.envs.track_env.EnvSettings`.

    ``render_mode="rgb_array"`` makes :meth:`render` return one top-down frame per sub-env
    (with ``render_camera="follow"`` each centred on its sub-env's car). There is no
    ``"human"`` mode for N cars: a :class:`~gacar.envs.track_env.TrackEnv` shows one.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": _core.STEPS_PER_SECOND,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **settings: Any):
        check_count("num_envs", num_envs, 1, MAX_CARS)  # one car of one batch each
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.settings = EnvSettings(**settings)
        self.single_observation_space, self.single_action_space = self.settings.spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._fixed_track = self.settings.fixed_track()
        self._episode = self._fixed_track
        episode = self._episode
        self._sim = None if episode is None else self.settings.batch_sim(episode, num_envs)
        self._episodes = self.settings.episodes(self.num_envs)
        self._generators: list[np.random.Generator] = []
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        #: The ``_key`` mask of every info key, copied for each (a copy costs a third of
        #: making one).
        self._everyone = np.ones(self.num_envs, dtype=bool)
        self._renderer: TopDownRenderer | None = None

    @property
    def track(self) -> _core.Track | None:
        """The track all cars drive (``None`` before the first reset when ``terrain=None``)."""
        return None if self._episode is None else self._episode.track

    @property
    def terrain(self) -> Terrain | None:
        """The terrain that track was made from (``None`` for a given ``Track``, or before
        the first reset when ``terrain=None``)."""
        return None if self._episode is None else self._episode.terrain

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Restarts every sub-env; ``seed`` seeds sub-env ``i`` with ``seed + i`` (and the
        terrain draw with ``seed``); ``options`` unused."""
        super().reset(seed=seed)
        if seed is not None:
            self._generators = [seeding.np_random(seed + i)[0] for i in range(self.num_envs)]
        elif not self._generators:
            self._generators = [seeding.np_random()[0] for _ in range(self.num_envs)]
        if self._fixed_track is None:
            self._episode = self.settings.draw_track(self.np_random)
            self._sim = self.settings.batch_sim(self._episode, self.num_envs)
            self._renderer = None
        assert self._sim is not None
        every = np.arange(self.num_envs)
        observations = start_cars(self._sim, every, self._generators, self.settings.start_noise)
        self._episodes.start(every)
        self._autoreset[:] = False
        start = self.settings.start_info()
        info = {key: np.full(self.num_envs, value) for key, value in start.items()}
        return observations, self._with_masks(info)

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Drives every running car 1/50 s with its row of ``actions (N, 2)`` and restarts
        the sub-envs that ended in the previous step."""
        if self._sim is None or self._episode is None:
            raise ResetNeeded("call reset() before step()")
        checked = checked_actions(actions, (self.num_envs, 2))
        restarting = self._autoreset.nonzero()[0]
        generators = [self._generators[i] for i in restarting]
        starts = start_poses(self._sim, generators, self.settings.start_noise)
        step = self._sim.step_episodes(checked, self._episodes, restarting, starts)
        observations, rewards, terminated, truncated, info = step
        self._autoreset = terminated | truncated
        return observations, rewards, terminated, truncated, self._with_masks(info)

    def _with_masks(self, info: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``info`` with Gymnasium's ``_key`` masks: every sub-env has every key."""
        masks = {f"_{key}": self._everyone.copy() for key in info}
        return {**info, **masks}

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``(S, S, 3)`` uint8 frame per sub-env for ``render_mode="rgb_array"``."""
        renderer = renderer_for(self)
        if renderer is None:
            return None
        poses, rays, clock = self._sim.poses(), self._sim.ray_lengths(), self._sim.clock()
        return tuple(
            renderer.frame(p, r, float(t)) for p, r, t in zip(poses, rays, clock, strict=True)
        )

    def close_extras(self, **kwargs: Any) -> None:
        """Lets go of the renderer's figure."""
        self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        """Pickles everything but the renderer, which is made again on the next render."""
        return {**self.__dict__, "_renderer": None}
