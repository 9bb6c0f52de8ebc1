"""Third-party ground stations run against the simulator, for tests and benchmarks.

:class:`MavProxy` runs headless MAVProxy (``mavproxy.py`` beside this interpreter) on a
vehicle's UDP port with a list of commands and collects its output line by line.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"


class MavProxy:
    """Headless MAVProxy dialling udpout to 127.0.0.1:``port`` (target system 1), running
    ``commands`` (``;``-separated) at start in its own directory ``cwd``; killed on exit."""

    def __init__(self, port: int, cwd: Path, commands: str) -> None:
        self.cmd = [
            sys.executable,
            str(MAVPROXY),
            f"--master=udpout:127.0.0.1:{port}",
            "--daemon",
            "--no-state",
            "--target-system=1",
            "--target-component=1",
            f"--cmd={commands}",
        ]
        self.cwd = cwd
        self.lines: list[str] = []
        self._changed = threading.Condition()
        self._ended = False

    def __enter__(self) -> MavProxy:
        self.proc = subprocess.Popen(
            self.cmd, cwd=self.cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        threading.Thread(target=self._pump, daemon=True).start()
        return self

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._changed:
                self.lines.append(line)
                self._changed.notify_all()
        with self._changed:
            self._ended = True
            self._changed.notify_all()

    def wait_for(self, text: str, timeout: float = 30.0) -> str | None:
        """The first output line containing ``text``, as soon as it is printed; None when
        ``timeout`` s pass or MAVProxy exits first (the caller's asserts then say what)."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while True:
                found = next((ln for ln in self.lines if text in ln), None)
                left = deadline - time.monotonic()
                if found is not None or self._ended or left <= 0:
                    return found
                self._changed.wait(left)

    def __exit__(self, *exc: object) -> None:
        self.proc.kill()
        self.proc.wait(timeout=10)

    @property
    def output(self) -> str:
        """Everything printed so far."""
        with self._changed:
            return "".join(self.lines)
