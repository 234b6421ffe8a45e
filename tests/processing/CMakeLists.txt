toile_add_test(processing
  SOURCES
    patterns_test.cc
  LIBS
    toile::processing)
