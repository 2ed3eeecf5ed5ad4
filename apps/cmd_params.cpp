// orient params — print the filter parameters (defaults, or after --params / --set) as JSON.
#include <fmt/core.h>

#include <memory>

#include "cli_common.hpp"
#include "orient/params_io.hpp"

namespace orient::cli {

namespace {

struct ParamsOptions {
  FilterOptions filter;
  bool plain = false;
};

void paramsCommand(const ParamsOptions& o) {
  const FilterConfig c = resolveFilter(o.filter);
  std::string js;
  switch (c.kind) {
    case FilterKind::Ekf21:
      js = o.plain ? paramsToJson(c.ekf21, c.paper21) : paramsToAnnotatedJson(c.ekf21, c.paper21);
      break;
    case FilterKind::Madgwick:
      js = o.plain ? paramsToJson(c.madgwick) : paramsToAnnotatedJson(c.madgwick);
      break;
    case FilterKind::Mahony:
      js = o.plain ? paramsToJson(c.mahony) : paramsToAnnotatedJson(c.mahony);
      break;
  }
  fmt::print("{}", js);
  std::fflush(stdout);
}

}  // namespace

void registerParams(CLI::App& app) {
  auto o = std::make_shared<ParamsOptions>();
  CLI::App* sub =
      app.add_subcommand("params",
                         "Print the filter parameters as JSON: {\"name\": {\"value\", \"unit\", "
                         "\"description\", \"min\", \"max\"}}, "
                         "or with --plain the {\"name\": value} form that `orient run --params` reads");
  sub->add_option("--filter", o->filter.filter, "Filter: ekf21, madgwick or mahony")
      ->default_str("ekf21")
      ->check(CLI::IsMember({"ekf21", "madgwick", "mahony"}, CLI::ignore_case));
  addPresetOption(*sub, o->filter);
  sub->add_option("--params", o->filter.params_file,
                  "Start from this parameter file instead of the defaults");
  sub->add_option("--set", o->filter.sets, "Set a parameter, name=value (repeatable)")
      ->allow_extra_args(false);
  sub->add_flag("--plain", o->plain, "Plain {\"name\": value} JSON (NaN as null), readable by --params");
  sub->callback([o] { paramsCommand(*o); });
}

}  // namespace orient::cli
