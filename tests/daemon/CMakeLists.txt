toile_add_test(daemon
  SOURCES
    toiled_test.cc
  LIBS
    toile::daemon
  TIMEOUT 600)
add_dependencies(toile_daemon_tests toiled)
