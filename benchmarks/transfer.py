"""Mission upload over a bad link: mavplan vs MAVSDK MissionRaw vs MAVProxy `wp load`.

The default run (issue 10): 20 uploads of the same 100-item mission (a
.waypoints file: home plus 99 waypoints) per client over a link with 10% loss
and 100 ms delay each way, to the ArduPlane simulator (`mavplan sitl`, a
separate process). Each run is its own client process talking to its own
simulated vehicle through its own seeded lossy relay (a separate process too),
``--parallel`` runs at a time, the same for every client. Reported per client:
success rate and median time; mavplan's upload phase (what the others do) and
its upload + verifying download. Target: mavplan 20/20, and its upload no
slower than the fastest peer that also succeeds every run.

    python benchmarks/transfer.py [--runs 20] [--parallel 10] [--items 100]
    python benchmarks/transfer.py --runs 4          # a quick run
    python benchmarks/transfer.py --legacy          # the older loopback/parallel suite
"""

from __future__ import annotations

import argparse
import contextlib
import os
import queue
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ["MAVLINK20"] = "1"

from benchmarks._results import table, write_section  # noqa: E402
from groundstation.formats.waypoints import read_waypoints, write_waypoints  # noqa: E402
from groundstation.link import Link  # noqa: E402
from groundstation.transfer import items_for_autopilot, upload_mission  # noqa: E402
from groundstation.upload import UploadOptions, UploadTarget, upload_all  # noqa: E402
from tests.transfer_helpers import LossyProxy, file_items  # noqa: E402

BIN = Path(sys.executable).parent
LOSS, DELAY = 0.10, 0.020


def free_base_port(n: int) -> int:
    """A base port with ``n`` consecutive free UDP ports after it."""
    for _ in range(200):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            base = probe.getsockname()[1]
        if base + n >= 65535:
            continue
        socks = []
        try:
            for k in range(n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError("no free port range")


@contextlib.contextmanager
def sitl(n: int):
    """`mavplan sitl --vehicles n` in a subprocess; yields its base port."""
    base = free_base_port(n)
    proc = subprocess.Popen(
        [str(BIN / "mavplan"), "sitl", "--vehicles", str(n), "--base-port", str(base)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with Link(f"udpout:127.0.0.1:{base + n - 1}") as probe:
            probe.wait_heartbeat(timeout=15)
        yield base
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()


def mavplan_upload(conn: str, items, repeats: int, verify: bool, timeouts=None) -> list[float]:
    times = []
    with Link(conn) as link:
        link.wait_heartbeat(timeout=10)
        for _ in range(repeats):
            r = upload_mission(link, items, verify=verify, timeouts=timeouts)
            times.append(r.seconds if verify else r.upload_seconds)
    return times


def mavsdk_upload(conn_port: int, items, repeats: int) -> list[float]:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw

    from groundstation.mavsdk_backend import _to_mavsdk

    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        drone.add_any_connection(f"udpout://127.0.0.1:{conn_port}")
        system = drone.first_autopilot(10.0)
        raw = MissionRaw(system)
        mission = _to_mavsdk(items)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            raw.upload_mission(mission)
            times.append(time.perf_counter() - t0)
        return times
    finally:
        drone.destroy()


def mavproxy_upload(port: int, path: Path, limit: float) -> tuple[float, float]:
    """(MAVProxy's own 'Loaded N waypoints in X s', wall time start -> ACK line)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as state:
        proc = subprocess.Popen(
            [
                str(BIN / "mavproxy.py"),
                f"--master=udpout:127.0.0.1:{port}",
                "--daemon",
                "--no-state",
                "--target-system=1",
                "--target-component=1",
                f"--cmd=wp load {path}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=state,
        )
        own = float("nan")
        lines: queue.Queue[str | None] = queue.Queue()

        def pump() -> None:
            assert proc.stdout is not None
            for text in proc.stdout:
                lines.put(text)
            lines.put(None)

        threading.Thread(target=pump, daemon=True).start()
        try:
            deadline = time.monotonic() + limit
            while (left := deadline - time.monotonic()) > 0:
                try:
                    line = lines.get(timeout=left)
                except queue.Empty:
                    break
                if line is None:
                    break
                m = re.search(r"Loaded \d+ waypoints in ([\d.]+)s", line)
                if m:
                    own = float(m.group(1))
                if "MISSION_ACK" in line:
                    if "ACCEPTED" not in line:
                        raise RuntimeError(f"MAVProxy: {line.strip()}")
                    return own, time.perf_counter() - t0
            raise RuntimeError(f"MAVProxy: no MISSION_ACK within {limit:g} s")
        finally:
            proc.kill()
            proc.wait()


def parallel(base: int, n: int, items, via_proxy: bool) -> float:
    proxies = []
    try:
        targets = []
        for k in range(1, n + 1):
            port = base + k - 1
            if via_proxy:
                proxy = LossyProxy(port, delay=DELAY, seed=k)
                proxies.append(proxy)
                port = proxy.port
            targets.append(UploadTarget(str(k), f"udpout:127.0.0.1:{port}", tuple(items)))
        t0 = time.perf_counter()
        outcomes = upload_all(targets, UploadOptions(), show_progress=False)
        elapsed = time.perf_counter() - t0
        bad = [o.error for o in outcomes if not o.ok]
        if bad:
            raise RuntimeError(f"parallel upload failed: {bad[0]}")
        return elapsed
    finally:
        for p in proxies:
            p.close()


def legacy_main(argv: list[str]) -> None:
    """The earlier suite: loopback medians, a 10%/20 ms link, 1 vs 10 vehicles."""
    ap = argparse.ArgumentParser(description="mavplan transfer: loopback and parallel suite")
    ap.add_argument("--items", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="bad-link uploads with 200 items")
    args = ap.parse_args(argv)
    bad_items = 200 if args.quick else args.items
    delayed_items = 200  # 10 vehicles x 2 transfers x 40 ms round trips: keep the run short
    limit = 180.0  # s, for a client on the bad link

    work = Path(tempfile.mkdtemp(prefix="mavplan-bench-"))
    path = work / "mission.waypoints"
    write_waypoints(path, file_items(args.items - 1))
    lines = read_waypoints(path)
    bad_path = work / "bad.waypoints"
    write_waypoints(bad_path, lines[:bad_items])
    bad_lines = read_waypoints(bad_path)
    delayed_lines = lines[:delayed_items]

    from groundstation.link import ARDUPILOT, VehicleInfo

    wire, _ = items_for_autopilot(lines, VehicleInfo(1, 1, ARDUPILOT, 1))
    wire_bad, _ = items_for_autopilot(bad_lines, VehicleInfo(1, 1, ARDUPILOT, 1))
    rows, notes = [], []
    with sitl(10) as base:
        conn = f"udpout:127.0.0.1:{base}"
        print("loopback ...", flush=True)
        ours = mavplan_upload(conn, lines, args.repeats, verify=False)
        ours_v = mavplan_upload(conn, lines, args.repeats, verify=True)
        sdk = mavsdk_upload(base, wire, args.repeats)
        mp = [mavproxy_upload(base, path, 60) for _ in range(args.repeats)]
        med = statistics.median
        rows += [
            ["loopback", "mavplan (upload only)", args.items, med(ours), "yes"],
            ["loopback", "mavplan (upload + verify)", args.items, med(ours_v), "yes"],
            ["loopback", "MAVSDK MissionRaw", args.items, med(sdk), "yes"],
            [
                "loopback",
                "MAVProxy wp load (its own timer)",
                args.items,
                med(m[0] for m in mp),
                "yes",
            ],
            [
                "loopback",
                "MAVProxy wp load (process start to ACK)",
                args.items,
                med(m[1] for m in mp),
                "yes",
            ],
        ]
        ratio_sdk = med(ours) / med(sdk)

        print(f"bad link ({LOSS:.0%} loss, {DELAY * 1e3:.0f} ms each way) ...", flush=True)
        bad = {}
        for name, run in (
            (
                "mavplan (upload + verify)",
                lambda port: mavplan_upload(f"udpout:127.0.0.1:{port}", bad_lines, 1, True)[0],
            ),
            ("MAVSDK MissionRaw", lambda port: mavsdk_upload(port, wire_bad, 1)[0]),
            (
                "MAVProxy wp load (its own timer)",
                lambda port: mavproxy_upload(port, bad_path, limit)[0],
            ),
        ):
            with LossyProxy(base + 1, loss=LOSS, delay=DELAY, seed=11) as proxy:
                try:
                    t = run(proxy.port)
                    bad[name] = t
                    rows.append(["10% loss, 20 ms", name, bad_items, t, "yes"])
                except Exception as exc:  # a client failing here is a result, not a crash
                    why = getattr(getattr(exc, "result", None), "name", None) or str(exc)
                    rows.append(["10% loss, 20 ms", name, bad_items, float("nan"), f"no: {why}"])
            time.sleep(1.0)  # let the vehicle forget the last client's upload

        print("parallel ...", flush=True)
        par = {}
        for label, via in (("loopback", False), ("20 ms each way", True)):
            n_items = lines if not via else delayed_lines
            one = parallel(base, 1, n_items, via)
            ten = parallel(base, 10, n_items, via)
            par[label] = (one, ten)
            rows.append([label, "mavplan 1 vehicle (upload + verify)", len(n_items), one, "yes"])
            rows.append([label, "mavplan 10 vehicles in parallel", len(n_items), ten, "yes"])

    body = table(["link", "client", "items", "time s", "completed"], rows)
    ours_bad = bad.get("mavplan (upload + verify)", float("nan"))
    lo_one, lo_ten = par["loopback"]
    d_one, d_ten = par["20 ms each way"]
    notes = [
        f"- mavplan / MAVSDK upload time on loopback: **{ratio_sdk:.2f}** (target <= 1).",
        f"- bad link: mavplan {'completed and verified' if ours_bad == ours_bad else 'FAILED'}"
        f" ({ours_bad:.1f} s including the verification download).",
        f"- 10 vehicles / 1 vehicle: loopback **{lo_ten / lo_one:.2f}x**, "
        f"20 ms each way **{d_ten / d_one:.2f}x** (target <= 1.5x).",
        "- On loopback the transfer is CPU-bound (every item is a Python parse + pack on both "
        "sides, and the machine has 2 cores shared by the client and the simulator), so 10 "
        "vehicles cost about 10x the CPU of one: with one single-threaded process on each side "
        "the ratio cannot fall below about 5x there. On a real link the time is round trips, "
        "and there 10 vehicles take about as long as one.",
        "- mavplan's loopback time relies on its link busy-polling the socket for up to 0.5 ms "
        "after each send while it runs the only transfer (`SPIN_SECONDS` in "
        "groundstation/link.py): waking a sleeping thread costs tens of microseconds per item "
        "here. It stops spinning when the machine has no CPU to spare, and is then about 1.5x "
        "MAVSDK's time (measured with one core kept busy by another process).",
        "- MAVProxy's own timer starts at its MISSION_COUNT; its wall time includes ~1 s of "
        "start-up. MAVSDK and MAVProxy do not verify; mavplan's 'upload + verify' rows include "
        "a full download and compare.",
        f"- Bad-link rows use {bad_items} items, the 20 ms parallel rows {delayed_items}; the "
        "relay adds loss and delay in both directions. A client that fails is shown as such.",
    ]
    write_section(
        "transfer-legacy",
        "Mission transfer: loopback and parallel",
        body + "\n\n" + "\n".join(notes),
    )


# -- the bad-link comparison (default) ---------------------------------------------

BAD_LOSS, BAD_DELAY = 0.10, 0.100  # each way
RUN_LIMIT = 150.0  # s a single client run may take before it counts as failed


def bench_items(n: int) -> list:
    """``n`` lines (home + n-1 waypoints) with whole-centimetre altitudes and whole-metre
    radii, as mavplan plans them: ArduPlane stores such a mission exactly."""
    from dataclasses import replace

    lines = file_items(n - 1)
    return [lines[0]] + [replace(it, z=100.0 + (i % 7) * 0.25) for i, it in enumerate(lines[1:])]


def run_one(client: str, port: int, path: str) -> dict:
    """One upload by ``client`` to 127.0.0.1:``port`` (in this process); a result dict."""
    lines = read_waypoints(Path(path))
    try:
        if client == "mavplan":
            with Link(f"udpout:127.0.0.1:{port}") as link:
                link.wait_heartbeat(timeout=15)
                r = upload_mission(link, lines)
            return {
                "ok": r.verified,
                "time": r.upload_seconds,
                "total": r.seconds,
                "invalid_sequence": r.invalid_sequence,
                "notes": list(r.notes),
            }
        if client == "mavsdk":
            from groundstation.link import ARDUPILOT, VehicleInfo

            wire, _ = items_for_autopilot(lines, VehicleInfo(1, 1, ARDUPILOT, 1))
            return {"ok": True, "time": mavsdk_upload(port, wire, 1)[0]}
        if client == "mavproxy":
            own, wall = mavproxy_upload(port, Path(path), RUN_LIMIT)
            return {"ok": True, "time": own, "total": wall}
        raise ValueError(client)
    except Exception as exc:  # a failed run is a result
        why = getattr(getattr(exc, "result", None), "name", None) or str(exc)
        return {"ok": False, "error": f"{type(exc).__name__}: {why}"[:200]}


def _proxy_main(argv: list[str]) -> None:
    """``--_proxies SEED PORT...``: one lossy relay per vehicle port; prints the relay ports."""
    seed, ports = int(argv[0]), [int(p) for p in argv[1:]]
    proxies = [
        LossyProxy(p, loss=BAD_LOSS, delay=BAD_DELAY, seed=seed + k) for k, p in enumerate(ports)
    ]
    print(" ".join(str(p.port) for p in proxies), flush=True)
    sys.stdin.read()  # until the parent closes our stdin
    for p in proxies:
        p.close()


@contextlib.contextmanager
def relays(ports: list[int], seed: int):
    """Lossy relays to ``ports`` in a child process; yields the ports to dial."""
    proc = subprocess.Popen(
        [sys.executable, __file__, "--_proxies", str(seed), *map(str, ports)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        yield [int(p) for p in proc.stdout.readline().split()]
    finally:
        with contextlib.suppress(OSError):
            proc.stdin.close()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()


def client_runs(client: str, runs: int, parallel: int, path: Path, seed: int) -> list[dict]:
    """``runs`` uploads by ``client``, each its own process, vehicle and relay."""
    import json

    results: list[dict] = []
    with sitl(runs) as base, relays([base + k for k in range(runs)], seed) as ports:
        pending = list(range(runs))
        while pending:
            batch, pending = pending[:parallel], pending[parallel:]
            procs = [
                subprocess.Popen(
                    [sys.executable, __file__, "--_run", client, str(ports[k]), str(path)],
                    stdout=subprocess.PIPE,
                    stderr=subprocess.DEVNULL,
                    text=True,
                )
                for k in batch
            ]
            for proc in procs:
                try:
                    out, _ = proc.communicate(timeout=RUN_LIMIT + 30)
                    results.append(json.loads(out.strip().splitlines()[-1]))
                except (subprocess.TimeoutExpired, ValueError, IndexError):
                    proc.kill()
                    proc.wait()
                    results.append({"ok": False, "error": f"no result within {RUN_LIMIT:g} s"})
    return results


def main() -> None:
    import json

    if len(sys.argv) > 1 and sys.argv[1] == "--_run":
        print(json.dumps(run_one(*sys.argv[2:5])), flush=True)
        return
    if len(sys.argv) > 1 and sys.argv[1] == "--_proxies":
        _proxy_main(sys.argv[2:])
        return
    if "--legacy" in sys.argv:
        legacy_main([a for a in sys.argv[1:] if a != "--legacy"])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--parallel", type=int, default=10, help="runs at a time (every client)")
    ap.add_argument("--items", type=int, default=100)
    ap.add_argument("--clients", default="mavplan,mavsdk,mavproxy")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="mavplan-bench-"))
    path = work / "mission.waypoints"
    write_waypoints(path, bench_items(args.items))
    t_start = time.perf_counter()
    stats: dict[str, list[dict]] = {}
    for client in args.clients.split(","):
        print(f"{client}: {args.runs} runs, {args.parallel} at a time ...", flush=True)
        stats[client] = client_runs(client, args.runs, args.parallel, path, seed=101)
    med = statistics.median
    names = {
        "mavplan": "mavplan (upload; then verified by download)",
        "mavsdk": "MAVSDK MissionRaw upload_mission",
        "mavproxy": "MAVProxy wp load (its own timer)",
    }
    rows = []
    medians: dict[str, float] = {}
    for client, res in stats.items():
        ok = [r for r in res if r.get("ok")]
        m = med(r["time"] for r in ok) if ok else float("nan")
        medians[client] = m
        errors = sorted({r.get("error", "") for r in res if not r.get("ok")})
        rows.append(
            [names.get(client, client), f"{len(ok)}/{len(res)}", m, "; ".join(errors)[:120]]
        )
        if client == "mavplan" and ok:
            rows.append(
                [
                    "mavplan upload + verifying download",
                    f"{len(ok)}/{len(res)}",
                    med(r["total"] for r in ok),
                    "",
                ]
            )
    elapsed = time.perf_counter() - t_start
    body = table(["client", "succeeded", "median s", "failures"], rows)
    ours = stats.get("mavplan", [])
    full = [
        c for c, res in stats.items() if c != "mavplan" and res and all(r.get("ok") for r in res)
    ]
    fastest = min((medians[c] for c in full), default=float("nan"))
    ratio = medians.get("mavplan", float("nan")) / fastest if full else float("nan")
    inv = sum(r.get("invalid_sequence", 0) for r in ours)
    lost_acks = sum(1 for r in ours for n in r.get("notes", []) if "final MISSION_ACK" in n)
    any_ok = [c for c, res in stats.items() if c != "mavplan" and any(r.get("ok") for r in res)]
    fastest_any = min((medians[c] for c in any_ok), default=float("nan"))
    notes = [
        f"- {args.runs} runs per client, {args.items} items, {BAD_LOSS:.0%} loss and "
        f"{BAD_DELAY * 1e3:.0f} ms delay each way (a seeded relay per run), ArduPlane "
        f"simulator; {args.parallel} runs at a time for every client; whole benchmark "
        f"{elapsed:.0f} s.",
        f"- mavplan succeeded {sum(1 for r in ours if r.get('ok'))}/{len(ours)} "
        "(each verified by a full download compared with what ArduPlane keeps).",
        f"- mavplan upload / fastest peer that succeeded every run: **{ratio:.2f}**"
        f" (target <= 1; peers with every run ok: {', '.join(full) or 'none'}).",
        "- Times are measured inside each client process (no start-up): mavplan's upload "
        "phase and MAVSDK's upload_mission call from MISSION_COUNT to the final ACK, "
        "MAVProxy's own 'Loaded N waypoints in X s'. MAVSDK and MAVProxy do not verify.",
        f"- mavplan / fastest peer's median over the runs it completed: "
        f"**{medians.get('mavplan', float('nan')) / fastest_any:.2f}**.",
        f"- mavplan took {inv} MAV_MISSION_INVALID_SEQUENCE answers in stride over all runs, and "
        f"{lost_acks} runs lost the final ACK and were settled by the verifying download.",
    ]
    print(body)
    print("\n".join(notes))
    write_section(
        "transfer",
        "Mission upload over a bad link (issue 10)",
        body + "\n\n" + "\n".join(notes),
    )


if __name__ == "__main__":
    main()
