toile_add_test(core
  SOURCES
    calibration_test.cc
    camera_model_test.cc
    colorimetry_test.cc
    config_test.cc
    geometry_test.cc
    image_test.cc
    log_test.cc
    progress_test.cc
    ray_scene_test.cc
    recording_test.cc
    serial_worker_test.cc
  LIBS
    toile::core opencv_calib3d opencv_imgproc opencv_imgcodecs)
