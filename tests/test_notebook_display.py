"""Notebook display: a run, a replayed generation, a test report and a terrain show the
viewer inline, an iframe whose ``srcdoc`` is the page (no server), that renders in
Chromium."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from small_runs import NEAT, SMALL, record
from test_viewer import DATA_SCRIPT, ROAD_RGB, _pixels, _share, viewer_page

from gacar import test_system
from gacar.networks import member
from gacar.runs.load import load_run
from gacar.runs.replay import DRAWN_NETWORKS, replay_generation
from gacar.terrain import generate_terrain
from gacar.viewer import validate_viewer_data

#: Drives a browser: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

IFRAME = re.compile(r'^<iframe srcdoc="([^"]*)" sandbox="allow-scripts"[^>]*></iframe>$')


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    folder = tmp_path_factory.mktemp("notebook")
    loaded = {}
    for name, config in (("ga", SMALL), ("neat", NEAT)):
        record(config, folder / f"{name}.msgpack")
        loaded[name] = load_run(folder / f"{name}.msgpack")
    return loaded


def shown(displayed: Any) -> tuple[str, dict[str, Any]]:
    """The page inside ``displayed``'s inline HTML, and the data in that page (checked)."""
    found = IFRAME.match(displayed._repr_html_())
    assert found is not None
    page = html.unescape(found.group(1))
    data = DATA_SCRIPT.search(page)
    assert data is not None
    value = json.loads(data.group(1))
    assert validate_viewer_data(value) == value
    return page, value


@pytest.mark.parametrize("kind", ["ga", "neat"])
def test_a_run_shows_its_best_generation(runs, kind) -> None:
    run = runs[kind]
    _, data = shown(run)
    best = run.generation("best")
    assert data["generation"] == best.stats.generation
    assert len(data["cars"]) == 12
    drawn = [car for car in data["cars"] if "network" in car]
    assert len(drawn) == DRAWN_NETWORKS
    # The fittest cars are the drawn ones.
    fitness = sorted((car["fitness"] for car in data["cars"]), reverse=True)
    assert sorted((car["fitness"] for car in drawn), reverse=True) == fitness[:DRAWN_NETWORKS]
    if kind == "neat":  # each graph drawn with its own nodes: inputs and evaluated nodes
        genomes = best.genomes
        counts = {10 + genomes.nodes[k] for k in range(len(genomes))}  # 10 inputs: nine rays
        assert {len(car["network"]["nodes"]) for car in drawn} <= counts


def test_a_replayed_generation_shows_itself(runs) -> None:
    _, data = shown(replay_generation(runs["ga"], 2, pose_every=3))
    assert data["generation"] == 2 and data["pose_every"] == 3


def test_a_test_report_shows_its_network_and_the_baseline(runs) -> None:
    run = runs["ga"]
    best = run.generation("best")
    network = member(best.genomes, best.stats.best_car)
    report = test_system.test_network(network, run.config.layers, terrains=2, rays=run.config.rays)
    _, data = shown(report)
    assert [car["name"] for car in data["cars"]] == ["network", "hand-written driver"]
    assert data["cars"][0]["alive_time"] == report.results[0].alive_time
    controller = test_system.test_controller(test_system.hand_written_driver, terrains=2)
    _, data = shown(controller)
    assert [car["name"] for car in data["cars"]] == ["controller"]
    assert data["cars"][0]["alive_time"] == controller.results[0].alive_time
    by_hand = test_system.TestReport(0, 20, 0.4, 10, 120.0, report.results)
    assert by_hand._repr_html_() is None  # nothing kept to drive: the plain repr


def test_a_terrain_shows_the_hand_written_driver_on_it() -> None:
    terrain = generate_terrain(seed=4, roads=6, candidates=100)
    _, data = shown(terrain)
    (car,) = data["cars"]
    assert car["name"] == "hand-written driver" and car["finished"]
    assert data["terrain"]["bounds"] == list(terrain.bounds)


#: True once the viewer has drawn its map and started playing.
DRAWN = """const canvas = document.getElementById("track");
           return Boolean(window.gacarViewer && canvas && canvas.width > 1
                          && window.gacarViewer.state.time > 0);"""


@pytest.mark.parametrize("what", ["run", "terrain"])
def test_the_inline_page_renders_in_chromium(runs, tmp_path: Path, what: str) -> None:
    displayed = runs["neat"] if what == "run" else generate_terrain(seed=4, roads=6, candidates=100)
    _, data = shown(displayed)
    notebook = tmp_path / "notebook.html"
    notebook.write_text(f"<!DOCTYPE html><html><body>{displayed._repr_html_()}</body></html>")
    for driver in viewer_page(tmp_path, data):  # a browser; the notebook loaded in it
        driver.get(notebook.as_uri())
        driver.switch_to.frame(driver.find_element("tag name", "iframe"))
        from selenium.webdriver.support.ui import WebDriverWait

        WebDriverWait(driver, 30).until(lambda d: d.execute_script(DRAWN))
        assert driver.execute_script("return window.viewerErrors") == []
        severe = [entry for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]
        assert severe == []
        assert driver.execute_script("return document.title") == data["title"]
        pixels = _pixels(driver, "track")
        assert (
            _share(pixels, ROAD_RGB) > 0.005 and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20
        )
        assert driver.execute_script("return window.gacarViewer.state.time") > 0  # it plays
        nodes = driver.find_element("id", "network").get_attribute("data-nodes")
        selected = data["cars"][driver.execute_script("return window.gacarViewer.state.selected")]
        expected = len(selected["network"]["nodes"]) if "network" in selected else 0
        assert int(nodes) == expected
