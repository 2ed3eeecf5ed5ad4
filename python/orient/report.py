"""Render the figures and the HTML page of ``orient report`` / ``orient sensitivity --plot``.

Usage: ``python3 -m orient.report DIR``. DIR holds the numbers written by the C++ command:

* ``analysis.json``  — ``orient analyze --series`` output (statistics, PSDs in dB, histograms per sensor
  and axis, on the still stretches and on the whole recording);
* ``trace.csv``      — per-sample raw signals, filter outputs, biases with σ, orientation and, with a
  reference, the errors (columns in include/orient/report.hpp, ``writeTraceCsv``);
* ``report.json``    — what was run (input, sample rate, reference, RMSE);
* ``sensitivity.json`` + ``sensitivity_series.csv`` — ``orient sensitivity --plot`` output.

Whatever of these is present is drawn: PNG files beside ``DIR/index.html``, which references them with
relative paths (open it in a browser). Figures are built with :mod:`orient.plot` where it has the
figure, else directly with matplotlib (Agg canvas, no display needed).
"""

import html
import json
import math
import os
import sys

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

try:  # the package's figure functions (owned by orient.plot); optional
    from . import plot as _plot
except Exception:  # pragma: no cover - the extension or plot module is missing
    _plot = None

_AXES = ("x", "y", "z")
_SENSORS = (
    ("gyr", "angular rate ω", "rad/s", "gyr", "rate"),
    ("acc", "specific force / linear acceleration a", "m/s²", "acc", "lin_acc"),
    ("mag", "magnetic field m", "µT", "mag", "field"),
)
_DPI = 90


def _figure(nrows, ncols=1, height=2.2, width=9.0, sharex=True):
    fig = Figure(figsize=(width, max(2.5, height * nrows)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes


def _read_csv(path):
    """CSV with a header row -> dict of column name -> float array ("nan" accepted)."""
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip().split(",")
    data = np.genfromtxt(path, delimiter=",", skip_header=1, dtype=float)
    if data.ndim == 1:
        data = data.reshape(-1, len(header))
    return {name: data[:, k] for k, name in enumerate(header)}


def _cols(tr, prefix):
    return np.column_stack([tr[f"{prefix}_{a}"] for a in _AXES])


def _save(fig, out_dir, name):
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=_DPI)
    return name


def _lines(t, series, ylabels, title):
    """Fallback: one panel per column of each (N, k) array in `series` (dict label -> array)."""
    k = next(iter(series.values())).shape[1]
    fig, axes = _figure(k)
    for j in range(k):
        ax = axes[j, 0]
        for label, arr in series.items():
            ax.plot(t, arr[:, j], lw=0.8, label=label)
        ax.set_ylabel(ylabels[j])
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize="small")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def _try_plot(name, *args, **kwargs):
    fn = getattr(_plot, name, None) if _plot is not None else None
    if fn is None:
        return None
    try:
        return fn(*args, **kwargs)
    except (TypeError, ValueError, ImportError):
        return None


def _fig_orientation(t, tr):
    eul = _cols_named(tr, ("roll_deg", "pitch_deg", "yaw_deg"))
    fig = _try_plot("plot_orientation", t, eul, title="Estimated orientation (roll, pitch, yaw)")
    return fig or _lines(t, {"estimate": eul}, ["roll [deg]", "pitch [deg]", "yaw [deg]"], "Estimated orientation")


def _cols_named(tr, names):
    return np.column_stack([tr[n] for n in names])


def _fig_signals(t, tr, key, label, unit, raw_prefix, filt_prefix):
    raw, filt = _cols(tr, raw_prefix), _cols(tr, filt_prefix)
    title = f"{key}: raw vs unbiased ({label})"
    fig = _try_plot("plot_signals", t, raw, filt, label=key, unit=unit, title=title)
    return fig or _lines(t, {"raw": raw, "unbiased": filt}, [f"{key} {a} [{unit}]" for a in _AXES], title)


def _fig_biases(t, tr, has_mag):
    keys = ["bias_gyr", "bias_acc"] + (["bias_mag"] if has_mag else [])
    est = {k: _cols(tr, k) for k in keys}
    sig = {k: _cols(tr, k.replace("bias", "sigma")) for k in keys}
    fig = _try_plot("plot_biases", t, est, sigma=sig, title="Bias estimates with ±σ bands")
    if fig is not None:
        return fig
    fig, axes = _figure(len(keys))
    for ax, k in zip(axes[:, 0], keys):
        for j in range(3):
            (ln,) = ax.plot(t, est[k][:, j], lw=1.0, label=_AXES[j])
            ax.fill_between(t, est[k][:, j] - sig[k][:, j], est[k][:, j] + sig[k][:, j], color=ln.get_color(),
                            alpha=0.2, lw=0)
        ax.set_ylabel(k)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle("Bias estimates with ±σ bands")
    return fig


def _scope(axis_entry):
    """The scope drawn for an axis: the still stretches if analysed, else the whole recording."""
    if axis_entry.get("still"):
        return "still", axis_entry["still"]
    return "whole", axis_entry["whole"]


def _fig_spectra(analysis, key, unit):
    fig, axes = _figure(3, height=2.4, sharex=True)
    for j, a in enumerate(_AXES):
        ax = axes[j, 0]
        name, sc = _scope(analysis[key][a])
        psd = sc["psd"]
        f = np.asarray(psd["freq_hz"], dtype=float)
        raw = np.asarray([np.nan if v is None else v for v in psd["raw_db"]], dtype=float)
        flt = np.asarray([np.nan if v is None else v for v in psd["filtered_db"]], dtype=float)
        keep = f > 0
        ax.semilogx(f[keep], raw[keep], lw=0.9, label="raw")
        ax.semilogx(f[keep], flt[keep], lw=0.9, ls="--", label="filtered")
        lo, hi = analysis["band_hz"]
        ax.axvspan(lo, hi, color="grey", alpha=0.08, lw=0)
        ax.set_ylabel(f"{a}: dB re ({unit})²/Hz")
        ax.set_title(f"{key} {a} ({name}): noise-power reduction {sc['noise_reduction_db']:.2f} dB in band, "
                     f"{sc['power_reduction_db']:.2f} dB incl. DC", fontsize="small")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize="small")
    axes[-1, 0].set_xlabel("frequency [Hz]")
    fig.suptitle(f"{key}: Welch power spectral density, raw vs filtered")
    return fig


def _fig_histograms(analysis, key, unit):
    fig, axes = _figure(3, ncols=2, height=2.2, width=10.0, sharex=False)
    for j, a in enumerate(_AXES):
        name, sc = _scope(analysis[key][a])
        h = sc["histogram"]
        for c, (which, color) in enumerate((("raw", "C0"), ("filtered", "C1"))):
            ax = axes[j, c]
            edges = np.asarray(h[f"{which}_edges"], dtype=float)
            counts = np.asarray(h[f"{which}_counts"], dtype=float)
            ax.stairs(counts, edges, fill=True, color=color, alpha=0.6)
            st = sc[which]
            ax.set_title(f"{which} {a} ({name}): mean {st['mean']:.4g}, σ {st['std']:.3g} {unit}", fontsize="small")
            ax.grid(True, alpha=0.3)
            if j == 2:
                ax.set_xlabel(f"{key} {a} [{unit}]")
    fig.suptitle(f"{key}: histograms, raw vs filtered")
    return fig


def _fig_error(t, tr):
    errs = {k: tr[f"err_{k}"] for k in ("total_deg", "heading_deg", "inclination_deg")}
    mask = tr["err_mask"] > 0.5
    fig = _try_plot("plot_error", t, errs, mask=mask, title="Error against the reference")
    return fig or _lines(t, {"error": np.column_stack(list(errs.values()))},
                         ["total [deg]", "heading [deg]", "inclination [deg]"], "Error against the reference")


def _fig_sensitivity(sens, series):
    t = series["t"]
    fig, axes = _figure(1, height=4.5)
    ax = axes[0, 0]
    for i, run in enumerate(sens["runs"]):
        d = series[f"diff_{i}_deg"]
        label = run.get("label") or ("rel " if run.get("relative") else "") + str([round(v, 4) for v in run["q"]])
        ax.semilogy(t, np.maximum(d, 1e-3), lw=1.0, label=f"{label} (start {run['initial_diff_deg']:.1f}°)")
    for thr in sens["thresholds_deg"]:
        ax.axhline(thr, color="k", lw=0.7, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle to the correct run [deg]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    fig.suptitle("Initial-orientation sensitivity: difference to the run from the filter's own initialisation")
    return fig


def _fmt(v, nd=2):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{nd}f}"


def _analysis_table(analysis):
    rows = []
    for key, _, unit, _, _ in _SENSORS:
        if not analysis.get(key):
            continue
        for a in _AXES:
            e = analysis[key][a]
            st, wh = e.get("still"), e.get("whole")
            rows.append(
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>".format(
                    key, a, _fmt(st and st["noise_reduction_db"]), _fmt(wh and wh["noise_reduction_db"]),
                    _fmt(st and st["power_reduction_db"]), _fmt(wh and wh["power_reduction_db"]),
                    _fmt((st or wh)["raw"]["std"], 5), _fmt((st or wh)["filtered"]["std"], 5)))
    head = ("<tr><th>sensor</th><th>axis</th><th>noise reduction, still [dB]</th><th>noise reduction, whole [dB]</th>"
            "<th>power reduction incl. DC, still [dB]</th><th>power reduction incl. DC, whole [dB]</th>"
            "<th>σ raw</th><th>σ filtered</th></tr>")
    return "<table>" + head + "".join(rows) + "</table>"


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
    return "<table>" + head + "".join(rows) + "</table>"


_CSS = """body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1em}td,th{border:1px solid #bbb;padding:2px 8px;text-align:right}
th{background:#eee}figure{margin:1em 0}img{max-width:100%;border:1px solid #ddd}figcaption{color:#555}
code{background:#f4f4f4}"""


def render(out_dir):
    """Draw every figure whose numbers are in `out_dir` and write `out_dir/index.html`. Returns the PNGs."""
    figures = []  # (file, caption)
    parts = []
    meta = _load_json(os.path.join(out_dir, "report.json")) or {}
    analysis = _load_json(os.path.join(out_dir, "analysis.json"))
    trace_path = os.path.join(out_dir, "trace.csv")
    title = "orient report" + (f": {html.escape(os.path.basename(str(meta.get('input', ''))))}" if meta else "")

    if meta:
        parts.append("<p>Input <code>{}</code>: {} samples, {:.1f} s at {:.3f} Hz, filter {}, frame {}.</p>".format(
            html.escape(str(meta.get("input"))), meta.get("samples"), meta.get("duration_s", 0.0),
            meta.get("fs_hz", 0.0), meta.get("filter", "ekf21"), meta.get("frame", "enu")))
    if meta.get("rmse_deg"):
        r = meta["rmse_deg"]
        parts.append("<p><b>RMSE against the reference</b> <code>{}</code>: total {:.3f}°, heading {:.3f}°, "
                     "inclination {:.3f}°.</p>".format(html.escape(str(meta.get("reference"))), r["total"],
                                                        r["heading"], r["inclination"]))
    if analysis:
        lo, hi = analysis["band_hz"]
        parts.append("<h2>Noise-power reduction</h2>")
        parts.append(f"<p>Band {lo:g}–{hi:g} Hz; still stretches: {analysis['still_samples']} samples in "
                     f"{len(analysis['still_segments_s'])} stretches. "
                     "“Filtered” is the filter's output: ω = gyr − x<sub>g</sub>; a = acc − x<sub>a</sub> − Rᵀ(0,0,g); "
                     "m = mag − x<sub>m</sub>. The in-band figure compares Welch PSDs with each window's mean "
                     "removed; “incl. DC” compares mean squares (bias and gravity included).</p>")
        parts.append(_analysis_table(analysis))

    if os.path.exists(trace_path):
        tr = _read_csv(trace_path)
        t = tr["t"]
        has_mag = bool(meta.get("has_mag", np.isfinite(tr["mag_x"]).any()))
        figures.append((_save(_fig_orientation(t, tr), out_dir, "orientation.png"), "Estimated orientation."))
        for key, label, unit, rp, fp in _SENSORS:
            if key == "mag" and not has_mag:
                continue
            figures.append((_save(_fig_signals(t, tr, key, label, unit, rp, fp), out_dir, f"signals_{key}.png"),
                            f"{key}: raw against unbiased ({label})."))
        figures.append((_save(_fig_biases(t, tr, has_mag), out_dir, "biases.png"),
                        "Bias estimates x_g, x_a, x_m with ±σ bands from the filter's covariance."))
        if "err_total_deg" in tr:
            figures.append((_save(_fig_error(t, tr), out_dir, "error.png"),
                            "Error against the reference (grey: samples outside the scored phase)."))
    if analysis:
        for key, _, unit, _, _ in _SENSORS:
            if not analysis.get(key):
                continue
            figures.append((_save(_fig_spectra(analysis, key, unit), out_dir, f"spectra_{key}.png"),
                            f"{key}: power spectral density, raw vs filtered (grey: band)."))
            figures.append((_save(_fig_histograms(analysis, key, unit), out_dir, f"histograms_{key}.png"),
                            f"{key}: histograms, raw vs filtered."))

    sens = _load_json(os.path.join(out_dir, "sensitivity.json"))
    sens_series = os.path.join(out_dir, "sensitivity_series.csv")
    if sens and os.path.exists(sens_series):
        parts.append("<h2>Initial-orientation sensitivity</h2>")
        parts.append(_sensitivity_table(sens))
        figures.append((_save(_fig_sensitivity(sens, _read_csv(sens_series)), out_dir, "sensitivity.png"),
                        "Angle between each wrongly started run and the correct run (dotted: thresholds)."))

    body = [f"<h1>{title}</h1>"] + parts + ["<h2>Figures</h2>"]
    for name, caption in figures:
        body.append(f'<figure><img src="{name}" alt="{html.escape(caption)}"><figcaption>{html.escape(caption)}'
                    "</figcaption></figure>")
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
    return [name for name, _ in figures]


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
