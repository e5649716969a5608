"""The HTML replay viewer: the page it writes, its data checks, and the page in a real browser.

The browser tests drive headless Chromium through selenium and are skipped when either is
missing (Debian: ``apt-get install chromium chromium-driver``; ``pip install selenium``).
"""

from __future__ import annotations

import base64
import copy
import json
import math
import re
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import gacar
from gacar.geometry import road_outlines
from gacar.network_drawing import drawn_networks
from gacar.terrain import generate_terrain
from gacar.viewer import PLACEHOLDER, render_viewer, validate_viewer_data, write_viewer

#: Drives a browser: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
ROAD_RGB = (0x55, 0x57, 0x5B)
CHART_MAX_RGB = (0x4C, 0x8D, 0xFF)
# A title that would end the data's <script> element early if it were not escaped.
TITLE = "replay test </script><script>window.injected = 1</script> & <!-- done"
DATA_SCRIPT = re.compile(r'<script type="application/json" id="replay-data">(.*?)</script>', re.S)


def sample_data(
    cars: int = 20, pose_every: int = 5, seed: int = 0, drawn: int = 3
) -> dict[str, Any]:
    """A viewer data dict of random networks driving a small real terrain, as plain lists,
    the networks of the ``drawn`` fittest cars drawn.

    Ray lengths come from a BatchSim car placed at each recorded pose; poses and rays are
    rounded as the viewer stores them, so that the data round-trips through the page exactly.
    """
    terrain = generate_terrain(seed=seed, roads=6, candidates=200)
    geometry = terrain.geometry(8)
    track = terrain.track()
    sim = gacar.Simulator(track)
    genomes = np.random.default_rng(seed).uniform(-1, 1, (cars, sim.genome_size))
    genomes = genomes.astype(np.float32)
    result = sim.evaluate(genomes, 10.0, record=gacar.Record(pose_every=pose_every))
    fitness = result.checkpoint_score + 0.1 * result.distance
    fittest = np.argsort(-fitness, kind="stable")[:drawn].tolist()
    networks = drawn_networks(sim, genomes, fittest, result, 10.0, pose_every)
    probe = gacar.BatchSim(track, 1, sensors=sim.sensors)
    probe.reset()
    car_list = []
    for k in range(cars):
        poses = result.poses[k, : result.pose_lengths[k]].astype(np.float64)
        rays = []
        for pose in poses:
            probe._core.reset(starts=pose[None, :], indices=[0])
            rays.append(probe.ray_lengths()[0].astype(np.float64))
        poses[:, :2] = np.round(poses[:, :2], 3)
        poses[:, 2] = np.round(poses[:, 2], 4)
        finish_time = float(result.finish_time[k])
        car_list.append(
            {
                **({"network": networks[k]} if k in networks else {}),
                "poses": poses.tolist(),
                "rays": np.round(rays, 3).tolist(),
                "fitness": float(fitness[k]),
                "checkpoint_score": float(result.checkpoint_score[k]),
                "crashed": bool(result.crashed[k]),
                "finished": bool(result.completed[k]),
                "finish_time": None if math.isnan(finish_time) else finish_time,
                "alive_time": float(result.alive_time[k]),
            }
        )
    generations = list(range(12))
    return {
        "title": TITLE,
        "generation": 7,
        "dt": 1 / gacar.STEPS_PER_SECOND,
        "pose_every": pose_every,
        "terrain": {
            "bounds": list(terrain.bounds),
            "roads": [outline.tolist() for outline in road_outlines(terrain)],
            "rails": geometry.rails.tolist(),
            "checkpoints": geometry.checkpoints.tolist(),
            "scores": geometry.scores.tolist(),
            "start": list(geometry.start),
            "finish": geometry.finish,
        },
        "sensor_angles": list(sim.sensors.angles),
        "sensor_range": sim.sensors.range,
        "car_size": [sim.car.length, sim.car.width],
        "cars": car_list,
        "chart": {
            "generations": generations,
            "max_fitness": [10.0 + 4 * g for g in generations],
            "mean_fitness": [2.0 + 1.5 * g for g in generations],
        },
    }


@pytest.fixture(scope="module")
def data() -> dict[str, Any]:
    return sample_data()


def _embedded(page: str) -> Any:
    match = DATA_SCRIPT.search(page)
    assert match is not None
    return json.loads(match.group(1))


# ---- the page as text ----------------------------------------------------------------------


def test_page_needs_no_network(data: dict[str, Any]) -> None:
    page = render_viewer(data)
    assert "http://" not in page and "https://" not in page
    assert not re.search(r"<(script|img|link|iframe)[^>]*\b(src|href)=", page)
    assert PLACEHOLDER not in page


def test_data_is_inlined_and_round_trips(data: dict[str, Any]) -> None:
    assert _embedded(render_viewer(data)) == data


def test_script_end_in_the_title_is_escaped(data: dict[str, Any]) -> None:
    page = render_viewer(data)
    data_text = DATA_SCRIPT.search(page).group(1)
    assert "<" not in data_text and ">" not in data_text
    assert _embedded(page)["title"] == TITLE


def test_numpy_input_gives_the_same_page(data: dict[str, Any]) -> None:
    arrays = copy.deepcopy(data)
    arrays["terrain"]["rails"] = np.array(data["terrain"]["rails"])
    arrays["terrain"]["finish"] = np.int64(data["terrain"]["finish"])
    arrays["sensor_angles"] = np.array(data["sensor_angles"], dtype=np.float32)
    for car in arrays["cars"]:
        car["poses"] = np.array(car["poses"])
        car["crashed"] = np.bool_(car["crashed"])
        car["fitness"] = np.float64(car["fitness"])
    assert render_viewer(arrays) == render_viewer(
        {**data, "sensor_angles": arrays["sensor_angles"].tolist()}
    )


def test_write_viewer(tmp_path: Path, data: dict[str, Any]) -> None:
    path = tmp_path / "replay.html"
    write_viewer(path, data)
    assert path.read_text(encoding="utf-8") == render_viewer(data)


def test_template_is_a_package_resource() -> None:
    from importlib import resources

    template = resources.files("gacar").joinpath("viewer.html").read_text(encoding="utf-8")
    assert template.count(PLACEHOLDER) == 1


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    """A mutation setting ``path`` ("cars.0.fitness") to ``value``, or deleting it (...)."""

    def mutate(data: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node: Any = data
        for key in parents:
            node = node[int(key)] if isinstance(node, list) else node[key]
        key = int(last) if isinstance(node, list) else last
        if value is ...:
            del node[key]
        else:
            node[key] = value

    return mutate


#: The network of the fittest car of :func:`sample_data` (with its default seed).
NET = "cars.5.network"

BAD = {
    "not a mapping": (lambda d: d.clear(), "data: missing keys"),
    "missing key": (_set("cars.0.fitness", ...), r"cars\[0\]: missing keys \['fitness'\]"),
    "unknown key": (_set("colour", "red"), r"unknown keys \['colour'\]"),
    "title not a string": (_set("title", 3), "title: expected a string"),
    "dt zero": (_set("dt", 0.0), "dt: expected a number > 0"),
    "pose_every float": (_set("pose_every", 5.0), "pose_every: expected a whole number"),
    "fitness nan": (_set("cars.3.fitness", math.nan), r"cars\[3\]\.fitness: expected a finite"),
    "crashed not bool": (_set("cars.1.crashed", 1), r"cars\[1\]\.crashed: expected true"),
    "fitness bool": (_set("cars.1.fitness", True), r"cars\[1\]\.fitness: expected a number"),
    "short pose": (_set("cars.2.poses.1", [1.0, 2.0]), r"cars\[2\]\.poses\[1\]: expected 3"),
    "wrong pose count": (_set("cars.0.alive_time", 3.0), r"cars\[0\]\.poses: expected 31 poses"),
    "ray count": (_set("cars.0.rays.0", [1.0]), r"cars\[0\]\.rays\[0\]: expected 5 numbers"),
    "finish index": (_set("terrain.finish", 10_000), "terrain.finish: 10000 >= "),
    "scores length": (_set("terrain.scores", [1.0]), "terrain.scores: expected"),
    "bounds order": (_set("terrain.bounds", [0, 0, -1, 1]), "terrain.bounds: expected xmin"),
    "no cars": (_set("cars", []), "cars: expected at least one car"),
    "chart lengths": (_set("chart.max_fitness", [1.0]), "chart.max_fitness: expected 12"),
    "cars not a list": (_set("cars", "cars"), "cars: expected a list"),
    "name not a string": (_set("cars.0.name", 7), r"cars\[0\]\.name: expected a string"),
    "no nodes": (_set(f"{NET}.nodes", []), r"network\.nodes: expected at least one node"),
    "node kind": (_set(f"{NET}.nodes.3.kind", "bias"), r"nodes\[3\]\.kind: expected one of"),
    "node label": (_set(f"{NET}.nodes.0.label", None), r"nodes\[0\]\.label: expected a str"),
    "node layer": (_set(f"{NET}.nodes.0.layer", -1), r"nodes\[0\]\.layer: expected >= 0"),
    "node key": (_set(f"{NET}.nodes.0.bias", 1.0), r"nodes\[0\]: missing keys \[\], unknown"),
    "link end": (_set(f"{NET}.links.0", [0, 99, 1.0]), r"links\[0\]: expected node indices"),
    "link half": (_set(f"{NET}.links.0", [0.5, 7, 1.0]), r"links\[0\]: expected node indices"),
    "link back": (_set(f"{NET}.links.0", [7, 0, 1.0]), r"links\[0\]: a link must go to"),
    "weight nan": (_set(f"{NET}.links.1.2", math.nan), r"links\[1\]\[2\]: expected a finite"),
    "activation rows": (
        _set(f"{NET}.activations", [[0.0] * 13]),
        r"activations: expected \d+ rows",
    ),
    "activation width": (_set(f"{NET}.activations.0", [0.0]), r"activations\[0\]: expected 13"),
    "network key": (_set(f"{NET}.bias", []), r"network: missing keys \[\], unknown keys"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_data_raises_value_error(data: dict[str, Any], case: str) -> None:
    mutate, message = BAD[case]
    bad = copy.deepcopy(data)
    mutate(bad)
    with pytest.raises(ValueError, match=message):
        render_viewer(bad)


def test_validation_keeps_good_data(data: dict[str, Any]) -> None:
    assert validate_viewer_data(data) == data


# ---- the page in headless Chromium ---------------------------------------------------------


def headless_chromium() -> Any:
    """A headless Chromium (1400 by 900 pixels, its console log kept); the test is skipped
    without selenium, Chromium or its driver. The caller quits it."""
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    for program in (CHROMIUM, CHROMEDRIVER):
        if shutil.which(program) is None:
            pytest.skip(f"{program} is missing (apt-get install chromium chromium-driver)")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,900"):
        options.add_argument(argument)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


def viewer_page(folder: Path, data: dict[str, Any]) -> Iterator[Any]:
    """A headless Chromium showing the viewer of ``data`` (written into ``folder``),
    freshly loaded; the test is skipped without selenium, Chromium or its driver."""
    driver = headless_chromium()
    try:
        path = folder / "replay.html"
        write_viewer(path, data)
        driver.get(path.as_uri())
        yield driver
    finally:
        driver.quit()


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory, data: dict[str, Any]) -> Iterator[Any]:
    """A headless Chromium showing the viewer of ``data``, freshly loaded."""
    yield from viewer_page(tmp_path_factory.mktemp("viewer"), data)


def _pixels(driver: Any, canvas_id: str) -> np.ndarray:
    """The canvas's pixels as an (H, W, 3) uint8 array."""
    width, height, flat = driver.execute_script(
        """const canvas = document.getElementById(arguments[0]);
           const image = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height);
           let text = "";
           for (let i = 0; i < image.data.length; i += 0x8000) {
             text += String.fromCharCode(...image.data.subarray(i, i + 0x8000));
           }
           return [canvas.width, canvas.height, btoa(text)];""",
        canvas_id,
    )
    rgba = np.frombuffer(base64.b64decode(flat), dtype=np.uint8).reshape(height, width, 4)
    return rgba[:, :, :3]


def _share(pixels: np.ndarray, rgb: tuple[int, int, int]) -> float:
    return float((pixels == rgb).all(axis=2).mean())


def _selected(driver: Any) -> str:
    return driver.find_element("id", "selected-title").text


def test_page_loads_without_errors(page: Any) -> None:
    assert page.execute_script("return window.viewerErrors") == []
    severe = [entry for entry in page.get_log("browser") if entry["level"] == "SEVERE"]
    assert severe == []
    assert page.title == TITLE
    assert page.execute_script("return window.injected === undefined")
    assert not page.find_element("id", "errors").is_displayed()


def test_canvases_are_drawn(page: Any) -> None:
    pixels = _pixels(page, "track")
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20
    assert _share(pixels, ROAD_RGB) > 0.005  # the road surface, in terrain_plot's colour
    assert _share(_pixels(page, "chart"), CHART_MAX_RGB) > 0  # the max fitness line


def test_table_lists_every_car_by_fitness(page: Any, data: dict[str, Any]) -> None:
    rows = page.find_elements("css selector", "#car-rows tr")
    assert len(rows) == len(data["cars"])
    fitness = [float(row.find_elements("tag name", "td")[1].text) for row in rows]
    assert fitness == sorted(fitness, reverse=True)
    best = max(range(len(data["cars"])), key=lambda k: data["cars"][k]["fitness"])
    assert _selected(page) == f"Car {best}"  # the fittest car is selected at first


def test_header_click_sorts(page: Any, data: dict[str, Any]) -> None:
    header = page.find_element("css selector", 'th[data-key="index"]')
    header.click()  # a new column sorts descending first
    assert page.find_element("css selector", "#car-rows td").text == str(len(data["cars"]) - 1)
    header.click()
    assert page.find_element("css selector", "#car-rows td").text == "0"


def test_play_advances_the_time_slider(page: Any) -> None:
    slider = page.find_element("id", "time")
    page.execute_script(
        "arguments[0].value = 0; arguments[0].dispatchEvent(new Event('input'))", slider
    )
    play = page.find_element("id", "play")
    if "Pause" in play.text:  # still playing since the page opened
        play.click()
    play.click()
    time.sleep(0.6)
    play.click()  # pause
    value = int(slider.get_attribute("value"))
    assert value > 0
    assert "Play" in play.text
    time.sleep(0.2)
    assert int(slider.get_attribute("value")) == value  # paused: the clock stands still


def test_selecting_a_car(page: Any, data: dict[str, Any]) -> None:
    # The car to click on the map at the end of the replay: the one that stopped furthest
    # from every other car's final pose.
    finals = np.array([car["poses"][-1][:2] for car in data["cars"]])
    gaps = np.linalg.norm(finals[:, None] - finals[None], axis=2) + np.eye(len(finals)) * 1e9
    target = int(gaps.min(axis=1).argmax())

    # A click on a table row selects that car (here: any other than the target).
    row = next(
        row
        for row in page.find_elements("css selector", "#car-rows tr")
        if row.find_element("tag name", "td").text not in (str(target), _selected(page)[4:])
    )
    row.click()
    assert _selected(page) == f"Car {row.find_element('tag name', 'td').text}"
    assert "selected" in row.get_attribute("class")

    # A click on the map selects the car under the pointer.
    page.execute_script(
        "arguments[0].value = arguments[0].max; arguments[0].dispatchEvent(new Event('input'))",
        page.find_element("id", "time"),
    )
    x, y = page.execute_script("return window.gacarViewer.toScreen(...arguments)", *finals[target])
    canvas = page.find_element("id", "track")
    from selenium.webdriver import ActionChains

    size = canvas.size
    ActionChains(page).move_to_element_with_offset(
        canvas, round(x - size["width"] / 2), round(y - size["height"] / 2)
    ).click().perform()
    assert _selected(page) == f"Car {target}"
    page.save_screenshot("/tmp/gacar_viewer.png")  # for a look by eye


def test_the_page_opens_playing(tmp_path: Path, data: dict[str, Any]) -> None:
    for driver in viewer_page(tmp_path, data):
        time.sleep(0.5)  # no click
        assert driver.execute_script("return window.gacarViewer.state.playing")
        assert int(driver.find_element("id", "time").get_attribute("value")) > 0
        assert "Pause" in driver.find_element("id", "play").text


def test_the_selected_cars_network_is_drawn(page: Any, data: dict[str, Any]) -> None:
    drawn = [k for k, car in enumerate(data["cars"]) if "network" in car]
    best = max(range(len(data["cars"])), key=lambda k: data["cars"][k]["fitness"])
    assert best in drawn and len(drawn) == 3
    select = "window.gacarViewer.select(arguments[0])"
    page.execute_script(select, best)
    canvas = page.find_element("id", "network")
    # The paper's network: 6 inputs, 5 hidden neurons, 2 outputs; 6 x 5 + 5 x 2 links.
    assert canvas.get_attribute("data-nodes") == "13"
    assert canvas.get_attribute("data-links") == "40"
    assert "13 nodes, 40 links" in page.find_element("id", "network-size").text
    pixels = _pixels(page, "network")
    links = _share(pixels, (0x3C, 0xC4, 0x6B)) + _share(pixels, (0xE5, 0x38, 0x3B))
    assert links > 0 and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20
    marked = page.find_elements("css selector", "#car-rows tr.drawn")
    assert sorted(int(row.find_element("tag name", "td").text) for row in marked) == drawn
    other = next(k for k in range(len(data["cars"])) if k not in drawn)
    page.execute_script(select, other)
    assert canvas.get_attribute("data-nodes") == "0" and not canvas.is_displayed()
    assert "networks of 3 cars only" in page.find_element("id", "network-note").text
    page.execute_script(select, best)


#: The map canvas's backing-store width and the width its on-screen size asks for.
TRACK_WIDTHS = """const c = document.getElementById("track");
                  return [c.width, Math.round(c.clientWidth * window.devicePixelRatio)];"""


def _refitted_track_width(driver: Any, before: int) -> int:
    """The map canvas's width once it has changed from ``before``, checked to match the
    canvas's on-screen size."""
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, 10).until(lambda d: d.execute_script(TRACK_WIDTHS)[0] != before)
    width, wanted = driver.execute_script(TRACK_WIDTHS)
    assert width == wanted
    return width


def test_a_resize_keeps_the_view_and_fits_the_canvas(tmp_path: Path, data: dict[str, Any]) -> None:
    """The map's backing store follows the window's size; the user's pan and zoom stay."""
    for driver in viewer_page(tmp_path, data):
        driver.execute_script(
            "Object.assign(window.gacarViewer.state.view, { scale: 7.5, cx: 3, cy: -2 })"
        )
        width = driver.execute_script(TRACK_WIDTHS)[0]
        driver.set_window_size(1000, 800)
        assert _refitted_track_width(driver, width) < width
        view = driver.execute_script("return window.gacarViewer.state.view")
        assert (view["scale"], view["cx"], view["cy"]) == (7.5, 3, -2)


def test_the_map_follows_its_own_size_not_only_the_windows(
    tmp_path: Path, data: dict[str, Any]
) -> None:
    """Inside an iframe the map's canvas can change size with no resize event (the frame's
    script ran before the frame had its width): the map is laid out again, not stretched."""
    for driver in viewer_page(tmp_path, data):
        width = driver.execute_script(TRACK_WIDTHS)[0]
        driver.execute_script("document.body.style.width = '700px'")  # the window stays
        assert _refitted_track_width(driver, width) < width
        assert _share(_pixels(driver, "track"), ROAD_RGB) > 0.005
