file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(blendedpc ${cli_srcs})
target_link_libraries(blendedpc PRIVATE
  bpc_core bpc_weights bpc_io bpc_nn bpc_text bpc_model bpc_diffusion bpc_render
  bpc_segment bpc_edit bpc_metrics bpc_eval CLI11::CLI11)
target_compile_definitions(blendedpc PRIVATE
  BLENDEDPC_VERSION="${PROJECT_VERSION}"
  BLENDEDPC_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
if(TARGET bpc_serve)
  target_link_libraries(blendedpc PRIVATE bpc_serve)
  target_compile_definitions(blendedpc PRIVATE BLENDEDPC_HAVE_SERVE)
endif()
