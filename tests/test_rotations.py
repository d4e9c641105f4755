import numpy as np
import pytest
from hypothesis import given, strategies as st
from hypothesis.extra.numpy import arrays

from cyclopt import rotations as r

quat = arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(lambda q: np.linalg.norm(q) > 0.1)


@given(quat)
def test_quaternion_round_trip(q):
    q = q / np.linalg.norm(q)
    q2 = r.quaternion_from_matrix(r.matrix_from_quaternion(q))
    # the same rotation (q and -q are one); where w is not ~0 the scalar-positive one. (With w ~ 0,
    # e.g. -1e-262 as hypothesis found, the sign of w says nothing and either quaternion is right.)
    assert np.allclose(q2, q, atol=1e-9) or np.allclose(q2, -q, atol=1e-9)
    if abs(q[0]) > 1e-9:
        assert q2[0] > 0


@given(st.floats(-3.1, 3.1), st.floats(-1.55, 1.55), st.floats(-3.1, 3.1))
def test_yaw_pitch_roll_round_trip(y, p, ro):
    R = r.matrix_from_yaw_pitch_roll([y, p, ro])
    assert np.allclose(r.matrix_from_yaw_pitch_roll(r.yaw_pitch_roll_from_matrix(R)), R, atol=1e-9)


def test_multiply_matches_matrices():
    R = r.random_rotations(0, 20)
    q = r.quaternion_from_matrix(R)
    prod = r.quaternion_multiply(q[:10], q[10:])
    assert np.allclose(r.matrix_from_quaternion(prod), R[:10] @ R[10:], atol=1e-12)


def test_slerp_endpoints_and_check():
    q = r.quaternion_from_matrix(r.random_rotations(1, 2))
    assert np.allclose(r.quaternion_slerp(q[0], q[1], 0.0), q[0])
    assert np.allclose(np.abs(r.quaternion_slerp(q[0], q[1], 1.0) @ q[1]), 1.0)
    with pytest.raises(ValueError, match=r"rot\[0\]"):
        r.check_rotations(2 * np.eye(3)[None], "rot")
