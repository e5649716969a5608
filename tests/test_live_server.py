"""The live page's server and feed (gacar.live): the token and Host checks, routes, bounded
connections that leave no thread or file behind, a run file read as it grows (a cut last
frame tolerated), the replay pages against gacar replay's own, the exported network and
the baseline on a validation road against gacar.road_drives' page, and the commands
(``gacar watch``, ``gacar train --watch``), a watched run's file byte for byte an
unwatched one's."""

from __future__ import annotations

import datetime
import http.client
import json
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from growing_runs import GrowingRun
from small_runs import RECORDED_RUN, SMALL

import gacar.runs.recorder
import gacar.terrain
import gacar.trainer
from gacar.cli import main
from gacar.errors import RunFileError
from gacar.live import LiveServer, RunFeed
from gacar.live.server import MAX_CONNECTIONS
from gacar.network_file import load_network
from gacar.networks import as_population
from gacar.road_drives import drive_data
from gacar.roads import seeded_terrain, training_seed_range, validation_seeds
from gacar.runs.codec import FRAME_BYTES, MAGIC
from gacar.runs.folder import BEST_NETWORK
from gacar.runs.load import load_run
from gacar.runs.replay import replay_generation, viewer_data
from gacar.test_system import MAX_TIME, hand_written_driver
from gacar.validation import Validator
from gacar.viewer import render_viewer

#: Trains runs and serves them: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

DATA_SCRIPT = re.compile(r'<script type="application/json" id="replay-data">(.*?)</script>', re.S)


def request(
    server: LiveServer, path: str, host: str | None = None, headers: dict | None = None
) -> tuple[int, bytes]:
    """GET ``path`` (the token is not added), with ``host`` as the Host header."""
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=30)
    try:
        conn.putrequest("GET", path, skip_host=True)
        conn.putheader("Host", f"127.0.0.1:{server.port}" if host is None else host)
        for name, value in (headers or {}).items():
            conn.putheader(name, value)
        conn.endheaders()
        response = conn.getresponse()
        return response.status, response.read()
    finally:
        conn.close()


def signed(server: LiveServer, path: str) -> str:
    return f"{path}{'&' if '?' in path else '?'}token={server.token}"


@pytest.fixture
def served(small_run: Path) -> Iterator[LiveServer]:
    with LiveServer(RunFeed.open(small_run), poll_seconds=0.05, heartbeat_seconds=0.2) as s:
        yield s.start()


def test_a_request_without_the_token_is_refused_with_nothing_of_the_run(
    served: LiveServer, small_run: Path
) -> None:
    for path in ("/", "/state", "/events", "/generation/0", "/nowhere", "/?token=wrong"):
        status, body = request(served, path)
        assert status == 403, path
        assert b"generation" not in body and str(small_run).encode() not in body
    assert request(served, f"/state?token={served.token}&token=again")[0] == 403
    assert request(served, signed(served, "/state"))[0] == 200


def test_a_foreign_host_is_refused(served: LiveServer) -> None:
    port = served.port
    for host in (f"evil.example:{port}", "evil.example", f"127.0.0.1:{port + 1}", "", "[::1"):
        status, body = request(served, signed(served, "/state"), host=host)
        assert status == 403, host
        assert b"max_fitness" not in body
    assert request(served, signed(served, "/state"), host=f"localhost:{port}")[0] == 200


def test_a_path_outside_the_routes_is_404(served: LiveServer) -> None:
    for path in ("/nowhere", "/../run.msgpack", "/run.msgpack", "/generation/", "/generation/x"):
        assert request(served, signed(served, path))[0] == 404, path
    status, body = request(served, signed(served, "/generation/99"))
    assert status == 404 and b"no generation 99" in body
    assert request(served, signed(served, "/generation/0?terrain=5"))[0] == 404
    assert request(served, signed(served, "/compare?a=0&terrain=0"))[0] == 404
    status, body = request(served, signed(served, "/drive?terrain=2"))  # it validates on 2
    assert status == 404 and body == b"no validation road 2 in the run (it has 0 to 1)\n"
    for bad in ("-1", "x", "1&terrain=0"):
        status, body = request(served, signed(served, f"/drive?terrain={bad}"))
        assert status == 404 and b"terrain must be a whole number from 0" in body, bad


def test_the_state_holds_every_generation_of_the_run(served: LiveServer, small_run: Path) -> None:
    status, body = request(served, signed(served, "/state"))
    data = json.loads(body)
    run = load_run(small_run)
    assert status == 200 and data["from"] == 0
    assert [r["generation"] for r in data["rows"]] == list(range(len(run.generations)))
    assert [r["max_fitness"] for r in data["rows"]] == [
        g.stats.max_fitness for g in run.generations
    ]
    state = data["state"]
    assert state["finished"] and state["done"] == state["total"] == len(run.generations)
    best = run.generation("best").stats
    assert state["exported"]["generation"] == best.generation
    assert state["exported"]["validation"]["completed"] == best.validation.completed


def test_a_generation_page_is_gacar_replays_viewer(served: LiveServer, small_run: Path) -> None:
    status, body = request(served, signed(served, "/generation/2"))
    expected = render_viewer(viewer_data(replay_generation(load_run(small_run), 2, 5, 0)))
    assert status == 200 and body.decode() == expected


def test_a_comparison_drives_both_exported_cars_on_the_first_ones_road(
    served: LiveServer, small_run: Path
) -> None:
    run = load_run(small_run)
    sides = {}
    for side in "ab":
        status, body = request(served, signed(served, f"/compare?a=0&b=3&terrain=0&side={side}"))
        assert status == 200
        sides[side] = json.loads(DATA_SCRIPT.search(body.decode())[1])
    assert [data["generation"] for data in sides.values()] == [0, 3]
    start = run.training_terrain(run.generations[0].terrain_seeds[0]).geometry().start
    for data in sides.values():
        assert len(data["cars"]) == 1
        assert data["cars"][0]["poses"][0][:2] == pytest.approx(list(start[:2]), abs=1e-3)
        assert "generation 0's training terrain 0" in data["title"]
    assert sides["a"]["terrain"] == sides["b"]["terrain"]


def test_a_drive_is_the_exported_network_and_the_baseline_on_a_validation_road(
    served: LiveServer, small_run: Path
) -> None:
    """The page of ``/drive?terrain=K`` is gacar.road_drives' page of the network the run
    exported (its best_network.json) and the hand-written driver on the run's validation
    road K; those roads are the validator's: on them the network scores what the run
    stored for it."""
    run = load_run(small_run)
    seed = run.config.terrain.seed
    seeds = validation_seeds(seed, 2, training_seed_range(seed))
    t = run.config.terrain
    terrains = [seeded_terrain(s, t.roads, t.straight_ratio, t.candidates) for s in seeds]
    exported = load_network(small_run / BEST_NETWORK)
    stored = run.generation("best").stats.validation
    validator = Validator(terrains, exported.layers, MAX_TIME, rays=exported.rays)
    rescored = validator.score(as_population(exported.genome), [stored.fitness], [0])[0]
    assert (rescored.completed, rescored.progress) == (stored.completed, stored.progress)
    for k, terrain in enumerate(terrains):
        status, body = request(served, signed(served, f"/drive?terrain={k}"))
        page = body.decode()
        title = json.loads(DATA_SCRIPT.search(page)[1])["title"]
        assert status == 200 and f"validation road {k} of 2 (seed {seeds[k]})" in title
        drivers = {"hand-written driver": hand_written_driver}
        expected = drive_data(
            terrain, terrain.track(), MAX_TIME, title, exported.genome, exported.layers, drivers,
            rays=exported.rays,
        )  # fmt: skip
        assert page == render_viewer(expected)


def _events(server: LiveServer, last: str | None = None) -> tuple[socket.socket, Any]:
    """An open event stream: its socket and a line reader."""
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=30)
    extra = f"Last-Event-ID: {last}\r\n" if last else ""
    sock.sendall(
        f"GET {signed(server, '/events')} HTTP/1.0\r\nHost: 127.0.0.1:{server.port}\r\n"
        f"{extra}\r\n".encode()
    )
    reader = sock.makefile("rb")
    assert b" 200 " in reader.readline()
    while reader.readline() not in (b"\r\n", b""):
        pass
    return sock, reader


def _next_event(reader: Any) -> tuple[str, dict]:
    """The next event's id and data (keep-alive comments skipped)."""
    ident, data = "", None
    while True:
        line = reader.readline().decode()
        assert line, "the stream ended"
        if line.startswith("id: "):
            ident = line[4:].strip()
        elif line.startswith("data: "):
            data = json.loads(line[6:])
        elif line == "\n" and data is not None:
            return ident, data


def test_events_follow_a_growing_run_and_resume_where_a_page_left(tmp_path: Path) -> None:
    run = GrowingRun(SMALL, tmp_path)
    try:
        run.step()
        with LiveServer(RunFeed.open(tmp_path), poll_seconds=0.05, heartbeat_seconds=0.2) as s:
            s.start()
            sock, reader = _events(s)
            with sock, reader:
                ident, first = _next_event(reader)
                assert [r["generation"] for r in first["rows"]] == [0]
                assert not first["state"]["finished"]
                run.step(2)
                seen = [0]
                while len(seen) < 3:
                    ident, data = _next_event(reader)
                    assert data["from"] == len(seen)
                    seen += [r["generation"] for r in data["rows"]]
                assert seen == [0, 1, 2] and ident.endswith("/3")
            run.finish()
            sock, reader = _events(s, last=ident)  # a reloaded page that had 3 generations
            with sock, reader:
                _, data = _next_event(reader)
                while not data["state"]["finished"]:
                    _, data = _next_event(reader)
                assert data["from"] == 3 or data["rows"] == []
                assert data["state"]["done"] == SMALL.generations
    finally:
        run.finish()


def test_the_feed_reads_a_file_cut_inside_its_last_frame(small_run: Path, tmp_path: Path) -> None:
    whole = (small_run / "run.msgpack").read_bytes()
    ends = load_run(small_run).end, len(whole)
    cut = tmp_path / "run.msgpack"
    two = _end_of_generation(small_run, 1)
    cut.write_bytes(whole[: two + 20])  # generation 2 cut 20 bytes into its frame
    feed = RunFeed.open(tmp_path)
    assert [r["generation"] for r in feed.snapshot.rows] == [0, 1]
    assert feed.snapshot.error is None and not feed.snapshot.finished
    cut.write_bytes(whole)
    os.utime(cut, ns=(time.time_ns(), time.time_ns() + 10**9))
    assert feed.poll()
    assert len(feed.snapshot.rows) == len(load_run(small_run).generations)
    assert feed.snapshot.run.end == ends[0] == ends[1]


def _end_of_generation(folder: Path, generation: int) -> int:
    """Where generation ``generation``'s frame ends in a run file (the signature, then
    frames of a 12-byte header, its first field the payload's length: the header
    record, then one a generation)."""
    whole = (folder / "run.msgpack").read_bytes()
    end = len(MAGIC)
    for _ in range(generation + 2):
        (length,) = struct.unpack_from("<I", whole, end)
        end += FRAME_BYTES + length
    return end


def test_a_damaged_run_is_refused_at_once_and_reported_later(
    small_run: Path, tmp_path: Path
) -> None:
    data = bytearray((small_run / "run.msgpack").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tmp_path / "run.msgpack").write_bytes(bytes(data))
    with pytest.raises(RunFileError, match="damaged"):
        RunFeed.open(tmp_path)
    feed = RunFeed(tmp_path)
    assert feed.poll() and "damaged" in feed.snapshot.error and feed.snapshot.run is None


def test_the_network_sizes_of_a_neat_run(neat_run: Path) -> None:
    run = load_run(neat_run)
    rows = RunFeed.open(neat_run).snapshot.rows
    for row, generation in zip(rows, run.generations, strict=True):
        graphs, car = generation.genomes, generation.stats.best_car
        assert row["best_nodes"] == graphs.nodes[car] and row["best_links"] == graphs.links[car]


def _settled(counts: Callable[[], tuple[int, int]], baseline: tuple[int, int]) -> tuple[int, int]:
    """``counts()`` once it is back to ``baseline`` (threads and sockets take a moment to
    end after their connection closes), or as it is after 10 s."""
    deadline = time.monotonic() + 10
    while (now := counts()) != baseline and time.monotonic() < deadline:
        time.sleep(0.05)
    return now


def _counts() -> tuple[int, int]:
    return threading.active_count(), len(os.listdir("/proc/self/fd"))


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="counts /proc/self/fd")
def test_fifty_connections_leave_no_thread_nor_file_behind(served: LiveServer) -> None:
    request(served, signed(served, "/state"))  # the server's own threads are running
    baseline = _settled(_counts, _counts())
    for k in range(50):
        kind = k % 5
        if kind == 0:
            assert request(served, signed(served, "/state"))[0] == 200
        elif kind == 1:
            assert request(served, "/state")[0] == 403
        elif kind == 2:
            assert request(served, signed(served, "/nowhere"))[0] == 404
        elif kind == 3:  # an event stream the page closes
            sock, reader = _events(served)
            _next_event(reader)
            reader.close()
            sock.close()
            _settled(lambda: (len(served.handlers), 0), (0, 0))  # its thread ends soon
        else:  # a connection closed before its request
            socket.create_connection(("127.0.0.1", served.port)).close()
    assert _settled(_counts, baseline) == baseline


def test_connections_past_the_limit_are_answered_503(served: LiveServer) -> None:
    baseline = _settled(_counts, _counts())
    held = [socket.create_connection(("127.0.0.1", served.port)) for _ in range(MAX_CONNECTIONS)]
    try:
        for sock in held:
            sock.sendall(b"GET / HTTP/1.0\r\n")  # a request not yet ended: its handler waits
        deadline = time.monotonic() + 10
        while len(served.handlers) < MAX_CONNECTIONS and time.monotonic() < deadline:
            time.sleep(0.02)
        assert request(served, signed(served, "/state"))[0] == 503
    finally:
        for sock in held:
            sock.close()
    assert _settled(_counts, baseline) == baseline
    assert request(served, signed(served, "/state"))[0] == 200


def test_closing_the_server_ends_every_thread_and_socket(small_run: Path) -> None:
    baseline = _settled(_counts, _counts())
    server = LiveServer(RunFeed.open(small_run), heartbeat_seconds=60).start()
    streams = [_events(server) for _ in range(3)]  # pages left open
    server.close()
    for sock, reader in streams:
        _, data = _next_event(reader)
        while not data["stopped"]:
            _, data = _next_event(reader)
        reader.close()
        sock.close()
    assert _settled(_counts, baseline) == baseline


def _one_line_error(result: subprocess.CompletedProcess) -> str:
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    return lines[0]


def _gacar(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "gacar.cli", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def test_watch_refuses_a_missing_foreign_or_damaged_run(small_run: Path, tmp_path: Path) -> None:
    assert "no such run file" in _one_line_error(_gacar("watch", str(tmp_path / "none")))
    assert "no such run file" in _one_line_error(_gacar("watch", str(tmp_path)))
    (tmp_path / "run.msgpack").write_text("hello")
    assert "not a gacar run file" in _one_line_error(_gacar("watch", str(tmp_path)))
    data = bytearray((small_run / "run.msgpack").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tmp_path / "run.msgpack").write_bytes(bytes(data))
    assert "damaged" in _one_line_error(_gacar("watch", str(tmp_path)))


def test_a_port_in_use_is_one_line_and_trains_nothing(small_run: Path, tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        line = _one_line_error(_gacar("watch", str(small_run), "--port", port, "--no-browser"))
        assert f"port {port}" in line and "in use" in line
        out = tmp_path / "run"
        train = _gacar(*RECORDED_RUN, "--out", str(out), "--watch", "--port", port)
        assert f"port {port}" in _one_line_error(train)
        assert not (out / "run.msgpack").exists()
    assert "options of --watch" in _one_line_error(_gacar("train", "--port", "8000"))


def test_gacar_watch_serves_until_ctrl_c(small_run: Path) -> None:
    command = [sys.executable, "-m", "gacar.cli", "watch", str(small_run), "--no-browser"]
    # faulthandler: a process that does not stop is made to print where its threads are.
    env = {**os.environ, "PYTHONFAULTHANDLER": "1"}
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        # Ctrl-C as from a terminal: a suite run in the background (``bash .ci/run &``)
        # passes SIGINT on ignored, and a Python started so never raises KeyboardInterrupt.
        preexec_fn=_default_sigint,
    )
    try:
        line = process.stdout.readline().decode()
        match = re.search(r"http://127\.0\.0\.1:(\d+)/\?token=(\S+)", line)
        assert match, line
        port, token = int(match[1]), match[2]
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        conn.request("GET", f"/state?token={token}")
        assert json.loads(conn.getresponse().read())["state"]["finished"]
        conn.close()
        process.send_signal(signal.SIGINT)
        try:
            code = process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGABRT)
            _, err = process.communicate(timeout=30)
            pytest.fail(f"gacar watch still ran 60 s after Ctrl-C; its threads:\n{err.decode()}")
        assert code == 0
    finally:
        process.kill()
        process.stdout.close()
        process.stderr.close()


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class _Clock:
    """A ``time`` module for the trainer and the terrain search whose ``perf_counter``
    ticks a quarter second a call, and a ``datetime`` whose ``now`` is one moment: the
    clock readings a run file holds (the header's creation time and terrain search time,
    each generation's wall time), the same in every run."""

    def __init__(self) -> None:
        self.ticks = 0

    def perf_counter(self) -> float:
        self.ticks += 1
        return self.ticks / 4

    class datetime(datetime.datetime):
        @classmethod
        def now(cls, tz: Any = None) -> Any:
            return datetime.datetime(2025, 1, 1, tzinfo=tz)


def _train_on_a_clock(args: list[str], monkeypatch: pytest.MonkeyPatch) -> None:
    for module in (gacar.trainer, gacar.terrain):  # a clock each: the page's terrains aside
        monkeypatch.setattr(module, "time", _Clock())
    monkeypatch.setattr(gacar.runs.recorder, "datetime", _Clock.datetime)
    assert main(args) == 0


def test_a_watched_run_writes_the_same_run_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same bytes, with the run's clocks made to read the same (:class:`_Clock`), and
    a page asking for everything while the watched run trains."""
    pages: list[int] = []
    start, close = LiveServer.start, LiveServer.close
    looking = threading.Event()

    def start_and_look(server: LiveServer) -> LiveServer:
        """Starts the server and a page that asks for everything while the run trains."""
        start(server)

        def look() -> None:
            while not looking.is_set():
                for path in ("/", "/state", "/generation/0"):
                    pages.append(request(server, signed(server, path))[0])

        server.looker = threading.Thread(target=look)
        server.looker.start()
        return server

    def look_and_close(server: LiveServer) -> None:
        """The page's last looks, at the finished run, then the server's end."""
        looking.set()
        server.looker.join()
        pages.extend(request(server, signed(server, f"/generation/{k}"))[0] for k in (0, 3))
        close(server)

    monkeypatch.setattr(LiveServer, "start", start_and_look)
    monkeypatch.setattr(LiveServer, "close", look_and_close)
    plain, watched = tmp_path / "plain", tmp_path / "watched"
    _train_on_a_clock([*RECORDED_RUN, "--out", str(plain)], monkeypatch)
    _train_on_a_clock(
        [*RECORDED_RUN, "--out", str(watched), "--watch", "--no-browser"], monkeypatch
    )
    assert pages[-2:] == [200, 200] and set(pages) <= {200, 404}
    assert len(load_run(watched).generations) == 4
    assert (plain / "run.msgpack").read_bytes() == (watched / "run.msgpack").read_bytes()
