toile_add_test(drivers
  SOURCES
    aravis_camera_test.cc
    display_projector_test.cc
    interfaces_test.cc
    lightcrafter_test.cc
    modbus_arm_test.cc
    registry_test.cc
    v4l2_camera_test.cc
  LIBS
    toile::drivers toile::sim PkgConfig::MODBUS PkgConfig::ARAVIS X11::X11
  # GigE Vision fake cameras bind the GVCP port 3956 on loopback: one at a time.
  RESOURCE_LOCK gige-loopback)
add_dependencies(toile_drivers_tests toile-sim-arm)
