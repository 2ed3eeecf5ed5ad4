// orient report INPUT [REFERENCE] -o DIR: runs Ekf21 and the analysis of `orient analyze` on INPUT,
// writes the numbers into DIR (analysis.json with spectra and histograms, trace.csv per sample,
// report.json with the run's description and, with a reference, the RMSE), then draws the figures and
// DIR/index.html with matplotlib through the Python package (python -m orient.report DIR).
#include <fmt/core.h>

#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "analysis_cli.hpp"
#include "orient/evaluate.hpp"

namespace orient::cli {
namespace {

struct ReportCliOptions {
  RecordingOptions rec;
  std::string reference;
  std::string dir;
  double skip_s = 0;
  std::string band;
  std::size_t nfft = 256;
  std::size_t bins = 64;
  std::size_t max_rows = 20000;
  bool no_plots = false;
};

void reportCommand(ReportCliOptions o) {
  if (!o.reference.empty() && (o.rec.filter.frame == "ned" || o.rec.filter.frame == "NED")) {
    warn("a reference is compared in ENU: --frame ned ignored");
  }
  if (!o.reference.empty()) o.rec.filter.frame = "enu";
  const FilterConfig fc = resolveEkf21(o.rec);
  const Recording rec = loadRecording(o.rec);
  const FilterTrace tr = runEkf21Trace(rec, fc.ekf21, fc.q0);
  const AnalysisResult res = analyzeRecording(rec, tr, toAnalysisOptions(o.skip_s, o.band, o.nfft, o.bins));

  std::error_code ec;
  std::filesystem::create_directories(o.dir, ec);
  if (ec || !std::filesystem::is_directory(o.dir)) throw IoError(o.dir, "cannot create the output directory");
  const std::filesystem::path dir(o.dir);

  nlohmann::ordered_json meta;
  meta["input"] = o.rec.input;
  meta["samples"] = rec.size();
  meta["fs_hz"] = rec.fs_hz;
  meta["duration_s"] = rec.t.back() - rec.t.front();
  meta["has_mag"] = rec.has_mag;
  meta["frame"] = fc.frame == Frame::NED ? "ned" : "enu";
  meta["filter"] = "ekf21";

  ErrorSeries errors;
  std::vector<std::uint8_t> mask;
  const ErrorSeries* err_ptr = nullptr;
  if (!o.reference.empty()) {
    const OrientationSeries ref = readReference(o.reference);
    OrientationSeries est;
    est.t = rec.t;
    est.q.resize(rec.size());
    for (std::size_t i = 0; i < rec.size(); ++i) {
      const auto r = static_cast<Eigen::Index>(i);
      est.q[i] = Quat<double>(tr.quat(r, 0), tr.quat(r, 1), tr.quat(r, 2), tr.quat(r, 3));
    }
    errors = compareSeries(est, ref, &mask);
    err_ptr = &errors;
    const Rmse e = mask.empty() ? rmse(errors) : rmse(errors, mask);
    meta["reference"] = o.reference;
    meta["rmse_deg"] = {
        {"total", e.total_deg}, {"heading", e.heading_deg}, {"inclination", e.inclination_deg}};
    std::cout << fmt::format(
        "RMSE against {}: total {:.3f} deg, heading {:.3f} deg, inclination {:.3f} deg\n", o.reference,
        e.total_deg, e.heading_deg, e.inclination_deg);
  }
  const std::size_t stride =
      std::max<std::size_t>(1, (rec.size() + o.max_rows - 1) / std::max<std::size_t>(1, o.max_rows));
  meta["trace_stride"] = stride;
  {
    OutputTarget t((dir / "trace.csv").string());
    writeTraceCsv(t.stream(), rec, tr, err_ptr, mask, stride);
    t.commit();
  }
  writeTextOutput((dir / "analysis.json").string(), analysisJson(res, true, -1) + "\n");
  writeTextOutput((dir / "report.json").string(), meta.dump(2) + "\n");
  std::cout << formatAnalysisTable(res);
  if (o.no_plots) {
    std::cout << fmt::format("numbers written to {} (--no-plots: no figures)\n", o.dir);
    return;
  }
  runPythonReport(o.dir);
  std::cout << fmt::format("report: {}\n", (dir / "index.html").string());
}

}  // namespace

void registerReport(CLI::App& app) {
  auto o = std::make_shared<ReportCliOptions>();
  CLI::App* sub = app.add_subcommand(
      "report",
      "HTML report with figures (matplotlib, through the Python package): orientation, raw vs unbiased "
      "signals, "
      "bias estimates with ±σ, spectra and histograms; with a REFERENCE, the error and its RMSE");
  addRecordingOptions(*sub, o->rec, true);
  sub->add_option(
      "reference", o->reference,
      "Reference orientation: a BROAD .hdf5 trial (opt_quat) or an orientation CSV (see orient eval)");
  sub->add_option("-o,--output", o->dir, "Output directory (created): index.html, PNG figures, the numbers")
      ->required();
  sub->add_option("--skip", o->skip_s, "Leave out this many seconds at the start of the analysis")
      ->default_val(0.0)
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--band", o->band, "Band of the noise-power reduction LO,HI in Hz (default 1,fs/2)");
  sub->add_option("--nfft", o->nfft, "Welch window length in samples")->default_val(256);
  sub->add_option("--bins", o->bins, "Histogram bins")->default_val(64);
  sub->add_option("--max-rows", o->max_rows,
                  "At most about this many rows in trace.csv (decimated for plotting)")
      ->default_val(20000)
      ->check(CLI::PositiveNumber);
  sub->add_flag("--no-plots", o->no_plots, "Only write the numbers (no Python, no figures)");
  sub->callback([o] { reportCommand(*o); });
}

}  // namespace orient::cli
