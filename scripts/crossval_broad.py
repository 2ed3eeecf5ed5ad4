#!/usr/bin/python3
"""Cross-validation of the Ekf21 defaults on a BROAD-layout folder (docs/accuracy.md).

Tuning is a coordinate search over a few parameters: for each parameter in turn, every value of a
log-spaced grid around the parameter's default (default x FACTORS) is tried with the others fixed,
the best one is kept, and the sweep is repeated until nothing changes (at most --sweeps sweeps). The
objective is the mean total RMSE (BROAD metric, degrees, movement phase) over the training trials.

Three ways of choosing the training trials are compared:
  in-sample            tune on all trials, score each of them (what a figure fitted to the data says);
  leave-one-trial-out  for each trial, tune on the others and score it (out-of-sample);
  leave-one-group-out  for each group, tune on the trials outside it and score the group's trials.
The groups come from trials.json: each trial's disturbance group (tapping, vibration,
stationary_magnet, attached_magnet, ...) if it has one, else its motion group (rotation,
translation, combined). A default whose cross-validated score is much worse than its in-sample
score is over-fitted; the spread of the values chosen in the folds shows how well the data
determine it.

Every candidate is scored on all trials with one call of
    orient eval --dataset DIR --trials NAME... --set k=v ... --json OUT --threads 1
and cached, so the folds share evaluations; --jobs such calls run in parallel. Standard library
only, deterministic (the filter is deterministic and the search order fixed).

Usage (from the repo root, after building the CLI):
    scripts/crossval_broad.py [--orient build/bin/orient] [--dataset ../shared/data/broad]
        [--params gyr_noise,acc_noise,...] [--preset paper] [--set k=v]... [--quick] [--jobs 2]
        [--json cv.json] [--markdown cv.md]
"""
import argparse
import concurrent.futures
import json
import math
import os
import subprocess
import sys
import tempfile
import time

DEFAULT_PARAMS = ("gyr_noise", "acc_noise", "mag_noise", "acc_lowpass_tau", "gyr_bias_rw", "mag_bias_rw",
                  "rest_gyr_threshold")
FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)
QUICK_FACTORS = (0.5, 1.0, 2.0)
# Grouping for leave-one-group-out: the first of these categories a trial has a group of.
GROUP_CATEGORIES = ("disturbance", "motion")


def fmt_value(v):
    return v if isinstance(v, str) else f"{v:.6g}"


class Evaluator:
    """Scores parameter sets on all trials with `orient eval`, with a cache."""

    def __init__(self, orient, dataset, trials, jobs, base=None, preset=None):
        self.orient, self.dataset, self.trials, self.jobs = orient, dataset, trials, jobs
        self.preset = ["--preset", preset] if preset else []
        self.base = dict(base or {})
        self.cache = {}
        self.calls = 0
        self.seconds = 0.0

    def key(self, values):
        return tuple(sorted((k, fmt_value(v)) for k, v in values.items()))

    def _run(self, values):
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "eval.json")
            cmd = [self.orient, "eval", "--dataset", self.dataset, "--quiet", "--threads", "1", "--json", out,
                   "--trials"] + self.trials + self.preset
            for k, v in sorted(values.items()):
                cmd += ["--set", f"{k}={fmt_value(v)}"]
            r = subprocess.run(cmd, capture_output=True, text=True)
            if r.returncode != 0:
                raise RuntimeError(f"{' '.join(cmd)}\nexit {r.returncode}: {r.stderr.strip()}")
            with open(out) as f:
                res = json.load(f)
        missing = [t for t in self.trials if t not in res["trials"]]
        if missing:
            raise RuntimeError(f"orient eval did not score {missing}")
        return {t: res["trials"][t] for t in self.trials}

    def many(self, sets):
        """Per-trial scores {trial: {total_deg, heading_deg, inclination_deg}} of each parameter set."""
        todo = {}
        for s in sets:
            full = {**self.base, **s}
            k = self.key(full)
            if k not in self.cache and k not in todo:
                todo[k] = full
        if todo:
            t0 = time.time()
            with concurrent.futures.ThreadPoolExecutor(max_workers=self.jobs) as ex:
                for k, res in zip(todo, ex.map(self._run, todo.values())):
                    self.cache[k] = res
            self.calls += len(todo)
            self.seconds += time.time() - t0
        return [self.cache[self.key({**self.base, **s})] for s in sets]


def mean_total(scores, trials):
    return sum(scores[t]["total_deg"] for t in trials) / len(trials)


def tune(ev, defaults, params, factors, train, sweeps):
    """Coordinate search on the training trials; returns the chosen values and their objective."""
    cur = {p: defaults[p] for p in params}
    best = mean_total(ev.many([cur])[0], train)
    for _ in range(sweeps):
        changed = False
        for p in params:
            cands = []
            for f in factors:
                c = dict(cur)
                c[p] = defaults[p] * f
                cands.append(c)
            for c, sc in zip(cands, ev.many(cands)):
                obj = mean_total(sc, train)
                if obj < best - 1e-9:
                    best, cur, changed = obj, c, True
        if not changed:
            break
    return cur, best


def load_groups(dataset, trials):
    with open(os.path.join(dataset, "trials.json")) as f:
        meta = json.load(f)
    cat = {g["name"]: g.get("category", "") for g in meta["groups"]}
    out = {}
    for t in trials:
        gs = meta["trials"].get(t, {}).get("groups", [])
        name = None
        for c in GROUP_CATEGORIES:
            for g in gs:
                if cat.get(g) == c:
                    name = g
                    break
            if name:
                break
        out.setdefault(name or "other", []).append(t)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--orient", default="build/bin/orient", help="the orient binary")
    ap.add_argument("--dataset", default="../shared/data/broad", help="BROAD-layout folder")
    ap.add_argument("--params", default=",".join(DEFAULT_PARAMS), help="comma-separated parameters to tune")
    ap.add_argument("--quick", action="store_true",
                    help=f"grid x{QUICK_FACTORS} and one sweep instead of x{FACTORS} and --sweeps")
    ap.add_argument("--sweeps", type=int, default=2, help="maximum coordinate sweeps (default 2)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="parallel orient eval calls")
    ap.add_argument("--preset", help="start every parameter set from this orient preset (e.g. paper)")
    ap.add_argument("--set", action="append", default=[], metavar="K=V",
                    help="fixed parameter applied to every evaluation (repeatable)")
    ap.add_argument("--no-logo", action="store_true", help="skip leave-one-group-out")
    ap.add_argument("--json", help="write the results as JSON here ('-' = stdout)")
    ap.add_argument("--markdown", help="write the markdown tables here (default: stdout)")
    a = ap.parse_args()

    if not os.path.isfile(os.path.join(a.dataset, "trials.json")):
        sys.exit(f"crossval_broad: {a.dataset}: no trials.json (not a BROAD-layout folder)")
    if not (os.path.isfile(a.orient) and os.access(a.orient, os.X_OK)):
        sys.exit(f"crossval_broad: {a.orient}: not an executable (build the CLI or pass --orient)")
    trials = sorted(f[:-5] for f in os.listdir(a.dataset) if f.endswith(".hdf5"))
    if len(trials) < 3:
        sys.exit(f"crossval_broad: {a.dataset}: {len(trials)} trials, at least 3 needed")
    base = {}
    for s in a.set:
        k, sep, v = s.partition("=")
        if not sep:
            sys.exit(f"crossval_broad: --set {s}: expected K=V")
        try:
            base[k] = float(v)
        except ValueError:
            base[k] = v  # a name: model=paper21, frame=ned, a bool

    preset = ["--preset", a.preset] if a.preset else []
    r = subprocess.run([a.orient, "params", "--plain"] + preset + sum((["--set", s] for s in a.set), []),
                       capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"crossval_broad: orient params failed: {r.stderr.strip()}")
    all_defaults = json.loads(r.stdout)
    params = [p for p in a.params.split(",") if p]
    for p in params:
        v = all_defaults.get(p)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not v > 0:
            sys.exit(f"crossval_broad: parameter '{p}' is unknown or not a positive number "
                     f"(its default: {v!r}); a log-spaced grid needs a positive default")
    defaults = {p: float(all_defaults[p]) for p in params}
    factors = QUICK_FACTORS if a.quick else FACTORS
    sweeps = 1 if a.quick else a.sweeps
    ev = Evaluator(a.orient, a.dataset, trials, max(1, a.jobs), base, a.preset)
    t_start = time.time()

    def log(msg):
        print(f"[{time.time() - t_start:6.0f} s, {ev.calls} evals] {msg}", file=sys.stderr, flush=True)

    default_scores = ev.many([{}])[0]
    log(f"defaults: mean total {mean_total(default_scores, trials):.3f} deg")
    chosen_in, obj_in = tune(ev, defaults, params, factors, trials, sweeps)
    in_scores = ev.many([chosen_in])[0]
    log(f"in-sample: mean total {obj_in:.3f} deg, {chosen_in}")

    loto = {}
    for t in trials:
        train = [x for x in trials if x != t]
        ch, obj = tune(ev, defaults, params, factors, train, sweeps)
        sc = ev.many([ch])[0][t]
        loto[t] = {"chosen": ch, "train_mean_total_deg": obj, "score": sc}
        log(f"LOTO {t}: held-out total {sc['total_deg']:.3f} deg (train {obj:.3f})")

    groups = load_groups(a.dataset, trials)
    logo = {}
    if not a.no_logo:
        for g, members in groups.items():
            train = [x for x in trials if x not in members]
            if not train:
                continue
            ch, obj = tune(ev, defaults, params, factors, train, sweeps)
            sc = ev.many([ch])[0]
            logo[g] = {"trials": members, "chosen": ch, "train_mean_total_deg": obj,
                       "scores": {t: sc[t] for t in members}}
            log(f"LOGO {g}: held-out mean total {mean_total(sc, members):.3f} deg")
    trial_group = {t: g for g, ms in groups.items() for t in ms}

    def m(vals):
        return sum(vals) / len(vals)

    rows = []
    for t in trials:
        row = {"trial": t, "group": trial_group.get(t),
               "defaults": default_scores[t], "in_sample": in_scores[t], "loto": loto[t]["score"]}
        if trial_group.get(t) in logo:
            row["logo"] = logo[trial_group[t]]["scores"][t]
        rows.append(row)
    summary = {}
    for col in ("defaults", "in_sample", "loto", "logo"):
        vals = [r[col] for r in rows if col in r]
        if len(vals) == len(rows):
            summary[col] = {k: m([v[k] for v in vals]) for k in ("total_deg", "heading_deg", "inclination_deg")}
            summary[col]["worst_total_deg"] = max(v["total_deg"] for v in vals)

    # ---- markdown ----
    md = []
    cols = [("defaults", "defaults"), ("in_sample", "in-sample"), ("loto", "LOTO"), ("logo", "LOGO")]
    cols = [c for c in cols if c[0] in summary]
    md.append(f"Tuned: {', '.join(params)}; grid default x ({', '.join(f'{f:g}' for f in factors)}), "
              f"{sweeps} sweep(s) at most; objective: mean total RMSE over the training trials.")
    md.append("")
    md.append("| trial | group | " + " | ".join(f"{n} total / heading / incl (°)" for _, n in cols) + " |")
    md.append("|---|---|" + "---:|" * len(cols))
    for r in rows:
        cells = [f"{r[c]['total_deg']:.2f} / {r[c]['heading_deg']:.2f} / {r[c]['inclination_deg']:.2f}"
                 for c, _ in cols]
        md.append(f"| {r['trial']} | {r['group']} | " + " | ".join(cells) + " |")
    md.append("| **mean** | | " + " | ".join(
        f"**{summary[c]['total_deg']:.2f} / {summary[c]['heading_deg']:.2f} / {summary[c]['inclination_deg']:.2f}**"
        for c, _ in cols) + " |")
    md.append("| worst total | | " + " | ".join(f"{summary[c]['worst_total_deg']:.2f}" for c, _ in cols) + " |")
    md.append("")
    md.append("Values chosen (in-sample, then per held-out trial / group):")
    md.append("")
    md.append("| fold | " + " | ".join(params) + " |")
    md.append("|---|" + "---:|" * len(params))
    md.append("| default | " + " | ".join(fmt_value(defaults[p]) for p in params) + " |")
    md.append("| in-sample | " + " | ".join(fmt_value(chosen_in[p]) for p in params) + " |")
    for t in trials:
        md.append(f"| LOTO {t[:2]} | " + " | ".join(fmt_value(loto[t]["chosen"][p]) for p in params) + " |")
    for g in logo:
        md.append(f"| LOGO {g} | " + " | ".join(fmt_value(logo[g]["chosen"][p]) for p in params) + " |")
    md.append("")
    md.append(f"{ev.calls} evaluations of all {len(trials)} trials, {time.time() - t_start:.0f} s wall "
              f"({a.jobs} parallel calls).")
    text = "\n".join(md) + "\n"
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(text)
    else:
        print(text)

    if a.json:
        out = {"params": params, "defaults": defaults, "factors": list(factors), "sweeps": sweeps,
               "fixed": base, "preset": a.preset, "in_sample": {"chosen": chosen_in, "mean_total_deg": obj_in},
               "loto": loto, "logo": logo, "rows": rows, "summary": summary,
               "evaluations": ev.calls, "wall_seconds": time.time() - t_start}
        if a.json == "-":
            json.dump(out, sys.stdout, indent=1)
            print()
        else:
            with open(a.json, "w") as f:
                json.dump(out, f, indent=1)
    if not all(math.isfinite(summary[c]["total_deg"]) for c in summary):
        sys.exit("crossval_broad: a score is not finite")


if __name__ == "__main__":
    main()
