"""`mavplan demo` end to end: plan, upload, fly, report, on the paper's scenario."""

from __future__ import annotations

import json

from click.testing import CliRunner

from groundstation.cli import main


def test_demo_flies_the_plan_and_agrees_with_its_flight_check(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["demo"])
    out = tmp_path / "mavplan-demo"
    for name in ("plan.json", "plan.png", "flown.png", "report.json"):
        assert (out / name).stat().st_size > 0, name
    report = json.loads((out / "report.json").read_text())
    plan = json.loads((out / "plan.json").read_text())
    # The demo succeeds exactly when the plan's flight check passes every task (today's
    # tracks still turn at r_min through tasks, so it does not yet).
    check = plan["flight_check"]
    all_within = check["within"] == check["tasks"]
    assert (result.exit_code == 0) == all_within == report["ok"], result.output
    if all_within:
        assert "demo OK: every vehicle reached all its tasks" in result.output
    planned = {v["id"]: v for v in plan["vehicles"] if v["tasks"]}
    flown = {v["vehicle"]: v for v in report["vehicles"]}
    assert set(flown) == set(planned)
    for vid, p in planned.items():
        v = flown[vid]
        assert [t["task"] for t in v["visits"]] == p["tasks"]
        assert v["in_order"]
        assert v["max_turn_rate"] <= v["turn_rate_limit"] + 1e-6
        assert not [b for b in v["breaches"] if b["part"] == "mission"]
        # The simulator's flight and the plan's flight check agree within a few metres.
        for visit, task in zip(v["visits"], p["flight"]["tasks"], strict=True):
            assert abs(visit["closest_m"] - task["miss_m"]) < 3.0, (vid, visit, task)
            assert abs(visit["time_s"] - task["time_s"]) < 1.0, (vid, visit, task)
            assert (visit["closest_m"] <= visit["radius_m"]) == task["within"]
        assert abs(v["flown_length_m"] - p["flight"]["length_m"]) < 0.002 * v["flown_length_m"]
        for zone, d in v["clearance_m"].items():
            assert abs(d - p["flight"]["zone_clearance_m"][zone]) < 5.0, (vid, zone)


def test_demo_flies_any_scenario_given(tmp_path):
    """`demo --scenario FILE` on the simulator: the firmware scenario, at a given speed-up."""
    from tests.conftest import ROOT

    scenario = ROOT / "missions" / "cmac-2x6-firmware.yaml"
    out = tmp_path / "d"
    result = CliRunner().invoke(
        main, ["demo", "--scenario", str(scenario), "--out", str(out), "--speedup", "200"]
    )
    assert result.exit_code == 0, result.output
    assert "planning cmac-2x6-firmware: 2 vehicles, 6 tasks, 2 no-fly zones" in result.output
    assert "flown by simulated autopilots at x200" in result.output
    report = json.loads((out / "report.json").read_text())
    assert report["scenario"] == "cmac-2x6-firmware"
    assert report["flown_by"] == "simulated autopilots" and report["speedup"] == 200
    assert sorted(t["task"] for v in report["vehicles"] for t in v["visits"]) == [
        f"t{k}" for k in range(1, 7)
    ]


def test_demo_refuses_defaults_without_firmware(tmp_path):
    parm = tmp_path / "p.parm"
    parm.write_text("")
    result = CliRunner().invoke(main, ["demo", "--defaults", str(parm)])
    assert result.exit_code == 2 and "--defaults goes with --firmware" in result.output
