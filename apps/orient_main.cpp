// orient — command-line tool. Each subcommand lives in apps/cmd_<name>.cpp and is added here by one
// register call (see cli_common.hpp). Exit codes: 0 ok, 1 other failure, 2 usage, 3 bad data, 4 I/O.
#include <fmt/core.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "analysis_cli.hpp"
#include "cli_common.hpp"
#include "orient/io.hpp"
#include "orient/version.hpp"

namespace orient::cli {
void registerEval(CLI::App& app);
}  // namespace orient::cli

namespace {

std::size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0u : 1u)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

/// "unknown command 'rn' (did you mean 'run'?)" with the closest subcommand names.
std::string unknownCommand(const CLI::App& app, const std::string& name) {
  std::string best;
  std::size_t best_d = 3;  // suggest only names within two edits (or a prefix)
  std::string all;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    const std::string& n = sub->get_name();
    all += (all.empty() ? "" : ", ") + n;
    std::size_t d = editDistance(name, n);
    if (n.rfind(name, 0) == 0) d = std::min<std::size_t>(d, 1);
    if (d < best_d) {
      best_d = d;
      best = n;
    }
  }
  std::string msg = fmt::format("unknown command '{}'", name);
  if (!best.empty()) msg += fmt::format(" (did you mean '{}'?)", best);
  return msg + fmt::format("; commands: {}", all);
}

CLI::App* findCommand(CLI::App& app, const std::string& name) {
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; }))
    if (sub->get_name() == name) return sub;
  return nullptr;
}

std::string oneLine(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

/// The subcommand being run ("" before one was recognised).
std::string currentCommand(const CLI::App& app) {
  const auto subs = app.get_subcommands();
  return subs.empty() ? std::string() : subs.front()->get_name();
}

/// Usage error: "orient: error: [CMD: ]MSG" and a hint line naming the help to read.
int usageError(const std::string& cmd, const std::string& msg) {
  std::cout.flush();
  fmt::print(stderr, "orient: error: {}{}\n", cmd.empty() ? "" : cmd + ": ", oneLine(msg));
  fmt::print(stderr, "orient: hint: see 'orient {}--help'\n", cmd.empty() ? "" : cmd + " ");
  return orient::kExitUsage;
}

}  // namespace

int main(int argc, char** argv) {
  std::ios::sync_with_stdio(false);
  CLI::App app{
      "orient — IMU orientation estimation (AHRS): the two-step 21-state EKF of Farahan et al. (2022) "
      "and classical baselines.\nUnits: s, rad/s, m/s², µT; quaternions [w x y z], sensor-to-earth (ENU "
      "unless --frame ned). See docs/cli.md.",
      "orient"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("orient ") + orient::kVersion);
  app.footer("Exit codes: 0 success, 2 usage error, 3 bad input data, 4 I/O error, 1 other failure.");

  // ---- subcommands: one line each ----
  orient::cli::registerRun(app);
  orient::cli::registerSimulate(app);
  orient::cli::registerParams(app);
  orient::cli::registerCalibrate(app);
  orient::cli::registerEval(app);         // cmd_eval.cpp (declared there)
  orient::cli::registerAnalyze(app);      // cmd_analyze.cpp (analysis_cli.hpp)
  orient::cli::registerReport(app);       // cmd_report.cpp
  orient::cli::registerSensitivity(app);  // cmd_sensitivity.cpp
  // [subcommands: add new register calls above this line]

  // `orient help [CMD]`, and an unknown first word named as such (CLI11 would say "A subcommand is
  // required" or that the arguments were not expected).
  if (argc >= 2 && argv[1][0] != '-') {
    const std::string first = argv[1];
    if (first == "help") {
      // `orient help CMD` is `orient CMD --help`
      if (argc == 2) {
        std::cout << app.help();
        return 0;
      }
      const std::string name = argv[2];
      if (findCommand(app, name) == nullptr) return usageError("", unknownCommand(app, name));
      static char help_flag[] = "--help";
      char* args[] = {argv[0], argv[2], help_flag};
      try {
        app.parse(3, args);
      } catch (const CLI::ParseError& e) {
        return app.exit(e);
      }
      return 0;
    }
    if (findCommand(app, first) == nullptr) return usageError("", unknownCommand(app, first));
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help / --version exit 0; every command-line error is a usage error (exit 2).
    if (e.get_exit_code() == 0) return app.exit(e);
    return usageError(currentCommand(app), e.what());
  } catch (const orient::UsageError& e) {
    return usageError(currentCommand(app), e.what());
  } catch (const orient::Error& e) {
    std::cout.flush();
    fmt::print(stderr, "orient: error: {}\n", oneLine(e.what()));
    return e.exit_code();
  } catch (const std::exception& e) {
    std::cout.flush();
    fmt::print(stderr, "orient: error: {}\n", e.what());
    return orient::kExitFailure;
  }
  return 0;
}
