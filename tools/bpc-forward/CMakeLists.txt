# bpc-forward: a test tool for the converter round-trip tests (tests/convert):
# loads a converted weight file with the project's loaders and runs one forward.
add_executable(bpc-forward main.cpp)
target_link_libraries(bpc-forward PRIVATE bpc_core bpc_weights bpc_nn bpc_text bpc_model bpc_segment bpc_metrics bpc_diffusion bpc_edit)
