"""The live training page: ``gacar train --watch`` and ``gacar watch RUN`` serve a local
web page that follows a run as it trains (its charts growing, the latest generation's
cars driving) and browses a finished one (any generation, terrain and car, two
generations side by side, the exported network and the baseline driving a validation
road to its end).

The page only reads the run file (:class:`~gacar.live.feed.RunFeed`); the cars it shows
are re-simulated from the stored genomes (:mod:`gacar.live.views`), so watching changes
nothing a run writes. :class:`~gacar.live.server.LiveServer` serves it on this machine
only, behind a random token.
"""

from __future__ import annotations

import webbrowser
from pathlib import Path

from gacar.live.feed import RunFeed
from gacar.live.server import LOCALHOST, LiveServer

__all__ = ["LiveServer", "RunFeed", "watch"]


def watch(
    run: str | Path, host: str = LOCALHOST, port: int = 0, browser: bool = True
) -> LiveServer:
    """Serves the live page of the run folder (or run file) ``run`` and opens it in the
    browser (unless not ``browser``); returns the started server, whose ``url`` is the
    page and whose ``close()`` stops it. A missing, foreign or damaged run is a
    :class:`~gacar.errors.RunFileError`, a port that cannot be bound a
    :class:`~gacar.errors.GacarError`."""
    server = LiveServer(RunFeed.open(run), host, port).start()
    if browser:
        webbrowser.open(server.url)
    return server
