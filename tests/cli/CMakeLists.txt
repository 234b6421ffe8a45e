add_test(NAME cli/scan_decode_compare COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:toile> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli/scan_decode_compare PROPERTIES LABELS cli TIMEOUT 300)
add_test(NAME cli/view COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/view_test.sh $<TARGET_FILE:toile> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli/view PROPERTIES LABELS cli TIMEOUT 120 SKIP_RETURN_CODE 77)
