toile_add_test(sim
  SOURCES
    capture_test.cc
    decode_input_test.cc
    heightfield_test.cc
    devices_test.cc
    painting_test.cc
    pipeline_test.cc
    random_test.cc
    reflectance_test.cc
    rig_test.cc
    scan_test.cc
    scores_test.cc
    structured_light_goals_test.cc
  LIBS
    toile::sim toile::processing toile::daemon opencv_imgproc opencv_imgcodecs
  TIMEOUT 600)
