"""The quick preset's tables and designs do not change unnoticed.

tests/data/quick_tables.json: `cyclopt run --quick` on the default synthetic ESD task (issue 22's
generator), recorded with the command in its ``recorded_by``. tests/data/quick_tables_legacy.json:
the same run on the generator before issue 22 (source synthetic-esd-legacy; the task itself is the old
one bit for bit, tests/test_synth_esd.py), re-recorded when the pipeline changed (the printable band of
issue 25, the grown and full-task rounds of issue 22 item 7)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cyclopt.report.schema import read_results_json
from cyclopt.study.casestudy import run_study
from cyclopt.study.config import load_preset

GOLDEN = Path(__file__).parent / "data" / "quick_tables.json"
GOLDEN_LEGACY = Path(__file__).parent / "data" / "quick_tables_legacy.json"


def tables_of_dict(r: dict) -> dict:
    """The baseline's and every case's numbers and designs from a results.json dict."""
    b = r["baseline"]
    out = {"baseline": {k: {"volume_cm3": b[k]["dexterous_volume_cm3"], "coverage_pct": b[k]["task_coverage_pct"],
                            "design": b[k]["design"]} for k in ("standard", "optimised")}}
    for c in r["cases"]:
        out[f"{c['instrument']}/{c['case']}"] = {
            k: {"coverage_pct": c[k]["task_coverage_pct"], "area_cm2": c[k]["area_cm2"], "design": c[k]["design"],
                "misses": c[k]["misses"]["counts"]} for k in ("standard", "optimised")}
    out["bimanual"] = [{"case": j["case"], "joint_design": j["joint_design"]}
                       for j in (r.get("bimanual") or {}).get("joint", [])]
    return out


#: Floats agree to this relative amount. The same code on another CPU sums in another order (numpy's
#: SIMD paths differ between AVX2 and AVX-512), which moves the last bits of the fitted standard's
#: attachment points (1e-14 relative, measured on an AMD EPYC against the recording machine) and
#: nothing else; a change of the pipeline moves coverages, counts and designs far beyond this.
REL = 1e-9


def differences(got, want, path: str = "") -> list[str]:
    """Where ``got`` differs from ``want``: ints, strings, keys and lengths exactly, floats within REL."""
    if isinstance(want, dict) and isinstance(got, dict):
        if got.keys() != want.keys():
            return [f"{path}: keys {sorted(got)} != {sorted(want)}"]
        return [d for k in want for d in differences(got[k], want[k], f"{path}.{k}")]
    if isinstance(want, list) and isinstance(got, list):
        if len(got) != len(want):
            return [f"{path}: {len(got)} entries != {len(want)}"]
        return [d for i, (g, w) in enumerate(zip(got, want)) for d in differences(g, w, f"{path}[{i}]")]
    if isinstance(want, float) and isinstance(got, float) and not isinstance(got, bool):
        return [] if abs(got - want) <= REL * max(abs(want), abs(got)) else [f"{path}: {got!r} != {want!r}"]
    return [] if got == want and type(got) is type(want) else [f"{path}: {got!r} != {want!r}"]


def test_differences_sees_what_matters():
    want = {"a": [1, 2.0, "x"], "b": {"c": 0.1}}
    assert differences({"a": [1, 2.0 * (1 + 1e-14), "x"], "b": {"c": 0.1}}, want) == []
    assert differences({"a": [1, 2.001, "x"], "b": {"c": 0.1}}, want) == [".a[1]: 2.001 != 2.0"]
    assert differences({"a": [2, 2.0, "x"], "b": {"c": 0.1}}, want) == [".a[0]: 2 != 1"]
    assert differences({"a": [1, 2.0], "b": {"c": 0.1}}, want) == [".a: 2 entries != 3"]
    assert differences({"a": [1, 2.0, "x"], "b": {}}, want) == [".b: keys [] != ['c']"]


def test_quick_preset_gives_the_recorded_tables(tmp_path):
    res = run_study(load_preset("quick"), tmp_path / "out", echo=lambda s: None, report=False)
    got = tables_of_dict(read_results_json(tmp_path / "out" / "results.json"))
    want = json.loads(GOLDEN.read_text())["tables"]
    assert got.keys() == want.keys()
    for key in want:  # one case at a time, so a failure names it
        assert not differences(got[key], want[key]), (key, differences(got[key], want[key])[:10])
    assert res.meta.breakdown["all jobs, 2 side by side"]["evaluations"] > 0  # the run's default executor ran


@pytest.mark.slow
def test_quick_preset_on_the_legacy_task_gives_the_recorded_tables(tmp_path):
    cfg = load_preset("quick")
    cfg = cfg.model_copy(update={"task": cfg.task.model_copy(update={"source": "synthetic-esd-legacy"})})
    run_study(cfg, tmp_path / "out", echo=lambda s: None, report=False)
    got = tables_of_dict(read_results_json(tmp_path / "out" / "results.json"))
    want = json.loads(GOLDEN_LEGACY.read_text())["tables"]
    assert got.keys() == want.keys()
    for key in want:
        assert not differences(got[key], want[key]), (key, differences(got[key], want[key])[:10])
