"""The live page's HTTP server: the standard library's ``ThreadingHTTPServer``, read-only,
serving one run (:class:`~gacar.live.feed.RunFeed`) to a browser on this machine.

Every request must carry the server's random token (``?token=``, made by
:func:`secrets.token_urlsafe`) and a ``Host`` header naming the address the server is
bound to (or ``localhost`` when that is a loopback address, or any IP literal when bound
to every interface): anything else is answered 403 with nothing of the run, so that
neither another local user nor a web page that rebinds a DNS name to 127.0.0.1 can read
the run. Paths outside the routes are 404. At most :data:`MAX_CONNECTIONS` requests are
handled at once (of them at most :data:`MAX_STREAMS` event streams): one more is
answered 503 at once. Each connection serves one request (HTTP/1.0) and has a socket
timeout, so that a connection closed or left idle ends its thread and closes its socket.

Routes (``GET``): ``/`` the live page; ``/state`` every generation's row and the state
line as JSON; ``/events`` the same as Server-Sent Events, one event each time the run
file gains a generation (or the run ends), from where a reconnecting page left off
(``Last-Event-ID``); ``/generation/N?terrain=K`` the replay viewer of generation N on
training terrain K; ``/compare?a=N&b=M&terrain=K&side=a|b`` one side of two
generations' exported cars on one road; ``/drive?terrain=K`` the exported network so far
and the baseline beside it on validation road K, each to the road's end
(:mod:`gacar.live.views`).
"""

from __future__ import annotations

import ipaddress
import json
import re
import secrets
import select
import socket
import threading
import time
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any
from urllib.parse import parse_qs, urlsplit

from gacar.errors import GacarError, ReplayMismatch
from gacar.live.feed import RunFeed, Snapshot, run_state
from gacar.live.views import PageCache, comparison_page, drive_page, generation_page

#: The default interface: this machine only.
LOCALHOST = "127.0.0.1"
#: Requests handled at once; one more is answered 503.
MAX_CONNECTIONS = 16
#: Event streams open at once (each is one of the connections).
MAX_STREAMS = 4
#: Seconds between the server's looks at the run file.
POLL_SECONDS = 0.5
#: Seconds between keep-alive comments on an idle event stream (for proxies and
#: browsers that drop a silent connection).
HEARTBEAT_SECONDS = 10.0
#: Seconds between an event stream's looks at whether its page closed it.
GONE_SECONDS = 0.25
#: Socket timeout of a connection (reading a request, writing an answer).
SOCKET_TIMEOUT = 30.0
_GENERATION_PATH = re.compile(r"/generation/(\d{1,9})")


class LiveServer:
    """The server of ``feed``'s run, bound to ``host``:``port`` (0: a free port) when made,
    so that a port in use or a host that cannot be bound is a :class:`GacarError` before
    anything else starts; :meth:`start` starts serving and following the run file,
    :meth:`close` (or leaving a ``with`` block) tells the open pages what the run file
    holds last, ends every stream and thread and closes every socket."""

    def __init__(
        self,
        feed: RunFeed,
        host: str = LOCALHOST,
        port: int = 0,
        *,
        poll_seconds: float = POLL_SECONDS,
        heartbeat_seconds: float = HEARTBEAT_SECONDS,
    ) -> None:
        self.feed = feed
        self.token = secrets.token_urlsafe(24)
        self.pages = PageCache()
        self.poll_seconds = poll_seconds
        self.heartbeat_seconds = heartbeat_seconds
        self.connections = threading.BoundedSemaphore(MAX_CONNECTIONS)
        self.streams = threading.BoundedSemaphore(MAX_STREAMS)
        self.changed = threading.Condition()
        self.stopping = False
        self._unfollow = threading.Event()
        self._threads: list[threading.Thread] = []
        #: The threads handling a request now (each ends with its connection).
        self.handlers: set[threading.Thread] = set()
        self._httpd = _bind(host, port, self)
        self.host, self.port = host, self._httpd.server_address[1]

    @property
    def url(self) -> str:
        """The page's address, token included (a wildcard bind is reached at 127.0.0.1)."""
        host = LOCALHOST if _is_wildcard(self.host) else self.host
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{self.port}/?token={self.token}"

    def start(self) -> LiveServer:
        """Serves in one thread and follows the run file in another (both daemons)."""
        for target, name in ((self._httpd.serve_forever, "serve"), (self._follow, "follow")):
            thread = threading.Thread(target=target, name=f"gacar-live-{name}", daemon=True)
            thread.start()
            self._threads.append(thread)
        return self

    def _follow(self) -> None:
        """Polls the run file (this thread alone); wakes the event streams at each change."""
        while not self._unfollow.is_set():
            self._poll()
            self._unfollow.wait(self.poll_seconds)

    def _poll(self) -> None:
        if self.feed.poll():
            with self.changed:
                self.changed.notify_all()

    def close(self) -> None:
        """Reads the run file a last time, sends it to the open pages, then stops."""
        self._unfollow.set()
        for thread in self._threads:
            if thread.name.endswith("follow"):
                thread.join()
        self._poll()
        with self.changed:
            self.stopping = True
            self.changed.notify_all()
        if self._threads:
            self._httpd.shutdown()
        self._httpd.server_close()
        for thread in [*self._threads, *self.handlers.copy()]:
            thread.join(timeout=SOCKET_TIMEOUT)
        self._threads = []

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def host_allowed(self, header: str | None) -> bool:
        """Whether a request's ``Host`` header names this server (see the module)."""
        if not header:
            return False
        try:
            parts = urlsplit("//" + header)
            name, port = parts.hostname, parts.port or 80
        except ValueError:
            return False
        if name is None or port != self.port:
            return False
        bound = self.host.lower().strip("[]")
        if name == bound or (name == "localhost" and _is_loopback(bound)):
            return True
        return _is_wildcard(bound) and _is_ip(name)

    def token_given(self, query: dict[str, list[str]]) -> bool:
        """Whether a request's query holds the server's token."""
        given = query.get("token", [""])
        return len(given) == 1 and secrets.compare_digest(given[0], self.token)

    def wait(self, version: int, gone: Callable[[], bool]) -> Snapshot | None:
        """The snapshot once it is newer than ``version`` (at most a heartbeat later
        the current one); None once the server stops or ``gone()`` (the page closed its
        stream: looked at every :data:`GONE_SECONDS`)."""
        deadline = time.monotonic() + self.heartbeat_seconds
        with self.changed:
            while not (self.stopping or self.feed.snapshot.version != version):
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self.changed.wait(min(left, GONE_SECONDS))
                if gone():
                    return None
            if self.stopping:
                return None
        return self.feed.snapshot


def _bind(host: str, port: int, live: LiveServer) -> _HTTPServer:
    """The HTTP server bound to ``host``:``port``, or one line saying why it cannot be."""
    try:
        family = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0][0]
    except (socket.gaierror, UnicodeError) as exc:
        raise GacarError(f"--host {host}: not an address of this machine ({exc})") from None
    server_class = type("_HTTPServer", (_HTTPServer,), {"address_family": family})
    try:
        httpd = server_class((host, port), _Handler)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        hint = "; choose another --port, or leave it out for a free one" if port else ""
        raise GacarError(f"cannot serve on {host} port {port}: {reason}{hint}") from None
    httpd.live = live
    return httpd


def _is_wildcard(host: str) -> bool:
    return host.strip("[]") in ("", "0.0.0.0", "::")


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def _is_loopback(name: str) -> bool:
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return name == "localhost"


class _HTTPServer(ThreadingHTTPServer):
    """A threading server that handles at most :data:`MAX_CONNECTIONS` requests at once."""

    daemon_threads = True
    live: LiveServer

    def process_request(self, request: Any, client_address: Any) -> None:
        if not self.live.connections.acquire(blocking=False):
            _refuse(request)
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self.live.connections.release()
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        handlers = self.live.handlers
        handlers.add(threading.current_thread())
        try:
            super().process_request_thread(request, client_address)
        finally:
            handlers.discard(threading.current_thread())
            self.live.connections.release()


def _refuse(request: socket.socket) -> None:
    """Answers 503 on a connection past the limit, without a thread."""
    try:
        request.settimeout(1.0)
        request.sendall(
            b"HTTP/1.0 503 Service Unavailable\r\nContent-Length: 0\r\n"
            b"Retry-After: 1\r\nConnection: close\r\n\r\n"
        )
    except OSError:
        pass


class _Handler(BaseHTTPRequestHandler):
    """One request: the checks of the module docstring, then its route."""

    server: _HTTPServer
    timeout = SOCKET_TIMEOUT
    server_version = "gacar-live"
    sys_version = ""

    def log_message(self, format: str, *args: Any) -> None:
        """Quiet: the training's terminal is not the server's log."""

    def do_GET(self) -> None:
        live = self.server.live
        url = urlsplit(self.path)
        query = parse_qs(url.query, keep_blank_values=True)
        if not live.host_allowed(self.headers.get("Host")):
            self._text(HTTPStatus.FORBIDDEN, "forbidden: this server answers its own address")
            return
        if not live.token_given(query):
            self._text(HTTPStatus.FORBIDDEN, "forbidden: the page's address carries a token")
            return
        try:
            if url.path == "/":
                self._send(HTTPStatus.OK, "text/html; charset=utf-8", _page())
            elif url.path == "/state":
                self._json(_state(live.feed.snapshot))
            elif url.path == "/events":
                self._events()
            elif match := _GENERATION_PATH.fullmatch(url.path):
                self._generation(int(match[1]), query)
            elif url.path == "/compare":
                self._compare(query)
            elif url.path == "/drive":
                self._drive(query)
            else:
                self._text(HTTPStatus.NOT_FOUND, f"not found: {url.path[:80]}")
        except ReplayMismatch as exc:
            self._text(HTTPStatus.INTERNAL_SERVER_ERROR, str(exc))
        except GacarError as exc:
            self._text(HTTPStatus.NOT_FOUND, str(exc))

    def _generation(self, generation: int, query: dict[str, list[str]]) -> None:
        live = self.server.live
        run = _run_of(live.feed.snapshot)
        terrain = _whole(query, "terrain", 0)
        key = ("generation", run.header["created"], generation, terrain)
        page = live.pages.get(key, lambda: generation_page(run, generation, terrain))
        self._send(HTTPStatus.OK, "text/html; charset=utf-8", page.encode())

    def _compare(self, query: dict[str, list[str]]) -> None:
        live = self.server.live
        run = _run_of(live.feed.snapshot)
        a, b = _whole(query, "a", None), _whole(query, "b", None)
        terrain = _whole(query, "terrain", 0)
        side = query.get("side", ["a"])[0]
        key = ("compare", run.header["created"], a, b, terrain, side)
        page = live.pages.get(key, lambda: comparison_page(run, a, b, terrain, side))
        self._send(HTTPStatus.OK, "text/html; charset=utf-8", page.encode())

    def _drive(self, query: dict[str, list[str]]) -> None:
        """The exported network so far and the baseline on validation road ``terrain``:
        made again only once another generation is exported."""
        live = self.server.live
        run = _run_of(live.feed.snapshot)
        terrain = _whole(query, "terrain", 0)
        exported = run.generation("best").stats
        key = ("drive", run.header["created"], exported.generation, exported.best_car, terrain)
        page = live.pages.get(key, lambda: drive_page(run, terrain))
        self._send(HTTPStatus.OK, "text/html; charset=utf-8", page.encode())

    def _events(self) -> None:
        """Server-Sent Events: the rows the page lacks and the state line, at each change;
        a comment every heartbeat, so that a closed page's stream ends."""
        live = self.server.live
        if not live.streams.acquire(blocking=False):
            self._text(HTTPStatus.SERVICE_UNAVAILABLE, "too many open pages")
            return
        try:
            self.send_response(HTTPStatus.OK)
            self.send_header("Content-Type", "text/event-stream; charset=utf-8")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            snapshot = live.feed.snapshot
            sent = _resumed(self.headers.get("Last-Event-ID"), snapshot)
            version = -1
            while snapshot is not None:
                if snapshot.version != version:
                    sent = self._event(snapshot, sent)
                    version = snapshot.version
                else:
                    self.wfile.write(b": alive\n\n")
                    self.wfile.flush()
                snapshot = live.wait(version, self._gone)
            if live.stopping:
                self._event(live.feed.snapshot, sent, stopped=True)
        except OSError:  # the page went away (a broken pipe, a reset, a timeout)
            pass
        finally:
            live.streams.release()

    def _gone(self) -> bool:
        """Whether the page closed its stream (it sends nothing after its request, so
        its socket turns readable only at its end)."""
        readable, _, _ = select.select([self.connection], [], [], 0)
        return bool(readable)

    def _event(self, snapshot: Snapshot, sent: int, stopped: bool = False) -> int:
        """Sends the rows from ``sent`` on and the state; returns the rows sent in all."""
        start = sent if sent <= len(snapshot.rows) else 0
        data = {**_state(snapshot, start), "stopped": stopped}
        created = "" if snapshot.run is None else snapshot.run.header["created"]
        text = json.dumps(data, separators=(",", ":"), allow_nan=False)
        self.wfile.write(f"id: {created}/{len(snapshot.rows)}\ndata: {text}\n\n".encode())
        self.wfile.flush()
        return len(snapshot.rows)

    def _json(self, data: Any) -> None:
        text = json.dumps(data, separators=(",", ":"), allow_nan=False)
        self._send(HTTPStatus.OK, "application/json", text.encode())

    def _text(self, status: HTTPStatus, message: str) -> None:
        self._send(status, "text/plain; charset=utf-8", (message + "\n").encode())

    def _send(self, status: HTTPStatus, kind: str, body: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Referrer-Policy", "no-referrer")
        self.end_headers()
        self.wfile.write(body)


def _state(snapshot: Snapshot, start: int = 0) -> dict[str, Any]:
    """The page's data: the state line, and every row from ``start`` on."""
    return {"state": run_state(snapshot), "from": start, "rows": list(snapshot.rows[start:])}


def _resumed(last_event: str | None, snapshot: Snapshot) -> int:
    """The rows a reconnecting page already has (its ``Last-Event-ID``, when it names this
    run); 0 for a new page."""
    if not last_event or snapshot.run is None:
        return 0
    created, _, count = last_event.rpartition("/")
    if created != snapshot.run.header["created"] or not count.isdigit():
        return 0
    return int(count)


def _run_of(snapshot: Snapshot) -> Any:
    if snapshot.run is None:
        raise GacarError(snapshot.error or "the run file holds no header yet")
    return snapshot.run


def _whole(query: dict[str, list[str]], name: str, default: int | None) -> int:
    """Query parameter ``name`` as a whole number from 0 (``default`` when absent)."""
    values = query.get(name)
    if not values:
        if default is None:
            raise GacarError(f"the address lacks {name}=N")
        return default
    if len(values) != 1 or not values[0].isdigit() or len(values[0]) > 9:
        raise GacarError(f"{name} must be a whole number from 0, got {values[0][:20]!r}")
    return int(values[0])


def _page() -> bytes:
    """The live page (the package resource ``gacar/live/page.html``)."""
    return resources.files("gacar.live").joinpath("page.html").read_bytes()
