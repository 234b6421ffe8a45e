toile_add_test(daemon
  SOURCES
    api_test.cc
    demo_test.cc
    toiled_test.cc
  LIBS
    toile::daemon PkgConfig::HTTPLIB
  # toile demo serves Aravis' fake camera on the loopback's fixed GigE Vision port: alone.
  SERIAL Demo.*
  TIMEOUT 600)
add_dependencies(toile_daemon_tests toiled toile)
