"""Print the differential check of our simulator against the firmware and keep RESULTS.md.

The sessions and their comparison are :mod:`sitl_firmware.differential` (also run by
``tests/firmware/test_differential.py``).

    python benchmarks/differential.py                  # sessions, both autopilots
    python benchmarks/differential.py --flight         # also fly cmac-2x6-firmware on both
    python benchmarks/differential.py --autopilots ardupilot-plane --sessions plain,fence
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
os.environ.setdefault("MAVLINK20", "1")

from sitl_firmware.differential import (  # noqa: E402
    AUTOPILOTS,
    PENDING,
    SESSIONS,
    differences,
    firmware_target,
    run_sessions,
    sim_target,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--autopilots", default=",".join(AUTOPILOTS))
    ap.add_argument("--sessions", default=",".join(SESSIONS))
    ap.add_argument("--flight", action="store_true", help="also fly cmac-2x6-firmware on both")
    ap.add_argument("--no-sessions", action="store_true")
    ap.add_argument("--print", action="store_true", help="print every session's answers")
    args = ap.parse_args()
    names = args.sessions.split(",")
    body: list[str] = []
    if not args.no_sessions:
        rows = []
        for autopilot in args.autopilots.split(","):
            with sim_target(autopilot) as t:
                sim = run_sessions(t, names)
            with firmware_target(autopilot) as t:
                fw = run_sessions(t, names)
            for name in names:
                diff = differences(sim[name], fw[name])
                if args.print or diff:
                    print(f"== {autopilot} {name}")
                    for a, b in zip(sim[name].lines(), fw[name].lines(), strict=False):
                        mark = "  " if a == b else "!="
                        print(f"{mark} sim {a}\n   fw  {b}" if a != b else f"   {a}")
                pending = PENDING.get((autopilot, name), ("\0",))
                cells = [(d[:90] + " ...") if len(d) > 90 else d for d in diff]
                cells = [
                    c.replace(" | ", ", ") + (" (pending: fw-px4)" if d.startswith(pending) else "")
                    for c, d in zip(cells, diff, strict=True)
                ]
                rows.append([autopilot, name, len(fw[name].steps), "; ".join(cells) or "same"])
        from benchmarks._results import table

        body.append(table(["autopilot", "session", "steps", "sim vs firmware"], rows))
    if args.flight:
        from benchmarks.differential_flight import flight_section

        body.append(flight_section(args.autopilots.split(",")))
    text = "\n\n".join(body)
    print(text)
    from benchmarks._results import write_section

    write_section("differential", "Simulator vs firmware (issue 19)", text)


if __name__ == "__main__":
    main()
