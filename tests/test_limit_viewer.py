"""The reference drive over the road in the viewer and ``gacar replay --reference``."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from test_viewer import sample_data, viewer_page

from gacar.cli import main
from gacar.limit import reference_drive
from gacar.terrain import generate_terrain
from gacar.viewer import reference_data, validate_viewer_data

pytest.importorskip("casadi")

#: Solves reference drives and drives a browser: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def data() -> dict[str, Any]:
    """The viewer test's sample data (its terrain: seed 0, 6 tiles) with the reference."""
    sample = sample_data(cars=3)
    terrain = generate_terrain(seed=0, roads=6, candidates=200)
    sample["terrain"]["reference"] = reference_data(reference_drive(terrain))
    return sample


def test_the_reference_round_trips_and_bad_ones_are_named(data):
    checked = validate_viewer_data(data)
    assert checked["terrain"]["reference"] == data["terrain"]["reference"]
    reference = data["terrain"]["reference"]
    for key, value, message in [
        ("speed", [-1.0] * len(reference["speed"]), "terrain.reference.speed"),
        ("time", reference["time"][::-1], "terrain.reference.time"),
        ("heading", reference["heading"][:-1], "terrain.reference.heading"),
        ("points", [[0.0, 0.0]], "terrain.reference.points"),
    ]:
        broken = {**data, "terrain": {**data["terrain"], "reference": {**reference, key: value}}}
        with pytest.raises(ValueError, match=message):
            validate_viewer_data(broken)


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory, data: dict[str, Any]) -> Iterator[Any]:
    yield from viewer_page(tmp_path_factory.mktemp("limit-viewer"), data)


def test_the_page_draws_the_reference_and_names_its_time(page, data):
    assert page.execute_script("return window.viewerErrors") == []
    key = page.find_element("id", "reference-key")
    assert key.is_displayed()
    assert f"{data['terrain']['reference']['time'][-1]:.2f} s" in key.text


def test_replay_overlays_the_reference_and_names_the_extra_without_casadi(
    tmp_path: Path, capsys, monkeypatch
):
    run = tmp_path / "run"
    train = ["train", "--quiet", "--generations", "2", "--population", "6", "--roads", "4",
             "--candidates", "100", "--validation-terrains", "0", "--out", str(run)]  # fmt: skip
    assert main(train) == 0
    assert main(["replay", str(run), "--reference"]) == 0
    assert "reference drive:" in capsys.readouterr().out
    assert '"reference":' in next(run.glob("replay-*.html")).read_text()
    monkeypatch.setitem(sys.modules, "casadi", None)
    assert main(["replay", str(run), "--reference", "--force"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and 'pip install "gacar[optimal]"' in error
