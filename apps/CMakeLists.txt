add_executable(orient_cli orient_main.cpp)
set_target_properties(orient_cli PROPERTIES OUTPUT_NAME orient)
target_link_libraries(orient_cli PRIVATE orient::orient orient_warnings CLI11::CLI11 fmt::fmt)
install(TARGETS orient_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
