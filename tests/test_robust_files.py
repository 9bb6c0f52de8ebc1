"""Hostile mission files, output paths and plan directories: one line, exit 1 (2 for usage).

Table rows per class of issue 12: special and huge input files, deep or huge JSON, values a
format cannot hold, unusable output paths (convert, download -o, plan --out), a malformed
plan.json for `upload DIR`, a signing key path that does not exist.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from groundstation.formats.qgc_plan import read_plan
from groundstation.formats.waypoints import format_waypoints, read_waypoints
from mavproto.items import Command, Frame, MissionItem
from mavproto.signing import SigningKeyError, load_signing_key
from planner.files import MAX_FILE_BYTES
from tests._robust import TINY, assert_one_line_error, run

HOME = MissionItem(seq=0, command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL, x=47.0, y=8.0, z=400)
WP = MissionItem(
    seq=1, command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL_RELATIVE_ALT, x=47.01, y=8.0, z=100
)


def _plan_doc(**item) -> dict:
    entry = {
        "type": "SimpleItem",
        "command": 16,
        "frame": 3,
        "autoContinue": True,
        "params": [0, 0, 0, 0, 47.01, 8.0, 100],
    }
    entry.update(item)
    return {
        "fileType": "Plan",
        "version": 1,
        "mission": {"plannedHomePosition": [47.0, 8.0, 400], "items": [entry]},
    }


def _special(tmp_path: Path, kind: str, suffix: str) -> Path:
    path = tmp_path / f"in{suffix}"
    if kind == "dev-zero symlink":
        path.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "directory":
        path.mkdir()
    elif kind == "too big":
        with open(path, "wb") as f:
            f.truncate(MAX_FILE_BYTES + 1)
    return path


# name -> (file suffix, file text, what the error says)
INPUT_CASES = {
    "deep .plan JSON": (".plan", "[" * 100_000 + "]" * 100_000, "nested too deeply"),
    "huge .plan integer": (".plan", json.dumps(_plan_doc()).replace("16", "9" * 5000, 1), "JSON"),
    "huge .plan number": (
        ".plan",
        json.dumps(_plan_doc(params=[0, 0, 0, 0, 10**400, 8, 1])),
        "too large",
    ),
    "huge .waypoints integer": (
        ".waypoints",
        "QGC WPL 110\n0\t1\t0\t" + "9" * 5000 + "\t0\t0\t0\t0\t47\t8\t1\t1\n",
        "not an integer",
    ),
    "binary .waypoints": (".waypoints", "\udcff", "not a text file"),
}


@pytest.mark.parametrize("kind", ["dev-zero symlink", "fifo", "directory", "too big"])
@pytest.mark.parametrize("suffix", [".waypoints", ".plan"])
def test_special_input_files_are_refused(tmp_path: Path, kind: str, suffix: str) -> None:
    source = _special(tmp_path, kind, suffix)
    other = ".plan" if suffix == ".waypoints" else ".waypoints"
    code = 2 if kind == "directory" else 1  # click refuses a directory argument itself
    assert_one_line_error(run("convert", str(source), str(tmp_path / f"out{other}")), code)
    assert not (tmp_path / f"out{other}").exists()


@pytest.mark.parametrize("case", sorted(INPUT_CASES))
def test_malformed_mission_files(tmp_path: Path, case: str) -> None:
    suffix, text, what = INPUT_CASES[case]
    source = tmp_path / f"in{suffix}"
    source.write_bytes(text.encode("utf-8", "surrogateescape"))
    other = ".plan" if suffix == ".waypoints" else ".waypoints"
    assert_one_line_error(run("convert", str(source), str(tmp_path / f"out{other}")), 1, what)


@pytest.mark.parametrize(
    ("params", "target"),
    [
        ([0, 0, 0, 0, None, 8.0, 100], ".waypoints"),  # NaN latitude: .waypoints reader refuses
        ([0, 0, 0, 0, 1e308 * 10, 8.0, 100], ".waypoints"),  # inf latitude
    ],
)
def test_convert_refuses_what_its_reader_rejects(tmp_path: Path, params, target: str) -> None:
    source = tmp_path / "in.plan"
    text = json.dumps(_plan_doc(params=params), allow_nan=True).replace("Infinity", "1e999")
    source.write_text(text)
    result = run("convert", str(source), str(tmp_path / f"out{target}"))
    assert_one_line_error(result, 1, "not written")
    assert not (tmp_path / f"out{target}").exists()


def test_convert_output_is_readable_back(tmp_path: Path) -> None:
    source = tmp_path / "in.waypoints"
    source.write_text(format_waypoints([HOME, WP]))
    result = run("convert", str(source), str(tmp_path / "out.plan"))
    assert result.exit_code == 0, result.output
    assert len(read_plan(tmp_path / "out.plan").items) == 2
    assert read_waypoints(source)[1] == WP


@pytest.mark.parametrize("kind", ["missing directory", "a directory", "a device", "a fifo"])
def test_convert_unusable_output_paths(tmp_path: Path, kind: str) -> None:
    source = tmp_path / "in.waypoints"
    source.write_text(format_waypoints([HOME, WP]))
    if kind == "missing directory":
        target = tmp_path / "no" / "out.plan"
    elif kind == "a directory":
        target = tmp_path / "out.plan"
        target.mkdir()
    elif kind == "a device":
        target = tmp_path / "out.plan"
        target.symlink_to("/dev/null")
    else:
        target = tmp_path / "out.plan"
        os.mkfifo(target)
    code = 2 if kind == "a directory" else 1  # click refuses a directory argument itself
    assert_one_line_error(run("convert", str(source), str(target)), code)


@pytest.mark.parametrize("kind", ["missing directory", "a directory"])
def test_download_output_checked_before_the_transfer(tmp_path: Path, kind: str) -> None:
    target = tmp_path / "no" / "m.waypoints" if kind == "missing directory" else tmp_path
    # No vehicle listens on the connection: the output check must come first, at once.
    result = run("download", "udpout:127.0.0.1:9", "-o", str(target), "--timeout", "0.1")
    assert_one_line_error(result, 1, str(target))


def _plan_dir(tmp_path: Path, index) -> Path:
    d = tmp_path / "plan"
    d.mkdir()
    (d / "vehicle-1.waypoints").write_text(format_waypoints([HOME, WP]))
    (d / "plan.json").write_text(index if isinstance(index, str) else json.dumps(index))
    return d


PLAN_JSON_CASES = {
    "not JSON": "{",
    "deep": "[" * 100_000 + "]" * 100_000,
    "huge integer": '{"vehicles": [{"id": ' + "9" * 5000 + "}]}",
    "no vehicles": {"x": 1},
    "vehicles not a list": {"vehicles": 3},
    "entry not an object": {"vehicles": [3]},
    "file with a path": {"vehicles": [{"id": 1, "file": "../vehicle-1.waypoints"}]},
    "file not a string": {"vehicles": [{"id": 1, "file": 7}]},
    "bad system id": {"vehicles": [{"id": 1, "file": "vehicle-1.waypoints", "system_id": "x"}]},
    "id a list": {"vehicles": [{"id": [1], "file": "vehicle-1.waypoints"}]},
    "id with markup": {"vehicles": [{"id": "[/x]", "file": "vehicle-1.waypoints"}]},
    "id with NUL": {"vehicles": [{"id": "a\u0000", "file": "vehicle-1.waypoints"}]},
}


@pytest.mark.parametrize("case", sorted(PLAN_JSON_CASES))
def test_upload_dir_with_malformed_plan_json(tmp_path: Path, case: str) -> None:
    d = _plan_dir(tmp_path, PLAN_JSON_CASES[case])
    result = run("upload", str(d), "--to", "1=udpout:127.0.0.1:9", "--timeout", "0.1")
    assert_one_line_error(result, 1, "not a mavplan plan")


def test_signing_key_path_that_does_not_exist(tmp_path: Path) -> None:
    missing = str(tmp_path / "missing.key")
    with pytest.raises(SigningKeyError, match="does not exist"):
        load_signing_key(missing)
    with pytest.raises(SigningKeyError, match="not a regular file"):
        load_signing_key(str(tmp_path))
    assert load_signing_key("correct horse battery staple") is not None  # a passphrase
    key = tmp_path / "k.key"
    key.write_bytes(bytes(range(32)))
    assert load_signing_key(str(key)) == bytes(range(32))
    d = _plan_dir(tmp_path, {"vehicles": [{"id": 1, "file": "vehicle-1.waypoints"}]})
    result = run("upload", str(d), "--to", "1=udpout:127.0.0.1:9", "--signing-key", missing)
    assert_one_line_error(result, 1, "does not exist")


# -- plan --out ------------------------------------------------------------------


def _out_cases(tmp_path: Path) -> dict[str, str]:
    a_file = tmp_path / "file"
    a_file.write_text("")
    return {
        "empty": "",
        "blank": "  ",
        "a file": str(a_file),
        "under a file": str(a_file / "x"),
        "the current directory": ".",
        "a parent of the current directory": "..",
    }


@pytest.mark.parametrize(
    "case",
    [
        "empty",
        "blank",
        "a file",
        "under a file",
        "the current directory",
        "a parent of the current directory",
    ],
)
def test_plan_unusable_out_is_a_usage_error(tmp_path: Path, case: str, monkeypatch) -> None:
    (tmp_path / "cwd").mkdir()
    monkeypatch.chdir(tmp_path / "cwd")
    out = _out_cases(tmp_path)[case]
    before = sorted(os.listdir(tmp_path))
    assert_one_line_error(run("plan", str(TINY), "--out", out), 2, "--out")
    assert sorted(os.listdir(tmp_path)) == before


def test_plan_out_with_subdirectories_is_refused(tmp_path: Path) -> None:
    (tmp_path / "out" / "keep").mkdir(parents=True)
    assert_one_line_error(run("plan", str(TINY), "--out", str(tmp_path / "out")), 2, "--out")
    assert (tmp_path / "out" / "keep").is_dir()


def test_plan_rerun_swaps_the_whole_directory(tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "out"
    assert run("plan", str(TINY), "--out", str(out)).exit_code == 0
    (out / "vehicle-77.plan").write_text("{}")  # a file of another plan
    (out / "notes.txt").write_text("mine")
    first = json.loads((out / "plan.json").read_text())
    # A failure while writing the second plan leaves the first one complete and alone.
    monkeypatch.setattr(
        "groundstation.plot.write_plan_png", lambda *a: (_ for _ in ()).throw(OSError(28, "full"))
    )
    result = run("plan", str(TINY), "--out", str(out), "--seed", "5")
    assert_one_line_error(result, 1, "full")
    assert json.loads((out / "plan.json").read_text()) == first
    assert (out / "vehicle-77.plan").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary left
    monkeypatch.undo()
    assert run("plan", str(TINY), "--out", str(out), "--seed", "5").exit_code == 0
    assert not (out / "vehicle-77.plan").exists()  # no mix of two plans
    assert (out / "notes.txt").read_text() == "mine"  # not a plan's file: kept
    assert json.loads((out / "plan.json").read_text())["solver"]["seed"] == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


# -- command-line values ------------------------------------------------------------

OPTION_CASES = {
    "timeout nan": (["download", "udpout:127.0.0.1:9", "-o", "m.waypoints", "--timeout", "nan"]),
    "timeout huge": (["download", "udpout:127.0.0.1:9", "-o", "m.waypoints", "--timeout", "1e308"]),
    "retries huge": (["clear", "udpout:127.0.0.1:9", "--retries", "9" * 30]),
    "system id huge": (
        ["download", "udpout:127.0.0.1:9", "-o", "m.waypoints", "--system-id", "9" * 30]
    ),
    "seed thousands of digits": (["plan", str(TINY), "--out", "o", "--seed", "9" * 5000]),
}


@pytest.mark.parametrize("case", sorted(OPTION_CASES))
def test_hostile_option_values_are_usage_errors(tmp_path: Path, case: str, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert_one_line_error(run(*OPTION_CASES[case]), 2)
    assert list(tmp_path.iterdir()) == []


def test_plan_rerun_without_an_atomic_exchange(tmp_path: Path, monkeypatch) -> None:
    # Where renameat2(RENAME_EXCHANGE) is missing: two renames, still never a mix.
    monkeypatch.setattr("groundstation.plan_output._exchange", lambda a, b: False)
    out = tmp_path / "out"
    assert run("plan", str(TINY), "--out", str(out)).exit_code == 0
    (out / "vehicle-77.waypoints").write_text("QGC WPL 110\n")
    (out / "notes.txt").write_text("mine")
    assert run("plan", str(TINY), "--out", str(out), "--seed", "2").exit_code == 0
    assert not (out / "vehicle-77.waypoints").exists()
    assert (out / "notes.txt").read_text() == "mine"
    assert json.loads((out / "plan.json").read_text())["solver"]["seed"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
