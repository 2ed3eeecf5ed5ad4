"""Sensors at their own rates: per-call absent sensors, batch masks, merged per-sensor streams."""

import numpy as np
import pytest

import orient


def total_rmse(q, truth, t, t0=1.0):
    e = orient.errors(q, truth)["total_deg"]
    keep = t >= t0
    return float(np.sqrt(np.mean(e[keep] ** 2)))


@pytest.fixture(scope="module")
def slow():
    return orient.simulate("slow", duration=40.0)


def test_update_with_mag_none_on_most_rows_gets_the_heading(slow):
    # The magnetometer only on every 10th row, starting at row 3: mag=None on the others is
    # "no magnetometer sample now", not a wrong heading.
    gyr, acc, mag, t = slow["gyr"], slow["acc"], slow["mag"], slow["t"]
    truth = slow["truth"]["quat"]
    f = orient.Ekf21(rate=slow["rate"])
    q = np.empty((len(t), 4))
    for i in range(len(t)):
        f.update(gyr[i], acc[i], mag[i] if i % 10 == 3 else None, dt=0.0 if i == 0 else t[i] - t[i - 1])
        q[i] = f.quaternion
    lock = orient.Ekf21(rate=slow["rate"]).update_batch(gyr, acc, mag, t)["quat"]
    e_sparse, e_lock = total_rmse(q, truth, t), total_rmse(lock, truth, t)
    print(f"mag on every 10th row via update(..., None): {e_sparse:.3f}° (lock-step {e_lock:.3f}°)")
    assert e_sparse < e_lock + 0.2
    head = orient.errors(q, truth)["heading_deg"]
    assert np.all(np.abs(head[t >= 1.0]) < 5.0)


def test_batch_masks_equal_nan_rows(slow):
    gyr, acc, mag, t = slow["gyr"], slow["acc"], slow["mag"], slow["t"]
    n = len(t)
    acc_mask = np.arange(n) % 2 == 0
    mag_mask = np.arange(n) % 10 == 5
    masked = orient.Ekf21(rate=slow["rate"]).update_batch(gyr, acc, mag, t, acc_mask=acc_mask, mag_mask=mag_mask)
    acc_nan, mag_nan = acc.copy(), mag.copy()
    acc_nan[~acc_mask] = np.nan
    mag_nan[~mag_mask] = np.nan
    nan_rows = orient.Ekf21(rate=slow["rate"]).update_batch(gyr, acc_nan, mag_nan, t)
    assert np.array_equal(masked["quat"], nan_rows["quat"])
    assert np.all((masked["flags"][~acc_mask] & orient.FLAG_ACC_SKIPPED) != 0)
    assert np.all((masked["flags"][~mag_mask] & orient.FLAG_NO_MAG) != 0)
    e = total_rmse(masked["quat"], slow["truth"]["quat"], t)
    e_lock = total_rmse(orient.Ekf21(rate=slow["rate"]).update_batch(gyr, acc, mag, t)["quat"], slow["truth"]["quat"], t)
    assert e < e_lock + 0.2
    with pytest.raises(ValueError, match="acc_mask"):
        orient.Ekf21(rate=100.0).update_batch(gyr, acc, mag, t, acc_mask=acc_mask[:-1])
    with pytest.raises(TypeError, match="mag_mask"):
        orient.Ekf21(rate=100.0).update_batch(gyr, acc, mag, t, mag_mask=np.ones(n))


def test_merge_sensor_streams_and_batch(slow):
    gyr, acc, mag, t = slow["gyr"], slow["acc"], slow["mag"], slow["t"]
    # the accelerometer at half and the magnetometer at a tenth of the gyroscope rate, each with
    # time stamps between the gyroscope's
    ia, im = np.arange(1, len(t), 2), np.arange(3, len(t), 10)
    m = orient.merge_sensor_streams(t, gyr, t[ia] - 0.004, acc[ia], t[im] - 0.006, mag[im])
    assert m["t"].shape == (len(t) + len(ia) + len(im),)
    assert np.all(np.diff(m["t"]) > 0)
    has_gyr = np.isfinite(m["gyr"]).all(axis=1)
    assert has_gyr.sum() == len(t)
    assert np.isfinite(m["acc"]).all(axis=1).sum() == len(ia)
    out = orient.Ekf21(rate=slow["rate"]).update_batch(m["gyr"], m["acc"], m["mag"], m["t"])
    q = out["quat"][has_gyr]
    e = total_rmse(q, slow["truth"]["quat"], t)
    e_lock = total_rmse(orient.Ekf21(rate=slow["rate"]).update_batch(gyr, acc, mag, t)["quat"], slow["truth"]["quat"], t)
    print(f"merged streams (acc 1/2, mag 1/10): {e:.3f}° (lock-step {e_lock:.3f}°)")
    assert e < e_lock + 0.2
    with pytest.raises(orient.DataError, match="not after"):
        orient.merge_sensor_streams(t[::-1].copy(), gyr, t[ia], acc[ia])
