"""plan.png drawn by a forked child, so that importing matplotlib overlaps the planning.

`mavplan plan` spends about 0.3 s importing matplotlib and its drawing modules, as long as
planning the paper's scenario takes. :meth:`DrawWorker.start` forks at the start of the
command (before any thread exists); the child imports :mod:`groundstation.plot` on the
other core while the parent plans, then waits for the plan (pickled through a pipe), draws
plan.png where it is told and exits. :meth:`DrawWorker.draw` hands over the plan and waits
for the file. Where fork is missing, or the child fails for any reason, the parent draws
the map itself: the file is the same either way, only the wall time differs. The child
only pays when a core is free for it: on a machine already busy (load average above the
number of cores less a half) the parent draws. ``MAVPLAN_DRAW_INLINE=1`` turns the child
off, ``MAVPLAN_DRAW_INLINE=0`` uses it whatever the load.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path


class DrawWorker:
    """A forked child that will draw one plan.png (or, without one, drawing in-process)."""

    def __init__(self, pid: int | None = None, fd: int | None = None) -> None:
        self.pid, self.fd = pid, fd
        self.drew_in_child = False  # the last draw() was the child's

    @classmethod
    def start(cls) -> DrawWorker:
        """Fork the child now (call before starting any thread); never raises."""
        choice = os.environ.get("MAVPLAN_DRAW_INLINE", "")
        if not hasattr(os, "fork") or choice == "1" or (choice != "0" and not _core_free()):
            return cls()
        try:
            read_fd, write_fd = os.pipe()
            pid = os.fork()
        except OSError:
            return cls()
        if pid == 0:  # the child: never returns
            os.close(write_fd)
            _child(read_fd)
        os.close(read_fd)
        return cls(pid, write_fd)

    def draw(self, path: str | os.PathLike[str], scenario, result) -> Path:
        """plan.png of ``result`` at ``path``: drawn by the child if it can, else here."""
        self.drew_in_child = False
        if self.pid is not None:
            try:
                payload = pickle.dumps((str(path), scenario, result), pickle.HIGHEST_PROTOCOL)
                with os.fdopen(self.fd, "wb") as pipe:
                    self.fd = None
                    pipe.write(payload)
                self.drew_in_child = self._wait() == 0 and Path(path).is_file()
            except (OSError, pickle.PicklingError, TypeError, AttributeError):
                self.close()
        if not self.drew_in_child:
            from groundstation.plot import write_plan_png

            write_plan_png(path, scenario, result)
        return Path(path)

    def _wait(self) -> int:
        """The child's exit code (once it has exited)."""
        pid, self.pid = self.pid, None
        _, status = os.waitpid(pid, 0)
        return os.waitstatus_to_exitcode(status)

    def close(self) -> None:
        """Let an unused child go (it exits on the closed pipe) and reap it."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        if self.pid is not None:
            self._wait()


def _core_free() -> bool:
    """Whether a core is idle enough for the child to run beside the planning."""
    try:
        load = os.getloadavg()[0]
    except OSError:
        return True
    return load <= (os.cpu_count() or 1) - 0.5


def _child(read_fd: int) -> None:
    """Import the drawing modules, read the plan, draw it, exit: 0 drawn (or nothing asked),
    1 failed (the parent then draws). Never returns into the parent's code."""
    code = 1
    try:
        import groundstation.plot as plot  # the point: this import runs beside the planning

        with os.fdopen(read_fd, "rb") as pipe:
            payload = pipe.read()
        if payload:
            path, scenario, result = pickle.loads(payload)
            plot.write_plan_png(path, scenario, result)
        code = 0
    except BaseException:  # whatever happens, the parent draws instead
        code = 1
    finally:
        os._exit(code)
