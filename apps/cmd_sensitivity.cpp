// orient sensitivity INPUT [--q0 w,x,y,z ...] [--dq0 w,x,y,z ...]: the paper's initial-condition study
// (§5, Figure 19). Ekf21 runs from its own initialisation (the correct run) and from each wrong start;
// per run: the time after which it stays within 1° and 5° of the correct run, and the final difference
// (orient/report.hpp, sensitivityStudy). Table on stdout, --json / --csv, and a figure with --plot DIR.
#include <fmt/core.h>

#include <filesystem>
#include <iostream>
#include <memory>

#include "analysis_cli.hpp"

namespace orient::cli {
namespace {

struct SensitivityCliOptions {
  RecordingOptions rec;
  std::vector<std::string> q0, dq0;
  std::vector<double> thresholds{1.0, 5.0};
  double q0_sigma_deg = rad2deg(0.2);
  std::string json, csv, plot;
};

void sensitivityCommand(const SensitivityCliOptions& o) {
  const FilterConfig fc = resolveEkf21(o.rec);
  std::vector<SensitivityStart> starts;
  for (const std::string& q : o.q0) starts.push_back({parseQuatWxyz(q, "--q0"), false, ""});
  for (const std::string& q : o.dq0) starts.push_back({parseQuatWxyz(q, "--dq0"), true, ""});
  if (starts.empty()) starts = defaultSensitivityStarts();
  for (double t : o.thresholds) {
    if (!(t > 0)) throw UsageError("--thresholds: every threshold must be > 0 degrees");
  }
  if (!(o.q0_sigma_deg > 0)) throw UsageError("--q0-sigma: must be > 0 degrees");
  const Recording rec = loadRecording(o.rec);
  SensitivityOptions so;
  so.thresholds_deg = o.thresholds;
  so.q0_sigma_rad = deg2rad(o.q0_sigma_deg);
  so.paper21 = fc.paper21;
  const SensitivityResult res = sensitivityStudy(rec, fc.ekf21, starts, so);
  if (o.json != "-" && o.csv != "-") {
    std::cout << fmt::format(
        "{}: {} samples, {:.1f} s at {:.3f} Hz; settle time = time after which the run stays "
        "within the threshold of the correct run\n",
        o.rec.input, rec.size(), res.t.back(), rec.fs_hz);
    std::cout << formatSensitivityTable(res);
  }
  if (!o.json.empty()) writeTextOutput(o.json, sensitivityJson(res) + "\n");
  if (!o.csv.empty()) {
    OutputTarget t(o.csv);
    writeSensitivityCsv(res, t.stream());
    t.commit();
  }
  if (!o.plot.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(o.plot, ec);
    if (ec || !std::filesystem::is_directory(o.plot))
      throw IoError(o.plot, "cannot create the output directory");
    const std::filesystem::path dir(o.plot);
    writeTextOutput((dir / "sensitivity.json").string(), sensitivityJson(res) + "\n");
    const std::size_t stride = std::max<std::size_t>(1, res.t.size() / 20000);
    OutputTarget t((dir / "sensitivity_series.csv").string());
    writeSensitivitySeriesCsv(res, t.stream(), stride);
    t.commit();
    runPythonReport(o.plot);
    std::cout << fmt::format("figure: {}\n", (dir / "index.html").string());
  }
}

}  // namespace

void registerSensitivity(CLI::App& app) {
  auto o = std::make_shared<SensitivityCliOptions>();
  CLI::App* sub = app.add_subcommand("sensitivity",
                                     "Initial-orientation sensitivity (paper §5): run Ekf21 from its own "
                                     "initialisation and from wrong starts, "
                                     "report the time to stay within 1° and 5° of the correct run and the "
                                     "final difference (docs/sensitivity.md)");
  addRecordingOptions(*sub, o->rec, false);
  sub->add_option(
         "--q0", o->q0,
         "Wrong initial orientation w,x,y,z (sensor-to-earth, normalised; repeatable). Without --q0/--dq0: "
         "the paper's [0.85,0.03,0.05,0.02], its perturbation proper->wrong, a 90° roll and a 180° yaw error")
      ->allow_extra_args(false);
  sub->add_option("--dq0", o->dq0,
                  "Wrong start relative to the correct one: rotation w,x,y,z applied in the earth frame to "
                  "the correct "
                  "run's first estimate (repeatable)")
      ->allow_extra_args(false);
  sub->add_option("--thresholds", o->thresholds, "Convergence thresholds in degrees")
      ->default_str("1 5")
      ->expected(1, 16);
  sub->add_option("--q0-sigma", o->q0_sigma_deg,
                  "Standard deviation the filter is told for a given start, degrees")
      ->default_val(rad2deg(0.2));
  sub->add_option("--json", o->json, "Write the result as JSON ('-' = stdout, then no table)");
  sub->add_option("--csv", o->csv, "Write the table as CSV ('-' = stdout, then no table)");
  sub->add_option("--plot", o->plot,
                  "Directory for the figure (PNG + index.html, drawn by python -m orient.report)");
  sub->callback([o] { sensitivityCommand(*o); });
}

}  // namespace orient::cli
