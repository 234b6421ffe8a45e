# Processing (issues 4, 6, 7, 8): structured_light/, heightfield/, reflectance/, copy/.
# Depends on core only: never on drivers or daemon.
add_library(toile_processing INTERFACE)
add_library(toile::processing ALIAS toile_processing)
target_link_libraries(toile_processing INTERFACE toile::core)
