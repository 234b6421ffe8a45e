# Device interfaces and the driver registry; the real drivers (aravis/, v4l2/, lightcrafter/,
# modbus_arm/, display/) join this library as they are written.
toile_add_library(drivers
  SOURCES
    src/devices.cc
    src/registry.cc
  PUBLIC_LIBS
    toile::core)
