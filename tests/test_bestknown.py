"""Best-known references (issue 11): the bench stores and indexes a case, the loader reads it."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from cyclopt.study.bestknown import case_key, load_bestknown

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location("bestknown_bench", ROOT / "bench" / "bestknown.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bestknown_bench"] = mod  # dataclasses look the module up
    spec.loader.exec_module(mod)
    return mod


def test_loader_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="index.json"):
        load_bestknown(tmp_path)
    assert load_bestknown(tmp_path, missing_ok=True) == {}
    (tmp_path / "index.json").write_text(json.dumps({"left/x": {"method": "hybrid"}}))
    with pytest.raises(ValueError, match="'left/x' lacks coverage_pct"):
        load_bestknown(tmp_path)
    assert case_key(None, None) == "baseline" and case_key("left", "a") == "left/a"


def test_bench_search_store_index_and_gap(tmp_path):
    """A tiny real search of one case; the stored entry is the best run, reproducible and loadable."""
    from cyclopt.study.config import load_preset

    bench = _bench()
    base = load_preset("full")
    cfg = base.model_copy(update={
        "baseline": False,
        "task": base.task.model_copy(update={"duration_s": 8.0, "max_samples": 40}),
        "cases": base.cases[:1],
        "standard": base.standard.model_copy(update={"l_att_mm": [20.0, 40.0], "l_entry_mm": [35.0, 65.0]}),
        "workspace": base.workspace.model_copy(update={"step_mm": 6.0}),
        "optimiser": base.optimiser.model_copy(update={"hybrid": base.optimiser.hybrid.model_copy(update={"swarm_size": 8})}),
    })
    (cp,) = bench.build_case_problems(cfg, ["right/single curvature, 70 mm"])
    res = bench.search(cp, cfg, evals=40, runs=[("hybrid", 0), ("cma-es", 0)], echo=lambda s: None)
    assert res["best"]["full_f"] == min(t["full_f"] for t in res["tried"])
    e = bench.store(cp, res, cfg, command="test", out_dir=tmp_path, keep=True, echo=lambda s: None)
    # the stored design reproduces the stored numbers
    from cyclopt.design import load_design

    d = load_design(tmp_path / e["design_file"])
    assert 100 * cp.full.coverage(d)[0] == pytest.approx(e["coverage_pct"])
    assert e["budget"]["evaluations_used"] == sum(t["nfev"] for t in res["tried"])
    # a worse later result does not replace it
    worse = dict(res, best=dict(res["best"], full_f=res["best"]["full_f"] + 1.0))
    assert bench.store(cp, worse, cfg, command="t2", out_dir=tmp_path, keep=True, echo=lambda s: None)["command"] == "test"
    index = bench.write_index(tmp_path)
    loaded = load_bestknown(tmp_path)
    assert loaded == index and loaded["right/single curvature, 70 mm"]["coverage_pct"] == e["coverage_pct"]
    table = bench.gap_table(loaded, ROOT.parent / "shared" / "seed" / "results.json"
                            if (ROOT.parent / "shared" / "seed" / "results.json").exists() else None)
    assert "right/single curvature, 70 mm" in table


def test_a_stored_reference_is_shown_only_for_the_task_it_was_measured_on():
    from cyclopt.study.bestknown import task_tag
    from cyclopt.study.bestknown import best_known_for
    from cyclopt.study.config import load_preset

    cfg = load_preset("full")
    assert task_tag(cfg.task) == "synthetic-esd/2 seed 0"
    assert best_known_for(task_tag(cfg.task), "baseline")["volume_cm3"] > 0  # the mock-up baseline, carried over
    other = cfg.model_copy(update={"task": cfg.task.model_copy(update={"seed": 1})})
    assert best_known_for(task_tag(other.task), "baseline") is None  # another recording: not this task's reference
    index = load_bestknown(ROOT / "bench" / "bestknown-legacy")
    assert {e["task_tag"] for e in index.values()} == {"synthetic-esd-legacy seed 0"}
