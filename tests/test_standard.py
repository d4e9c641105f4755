"""The standard configuration fit (seed §IIc) and ``cyclopt standard``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cyclopt
from cyclopt.design import DesignError
from cyclopt.manufacturing import DEFAULT_RULES
from cyclopt.data.taskspace import TaskSpace, Track
from cyclopt.kinematics import tool_pose_from_tip_pose
from cyclopt.rotations import matrix_from_yaw_pitch_roll, yaw_pitch_roll_from_matrix
from cyclopt.workspace import GridError, TaskFrameError, fit_standard, place_standard, task_coverage

DEG = math.pi / 180


def task(rng, n=80, centre=(0.10, 0.003, -0.002), yaw=0.05, pitch=-0.04):
    P = np.asarray(centre) + rng.normal(0, 0.003, (n, 3))
    ypr = np.column_stack([yaw + rng.normal(0, 0.05, n), pitch + rng.normal(0, 0.05, n), np.zeros(n)])
    return Track(np.arange(n) * 0.01, P, matrix_from_yaw_pitch_roll(ypr), rng.normal(0, 0.2, (n, 3)))


@pytest.mark.parametrize("bend_at", [None, 0.05])
def test_placement_is_the_balanced_standard_geometry(bend_at):
    tr = task(np.random.default_rng(0))
    d, info = place_standard(tr, 0.01, 0.04, tool_length=0.06, bend_at=bend_at, bend_y=0.2 if bend_at else 0.0)
    c = tr.positions.mean(axis=0)
    # the centre pose has the task's mean yaw and pitch
    ypr = yaw_pitch_roll_from_matrix(info["centre_rotation"])
    assert abs(ypr[0] - 0.05) < 0.03 and abs(ypr[1] + 0.04) < 0.03
    o, R_T = tool_pose_from_tip_pose(d.tool, c[None], info["centre_rotation"][None])
    a = o[0] + d.attach[:, None] * R_T[0][:, 0]
    assert info["balanced"]
    assert math.isclose(a[:, 0].mean(), d.feed_x.mean(), abs_tol=1e-12)  # attachment centroid in feed plane
    # the front row at the printable band's distal end (manufacturing rules), not the rim
    assert math.isclose(d.feed_x[0], 0.10 - DEFAULT_RULES.edge_margin) and math.isclose(d.feed_x[0] - d.feed_x[3], 0.04)
    assert math.isclose(d.attach[0] - d.attach[3], 0.01)


def test_fit_maximises_coverage_then_workspace():
    tr = task(np.random.default_rng(1))
    la, le = [0.01, 0.02, 0.03], [0.02, 0.03, 0.04, 0.05]
    fit = fit_standard(tr, tool_length=0.06, l_att=la, l_entry=le)
    t = fit.table
    assert len(t["l_att"]) == 12 and set(t["l_att"]) == set(la) and set(t["l_entry"]) == set(le)
    # L_entry < L_att is skipped (x-distance constraint)
    skipped = np.asarray(t["l_entry"]) < np.asarray(t["l_att"])
    assert not np.any(t["valid"][skipped]) and np.all(t["valid"][~skipped])
    v = t["valid"]
    best_cov = np.nanmax(t["coverage"][v])
    assert fit.coverage.percent == best_cov
    tied = v & (t["coverage"] == best_cov)
    assert fit.workspace == np.nanmax(t["workspace"][tied])
    # the reported design is what the table says and covers as reported
    assert math.isclose(fit.design.attach[0] - fit.design.attach[3], fit.l_att)
    assert task_coverage(fit.design, tr).percent == fit.coverage.percent
    assert "grid searched" in fit.summary() and "L_att" in fit.table_text()


def test_fit_accepts_taskspace_and_names_instrument():
    tr = task(np.random.default_rng(2))
    ts = TaskSpace({"left": tr, "right": tr})
    with pytest.raises(GridError, match="name one"):
        fit_standard(ts, l_att=[0.01], l_entry=[0.04])
    fit = fit_standard(ts, instrument="left", tool_length=0.06, l_att=[0.01], l_entry=[0.04])
    assert fit.coverage.n_samples == len(tr)


def test_fit_bad_input():
    tr = task(np.random.default_rng(3))
    with pytest.raises(GridError, match="empty"):
        fit_standard(tr, l_att=[], l_entry=[0.04])
    with pytest.raises(GridError, match="positive"):
        fit_standard(tr, l_att=[-0.01], l_entry=[0.04])
    with pytest.raises(GridError, match="implausibly large"):
        fit_standard(tr, l_att=[10.0], l_entry=[40.0])
    mm = Track(tr.times, tr.positions * 1000, tr.rotations, tr.forces)
    with pytest.raises(TaskFrameError, match="millimetres"):
        fit_standard(mm, l_att=[0.01], l_entry=[0.04])
    with pytest.raises(GridError, match="no point"):
        fit_standard(tr, l_att=[0.03], l_entry=[0.02])


def test_cli_standard(tmp_path):
    from typer.testing import CliRunner
    from cyclopt.cli import app

    tr = task(np.random.default_rng(4))
    path = tmp_path / "task.npz"
    TaskSpace({"left": tr}).save(path)
    out = tmp_path / "std.json"
    r = CliRunner().invoke(app, ["standard", str(path), "--instrument", "left", "--tool-length-mm", "60",
                                 "--l-att-mm", "10:20:10", "--l-entry-mm", "30,40", "--out", str(out), "--table"])
    assert r.exit_code == 0, r.output
    assert "grid searched" in r.output and out.exists()
    d = cyclopt.load_design(out)
    assert d.n_tendons == 6
    r = CliRunner().invoke(app, ["workspace", str(out), "--task", str(path), "--step-mm", "3"])
    assert r.exit_code == 0, r.output
    assert "coverage" in r.output
    r = CliRunner().invoke(app, ["standard", str(path), "--l-att-mm", "20:10:5"])
    assert r.exit_code == 2 and "inverted" in r.output
    r = CliRunner().invoke(app, ["standard", str(tmp_path / "missing.npz")])
    assert r.exit_code == 2 and "missing.npz" in r.output


def test_the_seed_standard_at_the_rim_and_the_printable_band():
    """printable=None is the seed's standard (front row at x = L_s); the default keeps both rows
    inside the printable band and refuses an L_entry that puts the back row outside it."""
    tr = task(np.random.default_rng(0))
    seed, _ = place_standard(tr, 0.01, 0.04, tool_length=0.06, printable=None)
    assert math.isclose(seed.feed_x[0], 0.10)
    lo, hi = DEFAULT_RULES.feed_band(0.10)
    with pytest.raises(DesignError, match="outside the printable band"):
        place_standard(tr, 0.01, hi - lo + 1e-3, tool_length=0.06)
    with pytest.raises(DesignError, match="x_front = 100.00 mm lies outside"):
        place_standard(tr, 0.01, 0.04, tool_length=0.06, x_front=0.10)
