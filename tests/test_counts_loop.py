"""The objective's fused workspace count (``counts_loop``) against the per-position loop, both modes."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import cyclopt
from cyclopt.study.esd import default_esd_problem
from cyclopt.study.build import as_space_design
from cyclopt.workspace._numba_loops import counts_loop, positions_loop
from cyclopt.workspace.evaluate import _NUMBA_CHUNK


@functools.lru_cache(maxsize=1)
def _legacy_task():
    """The legacy synthetic ESD task (source synthetic-esd-legacy): around its standard design the two
    counts differ at many designs; on the new default (issue 22) the standard's workspace counts are
    mostly zero near it, which would leave nothing to compare."""
    from cyclopt.data.synth import default_taskspace

    return default_taskspace(0, preset="esd-legacy")


@pytest.mark.parametrize("instrument, case", [("left", "single"), ("right", "double")])
def test_counts_equal_the_per_position_loop_in_both_modes(instrument, case):
    p = default_esd_problem(instrument, case, taskspace=_legacy_task())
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


@pytest.mark.parametrize("instrument, case", [("left", "single"), ("right", "double")])
def test_serial_twins_equal_the_parallel_loops(instrument, case):
    """Each loop's serial twin (one thread, what a run's case worker calls) returns exactly
    the parallel loop's numbers on two threads: counts, per-position values and evaluations,
    per-sample margins."""
    import numba

    from cyclopt.kernels.numba_kernel import numba_threads
    from cyclopt.workspace._numba_loops import (counts_loop_serial, loop_for, positions_loop_serial, samples_loop,
                                                samples_loop_serial)

    p = default_esd_problem(instrument, case)
    x0 = p.space.from_design(as_space_design(cyclopt.standard_design(), p.space))
    rng = np.random.default_rng(1)
    WF, WT, wf, wm = p._ws_arrays
    for j in range(12):
        x = np.clip(x0 + (0.0 if j == 0 else rng.normal(0.0, 0.004, x0.size)), p.space.lower, p.space.upper)
        _, (g, _, _, kernel) = p._fast_violations(x)
        tail = (float(g["R_s"]), float(g["L_s"]), float(np.max(g["attach"])))
        args = (*kernel, p._plane, p._O, WF, WT, wf, wm)
        with numba_threads(numba.config.NUMBA_NUM_THREADS):  # type: ignore[attr-defined]  # numba's dynamic API
            par = [counts_loop(*args, True, True, *tail, 7)]
            par += [positions_loop(*args, mode, want, True, *tail, 7) for mode in (False, True) for want in (False, True)]
            K = len(p._O)
            P, R = np.repeat(p._plane, K, axis=0), np.tile(p._O, (len(p._plane), 1, 1))
            F, T = np.zeros_like(P), np.zeros_like(P)
            par.append(samples_loop(*kernel, P, R, F, T, wf, wm, True, True, *tail))
        ser = [counts_loop_serial(*args, True, True, *tail, 7)]
        ser += [positions_loop_serial(*args, mode, want, True, *tail, 7) for mode in (False, True) for want in (False, True)]
        ser.append(samples_loop_serial(*kernel, P, R, F, T, wf, wm, True, True, *tail))
        assert par[0] == ser[0]
        for a, b in zip(par[1:5], ser[1:5]):
            np.testing.assert_array_equal(a[0], b[0])
            np.testing.assert_array_equal(a[1], b[1])
        np.testing.assert_array_equal(par[5], ser[5])
    assert loop_for(counts_loop, 1) is counts_loop_serial
    assert loop_for(samples_loop, 2) is samples_loop
