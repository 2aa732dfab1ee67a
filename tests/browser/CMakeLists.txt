# Browser tests (label browser): /usr/bin/python3 + Selenium driving headless
# Chromium. Each exits 77 (skipped, with a message) where Chromium,
# chromedriver, Selenium or libjs-three is absent.
foreach(t viewer serve)
  add_test(NAME browser.${t}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/${t}_test.py
                   $<TARGET_FILE:blendedpc> $<TARGET_FILE:make-tiny-weights>
                   ${PROJECT_BINARY_DIR}/test-scratch/browser-${t})
  set_tests_properties(browser.${t} PROPERTIES LABELS "browser" SKIP_RETURN_CODE 77 TIMEOUT 900)
endforeach()
