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
    "decimate_minmax",
    "break_wraps",
    "plot_orientation",
    "plot_signals",
    "plot_biases",
    "plot_psd",
    "plot_histogram",
    "plot_error",
]

_AXES = ("x", "y", "z")
_EULER = ("roll", "pitch", "yaw")
#: Points drawn per curve at most: a figure is about 800 px wide, so 1000 min/max pairs lose nothing visible.
MAX_POINTS = 2000


def decimate_minmax(t, y, max_points=MAX_POINTS):
    """Thin a curve for display, keeping its peaks.

    t, y: (N,) arrays. If N > max_points, the samples are cut into max_points // 2 consecutive bins
    and each bin is replaced by its smallest and its largest finite sample, in time order (a bin with no
    finite sample gives NaN, i.e. a gap in the line). Returns (t, y) of at most max_points (+ tail) points.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    nb = max(1, int(max_points) // 2)
    if n <= max(2, int(max_points)):
        return t, y
    per = n // nb
    m = per * nb
    yb = y[:m].reshape(nb, per)
    fin = np.isfinite(yb)
    imin = np.argmin(np.where(fin, yb, np.inf), axis=1)
    imax = np.argmax(np.where(fin, yb, -np.inf), axis=1)
    first, second = np.minimum(imin, imax), np.maximum(imin, imax)
    base = np.arange(nb) * per
    idx = np.empty(2 * nb, dtype=np.intp)
    idx[0::2] = base + first
    idx[1::2] = base + second
    empty = np.repeat(~fin.any(axis=1), 2)
    tt = np.concatenate([t[idx], t[m:]])
    yy = np.concatenate([np.where(empty, np.nan, y[idx]), y[m:]])
    return tt, yy


def _unwrap_deg(y):
    """Angles [deg] made continuous across the ±180° wrap (NaN kept; the unwrapping continues over gaps)."""
    y = np.asarray(y, dtype=float)
    out = np.full_like(y, np.nan)
    idx = np.flatnonzero(np.isfinite(y))
    if idx.size:
        d = np.diff(y[idx])
        d = (d + 180.0) % 360.0 - 180.0
        out[idx] = y[idx[0]] + np.concatenate([[0.0], np.cumsum(d)])
    return out


def break_wraps(t, deg, max_points=MAX_POINTS):
    """An angle [deg] in (-180, 180] prepared for a line plot: thinned with :func:`decimate_minmax` (on the
    unwrapped angle, so that a bin across the wrap keeps its true extent), wrapped back to ±180°, with a
    NaN inserted wherever the line would jump by more than 180° (so no vertical line crosses the panel).
    """
    tt, yy = decimate_minmax(t, _unwrap_deg(deg), max_points)
    yy = (yy + 180.0) % 360.0 - 180.0
    jump = np.flatnonzero(np.abs(np.diff(yy)) > 180.0) + 1
    if jump.size:
        tt = np.insert(tt, jump, np.nan)
        yy = np.insert(yy, jump, np.nan)
    return tt, yy


def _thin(t, n, max_points=MAX_POINTS):
    """Indices of at most about max_points evenly spaced samples out of n (for smooth curves and bands)."""
    step = max(1, int(np.ceil(n / max_points)))
    return np.arange(0, n, step)


def new_figure(width, height, nrows=1, ncols=1, left=0.9, right=0.25, top=0.55, bottom=0.5, hspace=0.12,
               wspace=0.12, **subplots_kw):
    """A Figure on the Agg canvas with an (nrows, ncols) array of axes and fixed margins in inches.

    Fixed margins instead of matplotlib's constrained layout, which draws the figure once more to measure
    its texts (about half the rendering time of a figure). hspace / wspace: gaps as fractions of the mean
    axes height / width.
    """
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **subplots_kw)
    fig.subplots_adjust(left=left / width, right=1 - right / width, top=1 - top / height, bottom=bottom / height,
                        hspace=hspace, wspace=wspace)
    return fig, axes


def _figure(nrows, ncols=1, height=2.2, width=9.0, sharex=True):
    fig, axes = new_figure(width, max(2.5, height * nrows), nrows, ncols, sharex=sharex)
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


def plot_orientation(t, result, reference=None, labels=None, title="Orientation", max_points=MAX_POINTS):
    """Roll, pitch and yaw [deg] over time, one panel each.

    t: (N,) time [s]. result: an ``update_batch`` dict, (N, 4) quaternions [w x y z] or (N, 3) Euler
    angles [deg]; or a dict {name: any of those} to overlay several filters (a dict that has a 'quat' or
    'euler_deg' key is taken as one result). reference: optional
    orientation (same forms; NaN rows are gaps) drawn in black under the estimates.
    Roll and yaw are drawn with :func:`break_wraps` (no vertical lines at ±180°), every curve thinned to
    max_points with peaks kept.
    """
    series = result if (isinstance(result, dict) and "quat" not in result and "euler_deg" not in result) else {
        (labels or "estimate"): result
    }
    fig, axes = _figure(3)

    def draw(tt, e, **kw):
        for k, ax in enumerate(axes):
            if k == 1:
                x, y = decimate_minmax(tt, e[:, k], max_points)
            else:
                x, y = break_wraps(tt, e[:, k], max_points)
            ax.plot(x, y, **kw)
            kw.pop("label", None)

    if reference is not None:
        e = _euler_deg(reference)
        draw(_time(t, e.shape[0], "t (reference)"), e, color="k", lw=2.2, alpha=0.35, label="reference")
    for i, (name, r) in enumerate(series.items()):
        e = _euler_deg(r)
        draw(_time(t, e.shape[0]), e, color=f"C{i}", lw=0.9, label=name)
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"{_EULER[k]} [deg]")
        ax.grid(True, alpha=0.3)
        if k != 1:
            ax.set_ylim(-185, 185)
            ax.set_yticks([-180, -90, 0, 90, 180])
    axes[0].legend(loc="upper right", fontsize="small", ncol=2)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def plot_signals(t, raw, unbiased, label="gyr", unit="rad/s", title=None, max_points=MAX_POINTS):
    """Raw vs. unbiased (filtered) sensor signal: one row per axis, raw on the left, unbiased on the
    right, on the same y scale (so that neither hides the other and the removed bias shows as a shift).

    t: (N,) [s]; raw, unbiased: (N, 3) in `unit` (e.g. the gyroscope input and ``result['rate']``).
    Curves are thinned to max_points with their peaks kept (:func:`decimate_minmax`).
    """
    raw = _rows(raw, 3, "raw")
    unbiased = _rows(unbiased, 3, "unbiased")
    if raw.shape != unbiased.shape:
        raise ValueError(f"raw {raw.shape} and unbiased {unbiased.shape} differ in shape")
    tt = _time(t, raw.shape[0])
    fig, axes = new_figure(10.0, 5.8, 3, 2, top=0.75, wspace=0.05, sharex=True, sharey="row")
    for k in range(3):
        for c, (name, arr, color) in enumerate((("raw", raw, "C0"), ("unbiased", unbiased, "C1"))):
            ax = axes[k, c]
            ax.plot(*decimate_minmax(tt, arr[:, k], max_points), lw=0.7, color=color)
            ax.grid(True, alpha=0.3)
            if k == 0:
                ax.set_title(name, fontsize="medium", color=color)
        axes[k, 0].set_ylabel(f"{label} {_AXES[k]} [{unit}]")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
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
        keep = _thin(tt, tt.shape[0])  # biases and σ are smooth: evenly spaced samples suffice
        for k in range(3):
            (line,) = ax.plot(tt[keep], b[keep, k], lw=1.0, label=_AXES[k])
            if sigma is not None and key in sigma:
                s = _rows(sigma[key], 3, f"sigma['{key}']")[keep, k] * scale
                ax.fill_between(tt[keep], b[keep, k] - s, b[keep, k] + s, color=line.get_color(), alpha=0.2, lw=0)
            if truth is not None and key in truth:
                ax.plot(tt[keep], _rows(truth[key], 3, f"truth['{key}']")[keep, k] * scale, "--",
                        color=line.get_color(), lw=0.8)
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
        # Raw: a broad pale line; filtered: a thin dashed dark one on top, so both show where they coincide.
        (line,) = ax.loglog(f[keep], raw[keep, k], lw=2.6, alpha=0.45, label=f"raw{suffix}")
        if filt is not None:
            ax.loglog(f[keep], filt[keep, k], lw=1.0, color=line.get_color(), ls=(0, (4, 2)),
                      label=f"filtered{suffix}")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"PSD [({unit})²/Hz]")
    ax.grid(True, alpha=0.3)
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


def plot_error(t, errors, mask=None, title="Orientation error", max_points=MAX_POINTS):
    """Total, heading and inclination errors [deg] over time (one panel each).

    t: (N,) [s]. errors: an :func:`orient.errors` dict ('total_deg', 'heading_deg', 'inclination_deg'),
    or a dict {name: errors dict} to compare filters. mask: optional (N,) bool (e.g. BROAD's movement
    phase); samples outside it are shaded grey. Curves are thinned to max_points, peaks kept.
    """
    keys = ("total_deg", "heading_deg", "inclination_deg")
    series = {"error": errors} if "total_deg" in errors else errors
    fig, axes = _figure(3)
    for name, e in series.items():
        for ax, key in zip(axes, keys):
            v = np.asarray(e[key], dtype=float)
            ax.plot(*decimate_minmax(_time(t, v.shape[0]), v, max_points), lw=0.9, label=name)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        tt = _time(t, m.shape[0], "t (mask)")
        # One grey span per run of unscored samples.
        edges = np.flatnonzero(np.diff(np.concatenate([[0], (~m).astype(np.int8), [0]])))
        for b, e in zip(edges[0::2], edges[1::2]):
            for ax in axes:
                ax.axvspan(tt[b], tt[min(e, tt.shape[0] - 1)], color="grey", alpha=0.15, lw=0)
    for ax, key in zip(axes, keys):
        ax.set_ylabel(f"{key.split('_')[0]} [deg]")
        ax.grid(True, alpha=0.3)
        ax.set_ylim(bottom=0)
    axes[0].legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig
