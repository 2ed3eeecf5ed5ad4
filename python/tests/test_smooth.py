"""Offline smoothing from Python: Ekf21.update_batch(..., smooth=True)."""

import numpy as np
import pytest

import orient


def angle_deg(q, r):
    d = np.abs(np.sum(q * r, axis=1))
    return np.degrees(2 * np.arccos(np.minimum(1.0, d)))


def test_smoothed_error_below_filtered(sim):
    rate = sim["rate"]
    f = orient.Ekf21(rate=rate).update_batch(sim["gyr"], sim["acc"], sim["mag"])
    s = orient.Ekf21(rate=rate).update_batch(sim["gyr"], sim["acc"], sim["mag"], smooth=True)
    truth = sim["truth"]["quat"]
    late = slice(int(3 * rate), None)
    ef = np.sqrt(np.mean(angle_deg(f["quat"], truth)[late] ** 2))
    es = np.sqrt(np.mean(angle_deg(s["quat"], truth)[late] ** 2))
    assert es < 0.8 * ef, (ef, es)
    assert np.array_equal(f["flags"], s["flags"])
    for k in ("quat", "euler_deg", "rate", "bias_gyr", "bias_mag"):
        assert s[k].shape == f[k].shape and np.all(np.isfinite(s[k][1:])), k


def test_smooth_leaves_the_filter_where_the_forward_pass_ends(sim):
    rate = sim["rate"]
    a, b = orient.Ekf21(rate=rate), orient.Ekf21(rate=rate)
    a.update_batch(sim["gyr"], sim["acc"], sim["mag"])
    sb = b.update_batch(sim["gyr"], sim["acc"], sim["mag"], smooth=True)
    assert np.array_equal(a.quaternion, b.quaternion)
    # the last sample has no future: smoothed = filtered there
    assert np.allclose(sb["quat"][-1], a.quaternion, atol=1e-6)


def test_smooth_bad_sizes_are_value_errors(sim):
    f = orient.Ekf21(rate=sim["rate"])
    with pytest.raises(ValueError):
        f.update_batch(sim["gyr"][:10], sim["acc"][:9], smooth=True)


def test_checkpointed_smoothing_gives_the_same_arrays(sim):
    rate = sim["rate"]
    full = orient.Ekf21(rate=rate).update_batch(sim["gyr"], sim["acc"], sim["mag"], smooth=True)
    cp = orient.Ekf21(rate=rate).update_batch(sim["gyr"], sim["acc"], sim["mag"], smooth=True,
                                              smooth_max_records=97)
    assert len(sim["gyr"]) > 10 * 97
    for k in ("quat", "euler_deg", "rate", "lin_acc", "field", "bias_gyr", "bias_mag", "flags"):
        assert np.array_equal(full[k], cp[k], equal_nan=k != "flags"), k
