"""Shared fixtures of the orient Python tests (run with PYTHONPATH=<build>/python)."""

import os
from pathlib import Path

import numpy as np
import pytest

import orient

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def sim():
    """A 30 s brisk-motion simulation at 100 Hz (rests, gyroscope bias, hard iron)."""
    return orient.simulate("brisk", duration=30.0, seed=7)


@pytest.fixture(scope="session")
def shared_dir():
    return Path(os.environ.get("ORIENT_SHARED_DIR", REPO.parent / "shared"))


@pytest.fixture(scope="session")
def broad_file(shared_dir):
    files = sorted((shared_dir / "data" / "broad").glob("02_*.hdf5"))
    if not files:
        pytest.skip(f"BROAD data not found under {shared_dir / 'data' / 'broad'}")
    return files[0]


def cli_path():
    """The `orient` CLI binary: $ORIENT_CLI, else <build>/bin/orient next to the package dir."""
    env = os.environ.get("ORIENT_CLI")
    if env:
        return Path(env)
    return Path(orient.__file__).resolve().parents[2] / "bin" / "orient"


def write_imu_csv(path, t, gyr, acc, mag=None):
    """Write an IMU CSV with the default header, every value in shortest round-trip form."""
    cols = ["t", "gx", "gy", "gz", "ax", "ay", "az"] + (["mx", "my", "mz"] if mag is not None else [])
    blocks = [t[:, None], gyr, acc] + ([mag] if mag is not None else [])
    data = np.hstack(blocks)
    with open(path, "w") as f:
        f.write(",".join(cols) + "\n")
        for row in data:
            f.write(",".join(repr(float(v)) for v in row) + "\n")
