"""Printable by construction (issue 25): the manufacturing rules bound the design space and the
standard fit, the optimiser's designs export without violations, ``--repair``, open slots,
and the run writing only parts that can be made."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("trimesh")
pytest.importorskip("manifold3d")

from cyclopt import standard_design  # noqa: E402
from cyclopt.design import save_design  # noqa: E402
from cyclopt.export import (DEFAULT_RULES, ExportCheckError, ExportOptions, check_designs,  # noqa: E402
                            export_design)
from cyclopt.export.repair import repair_design  # noqa: E402
from cyclopt.manufacturing import ManufacturingRules  # noqa: E402

FAST = dict(render_segments=32, tube_segments=128, hole_segments=32)


def test_the_rules_come_from_one_place():
    from cyclopt.bimanual.problem import BimanualOptions
    from cyclopt.problem import DesignSpace

    assert ExportOptions().rules == DEFAULT_RULES
    assert ExportOptions(hole_diameter=2e-3).rules.hole_diameter == 2e-3
    assert BimanualOptions().min_hole_spacing == DEFAULT_RULES.hole_spacing == pytest.approx(2e-3)
    # the band follows the rules it is given
    wide = ManufacturingRules(hole_diameter=2e-3, wall_thickness=3e-3)
    sp = DesignSpace(printable=wide)
    assert sp.lower[sp.index("x_back")] == pytest.approx(wide.edge_margin)
    assert wide.edge_margin > DEFAULT_RULES.edge_margin


@pytest.mark.parametrize("l_att", [0.01, 0.04, 0.07])
def test_feeding_points_at_the_band_ends_pass_the_edge_rule(l_att):
    """Front and back rows at the band's ends, with holes leaning 13° to over 30°: every hole's edge
    stays inside the tube; 1.6 mm further out (the standard's own need) the rule fires."""
    lo, hi = DEFAULT_RULES.feed_band(0.10)
    d = standard_design(x_front=hi, l_entry=hi - lo, p_front=0.08, l_att=l_att)
    _, holes, _, v = check_designs({"t": d})
    assert max(h.angle_from_radial for h in holes) > math.radians(10)
    assert not [x for x in v if x.rule == "hole-outside-tube"], v
    out = standard_design(x_front=0.10 - 1.0e-3, l_entry=0.05)
    *_, v = check_designs({"t": out})
    assert {x.rule for x in v} == {"hole-outside-tube"}


def test_open_slot_is_not_counted_as_a_hole(tmp_path):
    """The front row at the rim (the seed's standard): its holes are open slots in the tube's end; the
    rule says by how much, and a part written anyway counts them apart (genus 1 + 3 holes + windows)."""
    d = standard_design(x_front=0.10, l_entry=0.05)
    with pytest.raises(ExportCheckError) as err:
        export_design({"t": d}, tmp_path / "no", options=ExportOptions(**FAST))
    assert "too far distal, an open slot in the tube's end" in str(err.value) and not (tmp_path / "no").exists()
    res = export_design({"t": d}, tmp_path / "yes", options=ExportOptions(on_violation="report", **FAST))
    mesh = json.loads(res.files["manifest"].read_text())["mesh"]
    assert mesh["open_slots"] == ["t:1", "t:2", "t:3"] and mesh["holes"] == 3
    assert mesh["genus"] == mesh["genus_expected"] == 1 + 3 + mesh["windows"]


def test_repair_moves_the_feeding_points_inward_to_the_nearest_printable_design(tmp_path):
    d = standard_design(x_front=0.10, l_entry=0.05)
    fixed, moves = repair_design({"t": d})
    (m,) = moves
    assert m.tendons == (1, 2, 3) and m.old == 0.10 and -2e-3 < m.shift < -1e-3
    *_, v = check_designs(fixed)
    assert v == []
    # the nearest: 0.05 mm less is not printable
    d2 = fixed["t"].to_dict()
    for t in d2["tendons"][:3]:
        t["feed_x"] += 5e-5
    from cyclopt.design import Design

    *_, v = check_designs({"t": Design.from_dict(d2)})
    assert {x.rule for x in v} == {"hole-outside-tube"}
    # the back row and everything else unchanged
    assert np.array_equal(fixed["t"].feed_x[3:], d.feed_x[3:]) and np.array_equal(fixed["t"].theta, d.theta)
    same, none = repair_design({"t": standard_design()})
    assert none == [] and same["t"] is not None


@pytest.fixture(scope="module")
def task(tmp_path_factory):
    """A short slice of the default (SYNTHETIC) ESD task-space, saved as .npz."""
    from cyclopt.data.synth import default_taskspace

    ts = default_taskspace(0, duration=8.0)
    path = tmp_path_factory.mktemp("task") / "task.npz"
    ts.save(path)
    return ts, path


def _cli(*args):
    """The command line in this process (the compiled kernels are shared with the other tests)."""
    from types import SimpleNamespace

    from typer.testing import CliRunner

    from cyclopt.cli import app

    r = CliRunner().invoke(app, [str(a) for a in args])
    return SimpleNamespace(returncode=r.exit_code, stdout=r.stdout, stderr=r.stderr)


def test_standard_then_export_succeeds_on_the_default_task(task, tmp_path):
    _, path = task
    std = tmp_path / "std.json"
    fit = _cli("standard", path, "--instrument", "left", "--l-att-mm", "20", "--l-entry-mm", "40", "--out", std)
    assert fit.returncode == 0, fit.stderr
    out = _cli("export", std, "--out", tmp_path / "part", "--task", path, "--instrument", "left")
    assert out.returncode == 0, out.stderr
    manifest = json.loads((tmp_path / "part" / "export.json").read_text())
    assert manifest["violations"] == [] and manifest["mesh"]["holes"] == 6


def test_cli_names_the_rule_and_repairs_with_its_coverage_cost(task, tmp_path):
    _, path = task
    rim = tmp_path / "rim.json"
    save_design(standard_design(x_front=0.10, l_entry=0.05), rim)
    bad = _cli("export", rim, "--out", tmp_path / "bad")
    assert bad.returncode == 2 and "[hole-outside-tube]" in bad.stderr and "mm too far distal" in bad.stderr
    assert "--repair" in bad.stderr and not (tmp_path / "bad").exists()
    ok = _cli("export", rim, "--out", tmp_path / "ok", "--repair", "--task", path, "--instrument", "left")
    assert ok.returncode == 0, ok.stderr
    assert "repair: instrument: tendons 1,2,3 feed x 100.00 → 98.4" in ok.stdout
    assert "task coverage" in ok.stdout and "points)" in ok.stdout
    from cyclopt.design import load_design

    repaired = load_design(tmp_path / "ok" / "design-repaired.json")
    assert repaired.feed_x[0] < 0.10 and check_designs({"t": repaired})[3] == []
    prov = json.loads((tmp_path / "ok" / "export.json").read_text())["provenance"]
    assert "98.4" in prov["repaired"]


def test_optimised_designs_of_the_quick_preset_export_without_violations(task):
    """The optimiser's designs (quick preset's spaces, tiny budgets, a few seeds, SYNTHETIC task):
    every admissible one passes every export rule, and its feeding points lie in the band."""
    from cyclopt.optim import minimize
    from cyclopt.study.build import build_problem, reduce_for_optimisation, track_of
    from cyclopt.study.config import load_preset

    cfg = load_preset("quick")
    ts = reduce_for_optimisation(task[0], 60)
    lo, hi = DEFAULT_RULES.feed_band(0.10)
    admissible = 0
    for seed in range(3):
        for case in cfg.cases:
            pr = build_problem(cfg, "left", case, track_of(ts, "left"))
            res = minimize(pr, pr.bounds, rng=seed, max_evals=120, periodic=pr.periodic, method="hybrid",
                           progress=None)
            d = pr.space.to_design(res.x)
            assert lo <= d.feed_x.min() and d.feed_x.max() <= hi
            if sum(pr.violations(res.x).values()) > 0:
                continue  # the study keeps the standard design then
            admissible += 1
            *_, v = check_designs({"left": d})
            assert v == [], (seed, case.name, [str(x) for x in v])
    # not vacuous: some tiny-budget results are admissible (2 of 9 on the default task of issue 22,
    # whose triangulating directions leave most 120-evaluation searches in the violated band)
    assert admissible >= 2


def test_the_run_writes_no_part_that_breaks_a_rule(tmp_path):
    from cyclopt.study.casejobs import export_part

    rim = standard_design(x_front=0.10, l_entry=0.05)
    skipped = export_part(tmp_path, "rim", {"left": rim}, None, {"case": "rim"})
    assert skipped["written"] is False and skipped["files"] == {}
    assert any(v.startswith("[hole-outside-tube]") for v in skipped["violations"])
    assert not (tmp_path / "export").exists()
    forced = export_part(tmp_path, "rim", {"left": rim}, None, {"case": "rim"}, write_violations=True)
    assert forced["written"] and (tmp_path / forced["files"]["3mf"]).exists() and forced["violations"]
    good = export_part(tmp_path, "ok", {"left": standard_design()}, None, {"case": "ok"})
    assert good["written"] and good["violations"] == []
    from cyclopt.report.schema import PartExport

    assert PartExport.model_validate(skipped).written is False
    assert math.isfinite(good["volume_mm3"])


@pytest.mark.parametrize("arc_mm,cut", [(1.5, True), (2.0, True), (2.3, False), (4.0, False)])
def test_the_holes_constraint_is_at_least_as_strict_as_the_export_rule(arc_mm, cut):
    """Tendon 2's hole moved ``arc_mm`` along the rim from tendon 1's: the problem's ``holes``
    constraint is positive wherever the export's ``hole-edge-distance`` fires (the constraint pads
    the stretches, so it may fire a little earlier), and its compiled loop gives the same number."""
    from cyclopt.design import Design
    from cyclopt.problem.constraints import design_arrays, hole_deficit

    d = standard_design().to_dict()
    d["tendons"][1]["theta"] = d["tendons"][0]["theta"] + arc_mm * 1e-3 / d["scaffold"]["radius"]
    design = Design.from_dict(d)
    g = design_arrays(design)
    amount = hole_deficit(g, DEFAULT_RULES)
    assert amount == pytest.approx(hole_deficit(g, DEFAULT_RULES, method="numba"), abs=1e-15)
    *_, v = check_designs({"t": design})
    fires = "hole-edge-distance" in {x.rule for x in v}
    assert fires is cut and (amount > 0) is cut
    assert hole_deficit(g, None) == 0.0


def test_random_designs_the_constraint_passes_export_without_cut_holes():
    """Over the quick preset's spaces: no buildable design with a zero ``holes`` amount has holes
    that the export finds cutting each other (the constraint is the stricter)."""
    from cyclopt.design import DesignError
    from cyclopt.problem.constraints import design_arrays, hole_deficit
    from cyclopt.study.build import design_space
    from cyclopt.study.config import load_preset

    cfg = load_preset("quick")
    checked = fired = 0
    for case in cfg.cases:
        sp = design_space(cfg, case)
        for x in sp.random(2, size=1500):
            try:
                d = sp.to_design(x)
            except DesignError:
                continue
            *_, v = check_designs({"t": d}, options=ExportOptions(windows="none"))
            cut = "hole-edge-distance" in {r.rule for r in v}
            fired += cut
            checked += 1
            assert not cut or hole_deficit(design_arrays(d), DEFAULT_RULES) > 0
    assert checked > 50 and fired > 3


def test_a_space_for_a_design_outside_the_band_holds_it():
    """DesignSpace.for_design widens only the bounds of a feeding x outside the printable band."""
    from cyclopt.problem import DesignSpace

    d = standard_design(x_front=0.10, l_entry=0.05)
    sp = DesignSpace.for_design(d)
    b = dict(zip(sp.names, sp.bounds_array.tolist()))
    lo, hi = DEFAULT_RULES.feed_band(0.10)
    assert b["x_front"] == pytest.approx([lo, 0.10]) and b["x_back"] == pytest.approx([lo, hi])
    assert sp.to_design(sp.from_design(d)) == d and sp.printable == DEFAULT_RULES
