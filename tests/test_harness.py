"""The reliability harness (issue 29 item 5): every CLI verb, in-process, on generated hostile inputs.

Each example picks a verb and the files it reads (task-spaces, designs, study and explore
configurations, results, JIGSAWS kinematics), each either valid or damaged in one generated way:
truncated, empty, binary, huge or non-finite values, reflected or scaled rotations, an empty track,
a recording given twice. The verb runs through :func:`cyclopt.cli.run` (the real command line, in
this process). The test fails on

- any exception other than the project's named errors (a traceback: ``cli.run`` re-raises it), and
- exit 0 for an input the generator marks invalid, and a valid input refused.

Inputs whose refusal is the work of issue 29 item 1 (task-space validation in one place: reflected
or scaled rotations, implausible positions) are generated too and must be refused like the rest;
:func:`test_validation_refuses` states them one by one. (``PENDING`` is the mechanism for inputs
another branch will refuse: counted as pending rather than failed while accepted; empty now.)

Deterministic (``derandomize``); the default run is small (under a minute), the ``slow`` one long.
Counts (cases, exits, named errors, pending) are written to ``$CYCLOPT_HARNESS_COUNTS`` when set.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cyclopt.cli import run as cli
from cyclopt.data.taskspace import TaskSpace
from studyfiles import TASK, home_track, study_toml

#: Task-space damage that only the one validation of every task-space (issue 29 item 1,
#: ``cyclopt.data.check_taskspace``: rotations orthonormal with det +1, positions finite and
#: plausible) refuses; merged, so nothing is pending any more (the mechanism stays for the next such
#: work) and :func:`test_validation_refuses` checks each kind.
VALIDATED = ("reflected", "scaled", "huge")
PENDING: set[str] = set()

COUNTS: Counter = Counter()


# ------------------------------------------------------------------ generated files
def _task(rng, k=40):
    """A small valid task near the standard design's home pose (straight tool), one instrument 'left'."""
    return TaskSpace({"left": home_track(rng, k)})


def _damage_bytes(kind: str, data: bytes, rng, *, lines: bool = False) -> bytes:
    """``data`` truncated, emptied or replaced by random bytes.

    ``lines``: a line-based text format (CSV, TOML), where a cut at a line's end can leave a valid
    file; the cut then falls two characters into a line (a key or a first field cut short), so the
    truncated file is invalid for certain.
    """
    if kind == "truncated" and lines:
        starts = [0, *[k + 1 for k, b in enumerate(data) if b == 0x0A]]
        ok = [k for k in starts if len(data[k:].split(b"\n", 1)[0]) >= 4 and data[k:k + 1] not in (b"#", b"[")]
        return data[: ok[int(rng.integers(0, len(ok)))] + 2]
    if kind == "truncated":
        return data[: max(1, int(len(data) * rng.uniform(0.1, 0.9)))]
    if kind == "empty":
        return b""
    if kind == "binary":
        return bytes(rng.integers(0, 256, 64 + int(rng.integers(0, 512)), dtype=np.uint8))
    raise AssertionError(kind)


def write_task(folder: Path, kind: str, rng, suffix: str) -> Path:
    """A task-space file (``suffix`` .npz or .csv) of the given kind; returns its path.

    Rotation damage and empty tracks are written as .npz (a CSV carries quaternions, which cannot
    hold a reflection). Damaged values are put in after the writer, as a file from elsewhere would be.
    """
    if kind in ("reflected", "scaled", "empty-track"):
        suffix = ".npz"
    path = folder / f"task-{kind}{suffix}"
    ts = _task(rng)
    ts.save(path)
    n = len(ts["left"])
    i = int(rng.integers(0, n))
    value = {"huge": float(rng.choice([1e308, -1e30, 1e6])),
             "nonfinite": float(rng.choice([np.nan, np.inf, -np.inf]))}.get(kind)
    if kind in ("truncated", "empty", "binary"):
        path.write_bytes(_damage_bytes(kind, path.read_bytes(), rng, lines=suffix == ".csv"))
    elif kind != "valid" and suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        if value is not None:
            arrays["left.positions"][i, int(rng.integers(0, 3))] = value
        elif kind == "reflected":
            arrays["left.rotations"][i] = arrays["left.rotations"][i] @ np.diag([1.0, 1.0, -1.0])
        elif kind == "scaled":
            arrays["left.rotations"][i] *= 2.0
        elif kind == "empty-track":
            arrays = {k: (v if k == "header" else v[:0]) for k, v in arrays.items()}
        np.savez(path, **arrays)
    elif kind != "valid":  # huge or non-finite in a CSV cell
        lines = path.read_text().splitlines()
        rows = [k for k, ln in enumerate(lines) if ln.startswith("left,")]
        cells = lines[rows[i]].split(",")
        cells[2 + int(rng.integers(0, 3))] = repr(value)
        lines[rows[i]] = ",".join(cells)
        path.write_text("\n".join(lines) + "\n")
    return path


def write_design(folder: Path, kind: str, rng) -> Path:
    from cyclopt.design import standard_design

    path = folder / f"design-{kind}.json"
    d = standard_design().to_dict()
    if kind == "huge":
        d["scaffold"]["radius"] = 1e308
    elif kind == "nonfinite":
        text = json.dumps(d).replace('"radius": 0.035', '"radius": NaN')
        path.write_text(text)
        return path
    elif kind == "negative":
        d["tendons"][0]["attach"] = -1.0
    elif kind == "duplicate-key":
        path.write_text('{"scaffold": {"radius": 0.035, "radius": 0.04, "length": 0.1}}')
        return path
    path.write_text(json.dumps(d))
    if kind in ("truncated", "empty", "binary"):
        path.write_bytes(_damage_bytes(kind, path.read_bytes(), rng))
    return path


def _toml(task: str, evals: int) -> str:
    return study_toml(name="h", task=dict(TASK, path=task, max_samples=30), workspace=None, standard=None,
                      optimiser={"max_evals": evals, "workers": 1, "hybrid": {"swarm_size": 12}})


def write_config(folder: Path, kind: str, rng, task: Path) -> Path:
    path = folder / f"study-{kind}.toml"
    text = _toml(task.name, 60)
    if kind == "nonfinite":
        text = text.replace("bowel_diameter_mm = 70.0", "bowel_diameter_mm = inf")
    elif kind == "huge":
        text = text.replace("max_evals = 60", "max_evals = 1e308")
    elif kind == "unknown-key":
        text += "\n[optimiser.extra]\nfoo = 1\n"
    elif kind == "missing-task":
        text = text.replace(task.name, "nowhere.csv")
    path.write_text(text)
    if kind in ("truncated", "empty", "binary"):
        path.write_bytes(_damage_bytes(kind, path.read_bytes(), rng, lines=True))
        if kind == "empty":
            path.write_bytes(b"\x00")  # an empty TOML is a valid (default) one: binary instead
    return path


def write_results(folder: Path, kind: str, rng) -> Path:
    path = folder / "results.json"
    base = '{"meta": {"synthetic": true}, "cases": [{"instrument": "left", "case": "x", "standard": 1}]}'
    path.write_text(base if kind == "schema" else '{"meta": {"synthetic": true}')
    if kind in ("truncated", "empty", "binary"):
        path.write_bytes(_damage_bytes(kind, path.read_bytes(), rng))
    return path


def write_jigsaws(folder: Path, kind: str, rng) -> Path:
    from cyclopt.rotations import random_rotations

    path = folder / f"kin-{kind}.txt"
    n = 20
    a = rng.normal(size=(n, 76)) * 0.1
    for c in (1, 20, 39, 58):
        a[:, c - 1:c + 2] = 0.1 + 0.02 * rng.normal(size=(n, 3))
        a[:, c + 2:c + 11] = random_rotations(rng, n).reshape(n, 9)
    i = int(rng.integers(0, n))
    if kind == "huge":
        a[i, 38] = 1e308
    elif kind == "nonfinite":
        a[i, 58] = np.nan
    elif kind == "reflected":
        a[i, 41:50] = (a[i, 41:50].reshape(3, 3) @ np.diag([1.0, 1.0, -1.0])).ravel()
    np.savetxt(path, a, fmt="%.8g")
    if kind in ("truncated", "empty", "binary"):
        path.write_bytes(_damage_bytes(kind, path.read_bytes(), rng))
        if kind == "truncated":  # a whole frame cut mid-line: the last line is short
            path.write_bytes(path.read_bytes().rstrip(b"\n").rsplit(b" ", 3)[0] + b"\n")
    return path


# ------------------------------------------------------------------ cases
TASK_KINDS = ["valid", "truncated", "empty", "binary", "huge", "nonfinite", "reflected", "scaled", "empty-track"]
DESIGN_KINDS = ["truncated", "empty", "binary", "huge", "nonfinite", "negative", "duplicate-key"]
CONFIG_KINDS = ["truncated", "empty", "binary", "huge", "nonfinite", "unknown-key", "missing-task"]
RESULT_KINDS = ["truncated", "empty", "binary", "schema"]
JIG_KINDS = ["valid", "truncated", "empty", "binary", "huge", "nonfinite", "reflected"]


def build_case(verb: str, kind: str, seed: int, folder: Path):
    """``(argv, invalid, pending)`` for ``verb`` on an input of ``kind``."""
    rng = np.random.default_rng(seed)
    out = folder / "out"
    if verb in ("place", "ingest --from-csv", "standard", "evaluate"):
        suffix = ".npz" if seed % 2 else ".csv"
        if verb == "evaluate" and kind == "valid":
            kind = "truncated"  # a valid evaluation is minutes of numba: covered by its own tests
        task = write_task(folder, kind, rng, suffix)
        argv = {"place": ["place", str(task), "--out", str(folder / "placed.npz")],
                "ingest --from-csv": ["ingest", "--from-csv", str(task), "--out", str(folder / "t.npz")],
                "standard": ["standard", str(task), "--instrument", "left"],
                "evaluate": ["evaluate", str(_std(folder)), str(task), "--instrument", "left", "--json"]}[verb]
        if verb == "standard" and kind == "valid":
            kind = "truncated"  # the fit is seconds of numba per example; its own tests cover it
            task = write_task(folder, kind, rng, suffix)
            argv = ["standard", str(task), "--instrument", "left"]
        return argv, kind != "valid", kind in PENDING
    if verb in ("workspace", "export", "evaluate-design"):
        design = write_design(folder, kind, rng)
        if verb == "workspace":
            return ["workspace", str(design)], True, False
        if verb == "export":
            return ["export", str(design), "--out", str(out)], True, False
        task = write_task(folder, "valid", rng, ".csv")
        return ["evaluate", str(design), str(task), "--instrument", "left"], True, False
    if verb in ("optimise", "run", "explore"):
        task = write_task(folder, "valid", rng, ".csv")
        cfg = write_config(folder, kind, rng, task)
        if verb == "optimise":
            return ["optimise", str(cfg), "--preset", "quick", "--out", str(out), "--no-report"], True, False
        if verb == "run":
            return ["run", "--config", str(cfg), "--quick", "--out", str(out), "--no-report"], True, False
        return ["explore", str(cfg)], True, False
    if verb == "optimise-task":  # a valid configuration naming a damaged task file
        task = write_task(folder, kind, rng, ".csv")
        cfg = write_config(folder, "valid", rng, task)
        return ["optimise", str(cfg), "--preset", "quick", "--out", str(out), "--no-report"], True, False
    if verb == "report":
        return ["report", str(write_results(folder, kind, rng)), "--out", str(out)], True, False
    if verb == "ingest --jigsaws":
        path = write_jigsaws(folder, kind, rng)
        return ["ingest", "--jigsaws", str(path), "--out", str(folder / "t.npz")], kind != "valid", False
    if verb == "synth":
        dur = {"nonfinite": "nan", "huge": "1e308", "negative": "-3", "empty": "0", "inf": "inf"}[kind]
        return ["synth", "--out", str(out), "--duration", dur], True, False
    if verb == "bench":
        return ["bench", {"empty": "", "binary": "\x82", "huge": "x" * 300, "negative": "-1"}[kind]], True, False
    raise AssertionError(verb)


def _std(folder: Path) -> Path:
    from cyclopt.design import standard_design

    p = folder / "standard.json"
    p.write_text(standard_design().to_json())
    return p


CASES = st.one_of(
    st.tuples(st.sampled_from(["place", "ingest --from-csv", "standard", "evaluate"]), st.sampled_from(TASK_KINDS)),
    st.tuples(st.sampled_from(["workspace", "export", "evaluate-design"]), st.sampled_from(DESIGN_KINDS)),
    st.tuples(st.sampled_from(["optimise", "run", "explore"]), st.sampled_from(CONFIG_KINDS)),
    st.tuples(st.just("optimise-task"), st.sampled_from(["truncated", "empty", "binary", "huge", "nonfinite"])),
    st.tuples(st.just("report"), st.sampled_from(RESULT_KINDS)),
    st.tuples(st.just("ingest --jigsaws"), st.sampled_from(JIG_KINDS)),
    st.tuples(st.just("synth"), st.sampled_from(["nonfinite", "huge", "negative", "empty", "inf"])),
    st.tuples(st.just("bench"), st.sampled_from(["empty", "binary", "huge", "negative"])),
)


def check_case(verb: str, kind: str, seed: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        argv, invalid, pending = build_case(verb, kind, seed, folder)
        err, outs = io.StringIO(), io.StringIO()
        cwd = os.getcwd()
        os.chdir(folder)  # a verb's default output folder lands in the temporary one
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(outs):
                rc = cli(argv)  # anything but a named error propagates: the test fails with its traceback
        except Exception:
            if not pending:
                raise
            # A pending input (issue 29 item 1) may still fail deeper (e.g. an overflow warning, an
            # error under pytest); counted, not failed, until the validate branch refuses it up front.
            COUNTS["cases"] += 1
            COUNTS["pending (exception; issue 29 item 1)"] += 1
            return
        finally:
            os.chdir(cwd)
    COUNTS["cases"] += 1
    COUNTS[f"exit {rc}"] += 1
    text = err.getvalue() + outs.getvalue()
    assert "Traceback" not in text, (argv, text[-2000:])
    if rc == 0 and invalid and pending:
        COUNTS["pending (accepted; issue 29 item 1)"] += 1
        return
    if invalid:
        assert rc != 0, f"exit 0 for an invalid input ({verb}, {kind}): {argv}\n{text[-2000:]}"
        assert rc == 2 and err.getvalue().strip(), (argv, rc, text[-2000:])  # exit 2 with a message
        COUNTS["named errors"] += 1
    else:
        COUNTS["valid accepted"] += 1
        assert rc == 0, (argv, rc, text[-2000:])
    if "orthonormalised" in text or "repaired" in text:
        COUNTS["repaired inputs"] += 1


def _dump_counts() -> None:
    path = os.environ.get("CYCLOPT_HARNESS_COUNTS")
    if path:
        Path(path).write_text(json.dumps(dict(COUNTS), indent=1, sort_keys=True) + "\n")


@settings(max_examples=25, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(case=CASES, seed=st.integers(0, 2**16))
def test_every_verb_on_hostile_input_gives_a_named_error_or_a_right_answer(case, seed):
    check_case(*case, seed)
    _dump_counts()


@pytest.mark.slow
@settings(max_examples=1500, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(case=CASES, seed=st.integers(0, 2**32 - 1))
def test_every_verb_on_hostile_input_long(case, seed):
    check_case(*case, seed)
    _dump_counts()


@pytest.mark.parametrize("verb", ["place", "ingest --from-csv"])
@pytest.mark.parametrize("kind", VALIDATED)
@pytest.mark.parametrize("suffix_seed", [0, 1])
def test_validation_refuses(verb, kind, suffix_seed):
    """Reflected or scaled rotations and implausible positions refused with a named error (issue 29 item 1)."""
    with tempfile.TemporaryDirectory() as tmp:
        argv, invalid, _ = build_case(verb, kind, suffix_seed, Path(tmp))
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = cli(argv)  # an exception fails it too
    assert invalid and rc == 2 and err.getvalue().strip()
