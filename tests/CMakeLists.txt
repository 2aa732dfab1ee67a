include(GoogleTest)

# Shared test helpers: fixture/realdata locations, tolerances, temp dirs.
add_library(bpc_testing STATIC testing/testing.cpp)
target_include_directories(bpc_testing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(bpc_testing PUBLIC bpc_weights GTest::gtest)
target_compile_definitions(bpc_testing PRIVATE
  BLENDEDPC_DEFAULT_FIXTURES="${PROJECT_SOURCE_DIR}/../shared/fixtures"
  BLENDEDPC_DEFAULT_REALDATA="${PROJECT_SOURCE_DIR}/../shared/realdata"
  BLENDEDPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BLENDEDPC_BINARY_DIR="${PROJECT_BINARY_DIR}")

# One test folder per module; each gets test_<module> and test_<module>_oracle.
foreach(m core weights geometry io nn text model diffusion render segment edit metrics eval)
  if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${m})
    bpc_tests(${m})
  endif()
endforeach()

# CLI tests (label cli / tiny) run the real executable.
if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/cli)
  bpc_tests(cli)
endif()

# Converter round trips (label convert): Python tests driving scripts/convert.py and tools/bpc-forward.
if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/convert)
  add_subdirectory(convert)
endif()

# The demo-model trainer's export against the engine (label convert).
if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/train)
  add_subdirectory(train)
endif()

# eval: its CLI tests (tests/eval/eval_cli_test.cpp) run the real executable on
# tiny weights; the Slurm test (label slurm) drives scripts/slurm/ on a
# single-node localhost cluster and skips (exit 77) where Slurm cannot run.
if(TARGET test_eval)
  add_dependencies(test_eval blendedpc make-tiny-weights)
endif()
if(EXISTS ${PROJECT_SOURCE_DIR}/scripts/slurm/test-local-slurm.sh AND TARGET blendedpc AND TARGET make-tiny-weights)
  add_test(NAME slurm.EvalArrayMergeEqualsUnshardedReport
           COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/slurm/test-local-slurm.sh
                   $<TARGET_FILE:blendedpc> $<TARGET_FILE:make-tiny-weights>)
  set_tests_properties(slurm.EvalArrayMergeEqualsUnshardedReport PROPERTIES
                       LABELS "slurm" SKIP_RETURN_CODE 77 TIMEOUT 1200 RUN_SERIAL ON)
endif()
