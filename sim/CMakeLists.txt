# The simulated rig (issue 3): synthetic painting and ground truth, Embree capture renderer,
# sensor model, simulated devices implementing the drivers interfaces.
toile_add_library(sim
  SOURCES
    src/capture_scene.cc
    src/capture_sensor.cc
    src/capture_shading.cc
    src/capture_truth.cc
    src/devices.cc
    src/dlpc350.cc
    src/frame_log.cc
    src/gige_camera.cc
    src/painting.cc
    src/rig.cc
    src/scores.cc
    src/v4l2_device.cc
    src/world.cc
  PUBLIC_LIBS
    toile::core toile::drivers toile::acquisition
  PRIVATE_LIBS
    embree TBB::tbb opencv_aruco opencv_imgproc opencv_imgcodecs PkgConfig::ARAVIS)
