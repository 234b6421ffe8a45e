toile_add_test(processing
  SOURCES
    decode_test.cc
    patterns_test.cc
  LIBS
    toile::processing)
