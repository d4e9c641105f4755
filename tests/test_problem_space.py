"""DesignSpace: vector layout, bounds, fixing/freeing, round trips, periodic θ."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

import cyclopt
from cyclopt.manufacturing import DEFAULT_RULES
from cyclopt.problem import DesignSpace

CURVATURES = ("straight", "single", "double")


@pytest.mark.parametrize("n", [6, 7, 8])
@pytest.mark.parametrize("curvature", CURVATURES)
def test_vector_length_follows_the_seed(n, curvature):
    space = DesignSpace(n_tendons=n, curvature=curvature)
    c = 0 if curvature == "straight" else 1
    assert space.seed_dim == 15 + 3 * (n - 6) + 3 * c
    # single curvature fixes ξ_z = 0: one fewer free number
    assert space.dim == space.seed_dim - (1 if curvature == "single" else 0)
    names = space.names
    assert len(names) == len(set(names)) == space.dim
    assert names[:6] == tuple(f"theta_{i}" for i in range(1, 7))
    assert names[6:12] == tuple(f"p_{i}" for i in range(1, 7))
    assert names[12:15] == ("x_front", "x_back", "L_tool")
    for i in range(7, n + 1):
        k = 15 + 3 * (i - 7)
        assert names[k:k + 3] == (f"theta_{i}", f"p_{i}", f"x_{i}")
    if curvature == "double":
        assert names[-3:] == ("xi_y", "xi_z", "a_L")
    if curvature == "single":
        assert names[-2:] == ("xi_y", "a_L") and "xi_z" not in names
    assert space.periodic.sum() == n
    assert all(name.startswith("theta_") for name, p in zip(names, space.periodic) if p)
    assert np.all(space.lower < space.upper)


@pytest.mark.parametrize("n", [6, 7, 8])
@pytest.mark.parametrize("curvature", CURVATURES)
def test_round_trip_vector_design_vector_is_exact(n, curvature):
    space = DesignSpace(n_tendons=n, curvature=curvature)
    rng = np.random.default_rng(n)
    for x in space.random(rng, 20):
        # make x buildable: attachments before the bend, bend before the tip
        v = dict(zip(space.names, x))
        L = v["L_tool"]
        limit = L
        if space.curved:
            v["a_L"] = 0.7 * L
            limit = v["a_L"]
        for i in range(1, n + 1):
            v[f"p_{i}"] = min(v[f"p_{i}"], limit)
        x = np.array([v[k] for k in space.names])
        d = space.to_design(x)
        assert d.n_tendons == n and d.tool.curved == space.curved
        back = space.from_design(d)
        assert np.array_equal(back, x)  # exact, not approximately
        assert space.to_design(back) == d


@pytest.mark.parametrize("n", [6, 8])
@pytest.mark.parametrize("curved", [False, True])
def test_round_trip_design_vector_design_is_exact(n, curved):
    for seed in range(5):
        d = cyclopt.random_design(seed, n, curved)
        space = DesignSpace.for_design(d)
        assert space.feed == "per_tendon"  # random designs do not share feeding x
        assert space.to_design(space.from_design(d)) == d


def test_standard_design_round_trip_with_shared_feeding():
    d = cyclopt.standard_design()
    space = DesignSpace.for_design(d)
    assert space.feed == "shared" and space.dim == 15
    x = space.from_design(d)
    v = dict(zip(space.names, x))
    assert v["x_front"] == 0.09 and v["x_back"] == pytest.approx(0.03)
    assert space.to_design(x) == d


def test_mapping_follows_model_md():
    space = DesignSpace(n_tendons=7, curvature="double", free=("R_s",))
    v = {name: 0.0 for name in space.names}
    v.update({f"theta_{i}": 0.1 * i for i in range(1, 8)})
    v.update({f"p_{i}": 0.005 * i for i in range(1, 8)})
    v.update(x_front=0.09, x_back=0.04, x_7=0.05, L_tool=0.1, xi_y=0.2, xi_z=-0.3, a_L=0.07, R_s=0.03)
    d = space.to_design(np.array([v[k] for k in space.names]))
    assert d.feed_x.tolist() == [0.09] * 3 + [0.04] * 3 + [0.05]
    assert d.attach.tolist() == [0.005 * i for i in range(1, 8)]
    assert d.theta.tolist() == [0.1 * i for i in range(1, 8)]
    assert (d.tool.bend_y, d.tool.bend_z, d.tool.bend_at, d.tool.length) == (0.2, -0.3, 0.07, 0.1)
    assert d.scaffold.radius == 0.03 and d.scaffold.length == 0.10
    assert (d.tension.min, d.tension.max) == (1.0, 60.0)


def test_theta_is_wrapped_and_periodic():
    space = DesignSpace()
    d0 = cyclopt.standard_design()
    x = space.from_design(d0)
    shifted = x.copy()
    shifted[:6] += 2 * math.pi * np.array([1, -1, 2, -3, 0, 1])
    d = space.to_design(shifted)
    assert np.all((d.theta >= 0) & (d.theta < 2 * math.pi))
    np.testing.assert_allclose(d.theta, d0.theta, atol=1e-12)
    np.testing.assert_allclose(space.wrap(shifted), x, atol=1e-12)
    # from_design wraps a design's angles into [0, 2π)
    neg = d0.model_copy(update={"tendons": tuple(t.model_copy(update={"theta": t.theta - 2 * math.pi})
                                                for t in d0.tendons)})
    xn = space.from_design(neg)
    assert np.all((xn[:6] >= 0) & (xn[:6] < 2 * math.pi))
    np.testing.assert_allclose(xn, x, atol=1e-12)


def test_fix_and_free_change_the_length():
    base = DesignSpace(curvature="double")
    fixed = DesignSpace(curvature="double", fixed={"L_tool": 0.1, "theta_1": 1.0})
    assert fixed.dim == base.dim - 2 and "L_tool" not in fixed.names
    x = fixed.center()
    d = fixed.to_design(x)
    assert d.tool.length == 0.1 and d.tendons[0].theta == 1.0
    assert np.array_equal(fixed.from_design(d), x)
    free = DesignSpace(curvature="double", free=("R_s", "L_s"))
    assert free.dim == base.dim + 2 and free.names[-2:] == ("R_s", "L_s")
    lo, hi = free.lower[free.index("R_s")], free.upper[free.index("R_s")]
    assert (lo, hi) == (0.0175, 0.035)  # from the 70 mm bowel
    per = DesignSpace(feed="per_tendon")
    assert per.dim == 19 and per.names[12:18] == tuple(f"x_{i}" for i in range(1, 7))


def test_bounds_come_from_scaffold_and_tool():
    space = DesignSpace(curvature="double", bowel_diameter=0.06, scaffold_length=0.12,
                        tool_length=(0.05, 0.14), bend_angle=0.5)
    b = dict(zip(space.names, space.bounds_array.tolist()))
    # feeding x within the printable band of the default manufacturing rules (6.58 mm from either end)
    e = DEFAULT_RULES.edge_margin
    assert b["x_front"] == pytest.approx([e, 0.12 - e]) and b["x_back"] == pytest.approx([e, 0.12 - e])
    assert 6.5e-3 < e < 6.6e-3
    seed_space = DesignSpace(scaffold_length=0.12, printable=None)  # the seed's [0, L_s]
    assert seed_space.bounds_array[seed_space.index("x_front")].tolist() == [0.0, 0.12]
    with pytest.raises(ValueError, match="no printable band"):
        DesignSpace(scaffold_length=0.012)
    assert b["L_tool"] == [0.05, 0.14] and b["p_3"] == [0.0, 0.14] and b["a_L"] == [0.0, 0.14]
    assert b["xi_y"] == [-0.5, 0.5] and b["theta_2"] == [0.0, 2 * math.pi]
    assert space.to_design(space.center()).scaffold.radius == 0.03
    custom = DesignSpace(bounds={"L_tool": (0.08, 0.09)})
    assert custom.bounds_array[custom.index("L_tool")].tolist() == [0.08, 0.09]


def test_bad_configuration_names_the_field():
    with pytest.raises(ValidationError, match="unknown parameter 'L_toool'"):
        DesignSpace(fixed={"L_toool": 0.1})
    with pytest.raises(ValidationError, match="unknown extra parameter"):
        DesignSpace(free=("theta_9",))
    with pytest.raises(ValidationError, match="lower < upper"):
        DesignSpace(bounds={"L_tool": (0.1, 0.05)})
    with pytest.raises(ValidationError):
        DesignSpace(n_tendons=5)
    with pytest.raises(ValidationError, match="Extra inputs"):
        DesignSpace(tendons=6)
    with pytest.raises(ValueError, match="shape"):
        DesignSpace().to_design(np.zeros(3))


def test_from_design_refuses_designs_of_another_space():
    space = DesignSpace(curvature="double")
    with pytest.raises(ValueError, match="straight"):
        space.from_design(cyclopt.standard_design())
    with pytest.raises(ValueError, match="tendons"):
        DesignSpace(n_tendons=7).from_design(cyclopt.standard_design())
    with pytest.raises(ValueError, match="feed at different x"):
        DesignSpace().from_design(cyclopt.random_design(0))
    with pytest.raises(ValueError, match="R_s"):
        DesignSpace(bowel_diameter=0.06).from_design(cyclopt.standard_design())


@settings(max_examples=50, deadline=None)
@given(st.integers(6, 8), st.sampled_from(CURVATURES), st.integers(0, 2**32 - 1))
def test_random_is_reproducible_and_in_bounds(n, curvature, seed):
    space = DesignSpace(n_tendons=n, curvature=curvature)
    a = space.random(seed, 5)
    assert np.array_equal(a, space.random(np.random.default_rng(seed), 5))
    assert np.all(a >= space.lower) and np.all(a <= space.upper)


def test_shared_attachment_per_triad_round_trips_refuses_unshared_and_evaluates_alike():
    from cyclopt.problem import DesignProblem
    from cyclopt.study.esd import default_esd_problem

    d = cyclopt.standard_design()  # one attachment point per triad
    sp = DesignSpace(attach="shared", scaffold_radius=d.scaffold.radius)
    assert [n for n in sp.names if n.startswith("p_")] == ["p_front", "p_back"]
    assert sp.dim == DesignSpace(scaffold_radius=d.scaffold.radius).dim - 4
    assert sp.attach_names == ("p_front",) * 3 + ("p_back",) * 3
    assert sp.to_design(sp.from_design(d)) == d
    uneven = d.to_dict()
    uneven["tendons"][1]["attach"] += 0.001
    with pytest.raises(ValueError, match="p_front needs them shared"):
        sp.from_design(cyclopt.Design.from_dict(uneven))
    p = default_esd_problem("left", "single")
    q = DesignProblem(DesignSpace(**{**p.space.model_dump(), "attach": "shared"}), p.track, p.options)
    for x in q.space.random(np.random.default_rng(0), 30):
        a, b = q.evaluate(x), q.evaluate(x, reference=True)
        assert a.value == b.value and a.band == b.band
        arr = q.space.arrays(x)["attach"]
        assert np.all(arr[:3] == arr[0]) and np.all(arr[3:] == arr[3])
