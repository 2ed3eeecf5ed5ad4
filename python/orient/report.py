"""Render the figures and the HTML page of ``orient report`` / ``orient sensitivity --plot``.

Usage: ``python3 -m orient.report DIR``. DIR holds the numbers written by the C++ command:

* ``analysis.json``  — ``orient analyze --series`` output (statistics, PSDs in dB, histograms per sensor
  and axis, on the still stretches and on the whole recording);
* ``trace.npy`` (or else ``trace.csv``) — per-sample raw signals, filter outputs, biases with σ,
  orientation and, with a reference, the errors and the reference orientation (columns in
  include/orient/report.hpp, ``writeTraceCsv``; for the .npy, named in report.json ``trace_npy_columns``);
* ``report.json``    — what was run (input, sample rate, reference, RMSE);
* ``sensitivity.json`` + ``sensitivity_series.csv`` — ``orient sensitivity --plot`` output.

Whatever of these is present is drawn into ``DIR/index.html``, one self-contained page (the figures are
embedded as PNG data, the 3D replay's script and data are inline: it opens without network or any other
file). Each figure is also written as a PNG file beside it. The page opens with what is looked for
first: the 3D replay of the orientation beside the reference, the orientation and its error against the
reference, the bias estimates; then the raw and unbiased signals, the noise-power tables, spectra and
histograms.

Speed: every time-series curve is thinned for display to a few thousand points with each bin's minimum
and maximum kept (:func:`orient.plot.decimate_minmax`: peaks survive, nothing is averaged away), and
the figures are drawn in parallel worker processes when processors are idle (one per idle processor, at
most 4; ``ORIENT_REPORT_JOBS=N`` sets the number).
"""

import base64
import html
import io
import json
import math
import os
import sys

import numpy as np

from . import plot as _plot

_AXES = ("x", "y", "z")
# key, what, unit, raw column prefix, filtered column prefix (the trace.csv names, read only through _cols)
_SENSORS = (
    ("gyr", "angular rate ω", "rad/s", "gyr", "rate"),
    ("acc", "specific force / linear acceleration a", "m/s²", "acc", "lin_acc"),
    ("mag", "magnetic field m", "µT", "mag", "field"),
)
_DPI = 90
# The 3D replay: at most this many frames, about this many per second of recording.
_REPLAY_MAX_FRAMES = 3600
_REPLAY_RATE_HZ = 20.0


def _figure(nrows, ncols=1, height=2.2, width=9.0, sharex=True, **kw):
    return _plot.new_figure(width, max(2.5, height * nrows), nrows, ncols, sharex=sharex, **kw)


def _read_csv(path):
    """CSV with a header row -> dict of column name -> float array ("nan" accepted)."""
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=float, ndmin=2)
    if data.shape[0] == 0:
        data = np.empty((0, len(header)))
    return {name: data[:, k] for k, name in enumerate(header)}


def _cols(tr, prefix):
    """The x, y, z columns `prefix`_x.. of the trace as an (N, 3) array."""
    return np.column_stack([tr[f"{prefix}_{a}"] for a in _AXES])


def _cols_named(tr, names):
    return np.column_stack([tr[n] for n in names])


# ---- figures (each a function of plain arrays, run in a worker process) -----------------------------


def _fig_orientation(t, eul, ref_eul):
    title = "Orientation: estimate" + (" against the reference" if ref_eul is not None else "")
    return _plot.plot_orientation(t, eul, reference=ref_eul, title=title)


def _fig_signals(t, raw, filt, key, label, unit):
    return _plot.plot_signals(t, raw, filt, label=key, unit=unit, title=f"{key}: raw and unbiased ({label})")


def _fig_biases(t, est, sig):
    return _plot.plot_biases(t, est, sigma=sig, title="Bias estimates with ±σ bands (filter covariance)")


def _fig_error(t, errs, mask):
    return _plot.plot_error(t, errs, mask=mask, title="Error against the reference")


def _scope(axis_entry):
    """The scope drawn for an axis: the still stretches if analysed, else the whole recording."""
    if axis_entry.get("still"):
        return "still", axis_entry["still"]
    return "whole", axis_entry["whole"]


def _db(values):
    return np.asarray([np.nan if v is None else v for v in values], dtype=float)


def _fig_spectra(analysis, key, unit):
    """Per axis (columns): the two PSDs on top, their difference (raw − filtered, dB) below."""
    fig, axes = _plot.new_figure(11.0, 5.0, 2, 3, left=0.8, top=0.75, wspace=0.22, hspace=0.08, sharex=True,
                                 gridspec_kw={"height_ratios": [2.2, 1]})
    lo, hi = analysis["band_hz"]
    for j, a in enumerate(_AXES):
        name, sc = _scope(analysis[key][a])
        psd = sc["psd"]
        f = np.asarray(psd["freq_hz"], dtype=float)
        raw, flt = _db(psd["raw_db"]), _db(psd["filtered_db"])
        keep = f > 0
        top, bot = axes[0, j], axes[1, j]
        top.semilogx(f[keep], raw[keep], lw=2.6, color="C0", alpha=0.55, label="raw")
        top.semilogx(f[keep], flt[keep], lw=1.0, color="C3", ls=(0, (4, 2)), label="filtered")
        diff = raw[keep] - flt[keep]
        bot.semilogx(f[keep], diff, lw=1.0, color="k")
        bot.axhline(0.0, color="grey", lw=0.6)
        # At least ±0.5 dB, so that a difference of a few hundredths of a dB looks as small as it is.
        span = max(0.5, float(np.nanmax(np.abs(diff))) * 1.1) if np.isfinite(diff).any() else 0.5
        bot.set_ylim(-span, span)
        for ax in (top, bot):
            ax.axvspan(lo, hi, color="grey", alpha=0.08, lw=0)
            ax.grid(True, alpha=0.3)
            ax.minorticks_off()  # log-axis minor ticks cost more to draw than the rest of the figure
        top.set_title(f"{a} ({name}): {sc['noise_reduction_db']:.2f} dB in band, "
                      f"{sc['power_reduction_db']:.2f} dB incl. DC", fontsize="small")
        bot.set_xlabel("frequency [Hz]")
        if j == 0:
            top.set_ylabel(f"PSD [dB re ({unit})²/Hz]")
            bot.set_ylabel("raw − filtered [dB]")
    axes[0, 0].legend(fontsize="small")
    fig.suptitle(f"{key}: Welch power spectral density, raw vs filtered (grey: band of the noise figure)")
    return fig


def _fig_histograms(analysis, key, unit):
    """Per axis: the raw and the filtered distribution about their own means (the means, which differ by
    bias and gravity, are in the legend), as densities so that different bin widths compare."""
    fig, axes = _figure(1, ncols=3, height=3.4, width=11.0, sharex=False, left=0.7, top=0.75, bottom=0.6,
                        wspace=0.18)
    for j, a in enumerate(_AXES):
        name, sc = _scope(analysis[key][a])
        h = sc["histogram"]
        ax = axes[0, j]
        for which, color, fill in (("raw", "C0", True), ("filtered", "C3", False)):
            edges = np.asarray(h[f"{which}_edges"], dtype=float)
            counts = np.asarray(h[f"{which}_counts"], dtype=float)
            widths = np.diff(edges)
            total = counts.sum()
            dens = counts / (total * widths) if total > 0 else counts
            st = sc[which]
            label = f"{which}: mean {st['mean']:.4g}, σ {st['std']:.3g}"
            if fill:
                ax.stairs(dens, edges - st["mean"], fill=True, color=color, alpha=0.45, label=label)
            else:
                ax.stairs(dens, edges - st["mean"], color=color, lw=1.3, label=label)
        ax.set_title(f"{a} ({name})", fontsize="medium", y=1.0)
        ax.set_xlabel(f"{key} {a} − its mean [{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", loc="upper right")
        if j == 0:
            ax.set_ylabel(f"density [1/({unit})]")
    fig.suptitle(f"{key}: distributions, raw vs filtered, each about its own mean")
    return fig


def _fig_sensitivity(sens, series):
    t = series["t"]
    fig, axes = _figure(1, height=4.5)
    ax = axes[0, 0]
    for i, run in enumerate(sens["runs"]):
        tt, d = _plot.decimate_minmax(t, np.maximum(series[f"diff_{i}_deg"], 1e-3))
        label = run.get("label") or ("rel " if run.get("relative") else "") + str([round(v, 4) for v in run["q"]])
        ax.semilogy(tt, d, lw=1.0, label=f"{label} (start {run['initial_diff_deg']:.1f}°)")
    for thr in sens["thresholds_deg"]:
        ax.axhline(thr, color="k", lw=0.7, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle to the correct run [deg]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.suptitle("Initial-orientation sensitivity: difference to the run from the filter's own initialisation")
    return fig


# ---- tables -----------------------------------------------------------------------------------------


def _fmt(v, nd=2):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{nd}f}"


def _fmt_g(v, unit):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.4g} {html.escape(unit)}"


def _analysis_table(analysis):
    rows = []
    for key, _, unit, _, _ in _SENSORS:
        if not analysis.get(key):
            continue
        for a in _AXES:
            e = analysis[key][a]
            st, wh = e.get("still"), e.get("whole")
            main = st or wh
            cells = [key, a, _fmt(st and st["noise_reduction_db"]), _fmt(wh and wh["noise_reduction_db"]),
                     _fmt(st and st["power_reduction_db"]), _fmt(wh and wh["power_reduction_db"]),
                     _fmt_g(main["raw"]["std"], unit), _fmt_g(main["filtered"]["std"], unit)]
            rows.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    head = ("<tr><th>sensor</th><th>axis</th><th>noise reduction, still [dB]</th><th>noise reduction, whole [dB]</th>"
            "<th>power reduction incl. DC, still [dB]</th><th>power reduction incl. DC, whole [dB]</th>"
            "<th>σ raw (std. dev.)</th><th>σ filtered (std. dev.)</th></tr>")
    return '<table class="num">' + head + "".join(rows) + "</table>"


def _bias_table(tr, has_mag):
    """Final bias estimates ±σ per sensor and axis (gyroscope in deg/s)."""
    rows = []
    spec = [("gyroscope x<sub>g</sub>", "gyr", "deg/s", math.degrees(1.0)), ("accelerometer x<sub>a</sub>", "acc",
                                                                           "m/s²", 1.0)]
    if has_mag:
        spec.append(("magnetometer x<sub>m</sub> (hard iron)", "mag", "µT", 1.0))
    for label, key, unit, scale in spec:
        b, s = _cols(tr, f"bias_{key}")[-1] * scale, _cols(tr, f"sigma_{key}")[-1] * scale
        cells = "".join(f"<td>{b[k]:+.4g} ± {s[k]:.2g}</td>" for k in range(3))
        rows.append(f"<tr><td class='l'>{label}</td>{cells}<td>{unit}</td></tr>")
    return ('<table class="num"><tr><th>bias at the end</th><th>x</th><th>y</th><th>z</th><th>unit</th></tr>'
            + "".join(rows) + "</table>")


def _sensitivity_table(sens):
    thr = sens["thresholds_deg"]
    head = "<tr><th>start</th><th>q0 used</th><th>initial diff [deg]</th>" + "".join(
        f"<th>stays within {t:g}° after [s]</th>" for t in thr) + (
        "<th>final diff [deg]</th><th>final heading [deg]</th><th>final inclination [deg]</th></tr>")
    rows = []
    for run in sens["runs"]:
        st = run["settle_time_s"]
        label = run.get("label") or (("relative " if run.get("relative") else "") + str(run["q"]))
        cells = [html.escape(label), html.escape(str([round(v, 4) for v in run["q0"]])), _fmt(run["initial_diff_deg"])]
        cells += ["never" if st.get(k) is None else _fmt(st[k]) for k in st]
        cells += [_fmt(run["final_diff_deg"], 3), _fmt(run.get("final_heading_diff_deg"), 3),
                  _fmt(run.get("final_inclination_diff_deg"), 3)]
        rows.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    return '<table class="num">' + head + "".join(rows) + "</table>"


# ---- the 3D replay ------------------------------------------------------------------------------------


def _replay_data(t, tr, frame):
    """The replay's frames: time, estimate and (if any) reference quaternions, thinned to about
    _REPLAY_RATE_HZ frames per second and at most _REPLAY_MAX_FRAMES, rounded to 4 decimals (the
    rounding moves a box corner by less than a pixel)."""
    n = t.shape[0]
    dur = float(t[-1] - t[0]) if n > 1 else 0.0
    frames = int(min(_REPLAY_MAX_FRAMES, max(2, dur * _REPLAY_RATE_HZ + 1)))
    idx = np.unique(np.round(np.linspace(0, n - 1, min(n, frames))).astype(int))

    def flat(a, nd):
        return [None if not math.isfinite(v) else round(float(v), nd) for v in a.ravel()]

    data = {"frame": frame, "t": flat(t[idx], 3), "q": flat(_cols_named(tr, ("qw", "qx", "qy", "qz"))[idx], 4)}
    if "ref_qw" in tr:
        data["ref"] = flat(_cols_named(tr, ("ref_qw", "ref_qx", "ref_qy", "ref_qz"))[idx], 4)
    if "err_total_deg" in tr:
        data["err"] = flat(tr["err_total_deg"][idx], 2)
    return data


def _replay_html(data):
    js_path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "viewer.js")
    with open(js_path, encoding="utf-8") as f:
        js = f.read()
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    ref_note = ("left: the filter's estimate, right: the reference" if "ref" in data
                else "the filter's estimate (no reference given)")
    return (
        '<section id="replay"><h2>3D replay</h2>'
        f"<p class='note'>The sensor as a board with its body axes (x red, y green, z blue) in the earth frame "
        f"({html.escape(data['frame'].upper())}, grid on the ground, N and E marked); {ref_note}. "
        "Drag the slider or press play; drag a view to turn the camera.</p>"
        '<div class="replay-views"><figure><canvas id="replay-est" width="420" height="320"></canvas>'
        '<figcaption>estimate</figcaption></figure>'
        + ('<figure><canvas id="replay-ref" width="420" height="320"></canvas><figcaption>reference'
           '</figcaption></figure>' if "ref" in data else "")
        + '</div><div class="replay-ctl"><button id="replay-play" type="button">▶ play</button> '
        '<input id="replay-slider" type="range" min="0" max="0" value="0" step="1"> '
        '<select id="replay-speed"><option value="0.5">0.5×</option><option value="1" selected>1×</option>'
        '<option value="2">2×</option><option value="5">5×</option><option value="10">10×</option></select> '
        '</div><div id="replay-readout"></div>'
        f'<script type="application/json" id="replay-data">{payload}</script>'
        f"<script>{js}</script></section>")


# ---- rendering ------------------------------------------------------------------------------------------

_TASKS = []  # (file name, function, args): filled before the worker processes fork, read by index


# Titles at a fixed height: matplotlib otherwise measures every axes' tick labels at each draw to place
# the title clear of them (a fifth of the drawing time here, and no axes has ticks on top).
_RC = {"axes.titley": 1.0}


def _render_task(i):
    import matplotlib

    name, fn, args = _TASKS[i]
    with matplotlib.rc_context(_RC):
        fig = fn(*args)
        buf = io.BytesIO()
        # zlib level 3 instead of 6: a fifth of the encoding time for 1 % more bytes.
        fig.savefig(buf, dpi=_DPI, format="png", pil_kwargs={"compress_level": 3})
    return buf.getvalue()


def _idle_processors():
    """Processors not busy with other work (count minus the 1-minute load average, at least 1): a
    worker process costs about 40 % more processor time than drawing in this one (copy-on-write
    after fork), which pays only where a processor would otherwise stay idle."""
    n = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        load = 0.0
    return max(1, int(n - load + 0.5))


def _warm_up():
    """Draw a small figure once in the parent, so that the forked workers inherit matplotlib's font
    and text caches instead of each building its own."""
    import matplotlib

    with matplotlib.rc_context(_RC):
        fig, axes = _plot.new_figure(3.0, 2.0)
        axes[0, 0].plot([0, 1], [0, 1])
        axes[0, 0].set_title("warm-up μ σ ω °")
        axes[0, 0].set_xlabel("time [s]")
        fig.suptitle("x")
        fig.savefig(io.BytesIO(), dpi=_DPI, format="png")


def _render_all(tasks):
    """PNG bytes of every task, in order; in worker processes when there is more than one processor."""
    global _TASKS
    _TASKS = tasks
    workers = min(4, _idle_processors(), len(tasks))
    env = os.environ.get("ORIENT_REPORT_JOBS", "")
    if env.isdigit() and int(env) > 0:
        workers = min(int(env), len(tasks))
    try:
        if workers > 1:
            import multiprocessing as mp

            _warm_up()
            ctx = mp.get_context("fork")
            # Largest figures first so that the last one to finish is a small one.
            order = sorted(range(len(tasks)), key=lambda i: -_COST.get(tasks[i][1], 1))
            with ctx.Pool(workers) as pool:
                out = dict(zip(order, pool.map(_render_task, order, chunksize=1)))
            return [out[i] for i in range(len(tasks))]
        return [_render_task(i) for i in range(len(tasks))]
    finally:
        _TASKS = []


_COST = {_fig_signals: 3, _fig_spectra: 2, _fig_histograms: 2, _fig_orientation: 2}

_CSS = """body{font-family:sans-serif;max-width:1120px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1em}td,th{border:1px solid #bbb;padding:2px 8px}
table.num td{text-align:right}table.num td.l{text-align:left}th{background:#eee}figure{margin:1em 0}
img{max-width:100%;border:1px solid #ddd}figcaption{color:#555}code{background:#f4f4f4}
.summary{font-size:1.05em}.note{color:#555}.replay-views{display:flex;gap:12px;flex-wrap:wrap}
.replay-views figure{margin:0}canvas{border:1px solid #ccc;background:#fff;cursor:grab}
.replay-ctl{display:flex;align-items:center;gap:8px;margin:6px 0 0}#replay-slider{flex:1}
#replay-readout{font-family:monospace;font-size:0.9em;white-space:pre;margin:4px 0 1em;min-height:1.2em}"""


def render(out_dir):
    """Draw every figure whose numbers are in `out_dir` and write `out_dir/index.html`. Returns the PNGs."""
    meta = _load_json(os.path.join(out_dir, "report.json")) or {}
    analysis = _load_json(os.path.join(out_dir, "analysis.json"))
    trace_path = os.path.join(out_dir, "trace.csv")
    title = "orient report" + (f": {html.escape(os.path.basename(str(meta.get('input', ''))))}" if meta else "")
    head, tasks, sections = [], [], []  # sections: (html before the figures, [(task index, caption)])

    def add(name, fn, args, caption):
        tasks.append((name, fn, args))
        return (len(tasks) - 1, caption)

    if meta:
        head.append("<p class='summary'>Input <code>{}</code>: {} samples, {:.1f} s at {:.3f} Hz, filter {}, frame "
                    "{}.</p>".format(html.escape(str(meta.get("input"))), meta.get("samples"),
                                     meta.get("duration_s", 0.0), meta.get("fs_hz", 0.0), meta.get("filter", "ekf21")
                                     + (" (model {}{})".format(html.escape(str(meta["model"])),
                                                               ", preset " + html.escape(str(meta["preset"]))
                                                               if meta.get("preset") else "")
                                        if meta.get("model") else ""),
                                     meta.get("frame", "enu")))
    if meta.get("rmse_deg"):
        r = meta["rmse_deg"]
        src = meta.get("reference_source", "given")
        ref = html.escape(str(meta.get("reference")))
        ref_txt = f"the input's own optical reference (opt_quat of <code>{ref}</code>)" if src != "given" else (
            f"<code>{ref}</code>")
        head.append(f"<p class='summary'><b>RMSE against {ref_txt}</b>: total <b>{r['total']:.3f}°</b>, heading "
                    f"{r['heading']:.3f}°, inclination {r['inclination']:.3f}°.</p>")

    tr = None
    npy_path = os.path.join(out_dir, "trace.npy")
    if os.path.exists(npy_path) and meta.get("trace_npy_columns"):
        data = np.load(npy_path)
        cols = meta["trace_npy_columns"]
        if data.ndim != 2 or data.shape[1] != len(cols):
            raise ValueError(f"{npy_path}: shape {data.shape} does not match the {len(cols)} columns of report.json")
        tr = {name: data[:, k] for k, name in enumerate(cols)}
    elif os.path.exists(trace_path):
        tr = _read_csv(trace_path)
    if tr is not None and tr["t"].shape[0] > 0:
        t = tr["t"] - tr["t"][0]
        has_mag = bool(meta.get("has_mag", np.isfinite(tr["mag_x"]).any()))
        has_ref = "ref_roll_deg" in tr
        eul = _cols_named(tr, ("roll_deg", "pitch_deg", "yaw_deg"))
        ref_eul = _cols_named(tr, ("ref_roll_deg", "ref_pitch_deg", "ref_yaw_deg")) if has_ref else None
        head.append(_replay_html(_replay_data(tr["t"], tr, str(meta.get("frame", "enu")))))
        first = [add("orientation.png", _fig_orientation, (t, eul, ref_eul),
                     "Roll, pitch, yaw (ZYX) of the estimate" + (" (blue) and the reference (grey)" if has_ref else "")
                     + "; lines break where an angle wraps at ±180°.")]
        if "err_total_deg" in tr:
            errs = {k: tr[f"err_{k}"] for k in ("total_deg", "heading_deg", "inclination_deg")}
            first.append(add("error.png", _fig_error, (t, errs, tr["err_mask"] > 0.5),
                             "Error against the reference (grey: samples outside the scored phase)."))
        keys = ["bias_gyr", "bias_acc"] + (["bias_mag"] if has_mag else [])
        est = {k: _cols(tr, k) for k in keys}
        sig = {k: _cols(tr, k.replace("bias", "sigma")) for k in keys}
        first.append(add("biases.png", _fig_biases, (t, est, sig),
                         "Bias estimates x_g (deg/s), x_a (m/s²), x_m (µT) with ±σ bands from the filter's covariance."))
        sections.append(("<h2>Orientation, error, biases</h2>" + _bias_table(tr, has_mag), first))
        sig_figs = []
        for key, label, unit, rp, fp in _SENSORS:
            if key == "mag" and not has_mag:
                continue
            sig_figs.append(add(f"signals_{key}.png", _fig_signals, (t, _cols(tr, rp), _cols(tr, fp), key, label, unit),
                                f"{key}: raw (left) and unbiased (right) on the same scale ({label}); each curve "
                                "thinned for display with every bin's minimum and maximum kept."))
        sections.append(("<h2>Raw and unbiased signals</h2>", sig_figs))
    if analysis:
        lo, hi = analysis["band_hz"]
        text = ("<h2>Noise-power reduction</h2>"
                f"<p>Band {lo:g}–{hi:g} Hz; still stretches: {analysis['still_samples']} samples in "
                f"{len(analysis['still_segments_s'])} stretches. "
                "“Filtered” is the filter's output: ω = gyr − x<sub>g</sub>; a = acc − x<sub>a</sub> − Rᵀ(0,0,g); "
                "m = mag − x<sub>m</sub>. The in-band figure compares Welch PSDs with each window's mean "
                "removed; “incl. DC” compares mean squares (bias and gravity included). σ: standard deviation "
                "over the still stretches (else the whole recording), in the sensor's unit.</p>"
                + _analysis_table(analysis))
        figs = []
        for key, _, unit, _, _ in _SENSORS:
            if not analysis.get(key):
                continue
            figs.append(add(f"spectra_{key}.png", _fig_spectra, (analysis, key, unit),
                            f"{key}: power spectral density, raw (broad blue) and filtered (dashed red); below, "
                            "their difference."))
            figs.append(add(f"histograms_{key}.png", _fig_histograms, (analysis, key, unit),
                            f"{key}: distributions of raw and filtered samples, each about its own mean."))
        sections.append((text, figs))

    sens = _load_json(os.path.join(out_dir, "sensitivity.json"))
    sens_series = os.path.join(out_dir, "sensitivity_series.csv")
    if sens and os.path.exists(sens_series):
        fig = add("sensitivity.png", _fig_sensitivity, (sens, _read_csv(sens_series)),
                  "Angle between each wrongly started run and the correct run (dotted: thresholds).")
        sections.append(("<h2>Initial-orientation sensitivity</h2>" + _sensitivity_table(sens), [fig]))

    pngs = _render_all(tasks)
    for (name, _, _), png in zip(tasks, pngs):
        with open(os.path.join(out_dir, name), "wb") as f:
            f.write(png)

    body = [f"<h1>{title}</h1>"] + head
    for text, figs in sections:
        body.append(text)
        for i, caption in figs:
            name = tasks[i][0]
            data = base64.b64encode(pngs[i]).decode("ascii")
            body.append(f'<figure><img src="data:image/png;base64,{data}" data-file="{name}" '
                        f'alt="{html.escape(caption)}"><figcaption>{html.escape(caption)} '
                        f'(<a href="{name}">{name}</a>)</figcaption></figure>')
    # After load, mark each figure that decoded (naturalWidth > 0) and count them on <body>, so that a
    # headless browser's DOM dump tells whether every figure loaded.
    script = ("<script>window.addEventListener('load',function(){var n=0,im=document.images;"
              "for(var i=0;i<im.length;i++){var ok=im[i].complete&&im[i].naturalWidth>0;"
              "im[i].setAttribute('data-loaded',ok?'1':'0');if(ok)n++;}"
              "document.body.setAttribute('data-figures',im.length);"
              "document.body.setAttribute('data-figures-loaded',n);});</script>")
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{}</style>"
            "{}</head><body>\n{}\n</body></html>\n").format(title, _CSS, script, "\n".join(body))
    with open(os.path.join(out_dir, "index.html"), "w", encoding="utf-8") as f:
        f.write(page)
    return [name for name, _, _ in tasks]


def _load_json(path):
    if not os.path.exists(path):
        return None
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0] in ("-h", "--help"):
        print("usage: python3 -m orient.report DIR", file=sys.stderr)
        return 2
    out_dir = argv[0]
    if not os.path.isdir(out_dir):
        print(f"orient.report: {out_dir}: not a directory", file=sys.stderr)
        return 4
    names = render(out_dir)
    if not names:
        print(f"orient.report: {out_dir}: nothing to draw (no trace.csv, analysis.json or sensitivity.json)",
              file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
