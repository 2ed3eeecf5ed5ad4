// orient — filter evaluation on BROAD-layout datasets and orientation files (see evaluate.hpp).
#include "orient/evaluate.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <thread>

#include "broad_detail.hpp"

namespace orient {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

std::vector<Quat<double>> runFilter(const FilterConfig& config, const BroadTrial& trial) {
  if (!(trial.sampling_rate > 0.0)) throw DataError("<trial>", "sampling rate is not positive");
  FilterConfig enu = config;
  enu.ekf.frame = Frame::ENU;
  AnyFilter filter(enu);
  const std::size_t n = trial.size();
  const FilterRows rows{trial.imu_gyr.data(),
                        trial.imu_acc.data(),
                        config.use_mag ? trial.imu_mag.data() : nullptr,
                        nullptr,
                        n,
                        1.0 / trial.sampling_rate};
  std::vector<Quat<double>> out(n);
  if (Ekf21Smoother<double>* sm = filter.smoother()) {
    sm->reserve(n);
    filter.updateRows(rows, [](std::size_t) {});
    sm->smooth();
    for (std::size_t i = 0; i < n; ++i) out[i] = sm->quaternion(i);
  } else {
    filter.updateRows(rows, [&](std::size_t i) { out[i] = filter.quaternion(); });
  }
  return out;
}

TrialEvaluation evaluateTrial(const FilterConfig& config, const BroadTrial& trial, std::string name,
                              bool keep_series) {
  TrialEvaluation r;
  r.name = std::move(name);
  r.sampling_rate = trial.sampling_rate;
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<Quat<double>> est = runFilter(config, trial);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::vector<Quat<double>> ref(trial.size());
  for (std::size_t i = 0; i < ref.size(); ++i) {
    const auto row = trial.opt_quat.row(static_cast<Eigen::Index>(i));
    ref[i] = Quat<double>(row(0), row(1), row(2), row(3));
  }
  ErrorSeries s = computeErrors(est, ref);
  r.rmse = rmse(s, std::span<const std::uint8_t>(trial.movement));
  if (keep_series) {
    r.errors = std::move(s);
    r.movement = trial.movement;
  }
  return r;
}

namespace {

// Which trials of DIR/trials.json to read (their files exist) and which are missing.
BroadDataset planDataset(const std::filesystem::path& dir, std::span<const std::string> only,
                         std::vector<std::string>* names) {
  BroadDataset ds;
  ds.dir = dir;
  const std::filesystem::path tj = dir / "trials.json";
  if (!std::filesystem::is_regular_file(tj)) throw IoError(tj.string(), "trials.json not found");
  ds.structure = loadBroadTrials(tj);
  for (const auto& entry : ds.structure.trials) {
    const std::string& name = entry.first;  // (not a structured binding: clang 14 can't capture those)
    if (!only.empty() &&
        std::none_of(only.begin(), only.end(), [&](const std::string& p) { return name.rfind(p, 0) == 0; })) {
      continue;
    }
    if (!std::filesystem::is_regular_file(dir / (name + ".hdf5"))) {
      ds.missing.push_back(name);
      continue;
    }
    names->push_back(name);
  }
  return ds;
}

void aggregate(const BroadTrials& structure, DatasetEvaluation* ev) {
  std::map<std::string, Rmse> per;
  for (const auto& t : ev->trials) per[t.name] = t.rmse;
  ev->groups = groupMeans(structure, per);
  for (const auto& g : structure.groups) {
    if (ev->groups.count(g)) ev->group_order.push_back(g);
  }
}

unsigned workerCount(unsigned requested, std::size_t trials) {
  const unsigned nt = requested ? requested : std::max(1u, std::thread::hardware_concurrency());
  return std::min<unsigned>(nt, static_cast<unsigned>(std::max<std::size_t>(1, trials)));
}

}  // namespace

BroadDataset loadBroadDataset(const std::filesystem::path& dir, std::span<const std::string> only) {
  std::vector<std::string> names;
  BroadDataset ds = planDataset(dir, only, &names);
  for (std::string& name : names) {
    const std::string f = (dir / (name + ".hdf5")).string();
    ds.trials.push_back(LoadedTrial{std::move(name), readBroad(f)});
  }
  return ds;
}

// Loading and filtering overlap: this thread reads the trials in order (the HDF5 library is not
// thread-safe, so it is the only one that touches it) and hands each to the worker threads as
// soon as it is read; a trial's data is freed when it has been scored.
DatasetEvaluation evaluateDatasetDir(const std::filesystem::path& dir, std::span<const std::string> only,
                                     const FilterConfig& config, const EvalOptions& opt) {
  std::vector<std::string> names;
  const BroadDataset plan = planDataset(dir, only, &names);
  const std::size_t n = names.size();
  DatasetEvaluation ev;
  ev.missing = plan.missing;
  ev.trials.resize(n);
  std::vector<std::unique_ptr<BroadTrial>> data(n);
  std::mutex mu;
  std::condition_variable cv;
  std::size_t loaded = 0, next = 0;
  bool failed = false;
  std::exception_ptr error;
  auto fail = [&](std::exception_ptr e) {
    const std::lock_guard<std::mutex> lk(mu);
    if (!failed) error = e;
    failed = true;
    cv.notify_all();
  };
  auto worker = [&]() {
    for (;;) {
      std::size_t i;
      {
        std::unique_lock<std::mutex> lk(mu);
        cv.wait(lk, [&] { return failed || next < loaded || next >= n; });
        if (failed || next >= n) return;
        i = next++;
      }
      try {
        ev.trials[i] = evaluateTrial(config, *data[i], names[i], opt.keep_series);
        data[i].reset();
      } catch (...) {
        fail(std::current_exception());
        return;
      }
    }
  };
  const auto t0 = std::chrono::steady_clock::now();
  // The HDF5 reader process is forked before the workers start (see prepareBroadReader); the reads
  // below follow each other without pause, so it stays alive until the last one.
  if (n > 0) detail::prepareBroadReader();
  std::vector<std::thread> pool;
  const unsigned nt = workerCount(opt.threads, n);
  for (unsigned k = 0; k < nt; ++k) pool.emplace_back(worker);
  for (std::size_t i = 0; i < n; ++i) {
    try {
      auto t = std::make_unique<BroadTrial>(readBroad((dir / (names[i] + ".hdf5")).string()));
      const std::lock_guard<std::mutex> lk(mu);
      if (failed) break;
      data[i] = std::move(t);
      ++loaded;
      cv.notify_all();
    } catch (...) {
      fail(std::current_exception());
      break;
    }
  }
  for (auto& th : pool) th.join();
  ev.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (error) std::rethrow_exception(error);
  aggregate(plan.structure, &ev);
  return ev;
}

DatasetEvaluation evaluateDataset(const BroadDataset& ds, const FilterConfig& config,
                                  const EvalOptions& opt) {
  DatasetEvaluation ev;
  ev.missing = ds.missing;
  ev.trials.resize(ds.trials.size());
  const unsigned nt = workerCount(opt.threads, ds.trials.size());
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::atomic<bool> failed{false};
  auto worker = [&]() {
    while (!failed.load()) {
      const std::size_t i = next.fetch_add(1);
      if (i >= ds.trials.size()) return;
      try {
        ev.trials[i] = evaluateTrial(config, ds.trials[i].data, ds.trials[i].name, opt.keep_series);
      } catch (...) {
        if (!failed.exchange(true)) error = std::current_exception();
      }
    }
  };
  const auto t0 = std::chrono::steady_clock::now();
  if (nt <= 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (unsigned k = 0; k < nt; ++k) pool.emplace_back(worker);
    for (auto& th : pool) th.join();
  }
  ev.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (error) std::rethrow_exception(error);
  aggregate(ds.structure, &ev);
  return ev;
}

std::string formatEvaluationTable(const DatasetEvaluation& ev) {
  std::string out;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-48s %6s %9s %9s %9s\n", "group / trial", "n", "total", "heading",
                "incl.");
  out.append(buf);
  for (const auto& g : ev.group_order) {
    const GroupMean& m = ev.groups.at(g);
    std::snprintf(buf, sizeof buf, "%-48s %6zu %9.3f %9.3f %9.3f\n", g.c_str(), m.count, m.total_deg,
                  m.heading_deg, m.inclination_deg);
    out.append(buf);
  }
  out.append("\n");
  for (const auto& t : ev.trials) {
    std::snprintf(buf, sizeof buf, "%-48s %6s %9.3f %9.3f %9.3f\n", t.name.c_str(), "", t.rmse.total_deg,
                  t.rmse.heading_deg, t.rmse.inclination_deg);
    out.append(buf);
  }
  if (!ev.missing.empty()) {
    std::snprintf(buf, sizeof buf, "(%zu listed trials not found, skipped)\n", ev.missing.size());
    out.append(buf);
  }
  return out;
}

std::string evaluationJson(const DatasetEvaluation& ev, std::string_view filter_name) {
  nlohmann::ordered_json j;
  j["filter"] = std::string(filter_name);
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(); };
  nlohmann::ordered_json groups = nlohmann::ordered_json::object();
  for (const auto& g : ev.group_order) {
    const GroupMean& m = ev.groups.at(g);
    groups[g] = {{"total_deg", num(m.total_deg)},
                 {"heading_deg", num(m.heading_deg)},
                 {"inclination_deg", num(m.inclination_deg)},
                 {"count", m.count}};
  }
  nlohmann::ordered_json trials = nlohmann::ordered_json::object();
  for (const auto& t : ev.trials) {
    trials[t.name] = {{"total_deg", num(t.rmse.total_deg)},
                      {"heading_deg", num(t.rmse.heading_deg)},
                      {"inclination_deg", num(t.rmse.inclination_deg)},
                      {"n", t.rmse.n}};
  }
  j["groups"] = groups;
  j["trials"] = trials;
  j["missing"] = ev.missing;
  return j.dump(2);
}

void writeEvaluationCsv(const DatasetEvaluation& ev, std::ostream& out) {
  out << "kind,name,total_deg,heading_deg,inclination_deg,count\n";
  char buf[512];
  for (const auto& g : ev.group_order) {
    const GroupMean& m = ev.groups.at(g);
    std::snprintf(buf, sizeof buf, "group,%s,%.6f,%.6f,%.6f,%zu\n", g.c_str(), m.total_deg, m.heading_deg,
                  m.inclination_deg, m.count);
    out << buf;
  }
  for (const auto& t : ev.trials) {
    std::snprintf(buf, sizeof buf, "trial,%s,%.6f,%.6f,%.6f,%zu\n", t.name.c_str(), t.rmse.total_deg,
                  t.rmse.heading_deg, t.rmse.inclination_deg, t.rmse.n);
    out << buf;
  }
}

void writeErrorSeriesCsv(const TrialEvaluation& t, std::ostream& out) {
  if (t.errors.size() == 0) throw UsageError("writeErrorSeriesCsv: no error series kept for " + t.name);
  out << "t,total_deg,heading_deg,inclination_deg,movement\n";
  char buf[160];
  const double dt = t.sampling_rate > 0 ? 1.0 / t.sampling_rate : 0.0;
  for (std::size_t i = 0; i < t.errors.size(); ++i) {
    const int mv = i < t.movement.size() ? (t.movement[i] ? 1 : 0) : 1;
    std::snprintf(buf, sizeof buf, "%.5f,%.5f,%.5f,%.5f,%d\n", static_cast<double>(i) * dt,
                  t.errors.total_deg[i], t.errors.heading_deg[i], t.errors.inclination_deg[i], mv);
    out << buf;
  }
}

ErrorSeries compareSeries(const OrientationSeries& est, const OrientationSeries& ref,
                          std::vector<std::uint8_t>* mask_out) {
  const std::size_t n = est.q.size();
  std::vector<Quat<double>> paired(n, Quat<double>(kNaN, kNaN, kNaN, kNaN));
  std::vector<std::uint8_t> mask(n, 1);
  if (n == ref.q.size()) {
    paired = ref.q;
    if (!ref.mask.empty()) mask = ref.mask;
  } else {
    if (est.t.size() != n || ref.t.size() != ref.q.size() || ref.q.empty()) {
      throw DataError("<compare>", "estimate has " + std::to_string(n) + " rows and the reference " +
                                       std::to_string(ref.q.size()) +
                                       ": pairing by time needs a t column in both");
    }
    // Nearest reference sample in time (reference times non-decreasing).
    const double span_pad =
        ref.q.size() > 1 ? (ref.t.back() - ref.t.front()) / double(ref.q.size() - 1) : 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double ti = est.t[i];
      auto it = std::lower_bound(ref.t.begin(), ref.t.end(), ti);
      std::size_t k;
      if (it == ref.t.end()) {
        k = ref.t.size() - 1;
      } else {
        k = static_cast<std::size_t>(it - ref.t.begin());
        if (k > 0 && std::abs(ref.t[k - 1] - ti) <= std::abs(ref.t[k] - ti)) --k;
      }
      if (std::abs(ref.t[k] - ti) > span_pad + 1e-9) {
        mask[i] = 0;
        continue;
      }
      paired[i] = ref.q[k];
      mask[i] = ref.mask.empty() ? 1 : ref.mask[k];
    }
  }
  if (!est.mask.empty() && est.mask.size() == n) {
    for (std::size_t i = 0; i < n; ++i) mask[i] = mask[i] && est.mask[i];
  }
  if (mask_out) *mask_out = std::move(mask);
  return computeErrors(est.q, paired);
}

}  // namespace orient
