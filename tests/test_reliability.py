"""Reliability: the run lock under a race, strict JSON, named errors on every failure path (issue 29, 24.4)."""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
from pathlib import Path



# -------------------------------------------------------------------------- lock
def _racer(out: str, barrier, held, errors, rounds: int) -> None:
    from cyclopt.study.outdir import OutDirError, run_lock

    sys.stderr = open(os.devnull, "w")  # the takeover notes of a racer are not the test's output
    for _ in range(rounds):
        barrier.wait()
        try:
            with run_lock(out, "racer"):
                with held.get_lock():
                    held.value += 1
                barrier.wait()  # every racer has tried before the holder lets go
        except OutDirError:
            barrier.wait()
        except Exception as exc:  # anything else is a failure of the lock, reported to the test
            errors.put(repr(exc))
            barrier.wait()
        barrier.wait()  # the holder has let go; the parent reads the count of this round
        barrier.wait()  # ... and has reset it


def test_many_processes_racing_for_the_lock_give_exactly_one_holder_per_round(tmp_path):
    ctx = mp.get_context("fork")
    n, rounds = 6, 25
    barrier = ctx.Barrier(n + 1, timeout=60)
    held = ctx.Value("i", 0)
    errors = ctx.Queue()
    out = str(tmp_path / "out")
    procs = [ctx.Process(target=_racer, args=(out, barrier, held, errors, rounds)) for _ in range(n)]
    for p in procs:
        p.start()
    counts = []
    try:
        for _ in range(rounds):
            barrier.wait()  # start together
            barrier.wait()  # all have tried
            barrier.wait()  # holders released
            counts.append(held.value)
            held.value = 0
            barrier.wait()
    finally:
        for p in procs:
            p.join(timeout=60)
            if p.is_alive():
                p.kill()
    errs = []
    while not errors.empty():
        errs.append(errors.get())
    assert not errs, errs
    assert counts == [1] * rounds, counts
    assert not (Path(out) / ".cyclopt.lock").exists()


# ------------------------------------------------------------ a tiny study, run in-process
import json  # noqa: E402
import signal  # noqa: E402

import pytest  # noqa: E402

from cyclopt._json import loads_strict  # noqa: E402
from cyclopt.cli import run as cli  # noqa: E402
from studyfiles import write_task  # noqa: E402


def _tiny(folder):
    from test_study_layer import tiny

    write_task(folder / "study", "suture.csv")
    toml = folder / "study" / "study.toml"
    toml.write_text(tiny("suture.csv"))
    return toml


@pytest.fixture()
def tiny(tmp_path):
    """A tiny study TOML (one case, 120 evaluations, no baseline) beside its task CSV."""
    return _tiny(tmp_path)


@pytest.fixture(scope="module")
def _finished_once(tmp_path_factory):
    base = tmp_path_factory.mktemp("finished")
    toml = _tiny(base)
    # its checkpoints kept: the tests below damage and resume from them
    assert _optimise(toml, base / "out", "--no-report", "--keep-checkpoints") == 0
    return base


def _optimise(toml, out, *extra):
    return cli(["optimise", str(toml), "--preset", "quick", "--out", str(out), *extra])


@pytest.fixture()
def finished(_finished_once, tmp_path):
    """A finished tiny run (no report): a copy of one made once for the module, in tmp_path."""
    import shutil

    out = tmp_path / "out"
    shutil.copytree(_finished_once / "out", out)
    # The copy is of the same study: resumed with the original configuration file (its paths).
    return _finished_once / "study" / "study.toml", out


def test_every_json_the_run_writes_is_strict(finished):
    _, out = finished
    files = list(out.rglob("*.json"))
    assert {"results.json", "run.json", "export.json"} <= {f.name for f in files}, files
    assert any(f.name.endswith(".case.json") for f in files)
    for f in files:
        loads_strict(f.read_text())


def test_a_damaged_case_checkpoint_on_resume_is_recomputed_and_said(finished, capsys):
    toml, out = finished
    before = json.loads((out / "results.json").read_text())["cases"][0]["optimised"]["task_coverage_pct"]
    (out / "results.json").unlink()  # so that --resume rebuilds from the checkpoints
    case = next(out.glob("checkpoints/*.case.json"))
    case.write_bytes(b"\x00\x82{ not json")
    capsys.readouterr()
    assert _optimise(toml, out, "--resume", "--no-report") == 0
    cap = capsys.readouterr()
    err = cap.err + cap.out
    assert f"{out / 'results.json'}: missing" in err
    assert f"{case}: damaged" in err and "recomputing it" in err
    assert case.with_name(case.name + ".damaged").read_bytes() == b"\x00\x82{ not json"
    after = json.loads((out / "results.json").read_text())["cases"][0]["optimised"]["task_coverage_pct"]
    assert after == before  # recomputed from its optimiser checkpoint: the same result


def test_a_damaged_results_json_of_a_finished_run_is_rebuilt_on_resume(finished, capsys):
    toml, out = finished
    good = json.loads((out / "results.json").read_text())
    (out / "results.json").write_text('{"meta": ')
    capsys.readouterr()
    assert _optimise(toml, out, "--resume", "--no-report") == 0
    err = capsys.readouterr().err
    assert f"{out / 'results.json'}: damaged" in err and "rebuilt" in err
    assert (out / "results.json.damaged").read_text() == '{"meta": '
    assert json.loads((out / "results.json").read_text())["cases"] == good["cases"]


def test_sigterm_in_the_report_stage_exits_143_with_the_resume_command(tiny, tmp_path, monkeypatch, capsys):
    import cyclopt.report as report

    def stopped(*a, **k):
        os.kill(os.getpid(), signal.SIGTERM)  # the handler raises here, as a real SIGTERM would
        raise AssertionError("SIGTERM was not handled")

    monkeypatch.setattr(report, "write_report", stopped)
    out = tmp_path / "out"
    assert _optimise(tiny, out) == 143
    err = capsys.readouterr().err
    assert "stopped (SIGTERM)" in err and f"cyclopt optimise {tiny} --preset quick --resume --out {out}" in err
    assert not (out / ".cyclopt.lock").exists()


def test_a_full_disk_is_a_named_error_with_the_path_and_the_space_needed(tiny, tmp_path, monkeypatch, capsys):
    import errno

    import cyclopt.report.schema as schema

    real = schema.atomic_write_text

    def full(path, text, **kw):
        from cyclopt._atomic import atomic_path

        with atomic_path(path, needed=len(text.encode())) as tmp:
            tmp.write_text(text[:10])
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, text, **kw)

    monkeypatch.setattr(schema, "atomic_write_text", full)
    out = tmp_path / "out"
    assert _optimise(tiny, out, "--no-report") == 2
    err = capsys.readouterr().err
    assert f"error: {out / 'results.json'}: cannot write it, no space left on device (" in err
    assert "bytes needed" in err and "Traceback" not in err
    assert not (out / "results.json").exists() and not list(out.glob(".*.tmp*"))


# ------------------------------------------------------------------ duplicates in a study
def test_the_same_recording_twice_in_a_study_is_refused_by_content(tmp_path, capsys):
    """rec1.csv and a copy of its samples as other.npz: the "held-out" score would be in-sample."""
    from cyclopt.data.taskspace import read_taskspace

    data = tmp_path / "data"
    write_task(data, "rec1.csv", seed=0)
    write_task(data, "rec2.csv", seed=1)
    read_taskspace(data / "rec1.csv").save(data / "other.npz")
    recs = "".join(f'[[recordings]]\nsource = "file"\npath = "{n}"\n' for n in ("rec1.csv", "rec2.csv", "other.npz"))
    (data / "s.toml").write_text(recs + """
[cohort]
aggregations = ["pooled"]
max_samples = 30
[[cases]]
name = "straight, 70 mm"
curvature = "straight"
bowel_diameter_mm = 70.0
[instruments.left]
loads = "zero"
[optimiser]
max_evals = 60
workers = 1
[optimiser.hybrid]
swarm_size = 12
""")
    assert cli(["study", str(data / "s.toml"), "--quick", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "recordings[2] ('other.npz') is the same recording as recordings[0] ('rec1.csv')" in err
    assert "Traceback" not in err


def test_evaluate_json_is_strict_when_a_value_is_not_finite(tmp_path, capsys):
    """A task at the edge of the tool's reach: nothing is reached, the smallest margin is -inf; it used to
    print -Infinity. (Farther away, 0.3 m, the task is now refused before any computation: issue 22.)"""
    from cyclopt.design import standard_design

    task = write_task(tmp_path, "far.csv", shift=(0.08, 0.0, 0.0))
    design = tmp_path / "d.json"
    design.write_text(standard_design().to_json())
    assert cli(["evaluate", str(design), str(task), "--instrument", "left", "--json"]) == 0
    text = capsys.readouterr().out
    data = loads_strict(text)  # raises on NaN / Infinity / -Infinity
    assert data["coverage"] == 0.0 and data["min_margin"] is None  # the non-finite value is there, as null


def test_the_strict_writer_converts_non_finite_and_numpy_values():
    import numpy as np

    from cyclopt._json import dumps

    text = dumps({"a": -np.inf, "b": np.array([1.0, np.nan]), "c": np.int64(3), "d": (float("inf"),)})
    assert loads_strict(text) == {"a": None, "b": [1.0, None], "c": 3, "d": [None]}


def test_export_of_a_binary_file_is_a_named_error(tmp_path, capsys):
    """Found by the harness's long profile after issue 29's merge: the bimanual loader read a binary
    design file as text (UnicodeDecodeError traceback)."""
    bad = tmp_path / "d.json"
    bad.write_bytes(bytes([0xCF, 0x80, 0x00, 0xFF]) * 16)
    assert cli(["export", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "d.json: not a design JSON file" in err and "Traceback" not in err
