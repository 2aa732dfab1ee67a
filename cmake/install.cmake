# Installs the library modules (headers, static libraries), the CMake package
# (blendedpcConfig.cmake, its version file, targets blendedpc::<module> and
# blendedpc::blendedpc, all modules), and blendedpc.pc.
include(CMakePackageConfigHelpers)

function(bpc_install_modules)
  get_property(modules GLOBAL PROPERTY BPC_MODULES)
  # blendedpc::blendedpc: every module (link this one to use the library).
  add_library(bpc_all INTERFACE)
  target_link_libraries(bpc_all INTERFACE ${modules})
  set_target_properties(bpc_all PROPERTIES EXPORT_NAME blendedpc)
  add_library(blendedpc::blendedpc ALIAS bpc_all)
  install(TARGETS ${modules} bpc_all EXPORT blendedpcTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  # synth (tests and tools of this tree only) is not installed, nor its headers.
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/blendedpc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          PATTERN synth EXCLUDE)
  set(cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/blendedpc)
  install(EXPORT blendedpcTargets NAMESPACE blendedpc:: DESTINATION ${cmake_dir})
  if(TARGET bpc_serve)
    set(BLENDEDPC_EXPORT_SERVE TRUE)
  else()
    set(BLENDEDPC_EXPORT_SERVE FALSE)
  endif()
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/blendedpcConfig.cmake.in
                                ${PROJECT_BINARY_DIR}/blendedpcConfig.cmake INSTALL_DESTINATION ${cmake_dir})
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/blendedpcConfigVersion.cmake
                                   COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/blendedpcConfig.cmake ${PROJECT_BINARY_DIR}/blendedpcConfigVersion.cmake
          DESTINATION ${cmake_dir})

  # pkg-config: static libraries, the dependents first.
  set(libs "")
  list(REVERSE modules)
  foreach(m IN LISTS modules)
    get_target_property(type ${m} TYPE)
    if(type STREQUAL "STATIC_LIBRARY")
      string(APPEND libs " -l${m}")
    endif()
  endforeach()
  set(BPC_PC_LIBS "${libs}")
  # relocatable: the prefix relative to the .pc file's own folder
  file(RELATIVE_PATH BPC_PC_UP ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
  configure_file(${PROJECT_SOURCE_DIR}/cmake/blendedpc.pc.in ${PROJECT_BINARY_DIR}/blendedpc.pc @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/blendedpc.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endfunction()
