"""The Gymnasium environments: API conformance, rewards and ends, seeding, the vector env."""

from __future__ import annotations

import copy
import math
import pickle
import subprocess
import sys
import warnings

import numpy as np
import pytest
from tracks import corridor, elbow

import gacar

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium.vector import AutoresetMode, VectorEnv  # noqa: E402

from gacar.envs import TRACK_ENV_ID, TrackEnv, TrackVectorEnv, register_envs  # noqa: E402
from gacar.sensors import RaySettings  # noqa: E402

register_envs()

FULL_THROTTLE = np.array([1.0, 0.0], np.float32)
SMALL_ROAD = {"roads": 3, "candidates": 200}


@pytest.fixture
def window_backend(monkeypatch):
    """pyplot on matplotlib's "template" backend: figures with a window manager of their
    own that draws nothing, as a desktop's would (no display needed: with DISPLAY unset
    its show() neither complains)."""
    import matplotlib.pyplot as plt

    monkeypatch.delenv("DISPLAY", raising=False)
    previous = plt.get_backend()
    plt.switch_backend("template")
    yield plt
    plt.close("all")
    plt.switch_backend(previous)


@pytest.fixture
def no_display():
    """pyplot on the Agg backend, matplotlib's choice where there is no display."""
    import matplotlib.pyplot as plt

    previous = plt.get_backend()
    plt.switch_backend("agg")
    yield plt
    plt.close("all")
    plt.switch_backend(previous)


def wall_follower(obs: np.ndarray) -> np.ndarray:
    """Steers away from the nearer side, throttle from the front ray: finishes a road."""
    steer = np.clip(3 * (obs[..., 0] + obs[..., 1] - obs[..., 3] - obs[..., 4]), -1, 1)
    throttle = np.clip(2 * obs[..., 2] - obs[..., 5], -1, 1)
    return np.stack([throttle, steer], axis=-1).astype(np.float32)


def run_episode(env: gym.Env, seed: int | None, actions: np.ndarray) -> list[tuple]:
    """Every transition of one episode driven by ``actions`` (repeating the last row)."""
    obs, info = env.reset(seed=seed)
    transitions = [(obs, info)]
    for t in range(100_000):
        obs, reward, terminated, truncated, info = env.step(actions[min(t, len(actions) - 1)])
        transitions.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            return transitions
    raise AssertionError("episode did not end")


def test_registration_is_idempotent_and_names_both_entry_points():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register_envs()
    spec = gym.spec(TRACK_ENV_ID)
    assert spec.entry_point == "gacar.envs.track_env:TrackEnv"
    assert spec.vector_entry_point == "gacar.envs.vector_env:TrackVectorEnv"


def test_gacar_imports_and_registers_nothing_without_gymnasium():
    blocked = (
        "import sys; sys.modules['gymnasium'] = None\n"  # `import gymnasium` fails
        "import gacar\n"
        "from gacar.envs import register_envs\n"
        "register_envs()\n"
        "try:\n"
        "    from gacar.envs import TrackEnv\n"
        "except ImportError as error:\n"
        "    print(error)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", blocked], capture_output=True, text=True, check=True
    )
    assert 'needs Gymnasium: pip install "gacar[gym]"' in result.stdout
    assert 'from a clone: pip install ".[gym]"' in result.stdout


@pytest.mark.parametrize(
    "settings",
    [
        {},
        {"terrain": None, "start_noise": (0.5, 0.05), **SMALL_ROAD},
        {"terrain": corridor(), "max_time": 2.0},
    ],
    ids=["fixed-terrain", "terrain-per-episode", "user-track"],
)
@pytest.mark.parametrize("camera", ["track", "follow"])
def test_gymnasium_env_checker_passes_without_warnings(settings, camera, window_backend):
    env = gym.make(TRACK_ENV_ID, render_mode="rgb_array", render_camera=camera, **settings)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)  # makes an env of each render mode, "human" too
    env.close()


def test_spaces_and_the_first_observation():
    env = TrackEnv(terrain=corridor())
    assert env.observation_space == gym.spaces.Box(0.0, 1.0, (6,), np.float32)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    obs, info = env.reset(seed=0)
    # Rails 6 m to the right and left, the diagonals 6*sqrt(2), the front beyond the range.
    expected = [6 / 40, 6 * 2**0.5 / 40, 1.0, 6 * 2**0.5 / 40, 6 / 40, 0.0]
    np.testing.assert_allclose(obs, expected, atol=1e-6)
    assert obs.dtype == np.float32
    assert info == {"checkpoint_score": 0.0, "progress": 0.0, "finish_time": math.inf}


def test_reaching_the_end_terminates_with_the_checkpoint_score_as_return():
    env = TrackEnv(terrain=corridor(length=100.0), checkpoint_reward=2.0)
    transitions = run_episode(env, 0, FULL_THROTTLE[None])
    _, _, terminated, truncated, info = transitions[-1]
    assert terminated and not truncated
    assert info["progress"] == 1.0 and info["checkpoint_score"] == 9.0
    assert math.isfinite(info["finish_time"])
    assert sum(t[1] for t in transitions[1:]) == 2.0 * 9.0
    assert all(t[1] in (0.0, 2.0) for t in transitions[1:])  # one checkpoint per step at most


def test_a_crash_terminates_with_the_penalty_on_the_crash_step():
    env = TrackEnv(terrain=elbow(), crash_penalty=3.0)
    transitions = run_episode(env, 0, FULL_THROTTLE[None])  # straight on into the far rail
    _, reward, terminated, truncated, info = transitions[-1]
    assert terminated and not truncated
    assert info["checkpoint_score"] == 9.0 and info["finish_time"] == math.inf
    assert reward == -3.0
    assert sum(t[1] for t in transitions[1:]) == 9.0 - 3.0
    # Past the end the car stays where it crashed and is not penalised again.
    obs, reward, terminated, _, _ = env.step(FULL_THROTTLE)
    np.testing.assert_array_equal(obs, transitions[-1][0])
    assert reward == 0.0 and terminated


def test_the_lifetime_truncates():
    env = TrackEnv(terrain=corridor(), max_time=1.0)
    transitions = run_episode(env, 0, np.zeros((1, 2), np.float32))
    assert len(transitions) == 1 + 50
    _, reward, terminated, truncated, _ = transitions[-1]
    assert truncated and not terminated and reward == 0.0


def test_core_settings_survive_the_copies_gymnasium_makes(window_backend):
    car = gacar.CarConfig(top_speed=30.0)
    sensors = gacar.SensorConfig(angles=[-0.5, 0.0, 0.5], range=25.0)
    env = gym.make(TRACK_ENV_ID, terrain=elbow(), car=car, sensors=sensors, max_time=2.0)
    assert env.observation_space.shape == (4,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)  # makes copies through env.spec.make()
    track = pickle.loads(pickle.dumps(elbow()))
    for name in ("rails", "checkpoints", "scores", "start"):
        np.testing.assert_array_equal(getattr(track, name), getattr(elbow(), name))
    assert pickle.loads(pickle.dumps(car)).to_dict() == car.to_dict()
    assert copy.deepcopy(sensors).to_dict() == sensors.to_dict()


def test_async_vector_env_workers_match_the_vector_env():
    settings = {"terrain": elbow(), "car": gacar.CarConfig(top_speed=30.0), "max_time": 2.0}
    workers = gym.make_vec(TRACK_ENV_ID, 2, vectorization_mode="async", **settings)
    batched = gym.make_vec(TRACK_ENV_ID, 2, vectorization_mode="vector_entry_point", **settings)
    assert_same_step(workers.reset(seed=1), batched.reset(seed=1))
    for _ in range(120):  # through a timeout and its autoreset
        actions = np.tile([1.0, 0.2], (2, 1))
        assert_same_step(workers.step(actions), batched.step(actions))
    workers.close()


def test_seeding_reproduces_terrain_start_and_episode():
    env = TrackEnv(terrain=None, start_noise=(0.5, 0.05), max_time=5.0, **SMALL_ROAD)
    actions = np.random.default_rng(0).uniform(-1, 1, (300, 2)).astype(np.float32)

    def episode(seed):
        transitions = run_episode(env, seed, actions)
        plain = [
            tuple(x.tolist() if isinstance(x, np.ndarray) else x for x in t) for t in transitions
        ]
        return env.track.rails, plain

    rails_a, run_a = episode(7)
    rails_b, run_b = episode(7)
    rails_c, _ = episode(8)
    np.testing.assert_array_equal(rails_a, rails_b)
    assert run_a == run_b
    assert rails_c.shape != rails_a.shape or not np.array_equal(rails_c, rails_a)
    # Unseeded resets continue the seeded generator: a new terrain each episode.
    env.reset(seed=7)
    env.reset()
    assert not np.array_equal(env.track.rails, rails_a)


def test_the_start_noise_moves_the_start_and_the_seed_picks_it():
    env = TrackEnv(terrain=corridor(), start_noise=(0.5, 0.05))
    first = env.reset(seed=1)[0]
    assert not np.array_equal(first, env.reset(seed=2)[0])
    np.testing.assert_array_equal(first, env.reset(seed=1)[0])


def assert_same_step(a: tuple, b: tuple) -> None:
    """Two vector step (or reset) results are identical, info masks included."""
    for x, y in zip(a[:-1], b[:-1], strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[-1].keys() == b[-1].keys()
    for key in a[-1]:
        assert a[-1][key].dtype == b[-1][key].dtype, key
        np.testing.assert_array_equal(a[-1][key], b[-1][key], err_msg=key)


def straight_on(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Full throttle, random steering: crashes or times out."""
    return np.stack([np.ones(len(obs)), rng.normal(0, 0.6, len(obs))], axis=1)


def biased_wall_follower(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The wall follower with shaky hands, pulled right or left more in each sub-env: the
    outer ones crash, the middle ones finish."""
    pull = np.stack([np.zeros(len(obs)), np.linspace(-1, 1, len(obs))], axis=1)
    return wall_follower(obs) + pull + rng.normal(0, 0.3, (len(obs), 2))


@pytest.mark.parametrize(
    ("settings", "driver", "endings"),
    [
        (
            {"terrain": elbow(), "max_time": 3.0, "start_noise": (0.5, 0.1)},
            straight_on,
            {"crash", "timeout"},
        ),
        ({"terrain": 2, "max_time": 30.0, **SMALL_ROAD}, biased_wall_follower, {"crash", "finish"}),
    ],
    ids=["elbow-track", "generated-terrain"],
)
def test_the_vector_env_steps_like_single_envs_with_the_same_seeds(settings, driver, endings):
    # SyncVectorEnv runs N single TrackEnvs, sub-env i reset with seed + i, and is
    # Gymnasium's reference for the next-step autoreset.
    n = 6
    singles = gym.make_vec(TRACK_ENV_ID, n, vectorization_mode="sync", **settings)
    batched = gym.make_vec(TRACK_ENV_ID, n, vectorization_mode="vector_entry_point", **settings)
    assert isinstance(batched.unwrapped, TrackVectorEnv)
    rng = np.random.default_rng(1)
    seen = set()
    for seed in (11, None):
        a, b = singles.reset(seed=seed), batched.reset(seed=seed)
        assert_same_step(a, b)
        obs = a[0]
        for _ in range(700):
            actions = driver(obs, rng)
            a, b = singles.step(actions), batched.step(actions)
            assert_same_step(a, b)
            obs, _, terminated, truncated, info = a
            seen |= {"crash"} if np.any(terminated & (info["progress"] < 1)) else set()
            seen |= {"finish"} if np.any(terminated & (info["progress"] == 1)) else set()
            seen |= {"timeout"} if truncated.any() else set()
    assert endings <= seen  # the comparison went through these autoresets


def test_the_vector_env_follows_the_vector_api():
    envs = gym.make_vec(TRACK_ENV_ID, 3, vectorization_mode="vector_entry_point")
    assert isinstance(envs, VectorEnv) and envs.num_envs == 3
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.single_observation_space == gym.spaces.Box(0.0, 1.0, (6,), np.float32)
    assert envs.single_action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert envs.observation_space == gym.spaces.Box(0.0, 1.0, (3, 6), np.float32)
    assert envs.action_space == gym.spaces.Box(-1.0, 1.0, (3, 2), np.float32)
    obs, _ = envs.reset(seed=0)
    assert obs in envs.observation_space
    obs, rewards, terminated, truncated, _ = envs.step(envs.action_space.sample())
    assert obs in envs.observation_space
    assert rewards.dtype == np.float64 and rewards.shape == (3,)
    assert terminated.dtype == truncated.dtype == np.bool_
    envs.close()


def test_an_env_shows_the_track_it_drives_and_the_terrain_it_came_from():
    drawing = TrackEnv(terrain=None, **SMALL_ROAD)
    assert drawing.track is None and drawing.terrain is None  # nothing drawn before a reset
    drawing.reset(seed=2)
    assert len(drawing.terrain.tiles) == SMALL_ROAD["roads"]
    np.testing.assert_array_equal(drawing.track.rails, drawing.terrain.track().rails)
    given = corridor()
    on_track = TrackEnv(terrain=given)
    assert on_track.track is given and on_track.terrain is None  # a Track has no terrain
    envs = TrackVectorEnv(2, terrain=4, **SMALL_ROAD)
    assert envs.terrain == gacar.generate_terrain(4, **SMALL_ROAD)


def test_the_vector_env_draws_one_terrain_per_reset_for_all_cars():
    envs = TrackVectorEnv(4, terrain=None, max_time=0.5, **SMALL_ROAD)
    with pytest.raises(gym.error.ResetNeeded):
        envs.step(np.zeros((4, 2)))
    envs.reset(seed=3)
    rails = envs.track.rails
    for _ in range(30):  # every car times out and autoresets: the terrain stays
        envs.step(np.zeros((4, 2)))
    np.testing.assert_array_equal(envs.track.rails, rails)
    envs.reset(seed=3)
    np.testing.assert_array_equal(envs.track.rails, rails)
    envs.reset()
    assert not np.array_equal(envs.track.rails, rails)


@pytest.mark.parametrize(
    ("action", "message"),
    [
        ([np.nan, 0.0], "actions must be finite, got nan"),
        ([0.0, np.inf], "actions must be finite, got inf"),
        ([1.0, 0.0, 0.0], r"actions must have shape \(2,\).*got shape \(3,\)"),
        ([[1.0, 0.0]], r"actions must have shape \(2,\).*got shape \(1, 2\)"),
        (["fast", "left"], "actions must be numbers"),
    ],
)
def test_bad_actions_raise_a_clear_value_error(action, message):
    env = TrackEnv(terrain=corridor())
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_bad_vector_actions_name_the_sub_env():
    envs = TrackVectorEnv(3, terrain=corridor())
    envs.reset(seed=0)
    actions = np.zeros((3, 2), np.float32)
    actions[2, 1] = np.nan
    with pytest.raises(ValueError, match="actions must be finite, got nan in sub-env 2"):
        envs.step(actions)
    with pytest.raises(ValueError, match=r"shape \(3, 2\).*got shape \(2, 2\)"):
        envs.step(np.zeros((2, 2)))


def test_bad_settings_are_refused():
    with pytest.raises(TypeError, match="terrain must be"):
        TrackEnv(terrain="desert")
    with pytest.raises(ValueError, match="crash_penalty must be a finite number"):
        TrackEnv(terrain=corridor(), crash_penalty=math.nan)
    with pytest.raises(ValueError, match=r"render_mode must be None or one of \['human', 'rgb"):
        TrackEnv(terrain=corridor(), render_mode="ansi")
    with pytest.raises(ValueError, match=r"render_mode must be None or one of \['rgb_array'\]"):
        TrackVectorEnv(2, terrain=corridor(), render_mode="human")
    with pytest.raises(
        ValueError, match="render_camera must be one of 'track', 'follow', got 'top'"
    ):
        TrackEnv(terrain=corridor(), render_camera="top")
    for view in (0.0, 4.9, 10_001.0, math.nan, "50", True):
        with pytest.raises(ValueError, match="render_view must be a number of metres from 5 to"):
            TrackEnv(terrain=corridor(), render_view=view)
    with pytest.raises(ValueError, match="num_envs"):
        TrackVectorEnv(0, terrain=corridor())
    with pytest.raises(TypeError, match="unexpected keyword"):
        TrackEnv(terrain=corridor(), lifetime=5.0)
    with pytest.raises(ValueError, match=r"no terrain in 20 seeds.*roads must be"):
        TrackEnv(terrain=None, roads=0).reset(seed=0)


def test_rgb_frames_show_the_car_where_it_is():
    env = TrackEnv(terrain=3, render_mode="rgb_array", render_size=200, **SMALL_ROAD)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (200, 200, 3) and first.dtype == np.uint8
    for _ in range(100):
        env.step(FULL_THROTTLE)
    moved = env.render()
    assert moved.shape == first.shape and np.count_nonzero(np.any(moved != first, axis=2)) > 50
    env.reset(seed=0)
    np.testing.assert_array_equal(env.render(), first)
    envs = TrackVectorEnv(2, terrain=3, render_mode="rgb_array", render_size=200, **SMALL_ROAD)
    envs.reset(seed=0)
    frames = envs.render()
    assert len(frames) == 2
    np.testing.assert_array_equal(frames[0], first)


def test_render_without_a_mode_warns_and_returns_none():
    env = TrackEnv(terrain=corridor())
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render mode"):
        assert env.render() is None


#: A follow camera of 50 m in 500 pixels: 10 pixels a metre.
FOLLOW = {"render_camera": "follow", "render_view": 50.0, "render_size": 500}
PIXELS_PER_METRE = 10.0


def near(pixels: np.ndarray, colour: str, tolerance: float = 40.0) -> np.ndarray:
    """Which of ``pixels`` (``(..., 3)`` uint8) are within ``tolerance`` of ``colour``."""
    from matplotlib.colors import to_rgb

    target = 255 * np.array(to_rgb(colour))
    return np.linalg.norm(pixels.astype(float) - target, axis=-1) < tolerance


def pixel(frame: np.ndarray, centre: np.ndarray, point: np.ndarray) -> tuple[int, int]:
    """The (row, column) of the follow frame ``frame`` centred on ``centre`` (m) that
    shows ``point`` (m): x east to the right, y north up."""
    half = frame.shape[0] / 2
    column, row = half + PIXELS_PER_METRE * (point - centre) * (1, -1)
    return int(row), int(column)


def test_the_follow_camera_draws_the_car_to_scale_at_the_centre():
    from gacar.envs.render import CAR, CAR_EDGE

    env = TrackEnv(terrain=corridor(), render_mode="rgb_array", **FOLLOW)
    env.reset(seed=0)  # at (5, 0) heading east
    frame = env.render()
    car = gacar.CarConfig()
    # A row half a metre left of the car's axis (north), clear of the rays under it.
    row = pixel(frame, np.array([5.0, 0.0]), np.array([5.0, 0.5]))[0]
    body = near(frame[row], CAR) | near(frame[row], CAR_EDGE, 60.0)
    columns = np.flatnonzero(body)
    assert len(columns) == columns[-1] - columns[0] + 1  # one run of car
    assert len(columns) == pytest.approx(car.length * PIXELS_PER_METRE, abs=2)
    assert (columns[0] + columns[-1]) / 2 == pytest.approx(frame.shape[1] / 2, abs=1.5)
    across = np.flatnonzero(near(frame[:, frame.shape[1] // 2 - 5], CAR))  # 0.5 m back
    assert len(across) == pytest.approx(car.width * PIXELS_PER_METRE, abs=2)


def test_the_follow_camera_shows_every_ray_along_its_direction_to_its_end():
    from gacar.envs.render import RAY, TopDownRenderer

    renderer = TopDownRenderer(corridor(), size=500, camera="follow", view=50.0)
    centre, heading = np.array([40.0, 1.0]), 0.6
    lengths = np.array([4.0, 6.0, 15.0, 9.0, 5.0])
    frame = renderer.frame(np.array([*centre, heading]), lengths)
    angles = heading + np.asarray(gacar.SensorConfig().angles)
    for angle, length in zip(angles, lengths, strict=True):
        direction = np.array([np.cos(angle), np.sin(angle)])
        for distance in np.arange(2.6, length - 0.5, 0.25):  # out of the car to the end
            row, column = pixel(frame, centre, centre + distance * direction)
            around = frame[row - 1 : row + 2, column - 1 : column + 2]
            assert near(around, RAY).any(), f"no ray at {distance} m along {angle:.2f} rad"
        for distance in np.arange(length + 1.0, length + 3.0, 0.25):  # past its end
            row, column = pixel(frame, centre, centre + distance * direction)
            assert not near(frame[row, column], RAY), f"a ray past {length} m at {distance}"


def test_the_follow_camera_follows_each_car_of_the_vector_env():
    envs = TrackVectorEnv(2, terrain=corridor(), render_mode="rgb_array", **FOLLOW)
    envs.reset(seed=0)
    for _ in range(50):
        envs.step(np.array([[1.0, 0.0], [0.0, 0.0]]))  # one drives on, one stays
    moved, stayed = envs.render()
    single = TrackEnv(terrain=corridor(), render_mode="rgb_array", **FOLLOW)
    single.reset(seed=0)
    np.testing.assert_array_equal(stayed, single.render())  # a car at rest, as at the start
    assert not np.array_equal(moved, stayed)  # the road moved past the car in the centre


def test_the_human_window_shows_the_rgb_frames_as_the_env_steps(window_backend):
    settings = {"terrain": corridor(), **FOLLOW}
    human = gym.make(TRACK_ENV_ID, render_mode="human", **settings)
    frames = gym.make(TRACK_ENV_ID, render_mode="rgb_array", **settings)
    human.reset(seed=0)
    frames.reset(seed=0)
    window = human.unwrapped._window
    assert window.is_open and len(window_backend.get_fignums()) == 1
    assert window_backend.gcf().canvas.manager.get_window_title() == TRACK_ENV_ID
    np.testing.assert_array_equal(window.image, frames.render())  # reset drew it
    for _ in range(10):
        human.step(FULL_THROTTLE)
        frames.step(FULL_THROTTLE)
    np.testing.assert_array_equal(window.image, frames.render())  # step drew it
    assert human.render() is None
    window_backend.close("all")  # the user closes the window: the env steps on
    human.step(FULL_THROTTLE)
    assert not window.is_open
    human.close()
    assert window_backend.get_fignums() == []


def test_the_human_mode_without_a_display_says_so_and_draws_nothing(no_display, monkeypatch):
    from gacar.envs.render import TopDownRenderer

    with pytest.warns(gacar.errors.GacarWarning, match=r'render_mode="human" shows no window'):
        env = TrackEnv(terrain=corridor(), render_mode="human")
    monkeypatch.setattr(TopDownRenderer, "frame", None)  # a frame drawn would fail
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6,) and env.render() is None
    env.step(FULL_THROTTLE)
    assert no_display.get_fignums() == []
    env.close()


def test_crossing_a_user_tracks_finish_line_terminates_the_episode():
    env = TrackEnv(terrain=corridor(finish=3), max_time=None)
    env.reset(seed=0)
    for _ in range(2000):
        _, _, terminated, truncated, info = env.step(FULL_THROTTLE)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert math.isfinite(info["finish_time"]) and info["checkpoint_score"] == 4.0


#: Seven rays of 80 m (issue 20's), as a run of them senses the road.
SEVEN_RAYS = RaySettings((-90.0, -45.0, -20.0, 0.0, 20.0, 45.0, 90.0), 80.0)


def test_an_env_of_seven_rays_observes_them_and_passes_the_checker(window_backend):
    env = gym.make(TRACK_ENV_ID, terrain=corridor(), rays=SEVEN_RAYS, max_time=2.0)
    assert env.observation_space.shape == (8,)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (8,)
    # At (5, 0) heading east between rails 6 m to either side: the side rays 6 m, the
    # ones at 20 degrees 6 / sin(20 degrees), the front clear for 80 m.
    expected = [6 / abs(math.sin(math.radians(a))) if a else 80.0 for a in SEVEN_RAYS.angles]
    np.testing.assert_allclose(obs[:7] * 80.0, expected, rtol=1e-4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)  # its copies through env.spec.make() keep the rays
    ruled = gym.make(TRACK_ENV_ID, terrain=3, rays=SEVEN_RAYS, rules=gacar.RuleSettings(),
                     **SMALL_ROAD)  # fmt: skip
    assert ruled.observation_space.shape == (8 + gacar.rules.rule_sensors(True).inputs - 6,)
    assert ruled.reset(seed=0)[0].shape == ruled.observation_space.shape
    envs = TrackVectorEnv(3, terrain=corridor(), rays=SEVEN_RAYS)
    assert envs.reset(seed=0)[0].shape == (3, 8)


def test_rays_and_sensors_are_one_or_the_other():
    with pytest.raises(ValueError, match=r"give rays \(.*\) or sensors \(.*\), not both"):
        TrackEnv(terrain=corridor(), rays=SEVEN_RAYS, sensors=gacar.SensorConfig())
    with pytest.raises(ValueError, match=r"rays must be gacar\.sensors\.RaySettings or None"):
        TrackEnv(terrain=corridor(), rays=[-90, 0, 90])


def test_the_follow_camera_draws_the_cars_own_rays_whole():
    from gacar.envs.render import RAY, follow_view

    assert follow_view(40.0) == 100.0 and follow_view(10.0) == 100.0
    assert follow_view(80.0) == 200.0
    env = TrackEnv(terrain=corridor(), rays=SEVEN_RAYS, render_mode="rgb_array",
                   render_camera="follow", render_size=500)  # fmt: skip
    obs, _ = env.reset(seed=0)
    frame = env.render()
    scale = 500 / 200.0  # pixels a metre: the default view of 80 m rays is 200 m

    def ray_at(angle: float, distance: float) -> bool:
        """Whether the frame shows a ray ``distance`` m from the car (its centre) along
        ``angle`` (rad from east)."""
        point = distance * np.array([math.cos(angle), math.sin(angle)])
        column, row = 250 + scale * point * (1, -1)
        return bool(near(frame[int(row) - 1 : int(row) + 2, int(column) - 1 : int(column) + 2],
                         RAY).any())  # fmt: skip

    for degrees, share in zip(SEVEN_RAYS.angles, obs[:7], strict=True):
        angle, length = math.radians(degrees), float(share) * 80.0
        assert ray_at(angle, 0.8 * length), f"no ray at {degrees} degrees"
    assert ray_at(0.0, 78.0) and not ray_at(0.0, 84.0)  # the front ray, whole, to 80 m
    # The same picture as the core's sensors of these rays in a view of that width.
    given = TrackEnv(terrain=corridor(), sensors=SEVEN_RAYS.config(), render_mode="rgb_array",
                     render_camera="follow", render_size=500, render_view=200.0)  # fmt: skip
    given.reset(seed=0)
    np.testing.assert_array_equal(given.render(), frame)
