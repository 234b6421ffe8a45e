# toiled and the toile CLI (issues 10, 11): the only module that sees every other.
add_library(toile_daemon INTERFACE)
add_library(toile::daemon ALIAS toile_daemon)
target_link_libraries(toile_daemon INTERFACE toile::core toile::drivers toile::sim toile::processing
                      toile::calibration toile::render)

# The toile command-line tool: offline commands now, client commands with the daemon.
add_executable(toile cli/main.cc cli/calibrate_command.cc cli/compare_command.cc cli/decode_command.cc cli/reflectance_commands.cc cli/render_commands.cc cli/heightfield_command.cc cli/localise_command.cc cli/sim_commands.cc)
target_link_libraries(toile PRIVATE toile::daemon CLI11::CLI11)
toile_warnings(toile)
install(TARGETS toile RUNTIME DESTINATION bin)
