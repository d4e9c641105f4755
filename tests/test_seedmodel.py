"""The seed's reference model (issue 23), tested from first principles: its statics at
zero tilt is ours; at a tilt its moment column differs from the correct one by the
rotation of the attachment vector (closed form); its n = 6 interval test is its LP where
A5 is regular; its three files and our design round-trip; the CLI on files written here."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import linprog
from typer.testing import CliRunner

import cyclopt
from cyclopt import seedmodel as sm
from cyclopt.cli import app
from cyclopt.data.errors import DataFormatError
from cyclopt.design import random_design
from cyclopt.rotations import rot_y, rot_z

runner = CliRunner()
L_S = 0.1


def _lp_feasible(A, w, t_min=1.0, t_max=60.0):
    """The test's own feasibility: one HiGHS LP per pose on the matrices given."""
    out = []
    for Ak, wk in zip(A, w):
        res = linprog(np.zeros(A.shape[2]), A_eq=Ak, b_eq=-wk, bounds=[(t_min, t_max)] * A.shape[2], method="highs")
        out.append(res.status == 0)
    return np.array(out)


def _closed_form(rd, P, alpha, moments):
    """Structure matrices of a straight tool with attachments on the axis, by hand.

    Tool rotation R = R_z(α_z) R_y(α_y), origin o = p − r_ee R e_x; attachment a_x d;
    feeding point B_i; û = (B − a)/‖B − a‖. Moment rows: the reference
    ``(a_x e_x × û)_{y,z} = (−a_x û_z, a_x û_y)``; ours ``(−a_x (R e_z)·û, a_x (R e_y)·û)``.
    """
    R = rot_z(alpha[:, 1]) @ rot_y(alpha[:, 0])
    d = R[:, :, 0]
    o = P - rd.r_ee_x * d
    B = np.stack([rd.B_x, 0.035 * np.cos(rd.e), 0.035 * np.sin(rd.e)], axis=1)
    a = o[:, None, :] + rd.a_x[None, :, None] * d[:, None, :]
    u = B[None] - a
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    A = np.empty((P.shape[0], 5, rd.n_tendons))
    A[:, 0:3] = np.swapaxes(u, 1, 2)
    if moments == "reference":
        A[:, 3] = -rd.a_x * u[..., 2]
        A[:, 4] = rd.a_x * u[..., 1]
    else:
        A[:, 3] = -rd.a_x * np.einsum("nik,nk->ni", u, R[:, :, 2])
        A[:, 4] = rd.a_x * np.einsum("nik,nk->ni", u, R[:, :, 1])
    return A


def _shared(d):
    """``d`` with tendons 1-3 (4-6) fed at one x, as the reference's vector needs."""
    return d.replace(tendons=[{**t.model_dump(), "feed_x": d.tendons[0 if i < 3 else 3].feed_x if i < 6 else t.feed_x}
                              for i, t in enumerate(d.tendons)])


def _tilt_grid():
    deg = np.radians(np.arange(-30.0, 31.0, 5.0))
    Y, Pt = np.meshgrid(deg, deg)
    return np.stack([Pt.ravel(), Y.ravel()], axis=1)  # (α_y, α_z)


def _standard():
    d = cyclopt.standard_design()
    conv = sm.from_design(d, origin_x=0.0)
    return d, conv.design


# -- statics ------------------------------------------------------------------------------

def test_zero_tilt_reference_statics_is_the_correct_one():
    """R = I: the unrotated attachment vector is the rotated one, so A is identical; with the
    attachments on the axis and a load along the axis the reference's tensions and verdicts
    are ours."""
    rng = np.random.default_rng(3)
    d = _shared(random_design(rng))
    rd = sm.from_design(d).design
    P = np.array([0.08, 0.0, 0.0]) + rng.normal(0, 0.006, (40, 3)) - [d.scaffold.length, 0, 0]
    zero = np.zeros((40, 2))
    o, R = sm.tool_poses(rd, P, zero)
    assert np.allclose(R, np.eye(3))
    f = np.column_stack([rng.normal(0, 0.5, 40), np.zeros(40), np.zeros(40)])
    par = sm.params_for_design(d)  # r_t = 1.75 mm
    A_ref, w_ref = sm.equilibrium(rd, par, o, R, P, sm.ReferenceLoads(f))
    A_rot, w_rot = sm.equilibrium(rd, par, o, R, P, sm.ReferenceLoads(f), sm.Variant(moments="rotated", load="true"))
    assert np.array_equal(A_ref, A_rot) and np.allclose(w_ref, w_rot)
    par0 = sm.params_for_design(d, radius_tool=0.0)
    A, w = sm.equilibrium(rd, par0, o, R, P, sm.ReferenceLoads(f))
    ok_ref = sm.feasible(A, w, d.tension.min, d.tension.max)
    P_S = P + [d.scaffold.length, 0, 0]
    ok_ours = cyclopt.feasible(d, P_S, np.tile(np.eye(3), (40, 1, 1)), f, method="numpy")
    assert 0 < ok_ref.sum() < 40 and np.array_equal(ok_ref, ok_ours)
    t_ref = sm.tensions(A, w, d.tension.min, d.tension.max)
    t_ours = cyclopt.tensions(d, P_S, np.tile(np.eye(3), (40, 1, 1)), f, objective="l1")
    assert np.array_equal(np.isnan(t_ref[:, 0]), np.isnan(t_ours[:, 0]))
    both = ~np.isnan(t_ref[:, 0])
    assert np.allclose(t_ref[both].sum(axis=1), t_ours[both].sum(axis=1), atol=1e-6)


def test_tilted_moment_differs_by_the_rotation_of_the_attachment_vector():
    """(a × û) − ((R a) × û) = ((I − R) a) × û, column by column, with û the same."""
    rng = np.random.default_rng(5)
    d = _shared(random_design(rng, curved=True))
    conv = sm.from_design(d)
    rd, par = conv.design, sm.params_for_design(d)
    P = np.array([-0.02, 0.0, 0.0]) + rng.normal(0, 0.005, (30, 3))
    alpha = np.radians(rng.uniform(-35, 35, (30, 2)))
    o, R = sm.tool_poses(rd, P, alpha)
    A_ref, _ = sm.equilibrium(rd, par, o, R, P, None)
    A_rot, _ = sm.equilibrium(rd, par, o, R, P, None, sm.Variant(moments="rotated"))
    assert np.array_equal(A_ref[:, :3], A_rot[:, :3])
    a = np.stack([rd.a_x, par.radius_tool * np.cos(rd.e), par.radius_tool * np.sin(rd.e)], axis=1)
    u = np.swapaxes(A_ref[:, :3], 1, 2)
    delta = np.cross(a[None] - np.einsum("njk,ik->nij", R, a), u)
    assert np.allclose(A_ref[:, 3:5] - A_rot[:, 3:5], np.swapaxes(delta[..., 1:3], 1, 2), atol=1e-15)
    # The difference is real at these tilts: up to the moment arm times the tilt.
    assert np.max(np.abs(delta)) > 0.005


def test_closed_form_structure_matrix_on_the_axis():
    d, rd = _standard()
    par = sm.params_for_design(d, radius_tool=0.0)
    alpha = _tilt_grid()
    P = np.tile(cyclopt.home_pose(d)[0] - [L_S, 0, 0], (alpha.shape[0], 1))
    o, R = sm.tool_poses(rd, P, alpha)
    A_ref, _ = sm.equilibrium(rd, par, o, R, P, None)
    A_ours, _ = sm.equilibrium(rd, par, o, R, P, None, sm.Variant(moments="rotated", load="true", attach_radius=0.0, rows="tool"))
    assert np.allclose(A_ref, _closed_form(rd, P, alpha, "reference"), atol=1e-14)
    assert np.allclose(A_ours, _closed_form(rd, P, alpha, "ours"), atol=1e-14)


def test_interval_test_agrees_with_the_lp_where_a5_is_regular():
    rng = np.random.default_rng(11)
    d = _shared(random_design(rng, curved=True))
    rd, par = sm.from_design(d).design, sm.params_for_design(d, forces=[(0.0, 0.0, -0.1)])
    P = np.array([-0.02, 0.0, 0.0]) + rng.normal(0, 0.01, (300, 3))
    alpha = np.radians(rng.uniform(-30, 30, (300, 2)))
    o, R = sm.tool_poses(rd, P, alpha)
    A, w = sm.equilibrium(rd, par, o, R, P, sm.ReferenceLoads(np.tile([0.0, 0.0, -0.1], (300, 1))))
    regular = np.linalg.cond(A[:, :, :5]) < 1e8
    interval = sm.feasible(A, w, 1.0, 60.0)
    lp = sm.feasible(A, w, 1.0, 60.0, method="lp")
    assert regular.sum() > 250 and 0 < interval[regular].sum() < regular.sum()
    assert np.array_equal(interval[regular], lp[regular])
    assert np.array_equal(lp, _lp_feasible(A, w))


def test_singular_a5_is_infeasible_even_where_the_lp_is_not():
    """No rank test: columns 1-5 dependent (tendon 5 = tendon 4) gives NaN in the
    reference, counted infeasible, though tensions exist."""
    A = np.zeros((1, 5, 6))
    A[0, :, :] = np.array([[1, 0, 0, 0, 0, -1], [0, 1, 0, 0, 0, -1], [0, 0, 1, 0, 0, -1],
                           [0, 0, 0, 1, 1, -2], [0, 0, 0, 0, 0, 0]], dtype=float)
    A[0, 4, 5] = 1.0
    A[0, 4, 0] = -1.0  # rank 5 with column 6, but columns 1-5 have rank 4
    t = np.array([2.0, 2.0, 2.0, 3.0, 3.0, 2.0])
    w = -(A[0] @ t)[None]
    assert np.linalg.matrix_rank(A[0, :, :5]) == 4 and _lp_feasible(A, w)[0]
    assert not sm.feasible(A, w, 1.0, 60.0)[0]


def test_load_moment_is_f_cross_r_ee_unrotated():
    d, rd = _standard()
    par = sm.params_for_design(d)
    P = np.array([[-0.01, 0.0, 0.0]])
    o, R = sm.tool_poses(rd, P, np.radians([[20.0, 10.0]]))
    f = np.array([[0.0, 0.0, -0.1]])
    _, w = sm.equilibrium(rd, par, o, R, P, sm.ReferenceLoads(f))
    # f × (r_ee, 0, 0) = (0, f_z r_ee, −f_y r_ee): the y row is −0.1 r_ee, the z row 0.
    assert np.allclose(w[0], [0.0, 0.0, -0.1, -0.1 * rd.r_ee_x, 0.0])
    _, w_true = sm.equilibrium(rd, par, o, R, P, sm.ReferenceLoads(f), sm.Variant(load="true"))
    assert np.allclose(w_true[0, 3:], np.cross(P[0] - o[0], f[0])[1:])


# -- geometry, tiers ----------------------------------------------------------------------

def test_geometric_checks_give_the_flat_value():
    d, rd = _standard()
    par = sm.params_for_design(d)
    assert sm.geometry_failures(rd) == []
    crossed = sm.ReferenceDesign(rd.e, rd.a_x, rd.B_x[::-1].copy(), rd.r_ee_x)
    assert any("crossing" in f for f in sm.geometry_failures(crossed))
    ev = sm.evaluate(crossed, par, np.zeros((3, 3)), np.zeros((3, 2)))
    assert ev.objective == sm.TIER_GEOMETRY and ev.uncovered is None
    short = sm.ReferenceDesign(rd.e, rd.a_x, rd.B_x, 0.05)
    assert any("tip" in f for f in sm.geometry_failures(short))
    span = sm.ReferenceDesign(rd.e, rd.a_x, np.array([-0.02] * 3 + [-0.03] * 3), rd.r_ee_x)
    assert any("span" in f for f in sm.geometry_failures(span))


def test_tier2_grid_size_and_objective():
    d, rd = _standard()
    par = sm.params_for_design(d)
    from cyclopt.seedmodel.model import tier2_grid

    G = tier2_grid(rd, par)
    c = rd.B_x - rd.a_x  # −70 … −70 mm and −10 … : span 60 mm / 10 mm steps → 7 x values
    nx = int(round((c.max() - c.min()) / 0.01)) + 1
    disc = sum(1 for i in range(-5, 6) for j in range(-5, 6) if i * i + j * j <= 25)
    assert disc == 81 and G.shape == (nx * disc, 3)
    p0 = cyclopt.home_pose(d)[0] - [L_S, 0, 0]
    ev = sm.evaluate(rd, par, p0[None], np.zeros((1, 2)))
    assert ev.tier == 2 and ev.objective == ev.tier2 / 1000 and 0 < ev.tier2 <= G.shape[0]


# -- files and conversions ----------------------------------------------------------------

@pytest.mark.parametrize("curved,n", [(False, 6), (True, 6), (True, 8)])
def test_design_vector_text_round_trip(curved, n):
    rng = np.random.default_rng(n + curved)
    d = _shared(random_design(rng, n_tendons=n, curved=curved))
    rd = sm.from_design(d).design
    text = sm.format_design_vector(rd)
    assert text.startswith("eaB = [") and text.count(";") == sm.vector_length(n, curved)
    back = sm.parse_design_vector(text, n, curved)
    assert np.array_equal(back.vector(), rd.vector())
    # The logs' multi-line form reads the same.
    multi = "best:\neaB = [\n" + ";\n".join(repr(float(x)) for x in rd.vector()) + "];\n"
    assert np.array_equal(sm.parse_design_vector(multi, n, curved).vector(), rd.vector())


@pytest.mark.parametrize("curved", [False, True])
def test_design_conversion_round_trip(curved):
    rng = np.random.default_rng(21)
    for _ in range(5):
        d = _shared(random_design(rng, curved=curved))
        conv = sm.from_design(d)
        par = sm.params_for_design(d)
        back = sm.to_design(conv.design, par, origin_x=conv.origin_x)
        assert np.allclose(back.design.attach, d.attach, atol=1e-15)
        assert np.allclose(back.design.feed_x, d.feed_x, atol=1e-15)
        assert np.allclose([back.design.tool.length, back.design.tool.bend_at or 0, back.design.tool.bend_y,
                            back.design.tool.bend_z],
                           [d.tool.length, d.tool.bend_at or 0, d.tool.bend_y, d.tool.bend_z], atol=1e-12)
        assert any("radius 0" in a for a in back.approximations)
        if curved:
            # The distal direction (so the tip) is kept: same tip from the same tool pose.
            from cyclopt.kinematics import bend_rotation

            g = sm.rot_zy([conv.design.gamma_y, conv.design.gamma_z])[:, 0]
            assert np.allclose(g, bend_rotation(d.tool)[:, 0], atol=1e-12)
            assert bool(back.approximations[1:]) == (d.tool.bend_y != 0 and d.tool.bend_z != 0)


def _write_files(tmp_path, d, rd, P, alpha, forces=None, file_forces=((0.0, 0.0, 0.0),), radius_tool=0.0):
    par = sm.params_for_design(d, forces=file_forces, radius_tool=radius_tool)
    (tmp_path / "input.txt").write_text(sm.format_params(par) + "OPTIMIZATION_PARAM\nnum_runs 10\n")
    sm.write_design_vector(rd, tmp_path / "eab.txt")
    sm.write_task_file(sm.ReferenceTask(3 if forces is not None else 2, P, alpha, forces), tmp_path / "task.txt")
    return par


def _cli(tmp_path):
    r = runner.invoke(app, ["evaluate", "--model", "seed-reference", "--params", str(tmp_path / "input.txt"),
                            "--design-vector", str(tmp_path / "eab.txt"), str(tmp_path / "task.txt"), "--json",
                            "--step-mm", "6"])
    assert r.exit_code == 0, r.output

    def no_constants(name):
        raise AssertionError(f"non-strict JSON token {name}")

    return json.loads(r.stdout, parse_constant=no_constants)


def test_cli_zero_tilt_both_models_agree(tmp_path):
    d, rd = _standard()
    rng = np.random.default_rng(2)
    P = cyclopt.home_pose(d)[0] - [L_S, 0, 0] + rng.normal(0, 0.01, (25, 3))
    f = np.column_stack([rng.normal(0, 3.0, 25), np.zeros(25), np.zeros(25)])
    _write_files(tmp_path, d, rd, P, np.zeros((25, 2)), forces=f)
    out = _cli(tmp_path)
    # By hand: the closed-form matrices at R = I (the two forms coincide) and the loads [f; 0; 0].
    A = _closed_form(rd, P, np.zeros((25, 2)), "reference")
    w = np.column_stack([f, np.zeros((25, 2))])
    expected = int((~_lp_feasible(A, w)).sum())
    assert 0 < expected < 25
    ref, ours = out["reference"], out["ours"]
    assert ref["uncovered"] == expected and ref["n_samples"] == 25 and ref["objective"] == -expected / 25
    assert ours["coverage"] == pytest.approx(1 - expected / 25)
    assert ours["approximations"] == []  # radius_tool 0 in the parameter file: nothing approximated


def test_cli_tilted_models_differ_by_the_closed_form(tmp_path):
    d, rd = _standard()
    alpha = _tilt_grid()
    P = np.tile(cyclopt.home_pose(d)[0] - [L_S, 0, 0], (alpha.shape[0], 1))
    _write_files(tmp_path, d, rd, P, alpha)
    out = _cli(tmp_path)
    w = np.zeros((alpha.shape[0], 5))
    ref_ok = _lp_feasible(_closed_form(rd, P, alpha, "reference"), w)
    ours_ok = _lp_feasible(_closed_form(rd, P, alpha, "ours"), w)
    assert (ref_ok != ours_ok).sum() >= 5  # the frame error changes verdicts at these tilts
    assert out["reference"]["uncovered"] == int((~ref_ok).sum())
    assert out["ours"]["coverage"] == pytest.approx(ours_ok.mean())
    assert out["reference"]["tier2_count"] is None and out["ours"]["min_margin"] is None  # −inf → null


def test_cli_text_output_and_errors(tmp_path):
    d, rd = _standard()
    P = cyclopt.home_pose(d)[0][None] - [L_S, 0, 0]
    _write_files(tmp_path, d, rd, P, np.zeros((1, 2)))
    r = runner.invoke(app, ["evaluate", "--model", "seed-reference", "--params", str(tmp_path / "input.txt"),
                            "--design-vector", str(tmp_path / "eab.txt"), str(tmp_path / "task.txt"),
                            "--step-mm", "6", "--save-design", str(tmp_path / "ours.json")])
    assert r.exit_code == 0 and "tier 2" in r.output and "ours" in r.output
    from cyclopt.design import load_design

    ours = load_design(tmp_path / "ours.json")  # the converted design, ours, SI
    assert np.allclose(ours.attach, d.attach - d.attach.min()) and np.allclose(ours.feed_x, d.feed_x)
    (tmp_path / "eab.txt").write_text("eaB = [1; 2; 3];\n")
    r = runner.invoke(app, ["evaluate", "--model", "seed-reference", "--params", str(tmp_path / "input.txt"),
                            "--design-vector", str(tmp_path / "eab.txt"), str(tmp_path / "task.txt")])
    assert r.exit_code == 2 and "eab.txt, line 1: eaB has 3 entries" in r.output
    r = runner.invoke(app, ["evaluate", "--model", "seed-reference", str(tmp_path / "task.txt")])
    assert r.exit_code == 2 and "--params" in r.output


GOOD = """CYCLOPS_PARAM
radius_tool 1.75
radius_scaffold 27.36
length_scaffold 60
num_tendons 6
curved_tool 1
min_tension 1
max_tension 60
external_wrench 0 0 0 0 0 0
end_effector_force_vectors 2
0 0 -0.1
0.1 0 0
angle_lower_limit 60
angle_upper_limit 300
OPTIMIZATION_PARAM
num_runs 10
pso_population_size 1000
"""


def test_params_reader(tmp_path):
    f = tmp_path / "input.txt"
    f.write_text(GOOD)
    p = sm.read_params(f)
    assert p.radius_scaffold == pytest.approx(0.02736) and p.length_scaffold == pytest.approx(0.06)
    assert p.curved and p.num_tendons == 6 and p.force_array.shape == (2, 3)
    assert p.extra["angle_upper_limit"][0] == pytest.approx(np.radians(300))


@pytest.mark.parametrize("edit,message", [
    (("radius_tool 1.75", "radius_tool 1.75\nfoo 3"), "line 3: unknown key 'foo'"),
    (("min_tension 1", "min_tension one"), "line 7: min_tension: 'one' is not a number"),
    (("0.1 0 0\n", "0.1 0\n"), "line 12: end-effector force: expected 3 numbers"),
    (("num_tendons 6\n", ""), "missing required key num_tendons"),
    (("max_tension 60", "max_tension 60\nmax_tension 70"), "line 9: max_tension appears twice (first on line 8)"),
    (("CYCLOPS_PARAM\n", ""), "line 1: 'radius_tool' before any block"),
    (("curved_tool 1", "curved_tool 2"), "line 6: curved_tool: 0 (straight) or 1"),
    (("external_wrench 0 0 0 0 0 0", "external_wrench 0 0 0"), "line 9: external_wrench: expected 6 number(s)"),
])
def test_params_reader_errors(tmp_path, edit, message):
    f = tmp_path / "input.txt"
    f.write_text(GOOD.replace(*edit, 1))
    with pytest.raises(DataFormatError) as exc:
        sm.read_params(f)
    assert str(f) in str(exc.value) and message in str(exc.value)


@pytest.mark.parametrize("text,message", [
    ("TP_TYPE 4\n1 2 3\n", "line 1: expected 'TP_TYPE 1', 'TP_TYPE 2' or 'TP_TYPE 3'"),
    ("TP_TYPE 2\n1 2 3 0 0\n1 2 3 0\n", "line 3: TP_TYPE 2 lines hold 5 numbers"),
    ("TP_TYPE 1\n1 x 3\n", "line 2: column 2 (y (mm)): 'x' is not a number"),
    ("TP_TYPE 3\n", "no samples"),
])
def test_task_file_reader_errors(tmp_path, text, message):
    f = tmp_path / "tp.txt"
    f.write_text(text)
    with pytest.raises(DataFormatError) as exc:
        sm.read_task_file(f)
    assert message in str(exc.value)


def test_task_file_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    t = sm.ReferenceTask(3, rng.normal(size=(7, 3)) * 0.01, rng.normal(size=(7, 2)), rng.normal(size=(7, 3)))
    sm.write_task_file(t, tmp_path / "tp.txt")
    back = sm.read_task_file(tmp_path / "tp.txt")
    assert back.tp_type == 3 and np.allclose(back.positions, t.positions, rtol=1e-15, atol=0)
    assert np.array_equal(back.angles, t.angles) and np.array_equal(back.forces, t.forces)


# -- the ladder (bench/seedladder.py) and its report table -----------------------------------

def _bench_ladder():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "bench" / "seedladder.py"
    spec = importlib.util.spec_from_file_location("seedladder_bench", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("curved", [False, True])
def test_ladder_starts_at_the_reference_and_ends_at_ours(curved):
    """Step 0 is the reference model's own coverage; with every physics switch (step 6) the
    hybrid reproduces our evaluation's coverage exactly (step 7)."""
    from cyclopt.data.taskspace import Track
    from cyclopt.problem import DesignProblem, DesignSpace, ObjectiveOptions
    from cyclopt.rotations import matrix_from_yaw_pitch_roll

    bench = _bench_ladder()
    d = cyclopt.standard_design(tool_length=0.1, **({"bend_at": 0.07, "bend_y": 0.25} if curved else {}))
    rng = np.random.default_rng(4)
    p0, R0 = cyclopt.home_pose(d)
    k = 80
    P = p0 + rng.normal(0, 0.006, (k, 3))
    R = matrix_from_yaw_pitch_roll(rng.normal(0, 0.2, (k, 3))) @ R0
    F = rng.normal(0, 0.4, (k, 3))
    track = Track(np.arange(k, dtype=float), P, R, F)
    options = ObjectiveOptions(grid_step=0.006, origin="coverage", method="numpy", dexterous_yaw=0.05,
                               dexterous_pitch=0.05, orientation_step=0.05)
    problem = DesignProblem(DesignSpace.for_design(d), track, options)
    rows, conv = bench.ladder(d, track, (), True, problem)
    assert [r["step"] for r in rows] == [s for s, _ in bench.STEPS]
    rd = conv.design
    ref = sm.evaluate(rd, sm.params_for_design(d), P - [L_S, 0, 0], sm.angles_from_rotations(R), F,
                      always_tier2=True)
    assert rows[0]["coverage_pct"] == pytest.approx(100 * ref.covered.mean())
    assert rows[0]["tier2_count"] == ref.tier2
    assert rows[6]["coverage_pct"] == pytest.approx(rows[7]["coverage_pct"])
    assert rows[7]["area_cm2"] is not None and rows[0]["area_cm2"] is None
    # The frame error matters here: some step changes the coverage.
    assert len({round(r["coverage_pct"], 6) for r in rows}) > 1


def test_report_renders_the_ladder_file(tmp_path):
    from cyclopt.report.seedladder import LadderError, ladder_section_html, load_ladder

    bench = _bench_ladder()
    steps = [{"step": s, "what": w} for s, w in bench.STEPS]
    row = {"instrument": "left", "case": "c", "design": "standard",
           "steps": [{"step": s, "coverage_pct": 10.0 * i, "tier2_count": i if i < 7 else None,
                      "area_cm2": 1.5 if i == 7 else None, "checks_failed": ["span"] if i == 0 else []}
                     for i, (s, _) in enumerate(bench.STEPS)]}
    f = tmp_path / "seedladder.json"
    f.write_text(json.dumps({"schema": "cyclopt-seedladder", "version": 1, "synthetic": True, "steps": steps,
                             "rows": [row]}))
    text = ladder_section_html(load_ladder(f))
    assert 'id="seed-ladder"' in text and "70.0 %" in text and "1.50 cm²" in text and "synthetic" in text
    f.write_text(json.dumps({"schema": "cyclopt-seedladder", "version": 1, "synthetic": True, "steps": steps,
                             "rows": [{**row, "steps": row["steps"][:3]}]}))
    with pytest.raises(LadderError, match=r"rows\[0\]\.steps: 3 entries"):
        load_ladder(f)


def test_cli_geometry_failure_and_no_counterpart_in_ours(tmp_path):
    """Bend 5 mm from the reference point, attachments at 10 mm: the reference scores −1.5
    (no coverage computed: null), and our design JSON cannot hold an attachment beyond the bend."""
    d = cyclopt.standard_design(bend_at=0.07, bend_y=0.3)
    rd = sm.ReferenceDesign.from_vector([1.57, 3.66, 5.76] * 2 + [10.0] * 3 + [-10.0] * 3 + [-10.0, -70.0, 60.0,
                                        0.3, 0.0, 5.0], 6, True)
    P = np.array([[0.02, 0.0, 0.0]])
    _write_files(tmp_path, d, rd, P, np.zeros((1, 2)))
    out = _cli(tmp_path)
    assert out["reference"]["objective"] == -1.5 and out["reference"]["uncovered"] is None
    assert any("5 mm" in f for f in out["reference"]["geometry_failures"])
    assert out["ours"] is None and "lies beyond the bend" in out["ours_error"]
