"""The objective's fused workspace count (``counts_loop``) against the per-position loop, both modes."""

from __future__ import annotations

import numpy as np
import pytest

import cyclopt
from cyclopt.problem.esd import default_esd_problem
from cyclopt.study.build import as_space_design
from cyclopt.workspace._numba_loops import counts_loop, positions_loop
from cyclopt.workspace.evaluate import _NUMBA_CHUNK


@pytest.mark.parametrize("instrument, case", [("left", "single"), ("right", "double")])
def test_counts_equal_the_per_position_loop_in_both_modes(instrument, case):
    p = default_esd_problem(instrument, case)
    x0 = p.space.from_design(as_space_design(cyclopt.standard_design(), p.space))
    rng = np.random.default_rng(0)
    seen = 0
    for j in range(40):
        x = np.clip(x0 + (0.0 if j == 0 else rng.normal(0.0, 0.004, x0.size)), p.space.lower, p.space.upper)
        _, (g, _, _, kernel) = p._fast_violations(x)
        WF, WT, wf, wm = p._ws_arrays
        tail = (float(g["R_s"]), float(g["L_s"]), float(np.max(g["attach"])), _NUMBA_CHUNK)
        args = (*kernel, p._plane, p._O, WF, WT, wf, wm)
        n_all = int((positions_loop(*args, False, False, True, *tail)[0] >= 0).sum())
        n_any = int((positions_loop(*args, True, False, True, *tail)[0] >= 0).sum())
        assert counts_loop(*args, True, True, *tail) == (n_all, n_any)
        assert counts_loop(*args, True, False, *tail) == (n_all, 0)
        assert counts_loop(*args, False, True, *tail) == (0, n_any)
        seen += n_any > n_all > 0
    assert seen >= 10  # designs whose two counts differ and are not zero
