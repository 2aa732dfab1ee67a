# Examples of the public API (include/blendedpc/blendedpc.hpp). With the tests
# built, each runs on tiny generated weights (label example).
add_executable(edit_minimal edit_minimal.cpp)
target_link_libraries(edit_minimal PRIVATE bpc_api)

if(BLENDEDPC_BUILD_TESTS AND TARGET blendedpc AND TARGET make-tiny-weights AND NOT CMAKE_CROSSCOMPILING)
  # The example's output.ply equals the CLI's byte for byte (same input and options).
  add_test(NAME example.EditMinimalEqualsTheCli
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/api/edit_minimal_test.sh $<TARGET_FILE:edit_minimal>
                   $<TARGET_FILE:blendedpc> $<TARGET_FILE:make-tiny-weights> ${CMAKE_CURRENT_BINARY_DIR}/example-scratch)
  set_tests_properties(example.EditMinimalEqualsTheCli PROPERTIES LABELS "example;tiny" TIMEOUT 300)
endif()

# The PCL interop example (BLENDEDPC_WITH_PCL=ON with PCL found).
if(PCL_FOUND)
  add_executable(pcl_edit pcl_edit.cpp)
  target_include_directories(pcl_edit SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(pcl_edit PRIVATE ${PCL_DEFINITIONS})
  target_link_libraries(pcl_edit PRIVATE bpc_api ${PCL_LIBRARIES})
  if(BLENDEDPC_BUILD_TESTS AND TARGET blendedpc AND TARGET make-tiny-weights AND NOT CMAKE_CROSSCOMPILING)
    add_test(NAME example.PclEditEqualsTheCli
             COMMAND bash ${PROJECT_SOURCE_DIR}/tests/api/pcl_edit_test.sh $<TARGET_FILE:pcl_edit>
                     $<TARGET_FILE:blendedpc> $<TARGET_FILE:make-tiny-weights> ${CMAKE_CURRENT_BINARY_DIR}/pcl-scratch)
    set_tests_properties(example.PclEditEqualsTheCli PROPERTIES LABELS "pcl;example;tiny" TIMEOUT 300)
  endif()
endif()
