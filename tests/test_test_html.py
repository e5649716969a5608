"""``gacar test --html``: the tested network and the baseline driving a test road to its end
in the viewer, the network drawn; bad input is one line, exit 2."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path
from typing import Any

import pytest
from small_runs import SMALL, record
from test_viewer import DATA_SCRIPT, viewer_page

from gacar.cli import main
from gacar.viewer import validate_viewer_data

#: Tests trained networks and drives a browser: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

#: Fewer roads than the default 100, of the default size.
TERRAINS = ["--terrains", "3"]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("test-html")
    record(SMALL, folder / "run.msgpack")  # cars of a lifetime of 4 to 8 s
    return folder


def page_data(path: Path) -> dict[str, Any]:
    match = DATA_SCRIPT.search(path.read_text(encoding="utf-8"))
    assert match is not None
    return json.loads(match.group(1))


@pytest.fixture(scope="module")
def tested(run_folder: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict]:
    """The JSON report of a test of the run's best network and the data of its page of
    road 1."""
    html = tmp_path_factory.mktemp("pages") / "test.html"
    args = ["test", str(run_folder), *TERRAINS, "--json", "--html", str(html), "--html-road", "1"]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(args) == 0
    return json.loads(out.getvalue()), page_data(html)


def test_the_page_shows_the_network_and_the_baseline_to_the_end(tested) -> None:
    report, data = tested
    assert validate_viewer_data(data) == data
    network, baseline = data["cars"]
    assert network["name"] == "network" and baseline["name"] == "hand-written driver"
    # The drives the test reported, on road 1: the same times.
    assert network["alive_time"] == report["per_terrain"][1]["alive_time"]
    assert baseline["alive_time"] == report["baseline"]["per_terrain"][1]["alive_time"]
    assert f"seed {report['per_terrain'][1]['seed']}" in data["title"]
    # Driven to the end of the road, not to the training lifetime (at most 8 s): every car
    # crashed, finished or drove the test's whole time limit.
    assert baseline["finished"] and baseline["alive_time"] > 8.0
    for car in data["cars"]:
        assert car["crashed"] or car["finished"] or car["alive_time"] == report["max_time"]
    assert len(network["network"]["nodes"]) == 17  # 10-5-2: nine rays and the speed in
    assert len(network["network"]["activations"]) == len(network["poses"])
    assert "network" not in baseline


#: True once the viewer has started playing.
STARTED = "return Boolean(window.gacarViewer && window.gacarViewer.state.time > 0)"


def test_the_page_opens_playing_the_network(tested, tmp_path: Path) -> None:
    for driver in viewer_page(tmp_path, tested[1]):
        from selenium.webdriver.support.ui import WebDriverWait

        WebDriverWait(driver, 30).until(lambda d: d.execute_script(STARTED))
        assert driver.execute_script("return window.viewerErrors") == []
        assert driver.execute_script("return window.gacarViewer.state.playing")
        assert driver.find_element("id", "selected-title").text == "Car 0 · network"
        assert driver.find_element("id", "network").get_attribute("data-nodes") == "17"  # 10-5-2


def test_without_baseline_the_network_drives_alone(run_folder: Path, tmp_path: Path) -> None:
    html = tmp_path / "alone.html"
    assert main(["test", str(run_folder), *TERRAINS, "--no-baseline", "--html", str(html)]) == 0
    assert [car["name"] for car in page_data(html)["cars"]] == ["network"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--html-road", "3"], "--html-road must be 0 to 2 (the test's roads), got 3"),
        (["--html-road", "-1"], "--html-road must be 0 to 2"),
        ("exists", "already exists; --force writes over it"),
        ("run file", "run file"),
        ("no folder", "no folder"),
    ],
)
def test_bad_html_options_are_one_line(run_folder, tmp_path, capsys, extra, message) -> None:
    html = tmp_path / "page.html"
    if extra == "exists":
        html.write_text("<html></html>")
    elif extra == "run file":
        html = run_folder / "run.msgpack"
    elif extra == "no folder":
        html = tmp_path / "missing" / "page.html"
    options = extra if isinstance(extra, list) else []
    assert main(["test", str(run_folder), *TERRAINS, "--html", str(html), *options]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    if extra == "exists":
        assert html.read_text() == "<html></html>"


def test_html_road_needs_html(run_folder, capsys) -> None:
    assert main(["test", str(run_folder), *TERRAINS, "--html-road", "1"]) == 2
    assert "--html-road picks the road of the --html page" in capsys.readouterr().err
