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

# CLI tests (label cli / tiny) run the real executable.
if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/cli)
  bpc_tests(cli)
endif()
