# Test files compile one at a time: their local helpers share names across files.
set(CMAKE_UNITY_BUILD OFF)

# Fuzz targets for every parser of untrusted bytes (fuzz_target.hpp).
#   In the fuzz build (top-level -DBLENDEDPC_FUZZ=ON, clang): one libFuzzer binary per
#   target, fuzz_<name>, over the parsers' sources compiled with
#   -fsanitize=fuzzer,address,undefined. scripts/fuzz.sh configures, builds and runs them.
#   In the normal build: test_fuzz_replay (labels unit, fuzz-replay) replays the corpus and
#   the regression inputs through the same targets, and the ctest label `fuzz` runs each
#   target for a few seconds through scripts/fuzz.sh (skipped where clang is absent).
set(BPC_FUZZ_TARGETS ply pcd lzf xyz npy npz obj point_values safetensors csv shapetalk tokenizer)
set(BPC_FUZZ_SOURCES fuzz_io.cpp fuzz_weights.cpp fuzz_text.cpp)

if(BLENDEDPC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "BLENDEDPC_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++-14)")
  endif()
  set(san -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  # Only the parsers and what they call: no network, BLAS or kernels in the fuzz tree.
  set(parser_srcs
    ${PROJECT_SOURCE_DIR}/src/core/fileutil.cpp ${PROJECT_SOURCE_DIR}/src/core/json.cpp
    ${PROJECT_SOURCE_DIR}/src/weights/safetensors.cpp
    ${PROJECT_SOURCE_DIR}/src/text/tokenizer.cpp ${PROJECT_SOURCE_DIR}/src/text/unicode_tables.cpp
    ${PROJECT_SOURCE_DIR}/src/segment/parts.cpp
    ${PROJECT_SOURCE_DIR}/src/eval/shapetalk.cpp)
  file(GLOB io_srcs ${PROJECT_SOURCE_DIR}/src/io/*.cpp)
  add_library(bpc_fuzz_parsers STATIC ${parser_srcs} ${io_srcs})
  target_include_directories(bpc_fuzz_parsers PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(bpc_fuzz_parsers PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen ZLIB::ZLIB OpenSSL::Crypto)
  target_compile_options(bpc_fuzz_parsers PRIVATE ${san} -fsanitize=fuzzer-no-link)
  # io's readers compile as one unity source, as in the normal build (the others alone):
  # the clang build is part of `ctest -L fuzz`.
  set_target_properties(bpc_fuzz_parsers PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
  set_source_files_properties(${io_srcs} PROPERTIES UNITY_GROUP io)
  # The targets compiled once; each binary adds the entry point that picks its target.
  add_library(bpc_fuzz_targets OBJECT ${BPC_FUZZ_SOURCES} registry.cpp)
  target_link_libraries(bpc_fuzz_targets PRIVATE bpc_fuzz_parsers)
  target_compile_options(bpc_fuzz_targets PRIVATE ${san} -fsanitize=fuzzer-no-link)
  foreach(t IN LISTS BPC_FUZZ_TARGETS)
    add_executable(fuzz_${t} fuzz_main.cpp $<TARGET_OBJECTS:bpc_fuzz_targets>)
    target_compile_definitions(fuzz_${t} PRIVATE BPC_FUZZ_NAME="${t}")
    target_compile_options(fuzz_${t} PRIVATE ${san} -fsanitize=fuzzer)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(fuzz_${t} PRIVATE bpc_fuzz_parsers)
  endforeach()
  return()
endif()

string(REPLACE ";" "," bpc_fuzz_target_list "${BPC_FUZZ_TARGETS}")
add_executable(test_fuzz_replay replay_test.cpp registry.cpp ${BPC_FUZZ_SOURCES})
target_link_libraries(test_fuzz_replay PRIVATE bpc_io bpc_weights bpc_text bpc_segment bpc_eval bpc_testing
                      GTest::gtest GTest::gtest_main)
target_compile_definitions(test_fuzz_replay PRIVATE BPC_FUZZ_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                           BPC_FUZZ_TARGET_LIST="${bpc_fuzz_target_list}")
gtest_discover_tests(test_fuzz_replay PROPERTIES LABELS "unit\;fuzz-replay" ${BPC_GTEST_DISCOVERY})

# Label fuzz: a short libFuzzer run of each target over its corpus (scripts/fuzz.sh builds
# the clang tree in <build>/fuzz first; exit 77 = skipped, clang or libFuzzer absent).
add_test(NAME fuzz.build COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh --build-only)
# COST: the clang build (about 120 s here) starts first, not behind every other test.
set_tests_properties(fuzz.build PROPERTIES LABELS "fuzz" SKIP_RETURN_CODE 77 TIMEOUT 3600 COST 120
                     FIXTURES_SETUP bpc_fuzz_build ENVIRONMENT "FUZZ_BUILD_DIR=${PROJECT_BINARY_DIR}/fuzz")
foreach(t IN LISTS BPC_FUZZ_TARGETS)
  add_test(NAME fuzz.${t} COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/fuzz.sh --no-build --seconds 5 ${t})
  set_tests_properties(fuzz.${t} PROPERTIES LABELS "fuzz" SKIP_RETURN_CODE 77 TIMEOUT 300
                       FIXTURES_REQUIRED bpc_fuzz_build ENVIRONMENT "FUZZ_BUILD_DIR=${PROJECT_BINARY_DIR}/fuzz")
endforeach()
