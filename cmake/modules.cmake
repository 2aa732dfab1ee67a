# bpc_module(<name> [INTERNAL] DEPS <targets...>)
# Builds src/<name>/*.cpp into the static library bpc_<name>, exported as
# blendedpc::<name> (an alias of that name exists in the build tree too), linking
# DEPS publicly. Every module is installed and exported by bpc_install_modules(),
# except an INTERNAL one (built for the tests and tools of this tree only).
function(bpc_module name)
  cmake_parse_arguments(M "INTERNAL" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/${name}/*.cpp)
  add_library(bpc_${name} STATIC ${srcs})
  target_include_directories(bpc_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(bpc_${name} PUBLIC ${M_DEPS})
  set_target_properties(bpc_${name} PROPERTIES EXPORT_NAME ${name})
  add_library(blendedpc::${name} ALIAS bpc_${name})
  if(NOT M_INTERNAL)
    set_property(GLOBAL APPEND PROPERTY BPC_MODULES bpc_${name})
  endif()
endfunction()

# bpc_tests(<module>)
# tests/<module>/*_test.cpp          -> test_<module>        (label unit)
# tests/<module>/*_oracle_test.cpp   -> test_<module>_oracle (label oracle)
# Test executables link bpc_<module> and bpc_testing (tests/testing/).
function(bpc_tests name)
  file(GLOB all CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/${name}/*_test.cpp)
  set(oracle "")
  set(unit "")
  foreach(f IN LISTS all)
    if(f MATCHES "_oracle_test\\.cpp$")
      list(APPEND oracle ${f})
    else()
      list(APPEND unit ${f})
    endif()
  endforeach()
  foreach(kind unit oracle)
    if(${kind})
      if(kind STREQUAL "unit")
        set(exe test_${name})
      else()
        set(exe test_${name}_oracle)
      endif()
      add_executable(${exe} ${${kind}})
      if(NOT name STREQUAL "cli")
        target_link_libraries(${exe} PRIVATE bpc_${name})
      endif()
      target_link_libraries(${exe} PRIVATE bpc_testing GTest::gtest GTest::gtest_main)
      # tests/cli runs the real executable: build it first.
      if(name STREQUAL "cli")
        add_dependencies(${exe} blendedpc make-tiny-weights)
        target_link_libraries(${exe} PRIVATE bpc_io bpc_render bpc_nn bpc_core)  # to read what the CLI wrote; nn: its precision rule
        target_compile_definitions(${exe} PRIVATE BLENDEDPC_TEST_BINARY_DIR="${PROJECT_BINARY_DIR}")
      endif()
      set(labels "${kind}\\;${name}")
      if(name STREQUAL "cli")
        set(labels "tiny\\;cli")  # the real CLI on tiny generated weights
      endif()
      gtest_discover_tests(${exe}
        PROPERTIES LABELS "${labels}"
        ${BPC_GTEST_DISCOVERY})  # tests/CMakeLists.txt: when the tests are listed
    endif()
  endforeach()
endfunction()
