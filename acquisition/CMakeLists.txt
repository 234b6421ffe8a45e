# Scan plans (issue 23): what a session captures, as steps on the drivers' devices written into a
# recording, and the registry that names them. Below the daemon, above the drivers and the
# structured-light pattern descriptors.
toile_add_library(acquisition
  SOURCES
    src/arm_plan.cc
    src/calibration_plan.cc
    src/framing_plan.cc
    src/verify_plan.cc
    src/radiometry_plan.cc
    src/registry.cc
    src/standard_plan.cc
    src/steps.cc
  PUBLIC_LIBS
    toile::core toile::drivers
  PRIVATE_LIBS
    toile::processing)
