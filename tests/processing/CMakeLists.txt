toile_add_test(processing
  SOURCES
    decode_test.cc
    figures_test.cc
    fusion_test.cc
    opencv_equivalence_test.cc
    patterns_test.cc
  LIBS
    toile::processing opencv_structured_light opencv_imgproc)
