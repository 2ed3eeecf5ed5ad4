"""BROAD metrics."""

import numpy as np
import pytest

import orient


def test_errors_decomposition():
    n = 10
    ref = orient.euler_to_quat(np.tile([10.0, -20.0, 30.0], (n, 1)), degrees=True)
    # heading error only: rotate about the earth vertical
    qz = orient.euler_to_quat([0, 0, 7], degrees=True)
    e = orient.errors(orient.quat_multiply(qz, ref), ref)
    assert np.allclose(e["heading_deg"], 7) and np.allclose(e["inclination_deg"], 0, atol=1e-6)
    assert np.allclose(e["total_deg"], 7)
    # inclination error only: rotate about an earth horizontal axis
    qx = orient.euler_to_quat([4, 0, 0], degrees=True)
    e = orient.errors(orient.quat_multiply(qx, ref), ref)
    assert np.allclose(e["inclination_deg"], 4) and np.allclose(e["heading_deg"], 0, atol=1e-6)
    # sign of the quaternion does not matter
    e = orient.errors(-ref, ref)
    assert np.allclose(e["total_deg"], 0, atol=1e-6)


def test_rmse_mask_and_nan():
    ref = orient.euler_to_quat(np.zeros((4, 3)))
    est = orient.euler_to_quat(np.array([[0, 0, 1], [0, 0, 2], [0, 0, 3], [0, 0, 40]], float), degrees=True)
    ref_nan = ref.copy()
    ref_nan[1] = np.nan
    e = orient.errors(est, ref_nan)
    assert np.isnan(e["total_deg"][1])
    r = orient.rmse(e, mask=np.array([True, True, True, False]))
    assert r["n"] == 2
    assert np.isclose(r["heading_deg"], np.sqrt((1 + 9) / 2))
    r_all = orient.rmse(e)
    assert r_all["n"] == 3
    assert orient.evaluate(est, ref_nan, [1, 1, 1, 0])["n"] == 2
    with pytest.raises(ValueError):
        orient.rmse(e, mask=[True, False])
    with pytest.raises(ValueError):
        orient.errors(est, ref[:3])
