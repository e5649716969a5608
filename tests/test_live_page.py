"""The live page in headless Chromium (selenium, as the viewer's tests): it follows a run
that trains while it is open, generation after generation without a reload, says when it
skips generations, and browses a finished run (a generation picked on the fitness chart,
a terrain of its panel, two generations side by side, the exported network and the
baseline driving a validation road to its end). Skipped without selenium,
Chromium or its driver (Debian: ``apt-get install chromium chromium-driver``)."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from growing_runs import GrowingRun
from small_runs import SMALL
from test_viewer import headless_chromium

from gacar.live import LiveServer, RunFeed
from gacar.runs.load import load_run

#: Trains runs, serves them and drives a browser: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

#: Seconds a page waits for what it should show.
WAIT = 30


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """A headless Chromium, shared by the module's tests."""
    driver = headless_chromium()
    try:
        yield driver
    finally:
        driver.quit()


def wait_for(driver: Any, script: str, *args: Any) -> Any:
    """The value of the JavaScript expression ``script`` once it is truthy."""
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, WAIT, poll_frequency=0.05).until(
        lambda d: d.execute_script(f"return {script}", *args)
    )


#: The generations the frames' viewers show, once every frame has loaded one.
FRAMES = """(() => {
  const frames = [...document.querySelectorAll('#frames iframe')];
  const shown = frames.map((f) => f.contentWindow && f.contentWindow.gacarViewer
    ? f.contentWindow.gacarViewer.data.generation : null);
  return frames.length && shown.every((g) => g !== null) ? shown : null;
})()"""


def shows(driver: Any, *generations: int) -> None:
    """Waits until the frames show ``generations``, in order."""
    wait_for(
        driver,
        f"JSON.stringify({FRAMES}) === arguments[0]",
        json.dumps(generations, separators=(",", ":")),
    )


@pytest.fixture
def growing(tmp_path: Path) -> Iterator[tuple[GrowingRun, LiveServer]]:
    """A run training in the test, its first generation in, and its live server."""
    run = GrowingRun(SMALL, tmp_path)
    try:
        run.step()
        with LiveServer(RunFeed.open(tmp_path), poll_seconds=0.05) as server:
            yield run, server.start()
    finally:
        run.finish()


def test_the_page_follows_a_run_as_it_trains(
    browser: Any, growing: tuple[GrowingRun, LiveServer]
) -> None:
    run, server = growing
    browser.get(server.url + "&dwell=0")
    wait_for(browser, "document.getElementById('state').textContent.includes(arguments[0])",
             "generation 0 \u00b7 1 of 5 done")  # fmt: skip
    shows(browser, 0)
    assert browser.find_element("id", "phase").text == "training"
    browser.execute_script("window.sameLoad = true")
    run.step(2)
    wait_for(browser, "document.getElementById('state').textContent.includes(arguments[0])",
             "generation 2 \u00b7 3 of 5 done")  # fmt: skip
    shows(browser, 2)
    run.finish()
    wait_for(browser, "document.getElementById('phase').textContent === 'finished'")
    shows(browser, 4)
    assert browser.execute_script("return window.sameLoad") is True  # never reloaded
    assert browser.execute_script("return window.liveErrors") == []


def test_the_page_says_it_skips_generations(
    browser: Any, growing: tuple[GrowingRun, LiveServer]
) -> None:
    run, server = growing
    browser.get(server.url + "&dwell=3")
    shows(browser, 0)
    run.step(3)  # much faster than the 3 s a generation stays on the page
    shows(browser, 3)
    notice = browser.find_element("id", "notice").text
    assert "skipped 2 generations (1\u20132)" in notice, notice


def test_the_page_survives_the_servers_end(browser: Any, small_run: Path) -> None:
    server = LiveServer(RunFeed.open(small_run), poll_seconds=0.05).start()
    try:
        browser.get(server.url)
        shows(browser, len(load_run(small_run).generations) - 1)
    finally:
        server.close()
    wait_for(browser, "document.getElementById('notice').textContent.includes('gacar watch')")
    assert browser.find_element("id", "phase").text == "finished"


@pytest.fixture
def browsing(browser: Any, small_run: Path) -> Iterator[Any]:
    """The page of the finished small run."""
    with LiveServer(RunFeed.open(small_run), poll_seconds=0.05) as server:
        server.start()
        browser.get(server.url)
        shows(browser, len(load_run(small_run).generations) - 1)
        yield browser


def click_generation(driver: Any, generation: int) -> None:
    """Clicks the fitness chart where it draws ``generation``."""
    from selenium.webdriver import ActionChains

    chart = driver.find_element("id", "fitness")
    count = driver.execute_script("return window.gacarLive.rows.length")
    left, right = 44, 44  # the chart's margins (PAD in page.html)
    x = left + generation / (count - 1) * (chart.size["width"] - left - right)
    offset = x - chart.size["width"] / 2  # selenium offsets from the element's centre
    ActionChains(driver).move_to_element_with_offset(chart, round(offset), 0).click().perform()


def test_the_browser_picks_a_generation_on_the_fitness_chart(
    browsing: Any, small_run: Path
) -> None:
    click_generation(browsing, 1)
    shows(browsing, 1)
    assert not browsing.find_element("id", "follow").is_selected()
    click_generation(browsing, 2)
    shows(browsing, 2)
    assert browsing.find_element("id", "generation").get_attribute("value") == "2"


def test_the_browser_picks_a_terrain_and_a_car(browsing: Any, small_run: Path) -> None:
    from selenium.webdriver.support.ui import Select

    terrains = len(load_run(small_run).generations[1].terrain_seeds)
    click_generation(browsing, 1)
    shows(browsing, 1)
    select = Select(browsing.find_element("id", "terrain"))
    assert [o.text for o in select.options] == [str(k) for k in range(terrains)]
    if terrains > 1:
        select.select_by_value(str(terrains - 1))
        wait_for(
            browsing,
            "document.querySelector('#frames iframe').contentWindow.document.title"
            ".includes(arguments[0])",
            f"training terrain {terrains - 1}",
        )
    car = browsing.find_element("id", "car")
    car.send_keys("3\n")
    wait_for(
        browsing,
        "document.querySelector('#frames iframe').contentWindow.gacarViewer.state.selected === 3",
    )


def test_the_browser_compares_two_generations_on_one_road(browsing: Any, small_run: Path) -> None:
    click_generation(browsing, 3)
    shows(browsing, 3)
    browsing.find_element("id", "other").send_keys("0")
    browsing.find_element("id", "compare").click()
    shows(browsing, 3, 0)
    cars = browsing.execute_script(
        "return [...document.querySelectorAll('#frames iframe')]"
        ".map((f) => f.contentWindow.gacarViewer.data.cars.length)"
    )
    assert cars == [1, 1]
    browsing.find_element("id", "single").click()
    shows(browsing, 3)


#: For each point (x, y) of the road, how many of the 5 x 5 pixels around it on the
#: viewer's canvas are in the colour ``arguments[1]`` (a car's box is filled in the colour
#: of its state; the selected car's rays, 1.5 px wide, may cross another car).
CAR_PIXELS = """(() => {
  const viewer = document.querySelector('#frames iframe').contentWindow;
  const canvas = viewer.document.getElementById('track'), ctx = canvas.getContext('2d');
  const ratio = canvas.width / canvas.clientWidth;
  return arguments[0].map(([x, y]) => {
    const [px, py] = viewer.gacarViewer.toScreen(x, y);
    const [cx, cy] = [Math.round(px * ratio), Math.round(py * ratio)];
    const pixels = ctx.getImageData(cx - 2, cy - 2, 5, 5).data;
    let count = 0;
    for (let i = 0; i < pixels.length; i += 4) {
      if (arguments[1].every((value, c) => pixels[i + c] === value)) count += 1;
    }
    return count;
  });
})()"""
#: The viewer's colour of a running car (COLOR.running in viewer.html): #ffd23f.
RUNNING_RGB = [0xFF, 0xD2, 0x3F]


def test_the_exported_network_and_the_baseline_drive_a_validation_road(
    browsing: Any, small_run: Path
) -> None:
    from selenium.webdriver.support.ui import Select

    assert [o.text for o in Select(browsing.find_element("id", "road")).options] == ["0", "1"]
    Select(browsing.find_element("id", "road")).select_by_value("1")
    browsing.find_element("id", "drive").click()
    viewer = "document.querySelector('#frames iframe').contentWindow.gacarViewer"
    title = wait_for(browsing, f"{viewer} && {viewer}.data.title")
    assert "validation road 1 of 2" in title
    assert not browsing.find_element("id", "follow").is_selected()
    data = browsing.execute_script(f"return {viewer}.data")
    assert [car["name"] for car in data["cars"]] == ["network", "hand-written driver"]
    # It plays on open: the clock moves by itself.
    start = browsing.execute_script(f"return {viewer}.state.time")
    assert browsing.execute_script(f"return {viewer}.state.playing")
    wait_for(browsing, f"{viewer}.state.time > arguments[0]", start)
    # Both cars drawn: paused at the recorded pose where, both still running, they are
    # furthest apart (neither centre under the other car's box), the view zoomed on them
    # (a car 40 px long), the pixels around each car's centre are in the running colour.
    interval = data["dt"] * data["pose_every"]
    network, hand = (np.array(car["poses"]) for car in data["cars"])
    running = min(car["alive_time"] for car in data["cars"]) - interval
    poses = min(len(network), len(hand), int(running / interval))
    apart = np.linalg.norm(network[:poses, :2] - hand[:poses, :2], axis=1)
    k = int(apart.argmax())
    assert apart[k] > np.hypot(*data["car_size"]) / 2 + 0.5
    frame = "document.querySelector('#frames iframe').contentDocument"
    browsing.execute_script(
        f"""if ({viewer}.state.playing) {frame}.getElementById('play').click();
        Object.assign({viewer}.state.view, {{ scale: 9, cx: arguments[1], cy: arguments[2] }});
        const slider = {frame}.getElementById('time');
        slider.value = arguments[0]; slider.dispatchEvent(new Event('input'));""",
        k * data["pose_every"],
        *((network[k, :2] + hand[k, :2]) / 2).tolist(),
    )
    time.sleep(0.2)
    centres = [network[k, :2].tolist(), hand[k, :2].tolist()]
    counts = browsing.execute_script(f"return {CAR_PIXELS}", centres, RUNNING_RGB)
    assert counts == [25, 25]
    browsing.find_element("id", "single").click()
    shows(browsing, len(load_run(small_run).generations) - 1)
