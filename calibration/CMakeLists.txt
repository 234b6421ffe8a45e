# Calibration (issue 5): camera, projector, light arm, radiometry, localisation.
# Depends on core and processing: never on drivers or daemon.
toile_add_library(calibration
  SOURCES
    src/board.cc
    src/arm_detection.cc
    src/arm_fit.cc
    src/calibrate.cc
    src/compare.cc
    src/device_fit.cc
    src/lens_models.cc
    src/localise.cc
    src/radiometry.cc
    src/verify.cc
  PUBLIC_LIBS
    toile::core toile::processing
  PRIVATE_LIBS
    Ceres::ceres opencv_aruco opencv_calib3d opencv_imgproc TBB::tbb)
