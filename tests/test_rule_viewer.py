"""The replay viewer on roads with rules: the data carries the road's rules and each car's
infractions, bad rule data is refused by name, and in headless Chromium the page draws the
lights in the colour their cycle gives at the slider's time, the pedestrians, and a table
column per infraction (skipped without Chromium, as the viewer's own browser tests)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from test_viewer import _pixels, sample_data, viewer_page

from gacar.cli import main
from gacar.runs.load import load_run
from gacar.runs.replay import replay_generation, viewer_data
from gacar.viewer import validate_viewer_data

#: Trains a run and drives a browser: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

#: A light cycling green 2 s, yellow 1 s, red 3 s (the sample cars drive 10 s at most).
LIGHT = [0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 1.0, 3.0, 0.0]
RED, GREEN, PEDESTRIAN = (0xE0, 0x31, 0x31), (0x2F, 0xB3, 0x44), (0xFF, 0x8C, 0x1A)


def ruled_data() -> dict[str, Any]:
    """The viewer's sample data with a light, a stop sign, a sign and a walker placed on
    its road, and infractions for every car."""
    data = sample_data(cars=6)
    lines = data["terrain"]["checkpoints"]
    x1, y1, x2, y2 = lines[4]
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    data["terrain"]["rules"] = {  # each where nothing else is drawn over it
        "limit_signs": [[*lines[1], 50.0], [*lines[2], None]],
        "stop_lines": [[x1, y1, x2, y2, *LIGHT[4:]], [*lines[7], 0, 0, 0, 0, 0]],
        "pedestrians": [[cx - 8, cy, cx + 8, cy, 2.0, 1.0, 0.0, 0.3]],
    }
    for k, car in enumerate(data["cars"]):
        car["infractions"] = {"red_lights": k, "stop_signs": 0, "pedestrians_hit": 0,
                              "speeding_time": 0.5 * k}  # fmt: skip
    return data


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("terrain", "rules", "limit_signs"), [[0, 0, 1, 1]], "km/h or None"),
        (("terrain", "rules", "limit_signs"), [[0, 0, 1, 1, -5]], r"limit_signs\[0\]\[4\]"),
        (("terrain", "rules", "stop_lines"), [[0, 0, 1, 1]], "stop_lines"),
        (("terrain", "rules", "lanes"), [], "unknown keys"),
        (("cars", 0, "infractions", "red_lights"), -1, "red_lights"),
        (("cars", 0, "infractions", "horn"), 1, "unknown keys"),
    ],
)
def test_bad_rule_data_is_refused_by_name(path, value, message):
    data = ruled_data()
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    with pytest.raises(ValueError, match=message):
        validate_viewer_data(data)


def test_a_rule_runs_replay_page_carries_its_rules_and_infractions(tmp_path):
    args = ["train", "--quiet", "--rules", "--population", "12", "--roads", "8",
            "--candidates", "100", "--validation-terrains", "0", "--generations", "1"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path)]) == 0
    run = load_run(tmp_path)
    data = viewer_data(replay_generation(run, 0))
    rules = data["terrain"]["rules"]
    terrain = run.training_terrain(run.generations[0].terrain_seeds[0])
    drawn = run.config.terrain.rules.draw(terrain).core(terrain)
    assert len(rules["stop_lines"]) == len(drawn.stop_lines)
    assert len(rules["pedestrians"]) == len(drawn.pedestrians)
    for car, red in zip(
        data["cars"], run.generations[0].measurements["red_lights"][0], strict=True
    ):
        assert car["infractions"]["red_lights"] == red
    assert validate_viewer_data(data)["terrain"]["rules"] == rules
    plain = tmp_path / "plain"
    assert main([*args[:2], *args[3:], "--out", str(plain)]) == 0
    plain_data = viewer_data(replay_generation(load_run(plain), 0))
    assert "rules" not in plain_data["terrain"]
    assert "infractions" not in plain_data["cars"][0]


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    yield from viewer_page(tmp_path_factory.mktemp("rule-viewer"), ruled_data())


def _at(driver: Any, seconds: float) -> np.ndarray:
    """The track canvas with the slider (which counts steps) at ``seconds``."""
    driver.execute_script(
        """const slider = document.getElementById("time");
           slider.value = String(Math.round(arguments[0] * 50));
           slider.dispatchEvent(new Event("input"));""",
        seconds,
    )
    return _pixels(driver, "track")


def _count(pixels: np.ndarray, rgb: tuple[int, int, int]) -> int:
    return int(np.count_nonzero((pixels == rgb).all(axis=2)))


def test_the_page_draws_the_rules_and_a_column_per_infraction(page):
    assert page.execute_script("return window.viewerErrors") == []
    assert not page.find_element("id", "errors").is_displayed()
    assert _count(_at(page, 0.0), PEDESTRIAN) > 0
    headers = [th.text.rstrip(" ▲▼") for th in page.find_elements("css selector", "thead th")]
    assert headers[-4:] == ["red", "stop", "peds", "speed s"]


def test_a_light_takes_the_colour_its_cycle_gives_at_the_sliders_time(page):
    # Green for the first 2 s of its 6 s cycle, red from 3 s to 6 s.
    green, red = _at(page, 1.0), _at(page, 4.0)
    assert _count(green, GREEN) > 0 and _count(red, GREEN) == 0
    assert _count(red, RED) > _count(green, RED)
