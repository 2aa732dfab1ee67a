add_subdirectory(blendedpc)
add_subdirectory(make-tiny-weights)
add_subdirectory(bpc-forward)

# Cross builds with an emulator (scripts/test-arm64.sh): the tests start these
# tools by path (tools/<name>/<name>); there the path is a script running the
# real executable, <name>-<arch>, under the emulator.
if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR)
  string(JOIN " " bpc_emulator ${CMAKE_CROSSCOMPILING_EMULATOR})
  foreach(tool blendedpc make-tiny-weights bpc-forward)
    if(TARGET ${tool})
      set_target_properties(${tool} PROPERTIES OUTPUT_NAME ${tool}-${CMAKE_SYSTEM_PROCESSOR})
      get_target_property(dir ${tool} BINARY_DIR)
      file(GENERATE OUTPUT ${dir}/${tool}
           CONTENT "#!/bin/sh\nexec ${bpc_emulator} \"$(dirname \"$0\")/${tool}-${CMAKE_SYSTEM_PROCESSOR}\" \"$@\"\n"
           FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
    endif()
  endforeach()
endif()
