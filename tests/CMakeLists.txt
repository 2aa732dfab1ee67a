include(GoogleTest)

# How gtest_discover_tests lists a test executable's tests: after the build, or in a cross
# build when ctest runs, under the emulator (slow there: a listing that times out at build
# time deletes the binary).
if(CMAKE_CROSSCOMPILING)
  set(BPC_GTEST_DISCOVERY DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 600)
else()
  set(BPC_GTEST_DISCOVERY DISCOVERY_TIMEOUT 60)
endif()

# Test code compiles at -O1: the work it checks runs in the libraries (-O3), and -O1 takes
# about a third off each test file's compile (g++ 12, io/formats_test.cpp: 8.3 -> 5.4 CPU-s).
add_compile_options($<$<CONFIG:Release>:-O1>)

# Test executables are unity builds like the libraries (BLENDEDPC_UNITY_BUILD): the files of
# one folder share a translation unit, so a helper that two of them need lives in a header
# (testing/, <module>/*_util.hpp), and file-local names must differ between files.

# Shared test helpers: fixture/realdata locations, tolerances, temp dirs.
add_library(bpc_testing STATIC testing/testing.cpp)
target_include_directories(bpc_testing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(bpc_testing PUBLIC bpc_weights bpc_synth GTest::gtest)  # synth: tiny/random models
target_compile_definitions(bpc_testing PRIVATE
  BLENDEDPC_DEFAULT_FIXTURES="${PROJECT_SOURCE_DIR}/../shared/fixtures"
  BLENDEDPC_DEFAULT_REALDATA="${PROJECT_SOURCE_DIR}/../shared/realdata"
  BLENDEDPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BLENDEDPC_BINARY_DIR="${PROJECT_BINARY_DIR}")

# One test folder per module; each gets test_<module> and test_<module>_oracle.
foreach(m core weights geometry io nn text model diffusion render segment edit metrics eval)
  bpc_tests(${m})
endforeach()
# Tests that read clouds, CSVs or fixtures through io beside the module under test.
target_link_libraries(test_segment PRIVATE bpc_io)
target_link_libraries(test_geometry_oracle PRIVATE bpc_io)

# tests/io/compressed_real_test.cpp: LZF streams from liblzf itself (test only;
# the test skips without it).
find_package(liblzf CONFIG QUIET)
if(TARGET test_io AND TARGET liblzf::liblzf)
  target_link_libraries(test_io PRIVATE liblzf::liblzf)
  target_compile_definitions(test_io PRIVATE BLENDEDPC_HAVE_LIBLZF)
endif()

# Install into a temporary prefix; run the installed binary; build a consumer
# with find_package(blendedpc) and pkg-config (label install).
if(BLENDEDPC_INSTALL AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME install.PrefixRunsAndBuildsAConsumer
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                   $<TARGET_FILE:make-tiny-weights> ${CMAKE_COMMAND})
  set_tests_properties(install.PrefixRunsAndBuildsAConsumer PROPERTIES LABELS "install" TIMEOUT 1800)
endif()

# BLENDEDPC_KERNEL: an unknown path, or one this CPU lacks, is refused at start-up (exit 2, a clear message).
add_test(NAME cli.KernelSwitchRejectsAnUnknownPath
         COMMAND ${CMAKE_COMMAND} -E env BLENDEDPC_KERNEL=sse1 ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:blendedpc>
                 info x.safetensors)
set_tests_properties(cli.KernelSwitchRejectsAnUnknownPath PROPERTIES LABELS "tiny;cli" WILL_FAIL FALSE
                     PASS_REGULAR_EXPRESSION "blendedpc: error: BLENDEDPC_KERNEL: 'sse1' is not one of auto, portable, avx2, avx512")

# CLI tests (label cli / tiny) run the real executable.
bpc_tests(cli)
# The bad-input catalogue is an executable of its own, so that the sanitizer tree
# (scripts/test.sh) builds it and the CLI without the other CLI suites.
add_executable(test_cli_catalogue cli/bad_input_catalogue.cpp)
target_link_libraries(test_cli_catalogue PRIVATE bpc_weights bpc_core bpc_testing ZLIB::ZLIB GTest::gtest GTest::gtest_main)
add_dependencies(test_cli_catalogue blendedpc make-tiny-weights)
target_compile_definitions(test_cli_catalogue PRIVATE BLENDEDPC_TEST_BINARY_DIR="${PROJECT_BINARY_DIR}")
gtest_discover_tests(test_cli_catalogue PROPERTIES LABELS "tiny\\;cli" ${BPC_GTEST_DISCOVERY})

# Fuzz targets replayed over their corpus and regression inputs (label fuzz-replay), and
# short libFuzzer runs (label fuzz).
add_subdirectory(fuzz)

# Headless-Chromium tests of the viewer page and the web app (label browser).
add_subdirectory(browser)

# Converter round trips (label convert): Python tests driving scripts/convert.py and tools/bpc-forward.
add_subdirectory(convert)

# The demo-model trainer's export against the engine (label convert).
add_subdirectory(train)

# eval: its CLI tests (tests/eval/eval_cli_test.cpp) run the real executable on
# tiny weights; the Slurm test (label slurm) drives scripts/slurm/ on a
# single-node localhost cluster and skips (exit 77) where Slurm cannot run.
add_dependencies(test_eval blendedpc make-tiny-weights)
add_test(NAME slurm.EvalArrayMergeEqualsUnshardedReport
         COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/slurm/test-local-slurm.sh
                 $<TARGET_FILE:blendedpc> $<TARGET_FILE:make-tiny-weights>)
set_tests_properties(slurm.EvalArrayMergeEqualsUnshardedReport PROPERTIES
                     LABELS "slurm" SKIP_RETURN_CODE 77 TIMEOUT 1200 RUN_SERIAL ON)

# Documentation checks (label docs, tests/docs/check_docs.py, Python standard library
# only): links and image paths of every tracked *.md, README / docs/cli.md against
# `blendedpc <sub> --help`, no history of the work in documents, comments or file
# names, no unreferenced image under docs/.
find_program(BPC_DOCS_PYTHON NAMES python3 HINTS /usr/bin)
if(BPC_DOCS_PYTHON)
  foreach(check links cli history images)
    add_test(NAME docs.${check}
             COMMAND ${BPC_DOCS_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_docs.py
                     --source ${PROJECT_SOURCE_DIR} --blendedpc $<TARGET_FILE:blendedpc> --check ${check})
    set_tests_properties(docs.${check} PROPERTIES LABELS "docs" SKIP_RETURN_CODE 77)
  endforeach()
endif()

# bench --reference reads its file before any work: a missing or malformed file is bad input (exit 2).
add_test(NAME cli.BenchReferenceBadFileIsBadInput
         COMMAND sh -c "printf '[1, 2]' > \"$1/bad-reference.json\"; \"$0\" bench --reference \"$1/no-such-reference.json\" 2>\"$1/e1\"; a=$?; \"$0\" bench --reference \"$1/bad-reference.json\" 2>\"$1/e2\"; b=$?; cat \"$1/e1\" \"$1/e2\"; test $a -eq 2 && test $b -eq 2 && grep -q 'no-such-reference.json: cannot open' \"$1/e1\" && grep -q 'bad-reference.json: expected a JSON object' \"$1/e2\""
                 $<TARGET_FILE:blendedpc> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(cli.BenchReferenceBadFileIsBadInput PROPERTIES LABELS "cli;docs")
