"""What a firmware directory holds, told by its contents, not its name.

- ArduPilot: ``arduplane`` / ``arducopter`` executables in the directory itself
  (``../shared/ardupilot``) or in ``bin/`` (a user's ``build/sitl``, or
  ``build/sitl/bin`` given directly). The parameter files are ``plane.parm`` /
  ``copter.parm`` beside them, else ArduPilot's own in the source tree the build
  sits in (``Tools/autotest/models/plane.parm``,
  ``Tools/autotest/default_params/copter.parm``), else ``--defaults FILE``.
- PX4: ``bin/px4`` and ``etc/init.d-posix/rcS`` (``../shared/px4``, a
  ``build/px4_sitl_default``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from planner.errors import MavplanError


class FirmwareError(MavplanError):
    """The firmware cannot be found, started or made ready (one line, names the vehicle)."""


ARDUPILOT = "ardupilot"
PX4 = "px4"

_AP_BINARIES = {"plane": "arduplane", "copter": "arducopter"}
_AP_PARAMS = {
    "plane": ("plane.parm", "Tools/autotest/models/plane.parm"),
    "copter": ("copter.parm", "Tools/autotest/default_params/copter.parm"),
}


@dataclass(frozen=True)
class Firmware:
    """A firmware build: which autopilot, where its executables and files are."""

    kind: str  # ARDUPILOT or PX4
    root: Path  # the directory given
    binaries: dict[str, Path]  # frame ("plane", "copter" / "airplane", "quad") -> executable
    defaults: dict[str, Path]  # frame -> parameter file (ArduPilot)
    etc: Path | None = None  # PX4's ROMFS

    @property
    def frames(self) -> tuple[str, ...]:
        return tuple(self.binaries)

    def label(self) -> str:
        return "ArduPilot" if self.kind == ARDUPILOT else "PX4"


def _executable(path: Path) -> bool:
    return path.is_file() and os.access(path, os.X_OK)


def _ardupilot(root: Path) -> Firmware | None:
    for bindir in (root, root / "bin"):
        found = {f: bindir / b for f, b in _AP_BINARIES.items() if _executable(bindir / b)}
        if not found:
            continue
        defaults: dict[str, Path] = {}
        for frame, (beside, in_tree) in _AP_PARAMS.items():
            candidates = [bindir / beside, root / beside]
            candidates += [p / in_tree for p in (bindir, *bindir.parents)]
            hit = next((c for c in candidates if c.is_file()), None)
            if hit is not None:
                defaults[frame] = hit
        return Firmware(ARDUPILOT, root, found, defaults)
    return None


def _px4(root: Path) -> Firmware | None:
    px4, etc = root / "bin" / "px4", root / "etc"
    if _executable(px4) and (etc / "init.d-posix" / "rcS").is_file():
        return Firmware(PX4, root, {"airplane": px4, "quad": px4}, {}, etc)
    return None


def find_firmware(directory: str | Path) -> Firmware:
    """The firmware in ``directory``; FirmwareError saying what was looked for otherwise."""
    root = Path(directory).expanduser()
    if not root.is_dir():
        raise FirmwareError(f"--firmware {directory}: no such directory")
    root = root.resolve()
    for probe in (_ardupilot, _px4):
        firmware = probe(root)
        if firmware is not None:
            return firmware
    raise FirmwareError(
        f"--firmware {directory}: no SITL firmware there (looked for ArduPilot's arduplane or "
        "arducopter, in it or in bin/, and PX4's bin/px4 with etc/init.d-posix/rcS)"
    )
