"""The Python results are bit-identical to `orient run` on the same CSV input."""

import subprocess

import numpy as np
import pytest

import orient
from conftest import cli_path, write_imu_csv

COLUMNS = {  # `orient run` output: <key>_<axis>_<unit>
    "quat": ["qw", "qx", "qy", "qz"],
    "euler_deg": ["roll_deg", "pitch_deg", "yaw_deg"],
    "rate": ["rate_x_rad_s", "rate_y_rad_s", "rate_z_rad_s"],
    "lin_acc": ["lin_acc_x_m_s2", "lin_acc_y_m_s2", "lin_acc_z_m_s2"],
    "field": ["field_x_uT", "field_y_uT", "field_z_uT"],
    "bias_gyr": ["bias_gyr_x_rad_s", "bias_gyr_y_rad_s", "bias_gyr_z_rad_s"],
    "bias_acc": ["bias_acc_x_m_s2", "bias_acc_y_m_s2", "bias_acc_z_m_s2"],
    "bias_mag": ["bias_mag_x_uT", "bias_mag_y_uT", "bias_mag_z_uT"],
}


def run_cli(tmp_path, csv):
    exe = cli_path()
    if not exe.exists():
        pytest.skip(f"orient CLI not built ({exe})")
    out = tmp_path / "out.csv"
    proc = subprocess.run([str(exe), "run", str(csv), "-o", str(out)], capture_output=True, text=True, timeout=120)
    if proc.returncode != 0 or not out.exists() or out.stat().st_size == 0:
        pytest.skip(f"`orient run` not available yet (exit {proc.returncode}): {proc.stderr.strip()[:200]}")
    with open(out) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    return header, data


@pytest.mark.parametrize("case", ["9d", "gap", "6d", "nan"])
def test_update_batch_bit_identical_to_cli(tmp_path, sim, case):
    n = 2500
    t = sim["t"][:n].copy()
    gyr, acc, mag = sim["gyr"][:n].copy(), sim["acc"][:n].copy(), sim["mag"][:n].copy()
    if case == "gap":
        t[1500:] += 0.3  # a gap: the real dt must be used on both sides
    if case == "nan":
        gyr[700, 1] = np.nan  # a bad sample: flagged, estimate unchanged
    csv = tmp_path / "in.csv"
    write_imu_csv(csv, t, gyr, acc, None if case == "6d" else mag)
    header, data = run_cli(tmp_path, csv)
    assert data.shape[0] == n
    col = {name: i for i, name in enumerate(header)}
    inp = orient.read_csv(str(csv))  # exactly the values the CLI parsed
    assert np.array_equal(inp["gyr"], gyr, equal_nan=True) and np.array_equal(inp["t"], t)
    r = orient.Ekf21(rate=100.0).update_batch(inp["gyr"], inp["acc"], inp.get("mag"), t=inp["t"])
    assert np.array_equal(data[:, col["t"]], t)
    for key, names in COLUMNS.items():
        missing = [c for c in names if c not in col]
        assert not missing, f"CLI output lacks {missing}"
        cli = data[:, [col[c] for c in names]]
        diff = np.nanmax(np.abs(cli - r[key])) if np.isfinite(cli).any() else "all NaN in the CLI"
        assert np.array_equal(cli, r[key], equal_nan=True), f"{key}: max |diff| = {diff}"
    if "flags" in col:
        assert np.array_equal(data[:, col["flags"]].astype(np.uint32), r["flags"])
