toile_add_test(calibration
  SOURCES
    calibration_test.cc
    compare_test.cc
    lens_test.cc
    arm_test.cc
    localise_test.cc
    radiometry_test.cc
    verify_test.cc
  LIBS
    toile::calibration toile::sim toile::processing toile::daemon
  TIMEOUT 900)
