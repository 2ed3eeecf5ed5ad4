// orient run — filter an IMU recording (CSV file, CSV on stdin, BROAD HDF5) and write one estimate row
// per input row (docs/cli.md).
#include <fmt/core.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>

#include "cli_common.hpp"

namespace orient::cli {

namespace {

struct RunOptions {
  std::string input;
  InputOptions in;
  FilterOptions filter;
  OutputOptions out;
  std::string on_bad_sample = "skip";
  bool quiet = false;
  bool no_progress = false;
  std::string calibration;  ///< --calibration CAL.json ("" = none)
  bool legacy_columns = false;
};

/// Sample-rate and gap statistics over the accepted time stamps.
class TimeStats {
 public:
  explicit TimeStats(double nominal_dt) : nominal_(nominal_dt) {}

  void add(double dt, double t, std::size_t loc) {
    ++n_;
    sum_ += dt;
    min_ = std::min(min_, dt);
    max_ = std::max(max_, dt);
    if (nominal_ > 0) {
      check(dt, t, loc);
      return;
    }
    early_.push_back({dt, t, loc});
    if (early_.size() == kEarly) settle();
  }

  /// Fix the nominal period from the first dts (median) and check them for gaps.
  void settle() {
    if (nominal_ > 0 || early_.empty()) return;
    std::vector<double> d;
    d.reserve(early_.size());
    for (const auto& e : early_) d.push_back(e.dt);
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
    nominal_ = d[d.size() / 2];
    for (const auto& e : early_) check(e.dt, e.t, e.loc);
    early_.clear();
    early_.shrink_to_fit();
  }

  struct Gap {
    double dt, t;
    std::size_t loc;
  };
  std::size_t n_ = 0;
  double sum_ = 0, min_ = std::numeric_limits<double>::infinity(), max_ = 0;
  double nominal_ = 0;
  std::size_t gaps_ = 0;
  double largest_gap_ = 0;
  std::vector<Gap> first_gaps_;

 private:
  static constexpr std::size_t kEarly = 1000;
  void check(double dt, double t, std::size_t loc) {
    if (nominal_ > 0 && dt > 10.0 * nominal_) {
      ++gaps_;
      largest_gap_ = std::max(largest_gap_, dt);
      if (first_gaps_.size() < 5) first_gaps_.push_back({dt, t, loc});
    }
  }
  std::vector<Gap> early_;
};

std::string fmtDt(double s) {
  if (s < 1e-3) return fmt::format("{:.1f} µs", s * 1e6);
  if (s < 1.0) return fmt::format("{:.3g} ms", s * 1e3);
  return fmt::format("{:.3g} s", s);
}

const char* nonFiniteSensor(const ImuSample& s) {
  if (!s.gyr_body.allFinite()) return "gyroscope";
  if (!s.acc_body.allFinite()) return "accelerometer";
  if (s.has_mag && !s.mag_body.allFinite()) return "magnetometer";
  return nullptr;
}

void runCommand(const RunOptions& o) {
  const auto t_start = std::chrono::steady_clock::now();
  const FilterConfig fc = resolveFilter(o.filter);
  const bool fail_on_bad = o.on_bad_sample == "fail";
  std::optional<Calibration> cal;
  if (!o.calibration.empty()) cal = loadCalibrationFile(o.calibration);
  auto src = openSource(o.input, o.in);
  src->setReportBadLinesAtEnd(o.quiet);  // else listed in the summary
  OutputTarget target(o.out.path);
  auto writer = makeWriter(o.out, target, estimateColumns(o.legacy_columns), src->live());
  Estimator est(fc);
  Progress progress(!o.no_progress && !src->live());

  TimeStats ts(o.in.rate_hz > 0 ? 1.0 / o.in.rate_hz : 0.0);
  std::size_t n = 0, written = 0;
  std::size_t bad_time_nonfinite = 0, bad_time_order = 0, filter_rejected = 0;
  std::array<std::size_t, 3> nonfinite{0, 0, 0};  // gyr, acc, mag
  std::array<std::size_t, 12> flag_counts{};
  double t_first = std::numeric_limits<double>::quiet_NaN(), t_last = t_first;
  double t_prev = 0;
  bool have_prev = false;
  std::array<double, kNumEstimateColumns> row{};
  ImuSample s;
  while (src->next(s)) {
    ++n;
    const bool time_ok = std::isfinite(s.t) && (!have_prev || s.t > t_prev);
    const char* bad_sensor = nonFiniteSensor(s);
    if (fail_on_bad && (!time_ok || bad_sensor != nullptr)) {
      std::string why;
      if (!std::isfinite(s.t)) {
        why = fmt::format("non-finite time stamp ({})", s.t);
      } else if (!time_ok) {
        why = fmt::format("time stamp {} is not after the previous one ({})", s.t, t_prev);
      } else {
        why = fmt::format("non-finite {} value (NaN/Inf)", bad_sensor);
      }
      throw src->errorHere(why + " and --on-bad-sample fail was given");
    }
    std::uint32_t flags = 0;
    if (!time_ok) {
      flags = est.skip(s.has_mag);
      (std::isfinite(s.t) ? bad_time_order : bad_time_nonfinite) += 1;
    } else {
      const double dt = have_prev ? s.t - t_prev : 0.0;
      if (cal) {  // --calibration: corrected acc and mag go into the filter
        s.acc_body = cal->applyAcc(s.acc_body);
        if (s.has_mag) s.mag_body = cal->applyMag(s.mag_body);
      }
      flags = est.update(s, dt);
      if (have_prev) ts.add(dt, s.t, src->location());
      if (!have_prev) t_first = s.t;
      t_last = s.t;
      t_prev = s.t;
      have_prev = true;
      if (bad_sensor != nullptr) {
        if (!s.gyr_body.allFinite()) ++nonfinite[0];
        if (!s.acc_body.allFinite()) ++nonfinite[1];
        if (s.has_mag && !s.mag_body.allFinite()) ++nonfinite[2];
      } else if ((flags & kFlagRejected) != 0) {
        ++filter_rejected;
      }
    }
    for (std::size_t b = 0; b < flag_counts.size(); ++b) flag_counts[b] += (flags >> b) & 1u;
    if ((n - 1) % o.out.every == 0) {
      row[0] = s.t;
      est.fillRow(row, flags);
      writer->writeRow(row);
      ++written;
    }
    progress.update(src->progress(), n);
  }
  progress.finish();
  if (n == 0) warn(fmt::format("{}: no data rows after the header", src->name()));
  target.commit();
  ts.settle();
  if (o.quiet) return;

  // ---- summary on stderr ----
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  const std::size_t rejected = bad_time_nonfinite + bad_time_order + nonfinite[0] + nonfinite[1] +
                               nonfinite[2] +
                               filter_rejected;  // a sample may count in several sensors; fine for a summary
  std::size_t rejected_rows = flag_counts[4];
  fmt::print(stderr, "orient run: {} -> {} ({}, {})\n", src->name(), target.name(), filterName(fc.kind),
             src->hasMag() ? "9D" : "6D");
  fmt::print(stderr, "  samples read: {}, rows written: {}\n", n, written);
  if (src->badLineCount() > 0)
    fmt::print(stderr, "  malformed lines skipped (--on-bad-line skip; no output row): {}\n",
               src->badLineSummary());
  if (rejected_rows == 0 && rejected == 0) {
    fmt::print(stderr, "  rejected: 0\n");
  } else {
    std::string why;
    const auto add = [&](std::size_t k, const char* what) {
      if (k == 0) return;
      if (!why.empty()) why.append(", ");
      why.append(fmt::format("{} {}", k, what));
    };
    add(nonfinite[0], "NaN/Inf gyroscope");
    add(nonfinite[1], "NaN/Inf accelerometer");
    add(nonfinite[2], "NaN/Inf magnetometer");
    add(bad_time_order, "non-increasing time stamp");
    add(bad_time_nonfinite, "NaN/Inf time stamp");
    add(filter_rejected, "rejected by the filter");
    fmt::print(stderr, "  rejected: {} ({}); their rows carry the previous estimate and flag 16\n",
               rejected_rows, why);
  }
  if (ts.n_ > 0) {
    const double span = t_last - t_first;
    fmt::print(
        stderr,
        "  time: {:.6g} s to {:.6g} s ({:.6g} s); rate: nominal {:.6g} Hz (median dt {}), mean {:.6g} Hz\n",
        t_first, t_last, span, 1.0 / ts.nominal_, fmtDt(ts.nominal_), static_cast<double>(ts.n_) / span);
    fmt::print(stderr, "  dt: min {}, mean {}, max {}\n", fmtDt(ts.min_),
               fmtDt(ts.sum_ / static_cast<double>(ts.n_)), fmtDt(ts.max_));
    if (ts.gaps_ == 0) {
      fmt::print(stderr, "  gaps (dt > 10 periods): none\n");
    } else {
      std::string list;
      for (const auto& g : ts.first_gaps_) {
        if (!list.empty()) list.append("; ");
        list.append(
            fmt::format("{} {} (t = {:.6g} s, dt = {})", src->locationKind(), g.loc, g.t, fmtDt(g.dt)));
      }
      fmt::print(stderr, "  gaps (dt > 10 periods): {}, largest {}, propagated with the real dt: {}{}\n",
                 ts.gaps_, fmtDt(ts.largest_gap_), list, ts.gaps_ > ts.first_gaps_.size() ? "; ..." : "");
    }
  }
  if (fc.kind == FilterKind::Ekf21) {
    fmt::print(stderr,
               "  flags: initialising {}, still {}, mag disturbed {} (magnetometer update skipped: field "
               "norm or dip "
               "off the reference), acc disturbed {}, gap {}, reinitialised {}, acc skipped {}\n",
               flag_counts[0], flag_counts[1], flag_counts[2], flag_counts[3], flag_counts[7], flag_counts[5],
               flag_counts[9]);
  }
  const double mb = static_cast<double>(src->sizeBytes()) / 1e6;
  if (mb > 0) {
    fmt::print(stderr, "  run time: {:.3g} s ({:.3g} MB/s, {:.3g} samples/s)\n", secs, mb / secs,
               static_cast<double>(n) / secs);
  } else {
    fmt::print(stderr, "  run time: {:.3g} s ({:.3g} samples/s)\n", secs, static_cast<double>(n) / secs);
  }
  if (n > 0) fmt::print(stderr, "{}", est.finalStateSummary());
}

}  // namespace

void registerRun(CLI::App& app) {
  auto o = std::make_shared<RunOptions>();
  CLI::App* sub =
      app.add_subcommand("run", "Run a filter over an IMU recording; one output row per input row");
  sub->add_option(
         "input", o->input,
         "Input: a CSV file (header t,gx,gy,gz,ax,ay,az[,mx,my,mz]), '-' for CSV on stdin (live: each "
         "row is written and flushed as soon as its sample arrives), or a BROAD .hdf5 trial")
      ->required();
  addInputOptions(*sub, o->in);
  addFilterOptions(*sub, o->filter);
  addOutputOptions(*sub, o->out);
  sub->add_option(
         "--on-bad-sample", o->on_bad_sample,
         "A sample with NaN/Inf or a non-increasing time stamp: skip (row flagged, counted; default) or "
         "fail (exit 3 naming file and line)")
      ->default_str("skip")
      ->check(CLI::IsMember({"skip", "fail"}));
  sub->add_flag("-q,--quiet", o->quiet, "No summary on stderr");
  sub->add_flag("--no-progress", o->no_progress, "No progress bar (it is only shown on a terminal anyway)");
  sub->add_option("--calibration", o->calibration,
                  "Calibration JSON (orient calibrate): acc and mag are corrected before the filter "
                  "(after --remap; see docs/calibration.md)");
  sub->add_flag("--legacy-columns", o->legacy_columns,
                "Write the former output column names (wx.., lax.., fx.., bgx.., bax.., bmx..)")
      ->group("Output");
  sub->footer(estimateColumnsHelp());
  sub->callback([o] { runCommand(*o); });
}

}  // namespace orient::cli
