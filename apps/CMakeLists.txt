# The orient command-line tool: one file per subcommand (cmd_*.cpp), shared options in cli_common.cpp.
add_executable(orient_cli
  orient_main.cpp
  cli_common.cpp
  cmd_run.cpp
  cmd_simulate.cpp
  cmd_params.cpp
  cmd_calibrate.cpp
  cmd_eval.cpp
  cmd_analyze.cpp
  cmd_report.cpp
  cmd_sensitivity.cpp
  # [apps: add new subcommand sources above this line]
)
set_target_properties(orient_cli PROPERTIES OUTPUT_NAME orient)
# the CLI shares the library's internal text helpers (src/text_detail.hpp)
target_include_directories(orient_cli PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(orient_cli PRIVATE orient::orient orient_warnings CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json)
install(TARGETS orient_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
