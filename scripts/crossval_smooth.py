#!/usr/bin/python3
"""Leave-one-trial-out choice of a smoothing parameter on a BROAD-layout folder (docs/accuracy.md).

For each candidate value of one parameter (applied with --set to the filter and so to the
smoother's forward pass), `orient eval --dataset DIR --smooth --json` scores every trial; the
forward filter with the defaults is the baseline. Leave-one-trial-out: for each trial the value
with the lowest mean total RMSE over the other trials is chosen and the held-out trial scored with
it. Each candidate is also run on a simulated recording with a 5 µT hard iron (`orient simulate
--scenario brisk --seed 1`, smoothed total RMSE against the truth), the case a candidate must not
break. Standard library only.

Usage (repo root, after building the CLI):
    scripts/crossval_smooth.py [--orient build/bin/orient] [--dataset ../shared/data/broad]
        [--param mag_bias_sigma0] [--values 0.25,0.5,1,2,4] [--markdown OUT]
"""
import argparse
import json
import os
import subprocess
import tempfile


def eval_dataset(orient, dataset, sets, smooth):
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "r.json")
        cmd = [orient, "eval", "--dataset", dataset, "--json", out, "-q"]
        if smooth:
            cmd.append("--smooth")
        for s in sets:
            cmd += ["--set", s]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(out) as f:
            j = json.load(f)
    return {name: t["total_deg"] for name, t in j["trials"].items()}


def hard_iron(orient, sets, tmp):
    imu, truth, est = (os.path.join(tmp, n) for n in ("hi.csv", "hi_truth.csv", "hi_est.csv"))
    if not os.path.exists(imu):
        subprocess.run([orient, "simulate", "--scenario", "brisk", "--seed", "1", "-o", imu, "--truth", truth],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    cmd = [orient, "run", imu, "-q", "--no-progress", "--smooth", "-o", est]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True)
    r = subprocess.run([orient, "eval", est, truth, "--json", "-"], check=True, capture_output=True, text=True)
    return json.loads(r.stdout)["total_deg"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--orient", default="build/bin/orient")
    ap.add_argument("--dataset", default="../shared/data/broad")
    ap.add_argument("--param", default="mag_bias_sigma0")
    ap.add_argument("--values", default="0.25,0.5,1,2,4")
    ap.add_argument("--markdown")
    a = ap.parse_args()
    values = [v for v in a.values.split(",") if v]
    forward = eval_dataset(a.orient, a.dataset, [], False)
    trials = sorted(forward)
    scores, hi = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for v in values:
            sets = [f"{a.param}={v}"]
            scores[v] = eval_dataset(a.orient, a.dataset, sets, True)
            hi[v] = hard_iron(a.orient, sets, tmp)
    mean = lambda d, ts: sum(d[t] for t in ts) / len(ts)
    lines = [f"Smoothed mean total RMSE over {len(trials)} trials per value of `{a.param}` "
             f"(forward filter, defaults: {mean(forward, trials):.3f}°):", "",
             "| value | BROAD smoothed | vs forward | simulated 5 µT hard iron, smoothed |", "|---|---|---|---|"]
    for v in values:
        m = mean(scores[v], trials)
        lines.append(f"| {v} | {m:.3f}° | {100 * (m / mean(forward, trials) - 1):+.1f} % | {hi[v]:.2f}° |")
    rows, loto = [], {}
    for t in trials:
        rest = [u for u in trials if u != t]
        best = min(values, key=lambda v: (mean(scores[v], rest), values.index(v)))
        loto[t] = (best, scores[best][t])
    lines += ["", "| trial | forward | smoothed, default | LOTO value | smoothed, LOTO |", "|---|---|---|---|---|"]
    default = values[len(values) // 2] if "2" not in values else "2"
    for t in trials:
        lines.append(f"| {t} | {forward[t]:.3f} | {scores[default][t]:.3f} | {loto[t][0]} | {loto[t][1]:.3f} |")
    ml = sum(loto[t][1] for t in trials) / len(trials)
    lines.append(f"| mean | {mean(forward, trials):.3f} | {mean(scores[default], trials):.3f} | | {ml:.3f} |")
    lines.append("")
    lines.append(f"LOTO mean {ml:.3f}° = {100 * (ml / mean(forward, trials) - 1):+.1f} % against the forward filter; "
                 f"'smoothed, default' is {a.param}={default}.")
    text = "\n".join(lines) + "\n"
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(text)
    print(text, end="")


if __name__ == "__main__":
    main()
