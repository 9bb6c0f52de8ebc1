"""`mavplan route` points: lat/lon said explicitly, the form understood always shown."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from groundstation.cli import main
from planner.load import load_scenario
from tests.conftest import MISSIONS

pytestmark = pytest.mark.timeout(120)
GEO = MISSIONS / "zurich-3x6-geodetic.yaml"


def _route(*args: str):
    return CliRunner().invoke(main, ["route", str(GEO), *args])


def test_ll_point_is_read_as_latitude_longitude():
    res = _route("ll:47.41,8.50", "T1")
    assert res.exit_code == 0, res.output
    assert res.output.startswith("point lat,lon (47.41, 8.5) -> task T1:")
    first = res.output.splitlines()[2].split()
    assert float(first[3]) == pytest.approx(47.41, abs=1e-7)
    assert float(first[4]) == pytest.approx(8.50, abs=1e-7)
    x, y = load_scenario(GEO).frame.to_local(47.41, 8.50)
    assert float(first[1]) == pytest.approx(x, abs=0.1) and float(first[2]) == pytest.approx(
        y, abs=0.1
    )


def test_bare_pair_in_a_geodetic_scenario_says_it_was_read_as_metres():
    res = CliRunner().invoke(main, ["route", str(GEO), "47.41,8.50", "T1"])
    assert res.exit_code == 0, res.output
    assert "note: 47.41,8.50 read as x,y in local metres; write ll:47.41,8.50" in res.output
    assert "point (47.41, 8.5) -> task T1" in res.output
    local = CliRunner().invoke(main, ["route", str(MISSIONS / "tiny-2x4.yaml"), "10,20", "a"])
    assert local.exit_code == 0 and "note:" not in local.output  # a local scenario: no doubt


@pytest.mark.parametrize(
    ("point", "words"),
    [
        ("ll:95,8", "read as ll:LAT,LON: latitude must be in [-90, 90]"),
        ("xy:abc", "write x,y (or xy:X,Y) in local metres or ll:LAT,LON"),
        ("1e9,0", "read as x,y in local metres"),
    ],
)
def test_errors_say_which_form_was_understood(point, words):
    res = _route(point, "T1")
    assert res.exit_code == 1
    assert words in res.output and len(res.output.strip().splitlines()) == 1, res.output


def test_a_point_near_a_zone_names_the_zone():
    res = _route("1000,2600", "T1")  # inside 'airport'
    assert res.exit_code == 1
    assert (
        "point (1000, 2600) (x,y in local metres) lies inside no-fly zone 'airport'" in res.output
    )
    zone = load_scenario(GEO).zones[0]
    x = max(p[0] for p in zone.polygon) + 200  # 200 m east of the zone's eastmost vertex
    y = next(p[1] for p in zone.polygon if p[0] == max(q[0] for q in zone.polygon))
    res = _route(f"{x:g},{y:g}", "T1")
    assert res.exit_code == 1, res.output
    assert "from no-fly zone 'airport': closer than 400 m (the safety distance)" in res.output
