toile_add_test(drivers
  SOURCES
    interfaces_test.cc
    modbus_arm_test.cc
    registry_test.cc
  LIBS
    toile::drivers PkgConfig::MODBUS)
add_dependencies(toile_drivers_tests toile-sim-arm)
