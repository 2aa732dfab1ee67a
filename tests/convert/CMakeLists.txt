# Converter round-trip tests (label convert). Each test_*.py builds a random
# checkpoint in a real upstream container format, converts it with
# scripts/convert.py and checks tools/bpc-forward against PyTorch.
# They need /usr/bin/python3 with torch (+ onnx for the PointNet test).
if(NOT TARGET bpc-forward)
  return()
endif()
set(BPC_CONVERT_PYTHON /usr/bin/python3)
file(GLOB convert_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.py)
foreach(t IN LISTS convert_tests)
  get_filename_component(name ${t} NAME_WE)
  string(REGEX REPLACE "^test_" "" name ${name})
  set(extra "")
  if(name STREQUAL "get_models" AND TARGET blendedpc)
    set(extra --blendedpc $<TARGET_FILE:blendedpc>)
  endif()
  add_test(NAME convert.${name}
    COMMAND ${BPC_CONVERT_PYTHON} ${t} --bpc-forward $<TARGET_FILE:bpc-forward> ${extra}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(convert.${name} PROPERTIES LABELS "convert" TIMEOUT 600
    ENVIRONMENT "BLENDEDPC_FIXTURES=$ENV{BLENDEDPC_FIXTURES}"
    # Exit 77: a prerequisite (e.g. python3-onnx) is missing.
    SKIP_RETURN_CODE 77)
endforeach()
