# Processing (issues 4, 6, 7, 8): structured light, heightfield, reflectance, digital copy.
# Depends on core only: never on drivers or daemon.
toile_add_library(processing
  SOURCES
    structured_light/patterns.cc
  PUBLIC_LIBS
    toile::core)
