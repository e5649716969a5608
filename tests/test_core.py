"""The Rust core through its Python face: tracks, evaluation, replay, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from same_bits import assert_same
from tracks import corridor, elbow, random_genomes

import gacar
from gacar import _core


def constant_driver(throttle: float, steer: float) -> np.ndarray:
    """A (6, 5, 2) genome whose outputs are constant: all weights zero, output biases set."""
    genome = np.zeros(gacar.genome_size((6, 5, 2)), dtype=np.float32)
    genome[-2:] = np.arctanh([throttle, steer])
    return genome


def test_genome_size_of_the_paper_network():
    assert gacar.genome_size((6, 5, 2)) == 47
    assert gacar.genome_size((6, 8, 8, 2)) == 8 * 6 + 8 + 8 * 8 + 8 + 2 * 8 + 2


def test_track_attributes_are_read_only_copies():
    track = corridor(100.0, finish=3)
    assert track.rails.shape == (4, 4)
    assert track.checkpoints.shape == (9, 4)
    np.testing.assert_array_equal(track.scores, np.ones(9))
    np.testing.assert_array_equal(track.start, [5.0, 0.0, 0.0])
    assert track.finish == 3
    with pytest.raises(ValueError):
        track.rails[0, 0] = 1.0
    with pytest.raises(AttributeError):
        track.finish = 2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rails": np.zeros((0, 4))}, "rails must hold at least one segment"),
        ({"rails": np.zeros((3, 3))}, r"rails must have shape \(N, 4\)"),
        ({"rails": [[0, 0, math.nan, 1]]}, "rails must be finite"),
        ({"rails": "road"}, "rails must be an array of numbers"),
        ({"checkpoints": np.zeros((0, 4)), "scores": []}, "checkpoints must hold at least one"),
        ({"scores": [1.0, 2.0]}, "scores must have one value per checkpoint"),
        ({"scores": [math.inf]}, "scores must be finite"),
        ({"start": (0.0, 0.0)}, r"start must have shape \(3\)"),
        ({"finish": 1}, "finish must index a checkpoint"),
        ({"finish": -1}, "finish must be a checkpoint index >= 0"),
    ],
)
def test_bad_tracks_name_the_argument(kwargs, message):
    good = {
        "rails": [[0, -5, 50, -5]],
        "checkpoints": [[10, -5, 10, 5]],
        "scores": [1.0],
        "start": (1, 0, 0),
    }
    with pytest.raises(ValueError, match=message):
        gacar.Track(**{**good, **kwargs})


def test_evaluation_shapes_and_types():
    sim = gacar.Simulator(corridor())
    result = sim.evaluate(random_genomes(12), max_time=5.0)
    assert len(result) == 12
    for name in ("checkpoint_score", "alive_time", "finish_time", "distance", "displacement"):
        assert getattr(result, name).dtype == np.float64
        assert getattr(result, name).shape == (12,)
    assert result.crashed.dtype == bool and result.completed.dtype == bool
    assert result.checkpoints_passed.dtype == np.int64
    assert result.agent_steps == int(result.steps.sum())
    assert np.all(result.alive_time <= 5.0)
    assert result.poses is None and result.outputs is None


def test_a_straight_driver_completes_the_corridor():
    track = corridor(300.0)
    sim = gacar.Simulator(track)
    result = sim.evaluate(constant_driver(0.99, 0.0)[None], max_time=60.0)
    assert result.completed[0] and not result.crashed[0]
    assert result.checkpoints_passed[0] == len(track.scores)
    assert result.checkpoint_score[0] == track.scores.sum()
    assert result.finish_time[0] == result.alive_time[0] < 60.0
    # The last checkpoint is at x = 290: the car drove about 285 m.
    assert 285.0 <= result.distance[0] < 286.0
    assert result.displacement[0] == pytest.approx(result.distance[0], rel=1e-6)
    assert result.average_speed[0] == pytest.approx(result.distance[0] / result.alive_time[0])


def test_the_finish_checkpoint_removes_the_car():
    sim = gacar.Simulator(corridor(300.0, finish=9))
    result = sim.evaluate(np.stack([constant_driver(0.99, 0.0), constant_driver(0.0, 0.0)]))
    assert result.checkpoints_passed[0] == 10 and not result.completed[0]
    assert result.finish_time[0] == result.alive_time[0]
    # The standing car never finishes and lives out its time.
    assert math.isnan(result.finish_time[1]) and result.alive_time[1] == 15.0


def _walled_road(wall: float, finish_x: float) -> gacar.Track:
    """The corridor's road with its end wall at ``x = wall``: checkpoints every 10 m to
    x = 90, then the finish line (the last checkpoint) at ``x = finish_x``."""
    w = 6.0
    rails = [[0, -w, 400, -w], [0, w, 400, w], [0, -w, 0, w], [wall, -w, wall, w]]
    xs = [*np.arange(10.0, 100.0, 10.0), finish_x]
    return gacar.Track(
        rails=[[float(v) for v in r] for r in rails],
        checkpoints=[[x, -w, x, w] for x in xs],
        scores=np.ones(len(xs)),
        start=(5.0, 0.0, 0.0),
    )


def test_the_finish_beats_a_crash_in_the_same_step():
    """A car that crosses the finish line and touches a rail in the same step has
    finished. The step of each event alone is measured on a road without the other (the
    same straight drive, the finish line at x = 100 with the wall far, or the wall with
    the finish line out of reach); then the wall is put where both fall in one step."""
    driver = constant_driver(0.99, 0.0)[None]

    def run(wall: float, finish_x: float) -> gacar.Evaluation:
        return gacar.Simulator(_walled_road(wall, finish_x)).evaluate(driver, max_time=60.0)

    finish_alone = run(399.0, 100.0)
    assert not finish_alone.crashed[0] and not math.isnan(finish_alone.finish_time[0])
    finish_step = finish_alone.steps[0]
    walls = np.arange(100.0, 104.0, 0.02)  # steps of 2 cm: the car moves ~30 cm a step
    crash_step = {}
    for wall in walls:
        crash_alone = run(wall, 300.0)
        assert crash_alone.crashed[0]
        crash_step[wall] = crash_alone.steps[0]
    same = [wall for wall in walls if crash_step[wall] == finish_step]
    earlier = [wall for wall in walls if crash_step[wall] == finish_step - 1]
    assert same and earlier
    for wall in same:
        both = run(wall, 100.0)
        assert not both.crashed[0], wall
        assert both.finish_time[0] == finish_alone.finish_time[0]
        assert both.completed[0] and both.checkpoints_passed[0] == 10
        assert both.steps[0] == finish_step
    # One step sooner the rail is touched before the line: a crash, no finish.
    both = run(earlier[-1], 100.0)
    assert both.crashed[0] and math.isnan(both.finish_time[0]) and not both.completed[0]
    assert both.steps[0] == finish_step - 1


def test_a_steering_driver_crashes_into_the_rail():
    sim = gacar.Simulator(corridor())
    result = sim.evaluate(constant_driver(0.5, 0.9)[None], max_time=20.0)
    assert result.crashed[0] and not result.completed[0]
    assert 0 < result.alive_time[0] < 20.0


def test_lifetime_rounds_to_whole_steps():
    sim = gacar.Simulator(corridor())
    result = sim.evaluate(constant_driver(0.0, 0.0)[None], max_time=1.005)
    assert result.steps[0] == round(1.005 * gacar.STEPS_PER_SECOND)


def test_repeats_and_thread_counts_give_the_same_bits():
    sim = gacar.Simulator(elbow())
    genomes = random_genomes(150, seed=3)
    record = gacar.Record(pose_every=7, outputs=True, rays=True)
    first = sim.evaluate(genomes, 12.0, threads=1, record=record)
    for threads in (1, 2, 3, None):
        assert_same(first, sim.evaluate(genomes, 12.0, threads=threads, record=record))


def test_a_car_alone_equals_the_same_car_among_a_thousand():
    sim = gacar.Simulator(elbow())
    crowd = random_genomes(1000, seed=5)
    together = sim.evaluate(crowd, 10.0, record=gacar.Record(pose_every=1))
    best = int(np.argmax(together.checkpoint_score))
    for k in (0, best, 999):
        alone = sim.evaluate(crowd[k : k + 1], 10.0, record=gacar.Record(pose_every=1))
        for name in (*gacar.MEASUREMENTS, "steps"):
            np.testing.assert_array_equal(getattr(alone, name)[0], getattr(together, name)[k])
        n = alone.pose_lengths[0]
        assert together.pose_lengths[k] == n
        np.testing.assert_array_equal(alone.poses[0, :n], together.poses[k, :n])


def test_drive_reproduces_evaluate_bit_for_bit():
    sim = gacar.Simulator(elbow())
    record = gacar.Record(pose_every=1, outputs=True, rays=True)
    run = sim.evaluate(random_genomes(60, seed=8), 15.0, record=record)
    np.testing.assert_array_equal(run.output_lengths, run.steps)
    replay = sim.drive(run.outputs, run.output_lengths, record=record)
    assert_same(run, replay)


def test_recorded_rays_are_what_the_car_saw_at_each_pose():
    track = corridor(half_width=6.0)
    run = gacar.Simulator(track).evaluate(
        constant_driver(0.99, 0.0)[None], 3.0, record=gacar.Record(pose_every=25, rays=True)
    )
    assert run.rays.shape == (1, run.poses.shape[1], 5)
    # Driving straight down the middle: 6 m to each side rail all along.
    np.testing.assert_allclose(run.rays[0, :, [0, 4]], 6.0, atol=1e-4)
    batch = gacar.BatchSim(track, 1)
    for pose, rays in zip(run.poses[0], run.rays[0], strict=True):
        batch._core.reset(starts=pose[None].astype(np.float64), indices=[0])
        np.testing.assert_array_equal(batch.ray_lengths()[0], rays)
    with pytest.raises(ValueError, match="rays are recorded with the poses"):
        gacar.Simulator(track).evaluate(
            constant_driver(0, 0)[None], 1.0, record=gacar.Record(rays=True)
        )


def test_recorded_poses_start_at_the_start_and_follow_the_stride():
    sim = gacar.Simulator(corridor())
    run = sim.evaluate(
        np.stack([constant_driver(0.99, 0.0), constant_driver(0.0, 0.0)]),
        max_time=2.0,
        record=gacar.Record(pose_every=10),
    )
    np.testing.assert_array_equal(run.poses[:, 0], [[5, 0, 0], [5, 0, 0]])
    # 100 steps, every 10th kept, plus the start: 11 poses; NaN padding past the length.
    np.testing.assert_array_equal(run.pose_lengths, [11, 11])
    assert run.poses[0, -1, 0] > 5.0 and run.poses[1, -1, 0] == 5.0


@pytest.mark.parametrize(
    ("genomes", "kwargs", "message"),
    [
        (np.full((2, 47), np.nan, np.float32), {}, "genomes must be finite: genome 0"),
        (
            np.where(np.arange(94).reshape(2, 47) == 60, np.inf, 0).astype(np.float32),
            {},
            "genome 1 has inf at gene 13",
        ),
        (np.zeros((2, 47)), {}, "float32 array with 2 dimensions, got float64"),
        (np.zeros((2, 46), np.float32), {}, r"shape \(P, 47\)"),
        (np.zeros(47, np.float32), {}, "2 dimensions"),
        ([[0.0] * 47], {}, "float32"),
        (np.zeros((2, 47), np.float32), {"max_time": 0.0}, "max_time must be"),
        (np.zeros((2, 47), np.float32), {"max_time": -3.0}, "max_time must be"),
        (np.zeros((2, 47), np.float32), {"max_time": math.nan}, "max_time must be"),
        (np.zeros((2, 47), np.float32), {"threads": 0}, "threads must be >= 1"),
        (np.zeros((2, 47), np.float32), {"record": gacar.Record(pose_every=0)}, "pose_every"),
    ],
)
def test_bad_evaluations_raise_value_error(genomes, kwargs, message):
    sim = gacar.Simulator(corridor())
    with pytest.raises(ValueError, match=message):
        sim.evaluate(genomes, **kwargs)


def test_bad_replays_raise_value_error():
    sim = gacar.Simulator(corridor())
    outputs = np.zeros((2, 10, 2), np.int8)
    with pytest.raises(ValueError, match="at most the 10 recorded steps"):
        sim.drive(outputs, [10, 11])
    with pytest.raises(ValueError, match="shape"):
        sim.drive(outputs, [10])
    with pytest.raises(ValueError, match="int8 command codes"):
        sim.drive(outputs.astype(np.float32), [10, 10])
    outputs[1, 3, 0] = -128
    with pytest.raises(ValueError, match="car 1 step 3 has -128"):
        sim.drive(outputs, [10, 10])
    outputs[1, 3, 0] = -127
    assert sim.drive(outputs, [10, 3]).steps.tolist() == [10, 3]


def test_settings_are_validated():
    with pytest.raises(ValueError, match="top_speed must be finite and > 0"):
        gacar.CarConfig(top_speed=-1.0)
    with pytest.raises(ValueError, match=r"unknown car parameter .wings."):
        gacar.CarConfig(wings=2.0)
    with pytest.raises(ValueError, match="sensor range"):
        gacar.SensorConfig(range=0.0)
    with pytest.raises(ValueError, match="layers must start with 4 inputs"):
        gacar.Simulator(corridor(), sensors=gacar.SensorConfig(angles=[-1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="end with 2 outputs"):
        gacar.Simulator(corridor(), layers=(6, 3))
    car = gacar.CarConfig(top_speed=30.0)
    assert car.top_speed == pytest.approx(30.0) and car.length == pytest.approx(4.4)
    assert car.to_dict()["top_speed"] == pytest.approx(30.0)


def test_car_settings_change_the_run():
    genome = constant_driver(0.99, 0.0)[None]
    slow = gacar.Simulator(corridor(), car=gacar.CarConfig(top_speed=10.0)).evaluate(genome, 5.0)
    fast = gacar.Simulator(corridor()).evaluate(genome, 5.0)
    assert slow.distance[0] < fast.distance[0]
    assert slow.distance[0] / 5.0 < 10.0


def test_bigger_networks_run_and_a_constant_one_drives_as_the_papers_network():
    layers = (6, 8, 8, 2)
    sim = gacar.Simulator(elbow(), layers=layers)
    result = sim.evaluate(random_genomes(10, layers=layers), 3.0)
    assert len(result) == 10 and np.all(result.steps > 0)
    # Zero weights and the output biases of a constant command: the deeper network
    # commands what the paper's network does, so it drives the same, bit for bit.
    deep = np.zeros(gacar.genome_size(layers), dtype=np.float32)
    deep[-2:] = np.arctanh([0.8, 0.1])
    paper = gacar.Simulator(elbow()).evaluate(constant_driver(0.8, 0.1)[None], 8.0)
    assert_same(sim.evaluate(deep[None], 8.0), paper)
    assert paper.distance[0] > 0
    with pytest.raises(ValueError, match=r"shape \(P, 146\) for layers \[6, 8, 8, 2\]"):
        sim.evaluate(random_genomes(2), 3.0)


def test_tracks_and_settings_pickle_and_copy_exactly():
    import copy
    import pickle

    track = corridor(finish=4)
    again = pickle.loads(pickle.dumps(track))
    for name in ("rails", "checkpoints", "scores", "start"):
        np.testing.assert_array_equal(getattr(again, name), getattr(track, name))
    assert again.finish == 4
    car = gacar.CarConfig(top_speed=31.7, wheelbase=2.9)
    assert pickle.loads(pickle.dumps(car)) == car and copy.deepcopy(car) == car
    sensors = gacar.SensorConfig(angles=[-0.3, 0.3], range=17.5)
    assert copy.deepcopy(sensors) == sensors


def test_commands_act_in_steps_of_1_over_127():
    sim = gacar.Simulator(elbow())
    a = sim.evaluate(np.stack([constant_driver(0.51, 0.195), constant_driver(0.512, 0.199)]), 5.0)
    np.testing.assert_array_equal(a.distance[0], a.distance[1])
    b = sim.evaluate(constant_driver(0.52, 0.195)[None], 5.0)
    assert b.distance[0] != a.distance[0]
    # The recorded outputs are the codes of the commands acted on: 0.51 * 127 = 64.77
    # rounds to 65, 0.195 * 127 = 24.765 to 25; padding past a car's length is code 0.
    run = sim.evaluate(
        np.stack([constant_driver(0.51, 0.195), constant_driver(-1.0 + 1e-6, 0.0)]),
        5.0,
        record=gacar.Record(outputs=True),
    )
    assert run.outputs.dtype == np.int8
    first = run.outputs[0, : run.output_lengths[0]]
    assert (first == [65, 25]).all() and len(first) > 0
    second = run.outputs[1, : run.output_lengths[1]]
    assert (second == [-127, 0]).all()
    assert (run.outputs[1, run.output_lengths[1] :] == 0).all()


def test_absurd_sizes_are_value_errors_not_aborts():
    with pytest.raises(ValueError, match="layers must list 2 to"):
        gacar.Simulator(corridor(), layers=(6, 2**40, 2))
    with pytest.raises(ValueError, match="layers must list 2 to"):
        gacar.genome_size([2**62, 4])
    with pytest.raises(ValueError, match="rails must lie within"):
        gacar.Track(
            rails=[[0, 0, 1e12, 0]], checkpoints=[[1, -1, 1, 1]], scores=[1], start=(0, 0, 0)
        )


def test_a_negative_layer_size_is_named_as_given():
    with pytest.raises(ValueError, match=r"layer sizes must be >= 0, got \[6, -1, 2\]"):
        gacar.genome_size([6, -1, 2])


def test_a_car_given_no_steps_does_not_move():
    sim = gacar.Simulator(corridor())
    outputs = np.full((2, 5, 2), gacar.COMMAND_LEVELS, np.int8)
    result = sim.drive(outputs, [0, 5], record=gacar.Record(pose_every=1))
    assert result.steps.tolist() == [0, 5]
    assert result.distance[0] == 0.0 and result.distance[1] > 0.0
    assert result.pose_lengths.tolist() == [1, 6]


@pytest.mark.parametrize(
    "call",
    [
        lambda t: gacar.BatchSim(t, True),
        lambda t: gacar.BatchSim(t, 2).step(np.ones((2, 2), dtype=bool)),
        lambda t: gacar.BatchSim(t, 2).reset(indices=[False]),
        lambda t: gacar.Simulator(t, layers=(6, True, 2)),
        lambda t: gacar.Simulator(t).evaluate(np.zeros((1, 47), np.float32), threads=True),
        lambda t: gacar.Simulator(t).drive(np.zeros((1, 3, 2), np.int8), [True]),
        lambda t: gacar.genome_size([6, 5, True]),
        lambda t: gacar.BatchSim(t, 2, max_time=True),
        lambda t: gacar.Simulator(t).evaluate(np.zeros((1, 47), np.float32), True),
        lambda t: gacar.SensorConfig(range=True),
        lambda t: gacar.SensorConfig(angles=[0.0, False]),
        lambda t: gacar.CarConfig(top_speed=True),
        lambda t: gacar.Track(
            rails=np.ones((1, 4), bool), checkpoints=[[1, -1, 1, 1]], scores=[1], start=(0, 0, 0)
        ),
    ],
)
def test_booleans_are_not_numbers(call):
    # A bool is an int to Python: accepted silently it would be a 1-car batch, one thread,
    # a 1 m sensor range.
    with pytest.raises((TypeError, ValueError), match="boolean"):
        call(corridor())


def test_car_settings_are_real_attributes():
    car = gacar.CarConfig(top_speed=30.0)
    names = list(car.to_dict())
    assert len(names) == 10 and set(names) <= set(dir(car))
    assert car.top_speed == 30.0 and car.length == gacar.CarConfig().length


def test_the_cores_measurement_dtypes_are_its_arrays_dtypes():
    run = gacar.Simulator(elbow()).evaluate(random_genomes(3, seed=1), 2.0)
    names = (*gacar.MEASUREMENTS, *gacar.RULE_MEASUREMENTS)
    assert list(_core.MEASUREMENT_DTYPES) == list(names)
    for name in names:
        assert getattr(run, name).dtype.str == _core.MEASUREMENT_DTYPES[name], name
