"""Readers: CSV (units, columns, errors) and BROAD HDF5."""

import numpy as np
import pytest

import orient
from conftest import write_imu_csv


def test_read_csv_roundtrip_and_units(tmp_path):
    rng = np.random.default_rng(3)
    n = 50
    t = np.arange(n) * 0.01
    gyr, acc, mag = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    p = tmp_path / "a.csv"
    write_imu_csv(p, t, gyr, acc, mag)
    d = orient.read_csv(str(p))
    assert np.array_equal(d["t"], t) and np.array_equal(d["gyr"], gyr)
    assert np.array_equal(d["acc"], acc) and np.array_equal(d["mag"], mag)
    assert d["gyr"].flags.c_contiguous and d["gyr"].dtype == np.float64
    d2 = orient.read_csv(str(p), gyr_unit="deg/s", acc_unit="g", mag_unit="gauss", time_unit="ms")
    assert np.allclose(d2["gyr"], np.radians(gyr))
    assert np.allclose(d2["acc"], acc * 9.80665)
    assert np.allclose(d2["mag"], mag * 100.0)
    assert np.allclose(d2["t"], t * 1e-3)
    # the arrays go straight into a filter
    orient.Ekf21(rate=100).update_batch(d["gyr"], d["acc"], d.get("mag"), t=d["t"])


def test_read_csv_column_map_and_6d(tmp_path):
    p = tmp_path / "b.csv"
    p.write_text("GyroX;GyroY;GyroZ;AccX;AccY;AccZ\n0.1;0.2;0.3;0;0;9.81\n0.4;0.5;0.6;0;0;9.8\n")
    cols = {"gyr_x": "GyroX", "gyr_y": "GyroY", "gyr_z": "GyroZ", "acc_x": "AccX", "acc_y": "AccY", "acc_z": "AccZ"}
    d = orient.read_csv(str(p), columns=cols, rate=50.0)
    assert "mag" not in d
    assert np.allclose(d["t"], [0.0, 0.02])
    assert np.allclose(d["gyr"][1], [0.4, 0.5, 0.6])


def test_read_csv_errors(tmp_path):
    with pytest.raises(orient.IoError) as e:
        orient.read_csv(str(tmp_path / "missing.csv"))
    assert isinstance(e.value, OSError) and "missing.csv" in str(e.value)
    p = tmp_path / "bad.csv"
    p.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,zero,0,0,0,9.8\n")
    with pytest.raises(orient.DataError) as e:
        orient.read_csv(str(p))
    assert e.value.line == 3 and e.value.column == 3 and "bad.csv" in str(e.value)
    with pytest.raises(orient.UsageError, match="deg/s"):
        orient.read_csv(str(p), gyr_unit="furlongs")


def test_read_broad(broad_file):
    d = orient.read_broad(str(broad_file))
    n = d["gyr"].shape[0]
    assert n > 1000
    for k in ("gyr", "acc", "mag"):
        assert d[k].shape == (n, 3) and d[k].dtype == np.float64
    assert d["opt_quat"].shape == (n, 4) and d["movement"].dtype == bool and d["movement"].shape == (n,)
    assert abs(d["sampling_rate"] - 285.714) < 0.01
    assert np.allclose(d["t"][1], 1.0 / d["sampling_rate"])
    g = np.linalg.norm(d["acc"][:100], axis=1)
    assert np.all(np.abs(g - 9.81) < 0.5)  # at rest at the start


def test_read_broad_errors(tmp_path):
    with pytest.raises(orient.IoError):
        orient.read_broad(str(tmp_path / "none.hdf5"))
    p = tmp_path / "not.hdf5"
    p.write_text("hello")
    with pytest.raises(orient.DataError):
        orient.read_broad(str(p))


def test_read_broad_survives_a_file_that_crashes_libhdf5():
    # Found by fuzzing: libhdf5 1.10 segfaults inside H5Dopen2 on this file. read_broad runs
    # libhdf5 in a reader process, so the interpreter gets a DataError instead of dying.
    from pathlib import Path

    bad = Path(__file__).resolve().parents[2] / "tests" / "data" / "fuzz" / "hdf5_libhdf5_segfault_b.hdf5"
    with pytest.raises(orient.DataError, match="hdf5_libhdf5_segfault_b.hdf5: .*corrupt"):
        orient.read_broad(str(bad))
    # and the next read works (a new reader process is started)
    with pytest.raises(orient.IoError):
        orient.read_broad(str(bad.parent / "does_not_exist.hdf5"))
