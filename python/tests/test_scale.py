"""orient.run_files: serial runs, outputs, errors, and the same figures on a Dask LocalCluster."""

import math

import numpy as np
import pytest

import orient
from conftest import write_imu_csv

FIGURES = ("total_deg", "heading_deg", "inclination_deg", "n", "samples")


def _trials(shared_dir, k=3):
    files = sorted((shared_dir / "data" / "broad").glob("*.hdf5"))
    if len(files) < k:
        pytest.skip(f"BROAD data not found under {shared_dir / 'data' / 'broad'}")
    # a spread over the dataset: undisturbed, and one of the magnetically disturbed trials
    return [files[0], files[len(files) // 2], files[-1]][:k]


def _same_bits(a, b):
    """Equal as doubles bit for bit (NaN equal to NaN)."""
    return np.float64(a).tobytes() == np.float64(b).tobytes()


def test_csv_serial_writes_estimates(tmp_path, sim):
    a, b = tmp_path / "in" / "a.csv", tmp_path / "in2" / "a.csv"
    a.parent.mkdir()
    b.parent.mkdir()
    write_imu_csv(a, sim["t"], sim["gyr"], sim["acc"], sim["mag"])
    write_imu_csv(b, sim["t"][:500], sim["gyr"][:500], sim["acc"][:500])  # 6D, shorter
    rows = orient.run_files([a, b], tmp_path / "out", output="csv")
    assert [r["file"] for r in rows] == [str(a), str(b)]
    assert [r["samples"] for r in rows] == [len(sim["t"]), 500]
    # same stem twice: distinct output names
    assert rows[0]["output"].endswith("a.est.csv") and rows[1]["output"].endswith("a_2.est.csv")
    for r in rows:  # no reference in a CSV
        assert math.isnan(r["total_deg"]) and r["n"] == 0
        assert r["seconds"] >= r["filter_s"] > 0
    # the estimate equals the filter's own batch output (dt from the time stamps), bit for bit
    est = np.loadtxt(rows[0]["output"], delimiter=",", skiprows=1)
    d = orient.read_csv(str(a))
    ref = orient.Ekf21(100.0).update_batch(d["gyr"], d["acc"], d["mag"], t=d["t"])
    assert est.shape == (len(sim["t"]), 9)
    np.testing.assert_array_equal(est[:, 1:5], ref["quat"])
    np.testing.assert_array_equal(est[:, 8], ref["flags"])
    with open(rows[0]["output"]) as f:
        assert f.readline().strip() == "t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg,flags"
    # npz: every array of the batch result, exact
    rows_npz = orient.run_files([a], tmp_path / "npz")
    with np.load(rows_npz[0]["output"]) as z:
        np.testing.assert_array_equal(z["quat"], ref["quat"])
        np.testing.assert_array_equal(z["bias_gyr"], ref["bias_gyr"])
        np.testing.assert_array_equal(z["t"], d["t"])
    s = orient.summary_array(rows)
    assert s["samples"].tolist() == [len(sim["t"]), 500] and s.dtype.names[0] == "file"


def test_directory_and_errors(tmp_path, sim):
    write_imu_csv(tmp_path / "x.csv", sim["t"][:300], sim["gyr"][:300], sim["acc"][:300])
    (tmp_path / "notes.txt").write_text("not a recording")
    rows = orient.run_files(tmp_path, None, filter="madgwick", beta=0.05)
    assert [r["samples"] for r in rows] == [300] and rows[0]["output"] == ""
    with pytest.raises(orient.IoError, match="missing.csv"):
        orient.run_files([tmp_path / "missing.csv"])
    with pytest.raises(orient.UsageError, match="unknown filter"):
        orient.run_files(tmp_path, filter="kalman")
    with pytest.raises(orient.UsageError, match="output format"):
        orient.run_files(tmp_path, tmp_path / "o", output="xlsx")
    with pytest.raises(TypeError):
        orient.run_files(tmp_path, no_such_param=1.0)
    bad = tmp_path / "bad" / "b.csv"
    bad.parent.mkdir()
    bad.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,zero,0,0,0,9.8\n")
    with pytest.raises(orient.DataError, match="b.csv"):
        orient.run_files(bad.parent)


def test_broad_figures_and_dask_equal_serial(tmp_path, shared_dir):
    distributed = pytest.importorskip("distributed", reason="python3-distributed (Dask) not installed")
    trials = _trials(shared_dir)
    serial = orient.run_files(trials, tmp_path / "serial")
    for r in serial:
        assert r["n"] > 1000 and 0 < r["total_deg"] < 90
    # the figures are orient's own BROAD metrics of the filter's estimate
    d = orient.read_broad(str(trials[0]))
    q = orient.Ekf21(float(d["sampling_rate"])).update_batch(d["gyr"], d["acc"], d["mag"])["quat"]
    e = orient.evaluate(q, d["opt_quat"], d["movement"])
    assert _same_bits(serial[0]["total_deg"], e["total_deg"]) and serial[0]["n"] == e["n"]

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        dist = orient.run_files(trials, tmp_path / "dask", client=client)
    assert [r["file"] for r in dist] == [r["file"] for r in serial]
    for a, b in zip(serial, dist):
        for k in FIGURES:
            assert _same_bits(a[k], b[k]), (a["file"], k, a[k], b[k])
        with np.load(a["output"]) as za, np.load(b["output"]) as zb:
            assert sorted(za.files) == sorted(zb.files) and "quat" in za.files
            for k in za.files:
                assert za[k].tobytes() == zb[k].tobytes(), (a["file"], k)
