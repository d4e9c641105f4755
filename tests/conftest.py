"""Shared test set-up: hypothesis profiles and a pose sampler.

Profiles: ``ci`` (default; deterministic, ``derandomize=True``) and ``dev``
(random, more examples): ``pytest --hypothesis-profile=dev``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", derandomize=True, max_examples=50, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=300, deadline=None)
settings.load_profile("ci")


def pytest_sessionstart(session):
    """Before the xdist workers start: compile the numba kernels once, side by side, into numba's
    cache (:mod:`cyclopt.study.warm`, as a run's case workers do). In a fresh clone every worker would
    otherwise compile the same kernels itself, at the same time (about 40 s of CPU each, measured); now
    they load them. Only in the controller of a distributed run: a plain run compiles as it goes."""
    config = session.config
    if hasattr(config, "workerinput") or not config.getoption("numprocesses", None):
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from cyclopt.study.warm import PHASES, warm_in

    with ProcessPoolExecutor(max(len(p) for p in PHASES), mp_context=multiprocessing.get_context("spawn")) as pool:
        warm_in(pool)


def sample_poses(rng, design, n_poses, *, spread=0.8):
    """Random tip poses and loads around the design's home pose.

    Positions within ~``8 mm·spread`` of home, yaw/pitch/roll within ~``0.25·spread``
    rad, tip forces ~0.5 N, torques ~5 mN·m: a mix of feasible and infeasible
    poses. Returns ``positions (N,3), rotations (N,3,3), forces (N,3), torques (N,3)``.
    """
    from cyclopt.kinematics import home_pose
    from cyclopt.rotations import matrix_from_yaw_pitch_roll

    rng = np.random.default_rng(rng)
    p0, R0 = home_pose(design)
    P = p0 + rng.normal(0.0, 0.008 * spread, (n_poses, 3))
    R = matrix_from_yaw_pitch_roll(rng.normal(0.0, 0.25 * spread, (n_poses, 3))) @ R0
    F = rng.normal(0.0, 0.5, (n_poses, 3))
    T = rng.normal(0.0, 0.005, (n_poses, 3))
    return P, R, F, T


@pytest.fixture
def poses():
    return sample_poses


def jittered_design(rng, n_tendons=6, curved=False):
    """A random design near the standard one (so that many poses are feasible):
    θ, feed_x and attach jittered; tendons beyond six at random; a random bend."""
    from cyclopt.design import Design, standard_design

    rng = np.random.default_rng(rng)
    base = standard_design().to_dict()
    tendons = []
    for t in base["tendons"]:
        tendons.append({"theta": t["theta"] + rng.uniform(-0.3, 0.3),
                        "feed_x": float(np.clip(t["feed_x"] + rng.uniform(-0.01, 0.01), 0.0, 0.1)),
                        "attach": float(t["attach"] + rng.uniform(-0.01, 0.005))})
    for _ in range(n_tendons - 6):
        tendons.append({"theta": rng.uniform(0, 2 * np.pi), "feed_x": rng.uniform(0.02, 0.1),
                        "attach": rng.uniform(0.01, 0.065)})
    base["tendons"] = tendons
    if curved:
        base["tool"] = {"length": 0.10, "bend_at": 0.07, "bend_y": float(rng.uniform(-0.6, 0.6)),
                        "bend_z": float(rng.uniform(-0.6, 0.6))}
    return Design.from_dict(base)
