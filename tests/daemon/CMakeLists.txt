toile_add_test(daemon
  SOURCES
    api_test.cc
    canvas_test.cc
    crash_test.cc
    demo_test.cc
    example_config_test.cc
    faults_test.cc
    hostile_client_test.cc
    soak_test.cc
    stress_test.cc
    toiled_test.cc
  LIBS
    toile::daemon PkgConfig::HTTPLIB
  # toile demo serves Aravis' fake camera on the loopback's fixed GigE Vision port: alone.
  SERIAL Demo.*
  TIMEOUT 600)
add_dependencies(toile_daemon_tests toiled toile)

# The fault-injection shim the Faults tests preload into toiled.
add_library(toile_fail_io MODULE ${PROJECT_SOURCE_DIR}/tests/fault/fail_io.cc)
target_link_libraries(toile_fail_io PRIVATE dl)
set_target_properties(toile_fail_io PROPERTIES CXX_VISIBILITY_PRESET default)
target_compile_definitions(toile_daemon_tests PRIVATE
                           TOILE_FAIL_IO_LIB="$<TARGET_FILE:toile_fail_io>")
add_dependencies(toile_daemon_tests toile_fail_io)
