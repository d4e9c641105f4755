"""The benchmarks still run: each ``bench/`` script on a tiny budget, through its command line.

A refactor that renames what a bench calls breaks it silently otherwise (stop 2 found
``bench/objective.py`` broken by hand). The report-only reads are fast and in the default
suite; the ones that optimise are marked slow (``make test-slow``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _bench(*args: str, timeout: float = 600) -> str:
    r = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-4000:]
    return r.stdout


def test_bestknown_report_prints_gap_and_spread_for_every_stored_case():
    out = _bench("bench/bestknown.py", "--report-only")
    index = json.loads((ROOT / "bench" / "bestknown" / "index.json").read_text())
    for key in index:
        assert key in out
    assert "median %" in out and "runs above it" in out
    for key in index:  # a line in the gap table, and one in the spread table (not the baseline's: volume)
        assert sum(line.startswith(key) for line in out.splitlines()) == (1 if key == "baseline" else 2)


def test_compare_runs_tells_equal_from_different(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d, v in ((a, 1.0), (b, 1.0)):
        d.mkdir()
        (d / "results.json").write_text(json.dumps({"meta": {"x": 1}, "cases": [{"value": v}]}))
    assert "identical results" in _bench("bench/compare_runs.py", str(a), str(b))
    (b / "results.json").write_text(json.dumps({"meta": {"x": 2}, "cases": [{"value": 2.0}]}))
    r = subprocess.run([sys.executable, "bench/compare_runs.py", str(a), str(b)], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert "identical results" not in r.stdout and "value" in r.stdout + r.stderr


def test_compare_runs_float32_equates_only_float32_rounding(tmp_path):
    # A run from before results.npz (float64 inline) against one after (display arrays as float32).
    a, b = tmp_path / "a", tmp_path / "b"
    for d, v in ((a, 0.1), (b, float(np.float32(0.1)))):
        d.mkdir()
        (d / "results.json").write_text(json.dumps({"meta": {}, "cases": [{"tensions_n": [v, 2.0]}]}))
    assert "identical results" not in _bench_rc("bench/compare_runs.py", str(a), str(b))
    assert "identical results" in _bench("bench/compare_runs.py", "--float32", str(a), str(b))
    (b / "results.json").write_text(json.dumps({"meta": {}, "cases": [{"tensions_n": [0.1001, 2.0]}]}))
    assert "identical results" not in _bench_rc("bench/compare_runs.py", "--float32", str(a), str(b))


def _bench_rc(*args: str) -> str:
    """stdout of a bench script that may exit 1 (differences found)."""
    r = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode in (0, 1), r.stderr[-2000:]
    return r.stdout


@pytest.mark.slow
def test_objective_bench_runs_on_one_case_and_compares_a_run(tmp_path):
    r = subprocess.run([str(Path(sys.executable).parent / "cyclopt"), "run", "--quick", "--no-report", "--out",
                        str(tmp_path / "q")], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "optimisations, 2 side by side" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    out = _bench("bench/objective.py", "--preset", "quick", "--evals", "84", "--repeat", "1", "--only",
                 "right/double curvature, 60 mm", "--run", str(tmp_path / "q" / "results.json"))
    assert "right/double curvature, 60 mm" in out and "fast 1T" in out
    assert "needs every case of the run" in out  # one case benched: no run-wide comparison


@pytest.mark.slow
def test_reduced_bench_compares_the_rankings():
    out = _bench("bench/reduced.py", "--ranking", "right/double curvature, 60 mm", "--preset", "quick", "--seeds",
                 "3", "--evals", "84")
    assert "seed   3 plain" in out and "seed   3 weighted" in out and "full" in out


@pytest.mark.slow
def test_bestknown_search_stores_an_entry(tmp_path):
    out = _bench("bench/bestknown.py", "--preset", "quick", "--cases", "right/double curvature, 60 mm", "--evals",
                 "200", "--hybrid-seeds", "1", "--cma-seeds", "0", "--portfolio-seeds", "1", "--out", str(tmp_path))
    entry = json.loads((tmp_path / "right-double-curvature-60-mm.json").read_text())
    assert [t["method"] for t in entry["tried"]] == ["hybrid", "portfolio"]
    assert "runs above it" in out


def test_spread_summary_median_and_range():
    sys.path.insert(0, str(ROOT / "bench"))
    from spread import summarise, table

    rows = [{"case": "left/a", "seed": s, "coverage_pct": c, "area_cm2": a, "nfev": 10}
            for s, c, a in ((2, 99.0, 3.0), (0, 97.0, 2.0), (1, 100.0, 4.0))]
    s = summarise(rows, ["left/a"])["left/a"]
    assert s["seeds"] == [0, 1, 2] and s["coverage_pct"] == [97.0, 100.0, 99.0]
    assert (s["median_pct"], s["min_pct"], s["max_pct"], s["range_pp"]) == (99.0, 97.0, 100.0, 3.0)
    assert s["median_cm2"] == 3.0
    assert "left/a" in table({"left/a": s})


@pytest.mark.slow
def test_spread_bench_runs_two_seeds_of_one_case(tmp_path):
    out = tmp_path / "spread.json"
    text = _bench("bench/spread.py", "--preset", "quick", "--seeds", "0", "1", "--workers", "1",
                  "--cases", "left/double curvature, 70 mm", "--out", str(out), "--store-bestknown",
                  "--bestknown-out", str(tmp_path / "bk"))
    data = json.loads(out.read_text())
    case = data["cases"]["left/double curvature, 70 mm"]
    assert case["seeds"] == [0, 1] and len(case["coverage_pct"]) == 2
    assert data["task"].startswith("synthetic-esd/") and "synthetic" in text
    index = json.loads((tmp_path / "bk" / "index.json").read_text())
    entry = index["left/double curvature, 70 mm"]
    assert entry["task_tag"] == data["task"] and entry["coverage_pct"] == max(case["coverage_pct"])
