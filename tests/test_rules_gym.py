"""The Gymnasium environments on roads with rules: the observation grows by the rule
channels, ``info`` carries the infractions, the reward pays for them, and Gymnasium's own
checker, the vector env against single envs and pickling all hold."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
from test_gym import assert_same_step, near, window_backend  # noqa: F401 (a fixture)

import gacar
from gacar.fitness import RULE_PENALTIES
from gacar.test_system import rule_following_driver

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from gacar.envs import TRACK_ENV_ID, register_envs  # noqa: E402

register_envs()

#: Busy roads of a few tiles, so that short episodes meet every rule.
BUSY = gacar.RuleSettings(limit_signs=0.8, lights=0.4, stop_signs=0.4, crossings=1.0,
                          limits=(30.0,))  # fmt: skip
SETTINGS = {"roads": 6, "candidates": 200, "rules": BUSY, "max_time": 60.0}
INFRACTIONS = ("red_lights", "stop_signs", "pedestrians_hit", "speeding_time")


def test_the_env_with_rules_passes_gymnasiums_checker(window_backend):  # noqa: F811
    env = gym.make(TRACK_ENV_ID, render_camera="follow", **SETTINGS)
    assert env.observation_space.shape == (13,)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=3)
    assert obs.shape == (13,) and all(info[name] == 0.0 for name in INFRACTIONS)
    env.close()


def test_the_reward_pays_for_each_infraction_the_step_adds(tmp_path):
    # A straight road of a user's file: a 30 km/h zone from tile 1, a stop sign at tile 3.
    tiles = [{"label": "E", "cell": [k, 0]} for k in range(6)]
    tiles[1]["limit"] = 30
    tiles[3]["stop"] = "stop"
    path = tmp_path / "road.json"
    path.write_text(json.dumps({"format": "gacar-road", "version": 1, "tiles": tiles}))
    road = gacar.load_road(path)
    env = gym.make(TRACK_ENV_ID, terrain=road.terrain.track(rules=road.rules), max_time=60.0)
    assert env.observation_space.shape == (13,)
    _, info = env.reset(seed=0)
    before = {name: 0.0 for name in INFRACTIONS}
    score = 0.0
    charged = 0
    for _ in range(3000):
        _, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0], np.float32))
        added = {name: info[name] - before[name] for name in INFRACTIONS}
        crash = 10.0 if terminated and info["progress"] < 1 else 0.0
        expected = (
            (info["checkpoint_score"] - score)
            - crash
            + sum(RULE_PENALTIES.get(name, 0.0) * added[name] for name in INFRACTIONS)
        )
        assert reward == pytest.approx(expected), info
        charged += any(value > 0 for value in added.values())
        before, score = {name: info[name] for name in INFRACTIONS}, info["checkpoint_score"]
        if terminated or truncated:
            break
    assert charged > 0, "full throttle on a 30 km/h road speeds"
    assert info["stop_signs"] == 1 and info["speeding_time"] > 1


def test_the_vector_env_with_rules_steps_like_single_envs_and_pickles():
    n = 3
    singles = gym.make_vec(TRACK_ENV_ID, n, vectorization_mode="sync", **SETTINGS)
    batched = gym.make_vec(TRACK_ENV_ID, n, vectorization_mode="vector_entry_point", **SETTINGS)
    a, b = singles.reset(seed=5), batched.reset(seed=5)
    assert_same_step(a, b)
    obs = a[0]
    for step in range(400):
        actions = rule_following_driver(obs)
        a, b = singles.step(actions), batched.step(actions)
        assert_same_step(a, b)
        obs = a[0]
        if step == 200:
            copy = pickle.loads(pickle.dumps(batched.unwrapped))
            np.testing.assert_array_equal(copy.step(actions)[0], batched.unwrapped.step(actions)[0])
            break


def test_bad_rules_are_refused():
    with pytest.raises(ValueError, match=r"rules must be gacar\.RuleSettings"):
        gym.make(TRACK_ENV_ID, rules={"lights": 0.5})


def test_frames_draw_the_lights_and_pedestrians_at_the_cars_time():
    from gacar.envs.render import TopDownRenderer

    rules = gacar.RuleSettings(lights=1.0, stop_signs=0.0, crossings=1.0)
    terrain = gacar.generate_terrain(3, 8, 0.5, 100)
    track = gacar.rules.road_track(terrain, rules)
    renderer = TopDownRenderer(track, terrain, size=256)
    pose, rays = np.array([*terrain.geometry().start]), np.full(5, 10.0)
    core = track.rules
    # Two times 3 s apart: some light and every pedestrian has moved on.
    assert core.signals(0.0) != core.signals(3.0)
    first, later = renderer.frame(pose, rays, 0.0), renderer.frame(pose, rays, 3.0)
    assert not np.array_equal(first, later)
    assert np.array_equal(renderer.frame(pose, rays, 0.0), first)  # the same time, the same frame
    plain = TopDownRenderer(gacar.rules.road_track(terrain, None), terrain, size=256)
    assert np.array_equal(plain.frame(pose, rays, 0.0), plain.frame(pose, rays, 3.0))
    env = gym.make(TRACK_ENV_ID, rules=rules, render_mode="rgb_array", render_size=128)
    env.reset(seed=1)
    for _ in range(5):
        env.step(np.array([0.5, 0.0], dtype=np.float32))
    assert env.unwrapped._sim.clock()[0] == pytest.approx(0.1)
    assert env.render().shape == (128, 128, 3)


def test_follow_frames_show_each_light_in_its_colour_at_the_cars_time():
    from gacar.envs.render import TopDownRenderer
    from gacar.terrain_plot import LIGHT_COLOURS, light_spots

    rules = gacar.RuleSettings(lights=1.0, stop_signs=0.0, crossings=0.0)
    terrain = gacar.generate_terrain(3, 8, 0.5, 100)
    track = gacar.rules.road_track(terrain, rules)
    renderer = TopDownRenderer(track, terrain, size=400, camera="follow", view=40.0)
    spots, lines = light_spots(track.rules)
    (x, y), line = spots[0], lines[0]
    pose = np.array([x - 6.0, y + 4.0, 0.3])  # the light 6 m east and 4 m south of the car
    row, column = int(200 + 10 * 4.0), int(200 + 10 * 6.0)  # 10 pixels a metre
    seen = set()
    for time in np.arange(0.0, 60.0, 1.5):
        frame = renderer.frame(pose, np.full(5, 3.0), float(time))
        signal = track.rules.signals(float(time))[line]
        assert near(frame[row, column], LIGHT_COLOURS[signal]), f"light {line} at {time} s"
        seen.add(signal)
    assert len(seen) >= 2  # the light changed colour and the frames with it
