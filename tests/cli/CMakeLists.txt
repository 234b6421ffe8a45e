# The long ones get the sanitised build's scale (CMakeLists.txt: TOILE_TEST_TIMEOUT_SCALE).
# The whole chain on the small rig: 300 s ran out on a slower day of this 2-core machine (the
# suite 39 min instead of 30), the test in its heightfield stage, on time, beside the others.
math(EXPR scan_timeout "600 * ${TOILE_TEST_TIMEOUT_SCALE}")
math(EXPR walkthrough_timeout "900 * ${TOILE_TEST_TIMEOUT_SCALE}")
add_test(NAME cli/scan_decode_compare COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:toile> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli/scan_decode_compare PROPERTIES LABELS cli TIMEOUT ${scan_timeout})
add_test(NAME cli/view COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/view_test.sh $<TARGET_FILE:toile> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli/view PROPERTIES LABELS cli TIMEOUT 120 SKIP_RETURN_CODE 77)

# The channel-order check the CLI tests run on the images the commands write.
add_executable(colour_check colour_check.cc)
target_link_libraries(colour_check PRIVATE toile::core)

# The README's walkthrough (scripts/walkthrough): every command it lists, in its order, with its
# flags, each one's outputs checked; and the README holding the script's list unchanged.
add_test(NAME cli/walkthrough COMMAND ${PROJECT_SOURCE_DIR}/scripts/walkthrough)
set_tests_properties(cli/walkthrough PROPERTIES LABELS cli TIMEOUT ${walkthrough_timeout}
                     ENVIRONMENT BUILD_DIR=${PROJECT_BINARY_DIR}
                     RESOURCE_LOCK api_port_8750)
add_test(NAME cli/readme_holds_the_walkthrough
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/walkthrough --check-readme ${PROJECT_SOURCE_DIR}/README.md)
set_tests_properties(cli/readme_holds_the_walkthrough PROPERTIES LABELS cli)

# A new user's mistakes: named, all at once, before any work.
add_test(NAME cli/errors COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/errors_test.sh $<TARGET_FILE:toile>
         $<TARGET_FILE:toiled> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli/errors PROPERTIES LABELS cli TIMEOUT 120)
