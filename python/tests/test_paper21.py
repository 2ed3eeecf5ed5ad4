"""orient.Paper21: the paper's full 21-state model from Python."""

import numpy as np
import pytest

import orient


def test_paper21_tracks_the_simulated_truth_and_batch_equals_per_sample(sim):
    later = sim["t"] >= 10.0
    b = orient.Paper21(rate=100).update_batch(sim["gyr"], sim["acc"], sim["mag"])
    e = orient.evaluate(b["quat"], sim["truth"]["quat"], later)
    assert e["inclination_deg"] < 2.0 and e["total_deg"] < 10.0, e
    f = orient.Paper21(rate=100)
    n = 500
    for i in range(n):
        f.update(sim["gyr"][i], sim["acc"][i], sim["mag"][i])
    assert np.allclose(f.quaternion, b["quat"][n - 1], atol=1e-12)
    assert f.state21.shape == (21,) and f.covariance21.shape == (21, 21)
    assert np.allclose(f.covariance21, f.covariance21.T)
    assert f.initialised


def test_paper21_parameters():
    f = orient.Paper21(rate=200, p21_mag_noise=3.0, gyr_latency=0.0)
    assert f.params["p21_mag_noise"] == 3.0 and f.params["gyr_latency"] == 0.0
    assert f.params["model"] == "paper21"
    assert any(p["name"] == "p21_rate_noise" for p in orient.Paper21.param_info())
    with pytest.raises(TypeError):
        orient.Paper21(rate=100, p21_nonsense=1.0)
    with pytest.raises(ValueError, match="orient.Paper21"):
        orient.Ekf21(rate=100, model="paper21")
