toile_add_test(drivers
  SOURCES
    interfaces_test.cc
    registry_test.cc
  LIBS
    toile::drivers)
