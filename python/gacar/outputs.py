"""Whether a command may write a path: the one rule every gacar command that writes a file
checks, for every file it will write, before it does any work.

No command writes over what it did not make. A path is resolved first (symlinks followed:
what counts is the file that would change), then refused with :class:`OutputRefused`
(one line and exit 2 from the CLI) where it is

- a run file (``run.msgpack``'s signature, even cut short, or a JSON run file) or a
  network file (JSON tagged ``gacar-network``), unless a network file is what is written;
- a file another process holds the lock of (a run file being written; the run writer
  holds ``fcntl.flock`` on it, and a shared non-blocking lock attempt tells);
- anything already in a run folder (one holding ``run.msgpack``) that the command does
  not own. A command owns its own files in the folder of the run it reads (``gacar plot
  RUN``'s charts, ``gacar replay``'s ``replay-*.html``, ``gacar formats``' figures,
  ``gacar train``'s summary, network and charts in its run folder): it re-makes those
  without ``--force``, as that is its job, so long as each is still of its kind;
- a folder, a device or anything else that is not a plain file, or a path in a folder
  that does not exist;
- an existing file of another kind than the one written (a text file as ``--png``), even
  with ``force``;
- an existing file of the written kind (an HTML page for ``--html``, a PNG image for
  ``--png``) anywhere else: only with ``force``.

A new file may be made anywhere whose folder exists (in a run folder too: it writes over
nothing), and an empty file holds nothing to lose. The check only reads, and locks
nothing that a writer could trip on but for the instant of the attempt. Kinds are told by
content, never by name. A run folder is the immediate folder of the path: a run folder
has no subfolders of its own.

:func:`refuse_gacar_data` is the library's cheaper guard (``save_network``,
``write_viewer``): run files, locked files and, unless written, network files only.
"""

from __future__ import annotations

import json
import os
import re
import stat
from collections.abc import Collection, Mapping
from fnmatch import fnmatchcase
from pathlib import Path
from typing import IO

from gacar.errors import OutputRefused
from gacar.network_file import FORMAT as NETWORK_FORMAT
from gacar.network_file import MAX_BYTES as NETWORK_MAX_BYTES
from gacar.road_file import FORMAT as ROAD_FORMAT
from gacar.runs.codec import MAGIC
from gacar.runs.folder import RUN_FILE
from gacar.runs.json_form import FORMAT as JSON_RUN_FORMAT

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no locks to respect
    fcntl = None  # type: ignore[assignment]

#: What a path holds, as :func:`identify` names it (and messages say it).
NOTHING = "nothing"
EMPTY = "an empty file"
FOLDER = "a folder"
SPECIAL = "a special file (a device, a pipe)"
RUN = "a run file"
NETWORK = "a network file"
PNG = "a PNG image"
HTML = "an HTML page"
JSON = "a JSON file"
ROAD = "a road file"
OTHER = "a file of another kind"
#: Kinds a command may write; the others are what a path may hold.
KINDS = (NETWORK, PNG, HTML, JSON, ROAD)

#: Bytes read to tell a file's kind.
_HEAD = 4096
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_HTML_START = re.compile(rb"\s*(<!--.*?-->\s*)*<(!doctype\s+html|html)[\s>]", re.I | re.S)
_FORMAT_KEY = re.compile(rb'"format"\s*:\s*"([^"\\]{1,64})"')
_SPACE = b" \t\r\n"
_BOM = b"\xef\xbb\xbf"


def identify(path: str | Path) -> str:
    """What ``path`` (followed through symlinks) holds: one of :data:`NOTHING`,
    :data:`EMPTY`, :data:`FOLDER`, :data:`SPECIAL`, :data:`RUN`, :data:`NETWORK`,
    :data:`PNG`, :data:`HTML`, :data:`JSON` or :data:`OTHER`, told from its content.
    An unreadable file raises :class:`OSError`."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return NOTHING
    if stat.S_ISDIR(info.st_mode):
        return FOLDER
    if not stat.S_ISREG(info.st_mode):
        return SPECIAL  # never opened: a FIFO would block
    with open(path, "rb") as file:
        return _kind(file, info.st_size)


def _kind(file: IO[bytes], size: int) -> str:
    head = file.read(_HEAD)
    if not head:
        return EMPTY
    if head.startswith(MAGIC) or MAGIC.startswith(head):
        return RUN  # a run file, or one cut inside its signature
    if head.startswith(_PNG_SIGNATURE):
        return PNG
    text = head.removeprefix(_BOM).lstrip(_SPACE)
    if _HTML_START.match(text):
        return HTML
    if text[:1] == b"{":
        fmt = _document_format(file, head, size)
        if fmt == NETWORK_FORMAT:
            return NETWORK
        if fmt == JSON_RUN_FORMAT:
            return RUN
        if fmt == ROAD_FORMAT:
            return ROAD
        return JSON
    if text[:1] == b"[":
        return JSON
    return OTHER


def _document_format(file: IO[bytes], head: bytes, size: int) -> str | None:
    """The ``format`` a JSON object is tagged with: read whole up to a network file's
    largest size, else (a JSON run file, gacar writes ``format`` first) from its head."""
    if size > NETWORK_MAX_BYTES:
        match = _FORMAT_KEY.search(head)
        return match.group(1).decode("utf-8", "replace") if match else None
    file.seek(0)
    try:
        document = json.loads(file.read())
    except (ValueError, RecursionError):  # not JSON after all: just a file of some kind
        return None
    fmt = document.get("format") if isinstance(document, dict) else None
    return fmt if isinstance(fmt, str) else None


def locked(path: str | Path) -> bool:
    """Whether another open file holds ``path``'s ``flock`` exclusively (a run writer);
    a filesystem without locks has none."""
    if fcntl is None:  # pragma: no cover
        return False
    try:
        with open(path, "rb") as file:
            fcntl.flock(file.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:  # no such file, or no lock support: nothing to respect
        return False
    return False  # the shared lock went with the file


def is_run_folder(folder: str | Path) -> bool:
    """Whether ``folder`` holds a run file's name (a run, or one starting)."""
    return os.path.lexists(Path(folder) / RUN_FILE)


def check_output(
    path: str | Path,
    kind: str,
    *,
    option: str | None = None,
    force: bool = False,
    home: str | Path | None = None,
    owned: Collection[str] = (),
) -> None:
    """Raises :class:`OutputRefused` unless a command may write ``path``, a file of
    ``kind`` (one of :data:`KINDS`), by the module's rule: ``home`` is the folder of the
    run the command reads, where names matching ``owned`` (``fnmatch`` patterns) are its
    own files; ``force`` lets an existing file of ``kind`` elsewhere be written over;
    ``option`` names the path in the message (``--png``)."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    path = Path(path)
    label = f"{option} {path}" if option else str(path)
    target = _resolve(path, label)
    if path.is_symlink():
        label += f" (a link to {target})"
    if not target.parent.is_dir():
        raise OutputRefused(f"{label}: no folder {path.parent} to write it into")
    found = _identify(target, label)
    if found == NOTHING:
        return
    if found in (FOLDER, SPECIAL):
        raise OutputRefused(f"{label} is {found}; give a file to write")
    if locked(target):
        raise OutputRefused(
            f"{label} is being written by another gacar (it holds the file's lock); "
            "gacar writes over no file in use"
        )
    if found == RUN or (found == NETWORK and kind != NETWORK):
        raise OutputRefused(f"{label} is {found}, which gacar never writes over; give another file")
    folder = target.parent
    at_home = home is not None and folder == _resolve(Path(home), str(home))
    if at_home or is_run_folder(folder):
        if not (at_home and any(fnmatchcase(target.name, p) for p in owned)):
            raise OutputRefused(
                f"{label} belongs to the run in {folder}; give a new name, or a file outside it"
            )
        if found not in (kind, EMPTY):
            raise OutputRefused(f"{label} is {found}, not {kind}; gacar did not make it")
        return  # the command's own file in its run's folder: re-made
    if found == EMPTY:
        return
    if found != kind:
        raise OutputRefused(
            f"{label} is {found}, not {kind}; gacar writes over no file it did not make"
        )
    if not force:
        raise OutputRefused(f"{label} already exists; --force writes over it")


def check_output_folder(
    folder: str | Path,
    files: Mapping[str, str],
    *,
    option: str | None = None,
    force: bool = False,
    home: str | Path | None = None,
) -> None:
    """Raises :class:`OutputRefused` unless a command may write ``files`` (name -> kind)
    into ``folder``: a folder, or nothing yet (the command makes it), each file passing
    :func:`check_output` (its names are the command's own in ``home``)."""
    folder = Path(folder)
    label = f"{option} {folder}" if option else str(folder)
    target = _resolve(folder, label)
    if folder.is_symlink():
        label += f" (a link to {target})"
    found = _identify(target, label)
    if found == NOTHING:
        return
    if found != FOLDER:
        raise OutputRefused(f"{label} is {found}, not a folder; give a folder to write into")
    for name, kind in files.items():
        check_output(folder / name, kind, option=option, force=force, home=home, owned=files)


def refuse_gacar_data(path: str | Path, kind: str) -> None:
    """Raises :class:`OutputRefused` where writing a ``kind`` file at ``path`` would
    destroy gacar's data: a run file, a locked file, a network file (unless ``kind`` is
    :data:`NETWORK`). The library's writers check this and no more (a program may mean
    to write over its own files, in a run folder too); the CLI checks :func:`check_output`."""
    target = _resolve(Path(path), str(path))
    found = _identify(target, str(path))
    if found in (NOTHING, FOLDER, SPECIAL):
        return  # writing says what is wrong, if anything
    if found == RUN or (found == NETWORK and kind != NETWORK):
        raise OutputRefused(f"{path} is {found}, which gacar never writes over; give another file")
    if locked(target):
        raise OutputRefused(f"{path} is being written by another gacar (it holds the file's lock)")


def _resolve(path: Path, label: str) -> Path:
    """``path`` made absolute with every symlink followed (what a write would change)."""
    try:
        return path.resolve()
    except (OSError, RuntimeError) as exc:  # RuntimeError: a symlink loop, Python < 3.13
        raise OutputRefused(f"{label} cannot be followed to a file ({exc})") from None


def _identify(target: Path, label: str) -> str:
    try:
        return identify(target)
    except OSError as exc:
        raise OutputRefused(
            f"{label} cannot be read to tell what it holds ({exc.strerror or exc})"
        ) from None
