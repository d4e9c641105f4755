
import numpy as np
import pytest
from hypothesis import given, strategies as st

import cyclopt
from cyclopt.design import Design, DesignError, load_design, save_design


def _std():
    return cyclopt.standard_design().to_dict()


@pytest.mark.parametrize("mutate,field", [
    (lambda d: d.update(tendons=d["tendons"][:5]), "tendons"),
    (lambda d: d["scaffold"].update(radius=-0.01), "scaffold.radius"),
    (lambda d: d["tool"].update(length=-0.1), "tool.length"),
    (lambda d: d["tendons"][2].update(attach=0.2), "tendons[2].attach"),
    (lambda d: d["tension"].update(min=60.0, max=1.0), "tension"),
    (lambda d: d["tendons"][1].update(theta=float("nan")), "tendons[1].theta"),
    (lambda d: d["scaffold"].update(colour="red"), "scaffold.colour"),
    (lambda d: d["scaffold"].update(radius=35.0), "millimetres"),
])
def test_validation_names_the_field(mutate, field):
    d = _std()
    mutate(d)
    with pytest.raises(DesignError, match=field.replace("[", r"\[").replace("]", r"\]")):
        Design.from_dict(d)


def test_attachment_beyond_bend():
    d = _std()
    d["tool"].update(bend_at=0.05, bend_y=0.3)
    with pytest.raises(DesignError, match=r"tendons\[0\].attach.*bend"):
        Design.from_dict(d)


@given(st.integers(0, 2**32 - 1), st.integers(6, 9), st.booleans())
def test_json_round_trip_exact(seed, n, curved):
    d = cyclopt.random_design(seed, n, curved)
    assert Design.from_json(d.to_json()) == d


def test_file_round_trip_and_bad_json(tmp_path):
    d = cyclopt.random_design(1, 7, True)
    p = save_design(d, tmp_path / "d.json")
    assert load_design(p) == d
    bad = tmp_path / "bad.json"
    bad.write_text('{"scaffold": {"radius": 0.03,\n "length": }}')
    with pytest.raises(DesignError, match=r"bad.json: line 2"):
        load_design(bad)


def test_random_design_reproducible():
    assert cyclopt.random_design(5, 8, True) == cyclopt.random_design(5, 8, True)


def test_standard_design_layout():
    d = cyclopt.standard_design(x_front=0.08, l_entry=0.05, p_front=0.06, l_att=0.03)
    assert np.allclose(d.feed_x, [0.08] * 3 + [0.03] * 3)
    assert np.allclose(d.attach, [0.06] * 3 + [0.03] * 3)
    assert np.allclose(np.rad2deg(d.theta[:3]), [90, 210, 330])
