"""`mavplan validate` as an operator reads it: warnings first, zones named, lat/lon shown."""

from __future__ import annotations

import pytest
import yaml
from click.testing import CliRunner

from groundstation.cli import main
from tests.conftest import MISSIONS

pytestmark = pytest.mark.timeout(120)


def _validate(path) -> str:
    res = CliRunner(env={"COLUMNS": "250"}).invoke(main, ["validate", str(path)])
    assert res.exit_code == 0, res.output
    return res.output


def test_warnings_come_before_the_tables(tmp_path):
    data = yaml.safe_load((MISSIONS / "tiny-2x4.yaml").read_text())
    data["tasks"][1]["requires"] = "laser"
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    out = _validate(path)
    assert "no vehicle has capability 'laser'" in out
    assert out.index("warning") < out.index("OK -") < out.index("vehicles")


def test_summary_lists_the_zones_by_id():
    out = _validate(MISSIONS / "zurich-3x6-geodetic.yaml")
    head = next(line for line in out.splitlines() if "OK -" in line)
    assert "2 no-fly zones (airport, hospital)" in head
    assert "no-fly zones" in out.split(head, 1)[1]  # and a table of them
    tiny = _validate(MISSIONS / "tiny-2x4.yaml")
    assert "1 no-fly zone (lake)" in tiny


def test_geodetic_scenario_shows_the_lat_lon_its_file_gave():
    path = MISSIONS / "zurich-3x6-geodetic.yaml"
    data = yaml.safe_load(path.read_text())
    out = _validate(path)
    assert "lat, lon" in out
    rows = {}
    for line in out.splitlines():
        cells = [c.strip() for c in line.split("\u2502")]
        if len(cells) > 3 and "," in cells[2]:
            rows[cells[1]] = tuple(float(v) for v in cells[2].split(","))
    for item in (*data["vehicles"], *data["tasks"]):
        lat, lon = item["position"]
        shown = rows[str(item["id"])]
        assert shown == pytest.approx((lat, lon), abs=1.1e-6), item["id"]
    assert "lat, lon" not in _validate(MISSIONS / "tiny-2x4.yaml")  # local: metres only


def test_no_minus_zero_in_positions():
    assert "-0 " not in _validate(MISSIONS / "zurich-3x6-geodetic.yaml").replace("-0,", "-0 ")
