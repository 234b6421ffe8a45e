# Calibration (issue 5): camera, projector, light arm, radiometry, localisation.
# Depends on core and processing: never on drivers or daemon.
add_library(toile_calibration INTERFACE)
add_library(toile::calibration ALIAS toile_calibration)
target_link_libraries(toile_calibration INTERFACE toile::core toile::processing)
