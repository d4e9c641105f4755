"""The main job end to end (issue 7): a tiny study through the real pipeline,
the out/ folder rules, Ctrl-C and --resume in a real subprocess."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from cyclopt.report.schema import Results, load_results
from cyclopt.report.text import format_tables
from cyclopt.study.casestudy import run_study
from cyclopt.study.config import ConfigError, config_from_dict, load_config, load_preset
from cyclopt.study.outdir import Keep, OutDirError

TINY = """
baseline = {baseline}
tension_min_N = 1.0
tension_max_N = 60.0
[task]
source = "synthetic-esd"
seed = 3
duration_s = 20.0
max_samples = 60
[[cases]]
name = "single curvature, 70 mm"
curvature = "single"
bowel_diameter_mm = 70.0
[instruments.left]
loads = "measured"
[workspace]
step_mm = 5.0
[standard]
l_att_mm = [20.0, 40.0]
l_entry_mm = [40.0, 60.0]
[optimiser]
max_evals = {evals}
hybrid.swarm_size = 12
workers = 1
checkpoint_every = 1
"""


def tiny_config(tmp_path, *, evals=150, baseline=False):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(evals=evals, baseline=str(baseline).lower()))
    return load_config(path, base=load_preset("quick"))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("study")
    cfg = tiny_config(tmp, baseline=True)
    out = tmp / "out"
    # checkpoints kept: a resume of the finished run reuses its cases (a finished run removes them by default:
    # the Ctrl-C test below)
    results = run_study(cfg, out, echo=lambda s: None, keep=Keep(checkpoints=True))
    return cfg, out, results


def test_run_writes_results_report_designs_and_resolved_config(tiny_run):
    cfg, out, results = tiny_run
    assert (out / "report.html").stat().st_size > 100_000  # plotly is inlined: works offline
    loaded = load_results(out / "results.json")
    assert loaded == results
    assert {p.name for p in (out / "designs").iterdir()} == {
        "baseline-standard.json", "baseline-optimised.json",
        "left-single-curvature-70-mm-standard.json", "left-single-curvature-70-mm-optimised.json",
    }
    # The resolved configuration reproduces the run's configuration exactly.
    assert load_config(out / "config.resolved.toml") == cfg
    assert not list(out.rglob("*.tmp")), "a temporary file was left behind"
    assert results.meta.synthetic is True
    assert any(f.suffix == ".png" for f in (out / "figures").iterdir())


def test_a_finished_run_keeps_what_matters(tiny_run):
    """Issue 24: no regenerable recording, no pretty copy (the checkpoints, kept as asked); the recording's
    recipe is stated."""
    _, out, results = tiny_run
    assert (out / "checkpoints" / "baseline.case.json").is_file() and not (out / "recording").exists()
    assert not (out / "results.pretty.json").exists()
    assert (out / "results.npz").is_file() and json.loads((out / "results.json").read_text())["npz"]["file"] == "results.npz"
    rec = results.meta.recording
    assert rec is not None and rec["kept"] is False and rec["seed"] == 3 and rec["generation"] == 2
    assert rec["regenerate"] == "cyclopt synth esd --seed 3 --duration 20.0 --out recording"
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["recording"] == rec and manifest["keep"] == {"checkpoints": True, "recording": False,
                                                                 "pretty_results": False}


def test_optimised_reaches_at_least_as_much_as_the_standard(tiny_run):
    _, _, results = tiny_run
    for c in results.cases:
        assert c.optimised.task_coverage_pct >= c.standard.task_coverage_pct
    b = results.baseline
    assert b.optimised.task_coverage_pct >= b.standard.task_coverage_pct


def test_every_optimised_design_is_within_the_gap_bound_of_its_prediction(tiny_run):
    """Issue 22 item 7: results.json stores, per case and for the baseline, what the objective the
    design was optimised on predicted and what the full task gives; the gap is within the bound."""
    _, _, results = tiny_run
    for c in results.cases:
        rc = c.reduced_check
        assert rc is not None and rc.bound_points == 0.5
        assert rc.full_coverage_pct == pytest.approx(c.optimised.task_coverage_pct)
        assert rc.gap_points == pytest.approx(rc.full_coverage_pct - rc.predicted_coverage_pct)
        assert rc.holds, f"{c.label}: gap {rc.gap_points:+.2f} points"
        assert rc.full_samples == c.task.n_samples_total
    rb = results.baseline.reduced_check
    assert rb is not None and rb.holds
    html = (tiny_run[1] / "report.html").read_text()
    assert 'id="reduced-check"' in html and 'data-field="cases[0].reduced_check.gap_points"' in html


def test_the_run_stores_the_seed_papers_claims_the_report_renders(tiny_run):
    """The claims are computed by the run (results.json ``paper_claims``), not while rendering."""
    from cyclopt.study.seedcompare import shape_table

    _, out, results = tiny_run
    assert results.paper_claims is not None
    assert [c.model_dump() for c in results.paper_claims] == shape_table(results)
    html = (out / "report.html").read_text()
    assert 'class="data shape"' in html and 'data-claims="not-measured"' not in html


def test_tables_hold_the_numbers(tiny_run):
    _, _, results = tiny_run
    text = format_tables(results)
    c = results.cases[0]
    assert f"{c.standard.task_coverage_pct:.1f}" in text and f"{c.optimised.area_cm2:.2f}" in text
    assert "synthetic" in text
    assert "34.23" in text and "48.18" in text  # the seed's baseline, labelled as the seed's


def test_refuses_existing_results_unless_force_or_resume(tiny_run, tmp_path):
    cfg, out, _ = tiny_run
    with pytest.raises(OutDirError, match="--resume.*--force"):
        run_study(cfg, out, echo=lambda s: None)
    with pytest.raises(OutDirError, match="exclude"):
        run_study(cfg, out, resume=True, force=True, echo=lambda s: None)


def test_resume_of_a_finished_run_gives_the_same_results(tiny_run):
    cfg, out, results = tiny_run
    again = run_study(cfg, out, resume=True, echo=lambda s: None, report=False)
    assert [c.model_dump() for c in again.cases] == [c.model_dump() for c in results.cases]
    assert again.baseline == results.baseline


def test_unknown_config_key_is_named(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[optimiser]\nmax_evals = 10\nmax_evalz = 3\n")
    with pytest.raises(ConfigError, match=r"optimiser\.max_evalz: unknown key"):
        load_config(bad, base=load_preset("quick"))
    with pytest.raises(ConfigError, match="bad.toml"):
        load_config(bad, base=load_preset("quick"))


def test_presets_are_valid_and_quick_is_smaller():
    full, quick = load_preset("full"), load_preset("quick")
    assert quick.optimiser.max_evals < full.optimiser.max_evals
    assert [c.name for c in full.cases] == [c.name for c in quick.cases]
    with pytest.raises(ConfigError, match="tension_min_N"):
        config_from_dict({**full.model_dump(), "tension_min_N": 70.0})


def _interactive():
    # As a terminal would start it: a test runner's worker (or a background job) may ignore SIGINT,
    # and an ignored SIGINT stays ignored in the child (cyclopt.optim.interrupt), so Ctrl-C would do nothing.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _cli(*args, cwd):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "cyclopt.cli", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, preexec_fn=_interactive)


def interrupt_once_checkpointed(cfg_path, out, ckpt_name: str, *extra, cwd) -> None:
    """``cyclopt run --quick --config cfg_path --out out [extra]``, Ctrl-C once ``checkpoints/ckpt_name``
    exists; checks the clean stop (exit 130, the resume hint, no results, no half-written file, the
    checkpoints kept)."""
    proc = _cli("run", "--quick", "--config", str(cfg_path), "--out", str(out), "--no-report", *extra, cwd=cwd)
    ckpt = out / "checkpoints" / ckpt_name
    deadline = time.time() + 120
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert ckpt.exists(), proc.communicate()[0]
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole foreground process group
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, text
    assert "--resume" in text
    assert not (out / "results.json").exists()
    assert not list(out.rglob("*.tmp")), "a half-written file was left behind"
    assert ckpt.exists(), "an interrupted run keeps its checkpoints"


def test_ctrl_c_stops_cleanly_and_resume_finishes_with_the_uninterrupted_result(tmp_path):
    cfg_path = tmp_path / "tiny.toml"
    cfg_path.write_text(TINY.format(evals=600, baseline="false"))
    ref = run_study(load_config(cfg_path, base=load_preset("quick")), tmp_path / "ref", echo=lambda s: None,
                    report=False, keep=Keep(checkpoints=True, recording=True))
    # kept as asked: the checkpoints (finished case included) and the recording
    assert (tmp_path / "ref" / "checkpoints" / "left-single-curvature-70-mm.case.json").is_file()
    assert (tmp_path / "ref" / "recording" / "take.csv").is_file() and ref.meta.recording["kept"] is True
    out = tmp_path / "out"
    # --pretty-results given to the run that is interrupted: the resumed run still writes the copy
    interrupt_once_checkpointed(cfg_path, out, "left-single-curvature-70-mm.ckpt", "--pretty-results", cwd=tmp_path)
    # A second plain run refuses; --resume continues from the checkpoints.
    refused = _cli("run", "--quick", "--config", str(cfg_path), "--out", str(out), "--no-report", cwd=tmp_path)
    assert refused.wait(timeout=60) == 2
    resumed = _cli("run", "--quick", "--config", str(cfg_path), "--out", str(out), "--no-report", "--resume",
                   cwd=tmp_path)
    text, _ = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, text
    got = load_results(out / "results.json")
    assert got.cases[0].optimised.design == ref.cases[0].optimised.design
    assert got.cases[0].optimised.task_coverage_pct == ref.cases[0].optimised.task_coverage_pct
    assert isinstance(got, Results) and json.loads((out / "results.json").read_text())["units"]
    assert not (out / "checkpoints").exists()  # the resumed run finished: removed (not asked to keep them)
    assert load_results(out / "results.pretty.json") == got


def test_the_recording_a_run_drops_is_what_cyclopt_synth_writes(tmp_path):
    """The run's recording (as it writes it with Keep(recording=True)) and `cyclopt synth` with the
    command results.json states: the same bytes."""
    from cyclopt.cli import run as cli
    from cyclopt.study.build import load_recording, regeneration

    cfg = tiny_config(tmp_path)
    load_recording(cfg.task, out_dir=tmp_path / "run")  # what run_study does with keep.recording
    words = regeneration(cfg.task, kept=False)["regenerate"].split()
    assert words[:2] == ["cyclopt", "synth"] and words[-2:] == ["--out", "recording"]
    assert cli([*words[1:-1], str(tmp_path / "synth")]) == 0
    written = sorted(p.name for p in (tmp_path / "run").iterdir())
    assert {"take.csv", "ft.csv", "ingest.json"} <= set(written)
    for name in written:
        assert (tmp_path / "run" / name).read_bytes() == (tmp_path / "synth" / name).read_bytes(), name


def test_results_and_report_state_the_impossible_poses(tiny_run):
    _, out, results = tiny_run
    summary = results.meta.task_summary
    assert summary is not None and set(summary["samples"]) == {"left", "right"}
    imp = summary["impossible_poses"]
    assert imp["n_synchronised"] > 1000 and imp["n_impossible"] == 0  # the new generator: none (issue 22)
    assert imp["distal_plane_x_m"] == pytest.approx(0.10)  # the study's scaffold length
    html = (out / "report.html").read_text()
    assert 'data-field="meta.task_summary.impossible_poses.n_impossible">0</b>' in html
    assert f"of {imp['n_synchronised']} synchronised samples" in html
