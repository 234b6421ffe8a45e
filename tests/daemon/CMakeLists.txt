toile_add_test(daemon
  SOURCES
    api_test.cc
    toiled_test.cc
  LIBS
    toile::daemon PkgConfig::HTTPLIB
  TIMEOUT 600)
add_dependencies(toile_daemon_tests toiled)
