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
foreach(m core weights io nn text model diffusion render segment edit metrics eval)
  if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${m})
    bpc_tests(${m})
  endif()
endforeach()

# tests/io/compressed_real_test.cpp: LZF streams from liblzf itself (test only;
# the test skips without it).
find_package(liblzf CONFIG QUIET)
if(TARGET test_io AND TARGET liblzf::liblzf)
  target_link_libraries(test_io PRIVATE liblzf::liblzf)
  target_compile_definitions(test_io PRIVATE BLENDEDPC_HAVE_LIBLZF)
endif()

# Install into a temporary prefix; run the installed binary; build a consumer
# with find_package(blendedpc) and pkg-config (label install).
if(BLENDEDPC_INSTALL AND TARGET blendedpc AND TARGET make-tiny-weights AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME install.PrefixRunsAndBuildsAConsumer
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                   $<TARGET_FILE:make-tiny-weights> ${CMAKE_COMMAND})
  set_tests_properties(install.PrefixRunsAndBuildsAConsumer PROPERTIES LABELS "install" TIMEOUT 1800)
endif()

# BLENDEDPC_KERNEL: an unknown path, or one this CPU lacks, is refused at start-up (exit 2, a clear message).
if(TARGET blendedpc)
  add_test(NAME cli.KernelSwitchRejectsAnUnknownPath
           COMMAND ${CMAKE_COMMAND} -E env BLENDEDPC_KERNEL=sse1 ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:blendedpc>
                   info x.safetensors)
  set_tests_properties(cli.KernelSwitchRejectsAnUnknownPath PROPERTIES LABELS "tiny;cli" WILL_FAIL FALSE
                       PASS_REGULAR_EXPRESSION "blendedpc: error: BLENDEDPC_KERNEL: 'sse1' is not one of auto, portable, avx2, avx512")
endif()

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
