// orient analyze INPUT [--json OUT.json]: raw against filtered (unbiased) signals of every sensor and
// axis — statistics, Welch PSDs, histograms and the noise-power reduction in dB — on the still stretches
// and on the whole recording (orient/report.hpp; JSON layout in docs/cli.md). Also the helpers shared
// with `orient report` and `orient sensitivity` (analysis_cli.hpp).
#include <fmt/core.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>

#include "analysis_cli.hpp"

extern char** environ;

namespace orient::cli {

void addRecordingOptions(CLI::App& sub, RecordingOptions& o, bool with_q0) {
  sub.add_option("input", o.input, "IMU input: CSV file, '-' for CSV on stdin, or a BROAD .hdf5 trial")
      ->required();
  addInputOptions(sub, o.in);
  addPresetOption(sub, o.filter);
  sub.add_option("--params", o.filter.params_file,
                 "Ekf21 parameter file: a JSON object {\"name\": value, ...} (see `orient params --plain`)")
      ->group("Filter");
  sub.add_option("--set", o.filter.sets, "Set one Ekf21 parameter, name=value (repeatable; after --params)")
      ->allow_extra_args(false)
      ->group("Filter");
  sub.add_option("--frame", o.filter.frame, "Earth frame of the orientation output: enu (default) or ned")
      ->check(CLI::IsMember({"enu", "ned"}, CLI::ignore_case))
      ->group("Filter");
  if (with_q0) {
    sub.add_option(
           "--q0", o.filter.q0,
           "Initial orientation w,x,y,z (sensor-to-earth in --frame) instead of initialising from the data")
        ->group("Filter");
  }
  sub.add_option("--calibration", o.calibration,
                 "Calibration JSON (orient calibrate): acc and mag are corrected before the filter")
      ->group("Filter");
}

Recording loadRecording(const RecordingOptions& o) {
  std::optional<Calibration> cal;
  if (!o.calibration.empty()) cal = loadCalibrationFile(o.calibration);
  auto src = openSource(o.input, o.in);
  std::vector<ImuSample> samples;
  ImuSample s;
  double t_prev = 0;
  bool have_prev = false;
  std::size_t dropped = 0;
  while (src->next(s)) {
    const bool ok = std::isfinite(s.t) && (!have_prev || s.t > t_prev) && s.gyr_body.allFinite() &&
                    s.acc_body.allFinite() && (!s.has_mag || s.mag_body.allFinite());
    if (!ok) {
      ++dropped;
      continue;
    }
    if (cal) {
      s.acc_body = cal->applyAcc(s.acc_body);
      if (s.has_mag) s.mag_body = cal->applyMag(s.mag_body);
    }
    samples.push_back(s);
    t_prev = s.t;
    have_prev = true;
  }
  if (dropped > 0) {
    warn(
        fmt::format("{}: {} samples with a non-finite value or a time stamp not after the previous one were "
                    "left out of the analysis",
                    src->name(), dropped));
  }
  return makeRecording(samples, src->name());
}

FilterConfig resolveEkf21(const RecordingOptions& o) {
  FilterOptions fo = o.filter;
  fo.filter = "ekf21";
  return resolveFilter(fo);
}

void writeTextOutput(const std::string& path, const std::string& text) {
  OutputTarget target(path);
  target.stream() << text;
  target.commit();
}

namespace {

std::filesystem::path exeDir() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::path() : p.parent_path();
}

}  // namespace

void runPythonReport(const std::string& dir, const std::vector<std::string>& extra) {
  const char* py_env = std::getenv("ORIENT_PYTHON");
  const std::string python = (py_env && *py_env) ? py_env : "/usr/bin/python3";
  // Build tree: <build>/bin/orient and <build>/python/orient; else the installed package.
  const std::filesystem::path build_py = exeDir() / ".." / "python";
  std::string pythonpath;
  if (std::filesystem::exists(build_py / "orient" / "report.py")) {
    pythonpath = std::filesystem::weakly_canonical(build_py).string();
  }
  if (!pythonpath.empty()) {
    const char* old = std::getenv("PYTHONPATH");
    if (old && *old) pythonpath.append(":").append(old);
    setenv("PYTHONPATH", pythonpath.c_str(), 1);
  }
  setenv("MPLBACKEND", "Agg", 1);
  std::vector<std::string> args{python, "-m", "orient.report", dir};
  args.insert(args.end(), extra.begin(), extra.end());
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::cout.flush();
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, python.c_str(), nullptr, nullptr, argv.data(), environ);
  if (rc != 0) throw Error(fmt::format("cannot start {} to draw the figures (errno {})", python, rc));
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) throw Error("waiting for the Python report renderer failed");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw Error(
        fmt::format("the Python report renderer ({} -m orient.report) failed with status {}; the numbers "
                    "are in {} (PYTHONPATH={})",
                    python, WIFEXITED(status) ? WEXITSTATUS(status) : -1, dir,
                    pythonpath.empty() ? "<installed package>" : pythonpath));
  }
}

AnalysisOptions toAnalysisOptions(double skip_s, const std::string& band, std::size_t nfft,
                                  std::size_t bins) {
  AnalysisOptions ao;
  ao.skip_s = skip_s;
  if (!band.empty()) {
    const std::vector<double> b = parseDoubleList(band, 2, "--band");
    if (!(b[0] >= 0 && b[1] > b[0])) throw UsageError("--band: need 0 <= LO < HI (Hz)");
    ao.compare.band.lo_hz = b[0];
    ao.compare.band.hi_hz = b[1];
  }
  if (nfft < 8) throw UsageError("--nfft: need at least 8 samples");
  if (bins < 1) throw UsageError("--bins: need at least 1 bin");
  ao.compare.welch.segment_length = nfft;
  ao.compare.histogram_bins = bins;
  return ao;
}

namespace {

struct AnalyzeCliOptions {
  RecordingOptions rec;
  std::string json;
  bool series = false;
  double skip_s = 0;
  std::string band;
  std::size_t nfft = 256;
  std::size_t bins = 64;
  bool quiet = false;
};

void analyzeCommand(const AnalyzeCliOptions& o) {
  const FilterConfig fc = resolveEkf21(o.rec);
  const Recording rec = loadRecording(o.rec);
  const FilterTrace tr = runEkf21Trace(rec, fc.ekf21, fc.paper21, fc.q0);
  const AnalysisResult res = analyzeRecording(rec, tr, toAnalysisOptions(o.skip_s, o.band, o.nfft, o.bins));
  if (!o.json.empty()) writeTextOutput(o.json, analysisJson(res, o.series) + "\n");
  if (o.json != "-" && !o.quiet) {
    std::cout << formatAnalysisTable(res);
    if (!res.still.valid)
      std::cout << "(no still stretch found: the JSON's noise_reduction_db is the whole-recording value)\n";
  }
}

}  // namespace

void registerAnalyze(CLI::App& app) {
  auto o = std::make_shared<AnalyzeCliOptions>();
  CLI::App* sub =
      app.add_subcommand("analyze",
                         "Raw vs filtered (unbiased) signals per sensor and axis: statistics, Welch PSD, "
                         "histograms and the noise-power "
                         "reduction in dB, on the still stretches and on the whole recording (docs/cli.md)");
  addRecordingOptions(*sub, o->rec, true);
  sub->add_option("--json", o->json, "Write the analysis as JSON to this file ('-' = stdout, then no table)");
  sub->add_flag("--series", o->series, "Include the PSDs (dB) and histograms of every axis in the JSON");
  sub->add_option("--skip", o->skip_s, "Leave out this many seconds at the start (filter transient)")
      ->default_val(0.0)
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--band", o->band, "Band of the noise-power reduction LO,HI in Hz (default 1,fs/2)");
  sub->add_option("--nfft", o->nfft, "Welch window length in samples (clamped to the shortest still stretch)")
      ->default_val(256);
  sub->add_option("--bins", o->bins, "Histogram bins")->default_val(64);
  sub->add_flag("-q,--quiet", o->quiet, "Do not print the table");
  sub->callback([o] { analyzeCommand(*o); });
}

}  // namespace orient::cli
