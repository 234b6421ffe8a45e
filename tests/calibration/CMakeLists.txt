toile_add_test(calibration
  SOURCES
    calibration_test.cc
    compare_test.cc
    arm_test.cc
    localise_test.cc
    radiometry_test.cc
  LIBS
    toile::calibration toile::sim toile::processing
  TIMEOUT 900)
