"""Reading input files with bounds: regular files only, at most a given size.

Every reader of user files (scenarios, ``.waypoints``, ``.plan``, ``plan.json``) goes through
:func:`read_bounded`, so a symlink to ``/dev/zero``, a FIFO or a multi-gigabyte file is refused
with a message instead of being read for ever.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

#: Largest input file read, bytes. A scenario or mission far beyond any real one (a 65 535-item
#: mission in .plan JSON is about 20 MB).
MAX_FILE_BYTES = 32 * 1024 * 1024


class FileReadError(Exception):
    """The file cannot be read; the message is the reason without the path."""


def read_bounded(path: str | os.PathLike[str], limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of regular file ``path`` if it holds at most ``limit`` bytes.

    Raises :class:`FileReadError` for a missing file, a directory, a special file (device,
    FIFO, socket: also through a symlink), a bigger file or an OS error.
    """
    source = Path(path)
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; fstat then refuses it.
        fd = os.open(source, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise FileReadError("file not found") from None
    except IsADirectoryError:
        raise FileReadError("is a directory, not a file") from None
    except OSError as exc:
        raise FileReadError(f"cannot read file: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise FileReadError("is a directory, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise FileReadError("not a regular file (a device, pipe or socket)")
        if info.st_size > limit:
            raise FileReadError(f"file is {info.st_size} bytes, more than the limit of {limit}")
        with os.fdopen(os.dup(fd), "rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise FileReadError(f"cannot read file: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if len(data) > limit:  # grew while being read
        raise FileReadError(f"file is more than the limit of {limit} bytes")
    return data
