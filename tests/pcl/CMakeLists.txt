# Test files compile one at a time: their local helpers share names across files.
set(CMAKE_UNITY_BUILD OFF)

# PCL as an oracle for our PCD/PLY readers and writer, and pcl.hpp's conversions
# (label pcl). Only this test and examples/pcl_edit compile against PCL.
add_executable(test_pcl pcl_io_test.cpp)
target_include_directories(test_pcl SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(test_pcl PRIVATE ${PCL_DEFINITIONS}
                           BLENDEDPC_PCL_TEST_SCRATCH="${CMAKE_CURRENT_BINARY_DIR}/test-scratch")
target_link_libraries(test_pcl PRIVATE bpc_api ${PCL_LIBRARIES} GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_pcl PROPERTIES LABELS "pcl" ${BPC_GTEST_DISCOVERY})
