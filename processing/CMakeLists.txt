# Processing (issues 4, 6, 7, 8): structured light, heightfield, reflectance, digital copy.
# Depends on core only: never on drivers or daemon.
toile_add_library(processing
  SOURCES
    colour_map.cc
    heightfield/fusion.cc
    heightfield/heightfield.cc
    copy/compression_survey.cc
    copy/copy_assembly.cc
    copy/copy_format.cc
    copy/mesh_export.cc
    heightfield/relief.cc
    reflectance/lafortune_fit.cc
    reflectance/photometric.cc
    reflectance/reflectance.cc
    reflectance/reflectance_io.cc
    reflectance/rti.cc
    reflectance/rti_bases.cc
    reflectance/scan_frames.cc
    reflectance/visibility.cc
    structured_light/decode.cc
    structured_light/figures.cc
    structured_light/patterns.cc
    structured_light/scan_decode.cc
    structured_light/triangulate.cc
  PUBLIC_LIBS
    toile::core
  PRIVATE_LIBS
    TBB::tbb opencv_imgproc Ceres::ceres embree ZLIB::ZLIB Imath::Imath)
# The decoder's row loops vectorise only without errno from sqrt and with float comparisons
# that may not trap (nothing here reads errno or floating-point exception flags).
target_compile_options(toile_processing PRIVATE -fno-math-errno -fno-trapping-math)
