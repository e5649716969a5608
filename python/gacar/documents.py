"""The check every saved gacar document starts with: its format tag and version."""

from __future__ import annotations

from typing import Any


def check_format(
    document: Any,
    *,
    fmt: str,
    version: int,
    error: type[Exception],
    where: str,
    what: str,
    oldest: int = 1,
    too_old: str = "",
) -> None:
    """Raises ``error`` unless ``document`` is a mapping tagged ``format == fmt`` with a
    ``version`` from ``oldest`` to ``version``: a newer one asks the user to upgrade
    gacar, an older one gets ``too_old``, the format's own words for what to do."""
    if not isinstance(document, dict) or document.get("format") != fmt:
        raise error(f"{where}: not a gacar {what} (format is not {fmt!r})")
    found = document.get("version")
    if isinstance(found, bool) or not isinstance(found, int) or found < 1:
        raise error(f"{where}: bad {what} version {found!r}")
    if found < oldest:
        raise error(f"{where}: {what} version {found} {too_old}")
    if found > version:
        raise error(
            f"{where}: {what} version {found} is newer than this gacar reads ({version}); "
            "upgrade gacar"
        )
