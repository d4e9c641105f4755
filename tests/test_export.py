"""From design to part: the exported scaffold read back, the pre-export rules, the plan, the sheet, the CLI."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")
pytest.importorskip("manifold3d")

from cyclopt import standard_design  # noqa: E402
from cyclopt.data.taskspace import Track  # noqa: E402
from cyclopt.design import Design, save_design  # noqa: E402
from cyclopt.export import (ExportCheckError, ExportError, ExportOptions, STL_HEADER, WindowSpec,  # noqa: E402
                            check_designs, export_case, export_design)

FAST = dict(render_segments=32)


def _eight_tendon_design() -> Design:
    d = standard_design().to_dict()
    d["tendons"] += [{"theta": math.radians(30.0), "feed_x": 0.06, "attach": 0.04},
                     {"theta": math.radians(150.0), "feed_x": 0.06, "attach": 0.045}]
    return Design.from_dict(d)


def _intended_axes(design: Design) -> np.ndarray:
    """Independent of cyclopt.kinematics: home pose = tool on the axis, pointing +x, with
    the attachment centroid at the feeding-point centroid's x (MODEL.md / home_pose)."""
    x_o = np.mean([t.feed_x for t in design.tendons]) - np.mean([t.attach for t in design.tendons])
    out = []
    for t in design.tendons:
        b = np.array([t.feed_x, design.scaffold.radius * math.cos(t.theta), design.scaffold.radius * math.sin(t.theta)])
        a = np.array([x_o + t.attach, 0.0, 0.0])
        out.append((b - a) / np.linalg.norm(b - a))
    return np.array(out)


def _fit_hole(vertices_mm, b_mm, guess_axis, radius_mm, search_mm):
    """Least-squares cylinder through the mesh vertices near b: (point on axis, unit axis, radius, n points)."""
    from scipy.optimize import least_squares

    # the hole's wall: vertices near b within 0.1 mm of the hole's surface about the intended
    # axis (a hole displaced by more than that loses its points and fails the count below)
    v = vertices_mm - b_mm
    off_axis = np.linalg.norm(v - np.outer(v @ guess_axis, guess_axis), axis=1)
    pts = vertices_mm[(np.linalg.norm(v, axis=1) < search_mm) & (np.abs(off_axis - radius_mm) < 0.1)]
    c0 = pts.mean(axis=0)

    def unpack(q):
        a = q[3:6] / np.linalg.norm(q[3:6])
        return q[:3], a, q[6]

    def resid(q):
        c, a, r = unpack(q)
        v = pts - c
        return np.linalg.norm(v - np.outer(v @ a, a), axis=1) - r

    sol = least_squares(resid, np.r_[c0, guess_axis, radius_mm], x_scale="jac")
    c, a, r = unpack(sol.x)
    c = c + ((c0 - c) @ a) * a  # the point of the axis nearest the points' centroid
    return c, a, r, pts


def _axis_meets_cylinder(c, a, R):
    """Point where the line c + s a crosses radius R about the x axis (the outer surface), nearest c."""
    cy, ay = c[1:], a[1:]
    A, B, C = ay @ ay, 2 * cy @ ay, cy @ cy - R * R
    roots = np.roots([A, B, C]).real
    s = roots[np.argmin(np.abs(roots))]
    return c + s * a


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = {}
    cases = {
        "standard": ({"tool": standard_design()}, ExportOptions(**FAST)),
        "curved": ({"tool": standard_design(bend_at=0.07, bend_y=0.4, bend_z=-0.2)}, ExportOptions(**FAST)),
        "eight": ({"tool": _eight_tendon_design()}, ExportOptions(hole_diameter=1.5e-3, **FAST)),
        "radial": ({"tool": standard_design()}, ExportOptions(hole_axis="radial", windows="none", **FAST)),
    }
    for key, (designs, options) in cases.items():
        out[key] = (designs, options, export_design(designs, tmp_path_factory.mktemp(key), options=options,
                                                    provenance={"task": "none", "case": key, "commit": "test"}))
    return out


@pytest.mark.parametrize("key", ["standard", "curved", "eight", "radial"])
@pytest.mark.parametrize("fmt", ["stl", "3mf"])
def test_mesh_read_back_is_watertight_and_has_the_analytic_volume(exported, key, fmt):
    designs, options, res = exported[key]
    mesh = trimesh.load(res.files[fmt], force="mesh")
    assert mesh.is_watertight
    assert mesh.is_winding_consistent and mesh.volume > 0
    # tube − windows − holes with true circles: π(R² − r²)L − Σ Δθ/2 (R² − r²)Δx − Σ π r_h² depth
    d = next(iter(designs.values()))
    R, t, L = d.scaffold.radius * 1e3, options.wall_thickness * 1e3, d.scaffold.length * 1e3
    r = R - t
    v = math.pi * (R**2 - r**2) * L
    v -= sum(0.5 * (w.theta_end - w.theta_start) * (R**2 - r**2) * (w.x_end - w.x_start) * 1e3 for w in res.layout.windows)
    v -= sum(math.pi * (h.radius * 1e3) ** 2 * h.depth * 1e3 for h in res.holes)
    assert abs(mesh.volume - v) / v < 0.01
    # genus: a tube is 1, every through-hole and window adds one
    genus = (2 - mesh.euler_number) // 2
    assert genus == 1 + len(res.holes) + len(res.layout.windows)
    # mm in the file: the part is R_s in mm wide
    assert np.allclose(mesh.bounds[1][1:], R, rtol=1e-3)
    assert np.isclose(mesh.bounds[1][0] - mesh.bounds[0][0], L)


def test_files_declare_millimetres(exported):
    res = exported["standard"][2]
    assert res.files["stl"].read_bytes()[:80].rstrip(b" ") == STL_HEADER
    assert b"units: mm" in STL_HEADER
    with zipfile.ZipFile(res.files["3mf"]) as z:
        model = z.read("3D/3dmodel.model")
    root = ET.fromstring(model)
    assert root.attrib["unit"] == "millimeter"
    manifest = json.loads(res.files["manifest"].read_text())
    assert manifest["units"]["mesh"] == "mm" and manifest["mesh"]["watertight"]


def _check_holes_in_mesh(designs, options, res):
    """Every instrument's holes (in instrument then tendon order, one scaffold) found in the mesh."""
    mesh = trimesh.load(res.files["stl"], force="mesh")
    labels = json.loads(res.files["holes_json"].read_text())["holes"]
    # one hole per tendon in the labels, in instrument then tendon order
    assert [h["label"] for h in labels] == [f"{n}:{i + 1}" for n, d in designs.items() for i in range(d.n_tendons)]
    k = 0
    for name, d in designs.items():
        R = d.scaffold.radius * 1e3
        if options.hole_axis == "tendon":
            intended = _intended_axes(d)
        else:
            intended = np.stack([np.zeros(d.n_tendons), np.cos(d.theta), np.sin(d.theta)], axis=1)
        r_mm = options.hole_diameter / 2 * 1e3
        for i, t in enumerate(d.tendons):
            b = np.array([t.feed_x, d.scaffold.radius * math.cos(t.theta),
                          d.scaffold.radius * math.sin(t.theta)]) * 1e3
            cos_a = intended[i] @ np.array([0.0, math.cos(t.theta), math.sin(t.theta)])
            depth = options.wall_thickness * 1e3 / cos_a
            c, a, r, pts = _fit_hole(mesh.vertices, b, intended[i], r_mm, depth + r_mm / cos_a + 0.3)
            assert len(pts) >= options.hole_segments  # both loops of the hole were found
            # the hole's edges in the mesh span the x the checks use
            lo, hi = res.holes[k + i].x_extent(d.scaffold.radius - options.wall_thickness)
            assert abs(pts[:, 0].min() - lo * 1e3) < 0.01 and abs(pts[:, 0].max() - hi * 1e3) < 0.01
            assert abs(r - r_mm) < 0.02 * r_mm
            a = a if a @ intended[i] > 0 else -a
            centre = _axis_meets_cylinder(c, a, R)
            assert np.linalg.norm(centre - b) < 0.05, f"hole {name}:{i + 1}: centre {centre} vs b_i {b}"
            angle = math.degrees(math.acos(min(1.0, float(a @ intended[i]))))
            assert angle < 0.5, f"hole {name}:{i + 1}: axis {angle:.3f}° off"
            assert np.allclose(labels[k + i]["centre_mm"], b, atol=1e-6)
        k += d.n_tendons
    # every hole is a through-hole of its own: genus = 1 + holes + windows
    assert (2 - mesh.euler_number) // 2 == 1 + k + len(res.layout.windows)


@pytest.mark.parametrize("key", ["standard", "curved", "eight", "radial"])
def test_every_hole_sits_on_its_feeding_point_along_the_intended_axis(exported, key):
    _check_holes_in_mesh(*exported[key])


def _clean_random_designs(count):
    from cyclopt import random_design

    out, k = [], 0
    while len(out) < count:
        d = random_design(k, n_tendons=6 + k % 3, curved=bool(k % 2))
        if not check_designs({"tool": d})[3]:
            out.append((k, d))
        k += 1
    return out


@pytest.mark.parametrize("seed,design", _clean_random_designs(4), ids=lambda v: str(v) if isinstance(v, int) else "")
def test_holes_of_random_designs(tmp_path, seed, design):
    options = ExportOptions(**FAST)
    res = export_design({"tool": design}, tmp_path, options=options)
    _check_holes_in_mesh({"tool": design}, options, res)


def test_holes_remove_their_analytic_volume(tmp_path):
    """Removed volume per hole ≈ π r² × (axis length in the wall), a tighter test than the 1 % of the part."""
    from cyclopt.export.holes import holes_from_designs
    from cyclopt.export.scaffold import build_scaffold, scaffold_layout

    d = standard_design()
    o = ExportOptions(hole_diameter=2.0e-3, windows="none")
    holes = holes_from_designs({"t": d}, o)
    layout = scaffold_layout(d.scaffold.radius, d.scaffold.length, holes, o)
    removed = build_scaffold(layout, holes, o, with_holes=False).volume() - build_scaffold(layout, holes, o).volume()
    ideal = sum(math.pi * h.radius**2 * h.depth for h in holes)
    assert abs(removed - ideal) / ideal < 0.01


def test_two_instruments_share_one_scaffold(tmp_path):
    left = standard_design()
    d = left.to_dict()
    for t in d["tendons"]:
        t["theta"] += math.radians(60.0)
    right = Design.from_dict(d)
    res = export_design({"left": left, "right": right}, tmp_path, options=ExportOptions(**FAST))
    mesh = trimesh.load(res.files["3mf"], force="mesh")
    assert mesh.is_watertight
    assert (2 - mesh.euler_number) // 2 == 1 + 12 + len(res.layout.windows)
    labels = [h["label"] for h in json.loads(res.files["holes_json"].read_text())["holes"]]
    assert labels == [f"left:{i}" for i in range(1, 7)] + [f"right:{i}" for i in range(1, 7)]
    assert (tmp_path / "plan-left.svg").exists() and (tmp_path / "plan-right.svg").exists()


def test_designs_with_different_scaffolds_are_refused(tmp_path):
    with pytest.raises(ExportError, match=r"designs\['b'\]\.scaffold\.radius"):
        export_design({"a": standard_design(), "b": standard_design(scaffold_radius=0.03)}, tmp_path)
    with pytest.raises(ExportError, match=r"scaffold\.length"):
        export_design({"a": standard_design(), "b": standard_design(scaffold_length=0.11)}, tmp_path)


def _track_at_home(design, force=(0.0, 0.0, 0.0), n=5, spread=0.004):
    from cyclopt import home_pose

    p, R = home_pose(design)
    pos = p + np.linspace(-spread, spread, n)[:, None] * np.array([0.0, 1.0, 0.5])
    return Track(times=np.arange(n, dtype=float), positions=pos, rotations=np.repeat(R[None], n, axis=0),
                 forces=np.tile(force, (n, 1)))


def _close_pair_design():
    d = standard_design().to_dict()
    # tendon 2 one hole diameter (1 mm) beside tendon 1 on the surface: edges 0 mm apart
    d["tendons"][1]["theta"] = d["tendons"][0]["theta"] + 1.0e-3 / 0.035
    return Design.from_dict(d)


RULE_CASES = {
    "wall-too-thin": (standard_design(), dict(wall_thickness=0.3e-3), None),
    "hole-too-small": (standard_design(), dict(hole_diameter=0.3e-3), None),
    "hole-too-oblique": (standard_design(), dict(max_hole_angle=math.radians(10.0)), None),
    "hole-outside-tube": (standard_design(x_front=0.0995), {}, None),
    "hole-edge-distance": (_close_pair_design(), {}, None),
    "hole-in-window": (standard_design(), dict(windows=(WindowSpec(x_start=0.085, x_end=0.095, theta_start=1.4,
                                                                   theta_end=1.75),)), None),
    "tendon-too-long": (standard_design(), dict(max_tendon_length=0.02), None),
    "tension-over-limit": (standard_design(), dict(max_peak_tension=1.5), "load"),
}


@pytest.mark.parametrize("rule", sorted(RULE_CASES))
def test_each_rule_is_an_error_naming_it_and_nothing_is_written(tmp_path, rule):
    design, opts, task = RULE_CASES[rule]
    track = _track_at_home(design, force=(0.0, 0.0, -2.0)) if task else None
    out = tmp_path / "out"
    with pytest.raises(ExportCheckError) as info:
        export_design({"tool": design}, out, options=ExportOptions(**opts), task=track)
    assert rule in info.value.rules
    assert f"[{rule}]" in str(info.value)
    assert not out.exists()
    # the same part is written on request, with the violation on the sheet
    res = export_design({"tool": design}, out, options=ExportOptions(on_violation="report", **FAST, **opts), task=track)
    assert rule in {v.rule for v in res.violations}
    assert f"[{rule}]" in res.files["sheet_html"].read_text()


def test_the_standard_design_passes_every_rule():
    _, _, _, violations = check_designs({"tool": standard_design()}, task=_track_at_home(standard_design()))
    assert violations == []


def test_edge_distance_rule_matches_the_mesh(tmp_path):
    """The rule's edge distance (axis segments − radii) against the closest hole-wall vertices of the mesh."""

    d = standard_design().to_dict()
    d["tendons"][1]["theta"] = d["tendons"][0]["theta"] + 2.4e-3 / 0.035  # edges about 1.4 mm apart
    design = Design.from_dict(d)
    o = ExportOptions(windows="none", min_edge_distance=5e-3, on_violation="report", **FAST)
    res = export_design({"t": design}, tmp_path, options=o)
    msg = next(v.message for v in res.violations if v.rule == "hole-edge-distance" and "t:1 and t:2" in v.message)
    reported = float(msg.split("edges ")[1].split(" mm")[0])
    mesh = trimesh.load(res.files["stl"], force="mesh")
    near = []
    for i in (0, 1):
        h = res.holes[i]
        v = mesh.vertices - h.centre * 1e3
        off_axis = np.linalg.norm(v - np.outer(v @ h.axis, h.axis), axis=1)
        near.append(mesh.vertices[(np.linalg.norm(v, axis=1) < 3.0) & (np.abs(off_axis - h.radius * 1e3) < 0.01)])
        assert len(near[-1]) >= o.hole_segments
    gap = np.min(np.linalg.norm(near[0][:, None] - near[1][None], axis=2))
    assert gap >= reported - 0.02
    assert gap - reported < 0.1  # the wall's boundary vertices lie on the loops, near the closest points


def test_peak_tension_needs_a_task(tmp_path):
    with pytest.raises(ExportError, match="max_peak_tension"):
        export_design({"tool": standard_design()}, tmp_path, options=ExportOptions(max_peak_tension=10.0))


def test_tendon_table_over_a_task(tmp_path):
    from cyclopt import tendon_lengths, tensions

    d = standard_design()
    track = _track_at_home(d, force=(0.0, 0.0, -1.0))
    res = export_design({"tool": d}, tmp_path, options=ExportOptions(**FAST), task=track)
    s = res.stats["tool"]
    L = tendon_lengths(d, track.positions, track.rotations)
    assert np.allclose(s.length_min, L.min(axis=0)) and np.allclose(s.length_max, L.max(axis=0))
    assert np.allclose(s.peak_tension, np.nanmax(tensions(d, track.positions, track.rotations, track.forces), axis=0))
    # home length: |b − a| at the home pose, computed by hand
    x_o = np.mean(d.feed_x) - np.mean(d.attach)
    a = np.stack([x_o + d.attach, np.zeros(6), np.zeros(6)], axis=1)
    assert np.allclose(s.home_length, np.linalg.norm(d.feeding_points - a, axis=1))
    page = res.files["sheet_html"].read_text()
    assert f"{s.peak_tension[0]:.2f}" in page and f"{s.length_max[0] * 1e3:.2f}" in page


def test_attachment_plan_and_sheet(exported):
    designs, _, res = exported["curved"]
    d = designs["tool"]
    svg = ET.fromstring(res.files["plan_svg:tool"].read_text())
    texts = " ".join(t.text or "" for t in svg.iter("{http://www.w3.org/2000/svg}text"))
    assert "60.00 mm (tendon 1, 2, 3)" in texts and "20.00 mm (tendon 4, 5, 6)" in texts
    assert "bend at 70.00 mm" in texts and f"{math.degrees(0.4):.2f}°" in texts
    rows = [line.split(",") for line in res.files["plan_csv:tool"].read_text().splitlines() if not line.startswith("#")]
    assert rows[0] == ["tendon", "attach_mm", "theta_deg", "feed_x_mm"]
    assert np.allclose([float(r[1]) for r in rows[1:]], d.attach * 1e3)
    plan = json.loads(res.files["plan_json:tool"].read_text())
    assert plan["bend_at_mm"] == pytest.approx(70.0)
    page = res.files["sheet_html"].read_text()
    assert page.count("<tr><td>tool</td>") == 6
    assert "data:image/png;base64," in page and "Provenance" in page and "test" in page
    # self-contained: no external resources (only data URIs and links to the sibling files)
    assert "http://" not in page.replace('xmlns="http://www.w3.org/2000/svg"', "") and "https://" not in page
    ET.fromstring(res.files["sheet_svg"].read_text())  # well-formed
    assert res.files["picture"].read_bytes()[:4] == b"\x89PNG"


def test_export_case_writes_under_export_slug_and_is_fast(tmp_path):
    import time

    d = standard_design()
    export_case({"tool": d}, tmp_path, slug="warm up")
    t0 = time.perf_counter()
    res = export_case({"tool": d}, tmp_path, slug="ESD left", provenance={"case": "esd", "task": "synthetic"})
    elapsed = time.perf_counter() - t0
    assert res.out_dir == tmp_path / "export" / "esd-left"
    assert res.mesh.exists() and res.sheet.exists() and res.picture.exists()
    assert elapsed < 10.0  # < 2 s on a free core (docs/export.md); generous for a shared machine


def test_cli_export(tmp_path):
    design = tmp_path / "d.json"
    save_design(standard_design(), design)
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "cyclopt.cli", "export", str(design), "--out", str(tmp_path / "out")]
    ok = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "out" / "scaffold.3mf").exists() and "6 holes" in ok.stdout
    bad = subprocess.run(cmd[:-1] + [str(tmp_path / "bad"), "--max-hole-angle-deg", "5"], capture_output=True,
                         text=True, env=env)
    assert bad.returncode == 2 and "[hole-too-oblique]" in bad.stderr
    assert not (tmp_path / "bad").exists()
    step = subprocess.run(cmd[:-1] + [str(tmp_path / "s"), "--step"], capture_output=True, text=True, env=env)
    assert not (tmp_path / "s").exists()
    try:
        import build123d  # noqa: F401
    except ImportError:
        assert step.returncode == 2 and "'step' extra" in step.stderr


def test_task_as_a_task_space_per_instrument(tmp_path):
    from cyclopt.data.taskspace import TaskSpace

    left = standard_design()
    d = left.to_dict()
    for t in d["tendons"]:
        t["theta"] += math.radians(60.0)
    right = Design.from_dict(d)
    ts = TaskSpace(tracks={"left": _track_at_home(left), "right": _track_at_home(right, force=(0.0, 0.0, -1.0))})
    res = export_design({"left": left, "right": right}, tmp_path, options=ExportOptions(**FAST), task=ts)
    assert res.stats["left"].n_samples == 5 and res.stats["right"].peak_tension is not None
    with pytest.raises(ExportError, match="not \\['other'\\]"):
        export_design({"left": left, "other": right}, tmp_path, task=ts)
    with pytest.raises(ExportError, match="one track given for 2 instruments"):
        export_design({"left": left, "right": right}, tmp_path, task=ts["left"])


def test_struts_that_fill_the_circumference_are_refused(tmp_path):
    with pytest.raises(ExportError, match="no room for windows"):
        export_design({"tool": standard_design()}, tmp_path, options=ExportOptions(n_struts=64, strut_width=4e-3))


def test_preview_mesh_for_the_report_is_in_metres(exported):
    designs, _, res = exported["standard"]
    d = designs["tool"]
    v, f = res.preview_vertices, res.preview_faces
    assert v.shape[1] == 3 and f.shape[1] == 3 and f.max() < len(v)
    assert np.isclose(v[:, 0].max(), d.scaffold.length) and np.isclose(np.abs(v[:, 1:]).max(), d.scaffold.radius)


def test_export_case_slug_defaults_to_the_case(tmp_path):
    res = export_case({"tool": standard_design()}, tmp_path, provenance={"case": "Double curvature, 70 mm"},
                      options=ExportOptions(**FAST))
    assert res.out_dir == tmp_path / "export" / "double-curvature-70-mm"


@pytest.mark.parametrize("start_deg,fires", [(91.0, True), (92.3, True), (92.9, False), (120.0, False)])
def test_hole_in_window_near_and_far(start_deg, fires):
    """Hole tool:1 at θ 90°, x 90 mm, radius 0.5 mm, tilted toward +x only (its θ stays 90°); a window
    over the hole's x from θ = start_deg. At the bore (33.5 mm) the hole spans 90° ± 0.855° and the
    1 mm edge distance is 1.710°: the rule fires when the window starts before 92.565°."""
    w = WindowSpec(x_start=0.085, x_end=0.094, theta_start=math.radians(start_deg),
                   theta_end=math.radians(start_deg + 20))
    *_, v = check_designs({"tool": standard_design()}, options=ExportOptions(windows=(w,)))
    assert ("hole-in-window" in {x.rule for x in v}) is fires


def test_cli_export_with_a_task(tmp_path):
    from cyclopt.data.taskspace import TaskSpace

    d = standard_design()
    design = tmp_path / "d.json"
    save_design(d, design)
    TaskSpace(tracks={"right": _track_at_home(d, force=(0.0, 0.0, -2.0))}).save(tmp_path / "task.npz")
    cmd = [sys.executable, "-m", "cyclopt.cli", "export", str(design), "--task", str(tmp_path / "task.npz"),
           "--instrument", "right", "--name", "right"]
    bad = subprocess.run(cmd + ["--out", str(tmp_path / "bad"), "--max-tension-n", "1.5"], capture_output=True,
                         text=True)
    assert bad.returncode == 2 and "[tension-over-limit]" in bad.stderr and "right:" in bad.stderr
    ok = subprocess.run(cmd + ["--out", str(tmp_path / "ok"), "--max-tension-n", "1.5", "--report-violations"],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert "warning: [tension-over-limit]" in ok.stderr
    manifest = json.loads((tmp_path / "ok" / "export.json").read_text())
    assert manifest["provenance"]["task"].endswith("task.npz") and manifest["violations"]


def _have_chromium():
    import shutil

    return any(shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome"))


@pytest.mark.browser
@pytest.mark.skipif(not _have_chromium(), reason="needs chromium on PATH (make browser)")
def test_pdf_sheet(tmp_path):
    res = export_design({"tool": standard_design()}, tmp_path, options=ExportOptions(pdf=True, **FAST))
    pdf = res.files["sheet_pdf"].read_bytes()
    assert pdf[:5] == b"%PDF-" and len(pdf) > 10_000


def test_pdf_without_chromium_is_an_error_before_writing(tmp_path, monkeypatch):
    import cyclopt.export as ex

    monkeypatch.setattr(ex, "CHROMIUM_CANDIDATES", ("no-such-browser-xyz",))
    with pytest.raises(ExportError, match="needs chromium"):
        export_design({"tool": standard_design()}, tmp_path / "o", options=ExportOptions(pdf=True))
    assert not (tmp_path / "o").exists()


def test_cli_exports_a_bimanual_design_as_one_scaffold(tmp_path):
    """A bimanual design JSON (``hands``) → one watertight single-body scaffold with all twelve holes,
    an attachment plan per overtube and the sheet, checked like the single-instrument part."""
    from types import SimpleNamespace

    from cyclopt.bimanual.design import BimanualDesign, save_bimanual
    from cyclopt.export.holes import holes_from_designs
    from cyclopt.export.scaffold import scaffold_layout

    left = standard_design()
    d = left.to_dict()
    for t in d["tendons"]:
        t["theta"] += math.radians(60.0)
    right = Design.from_dict(d)
    path = tmp_path / "bimanual.json"
    save_bimanual(BimanualDesign.from_designs({"left": left, "right": right}), path)
    assert "hands" in json.loads(path.read_text())
    out = tmp_path / "part"
    run = subprocess.run([sys.executable, "-m", "cyclopt.cli", "export", str(path), "--out", str(out)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "12 holes" in run.stdout
    for f in ("scaffold.3mf", "scaffold.stl", "sheet.html", "sheet.svg", "plan-left.svg", "plan-right.svg",
              "plan-left.csv", "plan-right.json", "holes.csv"):
        assert (out / f).exists(), f
    manifest = json.loads((out / "export.json").read_text())
    assert manifest["instruments"] == ["left", "right"] and manifest["mesh"]["holes"] == 12
    assert not manifest["violations"] and manifest["mesh"]["open_slots"] == []
    designs = {"left": left, "right": right}
    options = ExportOptions()
    holes = holes_from_designs(designs, options)
    mesh = trimesh.load(out / "scaffold.stl", force="mesh")
    assert mesh.is_watertight and mesh.body_count == 1
    # tube − windows − holes with true circles (windows as the exporter lays them out, as above)
    layout = scaffold_layout(left.scaffold.radius, left.scaffold.length, holes, options)
    assert len(layout.windows) == manifest["mesh"]["windows"]
    R, t, L = left.scaffold.radius * 1e3, options.wall_thickness * 1e3, left.scaffold.length * 1e3
    r = R - t
    v = math.pi * (R**2 - r**2) * L
    v -= sum(0.5 * (w.theta_end - w.theta_start) * (R**2 - r**2) * (w.x_end - w.x_start) * 1e3 for w in layout.windows)
    v -= sum(math.pi * (h.radius * 1e3) ** 2 * h.depth * 1e3 for h in holes)
    assert abs(mesh.volume - v) / v < 0.01
    res = SimpleNamespace(files={"stl": out / "scaffold.stl", "holes_json": out / "holes.json"}, holes=holes,
                          layout=layout)
    _check_holes_in_mesh(designs, options, res)
