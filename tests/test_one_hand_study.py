"""Issue 22 item 4 (study side): a study on a one-instrument recording.

The configuration's hand that the recording lacks is skipped with a printed note
(``missing_instrument = "skip"``, the default) or refused at load (``"error"``); a recording
holding none of the configured hands is refused at load. The recordings are small synthetic
tracks built here (one Track in a TaskSpace), as a one-rigid-body Motive take gives.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.cli import app
from cyclopt.data.taskspace import TaskSpace, Track
from cyclopt.rotations import matrix_from_yaw_pitch_roll
from cyclopt.study.build import load_study_task, studied_config
from cyclopt.study.plan import plan_run
from cyclopt.study.config import ConfigError, load_config, load_preset

runner = CliRunner()


def _one_hand(path: Path, hand: str, n: int = 60, seed: int = 0) -> Path:
    """A task of ``hand`` only, in S: tips within ±4 mm of (120, 0, 0) mm, tool along +x within ~3°, no load."""
    rng = np.random.default_rng(seed)
    P = np.array([0.12, 0.0, 0.0]) + rng.uniform(-0.004, 0.004, (n, 3))
    R = matrix_from_yaw_pitch_roll(rng.uniform(-0.05, 0.05, (n, 3)))
    TaskSpace({hand: Track(np.arange(n) * 0.01, P, R, np.zeros((n, 3)))}, {"frame": "S"}).save(path)
    return path


def _toml(tmp_path: Path, task: Path, extra: str = "") -> Path:
    cfg = tmp_path / "study.toml"
    cfg.write_text(f"""baseline = false
export_parts = false
{extra}
[task]
source = "file"
path = "{task}"
[[cases]]
name = "single curvature, 70 mm"
curvature = "single"
bowel_diameter_mm = 70.0
[optimiser]
max_evals = 40
workers = 1
[optimiser.hybrid]
swarm_size = 12
""")
    return cfg


@pytest.mark.parametrize("hand,other", [("right", "left"), ("left", "right")])
def test_the_missing_hand_is_skipped_with_a_note(tmp_path, hand, other):
    task = _one_hand(tmp_path / f"{hand}.npz", hand)
    cfg = load_config(_toml(tmp_path, task), base=load_preset("quick"))
    assert set(cfg.instruments) == {"left", "right"} and plan_run(cfg).bimanual.enabled  # the quick preset studies both
    notes: list[str] = []
    ts = load_study_task(cfg, cfg.task)
    run = studied_config(cfg, {cfg.task.label: ts}, notes.append)
    assert list(run.instruments) == [hand]
    plan = plan_run(run)
    assert [j.instrument for j in plan.jobs] == [hand]  # baseline off: only this hand's cases
    assert not plan.bimanual.enabled and not plan.bimanual.joint  # one hand: no bimanual stage
    assert len(notes) == 1 and f"no track for {other}" in notes[0] and "skipped" in notes[0]


def test_the_missing_hand_is_an_error_at_load_when_the_configuration_requires_it(tmp_path):
    task = _one_hand(tmp_path / "right.npz", "right")
    out = tmp_path / "out"
    r = runner.invoke(app, ["optimise", str(_toml(tmp_path, task, 'missing_instrument = "error"')),
                            "--preset", "quick", "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert "right.npz" in r.output and "no track for instrument 'left'" in r.output
    assert "Traceback" not in r.output and not out.exists()


def test_a_recording_with_none_of_the_configured_hands_is_refused_at_load(tmp_path):
    task = _one_hand(tmp_path / "left.npz", "left")
    cfg = _toml(tmp_path, task)
    cfg.write_text(cfg.read_text() + '[instruments.right]\nloads = "zero"\n')
    out = tmp_path / "out"
    r = runner.invoke(app, ["optimise", str(cfg), "--preset", "quick", "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert "left.npz" in r.output and "none of the configuration's [instruments] (right)" in r.output
    assert not out.exists()


def test_cohort_recordings_of_one_hand_skip_the_other(tmp_path):
    from cyclopt.study.cohort import load_recordings, load_study_config, load_study_preset

    # two different recordings (the same one twice is refused, issue 29)
    recs = [_one_hand(tmp_path / f"r{k}.npz", "right", seed=k) for k in (1, 2)]
    toml = tmp_path / "cohort.toml"
    toml.write_text("".join(f'[[recordings]]\nsource = "file"\npath = "{p}"\n' for p in recs)
                    + '[instruments.left]\nloads = "zero"\n[instruments.right]\nloads = "zero"\n')
    cfg = load_study_config(toml, base=load_study_preset("study-quick"))
    cohort = load_recordings(cfg, tmp_path / "rec")
    notes: list[str] = []
    run = studied_config(cfg, {r.name: r.taskspace for r in cohort}, notes.append)
    assert list(run.instruments) == ["right"] and "no track for left" in notes[0]
    strict = cfg.model_copy(update={"missing_instrument": "error"})
    with pytest.raises(ConfigError, match=r"r1\.npz, r2\.npz: no track for instrument 'left'"):
        studied_config(strict, {r.name: r.taskspace for r in cohort})


@pytest.mark.slow
def test_optimise_runs_end_to_end_on_a_right_hand_recording(tmp_path):
    """The whole verb, the quick preset with a tiny budget: the right hand's case, no bimanual stage,
    the report without the left hand's or the bimanual sections. Minutes on a busy 2-core machine
    (numba compilation, the standard fit, the report's figures)."""
    task = _one_hand(tmp_path / "right.npz", "right")
    out = tmp_path / "out"
    r = runner.invoke(app, ["optimise", str(_toml(tmp_path, task)), "--preset", "quick", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "no track for left" in r.output and "Table I" in r.output
    res = json.loads((out / "results.json").read_text())
    assert [c["instrument"] for c in res["cases"]] == ["right"]
    assert res.get("bimanual") is None
    html = (out / "report.html").read_text()
    heads = [re.sub("<[^>]+>", "", h) for h in re.findall(r"<h[1-4][^>]*>(.*?)</h[1-4]>", html)]
    assert any(h.startswith("Right instrument") for h in heads), heads
    assert not any("Left" in h or "imanual" in h for h in heads), heads
    # No empty section: a heading is followed by content, or by a deeper heading (its subsections).
    levels = [int(k) for k in re.findall(r"<h([1-4])[^>]*>.*?</h[1-4]>", html)]
    bodies = re.split(r"<h[1-4][^>]*>.*?</h[1-4]>", html)[1:]
    for k, (level, body) in enumerate(zip(levels, bodies)):
        deeper_next = k + 1 < len(levels) and levels[k + 1] > level
        assert re.sub(r"<[^>]+>|\s", "", body) or deeper_next, heads[k]
