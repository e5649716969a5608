"""The documentation's screenshots of the live page and of the replay viewer's network
drawing, made by a real run in headless Chromium (selenium), never by hand.

It trains the default config (``TrainConfig()``) for ``--generations`` in a thread, a
pause after each generation so that the page is caught mid-run, serves the run as
``gacar train --watch`` does, and once ``--at`` generations are in saves

- ``docs/images/live.png``: the live page following the run (its charts, the state line,
  the latest generation's cars a few seconds into their drive);
- ``docs/images/network.png``: the replay viewer of the run's exported generation so far,
  its selected car's network drawn as it drives.

    python benches/screenshots.py [--generations N] [--at N] [--out docs/images]
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.support.ui import WebDriverWait

from gacar.config import TrainConfig
from gacar.live import LiveServer, RunFeed
from gacar.runs.folder import RUN_FILE, RunRecorder
from gacar.trainer import Trainer

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
WINDOW = "1400,860"
#: Seconds of driving the replays have shown when the pictures are taken.
PLAYED = 6.0


def train(folder: Path, generations: int, stop: threading.Event) -> threading.Thread:
    """Trains the default config into ``folder`` in a thread, 0.2 s between generations."""
    trainer = Trainer(replace(TrainConfig(), generations=generations))
    recorder = RunRecorder(trainer, folder / RUN_FILE)

    def pause(trainer: Trainer, generation: object) -> None:
        time.sleep(0.2)
        if stop.is_set():
            raise KeyboardInterrupt

    def run() -> None:
        try:
            trainer.run([recorder, pause])
        except KeyboardInterrupt:
            pass
        finally:
            recorder.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def browser() -> webdriver.Chrome:
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu", f"--window-size={WINDOW}"):
        options.add_argument(argument)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


def until(driver: webdriver.Chrome, script: str, seconds: float = 120) -> object:
    return WebDriverWait(driver, seconds, poll_frequency=0.1).until(
        lambda d: d.execute_script(f"return {script}")
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--generations", type=int, default=120)
    parser.add_argument("--at", type=int, default=60, help="generations in at the pictures")
    parser.add_argument("--out", type=Path, default=Path("docs/images"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(temporary)
        training = train(folder, args.generations, stop)
        while not (folder / RUN_FILE).exists():
            time.sleep(0.05)
        driver = browser()
        try:
            with LiveServer(RunFeed(folder)) as server:
                server.start()
                while len(server.feed.snapshot.rows) < args.at:
                    time.sleep(0.1)
                # Each generation stays on the page long enough to be photographed.
                driver.get(server.url + "&dwell=60")
                frame = "document.querySelector('#frames iframe')"
                until(driver, f"{frame} && {frame}.contentWindow.gacarViewer")
                time.sleep(PLAYED)
                driver.save_screenshot(str(args.out / "live.png"))
                print(args.out / "live.png")
                exported = driver.execute_script(
                    "return window.gacarLive.state.exported.generation"
                )
                driver.get(server.url.replace("/?", f"/generation/{exported}?"))
                until(driver, "!document.getElementById('network-panel').hidden")
                time.sleep(PLAYED)
                driver.save_screenshot(str(args.out / "network.png"))
                print(args.out / "network.png")
                stop.set()
                training.join(timeout=120)
        finally:
            driver.quit()


if __name__ == "__main__":
    main()
