"""The one safety geometry: loading, site overrides, errors that name the file and key, table touch-off."""

from __future__ import annotations

import numpy as np
import pytest

from uarm.safety import DEFAULT_PATH, SafetyConfigError, load_safety_geometry, write_table_height


def test_default_geometry_is_relative_to_the_table():
    g = load_safety_geometry(DEFAULT_PATH)
    assert g.table_z_m == 0.0
    assert g.workspace_box().inside(g.move_box())
    assert {name for name, _ in g.keep_out_boxes()} >= {"base", "top_camera", "front_camera"}


def test_a_site_file_overrides_keys_and_moves_every_box_with_the_table(tmp_path):
    site = tmp_path / "site.yaml"
    site.write_text("table_z_m: -0.02\n")
    base, moved = load_safety_geometry(DEFAULT_PATH), load_safety_geometry(site)
    assert moved.table_z_m == -0.02
    assert np.allclose(np.array(moved.move_box().low) - base.move_box().low, [0, 0, -0.02])
    assert np.allclose(moved.home_m() - base.home_m(), [0, 0, -0.02])
    assert np.allclose(np.array(moved.keep_out_boxes()[0][1].high) - base.keep_out_boxes()[0][1].high, [0, 0, -0.02])
    assert moved.floor_z_m() == pytest.approx(-0.02 + base.min_tool_height_m)
    assert str(site) in moved.source


def test_site_file_from_the_environment(tmp_path, monkeypatch):
    site = tmp_path / "s.yaml"
    site.write_text("table_z_m: 0.01\n")
    monkeypatch.setenv("SSLRL_SAFETY_FILE", str(site))
    assert load_safety_geometry().table_z_m == 0.01


@pytest.mark.parametrize("text, match", [
    ("bogus: 1\n", "unknown key.*bogus"),
    ("table_z_m: high\n", "must be numbers"),
    ("move_box: {low: [0.16, -0.11, 0.03], high: [0.10, 0.11, 0.14]}\n", "must be below high"),
    ("move_box: {low: [0.16, -0.11, 0.03], high: [0.40, 0.11, 0.14]}\n", "inside the workspace"),
    ("workspace: {low: [0.1, 0.2]}\n", "exactly 'low' and 'high'"),
    ("home: [0.5, 0.0, 0.1]\n", "home"),
    ("- a list\n", "must be a mapping"),
    ("table_z_m: [\n", "not valid YAML"),
])
def test_bad_files_are_refused_naming_the_file_and_key(tmp_path, text, match):
    site = tmp_path / "site.yaml"
    site.write_text(text)
    with pytest.raises(SafetyConfigError, match=match) as info:
        load_safety_geometry(site)
    assert str(site) in str(info.value)


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(SafetyConfigError, match="not found"):
        load_safety_geometry(tmp_path / "nope.yaml")


def test_write_table_height_keeps_other_keys_and_refuses_nonsense(tmp_path):
    site = tmp_path / "site.yaml"
    site.write_text("min_tool_height_m: 0.01\n")
    geometry = write_table_height(site, -0.0125)
    assert geometry.table_z_m == -0.0125 and geometry.min_tool_height_m == 0.01
    again = load_safety_geometry(site)
    assert again.table_z_m == -0.0125 and again.min_tool_height_m == 0.01
    before = site.read_text()
    with pytest.raises(SafetyConfigError, match="table_z_m"):
        write_table_height(site, 3.0)
    assert site.read_text() == before  # nothing written
    fresh = tmp_path / "new" / "site.yaml"
    assert write_table_height(fresh, 0.004).table_z_m == 0.004 and fresh.is_file()
