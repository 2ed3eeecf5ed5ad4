"""Rotation helpers: conventions and vectorisation."""

import numpy as np
import pytest

import orient


def random_quats(n, seed=0):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    return q


def test_exp_log_roundtrip():
    rv = np.random.default_rng(1).normal(size=(100, 3))
    rv *= (np.pi * 0.9 / np.max(np.linalg.norm(rv, axis=1)))
    assert np.allclose(orient.log_quat(orient.exp_quat(rv)), rv, atol=1e-12)
    q = orient.exp_quat([0.0, 0.0, np.pi / 2])
    assert np.allclose(q, [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    assert np.allclose(orient.exp_rot(rv), orient.quat_to_matrix(orient.exp_quat(rv)), atol=1e-12)
    assert np.allclose(orient.log_rot(orient.exp_rot(rv)), rv, atol=1e-9)


def test_euler_conventions():
    q = random_quats(200)
    e = orient.quat_to_euler(q)
    assert e.shape == (200, 3)
    back = orient.euler_to_quat(e)
    assert np.allclose(orient.angle_between(q, back), 0, atol=1e-7)
    # yaw 90° (ENU, counter-clockwise from above): sensor x axis points north
    q = orient.euler_to_quat([0, 0, 90], degrees=True)
    assert np.allclose(orient.quat_rotate(q, [1, 0, 0]), [0, 1, 0], atol=1e-12)
    assert np.allclose(orient.quat_to_euler(q, degrees=True), [0, 0, 90])


def test_products_and_matrices():
    p, q = random_quats(50, 1), random_quats(50, 2)
    v = np.random.default_rng(3).normal(size=(50, 3))
    pq = orient.quat_multiply(p, q)
    assert np.allclose(orient.quat_rotate(pq, v), orient.quat_rotate(p, orient.quat_rotate(q, v)))
    R = orient.quat_to_matrix(q)
    assert np.allclose(np.einsum("nij,nj->ni", R, v), orient.quat_rotate(q, v))
    assert np.allclose(orient.matrix_to_quat(R), q)
    assert np.allclose(orient.quat_multiply(q, orient.quat_conj(q)), [1, 0, 0, 0], atol=1e-12)
    single = orient.quat_multiply(p[0], q)  # broadcasting one against many
    assert np.allclose(single[7], orient.quat_multiply(p[0], q[7]))
    assert np.allclose(orient.skew([1, 2, 3]) @ np.array([4, 5, 6]), np.cross([1, 2, 3], [4, 5, 6]))


def test_enu_ned():
    q = random_quats(20)
    assert np.allclose(orient.ned_to_enu_quat(orient.enu_to_ned_quat(q)), q)
    assert np.allclose(orient.enu_to_ned_vec([1, 2, 3]), [2, 1, -3])
    # the same body axis, expressed in either earth frame
    v = np.random.default_rng(5).normal(size=(20, 3))
    in_enu = orient.quat_rotate(q, v)
    in_ned = orient.quat_rotate(orient.enu_to_ned_quat(q), v)
    assert np.allclose(in_ned, orient.enu_to_ned_vec(in_enu))
    # identity in ENU (x east, y north, z up): in NED, x -> east, y -> north, z -> down
    q_ned = orient.enu_to_ned_quat([1.0, 0, 0, 0])
    assert q_ned[0] >= 0
    assert np.allclose(orient.quat_rotate(q_ned, np.eye(3)), [[0, 1, 0], [1, 0, 0], [0, 0, -1]], atol=1e-12)
    assert np.allclose(orient.quat_to_euler(q_ned, degrees=True)[1:], [0, 90])


def test_angle_between():
    a = orient.euler_to_quat([0, 0, 0])
    b = orient.euler_to_quat([0, 0, 30], degrees=True)
    assert np.isclose(np.degrees(orient.angle_between(a, b)), 30)
    assert np.isclose(orient.angle_between(b, -b), 0)


def test_rotation_bad_shapes():
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 4\)"):
        orient.quat_to_euler(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="rv"):
        orient.exp_quat([1.0, 2.0])
    with pytest.raises(ValueError, match="rows"):
        orient.quat_multiply(random_quats(3), random_quats(4))
