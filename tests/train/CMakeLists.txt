# The demo-model trainer (scripts/train): a few training steps, export, and the
# C++ engine against PyTorch on the exported files (label convert: Python with
# Debian's python3-torch; skipped, exit 77, without it).
if(NOT TARGET bpc-forward OR NOT TARGET blendedpc)
  return()
endif()
add_test(NAME train.TrainedFilesRunTheSameInTheEngine
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/train_export.sh $<TARGET_FILE:bpc-forward> $<TARGET_FILE:blendedpc>
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
# COST: ctest starts the longest tests first (about 230, 35 and 30 s here), so that in a
# fresh build tree, which has no timings yet, none of them is left running alone at the end.
set_tests_properties(train.TrainedFilesRunTheSameInTheEngine PROPERTIES LABELS "convert" TIMEOUT 600
                     SKIP_RETURN_CODE 77 COST 230)
# The bundled default models (data/models/): present, under 4 MiB, the same in the
# engine as in PyTorch, and found by default by the demo's edit of a real chair.
add_test(NAME train.BundledModelsRunTheSameInTheEngine
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bundled.sh $<TARGET_FILE:bpc-forward> $<TARGET_FILE:blendedpc>
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(train.BundledModelsRunTheSameInTheEngine PROPERTIES LABELS "convert" TIMEOUT 600
                     SKIP_RETURN_CODE 77 COST 35)
# The shape classifier, upsampler and SDF trainers at a few steps: train, resume, export, the
# classifier and upsampler (forward and sampler) in C++ as in PyTorch, the SDF network against
# the Point-E oracle fixture ($BLENDEDPC_FIXTURES, default ../shared/fixtures).
add_test(NAME train.ExtraModelsTrainExportAndRunTheSame
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/extra_export.sh $<TARGET_FILE:bpc-forward>
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(train.ExtraModelsTrainExportAndRunTheSame PROPERTIES LABELS "convert" TIMEOUT 600
                     SKIP_RETURN_CODE 77 COST 30)
