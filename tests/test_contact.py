"""Impossible poses: the recorded instruments through each other (issue 22, item 2)."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.data.contact import impossible_poses, instrument_segments
from cyclopt.data.taskspace import TaskSpace, Track
from cyclopt.rotations import rot_z


def track(positions, rotations, times=None):
    P = np.atleast_2d(np.asarray(positions, float))
    R = np.asarray(rotations, float)
    R = np.tile(R, (len(P), 1, 1)) if R.ndim == 2 else R
    t = np.arange(len(P), dtype=float) if times is None else np.asarray(times, float)
    return Track(t, P, R, np.zeros((len(P), 3)))


def crossed(z_gap):
    """Tips 24 mm apart at x = 0.12 m, shafts crossing at x ≈ 0.110 m (15.7 mm back along each) ``z_gap`` apart in z."""
    a = track([[0.12, -0.012, z_gap]], rot_z(np.radians(-50.0)))
    b = track([[0.12, 0.012, 0.0]], rot_z(np.radians(50.0)))
    return {"left": a, "right": b}


def test_shafts_crossing_behind_the_tips_are_found():
    # The tips alone are far apart (24 mm): only the whole-instrument test sees the shafts meet.
    rep = impossible_poses(crossed(0.0))
    assert rep.n_impossible == 1 and rep.min_tip_distance_m == pytest.approx(0.024)
    assert rep.min_gap_m == pytest.approx(-2.8e-3, abs=1e-9)
    # 2.9 mm apart at the crossing: they pass; 2.7 mm: they touch (radii 1.4 mm).
    assert impossible_poses(crossed(2.9e-3)).n_impossible == 0
    assert impossible_poses(crossed(2.7e-3)).n_impossible == 1
    # A thinner instrument passes where the default one does not.
    assert impossible_poses(crossed(2.7e-3), instrument_radius=1.0e-3).n_impossible == 0


def test_behind_the_distal_plane_nothing_is_checked():
    # The crossing at x ≈ 0.110 m lies behind a distal plane at 0.115 m: inside the overtubes.
    assert impossible_poses(crossed(0.0), distal_plane_x=0.115).n_impossible == 0
    assert impossible_poses(crossed(0.0), max_length=0.005).n_impossible == 0
    tips, backs = instrument_segments([[0.09, 0.0, 0.0], [0.13, 0.0, 0.0]], np.tile(np.eye(3), (2, 1, 1)))
    assert np.allclose(backs, [[0.09, 0.0, 0.0], [0.10, 0.0, 0.0]])  # proximal tip: its sphere only


def test_synchronised_samples_are_the_common_instants():
    a = track([[0.12, 0.0, 0.0]] * 4, np.eye(3), times=[0.0, 1.0, 2.0, 3.0])
    b = track([[0.12, 0.001, 0.0], [0.12, 0.01, 0.0]], np.eye(3), times=[1.0, 2.5])
    rep = impossible_poses({"left": a, "right": b})
    assert rep.n_synchronised == 1 and rep.n_impossible == 1 and rep.times.tolist() == [1.0]
    one = impossible_poses({"left": a})
    assert (one.n_synchronised, one.n_impossible) == (0, 0) and one.to_dict()["share"] is None
    json.dumps(rep.to_dict())
    with pytest.raises(ValueError, match="instrument radius"):
        impossible_poses({"left": a, "right": b}, instrument_radius=-1.0)
    with pytest.raises(KeyError, match="no track for"):
        impossible_poses({"left": a}, hands=["left", "right"])


def test_ingest_reports_the_count(tmp_path):
    from cyclopt.cli import app

    r = CliRunner().invoke(app, ["synth", "mockup", "--out", str(tmp_path), "--seed", "2", "--duration", "10"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(app, ["ingest", "--motive", str(tmp_path / "take.csv"), "--ft", str(tmp_path / "ft.csv"),
                                 "--options", str(tmp_path / "ingest.json"), "--out", str(tmp_path / "t.npz")])
    assert r.exit_code == 0, r.output
    from cyclopt.data.taskspace import load_taskspace

    imp = load_taskspace(tmp_path / "t.npz").meta["ingest"]["impossible_poses"]
    line = next(x for x in r.output.splitlines() if x.startswith("impossible poses"))
    assert f"{imp['n_impossible']} of {imp['n_synchronised']} synchronised samples" in line
    assert imp["n_synchronised"] > 500
    # A task-space file is counted too (every recording).
    r = CliRunner().invoke(app, ["ingest", "--from-csv", str(tmp_path / "t.npz"), "--out", str(tmp_path / "u.npz")])
    assert r.exit_code == 0, r.output
    assert f"{imp['n_impossible']} of {imp['n_synchronised']} synchronised samples" in r.output


def test_synth_legacy_flag(tmp_path):
    from cyclopt.cli import app

    r = CliRunner().invoke(app, ["synth", "mockup", "--legacy", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "--legacy goes with the esd preset" in r.output
    r = CliRunner().invoke(app, ["synth", "esd", "--legacy", "--duration", "20", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert "esd-legacy (legacy generator" in r.output
    from cyclopt.data.taskspace import load_taskspace

    assert load_taskspace(tmp_path / "truth.npz").meta["preset"] == "esd-legacy"


def test_bimanual_unavoidable_uses_the_same_test():
    import cyclopt
    from cyclopt.bimanual.compat import compatibility

    d = cyclopt.standard_design()
    tr = crossed(0.0)
    # Two samples: the crossed shafts (tips 24 mm apart), then well apart.
    far = crossed(0.02)
    tracks = {h: Track(np.arange(2.0), np.vstack([tr[h].positions, far[h].positions]),
                       np.vstack([tr[h].rotations, far[h].rotations]), np.zeros((2, 3))) for h in tr}
    rep = compatibility({"left": d, "right": d}, TaskSpace(tracks), n_frames=0)
    c = rep["collisions"]
    assert c["unavoidable_samples"] == 1 and c["impossible_poses"]["n_impossible"] == 1
    assert c["impossible_poses"]["distal_plane_x_m"] == pytest.approx(d.scaffold.length)


def test_report_paragraph_states_a_nonzero_count():
    from cyclopt.report.html import _task_summary
    from cyclopt.report.schema import Results, collect_meta

    rep = impossible_poses(crossed(0.0)).to_dict()
    res = Results(meta=collect_meta(synthetic=True, task_summary={"samples": {"left": 1, "right": 1},
                                                                  "impossible_poses": rep}))
    text = _task_summary(res)
    assert '>1</b> of 1 synchronised samples (100.0 %)' in text and "No design can meet" in text
