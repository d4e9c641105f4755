"""The seed's published numbers as package reference data (issue 12, item 1)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cyclopt.reference import seed_baseline, seed_case, seed_cases, seed_reference
from cyclopt.report.schema import (
    CASE_NAMES,
    SEED_BASELINE_OPTIMISED_CM3,
    SEED_BASELINE_STANDARD_CM3,
)
from cyclopt.study.plan import PAPER_TABLES

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "seed" / "results.json"


def test_every_case_of_the_study_has_the_seeds_row():
    # The study looks rows up by (instrument, case name): a spelling mismatch would show "—".
    for instrument in ("left", "right"):
        for case in CASE_NAMES:
            row = PAPER_TABLES[(instrument, case)]
            assert set(row) == {"standard_pct", "standard_cm2", "optimised_pct", "optimised_cm2"}
            assert all(isinstance(v, float) for v in row.values())
    assert len(PAPER_TABLES) == 6


def test_values_and_citation():
    ref = seed_reference()
    assert "1712.03720" in ref["citation"] and "unpublished" in ref["provenance"]
    assert seed_case("right", "single curvature, 70 mm") == {
        "standard_pct": 48.93, "standard_cm2": 20.9, "optimised_pct": 94.13, "optimised_cm2": 9.44}
    assert seed_case("left", "double curvature, 60 mm")["optimised_pct"] == 89.74
    assert seed_baseline() == {"standard": 34.23, "optimised": 48.18}
    assert (SEED_BASELINE_STANDARD_CM3, SEED_BASELINE_OPTIMISED_CM3) == (34.23, 48.18)
    ref["tables"]["left"].clear()  # a copy: the package data is not modified
    assert seed_cases()[("left", "single curvature, 70 mm")]["optimised_pct"] == 100.0


def test_unknown_rows_are_named():
    with pytest.raises(KeyError, match="instrument 'middle'"):
        seed_case("middle", "single curvature, 70 mm")
    with pytest.raises(KeyError, match="no case 'triple"):
        seed_case("left", "triple curvature, 70 mm")


@pytest.mark.skipif(not SHARED.exists(), reason="the project's shared/seed/results.json is not next to this checkout")
def test_package_data_equals_the_shared_file():
    shared = json.loads(SHARED.read_text())
    ref = seed_reference()
    for key in ("tension_N", "baseline_dexterous_volume_cm3", "tables", "extreme_pose_external_force_N", "task"):
        assert ref[key] == shared[key], key
