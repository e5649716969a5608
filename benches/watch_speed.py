"""Training wall time with ``gacar train --watch`` against without: the same config run
plain, watched with no page open, watched with a page that follows the run as the live
page does (each generation on screen for its dwell, its lifetime within 5 to 30 s, as
page.html's ``dwellOf``), and watched with a page that asks for every latest generation
as soon as the one before arrived (``dwell=0``, the worst case: the server re-simulates
generation after generation beside the training).

Each row is the median of ``--repeats`` runs, the wall time ``gacar train`` reports in
its ``summary.json`` (set-up, training and its files); a run is ``gacar train --quiet``
of the default config cut to ``--generations``, in a fresh folder, in its own process.
The page is a thread of this script that reads the event stream and fetches the replay
pages, as the browser's page does (no browser: it would take the CPU it measures).

    python benches/watch_speed.py [--generations N] [--repeats N]
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

#: Seconds the live page keeps a generation on screen: its lifetime, within these.
DWELL = (5.0, 30.0)
VARIANTS = {
    "plain": (False, None),
    "--watch, no page": (True, None),
    "--watch, a page following (its dwell: the lifetime, 5 to 30 s)": (True, DWELL),
    "--watch, a page asking for every generation (dwell 0)": (True, (0.0, 0.0)),
}
_URL = re.compile(rb"http://127\.0\.0\.1:(\d+)/\?token=(\S+)")


def follow(port: int, token: str, dwell: tuple[float, float], pages: list[float]) -> None:
    """A page: the event stream, and the latest generation's replay page whenever the
    one shown has been on screen its lifetime, within ``dwell`` (the seconds each page
    took go to ``pages``)."""
    stream = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
    stream.request("GET", f"/events?token={token}")
    response = stream.getresponse()
    shown, since, lifetimes = -1, 0.0, []
    try:
        for line in response.fp:
            if line.startswith(b"data: "):
                data = json.loads(line[6:])
                lifetimes[data["from"] :] = [row["lifetime"] for row in data["rows"]]
                if data["stopped"]:
                    return
            latest = len(lifetimes) - 1
            wait = min(dwell[1], max(dwell[0], lifetimes[shown])) if shown >= 0 else 0.0
            if latest > shown and time.monotonic() - since >= wait:
                began = time.monotonic()
                page = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
                page.request("GET", f"/generation/{latest}?token={token}")
                page.getresponse().read()
                page.close()
                pages.append(time.monotonic() - began)
                shown, since = latest, time.monotonic()
    except OSError:  # the server stopped with the run
        return
    finally:
        stream.close()


def train(generations: int, watch: bool, dwell: tuple[float, float] | None) -> tuple[float, int]:
    """The wall time of one ``gacar train`` run and the replay pages its page fetched."""
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "run"
        command = [sys.executable, "-m", "gacar.cli", "train", "--quiet",
                   "--generations", str(generations), "--out", str(out)]  # fmt: skip
        if watch:
            command += ["--watch", "--no-browser"]
        process = subprocess.Popen(command, stdout=subprocess.PIPE)
        assert process.stdout is not None
        pages: list[float] = []
        page = None
        if watch:
            match = _URL.search(process.stdout.readline())
            assert match, "no live page address"
            if dwell is not None:
                args = (int(match[1]), match[2].decode(), dwell, pages)
                page = threading.Thread(target=follow, args=args, daemon=True)
                page.start()
        process.stdout.read()
        assert process.wait() == 0
        if page is not None:
            page.join(timeout=60)
        summary = json.loads((out / "summary.json").read_text())
        return summary["wall_seconds"], len(pages)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--generations", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"gacar train --quiet --generations {args.generations} (the default config), "
          f"median of {args.repeats}, {os.cpu_count()} cores")  # fmt: skip
    print("| run | wall time (s) | x plain | replay pages fetched |")
    print("| --- | ---: | ---: | ---: |")
    plain = None
    results = {name: [] for name in VARIANTS}
    for _ in range(args.repeats):  # interleaved, so that the machine's load falls on all
        for name, (watch, dwell) in VARIANTS.items():
            results[name].append(train(args.generations, watch, dwell))
    for name, runs in results.items():
        seconds = statistics.median(s for s, _ in runs)
        plain = plain or seconds
        pages = statistics.median(p for _, p in runs)
        print(f"| {name} | {seconds:.2f} | {seconds / plain:.2f} | {pages:g} |")


if __name__ == "__main__":
    main()
