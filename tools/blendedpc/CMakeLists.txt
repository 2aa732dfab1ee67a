file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(blendedpc ${cli_srcs})
target_link_libraries(blendedpc PRIVATE
  bpc_core bpc_weights bpc_io bpc_nn bpc_text bpc_model bpc_diffusion bpc_render
  bpc_segment bpc_edit bpc_metrics bpc_eval bpc_synth CLI11::CLI11)  # synth: bench's random models

# The git commit for --version, refreshed at every build (the header changes
# only when the commit does).
set(bpc_gen ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_target(blendedpc_git_version
  COMMAND ${CMAKE_COMMAND} -D SRC=${PROJECT_SOURCE_DIR} -D OUT=${bpc_gen}/blendedpc_git.hpp
          -P ${PROJECT_SOURCE_DIR}/cmake/git_version.cmake
  BYPRODUCTS ${bpc_gen}/blendedpc_git.hpp
  COMMENT "" VERBATIM)
add_dependencies(blendedpc blendedpc_git_version)
target_include_directories(blendedpc PRIVATE ${bpc_gen})

# The models folder, looked up at run time (tools/blendedpc/main.cpp): the
# installed one relative to the executable, then the user's, then (a binary
# run from its build tree) the source tree's data/models.
file(RELATIVE_PATH bpc_models_rel ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}
     ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_DATADIR}/blendedpc/models)
target_compile_definitions(blendedpc PRIVATE
  BLENDEDPC_VERSION="${PROJECT_VERSION}"
  BLENDEDPC_MODELS_FROM_EXE="${bpc_models_rel}"
  BLENDEDPC_SOURCE_MODELS="${PROJECT_SOURCE_DIR}/data/models")

# Man page from --help (Debian help2man), when it is installed.
find_program(HELP2MAN help2man)
if(HELP2MAN AND NOT CMAKE_CROSSCOMPILING)
  add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/blendedpc.1
    COMMAND ${HELP2MAN} --no-info --no-discard-stderr --name "edit 3D point clouds with text"
            --version-string=${PROJECT_VERSION} --output=${CMAKE_CURRENT_BINARY_DIR}/blendedpc.1 $<TARGET_FILE:blendedpc>
    DEPENDS blendedpc VERBATIM)
  add_custom_target(blendedpc_man ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/blendedpc.1)
  if(BLENDEDPC_INSTALL)
    install(FILES ${CMAKE_CURRENT_BINARY_DIR}/blendedpc.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1 OPTIONAL)
  endif()
else()
  message(STATUS "blendedpc: help2man not found (or cross-compiling): no man page")
endif()

if(BLENDEDPC_INSTALL)
  install(TARGETS blendedpc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  file(GLOB bpc_models ${PROJECT_SOURCE_DIR}/data/models/*.safetensors)
  install(FILES ${bpc_models} ${PROJECT_SOURCE_DIR}/data/models/README.md
          DESTINATION ${CMAKE_INSTALL_DATADIR}/blendedpc/models)
  # the converters; get-models.sh finds convert.py beside itself
  install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/convert.py ${PROJECT_SOURCE_DIR}/scripts/get-models.sh
          DESTINATION ${CMAKE_INSTALL_DATADIR}/blendedpc/scripts)
endif()

if(TARGET bpc_serve)
  target_link_libraries(blendedpc PRIVATE bpc_serve)
  target_compile_definitions(blendedpc PRIVATE BLENDEDPC_HAVE_SERVE)
endif()
