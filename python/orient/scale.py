"""Many recordings at once, on this machine or on a Dask cluster: :func:`run_files`.

Each recording (an IMU CSV file or a BROAD HDF5 trial) is one independent job: read, filter, write
its estimate, score it against the optical reference when the file has one. Without a client the
jobs run one after the other in this process; with a ``dask.distributed.Client`` each is one task
on the cluster and the results are gathered into one table, in the order of the inputs. The
figures do not depend on where a job ran: a job is a pure function of its file and parameters.
docs/scale.md says how to use a real cluster and what a recording costs.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from . import _orient

#: Suffixes taken as BROAD HDF5 trials; everything else is read as CSV.
HDF5_SUFFIXES = (".hdf5", ".h5")
#: Suffixes collected from a directory given in ``paths``.
INPUT_SUFFIXES = HDF5_SUFFIXES + (".csv",)

_FILTERS = {"ekf21": _orient.Ekf21, "madgwick": _orient.Madgwick, "mahony": _orient.Mahony}


def expand_inputs(paths):
    """The recordings named by ``paths`` (a path or a list): files as given, directories replaced by
    their ``*.hdf5``, ``*.h5`` and ``*.csv`` files (sorted, not recursive). Raises
    :class:`orient.IoError` for a path that does not exist."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    out = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            out.extend(sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in INPUT_SUFFIXES))
        elif p.is_file():
            out.append(p)
        else:
            raise _orient.IoError(f"{p}: no such file or directory")
    return out


#: Output formats of :func:`run_files` and the file suffix of each.
OUTPUT_FORMATS = {"npz": ".est.npz", "csv": ".est.csv"}


def _output_name(path, out_dir, taken, output):
    """out_dir/<stem>.est.npz (or .est.csv), with _2, _3, ... when two inputs share a stem."""
    stem = Path(path).stem
    name, k = stem, 1
    while name in taken:
        k += 1
        name = f"{stem}_{k}"
    taken.add(name)
    return str(Path(out_dir) / (name + OUTPUT_FORMATS[output]))


def _write_estimate(path, t, result):
    """``.npz``: ``t`` and every array of the filter's ``update_batch`` result, exact. ``.csv``: t,
    quaternion [w x y z], roll/pitch/yaw [deg] (and flags for Ekf21), 17 significant digits (every
    double round-trips; numpy's text writer makes this the slow format). Written to a temporary
    name and renamed, so a file that exists is complete."""
    tmp = path + ".part"
    if path.endswith(".npz"):
        with open(tmp, "wb") as f:
            np.savez(f, t=t, **result)
    else:
        cols = [t[:, None], result["quat"], result["euler_deg"]]
        names = ["t", "qw", "qx", "qy", "qz", "roll_deg", "pitch_deg", "yaw_deg"]
        fmt = ["%.17g"] * 8
        if "flags" in result:
            cols.append(result["flags"][:, None].astype(np.float64))
            names.append("flags")
            fmt.append("%d")
        np.savetxt(tmp, np.hstack(cols), delimiter=",", header=",".join(names), comments="", fmt=fmt)
    os.replace(tmp, path)


def run_file(path, out_path=None, filter="ekf21", use_mag=True, **params):
    """Run one recording; the job :func:`run_files` distributes. Returns its summary row.

    A BROAD trial (``.hdf5``/``.h5``) is filtered at its nominal rate (dt = 1 / sampling_rate, as
    ``orient eval`` does) and scored over its movement phase: ``total_deg``, ``heading_deg``,
    ``inclination_deg`` (RMSE) and ``n`` (samples scored), the figures of ``orient eval``. A CSV
    file is read as ``orient run`` reads it (default column names, SI units; dt from the time
    stamps) and has no reference (the figures are NaN, ``n`` = 0). The estimate goes to
    ``out_path`` (``.npz`` or ``.csv``, see :func:`run_files`) unless it is None.
    """
    path = str(path)
    t0 = time.perf_counter()
    if path.lower().endswith(HDF5_SUFFIXES):
        d = _orient.read_broad(path)
        rate = float(d["sampling_rate"])
        t_in = None
    else:
        d = _orient.read_csv(path)
        t = d["t"]
        rate = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 100.0
        t_in = t
    t_read = time.perf_counter()
    try:
        cls = _FILTERS[filter]
    except KeyError:
        raise _orient.UsageError(f"unknown filter '{filter}' (valid: {', '.join(_FILTERS)})") from None
    f = cls(rate, **params)
    mag = d.get("mag") if use_mag else None
    r = f.update_batch(d["gyr"], d["acc"], mag, t=t_in)
    t_filter = time.perf_counter()
    row = {
        "file": path,
        "samples": int(len(d["t"])),
        "output": out_path or "",
        "total_deg": float("nan"),
        "heading_deg": float("nan"),
        "inclination_deg": float("nan"),
        "n": 0,
    }
    if "opt_quat" in d:
        e = _orient.rmse(_orient.errors(r["quat"], d["opt_quat"]), d["movement"])
        row.update(total_deg=float(e["total_deg"]), heading_deg=float(e["heading_deg"]),
                   inclination_deg=float(e["inclination_deg"]), n=int(e["n"]))
    t_score = time.perf_counter()
    if out_path:
        _write_estimate(out_path, d["t"], r)
    t_end = time.perf_counter()
    row.update(read_s=t_read - t0, filter_s=t_filter - t_read, score_s=t_score - t_filter,
               write_s=t_end - t_score, seconds=t_end - t0)
    return row


#: The summary's columns that depend only on the inputs (the timings do not).
FIGURE_KEYS = ("file", "samples", "total_deg", "heading_deg", "inclination_deg", "n")


def run_files(paths, out_dir=None, client=None, filter="ekf21", use_mag=True, output="npz", **params):
    """Run ``filter`` over every recording in ``paths`` and return one summary table.

    ``paths``: files and directories (see :func:`expand_inputs`), CSV or BROAD HDF5.
    ``out_dir``: the estimate of ``<dir>/<stem>.<ext>`` is written to ``out_dir/<stem>.est.npz``
    (``output='npz'``: arrays ``t``, ``quat``, ``euler_deg``, ... as returned by the filter's
    ``update_batch``, read back with ``np.load``) or ``out_dir/<stem>.est.csv`` (``output='csv'``:
    columns t, qw, qx, qy, qz, roll_deg, pitch_deg, yaw_deg[, flags] in round-trip form, about
    7× the cost of the filter); ``_2``, ``_3``... are appended when stems repeat. None writes
    nothing. On a cluster both the
    inputs and ``out_dir`` must be paths every worker sees (a shared file system).
    ``client``: a ``dask.distributed.Client``; each recording becomes one task (``pure=False``, so
    a repeated call runs again) and a failed task raises here with the worker's exception.
    ``filter``: ``'ekf21'`` (default), ``'madgwick'`` or ``'mahony'``; ``use_mag=False`` runs 6D;
    ``params``: the filter's keyword parameters, as for :class:`orient.Ekf21` etc.

    Returns a list of dicts, one per recording in input order, with ``file``, ``samples``,
    ``output``, the BROAD figures ``total_deg``, ``heading_deg``, ``inclination_deg`` (RMSE over
    the movement phase, degrees; NaN without a reference) and ``n``, and the timings of the job
    (wall clock, s): ``read_s``, ``filter_s``, ``score_s``, ``write_s`` and their sum ``seconds``.
    :func:`summary_array` turns it into a numpy structured array.
    """
    files = expand_inputs(paths)
    if output not in OUTPUT_FORMATS:
        raise _orient.UsageError(f"unknown output format '{output}' (valid: {', '.join(OUTPUT_FORMATS)})")
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
    taken = set()
    outs = [_output_name(p, out_dir, taken, output) if out_dir is not None else None for p in files]
    kwargs = dict(filter=filter, use_mag=use_mag, **params)
    if filter in _FILTERS:  # parameter errors raise here, once, not in every task
        _FILTERS[filter](100.0, **params)
    else:
        raise _orient.UsageError(f"unknown filter '{filter}' (valid: {', '.join(_FILTERS)})")
    if client is None:
        return [run_file(str(p), o, **kwargs) for p, o in zip(files, outs)]
    futures = client.map(run_file, [str(p) for p in files], outs, pure=False, **kwargs)
    return client.gather(futures)


def summary_array(rows):
    """The rows of :func:`run_files` as a numpy structured array (``file`` and ``output`` as
    unicode strings)."""
    width = max([1] + [len(r["file"]) for r in rows])
    owidth = max([1] + [len(r["output"]) for r in rows])
    dtype = [("file", f"U{width}"), ("samples", "i8"), ("output", f"U{owidth}"), ("total_deg", "f8"),
             ("heading_deg", "f8"), ("inclination_deg", "f8"), ("n", "i8"), ("read_s", "f8"),
             ("filter_s", "f8"), ("score_s", "f8"), ("write_s", "f8"), ("seconds", "f8")]
    return np.array([tuple(r[k] for k, _ in dtype) for r in rows], dtype=dtype)
