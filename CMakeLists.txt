cmake_minimum_required(VERSION 3.21)  # PROJECT_IS_TOP_LEVEL
project(blendedpc VERSION 0.1.0 LANGUAGES C CXX)
include(GNUInstallDirs)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The CLI and the tests are built for a top-level build only, unless asked for
# (add_subdirectory / FetchContent consumers get the libraries alone).
option(BLENDEDPC_BUILD_TOOLS "Build the blendedpc CLI and its helper tools" ${PROJECT_IS_TOP_LEVEL})
option(BLENDEDPC_BUILD_TESTS "Build the GoogleTest suites (needs the tools)" ${PROJECT_IS_TOP_LEVEL})
option(BLENDEDPC_BUILD_EXAMPLES "Build examples/ (the C++ API's, run as tests on tiny weights)" ${PROJECT_IS_TOP_LEVEL})
option(BLENDEDPC_INSTALL "Install rules for the CLI, models, libraries and CMake package" ${PROJECT_IS_TOP_LEVEL})
# OFF (the default): the distribution baseline (x86-64 / armv8-a, no -m flags
# above it); the vector kernels are chosen at run time (nn/kernel_path.hpp).
# ON: also tune everything else for the building CPU (-march=native).
option(BLENDEDPC_NATIVE "Tune for this CPU (-march=native); the binary may not run on another" OFF)
option(BLENDEDPC_SANITIZE_ADDRESS "Build with AddressSanitizer" OFF)
option(BLENDEDPC_SANITIZE_UNDEFINED "Build with UndefinedBehaviorSanitizer" OFF)
option(BLENDEDPC_FUZZ "Build only the libFuzzer harnesses of tests/fuzz (clang; see scripts/fuzz.sh)" OFF)
# Unity builds: each target's sources compile as a few merged translation units,
# which halves the compile time of the libraries (4.0 -> 2.2 CPU-minutes for
# core..render, segment, model with g++ 12 -O3). Files with their own compile
# options (below) and the vector kernels, whose helpers carry target attributes,
# compile alone.
option(BLENDEDPC_UNITY_BUILD "Merge each target's sources into a few translation units" ${PROJECT_IS_TOP_LEVEL})
if(BLENDEDPC_UNITY_BUILD AND NOT DEFINED CMAKE_UNITY_BUILD)
  set(CMAKE_UNITY_BUILD ON)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# Warnings and -march are this project's own: a consumer's flags are its business.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports Eigen's AVX-512 packet math as maybe-uninitialized wherever it is inlined
  # (GCC bug 105593, a false positive: hundreds of warnings from a dozen translation units).
  add_compile_options(-Wno-maybe-uninitialized)
  # False positives of GCC 12 as well: -Wrestrict on `"literal" + std::string` (GCC bug 105329),
  # and -Wsubobject-linkage in unity builds, where a class of one .cpp holds a type from that
  # file's anonymous namespace (merged, the namespace is no longer the file's own).
  add_compile_options(-Wno-restrict $<$<COMPILE_LANGUAGE:CXX>:-Wno-subobject-linkage>)
endif()
if(BLENDEDPC_NATIVE)
  # Eigen's AVX-512 path measured slower than its 256-bit path on Zen 4
  # (measured with blendedpc bench), so prefer 256-bit vectors.
  add_compile_options(-march=native -mprefer-vector-width=256)
endif()
if(BLENDEDPC_SANITIZE_ADDRESS)
  add_compile_options(-fsanitize=address -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address)
endif()
if(BLENDEDPC_SANITIZE_UNDEFINED)
  add_compile_options(-fsanitize=undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)  # sha256 of model files (core/fileutil.cpp)
if(BLENDEDPC_FUZZ)
  # A separate tree of fuzz binaries over the parsers' sources (tests/fuzz/CMakeLists.txt).
  add_subdirectory(tests/fuzz)
  return()
endif()
find_package(PNG REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
# Our own fixed work decomposition is what runs in parallel (core/threads.hpp);
# Eigen must not split its products by thread count.
add_compile_definitions(EIGEN_DONT_PARALLELIZE)
find_package(PkgConfig REQUIRED)
pkg_check_modules(OPENBLAS REQUIRED IMPORTED_TARGET openblas)

include(cmake/modules.cmake)
include(cmake/embed.cmake)

# Library modules, in dependency order: bpc_module(name DEPS ...).
# Each module is src/<name>/*.cpp with headers in include/blendedpc/<name>/;
# DEPS are exactly the modules and libraries its sources and headers include.
bpc_module(core    DEPS nlohmann_json::nlohmann_json Threads::Threads OpenMP::OpenMP_CXX PkgConfig::OPENBLAS OpenSSL::Crypto)
bpc_module(weights DEPS bpc_core nlohmann_json::nlohmann_json)
bpc_module(geometry DEPS bpc_core Eigen3::Eigen)
# Marching cubes and the SDF grid coordinates reproduce skimage's / torch's
# float arithmetic bit for bit; a fused multiply-add changes ambiguity tests
# on ties (seen on quantised fields), so no contraction there.
set_source_files_properties(src/geometry/marching_cubes.cpp src/model/sdf_mesh.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
set_source_files_properties(src/nn/gemm_avx2.cpp src/nn/gemm_avx512.cpp src/nn/gemm_bf16.cpp src/nn/attention.cpp
                            PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
bpc_module(io      DEPS bpc_core bpc_geometry Eigen3::Eigen ZLIB::ZLIB)
bpc_module(nn      DEPS bpc_core bpc_weights Eigen3::Eigen OpenMP::OpenMP_CXX PkgConfig::OPENBLAS)
bpc_module(text    DEPS bpc_core ZLIB::ZLIB)
bpc_module(model   DEPS bpc_core bpc_weights bpc_nn bpc_geometry Eigen3::Eigen)
bpc_module(diffusion DEPS bpc_core bpc_weights nlohmann_json::nlohmann_json)
bpc_module(render  DEPS bpc_core bpc_geometry bpc_io Eigen3::Eigen nlohmann_json::nlohmann_json PNG::PNG ZLIB::ZLIB)
bpc_embed(bpc_render src/render/viewer.html viewer_template)  # render/viewer.hpp's page
bpc_module(segment DEPS bpc_core bpc_geometry bpc_model)
# Tiny/random weight generators: linked by the tests, bench and make-tiny-weights only.
bpc_module(synth INTERNAL DEPS bpc_core bpc_weights bpc_model bpc_segment bpc_text)
bpc_module(metrics DEPS bpc_core bpc_geometry bpc_io bpc_model bpc_render bpc_segment bpc_text Eigen3::Eigen)
bpc_module(edit    DEPS bpc_core bpc_weights bpc_nn bpc_geometry bpc_io bpc_text bpc_model bpc_diffusion
                        bpc_render bpc_segment nlohmann_json::nlohmann_json)
bpc_module(eval    DEPS bpc_core bpc_geometry bpc_io bpc_model bpc_render bpc_segment bpc_metrics bpc_edit
                        Eigen3::Eigen nlohmann_json::nlohmann_json)
# The public API (include/blendedpc/blendedpc.hpp), thin wrappers over edit and metrics.
bpc_module(api     DEPS bpc_core bpc_geometry bpc_io bpc_nn bpc_model bpc_diffusion bpc_segment bpc_metrics bpc_edit
                        nlohmann_json::nlohmann_json)
target_compile_definitions(bpc_api PRIVATE
  BLENDEDPC_API_VERSION="${PROJECT_VERSION}"
  BLENDEDPC_API_INSTALLED_MODELS="${CMAKE_INSTALL_FULL_DATADIR}/blendedpc/models"
  BLENDEDPC_API_SOURCE_MODELS="${PROJECT_SOURCE_DIR}/data/models")
# The web app (blendedpc serve) needs Debian's cpp-httplib (libcpp-httplib-dev);
# without it the rest builds and `serve` says what to install.
pkg_check_modules(HTTPLIB IMPORTED_TARGET cpp-httplib)
if(HTTPLIB_FOUND)
  bpc_module(serve DEPS bpc_core bpc_nn bpc_io bpc_render bpc_segment bpc_edit nlohmann_json::nlohmann_json
                       PkgConfig::HTTPLIB)
  bpc_embed(bpc_serve src/serve/app.html serve_app)  # the app page
else()
  message(STATUS "cpp-httplib not found (apt-get install libcpp-httplib-dev): blendedpc serve is not built")
endif()

if(BLENDEDPC_BUILD_TOOLS OR BLENDEDPC_BUILD_TESTS)
  add_subdirectory(tools)
endif()

if(BLENDEDPC_INSTALL)
  include(cmake/install.cmake)
  bpc_install_modules()
endif()

if(BLENDEDPC_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

# PCL interop (include/blendedpc/pcl.hpp is header-only): examples/pcl_edit and
# the PCL oracle tests of our IO (label pcl). PCL costs ~1 GB of packages, so off by default.
option(BLENDEDPC_WITH_PCL "Build the PCL example and tests (libpcl-dev: scripts/setup.sh --with-pcl)" OFF)
if(BLENDEDPC_WITH_PCL)
  find_package(PCL 1.10 QUIET COMPONENTS common io)
  if(NOT PCL_FOUND)
    message(STATUS "PCL not found (scripts/setup.sh --with-pcl installs libpcl-dev): no PCL example or tests")
  endif()
endif()
if(BLENDEDPC_BUILD_TESTS)
  if(PCL_FOUND)
    add_subdirectory(tests/pcl)
  else()
    add_test(NAME pcl.NotBuilt COMMAND sh -c "echo 'skipped: PCL interop not built (configure with -DBLENDEDPC_WITH_PCL=ON; needs libpcl-dev)'; exit 77")
    set_tests_properties(pcl.NotBuilt PROPERTIES LABELS "pcl" SKIP_RETURN_CODE 77)
  endif()
endif()

if(BLENDEDPC_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

# The Python module (python/, pybind11): ON in a top-level build where Debian's
# pybind11-dev is found, built for /usr/bin/python3 unless Python_EXECUTABLE says otherwise.
set(bpc_python_default OFF)
if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_CROSSCOMPILING)
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python COMPONENTS Interpreter Development.Module QUIET)
  if(Python_FOUND)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(pybind11_FOUND)
    set(bpc_python_default ON)
  else()
    message(STATUS "pybind11 not found (apt-get install pybind11-dev python3-pybind11): the Python module is not built")
  endif()
endif()
option(BLENDEDPC_PYTHON "Build the Python module blendedpc (pybind11)" ${bpc_python_default})
if(BLENDEDPC_PYTHON)
  add_subdirectory(python)
elseif(BLENDEDPC_BUILD_TESTS)
  add_test(NAME python.Module COMMAND sh -c "echo 'skipped: the Python module is not built (BLENDEDPC_PYTHON=OFF; needs pybind11-dev)'; exit 77")
  set_tests_properties(python.Module PROPERTIES LABELS "python" SKIP_RETURN_CODE 77)
endif()
