# The operator's dashboard in headless Chromium (Debian's chromium; Node's playwright-core from
# package-lock.json, both installed by scripts/install-deps) against a live toiled on loopback.
add_test(NAME web/Dashboard
         COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/dashboard.test.mjs $<TARGET_FILE:toiled>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/screenshots)
set_tests_properties(web/Dashboard PROPERTIES TIMEOUT 300 LABELS web)
