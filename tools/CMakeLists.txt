add_subdirectory(blendedpc)
if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/make-tiny-weights)
  add_subdirectory(make-tiny-weights)
endif()
