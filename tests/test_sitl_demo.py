"""`mavplan demo` end to end: plan, upload, fly, report, on the paper's scenario."""

from __future__ import annotations

import json

from click.testing import CliRunner

from groundstation.cli import main


def test_demo_flies_every_task_and_writes_its_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["demo"])
    assert result.exit_code == 0, result.output
    assert "demo OK: every vehicle reached all its tasks" in result.output
    out = tmp_path / "mavplan-demo"
    for name in ("plan.json", "plan.png", "flown.png", "report.json"):
        assert (out / name).stat().st_size > 0, name
    report = json.loads((out / "report.json").read_text())
    plan = json.loads((out / "plan.json").read_text())
    assert report["ok"] is True
    planned = {v["id"]: v["tasks"] for v in plan["vehicles"] if v["tasks"]}
    flown = {v["vehicle"]: v for v in report["vehicles"]}
    assert set(flown) == set(planned)
    for vid, tasks in planned.items():
        v = flown[vid]
        assert [t["task"] for t in v["visits"]] == tasks
        assert all(t["reached"] and t["closest_m"] <= t["radius_m"] for t in v["visits"]), v
        assert v["in_order"] and v["all_tasks_reached"]
        assert v["max_turn_rate"] <= v["turn_rate_limit"] + 1e-6
        assert not [b for b in v["breaches"] if "(mission" in b]
        assert abs(v["flown_length_m"] - v["planned_length_m"]) < 0.02 * v["planned_length_m"]
    assert report["seconds"]["total"] < 60
