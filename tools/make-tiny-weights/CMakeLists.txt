add_executable(make-tiny-weights main.cpp)
target_link_libraries(make-tiny-weights PRIVATE bpc_synth bpc_model bpc_text bpc_segment bpc_metrics CLI11::CLI11)
