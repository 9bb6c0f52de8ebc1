"""Write a file all at once: a temporary file beside the target, then a rename.

A reader (or a crash) never sees a half-written mission file: either the old
file or the complete new one is there.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from planner.errors import MavplanError


class OutputPathError(MavplanError, OSError):
    """An output file cannot be written there (missing directory, not writable, special file)."""


def check_output_file(path: str | os.PathLike[str]) -> Path:
    """Refuse, before any work, an output path that :func:`write_text_atomic` cannot replace.

    The directory must exist and be writable; an existing target must be a regular file (not a
    directory, device or FIFO: a rename over it would fail or replace a device node).
    """
    target = Path(path)
    if not str(path) or target.name in ("", ".", ".."):
        raise OutputPathError(f"{str(path)!r}: not a file name")
    parent = target.parent
    if not parent.is_dir():
        raise OutputPathError(f"{target}: directory {parent} does not exist")
    try:
        info = os.stat(target)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise OutputPathError(f"{target}: cannot write: {exc.strerror or exc}") from None
    if info is not None and not stat.S_ISREG(info.st_mode):
        kind = "a directory" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        raise OutputPathError(f"{target}: is {kind}; give a file name to write")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"{target}: directory {parent} is not writable")
    return target


def _umask() -> int:
    """The process umask, without changing it where the system can tell (Linux: /proc)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # elsewhere: read it by setting it, then put it back at once
    os.umask(mask)
    return mask


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically; return the path.

    Raises :class:`OutputPathError` (one line, no traceback) if it cannot be written.
    """
    target = check_output_file(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise OutputPathError(f"{target}: cannot write: {exc.strerror or exc}") from None
    try:
        # mkstemp makes the file 0600 whatever the umask; a mission file is an ordinary
        # file, so give it the mode open() would (0666 less the umask), as plan.json gets.
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise OutputPathError(f"{target}: cannot write: {exc.strerror or exc}") from None
        raise
    return target
