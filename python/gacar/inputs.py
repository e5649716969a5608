"""Whether gacar may read a path: the one rule every reader of a user's file checks first.

A path read must name a regular file (symlinks followed). A folder, a FIFO, a socket or a
device is refused at once with one line naming the path and what it is, never opened in
a way that could block: opening a FIFO for reading waits for a writer, and reading a
device (``/dev/zero``) never ends. The file is opened without blocking and checked again
on the open descriptor, so a path swapped for a FIFO between the two looks is refused too.

The run-file reader and writer (:mod:`gacar.runs.codec`), the network-file reader
(:mod:`gacar.network_file`) and the NEAT config reader call it; each passes its own error
class, so that a refused path is the error its reader always raised.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import IO

from gacar.errors import InputRefused

#: What a path that is not a regular file holds, as messages name it.
FOLDER = "a folder"
SPECIAL = "a special file (a device, a pipe)"

# Opening a FIFO without O_NONBLOCK waits for its other end; where the flag is missing
# (Windows) there are no FIFOs to open.
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)


def check_input(path: str | Path, what: str, error: type[Exception] = InputRefused) -> Path:
    """``path`` as a :class:`~pathlib.Path` when it names a regular file (through any
    symlinks); otherwise ``error`` saying that there is no such ``what`` (``"run file"``)
    or what the path is instead. Nothing is opened."""
    path = Path(path)
    try:
        info = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        raise error(f"{path}: no such {what}") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        raise error(f"{path}: cannot be read as a {what} ({_reason(exc)})") from None
    _check_mode(info.st_mode, path, what, error)
    return path


def open_input(
    path: str | Path,
    what: str,
    error: type[Exception] = InputRefused,
    *,
    writable: bool = False,
) -> IO[bytes]:
    """``path`` opened as a binary file (``writable``: for reading and writing, as a run
    writer continues a run file), after :func:`check_input`, without ever blocking; the
    open file is checked again. Errors as :func:`check_input`'s."""
    path = check_input(path, what, error)
    flags = (os.O_RDWR if writable else os.O_RDONLY) | _NONBLOCK | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except (FileNotFoundError, NotADirectoryError):
        raise error(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise error(f"{path}: {FOLDER}, not a {what}") from None
    except OSError as exc:
        raise error(f"{path}: cannot be read as a {what} ({_reason(exc)})") from None
    try:
        _check_mode(os.fstat(fd).st_mode, path, what, error)
        if _NONBLOCK:
            os.set_blocking(fd, True)
        return os.fdopen(fd, "r+b" if writable else "rb")
    except BaseException:
        os.close(fd)
        raise


def read_input(
    path: str | Path,
    what: str,
    error: type[Exception] = InputRefused,
    max_bytes: int | None = None,
) -> bytes:
    """The bytes of the regular file ``path`` (:func:`open_input`), at most ``max_bytes``
    of them: a larger file is ``error`` naming its size and the cap, and a file that grows
    past the cap while it is read is cut there and refused the same way."""
    with open_input(path, what, error) as file:
        size = os.fstat(file.fileno()).st_size
        if max_bytes is not None and size > max_bytes:
            raise error(f"{path}: {size:,} bytes, larger than a {what} may be ({max_bytes:,})")
        data = file.read() if max_bytes is None else file.read(max_bytes + 1)
    if max_bytes is not None and len(data) > max_bytes:
        raise error(f"{path}: more than {max_bytes:,} bytes, larger than a {what} may be")
    return data


def _check_mode(mode: int, path: Path, what: str, error: type[Exception]) -> None:
    if stat.S_ISDIR(mode):
        raise error(f"{path}: {FOLDER}, not a {what}")
    if not stat.S_ISREG(mode):
        raise error(f"{path}: {SPECIAL}, not a {what}")


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc)
