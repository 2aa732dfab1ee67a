# The Python module `blendedpc` (pybind11, Debian's pybind11-dev) over the public
# C++ API. Built into <build>/python (PYTHONPATH=<build>/python), installed to
# the interpreter's site-packages path under the prefix
# (<prefix>/lib/python3.X/site-packages).
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(bpc_python MODULE NO_EXTRAS module.cpp)
target_link_libraries(bpc_python PRIVATE bpc_api)
set_target_properties(bpc_python PROPERTIES OUTPUT_NAME blendedpc
                      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

execute_process(COMMAND ${Python_EXECUTABLE} -c
                "import sysconfig; print(sysconfig.get_path('platlib', 'posix_prefix', vars={'platbase': '.', 'base': '.'}))"
                OUTPUT_VARIABLE bpc_site OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE bpc_site_rc)
if(NOT bpc_site_rc EQUAL 0 OR bpc_site STREQUAL "")
  set(bpc_site "${CMAKE_INSTALL_LIBDIR}/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/site-packages")
endif()
string(REGEX REPLACE "^\\./" "" bpc_site "${bpc_site}")
set(BLENDEDPC_PYTHON_INSTALL_DIR "${bpc_site}" CACHE STRING "Where cmake --install puts the Python module (under the prefix)")
if(BLENDEDPC_INSTALL)
  install(TARGETS bpc_python LIBRARY DESTINATION ${BLENDEDPC_PYTHON_INSTALL_DIR} COMPONENT python)
endif()

# tests/python (label python): Debian's python3 and pytest, on tiny weights.
if(BLENDEDPC_BUILD_TESTS AND TARGET blendedpc AND TARGET make-tiny-weights AND NOT CMAKE_CROSSCOMPILING)
  execute_process(COMMAND ${Python_EXECUTABLE} -c "import pytest, numpy" RESULT_VARIABLE bpc_pytest_rc
                  OUTPUT_QUIET ERROR_QUIET)
  if(bpc_pytest_rc EQUAL 0)
    add_test(NAME python.Module
             COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${PROJECT_BINARY_DIR}/python
                     BLENDEDPC_TEST_BIN=$<TARGET_FILE:blendedpc> BLENDEDPC_TINY_TOOL=$<TARGET_FILE:make-tiny-weights>
                     BLENDEDPC_TEST_SCRATCH=${CMAKE_CURRENT_BINARY_DIR}/test-scratch
                     ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider -p no:hypothesispytest ${PROJECT_SOURCE_DIR}/tests/python)
    set_tests_properties(python.Module PROPERTIES LABELS "python;tiny" TIMEOUT 600)
    if(BLENDEDPC_INSTALL)
      # cmake --install (component python) into a temporary prefix; the module imports from there.
      set(bpc_prefix ${CMAKE_CURRENT_BINARY_DIR}/install-test)
      add_test(NAME python.InstalledModuleImports
               COMMAND sh -c "rm -rf \"$1\" && \"$0\" --install \"$2\" --prefix \"$1\" --component python >/dev/null && cd / && PYTHONPATH=\"$1/$3\" \"$4\" -c 'import blendedpc, sys; assert blendedpc.__file__.startswith(sys.argv[1]), blendedpc.__file__; print(blendedpc.__version__, blendedpc.__file__)' \"$1\""
                       ${CMAKE_COMMAND} ${bpc_prefix} ${PROJECT_BINARY_DIR} ${BLENDEDPC_PYTHON_INSTALL_DIR} ${Python_EXECUTABLE})
      set_tests_properties(python.InstalledModuleImports PROPERTIES LABELS "python;install")
    endif()
  else()
    add_test(NAME python.Module COMMAND sh -c "echo 'skipped: ${Python_EXECUTABLE} lacks pytest or numpy (apt-get install python3-pytest python3-numpy)'; exit 77")
    set_tests_properties(python.Module PROPERTIES LABELS "python" SKIP_RETURN_CODE 77)
  endif()
endif()
