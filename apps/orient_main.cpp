// orient — command-line tool. Each subcommand lives in apps/cmd_<name>.cpp and is added here by one
// register call (see cli_common.hpp). Exit codes: 0 ok, 1 other failure, 2 usage, 3 bad data, 4 I/O.
#include <fmt/core.h>

#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>
#include <string>

#include "analysis_cli.hpp"
#include "cli_common.hpp"
#include "orient/io.hpp"
#include "orient/version.hpp"

namespace orient::cli {
void registerEval(CLI::App& app);
}  // namespace orient::cli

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

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help / --version exit 0; every command-line error is a usage error (exit 2).
    const int rc = app.exit(e);
    return rc == 0 ? 0 : orient::kExitUsage;
  } catch (const orient::Error& e) {
    std::cout.flush();
    fmt::print(stderr, "orient: error: {}\n", e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    std::cout.flush();
    fmt::print(stderr, "orient: error: {}\n", e.what());
    return orient::kExitFailure;
  }
  return 0;
}
