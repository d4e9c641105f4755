"""The one study layer (issue 13) and strict configuration / exact resume (issue 16):
every entry point builds its problems in cyclopt.study.build; configurations are
validated whole before any computation; --resume resumes what was run."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cyclopt.cli import app
from cyclopt.data.taskspace import TaskSpace
from cyclopt.study.build import build_problem, design_space, objective_options
from cyclopt.study.config import ConfigError, config_from_dict, load_config, load_preset
from cyclopt.study.outdir import LOCK_NAME, OutDirError, run_lock
from studyfiles import TASK, home_track, study_toml, write_task

runner = CliRunner()

def tiny(path: str) -> str:
    """The tiny study TOML (one case, 120 evaluations, no baseline) on the task file ``path``."""
    return study_toml(name="suturing", task=dict(TASK, path=path))


@pytest.fixture()
def project(tmp_path):
    """A TOML next to its task-space CSV (relative path), and another working directory."""
    data = tmp_path / "study"
    write_task(data, "suture.csv")
    (data / "study.toml").write_text(tiny("suture.csv"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    return data / "study.toml", elsewhere


# ------------------------------------------------------------------ configuration
def test_paths_are_relative_to_the_toml_and_checked_before_anything_runs(project, tmp_path):
    toml, elsewhere = project
    cfg = load_config(toml, base=load_preset("quick"))
    assert Path(cfg.task.path) == (toml.parent / "suture.csv").resolve()
    assert cfg.task.label == "suture.csv" and not cfg.task.synthetic
    missing = tmp_path / "missing.toml"
    missing.write_text(tiny("nope.csv"))
    with pytest.raises(ConfigError, match=r"path: file not found: .*nope\.csv"):
        load_config(missing, base=load_preset("quick"))
    # The CLI refuses before it makes out/.
    out = elsewhere / "out"
    r = runner.invoke(app, ["optimise", str(missing), "--preset", "quick", "--out", str(out)])
    assert r.exit_code == 2 and "nope.csv" in r.output and "Traceback" not in r.output
    assert not out.exists()


@pytest.mark.parametrize("patch, key", [
    ({"tension_max_N": "60"}, "tension_max_N"),
    ({"tension_max_N": float("inf")}, "tension_max_N"),
    ({"optimiser": {"max_evals": True}}, "optimiser.max_evals"),
    ({"optimiser": {"hybrid": {"swarm_size": 1}}}, "optimiser.hybrid.swarm_size"),
    ({"optimiser": {"hybrid": {"swarm_size": "12"}}}, "optimiser.hybrid.swarm_size"),
    ({"optimiser": {"cma_es": {"restarts": 51}}}, "optimiser.cma_es.restarts"),
    ({"instruments": {"left": {"weight_N": float("inf")}}}, "instruments.left.weight_N"),
    ({"cases": []}, "cases"),
    ({"instruments": {}}, "instruments"),
    ({"cases": [{"name": "x", "curvature": "single", "bowel_diameter_mm": "70"}]}, "cases.0.bowel_diameter_mm"),
    ({"task": {"source": "file", "path": "a.txt"}}, "task"),
])
def test_strict_types_and_bounds_name_the_key(patch, key):
    from cyclopt.study.config import merge_config

    data = merge_config(load_preset("quick").model_dump(), patch)
    if "instruments" in patch:
        data["instruments"] = patch["instruments"]
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        config_from_dict(data, "test.toml")


def test_a_binary_or_non_utf8_toml_is_a_named_error(tmp_path):
    bad = tmp_path / "binary.toml"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(ConfigError, match="binary.toml.*UTF-8"):
        load_config(bad)
    r = runner.invoke(app, ["run", "--config", str(bad), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "binary.toml" in r.output and "Traceback" not in r.output


def test_cohort_cases_are_free_and_method_is_validated():
    from cyclopt.study.cohort import load_study_preset, study_config_from_dict

    base = load_study_preset("study-quick").model_dump()
    base["cases"] = [{"name": "my case", "curvature": "straight", "bowel_diameter_mm": 65.0}]
    assert study_config_from_dict(base).cases[0].name == "my case"
    base["optimiser"]["method"] = "nelder-mead"
    with pytest.raises(ConfigError, match="optimiser.method"):
        study_config_from_dict(base)


# ----------------------------------------------------------------- one way through
def test_default_esd_problem_is_the_case_study_problem():
    from cyclopt.study.esd import default_esd_problem
    from cyclopt.study.build import load_recording, reduce_for_optimisation

    cfg = load_preset("full")
    case = cfg.cases[1]  # double curvature, 70 mm
    p = default_esd_problem("right", "double")
    ts = reduce_for_optimisation(load_recording(cfg.task), cfg.task.max_samples)
    q = build_problem(cfg, "right", case, ts["right"])
    assert p.options == q.options == objective_options(cfg, cfg.instruments["right"])
    assert p.space.model_dump() == q.space.model_dump() == design_space(cfg, case).model_dump()
    assert np.array_equal(p.track.positions, q.track.positions)
    assert p.options.dexterous_yaw == pytest.approx(np.radians(5.0)) and p.options.origin == "coverage"


def test_verbs_share_the_study_workspace_defaults():
    import typer

    from cyclopt.study.config import WorkspaceConfig

    ws = WorkspaceConfig()
    commands = typer.main.get_command(app).commands
    defaults = {verb: {p.name: p.default for p in commands[verb].params} for verb in ("standard", "workspace")}
    assert defaults["standard"]["dexterous_deg"] == ws.yaw_deg == 5.0
    assert defaults["workspace"]["yaw_deg"] == ws.yaw_deg and defaults["workspace"]["pitch_deg"] == ws.pitch_deg
    for verb in defaults:
        assert defaults[verb]["step_mm"] == ws.step_mm
        assert defaults[verb]["angle_step_deg"] == ws.orientation_step_deg


# ------------------------------------------------------------------ end to end
def test_optimise_a_task_csv_with_a_straight_case_from_another_directory(project):
    toml, elsewhere = project
    out = elsewhere / "out"
    cwd = os.getcwd()
    os.chdir(elsewhere)
    try:
        r = runner.invoke(app, ["optimise", str(toml), "--preset", "quick", "--out", "out"])
    finally:
        os.chdir(cwd)
    assert r.exit_code == 0, r.output
    res = json.loads((out / "results.json").read_text())
    assert res["cases"][0]["case"] == "straight, 70 mm"
    assert res["meta"]["synthetic"] is False and res["meta"]["task_files"] == ["suture.csv"]
    assert "suture.csv" in res["meta"]["title"] and "synthetic" not in res["meta"]["title"]
    assert "[task-space: suture.csv]" in r.output and "synthetic ESD" not in r.output
    html = (out / "report.html").read_text()
    assert "suture.csv" in html
    assert res["cases"][0]["optimised"]["design"]["tool"].get("bend_at") is None  # a straight tool


def test_study_on_three_recordings_given_as_files(tmp_path):
    data = tmp_path / "data"
    for k in range(3):
        write_task(data, f"rec{k + 1}.csv", seed=k, shift=(0.0, 0.002 * k, 0.0))
    (data / "study.toml").write_text("""
name = "three"
[[recordings]]
source = "file"
path = "rec1.csv"
[[recordings]]
source = "file"
path = "rec2.csv"
[[recordings]]
source = "file"
path = "rec3.csv"
[cohort]
aggregations = ["pooled"]
max_samples = 30
[[cases]]
name = "straight, 70 mm"
curvature = "straight"
bowel_diameter_mm = 70.0
[instruments.left]
loads = "zero"
[workspace]
step_mm = 6.0
[standard]
l_att_mm = [20.0, 40.0]
l_entry_mm = [40.0, 60.0]
[optimiser]
max_evals = 60
workers = 1
[optimiser.hybrid]
swarm_size = 12
""")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        r = runner.invoke(app, ["study", str(data / "study.toml"), "--quick", "--out", "out"])
    finally:
        os.chdir(cwd)
    assert r.exit_code == 0, r.output
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    assert [x["name"] for x in res["study"]["recordings"]] == ["rec1.csv", "rec2.csv", "rec3.csv"]
    assert res["meta"]["synthetic"] is False and res["meta"]["task_files"] == ["rec1.csv", "rec2.csv", "rec3.csv"]
    held = [e for e in res["study"]["entries"] if e["method"] == "pooled"][0]["heldout_coverage_pct"]
    assert len(held) == 3
    html = (tmp_path / "out" / "report.html").read_text()
    assert all(f"rec{k}.csv" in html for k in (1, 2, 3))
    assert "synthetic cohort" not in r.output


# ----------------------------------------------------------------------- resume
def test_resume_reads_the_run_and_refuses_contradicting_flags(project):
    toml, elsewhere = project
    out = elsewhere / "out"
    r = runner.invoke(app, ["optimise", str(toml), "--preset", "quick", "--out", str(out), "--no-report"])
    assert r.exit_code == 0, r.output
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["finished"] is True and manifest["preset"] == "quick"
    assert manifest["resume"] == f"cyclopt optimise {toml} --preset quick --resume --out {out}"
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    # A finished run resumed changes nothing, with or without the flags it was started with.
    for extra in ([], ["--preset", "quick"]):
        r = runner.invoke(app, ["optimise", str(toml), *extra, "--resume", "--out", str(out), "--no-report"])
        assert r.exit_code == 0 and "finished earlier" in r.output, r.output
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    # A flag that contradicts the run is refused, naming what differs and the exact command.
    r = runner.invoke(app, ["optimise", str(toml), "--preset", "full", "--resume", "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert "optimiser.max_evals" not in r.output or "--resume" in r.output
    assert "baseline_max_evals" in r.output or "task.max_samples" in r.output or "workspace" in r.output
    assert manifest["resume"] in r.output.replace("\n", " ") or "--preset quick" in r.output
    # Another verb's folder.
    r = runner.invoke(app, ["run", "--resume", "--out", str(out)])
    assert r.exit_code == 2 and "optimise" in r.output


def test_run_hint_keeps_quick_and_dask():
    from cyclopt.commands._resume import resume_hint

    assert resume_hint("run", Path("o"), preset="quick", config=None, dask="local:2", default_preset="full") \
        == "cyclopt run --quick --resume --out o --dask local:2"
    assert resume_hint("study", Path("o"), preset="study", config=None, dask=None, default_preset="study") \
        == "cyclopt study --resume --out o"


# -------------------------------------------------------------------------- lock
def test_one_live_run_per_folder_and_a_stale_lock_is_taken_over(tmp_path, capsys):
    out = tmp_path / "out"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        out.mkdir()
        (out / LOCK_NAME).write_text(json.dumps({"pid": sleeper.pid, "host": socket.gethostname(),
                                                 "command": "cyclopt run --out out"}))
        with pytest.raises(OutDirError, match=rf"in use by a live run \(PID {sleeper.pid}: cyclopt run --out out\)"):
            with run_lock(out):
                pass
        cfg = load_preset("quick")
        from cyclopt.study.casestudy import run_study

        with pytest.raises(OutDirError, match="live run"):
            run_study(cfg, out, echo=lambda s: None)
    finally:
        sleeper.kill()
        sleeper.wait()
    with run_lock(out) as path:  # the holder is gone: taken over
        assert json.loads(path.read_text())["pid"] == os.getpid()
    assert "taking over" in capsys.readouterr().err
    assert not (out / LOCK_NAME).exists()


# ---------------------------------------------------------------- process hygiene
def _children(pid: int) -> list[int]:
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    kids.append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return kids


def _gone(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state == "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
def test_sigterm_is_handled_like_ctrl_c_with_the_exact_resume_hint_and_no_orphans(project):
    import signal
    import time

    toml, elsewhere = project
    text = toml.read_text().replace("max_evals = 120", "max_evals = 3000").replace("workers = 1", "workers = 2")
    toml.write_text(text)
    out = elsewhere / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "cyclopt.cli", "optimise", str(toml), "--preset", "quick",
                             "--out", str(out), "--no-report"], cwd=elsewhere, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ckpt = out / "checkpoints" / "left-straight-70-mm.ckpt"
    deadline = time.time() + 180
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert ckpt.exists(), proc.communicate()[0]
    workers = _children(proc.pid)
    assert workers, "the run should evaluate on worker processes"
    proc.send_signal(signal.SIGTERM)
    output, _ = proc.communicate(timeout=120)
    assert proc.returncode == 143, output
    assert f"cyclopt optimise {toml} --preset quick --resume --out {out}" in output.replace("\n", "")
    assert "Traceback" not in output
    deadline = time.time() + 20
    while not all(_gone(w) for w in workers) and time.time() < deadline:
        time.sleep(0.1)
    assert all(_gone(w) for w in workers), f"orphaned workers {workers}"
    assert not (out / LOCK_NAME).exists()


def test_a_jigsaws_recording_is_a_task_source_and_must_be_placed(tmp_path):
    from cyclopt.study.build import load_recording
    from cyclopt.study.config import RecordingConfig

    rng = np.random.default_rng(4)
    a = rng.normal(size=(30, 76)) * 0.1
    for c in (39, 58):  # PSM1, PSM2 (1-based): tip position (m), rotation row-major
        a[:, c - 1:c + 2] = np.array([0.01, -0.03, 0.12]) + 0.005 * rng.normal(size=(30, 3))
        a[:, c + 2:c + 11] = np.eye(3).ravel()
    path = tmp_path / "Suturing_B001.txt"
    np.savetxt(path, a, fmt="%.8f", delimiter="    ")
    with pytest.raises(Exception, match="place"):
        RecordingConfig(source="jigsaws", path=str(path))
    with pytest.raises(Exception, match="takes no place"):
        RecordingConfig(source="recording", motive=str(path), place="each")
    rc = RecordingConfig(source="jigsaws", path=str(path), place="each", subsample=2)
    ts = load_recording(rc)
    assert set(ts.tracks) == {"left", "right"} and len(ts["left"]) == 15
    assert ts.meta["provenance"] == {"source": "jigsaws", "label": "Suturing_B001.txt", "synthetic": False,
                                     "files": [str(path)]}
    for t in ts.tracks.values():
        assert np.allclose(t.positions.mean(axis=0), [0.12, 0.0, 0.0], atol=1e-9)
        assert np.all(t.forces == 0)


def test_run_exports_each_optimised_part_and_the_report_links_it(project):
    toml, elsewhere = project
    out = elsewhere / "out"
    r = runner.invoke(app, ["optimise", str(toml), "--preset", "quick", "--out", str(out)])
    assert r.exit_code == 0, r.output
    from cyclopt.report.schema import read_results_json

    res = read_results_json(out / "results.json")  # the preview mesh is in results.npz
    part = res["cases"][0]["optimised"]["export"]
    for kind in ("stl", "3mf", "sheet_html", "picture"):
        assert (out / part["files"][kind]).is_file(), kind
    assert part["files"]["3mf"].startswith("export/left-straight-70-mm/")
    assert len(part["preview_faces"]) > 100 and part["volume_mm3"] > 0
    html = (out / "report.html").read_text()
    assert f'href="{part["files"]["sheet_html"]}"' in html and "printable part" in html


def test_cohort_study_runs_the_method_the_configuration_names(tmp_path):
    """`[optimiser] method = "cma-es"` in cyclopt study runs CMA-ES (it silently ran the hybrid before)."""
    data = tmp_path / "data"
    for k in range(2):
        write_task(data, f"rec{k + 1}.csv", seed=k)
    (data / "s.toml").write_text("""
[[recordings]]
source = "file"
path = "rec1.csv"
[[recordings]]
source = "file"
path = "rec2.csv"
[cohort]
aggregations = ["pooled"]
max_samples = 30
leave_one_out = false
[[cases]]
name = "straight, 70 mm"
curvature = "straight"
bowel_diameter_mm = 70.0
[instruments.left]
loads = "zero"
[workspace]
step_mm = 6.0
[standard]
l_att_mm = [20.0, 40.0]
l_entry_mm = [40.0, 60.0]
[optimiser]
method = "cma-es"
max_evals = 60
workers = 1
""")
    from cyclopt.study.cohort import load_study_config, load_study_preset, run_cohort_study

    cfg = load_study_config(data / "s.toml", base=load_study_preset("study-quick"))
    from cyclopt.study.outdir import Keep

    run_cohort_study(cfg, tmp_path / "out", echo=lambda s: None, report=False, keep=Keep(checkpoints=True))
    rec = json.loads((tmp_path / "out" / "checkpoints" / "left-straight-70-mm" / "pooled.all.json").read_text())
    assert rec["optimiser"] == "cma-es" and rec["nfev"] <= 70


def test_design_space_without_a_case_names_what_is_missing():
    cfg = load_preset("full")
    case = cfg.cases[1]
    explicit = design_space(cfg, curvature=case.curvature, bowel_diameter=case.bowel_diameter_mm / 1000.0)
    assert explicit.model_dump() == design_space(cfg, case).model_dump()
    with pytest.raises(ValueError, match="design_space: give a case, or both curvature and bowel_diameter"):
        design_space(cfg, curvature="single")


def test_standard_workspace_and_evaluate_agree_on_coverage_area_and_band(tmp_path):
    """One design, three verbs, one answer (they disagreed: 4.00 / 4.08 / 5.08 cm², band 1 vs 53 %)."""
    import re

    rng = np.random.default_rng(7)
    track = home_track(rng, k=80, shift=(0.0, 0.012, 0.0))  # some samples put the tool origin outside
    task = tmp_path / "t.npz"
    TaskSpace({"left": track}).save(task)
    design = tmp_path / "std.json"
    r1 = runner.invoke(app, ["standard", str(task), "--instrument", "left", "--out", str(design),
                             "--l-att-mm", "20,40", "--l-entry-mm", "40,60"])
    r2 = runner.invoke(app, ["workspace", str(design), "--task", str(task), "--instrument", "left", "--load", "task"])
    r3 = runner.invoke(app, ["evaluate", str(design), str(task), "--instrument", "left", "--json", "--no-misses"])
    for r in (r1, r2, r3):
        assert r.exit_code == 0, r.output
    studied = [float(m) for m in re.findall(r"as the studies measure it \(results.json area_cm2\): ([0-9.]+) cm²",
                                            r1.output + r2.output)]
    ev = json.loads(r3.output)
    assert len(studied) == 2 and studied[0] == studied[1] == pytest.approx(ev["workspace_area"] * 1e4, abs=5e-4)
    cov = [float(m) for m in re.findall(r"coverage ([0-9.]+) %", r1.output + r2.output)]
    assert len(cov) == 2 and cov[0] == cov[1] == pytest.approx(100 * ev["coverage"], abs=0.01)
    # The origin rule counts misses, as in the studies: not a violated design.
    assert ev["band"] in (2, 3) and ev["violations"]["origin"] == 0


def test_an_interrupted_quick_run_resumed_without_flags_stays_quick(project):
    """`optimise --preset quick` interrupted, then resumed as the hint said before (no --preset): it used to
    start the full preset and overwrite config.resolved.toml."""
    toml, elsewhere = project
    out = elsewhere / "out"
    r = runner.invoke(app, ["optimise", str(toml), "--preset", "quick", "--out", str(out), "--no-report"])
    assert r.exit_code == 0, r.output
    resolved = (out / "config.resolved.toml").read_text()
    # Make it look interrupted after its one case: results gone, the case's checkpoint kept.
    (out / "results.json").unlink()
    manifest = json.loads((out / "run.json").read_text())
    (out / "run.json").write_text(json.dumps(dict(manifest, finished=False)))
    r = runner.invoke(app, ["optimise", str(toml), "--resume", "--out", str(out), "--no-report"])
    assert r.exit_code == 0, r.output
    assert (out / "config.resolved.toml").read_text() == resolved
    res = json.loads((out / "results.json").read_text())
    assert res["meta"]["config"]["optimiser"]["max_evals"] == 120  # the run's own (TINY's), not the full preset's
    assert res["meta"]["config"]["bimanual"]["max_evals"] == 600  # the quick preset's (the full one: 3000)


def test_design_section_sets_the_feeding_and_attachment_layout():
    from cyclopt.study import build
    from cyclopt.study.config import config_from_dict, load_preset

    quick = load_preset("quick")
    d = quick.model_dump()
    d["design"] = {**d["design"], "attach": "shared", "feed": "per_tendon"}
    cfg = config_from_dict(d)
    space = build.design_space(cfg, cfg.cases[0])
    assert space.attach == "shared" and space.feed == "per_tendon"
    assert "p_front" in space.names and "x_1" in space.names and "p_1" not in space.names
    assert build.design_space(quick, quick.cases[0]).attach == "per_tendon"
