# The simulated rig (issue 3): synthetic painting and ground truth, Embree capture renderer,
# sensor model, simulated devices implementing the drivers interfaces.
add_library(toile_sim INTERFACE)
add_library(toile::sim ALIAS toile_sim)
target_link_libraries(toile_sim INTERFACE toile::core toile::drivers)
