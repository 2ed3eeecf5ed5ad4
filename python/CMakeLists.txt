# The Python package `orient` (pybind11 extension orient._orient + pure-Python modules).
#
# Build tree: everything is laid out in ${PROJECT_BINARY_DIR}/python/orient/, so that
#   PYTHONPATH=build/python /usr/bin/python3 -c 'import orient'
# works right after `cmake --build build`.
# Install:  cmake --install build --component python
#   (the python component is excluded from a plain `cmake --install build`) copies the package (with a private copy of liborient) to ORIENT_PYTHON_INSTALL_DIR, by default the
#   interpreter's platlib (/usr/local/lib/python3.11/dist-packages on Debian 12).

# Debian's numpy lives with /usr/bin/python3; prefer it unless the user chose another interpreter.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter for the orient module")
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
find_package(pybind11 CONFIG REQUIRED)

set(ORIENT_PY_OUT ${PROJECT_BINARY_DIR}/python/orient)

# NO_EXTRAS: no LTO / strip (the extension is thin glue; LTO only slows the link on the 2-core machine).
pybind11_add_module(orient_python MODULE NO_EXTRAS src/module.cpp)
target_link_libraries(orient_python PRIVATE orient::orient orient_warnings)
set_target_properties(orient_python PROPERTIES OUTPUT_NAME _orient LIBRARY_OUTPUT_DIRECTORY ${ORIENT_PY_OUT}
                                               INSTALL_RPATH "$ORIGIN")

# Pure-Python files and stubs, copied at build time (re-copied when they change).
set(ORIENT_PY_FILES orient/__init__.py orient/plot.py orient/report.py orient/scale.py orient/viewer.js orient/__init__.pyi orient/_orient.pyi orient/plot.pyi
                    orient/py.typed)
set(ORIENT_PY_COPIED)
foreach(f IN LISTS ORIENT_PY_FILES)
  add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/python/${f}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/${f}
                             ${PROJECT_BINARY_DIR}/python/${f}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${f} COMMENT "Copying python/${f}" VERBATIM)
  list(APPEND ORIENT_PY_COPIED ${PROJECT_BINARY_DIR}/python/${f})
endforeach()
add_custom_target(orient_python_files ALL DEPENDS ${ORIENT_PY_COPIED})
add_dependencies(orient_python orient_python_files)

# ---- install (component "python") ------------------------------------------------------------------
execute_process(COMMAND ${Python3_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib'))"
                OUTPUT_VARIABLE ORIENT_PY_PLATLIB OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT ORIENT_PY_PLATLIB)
  set(ORIENT_PY_PLATLIB ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages)
endif()
set(ORIENT_PYTHON_INSTALL_DIR ${ORIENT_PY_PLATLIB}
    CACHE PATH "Directory that receives the orient/ package on install (relative = under the prefix)")
install(TARGETS orient_python LIBRARY DESTINATION ${ORIENT_PYTHON_INSTALL_DIR}/orient COMPONENT python EXCLUDE_FROM_ALL)
# A private copy of the shared library next to the extension (found through RPATH $ORIGIN), so that
# the package works wherever it is installed, independent of the C++ install prefix.
install(TARGETS orient LIBRARY DESTINATION ${ORIENT_PYTHON_INSTALL_DIR}/orient COMPONENT python NAMELINK_SKIP EXCLUDE_FROM_ALL)
foreach(f IN LISTS ORIENT_PY_FILES)
  install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/${f} DESTINATION ${ORIENT_PYTHON_INSTALL_DIR}/orient
          COMPONENT python EXCLUDE_FROM_ALL)
endforeach()

# ---- tests: pytest through CTest ------------------------------------------------------------------
if(ORIENT_BUILD_TESTS)
  set(ORIENT_PYTEST_ENV "PYTHONPATH=${PROJECT_BINARY_DIR}/python" "MPLBACKEND=Agg"
                        "ORIENT_SHARED_DIR=${PROJECT_SOURCE_DIR}/../shared")
  if(TARGET orient_cli)
    list(APPEND ORIENT_PYTEST_ENV "ORIENT_CLI=$<TARGET_FILE:orient_cli>")
  endif()
  add_test(NAME python_pytest
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests
           WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties(python_pytest PROPERTIES ENVIRONMENT "${ORIENT_PYTEST_ENV}" TIMEOUT 300)
endif()
