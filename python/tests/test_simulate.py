"""Simulator bindings."""

import numpy as np
import pytest

import orient


def test_simulate_shapes_and_determinism():
    a = orient.simulate("slow", duration=5.0, seed=3)
    b = orient.simulate("slow", duration=5.0, seed=3)
    c = orient.simulate("slow", duration=5.0, seed=4)
    n = a["t"].shape[0]
    assert n == pytest.approx(5.0 * a["rate"], abs=1)
    for k in ("gyr", "acc", "mag"):
        assert a[k].shape == (n, 3)
        assert np.array_equal(a[k], b[k])
    assert not np.array_equal(a["gyr"], c["gyr"])
    tr = a["truth"]
    assert tr["quat"].shape == (n, 4) and tr["still"].dtype == bool
    assert np.allclose(np.linalg.norm(tr["quat"], axis=1), 1)
    # while still, the accelerometer measures gravity in the sensor frame: R^T (0, 0, g)
    still = tr["still"]
    up_body = orient.quat_rotate(orient.quat_conj(tr["quat"][still]), [0, 0, 9.81])
    assert np.allclose(a["acc"][still], up_body + tr["bias_acc"][still], atol=0.5)


def test_simulate_overrides():
    s = orient.simulate("still", duration=3.0, rate=200, gyr_bias=[0.01, 0, 0], seed=1)
    assert np.isclose(s["rate"], 200) and s["t"].shape[0] == pytest.approx(600, abs=1)
    assert np.allclose(s["truth"]["bias_gyr"][:, 0], 0.01)
    assert set(orient.sim_scenario_names()) >= {"still", "slow", "brisk", "magdist", "shaking"}
    with pytest.raises(ValueError):
        orient.simulate("nope")
    with pytest.raises(TypeError, match="durration"):
        orient.simulate("still", durration=3)
