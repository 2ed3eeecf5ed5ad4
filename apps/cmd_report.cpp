// orient report INPUT [REFERENCE] -o DIR: runs Ekf21 and the analysis of `orient analyze` on INPUT,
// writes the numbers into DIR (analysis.json with spectra and histograms, trace.csv per sample (thinned
// to --max-rows), the same columns for every sample in trace.npy (columns named in report.json),
// report.json with the run's description and, with a reference, the RMSE), then draws the figures, the
// 3D replay and DIR/index.html through the Python package (python -m orient.report DIR). A BROAD .hdf5
// INPUT is its own reference (its opt_quat) unless REFERENCE or --no-reference says otherwise.
#include <fmt/core.h>

#include <algorithm>
#include <cctype>
#include <cmath>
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
  bool no_reference = false;
  bool quiet = false;
};

/// The reference orientation for each estimate row: by row when both have as many rows, else the
/// nearest reference sample in time (NaN where the reference has none within one of its sample
/// periods), as compareSeries() pairs them.
std::vector<Quat<double>> pairReference(const std::vector<double>& t, const OrientationSeries& ref) {
  const Quat<double> none(std::nan(""), std::nan(""), std::nan(""), std::nan(""));
  if (ref.q.size() == t.size()) return ref.q;
  std::vector<Quat<double>> out(t.size(), none);
  if (ref.t.size() != ref.q.size() || ref.q.empty()) return out;
  const double pad = ref.q.size() > 1 ? (ref.t.back() - ref.t.front()) / double(ref.q.size() - 1) : 0.0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    auto it = std::lower_bound(ref.t.begin(), ref.t.end(), t[i]);
    std::size_t k = it == ref.t.end() ? ref.t.size() - 1 : static_cast<std::size_t>(it - ref.t.begin());
    if (it != ref.t.end() && k > 0 && std::abs(ref.t[k - 1] - t[i]) <= std::abs(ref.t[k] - t[i])) --k;
    if (std::abs(ref.t[k] - t[i]) <= pad + 1e-9) out[i] = ref.q[k];
  }
  return out;
}

bool isHdf5Input(const std::string& path) {
  if (path == "-") return false;
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".h5" || ext == ".hdf5" || ext == ".he5" || ext == ".hdf" ||
         (std::filesystem::is_regular_file(path) && hasHdf5Signature(path));
}

void reportCommand(ReportCliOptions o) {
  std::string reference_source = "given";
  const bool ned = o.rec.filter.frame == "ned" || o.rec.filter.frame == "NED";
  if (o.reference.empty() && !o.no_reference && isHdf5Input(o.rec.input)) {
    if (ned) {
      warn(
          "--frame ned: the input's own reference (opt_quat, ENU) is not compared; pass the file as "
          "REFERENCE to compare in ENU");
    } else {
      o.reference = o.rec.input;  // a BROAD trial carries its optical reference (opt_quat)
      reference_source = "input (opt_quat)";
    }
  }
  if (!o.reference.empty() && o.no_reference)
    throw UsageError("REFERENCE and --no-reference exclude each other");
  if (!o.reference.empty() && ned) {
    warn("a reference is compared in ENU: --frame ned ignored");
  }
  if (!o.reference.empty()) o.rec.filter.frame = "enu";
  const FilterConfig fc = resolveEkf21(o.rec);
  const Recording rec = loadRecording(o.rec);
  const FilterTrace tr = runEkf21Trace(rec, fc.ekf21, fc.paper21, fc.q0);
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
  meta["model"] = fc.ekf21.model == Ekf21Model::Paper21 ? "paper21" : "compact";
  if (!o.rec.filter.preset.empty()) meta["preset"] = o.rec.filter.preset;

  ErrorSeries errors;
  std::vector<std::uint8_t> mask;
  std::vector<Quat<double>> ref_q;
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
    ref_q = pairReference(rec.t, ref);
    err_ptr = &errors;
    const Rmse e = mask.empty() ? rmse(errors) : rmse(errors, mask);
    meta["reference"] = o.reference;
    meta["reference_source"] = reference_source;
    meta["rmse_deg"] = {
        {"total", e.total_deg}, {"heading", e.heading_deg}, {"inclination", e.inclination_deg}};
    if (!o.quiet) {
      std::cout << fmt::format(
          "RMSE against {}{}: total {:.3f} deg, heading {:.3f} deg, inclination {:.3f} deg\n", o.reference,
          reference_source == "given" ? "" : " (its opt_quat)", e.total_deg, e.heading_deg,
          e.inclination_deg);
    }
  }
  const std::size_t stride =
      std::max<std::size_t>(1, (rec.size() + o.max_rows - 1) / std::max<std::size_t>(1, o.max_rows));
  meta["trace_stride"] = stride;
  {
    OutputTarget t((dir / "trace.csv").string());
    writeTraceCsv(t.stream(), rec, tr, err_ptr, mask, stride, ref_q);
    t.commit();
  }
  {
    // Every sample, for the figures (thinned there with each bin's extremes kept).
    OutputTarget t((dir / "trace.npy").string());
    meta["trace_npy_columns"] = writeTraceNpy(t.stream(), rec, tr, err_ptr, mask, 1, ref_q);
    t.commit();
  }
  writeTextOutput((dir / "analysis.json").string(), analysisJson(res, true, -1) + "\n");
  writeTextOutput((dir / "report.json").string(), meta.dump(2) + "\n");
  if (!o.quiet) std::cout << formatAnalysisTable(res);
  if (o.no_plots) {
    if (!o.quiet) std::cout << fmt::format("numbers written to {} (--no-plots: no figures)\n", o.dir);
    return;
  }
  runPythonReport(o.dir);
  if (!o.quiet) std::cout << fmt::format("report: {}\n", (dir / "index.html").string());
}

}  // namespace

void registerReport(CLI::App& app) {
  auto o = std::make_shared<ReportCliOptions>();
  CLI::App* sub = app.add_subcommand(
      "report",
      "HTML report (one self-contained file, figures by matplotlib through the Python package): a 3D replay "
      "of the orientation, orientation, error and RMSE against the reference (a BROAD .hdf5 input is its own "
      "reference), bias estimates with ±σ, raw vs unbiased signals, spectra, histograms");
  addRecordingOptions(*sub, o->rec, true);
  sub->add_option("reference", o->reference,
                  "Reference orientation: a BROAD .hdf5 trial (opt_quat) or an orientation CSV (see orient "
                  "eval); default "
                  "for a BROAD .hdf5 INPUT: the input itself");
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
  sub->add_flag("--no-reference", o->no_reference,
                "Do not compare with a reference, not even the opt_quat of a BROAD .hdf5 input");
  sub->add_flag("-q,--quiet", o->quiet, "Print nothing on stdout (warnings and errors still go to stderr)");
  sub->callback([o] { reportCommand(*o); });
}

}  // namespace orient::cli
