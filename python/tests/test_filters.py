"""Filters: batch vs per-sample, state handling, parameters, argument checking, NaN handling."""

import copy
import threading

import numpy as np
import pytest

import orient

KEYS = ("quat", "euler_deg", "rate", "lin_acc", "field", "bias_gyr", "bias_acc", "bias_mag")


def per_sample(f, gyr, acc, mag, dts):
    out = {k: [] for k in KEYS + ("flags",)}
    for i in range(gyr.shape[0]):
        flags = f.update(gyr[i], acc[i], None if mag is None else mag[i], dt=dts[i])
        out["quat"].append(f.quaternion)
        out["euler_deg"].append(f.euler_deg)
        out["rate"].append(f.rate)
        out["lin_acc"].append(f.lin_acc)
        out["field"].append(f.field)
        out["bias_gyr"].append(f.gyr_bias)
        out["bias_acc"].append(f.acc_bias)
        out["bias_mag"].append(f.mag_bias)
        out["flags"].append(flags)
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("with_mag", [True, False])
def test_ekf_batch_equals_per_sample(sim, with_mag):
    n = 1500
    gyr, acc = sim["gyr"][:n], sim["acc"][:n]
    mag = sim["mag"][:n] if with_mag else None
    rate = sim["rate"]
    b = orient.Ekf21(rate=rate).update_batch(gyr, acc, mag)
    s = per_sample(orient.Ekf21(rate=rate), gyr, acc, mag, np.full(n, 1.0 / rate))
    for k in KEYS:
        assert b[k].shape == s[k].shape, k
        assert np.array_equal(b[k], s[k], equal_nan=True), k
    assert b["flags"].dtype == np.uint32
    assert np.array_equal(b["flags"], s["flags"].astype(np.uint32))
    if not with_mag:
        assert np.all(b["flags"] & orient.FLAG_NO_MAG)


def test_ekf_batch_with_timestamps_equals_per_sample(sim):
    n = 800
    t = sim["t"][:n].copy()
    t[400:] += 0.05  # a small gap
    gyr, acc, mag = sim["gyr"][:n], sim["acc"][:n], sim["mag"][:n]
    b = orient.Ekf21(rate=sim["rate"]).update_batch(gyr, acc, mag, t=t)
    dts = np.concatenate([[0.0], np.diff(t)])
    s = per_sample(orient.Ekf21(rate=1.0), gyr, acc, mag, dts)  # rate unused when dt is given
    for k in KEYS:
        assert np.array_equal(b[k], s[k]), k


def test_batch_in_chunks_equals_one_batch(sim):
    full = orient.Ekf21(rate=100).update_batch(sim["gyr"], sim["acc"], sim["mag"])
    f = orient.Ekf21(rate=100)
    parts = [f.update_batch(sim["gyr"][a:b], sim["acc"][a:b], sim["mag"][a:b]) for a, b in ((0, 1234), (1234, None))]
    assert np.array_equal(np.vstack([p["quat"] for p in parts]), full["quat"])


@pytest.mark.parametrize("cls,kw", [(orient.Madgwick, {"beta": 0.05}), (orient.Mahony, {"kp": 0.7, "ki": 0.01})])
def test_baseline_batch_equals_per_sample(sim, cls, kw):
    n = 1000
    gyr, acc, mag = sim["gyr"][:n], sim["acc"][:n], sim["mag"][:n]
    b = cls(rate=100, **kw).update_batch(gyr, acc, mag)
    f = cls(rate=100, **kw)
    q = []
    for i in range(n):
        f.update(gyr[i], acc[i], mag[i])
        q.append(f.quaternion)
    assert np.array_equal(b["quat"], np.array(q))
    assert np.allclose(b["euler_deg"], orient.quat_to_euler(b["quat"], degrees=True), atol=1e-12)
    assert f.params == {**f.params, **kw}
    if cls is orient.Mahony:
        assert np.array_equal(b["bias_gyr"][-1], f.gyr_bias)


def test_filters_track_the_simulated_truth(sim):
    later = sim["t"] >= 10.0
    res = {}
    for name, f in (("ekf", orient.Ekf21(rate=100)), ("madgwick", orient.Madgwick(rate=100)),
                    ("mahony", orient.Mahony(rate=100, ki=0.01))):
        r = f.update_batch(sim["gyr"], sim["acc"], sim["mag"])
        res[name] = orient.evaluate(r["quat"], sim["truth"]["quat"], later)
        assert res[name]["n"] == int(later.sum())
    # loose bounds (the defaults are tuned elsewhere): the data reach the filters intact
    assert res["ekf"]["inclination_deg"] < 1.0, res
    assert res["ekf"]["total_deg"] < 10.0, res
    for name in ("madgwick", "mahony"):
        assert res[name]["inclination_deg"] < 2.0 and res[name]["total_deg"] < 15.0, res
    # the EKF learns the gyroscope bias
    r = orient.Ekf21(rate=100).update_batch(sim["gyr"], sim["acc"], sim["mag"])
    err = np.degrees(np.abs(r["bias_gyr"][-1] - sim["truth"]["bias_gyr"][-1]))
    assert np.all(err < 0.2), err


def test_state_roundtrip_and_reset(sim):
    g, a, m = sim["gyr"], sim["acc"], sim["mag"]
    f = orient.Ekf21(rate=100)
    f.update_batch(g[:1000], a[:1000], m[:1000])
    state = f.get_state()
    assert state.samples == 1000 and state.initialised
    assert state.P.shape == (14, 14)
    rest1 = f.update_batch(g[1000:], a[1000:], m[1000:])
    g2 = orient.Ekf21(rate=100)
    g2.set_state(copy.deepcopy(state))
    rest2 = g2.update_batch(g[1000:], a[1000:], m[1000:])
    assert np.array_equal(rest1["quat"], rest2["quat"])
    f.reset()
    again = f.update_batch(g[:1000], a[:1000], m[:1000])
    fresh = orient.Ekf21(rate=100).update_batch(g[:1000], a[:1000], m[:1000])
    assert np.array_equal(again["quat"], fresh["quat"])


def test_getters_shapes(sim):
    f = orient.Ekf21(rate=100)
    f.update_batch(sim["gyr"][:500], sim["acc"][:500], sim["mag"][:500])
    assert f.quaternion.shape == (4,) and abs(np.linalg.norm(f.quaternion) - 1) < 1e-12
    assert f.covariance.shape == (14, 14) and np.allclose(f.covariance, f.covariance.T)
    assert f.covariance21.shape == (21, 21) and f.state21.shape == (21,)
    rep = f.reported_covariance
    assert rep.shape == (14, 14) and np.allclose(rep, rep.T)
    assert np.array_equal(rep[3:, 3:], f.covariance[3:, 3:])  # only the orientation rows are rescaled
    assert np.array_equal(f.orientation_covariance, rep[:3, :3])
    assert np.all(np.linalg.eigvalsh(f.orientation_covariance) > 0)
    assert np.allclose(f.rotation_matrix, orient.quat_to_matrix(f.quaternion))
    assert np.allclose(np.degrees(f.euler), f.euler_deg)
    assert f.mag_ref_earth.shape == (3,) and np.isfinite(f.dip_deg)


def test_ned_frame_output(sim):
    n = 600
    enu = orient.Ekf21(rate=100).update_batch(sim["gyr"][:n], sim["acc"][:n], sim["mag"][:n])
    ned = orient.Ekf21(rate=100, frame="ned").update_batch(sim["gyr"][:n], sim["acc"][:n], sim["mag"][:n])
    conv = orient.enu_to_ned_quat(enu["quat"])
    assert np.all(conv[:, 0] >= 0)
    assert np.allclose(ned["quat"], conv, atol=1e-12)


# ---- parameters ----------------------------------------------------------------------------------

def test_params_kwargs():
    f = orient.Ekf21(rate=50, gyr_noise=0.004, rest_detection=False, frame="ned", dip_deg=None)
    p = f.params
    assert p["gyr_noise"] == 0.004 and p["rest_detection"] is False and p["frame"] == "ned"
    assert np.isnan(p["dip_deg"])
    names = {e["name"] for e in orient.Ekf21.param_info()}
    assert names == set(p) and "gyr_noise" in names and len(names) > 30
    f.set_params(gyr_noise=0.006)
    assert f.params["gyr_noise"] == 0.006 and f.rate_hz == 50


def test_params_unknown_name_raises():
    with pytest.raises(TypeError, match="gyro_noise"):
        orient.Ekf21(rate=100, gyro_noise=0.01)
    with pytest.raises(TypeError, match="valid parameters"):
        orient.Madgwick(rate=100, gain=0.1)
    with pytest.raises(TypeError):
        orient.Ekf21(rate=100).set_params(nope=1.0)


def test_params_bad_values_raise():
    with pytest.raises(orient.UsageError):
        orient.Ekf21(rate=100, gyr_noise=-1.0)
    with pytest.raises(ValueError):  # UsageError is a ValueError
        orient.Mahony(rate=100, kp=-2.0)
    with pytest.raises(TypeError, match="bool"):
        orient.Ekf21(rate=100, rest_detection=1.0)
    with pytest.raises(TypeError, match="enu"):
        orient.Ekf21(rate=100, frame=1)
    with pytest.raises(orient.UsageError, match="frame"):
        orient.Ekf21(rate=100, frame="xyz")
    with pytest.raises(TypeError, match="number"):
        orient.Ekf21(rate=100, gyr_noise="small")
    with pytest.raises(ValueError, match="rate"):
        orient.Ekf21(rate=0.0)


# ---- argument checking ----------------------------------------------------------------------------

@pytest.fixture
def arrays():
    rng = np.random.default_rng(1)
    n = 200
    gyr = rng.normal(0, 0.01, (n, 3))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + rng.normal(0, 0.02, (n, 3))
    mag = np.tile([0.0, 25.0, -40.0], (n, 1)) + rng.normal(0, 0.1, (n, 3))
    return gyr, acc, mag


@pytest.mark.parametrize("cls", [orient.Ekf21, orient.Madgwick, orient.Mahony])
def test_bad_arrays_raise(arrays, cls):
    gyr, acc, mag = arrays
    f = cls(rate=100)
    with pytest.raises(ValueError, match=r"gyr must have shape \(N, 3\), got \(200, 4\)"):
        f.update_batch(np.zeros((200, 4)), acc, mag)
    with pytest.raises(ValueError, match=r"gyr must have shape"):
        f.update_batch(gyr.ravel(), acc, mag)
    with pytest.raises(ValueError, match=r"acc must have shape \(200, 3\), got \(199, 3\)"):
        f.update_batch(gyr, acc[:-1], mag)
    with pytest.raises(ValueError, match=r"mag must have shape \(200, 3\)"):
        f.update_batch(gyr, acc, mag[:10])
    with pytest.raises(ValueError, match=r"t must have shape \(200,\)"):
        f.update_batch(gyr, acc, mag, t=np.arange(10.0))
    with pytest.raises(TypeError, match="acc must have dtype float64"):
        f.update_batch(gyr, acc.astype(np.float32), mag)
    with pytest.raises(TypeError, match="mag must have dtype float64"):
        f.update_batch(gyr, acc, mag.astype(np.int64))
    with pytest.raises(TypeError, match="gyr must be a numpy.ndarray"):
        f.update_batch(gyr.tolist(), acc, mag)
    with pytest.raises(ValueError, match="C-contiguous"):
        f.update_batch(np.vstack([gyr, gyr])[::2], acc, mag)
    with pytest.raises(ValueError, match="C-contiguous"):
        f.update_batch(gyr, np.asfortranarray(acc), mag)
    with pytest.raises(TypeError, match="float64"):
        f.update_batch(gyr, acc.astype(">f8"), mag)
    with pytest.raises(TypeError, match="gyr must be a sequence of 3"):
        f.update([1.0, 2.0], acc[0])
    # the filter is still usable after all these errors
    r = f.update_batch(gyr, acc, mag)
    assert np.all(np.isfinite(r["quat"]))


def test_inputs_are_read_in_place_not_modified(arrays):
    gyr, acc, mag = arrays
    before = [x.copy() for x in arrays]
    ro = [x.copy() for x in arrays]
    for x in ro:
        x.setflags(write=False)  # read-only arrays are accepted (nothing is written to inputs)
    orient.Ekf21(rate=100).update_batch(*ro)
    orient.Ekf21(rate=100).update_batch(gyr, acc, mag)
    for x, y in zip(arrays, before):
        assert np.array_equal(x, y)


def test_empty_batch(arrays):
    r = orient.Ekf21(rate=100).update_batch(np.zeros((0, 3)), np.zeros((0, 3)))
    assert r["quat"].shape == (0, 4) and r["flags"].shape == (0,)


def test_nan_samples_are_flagged_not_fatal(arrays):
    gyr, acc, mag = (x.copy() for x in arrays)
    gyr[50, 1] = np.nan
    acc[120, 2] = np.inf
    mag[150:] = np.nan
    r = orient.Ekf21(rate=100).update_batch(gyr, acc, mag)
    assert r["flags"][50] & orient.FLAG_REJECTED
    # a non-finite accelerometer or magnetometer skips only that sensor's correction
    assert r["flags"][120] & orient.FLAG_ACC_SKIPPED and not r["flags"][120] & orient.FLAG_REJECTED
    assert r["flags"][160] & orient.FLAG_NO_MAG and not r["flags"][160] & orient.FLAG_REJECTED
    assert not r["flags"][49] & orient.FLAG_REJECTED
    assert np.array_equal(r["quat"][50], r["quat"][49])  # state untouched by the rejected sample
    assert np.all(np.isfinite(r["quat"])) and np.all(np.isfinite(r["bias_gyr"]))
    assert "rejected" in orient.flag_names(r["flags"][50])
    # the diagnostics count the one rejected sample (the NaN fields skip the magnetometer only)
    f = orient.Ekf21(rate=100)
    f.update_batch(gyr, acc, mag)
    d = f.diagnostics
    assert d["rejected_samples"] == 1
    assert d["samples"] == len(gyr)
    assert d["rejected"] == bool(f.flags & orient.FLAG_REJECTED)
    # baselines keep a finite estimate too
    for cls in (orient.Madgwick, orient.Mahony):
        q = cls(rate=100).update_batch(gyr, acc, mag)["quat"]
        assert np.all(np.isfinite(q))


def test_threads_give_the_same_results(sim):
    ref = orient.Ekf21(rate=100).update_batch(sim["gyr"], sim["acc"], sim["mag"])["quat"]
    out = [None] * 3

    def work(k):
        out[k] = orient.Ekf21(rate=100).update_batch(sim["gyr"], sim["acc"], sim["mag"])["quat"]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for q in out:
        assert np.array_equal(q, ref)


def test_sphere_fit_learns_the_hard_iron():
    # 15 µT of hard iron, which the magnetometer gate alone takes for a disturbance: the sphere fit
    # of the raw field (mag_fit_time) learns it and flags the samples where it updates x_m.
    s = orient.simulate("hardiron", duration=90.0, seed=1)
    b_true = s["truth"]["bias_mag"][-1]
    on = orient.Ekf21(rate=s["rate"]).update_batch(s["gyr"], s["acc"], s["mag"])
    off = orient.Ekf21(rate=s["rate"], mag_fit_time=0.0).update_batch(s["gyr"], s["acc"], s["mag"])
    assert np.count_nonzero(on["flags"] & orient.FLAG_MAG_FIT) > 5
    assert np.count_nonzero(off["flags"] & orient.FLAG_MAG_FIT) == 0
    assert np.linalg.norm(on["bias_mag"][-1] - b_true) < 2.0  # measured 0.7 µT
    assert np.linalg.norm(off["bias_mag"][-1] - b_true) > 10.0
    assert "mag_fit" in orient.flag_names(orient.FLAG_MAG_FIT)
