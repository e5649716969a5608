"""Replaying stored generations: bit-for-bit checks and the viewer's data."""

from __future__ import annotations

import numpy as np
import pytest

from gacar.cli import main
from gacar.errors import GacarError
from gacar.runs.codec import RunWriter, scan
from gacar.runs.load import load_run
from gacar.runs.replay import ReplayMismatch, replay_generation, viewer_data

#: Trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

TRAIN = ["train", "--quiet", "--generations", "6", "--population", "12", "--roads", "5",
         "--candidates", "100", "--terrain-seed", "1", "--terrains", "4",
         "--new-terrains-every", "2"]  # fmt: skip


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("replay")
    assert main([*TRAIN, "--record-outputs", "--out", str(folder)]) == 0
    return folder


def test_a_stored_generation_replays_exactly(run_folder):
    run = load_run(run_folder)
    for which in (0, 5, "best"):
        replay = replay_generation(run, which, pose_every=3)
        assert replay.from_outputs
        stored = replay.stored
        np.testing.assert_array_equal(replay.evaluation.checkpoint_score,
                                      stored.measurements["checkpoint_score"][0])  # fmt: skip
    shown = replay_generation(run, 1, terrain=2)
    assert shown.terrain_index == 2 and shown.terrain != run.terrain
    np.testing.assert_array_equal(shown.evaluation.distance,
                                  shown.stored.measurements["distance"][2])  # fmt: skip
    with pytest.raises(GacarError, match="terrain must be an index 0 to 3"):
        replay_generation(run, 1, terrain=4)


def _tampered(run_folder, tmp_path, edit) -> None:
    result = scan(run_folder / "run.msgpack")
    with RunWriter(tmp_path / "run.msgpack", result.header) as writer:
        for record in result.records:
            writer.append(edit(record) if record["generation"] == 2 else record)


def test_a_changed_measurement_is_an_error(run_folder, tmp_path):
    # The displacement: a distance goes into the average speed, which the loader checks.
    def edit(record):
        record["measurements"]["displacement"][1, 3] -= 1e-9
        return record

    _tampered(run_folder, tmp_path, edit)
    with pytest.raises(
        ReplayMismatch, match=r"displacement differs on training terrain 1 for cars \[3\]"
    ):
        replay_generation(load_run(tmp_path), 2)


def test_changed_outputs_are_an_error(run_folder, tmp_path):
    def edit(record):
        # Reverse the throttle of the car that drove furthest on the second terrain, from
        # its 5th step on.
        car = int(np.argmax(record["measurements"]["distance"][1]))
        lengths = record["output_lengths"]
        start = int(lengths[0].sum() + lengths[1, :car].sum())
        length = int(lengths[1, car])
        record["output_codes"][start + 5 : start + length, 0] *= -1
        return record

    _tampered(run_folder, tmp_path, edit)
    with pytest.raises(ReplayMismatch, match="driving the stored outputs"):
        replay_generation(load_run(tmp_path), 2)


def test_viewer_data_follows_the_replay(run_folder):
    run = load_run(run_folder)
    replay = replay_generation(run, "best", pose_every=4)
    data = viewer_data(replay)
    assert data["generation"] == replay.stored.stats.generation
    assert len(data["cars"]) == 12
    for car, n in zip(data["cars"], replay.evaluation.pose_lengths, strict=True):
        assert len(car["poses"]) == len(car["rays"]) == n
        assert len(car["rays"][0]) == len(data["sensor_angles"]) == 9  # a new run's nine
    assert data["chart"]["generations"] == list(range(6))
    assert data["terrain"]["finish"] is None
    assert len(data["terrain"]["roads"]) == 5


def test_gacar_replay_errors_are_one_line(run_folder, capsys):
    assert main(["replay", str(run_folder), "--generation", "99"]) == 2
    assert "generation must be 0 to 5 or 'best'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["replay", str(run_folder), "--generation", "first"])
    assert "expected a generation number or 'best'" in capsys.readouterr().err
    assert main(["replay", str(run_folder), "--html", str(run_folder / "no" / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "no folder" in err and len(err.strip().splitlines()) == 1
