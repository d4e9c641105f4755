"""`cyclopt explore` (issue 11): levers optimised next to the unchanged problem; the answer line."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from cyclopt.cli import app
from cyclopt.study.config import ConfigError
from cyclopt.study.explore import ExploreConfig, Lever, load_explore_config, what_it_takes
from studyfiles import study_toml

#: The tiny study on a short synthetic recording: one hand with the knife's weight, a 6-tendon design.
STUDY = study_toml(
    tension_min_N=1.0, tension_max_N=60.0,
    task={"source": "synthetic-esd", "seed": 3, "duration_s": 8.0, "max_samples": 40},
    cases=[{"name": "single curvature, 70 mm", "curvature": "single", "bowel_diameter_mm": 70.0}],
    instruments={"right": {"loads": "zero", "weight_N": 0.1, "weight_at_mm": 30.0}},
    design={"n_tendons": 6, "scaffold_length_mm": 100.0, "tool_length_min_mm": 40.0, "tool_length_max_mm": 140.0},
    optimiser={"max_evals": 100, "workers": 1, "hybrid": {"swarm_size": 8}},
)

EXPLORE = """
study = "study.toml"
target_pct = {target}
evals = 40
[[levers]]
name = "7 tendons"
n_tendons = 7
[[levers]]
name = "free radius, per-tendon x, clearance 0.5 mm"
free_radius = true
feed = "per_tendon"
clearance_mm = 0.5
near_mm = 3.0
[[levers]]
name = "one attachment point per triad"
attach = "shared"
"""


def test_what_it_takes_picks_the_first_lever_reaching_the_target():
    rows = [{"lever": "none", "coverage_pct": 98.5}, {"lever": "a", "coverage_pct": 90.0},
            {"lever": "b", "coverage_pct": 99.4}, {"lever": "c", "coverage_pct": 100.0}]
    assert what_it_takes(rows, 99.0) == "b: 99.4 %"
    assert what_it_takes(rows[:2], 99.9) == "none found within the limits: best 98.5 % (none)"
    assert what_it_takes(rows, 98.0) == "no change needed: 98.5 %"


def test_config_errors_name_the_file(tmp_path):
    p = tmp_path / "e.toml"
    p.write_text('levers = [{name = "x", n_tendon = 7}]\n')
    with pytest.raises(ConfigError, match="e.toml"):
        load_explore_config(p)
    with pytest.raises(ValueError):
        ExploreConfig(levers=[])
    assert Lever(name="x", n_tendons=8).n_tendons == 8


def test_explore_cli_runs_levers_and_writes_json(tmp_path):
    (tmp_path / "study.toml").write_text(STUDY)
    (tmp_path / "explore.toml").write_text(EXPLORE.format(target=50.0))
    r = CliRunner().invoke(app, ["explore", str(tmp_path / "explore.toml"), "--out", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    res = json.loads((tmp_path / "out" / "explore.json").read_text())
    (case,) = res["cases"]
    assert [row["lever"] for row in case["rows"]] == ["none", "7 tendons", "free radius, per-tendon x, clearance 0.5 mm",
                                                      "one attachment point per triad"]
    dims = {row["lever"]: row["dim"] for row in case["rows"]}
    assert dims["7 tendons"] == dims["none"] + 3  # (θ, p, x) of the 7th tendon
    assert dims["free radius, per-tendon x, clearance 0.5 mm"] == dims["none"] + 1 + 4  # R_s, x_1..6 for x_front/back
    assert dims["one attachment point per triad"] == dims["none"] - 4  # p_front, p_back for p_1..6
    shared = [t["attach"] for t in case["rows"][3]["design"]["tendons"]]
    assert len(set(shared[:3])) == 1 and len(set(shared[3:])) == 1
    assert len(case["rows"][1]["design"]["tendons"]) == 7
    assert case["answer"] == what_it_takes(case["rows"], 50.0) and "→" in r.output
    assert res["synthetic"] is True and res["evals_per_lever"] == 40
    # an unknown case is an error that names it
    (tmp_path / "bad.toml").write_text('study = "study.toml"\ncases = ["left/x"]\n' + EXPLORE.split("\n", 3)[3])
    r = CliRunner().invoke(app, ["explore", str(tmp_path / "bad.toml")])
    assert r.exit_code == 2 and "left/x" in r.output


def test_command_line_overrides_are_validated_with_the_file(tmp_path, monkeypatch):
    (tmp_path / "study.toml").write_text(STUDY)
    (tmp_path / "explore.toml").write_text(EXPLORE.format(target=50.0))
    e = load_explore_config(tmp_path / "explore.toml", evals=12, cases=["left/a", "left/b"])
    assert e.evals == 12 and e.cases == ["left/a", "left/b"]
    with pytest.raises(ConfigError, match="explore.toml"):
        load_explore_config(tmp_path / "explore.toml", evals=0)
    # an unknown --case stops before the task-space is loaded
    from cyclopt.study import build

    def no_load(*a, **k):
        raise AssertionError("loaded the task-space before validating the cases")

    monkeypatch.setattr(build, "load_recording", no_load)
    r = CliRunner().invoke(app, ["explore", str(tmp_path / "explore.toml"), "--case", "left/nowhere"])
    assert r.exit_code == 2 and "left/nowhere" in r.output


def test_the_shipped_explore_configuration_loads():
    """bench/explore.toml (the stored results' configuration) validates, every lever kind in it."""
    from pathlib import Path

    e = load_explore_config(Path(__file__).resolve().parents[1] / "bench" / "explore.toml")
    tool = next(lv for lv in e.levers if lv.tool_length_mm is not None)
    assert tool.tool_length_mm == [40.0, 200.0]
    assert {lv.attach for lv in e.levers} >= {"shared"} and {lv.n_tendons for lv in e.levers} >= {7, 8}
    with pytest.raises(ValueError):
        Lever(name="x", tool_length_mm=[40.0])
