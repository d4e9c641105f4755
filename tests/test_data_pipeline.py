"""Processing steps, the ingest pipeline against the synthetic ground truth, reduction, CLI."""

import hashlib

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.data.pipeline import IngestOptions, format_report, ingest
from cyclopt.data.processing import (estimate_time_offset, loads_at_tip, pivot_calibration, registration_from_view,
                                     resample_poses)
from cyclopt.data.reduce import coverage_error, reduce_taskspace
from cyclopt.data.synth import cohort_profiles, default_taskspace, esd_recording
from cyclopt.data.taskspace import load_taskspace
from cyclopt.rotations import quaternion_from_matrix, random_rotations, rot_z


@pytest.fixture(scope="module")
def mockup(tmp_path_factory):
    d = tmp_path_factory.mktemp("mock")
    rec = esd_recording(7, d, preset="mockup", duration=20.0)
    return rec, ingest(rec.motive, rec.ft, rec.options)


def _match(track, truth):
    i = np.searchsorted(truth.times, track.times - 1e-6)
    assert np.allclose(truth.times[i], track.times, atol=1e-6)
    return i


def test_round_trip_matches_truth_within_tracker_noise(mockup):
    rec, ts = mockup
    rig = rec.truth.meta["rig"]
    # Expected tip noise per axis: body position noise plus rotation noise × 0.2 m lever.
    sigma = np.hypot(rig["marker_noise"], rig["rotation_noise"] * rig["tip_length"] * np.sqrt(2 / 3))
    for k in ("left", "right"):
        tr, tt = ts[k], rec.truth[k]
        assert len(tr) > 0.95 * len(tt)
        i = _match(tr, tt)
        err = tr.positions - tt.positions[i]
        rms = np.sqrt(np.mean(err**2))
        assert rms < 2.0 * sigma, (k, rms, sigma)
        assert np.abs(err.mean(axis=0)).max() < 0.5e-3  # no systematic offset (pivot calibration, registration)
        ang = np.arccos(np.clip((np.trace(np.swapaxes(tr.rotations, 1, 2) @ tt.rotations[i], axis1=1, axis2=2) - 1) / 2, -1, 1))
        assert np.degrees(np.sqrt(np.mean(ang**2))) < 0.3
    f_err = ts["left"].forces - rec.truth["left"].forces[_match(ts["left"], rec.truth["left"])]
    assert np.sqrt(np.mean(np.sum(f_err**2, axis=1))) < 0.05  # N, vs loads of ~0.5 N
    assert np.abs(ts["left"].forces).max() > 0.3
    assert np.all(ts["right"].forces == 0)


def test_time_offset_estimated_from_tap(mockup):
    rec, ts = mockup
    est = ts.meta["ingest"]["load_cell"]["time_alignment"]
    assert est["method"].startswith("tap") and abs(est["offset_s"] - rec.time_offset) < 0.02  # < 2.4 camera frames


def test_counts_add_up_and_report(mockup):
    rec, ts = mockup
    for k, m in ts.meta["ingest"]["instruments"].items():
        assert m["kept"] == len(ts[k])
        assert m["kept"] + m["cut_long_gaps"] + m["outside_load_cell"] + m["trimmed"] == m["grid"]
        assert m["filled"] > 0 and m["occluded"] >= m["filled"]
    text = format_report(ts)
    assert "filled (short gaps)" in text and "time offset" in text


def test_same_seed_same_files(tmp_path):
    def digest(d):
        rec = esd_recording(3, d, preset="mockup", duration=8.0)
        return [hashlib.sha256(p.read_bytes()).hexdigest() for p in (rec.motive, rec.ft, rec.pivots["left"])]
    a, b = digest(tmp_path / "a"), digest(tmp_path / "b")
    assert a == b
    assert digest(tmp_path / "c") == a
    rec = esd_recording(4, tmp_path / "d", preset="mockup", duration=8.0)
    assert hashlib.sha256(rec.motive.read_bytes()).hexdigest() != a[0]


@pytest.mark.parametrize("preset", ["esd", "esd-legacy"])
def test_esd_geometry_and_loads(tmp_path, preset):
    rec = esd_recording(0, tmp_path, preset=preset, duration=60.0)
    from cyclopt.data.ati import read_ft
    log = read_ft(rec.ft)
    peak = log.forces[np.argmax(np.linalg.norm(log.forces, axis=1) * (log.times > rec.tap_time + 2 - rec.time_offset))]
    assert 1.0 < np.linalg.norm(peak) < 4.0 and peak[0] < 0 and peak[2] < 0  # like the seed's [-1.66, 0.09, -1.16] N
    if preset == "esd":
        return  # its geometry: tests/test_synth_esd.py
    # The legacy generator's geometry (issue 22 replaced it as the default).
    for k in ("left", "right"):
        p = rec.truth[k].positions
        assert 0.095 < p[:, 0].min() and p[:, 0].max() < 0.145
        assert np.abs(p[:, 1]).max() < 0.025 and np.abs(p[:, 2]).max() < 0.025
    # The grasper works on the left (y > 0); the knife cuts all around the lesion, parking on the right.
    assert np.median(rec.truth["left"].positions[:, 1]) > 0.004
    assert rec.truth["right"].positions[:, 1].min() < -0.01 < 0.01 < rec.truth["right"].positions[:, 1].max()
    ypr_span = np.ptp(np.degrees(np.arccos(np.clip(rec.truth["right"].rotations[:, 0, 0], -1, 1))))
    assert ypr_span > 10  # orientation changes of tens of degrees


def test_pivot_calibration_with_noise():
    rng = np.random.default_rng(1)
    R = random_rotations(rng, 300)
    o, c = np.array([0.01, -0.02, 0.2]), np.array([0.3, 1.0, 0.5])
    p = c - R @ o + rng.normal(0, 1e-4, (300, 3))
    cal = pivot_calibration(p, quaternion_from_matrix(R))
    assert np.allclose(cal.offset, o, atol=1e-4) and 0.5e-4 < cal.rms < 3e-4


def test_loads_at_tip_lever_and_rotation():
    f_s = np.array([[0.0, 0.0, 1.0]])
    r = np.array([0.1, 0.0, 0.0])  # tip 0.1 m along sensor x
    tau_s = np.cross(r, f_s)  # pure force at the tip seen at the sensor
    f_t, tau_t = loads_at_tip(f_s, tau_s, rot_z(np.pi / 2), r)
    assert np.allclose(f_t, [[0, 0, 1]]) and np.allclose(tau_t, 0)
    f_t, _ = loads_at_tip(f_s, tau_s, None, r, sign=-1)
    assert np.allclose(f_t, -f_s)


def test_registration_from_view_axis():
    reg = registration_from_view("-z", [1.0, 1.0, 1.0], [0.12, 0.0, 0.0], "+y")
    assert np.allclose(reg.points([1.0, 1.0, 1.0]), [0.12, 0, 0])
    assert np.allclose(reg.vectors([0, 0, -1.0]), [1, 0, 0]) and np.allclose(reg.vectors([0, 1.0, 0]), [0, 0, 1])
    assert np.isclose(np.linalg.det(reg.rotation), 1)


def test_resample_fills_short_and_cuts_long_gaps():
    t = np.arange(100) / 100.0
    keep = np.ones(100, bool)
    keep[10:13] = False   # 30 ms: filled
    keep[50:80] = False   # 300 ms: cut
    q = quaternion_from_matrix(rot_z(np.linspace(0, 1, 100)))
    P, Q, st = resample_poses(t[keep], np.column_stack([t, t, t])[keep], q[keep], t, max_gap=0.1)
    assert (st[10:13] == 1).all() and (st[50:80] == 2).all() and (st[keep] == 0).all()
    assert np.allclose(P[11], [0.11] * 3) and np.allclose(Q[11], q[11], atol=1e-12)  # slerp of a uniform spin
    assert np.isnan(P[60]).all()


def test_estimate_time_offset_synthetic_pulse():
    tt = np.arange(0, 6, 1 / 120)
    z = np.where(tt < 3.0, 0.08 * (3.0 - tt), 0.0)  # moving down at 80 mm/s, stops at 3 s
    p = np.column_stack([0 * tt, 0 * tt, z])
    tf = np.arange(0, 5, 1e-3)
    f = np.where(tf + 1.25 >= 3.0, 2.0, 0.0)[:, None] * [0, 0, 1]
    off, score = estimate_time_offset(tt, p, tf, f, window=(0, 6), max_lag=2)
    assert abs(off - 1.25) < 0.01 and score > 0.5


def test_reduce_and_coverage_error(mockup):
    _, ts = mockup
    red = reduce_taskspace(ts, voxel=0.003)
    for k in ts.tracks:
        assert 0 < len(red[k]) < len(ts[k])
        # extremes kept
        assert red[k].positions[:, 0].max() == ts[k].positions[:, 0].max()
        assert np.linalg.norm(red[k].forces, axis=1).max() == np.linalg.norm(ts[k].forces, axis=1).max()
    pred = lambda p, R, f, t: (p[:, 0] < np.median(ts["left"].positions[:, 0])) & (np.linalg.norm(f, axis=1) < 0.6)  # noqa: E731
    cmp = coverage_error(ts, red, pred, voxel=0.003)
    assert 0 <= cmp["left"].full <= 1 and cmp["left"].n_reduced == len(red["left"])
    assert abs(cmp["left"].error) < 0.25 and cmp["left"].mismatch < 0.2
    assert red.meta["reduction"]["counts"]["left"]["before"] == len(ts["left"])


def test_view_axis_registration_in_pipeline(mockup):
    rec, ts = mockup
    d = rec.options.model_dump()
    d["registration"] = {"view_axis": "-z", "up_axis": "+y", "centroid": [0.12, 0.0, 0.0]}
    ts2 = ingest(rec.motive, rec.ft, IngestOptions.model_validate(d))
    allp = np.concatenate([ts2[k].positions for k in ts2.tracks])
    assert np.allclose(allp.mean(axis=0), [0.12, 0, 0], atol=1e-9)
    # same rotation as the rig's: the tracks differ from the given registration by a translation only
    delta = ts2["left"].positions - ts["left"].positions
    assert np.ptp(delta, axis=0).max() < 1e-9


def test_missing_rigid_body_lists_present(mockup):
    rec, _ = mockup
    d = rec.options.model_dump()
    d["instruments"]["left"]["rigid_body"] = "Grasper"
    with pytest.raises(ValueError, match="no rigid body named 'Grasper'; the file has: 'LeftGrasper', 'RightKnife'"):
        ingest(rec.motive, rec.ft, IngestOptions.model_validate(d))


def test_cli_synth_and_ingest(tmp_path):
    from cyclopt.cli import app

    r = CliRunner().invoke(app, ["synth", "mockup", "--out", str(tmp_path), "--seed", "2", "--duration", "10"])
    assert r.exit_code == 0, r.output
    out = tmp_path / "task.npz"
    r = CliRunner().invoke(app, ["ingest", "--motive", str(tmp_path / "take.csv"), "--ft", str(tmp_path / "ft.csv"),
                                 "--options", str(tmp_path / "ingest.json"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "kept" in r.output and "time offset" in r.output
    ts = load_taskspace(out)
    assert ts.instruments == ["left", "right"] and ts.meta["frame"] == "S"
    r = CliRunner().invoke(app, ["ingest", "--motive", str(tmp_path / "take.csv"), "--rigid-body-left", "Nope",
                                 "--out", str(tmp_path / "x.npz")])
    assert r.exit_code == 2 and "no rigid body named 'Nope'" in r.output


def test_default_taskspace_and_cohort():
    ts = default_taskspace(0, preset="mockup", duration=10.0)
    assert ts.meta["synthetic"]["seed"] == 0 and len(ts["left"]) > 500
    a, b = cohort_profiles(5, 3), cohort_profiles(5, 3)
    assert a == b and len({p.lesion_center for p in a}) == 3


@pytest.mark.slow
def test_full_esd_default_round_trip(tmp_path):
    rec = esd_recording(0, tmp_path, preset="esd")
    ts = ingest(rec.motive, rec.ft, rec.options)
    i = _match(ts["left"], rec.truth["left"])
    assert np.sqrt(np.mean((ts["left"].positions - rec.truth["left"].positions[i]) ** 2)) < 0.5e-3
    f_err = ts["left"].forces - rec.truth["left"].forces[i]
    assert np.sqrt(np.mean(np.sum(f_err**2, axis=1))) < 0.05
    assert abs(ts.meta["ingest"]["load_cell"]["time_alignment"]["offset_s"] - rec.time_offset) < 0.02
    assert ts.meta["ingest"]["instruments"]["right"]["cut_long_gaps"] >= 50  # the 0.5 s occlusion
