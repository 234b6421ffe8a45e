toile_add_library(core
  SOURCES
    src/artefacts.cc
    src/board.cc
    src/calibration.cc
    src/camera_model.cc
    src/colorimetry.cc
    src/config.cc
    src/error.cc
    src/files.cc
    src/heightfield.cc
    src/image.cc
    src/image_io.cc
    src/log.cc
    src/progress.cc
    src/ray_scene.cc
    src/recording.cc
    src/serial_worker.cc
    src/signals.cc
    src/thread_sanitizer.cc
  PUBLIC_LIBS
    Eigen3::Eigen fmt::fmt spdlog::spdlog nlohmann_json::nlohmann_json yaml-cpp::yaml-cpp opencv_core
  PRIVATE_LIBS
    embree OpenEXR::OpenEXR opencv_imgcodecs opencv_imgproc TBB::tbb Threads::Threads)
