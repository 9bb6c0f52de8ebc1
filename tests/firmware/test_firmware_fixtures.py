"""The firmware fixtures' rules, without firmware: skip outside CI, fail under CI, fail on
a directory named on purpose that holds none."""

from __future__ import annotations

import pytest

from tests.firmware import _support
from tests.firmware._support import load_firmware


@pytest.fixture
def no_default(monkeypatch, tmp_path):
    """A repository with nothing beside it, and neither variable set."""
    monkeypatch.setattr(_support, "ROOT", tmp_path / "repo")
    for name in (*_support.ENV.values(), "CI"):
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


@pytest.mark.parametrize("kind", ["ardupilot", "px4"])
def test_missing_firmware_skips_with_one_line_outside_ci(no_default, kind):
    with pytest.raises(pytest.skip.Exception) as skipped:
        load_firmware(kind)
    reason = str(skipped.value)
    assert _support.ENV[kind] in reason and "\n" not in reason


@pytest.mark.parametrize("kind", ["ardupilot", "px4"])
def test_missing_firmware_fails_under_ci(no_default, kind):
    no_default.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception) as failed:
        load_firmware(kind)
    assert "CI is set" in str(failed.value)


def test_a_variable_naming_a_directory_without_firmware_fails_even_outside_ci(no_default, tmp_path):
    no_default.setenv("MAVPLAN_ARDUPILOT_DIR", str(tmp_path))
    with pytest.raises(pytest.fail.Exception) as failed:
        load_firmware("ardupilot")
    assert "MAVPLAN_ARDUPILOT_DIR" in str(failed.value) and "no SITL firmware" in str(failed.value)


def test_the_default_is_shared_beside_the_repository(no_default, tmp_path):
    (tmp_path / "shared" / "ardupilot").mkdir(parents=True)
    assert _support.firmware_dir("ardupilot") == tmp_path / "shared" / "ardupilot"
    assert _support.firmware_dir("px4") is None
