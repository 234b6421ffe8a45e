# toiled and the toile CLI (issues 10, 11): the only module that sees every other.
add_library(toile_daemon INTERFACE)
add_library(toile::daemon ALIAS toile_daemon)
target_link_libraries(toile_daemon INTERFACE toile::core toile::drivers toile::sim toile::processing
                      toile::calibration toile::render)
