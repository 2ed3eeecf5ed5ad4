"""orient.plot: every function returns a Figure that can be saved."""

import numpy as np
import pytest
from matplotlib.figure import Figure

import orient
from orient import plot


@pytest.fixture(scope="module")
def run():
    s = orient.simulate("brisk", duration=6.0, seed=2)
    r = orient.Ekf21(rate=s["rate"]).update_batch(s["gyr"], s["acc"], s["mag"])
    return s, r


def save(fig, tmp_path, name):
    assert isinstance(fig, Figure)
    p = tmp_path / f"{name}.png"
    fig.savefig(p, dpi=40)
    assert p.stat().st_size > 1000
    return p


def test_plot_orientation(run, tmp_path):
    s, r = run
    save(plot.plot_orientation(s["t"], r, reference=s["truth"]["quat"]), tmp_path, "orient")
    fig = plot.plot_orientation(s["t"], {"ekf": r, "as quaternions": r["quat"]})
    assert isinstance(fig, Figure) and len(fig.axes[0].lines) == 2
    with pytest.raises(ValueError):
        plot.plot_orientation(s["t"][:-1], r)


def test_plot_signals_biases(run, tmp_path):
    s, r = run
    save(plot.plot_signals(s["t"], s["gyr"], r["rate"], "gyr", "rad/s"), tmp_path, "signals")
    sigma = {"bias_gyr": np.full_like(r["bias_gyr"], 1e-3)}
    fig = plot.plot_biases(s["t"], r, sigma=sigma, truth=s["truth"])
    assert len(fig.axes) == 3
    save(fig, tmp_path, "biases")


def test_plot_psd_histogram_error(run, tmp_path):
    s, r = run
    f, p_raw = orient.welch_psd(s["gyr"][:, 0], s["rate"], segment_length=128)
    _, p_f = orient.welch_psd(r["rate"][:, 0], s["rate"], segment_length=128)
    assert f.shape == p_raw.shape and f[0] == 0
    save(plot.plot_psd(f, p_raw, p_f, "gyr x", "rad/s"), tmp_path, "psd")
    fig = plot.plot_psd(f, np.column_stack([p_raw] * 3), np.column_stack([p_f] * 3))
    assert isinstance(fig, Figure) and len(fig.axes[0].lines) == 6
    still = s["truth"]["still"]
    save(plot.plot_histogram({"raw": s["gyr"][still, 0], "unbiased": r["rate"][still, 0]}, unit="rad/s"),
         tmp_path, "hist")
    e = orient.errors(r["quat"], s["truth"]["quat"])
    save(plot.plot_error(s["t"], e, mask=s["t"] > 5), tmp_path, "err")
    fig = plot.plot_error(s["t"], {"ekf": e, "copy": e})
    assert isinstance(fig, Figure) and len(fig.axes[0].lines) == 2


def test_decimate_minmax_keeps_peaks_and_order():
    t = np.arange(100_000) * 0.01
    y = np.zeros_like(t)
    y[12_345], y[777] = 5.0, -3.0
    y[50_000:50_100] = np.nan  # a gap stays a gap where a whole bin is missing
    tt, yy = plot.decimate_minmax(t, y, max_points=2000)
    assert tt.shape == yy.shape and tt.shape[0] <= 2000 + 100
    assert np.nanmax(yy) == 5.0 and np.nanmin(yy) == -3.0
    assert np.all(np.diff(tt) >= 0)
    assert np.isnan(yy).any()
    short_t, short_y = plot.decimate_minmax(t[:50], y[:50])
    assert short_t.shape == (50,)


def test_break_wraps_has_no_jump_across_the_panel():
    t = np.arange(20_000) * 0.01
    deg = (t * 90.0 + 180.0) % 360.0 - 180.0  # yaw turning at 90 deg/s: wraps every 4 s
    for max_points in (2000, 100_000):  # thinned and not
        tt, yy = plot.break_wraps(t, deg, max_points=max_points)
        d = np.abs(np.diff(yy))
        assert np.all(d[np.isfinite(d)] <= 180.0)
        assert np.isnan(yy).sum() >= 45  # one break per wrap (200 s / 4 s = 50)
        assert np.nanmax(yy) > 170 and np.nanmin(yy) < -170
    fig = plot.plot_orientation(t, np.column_stack([deg, 0 * deg, deg]), reference=np.column_stack([deg] * 3))
    assert len(fig.axes[0].lines) == 2
