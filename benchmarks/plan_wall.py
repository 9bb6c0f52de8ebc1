"""Wall time of the whole `mavplan plan` command against its planning compute (issue 14).

Runs ``mavplan plan SCENARIO --out DIR`` as a subprocess (interpreter start, imports,
planning, writing every file, drawing plan.png, printing the summary) on the paper's
4x12 scenario and a seeded random 20x200 one, and reads the planning compute from the
plan's own ``plan.json`` (``timings_s.total``: paths, assignment, tracks, flight check).
Also the import floor: a subprocess that only imports what `mavplan plan` imports
(``--version`` of the interpreter start alone, then the planner and the writers).

Target: wall <= 1.5 x compute. Medians of ``--repeats`` runs (default 3); ratios of the
same run. Run: ``python benchmarks/plan_wall.py [--repeats N] [--quick]``; writes its
section of RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._results import table, write_section  # noqa: E402
from benchmarks.plan import random_scenario  # noqa: E402
from planner.scenario import Scenario  # noqa: E402

PAPER = ROOT / "missions" / "paper-4x12.yaml"
TIMEOUT_S = 300
TARGET = 1.5
#: The `mavplan` console script, run by this interpreter with this tree first on the path.
MAVPLAN = "import sys; from groundstation.cli import main; sys.argv[0] = 'mavplan'; main()"
#: What `mavplan plan` must import before it can plan and write (no drawing).
IMPORTS = (
    "import groundstation.cli, groundstation.commands.plan, planner.load, planner.pipeline,"
    " groundstation.plan_output"
)


def scenario_document(scenario: Scenario) -> dict:
    """``scenario`` as a scenario file (local frame) that :func:`planner.load.load_scenario`
    reads back to the same values."""
    m = scenario.mission

    def finite(value: float):
        return value if math.isfinite(value) else None

    vehicles = []
    for v in scenario.vehicles:
        doc = {"id": v.id, "position": list(v.position), "speed": v.speed}
        doc |= {"max_turn_rate": v.max_turn_rate, "cost_weight": v.cost_weight}
        if v.heading is not None:
            doc["heading"] = v.heading
        if finite(v.range) is not None:
            doc["range"] = v.range
        vehicles.append(doc)
    tasks = [
        {"id": t.id, "position": list(t.position), "score": t.score, "discount": t.discount}
        for t in scenario.tasks
    ]
    zones = [{"id": z.id, "polygon": [list(p) for p in z.polygon]} for z in scenario.zones]
    o = scenario.origin
    return {
        "name": scenario.name,
        "origin": {"lat": o.lat, "lon": o.lon, "alt": o.alt},
        "frame": "local",
        "safety_distance": scenario.safety_distance,
        "mission": {
            "altitude": m.altitude,
            "max_deviation": m.max_deviation,
            "acceptance_radius": m.acceptance_radius,
            "end": m.end,
            "return_home": m.return_home,
            "takeoff": m.takeoff,
        },
        "vehicles": vehicles,
        "tasks": tasks,
        "no_fly_zones": zones,
    }


#: Compiled bytecode for the runs, kept outside the tree: an installed mavplan has its .pyc
#: files, so no run should pay for compiling the sources (PYTHONDONTWRITEBYTECODE would).
PYCACHE = Path(tempfile.gettempdir()) / "mavplan-plan-wall-pycache"


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPYCACHEPREFIX"] = str(PYCACHE)
    return env


def run_plan(scenario_file: Path, work: Path, inline: bool = False) -> tuple[float, float, float]:
    """One ``mavplan plan`` subprocess: (wall s, compute s from plan.json, CPU s of the
    command and its drawing child). ``inline``: plan.png drawn in the process itself."""
    out = work / "out"
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-c", MAVPLAN, "plan", str(scenario_file), "--out", str(out)]
    env = _env() | {"MAVPLAN_DRAW_INLINE": "1" if inline else "0"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {done.stderr.strip()}")
    compute = json.loads((out / "plan.json").read_text())["timings_s"]["total"]
    return wall, float(compute), cpu


#: plan.png on the parent's critical path: the child forked, the plan made, a pause (the
#: parent writing its other files), then the hand-over timed.
HANDOVER = """
import sys, time
from groundstation.draw_worker import DrawWorker
worker = DrawWorker.start()
from planner.load import load_scenario
from planner.pipeline import plan_scenario
scenario = load_scenario(sys.argv[1])
result = plan_scenario(scenario)
time.sleep(0.5)
t0 = time.perf_counter()
worker.draw(sys.argv[2], scenario, result)
print(time.perf_counter() - t0, worker.drew_in_child)
"""


def run_handover(scenario_file: Path, work: Path, inline: bool) -> float:
    """Seconds the parent waits for plan.png: drawn by the child (``inline`` False: its
    imports done beside the planning) or in the process (imports and drawing)."""
    env = _env() | {"MAVPLAN_DRAW_INLINE": "1" if inline else "0"}
    cmd = [sys.executable, "-c", HANDOVER, str(scenario_file), str(work / "handover.png")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S, env=env)
    seconds, in_child = done.stdout.split()
    assert (in_child == "True") != inline, done.stdout
    return float(seconds)


def run_imports(code: str) -> float:
    """Wall time of ``python -c code`` (interpreter start included), s."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, timeout=TIMEOUT_S, env=_env())
    return time.perf_counter() - t0


def instance_rows(label: str, path: Path, work: Path, repeats: int) -> list[list]:
    """The table's two rows of one scenario: plan.png by the forked child, then in-process.
    The two ways alternate run by run, so that both see the same machine (load varies)."""
    pairs = [[run_plan(path, work, inline) for inline in (False, True)] for _ in range(repeats)]
    rows = []
    for inline in (False, True):
        runs = [pair[inline] for pair in pairs]
        wall = statistics.median(r[0] for r in runs)
        compute = statistics.median(r[1] for r in runs)
        cpu = statistics.median(r[2] for r in runs)
        ratio = statistics.median(r[0] / r[1] for r in runs)
        mode = "in-process" if inline else "forked child"
        ok = "yes" if ratio <= TARGET else "no"
        rows.append([label, mode, wall, compute, wall - compute, cpu, ratio, ok])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="the paper scenario only")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="plan_wall.") as tmp:
        work = Path(tmp)
        run_plan(PAPER, work)  # warm-up: bytecode compiled and cached, files in the OS cache
        start = statistics.median(run_imports("pass") for _ in range(args.repeats))
        floor = statistics.median(run_imports(IMPORTS) for _ in range(args.repeats))
        draw = statistics.median(
            run_imports(IMPORTS + ", groundstation.plot") for _ in range(args.repeats)
        )
        instances = [("paper-4x12", PAPER)]
        if not args.quick:
            big = work / "random-20x200.json"
            big.write_text(json.dumps(scenario_document(random_scenario(20, 200, seed=0))))
            instances.append(("random 20x200 (seed 0)", big))
        handover = {
            inline: statistics.median(run_handover(PAPER, work, inline) for _ in range(3))
            for inline in (False, True)
        }
        load = os.getloadavg()[0]
        for label, path in instances:
            rows += instance_rows(label, path, work, args.repeats)
    headers = ["scenario", "plan.png drawn", "wall s", "compute s", "rest s", "CPU s"]
    headers += ["wall / compute", "<= 1.5x"]
    body = table(headers, rows)
    body += (
        f"\n\nMedians of {args.repeats} runs of `mavplan plan SCENARIO --out DIR` as a "
        "subprocess (bytecode cached, as installed); compute is plan.json's `timings_s.total` "
        "(paths, assignment, tracks and the flight check), wall / compute the median of the "
        "same-run ratios, CPU the command's user + system time with its drawing child. "
        "plan.png drawn by a child forked at the start (its matplotlib imports overlap the "
        "planning; `mavplan plan` does that when the load average leaves a core free) or in "
        "the process (`MAVPLAN_DRAW_INLINE=0` / `1` force one); load average at the start "
        f"{load:.2f} on {os.cpu_count()} cores (a busy machine slows the compute that the "
        "child runs beside: compare the walls). Import floor: interpreter start "
        f"{start:.3f} s; start + everything `plan` needs to plan and write {floor:.3f} s; + "
        f"plan.png's drawing modules (matplotlib) {draw:.3f} s. The rest is writing the files, "
        "drawing plan.png and printing the summary. plan.png on the critical path of the paper "
        f"scenario (from handing the plan over to the file written): {handover[False]:.3f} s "
        f"by the forked child, {handover[True]:.3f} s in the process (matplotlib's imports "
        "included)."
    )
    print(body)
    write_section("plan_wall", "Whole `mavplan plan` command: wall time against compute", body)


if __name__ == "__main__":
    main()
