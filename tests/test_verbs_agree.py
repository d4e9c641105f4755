"""One number per question (issue 26): ``place``, ``standard``, ``workspace`` and ``evaluate`` (with and
without ``--config``) give the same coverage, area and volume for the same design on the same task.

They used to disagree: ``place`` fitted the standard on the studies' 5 × 5 grid and ``standard`` on
its own finer one (46.6 % vs 48.6 %); ``workspace`` measured the volume of its reach region where
``evaluate`` measured the objective's grid (11.54 vs 11.06 cm³).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.cli import app
from cyclopt.data.taskspace import TaskSpace
from studyfiles import home_track, study_toml

runner = CliRunner()

STUDY = study_toml(name="agree", task=None, workspace=None, standard=None,
                   instruments={"left": {"loads": "measured"}}, optimiser={"max_evals": 10})


def _task(rng, k=70):
    """A small task near the standard design's home pose, partly out of its reach (some misses)."""
    return home_track(rng, k, shift=(0.0, 0.01, 0.0), spread_m=0.02, angle_rad=0.3, force_n=2.0)


def _ok(args):
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    return r.output


def _one(pattern, text):
    found = re.findall(pattern, text)
    assert len(found) == 1, (pattern, text)
    return float(found[0])


def test_every_verb_gives_the_same_figure_for_the_same_design_and_task(tmp_path):
    raw, placed, design = tmp_path / "raw.npz", tmp_path / "placed.npz", tmp_path / "std.json"
    TaskSpace({"left": _task(np.random.default_rng(11))}).save(raw)
    out = _ok(["place", str(raw), "--out", str(placed)])
    place_pct = _one(r"coverage of the standard configuration: before [0-9.]+ % \(.*?\), after ([0-9.]+) %", out)
    out = _ok(["standard", str(placed), "--instrument", "left", "--out", str(design)])
    std_pct = _one(r"coverage ([0-9.]+) %", out)
    std_area = _one(r"as the studies measure it \(results.json area_cm2\): ([0-9.]+) cm²", out)
    assert std_pct == pytest.approx(place_pct, abs=0.051)  # place prints one decimal
    assert 0 < std_pct < 100  # a task with misses: the figure could differ

    out = _ok(["workspace", str(design), "--task", str(placed), "--instrument", "left", "--load", "task"])
    ws_pct = _one(r"coverage ([0-9.]+) %", out)
    ws_area = _one(r"as the studies measure it \(results.json area_cm2\): ([0-9.]+) cm²", out)
    ws_vol = _one(r"`cyclopt evaluate --measure volume` measure it .*?: ([0-9.]+) cm³", out)

    ev = json.loads(_ok(["evaluate", str(design), str(placed), "--instrument", "left", "--json", "--no-misses"]))
    ev_vol = json.loads(_ok(["evaluate", str(design), str(placed), "--instrument", "left", "--json", "--no-misses",
                             "--measure", "volume"]))
    (tmp_path / "study.toml").write_text(STUDY)
    evc = json.loads(_ok(["evaluate", str(design), str(placed), "--instrument", "left", "--json", "--no-misses",
                          "--config", str(tmp_path / "study.toml")]))

    for pct in (ws_pct, 100 * ev["coverage"], 100 * evc["coverage"]):
        assert pct == pytest.approx(std_pct, abs=0.01)
    for area in (ws_area, 1e4 * ev["workspace_area"], 1e4 * evc["workspace_area"]):
        assert area == pytest.approx(std_area, abs=5e-4)
    assert ev_vol["workspace_volume"] * 1e6 == pytest.approx(ws_vol, abs=5e-5)
    assert ev_vol["workspace_volume"] > 0


def test_evaluate_with_a_study_refuses_its_own_measurement_options_and_a_missing_case(tmp_path):
    import cyclopt

    task, design = tmp_path / "t.npz", tmp_path / "d.json"
    TaskSpace({"left": _task(np.random.default_rng(2), k=20)}).save(task)
    cyclopt.save_design(cyclopt.standard_design(), design)
    (tmp_path / "study.toml").write_text(STUDY)
    base = ["evaluate", str(design), str(task), "--config", str(tmp_path / "study.toml")]
    r = runner.invoke(app, [*base, "--step-mm", "3"])
    assert r.exit_code == 2 and "--step-mm" in r.output and "study sets" in r.output, r.output
    r = runner.invoke(app, [*base, "--case", "nope"])
    assert r.exit_code == 2 and "'nope'" in r.output and "straight, 70 mm" in r.output, r.output
    r = runner.invoke(app, ["evaluate", str(design), str(task), "--case", "straight, 70 mm"])
    assert r.exit_code == 2 and "--case needs --config" in r.output, r.output
    r = runner.invoke(app, [*base, "--no-misses"])
    assert r.exit_code == 0 and "the report's measure" in r.output and "'straight, 70 mm'" in r.output, r.output
