toile_add_test(drivers
  SOURCES
    arm_conformance_test.cc
    arm_motion_test.cc
    aravis_camera_test.cc
    camera_conformance_test.cc
    display_projector_test.cc
    interfaces_test.cc
    lightcrafter_test.cc
    modbus_arm_test.cc
    projector_conformance_test.cc
    registry_test.cc
    resident_display_libraries.cc
    resources_test.cc
    v4l2_camera_test.cc
  LIBS
    toile::drivers toile::sim PkgConfig::MODBUS PkgConfig::ARAVIS X11::X11
  # GigE Vision fake cameras bind the GVCP port 3956 on loopback: one at a time.
  RESOURCE_LOCK gige-loopback
  EXCLUDE LightCrafter.UnderUmockdev*)
add_dependencies(toile_drivers_tests toile-sim-arm)
# The drivers' classes and the device emulators are private to their libraries; their tests see them.
target_include_directories(toile_drivers_tests PRIVATE ${PROJECT_SOURCE_DIR}/drivers/src
                                                       ${PROJECT_SOURCE_DIR}/sim/src)

# The real libusb path against a LightCrafter that umockdev puts in sysfs and /dev
# (data/lightcrafter.umockdev: its udev properties, sysfs attributes and USB descriptors).
find_program(UMOCKDEV_RUN umockdev-run REQUIRED)
add_test(NAME drivers/LightCrafter.UnderUmockdev
         COMMAND ${UMOCKDEV_RUN} --device ${CMAKE_CURRENT_SOURCE_DIR}/data/lightcrafter.umockdev --
                 $<TARGET_FILE:toile_drivers_tests> --gtest_filter=LightCrafter.UnderUmockdev*)
set_tests_properties(drivers/LightCrafter.UnderUmockdev PROPERTIES LABELS drivers TIMEOUT 120
                     FAIL_REGULAR_EXPRESSION "SKIPPED")
if(TOILE_SANITIZE STREQUAL "address")
  # umockdev preloads its library ahead of ASan's runtime, which ASan refuses unless told.
  set_tests_properties(drivers/LightCrafter.UnderUmockdev PROPERTIES ENVIRONMENT
                       "ASAN_OPTIONS=verify_asan_link_order=0:detect_leaks=1:abort_on_error=1")
elseif(TOILE_SANITIZE STREQUAL "thread")
  # Under TSan the program runs without umockdev's environment (its tests skip themselves):
  # the libusb path is not checked for races there.
  set_tests_properties(drivers/LightCrafter.UnderUmockdev PROPERTIES DISABLED TRUE)
endif()
