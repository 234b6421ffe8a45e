add_subdirectory(build)
add_subdirectory(core)
add_subdirectory(drivers)
