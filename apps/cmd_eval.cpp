// orient eval — score orientation estimates against a reference (BROAD metrics, docs/accuracy.md):
//   orient eval ESTIMATE.csv REFERENCE        (REFERENCE: a BROAD .hdf5 or an orientation CSV)
//   orient eval --dataset DIR [--filter ...] [--params/--set ...] [--json OUT] [--csv OUT] [--series DIR]
#include <fmt/core.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include "cli_common.hpp"
#include "orient/evaluate.hpp"

namespace orient::cli {

void registerEval(CLI::App& app);

namespace {

struct EvalCliOptions {
  std::string estimate, reference, dataset;
  FilterOptions filter;
  std::string json, csv, series;
  std::vector<std::string> trials;
  unsigned threads = 0;
  bool no_mag = false;
  bool smooth = false;
  bool quiet = false;
  /// Options that only apply with --dataset (they choose and run a filter), to refuse them otherwise.
  std::vector<CLI::Option*> dataset_only;
};

/// The table goes to stdout unless -q, or stdout carries the JSON / CSV.
bool showTable(const EvalCliOptions& o) {
  return !o.quiet && o.json != "-" && o.csv != "-" && o.series != "-";
}

void checkStdoutUse(const EvalCliOptions& o) {
  const int n = (o.json == "-" ? 1 : 0) + (o.csv == "-" ? 1 : 0) + (o.series == "-" ? 1 : 0);
  if (n > 1) throw UsageError("only one of --json, --csv, --series can be '-' (standard output)");
}

std::string jsonNumber(double x) { return std::isfinite(x) ? fmt::format("{}", x) : std::string("null"); }

std::string jsonString(const std::string& s) {
  std::string r = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      r += '\\';
      r += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      r += fmt::format("\\u{:04x}", static_cast<unsigned>(static_cast<unsigned char>(c)));
    } else {
      r += c;
    }
  }
  return r + "\"";
}

void writeTextFile(const std::string& path, const std::string& text) {
  if (path == "-") {
    std::cout << text;
    std::cout.flush();
    return;
  }
  std::ofstream f(path);
  if (!f) throw IoError(path, "cannot open for writing");
  f << text;
  if (!f) throw IoError(path, "write failed");
}

orient::FilterConfig toLibConfig(const FilterConfig& c, bool no_mag) {
  orient::FilterConfig r = toLibraryConfig(c);
  r.use_mag = !no_mag;
  return r;
}

void evalFiles(const EvalCliOptions& o) {
  if (o.estimate.empty() || o.reference.empty()) {
    throw UsageError("give ESTIMATE.csv REFERENCE, or --dataset DIR");
  }
  for (const CLI::Option* opt : o.dataset_only) {
    if (opt->count() > 0)
      throw UsageError(fmt::format(
          "{} applies with --dataset only (it chooses how the filter runs; ESTIMATE.csv is already "
          "an estimate)",
          opt->get_name()));
  }
  checkStdoutUse(o);
  const OrientationSeries est = readOrientationCsv(o.estimate);
  const OrientationSeries ref = readReference(o.reference);
  std::vector<std::uint8_t> mask;
  const ErrorSeries e = compareSeries(est, ref, &mask);
  const Rmse r = rmse(e, std::span<const std::uint8_t>(mask));
  if (showTable(o)) {
    fmt::print("{:<12} {:>9} {:>9} {:>9} {:>8}\n", "", "total", "heading", "incl.", "n");
    fmt::print("{:<12} {:9.3f} {:9.3f} {:9.3f} {:8}\n", "RMSE [deg]", r.total_deg, r.heading_deg,
               r.inclination_deg, r.n);
    std::cout.flush();
  }
  if (!o.json.empty()) {
    writeTextFile(o.json,
                  fmt::format("{{\"estimate\": {}, \"reference\": {}, \"total_deg\": {}, "
                              "\"heading_deg\": {}, \"inclination_deg\": {}, \"n\": {}}}\n",
                              jsonString(o.estimate), jsonString(o.reference), jsonNumber(r.total_deg),
                              jsonNumber(r.heading_deg), jsonNumber(r.inclination_deg), r.n));
  }
  if (!o.csv.empty()) {
    writeTextFile(o.csv, fmt::format("kind,name,total_deg,heading_deg,inclination_deg,count\n"
                                     "pair,{},{:.6f},{:.6f},{:.6f},{}\n",
                                     o.estimate, r.total_deg, r.heading_deg, r.inclination_deg, r.n));
  }
  if (!o.series.empty()) {
    std::string text = "row,total_deg,heading_deg,inclination_deg,scored\n";
    for (std::size_t i = 0; i < e.size(); ++i) {
      text += fmt::format("{},{:.5f},{:.5f},{:.5f},{}\n", i, e.total_deg[i], e.heading_deg[i],
                          e.inclination_deg[i], mask[i] ? 1 : 0);
    }
    writeTextFile(o.series, text);
  }
}

void evalDataset(const EvalCliOptions& o) {
  if (!o.estimate.empty()) throw UsageError("--dataset takes no positional arguments");
  checkStdoutUse(o);
  if (o.series == "-") throw UsageError("with --dataset, --series is a folder, not '-'");
  FilterConfig fc = resolveFilter(o.filter);
  if (o.smooth) checkSmoothable(fc);
  orient::FilterConfig cfg = toLibConfig(fc, o.no_mag);
  cfg.smooth = o.smooth;
  EvalOptions eo;
  eo.threads = o.threads;
  eo.keep_series = !o.series.empty();
  const DatasetEvaluation ev = evaluateDatasetDir(o.dataset, o.trials, cfg, eo);
  if (ev.trials.empty()) throw DataError(o.dataset, "no trial file of trials.json found in this folder");
  if (showTable(o)) {
    std::cout << fmt::format("filter {}{}: {} trials ({} listed trials absent), mean RMSE in degrees\n",
                             filterName(cfg.kind), cfg.smooth ? " (smoothed)" : "", ev.trials.size(),
                             ev.missing.size());
    std::cout << formatEvaluationTable(ev);
    std::cout.flush();
  }
  const std::string name = std::string(filterName(cfg.kind)) + (cfg.smooth ? "+smooth" : "");
  if (!o.json.empty()) writeTextFile(o.json, evaluationJson(ev, name) + "\n");
  if (!o.csv.empty()) {
    if (o.csv == "-") {
      writeEvaluationCsv(ev, std::cout);
    } else {
      std::ofstream f(o.csv);
      if (!f) throw IoError(o.csv, "cannot open for writing");
      writeEvaluationCsv(ev, f);
    }
  }
  if (!o.series.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.series, ec);
    if (ec) throw IoError(o.series, "cannot create directory: " + ec.message());
    for (const auto& t : ev.trials) {
      const std::string path = (std::filesystem::path(o.series) / (t.name + "_errors.csv")).string();
      std::ofstream f(path);
      if (!f) throw IoError(path, "cannot open for writing");
      writeErrorSeriesCsv(t, f);
    }
  }
}

}  // namespace

void registerEval(CLI::App& app) {
  auto o = std::make_shared<EvalCliOptions>();
  CLI::App* sub = app.add_subcommand(
      "eval",
      "Score orientations against a reference (BROAD metrics: total/heading/inclination RMSE in degrees over "
      "the movement phase): `eval ESTIMATE.csv REFERENCE` or `eval --dataset DIR`");
  sub->add_option("estimate", o->estimate,
                  "Estimate CSV (orient run output: t,qw,qx,qy,qz or roll/pitch/yaw_deg)");
  sub->add_option("reference", o->reference,
                  "Reference: a BROAD .hdf5 trial (opt_quat, movement) or a CSV with qw,qx,qy,qz or "
                  "roll_deg,pitch_deg,yaw_deg (rows paired by index, or by nearest t)");
  sub->add_option("--dataset", o->dataset,
                  "BROAD-layout folder (trials.json + <trial>.hdf5): run the filter on every trial present");
  addFilterOptions(*sub, o->filter);
  for (const char* name : {"--filter", "--preset", "--params", "--set", "--frame"})
    o->dataset_only.push_back(sub->get_option(name));
  o->dataset_only.push_back(sub->add_option("--trials", o->trials,
                                            "Only trials whose name starts with one of these (e.g. 29 31_)"));
  o->dataset_only.push_back(
      sub->add_option("-j,--threads", o->threads, "Worker threads over trials (0 = all cores)")
          ->default_val(0));
  o->dataset_only.push_back(
      sub->add_flag("--no-mag", o->no_mag, "6D: run the filters without the magnetometer"));
  o->dataset_only.push_back(sub->add_flag(
      "--smooth", o->smooth,
      "Score the offline smoother (ekf21 forward, then Rauch-Tung-Striebel backward over each trial) "
      "instead of the causal filter"));
  for (CLI::Option* opt : o->dataset_only) opt->group("With --dataset only");
  sub->add_option("--json", o->json,
                  "Write the scores as JSON to this file ('-' = stdout, then the only output there). Pair: "
                  "{estimate, reference, total_deg, heading_deg, inclination_deg, n}; dataset: {filter, "
                  "trials, groups, missing}");
  sub->add_option("--csv", o->csv,
                  "Write the scores as CSV kind,name,total_deg,heading_deg,inclination_deg,count (kind pair, "
                  "or group / trial with --dataset) to this file ('-' = stdout, then the only output there)");
  sub->add_option(
      "--series", o->series,
      "Error series: with --dataset a folder receiving <trial>_errors.csv (t,total_deg,heading_deg,"
      "inclination_deg,movement); for a pair one CSV file row,total_deg,heading_deg,inclination_deg,scored "
      "('-' = stdout)");
  sub->add_flag("-q,--quiet", o->quiet, "No table on stdout (files are still written)");
  sub->get_option("--q0")->group("");  // addFilterOptions adds it; eval has no use for it
  sub->callback([o] {
    if (!o->filter.q0.empty())
      throw UsageError(
          "--q0 does not apply to eval (an estimate is scored as it is; with --dataset every "
          "trial initialises from its data)");
    if (o->dataset.empty()) {
      evalFiles(*o);
    } else {
      evalDataset(*o);
    }
  });
}

}  // namespace orient::cli
