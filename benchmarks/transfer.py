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
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ["MAVLINK20"] = "1"

from benchmarks._results import table, write_section  # noqa: E402
from groundstation.formats.waypoints import read_waypoints, write_waypoints  # noqa: E402
from groundstation.link import Link  # noqa: E402
from groundstation.transfer import items_for_autopilot, upload_mission  # noqa: E402
from mavproto.synthetic import file_items  # noqa: E402
from sitl_mock.peers import MavProxy  # noqa: E402
from sitl_mock.relay import LossyProxy  # noqa: E402

BIN = Path(sys.executable).parent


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


def _conn(target: str) -> str:
    """A port number (the simulator through its relay: udpout) or a pymavlink connection."""
    return f"udpout:127.0.0.1:{target}" if str(target).isdigit() else str(target)


def _mavsdk_url(conn: str) -> str:
    kind, host, port = conn.split(":")
    return f"udpin://0.0.0.0:{port}" if kind == "udpin" else f"{kind}://{host}:{port}"


def mavsdk_upload(conn_port: int | str, items, repeats: int) -> list[float]:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.mission_raw import MissionRaw

    from groundstation.mavsdk_backend import items_to_mavsdk

    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        drone.add_any_connection(_mavsdk_url(_conn(str(conn_port))))
        system = drone.first_autopilot(10.0)
        raw = MissionRaw(system)
        mission = items_to_mavsdk(items)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            raw.upload_mission(mission)
            times.append(time.perf_counter() - t0)
        return times
    finally:
        drone.destroy()


def mavproxy_upload(port: int | str, path: Path, limit: float) -> tuple[float, float]:
    """(MAVProxy's own 'Loaded N waypoints in X s', wall time start -> ACK line)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as state:
        mp = MavProxy(0, Path(state), f"wp load {path}")
        mp.cmd = [
            f"--master={_conn(str(port))}" if a.startswith("--master=") else a for a in mp.cmd
        ]
        with mp:
            return _mavproxy_wait(mp, t0, limit)


def _mavproxy_wait(mp: MavProxy, t0: float, limit: float) -> tuple[float, float]:
    ack = mp.wait_for("MISSION_ACK", limit)
    wall = time.perf_counter() - t0
    if ack is None:
        why = "exited" if mp.proc.poll() is not None else f"within {limit:g} s"
        raise RuntimeError(f"MAVProxy: no MISSION_ACK ({why})")
    if "ACCEPTED" not in ack:
        raise RuntimeError(f"MAVProxy: {ack.strip()}")
    m = re.search(r"Loaded \d+ waypoints in ([\d.]+)s", mp.output)
    return (float(m.group(1)) if m else float("nan")), wall


# -- the bad-link comparison (default) ---------------------------------------------

BAD_LOSS, BAD_DELAY = 0.10, 0.100  # each way
RUN_LIMIT = 150.0  # s a single client run may take before it counts as failed


def bench_items(n: int) -> list:
    """``n`` lines (home + n-1 waypoints) with whole-centimetre altitudes and whole-metre
    radii, as mavplan plans them: ArduPlane stores such a mission exactly."""
    from dataclasses import replace

    lines = file_items(n - 1)
    return [lines[0]] + [replace(it, z=100.0 + (i % 7) * 0.25) for i, it in enumerate(lines[1:])]


def run_one(client: str, port: str, path: str) -> dict:
    """One upload by ``client`` to 127.0.0.1:``port`` (or a connection string, e.g. the
    udpin a firmware's relay dials) in this process; a result dict."""
    lines = read_waypoints(Path(path))
    try:
        if client == "mavplan":
            with Link(_conn(port)) as link:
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


def client_runs(
    client: str, runs: int, parallel: int, path: Path, seed: int, check: bool = True
) -> list[dict]:
    """``runs`` uploads by ``client``, each its own process, vehicle and relay; ``check``:
    then read back what each vehicle holds."""
    import json

    lines = read_waypoints(path)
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
            batch_results = []
            for proc in procs:
                try:
                    out, _ = proc.communicate(timeout=RUN_LIMIT + 30)
                    result = json.loads(out.strip().splitlines()[-1])
                except (subprocess.TimeoutExpired, ValueError, IndexError):
                    proc.kill()
                    proc.wait()
                    result = {"ok": False, "error": f"no result within {RUN_LIMIT:g} s"}
                batch_results.append(result)
            if check:  # at once: an abandoned upload holds a vehicle's download for 8 s
                from concurrent.futures import ThreadPoolExecutor

                with ThreadPoolExecutor(len(batch)) as pool:
                    held = pool.map(
                        lambda k: holdings(f"udpout:127.0.0.1:{base + k}", lines, k + 1), batch
                    )
                for result, holds in zip(batch_results, held, strict=True):
                    result["holds"] = holds
            results.extend(batch_results)
    return results


# -- what the vehicle holds afterwards ------------------------------------------------


def holdings(conn: str, lines, sysid: int = 1, patience: float = 15.0) -> str:
    """complete / altered / partial / empty: the vehicle's mission after a run, by a
    patient download on a clean link (retried while an abandoned upload is still open)."""
    from sitl_firmware.differential import Gcs, Target

    deadline = time.monotonic() + patience
    try:
        g = Gcs(Target("bench", "ardupilot-plane", conn, sysid=sysid))
    except TimeoutError:
        return "unknown"
    try:
        while True:
            got = g.download()
            if got is not None or time.monotonic() > deadline:
                break
            time.sleep(1.0)
        if got is None:
            return "unknown"
        if len(got) <= 1:  # ArduPilot keeps home at seq 0 whatever happened
            return "empty"
        if len(got) != len(lines):
            return "partial"
        same = all(
            msg.x == it.wire_x and msg.y == it.wire_y and msg.command == it.command
            for msg, it in zip(got[1:], lines[1:], strict=True)
        )
        # altered: every item there, some not as sent (e.g. lat/lon through float32)
        return "complete" if same else "altered"
    finally:
        g.close()


def clear(conn: str) -> None:
    """Clear the mission (retried while an upload is open), for the next run."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from sitl_firmware.differential import Gcs, Target

    g = Gcs(Target("bench", "ardupilot-plane", conn))
    try:
        for _ in range(15):
            g.send(mavlink.MAVLink_mission_clear_all_message(1, 1, 0))
            ack = g.conn.recv_match(type="MISSION_ACK", blocking=True, timeout=1.0)
            if ack is not None and ack.type == 0:
                return
            time.sleep(0.5)
    finally:
        g.close()


def _run_process(client: str, target: str, path: Path) -> dict:
    import json

    proc = subprocess.Popen(
        [sys.executable, __file__, "--_run", client, target, str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        out, _ = proc.communicate(timeout=RUN_LIMIT + 30)
        return json.loads(out.strip().splitlines()[-1])
    except (subprocess.TimeoutExpired, ValueError, IndexError):
        proc.kill()
        proc.wait()
        return {"ok": False, "error": f"no result within {RUN_LIMIT:g} s"}


def firmware_runs(
    client: str, runs: int, slots: int, path: Path, seed: int, directory: Path, speedup: float
) -> list[dict]:
    """``runs`` uploads by ``client`` to ArduPlane firmware: ``slots`` firmware vehicles,
    each sending SERIAL0 through its own lossy relay (reseeded per run) to a udpin the
    client listens on; after each run the mission is read back on SERIAL1 and cleared."""
    import random
    import threading

    from sitl_firmware import FirmwareFleet, VehicleSpec, find_firmware
    from sitl_firmware.scenario import CMAC

    fw = find_firmware(directory)
    listens = [free_base_port(1) for _ in range(slots)]
    proxies = [LossyProxy(p, loss=BAD_LOSS, delay=BAD_DELAY, seed=seed) for p in listens]
    specs = [
        VehicleSpec("1", 1, CMAC, 0.0, "plane", serial0=f"udpclient:127.0.0.1:{px.port}")
        for px in proxies
    ]
    lines = read_waypoints(path)
    results: list[dict] = []
    lock = threading.Lock()
    pending = list(range(runs))
    try:
        with FirmwareFleet(fw, specs, speedup=speedup) as fleet:

            def worker(slot: int) -> None:
                vehicle, proxy = fleet.vehicles[slot], proxies[slot]
                while True:
                    with lock:
                        if not pending:
                            return
                        k = pending.pop(0)
                    clear(vehicle.check_connection)
                    proxy.rng = random.Random(seed + k)
                    result = _run_process(client, f"udpin:127.0.0.1:{listens[slot]}", path)
                    result["holds"] = holdings(vehicle.check_connection, lines)
                    with lock:
                        results.append(result)

            threads = [threading.Thread(target=worker, args=(k,)) for k in range(slots)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
    finally:
        for px in proxies:
            px.close()
    return results


NAMES = {
    "mavplan": "mavplan (upload; then verified by download)",
    "mavsdk": "MAVSDK MissionRaw upload_mission",
    "mavproxy": "MAVProxy wp load (its own timer)",
}


def result_rows(stats: dict[str, list[dict]]) -> tuple[list[list], dict[str, float]]:
    """The table rows (client, succeeded, median s, failures) and each client's median."""
    med = statistics.median
    rows: list[list] = []
    medians: dict[str, float] = {}
    for client, res in stats.items():
        ok = [r for r in res if r.get("ok")]
        medians[client] = med(r["time"] for r in ok) if ok else float("nan")
        errors = sorted({r.get("error", "") for r in res if not r.get("ok")})
        failures = "; ".join(errors)[:120]
        holds = _holds(res)
        rows.append(
            [NAMES.get(client, client), f"{len(ok)}/{len(res)}", medians[client], holds, failures]
        )
        if client == "mavplan" and ok:
            total = med(r["total"] for r in ok)
            rows.append(
                ["mavplan upload + verifying download", f"{len(ok)}/{len(res)}", total, "", ""]
            )
    return rows, medians


def _holds(res: list[dict]) -> str:
    """'18 complete, 2 partial': what the vehicles held after the runs."""
    from collections import Counter

    counts = Counter(r.get("holds", "not read") for r in res)
    order = ["complete", "altered", "partial", "empty", "unknown", "not read"]
    return ", ".join(f"{counts[k]} {k}" for k in order if counts[k])


HEADERS = ["client", "succeeded", "median s", "vehicle holds afterwards", "failures"]


def result_notes(args, stats: dict[str, list[dict]], medians: dict[str, float], elapsed: float):
    """The lines under the table: the setup, mavplan's successes and its same-run ratios."""
    nan = float("nan")
    ours = stats.get("mavplan", [])
    peers = {c: res for c, res in stats.items() if c != "mavplan" and res}
    full = [c for c, res in peers.items() if all(r.get("ok") for r in res)]
    fastest = min((medians[c] for c in full), default=nan)
    ratio = medians.get("mavplan", nan) / fastest if full else nan
    inv = sum(r.get("invalid_sequence", 0) for r in ours)
    lost_acks = sum(1 for r in ours for n in r.get("notes", []) if "final MISSION_ACK" in n)
    any_ok = [c for c, res in peers.items() if any(r.get("ok") for r in res)]
    fastest_any = min((medians[c] for c in any_ok), default=nan)
    return [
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
        f"**{medians.get('mavplan', nan) / fastest_any:.2f}**.",
        f"- mavplan took {inv} MAV_MISSION_INVALID_SEQUENCE answers in stride over all runs, and "
        f"{lost_acks} runs lost the final ACK and were settled by the verifying download.",
    ]


def firmware_notes(args, stats: dict[str, list[dict]], medians: dict[str, float], elapsed: float):
    nan = float("nan")
    ours = stats.get("mavplan", [])
    peers = [c for c, res in stats.items() if c != "mavplan" and any(r.get("ok") for r in res)]
    fastest = min((medians[c] for c in peers), default=nan)
    runs = args.firmware_runs or args.runs
    return [
        f"- {runs} runs per client, {args.items} items, {BAD_LOSS:.0%} loss and "
        f"{BAD_DELAY * 1e3:.0f} ms delay each way, ArduPlane firmware at speedup "
        f"{args.firmware_speedup:g} ({args.firmware_slots} firmware processes, each through its "
        f"own relay reseeded per run); whole target {elapsed:.0f} s.",
        "- After each run the mission is downloaded on the firmware's second port (SERIAL1) "
        "and compared with what was sent (complete / partial / empty), then cleared.",
        f"- mavplan succeeded {sum(1 for r in ours if r.get('ok'))}/{len(ours)}; mavplan median / "
        f"fastest peer that succeeded at least once: "
        f"**{medians.get('mavplan', nan) / fastest:.2f}**.",
    ]


def _target_stats(target: str, args, path: Path) -> dict[str, list[dict]]:
    """Every client's runs against one target: the simulator, or ArduPlane firmware."""
    stats: dict[str, list[dict]] = {}
    for client in args.clients.split(","):
        if target == "sim":
            print(f"{client}: {args.runs} runs, {args.parallel} at a time ...", flush=True)
            stats[client] = client_runs(client, args.runs, args.parallel, path, seed=101)
            continue
        from sitl_firmware.differential import firmware_dir

        directory = firmware_dir("ardupilot-plane")
        if directory is None:
            raise SystemExit("transfer: no ArduPilot firmware (set MAVPLAN_ARDUPILOT_DIR)")
        runs = args.firmware_runs or args.runs
        print(f"{client} -> ArduPlane firmware: {runs} runs ...", flush=True)
        stats[client] = firmware_runs(
            client, runs, args.firmware_slots, path, 101, directory, args.firmware_speedup
        )
    return stats


def main() -> None:
    import json

    if len(sys.argv) > 1 and sys.argv[1] == "--_run":
        print(json.dumps(run_one(*sys.argv[2:5])), flush=True)
        return
    if len(sys.argv) > 1 and sys.argv[1] == "--_proxies":
        _proxy_main(sys.argv[2:])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--parallel", type=int, default=10, help="runs at a time (every client)")
    ap.add_argument("--items", type=int, default=100)
    ap.add_argument("--clients", default="mavplan,mavsdk,mavproxy")
    ap.add_argument(
        "--targets",
        default="sim",
        help="sim (the simulator), ardupilot (ArduPlane firmware, MAVPLAN_ARDUPILOT_DIR)",
    )
    ap.add_argument("--firmware-runs", type=int, help="runs per client on firmware (--runs)")
    ap.add_argument("--firmware-slots", type=int, default=2, help="firmware processes at once")
    ap.add_argument(
        "--firmware-speedup",
        type=float,
        default=1.0,
        help="1: a real vehicle's timing (the firmware's re-request timers run on simulated "
        "time, so x10 re-requests every 0.1 s wall)",
    )
    args = ap.parse_args()
    path = Path(tempfile.mkdtemp(prefix="mavplan-bench-")) / "mission.waypoints"
    write_waypoints(path, bench_items(args.items))
    sections: list[str] = []
    for target in args.targets.split(","):
        t_start = time.perf_counter()
        stats = _target_stats(target, args, path)
        rows, medians = result_rows(stats)
        body = table(HEADERS, rows)
        elapsed = time.perf_counter() - t_start
        if target == "sim":
            notes = result_notes(args, stats, medians, elapsed)
            title = "Simulator (`mavplan sitl`, ArduPlane profile)"
        else:
            notes = firmware_notes(args, stats, medians, elapsed)
            title = "ArduPlane 4.5.7 firmware (SITL)"
        print(body)
        print("\n".join(notes))
        sections.append(f"### {title}\n\n{body}\n\n" + "\n".join(notes))
    write_section("transfer", "Mission upload over a bad link (issue 10)", "\n\n".join(sections))


if __name__ == "__main__":
    main()
