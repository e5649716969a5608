"""``gacar watch RUN``: the live page of a run that another ``gacar train`` is writing, or
of a finished one, served on this machine until Ctrl-C (:mod:`gacar.live`); the server
options here are ``gacar train --watch``'s too."""

from __future__ import annotations

import argparse
import ipaddress
import sys
import threading
import webbrowser
from pathlib import Path
from typing import Any

from gacar.live.feed import RunFeed
from gacar.live.server import LOCALHOST, LiveServer


def register(subparsers: Any) -> None:
    """Adds the ``watch`` sub-command."""
    parser = subparsers.add_parser(
        "watch",
        help="a local web page that follows a run as it trains, or browses a finished one",
        description=(
            "Serve the live page of a run folder: its charts growing and its latest "
            "generation's cars driving as another gacar train writes it, or any "
            "generation, terrain and car of a finished run, two generations side by side. "
            "The page only reads the run file; Ctrl-C stops the server."
        ),
    )
    parser.add_argument("run_path", type=Path, metavar="RUN", help="a run folder or run.msgpack")
    add_server_options(parser)
    parser.set_defaults(run=_run)


def port_argument(text: str) -> int:
    """``--port``: a TCP port, 1 to 65535."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port from 1 to 65535, got {text[:40]!r}")
    return value


def add_server_options(parser: argparse.ArgumentParser) -> None:
    """``--port``, ``--host`` and ``--no-browser``, the live page's server options."""
    parser.add_argument(
        "--port", type=port_argument, help="port of the live page (default: a free one)"
    )
    parser.add_argument(
        "--host",
        help=f"interface to serve on (default: {LOCALHOST}, this machine only; another "
        "one lets other machines read the run, with the page's address)",
    )
    parser.add_argument(
        "--no-browser", action="store_true", help="print the page's address, do not open it"
    )


def live_server(args: argparse.Namespace, feed: RunFeed) -> LiveServer:
    """The server of ``feed``'s run, bound as the options say: a port in use is one line
    here, before anything else is done; a host other than loopback is warned about at
    once (not at the end, as the CLI prints warnings: the server runs until then)."""
    host = args.host or LOCALHOST
    if not _loopback(host):
        print(
            f"gacar {args.command}: warning: --host {host} serves the run beyond this "
            "machine: whoever can reach it and has the page's address (its token) can read "
            "the run",
            file=sys.stderr,
            flush=True,
        )
    return LiveServer(feed, host, args.port or 0)


def server_options_given(args: argparse.Namespace) -> list[str]:
    """The server options given (for a command that serves only on request)."""
    given = {"--port": args.port is not None, "--host": args.host is not None}
    return [
        name for name, is_given in {**given, "--no-browser": args.no_browser}.items() if is_given
    ]


def open_page(server: LiveServer, args: argparse.Namespace, folder: Path, note: str = "") -> None:
    """Starts ``server``, prints its address (and ``note``) and opens it in the browser
    (unless ``--no-browser``)."""
    server.start()
    print(f"live page of {folder}: {server.url}{note}", flush=True)
    if not args.no_browser:
        webbrowser.open(server.url)


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _run(args: argparse.Namespace) -> int:
    feed = RunFeed.open(args.run_path)  # a missing, foreign or damaged run: one line
    server = live_server(args, feed)
    try:
        open_page(server, args, feed.path.parent, " (Ctrl-C stops it)")
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0
