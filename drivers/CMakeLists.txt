# Device interfaces, the driver registry and the real drivers (aravis/, display/,
# lightcrafter/, modbus_arm/, v4l2/) and replay/, which serves a recorded session.
toile_add_library(drivers
  SOURCES
    src/arm_motion.cc
    src/aravis/aravis_camera.cc
    src/devices.cc
    src/display/display_projector.cc
    src/registry.cc
    src/replay/replay.cc
    src/v4l2/v4l2_camera.cc
    src/lightcrafter/lightcrafter.cc
    src/modbus_arm/modbus_arm.cc
    src/modbus_arm/sim_arm_server.cc
  PUBLIC_LIBS
    toile::core
  PRIVATE_LIBS
    PkgConfig::MODBUS PkgConfig::ARAVIS opencv_imgproc opencv_imgcodecs glfw OpenGL::OpenGL PkgConfig::LIBUSB)
# The drivers' classes (src/<driver>/<driver>.h) are private: only the drivers and their tests
# include them.
target_include_directories(toile_drivers PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)

# The arm controller's simulator, for tests and for trying a rig configuration without the arm.
add_executable(toile-sim-arm src/modbus_arm/sim_arm_main.cc)
target_link_libraries(toile-sim-arm PRIVATE toile::drivers CLI11::CLI11)
toile_warnings(toile-sim-arm)
install(TARGETS toile-sim-arm RUNTIME DESTINATION bin)
