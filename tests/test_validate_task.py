"""Issue 29 item 1, issue 22 item 6, issue 28 item 5: every task-space validated in one place, and a task
no scaffold of the study can hold refused when the study is loaded, before any computation.

Each bad input ends in a named error (exit 2 from the CLI) naming the file, the instrument and the
first bad sample, or what is wrong with the task and the command that fixes it; no traceback, and
no ``run.json`` in the output folder. The task-spaces are small synthetic tracks built here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import cyclopt
from cyclopt.cli import app
from cyclopt.data import TaskSpaceError, check_taskspace
from cyclopt.data.errors import DataFormatError
from cyclopt.data.jigsaws import read_jigsaws
from cyclopt.data.taskspace import TaskSpace, Track, load_taskspace, read_taskspace, write_taskspace_csv
from cyclopt.rotations import matrix_from_yaw_pitch_roll

runner = CliRunner()


def _track(n=20, centre=(0.12, 0.0, 0.0), seed=0):
    """A small task in S: tips within ±3 mm of ``centre`` (m), tool along +x within a few degrees."""
    rng = np.random.default_rng(seed)
    P = np.asarray(centre) + rng.uniform(-0.003, 0.003, (n, 3))
    R = matrix_from_yaw_pitch_roll(rng.uniform(-0.05, 0.05, (n, 3)))
    return Track(np.arange(n) * 0.01, P, R, rng.normal(0, 0.1, (n, 3)))


def _with_rotation(track, i, R):
    Rs = np.array(track.rotations)
    Rs[i] = R
    return Track(track.times, track.positions, Rs, track.forces, track.torques)


def _save(tmp_path, name, tracks, meta=None):
    p = tmp_path / name
    TaskSpace(tracks, meta or {}).save(p)
    return p


# ---------------------------------------------------------------- check_taskspace
def test_reflected_rotation_in_npz_is_refused_naming_file_instrument_sample(tmp_path):
    tr = _with_rotation(_track(), 7, np.diag([1.0, 1.0, -1.0]))
    p = _save(tmp_path, "reflected.npz", {"left": tr})
    with pytest.raises(TaskSpaceError) as e:
        load_taskspace(p)
    msg = str(e.value)
    assert str(p) in msg and "'left'" in msg and "sample 7" in msg and "reflection" in msg
    assert e.value.instrument == "left" and e.value.sample == 7
    assert isinstance(e.value, DataFormatError)


@pytest.mark.parametrize("mode", ["repair", "refuse"])
def test_rotation_scaled_by_two_is_refused_in_both_modes(tmp_path, mode):
    tr = _track()
    tr = _with_rotation(tr, 3, 2.0 * tr.rotations[3])
    p = _save(tmp_path, "scaled.npz", {"right": tr})
    with pytest.raises(TaskSpaceError, match=r"instrument 'right', sample 3 .*not orthonormal"):
        read_taskspace(p, rotations=mode)


def test_small_rotation_drift_is_repaired_with_a_count_or_refused_on_request(tmp_path):
    tr = _track()
    drift = np.array(tr.rotations)
    drift[[2, 5]] *= 1.0 + 1e-4  # off by ~2e-4: more than the tolerance, well within the repair limit
    tr = Track(tr.times, tr.positions, drift, tr.forces)
    p = _save(tmp_path, "drift.npz", {"left": tr})
    ts = load_taskspace(p)
    assert ts.meta["validation"]["rotations_repaired"] == {"left": 2}
    R = ts["left"].rotations
    assert np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max() < 1e-12
    assert np.allclose(np.linalg.det(R), 1.0)
    with pytest.raises(TaskSpaceError, match="sample 2 .*rotations='refuse'"):
        load_taskspace(p, rotations="refuse")
    clean = _save(tmp_path, "clean.npz", {"left": _track()})
    assert "validation" not in load_taskspace(clean).meta  # nothing to repair: nothing recorded


def test_empty_track_and_no_track_are_refused_naming_the_instrument(tmp_path):
    e0 = Track(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)))
    p = _save(tmp_path, "empty.npz", {"left": _track(), "right": e0})
    with pytest.raises(TaskSpaceError, match=r"empty\.npz: instrument 'right' has no samples"):
        load_taskspace(p)
    with pytest.raises(TaskSpaceError, match="no instruments"):
        check_taskspace(TaskSpace({}), source="x.npz")
    with pytest.raises(TaskSpaceError, match="no track for instrument 'left'"):
        check_taskspace(TaskSpace({"right": _track()}), source="x.npz", instruments=["left"])


@pytest.mark.parametrize("field,value,what", [("positions", np.nan, "positions not finite"),
                                              ("positions", 1e308, "positions reach 1e\\+308 m"),
                                              ("forces", np.inf, "forces not finite"),
                                              ("forces", 5e4, "forces reach 50000 N")])
def test_non_finite_and_implausible_values_are_refused_at_the_sample(field, value, what):
    tr = _track()
    a = np.array(getattr(tr, field))
    a[4, 1] = value
    kw = {f: getattr(tr, f) for f in ("times", "positions", "rotations", "forces", "torques")}
    kw[field] = a
    with pytest.raises(TaskSpaceError, match=f"t.npz: instrument 'left', sample 4.*{what}"):
        check_taskspace(TaskSpace({"left": Track(**kw)}), source="t.npz")


def test_every_reader_validates(tmp_path):
    """The CSV, the JIGSAWS and the Motive pipeline go through the same check (the npz above)."""
    tr = _track()
    write_taskspace_csv(TaskSpace({"left": tr}), tmp_path / "t.csv")
    assert len(read_taskspace(tmp_path / "t.csv")["left"]) == len(tr)  # a clean CSV passes
    # JIGSAWS: a position of 1e308 m was accepted (issue 29); now refused at its line by the reader's own
    # plausibility limit (the Motive reader's), before the task-space check would refuse it at its sample.
    row = ["0"] * 38 + (["0.01", "0.02", "0.03"] + "1 0 0 0 1 0 0 0 1".split() + ["0"] * 7) * 2
    rows = [list(row) for _ in range(4)]
    rows[2][38] = "1e308"
    p = tmp_path / "Suturing_B001.txt"
    p.write_text("".join(" ".join(r) + "\n" for r in rows))
    with pytest.raises(DataFormatError, match=r"Suturing_B001\.txt, line 3: psm1 column 39: position 1e\+308 m"):
        read_jigsaws(p)


# ---------------------------------------------------------------- place, evaluate
def test_cli_evaluate_refuses_a_reflected_rotation(tmp_path):
    """Issue 29: one reflected rotation in a task .npz gave exit 0 and a made-up verdict."""
    d = cyclopt.standard_design()
    p, R = cyclopt.home_pose(d)
    rng = np.random.default_rng(0)
    P = p + rng.uniform(-0.003, 0.003, (15, 3))
    Rs = R @ matrix_from_yaw_pitch_roll(rng.uniform(-0.05, 0.05, (15, 3)))
    Rs[7] = Rs[7] @ np.diag([1.0, 1.0, -1.0])
    task = _save(tmp_path, "t.npz", {"left": Track(np.arange(15) * 0.01, P, Rs, np.zeros((15, 3)))})
    cyclopt.save_design(d, tmp_path / "d.json")
    r = runner.invoke(app, ["evaluate", str(tmp_path / "d.json"), str(task), "--method", "numpy", "--step-mm", "6"])
    assert r.exit_code == 2, r.output
    assert "t.npz" in r.output and "'left'" in r.output and "sample 7" in r.output and "reflection" in r.output
    assert "Traceback" not in r.output


@pytest.mark.parametrize("verb", ["place", "evaluate"])
def test_cli_place_and_evaluate_name_the_file_and_instrument_of_an_empty_task(tmp_path, verb):
    e0 = Track(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)))
    task = _save(tmp_path, "empty.npz", {"left": e0})
    cyclopt.save_design(cyclopt.standard_design(), tmp_path / "d.json")
    args = (["place", str(task), "--out", str(tmp_path / "p.npz"), "--no-coverage"] if verb == "place"
            else ["evaluate", str(tmp_path / "d.json"), str(task)])
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    assert "empty.npz" in r.output and "instrument 'left' has no samples" in r.output
    assert not (tmp_path / "p.npz").exists()


# ---------------------------------------------------------------- studies refused at load
def _study_toml(tmp_path, task: Path, *, extra="") -> Path:
    cfg = tmp_path / "study.toml"
    cfg.write_text(f"""baseline = false
export_parts = false
[task]
source = "file"
path = "{task}"
{extra}
[[cases]]
name = "single curvature, 70 mm"
curvature = "single"
bowel_diameter_mm = 70.0
[instruments.left]
loads = "zero"
[optimiser]
max_evals = 10
workers = 1
[bimanual]
enabled = false
""")
    return cfg


def _refused(r, out: Path, *needles):
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)
    for n in needles:
        assert n in r.output, (n, r.output)
    assert not (out / "run.json").exists()
    assert not out.exists()  # refused before the lock: nothing written at all


def _shifted(tr, shift=(0.0, 0.0, 0.0), scale=1.0):
    return Track(tr.times, tr.positions * scale + np.asarray(shift), tr.rotations, tr.forces, tr.torques)


@pytest.mark.parametrize("case,needles", [
    ("1 m away", ["is it placed in the scaffold frame S", "cyclopt place"]),
    ("millimetres", ["millimetres given as metres", "0.12"]),
    ("millimetres, small", ["were they given in millimetres", "convert the task-space to SI"]),
    ("out of reach", ["no scaffold of the study can hold this task", "beyond the longest tool", "cyclopt place"]),
    ("recording frame", ["recording's frame", "cyclopt place"]),
    ("behind", ["behind the scaffold", "cyclopt place"]),
])
def test_optimise_refuses_a_task_no_scaffold_can_hold(tmp_path, case, needles):
    tr = _track()
    meta = None
    if case == "1 m away":
        tr = _shifted(tr, (0.0, 0.7, 0.7))  # 0.99 m from the axis: inside 1 m, out of every reach
    elif case == "millimetres":
        tr = _shifted(tr, scale=1000.0)  # 120 m: beyond any room, refused by the reader
    elif case == "millimetres, small":
        tr = _shifted(_track(centre=(0.012, 0.0, 0.0)), scale=1000.0)  # 12 m: plausible for a room, not here
    elif case == "out of reach":
        tr = _shifted(tr, (0.0, 0.0, 0.2))
    elif case == "behind":
        tr = _shifted(tr, (-0.3, 0.0, 0.0))
    else:  # as `ingest --jigsaws` without --place writes it
        meta = {"frame": "recording (JIGSAWS camera/robot frame, not S): place it in the scaffold before use"}
    task = _save(tmp_path, "task.npz", {"left": tr}, meta)
    out = tmp_path / "out"
    r = runner.invoke(app, ["optimise", str(_study_toml(tmp_path, task)), "--preset", "quick", "--out", str(out)])
    _refused(r, out, str(task), *needles)


def test_run_refuses_a_damaged_task_file_before_any_output(tmp_path):
    task = _save(tmp_path, "task.npz", {"left": _track()})
    raw = task.read_bytes()
    task.write_bytes(raw[: len(raw) // 2])
    out = tmp_path / "out"
    r = runner.invoke(app, ["run", "--quick", "--config", str(_study_toml(tmp_path, task)), "--out", str(out)])
    _refused(r, out, "task.npz")


def test_run_refuses_a_task_with_an_empty_track(tmp_path):
    e0 = Track(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)))
    task = _save(tmp_path, "task.npz", {"left": e0})
    out = tmp_path / "out"
    r = runner.invoke(app, ["run", "--quick", "--config", str(_study_toml(tmp_path, task)), "--out", str(out)])
    _refused(r, out, "task.npz", "instrument 'left' has no samples")


def test_place_option_makes_a_far_task_usable(tmp_path):
    """The fix the message names works: the same far task with place = 'each' passes the load check."""
    from cyclopt.study.build import load_study_task
    from cyclopt.study.config import load_config, load_preset

    task = _save(tmp_path, "task.npz", {"left": _shifted(_track(), (0.0, 0.7, 0.7))})
    cfg = load_config(_study_toml(tmp_path, task, extra='place = "each"'), base=load_preset("quick"))
    ts = load_study_task(cfg, cfg.task)
    assert np.linalg.norm(ts["left"].centroid[1:]) < 1e-9


def _jigsaws(path: Path, bad: str | None = None) -> Path:
    rng = np.random.default_rng(1)
    lines = []
    for _frame in range(40):
        blocks = []
        for _ in range(4):
            p = 0.05 + rng.uniform(-0.003, 0.003, 3)
            blocks += [f"{v:.6f}" for v in p] + "1 0 0 0 1 0 0 0 1".split() + ["0"] * 7
        lines.append(blocks)
    if bad is not None:
        lines[12][39] = bad
    path.write_text("".join(" ".join(r) + "\n" for r in lines))
    return path


def _cohort_toml(tmp_path, recs: list[Path]) -> Path:
    body = "".join(f'[[recordings]]\nsource = "jigsaws"\npath = "{p}"\nplace = "each"\n' for p in recs)
    cfg = tmp_path / "cohort.toml"
    cfg.write_text(body + """[instruments.left]
loads = "zero"
[optimiser]
max_evals = 10
workers = 1
""")
    return cfg


def test_study_refuses_a_nan_in_a_jigsaws_recording_at_load(tmp_path):
    """Issue 28: a NaN in a JIGSAWS file named in a study TOML ended in a traceback from build.py, exit 1."""
    good = _jigsaws(tmp_path / "Suturing_B001.txt")
    bad = _jigsaws(tmp_path / "Suturing_B002.txt", bad="nan")
    out = tmp_path / "out"
    r = runner.invoke(app, ["study", str(_cohort_toml(tmp_path, [good, bad])), "--quick", "--out", str(out)])
    _refused(r, out, "Suturing_B002.txt, line 13", "not finite")


def test_study_refuses_a_damaged_npz_recording_at_load(tmp_path):
    good = _jigsaws(tmp_path / "Suturing_B001.txt")
    task = _save(tmp_path, "task.npz", {"left": _track()})
    task.write_bytes(task.read_bytes()[:100])
    cfg = tmp_path / "cohort.toml"
    cfg.write_text(f'[[recordings]]\nsource = "jigsaws"\npath = "{good}"\nplace = "each"\n'
                   f'[[recordings]]\nsource = "file"\npath = "{task}"\n'
                   '[instruments.left]\nloads = "zero"\n[optimiser]\nmax_evals = 10\nworkers = 1\n')
    out = tmp_path / "out"
    r = runner.invoke(app, ["study", str(cfg), "--quick", "--out", str(out)])
    _refused(r, out, "task.npz")


def test_reference_format_reader_validates(tmp_path, monkeypatch):
    """The reference TP_TYPE reader ends with the same check (its own cell limits come first)."""
    from cyclopt.data import reference_taskspace as ref

    p = ref.write_reference_taskspace(tmp_path / "task.txt", TaskSpace({"left": _track(n=5)}), 1, 0.1, lossy=True)
    seen = []

    def spy(ts, **kw):
        seen.append(kw["source"])
        return check_taskspace(ts, **kw)

    monkeypatch.setattr(ref, "check_taskspace", spy)
    assert len(ref.read_reference_taskspace(p, 0.1)["left"]) == 5
    assert seen == [p]


@pytest.mark.parametrize("verb", ["evaluate", "standard"])
def test_single_task_verbs_refuse_a_task_left_in_its_recording_frame(tmp_path, verb):
    """`ingest --jigsaws` without --place writes meta.frame = 'recording ...': the verbs that read one
    task file say so, with the `cyclopt place` command, instead of computing on it."""
    meta = {"frame": "recording (JIGSAWS camera/robot frame, not S): place it in the scaffold before use"}
    task = _save(tmp_path, "suturing.npz", {"left": _track()}, meta)
    cyclopt.save_design(cyclopt.standard_design(), tmp_path / "d.json")
    args = ["evaluate", str(tmp_path / "d.json"), str(task)] if verb == "evaluate" else ["standard", str(task)]
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    assert "suturing.npz" in r.output and "recording's frame" in r.output and "cyclopt place" in r.output
