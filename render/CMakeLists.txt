# The hybrid renderer (issue 8): CPU reference and OpenGL/EGL. Depends on core only.
add_library(toile_render INTERFACE)
add_library(toile::render ALIAS toile_render)
target_link_libraries(toile_render INTERFACE toile::core)
