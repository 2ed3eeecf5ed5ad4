"""Figures of the orient report (matplotlib).

Every function takes arrays (or a result dict of ``update_batch``) and returns a
:class:`matplotlib.figure.Figure`. The figures are built on matplotlib's Agg canvas, without
pyplot: nothing is ever shown and no global state is touched, so they work the same in scripts,
servers and notebooks (display the returned figure, or ``fig.savefig('x.png')``).

Units follow the package: time [s], angles [deg] in plots, angular rate [rad/s] unless a function
says otherwise, specific force [m/s²], field [µT].
"""

import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = [
    "plot_orientation",
    "plot_signals",
    "plot_biases",
    "plot_psd",
    "plot_histogram",
    "plot_error",
]

_AXES = ("x", "y", "z")
_EULER = ("roll", "pitch", "yaw")


def _figure(nrows, ncols=1, height=2.2, width=9.0, sharex=True):
    fig = Figure(figsize=(width, max(2.5, height * nrows)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes[:, 0] if ncols == 1 else axes


def _rows(a, cols, name):
    a = np.asarray(a, dtype=float)
    if a.ndim == 1 and cols == 1:
        a = a[:, None]
    if a.ndim != 2 or (cols is not None and a.shape[1] != cols):
        want = f"(N, {cols})" if cols else "(N, k)"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return a


def _time(t, n, name="t"):
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n},), got {t.shape}")
    return t


def _euler_deg(x):
    """Euler angles [deg] (N, 3) from a result dict, (N, 4) quaternions or (N, 3) angles [deg]."""
    from . import quat_to_euler  # late import: the extension module

    if isinstance(x, dict):
        if "euler_deg" in x:
            return _rows(x["euler_deg"], 3, "result['euler_deg']")
        if "quat" in x:
            return quat_to_euler(_rows(x["quat"], 4, "result['quat']"), degrees=True)
        raise ValueError("result dict needs 'euler_deg' or 'quat'")
    a = np.asarray(x, dtype=float)
    if a.ndim == 2 and a.shape[1] == 4:
        return quat_to_euler(np.ascontiguousarray(a), degrees=True)
    return _rows(a, 3, "orientation")


def plot_orientation(t, result, reference=None, labels=None, title="Orientation"):
    """Roll, pitch and yaw [deg] over time, one panel each.

    t: (N,) time [s]. result: an ``update_batch`` dict, (N, 4) quaternions [w x y z] or (N, 3) Euler
    angles [deg]; or a dict {name: any of those} to overlay several filters (a dict that has a 'quat' or
    'euler_deg' key is taken as one result). reference: optional
    orientation (same forms; NaN rows are gaps) drawn dashed in black.
    """
    series = result if (isinstance(result, dict) and "quat" not in result and "euler_deg" not in result) else {
        (labels or "estimate"): result
    }
    fig, axes = _figure(3)
    for name, r in series.items():
        e = _euler_deg(r)
        tt = _time(t, e.shape[0])
        for k, ax in enumerate(axes):
            ax.plot(tt, e[:, k], lw=1.0, label=name)
    if reference is not None:
        e = _euler_deg(reference)
        tt = _time(t, e.shape[0], "t (reference)")
        for k, ax in enumerate(axes):
            ax.plot(tt, e[:, k], "k--", lw=0.8, label="reference")
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"{_EULER[k]} [deg]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def plot_signals(t, raw, unbiased, label="gyr", unit="rad/s", title=None):
    """Raw vs. unbiased (filtered) sensor signal, one panel per axis.

    t: (N,) [s]; raw, unbiased: (N, 3) in `unit` (e.g. the gyroscope input and ``result['rate']``).
    """
    raw = _rows(raw, 3, "raw")
    unbiased = _rows(unbiased, 3, "unbiased")
    if raw.shape != unbiased.shape:
        raise ValueError(f"raw {raw.shape} and unbiased {unbiased.shape} differ in shape")
    tt = _time(t, raw.shape[0])
    fig, axes = _figure(3)
    for k, ax in enumerate(axes):
        ax.plot(tt, raw[:, k], lw=0.8, alpha=0.7, label="raw")
        ax.plot(tt, unbiased[:, k], lw=0.8, label="unbiased")
        ax.set_ylabel(f"{label} {_AXES[k]} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or f"{label}: raw and unbiased")
    return fig


def plot_biases(t, result, sigma=None, truth=None, gyr_deg=True, title="Bias estimates"):
    """Gyroscope, accelerometer and magnetometer bias estimates over time (three panels, x/y/z lines).

    t: (N,) [s]. result: dict with 'bias_gyr' [rad/s], 'bias_acc' [m/s²], 'bias_mag' [µT], each (N, 3)
    (missing keys are skipped). sigma: optional dict with the same keys holding standard deviations
    (N, 3) drawn as ±σ bands. truth: optional dict with the same keys (e.g. ``simulate()['truth']``),
    drawn dashed. gyr_deg: show the gyroscope bias in deg/s instead of rad/s.
    """
    panels = [
        ("bias_gyr", "gyr bias", "deg/s" if gyr_deg else "rad/s", math.degrees(1.0) if gyr_deg else 1.0),
        ("bias_acc", "acc bias", "m/s²", 1.0),
        ("bias_mag", "mag bias", "µT", 1.0),
    ]
    panels = [p for p in panels if p[0] in result]
    if not panels:
        raise ValueError("result has none of 'bias_gyr', 'bias_acc', 'bias_mag'")
    fig, axes = _figure(len(panels))
    for ax, (key, name, unit, scale) in zip(axes, panels):
        b = _rows(result[key], 3, f"result['{key}']") * scale
        tt = _time(t, b.shape[0])
        for k in range(3):
            (line,) = ax.plot(tt, b[:, k], lw=1.0, label=_AXES[k])
            if sigma is not None and key in sigma:
                s = _rows(sigma[key], 3, f"sigma['{key}']")[:, k] * scale
                ax.fill_between(tt, b[:, k] - s, b[:, k] + s, color=line.get_color(), alpha=0.2, lw=0)
            if truth is not None and key in truth:
                ax.plot(tt, _rows(truth[key], 3, f"truth['{key}']")[:, k] * scale, "--", color=line.get_color(),
                        lw=0.8)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small", ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def plot_psd(freq, psd_raw, psd_filtered=None, label="signal", unit="rad/s", title=None):
    """Power spectral densities on log-log axes, raw vs. filtered.

    freq: (F,) [Hz]; psd_raw, psd_filtered: (F,) or (F, k) (one column per axis) in unit²/Hz, e.g. from
    :func:`orient.welch_psd`. The DC bin (freq = 0) is not drawn.
    """
    f = np.asarray(freq, dtype=float)
    raw = _rows(psd_raw, None, "psd_raw") if np.ndim(psd_raw) == 2 else _rows(psd_raw, 1, "psd_raw")
    if raw.shape[0] != f.shape[0]:
        raise ValueError(f"psd_raw has {raw.shape[0]} bins, freq has {f.shape[0]}")
    filt = None
    if psd_filtered is not None:
        filt = _rows(psd_filtered, raw.shape[1], "psd_filtered")
        if filt.shape != raw.shape:
            raise ValueError(f"psd_filtered {filt.shape} and psd_raw {raw.shape} differ in shape")
    keep = f > 0
    fig, axes = _figure(1, height=4.0)
    ax = axes[0]
    names = _AXES if raw.shape[1] == 3 else [str(k) for k in range(raw.shape[1])]
    for k in range(raw.shape[1]):
        suffix = f" {names[k]}" if raw.shape[1] > 1 else ""
        (line,) = ax.loglog(f[keep], raw[keep, k], lw=0.9, alpha=0.6, label=f"raw{suffix}")
        if filt is not None:
            ax.loglog(f[keep], filt[keep, k], lw=1.2, color=line.get_color(), ls="--", label=f"filtered{suffix}")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"PSD [({unit})²/Hz]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small", ncol=2)
    fig.suptitle(title or f"{label}: power spectral density")
    return fig


def plot_histogram(data, bins=60, unit="", label="value", density=True, title=None):
    """Overlaid histograms (e.g. raw vs. filtered noise during rest).

    data: an array, or a dict {name: array} (each flattened; non-finite values dropped). bins: count or
    edges shared by all series (computed over all of them). density: normalise to a probability density.
    """
    series = data if isinstance(data, dict) else {label: data}
    clean = {}
    for name, v in series.items():
        v = np.asarray(v, dtype=float).ravel()
        clean[name] = v[np.isfinite(v)]
    allv = np.concatenate([v for v in clean.values()]) if clean else np.array([])
    if allv.size == 0:
        raise ValueError("plot_histogram: no finite values")
    edges = np.histogram_bin_edges(allv, bins=bins)
    fig, axes = _figure(1, height=4.0)
    ax = axes[0]
    for name, v in clean.items():
        ax.hist(v, bins=edges, density=density, histtype="stepfilled", alpha=0.45, label=f"{name} (σ={np.std(v):.3g})")
    ax.set_xlabel(f"{label} [{unit}]" if unit else label)
    ax.set_ylabel("density" if density else "count")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.suptitle(title or f"Histogram of {label}")
    return fig


def plot_error(t, errors, mask=None, title="Orientation error"):
    """Total, heading and inclination errors [deg] over time (one panel each).

    t: (N,) [s]. errors: an :func:`orient.errors` dict ('total_deg', 'heading_deg', 'inclination_deg'),
    or a dict {name: errors dict} to compare filters. mask: optional (N,) bool (e.g. BROAD's movement
    phase); samples outside it are shaded grey.
    """
    keys = ("total_deg", "heading_deg", "inclination_deg")
    series = {"error": errors} if "total_deg" in errors else errors
    fig, axes = _figure(3)
    for name, e in series.items():
        for ax, key in zip(axes, keys):
            v = np.asarray(e[key], dtype=float)
            ax.plot(_time(t, v.shape[0]), v, lw=0.9, label=name)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        tt = _time(t, m.shape[0], "t (mask)")
        for ax in axes:
            ax.fill_between(tt, 0, 1, where=~m, transform=ax.get_xaxis_transform(), color="grey", alpha=0.15, lw=0)
    for ax, key in zip(axes, keys):
        ax.set_ylabel(f"{key.split('_')[0]} [deg]")
        ax.grid(True, alpha=0.3)
        ax.set_ylim(bottom=0)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig
